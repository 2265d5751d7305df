"""Lazy package exports (PEP 562): a package's public names, each loaded from its module on first use.

So that importing one light module of a package (an error class, a parameter record) does not import
the package's heavy modules (numpy, mcap, rclpy, matplotlib), a package's `__init__` lists its names in
a table and hands the table to `lazy_exports`::

    _EXPORTS = {"BagReader": "reader", "BagError": "errors"}
    __all__ = sorted(_EXPORTS)
    __getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(package: str, exports: dict[str, str],
                 namespace: dict[str, Any]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module `__getattr__` and `__dir__` of `package`: name -> the module (relative to `package`) that
    defines it; a loaded name is kept in `namespace` (the package's globals), so it is looked up once."""

    def __getattr__(name: str) -> Any:  # noqa: N807 - the module hook's name
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:  # noqa: N807 - the module hook's name
        return sorted({*namespace, *exports})

    return __getattr__, __dir__
