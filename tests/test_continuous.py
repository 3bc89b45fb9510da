"""Continuous mode end to end (issue 9): every bundled scenario in metres and seconds, the
thesis outcomes, the invariants (no trajectory sample inside an obstacle, battery never
negative, determinism, energy = the model's integral of power), dt convergence, the schema's
new keys, the run log and its readers."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from auvplan.dynamics import DynamicsSpec
from auvplan.mission.mission import Mission, bundled_scenarios, load_mission
from auvplan.mission.schema import MissionError, parse_mission
from auvplan.sim.continuous import (
    CROSS_TRACK_TOLERANCE,
    FELT_STRENGTH,
    ContinuousStepper,
    felt_push,
)
from auvplan.sim.log import RunLog
from auvplan.sim.runner import Simulation, run_mission
from auvplan.sim.stepper import STEPPERS, WorldStepper, make_stepper
from auvplan.world.frames import MapFrame
from auvplan.world.grid import SimpleAction

#: Halving dt (0.05 s -> 0.025 s) moves no trajectory sample of the short mission by more
#: than this (m); docs/missions.md states it.
DT_TOLERANCE_M = 0.05


def with_changes(name: str, **changes: object) -> Mission:
    base = load_mission(name)
    data = base.spec.model_dump(mode="json", exclude_none=True)
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return Mission(parse_mission(data, name), base.source)


@cache
def crun(name: str, replan: bool = True, seed: int | None = None) -> RunLog:
    return run_mission(
        load_mission(name), replan=None if replan else False, seed=seed, dynamics="continuous"
    )


def inside_blocked(log: RunLog, frame: MapFrame) -> list[dict[str, float]]:
    """The trajectory samples inside an obstacle's metric box (cells lo..hi cover
    [lo·s - s/2, hi·s + s/2) on each axis), but for the cells an appearing obstacle left
    free."""
    assert log.scene is not None
    bad = []
    for p in log.samples:
        point = np.array([p["x"], p["y"], p["z"]])
        cell = tuple(int(c) for c in frame.containing_cell(point))
        for box in log.scene.obstacle_boxes:
            lo, hi = frame.cell_box_m(box["lo"], box["hi"])
            inside = bool(np.all(point >= lo) and np.all(point < hi))
            if inside and list(cell) not in box["except"]:
                bad.append(p)
    return bad


# ------------------------------------------------------------------ every scenario
@pytest.mark.parametrize("name", sorted(bundled_scenarios()))
def test_every_bundled_scenario_runs_in_continuous_mode(name: str) -> None:
    mission = load_mission(name)
    log = crun(name)
    assert log.dynamics == "continuous" and log.steps > 0
    step_s = mission.spec.vehicle.energy.step_seconds
    slowed = any(e.data.get("speed_factor", 1.0) < 1.0 for e in log.events)
    if slowed:  # a thruster lost: forward moves last Δt / speed_factor
        assert log.duration_s > log.steps * step_s
    else:
        assert log.duration_s == pytest.approx(log.steps * step_s)
    # sampled at least once a second, from t = 0 to the end
    t = [p["t"] for p in log.samples]
    assert t[0] == 0.0 and t[-1] == pytest.approx(log.duration_s)
    assert max(np.diff(t)) <= 1.0 + 1e-9
    assert all(r.battery_wh >= 0.0 for r in log.step_records)
    assert all(r.energy_wh >= 0.0 for r in log.step_records)
    assert inside_blocked(log, mission.frame) == []
    d = log.to_dict()
    keys = set("txyzuvwr") | {"yaw", "xte", "power_w"}
    assert d["dynamics"] == "continuous" and set(d["trajectory"][0]) == keys
    n_thrusters = (mission.spec.vehicle.dynamics or DynamicsSpec()).n_thrusters
    assert all(len(p["power_w"]) == n_thrusters for p in log.samples)
    assert all(p["xte"] >= 0.0 and min(p["power_w"]) >= 0.0 for p in log.samples)
    assert log.samples[0]["xte"] == 0.0
    cam = mission.camera
    if cam is not None:
        assert d["camera"] == {
            "range_m": cam.range_cells * mission.frame.cell_size_m,
            "fov_deg": cam.fov_deg,
        }
    again = RunLog.from_dict(json.loads(json.dumps(d)))
    assert json.loads(json.dumps(again.to_dict())) == json.loads(json.dumps(d))


# ------------------------------------------------------------------ thesis outcomes
def test_pipeline_nominal_completes() -> None:
    log = crun("pipeline-nominal")
    assert log.outcome == "completed", log.reason
    assert log.replans == [] and log.pipeline is not None
    assert log.pipeline["inspected_fraction"] == 1.0


def test_pipeline_current_fails_without_the_replanner_and_completes_with_it() -> None:
    without = crun("pipeline-current", replan=False)
    assert without.outcome == "failed", without.reason
    assert "no replanner" in without.reason
    with_ = crun("pipeline-current")
    assert with_.outcome == "completed", with_.reason
    assert with_.replans and "drift [-1, 0, 0] felt" in with_.replans[0].cause


def test_the_counter_flow_outruns_the_vehicle() -> None:
    """pipeline-current's flow (speed_mps 1.2) is faster than the top surge speed, and the
    grid mode's strength is untouched (the thesis's push probability 1)."""
    from auvplan.dynamics import DynamicsSpec, max_speed

    spec = load_mission("pipeline-current").spec
    assert spec.currents[0].speed_mps == 1.2 and spec.currents[0].strength == 1.0
    assert max_speed(DynamicsSpec()).surge_ms < 1.2


def test_pipeline_obstacle_completes_without_touching_the_obstacle() -> None:
    log = crun("pipeline-obstacle")
    assert log.outcome == "completed", log.reason
    assert not any(r.contact for r in log.step_records)
    assert log.scene is not None and log.scene.obstacle_boxes
    assert inside_blocked(log, load_mission("pipeline-obstacle").frame) == []


def test_pipeline_camera_loss_completes_with_the_sonar() -> None:
    log = crun("pipeline-camera-loss")
    assert log.outcome == "completed", log.reason
    assert log.pipeline is not None and "imaging_sonar" in log.pipeline["inspected_with"]


def test_pipeline_sensor_loss_ends_in_an_emergency_surface() -> None:
    log = crun("pipeline-sensor-loss")
    assert log.outcome == "aborted", log.reason
    assert log.emergency_step() is not None and log.surfaced


def test_whale_25_on_its_bundled_seed_returns_to_the_start() -> None:
    log = crun("whale-p25")
    assert log.whale is not None and log.whale["returned_to_start"]
    assert log.outcome == "failed"


# ------------------------------------------------------------------ invariants
def test_a_continuous_run_is_deterministic_for_a_seed() -> None:
    a = run_mission(load_mission("pipeline-current"), dynamics="continuous")
    b = run_mission(load_mission("pipeline-current"), dynamics="continuous")
    da, db = a.to_dict(), b.to_dict()
    for d in (da, db):  # wall-clock seconds of the adapter calls differ
        for key in ("adapter_calls", "replans"):
            d[key] = [{k: v for k, v in r.items() if k != "seconds"} for r in d[key]]
        d.pop("planning_s", None)
    assert json.dumps(da) == json.dumps(db)


def test_the_battery_pays_the_models_integral_of_power() -> None:
    """energy_used = Σ per-step energies = the model's E = ∫P dt (J / 3600), and the
    battery fell by exactly that (no battery_drops event in the mission)."""
    sim = Simulation(load_mission("pipeline-obstacle").with_dynamics("continuous"))
    log = sim.run()
    stepper = sim.stepper
    assert isinstance(stepper, ContinuousStepper)
    model_wh = stepper.model.energy_wh
    assert log.energy_used_wh == pytest.approx(model_wh, rel=1e-12)
    assert sum(r.energy_wh for r in log.step_records) == pytest.approx(model_wh, abs=1e-4)
    end = log.step_records[-1].battery_wh
    assert log.battery_start_wh - end == pytest.approx(model_wh, abs=1e-5)
    # E = ∫P dt with P >= the hotel load: at least P_hotel · duration
    hotel = stepper.model.spec.hotel_power_w
    assert model_wh >= hotel * log.duration_s / 3600.0


def test_halving_dt_changes_the_trajectory_by_less_than_the_tolerance() -> None:
    """A short mission (dive two cells, go four cells east, turn, surface) at dt = 0.05 s
    and 0.025 s: every trajectory sample within DT_TOLERANCE_M."""
    plan = [
        {"primitive": "initializeVehicle"},
        {"primitive": "depth", "z": 2},
        {"primitive": "goto", "x": 6, "y": 2},
        {"primitive": "heading", "heading": "N"},
        {"primitive": "surface"},
    ]
    runs = []
    for dt in (0.05, 0.025):
        m = with_changes(
            "pipeline-nominal", dynamics="continuous", plan=plan, vehicle__dynamics={"dt_s": dt}
        )
        runs.append(run_mission(m))
    a, b = runs
    assert a.outcome == b.outcome and a.steps == b.steps
    pa = np.array([[p["x"], p["y"], p["z"]] for p in a.samples])
    pb = np.array([[p["x"], p["y"], p["z"]] for p in b.samples])
    assert pa.shape == pb.shape
    assert float(np.max(np.linalg.norm(pa - pb, axis=1))) < DT_TOLERANCE_M
    assert np.max(np.abs(pa[:, 0])) > 15.0  # it did move: 4 cells east of x = 10 m


# ------------------------------------------------------------------ the stepper
def test_steppers_are_picked_by_the_missions_dynamics() -> None:
    assert set(STEPPERS) == {"grid", "continuous"}
    grid = load_mission("pipeline-nominal")
    assert isinstance(make_stepper(grid), WorldStepper)
    assert isinstance(make_stepper(grid.with_dynamics("continuous")), ContinuousStepper)
    with pytest.raises(MissionError, match="dynamics"):
        grid.with_dynamics("wet")


def test_a_forward_step_flies_to_the_next_cell_centre() -> None:
    mission = load_mission("pipeline-nominal").with_dynamics("continuous")
    stepper = ContinuousStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    rng = np.random.default_rng(0)
    out = stepper.move(vehicle, int(SimpleAction.FORWARD), 0, rng)
    assert vehicle.cell == (3, 2, 0) and vehicle.heading_name == "E"
    nav = stepper.model.nav()
    assert math.hypot(nav.x - 15.0, nav.y - 10.0) < 1.0  # within the LOS acceptance radius
    assert out.reached and abs(out.cross_track_m) < CROSS_TRACK_TOLERANCE * 5.0
    assert out.duration_s == pytest.approx(10.0) and out.move.pushed is None
    assert out.energy_wh == pytest.approx(stepper.model.energy_wh)
    turn = stepper.move(vehicle, int(SimpleAction.TURN_LEFT), 1, rng)
    assert vehicle.heading_name == "N" and turn.reached and vehicle.cell == (3, 2, 0)


def test_a_move_into_a_blocked_cell_is_refused_and_reported() -> None:
    mission = with_changes(
        "pipeline-nominal",
        dynamics="continuous",
        world__obstacles=[{"lo": [3, 0, 0], "hi": [3, 5, 3]}],
    )
    stepper = ContinuousStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    out = stepper.move(vehicle, int(SimpleAction.FORWARD), 0, np.random.default_rng(0))
    assert out.move.blocked and out.blocked_cell == (3, 2, 0) and not out.reached
    assert vehicle.cell == (2, 2, 0)
    box_lo = 3 * 5.0 - 2.5
    assert all(p["x"] < box_lo for p in stepper.samples)


def test_a_current_that_appears_flows_in_the_ocean() -> None:
    mission = with_changes(
        "pipeline-nominal",
        dynamics="continuous",
        events=[
            {
                "at_step": 0,
                "kind": "current_appears",
                "current": {
                    "lo": [0, 0, 0],
                    "hi": [8, 8, 3],
                    "direction": "+y",
                    "strength": 0.6,
                },
            }
        ],
    )
    stepper = ContinuousStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    assert stepper.ocean.velocity_at(10.0, 10.0, 0.0) == (0.0, 0.0, 0.0)
    stepper.fire_events(0, vehicle)
    # strength 0.6 -> 0.6 · 5 m / 10 s = 0.3 m/s north
    assert stepper.ocean.velocity_at(10.0, 10.0, 0.0) == pytest.approx((0.0, 0.3, 0.0))
    out = stepper.move(vehicle, int(SimpleAction.HOVER), 0, np.random.default_rng(0))
    assert out.move.pushed == (0, 1, 0)  # felt: the station keeping fought a northward flow
    assert out.push_strength == pytest.approx(0.6, abs=0.1)


def test_the_felt_push_rule() -> None:
    """strength = min(1, |c_a| Δt / s) along the dominant axis, none below FELT_STRENGTH."""
    assert felt_push((-1.2, 0.1, 0.0), 5.0, 10.0) == ((-1, 0, 0), 1.0)
    pushed, strength = felt_push((0.05, 0.3, 0.0), 5.0, 10.0)
    assert pushed == (0, 1, 0) and strength == pytest.approx(0.6)
    assert felt_push((0.0, 0.0, -0.2), 5.0, 10.0) == ((0, 0, -1), pytest.approx(0.4))
    small = FELT_STRENGTH * 5.0 / 10.0 * 0.9
    assert felt_push((small, 0.0, 0.0), 5.0, 10.0) == (None, 0.0)


def test_the_grid_stepper_judges_by_cell_and_heading() -> None:
    from auvplan.mission.primitives import PlannedStep

    mission = load_mission("pipeline-nominal")
    stepper = WorldStepper.for_mission(mission)
    vehicle = mission.new_vehicle()
    rng = np.random.default_rng(0)
    good = stepper.move(vehicle, 0, 0, rng, PlannedStep(0, (3, 2, 0), 1))
    bad = stepper.move(vehicle, 0, 1, rng, PlannedStep(0, (9, 9, 9), 1))
    assert good.reached and not bad.reached and good.duration_s == 10.0


def test_grid_logs_have_no_continuous_fields() -> None:
    d = run_mission(load_mission("pipeline-nominal")).to_dict()
    assert "dynamics" not in d and "duration_s" not in d and "cell_trajectory" not in d
    assert isinstance(d["trajectory"][0], list)


# ------------------------------------------------------------------ the schema
def test_units_m_maps_points_to_the_cells_that_contain_them() -> None:
    base = load_mission("pipeline-nominal").spec.model_dump(mode="json", exclude_none=True)
    base["world"].update(units="m", cell_size_m=4.0, start=[8.0, 9.9, 0.0])
    base["mission"]["pipeline"] = [[20, 21.9, 108], [80, 21.9, 108]]
    spec = parse_mission(base)
    assert spec.world.start == (2, 2, 0)  # 9.9 / 4 + 0.5 = 2.975 -> 2
    assert spec.mission.pipeline[0] == (5, 5, 27)  # type: ignore[union-attr]
    assert spec.mission.pipeline[1] == (20, 5, 27)  # type: ignore[union-attr]
    assert spec.world.cell_size_m == 4.0 and spec.world.units == "m"


def test_nested_specs_are_validated_with_messages_naming_the_field() -> None:
    base = load_mission("pipeline-nominal").spec.model_dump(mode="json", exclude_none=True)
    for key, value, field in [
        ("dynamics", {"mass_kg": -1}, "vehicle.dynamics: mass_kg"),
        ("controllers", {"heading": {"kp": "x"}}, "vehicle.controllers: heading.kp"),
        (
            "controllers",
            {"speed_feedforward": 3, "wild": 1},
            "controllers: speed_feedforward: [^;]+; wild: Extra",
        ),
    ]:
        data = json.loads(json.dumps(base))
        data["vehicle"][key] = value
        with pytest.raises(MissionError, match=field):
            parse_mission(data)
    data = json.loads(json.dumps(base))
    data["world"]["ocean"] = {"currents": [{"kind": "uniform", "velocity_mps": [0.2, 0, 0]}]}
    data["currents"] = [
        {"lo": [0, 0, 0], "hi": [1, 1, 1], "direction": "+x", "strength": 0.5, "speed_mps": 11}
    ]
    with pytest.raises(MissionError, match=r"currents\[0\]\.speed_mps"):
        parse_mission(data)
    data["currents"][0]["speed_mps"] = 0.8
    spec = parse_mission(data)
    assert spec.world.ocean is not None and spec.currents[0].speed_mps == 0.8


def test_the_ocean_key_adds_its_fields_in_continuous_mode() -> None:
    mission = with_changes(
        "pipeline-nominal",
        dynamics="continuous",
        world__ocean={"currents": [{"kind": "uniform", "velocity_mps": [0.2, 0.0, 0.0]}]},
    )
    stepper = ContinuousStepper.for_mission(mission)
    assert stepper.ocean.velocity_at(70.0, 70.0, 50.0) == pytest.approx((0.2, 0.0, 0.0))


# ------------------------------------------------------------------ readers of the log
def test_reports_and_exports_read_a_continuous_log(tmp_path: Path) -> None:
    from auvplan.export.scene import SceneParams, build_timeline
    from auvplan.report.figures import plot_run
    from auvplan.report.html import write_html

    log = RunLog.from_dict(json.loads(json.dumps(crun("pipeline-obstacle").to_dict())))
    assert plot_run(log, tmp_path / "run.png", top_view=True).stat().st_size > 0
    assert write_html(log, tmp_path / "run.html").stat().st_size > 0
    timeline = build_timeline(log, SceneParams.from_mission(load_mission("pipeline-obstacle")))
    assert timeline is not None


def test_the_cli_overrides_the_dynamics(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from auvplan.cli import app

    out = CliRunner().invoke(app, ["run", "pipeline-nominal", "--dynamics", "continuous", "--json"])
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert d["dynamics"] == "continuous" and d["duration_s"] == d["steps"] * 10.0
    bad = CliRunner().invoke(app, ["run", "pipeline-nominal", "--dynamics", "wet"])
    assert bad.exit_code == 2


def test_the_schema_imports_the_continuous_packages_only_when_a_file_uses_them() -> None:
    """vehicle.dynamics / controllers and world.ocean are validated by their packages'
    models, imported on first use: loading the schema stays light (`auvplan schema`)."""
    import subprocess
    import sys

    code = (
        "import sys, auvplan.mission.mission; "
        "print([m for m in ('numba', 'scipy', 'auvplan.dynamics', 'auvplan.ocean') "
        "if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_counter_flow_is_believed_as_the_grids_current() -> None:
    """The observer's current felt in metres becomes the world model's grid belief: the
    1.2 m/s flow towards -x is a whole push (min(1, 1.2 · 10 / 5) = 1) at the cell where the
    vehicle first felt it, in the one BelievedCurrent the adapter plans with."""
    sim = Simulation(load_mission("pipeline-current").with_dynamics("continuous"))
    log = sim.run()
    first = log.replans[0]
    assert "drift [-1, 0, 0] felt" in first.cause
    (current,) = [c for c in sim.model.currents if c.cells]
    assert current.direction == (-1, 0, 0)
    origin = (10, 5, 27)  # where the first deviation was felt (expected [11, 5, 27])
    # the first visit felt a whole push (1.2 m/s); the strength is the mean over the visits
    assert current.pushes[origin] >= 1.0 and current.strength_at(origin) > 0.5
    # the true flow is in cells x 10..14 only: cells well outside it never felt a push
    assert all(current.pushes.get(c, 0.0) == 0.0 for c in current.visits if c[0] <= 7)
