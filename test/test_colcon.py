"""The package as a ROS 2 user builds it: `colcon build` in a scratch workspace, the install tree, the
installed planner started with `--params-file`, and every file and executable the launch files name.

colcon comes from colcon-common-extensions (the test extra). The workspace holds a copy of the package's
files; the build takes ~10 s on a quiet machine and is bounded by BUILD_TIMEOUT_S. `launch` itself is not
on PyPI, so the launch files are checked by reading them: every `Node(executable=...)` must be installed
in lib/pedirl_ros and every `PathJoinSubstitution([FindPackageShare("pedirl_ros"), ...])` must exist.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "pedirl_ros"
BUILD_TIMEOUT_S = 300
SOURCES = ("package.xml", "setup.py", "setup.cfg", "README.md", "resource", "config", "launch", "msg_docs",
           "pedirl_ros")
"""What a clone holds of the package (tests, benchmarks and docs are not part of the build)."""
COLCON = Path(sys.executable).parent / "colcon"


@pytest.fixture(scope="module")
def install(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Build a workspace holding this package with colcon; returns install/pedirl_ros."""
    assert COLCON.exists(), "colcon is not installed: it is pinned in the test extra (pip install -e '.[test]')"
    ws = tmp_path_factory.mktemp("colcon_ws")
    src = ws / "src" / PACKAGE
    src.mkdir(parents=True)
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(path, src / name)
    env = dict(os.environ, COLCON_HOME=str(ws / ".colcon"), COLCON_LOG_PATH=str(ws / "log"),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}")
    done = subprocess.run([str(COLCON), "build", "--event-handlers", "console_direct-"], cwd=ws, env=env,
                          capture_output=True, text=True, timeout=BUILD_TIMEOUT_S)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    assert "1 package finished" in done.stdout, done.stdout[-2000:]
    return ws / "install" / PACKAGE


def _launch_references(path: Path) -> tuple[set[str], set[str]]:
    """(executables of pedirl_ros Nodes, share-relative files under FindPackageShare("pedirl_ros"))."""
    executables, files = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.Call) or not isinstance(node.func, ast.Name):
            continue
        if node.func.id == "Node":
            kw = {k.arg: k.value for k in node.keywords}
            assert isinstance(kw.get("executable"), ast.Constant), ast.dump(node)
            executables.add(kw["executable"].value)
        elif node.func.id == "PathJoinSubstitution":
            (parts,) = node.args
            first, *rest = parts.elts
            assert isinstance(first, ast.Call) and first.func.id == "FindPackageShare"
            assert all(isinstance(p, ast.Constant) for p in rest), ast.dump(node)
            files.add("/".join(p.value for p in rest))
    return executables, files


def test_install_tree(install: Path) -> None:
    share = install / "share" / PACKAGE
    assert (install / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE).is_file()
    assert (share / "package.xml").read_bytes() == (ROOT / "package.xml").read_bytes()
    for name in ("config/worlds/exp2.yaml", "config/params/demo.yaml", "config/params/paper.yaml",
                 "config/params/robot.yaml", "launch/demo.launch.py", "launch/robot.launch.py",
                 "msg_docs/topics.md"):
        assert (share / name).is_file(), name
    for script in ("planner", "observer", "recorder", "pedirl", "pedirl-demo"):
        path = install / "lib" / PACKAGE / script
        assert path.is_file() and os.access(path, os.X_OK), script
    assert list(install.glob(f"lib/python3*/site-packages/{PACKAGE}/core/world.py"))


@pytest.mark.parametrize("launch_file", sorted(p.name for p in (ROOT / "launch").glob("*.launch.py")))
def test_everything_a_launch_file_names_is_installed(install: Path, launch_file: str) -> None:
    executables, files = _launch_references(install / "share" / PACKAGE / "launch" / launch_file)
    assert executables and files
    for name in executables:
        assert os.access(install / "lib" / PACKAGE / name, os.X_OK), f"{launch_file}: executable {name}"
    for name in files:
        assert (install / "share" / PACKAGE / name).is_file(), f"{launch_file}: file {name}"


def test_installed_planner_starts_with_params_file(install: Path, ros_env, ros_node, tmp_path: Path) -> None:
    """The installed planner (its own Python package and data from the install tree, not the checkout)
    starts with the installed demo parameter file and publishes `hypotheses`."""
    from std_msgs.msg import String
    from support.qos import LATCHED

    site = next(install.glob("lib/python3*/site-packages"))
    share = install / "share" / PACKAGE
    env = dict(ros_env.env, PYTHONPATH=str(site), AMENT_PREFIX_PATH=f"{install}{os.pathsep}{sys.prefix}")
    hypotheses = ros_node.collect(String, "/show/hypotheses", LATCHED)
    err = tmp_path / "planner.err"
    with err.open("wb") as stderr:
        planner = subprocess.Popen(
            [str(install / "lib" / PACKAGE / "planner"), "--ros-args", "-r", "__ns:=/show",
             "--params-file", str(share / "config" / "params" / "demo.yaml")],
            env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=stderr, start_new_session=True)
    try:
        ros_node.spin_until(lambda: hypotheses or planner.poll() is not None, what="the installed planner")
        assert planner.poll() is None, err.read_text()[-2000:]
        data = json.loads(hypotheses[0].data)
        assert data["world"] == "exp2" and Path(data["source"]).resolve().is_relative_to(share.resolve())
        ros_node.spin_until(lambda: "mode showing" in err.read_text(), what="the planner's start-up line")
    finally:
        planner.terminate()
        try:
            planner.wait(30)
        except subprocess.TimeoutExpired:
            planner.kill()
            planner.wait(10)
    assert planner.returncode == 0, err.read_text()[-2000:]
