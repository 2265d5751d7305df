"""A node's world from a live map: the grid from each `nav_msgs/OccupancyGrid` on a topic, the rest
(features, regions, start_m, hypotheses) from the world file (core/map_world.py builds it).

The subscription is reliable and transient-local with depth 1, as map_server publishes `map`, so a node
started after map_server still gets the map. Until the first map arrives a node refuses requests (reason
`no_map`, counted; logged once). Every new map rebuilds the World; a map that does not make one (data
length not width x height, a blocked start, a region off the new map, another frame) is refused (reason
`bad_map`, counted, logged) and the previous World, if any, stays.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from nav_msgs.msg import OccupancyGrid

from pedirl_ros.core.errors import PedirlError
from pedirl_ros.core.maps import occupancy_from_grid, yaw_of
from pedirl_ros.core.world import World, read_world_file, world_from_dict
from pedirl_ros.nodes.common import NodeConfigError, Refusals, serialized
from pedirl_ros.nodes.qos import LATCHED


def world_from_grid_message(data: dict, path: Path, msg: OccupancyGrid, topic: str) -> World:
    """The world file's mapping over the grid of one OccupancyGrid message; PedirlError on bad input."""
    info = msg.info
    q = info.origin.orientation
    source = f"{path} over the map on {topic}"
    occupancy = occupancy_from_grid(int(info.width), int(info.height), float(info.resolution),
                                    (float(info.origin.position.x), float(info.origin.position.y),
                                     yaw_of(q.x, q.y, q.z, q.w)), msg.data, f"map on {topic}")
    return world_from_dict(data, source=source, default_name=path.stem, base_dir=path.parent, occupancy=occupancy)


class LiveMap:
    """Subscribes `topic` on `node`, calls `on_world(World)` for every map that makes a world (holding `lock`,
    if any, while it handles a map)."""

    def __init__(self, node, topic: str, world_param: str, frame_id: str, refusals: Refusals,
                 on_world: Callable[[World], None], lock: Any = None) -> None:
        try:
            self.data, self.path = read_world_file(world_param)
        except PedirlError as exc:
            raise NodeConfigError(f"parameter 'world': {exc}") from None
        self.topic = topic
        self.frame_id = frame_id
        self.refusals = refusals
        self.on_world = on_world
        self.maps_received = 0
        self.maps_used = 0
        self._logger = node.get_logger()
        self._waiting_logged = False
        node.create_subscription(OccupancyGrid, topic, serialized(lock, self._on_map), LATCHED)
        self._logger.info(f"taking the grid from the map on '{topic}' (world file {self.path}); requests are "
                          "refused until it arrives")

    def _on_map(self, msg: OccupancyGrid) -> None:
        self.maps_received += 1
        frame = msg.header.frame_id
        if frame and self.frame_id and frame != self.frame_id:
            self.refusals.refuse("bad_map", f"map on '{self.topic}' is in frame {frame!r}, this node's frame_id "
                                 f"is {self.frame_id!r}", error=True)
            return
        try:
            world = world_from_grid_message(self.data, self.path, msg, self.topic)
        except PedirlError as exc:
            self.refusals.refuse("bad_map", str(exc), error=True)
            return
        self.maps_used += 1
        self._logger.info(f"map {self.maps_used} on '{self.topic}': {msg.info.width} x {msg.info.height} at "
                          f"{msg.info.resolution:g} m -> world {world.name}, {world.width} x {world.height} cells, "
                          f"{world.n_states} free")
        self.on_world(world)

    def refuse_until_map(self, what: str) -> None:
        """Count a request refused for want of a map; log only the first."""
        self.refusals.refuse("no_map", f"{what}: no map received on '{self.topic}' yet", quiet=self._waiting_logged)
        self._waiting_logged = True

    def status(self) -> dict:
        return {"topic": self.topic, "received": self.maps_received, "used": self.maps_used}
