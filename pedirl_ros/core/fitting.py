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
counts) is computed once per (lambda, l_max, p_min); those settings run in parallel processes.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from pedirl_ros.core.demonstrations import Demonstration
from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.limits import LIMITS, MIB
from pedirl_ros.core.model import ModelParams
from pedirl_ros.core.params import DOING_LAMBDA_RANGE as DOING_LAMBDA_RANGE
from pedirl_ros.core.params import FitGrid as FitGrid
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import demonstrable, log_observing, log_prior_from, log_showing, observing_likelihood
from pedirl_ros.core.state_action import state_action_policy, step_matrix, uniform_policy
from pedirl_ros.core.trajectories import enumerate_trajectories
from pedirl_ros.core.world import World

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


def _log_likelihoods(policy: np.ndarray, counts: np.ndarray, demo_h: np.ndarray, epsilon: float,
                     uniform: np.ndarray) -> np.ndarray:
    """log prod_t P(a_t | s_t, R_d) for every demonstration; policy: float[n_hypotheses, n_states, n_actions]."""
    if epsilon > 0:
        policy = (1.0 - epsilon) * policy + epsilon * uniform[None]
    with np.errstate(divide="ignore"):
        log_policy = np.log(policy).reshape(policy.shape[0], -1)  # [h, sa]
    out = np.empty(len(demo_h))
    for h in np.unique(demo_h):
        rows = demo_h == h
        c = counts[rows]
        lp = log_policy[h]
        used = c > 0
        # 0 * -inf must stay 0 for (s, a) the demonstration never takes
        out[rows] = np.where(used, c * np.where(used, lp[None, :], 0.0), 0.0).sum(axis=1)
        bad = (used & np.isneginf(lp)[None, :]).any(axis=1)
        out[np.flatnonzero(rows)[bad]] = -np.inf
    return out


# --------------------------------------------------------------------------- worker side

_STATE: dict[str, object] = {}


def _init_worker(world: World, counts: np.ndarray, demo_h: np.ndarray, demo_g: np.ndarray, n_groups: int,
                 alphas: tuple[float, ...], epsilon: float, include_cutoff: bool, max_bytes: float,
                 observing: str = "raw") -> None:
    _STATE.clear()
    _STATE.update(world=world, counts=counts, demo_h=demo_h, demo_g=demo_g, n_groups=n_groups, alphas=alphas,
                  epsilon=epsilon, include_cutoff=include_cutoff, uniform=uniform_policy(world), max_bytes=max_bytes,
                  observing=observing)


