"""The user-facing docs hold together: every relative link in README.md, CHANGELOG.md, docs/*.md and
msg_docs/*.md points to a file that exists (and, with a #fragment into a markdown file, to one of its
headings); the README keeps its two commands at the top; no internal work-item numbers in user-facing text;
every `file: function` of docs/model.md's equation table exists in the code."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", *(ROOT / "docs").glob("*.md"),
               *(ROOT / "msg_docs").glob("*.md")])
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
FENCE = re.compile(r"^\s*(```|~~~)")


def prose(text: str) -> str:
    """The text outside fenced code blocks and inline code spans."""
    kept, fenced = [], False
    for line in text.splitlines():
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            kept.append(re.sub(r"`[^`]*`", "", line))
    return "\n".join(kept)


def anchors(path: Path) -> set[str]:
    """GitHub's anchors for the headings of a markdown file (lower case, punctuation dropped, spaces to
    hyphens, repeats numbered)."""
    seen: dict[str, int] = {}
    out = set()
    fenced = False
    for line in path.read_text(encoding="utf-8").splitlines():
        if FENCE.match(line):
            fenced = not fenced
        if fenced or not re.match(r"#{1,6}\s", line):
            continue
        title = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", line.lstrip("#").strip())
        slug = re.sub(r"[^\w\- ]", "", title.lower().replace("`", "")).replace(" ", "-")
        n = seen.get(slug, 0)
        seen[slug] = n + 1
        out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def links(path: Path) -> list[str]:
    return [m.group(1) for m in LINK.finditer(prose(path.read_text(encoding="utf-8")))]


def test_the_docs_exist() -> None:
    for name in ("README.md", "CHANGELOG.md", "docs/model.md", "docs/cli.md", "docs/nodes.md",
                 "docs/recordings.md", "docs/benchmarks.md", "docs/reliability.md"):
        assert (ROOT / name).is_file(), name


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(doc: Path) -> None:
    bad = []
    for target in links(doc):
        if re.match(r"[a-z][a-z0-9+.-]*:", target) or target.startswith("//"):
            continue  # https:, mailto:, ...
        file_part, _, fragment = target.partition("#")
        dest = doc if not file_part else (doc.parent / file_part).resolve()
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif fragment and dest.suffix == ".md" and fragment not in anchors(dest):
            bad.append(f"{target}: no heading #{fragment} in {dest.relative_to(ROOT)}")
    assert not bad, f"{doc.relative_to(ROOT)}: " + "; ".join(bad)


def test_readme_is_short_and_starts_with_the_two_commands() -> None:
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    head = "\n".join(lines[:40])
    assert "make demo" in head and "make test" in head
    assert len(lines) <= 170, len(lines)
    assert ".venv/bin/pedirl " not in "\n".join(lines[40:]), "commands are written one way: pedirl ..."


WORK_ITEM = re.compile(r"\b(?:issue|work item|work-item|item)s?\s*#?\d+\b|\(#\d+\)", re.IGNORECASE)


def user_facing_text() -> list[Path]:
    files = [*DOCS]
    files += sorted((ROOT / "config").rglob("*.yaml")) + sorted((ROOT / "config").rglob("*.json"))
    files += sorted((ROOT / "launch").glob("*.py"))
    files += sorted((ROOT / "pedirl_ros" / "nodes").glob("*.py"))
    return [f for f in files if f.is_file()]


def test_no_work_item_numbers_in_user_facing_text() -> None:
    hits = []
    for path in user_facing_text():
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if WORK_ITEM.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()[:100]}")
    assert not hits, "\n".join(hits)


def test_model_md_names_functions_that_exist() -> None:
    """Rows of the equation table read `pedirl_ros/...py` and a function or class in backticks."""
    text = (ROOT / "docs" / "model.md").read_text(encoding="utf-8")
    pairs = re.findall(r"`(pedirl_ros/[\w/]+\.py)`[^|]*?\|\s*((?:`[\w.]+`(?:,\s*)?)+)", text)
    assert len(pairs) >= 8, pairs
    missing = []
    for path, names in pairs:
        source = (ROOT / path).read_text(encoding="utf-8") if (ROOT / path).is_file() else ""
        for name in re.findall(r"`([\w.]+)`", names):
            last = name.split(".")[-1]
            if not re.search(rf"^\s*(?:def|class)\s+{re.escape(last)}\b|^{re.escape(last)}\s*=", source,
                             re.MULTILINE):
                missing.append(f"{path}: {name}")
    assert not missing, missing


DECLARED = """
import json
import rclpy
rclpy.init()
from pedirl_ros.nodes.observer import ObserverNode
from pedirl_ros.nodes.planner import PlannerNode
from pedirl_ros.nodes.recorder import RecorderNode
from pedirl_ros.nodes.sim import SimNode
out = {}
for name, cls in (("planner", PlannerNode), ("observer", ObserverNode), ("recorder", RecorderNode), ("sim", SimNode)):
    node = cls()
    out[name] = {key: [p.value if isinstance(p.value, (str, bool, int, float)) else list(p.value),
                       not node._descriptors[key].read_only]
                 for key, p in node._parameters.items()
                 if key not in ("use_sim_time", "start_type_description_service")}
    node.destroy_node()
