"""An interactive report of one mission run: one self-contained HTML page.

`write_html` writes a page that a browser opens offline: plotly.js is inlined in the page,
and no script, style sheet, font or image is fetched from anywhere. It shows

* the key figures of the run (outcome, steps, energy, replans, planning time; the share of
  the pipeline inspected, or how long the whale was followed);
* a rotatable 3D view of the mission: the vehicle's path (hover: step, primitive, action,
  heading, battery), the pipeline, sea currents (translucent boxes with an arrow along the
  flow), obstacles, the whale's path, the mission area, replan points (numbered), faults
  and the emergency surface point; depth grows downwards (z = 0, the surface, on top);
* a timeline over the steps: the primitive being executed, the mission adapter's calls
  (hover: cause, time, states, algorithm), faults and perceptions, steps pushed by a
  current, the battery and, for whale missions, the distance to the whale;
* the summary table (the fields of :func:`auvplan.report.summary.summary_row`), the list
  of replans, the events and the plans.

Only the :class:`~auvplan.sim.log.RunLog` is read. plotly is imported inside the functions,
so importing this module stays light. The file is written atomically.
"""

from __future__ import annotations

import html
import json
import textwrap
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvplan.report import atomic_write_text
from auvplan.report.figures import count_replans, run_heading
from auvplan.report.summary import ScenarioResult, summary_row
from auvplan.sim.log import Cell, RunLog

if TYPE_CHECKING:  # pragma: no cover
    from plotly.graph_objects import Figure

__all__ = ["render_html", "write_html"]

VEHICLE = "#d62728"
START = "#ffc107"
END = "#8b0000"
PIPELINE = "#1f77b4"
CURRENT = "#2ca02c"
BELIEF = "#8e44ad"
WHALE = "#138d75"
REPLAN = "#ff8c00"
INFEASIBLE = "#c0392b"
OBSTACLE = "#6e6e6e"
EMERGENCY = "#d100d1"
FAULT = "#222222"
AREA = "#8a8f99"
PERCEPTION = "#7b5ea7"

#: Primitive bars of the timeline, by primitive name (cycled).
PRIMITIVE_COLOURS = (
    "#8dd3c7",
    "#bebada",
    "#fdb462",
    "#80b1d3",
    "#b3de69",
    "#fccde5",
    "#ffffb3",
    "#bc80bd",
    "#ccebc5",
    "#d9d9d9",
)

PLOT_CONFIG: dict[str, Any] = {
    "displaylogo": False,
    "responsive": True,
    "scrollZoom": True,
    "toImageButtonOptions": {"format": "png", "scale": 2},
}

FONT = (
    "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, "
    "'Noto Sans', 'Liberation Sans', sans-serif"
)

Hover = list[str]


# ---------------------------------------------------------------------- public API
def write_html(log: RunLog, path: str | Path, title: str | None = None) -> Path:
    """Write the interactive report of `log` to `path` (one self-contained HTML file,
    atomically). `title` replaces the page's heading (default: the scenario's name).
    Returns the path."""
    target = Path(path)
    atomic_write_text(target, render_html(log, title))
    return target


def render_html(log: RunLog, title: str | None = None) -> str:
    """The text of the report page of `log` (see :func:`write_html`)."""
    from plotly.offline import get_plotlyjs

    head, stats = run_heading(log, title)
    figures = [
        ("scene3d", scene_figure(log), "scene-plot"),
        ("timeline", timeline_figure(log), "timeline-plot"),
    ]
    plots = {name: _plot_div(div, fig) for name, fig, div in figures}
    body = "\n".join(
        [
            _header(log, head, stats),
            _tiles(log),
            _section(
                "scene",
                "The mission in 3D",
                '<div class="scene-grid">'
                f'<div class="card plot-card">{plots["scene3d"]}</div>'
                f'<aside class="card legend-card">{_legend(log)}</aside>'
                "</div>",
            ),
            _section(
                "timeline",
                "Timeline",
                '<p class="note">One column per step. Top: the primitive being executed, the '
                "mission adapter's calls (replans), faults and perceptions; below: the battery"
                + (" and the distance to the whale" if _has_whale(log) else "")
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
        ]
    )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        '<meta name="generator" content="auvplan">\n'
        f"<title>{_esc(head)} | auvplan run report</title>\n"
        f"<style>\n{_CSS}</style>\n"
        f'<script type="text/javascript">{get_plotlyjs()}</script>\n'
        "</head>\n<body>\n<main>\n"
        f"{body}\n"
        "</main>\n</body>\n</html>\n"
    )


# ---------------------------------------------------------------------- small helpers
def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _hover_text(text: str, width: int = 64) -> str:
    """Text for a plotly hover label: escaped, wrapped at `width` characters."""
    lines = textwrap.wrap(str(text), width=width) or [""]
    return "<br>".join(html.escape(line, quote=False) for line in lines)


def _cell_str(c: Sequence[int]) -> str:
    return "(" + ", ".join(str(int(v)) for v in c) + ")"


def _whale_path(log: RunLog) -> list[Cell | None]:
    """The whale's cell at each step (None where the log has none)."""
    raw: Sequence[Any] = (log.whale or {}).get("whale_path") or []
    path: list[Cell | None] = []
    for c in raw:
        if c is not None and len(c) == 3:
            path.append((int(c[0]), int(c[1]), int(c[2])))
        else:
            path.append(None)
    if not any(path):
        path = [r.whale_cell for r in log.step_records]
    return path


