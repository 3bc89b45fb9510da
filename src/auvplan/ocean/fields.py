"""Current fields: the sea's velocity v_c(x, y, z, t) in m/s on the local frame.

Frame (world/frames.py): x east, y north, z depth positive down, t seconds from the
mission's start; a velocity (u, v, w) is (east, north, down) in m/s.

Every field offers two evaluations:

* ``velocity(points, t)``: vectorised, points (..., 3) in metres, t a scalar or an array
  broadcast against ``points[..., 0]``; returns (..., 3) m/s;
* ``velocity_at(x, y, z, t)``: one point, plain floats in and a ``(u, v, w)`` tuple out,
  for the simulator's control loop (10-20 Hz): the analytic fields use ``math`` only and
  the gridded field a single-cell multilinear blend, no array allocation per axis.

The analytic currents are a spatial pattern times a depth profile times a tide:

    v_c(p, t) = V · m(p) · g(z) · τ(t)

with V the current's velocity (direction · speed), m the pattern (1 for a uniform current,
the smoothed box below), g the shear (:class:`LinearShear`, :class:`PowerLawShear`; 1 with
none) and τ the tide (:class:`Tide`; 1 with none). Fields superpose: :class:`FieldSum`.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import RegularGridInterpolator

from auvplan.ocean.errors import OceanError

Vec3 = tuple[float, float, float]
Outside = Literal["zero", "clamp"]

# the six grid directions of a CurrentSpec, as unit vectors of the local frame
DIRECTION_VECTORS: dict[str, Vec3] = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "up": (0.0, 0.0, -1.0),  # towards the surface: depth decreases
    "down": (0.0, 0.0, 1.0),
}


def strength_to_speed(strength: float, cell_size_m: float, step_seconds: float) -> float:
    """The mean speed (m/s) of a grid current of push probability `strength`.

    Thesis semantics: each step of Δt = `step_seconds` the current moves the vehicle one
    cell of side s = `cell_size_m` with probability p = `strength`, so the expected drift
    per step is p·s and the mean drift speed is

        |V| = p · s / Δt.

    With the defaults (s = 5 m, Δt = 10 s) strength 1 is 0.5 m/s, the cruise speed, which is
    the grid's rule "strength 1 holds a vehicle moving against it in place".
    """
    if not (0.0 <= strength <= 1.0):
        raise OceanError(f"strength: must be a probability in [0, 1], got {strength!r}")
    if not (cell_size_m > 0.0 and step_seconds > 0.0):
        raise OceanError(
            f"cell_size_m and step_seconds must be > 0, got {cell_size_m!r}, {step_seconds!r}"
        )
    return float(strength) * float(cell_size_m) / float(step_seconds)


def smooth_step(t: ArrayLike) -> NDArray[np.float64]:
    """The cubic smooth step S(t) = 3t² - 2t³ of t clipped to [0, 1]: 0 for t <= 0, 1 for
    t >= 1, C¹ (zero slope at both ends)."""
    u = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def _smooth_step1(t: float) -> float:
    u = 0.0 if t <= 0.0 else 1.0 if t >= 1.0 else t
    return u * u * (3.0 - 2.0 * u)


# ---------------------------------------------------------------------- modifiers
@dataclass(frozen=True)
class LinearShear:
    """Speed varying linearly with depth: g(z) = max(0, 1 + slope_per_m · (z - z_ref_m)).

    g = 1 at the reference depth; a negative slope weakens the current with depth (a
    wind-driven surface current), a positive one strengthens it. The clamp at 0 keeps the
    current from reversing below the depth where the line crosses zero."""

    slope_per_m: float
    z_ref_m: float = 0.0

    def factor(self, z: ArrayLike) -> NDArray[np.float64]:
        g = 1.0 + self.slope_per_m * (np.asarray(z, dtype=np.float64) - self.z_ref_m)
        return np.maximum(g, 0.0)

    def factor1(self, z: float) -> float:
        return max(0.0, 1.0 + self.slope_per_m * (z - self.z_ref_m))


@dataclass(frozen=True)
class PowerLawShear:
    """The bottom boundary layer's power law (the 1/7 law for α = 1/7):

        g(z) = (h(z) / h_ref)^α,   h(z) = max(0, seabed_depth_m - z),
        h_ref = seabed_depth_m - z_ref_m,

    h the height above the seabed: g = 1 at the reference depth, 0 on the seabed and below
    it; above the reference it grows (for α > 0)."""

    seabed_depth_m: float
    z_ref_m: float = 0.0
    exponent: float = 1.0 / 7.0

    def __post_init__(self) -> None:
        if not self.seabed_depth_m > self.z_ref_m:
            raise OceanError(
                f"seabed_depth_m ({self.seabed_depth_m!r}) must be deeper than z_ref_m "
                f"({self.z_ref_m!r})"
            )

    def factor(self, z: ArrayLike) -> NDArray[np.float64]:
        h = np.maximum(self.seabed_depth_m - np.asarray(z, dtype=np.float64), 0.0)
        return np.asarray((h / (self.seabed_depth_m - self.z_ref_m)) ** self.exponent)

    def factor1(self, z: float) -> float:
        h = max(self.seabed_depth_m - z, 0.0)
        return float((h / (self.seabed_depth_m - self.z_ref_m)) ** self.exponent)


DepthProfile = LinearShear | PowerLawShear


@dataclass(frozen=True)
class Tide:
    """A tidal variation in time: τ(t) = mean + amplitude · cos(2π (t - phase_s) / period_s).

    mean 0 and amplitude 1 make a reversing tidal stream (flood, slack, ebb); mean 1 and a
    small amplitude a current that strengthens and weakens. The default period is the M2
    semidiurnal tide's, 12.42 h = 44,712 s."""

    period_s: float = 44_712.0
    amplitude: float = 1.0
    phase_s: float = 0.0
    mean: float = 0.0

    def __post_init__(self) -> None:
        if not self.period_s > 0.0:
            raise OceanError(f"period_s: must be > 0, got {self.period_s!r}")

    def factor(self, t: ArrayLike) -> NDArray[np.float64]:
        w = 2.0 * math.pi / self.period_s
        return self.mean + self.amplitude * np.cos(w * (np.asarray(t, np.float64) - self.phase_s))

    def factor1(self, t: float) -> float:
        w = 2.0 * math.pi / self.period_s
        return self.mean + self.amplitude * math.cos(w * (t - self.phase_s))


