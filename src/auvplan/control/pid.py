"""A scalar PID with output saturation and anti-windup (the loops of heading, depth, speed).

    u = clip(u_ff + k_p e + I + k_d e',  u_min, u_max),   I = k_i integral(e) dt

The derivative is of the error as the caller gives it (e' = -r for a heading held
constant: the measured rate, so a setpoint step gives no derivative kick). Anti-windup is
conditional integration (clamping, Astrom & Hagglund 2006, section 3.5): the integral grows
by k_i e dt only when the output is not saturated, or when the step drives it back
inside; and only while |e| < integral_band (integral separation: a large step is brought
in by P and D alone, so the integral holds just the steady disturbance); |I| <=
integral_limit always.
"""

from __future__ import annotations

import math

from auvplan.control.spec import PidGains

__all__ = ["Pid", "angle_error"]


def angle_error(target: float, actual: float) -> float:
    """target - actual wrapped to (-pi, pi]: the short way round."""
    d = target - actual
    return d - 2.0 * math.pi * math.ceil((d - math.pi) / (2.0 * math.pi))


class Pid:
    """One loop's state (the integral I, in the output's unit) and its gains."""

    __slots__ = ("band", "integral", "kd", "ki", "kp", "limit_i")

    def __init__(self, gains: PidGains) -> None:
        self.kp = gains.kp
        self.ki = gains.ki
        self.kd = gains.kd
        self.limit_i = gains.integral_limit
        self.band = gains.integral_band
        self.integral = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def update(
        self,
        error: float,
        error_rate: float,
        dt: float,
        u_min: float,
        u_max: float,
        feedforward: float = 0.0,
    ) -> float:
        """The saturated output for this control period; updates I (module docstring)."""
        unsat = feedforward + self.kp * error + self.integral + self.kd * error_rate
        u = min(max(unsat, u_min), u_max)
        step = self.ki * error * dt
        # integrate inside the band, unless saturated and the error pushes further out
        inside = abs(error) < self.band
        free = (u == unsat) or (unsat > u_max and step < 0.0) or (unsat < u_min and step > 0.0)
        if inside and free:
            self.integral = min(max(self.integral + step, -self.limit_i), self.limit_i)
        return u
