"""The one resource budget: every size limit the package enforces on its inputs and its own work.

Bad or hostile input (a huge grid, a YAML alias bomb, a zstd chunk bomb, an l_max the world cannot serve)
is refused with one line naming the limit, before the work that would exhaust memory or time starts.
Every limit is in `LIMITS` (a `Limits`); docs/reliability.md lists them with their reasons. Where a user
may legitimately need more (a bigger trajectory set), a flag or a node parameter raises that limit.

The trajectory set of Algorithm 1 line 6 can grow as 4^l_max, so its size and memory are bounded *before*
enumerating by `estimate_trajectory_set` (a pass over states, not over trajectories; see there).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pedirl_ros.core.errors import ModelError, WorldError

if TYPE_CHECKING:
    import numpy as np

MIB = 1 << 20


@dataclass(frozen=True)
class Limits:
    """The limits table. Sizes in bytes unless named otherwise."""

    l_max: int = 40
    """Largest l_max any command or node accepts (the trajectory budget usually refuses far earlier)."""
    grid_cells: int = 1_000_000
    """Cells of a world's grid (width x height, blocked cells included), e.g. 1000 x 1000."""
    world_file_bytes: int = 16 * MIB
    """A world YAML file."""
    demonstrations_file_bytes: int = 256 * MIB
    """A demonstrations file (JSON lines or CSV)."""
    map_image_bytes: int = 64 * MIB
    """A map image (PGM/PNG) of a map world."""
    map_image_pixels: int = 64_000_000
    """Pixels of a map image (8000 x 8000, 400 m square at 0.05 m), checked from its header."""
    nesting_depth: int = 64
    """Nested lists/mappings in any JSON or YAML the package reads (files, topics, recorded messages)."""
    yaml_expanded_nodes: int = 200_000
    """YAML nodes after expanding every alias: an alias bomb is refused before it is built."""
    number_digits: int = 100
    """Digits of an integer literal in a user's file (a 5,000-digit integer is refused, not parsed)."""
    chunk_bytes: int = 64 * MIB
    """Decompressed size of one recording chunk (ours are ~1 MiB); the file's own claim is not trusted."""
    record_bytes: int = 64 * MIB
    """One record inside a recording (a message, a schema, a channel)."""
    message_bytes: int = 1 * MIB
    """A JSON message (std_msgs/String) a node accepts on its topics."""
    episode_steps: int = 100_000
    """Steps of one demonstration (the belief planner's largest l_max); an episode event announcing more
    is refused."""
    hypotheses: int = 10_000
    """Hypotheses of a world, or named on a `hypotheses` topic."""
    trajectory_bytes: int = 512 * MIB
    """Estimated memory of one model (trajectory set and the distributions over it); raise it with
    `--max-model-mb` or the nodes' `max_model_mb` parameter."""
    quote_chars: int = 60
    """Characters of a bad value quoted in an error message."""


LIMITS = Limits()


def quote(value: object, limit: int | None = None) -> str:
    """A short prefix of repr(value) for an error message: at most LIMITS.quote_chars characters, then
    "..." (and the length of a long string). Never builds the repr of a huge or deeply nested value."""
    limit = LIMITS.quote_chars if limit is None else limit
    total = len(value) if isinstance(value, (str, bytes, bytearray)) else None
    text = _prefix_repr(value, limit + 1)
    if len(text) <= limit:
        return text
    more = f" ({total:,} characters)" if total is not None else ""
    return text[:limit] + "..." + more


def cut(text: str, limit: int | None = None) -> str:
    """Text (e.g. an exception's message) cut to LIMITS.quote_chars characters, "..." when longer."""
    limit = LIMITS.quote_chars if limit is None else limit
    return text if len(text) <= limit else text[:limit] + "..."


