"""The 4-DOF manoeuvring model of the vehicle and its fixed-step RK4 integrator.

Frames (docs/dynamics.md, "Frames"): the local frame has x east, y north, z depth
(positive down) in metres; the yaw psi is measured from east, counter-clockwise seen from
above (psi = 0 east, pi/2 north), wrapped to (-pi, pi]. The body frame has x forward, y to
port, and heave positive down; r = psi' is positive counter-clockwise. Seen from above the
horizontal plane is right-handed (ENU-like), so REP-103 maps as x_ros = x, y_ros = y,
z_ros = -z, yaw_ros = psi; to NED: north = y, east = x, down = z, yaw_ned = pi/2 - psi.

State y = (x, y, z, psi, u, v, w, r, T_1..T_n, E): pose eta, body velocity nu over
ground, actual thrusts T [N] and electrical energy E [J]. Inputs held over a step: the
thrust commands T_c [N] and the water's velocity V_c = (east, north, down) [m/s] in the
local frame. The right-hand side (Fossen 2011: kinematics ch. 2, the manoeuvring model ch. 6-7,
the relative-velocity form for a current ch. 8.3):

    eta'  = J(psi) nu:  x' = u cos psi - v sin psi,  y' = u sin psi + v cos psi,
                        z' = w,  psi' = r
    nu_c  = R(psi)^T V_c = (c V_e + s V_n, -s V_e + c V_n, V_d, 0),  nu_r = nu - nu_c
    M nu_r' = B T - C(nu_r) nu_r - D(nu_r) nu_r - g(eta)
    nu'   = nu_r' + nu_c',  nu_c' = (r v_c, -r u_c, 0, 0)   (V_c fixed in the local frame)
    C(nu_r) nu_r = (-m22 v_r r, m11 u_r r, 0, (m22 - m11) u_r v_r)    (Munk moment in yaw)
    D(nu_r) nu_r = (d_lin,i + d_quad,i |nu_r,i|) nu_r,i
    g(eta) = (0, 0, B_net + rho g A_wp min(z, 0), 0)
    T_i'  = (sat_i(T_c,i) - T_i) / tau_T,  sat_i = clip to +-h_i T_max,i (h: health)
    E'    = P_hotel + sum_i P_max,i (|T_i| / T_max,i)^k

One step is the classical fourth-order Runge-Kutta scheme with step dt (0.05 s by
default), inputs held constant across it (zero-order hold), so a run is deterministic:
same state, inputs and dt, same result bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvplan.dynamics.params import DynamicsSpec
from auvplan.errors import AuvplanError

__all__ = ["Nav", "VehicleModel", "pack_params", "rhs", "rk4_steps", "wrap_angle"]

N_NAV = 8  # x, y, z, psi, u, v, w, r

# indices into the packed scalar parameters
_M = 0  # 0..3: diag(M)
_DL = 4  # 4..7: linear damping
_DQ = 8  # 8..11: quadratic damping
_BNET = 12
_KSURF = 13
_TAU = 14
_HOTEL = 15
_EXP = 16
_N_SCALARS = 17


class Nav(NamedTuple):
    """What the controllers see: pose in the local frame, velocity in the body frame."""

    x: float
    y: float
    z: float
    psi: float
    u: float
    v: float
    w: float
    r: float


@njit(cache=True)
def _wrap(a: float) -> float:
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


def wrap_angle(a: float) -> float:
    """The angle a wrapped to (-pi, pi]: a - 2 pi ceil((a - pi) / (2 pi))."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


def pack_params(spec: DynamicsSpec) -> NDArray[np.float64]:
    """The scalar parameters of `rhs` as one float64 array (layout in this module)."""
    p = np.zeros(_N_SCALARS)
    p[_M : _M + 4] = spec.mass_matrix_diagonal()
    p[_DL : _DL + 4] = spec.linear_damping.array()
    p[_DQ : _DQ + 4] = spec.quadratic_damping.array()
    p[_BNET] = spec.net_buoyancy_n
    p[_KSURF] = spec.surface_stiffness_npm
    p[_TAU] = spec.thruster_time_constant_s
    p[_HOTEL] = spec.hotel_power_w
    p[_EXP] = spec.power_exponent
    return p