def _has_whale(log: RunLog) -> bool:
    return any(c is not None for c in _whale_path(log))


def _replans_numbered(log: RunLog) -> list[tuple[str, Any]]:
    """(label, record) per adapter call: "initial" for the initial call, else 1, 2, ..."""
    out: list[tuple[str, Any]] = []
    n = 0
    for r in log.adapter_calls:
        if r.kind == "initial":
            out.append(("initial", r))
        else:
            n += 1
            out.append((str(n), r))
    return out


def _replan_hover(label: str, r: Any) -> str:
    head = "initial plan" if label == "initial" else f"replan {label}"
    found = "plan found" if r.feasible else "NO feasible plan"
    return (
        f"<b>{head}</b> at step {r.step}<br>"
        f"cause: {_hover_text(r.cause)}<br>"
        f"{1000.0 * r.seconds:.1f} ms, {r.n_states:,} states, {_esc(r.algorithm)}"
        f" ({r.iterations} iterations)<br>"
        f"{found}, {r.plan_length} primitive{'s' if r.plan_length != 1 else ''}"
    )


def _primitive_name(primitive: str) -> str:
    return primitive.split("(", 1)[0] or primitive


# ---------------------------------------------------------------------- 3D view
_CUBE_X = (0, 0, 1, 1, 0, 0, 1, 1)
_CUBE_Y = (0, 1, 1, 0, 0, 1, 1, 0)
_CUBE_Z = (0, 0, 0, 0, 1, 1, 1, 1)
_CUBE_I = (7, 0, 0, 0, 4, 4, 6, 6, 4, 0, 3, 2)
_CUBE_J = (3, 4, 1, 2, 5, 6, 5, 2, 0, 1, 6, 3)
_CUBE_K = (0, 7, 2, 3, 6, 7, 1, 1, 5, 5, 7, 6)
_EDGES = (
    (0, 1), (1, 2), (2, 3), (3, 0),
    (4, 5), (5, 6), (6, 7), (7, 4),
    (0, 4), (1, 5), (2, 6), (3, 7),
)  # fmt: skip


def _box_vertices(lo: Sequence[float], hi: Sequence[float]) -> list[tuple[float, float, float]]:
    """The 8 corners of the cells lo..hi (the outer faces: half a cell beyond the centres)."""
    a = [float(lo[i]) - 0.5 for i in range(3)]
    b = [float(hi[i]) + 0.5 for i in range(3)]
    return [
        (b[0] if cx else a[0], b[1] if cy else a[1], b[2] if cz else a[2])
        for cx, cy, cz in zip(_CUBE_X, _CUBE_Y, _CUBE_Z, strict=True)
    ]


def _mesh(boxes: Iterable[tuple[Sequence[float], Sequence[float]]], **kw: Any) -> Any:
    import plotly.graph_objects as go

    x: list[float] = []
    y: list[float] = []
    z: list[float] = []
    i: list[int] = []
    j: list[int] = []
    k: list[int] = []
    for lo, hi in boxes:
        base = len(x)
        for vx, vy, vz in _box_vertices(lo, hi):
            x.append(vx)
            y.append(vy)
            z.append(vz)
        i += [base + n for n in _CUBE_I]
        j += [base + n for n in _CUBE_J]
        k += [base + n for n in _CUBE_K]
    return go.Mesh3d(x=x, y=y, z=z, i=i, j=j, k=k, flatshading=True, **kw)


def _wireframe(lo: Sequence[float], hi: Sequence[float]) -> tuple[list[float | None], ...]:
    v = _box_vertices(lo, hi)
    xs: list[float | None] = []
    ys: list[float | None] = []
    zs: list[float | None] = []
    for a, b in _EDGES:
        xs += [v[a][0], v[b][0], None]
        ys += [v[a][1], v[b][1], None]
        zs += [v[a][2], v[b][2], None]
    return xs, ys, zs


def _xyz(cells: Sequence[Sequence[float] | None]) -> dict[str, list[float | None]]:
    return {
        "x": [None if c is None else float(c[0]) for c in cells],
        "y": [None if c is None else float(c[1]) for c in cells],
        "z": [None if c is None else float(c[2]) for c in cells],
    }


def _scene_bounds(log: RunLog) -> tuple[list[float], list[float]]:
    """(lo, hi) axis ranges of the 3D view: what the run shows, a cell of margin, the
    surface always in view, within the world."""
    size = log.world_size()
    pts: list[Sequence[float]] = list(log.trajectory)
    scene = log.scene
    if scene is not None:
        pts += [scene.start, *scene.pipeline, *scene.obstacles]
        for cur in scene.currents:
            pts += [cur["lo"], cur["hi"]]
        if scene.area is not None:
            pts += list(scene.area)
    pts += [c for c in _whale_path(log) if c is not None]
    if not pts:
        return [-0.5, -0.5, -0.5], [size[0] - 0.5, size[1] - 0.5, size[2] - 0.5]
    lo = [max(-0.5, min(float(p[i]) for p in pts) - 1.5) for i in range(3)]
    hi = [min(size[i] - 0.5, max(float(p[i]) for p in pts) + 1.5) for i in range(3)]
    lo[2] = -0.5
    for i in range(3):  # at least a few cells wide, so a flat run is not a sliver
        if hi[i] - lo[i] < 4.0:
            hi[i] = lo[i] + 4.0
    return lo, hi


