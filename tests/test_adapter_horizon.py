"""The receding horizon (``adapter.horizon``, adapter/horizon.py): a long route planned one
stretch at a time along the coarse search's path, each plan ending with planAhead, and the
whole-route planner as its fallback."""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest

from auvplan.adapter.adapter import MissionAdapter, rollout, solve
from auvplan.adapter.horizon import (
    AUTO_HORIZON,
    AUTO_MAP_CELLS,
    exit_values,
    horizon_cells,
    stretch_boxes,
    stretch_region,
)
from auvplan.adapter.search import block_size, search_path
from auvplan.errors import AuvplanError
from auvplan.mission.mission import bundled_scenarios, load_mission
from auvplan.mission.primitives.plan_ahead import PlanAhead
from auvplan.mission.schema import parse_mission
from auvplan.sim.runner import run_mission
from auvplan.vehicle import Mode
from auvplan.world.grid import Grid
from test_adapter_scale import mission_of, wall_data


def still_water(**adapter: Any) -> dict[str, Any]:
    data = wall_data(**adapter)
    data["currents"] = []
    return data


def first_plan(data: dict[str, Any]) -> Any:
    mission = mission_of(data)
    adapter = MissionAdapter(mission)
    vehicle = mission.new_vehicle()
    vehicle.mode = Mode.RUNNING
    return adapter.replan_pipeline(mission.new_world_model(), vehicle, 0, "initial plan", 0)


def test_a_long_route_is_planned_one_stretch_at_a_time_ending_with_plan_ahead() -> None:
    whole, ahead = first_plan(still_water()), first_plan(still_water(horizon=16))
    assert whole.plan is not None and ahead.plan is not None
    assert whole.plan.primitives[-1].name == "surface"
    assert isinstance(ahead.plan.primitives[-1], PlanAhead)
    assert ahead.record.region.startswith("horizon: stretch to")
    assert ahead.record.n_states < whole.record.n_states
    assert 16 <= ahead.plan.n_steps < whole.plan.n_steps
    # in still water the stretch is the start of the whole route: the same first steps
    steps = lambda r: [s for p in r.plan.primitives for s in (p.steps or [])]  # noqa: E731
    assert steps(ahead)[:10] == steps(whole)[:10]


def test_a_short_rest_of_the_route_is_planned_to_the_end() -> None:
    result = first_plan(still_water(horizon=100))
    assert result.plan is not None and result.plan.primitives[-1].name == "surface"
    assert result.record.region.startswith("horizon: rest of the route")


@pytest.fixture(scope="module")
def whole_route_round_the_wall() -> Any:
    return run_mission(mission_of(wall_data()))


@pytest.mark.parametrize("algorithm", ["value_iteration", "lao_star"])
def test_the_mission_round_the_wall_completes_stretch_by_stretch(
    algorithm: str, whole_route_round_the_wall: Any
) -> None:
    """As the whole-route planner does, for no more energy and the same inspection (the
    part of the leg under the counter-flow cannot be tracked by either)."""
    log = run_mission(mission_of(wall_data(horizon=16, algorithm=algorithm)))
    assert log.outcome == "completed", log.reason
    regions = [r.region for r in log.adapter_calls]
    assert sum(r.startswith("horizon: stretch") for r in regions) >= 3
    assert all(r.feasible for r in log.adapter_calls)
    whole = whole_route_round_the_wall
    assert whole.outcome == "completed"
    assert log.pipeline["inspected_fraction"] >= whole.pipeline["inspected_fraction"]
    assert log.energy_used_wh <= whole.energy_used_wh


def test_in_still_water_the_stretches_cost_what_the_whole_route_costs() -> None:
    whole = run_mission(mission_of(still_water()))
    ahead = run_mission(mission_of(still_water(horizon=16)))
    assert whole.outcome == ahead.outcome == "completed"
    assert ahead.energy_used_wh <= 1.02 * whole.energy_used_wh
    causes = [r.cause for r in ahead.adapter_calls[1:]]
    assert causes and all("planAhead" in c for c in causes), "replans only at the stretch ends"


def test_the_exit_value_keeps_a_stretch_of_a_leg_from_hovering_past_its_waypoint() -> None:
    """Without the exit value the progress reward stops at the waypoint, and the best plan
    of the stretch tracks past it and hovers at its box's edge: no plan ends."""
    mission = mission_of(still_water(horizon=16))
    adapter = MissionAdapter(mission)
    model = mission.new_world_model()
    sensor = adapter.sensor_levels(mission.new_vehicle())
    assert sensor is not None and mission.pipeline is not None
    cache = adapter._pipeline_cache()
    cell, phase = (8, 20, 18), 1  # on the leg, 27 cells from its end
    found = search_path(mission.grid, model, mission.pipeline, phase, cell, sensor.view)
    bound = exit_values(mission.pipeline, sensor, cache.rewards, cache.energy, cache.gamma, 1)
    boxes, cut = stretch_boxes(
        mission.grid, mission.pipeline, phase, cell, 7, found, 16, model.blocked, bound
    )
    assert cut and boxes[-1].goal is not None and boxes[-1].exit_value > 0
    assert boxes[-1].goal == (24, 20, 18), "16 cells along the leg"
    reached = {}
    for name, bxs in (("with", boxes), ("without", [replace(b, exit_value=0.0) for b in boxes])):
        pm = cache.mdp(model, sensor, phase, cell, bxs)
        sol = solve(pm.mdp, adapter.spec, 0, 0)
        reached[name] = rollout(pm.mdp, sol.policy, pm.encode(phase, cell, 1), 400) is not None
    assert reached == {"with": True, "without": False}
    assert stretch_region(boxes, 7, 1, adapter.spec, cut).ahead


