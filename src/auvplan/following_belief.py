"""The belief tracker (`mission.tracker: belief`): followTarget planned on the world model's
particle filter (WorldModel.whale_belief) with QMDP or POMCP (adapter/belief_tracking.py).

Each QMDP step adds the long search (adapter/belief_search.py) when the whale is not in
hand: search_bonus * (1 - M) * P_T(detect | a), M = hold_confidence with a camera that
never misses (the share of the belief that holding station keeps in view over
look_horizon steps), and keeps to the actions whose collision_risk (the belief's chance
of the whale within SAFETY_RADIUS of the cell moved to, a step on) is at most
`belief.collision_risk`, or the least risky when none is.
Until a second sighting gives the whale's course (`belief.hold_until_course`), followTarget
holds the pose it saw the whale from: with one sighting the belief's course is its prior,
any direction, and as the looks that see nothing push its weight out of the view the
planner would chase that weight, while the whale, at most a cell a step from where it was
seen, is most probably still crossing the view it was seen in (docs/scenarios.md, "Whale
tracking on a belief": the single-sighting losses).
The vehicle gives up and returns to the start when the belief's spread exceeds
`belief.spread_limit` cells, or after `follow_steps` steps of following. waitForTarget is
the thesis tracker's.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

import numpy as np

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.belief_search import search_chance
from auvplan.adapter.belief_tracking import (
    CourseModels,
    collision_risk,
    course_models,
    hold_confidence,
    pomcp_action,
    qmdp_action,
)
from auvplan.following import SAFETY_RADIUS, Decision, WhaleFollower
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Primitive
from auvplan.mission.schema import WhaleMission
from auvplan.vehicle import VehicleState
from auvplan.world.grid import N_ACTIONS, SimpleAction
from auvplan.world.model import WorldModel
from auvplan.world.perception import Camera


def _one_sighting(model: WorldModel) -> bool:
    """Whether the whale has been sighted once only since the track began: its course is
    still the belief's prior (any course, any speed up to the vehicle's)."""
    return model.whale is not None and len(model.whale.sightings) == 1


def sure(camera: Camera) -> Camera:
    """The same camera, detecting everything in its view (P_d = 1)."""
    return replace(camera, detection_prob=1.0)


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
        assert isinstance(m, WhaleMission)
        if belief is None or not belief.started or belief.spread > self.settings.spread_limit:
            self.lost_step = step
            model.lose_whale()
            return None
        if self.tracking_steps >= m.follow_steps:
            return None
        t0 = time.perf_counter()
        if self.settings.hold_until_course and _one_sighting(model):
            action = int(SimpleAction.HOVER)
        else:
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
        cells = (area.lo, area.hi)
        search = None
        lose = 0.0
        if self.settings.search_bonus > 0.0:
            lose = 1.0 - hold_confidence(
                belief, vehicle.cell, vehicle.heading, sure(camera), self.settings.look_horizon
            )
        if lose > 1e-9:
            chance = search_chance(
                belief,
                self.rng,
                self.settings.search_horizon,
                self.settings.search_reach,
                vehicle.cell,
                vehicle.heading,
                camera,
                cells,
            )
            search = self.settings.search_bonus * lose * chance
        allowed = None
        if self.settings.collision_risk < 1.0:
            risk = collision_risk(belief, vehicle.cell, vehicle.heading, SAFETY_RADIUS)
            allowed = risk <= max(self.settings.collision_risk, float(risk.min()))
        return qmdp_action(
            self.models,
            belief,
            vehicle.cell,
            vehicle.heading,
            camera,
            self.settings.look_bonus,
            self.settings.look_horizon,
            cells,
            self.mission.energy.step_energy(np.arange(N_ACTIONS), vehicle.heading),
            self.settings.energy_slack,
            search,
            allowed,
        )
