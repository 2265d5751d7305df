"""A small map world (nav2 map YAML + PGM and its world YAML) for the map and live-map tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from pedirl_ros.core.maps import write_pgm

WHITE, BLACK, GREY = 254, 0, 205  # map_saver's free, occupied and unknown shades


def office_like(tmp_path: Path, image: np.ndarray | None = None, map_extra: dict | None = None,
                world_extra: dict | None = None, image_name: str = "m.pgm") -> Path:
    """A 6 x 4 m map at 0.5 m/pixel (12 x 8 pixels), walls around, a wall stub; world at 1 m cells."""
    if image is None:
        image = np.full((8, 12), WHITE, dtype=np.uint8)
        image[0, :] = image[-1, :] = BLACK
        image[:, 0] = image[:, -1] = BLACK
        image[4:, 6] = BLACK  # a wall stub from the top (rows 4..7 counted from the top)
    if image_name.endswith(".pgm"):
        write_pgm(tmp_path / image_name, image)
    map_yaml = {"image": image_name, "resolution": 0.5, "origin": [-1.0, 2.0, 0.0], "negate": 0,
                "occupied_thresh": 0.65, "free_thresh": 0.196} | (map_extra or {})
    (tmp_path / "m.yaml").write_text(yaml.safe_dump(map_yaml))
    world = {
        "name": "tiny_office", "map": "m.yaml", "cell_size": 1.0,
        "features": {"floor": {"color": "#ffffff"}, "carpet": {"color": "#9b6fc3"},
                     "dock": {"color": "#f5d53f", "absorbing": True, "label": "D"}},
        "regions": [{"feature": "carpet", "polygon": [[0.0, 3.0], [3.0, 3.0], [3.0, 5.0], [0.0, 5.0]]},
                    {"feature": "dock", "polygon": [[3.0, 3.0], [4.0, 3.0], [4.0, 4.0], [3.0, 4.0]]}],
        "start_m": [0.5, 3.5],
        "rewards": {"floor": 0, "carpet": 0, "dock": 10},
        "hypotheses": {"carpet_ok": {}, "carpet_bad": {"carpet": -2}},
    } | (world_extra or {})
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(world, sort_keys=False))
    return path
