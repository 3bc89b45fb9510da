"""The field faults of issue 9, thruster_fails and visibility_changes, in continuous and
grid mode; the events package (one module a kind, the registry the schema's union is
built from). Every expected value is computed here from the dynamics and the rules of
mission/events/thruster_fails.py and visibility_changes.py."""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np
import pytest

from auvplan.dynamics import DynamicsSpec, ThrustAllocator, max_speed
from auvplan.mission.events import EVENT_KINDS, EVENT_SPECS, EventWorld, sense_conditions
from auvplan.mission.events.thruster_fails import (
    HOLD_HEAVE_MS,
    HOLD_YAW_RATE_RADS,
    speeds_fields,
    unholdable,
)
from auvplan.mission.events.visibility_changes import (
    PIPELINE_CAMERA_RANGE_CELLS,
    standoff_in_range,
)
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import MissionError, MissionFile, parse_mission
from auvplan.sensors import VisibilityChange
from auvplan.sim.log import RunLog
from auvplan.sim.runner import Simulation, run_mission
from auvplan.sim.stepper import WorldStepper

CRUISE_MS = 0.6  # ControllersSpec().los.cruise_speed_ms
PORT_LEFT = 0.05  # pipeline-thruster-fails: the port thruster keeps 5 % of its thrust
FAULT_STEP = 40


def with_changes(name: str, **changes: Any) -> Mission:
    base = load_mission(name)
    data = base.spec.model_dump(mode="json", exclude_none=True)
    data.update(changes)
    return Mission(parse_mission(data, name), base.source)


def port_fails(remaining: float, dynamics: str = "continuous") -> Mission:
    event = {"at_step": FAULT_STEP, "kind": "thruster_fails", "thruster": "port"}
    return with_changes(
        "pipeline-nominal", dynamics=dynamics, events=[{**event, "remaining": remaining}]
    )


@cache
def run(name: str, dynamics: str = "continuous") -> RunLog:
    return run_mission(load_mission(name), dynamics=dynamics)


@cache
def run_port(remaining: float, dynamics: str) -> RunLog:
    return run_mission(port_fails(remaining, dynamics))


def health_after(index: int, remaining: float) -> list[float]:
    h = [1.0] * 5
    h[index] = remaining
    return h


# ------------------------------------------------------------------ the events package
def test_every_event_kind_has_one_spec_in_the_registry_and_the_schema_union() -> None:
    mapping = MissionFile.model_json_schema()["properties"]["events"]["items"]["discriminator"]
    assert set(mapping["mapping"]) == set(EVENT_KINDS)
    for spec in EVENT_SPECS:
        assert spec.__module__.startswith("auvplan.mission.events.")
    assert EVENT_KINDS["thruster_fails"].__module__.endswith("thruster_fails")
    assert EVENT_KINDS["visibility_changes"].__module__.endswith("visibility_changes")


@pytest.mark.parametrize(
    ("event", "field"),
    [
        ({"kind": "thruster_fails", "thruster": "bow"}, r"events\[0\]\.thruster"),
        ({"kind": "thruster_fails", "thruster": 5}, r"events\[0\]\.thruster"),
        ({"kind": "thruster_fails", "thruster": "port", "remaining": 1.0}, "remaining"),
        ({"kind": "thruster_fails", "thruster": "port", "remaining": -0.1}, "remaining"),
        ({"kind": "thruster_fails", "thruster": "port", "remaining": True}, "remaining"),
        ({"kind": "thruster_fails"}, "thruster"),
        ({"kind": "visibility_changes", "factor": 0.0}, "factor"),
        ({"kind": "visibility_changes", "factor": 11.0}, "factor"),
        ({"kind": "visibility_changes", "factor": 0.5, "ramp_steps": -1}, "ramp_steps"),
        ({"kind": "visibility_changes", "factor": 0.5, "ramp_steps": 1.5}, "ramp_steps"),
        ({"kind": "visibility_changes", "factor": 0.5, "range": 3}, "range"),
    ],
)
def test_a_bad_field_fault_names_its_field(event: dict[str, Any], field: str) -> None:
    with pytest.raises(MissionError, match=field):
        with_changes("pipeline-nominal", events=[{"at_step": 3, **event}])


