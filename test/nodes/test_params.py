"""The shipped parameter files (config/params/): the nodes start with `--params-file` and take the values;
the files agree with the demo's own options and with the paper's parameters of `pedirl reproduce exp2`."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from pedirl_ros.analysis.reproduce import EXP2_PARAMS
from pedirl_ros.demo import CONDITIONS, parse_args

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / "config" / "params"


def _load(name: str) -> dict:
    return yaml.safe_load((PARAMS / name).read_text())


def test_every_file_is_ros_parameter_yaml() -> None:
    for path in sorted(PARAMS.glob("*.yaml")):
        data = yaml.safe_load(path.read_text())
        assert "/**" in data, path.name
        assert all(set(entry) == {"ros__parameters"} for entry in data.values()), path.name


def test_demo_file_is_what_the_demo_passes() -> None:
    """demo.yaml and `pedirl-demo` with no options give the nodes the same values."""
    args = parse_args([])
    common = _load("demo.yaml")["/**"]["ros__parameters"]
    assert common == {"world": args.world, "lambda": args.temperature, "alpha": args.alpha, "l_max": args.l_max,
                      "selection": args.selection, "seed": args.seed, "step_period": args.step_period}
    for ns, mode in CONDITIONS:
        assert _load("demo.yaml")[f"/{ns}/planner"]["ros__parameters"] == {"mode": mode}


def test_paper_file_is_the_papers_experiment_2() -> None:
    common = _load("paper.yaml")["/**"]["ros__parameters"]
    assert (common["lambda"], common["alpha"], common["l_max"], common["p_min"]) == (
        EXP2_PARAMS.temperature, EXP2_PARAMS.alpha, EXP2_PARAMS.l_max, EXP2_PARAMS.p_min)


def _get_parameters(ros_node, node_name: str, names: list[str]) -> dict:
    from rclpy.parameter import parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    client = AsyncParameterClient(ros_node.node, node_name)
    ros_node.spin_until(lambda: client.services_are_ready(), what=f"the parameter services of {node_name}")
    future = client.get_parameters(names)
    ros_node.spin_until(future.done, what=f"the parameters of {node_name}")
    return {n: parameter_value_to_python(v) for n, v in zip(names, future.result().values, strict=True)}


@pytest.mark.ros
@pytest.mark.parametrize(("params_file", "namespace"), [("demo.yaml", "do"), ("paper.yaml", "show")])
def test_planner_takes_its_params_file(ros_node, ros_processes, params_file: str, namespace: str) -> None:
    pytest.importorskip("rclpy")
    planner = ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:=/{namespace}",
                                                              "--params-file", str(PARAMS / params_file)])
    data = _load(params_file)
    expected = data["/**"]["ros__parameters"] | data[f"/{namespace}/planner"]["ros__parameters"]
    got = _get_parameters(ros_node, f"/{namespace}/planner", sorted(expected))
    assert got == expected
    assert planner.stop() == 0


@pytest.mark.ros
def test_observer_and_recorder_take_the_robot_file(ros_node, ros_processes, tmp_path: Path) -> None:
    pytest.importorskip("rclpy")
    from std_msgs.msg import String
    from support.qos import LATCHED

    status = ros_node.collect(String, "/robot/status", LATCHED)
    robot = ["-r", "__ns:=/robot", "--params-file", str(PARAMS / "robot.yaml")]
    observer = ros_processes.start("pedirl-observer", ros_args=robot)
    recorder = ros_processes.start("pedirl-recorder", ros_args=robot, cwd=tmp_path)
    ros_node.spin_until(lambda: status, what="the observer's status")
    config = json.loads(status[-1].data)["config"]
    values = _load("robot.yaml")["/**"]["ros__parameters"]
    keys = ("world", "frame_id", "pose_type", "pose_qos", "lambda")
    assert {k: config[k] for k in keys} == {k: values[k] for k in keys}
    ros_node.spin_until(lambda: list((tmp_path / "runs").glob("pedirl_*.mcap")), what="the recording in runs/")
    assert observer.stop() == 0 and recorder.stop() == 0


@pytest.mark.parametrize("script", ["pedirl-planner", "pedirl-observer", "pedirl-recorder"])
def test_a_params_file_that_cannot_be_read_is_one_error_line_and_exit_2(ros_processes, tmp_path: Path,
                                                                       script: str) -> None:
    """A typo in the path, a folder, or YAML rcl cannot parse: exit 2 and our one `error:` line, no traceback
    (rcl may print its own log line first for the malformed file)."""
    malformed = tmp_path / "malformed.yaml"
    malformed.write_text("garbage: [\n")
    cases = [(tmp_path / "missing.yaml", "no such file"), (tmp_path, "not a file"),
             (malformed, "Couldn't parse params file")]
    for path, message in cases:
        proc = ros_processes.start(script, ros_args=["--params-file", str(path)])
        assert proc.wait(60) == 2, proc.output()
        _out, err = proc.output()
        ours = [line for line in err.splitlines() if ": error: " in line]
        assert len(ours) == 1 and message in ours[0], err
        assert "Traceback" not in err and "at /" not in ours[0]
        if message != "Couldn't parse params file":
            assert err.strip() == ours[0]
