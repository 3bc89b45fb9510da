"""The autopilot: the primitives' control laws over the thruster allocation.

Each call is one control period (0.1 s, 10 Hz by default) and returns the thrust commands
[N] the vehicle holds until the next call. The generalised force tau = (X, Y, Z, N) comes
from the loops below; the allocator (auvplan.dynamics.thrusters) turns it into thrusts
within the believed health, heave and yaw first.

    heading:  N = PID(e_psi = wrap(psi_d - psi), e_psi' = -r)
    depth:    Z = B_net + PID(e_z = z_d - z, e_z' = -w)           (z down, Z > 0 down)
    speed:    X = d_lin u_d + d_quad u_d |u_d| + PI(e_u = u_d - u)  (damping feedforward)
    sway:     Y = -k_v v                                        (damp the side slip)
    track:    psi_d, u_d (and z_d) from LOS guidance (los.py)
    hover:    (X, Y) from station keeping (station.py), heading and depth held
    surface:  Z = the largest up force left; heading held, speed to 0
    emergency surface: Z = the largest up force left, nothing else (fewest sensors)

Each loop's output saturates at the largest force its degree of freedom can get alone
(ThrustAllocator.force_min/max at the believed health); the PIDs' anti-windup uses those
limits.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.control.los import LosGuidance, PathStatus
from auvplan.control.pid import Pid, angle_error
from auvplan.control.spec import ControllersSpec
from auvplan.control.station import StationKeeper
from auvplan.dynamics.model import Nav
from auvplan.dynamics.params import DynamicsSpec
from auvplan.dynamics.thrusters import ThrustAllocator
from auvplan.errors import AuvplanError

__all__ = ["Autopilot"]


class Autopilot:
    """Controllers for one vehicle (module docstring); holds the loops' integral states."""

    def __init__(
        self,
        dynamics: DynamicsSpec | None = None,
        controllers: ControllersSpec | None = None,
        health: ArrayLike | None = None,
    ) -> None:
        self.dynamics = dynamics if dynamics is not None else DynamicsSpec()
        self.spec = controllers if controllers is not None else ControllersSpec()
        self.period_s = self.spec.control_period_s
        ratio = self.period_s / self.dynamics.dt_s
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise AuvplanError(
                f"controllers.control_period_s = {self.period_s} must be a whole number of "
                f"dynamics.dt_s = {self.dynamics.dt_s}"
            )
        self.allocator = ThrustAllocator(self.dynamics, health)
        self.heading_pid = Pid(self.spec.heading)
        self.depth_pid = Pid(self.spec.depth)
        self.speed_pid = Pid(self.spec.speed)
        self.station = StationKeeper(self.spec.station)
        dl = self.dynamics.linear_damping
        dq = self.dynamics.quadratic_damping
        self._ff = (dl.surge, dq.surge) if self.spec.speed_feedforward else (0.0, 0.0)
        self.tau = (0.0, 0.0, 0.0, 0.0)

    # ------------------------------------------------------------------ state
    def set_health(self, health: ArrayLike) -> None:
        """The health the controllers believe (thruster_fails): reallocates over what is
        left and narrows the loops' saturation."""
        self.allocator.set_health(health)

    def reset(self) -> None:
        """Clear the integrals (a new primitive starts)."""
        self.heading_pid.reset()
        self.depth_pid.reset()
        self.speed_pid.reset()
        self.station.reset()

    # ------------------------------------------------------------------ loops
    def _heading(self, nav: Nav, psi_d: float) -> float:
        a = self.allocator
        return self.heading_pid.update(
            angle_error(psi_d, nav.psi), -nav.r, self.period_s, a.force_min[3], a.force_max[3]
        )

    def _depth(self, nav: Nav, z_d: float) -> float:
        a = self.allocator
        return self.depth_pid.update(
            z_d - nav.z,
            -nav.w,
            self.period_s,
            a.force_min[2],
            a.force_max[2],
            self.dynamics.net_buoyancy_n,
        )

    def _speed(self, nav: Nav, u_d: float) -> float:
        a = self.allocator
        dl, dq = self._ff
        return self.speed_pid.update(
            u_d - nav.u,
            0.0,
            self.period_s,
            a.force_min[0],
            a.force_max[0],
            dl * u_d + dq * u_d * abs(u_d),
        )

    def _out(self, x: float, y: float, z: float, n: float) -> NDArray[np.float64]:
        self.tau = (x, y, z, n)
        return self.allocator.allocate4(x, y, z, n).copy()

    # ------------------------------------------------------------------ primitives
    def heading_depth_speed(
        self, nav: Nav, heading_rad: float, depth_m: float, speed_ms: float = 0.0
    ) -> NDArray[np.float64]:
        """Hold a heading [rad, from east CCW], a depth [m] and a surge speed [m/s]."""
        return self._out(
            self._speed(nav, speed_ms),
            -self.spec.sway_damping_n_per_ms * nav.v,
            self._depth(nav, depth_m),
            self._heading(nav, heading_rad),
        )

    def follow(
        self,
        nav: Nav,
        guidance: LosGuidance,
        depth_m: float | None = None,
        speed_ms: float | None = None,
    ) -> tuple[NDArray[np.float64], PathStatus]:
        """goto / trackPipeline: LOS heading and speed; depth from the waypoints unless
        depth_m is given; speed_ms caps the guidance's speed."""
        st = guidance.update(nav.x, nav.y, self.period_s)
        z_d = depth_m if depth_m is not None else (st.depth_m if st.depth_m is not None else nav.z)
        u_d = st.speed_ms if speed_ms is None else min(st.speed_ms, speed_ms)
        return self.heading_depth_speed(nav, st.heading_rad, z_d, u_d), st

    def hover(
        self, nav: Nav, x_m: float, y_m: float, depth_m: float, heading_rad: float
    ) -> NDArray[np.float64]:
        """Station keeping on (x, y, depth) with the given heading."""
        fx, fy = self.station.update(nav, x_m, y_m, self.period_s)
        return self._out(fx, fy, self._depth(nav, depth_m), self._heading(nav, heading_rad))

    def surface(
        self, nav: Nav, heading_rad: float | None = None, emergency: bool = False
    ) -> NDArray[np.float64]:
        """Full up-thrust. surface also holds the heading (psi now when None) and brings
        the speed to 0; emergencySurface uses the vertical thrust alone."""
        z = 10.0 * self.allocator.force_min[2]  # beyond the limit: the allocator scales
        if emergency:
            return self._out(0.0, 0.0, z, 0.0)
        psi_d = nav.psi if heading_rad is None else heading_rad
        return self._out(
            self._speed(nav, 0.0),
            -self.spec.sway_damping_n_per_ms * nav.v,
            z,
            self._heading(nav, psi_d),
        )

    def stop(self) -> NDArray[np.float64]:
        """stopVehicle: all thrusters to zero."""
        return self._out(0.0, 0.0, 0.0, 0.0)
