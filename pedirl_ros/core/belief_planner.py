"""Showing at scale: plan in the literal observer's belief space instead of enumerating trajectories.

Exact showing (Algorithm 1) needs every kept trajectory, and their number grows exponentially with
l_max and the grid. Following the authors' later work (Ho, Cushman, Littman & Austerweil, "Communication
in action", 2021), showing is treated as planning in a belief MDP:

- state: (cell, b) where b = P_literal(R | prefix) is the literal observer's posterior (Eq. 3), which is
  a deterministic function of the path so far;
- reward of a step s -> s': the task reward of the true hypothesis, discounted as in the world, plus
  `weight` times the gain f(b_{t+1}(R*)) - f(b_t(R*)), with f = log (default) or the identity;
- episode: from the start to entering an absorbing cell within `l_max` actions; under the world's goal
  reading "own" only paths ending in R*'s own goals are demonstrations (entering another goal ends the path
  elsewhere, so such paths are dropped), as in the exact model (core.showing.demonstrable).

The gains telescope, so a path's objective is J = G_{R*}(path) + weight * (f(b_T(R*)) - f(b_0(R*))):
the task return plus the information the demonstration leaves the observer with. With weight = 0 this
is a doer; with a large weight and the paper's p_min constraint it targets the mode of P_showing
(which maximises P_observing(R* | j) over the kept set, Eq. 5).

Search: a beam search over depth t = 1..l_max, i.e. a dynamic programme over (cell, time) whose
entries carry the observer's posterior along each beam. At each depth every beam entry is expanded by
its available actions; entries reaching an absorbing cell become candidate demonstrations; the rest are
ranked by J so far plus the exact task value to go V*_{R*}(s') (the posterior-dependent part of the
score is the information already conveyed, b_t(R*)). Two prunings keep it a DP rather than a list of
paths: (1) entries with the same cell and (to 1e-9) the same posterior are merged, keeping the better
J, which is exact because their futures are identical; (2) at most `per_cell` entries per cell and
`beam_width` in all survive a depth, so the beam stays spread over the grid instead of collapsing onto
one corridor. Entries that can no longer reach an absorbing cell in the remaining steps are dropped, so
the beam always holds a completable path and the result is a valid demonstration (start to an absorbing
cell, available actions only). With p_min > 0 the kept-set rule of Algorithm 1 line 6 is applied too
(an entry survives only if some hypothesis can still complete it with doing probability > p_min), so the
beam searches exactly the set the exact planner enumerates.

l_max, the most actions of a demonstration (BeliefParams.l_max; None: chosen from the gain, per
demonstration). The search runs
depth by depth up to `l_max_ceiling(world)`; at each depth t the best candidate (highest J) completing at t
is compared with the current choice c: the search extends to it when the literal observer's posterior on
the truth rises by at least `gain_per_step` per extra action, P_t(R*) - P_c(R*) >= gain_per_step (t - |c|)
(default 0.01: one point of probability pays for one step). The first candidate found is the first
choice. The search stops once no longer path can pay, t > |c| + (1 - P_c(R*)) / gain_per_step, so a
demonstration that already convinces the observer ends the search early. The result is the last choice.

Cost: O(l_max * beam_width * n_actions * n_hypotheses) for the search plus value iteration,
O(iterations * n_states * n_actions * n_hypotheses): it grows with l_max and the grid, never
with the number of trajectories. It is approximate: the best path can fall out of the beam.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.model import MODES, ModelParams
from pedirl_ros.core.observer import log_posterior_path
from pedirl_ros.core.params import GAINS as GAINS  # defined there, numpy-free
from pedirl_ros.core.params import BeliefParams as BeliefParams
from pedirl_ros.core.planning import doing_log_policy, logsumexp, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.trajectories import best_completion
from pedirl_ros.core.world import ACTIONS, World, action_string

PLANNERS = ("exact", "belief")
_MERGE_DECIMALS = 9


@dataclass(frozen=True, eq=False)
class PlannedPath:
    """One path a planner chose for a hypothesis, with its scores (what the planners return; a path read
    from a demonstrations file or a recording is a core.demonstrations.Demonstration).

    Fields:
        hypothesis: index of the true hypothesis R*.
        mode: "showing" or "doing"; method: "belief" (beam search), "viterbi" or "sampled" (doing).
        states: int[T + 1], visited states, start first, the absorbing cell last (unless cut off).
        actions: int[T], action indices into ACTIONS.
        log_posterior: float[T + 1, n_hypotheses], the literal observer's log P(R | first t steps).
        task_return: discounted reward of the path under R*.
        objective: task_return + weight * gain (the belief planner's J; for doing paths weight is 0).
        complete: ends by entering an absorbing cell.
        n_expanded: (prefix, action) pairs the search scored.
    """

    hypothesis: int
    mode: str
    method: str
    states: np.ndarray
    actions: np.ndarray
    log_posterior: np.ndarray
    task_return: float
    objective: float
    complete: bool
    n_expanded: int
    l_max: int = 0
    """The l_max the search ran to (the given one, or with the automatic rule the depth where it stopped)."""

    def __post_init__(self) -> None:
        for name in ("states", "actions", "log_posterior"):
            getattr(self, name).setflags(write=False)
        if len(self.states) != len(self.actions) + 1:
            raise ValueError(f"states and actions: {len(self.states)} != {len(self.actions)} + 1")

    @property
    def action_string(self) -> str:
        """The actions as one string, e.g. ``">>^>>>v"``."""
        return action_string(self.actions)

    @property
    def p_true(self) -> np.ndarray:
        """float[T]: the literal observer's P(R* | first t steps) for t = 1..T (for core.legibility)."""
        return np.exp(self.log_posterior[1:, self.hypothesis])


def default_l_max(world: World, hypothesis: int | None = None) -> int:
    """Shortest distance from the start to an absorbing cell (with `hypothesis`: to one of its own goals,
    World.distance_to_absorbing) plus max(6, half of it): the doing planner's l_max when the showing
    l_max is automatic, and the old fixed default."""
    shortest = int(world.distance_to_absorbing(hypothesis)[world.start])
    return shortest + max(6, shortest // 2)


def l_max_ceiling(world: World, hypothesis: int | None = None) -> int:
    """The automatic l_max's ceiling: three times the shortest distance to an absorbing cell (with
    `hypothesis`: to one of its own goals), plus 30."""
    return 3 * int(world.distance_to_absorbing(hypothesis)[world.start]) + 30


_HASH = np.random.default_rng(20161205).integers(1, 2**63 - 1, size=64, dtype=np.int64).astype(np.uint64) | 1


def _first_of_each(cells: np.ndarray, log_b: np.ndarray) -> np.ndarray:
    """Positions of the first row of each distinct (cell, posterior rounded to 1e-9), in input order.

    cells: int[k]; log_b: float[k, n_hypotheses]. Rows are hashed, then rows with equal hashes are
    compared exactly, so distinct rows are never merged (a hash collision only skips a merge).
    """
    quant = np.round(np.maximum(log_b, -1e6) * 10.0**_MERGE_DECIMALS).astype(np.int64)  # -inf safe
    quant = np.column_stack([cells.astype(np.int64), quant])
    mult = np.resize(_HASH, quant.shape[1])
    with np.errstate(over="ignore"):
        digest = (quant.astype(np.uint64) * mult[None, :]).sum(axis=1, dtype=np.uint64)
    by_hash = np.argsort(digest, kind="stable")
    sorted_digest = digest[by_hash]
    pair = np.flatnonzero(sorted_digest[1:] == sorted_digest[:-1])  # equal hashes: compare those rows only
    same = np.all(quant[by_hash[pair + 1]] == quant[by_hash[pair]], axis=1)
    keep = np.ones(len(cells), dtype=bool)
    keep[by_hash[pair + 1][same]] = False
    return np.flatnonzero(keep)


def _gain_values(log_b_true: np.ndarray, gain: str) -> np.ndarray:
    return log_b_true if gain == "log" else np.exp(log_b_true)


def belief_showing_path(
    world: World,
    log_pi: np.ndarray,
    q: np.ndarray,
    hypothesis: int,
    log_prior: np.ndarray,
    params: BeliefParams,
    *,
    discount: float | None = None,
    selection: str = "best",
    rng: np.random.Generator | None = None,
    alpha: float = 1.0,
) -> PlannedPath:
    """A showing demonstration for hypothesis R* from the beam search (module docstring).

    selection "best": the candidate with the highest J (deterministic: ties go to the shorter path, then
    the lower state and action index). "sample": Eq. 5 restricted to the candidates the search found,
    P(path) proportional to P_literal(R* | path)^alpha, drawn with `rng`.

    log_pi: float[n_hypotheses, n_states, n_actions], the literal observer's doing model (Eq. 2);
    q: float[n_hypotheses, n_states, n_actions], Q* (its max gives the task value to go);
    log_prior: float[n_hypotheses].
    """
    if selection not in ("best", "sample"):
        raise ModelError(f"selection: expected 'best' or 'sample', got {selection!r}")
    if selection == "sample" and rng is None:
        raise ModelError("belief_showing_path: selection 'sample' needs an rng")
    n_hyp = log_pi.shape[0]
    h = int(hypothesis)
    discount = world.discount if discount is None else float(discount)
    auto = params.l_max is None
    l_max = l_max_ceiling(world, h) if auto else int(params.l_max)
    goals = world.absorbing_by_hypothesis[h]  # where R*'s demonstrations may end (the goal reading)
    dist = world.distance_to_absorbing(h)
    if not params.include_cutoff and not 0 <= dist[world.start] <= l_max:
        raise ModelError(_unreachable(world, h, l_max, int(dist[world.start])))
    value = np.where(world.absorbing, 0.0, np.max(q[h], axis=1))
    value = np.where(np.isfinite(value), value, 0.0)
    log_p_min = np.log(params.p_min) if params.p_min > 0 else -np.inf
    completion = None
    if params.p_min > 0:
        # [r, s, h]: a beam's rows gathered per (r, state) with the hypotheses contiguous
        completion = np.ascontiguousarray(
            best_completion(world, log_pi, l_max, params.include_cutoff).transpose(1, 2, 0))
        completion[:, world.absorbing, :] = 0.0
    next_state = world.next_state
    reward_h = world.reward[h]
    log_pi_sah = np.ascontiguousarray(log_pi.transpose(1, 2, 0))  # [s, a, h]: a beam's rows gathered contiguously
    b0 = _gain_values(np.array(log_prior[h] - logsumexp(log_prior)), params.gain)

    # Beam at the current depth: one row per entry.
    beam_state = np.array([world.start], dtype=np.int64)
    beam_logp = np.zeros((1, n_hyp))  # log P_doing(prefix | R_h), [entry, h]
    beam_return = np.zeros(1)  # discounted task return so far
    parents: list[np.ndarray] = []  # per depth: beam index at the previous depth
    acts: list[np.ndarray] = []  # per depth: action taken into the entry
    # Candidates (complete paths): depth, parent beam index at depth - 1, action, final state, J.
    cand_depth: list[np.ndarray] = []
    cand_parent: list[np.ndarray] = []
    cand_action: list[np.ndarray] = []
    cand_state: list[np.ndarray] = []
    cand_score: list[np.ndarray] = []
    cand_log_b: list[np.ndarray] = []  # log P_literal(R* | path) of each candidate
    n_expanded = 0
    chosen_depth, chosen_p = 0, 0.0  # automatic l_max: the current choice's length and P(R*)
    reached = l_max
    for depth in range(1, l_max + 1):
        if auto and chosen_depth and depth > chosen_depth + (1.0 - chosen_p) / params.gain_per_step:
            reached = depth - 1
            break
        remaining = l_max - depth
        succ = next_state[beam_state]  # [k, a]
        k_idx, a_idx = np.nonzero(succ >= 0)
        child = succ[k_idx, a_idx]
        n_expanded += len(child)
        logp = beam_logp[k_idx] + log_pi_sah[beam_state[k_idx], a_idx]  # [c, h]
        ret = beam_return[k_idx] + discount ** (depth - 1) * reward_h[child]
        joint = logp + log_prior[None, :]
        log_b = joint - logsumexp(joint, axis=1, keepdims=True)
        info = params.weight * (_gain_values(log_b[:, h], params.gain) - b0)
        score = ret + info
        keep = np.ones(len(child), dtype=bool)
        if completion is not None:
            best = np.max(logp + completion[remaining, child, :], axis=1)
            keep &= best > log_p_min
        done = goals[child] & keep  # entering another hypothesis's goal ends the path, not as a demonstration
        if done.any():
            cand_depth.append(np.full(int(done.sum()), depth))
            cand_parent.append(k_idx[done])
            cand_action.append(a_idx[done])
            cand_state.append(child[done])
            cand_score.append(score[done])
            cand_log_b.append(log_b[done, h])
            if auto:
                top = int(np.lexsort((np.arange(int(done.sum())), -score[done]))[0])
                p_top = float(np.exp(log_b[done, h][top]))
                if not chosen_depth or p_top - chosen_p >= params.gain_per_step * (depth - chosen_depth):
                    chosen_depth, chosen_p = depth, p_top
        running = keep & ~world.absorbing[child]
        if not params.include_cutoff:
            running &= (dist[child] >= 0) & (dist[child] <= remaining)
        if depth == l_max and params.include_cutoff and running.any():
            cand_depth.append(np.full(int(running.sum()), depth))
            cand_parent.append(k_idx[running])
            cand_action.append(a_idx[running])
            cand_state.append(child[running])
            cand_score.append(score[running])
            cand_log_b.append(log_b[running, h])
        idx = np.flatnonzero(running)
        if len(idx) == 0 or depth == l_max:
            reached = depth
            break
        # Rank by J so far + discounted task value to go; ties by (state, action) order for determinism.
        rank_score = score[idx] + discount**depth * value[child[idx]]
        order = idx[np.lexsort((a_idx[idx], child[idx], -rank_score))]
        # (1) merge entries with the same cell and posterior: keep the first (best) of each.
        order = order[_first_of_each(child[order], log_b[order])]
        # (2) at most per_cell entries per cell, then the beam_width best.
        by_cell = np.argsort(child[order], kind="stable")  # by cell, rank order within a cell
        cells_sorted = child[order][by_cell]
        group_start = np.r_[0, np.flatnonzero(cells_sorted[1:] != cells_sorted[:-1]) + 1]
        rank_in_cell = np.arange(len(by_cell)) - np.repeat(group_start, np.diff(np.r_[group_start, len(by_cell)]))
        within = np.zeros(len(order), dtype=bool)
        within[by_cell[rank_in_cell < params.per_cell]] = True
        order = order[within][: params.beam_width]
        parents.append(k_idx[order])
        acts.append(a_idx[order])
        beam_state = child[order]
        beam_logp = logp[order]
        beam_return = ret[order]
    if not cand_score:
        raise ModelError(
            f"belief planner: no demonstration within l_max {l_max} passes p_min={params.p_min:g}; "
            "raise l_max (--lmax) or lower p_min"
        )
    scores = np.concatenate(cand_score)
    depths = np.concatenate(cand_depth)
    if auto and not chosen_depth:
        raise ModelError(f"belief planner: no complete demonstration within {l_max} actions")
    if auto:  # only the candidates within the chosen length; "best" is then the chosen one
        scores = np.where(depths <= chosen_depth, scores, -np.inf)
    if selection == "best":
        if auto:
            at = np.flatnonzero(depths == chosen_depth)
            best = int(at[np.argmax(scores[at])])
        else:
            best = int(np.lexsort((depths, -scores))[0])  # best J, then the shorter path
    else:
        logits = alpha * np.concatenate(cand_log_b)
        if auto:
            logits = np.where(depths <= chosen_depth, logits, -np.inf)
        p = np.exp(logits - logsumexp(logits))
        best = int(rng.choice(len(p), p=p / p.sum()))  # type: ignore[union-attr]
    depth = int(depths[best])
    action_path = [int(np.concatenate(cand_action)[best])]
    final_state = int(np.concatenate(cand_state)[best])
    entry = int(np.concatenate(cand_parent)[best])
    for d in range(depth - 1, 0, -1):
        action_path.append(int(acts[d - 1][entry]))
        entry = int(parents[d - 1][entry])
    actions = np.array(action_path[::-1], dtype=np.int64)
    return _demonstration(world, log_pi, log_prior, h, actions, "showing", "belief", discount,
                          objective=float(scores[best]), n_expanded=n_expanded, final_state=final_state,
                          l_max=reached)


def _demonstration(world: World, log_pi: np.ndarray, log_prior: np.ndarray, h: int, actions: np.ndarray,
                   mode: str, method: str, discount: float, *, objective: float | None = None,
                   n_expanded: int = 0, final_state: int | None = None, l_max: int = 0) -> PlannedPath:
    """Walk the actions from the start: states, the literal posterior along the path, the return."""
    states = [world.start]
    for a in actions:
        nxt = int(world.next_state[states[-1], int(a)])
        if nxt < 0:
            raise ModelError(f"internal: action {ACTIONS[int(a)]} unavailable in state {states[-1]}")
        states.append(nxt)
    states_arr = np.array(states, dtype=np.int64)
    if final_state is not None and states_arr[-1] != final_state:
        raise ModelError("internal: belief path reconstruction does not end where the search did")
    log_post = log_posterior_path(log_pi, states_arr, actions, log_prior)
    entered = states_arr[1:]
    task_return = float(np.sum(world.reward[h, entered] * discount ** np.arange(len(entered))))
    return PlannedPath(
        hypothesis=h,
        mode=mode,
        method=method,
        states=states_arr,
        actions=actions,
        log_posterior=log_post,
        task_return=task_return,
        objective=task_return if objective is None else objective,
        complete=bool(world.absorbing[states_arr[-1]]),
        n_expanded=n_expanded,
        l_max=l_max or len(actions),
    )


def _unreachable(world: World, h: int, l_max: int, shortest: int) -> str:
    """The one line for "no demonstration of hypothesis h fits in l_max actions"."""
    where = "no absorbing cell" if world.goal_reading == "all" else f"no goal of hypothesis {world.hypotheses[h]!r}"
    length = "never" if shortest < 0 else f"{shortest} actions"
    return (f"l_max {l_max}: {where} is reachable from the start within it (shortest path: {length}); "
            "raise l_max (--lmax)")


def _completion_table(world: World, log_pi_h: np.ndarray, h: int, l_max: int, reduce: str) -> np.ndarray:
    """float[l_max + 1, n_states]: over the paths of at most r actions from s that end on entering one of
    hypothesis h's own goals (World.absorbing_by_hypothesis) without entering another absorbing cell first,
    the best ("max": Viterbi) or total ("sum": completion mass) log P_doing(path | R_h); -inf if none.

    log_pi_h: float[n_states, n_actions]. Under goal reading "all" every absorbing cell is h's own.
    """
    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)
    ends = world.absorbing_by_hypothesis[h][nxt] & available  # [s, a]: enters one of h's goals
    elsewhere = world.absorbing[nxt] & ~ends  # [s, a]: ends the path at another goal
    table = np.full((l_max + 1, world.n_states), -np.inf)
    for r in range(1, l_max + 1):
        cont = np.where(ends, 0.0, np.where(elsewhere, -np.inf, table[r - 1][nxt]))
        scores = np.where(available, log_pi_h + cont, -np.inf)
        with np.errstate(invalid="ignore"):
            table[r] = np.max(scores, axis=1) if reduce == "max" else logsumexp(scores, axis=1)
        table[r, world.absorbing] = -np.inf
    return table


def doing_path(world: World, log_pi: np.ndarray, hypothesis: int, l_max: int, log_prior: np.ndarray, *,
               selection: str = "best", rng: np.random.Generator | None = None,
               discount: float | None = None) -> PlannedPath:
    """A doing demonstration without enumeration, among complete paths of at most `l_max` actions that
    end in one of R*'s own goals (the world's goal reading; under "all", any absorbing cell).

    selection "best": the most probable one under P_doing(. | R*) (Viterbi on the best-completion table,
    which is what the exact model's "best" doing trajectory is when p_min lets it in). "sample": drawn
    from P_doing(. | R*) conditioned on completing within l_max actions in an own goal (exactly the exact
    model's doing distribution over the kept set when p_min = 0), by forward sampling with the completion
    mass.
    """
    h = int(hypothesis)
    discount = world.discount if discount is None else float(discount)
    dist = world.distance_to_absorbing(h)
    if not 0 <= dist[world.start] <= l_max:
        raise ModelError(_unreachable(world, h, l_max, int(dist[world.start])))
    log_pi_h = log_pi[h]
    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)
    ends = world.absorbing_by_hypothesis[h][nxt] & available
    elsewhere = world.absorbing[nxt] & ~ends
    if selection == "best":
        table = _completion_table(world, log_pi_h, h, l_max, "max")
    elif selection == "sample":
        if rng is None:
            raise ModelError("doing_path: selection 'sample' needs an rng")
        table = _completion_table(world, log_pi_h, h, l_max, "sum")
    else:
        raise ModelError(f"selection: expected 'best' or 'sample', got {selection!r}")
    state, actions = world.start, []
    for r in range(l_max, 0, -1):
        cont = np.where(ends[state], 0.0, np.where(elsewhere[state], -np.inf, table[r - 1][nxt[state]]))
        scores = np.where(available[state], log_pi_h[state] + cont, -np.inf)
        if selection == "best":
            a = int(np.argmax(scores))
        else:
            p = np.exp(scores - logsumexp(scores))
            a = int(rng.choice(len(p), p=p / p.sum()))
        actions.append(a)
        state = int(world.next_state[state, a])
        if world.absorbing[state]:
            break
    method = "viterbi" if selection == "best" else "sampled"
    return _demonstration(world, log_pi, log_prior, h, np.array(actions, dtype=np.int64), "doing", method,
                          discount)


