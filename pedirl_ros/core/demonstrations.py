"""Demonstrations from elsewhere (participants, robot logs, the model itself): the file format, read and write.

Two equivalent encodings (documented in docs/demonstrations.md):

JSON lines (``.jsonl``), one demonstration per line::

    {"demo": "p01-3", "world": "exp2", "hypothesis": "oxo", "condition": "show", "participant": "p01",
     "steps": [[0, 2, ">"], [1, 2, ">"], [2, 2, ">"], [3, 2, ">"], [4, 2, ">"], [5, 2]]}

CSV (``.csv``), one step per row, rows of one demonstration consecutive with ``step`` = 0, 1, 2, ...::

    demo,world,hypothesis,condition,participant,step,x,y,action
    p01-3,exp2,oxo,show,p01,0,0,2,>
    ...
    p01-3,exp2,oxo,show,p01,5,5,2,

A step is (x, y, action): the cell (x, y) with (0, 0) lower left, and the action ``^ v < >`` taken there.
Both endings are accepted: "goal cell included" (a last step with the goal cell and no action) and "last
action enters the goal" (the last step's action enters an absorbing cell). Each action must be available
and lead to the next step's cell; a demonstration must end in an absorbing cell unless the reader is told
`allow_incomplete`. Every problem raises DemonstrationError naming the file, the line and the field.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pedirl_ros.core.errors import DemonstrationError, WorldError
from pedirl_ros.core.limits import LIMITS, quote
from pedirl_ros.core.safeload import check_record, load_json
from pedirl_ros.core.textfile import read_text, write_text_atomic
from pedirl_ros.core.world import ACTIONS, World, action_string, load_world

CSV_COLUMNS = ("demo", "world", "hypothesis", "condition", "participant", "step", "x", "y", "action")
JSON_FIELDS = ("demo", "world", "hypothesis", "condition", "participant", "steps", "meta")
REQUIRED = ("world", "hypothesis", "condition", "participant", "steps")


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration, normalised ("goal cell included").

    Fields:
        states: int[n_steps + 1], the visited states, first cell first, the entered goal last.
        actions: int[n_steps], the action taken in states[t].
        source: "file:line" of the record (first row for CSV), for messages.
    """

    demo: str
    world: str
    hypothesis: str
    condition: str
    participant: str
    states: np.ndarray
    actions: np.ndarray
    source: str = ""
    meta: dict | None = None

    def __post_init__(self) -> None:
        if len(self.states) != len(self.actions) + 1:
            raise ValueError(f"states/actions: {len(self.states)} states != {len(self.actions)} actions + 1")
        self.states.setflags(write=False)
        self.actions.setflags(write=False)

    @property
    def n_steps(self) -> int:
        return len(self.actions)

    @property
    def action_string(self) -> str:
        """The actions as one string, e.g. ``">>^>>>v"``."""
        return action_string(self.actions)


class WorldCache:
    """Worlds by the name or path a file gives, loaded once; relative paths are tried beside the file."""

    def __init__(self, worlds: dict[str, World] | None = None) -> None:
        self._worlds: dict[str, World] = dict(worlds or {})

    def get(self, name: str, relative_to: Path | None = None) -> World:
        if name not in self._worlds:
            candidate = relative_to / name if relative_to is not None else None
            target: str | Path = candidate if candidate is not None and candidate.is_file() else name
            self._worlds[name] = load_world(target)
        return self._worlds[name]


def _err(where: str, field: str, message: str) -> DemonstrationError:
    return DemonstrationError(f"{where}: field {quote(field)}: {message}")


def _text_field(value: object, where: str, field: str) -> str:
    if isinstance(value, bool) or not isinstance(value, (str, int)) or str(value).strip() == "":
        raise _err(where, field, f"expected a non-empty string, got {quote(value)}")
    return str(value).strip()


def _int_value(value: object, where: str, field: str) -> int:
    if isinstance(value, bool):
        raise _err(where, field, f"expected an integer, got {quote(value)}")
    if isinstance(value, int):
        return value
    if isinstance(value, str) and len(value.strip()) <= LIMITS.number_digits:
        try:
            return int(value.strip())
        except ValueError:
            pass
    raise _err(where, field, f"expected an integer, got {quote(value)}")


