"""Occupancy maps: nav2 map_server YAML + PGM/PNG images, read as map_server reads them. No ROS here.

A map is an `OccupancyMap`: the int8 cell values a `nav_msgs/OccupancyGrid` would carry (0 free,
100 occupied, 1..99 in between, -1 unknown), row 0 the BOTTOM row of the image as in OccupancyGrid,
plus its resolution and origin. `load_map_yaml` turns a map_server YAML and its image into one exactly
as nav2's map_server does (map_io.cpp, `loadMapFromFile`):

- shade = mean of the pixel's colour channels scaled to [0, 1] (in trinary mode an alpha channel is
  averaged in as opacity); occ = shade if ``negate`` else 1 - shade;
- ``mode: trinary`` (default): occ > occupied_thresh -> 100, occ < free_thresh -> 0, else -1;
- ``mode: scale``: as trinary, but a value in between becomes round(100 (occ - free) / (occupied - free))
  and a pixel that is not fully opaque becomes -1;
- ``mode: raw``: the value is round(255 shade), -1 unless it is in 0..100.

`origin` is [x, y, yaw]: the pose of the map's lower-left pixel in the map frame (yaw in radians,
counter-clockwise). Images: PGM (P2 and P5, 8 or 16 bit) and PNG (every colour type, bit depths 1-16,
not interlaced) are read by this module, standard library only. Their size is read from the header and
checked against `MAX_MAP_PIXELS` before a single pixel is decoded.
"""

from __future__ import annotations

import math
import os
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.limits import LIMITS
from pedirl_ros.core.textfile import read_bytes, write_bytes_atomic

MAX_MAP_PIXELS = LIMITS.map_image_pixels
"""Largest image (width x height pixels) a map may have: 8000 x 8000, 400 m square at 0.05 m. Checked from
the image header, before decoding; a bigger map is refused (crop it or save it at a coarser resolution)."""

MAP_MODES = ("trinary", "scale", "raw")
MAP_YAML_FIELDS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
"""The fields of a nav2 map_server YAML; any other is refused (a misspelt `negate` would be lost)."""

FREE, OCCUPIED, UNKNOWN = 0, 100, -1


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy grid as `nav_msgs/OccupancyGrid` holds it.

    data: int8[height, width], row 0 the bottom row (the row of the origin); values 0..100 or -1.
    resolution: metres per pixel. origin: (x, y, yaw) of the lower-left pixel's corner in the map frame.
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    source: str

    def __post_init__(self) -> None:
        self.data.setflags(write=False)

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def height(self) -> int:
        return int(self.data.shape[0])