print(json.dumps(out))
"""


def documented_parameters() -> dict[str, dict[str, tuple[str, bool]]]:
    """docs/nodes.md's tables: node -> parameter -> (default as written, settable at run time)."""
    tables: dict[str, dict[str, tuple[str, bool]]] = {}
    node = None
    for line in (ROOT / "docs" / "nodes.md").read_text(encoding="utf-8").splitlines():
        if line.startswith("## "):
            node = line[3:].strip()
        row = re.match(r"\|\s*`([\w.]+)`\s*\|\s*`([^`]*)`\s*\|(?:[^|\\]|\\.)*\|\s*(yes)?\s*\|", line)
        if node and row:
            tables.setdefault(node, {})[row.group(1)] = (row.group(2), row.group(3) == "yes")
    return tables


def written(value: object) -> str:
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, list):
        return json.dumps(value)
    return repr(value)


@pytest.mark.ros
def test_nodes_md_lists_the_declared_parameters_and_defaults(ros_env, tmp_path: Path) -> None:
    pytest.importorskip("rclpy", reason="needs the ros extra")
    done = subprocess.run([sys.executable, "-c", DECLARED], cwd=tmp_path, env=ros_env.env, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    declared = json.loads(done.stdout.strip().splitlines()[-1])
    documented = documented_parameters()
    for node, params in declared.items():
        table = documented.get(node, {})
        assert set(table) == set(params), f"{node}: documented {sorted(table)} vs declared {sorted(params)}"
        for key, (default, run_time) in params.items():
            assert table[key] == (written(default), run_time), f"{node}.{key}: {table[key]} vs {default}, {run_time}"


def _commands(parser, path: tuple[str, ...] = ()) -> dict[tuple[str, ...], list[str]]:
    """(verb, subverb, ...) -> its long options, from an argparse parser."""
    import argparse

    found: dict[tuple[str, ...], list[str]] = {}
    options = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                found.update(_commands(sub, (*path, name)))
        else:
            options += [o for o in action.option_strings if o.startswith("--") and o != "--help"]
    if path:
        found[path] = options
    return found


def test_cli_md_covers_every_verb_and_flag() -> None:
    from pedirl_ros.cli.main import build_parser

    text = (ROOT / "docs" / "cli.md").read_text(encoding="utf-8")
    commands = _commands(build_parser(None))
    demo_help = subprocess.run([sys.executable, "-m", "pedirl_ros.demo", "--help"], capture_output=True,
                               text=True, timeout=60, env={**os.environ, "COLUMNS": "200"}).stdout
    commands[("pedirl-demo",)] = sorted(set(re.findall(r"(--[a-z][a-z-]+)", demo_help)) - {"--help"})
    assert commands[("pedirl-demo",)], demo_help
    missing = []
    for path, options in commands.items():
        if not re.search(r"\b" + re.escape(path[-1]) + r"\b", text):
            missing.append(" ".join(path))
        missing += [f"{' '.join(path)} {o}" for o in options if o not in text]
    assert not missing, missing


PATH_IN_CODE = re.compile(r"`((?:pedirl_ros|test|benchmarks|config|launch|core|bag|nodes|cli|analysis|plotting)/"
                          r"[\w./-]+\.(?:py|yaml|json|md|pgm|png))`")


def test_files_named_in_the_docs_exist() -> None:
    """A file named in backticks (`core/observation.py`, `test/nodes/test_netns.py`, `config/params/demo.yaml`)
    exists, at the root or under pedirl_ros/."""
    missing = []
    for doc in DOCS:
        for name in PATH_IN_CODE.findall(doc.read_text(encoding="utf-8")):
            if not ((ROOT / name).exists() or (ROOT / "pedirl_ros" / name).exists()):
                missing.append(f"{doc.relative_to(ROOT)}: {name}")
    assert not missing, missing
