"""Stochastic shortest paths (gamma = 1 with terminal states), stochastic policy
evaluation and action masks in the planners (auvplan.mdp.planners)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from auvplan.mdp import (
    MDPError,
    TabularMDP,
    dyna_q,
    finite_horizon,
    policy_evaluation,
    policy_iteration,
    prioritized_sweeping,
    proper_policy,
    q_learning,
    relative_value_iteration,
    sarsa,
    td0,
    value_iteration,
)

# --------------------------------------------------------------------------- problems


def random_ssp(seed: int, S: int = 40, A: int = 3, K: int = 3, p_end: float = 0.05) -> TabularMDP:
    """A random SSP, proper by construction: every action ends with probability >= p_end
    (in the last state, terminal); rewards are negative costs."""
    rng = np.random.default_rng(seed)
    ns = rng.integers(0, S - 1, size=(S, A, K + 1)).astype(np.int32)
    ns[:, :, K] = S - 1
    w = rng.random((S, A, K)) + 0.1
    prob = np.empty((S, A, K + 1))
    prob[:, :, :K] = (1.0 - p_end) * w / w.sum(axis=2, keepdims=True)
    prob[:, :, K] = p_end
    reward = -rng.uniform(0.1, 1.0, size=(S, A))
    terminal = np.zeros(S, dtype=bool)
    terminal[-1] = True
    return TabularMDP(ns, prob, reward, 1.0, terminal)


UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
MOVES = ((-1, 0), (0, 1), (1, 0), (0, -1))


def gridworld(rows: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
    """The deterministic successor table of a grid (a move off the grid stays put)."""
    ns = np.zeros((rows * cols, 4), dtype=np.int64)
    for r in range(rows):
        for c in range(cols):
            for a, (dr, dc) in enumerate(MOVES):
                r2, c2 = min(max(r + dr, 0), rows - 1), min(max(c + dc, 0), cols - 1)
                ns[r * cols + c, a] = r2 * cols + c2
    return ns, np.full((rows * cols, 4), -1.0)


def sutton_barto_4x4() -> TabularMDP:
    """Example 4.1 of Sutton & Barto (2018): corners 0 and 15 terminal, reward -1 a move."""
    ns, rw = gridworld(4, 4)
    term = np.zeros(16, dtype=bool)
    term[[0, 15]] = True
    return TabularMDP.deterministic(ns, rw, 1.0, term)


def cliff_walking() -> tuple[TabularMDP, int]:
    """Example 6.6 of Sutton & Barto: 4 x 12, start (3, 0), goal (3, 11); stepping into the
    cliff (3, 1..10) costs -100 and sends the agent back to the start."""
    ns, rw = gridworld(4, 12)
    start, goal = 36, 47
    cliff = set(range(37, 47))
    for s in range(48):
        for a in range(4):
            if int(ns[s, a]) in cliff:
                ns[s, a], rw[s, a] = start, -100.0
    term = np.zeros(48, dtype=bool)
    term[goal] = True
    term[list(cliff)] = True  # never entered; absorbing so they need no path out
    return TabularMDP.deterministic(ns, rw, 1.0, term), start


def gamblers_problem(p_h: float = 0.4) -> TabularMDP:
    """Example 4.3 of Sutton & Barto: capital 0..100, stake a + 1 in 1..min(s, 100 - s)
    (the other stakes masked), reward +1 on reaching 100; 0 and 100 terminal."""
    S, A = 101, 50
    ns = np.zeros((S, A, 2), dtype=np.int32)
    prob = np.zeros((S, A, 2))
    rw = np.zeros((S, A))
    mask = np.zeros((S, A), dtype=bool)
    prob[[0, 100], :, 0] = 1.0
    ns[100] = 100
    for s in range(1, 100):
        for a in range(A):
            stake = a + 1
            if stake > min(s, 100 - s):
                ns[s, a] = s, s
                prob[s, a] = 1.0, 0.0
                continue
            mask[s, a] = True
            ns[s, a] = s + stake, s - stake
            prob[s, a] = p_h, 1.0 - p_h
            rw[s, a] = p_h if s + stake == 100 else 0.0
    term = np.zeros(S, dtype=bool)
    term[[0, 100]] = True
    return TabularMDP(ns, prob, rw, 1.0, term, action_mask=mask)


# --------------------------------------------------------------------------- SSP solutions


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_ssp_value_and_policy_iteration_agree(seed: int) -> None:
    mdp = random_ssp(seed)
    vi = value_iteration(mdp, epsilon=1e-10)
    gs = value_iteration(mdp, epsilon=1e-10, variant="gauss-seidel")
    pi = policy_iteration(mdp)
    mpi = policy_iteration(mdp, evaluation="modified", epsilon=1e-10)
    assert vi.converged and pi.converged and mpi.converged
    for V in (gs.V, pi.V, mpi.V):
        np.testing.assert_allclose(V, vi.V, atol=1e-6)
    # the greedy policy is optimal: its exact value is V*
    np.testing.assert_allclose(policy_evaluation(mdp, vi.policy), pi.V, atol=1e-6)
    assert mdp.bellman_residual(pi.V) < 1e-9


def test_sutton_barto_example_4_1_random_policy_values() -> None:
    mdp = sutton_barto_4x4()
    V = policy_evaluation(mdp, np.full((16, 4), 0.25))
    expected = [0, -14, -20, -22, -14, -18, -20, -20, -20, -20, -18, -14, -22, -20, -14, 0]
    np.testing.assert_allclose(V, expected, atol=1e-9)
    # and the optimal values are minus the Manhattan distance to the nearest corner
    r, c = np.divmod(np.arange(16), 4)
    dist = np.minimum(r + c, 6 - r - c)
    np.testing.assert_allclose(value_iteration(mdp).V, -dist)
    np.testing.assert_allclose(policy_iteration(mdp).V, -dist)


def test_cliff_walking_optimal_return() -> None:
    mdp, start = cliff_walking()
    for res in (value_iteration(mdp), policy_iteration(mdp)):
        assert res.V[start] == pytest.approx(-13.0)
    assert value_iteration(mdp).policy[start] == UP


def test_gamblers_problem_value_curve() -> None:
    mdp = gamblers_problem(0.4)
    vi = value_iteration(mdp, epsilon=1e-12)
    V = vi.V
    assert vi.converged
    assert V[50] == pytest.approx(0.4, abs=1e-9)
    assert V[25] == pytest.approx(0.16, abs=1e-9)
    assert V[75] == pytest.approx(0.64, abs=1e-9)
    assert np.all(np.diff(V[1:100]) >= -1e-12)  # more capital never hurts
    assert np.all(V[1:100] <= np.arange(1, 100) / 100 + 1e-12)  # p_h < 0.5: below fair
    assert vi.policy[50] == 49  # stake everything at 50
    assert np.all(mdp.action_mask[np.arange(101), vi.policy])  # only legal stakes
    np.testing.assert_allclose(policy_iteration(mdp).V, V, atol=1e-9)


def test_proper_policy_terminates_everywhere() -> None:
    mdp, _start = cliff_walking()
    pi = proper_policy(mdp)
    assert np.isfinite(policy_evaluation(mdp, pi)).all()


# --------------------------------------------------------------------------- improper problems


def test_a_state_that_cannot_terminate_is_named() -> None:
    # state 2 only loops on itself; 0 -> 1 -> goal 3
    ns = [[1, 2], [3, 3], [2, 2], [3, 3]]
    mdp = TabularMDP.deterministic(ns, np.full((4, 2), -1.0), 1.0, [False, False, False, True])
    for call in (value_iteration, policy_iteration):
        with pytest.raises(MDPError, match=r"improper.*state 2 cannot"):
            call(mdp)


def test_masking_the_only_way_out_makes_the_problem_improper() -> None:
    ns = [[1, 0], [2, 1], [2, 2]]
    mask = np.array([[True, True], [False, True], [True, True]])
    mdp = TabularMDP.deterministic(ns, np.full((3, 2), -1.0), 1.0, [False, False, True], None,
                                   mask)
    with pytest.raises(MDPError, match=r"improper.*state 0 cannot"):
        value_iteration(mdp)


def _positive_loop() -> TabularMDP:
    # state 0: action 0 loops with reward +1 forever, action 1 ends (reward 0)
    return TabularMDP.deterministic([[0, 1], [1, 1]], [[1.0, 0.0], [0.0, 0.0]], 1.0,
                                    [False, True])


def test_value_iteration_reports_diverging_values() -> None:
    with pytest.raises(MDPError, match=r"gamma = 1 did not converge.*diverge"):
        value_iteration(_positive_loop(), max_iter=500)


def test_policy_iteration_reports_an_improper_policy() -> None:
    with pytest.raises(MDPError, match=r"state 0 does not"):
        policy_iteration(_positive_loop())


def test_slow_but_finite_values_are_not_called_divergent() -> None:
    # a 0.999 self-loop with reward -1: V = -1000, reached slowly
    mdp = TabularMDP([[[0, 1]], [[1, 1]]], [[[0.999, 0.001]], [[1.0, 0.0]]], [[-1.0], [0.0]],
                     1.0, [False, True])
    res = value_iteration(mdp, max_iter=50)
    assert not res.converged and res.stopped_by == "max_iter"
    assert value_iteration(mdp, epsilon=1e-9).V[0] == pytest.approx(-1000.0, abs=1e-5)


def test_policy_evaluation_names_a_state_of_a_stochastic_policy_that_never_ends() -> None:
    mdp = _positive_loop()
    with pytest.raises(MDPError, match=r"state 0 does not"):
        policy_evaluation(mdp, np.array([[1.0, 0.0], [1.0, 0.0]]))
    V = policy_evaluation(mdp, np.array([[0.5, 0.5], [1.0, 0.0]]))
    assert V[0] == pytest.approx(1.0)  # sum_t 0.5^(t+1) of reward 1


# --------------------------------------------------------------------------- stochastic policies


def test_one_hot_stochastic_policy_equals_deterministic() -> None:
    mdp = random_ssp(7).with_gamma(0.9)
    rng = np.random.default_rng(0)
    pi = rng.integers(0, 3, size=mdp.n_states)
    np.testing.assert_allclose(
        policy_evaluation(mdp, np.eye(3)[pi]), policy_evaluation(mdp, pi), atol=1e-12
    )


def test_stochastic_policy_value_solves_its_bellman_equation() -> None:
    mdp = random_ssp(8)
    rng = np.random.default_rng(1)
    pi = rng.random((mdp.n_states, 3))
    pi /= pi.sum(axis=1, keepdims=True)
    V = policy_evaluation(mdp, pi)
    Q = mdp.q_values(V)
    live = ~mdp.terminal_mask
    np.testing.assert_allclose((pi * Q).sum(axis=1)[live], V[live], atol=1e-9)


@pytest.mark.parametrize(
    ("policy", "fragment"),
    [
        (np.full((4, 3), 1 / 3), r"shape \(S, A\) = \(4, 2\), got \(4, 3\)"),
        (np.array([[0.5, 0.5]] * 3 + [[np.nan, 1.0]]), r"policy\[3, 0\] = nan is not finite"),
        (np.array([[1.5, -0.5]] + [[0.5, 0.5]] * 3), r"policy\[0, 1\] = -0.5 is negative"),
        (np.array([[0.5, 0.4]] + [[0.5, 0.5]] * 3), r"policy\[0\] sums to 0.9"),
    ],
)
def test_stochastic_policy_validation(policy: Any, fragment: str) -> None:
    mdp = TabularMDP.deterministic([[1, 0], [2, 1], [3, 2], [3, 3]], np.full((4, 2), -1.0), 0.9)
    with pytest.raises(MDPError, match=fragment):
        policy_evaluation(mdp, policy)


# --------------------------------------------------------------------------- action masks


def _shortcut(masked: bool, gamma: float = 1.0) -> TabularMDP:
    """0 --a0--> goal 2 (reward -1) or 0 --a1--> 1 --> goal (reward -1 each)."""
    mask = np.array([[False, True], [True, True], [True, True]]) if masked else None
    return TabularMDP.deterministic([[2, 1], [2, 2], [2, 2]], np.full((3, 2), -1.0), gamma,
                                    [False, False, True], None, mask)


@pytest.mark.parametrize(
    "solve",
    [
        lambda m: value_iteration(m),
        lambda m: value_iteration(m, variant="gauss-seidel"),
        lambda m: value_iteration(m, variant="symmetric-gauss-seidel"),
        lambda m: value_iteration(m, parallel=True),
        lambda m: policy_iteration(m),
        lambda m: policy_iteration(m, evaluation="modified"),
        lambda m: prioritized_sweeping(m.with_gamma(0.99)),
        lambda m: value_iteration(m.with_gamma(0.99)),
    ],
)
def test_mask_changes_the_optimal_policy(solve: Any) -> None:
    free, masked = solve(_shortcut(False)), solve(_shortcut(True))
    assert free.policy[0] == 0 and masked.policy[0] == 1
    assert masked.V[0] < free.V[0]
    assert masked.Q[0, 0] == -np.inf and np.isfinite(masked.V).all()


def test_mask_in_finite_horizon_and_relative_value_iteration() -> None:
    fh = finite_horizon(_shortcut(True), 3)
    assert fh.policy[0, 0] == 1 and fh.V[0, 0] == -2.0
    # average reward: 0 <-> 1, staying in 0 pays 1 but is masked
    ns = [[0, 1], [0, 1]]
    rw = [[1.0, 0.0], [0.5, 0.0]]
    free = relative_value_iteration(TabularMDP.deterministic(ns, rw, 1.0))
    mask = np.array([[False, True], [True, True]])
    masked = relative_value_iteration(TabularMDP.deterministic(ns, rw, 1.0, None, None, mask))
    assert free.gain == pytest.approx(1.0, abs=1e-5)
    assert masked.gain == pytest.approx(0.25, abs=1e-5)
    assert masked.policy[0] == 1


def test_unmasked_model_uses_the_reward_array_itself() -> None:
    mdp = _shortcut(False)
    assert mdp.effective_reward is mdp.reward
    eff = _shortcut(True).effective_reward
    assert eff[0, 0] == -np.inf and eff[0, 1] == -1.0


def test_a_policy_using_a_masked_action_is_refused() -> None:
    mdp = _shortcut(True)
    with pytest.raises(MDPError, match=r"policy\[0\] = 0 is a masked action of state 0"):
        policy_evaluation(mdp, np.array([0, 0, 0]))
    with pytest.raises(MDPError, match=r"policy\[0, 0\] = 0.5 puts probability on a masked"):
        policy_evaluation(mdp, np.array([[0.5, 0.5], [1.0, 0.0], [1.0, 0.0]]))
    with pytest.raises(MDPError, match=r"policy0\[0\] = 0 is a masked action"):
        policy_iteration(mdp, policy0=np.array([0, 0, 0]))


@pytest.mark.parametrize(
    ("mask", "fragment"),
    [
        (np.ones((3, 3), dtype=bool), r"action_mask must have shape \(S, A\) = \(3, 2\)"),
        (np.ones((3, 2), dtype=int), "action_mask must be a boolean array, got dtype int"),
        (np.array([[True, True], [False, False], [True, True]]),
         r"action_mask\[1\] masks every action of non-terminal state 1"),
    ],
)
def test_mask_validation(mask: Any, fragment: str) -> None:
    with pytest.raises(MDPError, match=fragment):
        TabularMDP.deterministic([[2, 1], [2, 2], [2, 2]], np.full((3, 2), -1.0), 1.0,
                                 [False, False, True], None, mask)


def test_terminal_rows_of_a_mask_are_allowed_and_conversions_keep_the_mask() -> None:
    mask = np.array([[False, True], [True, True], [False, False]])  # 2 is terminal
    mdp = TabularMDP.deterministic([[2, 1], [2, 2], [2, 2]], np.full((3, 2), -1.0), 1.0,
                                   [False, False, True], None, mask)
    assert mdp.action_mask is not None and mdp.action_mask[2].all()
    assert not mask[2].any()  # the caller's array is not touched
    P = np.zeros((2, 3, 3))
    for s, (a0, a1) in enumerate([[2, 1], [2, 2], [2, 2]]):
        P[0, s, a0] = P[1, s, a1] = 1.0
    dense = TabularMDP.from_dense(P, np.full((3, 2), -1.0), 1.0, [False, False, True], None, mask)
    sparse = TabularMDP.from_sparse(list(P), np.full((3, 2), -1.0), 1.0, [False, False, True],
                                    None, mask)
    for m in (dense, sparse, mdp.with_gamma(0.9)):
        assert m.action_mask is not None
        np.testing.assert_array_equal(m.action_mask, mdp.action_mask)
    assert value_iteration(dense).V[0] == -2.0


# --------------------------------------------------------------------------- masks in learners


def _tempting() -> TabularMDP:
    """0 --a0--> goal 2 with reward +100 (masked), 0 --a1--> 1 --a0/a1--> goal (-1 each)."""
    mask = np.array([[False, True], [True, True], [True, True]])
    return TabularMDP.deterministic([[2, 1], [2, 2], [2, 2]], [[100.0, -1.0], [-1.0, -1.0],
                                    [0.0, 0.0]], 0.9, [False, False, True], None, mask)


@pytest.mark.parametrize("learn", [q_learning, sarsa, dyna_q])
@pytest.mark.parametrize("epsilon", [0.0, 0.5, 1.0])
def test_learners_never_take_a_masked_action(learn: Any, epsilon: float) -> None:
    mdp = _tempting()
    res = learn(mdp, n_steps=2000, epsilon=epsilon, seed=1, start=0)
    assert res.Q[0, 0] == -np.inf  # never updated, so never taken
    assert res.policy[0] == 1
    assert np.all(res.episode_returns == -2.0)  # the +100 was never collected
    np.testing.assert_allclose(res.Q[0, 1], -1.9, atol=1e-6)


def test_learners_without_a_mask_are_unchanged_by_the_mask_code() -> None:
    free = TabularMDP.deterministic([[2, 1], [2, 2], [2, 2]], [[100.0, -1.0], [-1.0, -1.0],
                                    [0.0, 0.0]], 0.9, [False, False, True])
    res = q_learning(free, n_steps=500, epsilon=0.5, seed=1, start=0)
    assert np.isfinite(res.Q).all() and res.policy[0] == 0
    assert (res.episode_returns == 100.0).any()


def test_td0_refuses_a_policy_with_a_masked_action() -> None:
    mdp = _tempting()
    with pytest.raises(MDPError, match=r"policy\[0\] = 0 is a masked action of state 0"):
        td0(mdp, np.array([0, 0, 0]), n_steps=10, alpha=0.1, seed=0, start=0)
    V = td0(mdp, np.array([1, 0, 0]), n_steps=2000, alpha=0.1, seed=0, start=0).V
    assert V[0] == pytest.approx(-1.9, abs=1e-6)
