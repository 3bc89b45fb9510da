"""The mission adapter under the field faults of issue 9: a thruster loss's slower forward
moves (adapter/pipeline.py's E_f) and turbid water's shorter camera range for whale
tracking (adapter/whale.py, MissionAdapter.whale_policy)."""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import numpy as np
import pytest

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.pipeline import (
    PipelineModelCache,
    PipelineRewardSpec,
    SensorLevels,
    move_energy,
    slow_extra_wh,
)
from auvplan.adapter.whale import VISIBILITY_HYSTERESIS, WhaleRewardSpec, build_whale_mdp
from auvplan.mission.events.visibility_changes import standoff_in_range
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.primitives.base import PlannedStep, energy_need
from auvplan.mission.schema import PipelineMission, WhaleMission, parse_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from auvplan.world.grid import N_ACTIONS, SimpleAction, chebyshev
from auvplan.world.whale_course import Course

CAMERA = SensorLevels("camera", (1.0, 0.5, 0.25), -2.0)
F = 0.55  # a speed factor below 1


def _cache(m: Mission) -> PipelineModelCache:
    pm = m.spec.mission
    assert isinstance(pm, PipelineMission)
    r = pm.rewards
    spec = PipelineRewardSpec(r.entrance, r.completion, r.energy_per_wh)
    assert m.pipeline is not None
    return PipelineModelCache(m.grid, m.pipeline, spec, m.energy, 0.98, 3)


@cache
def run(name: str, dynamics: str = "continuous") -> RunLog:
    return run_mission(load_mission(name), dynamics=dynamics)


# ------------------------------------------------------------------ thruster loss
def test_the_slowed_forward_move_costs_its_longer_hotel_load() -> None:
    m = load_mission("pipeline-nominal")
    e = m.energy
    extra = e.hotel_power_w * e.step_seconds * (1 / F - 1) / 3600.0
    assert slow_extra_wh(e, F) == pytest.approx(extra)
    assert slow_extra_wh(e, 1.0) == 0.0
    a = np.arange(N_ACTIONS)
    h = np.zeros(N_ACTIONS, dtype=np.int64)
    base = e.step_energy(a, h)
    slowed = move_energy(e, a, h, speed_factor=F)
    # E_f(forward) = P_hotel dt / f + P_thrust(forward) dt; the other actions unchanged
    fwd = (e.hotel_power_w / F + e.thrust_power(SimpleAction.FORWARD)) * e.step_seconds / 3600
    assert slowed[SimpleAction.FORWARD] == pytest.approx(fwd)
    others = a != SimpleAction.FORWARD
    np.testing.assert_array_equal(slowed[others], base[others])
    np.testing.assert_array_equal(move_energy(e, a, h, speed_factor=1.0), base)


def test_the_model_at_a_speed_factor_charges_exactly_the_extra_energy() -> None:
    m = load_mission("pipeline-nominal")
    model = m.new_world_model()
    energy_per_wh = m.spec.mission.rewards.energy_per_wh
    c = _cache(m)
    whole = c.mdp(model, CAMERA, 1, m.pipeline.entrance)  # type: ignore[union-attr]
    r1 = whole.mdp.reward.copy()
    key1 = c.key
    slow = c.mdp(model, CAMERA, 1, m.pipeline.entrance, speed_factor=F)  # type: ignore[union-attr]
    assert c.key != key1, "the key holds f: the f = 1 model is not reused"
    assert c.rows_rebuilt == slow.mdp.n_states - 1  # rebuilt, not patched
    rf = slow.mdp.reward
    extra = slow_extra_wh(m.energy, F) * energy_per_wh
    live = np.arange(slow.mdp.n_states - 1)
    np.testing.assert_allclose(
        r1[live, SimpleAction.FORWARD] - rf[live, SimpleAction.FORWARD], extra, rtol=0, atol=1e-12
    )
    others = [a for a in range(N_ACTIONS) if a != SimpleAction.FORWARD]
    np.testing.assert_array_equal(rf[:, others], r1[:, others])
    # the transitions are not touched: no double counting in the probabilities
    np.testing.assert_array_equal(slow.mdp.prob, whole.mdp.prob)
    np.testing.assert_array_equal(slow.mdp.next_state, whole.mdp.next_state)
    # back at f = 1 the model is the one of before, bit for bit
    again = c.mdp(model, CAMERA, 1, m.pipeline.entrance, speed_factor=1.0)  # type: ignore[union-attr]
    np.testing.assert_array_equal(again.mdp.reward, r1)


