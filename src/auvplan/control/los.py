"""Line-of-sight path following over a polyline of waypoints (goto, trackPipeline).

On segment k from p_k to p_k+1 (local frame: x east, y north), with path angle
alpha_k = atan2(y_k+1 - y_k, x_k+1 - x_k) (from east, counter-clockwise, as the yaw):

    s = (x - x_k) cos alpha_k + (y - y_k) sin alpha_k      along-track distance [m]
    e = -(x - x_k) sin alpha_k + (y - y_k) cos alpha_k     cross-track error [m], > 0 left
    psi_d = alpha_k - atan((e + sigma y_int) / Delta)       (Fossen 2011, ch. 10.3; ILOS)
    y_int' = Delta e / ((e + sigma y_int)^2 + Delta^2)      (Borhaug et al. 2008)

with lookahead Delta and integral gain sigma (sigma = 0: Fossen's plain LOS,
psi_d = alpha + atan(-e / Delta)). The integral term cancels a steady cross current, which
plain LOS answers with a constant offset e = Delta tan(asin(V_perp / U)); y_int grows only
while |e| < Delta, so a long approach from far off the path does not wind it up. The vehicle
moves to segment k+1 when s >= L_k - R (R the acceptance radius); y_int restarts at 0
there. On the last segment it has arrived when it is within R of the last waypoint; past
the end (s > L_k) it points straight at that waypoint.

Speed: u_d = clip(g * remaining, u_min, u_cruise), remaining the path length still to go,
so a goto slows down into its point. Depth: waypoints with a third column give a depth
interpolated linearly along each segment.

Progress for the status monitor: along_track_m (path length from the first waypoint to
the vehicle's projection) and cross_track_m (e); a deviation is |e| beyond a tolerance or
along_track_m that stops growing.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from auvplan.control.spec import LosSpec
from auvplan.errors import AuvplanError

__all__ = ["LosGuidance", "PathStatus"]


class PathStatus(NamedTuple):
    """What the guidance wants now and how far along the path the vehicle is."""

    heading_rad: float
    speed_ms: float
    depth_m: float | None
    segment: int
    along_track_m: float
    cross_track_m: float
    remaining_m: float
    finished: bool


class LosGuidance:
    """LOS guidance along a polyline of waypoints (k >= 2 rows of (x, y) or (x, y, z))."""

    def __init__(self, waypoints: ArrayLike, spec: LosSpec | None = None) -> None:
        wp = np.asarray(waypoints, dtype=np.float64)
        if wp.ndim != 2 or wp.shape[0] < 2 or wp.shape[1] not in (2, 3):
            raise AuvplanError(
                f"waypoints must be k >= 2 rows of (x, y) or (x, y, z); got shape {wp.shape}"
            )
        if not np.all(np.isfinite(wp)):
            raise AuvplanError("waypoints must be finite")
        seg = np.diff(wp[:, :2], axis=0)
        lengths = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(lengths <= 0.0):
            bad = int(np.argmax(lengths <= 0.0))
            raise AuvplanError(f"waypoints {bad} and {bad + 1} coincide in (x, y)")
        self.spec = spec if spec is not None else LosSpec()
        self.waypoints = wp
        self._xy = wp[:, :2].tolist()
        self._z = wp[:, 2].tolist() if wp.shape[1] == 3 else None
        self._alpha = np.arctan2(seg[:, 1], seg[:, 0]).tolist()
        self._len = lengths.tolist()
        self._start = np.concatenate(([0.0], np.cumsum(lengths))).tolist()
        self.path_length = float(self._start[-1])
        self.segment = 0
        self.y_int = 0.0
        self.finished = False

    @classmethod
    def goto(cls, start: ArrayLike, target: ArrayLike, spec: LosSpec | None = None) -> LosGuidance:
        """A one-segment path from where the vehicle is to the goto's point."""
        return cls(np.vstack([np.asarray(start, float), np.asarray(target, float)]), spec)

    def reset(self) -> None:
        self.segment = 0
        self.y_int = 0.0
        self.finished = False

    def _project(self, k: int, x: float, y: float) -> tuple[float, float]:
        xk, yk = self._xy[k]
        c = math.cos(self._alpha[k])
        s = math.sin(self._alpha[k])
        return (x - xk) * c + (y - yk) * s, -(x - xk) * s + (y - yk) * c

    def update(self, x: float, y: float, dt: float) -> PathStatus:
        """Guidance for the vehicle at (x, y); advances the segment and y_int by dt."""
        spec = self.spec
        last = len(self._len) - 1
        k = self.segment
        s, e = self._project(k, x, y)
        while k < last and s >= self._len[k] - spec.acceptance_radius_m:
            k += 1
            self.y_int = 0.0
            s, e = self._project(k, x, y)
        self.segment = k
        xf, yf = self._xy[-1]
        dist_end = math.hypot(xf - x, yf - y)
        if dist_end < spec.acceptance_radius_m:
            self.finished = True
        delta = spec.lookahead_m
        if k == last and s > self._len[k]:
            psi_d = math.atan2(yf - y, xf - x)  # past the end: straight at the point
        else:
            ee = e + spec.integral_gain * self.y_int
            psi_d = self._alpha[k] - math.atan(ee / delta)
            if abs(e) < delta:  # conditional integration: no wind-up on the approach
                self.y_int += dt * delta * e / (ee * ee + delta * delta)
        along = self._start[k] + s
        remaining = max(self.path_length - along, dist_end if k == last else 0.0)
        if self.finished:
            speed = 0.0
        else:
            speed = min(
                max(spec.approach_gain_per_s * remaining, spec.min_speed_ms), spec.cruise_speed_ms
            )
        depth = None
        if self._z is not None:
            f = min(max(s / self._len[k], 0.0), 1.0)
            depth = self._z[k] + f * (self._z[k + 1] - self._z[k])
        return PathStatus(psi_d, speed, depth, k, along, e, remaining, self.finished)
