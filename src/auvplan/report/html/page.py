"""The report's page: one offline HTML document assembled from its pieces.

:func:`render_html` puts together the heading (scenario, outcome badge, why), the key
figures, the 3D view (:mod:`~auvplan.report.html.scene3d`) with its legend, the timeline
(:mod:`~auvplan.report.html.timeline`), the summary table (the fields of
:func:`auvplan.report.summary.summary_row`) beside the plans, the replans and the events.
plotly.js and the style sheet (``style.css``, package data) are inlined: the page fetches
nothing.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from importlib import resources
from typing import TYPE_CHECKING, Any

from auvplan.report.figures import count_replans, run_heading
from auvplan.report.html.common import (
    AREA,
    BELIEF,
    CURRENT,
    EMERGENCY,
    END,
    FAULT,
    OBSTACLE,
    PIPELINE,
    PLOT_CONFIG,
    REPLAN,
    START,
    VEHICLE,
    WHALE,
    esc,
    numbered_calls,
)
from auvplan.report.html.scene3d import scene_figure
from auvplan.report.html.timeline import timeline_figure
from auvplan.report.scene import Scene, build_scene
from auvplan.report.summary import ScenarioResult, summary_row
from auvplan.sim.log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from plotly.graph_objects import Figure

__all__ = ["render_html", "style_sheet"]


@functools.cache
def style_sheet() -> str:
    """The page's CSS (style.css, package data of auvplan.report.html)."""
    return resources.files("auvplan.report.html").joinpath("style.css").read_text("utf-8")


def render_html(log: RunLog, title: str | None = None, scene: Scene | None = None) -> str:
    """The text of the report page of `log` (see :func:`auvplan.report.html.write_html`).
    `scene`: the scene description to draw (default: ``build_scene(log)``)."""
    from plotly.offline import get_plotlyjs

    scene = build_scene(log) if scene is None else scene
    head, stats = run_heading(log, title)
    figures = [
        ("scene3d", scene_figure(log, scene), "scene-plot"),
        ("timeline", timeline_figure(log, scene), "timeline-plot"),
    ]
    plots = {name: _plot_div(div, fig) for name, fig, div in figures}
    from auvplan.report.html.playback import playable, player_html, player_script

    play = playable(scene)
    player = player_html(scene) if play else ""
    body = "\n".join(
        [
            _header(log, head, stats),
            _tiles(log),
            _section(
                "scene",
                "The mission in 3D",
                (
                    '<p class="note">Move the slider (or press play, or click the timeline) '
                    "to see the vehicle's pose, the camera's field of view and the sea "
                    "currents at that time; the timeline's black line follows.</p>"
                    if play
                    else ""
                )
                + '<div class="scene-grid">'
                f'<div class="card plot-card">{player}{plots["scene3d"]}</div>'
                f'<aside class="card legend-card">{_legend(log, scene)}</aside>'
                "</div>",
            ),
            _section(
                "timeline",
                "Timeline",
                '<p class="note">One column per step. Top: the primitive being executed, the '
                "mission adapter's calls (replans), faults and perceptions; below: the battery"
                + (" and the distance to the whale" if scene.whale is not None else "")
                + ". Orange dotted lines mark the replans. Drag to zoom into a stretch of "
                "steps, double-click to zoom out.</p>"
                f'<div class="card plot-card">{plots["timeline"]}</div>',
            ),
            _section(
                "summary",
                "Summary",
                '<div class="two-col">'
                f'<div class="card">{_summary_table(log, title)}</div>'
                f'<div class="card">{_plans(log)}</div>'
                "</div>",
            ),
            _section("replans", "Replans", f'<div class="card">{_replans_table(log)}</div>'),
            _section("events", "Events", f'<div class="card">{_events_table(log)}</div>'),
            _footer(),
            player_script(scene) if play else "",
        ]
    )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<meta name="generator" content="auvplan">\n'
        f"<title>{esc(head)} | auvplan run report</title>\n"
        f"<style>\n{style_sheet()}</style>\n"
        f'<script type="text/javascript">{get_plotlyjs()}</script>\n'
        "</head>\n<body>\n<main>\n"
        f"{body}\n"
        "</main>\n</body>\n</html>\n"
    )


