"""Who sees what: condition assignment and counterbalanced, randomized trial orders.

A new participant joins the condition with the fewest participants so far (ties broken at random). Within
a condition, trial orders are the rows of a Williams Latin square over the condition's demonstrations
(each demonstration appears in each position equally often, and follows every other one equally often),
with the demonstrations assigned to the square's symbols at random once per study and the rows dealt in a
random order in each cycle of participants; a participant who sees k < n trials sees the first k of their
row. Every draw comes from a Generator seeded by (study seed, participant number), so a study's design is
reproducible from its seed and the order in which participants arrived.
"""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from pedirl_ros.study.studyfile import Condition, Study


def williams_square(n: int) -> list[list[int]]:
    """Rows of a Williams design over symbols 0..n-1: n rows for even n, 2n (the square and its mirror) for odd.

    Each symbol appears once per row and once per column (per half for odd n); each ordered pair of
    distinct symbols is adjacent equally often over all rows.
    """
    if n < 1:
        raise ValueError(f"n: expected >= 1, got {n}")
    first = [0]
    lo, hi = 1, n - 1
    for i in range(1, n):
        if i % 2:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
    rows = [[(v + r) % n for v in first] for r in range(n)]
    if n % 2:
        rows += [row[::-1] for row in rows]
    return rows


@dataclass(frozen=True)
class Assignment:
    """A participant's condition and trial ids in the order they are shown."""

    condition: str
    trials: tuple[str, ...]


def _key(text: str) -> int:
    return zlib.crc32(text.encode())


def assign(study: Study, number: int, counts: Mapping[str, int]) -> Assignment:
    """The assignment of participant `number` (0-based arrival order) given participants per condition so far."""
    rng = np.random.default_rng([study.seed, number])
    fewest = min(counts.get(c.name, 0) for c in study.conditions)
    candidates = [c for c in study.conditions if counts.get(c.name, 0) == fewest]
    condition = candidates[int(rng.integers(len(candidates)))]
    return Assignment(condition.name, trial_order(study, condition, counts.get(condition.name, 0)))


def trial_order(study: Study, condition: Condition, index: int) -> tuple[str, ...]:
    """The trials of the `index`-th participant (0-based) of a condition, in order (see the module docstring)."""
    pool: Sequence[str] = condition.trials
    rows = williams_square(len(pool))
    base = [study.seed, _key(condition.name)]
    symbols = np.random.default_rng(base).permutation(len(pool))
    cycle, within = divmod(index, len(rows))
    row = rows[int(np.random.default_rng([*base, cycle]).permutation(len(rows))[within])]
    return tuple(pool[int(symbols[v])] for v in row[: condition.trials_per_participant])
