"""The analysis of recorded runs behind `pedirl analyze`: each episode of each recording rebuilt, re-observed
offline and scored; no ROS, no printing, no matplotlib.

Per episode: the offline observer (the recorded parameters, or the options' lambda / prior / observer)
against the recorded beliefs, legibility measures and the behavioural measures. `analyze_recordings` writes the table
(episodes.csv, episodes.md: one row per episode, streamed) and the summary (summary.csv, summary.md: the
conditions side by side) into the output folder and returns them with the messages; messages, progress
and the per-episode figure are callbacks (the command line prints, draws a bar, and plots with
plotting.episode.plot_episode).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pedirl_ros.analysis.replay import BEHAVIOUR_MEASURES, EpisodeResult, analyze_episodes
from pedirl_ros.analysis.tables import markdown_table
from pedirl_ros.bag.contract import EpisodeStream, config_value, flatten_metadata
from pedirl_ros.bag.episodes import Episode
from pedirl_ros.bag.errors import BagError
from pedirl_ros.bag.reader import BagReader
from pedirl_ros.core.errors import ModelError, WorldError
from pedirl_ros.core.limits import quote
from pedirl_ros.core.measures import RunningMeanSE
from pedirl_ros.core.observation import ObserverConfig, ObserverModel
from pedirl_ros.core.params import DEFAULT_PARAMS, OBSERVER_MODELS
from pedirl_ros.core.safeload import try_json
from pedirl_ros.core.textfile import atomic_output, ensure_folder, write_text_atomic
from pedirl_ros.core.world import World, load_world

BELIEF_TOLERANCE = 1e-9
"""Largest offline-online difference accepted when the recorded parameters are used."""
BATCH_EPISODES = 512
"""Most episodes analysed together (replay.analyze_episodes)."""
BATCH_VALUES = 1 << 20
"""Most positions and belief values held back for one batch (a long robot episode goes alone)."""


@dataclass(frozen=True)
class AnalyzeOptions:
    """What to analyse and the user's overrides of the recorded configuration (None: the recorded value).

    bags: the recordings. output: the folder for the tables (and figures). world: analyse in this world
    (shipped name or YAML path) instead of the recorded one. temperature (lambda), prior (text, a list or
    None), observer ("literal"/"pragmatic"), alpha, l_max, p_min (the pragmatic teacher's), cell_size:
    overrides. threshold: the P(R*) level of steps_to_threshold.
    """

    bags: Sequence[str]
    output: str | Path
    world: str | None = None
    threshold: float = 0.8
    temperature: float | None = None
    prior: object = None
    observer: str | None = None
    alpha: float | None = None
    l_max: int | None = None
    p_min: float | None = None
    cell_size: float | None = None


def _parse_prior(text: object, where: str) -> tuple[float, ...] | None:
    if text is None or text == "" or (isinstance(text, str) and text.strip().lower() in ("uniform", "none")):
        return None
    if isinstance(text, list):
        if not text or text == [0.0]:  # the observer node's spelling of "uniform"
            return None
        values = text
    else:
        parsed, _problem = try_json(str(text))
        values = parsed if isinstance(parsed, list) else str(text).split(",")
    try:
        prior = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ModelError(f"{where}: expected comma-separated probabilities or 'uniform', got {quote(text)}") from None
    if not prior or any(not math.isfinite(p) or p < 0 for p in prior) or sum(prior) <= 0:
        raise ModelError(f"{where}: expected non-negative probabilities with a positive sum, got {quote(text)}")
    return prior


def _number(value: object, where: str) -> float | None:
    if value is None:
        return None
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise BagError(f"{where}: expected a number, got {value!r}") from None
    return out


@dataclass
class BagContext:
    """What one recording says about how it was made, and the user's overrides."""

    name: str
    flat: dict[str, object]
    args: AnalyzeOptions
    messages: list[str] = field(default_factory=list)
    _warned: set[str] = field(default_factory=set)
    _configs: dict[tuple, tuple[ObserverConfig, bool]] = field(default_factory=dict)

    def once(self, key: str, text: str) -> None:
        if key not in self._warned:
            self._warned.add(key)
            self.messages.append(text)

    def _key(self, condition: str, n_hypotheses: int, observer: dict | None) -> tuple:
        return condition, n_hypotheses, repr(sorted(observer.items())) if observer else None

    def knows(self, condition: str, n_hypotheses: int, observer: dict | None = None) -> bool:
        """The configuration for these was worked out already (`config` will say nothing new)."""
        return self._key(condition, n_hypotheses, observer) in self._configs

    def config(self, condition: str, n_hypotheses: int, observer: dict | None = None) -> tuple[ObserverConfig, bool]:
        """The observer configuration for a condition, and whether it is the recorded one.

        Sources, first found wins: the command line; the observer node's own configuration (its
        `status` message, `observer`); the metadata record; the defaults. Worked out once per condition,
        number of hypotheses and observer configuration (every episode asks).
        """
        key = self._key(condition, n_hypotheses, observer)
        if key not in self._configs:
            self._configs[key] = self._config(condition, n_hypotheses, observer)
        return self._configs[key]

    def _config(self, condition: str, n_hypotheses: int, observer: dict | None) -> tuple[ObserverConfig, bool]:
        a = self.args
        flat = dict(self.flat)
        if observer:
            flat.update({f"{condition}.observer.{k}": v for k, v in observer.items()})
        recorded = True

        def pick(cli, key, default, conv=_number):
            nonlocal recorded
            if cli is not None:
                recorded = False
                return cli
            value = config_value(flat, key, condition)
            if value is None:
                return default
            return conv(value, f"{self.name}: recorded {key!r}")

        temperature = pick(a.temperature, "lambda", None)
        if temperature is None:
            temperature = DEFAULT_PARAMS.temperature
            self.once(f"lambda/{condition}", f"{self.name}: no recorded lambda for {condition or '/'}; "
                      f"using {temperature:g} (pass --lambda)")
        if a.prior is not None:
            prior = _parse_prior(a.prior, "--prior")
            recorded = False
        else:
            value = config_value(flat, "prior", condition)
            value = config_value(flat, "observer_prior", condition) if value is None else value
            prior = _parse_prior(value, f"{self.name}: recorded 'prior'")
        if prior is not None and len(prior) != n_hypotheses:
            raise ModelError(f"prior: expected {n_hypotheses} probabilities (one per hypothesis), got {len(prior)}")
        recorded_model = str(config_value(flat, "observer", condition) or config_value(flat, "model", condition)
                             or "literal")
        model = a.observer
        if model is None:
            model = recorded_model
            if model not in OBSERVER_MODELS:
                self.once(f"model/{condition}", f"{self.name}: recorded observer {model!r} is not available "
                          "offline; using literal")
                model = "literal"
                recorded = False
        else:
            recorded = recorded and model == recorded_model
        margin = config_value(flat, "entry_margin", condition)
        origin = config_value(flat, "grid_origin", condition)
        if origin is not None and not (isinstance(origin, list) and len(origin) == 3):
            raise BagError(f"{self.name}: recorded 'grid_origin': expected [x, y, yaw], got {origin!r}")
        frame = config_value(flat, "frame_id", condition)
        literal_recorded = recorded
        d = DEFAULT_PARAMS
        teacher = {"alpha": float(pick(a.alpha, "alpha", d.alpha)), "l_max": int(pick(a.l_max, "l_max", d.l_max)),
                   "p_min": float(pick(a.p_min, "p_min", d.p_min))}
        if model == "literal":  # the literal observer does not depend on the teacher's parameters
            recorded = literal_recorded
        cfg = ObserverConfig(
            model=model,
            temperature=float(temperature),
            prior=prior,
            discount=pick(None, "discount", None),
            **teacher,
            cell_size=float(pick(a.cell_size, "cell_size", 1.0)),
            origin=(0.0, 0.0, 0.0) if origin is None else tuple(
                _number(v, f"{self.name}: recorded 'grid_origin'") for v in origin),
            **({} if margin is None else {"entry_margin": _number(margin, f"{self.name}: recorded 'entry_margin'")}),
            frame_id=None if frame is None else str(frame),
        )
        return cfg, recorded


# --------------------------------------------------------------------------- rows and summary


def _fmt(value: object, digits: int = 4) -> str:
    kind = type(value)
    if kind is str:
        return value  # type: ignore[return-value]
    if kind is float and value == value and not (value != 0 and abs(value) < 1e-3):  # type: ignore[operator]
        return f"{value:.{digits}f}"
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if value != 0 and abs(value) < 1e-3:
            return f"{value:.1e}"
        return f"{value:.{digits}f}"
    return str(value)


def row_columns(threshold: float) -> list[str]:
    return ["bag", "condition", "episode", "episode_id", "hypothesis", "mode", "world", "status", "steps",
            "final_p_true", "legibility", f"steps_to_{threshold:g}", "relative_cost", "length_ratio",
            "belief_max_diff", "n_beliefs", *BEHAVIOUR_MEASURES, "notes"]


NEVER = "never"
"""The steps_to_threshold cell of a path whose P(R*) never stays at or above the threshold. A measure that
was left out or is undefined (None, or nan in episodes.csv) is an empty cell instead."""


def result_row(bag: str, r: EpisodeResult) -> list[object]:
    """The cells of one episodes.csv row (columns: row_columns); None: left out or undefined."""
    to_threshold = NEVER if r.path_measured and r.steps_to_threshold is None else r.steps_to_threshold
    return ([bag, r.condition or "/", r.index, r.episode_id or "", r.hypothesis or "?", r.mode or "?", r.world,
             r.status, r.n_steps, r.final_p_true, r.legibility, to_threshold, r.relative_cost,
             r.length_ratio, r.belief_max_diff, r.n_beliefs]
            + [r.behaviour.get(m) for m in BEHAVIOUR_MEASURES] + ["; ".join(r.notes)])


class Summary:
    """Running mean and standard error per condition and measure (constant memory)."""

    MEASURES = ("final_p_true", "legibility", "steps_to_threshold", "reached_threshold", "relative_cost",
                "length_ratio", "steps")

    def __init__(self) -> None:
        self.stats: dict[tuple[str, str], RunningMeanSE] = {}
        self.counts: dict[str, list[int]] = {}
        self.max_diff: dict[str, float] = {}

    def _add(self, cond: str, name: str, value: object) -> None:
        if value is None or isinstance(value, str):
            return
        v = float(value)
        if math.isnan(v):
            return
        s = self.stats.get((cond, name))
        if s is None:
            s = self.stats[(cond, name)] = RunningMeanSE()
        s.add(v)

    def add(self, r: EpisodeResult) -> None:
        cond = r.condition or "/"
        c = self.counts.setdefault(cond, [0, 0])
        c[0] += 1
        c[1] += r.status == "complete"
        if r.hypothesis is None or r.n_steps == 0:
            return
        self._add(cond, "final_p_true", r.final_p_true)
        self._add(cond, "legibility", r.legibility)
        self._add(cond, "steps_to_threshold", r.steps_to_threshold)
        if r.path_measured:  # a path left out neither reached the threshold nor failed to
            self._add(cond, "reached_threshold", r.steps_to_threshold is not None)
        self._add(cond, "relative_cost", r.relative_cost)
        self._add(cond, "length_ratio", r.length_ratio)
        self._add(cond, "steps", r.n_steps)
        for m in BEHAVIOUR_MEASURES:
            self._add(cond, m, r.behaviour.get(m))
        if not math.isnan(r.belief_max_diff):
            self.max_diff[cond] = max(self.max_diff.get(cond, 0.0), r.belief_max_diff)

    def mean_se(self, cond: str, name: str) -> tuple[float, float, int]:
        s = self.stats.get((cond, name))
        return (float("nan"), float("nan"), 0) if s is None else s.mean_se()

    def conditions(self) -> list[str]:
        order = {"show": 0, "do": 1}
        return sorted(self.counts, key=lambda c: (order.get(c.split("/")[-1], 2), c))

    def side_by_side(self, threshold: float) -> tuple[list[str], list[list[str]]]:
        conds = self.conditions()
        header = ["measure", *conds]
        rows = [["episodes (complete)"] + [f"{self.counts[c][0]} ({self.counts[c][1]})" for c in conds]]
        for name in self.MEASURES + tuple(BEHAVIOUR_MEASURES):
            label = {"steps_to_threshold": f"steps_to_{threshold:g} (reached)",
                     "reached_threshold": f"fraction reaching {threshold:g}"}.get(name, name)
            cells = []
            for c in conds:
                mean, se, n = self.mean_se(c, name)
                cells.append("-" if n == 0 else f"{mean:.3f} ± {se:.3f} ({n})" if n > 1 else f"{mean:.3f} (1)")
            rows.append([label, *cells])
        rows.append(["belief_max_diff (max)"] + [_fmt(self.max_diff.get(c, float("nan"))) for c in conds])
        return header, rows

    def long_rows(self) -> list[list[object]]:
        out = []
        for c in self.conditions():
            for name in self.MEASURES + tuple(BEHAVIOUR_MEASURES):
                mean, se, n = self.mean_se(c, name)
                out.append([c, name, mean, se, n])
        return out


@dataclass
class Analysis:
    """Everything `analyze_recordings` produced: the table's rows (formatted), the summary, the messages said, the
    recordings that could not be read, the episodes whose offline posterior differs from the recorded one
    with the recorded parameters, the figures written."""

    rows: list[list[object]]
    summary: Summary
    messages: list[str]
    failed_bags: list[str]
    belief_failures: int
    figures: list[Path]


def _world_for(episode: Episode, stream: EpisodeStream, ctx: BagContext) -> str | None:
    return episode.world or stream.builder.world_of(episode.condition) or (
        str(config_value(ctx.flat, "world", episode.condition))
        if config_value(ctx.flat, "world", episode.condition) is not None else None)


def _load_recorded_world(name: str, source: str | None, ctx: BagContext) -> World | None:
    """The shipped world of that name, else the file the planner loaded if it is here; None (said once)."""
    try:
        return load_world(name)
    except WorldError as exc:
        if source and Path(source).is_file():
            try:
                world = load_world(source)
                if world.name == name:
                    return world
            except WorldError:
                pass
        ctx.once(f"world/{name}", f"{ctx.name}: {exc}")
        return None


PlotEpisode = Callable[..., None]
"""plot(world, episode, result, path, threshold=...): draws one episode's figure to `path`."""


def analyze_recordings(args: AnalyzeOptions, *, say: Callable[[str], None] | None = None,
            progress: Callable[[int, int, str], None] | None = None, plot: PlotEpisode | None = None) -> Analysis:
    """Analyse every episode of `args.bags` and write the tables into `args.output` (module docstring).

    say: called with each message (an unreadable recording, a warning, a note about the configuration) as
    it comes; progress: called (recordings done, recordings, "<n> episodes") as the work goes on; plot:
    draws each episode's figure into <output>/figures (None: no figures). A recording that cannot be read
    is reported and listed in `failed_bags`; the others are analysed.
    """
    out_dir = ensure_folder(args.output)
    if not 0 < args.threshold <= 1:
        raise ModelError(f"--threshold: expected a probability in (0, 1], got {args.threshold}")
    fixed_world: World | None = load_world(args.world) if args.world else None
    columns = row_columns(args.threshold)
    rows: list[list[object]] = []
    summary = Summary()
    messages: list[str] = []
    failed: list[str] = []
    figures: list[Path] = []
    belief_failures = 0
    worlds: dict[str, World | None] = {}
    observers: dict[tuple[str, ObserverConfig], ObserverModel] = {}
    if plot is not None:
        ensure_folder(out_dir / "figures")
    n_bags, n_done, n_episodes = len(args.bags), 0, 0

    def tell(text: str) -> None:
        messages.append(text)
        if say is not None:
            say(text)

    def advance(n_episodes: int) -> None:
        nonlocal n_done
        n_done += 1
        if progress is not None:
            progress(n_done, n_bags, f"{n_episodes} episodes")

    def analyse_held(bag: str, ctx: BagContext, stem: str, pending: list[tuple[Episode, World, bool]],
                     pending_key: tuple | None) -> None:
        """Analyse the episodes held back (one observer), then write their rows in order."""
        nonlocal n_episodes, belief_failures
        if not pending:
            return
        results = analyze_episodes([e for e, _w, _r in pending], observers[pending_key],
                                   threshold=args.threshold)
        for (episode, world, recorded), result in zip(pending, results, strict=True):
            if recorded and episode.episode_id is None and len(episode.belief):
                # A robot's episode, cut from the stream here: the online observer's own episodes may
                # begin elsewhere, so its beliefs are not a check of this offline posterior.
                ctx.once(f"unnumbered/{episode.condition}",
                         f"{bag}: {episode.condition or '/'}: episodes without the planner's numbering (a "
                         "robot's stream): the recorded beliefs are not compared with the offline posterior")
            elif recorded and result.belief_max_diff > BELIEF_TOLERANCE:
                belief_failures += 1
                ctx.once(f"belief/{episode.condition}",
                         f"{bag}: {episode.label}: offline posterior differs from the recorded belief by "
                         f"{result.belief_max_diff:.3g} (> {BELIEF_TOLERANCE:g}) with the recorded parameters")
            if not episode.complete:
                ctx.once(f"incomplete/{episode.index}",
                         f"{bag}: {episode.label} ({episode.hypothesis or '?'}) has no end event: "
                         "reported as incomplete")
            row = result_row(bag, result)
            writer.writerow([_csv(v) for v in row])
            rows.append([_fmt(v) for v in row])
            summary.add(result)
            if plot is not None and result.n_steps >= 0:
                fig_path = out_dir / "figures" / (
                    f"{_short(stem)}_{_short((episode.condition or 'root').replace('/', '_'))}_"
                    f"{episode.index:04d}_{_short(_safe(episode.hypothesis or 'unknown'))}.png")
                plot(world, episode, result, fig_path, threshold=args.threshold)
                figures.append(fig_path)
            n_episodes += 1
            if progress is not None:
                progress(n_done, n_bags, f"{n_episodes} episodes")
        pending.clear()

    csv_path = out_dir / "episodes.csv"
    with atomic_output(csv_path, newline="") as csv_file:
        writer = csv.writer(csv_file, lineterminator="\n")
        writer.writerow(columns)
        for bag in args.bags:
            try:
                reader = BagReader(bag)
            except BagError as exc:
                tell(f"error: {exc}")
                failed.append(bag)
                advance(n_episodes)
                continue
            for w in reader.warnings:
                tell(f"warning: {w}")
            n_warnings = len(reader.warnings)
            ctx = BagContext(name=bag, flat=flatten_metadata(reader.metadata), args=args)
            stream = EpisodeStream(reader, ctx.flat)
            skipped_world: dict[str, int] = {}
            stem = Path(bag).stem
            pending: list[tuple[Episode, World, bool]] = []
            pending_key: tuple | None = None
            held = 0  # positions and belief values in `pending`
            # (condition, world) -> (the observer configuration it was worked out for, recorded?, observer key)
            same_as_last: dict[tuple[str, int], tuple[dict | None, bool, tuple]] = {}

            # Episodes are analysed in batches of one observer; whatever may say something (a world loaded,
            # a configuration worked out) first analyses what is held back, so the messages keep their order.
            for episode in stream:
                name = _world_for(episode, stream, ctx)
                if fixed_world is not None:
                    if name is not None and name != fixed_world.name:
                        skipped_world[name] = skipped_world.get(name, 0) + 1
                        continue
                    world = fixed_world
                else:
                    if name is None:
                        analyse_held(bag, ctx, stem, pending, pending_key)
                        ctx.once("noworld", f"{bag}: the recording does not say its world; pass --world")
                        skipped_world["(unknown)"] = skipped_world.get("(unknown)", 0) + 1
                        continue
                    if name not in worlds:
                        analyse_held(bag, ctx, stem, pending, pending_key)
                        worlds[name] = _load_recorded_world(name, stream.world_sources.get(episode.condition), ctx)
                    world = worlds[name]
                    if world is None:
                        skipped_world[name] = skipped_world.get(name, 0) + 1
                        continue
                observed = stream.observer_config.get(episode.condition)
                last = same_as_last.get((episode.condition, id(world)))
                if last is not None and last[0] is observed:  # (`observed` is held there: its id stays its own)
                    recorded, key = last[1], last[2]
                else:
                    if not ctx.knows(episode.condition, world.n_hypotheses, observed):
                        analyse_held(bag, ctx, stem, pending, pending_key)
                    cfg, recorded = ctx.config(episode.condition, world.n_hypotheses, observed)
                    key = (world.source, cfg)
                    if key not in observers:
                        analyse_held(bag, ctx, stem, pending, pending_key)
                        observers[key] = ObserverModel(world, cfg)
                    same_as_last[(episode.condition, id(world))] = (observed, recorded, key)
                size = len(episode.positions) + episode.belief.size
                held = held if pending else 0
                if key != pending_key or len(pending) >= BATCH_EPISODES or held + size > BATCH_VALUES:
                    analyse_held(bag, ctx, stem, pending, pending_key)
                    pending_key, held = key, 0
                pending.append((episode, world, recorded))
                held += size
            analyse_held(bag, ctx, stem, pending, pending_key)
            for line in stream.messages_about_topics():
                ctx.messages.append(line)
            for name, n in sorted(skipped_world.items()):
                target = f"world {fixed_world.name!r} (--world)" if fixed_world else "any shipped world"
                ctx.messages.append(f"{bag}: {n} episode(s) recorded in world {name!r} do not match {target}; "
                                    "not analysed (the other episodes are)")
            for note in stream.builder.notes[:20]:
                ctx.messages.append(f"{bag}: {note}")
            if len(stream.builder.notes) > 20:
                ctx.messages.append(f"{bag}: ... and {len(stream.builder.notes) - 20} more such notes")
            for text in ctx.messages:
                tell(text)
            for w in reader.warnings[n_warnings:]:
                tell(f"warning: {w}")
            advance(n_episodes)

    write_text_atomic(out_dir / "episodes.md", markdown_table(columns, rows) + "\n")
    side_header, side_rows = summary.side_by_side(args.threshold)
    write_text_atomic(out_dir / "summary.md", markdown_table(side_header, side_rows) + "\n")
    with atomic_output(out_dir / "summary.csv", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["condition", "measure", "mean", "se", "n"])
        for r in summary.long_rows():
            w.writerow([_csv(v) for v in r])
    return Analysis(rows, summary, messages, failed, belief_failures, figures)


def _csv(value: object) -> object:
    kind = type(value)
    if kind is str or kind is int:
        return value
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else repr(value)
    if isinstance(value, bool):
        return int(value)
    return value


def _short(text: str, limit: int = 60) -> str:
    """A file-name part of at most `limit` characters: longer ones (a 250-character namespace) are cut,
    with a hash of the whole so that two long names stay distinct."""
    if len(text) <= limit:
        return text
    import hashlib

    return f"{text[:limit - 9]}-{hashlib.sha1(text.encode()).hexdigest()[:8]}"


def _safe(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else f"%{ord(ch):02X}" for ch in text)


