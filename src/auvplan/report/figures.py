"""Figures of mission runs in the style of the thesis (chapter 5, figures 5.1-5.5).

`plot_run` draws the 3D state evolution of one run: the vehicle's path (red line, red stars
at the cells, start and end marked), the pipeline (blue), sea currents (green triangles in
a translucent green box, with an arrow along the flow), obstacles (grey cubes), the whale's
path (green circles, filled where the camera perceived it), the whale's mission area
(dashed box), replan points (orange, numbered), faults (white crosses) and the emergency
surface point (magenta triangle). Depth grows downwards: z = 0, the surface, is at the top.
With ``top_view=True`` a plan view (x-y, seen from above) is drawn beside the 3D view: it
shows where a path goes round a current or an obstacle, which a 3D projection can hide.

`plot_side_by_side` puts several runs in one figure (thesis 5.4: perception 100 % and 75 %;
5.5: 50 % and 25 %; or a mission without and with the replanner); `plot_energy` draws the
battery over the steps.

A continuous run drawn from its metric scene (``build_scene(log, cell_size_m)``) shows more:
the plan view's currents as a field of arrows scaled by speed (each arrow: how far the water
drifts in one planned step), the camera's footprint (the horizontal fan it sees) along the
path, and the replans and faults where the sampled vehicle was. `plot_timeseries` draws
such a run against time: the cross-track error from the planned leg, the depth, each
thruster's power with the battery, the replans marked on every panel.

Only the :class:`~auvplan.sim.log.RunLog` is read: the geometry through its scene
description (:func:`auvplan.report.scene.build_scene`), which the HTML report and the
Foxglove export draw too; the axes are in the scene's unit (cells, or metres). matplotlib
is imported inside the functions and used through :class:`matplotlib.figure.Figure` with
the Agg canvas, never pyplot, so no global backend is switched and no window opens.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from auvplan.report import atomic_path
from auvplan.report.scene import Box, Scene, Vec3, build_scene
from auvplan.sim.log import RunLog

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = [
    "count_replans",
    "plot_energy",
    "plot_run",
    "plot_side_by_side",
    "plot_timeseries",
    "run_heading",
]

DPI = 120
ELEV = 25.0
AZIM = -60.0
MAX_REPLAN_LABELS = 10
MAX_CURRENT_MARKERS = 600
MAX_CURRENT_ARROWS = 80  # plan view of a metric scene: a field of arrows scaled by speed
MAX_FOOTPRINTS = 8  # camera footprints along a sampled path

VEHICLE = "red"
PIPELINE = "tab:blue"
CURRENT = "green"
BELIEF = "#8e44ad"
WHALE = "green"
REPLAN = "darkorange"
OBSTACLE = "dimgray"
EMERGENCY = "magenta"
FAULT = "black"
CAMERA = "gold"
THRUSTERS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")

Coords = tuple[list[float], ...]


# ---------------------------------------------------------------------- public API
def count_replans(log: RunLog) -> int:
    """Adapter calls after the initial plan (the initial plan is not a replan)."""
    return len(log.replans)


def run_heading(log: RunLog, title: str | None = None) -> tuple[str, str]:
    """(first line, second line) of a run's figure title."""
    head = title if title is not None else _default_name(log)
    n = count_replans(log)
    stats = (
        f"{log.outcome} | {log.steps} steps | {log.energy_used_wh:.1f} Wh | "
        f"{n} replan{'s' if n != 1 else ''}"
    )
    if log.whale is not None and log.whale.get("tracking_steps") is not None:
        stats += f" | tracked {log.whale['tracking_steps']} steps"
    return head, stats


def plot_run(
    log: RunLog,
    path: str | Path,
    title: str | None = None,
    top_view: bool = False,
    scene: Scene | None = None,
) -> Path:
    """Write the 3D state-evolution figure of one run to `path` (PNG). Returns the path.

    `top_view`: draw a plan view (x-y) beside the 3D view. `scene`: the scene to draw
    (default: ``build_scene(log)``; e.g. the same in metres, ``.to_metres(cell_size_m)``).
    """
    fig = _new_figure((14.5, 7.2) if top_view else (8.6, 7.4))
    head, stats = run_heading(log, title)
    scene = build_scene(log) if scene is None else scene
    if top_view:
        gs = fig.add_gridspec(1, 2, width_ratios=(1.25, 1.0), wspace=0.08)
        ax = fig.add_subplot(gs[0, 0], projection="3d")
        handles = _draw_scene(ax, scene, 3)
        plan = fig.add_subplot(gs[0, 1])
        for label, hnd in _draw_scene(plan, scene, 2).items():
            handles.setdefault(label, hnd)
        plan.set_title("plan view (from above)", fontsize=10)
        fig.suptitle(f"{head}\n{stats}", fontsize=12)
        _legend(fig, handles, ncol=min(len(handles), 7))
    else:
        ax = fig.add_subplot(1, 1, 1, projection="3d")
        handles = _draw_scene(ax, scene, 3)
        ax.set_title(f"{head}\n{stats}", fontsize=11)
        _legend(fig, handles, ncol=4)
    return _save(fig, path)


