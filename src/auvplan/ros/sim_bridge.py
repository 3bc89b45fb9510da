"""A simulated vehicle for the mission adapter node: the continuous simulator, closed loop
over the node's inputs and plans.

A lab that runs the node (``auvplan ros-adapter``) without a vehicle can fly a mission
against it. :class:`BridgedSimulation` is the in-process simulator (sim/runner.py's
``Simulation`` with ``dynamics: continuous``: the 4-DOF vehicle, its autopilot, the ocean
and the scripted events; sim/continuous.py) whose mission adapter is the node, reached
through a :class:`NodeLink`:

* after every step it sends the vehicle's pose in metres in the node's metric frame
  (``~odom``), and the step's outcome as a drift perception in metres (where the step
  started and ended, and the current felt: the push and strength the continuous status
  monitor measured, sent as its mean drift velocity, push · strength · s / Δt, which the
  node reads back as the same push and strength);
* the cells the vehicle's sonar found blocked, or that it touched, as an obstacle
  perception (the cells' centres in metres), and the capabilities and the speed factor
  (a thruster loss) the scripted events changed (``~faults``);
* whenever the executive needs a plan (the initial plan, then every failure its status
  monitor or capability check flags, exactly as in process) it sends the battery's charge,
  waits until the node has taken every message (``settle``) and asks the node for a plan
  (``~replan``), received on ``~plan``.

A received plan is flown from its waypoints in metres: each becomes the planned step the
executive expects (the map cell that contains the waypoint, the heading nearest its yaw,
the primitive's simple action), which the continuous stepper flies with the autopilot (LOS
goto, station keeping). An infeasible plan (the node's emergency surface) is the adapter's
"no plan", with the node's reason. So the node makes every plan, the executive on the
vehicle runs them, and the outcome and its reason follow the simulator's own rules: the
same as the in-process run's when the node makes the same plans.

The node also replans on its own when a drift, a fault or an obstacle on the path calls
for it (docs/ros.md); the simulated vehicle follows only the plans it asks for, as the
executive does in process, so a plan always answers the vehicle's state at the request.

Pipeline missions only: a whale mission's follow policy is computed by the node but not
published, so there is nothing to fly.

The ROS 1 link is auvplan.ros.wiring.RosNodeLink (rospy); :class:`CoreLink` calls an
:class:`~auvplan.ros.core.AdapterCore` in this process instead (tests; a model for a ROS 2
link). Nothing here imports rospy.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np

from auvplan.adapter.adapter import MissionAdapter, ReplanResult
from auvplan.adapter.record import ReplanRecord
from auvplan.dynamics import Nav
from auvplan.errors import AuvplanError
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Plan, PlannedStep, make_primitive
from auvplan.ros.config import PoseFrame, quaternion_of_yaw
from auvplan.ros.core import AdapterCore
from auvplan.ros.messages import (
    FaultUpdate,
    ObstaclePerception,
    PlanMessage,
    fault_to_json,
    parse_fault,
    parse_perception,
    perception_to_json,
    pose_to_state,
)
from auvplan.sim.continuous import ContinuousStepper
from auvplan.sim.log import RunLog
from auvplan.sim.runner import Simulation
from auvplan.sim.stepper import FiredEvent, StepOutcome
from auvplan.vehicle import VehicleState
from auvplan.world.grid import ACTION_NAMES, Cell
from auvplan.world.model import WorldModel
from auvplan.world.perception import Camera, ImagingSonar

__all__ = ["BridgeError", "BridgedSimulation", "CoreLink", "NodeLink", "plan_from_message"]


class BridgeError(AuvplanError):
    """The simulated vehicle cannot go on with the node: a mission it cannot fly, a frame
    in cells, a node that does not answer in time or rejected a message."""


class NodeLink(Protocol):
    """What the simulated vehicle needs of a mission adapter node."""

    @property
    def frame_id(self) -> str:
        """The node's ``~frame_id`` (metric: poses and perceptions in metres)."""
        ...

    def pose(self, position: list[float], yaw: float) -> None:
        """The vehicle's pose: `position` (m) and `yaw` (rad) in the node's frame."""

    def perception(self, text: str) -> None:
        """One ``~perception`` message (JSON)."""

    def fault(self, text: str) -> None:
        """One ``~faults`` message (JSON)."""

    def settle(self) -> None:
        """Return once the node has taken every message sent (BridgeError if it rejected
        one or did not answer in time)."""

    def initial_plan(self) -> PlanMessage:
        """The node's initial plan (sequence 1)."""
        ...

    def replan(self) -> PlanMessage:
        """Ask the node to replan from the state sent; the plan in force after it (the
        node's emergency surface, unchanged, once it has ordered one)."""
        ...


# ---------------------------------------------------------------------- plans
def _tupled(value: Any) -> Any:
    """JSON arrays back into the tuples a primitive's parameters hold."""
    if isinstance(value, list):
        return tuple(_tupled(v) for v in value)
    if isinstance(value, dict):
        return {k: _tupled(v) for k, v in value.items()}
    return value


