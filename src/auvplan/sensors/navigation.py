"""Navigation: the vehicle's pose as its navigation system reports it.

A fix is the true pose plus independent Gaussian noise,

    p̂ = p + ε,  ε ~ N(0, diag(σ_x², σ_y², σ_z²)),    ψ̂ = wrap(ψ + η),  η ~ N(0, σ_ψ²),

with wrap(a) = π - ((π - a) mod 2π) into (-π, π] (the dynamics' yaw range), the noise
drawn from a numpy Generator seeded once (same seed, same fixes); σ = 0 on an axis reports
it exactly (the pressure sensor's depth is far better than the horizontal fix; with
σ_ψ = 0 a yaw already in (-π, π] is returned bit for bit, not re-wrapped). The
positions are in metres on the local frame, the yaw in radians (world/frames.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.sensors.camera import SensorError


@dataclass(frozen=True)
class NavFix:
    """One navigation fix: position (m) and yaw (rad, in (-π, π]) and the time (s)."""

    position: tuple[float, float, float]
    yaw: float
    t: float = 0.0


class Navigation:
    """Noisy pose fixes (the module's rule). `rng` is a seed or a numpy Generator."""

    def __init__(
        self,
        sigma_xyz_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
        sigma_yaw_rad: float = 0.0,
        rng: int | np.random.Generator | None = 0,
    ) -> None:
        sig = np.asarray(sigma_xyz_m, dtype=np.float64)
        if sig.shape != (3,) or not np.all(np.isfinite(sig)) or np.any(sig < 0):
            raise SensorError(
                f"navigation: sigma_xyz_m must be three numbers >= 0, got {sigma_xyz_m!r}"
            )
        if not (math.isfinite(sigma_yaw_rad) and sigma_yaw_rad >= 0.0):
            raise SensorError(f"navigation: sigma_yaw_rad must be >= 0, got {sigma_yaw_rad!r}")
        self.sigma_xyz_m: NDArray[np.float64] = sig
        self.sigma_yaw_rad = float(sigma_yaw_rad)
        self.rng = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)

    @property
    def position_variance(self) -> NDArray[np.float64]:
        """σ² per axis, m²."""
        return np.asarray(self.sigma_xyz_m**2)

    def measure(self, position: ArrayLike, yaw: float, t: float = 0.0) -> NavFix:
        """One fix of the true pose (position m, yaw rad) at time t (s). Always draws four
        normals, so the sequence of draws does not depend on which σ are zero."""
        p = np.asarray(position, dtype=np.float64)
        e = self.rng.standard_normal(4)
        q = p + self.sigma_xyz_m * e[:3]
        y = yaw + self.sigma_yaw_rad * e[3]
        if self.sigma_yaw_rad > 0.0 or not -math.pi < yaw <= math.pi:
            y = math.pi - (math.pi - y) % (2 * math.pi)  # else exact: wrap(ψ) may round ψ
        return NavFix((float(q[0]), float(q[1]), float(q[2])), float(y), float(t))
