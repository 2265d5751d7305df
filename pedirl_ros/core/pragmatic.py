"""The pragmatic observer: it knows it is being shown, so it inverts the *showing* teacher (Eq. 5).

Literal observer (Eq. 3): P(R | j) proportional to P_doing(j | R) P(R).
Pragmatic observer (one more level of the recursion of Shafto, Goodman & Griffiths 2014, ref [14]):

    P_pragmatic(R | j) = P_showing(j | R) P(R) / sum_R' P_showing(j | R') P(R').

Online, after a prefix u of a demonstration, the observer does not know how the teacher will go on,
so it sums over every kept trajectory that extends u:

    P_pragmatic(R | u) proportional to P(R) * sum_{j in kept set, j extends u} P_showing(j | R).

The kept set is a prefix tree (core.trajectories.TrajectorySet): the sum is the showing mass below the
tree node of u. `prefix_log_mass` accumulates it for every node at once, leaves to root, one depth at a
time (a segmented log-sum-exp per depth, in log space), and `PragmaticObserver` then walks down the
tree with the observed actions. On a complete trajectory the node is a leaf, whose mass is that one
trajectory's showing probability, so online equals batch exactly.

Off-tree fallback. A prefix that leaves the kept set (an action no kept trajectory takes there, a step
past an absorbing cell, or a state that does not match the tree) has showing probability 0 under every
hypothesis, so the pragmatic posterior is 0/0: undefined. The observer then falls back to the literal
observer (Eq. 3) on the whole prefix, as if concluding "this demonstrator is not showing, it is doing",
and stays there until reset(). The switch is flagged: `on_tree` turns False and `off_tree_step` records
the 1-based step that left the tree, so callers can report it instead of silently mixing models.
"""

from __future__ import annotations

import numpy as np

from pedirl_ros.core.errors import ModelError
from pedirl_ros.core.model import TrajectoryModel
from pedirl_ros.core.observer import IncrementalObserver
from pedirl_ros.core.params import OBSERVER_MODELS as OBSERVER_MODELS  # defined there, numpy-free
from pedirl_ros.core.planning import logsumexp
from pedirl_ros.core.showing import log_observing
from pedirl_ros.core.trajectories import TrajectorySet
from pedirl_ros.core.world import ACTIONS


def pragmatic_log_posterior(log_p_showing: np.ndarray, log_prior: np.ndarray) -> np.ndarray:
    """Batch form: log P_pragmatic(R | j) for every kept trajectory, float[n_hypotheses, n_trajectories].

    log_p_showing: float[n_hypotheses, n_trajectories] (Eq. 5); log_prior: float[n_hypotheses].
    It is Eq. 3 with P_showing in place of P_doing.
    """
    return log_observing(log_p_showing, log_prior)


