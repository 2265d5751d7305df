"""Observer end to end: publish a pose in this process, receive the belief from the observer process.

One pose in flight at a time, 2,000 steps (the demonstrator shuttles between two adjacent free cells), p50
and p99 of pose-publish -> belief-received. Baseline in the same run: a bare relay process that answers
each pose with an empty Float64MultiArray (the cost of two hops through rclpy and Fast DDS). Target: p99 < 5 ms.

    .venv/bin/python benchmarks/bench_observer_latency.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from _ros_bench import ROOT, bench_environment, percentile, start, stop

STREAM_DEPTH = 1000


def relay() -> int:
    """Child mode: answer every `pose` with a `belief` (no inference): the transport baseline."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import ExternalShutdownException
    from std_msgs.msg import Float64MultiArray

    try:
        with rclpy.init():
            node = rclpy.create_node("relay", namespace="/bench")
            pub = node.create_publisher(Float64MultiArray, "belief", STREAM_DEPTH)
            node.create_subscription(PoseStamped, "pose", lambda _m: pub.publish(Float64MultiArray()), STREAM_DEPTH)
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def measure(steps: int, label: str, env: dict[str, str], command: list[str]) -> list[float]:
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray, String

    from pedirl_ros.core.world import GridFrame, load_world
    from pedirl_ros.nodes.conversions import cell_pose

    world = load_world("exp2")
    sx, sy = world.cell(world.start)
    cells = [(sx, sy), (sx + 1, sy)]
    child = start(env, command)
    qos = QoSProfile(depth=STREAM_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
    latencies: list[float] = []
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("bench_driver", namespace="/bench", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        received = [0]
        node.create_subscription(Float64MultiArray, "belief", lambda _m: received.__setitem__(0, received[0] + 1), qos)
        pub_pose = node.create_publisher(PoseStamped, "pose", qos)
        pub_episode = node.create_publisher(String, "episode", qos)
        deadline = time.monotonic() + 60
        while pub_pose.get_subscription_count() < 1 or node.count_publishers("/bench/belief") < 1:
            if time.monotonic() > deadline:
                raise SystemExit(f"{label}: no match after 60 s")
            executor.spin_once(timeout_sec=0.05)
        if label == "observer":
            while pub_episode.get_subscription_count() < 1:
                executor.spin_once(timeout_sec=0.05)
            pub_episode.publish(String(data=json.dumps({"event": "start", "episode": 1})))
            executor.spin_once(timeout_sec=0.5)
        msg = PoseStamped()
        msg.header.frame_id = "map"
        warmup = 50
        for i in range(steps + warmup + 1):
            msg.pose = cell_pose(cells[i % 2], GridFrame(1.0))
            msg.header.stamp.sec = i + 1
            before = received[0]
            t0 = time.perf_counter_ns()
            pub_pose.publish(msg)
            if label == "observer" and i == 0:
                executor.spin_once(timeout_sec=0.05)  # the start pose gives no belief
                continue
            while received[0] == before:
                executor.spin_once(timeout_sec=1.0)
            if i > warmup:
                latencies.append((time.perf_counter_ns() - t0) / 1e6)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        stop(child)
    return latencies


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--relay", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.relay:
        return relay()
    env = bench_environment()
    observer_cmd = [sys.executable, "-m", "pedirl_ros.nodes.observer", "--ros-args", "-r", "__ns:=/bench"]
    relay_cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_observer_latency.py"), "--relay"]
    rows = []
    results = {}
    for label, cmd in (("relay (baseline)", relay_cmd), ("observer", observer_cmd)):
        lat = measure(args.steps, label.split()[0], env, cmd)
        results[label] = lat
        rows.append((label, len(lat), percentile(lat, 50), percentile(lat, 99), max(lat)))
    base50, base99 = rows[0][2], rows[0][3]
    print(f"observer end to end, {args.steps} steps, one pose in flight (ms)")
    print(f"{'process':<18} {'steps':>6} {'p50':>8} {'p99':>8} {'max':>8} {'p50/base':>9} {'p99/base':>9}")
    for label, n, p50, p99, top in rows:
        print(f"{label:<18} {n:>6} {p50:>8.3f} {p99:>8.3f} {top:>8.3f} {p50 / base50:>9.2f} {p99 / base99:>9.2f}")
    p99 = rows[1][3]
    print(f"target p99 < 5 ms: {'met' if p99 < 5 else 'NOT met'} ({p99:.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