def test_where_no_plan_exists_the_horizon_says_so_at_once() -> None:
    data = still_water(horizon=16)
    data["world"]["obstacles"] = [{"lo": [10, 0, 0], "hi": [10, 39, 19]}]  # shore to shore
    log = run_mission(mission_of(data))
    assert log.outcome == "aborted"
    assert "no plan exists" in log.reason and "no path" in log.reason, log.reason
    assert log.adapter_calls[0].n_states == 0, "proved by the coarse search alone"


def test_without_the_replanner_the_whole_route_is_planned_at_once() -> None:
    """Nothing would plan a next stretch, so the one plan covers the route, to the end."""
    log = run_mission(mission_of(still_water(horizon=16)), replan=False)
    assert log.outcome == "completed", log.reason
    assert len(log.adapter_calls) == 1
    assert not log.adapter_calls[0].region.startswith("horizon"), log.adapter_calls[0].region


def test_an_operators_plan_ending_with_plan_ahead_needs_the_replanner() -> None:
    data = still_water(horizon=16)
    data["plan"] = [{"primitive": "initializeVehicle"}, {"primitive": "planAhead"}]
    log = run_mission(mission_of(data), replan=False)
    assert log.outcome == "failed"
    assert "planAhead" in log.reason and "no replanner" in log.reason, log.reason
    assert log.trajectory[-1][2] == 0


@pytest.mark.parametrize("name", sorted(n for n in bundled_scenarios() if "pipeline" in n))
def test_the_bundled_scenarios_plan_the_whole_route(name: str) -> None:
    """``horizon: auto`` (the default) is off on maps under AUTO_MAP_CELLS cells."""
    mission = load_mission(name)
    assert mission.spec.adapter.horizon == "auto"
    assert horizon_cells("auto", mission.grid) is None


def test_auto_horizon_on_a_map_of_a_quarter_million_cells() -> None:
    big = Grid(100, 50, 50)
    assert big.n_cells == AUTO_MAP_CELLS
    assert horizon_cells("auto", big) == AUTO_HORIZON
    assert horizon_cells("auto", Grid(100, 50, 49)) is None
    assert horizon_cells(None, big) is None and horizon_cells(24, Grid(5, 5, 5)) == 24


@pytest.mark.parametrize("value", [0, 7, 100_001, 1.5, "far"])
def test_a_horizon_out_of_range_is_refused_naming_the_field(value: object) -> None:
    data = still_water(horizon=value)
    with pytest.raises(AuvplanError, match=r"adapter\.horizon"):
        parse_mission(data, "test.yaml")


def test_a_stretch_without_a_way_through_gives_way_to_the_whole_route() -> None:
    """A wall one cell thick, charted, with one gap far from the leg: at blocks of 2 cells
    the coarse search sees it open everywhere (no block is all blocked) and leads the
    stretch straight into it; that stretch has no plan, and the whole route, widened,
    finds the gap."""
    data = still_water(horizon=16, gamma=0.999, max_plan_steps=5000)
    data["world"] = {"size": [60, 60, 40], "start": [2, 30, 37], "start_heading": "E"}
    data["mission"]["pipeline"] = [[5, 30, 38], [55, 30, 38]]
    data["mission"]["rewards"] = {"completion": 1000.0}
    data["world"]["obstacles"] = [  # x = 21, but for the gap y 18..19, z 36..39
        {"lo": [21, 20, 0], "hi": [21, 59, 39]},
        {"lo": [21, 0, 0], "hi": [21, 19, 35]},
        {"lo": [21, 0, 36], "hi": [21, 17, 39]},
    ]
    data["max_steps"] = 1500
    mission = mission_of(data)
    assert block_size(mission.grid) == 2
    log = run_mission(mission)
    assert log.outcome == "completed", log.reason
    regions = [r.region for r in log.adapter_calls]
    assert any(r.startswith("horizon: stretch") for r in regions)
    assert any(r.startswith("widened") for r in regions), "the fallback planned the route"
    through = [c for c in log.trajectory if c[0] == 21]
    assert through and all(18 <= c[1] <= 19 and c[2] >= 36 for c in through), "by the gap"
