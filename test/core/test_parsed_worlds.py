"""Shipped worlds load from their stored parse (no PyYAML), which must be current; any other or edited
world file is parsed from its YAML."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pedirl_ros.core import parsed_worlds
from pedirl_ros.core.safeload import load_yaml
from pedirl_ros.core.world import WorldError, load_world, shipped_world_dirs, shipped_worlds

FOLDER = Path(parsed_worlds.__file__).resolve().parents[2] / "config" / "worlds"


def test_the_stored_parse_is_current_and_covers_every_shipped_world() -> None:
    stored = json.loads((FOLDER / parsed_worlds.FILE_NAME).read_text(encoding="utf-8"))
    fresh = parsed_worlds.build(FOLDER)
    assert set(stored) == {p.name for p in FOLDER.glob("*.yaml")}, "regenerate: python -m pedirl_ros.core.parsed_worlds"
    assert parsed_worlds.same_data(stored, fresh), "out of date: python -m pedirl_ros.core.parsed_worlds"
    for name, entry in stored.items():
        assert parsed_worlds.same_data(entry["data"], load_yaml(entry["yaml"], name, WorldError))


def test_same_data_tells_types_and_order_apart() -> None:
    same = parsed_worlds.same_data
    assert same({"a": [1, 2.5, "x", None, True]}, {"a": [1, 2.5, "x", None, True]})
    assert not same({"a": 1}, {"a": 1.0}) and not same([True], [1]) and not same({"a": 1, "b": 2}, {"b": 2, "a": 1})


def test_shipped_world_loads_without_pyyaml_and_equals_its_yaml() -> None:
    probe = ("import sys, json; from pedirl_ros.core.world import load_world; w = load_world('exp2'); "
             "print(json.dumps([w.name, list(w.hypotheses), 'yaml' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60)
    name, hypotheses, yaml_loaded = json.loads(out.stdout)
    assert name == "exp2" and len(hypotheses) == 8 and not yaml_loaded
    for world in shipped_worlds():
        fast = load_world(world)
        slow = load_world(str(FOLDER / f"{world}.yaml"))  # a path: always parsed from the YAML
        assert fast.name == slow.name and fast.hypotheses == slow.hypotheses
        for field in ("next_state", "absorbing", "feature_reward", "state_feature"):
            assert (getattr(fast, field) == getattr(slow, field)).all(), field


def test_an_edited_or_foreign_copy_is_not_used(tmp_path, monkeypatch) -> None:
    folder = tmp_path / "worlds"
    folder.mkdir()
    shutil.copy(FOLDER / "exp2.yaml", folder / "exp2.yaml")
    stored = json.loads((FOLDER / parsed_worlds.FILE_NAME).read_text(encoding="utf-8"))
    stored["exp2.yaml"]["data"]["name"] = "not-exp2"  # a copy that disagrees with its YAML
    (folder / parsed_worlds.FILE_NAME).write_text(json.dumps(stored), encoding="utf-8")
    text = (folder / "exp2.yaml").read_text(encoding="utf-8")
    # outside the shipped folders the copy is never read
    assert parsed_worlds.parsed_copy(folder / "exp2.yaml", text, shipped_world_dirs()) is None
    assert parsed_worlds.parsed_copy(folder / "exp2.yaml", text, [folder])["name"] == "not-exp2"
    # an edited YAML does not match its stored text; a broken copy file is ignored
    assert parsed_worlds.parsed_copy(folder / "exp2.yaml", text + "\n# edited\n", [folder]) is None
    (folder / parsed_worlds.FILE_NAME).write_text("{not json", encoding="utf-8")
    assert parsed_worlds.parsed_copy(folder / "exp2.yaml", text, [folder]) is None
    monkeypatch.setattr("pedirl_ros.core.world.shipped_world_dirs", lambda: [folder])
    (folder / "exp2.yaml").write_text(text.replace("discount: 0.99", "discount: 0.5"), encoding="utf-8")
    assert load_world("exp2").discount == pytest.approx(0.5)
