"""Generate the maps made for this project: the shipped office floor plan and the scale benchmark's maps.

    .venv/bin/python benchmarks/make_maps.py office          # rewrites config/maps/office_map.pgm
    .venv/bin/python benchmarks/make_maps.py grid N DIR      # an N x N cell map world with walls in DIR

The office: 20 m x 15 m at 0.05 m per pixel (400 x 300 pixels), origin (-1, -1) in the map frame, walls
0.15 m thick, as `map_saver` writes a map: 254 free, 0 occupied, 205 unknown (an unscanned store room).
Rooms (map metres): open-plan office in the north (carpeted middle), meeting room north-east, corridor
y 5..8 with a wet patch across it, kitchen (tiles) and lab (with the dock) in the south, each door 1 m or
more wide. config/worlds/office.yaml puts the regions on it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from pedirl_ros.core.maps import write_pgm

FREE_SHADE, WALL_SHADE, UNKNOWN_SHADE = 254, 0, 205
RES = 0.05
ORIGIN = (-1.0, -1.0)
ROOT = Path(__file__).resolve().parents[1]


class Canvas:
    """A grey image addressed in map metres (x right, y up)."""

    def __init__(self, width_m: float, height_m: float, origin: tuple[float, float], res: float) -> None:
        self.res, self.origin = res, origin
        self.pixels = np.full((round(height_m / res), round(width_m / res)), FREE_SHADE, dtype=np.uint8)

    def box(self, x0: float, y0: float, x1: float, y1: float, shade: int) -> None:
        """Fill [x0, x1] x [y0, y1] metres (map frame)."""
        c0, c1 = (round((v - self.origin[0]) / self.res) for v in (x0, x1))
        r0, r1 = (round((v - self.origin[1]) / self.res) for v in (y0, y1))
        h = self.pixels.shape[0]
        self.pixels[h - r1 : h - r0, c0:c1] = shade

    def wall_x(self, x: float, y0: float, y1: float, doors: tuple = ()) -> None:
        """A vertical wall in the metre column [x, x + 0.15], with door gaps (y_a, y_b)."""
        self._wall(lambda a, b: self.box(x, a, x + 0.15, b, WALL_SHADE), y0, y1, doors)

    def wall_y(self, y: float, x0: float, x1: float, doors: tuple = ()) -> None:
        """A horizontal wall in the metre row [y, y + 0.15], with door gaps (x_a, x_b)."""
        self._wall(lambda a, b: self.box(a, y, b, y + 0.15, WALL_SHADE), x0, x1, doors)

    @staticmethod
    def _wall(draw, start: float, end: float, doors: tuple) -> None:
        cursor = start
        for a, b in sorted(doors):
            if a > cursor:
                draw(cursor, a)
            cursor = b
        if end > cursor:
            draw(cursor, end)


def office() -> np.ndarray:
    """The office floor plan, uint8[300, 400], top row first (module docstring)."""
    c = Canvas(20.0, 15.0, ORIGIN, RES)
    # outer walls, inside the outermost metre of cells
    c.wall_y(-1.0, -1.0, 19.0)
    c.wall_y(13.85, -1.0, 19.0)
    c.wall_x(-1.0, -1.0, 14.0)
    c.wall_x(18.85, -1.0, 14.0)
    # corridor y 5..8: south wall (row 5) with doors to the office, kitchen x2 and lab; north wall (row 8)
    c.wall_y(5.0, -1.0, 19.0, doors=((1.0, 2.0), (6.0, 7.0), (10.0, 11.0), (15.0, 16.0)))
    c.wall_y(8.0, -1.0, 19.0, doors=((0.0, 2.0), (14.0, 15.0)))
    # south rooms: office | kitchen | lab
    c.wall_x(5.0, -1.0, 5.0)
    c.wall_x(12.0, -1.0, 5.0)
    # north: open plan | meeting room, a door between them
    c.wall_x(11.0, 8.0, 14.0, doors=((10.0, 11.0),))
    # furniture: desks in the open plan and the south office, a table in the meeting room, a kitchen island
    for x in (1.0, 4.0, 7.0):
        c.box(x, 11.0, x + 1.5, 11.6, WALL_SHADE)
    c.box(0.0, 1.0, 1.6, 1.6, WALL_SHADE)
    c.box(13.0, 10.0, 16.0, 11.0, WALL_SHADE)
    c.box(8.0, 1.5, 9.0, 2.5, WALL_SHADE)
    # never scanned: the store room in the lab's north-east corner
    c.box(17.0, 3.0, 18.85, 5.0, UNKNOWN_SHADE)
    return c.pixels


def grid_world(n: int, folder: Path, n_hypotheses: int = 16, seed: int = 0) -> Path:
    """An n x n cell map world at 1 m cells, 0.25 m pixels: a wall every ~n/4 cells with doors, four
    features in random rectangles, 16 hypotheses (every reward combination of the four features), start in
    the lower-left corner, the dock in the upper right. Returns the world file."""
    rng = np.random.default_rng(seed)
    res, k = 0.25, 4
    pixels = np.full((n * k, n * k), FREE_SHADE, dtype=np.uint8)
    spacing = max(4, n // 4)
    for w in range(spacing, n - 3, spacing):
        pixels[:, w * k : w * k + 1] = WALL_SHADE  # a vertical wall in cell column w, top row first
        doors = rng.choice(np.arange(1, n - 1), size=max(2, n // 12), replace=False)
        for d in doors:
            pixels[(n - 1 - d) * k : (n - d) * k, w * k : w * k + 1] = FREE_SHADE
    folder.mkdir(parents=True, exist_ok=True)
    write_pgm(folder / f"grid{n}_map.pgm", pixels)
    (folder / f"grid{n}_map.yaml").write_text(
        f"image: grid{n}_map.pgm\nresolution: {res}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\nmode: trinary\n"
    )
    names = ["a", "b", "c", "d"]
    regions = []
    for i in range(max(4, n * n // 60)):
        f = names[i % 4]
        x0, y0 = rng.uniform(0, n - 3, size=2)
        w, h = rng.uniform(1.5, max(2.0, n / 6), size=2)
        x1, y1 = min(n, x0 + w), min(n, y0 + h)
        regions.append(f"  - {{feature: {f}, polygon: [[{x0:.2f}, {y0:.2f}], [{x1:.2f}, {y0:.2f}], "
                       f"[{x1:.2f}, {y1:.2f}], [{x0:.2f}, {y1:.2f}]]}}")
    regions.append(f"  - {{feature: dock, polygon: [[{n - 2}, {n - 2}], [{n - 1}, {n - 2}], [{n - 1}, {n - 1}], "
                   f"[{n - 2}, {n - 1}]]}}")
    hyps = []
    for code in range(n_hypotheses):
        bad = {names[j]: -2 for j in range(4) if code >> j & 1}
        label = "".join("x" if code >> j & 1 else "o" for j in range(4))
        hyps.append(f"  {label}: {{{', '.join(f'{f}: {v}' for f, v in bad.items())}}}")
    text = "\n".join([
        f"name: grid{n}_map", f"map: grid{n}_map.yaml", "cell_size: 1.0",
        "features:", "  floor: {color: '#f7f7f7'}", "  a: {color: '#f28e2b'}", "  b: {color: '#9b6fc3'}",
        "  c: {color: '#5fc6d6'}", "  d: {color: '#8bc34a'}", "  dock: {color: '#f5d53f', absorbing: true, label: D}",
        "regions:", *regions, "start_m: [0.5, 0.5]", "rewards: {dock: 10}", "hypotheses:", *hyps, "",
    ])
    path = folder / f"grid{n}.yaml"
    path.write_text(text)
    return path


def main(argv: list[str]) -> int:
    if argv[:1] == ["office"]:
        out = ROOT / "config" / "maps" / "office_map.pgm"
        out.parent.mkdir(parents=True, exist_ok=True)
        write_pgm(out, office())
        print(f"wrote {out}")
        return 0
    if argv[:1] == ["grid"] and len(argv) == 3:
        print(grid_world(int(argv[1]), Path(argv[2])))
        return 0
    print(__doc__)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
