"""The pipeline mission's reward for a step of the true world, grid or continuous: one
definition for every environment (gym/pipeline_env.py, gym/pipeline_continuous_env.py).

The reward table is the pipeline MDP's (adapter/pipeline.py, thesis 5.2):
:func:`~auvplan.adapter.pipeline.transition_reward` r(p, c, c'), the function the MDP's
rows are built from, for one move from map cell c to c' in phase p. A step of the truth
passes the cells c_0 (where it started), c_1, ..., c_k (each cell it entered, in order;
on the grid k <= 1, one cell a step; in metres as many as the vehicle crossed), and pays

    r = sum_i r(p_{i-1}, c_{i-1}, c_i)  -  energy_per_wh * E

with p_i = p_{i-1} + 1 when c_i completes phase p_{i-1} (``leg_done``, the MDP's phase
rule) and E the step's electrical energy [Wh] with the true current (what the battery
pays). Because r pays progress along the leg by cells (+level per cell forward, -top per
cell back), any sequence of cells that returns where it started earns at most 0 before
energy: crossing a cell boundary to and fro cannot farm reward.

Shaping in metres. Within a 5 m cell that table is flat, which leaves a learner in the
continuous world without a signal for seconds at a time. :func:`shaping` adds the
potential-based term of Ng, Harada & Russell (1999),

    F = w (D(p, x) - D(p', x')) / s,

with D the distance still to go in metres (world/pipeline_geometry.py): in the approach
|x - entrance| + the pipeline's length; on leg j what is left of it and of the later legs,
plus the offset hypot(cross-track, depth error) from the leg; 0 when done. It is in cells
(÷ the cell size s, the table's unit) and weighted by w. A potential's differences add up
to D(start) - D(end) over an episode, so it changes no policy's ranking on an undiscounted
episode (Ng et al.'s theorem); it pays the same progress the table pays, metre by metre,
and charges the drift from the leg as distance.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from itertools import pairwise

import numpy as np

from auvplan.adapter.pipeline import (
    PipelineRewardSpec,
    SensorLevels,
    leg_done,
    transition_reward,
)
from auvplan.world.grid import Cell
from auvplan.world.objects import Pipeline
from auvplan.world.pipeline_geometry import LegGeometry

__all__ = ["cells_reward", "distance_to_go", "shaping", "step_reward"]


@lru_cache(maxsize=1 << 16)
def _table(
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    phase: int,
    cell: Cell,
    next_cell: Cell,
) -> tuple[float, bool]:
    """r(p, c, c') and whether c' completes phase p (memoised: the arguments are frozen)."""
    r = transition_reward(pipeline, sensor, rewards, phase, cell, next_cell)
    done = bool(leg_done(pipeline, sensor.view, phase, np.asarray([next_cell]))[0])
    return r, done


def cells_reward(
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    phase: int,
    cells: Sequence[Cell],
) -> tuple[float, int]:
    """The table's reward along the cells passed, c_0 first, and the phase after them
    (module docstring); energy excluded."""
    total = 0.0
    n_legs = len(pipeline.segments)
    for before, after in pairwise(cells):
        if phase > n_legs:
            break
        r, done = _table(pipeline, sensor, rewards, phase, before, after)
        total += r
        if done:
            phase += 1
    return total, phase


def step_reward(
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    phase: int,
    cells: Sequence[Cell],
    energy_wh: float,
) -> tuple[float, int]:
    """r = sum_i r(p_{i-1}, c_{i-1}, c_i) - energy_per_wh * E (module docstring), and the
    phase after the step."""
    r, phase = cells_reward(pipeline, sensor, rewards, phase, cells)
    return r - rewards.energy_per_wh * energy_wh, phase


def distance_to_go(geometry: LegGeometry, n_legs: int) -> float:
    """D(p, x) of the module docstring, in metres."""
    if geometry.phase > n_legs:
        return 0.0
    if geometry.phase == 0:
        return geometry.to_go_m
    return geometry.to_go_m + geometry.offset_m


def shaping(
    before: LegGeometry, after: LegGeometry, n_legs: int, cell_size_m: float, weight: float
) -> float:
    """F = w (D(p, x) - D(p', x')) / s (module docstring)."""
    if weight == 0.0:
        return 0.0
    gain = distance_to_go(before, n_legs) - distance_to_go(after, n_legs)
    return weight * gain / cell_size_m
