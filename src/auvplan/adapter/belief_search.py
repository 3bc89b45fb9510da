"""Looking for the whale over a longer horizon: macro-actions on the whale belief.

QMDP's information bonus (adapter/belief_tracking.py) needs the chance that the camera
detects the whale in the next steps when the vehicle takes an action a first and the best
continuation after it. Over all continuations, that is 7^(H-1) of them: a few steps at
most. Over a longer horizon T the vehicle needs to plan a trip, not a sequence of
twitches: to go where the belief says the whale will be and look there. This module
searches the continuations that are such trips, macro-actions m = (h1, k, h2):

    turn (the shorter way; a half-turn to the left) to the travel heading h1, move |k| cells
    along it (forward for k > 0, backward for k < 0; |k| <= reach), turn to the facing h2,
    then hold station, for T - 1 steps after a in all (a trip cut at the horizon),

every h1, h2 of the four horizontal headings and every k (k = 0: turn to h2 and hold), and
a move that would leave the mission area taken as a hover (the executive's guard). With
x_i(t) a forecast of particle i over the horizon (WhaleBelief.forecast: the belief's
motion model, its turns included, one sample a particle) and w_i its weight:

    P_T(detect | a) = max_m  1 - sum_i w_i prod_{t=1..T} (1 - P_d [round(x_i(t)) in view
                                                                  from pose_t(a, m)]),

the view being the camera's (Camera.sees), looked up in a table of the offsets within its
range. The forecast is of SEARCH_PARTICLES particles drawn from the belief by weight
(systematic resampling; all of them when it has fewer), each of weight 1/n. The trips
share their first steps, so the chance is computed over the tree of their prefixes
(:func:`sequence_tree`), each prefix looked along once.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvplan.world.grid import N_ACTIONS, N_HEADINGS, Cell, SimpleAction, action_effect
from auvplan.world.perception import Camera
from auvplan.world.whale_belief import WhaleBelief

SEARCH_PARTICLES = 200  # particles drawn from the belief for the forecast


def _turns(frm: int, to: int) -> list[int]:
    """The turns from heading `frm` to `to`, the shorter way (a half-turn to the left)."""
    diff = (to - frm) % N_HEADINGS
    if diff == 1:
        return [int(SimpleAction.TURN_RIGHT)]
    if diff == 3:
        return [int(SimpleAction.TURN_LEFT)]
    return [int(SimpleAction.TURN_LEFT)] * diff


@lru_cache(maxsize=64)
def macro_sequences(heading: int, horizon: int, reach: int) -> tuple[NDArray[np.int64], ...]:
    """Every first action followed by every macro-action of the module docstring, from
    `heading`, as simple actions (S, horizon), and the first action of each (S,); rows
    that are the same sequence are kept once."""
    T = max(1, int(horizon))
    rows: list[list[int]] = []
    for a in range(N_ACTIONS):
        h_a = int(action_effect(a, heading)[1])
        for h1 in range(N_HEADINGS):
            for k in range(-reach, reach + 1):
                if k == 0 and h1 != h_a:
                    continue  # k = 0 is "turn to h2 and hold", the same for every h1
                move = int(SimpleAction.FORWARD if k > 0 else SimpleAction.BACKWARD)
                trip = (_turns(h_a, h1) + [move] * abs(k)) if k else []
                h_end = h1 if k else h_a
                for h2 in range(N_HEADINGS):
                    seq = [a, *trip, *_turns(h_end, h2)]
                    seq = (seq + [int(SimpleAction.HOVER)] * T)[:T]
                    rows.append(seq)
    seqs = np.unique(np.asarray(rows, dtype=np.int64), axis=0)
    return seqs, seqs[:, 0].copy()


@lru_cache(maxsize=64)
def sequence_tree(heading: int, horizon: int, reach: int) -> tuple[NDArray[np.int64], ...]:
    """The sequences of :func:`macro_sequences` as a tree of their prefixes, so that a
    shared prefix is looked along once: node j (in depth order) is a prefix of
    `depth[j]` + 1 steps, `parent[j]` the prefix one step shorter (-1 for the first step)
    and `action[j]` its last action; `leaf[s]` is sequence s's node and `first[s]` its
    first action. Returns (parent, action, depth, leaf, first)."""
    seqs, first = macro_sequences(heading, horizon, reach)
    parent: list[int] = []
    action: list[int] = []
    depth: list[int] = []
    prev = np.full(len(seqs), -1, dtype=np.int64)
    for t in range(seqs.shape[1]):
        prefixes, node = np.unique(seqs[:, : t + 1], axis=0, return_inverse=True)
        base = len(parent)
        owner = np.zeros(len(prefixes), dtype=np.int64)
        owner[node.reshape(-1)] = np.arange(len(seqs))
        parent += prev[owner].tolist()
        action += prefixes[:, t].tolist()
        depth += [t] * len(prefixes)
        prev = base + node.reshape(-1).astype(np.int64)
    return (
        np.asarray(parent, dtype=np.int64),
        np.asarray(action, dtype=np.int64),
        np.asarray(depth, dtype=np.int64),
        prev,
        first,
    )


@lru_cache(maxsize=16)
def view_table(camera: Camera) -> tuple[NDArray[np.bool_], int]:
    """Camera.sees of every offset within the camera's range, by heading: a table
    (headings, 2R + 1, 2R + 1, 2R + 1) indexed by offset + R, and R = ceil(range)."""
    R = int(np.ceil(camera.range_cells))
    g = np.arange(-R, R + 1)
    off = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1)  # (n, n, n, 3)
    table = np.stack([camera.sees(off, h) for h in range(N_HEADINGS)])
    return np.ascontiguousarray(table), R


@njit(cache=True)
def _tree_miss(
    parent: NDArray[np.int64],
    cells: NDArray[np.int64],
    heads: NDArray[np.int64],
    depth: NDArray[np.int64],
    whale: NDArray[np.int64],
    table: NDArray[np.bool_],
    R: int,
    q: float,
) -> NDArray[np.float64]:
    """miss[j, i] = miss[parent[j], i] * (q if whale i, at node j's step depth[j], is in
    view from node j's pose (cells[j], heads[j]) else 1), nodes in depth order (miss of no
    prefix: 1): the chance that particle i goes unseen along prefix j, q = 1 - P_d."""
    J = parent.shape[0]
    N = whale.shape[0]
    miss = np.empty((J, N))
    for j in range(J):
        t = depth[j]
        for i in range(N):
            m = 1.0 if parent[j] < 0 else miss[parent[j], i]
            dx = whale[i, t, 0] - cells[j, 0]
            dy = whale[i, t, 1] - cells[j, 1]
            dz = whale[i, t, 2] - cells[j, 2]
            if -R <= dx <= R and -R <= dy <= R and -R <= dz <= R:
                if table[heads[j], dx + R, dy + R, dz + R]:
                    m *= q
            miss[j, i] = m
    return miss


def tree_poses(
    parent: NDArray[np.int64],
    action: NDArray[np.int64],
    depth: NDArray[np.int64],
    vehicle: Cell,
    heading: int,
    area: tuple[Cell, Cell] | None,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Each tree node's cell (J, 3) and heading (J,) after its last action, from (vehicle,
    heading), a move that would leave `area` taken as a hover."""
    J = len(parent)
    cells = np.empty((J, 3), dtype=np.int64)
    heads = np.empty(J, dtype=np.int64)
    lo = None if area is None else np.asarray(area[0])
    hi = None if area is None else np.asarray(area[1])
    for t in range(int(depth.max()) + 1 if J else 0):
        idx = np.flatnonzero(depth == t)
        if t == 0:
            cell = np.broadcast_to(np.asarray(vehicle, dtype=np.int64), (len(idx), 3))
            head = np.full(len(idx), heading, dtype=np.int64)
        else:
            cell, head = cells[parent[idx]], heads[parent[idx]]
        delta, new_h = action_effect(action[idx], head)
        nxt = cell + delta
        if lo is not None and hi is not None:
            inside = np.asarray(((nxt >= lo) & (nxt <= hi)).all(axis=1))
            nxt = np.where(inside[:, None], nxt, cell)
        cells[idx], heads[idx] = nxt, new_h
    return cells, heads


