"""The report's rotatable 3D view: plotly traces drawn from the scene description.

:func:`scene_figure` draws a :class:`~auvplan.report.scene.Scene` (built from the run log
by :func:`~auvplan.report.scene.build_scene`, as the figures and the Foxglove export are):
the vehicle's path (hover: step, primitive, action, heading, battery), the pipeline, sea
currents (translucent boxes with an arrow along the flow), obstacles, the whale's path,
the belief tracker's samples, the mission area, replan points (numbered), faults and the
emergency surface point. Depth grows downwards (z = 0, the surface, on top). Lengths are
in the scene's unit; sizes and margins are multiples of its `pitch` (one map cell).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING, Any

from auvplan.report.html.common import (
    AREA,
    BELIEF,
    CURRENT,
    EMERGENCY,
    END,
    FAULT,
    FONT,
    INFEASIBLE,
    OBSTACLE,
    PIPELINE,
    REPLAN,
    START,
    VEHICLE,
    WHALE,
    esc,
    hover_text,
    point_str,
    replan_hover,
)
from auvplan.report.scene import Box, Scene, Vec3, build_scene
from auvplan.sim.log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from plotly.graph_objects import Figure

__all__ = ["scene_bounds", "scene_figure"]

# a box's 8 corners (Box.corners: bit 0 x, bit 1 y, bit 2 z at the hi face) as 12 triangles
_CUBE_I = (0, 0, 4, 4, 0, 0, 2, 2, 0, 0, 1, 1)
_CUBE_J = (1, 3, 5, 7, 1, 5, 3, 7, 2, 6, 3, 7)
_CUBE_K = (3, 2, 7, 6, 5, 4, 7, 6, 6, 4, 7, 5)
_EDGES = tuple((a, a | bit) for a in range(8) for bit in (1, 2, 4) if not a & bit)


def _mesh(boxes: Iterable[Box], **kw: Any) -> Any:
    import plotly.graph_objects as go

    x: list[float] = []
    y: list[float] = []
    z: list[float] = []
    i: list[int] = []
    j: list[int] = []
    k: list[int] = []
    for box in boxes:
        base = len(x)
        for vx, vy, vz in box.corners():
            x.append(vx)
            y.append(vy)
            z.append(vz)
        i += [base + n for n in _CUBE_I]
        j += [base + n for n in _CUBE_J]
        k += [base + n for n in _CUBE_K]
    return go.Mesh3d(x=x, y=y, z=z, i=i, j=j, k=k, flatshading=True, **kw)


def _wireframe(box: Box) -> tuple[list[float | None], ...]:
    v = box.corners()
    xs: list[float | None] = []
    ys: list[float | None] = []
    zs: list[float | None] = []
    for a, b in _EDGES:
        xs += [v[a][0], v[b][0], None]
        ys += [v[a][1], v[b][1], None]
        zs += [v[a][2], v[b][2], None]
    return xs, ys, zs


def _xyz(points: Sequence[Sequence[float] | None]) -> dict[str, list[float | None]]:
    return {
        "x": [None if p is None else float(p[0]) for p in points],
        "y": [None if p is None else float(p[1]) for p in points],
        "z": [None if p is None else float(p[2]) for p in points],
    }


def scene_bounds(scene: Scene) -> tuple[list[float], list[float]]:
    """(lo, hi) axis ranges of the 3D view: what the run shows, a cell of margin, the
    surface always in view, within the world."""
    w, p = scene.world, scene.pitch
    pts = scene.extent_points()
    if not pts:
        return list(w.lo), list(w.hi)
    lo = [max(w.lo[i], min(q[i] for q in pts) - 1.5 * p) for i in range(3)]
    hi = [min(w.hi[i], max(q[i] for q in pts) + 1.5 * p) for i in range(3)]
    lo[2] = w.lo[2]
    for i in range(3):  # at least a few cells wide, so a flat run is not a sliver
        if hi[i] - lo[i] < 4.0 * p:
            hi[i] = lo[i] + 4.0 * p
    return lo, hi


def scene_figure(log: RunLog, scene: Scene | None = None) -> Figure:
    """The rotatable 3D view of one run (a plotly Figure). `scene`: the description to
    draw (default: ``build_scene(log)``); the log gives the hover's step facts."""
    import plotly.graph_objects as go

    scene = build_scene(log) if scene is None else scene
    fig = go.Figure()
    if scene.area is not None:
        xs, ys, zs = _wireframe(scene.area)
        a = scene.area
        fig.add_trace(
            go.Scatter3d(
                x=xs,
                y=ys,
                z=zs,
                mode="lines",
                line={"color": AREA, "width": 2},
                name="mission area",
                hovertext=(
                    f"mission area {point_str(a.first_cell(scene.pitch))} .. "
                    f"{point_str(a.last_cell(scene.pitch))}"
                ),
                hoverinfo="text",
            )
        )
    _currents(fig, scene)
    if scene.blocked:
        h = scene.pitch / 2
        fig.add_trace(
            _mesh(
                (
                    Box((c[0] - h, c[1] - h, c[2] - h), (c[0] + h, c[1] + h, c[2] + h))
                    for c in scene.blocked
                ),
                color=OBSTACLE,
                opacity=1.0,
                name="obstacles",
                showlegend=True,
                legendgroup="obstacles",
                hovertext=f"obstacles: {len(scene.blocked)} blocked cell(s)",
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
                    f"pipeline cell {i + 1} of {n}: {point_str(c)}"
                    for i, c in enumerate(scene.pipeline)
                ],
                hoverinfo="text",
            )
        )
    _whale(fig, scene)
    _belief(fig, scene)
    _vehicle(fig, scene, log)
    _markers(fig, scene)
    from auvplan.report.html.playback import add_pose_traces

    add_pose_traces(fig, scene)

    lo, hi = scene_bounds(scene)
    span = [hi[i] - lo[i] for i in range(3)]
    m = max(span)
    unit = scene.unit_label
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
            "xaxis": {"title": {"text": f"x ({unit})"}, "range": [lo[0], hi[0]]},
            "yaxis": {"title": {"text": f"y ({unit})"}, "range": [lo[1], hi[1]]},
            # reversed: depth grows downwards, the surface (z = 0) on top
            "zaxis": {"title": {"text": f"depth ({unit})"}, "range": [hi[2], lo[2]]},
            "aspectmode": "manual",
            "aspectratio": {"x": span[0] / m, "y": span[1] / m, "z": max(0.35, span[2] / m)},
            "camera": {
                "eye": {"x": -1.25, "y": -1.4, "z": 0.75},
                "center": {"x": 0, "y": 0, "z": -0.05},
            },
        },
    )
    return fig