def _prefix_repr(value: object, limit: int) -> str:
    """The first `limit` characters (or a little more) of repr(value), built iteratively."""
    out: list[str] = []
    size = 0
    stack: list[object] = [value]
    while stack and size < limit:
        item = stack.pop()
        if isinstance(item, _Raw):
            piece = item.text
        elif isinstance(item, (list, tuple, dict)):
            opening, closing = {list: "[]", tuple: "()", dict: "{}"}.get(type(item), "[]")
            piece = opening
            stack.append(_Raw(closing))
            parts: list[object] = []
            entries = item.items() if isinstance(item, dict) else ((None, v) for v in item)
            for i, (k, v) in enumerate(entries):
                if i:
                    parts.append(_Raw(", "))
                if isinstance(item, dict):
                    parts.extend([k, _Raw(": ")])
                parts.append(v)
                if len(parts) > limit:
                    break
            stack.extend(reversed(parts))
        elif isinstance(item, (str, bytes, bytearray)):
            piece = repr(item[:limit])
        else:
            try:
                piece = repr(item)[:limit]
            except ValueError:  # an int beyond sys.get_int_max_str_digits()
                piece = f"<{type(item).__name__}>"
        out.append(piece)
        size += len(piece)
    return "".join(out)


class _Raw:
    """Literal text in _prefix_repr's stack (brackets and separators)."""

    __slots__ = ("text",)

    def __init__(self, text: str) -> None:
        self.text = text


# --------------------------------------------------------------------------- the trajectory set


@dataclass(frozen=True)
class TrajectoryEstimate:
    """Upper bounds on one enumeration (Algorithm 1 line 6) and the model built over it.

    nodes: prefix-tree nodes; trajectories: kept trajectories (leaves); frontier: largest frontier;
    bytes: memory of the set plus the model's distributions over it (log P_doing, P_observing, P_showing
    and the temporaries that compute them); by_depth: per depth 0..l_max, (prefixes, trajectories that
    end there); cutoff: trajectories cut off at l_max (0 unless they are kept).
    """

    nodes: float
    trajectories: float
    frontier: float
    bytes: float
    by_depth: tuple[tuple[float, float], ...] = ()
    cutoff: float = 0.0

    def describe(self) -> str:
        return (f"up to {_count(self.trajectories)} trajectories in {_count(self.nodes)} prefixes, "
                f"about {_mib(self.bytes)}")


NODE_BYTES = 11 * 2
"""Per prefix node: parent int32 + action int8 + state int32 + depth int16, twice (each column grows
geometrically: while it is copied into a larger array, both exist)."""


def trajectory_bytes(nodes: float, trajectories: float, frontier: float, n_hypotheses: int) -> float:
    """Bytes of a set of this size and of the model over it (see TrajectoryEstimate)."""
    # leaf, complete; log_p_doing, showing, and observing and the doing set when they are asked for (the
    # fused blockwise passes of core/showing.py need no full-size temporaries)
    per_trajectory = 8 + 1 + 8 * n_hypotheses * 4
    per_frontier = 2 * (8 * n_hypotheses + 16)  # node, state, log p rows of two levels (core/trajectories.py)
    return NODE_BYTES * nodes + per_trajectory * trajectories + per_frontier * frontier


