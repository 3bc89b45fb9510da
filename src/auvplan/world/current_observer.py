"""The current observer: the sea current felt as the gap between the motion commanded and
the motion measured, and the believed current per map cell.

Frame (world/frames.py): x east, y north, z depth down; metres, seconds, m/s.

The observer (:class:`CurrentObserver`)
---------------------------------------
The vehicle moves through the water at v_w (the through-water velocity its controller
commands and its dynamics model predicts, in the local frame: :func:`through_water_velocity`
rotates surge and sway by the yaw) and the water moves at the current ν_c, so over the ground

    ṗ = v_w + ν_c.

Navigation measures the position z_k = p_k + ε_k, ε_k ~ N(0, σ_p²). On each axis a Kalman
filter estimates the state x = (p, c) (position and current) with the model

    x_k = F x_{k-1} + (v_w Δt, 0),    F = [[1, Δt], [0, 1]],
    Q   = diag(σ_w² Δt², q² Δt),      z_k = H x_k + ε_k,  H = [1, 0],  R = σ_p²,

σ_w the error of the predicted through-water speed (m/s), q the current's random walk
(m/s per √s: how fast the believed current may change, e.g. a tide). Each step:

    predict:  x⁻ = F x + (v_w Δt, 0),  P⁻ = F P Fᵀ + Q
    update:   S = H P⁻ Hᵀ + R,  K = P⁻ Hᵀ / S,  x = x⁻ + K (z - H x⁻),
              P = (I - K H) P⁻ (I - K H)ᵀ + K R Kᵀ   (Joseph form).

The first fix sets p = z, P_pp = σ_p², c = 0, P_cc = σ_c0² (the prior). With q = 0 and
σ_w = 0 the filter is the least-squares line through the fixes and, the prior being broad,
Var(ĉ) = σ_p² / Σ(t_k - t̄)² = 12 σ_p² / (Δt² n (n² - 1)) after n fixes Δt apart. With
σ_w > 0 the model error makes the position a random walk, and Var(ĉ) falls only as
σ_w² / n for large n.

Confidence. A variance σ² (m²/s², the mean over the three axes) maps to a score in [0, 1]:

    confidence = 1 / (1 + σ² / σ_ref²),

σ_ref = ``confidence_scale_mps`` (0.05 m/s by default): 0.5 when the standard deviation
equals σ_ref, towards 1 as the samples pile up, 0 for a belief with no samples.

One step's raw sample of the current, kept for the map, is the differenced fix

    s_k = (z_k - z_{k-1}) / Δt - v_w,   Var(s_k) = (σ_{p,k}² + σ_{p,k-1}²) / Δt² + σ_w²,

located at the step's midpoint. Consecutive samples share a fix, so they are correlated
(ρ = -½ with equal σ_p); treating them as independent over-states the variance of their
mean (the differences telescope), so the per-cell belief below errs on the cautious side.

The believed current per map cell (:class:`BelievedCurrentField`)
------------------------------------------------------------------
Each cell of the map (world/frames.py's MapFrame) holds a mean velocity m, a variance P
per axis, a sample count and the time of its last update. The variance ages while the cell
goes unvisited, P(t) = P + r (t - t_last) with r = ``age_variance_rate`` (m²/s³), because
currents change. A sample s of variance R at time t fuses by inverse-variance weighting
(the Kalman update of a constant):

    P ← P(t),   P' = (1/P + 1/R)⁻¹,   m' = P' (m / P + s / R);

the first sample sets m = s, P = R. A query returns the mean, the aged variance and the
confidence above; a cell never visited is unknown (None), or still water with confidence 0
where a value is needed.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.errors import AuvplanError
from auvplan.world.frames import MapFrame
from auvplan.world.grid import Cell

Vec3 = tuple[float, float, float]
MAX_DENSE_CELLS = 10_000_000  # dense() refuses maps larger than this


class ObserverError(AuvplanError):
    """An observer's parameter or input is impossible (negative noise, time going back)."""


def confidence_of(variance: float | ArrayLike, scale_mps: float) -> float:
    """confidence = 1 / (1 + σ² / σ_ref²) for σ² the mean of `variance` (m²/s²) and
    σ_ref = `scale_mps`."""
    v = float(np.mean(np.asarray(variance, dtype=np.float64)))
    if not math.isfinite(v):
        return 0.0
    return 1.0 / (1.0 + v / (scale_mps * scale_mps))


