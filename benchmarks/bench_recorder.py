"""Recorder throughput: the largest PoseStamped rate from another process recorded with no loss, against the
fastest plain subscriber we can write (the ceiling), in the same run.

A publisher process sends PoseStamped at a rate for --seconds (reliable, keep last 1000, the serialized
message published raw, paced in 0.5 ms slices, then 3 s of lingering for acknowledgements) to one receiver
process at a time:

- ``callback``: an rclpy executor, a raw subscription, one message per callback (rclpy's default pace);
- ``drain``: the same, the callback taking every queued message (the recorder's technique);
- ``events``: the same draining callback on rclpy's events executor;
- ``waitset``: no executor: a wait set of the one subscription driven by hand, then take until empty;
- ``ctypes``: the same wait set, taking with ``rcl_take_serialized_message`` into one reused buffer (no
  Python object per message at all);
- ``recorder``: the recorder node writing an MCAP file (zstd), counted from the file's summary.

Every receiver subscribes raw, reliable, keep last with the recorder's depth, and on SIGINT takes what is
still queued before counting (the recorder does too). A rate is lossless when every published message
arrived. Each receiver's largest lossless rate is searched: the --rates ladder (every receiver at each rate
in turn, paired; past its top in steps of 1.5x while a receiver is lossless and the publisher reaches the
rate), then bisection between its last lossless and first lossy rate, round robin over the receivers, until
the interval is under --resolution msg/s, or --budget seconds have passed (each trial is bounded too). The ceiling is
the fastest plain receiver of the run; the recorder is reported as a fraction of it. CPU per message is the
receiver process's user + system time over the publishing window (from the first message sent to the end of
the linger) divided by the messages it received (median over its lossless trials).
Targets: recorder >= 5,000 msg/s and >= 80% of the ceiling.

    .venv/bin/python benchmarks/bench_recorder.py [--seconds 5] [--rates 2000,4000,...] [--resolution 500]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _ros_bench import bench_environment, start, stop

TOPIC = "/bench/pose"
SCRIPT = str(Path(__file__).resolve())
PLAIN = ("callback", "drain", "events", "waitset", "ctypes")
LABELS = {
    "callback": "executor, one message per callback",
    "drain": "executor, callback drains the queue",
    "events": "events executor, callback drains",
    "waitset": "hand-driven wait set, take loop",
    "ctypes": "wait set, rcl take into one buffer",
    "recorder": "recorder (MCAP, zstd)",
}
LINGER_S = 3.0
PUBLISHER_KEEPS_UP = 0.97
"""A trial whose publisher achieved less than this fraction of the target rate measured the publisher."""
CLK_TCK = os.sysconf("SC_CLK_TCK")


def _qos(depth: int = 1000):
    """Reliable keep-last: depth 1000 for the publisher (the contract's stream QoS), the recorder's
    subscription depth for the plain receivers (to compare like with like)."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)


def publisher(rate: int, seconds: float) -> int:
    """Child mode: wait for one subscriber, print 'go', publish `rate` msg/s for `seconds`, linger for acks,
    print the count and the elapsed time."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy._rclpy_pybind11 import RCLError
    from rclpy.serialization import serialize_message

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
        msg.pose.position.x = 1.0
        data = serialize_message(msg)  # published raw: the publisher's cost is not the receivers' limit
        print("go", flush=True)
        sent = 0
        t0 = time.perf_counter()
        end = t0 + seconds
        while True:
            now = time.perf_counter()
            if now >= end:
                break
            due = int((now - t0) * rate)
            while sent < due:
                try:
                    pub.publish(data)
                except RCLError:  # writer history full of unacknowledged samples: the receiver lags
                    pass  # counted as sent (attempted) and not received: a loss
                sent += 1
            time.sleep(0.0005)
        elapsed = time.perf_counter() - t0
        linger = time.monotonic() + LINGER_S
        while time.monotonic() < linger:
            rclpy.spin_once(node, timeout_sec=0.05)
        print(f"{sent} {elapsed:.3f}", flush=True)
        node.destroy_node()
    return 0


def _ctypes_taker(subscription):
    """A function taking every queued message of `subscription` with rcl_take_serialized_message into one
    reused buffer (no Python object per message); returns how many it took."""
    import ctypes
    import re

    maps = Path("/proc/self/maps").read_text()

    def lib(name: str):
        found = re.search(rf"(/\S*/{name}\.so\S*)", maps)
        return ctypes.CDLL(found.group(1) if found else f"{name}.so")

    rcl, rcutils = lib("librcl"), lib("librcutils")

    class Allocator(ctypes.Structure):
        _fields_ = [(n, ctypes.c_void_p) for n in ("allocate", "deallocate", "reallocate", "zero_allocate", "state")]

    class Uint8Array(ctypes.Structure):  # rcl_serialized_message_t
        _fields_ = [("buffer", ctypes.c_void_p), ("buffer_length", ctypes.c_size_t),
                    ("buffer_capacity", ctypes.c_size_t), ("allocator", Allocator)]

    rcutils.rcutils_get_default_allocator.restype = Allocator
    allocator = rcutils.rcutils_get_default_allocator()
    buffer = Uint8Array()
    rcutils.rcutils_uint8_array_init.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    if rcutils.rcutils_uint8_array_init(ctypes.byref(buffer), 4096, ctypes.byref(allocator)) != 0:
        raise RuntimeError("rcutils_uint8_array_init failed")
    info = ctypes.create_string_buffer(256)  # rmw_message_info_t is smaller
    rcl_take = rcl.rcl_take_serialized_message
    rcl_take.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    rcl_take.restype = ctypes.c_int
    pointer, buffer_ref, info_ref = subscription.handle.pointer, ctypes.byref(buffer), ctypes.byref(info)

    def take_all() -> int:
        n = 0
        with subscription.handle:
            while rcl_take(pointer, buffer_ref, info_ref, None) == 0:
                n += 1
        return n

    return take_all


def receive(kind: str) -> int:
    """Child mode: one plain receiver (see the module docstring) counting until SIGINT; then it takes what is
    still queued and prints the count."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerOptions

    from pedirl_ros.nodes.recorder import DRAIN_LIMIT, SUBSCRIPTION_DEPTH

    stopping: list[int] = []
    signal.signal(signal.SIGINT, lambda *_: stopping.append(1))
    count = 0
    with rclpy.init(signal_handler_options=SignalHandlerOptions.NO):
        node = rclpy.create_node("bench_receiver")
        context = node.context
        holder: list = []

        def take_all(limit: int | None = None) -> int:
            n = 0
            handle = holder[0].handle
            with handle:
                while (limit is None or n < limit) and handle.take_message(PoseStamped, True) is not None:
                    n += 1
            return n

        def on_message(_data: bytes) -> None:
            nonlocal count
            count += 1
            if kind != "callback":
                count += take_all(DRAIN_LIMIT - 1)

        holder.append(node.create_subscription(PoseStamped, TOPIC, on_message, _qos(SUBSCRIPTION_DEPTH), raw=True))
        if kind in ("callback", "drain", "events"):
            if kind == "events":
                from rclpy.experimental import EventsExecutor

                executor = EventsExecutor(context=context)
            else:
                executor = rclpy.executors.SingleThreadedExecutor(context=context)
            executor.add_node(node)
            while not stopping:
                executor.spin_once(timeout_sec=0.1)
        else:
            take = _ctypes_taker(holder[0]) if kind == "ctypes" else take_all
            wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, context.handle)
            handle = holder[0].handle
            while not stopping:
                wait_set.clear_entities()
                wait_set.add_subscription(handle)
                wait_set.wait(100_000_000)  # 0.1 s: the SIGINT flag is looked at between two waits
                count += take()
        count += take_all()
        node.destroy_node()
    print(count, flush=True)
    return 0


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of a running process (all its threads)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def trial(env: dict[str, str], receiver: str, rate: int, seconds: float, folder: Path) -> tuple[int, int, float, float]:
    """(published, received, achieved publish rate, receiver CPU s over the publishing window) at one rate."""
    bag = folder / f"rec_{rate}_{time.monotonic_ns()}.mcap"
    if receiver in PLAIN:
        cmd = [sys.executable, SCRIPT, "--receive", receiver]
    else:
        cmd = [sys.executable, "-m", "pedirl_ros.nodes.recorder", "--ros-args", "-p", f"output:={bag}",
               "-p", f"topics:=['{TOPIC}']", "-p", "compression:=zstd"]
    err_path, recv_err_path = folder / "publisher.err", folder / "receiver.err"
    with recv_err_path.open("w") as recv_err:
        recv = start(env, cmd, stdout=subprocess.PIPE, stderr=recv_err, text=True)
    try:
        with err_path.open("w") as err:
            pub = start(env, [sys.executable, SCRIPT, "--publish", str(rate), str(seconds)],
                        stdout=subprocess.PIPE, stderr=err, text=True)
            try:
                first = pub.stdout.readline().split()
                cpu0 = _cpu_s(recv.pid) if first == ["go"] else 0.0
                out, _ = pub.communicate(timeout=seconds + LINGER_S + 90)
                cpu1 = _cpu_s(recv.pid) if recv.poll() is None else cpu0
            finally:
                stop(pub)
    finally:
        stop(recv)
    if first != ["go"] or len(out.split()) != 2:
        raise RuntimeError(f"publisher failed (exit {pub.returncode}): {err_path.read_text()[-500:]}; "
                           f"receiver (exit {recv.returncode}): {recv_err_path.read_text()[-500:]}")
    sent, elapsed = out.split()
    if receiver in PLAIN:
        received = int(recv.stdout.read().split()[-1])
    else:
        from mcap.reader import make_reader

        with bag.open("rb") as f:
            received = make_reader(f).get_summary().statistics.message_count
        bag.unlink()
    return int(sent), received, int(sent) / float(elapsed), cpu1 - cpu0


