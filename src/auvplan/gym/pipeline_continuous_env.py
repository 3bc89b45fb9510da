"""``auvplan/PipelineTrackingContinuous-v0``: inspect a pipeline with the continuous vehicle.

## Description

The pipeline tracking mission of the thesis (section 5.2) in metres and seconds: the 4-DOF
vehicle of ``auvplan run --dynamics continuous`` (docs/dynamics.md) must reach the
pipeline's entrance point, then follow the pipeline leg by leg to its end, keeping it in
its camera's view. It is the simulator's continuous world, not a second one: each step is
:meth:`auvplan.sim.continuous.ContinuousStepper.advance`, the loop through which the
simulator flies its manoeuvres (the 4-DOF model, the ocean's currents, contact with
obstacles, the battery, the current observer), here driven by the agent's thrusts or
setpoints for ``period_s`` seconds; and the reward is
:func:`auvplan.adapter.pipeline_reward.step_reward`, the function that scores the grid
environment's steps.

## Action Space

``action="thrusters"`` (default): ``Box(-1, 1, (5,))``, one normalised command per
thruster (port, starboard, vertical fore, vertical aft, lateral; docs/dynamics.md),
thrust = a · max_thrust (200 N), held for the step.

``action="setpoints"``: ``Box(-1, 1, (3,))``, the autopilot's setpoints
(:meth:`auvplan.control.autopilot.Autopilot.heading_depth_speed`, every control period of
the step), in the frame of the current leg, as LOS guidance gives its own (ψ_d = α -
atan(e / Δ)): heading ψ_d = α + π a_0 (α the leg's direction, from east,
counter-clockwise), depth z_d = clip(z_leg + a_1 z_max, 0, z_max) (z_leg the depth of the
leg's end, z_max the deepest cell centre), surge speed u_d = a_2 u_max (``max_speed``'s
surge, 1 m/s; negative is astern). Setpoints relative to the leg, like the observation's
geometry, make a policy independent of the pipeline's orientation: what it learnt on one
leg holds on the next.

## Observation Space

``Box(22,)`` float32 (the geometry of world/pipeline_geometry.py on the leg of the
current phase: the approach from the start point to the entrance, then each pipeline leg):

| index | feature | unit |
|---|---|---|
| 0-2 | position x, y, z over the map's extent (n - 1) s | 1 |
| 3-4 | cos ψ, sin ψ | 1 |
| 5-8 | u, v, w (m/s, body frame, over ground), r (rad/s) | |
| 9 | cross-track error to the leg, > 0 left of it | cells |
| 10 | along-track progress on the leg, clipped to [0, 1] | fraction |
| 11-12 | sin, cos of the heading error wrap(α - ψ) | 1 |
| 13 | distance to the end (the rest of the leg and of the later legs) | cells |
| 14 | depth error z - depth of the leg's end, > 0 deeper | cells |
| 15-17 | the believed current in the body frame (forward, port, down) | m/s |
| 18 | phase / (legs + 1) | 1 |
| 19 | battery fraction | 1 |
| 20-21 | cos α, sin α of the leg's direction | 1 |

(cells: metres over the cell size s.) The believed current is the current observer's
estimate (world/current_observer.py) from the navigation fixes of every step.

## Rewards

:mod:`auvplan.adapter.pipeline_reward`: the pipeline MDP's table r(p, c, c') summed over
the map cells the vehicle passed during the step, minus ``energy_per_wh`` × the step's
energy in Wh, plus ``shaping`` × the potential-based distance-to-go term in cells
(0 turns it off).

## Starting State

At rest in the start cell (``world.start``), facing the start heading; with
``random_start`` (default) the position is drawn uniformly within s/4 of the cell centre
in x and y and the yaw within ±π/4 of the heading's, from the reset's seed.
``reset(options={"start": ..., "heading": ...})`` as for ``PipelineTracking-v0``.

## Episode End

Terminated: the pipeline's end is reached, the battery is empty, or no sensor or
thrusters are left (``info["failure"]``). Truncated: ``max_episode_steps`` steps (default:
the mission's ``max_steps`` × ``step_seconds`` of simulated time).

## Arguments

``mission`` and the keyword overrides of ``PipelineTracking-v0``, plus ``cell_size_m``;
``action`` ("thrusters", "setpoints"), ``period_s`` (the step: a whole number of control
periods, 1 s by default), ``shaping`` (1.0), ``random_start`` (True),
``max_episode_steps``, ``render_mode`` ("ansi", "rgb_array").

## Version History

* v0: initial version.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar, SupportsFloat

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from auvplan.adapter.pipeline_reward import shaping, step_reward
from auvplan.dynamics import Nav, max_speed
from auvplan.gym.pipeline_env import (
    PIPELINE_FIELDS,
    VEHICLE,
    VEHICLE_NOSE,
    PipelineTrackingEnv,
    build_mission,
)
from auvplan.mission.mission import Mission
from auvplan.mission.schema import MissionError
from auvplan.sim.continuous import ContinuousStepper
from auvplan.vehicle import Mode
from auvplan.world.frames import yaw_of_heading
from auvplan.world.grid import HEADING_NAMES, Cell, heading_index
from auvplan.world.pipeline_geometry import LegGeometry, PipelinePath

__all__ = ["ACTION_MODES", "N_FEATURES", "PipelineTrackingContinuousEnv"]

ACTION_MODES = ("thrusters", "setpoints")
N_FEATURES = 22
CONTINUOUS_FIELDS: dict[str, tuple[str, ...]] = {
    **PIPELINE_FIELDS,
    "cell_size_m": ("world", "cell_size_m"),
    "dynamics": ("dynamics",),
}
TRAIL = (255, 255, 255)
VELOCITY_BOUND = 5.0  # m/s and rad/s: the observation's velocities are clipped to this


class PipelineTrackingContinuousEnv(PipelineTrackingEnv):
    """``auvplan/PipelineTrackingContinuous-v0``; the module docstring is its documentation."""

    env_name: ClassVar[str] = "PipelineTrackingContinuous-v0"

    def __init__(
        self,
        mission: str | Path | Mapping[str, Any] | Mission | None = None,
        *,
        action: str = "thrusters",
        period_s: float = 1.0,
        shaping: float = 1.0,
        random_start: bool = True,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        size: tuple[int, int, int] | list[int] | None = None,
        cell_size_m: float | None = None,
        start: tuple[int, int, int] | list[int] | None = None,
        start_heading: str | None = None,
        pipeline: list[Any] | None = None,
        currents: list[Any] | None = None,
        obstacles: list[Any] | None = None,
        events: list[Any] | None = None,
        battery_wh: float | None = None,
        camera: Mapping[str, Any] | None = None,
        imaging_sonar: Mapping[str, Any] | None = None,
        rewards: Mapping[str, Any] | None = None,
        gamma: float | None = None,
    ) -> None:
        name = self.env_name
        if action not in ACTION_MODES:
            raise MissionError(
                f"{name}: action must be one of {', '.join(ACTION_MODES)} (got {action!r})"
            )
        if not (isinstance(shaping, int | float) and math.isfinite(shaping) and shaping >= 0):
            raise MissionError(f"{name}: shaping must be a finite number >= 0 (got {shaping!r})")
        overrides = {
            "dynamics": "continuous",
            "size": size,
            "cell_size_m": cell_size_m,
            "start": start,
            "start_heading": start_heading,
            "pipeline": pipeline,
            "currents": currents,
            "obstacles": obstacles,
            "events": events,
            "battery_wh": battery_wh,
            "camera": camera,
            "imaging_sonar": imaging_sonar,
            "rewards": rewards,
            "gamma": gamma,
        }
        m = build_mission(
            mission,
            kind="pipeline_tracking",
            default="pipeline-nominal",
            env_name=name,
            fields=CONTINUOUS_FIELDS,
            overrides=overrides,
        )
        self.action_mode = action
        self.shaping_weight = float(shaping)
        self.random_start = bool(random_start)
        self._pose: tuple[float, float, float, float] | None = None
        super().__init__(m, render_mode=render_mode, observation="features")
        stepper = self.sim
        self.period_s = float(period_s)
        ctl_period = stepper.autopilot.period_s
        ratio = self.period_s / ctl_period if math.isfinite(self.period_s) else 0.0
        if self.period_s <= 0 or abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise MissionError(
                f"{name}: period_s must be a whole number of the control period "
                f"{ctl_period} s (got {period_s!r})"
            )
        self.periods = round(ratio)
        step_s = self.energy.step_seconds
        if max_episode_steps is None:
            max_episode_steps = max(1, round(self.mission.spec.max_steps * step_s / self.period_s))
        if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, int):
            raise MissionError(
                f"{name}: max_episode_steps must be an int (got {max_episode_steps!r})"
            )
        if max_episode_steps < 1:
            raise MissionError(f"{name}: max_episode_steps must be >= 1 (got {max_episode_steps})")
        self.max_steps = max_episode_steps
        dyn = stepper.model.spec
        self.max_thrust = dyn.max_thrust()
        self.max_surge_ms = max_speed(dyn).surge_ms
        self.cell_m = self.mission.frame.cell_size_m
        self.max_depth_m = (self.grid.nz - 1) * self.cell_m
        self.extent_m = np.maximum(np.asarray(self.grid.shape, dtype=np.float64) - 1.0, 1.0)
        self.extent_m *= self.cell_m
        n = dyn.n_thrusters if action == "thrusters" else 3
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        # lengths in cells are bounded by the map's sides and the pipeline's length
        self.length_bound = float(sum(self.grid.shape) + self.pipeline.length + 1)
        low = np.full(N_FEATURES, -1.0, dtype=np.float32)
        high = np.full(N_FEATURES, 1.0, dtype=np.float32)
        low[0:3], high[0:3] = -1.0, 2.0
        low[5:9], high[5:9] = -VELOCITY_BOUND, VELOCITY_BOUND
        low[9], high[9] = -self.length_bound, self.length_bound
        low[10] = 0.0
        low[13], high[13] = 0.0, self.length_bound
        low[14], high[14] = -self.length_bound, self.length_bound
        low[15:18], high[15:18] = -VELOCITY_BOUND, VELOCITY_BOUND
        low[18:20] = 0.0
        self._low, self._high = low, high
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    # ------------------------------------------------------------------ episode state
    def _new_run(self, start: Cell, heading: int) -> None:
        """A fresh continuous truth (the simulator's stepper) from `start`, `heading`
        (and the drawn pose, when `random_start`)."""
        spec = self.mission.spec
        mission = self.mission
        if start != spec.world.start or heading != heading_index(spec.world.start_heading):
            world = spec.world.model_copy(
                update={"start": start, "start_heading": HEADING_NAMES[heading]}
            )
            mission = Mission(spec.model_copy(update={"world": world}), self.mission.source)
        self.sim = ContinuousStepper.for_mission(mission, self._pose)
        self.stepper = self.sim
        self.truth = self.sim.truth
        self.model = mission.new_world_model()
        self.vehicle = mission.new_vehicle()
        self.vehicle.cell, self.vehicle.heading = start, heading
        self.vehicle.mode = Mode.RUNNING
        self.t = 0
        self.trajectory = [start]
        self.last_outcome = None
        nav = self.sim.model.nav()
        assert mission.pipeline is not None  # a pipeline mission (build_mission)
        self.path = PipelinePath(mission.pipeline, mission.frame, (nav.x, nav.y, nav.z))
        self.mission_step = 0
        self.last_cells: tuple[Cell, ...] = (start,)
        self.last_parts = {"table": 0.0, "energy": 0.0, "shaping": 0.0}

    def _draw_pose(self, start: Cell, heading: int) -> tuple[float, float, float, float]:
        """The start pose (module docstring, Starting State)."""
        centre = self.mission.frame.cell_centre(start)
        yaw = yaw_of_heading(heading)
        if not self.random_start:
            return (float(centre[0]), float(centre[1]), float(centre[2]), yaw)
        quarter = 0.25 * self.mission.frame.cell_size_m
        dx, dy = self.np_random.uniform(-quarter, quarter, 2)
        dyaw = self.np_random.uniform(-math.pi / 4, math.pi / 4)
        return (
            float(centre[0] + dx),
            float(centre[1] + dy),
            float(centre[2]),
            float(math.remainder(yaw + dyaw, 2 * math.pi)),
        )

    def geometry(self) -> LegGeometry:
        """Where the vehicle is on the leg of its phase (world/pipeline_geometry.py)."""
        nav = self.sim.model.nav()
        return self.path.geometry(self.phase, (nav.x, nav.y, nav.z))

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super(PipelineTrackingEnv, self).reset(seed=seed)
        start, heading = self._start_from(options)
        self._pose = self._draw_pose(start, heading)
        self._new_run(start, heading)
        self.phase = 0
        self.failure = None
        fired = self._fire_events()
        self.sensor = self.adapter.sensor_levels(self.vehicle)
        self._check_failure()
        return self._obs(), self._info(0.0, fired)

    def _law(self, a: NDArray[np.float64]) -> Callable[[Nav], Any]:
        """The control law the action holds for the step (module docstring)."""
        if self.action_mode == "thrusters":
            cmd = a * self.max_thrust
            return lambda nav: cmd
        ap = self.sim.autopilot
        g = self.geometry()
        psi_d = math.remainder(g.leg_yaw + math.pi * float(a[0]), 2 * math.pi)
        z_leg = self.path.points[min(self.phase, self.n_legs) + 1][2]
        z_d = min(max(z_leg + float(a[1]) * self.max_depth_m, 0.0), self.max_depth_m)
        u_d = float(a[2]) * self.max_surge_ms
        return lambda nav: ap.heading_depth_speed(nav, psi_d, z_d, u_d)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"{self.env_name}: action {action!r} is not in {self.action_space}")
        if self._terminated():
            return self._obs(), 0.0, True, False, self._info(0.0, [])
        sensor = self.sensor
        assert sensor is not None
        before = self.geometry()
        flight = self.sim.advance(
            self.vehicle, self._law(np.clip(a, -1.0, 1.0)), self.periods, self.mission_step
        )
        scored, self.phase = step_reward(
            self.pipeline, sensor, self.rewards, self.phase, flight.cells, flight.energy_wh
        )
        energy = -self.rewards.energy_per_wh * flight.energy_wh
        table = scored - energy
        shaped = shaping(before, self.geometry(), self.n_legs, self.cell_m, self.shaping_weight)
        self.last_cells = flight.cells
        self.last_parts = {"table": table, "energy": energy, "shaping": shaped}
        self.trajectory.extend(flight.cells[1:])
        self.t += 1
        fired = self._fire_events()
        self.sensor = self.adapter.sensor_levels(self.vehicle)
        self._check_failure()
        terminated = self._terminated()
        truncated = not terminated and self.t >= self.max_steps
        reward = scored + shaped
        return (
            self._obs(),
            float(reward),
            terminated,
            truncated,
            self._info(flight.energy_wh, fired),
        )

    def _fire_events(self) -> list[str]:
        """The mission's events due by now: ``at_step`` k once the simulated time reaches
        k · step_seconds, ``on_enter`` on entering its box (the simulator's rule)."""
        now = int(self.sim.model.time_s / self.energy.step_seconds + 1e-9)
        out = []
        for k in range(self.mission_step + 1 if self.t else 0, now + 1):
            out += [e.kind for e in self.sim.fire_events(k, self.vehicle)]
        out += [e.kind for e in self.sim.fire_events(now, self.vehicle)]
        self.mission_step = now
        return out

    # ------------------------------------------------------------------ observation
    def _obs(self) -> NDArray[np.float32]:
        nav = self.sim.model.nav()
        g = self.geometry()
        s = self.cell_m
        c, sn = math.cos(nav.psi), math.sin(nav.psi)
        ce, cn, cd = self.sim.observer.estimate.velocity
        err = g.leg_yaw - nav.psi
        feats = [
            nav.x / self.extent_m[0],
            nav.y / self.extent_m[1],
            nav.z / self.extent_m[2],
            c,
            sn,
            nav.u,
            nav.v,
            nav.w,
            nav.r,
            g.cross_track_m / s,
            g.progress,
            math.sin(err),
            math.cos(err),
            g.to_go_m / s,
            g.depth_error_m / s,
            ce * c + cn * sn,
            -ce * sn + cn * c,
            cd,
            self.phase / (self.n_legs + 1),
            self._battery_fraction(),
            math.cos(g.leg_yaw),
            math.sin(g.leg_yaw),
        ]
        obs = np.asarray(feats, dtype=np.float32)
        return np.clip(obs, self._low, self._high)

    def _info(self, energy: float, fired: list[str]) -> dict[str, Any]:
        v = self.vehicle
        nav = self.sim.model.nav()
        g = self.geometry()
        return {
            "step": self.t,
            "time_s": self.sim.model.time_s,
            "position_m": (nav.x, nav.y, nav.z),
            "yaw": nav.psi,
            "cell": v.cell,
            "heading": v.heading_name,
            "cells": self.last_cells,
            "phase": self.phase,
            "pipeline_done": self.pipeline_done,
            "cross_track_m": g.cross_track_m,
            "along_track_m": g.along_track_m,
            "to_go_m": g.to_go_m,
            "battery_wh": v.battery_wh,
            "energy_wh": energy,
            "reward_parts": dict(self.last_parts),
            "sensor": None if self.sensor is None else self.sensor.name,
            "events": fired,
            "failure": self.failure,
        }

    # ------------------------------------------------------------------ rendering
    def _pixel(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of a point in metres on the rendered image."""
        px, s = self.cell_px, self.cell_m
        col = int((x / s + 0.5) * px)
        row = int((self.grid.ny - 0.5 - y / s) * px)
        h, w = self.grid.ny * px, self.grid.nx * px
        return min(max(row, 0), h - 1), min(max(col, 0), w - 1)

    def _paint_vehicle(self, img: NDArray[np.float64]) -> None:
        """The trail (one dot a second), then the vehicle at its position in metres, a
        nose along its yaw."""
        for p in self.sim.samples:
            r, c = self._pixel(p["x"], p["y"])
            img[r, c] = TRAIL
        nav = self.sim.model.nav()
        r, c = self._pixel(nav.x, nav.y)
        k = max(2, self.cell_px // 4)
        img[max(0, r - k) : r + k + 1, max(0, c - k) : c + k + 1] = VEHICLE
        for i in range(2 * k + 1):
            d = self.cell_m * i / (2 * k + 1) * 0.6
            rr, cc = self._pixel(nav.x + d * math.cos(nav.psi), nav.y + d * math.sin(nav.psi))
            img[rr, cc] = VEHICLE_NOSE