def search_chance(
    belief: WhaleBelief,
    rng: np.random.Generator,
    horizon: int,
    reach: int,
    vehicle: Cell,
    heading: int,
    camera: Camera,
    area: tuple[Cell, Cell] | None = None,
    particles: int = SEARCH_PARTICLES,
) -> NDArray[np.float64]:
    """P_T(detect | a) for each simple action a, T = `horizon` (module docstring): the
    forecast of `particles` particles drawn from `belief` with `rng`, macro-actions of up
    to `reach` cells, moves inside `area`."""
    if belief.n > particles:
        u = (rng.random() + np.arange(particles)) / particles
        idx = np.minimum(np.searchsorted(np.cumsum(belief.w), u), belief.n - 1)
        forecast = belief.forecast(horizon, rng, idx)
        weights = np.full(particles, 1.0 / particles)
    else:
        forecast, weights = belief.forecast(horizon, rng), belief.w
    return forecast_chance(forecast, weights, vehicle, heading, camera, reach, area)


def forecast_chance(
    forecast: NDArray[np.float64],
    weights: NDArray[np.float64],
    vehicle: Cell,
    heading: int,
    camera: Camera,
    reach: int,
    area: tuple[Cell, Cell] | None = None,
) -> NDArray[np.float64]:
    """P_T(detect | a) for each simple action a (module docstring) over a given forecast:
    `forecast` (n, T, 3) the particles' positions over the horizon, `weights` (n,)."""
    T = forecast.shape[1]
    parent, action, depth, leaf, first = sequence_tree(int(heading), T, int(reach))
    cells, heads = tree_poses(parent, action, depth, vehicle, heading, area)
    table, R = view_table(camera)
    miss = _tree_miss(
        parent,
        cells,
        heads,
        depth,
        np.ascontiguousarray(np.rint(forecast).astype(np.int64)),
        table,
        R,
        1.0 - float(camera.detection_prob),
    )
    chance = np.zeros(N_ACTIONS)
    np.maximum.at(chance, first, 1.0 - miss[leaf] @ weights)
    return chance
