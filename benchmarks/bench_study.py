"""Response times of `pedirl study serve` with many participants at once, over loopback.

    .venv/bin/python benchmarks/bench_study.py [--participants 50] [--think-ms 100]

Starts the server on 127.0.0.1 (an ephemeral port, a temporary data folder) with a copy of the example
study, then runs the participants as threads, each a whole session (consent page, start, instructions,
script, every trial page and answer, completion code) on its own keep-alive connection. Two scenarios:
"burst" (every request as soon as the last one returned: all participants hammer the server at once) and
"paced" (a random think time of 0..2x --think-ms before each request; real participants watch an
animation and think for seconds). Baseline, from the same run and the same concurrency: GET /healthz,
which does no work, i.e. the floor of the server stack (uvicorn + Starlette) on this machine. Every
answer is checked in the judgments file afterwards.
"""

from __future__ import annotations

import argparse
import os
import random
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "test"))

from support.study_support import Client, answer_form, current_trial, make_study, start_participant, start_server

from pedirl_ros.core.judgments import read_judgments

FEATURES = ("orange", "purple", "cyan")


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(q * (len(s) - 1) + 0.5))] * 1e3


def run(n: int, think_ms: float, port: int, processes: int = 1) -> tuple[dict[str, list[float]], int, float]:
    """n participants over `processes` client processes (threads within each; fewer threads per process
    means less of the clients' own GIL contention in the measured times)."""
    if processes <= 1:
        return _run_threads(list(range(n)), think_ms, port, None)
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    barrier = ctx.Barrier(processes)
    queue = ctx.Queue()
    workers = [ctx.Process(target=_worker, args=(list(range(k, n, processes)), think_ms, port, barrier, queue))
               for k in range(processes)]
    t0 = time.perf_counter()
    for w in workers:
        w.start()
    parts = [queue.get(timeout=600) for _ in workers]
    wall = time.perf_counter() - t0
    for w in workers:
        w.join(60)
    failed = [p for p in parts if isinstance(p, str)]
    if failed:
        raise RuntimeError(failed[0])
    kinds: dict[str, list[float]] = {"page": [], "answer": [], "healthz": []}
    for part, _answered, _wall in parts:
        for k, v in part.items():
            kinds[k] += v
    return kinds, sum(p[1] for p in parts), wall


def _worker(ids: list[int], think_ms: float, port: int, barrier, queue) -> None:
    try:
        queue.put(_run_threads(ids, think_ms, port, barrier))
    except BaseException as exc:
        queue.put(f"{type(exc).__name__}: {exc}")


def _run_threads(ids: list[int], think_ms: float, port: int, outer) -> tuple[dict[str, list[float]], int, float]:
    n = len(ids)
    kinds: dict[str, list[float]] = {"page": [], "answer": [], "healthz": []}
    lock = threading.Lock()
    errors: list[BaseException] = []
    answered = [0]
    barrier = threading.Barrier(n, action=(lambda: outer.wait(60)) if outer is not None else None)

    def session(i: int) -> None:
        rng = random.Random(i)
        c = Client(port)
        probe = Client(port)

        def pause() -> None:
            if think_ms:
                time.sleep(rng.uniform(0, 2 * think_ms) / 1e3)

        def timed(kind: str, client: Client, *args, **kw):
            t0 = time.perf_counter()
            out = client.request(*args, **kw)
            with lock:
                kinds[kind].append(time.perf_counter() - t0)
            return out

        try:
            barrier.wait(60)
            for path in ("/", None, "/instructions", "/static/study.js", "/static/study.css"):
                pause()
                if path is None:
                    t0 = time.perf_counter()
                    start_participant(c)
                    with lock:
                        kinds["answer"].append(time.perf_counter() - t0)
                else:
                    timed("page", c, "GET", path)
                timed("healthz", probe, "GET", "/healthz")
            while True:
                pause()
                t0 = time.perf_counter()
                trial = current_trial(c)
                with lock:
                    kinds["page"].append(time.perf_counter() - t0)
                if trial is None:
                    break
                pause()
                answers = {f: (rng.choice(("safe", "dangerous")), rng.randint(0, 100)) for f in FEATURES}
                status, _h, _t = timed("answer", c, "POST", "/answer", answer_form(*trial, answers))
                assert status == 303, status
                with lock:
                    answered[0] += 1
                timed("healthz", probe, "GET", "/healthz")
            timed("page", c, "GET", "/done")
        except BaseException as exc:
            errors.append(exc)
        finally:
            c.close()
            probe.close()

    threads = [threading.Thread(target=session, args=(i,)) for i in ids]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join(300)
    if errors:
        raise errors[0]
    return kinds, answered[0], time.perf_counter() - t0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--participants", type=int, default=50)
    parser.add_argument("--think-ms", type=float, default=100.0, help="mean think time of the paced scenario")
    parser.add_argument("--client-processes", type=int, default=5, help="client processes (default 5)")
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} on {os.cpu_count()} cores")
    header = (f"{'scenario':8} {'requests':>8} {'wall s':>7} | {'answer p50':>10} {'p99 ms':>7} | {'page p50':>8} "
              f"{'p99 ms':>7} | {'baseline /healthz p50':>21} {'p99 ms':>7} | {'server CPU ms/request':>21}")
    rows = []
    for scenario, think in (("burst", 0.0), ("paced", args.think_ms)):
        with tempfile.TemporaryDirectory(prefix="pedirl_bench_study_") as tmp:
            tmp_path = Path(tmp)
            server = start_server(make_study(tmp_path, step_ms=10), tmp_path / "data", tmp_path / "server.log")
            try:
                cpu0 = _cpu_s(server.popen.pid)
                kinds, answered, wall = run(args.participants, think, server.port, args.client_processes)
                cpu = _cpu_s(server.popen.pid) - cpu0
            finally:
                server.stop()
            n_judgments = len(read_judgments(tmp_path / "data" / "judgments.jsonl"))
            assert n_judgments == 3 * answered == 3 * 4 * args.participants, (n_judgments, answered)
            n_req = sum(len(v) for v in kinds.values())
            rows.append(f"{scenario:8} {n_req:8d} {wall:7.2f} | {_pct(kinds['answer'], 0.5):10.1f} "
                        f"{_pct(kinds['answer'], 0.99):7.1f} | {_pct(kinds['page'], 0.5):8.1f} "
                        f"{_pct(kinds['page'], 0.99):7.1f} | {_pct(kinds['healthz'], 0.5):21.1f} "
                        f"{_pct(kinds['healthz'], 0.99):7.1f} | {cpu / n_req * 1e3:21.2f}")
    print(f"{args.participants} participants at once ({args.client_processes} client processes), 4 trials each "
          "(answers include the fsync; every answer found in judgments.jsonl);\nresponse times as the clients see "
          "them; server CPU = the server process's user + system time over all requests")
    print(header)
    print("-" * len(header))
    for r in rows:
        print(r)
    return 0


if __name__ == "__main__":
    sys.exit(main())
