"""The belief tracker (`mission.tracker: belief`): followTarget planned on the world model's
particle filter (WorldModel.whale_belief) with QMDP or POMCP (adapter/belief_tracking.py).
The vehicle gives up and returns to the start when the belief's spread exceeds
`belief.spread_limit` cells, or after `follow_steps` steps of following. waitForTarget is
the thesis tracker's.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.belief_tracking import CourseModels, course_models, pomcp_action, qmdp_action
from auvplan.following import Decision, WhaleFollower
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Primitive
from auvplan.vehicle import VehicleState
from auvplan.world.grid import N_ACTIONS
from auvplan.world.model import WorldModel


class BeliefFollower(WhaleFollower):
    """followTarget on the belief: plan each step on the particle filter; give up when its
    spread exceeds `belief.spread_limit` (module docstring). waitForTarget is the thesis's."""

    def __init__(self, mission: Mission, adapter: MissionAdapter, record: object) -> None:
        super().__init__(mission, adapter, record)
        self.settings = mission.spec.mission.belief  # type: ignore[union-attr]
        self.models: CourseModels | None = None
        self.rng = np.random.default_rng(adapter.seed + 7_919)
        self.planning_s: list[float] = []

    def follow(
        self, prim: Primitive, vehicle: VehicleState, model: WorldModel, step: int
    ) -> Decision | None:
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
        area = self.mission.spec.mission.area  # type: ignore[union-attr]
        assert camera is not None
        return qmdp_action(
            self.models,
            belief,
            vehicle.cell,
            vehicle.heading,
            camera,
            self.settings.look_bonus,
            self.settings.look_horizon,
            (area.lo, area.hi),
            self.mission.energy.step_energy(np.arange(N_ACTIONS), vehicle.heading),
            self.settings.energy_slack,
        )
