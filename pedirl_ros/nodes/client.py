"""`pedirl teach` and `pedirl watch`: a small rclpy client of the topic contract, in place of the `ros2` CLI.

Both run in the environment's ROS domain (ROS_DOMAIN_ID, default 0) and discovery range
(ROS_AUTOMATIC_DISCOVERY_RANGE, LOCALHOST unless set, as every pedirl process), under one namespace.

- teach: waits for a planner (its latched `hypotheses` and `status`, and our `reward` publisher matched
  with it) and an observer (its `status` with a `pose` publisher matched), publishes one reward, prints the
  observer's estimate after every step of the episode that serves it, then the final posterior.
- watch: prints the observer's beliefs per hypothesis after every step, until interrupted (or `count`).

No maths here: the numbers printed are the observer's own messages.
"""

from __future__ import annotations

import json
import math
import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TextIO

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.nodes.env import apply_safe_defaults

BAR_WIDTH = 30


class ClientError(PedirlError):
    """No planner or observer appeared in time, or the request was refused; the message says which."""


_NS_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def topic_prefix(namespace: str) -> str:
    """'show', '/show', '/show/' -> '/show/'; '' or '/' -> '/'. ClientError (one line) for a name that is not
    a ROS namespace (tokens of letters, digits and '_', not starting with a digit, separated by '/')."""
    ns = namespace.strip().strip("/")
    if ns and not all(_NS_TOKEN.fullmatch(token) for token in ns.split("/")):
        raise ClientError(f"--ns: {namespace!r} is not a ROS namespace (names of letters, digits and '_', not "
                          "starting with a digit, separated by '/', e.g. show or lab/robot1)")
    return f"/{ns}/" if ns else "/"


def where() -> str:
    """The ROS environment in one phrase, for messages that say nothing was found."""
    return (f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID') or '0'}, discovery "
            f"{os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE', '')}")


@dataclass
class _Seen:
    """What the client has received so far."""

    hypotheses: list[str] | None = None
    planner_status: dict | None = None
    observer_status: dict | None = None
    starts: list[dict] = field(default_factory=list)
    ends: list[dict] = field(default_factory=list)
    steps: list[tuple[dict, list[float]]] = field(default_factory=list)
    """(estimate, belief) pairs in arrival order (belief i and estimate i describe the same step)."""
    _beliefs: list[list[float]] = field(default_factory=list)
    _estimates: list[dict] = field(default_factory=list)

    def pair(self) -> None:
        while self._beliefs and self._estimates:
            self.steps.append((self._estimates.pop(0), self._beliefs.pop(0)))