def scene_figure(log: RunLog) -> Figure:
    """The rotatable 3D view of one run (a plotly Figure)."""
    import plotly.graph_objects as go

    fig = go.Figure()
    scene = log.scene
    if scene is not None:
        if scene.area is not None:
            a_lo, a_hi = scene.area
            xs, ys, zs = _wireframe(a_lo, a_hi)
            fig.add_trace(
                go.Scatter3d(
                    x=xs,
                    y=ys,
                    z=zs,
                    mode="lines",
                    line={"color": AREA, "width": 2},
                    name="mission area",
                    hovertext=f"mission area {_cell_str(a_lo)} .. {_cell_str(a_hi)}",
                    hoverinfo="text",
                )
            )
        _scene_currents(fig, scene.currents)
        if scene.obstacles:
            cells = list(scene.obstacles)
            fig.add_trace(
                _mesh(
                    ((c, c) for c in cells),
                    color=OBSTACLE,
                    opacity=1.0,
                    name="obstacles",
                    showlegend=True,
                    legendgroup="obstacles",
                    hovertext=f"obstacles: {len(cells)} blocked cell(s)",
                    hoverinfo="text",
                    lighting={"ambient": 0.55, "diffuse": 0.8, "specular": 0.1},
                )
            )
        if scene.pipeline:
            n = len(scene.pipeline)
            fig.add_trace(
                go.Scatter3d(
                    **_xyz(scene.pipeline),
                    mode="lines",
                    line={"color": PIPELINE, "width": 16},
                    opacity=0.5,
                    name="pipeline",
                    hovertext=[
                        f"pipeline cell {i + 1} of {n}: {_cell_str(c)}"
                        for i, c in enumerate(scene.pipeline)
                    ],
                    hoverinfo="text",
                )
            )
    _scene_whale(fig, log)
    _scene_belief(fig, log)
    _scene_vehicle(fig, log)
    _scene_markers(fig, log)

    lo, hi = _scene_bounds(log)
    span = [hi[i] - lo[i] for i in range(3)]
    m = max(span)
    fig.update_layout(
        template="plotly_white",
        font={"family": FONT, "size": 12},
        height=700,
        margin={"l": 0, "r": 0, "t": 0, "b": 10},
        legend={
            "orientation": "h",
            "x": 0.5,
            "xanchor": "center",
            "y": 0.0,
            "yanchor": "top",
            "itemsizing": "constant",
            "font": {"size": 12},
        },
        hoverlabel={"align": "left", "font": {"family": FONT, "size": 12}},
        scene={
            "xaxis": {"title": {"text": "x (cells)"}, "range": [lo[0], hi[0]]},
            "yaxis": {"title": {"text": "y (cells)"}, "range": [lo[1], hi[1]]},
            # reversed: depth grows downwards, the surface (z = 0) on top
            "zaxis": {"title": {"text": "depth (cells)"}, "range": [hi[2], lo[2]]},
            "aspectmode": "manual",
            "aspectratio": {"x": span[0] / m, "y": span[1] / m, "z": max(0.35, span[2] / m)},
            "camera": {
                "eye": {"x": -1.25, "y": -1.4, "z": 0.75},
                "center": {"x": 0, "y": 0, "z": -0.05},
            },
        },
    )
    return fig


def _scene_currents(fig: Figure, currents: Sequence[dict[str, Any]]) -> None:
    import plotly.graph_objects as go

    for n, cur in enumerate(currents):
        lo, hi = cur["lo"], cur["hi"]
        d = [float(v) for v in (cur.get("direction") or (0, 0, 0))]
        name = str(cur.get("name") or "current")
        strength = cur.get("strength", "?")
        text = (
            f"<b>sea current</b>: {_hover_text(name)}<br>cells {_cell_str(lo)} .. "
            f"{_cell_str(hi)}<br>flow {_cell_str([int(v) for v in d])}, strength {strength}"
        )
        group = "sea current"
        fig.add_trace(
            _mesh(
                [(lo, hi)],
                color=CURRENT,
                opacity=0.13,
                name="sea current",
                legendgroup=group,
                showlegend=False,
                hovertext=text,
                hoverinfo="text",
            )
        )
        xs, ys, zs = _wireframe(lo, hi)
        fig.add_trace(
            go.Scatter3d(
                x=xs,
                y=ys,
                z=zs,
                mode="lines",
                line={"color": CURRENT, "width": 3},
                name="sea current (arrow: flow)",
                legendgroup=group,
                showlegend=n == 0,
                hovertext=text,
                hoverinfo="text",
            )
        )
        if not any(d):
            continue
        centre = [(lo[i] + hi[i]) / 2.0 for i in range(3)]
        half = max(1.5, max((hi[i] - lo[i] + 1) * abs(d[i]) for i in range(3)) / 2.0)
        norm = max(abs(v) for v in d)
        u = [v / norm for v in d]
        tail = [centre[i] - u[i] * half for i in range(3)]
        tip = [centre[i] + u[i] * half for i in range(3)]
        fig.add_trace(
            go.Scatter3d(
                x=[tail[0], tip[0]],
                y=[tail[1], tip[1]],
                z=[tail[2], tip[2]],
                mode="lines",
                line={"color": CURRENT, "width": 9},
                legendgroup=group,
                showlegend=False,
                hovertext=text,
                hoverinfo="text",
            )
        )
        fig.add_trace(
            go.Cone(
                x=[tip[0]],
                y=[tip[1]],
                z=[tip[2]],
                u=[u[0]],
                v=[u[1]],
                w=[u[2]],
                anchor="tip",
                sizemode="absolute",
                sizeref=max(0.8, min(3.0, 0.8 * half)),
                colorscale=[[0.0, CURRENT], [1.0, CURRENT]],
                showscale=False,
                legendgroup=group,
                showlegend=False,
                hovertext=text,
                hoverinfo="text",
                name="sea current",
            )
        )


