"""The report's timeline: one column per step, panels sharing the x axis.

:func:`timeline_figure` draws, from the run log, the lanes (the primitive being executed,
the mission adapter's calls, faults and scripted events, perceptions, the steps the whale
was seen and the steps a current pushed the vehicle; a lane without entries is left out),
the battery over the steps and, for whale missions, the distance from the vehicle to the
whale; dotted lines across all panels mark the replans, a solid one the emergency surface.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from auvplan.report.html.common import (
    CURRENT,
    EMERGENCY,
    FAULT,
    FONT,
    INFEASIBLE,
    PERCEPTION,
    PRIMITIVE_COLOURS,
    REPLAN,
    VEHICLE,
    WHALE,
    esc,
    hover_text,
    numbered_calls,
    point_str,
    primitive_name,
    replan_hover,
)
from auvplan.report.scene import Scene, build_scene
from auvplan.sim.log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from plotly.graph_objects import Figure

__all__ = ["timeline_figure"]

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


def timeline_figure(log: RunLog, scene: Scene | None = None) -> Figure:
    """Events, replans and the battery over the steps (a plotly Figure, x = step). `scene`:
    the run's scene description (default: ``build_scene(log)``): with a whale, a panel of
    the distance to it."""
    import plotly.graph_objects as go
    from plotly.subplots import make_subplots

    scene = build_scene(log) if scene is None else scene
    whale = scene.whale is not None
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
        names = list(dict.fromkeys(primitive_name(p) for _, _, p in segs))
        fill = {n: PRIMITIVE_COLOURS[i % len(PRIMITIVE_COLOURS)] for i, n in enumerate(names)}
        fig.add_trace(
            go.Bar(
                orientation="h",
                y=[LANE_PRIMITIVE] * len(segs),
                base=[a for a, _, _ in segs],
                x=[b - a + 1 for a, b, _ in segs],
                marker={
                    "color": [fill[primitive_name(p)] for _, _, p in segs],
                    "line": {"color": "white", "width": 1},
                },
                text=[primitive_name(p) for _, _, p in segs],
                textposition="inside",
                insidetextanchor="middle",
                textfont={"size": 11, "color": "#222"},
                width=0.7,
                name="primitive",
                hovertext=[
                    f"<b>{hover_text(p)}</b><br>steps {a}-{b} ({b - a + 1} step"
                    f"{'s' if b != a else ''})"
                    for a, b, p in segs
                ],
                hoverinfo="text",
                showlegend=False,
            ),
            row=1,
            col=1,
        )
    calls = numbered_calls(log)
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
                hovertext=[replan_hover(n, r) for n, r in calls],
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
            [f"<b>{esc(e.kind)}</b> at step {e.step}<br>{hover_text(e.detail)}" for e in events],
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
        f"<b>after step {r.step}</b>: {hover_text(r.primitive)}<br>"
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
                f"<b>after step {r.step}</b>: {hover_text(r.primitive)}<br>"
                f"vehicle {point_str(r.cell)}, whale {point_str(r.whale_cell)}<br>"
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

    for n, call in calls:
        if n == "initial":
            continue
        fig.add_vline(
            x=call.step,
            line={"color": REPLAN, "width": 1, "dash": "dot"},
            opacity=0.7,
            row="all",
            col=1,
        )
    em = log.emergency_step()
    if em is not None:
        fig.add_vline(x=em, line={"color": EMERGENCY, "width": 2}, row="all", col=1)

    from auvplan.report.html.playback import cursor_shape

    cursor = cursor_shape(scene)  # a continuous run: the time slider's cursor
    if cursor is not None:
        fig.add_shape(cursor)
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
