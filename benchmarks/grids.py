"""Grid-world models shared by the benchmarks and the tests (built vectorised, no Python
loop over states).

The benchmark grid is an n x n x n cube of cells with six actions, moving one cell along
+x, -x, +y, -y, +z or -z; a move that would leave the cube keeps the vehicle where it is.
Cell (x, y, z) is state ``x + n * (y + n * z)``. One cell, the goal, is terminal
(absorbing with reward 0 once reached). Every move costs ``step_cost`` (energy) and a move
into the goal also earns ``goal_reward``:

    R(s, a) = -step_cost + goal_reward * [next_state(s, a) == goal].

With ``slip`` > 0 the intended move happens with probability 1 - slip and each of the four
perpendicular moves with probability slip / 4 (K = 5 successors per pair); rewards are then
the expected ones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvplan.mdp import TabularMDP

#: (axis, direction) of the six actions, in action order.
ACTIONS: tuple[tuple[int, int], ...] = ((0, 1), (0, -1), (1, 1), (1, -1), (2, 1), (2, -1))
ACTION_NAMES: tuple[str, ...] = ("+x", "-x", "+y", "-y", "+z", "-z")

DEFAULT_GAMMA = 0.95
DEFAULT_STEP_COST = 1.0
DEFAULT_GOAL_REWARD = 10.0


@dataclass(frozen=True)
class GridSpec:
    """The parameters of a cube grid (see the module docstring)."""

    n: int
    gamma: float = DEFAULT_GAMMA
    step_cost: float = DEFAULT_STEP_COST
    goal_reward: float = DEFAULT_GOAL_REWARD
    slip: float = 0.0
    goal_cell: tuple[int, int, int] | None = None

    @property
    def n_states(self) -> int:
        return self.n**3

    @property
    def goal_xyz(self) -> tuple[int, int, int]:
        """The goal's (x, y, z): ``goal_cell``, by default the interior cell
        (2n/3, n/3, n/2), so that optimal paths run in both index directions along every
        axis and no sweep order is favoured."""
        if self.goal_cell is not None:
            return self.goal_cell
        n = self.n
        return (2 * n // 3, n // 3, n // 2)

    @property
    def goal(self) -> int:
        """The goal's state index."""
        x, y, z = self.goal_xyz
        return x + self.n * (y + self.n * z)


def successor_table(n: int) -> NDArray[np.int32]:
    """(S, 6) int32 next cell of each deterministic move (off-grid moves stay)."""
    coords = np.indices((n, n, n), dtype=np.int64)[::-1].reshape(3, -1)  # x, y, z of cell s
    S = n**3
    out = np.empty((S, len(ACTIONS)), dtype=np.int32)
    stride = (1, n, n * n)
    for a, (axis, d) in enumerate(ACTIONS):
        c = coords[axis] + d
        ok = (c >= 0) & (c < n)
        out[:, a] = np.where(ok, np.arange(S) + d * stride[axis], np.arange(S))
    return out


def cube_grid(spec: GridSpec) -> TabularMDP:
    """The :class:`TabularMDP` of ``spec`` (deterministic, K = 1, when ``slip`` is 0)."""
    S = spec.n_states
    det = successor_table(spec.n)
    terminal = np.zeros(S, dtype=bool)
    terminal[spec.goal] = True
    if spec.slip == 0.0:
        reward = -spec.step_cost + spec.goal_reward * (det == spec.goal)
        return TabularMDP.deterministic(det, reward, spec.gamma, terminal, ACTION_NAMES)
    # perpendicular moves: the four actions on the two other axes
    perp = np.array([[b for b in range(6) if ACTIONS[b][0] != ACTIONS[a][0]] for a in range(6)])
    ns = np.concatenate([det[:, :, None], det[:, perp]], axis=2)  # (S, 6, 5)
    prob = np.empty(ns.shape)
    prob[:, :, 0] = 1.0 - spec.slip
    prob[:, :, 1:] = spec.slip / 4.0
    reward = (prob * (-spec.step_cost + spec.goal_reward * (ns == spec.goal))).sum(axis=2)
    return TabularMDP(ns.astype(np.int32), prob, reward, spec.gamma, terminal, ACTION_NAMES)


def grid(n: int, gamma: float = DEFAULT_GAMMA, slip: float = 0.0) -> TabularMDP:
    """Shorthand for ``cube_grid(GridSpec(n, gamma, slip=slip))``."""
    return cube_grid(GridSpec(n, gamma, slip=slip))


def lower_bound(mdp: TabularMDP) -> NDArray[np.float64]:
    """The start V0 = min(0, min R) / (1 - gamma) (0 at terminal states), as
    ``value_iteration(V0="lower-bound")`` uses it; for the numpy peer's same start."""
    low = min(0.0, float(mdp.reward.min())) / (1.0 - mdp.gamma)
    return np.where(mdp.terminal_mask, 0.0, low)


def numpy_layouts(
    mdp: TabularMDP,
) -> dict[str, tuple[NDArray[np.intp], NDArray[np.float64]]]:
    """The (next, R) arrays of a K = 1 model for the plain numpy loop, in both layouts:
    ``"SA"`` (S, A) as stored, ``"AS"`` (A, S) transposed (contiguous); intp indices (numpy
    converts any other index dtype to intp on every fancy-indexing call)."""
    if mdp.n_successors != 1:
        raise ValueError("the numpy loop peer is for deterministic (K = 1) models")
    nxt = np.ascontiguousarray(mdp.next_state[:, :, 0], dtype=np.intp)
    R = np.ascontiguousarray(mdp.reward)
    return {
        "SA": (nxt, R),
        "AS": (np.ascontiguousarray(nxt.T), np.ascontiguousarray(R.T)),
    }


def distance_to_goal(spec: GridSpec) -> NDArray[np.int64]:
    """Manhattan distance of every cell to the goal (the optimal number of moves)."""
    coords = np.indices((spec.n,) * 3, dtype=np.int64)[::-1].reshape(3, -1)
    goal = np.array(spec.goal_xyz, dtype=np.int64)[:, None]
    return np.abs(coords - goal).sum(axis=0)


def optimal_values(spec: GridSpec) -> NDArray[np.float64]:
    """V* of the deterministic grid in closed form. From a cell d moves from the goal the
    shortest path earns -c (1 - g^d) / (1 - g) + g^(d-1) G; any longer path pays more and
    reaches the goal later, and never reaching it earns -c / (1 - g), less still (G > 0).
    V* = 0 at the goal."""
    d = distance_to_goal(spec).astype(np.float64)
    g, c, G = spec.gamma, spec.step_cost, spec.goal_reward
    V = -c * (1.0 - g**d) / (1.0 - g) + g ** (d - 1.0) * G
    V[spec.goal] = 0.0
    return V
