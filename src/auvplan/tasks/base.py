"""What a mission kind is to the executive and the simulator: a task object.

A task (one class a mission kind, in :data:`auvplan.tasks.TASKS`) owns what differs between
kinds of mission, so that neither the executive nor the simulator asks which kind it runs:

``initial_plan(vehicle, model, step)``
    the plan when the mission file says ``plan: auto``;
``recover(cause, vehicle, model, step)``
    a new plan after a failure, with the replanner on, or None and the reason (then the
    executive surfaces in an emergency);
``progress(vehicle, primitive)``
    after every step: the mission's progress (the pipeline's phase, the cells inspected);
``finished``, ``finished_text``
    nothing is left to do but surface, and those words for the run log;
``phase``
    the progress the run log records each step (None where the kind has none);
``observed(model, step, seen)``
    the camera looked for the target (and `seen`: perceived it) and the world model took
    the observation in;
``outcome(log, timed_out)``, ``summarize(log, truth)``
    how the run went, when the executive did not decide it (an emergency, a failure),
    and the kind's section of the run log (``pipeline``, ``whale``), from the run log and,
    for the facts only the simulator knows, the ground truth.

Every call of the mission adapter a task makes is recorded through ``record(record,
kind)``, kind ``"initial"`` for the call that made the first plan (or the first policy) and
``"replan"`` for every later one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.record import ReplanRecord
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Plan, Primitive, TargetTracker
from auvplan.vehicle import VehicleState
from auvplan.world.model import WorldModel

if TYPE_CHECKING:
    from auvplan.sim.log import RunLog
    from auvplan.world.truth import WorldTruth

RecordCall = Callable[[ReplanRecord, str], None]
"""Records one adapter call with its kind, "initial" or "replan"."""


@dataclass
class TaskPlan:
    """A plan, or None and the reason no plan can achieve the mission."""

    plan: Plan | None
    reason: str = ""


class Task:
    """The part of a mission that depends on its kind (module docstring)."""

    kind: ClassVar[str] = ""
    finished_text: ClassVar[str] = "the task is done"

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: RecordCall) -> None:
        self.mission = mission
        self.adapter = adapter
        self.record = record
        self.tracker: TargetTracker | None = None

    def initial_plan(self, vehicle: VehicleState, model: WorldModel, step: int) -> TaskPlan:
        raise NotImplementedError

    def recover(self, cause: str, vehicle: VehicleState, model: WorldModel, step: int) -> TaskPlan:
        return TaskPlan(None, cause)

    def progress(self, vehicle: VehicleState, primitive: Primitive | None) -> None:
        """After every step: update the mission's progress."""

    @property
    def finished(self) -> bool:
        return False

    @property
    def phase(self) -> int | None:
        return None

    def observed(self, model: WorldModel, step: int, seen: bool) -> None:
        """The camera looked for the target at `step`; `seen`: it perceived it."""

    def outcome(self, log: RunLog, timed_out: bool) -> tuple[str, str]:
        raise NotImplementedError

    def summarize(self, log: RunLog, truth: WorldTruth) -> None:
        """Write the kind's section of the run log."""
