"""The mission adapter: world model + mission + vehicle state -> MDP -> policy -> plan.

This is the deliberative layer's replanner (thesis figure 4.4, "Replan"). It sees only the
vehicle's world model, never the simulator's truth. Each call is recorded (cause, step,
seconds, states, algorithm, plan length) so the executive can log it.

Every call is bounded. In time: ``adapter.time_budget_s`` covers the whole call (model
update, solve, plan extraction); the solver gets what is left of it as its
``time_limit_s``, and when it runs out the adapter uses the greedy policy of the values
reached if its rollout reaches the goal, or reports no plan, saying that the budget ran
out. In memory: the pipeline MDP is planned in the largest region whose estimated model
fits ``adapter.memory_limit_mb`` (see adapter/budget.py), or refused with a reason that
names the settings.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvplan.adapter.budget import MB, Region, planning_region, region_of, widening_regions
from auvplan.adapter.heuristic import pipeline_heuristic
from auvplan.adapter.horizon import exit_values, horizon_cells, stretch_boxes, stretch_region
from auvplan.adapter.pipeline import (
    PipelineMDP,
    PipelineModelCache,
    PipelineRewardSpec,
    SensorLevels,
    effective_margin,
    move_energy,
)
from auvplan.adapter.record import ReplanRecord
from auvplan.adapter.search import SearchResult, reaches, search_path
from auvplan.adapter.whale import WhalePolicies, WhalePolicy, WhaleRewardSpec
from auvplan.mdp import (
    TabularMDP,
    lao_star,
    lrtdp,
    policy_iteration,
    prioritized_sweeping,
    value_iteration,
)
from auvplan.mdp._budget import TIME_LIMIT
from auvplan.mdp.learners import dyna_q, q_learning
from auvplan.mission.mission import Mission
from auvplan.mission.primitives import Plan, PlannedStep, Primitive, make_primitive
from auvplan.mission.schema import PipelineMission, WhaleMission
from auvplan.vehicle import VehicleState
from auvplan.world.grid import Cell, SimpleAction, action_effect
from auvplan.world.model import WorldModel
from auvplan.world.whale_course import SPEED_STEP, Course

PIPELINE_SENSORS = ("camera", "imaging_sonar")
LEARNERS = ("q_learning", "dyna_q")
GOAL_DIRECTED = ("lrtdp", "lao_star")
GS_START = "lower-bound"


@dataclass
class Solution:
    policy: NDArray[np.intp]
    V: NDArray[np.float64] | None
    iterations: int
    out_of_time: bool = False


@dataclass
class ReplanResult:
    """A new plan, or None with the reason no plan can still achieve the mission."""

    plan: Plan | None
    record: ReplanRecord
    reason: str = ""
    sensor: str | None = None


ProgressFactory = Callable[[str, int], Callable[[int], None]]
"""Given a label and a number of learning steps, a callback told the steps done so far."""


def solve(
    mdp: TabularMDP,
    spec: Any,
    start: int,
    seed: int,
    V0: Any = None,
    progress: Callable[[int], None] | None = None,
    time_limit_s: float | None = None,
    heuristic: NDArray[np.float64] | None = None,
    blocks: NDArray[np.int64] | None = None,
) -> Solution:
    """Solve with the configured algorithm of auvplan.mdp (adapter settings `spec`);
    `progress` receives the steps done by a learner (planners ignore it); `time_limit_s`
    bounds the solve (None: no bound), and ``out_of_time`` says it stopped the solver.

    The goal-directed planners (``lrtdp``, ``lao_star``) solve from `start` with the
    admissible `heuristic` (adapter/heuristic.py); their policy is -1 on the states they
    never reached. Without a heuristic (the whale MDP, whose policy is needed on every
    state) they are replaced by value iteration with symmetric Gauss-Seidel sweeps.

    `blocks` (the pipeline MDP's boxes, PipelineMDP.block_starts) lets ``value_iteration``
    solve the model block by block from the last before its sweeps of every state
    (mdp.value_iteration's `blocks`: the same stopping rule and bound)."""
    alg, t = spec.algorithm, time_limit_s
    if alg in GOAL_DIRECTED and heuristic is not None:
        if alg == "lrtdp":
            g = lrtdp(mdp, start, heuristic, epsilon=spec.epsilon, seed=seed, time_limit_s=t)
        else:
            g = lao_star(mdp, start, heuristic, epsilon=spec.epsilon, time_limit_s=t)
        return Solution(g.policy, g.V, g.iterations, g.stopped_by == TIME_LIMIT)
    if alg in ("value_iteration", "gauss_seidel", *GOAL_DIRECTED):
        kw: dict[str, Any] = {"V0": V0, "blocks": blocks}
        if alg != "value_iteration":  # symmetric sweeps, warm or from a lower bound of V*
            start_v = V0 if alg == "gauss_seidel" and V0 is not None else GS_START
            kw = {"variant": "symmetric-gauss-seidel", "V0": start_v}
        r = value_iteration(mdp, epsilon=spec.epsilon, max_iter=spec.max_iter, time_limit_s=t, **kw)
    elif alg == "policy_iteration":
        r = policy_iteration(mdp, max_iter=spec.max_iter, time_limit_s=t)
    elif alg == "prioritized_sweeping":
        r = prioritized_sweeping(mdp, epsilon=spec.epsilon, V0=V0, time_limit_s=t)
    else:
        return _learn(mdp, spec, start, seed, progress, t)
    return Solution(r.policy, r.V, r.iterations, r.stopped_by == TIME_LIMIT)


def _learn(
    mdp: TabularMDP,
    spec: Any,
    start: int,
    seed: int,
    progress: Callable[[int], None] | None,
    time_limit_s: float | None,
) -> Solution:
    alg = spec.algorithm
    learn = q_learning if alg == "q_learning" else dyna_q
    kwargs: dict[str, Any] = {"planning_steps": spec.planning_steps} if alg == "dyna_q" else {}
    lr = learn(
        mdp,
        n_steps=spec.learning_steps,
        alpha=0.5,
        epsilon=0.2,
        seed=seed,
        start=start,
        max_episode_steps=spec.max_plan_steps,
        progress=progress,
        time_limit_s=time_limit_s,
        **kwargs,
    )
    return Solution(lr.policy, lr.V, lr.steps, lr.stopped_by == TIME_LIMIT)


def warm_up(spec: Any) -> None:
    """Load (or compile) the solver's kernels on a two-state model before the mission, so
    just-in-time compilation never counts in a replan's latency."""
    for k in (1, 2):
        ns = np.zeros((2, 2, k), dtype=np.int32)
        ns[0, :, 0] = 1
        ns[1, :, :] = 1
        pr = np.full((2, 2, k), 1.0 / k)
        mdp = TabularMDP(ns, pr, np.array([[0.0, 1.0], [0.0, 0.0]]), 0.9, np.array([False, True]))
        solve(mdp, spec.model_copy(update={"learning_steps": 10}), 0, 0)
        if spec.algorithm in GOAL_DIRECTED:  # V* = (1, 0): h = (10, 0) is admissible
            solve(mdp, spec, 0, 0, heuristic=np.array([10.0, 0.0]))


class MissionAdapter:
    """Replans a mission from the world model with the algorithm of the mission file."""

    #: Widen a planning region that has no plan (adapter/budget.py). False gives the
    #: fixed-box adapter of before, which reported "no plan" whenever the way round lay
    #: outside the margin: a peer for benchmarks/large_worlds.py, not a mission setting.
    widening: bool = True

    def __init__(
        self,
        mission: Mission,
        seed: int = 0,
        learning_progress: ProgressFactory | None = None,
        replans: bool = True,
    ) -> None:
        """`replans`: whether the executive asks again after the initial plan (the run's
        replanner; off for the no-replanner baseline). Without it a long route is planned
        whole: nothing would plan the receding horizon's next stretch."""
        self.mission = mission
        self.spec = mission.spec.adapter
        self.seed = seed
        self.replans = replans
        self.learning_progress = learning_progress
        self._warm: NDArray[np.float64] | None = None
        self._warm_key: object = None
        self._cache: PipelineModelCache | None = None
        self._kept: tuple[int, Region] | None = None
        self._calls = 0
        warm_up(self.spec)

    # ------------------------------------------------------------------ pipeline
    def sensor_levels(self, vehicle: VehicleState) -> SensorLevels | None:
        m = self.mission.spec.mission
        assert isinstance(m, PipelineMission)
        r, s = m.rewards, m.sonar_rewards
        if vehicle.has("camera"):
            return SensorLevels("camera", (r.tracking, r.drift_1, r.drift_2), r.lost)
        if vehicle.has("imaging_sonar"):
            return SensorLevels(
                "imaging_sonar", (s.tracking, s.drift_1, s.drift_2, s.drift_3), r.lost
            )
        return None

    def replan_pipeline(
        self, model: WorldModel, vehicle: VehicleState, phase: int, cause: str, step: int
    ) -> ReplanResult:
        """A plan from the vehicle's state to the pipeline's end, within the call's time
        and memory budgets (see the module docstring), or None and why there is none.

        Completeness: a region whose model has no plan is widened (adapter/budget.py), up
        to the whole grid, before the adapter says that no plan reaches the end; when the
        coarse search (adapter/search.py) proves that no path of free cells leads there,
        it says so at once. With ``adapter.horizon`` a long route is planned one stretch at
        a time (adapter/horizon.py); a stretch without a plan gives way to the whole route."""
        t0 = time.perf_counter()
        sensor = self.sensor_levels(vehicle)
        if sensor is None or not vehicle.has("thrusters"):
            missing = [c for c in ("thrusters", *PIPELINE_SENSORS) if not vehicle.has(c)]
            reason = f"no working means to inspect the pipeline (failed: {', '.join(missing)})"
            return self._infeasible(cause, step, t0, 0, reason)
        cache = self._pipeline_cache()
        ahead = self._plan_stretch(cache, model, vehicle, sensor, phase, cause, step, t0)
        if ahead is not None:
            return ahead
        region, refusal = self._region(cache, model, sensor, phase, vehicle.cell)
        if region is None:
            return self._infeasible(cause, step, t0, 0, refusal)
        region = self._kept_region(model, phase, vehicle.cell) or region
        result, widen = self._plan_in(cache, region, model, vehicle, sensor, phase, cause, step, t0)
        if widen and self.widening:
            result = self._widen(
                cache, region, result, model, vehicle, sensor, phase, cause, step, t0
            )
        return result

    def _plan_stretch(
        self,
        cache: PipelineModelCache,
        model: WorldModel,
        vehicle: VehicleState,
        sensor: SensorLevels,
        phase: int,
        cause: str,
        step: int,
        t0: float,
    ) -> ReplanResult | None:
        """The plan of the next stretch (adapter/horizon.py), or the proof that no plan
        exists; None when the whole route is to be planned instead (no horizon, no replanner,
        or the stretch does not fit the memory limit or has no plan)."""
        margin = effective_margin(self.spec.planning_margin, sensor)
        h = horizon_cells(self.spec.horizon, cache.grid)
        if h is None or margin is None or not self.replans:
            return None
        found = search_path(cache.grid, model, cache.pipeline, phase, vehicle.cell, sensor.view)
        if found.unreachable is not None:
            return self._infeasible(cause, step, t0, 0, _no_path_reason(found, vehicle.cell))
        K = 2 if model.has_currents() else 1
        grid, pipe = cache.grid, cache.pipeline
        value = exit_values(pipe, sensor, cache.rewards, cache.energy, cache.gamma, K)
        boxes, cut = stretch_boxes(
            grid, pipe, phase, vehicle.cell, margin, found, h, model.blocked, value
        )
        region = stretch_region(boxes, margin, K, self.spec, cut)
        if region.bytes > self.spec.memory_limit_mb * MB:
            return None
        result, widen = self._plan_in(cache, region, model, vehicle, sensor, phase, cause, step, t0)
        return None if widen else result

    def _plan_in(
        self,
        cache: PipelineModelCache,
        region: Region,
        model: WorldModel,
        vehicle: VehicleState,
        sensor: SensorLevels,
        phase: int,
        cause: str,
        step: int,
        t0: float,
    ) -> tuple[ReplanResult, bool]:
        """Build (or patch) and solve the model of `region`; the result, and whether a wider
        region should be tried (the policy reached no end, and not for lack of time)."""
        f = vehicle.speed_factor  # a thruster loss's slower forward moves (pipeline.py)
        pm = cache.mdp(model, sensor, phase, vehicle.cell, region.boxes, speed_factor=f)
        s0 = pm.encode(phase, vehicle.cell, vehicle.heading)
        if self.widening and not reaches(pm.mdp, s0, pm.done):  # no way in this region
            reason = "no plan reaches the pipeline's end from here with the world model as known"
            return self._infeasible(
                cause, step, t0, pm.mdp.n_states, reason, None, region.describe()
            ), True
        warm = self._warm if self._warm_key == cache.key else None
        seed = self.seed + self._calls
        h = None  # a stretch ends at a waypoint, not at the heuristic's goals: VI solves it
        if self.spec.algorithm in GOAL_DIRECTED and not region.ahead:
            K = pm.mdp.next_state.shape[2]
            h = pipeline_heuristic(pm, cache.rewards, cache.energy, K)
        left = self._time_left(t0)
        blocks = pm.block_starts
        sol = solve(
            pm.mdp, self.spec, s0, seed, warm, self._progress(), left, heuristic=h, blocks=blocks
        )
        self._calls += 1
        self._warm, self._warm_key = sol.V, cache.key
        return self._pipeline_result(pm, sol, s0, model, vehicle, sensor, region, cause, step, t0)

    def _kept_region(self, model: WorldModel, phase: int, cell: Cell) -> Region | None:
        """The widened region of an earlier replan of this phase, if it still holds the
        vehicle and fits the memory limit (so its cached model is patched, not rebuilt)."""
        kept = self._kept
        if kept is None or kept[0] != phase:
            return None
        region = kept[1]
        if region.boxes[0].local_index(np.asarray(cell)) < 0:
            return None
        K = 2 if model.has_currents() else 1
        fresh = region_of(region.boxes, region.margin, K, self.spec)
        return fresh if fresh.bytes <= self.spec.memory_limit_mb * MB else None

    def _widen(
        self,
        cache: PipelineModelCache,
        region: Region,
        last: ReplanResult,
        model: WorldModel,
        vehicle: VehicleState,
        sensor: SensorLevels,
        phase: int,
        cause: str,
        step: int,
        t0: float,
    ) -> ReplanResult:
        """Widen the region that had no plan (adapter/budget.py's ladder) until one has a
        plan; or say why none is found: no path exists, or the memory limit or the time
        budget stopped the widening, or even the whole grid has none."""
        found = search_path(cache.grid, model, cache.pipeline, phase, vehicle.cell, sensor.view)
        if found.unreachable is not None:
            return self._retag(last, t0, _no_path_reason(found, vehicle.cell))
        K = 2 if model.has_currents() else 1
        tried = {_boxes_key(region.boxes)}
        rungs = widening_regions(
            cache.grid,
            cache.pipeline,
            phase,
            vehicle.cell,
            K,
            self.spec,
            region.margin,
            found.extra,
        )
        limit = self.spec.memory_limit_mb * MB
        for wider in rungs:
            key = _boxes_key(wider.boxes)
            if key in tried:
                continue
            tried.add(key)
            if wider.bytes > limit:
                reason = (
                    f"{last.reason}, in the widest planning region within "
                    f"adapter.memory_limit_mb = {self.spec.memory_limit_mb:g} "
                    f"({last.record.n_states} states; the next wider one, "
                    f"{wider.n_states} states, would need about {wider.bytes / MB:.0f} MB); "
                    "raise adapter.memory_limit_mb to look farther"
                )
                return self._retag(last, t0, reason)
            if self._time_left(t0) <= 0.0:
                reason = self._time_reason("while the planning region was being widened")
                return self._retag(last, t0, reason)
            result, widen = self._plan_in(
                cache, wider, model, vehicle, sensor, phase, cause, step, t0
            )
            if not widen:
                if result.plan is not None:
                    self._kept = (phase, wider)
                return result
            last = result
        return self._retag(last, t0, f"{last.reason}, even on the whole map")

    def _retag(self, result: ReplanResult, t0: float, reason: str) -> ReplanResult:
        """The no-plan result with `reason`, timed to now."""
        r = result.record
        record = self._record(r.cause, r.step, t0, r.n_states, 0, False, None, r.region)
        record.iterations, record.budget_ran_out = r.iterations, r.budget_ran_out
        return ReplanResult(None, record, reason)

    def _pipeline_result(
        self,
        pm: PipelineMDP,
        sol: Solution,
        s0: int,
        model: WorldModel,
        vehicle: VehicleState,
        sensor: SensorLevels,
        region: Region,
        cause: str,
        step: int,
        t0: float,
    ) -> tuple[ReplanResult, bool]:
        """The plan of the solution's greedy policy, if its rollout reaches the end and the
        battery allows it; and whether a wider region may still have a plan (the rollout
        reached no end, and not because the time ran out)."""
        steps = rollout(pm.mdp, sol.policy, s0, self.spec.max_plan_steps)
        n = pm.mdp.n_states
        note = region.describe()
        if steps is None:
            reason = "no plan reaches the pipeline's end from here with the world model as known"
            if sol.out_of_time:
                reason = self._time_reason("before a plan reached the pipeline's end")
            if (need := _steps_needed(pm, vehicle.cell)) > self.spec.max_plan_steps:
                reason += (
                    f" (the end is at least {need} steps away, more than "
                    f"adapter.max_plan_steps = {self.spec.max_plan_steps})"
                )
            return self._infeasible(cause, step, t0, n, reason, sol, note), not sol.out_of_time
        planned = planned_steps(pm, steps, vehicle.cell, vehicle.heading)
        energy = self._plan_energy(model, vehicle, planned)
        budget = vehicle.battery_wh - self.mission.reserve_wh
        if energy > budget:
            reason = (
                f"the plan needs {energy:.1f} Wh with surfacing, more than the "
                f"{budget:.1f} Wh left above the reserve"
            )
            return self._infeasible(cause, step, t0, n, reason, sol, note), False
        phases = [p for p, _ in _phases(pm, steps)]
        plan = pipeline_plan(planned, phases, sensor.name, region.ahead)
        record = self._record(cause, step, t0, n, len(plan.primitives), True, sol, note)
        return ReplanResult(plan, record, sensor=sensor.name), False

    def _region(
        self,
        cache: PipelineModelCache,
        model: WorldModel,
        sensor: SensorLevels,
        phase: int,
        cell: Cell,
    ) -> tuple[Region | None, str]:
        """The planning region whose model fits adapter.memory_limit_mb (adapter/budget.py)."""
        K = 2 if model.has_currents() else 1
        return planning_region(
            cache.grid, cache.pipeline, phase, cell, sensor, model.blocked, K, self.spec
        )

    def _time_left(self, t0: float) -> float:
        """What is left of adapter.time_budget_s for the call started at t0."""
        return max(0.0, self.spec.time_budget_s - (time.perf_counter() - t0))

    def _time_reason(self, what: str) -> str:
        return (
            f"the time budget of {self.spec.time_budget_s:g} s (adapter.time_budget_s) ran "
            f"out {what}; raise adapter.time_budget_s or choose a faster adapter.algorithm"
        )

    def _progress(self) -> Callable[[int], None] | None:
        if self.learning_progress is None or self.spec.algorithm not in LEARNERS:
            return None
        label = f"{self.spec.algorithm}, adapter call {self._calls + 1}"
        return self.learning_progress(label, self.spec.learning_steps)

    def _pipeline_cache(self) -> PipelineModelCache:
        """The MDP kept between replans (patched where the world model changed)."""
        if self._cache is None:
            m = self.mission.spec.mission
            assert isinstance(m, PipelineMission) and self.mission.pipeline is not None
            r = m.rewards
            self._cache = PipelineModelCache(
                self.mission.grid,
                self.mission.pipeline,
                PipelineRewardSpec(r.entrance, r.completion, r.energy_per_wh),
                self.mission.energy,
                self.spec.gamma,
                self.spec.planning_margin,
            )
        return self._cache

    def _plan_energy(
        self, model: WorldModel, vehicle: VehicleState, planned: list[PlannedStep]
    ) -> float:
        """Expected energy of the plan's steps (believed currents included, a forward
        move at the vehicle's speed factor: pipeline.py's E_f) plus surfacing."""
        cells = [vehicle.cell] + [p.cell for p in planned[:-1]]
        heads = [vehicle.heading] + [p.heading for p in planned[:-1]]
        cur_dir, cur_str = model.currents_at(np.array(cells))
        actions = np.array([p.action for p in planned])
        e = move_energy(
            self.mission.energy, actions, np.array(heads), cur_dir, cur_str, vehicle.speed_factor
        )
        end_depth = planned[-1].cell[2] if planned else vehicle.cell[2]
        return float(e.sum()) + self.mission.energy.surface_energy(end_depth)

    def _record(
        self,
        cause: str,
        step: int,
        t0: float,
        n: int,
        length: int,
        feasible: bool,
        sol: Solution | None = None,
        region: str = "",
    ) -> ReplanRecord:
        """The call's record; `sol` gives the iterations and whether time ran out."""
        seconds = time.perf_counter() - t0
        iterations = 0 if sol is None else sol.iterations
        out_of_time = sol is not None and sol.out_of_time
        return ReplanRecord(
            cause,
            step,
            seconds,
            n,
            self.spec.algorithm,
            length,
            feasible,
            iterations,
            out_of_time,
            region,
        )

    def _infeasible(
        self,
        cause: str,
        step: int,
        t0: float,
        n: int,
        reason: str,
        sol: Solution | None = None,
        region: str = "",
    ) -> ReplanResult:
        record = self._record(cause, step, t0, n, 0, False, sol, region)
        return ReplanResult(None, record, reason)

    # ------------------------------------------------------------------ whale
    def whale_policy(
        self,
        course: Course,
        cause: str,
        step: int,
        range_factor: float = 1.0,
        speed_factor: float = 1.0,
    ) -> tuple[WhalePolicy, ReplanRecord]:
        """The following policy for a planned whale course (world/whale_course.py), within
        adapter.time_budget_s (a budget that runs out leaves the greedy policy of the values
        reached, still a policy; the record says so).

        The first call solves the course asked for, then the horizontal course library
        (adapter/whale.py: a still whale and north at each speed level, every horizontal
        course being a quarter turn of north) while the budget lasts; later calls reuse it,
        and solve a course outside it (a whale climbing or diving) warm-started from the
        nearest speed solved. Its model is bounded by the mission's window (at most 25^3
        offsets x 4 headings), so it needs no memory check.

        `range_factor` is the visibility the vehicle measures (camera_range_factor): the
        policy is planned with the camera's range times it and the stand-off band that
        range still covers (adapter/whale.py). Policies are kept per view; the library is
        solved at the first view only, a later view solves the courses asked for (warm-
        started from the same course at the view before), so a visibility ramp that
        re-plans every few steps costs one solve a replan.

        `speed_factor` is the vehicle's (a thruster loss): forward moves are planned at their
        slowed energy E_f (adapter/whale.py); the policies are kept per speed factor too."""
        t0 = time.perf_counter()
        bank = self._whale_bank()
        bank.set_speed_factor(speed_factor)
        bank.set_visibility(range_factor)
        first = not bank.has_solved()
        sol, policy = self._whale_solve(bank, course.direction, course.speed, t0)
        if first:
            for d, speed in bank.library(SPEED_STEP):
                if not bank.known(d, speed) and self._time_left(t0) > 0.5 * self.spec.time_budget_s:
                    self._whale_solve(bank, d, speed, t0)
        n = policy.wmdp.mdp.n_states
        return policy, self._record(cause, step, t0, n, 1, True, sol)

    def _whale_solve(
        self, bank: WhalePolicies, d: Cell, speed: float, t0: float
    ) -> tuple[Solution | None, WhalePolicy]:
        """The policy of course (d, speed) from the library, else solved (None: reused)."""
        if bank.known(d, speed):
            return None, bank.policy(d, speed)
        wm = bank.model(d, speed)
        V0 = bank.warm_start(d, speed) if self.spec.algorithm == "value_iteration" else None
        left = self._time_left(t0)
        sol = solve(wm.mdp, self.spec, 0, self.seed + self._calls, V0, time_limit_s=left)
        self._calls += 1
        return sol, bank.solved(wm, sol.policy, sol.V, d, final=not sol.out_of_time)

    def _whale_bank(self) -> WhalePolicies:
        bank = getattr(self, "_whale_policies", None)
        if bank is None:
            m = self.mission.spec.mission
            assert isinstance(m, WhaleMission) and self.mission.camera is not None
            rewards = WhaleRewardSpec.of(m)
            bank = WhalePolicies(
                m.window, self.mission.camera, rewards, self.mission.energy, self.spec.gamma
            )
            self._whale_policies = bank
        return bank


# ---------------------------------------------------------------------- plan extraction
def rollout(
    mdp: TabularMDP, policy: NDArray[np.intp], s0: int, max_steps: int
) -> list[tuple[int, int]] | None:
    """Follow the policy along its intended outcome; [(next_state, action)] to a terminal
    state, or None if it loops or runs past max_steps.

    The intended outcome of (s, a) is its most likely successor other than s itself: where a
    believed current may hold the vehicle back, the plan still states where the action is
    meant to go, and the status monitor reports when it does not get there.
    """
    s, seen = s0, {s0}
    out: list[tuple[int, int]] = []
    term = mdp.terminal_mask
    for _ in range(max_steps):
        if term[s]:
            return out
        a = int(policy[s])
        if a < 0:  # a state the (goal-directed) solver never reached: no plan from here
            return None
        p = np.where(mdp.next_state[s, a] == s, -1.0, mdp.prob[s, a])
        k = int(np.argmax(p))
        if p[k] <= 0.0:
            k = int(np.argmax(mdp.prob[s, a]))
        s = int(mdp.next_state[s, a, k])
        out.append((s, a))
        if s in seen and not term[s]:
            return None
        seen.add(s)
    return out if term[s] else None


def _no_path_reason(found: SearchResult, cell: Cell) -> str:
    """Why no plan exists when the coarse search reached no goal (adapter/search.py)."""
    p = found.unreachable
    goal = "the entrance" if p == 0 else f"the end of leg {p}"
    return (
        f"no plan exists in the world model: no path of cells not known to be "
        f"blocked leads from the vehicle's cell {cell} to {goal} of the pipeline"
    )


def _boxes_key(boxes: list[Any]) -> tuple[object, ...]:
    return tuple((b.phase, b.lo, b.hi, b.goal) for b in boxes)


def _steps_needed(pm: PipelineMDP, cell: Cell) -> int:
    """A lower bound of the steps from `cell` to the pipeline's end on the approach (the
    moves to the entrance and along every leg); 0 once the tracking has begun."""
    if pm.first_phase > 0:
        return 0
    entrance = pm.pipeline.entrance
    return sum(abs(cell[i] - entrance[i]) for i in range(3)) + pm.pipeline.length


def _phases(pm: PipelineMDP, steps: list[tuple[int, int]]) -> list[tuple[int, int]]:
    out, last = [], pm.first_phase
    for s, a in steps:
        d = pm.decode(s)
        last = last if d is None else d[0]
        out.append((last, a))
    return out


def planned_steps(
    pm: PipelineMDP, steps: list[tuple[int, int]], cell: Cell, heading: int
) -> list[PlannedStep]:
    """The rollout as planned steps: each action with the cell and heading it should reach.
    The step into the absorbing `done` state reaches the cell its action moves to from the
    step before (the most likely outcome, the push of a believed current aside)."""
    out: list[PlannedStep] = []
    for s_next, action in steps:
        d = pm.decode(s_next)
        if d is None:
            delta, new_h = action_effect(action, heading)
            cell = (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))
            heading = int(new_h)
        else:
            _, cell, heading = d
        out.append(PlannedStep(action, cell, heading))
    return out


def pipeline_plan(
    planned: list[PlannedStep], phases: list[int], sensor: str, ahead: bool = False
) -> Plan:
    """Group planned simple actions into primitives: depth, goto, trackPipeline, hover;
    then surface, or planAhead when the plan covers only a stretch of the route (`ahead`,
    adapter/horizon.py)."""
    prims: list[Primitive] = []
    for step, phase in zip(planned, phases, strict=True):
        kind = _kind(step.action, phase)
        if prims and prims[-1].name == kind and prims[-1].steps is not None:
            prims[-1].steps.append(step)
        else:
            sensor_of = sensor if kind == "trackPipeline" else None
            prims.append(make_primitive(kind, {}, [step], sensor_of))
    for p in prims:
        _set_params(p)
    prims.append(make_primitive("planAhead" if ahead else "surface"))
    return Plan(prims, source="adapter")


def _kind(action: int, phase: int) -> str:
    if action in (SimpleAction.UP, SimpleAction.DOWN):
        return "depth"
    if action == SimpleAction.HOVER:
        return "hover"
    return "goto" if phase == 0 else "trackPipeline"


def _set_params(p: Primitive) -> None:
    assert p.steps
    end = p.steps[-1]
    if p.name == "depth":
        p.params = {"z": end.cell[2]}
    elif p.name == "goto":
        p.params = {"x": end.cell[0], "y": end.cell[1]}
    elif p.name == "trackPipeline":
        p.params = {"to": end.cell}
    elif p.name == "hover":
        p.params = {"steps": len(p.steps)}
