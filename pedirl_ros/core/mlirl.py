"""Maximum-likelihood IRL (Babes-Vroman, Marivate, Subramanian & Littman 2011; the paper's refs [4, 12]).

Reward of entering a cell s': R_w(s') = w . phi(s'), phi the one-hot feature of s' (white, orange, ...).
The demonstrator is Boltzmann over *soft* action values,

    Q(s, a) = w . phi(s') + discount * V(s')        (V = 0 past an absorbing s'),
    pi(a | s) = softmax(Q(s, .) / temperature),

with one of two soft backups V(s) = B(Q(s, .)) (option `backup`):
- "boltzmann" (default): V(s) = sum_a pi(a | s) Q(s, a), the Boltzmann-weighted average of the cited MLIRL
  (Babes-Vroman et al. 2011) and of its reference implementation (BURLAP's differentiable value iteration).
  It is not a contraction: at low temperature it can have several fixed points or none, and then
  `converged` is False.
- "mellowmax" (an option; ours): V(s) = temperature * log mean_a exp(Q(s, a) / temperature), the log-sum-exp
  minus log(number of available actions) (Asadi & Littman 2017). It is a contraction for discount < 1,
  so the fixed point is unique; unlike the plain log-sum-exp it adds no entropy bonus per step, which
  with discount 0.99 would make wandering forever worth more than the goal.
`temperature` is a temperature, like the model's lambda (larger = more random). The fixed point is found
by Newton's method on V from the hard-max values, with a line search and plain backups as the fallback,
capped at `max_iter` iterations.

MLIRL maximises L(w) = sum over demonstrated steps of log pi_w(a_t | s_t). The analytic gradient goes
through the fixed point (implicit differentiation of V = B(V, w), exact at convergence):

    dV/dw = (I - dB/dV)^-1 dB/dw,  dB_s/dV_t = discount * sum_{a: s'=t} W(s, a),
    dB_s/dw = sum_a W(s, a) phi(s'),
    W(s, a) = pi(a|s) (mellowmax)  or  pi(a|s) (1 + (Q(s, a) - V(s)) / temperature) (boltzmann),
    dL/dw = sum_{s,a} (n(s,a) - n(s) pi(a|s)) / temperature * (phi(s') + discount dV(s')/dw).

L depends on the demonstrations only through the step counts n(s, a), so many demonstrations cost one.
The paper (Section 4.3) says only "we constrained non-goal feature weights to be non-positive". Our choices
beyond that: non-goal weights in [-weight_bound, 0] with weight_bound 10 by default (the goal's magnitude; some
lower bound is needed, since an avoided tile's likelihood keeps rising as its weight falls); goal
(absorbing-feature) weights fixed (`goal_weight`; by default a goal reward shared by all hypotheses is fixed
at its value, exp2's +10) or learned in [0, weight_bound]; the white tiles' weight is learned like any other
non-goal feature.
Maximisation is projected BFGS gradient ascent (core.optimize.minimize_box) from several starting weights.
"""

from __future__ import annotations

import weakref
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.optimize import minimize_box, projected_gradient_norm
from pedirl_ros.core.params import BACKUPS as BACKUPS
from pedirl_ros.core.params import MLIRLOptions as MLIRLOptions  # defined there, numpy-free
from pedirl_ros.core.planning import value_iteration
from pedirl_ros.core.world import World


@dataclass(frozen=True, eq=False)
class _Structure:
    """Dense index arrays over the non-absorbing states ("rows") of a world, for fast small-array maths.

    rows: int[n_rows], the non-absorbing states. available: bool[n_rows, n_actions].
    next_row: int[n_rows, n_actions], row of the successor, or -1 if it is absorbing or unavailable.
    next_state: int[n_rows, n_actions], successor state (0 where unavailable).
    phi_next: float[n_rows, n_actions, n_features], feature of the successor (0 where unavailable).
    next_onehot: float[n_rows, n_actions, n_rows], 1 at the successor row.
    """

    rows: np.ndarray
    available: np.ndarray
    next_row: np.ndarray
    next_state: np.ndarray
    phi_next: np.ndarray
    next_onehot: np.ndarray


_STRUCTURES: weakref.WeakKeyDictionary[World, _Structure] = weakref.WeakKeyDictionary()
"""Per-world index arrays, dropped with the world."""