def _plot_div(div_id: str, fig: Figure) -> str:
    """A div and the script that draws `fig` into it (JSON made safe inside <script>)."""
    import plotly.io as pio

    spec = pio.to_json(fig, validate=False, pretty=False)
    # "</" would end the script element early; "<!--" could open an HTML comment
    spec = spec.replace("</", "<\\/").replace("<!--", "<\\!--")
    config = json.dumps(PLOT_CONFIG)
    return (
        f'<div id="{div_id}" class="plot"></div>\n'
        "<script>(function () {\n"
        f"  var fig = {spec};\n"
        f'  Plotly.newPlot("{div_id}", fig.data, fig.layout, {config});\n'
        "})();</script>"
    )


def _section(anchor: str, heading: str, content: str) -> str:
    return f'<section id="{anchor}">\n<h2>{esc(heading)}</h2>\n{content}\n</section>'


_OUTCOME_CLASS = {"completed": "ok", "aborted": "warn", "failed": "bad"}


def _header(log: RunLog, head: str, stats: str) -> str:
    outcome = _OUTCOME_CLASS.get(log.outcome, "warn")
    replanner = "on" if log.replanner else "off"
    mission = log.mission_type.replace("_", " ")
    nav = " ".join(
        f'<a href="#{a}">{t}</a>'
        for a, t in (
            ("scene", "3D view"),
            ("timeline", "timeline"),
            ("summary", "summary"),
            ("replans", "replans"),
            ("events", "events"),
        )
    )
    return (
        "<header>\n"
        f"<h1>{esc(head)} "
        f'<span class="badge {outcome}" id="outcome">{esc(log.outcome)}</span></h1>\n'
        f'<p class="sub">{esc(mission)} mission, scenario <code>{esc(log.scenario)}</code>, '
        f"seed {log.seed}, replanner {replanner}. {esc(stats)}</p>\n"
        f'<p class="reason"><b>Why:</b> {esc(log.reason or "(no reason recorded)")}</p>\n'
        f"<nav>{nav}</nav>\n"
        "</header>"
    )


def _tiles(log: RunLog) -> str:
    row = summary_row(ScenarioResult(log.scenario, log))
    tiles: list[tuple[str, str, str, str]] = [
        ("steps", "steps", str(log.steps), f"seed {log.seed}"),
        (
            "energy",
            "energy used",
            f"{log.energy_used_wh:.1f} Wh",
            f"of {log.battery_start_wh:.0f} Wh" if log.battery_start_wh else "",
        ),
        ("replans", "replans", str(count_replans(log)), f"{len(log.adapter_calls)} adapter calls"),
        (
            "planning",
            "planning time",
            f"{row['planning_ms_total']:.0f} ms",
            f"longest call {row['planning_ms_max']:.0f} ms",
        ),
    ]
    if log.pipeline and log.pipeline.get("inspected_fraction") is not None:
        used = ", ".join(log.pipeline.get("inspected_with") or []) or "nothing"
        tiles.append(
            (
                "inspected",
                "pipeline inspected",
                f"{100.0 * log.pipeline['inspected_fraction']:.0f} %",
                f"with {used.replace('_', ' ')}",
            )
        )
    if log.whale is not None:
        w = log.whale
        first = w.get("first_perceived_step")
        tiles.append(
            (
                "tracked",
                "whale followed",
                f"{w.get('tracking_steps') or 0} steps",
                f"first seen at step {first}" if first is not None else "never seen",
            )
        )
    parts = []
    for key, label, value, note in tiles:
        parts.append(
            f'<div class="tile" data-key="{key}"><div class="label">{esc(label)}</div>'
            f'<div class="value">{esc(value)}</div>'
            f'<div class="note">{esc(note)}</div></div>'
        )
    return '<div class="tiles">' + "".join(parts) + "</div>"