@njit(cache=True)
def rhs(
    y: NDArray[np.float64],
    t_cmd: NDArray[np.float64],
    vc: NDArray[np.float64],
    p: NDArray[np.float64],
    b: NDArray[np.float64],
    t_max: NDArray[np.float64],
    p_max: NDArray[np.float64],
    out: NDArray[np.float64],
) -> None:
    """out = dy/dt of the module's equations; t_cmd must already be saturated."""
    n = t_max.shape[0]
    psi = y[3]
    u = y[4]
    v = y[5]
    w = y[6]
    r = y[7]
    c = math.cos(psi)
    s = math.sin(psi)
    out[0] = c * u - s * v
    out[1] = s * u + c * v
    out[2] = w
    out[3] = r
    uc = c * vc[0] + s * vc[1]
    vcb = -s * vc[0] + c * vc[1]
    ur = u - uc
    vr = v - vcb
    wr = w - vc[2]
    tx = 0.0
    ty = 0.0
    tz = 0.0
    tn = 0.0
    power = p[_HOTEL]
    inv_tau = 1.0 / p[_TAU]
    k = p[_EXP]
    for i in range(n):
        ti = y[N_NAV + i]
        tx += b[0, i] * ti
        ty += b[1, i] * ti
        tz += b[2, i] * ti
        tn += b[3, i] * ti
        out[N_NAV + i] = (t_cmd[i] - ti) * inv_tau
        power += p_max[i] * (abs(ti) / t_max[i]) ** k
    out[N_NAV + n] = power
    m11 = p[_M]
    m22 = p[_M + 1]
    m33 = p[_M + 2]
    m44 = p[_M + 3]
    gz = p[_BNET] + p[_KSURF] * min(y[2], 0.0)
    fx = tx + m22 * vr * r - (p[_DL] + p[_DQ] * abs(ur)) * ur
    fy = ty - m11 * ur * r - (p[_DL + 1] + p[_DQ + 1] * abs(vr)) * vr
    fz = tz - (p[_DL + 2] + p[_DQ + 2] * abs(wr)) * wr - gz
    fn = tn - (m22 - m11) * ur * vr - (p[_DL + 3] + p[_DQ + 3] * abs(r)) * r
    out[4] = fx / m11 + r * vcb
    out[5] = fy / m22 - r * uc
    out[6] = fz / m33
    out[7] = fn / m44