def _structure(world: World) -> _Structure:
    cached = _STRUCTURES.get(world)
    if cached is not None:
        return cached
    rows = np.flatnonzero(~world.absorbing)
    row_of = np.full(world.n_states, -1, dtype=np.int64)
    row_of[rows] = np.arange(len(rows))
    nxt = world.next_state[rows]
    available = nxt >= 0
    nxt0 = np.where(available, nxt, 0)
    next_row = np.where(available, row_of[nxt0], -1)
    phi = feature_matrix(world)[nxt0] * available[:, :, None]
    onehot = np.zeros((len(rows), world.n_actions, len(rows)))
    r_idx, a_idx = np.nonzero(next_row >= 0)
    onehot[r_idx, a_idx, next_row[r_idx, a_idx]] = 1.0
    st = _Structure(rows=rows, available=available, next_row=next_row, next_state=nxt0,
                    phi_next=phi, next_onehot=onehot)
    _STRUCTURES[world] = st
    return st


def feature_matrix(world: World) -> np.ndarray:
    """phi: float[n_states, n_features], the one-hot feature of each cell."""
    phi = np.zeros((world.n_states, len(world.features)))
    phi[np.arange(world.n_states), world.state_feature] = 1.0
    return phi


def goal_features(world: World) -> tuple[int, ...]:
    """Indices of the features of absorbing cells (the goal weights)."""
    return tuple(sorted(set(world.state_feature[world.absorbing].tolist())))


# --------------------------------------------------------------------------- soft values


@dataclass(frozen=True)
class SoftValues:
    """Soft values at a weight vector.

    q: float[n_states, n_actions], -inf where unavailable and at absorbing states.
    log_pi: float[n_states, n_actions], log softmax(q / temperature).
    value: float[n_states] (0 at absorbing states). dvalue_dw: float[n_states, n_features].
    """

    q: np.ndarray
    log_pi: np.ndarray
    value: np.ndarray
    dvalue_dw: np.ndarray
    iterations: int
    converged: bool
    residual: float