def plot_side_by_side(
    logs: Sequence[RunLog],
    path: str | Path,
    titles: Sequence[str | None] | None = None,
    top_view: bool = False,
) -> Path:
    """Write several runs side by side in one PNG (one 3D panel each, a shared legend).

    `top_view`: a plan view (x-y) under each 3D panel.
    """
    if not logs:
        raise ValueError("plot_side_by_side needs at least one run log")
    names: list[str | None] = list(titles) if titles is not None else [None] * len(logs)
    if len(names) != len(logs):
        raise ValueError(f"{len(logs)} run logs but {len(names)} titles")
    n = len(logs)
    rows = 2 if top_view else 1
    fig = _new_figure((7.2 * n, 12.6 if top_view else 7.0))
    gs = fig.add_gridspec(
        rows, n, height_ratios=(1.15, 1.0) if top_view else None, hspace=0.12, wspace=0.05
    )
    handles: dict[str, Any] = {}
    for i, (log, name) in enumerate(zip(logs, names, strict=True)):
        scene = build_scene(log)
        ax = fig.add_subplot(gs[0, i], projection="3d")
        for label, hnd in _draw_scene(ax, scene, 3).items():
            handles.setdefault(label, hnd)
        head, stats = run_heading(log, name)
        ax.set_title(f"{head}\n{stats}", fontsize=11)
        if top_view:
            plan = fig.add_subplot(gs[1, i])
            for label, hnd in _draw_scene(plan, scene, 2).items():
                handles.setdefault(label, hnd)
            plan.set_title("plan view (from above)", fontsize=10)
    _legend(fig, handles, ncol=min(len(handles), 6))
    return _save(fig, path)


