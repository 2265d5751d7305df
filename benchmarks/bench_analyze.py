"""Benchmark: `pedirl analyze` on synthetic recordings of 100, 1,000 and 4,000 episodes (figures excluded).

Recordings follow the topic contract (show/ and do/ interleaved, queued rewards) and are written with the
recorder's BagWriter (pedirl_ros.bag.synthetic). Each measurement (writing included) runs in a fresh child
process, so that its peak resident memory (ru_maxrss) is its own. Baselines measured in the same run:
- "read": our reader + hand-written CDR decoding of every contract message, no analysis (the I/O floor);
- "mcap_ros2": the same messages decoded with mcap_ros2's generic dynamic decoder instead;
- "scan": our reader alone, no decoding (how much of "read" is the reader).
Target: 1,000 episodes in < 20 s; analyze within 2x of "read"; peak memory that does not grow with the
number of episodes beyond the table (compare the RSS column across sizes). With --repeat N the three are
run N times in turn (paired) and the medians printed; analyze/read is given for wall time and for CPU
time (user + system of the child), which other jobs on a loaded machine disturb less.

    .venv/bin/python benchmarks/bench_analyze.py [--sizes 100 1000 4000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pedirl_ros.analysis.tables import format_table  # noqa: E402

TARGET_S = 20.0


def child(kind: str, path: str) -> None:
    """Run one measurement and print JSON: seconds and peak RSS (MiB)."""
    import numpy as np  # imported before the clock starts, like the CLI's own imports

    from pedirl_ros.bag import cdr
    from pedirl_ros.bag.reader import BagReader

    start, cpu_start = time.perf_counter(), time.process_time()
    extra: dict = {}
    if kind.startswith("write="):
        from pedirl_ros.bag.synthetic import write_synthetic
        from pedirl_ros.core.world import load_world

        n = int(kind.split("=")[1])
        write_synthetic(path, load_world("exp2"), n, np.random.default_rng(n), reward_batch=4)
    elif kind == "read":
        n = 0
        for m in BagReader(path).messages():
            leaf = m.topic.rsplit("/", 1)[-1]
            if leaf == "pose":
                cdr.decode_pose_stamped(m.data)
            elif leaf == "belief":
                cdr.decode_float64_multiarray(m.data)
            elif leaf in ("reward", "episode", "estimate", "hypotheses", "status"):
                cdr.decode_string(m.data)
            n += 1
        extra["messages"] = n
    elif kind == "scan":
        extra["messages"] = sum(1 for _ in BagReader(path).messages())
    elif kind == "mcap_ros2":
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory

        n = 0
        with open(path, "rb") as f:
            for _ in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
                n += 1
        extra["messages"] = n
    elif kind == "analyze":
        from pedirl_ros.analysis.analyze import AnalyzeOptions, analyze_recordings

        out = tempfile.mkdtemp(prefix="pedirl_bench_analyze_")
        result = analyze_recordings(AnalyzeOptions(bags=[path], output=out))
        extra["episodes"] = len(result.rows)
        extra["table_kib"] = sum(sum(sys.getsizeof(c) for c in r) + sys.getsizeof(r) for r in result.rows) / 1024
        extra["belief_failures"] = result.belief_failures
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"seconds": seconds, "cpu_s": cpu, "rss_mib": rss, **extra}))


def measure(kind: str, path: Path) -> dict:
    done = subprocess.run([sys.executable, __file__, "--child", kind, str(path)], capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 4000])
    parser.add_argument("--repeat", type=int, default=1, help="paired runs per size (medians are printed)")
    parser.add_argument("--child", nargs=2, metavar=("KIND", "PATH"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(*args.child)
        return

    # Recordings are written in child processes too: a child's ru_maxrss counts the parent's memory at
    # fork time, so the parent must stay small for the RSS column to be the analysis's own.
    folder = Path(tempfile.mkdtemp(prefix="pedirl_bench_bags_"))
    rows = []
    results = {}
    for n in args.sizes:
        path = folder / f"synthetic_{n}.mcap"
        build_s = measure(f"write={n}", path)["seconds"]
        runs: dict[str, list[dict]] = {"scan": [], "read": [], "mcap_ros2": [], "analyze": []}
        for _ in range(max(1, args.repeat)):
            for kind, got in runs.items():
                got.append(measure(kind, path))
        scan, read, generic, analysis = ({k: statistics.median(r[k] for r in runs[kind]) if k in ("seconds", "cpu_s")
                                          else runs[kind][0][k] for k in runs[kind][0]} for kind in runs)
        results[n] = analysis
        analysis["vs_read"] = analysis["seconds"] / read["seconds"]
        analysis["vs_read_cpu"] = analysis["cpu_s"] / read["cpu_s"]
        ratios = [a["seconds"] / r["seconds"] for a, r in zip(runs["analyze"], runs["read"], strict=True)]
        rows.append([
            n, read["messages"], f"{path.stat().st_size / 2**20:.2f}", f"{build_s:.2f}", f"{scan['seconds']:.2f}",
            f"{read['seconds']:.2f}", f"{generic['seconds']:.2f}", f"{analysis['seconds']:.2f}",
            f"{1000 * analysis['seconds'] / n:.2f}",
            f"{statistics.median(ratios):.1f} ({min(ratios):.1f}-{max(ratios):.1f})",
            f"{analysis['cpu_s'] / read['cpu_s']:.1f} ({read['cpu_s']:.2f} / {analysis['cpu_s']:.2f} s)",
            f"{analysis['rss_mib']:.0f}", f"{analysis['table_kib']:.0f}", analysis["belief_failures"],
        ])
    print(format_table(
        ["episodes", "messages", "file_MiB", "write_s", "scan_s", "read_s", "mcap_ros2_s", "analyze_s", "ms/episode",
         "analyze/read wall (range)", "analyze/read CPU (read / analyze)", "peak_RSS_MiB", "table_KiB",
         "belief>1e-9"], rows))
    if 1000 in results:
        verdict = "PASS" if results[1000]["seconds"] < TARGET_S else "FAIL"
        print(f"\n1,000 episodes analysed in {results[1000]['seconds']:.2f} s (target < {TARGET_S:g} s): {verdict}")
    sizes = sorted(results)
    big = results[sizes[-1]]
    print(f"analyze / read at {sizes[-1]:,} episodes: {big['vs_read_cpu']:.1f}x CPU, {big['vs_read']:.1f}x wall "
          f"(target within 2x, CPU): {'PASS' if big['vs_read_cpu'] <= 2 else 'FAIL'}")
    if len(sizes) > 1:
        lo, hi = sizes[0], sizes[-1]
        growth = results[hi]["rss_mib"] - results[lo]["rss_mib"]
        table = (results[hi]["table_kib"] - results[lo]["table_kib"]) / 1024
        print(f"peak RSS from {lo} to {hi} episodes: {growth:+.1f} MiB (the table itself: {table:+.1f} MiB)")


if __name__ == "__main__":
    main()
