"""Fitting the doing and showing models to demonstrations (Section 4.2.1, Figure 3).

For every hypothesis x condition group, the parameters with the highest *median* likelihood of the
group's demonstrations, over a grid:
- doing (the standard planner): the Boltzmann policy of Eq. 2, parameter lambda (a temperature);
- showing (the pedagogical model): the state-action policy of the showing distribution,
  P(a | s, R) = sum_j P(a | s, j) P_showing(j | R) (model.state_action_policy), parameters lambda,
  l_max, p_min and alpha.
A demonstration's likelihood is prod_t P(a_t | s_t, R), so demonstrations longer than l_max, or leaving
the kept set, still get one. Where the showing policy gives an action probability 0 (no kept trajectory
takes it from a visited state), `epsilon` mixes in the uniform policy: (1 - eps) P + eps U(available);
eps = 0 keeps the exact policy, whose likelihood is then 0 (log -inf).

The normalised median fit of a group (Figure 3) is each model's best median likelihood divided by the sum
over the two models; per condition it is averaged over the hypotheses.

Everything that does not depend on alpha (Q*, the enumeration, P_observing, the per-trajectory step
counts) is computed once per lambda: the sets of one lambda are nested (`trajectories.kept_within`), so
the set at the largest l_max and smallest p_min is enumerated once and the others are filters of it, to
the bit the sets their own enumerations give. The lambdas run in parallel processes.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from pedirl_ros.core.demonstrations import Demonstration
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, MIB
from pedirl_ros.core.model import ModelParams
from pedirl_ros.core.optimize import minimize_scalar_bounded
from pedirl_ros.core.params import DOING_LAMBDA_RANGE as DOING_LAMBDA_RANGE
from pedirl_ros.core.params import FitGrid as FitGrid
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import demonstrable, log_observing, log_prior_from, log_showing, observing_likelihood
from pedirl_ros.core.state_action import state_action_policy, step_matrix, step_rows, uniform_policy
from pedirl_ros.core.trajectories import TrajectorySet, enumerate_trajectories, kept_within
from pedirl_ros.core.world import World

if TYPE_CHECKING:
    from scipy import sparse

EDGE_TOLERANCE = 1e-3
"""A best fit at a bound of the search is reported as an edge unless the median log-likelihood changes by less
than this (nats) from the next value inward: then the limit (e.g. lambda -> 0, a greedy doer) is reached."""


@dataclass(frozen=True)
class GroupFit:
    """Best fits of one hypothesis x condition group. median_log_likelihood: log of the median likelihood."""

    hypothesis: str
    condition: str
    n_demonstrations: int
    doing_temperature: float
    doing_median_log_likelihood: float
    showing_params: ModelParams | None
    showing_median_log_likelihood: float
    edges: tuple[str, ...] = ()
    """Parameters whose best value sits at an edge of the search without the likelihood having settled there,
    e.g. "showing lambda at 5 (upper edge)"; empty when every best fit is inside or at a settled limit."""

    @property
    def normalized(self) -> tuple[float, float]:
        """(doing, showing) normalised median fits: each best median likelihood over their sum."""
        a, b = self.doing_median_log_likelihood, self.showing_median_log_likelihood
        if np.isneginf(a) and np.isneginf(b):
            return float("nan"), float("nan")
        top = max(a, b)
        ea, eb = np.exp(a - top), np.exp(b - top)
        return float(ea / (ea + eb)), float(eb / (ea + eb))


@dataclass(frozen=True)
class FitResult:
    """All group fits, the per-condition normalised fits (Figure 3) and the full tables.

    doing_table: float[n_groups, n_temperatures], median log-likelihood per group and lambda.
    showing_table: float[n_groups, n_temperatures, n_l_maxes, n_p_mins, n_alphas].
    """

    groups: tuple[GroupFit, ...]
    grid: FitGrid
    epsilon: float
    doing_table: np.ndarray
    showing_table: np.ndarray
    seconds: float
    notes: tuple[str, ...] = field(default=())

    def by_condition(self) -> dict[str, tuple[float, float, int]]:
        """condition -> (mean normalised doing fit, mean normalised showing fit, number of hypotheses)."""
        out: dict[str, list[tuple[float, float]]] = {}
        for g in self.groups:
            d, s = g.normalized
            if not np.isnan(d):
                out.setdefault(g.condition, []).append((d, s))
        return {c: (float(np.mean([v[0] for v in vs])), float(np.mean([v[1] for v in vs])), len(vs))
                for c, vs in sorted(out.items())}


def demonstration_counts(world: World, demos: Sequence[Demonstration]) -> np.ndarray:
    """float[n_demonstrations, n_states * n_actions]: how often each demonstration takes each (s, a)."""
    out = np.zeros((len(demos), world.n_states * world.n_actions))
    for i, d in enumerate(demos):
        np.add.at(out[i], np.asarray(d.states[: d.n_steps]) * world.n_actions + np.asarray(d.actions), 1.0)
    return out


def _median_by_group(ll: np.ndarray, group: np.ndarray, n_groups: int) -> np.ndarray:
    """Median log-likelihood per group (the log of the median likelihood), float[n_groups]."""
    out = np.full(n_groups, -np.inf)
    for g in range(n_groups):
        vals = ll[group == g]
        if len(vals):
            out[g] = _median_inf(vals)
    return out


def _median_inf(vals: np.ndarray) -> float:
    """Median that treats -inf as a value (numpy's mean of -inf and a number is fine, of two -inf nan)."""
    s = np.sort(vals)
    n = len(s)
    if n % 2:
        return float(s[n // 2])
    a, b = s[n // 2 - 1], s[n // 2]
    if np.isneginf(a) or np.isneginf(b):
        return float(-np.inf)
    return float((a + b) / 2)


class _Scorer:
    """The demonstrations grouped by hypothesis, for scoring many policies: log prod_t P(a_t | s_t, R_d) for
    every demonstration. counts: float[n_demonstrations, n_states * n_actions] (`demonstration_counts`);
    demo_h: int[n_demonstrations], each demonstration's hypothesis. What does not depend on the policy (each
    hypothesis's rows, their counts and which (s, a) they take) is taken once here."""

    def __init__(self, counts: np.ndarray, demo_h: np.ndarray) -> None:
        self.n = len(demo_h)
        self.groups = []
        for h in np.unique(demo_h):
            rows = demo_h == h
            c = counts[rows]
            self.groups.append((int(h), rows, np.flatnonzero(rows), c, c > 0))

    def log_likelihoods(self, policy: np.ndarray, epsilon: float, uniform: np.ndarray) -> np.ndarray:
        """float[n_demonstrations]; policy: float[n_hypotheses, n_states, n_actions]."""
        if epsilon > 0:
            policy = (1.0 - epsilon) * policy + epsilon * uniform[None]
        with np.errstate(divide="ignore"):
            log_policy = np.log(policy).reshape(policy.shape[0], -1)  # [h, sa]
        out = np.empty(self.n)
        for h, rows, where, c, used in self.groups:
            lp = log_policy[h]
            # 0 * -inf must stay 0 for (s, a) the demonstration never takes
            out[rows] = np.where(used, c * np.where(used, lp[None, :], 0.0), 0.0).sum(axis=1)
            bad = (used & np.isneginf(lp)[None, :]).any(axis=1)
            out[where[bad]] = -np.inf
        return out


# --------------------------------------------------------------------------- worker side

_STATE: dict[str, object] = {}

_Key = tuple[float, int, float]
_Result = tuple[_Key, np.ndarray, int, str]


def _init_worker(world: World, counts: np.ndarray, demo_h: np.ndarray, demo_g: np.ndarray, n_groups: int,
                 alphas: tuple[float, ...], epsilon: float, include_cutoff: bool, max_bytes: float,
                 observing: str = "raw") -> None:
    _STATE.clear()
    _STATE.update(world=world, scorer=_Scorer(counts, demo_h), demo_g=demo_g, n_groups=n_groups, alphas=alphas,
                  epsilon=epsilon, include_cutoff=include_cutoff, uniform=uniform_policy(world), max_bytes=max_bytes,
                  observing=observing)


def _init_pool_worker(*args: object) -> None:
    """_init_worker in a worker process of the fit's pool (a process of its own, gone after the fit)."""
    _keep_freed_memory()
    _init_worker(*args)  # type: ignore[arg-type]


def _keep_freed_memory() -> None:
    """Let this process's C allocator keep freed memory for reuse: with glibc, arrays of up to 32 MiB come
    from the heap (M_MMAP_THRESHOLD) and freed heap stays mapped (M_TRIM_THRESHOLD), so the next lambda's
    arrays reuse the last one's pages instead of faulting in fresh ones (half the page faults of the fit's
    workers, a tenth of their CPU, the same peak memory: docs/benchmarks.md). Only for the pool's workers,
    which exit after the fit; with another C library, nothing changes."""
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt(-1, 1 << 30)  # M_TRIM_THRESHOLD
    mallopt(-3, 32 << 20)  # M_MMAP_THRESHOLD (glibc's largest)


def _doing_policy(temperature: float) -> np.ndarray:
    q = _STATE.get("q")
    if q is None:  # Q* of the world: the same for every setting, computed once per worker
        q = _STATE["q"] = value_iteration(_STATE["world"])  # type: ignore[arg-type]
    return doing_log_policy(q, temperature)  # type: ignore[arg-type]


def _enumerate(key: _Key) -> TrajectorySet:
    return enumerate_trajectories(_STATE["world"], _doing_policy(key[0]), l_max=key[1], p_min=key[2],  # type: ignore[arg-type]
                                  include_cutoff=bool(_STATE["include_cutoff"]), max_bytes=float(_STATE["max_bytes"]))  # type: ignore[arg-type]


_STACK_BYTES = 96 * MIB
"""Most bytes of a worker's buffer of showing distributions, float[n_trajectories, k * n_hypotheses]: the k
alphas in it share one product with the sparse P(a | s, j) (about half the time of k products)."""


def _scratch(name: str, size: int) -> np.ndarray:
    """A flat float64 buffer of `size` entries kept by the worker and reused (fresh memory of this size
    costs page faults each time); grown when too small."""
    buf = _STATE.get(name)
    if buf is None or len(buf) < size:  # type: ignore[arg-type]
        buf = _STATE[name] = np.empty(size)
    return buf[:size]  # type: ignore[index]


def _showing_task(keys: tuple[_Key, ...]) -> list[_Result]:
    """Median log-likelihood per group for every alpha at each (lambda, l_max, p_min) of the task.

    A task is every (l_max, p_min) of one lambda (or one setting, with include_cutoff). Those sets are
    nested (`kept_within`): the set at the largest l_max and smallest p_min is enumerated once, and every
    other set is its filter, scored with the per-trajectory quantities (Eq. 3's raw P_observing, which
    hypotheses a trajectory can demonstrate, P(a | s, j)) selected from the large set's instead of
    computed again; a set equal to one already scored gets its result. Where the large set cannot be
    built (over the memory budget, or empty), each setting is enumerated on its own as before.
    """
    if len(keys) == 1 or bool(_STATE["include_cutoff"]):
        return [_showing_key(key) for key in keys]
    temperature = keys[0][0]
    largest = (temperature, max(k[1] for k in keys), min(k[2] for k in keys))
    try:
        ts = _enumerate(largest)
    except ModelError:
        return [_showing_key(key) for key in keys]
    world: World = _STATE["world"]  # type: ignore[assignment]
    mask = demonstrable(world, ts)
    observing = str(_STATE["observing"])
    log_p_obs = (log_observing(ts.log_p_doing, log_prior_from(None, world.n_hypotheses)) if observing == "raw"
                 else None)
    rows = step_rows(world, ts)
    out: list[_Result] = []
    scored: list[tuple[np.ndarray, _Result]] = []
    for key, idx in zip(keys, kept_within(ts, [k[1:] for k in keys]), strict=True):
        if len(idx) == 0:  # the empty set: its own enumeration says why
            out.append(_showing_key(key))
            continue
        same = next((r for seen, r in scored if np.array_equal(seen, idx)), None)
        if same is not None:
            out.append((key, same[1].copy(), same[2], same[3]))
            continue
        if len(idx) == ts.n_trajectories:
            result = _score_set(key, ts.log_p_doing, mask, log_p_obs, rows.matrix())
        else:
            def part(values: np.ndarray | None, idx: np.ndarray = idx) -> np.ndarray | None:
                return None if values is None else np.take(values, idx, axis=1)

            result = _score_set(key, None if log_p_obs is not None else part(ts.log_p_doing), part(mask),
                                part(log_p_obs), rows.select(idx).matrix())
        scored.append((idx, result))
        out.append(result)
    return out


def _showing_key(key: _Key) -> _Result:
    """Median log-likelihood per group for every alpha at one (lambda, l_max, p_min): float[n_alphas, n_groups]."""
    try:
        ts = _enumerate(key)
    except ModelError as exc:
        return key, np.full((len(_STATE["alphas"]), _STATE["n_groups"]), -np.inf), 0, str(exc)  # type: ignore[arg-type]
    return _score_set(key, ts.log_p_doing, demonstrable(_STATE["world"], ts), None,  # type: ignore[arg-type]
                      step_matrix(_STATE["world"], ts))  # type: ignore[arg-type]


def _score_set(key: _Key, log_p_doing: np.ndarray | None, mask: np.ndarray | None, log_p_obs: np.ndarray | None,
               steps: sparse.csc_matrix) -> _Result:
    """Score one trajectory set: log_p_doing float[n_hypotheses, n_trajectories]; mask: `demonstrable` of the
    set or of a set it is part of (None = all); log_p_obs: Eq. 3 if already known (raw P_doing; then
    log_p_doing may be None) else None; steps: P(a | s, j), built once for every alpha (Section 4.2.1)."""
    world: World = _STATE["world"]  # type: ignore[assignment]
    alphas: tuple[float, ...] = _STATE["alphas"]  # type: ignore[assignment]
    n_groups: int = _STATE["n_groups"]  # type: ignore[assignment]
    out = np.full((len(alphas), n_groups), -np.inf)
    n_traj = steps.shape[1]
    allowed = None if mask is None or mask.all() else mask
    if allowed is not None and not allowed.any(axis=1).all():
        return key, out, n_traj, "a hypothesis has no kept trajectory that ends in its own goal"
    if log_p_obs is None:
        log_p_obs = log_observing(observing_likelihood(log_p_doing, allowed, str(_STATE["observing"])),
                                  log_prior_from(None, world.n_hypotheses))
    uniform: np.ndarray = _STATE["uniform"]  # type: ignore[assignment]
    n_h = world.n_hypotheses
    scores = _scratch("scores", n_h * n_traj).reshape(n_h, n_traj)
    # k alphas at a time share one product with P(a | s, j): their P_showing side by side, [j, alpha x h]
    k = max(1, min(len(alphas), _STACK_BYTES // (8 * n_h * n_traj)))
    for lo in range(0, len(alphas), k):
        group = alphas[lo : lo + k]
        stack = _scratch("stack", len(group) * n_h * n_traj).reshape(n_traj, len(group) * n_h)
        for i, alpha in enumerate(group):
            np.exp(log_showing(log_p_obs, alpha, allowed, out=scores), out=scores)
            stack[:, i * n_h : (i + 1) * n_h] = scores.T
        policies = state_action_policy(world, steps, stack.T)  # [alpha x h, s, a]
        for i in range(len(group)):
            ll = _STATE["scorer"].log_likelihoods(policies[i * n_h : (i + 1) * n_h],  # type: ignore[attr-defined]
                                                  float(_STATE["epsilon"]), uniform)
            out[lo + i] = _median_by_group(ll, _STATE["demo_g"], n_groups)  # type: ignore[arg-type]
    return key, out, n_traj, ""


# --------------------------------------------------------------------------- the fit


def fit_models(
    world: World,
    demos: Sequence[Demonstration],
    *,
    grid: FitGrid | None = None,
    epsilon: float = 1e-4,
    include_cutoff: bool = False,
    observing: str = "raw",
    jobs: int | None = None,
    max_model_mb: float | None = None,
    progress: Callable[[int, int, str], None] | None = None,
) -> FitResult:
    """Fit doing and showing per hypothesis x condition by maximum median likelihood (Section 4.2.1).

    jobs: worker processes (default: the CPU count, at most the number of (lambda, l_max, p_min)
    settings); 1 runs in this process. max_model_mb: the memory budget of all workers' trajectory sets
    together (default LIMITS.trajectory_bytes), shared equally between them; a setting over its share
    is skipped with a note. progress: called (done, total, label) as the settings finish (the
    command line passes its progress bar's `update`).
    """
    grid = grid or FitGrid()
    if not (0.0 <= epsilon < 1.0):
        raise ModelError(f"epsilon: expected a number in [0, 1), got {epsilon!r}")
    if not demos:
        raise ModelError("fit: no demonstrations")
    names = {d.world for d in demos}
    if len(names) > 1:
        raise ModelError(f"fit: demonstrations from several worlds ({', '.join(sorted(names))}); fit one at a time")
    t0 = time.perf_counter()
    keys_g = sorted({(d.hypothesis, d.condition) for d in demos}, key=lambda k: (world.hypothesis_index(k[0]), k[1]))
    group_of = {k: i for i, k in enumerate(keys_g)}
    demo_g = np.array([group_of[(d.hypothesis, d.condition)] for d in demos])
    demo_h = np.array([world.hypothesis_index(d.hypothesis) for d in demos])
    counts = demonstration_counts(world, demos)
    uniform = uniform_policy(world)
    n_groups = len(keys_g)

    # doing: Eq. 2 directly, lambda optimised per group (a log-spaced scan, then a bounded 1-D optimiser)
    q = value_iteration(world)

    def doing_medians(temperature: float) -> np.ndarray:
        policy = np.exp(doing_log_policy(q, temperature))
        policy[:, world.absorbing] = uniform[world.absorbing]
        return _median_by_group(every.log_likelihoods(policy, 0.0, uniform), demo_g, n_groups)

    every = _Scorer(counts, demo_h)
    group_rows = [np.flatnonzero(demo_g == g) for g in range(n_groups)]
    by_group = [_Scorer(counts[rows], np.zeros(len(rows), dtype=np.int64)) for rows in group_rows]

    def doing_median(temperature: float, g: int) -> float:
        """doing_medians(temperature)[g] from group g's hypothesis and demonstrations alone (the same numbers)."""
        h = int(demo_h[group_rows[g][0]])
        policy = np.exp(doing_log_policy(q[h : h + 1], temperature))
        policy[:, world.absorbing] = uniform[world.absorbing]
        return _median_inf(by_group[g].log_likelihoods(policy, 0.0, uniform))

    def fit_doing() -> tuple[np.ndarray, list[tuple[float, float, str]]]:
        return (np.stack([doing_medians(t) for t in grid.temperatures], axis=1),
                _optimise_doing(doing_medians, doing_median, n_groups))

    # showing: one task per lambda (every l_max, p_min and alpha inside; with include_cutoff, one per setting)
    keys = [(float(t), int(lm), float(p)) for t in grid.temperatures for lm in grid.l_maxes for p in grid.p_mins]
    if include_cutoff:
        tasks = [(key,) for key in keys]
    else:
        tasks = [tuple(k for k in keys if k[0] == t) for t in grid.temperatures]
    showing_table = np.full((n_groups, len(grid.temperatures), len(grid.l_maxes), len(grid.p_mins),
                             len(grid.alphas)), -np.inf)
    ModelParams(observing=observing)
    jobs = min(jobs or os.cpu_count() or 1, len(tasks))
    if max_model_mb is not None and not (np.isfinite(max_model_mb) and max_model_mb > 0):
        raise ModelError(f"max_model_mb: expected a number > 0, got {max_model_mb!r}")
    budget = (LIMITS.trajectory_bytes if max_model_mb is None else max_model_mb * MIB) / jobs
    init_args = (world, counts, demo_h, demo_g, n_groups, tuple(grid.alphas), float(epsilon), include_cutoff,
                 budget, observing)
    set_notes: dict[_Key, str] = {}

    def record(results: list[_Result], done: int) -> int:
        for key, table, _n_traj, note in results:
            ti, li, pi = grid.temperatures.index(key[0]), grid.l_maxes.index(key[1]), grid.p_mins.index(key[2])
            showing_table[:, ti, li, pi, :] = table.T
            if note:
                set_notes[key] = note
            done += 1
            if progress:
                progress(done, len(keys), f"lambda={key[0]:g} l_max={key[1]} p_min={key[2]:g}")
        return done

    done = 0
    if jobs <= 1:
        doing_table, doing_best = fit_doing()
        _init_worker(*init_args)
        try:
            for task in tasks:
                done = record(_showing_task(task), done)
        finally:
            _STATE.clear()  # the worker state and its buffers are not kept after the fit
    else:
        # largest enumerations first (the largest lambdas keep the most trajectories), so that the last
        # task is not the slowest one; the doing fit runs here while the workers start on them
        order = sorted(tasks, key=lambda task: (-max(k[1] for k in task), min(k[2] for k in task), -task[0][0]))
        import scipy.sparse  # noqa: F401  before the workers start: forked, they inherit it instead of each importing it

        with ProcessPoolExecutor(max_workers=jobs, initializer=_init_pool_worker, initargs=init_args) as pool:
            results = pool.map(_showing_task, order, chunksize=1)
            try:
                doing_table, doing_best = fit_doing()
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            for result in results:
                done = record(result, done)
    notes = [f"lambda={k[0]:g} l_max={k[1]} p_min={k[2]:g}: {set_notes[k]}" for k in keys if k in set_notes]

    groups = []
    for g, (hyp, cond) in enumerate(keys_g):
        doing_t, doing_ll, doing_edge = doing_best[g]
        flat = showing_table[g].reshape(-1)
        si = int(np.argmax(flat))
        best_show = float(flat[si])
        ti, li, pi, ai = np.unravel_index(si, showing_table.shape[1:])
        params = None
        if np.isfinite(best_show):
            params = ModelParams(temperature=grid.temperatures[ti], l_max=grid.l_maxes[li], p_min=grid.p_mins[pi],
                                 alpha=grid.alphas[ai], include_cutoff=include_cutoff, observing=observing)
        groups.append(GroupFit(
            hypothesis=hyp,
            condition=cond,
            n_demonstrations=int((demo_g == g).sum()),
            doing_temperature=doing_t,
            doing_median_log_likelihood=doing_ll,
            showing_params=params,
            showing_median_log_likelihood=best_show,
            edges=tuple(e for e in (doing_edge, *_showing_edges(showing_table[g], (ti, li, pi, ai), grid))
                        if e) if params is not None else ((doing_edge,) if doing_edge else ()),
        ))
        for edge in groups[-1].edges:
            notes.append(f"{hyp} {cond}: {edge}")
    return FitResult(groups=tuple(groups), grid=grid, epsilon=float(epsilon), doing_table=doing_table,
                     showing_table=showing_table, seconds=time.perf_counter() - t0, notes=tuple(notes))


def _optimise_doing(medians: Callable[[float], np.ndarray], median: Callable[[float, int], float],
                    n_groups: int) -> list[tuple[float, float, str]]:
    """Per group: (best lambda, its median log-likelihood, edge note or "") over DOING_LAMBDA_RANGE.
    medians(lambda): every group's median log-likelihood, float[n_groups]; median(lambda, g): group g's."""
    lo, hi = np.log(DOING_LAMBDA_RANGE[0]), np.log(DOING_LAMBDA_RANGE[1])
    scan = np.linspace(lo, hi, 57)
    table = np.stack([medians(float(np.exp(x))) for x in scan], axis=1)  # [g, k]
    out = []
    for g in range(n_groups):
        k = int(np.argmax(table[g]))
        best_x, best_ll = scan[k], float(table[g, k])
        if 0 < k < len(scan) - 1 and np.isfinite(best_ll):
            x, f = minimize_scalar_bounded(lambda x, g=g: -median(float(np.exp(x)), g), float(scan[k - 1]),
                                           float(scan[k + 1]), xatol=1e-4)
            if -f > best_ll:
                best_x, best_ll = x, -f
        edge = ""
        if k in (0, len(scan) - 1):
            inner = float(table[g, 1 if k == 0 else -2])
            if not (np.isfinite(best_ll) and abs(best_ll - inner) < EDGE_TOLERANCE):
                side = "lower" if k == 0 else "upper"
                edge = f"doing lambda at {np.exp(best_x):g} ({side} edge of {DOING_LAMBDA_RANGE})"
        out.append((float(np.exp(best_x)), best_ll, edge))
    return out


def _showing_edges(table: np.ndarray, best: tuple[int, ...], grid: FitGrid) -> list[str]:
    """Edge notes for a showing best fit: table float[n_t, n_l, n_p, n_a] of one group, best its index."""
    notes = []
    names = (("lambda", grid.temperatures), ("l_max", grid.l_maxes), ("p_min", grid.p_mins), ("alpha", grid.alphas))
    top = float(table[best])
    for axis, (name, values) in enumerate(names):
        i = best[axis]
        if len(values) < 2 or 0 < i < len(values) - 1:
            continue
        inner = list(best)
        inner[axis] = 1 if i == 0 else len(values) - 2
        if abs(top - float(table[tuple(inner)])) >= EDGE_TOLERANCE:
            side = "lower" if values[i] == min(values) else "upper"
            notes.append(f"showing {name} at {values[i]:g} ({side} edge of the grid)")
    return notes


def simulate_policy(
    world: World, policy: np.ndarray, hypothesis: int, rng: np.random.Generator, *, max_steps: int = 200
) -> np.ndarray:
    """A path (int[n_steps + 1] states) drawn by following P(a | s) = policy[hypothesis] from the start.

    policy: float[n_hypotheses, n_states, n_actions]. Stops on entering an absorbing cell or after
    max_steps actions (then the path is incomplete).
    """
    s = world.start
    path = [s]
    for _ in range(max_steps):
        p = policy[hypothesis, s]
        a = int(rng.choice(len(p), p=p / p.sum()))
        s = int(world.next_state[s, a])
        path.append(s)
        if world.absorbing[s]:
            break
    return np.array(path, dtype=np.int64)
