"""A closed loop of the autopilot over the vehicle model, for tests, figures and benchmarks.

Every control period T_c (0.1 s): the law reads the navigation state and returns thrust
commands; the model integrates T_c / dt RK4 steps with those commands and the current held
(zero-order hold). The trace records the state at t_0 = 0, T_c, 2 T_c, ... and the
command issued at each t_k (held over [t_k, t_k+1)).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.dynamics.model import N_NAV, Nav, VehicleModel

__all__ = ["Trace", "run_closed_loop"]

Law = Callable[[Nav], NDArray[np.float64]]


@dataclass(frozen=True)
class Trace:
    """t [s] (k+1,), nav (k+1, 8) = x, y, z, psi, u, v, w, r; thrust (k+1, n) actual [N];
    command (k, n) [N]; energy_j (k+1,)."""

    t: NDArray[np.float64]
    nav: NDArray[np.float64]
    thrust: NDArray[np.float64]
    command: NDArray[np.float64]
    energy_j: NDArray[np.float64]


def run_closed_loop(
    model: VehicleModel,
    law: Law,
    duration_s: float,
    period_s: float = 0.1,
    current: ArrayLike = (0.0, 0.0, 0.0),
    record: bool = True,
) -> Trace | None:
    """Run law and model for duration_s (module docstring); None when record is False."""
    n_periods = round(duration_s / period_s)
    vc = np.asarray(current, dtype=np.float64)
    if not record:
        for _ in range(n_periods):
            model.step(law(model.nav()), vc, period_s)
        return None
    n = model.n_thrusters
    ys = np.empty((n_periods + 1, model.y.shape[0]))
    cmd = np.empty((n_periods, n))
    t0 = model.time_s
    ys[0] = model.y
    for k in range(n_periods):
        c = law(model.nav())
        cmd[k] = c
        model.step(c, vc, period_s)
        ys[k + 1] = model.y
    t = t0 + period_s * np.arange(n_periods + 1, dtype=np.float64)
    return Trace(t, ys[:, :N_NAV].copy(), ys[:, N_NAV : N_NAV + n].copy(), cmd, ys[:, -1].copy())
