"""Planning at any scale: the adapter's completeness when the way round lies outside the
planning margin, the proof that no plan exists, the admissible heuristic of the pipeline
MDP and the goal-directed planners on it (adapter/search.py, adapter/budget.py's widening,
adapter/heuristic.py)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from auvplan.adapter.adapter import MissionAdapter, rollout, solve
from auvplan.adapter.budget import planning_region
from auvplan.adapter.heuristic import pipeline_heuristic
from auvplan.adapter.pipeline import PipelineModelCache, PipelineRewardSpec
from auvplan.adapter.search import block_size, goal_box, search_path
from auvplan.errors import AuvplanError
from auvplan.mdp import lao_star, lrtdp, value_iteration
from auvplan.mission.mission import Mission
from auvplan.mission.schema import MissionFile, PipelineMission
from auvplan.sim.runner import run_mission
from auvplan.world.grid import Grid
from auvplan.world.model import BelievedCurrent, WorldModel
from auvplan.world.objects import Pipeline

# A counter-flow across the pipeline, 12 cells tall and 21 wide: more than the planning box
# around the leg (margin 6: z 12..19, y 14..26) holds, so the way round (over it, z <= 7,
# or beside it) lies outside the box.
WALL: dict[str, Any] = {
    "name": "wall",
    "lo": [15, 10, 8],
    "hi": [20, 30, 19],
    "direction": "-x",
    "strength": 1.0,
}


def wall_data(**adapter: Any) -> dict[str, Any]:
    return {
        "name": "wall",
        "max_steps": 800,
        "world": {"size": [40, 40, 20], "start": [2, 20, 17], "start_heading": "E"},
        "mission": {"type": "pipeline_tracking", "pipeline": [[5, 20, 18], [35, 20, 18]]},
        "currents": [WALL],
        "adapter": adapter,
    }


def mission_of(data: dict[str, Any]) -> Mission:
    return Mission(MissionFile.model_validate(data), "test")


def pipe_of(mission: Mission) -> Pipeline:
    assert mission.pipeline is not None
    return mission.pipeline


def felt_wall(mission: Mission) -> WorldModel:
    """The world model once the whole current is believed, at full strength."""
    model = mission.new_world_model()
    lo, hi = WALL["lo"], WALL["hi"]
    cells = {
        (x, y, z)
        for x in range(lo[0], hi[0] + 1)
        for y in range(lo[1], hi[1] + 1)
        for z in range(lo[2], hi[2] + 1)
    }
    cur = BelievedCurrent((-1, 0, 0), cells)
    cur.record((15, 20, 18), True)
    model.currents.append(cur)
    return model


def test_the_fixed_box_has_no_plan_round_a_tall_current_but_the_adapter_finds_one() -> None:
    mission = mission_of(wall_data())
    model = felt_wall(mission)
    vehicle = mission.new_vehicle()
    vehicle.cell, vehicle.heading = (12, 20, 18), 0  # on the leg, before the current
    adapter = MissionAdapter(mission)
    sensor = adapter.sensor_levels(vehicle)
    assert sensor is not None
    # the old rule: the configured region only
    cache = adapter._pipeline_cache()
    region, _ = planning_region(
        cache.grid, cache.pipeline, 1, vehicle.cell, sensor, model.blocked, 2, adapter.spec
    )
    assert region is not None
    pm = cache.mdp(model, sensor, 1, vehicle.cell, region.boxes)
    s0 = pm.encode(1, vehicle.cell, vehicle.heading)
    sol = solve(pm.mdp, adapter.spec, s0, 0)
    assert rollout(pm.mdp, sol.policy, s0, 400) is None, "the box holds no way round"
    # the adapter widens the region and finds the way round
    result = MissionAdapter(mission).replan_pipeline(model, vehicle, 1, "test", 0)
    assert result.plan is not None, result.reason
    assert result.record.region.startswith("widened")
    cells = [s.cell for p in result.plan.primitives for s in (p.steps or [])]
    lo, hi = WALL["lo"], WALL["hi"]
    assert all(
        not (lo[0] <= c[0] <= hi[0] and lo[1] <= c[1] <= hi[1] and lo[2] <= c[2] <= hi[2])
        for c in cells
    ), "the plan never enters the believed counter-flow"
    assert cells[-1][0] >= 35, "it reaches the pipeline's end"
    outside = [c for c in cells if not (14 <= c[1] <= 26 and 12 <= c[2])]
    assert outside, "the way round leaves the fixed planning box"


@pytest.mark.parametrize("algorithm", ["value_iteration", "lrtdp", "lao_star"])
def test_the_mission_round_a_current_taller_than_the_margin_completes(algorithm: str) -> None:
    log = run_mission(mission_of(wall_data(algorithm=algorithm)))
    assert log.outcome == "completed", log.reason
    assert any(r.region.startswith("widened") for r in log.adapter_calls)
    assert all(r.feasible and r.algorithm == algorithm for r in log.adapter_calls)


def test_where_no_plan_exists_the_adapter_says_so_and_the_vehicle_surfaces() -> None:
    data = wall_data()
    data["currents"] = []
    data["world"]["obstacles"] = [{"lo": [10, 0, 0], "hi": [10, 39, 19]}]  # a wall, shore to shore
    mission = mission_of(data)
    log = run_mission(mission)
    assert log.outcome == "aborted"
    assert "no plan exists" in log.reason and "no path" in log.reason, log.reason
    assert log.trajectory[-1][2] == 0, "the vehicle surfaced"
    first = log.adapter_calls[0]
    assert not first.feasible
    assert first.n_states < 4 * 40 * 40 * 20, "proved without solving the whole map"


def test_the_search_proves_unreachability_only_without_a_free_path() -> None:
    grid = Grid(40, 40, 20)
    mission = mission_of(wall_data())
    model = WorldModel(grid, mission.pipeline)
    model.blocked.add_box((10, 0, 0), (10, 39, 19))
    assert search_path(grid, model, pipe_of(mission), 0, (2, 20, 17), 2).unreachable == 1
    model.blocked.discard((10, 39, 0))  # one free cell in the wall: a way exists
    found = search_path(grid, model, pipe_of(mission), 0, (2, 20, 17), 2)
    assert found.unreachable is None
    assert found.extra[0][-1] == (5, 20, 18), "the approach ends on the entrance"
    assert (10, 39, 0) in found.extra[1], "the leg's path goes through the gap"
    lo, hi = goal_box(grid, pipe_of(mission), 1, 2)
    assert lo == (35, 18, 16) and hi == (37, 22, 19)
    assert block_size(Grid(500, 500, 100)) == 6 and block_size(grid) == 1


def test_a_search_on_blocks_never_calls_a_reachable_goal_unreachable() -> None:
    # 300 x 300 x 20 = 1.8 M cells: blocks of 3; a one-cell gap in a wall stays open
    data = wall_data()
    data["world"]["size"] = [300, 300, 20]
    mission = mission_of(data)
    grid = mission.grid
    assert block_size(grid) == 3
    model = WorldModel(grid, mission.pipeline)
    model.blocked.add_box((9, 0, 0), (11, 299, 19))  # three cells thick: whole blocks
    assert search_path(grid, model, pipe_of(mission), 0, (2, 20, 17), 2).unreachable == 1
    for x in (9, 10, 11):  # a tunnel through it, not aligned with the blocks
        model.blocked.discard((x, 151, 10))
    assert search_path(grid, model, pipe_of(mission), 0, (2, 20, 17), 2).unreachable is None
    thin = WorldModel(grid, mission.pipeline)
    thin.blocked.add_box((11, 0, 0), (11, 299, 19))  # no block all blocked: not a proof
    assert search_path(grid, thin, pipe_of(mission), 0, (2, 20, 17), 2).unreachable is None


# ----------------------------------------------------------------- heuristic and planners
def small_pipeline_mdp(with_current: bool) -> tuple[Any, Any, int]:
    data = {
        "name": "small",
        "world": {"size": [12, 10, 6], "start": [1, 1, 0], "start_heading": "E"},
        "mission": {
            "type": "pipeline_tracking",
            "pipeline": [[3, 3, 5], [9, 3, 5], [9, 8, 5]],
        },
        "adapter": {"gamma": 0.95},
    }
    mission = mission_of(data)
    model = mission.new_world_model()
    model.blocked.add_box((6, 0, 2), (6, 6, 5))
    if with_current:
        cur = BelievedCurrent((-1, 0, 0), {(x, 3, z) for x in range(4, 9) for z in range(3, 6)})
        cur.record((5, 3, 5), True)
        cur.record((5, 3, 5), False)
        model.currents.append(cur)
    adapter = MissionAdapter(mission)
    vehicle = mission.new_vehicle()
    sensor = adapter.sensor_levels(vehicle)
    assert sensor is not None
    spec = mission.spec.mission
    assert isinstance(spec, PipelineMission)
    r = spec.rewards
    rewards = PipelineRewardSpec(r.entrance, r.completion, r.energy_per_wh)
    cache = PipelineModelCache(mission.grid, pipe_of(mission), rewards, mission.energy, 0.95, None)
    pm = cache.mdp(model, sensor, 0, vehicle.cell)
    K = 2 if with_current else 1
    h = pipeline_heuristic(pm, rewards, mission.energy, K)
    return pm, h, pm.encode(0, vehicle.cell, vehicle.heading)


@pytest.mark.parametrize("with_current", [False, True])
def test_the_heuristic_is_an_upper_bound_on_the_exact_values(with_current: bool) -> None:
    pm, h, s0 = small_pipeline_mdp(with_current)
    V = value_iteration(pm.mdp, epsilon=1e-9, variant="symmetric-gauss-seidel").V
    assert np.all(h >= V - 1e-6), float((V - h).max())
    assert h[pm.done] == 0.0
    # far tighter than the bound of the rewards alone, max(0, R_max) / (1 - gamma)
    r_max = float(pm.mdp.reward.max())
    assert V[s0] <= h[s0] < 0.05 * r_max / (1 - pm.mdp.gamma)


@pytest.mark.parametrize("with_current", [False, True])
@pytest.mark.parametrize("planner", ["lrtdp", "lao_star"])
def test_goal_directed_planners_match_value_iteration_on_the_pipeline_mdp(
    with_current: bool, planner: str
) -> None:
    pm, h, s0 = small_pipeline_mdp(with_current)
    V = value_iteration(pm.mdp, epsilon=1e-9, variant="symmetric-gauss-seidel").V
    run = lrtdp if planner == "lrtdp" else lao_star
    res = run(pm.mdp, s0, h, epsilon=1e-6)
    assert res.converged
    assert res.V[s0] == pytest.approx(V[s0], abs=1e-4)
    assert res.states_touched < pm.mdp.n_states
    plan = rollout(pm.mdp, res.policy, s0, 400)
    ref = rollout(pm.mdp, np.argmax(pm.mdp.q_values(V), axis=1), s0, 400)
    assert plan is not None and ref is not None
    assert len(plan) == len(ref)


def test_a_time_limited_lrtdp_run_within_its_limit_equals_an_unlimited_one() -> None:
    pm, h, s0 = small_pipeline_mdp(True)
    free = lrtdp(pm.mdp, s0, h, epsilon=1e-6, seed=3)
    timed = lrtdp(pm.mdp, s0, h, epsilon=1e-6, seed=3, time_limit_s=3600.0)
    assert np.array_equal(free.V, timed.V) and free.iterations == timed.iterations
    assert timed.stopped_by == "converged"
    cut = lrtdp(pm.mdp, s0, h, epsilon=1e-6, seed=3, time_limit_s=0.0)
    assert cut.stopped_by in ("time_limit", "converged")
    lao = lao_star(pm.mdp, s0, h, epsilon=1e-6)
    lao_timed = lao_star(pm.mdp, s0, h, epsilon=1e-6, time_limit_s=3600.0)
    assert np.array_equal(lao.V, lao_timed.V) and lao.iterations == lao_timed.iterations


def test_an_unknown_algorithm_is_refused_naming_the_field() -> None:
    with pytest.raises((AuvplanError, ValueError), match="algorithm"):
        MissionFile.model_validate(wall_data(algorithm="a_star"))
    assert MissionFile.model_validate(wall_data(algorithm="lao_star")).adapter.algorithm == (
        "lao_star"
    )


def test_widening_stops_at_the_memory_limit_and_names_it() -> None:
    data = wall_data(memory_limit_mb=20)  # the box fits (~15 MB), the widened one not
    data["world"]["size"] = [60, 40, 20]
    data["mission"]["pipeline"] = [[5, 20, 18], [55, 20, 18]]
    mission = mission_of(data)
    vehicle = mission.new_vehicle()  # at the start: the approach and the whole leg
    result = MissionAdapter(mission).replan_pipeline(felt_wall(mission), vehicle, 0, "test", 0)
    assert result.plan is None and not result.record.feasible
    assert "widest planning region within adapter.memory_limit_mb = 20" in result.reason


def test_a_current_across_the_whole_world_has_no_plan_even_on_the_whole_map() -> None:
    mission = mission_of(wall_data())
    model = mission.new_world_model()
    cells = {(x, y, z) for x in range(15, 21) for y in range(40) for z in range(20)}
    cur = BelievedCurrent((-1, 0, 0), cells)  # full strength, shore to shore, top to bottom
    cur.record((15, 20, 18), True)
    model.currents.append(cur)
    vehicle = mission.new_vehicle()
    vehicle.cell, vehicle.heading = (12, 20, 18), 0
    result = MissionAdapter(mission).replan_pipeline(model, vehicle, 1, "test", 0)
    assert result.plan is None
    assert result.reason.endswith("even on the whole map"), result.reason
