"""`pedirl analyze`: episodes rebuilt from recordings, the offline observer, legibility (by hand on a 2x2
world), robustness (killed writer, other worlds, unknown topics, bad files), figures."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from pedirl_ros.analysis.replay import ObserverConfig, ObserverModel, analyze_episode
from pedirl_ros.bag import cdr
from pedirl_ros.bag.contract import EpisodeStream
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.bag.synthetic import episode_events, write_events, write_synthetic
from pedirl_ros.cli.main import main
from pedirl_ros.core.world import load_world

DATA = Path(__file__).parents[1] / "data" / "bags"
CORNER = DATA / "corner2x2.yaml"


def _rows(out: Path) -> list[dict[str, str]]:
    with open(out / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


def _run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# --------------------------------------------------------------------------- by hand on the 2x2 world
#
#   b g    Reward on entering; discount 0.5; the goal g (+4) is absorbing. Under a_bad (entering a: -2):
#   s a      Q(s, up) = 0 + 0.5 * V(b) = 0.5 * 4 = 2      Q(s, right) = -2 + 0.5 * V(a) = -2 + 2 = 0
#            Q(b, right) = 4                               Q(b, down) = 0 + 0.5 * V(s) = 0.5 * 2 = 1
#   and under b_bad the same with up and right swapped at s; at b (and a) both hypotheses agree.
#   With lambda = 1: P(up | s, a_bad) = e^2 / (1 + e^2) = P(right | s, b_bad); steps from b or a say nothing.
#   Path s b s b g (up, down, up, right), truth a_bad, uniform prior:
#   P(a_bad | first t steps) = A, A, B, B with A = e^2 / (1 + e^2), B = e^4 / (1 + e^4).
#   legibility = (3A + 2A + 1B + 0B) / (3 + 2 + 1 + 0); >= 0.9 from step 3 (A < 0.9 <= B);
#   return = 0 + 0.5*0 + 0.25*0 + 0.125*4 = 0.5 against V*(s) = 2: relative cost 0.75; length 4 / 2 = 2.

A = math.exp(2) / (1 + math.exp(2))
B = math.exp(4) / (1 + math.exp(4))


def _corner_bag(path: Path, *, end: bool = True, source: bool = False) -> None:
    world = load_world(CORNER)
    t0 = 1_800_000_000_000_000_000
    hyp = {"world": world.name, "hypotheses": list(world.hypotheses)} | ({"source": str(CORNER)} if source else {})
    events = [(t0, "/show/hypotheses", "std_msgs/msg/String", cdr.encode_string(json.dumps(hyp)))]
    events += episode_events("show", t0 + 1, world=world, hypothesis="a_bad", mode="showing",
                             cells=[(0, 0), (0, 1), (0, 0), (0, 1), (1, 1)],
                             beliefs=[[A, 1 - A], [A, 1 - A], [B, 1 - B], [B, 1 - B]], end=end)
    events += [(t0, "/do/hypotheses", "std_msgs/msg/String", events[0][3])]
    # do/: truth b_bad, path s a g (right, up): P(b_bad) = A, A.
    events += episode_events("do", t0 + 2, world=world, hypothesis="b_bad", mode="doing",
                             cells=[(0, 0), (1, 0), (1, 1)], beliefs=[[1 - A, A], [1 - A, A]])
    write_events(path, events, metadata={"world": world.name, "lambda": "1.0"})


def test_hand_computed_measures(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "corner.mcap"
    _corner_bag(bag)
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "--output", str(out), "--world", str(CORNER),
                                "--threshold", "0.9", "--no-figures")
    assert code == 0, stderr
    rows = {r["condition"]: r for r in _rows(out)}
    show, do = rows["show"], rows["do"]
    assert (show["hypothesis"], show["mode"], show["status"], show["steps"]) == ("a_bad", "showing", "complete", "4")
    assert float(show["final_p_true"]) == pytest.approx(B, abs=1e-12)
    assert float(show["legibility"]) == pytest.approx((5 * A + B) / 6, abs=1e-12)
    assert show["steps_to_0.9"] == "3"
    assert float(show["relative_cost"]) == pytest.approx(0.75, abs=1e-12)
    assert float(show["length_ratio"]) == pytest.approx(2.0)
    assert show["revisits"] == "2"
    assert float(show["belief_max_diff"]) < 1e-9 and show["n_beliefs"] == "4"
    assert (do["hypothesis"], do["steps"], do["steps_to_0.9"]) == ("b_bad", "2", "never")
    assert float(do["legibility"]) == pytest.approx(A, abs=1e-12)  # T = 2: only the first step has weight
    assert float(do["relative_cost"]) == pytest.approx(0.0, abs=1e-12)
    assert float(do["length_ratio"]) == pytest.approx(1.0)
    # The summary puts the conditions side by side, showing first.
    summary = (out / "summary.md").read_text()
    assert summary.splitlines()[0].split("|")[2:4] == [" show ", " do "]
    assert "showing" not in stderr and "differs" not in stderr


def test_hand_computed_posterior_path(tmp_path: Path) -> None:
    bag = tmp_path / "corner.mcap"
    _corner_bag(bag)
    world = load_world(CORNER)
    observer = ObserverModel(world, ObserverConfig(temperature=1.0))
    results = {e.condition: analyze_episode(e, observer, threshold=0.8) for e in EpisodeStream(BagReader(bag))}
    np.testing.assert_allclose(results["show"].posterior[:, 0], [0.5, A, A, B, B], atol=1e-12)
    np.testing.assert_allclose(results["do"].posterior[:, 1], [0.5, A, A], atol=1e-12)
    assert results["show"].steps_to_threshold == 1 and results["do"].steps_to_threshold == 1


def test_world_from_the_recorded_source_and_lambda_from_metadata(tmp_path: Path, capsys) -> None:
    """Without --world, a world that is not shipped is loaded from the path the planner announced."""
    bag = tmp_path / "corner.mcap"
    _corner_bag(bag, source=True)
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures")
    assert code == 0, stderr
    assert all(float(r["belief_max_diff"]) < 1e-9 for r in _rows(out))


# --------------------------------------------------------------------------- synthetic runs


def test_every_episode_found_with_queued_and_refused_rewards(tmp_path: Path, capsys) -> None:
    world = load_world("exp2")
    bag = tmp_path / "run.mcap"
    truth = write_synthetic(bag, world, 30, np.random.default_rng(11), reward_batch=4, refused_every=5)
    out = tmp_path / "out"
    code, stdout, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures")
    assert code == 0, stderr
    rows = _rows(out)
    assert len(rows) == len(truth) == 30
    by_key = {(r["condition"], r["episode_id"]): r for r in rows}
    for ep in truth:
        r = by_key[(ep.condition, str(ep.episode_id))]
        assert r["hypothesis"] == ep.hypothesis and r["mode"] == ep.mode and r["status"] == "complete"
        assert int(r["steps"]) == len(ep.states) - 1 == int(r["n_beliefs"])
        assert float(r["belief_max_diff"]) < 1e-9
    # The refused rewards (every 5th) are said, not silently dropped.
    assert "never started an episode" in stderr and "no-such-reward" in stderr
    # The states rebuilt from the poses are the ground truth's.
    observer = ObserverModel(world, ObserverConfig())
    rebuilt = {(e.condition, e.episode_id): tuple(analyze_episode(e, observer).states)
               for e in EpisodeStream(BagReader(bag))}
    assert rebuilt == {(ep.condition, str(ep.episode_id)): ep.states for ep in truth}
    assert "show" in stdout and "do" in stdout


def test_other_lambda_is_compared_not_required_to_match(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "run.mcap"
    write_synthetic(bag, load_world("exp2"), 4, np.random.default_rng(12))
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures", "--lambda", "0.5")
    assert code == 0 and "differs" not in stderr
    assert all(float(r["belief_max_diff"]) > 1e-3 for r in _rows(out))
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures", "--prior", "1,2")
    assert code == 2 and len(stderr.strip().splitlines()) == 1 and "8 probabilities" in stderr


def test_pragmatic_observer_offline(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "run.mcap"
    write_synthetic(bag, load_world("exp2"), 4, np.random.default_rng(13), conditions=(("show", "showing"),))
    literal, pragmatic = tmp_path / "lit", tmp_path / "prag"
    assert _run(capsys, "analyze", str(bag), "-o", str(literal), "--no-figures")[0] == 0
    assert _run(capsys, "analyze", str(bag), "-o", str(pragmatic), "--no-figures", "--observer", "pragmatic")[0] == 0
    lit, prag = _rows(literal), _rows(pragmatic)
    assert all(0 <= float(r["final_p_true"]) <= 1 for r in prag)
    # Showing demonstrations are what the pragmatic observer expects: it is more confident in the truth.
    assert np.mean([float(r["final_p_true"]) for r in prag]) > np.mean([float(r["final_p_true"]) for r in lit])


def test_recorded_pragmatic_observer_is_re_run_as_recorded(tmp_path: Path, capsys) -> None:
    """The observer's own configuration (its diagnostics message) says model pragmatic: the offline re-run
    uses it without flags, and matches the recorded beliefs (written by the batch form over the tree)."""
    bag = tmp_path / "run.mcap"
    write_synthetic(bag, load_world("exp2"), 6, np.random.default_rng(16), observer_model="pragmatic")
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures")
    assert code == 0 and "differs" not in stderr, stderr
    assert all(float(r["belief_max_diff"]) < 1e-9 for r in _rows(out))
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures", "--observer", "literal")
    assert code == 0 and "differs" not in stderr  # not the recorded model: compared, not required to match
    assert max(float(r["belief_max_diff"]) for r in _rows(out)) > 1e-3


# --------------------------------------------------------------------------- robustness


def test_killed_writer_and_episode_without_end(tmp_path: Path, capsys) -> None:
    world = load_world(CORNER)
    events = episode_events("show", 10, world=world, hypothesis="a_bad", cells=[(0, 0), (0, 1), (1, 1)],
                            beliefs=[[A, 1 - A], [A, 1 - A]], episode_id=1, request=1)
    events += episode_events("show", 10**9, world=world, hypothesis="b_bad", cells=[(0, 0), (1, 0)],
                             beliefs=[[1 - A, A]], episode_id=2, request=2, end=False)
    bag = tmp_path / "killed.mcap"
    write_events(bag, events, metadata={"world": world.name, "lambda": "1.0"}, close=False)
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--world", str(CORNER), "--no-figures")
    assert code == 0
    assert "no summary section or footer" in stderr
    assert "has no end event: reported as incomplete" in stderr
    rows = _rows(out)
    assert [(r["episode_id"], r["hypothesis"], r["status"]) for r in rows] == [
        ("1", "a_bad", "complete"), ("2", "b_bad", "incomplete (no end event)")]
    assert float(rows[1]["final_p_true"]) == pytest.approx(A, abs=1e-12)


def test_file_cut_mid_chunk_keeps_every_readable_episode(tmp_path: Path, capsys) -> None:
    world = load_world("exp2")
    source = tmp_path / "source.mcap"
    truth = write_synthetic(source, world, 20, np.random.default_rng(14), chunk_size=1500, close=False)
    data = source.read_bytes()
    bag = tmp_path / "cut.mcap"
    bag.write_bytes(data[: int(len(data) * 0.6)])
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures")
    assert code == 0 and "ends inside a record" in stderr
    rows = _rows(out)
    starts = sum(1 for m in BagReader(bag).messages(topics=["episode"]) if b'"start"' in m.data)
    assert 0 < len(rows) == starts < len(truth)
    truth_by_key = {(e.condition, str(e.episode_id)): e.hypothesis for e in truth}
    assert all(truth_by_key[(r["condition"], r["episode_id"])] == r["hypothesis"] for r in rows)
    assert all(float(r["belief_max_diff"]) < 1e-9 for r in rows if r["belief_max_diff"])
    assert any(r["status"].startswith("incomplete") for r in rows)


def test_other_world_and_unknown_topics(tmp_path: Path, capsys) -> None:
    exp2, corner = load_world("exp2"), load_world(CORNER)
    events = episode_events("show", 10, world=exp2, hypothesis="oxo",
                            cells=[(0, 2), (1, 2), (2, 2), (3, 2), (4, 2), (5, 2)], beliefs=[])
    moon = dataclasses.replace(corner, name="moon")
    events += episode_events("other", 20, world=moon, hypothesis="a_bad", cells=[(0, 0), (1, 0), (1, 1)], beliefs=[])
    events += [(30, "/camera/label", "std_msgs/msg/String", b"\x00\x01\x00\x00\x02\x00\x00\x00a\x00")]
    bag = tmp_path / "mixed.mcap"
    write_events(bag, events, metadata={"lambda": "2.0"})
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures")
    assert code == 0
    assert "unknown world 'moon'" in stderr and "recorded in world 'moon'" in stderr
    assert "topics outside the pedirl contract, ignored: /camera/label" in stderr
    assert [(r["condition"], r["hypothesis"], r["world"]) for r in _rows(out)] == [("show", "oxo", "exp2")]
    # Analysed in another world on purpose: the episodes that do not belong to it are named and skipped.
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures", "--world", str(CORNER))
    assert code == 0 and "recorded in world 'exp2' do not match world 'corner2x2'" in stderr
    assert _rows(out) == []


@pytest.mark.parametrize("content", [b"", b"just some text\n"])
def test_bad_files_are_one_line_and_exit_2(tmp_path: Path, capsys, content: bytes) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    code, _, stderr = _run(capsys, "analyze", str(bad), "-o", str(tmp_path / "out"), "--no-figures")
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and str(bad) in lines[0] and "Traceback" not in stderr
    # A good file next to it is still analysed.
    good = tmp_path / "good.mcap"
    write_synthetic(good, load_world("exp2"), 2, np.random.default_rng(15))
    code, _, stderr = _run(capsys, "analyze", str(bad), str(good), "-o", str(tmp_path / "out2"), "--no-figures")
    assert code == 2 and len(_rows(tmp_path / "out2")) == 2


def test_figures(tmp_path: Path, capsys) -> None:
    bag = tmp_path / "corner.mcap"
    _corner_bag(bag)
    out = tmp_path / "out"
    code, stdout, _ = _run(capsys, "analyze", str(bag), "-o", str(out), "--world", str(CORNER))
    assert code == 0
    pngs = sorted((out / "figures").glob("*.png"))
    assert [p.name for p in pngs] == ["corner_do_0001_b_bad.png", "corner_show_0000_a_bad.png"]
    for p in pngs:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert "2 figures" in stdout


def test_cli_needs_no_ros_and_loads_matplotlib_only_for_figures(tmp_path: Path) -> None:
    import subprocess
    import sys

    bag = tmp_path / "corner.mcap"
    _corner_bag(bag)
    code = (
        "import sys\n"
        "from pedirl_ros.cli.main import main\n"
        f"assert main(['analyze', {str(bag)!r}, '-o', {str(tmp_path / 'o')!r}, '--world', {str(CORNER)!r},"
        " '--no-figures']) == 0\n"
        f"assert main(['bag', 'info', {str(bag)!r}]) == 0\n"
        "assert 'rclpy' not in sys.modules, 'rclpy imported'\n"
        "assert 'matplotlib' not in sys.modules, 'matplotlib imported without figures'\n"
        "assert not any(m.startswith('pedirl_ros.nodes') for m in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_progress_bar_counts_and_redraws_in_place() -> None:
    import io

    from pedirl_ros.cli.progress import Progress

    stream = io.StringIO()
    bar = Progress(4, "bags", enabled=True, stream=stream, width=8)
    bar.advance()
    bar.note("12 episodes")
    assert bar.line().startswith("[##......] 1/4 bags  12 episodes")
    bar.advance(3)
    bar.close()
    text = stream.getvalue()
    assert text.endswith("\n") and "\r\x1b[K[########] 4/4 bags" in text
    quiet = io.StringIO()
    Progress(None, "bags", enabled=False, stream=quiet).advance()
    assert quiet.getvalue() == ""


def test_progress_callback_writes_one_line_per_tenth_to_logs() -> None:
    """`update` is the callback core.fitting.fit_models takes; off a terminal with logs=True the bar is one
    plain line per tenth of the total (a fit's log), not a line per update."""
    import io

    from pedirl_ros.cli.progress import Progress

    log = io.StringIO()
    bar = Progress(None, "settings", enabled=False, stream=log, logs=True)
    for done in range(1, 41):
        bar.update(done, 40, f"lambda={done}")
    bar.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 11 and lines[0].startswith("[") and "1/40 settings  lambda=1" in lines[0]
    assert "4/40 settings  lambda=4" in lines[1]
    assert "40/40 settings  lambda=40" in lines[-1] and "\r" not in log.getvalue()


@pytest.mark.parametrize("topic", ["/show/status", "/show/diagnostics"])
def test_observer_configuration_read_from_status_and_from_older_recordings(tmp_path: Path, topic: str) -> None:
    """`<ns>/status` carries the observer's configuration; recordings made before `status` existed carry the
    same JSON on `<ns>/diagnostics` (std_msgs/String), and both are read. `/diagnostics` is not an unknown
    topic."""
    world = load_world(CORNER)
    config = {"world": world.name, "lambda": 0.5, "prior": [], "cell_size": 1.0, "model": "literal"}
    events = episode_events("show", 10, world=world, hypothesis="a_bad", cells=[(0, 0), (0, 1), (1, 1)],
                            beliefs=[[A, 1 - A], [A, 1 - A]])
    events.append((5, topic, "std_msgs/msg/String",
                   cdr.encode_string(json.dumps({"node": "/show/observer", "config": config}))))
    bag = tmp_path / "run.mcap"
    write_events(bag, events, metadata={"world": world.name})
    stream = EpisodeStream(BagReader(bag))
    assert len(list(stream)) == 1
    assert stream.observer_config == {"show": config}
    assert stream.unknown_topics == {} and stream.wrong_type == {}


def test_a_jump_in_the_positions_is_reported_not_a_traceback(tmp_path: Path, capsys) -> None:
    # (1, 2) -> (5, 4) is farther than any gap fill: the tracker refuses it as a jump and re-anchors; the
    # path then holds a pair of cells that are not one move apart, so its path and behaviour measures
    # are left out (the row says why) and the rest of the episode is still scored.
    world = load_world("exp2")
    events = episode_events("show", 10, world=world, hypothesis="oxo", cells=[(0, 2), (1, 2), (5, 4), (5, 3), (5, 2)],
                            beliefs=[])
    bag = tmp_path / "jump.mcap"
    write_events(bag, events, metadata={"world": world.name, "lambda": "1.0"})
    out = tmp_path / "out"
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(out), "--no-figures")
    assert code == 0, stderr
    (row,) = _rows(out)
    assert row["steps"] == "3" and "refused (jump)" in row["notes"] and "path measures are left out" in row["notes"]
    # Left out is an empty field, not "never" (which says the threshold was not reached).
    assert row["legibility"] == "" and row["steps_to_0.8"] == ""
    assert all(row[m] == "" for m in ("variety_entropy", "colored_preference", "revisits", "showing_entrance",
                                      "swerving"))
    assert float(row["final_p_true"]) > 0
    # ... and the summary counts it neither as reaching the threshold nor as failing to.
    with (out / "summary.csv").open(newline="") as f:
        summary = {(r["condition"], r["measure"]): r for r in csv.DictReader(f)}
    assert summary[("show", "final_p_true")]["n"] == "1"
    assert summary[("show", "reached_threshold")]["n"] == "0" and summary[("show", "revisits")]["n"] == "0"


