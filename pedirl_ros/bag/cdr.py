"""CDR (XCDR1, as ROS 2 puts on the wire) for the few standard messages the analysis reads.

Decoding these by hand is ~20x faster than a generic dynamic decoder, and needs neither rclpy nor a
schema parser. Alignment is relative to the end of the 4-byte encapsulation header; both byte orders
are read. Encoders (little-endian) exist so that tests and benchmarks can build recordings without
ROS; `test/bag/test_bag_cdr.py` checks both directions against mcap_ros2's independent implementation.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from typing import NamedTuple

from pedirl_ros.bag.errors import BagError

_HEADER_LE = b"\x00\x01\x00\x00"


class PoseStamped(NamedTuple):
    """geometry_msgs/PoseStamped, flattened: stamp in integer nanoseconds, position and orientation."""

    stamp_ns: int
    frame_id: str
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float


class PoseWithCovariance(NamedTuple):
    """geometry_msgs/PoseWithCovarianceStamped or the pose part of nav_msgs/Odometry, flattened."""

    stamp_ns: int
    frame_id: str
    x: float
    y: float
    z: float
    qx: float
    qy: float
    qz: float
    qw: float
    covariance: tuple[float, ...]


class Float64MultiArray(NamedTuple):
    """std_msgs/Float64MultiArray: dims as (label, size, stride) triples, then the data."""

    dims: tuple[tuple[str, int, int], ...]
    data_offset: int
    data: tuple[float, ...]


class _Cursor:
    """Reads CDR primitives from one serialized message (payload after the encapsulation header)."""

    __slots__ = ("buf", "end", "pos")

    def __init__(self, data: bytes, what: str) -> None:
        if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
            raise BagError(f"{what}: not a CDR message (encapsulation header {bytes(data[:4])!r})")
        self.buf = memoryview(data)[4:]
        self.pos = 0
        self.end = "<" if data[1] == 1 else ">"

    def _align(self, n: int) -> None:
        self.pos += (-self.pos) % n

    def u32(self) -> int:
        self._align(4)
        (value,) = struct.unpack_from(self.end + "I", self.buf, self.pos)
        self.pos += 4
        return value

    def i32(self) -> int:
        self._align(4)
        (value,) = struct.unpack_from(self.end + "i", self.buf, self.pos)
        self.pos += 4
        return value

    def f64s(self, n: int) -> tuple[float, ...]:
        if n == 0:
            return ()
        self._align(8)
        values = struct.unpack_from(f"{self.end}{n}d", self.buf, self.pos)
        self.pos += 8 * n
        return values

    def string(self) -> str:
        n = self.u32()
        if n == 0:
            return ""
        if self.pos + n > len(self.buf):
            raise struct.error("string runs past the end of the message")
        raw = bytes(self.buf[self.pos : self.pos + n - 1])
        self.pos += n
        return raw.decode("utf-8", errors="replace")


# Little-endian fast paths (what ROS 2 writes on x86 and ARM): the fields at fixed offsets read with one
# precompiled struct each; whatever they do not cover exactly (big-endian, a message too short for what
# it announces) goes through _Cursor, which gives the same values or the one-line error.
_LE = b"\x00\x01"
_U32_LE = struct.Struct("<I")
_STAMP_FRAME_LE = struct.Struct("<iII")  # header.stamp sec, nanosec, frame_id length (at byte 4)
_POSE_LE = struct.Struct("<7d")
_DIM1_LE = struct.Struct("<II")  # Float64MultiArray: number of dims, first label's length (at byte 4)
_DIM_TAIL_LE = struct.Struct("<4I")  # the dimension's size and stride, data_offset, number of values
_DOUBLES_LE: dict[int, struct.Struct] = {}


def _doubles_le(n: int) -> struct.Struct:
    st = _DOUBLES_LE.get(n)
    if st is None:
        st = struct.Struct(f"<{n}d")
        if len(_DOUBLES_LE) < 64:
            _DOUBLES_LE[n] = st
    return st


def _text(data: bytes, start: int, n: int) -> str:
    """The CDR string of `n` bytes (NUL included) at `start`."""
    return str(data[start : start + n - 1], "utf-8", "replace") if n else ""


def decode_string(data: bytes) -> str:
    """std_msgs/String -> its text."""
    if data[:2] == _LE and len(data) >= 8:
        (n,) = _U32_LE.unpack_from(data, 4)
        if 8 + n <= len(data):
            return _text(data, 8, n)
    try:
        return _Cursor(data, "std_msgs/String").string()
    except struct.error as exc:
        raise BagError(f"std_msgs/String: truncated message ({exc})") from None


def _header(cur: _Cursor) -> tuple[int, str]:
    sec = cur.i32()
    nanosec = cur.u32()
    return sec * 1_000_000_000 + nanosec, cur.string()


def decode_pose_stamped(data: bytes) -> PoseStamped:
    """geometry_msgs/PoseStamped -> PoseStamped."""
    if data[:2] == _LE and len(data) >= 16:
        sec, nanosec, n = _STAMP_FRAME_LE.unpack_from(data, 4)
        end = 12 + n  # after the frame_id, counted from the end of the encapsulation header
        start = 4 + end + (-end) % 8
        if start + 56 <= len(data):
            return PoseStamped(sec * 1_000_000_000 + nanosec, _text(data, 16, n), *_POSE_LE.unpack_from(data, start))
    try:
        cur = _Cursor(data, "geometry_msgs/PoseStamped")
        stamp, frame = _header(cur)
        return PoseStamped(stamp, frame, *cur.f64s(7))
    except struct.error as exc:
        raise BagError(f"geometry_msgs/PoseStamped: truncated message ({exc})") from None


_POSE_COV_LE = struct.Struct("<43d")  # geometry_msgs/PoseWithCovariance: the pose (7) and covariance (36)


def _pose_with_covariance_at_le(data: bytes, child_frame: bool) -> tuple[int, int, int] | None:
    """(stamp_ns, length of the frame_id with its NUL, offset of the PoseWithCovariance) in a little-endian
    message with a PoseWithCovariance after its header (and, for Odometry, `child_frame` its child_frame_id),
    all 344 bytes of it there; None when that layout does not apply exactly."""
    size = len(data)
    if data[:2] != _LE or size < 16:
        return None
    sec, nanosec, n = _STAMP_FRAME_LE.unpack_from(data, 4)
    end = 12 + n  # after the frame_id, counted from the end of the encapsulation header
    if child_frame:
        end += (-end) % 4
        if 4 + end + 4 > size:
            return None
        (m,) = _U32_LE.unpack_from(data, 4 + end)
        end += 4 + m
    start = 4 + end + (-end) % 8
    if start + 344 > size:
        return None
    return sec * 1_000_000_000 + nanosec, n, start


def _pose_with_covariance_le(data: bytes, child_frame: bool) -> PoseWithCovariance | None:
    """The little-endian fast path of the two messages with a PoseWithCovariance after their header (and,
    for Odometry, `child_frame` its child_frame_id): None when it does not apply exactly."""
    at = _pose_with_covariance_at_le(data, child_frame)
    if at is None:
        return None
    stamp, n, start = at
    values = _POSE_COV_LE.unpack_from(data, start)
    return PoseWithCovariance(stamp, _text(data, 16, n), *values[:7], values[7:])


_LANES_36 = (b"\x00\x00\x00\x00\x00\x00\xf0\x7f", b"\x00\x00\x00\x00\x00\x00\x10\x00",
             b"\x00\x00\x00\x00\x00\x00\x00\x80")
_EXPONENTS_36, _EXPONENT_ONE_36, _SIGNS_36 = (int.from_bytes(lane * 36, "little") for lane in _LANES_36)


def finite_doubles_36_le(block: bytes) -> bool:
    """All 36 little-endian doubles of `block` (288 bytes, a covariance) are finite, tested on their bits as
    one integer, no float made: a double is NaN or inf when its 11 exponent bits are all ones, and adding one
    to an all-ones exponent (its sign bit masked off) carries into the sign bit, within its own 8 bytes."""
    return not ((int.from_bytes(block, "little") & _EXPONENTS_36) + _EXPONENT_ONE_36) & _SIGNS_36


def clean_position_reader(child_frame: bool) -> Callable[[bytes], tuple[float, float, int, str] | None]:
    """read(data) -> (x, y, stamp_ns, frame_id) of a little-endian PoseWithCovarianceStamped (Odometry:
    `child_frame`, the child_frame_id after the header) whose z, orientation and pose covariance are all
    finite; None for any other message (a problem to report, another layout, too short): decode that one in
    full. Far cheaper than a decode, for a robot's stream (one call per message, nothing built but the tuple)."""

    def read(data: bytes) -> tuple[float, float, int, str] | None:
        at = _pose_with_covariance_at_le(data, child_frame)
        if at is None:
            return None
        stamp, n, start = at
        x, y, z, qx, qy, qz, qw = _POSE_LE.unpack_from(data, start)
        if not (math.isfinite(z + qx + qy + qz + qw) and finite_doubles_36_le(data[start + 56:start + 344])):
            return None  # a sum of finite values may overflow: then the full decode decides
        return x, y, stamp, _text(data, 16, n)

    return read


