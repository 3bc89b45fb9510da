"""The continuous vehicle model (auvplan.dynamics) against physics computed independently:
steady speeds from the damping equation, drift with the current, energy as the integral of
the thrusters' power, RK4's fourth order, kinetic energy conserved without damping,
allocation and reduced speeds after thruster faults, determinism."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError
from scipy.integrate import quad

from auvplan.dynamics import (
    DynamicsSpec,
    ThrustAllocator,
    VehicleModel,
    damping_speed,
    max_speed,
    steady_power,
    thruster_power,
    wrap_angle,
)
from auvplan.dynamics.params import DEFAULT_ALLOCATION, Dof4
from auvplan.errors import AuvplanError

SPEC = DynamicsSpec()
PORT, STBD, VFORE, VAFT, LAT = range(5)


def hold(model: VehicleModel, cmd: list[float], seconds: float, current=(0.0, 0.0, 0.0)):
    model.step(np.asarray(cmd, dtype=float), current, seconds)


# ----------------------------------------------------------------------------- frames
def test_surge_at_heading_north_moves_north() -> None:
    """psi is from east, counter-clockwise: psi = pi/2 points north (+y)."""
    m = VehicleModel(pose=(0.0, 0.0, 10.0, math.pi / 2))
    hold(m, [100, 100, 0, 0, 0], 20.0)
    nav = m.nav()
    assert nav.y > 5.0 and abs(nav.x) < 1e-9 and abs(nav.z - 10.0) < 1e-12


def test_port_thruster_ahead_turns_to_starboard_and_vertical_thrust_dives() -> None:
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    hold(m, [100, 0, 50, 50, 0], 2.0)
    nav = m.nav()
    assert nav.r < 0.0 and nav.psi < 0.0  # clockwise seen from above
    assert nav.w > 0.0 and nav.z > 10.0  # z is depth, positive down


def test_wrap_angle_range() -> None:
    for a in (-7.0, -math.pi, -1.0, 0.0, math.pi, 4.0, 10.0):
        w = wrap_angle(a)
        assert -math.pi < w <= math.pi
        assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-12)
        assert math.isclose(math.sin(w), math.sin(a), abs_tol=1e-12)


# ------------------------------------------------------------------ steady speeds
@pytest.mark.parametrize("thrust", [20.0, 100.0, 200.0, -150.0])
def test_terminal_surge_speed_is_the_root_of_the_damping_equation(thrust: float) -> None:
    """d_lin u + d_quad u|u| = X at steady state (Fossen: X_u u + X_|u|u u|u| + X = 0)."""
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    hold(m, [thrust, thrust, 0, 0, 0], 60.0)
    u = m.nav().u
    x = 2.0 * thrust
    assert abs(30.0 * u + 370.0 * u * abs(u) - x) < 1e-6
    assert u == pytest.approx(damping_speed(30.0, 370.0, x), abs=1e-8)


def test_terminal_heave_and_yaw_rate_from_damping_with_buoyancy() -> None:
    spec = DynamicsSpec(net_buoyancy_n=30.0)  # 30 N light
    m = VehicleModel(spec, pose=(0.0, 0.0, 200.0, 0.0))
    hold(m, [-60, 60, 100, 100, 0], 60.0)
    nav = m.nav()
    z_force = 200.0 - 30.0  # down thrust minus net buoyancy
    assert nav.w == pytest.approx(damping_speed(80.0, 770.0, z_force), abs=1e-8)
    assert nav.r == pytest.approx(damping_speed(20.0, 65.0, 2 * 60 * 0.35), abs=1e-8)


def test_buoyant_vehicle_floats_at_the_waterline_equilibrium() -> None:
    """At the surface g_z = B_net + rho g A_wp z = 0: z = -B_net / (rho g A_wp)."""
    spec = DynamicsSpec(net_buoyancy_n=50.0)
    m = VehicleModel(spec, pose=(0.0, 0.0, 2.0, 0.0))
    hold(m, [0, 0, 0, 0, 0], 120.0)
    assert m.nav().z == pytest.approx(-50.0 / spec.surface_stiffness_npm, abs=1e-6)


def test_zero_thrust_drifts_with_the_current() -> None:
    """nu_r -> 0: the ground velocity R(psi) (u, v) tends to the current (east, north)."""
    current = (0.3, -0.2, 0.05)
    m = VehicleModel(pose=(0.0, 0.0, 50.0, 0.7), velocity=(0.4, 0.0, 0.0, 0.1))
    hold(m, [0, 0, 0, 0, 0], 300.0, current)
    nav = m.nav()
    c, s = math.cos(nav.psi), math.sin(nav.psi)
    east = c * nav.u - s * nav.v
    north = s * nav.u + c * nav.v
    assert (east, north, nav.w) == pytest.approx(current, abs=1e-4)
    assert abs(nav.r) < 1e-4
    x0 = m.nav()
    hold(m, [0, 0, 0, 0, 0], 10.0, current)  # then it moves with the water
    assert m.nav().x - x0.x == pytest.approx(3.0, abs=1e-3)
    assert m.nav().y - x0.y == pytest.approx(-2.0, abs=1e-3)


def test_kinetic_energy_is_conserved_without_damping_or_thrust() -> None:
    """C(nu) is skew-symmetric: nu^T C(nu) nu = 0, so 1/2 nu^T M nu is constant."""
    zero = Dof4(surge=0.0, sway=0.0, heave=0.0, yaw=0.0)
    spec = DynamicsSpec(linear_damping=zero, quadratic_damping=zero)
    m = VehicleModel(spec, pose=(0.0, 0.0, 50.0, 0.0), velocity=(0.5, -0.3, 0.1, 0.4))
    mdiag = spec.mass_matrix_diagonal()

    def ke() -> float:
        nu = m.y[4:8]
        return float(0.5 * np.sum(mdiag * nu * nu))

    k0 = ke()
    hold(m, [0, 0, 0, 0, 0], 60.0)
    assert ke() == pytest.approx(k0, rel=1e-7)
    assert abs(m.nav().v) > 0.01  # the Munk moment and C have moved energy between axes


# ----------------------------------------------------------------------------- energy
def test_hotel_load_alone() -> None:
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    hold(m, [0, 0, 0, 0, 0], 36.0)
    assert m.energy_wh == pytest.approx(200.0 * 36.0 / 3600.0, rel=1e-12)


def test_full_thrust_power_is_1000_w_per_thruster() -> None:
    m = VehicleModel(pose=(0.0, 0.0, 50.0, 0.0))
    hold(m, [200, 200, -200, -200, 200], 10.0)
    assert m.power_w() == pytest.approx(200.0 + 5 * 1000.0, rel=1e-9)
    p = thruster_power([100.0], [200.0], [1000.0])
    assert p[0] == pytest.approx(1000.0 * 0.5**1.5)


def test_energy_is_the_integral_of_power_over_the_logged_thrusts() -> None:
    """E = int (P_hotel + sum_i P_max (|T_i|/T_max)^1.5) dt, checked two ways: the
    trapezoid rule over the thrusts logged every dt (second order: the gap falls by 4 per
    halving), and quadrature of the lag's exact solution T(t) = c + (T_0 - c) e^(-t/tau)
    from each logged T_0 under a held command c (RK4 accuracy)."""
    rng = np.random.default_rng(7)
    cmds = rng.uniform(-200, 200, size=(100, 5))
    trap_gaps = []
    for dt in (0.05, 0.025):
        m = VehicleModel(DynamicsSpec(dt_s=dt), pose=(0.0, 0.0, 50.0, 0.0))
        thrust = [m.thrust]
        e_exact = 0.0
        for c in cmds:
            t0 = m.thrust

            def power(s: float, c: np.ndarray = c, t0: np.ndarray = t0) -> float:
                t = c + (t0 - c) * math.exp(-s / 0.2)
                return 200.0 + float(np.sum(1000.0 * (np.abs(t) / 200.0) ** 1.5))

            e_exact += quad(power, 0.0, 0.5, limit=200, epsabs=1e-10)[0]
            for _ in range(round(0.5 / dt)):
                m.step(c)
                thrust.append(m.thrust)
        t = np.asarray(thrust)
        p = 200.0 + thruster_power(t, SPEC.max_thrust(), SPEC.max_power()).sum(axis=1)
        e_trap = float(np.sum(0.5 * (p[1:] + p[:-1])) * dt)
        trap_gaps.append(abs(m.energy_j - e_trap) / m.energy_j)
        assert m.energy_j == pytest.approx(e_exact, rel=1e-4)
    assert trap_gaps[0] < 6e-3
    assert 3.0 < trap_gaps[0] / trap_gaps[1] < 5.0


# -------------------------------------------------------------------------- integrator
def _smooth_run(dt: float) -> np.ndarray:
    m = VehicleModel(DynamicsSpec(dt_s=dt), pose=(0.0, 0.0, 20.0, 0.3))
    rng = np.random.default_rng(1)
    lo = np.array([20, 100, 50, 50, 80])
    hi = np.array([60, 150, 100, 100, 150])
    for c in rng.uniform(lo, hi, size=(100, 5)):
        m.step(c, (0.0, 0.0, 0.0), 0.4)
    return m.y[:8].copy()


def test_rk4_converges_at_fourth_order() -> None:
    """The global error against dt/32 falls by about 2^4 = 16 per halving of dt."""
    ref = _smooth_run(0.1 / 32)
    errs = [float(np.max(np.abs(_smooth_run(dt) - ref))) for dt in (0.1, 0.05, 0.025)]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(12.0 < r < 30.0 for r in ratios), ratios
    assert errs[1] < 1e-5  # at the default dt, 40 s of manoeuvring: a few micrometres


def test_halving_dt_changes_a_trajectory_by_less_than_a_tenth_of_a_millimetre() -> None:
    """The documented tolerance (docs/dynamics.md): 40 s, random commands in a current."""

    def run(dt: float) -> np.ndarray:
        m = VehicleModel(DynamicsSpec(dt_s=dt), pose=(0.0, 0.0, 20.0, 0.0))
        for c in np.random.default_rng(3).uniform(-200, 200, size=(100, 5)):
            m.step(c, (0.2, -0.1, 0.0), 0.4)
        return m.y[:3].copy()

    assert float(np.max(np.abs(run(0.05) - run(0.025)))) < 1e-4


def test_same_inputs_same_trajectory_bit_for_bit() -> None:
    a = _smooth_run(0.05)
    b = _smooth_run(0.05)
    assert np.array_equal(a, b)


def test_step_duration_must_be_whole_steps() -> None:
    m = VehicleModel()
    with pytest.raises(AuvplanError, match="multiple of dt"):
        m.step(np.zeros(5), (0, 0, 0), 0.07)


# --------------------------------------------------------------------------- allocation
def test_allocation_reproduces_a_feasible_force_with_the_weighted_least_norm() -> None:
    al = ThrustAllocator(SPEC)
    tau = np.array([150.0, 40.0, -80.0, 20.0])
    t = al.allocate(tau)
    assert al.achieved(t) == pytest.approx(tau, abs=1e-9)
    # this layout's closed form: lateral = Y; the pair splits X and N - 0.3 Y
    n_pair = 20.0 - 0.3 * 40.0
    assert t[LAT] == pytest.approx(40.0)
    assert t[PORT] == pytest.approx(75.0 - n_pair / 0.7)
    assert t[STBD] == pytest.approx(75.0 + n_pair / 0.7)
    assert t[VFORE] == pytest.approx(-40.0) and t[VAFT] == pytest.approx(-40.0)


def test_saturated_allocation_keeps_yaw_before_surge() -> None:
    al = ThrustAllocator(SPEC)
    t = al.allocate([1000.0, 0.0, 0.0, 35.0])
    assert np.all(np.abs(t) <= SPEC.max_thrust() + 1e-9)
    tau = al.achieved(t)
    assert tau[3] == pytest.approx(35.0)  # the whole yaw moment
    assert tau[0] == pytest.approx(400.0 - 2 * 35.0 / 0.7)  # surge takes what is left


def test_failed_thruster_gets_no_command_and_the_rest_carry_on() -> None:
    al = ThrustAllocator(SPEC, health=[1, 1, 0, 1, 1])
    t = al.allocate([0.0, 0.0, 150.0, 0.0])
    assert t[VFORE] == 0.0 and t[VAFT] == pytest.approx(150.0)
    assert al.force_max[2] == pytest.approx(200.0)


def test_model_ignores_commands_a_failed_thruster_cannot_give() -> None:
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    m.set_health([0.5, 0.5, 1, 1, 1])
    hold(m, [200, 200, 0, 0, 0], 60.0)
    assert m.thrust[PORT] == pytest.approx(100.0)
    assert m.nav().u == pytest.approx(damping_speed(30.0, 370.0, 200.0), abs=1e-8)


# ---------------------------------------------------------------------- reduced speeds
def test_max_speed_nominal_and_after_faults() -> None:
    full = max_speed(SPEC)
    assert full.surge_ms == pytest.approx(damping_speed(30.0, 370.0, 400.0))
    assert full.heave_up_ms == pytest.approx(damping_speed(80.0, 770.0, 400.0))
    half = max_speed(SPEC, [0.5, 1, 1, 1, 1])
    assert half.surge_ms == pytest.approx(damping_speed(30.0, 370.0, 200.0))
    assert half.surge_ms < full.surge_ms
    one_vertical = max_speed(SPEC, [1, 1, 0, 1, 1])
    assert one_vertical.heave_down_ms == pytest.approx(damping_speed(80.0, 770.0, 200.0))
    assert one_vertical.surge_ms == pytest.approx(full.surge_ms)
    # with one of the pair gone it cannot push ahead without turning: no straight line
    assert max_speed(SPEC, [0, 1, 1, 1, 1]).surge_ms == 0.0


def test_max_speed_counts_the_net_buoyancy() -> None:
    s = max_speed(DynamicsSpec(net_buoyancy_n=40.0))
    assert s.heave_down_ms == pytest.approx(damping_speed(80.0, 770.0, 360.0))
    assert s.heave_up_ms == pytest.approx(damping_speed(80.0, 770.0, 440.0))


def test_the_simulated_vehicle_reaches_the_reduced_max_speed() -> None:
    health = [0.6, 1.0, 1.0, 1.0, 1.0]
    al = ThrustAllocator(SPEC, health)
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    m.set_health(health)
    hold(m, al.allocate([1e6, 0, 0, 0]).tolist(), 60.0)
    assert m.nav().u == pytest.approx(max_speed(SPEC, health).surge_ms, abs=1e-6)
    # straight on: open loop the Munk moment slowly amplifies round-off, nothing more
    assert abs(m.nav().r) < 1e-3


# --------------------------------------------------------------------------- the spec
def test_spec_is_strict() -> None:
    with pytest.raises(ValidationError):
        DynamicsSpec(mass=100.0)  # type: ignore[call-arg]
    with pytest.raises(ValidationError):
        DynamicsSpec(mass_kg=-1.0)
    with pytest.raises(ValidationError):
        DynamicsSpec(dt_s=float("nan"))
    with pytest.raises(ValidationError, match="4 rows"):
        DynamicsSpec(allocation=DEFAULT_ALLOCATION[:3])
    rank3 = (*DEFAULT_ALLOCATION[:3], (0.0, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValidationError, match="rank 3"):
        DynamicsSpec(allocation=rank3)
    assert DynamicsSpec.model_validate({"mass_kg": 120.0}).mass_kg == 120.0


def test_health_is_checked() -> None:
    with pytest.raises(AuvplanError, match="health"):
        VehicleModel().set_health([1, 1, 1, 1, 1.5])
    with pytest.raises(AuvplanError, match="health"):
        ThrustAllocator(SPEC, [1, 1, 1])


@settings(max_examples=60, deadline=None)
@given(
    health=st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5),
    tau=st.lists(st.floats(-2000.0, 2000.0), min_size=4, max_size=4),
)
def test_allocation_never_exceeds_the_limits_and_is_exact_when_feasible(
    health: list[float], tau: list[float]
) -> None:
    al = ThrustAllocator(SPEC, health)
    t = al.allocate(tau)
    assert np.all(np.abs(t) <= al.limit + 1e-9)
    # a force well inside what each axis can give alone, on a full-rank set, is met exactly
    if min(health) > 0.05:
        small = np.asarray(tau) * 1e-4 * min(health)
        assert al.achieved(al.allocate(small)) == pytest.approx(small, abs=1e-9)


def test_all_thrusters_failed_gives_nothing() -> None:
    al = ThrustAllocator(SPEC, np.zeros(5))
    assert np.all(al.allocate([100.0, 100.0, 100.0, 100.0]) == 0.0)
    assert max(max_speed(SPEC, np.zeros(5)).forces) == 0.0


def test_state_round_trip_replays_the_same_future() -> None:
    m = VehicleModel(pose=(1.0, 2.0, 10.0, 0.5))
    hold(m, [50, 80, 20, 20, 10], 5.0)
    saved, t0 = m.state(), m.time_s
    hold(m, [10, 30, 0, 0, 0], 5.0, (0.1, 0.0, 0.0))
    after = m.state()
    m.set_state(saved, t0)
    hold(m, [10, 30, 0, 0, 0], 5.0, (0.1, 0.0, 0.0))
    assert np.array_equal(m.state(), after) and m.time_s == pytest.approx(10.0)


def test_dynamics_and_control_import_nothing_above_them() -> None:
    """Imports point down: auvplan.dynamics uses auvplan.errors only; the autopilot adds
    auvplan.dynamics (no executive, adapter, simulator, mission or world)."""
    code = (
        "import sys, auvplan.dynamics, auvplan.control.autopilot, auvplan.control.loop; "
        "print(' '.join(sorted(m for m in sys.modules if m.startswith('auvplan'))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    allowed = ("auvplan.dynamics", "auvplan.control", "auvplan.errors")
    assert all(m == "auvplan" or m.startswith(allowed) for m in out), out
    assert "auvplan.control.surfacing" not in out


def test_steady_power_matches_the_simulated_cruise() -> None:
    """At 0.5 m/s: X = 30 (0.5) + 370 (0.5)^2 = 107.5 N over the pair, so
    P = 200 + 2 x 1000 (53.75 / 200)^1.5 W; the model cruising there draws the same."""
    expected = 200.0 + 2 * 1000.0 * (53.75 / 200.0) ** 1.5
    assert steady_power(SPEC, surge_ms=0.5) == pytest.approx(expected)
    m = VehicleModel(pose=(0.0, 0.0, 10.0, 0.0))
    hold(m, [53.75, 53.75, 0, 0, 0], 60.0)
    assert m.nav().u == pytest.approx(0.5, abs=1e-9)
    assert m.power_w() == pytest.approx(expected, rel=1e-9)
    assert steady_power(SPEC, surge_ms=1.0) == pytest.approx(2200.0)
    assert steady_power(SPEC, surge_ms=1.1) == math.inf  # beyond full thrust
    assert steady_power(SPEC, surge_ms=0.8, health=[0.5, 1, 1, 1, 1]) == math.inf
    assert steady_power(SPEC) == 200.0  # hovering still, neutrally buoyant: hotel only