def build_demonstration(
    world: World,
    *,
    demo: str,
    hypothesis: str,
    condition: str,
    participant: str,
    steps: Sequence[tuple[int, int, str | None]],
    where: str,
    field_of_step: Sequence[str] | None = None,
    allow_incomplete: bool = False,
    meta: dict | None = None,
    world_ref: str | None = None,
) -> Demonstration:
    """Check the steps against the world and normalise them to "goal cell included".

    steps: (x, y, action or None/"") per step. `field_of_step` names each step's field for messages
    (e.g. "steps[3]" or "line 12"), default "steps[i]". `world_ref` is the world as the file names it
    (a shipped name or a path; default the world's name), kept so that the demonstration can be written back.
    """
    if hypothesis not in world.hypotheses:
        raise _err(where, "hypothesis", f"unknown hypothesis {quote(hypothesis)} for world {quote(world.name)}; "
                   f"valid: {', '.join(world.hypotheses)}")
    names = list(field_of_step) if field_of_step is not None else [f"steps[{i}]" for i in range(len(steps))]
    if not steps:
        raise _err(where, "steps", "expected at least one step")
    states: list[int] = []
    actions: list[int] = []
    expected_next = -1
    for i, (x, y, action) in enumerate(steps):
        name = names[i]
        if not world.has_cell((x, y)):
            raise _err(where, name, f"cell ({x}, {y}) is not a free cell of the {world.width}x{world.height} "
                       f"world {quote(world.name)}")
        s = world.state((x, y))
        if states and s != expected_next:
            raise _err(where, name, f"cell ({x}, {y}) does not follow from the previous step: action "
                       f"{quote(ACTIONS[actions[-1]])} leads to {world.cell(expected_next)}")
        if states and world.absorbing[states[-1]]:
            raise _err(where, name, f"the demonstration continues after entering the absorbing cell "
                       f"{world.cell(states[-1])}")
        states.append(s)
        last = i == len(steps) - 1
        if action is None or action == "":
            if not last:
                raise _err(where, name, "missing action (only the last step, the goal cell, may have none)")
            break
        if not isinstance(action, str) or len(action) != 1 or action not in ACTIONS:
            raise _err(where, name, f"action: expected one of {' '.join(ACTIONS)}, got {quote(action)}")
        if world.absorbing[s]:
            raise _err(where, name, f"action {quote(action)} taken in the absorbing cell ({x}, {y})")
        a = ACTIONS.index(action)
        nxt = int(world.next_state[s, a])
        if nxt < 0:
            raise _err(where, name, f"action {quote(action)} is not available in ({x}, {y}) (off the grid or a wall)")
        actions.append(a)
        expected_next = nxt
        if last:  # "last action enters the goal": add the entered cell
            states.append(nxt)
    if not world.absorbing[states[-1]] and not allow_incomplete:
        raise _err(where, names[-1], f"the demonstration ends in {world.cell(states[-1])}, not in an absorbing "
                   "cell (give the goal cell as the last step, or a last action that enters it)")
    return Demonstration(
        demo=demo,
        world=world_ref or world.name,
        hypothesis=hypothesis,
        condition=condition,
        participant=participant,
        states=np.array(states, dtype=np.int64),
        actions=np.array(actions, dtype=np.int64),
        source=where,
        meta=meta,
    )


def _step_tuple(raw: object, where: str, field: str) -> tuple[int, int, str | None]:
    if not isinstance(raw, (list, tuple)) or len(raw) not in (2, 3):
        raise _err(where, field, f"expected [x, y, action] or [x, y] (the goal cell), got {quote(raw)}")
    x = _int_value(raw[0], where, f"{field}.x")
    y = _int_value(raw[1], where, f"{field}.y")
    action = raw[2] if len(raw) == 3 else None
    if action is not None and not isinstance(action, str):
        raise _err(where, field, f"action: expected one of {' '.join(ACTIONS)} or null, got {quote(action)}")
    return x, y, action


