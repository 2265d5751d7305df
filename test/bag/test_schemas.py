"""Message definitions as rosbag2 writes them, and the rosbag2 metadata record.

- every type we record, byte for byte against rosbag2's algorithm (rosbag2_cpp's
  LocalMessageDefinitionSource, written out again below from its description, independently of
  pedirl_ros.bag.schemas) applied to the installed .msg files; one type also assembled by hand;
- every schema resolves with exact-name lookup (as Foxglove and PlotJuggler do), and the old
  ``MSG: std_msgs/msg/Header`` form is what such a lookup rejects;
- the ``rosbag2`` metadata record and ``topic_type_hash`` channel metadata of a written file.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from support.rosmsg_exact import ExactNameError, parse_schema

from pedirl_ros.bag import schemas
from pedirl_ros.bag.contract import CONTRACT_TYPES, POSE_TYPES, contract_topics
from pedirl_ros.bag.writer import BagWriter

RECORDED_TYPES = sorted(set(schemas.NODE_TYPES) | set(CONTRACT_TYPES.values()) | set(POSE_TYPES))
"""Every type a pedirl recording holds: the nodes' topics, the contract, the observer's pose types."""


def _share_dirs() -> list[Path]:
    return [Path(p) / "share" for p in os.environ.get("AMENT_PREFIX_PATH", sys.prefix).split(os.pathsep) if p]


def _msg_file(type_name: str) -> Path | None:
    """share/<pkg>/msg/<Type>.msg of a name written either way (foo/Bar, foo/msg/Bar)."""
    pkg, *_, name = type_name.split("/")
    for share in _share_dirs():
        if (share / pkg / "msg" / f"{name}.msg").is_file():
            return share / pkg / "msg" / f"{name}.msg"
    return None


INSTALLED = all(_msg_file(t) is not None for t in RECORDED_TYPES)


def rosbag2_full_text(root_type: str) -> str:
    """rosbag2's get_full_text for a .msg type, written from its description: file bytes as they are;
    dependencies found by MSG_FIELD_TYPE_REGEX over the whole file, primitives (rosbag2's 14) skipped,
    names without '/' prefixed with the file's package, kept in a std::set (sorted); recursion depth first
    with one `seen` set for the whole tree; before each new dependency "\\n", 80 '=', "\\nMSG: ", the name as
    written, "\\n"."""
    field_type = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
    primitives = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
                  "uint32", "int64", "uint64", "string"}
    seen: set[str] = set()

    def append(name: str) -> str:
        path = _msg_file(name)
        assert path is not None, name
        text = path.read_bytes().decode()
        package = name.split("/")[0]
        deps = set()
        for m in field_type.finditer(text):
            if m.group(1) not in primitives:
                deps.add(m.group(1) if "/" in m.group(1) else package + "/" + m.group(1))
        result = text
        for dep in sorted(deps):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + "=" * 80 + "\n" + "MSG: " + dep + "\n" + append(dep)
        return result

    return append(root_type)


@pytest.mark.skipif(not INSTALLED, reason="the ROS 2 .msg files are not installed (the ros extra)")
@pytest.mark.parametrize("type_name", RECORDED_TYPES)
def test_definition_is_rosbag2s_byte_for_byte(type_name: str) -> None:
    ours = schemas.message_definition(type_name)
    assert ours.encoding == "ros2msg"
    assert ours.text.encode() == rosbag2_full_text(type_name).encode()
    # and the shipped snapshot (what a machine without ROS writes) gives the same bytes
    assert schemas.complete_definition(type_name, installed=False).encode() == ours.text.encode()


@pytest.mark.skipif(not INSTALLED, reason="the ROS 2 .msg files are not installed (the ros extra)")
def test_pose_stamped_assembled_by_hand() -> None:
    def text(name: str) -> str:
        return _msg_file(name).read_bytes().decode()

    bar = "\n" + "=" * 80 + "\n"
    expected = (text("geometry_msgs/PoseStamped")
                + bar + "MSG: geometry_msgs/Pose\n" + text("geometry_msgs/Pose")
                + bar + "MSG: geometry_msgs/Point\n" + text("geometry_msgs/Point")
                + bar + "MSG: geometry_msgs/Quaternion\n" + text("geometry_msgs/Quaternion")
                + bar + "MSG: std_msgs/Header\n" + text("std_msgs/Header")
                + bar + "MSG: builtin_interfaces/Time\n" + text("builtin_interfaces/Time"))
    assert schemas.complete_definition("geometry_msgs/msg/PoseStamped") == expected


def test_contract_types_are_in_the_snapshot() -> None:
    """A type added to the contract must be added to NODE_TYPES (and the snapshot regenerated)."""
    assert set(RECORDED_TYPES) == set(schemas.NODE_TYPES)
    for name in RECORDED_TYPES:
        for dep in schemas.dependencies(name, installed=False):
            assert schemas._snapshot_text(dep) is not None, dep


@pytest.mark.parametrize("type_name", RECORDED_TYPES)
def test_every_definition_resolves_by_exact_name(type_name: str) -> None:
    definitions = parse_schema(type_name, schemas.complete_definition(type_name, installed=False))
    assert type_name in definitions and all(definitions.values())


def test_exact_name_lookup_rejects_the_other_spelling() -> None:
    """What Foxglove did with our earlier schemas: `MSG: std_msgs/msg/Header` does not define
    `std_msgs/Header`, the name PoseStamped's field uses."""
    good = schemas.complete_definition("geometry_msgs/msg/PoseStamped", installed=False)
    bad = good.replace("MSG: std_msgs/Header", "MSG: std_msgs/msg/Header")
    parse_schema("geometry_msgs/msg/PoseStamped", good)
    with pytest.raises(ExactNameError, match="'std_msgs/Header' but found 0"):
        parse_schema("geometry_msgs/msg/PoseStamped", bad)


def test_idl_only_type_falls_back_to_ros2idl(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    share = tmp_path / "share" / "idl_msgs" / "msg"
    share.mkdir(parents=True)
    (share / "Thing.idl").write_text('#include "idl_msgs/msg/Part.idl"\nmodule idl_msgs { };\n')
    (share / "Part.idl").write_text("module idl_msgs { };\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(tmp_path))
    schemas.message_definition.cache_clear()
    try:
        found = schemas.message_definition("idl_msgs/msg/Thing")
    finally:
        schemas.message_definition.cache_clear()
    bar = "=" * 80
    assert found.encoding == "ros2idl"
    assert found.text == (f"{bar}\nIDL: idl_msgs/msg/Thing\n" + (share / "Thing.idl").read_text()
                          + f"\n{bar}\nIDL: idl_msgs/msg/Part\n" + (share / "Part.idl").read_text())


def test_rosbag2_metadata_record_and_type_hash(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    qos = "- history: keep_last\n  depth: 1\n  reliability: reliable\n  durability: transient_local\n"
    with BagWriter(path, ros_distro="kilted") as bag:
        a = bag.add_channel("/show/reward", "std_msgs/msg/String", qos, type_hash="RIHS01_" + "ab" * 32)
        b = bag.add_channel("/show/pose", "geometry_msgs/msg/PoseStamped")
        for t in (1_000, 3_000, 2_000):
            bag.write(a, t, b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00")
        bag.write(b, 5_000, b"\x00\x01\x00\x00")
        bag.add_metadata("rosbag2", {"serialized_metadata": "ignored: the writer's own record wins"})
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        records = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 1
    meta = yaml.safe_load(records[0].metadata["serialized_metadata"])
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap" and meta["ros_distro"] == "kilted"
    assert meta["message_count"] == summary.statistics.message_count == 4
    assert meta["starting_time"]["nanoseconds_since_epoch"] == summary.statistics.message_start_time == 1_000
    assert meta["duration"]["nanoseconds"] == 4_000
    assert meta["relative_file_paths"] == ["run.mcap"] and meta["files"][0]["message_count"] == 4
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert topics["/show/reward"]["message_count"] == 3 and topics["/show/pose"]["message_count"] == 1
    reward = topics["/show/reward"]["topic_metadata"]
    assert reward["type"] == "std_msgs/msg/String" and reward["serialization_format"] == "cdr"
    assert reward["offered_qos_profiles"] == [{"history": "keep_last", "depth": 1, "reliability": "reliable",
                                               "durability": "transient_local"}]
    assert reward["type_description_hash"] == "RIHS01_" + "ab" * 32
    hashes = {c.topic: c.metadata["topic_type_hash"] for c in summary.channels.values()}
    assert hashes == {"/show/reward": "RIHS01_" + "ab" * 32, "/show/pose": ""}


def test_contract_topics_resolve_in_a_namespace_except_diagnostics() -> None:
    topics = contract_topics("/show")
    assert topics["/show/pose"] == "geometry_msgs/msg/PoseStamped" and topics["/show/status"] == "std_msgs/msg/String"
    assert topics["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray" and "/show/diagnostics" not in topics
    assert contract_topics("/")["/pose"] == contract_topics("show")["/show/pose"]
    assert len(topics) == len(CONTRACT_TYPES)


def test_one_spelling_of_a_type_for_writing_and_reading(tmp_path: Path) -> None:
    """normalize_type: the writer refuses what is not a type name; reading (strict=False) keeps a recording's
    odd schema name as it is, to report it. A channel written as `std_msgs/String` reads as the contract's."""
    assert schemas.normalize_type("std_msgs/String") == schemas.normalize_type(" std_msgs/msg/String ") == \
        "std_msgs/msg/String"
    with pytest.raises(schemas.SchemaError, match="expected 'pkg/msg/Type'"):
        schemas.normalize_type("not a type")
    for odd in ("", "String", "a/b/c", "pkg-x/Type"):
        assert schemas.normalize_type(odd, strict=False) == odd
    from pedirl_ros.bag.contract import EpisodeStream
    from pedirl_ros.bag.reader import BagReader

    path = tmp_path / "short.mcap"
    with BagWriter(path) as writer:
        channel = writer.add_channel("/show/reward", "std_msgs/String")
        writer.write(channel, 1, b"\x00\x01\x00\x00\x04\x00\x00\x00oxo\x00")
    stream = EpisodeStream(BagReader(path))
    list(stream)
    assert stream.conditions == {"show"} and not stream.wrong_type and not stream.unknown_topics
