"""The camera's view geometry, the metric camera, visibility and the downward pipeline view.

:func:`view_cone` is **the** definition of what a camera sees, in any unit: the grid's
:class:`~auvplan.world.perception.Camera` calls it with offsets in cells and a compass
heading's unit vector, :class:`MetricCamera` with offsets in metres and the unit vector of a
yaw. A target at offset t = target - camera is in view when

    |t| <= R   and   (t_x f_x + t_y f_y) / |t_h| >= cos(fov / 2) - 1e-12,

t_h = (t_x, t_y) its horizontal part and f the horizontal forward unit vector; a target
straight above or below (|t_h| = 0) passes the angle test (the camera tilts). The 1e-12
keeps targets exactly on the cone's edge inside despite rounding.

Frame (world/frames.py): x east, y north, z depth down; yaw ψ from east counter-clockwise,
forward f = (cos ψ, sin ψ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.errors import AuvplanError

METRIC_RANGE_RTOL = 1e-9  # metres are rounded: a target on the range sphere stays in view


class SensorError(AuvplanError):
    """A sensor's parameters are impossible (a negative range, a probability above 1)."""


def view_cone(
    offset: ArrayLike,
    forward: ArrayLike,
    range_: float,
    fov_deg: float,
    range_rtol: float = 0.0,
) -> NDArray[np.bool_]:
    """Whether targets at `offset` (..., 3) are in view of a camera facing `forward`
    (broadcast; (..., 2) or (..., 3), only x, y are read; a unit vector) with range
    `range_` (the offset's units) and horizontal field of view `fov_deg`: the rule of the
    module's docstring, the range test relaxed to |t| <= R·(1 + range_rtol)."""
    t = np.asarray(offset, dtype=np.float64)
    dist = np.sqrt((t**2).sum(-1))
    horiz = np.hypot(t[..., 0], t[..., 1])
    hv = np.asarray(forward)
    dot = t[..., 0] * hv[..., 0] + t[..., 1] * hv[..., 1]
    cos_half = np.cos(np.radians(fov_deg / 2)) - 1e-12
    with np.errstate(invalid="ignore", divide="ignore"):
        inside = np.where(horiz > 0, dot / np.where(horiz > 0, horiz, 1.0) >= cos_half, True)
    limit = range_ if range_rtol == 0.0 else range_ * (1.0 + range_rtol)
    return np.asarray((dist <= limit) & inside)


def yaw_forward(yaw: float | ArrayLike) -> NDArray[np.float64]:
    """The horizontal forward unit vector (cos ψ, sin ψ) of each yaw, shape (..., 2)."""
    y = np.asarray(yaw, dtype=np.float64)
    return np.stack([np.cos(y), np.sin(y)], axis=-1)


def _check_camera(range_: float, fov_deg: float, detection_prob: float, what: str) -> None:
    if not (math.isfinite(range_) and range_ >= 0.0):
        raise SensorError(f"{what}: range must be finite and >= 0, got {range_!r}")
    if not 0.0 < fov_deg <= 360.0:
        raise SensorError(f"{what}: fov_deg must be in (0, 360], got {fov_deg!r}")
    if not 0.0 <= detection_prob <= 1.0:
        raise SensorError(f"{what}: detection_prob must be in [0, 1], got {detection_prob!r}")


