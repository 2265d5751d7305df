"""`pedirl-demo` (`make demo`): showing versus doing, as separate ROS 2 processes, recorded to MCAP.

Starts a planner + observer pair in `show/` (mode showing) and one in `do/` (mode doing) and one recorder
for both, each its own OS process, in a ROS domain of its own with discovery limited to this host. It asks
each pair to demonstrate every hypothesis of the world, waits for the episodes, stops everything with
SIGINT, reads the recording back and prints, per hypothesis and mode: steps, the observer's final
posterior on the true hypothesis, and the first step after which it stays >= 0.8.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.legibility import steps_to_threshold
from pedirl_ros.core.world import World, load_world
from pedirl_ros.nodes.env import child_environment

CONDITIONS = (("show", "showing"), ("do", "doing"))
"""(namespace, planner mode) of the two demonstrator/observer pairs."""
THRESHOLD = 0.8
DEMO_LAMBDA, DEMO_L_MAX = 1.0, 11
"""The demo's model parameters: ones under which showing's effect on a literal observer shows (docs/readings.md)."""
OWN_DOMAINS = (1, 101)
"""The demo's own pick of a domain id when none is given (ROS 2 docs: 0..101 is safe with Fast DDS)."""
CONTRACT_TOPICS = ("reward", "episode", "trajectory", "pose", "hypotheses", "belief", "estimate", "world_markers",
                   "status")


def yaml_string(text: str) -> str:
    """A parameter value that ROS parses (as YAML) back into exactly `text`: single-quoted."""
    return "'" + text.replace("'", "''") + "'"


class DemoError(PedirlError):
    """The demo could not run to the end (a node died, a timeout); the message says which and why."""


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="pedirl-demo", description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="exp2", help="shipped world name or world YAML path (default exp2)")
    parser.add_argument("--output", default=None,
                        help="run folder (default runs/<timestamp>); the recording is <folder>/demo.mcap")
    parser.add_argument("--step-period", type=float, default=0.1, help="seconds between poses (default 0.1)")
    parser.add_argument("--selection", choices=("best", "sample"), default="best",
                        help="demonstrate the most probable trajectory or sample one (default best)")
    parser.add_argument("--lambda", dest="temperature", type=float, default=DEMO_LAMBDA,
                        help=f"Boltzmann temperature lambda of planners and observers (default {DEMO_LAMBDA:g}; "
                             "at the paper's 2 a literal observer reads most short paths as xxx: docs/readings.md)")
    parser.add_argument("--lmax", dest="l_max", type=int, default=DEMO_L_MAX,
                        help=f"the planners' maximum trajectory length l_max (default {DEMO_L_MAX})")
    parser.add_argument("--alpha", type=float, default=1.0, help="teacher maximisation alpha (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="planner seed (default 0)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID for the demo's processes (default: $ROS_DOMAIN_ID when set, else "
                             f"a random one in {OWN_DOMAINS[0]}..{OWN_DOMAINS[1]})")
    parser.add_argument("--timeout", type=float, default=None, help="seconds to wait for the episodes")
    args = parser.parse_args(argv)
    if not 1e-4 <= args.step_period <= 60:
        parser.error(f"--step-period: expected seconds in [0.0001, 60], got {args.step_period}")
    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        parser.error(f"--domain-id: expected 0..232, got {args.domain_id}")
    return args


def choose_domain(requested: int | None, environ: Mapping[str, str], rng: random.Random) -> tuple[int, str]:
    """(domain id, where it came from): --domain-id, else the environment's ROS_DOMAIN_ID, else a random one
    in OWN_DOMAINS (inside the 0..101 that Fast DDS can use without port clashes, 0 left to others).
    DemoError when ROS_DOMAIN_ID is set but not an id."""
    if requested is not None:
        return requested, "--domain-id"
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if text:
        if not (text.isdigit() and 0 <= int(text) <= 232):
            raise DemoError(f"ROS_DOMAIN_ID: expected a number in 0..232, got {text[:20]!r}")
        return int(text), "ROS_DOMAIN_ID"
    return rng.randint(*OWN_DOMAINS), "chosen at random; set ROS_DOMAIN_ID or --domain-id to choose"


@dataclass
class Episode:
    """One demonstration as read back from the recording."""

    namespace: str
    mode: str
    episode: int
    hypothesis: str
    n_steps: int
    p_true: list[float] = field(default_factory=list)
    best_right: bool = False
    """The observer's final best guess is the true hypothesis."""

    @property
    def final(self) -> float:
        return self.p_true[-1] if self.p_true else float("nan")