def _scene_whale(fig: Figure, log: RunLog) -> None:
    import plotly.graph_objects as go

    path = _whale_path(log)
    if not any(c is not None for c in path):
        return
    seen = {r.step for r in log.step_records if r.whale_perceived}
    fig.add_trace(
        go.Scatter3d(
            **_xyz(path),
            mode="lines+markers",
            line={"color": WHALE, "width": 3},
            marker={"size": 3, "color": WHALE, "symbol": "circle-open"},
            opacity=0.8,
            name="whale",
            legendgroup="whale",
            hovertext=[
                ""
                if c is None
                else f"<b>whale</b>, step {t}<br>cell {_cell_str(c)}"
                + ("<br>perceived by the camera" if t in seen else "")
                for t, c in enumerate(path)
            ],
            hoverinfo="text",
            connectgaps=False,
        )
    )
    perceived = [
        (r.step, r.whale_cell)
        for r in log.step_records
        if r.whale_perceived and r.whale_cell is not None
    ]
    if perceived:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([c for _, c in perceived]),
                mode="markers",
                marker={"size": 4.5, "color": WHALE, "line": {"color": "#0b5345", "width": 1}},
                name="whale perceived",
                legendgroup="whale",
                hovertext=[
                    f"<b>whale perceived</b> at step {s}<br>cell {_cell_str(c)}"
                    for s, c in perceived
                ],
                hoverinfo="text",
            )
        )


def _scene_belief(fig: Figure, log: RunLog) -> None:
    """The belief tracker's logged particle samples and the belief's mean path."""
    import plotly.graph_objects as go

    trace = (log.whale or {}).get("belief") or []
    if not trace:
        return
    cloud = [(b["step"], p) for b in trace for p in b.get("particles", [])]
    if cloud:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([p for _, p in cloud]),
                mode="markers",
                marker={"size": 1.5, "color": BELIEF, "opacity": 0.35},
                name="belief (particles)",
                legendgroup="belief",
                hovertext=[f"particle sampled at step {t}" for t, _ in cloud],
                hoverinfo="text",
            )
        )
    fig.add_trace(
        go.Scatter3d(
            **_xyz([b["mean"] for b in trace]),
            mode="lines",
            line={"color": BELIEF, "width": 2, "dash": "dot"},
            name="belief mean",
            legendgroup="belief",
            hovertext=[
                f"<b>belief</b>, step {b['step']}<br>spread {b['spread']:.2f} cells" for b in trace
            ],
            hoverinfo="text",
        )
    )


def _scene_vehicle(fig: Figure, log: RunLog) -> None:
    import plotly.graph_objects as go

    traj = list(log.trajectory)
    if not traj:
        return
    records = {r.step: r for r in log.step_records}
    hover = [f"<b>start</b> {_cell_str(traj[0])}<br>battery {log.battery_start_wh:.1f} Wh"]
    for i in range(1, len(traj)):
        r = records.get(i - 1)
        if r is None:
            hover.append(f"after step {i - 1}<br>cell {_cell_str(traj[i])}")
            continue
        hover.append(
            f"<b>step {r.step}</b>: {_hover_text(r.primitive)}<br>"
            f"action {_esc(r.action)}, heading {_esc(r.heading)}<br>"
            f"now at {_cell_str(r.cell)}<br>"
            f"battery {r.battery_wh:.1f} Wh (step used {r.energy_wh:.2f} Wh)"
            + ("<br><i>pushed by a current</i>" if r.pushed else "")
        )
    fig.add_trace(
        go.Scatter3d(
            **_xyz(traj),
            mode="lines+markers",
            line={"color": VEHICLE, "width": 5},
            marker={"size": 2.5, "color": VEHICLE},
            name="vehicle path",
            legendgroup="vehicle",
            hovertext=hover,
            hoverinfo="text",
        )
    )
    pushed = [r for r in log.step_records if r.pushed]
    if pushed:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([r.cell for r in pushed]),
                mode="markers",
                marker={"size": 5, "color": CURRENT, "symbol": "diamond-open"},
                name="pushed by a current",
                legendgroup="vehicle",
                hovertext=[
                    f"<b>step {r.step}</b>: pushed by a current to {_cell_str(r.cell)}"
                    for r in pushed
                ],
                hoverinfo="text",
            )
        )
    ends = [
        ("start", traj[0], START, "circle", hover[0]),
        (
            "end",
            traj[-1],
            END,
            "diamond",
            f"<b>end</b> {_cell_str(traj[-1])}<br>{_esc(log.outcome)}",
        ),
    ]
    for name, cell, colour, symbol, text in ends:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([cell]),
                mode="markers",
                marker={
                    "size": 8,
                    "color": colour,
                    "symbol": symbol,
                    "line": {"color": "black", "width": 1},
                },
                name=name,
                hovertext=[text],
                hoverinfo="text",
            )
        )


