"""The planner node: on each `reward` message, demonstrates that hypothesis as a pose sequence.

Topics (relative, see msg_docs/topics.md): subscribes `reward`; publishes `episode`, `trajectory`, `plan`
(nav_msgs/Path, for a robot to execute), `pose`, `hypotheses`, `world_markers`, `status`, and its health on
`/diagnostics`. The demonstration is TrajectoryModel.select(h, mode, selection, rng) of the core; the model
is built once per world and parameter set and cached. Requests that arrive during an episode are queued and
run in order.

Models are built (and belief plans searched) on a worker thread, so that the parameter services, `status`,
`/diagnostics` and the `reward` queue stay responsive while a large model is enumerated. Parameters are
validated together when they are set: with the exact planner, an l_max/p_min the world cannot serve or a
model far over the memory budget (`max_model_mb`, core/limits.py) is rejected with the reason in the
result. A request no planner can serve (a model that outgrows the budget while it is built) is refused,
counted as `unservable` with the reason on `status` and `/diagnostics`, and the node carries on.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future

import numpy as np
from geometry_msgs.msg import PoseArray, PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from pedirl_ros import __version__
from pedirl_ros.core.belief_planner import BeliefParams, BeliefPlanner
from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.limits import LIMITS, MIB, cut
from pedirl_ros.core.model import MODES, ModelParams, TrajectoryModel, check_request
from pedirl_ros.core.params import DEFAULT_PARAMS, NODE_RANGES
from pedirl_ros.core.planner_choice import DEFAULT_PLANNER, PLANNER_CHOICES, PlannerChoice, build_planner
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.world import World, load_world
from pedirl_ros.nodes import conversions
from pedirl_ros.nodes.common import (
    WARN,
    HealthReporter,
    NodeConfigError,
    Problem,
    Refusals,
    declare,
    declare_grid,
    run_node,
)
from pedirl_ros.nodes.live_map import LiveMap
from pedirl_ros.nodes.qos import LATCHED, STREAM

SELECTIONS = ("sample", "best")
MODEL_PARAMS = ("lambda", "alpha", "l_max", "p_min", "max_model_mb")


def load_world_param(value: str) -> World:
    """The `world` parameter -> World; NodeConfigError (one line) when it does not load."""
    try:
        return load_world(value)
    except PedirlError as exc:
        raise NodeConfigError(f"parameter 'world': {exc}") from None


class PlannerNode(Node):
    """Publishes showing or doing demonstrations of the hypothesis named on `reward`."""

    def __init__(self) -> None:
        super().__init__("planner")
        world_name = declare(self, "world", "exp2", "shipped world name (exp2) or path to a world YAML",
                             read_only=True)
        declare(self, "mode", "showing", "showing (Eq. 5) or doing (Eq. 2); changeable at run time",
                constraints="one of: showing, doing")
        d = DEFAULT_PARAMS
        declare(self, "lambda", d.temperature, "Boltzmann temperature lambda of the doing policy (larger = more "
                "random)", float_range=NODE_RANGES["lambda"])
        declare(self, "alpha", d.alpha, "teacher maximisation alpha of Eq. 5", float_range=NODE_RANGES["alpha"])
        declare(self, "l_max", d.l_max, "maximum trajectory length l_max (Algorithm 1 line 6)",
                int_range=NODE_RANGES["l_max"])
        declare(self, "p_min", d.p_min, "minimum doing probability p_min (Algorithm 1 line 6)",
                float_range=NODE_RANGES["p_min"])
        declare(self, "max_model_mb", float(LIMITS.trajectory_bytes // MIB), "memory budget of one model (the "
                "trajectory set and the distributions over it), MiB: planner auto plans in belief space above it, "
                "exact refuses", float_range=NODE_RANGES["max_model_mb"])
        declare(self, "selection", "sample", "sample a demonstration from P(j|R) or take the best",
                constraints="one of: sample, best")
        seed = declare(self, "seed", 0, "random seed of the demonstrations", read_only=True,
                       int_range=(0, 2**31 - 1))
        declare(self, "step_period", 0.5, "seconds between two poses", float_range=(1e-4, 60.0))
        self.frame_id = declare(self, "frame_id", conversions.DEFAULT_FRAME, "frame of every stamped message",
                                read_only=True)
        self.planner = declare(self, "planner", DEFAULT_PLANNER, "auto: exact when the estimated trajectory set "
                               "fits the budget, else belief (docs/planners.md); exact: enumerate the kept set "
                               "(Algorithm 1); belief: belief-space beam search, no enumeration",
                               read_only=True, constraints="one of: auto, exact, belief")
        map_topic = declare(self, "map_topic", "", "nav_msgs/OccupancyGrid topic (transient local, as map_server "
                            "publishes 'map') whose grid replaces the world file's; empty = the world file's own "
                            "grid (docs/maps.md)", read_only=True)
        belief_weight = declare(self, "belief_weight", BeliefParams.weight, "planner belief: weight of the gain "
                                "in the observer's log posterior on the truth", read_only=True,
                                float_range=(0.0, 1e6))
        belief_l_max = declare(self, "belief_l_max", 0, "planner belief: l_max, the most actions per "
                               "demonstration; 0 = chosen per demonstration from the gain (docs/planners.md)",
                               read_only=True, int_range=(0, LIMITS.episode_steps))
        belief_horizon = declare(self, "belief_horizon", 0, "deprecated name of belief_l_max", read_only=True,
                                 int_range=(0, LIMITS.episode_steps))
        if belief_horizon:
            self.get_logger().warning("parameter 'belief_horizon' is deprecated: use 'belief_l_max'")
            belief_l_max = belief_l_max or belief_horizon
        if self.planner not in PLANNER_CHOICES:
            raise NodeConfigError(f"parameter 'planner': expected one of {', '.join(PLANNER_CHOICES)}, got "
                                  f"{self.planner!r}")
        self._belief_params = BeliefParams(weight=float(belief_weight), l_max=int(belief_l_max) or None)
        self._planners: dict[ModelParams, tuple[PlannerChoice, TrajectoryModel | BeliefPlanner]] = {}
        self.world: World | None = None
        self.live_map: LiveMap | None = None
        for name, value in (("mode", self._p("mode")), ("selection", self._p("selection"))):
            problem = self._check(name, value)
            if problem:
                raise NodeConfigError(problem)
        try:
            self._model_params()
        except PedirlError as exc:
            raise NodeConfigError(str(exc)) from None
        self.rng = np.random.default_rng(seed)
        self._log_pi: dict[float, np.ndarray] = {}  # the doing policy per lambda, for _validate
        self._failed: dict[ModelParams, str] = {}  # parameter sets no planner could serve, and why
        self._job: tuple[Future, dict] | None = None
        self._last_refusal: tuple[float, str] | None = None
        self.refusals = Refusals(self.get_logger())
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.pub_episode = self.create_publisher(String, "episode", STREAM)
        self.pub_trajectory = self.create_publisher(PoseArray, "trajectory", LATCHED)
        self.pub_pose = self.create_publisher(PoseStamped, "pose", STREAM)
        self.pub_plan = self.create_publisher(Path, "plan", LATCHED)
        self.pub_hypotheses = self.create_publisher(String, "hypotheses", LATCHED)
        self.pub_markers = self.create_publisher(MarkerArray, "world_markers", LATCHED)
        self.create_subscription(String, "reward", self._on_reward, STREAM)
        self._queue: deque[tuple[int, int]] = deque()
        self._rewards_received = 0
        self._episodes = 0
        self._states: np.ndarray | None = None
        self._step = 0
        self._episode_info: dict = {}
        self._timer = None
        self._pending_world: World | None = None
        if map_topic:
            # cell_size and grid_origin are declared as for any world; each live map's own placement (the
            # world file's cell_size, the map's origin) is what the poses use.
            self._param_grid = declare_grid(self, None)
            self.live_map = LiveMap(self, map_topic, world_name, self.frame_id, self.refusals, self._on_new_world)
        else:
            world = load_world_param(world_name)
            self._param_grid = declare_grid(self, world)
            if self.planner == "exact":
                shortest = int(world.distance_to_absorbing()[world.start])
                if shortest > int(self._p("l_max")):
                    raise NodeConfigError(
                        f"planner exact: world {world.name}'s shortest path to an absorbing cell is {shortest} "
                        f"actions, more than l_max={self._p('l_max')}: nothing to enumerate; use planner auto "
                        "or belief, or raise l_max")
            try:
                self._validate(self._model_params(), world)
            except PedirlError as exc:
                raise NodeConfigError(str(exc)) from None
            self._set_world(world)
        self.health = HealthReporter(self, self._status_fields, refusals=self.refusals, problems=self._problems,
                                     watch=self._subscribers)
        self.health.publish()
        self.create_timer(0.02, self._poll_job)
        self.get_logger().info(
            f"mode {self._p('mode')}, planner {self._planner_text()}; waiting for hypothesis names on 'reward'"
        )

    def _set_world(self, world: World) -> None:
        """Serve `world` from now on: fresh planners, its placement, hypotheses and markers republished."""
        self.world = world
        self._planners.clear()
        self._failed.clear()
        self._log_pi.clear()
        self.grid = world.frame if self.live_map is not None and world.frame is not None else self._param_grid
        self.pub_hypotheses.publish(conversions.json_string({
            "world": world.name, "hypotheses": list(world.hypotheses), "source": world.source,
        }))
        self.pub_markers.publish(self._markers(None))
        self.get_logger().info(f"world {world.name} ({', '.join(world.hypotheses)}), {world.width} x "
                               f"{world.height} cells of {self.grid.cell_size:g} m")

    def _on_new_world(self, world: World) -> None:
        """A live map made a new world: switch now, or after the running episode (or plan)."""
        if self._states is None and self._job is None:
            self._set_world(world)
        else:
            self._pending_world = world

    # ------------------------------------------------------------------ parameters

    def _p(self, name: str):
        return self.get_parameter(name).value

    @staticmethod
    def _check(name: str, value) -> str:
        if name == "mode" and value not in MODES:
            return f"parameter 'mode': expected one of {', '.join(MODES)}, got {value!r}"
        if name == "selection" and value not in SELECTIONS:
            return f"parameter 'selection': expected one of {', '.join(SELECTIONS)}, got {value!r}"
        return ""

    def _model_params(self, overrides: dict | None = None) -> ModelParams:
        values = {name: self._p(name) for name in MODEL_PARAMS} | (overrides or {})
        return ModelParams(temperature=float(values["lambda"]), alpha=float(values["alpha"]),
                           l_max=int(values["l_max"]), p_min=float(values["p_min"]),
                           max_model_mb=float(values["max_model_mb"]))

    def _validate(self, params: ModelParams, world: World | None = None) -> None:
        """ModelError when the exact planner cannot serve the world under `params` (core.model.check_request:
        no absorbing cell within l_max, nothing above p_min, a bound far over the budget). Planners auto
        and belief serve any setting (auto falls back to belief), so they need no check."""
        world = self.world if world is None else world
        if self.planner != "exact" or world is None:
            return
        key = float(params.temperature)
        if key not in self._log_pi:
            self._log_pi[key] = doing_log_policy(value_iteration(world), params.temperature)
        check_request(world, params, self._log_pi[key])

    def _on_set_parameters(self, params) -> SetParametersResult:
        overrides = {}
        for param in params:
            problem = self._check(param.name, param.value)
            if problem:
                return SetParametersResult(successful=False, reason=problem)
            if param.name in MODEL_PARAMS:
                overrides[param.name] = param.value
        if overrides:
            try:
                self._validate(self._model_params(overrides))
            except PedirlError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        for param in params:
            if param.name == "step_period" and self._timer is not None:
                self._restart_timer(float(param.value))
        return SetParametersResult(successful=True)

    def planner_for(self) -> tuple[PlannerChoice, TrajectoryModel | BeliefPlanner]:
        """The planner of the current parameters, chosen (core/planner_choice.py) and built on first use,
        then cached; the choice is logged. PedirlError when the requested planner cannot serve."""
        params = self._model_params()
        if params not in self._planners:
            choice, built = build_planner(self.world, params, self.planner, self._belief_params)
            self.get_logger().info(f"planner {choice.planner} for l_max={params.l_max}, p_min={params.p_min:g}: "
                                   f"{choice.reason}")
            self._planners[params] = (choice, built)
        return self._planners[params]

    def _planner_text(self) -> str:
        l_max = self._belief_params.l_max
        belief = (f"belief-space beam search, weight {self._belief_params.weight:g}, l_max "
                  f"{l_max if l_max else 'from the gain'}")
        return {"exact": "exact (enumeration of the kept set, Algorithm 1)", "belief": f"belief ({belief})",
                "auto": f"auto (exact when the kept set fits the budget, else {belief})"}[self.planner]

    # ------------------------------------------------------------------ episodes

    def _on_reward(self, msg: String) -> None:
        self._rewards_received += 1
        self.health.mark()  # `status` says how many rewards arrived (pedirl teach counts on it)
        name = msg.data.strip()
        if self.world is None:
            self.live_map.refuse_until_map(f"reward {name[:40]!r}")  # type: ignore[union-attr]
            return
        if name not in self.world.hypotheses:
            shown = name if len(name) <= 40 else name[:40] + "..."
            self.refusals.refuse(
                "unknown_hypothesis",
                f"reward {shown!r} is not a hypothesis of world {self.world.name}; valid: "
                f"{', '.join(self.world.hypotheses)}",
                error=True,
            )
            return  # `status` follows within 0.2 s (a timer), so that a flood does not flood it too
        self._queue.append((self.world.hypothesis_index(name), self._rewards_received))
        if self._states is None:
            self._start_next()

    def _plan(self, h: int, mode: str, selection: str) -> tuple[np.ndarray, ModelParams, dict]:
        """On the worker thread: (states int[n_steps + 1], parameters, planner fields for the episode events)
        of one request."""
        choice, built = self.planner_for()
        fields = choice.event_fields()
        if isinstance(built, BeliefPlanner):
            demo = built.plan(h, mode, selection, self.rng)
            fields["l_max"] = int(demo.l_max)  # the belief planner's (the model's l_max is the exact one's)
            return demo.states, built.params, fields
        j = built.select(h, mode, selection, self.rng)
        return built.trajectories.states(j), built.params, fields

    def _start_next(self) -> None:
        """Plan the next queued request on the worker thread, unless one is planned or shown now."""
        while self._queue and self._job is None and self._states is None:
            h, request = self._queue[0]
            params = self._model_params()
            if params in self._failed:  # no planner could serve these parameters: refused again, at once
                self._queue.popleft()
                self._refuse_request(h, request, self._failed[params])
                continue
            job = {"h": h, "request": request, "mode": self._p("mode"), "selection": self._p("selection"),
                   "params": params, "since": time.monotonic()}
            self._job = (in_daemon_thread(self._plan, h, job["mode"], job["selection"]), job)
            self.health.mark()

    def _poll_job(self) -> None:
        """On the executor: a finished plan starts its episode; a refused one is counted, then the next."""
        if self._job is None or not self._job[0].done():
            return
        future, job = self._job
        self._job = None
        self._queue.popleft()
        try:
            states, params, planner_fields = future.result()
        except (PedirlError, MemoryError) as exc:
            # No planner can serve it (a forced exact planner and no absorbing cell within l_max, a model
            # that outgrew the budget): refused with the reason, the node keeps serving the next requests.
            reason = str(exc) if isinstance(exc, PedirlError) else "out of memory while building the model"
            self._failed[job["params"]] = reason
            self._refuse_request(job["h"], job["request"], reason)
            if self._pending_world is not None:
                self._set_world(self._pending_world)
                self._pending_world = None
            self._start_next()
            return
        self._begin(states, params, planner_fields, job)

    def _refuse_request(self, h: int, request: int, reason: str) -> None:
        self._last_refusal = (time.monotonic(), f"request {request} ({self.world.hypotheses[h]}): {reason}")
        self.refusals.refuse("unservable", self._last_refusal[1], error=True)
        self.health.mark()

    def _begin(self, states: np.ndarray, params: ModelParams, planner_fields: dict, job: dict) -> None:
        """Show a planned demonstration: episode start, trajectory, plan, markers, then the poses."""
        mode, selection, request = job["mode"], job["selection"], job["request"]
        self._states = states
        self._hypothesis = self.world.hypotheses[job["h"]]
        self._step = 0
        self._episodes += 1
        self._episode_info = {
            "episode": self._episodes, "world": self.world.name, "mode": mode, "selection": selection,
            "request": request, "n_steps": len(self._states) - 1, "lambda": params.temperature,
            "alpha": params.alpha, "l_max": params.l_max, "p_min": params.p_min,
            "step_period": float(self._p("step_period")), "cell_size": self.grid.cell_size,
            "start_cell": list(self.world.cell(int(self._states[0]))), **planner_fields,
            "stamp_ns": self.get_clock().now().nanoseconds,
        }
        stamp = self.get_clock().now().to_msg()
        self.pub_trajectory.publish(
            conversions.pose_array(self.world, self._states, self.grid, self.frame_id, stamp)
        )
        self.pub_markers.publish(self._markers(self._states))
        # The robot's version of the demonstration: the first pose is due one step_period after `start`.
        period = float(self._p("step_period"))
        self.pub_plan.publish(conversions.nav_path(self.world, self._states, self.grid, self.frame_id,
                                                   self.get_clock().now().nanoseconds + round(period * 1e9), period))
        self.pub_episode.publish(conversions.json_string({"event": "start", **self._episode_info}))
        # The first pose goes out one step_period after `start`, so that `start` arrives first.
        self._restart_timer(float(self._p("step_period")))

    def _restart_timer(self, period: float) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        self._timer = self.create_timer(period, self._on_step)

    def _on_step(self) -> None:
        if self._states is None:
            self.destroy_timer(self._timer)
            self._timer = None
            self._start_next()
            return
        if self._step < len(self._states):
            stamp = self.get_clock().now().to_msg()
            state = int(self._states[self._step])
            self.pub_pose.publish(conversions.pose_stamped(self.world, state, self.grid, self.frame_id, stamp))
            self._step += 1
            return
        # After the episode the truth can no longer bias the observer: the end event carries it, so that a
        # recording holds each episode's hypothesis even where a `reward` message was missed.
        self.pub_episode.publish(conversions.json_string({"event": "end", **self._episode_info,
                                                          "hypothesis": self._hypothesis}))
        self._states = None
        if self._pending_world is not None:
            self._set_world(self._pending_world)
            self._pending_world = None
        self.health.mark()
        # The next queued episode starts at the next tick: one step_period between `end` and `start`.

    def _markers(self, states: np.ndarray | None) -> MarkerArray:
        stamp = self.get_clock().now().to_msg()
        return conversions.world_markers(self.world, self.grid, self.frame_id, stamp, states)

    def _problems(self) -> list[Problem]:
        """WARN for a minute after a request was refused, with the reason."""
        if self._last_refusal is not None and time.monotonic() - self._last_refusal[0] < 60.0:
            return [(WARN, f"refused {cut(self._last_refusal[1], 300)}")]
        return []

    def _subscribers(self) -> dict[str, int]:
        """Subscriptions matched with the `pose` and `episode` publishers: a reliable volatile message reaches
        a subscriber only once this (the writer's) side has matched it, so others can wait for it."""
        return {"pose": self.pub_pose.get_subscription_count(), "episode": self.pub_episode.get_subscription_count()}

    def _status_fields(self) -> dict:
        """The planner's `status` fields (the reporter adds level, message and the refusal counts)."""
        planning = None
        if self._job is not None:
            job = self._job[1]
            planning = {"request": job["request"], "l_max": job["params"].l_max, "p_min": job["params"].p_min,
                        "seconds": round(time.monotonic() - job["since"], 1)}
        fields = {"node": self.get_fully_qualified_name(), "version": __version__, "subscribers": self._subscribers(),
                  "world": None if self.world is None else self.world.name,
                  "episodes": self._episodes, "rewards_received": self._rewards_received,
                  "queued": len(self._queue), "planner": self.planner, "planning": planning,
                  "last_refusal": None if self._last_refusal is None else self._last_refusal[1]}
        if self.live_map is not None:
            fields["map"] = self.live_map.status()
        return fields




def in_daemon_thread(function: Callable, *args) -> Future:
    """function(*args) on a thread of its own, its result (or exception) in the Future returned. A daemon
    thread: a model still being built when the node stops is abandoned, and the process exits at once
    (concurrent.futures' workers would be joined at exit, so SIGINT would wait for the build)."""
    future: Future = Future()

    def run() -> None:
        if not future.set_running_or_notify_cancel():
            return
        try:
            future.set_result(function(*args))
        except BaseException as exc:  # the executor-side poll raises or refuses it
            future.set_exception(exc)

    threading.Thread(target=run, name="planner-model", daemon=True).start()
    return future


def main(args: list[str] | None = None) -> int:
    return run_node("planner", PlannerNode, args)


if __name__ == "__main__":
    sys.exit(main())
