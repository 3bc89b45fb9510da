"""Bounded work: time limits in the engine, time and memory budgets in the adapter, and
worlds up to 500^3 with large obstacles in bounded memory.

No assertion here is on speed: a time limit is checked functionally (a problem that needs
far longer than its limit comes back within a generous bound, flagged), the chunking rule
against a fake clock, and memory against an estimate or a generous ceiling of the peak
resident memory of a fresh process.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.budget import planning_region
from auvplan.adapter.pipeline import (
    PipelineModelCache,
    PipelineRewardSpec,
    SensorLevels,
    corridor_waypoints,
)
from auvplan.mdp import (
    MDPError,
    TabularMDP,
    _budget,
    dyna_q,
    policy_iteration,
    prioritized_sweeping,
    q_learning,
    relative_value_iteration,
    sarsa,
    td0,
    value_iteration,
)
from auvplan.mission.mission import Mission
from auvplan.mission.schema import MissionFile, PipelineMission
from auvplan.world.grid import BoxCells, Grid, box_cells, chebyshev
from auvplan.world.model import WorldModel
from auvplan.world.objects import Obstacle
from auvplan.world.occupancy import Occupancy
from auvplan.world.perception import ImagingSonar
from auvplan.world.truth import WorldTruth

CAMERA = SensorLevels("camera", (1.0, 0.5, 0.25), -2.0)
GENEROUS_S = 30.0  # a "returns promptly" bound far above any limit used here
GB = 1 << 30


# =========================================================================== models
def cube(n: int, gamma: float, slip: float = 0.0) -> TabularMDP:
    """An n^3 grid, six moves (a move off the grid stays), -1 a move, +10 into the goal at
    the far corner (terminal); with `slip` the four perpendicular moves share it (K = 5)."""
    S = n**3
    idx = np.arange(S)
    xyz = np.stack(np.unravel_index(idx, (n, n, n)), axis=1)
    moves = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    to = np.clip(xyz[:, None, :] + moves[None], 0, n - 1)
    nxt = np.ravel_multi_index((to[..., 0], to[..., 1], to[..., 2]), (n, n, n))  # (S, 6)
    goal = S - 1
    terminal = idx == goal
    if slip == 0.0:
        reward = -1.0 + 10.0 * (nxt == goal)
        return TabularMDP.deterministic(nxt, reward, gamma, terminal)
    perp = [[2, 3, 4, 5], [2, 3, 4, 5], [0, 1, 4, 5], [0, 1, 4, 5], [0, 1, 2, 3], [0, 1, 2, 3]]
    ns = np.stack([nxt] + [nxt[:, [perp[a][j] for a in range(6)]] for j in range(4)], axis=2)
    pr = np.broadcast_to(np.array([1 - slip] + [slip / 4] * 4), ns.shape).copy()
    reward = (pr * (-1.0 + 10.0 * (ns == goal))).sum(axis=2)
    return TabularMDP(ns, pr, reward, gamma, terminal)


@pytest.fixture(scope="module")
def small() -> TabularMDP:
    return cube(8, 0.95, slip=0.2)


@pytest.fixture(scope="module")
def big() -> TabularMDP:
    """Needs minutes to converge: 64,000 states, K = 5, gamma within 1e-6 of 1."""
    return cube(40, 1.0 - 1e-6, slip=0.1)


@pytest.fixture
def one_unit_chunks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every chunk after the first is one unit (the most chunk boundaries possible)."""
    monkeypatch.setattr(_budget, "CHUNK_FRACTION", 1e-12)


# =========================================================================== engine: same results
PLANNERS: dict[str, Any] = {
    "vi jacobi": lambda m, **k: value_iteration(m, epsilon=1e-9, **k),
    "vi gauss-seidel": lambda m, **k: value_iteration(m, epsilon=1e-9, variant="gauss-seidel", **k),
    "vi symmetric": lambda m, **k: value_iteration(
        m, epsilon=1e-9, variant="symmetric-gauss-seidel", V0="lower-bound", **k
    ),
    "vi parallel": lambda m, **k: value_iteration(m, epsilon=1e-9, parallel=True, **k),
    "pi exact": lambda m, **k: policy_iteration(m, **k),
    "pi modified": lambda m, **k: policy_iteration(m, evaluation="modified", epsilon=1e-9, **k),
    "prioritized sweeping": lambda m, **k: prioritized_sweeping(m, epsilon=1e-9, **k),
    "relative vi": lambda m, **k: relative_value_iteration(m, epsilon=1e-9, **k),
}


