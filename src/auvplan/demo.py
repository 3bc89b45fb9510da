"""The thesis experiments (chapter 5) as one call: `auvplan demo`.

Runs every bundled scenario (and pipeline-current a second time without the replanner),
draws figures 5.1-5.5 and one figure for each other scenario, writes one interactive HTML
report per run (:data:`EXPERIMENTS`; ``<key>.html``, see :func:`report_name`), optionally
runs the whale
scenarios over several seeds for per-level statistics, and writes summary.json and
summary.md. What the thesis leads one to expect of each run is in :data:`EXPECTED`, and only
there.

The runs go through the campaign machinery (:mod:`auvplan.campaign`), the one implementation
of "run many missions": each run is a :class:`~auvplan.campaign.spec.RunSpec`, executed by
:func:`auvplan.campaign.engine.execute` in this process (`jobs` 1) or on a local Ray
(`jobs` > 1), and mapped to the same row a campaign stores; the whale-over-seeds statistics
are computed from those rows (:func:`auvplan.campaign.stats.whale_statistics`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvplan.errors import AuvplanError
from auvplan.sim.log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from auvplan.campaign.spec import RunSpec

__all__ = [
    "EXPECTED",
    "EXPERIMENTS",
    "FIGURES",
    "WHALE_SCENARIOS",
    "DemoResult",
    "Expectation",
    "Experiment",
    "count_runs",
    "report_name",
    "run_demo",
]


@dataclass(frozen=True)
class Experiment:
    """One run of the demo: a bundled scenario, with the replanner on (None: as the
    mission file says) or off."""

    key: str
    scenario: str
    replan: bool | None = None


@dataclass(frozen=True)
class Expectation:
    """What the thesis leads one to expect: `values` must equal keys of RunLog.to_dict()."""

    values: dict[str, Any]
    text: str


EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("pipeline-nominal", "pipeline-nominal"),
    Experiment("pipeline-current --no-replan", "pipeline-current", replan=False),
    Experiment("pipeline-current", "pipeline-current", replan=True),
    Experiment("pipeline-obstacle", "pipeline-obstacle"),
    Experiment("pipeline-camera-loss", "pipeline-camera-loss"),
    Experiment("pipeline-sensor-loss", "pipeline-sensor-loss"),
    Experiment("whale-p100", "whale-p100"),
    Experiment("whale-p75", "whale-p75"),
    Experiment("whale-p50", "whale-p50"),
    Experiment("whale-p25", "whale-p25"),
)

#: The thesis's expected outcome per experiment (chapter 5; DESIGN.md "Domain facts").
EXPECTED: dict[str, Expectation] = {
    "pipeline-nominal": Expectation({"outcome": "completed"}, "completed (fig. 5.1)"),
    "pipeline-current --no-replan": Expectation(
        {"outcome": "failed"}, "failed: the current stops the track (fig. 5.2)"
    ),
    "pipeline-current": Expectation(
        {"outcome": "completed"}, "completed: leaves the current, returns by another path (5.3)"
    ),
    "pipeline-obstacle": Expectation({"outcome": "completed"}, "completed around the obstacle"),
    "pipeline-camera-loss": Expectation(
        {"outcome": "completed"}, "completed with the imaging sonar"
    ),
    "pipeline-sensor-loss": Expectation({"outcome": "aborted"}, "aborted: emergency surface"),
    "whale-p100": Expectation({"outcome": "completed"}, "completed: whale tracked (5.4)"),
    "whale-p75": Expectation({"outcome": "completed"}, "completed: whale tracked, as 100 % (5.4)"),
    "whale-p50": Expectation(
        {"outcome": "completed"}, "completed: whale seen late, followed with a delay (5.5)"
    ),
    "whale-p25": Expectation({"returned_to_start": True}, "track lost, returns to the start (5.5)"),
}

#: (file name, experiment keys, panel titles); one key: plot_run, several: side by side.
FIGURES: tuple[tuple[str, tuple[str, ...], tuple[str | None, ...]], ...] = (
    ("fig5_1_pipeline_nominal.png", ("pipeline-nominal",), ("Fig. 5.1 pipeline-nominal",)),
    (
        "fig5_2_pipeline_current_no_replan.png",
        ("pipeline-current --no-replan",),
        ("Fig. 5.2 pipeline-current without the replanner",),
    ),
    (
        "fig5_3_pipeline_current_replan.png",
        ("pipeline-current",),
        ("Fig. 5.3 pipeline-current with the replanner",),
    ),
    (
        "fig5_2_5_3_pipeline_current_comparison.png",
        ("pipeline-current --no-replan", "pipeline-current"),
        ("pipeline-current without the replanner", "pipeline-current with the replanner"),
    ),
    (
        "fig5_4_whale_p100_p75.png",
        ("whale-p100", "whale-p75"),
        ("Fig. 5.4 whale, perception 100 %", "Fig. 5.4 whale, perception 75 %"),
    ),
    (
        "fig5_5_whale_p50_p25.png",
        ("whale-p50", "whale-p25"),
        ("Fig. 5.5 whale, perception 50 %", "Fig. 5.5 whale, perception 25 %"),
    ),
    ("pipeline-obstacle.png", ("pipeline-obstacle",), (None,)),
    ("pipeline-camera-loss.png", ("pipeline-camera-loss",), (None,)),
    ("pipeline-sensor-loss.png", ("pipeline-sensor-loss",), (None,)),
)

#: Battery figures: (file name, experiment key).
ENERGY_FIGURES: tuple[tuple[str, str], ...] = (("energy_pipeline_current.png", "pipeline-current"),)

WHALE_SCENARIOS: tuple[str, ...] = ("whale-p100", "whale-p75", "whale-p50", "whale-p25")

DEFAULT_SEEDS = 20


@dataclass
class DemoResult:
    """What `run_demo` produced."""

    out: Path
    results: list[Any]  # list[ScenarioResult]
    whale_stats: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)

    @property
    def all_matched(self) -> bool:
        return all(r.matched is not False for r in self.results)

    @property
    def summary_md(self) -> Path:
        return self.out / "summary.md"


# ---------------------------------------------------------------------- running
def _run_one(scenario: str, replan: bool | None, seed: int | None) -> RunLog:
    """One demo run: the campaign's simulation of a bundled scenario."""
    from auvplan.campaign.runs import simulate_run
    from auvplan.campaign.spec import make_run

    return simulate_run(make_run(scenario, seed=seed, replan=replan))


