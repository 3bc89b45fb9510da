"""Planners: agreement with each other, with pymdptoolbox and with exact linear algebra;
finite horizon (thesis figure 3.4), average reward, prioritized sweeping warm starts, and
input validation."""

from __future__ import annotations

import itertools
import re
import warnings
from typing import Any

import mdptoolbox.mdp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from auvplan.mdp import (
    MDPError,
    PlanningResult,
    TabularMDP,
    finite_horizon,
    policy_evaluation,
    policy_iteration,
    prioritized_sweeping,
    relative_value_iteration,
    value_iteration,
)
from auvplan.mdp.planners import _predecessors
from conftest import dense_arrays, random_mdp

EPS = 1e-6

# (seed, S, A, K or None for dense rows, gamma, terminal states)
CASES = [
    (0, 8, 3, None, 0.9, 0),
    (1, 60, 4, None, 0.95, 2),
    (2, 300, 3, 3, 0.9, 0),
    (3, 500, 2, 1, 0.9, 5),
    (4, 2500, 4, 4, 0.95, 10),
]


def _solve_dense(mdp: TabularMDP, pi: np.ndarray) -> np.ndarray:
    """V^pi = (I - gamma P_pi)^-1 R_pi with numpy (terminal rows are zero-reward loops)."""
    P, R = dense_arrays(mdp)
    S = mdp.n_states
    P_pi = P[pi, np.arange(S)]
    R_pi = R[np.arange(S), pi]
    return np.linalg.solve(np.eye(S) - mdp.gamma * P_pi, R_pi)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"S{c[1]}-A{c[2]}-K{c[3]}")
def solved(request: pytest.FixtureRequest) -> tuple[TabularMDP, PlanningResult]:
    seed, S, A, K, gamma, n_term = request.param
    mdp = random_mdp(seed, S, A, K, gamma, n_terminal=n_term)
    ref = policy_iteration(mdp)
    assert ref.converged
    return mdp, ref


# --------------------------------------------------------------------------- agreement


def test_policy_iteration_is_exact(solved: tuple[TabularMDP, PlanningResult]) -> None:
    mdp, ref = solved
    # V* is the fixed point of T: its Bellman residual is rounding-level
    assert mdp.bellman_residual(ref.V) < 1e-9 * (1 + np.abs(ref.V).max())
    if mdp.n_states <= 300:
        np.testing.assert_allclose(ref.V, _solve_dense(mdp, ref.policy), atol=1e-10, rtol=0)


@pytest.mark.parametrize(
    ("planner", "kwargs"),
    [
        (value_iteration, {"variant": "jacobi"}),
        (value_iteration, {"variant": "gauss-seidel"}),
        (policy_iteration, {"evaluation": "modified", "eval_sweeps": 5}),
        (policy_iteration, {"evaluation": "modified", "eval_sweeps": 0}),
        (prioritized_sweeping, {}),
    ],
    ids=["vi-jacobi", "vi-gauss-seidel", "mpi-5", "mpi-0", "prioritized"],
)
def test_planners_agree_within_epsilon(
    solved: tuple[TabularMDP, PlanningResult], planner: Any, kwargs: dict[str, Any]
) -> None:
    mdp, ref = solved
    res = planner(mdp, epsilon=EPS, **kwargs)
    assert res.converged
    assert np.abs(res.V - ref.V).max() < EPS
    assert res.Q is not None and res.Q.shape == (mdp.n_states, mdp.n_actions)
    assert res.bellman_residual == pytest.approx(mdp.bellman_residual(res.V))
    assert res.bellman_residual < EPS * (1 - mdp.gamma) * (1 + 1e-9)
    # the greedy policy is 2 epsilon-optimal
    assert np.abs(policy_evaluation(mdp, res.policy) - ref.V).max() < 2 * EPS
    assert res.seconds >= 0 and res.iterations >= 1


