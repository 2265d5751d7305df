"""`pedirl-demo` (`make demo`): showing versus doing, as separate ROS 2 processes, recorded to MCAP.

Starts a planner + observer pair in `show/` (mode showing) and one in `do/` (mode doing) and one recorder
for both, each its own OS process, in a ROS domain of its own with discovery limited to this host. It asks
each pair to demonstrate every hypothesis of the world, waits for the episodes, stops everything with
SIGINT, reads the recording back and prints, per hypothesis and mode: steps, the observer's final
posterior on the true hypothesis, and the first step after which it stays >= 0.8.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import random
import signal
import subprocess
import sys
import time
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path

import numpy as np

from pedirl_ros.bag.episodes import Episode
from pedirl_ros.bag.errors import BagError
from pedirl_ros.core.belief_planner import l_max_ceiling
from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.legibility import steps_to_threshold
from pedirl_ros.core.params import DEFAULT_PARAMS
from pedirl_ros.core.world import GridFrame, World, load_world
from pedirl_ros.nodes.env import child_environment

CONDITIONS = (("show", "showing"), ("do", "doing"))
"""(namespace, planner mode) of the two demonstrator/observer pairs."""
THRESHOLD = 0.8
DEMO_LAMBDA, DEMO_L_MAX = 1.0, 11
"""The demo's model parameters: ones under which showing's effect on a literal observer shows (docs/model.md)."""
OWN_DOMAINS = (1, 101)
"""The demo's own pick of a domain id when none is given (ROS 2 docs: 0..101 is safe with Fast DDS)."""
STOP_S = 30.0
"""Seconds a process has to stop after SIGINT before the demo kills it (its threads' stacks into its log)."""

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
                             "at the paper's 2 a literal observer reads most short paths as xxx: docs/model.md)")
    parser.add_argument("--lmax", dest="l_max", type=int, default=DEMO_L_MAX,
                        help=f"the planners' maximum trajectory length l_max (default {DEMO_L_MAX})")
    parser.add_argument("--alpha", type=float, default=DEFAULT_PARAMS.alpha,
                        help=f"teacher maximisation alpha (default {DEFAULT_PARAMS.alpha:g})")
    parser.add_argument("--seed", type=int, default=0, help="planner seed (default 0)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="ROS_DOMAIN_ID for the demo's processes (default: $ROS_DOMAIN_ID when set, else "
                             f"a random one in {OWN_DOMAINS[0]}..{OWN_DOMAINS[1]})")
    parser.add_argument("--timeout", type=float, default=None, help="seconds to wait for the episodes")
    parser.add_argument("--robot", choices=("none", "sim"), default="none",
                        help="sim: a simulated robot (pedirl-sim) drives each planned demonstration and the "
                             "observer watches its odometry; the final beliefs are checked against the "
                             "discrete episodes (default none: the observer watches the planner's poses)")
    parser.add_argument("--sim-speed", type=float, default=2.0, help="--robot sim: the robot's max speed, m/s "
                        "(default 2; cells are 1 m)")
    args = parser.parse_args(argv)
    if not 1e-4 <= args.step_period <= 60:
        parser.error(f"--step-period: expected seconds in [0.0001, 60], got {args.step_period}")
    if not 0.05 <= args.sim_speed <= 50:
        parser.error(f"--sim-speed: expected m/s in [0.05, 50], got {args.sim_speed}")
    if not 0 <= args.seed <= 2**31 - 1:  # the planner node's `seed` range
        parser.error(f"--seed: expected 0..{2**31 - 1}, got {args.seed}")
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
        self.unstopped: list[str] = []
        """Labels of the processes that did not stop within STOP_S and were killed."""
        self.sim = args.robot == "sim"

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
            "l_max": self.args.l_max, "p_min": DEFAULT_PARAMS.p_min,
            "robot": self.args.robot,
        }
        if self.sim:
            config.update({"pose_topic": "odom", "pose_type": "odometry", "sim_speed": self.args.sim_speed})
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
            watch = (["-r", "pose:=odom", "-p", "pose_type:=odometry", "-p", "pose_qos:=best_effort"]
                     if self.sim else [])
            self._start(f"{ns}/observer", "pedirl_ros.nodes.observer", ["-r", f"__ns:=/{ns}", *common, *watch])
            if self.sim:
                self._start(f"{ns}/sim", "pedirl_ros.nodes.sim", [
                    "-r", f"__ns:=/{ns}", "-p", f"max_speed:={self.args.sim_speed}",
                    "-p", f"seed:={self.args.seed}"])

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
                    popen.wait(STOP_S)
                except subprocess.TimeoutExpired:
                    popen.send_signal(signal.SIGUSR1)  # its threads' stacks into its log, then killed
                    time.sleep(0.5)
                    popen.kill()
                    popen.wait(10)
                    self.unstopped.append(label)
                codes.append((label, popen.returncode))
        return codes

    # ------------------------------------------------------------------ the run

    def run(self) -> list[tuple[str, int | None]]:
        import rclpy
        from std_msgs.msg import String

        from pedirl_ros.nodes.qos import LATCHED, STATUS, STREAM

        for key in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR", "AMENT_PREFIX_PATH"):
            os.environ[key] = self.env[key]
        hypotheses = list(self.world.hypotheses)
        n_total = len(hypotheses) * len(CONDITIONS)
        # The longest demonstration a planner can make here: l_max, or the belief planner's automatic ceiling.
        longest = max(int(self.args.l_max), l_max_ceiling(self.world)) + 1
        timeout = self.args.timeout or 120.0 + 3.0 * len(hypotheses) * (longest + 3) * self.args.step_period
        if self.sim:  # episodes one after the other, each driven at about sim_speed cells per second
            timeout = self.args.timeout or 120.0 + len(hypotheses) * (3.0 + 3.0 * longest / self.args.sim_speed)
        self.start_nodes()
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        try:
            node = rclpy.create_node("demo")
            ready: dict[str, bool] = {}
            ends: dict[str, list[dict]] = {ns: [] for ns, _ in CONDITIONS}
            estimates: dict[str, list[dict]] = {ns: [] for ns, _ in CONDITIONS}
            publishers = {}
            self._observer_matched: dict[str, dict] = {}
            self._recorder_heard: dict[str, int] = {}
            self._subscribers: dict[str, dict] = {}
            from diagnostic_msgs.msg import DiagnosticArray

            node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 100)
            for ns, _mode in CONDITIONS:
                # The planner and the observer share `status`: room for both latched samples (depth 1 kept one).
                node.create_subscription(String, f"/{ns}/status",
                                         lambda m, ns=ns: self._on_status(ns, m), STATUS)
                node.create_subscription(String, f"/{ns}/hypotheses",
                                         lambda m, ns=ns: ready.__setitem__(ns, True), LATCHED)
                node.create_subscription(String, f"/{ns}/episode",
                                         lambda m, ns=ns: self._on_episode(ends[ns], m), STREAM)
                node.create_subscription(String, f"/{ns}/estimate",
                                         lambda m, ns=ns: estimates[ns].append(json.loads(m.data)), STREAM)
                publishers[ns] = node.create_publisher(String, f"/{ns}/reward", STREAM)

            def spin_until(condition, seconds: float, what: str) -> None:
                deadline = time.monotonic() + seconds
                while not condition():
                    self.check_alive()
                    if time.monotonic() > deadline:
                        raise DemoError(f"timed out after {seconds:g} s waiting for {what}")
                    rclpy.spin_once(node, timeout_sec=0.05)

            print(f"starting {5 + 2 * self.sim} processes in ROS domain {self.domain_id} ({self.domain_source}; "
                  "discovery: "
                  f"{self.env['ROS_AUTOMATIC_DISCOVERY_RANGE']}); logs in {self.folder / 'log'}", flush=True)
            spin_until(lambda: len(ready) == len(CONDITIONS), 120, "the planners' hypotheses")
            spin_until(lambda: self._recorder_ready(node) and self._observers_matched() and self._recorder_matched()
                       and self._writers_matched()
                       and all(p.get_subscription_count() >= 2 for p in publishers.values()),
                       120, "the observers and the recorder to subscribe")
            # The graph can list a subscription before this node's publisher has matched it: a reward sent
            # then would reach the planner but not the recorder. Wait for the match itself.
            spin_until(lambda: all(p.get_subscription_count() >= 2 for p in publishers.values()), 120,
                       "the reward publishers to match the planners and the recorder")
            print(f"demonstrating {len(hypotheses)} hypotheses of {self.world.name} in "
                  f"{', '.join(m for _, m in CONDITIONS)} mode", flush=True)
            if self.sim:
                # One episode at a time: the robot must finish a demonstration before the next is asked for.
                queues = {ns: list(hypotheses) for ns, _ in CONDITIONS}
                for ns, _mode in CONDITIONS:
                    publishers[ns].publish(String(data=queues[ns].pop(0)))
            else:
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
                        if self.sim:  # the robot's episode ends in the goal, after the planner's timeline
                            if not last or not last[-1].get("ended"):
                                continue
                        elif not last or last[-1]["step"] < end["n_steps"]:
                            continue
                        printed.add(key)
                        if self.sim and queues[ns]:
                            publishers[ns].publish(String(data=queues[ns].pop(0)))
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
        node = str(data.get("node", ""))
        if node.endswith("/observer"):
            self._observer_matched[ns] = data.get("matched") or {}
        if node.endswith(("/observer", "/planner")):
            self._subscribers[node] = data.get("subscribers") or {}

    def _writers_matched(self) -> bool:
        """Each planner's `pose` writer has matched the recorder and the observer (with a sim the observer reads
        `odom`), its `episode` writer the observer, the recorder and this node; each observer's `belief` writer
        the recorder, its `estimate` writer the recorder and this node. Volatile: a message written before its
        writer matched a reader never reaches that reader."""
        need = {"planner": {"pose": 1 if self.sim else 2, "episode": 3}, "observer": {"belief": 1, "estimate": 2}}
        return all(self._subscribers.get(f"/{ns}/{node}", {}).get(topic, 0) >= n for ns, _mode in CONDITIONS
                   for node, topics in need.items() for topic, n in topics.items())

    def _observers_matched(self) -> bool:
        """Each observer reports its `pose` and `episode` subscriptions matched with the planner's (or the
        sim's) publishers (the demo sees every node, but not whether those two have matched each other)."""
        return all(self._observer_matched.get(ns, {}).get(topic, 0) >= 1
                   for ns, _mode in CONDITIONS for topic in ("pose", "episode"))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name == "/recorder":
                self._recorder_heard = {kv.key.removeprefix("matched."): int(kv.value) for kv in status.values
                                        if kv.key.startswith("matched.")}

    def _recorder_matched(self) -> bool:
        """The recorder reports its subscriptions of the volatile topics matched with the planners', the
        observers' (and the sims') publishers: what is published on those before the match never reaches it
        (seeing its subscriptions in the graph is not enough)."""
        volatile = ("episode", "pose", "belief", "estimate") + (("odom",) if self.sim else ())
        return all(self._recorder_heard.get(f"/{ns}/{topic}", 0) >= 1 for ns, _mode in CONDITIONS for topic in volatile)

    def _recorder_ready(self, node) -> bool:
        for ns, _mode in CONDITIONS:
            for topic in CONTRACT_TOPICS + (("odom", "plan") if self.sim else ()):
                names = {i.node_name for i in node.get_subscriptions_info_by_topic(f"/{ns}/{topic}")}
                if "recorder" not in names:
                    return False
            watched = f"/{ns}/odom" if self.sim else f"/{ns}/pose"
            if "observer" not in {i.node_name for i in node.get_subscriptions_info_by_topic(watched)}:
                return False
            if self.sim and "sim" not in {i.node_name for i in node.get_subscriptions_info_by_topic(f"/{ns}/plan")}:
                return False
            if "planner" not in {i.node_name for i in node.get_subscriptions_info_by_topic(f"/{ns}/reward")}:
                return False
        return True


