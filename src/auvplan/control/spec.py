"""Gains and settings of the guidance and control loops: ``ControllersSpec`` (strict pydantic).

The defaults are tuned for the default ``DynamicsSpec`` (docs/dynamics.md, "Controllers"):
each PID is placed on the linearised axis m x'' + (d + k_d) x' + k_p x = 0 with the
natural frequency and damping ratio given there, then checked on the nonlinear model by
the step responses of tests/test_controllers.py and docs/figures/step_*.png.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

__all__ = ["ControllersSpec", "LosSpec", "PidGains", "StationSpec"]

_Gain = Annotated[float, Field(ge=0.0, le=1e6)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class PidGains(_Strict):
    """u = u_ff + k_p e + k_i integral(e) + k_d e'; |k_i integral(e)| <= integral_limit
    (in the output's unit: N or N m); the integral acts only while |e| < integral_band
    (in the error's unit: rad, m or m/s)."""

    kp: _Gain
    ki: _Gain = 0.0
    kd: _Gain = 0.0
    integral_limit: _Gain = 1e6
    integral_band: Annotated[float, Field(gt=0.0, le=1e6)] = 1e6


class LosSpec(_Strict):
    """Line-of-sight path following (Fossen 2011, ch. 10.3; the integral form of
    Borhaug, Pavlov and Pettersen 2008)."""

    lookahead_m: Annotated[float, Field(gt=0.0, le=1e4)] = 3.0
    integral_gain: Annotated[float, Field(ge=0.0, le=10.0)] = 0.4
    acceptance_radius_m: Annotated[float, Field(gt=0.0, le=1e4)] = 1.0
    cruise_speed_ms: Annotated[float, Field(gt=0.0, le=10.0)] = 0.6
    approach_gain_per_s: Annotated[float, Field(gt=0.0, le=100.0)] = 0.25
    min_speed_ms: Annotated[float, Field(ge=0.0, le=10.0)] = 0.1


class StationSpec(_Strict):
    """Station keeping: PD (plus a bounded integral) on the position error in the body
    frame, per horizontal axis, in N/m, N/(m s) and N s/m."""

    kp: _Gain = 120.0
    ki: _Gain = 6.0
    kd: _Gain = 300.0
    integral_limit_n: _Gain = 150.0


class ControllersSpec(_Strict):
    """All the loops: heading (N m per rad), depth (N per m), speed (N per m/s) and their
    guidance. control_period_s must be a whole number of the dynamics' dt."""

    control_period_s: Annotated[float, Field(gt=0.0, le=1.0)] = 0.1
    heading: PidGains = PidGains(
        kp=130.0, ki=10.0, kd=130.0, integral_limit=30.0, integral_band=0.1
    )
    depth: PidGains = PidGains(kp=300.0, ki=3.0, kd=450.0, integral_limit=100.0, integral_band=0.2)
    speed: PidGains = PidGains(kp=300.0, ki=20.0, integral_limit=400.0, integral_band=0.25)
    sway_damping_n_per_ms: _Gain = 150.0
    speed_feedforward: bool = True
    los: LosSpec = LosSpec()
    station: StationSpec = StationSpec()
