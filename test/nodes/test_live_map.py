"""Live maps: a `nav_msgs/OccupancyGrid` gives the same World as the map file; the planner node waits for
the first map (requests refused, counted), plans on it with `planner: auto`, refuses a bad map (counted,
node alive) and rebuilds on a new one. Poses are placed by the map's origin."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.map_world import load_map_file
from pedirl_ros.core.world import load_world, read_world_file

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from geometry_msgs.msg import PoseArray  # noqa: E402
from nav_msgs.msg import OccupancyGrid  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from support.maps import office_like  # noqa: E402
from support.qos import LATCHED, STATUS, STREAM  # noqa: E402

from pedirl_ros.nodes.live_map import world_from_grid_message  # noqa: E402

NS = "/live_map_test"


def grid_message(path: Path, *, yaw: float = 0.0, data: list | None = None) -> OccupancyGrid:
    """The OccupancyGrid map_server would publish for the map file at `path`."""
    occupancy = load_map_file(path)
    msg = OccupancyGrid()
    msg.header.frame_id = "map"
    msg.info.resolution = occupancy.resolution
    msg.info.width, msg.info.height = occupancy.width, occupancy.height
    msg.info.origin.position.x, msg.info.origin.position.y = occupancy.origin[0], occupancy.origin[1]
    msg.info.origin.orientation.z, msg.info.origin.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    msg.data = occupancy.data.ravel().tolist() if data is None else data
    return msg


def test_a_live_grid_gives_the_same_world_as_the_file(tmp_path: Path) -> None:
    world_path = office_like(tmp_path)
    from_file = load_world(world_path)
    data, path = read_world_file(world_path)
    live = world_from_grid_message(data, path, grid_message(tmp_path / "m.yaml"), "map")
    for name in ("state_cells", "state_feature", "next_state", "absorbing", "feature_reward"):
        assert np.array_equal(getattr(from_file, name), getattr(live, name)), name
    assert (live.start, live.width, live.height, live.features, live.hypotheses, live.labels) == (
        from_file.start, from_file.width, from_file.height, from_file.features, from_file.hypotheses,
        from_file.labels)
    assert live.frame == from_file.frame
    # the shipped office as map_server publishes it: the same world too
    office = load_world("office")
    data, path = read_world_file("office")
    root = Path(__file__).resolve().parents[2]
    live = world_from_grid_message(data, path, grid_message(root / "config" / "maps" / "office_map.yaml"), "map")
    assert np.array_equal(office.state_cells, live.state_cells)
    assert np.array_equal(office.state_feature, live.state_feature)


def test_a_grid_whose_data_length_is_wrong_is_refused(tmp_path: Path) -> None:
    world_path = office_like(tmp_path)
    data, path = read_world_file(world_path)
    with pytest.raises(WorldError, match=r"'data': 95 values for a 12 x 8 map \(expected 96\)"):
        world_from_grid_message(data, path, grid_message(tmp_path / "m.yaml", data=[0] * 95), "map")
    with pytest.raises(WorldError, match=r"-1 .* or 0\.\.100"):
        world_from_grid_message(data, path, grid_message(tmp_path / "m.yaml", data=[-7] * 96), "map")


def test_planner_node_on_a_live_map(ros_node, ros_processes, tmp_path: Path) -> None:
    world_path = office_like(tmp_path)
    world = load_world(world_path)
    planner = ros_processes.start("pedirl-planner", ros_args=[
        "-r", f"__ns:={NS}", "-p", f"world:={world_path}", "-p", f"map_topic:={NS}/map",
        "-p", "selection:=best", "-p", "step_period:=0.002"])
    pub_map = ros_node.node.create_publisher(OccupancyGrid, f"{NS}/map", LATCHED)
    reward = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    trajectories = ros_node.collect(PoseArray, f"{NS}/trajectory", LATCHED)
    status = ros_node.collect(String, f"{NS}/status", STATUS)
    ros_node.wait_subscribers(reward)
    ros_node.wait_subscribers(pub_map)
    ros_node.wait_matched(f"{NS}/status")

    def latest() -> dict:
        return json.loads(status[-1].data) if status else {}

    reward.publish(String(data="carpet_bad"))
    reward.publish(String(data="carpet_ok"))
    ros_node.spin_until(lambda: latest().get("refused", {}).get("no_map") == 2, what="two no_map refusals")
    assert not episodes

    pub_map.publish(grid_message(tmp_path / "m.yaml"))
    ros_node.spin_until(lambda: latest().get("map", {}).get("used") == 1, what="the first map")
    reward.publish(String(data="carpet_bad"))
    ros_node.spin_until(lambda: any(json.loads(m.data)["event"] == "end" for m in episodes), what="an episode")
    start = json.loads(episodes[0].data)
    assert start["planner"] == "exact" and start["planner_requested"] == "auto" and start["planner_reason"]
    # poses at the map's cell centres: origin (-1, 2), 1 m cells
    cells = [world.frame.point_to_grid(p.position.x, p.position.y) for p in trajectories[-1].poses]
    assert (math.floor(cells[0][0]), math.floor(cells[0][1])) == world.cell(world.start)
    assert all(abs(u % 1 - 0.5) < 1e-9 and abs(v % 1 - 0.5) < 1e-9 for u, v in cells)
    assert world.absorbing[world.state((math.floor(cells[-1][0]), math.floor(cells[-1][1])))]

    # a map whose data does not match width x height: refused, counted; the node keeps the previous world
    pub_map.publish(grid_message(tmp_path / "m.yaml", data=[0] * 10))
    ros_node.spin_until(lambda: latest().get("refused", {}).get("bad_map") == 1, what="the bad map refused")
    # a new map: an obstacle on cell (2, 1), next to the start -> a rebuilt world
    occupancy = load_map_file(tmp_path / "m.yaml").data.copy()
    occupancy[2:4, 4:6] = 100
    pub_map.publish(grid_message(tmp_path / "m.yaml", data=occupancy.ravel().tolist()))
    ros_node.spin_until(lambda: latest().get("map", {}).get("used") == 2, what="the second map")
    reward.publish(String(data="carpet_ok"))
    ros_node.spin_until(lambda: sum(json.loads(m.data)["event"] == "end" for m in episodes) == 2,
                        what="an episode on the new map")
    cells = [world.frame.point_to_grid(p.position.x, p.position.y) for p in trajectories[-1].poses]
    assert (2, 1) not in [(math.floor(u), math.floor(v)) for u, v in cells]
    assert planner.popen.poll() is None
    assert planner.stop() == 0
    out, err = planner.output()
    assert "Traceback" not in out + err
    assert sum("no map received" in line for line in (out + err).splitlines()) == 1  # logged once


@pytest.mark.parametrize("pose_type", ["pose", "odometry"])
def test_observer_node_on_a_live_map(ros_node, ros_processes, tmp_path: Path, pose_type: str) -> None:
    """The observer waits for the map (poses refused, counted), then reads poses placed by the map's origin:
    PoseStamped over reliable QoS (served by the executor), and a robot's best-effort odometry (taken on the
    observer's own thread, the live map on its executor, under the same lock)."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    robot = pose_type == "odometry"
    msg_type = Odometry if robot else PoseStamped
    world_path = office_like(tmp_path)
    world = load_world(world_path)
    observer = ros_processes.start("pedirl-observer", ros_args=[
        "-r", f"__ns:={NS}", "-p", f"world:={world_path}", "-p", f"map_topic:={NS}/map",
        *(["-p", "pose_type:=odometry", "-p", "pose_qos:=best_effort"] if robot else [])])
    pub_map = ros_node.node.create_publisher(OccupancyGrid, f"{NS}/map", LATCHED)
    pub_pose = ros_node.node.create_publisher(
        msg_type, f"{NS}/pose", QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT) if robot else STREAM)
    estimates = ros_node.collect(String, f"{NS}/estimate", STREAM)
    status = ros_node.collect(String, f"{NS}/status", STATUS)
    ros_node.wait_subscribers(pub_pose)
    ros_node.wait_subscribers(pub_map)
    ros_node.wait_matched(f"{NS}/status")

    def latest() -> dict:
        return json.loads(status[-1].data) if status else {}

    def pose(cell: tuple[int, int], sec: int):
        msg = msg_type()
        msg.header.frame_id = "map"
        msg.header.stamp.sec = sec
        at = msg.pose.pose if robot else msg.pose
        at.position.x, at.position.y = world.frame.cell_center(cell)
        at.orientation.w = 1.0
        return msg

    def no_map_refused() -> bool:  # best effort: a robot streams, so does this test until one is counted
        pub_pose.publish(pose((1, 1), 1))
        ros_node.spin_for(0.1)
        return latest().get("refused", {}).get("no_map", 0) >= 1

    if robot:
        ros_node.spin_until(no_map_refused, what="a no_map refusal")
    else:
        pub_pose.publish(pose((1, 1), 1))
        ros_node.spin_until(lambda: latest().get("refused", {}).get("no_map") == 1, what="a no_map refusal")
    pub_map.publish(grid_message(tmp_path / "m.yaml"))
    ros_node.spin_until(lambda: latest().get("map", {}).get("used") == 1, what="the map")
    assert latest()["config"]["grid_origin"] == [-1.0, 2.0, 0.0]
    path = [(1, 1), (1, 2), (2, 2), (3, 2), (4, 2), (4, 1)]
    for k, cell in enumerate(path):
        for repeat in range(3 if robot else 1):  # a robot dwells: three positions per cell, 50 ms apart
            pub_pose.publish(pose(cell, 10 + 3 * k + repeat))
            ros_node.spin_for(0.05)
    ros_node.spin_until(lambda: estimates and json.loads(estimates[-1].data).get("ended"), what="the dock")
    got = [json.loads(m.data) for m in estimates]
    assert [e["cell"] for e in got] == [list(c) for c in path[1:]] and {e["source"] for e in got} == {"robot"}
    assert observer.popen.poll() is None
    assert observer.stop() == 0
    assert "Traceback" not in "".join(observer.output())
