"""The mission adapter's MDPs: encoding, reward soundness, and the patched model cache."""

from __future__ import annotations

import numpy as np
import pytest

from auvplan.adapter.adapter import MissionAdapter, rollout
from auvplan.adapter.pipeline import (
    PipelineModelCache,
    PipelineRewardSpec,
    SensorLevels,
    advance_phase,
    build_pipeline_mdp,
)
from auvplan.mdp import value_iteration
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import parse_mission
from auvplan.world.grid import SimpleAction

CAMERA = SensorLevels("camera", (1.0, 0.5, 0.25), -2.0)
SONAR = SensorLevels("imaging_sonar", (0.5, 0.4, 0.25, 0.1), -2.0)


def small_mission(**extra: object) -> Mission:
    data = {
        "name": "small",
        "world": {"size": [12, 10, 8], "start": [1, 1, 0], "start_heading": "E"},
        "mission": {"type": "pipeline_tracking", "pipeline": [[3, 3, 6], [9, 3, 6], [9, 8, 6]]},
        **extra,
    }
    return Mission(parse_mission(data, "small"), "small")


def rewards(m: Mission) -> PipelineRewardSpec:
    r = m.spec.mission.rewards  # type: ignore[union-attr]
    return PipelineRewardSpec(r.entrance, r.completion, r.energy_per_wh)


def build(m: Mission, sensor: SensorLevels = CAMERA, gamma: float = 0.98, **kw: object):
    model = kw.pop("model", None) or m.new_world_model()
    return build_pipeline_mdp(
        m.grid,
        model,
        sensor,
        rewards(m),
        m.energy,
        gamma,
        **kw,  # type: ignore[arg-type]
    )