def _segment_logsumexp(values: np.ndarray, segment: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Log-sum-exp of the columns of values[h, k] grouped by segment[k].

    Returns (unique segment ids int[n_unique], float[n_hypotheses, n_unique]).
    """
    order = np.argsort(segment, kind="stable")
    seg = segment[order]
    vals = values[:, order]
    starts = np.flatnonzero(np.r_[True, seg[1:] != seg[:-1]])
    top = np.maximum.reduceat(vals, starts, axis=1)
    safe_top = np.where(np.isfinite(top), top, 0.0)
    counts = np.diff(np.r_[starts, len(seg)])
    with np.errstate(divide="ignore"):
        out = np.log(np.add.reduceat(np.exp(vals - np.repeat(safe_top, counts, axis=1)), starts, axis=1))
    return seg[starts], out + safe_top


def prefix_log_mass(trajectories: TrajectorySet, log_p_showing: np.ndarray) -> np.ndarray:
    """log of the total showing mass of the kept trajectories below each prefix-tree node.

    Returns float[n_hypotheses, n_nodes]: entry [h, n] = log sum_{j: j extends node n} P_showing(j | R_h);
    at the root it is log 1 = 0 per hypothesis (each showing row sums to 1), at a leaf it is that
    trajectory's log P_showing. Cost O(n_nodes * n_hypotheses), vectorised per depth.
    """
    ts = trajectories
    n_nodes = len(ts.node_parent)
    mass = np.full((log_p_showing.shape[0], n_nodes), -np.inf)
    mass[:, ts.leaf] = log_p_showing
    depth = ts.node_depth.astype(np.int64)
    by_depth = np.argsort(depth, kind="stable")
    bounds = np.searchsorted(depth[by_depth], np.arange(int(depth.max()) + 2))
    for d in range(int(depth.max()), 0, -1):
        nodes = by_depth[bounds[d] : bounds[d + 1]]
        if len(nodes) == 0:
            continue
        parents, seg = _segment_logsumexp(mass[:, nodes], ts.node_parent[nodes].astype(np.int64))
        mass[:, parents] = np.logaddexp(mass[:, parents], seg)
    return mass


def child_table(trajectories: TrajectorySet, n_actions: int = len(ACTIONS)) -> np.ndarray:
    """int64[n_nodes, n_actions]: the child node reached by each action, -1 where the tree has none."""
    ts = trajectories
    table = np.full((len(ts.node_parent), n_actions), -1, dtype=np.int64)
    nodes = np.flatnonzero(ts.node_parent >= 0)
    table[ts.node_parent[nodes], ts.node_action[nodes]] = nodes
    return table


class PragmaticObserver:
    """Pragmatic posterior updated one (state, action) at a time; same interface as IncrementalObserver.

    Built from a TrajectoryModel (the kept set and P_showing of Algorithm 1). While the prefix stays in
    the kept set the posterior is P(R) * showing mass below the prefix, normalised; it equals
    `pragmatic_log_posterior` on complete kept trajectories. Off the tree it falls back to the literal
    observer (module docstring), flagged by `on_tree` / `off_tree_step`.
    """

    def __init__(self, model: TrajectoryModel, log_prior: np.ndarray | None = None) -> None:
        self.model = model
        self.log_prior = model.log_prior if log_prior is None else np.asarray(log_prior, dtype=float)
        if self.log_prior.shape != (model.world.n_hypotheses,):
            raise ModelError(f"log_prior: expected shape ({model.world.n_hypotheses},), got {self.log_prior.shape}")
        ts = model.trajectories
        self._mass = prefix_log_mass(ts, model.log_p_showing)
        self._children = child_table(ts, model.world.n_actions)
        self._node_state = ts.node_state
        self._literal = IncrementalObserver(model.log_pi, self.log_prior)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: back to the root of the tree (the prior)."""
        self._node = 0
        self._literal.reset()
        self.n_steps = 0
        self.off_tree_step: int | None = None

    @property
    def on_tree(self) -> bool:
        """True while the prefix is a prefix of some kept trajectory (the pragmatic posterior is defined)."""
        return self.off_tree_step is None

    @property
    def node(self) -> int:
        """The prefix-tree node of the prefix so far, -1 once off the tree."""
        return self._node

    def update(self, state: int, action: int) -> np.ndarray:
        """Add the step (state, action) and return the new log posterior, float[n_hypotheses]."""
        self._literal.update(state, action)  # validates the action (DemonstrationError)
        self.n_steps += 1
        if self.on_tree:
            node = self._node
            child = -1
            if int(self._node_state[node]) == int(state) and 0 <= action < self._children.shape[1]:
                child = int(self._children[node, action])
            if child < 0:
                self._node = -1
                self.off_tree_step = self.n_steps
            else:
                self._node = child
        return self.log_posterior

    @property
    def log_posterior(self) -> np.ndarray:
        if not self.on_tree:
            return self._literal.log_posterior
        joint = self.log_prior + self._mass[:, self._node]
        return joint - logsumexp(joint)

    @property
    def posterior(self) -> np.ndarray:
        """P_pragmatic(R | steps so far), float[n_hypotheses], sums to 1."""
        return np.exp(self.log_posterior)

    def node_log_posterior(self, nodes: np.ndarray) -> np.ndarray:
        """Pragmatic log posterior at many tree nodes at once: float[n_nodes_given, n_hypotheses]."""
        joint = self.log_prior[None, :] + self._mass[:, np.asarray(nodes, dtype=np.int64)].T
        return joint - logsumexp(joint, axis=1, keepdims=True)


def pragmatic_posterior_path(observer: PragmaticObserver, j: int) -> np.ndarray:
    """P_pragmatic(R | first t steps of kept trajectory j) for t = 0..T: float[T + 1, n_hypotheses]."""
    nodes = observer.model.trajectories.path_nodes(int(j))
    return np.exp(observer.node_log_posterior(nodes))