def plan_from_message(msg: PlanMessage, frame: PoseFrame) -> Plan:
    """The plan of a feasible ~plan message, its planned steps read from the waypoints in
    metres: the map cell that contains each waypoint's position, the compass heading
    nearest its yaw (both in `frame`, the plan's waypoints frame) and the simple action of
    the primitive's step. BridgeError when the waypoints do not match the steps."""
    by_primitive: dict[int, list[Mapping[str, Any]]] = {}
    for wp in msg.waypoints:
        if wp["yaw"] is not None:  # a planned step's waypoint (the others: a goto's target)
            by_primitive.setdefault(int(wp["primitive"]), []).append(wp)
    prims = []
    for i, d in enumerate(msg.primitives_detail):
        actions = [ACTION_NAMES.index(s["action"]) for s in d["steps"]]
        wps = by_primitive.get(i, [])
        if len(wps) != len(actions):
            raise BridgeError(
                f"plan {msg.seq}: primitive {i} ({d['text']}) has {len(actions)} steps but "
                f"{len(wps)} waypoints"
            )
        steps = [
            PlannedStep(a, frame.cell_of(wp["position"], "waypoint"), frame.heading_of(wp["yaw"]))
            for a, wp in zip(actions, wps, strict=True)
        ]
        prims.append(
            make_primitive(
                d["name"], _tupled(d["params"]), steps or None, d["sensor"], d["closed_loop"]
            )
        )
    return Plan(prims, msg.source)


# ---------------------------------------------------------------------- the adapter
class NodeAdapter(MissionAdapter):
    """The executive's mission adapter, whose pipeline plans come from the node (module
    docstring). What it does not plan (the sensor levels the task's progress reads) stays
    the local adapter's. It also reports the vehicle to the node: `report_step` after
    every step, `report_events` after the events of a step."""

    def __init__(self, mission: Mission, link: NodeLink, seed: int | None = None) -> None:
        super().__init__(mission, seed=mission.spec.seed if seed is None else seed)
        self.link = link
        self.frame = PoseFrame.of(mission, link.frame_id)
        if not self.frame.metric:
            raise BridgeError(
                f"the node's frame {link.frame_id!r} is in cells: the simulated vehicle "
                "speaks metres (start the node with _frame_id:=map, or odom_ned, ...)"
            )
        vehicle = mission.new_vehicle()
        self._caps = dict(vehicle.capabilities)
        self._battery = vehicle.battery_wh
        self._speed = vehicle.speed_factor
        self._blocked = set(mission.new_world_model().blocked)  # charted: the node has them
        self._sent = False  # anything sent yet (the node's initial plan predates it)
        self.model: WorldModel | None = None  # the vehicle's world model (set by the bridge)
        self.plans: list[PlanMessage] = []  # every plan flown, in order

    # ------------------------------------------------------------------ planning
    def replan_pipeline(
        self, model: WorldModel, vehicle: VehicleState, phase: int, cause: str, step: int
    ) -> ReplanResult:
        """The node's plan from the vehicle's state now: the state sent and taken, then
        the initial plan (when nothing was sent before it) or a replan."""
        self._report_model(model)
        if vehicle.battery_wh != self._battery:
            self._fault(FaultUpdate(battery_wh=max(0.0, vehicle.battery_wh)))
            self._battery = vehicle.battery_wh
        self.link.settle()
        msg = self.link.replan() if self._sent or self.plans else self.link.initial_plan()
        self.plans.append(msg)
        record = ReplanRecord(
            cause,
            step,
            msg.seconds,
            msg.n_states,
            msg.algorithm,
            len(msg.primitives),
            msg.feasible,
            msg.iterations,
        )
        if not msg.feasible:  # the node's reason ends with its own cause: the task adds ours
            return ReplanResult(None, record, msg.reason.removesuffix(f" ({msg.cause})"))
        return ReplanResult(plan_from_message(msg, self.frame), record, "", msg.sensor)

    # ------------------------------------------------------------------ reports
    def report_step(self, start: Nav, end: Nav, outcome: StepOutcome) -> None:
        """After a step: the pose, the drift felt over it, new blocked cells; settled."""
        f = self.frame
        self.link.pose(f.point_m((end.x, end.y, end.z), None), f.local_yaw(end.psi))
        pushed, strength = outcome.move.pushed, outcome.push_strength
        speed = strength * f.cell_size_m / self.mission.energy.step_seconds
        current = [0.0, 0.0, 0.0] if pushed is None else [speed * d for d in pushed]
        drift = {
            "type": "drift",
            "origin": f.point_m((start.x, start.y, start.z), None),
            "position": f.point_m((end.x, end.y, end.z), None),
            "current_mps": f.point_m(current, None),
        }
        self.link.perception(json.dumps(drift))
        self._sent = True
        if self.model is not None:
            self._report_model(self.model)
        self.link.settle()  # one step's messages at a time: the node's queues never fill

    def report_events(self, vehicle: VehicleState) -> None:
        """After the events of a step: the capabilities they failed or restored, and the
        speed factor a thruster loss left."""
        for name, ok in vehicle.capabilities.items():
            if self._caps.get(name) != ok:
                self._fault(FaultUpdate(((name, ok),)))
                self._caps[name] = ok
        if vehicle.speed_factor != self._speed:
            self._fault(FaultUpdate(speed_factor=vehicle.speed_factor))
            self._speed = vehicle.speed_factor

    def _report_model(self, model: WorldModel) -> None:
        new = sorted(model.blocked - self._blocked)
        if new:
            text = perception_to_json(ObstaclePerception(tuple(new)), self.frame)
            self.link.perception(text)
            self._blocked.update(new)
            self._sent = True

    def _fault(self, update: FaultUpdate) -> None:
        self.link.fault(fault_to_json(update))
        self._sent = True


