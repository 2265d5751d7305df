"""Map worlds: a World whose grid comes from an occupancy map (nav2 map_server files or a live grid).

World file fields (docs/maps.md has the whole format):
    map: lab_map.yaml        nav2 map_server YAML, relative to the world file (optional over a live map)
    cell_size: 0.5           metres per cell, a whole multiple of the map's resolution
    block_fraction: 0.0      a cell is blocked when MORE than this fraction of its pixels is not free
    features: {floor: {color}, dock: {color, absorbing: true, label: D}, ...}
    regions: [{feature, polygon: [[x, y], ...]}, ...]   map-frame metres; later regions win
    start_m: [x, y]          map-frame metres, snapped to the cell that contains it
    rewards, hypotheses, discount   as in every world file

Grid: cell (x, y) covers the k x k map pixels [x k, (x + 1) k) x [y k, (y + 1) k), k = cell_size /
resolution, pixel row 0 the map's bottom row; a partial strip of pixels at the right or top edge that
makes no whole cell is left out. Blocking rule: a pixel is free only when its occupancy value is 0 (nav2
FREE); occupied (100), in-between (1..99, scale/raw modes) and unknown (-1) pixels block. With the
default block_fraction 0 a single such pixel blocks its cell; block_fraction 0.5 blocks a cell only when
more than half of it is not free. A cell's feature is that of the last region whose polygon contains the
cell's centre (even-odd rule), `floor` in none. The grid's placement in the map frame (the World's
`frame`) is the map's origin, so a cell centre converts to map metres without hand-set offsets.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.limits import LIMITS, quote
from pedirl_ros.core.maps import OccupancyMap, map_from_yaml_dict
from pedirl_ros.core.textfile import read_text
from pedirl_ros.core.world import (
    ACTION_DELTAS,
    GRID_FIELDS,
    GridFrame,
    World,
    check_goal_reading,
    feature_rewards,
    safe_yaml,
    world_discount,
    world_goal_reading,
)

MAX_GRID_CELLS = LIMITS.grid_cells
"""Largest grid (cells, blocked ones included) a map world may have: 1000 x 1000. A bigger one is refused
with the cell_size that would fit; planning cost grows with the cells (docs/maps.md, Scale)."""

DEFAULT_FLOOR_COLOR = "#f7f7f7"
FEATURE_KEYS = ("color", "absorbing", "label")


def load_map_file(path: Path) -> OccupancyMap:
    """A nav2 map_server YAML file (and its image) -> OccupancyMap."""
    data = safe_yaml(read_text(path, WorldError, "YAML"), str(path))
    if data is None:
        raise WorldError(f"{path}: empty map file")
    return map_from_yaml_dict(data, str(path), path.parent)


def _positive_number(data: dict, key: str, source: str) -> float:
    if key not in data:
        raise WorldError(f"{source}: missing required field {quote(key)}")
    value = data[key]
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    if not ok:
        raise WorldError(f"{source}: field {quote(key)}: expected a finite number of metres > 0, got {quote(value)}")
    return float(value)


def _point(value: Any, source: str, what: str) -> tuple[float, float]:
    ok = isinstance(value, (list, tuple)) and len(value) == 2 and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
    )
    if not ok:
        raise WorldError(f"{source}: field {quote(what)}: expected a point [x, y] in metres, got {quote(value)}")
    return float(value[0]), float(value[1])


def _features(data: dict, source: str) -> tuple[list[str], list[str], set[int], dict[int, str]]:
    spec = data.get("features") or {}
    if not isinstance(spec, dict):
        raise WorldError(f"{source}: field 'features': expected a mapping feature -> {{color, absorbing, label}}")
    names: list[str] = []
    colors: list[str] = []
    absorbing: set[int] = set()
    labels: dict[int, str] = {}
    if "floor" not in spec:
        names.append("floor")
        colors.append(DEFAULT_FLOOR_COLOR)
    for raw, item in spec.items():
        if not isinstance(raw, str) or not raw or any(c.isspace() for c in raw):
            raise WorldError(f"{source}: field 'features': expected a name without spaces, got {quote(raw)}")
        item = item or {}
        if not isinstance(item, dict):
            raise WorldError(f"{source}: field 'features.{raw}': expected a mapping, got {quote(item)}")
        unknown = sorted(set(item) - set(FEATURE_KEYS))
        if unknown:
            raise WorldError(f"{source}: field 'features.{raw}': unknown keys {unknown}; keys: color, absorbing, label")
        color = item.get("color", "#dddddd")
        if not isinstance(color, str):
            raise WorldError(f"{source}: field 'features.{raw}.color': expected a colour string, got {quote(color)}")
        flag = item.get("absorbing", False)
        if not isinstance(flag, bool):
            raise WorldError(f"{source}: field 'features.{raw}.absorbing': expected true or false, got {quote(flag)}")
        names.append(raw)
        colors.append(color)
        if flag:
            absorbing.add(len(names) - 1)
        if "label" in item:
            if not isinstance(item["label"], (str, int, float)) or isinstance(item["label"], bool):
                raise WorldError(f"{source}: field 'features.{raw}.label': expected a short text")
            labels[len(names) - 1] = str(item["label"])
    if not absorbing:
        raise WorldError(f"{source}: field 'features': no absorbing feature (mark one 'absorbing: true')")
    return names, colors, absorbing, labels


def points_in_polygon(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Even-odd rule: bool[n] for points float[n, 2] inside polygon float[m, 2] (a point exactly on an edge
    may fall either side)."""
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), dtype=bool)
    for (x1, y1), (x2, y2) in zip(polygon, np.roll(polygon, -1, axis=0), strict=True):
        crosses = (y1 > y) != (y2 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_at = x1 + (y - y1) * (x2 - x1) / (y2 - y1)
        inside ^= crosses & (x < x_at)
    return inside


def blocked_cells(occupancy: OccupancyMap, k: int, width: int, height: int, block_fraction: float) -> np.ndarray:
    """bool[height, width], row 0 the bottom row: cells with more than `block_fraction` non-free pixels."""
    pixels = occupancy.data[: height * k, : width * k].reshape(height, k, width, k)
    not_free = (pixels != 0).mean(axis=(1, 3))
    return not_free > block_fraction


def map_world_from_dict(data: dict, *, source: str, name: str, description: str, base_dir: Path,
                        occupancy: OccupancyMap | None = None) -> World:
    """Build a map World (module docstring). `occupancy` replaces the `map` file (a live OccupancyGrid)."""
    for key in GRID_FIELDS:
        if key in data:
            raise WorldError(f"{source}: field {quote(key)} belongs to symbol-grid worlds; a map world takes its "
                             "grid from 'map' (remove one of them)")
    if occupancy is None:
        map_ref = data.get("map")
        if not isinstance(map_ref, str) or not map_ref:
            if "map" not in data:
                raise WorldError(f"{source}: missing required field 'map' (a nav2 map_server YAML)")
            raise WorldError(f"{source}: field 'map': expected the map YAML's path, got {quote(map_ref)}")
        map_path = Path(map_ref) if Path(map_ref).is_absolute() else base_dir / map_ref
        if not map_path.is_file():
            raise WorldError(f"{source}: field 'map': no such map file {quote(str(map_path))}")
        occupancy = load_map_file(map_path)
    res = occupancy.resolution
    cell_size = _positive_number(data, "cell_size", source)
    k = round(cell_size / res)
    if k < 1 or abs(k * res - cell_size) > 1e-6 * cell_size:
        raise WorldError(f"{source}: field 'cell_size': {cell_size:g} m is not a whole multiple of the map's "
                         f"resolution {res:g} m")
    width, height = occupancy.width // k, occupancy.height // k
    if width < 1 or height < 1:
        raise WorldError(f"{source}: field 'cell_size': {cell_size:g} m is larger than the "
                         f"{occupancy.width * res:g} x {occupancy.height * res:g} m map")
    if width * height > MAX_GRID_CELLS:
        fit = res * math.ceil(math.sqrt(occupancy.width * occupancy.height / MAX_GRID_CELLS))
        raise WorldError(f"{source}: field 'cell_size': a {width}x{height} grid is more than the limit of "
                         f"{MAX_GRID_CELLS:,} cells; use cell_size {fit:g} or more")
    fraction = data.get("block_fraction", 0.0)
    if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0.0 <= fraction < 1.0:
        raise WorldError(f"{source}: field 'block_fraction': expected a number in [0, 1), got {quote(fraction)}")
    blocked = blocked_cells(occupancy, k, width, height, float(fraction))
    frame = GridFrame(cell_size=k * res, origin_x=occupancy.origin[0], origin_y=occupancy.origin[1],
                      yaw=occupancy.origin[2])

    features, colors, absorbing_features, feature_labels = _features(data, source)
    feature_grid = np.full((height, width), features.index("floor"), dtype=np.int64)
    ys, xs = np.mgrid[0:height, 0:width]
    centres = np.stack([xs.ravel() + 0.5, ys.ravel() + 0.5], axis=1)
    extent = (occupancy.width * res / frame.cell_size, occupancy.height * res / frame.cell_size)
    regions = data.get("regions") or []
    if not isinstance(regions, list):
        raise WorldError(f"{source}: field 'regions': expected a list of {{feature, polygon}}")
    for i, region in enumerate(regions):
        where = f"regions[{i}]"
        if not isinstance(region, dict) or set(region) != {"feature", "polygon"}:
            raise WorldError(f"{source}: field {quote(where)}: expected {{feature: NAME, polygon: [[x, y], ...]}}, "
                             f"got {quote(region)}")
        feature = region["feature"]
        if feature not in features:
            raise WorldError(f"{source}: field '{where}.feature': unknown feature {quote(feature)}; features: "
                             f"{', '.join(features)}")
        polygon = region["polygon"]
        if not isinstance(polygon, list) or len(polygon) < 3:
            raise WorldError(f"{source}: field '{where}.polygon': expected at least 3 points [x, y]")
        metres = np.array([_point(p, source, f"{where}.polygon") for p in polygon])
        grid = frame.to_grid(metres)
        tol = 1e-6
        outside = (grid[:, 0] < -tol) | (grid[:, 1] < -tol) | (grid[:, 0] > extent[0] + tol) | (
            grid[:, 1] > extent[1] + tol)
        if outside.any():
            bad = metres[int(np.flatnonzero(outside)[0])]
            raise WorldError(f"{source}: field '{where}.polygon': point [{bad[0]:g}, {bad[1]:g}] is outside the "
                             f"map (map frame, metres; the map spans {occupancy.width * res:g} x "
                             f"{occupancy.height * res:g} m from its origin)")
        inside = points_in_polygon(centres, grid)
        if not inside.any():
            raise WorldError(f"{source}: field '{where}.polygon': contains no cell centre (smaller than a "
                             f"{frame.cell_size:g} m cell?)")
        feature_grid.ravel()[inside] = features.index(feature)

    free = ~blocked.ravel()
    cells = np.stack([xs.ravel(), ys.ravel()], axis=1)[free]
    if not len(cells):
        raise WorldError(f"{source}: every cell of the map is blocked (block_fraction {fraction:g})")
    state_feature = feature_grid.ravel()[free]
    absorbing = np.isin(state_feature, sorted(absorbing_features))
    if not absorbing.any():
        goals = ", ".join(features[f] for f in sorted(absorbing_features))
        raise WorldError(f"{source}: field 'regions': the absorbing feature ({goals}) has no free cell: its "
                         "regions lie on blocked cells, are covered by later regions, or are missing")
    index = np.full(width * height, -1, dtype=np.int64)
    index[np.flatnonzero(free)] = np.arange(len(cells))
    index = index.reshape(height, width)
    next_state = np.full((len(cells), len(ACTION_DELTAS)), -1, dtype=np.int64)
    for a, (dx, dy) in enumerate(ACTION_DELTAS):
        nx, ny = cells[:, 0] + dx, cells[:, 1] + dy
        ok = (nx >= 0) & (nx < width) & (ny >= 0) & (ny < height)
        next_state[ok, a] = index[ny[ok], nx[ok]]

    start_xy = _point(data.get("start_m"), source, "start_m") if "start_m" in data else None
    if start_xy is None:
        raise WorldError(f"{source}: missing required field 'start_m' (the start in map-frame metres)")
    u, v = frame.to_grid(np.array(start_xy))
    cx, cy = math.floor(u), math.floor(v)
    if not (0 <= cx < width and 0 <= cy < height):
        raise WorldError(f"{source}: field 'start_m': {list(start_xy)} is off the {width}x{height} grid")
    start = int(index[cy, cx])
    if start < 0:
        raise WorldError(f"{source}: field 'start_m': {list(start_xy)} is in the blocked cell ({cx}, {cy})")
    if absorbing[start]:
        raise WorldError(f"{source}: field 'start_m': {list(start_xy)} is in an absorbing cell ({cx}, {cy})")

    names, feature_reward = feature_rewards(data, source, features)
    labels = {(int(x), int(y)): feature_labels[int(f)] for (x, y), f in zip(cells, state_feature, strict=True)
              if int(f) in feature_labels}
    world = World(
        name=name, source=source, width=width, height=height, features=tuple(features),
        feature_colors=tuple(colors), state_cells=cells.astype(np.int64), state_feature=state_feature,
        next_state=next_state, absorbing=absorbing, start=start, hypotheses=tuple(names),
        feature_reward=feature_reward, discount=world_discount(data, source), labels=labels,
        description=description, frame=frame, goal_reading=world_goal_reading(data, source),
    )
    check_goal_reading(world)
    if world.distance_to_absorbing()[start] < 0:
        raise WorldError(f"{source}: unreachable goal: no absorbing cell can be reached from start_m "
                         f"{list(start_xy)} (cell ({cx}, {cy})) through free cells")
    return world
