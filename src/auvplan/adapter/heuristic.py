"""An admissible heuristic for the pipeline MDP (adapter/pipeline.py), for the goal-directed
planners (``adapter.algorithm: lrtdp | lao_star``; auvplan.mdp.goal_directed).

The MDP maximises discounted reward, so admissible means an upper bound: h(s) >= V*(s) for
every state, h = 0 at `done`. The bound ignores currents (they only add energy, k >= 0)
and obstacles, and counts distances on the map.

**Steps.** A step moves the vehicle at most one cell along one axis, and a believed current
pushes it at most one more: with m = 2 when the model has currents (K = 2), else m = 1, a
step changes the L1 distance to a cell, and the progress u along an (axis-aligned) leg, by
at most m. So from cell c the approach needs at least d0 = max(1, ceil(|c - entrance|_1 / m))
steps; leg j, from progress u, at least max(1, ceil((L_j - u) / m)); a leg j >= 2, entered
from the end of leg j - 1 (within the sensor's view of it, so u <= view), at least
s_j = max(1, ceil(max(0, L_j - view) / m)); leg 1, entered at the entrance (u = 0),
s_1 = max(1, ceil(L_1 / m)). d_end(s) is the sum over the phase and the legs after it: no
trajectory reaches `done` in fewer transitions.

**Rewards.** With top = level(0) and Phi(s) = top * u(s), every tracking reward is at most
Phi(s') - Phi(s) + sigma, sigma = max(0, lost, max(levels) - top) (0 with the thesis's
values): an advance in view earns level <= top + sigma, going back costs exactly top, and a
step out of view earns lost. Summed with discounts over a leg, sum_t gamma^t (Phi_t+1 -
Phi_t) = -Phi_0 + sum_t w_t Phi_t with weights w_t >= 0 that sum to 1, so at most
max(top L_j, 0) - top u(s) on the current leg and |top| L_j on each later leg. The
entrance and the completion bonus come once, at transition d0 - 1 and d_end - 1 at the
earliest; every step costs at least e_min = energy_per_wh * min_a,h E(a, h) (still water),
for at least d_end steps. So

    h(s) = max(0, entrance) gamma^(d0 - 1) [phase 0]
         + max(top L_p, 0) - top u(s) [phase p >= 1] + sum_{later legs} |top| L_j
         + max(0, completion) gamma^(d_end - 1) + sigma / (1 - gamma)
         - e_min (1 - gamma^d_end) / (1 - gamma)

(for e_min < 0 the last term is -e_min / (1 - gamma)). It is the energy-weighted map
distance to the goals, in the MDP's reward units; tests/test_adapter_scale.py checks
h >= V* on every state against value iteration.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from auvplan.adapter.pipeline import _A, _H, PipelineMDP, PipelineRewardSpec
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import N_HEADINGS


def pipeline_heuristic(
    pm: PipelineMDP, rewards: PipelineRewardSpec, energy: EnergyModel, K: int
) -> NDArray[np.float64]:
    """h (S,) of the module docstring for the pipeline MDP `pm` (K successors a step)."""
    gamma = pm.mdp.gamma
    sensor, segs = pm.sensor, pm.pipeline.segments
    m = 2 if K >= 2 else 1
    top = float(sensor.levels[0])
    sigma = max(0.0, float(sensor.lost), max(sensor.levels) - top)
    e_min = rewards.energy_per_wh * float(np.min(energy.step_energy(_A, _H)))
    L = [s.length for s in segs]
    steps = [max(1, -(-L[0] // m))] + [max(1, -(-max(0, n - sensor.view) // m)) for n in L[1:]]
    tail_steps = [sum(steps[p:]) for p in range(len(L) + 1)]  # the legs after phase p
    tail_track = [abs(top) * sum(L[p:]) for p in range(len(L) + 1)]
    h = np.zeros(pm.mdp.n_states)
    completion = max(0.0, rewards.completion)
    for box in pm.boxes:
        cells = box.cells()
        p = box.phase
        if p == 0:
            dist = np.abs(cells - np.asarray(pm.pipeline.entrance)).sum(axis=1)
            d = np.maximum(1, -(-dist // m))
            pos = max(0.0, rewards.entrance) * gamma ** (d - 1.0)
        else:
            u = segs[p - 1].along(cells)
            d = np.maximum(1, np.ceil((L[p - 1] - u) / m)).astype(np.int64)
            pos = max(top * L[p - 1], 0.0) - top * u
        d_end = d + tail_steps[p]
        val = pos + tail_track[p] + completion * gamma ** (d_end - 1.0)
        if sigma > 0.0:
            val = val + sigma / (1.0 - gamma)
        if e_min >= 0.0:
            val = val - e_min * (1.0 - gamma**d_end) / (1.0 - gamma)
        else:
            val = val - e_min / (1.0 - gamma)
        h[box.offset : box.offset + box.n_states] = np.repeat(val, N_HEADINGS)
    h[pm.done] = 0.0
    return h
