"""Map worlds: nav2 map_server YAML + PGM/PNG images (hand-built here), regions, the blocking rule, and bad
input as one line naming the file and field (library: WorldError; CLI: exit 2)."""

from __future__ import annotations

import math
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
import yaml
from support.maps import BLACK, GREY, WHITE, office_like

from pedirl_ros.cli.main import main as pedirl_main
from pedirl_ros.core.errors import WorldError
from pedirl_ros.core.map_world import load_map_file
from pedirl_ros.core.maps import MAX_MAP_PIXELS, occupancy_from_pixels, read_image, write_pgm
from pedirl_ros.core.world import load_world


def write_png(path: Path, pixels: np.ndarray, color_type: int = 0, bits: int = 8, filters: tuple = (0,)) -> None:
    """A PNG of uint pixels [height, width, channels], each row with the next of `filters` (types 0..4)."""
    height, width = pixels.shape[:2]
    channels = pixels.shape[2] if pixels.ndim == 3 else 1
    if bits == 16:
        rows = pixels.reshape(height, width * channels).astype(">u2").view(np.uint8).reshape(height, -1)
    elif bits == 8:
        rows = pixels.reshape(height, width * channels).astype(np.uint8)
    else:
        flat = pixels.reshape(height, width * channels).astype(np.uint8)
        bitplanes = ((flat[..., None] >> np.arange(bits - 1, -1, -1)) & 1).reshape(height, -1)
        rows = np.packbits(bitplanes, axis=1)
    step = max(1, channels * bits // 8)
    out = bytearray()
    prev = np.zeros(rows.shape[1], dtype=np.int64)
    for y in range(height):
        kind = filters[y % len(filters)]
        cur = rows[y].astype(np.int64)
        left = np.concatenate([np.zeros(step, dtype=np.int64), cur[:-step]])
        upleft = np.concatenate([np.zeros(step, dtype=np.int64), prev[:-step]])
        if kind == 0:
            enc = cur
        elif kind == 1:
            enc = cur - left
        elif kind == 2:
            enc = cur - prev
        elif kind == 3:
            enc = cur - (left + prev) // 2
        else:
            p = left + prev - upleft
            pa, pb, pc = abs(p - left), abs(p - prev), abs(p - upleft)
            enc = cur - np.where((pa <= pb) & (pa <= pc), left, np.where(pb <= pc, prev, upleft))
        out += bytes([kind]) + bytes((enc & 0xFF).astype(np.uint8))
        prev = cur

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    ihdr = struct.pack(">IIBBBBB", width, height, bits, color_type, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(bytes(out)))
                     + chunk(b"IEND", b""))


def test_pgm_world_grid_regions_origin_and_start(tmp_path: Path) -> None:
    world = load_world(office_like(tmp_path))
    # 12 x 8 pixels of 0.5 m, cells of 1 m = 2 x 2 pixels: a 6 x 4 grid; the border pixels block the
    # border cells, the stub (image rows 4..7 = map rows 0..3, column 6) blocks cells (3, 0) and (3, 1).
    assert (world.width, world.height) == (6, 4)
    free = {tuple(c) for c in world.state_cells.tolist()}
    assert free == {(x, y) for x in range(1, 5) for y in range(1, 3)} - {(3, 1)}
    assert world.frame is not None and world.frame.cell_size == 1.0
    assert (world.frame.origin_x, world.frame.origin_y) == (-1.0, 2.0)
    # start_m (0.5, 3.5) m -> (1.5, 1.5) in grid cells from the origin -> cell (1, 1)
    assert world.cell(world.start) == (1, 1)
    # carpet: map x in [0, 3], y in [3, 5] -> grid x in [1, 4], y in [1, 3]: centres of cells x 1..3, y 1..2
    # dock (later, wins): grid [4, 5] x [1, 2] -> cell (4, 1).
    by_cell = {world.cell(s): world.features[world.state_feature[s]] for s in range(world.n_states)}
    assert by_cell[(4, 1)] == "dock" and world.absorbing[world.state((4, 1))]
    assert {c for c, f in by_cell.items() if f == "carpet"} == {(1, 1), (2, 1), (1, 2), (2, 2), (3, 2)}
    assert by_cell[(4, 2)] == "floor"
    assert world.labels == {(4, 1): "D"}
    assert world.frame.cell_center((4, 1)) == (3.5, 3.5)