class Demo:
    """The running demo: child processes and the demo's own rclpy node."""

    def __init__(self, args: argparse.Namespace, world: World, folder: Path, domain: tuple[int, str]) -> None:
        self.args = args
        self.world = world
        self.folder = folder
        self.bag_path = folder / "demo.mcap"
        self.domain_id, self.domain_source = domain
        self.env = child_environment(self.domain_id, folder / "log")
        self.processes: list[tuple[str, subprocess.Popen]] = []

    # ------------------------------------------------------------------ processes

    def _start(self, label: str, module: str, ros_args: list[str]) -> None:
        log = (self.folder / "log" / f"{label.replace('/', '_')}.log").open("wb")
        cmd = [sys.executable, "-m", module, "--ros-args", *ros_args]
        popen = subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        log.close()
        self.processes.append((label, popen))

    def start_nodes(self) -> None:
        world_arg = self.args.world
        common = ["-p", f"world:={yaml_string(world_arg)}", "-p", f"lambda:={self.args.temperature}"]
        config = {
            "world": self.world.name, "world_source": self.world.source, "hypotheses": list(self.world.hypotheses),
            "conditions": {ns: mode for ns, mode in CONDITIONS}, "lambda": self.args.temperature,
            "alpha": self.args.alpha, "selection": self.args.selection, "seed": self.args.seed,
            "step_period": self.args.step_period, "observer_prior": "uniform",
            "cell_size": self.world.frame.cell_size if self.world.frame is not None else 1.0,
            "cell_tolerance": 0.25, "l_max": self.args.l_max, "p_min": 1e-6,
        }
        self._start("recorder", "pedirl_ros.nodes.recorder", [
            "-p", f"output:={self.bag_path}", "-p", f"run_config:={yaml_string(json.dumps(config))}",
            "-p", "discovery_period:=0.1",
        ])
        for ns, mode in CONDITIONS:
            self._start(f"{ns}/planner", "pedirl_ros.nodes.planner", [
                "-r", f"__ns:=/{ns}", *common, "-p", f"mode:={mode}", "-p", f"alpha:={self.args.alpha}",
                "-p", f"selection:={self.args.selection}", "-p", f"seed:={self.args.seed}",
                "-p", f"step_period:={self.args.step_period}", "-p", f"l_max:={self.args.l_max}",
            ])
            self._start(f"{ns}/observer", "pedirl_ros.nodes.observer", ["-r", f"__ns:=/{ns}", *common])

    def check_alive(self) -> None:
        for label, popen in self.processes:
            if popen.poll() is not None:
                log = self.folder / "log" / f"{label.replace('/', '_')}.log"
                tail = log.read_text(errors="replace").strip().splitlines()[-1:] if log.exists() else []
                raise DemoError(f"the {label} process exited with code {popen.returncode}"
                                + (f": {tail[0]}" if tail else ""))

    def stop(self) -> list[tuple[str, int | None]]:
        """SIGINT to the planners and observers, then to the recorder (so it records their last words)."""
        order = [p for p in self.processes if p[0] != "recorder"] + [p for p in self.processes if p[0] == "recorder"]
        codes = []
        for group in (order[:-1], order[-1:]):
            for _label, popen in group:
                if popen.poll() is None:
                    popen.send_signal(signal.SIGINT)
            for label, popen in group:
                try:
                    popen.wait(30)
                except subprocess.TimeoutExpired:
                    popen.kill()
                    popen.wait(10)
                codes.append((label, popen.returncode))
        return codes

    # ------------------------------------------------------------------ the run

    def run(self) -> list[tuple[str, int | None]]:
        import rclpy
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR", "AMENT_PREFIX_PATH"):
            os.environ[key] = self.env[key]
        hypotheses = list(self.world.hypotheses)
        n_total = len(hypotheses) * len(CONDITIONS)
        timeout = self.args.timeout or 120.0 + 3.0 * len(hypotheses) * (11 + 3) * self.args.step_period
        self.start_nodes()
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        try:
            node = rclpy.create_node("demo")
            latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
            stream = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
            ready: dict[str, bool] = {}
            ends: dict[str, list[dict]] = {ns: [] for ns, _ in CONDITIONS}
            estimates: dict[str, list[dict]] = {ns: [] for ns, _ in CONDITIONS}
            publishers = {}
            self._observer_matched: dict[str, dict] = {}
            for ns, _mode in CONDITIONS:
                node.create_subscription(String, f"/{ns}/status",
                                         lambda m, ns=ns: self._on_status(ns, m), latched)
                node.create_subscription(String, f"/{ns}/hypotheses",
                                         lambda m, ns=ns: ready.__setitem__(ns, True), latched)
                node.create_subscription(String, f"/{ns}/episode",
                                         lambda m, ns=ns: self._on_episode(ends[ns], m), stream)
                node.create_subscription(String, f"/{ns}/estimate",
                                         lambda m, ns=ns: estimates[ns].append(json.loads(m.data)), stream)
                publishers[ns] = node.create_publisher(String, f"/{ns}/reward", stream)

            def spin_until(condition, seconds: float, what: str) -> None:
                deadline = time.monotonic() + seconds
                while not condition():
                    self.check_alive()
                    if time.monotonic() > deadline:
                        raise DemoError(f"timed out after {seconds:g} s waiting for {what}")
                    rclpy.spin_once(node, timeout_sec=0.05)

            print(f"starting 5 processes in ROS domain {self.domain_id} ({self.domain_source}; discovery: "
                  f"{self.env['ROS_AUTOMATIC_DISCOVERY_RANGE']}); logs in {self.folder / 'log'}", flush=True)
            spin_until(lambda: len(ready) == len(CONDITIONS), 120, "the planners' hypotheses")
            spin_until(lambda: self._recorder_ready(node) and self._observers_matched()
                       and all(p.get_subscription_count() >= 2 for p in publishers.values()),
                       120, "the observers and the recorder to subscribe")
            # The graph can list a subscription before this node's publisher has matched it: a reward sent
            # then would reach the planner but not the recorder. Wait for the match itself.
            spin_until(lambda: all(p.get_subscription_count() >= 2 for p in publishers.values()), 120,
                       "the reward publishers to match the planners and the recorder")
            print(f"demonstrating {len(hypotheses)} hypotheses of {self.world.name} in "
                  f"{', '.join(m for _, m in CONDITIONS)} mode", flush=True)
            for ns, _mode in CONDITIONS:
                for h in hypotheses:
                    publishers[ns].publish(String(data=h))
            printed: set[tuple[str, int]] = set()

            def report_progress() -> bool:
                for ns, mode in CONDITIONS:
                    for k, end in enumerate(ends[ns]):
                        key = (ns, end["episode"])
                        if key in printed:
                            continue
                        last = [e for e in estimates[ns] if e["episode"] == end["episode"]]
                        if not last or last[-1]["step"] < end["n_steps"]:
                            continue
                        printed.add(key)
                        est = last[-1]
                        print(f"[{len(printed):2d}/{n_total}] {mode:8s} {hypotheses[k]:>6s}: {end['n_steps']} steps, "
                              f"observer's best guess {est['hypothesis']} ({est['probability']:.3f})", flush=True)
                return len(printed) == n_total

            spin_until(report_progress, timeout, f"{n_total} episodes to end")
            node.destroy_node()
        finally:
            rclpy.try_shutdown()
        return self.stop()

    @staticmethod
    def _on_episode(ends: list[dict], msg) -> None:
        event = json.loads(msg.data)
        if event.get("event") == "end":
            ends.append(event)

    def _on_status(self, ns: str, msg) -> None:
        data = json.loads(msg.data)
        if str(data.get("node", "")).endswith("/observer"):
            self._observer_matched[ns] = data.get("matched") or {}

    def _observers_matched(self) -> bool:
        """Each observer reports its `pose` and `episode` subscriptions matched with the planner's publishers
        (the demo sees every node, but not whether those two have matched each other)."""
        return all(self._observer_matched.get(ns, {}).get(topic, 0) >= 1
                   for ns, _mode in CONDITIONS for topic in ("pose", "episode"))

    def _recorder_ready(self, node) -> bool:
        for ns, _mode in CONDITIONS:
            for topic in CONTRACT_TOPICS:
                names = {i.node_name for i in node.get_subscriptions_info_by_topic(f"/{ns}/{topic}")}
                if "recorder" not in names:
                    return False
            if "observer" not in {i.node_name for i in node.get_subscriptions_info_by_topic(f"/{ns}/pose")}:
                return False
            if "planner" not in {i.node_name for i in node.get_subscriptions_info_by_topic(f"/{ns}/reward")}:
                return False
        return True


