"""An admissible heuristic for the pipeline MDP (adapter/pipeline.py), for the goal-directed
planners (``adapter.algorithm: lrtdp | lao_star``; auvplan.mdp.goal_directed).

The MDP maximises discounted reward, so admissible means an upper bound: h(s) >= V*(s) for
every state, h = 0 at `done`. The bound ignores currents (they only add energy, k >= 0),
a thruster loss's slower forward moves (E_f >= E, adapter/pipeline.py) and obstacles, and
counts distances on the map.

**Steps.** A step moves the vehicle at most one cell along one axis, and a believed current
pushes it at most one more: with m = 2 when the model has currents (K = 2), else m = 1, a
step changes the L1 distance to a cell or a box, and the Chebyshev distance to a leg, by at
most m. So from cell c the approach needs at least d0 = max(1, ceil(|c - entrance|_1 / m))
steps; leg j at least max(1, ceil(dist_1(c, G_j) / m)), G_j the box of cells that complete
it (within the sensor's view of its end, at or past it; adapter/search.py ``goal_box``); a
leg j >= 2, entered from the end of leg j - 1 (within the view of it, so its progress
u <= view), at least s_j = max(1, ceil(max(0, L_j - view) / m)); leg 1, entered at the
entrance (u = 0), s_1 = max(1, ceil(L_1 / m)). d_end(s) is the sum over the phase and the
legs after it: no trajectory reaches `done` in fewer transitions. A cell at offset o > view
from its leg needs k = ceil((o - view) / m) steps to see it again: its first k - 1
transitions all land out of the sensor's view.

**Rewards.** With top = level(0) and Phi(s) = top * u(s), every tracking reward is
Phi(s') - Phi(s) plus an excess: at most sigma_in = max(0, max(levels) - top) in view (an
advance earns level, going back costs exactly top), at most sigma_out = lost + max(0, -top)
out of view. Summed with discounts over a leg, sum_t gamma^t (Phi_t+1 - Phi_t) =
-Phi_0 + sum_t w_t Phi_t with weights w_t >= 0 that sum to 1, so at most
max(top L_j, 0) - top u(s) on the current leg and |top| L_j on each later leg; the excess is
at most sigma_out G(k - 1) + sigma (1 / (1 - gamma) - G(k - 1)), with
sigma = max(0, sigma_in, sigma_out), G(n) = (1 - gamma^n) / (1 - gamma) (with the thesis's
values sigma = 0, sigma_out = -2: the camera's -2 for every step that must be spent out of
its view). The entrance and the completion bonus come once, at transition d0 - 1 and
d_end - 1 at the earliest; every step costs at least e_min = energy_per_wh * min_a,h
E(a, h) (still water), for at least d_end steps. So

    h(s) = max(0, entrance) gamma^(d0 - 1) [phase 0]
         + max(top L_p, 0) - top u(s) + excess(s) [phase p >= 1]
         + sum_{later legs} |top| L_j + max(0, completion) gamma^(d_end - 1)
         - e_min G(d_end)

(for e_min < 0 the last term is -e_min / (1 - gamma); in phase 0 the excess is
sigma / (1 - gamma)). It is the energy-weighted map distance to the goals, in the MDP's
reward units; tests/test_adapter_scale.py checks h >= V* on every state against value
iteration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvplan.adapter.pipeline import _A, _H, PipelineMDP, PipelineRewardSpec, SensorLevels
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import N_HEADINGS
from auvplan.world.objects import Pipeline, PipelineSegment


def pipeline_heuristic(
    pm: PipelineMDP, rewards: PipelineRewardSpec, energy: EnergyModel, K: int
) -> NDArray[np.float64]:
    """h (S,) of the module docstring for the pipeline MDP `pm` (K successors a step)."""
    h = np.zeros(pm.mdp.n_states)
    for box in pm.boxes:
        val = phase_bound(
            pm.pipeline, pm.sensor, rewards, energy, pm.mdp.gamma, K, box.phase, box.cells()
        )
        h[box.offset : box.offset + box.n_states] = np.repeat(val, N_HEADINGS)
    h[pm.done] = 0.0
    return h


def phase_bound(
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    energy: EnergyModel,
    gamma: float,
    K: int,
    p: int,
    cells: NDArray[np.int64],
) -> NDArray[np.float64]:
    """h of the module docstring at the states (p, c) of the given `cells` (n, 3), any
    heading: the upper bound of the value of the rest of the route from there."""
    segs = pipeline.segments
    m = 2 if K >= 2 else 1
    top = float(sensor.levels[0])
    sigma_out = float(sensor.lost) + max(0.0, -top)
    sigma = max(0.0, max(sensor.levels) - top, sigma_out)
    e_min = rewards.energy_per_wh * float(np.min(energy.step_energy(_A, _H)))
    L = [s.length for s in segs]
    steps = [max(1, -(-L[0] // m))] + [max(1, -(-max(0, n - sensor.view) // m)) for n in L[1:]]
    completion = max(0.0, rewards.completion)

    def G(n: NDArray[np.int64]) -> NDArray[np.float64]:
        return np.asarray((1.0 - gamma**n) / (1.0 - gamma), dtype=np.float64)

    excess: NDArray[np.float64] | float = sigma / (1.0 - gamma)
    if p == 0:
        dist = np.abs(cells - np.asarray(pipeline.entrance)).sum(axis=1)
        d = np.maximum(1, -(-dist // m))
        pos = max(0.0, rewards.entrance) * gamma ** (d - 1.0)
    else:
        seg = segs[p - 1]
        lo, hi = _goal_box(seg, sensor.view)
        gap = np.maximum(lo - cells, 0) + np.maximum(cells - hi, 0)
        d = np.maximum(1, -(-gap.sum(axis=1) // m))
        u = seg.along(cells)
        pos = max(top * L[p - 1], 0.0) - top * u
        k = -(-np.maximum(seg.offset(cells) - sensor.view, 0) // m)
        out = G(np.maximum(k - 1, 0))
        excess = sigma_out * out + sigma * (1.0 / (1.0 - gamma) - out)
    d_end = d + sum(steps[p:])  # the legs after phase p
    val = pos + excess + abs(top) * sum(L[p:]) + completion * gamma ** (d_end - 1.0)
    if e_min >= 0.0:
        return np.asarray(val - e_min * G(d_end), dtype=np.float64)
    return np.asarray(val - e_min / (1.0 - gamma), dtype=np.float64)


def _goal_box(seg: PipelineSegment, view: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The cells that complete the leg (adapter/search.py ``goal_box``, not clipped to the
    grid: a larger box, so the distance to it is still a lower bound)."""
    end = np.asarray(seg.end, dtype=np.int64)
    lo, hi = end - view, end + view
    ax = seg.axis
    if seg.direction[ax] > 0:
        lo[ax] = end[ax]
    else:
        hi[ax] = end[ax]
    return lo, hi
