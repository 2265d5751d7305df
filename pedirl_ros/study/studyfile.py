"""The study file (YAML, documented in docs/study.md) and the trials it defines.

A study names its demonstrations (a demonstrations file, core.demonstrations, or a recording whose
episodes are rebuilt with bag.contract.EpisodeStream), the question participants answer after each one
(per-feature safe/dangerous with a confidence 0-100, or which reward was shown), the between-participant
conditions (each with its own instructions and its pool of demonstrations), and the texts of the pages.
Every problem raises StudyError naming the file and the field.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pedirl_ros.core.demonstrations import Demonstration, WorldCache, read_demonstrations
from pedirl_ros.core.errors import PedirlError, StudyError, WorldError
from pedirl_ros.core.judgments import QUESTIONS as JUDGMENT_QUESTIONS
from pedirl_ros.core.judgments import judgeable_features
from pedirl_ros.core.safeload import load_yaml
from pedirl_ros.core.textfile import read_text
from pedirl_ros.core.world import World

QUESTIONS = JUDGMENT_QUESTIONS
"""Question kinds (those of the learner-judgments format): "feature", each judgeable feature safe or
dangerous with a confidence 0-100, or "reward", which hypothesis was shown (with a confidence)."""

TOLD = ("showing", "doing")
"""What participants of a condition may be told the demonstrator was doing (the learner instruction)."""

STUDY_FIELDS = (
    "name", "title", "description", "demonstrations", "recording", "consent", "instructions", "question",
    "features", "hypotheses", "conditions", "trials_per_participant", "step_ms", "require_play",
    "completion_code", "max_participants", "seed", "data", "finish", "external_id",
)
CONDITION_FIELDS = ("told", "instructions", "demonstrations", "trials_per_participant")

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
CODE_RE = re.compile(r"^[A-Za-z0-9_-]{1,64}$")

DEFAULT_STEP_MS = 500
MAX_TRIALS_PER_PARTICIPANT = 200


@dataclass(frozen=True, eq=False)
class Trial:
    """One demonstration a participant can be shown: `id` is the demonstration's id, unique in the study."""

    id: str
    demonstration: Demonstration
    world: World

    def cells(self) -> list[list[int]]:
        """[[x, y], ...] of the visited cells, the start first (what the animation draws)."""
        return [list(self.world.cell(int(s))) for s in self.demonstration.states]


@dataclass(frozen=True)
class Condition:
    """A between-participant condition: instructions, what participants are told, the trial pool."""

    name: str
    told: str | None
    instructions: str
    trials: tuple[str, ...]
    trials_per_participant: int


@dataclass(frozen=True, eq=False)
class Study:
    """A parsed, checked study file (see the module docstring and docs/study.md)."""

    name: str
    title: str
    source: Path
    consent: str
    instructions: str
    finish: str
    question: str
    features: tuple[str, ...]
    hypotheses: tuple[str, ...]
    conditions: tuple[Condition, ...]
    trials: dict[str, Trial]
    step_ms: int
    require_play: bool
    completion_code: str | None
    max_participants: int
    seed: int
    data_dir: Path
    demonstrations_path: Path | None
    recording_path: Path | None
    external_id: str | None = None
    """The URL query parameter carrying a recruitment site's participant id (e.g. PROLIFIC_PID), or None."""

    def condition(self, name: str) -> Condition:
        for c in self.conditions:
            if c.name == name:
                return c
        raise StudyError(f"{self.source}: unknown condition {name!r}")

    @property
    def world(self) -> World:
        """The world of the first trial (every trial's world has the asked features / hypotheses)."""
        return next(iter(self.trials.values())).world


def _err(source: object, field: str, message: str) -> StudyError:
    return StudyError(f"{source}: field {field!r}: {message}")


def _text(data: dict, key: str, source: object, default: str | None = None) -> str:
    value = data.get(key, default)
    if value is None:
        raise _err(source, key, "missing required field")
    if not isinstance(value, str):
        raise _err(source, key, f"expected text, got {type(value).__name__} {value!r}")
    return value.strip()


def _int(data: dict, key: str, source: object, default: int, low: int, high: int) -> int:
    value = data.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise _err(source, key, f"expected an integer in [{low}, {high}], got {value!r}")
    return value