def _scene_markers(fig: Figure, log: RunLog) -> None:
    import plotly.graph_objects as go

    replans = [(n, r) for n, r in _replans_numbered(log) if n != "initial"]
    cells = [log.cell_at(r.step) for _, r in replans]
    if replans and any(c is not None for c in cells):
        fig.add_trace(
            go.Scatter3d(
                **_xyz(cells),
                mode="markers+text",
                marker={
                    "size": 6,
                    "color": [REPLAN if r.feasible else INFEASIBLE for _, r in replans],
                    "line": {"color": "black", "width": 1},
                },
                text=[n for n, _ in replans],
                textposition="top center",
                textfont={"color": "#b35900", "size": 12},
                name="replan (numbered)",
                hovertext=[_replan_hover(n, r) for n, r in replans],
                hoverinfo="text",
            )
        )
    # faults at the same place (a camera and a sonar failing together): one marker, one label
    places: dict[Cell, list[Any]] = {}
    for e in log.events:
        if e.kind == "perception":
            continue
        cell = log.cell_at(e.step)
        if cell is not None:
            places.setdefault(cell, []).append(e)
    if places:
        fig.add_trace(
            go.Scatter3d(
                **_xyz(list(places)),
                mode="markers+text",
                marker={"size": 6, "color": FAULT, "symbol": "x"},
                text=[
                    ", ".join(dict.fromkeys(e.kind.replace("_", " ") for e in evs))
                    for evs in places.values()
                ],
                textposition="bottom center",
                textfont={"color": FAULT, "size": 11},
                name="fault / event",
                hovertext=[
                    "<br>".join(
                        f"<b>{_esc(e.kind)}</b> at step {e.step}: {_hover_text(e.detail)}"
                        for e in evs
                    )
                    for evs in places.values()
                ],
                hoverinfo="text",
            )
        )
    em = log.emergency_step()
    c = log.cell_at(em) if em is not None else None
    if c is not None:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([c]),
                mode="markers",
                marker={
                    "size": 9,
                    "color": EMERGENCY,
                    "symbol": "diamond",
                    "line": {"color": "black", "width": 1},
                },
                name="emergency surface",
                hovertext=[f"<b>emergency surface</b> from step {em} at {_cell_str(c)}"],
                hoverinfo="text",
            )
        )


# ---------------------------------------------------------------------- timeline
LANE_PRIMITIVE = "primitive"
LANE_REPLANS = "adapter calls"
LANE_EVENTS = "faults, events"
LANE_PERCEPTION = "perceptions"
LANE_WHALE = "whale seen"
LANE_PUSHED = "pushed by current"


def _segments(log: RunLog) -> list[tuple[int, int, str]]:
    """(first step, last step, primitive) of each run of steps with the same primitive."""
    segs: list[tuple[int, int, str]] = []
    for r in log.step_records:
        if segs and segs[-1][2] == r.primitive and segs[-1][1] == r.step - 1:
            segs[-1] = (segs[-1][0], r.step, r.primitive)
        else:
            segs.append((r.step, r.step, r.primitive))
    return segs


def _marker_lane(
    fig: Any,
    lanes: list[str],
    lane: str,
    steps: list[int],
    marker: dict[str, Any],
    hover: list[str],
) -> None:
    """One timeline lane of markers at `steps` (nothing, and no lane, when there are none)."""
    if not steps:
        return
    import plotly.graph_objects as go

    lanes.append(lane)
    fig.add_trace(
        go.Scatter(
            x=steps,
            y=[lane] * len(steps),
            mode="markers",
            marker=marker,
            name=lane,
            hovertext=hover,
            hoverinfo="text",
            showlegend=False,
        ),
        row=1,
        col=1,
    )


