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
    `html` the file of its interactive report (:mod:`auvplan.report.html`).
    """

    key: str
    log: RunLog
    expected: Mapping[str, Any] = field(default_factory=dict)
    thesis: str = ""
    figure: str | None = None
    html: str | None = None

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
        "mission_type": log.mission_type,
        "replanner": log.replanner,
        "seed": log.seed,
        "outcome": log.outcome,
        "reason": log.reason,
        "steps": log.steps,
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
    }


def summary_table(results: Sequence[ScenarioResult]) -> list[dict[str, Any]]:
    """One row (a flat dict) per run, in the order given."""
    return [summary_row(r) for r in results]


def _describe(expected: Mapping[str, Any]) -> str:
    return ", ".join(f"{k} = {v}" for k, v in expected.items())


def summary_document(
    results: Sequence[ScenarioResult], whale_stats: Sequence[Mapping[str, Any]] = ()
) -> dict[str, Any]:
    """The object written to summary.json."""
    from auvplan import __version__

    rows = summary_table(results)
    checked = [r["matched"] for r in rows if r["matched"] is not None]
    return {
        "auvplan_version": __version__,
        "all_matched": all(checked),
        "matched": sum(1 for m in checked if m),
        "checked": len(checked),
        "scenarios": rows,
        "whale_statistics": [dict(s) for s in whale_stats],
    }


def write_summary_json(
    results: Sequence[ScenarioResult],
    path: str | Path,
    whale_stats: Sequence[Mapping[str, Any]] = (),
) -> Path:
    """Write summary.json (atomically). Returns the path."""
    target = Path(path)
    doc = summary_document(results, whale_stats)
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


def summary_markdown(
    results: Sequence[ScenarioResult], whale_stats: Sequence[Mapping[str, Any]] = ()
) -> str:
    """The text of summary.md."""
    doc = summary_document(results, whale_stats)
    rows = doc["scenarios"]
    lines = [
        "# auvplan demo: the thesis experiments",
        "",
        f"auvplan {doc['auvplan_version']}. {doc['matched']} of {doc['checked']} runs match "
        "the outcome the thesis (chapter 5) leads one to expect.",
        "",
        "Replans count the mission adapter's calls after the initial one (the initial plan, "
        "or a whale's first follow policy); planning times cover every adapter call.",
        "",
        _md_table(rows, _MD_COLUMNS),
        "",
    ]
    figures = [(r["scenario"], r["figure"]) for r in rows if r.get("figure")]
    if figures:
        lines += ["## Figures", ""]
        lines += [f"- {key}: [{fig}]({fig})" for key, fig in figures]
        lines.append("")
    reports = [(r["scenario"], r["html"]) for r in rows if r.get("html")]
    if reports:
        lines += [
            "## Interactive reports",
            "",
            "One self-contained HTML page per run (open it in a browser, no network needed): "
            "a rotatable 3D view, the timeline of events and replans, the battery, the tables.",
            "",
        ]
        lines += [f"- {key}: [{page}]({page})" for key, page in reports]
        lines.append("")
    if whale_stats:
        stats = [
            {k: (_pct(v) if k.endswith("_rate") else v) for k, v in s.items()}
            for s in doc["whale_statistics"]
        ]
        seeds = doc["whale_statistics"][0].get("seeds") or []
        lines += [
            "## Whale tracking over seeds",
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
    return "\n".join(lines)


def write_summary_md(
    results: Sequence[ScenarioResult],
    path: str | Path,
    whale_stats: Sequence[Mapping[str, Any]] = (),
) -> Path:
    """Write summary.md (atomically): a Markdown table with one row per run."""
    target = Path(path)
    atomic_write_text(target, summary_markdown(results, whale_stats))
    return target
