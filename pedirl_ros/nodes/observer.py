"""The observer node: online Bayesian reward inference (Eq. 3) from the demonstrator's poses.

Each pose becomes a cell (conversions.pose_to_cell), each move between adjacent cells an action
(World.action_between), and the core's IncrementalObserver adds it (with `model: pragmatic`, the
PragmaticObserver of core.pragmatic, which inverts the showing teacher instead). After every action it publishes
`belief` (the posterior) and then `estimate` (JSON); it resets on `episode` start. Refused input is
warned about (rate-limited), skipped, counted and reported on `status`, `/diagnostics` and in `estimate`.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String

from pedirl_ros import __version__
from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.model import ModelParams, build_model
from pedirl_ros.core.observer import IncrementalObserver
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.pragmatic import OBSERVER_MODELS, PragmaticObserver
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.nodes import conversions
from pedirl_ros.nodes.common import ERROR, WARN, HealthReporter, NodeConfigError, Problem, Refusals, declare, run_node
from pedirl_ros.nodes.planner import LATCHED, STREAM, load_world_param
from pedirl_ros.nodes.sequencer import EpisodeSequencer

INPUT_QUEUE = QoSProfile(depth=10_000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)

REFUSAL_REASONS = (
    "not_finite", "off_grid", "wall", "off_center", "wrong_frame", "repeated", "jump", "after_absorbing",
    "out_of_order", "bad_episode_event",
)
"""Every refusal key the observer can report (msg_docs/topics.md explains each)."""


class ObserverNode(Node):
    """Literal Bayesian observer of the demonstrator on `pose` (Eq. 3 with the doing policy of Eq. 2)."""

    def __init__(self) -> None:
        super().__init__("observer")
        world_name = declare(self, "world", "exp2", "shipped world name (exp2) or path to a world YAML",
                             read_only=True)
        temperature = declare(self, "lambda", 2.0, "Boltzmann temperature lambda of the observer's model "
                              "of the demonstrator (larger = more random)", float_range=(1e-3, 1e3),
                              read_only=True)
        prior = declare(self, "prior", [0.0], "prior probabilities over hypotheses in world order; [0.0] or "
                        "[] = uniform", read_only=True)
        self.cell_size = declare(self, "cell_size", 1.0, "cell side in metres", read_only=True,
                                 float_range=(1e-3, 1e3))
        self.tolerance = declare(self, "cell_tolerance", 0.25, "largest distance (metres, per axis) of a pose "
                                 "from its cell centre", float_range=(0.0, 1e3))
        self.frame_id = declare(self, "frame_id", conversions.DEFAULT_FRAME, "expected frame of the poses",
                                read_only=True)
        model = declare(self, "model", "literal", "literal (Eq. 3: inverts the doer) or pragmatic (inverts the "
                        "showing teacher of Eq. 5, issue 6)", read_only=True, constraints="one of: literal, pragmatic")
        alpha = declare(self, "alpha", 1.0, "model pragmatic: the teacher's alpha (Eq. 5)", read_only=True,
                        float_range=(0.0, 50.0))
        l_max = declare(self, "l_max", 9, "model pragmatic: l_max of the teacher's kept set", read_only=True,
                        int_range=(1, 40))
        p_min = declare(self, "p_min", 1e-6, "model pragmatic: p_min of the teacher's kept set", read_only=True,
                        float_range=(0.0, 0.5))
        if model not in OBSERVER_MODELS:
            raise NodeConfigError(f"parameter 'model': expected one of {', '.join(OBSERVER_MODELS)}, got {model!r}")
        self.world = load_world_param(world_name)
        prior_values = None if list(prior) in ([], [0.0]) else np.array(prior, dtype=float)
        try:
            log_prior = log_prior_from(prior_values, self.world.n_hypotheses)
            log_pi = doing_log_policy(value_iteration(self.world), float(temperature))
            if model == "pragmatic":
                teacher = ModelParams(temperature=float(temperature), alpha=float(alpha), l_max=int(l_max),
                                      p_min=float(p_min),
                                      prior=None if prior_values is None else tuple(float(p) for p in prior_values))
                pragmatic = PragmaticObserver(build_model(self.world, teacher), log_prior)
        except PedirlError as exc:
            raise NodeConfigError(f"{exc}") from None
        self.config = {"world": self.world.name, "lambda": float(temperature),
                       "prior": [] if prior_values is None else [float(p) for p in prior_values],
                       "cell_size": self.cell_size, "cell_tolerance": float(self.tolerance), "model": model}
        if model == "pragmatic":
            self.config.update({"alpha": float(alpha), "l_max": int(l_max), "p_min": float(p_min)})
            self.observer = pragmatic
        else:
            self.observer = IncrementalObserver(log_pi, log_prior)
        self.get_logger().info(
            f"observer model {model}" + (f" (teacher alpha {float(alpha):g}, l_max {int(l_max)}, p_min "
                                         f"{float(p_min):g}; literal fallback off the kept set)"
                                         if model == "pragmatic" else " (Eq. 3)"))
        self.refusals = Refusals(self.get_logger())
        # Puts `episode` events and poses back in the planner's order (they are two topics; see sequencer.py).
        self.sequencer = EpisodeSequencer(self._handle_episode, self._handle_pose, is_final=self._pose_is_final)
        self.episode: int | None = None
        self.prev_state: int | None = None
        self.prev_stamp: int | None = None
        self.steps_total = 0
        self.planner_hypotheses: list[str] | None = None
        self.last_trajectory_length: int | None = None

        self.pub_belief = self.create_publisher(Float64MultiArray, "belief", STREAM)
        self.pub_estimate = self.create_publisher(String, "estimate", STREAM)
        # `episode` before `pose`: an executor round serves subscriptions in creation order, so a start event
        # and the first pose that are ready together are taken in the planner's order.
        # Deep input queues: at a step period of 1 ms a busy observer may fall a few thousand poses behind.
        self._inputs = {
            "episode": self.create_subscription(String, "episode", self._on_episode, INPUT_QUEUE),
            "pose": self.create_subscription(PoseStamped, "pose", self._on_pose, INPUT_QUEUE),
        }
        self.create_subscription(String, "hypotheses", self._on_hypotheses, LATCHED)
        self.create_subscription(PoseArray, "trajectory", self._on_trajectory, LATCHED)
        self.create_timer(0.1, self.sequencer.release_overdue)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.health = HealthReporter(self, self._status_fields, refusals=self.refusals, problems=self._problems,
                                     watch=self._matched_publishers)
        self.health.publish()

    def _on_set_parameters(self, params) -> SetParametersResult:
        for param in params:
            if param.name == "cell_tolerance":
                self.tolerance = float(param.value)
                self.config["cell_tolerance"] = self.tolerance
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ inputs

    def _on_episode(self, msg: String) -> None:
        import json

        try:
            event = json.loads(msg.data)
            kind = event["event"]
        except (ValueError, TypeError, KeyError):
            self.refusals.refuse("bad_episode_event", f"episode message is not start/end JSON: {msg.data[:80]!r}")
            return
        if kind in ("start", "end"):
            self.sequencer.event(msg, event)
        else:
            self.refusals.refuse("bad_episode_event", f"unknown episode event {kind!r}")

    def _handle_episode(self, msg: String, event: dict) -> None:
        """A start or end event, in its turn among the poses."""
        kind = event["event"]
        if kind == "start":
            self.observer.reset()
            self.episode = event.get("episode")
            self.prev_state = None
            self.prev_stamp = None
            self.health.mark()  # status shows the new episode
        elif kind == "end":
            self.episode = None
            self.prev_state = None
            self.prev_stamp = None

    def _on_hypotheses(self, msg: String) -> None:
        import json

        try:
            names = list(json.loads(msg.data)["hypotheses"])
        except (ValueError, TypeError, KeyError):
            self.get_logger().warning(f"'hypotheses' is not the expected JSON: {msg.data[:80]!r}")
            return
        self.planner_hypotheses = names
        if names != list(self.world.hypotheses):
            self.get_logger().error(
                f"the planner's hypotheses {names} differ from this observer's world {self.world.name} "
                f"{list(self.world.hypotheses)}: beliefs follow the observer's order"
            )
        self.health.mark()

    def _on_trajectory(self, msg: PoseArray) -> None:
        self.last_trajectory_length = len(msg.poses)
        self.health.mark()

    def _on_pose(self, msg: PoseStamped) -> None:
        self.sequencer.pose(msg)

    def _pose_is_final(self, msg: PoseStamped) -> bool:
        """The pose is on an absorbing cell: the planner's last pose of an episode."""
        reading = conversions.pose_to_cell(
            self.world, msg.pose.position.x, msg.pose.position.y, self.cell_size, self.tolerance
        )
        return reading.cell is not None and bool(self.world.absorbing[self.world.state(reading.cell)])

    def _handle_pose(self, msg: PoseStamped) -> None:
        """One pose, in its turn among the episode events."""
        where = f"pose {msg.pose.position.x!r}, {msg.pose.position.y!r} (episode {self.episode})"
        if msg.header.frame_id != self.frame_id:
            self.refusals.refuse("wrong_frame", f"{where}: frame {msg.header.frame_id!r}, expected "
                                 f"{self.frame_id!r}")
            return
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if not all(math.isfinite(v) for v in (msg.pose.position.z, msg.pose.orientation.w)):
            self.refusals.refuse("not_finite", f"{where}: z or orientation is not finite")
            return
        reading = conversions.pose_to_cell(
            self.world, msg.pose.position.x, msg.pose.position.y, self.cell_size, self.tolerance
        )
        if reading.cell is None:
            self.refusals.refuse(reading.reason, reading.detail)
            return
        if self.prev_stamp is not None and stamp < self.prev_stamp:
            self.refusals.refuse("out_of_order", f"{where}: stamp {stamp} ns is before the previous {self.prev_stamp}")
            return
        state = self.world.state(reading.cell)
        if self.prev_state is None:
            self.observer.reset()
            self.prev_state, self.prev_stamp = state, stamp
            return
        if state == self.prev_state:
            self.refusals.refuse("repeated", f"{where}: same cell {reading.cell} as the previous pose")
            return
        action = self.world.action_between(self.prev_state, state)
        if action is None:
            self.refusals.refuse("jump", f"{where}: cell {reading.cell} is not adjacent to "
                                 f"{self.world.cell(self.prev_state)}")
            return
        if self.world.absorbing[self.prev_state]:
            self.refusals.refuse("after_absorbing", f"{where}: the previous cell "
                                 f"{self.world.cell(self.prev_state)} is absorbing; the episode has ended")
            return
        log_post = self.observer.update(self.prev_state, action)
        self.prev_state, self.prev_stamp = state, stamp
        self.steps_total += 1
        self._publish_belief(log_post)

    # ------------------------------------------------------------------ outputs

    def _publish_belief(self, log_post: np.ndarray) -> None:
        """belief, then estimate, for the log posterior float[n_hypotheses] after the latest action."""
        posterior = np.exp(log_post)
        self.pub_belief.publish(conversions.belief_array(posterior))
        best = int(np.argmax(posterior))
        with np.errstate(invalid="ignore"):
            entropy = float(-np.sum(np.where(posterior > 0, posterior * log_post, 0.0)))
        self.pub_estimate.publish(conversions.json_string({
            "episode": self.episode, "step": self.observer.n_steps, "hypothesis": self.world.hypotheses[best],
            "probability": float(posterior[best]), "entropy": entropy, "refused": self.refusals.total,
            "model": self.config["model"],
            **({"on_tree": self.observer.on_tree} if isinstance(self.observer, PragmaticObserver) else {}),
        }))

    def _matched_publishers(self) -> dict[str, int]:
        """Publishers matched with the `episode` and `pose` subscriptions (so others can wait for them)."""
        return {name: sub.get_publisher_count() for name, sub in self._inputs.items()}

    def _problems(self) -> list[Problem]:
        """ERROR when the planner's hypotheses are not this observer's; WARN while no demonstrator publishes."""
        found: list[Problem] = []
        if self.planner_hypotheses is not None and self.planner_hypotheses != list(self.world.hypotheses):
            found.append((ERROR, f"the planner's hypotheses {self.planner_hypotheses} differ from world "
                                 f"{self.world.name}'s {list(self.world.hypotheses)}"))
        if self._inputs["pose"].get_publisher_count() == 0:
            found.append((WARN, "no publisher on 'pose'"))
        return found

    def _status_fields(self) -> dict:
        """The observer's `status` fields (the reporter adds level, message and the refusal counts)."""
        return {
            "matched": self._matched_publishers(),
            "node": self.get_fully_qualified_name(), "version": __version__, "config": self.config,
            "episode": self.episode, "steps": self.steps_total,
            "planner_hypotheses": self.planner_hypotheses, "last_trajectory_poses": self.last_trajectory_length,
            "reordered": self.sequencer.reordered, "resynced": self.sequencer.resynced,
        }


def main(args: list[str] | None = None) -> int:
    return run_node("observer", ObserverNode, args)


if __name__ == "__main__":
    sys.exit(main())
