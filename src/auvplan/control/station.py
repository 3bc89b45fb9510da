"""Station keeping (hover): hold a point in the horizontal plane.

A PD law on the position error expressed in the body frame, with a bounded integral that
takes up a steady current's drag (the PID form of dynamic positioning, Fossen 2011 ch. 12):

    e_b = R(psi)^T (p_d - p),  R(psi) = [[cos psi, -sin psi], [sin psi, cos psi]]
    (X, Y) = k_p e_b + R(psi)^T I - k_d (u, v),   I' = k_i (p_d - p),  |I| <= I_max

The integral I [N] lives in the local frame, so it keeps pointing into the current while
the vehicle turns. Heading and depth are held by their own loops (autopilot.py).
"""

from __future__ import annotations

import math

from auvplan.control.spec import StationSpec
from auvplan.dynamics.model import Nav

__all__ = ["StationKeeper"]


class StationKeeper:
    """The hover law's gains and its integral state (module docstring)."""

    __slots__ = ("ix", "iy", "spec")

    def __init__(self, spec: StationSpec | None = None) -> None:
        self.spec = spec if spec is not None else StationSpec()
        self.ix = 0.0
        self.iy = 0.0

    def reset(self) -> None:
        self.ix = 0.0
        self.iy = 0.0

    def update(self, nav: Nav, x_d: float, y_d: float, dt: float) -> tuple[float, float]:
        """(X, Y) [N] in the body frame for this control period; advances I by dt."""
        sp = self.spec
        ex = x_d - nav.x
        ey = y_d - nav.y
        ix = self.ix + sp.ki * ex * dt
        iy = self.iy + sp.ki * ey * dt
        norm = math.hypot(ix, iy)
        if norm > sp.integral_limit_n:
            ix *= sp.integral_limit_n / norm
            iy *= sp.integral_limit_n / norm
        self.ix = ix
        self.iy = iy
        c = math.cos(nav.psi)
        s = math.sin(nav.psi)
        ebx = c * ex + s * ey
        eby = -s * ex + c * ey
        ibx = c * ix + s * iy
        iby = -s * ix + c * iy
        return (sp.kp * ebx + ibx - sp.kd * nav.u, sp.kp * eby + iby - sp.kd * nav.v)
