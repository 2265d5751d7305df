"""The observer node: online Bayesian reward inference (Eq. 3) from the demonstrator's positions.

Positions arrive on `pose` as `pose_type` = pose (geometry_msgs/PoseStamped, the planner's or a robot's),
pose_with_covariance (geometry_msgs/PoseWithCovarianceStamped, e.g. amcl) or odometry (nav_msgs/Odometry),
over `pose_qos` = reliable or best_effort, at any rate. The one observation pipeline of the core
(core.observation: cell entry with hysteresis, gap fills, refusals, and the observer model, literal or
pragmatic) turns them into steps; after every step the node publishes `belief` (the posterior) and then
`estimate` (JSON). Episodes: the planner's `start` event begins one (anchored in its start cell); with no
planner the first accepted position begins one; entering an absorbing cell ends it; the `~/reset` service
(std_srvs/Trigger) begins a fresh one, announced on `observed_episode`. Refused input is warned about
(rate-limited), counted and reported on `status`, `/diagnostics` and in `estimate`; the node stays alive.
"""

from __future__ import annotations

import sys
import threading

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from pedirl_ros import __version__
from pedirl_ros.bag.contract import POSITION_READERS, SAMPLE_READERS
from pedirl_ros.bag.errors import BagError
from pedirl_ros.core import observation
from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.limits import LIMITS, MIB, quote
from pedirl_ros.core.observation import QUIET_UPDATE, ObservationPipeline, ObserverConfig, ObserverModel, Sample
from pedirl_ros.core.params import DEFAULT_PARAMS, NODE_RANGES
from pedirl_ros.core.pragmatic import OBSERVER_MODELS, PragmaticObserver
from pedirl_ros.core.safeload import try_json
from pedirl_ros.nodes import conversions
from pedirl_ros.nodes.common import (
    DIAGNOSTICS_PERIOD_S,
    ERROR,
    SPIN_TIMEOUT_S,
    STATUS_CHECK_PERIOD_S,
    WARN,
    HealthReporter,
    NodeConfigError,
    Problem,
    Refusals,
    declare,
    declare_grid,
    run_node,
    serialized,
)
from pedirl_ros.nodes.live_map import LiveMap
from pedirl_ros.nodes.planner import load_world_param
from pedirl_ros.nodes.qos import LATCHED, STREAM
from pedirl_ros.nodes.sequencer import EpisodeSequencer
from pedirl_ros.nodes.take_thread import TakeThread

INPUT_QUEUE = QoSProfile(depth=10_000, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE)
BEST_EFFORT_INPUT = QoSProfile(depth=10_000, history=HistoryPolicy.KEEP_LAST,
                               reliability=ReliabilityPolicy.BEST_EFFORT)
POSE_TYPES = {"pose": PoseStamped, "pose_with_covariance": PoseWithCovarianceStamped, "odometry": Odometry}
POSE_QOS = {"reliable": INPUT_QUEUE, "best_effort": BEST_EFFORT_INPUT}

REFUSAL_REASONS = (*observation.REFUSAL_REASONS, "undecodable", "bad_episode_event", "bad_hypotheses")
"""Every refusal key the observer can report (msg_docs/topics.md explains each)."""


def episode_event_problem(text: str) -> tuple[dict, str]:
    """(event, "") for a well-formed `episode` message, else ({}, the reason): JSON within the limits of
    core/safeload.py (no NaN/Infinity/1e999, nesting), an object whose `event` is start or end, an integer
    (or absent) `episode`, and an `n_steps` (if any) an integer in [0, LIMITS.episode_steps]."""
    event, problem = try_json(text, max_bytes=LIMITS.message_bytes)
    if problem:
        return {}, f"episode message is not start/end JSON: {problem}"
    if not isinstance(event, dict):
        return {}, f"episode message is not a JSON object: {quote(text)}"
    kind = event.get("event")
    if kind not in ("start", "end"):
        return {}, f"unknown episode event {quote(kind)}"
    for key, high in (("episode", None), ("n_steps", LIMITS.episode_steps)):
        value = event.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < 0 or (high and value > high):
            bound = f" in [0, {high:,}]" if high else " >= 0"
            return {}, f"episode event {kind}: {key} must be an integer{bound}, got {quote(value)}"
    return event, ""


