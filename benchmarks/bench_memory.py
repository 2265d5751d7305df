"""Resident memory of planner, observer and recorder over 1,000 episodes back to back at a 1 ms step period.

The target: the RSS of every node after 1,000 episodes must be within 20 MB of its RSS after 100. The baseline
is each node's own RSS after 100 episodes, measured in the same run; the table gives the growth and the
ratio. Also counted: episodes ended, beliefs received against the steps published (none may be missing).

Network safety: LOCALHOST discovery, its own domain id and a temporary ROS_LOG_DIR (benchmarks/_ros_bench.py).
Usage: .venv/bin/python benchmarks/bench_memory.py [--episodes 1000] [--baseline 100]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from _ros_bench import ROOT, bench_environment, start, stop

sys.path.insert(0, str(ROOT))


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for pid {pid}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--baseline", type=int, default=100)
    args = parser.parse_args()
    env = bench_environment()
    import rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray, String

    from pedirl_ros.core.world import load_world

    folder = Path(tempfile.mkdtemp(prefix="pedirl_bench_memory_"))
    bin_dir = Path(sys.executable).parent
    ns = ["--ros-args", "-r", "__ns:=/mem"]
    procs = {
        "recorder": start(env, [str(bin_dir / "pedirl-recorder"), *ns, "-p", f"output:={folder / 'mem.mcap'}"],
                          stderr=open(folder / "recorder.err", "wb")),
        "observer": start(env, [str(bin_dir / "pedirl-observer"), *ns], stderr=open(folder / "observer.err", "wb")),
        "planner": start(env, [str(bin_dir / "pedirl-planner"), *ns, "-p", "step_period:=0.001",
                               "-p", "selection:=sample"], stderr=open(folder / "planner.err", "wb")),
    }
    world = load_world("exp2")
    deep = QoSProfile(depth=50_000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
    rclpy.init()
    node = rclpy.create_node("bench_memory")
    ends: list[dict] = []
    beliefs = [0]
    node.create_subscription(String, "/mem/episode", lambda m: ends.append(json.loads(m.data))
                             if '"end"' in m.data else None, deep)
    node.create_subscription(Float64MultiArray, "/mem/belief", lambda m: beliefs.__setitem__(0, beliefs[0] + 1),
                             deep)
    reward = node.create_publisher(String, "/mem/reward", deep)

    def spin_until(condition, seconds: float, what: str) -> None:
        deadline = time.monotonic() + seconds
        while not condition():
            for name, p in procs.items():
                if p.poll() is not None:
                    raise SystemExit(f"bench_memory: {name} exited with {p.returncode} (logs in {folder})")
            if time.monotonic() > deadline:
                raise SystemExit(f"bench_memory: timed out waiting for {what} (logs in {folder})")
            rclpy.spin_once(node, timeout_sec=0.05)

    def steps() -> int:
        return sum(e["n_steps"] for e in ends)

    try:
        spin_until(lambda: reward.get_subscription_count() >= 2 and node.count_subscribers("/mem/pose") >= 2,
                   120, "discovery")
        t_end = time.monotonic() + 2.0
        spin_until(lambda: time.monotonic() > t_end, 10, "margin")
        rss = {}
        started = time.monotonic()
        for target in (args.baseline, args.episodes):
            while len(ends) < target:
                batch = min(100, target - len(ends))
                first = len(ends)
                for k in range(batch):
                    reward.publish(String(data=world.hypotheses[(first + k) % world.n_hypotheses]))
                spin_until(lambda first=first, batch=batch: len(ends) >= first + batch and beliefs[0] >= steps(),
                           600, f"episodes {first + 1}..{first + batch}")
            settle = time.monotonic() + 0.5
            spin_until(lambda settle=settle: time.monotonic() > settle, 5, "the last messages")
            rss[target] = {name: rss_mb(p.pid) for name, p in procs.items()}
        elapsed = time.monotonic() - started
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        codes = {name: stop(p, 60) for name, p in procs.items()}
    b, e = args.baseline, args.episodes
    print(f"{e} episodes ({steps()} steps, {beliefs[0]} beliefs received, {steps() - beliefs[0]} missing) at a "
          f"1 ms step period in {elapsed:.1f} s; exit codes {codes}")
    print(f"{'node':<10} {'RSS @' + str(b) + ' (MB)':>14} {'RSS @' + str(e) + ' (MB)':>15} {'growth (MB)':>12} "
          f"{'ratio':>7}")
    for name in procs:
        r0, r1 = rss[b][name], rss[e][name]
        print(f"{name:<10} {r0:>14.1f} {r1:>15.1f} {r1 - r0:>12.1f} {r1 / r0:>7.3f}")
    worst = max(rss[e][n] - rss[b][n] for n in procs)
    print(f"largest growth {worst:.1f} MB (limit 20 MB): {'ok' if worst < 20 else 'TOO MUCH'}")
    return 0 if worst < 20 and steps() == beliefs[0] else 1


if __name__ == "__main__":
    sys.exit(main())
