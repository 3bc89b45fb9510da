"""The vehicle's physical parameters: ``DynamicsSpec`` (a strict pydantic model).

Every number is an assumed value for a LUMA-sized hybrid ROV (about 150 kg, 1.5 x 1.0 x
0.8 m, five 1000 W thrusters, thesis chapter 2.3); docs/dynamics.md gives each one's
source. The manoeuvring model (``auvplan.dynamics.model``) is Fossen's (2011, ch. 6-7, with
the relative-velocity form for a current of ch. 8.3):

    M nu_r' + C(nu_r) nu_r + D(nu_r) nu_r + g(eta) = tau = B T

with M = diag(m + a_surge, m + a_sway, m + a_heave, I_z + a_yaw) (rigid body plus added
mass, Fossen's a_surge = -X_u', ...), D(nu_r) = diag(d_lin + d_quad |nu_r|) (d_lin =
-X_u, d_quad = -X_|u|u, ...), g_z = net_buoyancy_n + rho g A_wp min(z, 0) and B the
allocation matrix (rows surge X [N], sway Y [N], heave Z [N], yaw N [N m]; one column per
thruster, thrust in N).

Coefficients are stored positive (the magnitudes of Fossen's negative hydrodynamic
derivatives) so that a sign slip cannot make the model unstable.
"""

from __future__ import annotations

from typing import Annotated

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "DEFAULT_ALLOCATION",
    "DEFAULT_THRUSTER_NAMES",
    "DOF_NAMES",
    "Dof4",
    "DynamicsSpec",
    "ThrusterSpec",
]

DOF_NAMES = ("surge", "sway", "heave", "yaw")
GRAVITY = 9.81  # m/s^2

# Thruster layout (docs/dynamics.md, "Thrusters"): body frame x forward, y to port, heave
# positive down. A thruster at (l_x, l_y) pushing along the unit vector (f_x, f_y, f_z)
# with thrust T gives X = f_x T, Y = f_y T, Z = f_z T, N = (l_x f_y - l_y f_x) T (the
# moment about the upward vertical, positive counter-clockwise seen from above).
HORIZONTAL_ARM_M = 0.35  # lateral offset of the two longitudinal thrusters
LATERAL_ARM_M = 0.30  # the lateral thruster sits this far forward of the centre
DEFAULT_THRUSTER_NAMES = ("port", "starboard", "vertical_fore", "vertical_aft", "lateral")
DEFAULT_ALLOCATION: tuple[tuple[float, ...], ...] = (
    # port   stbd   v_fore v_aft  lateral
    (1.0, 1.0, 0.0, 0.0, 0.0),  # X: the longitudinal pair pushes forward
    (0.0, 0.0, 0.0, 0.0, 1.0),  # Y: the lateral thruster pushes to port
    (0.0, 0.0, 1.0, 1.0, 0.0),  # Z: the vertical pair pushes down
    (-HORIZONTAL_ARM_M, HORIZONTAL_ARM_M, 0.0, 0.0, LATERAL_ARM_M),  # N
)