# ---------------------------------------------------------------------- fields
@runtime_checkable
class CurrentField(Protocol):
    """A velocity field v_c(p, t) in m/s (see the module's docstring)."""

    def velocity(self, points: ArrayLike, t: ArrayLike = 0.0) -> NDArray[np.float64]: ...

    def velocity_at(self, x: float, y: float, z: float, t: float = 0.0) -> Vec3: ...


def _points(points: ArrayLike) -> NDArray[np.float64]:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 0 or p.shape[-1] != 3:
        raise OceanError(f"points: must have shape (..., 3), got {p.shape}")
    return p


def _vec3(v: Sequence[float], what: str) -> Vec3:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise OceanError(f"{what}: must be three finite numbers, got {v!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class _Modulated:
    """The shared V · g(z) · τ(t) part of the analytic currents."""

    velocity_mps: Vec3
    shear: DepthProfile | None = None
    tide: Tide | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "velocity_mps", _vec3(self.velocity_mps, "velocity_mps"))

    def _scale(self, p: NDArray[np.float64], t: ArrayLike) -> NDArray[np.float64]:
        k = np.ones(p.shape[:-1])
        if self.shear is not None:
            k = k * self.shear.factor(p[..., 2])
        if self.tide is not None:
            k = k * self.tide.factor(t)
        return k

    def _scale1(self, z: float, t: float) -> float:
        k = 1.0
        if self.shear is not None:
            k *= self.shear.factor1(z)
        if self.tide is not None:
            k *= self.tide.factor1(t)
        return k


@dataclass(frozen=True)
class UniformCurrent(_Modulated):
    """The same flow everywhere: v_c = V · g(z) · τ(t)."""

    def velocity(self, points: ArrayLike, t: ArrayLike = 0.0) -> NDArray[np.float64]:
        p = _points(points)
        return self._scale(p, t)[..., None] * np.asarray(self.velocity_mps)

    def velocity_at(self, x: float, y: float, z: float, t: float = 0.0) -> Vec3:
        k = self._scale1(z, t)
        u, v, w = self.velocity_mps
        return (u * k, v * k, w * k)


