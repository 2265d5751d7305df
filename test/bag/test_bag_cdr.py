"""The hand-written CDR codecs against mcap_ros2's independent dynamic (de)serializer."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from pedirl_ros.bag import cdr
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.schemas import complete_definition


def _codec(type_name: str):
    text = complete_definition(type_name)
    return serialize_dynamic(type_name, text)[type_name], generate_dynamic(type_name, text)[type_name]


@pytest.mark.parametrize("text", ["", "oxo", "&", "ünïcødé ☃", '{"event": "start", "episode": 3}', "x" * 1001])
def test_string_both_ways(text: str) -> None:
    encode, decode = _codec("std_msgs/msg/String")
    assert cdr.encode_string(text) == encode({"data": text})
    assert cdr.decode_string(encode({"data": text})) == text
    assert decode(cdr.encode_string(text)).data == text


@pytest.mark.parametrize("frame", ["map", "", "a_longer_frame_name"])
def test_pose_stamped_both_ways(frame: str) -> None:
    encode, decode = _codec("geometry_msgs/msg/PoseStamped")
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, y, z, qx, qy, qz, qw = (float(v) for v in rng.normal(size=7) * 10)
        sec, nsec = int(rng.integers(0, 2**31 - 1)), int(rng.integers(0, 10**9))
        msg = {"header": {"stamp": {"sec": sec, "nanosec": nsec}, "frame_id": frame},
               "pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}}
        theirs = encode(msg)
        ours = cdr.encode_pose_stamped(sec * 10**9 + nsec, frame, x, y, z, (qx, qy, qz, qw))
        assert ours == theirs
        p = cdr.decode_pose_stamped(theirs)
        assert (p.stamp_ns, p.frame_id, p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw) == (
            sec * 10**9 + nsec, frame, x, y, z, qx, qy, qz, qw)
        back = decode(ours)
        assert (back.pose.position.x, back.pose.position.y, back.header.frame_id) == (x, y, frame)


@pytest.mark.parametrize("n", [0, 1, 3, 8, 33])
def test_float64_multiarray_both_ways(n: int) -> None:
    encode, decode = _codec("std_msgs/msg/Float64MultiArray")
    data = [float(v) for v in np.random.default_rng(n).random(n)]
    msg = {"layout": {"dim": [{"label": "hypothesis", "size": n, "stride": n}], "data_offset": 0}, "data": data}
    theirs = encode(msg)
    assert cdr.encode_float64_multiarray(data) == theirs
    arr = cdr.decode_float64_multiarray(theirs)
    assert arr.dims == (("hypothesis", n, n),) and arr.data_offset == 0 and list(arr.data) == data
    assert list(decode(cdr.encode_float64_multiarray(data)).data) == data


def test_float64_multiarray_several_dims_and_nan() -> None:
    encode, _ = _codec("std_msgs/msg/Float64MultiArray")
    msg = {"layout": {"dim": [{"label": "a", "size": 2, "stride": 6}, {"label": "bc", "size": 3, "stride": 3}],
                      "data_offset": 5}, "data": [1.0, math.nan, -math.inf, 0.0, 2.5, 1e-300]}
    arr = cdr.decode_float64_multiarray(encode(msg))
    assert arr.dims == (("a", 2, 6), ("bc", 3, 3)) and arr.data_offset == 5
    assert math.isnan(arr.data[1]) and arr.data[2] == -math.inf and arr.data[5] == 1e-300


def test_pose_array_both_ways() -> None:
    encode, _ = _codec("geometry_msgs/msg/PoseArray")
    positions = [(0.5, 2.5), (1.5, 2.5), (1.5, 3.5)]
    msg = {"header": {"stamp": {"sec": 7, "nanosec": 9}, "frame_id": "map"},
           "poses": [{"position": {"x": x, "y": y, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}
                     for x, y in positions]}
    theirs = encode(msg)
    assert cdr.encode_pose_array(7 * 10**9 + 9, "map", positions) == theirs
    stamp, frame, poses = cdr.decode_pose_array(theirs)
    assert stamp == 7 * 10**9 + 9 and frame == "map" and [p[:2] for p in poses] == positions


def test_big_endian_is_read() -> None:
    # Header 00 00 = CDR big-endian: the same String, bytes swapped where they are integers.
    data = b"\x00\x00\x00\x00" + (4).to_bytes(4, "big") + b"abc\x00"
    assert cdr.decode_string(data) == "abc"


@pytest.mark.parametrize("data", [b"", b"\x01\x02", b"\x00\x01\x00\x00\xff\xff\xff\x7f"])
def test_garbage_is_a_bag_error(data: bytes) -> None:
    with pytest.raises(BagError):
        cdr.decode_string(data)
    with pytest.raises(BagError):
        cdr.decode_pose_stamped(data)
    with pytest.raises(BagError):
        cdr.decode_float64_multiarray(data)


@pytest.mark.parametrize("type_name", ["nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseWithCovarianceStamped"])
def test_pose_with_covariance_both_ways_and_every_truncation(type_name: str) -> None:
    """Frame names of every length mod 8 (the alignments the fast path computes), against mcap_ros2's encoder;
    every truncation of a message is the one BagError, never a wrong value."""
    encode, _ = _codec(type_name)
    decoder = cdr.decode_odometry if type_name.startswith("nav_msgs") else cdr.decode_pose_with_covariance_stamped
    rng = np.random.default_rng(3)
    for length in range(9):
        frame, child = "f" * length, "c" * ((length * 3) % 9)
        x, y, z, qx, qy, qz, qw = (float(v) for v in rng.normal(size=7) * 10)
        covariance = [float(v) for v in rng.normal(size=36)]
        pose = {"pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}},
                "covariance": covariance}
        header = {"stamp": {"sec": 5 + length, "nanosec": 7}, "frame_id": frame}
        if type_name.startswith("nav_msgs"):
            twist = {"twist": {"linear": {"x": 1.0, "y": 2.0, "z": 3.0}, "angular": {"x": 0.0, "y": 0.0, "z": 4.0}},
                     "covariance": [0.0] * 36}
            data = encode({"header": header, "child_frame_id": child, "pose": pose, "twist": twist})
        else:
            data = encode({"header": header, "pose": pose})
        p = decoder(data)
        assert (p.stamp_ns, p.frame_id, p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw) == (
            (5 + length) * 10**9 + 7, frame, x, y, z, qx, qy, qz, qw)
        assert list(p.covariance) == covariance
        body = len(data) - (8 * 36 + 8 * 6 if type_name.startswith("nav_msgs") else 0)  # Odometry: up to its twist
        for cut in range(body):
            with pytest.raises(BagError):
                decoder(data[:cut])
        assert decoder(data[:body]) == p  # the twist is not read


_SPECIAL = [math.nan, -math.nan, math.inf, -math.inf, 0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308,
            1.7976931348623157e308, -1.7976931348623157e308, 1.0, -3.5]


def test_finite_doubles_bit_test_is_isfinite_on_every_entry() -> None:
    """The 36-double bit test against math.isfinite entry by entry: special values (NaN of both signs and other
    payloads, infinities, subnormals, the largest doubles, -0.0) at every position, and random bit patterns."""
    import struct

    rng = np.random.default_rng(11)
    for position in range(36):
        for value in _SPECIAL:
            values = [float(v) for v in rng.normal(size=36)]
            values[position] = value
            block = struct.pack("<36d", *values)
            assert cdr.finite_doubles_36_le(block) == all(math.isfinite(v) for v in values)
    payload_nan = struct.pack("<Q", 0x7FF0000000000001)  # a signalling NaN's bits
    block = struct.pack("<35d", *([1.0] * 35)) + payload_nan
    assert not cdr.finite_doubles_36_le(block)
    for _ in range(2000):
        block = rng.integers(0, 256, size=288, dtype=np.uint8).tobytes()
        values = struct.unpack("<36d", block)
        assert cdr.finite_doubles_36_le(block) == all(math.isfinite(v) for v in values)


def _position_message(type_name: str, frame: str, child: str, pose7: list[float], covariance: list[float]) -> bytes:
    """A serialized Odometry or PoseWithCovarianceStamped (stamp 9 s 11 ns; an Odometry's twist all NaN)."""
    encode, _ = _codec(type_name)
    x, y, z, qx, qy, qz, qw = pose7
    pose = {"pose": {"position": {"x": x, "y": y, "z": z}, "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}},
            "covariance": covariance}
    header = {"stamp": {"sec": 9, "nanosec": 11}, "frame_id": frame}
    if type_name.startswith("nav_msgs"):
        twist = {"twist": {"linear": {"x": 0.0, "y": 0.0, "z": 0.0}, "angular": {"x": 0.0, "y": 0.0, "z": 0.0}},
                 "covariance": [math.nan] * 36}  # the twist is not read
        return encode({"header": header, "child_frame_id": child, "pose": pose, "twist": twist})
    return encode({"header": header, "pose": pose})


@pytest.mark.parametrize("type_name", ["nav_msgs/msg/Odometry", "geometry_msgs/msg/PoseWithCovarianceStamped"])
def test_clean_position_is_the_decoded_one_or_none_for_any_problem(type_name: str) -> None:
    """clean_position_reader: (x, y, stamp, frame) of the full decode for a problem-free message, at every frame
    alignment; None for a non-finite z, orientation entry or covariance entry (which the full decode reports),
    for every truncation and for big-endian data. Non-finite x or y are returned (the tracker refuses them)."""
    odometry = type_name.startswith("nav_msgs")
    decoder = cdr.decode_odometry if odometry else cdr.decode_pose_with_covariance_stamped
    read = cdr.clean_position_reader(odometry)
    rng = np.random.default_rng(5)

    def message(frame: str, child: str, pose7: list[float], covariance: list[float]) -> bytes:
        return _position_message(type_name, frame, child, pose7, covariance)

    for length in range(9):
        frame, child = "m" * length, "b" * ((length * 5) % 9)
        pose7 = [float(v) for v in rng.normal(size=7)]
        covariance = [float(v) for v in rng.normal(size=36)]
        data = message(frame, child, pose7, covariance)
        p = decoder(data)
        assert read(data) == (p.x, p.y, p.stamp_ns, p.frame_id)
        for cut in range(len(data) - (8 * 42 if odometry else 0)):
            assert read(data[:cut]) is None
        for bad in (math.nan, math.inf):
            for k in range(2, 7):  # z and the orientation
                spoiled = list(pose7)
                spoiled[k] = bad
                assert read(message(frame, child, spoiled, covariance)) is None
            for k in (0, 17, 35):
                spoiled = list(covariance)
                spoiled[k] = bad
                assert read(message(frame, child, pose7, spoiled)) is None
            at_x = read(message(frame, child, [bad, *pose7[1:]], covariance))
            assert at_x is not None and not math.isfinite(at_x[0])
    big_endian = b"\x00\x00" + data[2:]
    assert read(big_endian) is None


@pytest.mark.parametrize("pose_type", ["odometry", "pose_with_covariance"])
def test_position_readers_give_the_sample_readers_sample_of_a_clean_message(pose_type: str) -> None:
    """What the observer node feeds from POSITION_READERS is the Sample of SAMPLE_READERS (the offline
    replay's): equal for problem-free messages; None where the full reader finds a problem to refuse."""
    from pedirl_ros.bag.contract import POSITION_READERS, SAMPLE_READERS
    from pedirl_ros.core.observation import Sample

    type_name = "nav_msgs/msg/Odometry" if pose_type == "odometry" else "geometry_msgs/msg/PoseWithCovarianceStamped"
    rng = np.random.default_rng(8)
    for k in range(60):
        pose7 = [float(v) for v in rng.normal(size=7) * 3]
        covariance = [float(v) for v in rng.normal(size=36)]
        if k % 3 == 1:
            pose7[2 + k % 5] = math.nan
        if k % 3 == 2:
            covariance[k % 36] = -math.inf
        data = _position_message(type_name, "map" if k % 2 else "odom_frame", "base", pose7, covariance)
        position, full = POSITION_READERS[pose_type](data), SAMPLE_READERS[pose_type](data)
        if k % 3 == 0:
            assert position is not None and Sample(*position) == full and not full.problem_reason
        else:
            assert position is None and full.problem_reason
