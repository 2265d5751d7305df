"""ament_python package set-up: console scripts and the files ROS 2 expects in share/."""

from glob import glob
import os

from setuptools import setup

PACKAGE = "pedirl_ros"


def _tree(src: str) -> list[tuple[str, list[str]]]:
    """data_files entries that install the folder `src` under share/pedirl_ros, keeping sub-folders."""
    entries = []
    for folder, _dirs, files in os.walk(src):
        if files:
            entries.append((os.path.join("share", PACKAGE, folder), [os.path.join(folder, f) for f in sorted(files)]))
    return entries


setup(
    # Here, not in setup.cfg: from setup.cfg setuptools hands colcon a SpecifierSet it cannot read.
    python_requires=">=3.11",
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/msg_docs", sorted(glob("msg_docs/*"))),
        (f"share/{PACKAGE}/launch", sorted(glob("launch/*.launch.py"))),
        *_tree("config"),
    ],
)