def plot_energy(log: RunLog, path: str | Path, title: str | None = None) -> Path:
    """Write the battery charge over the steps, with replans and faults marked, to `path`."""
    fig = _new_figure((8.0, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    steps = [0] + [r.step + 1 for r in log.step_records]
    battery = [log.battery_start_wh] + [r.battery_wh for r in log.step_records]
    ax.plot(steps, battery, color=VEHICLE, linewidth=1.8, label="battery")
    first = True
    for r in log.replans:
        ax.axvline(
            r.step, color=REPLAN, linewidth=0.9, alpha=0.7, label="replan" if first else None
        )
        first = False
    _mark_faults(ax, log, 1.0)
    head, stats = run_heading(log, title)
    ax.set_title(f"{head}: battery\n{stats}", fontsize=11)
    ax.set_xlabel("step")
    ax.set_ylabel("battery (Wh)")
    ax.set_xlim(0, max(1, steps[-1]))
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def plot_timeseries(
    log: RunLog, path: str | Path, title: str | None = None, scene: Scene | None = None
) -> Path:
    """Write a continuous run against time to `path` (PNG): the cross-track error from each
    step's planned leg (m), the depth (m), each thruster's electrical power (W) with the
    battery (Wh, right axis); replans (orange, numbered), faults (dashed) and the
    emergency surface (magenta) marked on every panel. `scene`: the run's metric scene
    (default: ``build_scene(log, 1.0)``; only its step length is read). Raises ValueError
    for a log without trajectory samples (a grid run)."""
    if log.dynamics != "continuous" or not log.samples:
        raise ValueError("plot_timeseries needs a continuous run log (trajectory samples)")
    scene = build_scene(log, 1.0) if scene is None else scene
    step_s = scene.step_s or (log.duration_s / log.steps if log.steps else 10.0)
    t = [float(q["t"]) for q in log.samples]
    fig = _new_figure((10.0, 9.0))
    axes = fig.subplots(3, 1, sharex=True, gridspec_kw={"hspace": 0.12})
    xte, depth, power = axes
    xte.plot(t, [float(q.get("xte", 0.0)) for q in log.samples], color=VEHICLE, linewidth=1.2)
    xte.set_ylabel("cross-track error (m)")
    xte.set_ylim(bottom=0.0)
    depth.plot(t, [float(q["z"]) for q in log.samples], color=PIPELINE, linewidth=1.4)
    depth.invert_yaxis()
    depth.set_ylabel("depth (m)")
    n = max((len(q.get("power_w") or ()) for q in log.samples), default=0)
    for i in range(n):
        power.plot(
            t,
            [float((q.get("power_w") or [0.0] * n)[i]) for q in log.samples],
            color=THRUSTERS[i % len(THRUSTERS)],
            linewidth=0.9,
            alpha=0.85,
            label=f"thruster {i + 1}",
        )
    power.set_ylabel("thruster power (W)")
    power.set_xlabel("time (s)")
    battery = power.twinx()
    bt = [0.0] + [(r.step + 1) * step_s for r in log.step_records]
    bw = [log.battery_start_wh] + [r.battery_wh for r in log.step_records]
    battery.plot(bt, bw, color="black", linewidth=1.8, linestyle="-", label="battery")
    battery.set_ylabel("battery (Wh)")
    lines, labels = power.get_legend_handles_labels()
    more, more_labels = battery.get_legend_handles_labels()
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _mark_time(ax, log, step_s, numbers=ax is xte)
        ax.set_xlim(0.0, max(t[-1], 1.0))
    marks, mark_labels = xte.get_legend_handles_labels()
    power.legend(
        lines + more + marks,
        labels + more_labels + mark_labels,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.22),
        ncol=min(5, len(labels) + len(more_labels) + len(mark_labels)),
        fontsize=9,
    )
    head, stats = run_heading(log, title)
    fig.suptitle(f"{head}: against time\n{stats} | {log.duration_s:,.0f} s", fontsize=12)
    return _save(fig, path)


def _mark_time(ax: Any, log: RunLog, step_s: float, numbers: bool) -> None:
    """Replans (numbered on the top panel), faults and the emergency surface at the time
    their step began."""
    for n, r in enumerate(log.replans, start=1):
        x = r.step * step_s
        ax.axvline(
            x,
            color=REPLAN if r.feasible else "red",
            linewidth=1.0,
            alpha=0.8,
            linestyle=":",
            label="replan" if n == 1 else None,
        )
        if numbers and (n - 1) % max(1, math.ceil(len(log.replans) / MAX_REPLAN_LABELS)) == 0:
            ax.text(
                x,
                1.0,
                str(n),
                transform=ax.get_xaxis_transform(),
                color=REPLAN,
                fontsize=8,
                fontweight="bold",
                ha="center",
                va="bottom",
            )
    _mark_faults(ax, log, step_s)


def _mark_faults(ax: Any, log: RunLog, step_s: float) -> None:
    """The faults and events (perceptions left out) and the emergency surface, at x = the
    step they came at times `step_s` (1: in steps; Δt: in seconds)."""
    faults = [e for e in log.events if e.kind != "perception"]
    for i, e in enumerate(faults):
        ax.axvline(
            e.step * step_s,
            color=FAULT,
            linestyle="--",
            linewidth=1.0,
            label="fault / event" if i == 0 else None,
        )
    em = log.emergency_step()
    if em is not None:
        ax.axvline(em * step_s, color=EMERGENCY, linewidth=1.6, label="emergency surface")


# ---------------------------------------------------------------------- figure plumbing
def _default_name(log: RunLog) -> str:
    return log.scenario if log.replanner else f"{log.scenario} (no replanner)"


def _new_figure(size: tuple[float, float]) -> Figure:
    from matplotlib.figure import Figure
    from mpl_toolkits import mplot3d  # noqa: F401  (registers the 3d projection)

    return Figure(figsize=size, dpi=DPI)


def _save(fig: Figure, path: str | Path) -> Path:
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format="png", dpi=DPI, bbox_inches="tight", pad_inches=0.15)
    return target


