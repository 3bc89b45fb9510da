"""The mission adapter as a ROS 1 node (thesis 2.3.1: LUMA's software runs on ROS).

Two layers:

- :class:`AdapterCore`, pure Python: the node's mission, world model, vehicle state and
  :class:`~auvplan.adapter.adapter.MissionAdapter`. It applies the checked inputs of
  auvplan.ros.messages (pose, perceptions, faults), decides which of them call for a replan
  (a new obstacle on the planned path, a drift felt, a capability lost or restored, a new
  battery charge, a new whale course) and replans from the current world model and the
  latest pose. Testable without ROS.
- :class:`AdapterNode`: the rospy wiring of the topics and the ~replan service around one
  core. rospy is imported only by :func:`load_ros`, so importing this module, and
  `auvplan --help`, work on machines without ROS.

Threads: rospy runs each subscription and the service in its own thread. Short state
updates hold the core's state lock; a replan holds the replan lock (one replan at a time,
plans published in sequence order) and works on a copy of the state, so poses keep flowing
while it runs. The node starts no thread of its own: the main thread only waits for a signal
and publishes the ~status that counted inputs left pending (:meth:`AdapterNode.tick`).

Abuse: a callback never raises. Every message is checked whole by its topic's schema
(auvplan.ros.messages) before anything is applied; a rejected one is counted per topic
(~status `inputs`) and reported by a warning limited per topic (:class:`WarnLimiter`). A
message costs bounded time and memory: texts, arrays and numbers have limits, rospy's
queues have fixed sizes, and the node keeps no per-message record. The reference is
docs/ros.md.
"""

from __future__ import annotations

import contextlib
import copy
import json
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, get_args

from auvplan.adapter.adapter import MissionAdapter, ReplanRecord
from auvplan.adapter.pipeline import advance_phase
from auvplan.errors import AuvplanError
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.primitives import Plan, make_primitive
from auvplan.mission.schema import Algorithm
from auvplan.ros.messages import (
    DriftPerception,
    FaultUpdate,
    MessageError,
    ObstaclePerception,
    Perception,
    PlanMessage,
    StatusMessage,
    WhalePerception,
    check_stamp,
    emergency_message,
    next_primitive_message,
    parse_fault,
    parse_perception,
    plan_message,
    pose_to_state,
    show,
)
from auvplan.vehicle import VehicleState
from auvplan.world.grid import HEADING_NAMES, Cell
from auvplan.world.model import WorldModel
from auvplan.world.whale_course import CourseFilter

NODE_NAME = "auvplan_adapter"
DEBIAN_PACKAGES = (
    "ros-core",
    "python3-rospy",
    "python3-std-msgs",
    "python3-geometry-msgs",
    "python3-nav-msgs",
    "python3-std-srvs",
)
ALGORITHMS: tuple[str, ...] = get_args(Algorithm)
DEFAULT_LATENCY_BUDGET_S = 1.0
DEFAULT_FRAME_ID = "grid"
STATUS_PERIOD_S = 1.0  # inputs that change no plan publish ~status at most this often
WARN_BURST = 10  # warnings a topic may log at once ...
WARN_PERIOD_S = 5.0  # ... then one per this period; the rest are counted
INPUT_TOPICS = ("~pose", "~odom", "~perception", "~faults")
QUEUE_SIZE = 100  # rospy's inbound queue of each input topic (messages beyond are dropped)
REASON_CHARS = 200  # the last rejection's reason kept per topic


class RosUnavailable(AuvplanError):
    """rospy or a message package is missing from this Python."""


def ros_missing_message(what: str) -> str:
    return (
        f"ROS 1 is not available to {sys.executable} ({what}). Install Debian's ROS 1 "
        f"packages (apt-get install {' '.join(DEBIAN_PACKAGES)}) and run auvplan with "
        "Debian's Python, e.g. from a venv made with "
        "`/usr/bin/python3 -m venv --system-site-packages`."
    )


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


# ---------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class NodeConfig:
    """The node's parameters (private ~ namespace of the parameter server)."""

    mission: str
    algorithm: str | None = None
    latency_budget_s: float = DEFAULT_LATENCY_BUDGET_S
    frame_id: str = DEFAULT_FRAME_ID