def _legend_items(log: RunLog, scene: Scene) -> list[tuple[str, str, str]]:
    """(swatch CSS class, swatch colour, text) of what the 3D view shows."""
    items: list[tuple[str, str, str]] = [
        ("line", VEHICLE, "vehicle path; hover a point for step, primitive, action, battery"),
        ("dot", START, "start"),
        ("diamond", END, "end"),
    ]
    if scene.pipeline:
        items.append(("band", PIPELINE, "pipeline"))
    if scene.currents:
        items.append(
            ("box", CURRENT, "sea current: translucent box, the arrow points along the flow")
        )
    if scene.pushed:
        items.append(("diamond-open", CURRENT, "a step on which a current pushed the vehicle"))
    if scene.blocked:
        items.append(("box-solid", OBSTACLE, "obstacle cells"))
    if scene.whale is not None:
        items.append(("ring", WHALE, "whale path; filled where the camera perceived it"))
    if scene.belief:
        items.append(("dot", BELIEF, "whale belief: sampled particles, and its mean (dotted)"))
    if scene.area is not None:
        items.append(("line", AREA, "the whale's mission area (a box)"))
    if scene.replans:
        items.append(("dot", REPLAN, "replan, numbered as in the tables (red: no plan found)"))
    if scene.events:
        items.append(("cross", FAULT, "fault or scripted event"))
    if scene.emergency is not None:
        items.append(("diamond", EMERGENCY, "emergency surface"))
    from auvplan.report.html.playback import CAMERA, playable

    if playable(scene):
        items.append(("dot", VEHICLE, "vehicle at the slider's time t, a line along its yaw"))
        if scene.camera is not None:
            items.append(("band", CAMERA, "the camera's field of view at t (while it works)"))
        if scene.whale is not None:
            items.append(("dot", WHALE, "the whale at t"))
    return items


def _legend(log: RunLog, scene: Scene) -> str:
    rows = "".join(
        f'<li><span class="sw {cls}" style="--c: {colour}"></span>{esc(text)}</li>'
        for cls, colour, text in _legend_items(log, scene)
    )
    return (
        "<h3>Legend</h3>\n"
        f'<ul class="legend">{rows}</ul>\n'
        "<h3>How to look</h3>\n"
        '<ul class="hints">'
        "<li>Drag to rotate, scroll to zoom, right-drag to pan.</li>"
        "<li>Hover any point for its details.</li>"
        "<li>Click an entry of the legend under the plot to hide it; double-click it to "
        "show it alone.</li>"
        "<li>Depth grows downwards: the surface (z = 0) is at the top.</li>"
        "<li>The camera icon in the plot's toolbar saves a PNG.</li>"
        "</ul>"
    )


def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = f"{value:.1f}" if abs(value) >= 10 else f"{value:.3g}"
    else:
        text = str(value)
    return f"{text} {unit}".strip()


def _summary_table(log: RunLog, title: str | None) -> str:
    row = summary_row(ScenarioResult(title or log.scenario, log))
    algorithms = ", ".join(dict.fromkeys(r.algorithm for r in log.adapter_calls)) or None
    left = log.step_records[-1].battery_wh if log.step_records else log.battery_start_wh
    fields: list[tuple[str, str, str]] = [
        ("scenario", "Scenario", _fmt(log.scenario)),
        ("mission_type", "Mission", _fmt(log.mission_type.replace("_", " "))),
        ("seed", "Seed", _fmt(log.seed)),
        ("replanner", "Replanner", "on" if log.replanner else "off"),
        ("outcome", "Outcome", _fmt(row["outcome"])),
        ("reason", "Reason", _fmt(row["reason"] or None)),
        ("steps", "Steps", _fmt(row["steps"])),
        ("energy_used_wh", "Energy used", f"{row['energy_used_wh']:.3f} Wh"),
        ("battery", "Battery", f"{log.battery_start_wh:.1f} Wh at the start, {left:.1f} Wh left"),
        ("replans", "Replans", _fmt(row["replans"])),
        ("adapter_calls", "Adapter calls", f"{row['adapter_calls']} (the initial one included)"),
        ("planning_ms_total", "Planning time, total", f"{row['planning_ms_total']:.1f} ms"),
        ("planning_ms_max", "Planning time, longest call", f"{row['planning_ms_max']:.1f} ms"),
        ("algorithm", "Algorithm", _fmt(algorithms)),
    ]
    if log.pipeline is not None:
        p = log.pipeline
        frac = p.get("inspected_fraction")
        fields += [
            (
                "inspected_fraction",
                "Pipeline inspected",
                "–" if frac is None else f"{100.0 * frac:.1f} %",
            ),
            ("inspected_with", "Inspected with", ", ".join(p.get("inspected_with") or []) or "–"),
            ("reached_end", "Reached the pipeline's end", _fmt(p.get("reached_end"))),
        ]
    if log.whale is not None:
        w = log.whale
        fields += [
            (
                "first_perceived_step",
                "Whale first perceived (step)",
                _fmt(w.get("first_perceived_step")),
            ),
            ("tracking_steps", "Whale followed (steps)", _fmt(w.get("tracking_steps"))),
            ("track_lost_step", "Track lost (step)", _fmt(w.get("track_lost_step"))),
            ("returned_to_start", "Returned to the start", _fmt(w.get("returned_to_start"))),
            (
                "mean_follow_distance",
                "Mean distance while following",
                _fmt(w.get("mean_follow_distance"), "cells"),
            ),
        ]
    body = "".join(
        f'<tr data-key="{key}"><th scope="row">{esc(label)}</th><td>{esc(value)}</td></tr>'
        for key, label, value in fields
    )
    return f'<table class="kv" id="summary-table"><tbody>{body}</tbody></table>'