class Search:
    """One receiver's largest lossless rate: the ladder, then bisection between `good` and `bad`."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.good = 0  # largest lossless achieved rate
        self.bad: int | None = None  # smallest lossy target rate
        self.cpu_us: list[float] = []
        self.publisher_bound = False
        """Lossless at a rate the publisher could not reach: the receiver's limit is above what we can send."""

    def next_rate(self, resolution: int) -> int | None:
        if self.bad is None or self.bad - self.good <= resolution:
            return None
        return (self.good + self.bad) // 2 // 100 * 100 or None

    def record(self, rate: int, lossless: bool, achieved: float) -> None:
        if lossless:
            self.good = max(self.good, min(rate, int(achieved)))
        else:
            self.bad = rate if self.bad is None else min(self.bad, rate)
            self.good = min(self.good, self.bad)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="publishing time per trial")
    parser.add_argument("--rates", default="2000,4000,6000,8000,12000,16000,24000",
                        help="ladder of rates tried by every receiver in turn (ascending)")
    parser.add_argument("--resolution", type=int, default=500, help="stop bisecting under this interval (msg/s)")
    parser.add_argument("--budget", type=float, default=1200.0, help="wall-clock seconds for the whole search")
    parser.add_argument("--receivers", default=",".join((*PLAIN, "recorder")))
    parser.add_argument("--publish", nargs=2, help=argparse.SUPPRESS)
    parser.add_argument("--receive", choices=PLAIN, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        return publisher(int(args.publish[0]), float(args.publish[1]))
    if args.receive:
        return receive(args.receive)
    receivers = [r for r in args.receivers.split(",") if r]
    unknown = sorted(set(receivers) - set(LABELS))
    if unknown:
        parser.error(f"unknown receivers {unknown}; known: {', '.join(LABELS)}")
    env = bench_environment()
    folder = Path(tempfile.mkdtemp(prefix="pedirl_bench_rec_"))
    rates = sorted(int(r) for r in args.rates.split(","))
    searches = {r: Search(r) for r in receivers}
    deadline = time.monotonic() + args.budget
    print(f"PoseStamped from another process for {args.seconds:g} s, reliable (publisher keep-last 1000, "
          f"raw); load {os.getloadavg()[0]:.1f}")
    print(f"{'target/s':>9} {'receiver':<9} {'sent':>8} {'received':>9} {'achieved/s':>11} {'lossless':>9} "
          f"{'cpu us/msg':>11}")

    def run(search: Search, rate: int) -> None:
        try:
            sent, received, achieved, cpu = trial(env, search.name, rate, args.seconds, folder)
        except RuntimeError as exc:  # a publisher that died on a loaded machine: try once more
            print(f"  ({exc}; retrying)", flush=True)
            sent, received, achieved, cpu = trial(env, search.name, rate, args.seconds, folder)
        ok = received == sent
        per = cpu / received * 1e6 if received else float("nan")
        if ok:
            search.cpu_us.append(per)
        search.record(rate, ok, achieved)
        if ok and achieved < PUBLISHER_KEEPS_UP * rate:
            search.publisher_bound = True
        print(f"{rate:>9} {search.name:<9} {sent:>8} {received:>9} {achieved:>11.0f} {'yes' if ok else 'NO':>9} "
              f"{per:>11.1f}", flush=True)

    rate_index = 0
    while time.monotonic() < deadline:  # the ladder, paired: every receiver still lossless at each rate in turn
        if rate_index < len(rates):
            rate = rates[rate_index]
        else:  # lossless at the top of the ladder: go on in steps of 1.5x while the publisher keeps up
            rate = int(rates[-1] * 1.5 ** (rate_index - len(rates) + 1)) // 100 * 100
        rate_index += 1
        climbing = [s for s in searches.values() if s.bad is None and not s.publisher_bound]
        if not climbing:
            break
        for search in climbing:
            if time.monotonic() < deadline:
                run(search, rate)
    while time.monotonic() < deadline:  # bisection, round robin
        pending = [(s, s.next_rate(args.resolution)) for s in searches.values()]
        pending = [(s, r) for s, r in pending if r]
        if not pending:
            break
        for search, rate in pending:
            if time.monotonic() < deadline:
                run(search, rate)

    print()
    plain = [s for s in searches.values() if s.name in PLAIN]
    ceiling = max(plain, key=lambda s: s.good) if plain else None
    print(f"{'receiver':<38} {'max lossless/s':>14} {'lossy at/s':>11} {'cpu us/msg':>11}  "
          f"load {os.getloadavg()[0]:.1f}")
    for s in searches.values():
        cpu = f"{statistics.median(s.cpu_us):.1f}" if s.cpu_us else "-"
        mark = " (ceiling)" if s is ceiling else ""
        bad = str(s.bad) if s.bad is not None else "publisher" if s.publisher_bound else "none"
        print(f"{LABELS[s.name] + mark:<38} {s.good:>14} {bad:>11} {cpu:>11}")
    recorder = searches.get("recorder")
    if recorder is None or ceiling is None:
        return 0
    if ceiling.good:
        ratio = recorder.good / ceiling.good
        versus = f">= 80% of the ceiling {'met' if ratio >= 0.8 else 'NOT met'} ({ratio:.2f} of {ceiling.name})"
    else:
        versus = "ceiling not measured (every plain receiver lost at the lowest rate; add lower --rates)"
    print(f"targets: >= 5000 msg/s {'met' if recorder.good >= 5000 else 'NOT met'} ({recorder.good}); {versus}")
    if ceiling.bad is None or recorder.bad is None:
        print("(a receiver lossless at the highest rate: its figure is a lower bound; add higher --rates)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
