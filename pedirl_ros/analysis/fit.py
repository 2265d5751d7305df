"""`pedirl fit` as one call: read a demonstrations file of one world and fit the doing and showing models per
hypothesis x condition (core.fitting.fit_models, Section 4.2.1); the report's JSON, table rows and the
figure's data label. No printing, no matplotlib."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from pedirl_ros.core.demonstrations import Demonstration, WorldCache, read_demonstrations
from pedirl_ros.core.errors import DemonstrationError
from pedirl_ros.core.fitting import FitResult, fit_models
from pedirl_ros.core.params import FitGrid
from pedirl_ros.core.world import World


def data_label(demos: Sequence[Demonstration]) -> str:
    """What the demonstrations are, from their `meta.source`: human (comdem import), synthetic (pedirl sample)."""
    sources = {str((d.meta or {}).get("source", "")) for d in demos}
    if sources and all(src.startswith("comdem-data-code") for src in sources):
        return "Human data: the paper's Experiment 2 participants (comdem-data-code)"
    if sources and all(src == "pedirl sample" for src in sources):
        return "Synthetic data: demonstrations drawn from the models (pedirl sample)"
    return "Data as given (not marked as human or synthetic)"


@dataclass(frozen=True)
class FitReport:
    """The world, the demonstrations read and the fit (core.fitting.FitResult)."""

    world: World
    demos: tuple[Demonstration, ...]
    result: FitResult

    def summary(self) -> dict[str, object]:
        """`pedirl fit --json`: per group the best doing and showing fits, their normalised fits and edges; per
        condition the normalised fits (Figure 3); the notes."""
        result = self.result
        return {
            "world": self.world.name, "epsilon": result.epsilon, "seconds": result.seconds,
            "groups": [{"hypothesis": g.hypothesis, "condition": g.condition, "n": g.n_demonstrations,
                        "doing": {"lambda": g.doing_temperature,
                                  "median_log_likelihood": g.doing_median_log_likelihood},
                        "showing": None if g.showing_params is None else {
                            "lambda": g.showing_params.temperature, "l_max": g.showing_params.l_max,
                            "p_min": g.showing_params.p_min, "alpha": g.showing_params.alpha,
                            "median_log_likelihood": g.showing_median_log_likelihood},
                        "normalized": dict(zip(("doing", "showing"), g.normalized, strict=True)),
                        "edges": list(g.edges)}
                       for g in result.groups],
            "by_condition": {c: {"doing": d, "showing": s, "n_hypotheses": n}
                             for c, (d, s, n) in result.by_condition().items()},
            "notes": list(result.notes)}

    def group_table(self) -> tuple[list[str], list[list[object]]]:
        """(header, rows): per hypothesis x condition the best doing and showing fits, normalised."""
        rows = []
        for g in self.result.groups:
            sp = g.showing_params
            d, s = g.normalized
            rows.append([g.hypothesis, g.condition, g.n_demonstrations, f"{g.doing_temperature:g}",
                         f"{g.doing_median_log_likelihood:.3f}",
                         "-" if sp is None else f"{sp.temperature:g}", "-" if sp is None else sp.l_max,
                         "-" if sp is None else f"{sp.p_min:g}", "-" if sp is None else f"{sp.alpha:g}",
                         f"{g.showing_median_log_likelihood:.3f}", f"{d:.3f}", f"{s:.3f}"])
        return (["hypothesis", "condition", "n", "do lambda", "do log med-lik", "show lambda", "l_max", "p_min",
                 "alpha", "show log med-lik", "norm do", "norm show"], rows)

    def condition_table(self) -> tuple[list[str], list[list[object]]]:
        """(header, rows): per condition the mean normalised fits (Figure 3)."""
        return (["condition", "doing model", "showing model", "hypotheses"],
                [[c, f"{d:.3f}", f"{s:.3f}", n] for c, (d, s, n) in self.result.by_condition().items()])

    def edges(self) -> list[str]:
        """One line per best fit at an edge of the search, "<hypothesis> <condition>: <edge>"."""
        return [f"{g.hypothesis} {g.condition}: {e}" for g in self.result.groups for e in g.edges]


def fit_file(path: str, grid: FitGrid, *, epsilon: float = 1e-4, include_cutoff: bool = False,
             observing: str = "raw", jobs: int | None = None, max_model_mb: float | None = None,
             allow_incomplete: bool = False,
             progress: Callable[[int, int, str], None] | None = None) -> FitReport:
    """Read `path` (demonstrations of one world) and fit it over `grid` (core.fitting.fit_models has the
    options). DemonstrationError when the file holds none."""
    worlds = WorldCache()
    demos = read_demonstrations(path, worlds=worlds, allow_incomplete=allow_incomplete)
    if not demos:
        raise DemonstrationError(f"{path}: no demonstrations")
    world = worlds.get(demos[0].world)
    result = fit_models(world, demos, grid=grid, epsilon=epsilon, include_cutoff=include_cutoff,
                        observing=observing, jobs=jobs, max_model_mb=max_model_mb, progress=progress)
    return FitReport(world, tuple(demos), result)
