"""Recorder throughput: the largest PoseStamped rate from another process recorded for 10 s with no loss.

For each rate (ascending), a publisher process sends PoseStamped at that rate for --seconds (reliable,
keep last 1000, paced in 0.5 ms slices) to (a) a raw rclpy subscription that only counts, one message per
callback; (b) the same subscription draining its queue in the callback, the recorder's technique without
the writing: the fastest plain subscriber we know, so the ceiling; (c) the recorder node, whose file is then
counted from its summary. A rate is lossless when every published message arrived. The recorder is
reported as a fraction of the ceiling. Targets: >= 5,000 msg/s and >= 80% of the ceiling.

    .venv/bin/python benchmarks/bench_recorder.py [--seconds 10] [--rates 2000,5000,...]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _ros_bench import ROOT, bench_environment, start, stop

TOPIC = "/bench/pose"
SCRIPT = str(ROOT / "benchmarks" / "bench_recorder.py")


def _qos(depth: int = 1000):
    """Reliable keep-last: depth 1000 for the publisher (the contract's stream QoS), the recorder's
    subscription depth for the counting subscription (the same as the recorder's, to compare like with like)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def publisher(rate: int, seconds: float) -> int:
    """Child mode: wait for one subscriber, publish `rate` msg/s for `seconds`, linger for acks, print the count."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy._rclpy_pybind11 import RCLError

    with rclpy.init():
        node = rclpy.create_node("bench_publisher")
        pub = node.create_publisher(PoseStamped, TOPIC, _qos())
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                print("0 0.0", flush=True)
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        time.sleep(0.5)
        msg = PoseStamped()
        msg.header.frame_id = "map"
        sent = 0
        t0 = time.perf_counter()
        end = t0 + seconds
        while True:
            now = time.perf_counter()
            if now >= end:
                break
            due = int((now - t0) * rate)
            while sent < due:
                msg.pose.position.x = float(sent)
                try:
                    pub.publish(msg)
                except RCLError:  # writer history full of unacknowledged samples: the receiver lags
                    pass  # counted as sent (attempted) and not received: a loss
                sent += 1
            time.sleep(0.0005)
        elapsed = time.perf_counter() - t0
        linger = time.monotonic() + 3.0
        while time.monotonic() < linger:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f"{sent} {elapsed:.3f}", flush=True)
        node.destroy_node()
    return 0


def counter(drain: bool) -> int:
    """Child mode: count messages until SIGINT, then print the count. A raw subscription (the CDR bytes are
    not deserialised: the recorder does not deserialise either). `drain`: also take every waiting message
    in the callback, as the recorder does, the fastest plain subscriber we know (the ceiling); else one
    message per callback (the executor's pace)."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.executors import ExternalShutdownException

    from pedirl_ros.nodes.recorder import DRAIN_LIMIT, SUBSCRIPTION_DEPTH

    count = [0]
    holder: list = []
    try:
        with rclpy.init():
            node = rclpy.create_node("bench_counter")

            def on_message(_data: bytes) -> None:
                count[0] += 1
                if not drain:
                    return
                n = 1
                handle = holder[0].handle
                with handle:
                    while n < DRAIN_LIMIT and handle.take_message(PoseStamped, True) is not None:
                        n += 1
                count[0] += n - 1

            holder.append(node.create_subscription(PoseStamped, TOPIC, on_message, _qos(SUBSCRIPTION_DEPTH),
                                                   raw=True))
            rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(count[0], flush=True)
    return 0


def trial(env: dict[str, str], receiver: str, rate: int, seconds: float, folder: Path) -> tuple[int, int, float]:
    """(published, received, achieved publish rate) for one receiver at one rate."""
    bag = folder / f"rec_{rate}_{time.monotonic_ns()}.mcap"
    if receiver in ("counter", "drain"):
        cmd = [sys.executable, SCRIPT, "--counter"] + (["--drain"] if receiver == "drain" else [])
    else:
        cmd = [sys.executable, "-m", "pedirl_ros.nodes.recorder", "--ros-args", "-p", f"output:={bag}",
               "-p", f"topics:=['{TOPIC}']", "-p", "compression:=zstd"]
    recv = start(env, cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    err_path = folder / "publisher.err"
    with err_path.open("w") as err:
        pub = start(env, [sys.executable, SCRIPT, "--publish", str(rate), str(seconds)],
                    stdout=subprocess.PIPE, stderr=err, text=True)
        out, _ = pub.communicate(timeout=seconds + 120)
    stop(recv)
    if len(out.split()) != 2:
        raise RuntimeError(f"publisher failed (exit {pub.returncode}): {err_path.read_text()[-500:]}")
    sent, elapsed = out.split()
    if receiver in ("counter", "drain"):
        received = int(recv.stdout.read().split()[-1])
    else:
        from mcap.reader import make_reader

        with bag.open("rb") as f:
            received = make_reader(f).get_summary().statistics.message_count
        bag.unlink()
    return int(sent), received, int(sent) / float(elapsed)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--rates", default="500,1000,2000,3000,5000,8000,12000,16000,24000,32000")
    parser.add_argument("--publish", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--counter", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--drain", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        return publisher(int(args.publish[0]), float(args.publish[1]))
    if args.counter:
        return counter(args.drain)
    env = bench_environment()
    folder = Path(tempfile.mkdtemp(prefix="pedirl_bench_rec_"))
    rates = [int(r) for r in args.rates.split(",")]
    receivers = ("counter", "drain", "recorder")
    best = dict.fromkeys(receivers, 0)
    lost_at: dict[str, int | None] = dict.fromkeys(receivers, None)
    print(f"PoseStamped from another process for {args.seconds:g} s, reliable (publisher keep-last 1000)")
    print(f"{'target/s':>9} {'receiver':<9} {'sent':>8} {'received':>9} {'achieved/s':>11} {'lossless':>9}")
    for rate in rates:
        for receiver in receivers:
            if lost_at[receiver] is not None:
                continue
            try:
                sent, received, achieved = trial(env, receiver, rate, args.seconds, folder)
            except RuntimeError as exc:  # a publisher that died on a loaded machine: try once more
                print(f"  ({exc}; retrying)", flush=True)
                sent, received, achieved = trial(env, receiver, rate, args.seconds, folder)
            ok = received == sent
            print(f"{rate:>9} {receiver:<9} {sent:>8} {received:>9} {achieved:>11.0f} {'yes' if ok else 'NO':>9}",
                  flush=True)
            if ok:
                best[receiver] = max(best[receiver], int(achieved))
            else:
                lost_at[receiver] = rate
        if all(v is not None for v in lost_at.values()):
            break
    recorder = best["recorder"]
    print()
    print(f"{'receiver':<34} {'max lossless msg/s':>19} {'recorder / it':>14}")
    for key, label in (("counter", "raw subscription, one per callback"),
                       ("drain", "raw subscription, draining (ceiling)"), ("recorder", "recorder")):
        ratio = recorder / best[key] if best[key] else float("nan")
        more = "" if lost_at[key] is not None else "  (no loss at the highest rate: at least)"
        print(f"{label:<34} {best[key]:>19} {ratio:>14.2f}{more}")
    if best["drain"]:
        ratio = recorder / best["drain"]
        versus = f">= 80% of the ceiling {'met' if ratio >= 0.8 else 'NOT met'} ({ratio:.2f})"
    else:
        versus = "ceiling not measured (the draining subscription lost at the lowest rate; add lower --rates)"
    print(f"targets: >= 5000 msg/s {'met' if recorder >= 5000 else 'NOT met'}; {versus}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