@pytest.mark.parametrize("case", CASES[:4], ids=lambda c: f"S{c[1]}-A{c[2]}-K{c[3]}")
def test_against_pymdptoolbox_policy_iteration(case: tuple[Any, ...]) -> None:
    # pymdptoolbox builds dense S x S policy matrices, so only the smaller cases
    seed, S, A, K, gamma, n_term = case
    mdp = random_mdp(seed, S, A, K, gamma, n_terminal=n_term)
    ref = policy_iteration(mdp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tb = mdptoolbox.mdp.PolicyIteration(mdp.to_sparse(), mdp.reward, mdp.gamma, eval_type=0)
        tb.run()
    np.testing.assert_allclose(ref.V, np.asarray(tb.V), atol=1e-9, rtol=0)
    vi = value_iteration(mdp, epsilon=EPS)
    assert np.abs(vi.V - np.asarray(tb.V)).max() < EPS
    # optimal actions agree wherever the optimum is unique (ties have measure zero here)
    Q = mdp.q_values(ref.V)
    top2 = np.sort(Q, axis=1)[:, -2:] if mdp.n_actions > 1 else np.zeros((mdp.n_states, 2))
    unique = (top2[:, 1] - top2[:, 0] > 1e-6) & ~mdp.terminal_mask
    np.testing.assert_array_equal(np.asarray(tb.policy)[unique], ref.policy[unique])


def test_value_iteration_warm_start_from_optimum_stops_at_once(
    solved: tuple[TabularMDP, PlanningResult],
) -> None:
    mdp, ref = solved
    res = value_iteration(mdp, V0=ref.V)
    assert res.iterations == 1 and res.converged


def test_max_iter_reached_reports_not_converged() -> None:
    mdp = random_mdp(7, 30, 2, 3, gamma=0.99)
    res = value_iteration(mdp, max_iter=3)
    assert res.iterations == 3 and not res.converged
    res = prioritized_sweeping(mdp, max_updates=10)
    assert res.iterations == 10 and not res.converged
    res = policy_iteration(mdp, evaluation="modified", eval_sweeps=1, max_iter=2)
    assert res.iterations == 2 and not res.converged


def test_policy_iteration_keeps_ties_and_terminates() -> None:
    # every action identical: any policy is optimal, so the initial one must be kept
    base = random_mdp(8, 20, 1, 3, gamma=0.9)
    ns = np.repeat(base.next_state, 3, axis=1)
    pr = np.repeat(base.prob, 3, axis=1)
    rw = np.repeat(base.reward, 3, axis=1)
    mdp = TabularMDP(ns, pr, rw, 0.9)
    pi0 = np.arange(20) % 3
    for evaluation in ("exact", "modified"):
        res = policy_iteration(mdp, policy0=pi0, evaluation=evaluation)
        assert res.converged
        np.testing.assert_array_equal(res.policy, pi0)
    assert policy_iteration(mdp, policy0=pi0).iterations == 1


# --------------------------------------------------------------------------- policy evaluation


def test_policy_evaluation_matches_numpy_solve() -> None:
    mdp = random_mdp(11, 40, 3, None, gamma=0.97, n_terminal=3)
    pi = np.random.default_rng(0).integers(0, 3, size=40)
    np.testing.assert_allclose(policy_evaluation(mdp, pi), _solve_dense(mdp, pi), atol=1e-10)


def _chain(n: int, gamma: float, slip: float = 0.2) -> TabularMDP:
    """States 0..n-1; action 0 = right (with prob slip the thruster fails and the vehicle
    stays), 1 = stay. State n-1 is a terminal goal; every step costs 1 except entering the
    goal, which pays 10."""
    s = np.arange(n)
    ns = np.zeros((n, 2, 2), dtype=np.int64)
    pr = np.zeros((n, 2, 2))
    ns[:, 0, 0] = np.minimum(s + 1, n - 1)
    ns[:, 0, 1] = s
    pr[:, 0] = [1 - slip, slip]
    ns[:, 1, 0] = s
    pr[:, 1, 0] = 1.0
    rw = np.full((n, 2), -1.0)
    rw[n - 2, 0] = (1 - slip) * 10.0 - slip
    terminal = s == n - 1
    return TabularMDP(ns, pr, rw, gamma, terminal)


def test_policy_evaluation_undiscounted_with_terminal_states() -> None:
    mdp = _chain(6, 1.0, slip=0.0)
    V = policy_evaluation(mdp, np.zeros(6, dtype=int))
    np.testing.assert_allclose(V, [6.0, 7.0, 8.0, 9.0, 10.0, 0.0])
    # "stay" never reaches the goal: the system is singular, reported with a state
    with pytest.raises(MDPError, match=r"gamma = 1 .*every state reaches a terminal.*state 0"):
        policy_evaluation(mdp, np.ones(6, dtype=int))


def test_policy_evaluation_undiscounted_without_terminal_states() -> None:
    mdp = random_mdp(12, 5, 2, 2, gamma=1.0)
    with pytest.raises(MDPError, match="no terminal states"):
        policy_evaluation(mdp, np.zeros(5, dtype=int))


def test_policy_evaluation_validates_the_policy() -> None:
    mdp = random_mdp(13, 5, 2, 2)
    with pytest.raises(MDPError, match=r"policy\[1\] = 2 is not an action"):
        policy_evaluation(mdp, [0, 2, 0, 0, 0])
    with pytest.raises(MDPError, match=r"policy must have shape \(5,\)"):
        policy_evaluation(mdp, [0, 0])
    with pytest.raises(MDPError, match=r"policy0\[0\] = -1"):
        policy_iteration(mdp, policy0=[-1, 0, 0, 0, 0])


# --------------------------------------------------------------------------- finite horizon


def test_finite_horizon_against_enumeration_of_all_policies() -> None:
    mdp = random_mdp(21, 3, 2, 2, gamma=0.8)
    H = 3
    P, R = dense_arrays(mdp)
    S, A = 3, 2
    best = np.full(S, -np.inf)
    # every non-stationary deterministic policy: an action per (t, s)
    for flat in itertools.product(range(A), repeat=H * S):
        pol = np.array(flat).reshape(H, S)
        for s0 in range(S):
            dist, ret = np.eye(S)[s0], 0.0
            for t in range(H):
                ret += mdp.gamma**t * dist @ R[np.arange(S), pol[t]]
                dist = dist @ P[pol[t], np.arange(S)]
            best[s0] = max(best[s0], ret)
    res = finite_horizon(mdp, H)
    assert res.V.shape == (H + 1, S) and res.policy.shape == (H, S)
    np.testing.assert_allclose(res.V[0], best, atol=1e-12)
    np.testing.assert_array_equal(res.V[H], 0.0)
    assert res.iterations == H and res.converged
    # the returned non-stationary policy attains it
    for s0 in range(S):
        dist, ret = np.eye(S)[s0], 0.0
        for t in range(H):
            ret += mdp.gamma**t * dist @ R[np.arange(S), res.policy[t]]
            dist = dist @ P[res.policy[t], np.arange(S)]
        assert ret == pytest.approx(best[s0], abs=1e-12)


def test_finite_horizon_one_step_is_greedy_on_reward() -> None:
    mdp = random_mdp(22, 10, 3, 2)
    res = finite_horizon(mdp, 1)
    np.testing.assert_allclose(res.V[0], mdp.reward.max(axis=1))
    np.testing.assert_array_equal(res.policy[0], mdp.reward.argmax(axis=1))


def test_long_horizon_converges_to_discounted_optimum() -> None:
    mdp = random_mdp(23, 50, 3, 3, gamma=0.9)
    V_star = policy_iteration(mdp).V
    H = 200
    res = finite_horizon(mdp, H)
    bound = mdp.gamma**H * np.abs(mdp.reward).max() / (1 - mdp.gamma)
    assert np.abs(res.V[0] - V_star).max() <= bound + 1e-12
    assert np.abs(finite_horizon(mdp, 5).V[0] - V_star).max() > bound  # not trivially close


LEFT, RIGHT, UP, DOWN = range(4)


def _thesis_grid() -> tuple[TabularMDP, int]:
    """The grid world of thesis figure 3.4 (y grows upwards, # = rock, X = trap, G = goal):

        y=2   .  .  .  G
        y=1   .  #  X  #
        y=0   .  .  S  #

    Entering G pays +10, entering X -7, entering any other cell (or bumping into a rock or
    the border and staying) -1. G is terminal; gamma = 1. From S the safe path
    LEFT, LEFT, UP, UP, RIGHT, RIGHT, RIGHT returns 6 * (-1) + 10 = +4 and the short path
    UP, UP, RIGHT through X returns -7 - 1 + 10 = +2.
    """
    free = [(0, 0), (1, 0), (2, 0), (0, 1), (2, 1), (0, 2), (1, 2), (2, 2), (3, 2)]
    index = {c: i for i, c in enumerate(free)}
    cell_reward = {c: -1.0 for c in free}
    cell_reward[(2, 1)] = -7.0
    cell_reward[(3, 2)] = 10.0
    moves = {LEFT: (-1, 0), RIGHT: (1, 0), UP: (0, 1), DOWN: (0, -1)}
    ns = np.zeros((len(free), 4), dtype=int)
    rw = np.zeros((len(free), 4))
    for c, i in index.items():
        for a, (dx, dy) in moves.items():
            target = (c[0] + dx, c[1] + dy)
            target = target if target in index else c
            ns[i, a] = index[target]
            rw[i, a] = cell_reward[target]
    terminal = np.zeros(len(free), dtype=bool)
    terminal[index[(3, 2)]] = True
    mdp = TabularMDP.deterministic(
        ns, rw, 1.0, terminal, action_names=("LEFT", "RIGHT", "UP", "DOWN")
    )
    return mdp, index[(2, 0)]


def _rollout(mdp: TabularMDP, policy: np.ndarray, s: int) -> list[int]:
    actions = []
    for t in range(policy.shape[0]):
        if mdp.terminal_mask[s]:
            break
        a = int(policy[t, s])
        actions.append(a)
        s = int(mdp.next_state[s, a, 0])
    return actions


@pytest.mark.parametrize("horizon", [7, 8, 10, 30])
def test_thesis_figure_3_4_long_horizon_takes_the_safe_path(horizon: int) -> None:
    mdp, start = _thesis_grid()
    res = finite_horizon(mdp, horizon)
    assert res.policy[0, start] == LEFT
    assert res.V[0, start] == pytest.approx(4.0)
    if horizon == 7:
        assert _rollout(mdp, res.policy, start) == [LEFT, LEFT, UP, UP, RIGHT, RIGHT, RIGHT]


@pytest.mark.parametrize("horizon", [3, 4, 5, 6])
def test_thesis_figure_3_4_short_horizon_goes_through_the_trap(horizon: int) -> None:
    mdp, start = _thesis_grid()
    res = finite_horizon(mdp, horizon)
    assert res.policy[0, start] == UP
    assert res.V[0, start] == pytest.approx(2.0)
    assert _rollout(mdp, res.policy, start)[:3] == [UP, UP, RIGHT]


def test_thesis_grid_undiscounted_is_solved_as_a_shortest_path_problem() -> None:
    mdp, start = _thesis_grid()
    # gamma = 1 with a terminal goal: value iteration solves it as an SSP (tests/test_ssp.py)
    assert value_iteration(mdp).V[start] == pytest.approx(4.0)
    # with gamma = 1 and a proper policy the exact evaluation works too
    res = finite_horizon(mdp, 10)
    V = policy_evaluation(mdp, res.policy[0])
    assert V[start] == pytest.approx(4.0)


# --------------------------------------------------------------------------- average reward


def _gain(P: np.ndarray, R: np.ndarray, pi: np.ndarray) -> float:
    """Average reward of a unichain policy: stationary distribution mu P_pi = mu."""
    S = P.shape[1]
    P_pi = P[pi, np.arange(S)]
    M = np.vstack([(P_pi - np.eye(S)).T, np.ones(S)])
    mu = np.linalg.lstsq(M, np.r_[np.zeros(S), 1.0], rcond=None)[0]
    return float(mu @ R[np.arange(S), pi])


@pytest.mark.parametrize("seed", [31, 32, 33])
def test_relative_value_iteration_gain_by_policy_enumeration(seed: int) -> None:
    mdp = random_mdp(seed, 5, 3, None, gamma=1.0)  # dense rows: unichain and aperiodic
    P, R = dense_arrays(mdp)
    gains = [_gain(P, R, np.array(pi)) for pi in itertools.product(range(3), repeat=5)]
    g_star = max(gains)
    res = relative_value_iteration(mdp, epsilon=1e-8)
    assert res.converged
    assert res.gain is not None and abs(res.gain - g_star) < 1e-6
    assert abs(_gain(P, R, res.policy) - g_star) < 1e-6
    # the bias solves g + h = max_a (R + P h), with h[ref] = 0
    assert res.bias is not None and res.bias[0] == 0.0
    np.testing.assert_allclose(
        res.gain + res.bias, (R + np.einsum("ast,t->sa", P, res.bias)).max(axis=1), atol=1e-6
    )
    assert res.bellman_residual is not None and res.bellman_residual < 1e-8


def _two_cycle() -> TabularMDP:
    # state 0: "go" -> 1 (reward 0) or "stay" (reward 1); state 1: "go" -> 0 (reward 4) or
    # "stay" (reward 0.5). The optimal policy cycles (periodic chain) with gain (0 + 4)/2 = 2.
    return TabularMDP.deterministic([[1, 0], [0, 1]], [[0.0, 1.0], [4.0, 0.5]], 1.0)


def test_relative_value_iteration_on_a_periodic_cycle_needs_the_transformation() -> None:
    mdp = _two_cycle()
    res = relative_value_iteration(mdp, reference_state=1)
    assert res.converged and res.gain == pytest.approx(2.0, abs=1e-6)
    np.testing.assert_array_equal(res.policy, [0, 0])
    assert res.bias is not None and res.bias[1] == 0.0
    assert res.bias[0] - res.bias[1] == pytest.approx(-2.0, abs=1e-6)  # g + h0 = 0 + h1
    # without it (tau = 1) the iterates oscillate and the span never shrinks
    plain = relative_value_iteration(mdp, tau=1.0, max_iter=200)
    assert not plain.converged and plain.iterations == 200


# --------------------------------------------------------------------------- prioritized sweeping


def test_predecessor_lists() -> None:
    mdp = random_mdp(41, 30, 3, 3)
    ptr, idx = _predecessors(mdp)
    for s in range(30):
        expect = sorted(
            {
                p
                for p in range(30)
                for a in range(3)
                for k in range(3)
                if mdp.next_state[p, a, k] == s and mdp.prob[p, a, k] > 0
            }
        )
        assert idx[ptr[s] : ptr[s + 1]].tolist() == expect


def test_prioritized_sweeping_warm_start_after_a_small_change_needs_few_backups() -> None:
    S = 2000
    old = _chain(S, 0.9)
    V_old = policy_iteration(old).V
    rw = old.reward.copy()
    rw[1000, 1] = 5.0  # staying in state 1000 now pays: a one-state model change
    new = TabularMDP(old.next_state, old.prob, rw, old.gamma, old.terminal)
    V_new = policy_iteration(new).V
    assert np.abs(V_new - V_old).max() > 1.0  # the change matters
    warm = prioritized_sweeping(new, V0=V_old)
    assert warm.converged
    assert np.abs(warm.V - V_new).max() < EPS
    assert warm.iterations < S / 2
    cold = prioritized_sweeping(new)
    assert cold.converged and cold.iterations > S  # the warm start is what saves the work


def test_value_iteration_keeps_warm_start_behaviour() -> None:
    mdp = _chain(200, 0.9)
    V_star = policy_iteration(mdp).V
    cold = value_iteration(mdp)
    warm = value_iteration(mdp, V0=V_star + 1e-3)
    assert warm.iterations < cold.iterations
    assert np.abs(warm.V - V_star).max() < EPS


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "call",
    [
        lambda m: value_iteration(m),
        lambda m: value_iteration(m, variant="gauss-seidel"),
        lambda m: policy_iteration(m),
        lambda m: policy_iteration(m, evaluation="modified"),
    ],
)
def test_planners_refuse_gamma_one_without_terminal_states(call: Any) -> None:
    # gamma = 1 with terminal states is a shortest path problem (tests/test_ssp.py)
    mdp = random_mdp(51, 6, 2, 2, gamma=1.0)
    with pytest.raises(MDPError, match=r"gamma < 1 or terminal states.*got gamma = 1\.0"):
        call(mdp)