@dataclass(frozen=True)
class BoxCurrent(_Modulated):
    """A uniform flow inside the box [lo_m, hi_m] with smoothed edges:

        v_c(p, t) = V · m(p) · g(z) · τ(t),
        m(p) = Π_axes S((p_a - lo_a)/e + ½) · S((hi_a - p_a)/e + ½),

    S the cubic :func:`smooth_step` and e = `edge_width_m`. Along each axis the ramp runs
    from e/2 outside the face (m = 0) to e/2 inside it (m = 1), passing ½ on the face; so
    m = 1 deeper than e/2 inside the box, m = 0 farther than e/2 outside, and m is C¹
    everywhere. With e = the cell size s (the default of the specs), a grid box of cells
    lo..hi (metric box lo·s - s/2 .. hi·s + s/2) has the full speed at every one of its
    cells' centres and none at any other cell's centre, as on the grid. e = 0 is a sharp
    box (m = 1 on the closed box, 0 outside)."""

    lo_m: Vec3 = (0.0, 0.0, 0.0)
    hi_m: Vec3 = (0.0, 0.0, 0.0)
    edge_width_m: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        lo, hi = _vec3(self.lo_m, "lo_m"), _vec3(self.hi_m, "hi_m")
        if any(a > b for a, b in zip(lo, hi, strict=True)):
            raise OceanError(f"lo_m {list(lo)} must not exceed hi_m {list(hi)}")
        e = float(self.edge_width_m)
        if not (math.isfinite(e) and e >= 0.0):
            raise OceanError(f"edge_width_m: must be finite and >= 0, got {self.edge_width_m!r}")
        object.__setattr__(self, "lo_m", lo)
        object.__setattr__(self, "hi_m", hi)
        object.__setattr__(self, "edge_width_m", e)

    def mask(self, points: ArrayLike) -> NDArray[np.float64]:
        """m(p) for each point (..., 3), in [0, 1]."""
        p = _points(points)
        lo, hi, e = np.asarray(self.lo_m), np.asarray(self.hi_m), self.edge_width_m
        if e == 0.0:
            return np.all((p >= lo) & (p <= hi), axis=-1).astype(np.float64)
        m = smooth_step((p - lo) / e + 0.5) * smooth_step((hi - p) / e + 0.5)
        return np.asarray(np.prod(m, axis=-1))

    def mask1(self, x: float, y: float, z: float) -> float:
        (x0, y0, z0), (x1, y1, z1), e = self.lo_m, self.hi_m, self.edge_width_m
        if e == 0.0:
            inside = x0 <= x <= x1 and y0 <= y <= y1 and z0 <= z <= z1
            return 1.0 if inside else 0.0
        m = 1.0
        for c, a, b in ((x, x0, x1), (y, y0, y1), (z, z0, z1)):
            m *= _smooth_step1((c - a) / e + 0.5) * _smooth_step1((b - c) / e + 0.5)
            if m == 0.0:
                return 0.0
        return m

    def velocity(self, points: ArrayLike, t: ArrayLike = 0.0) -> NDArray[np.float64]:
        p = _points(points)
        k = self.mask(p) * self._scale(p, t)
        return k[..., None] * np.asarray(self.velocity_mps)

    def velocity_at(self, x: float, y: float, z: float, t: float = 0.0) -> Vec3:
        m = self.mask1(x, y, z)
        if m == 0.0:
            return (0.0, 0.0, 0.0)
        k = m * self._scale1(z, t)
        u, v, w = self.velocity_mps
        return (u * k, v * k, w * k)


