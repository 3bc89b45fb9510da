"""Every fast path gives the reference result.

* value iteration: each fast kernel (deterministic K = 1, general, parallel, forward and
  symmetric Gauss-Seidel) returns the reference kernel's V bit for bit, for every unrolled
  action count and for odd and even state counts; symmetric Gauss-Seidel matches a plain
  Python transcription; the public ``value_iteration`` variants agree with policy
  iteration within epsilon, with identical policies where the optimum is unique; the fused
  Q / policy / residual pass equals ``mdp.q_values``;
* learners: the constant-schedule fast path and the general schedule path learn
  bit-identical Q for a fixed seed (the design: the same arithmetic and the same random
  draws); the K = 1 sampling shortcut and the general sampler (which draws one more random
  number per step, so the streams differ by design) both learn the optimal policy;
* the benchmark peers (numpy loop, pymdptoolbox, pure-Python Q-learning) and the grid
  builders give the reference values and policies, and the benchmark harness writes its
  tables' rows as JSON.
No timing is asserted anywhere.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the benchmarks package

from benchmarks import common, grids, peers
from benchmarks.run import main as bench_main

from auvplan.mdp import (
    Exponential,
    Linear,
    MDPError,
    TabularMDP,
    dyna_q,
    policy_iteration,
    q_learning,
    sarsa,
    td0,
    value_iteration,
)
from auvplan.mdp import _kernels as K
from auvplan.mdp.planners import _unsigned, lower_bound_values
from conftest import random_mdp

EPS = 1e-6


def _det_mdp(seed: int, S: int, A: int, n_terminal: int = 1, gamma: float = 0.9) -> TabularMDP:
    rng = np.random.default_rng(seed)
    ns = rng.integers(0, S, size=(S, A))
    rw = rng.uniform(-1.0, 1.0, size=(S, A))
    term = np.zeros(S, dtype=bool)
    term[:n_terminal] = True
    return TabularMDP.deterministic(ns, rw, gamma, term)


def _threshold(mdp: TabularMDP, eps: float = EPS) -> float:
    return eps * (1.0 - mdp.gamma) / mdp.gamma


def _flat(mdp: TabularMDP) -> tuple[np.ndarray, np.ndarray]:
    return _unsigned(mdp.next_state).reshape(-1), mdp.reward.reshape(-1)


def _start(mdp: TabularMDP, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-3.0, 3.0, mdp.n_states)


# =========================================================================== VI kernels
DET_CASES = [(s, S, A) for s, (S, A) in enumerate(
    [(1, 1), (2, 3), (7, 4), (8, 6), (33, 6), (50, 8), (51, 5), (64, 7), (101, 9), (400, 2)])]


@pytest.mark.parametrize(("seed", "S", "A"), DET_CASES, ids=lambda c: str(c))
def test_deterministic_jacobi_kernel_is_bit_identical_to_the_reference(
    seed: int, S: int, A: int
) -> None:
    mdp = _det_mdp(seed, S, A)
    ns, rw = _flat(mdp)
    v0 = _start(mdp, seed)
    thr = _threshold(mdp)
    ref = K.vi_jacobi_k1(mdp.next_state[:, :, 0].copy(), mdp.prob[:, :, 0].copy(),
                         mdp.reward, mdp.gamma, v0, thr, 10_000)
    for got in (
        K.vi_jacobi_det(ns, rw, mdp.gamma, v0, thr, 10_000),
        K.vi_jacobi_det_parallel(ns, rw, mdp.gamma, v0, thr, 10_000),
        K.vi_jacobi_fast(_unsigned(mdp.next_state), mdp.prob, mdp.reward, mdp.gamma, v0,
                         thr, 10_000),
    ):
        np.testing.assert_array_equal(got[0], ref[0])
        assert got[1] == ref[1] and got[2] == ref[2]
    # a capped run stops at the same sweep with the same values
    capped = K.vi_jacobi_det(ns, rw, mdp.gamma, v0, thr, 3)
    ref_capped = K.vi_jacobi_k1(mdp.next_state[:, :, 0].copy(), mdp.prob[:, :, 0].copy(),
                                mdp.reward, mdp.gamma, v0, thr, 3)
    np.testing.assert_array_equal(capped[0], ref_capped[0])
    assert capped[1] == ref_capped[1]


@pytest.mark.parametrize(("seed", "S", "A"), DET_CASES, ids=lambda c: str(c))
def test_deterministic_gauss_seidel_kernel_is_bit_identical_to_the_reference(
    seed: int, S: int, A: int
) -> None:
    mdp = _det_mdp(seed, S, A)
    ns, rw = _flat(mdp)
    v0 = _start(mdp, seed)
    thr = _threshold(mdp)
    ref = K.vi_gauss_seidel(mdp.next_state, mdp.prob, mdp.reward, mdp.gamma, v0, thr, 10_000)
    got = K.vi_gauss_seidel_det(ns, rw, mdp.gamma, v0, thr, 10_000, False, 0)
    np.testing.assert_array_equal(got[0], ref[0])
    assert got[1:] == ref[1:]
    sym_ref = _python_gauss_seidel(mdp, v0, thr, 10_000, symmetric=True)
    sym = K.vi_gauss_seidel_det(ns, rw, mdp.gamma, v0, thr, 10_000, True, 0)
    np.testing.assert_array_equal(sym[0], sym_ref[0])
    assert sym[1:] == sym_ref[1:]


GEN_CASES = [(10, 9, 3, 2), (11, 40, 4, 3), (12, 41, 6, 5), (13, 300, 2, 1), (14, 25, 5, 25)]


@pytest.mark.parametrize(("seed", "S", "A", "Ksucc"), GEN_CASES, ids=lambda c: str(c))
def test_general_kernels_are_bit_identical_to_the_reference(
    seed: int, S: int, A: int, Ksucc: int
) -> None:
    mdp = random_mdp(seed, S, A, Ksucc, gamma=0.93, n_terminal=2)
    ns = _unsigned(mdp.next_state)
    v0 = _start(mdp, seed)
    thr = _threshold(mdp)
    args = (mdp.prob, mdp.reward, mdp.gamma, v0, thr, 10_000)
    ref = K.vi_jacobi(mdp.next_state, *args)
    for got in (K.vi_jacobi_fast(ns, *args), K.vi_jacobi_parallel(ns, *args)):
        np.testing.assert_array_equal(got[0], ref[0])
        assert got[1:] == ref[1:]
    ref_gs = K.vi_gauss_seidel(mdp.next_state, *args)
    gs = K.vi_gauss_seidel_fast(ns, *args, False, 0)
    np.testing.assert_array_equal(gs[0], ref_gs[0])
    assert gs[1:] == ref_gs[1:]
    sym_ref = _python_gauss_seidel(mdp, v0, thr, 10_000, symmetric=True)
    sym = K.vi_gauss_seidel_fast(ns, *args, True, 0)
    np.testing.assert_array_equal(sym[0], sym_ref[0])
    assert sym[1:] == sym_ref[1:]


def _python_gauss_seidel(
    mdp: TabularMDP, V0: np.ndarray, threshold: float, max_iter: int, symmetric: bool
) -> tuple[np.ndarray, int, float]:
    """Gauss-Seidel value iteration transcribed in plain Python floats (sums in k order)."""
    ns, pr, rw, g = mdp.next_state.tolist(), mdp.prob.tolist(), mdp.reward.tolist(), mdp.gamma
    V = V0.tolist()
    S, A, Kn = mdp.next_state.shape
    det = Kn == 1 and bool(np.all(mdp.prob == 1.0))
    delta, it = 0.0, 0
    while it < max_iter:
        order = range(S - 1, -1, -1) if symmetric and it % 2 == 1 else range(S)
        it += 1
        delta = 0.0
        for s in order:
            best = 0.0
            for a in range(A):
                if det:
                    q = rw[s][a] + g * V[ns[s][a][0]]
                else:
                    acc = 0.0
                    for k in range(Kn):
                        acc += pr[s][a][k] * V[ns[s][a][k]]
                    q = rw[s][a] + g * acc
                best = q if a == 0 else max(best, q)
            delta = max(delta, abs(best - V[s]))
            V[s] = best
        if delta < threshold:
            break
    return np.array(V), it, delta


def test_several_parallel_blocks_give_the_sequential_result() -> None:
    S = 3 * K.PARALLEL_BLOCK + 5  # several blocks and a ragged last one
    mdp = _det_mdp(99, S, 6, n_terminal=3)
    ns, rw = _flat(mdp)
    v0 = np.zeros(S)
    thr = _threshold(mdp)
    seq = K.vi_jacobi_det(ns, rw, mdp.gamma, v0, thr, 10_000)
    par = K.vi_jacobi_det_parallel(ns, rw, mdp.gamma, v0, thr, 10_000)
    np.testing.assert_array_equal(seq[0], par[0])
    assert seq[1:] == par[1:]
    gen = random_mdp(98, S, 3, 2, gamma=0.9)
    a = (_unsigned(gen.next_state), gen.prob, gen.reward, gen.gamma, v0, thr, 10_000)
    np.testing.assert_array_equal(K.vi_jacobi_fast(*a)[0], K.vi_jacobi_parallel(*a)[0])


@pytest.mark.parametrize("det", [True, False])
def test_fused_greedy_pass_equals_q_values(det: bool) -> None:
    mdp = _det_mdp(5, 200, 6) if det else random_mdp(5, 200, 4, 3, n_terminal=2)
    V = _start(mdp, 1)
    Q_ref = mdp.q_values(V)
    if det:
        ns, rw = _flat(mdp)
        Q, pi, res = K.greedy_q_det(ns, rw, mdp.gamma, V)
        np.testing.assert_array_equal(Q, Q_ref)  # K = 1: the same two roundings
    else:
        Q, pi, res = K.greedy_q(_unsigned(mdp.next_state), mdp.prob, mdp.reward, mdp.gamma, V)
        np.testing.assert_allclose(Q, Q_ref, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(pi, np.argmax(Q, axis=1))
    assert res == pytest.approx(mdp.bellman_residual(V), abs=1e-12)


# =========================================================================== value_iteration
VARIANTS: list[dict[str, Any]] = [
    {"variant": "jacobi"},
    {"variant": "jacobi", "parallel": True},
    {"variant": "gauss-seidel"},
    {"variant": "symmetric-gauss-seidel"},
    {"variant": "symmetric-gauss-seidel", "V0": "lower-bound"},
    {"variant": "gauss-seidel", "V0": "lower-bound"},
    {"variant": "jacobi", "V0": "lower-bound"},
]


def _unique_optimum(mdp: TabularMDP, V: np.ndarray, gap: float = 1e-6) -> np.ndarray:
    Q = mdp.q_values(V)
    top2 = np.sort(Q, axis=1)[:, -2:]
    return (top2[:, 1] - top2[:, 0] > gap) & ~mdp.terminal_mask


@pytest.mark.parametrize("kw", VARIANTS, ids=lambda k: ",".join(f"{v}" for v in k.values()))
@pytest.mark.parametrize("model", ["det", "stochastic", "grid", "slippery-grid"])
def test_value_iteration_fast_paths_give_the_reference_values_and_policy(
    model: str, kw: dict[str, Any]
) -> None:
    mdp = {
        "det": lambda: _det_mdp(3, 500, 6, n_terminal=4),
        "stochastic": lambda: random_mdp(4, 300, 4, 3, gamma=0.95, n_terminal=2),
        "grid": lambda: grids.grid(8),
        "slippery-grid": lambda: grids.grid(6, slip=0.2),
    }[model]()
    exact = policy_iteration(mdp)
    res = value_iteration(mdp, epsilon=EPS, **kw)
    assert res.converged
    assert np.abs(res.V - exact.V).max() < EPS
    assert res.bellman_residual is not None and res.bellman_residual < EPS * (1 - mdp.gamma)
    assert res.bellman_residual == pytest.approx(mdp.bellman_residual(res.V), abs=1e-12)
    assert res.Q is not None
    np.testing.assert_allclose(res.Q, mdp.q_values(res.V), rtol=0, atol=1e-12)
    unique = _unique_optimum(mdp, exact.V)
    np.testing.assert_array_equal(res.policy[unique], exact.policy[unique])
    # ties: the chosen action is optimal
    Q_star = mdp.q_values(exact.V)
    chosen = Q_star[np.arange(mdp.n_states), res.policy]
    assert (chosen >= Q_star.max(axis=1) - 2 * EPS).all()


def test_jacobi_value_iteration_matches_the_reference_kernel_bit_for_bit() -> None:
    mdp = grids.grid(10)
    g = mdp.gamma
    ref, it, _ = K.vi_jacobi_k1(mdp.next_state[:, :, 0].copy(), mdp.prob[:, :, 0].copy(),
                                mdp.reward, g, np.zeros(mdp.n_states), _threshold(mdp), 10**5)
    for parallel in (False, True):
        res = value_iteration(mdp, epsilon=EPS, parallel=parallel)
        np.testing.assert_array_equal(res.V, ref)
        assert res.iterations == it
        np.testing.assert_array_equal(res.Q, mdp.q_values(ref))
        np.testing.assert_array_equal(res.policy, np.argmax(mdp.q_values(ref), axis=1))


def test_near_deterministic_k1_model_takes_the_general_path() -> None:
    # K = 1 with probabilities 1 - 1e-10 (accepted by validation): not "deterministic",
    # so the general kernel runs, with the general reference's rounding, gamma * (p * V)
    base = _det_mdp(21, 60, 3)
    mdp = TabularMDP(base.next_state, np.full(base.prob.shape, 1.0 - 1e-10), base.reward,
                     base.gamma)
    ref = K.vi_jacobi(mdp.next_state, mdp.prob, mdp.reward, mdp.gamma, np.zeros(60),
                      _threshold(mdp), 10**5)
    np.testing.assert_array_equal(value_iteration(mdp, epsilon=EPS).V, ref[0])
    old = K.vi_jacobi_k1(mdp.next_state[:, :, 0].copy(), mdp.prob[:, :, 0].copy(), mdp.reward,
                         mdp.gamma, np.zeros(60), _threshold(mdp), 10**5)
    np.testing.assert_allclose(ref[0], old[0], rtol=1e-15, atol=0)  # (gamma * p) * V


def test_symmetric_gauss_seidel_from_the_lower_bound_needs_few_sweeps_on_the_grid() -> None:
    spec = grids.GridSpec(12)
    mdp = grids.cube_grid(spec)
    V_star = grids.optimal_values(spec)
    fast = value_iteration(mdp, variant="symmetric-gauss-seidel", V0="lower-bound")
    jac = value_iteration(mdp)
    assert np.abs(fast.V - V_star).max() < EPS and np.abs(jac.V - V_star).max() < EPS
    assert fast.iterations <= 4 < jac.iterations


def test_lower_bound_values_is_a_lower_bound_that_t_raises() -> None:
    for mdp in (random_mdp(30, 50, 3, 2, gamma=0.9, n_terminal=3), grids.grid(5)):
        L = lower_bound_values(mdp)
        V_star = policy_iteration(mdp).V
        assert (L <= V_star + 1e-12).all()
        assert (mdp.q_values(L).max(axis=1) >= L - 1e-12).all()
        assert (L[mdp.terminal_mask] == 0).all()
    # positive rewards: the bound is 0, not min R / (1 - gamma)
    pos = TabularMDP.deterministic(np.array([[1], [1]]), np.array([[1.0], [0.0]]), 0.9,
                                   np.array([False, True]))
    np.testing.assert_array_equal(lower_bound_values(pos), [0.0, 0.0])


@pytest.mark.parametrize(
    ("kw", "fragment"),
    [
        ({"variant": "gauss-seidel", "parallel": True}, "parallel=True is for variant='jacobi'"),
        ({"parallel": 1}, "parallel must be True or False, got 1"),
        ({"V0": "upper"}, "V0 must be an array of shape (S,), None or 'lower-bound'"),
        ({"variant": "sgs"}, "'symmetric-gauss-seidel', got 'sgs'"),
    ],
)
def test_bad_fast_path_parameters(kw: dict[str, Any], fragment: str) -> None:
    import re

    call: Any = value_iteration
    with pytest.raises(MDPError, match=re.escape(fragment)):
        call(random_mdp(1, 6, 2, 2), **kw)


# =========================================================================== learners


@pytest.mark.parametrize("learner", ["q", "sarsa", "dyna"])
def test_constant_schedule_fast_path_equals_the_general_schedule_path(learner: str) -> None:
    mdp = grids.grid(5, slip=0.1)
    runs = []
    for alpha, eps in ((0.2, 0.1), (Linear(0.2, 0.2, 7), Exponential(0.1, 0.1, 1.0))):
        kw: dict[str, Any] = {"n_steps": 20_000, "alpha": alpha, "epsilon": eps, "seed": 3}
        if learner == "q":
            runs.append(q_learning(mdp, **kw))
        elif learner == "sarsa":
            runs.append(sarsa(mdp, **kw))
        else:
            runs.append(dyna_q(mdp, planning_steps=3, **kw))
    np.testing.assert_array_equal(runs[0].Q, runs[1].Q)
    np.testing.assert_array_equal(runs[0].episode_returns, runs[1].episode_returns)


def test_td0_constant_schedule_equals_the_general_path() -> None:
    mdp = grids.grid(5, slip=0.1)
    pi = value_iteration(mdp).policy
    a = td0(mdp, pi, n_steps=20_000, alpha=0.1, seed=2)
    b = td0(mdp, pi, n_steps=20_000, alpha=Linear(0.1, 0.1, 3), seed=2)
    np.testing.assert_array_equal(a.V, b.V)


def _optimal_fraction(mdp: TabularMDP, Q: np.ndarray) -> float:
    Q_star = mdp.q_values(value_iteration(mdp, epsilon=1e-10).V)
    pi = np.argmax(Q, axis=1)
    best = Q_star.max(axis=1)
    ok = Q_star[np.arange(mdp.n_states), pi] >= best - 1e-6 * (1 + np.abs(best))
    return float(ok[~mdp.terminal_mask].mean())


def test_k1_sampling_shortcut_and_general_sampler_learn_the_same_policy() -> None:
    mdp = grids.grid(5)
    padded = TabularMDP(  # the same model with a zero-probability second successor
        np.concatenate([mdp.next_state, mdp.next_state[:, :, :1] * 0], axis=2),
        np.concatenate([mdp.prob, np.zeros_like(mdp.prob)], axis=2),
        mdp.reward, mdp.gamma, mdp.terminal)
    a = q_learning(mdp, n_steps=100_000, seed=4)
    b = q_learning(padded, n_steps=100_000, seed=4)
    assert _optimal_fraction(mdp, a.Q) == 1.0
    assert _optimal_fraction(mdp, b.Q) == 1.0


def test_pure_python_reference_and_auvplan_q_learning_learn_the_optimal_policy() -> None:
    mdp = grids.grid(5)
    p = peers.python_q_learning(mdp, 300_000, seed=1)
    r = q_learning(mdp, n_steps=300_000, seed=1)
    assert _optimal_fraction(mdp, p.q_array()) == 1.0
    assert _optimal_fraction(mdp, r.Q) == 1.0
    # the counting variant is the same loop: same Q for the same seed
    c = peers.python_q_learning(mdp, 20_000, seed=5, count_visits=True)
    plain = peers.python_q_learning(mdp, 20_000, seed=5)
    np.testing.assert_array_equal(c.q_array(), plain.q_array())
    assert sum(c.visits) == c.steps


# =========================================================================== peers, grids
def test_grid_builder_closed_form_and_numpy_peer() -> None:
    spec = grids.GridSpec(9)
    mdp = grids.cube_grid(spec)
    assert mdp.n_states == 729 and mdp.n_actions == 6 and mdp.n_successors == 1
    assert mdp.terminal_mask.sum() == 1 and mdp.terminal_mask[spec.goal]
    V_star = grids.optimal_values(spec)
    res = value_iteration(mdp, epsilon=1e-9)
    assert np.abs(res.V - V_star).max() < 1e-9
    lay = grids.numpy_layouts(mdp)
    for layout in ("SA", "AS"):
        V, it = peers.numpy_value_iteration(*lay[layout], mdp.gamma, EPS, layout)
        ref = value_iteration(mdp, epsilon=EPS)
        np.testing.assert_array_equal(V, ref.V)  # the same Jacobi iterates
        assert it == ref.iterations
    slip = grids.grid(4, slip=0.2)
    assert slip.n_successors == 5
    np.testing.assert_allclose(slip.prob.sum(axis=2), 1.0)


def test_grid_successors_stay_on_the_grid() -> None:
    n = 4
    table = grids.successor_table(n)
    x, y, z = np.indices((n,) * 3)[::-1].reshape(3, -1)
    for a, (axis, d) in enumerate(grids.ACTIONS):
        c = (x, y, z)[axis] + d
        moved = (c >= 0) & (c < n)
        assert (table[~moved, a] == np.arange(n**3)[~moved]).all()
        step = d * (1, n, n * n)[axis]
        assert (table[moved, a] == np.arange(n**3)[moved] + step).all()


def test_pymdptoolbox_peer_gives_the_same_values_and_policy() -> None:
    pytest.importorskip("mdptoolbox")
    mdp = grids.grid(5)
    V, pi, it, total, run = peers.pymdptoolbox_value_iteration(mdp, EPS)
    ref = value_iteration(mdp, epsilon=EPS)
    assert np.abs(V - ref.V).max() < EPS
    np.testing.assert_array_equal(pi, ref.policy)
    assert it == ref.iterations and total >= run > 0


def test_harness_prints_registered_suites_and_writes_json(tmp_path: Path) -> None:
    def fake(cfg: common.Config) -> list[common.Row]:
        return [{"case": "a", "value": 1.5, "ok": True, "none": None},
                {"case": "b", "extra": float("nan")}]

    common.register_suite("fake-test-suite", fake, "Fake", default=False)
    out = tmp_path / "r.json"
    try:
        assert bench_main(["--quick", "--only", "fake-test-suite", "--out", str(out)]) == 0
    finally:
        common.SUITES.pop("fake-test-suite")
    data = json.loads(out.read_text())
    rows = data["suites"]["fake-test-suite"]["rows"]
    assert rows[0] == {"case": "a", "value": 1.5, "ok": True, "none": None}
    assert rows[1]["extra"] is None  # NaN is written as null
    assert data["quick"] is True and "machine" in data


def test_warm_up_loads_every_value_iteration_kernel() -> None:
    from auvplan.mdp.planners import warm_up

    assert warm_up() >= 0.0
    assert warm_up(parallel=True) >= 0.0