def estimate_trajectory_set(
    next_state: np.ndarray,
    absorbing: np.ndarray,
    start: int,
    log_pi: np.ndarray,
    completion: np.ndarray,
    *,
    l_max: int,
    p_min: float,
    include_cutoff: bool = False,
) -> TrajectoryEstimate:
    """Upper bounds on the size and memory of the kept set, from a pass over (depth, state) only.

    next_state: int[n_states, n_actions] (-1 unavailable); absorbing: bool[n_states]; log_pi:
    float[n_hypotheses, n_states, n_actions]; completion: float[n_hypotheses, l_max + 1, n_states], the
    best log probability of finishing from each state within r more actions (trajectories.best_completion,
    0 at absorbing states).

    A prefix of d actions ending in s is kept only when, for some hypothesis h, its probability p_h times
    the best completion c_h(s) exceeds p_min. So the prefixes kept at (d, s) number at most
    min(W_d(s), sum_h M_d,h(s) c_h(s) / p_min), where W_d(s) counts the walks that reach s in d actions
    and M_d,h(s) is their total probability under h (both only over walks that could still finish in
    time, never through an absorbing cell). Cost: O(l_max n_hypotheses n_states n_actions).
    """
    import numpy as np  # here, not at the top: argument parsers read this module and must not load numpy
    n_hyp, n_states, _ = log_pi.shape
    available = next_state >= 0
    nxt = np.where(available, next_state, 0)
    pi = np.exp(log_pi)  # [h, s, a]
    walks = np.zeros(n_states)
    mass = np.zeros((n_hyp, n_states))
    walks[start] = 1.0
    mass[:, start] = 1.0
    nodes = 1.0
    leaves = 0.0
    frontier_max = 1.0
    by_depth = [(1.0, 0.0)]
    total = done = 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        for depth in range(1, l_max + 1):
            remaining = l_max - depth
            running = ~absorbing
            new_walks = np.zeros(n_states)
            new_mass = np.zeros((n_hyp, n_states))
            for a in range(next_state.shape[1]):
                ok = available[:, a] & running
                np.add.at(new_walks, nxt[ok, a], walks[ok])
                np.add.at(new_mass.T, nxt[ok, a], (mass[:, ok] * pi[:, ok, a]).T)
            feasible = np.max(completion[:, remaining], axis=0) > -np.inf  # [s]
            new_walks[~feasible] = 0.0
            new_mass[:, ~feasible] = 0.0
            if p_min > 0:
                by_mass = np.sum(new_mass * np.exp(completion[:, remaining]), axis=0) / p_min
                kept = np.minimum(new_walks, np.floor(by_mass) + (by_mass > 0))
            else:
                kept = new_walks
            kept = np.nan_to_num(kept, nan=np.inf)
            walks = kept  # a kept prefix has at most one child per action
            mass = new_mass
            total = float(np.sum(kept))
            nodes += total
            done = float(np.sum(kept[absorbing]))
            leaves += done
            by_depth.append((total, done))
            frontier_max = max(frontier_max, total - done)
            if total == 0:
                break
            if not np.isfinite(nodes):
                break
    cutoff = 0.0
    if include_cutoff:
        cutoff = max(0.0, total - done) if l_max >= 1 else 0.0
        leaves += cutoff
    by_depth += [(0.0, 0.0)] * (l_max + 1 - len(by_depth))
    size = trajectory_bytes(nodes, leaves, frontier_max, n_hyp)
    return TrajectoryEstimate(nodes=nodes, trajectories=leaves, frontier=frontier_max, bytes=size,
                              by_depth=tuple(by_depth), cutoff=cutoff)


def check_trajectory_budget(estimate: TrajectoryEstimate, max_bytes: float | None, *, l_max: int,
                            p_min: float, reached: int | None = None) -> None:
    """ModelError with the estimate and the limit when the set would need more than max_bytes.

    reached: the prefixes enumerated when an enumeration stopped at the budget (the estimate is a bound).
    """
    limit = LIMITS.trajectory_bytes if max_bytes is None else max_bytes
    if reached is not None or estimate.bytes > limit:
        what = (f"would hold {estimate.describe()}" if reached is None else
                f"reached the budget after {reached:,} prefixes (bound: {estimate.describe()})")
        raise ModelError(
            f"l_max={l_max}, p_min={p_min:g}: the trajectory set {what}, "
            f"over the budget of {_mib(limit)}; lower l_max, raise p_min, or raise the budget "
            "(--max-model-mb, node parameter max_model_mb)"
        )


def _count(x: float) -> str:
    if not math.isfinite(x) or x >= 1e15:
        return f"{x:.3g}"
    return f"{int(x):,}"


def _mib(x: float) -> str:
    if not math.isfinite(x) or x >= 1e15 * MIB:
        return f"{x / MIB:.3g} MiB"
    return f"{x / MIB:,.0f} MiB" if x >= MIB else f"{x / MIB:.2f} MiB"


def check_grid_cells(width: int, height: int, source: str = "") -> None:
    """WorldError unless width x height <= LIMITS.grid_cells."""
    if width * height > LIMITS.grid_cells:
        where = f"{source}: " if source else ""
        raise WorldError(f"{where}grid of {width} x {height} = {width * height:,} cells, over the limit of "
                         f"{LIMITS.grid_cells:,} cells")


def check_l_max(l_max: int, what: str = "l_max") -> None:
    """ModelError unless 1 <= l_max <= LIMITS.l_max."""
    if isinstance(l_max, bool) or not isinstance(l_max, numbers.Integral) or l_max < 1:
        raise ModelError(f"{what}: expected an integer >= 1, got {quote(l_max)}")
    if l_max > LIMITS.l_max:
        raise ModelError(f"{what}: {l_max} is beyond what enumeration can finish; use at most {LIMITS.l_max}")
