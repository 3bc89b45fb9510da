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
        self._r = [float(v) for v in self.r]
        self._sw2 = [float(v) for v in self.sw2]
        self._q2 = [float(v) for v in self.q2]
        # per axis [p, c, P_pp, P_pc, P_cc]; plain floats: one fix costs a few µs
        self._s: list[list[float]] | None = None
        self.t = 0.0
        self.n = 0
        self._last_fix: tuple[float, float, float] | None = None

    def reset(self) -> None:
        """Forget everything (a new dive)."""
        self._s = None
        self.n = 0
        self._last_fix = None

    @property
    def x(self) -> NDArray[np.float64] | None:
        """The state (3, 2): (p, c) per axis; None before the first fix."""
        return None if self._s is None else np.array([[a[0], a[1]] for a in self._s])

    @property
    def P(self) -> NDArray[np.float64] | None:
        """The covariance (3, 2, 2) per axis; None before the first fix."""
        if self._s is None:
            return None
        return np.array([[[a[2], a[3]], [a[3], a[4]]] for a in self._s])

    @property
    def estimate(self) -> CurrentEstimate:
        """The current belief (still water with the prior's variance before any fix)."""
        if self._s is None:
            prior = (self.prior_var,) * 3
            return CurrentEstimate((0.0, 0.0, 0.0), prior, confidence_of(prior, self.scale), 0.0, 0)
        a, b, c = self._s
        var = (a[4], b[4], c[4])
        return CurrentEstimate(
            (a[1], b[1], c[1]), var, confidence_of(var, self.scale), self.t, self.n
        )

    def update(
        self, measured_position: ArrayLike, through_water: ArrayLike, t: float
    ) -> CurrentEstimate:
        """One navigation fix z (m) at time t (s), the vehicle having moved through the
        water at `through_water` v_w (m/s, local frame) since the last fix: predict, then
        update (the module's equations, written out for the 2 x 2 case per axis: with
        P⁻ = F P Fᵀ + Q, K = (P⁻_pp, P⁻_pc) / (P⁻_pp + R) and A = I - K H the Joseph form
        gives P_pp = (1 - K_p)² P⁻_pp + K_p² R, P_pc = (1 - K_p)(P⁻_pc - K_c P⁻_pp) +
        K_p K_c R, P_cc = K_c² P⁻_pp - 2 K_c P⁻_pc + P⁻_cc + K_c² R). The first fix only
        sets the position."""
        zx, zy, zz = (float(v) for v in _three(measured_position, "measured_position"))
        vw = _three(through_water, "through_water")
        t = float(t)
        if not math.isfinite(t):
            raise ObserverError(f"update: t must be finite, got {t!r}")
        z = (zx, zy, zz)
        if self._s is None or self._last_fix is None:
            self._s = [[z[i], 0.0, self._r[i], 0.0, self.prior_var] for i in range(3)]
            self.t, self.n, self._last_fix = t, 1, z
            return self.estimate
        dt = t - self.t
        if not dt > 0:
            raise ObserverError(f"update: time must increase, got t={t!r} after {self.t!r}")
        last = self._last_fix
        sample, svar, mid = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        for i in range(3):
            p, c, ppp, ppc, pcc = self._s[i]
            r = self._r[i]
            # predict
            p = p + (c + vw[i]) * dt
            ppp = ppp + 2.0 * dt * ppc + dt * dt * pcc + self._sw2[i] * dt * dt
            ppc = ppc + dt * pcc
            pcc = pcc + self._q2[i] * dt
            # update
            k_p = ppp / (ppp + r)
            k_c = ppc / (ppp + r)
            innov = z[i] - p
            p, c = p + k_p * innov, c + k_c * innov
            self._s[i] = [
                p,
                c,
                (1.0 - k_p) ** 2 * ppp + k_p * k_p * r,
                (1.0 - k_p) * (ppc - k_c * ppp) + k_p * k_c * r,
                k_c * k_c * ppp - 2.0 * k_c * ppc + pcc + k_c * k_c * r,
            ]
            sample[i] = (z[i] - last[i]) / dt - vw[i]
            svar[i] = 2.0 * r / (dt * dt) + self._sw2[i]
            mid[i] = 0.5 * (z[i] + last[i])
        self.t, self.n, self._last_fix = t, self.n + 1, z
        e = self.estimate
        return CurrentEstimate(
            e.velocity,
            e.variance,
            e.confidence,
            e.t,
            e.samples,
            sample=(sample[0], sample[1], sample[2]),
            sample_variance=(svar[0], svar[1], svar[2]),
            sample_point=(mid[0], mid[1], mid[2]),
        )


def _three(value: ArrayLike, name: str) -> tuple[float, float, float]:
    """Three finite floats (a tuple or list is read without numpy)."""
    if isinstance(value, tuple | list) and len(value) == 3:
        a, b, c = (float(v) for v in value)
    else:
        arr = np.asarray(value, dtype=np.float64)
        if arr.shape != (3,):
            raise ObserverError(f"update: {name} must be three finite numbers, got {value!r}")
        a, b, c = float(arr[0]), float(arr[1]), float(arr[2])
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        raise ObserverError(f"update: {name} must be three finite numbers, got {value!r}")
    return (a, b, c)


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