@dataclass(frozen=True)
class VisibilityChange:
    """From `at_s` on, the visibility factor moves linearly over `ramp_s` seconds from its
    value at `at_s` to `factor` (0 blinds the camera, 1 is clear water, above 1 clearer than
    the nominal range)."""

    at_s: float
    factor: float
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("at_s", "factor", "ramp_s"):
            v = getattr(self, name)
            if not math.isfinite(v) or (name != "at_s" and v < 0.0):
                raise SensorError(f"visibility change: {name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class Visibility:
    """Water visibility over time: the factor k(t) that scales the camera's range,
    R(t) = k(t)·R. k = `initial` before the first change; each :class:`VisibilityChange`
    (sorted by time) then ramps k linearly from k(at_s) to its factor over its ramp_s
    (a step when ramp_s = 0):

        k(t) = k(a) + (f - k(a)) · min(1, (t - a) / ramp)   for a <= t < the next change.

    A scripted ``visibility_changes`` event (turbid water) adds a change."""

    changes: tuple[VisibilityChange, ...] = ()
    initial: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.initial) and self.initial >= 0.0):
            raise SensorError(f"visibility: initial must be finite and >= 0, got {self.initial}")
        object.__setattr__(self, "changes", tuple(sorted(self.changes, key=lambda c: c.at_s)))

    def with_change(self, change: VisibilityChange) -> Visibility:
        """This schedule with one more change (an event firing)."""
        return Visibility((*self.changes, change), self.initial)

    def factor(self, t: float) -> float:
        """k(t), the rule of the class docstring."""
        k = self.initial
        n = len(self.changes)
        for i, c in enumerate(self.changes):
            if c.at_s > t:
                break
            nxt = self.changes[i + 1].at_s if i + 1 < n else math.inf
            end = min(t, nxt)  # this change acts until t or the next change
            frac = 1.0 if c.ramp_s == 0.0 else min(1.0, (end - c.at_s) / c.ramp_s)
            k = k + (c.factor - k) * frac
        return k


CLEAR_WATER = Visibility()


@dataclass(frozen=True)
class MetricCamera:
    """The camera of the continuous world: range `range_m` metres (Euclidean), horizontal
    field of view `fov_deg` centred on the yaw, detection probability `detection_prob` per
    look at a target in view; the range shrinks or grows with the water's visibility
    factor k: R = k·range_m. The view is :func:`view_cone`, the grid camera's."""

    range_m: float = 30.0
    fov_deg: float = 120.0
    detection_prob: float = 1.0

    def __post_init__(self) -> None:
        _check_camera(self.range_m, self.fov_deg, self.detection_prob, "camera")

    def sees(
        self, offset_m: ArrayLike, yaw: float | ArrayLike, visibility: float = 1.0
    ) -> NDArray[np.bool_]:
        """Whether targets at `offset_m` = target - camera (..., 3), metres, are in view
        from `yaw` (radians, broadcast) at visibility factor `visibility`."""
        return view_cone(
            offset_m,
            yaw_forward(yaw),
            self.range_m * visibility,
            self.fov_deg,
            range_rtol=METRIC_RANGE_RTOL,
        )

    def in_view(
        self, position: ArrayLike, yaw: float, target: ArrayLike, visibility: float = 1.0
    ) -> bool:
        return bool(self.sees(np.subtract(target, position), yaw, visibility))

    def in_view_many(
        self, position: ArrayLike, yaw: float, targets: ArrayLike, visibility: float = 1.0
    ) -> NDArray[np.bool_]:
        """in_view for each row of `targets` (n, 3), metres."""
        return self.sees(np.asarray(targets, np.float64) - np.asarray(position), yaw, visibility)

    def perceive(
        self,
        position: ArrayLike,
        yaw: float,
        target: ArrayLike | None,
        rng: np.random.Generator,
        visibility: float = 1.0,
    ) -> bool:
        """One look at the target: in view, then a Bernoulli(detection_prob) draw (the grid
        camera's rule: no draw when out of view)."""
        if target is None or not self.in_view(position, yaw, target, visibility):
            return False
        return bool(rng.random() < self.detection_prob)


@dataclass(frozen=True)
class PipelineSighting:
    """What the downward camera reports of the pipeline: `lateral_m` the horizontal distance
    to it, `signed_lateral_m` the same, positive when the vehicle is to the left of the pipeline
    (looking along the pipeline's direction), `along_m` the distance
    along the pipeline from its first point to the nearest point, `altitude_m` the
    pipeline's depth there minus the vehicle's, and `nearest_m` that point."""

    lateral_m: float
    signed_lateral_m: float
    along_m: float
    altitude_m: float
    nearest_m: tuple[float, float, float]