class BeliefPlanner:
    """Showing and doing demonstrations for one world without enumeration; the nodes' `planner: belief`.

    Built once per world and parameter set (value iteration for every hypothesis); `plan` then returns a
    PlannedPath (states, actions) for a hypothesis, like TrajectoryModel.select does for the exact
    planner. ModelParams supplies lambda (temperature), discount and prior; BeliefParams the search and its
    l_max (ModelParams.l_max, the exact planner's, is not read: pass BeliefParams(l_max=params.l_max) for it).
    """

    def __init__(self, world: World, params: ModelParams | None = None, belief: BeliefParams | None = None,
                 *, horizon_from_l_max: bool = False, q: np.ndarray | None = None) -> None:
        self.world = world
        self.params = ModelParams() if params is None else params
        if self.params.observing != "raw":
            raise ModelError(f"observing {self.params.observing!r}: the belief planner's observer is Eq. 3's raw "
                             "product of P_doing (it has no kept set to renormalise over); use the exact planner")
        belief = BeliefParams() if belief is None else belief
        if horizon_from_l_max:  # the name of older releases
            warnings.warn("BeliefPlanner(horizon_from_l_max=True) is deprecated: pass BeliefParams(l_max=...)",
                          DeprecationWarning, stacklevel=2)
            if belief.l_max is None:
                belief = dataclasses.replace(belief, l_max=int(self.params.l_max))
        self.belief = belief
        # q: float[n_hypotheses, n_states, n_actions], Q* under params.discount if the caller has it already
        self.q = value_iteration(world, discount=self.params.discount) if q is None else q
        self.log_pi = doing_log_policy(self.q, self.params.temperature)
        prior = None if self.params.prior is None else np.array(self.params.prior)
        self.log_prior = log_prior_from(prior, world.n_hypotheses)

    @property
    def l_max(self) -> int | str:
        """The showing l_max: a number of actions, or "auto" (chosen from the gain per demonstration)."""
        return "auto" if self.belief.l_max is None else int(self.belief.l_max)

    @property
    def doing_l_max(self) -> int:
        """Most actions of a doing demonstration: the showing l_max, or default_l_max when automatic
        (per hypothesis under goal reading "own": `plan` uses default_l_max(world, h))."""
        return default_l_max(self.world) if self.belief.l_max is None else int(self.belief.l_max)

    def plan(self, hypothesis: str | int, mode: str = "showing", selection: str = "best",
             rng: np.random.Generator | None = None) -> PlannedPath:
        """One demonstration for a hypothesis (name or index). selection "best": the beam search's best
        path (showing) or the most probable doing path; "sample": Eq. 5 over the beam's candidates with
        the model's alpha (showing) or a doing path drawn from P_doing (doing); needs `rng`."""
        h = self.world.hypothesis_index(hypothesis) if isinstance(hypothesis, str) else int(hypothesis)
        if not 0 <= h < self.world.n_hypotheses:
            raise ModelError(f"hypothesis index {h} out of range 0..{self.world.n_hypotheses - 1}")
        if mode == "showing":
            return belief_showing_path(self.world, self.log_pi, self.q, h, self.log_prior, self.belief,
                                       discount=self.params.discount, selection=selection, rng=rng,
                                       alpha=self.params.alpha)
        if mode == "doing":
            l_max = default_l_max(self.world, h) if self.belief.l_max is None else int(self.belief.l_max)
            return doing_path(self.world, self.log_pi, h, l_max, self.log_prior, selection=selection,
                              rng=rng, discount=self.params.discount)
        raise ModelError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
