"""End-to-end behaviour of the mission system on the bundled thesis scenarios."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.mission.mission import Mission, bundled_scenarios, load_mission
from auvplan.mission.schema import parse_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from auvplan.world.objects import Current

_RUNS: dict[tuple[str, bool], RunLog] = {}


def run(name: str, replan: bool = True) -> RunLog:
    key = (name, replan)
    if key not in _RUNS:
        _RUNS[key] = run_mission(load_mission(name), replan=replan)
    return _RUNS[key]


def with_changes(name: str, **changes: object) -> Mission:
    base = load_mission(name)
    data = base.spec.model_dump(mode="json")
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[k]
        node[keys[-1]] = value
    return Mission(parse_mission(data, name), base.source)


# ------------------------------------------------------------------ thesis outcomes
@pytest.mark.parametrize(
    ("name", "replan", "outcome"),
    [
        ("pipeline-nominal", True, "completed"),
        ("pipeline-current", False, "failed"),
        ("pipeline-current", True, "completed"),
        ("pipeline-obstacle", True, "completed"),
        ("pipeline-camera-loss", True, "completed"),
        ("pipeline-sensor-loss", True, "aborted"),
    ],
)
def test_pipeline_scenario_outcomes(name: str, replan: bool, outcome: str) -> None:
    log = run(name, replan)
    assert log.outcome == outcome, log.reason
    if outcome == "completed":
        assert log.pipeline is not None
        assert log.pipeline["reached_end"]
        assert log.pipeline["inspected_fraction"] == 1.0
        assert log.trajectory[-1][2] == 0, "a completed mission ends surfaced"


def test_nominal_plan_needs_no_replan() -> None:
    log = run("pipeline-nominal")
    assert [(r.kind, r.cause) for r in log.adapter_calls] == [("initial", "initial plan")]
    assert log.replans == []
    assert log.plan[0] == "initializeVehicle()"
    assert log.plan[-1] == "surface()"
    assert any(p.startswith("trackPipeline(") for p in log.plan)


def test_no_replanner_fails_against_the_current_and_surfaces() -> None:
    log = run("pipeline-current", replan=False)
    assert len(log.adapter_calls) == 1 and log.replans == []  # the initial plan only
    assert "no replanner" in log.reason
    assert log.trajectory[-1][2] == 0
    assert log.pipeline is not None and not log.pipeline["reached_end"]


def _current_box(name: str) -> Current:
    spec = load_mission(name).spec.currents[0]
    from auvplan.world.objects import DIRECTIONS

    return Current(spec.lo, spec.hi, DIRECTIONS[spec.direction], spec.strength)


def test_replanner_leaves_the_current_and_returns_by_another_path() -> None:
    log = run("pipeline-current")
    cur = _current_box("pipeline-current")
    inside = cur.contains(np.array(log.trajectory))
    first_in = int(np.argmax(inside))
    assert inside.any(), "the vehicle meets the current before it knows of it"
    assert any("drift" in r.cause for r in log.replans), "the felt drift triggers replanning"
    # after it first felt the current it spends few steps in it: it leaves
    assert inside[first_in:].sum() <= 15
    # and it passes the current's stretch of the pipeline outside the current
    past = [c for c in log.trajectory[first_in:] if c[0] > cur.hi[0]]
    assert past, "the vehicle gets past the current"
    assert log.pipeline is not None and log.pipeline["reached_end"]


def test_obstacle_is_avoided_and_never_entered() -> None:
    log = run("pipeline-obstacle")
    spec = load_mission("pipeline-obstacle").spec.events[0]
    lo, hi = spec.obstacle.lo, spec.obstacle.hi  # type: ignore[union-attr]
    for c in log.trajectory:
        assert not all(lo[i] <= c[i] <= hi[i] for i in range(3)), f"entered obstacle at {c}"
    assert any("obstacle" in r.cause for r in log.replans)


@pytest.mark.parametrize("name", sorted(n for n in bundled_scenarios() if n.startswith("pipe")))
def test_no_move_into_a_blocked_cell(name: str) -> None:
    log = run(name)
    blocked = {tuple(c) for c in (log.scene.obstacles if log.scene else [])}
    assert not blocked & set(log.trajectory)


def test_camera_loss_replans_with_the_sonar() -> None:
    log = run("pipeline-camera-loss")
    causes = [r.cause for r in log.replans]
    assert any("capability check failed" in c and "camera" in c for c in causes)
    assert log.pipeline is not None
    assert "imaging_sonar" in log.pipeline["inspected_with"]
    assert any("sensor=imaging_sonar" in p for p in _plans_after_failure(log))


def _plans_after_failure(log: RunLog) -> list[str]:
    return [r.primitive for r in log.step_records if "imaging_sonar" in r.primitive]


def test_sensor_loss_means_emergency_surface() -> None:
    log = run("pipeline-sensor-loss")
    assert log.outcome == "aborted"
    assert "emergency surface" in log.reason
    assert "camera" in log.reason and "imaging_sonar" in log.reason
    assert log.replans[-1].feasible is False
    assert log.step_records[-1].primitive == "emergencySurface()"
    assert log.trajectory[-1][2] == 0


def test_battery_drop_below_what_the_plan_needs_aborts_safely() -> None:
    mission = with_changes(
        "pipeline-nominal",
        events=[{"at_step": 50, "kind": "battery_drops", "to_wh": 120.0}],
    )
    log = run_mission(mission)
    assert log.outcome == "aborted"
    assert "Wh" in log.reason and "emergency surface" in log.reason
    assert log.trajectory[-1][2] == 0
    assert log.step_records[-1].battery_wh > 0


def test_capability_failure_with_no_alternative_is_an_emergency() -> None:
    mission = with_changes(
        "pipeline-nominal",
        events=[{"at_step": 10, "kind": "capability_fails", "capability": "thrusters"}],
    )
    log = run_mission(mission)
    assert log.outcome == "aborted"
    assert "thrusters" in log.reason


# ------------------------------------------------------------------ accounting
@pytest.mark.parametrize("name", ["pipeline-nominal", "pipeline-current", "whale-p50"])
def test_energy_accounting_adds_up(name: str) -> None:
    log = run(name)
    per_step = sum(r.energy_wh for r in log.step_records)
    assert per_step == pytest.approx(log.energy_used_wh, abs=1e-3)
    assert log.battery_start_wh - log.energy_used_wh == pytest.approx(
        log.step_records[-1].battery_wh, abs=1e-3
    )
    assert all(r.battery_wh >= 0 for r in log.step_records)
    assert all(r.energy_wh > 0 for r in log.step_records)


def test_current_makes_moves_cost_more() -> None:
    nominal, current = run("pipeline-nominal"), run("pipeline-current")
    pushed = [r.energy_wh for r in current.step_records if r.pushed]
    assert pushed and max(pushed) > max(r.energy_wh for r in nominal.step_records)


def test_trajectory_starts_at_the_start_and_moves_one_cell_a_step() -> None:
    log = run("pipeline-current")
    assert log.trajectory[0] == load_mission("pipeline-current").spec.world.start
    assert len(log.trajectory) == log.steps + 1
    for a, b in zip(log.trajectory, log.trajectory[1:], strict=False):
        assert sum(abs(a[i] - b[i]) for i in range(3)) <= 2  # own move + one push


def test_same_seed_same_run() -> None:
    a = run_mission(load_mission("pipeline-current"), seed=7).to_dict()
    b = run_mission(load_mission("pipeline-current"), seed=7).to_dict()
    for d in (a, b):
        for r in d["adapter_calls"] + d["replans"]:
            r.pop("seconds")
    assert a == b


def test_replans_are_recorded_with_their_facts() -> None:
    log = run("pipeline-current")
    assert len(log.replans) >= 2
    for r in log.replans:
        assert r.seconds >= 0 and r.n_states > 0 and r.algorithm == "value_iteration"
        assert r.step >= 0 and r.cause
        assert (r.plan_length > 0) == r.feasible


@pytest.mark.parametrize(
    "algorithm", ["gauss_seidel", "policy_iteration", "prioritized_sweeping", "dyna_q"]
)
def test_other_algorithms_also_complete_the_nominal_mission(algorithm: str) -> None:
    mission = with_changes("pipeline-nominal", adapter__algorithm=algorithm)
    log = run_mission(mission)
    assert log.outcome == "completed", log.reason
    assert log.adapter_calls[0].algorithm == algorithm


# ------------------------------------------------------------------ whale tracking
def test_whale_run_reports_tracking_fields() -> None:
    d = run("whale-p100").to_dict()
    for key in ("first_perceived_step", "tracking_steps", "returned_to_start"):
        assert key in d
    assert d["first_perceived_step"] is not None and d["tracking_steps"] > 0
    assert d["outcome"] == "completed" and d["returned_to_start"] is False
