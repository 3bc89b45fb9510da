"""Thrusters: power, allocation of a generalised force over them, and the speeds they can
still reach when some have failed.

Power of one thruster giving thrust T (the cube-law of propeller power P ~ n^3 with
thrust T ~ n^2, so P ~ |T|^1.5):

    P(T) = P_max (|T| / T_max)^k,   k = 1.5,  P_max = 1000 W (LUMA, thesis 2.3)

Allocation (Fossen 2011, ch. 12.3, the weighted generalised inverse): with health
h_i in [0, 1] (the fraction of its thrust thruster i can still give) and limits
L_i = h_i T_max,i, the unconstrained allocation minimises sum_i (T_i / L_i)^2 subject
to B T = tau:

    T = A tau,   A = W^-1 B^T (B W^-1 B^T)^+,   W^-1 = diag(L_i^2)

(a failed thruster has L_i = 0 and so a zero row in A; ^+ is the Moore-Penrose inverse, so
a B that lost rank gives the weighted least-squares force). Saturation keeps the
direction of each degree of freedom and serves them in priority order (heave, yaw, sway,
surge by default): tau's components are added one at a time, each scaled by the largest
alpha in [0, 1] that keeps every |T_i| <= L_i given the ones already placed. Holding
depth and heading thus comes before speed.

Reachable speeds (`max_speed`): the largest force in one degree of freedom with the others
held (zero, and heave at the net buoyancy so that depth holds) is the linear programme

    max_T  s b_dof . T   s.t.  b_j . T = hold_j (j != dof),  -L_i <= T_i <= L_i,

and the steady speed at that force is the root of the damping equation
d_lin nu + d_quad nu |nu| = F (Fossen's -X_u u - X_|u|u u |u| = X; in heave F = Z - B_net).

Steady power (`steady_power`, what a planner charges per second of steady motion): the
force that holds velocity nu_r through the water is tau = D(nu_r) nu_r + g (C(nu_r) nu_r = 0
for motion along one axis; in general the Coriolis terms are included), allocated as above:
P = P_hotel + sum_i P_max,i (|T_i| / T_max,i)^k.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from auvplan.dynamics.params import DynamicsSpec
from auvplan.errors import AuvplanError

__all__ = [
    "DEFAULT_PRIORITY",
    "MaxSpeeds",
    "ThrustAllocator",
    "damping_speed",
    "max_force",
    "max_speed",
    "steady_power",
    "thruster_power",
]

SURGE, SWAY, HEAVE, YAW = 0, 1, 2, 3
DEFAULT_PRIORITY = (HEAVE, YAW, SWAY, SURGE)


def thruster_power(
    thrust: ArrayLike, max_thrust: ArrayLike, max_power: ArrayLike, exponent: float = 1.5
) -> NDArray[np.float64]:
    """P_i = P_max,i (|T_i| / T_max,i)^k [W], elementwise (broadcasts over time)."""
    t = np.abs(np.asarray(thrust, dtype=np.float64))
    return np.asarray(max_power, dtype=np.float64) * (t / np.asarray(max_thrust)) ** exponent


def damping_speed(d_lin: float, d_quad: float, force: float) -> float:
    """The steady speed nu with d_lin nu + d_quad nu |nu| = force:
    nu = sign(F) (-d_lin + sqrt(d_lin^2 + 4 d_quad |F|)) / (2 d_quad) (F / d_lin if
    d_quad = 0)."""
    f = abs(force)
    if d_quad > 0.0:
        speed = (-d_lin + math.sqrt(d_lin * d_lin + 4.0 * d_quad * f)) / (2.0 * d_quad)
    elif d_lin > 0.0:
        speed = f / d_lin
    else:
        speed = math.inf if f > 0.0 else 0.0
    return math.copysign(speed, force) if force != 0.0 else 0.0


@njit(cache=True)
def _allocate(
    tau: NDArray[np.float64],
    a: NDArray[np.float64],
    limit: NDArray[np.float64],
    priority: NDArray[np.int64],
    out: NDArray[np.float64],
) -> None:
    n = a.shape[0]
    for i in range(n):
        out[i] = 0.0
    for dof in priority:
        f = tau[dof]
        if f == 0.0:
            continue
        alpha = 1.0
        for i in range(n):
            d = a[i, dof] * f
            if d > 1e-12:
                alpha = min(alpha, (limit[i] - out[i]) / d)
            elif d < -1e-12:
                alpha = min(alpha, (-limit[i] - out[i]) / d)
        if alpha <= 0.0:
            continue
        for i in range(n):
            out[i] += alpha * a[i, dof] * f
    for i in range(n):  # round-off must not leave a command past its limit
        out[i] = min(max(out[i], -limit[i]), limit[i])


class ThrustAllocator:
    """tau = (X [N], Y [N], Z [N], N [N m]) -> thrust commands T [N] (module docstring).

    The allocator holds the health the controllers believe; `set_health` redoes the
    weighted generalised inverse over the thrusters left.
    """

    def __init__(
        self,
        spec: DynamicsSpec,
        health: ArrayLike | None = None,
        priority: tuple[int, ...] = DEFAULT_PRIORITY,
    ) -> None:
        if sorted(priority) != [SURGE, SWAY, HEAVE, YAW]:
            raise AuvplanError(f"priority must order (0, 1, 2, 3); got {priority}")
        self.spec = spec
        self.b = spec.allocation_matrix()
        self.t_max = spec.max_thrust()
        self.n = spec.n_thrusters
        self._priority = np.array(priority, dtype=np.int64)
        self._out = np.zeros(self.n)
        self._tau = np.zeros(4)
        self.set_health(np.ones(self.n) if health is None else health)

    def set_health(self, health: ArrayLike) -> None:
        """Health h_i in [0, 1] per thruster; recomputes A and the per-DOF force limits."""
        h = np.asarray(health, dtype=np.float64).reshape(-1)
        if h.shape != (self.n,) or not np.all(np.isfinite(h)) or np.any((h < 0) | (h > 1)):
            raise AuvplanError(
                f"thruster health must be {self.n} numbers in [0, 1]; got {health!r}"
            )
        self.health = h
        self.limit = h * self.t_max
        w_inv = np.diag(self.limit**2)
        gram = self.b @ w_inv @ self.b.T
        scale = float(np.max(np.abs(gram))) if np.any(gram) else 1.0
        self.a = np.ascontiguousarray(w_inv @ self.b.T @ np.linalg.pinv(gram / scale) / scale)
        # the largest force each DOF can give alone, both ways (for controller saturation)
        lim = np.zeros((4, 2))
        for dof in range(4):
            for k, sign in enumerate((-1.0, 1.0)):
                tau = np.zeros(4)
                tau[dof] = sign * 1e9
                lim[dof, k] = float((self.b @ self.allocate(tau))[dof])
        self.force_min = lim[:, 0].copy()
        self.force_max = lim[:, 1].copy()

    def allocate(self, tau: ArrayLike) -> NDArray[np.float64]:
        """Thrust commands for tau, within +-h_i T_max,i (a new array)."""
        self._tau[:] = tau
        _allocate(self._tau, self.a, self.limit, self._priority, self._out)
        return self._out.copy()

    def allocate4(self, x: float, y: float, z: float, n: float) -> NDArray[np.float64]:
        """allocate((x, y, z, n)) without building a tuple; returns the allocator's own
        buffer (valid until the next call)."""
        t = self._tau
        t[0] = x
        t[1] = y
        t[2] = z
        t[3] = n
        _allocate(t, self.a, self.limit, self._priority, self._out)
        return self._out

    def achieved(self, thrust: ArrayLike) -> NDArray[np.float64]:
        """tau = B T."""
        return np.asarray(self.b @ np.asarray(thrust, dtype=np.float64))


@dataclass(frozen=True)
class MaxSpeeds:
    """Steady speeds at full available thrust in still water, others held (magnitudes)."""

    surge_ms: float  # ahead
    surge_astern_ms: float
    sway_ms: float  # the smaller of port and starboard
    heave_down_ms: float
    heave_up_ms: float
    yaw_rate_rads: float  # the smaller of the two senses
    forces: tuple[float, ...]  # X ahead, X astern, Y, Z down, Z up, N [N, N m]


def max_force(spec: DynamicsSpec, dof: int, sign: float, health: ArrayLike) -> float:
    """The largest force (N; N m in yaw) in `dof` along `sign`, the others held: zero, and
    heave at B_net when it is not `dof` (module docstring's linear programme). 0 when
    the thrusters left cannot give it without also pushing another way."""
    from scipy.optimize import linprog  # imported here: scipy.optimize is slow to import

    b = spec.allocation_matrix()
    h = np.asarray(health, dtype=np.float64).reshape(-1)
    if h.shape != (spec.n_thrusters,) or np.any((h < 0) | (h > 1)):
        raise AuvplanError(f"thruster health must be {spec.n_thrusters} numbers in [0, 1]")
    lim = h * spec.max_thrust()
    others = [j for j in range(4) if j != dof]
    hold = np.array([spec.net_buoyancy_n if j == HEAVE else 0.0 for j in others])
    bounds = [(-li, li) for li in lim]
    for keep in (others, [j for j in others if j != HEAVE]):
        rows = [others.index(j) for j in keep]
        res = linprog(-sign * b[dof], A_eq=b[keep], b_eq=hold[rows], bounds=bounds, method="highs")
        if res.status == 0:
            return max(0.0, float(-res.fun))
    return 0.0


def max_speed(spec: DynamicsSpec, health: ArrayLike | None = None) -> MaxSpeeds:
    """Speeds at full available thrust from the damping equation (module docstring)."""
    h = np.ones(spec.n_thrusters) if health is None else health
    dl = spec.linear_damping.array()
    dq = spec.quadratic_damping.array()
    fx = max_force(spec, SURGE, 1.0, h)
    fxa = max_force(spec, SURGE, -1.0, h)
    fy = min(max_force(spec, SWAY, 1.0, h), max_force(spec, SWAY, -1.0, h))
    fzd = max_force(spec, HEAVE, 1.0, h)
    fzu = max_force(spec, HEAVE, -1.0, h)
    fn = min(max_force(spec, YAW, 1.0, h), max_force(spec, YAW, -1.0, h))
    b_net = spec.net_buoyancy_n
    return MaxSpeeds(
        surge_ms=damping_speed(dl[0], dq[0], fx),
        surge_astern_ms=damping_speed(dl[0], dq[0], fxa),
        sway_ms=damping_speed(dl[1], dq[1], fy),
        heave_down_ms=max(0.0, damping_speed(dl[2], dq[2], fzd - b_net)),
        heave_up_ms=max(0.0, damping_speed(dl[2], dq[2], fzu + b_net)),
        yaw_rate_rads=damping_speed(dl[3], dq[3], fn),
        forces=(fx, fxa, fy, fzd, fzu, fn),
    )


def steady_power(
    spec: DynamicsSpec,
    surge_ms: float = 0.0,
    sway_ms: float = 0.0,
    heave_ms: float = 0.0,
    yaw_rate_rads: float = 0.0,
    health: ArrayLike | None = None,
) -> float:
    """Electrical power [W] to hold a steady velocity through the water (module docstring):
    tau = C(nu) nu + D(nu) nu + (0, 0, B_net, 0), T = A tau, P = P_hotel + sum P_i.
    math.inf when the thrusters left cannot give tau."""
    m = spec.mass_matrix_diagonal()
    dl = spec.linear_damping.array()
    dq = spec.quadratic_damping.array()
    nu = np.array([surge_ms, sway_ms, heave_ms, yaw_rate_rads], dtype=np.float64)
    u, v, _, r = nu
    coriolis = np.array([-m[1] * v * r, m[0] * u * r, 0.0, (m[1] - m[0]) * u * v])
    tau = coriolis + (dl + dq * np.abs(nu)) * nu
    tau[HEAVE] += spec.net_buoyancy_n
    allocator = ThrustAllocator(spec, health)
    thrust = allocator.allocate(tau)
    if not np.allclose(allocator.achieved(thrust), tau, rtol=1e-9, atol=1e-6):
        return math.inf
    p = thruster_power(thrust, spec.max_thrust(), spec.max_power(), spec.power_exponent)
    return float(spec.hotel_power_w + np.sum(p))