def _plans(log: RunLog) -> str:
    def items(plan: Sequence[str]) -> str:
        if not plan:
            return '<p class="note">(none)</p>'
        return "<ol>" + "".join(f"<li><code>{esc(p)}</code></li>" for p in plan) + "</ol>"

    out = f"<h3>Initial plan</h3>\n{items(log.plan)}"
    if log.final_plan and log.final_plan != log.plan:
        out += f"\n<h3>Last plan</h3>\n{items(log.final_plan)}"
    return out


def _replans_table(log: RunLog) -> str:
    calls = numbered_calls(log)
    if not calls:
        return '<p class="note">The mission adapter was never called.</p>'
    head = (
        "<thead><tr><th>#</th><th>step</th><th>cause</th><th>time (ms)</th>"
        "<th>states</th><th>algorithm</th><th>iterations</th><th>plan</th></tr></thead>"
    )
    rows = []
    for n, r in calls:
        plural = "s" if r.plan_length != 1 else ""
        plan = (
            f'<span class="ok-text">{r.plan_length} primitive{plural}</span>'
            if r.feasible
            else '<span class="bad-text">none found</span>'
        )
        cls = ' class="initial"' if n == "initial" else ""
        rows.append(
            f"<tr{cls}><td>{'–' if n == 'initial' else n}</td><td>{r.step}</td>"
            f"<td>{esc(r.cause)}</td><td class=num>{1000.0 * r.seconds:.1f}</td>"
            f"<td class=num>{r.n_states:,}</td><td>{esc(r.algorithm)}</td>"
            f"<td class=num>{r.iterations}</td><td class=nowrap>{plan}</td></tr>"
        )
    note = (
        '<p class="note">The first adapter call (the initial plan, or a whale\'s first '
        "follow policy) is not a replan; replans are numbered as in the 3D view and the "
        "timeline.</p>"
    )
    return (
        f'{note}<table class="grid" id="replans-table">{head}<tbody>{"".join(rows)}</tbody></table>'
    )


def _events_table(log: RunLog) -> str:
    if not log.events:
        return '<p class="note">No faults, scripted events or perceptions were recorded.</p>'
    head = "<thead><tr><th>step</th><th>kind</th><th>detail</th></tr></thead>"
    rows = "".join(
        f'<tr class="{"perception" if e.kind == "perception" else "fault"}">'
        f"<td>{e.step}</td><td>{esc(e.kind.replace('_', ' '))}</td><td>{esc(e.detail)}</td></tr>"
        for e in log.events
    )
    return f'<table class="grid" id="events-table">{head}<tbody>{rows}</tbody></table>'


def _footer() -> str:
    from auvplan import __version__

    return (
        f"<footer>Written by auvplan {esc(__version__)}. This page is self-contained: it "
        "needs no network connection. The same run as data: <code>auvplan run ... --json</code>."
        "</footer>"
    )
