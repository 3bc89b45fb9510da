"""The whale following MDP: the vehicle's position relative to the whale.

State: the offset r = vehicle - whale, clipped to the window [-W, W]^3, and the vehicle's
heading (4). Actions: the seven simple actions. The whale moves one cell along its estimated
direction of travel with probability equal to its estimated speed (K = 2):

    r' = clip(r + delta(a, h) - w, -W, W),   w = d_whale w.p. speed, else 0.

A move that would put the vehicle into the whale's cell is refused (the vehicle stays).
Rewards by the Chebyshev distance d = |r'|_inf, with [lo, hi] the stand-off band:

    d = 0: collision;  0 < d < lo: too_close;  lo <= d <= hi: standoff if the whale is in the
    camera's view from the new heading, else out_of_view;  d > hi: far * (d - hi);
    always: - energy_per_wh * E(a).

The model is stationary in the whale's frame, so one solve serves the whole track until the
whale's estimated velocity changes. The absolute constraints (stay inside the mission
area) are enforced by the executive's capability check, which vetoes a move leaving it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvplan.mdp import TabularMDP
from auvplan.mission.schema import WhaleMission
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import (
    ACTION_NAMES,
    N_ACTIONS,
    N_HEADINGS,
    Cell,
    action_effect,
)
from auvplan.world.perception import Camera


@dataclass(frozen=True)
class WhaleRewardSpec:
    standoff: float
    too_close: float
    collision: float
    far: float
    out_of_view: float
    energy_per_wh: float
    band: tuple[int, int]

    @classmethod
    def of(cls, mission: WhaleMission) -> WhaleRewardSpec:
        """The reward values and stand-off band of a whale mission file."""
        r = mission.rewards
        return cls(
            r.standoff,
            r.too_close,
            r.collision,
            r.far,
            r.out_of_view,
            r.energy_per_wh,
            mission.standoff,
        )


@dataclass
class WhaleMDP:
    mdp: TabularMDP
    window: int
    direction: Cell
    speed: float

    def encode(self, rel: Cell, heading: int) -> int:
        W = self.window
        n = 2 * W + 1
        dx, dy, dz = (int(np.clip(v, -W, W)) + W for v in rel)
        return ((dx * n + dy) * n + dz) * N_HEADINGS + heading


def dominant_direction(velocity: tuple[float, float, float]) -> tuple[Cell, float]:
    """The axis direction and speed (cells per step, at most 1) of a velocity estimate."""
    v = np.asarray(velocity, dtype=float)
    if not np.any(np.abs(v) > 1e-9):
        return (0, 0, 0), 0.0
    axis = int(np.argmax(np.abs(v)))
    d = [0, 0, 0]
    d[axis] = 1 if v[axis] > 0 else -1
    return (d[0], d[1], d[2]), min(1.0, float(np.linalg.norm(v)))


def whale_reward(
    rel: NDArray[np.int64],
    heading: NDArray[np.int64] | int,
    camera: Camera,
    rewards: WhaleRewardSpec,
) -> NDArray[np.float64]:
    """The reward of arriving at offset `rel` (vehicle - whale, (..., 3)) with `heading`,
    energy excluded (the rule of the module docstring)."""
    rel = np.asarray(rel, dtype=np.int64)
    d = np.abs(rel).max(-1)
    lo, hi = rewards.band
    view = camera.sees(-rel, np.broadcast_to(np.asarray(heading), d.shape))
    return np.where(
        d == 0,
        rewards.collision,
        np.where(
            d < lo,
            rewards.too_close,
            np.where(
                d <= hi,
                np.where(view, rewards.standoff, rewards.out_of_view),
                rewards.far * (d - hi),
            ),
        ),
    )


def build_whale_mdp(
    window: int,
    direction: Cell,
    speed: float,
    camera: Camera,
    rewards: WhaleRewardSpec,
    energy: EnergyModel,
    gamma: float,
) -> WhaleMDP:
    W = window
    n = 2 * W + 1
    g = np.arange(-W, W + 1)
    rx, ry, rz = np.meshgrid(g, g, g, indexing="ij")
    rel = np.stack([rx.ravel(), ry.ravel(), rz.ravel()], axis=1)  # (n^3, 3)
    h_idx = np.arange(N_HEADINGS)[:, None]
    a_idx = np.arange(N_ACTIONS)[None, :]
    delta, new_h = action_effect(a_idx, h_idx)  # (H, A, 3)
    moved = rel[:, None, None, :] + delta[None]
    into_whale = np.all(moved == 0, axis=-1)
    moved = np.where(into_whale[..., None], rel[:, None, None, :], moved)
    w = np.asarray(direction, dtype=np.int64)
    stay = np.clip(moved, -W, W)
    swim = np.clip(moved - w, -W, W)
    succ = np.stack([stay, swim], axis=-2)  # (R, H, A, 2, 3)
    succ_h = np.broadcast_to(new_h[None, :, :, None], succ.shape[:-1])
    p_swim = speed if any(direction) else 0.0
    prob = np.broadcast_to(np.array([1.0 - p_swim, p_swim]), succ.shape[:-1])

    idx = (((succ[..., 0] + W) * n + (succ[..., 1] + W)) * n + (succ[..., 2] + W)) * N_HEADINGS
    next_state = (idx + succ_h).reshape(-1, N_ACTIONS, 2)
    r = whale_reward(succ, succ_h, camera, rewards)
    step_e = energy.step_energy(a_idx, h_idx)  # (H, A)
    reward = (prob * r).sum(-1) - rewards.energy_per_wh * step_e[None]
    mdp = TabularMDP(
        next_state.astype(np.int32),
        np.ascontiguousarray(prob.reshape(-1, N_ACTIONS, 2)),
        reward.reshape(-1, N_ACTIONS),
        gamma,
        action_names=ACTION_NAMES,
    )
    return WhaleMDP(mdp, W, direction, speed)