def read_episodes(path: Path, world: World) -> list[Episode]:
    """Episodes of the demo recording: the k-th accepted `reward` of a namespace is the truth of the episode
    whose start event has request k; belief i and estimate i of a namespace describe the same step."""
    from mcap_ros2.reader import read_ros2_messages

    rewards: dict[str, list[str]] = {}
    starts: dict[str, list[dict]] = {}
    beliefs: dict[str, list[list[float]]] = {}
    estimates: dict[str, list[dict]] = {}
    for item in read_ros2_messages(str(path)):
        ns, _, name = item.channel.topic.strip("/").rpartition("/")
        msg = item.ros_msg
        if name == "reward":
            rewards.setdefault(ns, []).append(msg.data)
        elif name == "episode":
            event = json.loads(msg.data)
            if event["event"] == "start":
                starts.setdefault(ns, []).append(event)
        elif name == "belief":
            beliefs.setdefault(ns, []).append(list(msg.data))
        elif name == "estimate":
            estimates.setdefault(ns, []).append(json.loads(msg.data))
    episodes = []
    for ns, mode in CONDITIONS:
        by_episode: dict[int, list[tuple[int, list[float]]]] = {}
        for belief, est in zip(beliefs.get(ns, []), estimates.get(ns, []), strict=False):
            by_episode.setdefault(est["episode"], []).append((est["step"], belief))
        for start in starts.get(ns, []):
            truth = rewards[ns][start["request"] - 1]
            h = world.hypothesis_index(truth)
            steps = sorted(by_episode.get(start["episode"], []))
            right = bool(steps) and max(range(len(steps[-1][1])), key=steps[-1][1].__getitem__) == h
            episodes.append(Episode(ns, mode, start["episode"], truth, start["n_steps"], [b[h] for _, b in steps],
                                    right))
    return episodes


