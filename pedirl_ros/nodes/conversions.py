"""Cells <-> poses in the grid's frame, and the messages of the topic contract (msg_docs/topics.md).

Cell (x, y) has its centre where the grid's placement (core.world.GridFrame: cell_size and the (0, 0)
corner's position and yaw in frame `map`, nav_msgs/OccupancyGrid.info.origin convention) puts it, (0, 0)
the lower-left cell, as in the world files. No maths beyond that mapping lives here.
"""

from __future__ import annotations

import json
import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Pose, PoseArray, PoseStamped, Quaternion, Vector3
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA, Float64MultiArray, Header, MultiArrayDimension, String
from visualization_msgs.msg import Marker, MarkerArray

from pedirl_ros.bag import cdr
from pedirl_ros.core.world import GridFrame, World

DEFAULT_FRAME = "map"
BELIEF_AXIS_LABEL = "hypothesis"


def yaw_quaternion(yaw: float) -> Quaternion:
    """The rotation by `yaw` about z."""
    return Quaternion(z=math.sin(yaw / 2), w=math.cos(yaw / 2))


def cell_pose(cell: tuple[int, int], grid: GridFrame, yaw: float | None = None) -> Pose:
    """The Pose at a cell's centre in the map frame; orientation `yaw` (default the grid's)."""
    x, y = grid.cell_center(cell)
    return Pose(position=Point(x=x, y=y, z=0.0), orientation=yaw_quaternion(grid.yaw if yaw is None else yaw))


def pose_array(world: World, states: np.ndarray, grid: GridFrame, frame_id: str, stamp) -> PoseArray:
    """The whole planned path (states int[n_steps + 1]) as a PoseArray."""
    return PoseArray(
        header=Header(stamp=stamp, frame_id=frame_id),
        poses=[cell_pose(world.cell(int(s)), grid) for s in states],
    )


def pose_stamped(world: World, state: int, grid: GridFrame, frame_id: str, stamp) -> PoseStamped:
    return PoseStamped(header=Header(stamp=stamp, frame_id=frame_id), pose=cell_pose(world.cell(state), grid))


def path_headings(world: World, states: np.ndarray, grid: GridFrame) -> list[float]:
    """Yaw of each pose of a path: along the move out of it (the last one along the move into it)."""
    cells = [world.cell(int(s)) for s in states]
    yaws = []
    for k in range(len(cells)):
        a, b = (cells[k], cells[k + 1]) if k + 1 < len(cells) else (cells[k - 1] if k else cells[k], cells[k])
        yaws.append(grid.heading(b[0] - a[0], b[1] - a[1]) if a != b else grid.yaw)
    return yaws


def nav_path(world: World, states: np.ndarray, grid: GridFrame, frame_id: str, stamp_ns: int,
             step_period: float) -> Path:
    """nav_msgs/Path of a planned demonstration: cell centres, headings along the path, stamps spaced by
    `step_period` from `stamp_ns` (the first pose's)."""
    header = Header(stamp=_time(stamp_ns), frame_id=frame_id)
    poses = []
    for k, (s, yaw) in enumerate(zip(states, path_headings(world, states, grid), strict=True)):
        t = stamp_ns + round(k * step_period * 1e9)
        poses.append(PoseStamped(header=Header(stamp=_time(t), frame_id=frame_id),
                                 pose=cell_pose(world.cell(int(s)), grid, yaw)))
    return Path(header=header, poses=poses)


def _time(ns: int) -> Time:
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def json_string(payload: dict) -> String:
    """A std_msgs/String holding compact JSON (NaN is not valid JSON: callers pass finite numbers)."""
    return String(data=json.dumps(payload, separators=(",", ":"), allow_nan=False))


def json_bytes(payload: dict) -> bytes:
    """json_string(payload), serialized (CDR): for Publisher.publish, without building the message."""
    return cdr.encode_string(json.dumps(payload, separators=(",", ":"), allow_nan=False))


def belief_bytes(posterior: list[float]) -> bytes:
    """belief_array(posterior), serialized (CDR): for Publisher.publish, without building the message."""
    return cdr.encode_float64_multiarray(posterior, BELIEF_AXIS_LABEL)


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
    world: World, grid: GridFrame, frame_id: str, stamp, path_states: np.ndarray | None = None
) -> MarkerArray:
    """DELETEALL, then one CUBE_LIST of tiles per feature, a text per labelled cell, and the planned path."""
    header = Header(stamp=stamp, frame_id=frame_id)
    cell_size = grid.cell_size
    local = GridFrame(cell_size)  # tiles are placed in the grid's own frame, the marker's pose places it

    def cell_center(cell: tuple[int, int], _size: float) -> tuple[float, float]:
        return local.cell_center(cell)

    markers = [Marker(header=header, ns="pedirl", id=0, action=Marker.DELETEALL)]
    for f, (feature, color) in enumerate(zip(world.features, world.feature_colors, strict=True)):
        cells = [world.cell(s) for s in np.flatnonzero(world.state_feature == f)]
        tile = Marker(header=header, ns=f"tiles/{feature}", id=f + 1, type=Marker.CUBE_LIST, action=Marker.ADD)
        tile.pose = Pose(position=Point(x=grid.origin_x, y=grid.origin_y, z=0.0), orientation=yaw_quaternion(grid.yaw))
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
        label.pose = cell_pose(cell, grid)
        label.pose.position.z = 0.3 * cell_size
        label.scale.z = 0.4 * cell_size
        label.color = ColorRGBA(r=0.1, g=0.1, b=0.1, a=1.0)
        label.text = text
        markers.append(label)
        next_id += 1
    if path_states is not None and len(path_states):
        path = Marker(header=header, ns="path", id=next_id, type=Marker.LINE_STRIP, action=Marker.ADD)
        path.pose = Pose(position=Point(x=grid.origin_x, y=grid.origin_y, z=0.0), orientation=yaw_quaternion(grid.yaw))
        path.scale.x = 0.08 * cell_size
        path.color = ColorRGBA(r=0.1, g=0.1, b=0.1, a=0.9)
        for s in path_states:
            cx, cy = cell_center(world.cell(int(s)), cell_size)
            path.points.append(Point(x=cx, y=cy, z=0.05 * cell_size))
        markers.append(path)
    return MarkerArray(markers=markers)
