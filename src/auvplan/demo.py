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

Every experiment is run twice: on the thesis's grid, and flown by the continuous vehicle
(``dynamics: continuous``: a 4-DOF model in metres; the adapter still plans on the grid).
The continuous runs' figures (in metres, :func:`auvplan.report.figures.plot_run` of the
metric scene and :func:`~auvplan.report.figures.plot_timeseries`) and HTML reports (with a
time slider) go into ``continuous/``; the summaries put the two modes side by side and give
the whale-over-seeds statistics of both (:data:`CONTINUOUS_DIR`, :func:`continuous_label`).

Beside the thesis's whale scenarios the demo runs their belief-tracker twins
(:data:`BELIEF_SCENARIOS`, `mission.tracker: belief`) over the same number of seeds and
writes both trackers side by side, level by level, into trackers.md and trackers.json
(:func:`tracker_statistics`, from the run logs).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvplan.errors import AuvplanError
from auvplan.sim.log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from auvplan.campaign.spec import RunSpec

__all__ = [
    "BELIEF_SCENARIOS",
    "CONTINUOUS_DIR",
    "EXPECTED",
    "EXPERIMENTS",
    "FIGURES",
    "WHALE_SCENARIOS",
    "DemoResult",
    "Expectation",
    "Experiment",
    "continuous_label",
    "count_runs",
    "report_name",
    "run_demo",
    "tracker_statistics",
    "tracker_table",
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
#: Each thesis whale scenario's twin tracked on a belief (`mission.tracker: belief`).
BELIEF_SCENARIOS: dict[str, str] = {name: f"{name}-belief" for name in WHALE_SCENARIOS}

DEFAULT_SEEDS = 20
#: The subfolder of the continuous runs' figures and reports.
CONTINUOUS_DIR = "continuous"


def continuous_label(label: str) -> str:
    """The label of a run's continuous twin: "pipeline-current [continuous]"."""
    return f"{label} [continuous]"


@dataclass
class DemoResult:
    """What `run_demo` produced."""

    out: Path
    results: list[Any]  # list[ScenarioResult]
    whale_stats: list[dict[str, Any]] = field(default_factory=list)
    tracker_stats: list[dict[str, Any]] = field(default_factory=list)
    files: list[Path] = field(default_factory=list)
    continuous: list[Any] = field(default_factory=list)  # list[ScenarioResult]
    continuous_whale_stats: list[dict[str, Any]] = field(default_factory=list)

    @property
    def all_matched(self) -> bool:
        return all(r.matched is not False for r in [*self.results, *self.continuous])

    @property
    def summary_md(self) -> Path:
        return self.out / "summary.md"


# ---------------------------------------------------------------------- running
def _run_one(scenario: str, replan: bool | None, seed: int | None) -> RunLog:
    """One demo run: the campaign's simulation of a bundled scenario."""
    from auvplan.campaign.runs import simulate_run
    from auvplan.campaign.spec import make_run

    return simulate_run(make_run(scenario, seed=seed, replan=replan))


def _run_one_continuous(scenario: str, replan: bool | None, seed: int | None) -> RunLog:
    """One demo run of a bundled scenario flown by the continuous vehicle."""
    from auvplan.mission.mission import load_mission
    from auvplan.sim.runner import run_mission

    return run_mission(load_mission(scenario), replan=replan, seed=seed, dynamics="continuous")


def _simulate(run: RunSpec) -> RunLog:
    """The campaign engine's hook: a demo run is `_run_one` of its scenario (or
    `_run_one_continuous`, for a continuous twin)."""
    if run.data.get("dynamics") == "continuous":
        return _run_one_continuous(run.mission, run.replan, run.seed)
    return _run_one(run.mission, run.replan, run.seed)


def _continuous_twin(run: RunSpec) -> RunSpec:
    """The same run flown by the continuous vehicle: the file's data with `dynamics:
    continuous`, its own key, its label marked (`continuous_label`)."""
    from dataclasses import replace

    from auvplan.campaign.spec import run_key

    data = {**run.data, "dynamics": "continuous"}
    return replace(
        run,
        data=data,
        key=run_key(data, run.seed, run.replan, run.repeat),
        label=continuous_label(run.label),
    )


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


def _belief_jobs(seeds: int) -> list[tuple[str, int]]:
    """(belief twin, seed) for the trackers' table: the thesis scenario's seeds, base ..
    base + seeds - 1 (the twin has no main run)."""
    jobs: list[tuple[str, int]] = []
    if seeds < 1:
        return jobs
    for name, twin in BELIEF_SCENARIOS.items():
        base = _scenario_seed(name)
        jobs += [(twin, base + i) for i in range(seeds)]
    return jobs


def count_runs(seeds: int, continuous: bool = True) -> int:
    """How many mission runs `run_demo(seeds=seeds, continuous=continuous)` makes (for a
    progress bar): with `continuous`, the experiments and the thesis whale seeds twice."""
    thesis = len(WHALE_SCENARIOS) * (seeds - 1) if seeds > 1 else 0
    twins = (len(EXPERIMENTS) + thesis) if continuous else 0
    return len(EXPERIMENTS) + thesis + twins + (len(BELIEF_SCENARIOS) * seeds if seeds >= 1 else 0)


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
    continuous: bool = True,
) -> DemoResult:
    """Run every experiment, write the figures and summaries into `out`.

    `continuous`: also fly every experiment (and the thesis whale scenarios' seeds) with
    the continuous vehicle; their figures and reports go into ``out/continuous/``.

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
    seed_runs = [
        make_run(name, seed, None, "demo", f"{name} seed {seed}")
        for name, seed in _seed_jobs(seeds)
    ]
    runs += seed_runs
    runs += [
        make_run(name, seed, None, "demo", f"{name} seed {seed}")
        for name, seed in _belief_jobs(seeds)
    ]
    twins = (
        [_continuous_twin(r) for r in runs[: len(EXPERIMENTS)] + seed_runs] if continuous else []
    )
    logs, rows = _run_all(runs + twins, jobs, on_run)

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
    trackers: list[dict[str, Any]] = []
    if seeds >= 1:
        for name, twin in BELIEF_SCENARIOS.items():
            thesis_logs = [logs[name]] + [
                logs[r.label] for r in runs[len(EXPERIMENTS) :] if r.mission == name
            ]
            twin_logs = [logs[r.label] for r in runs if r.mission == twin]
            trackers.append(tracker_statistics(name, [g.to_dict() for g in thesis_logs]))
            trackers.append(tracker_statistics(twin, [g.to_dict() for g in twin_logs]))

    demo = DemoResult(target, results, stats, trackers)
    if continuous:
        demo.continuous = _continuous_results(runs[: len(EXPERIMENTS)], logs)
        if seeds >= 1:
            for name in WHALE_SCENARIOS:
                members = [rows[continuous_label(name)]] + [
                    rows[continuous_label(r.label)] for r in seed_runs if r.mission == name
                ]
                demo.continuous_whale_stats.append(whale_statistics(name, members))
    for r, run in zip(results, runs, strict=False):
        r.step_s = run.step_seconds
    demo.files += _write_figures(target, logs)
    demo.files += _write_reports(target, logs)
    if continuous:
        demo.files += _write_continuous(target, demo.continuous)
    if mcap:
        from auvplan.export.mcap import write_run_mcap

        for e in EXPERIMENTS:
            name = report_name(e.key).removesuffix(".html") + ".mcap"
            demo.files.append(write_run_mcap(logs[e.key], target / name, mission=e.scenario))
    both = (demo.continuous, demo.continuous_whale_stats)
    demo.files.append(write_summary_json(results, target / "summary.json", stats, *both))
    demo.files.append(write_summary_md(results, target / "summary.md", stats, *both))
    if trackers:
        demo.files += _write_trackers(target, trackers)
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


# ---------------------------------------------------------------------- continuous runs
def _continuous_results(experiments: Sequence[RunSpec], logs: Mapping[str, RunLog]) -> list[Any]:
    """One ScenarioResult per experiment's continuous twin, with the same expectation;
    its figures and report in CONTINUOUS_DIR."""
    from auvplan.report.summary import ScenarioResult

    out = []
    for e, run in zip(EXPERIMENTS, experiments, strict=True):
        stem = f"{CONTINUOUS_DIR}/{report_name(e.key).removesuffix('.html')}"
        out.append(
            ScenarioResult(
                key=e.key,
                log=logs[continuous_label(e.key)],
                expected=EXPECTED[e.key].values if e.key in EXPECTED else {},
                thesis=EXPECTED[e.key].text if e.key in EXPECTED else "",
                figure=f"{stem}.png",
                html=f"{stem}.html",
                step_s=run.step_seconds,
                time_figure=f"{stem}-time.png",
            )
        )
    return out


def _write_continuous(out: Path, results: Sequence[Any]) -> list[Path]:
    """The continuous runs' figures in metres (the path with its plan view, and against
    time) and their HTML reports with the time slider, into out/CONTINUOUS_DIR."""
    from auvplan.mission.mission import load_mission
    from auvplan.report.figures import plot_run, plot_timeseries
    from auvplan.report.html import write_html
    from auvplan.report.scene import build_scene

    (out / CONTINUOUS_DIR).mkdir(exist_ok=True)
    files: list[Path] = []
    for r in results:
        exp = next(e for e in EXPERIMENTS if e.key == r.key)
        scene = build_scene(r.log, load_mission(exp.scenario).frame.cell_size_m)
        title = f"{r.key}, continuous"
        files.append(plot_run(r.log, out / r.figure, title=title, top_view=True, scene=scene))
        files.append(plot_timeseries(r.log, out / r.time_figure, title=title, scene=scene))
        files.append(write_html(r.log, out / r.html, title=title, scene=scene))
    return files


# ---------------------------------------------------------------------- the two trackers
def _percentile(values: list[float], q: float) -> float | None:
    import numpy as np

    return float(np.percentile(values, q)) if values else None


def tracker_statistics(scenario: str, logs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One whale scenario's figures over seeds, from run logs (`RunLog.to_dict()`, or a
    campaign store's logs), for comparing the trackers:

    * `lost_rate`: the share of runs whose track was lost (`track_lost_step` set: the thesis
      tracker after `track_timeout` unseen steps, the belief tracker when the belief's
      spread exceeded `spread_limit`), with its Wilson 95 % interval;
    * `mean_tracking_steps`: steps followed, the mean over all runs;
    * `collisions`: runs that hit the whale; `left_area`: runs with a followTarget step
      outside the mission area;
    * `energy_per_step_followed_wh`: the energy of all followTarget steps over their
      number, pooled over the runs;
    * `planning_ms_median`, `planning_ms_p95`: the belief tracker's planning time per step
      followed (`planning_s`), pooled; None for the thesis tracker, which looks its action
      up in a policy solved on a course change (those solves are the run's replans).
    """
    from auvplan.campaign.stats import wilson

    n = len(logs)
    lost = sum(1 for g in logs if g.get("track_lost_step") is not None)
    collisions = sum(1 for g in logs if "hit the whale" in str(g.get("reason") or ""))
    left = 0
    energy, follow_steps = 0.0, 0
    planning: list[float] = []
    for g in logs:
        lo, hi = (g.get("scene") or {}).get("area") or ((-(10**9),) * 3, (10**9,) * 3)
        steps = [r for r in g.get("step_records") or [] if r["primitive"].startswith("followT")]
        if any(not all(lo[i] <= r["cell"][i] <= hi[i] for i in range(3)) for r in steps):
            left += 1
        energy += sum(float(r["energy_wh"]) for r in steps)
        follow_steps += len(steps)
        planning += [float(t) * 1e3 for t in g.get("planning_s") or []]
    ci_lo, ci_hi = wilson(lost, n)
    median, p95 = _percentile(planning, 50), _percentile(planning, 95)
    return {
        "scenario": scenario,
        "tracker": str(logs[0].get("tracker") or "thesis") if logs else None,
        "runs": n,
        "lost_rate": round(lost / n, 4) if n else None,
        "lost_rate_ci95": None
        if ci_lo is None or ci_hi is None
        else [round(ci_lo, 4), round(ci_hi, 4)],
        "mean_tracking_steps": round(sum(g.get("tracking_steps") or 0 for g in logs) / n, 2)
        if n
        else None,
        "collisions": collisions,
        "left_area": left,
        "energy_per_step_followed_wh": round(energy / follow_steps, 4) if follow_steps else None,
        "planning_ms_median": None if median is None else round(median, 3),
        "planning_ms_p95": None if p95 is None else round(p95, 3),
    }