def test_start_m_is_snapped_to_its_cell(tmp_path: Path) -> None:
    world = load_world(office_like(tmp_path, world_extra={"start_m": [0.01, 3.99]}))
    assert world.cell(world.start) == (1, 1)
    world = load_world(office_like(tmp_path, world_extra={"start_m": [1.99, 4.01]}))
    assert world.cell(world.start) == (2, 2)


def test_later_regions_win(tmp_path: Path) -> None:
    regions = [{"feature": "dock", "polygon": [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [3.0, 4.0]]},
               {"feature": "carpet", "polygon": [[0.0, 3.0], [3.4, 3.0], [3.4, 5.0], [0.0, 5.0]]},
               {"feature": "dock", "polygon": [[0.0, 4.0], [1.0, 4.0], [1.0, 5.0], [0.0, 5.0]]}]
    world = load_world(office_like(tmp_path, world_extra={"regions": regions}))
    by_cell = {world.cell(s): world.features[world.state_feature[s]] for s in range(world.n_states)}
    assert by_cell[(4, 1)] == "dock"  # 3.4 does not reach the centre 4.5 of cell 4 ...
    assert by_cell[(1, 2)] == "dock"  # ... and the last dock covers cell (1, 2) over the carpet
    assert by_cell[(2, 2)] == "carpet"


def test_rotated_origin_places_cells_and_regions(tmp_path: Path) -> None:
    image = np.full((4, 6), WHITE, dtype=np.uint8)
    write_pgm(tmp_path / "r.pgm", image)
    (tmp_path / "r.yaml").write_text(yaml.safe_dump({"image": "r.pgm", "resolution": 1.0,
                                                     "origin": [10.0, 0.0, math.pi / 2]}))
    # the grid's x axis points along map +y, its y axis along map -x
    world_yaml = {"map": "r.yaml", "cell_size": 1.0,
                  "features": {"dock": {"absorbing": True}},
                  "regions": [{"feature": "dock", "polygon": [[9.0, 5.0], [10.0, 5.0], [10.0, 6.0], [9.0, 6.0]]}],
                  "start_m": [9.5, 0.5], "hypotheses": {"h": {}}}
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(world_yaml))
    world = load_world(tmp_path / "w.yaml")
    assert world.cell(world.start) == (0, 0)
    assert [world.cell(s) for s in np.flatnonzero(world.absorbing)] == [(5, 0)]
    x, y = world.frame.cell_center((5, 0))
    assert (round(x, 9), round(y, 9)) == (9.5, 5.5)


@pytest.mark.parametrize("negate", [0, 1])
def test_negate_and_thresholds_follow_map_server(negate: int) -> None:
    shades = np.array([[0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0]])[..., None]
    values = occupancy_from_pixels(shades, False, negate=bool(negate), occupied_thresh=0.65, free_thresh=0.196,
                                   mode="trinary")
    occ = shades[..., 0] if negate else 1 - shades[..., 0]
    expected = np.where(occ > 0.65, 100, np.where(occ < 0.196, 0, -1))
    assert values.tolist() == expected.tolist()
    # thresholds move the boundary: everything above 0.05 occupancy is occupied
    strict = occupancy_from_pixels(shades, False, negate=False, occupied_thresh=0.05, free_thresh=0.01,
                                   mode="trinary")
    assert strict.tolist() == [[100, 100, 100, 100, 100, 100, 0]]


def test_scale_and_raw_modes() -> None:
    shades = np.array([[1.0, 0.5, 0.0]])[..., None]
    scale = occupancy_from_pixels(shades, False, negate=False, occupied_thresh=0.65, free_thresh=0.196,
                                  mode="scale")
    assert scale.tolist() == [[0, round((0.5 - 0.196) / (0.65 - 0.196) * 100), 100]]
    raw = occupancy_from_pixels(np.array([[0, 50, 100, 200]])[..., None] / 255.0, False, negate=False,
                                occupied_thresh=0.65, free_thresh=0.196, mode="raw")
    assert raw.tolist() == [[0, 50, 100, -1]]


