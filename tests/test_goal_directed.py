"""Goal-directed planners (auvplan.mdp.goal_directed): LRTDP, ILAO* and topological value
iteration, checked against full value iteration."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from auvplan.mdp import (
    GoalDirectedResult,
    MDPError,
    TabularMDP,
    lao_star,
    lrtdp,
    topological_value_iteration,
    value_iteration,
)
from test_ssp import _shortcut, cliff_walking, gamblers_problem, random_ssp, sutton_barto_4x4

Planner = Callable[..., GoalDirectedResult]
PLANNERS: list[Planner] = [
    lrtdp,
    lao_star,
    # TVI takes no heuristic: it solves every reachable state from V = 0
    lambda m, s, heuristic=None, **kw: topological_value_iteration(m, start=s, **kw),
]
IDS = ["lrtdp", "lao_star", "tvi"]


def reachable_under(mdp: TabularMDP, policy: np.ndarray, start: int) -> np.ndarray:
    """The states the policy can reach from start (a BFS over positive probabilities)."""
    seen = np.zeros(mdp.n_states, dtype=bool)
    seen[start] = True
    todo = [start]
    while todo:
        s = todo.pop()
        if mdp.terminal_mask[s]:
            continue
        a = int(policy[s])
        assert a >= 0, f"state {s} is reachable under the policy but has no action"
        for t in mdp.next_state[s, a][mdp.prob[s, a] > 0]:
            if not seen[t]:
                seen[t] = True
                todo.append(int(t))
    return seen


def assert_exact_on_envelope(mdp: TabularMDP, res: GoalDirectedResult, start: int,
                             tol: float) -> None:
    V_star = value_iteration(mdp, epsilon=1e-11).V
    assert res.converged
    env = reachable_under(mdp, res.policy, start)
    np.testing.assert_allclose(res.V[env], V_star[env], atol=tol)


@pytest.mark.parametrize("plan", PLANNERS, ids=IDS)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_ssp_matches_value_iteration(plan: Planner, seed: int) -> None:
    mdp = random_ssp(seed)
    assert_exact_on_envelope(mdp, plan(mdp, 0, epsilon=1e-9), 0, 1e-6)


@pytest.mark.parametrize("plan", PLANNERS, ids=IDS)
@pytest.mark.parametrize("seed", [4, 5])
def test_discounted_problems_are_exact_within_epsilon(plan: Planner, seed: int) -> None:
    mdp = random_ssp(seed, p_end=0.01).with_gamma(0.9)
    assert_exact_on_envelope(mdp, plan(mdp, 3, epsilon=1e-6), 3, 1e-6)


def test_topological_value_iteration_solves_every_state() -> None:
    mdp = random_ssp(6, S=60).with_gamma(0.95)
    res = topological_value_iteration(mdp, epsilon=1e-6)
    assert res.converged and res.states_touched == 60 and (res.policy >= 0).all()
    V_star = value_iteration(mdp, epsilon=1e-12).V
    assert np.abs(res.V - V_star).max() < 1e-6
    np.testing.assert_array_equal(res.policy, value_iteration(mdp, epsilon=1e-12).policy)


@pytest.mark.parametrize("plan", PLANNERS, ids=IDS)
def test_textbook_problems(plan: Planner) -> None:
    cliff, start = cliff_walking()
    assert plan(cliff, start).V[start] == pytest.approx(-13.0)
    grid = sutton_barto_4x4()
    assert plan(grid, 6).V[6] == pytest.approx(-3.0)
    gamblers = gamblers_problem(0.4)
    res = plan(gamblers, 50, heuristic=np.ones(101), epsilon=1e-10)
    assert res.converged and res.V[50] == pytest.approx(0.4, abs=1e-8)
    assert res.policy[50] == 49


@pytest.mark.parametrize("plan", PLANNERS, ids=IDS)
def test_mask_changes_the_policy(plan: Planner) -> None:
    free, masked = plan(_shortcut(False), 0), plan(_shortcut(True), 0)
    assert (free.policy[0], free.V[0]) == (0, -1.0)
    assert (masked.policy[0], masked.V[0]) == (1, -2.0)


def corridor(length: int = 50, region: int = 2000, slip: float = 0.1) -> TabularMDP:
    """A corridor 0 .. length-1 (forward, back; a forward move slips back with
    probability ``slip``; the last cell is the goal, cost 1 a move), plus a region of
    ``region`` states that lead to the goal but that no state of the corridor reaches."""
    S = length + region
    goal = length - 1
    ns = np.zeros((S, 2, 2), dtype=np.int32)
    pr = np.zeros((S, 2, 2))
    for s in range(length):
        ns[s, 0] = min(s + 1, goal), max(s - 1, 0)
        pr[s, 0] = 1.0 - slip, slip
        ns[s, 1] = max(s - 1, 0), s
        pr[s, 1] = 1.0, 0.0
    rng = np.random.default_rng(0)
    for s in range(length, S):
        ns[s, 0] = goal, rng.integers(length, S)
        pr[s, 0] = 0.5, 0.5
        ns[s, 1] = rng.integers(length, S), s
        pr[s, 1] = 1.0, 0.0
    term = np.zeros(S, dtype=bool)
    term[goal] = True
    return TabularMDP(ns, pr, np.full((S, 2), -1.0), 1.0, term)


@pytest.mark.parametrize("plan", PLANNERS, ids=IDS)
def test_corridor_touches_only_the_reachable_states(plan: Planner) -> None:
    mdp = corridor()
    res = plan(mdp, 0)
    V_star = value_iteration(mdp, epsilon=1e-10).V
    assert res.converged
    assert res.V[0] == pytest.approx(V_star[0], abs=1e-5)
    assert res.states_touched <= 50 < mdp.n_states
    assert not res.touched[50:].any()


def test_lrtdp_same_seed_same_result() -> None:
    mdp = random_ssp(9)
    a, b = lrtdp(mdp, 0, seed=3), lrtdp(mdp, 0, seed=3)
    np.testing.assert_array_equal(a.V, b.V)
    assert a.backups == b.backups and a.iterations == b.iterations


def test_an_informed_heuristic_touches_no_more_states() -> None:
    mdp = corridor(length=200, region=10)
    V_star = value_iteration(mdp, epsilon=1e-10).V
    blind = lao_star(mdp, 0, epsilon=1e-9)
    informed = lao_star(mdp, 0, heuristic=V_star + 1e-3, epsilon=1e-9)
    assert informed.V[0] == pytest.approx(blind.V[0], abs=1e-5)
    assert informed.backups <= blind.backups


# --------------------------------------------------------------------------- bad input


def test_improper_from_the_start_is_refused() -> None:
    # 0 -> 1 or 2; 2 loops forever; 1 -> goal 3
    ns = [[1, 2], [3, 3], [2, 2], [3, 3]]
    mdp = TabularMDP.deterministic(ns, np.full((4, 2), -1.0), 1.0, [False, False, False, True])
    for plan in PLANNERS:
        with pytest.raises(MDPError, match=r"improper.*state 2 cannot"):
            plan(mdp, 0)
    # from state 1 the trap cannot be reached: no complaint
    assert lrtdp(mdp, 1).V[1] == -1.0


def test_gamma_one_with_positive_rewards_needs_a_heuristic() -> None:
    with pytest.raises(MDPError, match=r"give heuristic"):
        lrtdp(gamblers_problem(), 50)


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda m: lrtdp(m, 7), r"start = 7 is out of range \[0, 3\)"),
        (lambda m: lao_star(m, "0"), "start must be a state index, got '0'"),
        (lambda m: lrtdp(m, 0, heuristic=np.zeros(2)), r"heuristic must have shape \(3,\)"),
        (lambda m: lrtdp(m, 0, heuristic=[0, np.inf, 0]), r"heuristic\[1\] = inf is not"),
        (lambda m: lrtdp(m, 0, epsilon=0), "epsilon must be a positive"),
        (lambda m: lrtdp(m, 0, seed=-1), "seed must be a non-negative int"),
        (lambda m: lao_star(m, 0, max_iter=0), "max_iter must be an integer >= 1"),
        (lambda m: topological_value_iteration(m, max_iter=0), "max_iter must be an integer"),
        (lambda m: topological_value_iteration(m.with_gamma(1.0).__class__.deterministic(
            [[0]], [[-1.0]], 1.0)), "gamma < 1 or terminal states"),
    ],
)
def test_bad_arguments_are_named(call: Any, fragment: str) -> None:
    with pytest.raises(MDPError, match=fragment):
        call(_shortcut(False))
