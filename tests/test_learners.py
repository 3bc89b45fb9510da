"""Tests of the model-free learners (auvplan.mdp.learners) and their schedules.

Every learning test uses fixed seeds; the learners are bit-reproducible, so a test that
passes once passes always on the same platform. The margins were chosen with headroom:
the runs named below converge with several times fewer steps than they are given.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from auvplan.mdp import (
    Constant,
    Exponential,
    LearningResult,
    Linear,
    MDPError,
    TabularMDP,
    TDResult,
    VisitCount,
    as_schedule,
    dyna_q,
    q_learning,
    sarsa,
    td0,
    value_iteration,
)
from auvplan.mdp._rng import draw_ints, draw_u64
from auvplan.mdp.learners import PROGRESS_CHUNK
from conftest import random_mdp

# =========================================================================== test models
MOVES = [(-1, 0), (1, 0), (0, -1), (0, 1)]  # up, down, left, right
PERPENDICULAR = {0: (2, 3), 1: (2, 3), 2: (0, 1), 3: (0, 1)}


def gridworld(
    n: int = 5,
    slip: float = 0.0,
    gamma: float = 0.95,
    pits: tuple[tuple[int, int], ...] = ((1, 3), (2, 1)),
) -> TabularMDP:
    """An n x n grid: -1 per step, goal (terminal) in the bottom-right corner, terminal pits
    that cost 10 more to fall into. Moves against a wall stay put. With ``slip`` > 0 the
    intended move happens with probability 1 - slip and each perpendicular move with
    probability slip / 2 (0.8 / 0.1 / 0.1 for slip 0.2)."""
    S = n * n
    pit_idx = [r * n + c for r, c in pits]

    def move(s: int, a: int) -> int:
        r, c = divmod(s, n)
        dr, dc = MOVES[a]
        return min(max(r + dr, 0), n - 1) * n + min(max(c + dc, 0), n - 1)

    terminal = np.zeros(S, dtype=bool)
    terminal[S - 1] = True
    terminal[pit_idx] = True

    def cost(s2: int) -> float:
        return -1.0 - (10.0 if s2 in pit_idx else 0.0)

    if slip == 0.0:
        ns = np.array([[move(s, a) for a in range(4)] for s in range(S)])
        reward = np.vectorize(cost)(ns).astype(float)
        return TabularMDP.deterministic(ns, reward, gamma, terminal)
    ns3 = np.zeros((S, 4, 3), dtype=np.int32)
    prob = np.zeros((S, 4, 3))
    reward = np.zeros((S, 4))
    for s in range(S):
        for a in range(4):
            outcomes = [(move(s, a), 1.0 - slip)] + [
                (move(s, b), slip / 2) for b in PERPENDICULAR[a]
            ]
            for k, (s2, p) in enumerate(outcomes):
                ns3[s, a, k] = s2
                prob[s, a, k] = p
                reward[s, a] += p * cost(s2)
    return TabularMDP(ns3, prob, reward, gamma, terminal)


def optimal_q(mdp: TabularMDP) -> np.ndarray:
    """Q* from value iteration, accurate to 1e-10."""
    return mdp.q_values(value_iteration(mdp, epsilon=1e-10).V)


def suboptimal_states(mdp: TabularMDP, q_star: np.ndarray, policy: np.ndarray,
                      margin: float) -> list[int]:
    """Non-terminal states where ``policy`` is wrong: where the optimal action is unique by
    more than ``margin`` the policy must pick it; where the best actions tie exactly
    (within 1e-9) it must pick one of them; near-ties in between are not judged."""
    ordered = np.sort(q_star, axis=1)
    best, second = ordered[:, -1], ordered[:, -2]
    bad = []
    for s in np.flatnonzero(~mdp.terminal_mask):
        gap = best[s] - second[s]
        if gap > margin and policy[s] != int(np.argmax(q_star[s])):
            bad.append(int(s))
        elif gap <= 1e-9 and q_star[s, policy[s]] < best[s] - 1e-9:
            bad.append(int(s))
    return bad


@pytest.fixture(scope="module")
def det_grid() -> tuple[TabularMDP, np.ndarray]:
    mdp = gridworld()
    return mdp, optimal_q(mdp)


@pytest.fixture(scope="module")
def slippery_grid() -> tuple[TabularMDP, np.ndarray]:
    mdp = gridworld(slip=0.2)
    return mdp, optimal_q(mdp)


class Discrete:
    """The part of gymnasium.spaces.Discrete the learners use."""

    def __init__(self, n: int) -> None:
        self.n = n


class MDPEnv:
    """A Gymnasium-style environment that samples a TabularMDP with its own generator."""

    def __init__(self, mdp: TabularMDP, time_limit: int | None = None) -> None:
        self.mdp = mdp
        self.observation_space = Discrete(mdp.n_states)
        self.action_space = Discrete(mdp.n_actions)
        self.time_limit = time_limit
        self._rng = np.random.default_rng()
        self._live = np.flatnonzero(~mdp.terminal_mask)
        self.s = 0
        self.t = 0
        self.resets = 0

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[int, dict]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.resets += 1
        self.t = 0
        self.s = int(self._rng.choice(self._live))
        return self.s, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict]:
        m = self.mdp
        k = int(self._rng.choice(m.n_successors, p=m.prob[self.s, action]))
        reward = float(m.reward[self.s, action])
        self.s = int(m.next_state[self.s, action, k])
        self.t += 1
        truncated = self.time_limit is not None and self.t >= self.time_limit
        return self.s, reward, bool(m.terminal_mask[self.s]), truncated, {}


# =========================================================================== RNG, schedules
def test_xoshiro_matches_the_reference_outputs() -> None:
    # xoshiro256** from state (1, 2, 3, 4), as in the reference C implementation
    state = np.array([1, 2, 3, 4], dtype=np.uint64)
    out = draw_u64(state, 4)
    assert out.tolist() == [11520, 0, 1509978240, 1215971899390074240]
    counts = np.bincount(draw_ints(state, 60_000, 6), minlength=6)
    assert np.all(np.abs(counts - 10_000) < 400)


def test_schedule_values() -> None:
    assert Constant(0.3).at(10**6) == 0.3
    lin = Linear(1.0, 0.1, 100)
    assert lin.at(0) == 1.0
    assert lin.at(50) == pytest.approx(0.55)
    assert lin.at(100) == pytest.approx(0.1)
    assert lin.at(10**6) == pytest.approx(0.1)
    exp = Exponential(1.0, 0.05, 0.9)
    assert exp.at(0) == 1.0
    assert exp.at(3) == pytest.approx(0.729)
    assert exp.at(1000) == 0.05
    vc = VisitCount(scale=0.5, power=1.0)
    assert vc.at(123, n=0) == 0.5
    assert vc.at(0, n=4) == pytest.approx(0.1)
    assert VisitCount().power == 0.6


def test_as_schedule_ranges() -> None:
    assert as_schedule(0.2, "alpha") == Constant(0.2)
    assert as_schedule(0.0, "epsilon") == Constant(0.0)
    sched = Linear(1.0, 0.0, 10)
    assert as_schedule(sched, "epsilon") is sched
    assert isinstance(as_schedule(VisitCount(), "alpha"), VisitCount)
    for bad, name in [(0.0, "alpha"), (1.5, "alpha"), (-0.1, "epsilon"), (1.01, "epsilon"),
                      ("0.1", "alpha"), (None, "epsilon"), (float("nan"), "alpha"),
                      (Linear(1.0, 0.0, 10), "alpha"), (Exponential(2.0, 0.1, 0.9), "epsilon"),
                      (VisitCount(), "epsilon"), (VisitCount(scale=2.0), "alpha")]:
        with pytest.raises(MDPError, match=name):
            as_schedule(bad, name)  # type: ignore[arg-type]
    with pytest.raises(MDPError, match="steps"):
        Linear(1.0, 0.0, 0)
    with pytest.raises(MDPError, match="rate"):
        Exponential(1.0, 0.0, 1.5)
    with pytest.raises(MDPError, match="power"):
        VisitCount(power=0.0)


# =========================================================================== convergence
def test_q_learning_learns_the_optimal_policy_on_a_deterministic_grid(det_grid) -> None:
    mdp, q_star = det_grid
    for seed in range(3):
        res = q_learning(mdp, n_steps=20_000, alpha=0.5, epsilon=0.2, seed=seed)
        assert suboptimal_states(mdp, q_star, res.policy, 1e-6) == []
        # deterministic model, alpha 0.5: the values themselves converge too
        live = ~mdp.terminal_mask
        assert np.abs(res.V[live] - q_star.max(axis=1)[live]).max() < 1e-3


def test_sarsa_with_decaying_epsilon_learns_the_optimal_policy(det_grid) -> None:
    mdp, q_star = det_grid
    n = 50_000
    for seed in range(3):
        res = sarsa(mdp, n_steps=n, alpha=0.2, epsilon=Linear(1.0, 0.01, n), seed=seed)
        assert suboptimal_states(mdp, q_star, res.policy, 1e-6) == []


def test_dyna_q_learns_the_optimal_policy_on_a_deterministic_grid(det_grid) -> None:
    mdp, q_star = det_grid
    for seed in range(3):
        res = dyna_q(mdp, n_steps=2_000, alpha=0.5, epsilon=0.2, seed=seed, planning_steps=20)
        assert suboptimal_states(mdp, q_star, res.policy, 1e-6) == []
        assert res.steps == 2_000
        assert res.planning_updates == 40_000


def test_q_learning_with_visit_count_step_sizes_on_a_slippery_grid(slippery_grid) -> None:
    mdp, q_star = slippery_grid
    for seed in range(3):
        res = q_learning(mdp, n_steps=200_000, alpha=VisitCount(1.0, 0.6), epsilon=0.3,
                         seed=seed)
        assert suboptimal_states(mdp, q_star, res.policy, 0.1) == []


def test_sarsa_with_decaying_epsilon_on_a_slippery_grid(slippery_grid) -> None:
    mdp, q_star = slippery_grid
    n = 1_000_000
    eps = Exponential(1.0, 0.0, 0.01 ** (1 / n))  # 1 -> 0.01 over the run
    alpha = Exponential(0.5, 0.01, 0.02 ** (1 / n))  # 0.5 -> 0.01
    for seed in range(3):
        res = sarsa(mdp, n_steps=n, alpha=alpha, epsilon=eps, seed=seed)
        assert suboptimal_states(mdp, q_star, res.policy, 0.1) == []


def test_dyna_q_on_a_slippery_grid(slippery_grid) -> None:
    mdp, q_star = slippery_grid
    for seed in range(3):
        res = dyna_q(mdp, n_steps=20_000, alpha=VisitCount(1.0, 0.6), epsilon=0.3, seed=seed,
                     planning_steps=20)
        assert suboptimal_states(mdp, q_star, res.policy, 0.1) == []


def test_dyna_q_needs_far_fewer_real_steps_than_q_learning(det_grid) -> None:
    mdp, q_star = det_grid
    seeds = (0, 1, 2)

    def steps_to_optimal(learn: Any) -> int:
        for k in range(4, 18):
            n = 2**k
            if all(suboptimal_states(mdp, q_star, learn(n, s).policy, 1e-6) == []
                   for s in seeds):
                return n
        raise AssertionError("did not reach the optimal policy in 2**17 steps")

    n_q = steps_to_optimal(
        lambda n, s: q_learning(mdp, n_steps=n, alpha=0.5, epsilon=0.2, seed=s))
    n_dyna = steps_to_optimal(
        lambda n, s: dyna_q(mdp, n_steps=n, alpha=0.5, epsilon=0.2, seed=s, planning_steps=20))
    # measured: 2048 vs 256 real steps
    assert n_q >= 4 * n_dyna, (n_q, n_dyna)


def test_td0_converges_to_the_exact_policy_value() -> None:
    mdp = random_mdp(0, 8, 3, 3, gamma=0.9)
    policy = np.random.default_rng(0).integers(0, 3, size=8)
    P = mdp.policy_matrix(policy).toarray()
    R = mdp.reward[np.arange(8), policy]
    v_exact = np.linalg.solve(np.eye(8) - mdp.gamma * P, R)
    res = td0(mdp, policy, n_steps=1_000_000, alpha=VisitCount(1.0, 0.6), seed=0,
              max_episode_steps=100)
    assert isinstance(res, TDResult)
    # |V| is up to 6; the run's error is about 0.02
    assert np.abs(res.V - v_exact).max() < 0.1
    assert res.steps == 1_000_000
    assert len(res.episode_returns) == 10_000  # no terminal state: every episode truncated


def test_td0_on_a_deterministic_chain_is_exact() -> None:
    # a 4-state chain 0 -> 1 -> 2 -> 3 (terminal), reward -1: V = -(1 + g + ...)
    ns = np.array([[1], [2], [3], [3]])
    mdp = TabularMDP.deterministic(ns, -np.ones((4, 1)), 0.5, np.array([0, 0, 0, 1], bool))
    res = td0(mdp, np.zeros(4, dtype=int), n_steps=2_000, alpha=0.5, seed=1, start=0)
    np.testing.assert_allclose(res.V, [-1.75, -1.5, -1.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(res.episode_returns, -3.0)


# =========================================================================== mechanics
def test_result_fields(det_grid) -> None:
    mdp, _ = det_grid
    q0 = np.full((mdp.n_states, mdp.n_actions), 5.0)
    res = q_learning(mdp, n_steps=3_000, seed=3, Q0=q0)
    assert isinstance(res, LearningResult)
    assert res.Q.shape == (25, 4) and res.Q.dtype == np.float64
    np.testing.assert_array_equal(res.policy, np.argmax(res.Q, axis=1))
    np.testing.assert_array_equal(res.V, res.Q.max(axis=1))
    assert res.steps == 3_000 and res.planning_updates == 0 and res.seconds >= 0.0
    assert np.all(res.Q[mdp.terminal_mask] == 0.0)  # terminal rows pinned to 0
    assert np.all(q0 == 5.0)  # the caller's Q0 is not modified
    assert res.episode_returns.dtype == np.float64 and len(res.episode_returns) > 0


def test_episodes_are_truncated_and_the_unfinished_one_left_out() -> None:
    mdp = TabularMDP.deterministic(np.array([[1, 0], [0, 1]]), -np.ones((2, 2)), 0.9)
    res = q_learning(mdp, n_steps=1_005, seed=0, max_episode_steps=10)
    assert len(res.episode_returns) == 100
    np.testing.assert_array_equal(res.episode_returns, -10.0)


def test_greedy_ties_are_broken_at_random() -> None:
    # one start state, three actions that all end the episode with the same reward:
    # from a zero Q the first greedy (epsilon 0) choice must vary with the seed
    ns = np.array([[1, 2, 3], [1, 1, 1], [2, 2, 2], [3, 3, 3]])
    mdp = TabularMDP.deterministic(ns, -np.ones((4, 3)), 0.9, np.array([0, 1, 1, 1], bool))
    first = {int(np.argmin(q_learning(mdp, n_steps=1, epsilon=0.0, seed=s).Q[0]))
             for s in range(30)}
    assert first == {0, 1, 2}


def test_fixed_start() -> None:
    mdp = gridworld()
    res = q_learning(mdp, n_steps=5_000, alpha=0.5, epsilon=0.0, seed=0, start=0)
    # with epsilon 0 the greedy policy from the corner settles on a shortest safe path:
    # 8 steps to the goal, return -8
    assert res.episode_returns[-1] == -8.0


# =========================================================================== reproducibility
LEARNERS = {
    "q_learning": lambda mdp, **kw: q_learning(mdp, alpha=VisitCount(), **kw),
    "sarsa": lambda mdp, **kw: sarsa(mdp, epsilon=Linear(0.5, 0.0, 10_000), **kw),
    "dyna_q": lambda mdp, **kw: dyna_q(mdp, planning_steps=5, **kw),
    "td0": lambda mdp, **kw: td0(mdp, np.zeros(25, dtype=int), alpha=0.1, **kw),
}


def _arrays(res: Any) -> tuple[np.ndarray, np.ndarray]:
    return (res.Q if isinstance(res, LearningResult) else res.V), res.episode_returns


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_same_seed_gives_bit_identical_results(slippery_grid, name: str) -> None:
    mdp, _ = slippery_grid
    learn = LEARNERS[name]
    a = _arrays(learn(mdp, n_steps=20_000, seed=42))
    b = _arrays(learn(mdp, n_steps=20_000, seed=42))
    c = _arrays(learn(mdp, n_steps=20_000, seed=np.random.default_rng(42)))
    d = _arrays(learn(mdp, n_steps=20_000, seed=np.random.default_rng(42)))
    e = _arrays(learn(mdp, n_steps=20_000, seed=43))
    for x in (b, c, d):
        np.testing.assert_array_equal(a[0], x[0])
        np.testing.assert_array_equal(a[1], x[1])
    assert not np.array_equal(a[0], e[0])


@pytest.mark.parametrize("name", sorted(LEARNERS))
def test_chunked_progress_run_equals_a_single_run(slippery_grid, name: str) -> None:
    mdp, _ = slippery_grid
    learn = LEARNERS[name]
    n = 2 * PROGRESS_CHUNK + 1234  # three chunks; > 1024 episodes (buffer growth)
    calls: list[int] = []
    plain = _arrays(learn(mdp, n_steps=n, seed=7, max_episode_steps=50))
    chunked = _arrays(learn(mdp, n_steps=n, seed=7, max_episode_steps=50, progress=calls.append))
    assert calls == [PROGRESS_CHUNK, 2 * PROGRESS_CHUNK, n]
    np.testing.assert_array_equal(plain[0], chunked[0])
    np.testing.assert_array_equal(plain[1], chunked[1])
    assert len(plain[1]) > 1024


def test_a_generator_seed_advances() -> None:
    mdp = gridworld(slip=0.2)
    rng = np.random.default_rng(5)
    a = q_learning(mdp, n_steps=1_000, seed=rng)
    b = q_learning(mdp, n_steps=1_000, seed=rng)
    assert not np.array_equal(a.Q, b.Q)


# =========================================================================== environments
def test_q_learning_on_a_gymnasium_style_env_learns_the_optimal_policy(det_grid) -> None:
    mdp, q_star = det_grid
    env = MDPEnv(mdp)
    res = q_learning(env, n_steps=5_000, alpha=0.5, epsilon=0.2, gamma=mdp.gamma, seed=0)
    assert suboptimal_states(mdp, q_star, res.policy, 1e-6) == []
    assert res.steps == 5_000
    assert env.resets == len(res.episode_returns) + 1


def test_every_learner_runs_on_an_env_reproducibly(slippery_grid) -> None:
    mdp, _ = slippery_grid
    for name, learn in LEARNERS.items():
        calls: list[int] = []
        a = _arrays(learn(MDPEnv(mdp, time_limit=50), n_steps=3_000, gamma=0.95, seed=1))
        b = _arrays(learn(MDPEnv(mdp, time_limit=50), n_steps=3_000, gamma=0.95, seed=1,
                          progress=calls.append))
        np.testing.assert_array_equal(a[0], b[0], err_msg=name)
        np.testing.assert_array_equal(a[1], b[1], err_msg=name)
        assert calls == [3_000]
        assert np.all(np.isfinite(a[0])) and np.any(a[0] != 0.0)


def test_dyna_q_on_an_env_learns_the_optimal_policy(det_grid) -> None:
    mdp, q_star = det_grid
    res = dyna_q(MDPEnv(mdp), n_steps=1_000, alpha=0.5, epsilon=0.2, gamma=mdp.gamma, seed=0,
                 planning_steps=20)
    assert suboptimal_states(mdp, q_star, res.policy, 1e-6) == []
    assert res.planning_updates == 20_000


# =========================================================================== bad input
def _det() -> TabularMDP:
    return gridworld()


class NoSpaces:
    observation_space = None
    action_space = Discrete(2)

    def reset(self, *, seed: int | None = None) -> tuple[int, dict]:
        return 0, {}

    def step(self, a: int) -> tuple[int, float, bool, bool, dict]:
        return 0, 0.0, True, False, {}


class BoxLike(NoSpaces):
    observation_space = type("Box", (), {"shape": (3,)})()


BAD_CALLS = [
    ("n_steps", lambda: q_learning(_det(), n_steps=0, seed=0)),
    ("n_steps", lambda: q_learning(_det(), n_steps=10.0, seed=0)),  # type: ignore[arg-type]
    ("n_steps", lambda: sarsa(_det(), n_steps=True, seed=0)),
    ("start", lambda: q_learning(_det(), n_steps=10, seed=0, start=25)),
    ("start", lambda: q_learning(_det(), n_steps=10, seed=0, start=-1)),
    ("start", lambda: q_learning(_det(), n_steps=10, seed=0, start=24)),  # the goal
    ("start", lambda: dyna_q(_det(), n_steps=10, seed=0, start=1.5)),  # type: ignore[arg-type]
    ("max_episode_steps", lambda: q_learning(_det(), n_steps=10, seed=0, max_episode_steps=0)),
    ("planning_steps", lambda: dyna_q(_det(), n_steps=10, seed=0, planning_steps=-1)),
    ("alpha", lambda: q_learning(_det(), n_steps=10, seed=0, alpha=0.0)),
    ("alpha", lambda: sarsa(_det(), n_steps=10, seed=0, alpha=2.0)),
    ("epsilon", lambda: q_learning(_det(), n_steps=10, seed=0, epsilon=1.5)),
    ("epsilon", lambda: sarsa(_det(), n_steps=10, seed=0, epsilon=VisitCount())),
    ("gamma", lambda: q_learning(_det(), n_steps=10, seed=0, gamma=1.5)),
    ("gamma", lambda: q_learning(_det(), n_steps=10, seed=0, gamma=0.0)),
    ("gamma", lambda: q_learning(MDPEnv(_det()), n_steps=10, seed=0)),
    ("seed", lambda: q_learning(_det(), n_steps=10, seed=None)),  # type: ignore[arg-type]
    ("seed", lambda: q_learning(_det(), n_steps=10, seed="1")),  # type: ignore[arg-type]
    ("Q0", lambda: q_learning(_det(), n_steps=10, seed=0, Q0=np.zeros((25, 3)))),
    ("policy", lambda: td0(_det(), np.zeros(24, dtype=int), n_steps=10, alpha=0.1, seed=0)),
    ("policy", lambda: td0(_det(), np.full(25, 4), n_steps=10, alpha=0.1, seed=0)),
    ("policy", lambda: td0(_det(), np.zeros(25), n_steps=10, alpha=0.1, seed=0)),
    ("observation_space", lambda: q_learning(NoSpaces(), n_steps=10, gamma=0.9, seed=0)),
    ("observation_space", lambda: q_learning(BoxLike(), n_steps=10, gamma=0.9, seed=0)),
    ("start", lambda: q_learning(MDPEnv(_det()), n_steps=10, gamma=0.9, seed=0, start=0)),
    ("mdp_or_env", lambda: q_learning(object(), n_steps=10, gamma=0.9, seed=0)),
]


@pytest.mark.parametrize(("param", "call"), BAD_CALLS, ids=[p for p, _ in BAD_CALLS])
def test_bad_input_raises_mdp_error_naming_the_parameter(param: str, call: Any) -> None:
    with pytest.raises(MDPError, match=param):
        call()


def test_all_terminal_mdp_is_refused() -> None:
    mdp = TabularMDP.deterministic(np.array([[0]]), np.zeros((1, 1)), 0.9, np.array([True]))
    with pytest.raises(MDPError, match="terminal"):
        q_learning(mdp, n_steps=10, seed=0)


def test_env_observation_out_of_range_is_reported() -> None:
    class Liar(MDPEnv):
        def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[int, dict]:
            return 99, {}

    with pytest.raises(MDPError, match="observation 99"):
        q_learning(Liar(_det()), n_steps=10, gamma=0.9, seed=0)