def check_config(raw: dict[str, Any]) -> NodeConfig:
    """A NodeConfig from raw parameter values; AuvplanError naming the bad parameter."""
    mission = raw.get("mission")
    if mission is None or (isinstance(mission, str) and not mission.strip()):
        raise AuvplanError(
            "no mission: set the ~mission parameter (_mission:=NAME_OR_FILE) or pass --mission"
        )
    if isinstance(mission, bool) or not isinstance(mission, str | int | float):
        raise AuvplanError(f"~mission must be a scenario name or a file path, got {mission!r}")
    algorithm = raw.get("algorithm")
    if algorithm is not None and algorithm != "" and algorithm not in ALGORITHMS:
        raise AuvplanError(
            f"~algorithm: unknown algorithm {algorithm!r} (expected one of {', '.join(ALGORITHMS)})"
        )
    budget = raw.get("latency_budget_s", DEFAULT_LATENCY_BUDGET_S)
    if isinstance(budget, bool) or not isinstance(budget, int | float) or not budget > 0:
        raise AuvplanError(f"~latency_budget_s must be a number > 0, got {budget!r}")
    frame = raw.get("frame_id", DEFAULT_FRAME_ID)
    if not isinstance(frame, str):
        raise AuvplanError(f"~frame_id must be a string, got {frame!r}")
    return NodeConfig(str(mission), algorithm or None, float(budget), frame)


def configured_mission(config: NodeConfig) -> Mission:
    """The mission of ~mission, with ~algorithm (if set) as the adapter's algorithm."""
    mission = load_mission(config.mission)
    if config.algorithm and config.algorithm != mission.spec.adapter.algorithm:
        adapter = mission.spec.adapter.model_copy(update={"algorithm": config.algorithm})
        mission = Mission(mission.spec.model_copy(update={"adapter": adapter}), mission.source)
    return mission


# ---------------------------------------------------------------------- the core
@dataclass
class Snapshot:
    model: WorldModel
    vehicle: VehicleState
    phase: int
    step: int


