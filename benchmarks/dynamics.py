"""The continuous vehicle and its controllers: simulated seconds per wall-clock second.

A continuous mission must run >= 200x faster than real time on one core with its
replans, so the vehicle + controllers alone must be far faster. Cases (default dt =
0.05 s, control at 10 Hz, so 2 RK4 steps per control period):

  rk4 kernel           rk4_steps over many steps in one call (the numba kernel alone)
  model.step           VehicleModel.step once per 0.1 s with held commands (no control)
  heading/depth/speed  Autopilot.heading_depth_speed + allocation + model, 10 Hz
  LOS polyline         Autopilot.follow on a 4-segment path in a cross current, 10 Hz
  hover                Autopilot.hover in a current, 10 Hz

Each row: simulated s per wall s (median of the rounds) and the cost of one control period
in microseconds.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from auvplan.control.autopilot import Autopilot
from auvplan.control.loop import run_closed_loop
from auvplan.control.los import LosGuidance
from auvplan.dynamics import DynamicsSpec, Nav, VehicleModel
from auvplan.dynamics.model import rk4_steps
from benchmarks.common import Config, Row, interleaved, median, register_suite

PERIOD = 0.1


def _cases(sim_s: float) -> dict[str, Callable[[], object]]:
    spec = DynamicsSpec()
    n_steps = round(sim_s / spec.dt_s)

    def kernel() -> None:
        m = VehicleModel(spec, pose=(0.0, 0.0, 10.0, 0.0))
        rk4_steps(
            m.y, np.full(5, 50.0), np.zeros(3), m._p, m._b, m._t_max, m._p_max, spec.dt_s, n_steps
        )

    def model_only() -> None:
        m = VehicleModel(spec, pose=(0.0, 0.0, 10.0, 0.0))
        cmd = np.full(5, 50.0)
        vc = np.array([0.1, 0.0, 0.0])
        for _ in range(round(sim_s / PERIOD)):
            m.step(cmd, vc, PERIOD)

    def hds() -> None:
        m = VehicleModel(spec, pose=(0.0, 0.0, 10.0, 0.0))
        ap = Autopilot(spec)
        run_closed_loop(
            m,
            lambda n: ap.heading_depth_speed(n, 1.0, 15.0, 0.6),
            sim_s,
            PERIOD,
            (0.1, 0.0, 0.0),
            record=False,
        )

    def los() -> None:
        m = VehicleModel(spec, pose=(0.0, 5.0, 10.0, 0.0))
        ap = Autopilot(spec)
        g = LosGuidance([(0, 0, 10), (200, 0, 10), (200, 150, 12), (0, 150, 12), (0, 0, 10)])

        def law(n: Nav) -> np.ndarray:
            return ap.follow(n, g)[0]

        run_closed_loop(m, law, sim_s, PERIOD, (0.0, 0.15, 0.0), record=False)

    def hover() -> None:
        m = VehicleModel(spec, pose=(0.0, 0.0, 10.0, 0.0))
        ap = Autopilot(spec)
        run_closed_loop(
            m,
            lambda n: ap.hover(n, 3.0, -2.0, 12.0, 0.5),
            sim_s,
            PERIOD,
            (-0.2, 0.1, 0.0),
            record=False,
        )

    return {
        "rk4 kernel (one call)": kernel,
        "model.step, commands held": model_only,
        "heading/depth/speed autopilot": hds,
        "LOS polyline in a cross current": los,
        "hover in a current": hover,
    }


def run_dynamics(cfg: Config) -> list[Row]:
    """Simulated seconds per wall second for the vehicle model and each autopilot mode."""
    sim_s = 120.0 if cfg.quick else 600.0
    times = interleaved(_cases(sim_s), cfg.repeats)
    rows: list[Row] = []
    for name, ts in times.items():
        wall = median(ts)
        rows.append(
            {
                "case": name,
                "dt, s": DynamicsSpec().dt_s,
                "control, Hz": None if name.startswith("rk4") else round(1.0 / PERIOD),
                "simulated s": sim_s,
                "wall s (median)": round(wall, 4),
                "sim s / wall s": round(sim_s / wall, 0),
                "us per 0.1 s period": round(wall / (sim_s / PERIOD) * 1e6, 2),
            }
        )
    return rows


register_suite("dynamics", run_dynamics, "Continuous vehicle + controllers: sim s per wall s")