def _currents(fig: Figure, scene: Scene) -> None:
    import plotly.graph_objects as go

    p = scene.pitch
    for n, cur in enumerate(scene.currents):
        box, d = cur.box, cur.direction
        strength = "?" if cur.strength is None else f"{cur.strength:g}"
        text = (
            f"<b>sea current</b>: {hover_text(cur.name)}<br>cells "
            f"{point_str(box.first_cell(p))} .. {point_str(box.last_cell(p))}<br>"
            f"flow {point_str(d)}, strength {strength}"
            + ("" if cur.step is None else f"<br>appeared at step {cur.step}")
        )
        group = "sea current"
        meta = {"role": "current", "step": cur.step}  # the time slider hides it before
        if cur.speed_mps is not None:
            text += f"<br>speed {cur.speed_mps:.2f} m/s"
        fig.add_trace(
            _mesh(
                [box],
                color=CURRENT,
                opacity=0.13,
                name="sea current",
                legendgroup=group,
                showlegend=False,
                hovertext=text,
                hoverinfo="text",
                meta=meta,
            )
        )
        xs, ys, zs = _wireframe(box)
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
                meta=meta,
            )
        )
        if not any(d):
            continue
        centre, size = box.centre, box.size
        half = max(1.5 * p, max(size[i] * abs(d[i]) for i in range(3)) / 2.0)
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
                meta=meta,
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
                sizeref=p * max(0.8, min(3.0, 0.8 * half / p)),
                colorscale=[[0.0, CURRENT], [1.0, CURRENT]],
                showscale=False,
                legendgroup=group,
                showlegend=False,
                hovertext=text,
                hoverinfo="text",
                name="sea current",
                meta=meta,
            )
        )


def _whale(fig: Figure, scene: Scene) -> None:
    import plotly.graph_objects as go

    whale = scene.whale
    if whale is None:
        return
    fig.add_trace(
        go.Scatter3d(
            **_xyz(whale.positions),
            mode="lines+markers",
            line={"color": WHALE, "width": 3},
            marker={"size": 3, "color": WHALE, "symbol": "circle-open"},
            opacity=0.8,
            name="whale",
            legendgroup="whale",
            hovertext=[
                ""
                if c is None
                else f"<b>whale</b>, {_when(t)}<br>at {point_str(c)}"
                + ("<br>perceived by the camera" if seen else "")
                for t, (c, seen) in enumerate(zip(whale.positions, whale.perceived, strict=False))
            ],
            hoverinfo="text",
            connectgaps=False,
        )
    )
    perceived = whale.sightings()
    if perceived:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([c for _, c in perceived]),
                mode="markers",
                marker={"size": 4.5, "color": WHALE, "line": {"color": "#0b5345", "width": 1}},
                name="whale perceived",
                legendgroup="whale",
                hovertext=[
                    f"<b>whale perceived</b> {_when(t)}<br>at {point_str(c)}" for t, c in perceived
                ],
                hoverinfo="text",
            )
        )


def _when(t: int) -> str:
    """Time t (after step t - 1) in words."""
    return "at the start" if t == 0 else f"after step {t - 1}"