def read_jsonl(
    path: str | os.PathLike, *, worlds: WorldCache | None = None, allow_incomplete: bool = False
) -> list[Demonstration]:
    """Read a JSON-lines demonstrations file (blank lines and lines starting with # are skipped)."""
    path = Path(path)
    worlds = worlds or WorldCache()
    text = read_text(path, DemonstrationError, "demonstrations", encoding="utf-8-sig",
                     max_bytes=LIMITS.demonstrations_file_bytes)
    out: list[Demonstration] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{lineno}"
        record = check_record(load_json(line, where, DemonstrationError), where, JSON_FIELDS, REQUIRED,
                              DemonstrationError)
        world = _world(worlds, record["world"], path, where)
        steps_raw = record["steps"]
        if not isinstance(steps_raw, list):
            raise _err(where, "steps", f"expected a list of [x, y, action], got {type(steps_raw).__name__}")
        steps = [_step_tuple(s, where, f"steps[{i}]") for i, s in enumerate(steps_raw)]
        meta = record.get("meta")
        if meta is not None and not isinstance(meta, dict):
            raise _err(where, "meta", f"expected an object, got {type(meta).__name__}")
        out.append(build_demonstration(
            world,
            demo=_text_field(record.get("demo", f"line{lineno}"), where, "demo"),
            hypothesis=_text_field(record["hypothesis"], where, "hypothesis"),
            condition=_text_field(record["condition"], where, "condition"),
            participant=_text_field(record["participant"], where, "participant"),
            steps=steps,
            where=where,
            allow_incomplete=allow_incomplete,
            meta=meta,
            world_ref=str(record["world"]).strip(),
        ))
    _check_unique(out)
    return out


def read_csv(
    path: str | os.PathLike, *, worlds: WorldCache | None = None, allow_incomplete: bool = False
) -> list[Demonstration]:
    """Read a CSV demonstrations file (one step per row; see the module docstring)."""
    path = Path(path)
    worlds = worlds or WorldCache()
    text = read_text(path, DemonstrationError, "demonstrations", encoding="utf-8-sig",
                     max_bytes=LIMITS.demonstrations_file_bytes)
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise DemonstrationError(f"{path}: empty file (expected the header {','.join(CSV_COLUMNS)})") from None
    header = [h.strip() for h in header]
    missing = [c for c in CSV_COLUMNS if c not in header]
    if missing:
        raise DemonstrationError(f"{path}:1: missing column {quote(missing[0])}; "
                                 f"header must be {','.join(CSV_COLUMNS)}")
    extra = [c for c in header if c not in CSV_COLUMNS]
    if extra:
        raise DemonstrationError(f"{path}:1: unknown column {quote(extra[0])}; columns are {','.join(CSV_COLUMNS)}")
    col = {c: header.index(c) for c in CSV_COLUMNS}
    groups: list[tuple[str, int, list[tuple[int, list[str]]]]] = []
    for row in reader:
        lineno = reader.line_num
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise DemonstrationError(f"{path}:{lineno}: expected {len(header)} columns, got {len(row)}")
        demo = row[col["demo"]].strip()
        if not demo:
            raise _err(f"{path}:{lineno}", "demo", "expected a non-empty demonstration id")
        if not groups or groups[-1][0] != demo:
            if any(g[0] == demo for g in groups):
                raise _err(f"{path}:{lineno}", "demo", f"rows of demonstration {quote(demo)} are not consecutive")
            groups.append((demo, lineno, []))
        groups[-1][2].append((lineno, row))
    out: list[Demonstration] = []
    for demo, first_line, rows in groups:
        where = f"{path}:{first_line}"
        meta_fields = ("world", "hypothesis", "condition", "participant")
        first = rows[0][1]
        for lineno, row in rows:
            for key in meta_fields:
                if row[col[key]].strip() != first[col[key]].strip():
                    raise _err(f"{path}:{lineno}", key, f"{quote(row[col[key]])} differs from "
                               f"{quote(first[col[key]])} on "
                               f"line {first_line} within demonstration {quote(demo)}")
        for index, (lineno, row) in enumerate(rows):
            step = _int_value(row[col["step"]], f"{path}:{lineno}", "step")
            if step != index:
                raise _err(f"{path}:{lineno}", "step", f"expected {index} (steps count 0, 1, 2, ... "
                           f"within a demonstration), got {step}")
        world = _world(worlds, first[col["world"]].strip(), path, where)
        steps = []
        names = []
        for lineno, row in rows:
            here = f"{path}:{lineno}"
            x = _int_value(row[col["x"]], here, "x")
            y = _int_value(row[col["y"]], here, "y")
            steps.append((x, y, row[col["action"]].strip() or None))
            names.append(f"line {lineno}")
        try:
            demo_obj = build_demonstration(
                world,
                demo=demo,
                hypothesis=_text_field(first[col["hypothesis"]], where, "hypothesis"),
                condition=_text_field(first[col["condition"]], where, "condition"),
                participant=_text_field(first[col["participant"]], where, "participant"),
                steps=steps,
                where=where,
                field_of_step=names,
                allow_incomplete=allow_incomplete,
                world_ref=first[col["world"]].strip(),
            )
        except DemonstrationError as exc:
            raise DemonstrationError(_relocate_csv(str(exc), str(path), where)) from None
        out.append(demo_obj)
    return out


