"""Observer on a robot's odometry: CPU per nav_msgs/Odometry message at 100 Hz, and cell-entry -> belief latency.

This process publishes Odometry at `--rate` Hz (best effort, as robot drivers do) of a robot shuttling
across the boundary between two free cells of exp2 (a cell entry every 0.2 s, dwelling in between, noise
0.03 m). Two subscribers run in turn (the relay three ways), each its own process, on the same stream:

- relay (baseline): a bare rclpy subscription (raw bytes, as the observer takes a robot's stream) that
  answers each message that enters a cell (the driver marks them in child_frame_id) with an empty
  Float64MultiArray: the cost of receiving 100 Hz odometry and of the same number of replies, two hops
  through rclpy and Fast DDS; spun by rclpy's default SingleThreadedExecutor (`relay`) and by
  its events executor (`relay-events`), and taken raw on a hand-driven wait set of that one subscription,
  no executor at all (`relay-loop`: as the observer's own thread takes a robot's stream, waiting without a
  timeout to speak of; the fastest plain subscriber here);
- observer: `pedirl-observer` with pose_type odometry, pose_qos best_effort (no planner: robot-driven): its
  thread for the stream as relay-loop, and the events executor for the rest of the node.

CPU: the subscriber process's user + system time over the streaming window (from /proc), as % of one
core and per message. Latency: publish of the message that enters a cell -> its belief received here (for
the relay: every message -> its answer). Target: observer < 2 % of one core at 100 Hz, p99 < 5 ms quiet.

    .venv/bin/python benchmarks/bench_observer_odometry.py [--seconds 40] [--rate 100]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import threading
import time

from _ros_bench import ROOT, bench_environment, percentile, start, stop

SENSOR_DEPTH = 10


def relay(mode: str) -> int:
    """Child mode: answer each marked Odometry with an empty Float64MultiArray on `belief` (no inference);
    mode `events`: spun by rclpy's events executor; `single`: by rclpy.spin's SingleThreadedExecutor;
    `loop`: no executor, a hand-driven wait set on the one subscription, every queued message taken raw
    (SIGINT: rclpy's handler shuts the context down; the loop ends within the wait)."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray

    try:
        with rclpy.init():
            node = rclpy.create_node("relay", namespace="/bench")
            pub = node.create_publisher(Float64MultiArray, "belief", 1000)
            qos = QoSProfile(depth=SENSOR_DEPTH, reliability=ReliabilityPolicy.BEST_EFFORT)
            reply = Float64MultiArray()

            def on_raw(data: bytes) -> None:
                if b"entry" in data[:64]:  # child_frame_id: right after the header
                    pub.publish(reply)

            subscription = node.create_subscription(Odometry, "pose", on_raw, qos, raw=True)
            if mode == "loop":
                from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

                wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
                handle = subscription.handle
                take = handle.take_message
                while rclpy.ok():
                    wait_set.clear_entities()
                    wait_set.add_subscription(handle)
                    wait_set.wait(1_000_000_000)  # 1 s: a wake-up a second, as the observer's run_node
                    with handle:
                        taken = take(Odometry, True)
                        while taken is not None:
                            on_raw(taken[0])
                            taken = take(Odometry, True)
            elif mode == "events":
                from rclpy.experimental import EventsExecutor

                executor = EventsExecutor()
                executor.add_node(node)
                while rclpy.ok():  # spin_once, as run_node spins the observer
                    executor.spin_once(timeout_sec=0.1)
            else:
                rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    return 0


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of a process so far."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def positions(rate: float, seconds: float, seed: int = 1):
    """(x, y) of the shuttling robot at each tick, and which ticks enter a cell (core pipeline, exp2)."""
    import numpy as np

    from pedirl_ros.core.observation import CellTracker, Sample
    from pedirl_ros.core.world import GridFrame, load_world

    world = load_world("exp2")
    sx, sy = world.cell(world.start)
    rng = np.random.default_rng(seed)
    n = int(rate * seconds)
    xs = [sx + 1.0 + 0.55 * math.sin(2 * math.pi * k / (0.4 * rate)) + rng.normal(0, 0.03) for k in range(n)]
    ys = [sy + 0.5 + rng.normal(0, 0.03) for _ in range(n)]
    tracker = CellTracker(world, GridFrame(1.0))
    entries = [bool(tracker.feed(Sample(x, y)).steps) for x, y in zip(xs, ys, strict=True)]
    return list(zip(xs, ys, strict=True)), entries


def measure(label: str, env: dict[str, str], command: list[str], rate: float, seconds: float):
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64MultiArray, String

    points, entries = positions(rate, seconds)
    child = start(env, command)
    context = rclpy.Context()
    rclpy.init(context=context)
    received: list[int] = []
    steps: list[int] = []
    try:
        node = rclpy.create_node("bench_driver", namespace="/bench", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        stream = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(Float64MultiArray, "belief", lambda _m: received.append(time.perf_counter_ns()),
                                 stream)
        node.create_subscription(String, "estimate", lambda m: steps.append(json.loads(m.data)["step"]), stream)
        pub = node.create_publisher(Odometry, "pose", QoSProfile(depth=SENSOR_DEPTH,
                                                                 reliability=ReliabilityPolicy.BEST_EFFORT))
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() < 1 or node.count_publishers("/bench/belief") < 1:
            if time.monotonic() > deadline:
                raise SystemExit(f"{label}: no match after 60 s")
            executor.spin_once(timeout_sec=0.05)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        time.sleep(2.0)  # discovery settles
        sent: list[int] = []
        msg = Odometry()
        msg.header.frame_id = "map"
        msg.child_frame_id = "base_link"
        msg.pose.pose.orientation.w = 1.0
        period = 1.0 / rate
        cpu0, wall0 = cpu_seconds(child.pid), time.monotonic()
        t_next = time.monotonic()
        for (x, y), entry in zip(points, entries, strict=True):
            msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
            msg.child_frame_id = "entry" if entry else "base_link"
            now_ns = time.time_ns()
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now_ns, 1_000_000_000)
            sent.append(time.perf_counter_ns())
            pub.publish(msg)
            t_next += period
            time.sleep(max(0.0, t_next - time.monotonic()))
        time.sleep(1.0)
        cpu1, wall1 = cpu_seconds(child.pid), time.monotonic()
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        stop(child)
    cpu = cpu1 - cpu0
    wall = wall1 - wall0
    entered = [t for t, e in zip(sent, entries, strict=True) if e]  # belief k follows entry k
    if label.startswith("relay"):
        pairs = list(zip(entered, received, strict=False))
    else:
        pairs = [(entered[k - 1], r) for k, r in zip(steps, received, strict=False) if 0 < k <= len(entered)]
    latencies = [(r - s) / 1e6 for s, r in pairs]
    return cpu, wall, len(points), latencies, len(received)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=40.0)
    parser.add_argument("--rate", type=float, default=100.0)
    parser.add_argument("--relay", choices=("single", "events", "loop"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.relay:
        return relay(args.relay)
    env = bench_environment()
    observer_cmd = [sys.executable, "-m", "pedirl_ros.nodes.observer", "--ros-args", "-r", "__ns:=/bench",
                    "-p", "pose_type:=odometry", "-p", "pose_qos:=best_effort"]
    relay_cmd = [sys.executable, str(ROOT / "benchmarks" / "bench_observer_odometry.py"), "--relay"]
    print(f"Odometry at {args.rate:g} Hz for {args.seconds:g} s, best effort; load: {os.getloadavg()[0]:.2f}")
    print(f"{'subscriber':<24} {'msgs':>6} {'CPU %core':>10} {'us/msg':>8} {'replies':>8} {'p50 ms':>8} "
          f"{'p99 ms':>8} {'max ms':>8}")
    rows = {}
    for label, cmd in (("relay", [*relay_cmd, "single"]), ("relay-events", [*relay_cmd, "events"]),
                       ("relay-loop", [*relay_cmd, "loop"]), ("observer", observer_cmd)):
        cpu, wall, n, lat, n_replies = measure(label, env, cmd, args.rate, args.seconds)
        rows[label] = (cpu, wall, n, lat)
        print(f"{label + (' (baseline)' if label.startswith('relay') else ''):<24} {n:>6} {100 * cpu / wall:>10.2f} "
              f"{1e6 * cpu / n:>8.0f} {n_replies:>8} {percentile(lat, 50):>8.3f} {percentile(lat, 99):>8.3f} "
              f"{max(lat):>8.3f}")
    cpu, wall, n, lat = rows["observer"]
    print(f"targets: CPU < 2 % of one core: {'met' if 100 * cpu / wall < 2 else 'NOT met'} "
          f"({100 * cpu / wall:.2f} %); p99 < 5 ms: {'met' if percentile(lat, 99) < 5 else 'NOT met'} "
          f"({percentile(lat, 99):.3f} ms); load after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
