"""Parameter records and named choices of the core, in one module that does not import numpy.

Argument parsers (and so every `--help`), node parameter declarations and configuration readers read
their defaults and choices from here without loading the model. The modules that use them (model,
belief_planner, fitting, planner_choice, mlirl, pragmatic, showing, world) import them from here.
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import InitVar, dataclass

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, MIB, check_l_max

GOAL_READINGS = ("all", "own")
"""Which absorbing cells end the episode for the doer of each hypothesis (the world field `goal_reading`).

The paper's Experiment 1 has "three possible terminal goals"; it does not say whether, to an agent whose goal
is &, the cells % and # are terminal too. "all" (the default): every absorbing cell ends every hypothesis's
episode. "own": under hypothesis R only R's own goals are absorbing (the absorbing cells R rewards most
among the hypotheses, e.g. & for the hypothesis "&"); the other goal cells are ordinary cells to R's doer
(Q*, Eq. 2). In both readings a trajectory ends at the first goal cell it enters (that is where the observer
sees the episode end), and the demonstrator of R only demonstrates trajectories that end in R's own goals."""

OBSERVING = ("raw", "set")
"""What P_doing(j | R) means in Eq. 3 (ModelParams.observing). "raw" (the default, the paper's Section 2.1.2
literally): prod_t P_doing(a_t | s_t, R). "set": that product renormalised over the trajectories of the kept
set that R's doer can produce (the doing demonstrator's distribution), so that a hypothesis whose doer would
mostly have taken paths the set leaves out (too long for l_max) is not favoured by short paths."""

OBSERVER_MODELS = ("literal", "pragmatic")
"""The observers that read a demonstration: literal (Eq. 3 along the path) or pragmatic (over P_showing)."""

BACKUPS = ("boltzmann", "mellowmax")
"""MLIRL's soft Bellman backups."""

PLANNER_CHOICES = ("auto", "exact", "belief")
"""What a user may ask for; `auto` (the default of the CLI and the planner node) picks one of the others."""
DEFAULT_PLANNER = "auto"

MODES = ("showing", "doing")


@dataclass(frozen=True)
class ModelParams:
    """Parameters of Algorithm 1.

    temperature: the paper's lambda (Eq. 2 divides Q* by it; larger = more random). alpha: teacher
    maximisation (Eq. 5). l_max, p_min: line 6. discount: None = the world's. prior: probabilities
    over hypotheses in world order, None = uniform. include_cutoff: also keep prefixes still running
    after l_max actions. max_model_mb: the memory budget of the kept set and the distributions over it
    (None = LIMITS.trajectory_bytes, core/limits.py); not a parameter of the model.
    observing: the P_doing of Eq. 3, "raw" (the product of Eq. 2's action probabilities, the default) or
    "set" (renormalised over the kept set; showing.OBSERVING).
    """

    temperature: float = 2.0
    alpha: float = 1.0
    l_max: int = 9
    p_min: float = 1e-6
    discount: float | None = None
    prior: tuple[float, ...] | None = None
    include_cutoff: bool = False
    max_model_mb: float | None = None
    observing: str = "raw"

    def __post_init__(self) -> None:
        t = self.temperature
        if not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0):
            raise ModelError(f"lambda (temperature): expected a finite number > 0, got {self.temperature!r}")
        if not (isinstance(self.alpha, (int, float)) and math.isfinite(self.alpha) and self.alpha >= 0):
            raise ModelError(f"alpha: expected a finite number >= 0, got {self.alpha!r}")
        check_l_max(self.l_max)
        if not (isinstance(self.p_min, (int, float)) and 0.0 <= self.p_min < 1.0):
            raise ModelError(f"p_min: expected a number in [0, 1), got {self.p_min!r}")
        if self.discount is not None and not (0.0 <= self.discount <= 1.0):
            raise ModelError(f"discount: expected a number in [0, 1], got {self.discount!r}")
        if self.max_model_mb is not None and not (isinstance(self.max_model_mb, (int, float))
                                                  and math.isfinite(self.max_model_mb) and self.max_model_mb > 0):
            raise ModelError(f"max_model_mb: expected a number > 0, got {self.max_model_mb!r}")
        if self.observing not in OBSERVING:
            raise ModelError(f"observing: expected one of {', '.join(OBSERVING)}, got {self.observing!r}")

    @property
    def max_model_bytes(self) -> float | None:
        """The memory budget in bytes (None = the default of core/limits.py)."""
        return None if self.max_model_mb is None else float(self.max_model_mb) * MIB

DEFAULT_PARAMS = ModelParams()
"""The model's defaults, the one place they are written: the command line's model options, the nodes'
parameter declarations, the observer's configuration (core.observation.ObserverConfig), MLIRL's options
and analyze read them from here."""

NODE_RANGES: dict[str, tuple[float, float]] = {
    "lambda": (1e-3, 1e3),
    "alpha": (0.0, 50.0),
    "l_max": (1, LIMITS.l_max),
    "p_min": (0.0, 0.5),
    "max_model_mb": (1.0, 1e6),
}
"""The closed ranges the nodes' parameter descriptors offer for the model's parameters (ROS refuses a value
outside on set); the model itself (ModelParams) accepts any lambda > 0, alpha >= 0, p_min in [0, 1)."""

GAINS = ("log", "posterior")

