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

Run: ``python -m benchmarks.goal_directed`` (``--quick`` for 40^3 only).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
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


def run_goal_directed(cfg: Config) -> list[Row]:
    """Quick: 40^3 deterministic and with slip; full: 100^3 deterministic (a million
    states) and 50^3 with slip 0.1."""
    _warm_up()
    if cfg.quick:
        return compare(40, 0.0) + compare(40, 0.1)
    return compare(100, 0.0) + compare(50, 0.1)


register_suite("goal_directed", run_goal_directed,
               "Goal-directed planners vs full value iteration, one start to one goal",
               default=False)


def main(argv: list[str]) -> None:
    rows = run_goal_directed(Config(quick="--quick" in argv))
    keys = list(rows[0])
    print(" | ".join(keys))
    for r in rows:
        print(" | ".join(str(r[k]) for k in keys))


if __name__ == "__main__":
    main(sys.argv[1:])