def read_episodes(path: Path, world: World) -> list[Episode]:
    """The demo's episodes, rebuilt from its recording by the package's reader (bag.contract.EpisodeStream):
    those a planner began in the demo's namespaces, for a hypothesis of the world, in CONDITIONS order."""
    from pedirl_ros.bag.contract import EpisodeStream, flatten_metadata
    from pedirl_ros.bag.reader import BagReader

    reader = BagReader(path)
    order = [ns for ns, _mode in CONDITIONS]
    episodes = [e for e in EpisodeStream(reader, flatten_metadata(reader.metadata))
                if e.condition in order and e.planned_steps is not None and e.hypothesis in world.hypotheses]
    return sorted(episodes, key=lambda e: (order.index(e.condition), e.index))


def p_true(world: World, episode: Episode) -> np.ndarray:
    """float[n_beliefs]: the observer's recorded posterior on the episode's true hypothesis after each step."""
    if not len(episode.belief):
        return np.zeros(0)
    return episode.belief[:, world.hypothesis_index(episode.hypothesis)]


def best_right(world: World, episode: Episode) -> bool:
    """The observer's final best guess is the true hypothesis."""
    return bool(len(episode.belief)) and int(np.argmax(episode.belief[-1])) == world.hypothesis_index(
        episode.hypothesis)


