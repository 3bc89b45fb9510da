"""One renderer-neutral description of a run: its scene and its timeline.

Every exporter (the Foxglove MCAP file, the live Foxglove server, the ROS 2 and ROS 1 bags)
consumes the :class:`Timeline` that :func:`build_timeline` makes from a
:class:`~auvplan.sim.log.RunLog`; the run log is walked here once, for all of them. The
module holds plain frozen dataclasses and imports no renderer. The scene's geometry (the
pipeline, currents, obstacles, the mission area, the whale and its belief) is not derived
here again: it is the report's scene description (:func:`auvplan.report.scene.build_scene`),
the one the figures and the HTML report draw, turned into metres with z up.

Frames and units (REP-103): the ``world`` frame is the run's local frame, x east, y north,
z **up**, in metres; a grid cell (x, y, z) sits at ``(x·c, y·c, -z·c)`` for a cell size c
(``world.cell_size_m`` when the mission has one, else 1 m), since the run log's z is the
depth, positive down. The ``vehicle`` frame is the vehicle's body: x forward, y left, z up;
the transform ``world -> vehicle`` is the vehicle's pose. Yaw follows ENU: east 0, north
π/2.

Time: simulation time from the run's start, in nanoseconds. A grid run's step lasts
``vehicle.energy.step_seconds``; step k runs from ``k·dt`` to ``(k+1)·dt``, so the pose
reached by step k is stamped ``(k+1)·dt`` and what happened at the start of step k (events,
adapter calls) ``k·dt``. Items come sorted by time; at one time, the scene first, then the
pose, the status, the plan and the log.

What the timeline holds (docs/reports.md, "Open a run in Foxglove, rviz or ros2 bag"):

* :class:`VehiclePose`: the start pose, then one per step;
* :class:`Status`: the executive's status and the battery, the start then one per step;
* :class:`PlanPath`: the path of each plan: the plan the vehicle started with, then one at
  each replan. The run log records each adapter call, not the cells its plan meant to
  visit, so a plan's path is the cells the vehicle went through under it, from the call
  to the next one (a replan that found no plan: an empty path); a ReplanRecord that
  carries ``path`` (planned cells) is used as it is;
* :class:`SceneChange`: the full content of one layer of the 3D scene when it changes:
  ``world`` (pipeline, charted obstacles, currents with flow arrows, the whale's mission
  area; obstacles and currents that appear during the run are added at their step),
  ``vehicle`` (the hull and the camera's field of view, in the vehicle frame; the view
  goes when the camera fails) and ``whale`` (the whale every step; the tracker's belief,
  its mean and spread and its particle cloud, where the run log has it);
* :class:`LogEntry`: every event of the run log (faults, perceptions, alarms), every
  adapter call with its cause, the emergency surface and the end of the run.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, TypeVar

from auvplan.report import scene as neutral
from auvplan.sim.log import Cell, ReplanRecord, RunLog, StepRecord

__all__ = [
    "LAYERS",
    "VEHICLE_FRAME",
    "WORLD_FRAME",
    "Arrow",
    "Box",
    "Entity",
    "Item",
    "Line",
    "LogEntry",
    "PlanPath",
    "Points",
    "Pose",
    "SceneChange",
    "SceneParams",
    "Sphere",
    "Status",
    "Text",
    "Timeline",
    "Triangles",
    "VehiclePose",
    "build_timeline",
]

WORLD_FRAME = "world"
VEHICLE_FRAME = "vehicle"
Layer = Literal["world", "vehicle", "whale"]
LAYERS: tuple[Layer, ...] = ("world", "vehicle", "whale")
Level = Literal["debug", "info", "warning", "error"]

Vec3 = tuple[float, float, float]
RGBA = tuple[float, float, float, float]

#: The colours of the figures (report/figures.py), as RGBA in [0, 1].
COLOURS: dict[str, RGBA] = {
    "vehicle": (0.86, 0.08, 0.08, 1.0),
    "pipeline": (0.12, 0.47, 0.71, 0.8),
    "current": (0.0, 0.6, 0.0, 0.12),
    "current_arrow": (0.0, 0.39, 0.0, 0.9),
    "obstacle": (0.41, 0.41, 0.41, 0.85),
    "obstacle_new": (0.55, 0.27, 0.2, 0.85),
    "area": (0.1, 0.1, 0.1, 0.6),
    "whale": (0.13, 0.55, 0.13, 0.55),
    "whale_seen": (0.0, 0.8, 0.0, 0.95),
    "belief": (1.0, 0.55, 0.0, 0.8),
    "belief_mean": (1.0, 0.55, 0.0, 0.2),
    "camera": (1.0, 0.84, 0.0, 0.25),
    "plan": (1.0, 0.55, 0.0, 1.0),
}

_YAW = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}
_FAULT_KINDS = ("_fails", "_appears", "battery_drops")


# ---------------------------------------------------------------------- parameters
@dataclass(frozen=True)
class SceneParams:
    """What the run log does not hold: the step's length, the cell's size, the camera.

    `camera_range_cells` None: no camera (no field of view is drawn).
    """

    step_seconds: float = 10.0
    cell_size_m: float = 1.0
    camera_range_cells: float | None = None
    camera_fov_deg: float = 120.0

    @classmethod
    def from_mission(cls, mission: Any) -> SceneParams:
        """The parameters of a :class:`~auvplan.mission.mission.Mission`: its
        ``vehicle.energy.step_seconds``, ``world.cell_size_m`` (1 m where the mission file
        has no such field) and the camera's range and field of view."""
        spec = mission.spec
        camera = mission.camera
        return cls(
            step_seconds=float(spec.vehicle.energy.step_seconds),
            cell_size_m=float(getattr(spec.world, "cell_size_m", 1.0) or 1.0),
            camera_range_cells=None if camera is None else float(camera.range_cells),
            camera_fov_deg=120.0 if camera is None else float(camera.fov_deg),
        )