class _ReportingStepper:
    """The continuous stepper, reporting each step and each step's events to the node."""

    def __init__(self, inner: ContinuousStepper, adapter: NodeAdapter) -> None:
        self.inner = inner
        self.adapter = adapter
        self.mission = inner.mission
        self.truth = inner.truth

    def fire_events(self, step: int, vehicle: VehicleState) -> list[FiredEvent]:
        fired = self.inner.fire_events(step, vehicle)
        self.adapter.report_events(vehicle)
        return fired

    def move(
        self,
        vehicle: VehicleState,
        action: int,
        step: int,
        rng: np.random.Generator,
        expected: PlannedStep | None = None,
    ) -> StepOutcome:
        start = self.inner.model.nav()
        outcome = self.inner.move(vehicle, action, step, rng, expected)
        self.adapter.report_step(start, self.inner.model.nav(), outcome)
        return outcome

    def sees_target(
        self, camera: Camera, vehicle: VehicleState, target: Cell | None, rng: np.random.Generator
    ) -> bool:
        return self.inner.sees_target(camera, vehicle, target, rng)

    def sonar_contacts(self, sonar: ImagingSonar, vehicle: VehicleState) -> set[Cell]:
        return self.inner.sonar_contacts(sonar, vehicle)

    @property
    def duration_s(self) -> float:
        return self.inner.duration_s

    @property
    def samples(self) -> list[dict[str, Any]]:
        return self.inner.samples


class BridgedSimulation(Simulation):
    """The continuous simulator of `mission` with the node behind `link` as its mission
    adapter (module docstring). Build it, call ``run()``, read the RunLog: its outcome,
    reason and adapter calls are the run's, its plans the node's (``adapter.plans``)."""

    def __init__(self, mission: Mission, link: NodeLink, seed: int | None = None) -> None:
        mission = mission.with_dynamics("continuous")
        if mission.kind != "pipeline_tracking":
            raise BridgeError(
                f"mission {mission.name!r} is {mission.kind}: the simulated vehicle flies "
                "pipeline missions only (a whale's follow policy is not published)"
            )
        self.node_adapter = NodeAdapter(mission, link, seed)
        super().__init__(mission, seed=seed, adapter=self.node_adapter)
        self.node_adapter.model = self.model
        assert isinstance(self.stepper, ContinuousStepper)
        self.stepper = _ReportingStepper(self.stepper, self.node_adapter)


def run_bridged(mission: Mission, link: NodeLink, seed: int | None = None) -> RunLog:
    """Fly `mission` against the node behind `link` to its end; the run log (as
    sim.runner.run_mission's)."""
    sim = BridgedSimulation(mission, link, seed)
    log = sim.run()
    log.scene = sim.final_scene()
    return log


# ---------------------------------------------------------------------- in process
class CoreLink:
    """A :class:`NodeLink` straight onto an AdapterCore in this process, with the messages
    checked by the node's own parsers. It applies the inputs and answers the vehicle's
    requests; the replans the node would make on its own (which the vehicle does not fly)
    are left out."""

    def __init__(self, core: AdapterCore) -> None:
        self.core = core
        self._initial = core.current if core.current is not None else core.initial_plan()

    @property
    def frame_id(self) -> str:
        return self.core.config.frame_id

    def pose(self, position: list[float], yaw: float) -> None:
        c = self.core
        cell, heading = pose_to_state(
            position, quaternion_of_yaw(yaw), c.mission.grid, self.frame_id, self.frame_id,
            "pose", c.frame,
        )  # fmt: skip
        c.apply_pose(cell, heading)

    def perception(self, text: str) -> None:
        c = self.core
        step_s = c.mission.energy.step_seconds
        c.apply_perception(parse_perception(text, c.mission.grid, c.frame, step_s))

    def fault(self, text: str) -> None:
        c = self.core
        c.apply_fault(parse_fault(text, c.capabilities(), c.capacity_wh))

    def settle(self) -> None:
        """Nothing to wait for: every message was applied when it was sent."""

    def initial_plan(self) -> PlanMessage:
        return self._initial

    def replan(self) -> PlanMessage:
        msg = self.core.replan("replan requested")
        current = msg or self.core.current
        assert current is not None
        return current
