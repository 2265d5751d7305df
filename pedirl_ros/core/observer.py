"""The literal Bayesian observer of Eq. 3, batch and one (state, action) at a time."""

from __future__ import annotations

import numpy as np

from pedirl_ros.core.errors import DemonstrationError
from pedirl_ros.core.planning import logsumexp


def batch_log_posterior(
    log_pi: np.ndarray, states: np.ndarray, actions: np.ndarray, log_prior: np.ndarray
) -> np.ndarray:
    """log P(R | j) for the trajectory given as parallel arrays of states and actions.

    log_pi: float[n_hypotheses, n_states, n_actions]; states, actions: int[n_steps]; returns
    float[n_hypotheses], normalised.
    """
    states = np.asarray(states, dtype=np.int64)
    actions = np.asarray(actions, dtype=np.int64)
    joint = log_prior + log_pi[:, states, actions].sum(axis=1)
    return joint - logsumexp(joint)


def log_posterior_path(
    log_pi: np.ndarray, states: np.ndarray, actions: np.ndarray, log_prior: np.ndarray
) -> np.ndarray:
    """log P_literal(R | first t steps) for t = 0..T (Eq. 3 on each prefix): float[T + 1, n_hypotheses],
    row 0 the prior, each row normalised.

    log_pi: float[n_hypotheses, n_states, n_actions]; states: int[>= T] (the state of each step; a path's
    final state may follow); actions: int[T]. DemonstrationError names the first step no hypothesis allows.
    """
    actions = np.asarray(actions, dtype=np.int64)
    states = np.asarray(states, dtype=np.int64)[: len(actions)]
    steps = log_pi[:, states, actions]  # [h, t]
    if not np.all(np.isfinite(steps).any(axis=0)):
        bad = int(np.flatnonzero(~np.isfinite(steps).any(axis=0))[0])
        raise DemonstrationError(f"step {bad + 1}: action {actions[bad]} is not available in state {states[bad]}")
    joint = log_prior[None, :] + np.vstack([np.zeros((1, steps.shape[0])), np.cumsum(steps.T, axis=0)])
    return joint - logsumexp(joint, axis=1, keepdims=True)


class IncrementalObserver:
    """Posterior over hypotheses updated one step at a time; equals batch_log_posterior on the prefix.

    The state is the unnormalised log joint, float[n_hypotheses]; normalising happens on read, so
    long episodes neither underflow nor drift.
    """

    def __init__(self, log_pi: np.ndarray, log_prior: np.ndarray) -> None:
        self.log_pi = log_pi
        self.log_prior = np.asarray(log_prior, dtype=float)
        self.reset()

    def reset(self) -> None:
        """Forget the episode: back to the prior."""
        self._log_joint = self.log_prior.copy()
        self.n_steps = 0

    def update(self, state: int, action: int) -> np.ndarray:
        """Add the step (state, action) and return the new log posterior, float[n_hypotheses]."""
        if not np.isfinite(self.log_pi[:, state, action]).any():
            raise DemonstrationError(f"action {action} is not available in state {state}")
        self._log_joint = self._log_joint + self.log_pi[:, state, action]
        self.n_steps += 1
        return self.log_posterior

    @property
    def log_posterior(self) -> np.ndarray:
        return self._log_joint - logsumexp(self._log_joint)

    @property
    def posterior(self) -> np.ndarray:
        """P(R | steps so far), float[n_hypotheses], sums to 1."""
        return np.exp(self.log_posterior)