def timeline_figure(log: RunLog) -> Figure:
    """Events, replans and the battery over the steps (a plotly Figure, x = step)."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    whale = _has_whale(log)
    rows = 3 if whale else 2
    heights = [0.42, 0.33, 0.25] if whale else [0.5, 0.5]
    fig = make_subplots(
        rows=rows,
        cols=1,
        shared_xaxes=True,
        vertical_spacing=0.06,
        row_heights=heights,
    )
    lanes: list[str] = []

    segs = _segments(log)
    if segs:
        lanes.append(LANE_PRIMITIVE)
        names = list(dict.fromkeys(_primitive_name(p) for _, _, p in segs))
        fill = {n: PRIMITIVE_COLOURS[i % len(PRIMITIVE_COLOURS)] for i, n in enumerate(names)}
        fig.add_trace(
            go.Bar(
                orientation="h",
                y=[LANE_PRIMITIVE] * len(segs),
                base=[a for a, _, _ in segs],
                x=[b - a + 1 for a, b, _ in segs],
                marker={
                    "color": [fill[_primitive_name(p)] for _, _, p in segs],
                    "line": {"color": "white", "width": 1},
                },
                text=[_primitive_name(p) for _, _, p in segs],
                textposition="inside",
                insidetextanchor="middle",
                textfont={"size": 11, "color": "#222"},
                width=0.7,
                name="primitive",
                hovertext=[
                    f"<b>{_hover_text(p)}</b><br>steps {a}-{b} ({b - a + 1} step"
                    f"{'s' if b != a else ''})"
                    for a, b, p in segs
                ],
                hoverinfo="text",
                showlegend=False,
            ),
            row=1,
            col=1,
        )
    calls = _replans_numbered(log)
    if calls:
        lanes.append(LANE_REPLANS)
        fig.add_trace(
            go.Scatter(
                x=[r.step for _, r in calls],
                y=[LANE_REPLANS] * len(calls),
                mode="markers+text",
                marker={
                    "size": 13,
                    "symbol": ["square" if n == "initial" else "diamond" for n, _ in calls],
                    "color": [
                        "#999999" if n == "initial" else (REPLAN if r.feasible else INFEASIBLE)
                        for n, r in calls
                    ],
                    "line": {"color": "black", "width": 1},
                },
                text=["" if n == "initial" else n for n, _ in calls],
                textposition="top center",
                textfont={"size": 10, "color": "#b35900"},
                name="adapter call",
                hovertext=[_replan_hover(n, r) for n, r in calls],
                hoverinfo="text",
                showlegend=False,
                cliponaxis=False,
            ),
            row=1,
            col=1,
        )
    for lane, events, colour, symbol in (
        (LANE_EVENTS, [e for e in log.events if e.kind != "perception"], FAULT, "x"),
        (LANE_PERCEPTION, [e for e in log.events if e.kind == "perception"], PERCEPTION, "circle"),
    ):
        _marker_lane(
            fig,
            lanes,
            lane,
            [e.step for e in events],
            {"size": 11, "symbol": symbol, "color": colour, "line": {"width": 1}},
            [f"<b>{_esc(e.kind)}</b> at step {e.step}<br>{_hover_text(e.detail)}" for e in events],
        )
    seen = [r.step for r in log.step_records if r.whale_perceived]
    _marker_lane(
        fig,
        lanes,
        LANE_WHALE,
        seen,
        {"size": 6, "symbol": "line-ns", "color": WHALE, "line": {"width": 2, "color": WHALE}},
        [f"whale perceived at step {s}" for s in seen],
    )
    pushed = [r.step for r in log.step_records if r.pushed]
    _marker_lane(
        fig,
        lanes,
        LANE_PUSHED,
        pushed,
        {"size": 8, "symbol": "diamond-open", "color": CURRENT},
        [f"step {s}: pushed by a current" for s in pushed],
    )

    # the battery: before the first step, then after each step
    steps = [0] + [r.step + 1 for r in log.step_records]
    battery = [log.battery_start_wh] + [r.battery_wh for r in log.step_records]
    hover = [f"<b>start</b><br>battery {log.battery_start_wh:.1f} Wh"] + [
        f"<b>after step {r.step}</b>: {_hover_text(r.primitive)}<br>"
        f"battery {r.battery_wh:.1f} Wh, this step {r.energy_wh:.2f} Wh"
        for r in log.step_records
    ]
    fig.add_trace(
        go.Scatter(
            x=steps,
            y=battery,
            mode="lines",
            line={"color": VEHICLE, "width": 2.2, "shape": "hv"},
            name="battery (Wh)",
            hovertext=hover,
            hoverinfo="text",
            showlegend=False,
        ),
        row=2,
        col=1,
    )
    if whale:
        dist: list[int | None] = []
        dsteps: list[int] = []
        dhover: list[str] = []
        for r in log.step_records:
            if r.whale_cell is None:
                continue
            d = max(abs(a - b) for a, b in zip(r.cell, r.whale_cell, strict=True))
            dsteps.append(r.step + 1)
            dist.append(d)
            dhover.append(
                f"<b>after step {r.step}</b>: {_hover_text(r.primitive)}<br>"
                f"vehicle {_cell_str(r.cell)}, whale {_cell_str(r.whale_cell)}<br>"
                f"distance {d} cell{'s' if d != 1 else ''}"
                + (" (perceived)" if r.whale_perceived else "")
            )
        fig.add_trace(
            go.Scatter(
                x=dsteps,
                y=dist,
                mode="lines+markers",
                line={"color": WHALE, "width": 1.8},
                marker={
                    "size": 4,
                    "color": [
                        WHALE if r.whale_perceived else "white"
                        for r in log.step_records
                        if r.whale_cell is not None
                    ],
                    "line": {"color": WHALE, "width": 1},
                },
                name="distance to whale",
                hovertext=dhover,
                hoverinfo="text",
                showlegend=False,
            ),
            row=3,
            col=1,
        )

    for n, r in calls:
        if n == "initial":
            continue
        fig.add_vline(
            x=r.step,
            line={"color": REPLAN, "width": 1, "dash": "dot"},
            opacity=0.7,
            row="all",
            col=1,
        )
    em = log.emergency_step()
    if em is not None:
        fig.add_vline(x=em, line={"color": EMERGENCY, "width": 2}, row="all", col=1)

    n_steps = max(1, log.steps, steps[-1])
    fig.update_xaxes(range=[-0.5, n_steps + 0.5], showgrid=True, gridcolor="#eee", zeroline=False)
    fig.update_xaxes(title={"text": "step"}, row=rows, col=1)
    fig.update_yaxes(
        type="category",
        categoryorder="array",
        categoryarray=list(reversed(lanes)),
        range=[-0.6, max(0, len(lanes) - 1) + 0.6],
        showgrid=True,
        gridcolor="#eee",
        row=1,
        col=1,
    )
    fig.update_yaxes(title={"text": "battery (Wh)"}, row=2, col=1, gridcolor="#eee")
    if whale:
        fig.update_yaxes(
            title={"text": "to whale (cells)"}, row=3, col=1, gridcolor="#eee", rangemode="tozero"
        )
    fig.update_layout(
        template="plotly_white",
        font={"family": FONT, "size": 12},
        height=560 if whale else 470,
        margin={"l": 10, "r": 20, "t": 20, "b": 40},
        barmode="overlay",
        hovermode="closest",
        hoverlabel={"align": "left", "font": {"family": FONT, "size": 12}},
        showlegend=False,
    )
    return fig


# ---------------------------------------------------------------------- HTML pieces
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
    return f'<section id="{anchor}">\n<h2>{_esc(heading)}</h2>\n{content}\n</section>'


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
        f"<h1>{_esc(head)} "
        f'<span class="badge {outcome}" id="outcome">{_esc(log.outcome)}</span></h1>\n'
        f'<p class="sub">{_esc(mission)} mission, scenario <code>{_esc(log.scenario)}</code>, '
        f"seed {log.seed}, replanner {replanner}. {_esc(stats)}</p>\n"
        f'<p class="reason"><b>Why:</b> {_esc(log.reason or "(no reason recorded)")}</p>\n'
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
            f'<div class="tile" data-key="{key}"><div class="label">{_esc(label)}</div>'
            f'<div class="value">{_esc(value)}</div>'
            f'<div class="note">{_esc(note)}</div></div>'
        )
    return '<div class="tiles">' + "".join(parts) + "</div>"


def _legend_items(log: RunLog) -> list[tuple[str, str, str]]:
    """(swatch CSS class, swatch colour, text) of what the 3D view shows."""
    scene = log.scene
    items: list[tuple[str, str, str]] = [
        ("line", VEHICLE, "vehicle path; hover a point for step, primitive, action, battery"),
        ("dot", START, "start"),
        ("diamond", END, "end"),
    ]
    if scene is not None and scene.pipeline:
        items.append(("band", PIPELINE, "pipeline"))
    if scene is not None and scene.currents:
        items.append(
            ("box", CURRENT, "sea current: translucent box, the arrow points along the flow")
        )
    if any(r.pushed for r in log.step_records):
        items.append(("diamond-open", CURRENT, "a step on which a current pushed the vehicle"))
    if scene is not None and scene.obstacles:
        items.append(("box-solid", OBSTACLE, "obstacle cells"))
    if _has_whale(log):
        items.append(("ring", WHALE, "whale path; filled where the camera perceived it"))
    if (log.whale or {}).get("belief"):
        items.append(("dot", BELIEF, "whale belief: sampled particles, and its mean (dotted)"))
    if scene is not None and scene.area is not None:
        items.append(("line", AREA, "the whale's mission area (a box)"))
    if count_replans(log):
        items.append(("dot", REPLAN, "replan, numbered as in the tables (red: no plan found)"))
    if any(e.kind != "perception" for e in log.events):
        items.append(("cross", FAULT, "fault or scripted event"))
    if log.emergency_step() is not None:
        items.append(("diamond", EMERGENCY, "emergency surface"))
    return items


def _legend(log: RunLog) -> str:
    rows = "".join(
        f'<li><span class="sw {cls}" style="--c: {colour}"></span>{_esc(text)}</li>'
        for cls, colour, text in _legend_items(log)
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
        f'<tr data-key="{key}"><th scope="row">{_esc(label)}</th><td>{_esc(value)}</td></tr>'
        for key, label, value in fields
    )
    return f'<table class="kv" id="summary-table"><tbody>{body}</tbody></table>'


def _plans(log: RunLog) -> str:
    def items(plan: Sequence[str]) -> str:
        if not plan:
            return '<p class="note">(none)</p>'
        return "<ol>" + "".join(f"<li><code>{_esc(p)}</code></li>" for p in plan) + "</ol>"

    out = f"<h3>Initial plan</h3>\n{items(log.plan)}"
    if log.final_plan and log.final_plan != log.plan:
        out += f"\n<h3>Last plan</h3>\n{items(log.final_plan)}"
    return out


def _replans_table(log: RunLog) -> str:
    calls = _replans_numbered(log)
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
            f"<td>{_esc(r.cause)}</td><td class=num>{1000.0 * r.seconds:.1f}</td>"
            f"<td class=num>{r.n_states:,}</td><td>{_esc(r.algorithm)}</td>"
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
        f"<td>{e.step}</td><td>{_esc(e.kind.replace('_', ' '))}</td><td>{_esc(e.detail)}</td></tr>"
        for e in log.events
    )
    return f'<table class="grid" id="events-table">{head}<tbody>{rows}</tbody></table>'


def _footer() -> str:
    from auvplan import __version__

    return (
        f"<footer>Written by auvplan {_esc(__version__)}. This page is self-contained: it "
        "needs no network connection. The same run as data: <code>auvplan run ... --json</code>."
        "</footer>"
    )


_CSS = f"""
:root {{
  --fg: #1d2330; --muted: #5b6474; --bg: #f4f6f9; --card: #ffffff; --line: #e3e7ee;
  --accent: #1f77b4; --ok: #1e8e3e; --warn: #b26a00; --bad: #c62828;
}}
* {{ box-sizing: border-box; }}
html {{ scroll-behavior: smooth; }}
body {{ margin: 0; background: var(--bg); color: var(--fg); font: 15px/1.5 {FONT}; }}
main {{ max-width: 1320px; margin: 0 auto; padding: 24px 28px 40px; }}
header h1 {{ font-size: 28px; margin: 0 0 4px; display: flex; align-items: center; gap: 12px;
  flex-wrap: wrap; }}