def test_prioritized_sweeping_refuses_gamma_one() -> None:
    mdp = random_mdp(51, 6, 2, 2, gamma=1.0, n_terminal=1)
    with pytest.raises(MDPError, match=r"gamma < 1\), got gamma = 1\.0"):
        prioritized_sweeping(mdp)


# untyped aliases: these calls pass wrong types on purpose
_VI: Any = value_iteration
_PI: Any = policy_iteration
_FH: Any = finite_horizon


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda m: _VI(m, epsilon=0), "epsilon must be a positive"),
        (lambda m: _VI(m, epsilon=-1e-3), "epsilon"),
        (lambda m: _VI(m, epsilon="x"), "epsilon must be a positive number, got 'x'"),
        (lambda m: _VI(m, epsilon=float("nan")), "epsilon"),
        (lambda m: _VI(m, max_iter=0), "max_iter must be an integer >= 1, got 0"),
        (lambda m: _VI(m, max_iter=2.5), "max_iter must be an integer >= 1, got 2.5"),
        (lambda m: _VI(m, variant="jacobian"), "variant must be 'jacobi' or"),
        (lambda m: _VI(m, V0=np.zeros(5)), r"V0 must have shape (6,), got (5,)"),
        (lambda m: _VI(m, V0=[0, 0, np.nan, 0, 0, 0]), "V0[2] = nan is not finite"),
        (lambda m: prioritized_sweeping(m, V0=np.zeros((6, 1))), "V0 must have shape (6,)"),
        (lambda m: prioritized_sweeping(m, epsilon=0.0), "epsilon"),
        (lambda m: prioritized_sweeping(m, max_updates=0), "max_updates must be an integer >= 1"),
        (lambda m: _PI(m, evaluation="approx"), "evaluation must be 'exact' or"),
        (lambda m: _PI(m, eval_sweeps=-1), "eval_sweeps must be an integer >= 0"),
        (lambda m: _PI(m, max_iter=True), "max_iter must be an integer >= 1"),
        (lambda m: _PI(m, policy0=np.zeros(6)), "policy0 must hold integer"),
        (lambda m: _FH(m, 0), "horizon must be an integer >= 1, got 0"),
        (lambda m: _FH(m, 2.0), "horizon must be an integer >= 1, got 2.0"),
        (lambda m: _FH(m, True), "horizon must be an integer >= 1, got True"),
        (lambda m: relative_value_iteration(m, tau=0), "tau must be in (0, 1], got 0"),
        (lambda m: relative_value_iteration(m, tau=1.5), "tau must be in (0, 1], got 1.5"),
        (lambda m: relative_value_iteration(m, reference_state=6), "reference_state must be a"),
        (lambda m: relative_value_iteration(m, reference_state=-1), "in [0, 6), got -1"),
        (lambda m: relative_value_iteration(m, epsilon=-1), "epsilon"),
        (lambda m: _VI("not an mdp"), "mdp must be a TabularMDP, got str"),
    ],
)
def test_bad_parameters_name_the_field(call: Any, fragment: str) -> None:
    mdp = random_mdp(52, 6, 2, 2, gamma=0.9)
    with pytest.raises(MDPError, match=re.escape(fragment)):
        call(mdp)


