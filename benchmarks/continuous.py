"""Continuous missions: simulated seconds per wall second, replans included, and the
replanning latency in continuous mode (issue 9's targets).

Every bundled scenario runs with ``dynamics: continuous`` (sim/continuous.py: the 4-DOF
vehicle, its controllers at 10 Hz, dt = 0.05 s, the ocean, the adapter's replans), in this
process on one core, after one warm-up mission (numba's kernels and the adapter's caches
loaded, as a vehicle would before its dive). Per scenario: the outcome, the simulated
time, the wall time of the whole run (`run_mission`: the initial plan, every replan, the
control loop, the sensors, the log), their ratio, and the latency of its replans (the
adapter calls after the initial one, ReplanRecord.seconds: from the event perceived to
the new plan). The last row pools every replan of every scenario.

Targets: a continuous pipeline mission runs >= 200x faster than real time; replanning
median <= 50 ms and p95 <= 100 ms over the bundled scenarios (rows: the pipeline
scenarios' replans, the whale scenarios' (a new follow policy), and all together).
"""

from __future__ import annotations

import time

import numpy as np

from auvplan.mission.mission import bundled_scenarios, load_mission
from auvplan.sim.runner import run_mission
from benchmarks.common import Config, Row, register_suite

SPEED_TARGET = 200.0
MEDIAN_TARGET_MS = 50.0
P95_TARGET_MS = 100.0


def _ms(xs: list[float], q: float) -> float | None:
    return None if not xs else round(float(np.percentile(xs, q)) * 1000.0, 1)


def run_continuous(cfg: Config) -> list[Row]:
    """One row per bundled scenario in continuous mode, and the pooled replans."""
    names = sorted(bundled_scenarios())
    if cfg.quick:
        names = [n for n in names if n.startswith("pipeline") or n in ("whale-p100", "whale-p25")]
    run_mission(load_mission("pipeline-current"), dynamics="continuous")  # warm-up
    rows: list[Row] = []
    pooled: list[float] = []
    by_kind: dict[str, list[float]] = {"pipeline": [], "whale": []}
    for name in names:
        mission = load_mission(name)
        t0 = time.perf_counter()
        log = run_mission(mission, dynamics="continuous")
        wall = time.perf_counter() - t0
        replans = [r.seconds for r in log.replans]
        pooled += replans
        by_kind["pipeline" if name.startswith("pipeline") else "whale"] += replans
        ratio = log.duration_s / wall
        rows.append(
            {
                "scenario": name,
                "outcome": log.outcome,
                "steps": log.steps,
                "simulated s": round(log.duration_s, 1),
                "wall s": round(wall, 3),
                "sim s / wall s": round(ratio, 0),
                "energy Wh": round(log.energy_used_wh, 1),
                "replans": len(replans),
                "replan median ms": _ms(replans, 50),
                "replan p95 ms": _ms(replans, 95),
                "replan max ms": _ms(replans, 100),
                "initial plan ms": round(log.adapter_calls[0].seconds * 1000.0, 1)
                if log.adapter_calls
                else None,
                "met (>= 200x)": ratio >= SPEED_TARGET,
            }
        )
    for label, xs in (
        ("pipeline replans", by_kind["pipeline"]),
        ("whale replans", by_kind["whale"]),
        ("all replans", pooled),
    ):
        med, p95 = _ms(xs, 50), _ms(xs, 95)
        rows.append(
            {
                "scenario": label,
                "replans": len(xs),
                "replan median ms": med,
                "replan p95 ms": p95,
                "replan max ms": _ms(xs, 100),
                "met (median <= 50, p95 <= 100)": med is not None
                and p95 is not None
                and med <= MEDIAN_TARGET_MS
                and p95 <= P95_TARGET_MS,
            }
        )
    return rows


register_suite(
    "continuous",
    run_continuous,
    "Continuous missions: sim s per wall s with replans; replanning latency",
)
