"""`pedirl-demo` end to end: five processes, a recording, and a summary that matches the core."""

from __future__ import annotations

import itertools
import json
import math
import re

import numpy as np
import pytest

from pedirl_ros.core.legibility import steps_to_threshold
from pedirl_ros.core.observer import batch_log_posterior
from pedirl_ros.core.planning import doing_log_policy, value_iteration
from pedirl_ros.core.showing import log_prior_from
from pedirl_ros.core.world import load_world

pytestmark = pytest.mark.ros
pytest.importorskip("rclpy", reason="the demo needs the ros extra (pip install -e '.[ros]')")


def _recorded_paths(path, health: set[str] | None = None) -> dict[str, list[tuple[str, list[tuple[int, int]]]]]:
    """Per namespace: (true hypothesis, cells) of each episode, rebuilt from the recording with rosbags;
    `health` receives the node names of the statuses recorded on /diagnostics."""
    import json

    from rosbags.highlevel import AnyReader

    rewards: dict[str, list[str]] = {}
    events: dict[str, list[tuple[int, dict]]] = {}
    poses: dict[str, list[tuple[int, tuple[int, int]]]] = {}
    with AnyReader([path]) as reader:
        for conn, stamp, raw in reader.messages():
            ns, _, name = conn.topic.strip("/").rpartition("/")
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/diagnostics" and health is not None:
                health.update(status.name for status in msg.status)
            elif name == "reward":
                rewards.setdefault(ns, []).append(msg.data)
            elif name == "episode":
                events.setdefault(ns, []).append((stamp, json.loads(msg.data)))
            elif name == "pose":
                cell = (math.floor(msg.pose.position.x), math.floor(msg.pose.position.y))
                poses.setdefault(ns, []).append((stamp, cell))
    out: dict[str, list] = {}
    for ns, ns_events in events.items():
        starts = [(t, e) for t, e in ns_events if e["event"] == "start"]
        ends = [t for t, e in ns_events if e["event"] == "end"]
        for (t_start, start), t_end in zip(starts, ends, strict=True):
            cells = [c for t, c in poses[ns] if t_start <= t <= t_end]
            assert len(cells) == start["n_steps"] + 1
            out.setdefault(ns, []).append((rewards[ns][start["request"] - 1], cells))
    return out


def _exact_name_decode_everything(path) -> dict[str, int]:
    """Parse every schema with exact-name type lookup (as Foxglove and PlotJuggler do) and decode every
    message with it; returns topic -> messages decoded. Poses are checked against mcap_ros2's decoding."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from support.rosmsg_exact import decode, parse_schema

    decoded: dict[str, int] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        parsed = {sid: parse_schema(s.name, s.data.decode()) for sid, s in reader.get_summary().schemas.items()}
        for schema, channel, message, ros_msg in reader.iter_decoded_messages():
            fields, left = decode(parsed[schema.id], schema.name, message.data)
            assert 0 <= left < 4, (channel.topic, left)  # all bytes read, at most the final padding left
            if schema.name == "geometry_msgs/msg/PoseStamped":
                assert fields["pose"]["position"]["x"] == ros_msg.pose.position.x
                assert fields["header"]["frame_id"] == ros_msg.header.frame_id
            decoded[channel.topic] = decoded.get(channel.topic, 0) + 1
    return decoded


def test_demo_runs_end_to_end_and_reports_the_core_posterior(ros_env, ros_processes, tmp_path) -> None:
    world = load_world("exp2")
    out = tmp_path / "run"
    demo = ros_processes.start("pedirl-demo", "--output", str(out), "--step-period", "0.01",
                               "--domain-id", str(ros_env.domain_id))
    assert demo.wait(timeout=300) == 0, demo.output()
    stdout, _stderr = demo.output()
    bag = out / "demo.mcap"
    assert bag.is_file() and f"recording: {bag}" in stdout
    progress = re.findall(r"^\[\s*(\d+)/16\] (showing|doing)\s+(\w+): (\d+) steps", stdout, flags=re.M)
    assert sorted(int(p[0]) for p in progress) == list(range(1, 17))

    log_pi = doing_log_policy(value_iteration(world), 1.0)  # the demo's lambda
    log_prior = log_prior_from(None, world.n_hypotheses)
    layout = json.loads((out / "demo.foxglove.json").read_text())
    for ns in ("show", "do"):
        labels = [p["label"] for p in layout["configById"][f"Plot!pedirl_{ns}_belief"]["paths"]]
        assert labels == list(world.hypotheses)
    decoded = _exact_name_decode_everything(bag)
    assert {f"/{ns}/{leaf}" for ns in ("show", "do") for leaf in ("pose", "trajectory", "world_markers", "belief",
                                                                  "status")} <= set(decoded)
    assert decoded["/diagnostics"] >= 1
    health: set[str] = set()
    paths = _recorded_paths(bag, health)
    assert health == {"/show/planner", "/show/observer", "/do/planner", "/do/observer", "/recorder"}
    assert {ns: [h for h, _ in eps] for ns, eps in paths.items()} == {
        "show": list(world.hypotheses), "do": list(world.hypotheses)}
    table = {line.split()[0]: line.split() for line in stdout.splitlines() if line.split()
             and line.split()[0] in world.hypotheses and "steps" not in line}
    assert set(table) == set(world.hypotheses)
    finals: dict[str, list[tuple[float, bool]]] = {}
    for column, ns in ((1, "show"), (4, "do")):
        for truth, cells in paths[ns]:
            h = world.hypothesis_index(truth)
            states = np.array([world.state(c) for c in cells])
            actions = np.array([world.action_between(int(a), int(b)) for a, b in itertools.pairwise(states)])
            p_true = [float(np.exp(batch_log_posterior(log_pi, states[:t], actions[:t], log_prior))[h])
                      for t in range(1, len(states))]
            row = table[truth]
            assert int(row[column]) == len(actions)
            assert float(row[column + 1]) == pytest.approx(p_true[-1], abs=6e-4)  # printed with 3 decimals
            first = steps_to_threshold(np.array(p_true), 0.8)
            assert row[column + 2] == ("never" if first is None else str(first))
            post = np.exp(batch_log_posterior(log_pi, states[:-1], actions, log_prior))
            finals.setdefault(ns, []).append((p_true[-1], int(np.argmax(post)) == h))
    # the last line is the verdict, recomputed here from the recorded paths
    last = stdout.strip().splitlines()[-1]
    expected = [f"{mode} mean final P(true) {np.mean([p for p, _ in finals[ns]]):.3f}, best guess right "
                f"{sum(r for _, r in finals[ns])}/8" for ns, mode in (("show", "showing"), ("do", "doing"))]
    assert last == f"verdict: {'; '.join(expected)} (literal observer; lambda 1, alpha 1, l_max 11)", last
    # the effect the demo exists for, at its parameters: showing is read right more often and more surely
    assert np.mean([p for p, _ in finals["show"]]) > np.mean([p for p, _ in finals["do"]]) + 0.3
    assert sum(r for _, r in finals["show"]) > sum(r for _, r in finals["do"])
    assert (out / "log").is_dir()


def test_demo_bad_world_is_one_line_exit_2(ros_env, ros_processes) -> None:
    demo = ros_processes.start("pedirl-demo", "--world", "no_such_world", "--domain-id", str(ros_env.domain_id))
    assert demo.wait() == 2
    _, err = demo.output()
    assert err.strip().startswith("pedirl-demo: error: unknown world 'no_such_world'")
    assert len(err.strip().splitlines()) == 1
