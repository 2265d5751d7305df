"""Behavioural measures of a demonstration (Sections 3.2 and 4.2.2), pure functions on a World and a path.

A *path* is the sequence of visited states, int[n_steps + 1]: the first cell (usually the start) first,
then every entered cell, the goal (absorbing) cell last when the demonstration reaches it.

Per demonstration:
- `variety_entropy`: entropy (natural log) of the visit counts of the colored tile types among the visited
  cells (start included, absorbing cells excluded); 0 when no colored tile is visited.
- `colored_preference`: proportion of colored cells among the visited cells from the first colored cell
  onwards (absorbing cells excluded); nan when no colored cell is visited.
- `revisits`: number of visited cells minus number of distinct cells (the "looping" indicator).
- `showing_entrance`: for goal worlds, whether the goal was entered the "showing" way (Section 3.2: the
  & goal from the left, the % goal from above); None for goals without a coded entrance.
- `direction_changes` / `swerving`: number of changes of direction; swerving is more than one.

"Colored" tile types are, by default, the non-absorbing features whose reward differs between the world's
hypotheses: the tile types the learner is uncertain about (orange, purple and cyan in exp2).

`summarize` turns per-demonstration values into the per-condition table of Section 4.2.2: participant
means, the mean and standard error over participants, and Welch's t-test between conditions. `mean_se`
(and `RunningMeanSE`, its constant-memory form) is the one mean and standard error of the package.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pedirl_ros.core.world import ACTIONS, World, action_string

SHOWING_ENTRANCES: dict[str, str] = {"&": ">", "%": "v"}
"""Goal name -> the action that enters it the "showing" way (Section 3.2): & from the left (moving right),
% from above (moving down). Goals are matched by cell label, then feature name, then hypothesis name."""

MEASURES = ("variety_entropy", "colored_preference", "revisits", "showing_entrance", "swerving")
"""Names of the fields of PathMeasures, in table order."""


def colored_features(world: World) -> tuple[int, ...]:
    """Indices of the colored (uncertain) tile types: non-absorbing features whose reward varies (computed
    once per world)."""
    cached = world.__dict__.get("_colored_features")
    if cached is None:
        cached = _colored_features(world)
        object.__setattr__(world, "_colored_features", cached)
    return cached


def _colored_features(world: World) -> tuple[int, ...]:
    absorbing_features = set(np.unique(world.state_feature[world.absorbing]).tolist())
    non_absorbing = set(np.unique(world.state_feature[~world.absorbing]).tolist())
    varies = np.ptp(world.feature_reward, axis=0) > 0
    return tuple(
        f for f in range(len(world.features))
        if varies[f] and f in non_absorbing and f not in absorbing_features
    )


def _as_path(states: Sequence[int] | np.ndarray) -> np.ndarray:
    path = np.asarray(states, dtype=np.int64)
    if path.ndim != 1:
        raise ValueError(f"path: expected a 1-D sequence of states, got shape {path.shape}")
    return path


def _colored_mask(
    world: World, path: np.ndarray, colored: Iterable[int] | None
) -> tuple[np.ndarray, np.ndarray]:
    """(visited non-absorbing states, bool mask of the colored ones)."""
    visited = path[~world.absorbing[path]]
    if colored is None:  # the world's own colored tiles: a per-state mask computed once per world
        by_state = world.__dict__.get("_colored_states")
        if by_state is None:
            by_state = np.isin(world.state_feature, colored_features(world))
            object.__setattr__(world, "_colored_states", by_state)
        return visited, by_state[visited]
    return visited, np.isin(world.state_feature[visited], tuple(colored))


def variety_entropy(world: World, states: Sequence[int], colored: Iterable[int] | None = None) -> float:
    """Entropy (nats) of the visit counts per colored tile type; 0 when no colored tile is visited."""
    visited, mask = _colored_mask(world, _as_path(states), colored)
    return _variety_entropy(world, visited, mask)


def _variety_entropy(world: World, visited: np.ndarray, mask: np.ndarray) -> float:
    if not mask.any():
        return 0.0
    counts = np.bincount(world.state_feature[visited[mask]])
    counts = counts[counts > 0]  # per visited tile type, in feature order (as np.unique counts them)
    p = counts / counts.sum()
    return float(-(p * np.log(p)).sum())


def colored_preference(world: World, states: Sequence[int], colored: Iterable[int] | None = None) -> float:
    """Fraction of colored cells among the visited cells from the first colored one on; nan if none."""
    _, mask = _colored_mask(world, _as_path(states), colored)
    return _colored_preference(mask)


def _colored_preference(mask: np.ndarray) -> float:
    if not mask.any():
        return float("nan")
    tail = mask[int(np.argmax(mask)):]
    return float(tail.mean())


def revisits(states: Sequence[int]) -> int:
    """Visited cells minus distinct cells (start included): 0 for a path that never returns."""
    path = _as_path(states)
    return int(len(path) - len(np.unique(path)))


def path_actions(world: World, states: Sequence[int]) -> str:
    """The action symbols between consecutive states; ValueError if two states are not adjacent."""
    path = _as_path(states)
    out = []
    for s, ns in itertools.pairwise(path.tolist()):
        a = world.action_between(s, ns)
        if a is None:
            raise ValueError(f"path: {world.cell(int(s))} -> {world.cell(int(ns))} is not one move")
        out.append(a)
    return action_string(out)


def direction_changes(world: World, states: Sequence[int]) -> int:
    """Number of consecutive action pairs that differ (a turn or a reversal)."""
    actions = path_actions(world, states)
    return int(sum(a != b for a, b in itertools.pairwise(actions)))


def swerving(world: World, states: Sequence[int]) -> bool:
    """Section 3.2: more than one change of direction."""
    return direction_changes(world, states) > 1


def goal_name(world: World, state: int) -> str:
    """Name of an absorbing cell for entrance coding: its label, else its feature name."""
    return world.labels.get(world.cell(state), world.features[world.state_feature[state]])


def showing_entrance(
    world: World,
    states: Sequence[int],
    entrances: Mapping[str, str] = SHOWING_ENTRANCES,
    hypothesis: str | None = None,
) -> bool | None:
    """Whether the final cell (a goal) was entered by its showing action (Section 3.2).

    The goal is looked up in `entrances` by cell label, then feature name, then `hypothesis` (for worlds
    whose goals carry no label). None when the path does not end in an absorbing cell, has no action, or
    the goal has no coded entrance (the paper codes only & and %).
    """
    path = _as_path(states)
    if len(path) < 2 or not world.absorbing[path[-1]]:
        return None
    final = int(path[-1])
    keys = [world.labels.get(world.cell(final)), world.features[world.state_feature[final]], hypothesis]
    wanted = next((entrances[k] for k in keys if k is not None and k in entrances), None)
    if wanted is None:
        return None
    a = world.action_between(int(path[-2]), final)
    return a is not None and ACTIONS[a] == wanted


@dataclass(frozen=True)
class PathMeasures:
    """All measures of one demonstration (see the module docstring); nan/None where undefined."""

    variety_entropy: float
    colored_preference: float
    revisits: int
    showing_entrance: bool | None
    swerving: bool
    direction_changes: int
    length: int

    def value(self, name: str) -> float:
        """A measure as a float (booleans 0/1, None -> nan) for averaging."""
        v = getattr(self, name)
        if v is None:
            return float("nan")
        return float(v)


def path_measures(
    world: World,
    states: Sequence[int],
    *,
    hypothesis: str | None = None,
    colored: Iterable[int] | None = None,
) -> PathMeasures:
    """Every measure of one path at once."""
    path = _as_path(states)
    if colored is None:
        return _path_measures(world, path.tolist(), hypothesis)
    changes = direction_changes(world, path)
    visited, mask = _colored_mask(world, path, colored)
    return PathMeasures(
        variety_entropy=_variety_entropy(world, visited, mask),
        colored_preference=_colored_preference(mask),
        revisits=len(path) - len(set(path.tolist())),
        showing_entrance=showing_entrance(world, path, hypothesis=hypothesis),
        swerving=changes > 1,
        direction_changes=changes,
        length=len(path) - 1,
    )


def _tables(world: World) -> tuple[list[bool], list[bool], list[int]]:
    """Per state, as Python lists (built once per world): absorbing, colored (the world's own), feature."""
    cached = world.__dict__.get("_measure_tables")
    if cached is None:
        colored = np.isin(world.state_feature, colored_features(world))
        cached = (world.absorbing.tolist(), colored.tolist(), world.state_feature.tolist())
        object.__setattr__(world, "_measure_tables", cached)
    return cached


_ENTROPIES: dict[tuple[int, ...], float] = {}


def _entropy(counts: tuple[int, ...]) -> float:
    """variety_entropy's value for the visit counts per visited colored tile type (feature order), by the
    same numpy operations, kept for the count tuples seen (up to 65,536 of them)."""
    hit = _ENTROPIES.get(counts)
    if hit is None:
        c = np.array(counts, dtype=np.int64)
        p = c / c.sum()
        hit = float(-(p * np.log(p)).sum())
        if len(_ENTROPIES) < 65536:
            _ENTROPIES[counts] = hit
    return hit


def _path_measures(world: World, path: list[int], hypothesis: str | None) -> PathMeasures:
    """path_measures with the world's own colored tiles, on a list of states: the same values, without the
    per-call costs of numpy on a few elements (the one float sum, the entropy, still by numpy)."""
    absorbing, colored, feature = _tables(world)
    actions = []
    for s, ns in itertools.pairwise(path):
        a = world.action_between(s, ns)
        if a is None:
            raise ValueError(f"path: {world.cell(s)} -> {world.cell(ns)} is not one move")
        actions.append(a)
    changes = sum(a != b for a, b in itertools.pairwise(actions))
    mask = [colored[s] for s in path if not absorbing[s]]
    if True in mask:
        first = mask.index(True)
        preference = mask[first:].count(True) / (len(mask) - first)
        per_feature: dict[int, int] = {}
        for s in path:
            if colored[s] and not absorbing[s]:
                per_feature[feature[s]] = per_feature.get(feature[s], 0) + 1
        entropy = _entropy(tuple(per_feature[f] for f in sorted(per_feature)))
    else:
        preference, entropy = float("nan"), 0.0
    return PathMeasures(
        variety_entropy=entropy,
        colored_preference=preference,
        revisits=len(path) - len(set(path)),
        showing_entrance=showing_entrance(world, path, hypothesis=hypothesis),
        swerving=changes > 1,
        direction_changes=changes,
        length=len(path) - 1,
    )


# --------------------------------------------------------------------------- per-condition summary


def mean_se(values: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """Mean and standard error (sample SD, ddof 1, over sqrt(n)) of float[n]; (nan, nan) for no values,
    the standard error nan for one."""
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return math.nan, math.nan
    se = float(values.std(ddof=1) / math.sqrt(len(values))) if len(values) > 1 else math.nan
    return float(values.mean()), se


def stratified_mean_se(strata: Sequence[Sequence[float] | np.ndarray]) -> tuple[float, float]:
    """Mean over strata (equal weight, empty strata left out) and its standard error, sqrt(sum_h var_h / n_h)
    / n_strata; when every stratum has one value, `mean_se` over them. (nan, nan) when nothing to average."""
    groups = [np.asarray(v, dtype=float) for v in strata if len(v)]
    if not groups:
        return math.nan, math.nan
    means = np.array([g.mean() for g in groups])
    if all(len(g) == 1 for g in groups):
        return mean_se(means)
    var = np.array([g.var(ddof=1) / len(g) if len(g) > 1 else 0.0 for g in groups])
    return float(means.mean()), float(np.sqrt(var.sum()) / len(groups))


class RunningMeanSE:
    """`mean_se` in constant memory: values are added one at a time (sums of v and v * v are kept)."""

    __slots__ = ("n", "total", "total_sq")

    def __init__(self) -> None:
        self.n = 0
        self.total = 0.0
        self.total_sq = 0.0

    def add(self, value: float) -> None:
        self.n += 1
        self.total += value
        self.total_sq += value * value

    def mean_se(self) -> tuple[float, float, int]:
        """(mean, standard error, n); nan where undefined, as `mean_se`."""
        n = self.n
        if n == 0:
            return math.nan, math.nan, 0
        mean = self.total / n
        if n == 1:
            return mean, math.nan, 1
        var = max(self.total_sq / n - mean * mean, 0.0) * n / (n - 1)
        return mean, math.sqrt(var / n), n


@dataclass(frozen=True)
class ConditionSummary:
    """One measure in one condition: mean and standard error over participant means."""

    measure: str
    condition: str
    mean: float
    se: float
    n_participants: int
    n_demonstrations: int


@dataclass(frozen=True)
class WelchTest:
    """Welch's two-sided t-test of one measure between two conditions (participant means)."""

    measure: str
    condition_a: str
    condition_b: str
    t: float
    df: float
    p: float


def participant_means(values: Sequence[float], participants: Sequence[str]) -> dict[str, float]:
    """Mean of the defined (non-nan) values per participant; participants with none are left out."""
    sums: dict[str, list[float]] = {}
    for v, who in zip(values, participants, strict=True):
        if not math.isnan(v):
            sums.setdefault(who, []).append(v)
    return {who: float(np.mean(vs)) for who, vs in sums.items()}


def welch_t(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """(t, Welch-Satterthwaite df, two-sided p) of mean(a) - mean(b); nan when either has < 2 values."""
    from scipy import stats

    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if len(a) < 2 or len(b) < 2:
        return float("nan"), float("nan"), float("nan")
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    if va + vb == 0:
        return float("nan"), float("nan"), float("nan")
    t = (a.mean() - b.mean()) / math.sqrt(va + vb)
    df = (va + vb) ** 2 / (va**2 / (len(a) - 1) + vb**2 / (len(b) - 1))
    p = 2.0 * float(stats.t.sf(abs(t), df))
    return float(t), float(df), p


def summarize(
    records: Sequence[tuple[str, str, PathMeasures]], measures: Sequence[str] = MEASURES
) -> tuple[list[ConditionSummary], list[WelchTest]]:
    """Per-condition summaries and pairwise Welch tests from (condition, participant, measures) records.

    Each participant's demonstrations are averaged first (the paper's unit is the participant); the
    condition mean and standard error are over those participant means. Measures undefined for a
    demonstration (nan) are skipped for it; a measure undefined everywhere gives no row.
    """
    conditions = sorted({c for c, _, _ in records})
    summaries: list[ConditionSummary] = []
    tests: list[WelchTest] = []
    for name in measures:
        means: dict[str, list[float]] = {}
        for cond in conditions:
            rows = [(who, m.value(name)) for c, who, m in records if c == cond]
            per = participant_means([v for _, v in rows], [w for w, _ in rows])
            if not per:
                continue
            vals = np.array(list(per.values()))
            mean, se = mean_se(vals)
            n_demos = sum(1 for _, v in rows if not math.isnan(v))
            summaries.append(ConditionSummary(name, cond, mean, se, len(vals), n_demos))
            means[cond] = list(vals)
        present = [c for c in conditions if c in means]
        for i, ca in enumerate(present):
            for cb in present[i + 1:]:
                t, df, p = welch_t(means[ca], means[cb])
                tests.append(WelchTest(name, ca, cb, t, df, p))
    return summaries, tests