def decode_pose_with_covariance_stamped(data: bytes) -> PoseWithCovariance:
    """geometry_msgs/PoseWithCovarianceStamped -> PoseWithCovariance."""
    fast = _pose_with_covariance_le(data, False)
    if fast is not None:
        return fast
    try:
        cur = _Cursor(data, "geometry_msgs/PoseWithCovarianceStamped")
        stamp, frame = _header(cur)
        pose = cur.f64s(7)
        return PoseWithCovariance(stamp, frame, *pose, cur.f64s(36))
    except struct.error as exc:
        raise BagError(f"geometry_msgs/PoseWithCovarianceStamped: truncated message ({exc})") from None


def decode_odometry(data: bytes) -> PoseWithCovariance:
    """nav_msgs/Odometry -> its header and pose with covariance (the twist is not read)."""
    fast = _pose_with_covariance_le(data, True)
    if fast is not None:
        return fast
    try:
        cur = _Cursor(data, "nav_msgs/Odometry")
        stamp, frame = _header(cur)
        cur.string()  # child_frame_id
        pose = cur.f64s(7)
        return PoseWithCovariance(stamp, frame, *pose, cur.f64s(36))
    except struct.error as exc:
        raise BagError(f"nav_msgs/Odometry: truncated message ({exc})") from None


