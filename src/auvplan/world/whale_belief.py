"""The vehicle's belief over where the whale is: a particle filter (Thrun et al.,
Probabilistic Robotics, ch. 4), part of the world model.

State of a particle: position p (cells, continuous) and velocity v (cells per step).

Motion model (piecewise-straight swimming with turns; the shape of the whale's path is not
known to the vehicle). Each step, independently per particle:

    with probability turn_prob:  v <- s * u(theta + dtheta),  theta the particle's
                                 horizontal course, dtheta ~ U(-turn_deg, turn_deg),
                                 s its speed                               (a turn)
    otherwise:                   v <- v + N(0, velocity_noise^2 I)            (a wobble)
    |v| is clipped to max_speed, then p <- p + v; a particle that would leave the world
    (the grid, known to the vehicle) is put back on its edge and turns along it at the same
    speed, to the side its course leaned along the edge, or to either side at random when
    it met the edge head on (a whale turns at the edge of its world and swims on the way it
    was going: one that meets the edge at a slant does not turn back).

A turn bends the course by at most turn_deg (90 by default: a whale swims on, it does not
double back), so a turned particle stays ahead of a vehicle that follows the whale from
behind, where the camera's view still covers it.

First sighting. The particles start around the detected cell c (uniform within it), with
any horizontal course and a speed ~ U(0, max_speed), and are weighed by the looks that saw
nothing in the `memory` steps before: a particle with velocity v was at p - k v k steps
earlier, so its weight is prod_k (1 - miss_trust * P_d [round(p - k v) in view of look k]).
A whale that has just come into view cannot have been swimming through it unseen, so at
high P_d its course points into the view. Then the particles are resampled if needed.

Observation model: the camera's (auvplan.world.perception.Camera). A whale in the camera's
view (range and field of view from the vehicle's cell and heading) is detected with
probability P_d = detection_prob; a detection reports the whale's cell c. The likelihood of
a particle at p (cell round(p)):

    detection at c:   L = P_d * [round(p) in view] * exp(-|p - c|^2 / (2 sigma^2))
    no detection:     L = 1 - P_d * [round(p) in view]

so a look that saw nothing lowers the weight of the particles in view: the whale is
probably not where the camera looked. Weights are multiplied by L and normalised; when the
effective sample size 1 / sum(w^2) falls below N / 2 the particles are resampled
(systematic resampling) and jittered by N(0, jitter^2) in position and
N(0, jitter_velocity^2) in velocity. If every
weight vanishes (the whale is nowhere the particles said), the filter restarts around a
detection, or keeps its particles with uniform weights after a non-detection.

Spread: the weighted RMS distance of the particles from their mean, in cells. Seeded and
deterministic: the filter draws from its own numpy Generator.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from auvplan.world.grid import Cell
from auvplan.world.perception import Camera


@dataclass(frozen=True)
class WhaleMotionModel:
    """Parameters of the motion model of the module docstring (cells, steps, degrees);
    `memory`: the looks before the first sighting that weigh its particles."""

    turn_prob: float = 0.03
    velocity_noise: float = 0.03
    max_speed: float = 1.0
    miss_trust: float = 1.0
    turn_deg: float = 90.0
    memory: int = 12
    corner_share: float = 0.0


class WhaleBelief:
    """A particle filter over the whale's position and velocity (see module docstring)."""

    def __init__(
        self,
        n_particles: int,
        seed: int,
        motion: WhaleMotionModel | None = None,
        bounds: tuple[float, float, float] | None = None,
        sigma: float = 0.4,
        jitter: float = 0.15,
        jitter_velocity: float = 0.01,
    ) -> None:
        self.n = int(n_particles)
        self.rng = np.random.default_rng(seed)
        self.motion = motion or WhaleMotionModel()
        self.hi = None if bounds is None else np.asarray(bounds, dtype=float) - 1.0
        self.sigma, self.jitter, self.jitter_velocity = sigma, jitter, jitter_velocity
        self.pos = np.zeros((self.n, 3))
        self.vel = np.zeros((self.n, 3))
        self.w = np.full(self.n, 1.0 / self.n)
        self.started = False
        self.looks: deque[tuple[Camera, Cell, int]] = deque(maxlen=max(0, self.motion.memory))

    # ------------------------------------------------------------------ filter steps
    def start(self, cell: Cell) -> None:
        """Particles around a first sighting, with any horizontal course and speed, weighed
        by the looks that saw nothing in the steps before it (module docstring)."""
        self.pos = np.asarray(cell, dtype=float) + self.rng.uniform(-0.5, 0.5, (self.n, 3))
        self.vel = self._courses(self.n)
        self.w = np.full(self.n, 1.0 / self.n)
        self.started = True
        like = np.ones(self.n)
        for k, (camera, look_cell, heading) in enumerate(reversed(self.looks), start=1):
            past = self.cells_at(-k)
            like *= 1.0 - self.motion.miss_trust * camera.detection_prob * camera.in_view_many(
                look_cell, heading, past
            )
        self.looks.clear()
        total = float(like.sum())
        if total > 1e-300:
            self.w = like / total
            if 1.0 / float((self.w**2).sum()) < self.n / 2:
                self._resample()

    def _courses(self, k: int) -> NDArray[np.float64]:
        angle = self.rng.uniform(0.0, 2 * np.pi, k)
        speed = self.rng.uniform(0.0, self.motion.max_speed, k)
        return np.stack([speed * np.cos(angle), speed * np.sin(angle), np.zeros(k)], axis=1)

    def predict(self) -> None:
        """One step of the motion model for every particle."""
        if not self.started:
            return
        self.pos, self.vel = self._motion_step(self.pos, self.vel, self.rng)

    def forecast(
        self, steps: int, rng: np.random.Generator, index: NDArray[np.int64] | None = None
    ) -> NDArray[np.float64]:
        """The particles' positions over the next `steps` steps (n, steps, 3), each moved
        by the motion model (its turns and wall-turns drawn from `rng`): a sample of where
        the whale may swim; with `index`, of those particles only (k, steps, 3), a
        particle listed twice forecast twice. The filter's own particles and generator are
        left as they are."""
        pos, vel = (self.pos, self.vel) if index is None else (self.pos[index], self.vel[index])
        out = np.empty((len(pos), max(0, int(steps)), 3))
        for t in range(out.shape[1]):
            pos, vel = self._motion_step(pos, vel, rng)
            out[:, t] = pos
        return out

    def _motion_step(
        self, pos: NDArray[np.float64], vel: NDArray[np.float64], rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """One step of the motion model of the module docstring: (position, velocity) of
        every particle after it, new arrays."""
        m = self.motion
        n = len(pos)
        turn = rng.random(n) < m.turn_prob
        speed = np.linalg.norm(vel, axis=1)
        vel = vel + rng.normal(0.0, m.velocity_noise, (n, 3))
        course = np.arctan2(vel[turn, 1], vel[turn, 0])
        half = np.radians(m.turn_deg)
        k = int(turn.sum())
        bend = rng.uniform(-half, half, k)
        if m.corner_share > 0.0:
            corner = rng.random(k) < m.corner_share
            bend = np.where(corner, np.where(bend < 0, -0.5, 0.5) * np.pi, bend)
        angle = course + bend
        vel[turn] = np.stack(
            [speed[turn] * np.cos(angle), speed[turn] * np.sin(angle), np.zeros(len(angle))], 1
        )
        speed = np.linalg.norm(vel, axis=1)
        too_fast = speed > m.max_speed
        vel[too_fast] *= (m.max_speed / speed[too_fast])[:, None]
        return self._reflect(pos + vel, vel, rng)

    def _reflect(
        self, pos: NDArray[np.float64], vel: NDArray[np.float64], rng: np.random.Generator
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Keep particles in the world: one that crosses a wall is put back on it and turns
        along it, keeping its speed, to the side of its velocity's component along the wall
        (sign(v_y) at an x-wall, sign(v_x) at a y-wall; either side at random when that
        component is 0)."""
        if self.hi is None:
            return pos, vel
        out = (pos < 0.0) | (pos > self.hi)
        hit = out[:, :2].any(axis=1)
        pos = np.clip(pos, 0.0, self.hi)
        vel[out[:, 2], 2] = 0.0
        if hit.any():
            speed = np.linalg.norm(vel[hit, :2], axis=1)
            along_y = out[hit, 0]  # an x-wall: swim along y; a y-wall: along x
            lean = np.sign(np.where(along_y, vel[hit, 1], vel[hit, 0]))
            either = np.where(rng.random(int(hit.sum())) < 0.5, -1.0, 1.0)
            side = np.where(lean != 0.0, lean, either)
            vel[hit, 0] = np.where(along_y, 0.0, side * speed)
            vel[hit, 1] = np.where(along_y, side * speed, 0.0)
        return pos, vel

    def update(self, camera: Camera, cell: Cell, heading: int, detected: Cell | None) -> None:
        """Weigh the particles by the camera's likelihood of this step's observation."""
        if detected is not None and not self.started:
            self.start(detected)
            return
        if not self.started:
            if self.looks.maxlen:
                self.looks.append((camera, cell, heading))
            return
        view = camera.in_view_many(cell, heading, self.cells_at(0))
        pd = camera.detection_prob
        if detected is None:
            like = 1.0 - self.motion.miss_trust * pd * view
        else:
            d2 = ((self.pos - np.asarray(detected, dtype=float)) ** 2).sum(axis=1)
            like = pd * view * np.exp(-d2 / (2 * self.sigma**2))
        w = self.w * like
        total = float(w.sum())
        if total <= 1e-300 or not np.isfinite(total):
            if detected is not None:
                self.start(detected)
            else:
                self.w = np.full(self.n, 1.0 / self.n)
            return
        self.w = w / total
        if 1.0 / float((self.w**2).sum()) < self.n / 2:
            self._resample()

    def _resample(self) -> None:
        """Systematic resampling, then a small jitter against sample impoverishment."""
        positions = (self.rng.random() + np.arange(self.n)) / self.n
        idx = np.minimum(np.searchsorted(np.cumsum(self.w), positions), self.n - 1)
        self.pos = self.pos[idx] + self.rng.normal(0.0, self.jitter, (self.n, 3))
        self.vel = self.vel[idx] + self.rng.normal(0.0, self.jitter_velocity, (self.n, 3))
        self.w = np.full(self.n, 1.0 / self.n)

    # ------------------------------------------------------------------ summaries
    @property
    def mean(self) -> NDArray[np.float64]:
        return np.asarray(self.w @ self.pos, dtype=np.float64)

    @property
    def mean_velocity(self) -> NDArray[np.float64]:
        return np.asarray(self.w @ self.vel, dtype=np.float64)

    @property
    def spread(self) -> float:
        """The weighted RMS distance of the particles from their mean (cells)."""
        d2 = ((self.pos - self.mean) ** 2).sum(axis=1)
        return float(np.sqrt(self.w @ d2))

    def cells_at(self, t: int) -> NDArray[np.int64]:
        """Each particle's cell t steps on, moved straight along its velocity (t < 0: t
        steps before): round(p_i + t v_i), shape (n, 3)."""
        return np.rint(self.pos + t * self.vel).astype(np.int64)

    def share_near(self, cells: NDArray[np.int64], radius: int) -> NDArray[np.float64]:
        """For each cell (k, 3), the belief's chance that the whale, a step on (each
        particle moved along its velocity), is within Chebyshev distance `radius` of it:
        sum_i w_i [|cell - round(p_i + v_i)|_inf <= radius]."""
        whale = self.cells_at(1)
        cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
        near = np.abs(cells[:, None, :] - whale[None, :, :]).max(axis=-1) <= radius
        return np.asarray(near @ self.w, dtype=np.float64)

    def cell(self) -> Cell:
        """The mean position's cell: where the whale most probably is."""
        c = np.rint(self.mean).astype(int)
        return (int(c[0]), int(c[1]), int(c[2]))

    def sample(self, k: int) -> NDArray[np.float64]:
        """k particle positions drawn by weight (for figures), from the filter's generator
        copy so that drawing them never changes the filter's own stream."""
        rng = np.random.default_rng(self.rng.bit_generator.state["state"]["state"] % 2**63)
        idx = rng.choice(self.n, size=min(k, self.n), replace=False, p=self.w)
        return self.pos[idx]