def through_water_velocity(
    surge_mps: float, sway_mps: float, heave_mps: float, yaw: float
) -> NDArray[np.float64]:
    """The through-water velocity in the local frame of body velocities surge (forward),
    sway (to port, the body y of auvplan.dynamics) and heave (down) at yaw ψ (from east,
    counter-clockwise): forward f = (cos ψ, sin ψ), port l = (-sin ψ, cos ψ),

        v_w = surge · f + sway · l + (0, 0, heave)

    (the kinematics J(ψ) of dynamics/model.py: x' = u cos ψ - v sin ψ, y' = u sin ψ +
    v cos ψ)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([surge_mps * c - sway_mps * s, surge_mps * s + sway_mps * c, heave_mps])


def _nonneg3(value: float | ArrayLike, name: str) -> NDArray[np.float64]:
    a = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,)).copy()
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ObserverError(f"{name}: must be finite and >= 0 (one or three values), got {value!r}")
    return a


@dataclass(frozen=True)
class CurrentEstimate:
    """The observer's state after a fix: `velocity` ĉ (m/s) and its variance per axis
    (m²/s²), the `confidence` score, the fix's time `t`; `sample` the step's raw current
    sample s_k with `sample_variance` and its location `sample_point` (the step's
    midpoint), None on the first fix."""

    velocity: Vec3
    variance: Vec3
    confidence: float
    t: float
    samples: int
    sample: Vec3 | None = None
    sample_variance: Vec3 | None = None
    sample_point: Vec3 | None = None


def _vec(a: ArrayLike) -> Vec3:
    v = np.asarray(a, dtype=np.float64)
    return (float(v[0]), float(v[1]), float(v[2]))


class CurrentObserver:
    """The Kalman filter on (p, ν_c) of the module's docstring, one per axis.

    `sigma_position_m`: σ_p of the navigation fixes (one value or per axis, m);
    `sigma_model_mps`: σ_w, the error of the predicted through-water velocity (m/s);
    `current_walk`: q (m/s/√s); `prior_sigma_mps`: σ_c0; `confidence_scale_mps`: σ_ref."""

    def __init__(
        self,
        sigma_position_m: float | ArrayLike = 1.0,
        sigma_model_mps: float | ArrayLike = 0.02,
        current_walk: float | ArrayLike = 1e-4,
        prior_sigma_mps: float = 1.0,
        confidence_scale_mps: float = 0.05,
    ) -> None:
        self.r = _nonneg3(sigma_position_m, "sigma_position_m") ** 2
        self.sw2 = _nonneg3(sigma_model_mps, "sigma_model_mps") ** 2
        self.q2 = _nonneg3(current_walk, "current_walk") ** 2
        if not (math.isfinite(prior_sigma_mps) and prior_sigma_mps > 0):
            raise ObserverError(f"prior_sigma_mps: must be > 0, got {prior_sigma_mps!r}")
        if not (math.isfinite(confidence_scale_mps) and confidence_scale_mps > 0):
            raise ObserverError(f"confidence_scale_mps: must be > 0, got {confidence_scale_mps!r}")
        if np.any(self.r == 0):
            raise ObserverError("sigma_position_m: must be > 0 (the filter divides by it)")
        self.prior_var = float(prior_sigma_mps) ** 2
        self.scale = float(confidence_scale_mps)
        self.x: NDArray[np.float64] | None = None  # (3, 2): (p, c) per axis
        self.P = np.zeros((3, 2, 2))
        self.t = 0.0
        self.n = 0
        self._last_fix: NDArray[np.float64] | None = None

    def reset(self) -> None:
        """Forget everything (a new dive)."""
        self.x = None
        self.n = 0
        self._last_fix = None

    @property
    def estimate(self) -> CurrentEstimate:
        """The current belief (still water with the prior's variance before any fix)."""
        if self.x is None:
            prior = (self.prior_var,) * 3
            return CurrentEstimate((0.0, 0.0, 0.0), prior, confidence_of(prior, self.scale), 0.0, 0)
        var = self.P[:, 1, 1]
        return CurrentEstimate(
            _vec(self.x[:, 1]), _vec(var), confidence_of(var, self.scale), self.t, self.n
        )

    def update(
        self, measured_position: ArrayLike, through_water: ArrayLike, t: float
    ) -> CurrentEstimate:
        """One navigation fix z (m) at time t (s), the vehicle having moved through the
        water at `through_water` v_w (m/s, local frame) since the last fix: predict, then
        update (the module's equations). The first fix only sets the position."""
        z = np.asarray(measured_position, dtype=np.float64)
        vw = np.asarray(through_water, dtype=np.float64)
        if z.shape != (3,) or vw.shape != (3,) or not np.all(np.isfinite(np.r_[z, vw, t])):
            raise ObserverError(
                "update: measured_position and through_water must be three finite numbers"
            )
        if self.x is None or self._last_fix is None:
            self.x = np.stack([z, np.zeros(3)], axis=1)
            self.P = np.zeros((3, 2, 2))
            self.P[:, 0, 0] = self.r
            self.P[:, 1, 1] = self.prior_var
            self.t, self.n, self._last_fix = float(t), 1, z
            return self.estimate
        dt = float(t) - self.t
        if not dt > 0:
            raise ObserverError(f"update: time must increase, got t={t!r} after {self.t!r}")
        F = np.array([[1.0, dt], [0.0, 1.0]])
        x = self.x @ F.T
        x[:, 0] += vw * dt
        P = F @ self.P @ F.T
        P[:, 0, 0] += self.sw2 * dt * dt
        P[:, 1, 1] += self.q2 * dt
        S = P[:, 0, 0] + self.r
        K = P[:, :, 0] / S[:, None]  # (3, 2)
        x = x + K * (z - x[:, 0])[:, None]
        IKH = np.eye(2) - K[:, :, None] * np.array([1.0, 0.0])[None, None, :]
        P = IKH @ P @ np.transpose(IKH, (0, 2, 1)) + self.r[:, None, None] * (
            K[:, :, None] * K[:, None, :]
        )
        self.x, self.P, self.t, self.n = x, P, float(t), self.n + 1
        sample = (z - self._last_fix) / dt - vw
        svar = 2.0 * self.r / (dt * dt) + self.sw2
        mid = 0.5 * (z + self._last_fix)
        self._last_fix = z
        e = self.estimate
        return CurrentEstimate(
            e.velocity,
            e.variance,
            e.confidence,
            e.t,
            e.samples,
            sample=_vec(sample),
            sample_variance=_vec(svar),
            sample_point=_vec(mid),
        )


@dataclass(frozen=True)
class CellCurrent:
    """The believed current of one map cell: `mean` (m/s), `variance` per axis (m²/s², aged
    to the time asked), `confidence` in [0, 1], `samples` fused and `last_update_s`."""

    cell: Cell
    mean: Vec3
    variance: Vec3
    confidence: float
    samples: int
    last_update_s: float


class BelievedCurrentField:
    """Believed currents per map cell (the module's docstring): inverse-variance fusion of
    samples, variance ageing at `age_variance_rate` (m²/s³), confidence with σ_ref =
    `confidence_scale_mps`. `version` grows with every sample."""

    def __init__(
        self,
        frame: MapFrame,
        age_variance_rate: float = 1e-6,
        confidence_scale_mps: float = 0.05,
    ) -> None:
        if not (math.isfinite(age_variance_rate) and age_variance_rate >= 0):
            raise ObserverError(f"age_variance_rate: must be >= 0, got {age_variance_rate!r}")
        if not (math.isfinite(confidence_scale_mps) and confidence_scale_mps > 0):
            raise ObserverError(f"confidence_scale_mps: must be > 0, got {confidence_scale_mps!r}")
        self.frame = frame
        self.age_rate = float(age_variance_rate)
        self.scale = float(confidence_scale_mps)
        self._mean: dict[Cell, NDArray[np.float64]] = {}
        self._var: dict[Cell, NDArray[np.float64]] = {}
        self._n: dict[Cell, int] = {}
        self._t: dict[Cell, float] = {}
        self.version = 0

    def __len__(self) -> int:
        return len(self._mean)

    def __iter__(self) -> Iterator[Cell]:
        return iter(sorted(self._mean))

    def _aged(self, cell: Cell, t: float | None) -> NDArray[np.float64]:
        var = self._var[cell]
        if t is None:
            return var
        return var + self.age_rate * max(0.0, float(t) - self._t[cell])

    def add_sample_cell(
        self, cell: Cell, velocity: ArrayLike, variance: float | ArrayLike, t: float
    ) -> CellCurrent:
        """Fuse one sample (m/s, variance m²/s² per axis or one value) into `cell` at time t
        (s): P ← P(t), P' = (1/P + 1/R)⁻¹, m' = P'(m/P + s/R)."""
        c = (int(cell[0]), int(cell[1]), int(cell[2]))
        if not self.frame.contains_cell(c):
            raise ObserverError(f"cell {list(c)} is off the map of shape {self.frame.shape}")
        s = np.asarray(velocity, dtype=np.float64)
        r = np.broadcast_to(np.asarray(variance, dtype=np.float64), (3,)).copy()
        if s.shape != (3,) or not np.all(np.isfinite(s)):
            raise ObserverError(f"velocity: must be three finite m/s, got {velocity!r}")
        if not np.all(np.isfinite(r)) or np.any(r <= 0):
            raise ObserverError(f"variance: must be finite and > 0, got {variance!r}")
        if c in self._mean:
            p = self._aged(c, t)
            p_new = 1.0 / (1.0 / p + 1.0 / r)
            self._mean[c] = p_new * (self._mean[c] / p + s / r)
            self._var[c] = p_new
            self._n[c] += 1
            self._t[c] = max(self._t[c], float(t))
        else:
            self._mean[c], self._var[c], self._n[c], self._t[c] = s.copy(), r, 1, float(t)
        self.version += 1
        result = self.at_cell(c)
        assert result is not None
        return result

    def add_sample(
        self, point_m: ArrayLike, velocity: ArrayLike, variance: float | ArrayLike, t: float
    ) -> CellCurrent:
        """:meth:`add_sample_cell` for the map cell containing `point_m` (metres); a point
        off the map raises FrameError."""
        return self.add_sample_cell(
            self.frame.cell_of(point_m, "sample point"), velocity, variance, t
        )

    def add_estimate(self, estimate: CurrentEstimate) -> CellCurrent | None:
        """Fuse an observer step's raw sample at its midpoint (None when it has none, or
        when the midpoint is off the map)."""
        if estimate.sample is None or estimate.sample_point is None:
            return None
        if not self.frame.contains_point(estimate.sample_point):
            return None
        assert estimate.sample_variance is not None
        return self.add_sample(
            estimate.sample_point, estimate.sample, estimate.sample_variance, estimate.t
        )

    def at_cell(self, cell: Cell, t: float | None = None) -> CellCurrent | None:
        """The belief of a cell, its variance aged to t (None: as last updated); None for a
        cell never visited."""
        c = (int(cell[0]), int(cell[1]), int(cell[2]))
        if c not in self._mean:
            return None
        var = self._aged(c, t)
        return CellCurrent(
            c,
            _vec(self._mean[c]),
            _vec(var),
            confidence_of(var, self.scale),
            self._n[c],
            self._t[c],
        )

    def at_point(self, point_m: ArrayLike, t: float | None = None) -> CellCurrent | None:
        """The belief of the cell containing `point_m` (None off the map or unvisited)."""
        if not self.frame.contains_point(point_m):
            return None
        return self.at_cell(self.frame.cell_of(point_m), t)

    def velocity_at(self, point_m: ArrayLike, t: float | None = None) -> tuple[Vec3, float]:
        """(mean m/s, confidence) at a point: an unknown cell is still water, confidence 0."""
        b = self.at_point(point_m, t)
        return ((0.0, 0.0, 0.0), 0.0) if b is None else (b.mean, b.confidence)

    def to_arrays(
        self, t: float | None = None
    ) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The known cells, sorted: (cells (n, 3), mean (n, 3) m/s, confidence (n,),
        last update (n,) s)."""
        keys = sorted(self._mean)
        cells = np.array(keys, dtype=np.int64).reshape(-1, 3)
        mean = np.array([self._mean[k] for k in keys], dtype=np.float64).reshape(-1, 3)
        conf = np.array([confidence_of(self._aged(k, t), self.scale) for k in keys])
        last = np.array([self._t[k] for k in keys], dtype=np.float64)
        return cells, mean, conf, last

    def dense(self, t: float | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The belief on the whole map: mean (nx, ny, nz, 3) m/s and confidence (nx, ny, nz),
        unknown cells zero."""
        nx, ny, nz = self.frame.shape
        if nx * ny * nz > MAX_DENSE_CELLS:
            raise ObserverError(f"dense: the map has {nx * ny * nz:,} cells, over the limit")
        mean = np.zeros((nx, ny, nz, 3))
        conf = np.zeros((nx, ny, nz))
        cells, m, c, _ = self.to_arrays(t)
        if len(cells):
            mean[cells[:, 0], cells[:, 1], cells[:, 2]] = m
            conf[cells[:, 0], cells[:, 1], cells[:, 2]] = c
        return mean, conf