class AdapterCore:
    """The node's state and replanning logic, without ROS.

    `on_plan(message)` is called, under the replan lock, with every plan made (the initial
    one included); `on_status(message)` after each change worth reporting.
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
        self.on_plan = on_plan
        self.on_status = on_status
        self.model = mission.new_world_model()
        self.vehicle = mission.new_vehicle()
        self.adapter = MissionAdapter(mission, seed=mission.spec.seed)
        self.phase = 0
        self.step = 0
        self.seq = 0
        self.mode = "starting"
        self.emergency = False
        self.plan: Plan | None = None
        self.current: PlanMessage | None = None
        self.last_record: ReplanRecord | None = None
        self._base_plan = mission.operator_plan() or self._default_plan()
        self._course = CourseFilter()
        self._pose_stamp = 0.0  # the newest accepted pose's stamp (0: none yet)
        self.inputs = InputStats()
        self._state = threading.RLock()
        self._replan = threading.Lock()

    # ------------------------------------------------------------------ queries
    @property
    def is_pipeline(self) -> bool:
        return self.mission.pipeline is not None

    @property
    def n_phases(self) -> int:
        p = self.mission.pipeline
        return 0 if p is None else len(p.segments) + 1

    @property
    def pipeline_done(self) -> bool:
        return self.is_pipeline and self.phase >= self.n_phases

    def capabilities(self) -> list[str]:
        with self._state:
            return sorted(self.vehicle.capabilities)

    @property
    def capacity_wh(self) -> float:
        return self.vehicle.capacity_wh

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
            return self._advance_phase()

    def _advance_phase(self) -> bool:
        pipeline = self.mission.pipeline
        if pipeline is None:
            return False
        levels = self.adapter.sensor_levels(self.vehicle)
        view = levels.view if levels is not None else -1
        old = self.phase
        self.phase = advance_phase(pipeline, self.phase, self.vehicle.cell, view)
        return self.phase != old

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
        if not new or not self.is_pipeline:
            return None
        on_path = self._on_path(new)
        if not on_path:
            return None
        return (
            f"obstacle detected on the planned path: {len(new)} new blocked cells, "
            f"{len(on_path)} on the plan (first {list(min(on_path))})"
        )

    def _drift(self, p: DriftPerception) -> str | None:
        self.model.feel_current(p.origin, p.cell, p.direction)
        moved = p.cell != self.vehicle.cell
        self.vehicle.cell = p.cell
        if moved:
            self.step += 1
        self._advance_phase()
        if p.direction is None or not self.is_pipeline:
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
        if self.mission.kind != "whale_tracking" or self.model.whale is None:
            return None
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
    def _default_plan(self) -> Plan | None:
        if self.mission.kind != "whale_tracking":
            return None
        from auvplan.executive import Executive

        ex = Executive(self.mission, self.adapter, True)
        ex.initial_plan(self.mission.new_vehicle(), self.mission.new_world_model(), 0)
        return ex.plan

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
                    copy.deepcopy(self.model), copy.deepcopy(self.vehicle), self.phase, self.step
                )
                mode_before, self.mode = self.mode, "planning"
            try:
                plan, record, reason, sensor = self._make_plan(snap, cause, initial)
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
            }
            with self._state:
                self.seq += 1
                if plan is None:
                    msg = emergency_message(self.seq, cause, snap.step, reason, record, **extra)
                    self.emergency, self.mode = True, "emergency"
                    self.plan = Plan([make_primitive("emergencySurface")], "executive")
                else:
                    msg = plan_message(
                        plan, self.seq, cause, snap.step, record=record, sensor=sensor, **extra
                    )
                    done = self.is_pipeline and snap.phase >= self.n_phases
                    self.mode = "done" if done else "ready"
                    self.plan = plan
                self.current = msg
                if record is not None:
                    self.last_record = record
            if self.on_plan is not None:
                self.on_plan(msg)
            self._publish_status()
            return msg

    def _make_plan(
        self, snap: Snapshot, cause: str, initial: bool
    ) -> tuple[Plan | None, ReplanRecord | None, str, str | None]:
        """(plan or None, the adapter's record, the reason there is no plan, sensor)."""
        v = snap.vehicle
        record: ReplanRecord | None = None
        sensor: str | None = None
        base = self._base_plan
        plan: Plan
        if initial and base is not None and self.is_pipeline:
            plan = base  # the operator's plan
        elif self.is_pipeline:
            p = self.mission.pipeline
            assert p is not None
            if snap.phase > len(p.segments):
                plan = Plan([make_primitive("surface")], source="adapter")
            else:
                r = self.adapter.replan_pipeline(snap.model, v, snap.phase, cause, snap.step)
                record, sensor = r.record, r.sensor
                if r.plan is None:
                    return None, record, r.reason, None
                plan = r.plan
        else:
            if base is None:
                return None, None, f"no plan for a {self.mission.kind} mission", None
            plan = base
            course = self._course.course
            if snap.model.whale is not None and course is not None and v.has("camera"):
                _, record = self.adapter.whale_policy(course, cause, snap.step)
        missing = sorted({c for prim in plan.primitives for c in prim.needs if not v.has(c)})
        if missing:
            return None, record, f"the plan needs {', '.join(missing)}, failed", None
        return plan, record, "", sensor


# ---------------------------------------------------------------------- ROS wiring
@dataclass
class Ros:
    """rospy and the message classes the node uses."""

    rospy: Any
    String: Any
    PoseStamped: Any
    Odometry: Any
    Trigger: Any
    TriggerResponse: Any


def load_ros() -> Ros:
    """Import rospy and the message packages; RosUnavailable saying what to install."""
    try:
        import rospy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from std_msgs.msg import String
        from std_srvs.srv import Trigger, TriggerResponse
    except ImportError as exc:
        raise RosUnavailable(ros_missing_message(f"cannot import {exc.name or exc}")) from None
    return Ros(rospy, String, PoseStamped, Odometry, Trigger, TriggerResponse)


class AdapterNode:
    """The ROS interface of one AdapterCore (topics and service: docs/ros.md)."""

    def __init__(self, core: AdapterCore, ros: Ros) -> None:
        self.core = core
        self.ros = ros
        self.rospy = ros.rospy
        self._last_status = 0.0
        self._status_total = -1  # core.inputs.total when ~status was last published
        self._status_lock = threading.Lock()  # statuses go out in the order they are made
        self.limiter = WarnLimiter()
        core.on_plan = self._publish_plan
        core.on_status = self._publish_status
        rp = self.rospy
        self.pub_plan = rp.Publisher("~plan", ros.String, queue_size=10, latch=True)
        self.pub_next = rp.Publisher("~next_primitive", ros.String, queue_size=10, latch=True)
        self.pub_status = rp.Publisher("~status", ros.String, queue_size=10, latch=True)
        self.subscribers: list[Any] = []
        self.service: Any = None

    def start(self) -> PlanMessage:
        """Publish the initial plan, then listen to the input topics and the service."""
        self._publish_status()
        msg = self.core.initial_plan()
        rp, ros = self.rospy, self.ros
        self.subscribers = [
            rp.Subscriber(f"~{topic[1:]}", kind, callback, queue_size=QUEUE_SIZE)
            for topic, kind, callback in (
                ("~pose", ros.PoseStamped, self._on_pose),
                ("~odom", ros.Odometry, self._on_odom),
                ("~perception", ros.String, self._on_perception),
                ("~faults", ros.String, self._on_faults),
            )
        ]
        self.service = rp.Service("~replan", ros.Trigger, self._on_replan)
        return msg

    def tick(self) -> None:
        """The main thread's periodic call: publish ~status when inputs were handled since the
        last one (poses, rejected messages) and it is STATUS_PERIOD_S old. Never raises."""
        try:
            if self.core.inputs.total == self._status_total:
                return
            if time.monotonic() - self._last_status >= STATUS_PERIOD_S:
                self._publish_status()
        except Exception:
            self._warn("~status", "cannot publish ~status", traceback.format_exc())

    # ------------------------------------------------------------------ outputs
    def _publish_plan(self, msg: PlanMessage) -> None:
        rp = self.rospy
        if rp.is_shutdown():
            return
        self.pub_plan.publish(self.ros.String(data=msg.to_json()))
        self.pub_next.publish(self.ros.String(data=json.dumps(next_primitive_message(msg))))
        if msg.feasible:
            rp.loginfo(f"published {msg.summary()} ({msg.seconds:.3f} s, {msg.n_states} states)")
        else:
            rp.logwarn(f"published {msg.summary()}")
        if not msg.within_budget:
            rp.logwarn(
                f"plan {msg.seq} took {msg.latency_s:.3f} s from its cause to publication, over "
                f"the latency budget of {self.core.config.latency_budget_s} s"
            )

    def _publish_status(self, _status: StatusMessage | None = None) -> None:
        """Publish the core's status as it is now (the one passed in may be older)."""
        if self.rospy.is_shutdown():
            return
        with self._status_lock:
            total = self.core.inputs.total
            status = self.core.status()
            self._last_status = time.monotonic()
            self._status_total = total
            self.pub_status.publish(self.ros.String(data=status.to_json()))

    # ------------------------------------------------------------------ inputs
    def _accept(self, topic: str, apply: Callable[[], str | None]) -> tuple[bool, str | None]:
        """Check and apply one message: (accepted, what it calls for). A rejected message is
        counted and warned about (rate-limited); nothing escapes to rospy."""
        try:
            cause = apply()
        except MessageError as exc:
            self._reject(topic, str(exc))
            return False, None
        except Exception as exc:  # a bug, not the sender's fault: the same, with the traceback
            self._reject(topic, f"{type(exc).__name__}: {show(str(exc))}", traceback.format_exc())
            return False, None
        self.core.inputs.accepted(topic)
        return True, cause

    def _reject(self, topic: str, reason: str, trace: str = "") -> None:
        self.core.inputs.rejected(topic, reason)
        self._warn(topic, f"ignored a {topic} message: {reason}", trace)

    def _warn(self, key: str, text: str, trace: str = "") -> None:
        """Log `text` (with a traceback: as an error) unless `key` has used up its warnings
        (WarnLimiter); the one logged after a pause says how many were held back."""
        held = self.limiter.allow(key)
        if held is None:
            return
        if held:
            text += f" ({held} more {key} warnings held back since the last one)"
        if trace:
            self.rospy.logerr(f"{text}\n{trace}")
        else:
            self.rospy.logwarn(text)

    def _pose(self, topic: str, header: Any, pose: Any) -> str | None:
        where = topic[1:]
        p, o = pose.position, pose.orientation
        cell, heading = pose_to_state(
            (p.x, p.y, p.z),
            (o.x, o.y, o.z, o.w),
            self.core.mission.grid,
            header.frame_id,
            self.core.config.frame_id,
            where,
        )
        stamp = check_stamp(header.stamp.to_sec(), self.rospy.get_time(), where)
        return "phase" if self.core.apply_pose(cell, heading, stamp, where) else None

    def _on_pose(self, msg: Any) -> None:
        self._pose_message("~pose", msg.header, msg.pose)

    def _on_odom(self, msg: Any) -> None:
        self._pose_message("~odom", msg.header, msg.pose.pose)

    def _pose_message(self, topic: str, header: Any, pose: Any) -> None:
        _, phase = self._accept(topic, lambda: self._pose(topic, header, pose))
        if phase:  # other poses: ~status from tick(), at most once per STATUS_PERIOD_S
            self._publish_status()

    def _on_perception(self, msg: Any) -> None:
        received = time.monotonic()

        def apply() -> str | None:
            return self.core.apply_perception(parse_perception(msg.data, self.core.mission.grid))

        ok, cause = self._accept("~perception", apply)
        if ok:
            self._event("~perception", cause, received)

    def _on_faults(self, msg: Any) -> None:
        received = time.monotonic()
        core = self.core

        def apply() -> str | None:
            return core.apply_fault(parse_fault(msg.data, core.capabilities(), core.capacity_wh))

        ok, cause = self._accept("~faults", apply)
        if ok and cause is None:
            self._info("~faults", f"fault message changes nothing: {show(msg.data, 200)}")
        if ok:
            self._event("~faults", cause, received)

    def _info(self, topic: str, text: str) -> None:
        if self.limiter.allow(f"{topic} info") is not None:
            self.rospy.loginfo(text)

    def _event(self, topic: str, cause: str | None, received: float) -> None:
        """After an accepted perception or fault: replan for its cause, or publish ~status."""
        try:
            if cause is None:
                self._publish_status()
            elif self.core.replan(cause, received) is None:
                self._info(topic, f"emergency surface ordered: not replanning for '{cause}'")
                self._publish_status()
        except Exception:
            self._warn(topic, f"replan for a {topic} message failed", traceback.format_exc())

    def _on_replan(self, _request: Any) -> Any:
        resp = self.ros.TriggerResponse
        try:
            msg = self.core.replan("replan requested")
        except Exception as exc:
            self.rospy.logerr(f"~replan failed:\n{traceback.format_exc()}")
            return resp(success=False, message=f"replan failed: {exc}")
        if msg is None:
            cur = self.core.current
            why = cur.reason if cur is not None else ""
            return resp(success=False, message=f"emergency surface ordered ({why}): not replanning")
        return resp(success=msg.feasible, message=msg.summary())


# ---------------------------------------------------------------------- entry point
def read_params(rospy: Any, mission: str | None) -> NodeConfig:
    """The node's configuration from its private parameters; --mission sets ~mission when
    the parameter server has none. The effective values are written back."""
    if mission is not None and not rospy.has_param("~mission"):
        rospy.set_param("~mission", mission)
    raw = {
        k: rospy.get_param(f"~{k}")
        for k in ("mission", "algorithm", "latency_budget_s", "frame_id")
        if rospy.has_param(f"~{k}")
    }
    return check_config(raw)


def _fail(message: str, rospy: Any = None) -> int:
    if rospy is not None:
        rospy.logfatal(message)
    else:
        sys.stderr.write(f"auvplan: error: {message}\n")
        sys.stderr.flush()
    return 2


class SignalStop:
    """SIGINT and SIGTERM handling that cannot deadlock rospy.

    rospy's own handler runs the node's shutdown (XML-RPC calls to the master) inside the
    signal handler; when the signal lands while the main thread is itself in an XML-RPC
    call (publishing a latched topic, logging to /rosout, registering a topic) both wait on
    the same connection and the node hangs. So rospy's handlers are disabled and this one
    only records the signal: the main thread shuts rospy down when it next looks, within
    POLL_S. In the pure computation of start-up (loading the mission, compiling the solver's
    kernels), where no rospy call is in flight, it interrupts at once.
    """

    POLL_S = 0.1

    def __init__(self) -> None:
        self.signum: int | None = None
        self._interruptible = False
        self._old: dict[int, Any] = {}

    def install(self) -> None:
        if threading.current_thread() is not threading.main_thread():
            return  # signals go to the main thread's owner
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handler)

    def restore(self) -> None:
        for sig, old in self._old.items():
            signal.signal(sig, old)
        self._old.clear()

    def _handler(self, signum: int, _frame: Any) -> None:
        self.signum = signum
        if self._interruptible:
            self._interruptible = False
            raise KeyboardInterrupt

    @contextlib.contextmanager
    def interruptible(self) -> Iterator[None]:
        if self.signum is not None:
            raise KeyboardInterrupt
        self._interruptible = True
        try:
            yield
        finally:
            self._interruptible = False

    @property
    def requested(self) -> bool:
        return self.signum is not None


