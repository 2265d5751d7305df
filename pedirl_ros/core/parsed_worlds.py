"""Parsed copies of the shipped world files, so that loading a shipped world does not import PyYAML.

`config/worlds/parsed_worlds.json` (installed beside the YAML files) holds, per shipped world, the YAML
text and the data PyYAML's safe loader gives for it. A world file's copy is used only when it sits in a
shipped-worlds folder and its text is exactly the stored text; any edit, or a missing or unreadable
copy, means the YAML itself is parsed, as for every other world file. The copy is regenerated with

    python -m pedirl_ros.core.parsed_worlds

and test/core/test_parsed_worlds.py fails while it is out of date.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

FILE_NAME = "parsed_worlds.json"

def parsed_copy(path: Path, text: str, shipped_dirs: list[Path]) -> dict | None:
    """The stored data of the shipped world file `path` whose text is `text`, or None (parse the YAML)."""
    folder = path.parent
    if folder not in shipped_dirs:
        return None
    try:
        copies = json.loads((folder / FILE_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    entry = copies.get(path.name) if isinstance(copies, dict) else None
    if not isinstance(entry, dict) or entry.get("yaml") != text or not isinstance(entry.get("data"), dict):
        return None
    return entry["data"]


def same_data(a: Any, b: Any) -> bool:
    """Equal values of the same types throughout (1 and 1.0, True and 1 differ), as JSON can carry them."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(isinstance(k, str) and same_data(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same_data(x, y) for x, y in zip(a, b, strict=True))
    return a == b and (a is None or isinstance(a, (str, int, float, bool)))


def build(folder: Path) -> dict[str, dict]:
    """{file name: {"yaml": text, "data": parsed}} for the world files of `folder` whose parsed data JSON
    carries exactly (the others are left out: they are parsed from YAML when loaded)."""
    from pedirl_ros.core.errors import WorldError
    from pedirl_ros.core.safeload import load_yaml
    from pedirl_ros.core.textfile import read_text

    out = {}
    for path in sorted(folder.glob("*.yaml")):
        text = read_text(path, WorldError, "YAML")
        data = load_yaml(text, str(path), WorldError)
        if isinstance(data, dict) and same_data(json.loads(json.dumps(data)), data):
            out[path.name] = {"yaml": text, "data": data}
    return out


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    folder = Path(args[0]) if args else Path(__file__).resolve().parents[2] / "config" / "worlds"
    target = folder / FILE_NAME
    target.write_text(json.dumps(build(folder), indent=1) + "\n", encoding="utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