def _names(value: object, source: object, field: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, (str, int)) and not isinstance(v, bool)
                                                          for v in value):
        raise _err(source, field, f"expected a non-empty list of names, got {value!r}")
    return tuple(str(v) for v in value)


def resolve_study_path(study: str | os.PathLike) -> Path:
    """A study file's path, or the name of a shipped study (config/studies/NAME.yaml)."""
    from pedirl_ros.core.world import shipped_world_dirs

    path = Path(study)
    if path.is_file():
        return path
    if path.suffix in (".yaml", ".yml") or os.sep in str(study):
        raise StudyError(f"{study}: no such study file")
    for worlds in shipped_world_dirs():
        candidate = worlds.parent / "studies" / f"{study}.yaml"
        if candidate.is_file():
            return candidate
    raise StudyError(f"{study}: no such study file or shipped study")


def load_study(study: str | os.PathLike, *, data_dir: str | os.PathLike | None = None) -> Study:
    """Read and check a study file; `data_dir` overrides its `data` field (default: beside the file)."""
    path = resolve_study_path(study)
    text = read_text(path, StudyError, "YAML study")
    data = load_yaml(text, str(path), StudyError)
    if not isinstance(data, dict):
        raise StudyError(f"{path}: expected a mapping of study fields, got {type(data).__name__}")
    unknown = sorted(str(k) for k in data if k not in STUDY_FIELDS)
    if unknown:
        raise _err(path, unknown[0], f"unknown field; fields are {', '.join(STUDY_FIELDS)}")
    name = _text(data, "name", path, default=path.stem)
    if not NAME_RE.match(name):
        raise _err(path, "name", f"expected letters, digits, '_', '.', '-' (at most 64), got {name!r}")
    demos, demonstrations_path, recording_path = _read_trials(data, path)
    trials = {d.demo: Trial(d.demo, d, w) for d, w in demos}
    world = next(iter(trials.values())).world
    question = _text(data, "question", path, default="feature")
    if question not in QUESTIONS:
        raise _err(path, "question", f"expected one of {', '.join(QUESTIONS)}, got {question!r}")
    features = _features(data, path, world) if question == "feature" else ()
    hypotheses = _hypotheses(data, path, world)
    for t in trials.values():
        missing = [f for f in features if f not in judgeable_features(t.world)]
        if missing:
            raise _err(path, "features", f"feature {missing[0]!r} is not in world {t.world.name!r} of "
                       f"demonstration {t.id!r}")
        if question == "reward" and tuple(t.world.hypotheses) != tuple(world.hypotheses):
            raise _err(path, "hypotheses", f"demonstration {t.id!r} is in world {t.world.name!r}, whose "
                       "hypotheses differ from the first demonstration's")
    default_k = data.get("trials_per_participant")
    conditions = _conditions(data, path, trials, default_k)
    code = data.get("completion_code")
    if code is not None and (not isinstance(code, str) or not CODE_RE.match(code)):
        raise _err(path, "completion_code", f"expected letters, digits, '_' or '-' (at most 64), got {code!r}")
    external = data.get("external_id")
    if external is not None and (not isinstance(external, str) or not CODE_RE.match(external)):
        raise _err(path, "external_id", f"expected a URL parameter name (letters, digits, '_', '-'), got {external!r}")
    require_play = data.get("require_play", True)
    if not isinstance(require_play, bool):
        raise _err(path, "require_play", f"expected true or false, got {require_play!r}")
    if data_dir is None:
        raw = data.get("data", f"{name}-data")
        if not isinstance(raw, str) or not raw.strip():
            raise _err(path, "data", f"expected a folder path, got {raw!r}")
        # beside the study file; a shipped study (given by name) keeps its data in the current folder
        data_dir = (path.parent if Path(study).is_file() else Path.cwd()) / raw
    return Study(
        name=name,
        title=_text(data, "title", path, default=name),
        source=path,
        consent=_text(data, "consent", path),
        instructions=_text(data, "instructions", path, default=""),
        finish=_text(data, "finish", path, default="Thank you for taking part."),
        question=question,
        features=features,
        hypotheses=hypotheses,
        conditions=conditions,
        trials=trials,
        step_ms=_int(data, "step_ms", path, DEFAULT_STEP_MS, 10, 10_000),
        require_play=require_play,
        completion_code=code,
        max_participants=_int(data, "max_participants", path, 0, 0, 1_000_000),
        seed=_int(data, "seed", path, 0, 0, 2**63 - 1),
        data_dir=Path(data_dir),
        demonstrations_path=demonstrations_path,
        recording_path=recording_path,
        external_id=external,
    )


