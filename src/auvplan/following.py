"""The whale-following primitives (thesis 5.3): waitForTarget and followTarget, with the
two trackers a mission can choose (`mission.tracker`), and the decision type the executive
acts on.

- thesis (WhaleFollower): the last sightings (WorldModel.whale); the track is lost after
  `track_timeout` steps unseen; the follow policy is the relative whale MDP solved for the
  estimated course, re-solved when the estimate changes.
- belief (BeliefFollower): the particle filter of the world model (WorldModel.whale_belief);
  the follow action is planned on the belief (adapter/belief_tracking.py: QMDP or POMCP);
  the vehicle gives up and returns to the start when the belief's spread exceeds
  `belief.spread_limit` cells, or after `follow_steps` steps of following.

Both stay inside the mission area and never move within SAFETY_RADIUS of where the whale is
predicted (thesis: last sighting and velocity; belief: the mean's cell).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.belief_tracking import CourseModels, course_models, pomcp_action, qmdp_action
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import PlannedStep, Primitive
from auvplan.vehicle import VehicleState
from auvplan.world.grid import Cell, SimpleAction, action_effect, chebyshev
from auvplan.world.model import WorldModel

SAFETY_RADIUS = 1  # followTarget never moves within this Chebyshev distance of the whale


@dataclass
class Decision:
    """What the executive wants done this step: an action, or the end of the mission."""

    action: int | None
    primitive: str
    expected: PlannedStep | None = None
    end: bool = False



def nominal_cell(cell: Cell, heading: int, action: int) -> Cell:
    """The cell `action` moves to from `cell` facing `heading`, in still water (a turn or
    hover: `cell` itself)."""
    delta, _ = action_effect(action, heading)
    return (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))


def evade(vehicle: VehicleState, whale: Cell, preferred: int, inside: object) -> int:
    """`preferred` unless it ends within SAFETY_RADIUS + 1 of the whale; then the move that
    gets farthest from it (the preferred one first among equals)."""

    def after(a: int) -> Cell:
        nxt = nominal_cell(vehicle.cell, vehicle.heading, a)
        return nxt if inside(nxt) else vehicle.cell  # type: ignore[operator]

    if chebyshev(after(preferred), whale) > SAFETY_RADIUS + 1:
        return preferred
    order = [preferred] + [int(a) for a in SimpleAction if a != preferred]
    return max(order, key=lambda a: chebyshev(after(a), whale))


class WhaleFollower:
    """The whale primitives: waitForTarget holds station until the camera perceives the
    whale; followTarget follows it with the adapter's relative policy, inside the mission
    area and never next to the whale's predicted cell, until the track is lost (no sighting
    for `track_timeout` steps) or the whale has been followed for `follow_steps` steps."""

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: object) -> None:
        self.mission = mission
        self.adapter = adapter
        self.record = record
        self.key: tuple[Cell, float] | None = None
        self.policy: np.ndarray | None = None
        self.wmdp: object = None
        self.first_perceived_step: int | None = None
        self.tracking_steps = 0
        self.lost_step: int | None = None
        self.failure: str | None = None

    def step(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int, taken: int
    ) -> Decision | None:
        m = self.mission.spec.mission
        if prim.name == "waitForTarget":
            if model.whale is not None:
                return None
            limit = prim.params.get("steps") or getattr(m, "wait_timeout", 80)
            if taken > int(limit):  # type: ignore[call-overload]
                self.failure = f"the whale did not come into the camera's view in {taken - 1} steps"
                return Decision(None, prim.describe())
            return Decision(int(SimpleAction.HOVER), prim.describe())
        track = model.whale
        timeout = int(getattr(m, "track_timeout", 8))
        if track is None or step - track.step > timeout:
            self.lost_step = step
            model.lose_whale()
            return None
        if self.tracking_steps >= int(getattr(m, "follow_steps", 10**9)):
            return None
        self._ensure_policy(track.velocity, step)
        return Decision(self._follow_action(vehicle, track.predict(step)), prim.describe())

    def _ensure_policy(self, velocity: tuple[float, float, float], step: int) -> None:
        from auvplan.adapter.whale import dominant_direction

        direction, speed = dominant_direction(velocity)
        key = (direction, round(speed * 2) / 2)
        if key == self.key:
            return
        cause = (
            "whale perceived: follow policy"
            if self.key is None
            else (f"whale course estimate changed to {list(direction)} at {key[1]} cells/step")
        )
        wm, policy, record = self.adapter.whale_policy(velocity, cause, step)
        self.record(record)  # type: ignore[operator]
        self.key, self.wmdp, self.policy = key, wm, policy

    def _follow_action(self, vehicle: VehicleState, whale: Cell) -> int:
        assert self.policy is not None
        rel = tuple(vehicle.cell[i] - whale[i] for i in range(3))
        a = int(self.policy[self.wmdp.encode(rel, vehicle.heading)])  # type: ignore[attr-defined]
        return self._guard(vehicle, a, whale)

    def _guard(self, vehicle: VehicleState, a: int, whale: Cell) -> int:
        """One step of following: `a`, or hover when `a` would leave the mission area or
        come within SAFETY_RADIUS of the whale's predicted cell `whale`."""
        nxt = nominal_cell(vehicle.cell, vehicle.heading, a)
        area = self.mission.spec.mission.area  # type: ignore[union-attr]
        inside = all(area.lo[i] <= nxt[i] <= area.hi[i] for i in range(3))
        self.tracking_steps += 1
        if not inside or chebyshev(nxt, whale) <= SAFETY_RADIUS:
            return int(SimpleAction.HOVER)
        return a