def _legend(fig: Figure, handles: dict[str, Any], ncol: int) -> None:
    if handles:
        # under the panels, outside them: savefig's tight bounding box takes it in
        fig.legend(
            list(handles.values()),
            list(handles.keys()),
            loc="upper center",
            ncol=ncol,
            fontsize=9,
            frameon=True,
            bbox_to_anchor=(0.5, 0.0),
        )
        # room for the bottom panels' tick and axis labels above the legend
        height = float(fig.get_figheight())
        fig.subplots_adjust(left=0.02, right=0.98, top=1.0 - 0.5 / height, bottom=0.6 / height)


# ---------------------------------------------------------------------- drawing primitives
# Every drawer takes `dims`: 3 for the 3D view (x, y, depth), 2 for the plan view (x, y).
def _coords(cells: Sequence[Sequence[float]], dims: int) -> Coords:
    return tuple([float(c[i]) for c in cells] for i in range(dims))


def _scatter(ax: Any, cells: Sequence[Sequence[float]], dims: int, **kw: Any) -> Any:
    if dims == 3:
        kw.setdefault("depthshade", False)
    return ax.scatter(*_coords(cells, dims), **kw)


def _line(ax: Any, cells: Sequence[Sequence[float]], dims: int, **kw: Any) -> Any:
    (line,) = ax.plot(*_coords(cells, dims), **kw)
    return line


def _text(
    ax: Any, cell: Sequence[float], dims: int, dxyz: Sequence[float], s: str, **kw: Any
) -> None:
    pos = [cell[i] + dxyz[i] for i in range(dims)]
    ax.text(*pos, s, **kw)


def _unique_xy(points: Sequence[Vec3]) -> list[tuple[float, float, float]]:
    """The points seen from above: one per (x, y), at depth 0."""
    return [(x, y, 0.0) for x, y in sorted({(p[0], p[1]) for p in points})]


def _draw_scene(ax: Any, scene: Scene, dims: int = 3) -> dict[str, Any]:
    """Draw a scene description (report/scene.py) into a 3D axes (dims 3) or a plan-view
    axes (dims 2); return the legend handles by label."""
    h: dict[str, Any] = {}
    p = scene.pitch
    if dims == 3:
        ax.computed_zorder = False  # draw in the zorder given: the vehicle's path on top
    _draw_pipeline(ax, scene.pipeline, dims, h)
    _draw_currents(ax, scene, dims, h)
    _draw_obstacles(ax, scene, dims, h)
    if scene.area is not None:
        _draw_area(ax, scene.area, dims, h)
    _draw_whale(ax, scene, dims, h)
    _draw_belief(ax, scene, dims, h)
    _draw_camera(ax, scene, dims, h)
    _draw_vehicle(ax, scene, dims, h)
    _draw_replans(ax, scene, dims, h)
    _draw_faults(ax, scene, dims, h)
    if scene.emergency is not None:
        h["emergency surface"] = _scatter(
            ax,
            [scene.emergency.point],
            dims,
            marker="^",
            s=170,
            color=EMERGENCY,
            edgecolors="black",
            linewidths=0.8,
            zorder=9,
        )
    w = scene.world
    unit = scene.unit_label
    if dims == 3:  # from the first cell's centre to the last's
        ax.set_xlim(w.lo[0] + p / 2, w.hi[0] - p / 2)
        ax.set_ylim(w.lo[1] + p / 2, w.hi[1] - p / 2)
        ax.set_zlim(w.lo[2] + p / 2, w.hi[2] - p / 2)
        ax.invert_zaxis()
        ax.set_zlabel(f"depth ({unit})")
        ax.view_init(elev=ELEV, azim=AZIM)
        ax.set_box_aspect(None, zoom=0.95)
    else:
        ax.set_xlim(w.lo[0], w.hi[0])
        ax.set_ylim(w.lo[1], w.hi[1])
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.25)
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    ax.tick_params(labelsize=8)
    return h


def _draw_pipeline(ax: Any, points: Sequence[Vec3], dims: int, h: dict[str, Any]) -> None:
    if not points:
        return
    # a wide band, so that it stays visible under a vehicle path that tracks it exactly
    h["pipeline"] = _line(
        ax,
        points,
        dims,
        color=PIPELINE,
        linewidth=7.0,
        alpha=0.45,
        solid_capstyle="round",
        zorder=2,
    )