_Pos = Annotated[float, Field(gt=0.0, le=1e6)]
_NonNeg = Annotated[float, Field(ge=0.0, le=1e6)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Dof4(_Strict):
    """One non-negative coefficient per degree of freedom: surge, sway, heave (SI units of
    a force) and yaw (of a moment)."""

    surge: _NonNeg
    sway: _NonNeg
    heave: _NonNeg
    yaw: _NonNeg

    def array(self) -> NDArray[np.float64]:
        return np.array([self.surge, self.sway, self.heave, self.yaw], dtype=np.float64)


class ThrusterSpec(_Strict):
    """One thruster: its bollard thrust T_max [N] (same both ways) and its electrical power
    at full thrust P_max [W]; P(T) = P_max (|T| / T_max)^power_exponent."""

    name: Annotated[str, Field(min_length=1, max_length=64)]
    max_thrust_n: Annotated[float, Field(gt=0.0, le=1e5)] = 200.0
    max_power_w: Annotated[float, Field(gt=0.0, le=1e6)] = 1000.0


def _default_thrusters() -> tuple[ThrusterSpec, ...]:
    return tuple(ThrusterSpec(name=n) for n in DEFAULT_THRUSTER_NAMES)


class DynamicsSpec(_Strict):
    """Everything the 4-DOF manoeuvring model needs (module docstring for the equation).

    Units: kg, kg m^2, N s/m (linear damping), N s^2/m^2 (quadratic damping), N, m, s, W.
    Yaw coefficients are about the vertical axis: kg m^2, N m s, N m s^2.
    """

    mass_kg: _Pos = 150.0
    yaw_inertia_kgm2: _Pos = 40.0
    added_mass: Dof4 = Dof4(surge=60.0, sway=120.0, heave=150.0, yaw=20.0)
    linear_damping: Dof4 = Dof4(surge=30.0, sway=60.0, heave=80.0, yaw=20.0)
    quadratic_damping: Dof4 = Dof4(surge=370.0, sway=615.0, heave=770.0, yaw=65.0)
    net_buoyancy_n: Annotated[float, Field(ge=-1e5, le=1e5)] = 0.0
    water_density_kgm3: Annotated[float, Field(ge=900.0, le=1100.0)] = 1025.0
    waterplane_area_m2: Annotated[float, Field(gt=0.0, le=1e3)] = 1.5
    thrusters: Annotated[tuple[ThrusterSpec, ...], Field(min_length=1, max_length=32)] = Field(
        default_factory=_default_thrusters
    )
    allocation: tuple[tuple[float, ...], ...] = DEFAULT_ALLOCATION
    thruster_time_constant_s: Annotated[float, Field(gt=0.0, le=10.0)] = 0.2
    power_exponent: Annotated[float, Field(ge=1.0, le=3.0)] = 1.5
    hotel_power_w: Annotated[float, Field(ge=0.0, le=1e6)] = 200.0
    dt_s: Annotated[float, Field(gt=0.0, le=0.2)] = 0.05  # RK4 stays well inside its
    # stability region up to here (docs/dynamics.md, "Integrator")

    @model_validator(mode="after")
    def _check(self) -> DynamicsSpec:
        n = len(self.thrusters)
        if len(self.allocation) != 4 or any(len(row) != n for row in self.allocation):
            raise ValueError(
                f"allocation must be 4 rows (surge, sway, heave, yaw) of {n} entries, one "
                f"per thruster; got {len(self.allocation)} rows of lengths "
                f"{[len(row) for row in self.allocation]}"
            )
        b = np.array(self.allocation, dtype=np.float64)
        if not np.all(np.isfinite(b)) or np.max(np.abs(b)) > 100.0:
            raise ValueError("allocation entries must be finite, |b| <= 100 (m or 1)")
        rank = int(np.linalg.matrix_rank(b))
        if rank < 4:
            raise ValueError(
                f"allocation has rank {rank}: the thrusters must control all of surge, "
                "sway, heave and yaw"
            )
        names = [t.name for t in self.thrusters]
        if len(set(names)) != n:
            raise ValueError(f"thruster names must be unique; got {names}")
        return self

    # ------------------------------------------------------------------ derived arrays
    @property
    def n_thrusters(self) -> int:
        return len(self.thrusters)

    def mass_matrix_diagonal(self) -> NDArray[np.float64]:
        """diag(M) = (m + a_surge, m + a_sway, m + a_heave, I_z + a_yaw)."""
        rigid = np.array([self.mass_kg, self.mass_kg, self.mass_kg, self.yaw_inertia_kgm2])
        return rigid + self.added_mass.array()

    def allocation_matrix(self) -> NDArray[np.float64]:
        """B (4 x n): tau = B T."""
        return np.array(self.allocation, dtype=np.float64)

    def max_thrust(self) -> NDArray[np.float64]:
        return np.array([t.max_thrust_n for t in self.thrusters], dtype=np.float64)

    def max_power(self) -> NDArray[np.float64]:
        return np.array([t.max_power_w for t in self.thrusters], dtype=np.float64)

    @property
    def surface_stiffness_npm(self) -> float:
        """rho g A_wp [N/m]: the weight no longer carried per metre the hull rises above
        the surface (z < 0)."""
        return self.water_density_kgm3 * GRAVITY * self.waterplane_area_m2