# --------------------------------------------------------------------------- properties


@st.composite
def small_mdps(draw: st.DrawFn) -> TabularMDP:
    S = draw(st.integers(1, 30))
    A = draw(st.integers(1, 4))
    K = draw(st.integers(1, 3))
    gamma = draw(st.floats(0.5, 0.99))
    n_term = draw(st.integers(0, min(2, S - 1)))
    return random_mdp(draw(st.integers(0, 2**32 - 1)), S, A, K, gamma, n_terminal=n_term)


@settings(max_examples=50, deadline=None)
@given(mdp=small_mdps(), variant=st.sampled_from(["jacobi", "gauss-seidel"]))
def test_property_value_iteration_within_epsilon_of_policy_iteration(
    mdp: TabularMDP, variant: str
) -> None:
    exact = policy_iteration(mdp)
    vi = value_iteration(mdp, epsilon=EPS, variant=variant)  # type: ignore[arg-type]
    assert vi.converged
    assert np.abs(vi.V - exact.V).max() < EPS + 1e-12
    ps = prioritized_sweeping(mdp, epsilon=EPS)
    assert np.abs(ps.V - exact.V).max() < EPS + 1e-12
    mpi = policy_iteration(mdp, evaluation="modified", eval_sweeps=3, epsilon=EPS)
    assert np.abs(mpi.V - exact.V).max() < EPS + 1e-12