def _simulate(run: RunSpec) -> RunLog:
    """The campaign engine's hook: a demo run is `_run_one` of its scenario."""
    return _run_one(run.mission, run.replan, run.seed)


def _scenario_seed(scenario: str) -> int:
    from auvplan.mission.mission import load_mission

    return load_mission(scenario).spec.seed


def _seed_jobs(seeds: int) -> list[tuple[str, int]]:
    """(whale scenario, seed) for the statistics: seeds base .. base + seeds - 1, minus the
    base seed, whose run the main experiments already make."""
    jobs: list[tuple[str, int]] = []
    if seeds <= 1:
        return jobs
    for name in WHALE_SCENARIOS:
        base = _scenario_seed(name)
        jobs += [(name, base + i) for i in range(1, seeds)]
    return jobs


def count_runs(seeds: int) -> int:
    """How many mission runs `run_demo(seeds=seeds)` makes (for a progress bar)."""
    return len(EXPERIMENTS) + (len(WHALE_SCENARIOS) * (seeds - 1) if seeds > 1 else 0)


def report_name(key: str) -> str:
    """The file of an experiment's HTML report: "pipeline-current --no-replan" ->
    "pipeline-current-no-replan.html"."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "-", key.replace(" --", "-")).strip("-._")
    return f"{stem or 'run'}.html"


def _check_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise AuvplanError(f"--out: '{out}' exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AuvplanError(f"--out: cannot create directory '{out}' ({exc.strerror})") from None


def run_demo(
    out: str | Path = "auvplan-demo",
    seeds: int = DEFAULT_SEEDS,
    jobs: int = 1,
    on_run: Callable[[str], None] | None = None,
    mcap: bool = False,
) -> DemoResult:
    """Run every experiment, write the figures and summaries into `out`.

    `seeds`: runs per whale scenario for the statistics (0 or 1: none beyond the main run).
    `jobs`: worker processes (1: run here, in order). `on_run(label)` is called after each
    mission run, for a progress bar. `mcap`: also one Foxglove MCAP file per experiment,
    ``<key>.mcap`` beside its HTML report (auvplan.export).
    """
    from auvplan.campaign.stats import whale_statistics
    from auvplan.report.summary import ScenarioResult, write_summary_json, write_summary_md

    if seeds < 0:
        raise AuvplanError(f"--seeds: must be >= 0 (got {seeds})")
    if jobs < 1:
        raise AuvplanError(f"--jobs: must be >= 1 (got {jobs})")
    target = Path(out)
    _check_out(target)

    from auvplan.campaign.spec import make_run

    runs = [
        make_run(e.scenario, _scenario_seed(e.scenario), e.replan, "demo", e.key)
        for e in EXPERIMENTS
    ]
    runs += [
        make_run(name, seed, None, "demo", f"{name} seed {seed}")
        for name, seed in _seed_jobs(seeds)
    ]
    logs, rows = _run_all(runs, jobs, on_run)

    figure_of = {keys[0]: name for name, keys, _ in FIGURES if len(keys) == 1}
    for name, keys, _ in FIGURES:
        for k in keys:
            figure_of.setdefault(k, name)
    results = [
        ScenarioResult(
            key=e.key,
            log=logs[e.key],
            expected=EXPECTED[e.key].values if e.key in EXPECTED else {},
            thesis=EXPECTED[e.key].text if e.key in EXPECTED else "",
            figure=figure_of.get(e.key),
            html=report_name(e.key),
        )
        for e in EXPERIMENTS
    ]
    stats: list[dict[str, Any]] = []
    if seeds >= 1:
        for name in WHALE_SCENARIOS:
            members = [rows[name]] + [
                rows[r.label] for r in runs[len(EXPERIMENTS) :] if r.mission == name
            ]
            stats.append(whale_statistics(name, members))

    demo = DemoResult(target, results, stats)
    demo.files += _write_figures(target, logs)
    demo.files += _write_reports(target, logs)
    if mcap:
        from auvplan.export.mcap import write_run_mcap

        for e in EXPERIMENTS:
            name = report_name(e.key).removesuffix(".html") + ".mcap"
            demo.files.append(write_run_mcap(logs[e.key], target / name, mission=e.scenario))
    demo.files.append(write_summary_json(results, target / "summary.json", stats))
    demo.files.append(write_summary_md(results, target / "summary.md", stats))
    return demo


def _run_all(
    runs: list[RunSpec], jobs: int, on_run: Callable[[str], None] | None
) -> tuple[dict[str, RunLog], dict[str, dict[str, Any]]]:
    """Every run through the campaign engine (in this process, or on a local Ray of `jobs`
    workers): the run logs and the campaign rows, by label. A run that raised ends the
    demo with its error."""
    from auvplan.campaign.engine import Engine, InlineEngine, RayEngine, execute

    engine: Engine = (
        InlineEngine() if jobs == 1 else RayEngine(workers=min(jobs, os.cpu_count() or 1))
    )
    logs: dict[str, RunLog] = {}
    rows: dict[str, dict[str, Any]] = {}
    by_key = {r.key: r.label for r in runs}
    # the runs go in the order given: the slow pipeline runs start first
    for result in execute(runs, engine, simulate=_simulate, store_log=False, keep_log=True):
        label = by_key[result.key]
        if result.failed or result.log is None:
            raise RuntimeError(
                f"demo run {label!r} failed: {result.row.get('error')}\n"
                f"{result.row.get('traceback') or ''}"
            )
        logs[label] = result.log
        rows[label] = result.row
        if on_run is not None:
            on_run(label)
    return logs, rows


def _write_figures(out: Path, logs: dict[str, RunLog]) -> list[Path]:
    from auvplan.report.figures import plot_energy, plot_run, plot_side_by_side

    files: list[Path] = []
    for name, keys, titles in FIGURES:
        path = out / name
        if len(keys) == 1:
            files.append(plot_run(logs[keys[0]], path, title=titles[0], top_view=True))
        else:
            files.append(
                plot_side_by_side([logs[k] for k in keys], path, list(titles), top_view=True)
            )
    for name, key in ENERGY_FIGURES:
        files.append(plot_energy(logs[key], out / name))
    return files


def _write_reports(out: Path, logs: dict[str, RunLog]) -> list[Path]:
    """One interactive HTML report per experiment, titled like its figure where it has a
    figure of its own."""
    from auvplan.report.html import write_html

    titles = {keys[0]: names[0] for _, keys, names in FIGURES if len(keys) == 1}
    return [
        write_html(logs[e.key], out / report_name(e.key), title=titles.get(e.key))
        for e in EXPERIMENTS
    ]