def _read_trials(data: dict, path: Path) -> tuple[list[tuple[Demonstration, World]], Path | None, Path | None]:
    has_demos, has_rec = "demonstrations" in data, "recording" in data
    if has_demos == has_rec:
        raise _err(path, "demonstrations", "give exactly one of 'demonstrations' (a demonstrations file) or "
                   "'recording' (an MCAP recording whose episodes are shown)")
    key = "demonstrations" if has_demos else "recording"
    ref = data[key]
    if not isinstance(ref, str) or not ref.strip():
        raise _err(path, key, f"expected a file path, got {ref!r}")
    target = path.parent / ref.strip()
    cache = WorldCache()
    try:
        if has_demos:
            demos = read_demonstrations(target, worlds=cache)
            out = [(d, cache.get(d.world, target.parent)) for d in demos]
        else:
            out = demonstrations_from_recording(target)
    except PedirlError as exc:
        raise _err(path, key, str(exc)) from None
    if not out:
        raise _err(path, key, f"{target}: no demonstrations")
    return out, (target if has_demos else None), (None if has_demos else target)


def demonstrations_from_recording(path: Path) -> list[tuple[Demonstration, World]]:
    """Every complete episode of a recording as a Demonstration (id ``<condition>#<index>``) with its world.

    The path is decoded from the recorded poses by the observation pipeline the observer node and
    `pedirl analyze` use (core.observation, with the recorded cell_size and grid_origin); episodes without an
    end event, a hypothesis or a known world, or whose poses do not make one unbroken path into an absorbing
    cell, are left out.
    """
    from pedirl_ros.bag.contract import EpisodeStream, config_value, flatten_metadata
    from pedirl_ros.bag.reader import BagReader
    from pedirl_ros.core.demonstrations import demonstration_from_states
    from pedirl_ros.core.observation import ObservationPipeline, ObserverConfig, ObserverModel, decode_positions
    from pedirl_ros.core.world import load_world

    reader = BagReader(path)
    flat = flatten_metadata(reader.metadata)
    stream = EpisodeStream(reader)
    worlds: dict[str, World | None] = {}
    models: dict[tuple[str, ObserverConfig], ObserverModel] = {}
    out: list[tuple[Demonstration, World]] = []
    for episode in stream:
        name = episode.world or stream.builder.world_of(episode.condition) or config_value(flat, "world",
                                                                                          episode.condition)
        if not episode.complete or episode.hypothesis is None or name is None:
            continue
        name = str(name)
        if name not in worlds:
            worlds[name] = _recorded_world(name, stream.world_sources.get(episode.condition), load_world)
        world = worlds[name]
        if world is None or episode.hypothesis not in world.hypotheses:
            continue
        cell_size = config_value(flat, "cell_size", episode.condition)
        origin = config_value(flat, "grid_origin", episode.condition)
        try:
            cfg = ObserverConfig(cell_size=float(cell_size) if isinstance(cell_size, (int, float)) else 1.0,
                                 origin=tuple(float(v) for v in origin) if isinstance(origin, list) and len(origin) == 3
                                 else (0.0, 0.0, 0.0))
        except (TypeError, ValueError, PedirlError):
            cfg = ObserverConfig()
        key = (world.source, cfg)
        if key not in models:
            models[key] = ObserverModel(world, cfg)
        decoded = decode_positions(ObservationPipeline(models[key]), episode.samples(), start_cell=episode.start_cell)
        states = decoded.states
        if len(states) < 2 or len(decoded.actions) != len(states) - 1 or not world.absorbing[states[-1]]:
            continue
        condition = episode.condition or "root"
        out.append((demonstration_from_states(
            world, [int(s) for s in states], demo=f"{condition}#{episode.index}",
            hypothesis=episode.hypothesis, condition=condition, participant=episode.mode or condition,
            meta={"recording": str(path), "episode": episode.index, "episode_id": episode.episode_id}), world))
    return out


