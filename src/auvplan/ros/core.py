"""The mission adapter node's core, free of ROS: state, checks and replanning.

:class:`AdapterCore` holds the node's mission, world model, vehicle state, the mission's
task (auvplan.tasks: what differs between kinds of mission) and the
:class:`~auvplan.adapter.adapter.MissionAdapter`. It applies the checked inputs of
auvplan.ros.messages (poses, perceptions, faults), decides which of them call for a replan
(a new obstacle on the planned path, a drift felt, a capability lost or restored, a new
battery charge, a new course of the tracked target) and replans from the current world
model and the latest pose. Nothing here imports rospy (a test checks it), so the same core
can sit under the ROS 1 wiring (auvplan.ros.wiring) or a ROS 2 one.

It shares the executive's logic instead of re-deriving it:

* plans come from the task, as in the executive: the operator's plan or
  ``task.initial_plan`` first, then ``task.recover`` for every replan; once
  ``task.finished`` only ``surface()`` is left. A task that makes no plan after its
  initial one (it does not override ``Task.recover``: whale tracking) keeps the plan in
  force, and a new course of its target gives a new follow policy for it;
* mission progress (the pipeline's phase) is ``task.progress`` after each pose;
* every plan passes the executive's capability check before it is published: each
  primitive's own ``check`` (the capabilities it needs, the battery for its steps, the
  way up and the reserve), as the executive runs it before the primitive starts, with the
  vehicle initialized (the executive puts initializeVehicle first when it is off). A plan
  that fails it is replaced by the emergency surface, with the check's message as reason.

Outputs in metres (config.PoseFrame): the plan's waypoints (messages.waypoints) and the
scene for rviz (:func:`world_markers`: believed currents, known obstacles, the charted
pipeline) as renderer-neutral :class:`MarkerSpec` items that a wiring turns into
visualization_msgs.

Threads: short state updates hold the state lock; a replan holds the replan lock (one at a
time, plans in sequence order) and works on a copy of the world model and vehicle, so
inputs keep flowing while it runs.
"""

from __future__ import annotations

import copy
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

from auvplan.adapter.adapter import MissionAdapter, ReplanRecord
from auvplan.control.surfacing import SurfaceGuide
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Plan, SurfacingGuide, TargetTracker, make_primitive
from auvplan.ros.config import NodeConfig, PoseFrame
from auvplan.ros.messages import (
    DriftPerception,
    FaultUpdate,
    MessageError,
    ObstaclePerception,
    Perception,
    PlanMessage,
    StatusMessage,
    WhalePerception,
    emergency_message,
    plan_message,
)
from auvplan.tasks import Task, make_task
from auvplan.vehicle import Mode, VehicleState
from auvplan.world.grid import HEADING_NAMES, Cell
from auvplan.world.model import WorldModel
from auvplan.world.whale_course import CourseFilter

INPUT_TOPICS = ("~pose", "~odom", "~perception", "~faults")
REASON_CHARS = 200  # the last rejection's reason kept per topic
WARN_BURST = 10  # warnings a topic may log at once ...
WARN_PERIOD_S = 5.0  # ... then one per this period; the rest are counted
MAX_MARKER_CELLS = 100_000  # cells drawn per marker (the rest are left out, and counted)


# ---------------------------------------------------------------------- abuse bounds
class InputStats:
    """Per input topic: messages accepted, rejected, and the last rejection's reason (fixed
    topics, fixed-size reasons: bounded memory whatever arrives). Thread-safe."""

    def __init__(self, topics: Sequence[str] = INPUT_TOPICS) -> None:
        self._lock = threading.Lock()
        self._accepted = dict.fromkeys(topics, 0)
        self._rejected = dict.fromkeys(topics, 0)
        self._last_error = dict.fromkeys(topics, "")
        self.total = 0

    def accepted(self, topic: str) -> None:
        with self._lock:
            self._accepted[topic] += 1
            self.total += 1

    def rejected(self, topic: str, reason: str) -> None:
        with self._lock:
            self._rejected[topic] += 1
            self._last_error[topic] = reason[:REASON_CHARS]
            self.total += 1

    def snapshot(self) -> dict[str, dict[str, Any]]:
        with self._lock:
            return {
                t: {"accepted": n, "rejected": self._rejected[t], "last_error": self._last_error[t]}
                for t, n in self._accepted.items()
            }