@pytest.mark.parametrize("name", sorted(PLANNERS))
@pytest.mark.parametrize("deterministic", [True, False])
def test_a_planner_within_its_limit_returns_the_unlimited_result_bit_for_bit(
    one_unit_chunks: None, small: TabularMDP, name: str, deterministic: bool
) -> None:
    mdp = cube(8, 0.95) if deterministic else small
    plan = PLANNERS[name]
    free = plan(mdp)
    limited = plan(mdp, time_limit_s=600.0)
    np.testing.assert_array_equal(free.V, limited.V)
    np.testing.assert_array_equal(free.policy, limited.policy)
    assert free.iterations == limited.iterations
    assert free.converged and limited.converged
    assert free.stopped_by == limited.stopped_by == "converged"


LEARNERS: dict[str, Any] = {
    "q_learning": lambda m, **k: q_learning(m, **k),
    "sarsa": lambda m, **k: sarsa(m, **k),
    "dyna_q": lambda m, **k: dyna_q(m, planning_steps=3, **k),
    "td0": lambda m, **k: td0(m, np.zeros(m.n_states, dtype=int), alpha=0.1, **k),
}


def _learned(res: Any) -> np.ndarray:
    return res.Q if hasattr(res, "Q") else res.V


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_a_learner_within_its_limit_is_bit_identical_to_an_unlimited_run(
    one_unit_chunks: None, small: TabularMDP, name: str
) -> None:
    learn = LEARNERS[name]
    kw = {"n_steps": 40_000, "seed": 11, "max_episode_steps": 60}
    calls: list[int] = []
    free = learn(small, **kw)
    limited = learn(small, time_limit_s=600.0, progress=calls.append, **kw)
    np.testing.assert_array_equal(_learned(free), _learned(limited))
    np.testing.assert_array_equal(free.episode_returns, limited.episode_returns)
    assert free.steps == limited.steps == 40_000
    assert free.stopped_by == limited.stopped_by == "n_steps"
    assert calls == [40_000]  # below PROGRESS_CHUNK: one call, at the end, chunks or not


# =========================================================================== engine: stops
def _timed(call: Any) -> tuple[Any, float]:
    t = time.perf_counter()
    out = call()
    return out, time.perf_counter() - t


@pytest.mark.parametrize(
    "name",
    ["vi jacobi", "vi symmetric", "pi modified", "prioritized sweeping", "relative vi"],
)
def test_a_planner_stops_at_its_limit_on_a_problem_too_big_for_it(
    big: TabularMDP, name: str
) -> None:
    plan = PLANNERS[name]
    res, seconds = _timed(lambda: plan(big, time_limit_s=0.05))
    assert seconds < GENEROUS_S
    assert not res.converged and res.stopped_by == "time_limit"
    assert res.iterations >= 1 and np.isfinite(res.V).all()
    assert res.policy.shape == (big.n_states,)


def test_policy_iteration_exact_stops_at_its_limit() -> None:
    mdp = cube(20, 1.0 - 1e-6, slip=0.1)  # every exact evaluation is an 8,000-state LU solve
    res, seconds = _timed(lambda: policy_iteration(mdp, time_limit_s=0.01))
    assert seconds < GENEROUS_S
    assert res.iterations == 1 and res.stopped_by == "time_limit" and not res.converged


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_a_learner_stops_at_its_limit_long_before_its_steps(big: TabularMDP, name: str) -> None:
    n = 10**12  # Dyna-Q's model for this many steps would be 12 TB: it must grow instead
    res, seconds = _timed(lambda: LEARNERS[name](big, n_steps=n, seed=0, time_limit_s=0.05))
    assert seconds < GENEROUS_S
    assert 0 < res.steps < n and res.stopped_by == "time_limit"
    assert np.isfinite(_learned(res)).all()
    if hasattr(res, "planning_updates"):
        assert res.planning_updates == res.steps * (3 if name == "dyna_q" else 0)