class _Client:
    """One rclpy node with the subscriptions both commands need."""

    def __init__(self, namespace: str, *, reward: bool) -> None:
        apply_safe_defaults()
        import rclpy
        from std_msgs.msg import Float64MultiArray, String

        from pedirl_ros.nodes.qos import LATCHED, STATUS, STREAM

        self.rclpy = rclpy
        self.prefix = topic_prefix(namespace)
        rclpy.init(signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"pedirl_client_{os.getpid()}")
        self.seen = _Seen()
        p = self.prefix
        self.node.create_subscription(String, p + "hypotheses", self._on_hypotheses, LATCHED)
        self.node.create_subscription(String, p + "status", self._on_status, STATUS)
        self.node.create_subscription(String, p + "episode", self._on_episode, STREAM)
        self.sub_belief = self.node.create_subscription(Float64MultiArray, p + "belief", self._on_belief, STREAM)
        self.sub_estimate = self.node.create_subscription(String, p + "estimate", self._on_estimate, STREAM)
        self.pub_reward = self.node.create_publisher(String, p + "reward", STREAM) if reward else None

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown()

    # ------------------------------------------------------------------ callbacks

    @staticmethod
    def _json(msg) -> dict | None:
        try:
            data = json.loads(msg.data)
        except ValueError:
            return None
        return data if isinstance(data, dict) else None

    def _on_hypotheses(self, msg) -> None:
        data = self._json(msg)
        if data and isinstance(data.get("hypotheses"), list):
            self.seen.hypotheses = [str(h) for h in data["hypotheses"]]

    def _on_status(self, msg) -> None:
        data = self._json(msg) or {}
        node = str(data.get("node", ""))
        if node.endswith("/planner"):
            self.seen.planner_status = data
        elif node.endswith("/observer"):
            self.seen.observer_status = data

    def _on_episode(self, msg) -> None:
        data = self._json(msg) or {}
        if data.get("event") == "start":
            self.seen.starts.append(data)
        elif data.get("event") == "end":
            self.seen.ends.append(data)

    def _on_belief(self, msg) -> None:
        self.seen._beliefs.append([float(v) for v in msg.data])
        self.seen.pair()

    def _on_estimate(self, msg) -> None:
        self.seen._estimates.append(self._json(msg) or {})
        self.seen.pair()

    # ------------------------------------------------------------------ waiting

    def spin_until(self, condition: Callable[[], bool], seconds: float) -> bool:
        """Spin until condition() holds (True) or `seconds` pass (False)."""
        deadline = time.monotonic() + seconds
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
        return True

    def planner_ready(self) -> bool:
        return (self.seen.hypotheses is not None and self.seen.planner_status is not None
                and self.pub_reward is not None and any(
                    i.node_name == "planner" for i in self.node.get_subscriptions_info_by_topic(
                        self.pub_reward.topic_name)) and self.pub_reward.get_subscription_count() >= 1)

    def observer_ready(self) -> bool:
        status = self.seen.observer_status or {}
        return (self.sub_belief.get_publisher_count() >= 1 and self.sub_estimate.get_publisher_count() >= 1
                and (status.get("matched") or {}).get("pose", 0) >= 1)

    def names(self, n: int) -> list[str]:
        """Hypothesis names for a belief of length n: the planner's, else the observer's world's, else h0..."""
        if self.seen.hypotheses and len(self.seen.hypotheses) == n:
            return self.seen.hypotheses
        world = ((self.seen.observer_status or {}).get("config") or {}).get("world")
        if world:
            try:
                from pedirl_ros.core.world import load_world

                names = list(load_world(str(world)).hypotheses)
                if len(names) == n:
                    return names
            except PedirlError:
                pass
        return [f"h{i}" for i in range(n)]


def _bar(p: float) -> str:
    filled = 0 if not math.isfinite(p) else round(max(0.0, min(1.0, p)) * BAR_WIDTH)
    return "#" * filled + "." * (BAR_WIDTH - filled)


def format_posterior(names: list[str], belief: list[float], truth: str | None = None) -> str:
    """One line per hypothesis, most probable first: name, probability, a bar; '<- taught' marks `truth`."""
    rows = sorted(zip(names, belief, strict=True), key=lambda r: -r[1])
    width = max(len(n) for n in names)
    return "\n".join(f"  {n:<{width}}  {p:6.3f}  {_bar(p)}" + ("  <- taught" if n == truth else "")
                     for n, p in rows)