@pytest.mark.parametrize("margin", [None, 3])
def test_encode_decode_round_trip(margin: int | None) -> None:
    m = small_mission()
    pm = build(m, margin=margin, vehicle=(1, 1, 0))
    states = np.arange(pm.mdp.n_states - 1)
    for s in states[:: max(1, len(states) // 500)]:
        phase, cell, heading = pm.decode(int(s))  # type: ignore[misc]
        assert pm.encode(phase, cell, heading) == s
    assert pm.decode(pm.done) is None


@pytest.mark.parametrize("sensor", [CAMERA, SONAR])
def test_greedy_policy_from_the_entrance_inspects_to_the_end(sensor: SensorLevels) -> None:
    m = small_mission()
    pm = build(m, sensor=sensor, first_phase=1, vehicle=m.pipeline.entrance)  # type: ignore[union-attr]
    res = value_iteration(pm.mdp, epsilon=1e-6)
    s0 = pm.encode(1, m.pipeline.entrance, 1)  # type: ignore[union-attr]
    steps = rollout(pm.mdp, res.policy, s0, 200)
    assert steps is not None and steps[-1][0] == pm.done
    cells = [pm.decode(s)[1] for s, _ in steps[:-1]]  # type: ignore[index]
    offsets = m.pipeline.offset(np.array(cells))  # type: ignore[union-attr]
    assert offsets.max() <= sensor.view, "the inspection keeps the pipeline in view"


def test_no_loop_can_farm_reward() -> None:
    """With almost no discount a reward-farming loop would make values explode; they stay
    below what one honest inspection can earn."""
    m = small_mission()
    pm = build(m, gamma=0.9995, first_phase=1, vehicle=m.pipeline.entrance)  # type: ignore[union-attr]
    res = value_iteration(pm.mdp, epsilon=1e-3, max_iter=200_000)
    r = m.spec.mission.rewards  # type: ignore[union-attr]
    honest = m.pipeline.length * r.tracking + r.completion  # type: ignore[union-attr]
    assert res.converged
    assert res.V.max() <= honest + 1e-6
    stays = pm.mdp.next_state[:-1, SimpleAction.HOVER, 0] != pm.done
    hover = pm.mdp.reward[:-1, SimpleAction.HOVER][stays]
    assert hover.max() < 0, "holding station never pays (except on arriving at the end)"


def test_reward_pays_the_thesis_levels_per_cell_advanced() -> None:
    m = small_mission()
    pm = build(m, first_phase=1, vehicle=(3, 3, 6))
    mdp = pm.mdp
    energy = m.spec.mission.rewards.energy_per_wh  # type: ignore[union-attr]
    fwd_e = float(m.energy.step_energy(SimpleAction.FORWARD, 1)) * energy
    for drift, level in [(0, 1.0), (1, 0.5), (2, 0.25), (3, -2.0)]:
        s = pm.encode(1, (4, 3 + drift, 6), 1)  # heading E, along the first leg
        got = mdp.reward[s, SimpleAction.FORWARD] + fwd_e
        assert got == pytest.approx(level), f"drift {drift}"


def test_completion_requires_inspection_in_order() -> None:
    m = small_mission()
    pl = m.pipeline
    assert pl is not None
    assert advance_phase(pl, 0, (9, 8, 6), 2) == 0, "the end does not count before the entrance"
    assert advance_phase(pl, 0, pl.entrance, 2) == 1
    assert advance_phase(pl, 1, (9, 8, 6), 2) == 1, "leg 2's end does not finish leg 1"
    assert advance_phase(pl, 1, (9, 4, 6), 2) == 2
    assert advance_phase(pl, 2, (9, 8, 6), 2) == 3


def _same(a, b) -> None:
    assert a.mdp.n_states == b.mdp.n_states
    np.testing.assert_array_equal(a.mdp.next_state, b.mdp.next_state)
    np.testing.assert_allclose(a.mdp.prob, b.mdp.prob)
    np.testing.assert_allclose(a.mdp.reward, b.mdp.reward)


def test_patched_model_equals_a_fresh_build() -> None:
    m = small_mission()
    model = m.new_world_model()
    cache = PipelineModelCache(m.grid, m.pipeline, rewards(m), m.energy, 0.98, 3)  # type: ignore[arg-type]
    cache.mdp(model, CAMERA, 1, (3, 3, 6))
    model.feel_current((5, 3, 6), (5, 3, 6), (-1, 0, 0))
    first = cache.mdp(model, CAMERA, 1, (3, 3, 6))  # K changes 1 -> 2: a build
    model.feel_current((6, 3, 5), (6, 3, 5), (-1, 0, 0))
    model.feel_current((4, 3, 6), (5, 3, 6), None)
    patched = cache.mdp(model, CAMERA, 1, (3, 3, 6))
    assert patched is first, "the cached MDP is reused"
    assert 0 < cache.rows_rebuilt < patched.mdp.n_states // 4
    _same(patched, build(m, model=model, first_phase=1, vehicle=(3, 3, 6), margin=3))
    model.add_blocked({(7, 3, 6), (7, 4, 6)})
    patched = cache.mdp(model, CAMERA, 1, (3, 3, 6))
    assert 0 < cache.rows_rebuilt < patched.mdp.n_states // 2
    _same(patched, build(m, model=model, first_phase=1, vehicle=(3, 3, 6), margin=3))


def test_replan_warm_start_gives_the_cold_solution() -> None:
    mission = load_mission("pipeline-current")
    model, vehicle = mission.new_world_model(), mission.new_vehicle()
    warm = MissionAdapter(mission)
    first = warm.replan_pipeline(model, vehicle, 0, "initial plan", 0)
    model.feel_current((10, 5, 27), (10, 5, 27), (-1, 0, 0))
    vehicle.cell, vehicle.heading = (10, 5, 27), 1
    again = warm.replan_pipeline(model, vehicle, 1, "drift", 41)
    cold = MissionAdapter(mission).replan_pipeline(model, vehicle, 1, "drift", 41)
    assert first.plan is not None and again.plan is not None and cold.plan is not None
    assert again.plan.describe() == cold.plan.describe()
    assert again.record.iterations <= cold.record.iterations


def test_transition_reward_matches_the_mdp_rows() -> None:
    from auvplan.adapter.pipeline import transition_reward

    m = small_mission()
    pm = build(m, first_phase=1, vehicle=(3, 3, 6))
    energy = m.spec.mission.rewards.energy_per_wh  # type: ignore[union-attr]
    for cell, nxt, action in [
        ((4, 3, 6), (5, 3, 6), SimpleAction.FORWARD),
        ((5, 4, 6), (4, 4, 6), SimpleAction.BACKWARD),
        ((5, 7, 6), (6, 7, 6), SimpleAction.FORWARD),
    ]:
        s = pm.encode(1, cell, 1)
        e = float(m.energy.step_energy(action, 1)) * energy
        r = transition_reward(m.pipeline, CAMERA, rewards(m), 1, cell, nxt)  # type: ignore[arg-type]
        assert r - e == pytest.approx(pm.mdp.reward[s, action])


def test_a_plan_one_step_from_the_end_expects_the_end_cell() -> None:
    m = small_mission()
    adapter = MissionAdapter(m)
    vehicle = m.new_vehicle()
    vehicle.cell, vehicle.heading = (9, 7, 6), 0  # facing N, one cell before the end
    result = adapter.replan_pipeline(m.new_world_model(), vehicle, 2, "test", 0)
    assert result.plan is not None
    steps = [s for p in result.plan.primitives for s in (p.steps or [])]
    assert [s.cell for s in steps] == [(9, 8, 6)]
    assert result.plan.describe()[-1] == "surface()"