class _Env:
    """A Gymnasium-style chain: state s, action 1 moves right (the end terminates)."""

    class _Space:
        def __init__(self, n: int) -> None:
            self.n = n

    def __init__(self) -> None:
        self.observation_space, self.action_space = self._Space(50), self._Space(2)
        self.s = 0

    def reset(self, seed: int | None = None) -> tuple[int, dict[str, Any]]:
        self.s = 0
        return 0, {}

    def step(self, a: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        self.s = min(self.s + a, 49)
        return self.s, -1.0, self.s == 49, False, {}


def test_a_learner_on_an_environment_stops_at_its_limit_or_matches_an_unlimited_run() -> None:
    free = q_learning(_Env(), n_steps=3_000, gamma=0.9, seed=4)
    within = q_learning(_Env(), n_steps=3_000, gamma=0.9, seed=4, time_limit_s=600.0)
    np.testing.assert_array_equal(free.Q, within.Q)
    stopped = dyna_q(_Env(), n_steps=10**12, gamma=0.9, seed=4, time_limit_s=0.05)
    assert 0 < stopped.steps < 10**12 and stopped.stopped_by == "time_limit"


class FakeClock:
    """time.perf_counter for auvplan.mdp._budget: each work unit advances it by `unit`."""

    def __init__(self, unit: float) -> None:
        self.now, self.unit = 0.0, unit

    def perf_counter(self) -> float:
        return self.now


def test_chunks_take_a_few_percent_of_the_limit_and_end_before_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    clock = FakeClock(0.001)
    monkeypatch.setattr(_budget, "time", clock)
    chunks: list[int] = []

    def work(n: int) -> tuple[int, bool]:
        chunks.append(n)
        clock.now += n * clock.unit
        return n, False

    budget = _budget.Budget(1.0)
    done, finished, timed = _budget.run_chunked(work, 10**9, budget, first=1, tail=2.0)
    assert timed and not finished
    assert chunks[0] == 1 and max(chunks) <= 20  # 2 % of 1 s at 1 ms a unit
    assert clock.now <= 1.0 - 2 * clock.unit + 1e-12, "ends before the limit, keeps the tail"
    assert done == sum(chunks) >= 990


def test_without_a_limit_the_work_runs_in_one_call() -> None:
    chunks: list[int] = []

    def work(n: int) -> tuple[int, bool]:
        chunks.append(n)
        return n, True

    assert _budget.run_chunked(work, 1234, _budget.Budget(None)) == (1234, True, False)
    assert chunks == [1234]


@pytest.mark.parametrize("bad", [-1.0, float("nan"), float("inf"), "1", True])
def test_a_bad_time_limit_names_the_parameter(small: TabularMDP, bad: Any) -> None:
    with pytest.raises(MDPError, match="time_limit_s"):
        value_iteration(small, time_limit_s=bad)
    with pytest.raises(MDPError, match="time_limit_s"):
        q_learning(small, n_steps=10, seed=0, time_limit_s=bad)


# =========================================================================== occupancy
GRID = Grid(7, 5, 6)
cells_st = st.tuples(st.integers(-1, 7), st.integers(-1, 5), st.integers(-1, 6))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.lists(cells_st, max_size=8)), max_size=12))
def test_occupancy_behaves_like_a_set_of_the_grid_cells(ops: list[Any]) -> None:
    occ, ref = Occupancy(GRID.shape), set[tuple[int, int, int]]()
    for add, cells in ops:
        inside = {c for c in cells if GRID.contains(c)}
        if add:
            assert occ.update(cells) == len(inside - ref)
            ref |= inside
        else:
            for c in cells:
                occ.discard(c)
            ref -= set(cells)
    assert len(occ) == len(ref) and bool(occ) == bool(ref)
    assert list(occ) == sorted(ref) and occ == ref
    probe = {(x, y, z) for x in range(-1, 8) for y in range(2) for z in range(3)}
    assert {c for c in probe if c in occ} == probe & ref
    assert probe - occ == probe - ref and occ & probe == ref & probe
    assert (occ | probe) == (ref | probe)
    for center in [(0, 0, 0), (3, 2, 3), (6, 4, 5)]:
        near = {c for c in ref if chebyshev(center, c) <= 2}
        assert occ.cells_within(center, 2) == near
        assert occ.any_within(center, 2) == bool(near)
    assert np.array_equal(GRID.occupancy(occ), GRID.occupancy(ref))


def test_an_obstacle_box_fills_as_a_slice_and_stays_lazy() -> None:
    ob = Obstacle((1, 2, 3), (40, 30, 20))
    assert isinstance(ob.cells, BoxCells) and len(ob.cells) == 40 * 29 * 18
    small_box = BoxCells((1, 1, 1), (2, 3, 2))
    assert list(small_box) == box_cells((1, 1, 1), (2, 3, 2))
    assert small_box[-1] == (2, 3, 2) and small_box[1:3] == box_cells((1, 1, 1), (2, 3, 2))[1:3]
    assert (2, 2, 2) in small_box and (3, 2, 2) not in small_box
    occ = Occupancy((50, 50, 50))
    assert occ.add_box(ob.lo, ob.hi, keep_free=(5, 5, 5)) == len(ob.cells) - 1
    assert (5, 5, 5) not in occ and (6, 5, 5) in occ
    assert occ.update(ob.cells) == 1  # a BoxCells goes in as the same slice