h2 {{ font-size: 20px; margin: 34px 0 10px; padding-bottom: 4px;
  border-bottom: 2px solid var(--line); }}
h3 {{ font-size: 15px; margin: 4px 0 8px; color: var(--muted); text-transform: uppercase;
  letter-spacing: 0.04em; }}
.sub {{ color: var(--muted); margin: 2px 0; }}
.reason {{ margin: 8px 0; font-size: 16px; }}
nav a {{ color: var(--accent); text-decoration: none; margin-right: 14px; font-size: 14px; }}
nav a:hover {{ text-decoration: underline; }}
code {{ font-family: ui-monospace, 'SFMono-Regular', Menlo, Consolas, 'Liberation Mono',
  monospace; font-size: 0.9em; background: #eef1f5; padding: 1px 4px; border-radius: 4px; }}
.badge {{ font-size: 14px; font-weight: 600; padding: 3px 12px; border-radius: 999px;
  color: #fff; text-transform: uppercase; letter-spacing: 0.05em; }}
.badge.ok {{ background: var(--ok); }} .badge.warn {{ background: var(--warn); }}
.badge.bad {{ background: var(--bad); }}
.tiles {{ display: grid; grid-template-columns: repeat(auto-fit, minmax(170px, 1fr));
  gap: 12px; margin: 18px 0 0; }}
.tile {{ background: var(--card); border: 1px solid var(--line); border-radius: 10px;
  padding: 12px 16px; box-shadow: 0 1px 2px rgba(0,0,0,0.04); }}
.tile .label {{ color: var(--muted); font-size: 13px; text-transform: uppercase;
  letter-spacing: 0.04em; }}
.tile .value {{ font-size: 26px; font-weight: 650; margin: 2px 0; }}
.tile .note {{ color: var(--muted); font-size: 13px; margin: 0; }}
.card {{ background: var(--card); border: 1px solid var(--line); border-radius: 10px;
  padding: 14px 18px; box-shadow: 0 1px 2px rgba(0,0,0,0.04); overflow-x: auto; }}
.plot-card {{ padding: 6px; }}
.scene-grid {{ display: grid; grid-template-columns: minmax(0, 3fr) minmax(240px, 1fr);
  gap: 14px; align-items: start; }}
.two-col {{ display: grid; grid-template-columns: minmax(0, 3fr) minmax(0, 2fr); gap: 14px;
  align-items: start; }}
@media (max-width: 900px) {{ .scene-grid, .two-col {{ grid-template-columns: 1fr; }} }}
.note {{ color: var(--muted); font-size: 14px; margin: 4px 0 10px; }}
ul.legend, ul.hints {{ list-style: none; padding: 0; margin: 0 0 16px; font-size: 14px; }}
ul.legend li {{ display: flex; align-items: center; gap: 10px; margin: 5px 0; }}
ul.hints li {{ margin: 4px 0; color: var(--muted); }}
ul.hints li::before {{ content: "\\203A"; margin-right: 6px; color: var(--accent); }}
.sw {{ flex: none; display: inline-block; width: 22px; height: 14px; position: relative; }}
.sw.line::before {{ content: ""; position: absolute; left: 0; right: 0; top: 6px; height: 3px;
  background: var(--c); }}
.sw.band::before {{ content: ""; position: absolute; left: 0; right: 0; top: 3px; height: 8px;
  background: var(--c); opacity: 0.5; border-radius: 4px; }}
.sw.dash::before {{ content: ""; position: absolute; left: 0; right: 0; top: 6px;
  border-top: 2px dashed var(--c); }}
.sw.dot::before {{ content: ""; position: absolute; left: 5px; top: 1px; width: 12px;
  height: 12px; border-radius: 50%; background: var(--c); border: 1px solid #000; }}
.sw.ring::before {{ content: ""; position: absolute; left: 5px; top: 1px; width: 12px;
  height: 12px; border-radius: 50%; border: 2px solid var(--c); }}
.sw.diamond::before, .sw.diamond-open::before {{ content: ""; position: absolute; left: 6px;
  top: 2px; width: 10px; height: 10px; transform: rotate(45deg); background: var(--c);
  border: 1px solid #000; }}
.sw.diamond-open::before {{ background: transparent; border: 2px solid var(--c); }}
.sw.box::before {{ content: ""; position: absolute; inset: 0; background: var(--c);
  opacity: 0.25; border: 2px solid var(--c); }}
.sw.box-solid::before {{ content: ""; position: absolute; inset: 1px 4px; background: var(--c); }}
.sw.cross::before {{ content: "\\2715"; position: absolute; left: 5px; top: -4px;
  font-weight: 700; color: var(--c); }}
table {{ border-collapse: collapse; width: 100%; font-size: 14px; }}
table.kv th {{ text-align: left; font-weight: 500; color: var(--muted); padding: 6px 16px 6px 0;
  white-space: nowrap; vertical-align: top; width: 1%; }}
table.kv td {{ padding: 6px 0; }}
table.kv tr + tr th, table.kv tr + tr td {{ border-top: 1px solid var(--line); }}
table.grid th {{ text-align: left; font-weight: 600; background: #f0f3f7; padding: 7px 10px;
  border-bottom: 1px solid var(--line); white-space: nowrap; }}
table.grid td {{ padding: 6px 10px; border-bottom: 1px solid var(--line); vertical-align: top; }}
table.grid td.num {{ text-align: right; font-variant-numeric: tabular-nums; }}
table.grid td.nowrap {{ white-space: nowrap; }}
table.grid tr.initial td {{ color: var(--muted); }}
table.grid tr.perception td {{ color: var(--muted); }}
table.grid tbody tr:hover td {{ background: #fafbfd; }}
.ok-text {{ color: var(--ok); }} .bad-text {{ color: var(--bad); font-weight: 600; }}
ol {{ margin: 0 0 12px; padding-left: 24px; }} ol li {{ margin: 3px 0; }}
footer {{ margin-top: 36px; color: var(--muted); font-size: 13px; }}
"""