def test_an_unknown_thruster_lists_the_ones_the_vehicle_has() -> None:
    with pytest.raises(MissionError) as err:
        with_changes(
            "pipeline-nominal", events=[{"at_step": 3, "kind": "thruster_fails", "thruster": "bow"}]
        )
    assert "port, starboard, vertical_fore, vertical_aft, lateral" in str(err.value)


def test_visibility_changes_needs_a_camera() -> None:
    base = load_mission("pipeline-nominal").spec.model_dump(mode="json", exclude_none=True)
    base["vehicle"]["sensors"] = {"camera": None}
    base["events"] = [{"at_step": 3, "kind": "visibility_changes", "factor": 0.5}]
    with pytest.raises(MissionError, match=r"events\[0\]: visibility_changes"):
        parse_mission(base, "no-camera")


def test_a_thruster_is_named_or_indexed() -> None:
    by_name = port_fails(0.5).spec.events[0]
    by_index = with_changes(
        "pipeline-nominal", events=[{"at_step": 3, "kind": "thruster_fails", "thruster": 0}]
    ).spec.events[0]
    dyn = DynamicsSpec()
    assert by_name.index_in(dyn) == by_index.index_in(dyn) == 0  # type: ignore[union-attr]


# ------------------------------------------------------------------ thruster_fails
def test_the_allocation_is_redone_over_the_thrusters_left() -> None:
    sim = Simulation(port_fails(PORT_LEFT))
    stepper: Any = sim.stepper
    fired = stepper.fire_events(FAULT_STEP, sim.vehicle)
    h = health_after(0, PORT_LEFT)
    dyn = DynamicsSpec()
    assert fired[0].kind == "thruster_fails"
    assert stepper.model.health.tolist() == h  # the truth
    assert list(sim.vehicle.thruster_health) == h  # the belief, reported at once
    alloc = stepper.autopilot.allocator
    assert alloc.health.tolist() == h
    fresh = ThrustAllocator(dyn, h)
    assert np.allclose(alloc.force_max, fresh.force_max)
    assert np.allclose(alloc.force_min, fresh.force_min)
    speeds = max_speed(dyn, h)
    data = fired[0].effect.data
    assert data["max_speeds"] == speeds_fields(speeds)
    # 2 x 5 % of 200 N ahead: X = 20 N, 30 u + 370 u^2 = 20
    assert speeds.surge_ms == pytest.approx((-30 + math.sqrt(900 + 4 * 370 * 20)) / 740)
    assert data["speed_factor"] == pytest.approx(speeds.surge_ms / CRUISE_MS, abs=1e-6)
    assert sim.vehicle.speed_factor == pytest.approx(speeds.surge_ms / CRUISE_MS)
    assert data["holdable"] and sim.vehicle.has("thrusters")


def test_the_measured_top_speed_drops_to_the_reduced_surge_speed() -> None:
    log = run("pipeline-thruster-fails")
    surge = max_speed(DynamicsSpec(), health_after(0, PORT_LEFT)).surge_ms
    t_fault = FAULT_STEP * 10.0
    before = [p["u"] for p in log.samples if p["t"] <= t_fault]
    after = np.array([p["u"] for p in log.samples if p["t"] > t_fault + 10.0])
    assert max(before) == pytest.approx(CRUISE_MS, abs=0.02)  # the LOS cruise speed
    # at full thrust ahead it makes the damping equation's speed, and no more (a few
    # samples in turns gain a little from the Coriolis coupling)
    assert np.percentile(after, 95) == pytest.approx(surge, abs=0.005)
    assert np.mean(after > surge + 0.01) < 0.02