@settings(max_examples=50, deadline=None)
@given(mdp=small_mdps(), variant=st.sampled_from(["jacobi", "gauss-seidel"]))
def test_property_value_iteration_bellman_residual_bound(mdp: TabularMDP, variant: str) -> None:
    # stopping at ||V_{n+1} - V_n|| < eps (1 - gamma) / gamma gives
    # ||T V_{n+1} - V_{n+1}|| <= gamma ||V_{n+1} - V_n|| < eps (1 - gamma)
    vi = value_iteration(mdp, epsilon=EPS, variant=variant)  # type: ignore[arg-type]
    assert mdp.bellman_residual(vi.V) < EPS * (1 - mdp.gamma) + 1e-12


@settings(max_examples=50, deadline=None)
@given(mdp=small_mdps(), modified=st.booleans())
def test_property_policy_iteration_is_greedy_for_its_own_values(
    mdp: TabularMDP, modified: bool
) -> None:
    res = policy_iteration(mdp, evaluation="modified" if modified else "exact")
    assert res.converged
    Q = mdp.q_values(res.V)
    chosen = Q[np.arange(mdp.n_states), res.policy]
    assert (chosen >= Q.max(axis=1) - 1e-9).all()


def _phased(seed: int, sizes: tuple[int, ...], K: int = 3, gamma: float = 0.95) -> TabularMDP:
    """A random model whose states come in blocks of `sizes`, each block moving only within
    itself or to later blocks (a model of phases done in order), with an absorbing last
    state."""
    rng = np.random.default_rng(seed)
    S, A = sum(sizes) + 1, 4
    starts = np.cumsum((0, *sizes))[:-1]
    lo = np.repeat(starts, sizes)
    ns = np.empty((S, A, K), dtype=np.int64)
    for s in range(S - 1):
        ns[s] = rng.integers(lo[s], S, size=(A, K))
    ns[-1] = S - 1
    pr = rng.dirichlet(np.ones(K), size=(S, A))
    rw = rng.normal(size=(S, A))
    rw[-1] = 0.0
    terminal = np.zeros(S, dtype=bool)
    terminal[-1] = True
    return TabularMDP(ns, pr, rw, gamma, terminal)


