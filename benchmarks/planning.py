"""Planning suites: value iteration on the 30^3 grid against the plain numpy loop, and on
smaller grids (exported with ``to_sparse()``) against pymdptoolbox."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvplan.mdp import TabularMDP, _kernels, value_iteration
from benchmarks.common import Config, Row, interleaved, median, paired_ratio
from benchmarks.grids import GridSpec, cube_grid, lower_bound, numpy_layouts, optimal_values
from benchmarks.peers import (
    numpy_value_iteration,
    pymdptoolbox_available,
    pymdptoolbox_value_iteration,
)

EPSILON = 1e-6
VI_N = 30


def optimal_actions(mdp: TabularMDP, V_star: NDArray[np.float64]) -> NDArray[np.bool_]:
    """(S, A) mask of the optimal actions (within 1e-9 relative of the best Q*)."""
    Q = mdp.q_values(V_star)
    best = Q.max(axis=1, keepdims=True)
    return Q >= best - 1e-9 * (1.0 + np.abs(best))


def policy_is_optimal(mdp: TabularMDP, opt: NDArray[np.bool_], pi: NDArray[Any]) -> bool:
    return bool(opt[np.arange(mdp.n_states), np.asarray(pi)].all())


def _numpy_policy(nxt: NDArray[np.intp], R: NDArray[np.float64], gamma: float,
                  V: NDArray[np.float64]) -> NDArray[np.intp]:
    return np.asarray(np.argmax(R + gamma * V[nxt], axis=1), dtype=np.intp)


def run_vi(cfg: Config) -> list[Row]:
    """value_iteration variants vs the numpy loop (both layouts) on the 30^3 grid."""
    spec = GridSpec(VI_N)
    mdp = cube_grid(spec)
    g = mdp.gamma
    V_star = optimal_values(spec)
    opt = optimal_actions(mdp, V_star)
    lay = numpy_layouts(mdp)
    nxt_sa, R_sa = lay["SA"]
    nxt_as, R_as = lay["AS"]
    L = lower_bound(mdp)
    ns1 = np.ascontiguousarray(mdp.next_state[:, :, 0])
    pr1 = np.ascontiguousarray(mdp.prob[:, :, 0])

    cases: dict[str, tuple[str, Callable[[], tuple[NDArray[np.float64], int, Any]]]] = {
        "numpy loop, (S, A) layout": (
            "zeros", lambda: (*numpy_value_iteration(nxt_sa, R_sa, g, EPSILON, "SA"), None)),
        "numpy loop, (A, S) layout": (
            "zeros", lambda: (*numpy_value_iteration(nxt_as, R_as, g, EPSILON, "AS"), None)),
        "numpy loop, (A, S), V0 = lower bound": (
            "lower bound",
            lambda: (*numpy_value_iteration(nxt_as, R_as, g, EPSILON, "AS", V0=L), None)),
        "plain numba loop (reference kernel)": (
            "zeros",
            lambda: (*_kernels.vi_jacobi_k1(ns1, pr1, mdp.reward, g, np.zeros(mdp.n_states),
                                            EPSILON * (1 - g) / g, 100_000)[:2], None)),
    }

    def vi(**kw: Any) -> Callable[[], tuple[NDArray[np.float64], int, Any]]:
        def call() -> tuple[NDArray[np.float64], int, Any]:
            r = value_iteration(mdp, epsilon=EPSILON, **kw)
            return r.V, r.iterations, r.policy
        return call

    cases["value_iteration jacobi"] = ("zeros", vi())
    cases["value_iteration jacobi, parallel=True"] = ("zeros", vi(parallel=True))
    cases["value_iteration gauss-seidel"] = ("zeros", vi(variant="gauss-seidel"))
    cases["value_iteration symmetric-gauss-seidel"] = (
        "zeros", vi(variant="symmetric-gauss-seidel"))
    cases["value_iteration symmetric-gauss-seidel, V0='lower-bound'"] = (
        "lower bound", vi(variant="symmetric-gauss-seidel", V0="lower-bound"))

    results = {name: fn() for name, (_, fn) in cases.items()}  # also the warm-up
    times = interleaved({k: fn for k, (_, fn) in cases.items()}, cfg.repeats, warmup=False)
    base = "numpy loop, (A, S) layout"
    V_np = results[base][0]
    pi_np = _numpy_policy(nxt_sa, R_sa, g, V_np)
    rows: list[Row] = []
    for name, (start, _) in cases.items():
        V, sweeps, pi = results[name]
        if pi is None:
            pi = _numpy_policy(nxt_sa, R_sa, g, V)
        t = times[name]
        rows.append({
            "implementation": name,
            "V0": start,
            "sweeps": int(sweeps),
            "median ms": round(median(t) * 1e3, 3),
            "best ms": round(min(t) * 1e3, 3),
            "us/sweep": round(median(t) / sweeps * 1e6, 1),
            "speedup vs numpy (A,S)": round(paired_ratio(times[base], t), 2),
            "speedup vs numpy (S,A)": round(
                paired_ratio(times["numpy loop, (S, A) layout"], t), 2),
            "max |V - V*|": float(f"{np.abs(V - V_star).max():.3g}"),
            "policy optimal": policy_is_optimal(mdp, opt, pi),
            "same policy as numpy": bool(np.array_equal(pi, pi_np)),
        })
    return rows


def run_pymdptoolbox(cfg: Config) -> list[Row]:
    """value_iteration vs mdptoolbox.mdp.ValueIteration on to_sparse() at 12^3 (and 15^3)."""
    missing = pymdptoolbox_available()
    sizes = (12,) if cfg.quick else (12, 15)
    rows: list[Row] = []
    for n in sizes:
        spec = GridSpec(n)
        mdp = cube_grid(spec)
        V_star = optimal_values(spec)
        opt = optimal_actions(mdp, V_star)
        def ours_fn(mdp: TabularMDP = mdp) -> object:
            return value_iteration(mdp, epsilon=EPSILON)

        ours = interleaved({"vi": ours_fn}, max(cfg.repeats, 21))["vi"]
        r = value_iteration(mdp, epsilon=EPSILON)
        row: Row = {
            "grid": f"{n}^3 = {n**3} states",
            "auvplan median ms": round(median(ours) * 1e3, 4),
        }
        if missing is not None:
            row.update({"pymdptoolbox": f"could not run: {missing}"})
            rows.append(row)
            continue
        reps = 1 if (cfg.quick or n > 12) else 3
        tb_runs = [pymdptoolbox_value_iteration(mdp, EPSILON) for _ in range(reps)]
        V_tb, pi_tb, it_tb, _, _ = tb_runs[0]
        tb_total = median([x[3] for x in tb_runs])
        tb_run = median([x[4] for x in tb_runs])
        row.update({
            "pymdptoolbox s (total)": round(tb_total, 3),
            "pymdptoolbox s (run() only)": round(tb_run, 5),
            "pymdptoolbox repeats": reps,
            "speedup (total)": round(tb_total / median(ours), 0),
            "speedup (run() only)": round(tb_run / median(ours), 1),
            "sweeps auvplan / toolbox": f"{r.iterations} / {it_tb}",
            "max |V - V_toolbox|": float(f"{np.abs(r.V - V_tb).max():.3g}"),
            "same policy": bool(np.array_equal(r.policy, pi_tb)),
            "both optimal": policy_is_optimal(mdp, opt, r.policy)
            and policy_is_optimal(mdp, opt, pi_tb),
        })
        rows.append(row)
    return rows