def test_rows_are_flipped_to_occupancy_grid_order() -> None:
    pixels = np.array([[0.0], [1.0]])[..., None]  # top black (occupied), bottom white (free)
    values = occupancy_from_pixels(pixels, False, negate=False, occupied_thresh=0.65, free_thresh=0.196,
                                   mode="trinary")
    assert values[:, 0].tolist() == [0, 100]  # row 0 = bottom


def test_trinary_unknown_pixel_blocks_and_block_fraction_relaxes(tmp_path: Path) -> None:
    image = np.full((8, 12), WHITE, dtype=np.uint8)
    image[0, :] = image[-1, :] = BLACK
    image[:, 0] = image[:, -1] = BLACK
    image[4, 4] = GREY  # one unknown pixel in cell (2, 1)
    strict = load_world(office_like(tmp_path, image=image))
    assert not strict.has_cell((2, 1))
    relaxed = load_world(office_like(tmp_path, image=image, world_extra={"block_fraction": 0.5}))
    assert relaxed.has_cell((2, 1))
    assert relaxed.has_cell((0, 1))  # half of its pixels are wall: not MORE than half
    assert not relaxed.has_cell((0, 0))  # a corner cell, 3 of 4 pixels wall


def test_png_every_filter_and_colour_type_reads_like_the_pgm(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    gray = rng.integers(0, 256, size=(7, 9)).astype(np.uint8)
    write_pgm(tmp_path / "g.pgm", gray)
    reference, _, _ = read_image(tmp_path / "g.pgm")
    write_png(tmp_path / "g.png", gray, 0, 8, filters=(0, 1, 2, 3, 4))
    pixels, _, alpha = read_image(tmp_path / "g.png")
    assert not alpha and np.array_equal(pixels, reference)
    rgb = np.stack([gray, gray, gray], axis=2)
    write_png(tmp_path / "c.png", rgb, 2, 8, filters=(4, 3, 1))
    pixels, _, _ = read_image(tmp_path / "c.png")
    assert np.allclose(pixels.mean(axis=2), reference[..., 0])
    rgba = np.concatenate([rgb, np.full((7, 9, 1), 255, np.uint8)], axis=2)
    write_png(tmp_path / "a.png", rgba, 6, 8, filters=(2, 4))
    pixels, _, alpha = read_image(tmp_path / "a.png")
    assert alpha and np.allclose(pixels[..., :3].mean(axis=2), reference[..., 0])
    wide = gray.astype(np.uint16) * 257
    write_png(tmp_path / "w.png", wide, 0, 16, filters=(1, 4))
    pixels, _, _ = read_image(tmp_path / "w.png")
    assert np.allclose(pixels, reference)
    bw = (gray > 127).astype(np.uint8)
    write_png(tmp_path / "b.png", bw, 0, 1)
    pixels, _, _ = read_image(tmp_path / "b.png")
    assert np.array_equal(pixels[..., 0], bw.astype(float))


def test_png_map_gives_the_same_world_as_the_pgm(tmp_path: Path) -> None:
    pgm = load_world(office_like(tmp_path))
    image = np.full((8, 12), WHITE, dtype=np.uint8)
    image[0, :] = image[-1, :] = BLACK
    image[:, 0] = image[:, -1] = BLACK
    image[4:, 6] = BLACK
    write_png(tmp_path / "m.png", image, 0, 8, filters=(1, 2))
    png = load_world(office_like(tmp_path, image=image, image_name="m.png"))
    assert np.array_equal(pgm.state_cells, png.state_cells)
    assert np.array_equal(pgm.state_feature, png.state_feature)


def test_shipped_and_map_worlds_print_ascii(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert pedirl_main(["worlds", str(office_like(tmp_path))]) == 0
    out = capsys.readouterr().out
    grid = [line for line in out.splitlines() if line and set(line) <= set("#.cDS")]
    assert grid == ["######", "#ccc.#", "#Sc#D#", "######"]
    assert "D  dock, absorbing" in out and "#  blocked" in out
    assert pedirl_main(["worlds", "exp2"]) == 0
    assert "Sopccg" in capsys.readouterr().out


def test_plan_runs_on_a_map_world(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = office_like(tmp_path)
    assert pedirl_main(["plan", "--world", str(path), "--reward", "carpet_bad", "--lmax", "6", "--top", "1"]) == 0
    assert "world tiny_office" in capsys.readouterr().out


def _bad(tmp_path: Path, capsys: pytest.CaptureFixture, path: Path, *needles: str) -> None:
    with pytest.raises(WorldError) as info:
        load_world(path)
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, message
    assert pedirl_main(["worlds", str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needles[0] in err


@pytest.mark.parametrize(("world_extra", "needles"), [
    ({"start_m": [2.5, 3.5]}, ("w.yaml", "start_m", "blocked cell (3, 1)")),
    ({"start_m": [40.0, 3.5]}, ("w.yaml", "start_m", "off the 6x4 grid")),
    ({"start_m": [3.5, 3.5]}, ("w.yaml", "start_m", "absorbing")),
    ({"regions": [{"feature": "dock", "polygon": [[2.0, 3.0], [2.9, 3.0], [2.9, 4.0]]}]},
     ("w.yaml", "regions", "blocked")),
    ({"regions": [{"feature": "dock", "polygon": [[30.0, 3.0], [31.0, 3.0], [31.0, 4.0]]}]},
     ("w.yaml", "regions[0].polygon", "outside the map")),
    ({"regions": [{"feature": "mud", "polygon": [[0.0, 3.0], [1.0, 3.0], [1.0, 4.0]]}]},
     ("w.yaml", "regions[0].feature", "unknown feature 'mud'")),
    ({"cell_size": 0.7}, ("w.yaml", "cell_size", "not a whole multiple")),
    ({"cell_size": 0.0}, ("w.yaml", "cell_size")),
    ({"cell_size": 50.0}, ("w.yaml", "cell_size", "larger than")),
    ({"map": "nope.yaml"}, ("w.yaml", "map", "no such map file")),
    ({"grid": ". g"}, ("w.yaml", "grid", "symbol-grid")),
    ({"block_fraction": 1.0}, ("w.yaml", "block_fraction")),
])
def test_bad_world_is_one_line_naming_the_field(tmp_path: Path, capsys: pytest.CaptureFixture, world_extra: dict,
                                                 needles: tuple[str, ...]) -> None:
    _bad(tmp_path, capsys, office_like(tmp_path, world_extra=world_extra), *needles)


@pytest.mark.parametrize(("map_extra", "needles"), [
    ({"resolution": 0}, ("m.yaml", "resolution")),
    ({"resolution": -0.05}, ("m.yaml", "resolution")),
    ({"resolution": float("nan")}, ("m.yaml", "resolution")),
    ({"image": "missing.pgm"}, ("missing.pgm", "no such image")),
    ({"mode": "fancy"}, ("m.yaml", "mode")),
    ({"negate": 2}, ("m.yaml", "negate")),
    ({"free_thresh": 0.9}, ("m.yaml", "free_thresh")),
    ({"origin": [0.0]}, ("m.yaml", "origin")),
    ({"negat": 1}, ("m.yaml", "negat")),
])
def test_bad_map_yaml_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture, map_extra: dict,
                                  needles: tuple[str, ...]) -> None:
    _bad(tmp_path, capsys, office_like(tmp_path, map_extra=map_extra), *needles)


def test_image_not_an_image_truncated_or_of_another_size(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    path = office_like(tmp_path)
    (tmp_path / "m.pgm").write_text("hello, I am a text file\n")
    _bad(tmp_path, capsys, path, "m.pgm", "not a PGM")
    (tmp_path / "m.pgm").write_bytes(b"P5\n12 8\n255\n" + bytes(50))
    _bad(tmp_path, capsys, path, "m.pgm", "truncated")
    # the image of another size than the world expects: a 1 x 1 map is smaller than one 1 m cell
    write_pgm(tmp_path / "m.pgm", np.full((1, 1), WHITE, np.uint8))
    _bad(tmp_path, capsys, path, "w.yaml", "cell_size", "larger than")
    (tmp_path / "m.pgm").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage")
    _bad(tmp_path, capsys, path, "m.pgm", "PNG")


@pytest.mark.parametrize("kind", ["pgm", "png"])
def test_enormous_image_refused_from_its_header(tmp_path: Path, capsys: pytest.CaptureFixture, kind: str) -> None:
    path = office_like(tmp_path, map_extra={"image": f"big.{kind}"})
    if kind == "pgm":
        (tmp_path / "big.pgm").write_bytes(b"P5\n20000 20000\n255\n")  # header only: never decoded
    else:
        ihdr = struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0)
        body = struct.pack(">I", 13) + b"IHDR" + ihdr + struct.pack(">I", zlib.crc32(b"IHDR" + ihdr))
        (tmp_path / "big.png").write_bytes(b"\x89PNG\r\n\x1a\n" + body)
    _bad(tmp_path, capsys, path, f"big.{kind}", "20000x20000", f"{MAX_MAP_PIXELS:,}")


def test_map_file_alone_reads_as_an_occupancy_grid(tmp_path: Path) -> None:
    office_like(tmp_path)
    occupancy = load_map_file(tmp_path / "m.yaml")
    assert occupancy.data.shape == (8, 12) and occupancy.resolution == 0.5
    assert occupancy.data[0].tolist() == [100] * 12 and occupancy.data[1, 1] == 0


def test_shipped_office_example() -> None:
    root = Path(__file__).resolve().parents[2]
    occupancy = load_map_file(root / "config" / "maps" / "office_map.yaml")
    assert occupancy.data.shape == (300, 400) and occupancy.resolution == 0.05  # 20 m x 15 m
    assert {0, 100, -1} <= set(np.unique(occupancy.data).tolist())  # free, walls, the unscanned store room
    world = load_world("office")
    assert (world.width, world.height, world.n_hypotheses) == (20, 15, 8)
    assert {"carpet", "tiles", "wet", "dock"} <= set(world.features)
    for f in ("carpet", "tiles", "wet"):
        assert (world.state_feature == world.features.index(f)).sum() >= 4
    assert world.distance_to_absorbing()[world.start] > 0
    assert world.frame is not None and (world.frame.origin_x, world.frame.origin_y) == (-1.0, -1.0)


def _plain_value_iteration(world, discount: float) -> np.ndarray:
    """Synchronous value iteration over every state until nothing moves (the textbook loop)."""
    available = world.next_state >= 0
    nxt = np.where(available, world.next_state, 0)
    value = np.zeros(world.reward.shape)
    for _ in range(100_000):
        cont = np.where(world.absorbing, 0.0, value)
        q = np.where(available[None], world.reward[:, nxt] + discount * cont[:, nxt], -np.inf)
        new = np.where(np.isfinite(q.max(axis=2)), q.max(axis=2), 0.0)
        new[:, world.absorbing] = 0.0
        if np.max(np.abs(new - value)) <= 1e-12:
            break
        value = new
    return value


@pytest.mark.parametrize("discount", [0.99, 0.8])
def test_changed_set_value_iteration_matches_the_plain_loop(tmp_path: Path, discount: float) -> None:
    from pedirl_ros.core.planning import value_iteration

    rng = np.random.default_rng(5)
    image = np.where(rng.random((40, 48)) < 0.15, BLACK, WHITE).astype(np.uint8)
    image[:, :2] = WHITE
    regions = [{"feature": "carpet", "polygon": [[0.0, 3.0], [4.0, 3.0], [4.0, 6.0], [0.0, 6.0]]},
               {"feature": "dock", "polygon": [[-1.0, 2.0], [0.0, 2.0], [0.0, 3.0], [-1.0, 3.0]]}]
    # carpet rewards +1 in one hypothesis: loops pay, values converge only through the discount
    world = load_world(office_like(tmp_path, image=image, world_extra={
        "regions": regions, "start_m": [-0.7, 15.5], "hypotheses": {"a": {}, "b": {"carpet": 1}, "c": {"carpet": -3}},
        "discount": discount}))
    q = value_iteration(world)
    v = np.where(world.absorbing, 0.0, q.max(axis=2))
    v = np.where(np.isfinite(v), v, 0.0)
    assert np.allclose(v, _plain_value_iteration(world, discount), atol=1e-8)