@njit(cache=True)
def rk4_steps(
    y: NDArray[np.float64],
    t_cmd: NDArray[np.float64],
    vc: NDArray[np.float64],
    p: NDArray[np.float64],
    b: NDArray[np.float64],
    t_max: NDArray[np.float64],
    p_max: NDArray[np.float64],
    dt: float,
    n_steps: int,
) -> None:
    """Advance y in place by n_steps classical RK4 steps of dt (inputs held):
    y += dt/6 (k1 + 2 k2 + 2 k3 + k4), k1 = f(y), k2 = f(y + dt/2 k1), k3 = f(y + dt/2 k2),
    k4 = f(y + dt k3); psi is wrapped to (-pi, pi] after every step."""
    m = y.shape[0]
    k1 = np.empty(m)
    k2 = np.empty(m)
    k3 = np.empty(m)
    k4 = np.empty(m)
    tmp = np.empty(m)
    h = 0.5 * dt
    for _ in range(n_steps):
        rhs(y, t_cmd, vc, p, b, t_max, p_max, k1)
        for j in range(m):
            tmp[j] = y[j] + h * k1[j]
        rhs(tmp, t_cmd, vc, p, b, t_max, p_max, k2)
        for j in range(m):
            tmp[j] = y[j] + h * k2[j]
        rhs(tmp, t_cmd, vc, p, b, t_max, p_max, k3)
        for j in range(m):
            tmp[j] = y[j] + dt * k3[j]
        rhs(tmp, t_cmd, vc, p, b, t_max, p_max, k4)
        for j in range(m):
            y[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        y[3] = _wrap(y[3])


@njit(cache=True)
def _advance(
    y: NDArray[np.float64],
    cmd: NDArray[np.float64],
    limit: NDArray[np.float64],
    vc: NDArray[np.float64],
    p: NDArray[np.float64],
    b: NDArray[np.float64],
    t_max: NDArray[np.float64],
    p_max: NDArray[np.float64],
    dt: float,
    n_steps: int,
) -> None:
    """Clip cmd in place to +-limit (the true health), then rk4_steps."""
    for i in range(cmd.shape[0]):
        cmd[i] = min(max(cmd[i], -limit[i]), limit[i])
    rk4_steps(y, cmd, vc, p, b, t_max, p_max, dt, n_steps)


def _vector(value: ArrayLike, n: int, what: str) -> NDArray[np.float64]:
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise AuvplanError(f"{what} must be {n} finite numbers; got {value!r}")
    return a


class VehicleModel:
    """The simulated vehicle (the truth): state, true thruster health and the RK4 stepper.

    ``step(thrust_cmd, current, duration)`` advances the module's ODE by
    ``round(duration / dt)`` RK4 steps with the commands and the current held. Commands are
    clipped to +-health_i * T_max,i: a failed thruster (health 0) gives no thrust whatever
    it is told.
    """

    def __init__(
        self,
        spec: DynamicsSpec | None = None,
        pose: ArrayLike = (0.0, 0.0, 0.0, 0.0),
        velocity: ArrayLike = (0.0, 0.0, 0.0, 0.0),
    ) -> None:
        self.spec = spec if spec is not None else DynamicsSpec()
        self.dt = self.spec.dt_s
        self.n_thrusters = self.spec.n_thrusters
        self._p = pack_params(self.spec)
        self._b = np.ascontiguousarray(self.spec.allocation_matrix())
        self._t_max = self.spec.max_thrust()
        self._p_max = self.spec.max_power()
        self._health = np.ones(self.n_thrusters)
        self._limit = self._t_max.copy()
        self._cmd = np.zeros(self.n_thrusters)
        self._vc = np.zeros(3)
        self.y = np.zeros(N_NAV + self.n_thrusters + 1)
        self.time_s = 0.0
        self._steps = 0
        self._last_duration = (self.dt, 1)
        self.reset(pose, velocity)

    # ------------------------------------------------------------------ state
    def reset(
        self, pose: ArrayLike = (0.0, 0.0, 0.0, 0.0), velocity: ArrayLike = (0.0, 0.0, 0.0, 0.0)
    ) -> None:
        """Pose (x, y, z [m], psi [rad]) and body velocity (u, v, w [m/s], r [rad/s]);
        thrusts, energy and the clock to zero."""
        self.y[:] = 0.0
        self.y[0:4] = _vector(pose, 4, "pose (x, y, z, psi)")
        self.y[3] = wrap_angle(float(self.y[3]))
        self.y[4:8] = _vector(velocity, 4, "velocity (u, v, w, r)")
        self.time_s = 0.0
        self._steps = 0

    def state(self) -> NDArray[np.float64]:
        """A copy of the whole state y = (x, y, z, psi, u, v, w, r, T_1..T_n, E)."""
        return self.y.copy()

    def set_state(self, y: ArrayLike, time_s: float | None = None) -> None:
        """Restore a state from `state()` (and the clock, when given)."""
        self.y[:] = _vector(y, self.y.shape[0], "state")
        if time_s is not None:
            self._steps = round(time_s / self.dt)
            self.time_s = self._steps * self.dt

    def nav(self) -> Nav:
        """The pose and velocity now (as a navigation filter would report them, exactly)."""
        return Nav(*self.y[:N_NAV].tolist())

    @property
    def thrust(self) -> NDArray[np.float64]:
        """Actual thrust of each thruster [N] (after the lag)."""
        return self.y[N_NAV : N_NAV + self.n_thrusters].copy()

    @property
    def energy_j(self) -> float:
        return float(self.y[-1])

    @property
    def energy_wh(self) -> float:
        return float(self.y[-1]) / 3600.0

    def power_w(self) -> float:
        """Electrical power now: P_hotel + sum_i P_max,i (|T_i| / T_max,i)^k [W]."""
        t = np.abs(self.y[N_NAV : N_NAV + self.n_thrusters])
        k = self.spec.power_exponent
        return float(self.spec.hotel_power_w + np.sum(self._p_max * (t / self._t_max) ** k))

    # ------------------------------------------------------------------ faults
    @property
    def health(self) -> NDArray[np.float64]:
        return self._health.copy()

    def set_health(self, health: ArrayLike) -> None:
        """The fraction of its thrust each thruster can still give, in [0, 1]."""
        h = _vector(health, self.n_thrusters, "thruster health")
        if np.any((h < 0.0) | (h > 1.0)):
            raise AuvplanError(f"thruster health must be in [0, 1]; got {h.tolist()}")
        self._health = h
        self._limit = h * self._t_max

    # ------------------------------------------------------------------ stepping
    def step(
        self,
        thrust_cmd: ArrayLike,
        current: ArrayLike = (0.0, 0.0, 0.0),
        duration_s: float | None = None,
    ) -> None:
        """Advance by duration_s (default one dt; must be a whole number of dt) with the
        thrust commands [N] and the current (east, north, down) [m/s] held."""
        n_steps = 1 if duration_s is None else self._n_steps(duration_s)
        cmd = self._cmd
        cmd[:] = thrust_cmd
        vc = self._vc
        vc[:] = current
        _advance(
            self.y,
            cmd,
            self._limit,
            vc,
            self._p,
            self._b,
            self._t_max,
            self._p_max,
            self.dt,
            n_steps,
        )
        self._steps += n_steps
        self.time_s = self._steps * self.dt

    def _n_steps(self, duration_s: float) -> int:
        cached = self._last_duration
        if duration_s == cached[0]:
            return cached[1]
        n_steps = round(duration_s / self.dt)
        if n_steps < 1 or abs(n_steps * self.dt - duration_s) > 1e-9 * n_steps:
            raise AuvplanError(
                f"duration_s must be a positive multiple of dt = {self.dt} s; got {duration_s}"
            )
        self._last_duration = (duration_s, n_steps)
        return n_steps
