"""Careless parameters and poisoned latched topics against the running planner and observer: rejected with
the reason, refused requests counted with the reason on `status` and `/diagnostics`, the parameter service
answering while a model is built, the nodes alive throughout; start-up configurations the world cannot
serve exit with one line."""

from __future__ import annotations

import json

import pytest

pytestmark = pytest.mark.ros
rclpy = pytest.importorskip("rclpy", reason="the ROS tests need the ros extra (pip install -e '.[ros]')")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.parameter_client import AsyncParameterClient  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from support.qos import LATCHED, STATUS, STREAM  # noqa: E402

NS = "/pa"


def _client(ros_node, name: str) -> AsyncParameterClient:
    client = AsyncParameterClient(ros_node.node, name)
    ros_node.spin_until(client.services_are_ready, what=f"the parameter services of {name}")
    return client


def _set(ros_node, client: AsyncParameterClient, **values):
    """Set several parameters at once (one callback sees them together); the results."""
    future = client.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
    ros_node.spin_until(future.done, what=f"setting {values}")
    return future.result().result


def _latest(statuses: list[String]) -> dict:
    return json.loads(statuses[-1].data) if statuses else {}


def test_planner_parameters_validated_together_and_requests_over_budget_refused(ros_node, ros_processes) -> None:
    planner = ros_processes.start("pedirl-planner", ros_args=["-r", f"__ns:={NS}", "-p", "step_period:=0.01",
                                                             "-p", "planner:=exact"])
    statuses = ros_node.collect(String, f"{NS}/status", STATUS)
    arrays = ros_node.collect(DiagnosticArray, "/diagnostics", STREAM)
    episodes = ros_node.collect(String, f"{NS}/episode", STREAM)
    reward = ros_node.node.create_publisher(String, f"{NS}/reward", STREAM)
    ros_node.wait_subscribers(reward)
    ros_node.wait_matched(f"{NS}/episode")
    client = _client(ros_node, f"{NS}/planner")

    # the cases: each answered successful=True before, then the next reward killed the node
    for values, reason in (
        ({"l_max": 1}, "the shortest path from the start to an absorbing cell of world exp2 is 5 actions"),
        ({"p_min": 0.5}, "has probability 0.0283 under its best hypothesis, not above p_min"),
        ({"l_max": 40, "p_min": 0.0}, "over the budget of 512 MiB"),
    ):
        result = _set(ros_node, client, **values)
        assert not result.successful and reason in result.reason, (values, result.reason)

    # within a thousandfold of the budget the enumeration decides: accepted, then refused while built
    assert _set(ros_node, client, l_max=17, p_min=1e-7, max_model_mb=8.0).successful
    reward.publish(String(data="oxo"))
    ros_node.spin_until(lambda: _latest(statuses).get("refused", {}).get("unservable") == 1,
                        what="the over-budget request refused")
    status = _latest(statuses)
    assert status["level"] == "WARN" and "reached the budget" in status["last_refusal"]
    assert "reached the budget" in status["message"]
    ros_node.spin_until(lambda: any(s.name == f"{NS}/planner" and "reached the budget" in s.message
                                    for a in arrays for s in a.status), what="the reason on /diagnostics")
    assert planner.popen.poll() is None

    # a model that takes a while: the parameter service answers while it is being built
    assert _set(ros_node, client, max_model_mb=1024.0).successful
    reward.publish(String(data="oxo"))
    ros_node.spin_until(lambda: (_latest(statuses).get("planning") or {}).get("l_max") == 17,
                        what="the planner to start building the l_max=17 model")
    future = client.get_parameters(["l_max"])
    ros_node.spin_until(future.done, what="the parameter service while the model is built")
    answered_before_start = not any(json.loads(m.data)["event"] == "start" for m in episodes)
    assert future.result().values[0].integer_value == 17
    ros_node.spin_until(lambda: any(json.loads(m.data)["event"] == "end" for m in episodes), 120.0,
                        what="the episode of the l_max=17 model")
    end = [json.loads(m.data) for m in episodes if json.loads(m.data)["event"] == "end"][-1]
    start = [json.loads(m.data) for m in episodes if json.loads(m.data)["event"] == "start"][-1]
    assert end["hypothesis"] == "oxo" and "hypothesis" not in start  # the truth only once it cannot bias
    assert answered_before_start, "the parameter service waited for the model"
    assert planner.stop() == 0
    _, err = planner.output()
    assert "Traceback" not in err and "MemoryError" not in err


@pytest.mark.parametrize(("script", "args", "needle"), [
    ("pedirl-planner", ["-p", "planner:=exact", "-p", "l_max:=3"], "shortest path to an absorbing cell"),
    ("pedirl-planner", ["-p", "planner:=exact", "-p", "l_max:=40", "-p", "p_min:=0.0"], "over the budget"),
    ("pedirl-planner", ["-p", "planner:=exact", "-p", "p_min:=0.5"], "not above p_min"),
    ("pedirl-observer", ["-p", "model:=pragmatic", "-p", "l_max:=40", "-p", "p_min:=0.0"], "over the budget"),
])
def test_start_up_configurations_the_world_cannot_serve(ros_processes, script: str, args: list[str],
                                                        needle: str) -> None:
    proc = ros_processes.start(script, ros_args=args)
    assert proc.wait() == 2
    _, err = proc.output()
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], err
    assert "Traceback" not in err and "MemoryError" not in err


def test_latched_poison_on_hypotheses_and_a_later_observer(ros_node, ros_processes) -> None:
    """`{"hypotheses": [NaN]}` published once, latched, used to kill every observer started afterwards."""
    pub = ros_node.node.create_publisher(String, f"{NS}/hypotheses", LATCHED)
    pub.publish(String(data='{"hypotheses": [NaN]}'))
    statuses = ros_node.collect(String, f"{NS}/status", STATUS)
    observer = ros_processes.start("pedirl-observer", ros_args=["-r", f"__ns:={NS}"])
    ros_node.spin_until(lambda: _latest(statuses).get("refused", {}).get("bad_hypotheses") == 1,
                        what="the poisoned hypotheses refused")
    ros_node.spin_for(1.0)  # a few status and diagnostics rounds
    assert observer.popen.poll() is None
    client = _client(ros_node, f"{NS}/observer")
    future = client.get_parameters(["model"])
    ros_node.spin_until(future.done, what="the observer's parameter service")
    assert future.result().values[0].string_value == "literal"
    assert _latest(statuses)["planner_hypotheses"] is None
    assert observer.stop() == 0
    assert "Traceback" not in observer.output()[1]