def test_truth_and_model_convert_sets_and_keep_the_set_api() -> None:
    grid = Grid(12, 12, 12)
    truth = WorldTruth(grid, obstacles=[Obstacle((2, 2, 2), (4, 4, 4))])
    assert isinstance(truth.blocked, Occupancy) and len(truth.blocked) == 27
    truth.add_obstacle(Obstacle((6, 6, 6), (7, 7, 7)), keep_free=(6, 6, 6))
    assert len(truth.blocked) == 34 and (6, 6, 6) not in truth.blocked
    model = WorldModel(grid, blocked={(1, 1, 1)})
    assert isinstance(model.blocked, Occupancy) and (1, 1, 1) in model.blocked
    assert model.add_blocked({(1, 1, 1)}) is False and model.version == 0
    assert model.add_blocked([(1, 1, 2), (1, 1, 2)]) is True and model.version == 1
    model.blocked = set(truth.blocked)  # what the Gymnasium environment does
    assert isinstance(model.blocked, Occupancy) and model.blocked == truth.blocked
    sonar = ImagingSonar(3)
    as_set = set(truth.blocked)
    for cell in [(0, 0, 0), (5, 5, 5), (11, 11, 11)]:
        assert sonar.detect(cell, truth.blocked) == sonar.detect(cell, as_set)
        assert model.near_blocked(cell, 2) == any(chebyshev(cell, b) <= 2 for b in as_set)


def test_current_fields_of_a_box_and_at_cells_match_the_whole_grid() -> None:
    grid = Grid(9, 8, 7)
    model = WorldModel(grid, current_spread=2)
    model.feel_current((3, 3, 3), (3, 3, 3), (1, 0, 0))
    model.feel_current((6, 5, 2), (6, 5, 2), (0, 1, 0))
    model.feel_current((4, 3, 3), (5, 3, 3), None)
    d_all, s_all = model.current_fields()
    lo, hi = (2, 1, 1), (7, 6, 4)
    d_box, s_box = model.current_fields(lo, hi)
    inside = [grid.cell_index(np.array(c)) for c in BoxCells(lo, hi)]
    np.testing.assert_array_equal(d_box, d_all[inside])
    np.testing.assert_array_equal(s_box, s_all[inside])
    cells = np.array([[3, 3, 3], [0, 0, 0], [6, 6, 2], [8, 7, 6]])
    d_at, s_at = model.currents_at(cells)
    np.testing.assert_array_equal(d_at, d_all[grid.cell_index(cells)])
    np.testing.assert_array_equal(s_at, s_all[grid.cell_index(cells)])


# =========================================================================== adapter
def pipeline_data(size: list[int], pipeline: list[list[int]], **adapter: Any) -> dict[str, Any]:
    return {
        "name": "budget test",
        "world": {"size": size, "start": [2, 2, 0], "start_heading": "E"},
        "mission": {"type": "pipeline_tracking", "pipeline": pipeline},
        "adapter": adapter,
    }


def replan(data: dict[str, Any], model: WorldModel | None = None) -> Any:
    mission = Mission(MissionFile.model_validate(data), "test")
    model = model or mission.new_world_model()
    adapter = MissionAdapter(mission)
    return adapter.replan_pipeline(model, mission.new_vehicle(), 0, "initial plan", 0)


def test_the_bundled_defaults_fit_both_budgets() -> None:
    from auvplan.mission.mission import load_mission
    from auvplan.sim.runner import run_mission

    log = run_mission(load_mission("pipeline-current"))
    assert log.outcome == "completed"
    assert all(not r.budget_ran_out and r.region == "" for r in log.adapter_calls)


def test_a_tiny_time_budget_on_a_big_world_gives_a_plan_or_says_the_budget_ran_out() -> None:
    data = pipeline_data(  # the whole route: the receding horizon's stretch takes less
        [200, 200, 60],
        [[100, 100, 55], [140, 100, 55]],
        time_budget_s=0.05,
        memory_limit_mb=256,
        horizon=None,
    )
    result, seconds = _timed(lambda: replan(data))
    assert seconds < GENEROUS_S
    assert result.record.budget_ran_out
    if result.plan is None:
        assert "time budget of 0.05 s" in result.reason
        assert "adapter.time_budget_s" in result.reason
        assert not result.record.feasible