def run_node(
    mission: str | None = None,
    ros_args: Sequence[str] = (),
    node_name: str = NODE_NAME,
) -> int:
    """Run the node until SIGINT, SIGTERM or ROS shuts it down: exit code 0; 2 when ROS,
    the master or the configuration is missing or wrong (the message says which)."""
    stop = SignalStop()
    stop.install()
    try:
        return _run(stop, mission, ros_args, node_name)
    finally:
        stop.restore()


def _run(stop: SignalStop, mission: str | None, ros_args: Sequence[str], node_name: str) -> int:
    try:
        ros = load_ros()
    except RosUnavailable as exc:
        return _fail(str(exc))
    rospy = ros.rospy
    import rosgraph

    if not rosgraph.is_master_online():
        uri = rosgraph.get_master_uri()
        return _fail(f"no ROS master at {uri}: start roscore, or set ROS_MASTER_URI")
    argv = [sys.argv[0] if sys.argv else "auvplan", *ros_args]

    def shutdown() -> int:
        if not rospy.is_shutdown():
            name = signal.Signals(stop.signum).name if stop.signum is not None else "request"
            rospy.signal_shutdown(name)
        return 0

    try:
        try:
            rospy.init_node(node_name, argv=argv, disable_signals=True)
        except rospy.exceptions.ROSInitException as exc:
            return shutdown() if stop.requested else _fail(f"rospy.init_node failed: {exc}")
        config = read_params(rospy, mission)
        rospy.set_param("~latency_budget_s", config.latency_budget_s)
        rospy.set_param("~frame_id", config.frame_id)
        with stop.interruptible():
            core_mission = configured_mission(config)
            core = AdapterCore(core_mission, config)
        rospy.set_param("~algorithm", core_mission.spec.adapter.algorithm)
        if stop.requested:
            return shutdown()
        node = AdapterNode(core, ros)
        first = node.start()
        rospy.loginfo(
            f"mission adapter ready: mission {core_mission.name}, algorithm "
            f"{core_mission.spec.adapter.algorithm}, initial plan {first.seq}"
        )
        while not stop.requested and not rospy.is_shutdown():
            time.sleep(stop.POLL_S)
            node.tick()
        return shutdown()
    except KeyboardInterrupt:
        return shutdown()
    except AuvplanError as exc:
        code = _fail(str(exc), rospy)
        shutdown()
        return code
    except Exception:
        if rospy.is_shutdown() or stop.requested:
            return shutdown()
        raise