def decode_pose_array(data: bytes) -> tuple[int, str, tuple[tuple[float, ...], ...]]:
    """geometry_msgs/PoseArray -> (stamp_ns, frame_id, poses as 7-tuples x y z qx qy qz qw)."""
    if data[:2] == _LE and len(data) >= 16:
        sec, nanosec, n_frame = _STAMP_FRAME_LE.unpack_from(data, 4)
        at = 12 + n_frame
        at += (-at) % 4  # the poses' count, counted from the end of the encapsulation header
        if 4 + at + 4 <= len(data):
            (n,) = _U32_LE.unpack_from(data, 4 + at)
            start = at + 4
            start += (-start) % 8 if n else 0
            if 4 + start + 56 * n <= len(data):
                flat = _doubles_le(7 * n).unpack_from(data, 4 + start) if n else ()
                return (sec * 1_000_000_000 + nanosec, _text(data, 16, n_frame),
                        tuple(flat[7 * i : 7 * i + 7] for i in range(n)))
    try:
        cur = _Cursor(data, "geometry_msgs/PoseArray")
        stamp, frame = _header(cur)
        n = cur.u32()
        flat = cur.f64s(7 * n)
        return stamp, frame, tuple(flat[7 * i : 7 * i + 7] for i in range(n))
    except struct.error as exc:
        raise BagError(f"geometry_msgs/PoseArray: truncated message ({exc})") from None


def decode_float64_multiarray(data: bytes) -> Float64MultiArray:
    """std_msgs/Float64MultiArray -> Float64MultiArray."""
    if data[:2] == _LE and len(data) >= 12:
        n_dims, n_label = _DIM1_LE.unpack_from(data, 4)
        if n_dims == 1:  # (the pedirl belief: one labelled dimension)
            at = 12 + n_label
            at += (-at) % 4
            if at + 16 <= len(data):
                size, stride, offset, n = _DIM_TAIL_LE.unpack_from(data, at)
                start = at + 16
                start += (-(start - 4)) % 8 if n else 0
                if start + 8 * n <= len(data):
                    values = _doubles_le(n).unpack_from(data, start) if n else ()
                    return Float64MultiArray(((_text(data, 12, n_label), size, stride),), offset, values)
    try:
        cur = _Cursor(data, "std_msgs/Float64MultiArray")
        dims = []
        for _ in range(cur.u32()):
            label = cur.string()
            dims.append((label, cur.u32(), cur.u32()))
        offset = cur.u32()
        values = cur.f64s(cur.u32())
        return Float64MultiArray(tuple(dims), offset, values)
    except struct.error as exc:
        raise BagError(f"std_msgs/Float64MultiArray: truncated message ({exc})") from None