def test_the_battery_estimate_uses_the_slowed_energy() -> None:
    m = load_mission("pipeline-nominal")
    v = m.new_vehicle()
    steps = [
        PlannedStep(SimpleAction.FORWARD, (v.cell[0] + 1, v.cell[1], v.cell[2]), v.heading),
        PlannedStep(SimpleAction.HOVER, (v.cell[0] + 1, v.cell[1], v.cell[2]), v.heading),
    ]
    whole = energy_need(steps, v, m)
    v.speed_factor = F
    assert energy_need(steps, v, m) - whole == pytest.approx(slow_extra_wh(m.energy, F))


def test_the_adapter_plans_with_the_vehicle_speed_factor() -> None:
    m = load_mission("pipeline-nominal")
    adapter = MissionAdapter(m)
    model = m.new_world_model()
    v = m.new_vehicle()
    whole = adapter.replan_pipeline(model, v, 0, "test", 0)
    assert whole.plan is not None
    key1 = adapter._pipeline_cache().key
    v.speed_factor = F
    slow = adapter.replan_pipeline(model, v, 0, "test", 0)
    assert slow.plan is not None
    assert adapter._pipeline_cache().key == (*key1[:-1], F)  # type: ignore[index]


def test_a_partial_thruster_loss_still_completes_the_inspection() -> None:
    log = run("pipeline-thruster-fails")
    assert log.outcome == "completed", log.reason
    assert log.pipeline is not None and log.pipeline["inspected_fraction"] == 1.0


# ------------------------------------------------------------------ turbid water, whales
def _whale_with(events: list[dict[str, object]]) -> Mission:
    base = load_mission("whale-p100")
    data = base.spec.model_dump(mode="json", exclude_none=True)
    data["events"] = events
    return Mission(parse_mission(data, "whale-turbid"), "whale-turbid")


def test_a_thruster_loss_replans_the_rest_at_the_reduced_speed() -> None:
    """The plan in force was made for the whole thrust: the step after the loss (at step
    40) replans once, naming the vehicle's new speed factor (the models it then builds
    charge the slowed moves: the tests above)."""
    log = run_mission(load_mission("pipeline-thruster-fails"), dynamics="continuous")
    assert log.outcome == "completed", log.reason
    (event,) = [e for e in log.events if e.kind == "thruster_fails"]
    f = event.data["speed_factor"]
    slowed = [r for r in log.replans if "replan with the reduced speed" in r.cause]
    assert [r.step for r in slowed] == [event.step + 1]
    assert f"{f:.0%} of the cruise speed" in slowed[0].cause


def _whale_adapter() -> tuple[Mission, WhaleMission, MissionAdapter, Course]:
    """whale-p100, its whale mission, an adapter, and a course east at half a cell a step."""
    mission = load_mission("whale-p100")
    m = mission.spec.mission
    assert isinstance(m, WhaleMission) and mission.camera is not None
    return mission, m, MissionAdapter(mission, seed=0), Course((1, 0, 0), 0.5)


def test_the_whale_policy_is_planned_with_the_shrunken_camera_and_band() -> None:
    mission, m, adapter, course = _whale_adapter()
    assert mission.camera is not None
    clear, _ = adapter.whale_policy(course, "test", 0)
    assert (clear.range_cells, clear.band) == (mission.camera.range_cells, m.standoff)
    k = 0.5
    r = mission.camera.range_cells * k
    band = standoff_in_range(m.standoff, r)
    assert band == (2, 3)  # range 6 x 0.5 = 3 cells: the band [2, 4] loses its far cell
    turbid, rec = adapter.whale_policy(course, "visibility", 1, range_factor=k)
    assert rec.iterations > 0, "a new view is solved, not the clear-water policy reused"
    assert (turbid.range_cells, turbid.band) == (r, band)
    # the MDP's rewards are those of the reduced camera and band
    spec = replace(WhaleRewardSpec.of(m), band=band)
    camera = replace(mission.camera, range_cells=r)
    direct = build_whale_mdp(m.window, (0, 1, 0), 0.5, camera, spec, mission.energy, 0.95)
    np.testing.assert_allclose(turbid.wmdp.mdp.reward, direct.mdp.reward)
    assert not np.allclose(turbid.wmdp.mdp.reward, clear.wmdp.mdp.reward)
    # a whale at 4 cells ahead: in the clear band it pays standoff, in turbid water far
    s = turbid.wmdp.encode((0, -4, 0), 1)  # vehicle 4 cells south of the whale, facing N
    arrive_clear = clear.wmdp.mdp.reward[s, SimpleAction.HOVER]
    arrive_turbid = turbid.wmdp.mdp.reward[s, SimpleAction.HOVER]
    assert arrive_clear > arrive_turbid
    # back in clear water the clear-water policy is reused
    again, rec2 = adapter.whale_policy(course, "clear", 2, range_factor=1.0)
    assert rec2.iterations == 0 and again.band == m.standoff


