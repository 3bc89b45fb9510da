"""A pipeline in metres: where the vehicle is relative to the leg it should follow.

The pipeline's waypoints are map cells (world/objects.py); on the local frame (x east,
y north, z depth; world/frames.py) waypoint w lies at the cell centre w·s. The mission is
a path of legs: leg 0 is the approach, from the point the vehicle started at to the
entrance; leg j (j = 1 .. n) is the pipeline's j-th leg. The phase of the pipeline MDP
(adapter/pipeline.py: 0 the approach, j the tracking of leg j, n + 1 done) names the leg.

For a point p and the leg from a to b, of length L = |b - a|, with α the yaw of the
leg's horizontal direction (from east, counter-clockwise) and n = (-sin α, cos α) the
horizontal unit vector to its left (port):

    along-track   s = (p - a) · (b - a) / L         metres from a, along the leg (0 if L = 0)
    cross-track   e = (p - a)_h · n                 metres, > 0 left of the leg
    depth error   dz = p_z - b_z                     metres, > 0 deeper than the leg's end
    heading error wrap(α - ψ)                        the turn that faces along the leg
    to go         D_end = (L - clip(s, 0, L)) + the later legs' lengths
                  (the approach: |p - entrance| + the pipeline's length)

These are LOS guidance's quantities (control/los.py) on the mission's path. A leg with
no horizontal extent (a vertical one, or an approach from right above the entrance)
takes the direction of the next leg that has one (east if none), so α is always defined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.world.frames import MapFrame
from auvplan.world.objects import Pipeline

__all__ = ["LegGeometry", "PipelinePath"]


@dataclass(frozen=True)
class LegGeometry:
    """The point's place on the leg of a phase (module docstring); metres and radians.
    `offset_m` is hypot(e, dz): how far the point is from the leg across and in depth."""

    phase: int
    leg_yaw: float
    leg_length_m: float
    along_track_m: float
    cross_track_m: float
    depth_error_m: float
    to_go_m: float

    @property
    def offset_m(self) -> float:
        return math.hypot(self.cross_track_m, self.depth_error_m)

    @property
    def progress(self) -> float:
        """The fraction of the leg done, clip(s / L, 0, 1) (1 for a leg of no length)."""
        if self.leg_length_m <= 0.0:
            return 1.0
        return min(1.0, max(0.0, self.along_track_m / self.leg_length_m))


class PipelinePath:
    """The mission's legs in metres: the approach from `start_m` to the pipeline's
    entrance, then the pipeline's legs (module docstring)."""

    def __init__(self, pipeline: Pipeline, frame: MapFrame, start_m: ArrayLike) -> None:
        self.pipeline = pipeline
        self.frame = frame
        points = [np.asarray(start_m, dtype=np.float64)]
        points += [frame.cell_centre(w) for w in pipeline.waypoints]
        self.points: list[NDArray[np.float64]] = points
        self.n_legs = len(points) - 2  # the pipeline's legs (leg 0 is the approach)
        lengths = [float(np.linalg.norm(b - a)) for a, b in pairwise(points)]
        self.lengths = lengths
        self.pipeline_length_m = float(sum(lengths[1:]))
        yaws: list[float | None] = []
        for a, b in pairwise(points):
            h = b[:2] - a[:2]
            yaws.append(None if math.hypot(h[0], h[1]) < 1e-9 else math.atan2(h[1], h[0]))
        resolved: list[float] = []
        for j in range(len(yaws)):
            yaw = next((y for y in yaws[j:] if y is not None), None)
            if yaw is None:
                yaw = next((y for y in reversed(yaws[:j]) if y is not None), 0.0)
            resolved.append(yaw)
        self.yaws = resolved

    def geometry(self, phase: int, point_m: ArrayLike) -> LegGeometry:
        """The point's geometry on the leg of `phase`; after the last leg (done) the end
        of the last leg with nothing to go."""
        p = np.asarray(point_m, dtype=np.float64)
        done = phase > self.n_legs
        j = min(phase, self.n_legs)
        a, b = self.points[j], self.points[j + 1]
        yaw = self.yaws[j]
        c, sn = math.cos(yaw), math.sin(yaw)
        rel = p - a
        length = self.lengths[j]
        along = float(rel @ (b - a)) / length if length > 0.0 else 0.0
        cross = float(-rel[0] * sn + rel[1] * c)
        if done:
            to_go = 0.0
        elif j == 0:
            to_go = float(np.linalg.norm(p - b)) + self.pipeline_length_m
        else:
            to_go = length - min(max(along, 0.0), length) + float(sum(self.lengths[j + 1 :]))
        return LegGeometry(
            phase=phase,
            leg_yaw=yaw,
            leg_length_m=length,
            along_track_m=along,
            cross_track_m=cross,
            depth_error_m=float(p[2] - b[2]),
            to_go_m=to_go,
        )