# --------------------------------------------------------------------------- encoding (little-endian)


class _Builder:
    __slots__ = ("parts", "pos")

    def __init__(self) -> None:
        self.parts: list[bytes] = [_HEADER_LE]
        self.pos = 0

    def _align(self, n: int) -> None:
        pad = (-self.pos) % n
        if pad:
            self.parts.append(b"\x00" * pad)
            self.pos += pad

    def u32(self, value: int) -> None:
        self._align(4)
        self.parts.append(struct.pack("<I", value))
        self.pos += 4

    def i32(self, value: int) -> None:
        self._align(4)
        self.parts.append(struct.pack("<i", value))
        self.pos += 4

    def f64s(self, values: tuple[float, ...] | list[float]) -> None:
        if not len(values):
            return
        self._align(8)
        self.parts.append(struct.pack(f"<{len(values)}d", *values))
        self.pos += 8 * len(values)

    def string(self, text: str) -> None:
        raw = text.encode("utf-8") + b"\x00"
        self.u32(len(raw))
        self.parts.append(raw)
        self.pos += len(raw)

    def header(self, stamp_ns: int, frame_id: str) -> None:
        sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
        self.i32(sec)
        self.u32(nanosec)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return b"".join(self.parts)


def encode_string(text: str) -> bytes:
    """std_msgs/String as CDR bytes."""
    raw = text.encode("utf-8")
    return _HEADER_LE + _U32_LE.pack(len(raw) + 1) + raw + b"\x00"


def encode_pose_stamped(stamp_ns: int, frame_id: str, x: float, y: float, z: float = 0.0,
                        orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)) -> bytes:
    """geometry_msgs/PoseStamped as CDR bytes."""
    b = _Builder()
    b.header(stamp_ns, frame_id)
    b.f64s((x, y, z, *orientation))
    return b.bytes()


def encode_odometry(stamp_ns: int, frame_id: str, x: float, y: float, *, child_frame_id: str = "base_link",
                    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0),
                    covariance: tuple[float, ...] = (0.0,) * 36) -> bytes:
    """nav_msgs/Odometry (zero twist) as CDR bytes."""
    b = _Builder()
    b.header(stamp_ns, frame_id)
    b.string(child_frame_id)
    b.f64s((x, y, 0.0, *orientation))
    b.f64s(tuple(covariance))
    b.f64s((0.0,) * 6)
    b.f64s((0.0,) * 36)
    return b.bytes()


def encode_pose_array(stamp_ns: int, frame_id: str, positions: list[tuple[float, float]]) -> bytes:
    """geometry_msgs/PoseArray of (x, y) positions with identity orientation, as CDR bytes."""
    b = _Builder()
    b.header(stamp_ns, frame_id)
    b.u32(len(positions))
    for x, y in positions:
        b.f64s((x, y, 0.0, 0.0, 0.0, 0.0, 1.0))
    return b.bytes()


_MULTIARRAY_PREFIX: dict[tuple[str, int], bytes] = {}


def encode_float64_multiarray(data: list[float] | tuple[float, ...], label: str = "hypothesis") -> bytes:
    """std_msgs/Float64MultiArray with one labelled dimension, as CDR bytes (what precedes the values is
    built once per label and length: the observer publishes one per step)."""
    n = len(data)
    prefix = _MULTIARRAY_PREFIX.get((label, n))
    if prefix is None:
        b = _Builder()
        b.u32(1)
        b.string(label)
        b.u32(n)
        b.u32(n)
        b.u32(0)
        b.u32(n)
        if n:
            b._align(8)
        prefix = b.bytes()
        if len(_MULTIARRAY_PREFIX) < 64:
            _MULTIARRAY_PREFIX[(label, n)] = prefix
    return prefix + _doubles_le(n).pack(*(float(v) for v in data)) if n else prefix