def check_resolution(value: Any, source: str, what: str = "resolution") -> float:
    """A map resolution: a finite number > 0 (metres per pixel)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    if not ok:
        raise WorldError(f"{source}: field {what!r}: expected a finite number of metres > 0, got {value!r}")
    return float(value)


def check_size(width: int, height: int, source: str) -> None:
    """Refuse an empty image or one of more than MAX_MAP_PIXELS pixels (before decoding it)."""
    if width < 1 or height < 1:
        raise WorldError(f"{source}: image is empty ({width}x{height} pixels)")
    if width * height > MAX_MAP_PIXELS:
        raise WorldError(
            f"{source}: image of {width}x{height} pixels is larger than the limit of {MAX_MAP_PIXELS:,} "
            "pixels; crop the map or save it at a coarser resolution"
        )


# --------------------------------------------------------------------------- images


def read_image(path: Path) -> tuple[np.ndarray, int, bool]:
    """Pixels of a PGM or PNG file: (float[height, width, channels] in [0, 1] top row first, bits, alpha).

    `alpha` says whether the last channel is an alpha channel. WorldError naming the file when it is
    missing, not a PGM/PNG image, truncated, or larger than MAX_MAP_PIXELS.
    """
    if not os.path.lexists(path):
        raise WorldError(f"{path}: no such image file")
    # a regular file of at most LIMITS.map_image_bytes (a FIFO or /dev/zero is refused, not read)
    raw = read_bytes(path, WorldError, "PGM or PNG image", max_bytes=LIMITS.map_image_bytes)
    head = raw[:8]
    if head.startswith(b"\x89PNG\r\n\x1a\n"):
        return _read_png(path, raw)
    if head[:2] in (b"P2", b"P5"):
        return _read_pgm(path, raw)
    raise WorldError(f"{path}: not a PGM (P2/P5) or PNG image")


def _read_pgm(path: Path, raw: bytes) -> tuple[np.ndarray, int, bool]:
    magic = raw[:2]
    tokens: list[bytes] = []
    pos = 2
    while len(tokens) < 3:
        while pos < len(raw) and raw[pos : pos + 1].isspace():
            pos += 1
        if pos < len(raw) and raw[pos : pos + 1] == b"#":
            while pos < len(raw) and raw[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos : pos + 1].isspace() and raw[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise WorldError(f"{path}: truncated PGM header")
        tokens.append(raw[start:pos])
    try:
        width, height, maxval = (int(t) for t in tokens)
    except ValueError:
        raise WorldError(f"{path}: PGM header: expected width, height and maxval, got {tokens!r}") from None
    check_size(width, height, str(path))
    if not 1 <= maxval <= 65535:
        raise WorldError(f"{path}: PGM header: maxval must be 1..65535, got {maxval}")
    n = width * height
    if magic == b"P5":
        pos += 1  # exactly one whitespace byte ends the header
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype("u1")
        body = raw[pos : pos + n * dtype.itemsize]
        if len(body) < n * dtype.itemsize:
            raise WorldError(f"{path}: truncated PGM: expected {width}x{height} pixels")
        values = np.frombuffer(body, dtype=dtype).astype(np.float64)
    else:
        fields = raw[pos:].split()
        if len(fields) < n:
            raise WorldError(f"{path}: truncated PGM: expected {n} values, got {len(fields)}")
        try:
            values = np.array([int(f) for f in fields[:n]], dtype=np.float64)
        except ValueError:
            raise WorldError(f"{path}: PGM pixel values must be integers") from None
    if values.max(initial=0) > maxval:
        raise WorldError(f"{path}: PGM pixel value above maxval {maxval}")
    bits = 16 if maxval > 255 else 8
    return (values / maxval).reshape(height, width, 1), bits, False


_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


def _read_png(path: Path, raw: bytes) -> tuple[np.ndarray, int, bool]:
    pos = 8
    header: tuple[int, ...] | None = None
    palette: np.ndarray | None = None
    transparency: bytes | None = None
    compressed: list[bytes] = []
    while pos + 8 <= len(raw):
        length, kind = struct.unpack(">I4s", raw[pos : pos + 8])
        body = raw[pos + 8 : pos + 8 + length]
        if len(body) < length:
            raise WorldError(f"{path}: truncated PNG chunk {kind!r}")
        pos += 12 + length
        if kind == b"IHDR":
            if length != 13:
                raise WorldError(f"{path}: bad PNG header")
            header = struct.unpack(">IIBBBBB", body)
            check_size(header[0], header[1], str(path))
        elif header is None:
            raise WorldError(f"{path}: PNG without a header chunk first")
        elif kind == b"PLTE":
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3).astype(np.float64) / 255.0
        elif kind == b"tRNS":
            transparency = body
        elif kind == b"IDAT":
            compressed.append(body)
        elif kind == b"IEND":
            break
    if header is None:
        raise WorldError(f"{path}: PNG without a header chunk")
    width, height, bits, color_type, _compression, _filter, interlace = header
    if color_type not in _PNG_CHANNELS or bits not in (1, 2, 4, 8, 16):
        raise WorldError(f"{path}: unsupported PNG colour type {color_type} / bit depth {bits}")
    if interlace:
        raise WorldError(f"{path}: interlaced PNG is not supported; save the map without interlacing")
    channels = _PNG_CHANNELS[color_type]
    row_bytes = (width * channels * bits + 7) // 8
    expected = height * (row_bytes + 1)
    inflater = zlib.decompressobj()
    try:
        data = inflater.decompress(b"".join(compressed), expected)
    except zlib.error as exc:
        raise WorldError(f"{path}: corrupt PNG image data ({exc})") from None
    if len(data) < expected:
        raise WorldError(f"{path}: truncated PNG: expected {width}x{height} pixels")
    rows = _unfilter(np.frombuffer(data, dtype=np.uint8).reshape(height, row_bytes + 1), channels, bits, path)
    if bits == 16:
        values = rows.reshape(height, -1).view(">u2").astype(np.float64)[:, : width * channels]
    elif bits == 8:
        values = rows.astype(np.float64)
    else:
        values = np.unpackbits(rows, axis=1)[:, : width * bits * channels]
        values = values.reshape(height, -1, bits) @ (1 << np.arange(bits - 1, -1, -1))
        values = values.astype(np.float64)
    values = values.reshape(height, width, channels)
    if color_type == 3:
        if palette is None:
            raise WorldError(f"{path}: palette PNG without a palette")
        index = values[..., 0].astype(np.int64)
        if index.max(initial=0) >= len(palette):
            raise WorldError(f"{path}: PNG palette index out of range")
        rgb = palette[index]
        if transparency is not None:
            alpha = np.ones(len(palette))
            alpha[: len(transparency)] = np.frombuffer(transparency[: len(palette)], dtype=np.uint8) / 255.0
            return np.concatenate([rgb, alpha[index][..., None]], axis=2), 8, True
        return rgb, 8, False
    scaled = values / float((1 << bits) - 1)
    return scaled, bits, color_type in (4, 6)


def _unfilter(rows: np.ndarray, channels: int, bits: int, path: Path) -> np.ndarray:
    """PNG scanlines with their filter byte -> raw bytes uint8[height, row_bytes] (PNG spec, section 9)."""
    step = max(1, channels * bits // 8)
    height, width = rows.shape[0], rows.shape[1] - 1
    out = np.zeros((height, width), dtype=np.uint8)
    prev = np.zeros(width, dtype=np.int64)
    for y in range(height):
        kind = int(rows[y, 0])
        line = rows[y, 1:].astype(np.int64)
        if kind == 0:
            cur = line
        elif kind == 1:  # Sub: a running sum along the row, per byte of a pixel
            padded = np.zeros(-(-width // step) * step, dtype=np.int64)
            padded[:width] = line
            cur = (np.cumsum(padded.reshape(-1, step), axis=0) & 0xFF).reshape(-1)[:width]
        elif kind == 2:
            cur = (line + prev) & 0xFF
        elif kind == 3:
            cur = line.copy()
            for i in range(width):
                left = cur[i - step] if i >= step else 0
                cur[i] = (cur[i] + ((left + prev[i]) >> 1)) & 0xFF
        elif kind == 4:
            cur = line.copy()
            for i in range(width):
                a = int(cur[i - step]) if i >= step else 0
                b = int(prev[i])
                c = int(prev[i - step]) if i >= step else 0
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                cur[i] = (cur[i] + pred) & 0xFF
        else:
            raise WorldError(f"{path}: corrupt PNG (filter type {kind} in row {y})")
        out[y] = cur
        prev = cur
    return out


# --------------------------------------------------------------------------- map_server semantics


def occupancy_from_pixels(pixels: np.ndarray, alpha: bool, *, negate: bool, occupied_thresh: float,
                          free_thresh: float, mode: str) -> np.ndarray:
    """map_server's conversion: pixels float[height, width, channels] (top row first) -> int8[height, width]
    with row 0 the bottom row (module docstring)."""
    color = pixels[..., :-1] if alpha else pixels
    if alpha and mode == "trinary":
        shade = np.concatenate([color, pixels[..., -1:]], axis=2).mean(axis=2)
    else:
        shade = color.mean(axis=2)
    occ = shade if negate else 1.0 - shade
    out = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if mode == "raw":
        value = np.rint(shade * 255.0)
        ok = (value >= FREE) & (value <= OCCUPIED)
        out[ok] = value[ok].astype(np.int8)
    else:
        out[occ > occupied_thresh] = OCCUPIED
        out[occ < free_thresh] = FREE
        if mode == "scale":
            between = (occ <= occupied_thresh) & (occ >= free_thresh)
            scaled = np.rint((occ - free_thresh) / (occupied_thresh - free_thresh) * 100.0)
            out[between] = scaled[between].astype(np.int8)
            if alpha:
                out[pixels[..., -1] < 1.0] = UNKNOWN
    return out[::-1].copy()


def _map_number(data: dict, key: str, source: str, default: float | None) -> float:
    if key not in data:
        if default is None:
            raise WorldError(f"{source}: missing required field {key!r}")
        return default
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise WorldError(f"{source}: field {key!r}: expected a finite number, got {value!r}")
    return float(value)


def map_from_yaml_dict(data: Any, source: str, base_dir: Path) -> OccupancyMap:
    """A parsed nav2 map_server YAML -> OccupancyMap (reads the image it names, relative to base_dir)."""
    if not isinstance(data, dict):
        raise WorldError(f"{source}: expected a YAML mapping (a nav2 map_server map), got {type(data).__name__}")
    for key in data:
        if key not in MAP_YAML_FIELDS:
            raise WorldError(f"{source}: unknown map field {key!r}; nav2 map fields: {', '.join(MAP_YAML_FIELDS)}")
    image = data.get("image")
    if not isinstance(image, str) or not image:
        raise WorldError(f"{source}: field 'image': expected the image file's path, got {image!r}")
    resolution = check_resolution(data.get("resolution"), source)
    origin = data.get("origin", [0.0, 0.0, 0.0])
    ok = isinstance(origin, list) and len(origin) in (2, 3) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in origin
    )
    if not ok:
        raise WorldError(f"{source}: field 'origin': expected [x, y, yaw] of finite numbers, got {origin!r}")
    origin3 = (float(origin[0]), float(origin[1]), float(origin[2]) if len(origin) == 3 else 0.0)
    negate = data.get("negate", 0)
    if negate not in (0, 1) or (not isinstance(negate, (bool, int))):
        raise WorldError(f"{source}: field 'negate': expected 0 or 1, got {negate!r}")
    occupied = _map_number(data, "occupied_thresh", source, 0.65)
    free = _map_number(data, "free_thresh", source, 0.196)
    if not 0.0 <= free < occupied <= 1.0:
        raise WorldError(
            f"{source}: fields 'free_thresh' and 'occupied_thresh': expected 0 <= free_thresh < "
            f"occupied_thresh <= 1, got {free} and {occupied}"
        )
    mode = data.get("mode", "trinary")
    if mode not in MAP_MODES:
        raise WorldError(f"{source}: field 'mode': expected one of {', '.join(MAP_MODES)}, got {mode!r}")
    image_path = Path(image) if Path(image).is_absolute() else base_dir / image
    pixels, _bits, alpha = read_image(image_path)
    values = occupancy_from_pixels(pixels, alpha, negate=bool(negate), occupied_thresh=occupied,
                                   free_thresh=free, mode=mode)
    return OccupancyMap(values, resolution, origin3, source)


def write_pgm(path: Path, gray: np.ndarray) -> None:
    """Write uint8[height, width] (top row first) as a binary PGM (P5): for examples and tests."""
    gray = np.asarray(gray, dtype=np.uint8)
    header = f"P5\n{gray.shape[1]} {gray.shape[0]}\n255\n".encode()
    write_bytes_atomic(path, header + gray.tobytes())


def occupancy_from_grid(width: int, height: int, resolution: float, origin: tuple[float, float, float],
                        data: Any, source: str) -> OccupancyMap:
    """The fields of a `nav_msgs/OccupancyGrid` -> OccupancyMap; WorldError (one line) when the data length
    is not width x height, the size is over the pixel limit, the resolution is not > 0 or a value is not in
    -1..100. data: a sequence of int8 (row 0 the origin's row)."""
    if width < 1 or height < 1:
        raise WorldError(f"{source}: empty map ({width} x {height} cells)")
    check_size(width, height, source)
    resolution = check_resolution(resolution, source, "info.resolution")
    if not all(math.isfinite(v) for v in origin):
        raise WorldError(f"{source}: field 'info.origin': expected finite numbers, got {origin!r}")
    values = np.asarray(data, dtype=np.int8) if not isinstance(data, (bytes, bytearray)) else np.frombuffer(
        bytes(data), dtype=np.int8)
    if values.size != width * height:
        raise WorldError(f"{source}: field 'data': {values.size} values for a {width} x {height} map "
                         f"(expected {width * height})")
    if values.size and (values.min() < UNKNOWN or values.max() > OCCUPIED):
        raise WorldError(f"{source}: field 'data': values must be -1 (unknown) or 0..100")
    return OccupancyMap(values.reshape(height, width).copy(), resolution, tuple(float(v) for v in origin), source)


def yaw_of(x: float, y: float, z: float, w: float) -> float:
    """The rotation about z of a quaternion (x, y, z, w), radians (the yaw of a map's origin)."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