def _relocate_csv(message: str, path: str, where: str) -> str:
    """Turn "file:first: field 'line 12': ..." into "file:12: field 'x/y/action': ..." for CSV rows."""
    prefix = f"{where}: field 'line "
    if message.startswith(prefix):
        rest = message[len(prefix):]
        lineno, _, tail = rest.partition("': ")
        return f"{path}:{lineno}: field 'x,y,action': {tail}"
    return message


def read_demonstrations(
    path: str | os.PathLike, *, worlds: WorldCache | None = None, allow_incomplete: bool = False
) -> list[Demonstration]:
    """Read a demonstrations file, JSON lines (.jsonl/.json/.ndjson) or CSV (.csv) by its extension."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".jsonl", ".ndjson", ".json"):
        return read_jsonl(p, worlds=worlds, allow_incomplete=allow_incomplete)
    if suffix == ".csv":
        return read_csv(p, worlds=worlds, allow_incomplete=allow_incomplete)
    raise DemonstrationError(f"{p}: unknown demonstrations format {quote(suffix or '(no extension)')}; "
                             "use .jsonl (JSON lines) or .csv")


def _world(worlds: WorldCache, name: object, path: Path, where: str) -> World:
    name = _text_field(name, where, "world")
    try:
        return worlds.get(name, path.parent)
    except WorldError as exc:
        raise _err(where, "world", str(exc)) from None


def _check_unique(demos: Sequence[Demonstration]) -> None:
    seen: dict[str, str] = {}
    for d in demos:
        if d.demo in seen:
            raise _err(d.source, "demo", f"duplicate demonstration id {quote(d.demo)} (first at {seen[d.demo]})")
        seen[d.demo] = d.source


# --------------------------------------------------------------------------- writing


def _steps_out(world: World, demo: Demonstration) -> list[list]:
    steps: list[list] = []
    for s, a in zip(demo.states[:-1], demo.actions, strict=True):
        x, y = world.cell(int(s))
        steps.append([x, y, ACTIONS[int(a)]])
    x, y = world.cell(int(demo.states[-1]))
    steps.append([x, y])
    return steps


def write_demonstrations(
    path: str | os.PathLike, demos: Iterable[Demonstration], worlds: WorldCache | dict[str, World]
) -> int:
    """Write demonstrations as JSON lines or CSV (by extension), "goal cell included"; returns the count."""
    p = Path(path)
    cache = worlds if isinstance(worlds, WorldCache) else WorldCache(worlds)
    demos = list(demos)
    suffix = p.suffix.lower()
    if suffix not in (".jsonl", ".ndjson", ".json", ".csv"):
        raise DemonstrationError(f"{p}: unknown demonstrations format {quote(suffix or '(no extension)')}; "
                                 "use .jsonl or .csv")
    buf = io.StringIO()
    if suffix == ".csv":
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(CSV_COLUMNS)
        for d in demos:
            world = cache.get(d.world)
            for i, (x, y, *rest) in enumerate(_steps_out(world, d)):
                writer.writerow([d.demo, d.world, d.hypothesis, d.condition, d.participant, i, x, y,
                                 rest[0] if rest else ""])
    else:
        for d in demos:
            world = cache.get(d.world)
            record = {"demo": d.demo, "world": d.world, "hypothesis": d.hypothesis, "condition": d.condition,
                      "participant": d.participant, "steps": _steps_out(world, d)}
            if d.meta:
                record["meta"] = d.meta
            buf.write(json.dumps(record, separators=(", ", ": ")) + "\n")
    write_text_atomic(p, buf.getvalue(), make_folders=True)
    return len(demos)


def demonstration_from_states(
    world: World, states: Sequence[int], *, demo: str, hypothesis: str, condition: str, participant: str,
    meta: dict | None = None,
) -> Demonstration:
    """A Demonstration from a state path (e.g. a model trajectory); ValueError if states are not adjacent."""
    states_arr = np.asarray(states, dtype=np.int64)
    actions = []
    for s, ns in itertools.pairwise(states_arr):
        a = world.action_between(int(s), int(ns))
        if a is None:
            raise ValueError(f"states: {world.cell(int(s))} -> {world.cell(int(ns))} is not one move")
        actions.append(a)
    return Demonstration(demo=demo, world=world.name, hypothesis=hypothesis, condition=condition,
                         participant=participant, states=states_arr, actions=np.array(actions, dtype=np.int64),
                         meta=meta)
