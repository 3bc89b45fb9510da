"""The whale following MDP: the vehicle's position relative to the whale.

State: the offset r = vehicle - whale, clipped to the window [-W, W]^3, and the vehicle's
heading (4). Actions: the seven simple actions. The whale moves one cell along its estimated
direction of travel with probability equal to its estimated speed (K = 2):

    r' = clip(r + delta(a, h) - w, -W, W),   w = d_whale w.p. speed, else 0.

A move that would put the vehicle into the whale's cell is refused (the vehicle stays).
Rewards by the Chebyshev distance d = |r'|_inf, with [lo, hi] the stand-off band:

    d = 0: collision;  0 < d < lo: too_close;  lo <= d <= hi: standoff if the whale is in the
    camera's view from the new heading, else out_of_view;  d > hi: far * (d - hi);
    always: - energy_per_wh * E_f(a).

E_f is the step energy at the vehicle's speed factor f (``VehicleState.speed_factor``,
set by a ``thruster_fails`` event): a forward move lasts Δt / f and pays its hotel load
over that time, adapter/pipeline.py's ``move_energy`` (the pipeline MDP's E_f, at f = 1
the energy model's E bit for bit). :class:`WhalePolicies` keys its structures and
policies by f too, and the follower asks for a new policy when f changes.

Turbid water (``visibility_changes``) shrinks the camera's range to k * range, k the
factor the vehicle measures (``VehicleState.camera_range_factor``). The follow policy is
then planned with the camera it has: range k * range in the view test, and the band

    [lo', hi'] = standoff_in_range([lo, hi], k * range):  hi' = min(hi, floor(k * range)),
                                                           lo' = min(lo, hi'), hi' >= 1

(mission/events/visibility_changes.py), so the planner holds the whale where the camera
still sees it instead of at a stand-off it cannot see from. :class:`WhalePolicies` keys
every structure and policy by that view (range, band) as well as by course; the whale
follower (auvplan.following) asks for a new policy when k moves by more than
VISIBILITY_HYSTERESIS from the k of its policy.

The model is stationary in the whale's frame, so one solve serves the whole track until the
whale's estimated velocity changes. The absolute constraints (stay inside the mission
area) are enforced by the executive's capability check, which vetoes a move leaving it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from auvplan.adapter.pipeline import move_energy
from auvplan.mdp import TabularMDP
from auvplan.mission.events.visibility_changes import standoff_in_range
from auvplan.mission.schema import WhaleMission
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import (
    ACTION_NAMES,
    HEADING_VECTORS,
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


@dataclass(frozen=True)
class WhaleStructure:
    """The part of the whale MDP that does not depend on the whale's speed: for each state
    and action the two successors (the whale stays, the whale swims one cell along
    `direction`), the reward of arriving at each, and the action's energy."""

    window: int
    direction: Cell
    next_state: NDArray[np.int32]  # (S, A, 2)
    arrival: NDArray[np.float64]  # (S, A, 2): whale_reward of each successor
    energy: NDArray[np.float64]  # (S, A): energy_per_wh * E_f(a)

    def mdp(self, speed: float, gamma: float) -> WhaleMDP:
        """The MDP for a whale that swims with probability `speed` each step:
        R(s, a) = (1 - speed) r_stay + speed r_swim - energy."""
        p_swim = float(speed) if any(self.direction) else 0.0
        prob = np.empty(self.next_state.shape, dtype=np.float64)
        prob[..., 0], prob[..., 1] = 1.0 - p_swim, p_swim
        reward = (prob * self.arrival).sum(-1) - self.energy
        mdp = TabularMDP(self.next_state, prob, reward, gamma, action_names=ACTION_NAMES)
        return WhaleMDP(mdp, self.window, self.direction, speed)