def _belief(fig: Figure, scene: Scene) -> None:
    """The belief tracker's logged particle samples and the belief's mean path."""
    import plotly.graph_objects as go

    if not scene.belief:
        return
    cloud = [(b.step, q) for b in scene.belief for q in b.particles]
    if cloud:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([q for _, q in cloud]),
                mode="markers",
                marker={"size": 1.5, "color": BELIEF, "opacity": 0.35},
                name="belief (particles)",
                legendgroup="belief",
                hovertext=[f"particle sampled at step {t}" for t, _ in cloud],
                hoverinfo="text",
            )
        )
    means = [b for b in scene.belief if b.mean is not None]
    if not means:
        return
    unit = scene.unit_label
    fig.add_trace(
        go.Scatter3d(
            **_xyz([b.mean for b in means]),
            mode="lines",
            line={"color": BELIEF, "width": 2, "dash": "dot"},
            name="belief mean",
            legendgroup="belief",
            hovertext=[
                f"<b>belief</b>, step {b.step}<br>spread "
                + ("?" if b.spread is None else f"{b.spread:.2f} {unit}")
                for b in means
            ],
            hoverinfo="text",
        )
    )


def _vehicle(fig: Figure, scene: Scene, log: RunLog) -> None:
    import plotly.graph_objects as go

    path = scene.vehicle
    if not path.points:
        return
    records = {r.step: r for r in log.step_records}
    hover: list[str] = []
    for point, step in zip(path.points, path.steps, strict=False):
        if step is None:
            hover.append(
                f"<b>start</b> {point_str(point)}<br>battery {log.battery_start_wh:.1f} Wh"
            )
            continue
        r = records.get(step)
        if r is None:
            hover.append(f"after step {step}<br>at {point_str(point)}")
            continue
        hover.append(
            f"<b>step {r.step}</b>: {hover_text(r.primitive)}<br>"
            f"action {esc(r.action)}, heading {esc(r.heading)}<br>"
            f"now at {point_str(point)}<br>"
            f"battery {r.battery_wh:.1f} Wh (step used {r.energy_wh:.2f} Wh)"
            + ("<br><i>pushed by a current</i>" if r.pushed else "")
        )
    marked = set(path.step_ends())  # a dot per step, not per sample of a sampled path
    marks = [2.5 if i in marked else 0.0 for i in range(len(path.points))]
    fig.add_trace(
        go.Scatter3d(
            **_xyz(path.points),
            mode="lines+markers",
            line={"color": VEHICLE, "width": 5},
            marker={"size": marks if len(marked) < len(path.points) else 2.5, "color": VEHICLE},
            name="vehicle path",
            legendgroup="vehicle",
            hovertext=hover,
            hoverinfo="text",
        )
    )
    if scene.pushed:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([m.point for m in scene.pushed]),
                mode="markers",
                marker={"size": 5, "color": CURRENT, "symbol": "diamond-open"},
                name="pushed by a current",
                legendgroup="vehicle",
                hovertext=[
                    f"<b>step {m.step}</b>: pushed by a current to {point_str(m.point)}"
                    for m in scene.pushed
                ],
                hoverinfo="text",
            )
        )
    end = path.points[-1]
    ends: list[tuple[str, Vec3, str, str, str]] = [
        ("start", path.points[0], START, "circle", hover[0]),
        ("end", end, END, "diamond", f"<b>end</b> {point_str(end)}<br>{esc(log.outcome)}"),
    ]
    for name, point, colour, symbol, text in ends:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([point]),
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


def _markers(fig: Figure, scene: Scene) -> None:
    import plotly.graph_objects as go

    replans = scene.replans
    if replans and any(r.point is not None for r in replans):
        fig.add_trace(
            go.Scatter3d(
                **_xyz([r.point for r in replans]),
                mode="markers+text",
                marker={
                    "size": 6,
                    "color": [REPLAN if r.feasible else INFEASIBLE for r in replans],
                    "line": {"color": "black", "width": 1},
                },
                text=[str(r.number) for r in replans],
                textposition="top center",
                textfont={"color": "#b35900", "size": 12},
                name="replan (numbered)",
                hovertext=[replan_hover(str(r.number), r.record) for r in replans],
                hoverinfo="text",
            )
        )
    # faults at the same place (a camera and a sonar failing together): one marker, one label
    if scene.events:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([place.point for place in scene.events]),
                mode="markers+text",
                marker={"size": 6, "color": FAULT, "symbol": "x"},
                text=[place.label for place in scene.events],
                textposition="bottom center",
                textfont={"color": FAULT, "size": 11},
                name="fault / event",
                hovertext=[
                    "<br>".join(
                        f"<b>{esc(e.kind)}</b> at step {e.step}: {hover_text(e.detail)}"
                        for e in place.events
                    )
                    for place in scene.events
                ],
                hoverinfo="text",
            )
        )
    em = scene.emergency
    if em is not None:
        fig.add_trace(
            go.Scatter3d(
                **_xyz([em.point]),
                mode="markers",
                marker={
                    "size": 9,
                    "color": EMERGENCY,
                    "symbol": "diamond",
                    "line": {"color": "black", "width": 1},
                },
                name="emergency surface",
                hovertext=[
                    f"<b>emergency surface</b> from step {em.step} at {point_str(em.point)}"
                ],
                hoverinfo="text",
            )
        )
