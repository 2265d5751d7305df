"""One source of the model's defaults and ranges (core.params.DEFAULT_PARAMS, NODE_RANGES, core.limits):
the command line's options, MLIRL's options, the observer's configuration and the nodes' parameter
declarations all read them; `plan --json` names lambda once."""

from __future__ import annotations

import argparse
import json

import pytest

from pedirl_ros.cli.main import main as pedirl
from pedirl_ros.cli.mlirl import add_arguments as mlirl_arguments
from pedirl_ros.cli.options import add_model_arguments
from pedirl_ros.core.limits import LIMITS
from pedirl_ros.core.observation import ObserverConfig
from pedirl_ros.core.params import DEFAULT_PARAMS, NODE_RANGES, MLIRLOptions, ModelParams


def test_the_defaults_are_the_model_params() -> None:
    parser = argparse.ArgumentParser()
    add_model_arguments(parser)
    args = parser.parse_args([])
    for field in ("temperature", "alpha", "l_max", "p_min", "discount", "observing", "max_model_mb"):
        assert getattr(args, field) == getattr(DEFAULT_PARAMS, field) == getattr(ModelParams(), field), field
    assert f"(default {DEFAULT_PARAMS.temperature:g})" in parser.format_help()
    config = ObserverConfig()
    assert (config.temperature, config.alpha, config.l_max, config.p_min) == (
        DEFAULT_PARAMS.temperature, DEFAULT_PARAMS.alpha, DEFAULT_PARAMS.l_max, DEFAULT_PARAMS.p_min)
    mlirl_parser = argparse.ArgumentParser()
    mlirl_arguments(mlirl_parser)
    margs = mlirl_parser.parse_args(["demos.jsonl"])
    options = MLIRLOptions()
    assert options.temperature == DEFAULT_PARAMS.temperature
    assert (margs.temperature, margs.bound, margs.restarts, margs.backup) == (
        options.temperature, options.weight_bound, options.restarts, options.backup)
    assert NODE_RANGES["l_max"] == (1, LIMITS.l_max)
    for name, field in (("lambda", "temperature"), ("alpha", "alpha"), ("l_max", "l_max"), ("p_min", "p_min")):
        low, high = NODE_RANGES[name]
        assert low <= getattr(DEFAULT_PARAMS, field) <= high, name


def test_plan_json_names_lambda_once(capsys) -> None:
    assert pedirl(["plan", "--reward", "ooo", "--lambda", "0.7", "--lmax", "5", "--top", "1", "--json"]) == 0
    params = json.loads(capsys.readouterr().out)["params"]
    assert params["lambda"] == 0.7 and "temperature" not in params


@pytest.mark.ros
def test_the_nodes_declare_the_defaults_and_ranges(ros_env) -> None:
    rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")
    from pedirl_ros.nodes.observer import ObserverNode
    from pedirl_ros.nodes.planner import PlannerNode

    fields = {"lambda": "temperature", "alpha": "alpha", "l_max": "l_max", "p_min": "p_min"}
    with rclpy.init():
        for factory in (PlannerNode, ObserverNode):
            node = factory()
            try:
                described = dict(zip(fields, node.describe_parameters(list(fields)), strict=True))
                for name, field in fields.items():
                    assert node.get_parameter(name).value == getattr(DEFAULT_PARAMS, field), (factory, name)
                    d = described[name]
                    got = d.floating_point_range or d.integer_range
                    assert (got[0].from_value, got[0].to_value) == NODE_RANGES[name], (factory, name)
            finally:
                node.destroy_node()
