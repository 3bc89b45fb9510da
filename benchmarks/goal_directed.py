"""Goal-directed planners against full value iteration, one start to one goal.

The model is the benchmark cube grid (:mod:`benchmarks.grids`: n^3 cells, six moves, one
terminal goal cell at (2n/3, n/3, n/2), step cost 1, goal reward 10, gamma 0.95), from the
corner cell 0; deterministic (K = 1) or with slip 0.1 (K = 5). Each planner runs side by
side in one process, after a tiny warm-up run that loads the numba kernels:

* ``value_iteration`` (symmetric Gauss-Seidel from the lower bound, the adapter's cold
  solver) and plain Jacobi from zero, both to epsilon = 1e-3 over every state;
* ``lrtdp`` and ``lao_star`` with the default heuristic max(0, R_max) / (1 - gamma) and
  with an informed admissible one, the deterministic grid's closed-form V* (an upper bound
  on the slip grid's V*: no path reaches the goal in fewer moves);
* ``topological_value_iteration(start=0)``.

Columns: seconds (median of the repeats), the ratio to symmetric Gauss-Seidel VI, the
states touched (Q rows evaluated) and their share of S, and V(start) against VI's.

The second table is the adapter's own model: the pipeline MDP with headings
(adapter/pipeline.py) on an n^3 world, one leg near the seabed with every cell in its
phase's box (no planning margin: 4 n^3 states), the vehicle at a start in the tracking
phase, the goal its absorbing `done` state. LRTDP and ILAO* start from the admissible
heuristic of adapter/heuristic.py; full value iteration (symmetric Gauss-Seidel from the
lower bound: the fastest full solver here, 9 sweeps at 100^3) solves every state. Two
starts: at the leg's first cell, heading away from it (a turn, then the leg), and far from
it (40 % of the world away, out of the camera's view). Build time is not counted (the
same for every solver).

Run: ``python -m benchmarks.goal_directed`` (``--quick`` for 40^3 only).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from auvplan.mdp import (
    TabularMDP,
    lao_star,
    lrtdp,
    topological_value_iteration,
    value_iteration,
)
from benchmarks.common import Config, Row, register_suite
from benchmarks.grids import GridSpec, cube_grid, optimal_values

EPSILON = 1e-3


def _warm_up() -> None:
    tiny = cube_grid(GridSpec(4, slip=0.1))
    for det in (tiny, cube_grid(GridSpec(4))):
        lrtdp(det, 0)
        lao_star(det, 0)
        topological_value_iteration(det, start=0)
        value_iteration(det, variant="symmetric-gauss-seidel", V0="lower-bound")
        value_iteration(det)


def _time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def compare(n: int, slip: float, repeats: int = 3, heavy_repeats: int = 1) -> list[Row]:
    spec = GridSpec(n, slip=slip)
    mdp: TabularMDP = cube_grid(spec)
    S = mdp.n_states
    h = optimal_values(GridSpec(n))  # deterministic V*: admissible for the slip grid too
    runs: list[tuple[str, str, Callable[[], Any], int]] = [
        ("value_iteration[symmetric-gauss-seidel]", "V0 lower bound",
         lambda: value_iteration(mdp, EPSILON, variant="symmetric-gauss-seidel",
                                 V0="lower-bound"), repeats),
        ("value_iteration[jacobi]", "V0 = 0", lambda: value_iteration(mdp, EPSILON),
         heavy_repeats),
        ("lrtdp", "informed", lambda: lrtdp(mdp, 0, h, EPSILON), repeats),
        ("lao_star", "informed", lambda: lao_star(mdp, 0, h, EPSILON), repeats),
        ("lrtdp", "default", lambda: lrtdp(mdp, 0, None, EPSILON), heavy_repeats),
        ("lao_star", "default", lambda: lao_star(mdp, 0, None, EPSILON), heavy_repeats),
        ("topological_value_iteration", "start = 0",
         lambda: topological_value_iteration(mdp, EPSILON, start=0), heavy_repeats),
    ]
    rows: list[Row] = []
    base_s, base_v = 0.0, 0.0
    for name, how, fn, reps in runs:
        sec, res = _time(fn, reps)
        touched = getattr(res, "states_touched", S)
        if not rows:
            base_s, base_v = sec, float(res.V[0])
        rows.append({
            "world": f"{n}^3" + (f", slip {slip}" if slip else ""),
            "planner": name,
            "start / heuristic": how,
            "states": S,
            "seconds": round(sec, 4),
            "x VI": round(sec / base_s, 3),
            "states touched": touched,
            "touched share": round(touched / S, 5),
            "V(start)": round(float(res.V[0]), 5),
            "|dV(start)|": float(f"{abs(float(res.V[0]) - base_v):.2e}"),
            "converged": bool(res.converged),
        })
    return rows


def pipeline_world(n: int) -> tuple[Any, Any, dict[str, int]]:
    """The pipeline MDP with headings on n^3 (module docstring), its heuristic and starts."""
    from auvplan.adapter.heuristic import pipeline_heuristic
    from auvplan.adapter.pipeline import PipelineModelCache, PipelineRewardSpec, SensorLevels
    from auvplan.vehicle import EnergyModel
    from auvplan.world.grid import Grid
    from auvplan.world.model import WorldModel
    from auvplan.world.objects import Pipeline

    grid = Grid(n, n, n)
    first = (n // 10, n // 2, n - 3)
    pipe = Pipeline((first, (n - 1 - n // 10, n // 2, n - 3)))
    model = WorldModel(grid, pipeline=pipe)
    camera = SensorLevels("camera", (1.0, 0.5, 0.25), -2.0)
    rewards = PipelineRewardSpec(10.0, 100.0, 0.03)
    energy = EnergyModel()
    cache = PipelineModelCache(grid, pipe, rewards, energy, 0.98, None)
    pm = cache.mdp(model, camera, 1, first)
    h = pipeline_heuristic(pm, rewards, energy, 1)
    far = (n // 10, n // 2 - (2 * n) // 5, n - 3 - n // 5)
    starts = {
        "on the leg, heading W": pm.encode(1, first, 2),
        "far, heading E": pm.encode(1, far, 0),
    }
    return pm, h, starts


def compare_pipeline(n: int, repeats: int = 3) -> list[Row]:
    pm, h, starts = pipeline_world(n)
    mdp = pm.mdp
    S = mdp.n_states
    vi_s, vi = _time(lambda: value_iteration(mdp, EPSILON, variant="symmetric-gauss-seidel",
                                              V0="lower-bound"), repeats)
    rows: list[Row] = []
    for where, s0 in starts.items():
        runs: list[tuple[str, float, Any]] = [
            ("value_iteration[symmetric-gauss-seidel]", vi_s, vi),
        ]
        for name, fn in (("lrtdp", lrtdp), ("lao_star", lao_star)):
            solver: Callable[..., Any] = fn
            sec, res = _time(partial(solver, mdp, s0, h, EPSILON), repeats)
            runs.append((name, sec, res))
        for name, sec, res in runs:
            touched = getattr(res, "states_touched", S)
            rows.append({
                "world": f"pipeline {n}^3 with headings",
                "start": where,
                "planner": name,
                "states": S,
                "seconds": round(sec, 4),
                "x faster than VI": round(vi_s / sec, 1),
                "states touched": touched,
                "touched share": round(touched / S, 6),
                "V(start)": round(float(res.V[s0]), 5),
                "|dV(start)|": float(f"{abs(float(res.V[s0]) - float(vi.V[s0])):.2e}"),
                "converged": bool(res.converged),
            })
    return rows


def run_goal_directed(cfg: Config) -> list[Row]:
    """Quick: 40^3 deterministic and with slip, the pipeline MDP at 40^3; full: 100^3
    deterministic (a million states), 50^3 with slip 0.1, the pipeline MDP with headings at
    100^3 (4 million states)."""
    _warm_up()
    if cfg.quick:
        return compare(40, 0.0) + compare(40, 0.1) + compare_pipeline(40)
    return compare(100, 0.0) + compare(50, 0.1) + compare_pipeline(100)


register_suite("goal_directed", run_goal_directed,
               "Goal-directed planners vs full value iteration, one start to one goal",
               default=False)


def main(argv: list[str]) -> None:
    if "--pipeline" in argv:
        _warm_up()
        rows = compare_pipeline(40 if "--quick" in argv else 100)
    else:
        rows = run_goal_directed(Config(quick="--quick" in argv))
    keys = list(rows[0])
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(str(r[k]) for k in keys))


if __name__ == "__main__":
    main(sys.argv[1:])
