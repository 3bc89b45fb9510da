"""Planning on the whale belief: QMDP over the relative whale MDP, or POMCP online.

Courses. The relative whale MDP (adapter/whale.py) assumes the whale swims one axis
direction d at speed s. The belief tracker solves it once for every course the belief can
hold: d in {+x, -x, +y, -y, +z (down), -z (up)} and s in {0.5, 1}, plus the still whale (13 models,
each warm-started from the last). A particle's course is the dominant axis of its velocity,
speed rounded to the nearer of 0.5 and 1 (still below 0.25 cells per step).

QMDP (Littman, Cassandra & Kaelbling 1995). With particle weights w_i, relative states
s_i = (clip(vehicle - round(p_i), -W, W), heading) and course models b(i):

    a* = argmax_a [ sum_i w_i Q_b(i)(s_i, a) + look_bonus * P_H(detect | a) ],

QMDP assumes the whale's state is known after one step, so by itself it never plans a look
for its own sake. The second term, an information bonus, does: P_H(detect | a) is the chance
that the camera detects the whale at least once in the next H = look_horizon steps when a
is taken first and the best continuation after it (detection_chance: the particles moved
straight along their velocity, each look detecting with P_d what is in its view), so the
vehicle turns and moves to look where the belief says the whale is when it has not been
seen, and keeps it in view when it has. `look_bonus` (belief.look_bonus) is in reward units;
0 is plain QMDP.

Energy. A step's reward already charges its energy, but QMDP's values of the cheap actions
(hover, turn) and the dear ones (forward, backward, up, down) are often within a fraction of
a step's reward when the whale is in view and well tracked. With `energy_slack` e > 0 the
vehicle takes the action of least energy among those whose value is within e * C of the
best, C the belief's chance that holding station keeps detecting the whale at each of the
next H steps (hold_confidence):

    a* = argmin_{a : value(a) >= max_a' value(a') - e * C} E(a)   (ties: the larger value),
    C  = sum_i w_i prod_{t=1..H} P_d [p_i + t v_i in view from the pose held],

so the vehicle saves energy only while the whale is sure to stay in sight (C near 1 at
100 % perception, at most P_d^H below it), and plans as plain QMDP when it is not.

Search. The follower may add a longer look-ahead over trips (adapter/belief_search.py) as
`search` (a value per action), and may keep to the actions `allowed` (those of a low
collision_risk).

POMCP (mdp/pomcp.py) searches the histories of the same problem: the vehicle's simple
actions, the belief's motion model for the whale, the camera's observation model, the whale
MDP's reward; its rollouts follow the QMDP action of the single sampled state.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvplan.adapter.adapter import solve
from auvplan.adapter.record import ReplanRecord
from auvplan.adapter.whale import WhaleMDP, WhaleRewardSpec, build_whale_mdp, whale_reward
from auvplan.mdp.pomcp import pomcp
from auvplan.mission.mission import Mission
from auvplan.mission.schema import WhaleMission
from auvplan.world.grid import N_ACTIONS, N_HEADINGS, Cell, action_effect
from auvplan.world.perception import Camera
from auvplan.world.whale_belief import WhaleBelief

AXES: tuple[Cell, ...] = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))
SPEEDS = (0.5, 1.0)
STILL = 2 * len(AXES)  # the index of the still whale's model


def course_index(vel: NDArray[np.float64]) -> NDArray[np.int64]:
    """The course model of each velocity (n, 3): axis * 2 + speed bucket, STILL if slow."""
    v = np.asarray(vel, dtype=np.float64)
    axis = np.abs(v).argmax(axis=1)
    sign = np.take_along_axis(v, axis[:, None], axis=1)[:, 0] < 0
    speed = np.linalg.norm(v, axis=1)
    bucket = (speed > 0.75).astype(np.int64)
    idx = (2 * axis + sign) * 2 + bucket
    return np.where(speed < 0.25, STILL, idx).astype(np.int64)


@dataclass
class CourseModels:
    """The relative whale MDP solved for every course, with its action values Q."""

    models: list[WhaleMDP]
    Q: NDArray[np.float64]  # (courses, states, actions)
    record: ReplanRecord

    @property
    def window(self) -> int:
        return self.models[0].window

    def states(self, vehicle: Cell, heading: int, whales: NDArray[np.float64]) -> NDArray[np.int64]:
        """Relative state index of the vehicle against each whale position (n, 3)."""
        W = self.window
        n = 2 * W + 1
        rel = np.clip(np.asarray(vehicle) - np.rint(whales).astype(np.int64), -W, W) + W
        return ((rel[:, 0] * n + rel[:, 1]) * n + rel[:, 2]) * N_HEADINGS + heading


def course_models(mission: Mission, spec: Any, seed: int, step: int) -> CourseModels:
    """Solve the relative whale MDP for every course (see module docstring)."""
    t0 = time.perf_counter()
    m = mission.spec.mission
    assert isinstance(m, WhaleMission) and mission.camera is not None
    rewards = WhaleRewardSpec.of(m)
    courses = [(d, s) for d in AXES for s in SPEEDS] + [((0, 0, 0), 0.0)]
    models, Qs, V, iterations = [], [], None, 0
    for d, s in courses:
        wm = build_whale_mdp(m.window, d, s, mission.camera, rewards, mission.energy, spec.gamma)
        sol = solve(wm.mdp, spec, 0, seed, V)
        assert sol.V is not None
        V, iterations = sol.V, iterations + sol.iterations
        models.append(wm)
        Qs.append(wm.mdp.q_values(V))
    n = models[0].mdp.n_states
    record = ReplanRecord(
        f"whale perceived: belief tracker models for {len(courses)} courses",
        step,
        time.perf_counter() - t0,
        n * len(courses),
        spec.algorithm,
        1,
        True,
        iterations,
    )
    return CourseModels(models, np.stack(Qs), record)


def qmdp_action(
    models: CourseModels,
    belief: WhaleBelief,
    vehicle: Cell,
    heading: int,
    camera: Camera,
    look_bonus: float = 0.0,
    horizon: int = 1,
    area: tuple[Cell, Cell] | None = None,
    energy: NDArray[np.float64] | None = None,
    slack: float = 0.0,
    search: NDArray[np.float64] | None = None,
    allowed: NDArray[np.bool_] | None = None,
) -> int:
    """a* = argmax_a [sum_i w_i Q_b(i)(s_i, a) + look_bonus * P_H(detect | a)
    + search_a] (module docstring), `search` the search bonus of each action (none by
    default), over the actions `allowed` (all by default, and when none is); with
    `energy` (Wh of each action) and `slack` > 0, the action of least energy among those
    within `slack` * hold_confidence of the best value."""
    s = models.states(vehicle, heading, belief.pos)
    q = models.Q[course_index(belief.vel), s]  # (n, actions)
    value = belief.w @ q
    if look_bonus > 0.0:
        value = value + look_bonus * detection_chance(
            belief, vehicle, heading, camera, horizon, area
        )
    if search is not None:
        value = value + search
    if allowed is not None and allowed.any():
        value = np.where(allowed, value, -np.inf)
    if energy is None or slack <= 0.0:
        return int(np.argmax(value))
    slack *= hold_confidence(belief, vehicle, heading, camera, horizon)
    near = np.flatnonzero(value >= value.max() - slack)
    return int(near[np.lexsort((-value[near], energy[near]))[0]])


def detection_chance(
    belief: WhaleBelief,
    vehicle: Cell,
    heading: int,
    camera: Camera,
    horizon: int = 1,
    area: tuple[Cell, Cell] | None = None,
) -> NDArray[np.float64]:
    """P_H(detect | a) for each simple action a: the chance that the camera detects the
    whale at least once in the next `horizon` steps when a is taken first and the best
    continuation after it,

        P_H(detect | a) = max over a_2..a_H of  1 - sum_i w_i prod_t (1 - P_d [p_i + t v_i
                          in view from pose_t]),

    with the particles moved straight along their velocity (no turns within the horizon)
    and a move that would leave `area` taken as a hover (the executive's guard)."""
    H = max(1, int(horizon))
    # the view depends on a particle only through its cells round(p + t v), t = 1..H:
    # particles with the same cells are looked at once, with their weights summed
    t_ahead = np.arange(1, H + 1, dtype=np.float64)[None, :, None]
    ahead = np.rint(belief.pos[:, None, :] + t_ahead * belief.vel[:, None, :]).astype(np.int64)
    paths, which = np.unique(ahead.reshape(belief.n, -1), axis=0, return_inverse=True)
    w = np.bincount(which.reshape(-1), weights=belief.w, minlength=len(paths))
    paths = paths.reshape(len(paths), H, 3)
    cells = np.asarray([vehicle], dtype=np.int64)
    heads = np.asarray([heading], dtype=np.int64)
    miss = np.ones((1, len(paths)))  # per pose sequence and path: P(no detection so far)
    lo = None if area is None else np.asarray(area[0])
    hi = None if area is None else np.asarray(area[1])
    for t in range(1, H + 1):
        delta, new_h = action_effect(np.arange(N_ACTIONS)[None, :], heads[:, None])
        nxt = cells[:, None, :] + delta  # (seqs, A, 3)
        if lo is not None and hi is not None:
            inside = np.asarray(((nxt >= lo) & (nxt <= hi)).all(axis=-1))
            nxt = np.where(inside[..., None], nxt, cells[:, None, :])
        cells, heads = nxt.reshape(-1, 3), new_h.reshape(-1)
        # many sequences reach the same pose (a turn and its opposite): look from each once
        pose, seq_pose = np.unique(np.column_stack([cells, heads]), axis=0, return_inverse=True)
        whale = paths[:, t - 1]  # (paths, 3)
        view = camera.sees(whale[None, :, :] - pose[:, None, :3], pose[:, 3:4])
        miss = np.repeat(miss, N_ACTIONS, axis=0) * (
            1.0 - camera.detection_prob * view[seq_pose.reshape(-1)]
        )
    chance = 1.0 - miss @ w  # (A^H,), first action the slowest index
    return np.asarray(chance.reshape(N_ACTIONS, -1).max(axis=1), dtype=np.float64)


def collision_risk(
    belief: WhaleBelief, vehicle: Cell, heading: int, radius: int
) -> NDArray[np.float64]:
    """For each simple action a, the belief's chance that the whale, one step on (each
    particle moved along its velocity), is within Chebyshev distance `radius` of the cell
    a moves to: sum_i w_i [|cell(a) - round(p_i + v_i)|_inf <= radius]."""
    delta, _ = action_effect(np.arange(N_ACTIONS), heading)
    return belief.share_near(np.asarray(vehicle, dtype=np.int64) + delta, radius)


def hold_confidence(
    belief: WhaleBelief, vehicle: Cell, heading: int, camera: Camera, horizon: int = 1
) -> float:
    """The belief's chance that the camera, held where it is, detects the whale at each of
    the next `horizon` steps: sum_i w_i prod_{t=1..H} P_d [p_i + t v_i in view] (the
    particles moved straight along their velocity)."""
    hit = np.ones(belief.n)
    for t in range(1, max(1, int(horizon)) + 1):
        whale = belief.cells_at(t)
        hit *= camera.detection_prob * camera.in_view_many(vehicle, heading, whale)
    return float(belief.w @ hit)


@dataclass(frozen=True)
class _WhaleProblem:
    """The generative model POMCP searches: (vehicle cell, heading, whale p, whale v)."""

    models: CourseModels
    belief: WhaleBelief
    camera: Any
    rewards: WhaleRewardSpec
    energy: Any
    area: tuple[Cell, Cell]

    def step(self, state: Any, a: int, rng: np.random.Generator) -> tuple[Any, Any, float, bool]:
        cell, h, p, v = state
        delta, new_h = action_effect(a, h)
        nxt = (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))
        lo, hi = self.area
        whale = tuple(int(x) for x in np.rint(p))
        if not all(lo[i] <= nxt[i] <= hi[i] for i in range(3)) or nxt == whale:
            nxt = cell
        m = self.belief.motion
        if rng.random() < m.turn_prob:
            ang, sp = rng.uniform(0, 2 * np.pi), rng.uniform(0, m.max_speed)
            v = (sp * np.cos(ang), sp * np.sin(ang), 0.0)
        p = (p[0] + v[0], p[1] + v[1], p[2] + v[2])
        whale = tuple(int(x) for x in np.rint(p))
        rel = np.array([nxt[i] - whale[i] for i in range(3)])
        h2 = int(new_h)
        seen = bool(self.camera.sees(-rel, h2)) and rng.random() < self.camera.detection_prob
        r = float(whale_reward(rel, h2, self.camera, self.rewards))
        r -= self.rewards.energy_per_wh * float(self.energy.step_energy(a, h))
        return (nxt, h2, p, v), (whale if seen else None), r, False

    def rollout(self, state: Any) -> int:
        cell, h, p, v = state
        s = self.models.states(cell, h, np.asarray([p]))
        b = course_index(np.asarray([v]))
        return int(np.argmax(self.models.Q[b[0], s[0]]))


def pomcp_action(
    models: CourseModels,
    belief: WhaleBelief,
    vehicle: Cell,
    heading: int,
    mission: Mission,
    settings: Any,
    rng: np.random.Generator,
    gamma: float,
) -> int:
    """The POMCP action from the belief's particles (module docstring)."""
    m = mission.spec.mission
    assert isinstance(m, WhaleMission)
    area = (m.area.lo, m.area.hi)
    rewards = WhaleRewardSpec.of(m)
    problem = _WhaleProblem(models, belief, mission.camera, rewards, mission.energy, area)
    k = min(belief.n, 200)
    idx = rng.choice(belief.n, size=k, p=belief.w)
    particles = [(vehicle, heading, tuple(belief.pos[i]), tuple(belief.vel[i])) for i in idx]
    result = pomcp(
        problem.step,
        particles,
        N_ACTIONS,
        problem.rollout,
        rng,
        gamma=gamma,
        simulations=settings.simulations,
        depth=settings.depth,
    )
    return result.action