class WarnLimiter:
    """A token bucket per key (a topic): `burst` warnings pass at once, then one per `period`
    seconds. :meth:`allow` says whether to log and how many were held back since the last
    one logged. Keys come from a fixed set, so memory stays bounded. Thread-safe."""

    def __init__(
        self,
        burst: int = WARN_BURST,
        period: float = WARN_PERIOD_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.burst, self.period, self.clock = burst, period, clock
        self._lock = threading.Lock()
        self._buckets: dict[str, tuple[float, float, int]] = {}  # tokens, time, held back

    def allow(self, key: str) -> int | None:
        """None: do not log; else the number of warnings held back before this one."""
        now = self.clock()
        with self._lock:
            tokens, then, held = self._buckets.get(key, (float(self.burst), now, 0))
            tokens = min(float(self.burst), tokens + (now - then) / self.period)
            if tokens < 1.0:
                self._buckets[key] = (tokens, now, held + 1)
                return None
            self._buckets[key] = (tokens - 1.0, now, 0)
            return held


# ---------------------------------------------------------------------- the scene, in metres
MarkerKind = Literal["delete_all", "cube_list", "arrow", "line_strip"]


@dataclass(frozen=True)
class MarkerSpec:
    """One rviz marker, renderer-neutral: its namespace and id, its kind, its points in
    metres in the output frame, its scale (a cube's side; an arrow's shaft and head
    diameters and head length; a line's width) and colour (r, g, b, a in [0, 1])."""

    ns: str
    id: int
    kind: MarkerKind
    points: tuple[tuple[float, float, float], ...] = ()
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    text: str = ""


def _points(frame: PoseFrame, cells: Sequence[Cell]) -> tuple[tuple[float, float, float], ...]:
    out = []
    for c in cells:
        x, y, z = frame.position_m(c)
        out.append((x, y, z))
    return tuple(out)


def world_markers(model: WorldModel, frame: PoseFrame) -> list[MarkerSpec]:
    """The world model for rviz, in `frame`'s output frame: a delete_all (the previous
    array's markers go), the known obstacles (ns ``obstacles``: one cube per blocked cell,
    red), each believed current (ns ``currents``, id i: one cube per believed cell, blue,
    more opaque the stronger; ns ``current_arrows``, id i: an arrow from the cells' centroid
    along the flow, one cell long plus up to two more by strength) and the charted pipeline
    (ns ``pipeline``: its waypoints as a line). Each cube list holds at most
    MAX_MARKER_CELLS cells (in the map's order); the text says how many were left out."""
    s = frame.cell_size_m
    out = [MarkerSpec("", 0, "delete_all")]
    blocked = sorted(model.blocked)
    if blocked:
        shown = blocked[:MAX_MARKER_CELLS]
        out.append(
            MarkerSpec(
                "obstacles",
                0,
                "cube_list",
                _points(frame, shown),
                (s, s, s),
                (0.85, 0.1, 0.1, 0.6),
                _left_out(len(blocked), len(shown), "blocked cells"),
            )
        )
    for i, cur in enumerate(model.currents):
        cells = sorted(cur.cells)
        if not cells:
            continue
        strength = max(0.0, min(1.0, float(cur.strength)))
        shown = cells[:MAX_MARKER_CELLS]
        out.append(
            MarkerSpec(
                "currents",
                i,
                "cube_list",
                _points(frame, shown),
                (s, s, s),
                (0.1, 0.35, 0.9, round(0.1 + 0.4 * strength, 4)),
                f"current {list(cur.direction)} strength {strength:.2f}"
                + _left_out(len(cells), len(shown), "cells", ", "),
            )
        )
        n = len(cells)
        centre = tuple(sum(c[k] for c in cells) / n for k in range(3))
        start = frame.position_m(centre)  # type: ignore[arg-type]
        d = frame.direction(cur.direction)
        length = s * (1.0 + 2.0 * strength)
        end = [start[k] + d[k] * length for k in range(3)]
        out.append(
            MarkerSpec(
                "current_arrows",
                i,
                "arrow",
                ((start[0], start[1], start[2]), (end[0], end[1], end[2])),
                (0.15 * s, 0.3 * s, 0.3 * s),
                (0.1, 0.35, 0.9, 1.0),
            )
        )
    if model.pipeline is not None:
        out.append(
            MarkerSpec(
                "pipeline",
                0,
                "line_strip",
                _points(frame, list(model.pipeline.waypoints)),
                (0.2 * s, 0.0, 0.0),
                (0.95, 0.75, 0.1, 1.0),
            )
        )
    return out


def _left_out(total: int, shown: int, what: str, sep: str = "") -> str:
    return "" if total == shown else f"{sep}{total - shown} of {total} {what} not drawn"


# ---------------------------------------------------------------------- the executive's check
class _CheckContext:
    """What a primitive's ``check`` may see (primitives.Context): the mission, the world
    model and the step; the node runs no primitive, so the requests do nothing."""

    def __init__(self, mission: Mission, model: WorldModel, step: int, task: Task) -> None:
        self.mission = mission
        self.model = model
        self.step = step
        self._task = task
        self.surfacing: SurfacingGuide = SurfaceGuide()

    @property
    def tracker(self) -> TargetTracker | None:
        return self._task.tracker

    def fail(self, cause: str, final: bool = False) -> None:
        """Nothing runs here to fail."""

    def note(self, text: str) -> None:
        """No run log to note in."""

    def stop_plan(self) -> None:
        """No plan runs here."""

    def avoid_target(self, vehicle: VehicleState, action: int) -> int:
        return action


def check_plan(
    plan: Plan, vehicle: VehicleState, model: WorldModel, step: int, mission: Mission, task: Task
) -> str | None:
    """The executive's capability check over a whole plan: each primitive's ``check``
    (primitives/base.py), in order, with the vehicle initialized, from where the primitive
    before it planned to end. None when every primitive passes; else the first failure."""
    v = replace(vehicle, capabilities=dict(vehicle.capabilities), mode=Mode.RUNNING)
    ctx = _CheckContext(mission, model, step, task)
    for prim in plan.primitives:
        problem = prim.check(v, ctx)
        if problem is not None:
            return problem
        if prim.steps:
            v.cell, v.heading = prim.steps[-1].cell, prim.steps[-1].heading
    return None


def inspecting_sensor(plan: Plan) -> str | None:
    """The sensor the plan's inspection uses (Primitive.inspects), if any."""
    return next((s for p in plan.primitives if (s := p.inspects()) is not None), None)


# ---------------------------------------------------------------------- the core
@dataclass
class Snapshot:
    model: WorldModel
    vehicle: VehicleState
    phase: int
    step: int
    finished: bool


@dataclass
class _Made:
    """A plan (or None), the adapter's record of the call that made it, and why none."""

    plan: Plan | None
    record: ReplanRecord | None = None
    reason: str = ""


class AdapterCore:
    """The node's state and replanning logic, without ROS.

    `on_plan(message)` is called, under the replan lock, with every plan made (the initial
    one included); `on_status(message)` after each change worth reporting. A wiring
    publishes :meth:`markers` when ``model.version`` has changed.
    """

    def __init__(
        self,
        mission: Mission,
        config: NodeConfig,
        on_plan: Callable[[PlanMessage], None] | None = None,
        on_status: Callable[[StatusMessage], None] | None = None,
    ) -> None:
        self.mission = mission
        self.config = config
        self.frame = PoseFrame.of(mission, config.frame_id)
        self.on_plan = on_plan
        self.on_status = on_status
        self.model = mission.new_world_model()
        self.vehicle = mission.new_vehicle()
        self.adapter = MissionAdapter(mission, seed=mission.spec.seed)
        self.task: Task = make_task(mission, self.adapter, self._record_call)
        self._task_replans = type(self.task).recover is not Task.recover
        self.step = 0
        self.seq = 0
        self.mode = "starting"
        self.emergency = False
        self.plan: Plan | None = None
        self.current: PlanMessage | None = None
        self.last_record: ReplanRecord | None = None
        self._call: ReplanRecord | None = None  # the adapter call of the replan running
        self._course = CourseFilter()
        self._pose_stamp = 0.0  # the newest accepted pose's stamp (0: none yet)
        self.inputs = InputStats()
        self._state = threading.RLock()
        self._replan = threading.Lock()

    # ------------------------------------------------------------------ queries
    @property
    def phase(self) -> int:
        """The mission's progress as its task measures it (0 where the kind has none)."""
        return self.task.phase or 0

    @property
    def n_phases(self) -> int:
        """The phases of the mission's progress: the approach and each pipeline leg."""
        p = self.mission.pipeline
        return 0 if p is None else len(p.segments) + 1

    def capabilities(self) -> list[str]:
        with self._state:
            return sorted(self.vehicle.capabilities)

    @property
    def capacity_wh(self) -> float:
        return self.vehicle.capacity_wh

    def markers(self) -> tuple[int, list[MarkerSpec]]:
        """The world model's version and the model as rviz markers, in metres
        (:func:`world_markers`)."""
        with self._state:
            return self.model.version, world_markers(self.model, self.frame)

    def status(self) -> StatusMessage:
        with self._state:
            cur = self.current
            last = None
            if cur is not None:
                last = {
                    "seq": cur.seq,
                    "cause": cur.cause,
                    "step": cur.step,
                    "feasible": cur.feasible,
                    "reason": cur.reason,
                    "seconds": cur.seconds,
                    "latency_s": cur.latency_s,
                    "within_budget": cur.within_budget,
                    "n_states": cur.n_states,
                    "algorithm": cur.algorithm,
                    "iterations": cur.iterations,
                }
            v = self.vehicle
            return StatusMessage(
                mission=self.mission.name,
                mode=self.mode,
                phase=self.phase,
                n_phases=self.n_phases,
                step=self.step,
                cell=list(v.cell),
                heading=HEADING_NAMES[v.heading],
                battery_wh=round(v.battery_wh, 3),
                failed_capabilities=v.failed_capabilities(),
                emergency=self.emergency,
                plan_seq=self.seq,
                last_replan=last,
                world_model_version=self.model.version,
                latency_budget_s=self.config.latency_budget_s,
                frame_id=self.config.frame_id,
                blocked_cells=len(self.model.blocked),
                inputs=self.inputs.snapshot(),
                position_m=self.frame.position_m(v.cell),
                output_frame=self.frame.output_frame,
            )

    def _publish_status(self) -> None:
        if self.on_status is not None:
            self.on_status(self.status())

    # ------------------------------------------------------------------ inputs
    def apply_pose(self, cell: Cell, heading: int, stamp: float = 0.0, where: str = "pose") -> bool:
        """The vehicle's latest pose; True when the mission phase advanced. Never replans.
        A pose stamped (stamp > 0) before the newest stamped pose is out of order: a
        MessageError, and nothing changes."""
        with self._state:
            if 0 < stamp < self._pose_stamp:
                raise MessageError(
                    f"{where}: stamp {stamp:.3f} is older than the newest pose's "
                    f"{self._pose_stamp:.3f} (out of order)"
                )
            self._pose_stamp = max(self._pose_stamp, stamp)
            if cell != self.vehicle.cell:
                self.step += 1
            self.vehicle.cell, self.vehicle.heading = cell, heading
            return self._progress()

    def _progress(self) -> bool:
        """The task's progress after the vehicle moved; True when its phase changed."""
        old = self.task.phase
        self.task.progress(self.vehicle, None)
        return self.task.phase != old

    def apply_perception(self, p: Perception) -> str | None:
        """Update the world model; the cause of a replan, or None when none is needed."""
        with self._state:
            if isinstance(p, ObstaclePerception):
                return self._obstacle(p)
            if isinstance(p, DriftPerception):
                return self._drift(p)
            return self._whale(p)

    def _obstacle(self, p: ObstaclePerception) -> str | None:
        new = set(p.cells) - self.model.blocked
        self.model.add_blocked(new)
        if not new or not self._task_replans:
            return None
        on_path = self._on_path(new)
        if not on_path:
            return None
        return (
            f"obstacle detected on the planned path: {len(new)} new blocked cells, "
            f"{len(on_path)} on the plan (first {list(min(on_path))})"
        )

    def _drift(self, p: DriftPerception) -> str | None:
        self.model.feel_current(p.origin, p.cell, p.direction, p.strength)
        moved = p.cell != self.vehicle.cell
        self.vehicle.cell = p.cell
        if moved:
            self.step += 1
        self._progress()
        if p.direction is None or not self._task_replans:
            return None
        return (
            f"deviation: drift {list(p.direction)} felt on the step from "
            f"{list(p.origin)}, vehicle at {list(p.cell)}"
        )

    def _whale(self, p: WhalePerception) -> str | None:
        step = self.step if p.step is None else p.step
        track = self.model.whale
        if track is not None and step < track.step:
            raise MessageError(
                f"perception whale: step {step} is before the last sighting's step "
                f"{track.step} (out of order)"
            )
        self.step = max(self.step, step)
        self.model.see_whale(p.cell, step)
        if self.task.tracker is None or self.model.whale is None:
            return None  # the mission tracks no target
        first = self._course.course is None
        course = self._course.update(self.model.whale.velocity, step)
        if course is None:
            return None
        if first:
            return f"whale perceived at {list(p.cell)}: follow policy"
        return f"whale course estimate changed to {course.describe()}"

    def apply_fault(self, f: FaultUpdate) -> str | None:
        """Update the vehicle's health; the cause of a replan, or None if nothing changed."""
        causes: list[str] = []
        with self._state:
            for name, ok in f.capabilities:
                if self.vehicle.capabilities.get(name) != ok:
                    self.vehicle.capabilities[name] = ok
                    causes.append(f"{name} {'restored' if ok else 'failed'}")
            if f.battery_wh is not None and f.battery_wh != self.vehicle.battery_wh:
                self.vehicle.battery_wh = f.battery_wh
                causes.append(f"battery at {f.battery_wh:.1f} Wh")
            if f.speed_factor is not None and f.speed_factor != self.vehicle.speed_factor:
                self.vehicle.speed_factor = f.speed_factor
                causes.append(f"the thrusters left give {f.speed_factor:.0%} of the cruise speed")
        return "; ".join(causes) or None

    def _on_path(self, cells: set[Cell]) -> set[Cell]:
        """The cells of `cells` on the rest of the current plan (every one of them when the
        plan has no planned steps to compare against)."""
        steps = [s for p in (self.plan.primitives if self.plan else []) for s in p.steps or []]
        if not steps:
            return set(cells)
        here = [i for i, s in enumerate(steps) if s.cell == self.vehicle.cell]
        rest = steps[here[-1] + 1 :] if here else steps
        return cells & {s.cell for s in rest}

    # ------------------------------------------------------------------ planning
    def _record_call(self, record: ReplanRecord, kind: str) -> None:
        """The task's adapter calls (tasks/base.py RecordCall)."""
        self._call = record

    def initial_plan(self, received: float | None = None) -> PlanMessage:
        msg = self.replan("initial plan", received, initial=True)
        assert msg is not None
        return msg

    def replan(
        self, cause: str, received: float | None = None, initial: bool = False
    ) -> PlanMessage | None:
        """Replan from the current state and publish the plan; None, without replanning,
        once an emergency surface has been ordered."""
        received = time.monotonic() if received is None else received
        with self._replan:
            with self._state:
                if self.emergency:
                    return None
                snap = Snapshot(
                    copy.deepcopy(self.model),
                    copy.deepcopy(self.vehicle),
                    self.phase,
                    self.step,
                    self.task.finished,
                )
                mode_before, self.mode = self.mode, "planning"
            try:
                made = self._make_plan(snap, cause, initial)
                problem = None
                if made.plan is not None:
                    problem = check_plan(
                        made.plan, snap.vehicle, snap.model, snap.step, self.mission, self.task
                    )
            except BaseException:
                with self._state:
                    self.mode = mode_before
                raise
            latency = time.monotonic() - received
            extra: dict[str, Any] = {
                "phase": snap.phase,
                "latency_s": round(latency, 6),
                "within_budget": latency <= self.config.latency_budget_s,
                "mission": self.mission.name,
                "frame_id": self.config.frame_id,
                "frame": self.frame,
            }
            with self._state:
                self.seq += 1
                if made.plan is None or problem is not None:
                    reason = problem or made.reason
                    msg = emergency_message(
                        self.seq, cause, snap.step, reason, made.record, **extra
                    )
                    self.emergency, self.mode = True, "emergency"
                    self.plan = Plan([make_primitive("emergencySurface")], "executive")
                else:
                    msg = plan_message(
                        made.plan,
                        self.seq,
                        cause,
                        snap.step,
                        record=made.record,
                        sensor=inspecting_sensor(made.plan),
                        **extra,
                    )
                    self.mode = "done" if snap.finished else "ready"
                    self.plan = made.plan
                self.current = msg
                if made.record is not None:
                    self.last_record = made.record
            if self.on_plan is not None:
                self.on_plan(msg)
            self._publish_status()
            return msg

    def _make_plan(self, snap: Snapshot, cause: str, initial: bool) -> _Made:
        """The plan as the executive would have it: the operator's plan or the task's
        initial plan; after that, surface() once the task is finished, else the task's
        recovery (or, for a task that makes no new plans, the plan in force with a new
        follow policy for the target's course)."""
        self._call = None
        if initial:
            plan = self.mission.operator_plan()
            if plan is not None:
                return _Made(plan)
            made = self.task.initial_plan(snap.vehicle, snap.model, snap.step)
            return _Made(made.plan, self._call, made.reason)
        if snap.finished:
            return _Made(Plan([make_primitive("surface")], source="adapter"))
        if self._task_replans:
            made = self.task.recover(cause, snap.vehicle, snap.model, snap.step)
            return _Made(made.plan, self._call, made.reason)
        plan = self.plan if self.plan is not None else Plan([])
        record = None
        course = self._course.course
        if snap.model.whale is not None and course is not None:
            if check_plan(plan, snap.vehicle, snap.model, snap.step, self.mission, self.task):
                return _Made(plan)  # fails the check: no policy to compute
            _, record = self.adapter.whale_policy(course, cause, snap.step)
        return _Made(plan, record)
