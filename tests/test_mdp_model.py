"""Validation and conversions of TabularMDP."""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np
import pytest
import scipy.sparse as sp

from auvplan.errors import AuvplanError
from auvplan.mdp import MDPError, TabularMDP
from conftest import dense_arrays, random_mdp


def _arrays(S: int = 5, A: int = 2, K: int = 2) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ns = (np.arange(S)[:, None, None] + np.arange(1, K + 1)[None, None, :]) % S
    ns = np.broadcast_to(ns, (S, A, K)).astype(np.int32).copy()
    pr = np.full((S, A, K), 1.0 / K)
    rw = np.arange(S * A, dtype=float).reshape(S, A)
    return ns, pr, rw


def test_valid_arrays_build() -> None:
    ns, pr, rw = _arrays()
    mdp = TabularMDP(ns, pr, rw, 0.9)
    assert (mdp.n_states, mdp.n_actions, mdp.n_successors) == (5, 2, 2)
    assert mdp.next_state.dtype == np.int32
    assert not mdp.terminal_mask.any()


def test_mdperror_is_a_value_error_and_auvplan_error() -> None:
    assert issubclass(MDPError, ValueError)
    assert issubclass(MDPError, AuvplanError)
    with pytest.raises(ValueError):
        TabularMDP(*_arrays(), gamma=0)


@pytest.mark.parametrize(
    ("change", "fragment"),
    [
        (lambda ns, pr, rw: (ns[:, :, 0], pr, rw), "next_state must have shape (S, A, K)"),
        (lambda ns, pr, rw: (ns, pr[:, :1], rw), "prob must have the shape"),
        (lambda ns, pr, rw: (ns, pr, rw[:, :1]), "reward must have shape (S, A)"),
        (lambda ns, pr, rw: (ns[:0], pr[:0], rw[:0]), "at least one state"),
        (lambda ns, pr, rw: (ns.astype(float), pr, rw), "must hold integers"),
    ],
)
def test_bad_shapes_and_dtypes(
    change: Callable[..., tuple[np.ndarray, ...]], fragment: str
) -> None:
    ns, pr, rw = change(*_arrays())
    with pytest.raises(MDPError, match=re.escape(fragment)):
        TabularMDP(ns, pr, rw, 0.9)


def test_rows_not_summing_to_one_name_the_pair() -> None:
    ns, pr, rw = _arrays()
    pr[3, 1, 0] = 0.4
    with pytest.raises(MDPError, match=r"state 3, action 1 sum to 0\.9"):
        TabularMDP(ns, pr, rw, 0.9)


def test_row_sum_within_tolerance_is_accepted() -> None:
    ns, pr, rw = _arrays()
    pr[2, 0, 0] += 5e-10
    TabularMDP(ns, pr, rw, 0.9)
    pr[2, 0, 0] += 1e-8
    with pytest.raises(MDPError, match="state 2, action 0"):
        TabularMDP(ns, pr, rw, 0.9)


def test_negative_probability() -> None:
    ns, pr, rw = _arrays()
    pr[1, 0] = [1.5, -0.5]
    with pytest.raises(MDPError, match=r"prob\[1, 0, 1\] = -0\.5 is negative"):
        TabularMDP(ns, pr, rw, 0.9)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_reward(bad: float) -> None:
    ns, pr, rw = _arrays()
    rw[4, 1] = bad
    with pytest.raises(MDPError, match=r"reward\[4, 1\] = .* is not finite"):
        TabularMDP(ns, pr, rw, 0.9)


def test_non_finite_probability() -> None:
    ns, pr, rw = _arrays()
    pr[0, 1, 1] = np.nan
    with pytest.raises(MDPError, match=r"prob\[0, 1, 1\] = nan is not finite"):
        TabularMDP(ns, pr, rw, 0.9)


@pytest.mark.parametrize("bad", [-1, 5, 100])
def test_successor_index_out_of_range(bad: int) -> None:
    ns, pr, rw = _arrays()
    ns[2, 1, 0] = bad
    with pytest.raises(MDPError, match=rf"next_state\[2, 1, 0\] = {bad} is out of range \[0, 5\)"):
        TabularMDP(ns, pr, rw, 0.9)


@pytest.mark.parametrize("gamma", [0, -1, 1.5, "x", None, float("nan")])
def test_gamma_out_of_range(gamma: object) -> None:
    with pytest.raises(MDPError, match="gamma"):
        TabularMDP(*_arrays(), gamma=gamma)  # type: ignore[arg-type]


def test_gamma_one_is_a_valid_model() -> None:
    assert TabularMDP(*_arrays(), gamma=1).gamma == 1.0


def test_bad_terminal_shape_and_dtype() -> None:
    with pytest.raises(MDPError, match=r"terminal must have shape \(5,\)"):
        TabularMDP(*_arrays(), gamma=0.9, terminal=np.zeros(4, dtype=bool))
    with pytest.raises(MDPError, match="terminal must be a boolean array"):
        TabularMDP(*_arrays(), gamma=0.9, terminal=np.zeros(5, dtype=int))


def test_action_names_count() -> None:
    mdp = TabularMDP(*_arrays(), gamma=0.9, action_names=("a", "b"))
    assert mdp.action_names == ("a", "b")
    with pytest.raises(MDPError, match="action_names has 3 names for 2 actions"):
        TabularMDP(*_arrays(), gamma=0.9, action_names=("a", "b", "c"))


