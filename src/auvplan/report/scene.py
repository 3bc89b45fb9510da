"""One renderer-neutral description of what a run's scene holds, built once from its log.

:func:`build_scene` walks a :class:`~auvplan.sim.log.RunLog` once and returns a
:class:`Scene`: plain frozen dataclasses of geometry (the pipeline's polyline, the sea
currents' boxes with their flow, obstacle boxes and blocked cells, the whale's path and
where it was perceived, the belief tracker's samples, the vehicle's path, where the vehicle
was pushed, replanned, met a fault and began an emergency surface, the mission area, the
start). Every renderer draws from it and from nothing else of the log's geometry: the
matplotlib figures (:mod:`auvplan.report.figures`), the plotly 3D view of the HTML report
(:mod:`auvplan.report.html.scene3d`) and the Foxglove / ROS scene of the exporters
(:mod:`auvplan.export.scene`). No renderer is imported here.

Units and frame: every point is ``(x, y, z)`` in the scene's `unit`, x east, y north, z the
**depth** (positive down), as in the run log. A grid log gives ``unit="cell"``: a point is
a cell's centre, its index; :attr:`Scene.pitch` is the edge of one map cell in that unit (1).
:meth:`Scene.to_metres` is the one converter to metres (``pitch`` becomes the cell size), so
a renderer written against `unit` and `pitch` draws a metric scene unchanged, and
``build_scene(log, cell_size_m)`` describes a continuous run with its metric trajectory
(the map's cells as world/frames.py defines them: cell i's centre at i·s). A box is given by
its outer faces (a box of the cells lo..hi reaches half a cell beyond their centres).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

from auvplan.sim.log import EventRecord, ReplanRecord, RunLog

__all__ = [
    "BeliefSample",
    "Box",
    "CameraView",
    "Current",
    "EventPlace",
    "Marker",
    "Obstacle",
    "ReplanMarker",
    "Scene",
    "Unit",
    "VehiclePath",
    "Whale",
    "build_scene",
]

Vec3 = tuple[float, float, float]
Unit = Literal["cell", "m"]
UNIT_LABELS: dict[str, str] = {"cell": "cells", "m": "m"}


def _v(p: Sequence[Any]) -> Vec3:
    return (float(p[0]), float(p[1]), float(p[2]))


def _mul(p: Vec3, k: float) -> Vec3:
    return (p[0] * k, p[1] * k, p[2] * k)


def _mul_opt(p: Vec3 | None, k: float) -> Vec3 | None:
    return None if p is None else _mul(p, k)


# ---------------------------------------------------------------------- the pieces
@dataclass(frozen=True)
class Box:
    """An axis-aligned box by its outer faces: the corners `lo` and `hi`."""

    lo: Vec3
    hi: Vec3

    @classmethod
    def of_cells(cls, lo: Sequence[float], hi: Sequence[float], pitch: float = 1.0) -> Box:
        """The box covering the cells whose centres run from `lo` to `hi` (inclusive)."""
        h = pitch / 2
        a, b = _v(lo), _v(hi)
        return cls(
            (min(a[0], b[0]) - h, min(a[1], b[1]) - h, min(a[2], b[2]) - h),
            (max(a[0], b[0]) + h, max(a[1], b[1]) + h, max(a[2], b[2]) + h),
        )

    @property
    def centre(self) -> Vec3:
        return tuple((self.lo[i] + self.hi[i]) / 2 for i in range(3))  # type: ignore[return-value]

    @property
    def size(self) -> Vec3:
        return tuple(self.hi[i] - self.lo[i] for i in range(3))  # type: ignore[return-value]

    def corners(self) -> list[Vec3]:
        """The 8 corners; corner k has bit 0 for x, 1 for y, 2 for z set at the `hi` face."""
        return [
            (
                self.hi[0] if k & 1 else self.lo[0],
                self.hi[1] if k & 2 else self.lo[1],
                self.hi[2] if k & 4 else self.lo[2],
            )
            for k in range(8)
        ]

    def first_cell(self, pitch: float) -> Vec3:
        """The centre of the cell in the `lo` corner."""
        return _v([v + pitch / 2 for v in self.lo])

    def last_cell(self, pitch: float) -> Vec3:
        """The centre of the cell in the `hi` corner."""
        return _v([v - pitch / 2 for v in self.hi])

    def cell_centres(self, pitch: float) -> list[Vec3]:
        """The centres of the map cells in the box, x slowest."""
        n = [max(1, round(self.size[i] / pitch)) for i in range(3)]
        a = self.first_cell(pitch)
        return [
            (a[0] + i * pitch, a[1] + j * pitch, a[2] + k * pitch)
            for i in range(n[0])
            for j in range(n[1])
            for k in range(n[2])
        ]

    def scaled(self, k: float) -> Box:
        return Box(_mul(self.lo, k), _mul(self.hi, k))


@dataclass(frozen=True)
class Current:
    """A sea current: its box, its flow's direction (a unit vector as logged, z down), its
    strength (None: the log did not say), the step it appeared (None: from the start) and,
    in the metric scene of a continuous run, its speed in m/s: the mission file's
    `speed_mps` where it gives one (the flow the vehicle met), else the grid's mean drift,
    strength · cell size / step length (ocean.strength_to_speed's rule)."""

    name: str
    box: Box
    direction: Vec3
    strength: float | None
    step: int | None = None
    speed_mps: float | None = None

    def scaled(self, k: float) -> Current:
        return replace(self, box=self.box.scaled(k))


@dataclass(frozen=True)
class Obstacle:
    """An obstacle: `extent`, the box as declared; `cells`, the centres of the cells it
    blocks (the extent but for the cells the vehicle stood in when it appeared); `whole`
    True when it blocks all of its extent; `step` the step it appeared (None: charted).
    `key` names it: ``obstacle/<n>``, or ``obstacle/cells`` for blocked cells that no
    declared box covers."""

    key: str
    extent: Box
    cells: tuple[Vec3, ...]
    whole: bool
    step: int | None = None

    def scaled(self, k: float) -> Obstacle:
        return replace(
            self, extent=self.extent.scaled(k), cells=tuple(_mul(c, k) for c in self.cells)
        )


@dataclass(frozen=True)
class Whale:
    """The whale at each time t = 0 .. steps (t: after step t - 1; t = 0 the start):
    `positions[t]` (None where the log has none) and `perceived[t]` (the camera saw it)."""

    positions: tuple[Vec3 | None, ...]
    perceived: tuple[bool, ...]

    def sightings(self) -> list[tuple[int, Vec3]]:
        """(t, position) of every time the camera perceived the whale."""
        return [
            (t, p)
            for t, (p, seen) in enumerate(zip(self.positions, self.perceived, strict=False))
            if seen and p is not None
        ]

    def visits(self) -> list[Vec3]:
        """The path without repeats: a slow whale stays at a place for several steps."""
        out: list[Vec3] = []
        for p in self.positions:
            if p is not None and (not out or out[-1] != p):
                out.append(p)
        return out

    def scaled(self, k: float) -> Whale:
        return replace(self, positions=tuple(_mul_opt(p, k) for p in self.positions))


@dataclass(frozen=True)
class BeliefSample:
    """The belief tracker's state logged at `step`: its mean, its spread (RMS distance of
    the particles from the mean) and a sample of its particles."""

    step: int
    mean: Vec3 | None
    spread: float | None
    particles: tuple[Vec3, ...] = ()

    def scaled(self, k: float) -> BeliefSample:
        return BeliefSample(
            self.step,
            _mul_opt(self.mean, k),
            None if self.spread is None else self.spread * k,
            tuple(_mul(p, k) for p in self.particles),
        )


@dataclass(frozen=True)
class VehiclePath:
    """The vehicle's path: `points[i]` and `steps[i]`, the step (an index of the log's
    step records) that ended there; None for the start. A sampled path (a continuous run)
    also has `times[i]` (s from the start) and `yaws[i]` (rad, east 0, north π/2): the
    pose the vehicle had at that time; a grid path has neither."""

    def pose_at(self, t: float) -> tuple[Vec3, float] | None:
        """The sampled pose (point, yaw) at time `t` (the last sample at or before it);
        None for a path without times."""
        if not self.times or not self.points:
            return None
        import bisect

        i = max(0, min(len(self.points) - 1, bisect.bisect_right(self.times, t + 1e-9) - 1))
        return self.points[i], self.yaws[i] if i < len(self.yaws) else 0.0

    points: tuple[Vec3, ...] = ()
    steps: tuple[int | None, ...] = ()
    times: tuple[float, ...] = ()
    yaws: tuple[float, ...] = ()

    def step_ends(self) -> list[int]:
        """The indices of the points where a step ended (every point of a grid path; one
        point a step of a sampled one): where a figure marks the path."""
        n = len(self.points)
        return [
            i
            for i in range(n)
            if i in (0, n - 1) or i + 1 >= len(self.steps) or self.steps[i + 1] != self.steps[i]
        ]

    @property
    def start(self) -> Vec3 | None:
        return self.points[0] if self.points else None

    @property
    def end(self) -> Vec3 | None:
        return self.points[-1] if self.points else None

    def scaled(self, k: float) -> VehiclePath:
        return replace(self, points=tuple(_mul(p, k) for p in self.points))


@dataclass(frozen=True)
class CameraView:
    """The camera's field of view in metres (a continuous run's log has it): it sees
    within `range_m` and, unless straight above or below, within `fov_deg` / 2 of the
    vehicle's yaw in the horizontal plane (world/perception.py). `lost_step`: the step
    it failed (None: it worked to the end)."""

    range_m: float
    fov_deg: float
    lost_step: int | None = None

    def footprint(self, point: Vec3, yaw: float, n: int = 16) -> list[Vec3]:
        """The horizontal fan it sees from `point` facing `yaw`: the apex, then `n` + 1
        points on the arc at `range_m` (at the point's depth)."""
        half = math.radians(self.fov_deg) / 2
        arc = [
            (
                point[0] + self.range_m * math.cos(yaw - half + 2 * half * i / n),
                point[1] + self.range_m * math.sin(yaw - half + 2 * half * i / n),
                point[2],
            )
            for i in range(n + 1)
        ]
        return [point, *arc]


@dataclass(frozen=True)
class Marker:
    """Something that happened at `step`, where the vehicle was (`point`)."""

    step: int
    point: Vec3

    def scaled(self, k: float) -> Marker:
        return replace(self, point=_mul(self.point, k))


@dataclass(frozen=True)
class ReplanMarker:
    """A replan (an adapter call after the initial one), numbered 1, 2, ...: where the
    vehicle was when the adapter was called (None: the log has no trajectory) and the
    call's record (cause, time, states, algorithm, feasible, plan length)."""

    number: int
    point: Vec3 | None
    record: ReplanRecord

    @property
    def feasible(self) -> bool:
        return bool(self.record.feasible)

    def scaled(self, k: float) -> ReplanMarker:
        return replace(self, point=_mul_opt(self.point, k))


@dataclass(frozen=True)
class EventPlace:
    """Where faults and scripted events happened (perceptions are not among them): several
    at one place (a camera and a sonar failing together) share one place."""

    point: Vec3
    events: tuple[EventRecord, ...]

    @property
    def label(self) -> str:
        """The kinds, in words, each once: "camera fails, sonar fails"."""
        return ", ".join(dict.fromkeys(e.kind.replace("_", " ") for e in self.events))

    def scaled(self, k: float) -> EventPlace:
        return replace(self, point=_mul(self.point, k))


# ---------------------------------------------------------------------- the scene
@dataclass(frozen=True)
class Scene:
    """Everything a renderer draws of one run (see the module docstring).

    `world`: the world's box; `blocked`: the centres of every blocked cell as the scene
    ended (obstacles that appeared during the run too); `obstacles`: the same by obstacle,
    with the step each appeared. A continuous run's metric scene also has `camera` (the
    view in metres) and `step_s` (the length of a planned step, s); its replans, faults and
    emergency surface are placed where the sampled vehicle was at their step's start.
    """

    unit: Unit = "cell"
    pitch: float = 1.0
    world: Box = Box((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))
    start: Vec3 | None = None
    pipeline: tuple[Vec3, ...] = ()
    currents: tuple[Current, ...] = ()
    obstacles: tuple[Obstacle, ...] = ()
    blocked: tuple[Vec3, ...] = ()
    area: Box | None = None
    whale: Whale | None = None
    belief: tuple[BeliefSample, ...] = ()
    vehicle: VehiclePath = VehiclePath()
    pushed: tuple[Marker, ...] = ()
    replans: tuple[ReplanMarker, ...] = ()
    events: tuple[EventPlace, ...] = ()
    emergency: Marker | None = None
    camera: CameraView | None = None
    step_s: float | None = None

    @property
    def unit_label(self) -> str:
        """The unit as an axis label says it: "cells" or "m"."""
        return UNIT_LABELS[self.unit]

    def extent_points(self) -> list[Vec3]:
        """Every point the scene shows (for the range of a view)."""
        pts: list[Vec3] = list(self.vehicle.points)
        if self.start is not None:
            pts.append(self.start)
        pts += self.pipeline
        pts += self.blocked
        for cur in self.currents:
            pts += [cur.box.first_cell(self.pitch), cur.box.last_cell(self.pitch)]
        if self.area is not None:
            pts += [self.area.first_cell(self.pitch), self.area.last_cell(self.pitch)]
        if self.whale is not None:
            pts += [p for p in self.whale.positions if p is not None]
        return pts

    def scaled(self, k: float, unit: Unit) -> Scene:
        """The scene with every length multiplied by `k`, in `unit`."""
        return Scene(
            unit=unit,
            pitch=self.pitch * k,
            world=self.world.scaled(k),
            start=_mul_opt(self.start, k),
            pipeline=tuple(_mul(p, k) for p in self.pipeline),
            currents=tuple(c.scaled(k) for c in self.currents),
            obstacles=tuple(o.scaled(k) for o in self.obstacles),
            blocked=tuple(_mul(p, k) for p in self.blocked),
            area=None if self.area is None else self.area.scaled(k),
            whale=None if self.whale is None else self.whale.scaled(k),
            belief=tuple(b.scaled(k) for b in self.belief),
            vehicle=self.vehicle.scaled(k),
            pushed=tuple(m.scaled(k) for m in self.pushed),
            replans=tuple(r.scaled(k) for r in self.replans),
            events=tuple(e.scaled(k) for e in self.events),
            emergency=None if self.emergency is None else self.emergency.scaled(k),
            camera=self.camera,
            step_s=self.step_s,
        )

    def to_metres(self, cell_size_m: float) -> Scene:
        """The scene in metres, a map cell `cell_size_m` across (a metric scene as it is)."""
        if self.unit == "m":
            return self
        if not (cell_size_m > 0 and math.isfinite(cell_size_m)):
            raise ValueError(f"cell_size_m must be a positive number (got {cell_size_m!r})")
        return self.scaled(cell_size_m, "m")


# ---------------------------------------------------------------------- building
def build_scene(log: RunLog, cell_size_m: float | None = None) -> Scene:
    """The scene of one run, from its run log alone: in cells, or with `cell_size_m` (the
    mission's ``world.cell_size_m``) in metres. In metres, a continuous run's vehicle path
    is its metric trajectory (``log.samples``, one a second), not the cells it visited."""
    scene = _cell_scene(log)
    if cell_size_m is None:
        return scene
    metric = scene.to_metres(cell_size_m)
    if log.dynamics == "continuous" and log.samples:
        metric = _continuous(metric, log, cell_size_m)
    return metric


def _continuous(metric: Scene, log: RunLog, cell_size_m: float) -> Scene:
    """A metric scene along a continuous run's samples: the sampled path with its times
    and yaws, the replans, faults and emergency surface where the vehicle was, the
    currents' speeds, the camera and the step length."""
    path = _sampled_path(log)
    step_s = log.duration_s / log.steps if log.steps and log.duration_s > 0 else None

    def at(step: int, otherwise: Vec3) -> Vec3:
        pose = path.pose_at(step * (step_s or 0.0))
        return otherwise if pose is None else pose[0]

    given = [cur.get("speed_mps") for cur in (log.scene.currents if log.scene else [])]

    def speed(i: int, c: Current) -> Current:
        v = given[i] if i < len(given) else None
        if v is not None:
            return replace(c, speed_mps=float(v))  # the flow the vehicle met
        if c.strength is None or step_s is None:
            return c
        return replace(c, speed_mps=c.strength * cell_size_m / step_s)

    currents = tuple(speed(i, c) for i, c in enumerate(metric.currents))
    camera = None
    if log.camera is not None:
        lost = [
            e.step
            for e in log.events
            if e.kind == "camera_fails"
            or (e.kind.endswith("_fails") and e.data.get("capability") == "camera")
        ]
        camera = CameraView(
            float(log.camera["range_m"]), float(log.camera["fov_deg"]), min(lost, default=None)
        )
    places: dict[Vec3, list[EventRecord]] = {}
    for place in metric.events:
        for e in place.events:
            places.setdefault(at(e.step, place.point), []).append(e)
    return replace(
        metric,
        vehicle=path,
        currents=currents,
        replans=tuple(
            r if r.point is None else replace(r, point=at(r.record.step, r.point))
            for r in metric.replans
        ),
        events=tuple(EventPlace(p, tuple(evs)) for p, evs in places.items()),
        emergency=None
        if metric.emergency is None
        else replace(metric.emergency, point=at(metric.emergency.step, metric.emergency.point)),
        camera=camera,
        step_s=step_s,
    )


def _sampled_path(log: RunLog) -> VehiclePath:
    """A continuous log's samples as the path; each sample belongs to the step whose time
    span ends at or after it (the steps share the run's duration evenly)."""
    dt = log.duration_s / log.steps if log.steps and log.duration_s > 0 else 0.0
    points: list[Vec3] = []
    steps: list[int | None] = []
    times: list[float] = []
    yaws: list[float] = []
    for p in log.samples:
        t = float(p["t"])
        times.append(t)
        yaws.append(float(p["yaw"]))
        points.append((float(p["x"]), float(p["y"]), float(p["z"])))
        if t <= 0.0 or dt <= 0.0:
            steps.append(None)
        else:
            steps.append(min(log.steps - 1, max(0, math.ceil(t / dt - 1e-9) - 1)))
    return VehiclePath(tuple(points), tuple(steps), tuple(times), tuple(yaws))


def _cell_scene(log: RunLog) -> Scene:
    info = log.scene
    size = log.world_size()
    traj = [_v(c) for c in log.trajectory]
    currents: list[Current] = []
    obstacles: list[Obstacle] = []
    blocked: list[Vec3] = []
    pipeline: tuple[Vec3, ...] = ()
    area: Box | None = None
    start: Vec3 | None = traj[0] if traj else None
    if info is not None:
        start = _v(info.start)
        pipeline = tuple(_v(c) for c in info.pipeline)
        currents = [_current(i, c) for i, c in enumerate(info.currents)]
        blocked = sorted(_v(c) for c in info.obstacles)
        obstacles = _obstacles(info.obstacle_boxes, blocked)
        if info.area is not None:
            area = Box.of_cells(info.area[0], info.area[1])
    return Scene(
        unit="cell",
        pitch=1.0,
        world=Box((-0.5, -0.5, -0.5), (size[0] - 0.5, size[1] - 0.5, size[2] - 0.5)),
        start=start,
        pipeline=pipeline,
        currents=tuple(currents),
        obstacles=tuple(obstacles),
        blocked=tuple(blocked),
        area=area,
        whale=_whale(log),
        belief=_belief(log),
        vehicle=VehiclePath(tuple(traj), tuple([None, *range(len(traj) - 1)][: len(traj)])),
        pushed=tuple(Marker(r.step, _v(r.cell)) for r in log.step_records if r.pushed),
        replans=tuple(_replans(log)),
        events=tuple(_event_places(log)),
        emergency=_emergency(log),
    )


def _current(i: int, cur: Mapping[str, Any]) -> Current:
    d = cur.get("direction") or (0, 0, 0)
    strength = cur.get("strength")
    step = cur.get("step")
    return Current(
        name=str(cur.get("name") or f"current {i}"),
        box=Box.of_cells(cur["lo"], cur["hi"]),
        direction=_v(d),
        strength=None if strength is None else float(strength),
        step=None if step is None else int(step),
    )


def _obstacles(boxes: Sequence[Mapping[str, Any]], blocked: Sequence[Vec3]) -> list[Obstacle]:
    out: list[Obstacle] = []
    covered: set[Vec3] = set()
    for i, ob in enumerate(boxes):
        lo, hi = [int(v) for v in ob["lo"]], [int(v) for v in ob["hi"]]
        excepted = {_v(c) for c in ob.get("except") or ()}
        cells = {
            (float(x), float(y), float(z))
            for x in range(lo[0], hi[0] + 1)
            for y in range(lo[1], hi[1] + 1)
            for z in range(lo[2], hi[2] + 1)
        }
        whole = not (cells & excepted)
        cells -= excepted
        covered |= cells
        step = ob.get("step")
        out.append(
            Obstacle(
                f"obstacle/{i}",
                Box.of_cells(lo, hi),
                tuple(sorted(cells)),
                whole,
                None if step is None else int(step),
            )
        )
    loose = tuple(c for c in blocked if c not in covered)
    if loose:
        first = [min(c[a] for c in loose) for a in range(3)]
        last = [max(c[a] for c in loose) for a in range(3)]
        out.append(Obstacle("obstacle/cells", Box.of_cells(first, last), loose, False, None))
    return out


def _cell_or_none(c: Any) -> Vec3 | None:
    if c is None or not isinstance(c, Sequence) or len(c) != 3:
        return None
    return _v(c)


def _whale(log: RunLog) -> Whale | None:
    whale = log.whale or {}
    records = log.step_records
    path: list[Vec3 | None] = [_cell_or_none(c) for c in whale.get("whale_path") or ()]
    if not any(p is not None for p in path):
        path = [None, *(_cell_or_none(r.whale_cell) for r in records)]
    if not any(p is not None for p in path):
        return None
    perceived = [whale.get("first_perceived_step") == 0] + [r.whale_perceived for r in records]
    perceived = (perceived + [False] * len(path))[: len(path)]
    return Whale(tuple(path), tuple(bool(s) for s in perceived))


def _belief(log: RunLog) -> tuple[BeliefSample, ...]:
    out: list[BeliefSample] = []
    for b in (log.whale or {}).get("belief") or ():
        if not isinstance(b, Mapping) or "step" not in b:
            continue
        spread = b.get("spread")
        particles: Iterable[Any] = b.get("particles") or ()
        out.append(
            BeliefSample(
                int(b["step"]),
                _cell_or_none(b.get("mean")),
                None if spread is None else float(spread),
                tuple(_v(p) for p in particles if len(p) == 3),
            )
        )
    return tuple(out)


def _replans(log: RunLog) -> list[ReplanMarker]:
    out: list[ReplanMarker] = []
    for n, r in enumerate(log.replans, start=1):
        cell = log.cell_at(r.step)
        out.append(ReplanMarker(n, None if cell is None else _v(cell), r))
    return out


def _event_places(log: RunLog) -> list[EventPlace]:
    places: dict[Vec3, list[EventRecord]] = {}
    for e in log.events:
        if e.kind == "perception":
            continue
        cell = log.cell_at(e.step)
        if cell is not None:
            places.setdefault(_v(cell), []).append(e)
    return [EventPlace(p, tuple(evs)) for p, evs in places.items()]


def _emergency(log: RunLog) -> Marker | None:
    step = log.emergency_step()
    cell = log.cell_at(step) if step is not None else None
    return None if step is None or cell is None else Marker(step, _v(cell))