def summary_table(world: World, episodes: list[Episode]) -> str:
    from pedirl_ros.cli.table import format_table

    header = ["hypothesis"]
    for _ns, mode in CONDITIONS:
        header += [f"{mode} steps", f"{mode} P(true)", f"{mode} >={THRESHOLD:g} from"]
    rows = []
    for h in world.hypotheses:
        row: list = [h]
        for ns, _mode in CONDITIONS:
            found = [e for e in episodes if e.namespace == ns and e.hypothesis == h]
            if not found:
                row += ["missing", "", ""]
                continue
            ep = found[-1]
            t = steps_to_threshold(ep.p_true, THRESHOLD) if ep.p_true else None
            row += [ep.n_steps, f"{ep.final:.3f}", "never" if t is None else t]
        rows.append(row)
    return format_table(header, rows)


def verdict(episodes: list[Episode], args: argparse.Namespace) -> str:
    """One line: per mode the mean final P(true) and how often the observer's best guess is right."""
    parts = []
    for ns, mode in CONDITIONS:
        eps = [e for e in episodes if e.namespace == ns and e.p_true]
        mean = sum(e.final for e in eps) / len(eps) if eps else float("nan")
        parts.append(f"{mode} mean final P(true) {mean:.3f}, best guess right {sum(e.best_right for e in eps)}/"
                     f"{len(eps)}")
    return (f"verdict: {'; '.join(parts)} (literal observer; lambda {args.temperature:g}, alpha {args.alpha:g}, "
            f"l_max {args.l_max})")


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        world = load_world(args.world)
    except PedirlError as exc:
        print(f"pedirl-demo: error: {exc}", file=sys.stderr)
        return 2
    try:
        domain = choose_domain(args.domain_id, os.environ, random.Random())
    except DemoError as exc:
        print(f"pedirl-demo: error: {exc}", file=sys.stderr)
        return 2
    folder = Path(args.output) if args.output else Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")
    if (folder / "demo.mcap").exists():
        print(f"pedirl-demo: error: {folder / 'demo.mcap'} already exists; choose another --output",
              file=sys.stderr)
        return 2
    (folder / "log").mkdir(parents=True, exist_ok=True)
    demo = Demo(args, world, folder, domain)
    try:
        codes = demo.run()
    except (DemoError, KeyboardInterrupt) as exc:
        demo.stop()
        reason = "interrupted" if isinstance(exc, KeyboardInterrupt) else str(exc)
        print(f"pedirl-demo: error: {reason}; logs in {folder / 'log'}", file=sys.stderr)
        return 1
    bad = [f"{label} exited with {code}" for label, code in codes if code != 0]
    if bad:
        print(f"pedirl-demo: warning: {'; '.join(bad)}", file=sys.stderr)
    if not demo.bag_path.exists():
        print(f"pedirl-demo: error: the recorder left no {demo.bag_path}", file=sys.stderr)
        return 1
    episodes = read_episodes(demo.bag_path, world)
    print()
    print(f"Read back from {demo.bag_path}: observer's posterior on the true hypothesis")
    print(summary_table(world, episodes))
    print()
    print(f"recording: {demo.bag_path}  (open it with `pedirl bag info`, Foxglove or PlotJuggler)")
    layout = demo.bag_path.with_suffix(".foxglove.json")
    try:
        from pedirl_ros.analysis.foxglove import write_recording_layout

        write_recording_layout(str(demo.bag_path), str(layout))
        print(f"Foxglove layout for it: {layout}  (Layouts -> Import from file)")
    except PedirlError as exc:
        print(f"pedirl-demo: warning: no Foxglove layout: {exc}", file=sys.stderr)
    print(verdict(episodes, args))
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
