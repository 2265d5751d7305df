"""`pedirl study serve` as a process over loopback: SIGKILL and restart, 50 participants at once, bad input.

Each test starts its own server on 127.0.0.1 with an ephemeral port and a data folder under tmp_path.
"""

from __future__ import annotations

import http.client
import json
import os
import random
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("starlette", reason="study mode needs the study extra (pip install -e '.[study]')")
pytest.importorskip("uvicorn", reason="study mode needs the study extra (pip install -e '.[study]')")

from support import script_command
from support.study_support import (
    Client,
    StudyServer,
    answer_form,
    current_trial,
    make_study,
    restart,
    start_participant,
    start_server,
)

from pedirl_ros.core.demonstrations import read_demonstrations
from pedirl_ros.core.judgments import read_judgments

FEATURES = ("orange", "purple", "cyan")


@pytest.fixture
def servers() -> list[StudyServer]:
    started: list[StudyServer] = []
    yield started
    for s in started:
        s.stop()


def _random_answers(rng: random.Random) -> dict[str, tuple[str, int]]:
    return {f: (rng.choice(("safe", "dangerous")), rng.randint(0, 100)) for f in FEATURES}


def _check_file(data: Path, sent: dict[tuple[str, str], dict[str, tuple[str, int]]]) -> None:
    """The judgments file holds exactly the answers `sent` ((participant, demo) -> answers), once each."""
    judgments = read_judgments(data / "judgments.jsonl", read_demonstrations(data / "demonstrations.jsonl"))
    got: dict[tuple[str, str], dict[str, tuple[str, int]]] = {}
    for j in judgments:
        got.setdefault((j.participant, j.demo), {})[j.feature] = (j.judgment, int(j.confidence))
    assert got == sent
    assert len(judgments) == 3 * len(sent)


def _participant_of(server: StudyServer, client: Client) -> str:
    token = client.cookie.split("=", 1)[1]
    import hashlib

    digest = hashlib.sha256(token.encode()).hexdigest()
    for line in (server.data / "participants.jsonl").read_text().splitlines():
        record = json.loads(line)
        if record["token_sha256"] == digest:
            return record["participant"]
    raise AssertionError("participant not in participants.jsonl")


def test_sigkill_mid_study_loses_and_duplicates_nothing(tmp_path: Path, servers: list[StudyServer]) -> None:
    study = make_study(tmp_path, step_ms=10)
    data = tmp_path / "data"
    server = start_server(study, data, tmp_path / "server.log")
    servers.append(server)
    rng = random.Random(5)
    n = 8
    clients = [Client(server.port) for _ in range(n)]
    for c in clients:
        start_participant(c)
    ids = [_participant_of(server, c) for c in clients]
    confirmed: dict[tuple[str, str], dict[str, tuple[str, int]]] = {}
    pending: dict[int, tuple[int, str, dict]] = {}
    lock = threading.Lock()
    stop = threading.Event()

    def run(i: int) -> None:  # answer as fast as possible until the server dies under us
        c = clients[i]
        while not stop.is_set():
            trial = current_trial(c)
            if trial is None:
                return
            position, demo = trial
            answers = _random_answers(rng)
            with lock:
                pending[i] = (position, demo, answers)
            status, _h, _ = c.request("POST", "/answer", answer_form(position, demo, answers))
            assert status == 303, status
            with lock:
                confirmed[(ids[i], demo)] = answers
                del pending[i]

    broken: list[BaseException] = []

    def guarded(i: int) -> None:
        try:
            run(i)
        except (OSError, http.client.HTTPException):
            pass  # the server was killed mid-request
        except BaseException as exc:
            broken.append(exc)

    threads = [threading.Thread(target=guarded, args=(i,)) for i in range(n)]
    for t in threads:
        t.start()
    deadline = time.monotonic() + 30
    while len(confirmed) < 10 and time.monotonic() < deadline:
        time.sleep(0.005)
    server.kill()  # SIGKILL while answers are in flight
    stop.set()
    for t in threads:
        t.join(30)
    assert not broken, broken  # nothing but the connection failed
    in_flight = dict(pending)
    killed_with = len(confirmed)
    assert 10 <= killed_with < 4 * n

    server = restart(server)
    servers.append(server)
    for c in clients:
        c.port = server.port
        c.close()
    # every confirmed answer survived; an unconfirmed one is either recorded whole or not at all, and
    # re-sending it is accepted once or refused as already answered
    for i, (position, demo, answers) in in_flight.items():
        status, _h, _b = clients[i].request("POST", "/answer", answer_form(position, demo, answers))
        assert status in (303, 409), status
        confirmed[(ids[i], demo)] = answers
    sequences = {r["participant"]: r["trials"] for r in map(json.loads,
                 (data / "participants.jsonl").read_text().splitlines())}
    for i, c in enumerate(clients):  # every confirmed answer re-sent is refused as already answered
        for (p, d), a in list(confirmed.items()):
            if p == ids[i]:
                status, _h, text = c.request("POST", "/answer", answer_form(sequences[p].index(d), d, a))
                assert status == 409, (status, text[:200])
    for i, c in enumerate(clients):  # everyone finishes where they were
        while (trial := current_trial(c)) is not None:
            answers = _random_answers(rng)
            status, _h, _b = c.request("POST", "/answer", answer_form(*trial, answers))
            assert status == 303
            confirmed[(ids[i], trial[1])] = answers
        status, headers, _ = c.request("GET", "/")
        assert status == 303 and headers["location"] == "/done"
    _check_file(data, confirmed)
    assert len(confirmed) == 4 * n
    log = server.text()
    print(f"SIGKILL after {killed_with} confirmed answers with {len(in_flight)} in flight; restart log:",
          [line for line in log.splitlines() if "cut" in line or "serving" in line])


