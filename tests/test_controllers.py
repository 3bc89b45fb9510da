"""Guidance and control (auvplan.control) on the continuous vehicle model: step responses
within documented bounds (docs/dynamics.md, "Controllers"), LOS onto a line with and
without a cross current, polyline tracking with its progress, goto, hover in a current,
surfacing at the reduced ascent speed, the PID's equation and anti-windup."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from auvplan.control.autopilot import Autopilot
from auvplan.control.loop import Trace, run_closed_loop
from auvplan.control.los import LosGuidance, PathStatus
from auvplan.control.pid import Pid, angle_error
from auvplan.control.spec import ControllersSpec, LosSpec, PidGains
from auvplan.dynamics import DynamicsSpec, Nav, VehicleModel, max_speed
from auvplan.errors import AuvplanError


def step_metrics(t: np.ndarray, y: np.ndarray, target: float, start: float) -> tuple[float, float]:
    """(overshoot as a fraction of the step, 5 % settling time [s])."""
    step = target - start
    overshoot = max(0.0, float(np.max((y - target) * np.sign(step)))) / abs(step)
    outside = np.nonzero(np.abs(y - target) > 0.05 * abs(step))[0]
    settle = float(t[min(outside[-1] + 1, len(t) - 1)]) if len(outside) else 0.0
    return overshoot, settle


def closed(
    law,
    seconds: float,
    pose=(0.0, 0.0, 10.0, 0.0),
    current=(0.0, 0.0, 0.0),
    model: VehicleModel | None = None,
) -> Trace:
    m = model if model is not None else VehicleModel(pose=pose)
    trace = run_closed_loop(m, law, seconds, 0.1, current)
    assert trace is not None
    return trace


# ------------------------------------------------------------------------------ PID
def test_pid_is_its_equation_when_unsaturated() -> None:
    pid = Pid(PidGains(kp=2.0, ki=0.5, kd=3.0))
    out = [pid.update(e, de, 0.1, -100.0, 100.0, 1.0) for e, de in ((1.0, 0.2), (0.5, -0.1))]
    assert out[0] == pytest.approx(1.0 + 2.0 * 1.0 + 0.0 + 3.0 * 0.2)
    assert out[1] == pytest.approx(1.0 + 2.0 * 0.5 + 0.5 * 0.1 * 1.0 + 3.0 * -0.1)


def test_pid_does_not_wind_up_while_saturated() -> None:
    pid = Pid(PidGains(kp=1.0, ki=1.0, integral_limit=1e6))
    for _ in range(1000):
        assert pid.update(10.0, 0.0, 0.1, -5.0, 5.0) == 5.0
    assert pid.integral == 0.0  # never integrated into saturation
    pid.update(-1.0, 0.0, 0.1, -5.0, 5.0)  # an error back inside integrates at once
    assert pid.integral == pytest.approx(-0.1)
    bounded = Pid(PidGains(kp=0.0, ki=1.0, integral_limit=0.3))
    for _ in range(100):
        bounded.update(1.0, 0.0, 0.1, -5.0, 5.0)
    assert bounded.integral == pytest.approx(0.3)


def test_angle_error_takes_the_short_way_round() -> None:
    assert angle_error(math.radians(-170), math.radians(170)) == pytest.approx(math.radians(20))
    assert angle_error(math.radians(170), math.radians(-170)) == pytest.approx(math.radians(-20))
    assert angle_error(math.pi, 0.0) == pytest.approx(math.pi)


# ----------------------------------------------------------------------- step responses
@pytest.mark.parametrize("degrees", [30.0, 90.0, 178.0])
def test_heading_step_settles_within_6_s_overshoot_under_5_percent(degrees: float) -> None:
    ap = Autopilot()
    target = math.radians(degrees)
    tr = closed(lambda n: ap.heading_depth_speed(n, target, 10.0, 0.0), 30.0)
    overshoot, settle = step_metrics(tr.t, np.unwrap(tr.nav[:, 3]), target, 0.0)
    assert overshoot < 0.05 and settle < 6.0
    assert abs(angle_error(target, tr.nav[-1, 3])) < 2e-3


def test_heading_step_across_the_wrap_goes_the_short_way() -> None:
    ap = Autopilot()
    start, target = math.radians(170.0), math.radians(-170.0)
    tr = closed(
        lambda n: ap.heading_depth_speed(n, target, 10.0, 0.0), 20.0, pose=(0.0, 0.0, 10.0, start)
    )
    psi = np.unwrap(tr.nav[:, 3])
    assert psi[-1] == pytest.approx(start + math.radians(20.0), abs=2e-3)
    # counter-clockwise, never the long way: psi stays within [start, start + 20 deg + 5 %]
    assert np.min(psi) >= start - 1e-9
    assert np.max(psi) <= start + math.radians(21.0)


@pytest.mark.parametrize(("step_m", "settle_s"), [(1.0, 8.0), (5.0, 12.0), (20.0, 34.0)])
def test_depth_step_settles_overshoot_under_3_percent(step_m: float, settle_s: float) -> None:
    """The 20 m step is speed-limited: 20 m at the 0.67 m/s heave limit, then ~4 s."""
    ap = Autopilot()
    tr = closed(lambda n: ap.heading_depth_speed(n, 0.0, 10.0 + step_m, 0.0), 60.0)
    overshoot, settle = step_metrics(tr.t, tr.nav[:, 2], 10.0 + step_m, 10.0)
    assert overshoot < 0.03 and settle < settle_s
    assert tr.nav[-1, 2] == pytest.approx(10.0 + step_m, abs=0.01)


@pytest.mark.parametrize("speed", [0.2, 0.6, 0.9])
def test_speed_step_settles_within_2_s_overshoot_under_5_percent(speed: float) -> None:
    ap = Autopilot()
    tr = closed(lambda n: ap.heading_depth_speed(n, 0.0, 10.0, speed), 20.0)
    overshoot, settle = step_metrics(tr.t, tr.nav[:, 4], speed, 0.0)
    assert overshoot < 0.05 and settle < 2.0
    assert tr.nav[-1, 4] == pytest.approx(speed, rel=0.02)


def test_depth_holds_against_unmodelled_buoyancy_by_the_integral() -> None:
    """The truth is 20 N light; the autopilot believes neutral: the integral takes it up."""
    ap = Autopilot()
    m = VehicleModel(DynamicsSpec(net_buoyancy_n=20.0), pose=(0.0, 0.0, 10.0, 0.0))
    tr = closed(lambda n: ap.heading_depth_speed(n, 0.0, 10.0, 0.0), 400.0, model=m)
    assert tr.nav[-1, 2] == pytest.approx(10.0, abs=0.01)
    assert ap.depth_pid.integral == pytest.approx(20.0, abs=0.5)


# ---------------------------------------------------------------------------------- LOS
def _follow(ap: Autopilot, g: LosGuidance, log: list[PathStatus]):
    def law(n: Nav) -> np.ndarray:
        thrust, status = ap.follow(n, g)
        log.append(status)
        return thrust

    return law


def test_los_converges_onto_a_straight_line_and_the_cross_track_error_decays() -> None:
    ap = Autopilot()
    g = LosGuidance([(0.0, 0.0, 10.0), (500.0, 0.0, 10.0)])
    log: list[PathStatus] = []
    closed(_follow(ap, g, log), 150.0, pose=(0.0, 10.0, 10.0, 0.0))
    e = np.array([s.cross_track_m for s in log])
    assert e[0] == pytest.approx(10.0)  # left of the path is positive
    windows = [np.max(np.abs(e[i : i + 200])) for i in range(0, 1400, 200)]
    assert windows[-1] < 0.01
    assert all(b < a for a, b in itertools.pairwise(windows[2:]))  # decaying
    assert np.max(np.abs(e[600:])) < 0.05
    along = np.array([s.along_track_m for s in log])
    assert np.all(np.diff(along) > 0.0)  # progress never stalls


def test_integral_los_cancels_a_cross_current_that_plain_los_leaves_as_an_offset() -> None:
    current = (0.0, 0.2, 0.0)  # 0.2 m/s to the north, across an eastward path

    def final_error(sigma: float) -> float:
        spec = ControllersSpec(los=LosSpec(integral_gain=sigma))
        ap = Autopilot(controllers=spec)
        g = LosGuidance([(0.0, 0.0), (500.0, 0.0)], spec.los)
        log: list[PathStatus] = []
        closed(_follow(ap, g, log), 200.0, pose=(0.0, 0.0, 10.0, 0.0), current=current)
        return log[-1].cross_track_m

    assert final_error(0.0) > 0.2  # pushed to the left of the path and held there
    assert abs(final_error(0.4)) < 0.02


def test_polyline_tracking_switches_segments_and_finishes_at_the_end() -> None:
    ap = Autopilot()
    wp = [(0.0, 0.0, 10.0), (40.0, 0.0, 10.0), (40.0, 30.0, 14.0), (0.0, 30.0, 14.0)]
    g = LosGuidance(wp)
    assert g.path_length == pytest.approx(110.0)
    log: list[PathStatus] = []
    tr = closed(_follow(ap, g, log), 300.0, pose=(0.0, 0.0, 10.0, 0.0))
    assert [s.segment for s in log][-1] == 2
    assert sorted(set(s.segment for s in log)) == [0, 1, 2]
    first = next(k for k, s in enumerate(log) if s.finished)
    assert log[-1].finished and log[first - 1].segment == 2
    assert math.hypot(tr.nav[first, 0], tr.nav[first, 1] - 30.0) < 1.0
    assert tr.nav[-1, 2] == pytest.approx(14.0, abs=0.05)  # depth from the waypoints
    seg1 = [s for s in log if s.segment == 1]
    assert max(abs(s.cross_track_m) for s in seg1[len(seg1) // 2 :]) < 0.3


def test_goto_slows_into_its_point_then_hover_holds_it() -> None:
    ap = Autopilot()
    g = LosGuidance.goto((0.0, 0.0), (30.0, 20.0))
    log: list[PathStatus] = []
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    tr = closed(_follow(ap, g, log), 90.0, model=m)
    first = next(k for k, s in enumerate(log) if s.finished)
    assert math.hypot(tr.nav[first, 0] - 30.0, tr.nav[first, 1] - 20.0) < 1.0
    assert log[-1].finished and log[-1].speed_ms == 0.0
    assert max(s.speed_ms for s in log) == pytest.approx(0.6)
    assert abs(tr.nav[first, 4]) < 0.3  # slowed down into the point
    ap.reset()
    psi = m.nav().psi
    tr = closed(lambda n: ap.hover(n, 30.0, 20.0, 10.0, psi), 60.0, model=m)
    assert math.hypot(tr.nav[-1, 0] - 30.0, tr.nav[-1, 1] - 20.0) < 0.05


def test_guidance_rejects_bad_waypoints() -> None:
    with pytest.raises(AuvplanError, match="coincide"):
        LosGuidance([(0.0, 0.0), (0.0, 0.0)])
    with pytest.raises(AuvplanError, match="rows"):
        LosGuidance([(0.0, 0.0)])


# ------------------------------------------------------------------------- hover, surface
def test_hover_holds_a_point_in_a_current() -> None:
    ap = Autopilot()
    current = (-0.2, 0.1, 0.0)
    tr = closed(lambda n: ap.hover(n, 5.0, -3.0, 12.0, 0.5), 150.0, current=current)
    late = tr.nav[-300:]
    assert np.max(np.hypot(late[:, 0] - 5.0, late[:, 1] + 3.0)) < 0.1
    assert np.max(np.abs(late[:, 2] - 12.0)) < 0.01
    assert np.max(np.abs(late[:, 3] - 0.5)) < 0.01


def test_surface_climbs_at_the_full_up_speed_and_reaches_the_surface() -> None:
    for emergency in (False, True):
        ap = Autopilot()
        tr = closed(
            lambda n, e=emergency, ap=ap: ap.surface(n, emergency=e),
            60.0,
            pose=(0.0, 0.0, 25.0, 1.0),
        )
        mid = tr.nav[(tr.nav[:, 2] > 5.0) & (tr.nav[:, 2] < 15.0)]
        assert mid[:, 6] == pytest.approx(-max_speed(DynamicsSpec()).heave_up_ms, abs=1e-3)
        assert tr.nav[-1, 2] < 0.0  # at the waterline, pressed up by full thrust


def test_failed_thrusters_slow_the_climb_and_the_cruise_as_computed() -> None:
    health = [0.5, 1.0, 0.0, 1.0, 1.0]  # half a longitudinal thruster, one vertical gone
    m = VehicleModel(pose=(0.0, 0.0, 30.0, 0.0))
    m.set_health(health)
    ap = Autopilot(health=health)
    expected = max_speed(DynamicsSpec(), health)
    tr = closed(lambda n: ap.heading_depth_speed(n, 0.0, 30.0, 2.0), 60.0, model=m)
    assert tr.nav[-1, 4] == pytest.approx(expected.surge_ms, abs=1e-3)
    tr = closed(lambda n: ap.surface(n, emergency=True), 30.0, model=m)
    assert np.min(tr.nav[:, 6]) == pytest.approx(-expected.heave_up_ms, abs=1e-3)


def test_control_period_must_be_whole_dynamics_steps() -> None:
    with pytest.raises(AuvplanError, match="control_period_s"):
        Autopilot(controllers=ControllersSpec(control_period_s=0.07))


def test_closed_loop_is_deterministic() -> None:
    def run() -> np.ndarray:
        ap = Autopilot()
        g = LosGuidance([(0.0, 0.0), (50.0, 10.0), (60.0, 40.0)])
        log: list[PathStatus] = []
        tr = closed(_follow(ap, g, log), 60.0, current=(0.1, -0.05, 0.0))
        return np.hstack([tr.nav, tr.command[np.r_[0 : len(tr.command), -1]]])

    assert np.array_equal(run(), run())


def test_los_heading_west_across_the_wrap() -> None:
    """A path due west (alpha = pi) from just above it: psi_d lives around +-pi and the
    heading loop must not spin the long way round."""
    ap = Autopilot()
    g = LosGuidance([(0.0, 0.0), (-300.0, 0.0)])
    log: list[PathStatus] = []
    tr = closed(_follow(ap, g, log), 120.0, pose=(0.0, -3.0, 10.0, -math.pi + 0.05))
    assert abs(log[-1].cross_track_m) < 0.02
    psi = np.unwrap(tr.nav[:, 3])
    assert np.ptp(psi) < 1.2  # a 45 deg cut onto the path and back, never a full turn
    assert math.cos(tr.nav[-1, 3]) < -0.999  # pointing west


@settings(max_examples=100, deadline=None)
@given(
    pts=st.lists(st.floats(-1e3, 1e3), min_size=6, max_size=6),
)
def test_los_along_and_cross_track_decompose_the_offset(pts: list[float]) -> None:
    """s^2 + e^2 = |p - p_k|^2 on the first segment, and psi_d = alpha - atan(e / Delta)."""
    x0, y0, x1, y1, x, y = pts
    assume(math.hypot(x1 - x0, y1 - y0) > 1.0)
    g = LosGuidance([(x0, y0), (x1, y1)], LosSpec(integral_gain=0.0, acceptance_radius_m=1e-3))
    st_ = g.update(x, y, 0.1)
    s, e = st_.along_track_m, st_.cross_track_m
    assert s * s + e * e == pytest.approx((x - x0) ** 2 + (y - y0) ** 2, rel=1e-9, abs=1e-6)
    alpha = math.atan2(y1 - y0, x1 - x0)
    if s <= g.path_length:
        expected = alpha - math.atan(e / g.spec.lookahead_m)
        assert angle_error(st_.heading_rad, expected) == pytest.approx(0.0, abs=1e-9)
