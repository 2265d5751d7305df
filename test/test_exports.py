"""Each package's public names (`__all__`) resolve, lazily: importing a package loads none of its heavy
dependencies; the errors form one family per package."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = ("analysis", "bag", "cli", "core", "nodes", "plotting", "study")


@pytest.mark.parametrize("package", PACKAGES)
def test_every_name_in_all_resolves(package: str) -> None:
    module = importlib.import_module(f"pedirl_ros.{package}")
    assert module.__all__, package
    for name in module.__all__:
        assert getattr(module, name) is not None, (package, name)
        assert name in dir(module)
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        module.not_a_name  # noqa: B018


def test_importing_the_packages_loads_no_heavy_dependency() -> None:
    code = ("import sys\n"
            + "".join(f"import pedirl_ros.{p}\n" for p in PACKAGES if p != "core")
            + "import pedirl_ros.bag.errors, pedirl_ros.core.errors\n"
            + "print(sorted(m for m in ('mcap', 'rclpy', 'matplotlib', 'starlette') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_one_bag_error_family(tmp_path) -> None:
    from pedirl_ros.bag import BagError, BagReader, BagWriter, SchemaError
    from pedirl_ros.bag.schemas import normalize_type
    from pedirl_ros.core import errors

    assert not hasattr(errors, "BagError")  # the core knows nothing of recordings
    assert "MCAP" not in (errors.__doc__ or "") + "".join(
        (getattr(errors, n).__doc__ or "") for n in dir(errors) if n.endswith("Error"))
    caught = []
    for attempt in (lambda: BagReader(tmp_path / "missing.mcap"),
                    lambda: BagWriter(tmp_path / "no" / "such" / "folder.mcap"),
                    lambda: normalize_type("not a type")):
        try:
            attempt()
        except BagError as exc:
            caught.append(type(exc))
    assert caught == [BagError, BagError, SchemaError]
    assert issubclass(BagError, errors.PedirlError)