_TRACKER_COLUMNS = (
    ("scenario", "scenario"),
    ("tracker", "tracker"),
    ("runs", "runs"),
    ("lost_rate", "lost"),
    ("lost_rate_ci95", "lost, 95 % CI"),
    ("mean_tracking_steps", "steps followed (mean)"),
    ("collisions", "collisions"),
    ("left_area", "left the area"),
    ("energy_per_step_followed_wh", "Wh per step followed"),
    ("planning_ms_median", "planning ms, median"),
    ("planning_ms_p95", "planning ms, p95"),
)


def tracker_table(stats: Sequence[Mapping[str, Any]]) -> str:
    """A Markdown table of :func:`tracker_statistics` rows (rates in %)."""

    def cell(key: str, v: Any) -> str:
        if v is None:
            return "-"
        if key == "lost_rate":
            return f"{100 * v:.0f} %"
        if key == "lost_rate_ci95":
            return f"[{100 * v[0]:.0f}, {100 * v[1]:.0f}] %"
        return str(v)

    lines = [
        "| " + " | ".join(t for _, t in _TRACKER_COLUMNS) + " |",
        "|" + "---|" * len(_TRACKER_COLUMNS),
    ]
    lines += [
        "| " + " | ".join(cell(k, s.get(k)) for k, _ in _TRACKER_COLUMNS) + " |" for s in stats
    ]
    return "\n".join(lines)


