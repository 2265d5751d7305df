"""The ament_python package layout: package.xml, the data_files setup.py installs, the CI entry point."""

from __future__ import annotations

import configparser
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_package_xml_is_format_3_ament_python() -> None:
    root = ET.parse(ROOT / "package.xml").getroot()
    assert root.get("format") == "3" and root.findtext("name") == "pedirl_ros"
    deps = {e.text for e in root.findall("exec_depend")}
    assert {"rclpy", "std_msgs", "geometry_msgs", "python3-numpy"} <= deps
    assert root.find("export/build_type").text == "ament_python"


def test_setup_installs_the_share_files() -> None:
    code = (
        "import runpy, setuptools, json\n"
        "captured = {}\n"
        "setuptools.setup = lambda **kw: captured.update(kw)\n"
        "runpy.run_path('setup.py')\n"
        "print(json.dumps(captured['data_files']))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    import json

    data_files = {dest: files for dest, files in json.loads(out.stdout)}
    assert data_files["share/ament_index/resource_index/packages"] == ["resource/pedirl_ros"]
    assert "package.xml" in data_files["share/pedirl_ros"]
    worlds = data_files["share/pedirl_ros/config/worlds"]
    assert "config/worlds/exp1.yaml" in worlds and "config/worlds/exp2.yaml" in worlds
    assert "share/pedirl_ros/msg_docs" in data_files
    assert data_files["share/pedirl_ros/launch"] == ["launch/demo.launch.py", "launch/robot.launch.py"]
    assert "config/params/demo.yaml" in data_files["share/pedirl_ros/config/params"]
    assert (ROOT / "resource" / "pedirl_ros").is_file()


def test_dependencies_are_pinned_in_setup_cfg() -> None:
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg")
    requirements = [r for r in cfg["options"]["install_requires"].splitlines() if r.strip()]
    for extra in cfg["options.extras_require"].values():
        requirements += [r for r in extra.splitlines() if r.strip()]
    assert requirements and all("==" in r for r in requirements)
    assert any(r.startswith("ros-rclpy==9.1.2") for r in cfg["options.extras_require"]["ros"].splitlines())


def test_ci_runs_the_readme_test_command() -> None:
    readme_head = "\n".join((ROOT / "README.md").read_text().splitlines()[:12])
    assert "make test" in readme_head and "make demo" in readme_head
    ci = [line for line in (ROOT / ".ci" / "run").read_text().splitlines() if line and not line.startswith("#")]
    assert ci[-1].strip() == "make test"