def _soft_backup(
    st: _Structure, reward: np.ndarray, v: np.ndarray, discount: float, temperature: float, backup: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One backup: (B(V) float[n_rows], Q, pi, log_pi float[n_rows, n_actions]); Q = -inf where unavailable."""
    cont = np.where(st.next_row >= 0, v[np.maximum(st.next_row, 0)], 0.0)
    q = np.where(st.available, reward + discount * cont, -np.inf)
    z = q / temperature
    top = z.max(axis=1, keepdims=True)
    z = z - top
    ez = np.exp(z)
    norm = ez.sum(axis=1, keepdims=True)
    pi = ez / norm
    log_pi = z - np.log(norm)
    if backup == "mellowmax":
        value = temperature * (top[:, 0] + np.log(norm[:, 0]) - np.log(st.available.sum(axis=1)))
    else:
        value = np.sum(pi * np.where(st.available, q, 0.0), axis=1)
    return value, q, pi, log_pi


def soft_values(
    world: World,
    weights: np.ndarray,
    *,
    temperature: float,
    discount: float | None = None,
    tol: float = 1e-11,
    max_iter: int = 1000,
    init_value: np.ndarray | None = None,
    backup: str = "boltzmann",
) -> SoftValues:
    """The fixed point V = B(V, w) of the soft backup `backup` and dV/dw (see the module docstring): the
    Boltzmann-weighted average ("boltzmann", the default) or mellowmax.

    init_value: float[n_states], a warm start (default: the hard-max values of the same weights).
    """
    if not (temperature > 0 and np.isfinite(temperature)):
        raise ModelError(f"lambda (temperature): expected a finite number > 0, got {temperature}")
    if backup not in BACKUPS:
        raise ModelError(f"backup: expected one of {', '.join(BACKUPS)}, got {backup!r}")
    st = _structure(world)
    discount = world.discount if discount is None else float(discount)
    weights = np.asarray(weights, dtype=float)
    if weights.shape != (len(world.features),):
        raise ModelError(f"weights: expected {len(world.features)} values (one per feature), got {weights.shape}")
    n_rows = len(st.rows)
    reward = st.phi_next @ weights  # [r, a]
    v = (_hard_values(world, st.rows, weights, discount) if init_value is None
         else np.asarray(init_value, float)[st.rows])

    def jacobian(q: np.ndarray, pi: np.ndarray, v_out: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if backup == "mellowmax":
            w_ra = np.where(st.available, pi, 0.0)
        else:
            q0 = np.where(st.available, q, 0.0)
            w_ra = np.where(st.available, pi * (1.0 + (q0 - v_out[:, None]) / temperature), 0.0)
        return discount * np.einsum("ra,rab->rb", w_ra, st.next_onehot), w_ra

    eye = np.eye(n_rows)
    b, q, pi, log_pi = _soft_backup(st, reward, v, discount, temperature, backup)
    g = v - b
    residual = float(np.max(np.abs(g))) if n_rows else 0.0
    iterations = 0
    # Newton on G(V) = V - B(V) with a backtracking line search on max|G|; a plain backup if Newton stalls.
    while residual > tol and iterations < max_iter:
        iterations += 1
        jac, _ = jacobian(q, pi, b)
        try:
            step = np.linalg.solve(eye - jac, g)
        except np.linalg.LinAlgError:
            step = g
        t = 1.0
        for _ in range(30):
            v_try = v - t * step
            out = _soft_backup(st, reward, v_try, discount, temperature, backup)
            r_try = float(np.max(np.abs(v_try - out[0])))
            if r_try < residual:
                break
            t *= 0.5
        else:
            v_try = b
            out = _soft_backup(st, reward, v_try, discount, temperature, backup)
            r_try = float(np.max(np.abs(v_try - out[0])))
        v = v_try
        b, q, pi, log_pi = out
        g = v - b
        residual = r_try
    jac, w_ra = jacobian(q, pi, b)
    db_dw = np.einsum("ra,rak->rk", w_ra, st.phi_next)
    dv_dw = np.linalg.solve(eye - jac, db_dw)

    q_full = np.full((world.n_states, world.n_actions), -np.inf)
    q_full[st.rows] = q
    log_pi_full = np.full_like(q_full, -np.inf)
    log_pi_full[st.rows] = np.where(st.available, log_pi, -np.inf)
    value = np.zeros(world.n_states)
    value[st.rows] = b
    dvalue = np.zeros((world.n_states, len(weights)))
    dvalue[st.rows] = dv_dw
    return SoftValues(q=q_full, log_pi=log_pi_full, value=value, dvalue_dw=dvalue, iterations=iterations,
                      converged=bool(residual <= tol), residual=residual)


def _hard_values(world: World, rows: np.ndarray, weights: np.ndarray, discount: float) -> np.ndarray:
    """V*(s) = max_a Q*(s, a) of the reward phi(s') @ w (planning.value_iteration, at most 500 sweeps as a
    start for Newton: a reward with no fixed point under discount 1 is not iterated further), float[n_rows]
    over the non-absorbing `rows`."""
    # [1, s]: every absorbing cell ends the episode, as in MLIRL's rows (in a one-hypothesis world the row
    # is read as that hypothesis, with its goal reading: only the start for Newton differs then)
    reward = (feature_matrix(world) @ weights)[None, :]
    q = value_iteration(world, reward, discount=discount, tol=1e-12, max_iter=500)[0]
    return q[rows].max(axis=1)


# --------------------------------------------------------------------------- likelihood


def step_counts(world: World, demonstrations: Iterable[object]) -> np.ndarray:
    """n(s, a): float[n_states, n_actions], how often each action was taken in each state.

    Each demonstration is an object with `states` and `actions` (a Demonstration) or a pair
    (states, actions) of int arrays with len(states) >= len(actions). Steps in absorbing states or with
    unavailable actions raise ModelError.
    """
    counts = np.zeros((world.n_states, world.n_actions))
    for d in demonstrations:
        states, actions = (d.states, d.actions) if hasattr(d, "actions") else d  # type: ignore[union-attr]
        states = np.asarray(states, dtype=np.int64)[: len(actions)]
        actions = np.asarray(actions, dtype=np.int64)
        ok = (world.next_state[states, actions] >= 0) & ~world.absorbing[states]
        if not ok.all():
            bad = int(np.flatnonzero(~ok)[0])
            raise ModelError(f"demonstration step {bad}: action {int(actions[bad])} is not available in "
                             f"{world.cell(int(states[bad]))}")
        np.add.at(counts, (states, actions), 1.0)
    return counts


def log_likelihood(
    world: World,
    weights: np.ndarray,
    counts: np.ndarray,
    *,
    temperature: float,
    discount: float | None = None,
    values: SoftValues | None = None,
    backup: str = "boltzmann",
) -> tuple[float, np.ndarray, SoftValues]:
    """(L(w), dL/dw float[n_features], the soft values) for step counts n(s, a)."""
    if values is None:
        values = soft_values(world, weights, temperature=temperature, discount=discount, backup=backup)
    sv = values
    st = _structure(world)
    discount = world.discount if discount is None else float(discount)
    c = counts[st.rows]  # [r, a]
    log_pi = sv.log_pi[st.rows]
    ll = float(np.sum(c[c > 0] * log_pi[c > 0]))
    pi = np.exp(log_pi)
    g = (c - c.sum(axis=1, keepdims=True) * pi) / temperature  # dL/dQ, 0 where unavailable
    dq_dw = st.phi_next + discount * np.where((st.next_row >= 0)[:, :, None], sv.dvalue_dw[st.next_state], 0.0)
    return ll, np.einsum("ra,rak->k", g, dq_dw), sv


# --------------------------------------------------------------------------- the estimator


@dataclass(frozen=True)
class MLIRLResult:
    """What MLIRL learned.

    weights: float[n_features], in the order of `features`. log_likelihood: L at the weights.
    gradient_norm: norm of the projected gradient (0 on an active bound when the gradient points out).
    iterations / evaluations: of the best restart's optimiser. converged: the optimiser stopped on its
    tolerance and the soft values settled. restart_log_likelihoods: L reached from every start.
    """

    features: tuple[str, ...]
    weights: np.ndarray
    log_likelihood: float
    gradient_norm: float
    iterations: int
    evaluations: int
    converged: bool
    temperature: float
    n_steps: int
    restart_log_likelihoods: tuple[float, ...] = field(default=())

    def weight(self, feature: str) -> float:
        return float(self.weights[self.features.index(feature)])


def mlirl(
    world: World,
    demonstrations: Iterable[object] | None = None,
    *,
    counts: np.ndarray | None = None,
    options: MLIRLOptions | None = None,
    rng: np.random.Generator | None = None,
    fixed: Mapping[str, float] | None = None,
) -> MLIRLResult:
    """Learn feature weights from demonstrations (or from step counts n(s, a)) by maximum likelihood.

    fixed: feature name -> weight held constant (on top of the goal weights unless learn_goal).
    rng seeds the restarts (default a Generator seeded 0, so results are reproducible).
    """
    opts = options or MLIRLOptions()
    rng = rng if rng is not None else np.random.default_rng(0)
    if counts is None:
        if demonstrations is None:
            raise ModelError("mlirl: give demonstrations or counts")
        counts = step_counts(world, demonstrations)
    counts = np.asarray(counts, dtype=float)
    n_features = len(world.features)
    goals = goal_features(world)
    lo = np.full(n_features, -float(opts.weight_bound))
    hi = np.zeros(n_features)
    if opts.learn_goal:
        lo[list(goals)] = 0.0
        hi[list(goals)] = float(opts.weight_bound)
    else:
        for g in goals:
            rewards = world.feature_reward[:, g]
            if opts.goal_weight is not None:
                lo[g] = hi[g] = float(opts.goal_weight)
            elif np.ptp(rewards) == 0:  # the same goal reward under every hypothesis (exp2): known, fixed
                lo[g] = hi[g] = float(rewards[0])
            else:  # which goal pays differs between hypotheses (exp1): learned
                lo[g], hi[g] = 0.0, float(opts.weight_bound)
    for name, value in (fixed or {}).items():
        if name not in world.features:
            raise ModelError(f"fixed weight: unknown feature {name!r}; features: {', '.join(world.features)}")
        lo[world.features.index(name)] = hi[world.features.index(name)] = float(value)
    free = lo < hi
    base = lo.copy()

    warm: list[np.ndarray | None] = [None]

    def objective(x: np.ndarray) -> tuple[float, np.ndarray]:
        w = base.copy()
        w[free] = x
        sv = soft_values(world, w, temperature=opts.temperature, discount=opts.discount, init_value=warm[0],
                         max_iter=50, backup=opts.backup)
        if not sv.converged:  # a poor warm start: retry from the hard-max values
            sv = soft_values(world, w, temperature=opts.temperature, discount=opts.discount, backup=opts.backup)
        warm[0] = sv.value
        ll, grad, _ = log_likelihood(world, w, counts, temperature=opts.temperature, discount=opts.discount,
                                     values=sv)
        return -ll, -grad[free]

    starts = [np.clip(np.zeros(n_features), lo, hi)[free]]
    for _ in range(opts.restarts - 1):
        starts.append(rng.uniform(lo[free], hi[free]))
    best = None
    lls = []
    for x0 in starts:
        warm[0] = None
        if free.any():
            opt = minimize_box(objective, x0, lo[free], hi[free], gtol=opts.gtol, max_iter=opts.max_iter)
            res_x, n_it, n_ev, ok = opt.x, opt.iterations, opt.evaluations, opt.converged
        else:
            res_x, n_it, n_ev, ok = base[free], 0, 1, True
        w = base.copy()
        w[free] = res_x
        ll, grad, sv = log_likelihood(world, w, counts, temperature=opts.temperature, discount=opts.discount,
                                      backup=opts.backup)
        lls.append(ll)
        if best is None or ll > best[1]:
            best = (w, ll, grad, n_it, n_ev, ok and sv.converged)
    assert best is not None
    w, ll, grad, n_it, n_ev, ok = best
    gnorm = projected_gradient_norm(np.where(free, grad, 0.0), w, lo, hi)
    return MLIRLResult(
        features=world.features,
        weights=w,
        log_likelihood=ll,
        gradient_norm=gnorm,
        iterations=n_it,
        evaluations=n_ev,
        converged=ok,
        temperature=opts.temperature,
        n_steps=int(counts.sum()),
        restart_log_likelihoods=tuple(lls),
    )