def test_terminal_states_become_absorbing_with_zero_reward() -> None:
    ns, pr, rw = _arrays()
    term = np.array([False, True, False, False, True])
    mdp = TabularMDP(ns, pr, rw, 0.9, term)
    for t in (1, 4):
        assert (mdp.next_state[t, :, 0] == t).all()
        assert (mdp.prob[t, :, 0] == 1.0).all()
        assert (mdp.prob[t, :, 1:] == 0.0).all()
        assert (mdp.reward[t] == 0.0).all()
    np.testing.assert_array_equal(mdp.reward[[0, 2, 3]], rw[[0, 2, 3]])
    # the caller's arrays are not modified
    assert rw[1, 0] == 2.0 and ns[1, 0, 0] == 2


def test_deterministic_constructor() -> None:
    mdp = TabularMDP.deterministic([[1, 0], [1, 1]], [[0.0, 1.0], [2.0, 3.0]], 0.5)
    assert mdp.n_successors == 1
    np.testing.assert_array_equal(mdp.prob, np.ones((2, 2, 1)))
    with pytest.raises(MDPError, match=r"next_state must have shape \(S, A\)"):
        TabularMDP.deterministic([1, 0], [0.0, 1.0], 0.5)


# --------------------------------------------------------------------------- conversions


@pytest.mark.parametrize("K", [2, None])
def test_sparse_round_trip(K: int | None) -> None:
    mdp = random_mdp(3, 12, 3, n_successors=K, gamma=0.8)
    P = mdp.to_sparse()
    assert len(P) == 3 and all(sp.issparse(m) and m.shape == (12, 12) for m in P)
    back = TabularMDP.from_sparse(P, mdp.reward, 0.8)
    np.testing.assert_allclose(
        np.stack([m.toarray() for m in back.to_sparse()]), np.stack([m.toarray() for m in P])
    )
    np.testing.assert_array_equal(back.reward, mdp.reward)
    V = np.linspace(-1, 1, 12)
    np.testing.assert_allclose(back.q_values(V), mdp.q_values(V))


def test_from_dense_matches_pymdptoolbox_layout() -> None:
    mdp = random_mdp(4, 6, 2, n_successors=3, gamma=0.9)
    P, R = dense_arrays(mdp)
    back = TabularMDP.from_dense(P, R, 0.9)
    np.testing.assert_allclose(dense_arrays(back)[0], P)
    np.testing.assert_allclose(back.reward, R)
    # q_values agrees with the dense formula R + gamma P V
    V = np.arange(6.0)
    np.testing.assert_allclose(back.q_values(V), R + 0.9 * np.einsum("ast,t->sa", P, V))


def test_from_dense_with_transition_rewards() -> None:
    rng = np.random.default_rng(1)
    A, S = 2, 4
    P = rng.random((A, S, S))
    P /= P.sum(axis=2, keepdims=True)
    r = rng.normal(size=(A, S, S))
    mdp = TabularMDP.from_dense(P, r, 0.9)
    np.testing.assert_allclose(mdp.reward, (P * r).sum(axis=2).T)
    mdp_vec = TabularMDP.from_dense(P, np.arange(S, dtype=float), 0.9)
    np.testing.assert_array_equal(mdp_vec.reward, np.repeat(np.arange(S)[:, None], A, 1))


def test_from_dense_validation() -> None:
    with pytest.raises(MDPError, match=r"P must have shape \(A, S, S\)"):
        TabularMDP.from_dense(np.ones((2, 3, 4)) / 4, np.zeros((3, 2)), 0.9)
    P = np.stack([np.eye(3), np.eye(3)])
    with pytest.raises(MDPError, match=r"R must have shape"):
        TabularMDP.from_dense(P, np.zeros((2, 3)), 0.9)
    P[1, 2] = 0.0  # an empty row
    with pytest.raises(MDPError, match=r"state 2, action 1 sum to 0\.0"):
        TabularMDP.from_dense(P, np.zeros((3, 2)), 0.9)


def test_policy_matrix_and_check_policy() -> None:
    mdp = random_mdp(5, 7, 3, n_successors=2)
    pi = np.array([0, 1, 2, 0, 1, 2, 0])
    P, _ = dense_arrays(mdp)
    np.testing.assert_allclose(mdp.policy_matrix(pi).toarray(), P[pi, np.arange(7)])
    with pytest.raises(MDPError, match=r"policy\[2\] = 3 is not an action in \[0, 3\)"):
        mdp.check_policy(np.array([0, 0, 3, 0, 0, 0, 0]))
    with pytest.raises(MDPError, match=r"must have shape \(7,\)"):
        mdp.check_policy(np.zeros(6, dtype=int))
    with pytest.raises(MDPError, match="integer actions"):
        mdp.check_policy(np.zeros(7))


def test_bellman_residual_and_q_values_shape_check() -> None:
    mdp = random_mdp(6, 5, 2, n_successors=2)
    V = np.zeros(5)
    assert mdp.bellman_residual(V) == pytest.approx(np.abs(mdp.reward.max(axis=1)).max())
    with pytest.raises(MDPError, match=r"V must have shape \(5,\)"):
        mdp.q_values(np.zeros(4))


def test_from_sparse_leaves_the_callers_matrices_alone() -> None:
    # unsorted indices with a duplicate entry: from_sparse must sum it on its own copy
    m = sp.csr_matrix(
        (np.array([0.25, 0.25, 0.5, 1.0]), np.array([1, 1, 0, 0]), np.array([0, 3, 4])),
        shape=(2, 2),
    )
    indices, data = m.indices.copy(), m.data.copy()
    mdp = TabularMDP.from_sparse([m], np.zeros((2, 1)), 0.9)
    np.testing.assert_array_equal(m.indices, indices)
    np.testing.assert_array_equal(m.data, data)
    assert m.nnz == 4
    np.testing.assert_allclose(mdp.to_sparse()[0].toarray(), [[0.5, 0.5], [1.0, 0.0]])