def whale_structure(
    window: int,
    direction: Cell,
    camera: Camera,
    rewards: WhaleRewardSpec,
    energy: EnergyModel,
    speed_factor: float = 1.0,
) -> WhaleStructure:
    """The whale-speed-free part of the relative whale MDP (module docstring), its energy
    E_f at the vehicle's speed factor `speed_factor`."""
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
    idx = (((succ[..., 0] + W) * n + (succ[..., 1] + W)) * n + (succ[..., 2] + W)) * N_HEADINGS
    next_state = (idx + succ_h).reshape(-1, N_ACTIONS, 2).astype(np.int32)
    # the reward of arriving depends on the state arrived in only: one value per state
    state_rel = np.repeat(rel, N_HEADINGS, axis=0)  # state order: offset-major, then heading
    state_h = np.tile(np.arange(N_HEADINGS), rel.shape[0])
    arrival = whale_reward(state_rel, state_h, camera, rewards)[next_state]
    step_e = rewards.energy_per_wh * move_energy(energy, a_idx, h_idx, speed_factor=speed_factor)
    step_e = np.broadcast_to(step_e[None], (rel.shape[0], N_HEADINGS, N_ACTIONS))
    return WhaleStructure(
        W,
        direction,
        np.ascontiguousarray(next_state),
        np.ascontiguousarray(arrival, dtype=np.float64),
        np.ascontiguousarray(step_e.reshape(-1, N_ACTIONS), dtype=np.float64),
    )


def build_whale_mdp(
    window: int,
    direction: Cell,
    speed: float,
    camera: Camera,
    rewards: WhaleRewardSpec,
    energy: EnergyModel,
    gamma: float,
    speed_factor: float = 1.0,
) -> WhaleMDP:
    """The relative whale MDP of the module docstring for one course and speed, at the
    vehicle's speed factor `speed_factor`."""
    st = whale_structure(window, direction, camera, rewards, energy, speed_factor)
    return st.mdp(speed, gamma)


# ---------------------------------------------------------------- policies by course
NORTH: Cell = (0, 1, 0)


def canonical_course(direction: Cell) -> tuple[Cell, int]:
    """(canonical direction, k): a horizontal course is north turned k quarter turns
    clockwise (north 0, east 1, south 2, west 3, as the headings); a vertical course or
    none is its own (k = 0)."""
    if direction[2] != 0 or not any(direction):
        return direction, 0
    k = next(h for h in range(N_HEADINGS) if tuple(HEADING_VECTORS[h][:2]) == direction[:2])
    return NORTH, k


def _turn_back(rel: Cell, k: int) -> Cell:
    """`rel` turned k quarter turns counter-clockwise, (x, y) -> (-y, x) each."""
    x, y, z = rel
    for _ in range(k % 4):
        x, y = -y, x
    return (x, y, z)


@dataclass(frozen=True)
class WhalePolicy:
    """The follow policy for one course. The relative MDP is invariant under quarter turns
    about the vertical (the window is a cube, the camera's view and the actions are relative
    to the heading, energy does not depend on the heading), so the policy of a course k
    quarter turns clockwise from north is the north policy read at the state turned back:
    pi_d(r, h) = pi_N(R^-k r, h - k)."""

    wmdp: WhaleMDP  # solved for the canonical direction
    policy: NDArray[np.intp]
    values: NDArray[np.float64] | None  # None from a learner
    direction: Cell
    speed: float
    quarter_turns: int
    range_cells: float = 0.0  # the camera range it was planned with (cells)
    band: tuple[int, int] = (0, 0)  # the stand-off band it was planned with
    speed_factor: float = 1.0  # the vehicle's speed factor it was planned with

    def state(self, rel: Cell, heading: int) -> int:
        """The canonical MDP's state of offset `rel` = vehicle - whale, facing `heading`."""
        k = self.quarter_turns
        return self.wmdp.encode(_turn_back(rel, k), (heading - k) % N_HEADINGS)

    def action(self, rel: Cell, heading: int) -> int:
        return int(self.policy[self.state(rel, heading)])


@dataclass
class _Solved:
    wmdp: WhaleMDP
    policy: NDArray[np.intp]
    values: NDArray[np.float64] | None


VISIBILITY_HYSTERESIS = 0.05  # replan the follow policy when k moves by more than this

View = tuple[float, tuple[int, int], float]  # (camera range (cells), stand-off band, f)


