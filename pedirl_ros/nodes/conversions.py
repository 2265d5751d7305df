"""Cells <-> poses in the grid's frame, and the messages of the topic contract (msg_docs/topics.md).

Cell (x, y) has its centre at ((x + 0.5) * cell_size, (y + 0.5) * cell_size, 0) in frame `map`,
(0, 0) the lower-left cell, as in the world files. No maths beyond that mapping lives here.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3
from std_msgs.msg import ColorRGBA, Float64MultiArray, Header, MultiArrayDimension, String
from visualization_msgs.msg import Marker, MarkerArray

from pedirl_ros.core.world import World

DEFAULT_FRAME = "map"
BELIEF_AXIS_LABEL = "hypothesis"


def cell_center(cell: tuple[int, int], cell_size: float) -> tuple[float, float]:
    """(x, y) in metres of a cell's centre."""
    return (cell[0] + 0.5) * cell_size, (cell[1] + 0.5) * cell_size


def cell_pose(cell: tuple[int, int], cell_size: float) -> Pose:
    """The Pose at a cell's centre, identity orientation."""
    x, y = cell_center(cell, cell_size)
    return Pose(position=Point(x=x, y=y, z=0.0), orientation=Quaternion(w=1.0))


@dataclass(frozen=True)
class CellReading:
    """A position read as a cell: `cell` is None when refused, and `reason` says why (a refusal key)."""

    cell: tuple[int, int] | None
    reason: str = ""
    detail: str = ""


def pose_to_cell(world: World, x: float, y: float, cell_size: float, tolerance: float) -> CellReading:
    """The free cell whose centre is within `tolerance` metres (per axis) of (x, y), or the reason why not.

    Reasons: ``not_finite``, ``off_grid``, ``wall``, ``off_center``.
    """
    if not (math.isfinite(x) and math.isfinite(y)):
        return CellReading(None, "not_finite", f"position ({x}, {y}) is not finite")
    fx, fy = x / cell_size, y / cell_size
    # |x| near the float maximum overflows when divided by a cell_size < 1: off the grid, not a crash.
    if not (math.isfinite(fx) and math.isfinite(fy)) or not (0 <= fx < world.width and 0 <= fy < world.height):
        return CellReading(
            None, "off_grid", f"position ({x:.6g}, {y:.6g}) is off the {world.width}x{world.height} grid"
        )
    cx, cy = math.floor(fx), math.floor(fy)
    px, py = cell_center((cx, cy), cell_size)
    if abs(x - px) > tolerance or abs(y - py) > tolerance:
        return CellReading(
            None, "off_center",
            f"position ({x:.3f}, {y:.3f}) is {max(abs(x - px), abs(y - py)):.3f} m from the centre of cell "
            f"({cx}, {cy}), more than cell_tolerance {tolerance:g}",
        )
    if not world.has_cell((cx, cy)):
        return CellReading(None, "wall", f"position ({x:.3f}, {y:.3f}) is in the wall cell ({cx}, {cy})")
    return CellReading((cx, cy))


def pose_array(world: World, states: np.ndarray, cell_size: float, frame_id: str, stamp) -> PoseArray:
    """The whole planned path (states int[n_steps + 1]) as a PoseArray."""
    return PoseArray(
        header=Header(stamp=stamp, frame_id=frame_id),
        poses=[cell_pose(world.cell(int(s)), cell_size) for s in states],
    )


def pose_stamped(world: World, state: int, cell_size: float, frame_id: str, stamp) -> PoseStamped:
    return PoseStamped(header=Header(stamp=stamp, frame_id=frame_id), pose=cell_pose(world.cell(state), cell_size))


def json_string(payload: dict) -> String:
    """A std_msgs/String holding compact JSON (NaN is not valid JSON: callers pass finite numbers)."""
    return String(data=json.dumps(payload, separators=(",", ":"), allow_nan=False))


def belief_array(posterior: np.ndarray) -> Float64MultiArray:
    """Posterior float[n_hypotheses] in the order of `hypotheses`; dim[0] labelled 'hypothesis'."""
    n = len(posterior)
    msg = Float64MultiArray(data=[float(p) for p in posterior])
    msg.layout.dim = [MultiArrayDimension(label=BELIEF_AXIS_LABEL, size=n, stride=n)]
    return msg


def _rgba(color: str, alpha: float = 1.0) -> ColorRGBA:
    text = color.lstrip("#")
    if len(text) != 6:
        return ColorRGBA(r=0.8, g=0.8, b=0.8, a=alpha)
    r, g, b = (int(text[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
    return ColorRGBA(r=r, g=g, b=b, a=alpha)


def world_markers(
    world: World, cell_size: float, frame_id: str, stamp, path_states: np.ndarray | None = None
) -> MarkerArray:
    """DELETEALL, then one CUBE_LIST of tiles per feature, a text per labelled cell, and the planned path."""
    header = Header(stamp=stamp, frame_id=frame_id)
    markers = [Marker(header=header, ns="pedirl", id=0, action=Marker.DELETEALL)]
    for f, (feature, color) in enumerate(zip(world.features, world.feature_colors, strict=True)):
        cells = [world.cell(s) for s in np.flatnonzero(world.state_feature == f)]
        tile = Marker(header=header, ns=f"tiles/{feature}", id=f + 1, type=Marker.CUBE_LIST, action=Marker.ADD)
        tile.pose.orientation.w = 1.0
        tile.scale = Vector3(x=0.95 * cell_size, y=0.95 * cell_size, z=0.02 * cell_size)
        tile.color = _rgba(color)
        tile.points = [Point(x=cell_center(c, cell_size)[0], y=cell_center(c, cell_size)[1], z=0.0) for c in cells]
        markers.append(tile)
    next_id = len(markers)
    labelled = dict(world.labels)
    for s in np.flatnonzero(world.absorbing):
        labelled.setdefault(world.cell(int(s)), world.features[world.state_feature[s]])
    for cell, text in sorted(labelled.items()):
        label = Marker(header=header, ns="labels", id=next_id, type=Marker.TEXT_VIEW_FACING, action=Marker.ADD)
        label.pose = cell_pose(cell, cell_size)
        label.pose.position.z = 0.3 * cell_size
        label.scale.z = 0.4 * cell_size
        label.color = ColorRGBA(r=0.1, g=0.1, b=0.1, a=1.0)
        label.text = text
        markers.append(label)
        next_id += 1
    if path_states is not None and len(path_states):
        path = Marker(header=header, ns="path", id=next_id, type=Marker.LINE_STRIP, action=Marker.ADD)
        path.pose.orientation.w = 1.0
        path.scale.x = 0.08 * cell_size
        path.color = ColorRGBA(r=0.1, g=0.1, b=0.1, a=0.9)
        for s in path_states:
            cx, cy = cell_center(world.cell(int(s)), cell_size)
            path.points.append(Point(x=cx, y=cy, z=0.05 * cell_size))
        markers.append(path)
    return MarkerArray(markers=markers)