def _showing_key(key: tuple[float, int, float]) -> tuple[tuple[float, int, float], np.ndarray, int, str]:
    """Median log-likelihood per group for every alpha at one (lambda, l_max, p_min): float[n_alphas, n_groups]."""
    temperature, l_max, p_min = key
    world: World = _STATE["world"]  # type: ignore[assignment]
    alphas: tuple[float, ...] = _STATE["alphas"]  # type: ignore[assignment]
    n_groups: int = _STATE["n_groups"]  # type: ignore[assignment]
    out = np.full((len(alphas), n_groups), -np.inf)
    q = _STATE.get("q")
    if q is None:  # Q* of the world: the same for every setting, computed once per worker
        q = _STATE["q"] = value_iteration(world)
    log_pi = doing_log_policy(q, temperature)  # type: ignore[arg-type]
    try:
        ts = enumerate_trajectories(world, log_pi, l_max=l_max, p_min=p_min,
                                    include_cutoff=bool(_STATE["include_cutoff"]),
                                    max_bytes=float(_STATE["max_bytes"]))  # type: ignore[arg-type]
    except ModelError as exc:
        return key, out, 0, str(exc)
    allowed = demonstrable(world, ts)
    if allowed is not None and not allowed.any(axis=1).all():
        return key, out, ts.n_trajectories, "a hypothesis has no kept trajectory that ends in its own goal"
    log_p_obs = log_observing(observing_likelihood(ts.log_p_doing, allowed, str(_STATE["observing"])),
                              log_prior_from(None, world.n_hypotheses))
    steps = step_matrix(world, ts)  # P(a | s, j), built once for every alpha (Section 4.2.1)
    uniform: np.ndarray = _STATE["uniform"]  # type: ignore[assignment]
    for i, alpha in enumerate(alphas):
        policy = state_action_policy(world, steps, np.exp(log_showing(log_p_obs, alpha, allowed)))  # [h, s, a]
        ll = _log_likelihoods(policy, _STATE["counts"], _STATE["demo_h"], float(_STATE["epsilon"]),  # type: ignore[arg-type]
                              uniform)
        out[i] = _median_by_group(ll, _STATE["demo_g"], n_groups)  # type: ignore[arg-type]
    return key, out, ts.n_trajectories, ""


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
        return _median_by_group(_log_likelihoods(policy, counts, demo_h, 0.0, uniform), demo_g, n_groups)

    def fit_doing() -> tuple[np.ndarray, list[tuple[float, float, str]]]:
        return (np.stack([doing_medians(t) for t in grid.temperatures], axis=1),
                _optimise_doing(doing_medians, n_groups))

    # showing: one task per (lambda, l_max, p_min), every alpha inside
    keys = [(float(t), int(lm), float(p)) for t in grid.temperatures for lm in grid.l_maxes for p in grid.p_mins]
    show = progress
    showing_table = np.full((n_groups, len(grid.temperatures), len(grid.l_maxes), len(grid.p_mins),
                             len(grid.alphas)), -np.inf)
    notes: list[str] = []
    ModelParams(observing=observing)
    jobs = min(jobs or os.cpu_count() or 1, len(keys))
    if max_model_mb is not None and not (np.isfinite(max_model_mb) and max_model_mb > 0):
        raise ModelError(f"max_model_mb: expected a number > 0, got {max_model_mb!r}")
    budget = (LIMITS.trajectory_bytes if max_model_mb is None else max_model_mb * MIB) / jobs
    init_args = (world, counts, demo_h, demo_g, n_groups, tuple(grid.alphas), float(epsilon), include_cutoff,
                 budget, observing)

    def record(result: tuple[tuple[float, int, float], np.ndarray, int, str], done: int) -> None:
        key, table, _n_traj, note = result
        ti, li, pi = grid.temperatures.index(key[0]), grid.l_maxes.index(key[1]), grid.p_mins.index(key[2])
        showing_table[:, ti, li, pi, :] = table.T
        if note:
            notes.append(f"lambda={key[0]:g} l_max={key[1]} p_min={key[2]:g}: {note}")
        if show:
            show(done, len(keys), f"lambda={key[0]:g} l_max={key[1]} p_min={key[2]:g}")

    if jobs <= 1:
        doing_table, doing_best = fit_doing()
        _init_worker(*init_args)
        for done, key in enumerate(keys, start=1):
            record(_showing_key(key), done)
    else:
        # largest enumerations first, so that the last task is not the slowest one; the doing fit runs
        # here while the workers start on them
        order = sorted(keys, key=lambda k: (-k[1], k[2], -k[0]))
        with ProcessPoolExecutor(max_workers=jobs, initializer=_init_worker, initargs=init_args) as pool:
            results = pool.map(_showing_key, order, chunksize=1)
            try:
                doing_table, doing_best = fit_doing()
            except BaseException:
                pool.shutdown(wait=False, cancel_futures=True)
                raise
            for done, result in enumerate(results, start=1):
                record(result, done)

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


def _optimise_doing(medians: Callable[[float], np.ndarray], n_groups: int) -> list[tuple[float, float, str]]:
    """Per group: (best lambda, its median log-likelihood, edge note or "") over DOING_LAMBDA_RANGE."""
    from scipy.optimize import minimize_scalar

    lo, hi = np.log(DOING_LAMBDA_RANGE[0]), np.log(DOING_LAMBDA_RANGE[1])
    scan = np.linspace(lo, hi, 57)
    table = np.stack([medians(float(np.exp(x))) for x in scan], axis=1)  # [g, k]
    out = []
    for g in range(n_groups):
        k = int(np.argmax(table[g]))
        best_x, best_ll = scan[k], float(table[g, k])
        if 0 < k < len(scan) - 1 and np.isfinite(best_ll):
            res = minimize_scalar(lambda x, g=g: -medians(float(np.exp(x)))[g], bounds=(scan[k - 1], scan[k + 1]),
                                  method="bounded", options={"xatol": 1e-4})
            if -res.fun > best_ll:
                best_x, best_ll = float(res.x), float(-res.fun)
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
