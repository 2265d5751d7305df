"""Regenerate the small recordings in this folder: `python test/data/bags/make_fixtures.py`.

- killed.mcap: 4 synthetic exp2 episodes (show/ and do/) written by pedirl_ros.bag.writer.BagWriter, the
  writer "killed" (no summary, no footer) and the file cut inside its last chunk, as SIGKILL leaves it;
- empty.mcap: zero bytes; not_mcap.mcap: a text file with an .mcap name.
corner2x2.yaml is hand-written (the world of the hand computation in test_analyze.py).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pedirl_ros.bag.synthetic import write_synthetic
from pedirl_ros.core.world import load_world

HERE = Path(__file__).parent


def main() -> None:
    tmp = HERE / "killed.tmp"
    write_synthetic(tmp, load_world("exp2"), 4, np.random.default_rng(7), chunk_size=1500, close=False)
    data = tmp.read_bytes()
    tmp.unlink()
    (HERE / "killed.mcap").write_bytes(data[: len(data) - 200])
    (HERE / "empty.mcap").write_bytes(b"")
    (HERE / "not_mcap.mcap").write_text("time,x,y\n0,0.5,2.5\n")


if __name__ == "__main__":
    main()
