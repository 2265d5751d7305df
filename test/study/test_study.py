"""Study mode without a server: the study file, the design (assignment, Williams orders), the data store's
resume after a crash, the report, and a study made from a recording's episodes."""

from __future__ import annotations

import itertools
import json
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from support.study_support import EXAMPLE, make_study

from pedirl_ros.cli.main import main as pedirl
from pedirl_ros.core.errors import StudyError
from pedirl_ros.core.judgments import Judgment, read_judgments
from pedirl_ros.study.design import assign, trial_order, williams_square
from pedirl_ros.study.store import StudyStore, TrialRefused, write_snapshot
from pedirl_ros.study.studyfile import load_study


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 8])
def test_williams_square_is_balanced(n: int) -> None:
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for col in range(n):  # every symbol equally often in every position
        assert Counter(r[col] for r in rows) == Counter({s: len(rows) // n for s in range(n)})
    pairs = Counter((a, b) for r in rows for a, b in itertools.pairwise(r))
    if n > 1:  # every ordered pair adjacent equally often (first-order carry-over balance)
        assert set(pairs) == {(a, b) for a in range(n) for b in range(n) if a != b}
        assert len(set(pairs.values())) == 1


def test_example_study_loads(tmp_path: Path) -> None:
    study = load_study(EXAMPLE, data_dir=tmp_path)
    assert study.question == "feature" and study.features == ("orange", "purple", "cyan")
    assert [(c.name, c.told) for c in study.conditions] == [
        ("show-told-showing", "showing"), ("show-told-doing", "doing"),
        ("do-told-showing", "showing"), ("do-told-doing", "doing")]
    for c in study.conditions:
        label = c.name.split("-")[0]
        assert len(c.trials) == 8 and c.trials_per_participant == 4
        assert {study.trials[t].demonstration.condition for t in c.trials} == {label}


def test_assignment_balances_conditions_and_positions(tmp_path: Path) -> None:
    study = load_study(make_study(tmp_path, trials_per_participant=8), data_dir=tmp_path / "d")
    counts: Counter[str] = Counter({c.name: 0 for c in study.conditions})
    orders: dict[str, list[tuple[str, ...]]] = {}
    for number in range(64):
        a = assign(study, number, counts)
        assert min(counts.values()) == counts[a.condition]  # joins a smallest condition
        counts[a.condition] += 1
        orders.setdefault(a.condition, []).append(a.trials)
    assert set(counts.values()) == {16}
    for orders_of_c in orders.values():  # two full Williams cycles: each demo twice in each position
        for position in range(8):
            assert set(Counter(o[position] for o in orders_of_c).values()) == {2}
    # reproducible from the seed, different for another seed
    c = study.conditions[0]
    assert trial_order(study, c, 3) == trial_order(load_study(make_study(tmp_path, trials_per_participant=8),
                                                               data_dir=tmp_path / "d"), c, 3)
    other = load_study(make_study(tmp_path, trials_per_participant=8, seed=7), data_dir=tmp_path / "d")
    assert [trial_order(study, c, i) for i in range(8)] != [trial_order(other, other.conditions[0], i)
                                                            for i in range(8)]


@pytest.mark.parametrize(("override", "message"), [
    ({"question": "colours"}, "field 'question'"),
    ({"features": ["orange", "blue"]}, "feature 'blue'"),
    ({"features": ["goal"]}, "feature 'goal'"),
    ({"conditions": {"a": {"told": "teaching"}}}, "conditions.a.told"),
    ({"conditions": {"a": {"demonstrations": ["nope"]}}}, "condition label 'nope'"),
    ({"conditions": {"a": {"colour": 1}}}, "conditions.a.colour"),
    ({"trials_per_participant": 9}, "trials_per_participant"),
    ({"completion_code": "a b"}, "completion_code"),
    ({"demonstrations": "missing.jsonl"}, "no such file"),
    ({"recording": "x.mcap"}, "exactly one of"),
    ({"step_ms": 0}, "step_ms"),
    ({"colour": "red"}, "unknown field"),
    ({"name": "../etc"}, "field 'name'"),
])
def test_bad_study_files_name_the_field(tmp_path: Path, override: dict, message: str) -> None:
    with pytest.raises(StudyError, match=message.replace("(", r"\(")):
        load_study(make_study(tmp_path, **override), data_dir=tmp_path / "d")


def test_bad_study_file_is_one_line_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = make_study(tmp_path, question="colours")
    assert pedirl(["study", "report", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pedirl study: error:" in err and "question" in err


def _feature_answer(study, p, position: int, judgment: str = "safe") -> list[Judgment]:
    demo = p.trials[position]
    return [Judgment(participant=p.participant, demo=demo, condition="showing", question="feature", feature=f,
                     judgment=judgment, confidence=70.0, trial=position, time_ms=1000.0, plays=1)
            for f in study.features]


def test_store_resumes_and_cuts_only_a_torn_tail(tmp_path: Path) -> None:
    study = load_study(make_study(tmp_path), data_dir=tmp_path / "data")
    logs: list[str] = []
    store = StudyStore(study, log=logs.append)
    p1, token1 = store.start()
    p2, _ = store.start()
    assert p1.condition != p2.condition
    store.record(p1, p1.trials[0], _feature_answer(study, p1, 0))
    store.record(p2, p2.trials[0], _feature_answer(study, p2, 0))
    with pytest.raises(TrialRefused) as replay:
        store.record(p1, p1.trials[0], _feature_answer(study, p1, 0))
    assert replay.value.status == 409
    with pytest.raises(TrialRefused) as ahead:
        store.record(p1, p1.trials[2], _feature_answer(study, p1, 2))
    assert ahead.value.status == 409
    with pytest.raises(TrialRefused) as foreign:
        store.record(p1, "do-0000-ooo" if "do-0000-ooo" not in p1.trials else "show-0000-ooo",
                     _feature_answer(study, p1, 0))
    assert foreign.value.status == 404
    good = store.judgments_path.read_bytes()
    # a crash in the middle of the next answer: two of its three lines, the second torn
    lines = [json.dumps({"participant": p1.participant, "demo": p1.trials[1], "condition": "showing",
                         "question": "feature", "feature": f, "judgment": "safe", "confidence": 1, "trial": 1})
             for f in study.features]
    with open(store.judgments_path, "ab") as f:
        f.write((lines[0] + "\n" + lines[1][:20]).encode())
    with open(store.participants_path, "ab") as f:
        f.write(b'{"participant": "P00')
    logs.clear()
    with pytest.raises(StudyError, match="another `pedirl study serve` is using this data folder"):
        StudyStore(study, log=logs.append)  # while the first store holds the folder
    store._lock_file.close()  # as when its process exits
    again = StudyStore(study, log=logs.append)
    assert store.judgments_path.read_bytes() == good
    assert len(logs) == 3 and all("torn" in m or "incomplete" in m for m in logs), logs
    q1 = again.participant_for(token1)
    assert q1 is not None and q1.participant == p1.participant and q1.answered == 1 and q1.current == p1.trials[1]
    assert again.n_judgments == 6 and len(again.participants) == 2
    assert again.completion_code(q1) == store.completion_code(p1)  # same secret after a restart
    assert len(read_judgments(store.judgments_path)) == 6
    # a damaged line that is not the tail is never dropped silently
    again._lock_file.close()
    store.judgments_path.write_bytes(good.replace(b'"judgment": "safe"', b'"judgment": "maybe"', 1))
    with pytest.raises(StudyError, match=r"judgments\.jsonl:1"):
        StudyStore(study, log=logs.append)


def test_report_progress_and_readonly(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = make_study(tmp_path, trials_per_participant=1)
    study = load_study(path, data_dir=tmp_path / "data")
    assert pedirl(["study", "report", str(path), "--data", str(tmp_path / "data")]) == 0
    assert "no data yet" in capsys.readouterr().out
    store = StudyStore(study, log=lambda m: None)
    write_snapshot(study)
    for _ in range(5):
        p, _t = store.start()
        if p.number < 3:
            store.record(p, p.trials[0], _feature_answer(study, p, 0))
    with open(store.judgments_path, "ab") as f:
        f.write(b'{"partic')  # a server mid-write: the report must neither fail nor repair it
    before = store.judgments_path.read_bytes()
    assert pedirl(["study", "report", str(path), "--data", str(tmp_path / "data")]) == 0
    out = capsys.readouterr().out
    assert "5 participants started, 3 completed, 9 judgments" in out
    # then the learners comparison on the data folder's own files
    data = tmp_path / "data"
    assert f"pedirl learners {data / 'demonstrations.jsonl'} {data / 'judgments.jsonl'}" in out
    assert "9 judgments (feature 9) by 3 learners" in out and "pragmatic" in out
    rows = {line.split()[0]: line.split() for line in out.splitlines() if line.startswith(("show-", "do-"))}
    expected = {c.name: [0, 0] for c in study.conditions}
    for p in store.participants.values():
        expected[p.condition][0] += 1
        expected[p.condition][1] += int(p.number < 3)
    assert {k: [int(v[3]), int(v[4])] for k, v in rows.items()} == expected
    assert store.judgments_path.read_bytes() == before


def test_study_from_a_recording(tmp_path: Path) -> None:
    from pedirl_ros.bag.synthetic import write_synthetic
    from pedirl_ros.core.world import load_world

    world = load_world("exp2")
    bag = tmp_path / "run.mcap"
    truth = write_synthetic(bag, world, 6, np.random.default_rng(3), hypotheses=["oxo", "xxo"])
    path = make_study(tmp_path, recording=str(bag), demonstrations=None)
    data = yaml.safe_load(path.read_text())
    del data["demonstrations"]
    data["conditions"] = {"told-showing": {"told": "showing"}}
    data["trials_per_participant"] = 2
    path.write_text(yaml.safe_dump(data))
    study = load_study(path, data_dir=tmp_path / "data")
    assert len(study.trials) == len(truth)
    by_id = {(e.condition, str(e.episode_id)): e for e in truth}
    for t in study.trials.values():
        d = t.demonstration
        e = by_id[(d.condition, str(d.meta["episode_id"]))]
        assert d.hypothesis == e.hypothesis
        assert tuple(int(s) for s in d.states) == tuple(e.states)
    snapshot = write_snapshot(study)
    from pedirl_ros.core.demonstrations import read_demonstrations

    assert sorted(d.demo for d in read_demonstrations(snapshot)) == sorted(study.trials)


def test_a_failed_write_leaves_nothing_behind(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Disk full in the middle of an answer: 503, the part written taken back, the trial still due."""
    import os as os_module

    study = load_study(make_study(tmp_path), data_dir=tmp_path / "data")
    store = StudyStore(study, log=lambda m: None)
    p, _ = store.start()
    store.record(p, p.trials[0], _feature_answer(study, p, 0))
    before = store.judgments_path.read_bytes()
    real_write = os_module.write

    def short_then_full(fd: int, data) -> int:
        if len(data) > 50:
            return real_write(fd, bytes(data[:50]))  # a partial write, then the disk is full
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("pedirl_ros.study.store.os.write", short_then_full)
    with pytest.raises(TrialRefused) as refused:
        store.record(p, p.trials[1], _feature_answer(study, p, 1))
    assert refused.value.status == 503 and "No space left" in str(refused.value)
    monkeypatch.undo()
    assert store.judgments_path.read_bytes() == before and p.answered == 1
    store.record(p, p.trials[1], _feature_answer(study, p, 1))
    assert [j.trial for j in read_judgments(store.judgments_path)] == [0, 0, 0, 1, 1, 1]
