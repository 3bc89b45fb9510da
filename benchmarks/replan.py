"""Replanning inside a mission (thesis chapter 6: replanning must not keep the robot waiting).

`latency`: pipeline-current with the replanner, repeated; every replan after the initial
plan, from the event perceived to the new plan ready (world-model update of the MDP, solve,
plan extraction: ReplanRecord.seconds), median and p95.

`algorithms`: the same mission with each algorithm of the adapter: does its plan complete
the mission, the time to the first plan and per replan, and the energy the mission used.

`time_limits`: how closely each planner and learner keeps a ``time_limit_s`` on a problem
that would need minutes (not run by default: ``--only budgets``).
"""

from __future__ import annotations

import statistics
import time
from typing import Any

import numpy as np

from auvplan.mdp import (
    dyna_q,
    policy_iteration,
    prioritized_sweeping,
    q_learning,
    relative_value_iteration,
    value_iteration,
)
from auvplan.mission.mission import load_mission
from auvplan.sim.log import RunLog
from benchmarks.common import Config, Row, register_suite
from benchmarks.grids import GridSpec, cube_grid

LEARN = ("q_learning", "dyna_q")

ALGORITHMS: tuple[tuple[str, int | None], ...] = (
    ("value_iteration", None),
    ("gauss_seidel", None),
    ("policy_iteration", None),
    ("prioritized_sweeping", None),
    ("q_learning", None),  # the mission file's default learning_steps (2 million)
    ("q_learning", 20_000_000),
    ("dyna_q", None),
    ("dyna_q", 5_000_000),
)


def campaign_logs(spec: dict[str, Any]) -> list[RunLog]:
    """The run logs of a campaign spec, run in this process by the campaign engine
    (auvplan.campaign: the one implementation of running many missions)."""
    from auvplan.campaign.engine import execute
    from auvplan.campaign.spec import expand, parse_campaign

    logs = []
    for result in execute(expand(parse_campaign(spec, "benchmark")), keep_log=True):
        if result.log is None:
            raise RuntimeError(f"benchmark run failed: {result.row.get('error')}")
        logs.append(result.log)
    return logs


def latency(repeats: int = 5, scenario: str = "pipeline-current") -> list[dict[str, Any]]:
    # the first run loads the compiled kernels, as a vehicle does before diving
    logs = campaign_logs({"missions": [scenario], "repeats": repeats + 1})[1:]
    times: list[float] = []
    states: list[int] = []
    for log in logs:
        for r in log.replans:
            times.append(r.seconds)
            states.append(r.n_states)
    arr = np.array(times) * 1e3
    return [
        {
            "scenario": scenario,
            "replans": len(times),
            "states (median)": int(statistics.median(states)),
            "median ms": round(float(np.median(arr)), 2),
            "p95 ms": round(float(np.percentile(arr, 95)), 2),
            "max ms": round(float(arr.max()), 2),
            "target": "median <= 50 ms, p95 <= 100 ms",
            "met": bool(np.median(arr) <= 50 and np.percentile(arr, 95) <= 100),
        }
    ]


def algorithms(scenario: str = "pipeline-current") -> list[dict[str, Any]]:
    default_steps = load_mission(scenario).spec.adapter.learning_steps
    rows = []
    for alg, steps in ALGORITHMS:
        overrides: dict[str, list[Any]] = {"adapter.algorithm": [alg]}
        if steps is not None:
            overrides["adapter.learning_steps"] = [steps]
        # two repeats of the same run: the first warms the caches, the second is measured
        log = campaign_logs({"missions": [scenario], "overrides": overrides, "repeats": 2})[1]
        first = log.adapter_calls[0]
        later = [r.seconds for r in log.replans]
        rows.append(
            {
                "algorithm": alg,
                "learning steps": (steps or default_steps) if alg in LEARN else None,
                "outcome": log.outcome,
                "first plan ms": round(first.seconds * 1e3, 1),
                "replans": len(later),
                "median replan ms": round(statistics.median(later) * 1e3, 1) if later else None,
                "total planning ms": round(sum(r.seconds for r in log.adapter_calls) * 1e3, 1),
                "energy Wh": round(log.energy_used_wh, 1),
                "steps": log.steps,
            }
        )
    return rows


def time_limits(limits: tuple[float, ...] = (0.1, 1.0, 5.0), n: int = 60) -> list[Row]:
    """Wall time of each algorithm under each limit on the n^3 slippery grid with
    gamma = 1 - 1e-6 and epsilon = 1e-12 (nothing converges in minutes)."""
    mdp = cube_grid(GridSpec(n, gamma=1.0 - 1e-6, slip=0.1))
    big = 10**12
    runs: dict[str, Any] = {
        "value_iteration": lambda t: value_iteration(
            mdp, epsilon=1e-12, max_iter=big, time_limit_s=t
        ),
        "value_iteration symmetric-gauss-seidel": lambda t: value_iteration(
            mdp, 1e-12, big, "symmetric-gauss-seidel", "lower-bound", time_limit_s=t
        ),
        "policy_iteration modified": lambda t: policy_iteration(
            mdp, evaluation="modified", epsilon=1e-12, max_iter=big, time_limit_s=t
        ),
        "prioritized_sweeping": lambda t: prioritized_sweeping(mdp, 1e-12, time_limit_s=t),
        "relative_value_iteration": lambda t: relative_value_iteration(
            mdp, epsilon=1e-14, max_iter=big, time_limit_s=t
        ),
        "q_learning": lambda t: q_learning(mdp, n_steps=big, seed=0, time_limit_s=t),
        "dyna_q": lambda t: dyna_q(mdp, n_steps=big, seed=0, time_limit_s=t),
    }
    rows: list[Row] = []
    for name, run in runs.items():
        run(0.01)  # load the kernels
        row: Row = {"algorithm": name}
        for limit in limits:
            t0 = time.perf_counter()
            res = run(limit)
            row[f"{limit:g} s: took s"] = round(time.perf_counter() - t0, 3)
            row[f"{limit:g} s: units"] = getattr(res, "iterations", getattr(res, "steps", 0))
            row[f"{limit:g} s: stopped by"] = res.stopped_by
        rows.append(row)
    return rows


def run_time_limits(cfg: Config) -> list[Row]:
    """Time limits on a problem too big for them (quick: 0.1 s and 1 s)."""
    return time_limits((0.1, 1.0) if cfg.quick else (0.1, 1.0, 5.0))


def run_replan(cfg: Config) -> list[Row]:
    """Replanning latency on pipeline-current (quick: 2 missions, full: 5)."""
    return latency(repeats=2 if cfg.quick else 5)


def run_replan_algorithms(cfg: Config) -> list[Row]:
    """The thesis's question: each algorithm's time to a plan that completes the mission."""
    return algorithms()


register_suite("replan", run_replan, "Replanning on pipeline-current, 30^3 with headings")
register_suite(
    "budgets",
    run_time_limits,
    "Time limits: each planner and learner on a 60^3 problem that needs minutes",
    default=False,
)
register_suite(
    "replan-algorithms",
    run_replan_algorithms,
    "Replanning on pipeline-current: each algorithm, time to a plan and energy",
)