def test_a_model_too_big_for_even_the_smallest_region_is_refused() -> None:
    """The whole route (horizon: null); the receding horizon (auto, on this map) plans its
    first stretch within the same limit."""
    pipe = [[250, 250, 55], [400, 250, 55]]
    data = pipeline_data([500, 500, 100], pipe, memory_limit_mb=16, horizon=None)
    result, seconds = _timed(lambda: replan(data))
    assert seconds < GENEROUS_S
    assert result.plan is None and not result.record.feasible
    assert "adapter.memory_limit_mb = 16" in result.reason
    assert "adapter.planning_margin" in result.reason
    ahead = replan(pipeline_data([500, 500, 100], pipe, memory_limit_mb=16))
    assert ahead.plan is not None and ahead.plan.primitives[-1].name == "planAhead"
    assert ahead.record.region.startswith("horizon: stretch"), ahead.record.region


def test_a_model_over_the_memory_limit_is_planned_in_a_corridor_to_the_entrance() -> None:
    pipe = [[40, 40, 25], [52, 40, 25]]
    free = replan(pipeline_data([60, 60, 30], pipe))
    shrunk = replan(pipeline_data([60, 60, 30], pipe, memory_limit_mb=16))
    assert free.plan is not None and free.record.region == ""
    assert shrunk.plan is not None and "corridor" in shrunk.record.region
    assert shrunk.record.n_states < free.record.n_states / 4
    cells = [s.cell for p in shrunk.plan.primitives for s in (p.steps or [])]
    pieces = int(shrunk.record.region.split("corridor of ")[1].split()[0])
    for waypoint in corridor_waypoints((2, 2, 0), (40, 40, 25), pieces)[1:]:
        assert waypoint in cells, "the plan passes through every corridor waypoint"
    mission = Mission(MissionFile.model_validate(pipeline_data([60, 60, 30], pipe)), "t")
    energy = [MissionAdapter(mission)._plan_energy(mission.new_world_model(),
                                                   mission.new_vehicle(), _steps(r.plan))
              for r in (free, shrunk)]
    assert energy[1] <= 1.05 * energy[0], "a corridor costs a few turns at most"


def _steps(plan: Any) -> list[Any]:
    return [s for p in plan.primitives for s in (p.steps or [])]


def test_a_patched_corridor_model_equals_a_fresh_build() -> None:
    data = pipeline_data([40, 40, 20], [[30, 30, 15], [36, 30, 15]], memory_limit_mb=16)
    mission = Mission(MissionFile.model_validate(data), "t")
    model = mission.new_world_model()
    task = mission.spec.mission
    assert isinstance(task, PipelineMission)
    r = task.rewards
    rewards = PipelineRewardSpec(r.entrance, r.completion, r.energy_per_wh)
    spec = mission.spec.adapter
    region, _ = planning_region(
        mission.grid, mission.pipeline, 0, (2, 2, 0), CAMERA, model.blocked, 2, spec  # type: ignore[arg-type]
    )
    assert region is not None and region.pieces > 1
    args = (mission.grid, mission.pipeline, rewards, mission.energy, 0.98, 6)
    cache = PipelineModelCache(*args)  # type: ignore[arg-type]
    model.feel_current((10, 10, 5), (10, 10, 5), (1, 0, 0))
    first = cache.mdp(model, CAMERA, 0, (2, 2, 0), region.boxes)
    model.feel_current((11, 10, 5), (11, 10, 5), (1, 0, 0))
    model.add_blocked({(15, 14, 8), (15, 15, 8)})
    patched = cache.mdp(model, CAMERA, 0, (2, 2, 0), region.boxes)
    assert patched is first and 0 < cache.rows_rebuilt < patched.mdp.n_states // 2
    fresh = PipelineModelCache(*args).mdp(model, CAMERA, 0, (2, 2, 0), region.boxes)  # type: ignore[arg-type]
    np.testing.assert_array_equal(patched.mdp.next_state, fresh.mdp.next_state)
    np.testing.assert_array_equal(patched.mdp.prob, fresh.mdp.prob)
    np.testing.assert_array_equal(patched.mdp.reward, fresh.mdp.reward)
    for s in range(0, fresh.mdp.n_states - 1, 997):
        phase, cell, _ = fresh.decode(s)  # type: ignore[misc]
        box = next(b for b in reversed(fresh.boxes) if s >= b.offset)
        assert box.local_index(np.asarray(cell)) >= 0 and phase == box.phase


