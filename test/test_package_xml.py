"""package.xml declares every third-party module the package (and its tests) import, so that
`rosdep install` gives a ROS user everything: each import maps to one rosdep key, exec_depend for the
package, test_depend (or exec_depend) for the tests; each key is a ROS package, a key of rosdistro's rosdep
database, or one defined in rosdep/pedirl_ros.yaml."""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]

IMPORT_KEYS = {
    "rclpy": "rclpy", "rcl_interfaces": "rcl_interfaces", "std_msgs": "std_msgs", "std_srvs": "std_srvs",
    "geometry_msgs": "geometry_msgs", "nav_msgs": "nav_msgs", "visualization_msgs": "visualization_msgs",
    "diagnostic_msgs": "diagnostic_msgs", "builtin_interfaces": "builtin_interfaces",
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "mcap": "python3-mcap-pip", "mcap_ros2": "mcap-ros2-support",
    "lz4": "python3-lz4", "zstandard": "python3-zstandard", "pandas": "python3-pandas",
    "starlette": "python3-starlette", "uvicorn": "python3-uvicorn",
    "pytest": "python3-pytest", "hypothesis": "python3-hypothesis", "rosbags": "python3-rosbags-pip",
    "playwright": "python3-playwright-pip",
}
"""Top-level module -> rosdep key. A new third-party import needs a line here and a package.xml entry."""

ROSDISTRO_KEYS = {
    "python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib", "mcap-ros2-support",
    "python3-pandas", "python3-uvicorn", "python3-pytest", "python3-hypothesis", "python3-rosbags-pip",
    "python3-colcon-common-extensions",
}
"""Keys of rosdistro's rosdep/python.yaml (looked up there; the other non-ROS keys are ours)."""

TOOLS = {"python3-colcon-common-extensions": "colcon, run as a program by test/test_colcon.py"}
"""Keys needed by tests as programs, not imports."""


def _modules(folder: str) -> set[str]:
    """Top-level third-party modules imported anywhere in `folder` (import statements, and the string
    arguments of pytest.importorskip / importlib.import_module)."""
    local = {"pedirl_ros"}
    for own in ("test", "benchmarks"):  # their helper modules import each other
        local |= {p.stem for p in (ROOT / own).rglob("*.py")} | {p.name for p in (ROOT / own).rglob("*") if p.is_dir()}
    found = set()
    for path in (ROOT / folder).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                  and node.func.attr in ("importorskip", "import_module") and node.args
                  and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
                names = [node.args[0].value]
            found |= {n.split(".")[0] for n in names}
    return {m for m in found if m not in sys.stdlib_module_names and m not in local and m != "__future__"}


def _depends() -> dict[str, set[str]]:
    root = ET.parse(ROOT / "package.xml").getroot()
    out: dict[str, set[str]] = {}
    for tag in ("depend", "exec_depend", "test_depend", "build_depend", "buildtool_depend"):
        out[tag] = {e.text.strip() for e in root.findall(tag)}
    return out


def _ros_packages() -> set[str]:
    """ROS packages installed next to this interpreter (share/<pkg>/package.xml), e.g. the ros extra."""
    return {p.parent.name for p in (Path(sys.prefix) / "share").glob("*/package.xml")}


def test_every_import_of_the_package_is_an_exec_depend() -> None:
    deps = _depends()
    run = deps["exec_depend"] | deps["depend"]
    modules = _modules("pedirl_ros")
    assert modules - set(IMPORT_KEYS) == set(), "imports without a rosdep key in IMPORT_KEYS"
    missing = {m: IMPORT_KEYS[m] for m in modules if IMPORT_KEYS[m] not in run}
    assert missing == {}, "add these to package.xml as <exec_depend>"


def test_every_import_of_the_tests_is_declared() -> None:
    deps = _depends()
    declared = deps["exec_depend"] | deps["depend"] | deps["test_depend"]
    modules = _modules("test") | _modules("benchmarks")
    assert modules - set(IMPORT_KEYS) == set(), "imports without a rosdep key in IMPORT_KEYS"
    assert {m: IMPORT_KEYS[m] for m in modules if IMPORT_KEYS[m] not in declared} == {}
    assert set(TOOLS) <= deps["test_depend"]


def test_every_key_resolves() -> None:
    """Each declared key is a ROS package, a rosdistro key, or defined in rosdep/pedirl_ros.yaml."""
    ours = yaml.safe_load((ROOT / "rosdep" / "pedirl_ros.yaml").read_text())
    ros = {k for k in IMPORT_KEYS.values() if not k.startswith("python3-") and k != "mcap-ros2-support"}
    installed = _ros_packages()
    for key in set().union(*_depends().values()):
        if key in ros:
            assert not installed or key in installed, f"ROS package {key}"
        else:
            assert key in ROSDISTRO_KEYS or key in ours, f"{key}: not a known rosdep key"
    for key, rules in ours.items():
        assert key not in ROSDISTRO_KEYS and {"debian", "ubuntu"} <= set(rules), key