def _recorded_world(name: str, source: str | None, load_world) -> World | None:
    try:
        return load_world(name)
    except WorldError:
        if source and Path(source).is_file():
            try:
                world = load_world(source)
            except WorldError:
                return None
            return world if world.name == name else None
        return None


def _features(data: dict, path: Path, world: World) -> tuple[str, ...]:
    if "features" in data:
        names = _names(data["features"], path, "features")
    else:
        names = judgeable_features(world)
        if not names:
            raise _err(path, "features", f"no feature's reward differs between the hypotheses of world "
                       f"{world.name!r}; name the features to ask about")
    if len(set(names)) != len(names):
        raise _err(path, "features", f"duplicate feature in {list(names)}")
    valid = judgeable_features(world)
    for f in names:
        if f not in valid:
            raise _err(path, "features", f"feature {f!r} of world {world.name!r} cannot be judged (a non-goal "
                       f"tile type whose reward differs between hypotheses); valid: {', '.join(valid)}")
    return names


def _hypotheses(data: dict, path: Path, world: World) -> tuple[str, ...]:
    if "hypotheses" not in data:
        return tuple(world.hypotheses)
    names = _names(data["hypotheses"], path, "hypotheses")
    for h in names:
        if h not in world.hypotheses:
            raise _err(path, "hypotheses", f"unknown hypothesis {h!r} of world {world.name!r}; "
                       f"valid: {', '.join(world.hypotheses)}")
    return names


def _conditions(data: dict, path: Path, trials: dict[str, Trial], default_k: Any) -> tuple[Condition, ...]:
    raw = data.get("conditions")
    if raw is None:
        raw = {"all": {}}
    if not isinstance(raw, dict) or not raw:
        raise _err(path, "conditions", f"expected a mapping of condition name -> settings, got {raw!r}")
    labels = sorted({t.demonstration.condition for t in trials.values()})
    out = []
    for name, spec in raw.items():
        where = f"conditions.{name}"
        if not isinstance(name, str) or not NAME_RE.match(name):
            raise _err(path, "conditions", f"condition names are letters, digits, '_', '.', '-'; got {name!r}")
        spec = {} if spec is None else spec
        if not isinstance(spec, dict):
            raise _err(path, where, f"expected a mapping, got {type(spec).__name__}")
        bad = sorted(str(k) for k in spec if k not in CONDITION_FIELDS)
        if bad:
            raise _err(path, f"{where}.{bad[0]}", f"unknown field; fields are {', '.join(CONDITION_FIELDS)}")
        told = spec.get("told")
        if told is not None and told not in TOLD:
            raise _err(path, f"{where}.told", f"expected one of {', '.join(TOLD)}, got {told!r}")
        if "demonstrations" in spec:
            wanted = _names(spec["demonstrations"], path, f"{where}.demonstrations")
            for w in wanted:
                if w not in labels:
                    raise _err(path, f"{where}.demonstrations", f"no demonstration has the condition label {w!r}; "
                               f"labels: {', '.join(labels)}")
            pool = tuple(t.id for t in trials.values() if t.demonstration.condition in wanted)
        else:
            pool = tuple(trials)
        k_default = len(pool) if default_k is None else default_k
        k = _int(spec, "trials_per_participant", f"{path}: {where}", k_default, 1,
                 min(len(pool), MAX_TRIALS_PER_PARTICIPANT)) if "trials_per_participant" in spec else k_default
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= min(len(pool), MAX_TRIALS_PER_PARTICIPANT):
            raise _err(path, "trials_per_participant", f"expected an integer in [1, "
                       f"{min(len(pool), MAX_TRIALS_PER_PARTICIPANT)}] (condition {name!r} has {len(pool)} "
                       f"demonstrations), got {k!r}")
        out.append(Condition(name=name, told=told, instructions=_text(spec, "instructions", path, default=""),
                             trials=pool, trials_per_participant=k))
    return tuple(out)