class WhalePolicies:
    """Follow policies by course for one mission: the speed-free structure once per
    canonical direction, each (canonical direction, speed) solved once, warm-started from
    the values of the nearest speed solved for that direction. Everything is also keyed by
    the view (camera range, stand-off band, speed factor) of the visibility factor and the
    speed factor set last (:meth:`set_visibility`, :meth:`set_speed_factor`; 1: the
    mission's camera and band, the whole thrusters)."""

    def __init__(
        self,
        window: int,
        camera: Camera,
        rewards: WhaleRewardSpec,
        energy: EnergyModel,
        gamma: float,
    ) -> None:
        self.window, self.camera, self.rewards = window, camera, rewards
        self.energy, self.gamma = energy, gamma
        self._clear = (camera, rewards)
        self.range_factor = 1.0
        self.speed_factor = 1.0
        self.view: View = (camera.range_cells, rewards.band, 1.0)
        self._structures: dict[tuple[Cell, View], WhaleStructure] = {}
        self._solved: dict[tuple[Cell, float, View], _Solved] = {}

    def set_visibility(self, range_factor: float) -> View:
        """Plan from now on with the camera's range times `range_factor` and the band it
        still covers (module docstring); the view (range, band)."""
        camera, rewards = self._clear
        self.range_factor = float(range_factor)
        if range_factor == 1.0:
            self.camera, self.rewards = camera, rewards
        else:
            r = camera.range_cells * float(range_factor)
            self.camera = replace(camera, range_cells=r)
            self.rewards = replace(rewards, band=standoff_in_range(rewards.band, r))
        self.view = (self.camera.range_cells, self.rewards.band, self.speed_factor)
        return self.view

    def set_speed_factor(self, speed_factor: float) -> View:
        """Plan from now on with forward moves at speed factor f = `speed_factor` (their
        energy E_f, module docstring; f >= 1: the whole thrusters); the view."""
        self.speed_factor = min(1.0, float(speed_factor))
        self.view = (self.view[0], self.view[1], self.speed_factor)
        return self.view

    def has_solved(self) -> bool:
        """Is any course solved, for any view? (The library is solved once, at the first
        view; a later view solves the courses asked for only.)"""
        return bool(self._solved)

    @staticmethod
    def library(speed_step: float) -> list[tuple[Cell, float]]:
        """The horizontal courses every other horizontal one is a quarter turn of: a still
        whale, and north at each speed level k * speed_step up to 1 cell per step."""
        levels = round(1.0 / speed_step)
        return [((0, 0, 0), 0.0)] + [(NORTH, k * speed_step) for k in range(1, levels + 1)]

    def known(self, direction: Cell, speed: float) -> bool:
        return (canonical_course(direction)[0], speed, self.view) in self._solved

    def model(self, direction: Cell, speed: float) -> WhaleMDP:
        """The canonical MDP of a course, to solve."""
        canon, _ = canonical_course(direction)
        st = self._structures.get((canon, self.view))
        if st is None:
            st = whale_structure(
                self.window, canon, self.camera, self.rewards, self.energy, self.speed_factor
            )
            self._structures[(canon, self.view)] = st
        return st.mdp(speed, self.gamma)

    def warm_start(self, direction: Cell, speed: float) -> NDArray[np.float64] | None:
        """Starting values for a new solve: those of the nearest speed solved for this
        canonical direction, else those of a still whale (the same in every direction),
        both at the current view; else those of the same course at another view."""
        canon, _ = canonical_course(direction)
        view = self.view
        near = [(abs(s - speed), s) for c, s, v in self._solved if c == canon and v == view]
        if near:
            return self._solved[(canon, min(near)[1], view)].values
        still = [x for (c, _, v), x in self._solved.items() if not any(c) and v == view]
        if still:
            return still[0].values
        other = [x for (c, s, _), x in self._solved.items() if c == canon and s == speed]
        return other[0].values if other else None  # the same course at another view

    def solved(
        self,
        wmdp: WhaleMDP,
        policy: NDArray[np.intp],
        values: NDArray[np.float64] | None,
        direction: Cell,
        final: bool = True,
    ) -> WhalePolicy:
        """The policy of a course just solved on `wmdp` (its canonical MDP); kept for reuse
        when `final` (a solve cut short by the time budget is not)."""
        if final:
            self._solved[(wmdp.direction, wmdp.speed, self.view)] = _Solved(wmdp, policy, values)
        k = canonical_course(direction)[1]
        return WhalePolicy(wmdp, policy, values, direction, wmdp.speed, k, *self.view)

    def policy(self, direction: Cell, speed: float) -> WhalePolicy:
        """The solved policy of a course (it must be known)."""
        canon, k = canonical_course(direction)
        s = self._solved[(canon, speed, self.view)]
        return WhalePolicy(s.wmdp, s.policy, s.values, direction, speed, k, *self.view)