def teach(reward: str, namespace: str = "", *, timeout: float = 30.0, out: TextIO = sys.stdout) -> int:
    """Publish `reward` once a planner and an observer are up in `namespace`; print each step's estimate
    and the final posterior. ClientError (one line) when either does not appear within `timeout` s."""
    client = _Client(namespace, reward=True)
    try:
        p = client.prefix
        if not client.spin_until(client.planner_ready, timeout):
            raise ClientError(f"no planner on {p}reward within {timeout:g} s ({where()}); start one, e.g. "
                              f"pedirl-planner --ros-args -r __ns:={p.rstrip('/') or '/'}")
        names = client.seen.hypotheses or []
        if reward.strip() not in names:
            raise ClientError(f"{reward!r} is not a hypothesis of the planner's world; valid: {', '.join(names)}")
        if not client.spin_until(client.observer_ready, timeout):
            raise ClientError(f"no observer following {p}pose within {timeout:g} s ({where()}); start one, e.g. "
                              f"pedirl-observer --ros-args -r __ns:={p.rstrip('/') or '/'}")
        before = int(client.seen.planner_status.get("rewards_received", 0))
        queued = int(client.seen.planner_status.get("queued", 0))
        from std_msgs.msg import String

        client.pub_reward.publish(String(data=reward.strip()))

        def our_start() -> dict | None:
            return next((e for e in client.seen.starts if int(e.get("request", 0)) > before), None)

        if not client.spin_until(lambda: our_start() is not None, timeout * (1 + queued)):
            raise ClientError(f"the planner did not start an episode for {reward!r} within "
                              f"{timeout * (1 + queued):g} s")
        start = our_start()
        episode, n_steps = start.get("episode"), int(start.get("n_steps", 0))
        truth = reward.strip()
        print(f"episode {episode}: {start.get('mode')} demonstration of {truth}, {n_steps} steps "
              f"(world {start.get('world')}, namespace {p.rstrip('/') or '/'})", file=out, flush=True)

        def mine() -> list[tuple[dict, list[float]]]:
            return [s for s in client.seen.steps if s[0].get("episode") == episode]

        def ended() -> bool:
            return any(e.get("episode") == episode for e in client.seen.ends)

        step_timeout = 10.0 + 5.0 * float(start.get("step_period", 1.0))
        shown, last = 0, None
        while True:
            for estimate, belief in mine()[shown:]:
                shown, last = shown + 1, belief
                k = names.index(truth) if len(belief) == len(names) else None
                p_true = "" if k is None else f"  P({truth}) {belief[k]:.3f}"
                print(f"step {estimate.get('step'):>3}: best {estimate.get('hypothesis')} "
                      f"{float(estimate.get('probability', math.nan)):.3f}{p_true}  entropy "
                      f"{float(estimate.get('entropy', math.nan)):.3f}", file=out, flush=True)
            if ended() and shown >= n_steps:
                break
            if ended():  # `end` may overtake the last beliefs (another topic): give them a moment
                if not client.spin_until(lambda n=shown: len(mine()) > n, 2.0):
                    break
            elif not client.spin_until(lambda n=shown: len(mine()) > n or ended(), step_timeout):
                raise ClientError(f"episode {episode}: nothing from the planner or the observer for "
                                  f"{step_timeout:g} s")
        if last is None:
            raise ClientError(f"episode {episode} ended without a belief from the observer on {p}belief")
        print(f"final posterior after {shown} steps (observer):", file=out)
        print(format_posterior(client.names(len(last)), last, truth), file=out, flush=True)
        return 0
    finally:
        client.close()


def watch(namespace: str = "", *, timeout: float = 30.0, count: int | None = None,
          out: TextIO = sys.stdout) -> int:
    """Print the observer's belief per hypothesis after every step until interrupted (or `count` steps).
    ClientError when no observer publishes `belief` within `timeout` s."""
    client = _Client(namespace, reward=False)
    try:
        p = client.prefix
        if not client.spin_until(lambda: client.sub_belief.get_publisher_count() >= 1, timeout):
            raise ClientError(f"no observer publishing {p}belief within {timeout:g} s ({where()}); start one, "
                              f"e.g. pedirl-observer --ros-args -r __ns:={p.rstrip('/') or '/'}")
        print(f"watching {p}belief ({where()}); Ctrl-C to stop", file=out, flush=True)
        shown = 0
        while count is None or shown < count:
            client.spin_until(lambda n=shown: len(client.seen.steps) > n, 0.5)
            for estimate, belief in client.seen.steps[shown:]:
                print(f"episode {estimate.get('episode')} step {estimate.get('step')}:", file=out)
                print(format_posterior(client.names(len(belief)), belief), file=out, flush=True)
                shown += 1
                if count is not None and shown >= count:
                    break
        return 0
    finally:
        client.close()
