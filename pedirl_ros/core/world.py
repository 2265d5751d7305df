"""Gridworld MDPs from YAML: the sole owner of the state and action order.

Conventions (also in docs/model.md and in every shipped world file):
- cells are (x, y) with (0, 0) the lower-left cell; the grid's rows are written top row first;
- actions are ``^ v < >`` (indices 0..3); a move off the grid or into a wall is unavailable;
- reward is received on *entering* a cell; entering an absorbing cell ends the episode;
- states are the non-wall cells, indexed in row-major order from the bottom row up.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.limits import check_grid_cells, quote
from pedirl_ros.core.params import GOAL_READINGS as GOAL_READINGS  # defined there, numpy-free
from pedirl_ros.core.safeload import load_yaml
from pedirl_ros.core.textfile import read_text

ACTIONS = "^v<>"
"""Action symbols, index order of every action axis."""



def action_string(actions) -> str:
    """Action indices (int[T], into ACTIONS) as one string, e.g. ``">>^>>>v"``."""
    return "".join(ACTIONS[int(a)] for a in actions)


ACTION_DELTAS = np.array([[0, 1], [0, -1], [-1, 0], [1, 0]], dtype=np.int64)
"""Cell displacement (dx, dy) of each action, shape [n_actions, 2]."""

DEFAULT_DISCOUNT = 0.99

GRID_FIELDS = ("grid", "legend", "start", "walls", "absorbing")
"""Fields only a symbol-grid world has."""
MAP_FIELDS = ("map", "cell_size", "features", "regions", "start_m", "block_fraction")
"""Fields only a map world has (core/map_world.py): the grid comes from a nav2 map or a live OccupancyGrid."""
WORLD_FIELDS = ("name", "description", *GRID_FIELDS, *MAP_FIELDS, "rewards", "hypotheses", "discount",
                "goal_reading")
"""Top-level fields of a world file; any other is refused (a misspelt optional field would be lost)."""


@dataclass(frozen=True)
class GridFrame:
    """Where the grid lies in the map frame: cell (x, y) has its centre at
    (origin_x, origin_y) + R(yaw) @ ((x + 0.5) cell_size, (y + 0.5) cell_size), R the rotation by yaw."""

    cell_size: float = 1.0
    origin_x: float = 0.0
    origin_y: float = 0.0
    yaw: float = 0.0

    def cell_center(self, cell: tuple[int, int]) -> tuple[float, float]:
        """(x, y) in metres, map frame, of a cell's centre."""
        u, v = (cell[0] + 0.5) * self.cell_size, (cell[1] + 0.5) * self.cell_size
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return float(self.origin_x + c * u - s * v), float(self.origin_y + s * u + c * v)

    def to_grid(self, points: np.ndarray) -> np.ndarray:
        """Map-frame metres float[..., 2] -> grid coordinates in cells float[..., 2] (cell (x, y) spans
        [x, x + 1) x [y, y + 1))."""
        d = np.asarray(points, dtype=np.float64) - (self.origin_x, self.origin_y)
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        u = c * d[..., 0] + s * d[..., 1]
        v = -s * d[..., 0] + c * d[..., 1]
        return np.stack([u, v], axis=-1) / self.cell_size

    def point_to_grid(self, x: float, y: float) -> tuple[float, float]:
        """One map-frame point (metres) -> grid coordinates in cells (scalar `to_grid`)."""
        dx, dy = x - self.origin_x, y - self.origin_y
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return (c * dx + s * dy) / self.cell_size, (-s * dx + c * dy) / self.cell_size

    def grid_to_point(self, u: float, v: float) -> tuple[float, float]:
        """Grid coordinates in cells -> one map-frame point (metres)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        gx, gy = u * self.cell_size, v * self.cell_size
        return self.origin_x + c * gx - s * gy, self.origin_y + s * gx + c * gy

    def heading(self, du: float, dv: float) -> float:
        """Yaw in the map frame of a direction (du, dv) of the grid."""
        return math.atan2(dv, du) + self.yaw


@dataclass(frozen=True, eq=False)
class World:
    """A deterministic gridworld with one reward function per hypothesis.

    Array fields (read-only):
        state_cells: int[n_states, 2], the (x, y) of each state.
        state_feature: int[n_states], index into `features` of each state.
        next_state: int[n_states, n_actions], successor state or -1 where unavailable.
        absorbing: bool[n_states], entering ends the episode (a trajectory ends there).
        absorbing_by_hypothesis: bool[n_hypotheses, n_states], cells that end the episode for the doer of
            each hypothesis (GOAL_READINGS): equal to `absorbing` in every row under "all".
        reward: float[n_hypotheses, n_states], reward for entering each state.
        feature_reward: float[n_hypotheses, n_features], the same reward per feature.
    """

    name: str
    source: str
    width: int
    height: int
    features: tuple[str, ...]
    feature_colors: tuple[str, ...]
    state_cells: np.ndarray
    state_feature: np.ndarray
    next_state: np.ndarray
    absorbing: np.ndarray
    start: int
    hypotheses: tuple[str, ...]
    feature_reward: np.ndarray
    discount: float
    labels: dict[tuple[int, int], str] = field(default_factory=dict)
    description: str = ""
    frame: GridFrame | None = None
    """Placement in the map frame for a map world (None: a symbol grid, cells of 1 unit from (0, 0))."""
    goal_reading: str = "all"

    def __post_init__(self) -> None:
        for name in ("state_cells", "state_feature", "next_state", "absorbing", "feature_reward"):
            getattr(self, name).setflags(write=False)
        index = {tuple(int(v) for v in cell): s for s, cell in enumerate(self.state_cells)}
        object.__setattr__(self, "_cell_index", index)
        reward = self.feature_reward[:, self.state_feature]
        reward.setflags(write=False)
        object.__setattr__(self, "reward", reward)
        own = own_goals(self.absorbing, reward) if self.goal_reading == "own" else np.broadcast_to(
            self.absorbing, reward.shape).copy()
        own.setflags(write=False)
        object.__setattr__(self, "absorbing_by_hypothesis", own)

    reward: np.ndarray = field(init=False, repr=False)
    absorbing_by_hypothesis: np.ndarray = field(init=False, repr=False)

    @property
    def n_states(self) -> int:
        return len(self.state_cells)

    @property
    def n_actions(self) -> int:
        return len(ACTIONS)

    @property
    def n_hypotheses(self) -> int:
        return len(self.hypotheses)

    def cell(self, state: int) -> tuple[int, int]:
        """(x, y) of a state index."""
        x, y = self.state_cells[state]
        return int(x), int(y)

    def state(self, cell: tuple[int, int]) -> int:
        """State index of a cell; WorldError if it is a wall or off the grid."""
        key = (int(cell[0]), int(cell[1]))
        try:
            return self._cell_index[key]  # type: ignore[attr-defined]
        except KeyError:
            grid = f"{self.width}x{self.height}"
            raise WorldError(f"{self.name}: cell {key} is not a free cell of the {grid} grid") from None

    def has_cell(self, cell: tuple[int, int]) -> bool:
        return (int(cell[0]), int(cell[1])) in self._cell_index  # type: ignore[attr-defined]

    def hypothesis_index(self, name: str) -> int:
        """Index of a hypothesis by name; the error lists the valid names."""
        try:
            return self.hypotheses.index(name)
        except ValueError:
            valid = ", ".join(self.hypotheses)
            raise WorldError(f"unknown hypothesis {quote(name)} for world {quote(self.name)}; valid: {valid}") from None

    def action_between(self, state: int, next_state: int) -> int | None:
        """The action that moves `state` to `next_state`, or None when they are not adjacent."""
        moves = self.__dict__.get("_moves")
        if moves is None:  # (state, next state) -> the first action between them, built once per world
            moves = {}
            for st, row in enumerate(self.next_state.tolist()):
                for a, ns in enumerate(row):
                    moves.setdefault((st, ns), a)
            object.__setattr__(self, "_moves", moves)
        hit = moves.get((int(state), int(next_state)))
        if hit is not None:
            return hit
        hits = np.flatnonzero(self.next_state[state] == next_state)
        return int(hits[0]) if len(hits) else None

    def feature_of_cell(self, cell: tuple[int, int]) -> str:
        return self.features[self.state_feature[self.state(cell)]]

    def distance_to_absorbing(self, hypothesis: int | None = None) -> np.ndarray:
        """Fewest actions from each state to entering an absorbing cell: int[n_states], -1 if never.

        With `hypothesis`: to entering one of that hypothesis's own goals (`absorbing_by_hypothesis`, the goal
        reading) without entering another absorbing cell first (that would end the trajectory elsewhere).
        Computed once per world and hypothesis (a breadth-first search in Python; analyze asks for it per
        episode) and returned as a copy.
        """
        cache = self.__dict__.get("_distance_cache")
        if cache is None:
            cache = {}
            object.__setattr__(self, "_distance_cache", cache)
        key = None if hypothesis is None else int(hypothesis)
        if key not in cache:
            cache[key] = self._distance_to_absorbing_bfs(key)
        return cache[key].copy()

    def distance_from(self, state: int) -> int:
        """`distance_to_absorbing()[state]` without the copy (-1 if never)."""
        cache = self.__dict__.get("_distance_cache")
        if cache is None or None not in cache:
            return int(self.distance_to_absorbing()[state])
        return int(cache[None][state])

    def _distance_to_absorbing_bfs(self, hypothesis: int | None) -> np.ndarray:
        dist = np.full(self.n_states, -1, dtype=np.int64)
        queue: deque[int] = deque()
        targets = self.absorbing if hypothesis is None else self.absorbing_by_hypothesis[int(hypothesis)]
        for s in np.flatnonzero(targets):
            dist[s] = 0
            queue.append(int(s))
        predecessors: list[list[int]] = [[] for _ in range(self.n_states)]
        for s in range(self.n_states):
            if self.absorbing[s]:
                continue
            for ns in self.next_state[s]:
                if ns >= 0:
                    predecessors[int(ns)].append(s)
        while queue:
            s = queue.popleft()
            for p in predecessors[s]:
                if dist[p] < 0:
                    dist[p] = dist[s] + 1
                    queue.append(p)
        return dist


def with_goal_reading(world: World, reading: str) -> World:
    """The same world under another goal reading (GOAL_READINGS); WorldError names the bad value."""
    if reading not in GOAL_READINGS:
        raise WorldError(f"goal reading: expected one of {', '.join(GOAL_READINGS)}, got {reading!r}")
    other = dataclasses.replace(world, goal_reading=reading)
    check_goal_reading(other)
    return other


def own_goals(absorbing: np.ndarray, reward: np.ndarray) -> np.ndarray:
    """The "own" goal reading: bool[n_hypotheses, n_states], absorbing cells each hypothesis rewards most.

    absorbing: bool[n_states]; reward: float[n_hypotheses, n_states]. An absorbing cell whose reward is the
    same under every hypothesis (exp2's goal, a shared pit) is every hypothesis's own.
    """
    best = reward.max(axis=0, keepdims=True)
    return absorbing[None, :] & (reward >= best)


# --------------------------------------------------------------------------- loading


def shipped_world_dirs() -> list[Path]:
    """Folders searched for shipped worlds: the installed share dir first, then the source checkout."""
    dirs = []
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        dirs.append(Path(prefix) / "share" / "pedirl_ros" / "config" / "worlds")
    dirs.append(Path(__file__).resolve().parents[2] / "config" / "worlds")
    return dirs


def shipped_worlds() -> list[str]:
    """Names of the worlds that ship with the package."""
    names: set[str] = set()
    for folder in shipped_world_dirs():
        if folder.is_dir():
            names.update(p.stem for p in folder.glob("*.yaml"))
    return sorted(names)


def resolve_world_path(world: str | os.PathLike) -> Path:
    """A shipped world's name or a path to a YAML file -> the file's path."""
    text = os.fspath(world)
    candidate = Path(text)
    if candidate.suffix in (".yaml", ".yml") or os.sep in text or candidate.is_file():
        if candidate.is_dir():
            raise WorldError(f"{text}: is a directory, expected a world YAML file")
        if not candidate.exists():
            raise WorldError(f"{text}: no such world file")
        return candidate  # a FIFO or a device is refused by read_text, with what it is
    for folder in shipped_world_dirs():
        path = folder / f"{text}.yaml"
        if path.is_file():
            return path
    raise WorldError(f"unknown world {quote(text)}; shipped worlds: {', '.join(shipped_worlds()) or 'none found'}")


def load_world(world: str | os.PathLike) -> World:
    """Load a world by shipped name (``exp2``) or path; WorldError names the file and field on bad input."""
    path = resolve_world_path(world)
    data = _parse(path, read_text(path, WorldError, "YAML"))
    if data is None:
        raise WorldError(f"{path}: empty world file")
    return world_from_dict(data, source=str(path), default_name=path.stem, base_dir=path.parent)


def read_world_file(world: str | os.PathLike) -> tuple[dict, Path]:
    """A world file's parsed mapping and its path (for building it later, e.g. over a live map)."""
    path = resolve_world_path(world)
    data = _parse(path, read_text(path, WorldError, "YAML"))
    if not isinstance(data, dict):
        raise WorldError(f"{path}: expected a YAML mapping at the top level, got {type(data).__name__}")
    return data, path


def _parse(path: Path, text: str) -> Any:
    """A world file's data: a shipped world's stored parse when its text is unchanged (no PyYAML import,
    core/parsed_worlds.py), else the YAML parsed."""
    from pedirl_ros.core.parsed_worlds import parsed_copy

    data = parsed_copy(path, text, shipped_world_dirs())
    return safe_yaml(text, str(path)) if data is None else data


def safe_yaml(text: str, source: str) -> Any:
    """YAML text -> data (core/safeload.py: safe loader, duplicate keys, nesting and alias limits);
    WorldError naming `source`."""
    return load_yaml(text, source, WorldError)


def _field(data: dict, key: str, source: str, kind: type | tuple[type, ...], required: bool = True) -> Any:
    if key not in data:
        if required:
            raise WorldError(f"{source}: missing required field {quote(key)}")
        return None
    value = data[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind in (int, float, (int, float))):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise WorldError(f"{source}: field {quote(key)}: expected {names}, got {type(value).__name__} {quote(value)}")
    return value


def _cell(value: Any, source: str, what: str) -> tuple[int, int]:
    ok = (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    )
    if not ok:
        raise WorldError(f"{source}: field {quote(what)}: expected a cell [x, y] of two integers, got {quote(value)}")
    return int(value[0]), int(value[1])


MAX_ABS_NUMBER = 1e9
"""Largest reward magnitude a world may give: keeps Q* and Q*/lambda finite for every lambda >= 1e-3."""


def _number(value: Any, source: str, what: str) -> float:
    if isinstance(value, str):
        try:
            float(value)
        except ValueError:
            pass
        else:
            raise WorldError(
                f"{source}: field {quote(what)}: expected a finite number, got the string {quote(value)} "
                "(YAML reads 1e3 as text: write 1.0e+3, or remove the quotes)"
            )
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
        raise WorldError(f"{source}: field {quote(what)}: expected a finite number, got {quote(value)}")
    if abs(value) > MAX_ABS_NUMBER:
        raise WorldError(
            f"{source}: field {quote(what)}: expected a magnitude of at most {MAX_ABS_NUMBER:g}, got {quote(value)}"
        )
    return float(value)


def _name(key: Any, source: str, what: str) -> str:
    """A legend symbol or hypothesis name as text; refuses YAML's surprising true/false/null keys."""
    if key is None or isinstance(key, bool):
        kind = "null" if key is None else "a boolean"
        raise WorldError(f"{source}: field {quote(what)}: the name {quote(key)} was read by YAML as {kind}; quote it")
    if not isinstance(key, (str, int, float)):
        raise WorldError(f"{source}: field {quote(what)}: expected a name, got {type(key).__name__} {quote(key)}")
    return str(key)


def is_map_world(data: dict) -> bool:
    """Whether a world file's mapping describes a map world (any map-only field present)."""
    return any(key in data for key in MAP_FIELDS)


def world_from_dict(data: Any, *, source: str = "<dict>", default_name: str = "world",
                    base_dir: Path | None = None, occupancy: Any = None) -> World:
    """Build a World from the parsed YAML mapping (see config/worlds/*.yaml for the format).

    A map world (fields `map`, `cell_size`, `regions`, ...; core/map_world.py) reads its map relative to
    `base_dir`, or takes the grid from `occupancy` (a core.maps.OccupancyMap, e.g. a live OccupancyGrid).
    """
    if not isinstance(data, dict):
        raise WorldError(f"{source}: expected a YAML mapping at the top level, got {type(data).__name__}")
    for key in data:
        if key not in WORLD_FIELDS:
            import difflib  # only for this message

            close = difflib.get_close_matches(str(key), WORLD_FIELDS, n=1)
            hint = f"; did you mean {quote(close[0])}?" if close else f"; fields: {', '.join(WORLD_FIELDS)}"
            raise WorldError(f"{source}: unknown field {quote(key)}{hint}")
    name, description = _name_and_description(data, source, default_name)
    if occupancy is not None or is_map_world(data):
        from pedirl_ros.core.map_world import map_world_from_dict

        return map_world_from_dict(data, source=source, name=name, description=description,
                                   base_dir=base_dir or Path("."), occupancy=occupancy)
    extra = [key for key in MAP_FIELDS if key in data]
    if extra:
        raise WorldError(f"{source}: field {quote(extra[0])} belongs to map worlds, which have no 'grid'")

    # --- legend: symbol -> feature
    legend = _field(data, "legend", source, dict)
    if not legend:
        raise WorldError(f"{source}: field 'legend': expected at least one symbol")
    features: list[str] = []
    colors: list[str] = []
    symbol_feature: dict[str, int] = {}
    wall_symbols: set[str] = set()
    absorbing_features: set[int] = set()
    for raw_symbol, spec in legend.items():
        symbol = _name(raw_symbol, source, "legend")
        where = f"legend.{symbol}"
        if symbol in symbol_feature or symbol in wall_symbols:
            raise WorldError(f"{source}: field 'legend': symbol {quote(symbol)} is defined twice")
        if len(symbol) == 0 or any(c.isspace() for c in symbol):
            raise WorldError(f"{source}: field 'legend': symbol {quote(symbol)} must be non-empty without spaces")
        if spec is None or isinstance(spec, str):
            spec = {"feature": spec or symbol}
        if not isinstance(spec, dict):
            raise WorldError(f"{source}: field {quote(where)}: expected a mapping, got {type(spec).__name__}")
        unknown = set(spec) - {"feature", "color", "absorbing", "wall", "label"}
        if unknown:
            raise WorldError(f"{source}: field {quote(where)}: unknown keys {sorted(unknown)}")
        wall = spec.get("wall", False)
        if not isinstance(wall, bool):
            raise WorldError(f"{source}: field '{where}.wall': expected true or false, got {quote(wall)}")
        if "label" in spec and not isinstance(spec["label"], (str, int, float)):
            raise WorldError(f"{source}: field '{where}.label': expected a short text, got {quote(spec['label'])}")
        if wall:
            wall_symbols.add(symbol)
            continue
        feature = spec.get("feature", symbol)
        if not isinstance(feature, str) or not feature:
            raise WorldError(f"{source}: field '{where}.feature': expected a string, got {quote(feature)}")
        color = spec.get("color", "#dddddd")
        if not isinstance(color, str):
            raise WorldError(f"{source}: field '{where}.color': expected a colour string, got {quote(color)}")
        if feature not in features:
            features.append(feature)
            colors.append(color)
        f = features.index(feature)
        symbol_feature[symbol] = f
        absorbing = spec.get("absorbing", False)
        if not isinstance(absorbing, bool):
            raise WorldError(
                f"{source}: field '{where}.absorbing': expected true or false, got {quote(absorbing)}"
            )
        if absorbing:
            absorbing_features.add(f)
    labels_by_symbol = {
        str(s): str(spec["label"]) for s, spec in legend.items() if isinstance(spec, dict) and "label" in spec
    }

    # --- grid
    grid = _field(data, "grid", source, (str, list))
    rows_text = grid.strip("\n").split("\n") if isinstance(grid, str) else grid
    rows: list[list[str]] = []
    for i, row in enumerate(rows_text):
        if i == 0 and isinstance(row, str):
            check_grid_cells(len(row.split()) if " " in row.strip() else len(row.strip()), len(rows_text), source)
        if not isinstance(row, str):
            raise WorldError(f"{source}: field 'grid' row {i + 1}: expected a string, got {quote(row)}")
        row = row.strip()
        tokens = row.split() if " " in row else list(row)
        if not tokens:
            raise WorldError(f"{source}: field 'grid' row {i + 1}: empty row")
        rows.append(tokens)
    if not rows:
        raise WorldError(f"{source}: field 'grid': no rows")
    width = len(rows[0])
    for i, tokens in enumerate(rows):
        if len(tokens) != width:
            raise WorldError(
                f"{source}: field 'grid' row {i + 1}: ragged row, expected {width} cells, got {len(tokens)}"
            )
        for j, sym in enumerate(tokens):
            if sym not in symbol_feature and sym not in wall_symbols:
                raise WorldError(
                    f"{source}: field 'grid' row {i + 1} column {j + 1}: unknown legend symbol {quote(sym)}"
                )
    height = len(rows)
    check_grid_cells(width, height, source)

    def symbol_at(x: int, y: int) -> str:
        return rows[height - 1 - y][x]

    walls: set[tuple[int, int]] = set()
    for raw_cell in _field(data, "walls", source, list, required=False) or []:
        cell = _cell(raw_cell, source, "walls")
        if not (0 <= cell[0] < width and 0 <= cell[1] < height):
            raise WorldError(f"{source}: field 'walls': cell {cell} is off the {width}x{height} grid")
        walls.add(cell)
    for y in range(height):
        for x in range(width):
            if symbol_at(x, y) in wall_symbols:
                walls.add((x, y))

    cells = [(x, y) for y in range(height) for x in range(width) if (x, y) not in walls]
    if not cells:
        raise WorldError(f"{source}: field 'grid': every cell is a wall")
    index = {c: s for s, c in enumerate(cells)}
    state_feature = np.array([symbol_feature[symbol_at(x, y)] for x, y in cells], dtype=np.int64)
    absorbing = np.isin(state_feature, sorted(absorbing_features))
    for raw_cell in _field(data, "absorbing", source, list, required=False) or []:
        cell = _cell(raw_cell, source, "absorbing")
        if cell not in index:
            raise WorldError(f"{source}: field 'absorbing': {cell} is not a free cell of the grid")
        absorbing[index[cell]] = True
    if not absorbing.any():
        raise WorldError(
            f"{source}: no absorbing cell (mark a legend symbol 'absorbing: true' or list 'absorbing')"
        )

    next_state = np.full((len(cells), len(ACTIONS)), -1, dtype=np.int64)
    for s, (x, y) in enumerate(cells):
        for a, (dx, dy) in enumerate(ACTION_DELTAS):
            nxt = (x + int(dx), y + int(dy))
            if nxt in index:
                next_state[s, a] = index[nxt]

    start = _cell(_field(data, "start", source, list), source, "start")
    if start not in index:
        raise WorldError(f"{source}: field 'start': {start} is not a free cell of the {width}x{height} grid")
    start_state = index[start]
    if absorbing[start_state]:
        raise WorldError(f"{source}: field 'start': {start} is an absorbing cell")

    names, feature_reward = feature_rewards(data, source, features)
    discount = world_discount(data, source)

    goal_reading = world_goal_reading(data, source)

    labels = {c: labels_by_symbol[symbol_at(*c)] for c in cells if symbol_at(*c) in labels_by_symbol}
    world = World(
        name=name,
        source=source,
        width=width,
        height=height,
        features=tuple(features),
        feature_colors=tuple(colors),
        state_cells=np.array(cells, dtype=np.int64),
        state_feature=state_feature,
        next_state=next_state,
        absorbing=absorbing,
        start=start_state,
        hypotheses=tuple(names),
        feature_reward=feature_reward,
        discount=discount,
        labels=labels,
        description=description,
        goal_reading=goal_reading,
    )
    check_goal_reading(world)
    if world.distance_to_absorbing()[start_state] < 0:
        raise WorldError(
            f"{source}: unreachable goal: no absorbing cell can be reached from the start {start}"
        )
    return world


def _name_and_description(data: dict, source: str, default_name: str) -> tuple[str, str]:
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise WorldError(f"{source}: field 'name': expected a non-empty string, got {quote(name)}")
    description = data.get("description", "") or ""
    if not isinstance(description, str):
        kind = type(description).__name__
        raise WorldError(f"{source}: field 'description': expected a string, got {kind}")
    return name, description


def world_goal_reading(data: dict, source: str) -> str:
    """The `goal_reading` field (GOAL_READINGS), default "all"."""
    goal_reading = data.get("goal_reading", "all")
    if goal_reading not in GOAL_READINGS:
        raise WorldError(f"{source}: field 'goal_reading': expected one of {', '.join(GOAL_READINGS)}, "
                         f"got {goal_reading!r}")
    return goal_reading


def check_goal_reading(world: World) -> None:
    """WorldError when, under the "own" reading, a hypothesis has no goal of its own."""
    for h, name in enumerate(world.hypotheses):
        if not world.absorbing_by_hypothesis[h].any():
            raise WorldError(f"{world.source}: field 'goal_reading': under 'own', hypothesis {name!r} has no goal "
                             "of its own (no absorbing cell it rewards at least as much as every other hypothesis)")


def world_discount(data: dict, source: str) -> float:
    """The `discount` field, default DEFAULT_DISCOUNT, in [0, 1]."""
    discount = _number(data.get("discount", DEFAULT_DISCOUNT), source, "discount")
    if not 0.0 <= discount <= 1.0:
        raise WorldError(f"{source}: field 'discount': expected a number in [0, 1], got {discount}")
    return discount


def feature_rewards(data: dict, source: str, features: list[str]) -> tuple[list[str], np.ndarray]:
    """The `rewards` defaults and `hypotheses` overrides -> (names, float[n_hypotheses, n_features])."""
    defaults = _field(data, "rewards", source, dict, required=False) or {}
    base = np.zeros(len(features))
    for feat, value in defaults.items():
        if feat not in features:
            known = ", ".join(features)
            raise WorldError(f"{source}: field 'rewards': unknown feature {quote(feat)}; features: {known}")
        base[features.index(feat)] = _number(value, source, f"rewards.{feat}")
    hyps = _field(data, "hypotheses", source, dict)
    if not hyps:
        raise WorldError(f"{source}: field 'hypotheses': expected at least one hypothesis")
    names: list[str] = []
    feature_reward = np.tile(base, (len(hyps), 1))
    for h, (raw_name, spec) in enumerate(hyps.items()):
        hname = _name(raw_name, source, "hypotheses")
        if hname in names:
            raise WorldError(f"{source}: field 'hypotheses': duplicate hypothesis name {quote(hname)}")
        names.append(hname)
        if spec is None:
            spec = {}
        if not isinstance(spec, dict):
            raise WorldError(
                f"{source}: field 'hypotheses.{hname}': expected a mapping feature: reward, got {quote(spec)}"
            )
        for feat, value in spec.items():
            if feat not in features:
                known = ", ".join(features)
                raise WorldError(
                    f"{source}: field 'hypotheses.{hname}': unknown feature {quote(feat)}; features: {known}"
                )
            feature_reward[h, features.index(feat)] = _number(value, source, f"hypotheses.{hname}.{feat}")
    return names, feature_reward
