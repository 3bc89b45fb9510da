"""The imaging sonar in metres: obstacle boxes within range.

An obstacle is an axis-aligned box [lo, hi] in metres (a grid obstacle of cells lo..hi is
the box lo·s - s/2 .. hi·s + s/2, world/frames.py). Its nearest point to the sonar at p is
q = clip(p, lo, hi) per axis; the obstacle is detected when

    |q - p| <= range_m   and   q is in the horizontal sector fov_deg around the yaw,

the sector tested by the camera's :func:`~auvplan.sensors.camera.view_cone` (fov_deg = 360,
the default, is all around, like the grid's sonar). The grid's sonar uses the Chebyshev
distance between cells (a cube); in metres the range is Euclidean (a sphere).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.sensors.camera import METRIC_RANGE_RTOL, SensorError, view_cone, yaw_forward


@dataclass(frozen=True)
class SonarContact:
    """One detected obstacle: its index in the boxes given, the distance (m) and the nearest
    point (m)."""

    index: int
    distance_m: float
    nearest_m: tuple[float, float, float]


@dataclass(frozen=True)
class MetricSonar:
    """An imaging sonar of range `range_m` (metres, Euclidean) over a horizontal sector of
    `fov_deg` around the yaw (the module's rule)."""

    range_m: float = 20.0
    fov_deg: float = 360.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.range_m) and self.range_m >= 0.0):
            raise SensorError(f"sonar: range_m must be finite and >= 0, got {self.range_m!r}")
        if not 0.0 < self.fov_deg <= 360.0:
            raise SensorError(f"sonar: fov_deg must be in (0, 360], got {self.fov_deg!r}")

    def in_range(
        self, position: ArrayLike, yaw: float, lo: ArrayLike, hi: ArrayLike
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64], NDArray[np.float64]]:
        """For boxes lo, hi (n, 3): (detected (n,), distance (n,), nearest point (n, 3))."""
        p = np.asarray(position, dtype=np.float64)
        a = np.asarray(lo, dtype=np.float64).reshape(-1, 3)
        b = np.asarray(hi, dtype=np.float64).reshape(-1, 3)
        if a.shape != b.shape or np.any(a > b):
            raise SensorError("sonar: obstacle boxes need lo <= hi, both of shape (n, 3)")
        q = np.clip(p, a, b)
        off = q - p
        dist = np.sqrt((off**2).sum(-1))
        seen = view_cone(off, yaw_forward(yaw), self.range_m, self.fov_deg, METRIC_RANGE_RTOL)
        return seen, dist, q

    def detect(
        self, position: ArrayLike, yaw: float, lo: ArrayLike, hi: ArrayLike
    ) -> list[SonarContact]:
        """The detected obstacles, nearest first."""
        seen, dist, q = self.in_range(position, yaw, lo, hi)
        idx = np.flatnonzero(seen)
        idx = idx[np.argsort(dist[idx], kind="stable")]
        return [
            SonarContact(int(i), float(dist[i]), (float(q[i, 0]), float(q[i, 1]), float(q[i, 2])))
            for i in idx
        ]