def _draw_currents(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    p = scene.pitch
    for cur in scene.currents:
        box = cur.box
        _draw_box(ax, box, dims, face=CURRENT, alpha=0.08 if dims == 3 else 0.12)
        cells = box.cell_centres(p)
        if dims == 2:
            cells = _unique_xy(cells)
        if dims == 2 and cur.speed_mps is not None and scene.step_s and any(cur.direction[:2]):
            _draw_current_field(ax, cur, cells, scene.step_s, h)
            continue
        stride = max(1, math.ceil(len(cells) / MAX_CURRENT_MARKERS))
        h["sea current"] = _scatter(
            ax,
            cells[::stride],
            dims,
            marker="^",
            s=10 if dims == 3 else 22,
            color=CURRENT,
            alpha=0.35 if dims == 3 else 0.5,
            zorder=1,
        )
        d = cur.direction
        strength = "?" if cur.strength is None else f"{cur.strength:g}"
        label = f"{cur.name} (strength {strength})"
        if cur.speed_mps is not None:
            label = f"{cur.name} ({cur.speed_mps:.2f} m/s)"
        centre, size = box.centre, box.size
        if dims == 3 and any(d):
            extent = max(2 * p, max((size[i] - p) * abs(d[i]) for i in range(3)) + 2 * p)
            tail = [centre[i] - d[i] * extent / 2.0 for i in range(3)]
            ax.quiver(
                tail[0],
                tail[1],
                tail[2],
                d[0],
                d[1],
                d[2],
                length=extent,
                color="darkgreen",
                linewidth=2.5,
                arrow_length_ratio=0.35,
                zorder=8,
            )
            ax.text(centre[0], centre[1], box.lo[2] - p, label, color="darkgreen", fontsize=8)
        elif dims == 2:
            if d[0] or d[1]:
                extent = max(2 * p, max((size[i] - p) * abs(d[i]) for i in range(2)) + p)
                tail = [centre[i] - d[i] * extent / 2.0 for i in range(2)]
                head = [centre[i] + d[i] * extent / 2.0 for i in range(2)]
                ax.annotate(
                    "",
                    xy=(head[0], head[1]),
                    xytext=(tail[0], tail[1]),
                    zorder=8,
                    arrowprops={"arrowstyle": "-|>", "color": "darkgreen", "lw": 2.2},
                )
            elif d[2]:
                label += ", " + ("down" if d[2] > 0 else "up")
            ax.text(
                box.lo[0] + 0.2 * p,
                box.hi[1] - 0.3 * p,
                label,
                color="darkgreen",
                fontsize=8,
                va="top",
                zorder=12,
                bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none", "pad": 1.0},
            )


def _draw_current_field(
    ax: Any, cur: Any, cells: Sequence[Vec3], step_s: float, h: dict[str, Any]
) -> None:
    """A metric plan view's current: an arrow at each cell of the box (at most
    MAX_CURRENT_ARROWS), its length the water's drift in one step, speed · step_s."""
    stride = max(1, math.ceil(len(cells) / MAX_CURRENT_ARROWS))
    pts = list(cells)[::stride]
    d = cur.direction
    norm = math.hypot(d[0], d[1]) or 1.0
    drift = cur.speed_mps * step_s
    h[f"sea current (arrow: drift in {step_s:g} s)"] = ax.quiver(
        [q[0] - d[0] / norm * drift / 2 for q in pts],
        [q[1] - d[1] / norm * drift / 2 for q in pts],
        [d[0] / norm * drift] * len(pts),
        [d[1] / norm * drift] * len(pts),
        angles="xy",
        scale_units="xy",
        scale=1.0,
        color="darkgreen",
        alpha=0.75,
        width=0.004,
        zorder=7,
    )
    box = cur.box
    ax.text(
        box.lo[0],
        box.hi[1],
        f"{cur.name}: {cur.speed_mps:.2f} m/s"
        + ("" if cur.step is None else f", from step {cur.step}"),
        color="darkgreen",
        fontsize=8,
        va="bottom",
        zorder=12,
        bbox={"facecolor": "white", "alpha": 0.7, "edgecolor": "none", "pad": 1.0},
    )


def _draw_camera(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    """The camera's footprint (the horizontal fan it sees) at some of a sampled path's
    step ends, while the camera works: a metric scene of a continuous run."""
    cam, path = scene.camera, scene.vehicle
    if cam is None or not path.times or scene.step_s is None:
        return
    ends = [
        i
        for i in path.step_ends()
        if cam.lost_step is None or path.times[i] < cam.lost_step * scene.step_s
    ]
    if not ends:
        return
    every = max(1, math.ceil(len(ends) / MAX_FOOTPRINTS))
    chosen = ends[::every]
    fans = [cam.footprint(path.points[i], path.yaws[i]) for i in chosen]
    if dims == 2:
        from matplotlib.patches import Polygon

        for fan in fans:
            ax.add_patch(
                Polygon(
                    [(q[0], q[1]) for q in fan],
                    closed=True,
                    facecolor=CAMERA,
                    edgecolor="darkgoldenrod",
                    alpha=0.14,
                    linewidth=0.6,
                    zorder=1,
                )
            )
    else:
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        ax.add_collection3d(
            Poly3DCollection(
                fans, facecolors=CAMERA, edgecolors="darkgoldenrod", linewidths=0.4, alpha=0.15
            )
        )
    from matplotlib.patches import Patch

    h["camera view"] = Patch(facecolor=CAMERA, edgecolor="darkgoldenrod", alpha=0.4)


def _draw_obstacles(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    cells = scene.blocked
    if not cells:
        return
    p = scene.pitch
    pts: Sequence[Vec3] = cells if dims == 3 else _unique_xy(cells)
    h["obstacle"] = _scatter(
        ax,
        pts,
        dims,
        marker="s",
        s=60 if dims == 3 else 40,
        color=OBSTACLE,
        edgecolors="black",
        linewidths=0.6,
        alpha=0.85,
        zorder=3,
    )
    if dims == 2:  # the plan view hides depth: say at which depths the obstacles are
        z = [c[2] for c in cells]
        where = f"depth {min(z):g}" if min(z) == max(z) else f"depth {min(z):g}-{max(z):g}"
        x_hi, x_lo = max(c[0] for c in cells), min(c[0] for c in cells)
        y_hi = max(c[1] for c in cells)
        w = scene.world
        right = x_hi - (w.lo[0] + p / 2) < 0.6 * w.size[0]  # the label where there is room
        ax.text(
            x_hi + 0.8 * p if right else x_lo - 0.8 * p,
            y_hi + 0.3 * p,
            f"obstacles, {where}",
            color=OBSTACLE,
            fontsize=8,
            ha="left" if right else "right",
            zorder=12,
        )


def _draw_whale(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    if scene.whale is None:
        return
    visits = scene.whale.visits()  # one circle per visit of a place
    _line(ax, visits, dims, color=WHALE, linewidth=0.8, alpha=0.5, zorder=2)
    h["whale"] = _scatter(
        ax,
        visits,
        dims,
        marker="o",
        s=28,
        facecolors="none",
        edgecolors=WHALE,
        linewidths=1.1,
        zorder=4,
    )
    seen = sorted({p for _, p in scene.whale.sightings()})
    if seen:
        h["whale perceived"] = _scatter(
            ax,
            seen,
            dims,
            marker="o",
            s=28,
            color=WHALE,
            edgecolors="darkgreen",
            zorder=5,
        )


def _draw_belief(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    """The belief tracker's particle cloud (its logged samples) and the belief's mean."""
    if not scene.belief:
        return
    cloud = [p for b in scene.belief for p in b.particles]
    if cloud:
        h["belief (particles)"] = _scatter(
            ax, cloud, dims, marker=".", s=3, color=BELIEF, alpha=0.25, zorder=1
        )
    mean = [b.mean for b in scene.belief if b.mean is not None]
    if mean:
        h["belief mean"] = _line(
            ax, mean, dims, color=BELIEF, linewidth=1.0, linestyle=":", zorder=3
        )


def plot_belief_spread(log: RunLog, path: str | Path, title: str | None = None) -> Path:
    """Write the belief's spread (RMS distance of the particles from their mean)
    against the step, with the steps the camera detected the whale and the spread limit."""
    scene = build_scene(log)
    trace = [b for b in scene.belief if b.spread is not None]
    fig = _new_figure((8.0, 3.8))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(
        [b.step for b in trace],
        [float(b.spread or 0.0) for b in trace],
        color=BELIEF,
        linewidth=1.6,
        label="belief spread",
    )
    seen = [r.step + 1 for r in log.step_records if r.whale_perceived]
    if seen:
        ax.plot(seen, [0.0] * len(seen), "|", color=WHALE, markersize=10, label="detection")
    limit = (log.whale or {}).get("spread_limit")
    if limit is not None:
        ax.axhline(limit, color=FAULT, linestyle="--", linewidth=1.0, label="spread limit")
    lost = (log.whale or {}).get("track_lost_step")
    if lost is not None:
        ax.axvline(lost, color=EMERGENCY, linewidth=1.2, label="gave up: back to the start")
    head, stats = run_heading(log, title)
    ax.set_title(f"{head}: whale belief\n{stats}", fontsize=11)
    ax.set_xlabel("step")
    ax.set_ylabel(f"spread ({scene.unit_label})")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", fontsize=9)
    fig.tight_layout()
    return _save(fig, path)


def _draw_vehicle(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    traj = scene.vehicle.points
    if not traj:
        return
    h["vehicle path"] = _line(
        ax,
        traj,
        dims,
        color=VEHICLE,
        linewidth=1.4,
        marker="*",
        markersize=5.5,
        markevery=scene.vehicle.step_ends(),  # a star per step, not per sample
        markerfacecolor=VEHICLE,
        markeredgecolor=VEHICLE,
        zorder=6,
    )
    h["start"] = _scatter(
        ax,
        [traj[0]],
        dims,
        marker="o",
        s=120,
        color="gold",
        edgecolors="black",
        linewidths=1.0,
        zorder=10,
    )
    h["end"] = _scatter(
        ax,
        [traj[-1]],
        dims,
        marker="D",
        s=90,
        color="darkred",
        edgecolors="black",
        linewidths=1.0,
        zorder=10,
    )


def _draw_replans(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    replans = scene.replans
    pts = [r.point for r in replans if r.point is not None]
    if not pts:
        return
    h["replan"] = _scatter(
        ax,
        pts,
        dims,
        marker="o",
        s=55,
        color=REPLAN,
        edgecolors="black",
        linewidths=0.6,
        zorder=8,
    )
    # number them; when there are many, label only some, and one label per place
    every = max(1, math.ceil(len(replans) / MAX_REPLAN_LABELS))
    labelled: dict[tuple[float, ...], list[str]] = {}
    for r in replans:
        if r.point is None:
            continue
        if (r.number - 1) % every == 0 or r.number == len(replans):
            labelled.setdefault(tuple(r.point[:dims]), []).append(str(r.number))
    p = scene.pitch
    for place, nums in labelled.items():
        _text(
            ax,
            place,
            dims,
            (0.4 * p, 0.4 * p, -0.8 * p),
            ",".join(nums),
            color=REPLAN,
            fontsize=8,
            fontweight="bold",
            zorder=11,
        )


def _draw_faults(ax: Any, scene: Scene, dims: int, h: dict[str, Any]) -> None:
    if not scene.events:
        return
    p = scene.pitch
    for place in scene.events:  # several at one place: one label
        _text(
            ax,
            place.point,
            dims,
            (0.6 * p, -0.9 * p, 1.6 * p),
            place.label,
            color=FAULT,
            fontsize=8,
            zorder=11,
        )
    h["fault / event"] = _scatter(
        ax,
        [place.point for place in scene.events],
        dims,
        marker="X",
        s=110,
        color="white",
        edgecolors=FAULT,
        linewidths=1.2,
        zorder=9,
    )


_EDGES = [(a, a | bit) for a in range(8) for bit in (1, 2, 4) if not a & bit]
_FACES = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]


def _draw_area(ax: Any, box: Box, dims: int, h: dict[str, Any]) -> None:
    style = {"color": "black", "linestyle": "--", "linewidth": 0.9, "alpha": 0.6, "zorder": 1}
    if dims == 2:
        (x0, y0, _), (x1, y1, _) = box.lo, box.hi
        h["mission area"] = _line(
            ax, [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)], 2, **style
        )
        return
    corners = box.corners()
    line = None
    for i, j in _EDGES:
        line = _line(ax, [corners[i], corners[j]], 3, **style)
    h["mission area"] = line


def _draw_box(ax: Any, box: Box, dims: int, face: str, alpha: float) -> None:
    if dims == 2:
        from matplotlib.patches import Rectangle

        ax.add_patch(
            Rectangle(
                (box.lo[0], box.lo[1]),
                box.size[0],
                box.size[1],
                facecolor=face,
                edgecolor=face,
                alpha=alpha,
                linewidth=0.8,
                zorder=0,
            )
        )
        return
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    corners = box.corners()
    faces = [[corners[k] for k in f] for f in _FACES]
    ax.add_collection3d(
        Poly3DCollection(faces, facecolors=face, edgecolors=face, linewidths=0.6, alpha=alpha)
    )
