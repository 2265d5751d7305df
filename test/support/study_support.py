"""Helpers of the study tests: a copy of the example study, the server as a subprocess, a tiny HTTP client.

The server is `pedirl study serve` on 127.0.0.1 with an ephemeral port (--port 0, read back from its log
line); the client speaks HTTP/1.1 over loopback with http.client and keeps its participant's cookie.
"""

from __future__ import annotations

import http.client
import re
import signal
import socket
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlencode

import yaml

from support import script_command

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "config" / "studies" / "exp2-show-do.yaml"
SERVING = re.compile(r"serving study \S+ at http://127\.0\.0\.1:(\d+)/")


def make_study(tmp_path: Path, **overrides: object) -> Path:
    """The example study, copied into tmp_path with its demonstrations by absolute path, fields overridden."""
    data = yaml.safe_load(EXAMPLE.read_text())
    data["demonstrations"] = str(EXAMPLE.parent / data["demonstrations"])
    data.update(overrides)
    path = tmp_path / "study.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@dataclass
class StudyServer:
    study: Path
    data: Path
    log: Path
    popen: subprocess.Popen
    port: int = 0
    starts: int = 1

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def text(self) -> str:
        return self.log.read_text(errors="replace")

    def alive(self) -> bool:
        return self.popen.poll() is None

    def kill(self) -> None:
        """SIGKILL: no shutdown code runs."""
        self.popen.send_signal(signal.SIGKILL)
        self.popen.wait(timeout=30)

    def stop(self) -> None:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=15)


def start_server(study: Path, data: Path, log: Path, *, env: dict[str, str] | None = None,
                 timeout: float = 60.0) -> StudyServer:
    """Start `pedirl study serve` and wait until it answers /healthz."""
    handle = open(log, "a")
    popen = subprocess.Popen([*script_command("pedirl"), "study", "serve", str(study), "--port", "0",
                              "--data", str(data)], stdout=handle, stderr=subprocess.STDOUT, env=env)
    handle.close()
    server = StudyServer(study, data, log, popen)
    deadline = time.monotonic() + timeout
    offset = 0
    while time.monotonic() < deadline:
        if popen.poll() is not None:
            raise AssertionError(f"server exited with {popen.returncode}:\n{server.text()}")
        found = SERVING.findall(server.text()[offset:])
        if found:
            server.port = int(found[-1])
            try:
                status, _h, _b = Client(server.port).request("GET", "/healthz")
                if status == 200:
                    return server
            except OSError:
                pass
        time.sleep(0.05)
    server.stop()
    raise AssertionError(f"server did not start within {timeout} s:\n{server.text()}")


def restart(server: StudyServer) -> StudyServer:
    """The same study and data folder in a new server process (the log is appended to)."""
    new = start_server(server.study, server.data, server.log)
    new.starts = server.starts + 1
    return new


@dataclass
class Client:
    """One participant's browser, reduced to HTTP: a keep-alive connection and the study cookie."""

    port: int
    cookie: str | None = None
    latencies: list[float] = field(default_factory=list)
    conn: http.client.HTTPConnection | None = None

    def request(self, method: str, path: str, form: dict[str, object] | None = None, *,
                body: bytes | None = None, headers: dict[str, str] | None = None) -> tuple[int, dict[str, str], str]:
        hdrs = dict(headers or {})
        if form is not None:
            body = urlencode({k: str(v) for k, v in form.items()}).encode()
            hdrs.setdefault("Content-Type", "application/x-www-form-urlencoded")
        if self.cookie:
            hdrs["Cookie"] = self.cookie
        for attempt in range(2):
            if self.conn is None:
                self.conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=60)
                self.conn.connect()  # no Nagle delay between headers and body (browsers do the same)
                self.conn.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            try:
                t0 = time.perf_counter()
                self.conn.request(method, path, body=body, headers=hdrs)
                response = self.conn.getresponse()
                text = response.read().decode("utf-8", errors="replace")
                self.latencies.append(time.perf_counter() - t0)
                break
            except (http.client.RemoteDisconnected, ConnectionResetError, BrokenPipeError):
                self.close()  # a keep-alive connection the server closed: one retry on a new one
                if attempt:
                    raise
        got = {k.lower(): v for k, v in response.getheaders()}
        cookie = got.get("set-cookie")
        if cookie:
            self.cookie = cookie.split(";", 1)[0]
        return response.status, got, text

    def close(self) -> None:
        if self.conn is not None:
            self.conn.close()
            self.conn = None


TRIAL_RE = re.compile(r'name="trial" value="(\d+)".*?name="demo" value="([^"]+)"', re.S)


def current_trial(client: Client) -> tuple[int, str] | None:
    """(position, demo id) of the trial the server shows now, or None at the completion page."""
    status, headers, text = client.request("GET", "/trial")
    if status == 303 and headers.get("location") == "/done":
        return None
    assert status == 200, (status, text[:300])
    m = TRIAL_RE.search(text)
    assert m, text[:500]
    return int(m.group(1)), m.group(2).replace("&amp;", "&")


def answer_form(position: int, demo: str, answers: dict[str, tuple[str, int]], *, plays: int = 1,
                time_ms: int = 1234) -> dict[str, object]:
    """The form a browser posts for a feature question: answers maps feature -> (safe|dangerous, confidence)."""
    form: dict[str, object] = {"trial": position, "demo": demo, "plays": plays, "time_ms": time_ms}
    for feature, (judgment, confidence) in answers.items():
        form[f"judgment_{feature}"] = judgment
        form[f"confidence_{feature}"] = confidence
    return form


def start_participant(client: Client) -> None:
    status, headers, _ = client.request("POST", "/start", {"consent": "yes"})
    assert status == 303 and headers["location"] == "/instructions", status