@dataclass(frozen=True)
class PipelineView:
    """The camera looking down at a pipeline (a polyline of points in metres). The nearest
    point q of the polyline to the vehicle p in the horizontal plane is found segment by
    segment (projection u = clip(((p - a)·(b - a))_h / |b - a|_h², 0, 1), q = a + u (b - a));
    the pipeline is seen when

        |p - q|_h <= lateral_range_m   and   min_altitude_m <= q_z - p_z <= k · max_altitude_m,

    i.e. within the image's lateral reach and below the vehicle within the camera's range
    scaled by the visibility factor k (``sees`` is this rule for any points q). The
    thesis's camera images the pipeline up to two cells to either side: lateral_range_m =
    2·cell_size_m (10 m at the default 5 m). `min_altitude_m` (<= 0) lets a pipeline
    slightly above the camera count as below it: on the planner's map, where the vehicle
    tracks in the pipeline's own cells, -s/2 (the pipeline within the vehicle's cell)."""

    lateral_range_m: float = 10.0
    max_altitude_m: float = 30.0
    min_altitude_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lateral_range_m", "max_altitude_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise SensorError(f"pipeline view: {name} must be finite and >= 0, got {v!r}")
        v = self.min_altitude_m
        if not (math.isfinite(v) and v <= 0.0):
            raise SensorError(f"pipeline view: min_altitude_m must be finite and <= 0, got {v!r}")

    def sees(
        self, position: ArrayLike, points: ArrayLike, visibility: float = 1.0
    ) -> NDArray[np.bool_]:
        """The class's rule for each point q of `points` (..., 3), metres: its horizontal
        distance from `position` within the lateral range, its altitude q_z - p_z within
        [min_altitude_m, k · max_altitude_m]."""
        p = np.asarray(position, dtype=np.float64)
        q = np.asarray(points, dtype=np.float64)
        lateral = np.hypot(q[..., 0] - p[0], q[..., 1] - p[1])
        altitude = q[..., 2] - p[2]
        return np.asarray(
            (lateral <= self.lateral_range_m * (1.0 + METRIC_RANGE_RTOL))
            & (altitude >= self.min_altitude_m)
            & (altitude <= self.max_altitude_m * visibility)
        )

    def nearest(self, position: ArrayLike, polyline: ArrayLike) -> PipelineSighting:
        """The nearest point's geometry (seen or not)."""
        p = np.asarray(position, dtype=np.float64)
        pts = np.asarray(polyline, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 1:
            raise SensorError(f"pipeline: need points (n >= 1, 3), got shape {pts.shape}")
        if len(pts) == 1:
            a = b = pts[:1]
        else:
            a, b = pts[:-1], pts[1:]
        d = b - a
        dh2 = d[:, 0] ** 2 + d[:, 1] ** 2
        rel = p - a
        with np.errstate(invalid="ignore", divide="ignore"):
            u = np.where(dh2 > 0, (rel[:, 0] * d[:, 0] + rel[:, 1] * d[:, 1]) / dh2, 0.0)
        u = np.clip(u, 0.0, 1.0)
        q = a + u[:, None] * d
        lat = np.hypot(p[0] - q[:, 0], p[1] - q[:, 1])
        i = int(np.argmin(lat))
        seg_len = np.linalg.norm(d, axis=1)
        along = float(seg_len[:i].sum() + u[i] * seg_len[i])
        cross = d[i, 0] * (p[1] - q[i, 1]) - d[i, 1] * (p[0] - q[i, 0])
        signed = float(lat[i]) if cross > 0 else -float(lat[i])
        return PipelineSighting(
            lateral_m=float(lat[i]),
            signed_lateral_m=signed,
            along_m=along,
            altitude_m=float(q[i, 2] - p[2]),
            nearest_m=(float(q[i, 0]), float(q[i, 1]), float(q[i, 2])),
        )

    def observe(
        self, position: ArrayLike, polyline: ArrayLike, visibility: float = 1.0
    ) -> PipelineSighting | None:
        """The sighting when the pipeline is seen (the class's rule), else None."""
        s = self.nearest(position, polyline)
        return s if bool(self.sees(position, s.nearest_m, visibility)) else None
