"""``auvplan/WhaleTracking-v0``: follow a whale at a stand-off distance, as a Gymnasium env.

## Description

The whale tracking mission of the thesis (section 5.3) on auvplan's simulated ground
truth: a whale swims its path (:meth:`Whale.position`, deterministic, ``speed`` cells per
step); the vehicle should stay within the stand-off band around it, keep it in the
camera's view, stay inside the mission area and never hit it. Each step is
:meth:`WorldTruth.move` (the whale's cell is not free; currents push), the battery pays
:class:`~auvplan.vehicle.EnergyModel`'s energy with the true current, and the reward is the
rule of the adapter's relative whale MDP (:mod:`auvplan.adapter.whale`).

## Action Space

``Discrete(7)``, the simple actions in :class:`~auvplan.world.grid.SimpleAction` order:
0 forward, 1 backward, 2 turn left, 3 turn right, 4 up, 5 down, 6 hover. A move that would
leave the mission area is replaced by hover, as the executive's capability check does
(``info["vetoed"]``).

## Observation Space

``observation="discrete"`` (default): ``Discrete((2W + 1)^3 * 4)``, the whale MDP's state:
the offset vehicle - whale clipped to the window [-W, W]^3 (W = ``window``) and the
heading, numbered as :meth:`WhaleMDP.encode`. Fully observed: the true whale is used every
step, which is what the MDP assumes.

``observation="perceived"``: ``Discrete((2W + 1)^3 * 4 + 4)``: the same index when the camera
perceives the whale this step (in range and field of view, then a Bernoulli draw with the
camera's ``detection_prob``), else ``(2W + 1)^3 * 4 + heading``: "not seen, facing
heading". Partially observed: at ``detection_prob`` < 1 (or out of view) the agent does not
know where the whale is; ``info["whale_seen"]`` carries the flag.

``observation="features"``: ``Box(12,)`` float32: the cell normalised to [0, 1] (3), the
heading one-hot (4), the clipped offset over W in [-1, 1] (3), the camera's flag (1) and
the battery's fraction (1).

``observation="belief"``: ``Box(13,)`` float32: what the vehicle itself knows. The cell and
heading as in ``"features"`` (7), then, from the world model's whale belief (a particle
filter fed by the camera's detections and non-detections, ``mission.belief`` settings):
vehicle - belief mean over W, clipped to [-1, 1] (3), the belief's spread over W, clipped to
1 (1), the camera's flag (1) and the battery's fraction (1). Before the first sighting the
offset is 0 and the spread 1.

## Rewards

By the Chebyshev distance d of the clipped offset after the step, with [lo, hi] the
stand-off band: collision (d = 0) -20, too close (0 < d < lo) -2, in the band +1 when the
whale is in the camera's view from the new heading and -0.5 when it is not, beyond the band
-0.5 per cell (d counts at most W, as in the MDP); every step costs ``energy_per_wh`` times
the step's energy in Wh with the true current. The values come from ``mission.rewards``.

## Starting State

The mission's ``world.start`` and ``world.start_heading``, the whale at the start of its
path (``whale.start_step`` delays it), a full battery. ``reset(options={"start": ...,
"heading": ...})`` starts elsewhere.

## Episode End

Terminated: the whale and the vehicle are in one cell (collision: the vehicle cannot move
into the whale, but the whale swims on), the battery is empty, or the thrusters failed.
Truncated: the mission's ``max_steps`` (``max_episode_steps``) have passed.

## Arguments

``mission`` (a bundled scenario name, a path, a mapping or a Mission; default
``"whale-p100"``) and keyword overrides validated as a mission file: ``size``, ``start``,
``start_heading``, ``whale`` (a mapping: path, speed, loop, start_step), ``area``,
``window``, ``standoff``, ``currents``, ``obstacles``, ``events``, ``battery_wh``, ``camera``
(a mapping: range, fov_deg, detection_prob), ``rewards``, ``gamma``, ``max_episode_steps``;
``observation`` and ``render_mode`` ("ansi", "rgb_array").

## Faults

Perception is the camera's, whose ``detection_prob`` is the thesis's perception level
(100, 75, 50, 25 %: the bundled ``whale-p*`` scenarios); scripted events fire as in the
simulator (a camera failure blinds ``"perceived"`` observations).

## Version History

* v0: initial version.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, SupportsFloat

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from auvplan.adapter.whale import (
    WhaleMDP,
    WhaleRewardSpec,
    build_whale_mdp,
    dominant_direction,
    whale_reward,
)
from auvplan.gym.pipeline_env import (
    AREA,
    COMMON_FIELDS,
    WHALE,
    WHALE_PATH,
    MissionEnv,
    _blend,
    build_mission,
)
from auvplan.mdp import TabularMDP
from auvplan.mission.mission import Mission
from auvplan.mission.schema import WhaleMission
from auvplan.world.grid import N_HEADINGS, Cell, SimpleAction, action_effect, chebyshev
from auvplan.world.objects import Whale
from auvplan.world.perception import Camera

__all__ = ["WhaleTrackingEnv"]

WHALE_FIELDS: dict[str, tuple[str, ...]] = {
    **COMMON_FIELDS,
    "whale": ("mission", "whale"),
    "area": ("mission", "area"),
    "window": ("mission", "window"),
    "standoff": ("mission", "standoff"),
    "rewards": ("mission", "rewards"),
}
VELOCITY_STEPS = 4  # the whale's true course over this many steps sets tabular_mdp()'s default


class WhaleTrackingEnv(MissionEnv):
    """``auvplan/WhaleTracking-v0``; the module docstring is its documentation."""

    env_name: ClassVar[str] = "WhaleTracking-v0"
    observations: ClassVar[tuple[str, ...]] = ("discrete", "perceived", "features", "belief")

    def __init__(
        self,
        mission: str | Path | Mapping[str, Any] | Mission | None = None,
        *,
        render_mode: str | None = None,
        observation: str = "discrete",
        size: tuple[int, int, int] | list[int] | None = None,
        start: tuple[int, int, int] | list[int] | None = None,
        start_heading: str | None = None,
        whale: Mapping[str, Any] | None = None,
        area: Mapping[str, Any] | None = None,
        window: int | None = None,
        standoff: tuple[int, int] | list[int] | None = None,
        currents: list[Any] | None = None,
        obstacles: list[Any] | None = None,
        events: list[Any] | None = None,
        battery_wh: float | None = None,
        camera: Mapping[str, Any] | None = None,
        rewards: Mapping[str, Any] | None = None,
        gamma: float | None = None,
        max_episode_steps: int | None = None,
    ) -> None:
        overrides = {
            "size": size,
            "start": start,
            "start_heading": start_heading,
            "whale": whale,
            "area": area,
            "window": window,
            "standoff": standoff,
            "currents": currents,
            "obstacles": obstacles,
            "events": events,
            "battery_wh": battery_wh,
            "camera": camera,
            "rewards": rewards,
            "gamma": gamma,
            "max_episode_steps": max_episode_steps,
        }
        m = build_mission(
            mission,
            kind="whale_tracking",
            default="whale-p100",
            env_name=self.env_name,
            fields=WHALE_FIELDS,
            overrides=overrides,
        )
        super().__init__(m, render_mode, observation)
        spec = m.spec.mission
        assert isinstance(spec, WhaleMission)
        assert m.whale is not None and m.camera is not None  # the schema requires both
        self.task: WhaleMission = spec
        self.whale: Whale = m.whale
        self.camera: Camera = m.camera
        self.window = spec.window
        self.rewards = WhaleRewardSpec.of(spec)
        still = self.whale_mdp((0, 0, 0), 0.0)  # its encoding of (offset, heading)
        self._encoder = still
        n = self.n_relative = still.mdp.n_states
        self.whale_seen = False
        self.vetoed = False
        self.observation_space: spaces.Space[Any]
        if observation == "discrete":
            self.observation_space = spaces.Discrete(n)
        elif observation == "perceived":
            self.observation_space = spaces.Discrete(n + N_HEADINGS)
        elif observation == "features":
            low = np.zeros(12, dtype=np.float32)
            high = np.ones(12, dtype=np.float32)
            low[7:10] = -1.0
            self.observation_space = spaces.Box(low, high, dtype=np.float32)
        else:
            low = np.zeros(13, dtype=np.float32)
            high = np.ones(13, dtype=np.float32)
            low[7:10] = -1.0
            self.observation_space = spaces.Box(low, high, dtype=np.float32)

    # ------------------------------------------------------------------ the MDP bridge
    def whale_mdp(
        self, direction: Cell | None = None, speed: float | None = None, gamma: float | None = None
    ) -> WhaleMDP:
        """The adapter's relative whale MDP (:func:`build_whale_mdp`) for a whale moving along
        ``direction`` with probability ``speed`` per step; by default the whale's true
        course over the next few steps from now."""
        if direction is None or speed is None:
            here = np.asarray(self.whale.position(self.t), dtype=float)
            ahead = np.asarray(self.whale.position(self.t + VELOCITY_STEPS), dtype=float)
            v = (ahead - here) / VELOCITY_STEPS
            d, s = dominant_direction((float(v[0]), float(v[1]), float(v[2])))
            direction = d if direction is None else direction
            speed = s if speed is None else speed
        g = self.mission.spec.adapter.gamma if gamma is None else gamma
        return build_whale_mdp(
            self.window, direction, speed, self.camera, self.rewards, self.energy, g
        )

    def tabular_mdp(
        self, direction: Cell | None = None, speed: float | None = None, gamma: float | None = None
    ) -> TabularMDP:
        """The TabularMDP of :meth:`whale_mdp`, numbered as the discrete observation."""
        return self.whale_mdp(direction, speed, gamma).mdp

    # ------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        start, heading = self._start_from(options)
        self._new_run(start, heading)
        if self.observation_mode == "belief":
            self.model.whale_belief = self.mission.new_whale_belief(
                int(self.np_random.integers(2**31))
            )
        self.vetoed = False
        fired = self._fire_events()
        self._perceive()
        return self._obs(), self._info(0.0, fired)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        a = self._check_action(action)
        if self._terminated():
            return self._obs(), 0.0, True, False, self._info(0.0, [])
        self.vetoed = self._leaves_area(a)
        if self.vetoed:
            a = int(SimpleAction.HOVER)
        _, energy = self._move(a)
        self.t += 1
        reward = self.state_reward(self.offset, self.vehicle.heading)
        reward -= self.rewards.energy_per_wh * energy
        fired = self._fire_events()
        self._perceive()
        terminated = self._terminated()
        truncated = not terminated and self.t >= self.max_steps
        return self._obs(), float(reward), terminated, truncated, self._info(energy, fired)

    def state_reward(self, offset: Cell, heading: int) -> float:
        """The whale MDP's reward rule for reaching (offset, heading), energy aside."""
        rel = np.clip(np.asarray(offset, dtype=np.int64), -self.window, self.window)
        return float(whale_reward(rel, heading, self.camera, self.rewards))

    @property
    def whale_cell(self) -> Cell:
        return self.whale.position(self.t)

    @property
    def offset(self) -> Cell:
        """vehicle - whale, not clipped."""
        c, w = self.vehicle.cell, self.whale_cell
        return (c[0] - w[0], c[1] - w[1], c[2] - w[2])

    @property
    def collided(self) -> bool:
        return self.vehicle.cell == self.whale_cell

    def _leaves_area(self, action: int) -> bool:
        lo, hi = self.task.area.lo, self.task.area.hi
        c = self.vehicle.cell
        if not all(lo[i] <= c[i] <= hi[i] for i in range(3)):
            return False  # outside already (a start outside the area): no veto
        delta, _ = action_effect(action, self.vehicle.heading)
        nxt = [c[i] + int(delta[i]) for i in range(3)]
        return not all(lo[i] <= nxt[i] <= hi[i] for i in range(3))

    def _perceive(self) -> None:
        v = self.vehicle
        self.whale_seen = v.has("camera") and self.camera.perceive(
            v.cell, v.heading, self.whale_cell, self.np_random
        )
        seen = self.whale_cell if self.whale_seen else None
        self.model.observe_whale(self.camera, v.cell, v.heading, seen, self.t)

    def _terminated(self) -> bool:
        v = self.vehicle
        return self.collided or v.battery_wh <= 0.0 or not v.has("thrusters")

    def _obs(self) -> Any:
        v = self.vehicle
        s = self._encoder.encode(self.offset, v.heading)
        if self.observation_mode == "discrete":
            return s
        if self.observation_mode == "perceived":
            return s if self.whale_seen else self.n_relative + v.heading
        W = self.window
        if self.observation_mode == "belief":
            return self._belief_obs(W)
        rel = np.clip(np.asarray(self.offset, dtype=np.float64), -W, W) / W
        extra = np.asarray([*rel, float(self.whale_seen), self._battery_fraction()])
        return np.concatenate([self._position_features(), extra]).astype(np.float32)

    def _belief_obs(self, W: int) -> Any:
        """Position features, then vehicle - belief mean over W (clipped), the spread over W
        (clipped to 1), the camera's flag and the battery's fraction; before the first
        sighting the offset is 0 and the spread 1 (nothing known)."""
        b = self.model.whale_belief
        if b is None or not b.started:
            rel, spread = np.zeros(3), 1.0
        else:
            rel = np.clip(np.asarray(self.vehicle.cell, dtype=float) - b.mean, -W, W) / W
            spread = min(1.0, b.spread / W)
        extra = np.asarray([*rel, spread, float(self.whale_seen), self._battery_fraction()])
        return np.concatenate([self._position_features(), extra]).astype(np.float32)

    def _info(self, energy: float, fired: list[str]) -> dict[str, Any]:
        v = self.vehicle
        out = self.last_outcome
        return {
            "step": self.t,
            "cell": v.cell,
            "heading": v.heading_name,
            "whale_cell": self.whale_cell,
            "whale_seen": self.whale_seen,
            "distance": chebyshev(v.cell, self.whale_cell),
            "collision": self.collided,
            "vetoed": self.vetoed,
            "battery_wh": v.battery_wh,
            "energy_wh": energy,
            "pushed": out is not None and out.pushed is not None,
            "events": fired,
        }

    # ------------------------------------------------------------------ rendering
    def _paint_mission(self, canvas: NDArray[np.float64]) -> None:
        nx, ny, _ = self.grid.shape
        path = np.zeros((nx, ny), dtype=bool)
        for c in self.whale.path:
            path[c[0], c[1]] = True
        _blend(canvas, path, WHALE_PATH, 1.0)

    def _paint_cells(self, img: NDArray[np.float64]) -> None:
        px, ny = self.cell_px, self.grid.ny
        lo, hi = self.task.area.lo, self.task.area.hi
        r0, r1 = (ny - 1 - hi[1]) * px, (ny - lo[1]) * px - 1
        c0, c1 = lo[0] * px, (hi[0] + 1) * px - 1
        img[r0, c0 : c1 + 1] = AREA
        img[r1, c0 : c1 + 1] = AREA
        img[r0 : r1 + 1, c0] = AREA
        img[r0 : r1 + 1, c1] = AREA
        self._square(img, self.whale_cell, WHALE, max(0, px // 8))

    def _ansi_mission(self, chars: NDArray[np.str_], z: int) -> None:
        w = self.whale_cell
        chars[w[0], w[1]] = "@" if w[2] == z else "o"

    def _status_line(self) -> str:
        seen = "seen" if self.whale_seen else "not seen"
        return (
            f"{super()._status_line()}  whale {list(self.whale_cell)} ({seen}, distance "
            f"{chebyshev(self.vehicle.cell, self.whale_cell)})"
        )

    def _legend(self) -> str:
        return f"{super()._legend()}  @ whale here  o whale at another depth"