def test_a_partial_loss_completes_later_and_with_more_energy() -> None:
    nominal, faulty = run("pipeline-nominal"), run("pipeline-thruster-fails")
    assert faulty.outcome == "completed", faulty.reason
    assert faulty.pipeline is not None and faulty.pipeline["inspected_fraction"] == 1.0
    assert faulty.duration_s > nominal.duration_s
    assert faulty.energy_used_wh > nominal.energy_used_wh
    # every forward step after the fault lasts dt / f, whole control periods of 0.1 s
    f = max_speed(DynamicsSpec(), health_after(0, PORT_LEFT)).surge_ms / CRUISE_MS
    forward = sum(1 for r in faulty.step_records if r.step >= FAULT_STEP and r.action == "forward")
    slow_s = math.ceil(10.0 / f / 0.1 - 1e-9) * 0.1
    expected = (faulty.steps - forward) * 10.0 + forward * slow_s
    assert faulty.duration_s == pytest.approx(expected)


@pytest.mark.parametrize("dynamics", ["continuous", "grid"])
def test_a_lost_thruster_that_holds_no_heading_surfaces_aborted(dynamics: str) -> None:
    log = run_port(0.0, dynamics)
    assert log.outcome == "aborted", log.reason
    assert log.surfaced and log.emergency_step() is not None
    assert "port thruster" in log.reason and "heading cannot be held" in log.reason
    assert log.emergency_step() > FAULT_STEP  # type: ignore[operator]


def test_the_holding_rule_of_the_thruster_faults() -> None:
    dyn = DynamicsSpec()
    assert unholdable(max_speed(dyn)) == []
    assert unholdable(max_speed(dyn, health_after(0, PORT_LEFT))) == []
    lost = unholdable(max_speed(dyn, health_after(0, 0.0)))
    assert any("heading" in m for m in lost) and any("ahead" in m for m in lost)
    # both verticals at 2 %: Z = 8 N, 80 w + 770 w^2 = 8 gives w ~ 0.062 m/s < 0.1
    weak = max_speed(dyn, [1.0, 1.0, 0.02, 0.02, 1.0])
    assert weak.heave_up_ms == pytest.approx((-80 + math.sqrt(6400 + 4 * 770 * 8)) / 1540)
    assert weak.heave_up_ms < HOLD_HEAVE_MS
    assert [m for m in unholdable(weak) if "depth" in m]
    assert max_speed(dyn, health_after(0, PORT_LEFT)).yaw_rate_rads > HOLD_YAW_RATE_RADS


def test_grid_mode_slows_forward_moves_as_the_planner_plans_them() -> None:
    """On the grid a partial loss leaves every move reaching its cell (the trajectory is
    pipeline-nominal's), but a forward move after it lasts Δt / f and pays its hotel load
    over that time, E_f = E + P_hotel Δt (1/f - 1) / 3600: the energy the replan it asks
    for plans with (adapter/pipeline.py move_energy)."""
    nominal, faulty = run("pipeline-nominal", "grid"), run("pipeline-thruster-fails", "grid")
    assert faulty.outcome == "completed"
    assert faulty.trajectory == nominal.trajectory
    surge = max_speed(DynamicsSpec(), health_after(0, PORT_LEFT)).surge_ms
    f = surge / CRUISE_MS
    forward = sum(1 for r in faulty.step_records if r.step >= FAULT_STEP and r.action == "forward")
    assert forward > 20
    extra_wh = 200.0 * 10.0 * (1.0 / f - 1.0) / 3600.0  # the default hotel load, 10 s steps
    assert faulty.energy_used_wh == pytest.approx(nominal.energy_used_wh + forward * extra_wh)
    assert faulty.duration_s == pytest.approx(nominal.duration_s + forward * 10.0 * (1 / f - 1))
    (replan,) = faulty.replans
    assert "cruise speed" in replan.cause and replan.step == FAULT_STEP + 1
    (event,) = [e for e in faulty.events if e.kind == "thruster_fails"]
    assert event.data["speed_factor"] == pytest.approx(surge / CRUISE_MS, abs=1e-6)
    assert event.data["holdable"] is True