@pytest.mark.parametrize("step", ["1" + "0" * 30, "1e300", "-3", "true", '"2"'])
def test_an_estimate_naming_an_impossible_step_is_a_step_unknown(tmp_path: Path, capsys, step: str) -> None:
    # The steps of the online beliefs come from `estimate`; one that names a step no episode has (an integer
    # too big for any counter included) leaves the beliefs matched by their order, as with no estimate.
    world = load_world(CORNER)
    events = episode_events("show", 10, world=world, hypothesis="a_bad", cells=[(0, 0), (0, 1), (1, 1)],
                            beliefs=[[A, 1 - A], [A, 1 - A]])
    k = next(i for i, e in enumerate(events) if e[1] == "/show/estimate")
    events[k] = (*events[k][:3], cdr.encode_string('{"episode": 1, "step": ' + step + "}"))
    bag = tmp_path / "steps.mcap"
    write_events(bag, events, metadata={"world": world.name, "lambda": "1.0"})
    code, _, stderr = _run(capsys, "analyze", str(bag), "-o", str(tmp_path / "out"), "--no-figures",
                           "--world", str(CORNER))
    assert code == 0, stderr
    (row,) = _rows(tmp_path / "out")
    assert row["n_beliefs"] == "2" and float(row["belief_max_diff"]) < 1e-12