def test_a_visibility_drop_replans_the_follow_policy_and_never_hits_the_whale() -> None:
    event = {"at_step": 30, "kind": "visibility_changes", "factor": 0.5}
    log = run_mission(_whale_with([event]))
    causes = [r for r in log.replans if "visibility changed to 0.50x" in r.cause]
    assert len(causes) == 1 and causes[0].step >= 30
    assert "stand-off band [2, 3]" in causes[0].cause
    assert "hit the whale" not in (log.reason or "")
    whale = [tuple(c) for c in log.whale["whale_path"]]  # type: ignore[index]
    assert min(chebyshev(v, w) for v, w in zip(log.trajectory, whale, strict=True)) >= 1


def test_a_small_visibility_change_keeps_the_follow_policy() -> None:
    k = 1.0 - VISIBILITY_HYSTERESIS / 2
    log = run_mission(_whale_with([{"at_step": 30, "kind": "visibility_changes", "factor": k}]))
    assert not [r for r in log.replans if "visibility" in r.cause]


# ------------------------------------------------------------------ thruster loss, whales
def test_the_whale_mdp_charges_the_slowed_forward_move() -> None:
    """At speed factor f the whale MDP's energy is E_f (move_energy): a forward move costs
    energy_per_wh * slow_extra_wh(f) more, every other action the same; f = 1 is the
    model of before, bit for bit."""
    mission, m, adapter, course = _whale_adapter()
    assert mission.camera is not None
    whole, _ = adapter.whale_policy(course, "test", 0)
    slow, rec = adapter.whale_policy(course, "thruster", 1, speed_factor=F)
    assert rec.iterations > 0 and slow.speed_factor == F and whole.speed_factor == 1.0
    spec = WhaleRewardSpec.of(m)
    direct = build_whale_mdp(m.window, (0, 1, 0), 0.5, mission.camera, spec, mission.energy, 0.95)
    np.testing.assert_array_equal(whole.wmdp.mdp.reward, direct.mdp.reward)
    diff = direct.mdp.reward - slow.wmdp.mdp.reward
    extra = spec.energy_per_wh * slow_extra_wh(mission.energy, F)
    np.testing.assert_allclose(diff[:, SimpleAction.FORWARD], extra, rtol=1e-12)
    others = [a for a in range(N_ACTIONS) if a != SimpleAction.FORWARD]
    np.testing.assert_allclose(diff[:, others], 0.0, atol=1e-12)
    again, rec2 = adapter.whale_policy(course, "whole", 2)
    assert rec2.iterations == 0 and again.speed_factor == 1.0  # kept per speed factor


@pytest.mark.parametrize("dynamics", ["grid", "continuous"])
def test_a_thruster_loss_replans_the_follow_policy_at_the_reduced_speed(dynamics: str) -> None:
    event = {"at_step": 40, "kind": "thruster_fails", "thruster": "port", "remaining": 0.05}
    log = run_mission(_whale_with([event]), dynamics=dynamics)
    (fired,) = [e for e in log.events if e.kind == "thruster_fails"]
    f = fired.data["speed_factor"]
    slowed = [r for r in log.replans if "follow policy with the reduced speed" in r.cause]
    assert len(slowed) == 1 and slowed[0].step >= 40
    assert f"{f:.0%} of the cruise speed" in slowed[0].cause
    assert "hit the whale" not in (log.reason or "")
