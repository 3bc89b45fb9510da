"""The whale's course and speed as the mission adapter plans with them: a filtered estimate
of the sightings' velocity, changed only beyond a hysteresis.

The raw velocity v_k (cells per step, from WorldModel.whale's kept sightings) jumps as the
whale crosses cells: a whale at 0.7 cells a step reads 0.5 one sighting and 1.0 the next.
Planning on v_k would re-solve the follow policy at every jump. The filter smooths each new
sighting's velocity and its speed exponentially, apart (at a turn the sightings' chord is
short, and a smoothed vector shorter still, though the whale swims as fast as before):

    v̂_k = v̂_{k-1} + ALPHA (v_k - v̂_{k-1}),
    ŝ_k = |v_k|                             if |v_k| < ŝ_{k-1}  (a drop: at once),
          ŝ_{k-1} + ALPHA (|v_k| - ŝ_{k-1})  otherwise           (a rise: smoothed),

from v̂_0 = v_0 and ŝ_0 = |v_0|. A drop is taken at once because a whale that turns or
slows must not be overrun: planning on a slower whale holds the vehicle back and keeps the
whale in view, planning on a faster one drives the vehicle past it. A drop that ends in a
turn was the turn's short chord, not a slower whale: when the direction changes, ŝ goes
back to its value before the drop, ŝ = max(ŝ, ŝ_before_drop), and the planned speed is
revised with the turn.

The planned course (d, s) (an axis direction and a speed in cells per step) changes only
when the estimate has moved beyond the hysteresis:

- direction: d becomes the dominant axis d' of v̂ when |v̂ · d'| > |v̂ · d| (ties keep d),
  or d' = 0 when ŝ < STILL_SPEED (a whale that has stopped);
- speed: s becomes round(ŝ / SPEED_STEP) * SPEED_STEP (capped at 1 cell per step) when
  |ŝ - s| > SPEED_MARGIN.

The first sighting's estimate is planned on at once. The filter reads only sightings (the
world model), never the truth; it is updated once per new sighting, not per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvplan.world.grid import Cell

ALPHA = 0.5
SPEED_MARGIN = 0.2
SPEED_STEP = 0.25
STILL_SPEED = 0.1


@dataclass(frozen=True)
class Course:
    """A planned course: an axis direction (or (0, 0, 0)) and a speed in cells per step."""

    direction: Cell
    speed: float

    def describe(self) -> str:
        return f"{list(self.direction)} at {self.speed:g} cells/step"


def _axis(v: np.ndarray) -> Cell:
    axis = int(np.argmax(np.abs(v)))
    d = [0, 0, 0]
    d[axis] = 1 if v[axis] > 0 else -1
    return (d[0], d[1], d[2])


def _level(speed: float) -> float:
    return float(min(1.0, round(speed / SPEED_STEP) * SPEED_STEP))


class CourseFilter:
    """The filtered estimate and the planned course of the module docstring."""

    def __init__(self) -> None:
        self.estimate: np.ndarray | None = None
        self.speed = 0.0
        self._before_drop = 0.0
        self.course: Course | None = None
        self._sighting: int | None = None

    def update(self, velocity: tuple[float, float, float], sighting_step: int) -> Course | None:
        """Fold in the velocity estimate of the sighting at `sighting_step`; the new planned
        course when it changed beyond the hysteresis (the first one included), else None.
        A repeated `sighting_step` changes nothing."""
        if sighting_step == self._sighting:
            return None
        self._sighting = sighting_step
        v = np.asarray(velocity, dtype=np.float64)
        if self.estimate is None:
            self.estimate, self.speed = v, float(np.linalg.norm(v))
        else:
            self.estimate = self.estimate + ALPHA * (v - self.estimate)
            raw = float(np.linalg.norm(v))
            if raw < self.speed:
                self._before_drop, self.speed = self.speed, raw
            else:
                self.speed += ALPHA * (raw - self.speed)
        new = self._revised(self.estimate, self.speed)
        if new == self.course:
            return None
        self.course = new
        return new

    def _revised(self, v: np.ndarray, speed: float) -> Course:
        if self.course is None:
            return Course(_axis(v) if speed >= STILL_SPEED else (0, 0, 0), _level(speed))
        d, s = self.course.direction, self.course.speed
        if speed < STILL_SPEED:
            d = (0, 0, 0)
        else:
            cand = _axis(v)
            if abs(float(v @ np.asarray(cand))) > abs(float(v @ np.asarray(d))):
                d = cand
        if d != self.course.direction:  # a turn: the drop before it was its chord
            self.speed = speed = max(speed, self._before_drop)
        if abs(speed - s) > SPEED_MARGIN or (d != self.course.direction and speed >= s):
            s = _level(speed)
        return Course(d, s)