def sample_of(msg: PoseStamped) -> Sample:
    """The position, stamp, frame and any other problem of a PoseStamped, for the pipeline."""
    pose = msg.pose
    o = pose.orientation
    reason, detail = observation.message_problem(pose.position.z, (o.x, o.y, o.z, o.w))
    stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return Sample(pose.position.x, pose.position.y, stamp, msg.header.frame_id, reason, detail)


class ObserverNode(Node):
    """Bayesian observer of the demonstrator's (or a robot's) positions on `pose`."""

    def __init__(self) -> None:
        super().__init__("observer")
        world_name = declare(self, "world", "exp2", "shipped world name (exp2) or path to a world YAML",
                             read_only=True)
        d = DEFAULT_PARAMS
        temperature = declare(self, "lambda", d.temperature, "Boltzmann temperature lambda of the observer's "
                              "model of the demonstrator (larger = more random)", float_range=NODE_RANGES["lambda"],
                              read_only=True)
        prior = declare(self, "prior", [0.0], "prior probabilities over hypotheses in world order; [0.0] or "
                        "[] = uniform", read_only=True)
        self.frame_id = declare(self, "frame_id", conversions.DEFAULT_FRAME, "expected frame of the poses",
                                read_only=True)
        model = declare(self, "model", "literal", "literal (Eq. 3: inverts the doer) or pragmatic (inverts the "
                        "showing teacher of Eq. 5)", read_only=True, constraints="one of: literal, pragmatic")
        alpha = declare(self, "alpha", d.alpha, "model pragmatic: the teacher's alpha (Eq. 5)", read_only=True,
                        float_range=NODE_RANGES["alpha"])
        l_max = declare(self, "l_max", d.l_max, "model pragmatic: l_max of the teacher's kept set", read_only=True,
                        int_range=NODE_RANGES["l_max"])
        p_min = declare(self, "p_min", d.p_min, "model pragmatic: p_min of the teacher's kept set", read_only=True,
                        float_range=NODE_RANGES["p_min"])
        max_model_mb = declare(self, "max_model_mb", float(LIMITS.trajectory_bytes // MIB), "model pragmatic: "
                               "memory budget of the teacher's model, MiB", read_only=True,
                               float_range=NODE_RANGES["max_model_mb"])
        self.pose_type = declare(self, "pose_type", "pose", "message type on `pose`: pose (PoseStamped), "
                                 "pose_with_covariance (PoseWithCovarianceStamped) or odometry (nav_msgs/Odometry)",
                                 read_only=True, constraints="one of: pose, pose_with_covariance, odometry")
        pose_qos = declare(self, "pose_qos", "reliable", "reliability of the `pose` subscription: reliable, or "
                           "best_effort for sensor-data publishers", read_only=True,
                           constraints="one of: reliable, best_effort")
        margin = declare(self, "entry_margin", observation.DEFAULT_ENTRY_MARGIN, "hysteresis: a cell is entered "
                         "once the position is this far inside it (fraction of a cell)", read_only=True,
                         float_range=(0.0, 0.49))
        max_fill = declare(self, "max_fill", observation.DEFAULT_MAX_FILL, "most cells a gap fill may add (a "
                           "corner cut, a skipped cell); a farther move re-anchors as a jump", read_only=True,
                           int_range=(1, 8))
        map_topic = declare(self, "map_topic", "", "nav_msgs/OccupancyGrid topic (transient local, as map_server "
                            "publishes 'map') whose grid replaces the world file's; the grid's placement is then "
                            "the map's origin; empty = the world file's own grid (docs/maps.md)", read_only=True)
        if model not in OBSERVER_MODELS:
            raise NodeConfigError(f"parameter 'model': expected one of {', '.join(OBSERVER_MODELS)}, got {model!r}")
        if self.pose_type not in POSE_TYPES:
            raise NodeConfigError(f"parameter 'pose_type': expected one of {', '.join(POSE_TYPES)}, got "
                                  f"{self.pose_type!r}")
        if pose_qos not in POSE_QOS:
            raise NodeConfigError(f"parameter 'pose_qos': expected one of {', '.join(POSE_QOS)}, got {pose_qos!r}")
        prior_values = None if list(prior) in ([], [0.0]) else tuple(float(p) for p in prior)
        self._model_args = {"model": model, "temperature": float(temperature), "prior": prior_values,
                            "alpha": float(alpha), "l_max": int(l_max), "p_min": float(p_min),
                            "entry_margin": float(margin), "max_fill": int(max_fill), "frame_id": self.frame_id,
                            "max_model_mb": float(max_model_mb)}
        self.config = {"world": None, "lambda": float(temperature),
                       "prior": [] if prior_values is None else list(prior_values),
                       "entry_margin": float(margin), "max_fill": int(max_fill), "frame_id": self.frame_id,
                       "pose_type": self.pose_type, "pose_qos": pose_qos, "model": model}
        if model == "pragmatic":
            self.config.update({"alpha": float(alpha), "l_max": int(l_max), "p_min": float(p_min)})
        self.refusals = Refusals(self.get_logger())
        self.world = None
        self.pipeline: ObservationPipeline | None = None
        self.live_map: LiveMap | None = None
        if map_topic:
            declare_grid(self, None)  # declared as for any world; each live map's own placement is used
        else:
            world = load_world_param(world_name)
            try:
                self._use_world(world, declare_grid(self, world))
            except PedirlError as exc:
                raise NodeConfigError(f"{exc}") from None
        # With the planner's PoseStamped, put `episode` events and poses back in the planner's order (two
        # topics; see sequencer.py). A robot's stream is taken as it comes.
        self.sequencer = EpisodeSequencer(self._handle_episode, self._handle_pose, is_final=self._pose_is_final,
                                          source_alive=self._planner_alive)
        self.episode: int | None = None
        self.episode_source: str | None = None
        self._robot_episodes = 0
        self.steps_total = 0
        self.planner_hypotheses: list[str] | None = None
        self.last_trajectory_length: int | None = None

        self.pub_belief = self.create_publisher(Float64MultiArray, "belief", STREAM)
        self.pub_estimate = self.create_publisher(String, "estimate", STREAM)
        # Latched (the current episode's start): a subscriber that joins after the episode began, or whose
        # match this side has not completed when the first position comes, still gets it.
        self.pub_observed_episode = self.create_publisher(String, "observed_episode", LATCHED)
        # `episode` before `pose`: an executor round serves subscriptions in creation order, so a start event
        # and the first pose that are ready together are taken in the planner's order.
        # Deep input queues: at a step period of 1 ms a busy observer may fall a few thousand poses behind.
        # A robot's stream is taken raw and decoded by the same code as offline replay (bag.contract), which
        # is also several times cheaper than building the rclpy message (two 36-entry covariance arrays).
        raw = self.pose_type != "pose"
        self._read_sample = SAMPLE_READERS[self.pose_type]
        self._read_position = POSITION_READERS.get(self.pose_type)
        # A robot's stream (one topic, taken as it comes) is taken on a thread of its own (TakeThread), raw,
        # and the rest of the node is spun by rclpy's events executor (run_node): at 100 Hz odometry the
        # default executor rebuilding the Python wait set of this node's ~40 entities for each message cost
        # more than the observation itself, and the events executor's dispatch of each message more than
        # this thread in paired runs (docs/benchmarks.md). Every callback of the node then holds `_lock`. The
        # planner's PoseStamped keep the single-threaded executor, whose rounds serve `episode` before `pose`
        # (see above), and no lock.
        self.events_executor = raw
        self._lock = threading.RLock() if raw else None
        lock = self._lock
        self._pose_thread: TakeThread | None = None
        if raw:
            self._pose_thread = TakeThread(self, POSE_TYPES[self.pose_type], "pose", POSE_QOS[pose_qos],
                                           self._on_raw_pose, self._lock)
        self._inputs = {
            "episode": self.create_subscription(String, "episode", serialized(lock, self._on_episode),
                                                INPUT_QUEUE),
            "pose": self._pose_thread or self.create_subscription(PoseStamped, "pose", self._on_pose,
                                                                  POSE_QOS[pose_qos]),
        }
        self.config["pose_topic"] = self._inputs["pose"].topic_name
        self.create_subscription(String, "hypotheses", serialized(lock, self._on_hypotheses), LATCHED)
        self.create_subscription(PoseArray, "trajectory", serialized(lock, self._on_trajectory), LATCHED)
        self.create_service(Trigger, "~/reset", serialized(lock, self._on_reset))
        if self.pose_type == "pose":  # only the planner's PoseStamped are sequenced
            self.create_timer(0.1, self.sequencer.release_overdue)
        self.get_logger().info(
            f"observer model {model}" + (f" (teacher alpha {float(alpha):g}, l_max {int(l_max)}, p_min "
                                         f"{float(p_min):g}; literal fallback off the kept set)"
                                         if model == "pragmatic" else " (Eq. 3)")
            + f"; positions on {self.config['pose_topic']} as {POSE_TYPES[self.pose_type].__name__} ({pose_qos}), "
            f"entry margin {float(margin):g} cell")
        self.health = HealthReporter(self, self._status_fields, refusals=self.refusals, problems=self._problems,
                                     watch=lambda: (self._matched_publishers(), self._subscribers()), lock=lock,
                                     check_period_s=DIAGNOSTICS_PERIOD_S if raw else STATUS_CHECK_PERIOD_S)
        # A robot's stream: every wake-up of this process counts (about 0.3 ms of CPU each on a small VM,
        # docs/benchmarks.md), so one health timer at 1 Hz, and run_node waits for it (a signal is acted on
        # within a second), not 10 times a second.
        self.spin_timeout_s = 2 * DIAGNOSTICS_PERIOD_S if raw else SPIN_TIMEOUT_S
        if map_topic:
            self.live_map = LiveMap(self, map_topic, world_name, self.frame_id, self.refusals, self._on_new_world,
                                    lock=lock)
        self.health.publish()
        if self._pose_thread is not None:
            self._pose_thread.start()

    def spin_step(self, executor, timeout_sec: float) -> None:
        """One turn of run_node's loop: the executor's, after raising what ended the pose thread, if anything."""
        if self._pose_thread is not None and self._pose_thread.error is not None:
            raise self._pose_thread.error
        executor.spin_once(timeout_sec=timeout_sec)

    def finish(self) -> None:
        """On SIGINT/SIGTERM (run_node), before it waits for the last beliefs to be acknowledged: stop taking
        the robot's stream (the batch in hand is still observed and published)."""
        if self._pose_thread is not None:
            self._pose_thread.stop()

    close = finish
    """Also when run_node ends otherwise (before the node is destroyed); stopping twice does nothing."""

    def _use_world(self, world, grid) -> None:
        """Observe in `world`, placed by `grid` (a GridFrame): the model, the pipeline, the config shown."""
        config = ObserverConfig(cell_size=grid.cell_size, origin=(grid.origin_x, grid.origin_y, grid.yaw),
                                **self._model_args)
        model = ObserverModel(world, config)
        self.world, self.model = world, model
        self.pipeline = ObservationPipeline(model)
        self.observer = self.pipeline.observer
        self.cell_size = grid.cell_size
        self.config.update({"world": world.name, "cell_size": grid.cell_size,
                            "grid_origin": [grid.origin_x, grid.origin_y, grid.yaw]})

    def _on_new_world(self, world) -> None:
        """A live map made a new world: observe in it from now on (a running episode starts afresh)."""
        try:
            self._use_world(world, world.frame)
        except PedirlError as exc:
            self.refusals.refuse("bad_map", str(exc), error=True)
            return
        self.episode, self.episode_source = None, None
        self.health.mark()

    def _waiting_for_map(self, what: str) -> bool:
        """True (and the input counted as refused) while a live map has not arrived yet."""
        if self.pipeline is not None:
            return False
        self.live_map.refuse_until_map(what)  # type: ignore[union-attr]
        return True

    # ------------------------------------------------------------------ inputs

    def _on_episode(self, msg: String) -> None:
        if self._waiting_for_map("episode event"):
            return
        event, problem = episode_event_problem(msg.data)
        if problem:
            self.refusals.refuse("bad_episode_event", problem)
        elif self.pose_type == "pose":
            self.sequencer.event(msg, event)
        else:
            self._handle_episode(msg, event)

    def _handle_episode(self, msg: String, event: dict) -> None:
        """A start or end event, in its turn among the poses. `end` changes nothing: the episode ends in its
        absorbing cell (a robot may still be on its way when the planner's timeline ends)."""
        if event["event"] == "start":
            cell = event.get("start_cell")
            valid = (isinstance(cell, list) and len(cell) == 2
                     and all(isinstance(c, int) and not isinstance(c, bool) for c in cell))
            self.pipeline.start(tuple(cell) if valid else None)
            episode = event.get("episode")
            self.episode = episode if isinstance(episode, int) and not isinstance(episode, bool) else None
            self.episode_source = "planner"
            self.health.mark()  # status shows the new episode

    def _on_reset(self, request, response):
        """~/reset (std_srvs/Trigger): a fresh episode, anchored at the next accepted position."""
        if self.pipeline is None:
            response.success = False
            response.message = f"no map received on '{self.live_map.topic}' yet"  # type: ignore[union-attr]
            return response
        self._start_robot_episode("reset")
        response.success = True
        response.message = f"episode {self.episode} started; anchored at the next accepted position"
        return response

    def _start_robot_episode(self, why: str) -> None:
        self._robot_episodes += 1
        self.pipeline.start(None)
        self.episode = self._robot_episodes
        self.episode_source = "robot"
        self.health.mark()
        self.pub_observed_episode.publish(conversions.json_string(
            {"event": "start", "episode": self.episode, "source": "robot", "why": why}))

    def _on_hypotheses(self, msg: String) -> None:
        data, problem = try_json(msg.data, max_bytes=LIMITS.message_bytes)
        names = data.get("hypotheses") if isinstance(data, dict) else None
        if not problem and not (isinstance(names, list) and 0 < len(names) <= LIMITS.hypotheses
                                and all(isinstance(n, str) and 0 < len(n) <= 200 for n in names)):
            problem = "expected {\"hypotheses\": [names...]}"
        if problem:
            self.refusals.refuse("bad_hypotheses", f"'hypotheses' message refused: {problem}: {quote(msg.data)}")
            return
        self.planner_hypotheses = names
        if self.world is not None and names != list(self.world.hypotheses):
            self.get_logger().error(
                f"the planner's hypotheses {names} differ from this observer's world {self.world.name} "
                f"{list(self.world.hypotheses)}: beliefs follow the observer's order"
            )
        self.health.mark()

    def _on_trajectory(self, msg: PoseArray) -> None:
        self.last_trajectory_length = len(msg.poses)
        self.health.mark()

    def _on_pose(self, msg: PoseStamped) -> None:
        if self._waiting_for_map("pose"):
            return
        self.sequencer.pose(msg)

    def _on_raw_pose(self, data: bytes) -> None:
        """A serialized PoseWithCovarianceStamped or Odometry, in arrival order (on the pose thread, holding
        `_lock`)."""
        position = self._read_position(data)  # a problem-free message's Sample fields, else None
        if position is not None and self.pipeline is not None and self.pipeline.dwelling(*position):
            return  # dwelling in its cell: most messages of a robot's stream
        if self.pipeline is None and self._waiting_for_map("pose"):
            return
        if position is not None:
            sample = Sample(*position)
        else:  # decoded in full: what is wrong with it is refused with its reason
            try:
                sample = self._read_sample(data)
            except BagError as exc:
                self.refusals.refuse("undecodable", f"{self.pose_type} message: {exc}")
                return
        self._handle_sample(sample)

    def _planner_alive(self) -> bool:
        """A planner still publishes `episode`: what the sequencer waits for will still be delivered."""
        return self.count_publishers(self._inputs["episode"].topic_name) > 0

    def _pose_is_final(self, msg: PoseStamped) -> bool:
        """The pose is inside an absorbing cell: the planner's last pose of an episode."""
        u, v = self.pipeline.tracker.placement.point_to_grid(msg.pose.position.x, msg.pose.position.y)
        try:
            cell = (int(u // 1), int(v // 1))
        except (ValueError, OverflowError):
            return False
        return self.world.has_cell(cell) and bool(self.world.absorbing[self.world.state(cell)])

    def _handle_pose(self, msg: PoseStamped) -> None:
        """One pose, in its turn among the episode events."""
        self._handle_sample(sample_of(msg))

    def _handle_sample(self, sample: Sample) -> None:
        if not self.pipeline.active:
            if self._inputs["episode"].get_publisher_count() > 0:
                self.pipeline.start(None)  # a planner is present but its `start` has not come: as if it had
            else:
                self._start_robot_episode("first position")  # no planner: the robot drives the episode
        update = self.pipeline.feed(sample)
        if update is QUIET_UPDATE:  # dwelling: most positions of a robot's stream
            return
        refusal = update.outcome.refusal
        if refusal is not None:
            reason, detail = refusal
            self.refusals.refuse(reason, f"{detail} (episode {self.episode})")
        steps = update.outcome.steps
        first = len(self.pipeline.steps) - len(steps) + 1
        for k, (log_post, step) in enumerate(zip(update.log_posteriors, steps, strict=True)):
            self.steps_total += 1
            self._publish_belief(log_post, step, first + k, k == len(steps) - 1 and self.pipeline.ended)

    # ------------------------------------------------------------------ outputs

    def _publish_belief(self, log_post: np.ndarray, step: observation.Step, number: int, ended: bool) -> None:
        """belief, then estimate, for the log posterior float[n_hypotheses] after `step`, the episode's
        `number`-th; `ended`: it entered an absorbing cell."""
        # Plain floats and pre-serialized messages: a few hypotheses, and one of these per step of a robot.
        posterior = np.exp(log_post).tolist()
        self.pub_belief.publish(conversions.belief_bytes(posterior))
        best = posterior.index(max(posterior))
        entropy = -sum(p * lp for p, lp in zip(posterior, log_post.tolist(), strict=True) if p > 0)
        self.pub_estimate.publish(conversions.json_bytes({
            "episode": self.episode, "source": self.episode_source, "step": number,
            "cell": list(self.world.cell(step.next_state)), "filled": step.filled, "ended": bool(ended),
            "hypothesis": self.world.hypotheses[best],
            "probability": posterior[best], "entropy": entropy, "refused": self.refusals.total,
            "model": self.config["model"],
            **({"on_tree": self.observer.on_tree} if isinstance(self.observer, PragmaticObserver) else {}),
        }))

    def _matched_publishers(self) -> dict[str, int]:
        """Publishers matched with the `episode` and `pose` subscriptions (so others can wait for them)."""
        return {name: sub.get_publisher_count() for name, sub in self._inputs.items()}

    def _subscribers(self) -> dict[str, int]:
        """Subscriptions matched with the `belief`, `estimate` and `observed_episode` publishers (the writers'
        side of the match)."""
        return {"belief": self.pub_belief.get_subscription_count(),
                "estimate": self.pub_estimate.get_subscription_count(),
                "observed_episode": self.pub_observed_episode.get_subscription_count()}

    def _problems(self) -> list[Problem]:
        """ERROR when the planner's hypotheses are not this observer's; WARN while no demonstrator publishes."""
        found: list[Problem] = []
        if self.world is None:
            found.append((WARN, f"no map received on '{self.live_map.topic}' yet"))  # type: ignore[union-attr]
        elif self.planner_hypotheses is not None and self.planner_hypotheses != list(self.world.hypotheses):
            found.append((ERROR, f"the planner's hypotheses {self.planner_hypotheses} differ from world "
                                 f"{self.world.name}'s {list(self.world.hypotheses)}"))
        if self._inputs["pose"].get_publisher_count() == 0:
            found.append((WARN, "no publisher on 'pose'"))
        return found

    def _status_fields(self) -> dict:
        """The observer's `status` fields (the reporter adds level, message and the refusal counts)."""
        return {
            "matched": self._matched_publishers(), "subscribers": self._subscribers(),
            "node": self.get_fully_qualified_name(), "version": __version__, "config": self.config,
            "episode": self.episode, "episode_source": self.episode_source, "steps": self.steps_total,
            "planner_hypotheses": self.planner_hypotheses, "last_trajectory_poses": self.last_trajectory_length,
            "reordered": self.sequencer.reordered, "resynced": self.sequencer.resynced,
            **({"map": self.live_map.status()} if self.live_map is not None else {}),
        }


def main(args: list[str] | None = None) -> int:
    return run_node("observer", ObserverNode, args)


if __name__ == "__main__":
    sys.exit(main())