# ------------------------------------------------------------------ visibility_changes
def _turbid(factor: float, ramp_steps: int, dynamics: str = "grid") -> Mission:
    event = {"at_step": 0, "kind": "visibility_changes", "factor": factor}
    return with_changes(
        "pipeline-nominal", dynamics=dynamics, events=[{**event, "ramp_steps": ramp_steps}]
    )


@pytest.mark.parametrize("dynamics", ["grid", "continuous"])
def test_the_camera_range_follows_the_visibility_ramp(dynamics: str) -> None:
    """factor 0.5 over 4 steps (40 s): k(t) = 1 - 0.5 min(1, t / 40)."""
    sim = Simulation(_turbid(0.5, 4, dynamics))
    sim.stepper.fire_events(0, sim.vehicle)
    vis = sim.truth.visibility
    for t in (0.0, 10.0, 20.0, 40.0, 100.0):
        assert vis.factor(t) == pytest.approx(1.0 - 0.5 * min(1.0, t / 40.0))
    assert sim.vehicle.camera_range_factor == 1.0  # at the event's own instant


def test_the_grid_camera_sees_within_the_shrunken_range() -> None:
    mission = _turbid(0.5, 4)
    stepper = WorldStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    stepper.fire_events(0, vehicle)
    camera = mission.camera
    assert camera is not None and camera.range_cells == 6.0
    rng = np.random.default_rng(0)
    cell = vehicle.cell  # facing east: a target 5 cells ahead
    target = (cell[0] + 5, cell[1], cell[2])
    assert stepper.sees_target(camera, vehicle, target, rng)  # k = 1: range 6
    stepper.steps = 4  # 40 s later, k = 0.5: range 3
    assert not stepper.sees_target(camera, vehicle, target, rng)
    assert stepper.sees_target(camera, vehicle, (cell[0] + 3, cell[1], cell[2]), rng)


def test_turbid_water_counts_as_the_camera_lost_for_pipeline_inspection() -> None:
    mission = _turbid(0.25, 6)
    stepper = WorldStepper.for_mission(mission)
    v = mission.new_vehicle()
    stepper.fire_events(0, v)
    # k(t) = 1 - 0.75 t / 60: the range 6 k falls below 2 cells after t = 53.3 s
    for step in range(8):
        stepper.steps = step
        world = EventWorld(stepper.truth, v, mission, step, stepper.duration_s)
        sense_conditions(world)
        k = 1.0 - 0.75 * min(1.0, step * 10.0 / 60.0)
        assert v.camera_range_factor == pytest.approx(k)
        assert v.has("camera") == (6.0 * k >= PIPELINE_CAMERA_RANGE_CELLS)
    assert "turbid water" in v.failure_notes["camera"]
    # the water clears: the camera counts again
    stepper.truth.visibility = stepper.truth.visibility.with_change(VisibilityChange(80.0, 1.0))
    stepper.steps = 9
    sense_conditions(EventWorld(stepper.truth, v, mission, 9, stepper.duration_s))
    assert v.has("camera") and "camera" not in v.failure_notes


@pytest.mark.parametrize("dynamics", ["continuous", "grid"])
def test_pipeline_turbid_finishes_with_the_sonar(dynamics: str) -> None:
    log = run("pipeline-turbid", dynamics)
    assert log.outcome == "completed", log.reason
    assert log.pipeline is not None and log.pipeline["inspected_fraction"] == 1.0
    assert log.pipeline["inspected_with"] == ["camera", "imaging_sonar"]
    assert any("turbid water" in r.cause and "camera" in r.cause for r in log.replans)
    (event,) = [e for e in log.events if e.kind == "visibility_changes"]
    assert event.data["range_cells"] == pytest.approx(6.0 * 0.25)


def test_the_standoff_band_within_the_camera_range() -> None:
    assert standoff_in_range((2, 4), 6.0) == (2, 4)
    assert standoff_in_range((2, 4), 3.0) == (2, 3)
    assert standoff_in_range((2, 4), 1.5) == (1, 1)