# =========================================================================== 500^3, bounded memory
def _child(code: str, *args: str) -> dict[str, Any]:
    """Run `code` in a fresh interpreter; its last line of output is a JSON object, to which
    the child's peak resident memory is added: its own address space's high-water mark
    (VmHWM; a vfork-spawned child's ru_maxrss would start from this test process's peak)."""
    wrapped = code + textwrap.dedent(
        """
        import resource as _r
        try:
            with open("/proc/self/status") as _f:
                _kb = next(int(x.split()[1]) for x in _f if x.startswith("VmHWM:"))
        except (OSError, StopIteration):
            _kb = _r.getrusage(_r.RUSAGE_SELF).ru_maxrss
        out["peak_rss"] = _kb * 1024
        print(json.dumps(out))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", wrapped, *args], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


BIG_WORLD = """
import json
from auvplan.adapter.adapter import MissionAdapter
from auvplan.adapter.budget import candidate_regions
from auvplan.mission.mission import Mission
from auvplan.mission.schema import MissionFile, PipelineMission
data = {
    "name": "middle",
    "world": {"size": [500, 500, 100], "start": [2, 2, 0], "start_heading": "E",
              "obstacles": [{"lo": [0, 0, 60], "hi": [499, 499, 99]}]},
    "mission": {"type": "pipeline_tracking", "pipeline": [[250, 250, 55], [320, 250, 55]]},
    "vehicle": {"battery_wh": 5000},
    "adapter": {"algorithm": "gauss_seidel", "gamma": 0.999, "time_budget_s": 3,
                "memory_limit_mb": 512, "max_plan_steps": 2000, "horizon": None},
}
# the whole route (the receding horizon would plan a stretch);
# the schema caps a file's obstacles at 200,000 cells; the world model does not need it
mission = Mission(MissionFile.model_validate(data), "middle")
model = mission.new_world_model()
adapter, vehicle = MissionAdapter(mission), mission.new_vehicle()
result = adapter.replan_pipeline(model, vehicle, 0, "initial plan", 0)
configured = next(candidate_regions(mission.grid, mission.pipeline, 0, vehicle.cell,
                                    adapter.sensor_levels(vehicle), model.blocked, 1,
                                    mission.spec.adapter))
out = {"blocked": len(model.blocked), "plan": result.plan is not None,
       "reason": result.reason, "region": result.record.region,
       "out_of_time": result.record.budget_ran_out, "states": result.record.n_states,
       "unbounded_bytes": configured.bytes}
"""


def test_a_500_wide_world_with_a_huge_charted_obstacle_plans_in_bounded_memory() -> None:
    out = _child(BIG_WORLD)
    assert out["blocked"] == 500 * 500 * 40
    assert out["unbounded_bytes"] > 4 * GB, "the configured region would not have fitted"
    assert "corridor" in out["region"]
    assert out["plan"] or "adapter.time_budget_s" in out["reason"]
    assert out["peak_rss"] < 1.5 * GB


MISSION_500 = """\
name: cube 500
max_steps: 60
world:
  size: [500, 500, 500]
  start: [2, 2, 0]
  start_heading: E
  obstacles:
    - {lo: [100, 100, 400], hi: [199, 199, 409]}
mission:
  type: pipeline_tracking
  pipeline: [[12, 6, 8], [80, 6, 8]]
adapter:
  time_budget_s: 3
  memory_limit_mb: 256
events:
  - at_step: 5
    kind: obstacle_appears
    obstacle: {lo: [30, 0, 0], hi: [79, 49, 19]}
"""

RUN_500 = """
import json, sys
from auvplan.mission.mission import load_mission
from auvplan.sim.runner import run_mission
log = run_mission(load_mission(sys.argv[1]))
out = {"outcome": log.outcome, "steps": log.steps, "reason": log.reason,
       "obstacles": len(log.scene.obstacles) if log.scene else 0,
       "adapter_calls": len(log.adapter_calls)}
"""


def test_a_500_cubed_mission_runs_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "cube500.yaml"
    path.write_text(MISSION_500)  # loaded through the schema, as any mission file
    out = _child(RUN_500, str(path))
    assert 0 < out["steps"] <= 60 + 20, "max_steps, then the climb to the surface"
    assert out["adapter_calls"] >= 1 and out["outcome"] in ("completed", "aborted", "failed")
    assert out["obstacles"] == 100 * 100 * 10 + 50 * 50 * 20
    assert out["peak_rss"] < 1.5 * GB