@dataclass(frozen=True, eq=False)
class GriddedCurrent:
    """A current sampled on a rectilinear grid, interpolated multilinearly.

    `axes` are the strictly increasing coordinates (x, y, z) in metres, and t in seconds
    when the field varies in time; `values` has shape (len(x), len(y), len(z)[, len(t)], 3),
    the last axis (u, v, w) in m/s. Between samples v_c is the multilinear interpolation
    (scipy's :class:`~scipy.interpolate.RegularGridInterpolator`, method "linear"; a field
    linear in each coordinate is reproduced exactly). An axis of a single sample is
    constant along it. Outside the grid, `outside` says:

    * ``"zero"``: v_c = 0 at a point outside the grid's box in space (still water beyond
      the survey); a time outside the samples is clamped to the first or last one;
    * ``"clamp"``: every coordinate is clamped onto the grid's box first, so the nearest
      face's value continues outwards.

    ``velocity_at`` blends the 2^d samples of the one cell that holds the point (the same
    formula as the interpolator: per axis v = (1 - w)·v_i + w·v_{i+1},
    w = (q - q_i)/(q_{i+1} - q_i)); it is there because the interpolator's per-call
    overhead is about 100 µs while the blend costs a few µs."""

    axes: tuple[NDArray[np.float64], ...]
    values: NDArray[np.float64]
    outside: Outside = "zero"
    name: str = "gridded current"
    _live: tuple[int, ...] = field(init=False, repr=False)
    _interp: RegularGridInterpolator | None = field(init=False, repr=False)
    _lists: tuple[list[float], ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        axes = tuple(np.asarray(a, dtype=np.float64) for a in self.axes)
        vals = np.asarray(self.values, dtype=np.float64)
        if len(axes) not in (3, 4):
            raise OceanError(f"{self.name}: needs axes x, y, z and optionally t, got {len(axes)}")
        want = (*(a.size for a in axes), 3)
        if vals.shape != want:
            raise OceanError(f"{self.name}: values have shape {vals.shape}, the axes need {want}")
        for label, a in zip("xyzt", axes, strict=False):
            if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
                raise OceanError(f"{self.name}: axis {label} must be 1-D, non-empty and finite")
            if a.size > 1 and not np.all(np.diff(a) > 0):
                raise OceanError(f"{self.name}: axis {label} must be strictly increasing")
        if not np.all(np.isfinite(vals)):
            raise OceanError(f"{self.name}: values must be finite (no NaN or inf)")
        if self.outside not in ("zero", "clamp"):
            raise OceanError(f"{self.name}: outside must be 'zero' or 'clamp'")
        object.__setattr__(self, "axes", axes)
        object.__setattr__(self, "values", vals)
        live = tuple(i for i, a in enumerate(axes) if a.size > 1)
        object.__setattr__(self, "_live", live)
        sub = vals[tuple(slice(None) if i in live else 0 for i in range(len(axes)))]
        interp = (
            RegularGridInterpolator(
                tuple(axes[i] for i in live), sub, method="linear", bounds_error=False
            )
            if live
            else None
        )
        object.__setattr__(self, "_interp", interp)
        object.__setattr__(self, "_lists", tuple(a.tolist() for a in axes))

    @property
    def has_time(self) -> bool:
        return len(self.axes) == 4

    def _outside_space(self, p: NDArray[np.float64]) -> NDArray[np.bool_]:
        out = np.zeros(p.shape[:-1], dtype=bool)
        for i in range(3):
            a = self.axes[i]
            out |= (p[..., i] < a[0]) | (p[..., i] > a[-1])
        return out

    def velocity(self, points: ArrayLike, t: ArrayLike = 0.0) -> NDArray[np.float64]:
        p = _points(points)
        coords = [p[..., 0], p[..., 1], p[..., 2]]
        if self.has_time:
            coords.append(np.broadcast_to(np.asarray(t, dtype=np.float64), p.shape[:-1]))
        q = np.stack(
            [np.clip(c, a[0], a[-1]) for c, a in zip(coords, self.axes, strict=True)], axis=-1
        )
        if self._interp is None:
            res = np.broadcast_to(self.values.reshape(-1, 3)[0], (*p.shape[:-1], 3)).copy()
        else:
            res = np.asarray(self._interp(q[..., list(self._live)]), dtype=np.float64)
        if self.outside == "zero":
            res[self._outside_space(p)] = 0.0
        return res

    def velocity_at(self, x: float, y: float, z: float, t: float = 0.0) -> Vec3:
        coords = (x, y, z, t)
        block = self.values
        index: list[int | slice] = []
        weights: list[float] = []
        for i, a in enumerate(self._lists):
            q = coords[i]
            if q < a[0] or q > a[-1]:
                if self.outside == "zero" and i < 3:
                    return (0.0, 0.0, 0.0)
                q = a[0] if q < a[0] else a[-1]
            n = len(a)
            if n == 1:
                index.append(0)
                continue
            j = min(max(bisect_right(a, q) - 1, 0), n - 2)
            index.append(slice(j, j + 2))
            weights.append((q - a[j]) / (a[j + 1] - a[j]))
        block = block[tuple(index)]
        for w in weights:  # contract the leading axis each time
            block = block[0] + w * (block[1] - block[0])
        return (float(block[0]), float(block[1]), float(block[2]))


@dataclass(frozen=True)
class FieldSum:
    """Superposed currents: v_c(p, t) = Σ_i v_i(p, t). No field: still water."""

    fields: tuple[CurrentField, ...] = ()

    def velocity(self, points: ArrayLike, t: ArrayLike = 0.0) -> NDArray[np.float64]:
        p = _points(points)
        out = np.zeros(p.shape)
        for f in self.fields:
            out = out + f.velocity(p, t)
        return out

    def velocity_at(self, x: float, y: float, z: float, t: float = 0.0) -> Vec3:
        u = v = w = 0.0
        for f in self.fields:
            a, b, c = f.velocity_at(x, y, z, t)
            u += a
            v += b
            w += c
        return (u, v, w)

    def __add__(self, other: CurrentField) -> FieldSum:
        extra = other.fields if isinstance(other, FieldSum) else (other,)
        return FieldSum((*self.fields, *extra))


STILL_WATER = FieldSum()
