"""Summary tables of mission runs: one row per run, as JSON and as a Markdown table.

A row holds what a reader compares with the thesis: outcome and reason, steps, energy used,
the number of replans and the time the mission adapter took, for whale runs when the whale
was first perceived, how long it was followed and whether the vehicle returned to the
start, and the thesis's expected outcome with whether the run matched it.

Only the :class:`~auvplan.sim.log.RunLog` is read. The expectations themselves live in
:mod:`auvplan.demo` (``EXPECTED``); here an expectation is a plain mapping from a key of
``RunLog.to_dict()`` to the value it must have.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from auvplan.report import atomic_write_text, json_text
from auvplan.report.figures import count_replans
from auvplan.sim.log import RunLog

__all__ = [
    "ScenarioResult",
    "matches",
    "modes_table",
    "summary_document",
    "summary_table",
    "write_summary_json",
    "write_summary_md",
]


@dataclass
class ScenarioResult:
    """One run of an experiment, with what the thesis expects of it.

    `key` names the experiment ("pipeline-current", "pipeline-current --no-replan");
    `expected` maps keys of ``log.to_dict()`` to required values (empty: no expectation);
    `thesis` says the expected behaviour in words; `figure` is the file it is drawn in;
    `html` the file of its interactive report (:mod:`auvplan.report.html`); `step_s` the
    mission's step length (s), for a grid run's simulated time (steps · step_s; a
    continuous log has its own `duration_s`); `time_figure` a continuous run's figure
    against time.
    """

    key: str
    log: RunLog
    expected: Mapping[str, Any] = field(default_factory=dict)
    thesis: str = ""
    figure: str | None = None
    html: str | None = None
    step_s: float | None = None
    time_figure: str | None = None

    @property
    def duration_s(self) -> float | None:
        """The simulated time of the run (s): a continuous log's, a grid run's steps ·
        step_s; None for a grid run whose step length is not known."""
        if self.log.dynamics == "continuous":
            return round(self.log.duration_s, 3)
        return None if self.step_s is None else round(self.log.steps * self.step_s, 3)

    @property
    def matched(self) -> bool | None:
        """True or False against the expectation; None when there is none."""
        return matches(self.log, self.expected) if self.expected else None


def matches(log: RunLog, expected: Mapping[str, Any]) -> bool:
    """Whether every expected key of ``log.to_dict()`` has the expected value."""
    data = log.to_dict()
    return all(k in data and data[k] == v for k, v in expected.items())


def _ms(seconds: float) -> float:
    return round(1000.0 * seconds, 3)


def summary_row(result: ScenarioResult) -> dict[str, Any]:
    """The summary of one run as a flat dict of plain values."""
    log = result.log
    times = [r.seconds for r in log.adapter_calls]
    whale = log.whale or {}
    pipeline = log.pipeline or {}
    return {
        "scenario": result.key,
        "dynamics": log.dynamics,
        "mission_type": log.mission_type,
        "replanner": log.replanner,
        "seed": log.seed,
        "outcome": log.outcome,
        "reason": log.reason,
        "steps": log.steps,
        "duration_s": result.duration_s,
        "energy_used_wh": round(log.energy_used_wh, 3),
        "replans": count_replans(log),
        "adapter_calls": len(log.adapter_calls),
        "planning_ms_total": _ms(sum(times)),
        "planning_ms_max": _ms(max(times)) if times else 0.0,
        "inspected_fraction": pipeline.get("inspected_fraction"),
        "first_perceived_step": whale.get("first_perceived_step"),
        "tracking_steps": whale.get("tracking_steps"),
        "returned_to_start": whale.get("returned_to_start"),
        "expected": result.thesis or _describe(result.expected),
        "expected_values": dict(result.expected),
        "matched": result.matched,
        "figure": result.figure,
        "html": result.html,
        **({"time_figure": result.time_figure} if result.time_figure else {}),
    }


def summary_table(results: Sequence[ScenarioResult]) -> list[dict[str, Any]]:
    """One row (a flat dict) per run, in the order given."""
    return [summary_row(r) for r in results]


def _describe(expected: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {v}" for k, v in expected.items())


#: What the side-by-side table compares of the two modes, per scenario.
MODE_FIELDS = ("outcome", "matched", "energy_used_wh", "duration_s", "replans", "planning_ms_total")


def modes_table(
    grid: Sequence[Mapping[str, Any]], continuous: Sequence[Mapping[str, Any]]
) -> list[dict[str, Any]]:
    """The grid and the continuous summary rows of each scenario side by side: one object
    per scenario (in the grid's order), {scenario, grid: {...}, continuous: {...}} with the
    MODE_FIELDS of each (continuous None where the scenario has no continuous run)."""
    by_key = {r["scenario"]: r for r in continuous}
    return [
        {
            "scenario": g["scenario"],
            "grid": {k: g.get(k) for k in MODE_FIELDS},
            "continuous": None
            if g["scenario"] not in by_key
            else {k: by_key[g["scenario"]].get(k) for k in MODE_FIELDS},
        }
        for g in grid
    ]


def _checked(rows: Sequence[Mapping[str, Any]]) -> list[bool]:
    return [r["matched"] for r in rows if r["matched"] is not None]


def summary_document(
    results: Sequence[ScenarioResult],
    whale_stats: Sequence[Mapping[str, Any]] = (),
    continuous: Sequence[ScenarioResult] = (),
    continuous_whale_stats: Sequence[Mapping[str, Any]] = (),
) -> dict[str, Any]:
    """The object written to summary.json: the grid runs (`scenarios`, `whale_statistics`)
    and, when given, the continuous runs of the same experiments (`continuous`) with both
    modes side by side (`modes`); `all_matched`, `matched` and `checked` cover both."""
    from auvplan import __version__

    rows = summary_table(results)
    checked = _checked(rows)
    doc: dict[str, Any] = {
        "auvplan_version": __version__,
        "all_matched": all(checked),
        "matched": sum(1 for m in checked if m),
        "checked": len(checked),
        "scenarios": rows,
        "whale_statistics": [dict(s) for s in whale_stats],
    }
    if continuous:
        crows = summary_table(continuous)
        cchecked = _checked(crows)
        doc["continuous"] = {
            "all_matched": all(cchecked),
            "matched": sum(1 for m in cchecked if m),
            "checked": len(cchecked),
            "scenarios": crows,
            "whale_statistics": [dict(s) for s in continuous_whale_stats],
        }
        doc["modes"] = modes_table(rows, crows)
        both = checked + cchecked
        doc.update(all_matched=all(both), matched=sum(1 for m in both if m), checked=len(both))
    return doc


def write_summary_json(
    results: Sequence[ScenarioResult],
    path: str | Path,
    whale_stats: Sequence[Mapping[str, Any]] = (),
    continuous: Sequence[ScenarioResult] = (),
    continuous_whale_stats: Sequence[Mapping[str, Any]] = (),
) -> Path:
    """Write summary.json (atomically). Returns the path."""
    target = Path(path)
    doc = summary_document(results, whale_stats, continuous, continuous_whale_stats)
    atomic_write_text(target, json_text(doc, indent=2) + "\n")
    return target


# ---------------------------------------------------------------------- markdown
def _cell(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return f"{value:.1f}" if abs(value) >= 10 else f"{value:.2f}"
    text = str(value).replace("|", "\\|").replace("\n", " ")
    return text


_MD_COLUMNS: list[tuple[str, str]] = [
    ("scenario", "Scenario"),
    ("replanner", "Replanner"),
    ("outcome", "Outcome"),
    ("expected", "Thesis expects"),
    ("matched", "Match"),
    ("steps", "Steps"),
    ("energy_used_wh", "Energy (Wh)"),
    ("replans", "Replans"),
    ("planning_ms_total", "Planning total (ms)"),
    ("planning_ms_max", "Planning max (ms)"),
    ("first_perceived_step", "Whale first seen (step)"),
    ("tracking_steps", "Tracked (steps)"),
    ("returned_to_start", "Returned to start"),
    ("reason", "Reason"),
]

_STATS_COLUMNS: list[tuple[str, str]] = [
    ("scenario", "Scenario"),
    ("runs", "Runs"),
    ("completed_rate", "Completed"),
    ("perceived_rate", "Whale perceived"),
    ("returned_to_start_rate", "Returned to start"),
    ("mean_first_perceived_step", "Mean first seen (step)"),
    ("mean_tracking_steps", "Mean tracked (steps)"),
]


def _md_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[tuple[str, str]]) -> str:
    head = "| " + " | ".join(title for _, title in columns) + " |"
    rule = "|" + "|".join("---" for _ in columns) + "|"
    body = ["| " + " | ".join(_cell(row.get(k)) for k, _ in columns) + " |" for row in rows]
    return "\n".join([head, rule, *body])


def _pct(value: Any) -> Any:
    return f"{100.0 * value:.0f} %" if isinstance(value, float) else value


_MODE_TITLES = {
    "outcome": "Outcome",
    "matched": "Match",
    "energy_used_wh": "Energy (Wh)",
    "duration_s": "Duration (s)",
    "replans": "Replans",
    "planning_ms_total": "Planning (ms)",
}


def _modes_md(modes: Sequence[Mapping[str, Any]]) -> str:
    """The side-by-side table: per field, the grid's value, then the continuous run's."""
    columns = [("scenario", "Scenario")]
    flat: list[dict[str, Any]] = []
    for k in MODE_FIELDS:
        columns += [(f"grid {k}", f"{_MODE_TITLES[k]}, grid"), (f"cont {k}", "continuous")]
    for m in modes:
        row: dict[str, Any] = {"scenario": m["scenario"]}
        for k in MODE_FIELDS:
            row[f"grid {k}"] = (m.get("grid") or {}).get(k)
            row[f"cont {k}"] = (m.get("continuous") or {}).get(k)
        flat.append(row)
    return _md_table(flat, columns)


def _whale_md(stats_doc: Sequence[Mapping[str, Any]], heading: str) -> list[str]:
    stats = [{k: (_pct(v) if k.endswith("_rate") else v) for k, v in s.items()} for s in stats_doc]
    seeds = stats_doc[0].get("seeds") or []
    return [
        heading,
        "",
        "Each whale scenario run once per seed"
        + (f" ({len(seeds)} seeds each)." if seeds else "."),
        "",
        "Thesis 5.3: 100 % and 75 % behave alike; at 50 % the whale is seen a few steps "
        "late; at 25 % the vehicle starts tracking, loses the whale and returns to the "
        "start.",
        "",
        _md_table(stats, _STATS_COLUMNS),
        "",
    ]


def summary_markdown(
    results: Sequence[ScenarioResult],
    whale_stats: Sequence[Mapping[str, Any]] = (),
    continuous: Sequence[ScenarioResult] = (),
    continuous_whale_stats: Sequence[Mapping[str, Any]] = (),
) -> str:
    """The text of summary.md."""
    doc = summary_document(results, whale_stats, continuous, continuous_whale_stats)
    rows = doc["scenarios"]
    modes = " (each experiment in both modes, grid and continuous)" if continuous else ""
    lines = [
        "# auvplan demo: the thesis experiments",
        "",
        f"auvplan {doc['auvplan_version']}. {doc['matched']} of {doc['checked']} runs{modes} "
        "match the outcome the thesis (chapter 5) leads one to expect.",
        "",
        "Replans count the mission adapter's calls after the initial one (the initial plan, "
        "or a whale's first follow policy); planning times cover every adapter call.",
        "",
    ]
    if continuous:
        lines += [
            "## Grid and continuous side by side",
            "",
            "The same experiments on the thesis's grid (one cell a step) and flown by the "
            "continuous vehicle (a 4-DOF model in metres, its controllers at 10 Hz; the "
            "adapter still plans on the grid, its map). Duration: the simulated time.",
            "",
            _modes_md(doc["modes"]),
            "",
            "## Grid runs",
            "",
        ]
    lines += [_md_table(rows, _MD_COLUMNS), ""]
    lines += _links("## Figures", [(r["scenario"], r.get("figure")) for r in rows])
    lines += _links(
        "## Interactive reports",
        [(r["scenario"], r.get("html")) for r in rows],
        "One self-contained HTML page per run (open it in a browser, no network needed): "
        "a rotatable 3D view, the timeline of events and replans, the battery, the tables.",
    )
    if whale_stats:
        title = "## Whale tracking over seeds" + (", grid" if continuous else "")
        lines += _whale_md(doc["whale_statistics"], title)
    if continuous:
        crows = doc["continuous"]["scenarios"]
        lines += ["## Continuous runs", "", _md_table(crows, _MD_COLUMNS), ""]
        figures = [
            (r["scenario"], f) for r in crows for f in (r.get("figure"), r.get("time_figure"))
        ]
        lines += _links("### Continuous figures (in metres)", figures)
        lines += _links(
            "### Continuous interactive reports (with a time slider)",
            [(r["scenario"], r.get("html")) for r in crows],
        )
        if continuous_whale_stats:
            cstats = doc["continuous"]["whale_statistics"]
            lines += _whale_md(cstats, "## Whale tracking over seeds, continuous")
    return "\n".join(lines)


def _links(title: str, files: Sequence[tuple[str, str | None]], intro: str = "") -> list[str]:
    """A Markdown section `title` (after an `intro` paragraph, if any) listing each
    (scenario, file) pair whose file exists as "- scenario: [file](file)"; nothing when
    none does."""
    present = [(key, f) for key, f in files if f]
    if not present:
        return []
    head = [title, "", intro, ""] if intro else [title, ""]
    return [*head, *(f"- {key}: [{f}]({f})" for key, f in present), ""]


def write_summary_md(
    results: Sequence[ScenarioResult],
    path: str | Path,
    whale_stats: Sequence[Mapping[str, Any]] = (),
    continuous: Sequence[ScenarioResult] = (),
    continuous_whale_stats: Sequence[Mapping[str, Any]] = (),
) -> Path:
    """Write summary.md (atomically): a Markdown table with one row per run; with
    `continuous`, the two modes side by side first."""
    target = Path(path)
    text = summary_markdown(results, whale_stats, continuous, continuous_whale_stats)
    atomic_write_text(target, text)
    return target