def planned_cells(world: World, episode: Episode) -> list[tuple[int, int]]:
    """The cells of the planner's `trajectory` for the episode, the start cell first."""
    grid = world.frame or GridFrame(1.0)
    return [tuple(math.floor(c) for c in grid.point_to_grid(x, y)) for x, y in episode.trajectory]


def robot_check(world: World, episodes: list[Episode], temperature: float) -> list[str]:
    """Compare each episode's final belief with the discrete episode's: the observer (core.observation, the
    demo's lambda, uniform prior) on the planned cells, which is what the discrete demo's observer publishes.
    Returns one line per episode that differs, saying which and why (empty: all equal)."""
    from pedirl_ros.core.observation import ObserverConfig, ObserverModel

    model = ObserverModel(world, ObserverConfig(temperature=temperature))
    lines = []
    for ep in episodes:
        label = f"{ep.mode} {ep.hypothesis}"
        cells = planned_cells(world, ep)
        if not cells:
            lines.append(f"{label}: the planned trajectory is not in the recording")
            continue
        states = np.array([world.state(c) for c in cells])
        actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
        expected = model.posterior_path(states, actions)[-1]
        if len(ep.belief) and np.allclose(ep.belief[-1], expected, rtol=0, atol=1e-9):
            continue
        planned, decoded = cells[1:], list(ep.estimate_cells)
        where = next((i for i, (a, b) in enumerate(zip(decoded, planned, strict=False)) if a != b), None)
        if where is not None:
            why = (f"step {where + 1} went to {decoded[where]}, the plan to {planned[where]} "
                   f"(decoded {len(decoded)} steps, planned {len(planned)})")
        elif len(decoded) < len(planned):
            why = f"the observer saw {len(decoded)} of the {len(planned)} planned steps (the robot stopped?)"
        elif len(decoded) > len(planned):
            why = f"the observer saw {len(decoded)} steps for {len(planned)} planned"
        else:
            why = "the same cells, a different belief (observer parameters differ?)"
        lines.append(f"{label}: final belief differs from the discrete episode's: {why}")
    return lines