@dataclass(frozen=True)
class BeliefParams:
    """Parameters of the belief-space showing planner (module docstring).

    weight: reward per unit gain of f(P_literal(R* | prefix)) (f = log when gain is "log", else the
    posterior itself), in units of task reward. beam_width: entries kept per depth. per_cell: entries
    kept per cell per depth. l_max: the most actions of a demonstration, the paper's maximum trajectory
    length (None = chosen per demonstration from the gain, docs/planners.md; not bounded by LIMITS.l_max,
    since nothing is enumerated). p_min: the kept-set rule of Algorithm 1 line 6 (0 = none).
    include_cutoff: also accept paths still running after `l_max` actions (default: complete paths only).
    gain_per_step: the automatic rule's price of one more action. `horizon=` is the deprecated name of l_max.
    """

    weight: float = 10.0
    beam_width: int = 2000
    per_cell: int = 8
    l_max: int | None = None
    p_min: float = 0.0
    gain: str = "log"
    include_cutoff: bool = False
    gain_per_step: float = 0.01
    horizon: InitVar[int | None] = None

    def __post_init__(self, horizon: int | None) -> None:
        if horizon is not None:  # the name of older releases
            warnings.warn("BeliefParams(horizon=...) is deprecated: use l_max", DeprecationWarning, stacklevel=3)
            if self.l_max is None:
                object.__setattr__(self, "l_max", horizon)
        if not (isinstance(self.weight, (int, float)) and math.isfinite(self.weight) and self.weight >= 0):
            raise ModelError(f"belief weight: expected a finite number >= 0, got {self.weight!r}")
        for name in ("beam_width", "per_cell"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ModelError(f"belief {name}: expected an integer >= 1, got {value!r}")
        if self.l_max is not None and (
            isinstance(self.l_max, bool) or not isinstance(self.l_max, numbers.Integral) or self.l_max < 1
        ):
            raise ModelError(f"belief l_max: expected an integer >= 1 or None, got {self.l_max!r}")
        if not (isinstance(self.p_min, (int, float)) and 0.0 <= self.p_min < 1.0):
            raise ModelError(f"belief p_min: expected a number in [0, 1), got {self.p_min!r}")
        if self.gain not in GAINS:
            raise ModelError(f"belief gain: expected one of {', '.join(GAINS)}, got {self.gain!r}")
        ok = isinstance(self.gain_per_step, (int, float)) and not isinstance(self.gain_per_step, bool)
        if not (ok and 0.0 < self.gain_per_step <= 1.0):
            raise ModelError(f"belief gain_per_step: expected a number in (0, 1], got {self.gain_per_step!r}")

@dataclass(frozen=True)
class FitGrid:
    """The parameter grid. temperatures: the lambdas (temperatures) of the showing model, log-spaced from
    0.0001 (with discount 0.99 the Q* differences between actions in exp2 are about 0.2, so lambda must go well
    below 0.1 to reach a near-greedy doer). The doing model is not limited to this grid: its lambda is
    optimised per group over DOING_LAMBDA_RANGE (`fit_models`)."""

    temperatures: tuple[float, ...] = (0.0001, 0.0003, 0.001, 0.003, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0)
    l_maxes: tuple[int, ...] = (7, 9, 11, 13)
    p_mins: tuple[float, ...] = (1e-4, 1e-6, 1e-8)
    alphas: tuple[float, ...] = (0.5, 1.0, 2.0, 4.0, 8.0)

    def __post_init__(self) -> None:
        for name in ("temperatures", "l_maxes", "p_mins", "alphas"):
            if not getattr(self, name):
                raise ModelError(f"fit grid: {name} is empty")
            object.__setattr__(self, name, tuple(sorted(set(getattr(self, name)))))  # edges are first and last
        for t in self.temperatures:
            ModelParams(temperature=t)
        for a in self.alphas:
            ModelParams(alpha=a)
        for lm in self.l_maxes:
            ModelParams(l_max=lm)
        for p in self.p_mins:
            ModelParams(p_min=p)

    @property
    def n_showing(self) -> int:
        return len(self.temperatures) * len(self.l_maxes) * len(self.p_mins) * len(self.alphas)


DOING_LAMBDA_RANGE = (1e-4, 1e3)
"""Bounds of the doing model's lambda: a log-spaced scan of 57 values, then a bounded 1-D optimiser."""


@dataclass(frozen=True)
class MLIRLOptions:
    """MLIRL settings. temperature: Boltzmann temperature of the demonstrator model (like lambda; by default
    the model's, DEFAULT_PARAMS).

    goal_weight: value of the goal weights when fixed. None: a goal feature whose reward is the same
    under every hypothesis (exp2's +10) is fixed at it, one whose reward differs (exp1's three goals) is
    learned in [0, weight_bound]. learn_goal: learn every goal weight in [0, weight_bound]. weight_bound: |w| limit (the
    likelihood of an avoided tile grows without end as its weight falls, so a bound is needed).
    restarts: starting points (the first is all non-goal weights 0, the others uniform in the box).
    """

    temperature: float = DEFAULT_PARAMS.temperature
    discount: float | None = None
    weight_bound: float = 10.0
    goal_weight: float | None = None
    learn_goal: bool = False
    restarts: int = 3
    gtol: float = 1e-6
    max_iter: int = 200
    backup: str = "boltzmann"

    def __post_init__(self) -> None:
        if not (self.temperature > 0 and math.isfinite(self.temperature)):
            raise ModelError(f"lambda (temperature): expected a finite number > 0, got {self.temperature!r}")
        if not (self.weight_bound > 0 and math.isfinite(self.weight_bound)):
            raise ModelError(f"weight bound: expected a finite number > 0, got {self.weight_bound!r}")
        if self.backup not in BACKUPS:
            raise ModelError(f"backup: expected one of {', '.join(BACKUPS)}, got {self.backup!r}")
        if self.restarts < 1:
            raise ModelError(f"restarts: expected >= 1, got {self.restarts!r}")