def test_fifty_participants_at_once(tmp_path: Path, servers: list[StudyServer], capsys: pytest.CaptureFixture) -> None:
    study = make_study(tmp_path, step_ms=10)
    data = tmp_path / "data"
    server = start_server(study, data, tmp_path / "server.log")
    servers.append(server)
    n = 50
    clients = [Client(server.port) for _ in range(n)]
    sent: dict[tuple[str, str], dict[str, tuple[str, int]]] = {}
    errors: list[BaseException] = []
    lock = threading.Lock()
    barrier = threading.Barrier(n)

    def participant(i: int) -> None:
        try:
            rng = random.Random(i)
            c = clients[i]
            barrier.wait(30)
            assert c.request("GET", "/")[0] == 200
            start_participant(c)
            assert c.request("GET", "/instructions")[0] == 200
            assert c.request("GET", "/static/study.js")[0] == 200
            me = None
            while (trial := current_trial(c)) is not None:
                answers = _random_answers(rng)
                status, _h, _b = c.request("POST", "/answer", answer_form(*trial, answers))
                assert status == 303, status
                me = me or _participant_of(server, c)
                with lock:
                    sent[(me, trial[1])] = answers
            status, _h, text = c.request("GET", "/done")
            assert status == 200 and 'id="completion-code"' in text
        except BaseException as exc:
            errors.append(exc)

    threads = [threading.Thread(target=participant, args=(i,)) for i in range(n)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    wall = time.perf_counter() - t0
    assert not errors, errors[:3]
    assert len(sent) == 4 * n
    _check_file(data, sent)
    latencies = sorted(x for c in clients for x in c.latencies)
    p50, p99 = latencies[len(latencies) // 2], latencies[int(0.99 * (len(latencies) - 1))]
    # reported in the test output, not asserted (timing depends on the machine's load)
    with capsys.disabled():
        print(f"\n[study load] {n} participants at once: {len(latencies)} requests in {wall:.2f} s, response "
              f"time p50 {p50 * 1e3:.1f} ms, p99 {p99 * 1e3:.1f} ms, max {latencies[-1] * 1e3:.1f} ms "
              f"(load average {os.getloadavg()[0]:.1f}; benchmarks/bench_study.py for more)")
    counts = {}
    for line in (data / "participants.jsonl").read_text().splitlines():
        r = json.loads(line)
        counts[r["condition"]] = counts.get(r["condition"], 0) + 1
    assert max(counts.values()) - min(counts.values()) <= 1, counts  # balanced conditions


def _raw(port: int, payload: bytes) -> bytes:
    """Send raw bytes, read the reply until the server closes (a reset after its reply is fine)."""
    chunks = []
    with socket.create_connection(("127.0.0.1", port), timeout=30) as s:
        s.sendall(payload)
        try:
            while chunk := s.recv(65536):
                chunks.append(chunk)
        except ConnectionResetError:
            pass
    return b"".join(chunks)


def test_bad_input_is_refused_and_logged(tmp_path: Path, servers: list[StudyServer]) -> None:
    study = make_study(tmp_path, step_ms=10)
    data = tmp_path / "data"
    server = start_server(study, data, tmp_path / "server.log")
    servers.append(server)
    me, other = Client(server.port), Client(server.port)
    start_participant(me)
    start_participant(other)
    position, demo = current_trial(me)
    answers = {f: ("safe", 50) for f in FEATURES}
    good = answer_form(position, demo, answers)
    assert me.request("POST", "/answer", good)[0] == 303
    sent = {(_participant_of(server, me), demo): answers}
    next_position, next_demo = current_trial(me)
    other_demo = current_trial(other)[1]

    def form(**changes: object) -> dict[str, object]:
        f = answer_form(next_position, next_demo, answers)
        f.update(changes)
        return {k: v for k, v in f.items() if v is not None}

    cases: list[tuple[str, int, tuple]] = [
        ("replayed submission", 409, ("POST", "/answer", good)),
        ("unknown trial id", 404, ("POST", "/answer", form(demo="no-such-demo"))),
        ("someone else's trial", 404, ("POST", "/answer", form(demo=other_demo) if other_demo not in
                                       [demo, next_demo] else form(demo="x"))),
        ("trial position out of range", 404, ("POST", "/answer", form(trial=99))),
        ("another participant's id injected", 400, ("POST", "/answer", form(participant="P0002"))),
        ("missing field", 400, ("POST", "/answer", form(confidence_cyan=None))),
        ("confidence out of range", 400, ("POST", "/answer", form(confidence_cyan=101))),
        ("negative plays", 400, ("POST", "/answer", form(plays=-1))),
        ("not played", 400, ("POST", "/answer", form(plays=0))),
        ("bad judgment", 400, ("POST", "/answer", form(judgment_orange="maybe"))),
        ("consent missing", 400, ("POST", "/start", {"consent": "no"})),
    ]
    for what, expected, (method, path, f) in cases:
        status, _h, _t = me.request(method, path, f)
        assert status == expected, (what, status)
    raw_cases = [
        ("malformed form", 400, b"trial=1&&demo", {"Content-Type": "application/x-www-form-urlencoded"}),
        ("duplicate field", 400, b"trial=1&trial=2", {"Content-Type": "application/x-www-form-urlencoded"}),
        ("not UTF-8", 400, b"trial=\xff\xfe", {"Content-Type": "application/x-www-form-urlencoded"}),
        ("JSON instead of a form", 415, b'{"trial": 1}', {"Content-Type": "application/json"}),
        ("oversized form", 413, b"a=" + b"x" * 100_000, {"Content-Type": "application/x-www-form-urlencoded"}),
    ]
    for what, expected, body, headers in raw_cases:
        status, _h, _t = me.request("POST", "/answer", body=body, headers=headers)
        assert status == expected, (what, status)
    # oversized without a Content-Length (chunked): cut off at the limit while reading
    chunked = (b"POST /answer HTTP/1.1\r\nHost: 127.0.0.1\r\nCookie: " + me.cookie.encode() + b"\r\nContent-Type: "
               b"application/x-www-form-urlencoded\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n"
               + b"".join(b"4000\r\n" + b"a" * 0x4000 + b"\r\n" for _ in range(2)))  # 32 KiB, no end
    assert _raw(server.port, chunked).startswith(b"HTTP/1.1 413")
    anon = Client(server.port)
    assert anon.request("POST", "/answer", form())[0] == 403
    forged = Client(server.port, cookie=me.cookie.split("=")[0] + "=forged-token")
    assert forged.request("POST", "/answer", form())[0] == 403
    for path in ("/static/../store.py", "/static/%2e%2e/store.py", "/static/..%2fstore.py",
                 "/static/%2e%2e%2f%2e%2e%2fcore/world.py", "/static//etc/passwd", "/static/../../../../etc/passwd",
                 "/../../etc/passwd", "/static/study.js%00.py"):
        reply = _raw(server.port, f"GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n".encode())
        status = int(reply.split(b" ", 2)[1])
        assert 400 <= status < 500, (path, reply[:200])
        assert b"def " not in reply and b"root:" not in reply
    assert _raw(server.port, b"NOT HTTP AT ALL\r\n\r\n")[:12] in (b"HTTP/1.1 400", b"")
    rebound = _raw(server.port, b"GET / HTTP/1.1\r\nHost: attacker.example\r\nConnection: close\r\n\r\n")
    assert rebound.startswith(b"HTTP/1.1 400"), rebound[:100]
    # the server is up, the data file valid and unchanged by all of that
    assert server.alive()
    assert Client(server.port).request("GET", "/healthz")[0] == 200
    _check_file(data, sent)
    time.sleep(0.2)
    log = server.text()
    refused = [line for line in log.splitlines() if "refused" in line]
    n_refusals = len(cases) + len(raw_cases) + 1 + 2 + 8 + 1
    assert len(refused) >= n_refusals, "\n".join(refused)
    assert "Traceback" not in log
    # the participant can still go on
    assert me.request("POST", "/answer", form())[0] == 303
    # a second server on the same data folder is refused (it would hand out the same participant ids)
    second = subprocess.run([*script_command("pedirl"), "study", "serve", str(study), "--port", "0", "--data",
                             str(data)], capture_output=True, text=True, timeout=60)
    assert second.returncode == 2 and "another `pedirl study serve` is using this data folder" in second.stderr
    assert server.alive()


def test_reward_question_and_a_full_study(tmp_path: Path, servers: list[StudyServer]) -> None:
    """The "which reward was shown" question end to end; a study at max_participants turns newcomers away."""
    study = make_study(tmp_path, step_ms=10, question="reward", hypotheses=["ooo", "oxo", "xxx"],
                       max_participants=2, trials_per_participant=2, completion_code="PROLIFIC-ABC")
    data = tmp_path / "data"
    server = start_server(study, data, tmp_path / "server.log")
    servers.append(server)
    chosen = {}
    for k in range(2):
        c = Client(server.port)
        start_participant(c)
        status, _h, page = c.request("GET", "/trial")
        assert status == 200 and page.count('name="judgment"') == 3  # one choice per listed hypothesis
        assert "orange safe, purple dangerous, cyan safe" in page  # oxo, described by its colours
        while (trial := current_trial(c)) is not None:
            position, demo = trial
            bad = {"trial": position, "demo": demo, "plays": 1, "time_ms": 5, "judgment": "oox", "confidence": 9}
            assert c.request("POST", "/answer", bad)[0] == 400  # not one of the choices offered
            form = {**bad, "judgment": ["ooo", "oxo", "xxx"][(k + position) % 3], "confidence": 10 * position}
            assert c.request("POST", "/answer", form)[0] == 303
            chosen[(_participant_of(server, c), demo)] = (form["judgment"], form["confidence"])
        status, _h, page = c.request("GET", "/done")
        assert status == 200 and "PROLIFIC-ABC" in page
    late = Client(server.port)
    assert "all the participants it needs" in late.request("GET", "/")[2]
    assert late.request("POST", "/start", {"consent": "yes"})[0] == 409
    judgments = read_judgments(data / "judgments.jsonl", read_demonstrations(data / "demonstrations.jsonl"))
    assert {(j.participant, j.demo): (j.judgment, int(j.confidence)) for j in judgments} == chosen
    assert all(j.question == "reward" and j.feature is None for j in judgments)


def test_listening_beyond_loopback_warns(tmp_path: Path) -> None:
    """--host other than loopback prints the warning first. 192.0.2.1 (TEST-NET-1) is not an address of this
    machine, so nothing is opened: the bind fails with one line and exit 2, and no data folder is left behind."""
    study = make_study(tmp_path)
    out = subprocess.run([*script_command("pedirl"), "study", "serve", str(study), "--host", "192.0.2.1", "--port",
                          "0", "--data", str(tmp_path / "data")], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "opens the study to every machine that can reach this one" in out.stderr
    assert "pedirl study: error: cannot listen on 192.0.2.1:0" in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "data").exists()


def test_recruitment_site_ids(tmp_path: Path, servers: list[StudyServer]) -> None:
    """external_id: PROLIFIC_PID: the site's id travels from the link to participants.jsonl, once per id."""
    study = make_study(tmp_path, external_id="PROLIFIC_PID", trials_per_participant=1)
    data = tmp_path / "data"
    server = start_server(study, data, tmp_path / "server.log")
    servers.append(server)
    c = Client(server.port)
    status, _h, page = c.request("GET", "/?PROLIFIC_PID=5f3a9b")
    assert status == 200 and 'name="external_id" value="5f3a9b"' in page
    assert c.request("GET", "/?PROLIFIC_PID=%3Cscript%3E")[0] == 400
    assert c.request("POST", "/start", {"consent": "yes", "external_id": "bad id!"})[0] == 400
    assert c.request("POST", "/start", {"consent": "yes", "external_id": "5f3a9b"})[0] == 303
    again = Client(server.port)  # the same person in another browser
    assert again.request("POST", "/start", {"consent": "yes", "external_id": "5f3a9b"})[0] == 409
    assert Client(server.port).request("POST", "/start", {"consent": "yes"})[0] == 303  # no id: allowed
    records = [json.loads(line) for line in (data / "participants.jsonl").read_text().splitlines()]
    assert [r.get("external_id") for r in records] == ["5f3a9b", None]
    server.stop()
    server = restart(server)  # the id is remembered across a restart
    servers.append(server)
    assert Client(server.port).request("POST", "/start", {"consent": "yes", "external_id": "5f3a9b"})[0] == 409