class BeliefFollower(WhaleFollower):
    """followTarget on the belief: plan each step on the particle filter; give up when its
    spread exceeds `belief.spread_limit` (module docstring). waitForTarget is the thesis's."""

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: object) -> None:
        super().__init__(mission, adapter, record)
        self.settings = mission.spec.mission.belief  # type: ignore[union-attr]
        self.models: CourseModels | None = None
        self.rng = np.random.default_rng(adapter.seed + 7_919)
        self.planning_s: list[float] = []

    def step(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int, taken: int
    ) -> Decision | None:
        if prim.name == "waitForTarget":
            return super().step(prim, vehicle, model, step, taken)
        belief = model.whale_belief
        m = self.mission.spec.mission
        if belief is None or not belief.started or belief.spread > self.settings.spread_limit:
            self.lost_step = step
            model.lose_whale()
            return None
        if self.tracking_steps >= int(getattr(m, "follow_steps", 10**9)):
            return None
        t0 = time.perf_counter()
        action = self._plan(belief, vehicle, step)
        self.planning_s.append(time.perf_counter() - t0)
        return Decision(self._guard(vehicle, action, belief.cell()), prim.describe())

    def _plan(self, belief: Any, vehicle: VehicleState, step: int) -> int:
        if self.models is None:
            self.models = course_models(self.mission, self.adapter.spec, self.adapter.seed, step)
            self.record(self.models.record)  # type: ignore[operator]
        if self.settings.planner == "pomcp":
            return pomcp_action(
                self.models,
                belief,
                vehicle.cell,
                vehicle.heading,
                self.mission,
                self.settings,
                self.rng,
                self.adapter.spec.gamma,
            )
        camera = self.mission.camera
        assert camera is not None
        return qmdp_action(
            self.models, belief, vehicle.cell, vehicle.heading, camera, self.settings.look_bonus
        )


TRACKERS: dict[str, Callable[[Mission, MissionAdapter, Any], WhaleFollower]] = {
    "thesis": WhaleFollower,
    "belief": BeliefFollower,
}
"""The whale trackers by `mission.tracker`; a new tracker is one class and one entry."""


def make_tracker(mission: Mission, adapter: MissionAdapter, record: object) -> WhaleFollower:
    """The tracker the mission asks for (the thesis's for pipeline missions: it is idle)."""
    name = getattr(mission.spec.mission, "tracker", "thesis")
    return TRACKERS[name](mission, adapter, record)