# ---------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class Pose:
    """A position (metres, world frame) and a yaw (radians, ENU: east 0, north π/2)."""

    position: Vec3
    yaw: float = 0.0

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(x, y, z, w) of the rotation by `yaw` about z."""
        return (0.0, 0.0, math.sin(self.yaw / 2), math.cos(self.yaw / 2))


@dataclass(frozen=True)
class Box:
    """An axis-aligned box: its centre and its size along x, y, z (metres)."""

    centre: Vec3
    size: Vec3
    colour: RGBA


@dataclass(frozen=True)
class Line:
    """A polyline through `points`; with `segments`, each pair of points is one segment."""

    points: tuple[Vec3, ...]
    colour: RGBA
    width: float
    segments: bool = False


@dataclass(frozen=True)
class Arrow:
    """An arrow from `tail` along the unit vector `direction`, `length` long."""

    tail: Vec3
    direction: Vec3
    length: float
    colour: RGBA

    @property
    def head(self) -> Vec3:
        return _add(self.tail, _scale(self.direction, self.length))

    @property
    def quaternion(self) -> tuple[float, float, float, float]:
        """(x, y, z, w) of the rotation that turns +x onto `direction`."""
        return _rotation_from_x(self.direction)


@dataclass(frozen=True)
class Sphere:
    """A sphere or an ellipsoid: its centre and its diameters along x, y, z."""

    centre: Vec3
    size: Vec3
    colour: RGBA


@dataclass(frozen=True)
class Triangles:
    """A triangle list: every three points are one triangle."""

    points: tuple[Vec3, ...]
    colour: RGBA


@dataclass(frozen=True)
class Points:
    """A cloud of points, each drawn `size` across."""

    points: tuple[Vec3, ...]
    size: float
    colour: RGBA


@dataclass(frozen=True)
class Text:
    """A label at `position`, `size` metres high, facing the viewer."""

    position: Vec3
    text: str
    size: float
    colour: RGBA = (0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Entity:
    """One thing in the scene (the pipeline, an obstacle, a current, the whale, ...): its
    id, the frame its coordinates are in, and the shapes it is drawn with. `info` holds its
    facts as text pairs (a current's name and strength, the step an obstacle appeared)."""

    id: str
    frame: str
    kind: str
    boxes: tuple[Box, ...] = ()
    lines: tuple[Line, ...] = ()
    arrows: tuple[Arrow, ...] = ()
    spheres: tuple[Sphere, ...] = ()
    triangles: tuple[Triangles, ...] = ()
    points: tuple[Points, ...] = ()
    texts: tuple[Text, ...] = ()
    info: tuple[tuple[str, str], ...] = ()


# ---------------------------------------------------------------------- timeline items
@dataclass(frozen=True)
class VehiclePose:
    """Where the vehicle is at `t_ns`: after step `step - 1` (step 0: the start)."""

    t_ns: int
    step: int
    pose: Pose
    cell: Cell


@dataclass(frozen=True)
class Status:
    """The executive's status and the battery at `t_ns` (flat JSON values, for plots)."""

    t_ns: int
    step: int
    values: Mapping[str, Any]


@dataclass(frozen=True)
class PlanPath:
    """The path of a plan, stamped when the plan was made. `number` counts the replans
    (0: the plan the vehicle started with); `feasible` False: the call found no plan."""

    t_ns: int
    step: int
    number: int
    cause: str
    feasible: bool
    poses: tuple[Pose, ...]


@dataclass(frozen=True)
class SceneChange:
    """The full content of one layer at `t_ns`, and the ids of the entities that left it
    since the layer's previous change."""

    t_ns: int
    step: int
    layer: Layer
    entities: tuple[Entity, ...]
    deleted: tuple[str, ...] = ()


@dataclass(frozen=True)
class LogEntry:
    """A line of the run's log: an event, an adapter call, the emergency surface, the end.
    `source` is "event", "adapter" or "run"; `data` the facts as fields."""

    t_ns: int
    step: int
    level: Level
    source: str
    kind: str
    message: str
    data: Mapping[str, Any] = field(default_factory=dict)


Item = VehiclePose | Status | PlanPath | SceneChange | LogEntry
_ORDER = {SceneChange: 0, VehiclePose: 1, Status: 2, PlanPath: 3, LogEntry: 4}
T = TypeVar("T", VehiclePose, Status, PlanPath, SceneChange, LogEntry)


@dataclass(frozen=True)
class Timeline:
    """A run as a sorted list of timestamped items (see the module docstring)."""

    scenario: str
    mission_type: str
    seed: int
    replanner: bool
    outcome: str
    reason: str
    steps: int
    params: SceneParams
    items: tuple[Item, ...]

    def of(self, kind: type[T]) -> list[T]:
        """The items of one kind, in time order."""
        return [i for i in self.items if isinstance(i, kind)]

    def scene(self, layer: Layer) -> list[SceneChange]:
        return [i for i in self.items if isinstance(i, SceneChange) and i.layer == layer]

    @property
    def end_ns(self) -> int:
        return max((i.t_ns for i in self.items), default=0)

    def metadata(self) -> dict[str, str]:
        """The run's identity as text pairs (for file headers)."""
        return {
            "scenario": self.scenario,
            "mission_type": self.mission_type,
            "seed": str(self.seed),
            "replanner": "on" if self.replanner else "off",
            "outcome": self.outcome,
            "reason": self.reason,
            "steps": str(self.steps),
            "step_seconds": repr(self.params.step_seconds),
            "cell_size_m": repr(self.params.cell_size_m),
            "frames": "world: x east, y north, z up (z = -depth), metres; vehicle: body",
        }


# ---------------------------------------------------------------------- building
def build_timeline(log: RunLog, params: SceneParams | None = None) -> Timeline:
    """The timeline of one run, from its run log alone (and `params`, see SceneParams)."""
    b = _Builder(log, params or SceneParams())
    items: list[Item] = []
    items += b.scene()
    items += b.poses()
    items += b.statuses()
    items += b.plans()
    items += b.logs()
    items.sort(key=lambda i: (i.t_ns, _ORDER[type(i)]))  # stable: keeps each kind's order
    return Timeline(
        scenario=log.scenario,
        mission_type=log.mission_type,
        seed=log.seed,
        replanner=log.replanner,
        outcome=log.outcome,
        reason=log.reason,
        steps=log.steps,
        params=b.params,
        items=tuple(items),
    )


class _Builder:
    def __init__(self, log: RunLog, params: SceneParams):
        self.log = log
        self.params = params
        self.c = params.cell_size_m
        self.records: list[StepRecord] = list(log.step_records)
        n = min(len(log.trajectory), len(self.records) + 1)
        self.cells: list[Cell] = [_as_cell(c) for c in log.trajectory[:n]]
        self.records = self.records[: max(0, n - 1)]
        scene = log.scene
        self.start_heading = scene.start_heading if scene is not None else "E"
        # the scene's geometry, as the figures and the HTML report draw it
        self.neutral = neutral.build_scene(log)
        self.k = self.c if self.neutral.unit == "cell" else 1.0  # metres per scene unit

    # -------------------------------------------------------------- basics
    def t(self, step: int) -> int:
        return round(step * self.params.step_seconds * 1e9)

    def at(self, cell: Sequence[float]) -> Vec3:
        """A cell's centre in metres, z up."""
        c = self.c
        return (float(cell[0]) * c, float(cell[1]) * c, 0.0 - float(cell[2]) * c)

    def heading(self, index: int) -> str:
        """The heading at trajectory index `index` (after step index - 1)."""
        return self.start_heading if index == 0 else self.records[index - 1].heading

    def pose(self, index: int) -> Pose:
        return Pose(self.at(self.cells[index]), _YAW.get(self.heading(index).upper(), 0.0))

    def put(self, p: Sequence[float]) -> Vec3:
        """A point of the scene description (its unit, z down) in metres, z up."""
        k = self.k
        return (float(p[0]) * k, float(p[1]) * k, 0.0 - float(p[2]) * k)

    def box(self, box: neutral.Box, colour: RGBA) -> Box:
        """A box of the scene description in metres, z up."""
        a, b = self.put(box.lo), self.put(box.hi)
        centre = tuple((a[i] + b[i]) / 2 for i in range(3))
        size = tuple(abs(b[i] - a[i]) for i in range(3))
        return Box(centre, size, colour)  # type: ignore[arg-type]

    def cell_box(self, centre: Sequence[float], colour: RGBA) -> Box:
        """The box of one map cell around its centre (a point of the scene description)."""
        return self.box(neutral.Box.of_cells(centre, centre, self.neutral.pitch), colour)

    # -------------------------------------------------------------- poses, status
    def poses(self) -> list[VehiclePose]:
        return [
            VehiclePose(self.t(i), i, self.pose(i), self.cells[i]) for i in range(len(self.cells))
        ]

    def statuses(self) -> list[Status]:
        log = self.log
        capacity = log.battery_start_wh or 1.0
        calls = sorted(r.step for r in log.replans)
        out: list[Status] = []
        used = 0.0
        for i, cell in enumerate(self.cells):
            rec = self.records[i - 1] if i > 0 else None
            battery = rec.battery_wh if rec is not None else log.battery_start_wh
            energy = rec.energy_wh if rec is not None else 0.0
            used += energy
            pos = self.at(cell)
            values: dict[str, Any] = {
                "step": i,
                "time_s": round(i * self.params.step_seconds, 6),
                "primitive": rec.primitive if rec is not None else "",
                "primitive_name": (rec.primitive.split("(")[0] if rec is not None else "start"),
                "action": rec.action if rec is not None else "",
                "heading": self.heading(i),
                "cell": list(cell),
                "x_m": pos[0],
                "y_m": pos[1],
                "z_m": pos[2],
                "depth_m": float(cell[2]) * self.c,
                "battery_wh": battery,
                "battery_fraction": round(battery / capacity, 6),
                "energy_wh": energy,
                "energy_used_wh": round(used, 6),
                "replans": sum(1 for s in calls if s < i),
                "pushed": rec.pushed is not None if rec is not None else False,
                "contact": rec.contact if rec is not None else False,
                "phase": rec.phase if rec is not None else None,
                "whale_perceived": rec.whale_perceived if rec is not None else False,
            }
            out.append(Status(self.t(i), i, values))
        return out

    # -------------------------------------------------------------- plans
    def plans(self) -> list[PlanPath]:
        log = self.log
        starts: list[tuple[int, str, bool, ReplanRecord | None]] = []
        calls = list(log.adapter_calls)
        if not calls or calls[0].cause != "initial plan":  # the plan at step 0 is not one
            starts.append((0, "operator plan", True, None))
        starts += [(r.step, r.cause, r.feasible, r) for r in calls]
        out: list[PlanPath] = []
        last = len(self.cells) - 1
        for k, (step, cause, feasible, rec) in enumerate(starts):
            planned = getattr(rec, "path", None) if rec is not None else None
            poses: tuple[Pose, ...]
            if planned:
                poses = tuple(Pose(self.at(c)) for c in planned)
            elif not feasible or last < 0:
                poses = ()
            else:
                end = starts[k + 1][0] if k + 1 < len(starts) else last
                lo, hi = min(step, last), min(max(end, step), last)
                poses = tuple(self.pose(i) for i in range(lo, hi + 1))
            out.append(PlanPath(self.t(step), step, k, cause, feasible, poses))
        return out

    # -------------------------------------------------------------- log
    def logs(self) -> list[LogEntry]:
        log = self.log
        out: list[LogEntry] = []
        for e in log.events:
            level: Level = "info"
            if e.kind == "alarm" or any(e.kind.endswith(s) for s in _FAULT_KINDS):
                level = "warning"
            out.append(
                LogEntry(self.t(e.step), e.step, level, "event", e.kind, e.detail, dict(e.data))
            )
        n = 0
        for r in log.adapter_calls:
            initial = r.kind == "initial"
            if not initial:
                n += 1
            what = r.cause if initial else f"replan {n}"
            facts = (
                f"{1000 * r.seconds:.1f} ms, {r.n_states} states, {r.algorithm}, "
                f"{r.iterations} iterations, "
                + (f"a plan of {r.plan_length} primitives" if r.feasible else "no plan found")
            )
            if r.budget_ran_out:
                facts += ", the time budget ran out"
            if r.region:
                facts += f", region: {r.region}"
            message = f"{what} at step {r.step}" + ("" if initial else f": {r.cause}")
            level = "error" if not r.feasible else ("info" if initial else "warning")
            data = {
                "number": 0 if initial else n,
                "cause": r.cause,
                "seconds": r.seconds,
                "n_states": r.n_states,
                "algorithm": r.algorithm,
                "iterations": r.iterations,
                "plan_length": r.plan_length,
                "feasible": r.feasible,
                "budget_ran_out": r.budget_ran_out,
                "region": r.region,
            }
            kind = "no plan" if not r.feasible else ("initial plan" if initial else "replan")
            text = f"{message} ({facts})"
            out.append(LogEntry(self.t(r.step), r.step, level, "adapter", kind, text, data))
        em = log.emergency_step()
        if em is not None:
            out.append(
                LogEntry(
                    self.t(em),
                    em,
                    "error",
                    "run",
                    "emergency surface",
                    f"emergency surface began at step {em}",
                )
            )
        level = "info" if log.outcome == "completed" else "error"
        out.append(
            LogEntry(
                self.t(log.steps),
                log.steps,
                level,
                "run",
                "end",
                f"mission {log.outcome}: {log.reason}",
                {"outcome": log.outcome, "reason": log.reason, "steps": log.steps},
            )
        )
        return out

    # -------------------------------------------------------------- scene
    def scene(self) -> list[SceneChange]:
        return [*self.world_layer(), *self.vehicle_layer(), *self.whale_layer()]

    def world_layer(self) -> list[SceneChange]:
        s = self.neutral
        by_step: dict[int, list[Entity]] = {0: []}
        if s.pipeline:
            pts = tuple(self.put(p) for p in s.pipeline)
            width = 0.4 * self.c
            by_step[0].append(
                Entity(
                    "pipeline",
                    WORLD_FRAME,
                    "pipeline",
                    lines=(Line(pts, COLOURS["pipeline"], width),),
                    info=(("cells", str(len(pts))),),
                )
            )
        for ob in s.obstacles:
            by_step.setdefault(0 if ob.step is None else ob.step, []).append(self.obstacle(ob))
        for i, cur in enumerate(s.currents):
            by_step.setdefault(0 if cur.step is None else cur.step, []).append(self.current(i, cur))
        if s.area is not None:
            by_step[0].append(self.area(s.area))
        out: list[SceneChange] = []
        present: list[Entity] = []
        for step in sorted(by_step):
            present = [*present, *by_step[step]]
            out.append(SceneChange(self.t(step), step, "world", tuple(present)))
        return out

    def obstacle(self, ob: neutral.Obstacle) -> Entity:
        colour = COLOURS["obstacle" if ob.step is None else "obstacle_new"]
        if ob.whole:
            boxes: tuple[Box, ...] = (self.box(ob.extent, colour),)
        else:
            boxes = tuple(self.cell_box(c, colour) for c in sorted(ob.cells))
        if ob.key == "obstacle/cells":  # blocked cells that no declared box covers
            info: tuple[tuple[str, str], ...] = (("cells", str(len(ob.cells))),)
        else:
            p = self.neutral.pitch
            info = (
                ("lo", _nums(ob.extent.first_cell(p))),
                ("hi", _nums(ob.extent.last_cell(p))),
                ("appeared", "charted" if ob.step is None else f"step {ob.step}"),
            )
        return Entity(ob.key, WORLD_FRAME, "obstacle", boxes=boxes, info=info)

    def current(self, i: int, cur: neutral.Current) -> Entity:
        d = cur.direction
        strength = 1.0 if cur.strength is None else cur.strength
        direction = _unit((d[0], d[1], -d[2]))  # depth down -> z up
        arrows: list[Arrow] = []
        p = self.neutral.pitch
        if direction != (0.0, 0.0, 0.0):
            length = self.c * (0.6 + 1.4 * min(1.0, max(0.0, strength)))
            for point in _lattice(cur.box, p, 3):
                centre = self.put(point)
                tail = _add(centre, _scale(direction, -length / 2))
                arrows.append(Arrow(tail, direction, length, COLOURS["current_arrow"]))
        (cx, cy, _), lo = cur.box.centre, cur.box.first_cell(p)
        top = self.put((cx, cy, lo[2] - 1.5 * p))
        return Entity(
            f"current/{i}",
            WORLD_FRAME,
            "current",
            boxes=(self.box(cur.box, COLOURS["current"]),),
            arrows=tuple(arrows),
            texts=(Text(top, f"{cur.name} (strength {strength:g})", 0.8 * self.c),),
            info=(
                ("name", cur.name),
                ("direction", _nums(d)),
                ("strength", f"{strength:g}"),
                ("appeared", "from the start" if cur.step is None else f"step {cur.step}"),
            ),
        )

    def area(self, area: neutral.Box) -> Entity:
        b = self.box(area, COLOURS["area"])
        (cx, cy, cz), (sx, sy, sz) = b.centre, b.size
        corners = [
            (cx + dx * sx / 2, cy + dy * sy / 2, cz + dz * sz / 2)
            for dx in (-1, 1)
            for dy in (-1, 1)
            for dz in (-1, 1)
        ]
        pts: list[Vec3] = []
        for a in range(8):
            for bit in (1, 2, 4):
                if not a & bit:
                    pts += [corners[a], corners[a | bit]]
        line = Line(tuple(pts), COLOURS["area"], 0.08 * self.c, segments=True)
        p = self.neutral.pitch
        info = (("lo", _nums(area.first_cell(p))), ("hi", _nums(area.last_cell(p))))
        return Entity("area", WORLD_FRAME, "area", lines=(line,), info=info)

    def vehicle_layer(self) -> list[SceneChange]:
        c = self.c
        hull = Entity(
            "vehicle",
            VEHICLE_FRAME,
            "vehicle",
            boxes=(Box((0.0, 0.0, 0.0), (0.9 * c, 0.45 * c, 0.35 * c), COLOURS["vehicle"]),),
        )
        entities: list[Entity] = [hull]
        p = self.params
        if p.camera_range_cells is not None:
            entities.append(self.camera(p.camera_range_cells * c, p.camera_fov_deg))
        out = [SceneChange(0, 0, "vehicle", tuple(entities))]
        if len(entities) > 1:
            for e in self.log.events:
                if e.kind == "camera_fails" or (
                    e.kind.endswith("_fails") and e.data.get("capability") == "camera"
                ):
                    out.append(SceneChange(self.t(e.step), e.step, "vehicle", (hull,), ("camera",)))
                    break
        return out

    def camera(self, reach: float, fov_deg: float) -> Entity:
        """The camera's horizontal field of view: a fan of `fov_deg` about the heading."""
        half = math.radians(min(360.0, fov_deg)) / 2
        n = max(4, math.ceil(math.degrees(2 * half) / 10))
        arc = [
            (reach * math.cos(-half + 2 * half * k / n), reach * math.sin(-half + 2 * half * k / n))
            for k in range(n + 1)
        ]
        tris: list[Vec3] = []
        for (x0, y0), (x1, y1) in itertools.pairwise(arc):
            tris += [(0.0, 0.0, 0.0), (x0, y0, 0.0), (x1, y1, 0.0)]
        rim: list[Vec3] = [(0.0, 0.0, 0.0), *((x, y, 0.0) for x, y in arc), (0.0, 0.0, 0.0)]
        colour = COLOURS["camera"]
        return Entity(
            "camera",
            VEHICLE_FRAME,
            "camera",
            triangles=(Triangles(tuple(tris), colour),),
            lines=(Line(tuple(rim), (colour[0], colour[1], colour[2], 0.9), 0.05 * self.c),),
            info=(("range_m", f"{reach:g}"), ("fov_deg", f"{fov_deg:g}")),
        )

    def whale_layer(self) -> list[SceneChange]:
        whale = self.neutral.whale
        if whale is None:
            return []
        belief = {b.step: b for b in self.neutral.belief}
        out: list[SceneChange] = []
        shown: set[str] = set()
        for step in sorted(set(range(len(whale.positions))) | set(belief)):
            entities: list[Entity] = []
            if step < len(whale.positions) and whale.positions[step] is not None:
                cell = whale.positions[step]
                assert cell is not None
                entities.append(self.whale(cell, whale.perceived[step]))
            b = belief.get(step)
            if b is not None:
                entities += self.belief(b)
            ids = {e.id for e in entities}
            gone = tuple(sorted(shown - ids))
            shown = ids
            out.append(SceneChange(self.t(step), step, "whale", tuple(entities), gone))
        return out

    def whale(self, point: Sequence[float], seen: bool) -> Entity:
        c = self.c
        colour = COLOURS["whale_seen" if seen else "whale"]
        return Entity(
            "whale",
            WORLD_FRAME,
            "whale",
            spheres=(Sphere(self.put(point), (1.6 * c, 0.8 * c, 0.6 * c), colour),),
            info=(("cell", _nums(point)), ("perceived", "yes" if seen else "no")),
        )

    def belief(self, b: neutral.BeliefSample) -> list[Entity]:
        out: list[Entity] = []
        if b.mean is not None:
            d = 2 * max(0.05 * self.neutral.pitch, b.spread or 0.0) * self.k
            out.append(
                Entity(
                    "whale/belief",
                    WORLD_FRAME,
                    "belief",
                    spheres=(Sphere(self.put(b.mean), (d, d, d), COLOURS["belief_mean"]),),
                    info=(("mean", _nums(b.mean)), ("spread", str(b.spread))),
                )
            )
        if b.particles:
            pts = tuple(self.put(q) for q in b.particles)
            out.append(
                Entity(
                    "whale/particles",
                    WORLD_FRAME,
                    "belief",
                    points=(Points(pts, 0.15 * self.c, COLOURS["belief"]),),
                    info=(("particles", str(len(pts))),),
                )
            )
        return out


# ---------------------------------------------------------------------- vector helpers
def _as_cell(v: Sequence[Any]) -> Cell:
    return (int(v[0]), int(v[1]), int(v[2]))


def _add(a: Vec3, b: Vec3) -> Vec3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _scale(a: Vec3, k: float) -> Vec3:
    return (a[0] * k, a[1] * k, a[2] * k)


def _unit(a: Vec3) -> Vec3:
    n = math.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
    return (0.0, 0.0, 0.0) if n == 0 else (a[0] / n, a[1] / n, a[2] / n)


def _rotation_from_x(d: Vec3) -> tuple[float, float, float, float]:
    """The shortest rotation turning (1, 0, 0) onto the unit vector `d`, as (x, y, z, w)."""
    dx, dy, dz = _unit(d)
    if dx < -0.999999:  # opposite: half a turn about z
        return (0.0, 0.0, 1.0, 0.0)
    # axis = x × d = (0, -dz, dy); w = 1 + x·d, then normalise
    q = (0.0, -dz, dy, 1.0 + dx)
    n = math.sqrt(sum(v * v for v in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _lattice(box: neutral.Box, pitch: float, per_axis: int) -> list[Vec3]:
    """The centres of at most `per_axis` evenly spaced cells along each axis of `box`."""
    first = box.first_cell(pitch)

    def axis(a: int) -> list[float]:
        n = max(1, round(box.size[a] / pitch))
        ks = (
            range(n)
            if n <= per_axis
            else sorted({round((n - 1) * (k + 0.5) / per_axis) for k in range(per_axis)})
        )
        return [first[a] + k * pitch for k in ks]

    return [(x, y, z) for x in axis(0) for y in axis(1) for z in axis(2)]


def _nums(v: Sequence[float]) -> str:
    """[3, 3, 3], [10.5, 10, 5]: a point's coordinates as a list."""
    return "[" + ", ".join(f"{float(x):g}" for x in v) + "]"