def test_value_iteration_by_blocks_is_within_epsilon_of_policy_iteration() -> None:
    mdp = _phased(5, (60, 80, 50))
    blocks = np.array([0, 60, 140, 190])
    ref = policy_iteration(mdp)
    res = value_iteration(mdp, epsilon=EPS, blocks=blocks)
    assert res.converged
    assert np.max(np.abs(res.V - ref.V)) < EPS
    v_pi = policy_evaluation(mdp, res.policy)
    assert np.all(v_pi >= ref.V - 2 * EPS)


def test_value_iteration_by_blocks_warm_start_after_a_change_in_the_first_block() -> None:
    """Rewards change in the first block only: the later blocks' warm values are final and
    stay within epsilon of themselves, and block 0 converges to the new optimum."""
    sizes = (300, 300, 300)
    mdp = _phased(6, sizes)
    blocks = np.array([0, 300, 600, 900])
    V_old = value_iteration(mdp, epsilon=EPS).V
    rw = mdp.reward.copy()
    rw[:300] += np.random.default_rng(7).normal(scale=0.5, size=(300, mdp.n_actions))
    changed = TabularMDP(mdp.next_state, mdp.prob, rw, mdp.gamma, mdp.terminal_mask)
    plain = value_iteration(changed, epsilon=EPS, V0=V_old)
    by_blocks = value_iteration(changed, epsilon=EPS, V0=V_old, blocks=blocks)
    ref = policy_iteration(changed)
    assert np.max(np.abs(by_blocks.V - ref.V)) < EPS
    assert np.max(np.abs(plain.V - ref.V)) < EPS
    assert by_blocks.bellman_residual < EPS * (1 - mdp.gamma)
    assert np.max(np.abs(by_blocks.V[300:] - V_old[300:])) < EPS
    assert np.max(np.abs(by_blocks.V[:300] - V_old[:300])) > 0.1  # block 0 did change


@pytest.mark.parametrize(
    ("blocks", "kwargs", "fragment"),
    [
        ([0, 100, 60], {}, "increase strictly"),
        ([5, 60], {}, "start at 0"),
        ([0, 100], {}, "in an earlier block"),
        ([0.0, 60.0], {}, "integer"),
        ([0, 60], {"variant": "gauss-seidel"}, "jacobi"),
        ([0, 60], {"parallel": True}, "jacobi"),
    ],
)
def test_value_iteration_blocks_are_checked(blocks: Any, kwargs: Any, fragment: str) -> None:
    mdp = _phased(8, (60, 80, 50))
    with pytest.raises(MDPError, match=fragment):
        value_iteration(mdp, blocks=np.array(blocks), **kwargs)