def summary_table(world: World, episodes: list[Episode]) -> str:
    from pedirl_ros.analysis.tables import format_table

    header = ["hypothesis"]
    for _ns, mode in CONDITIONS:
        header += [f"{mode} steps", f"{mode} P(true)", f"{mode} >={THRESHOLD:g} from"]
    rows = []
    for h in world.hypotheses:
        row: list = [h]
        for ns, _mode in CONDITIONS:
            found = [e for e in episodes if e.condition == ns and e.hypothesis == h]
            if not found:
                row += ["missing", "", ""]
                continue
            p = p_true(world, found[-1])
            t = steps_to_threshold(p, THRESHOLD) if len(p) else None
            row += [found[-1].planned_steps, f"{p[-1] if len(p) else float('nan'):.3f}", "never" if t is None else t]
        rows.append(row)
    return format_table(header, rows)


def verdict(world: World, episodes: list[Episode], args: argparse.Namespace) -> str:
    """One line: per mode the mean final P(true) and how often the observer's best guess is right."""
    parts = []
    for ns, mode in CONDITIONS:
        eps = [e for e in episodes if e.condition == ns and len(e.belief)]
        mean = sum(float(p_true(world, e)[-1]) for e in eps) / len(eps) if eps else float("nan")
        parts.append(f"{mode} mean final P(true) {mean:.3f}, best guess right "
                     f"{sum(best_right(world, e) for e in eps)}/{len(eps)}")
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
    bad = [f"{label} did not stop within {STOP_S:g} s of SIGINT and was killed (its stacks: "
           f"{folder / 'log' / (label.replace('/', '_') + '.log')})" if label in demo.unstopped
           else f"{label} exited with {code}" for label, code in codes if code != 0]
    if bad:
        print(f"pedirl-demo: warning: {'; '.join(bad)}", file=sys.stderr)
    if not demo.bag_path.exists():
        print(f"pedirl-demo: error: the recorder left no {demo.bag_path}", file=sys.stderr)
        return 1
    try:
        episodes = read_episodes(demo.bag_path, world)
    except BagError as exc:
        print(f"pedirl-demo: error: {exc}", file=sys.stderr)
        return 1
    print()
    print(f"Read back from {demo.bag_path}: observer's posterior on the true hypothesis")
    print(summary_table(world, episodes))
    print()
    if args.robot == "sim":
        problems = robot_check(world, episodes, args.temperature)
        if problems:
            print(f"robot check: {len(problems)} of {len(episodes)} episodes differ from the discrete demo:")
            for line in problems:
                print(f"  {line}")
            bad.append("robot check")
        else:
            print(f"robot check: the simulated robot's {len(episodes)} final beliefs equal the discrete "
                  "demo's (every hypothesis and mode)")
        print()
    print(f"recording: {demo.bag_path}  (open it with `pedirl bag info`, Foxglove or PlotJuggler)")
    layout = demo.bag_path.with_suffix(".foxglove.json")
    try:
        from pedirl_ros.analysis.foxglove import write_recording_layout

        write_recording_layout(str(demo.bag_path), str(layout))
        print(f"Foxglove layout for it: {layout}  (Layouts -> Import from file)")
    except PedirlError as exc:
        print(f"pedirl-demo: warning: no Foxglove layout: {exc}", file=sys.stderr)
    print(verdict(world, episodes, args))
    return 0 if not bad else 1


if __name__ == "__main__":
    sys.exit(main())