def _write_trackers(out: Path, stats: Sequence[Mapping[str, Any]]) -> list[Path]:
    """trackers.json and trackers.md: the thesis and belief trackers, level by level."""
    from auvplan.report import atomic_write_text, json_text

    text = "\n".join(
        [
            "# The whale trackers side by side",
            "",
            "Each thesis whale scenario (tracker: thesis, the last sightings, lost after "
            "track_timeout unseen steps) and its belief twin (tracker: belief, a particle "
            "filter, lost when its spread exceeds spread_limit), over the same seeds.",
            "",
            tracker_table(stats),
            "",
        ]
    )
    md, js = out / "trackers.md", out / "trackers.json"
    atomic_write_text(md, text)
    atomic_write_text(js, json_text({"trackers": [dict(s) for s in stats]}, indent=2) + "\n")
    return [md, js]


def store_tracker_statistics(store: str | Path) -> list[dict[str, Any]]:
    """:func:`tracker_statistics` of each mission of a campaign store (the runs with a
    stored log; docs/campaigns/whale-belief.yaml), in the order the campaign specs list
    the missions."""
    import json

    from auvplan.campaign.store import open_store

    with open_store(store) as st:
        by_mission: dict[str, list[dict[str, Any]]] = {}
        for row in st.rows():
            if row.get("error") is None:
                log = st.log(row["key"])
                if log is not None:
                    by_mission.setdefault(row["mission"], []).append(log)
        order: list[str] = []
        for c in st.campaigns():
            spec = c.get("spec")
            missions = (json.loads(spec) if isinstance(spec, str) else spec or {}).get("missions")
            order += [m for m in missions or [] if m not in order]
    names = sorted(by_mission, key=lambda m: (order.index(m) if m in order else len(order), m))
    return [tracker_statistics(name, by_mission[name]) for name in names]


def main(argv: Sequence[str] | None = None) -> int:
    """`python -m auvplan.demo trackers STORE`: print the trackers' table of a campaign
    store (Markdown)."""
    import sys

    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 2 or args[0] != "trackers":
        print("usage: python -m auvplan.demo trackers STORE.sqlite", file=sys.stderr)
        return 2
    try:
        print(tracker_table(store_tracker_statistics(args[1])))
    except AuvplanError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
