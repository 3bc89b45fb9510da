"""Model-free learners (thesis section 3.1.4): TD(0), Q-learning, SARSA and Dyna-Q.

Each learner samples transitions either from a :class:`TabularMDP` or from an environment
object with the Gymnasium API over discrete spaces:

* **TabularMDP** (fast path): the whole run is a compiled numba kernel
  (:mod:`auvplan.mdp._learn_kernels`). A step from (s, a) draws s' from ``prob[s, a, :]``
  and earns ``mdp.reward[s, a]``, the *expected* immediate reward (the model stores no
  per-transition reward). Episodes end at a terminal state or after ``max_episode_steps``
  steps; the next one starts at ``start``, or at a uniformly drawn non-terminal state when
  ``start`` is None.
* **environment**: any object with ``observation_space.n``, ``action_space.n``,
  ``reset(seed=...) -> (obs, info)`` and ``step(a) -> (obs, reward, terminated, truncated,
  info)`` (Gymnasium's ``Discrete`` spaces fit; Gymnasium itself is not needed). The loop
  over steps is Python; the updates and the random choices use the same compiled helpers
  as the kernels. The environment is seeded once, on its first ``reset``, with a number
  drawn from ``seed``. A ``terminated`` step's target is the reward alone; a truncated one
  (by the environment or by ``max_episode_steps``) bootstraps from s'.

**Action masks.** On a TabularMDP with an ``action_mask`` the control learners set the
masked Q(s, a) to -inf before the first step: a greedy choice never takes one, a random
(exploring) choice is uniform over the allowed actions only, and the returned ``Q`` keeps
-inf there. :func:`td0` refuses a policy that uses a masked action.

Randomness comes from a xoshiro256** generator (:mod:`auvplan.mdp._rng`) seeded from
``numpy.random.default_rng(seed)``, so the same seed (an int, or a Generator in the same
state) gives bit-identical results, with or without a ``progress`` callback.

``time_limit_s`` bounds a run's wall-clock time: the kernel then runs in chunks of steps
(sized to a few per cent of the limit, see :mod:`auvplan.mdp._budget`) and the run stops at
the first chunk boundary where the next chunk would end after the limit, with
``stopped_by="time_limit"`` and ``steps`` the steps actually taken. The chunks carry the
whole learner state, so a run that finishes within its limit is bit-identical to an
unlimited one.

See docs/learners.md for the update equations, exploration, schedules and the Dyna model.
"""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvplan.mdp import _learn_kernels as K
from auvplan.mdp._budget import N_STEPS, TIME_LIMIT, Budget, check_time_limit, run_chunked
from auvplan.mdp._rng import seed_state
from auvplan.mdp.model import MDPError, TabularMDP
from auvplan.mdp.schedules import KIND_VISIT_COUNT, Schedule, as_schedule

__all__ = ["PROGRESS_CHUNK", "LearningResult", "TDResult", "dyna_q", "q_learning", "sarsa", "td0"]

PROGRESS_CHUNK = 1 << 16
"""A ``progress`` callback is called after every this many real steps (and at the end)."""

_FIRST_RETURNS_CAPACITY = 1024

Seed = int | np.integer[Any] | np.random.Generator
Progress = Callable[[int], None] | None


@dataclass(frozen=True, eq=False)
class LearningResult:
    """What a control learner (Q-learning, SARSA, Dyna-Q) returns.

    Q : (S, A) learned action values (terminal rows of a TabularMDP stay 0; masked
        actions -inf).
    policy : (S,) greedy policy argmax_a Q(s, a) (the lowest action on a tie).
    episode_returns : undiscounted returns of the episodes that ended during the run, at a
        terminal state or by truncation; the episode still running at the end is left out.
    steps : real environment steps taken (``n_steps``, fewer when the time limit stopped
        the run).
    planning_updates : simulated updates (Dyna-Q; 0 for the others).
    seconds : wall time of the learning loop (compilation excluded).
    stopped_by : ``"n_steps"`` (all steps taken) or ``"time_limit"``.
    """

    Q: NDArray[np.float64]
    policy: NDArray[np.intp]
    episode_returns: NDArray[np.float64]
    steps: int
    planning_updates: int
    seconds: float
    stopped_by: str = N_STEPS

    @property
    def V(self) -> NDArray[np.float64]:
        """max_a Q(s, a)."""
        return self.Q.max(axis=1)


@dataclass(frozen=True, eq=False)
class TDResult:
    """What :func:`td0` returns: the estimate V of the policy's value, and run statistics."""

    V: NDArray[np.float64]
    episode_returns: NDArray[np.float64]
    steps: int
    seconds: float
    stopped_by: str = N_STEPS


# =========================================================================== validation
def _check_int(x: Any, name: str, minimum: int) -> int:
    if isinstance(x, bool) or not isinstance(x, int | np.integer):
        raise MDPError(f"{name} must be an integer >= {minimum}, got {x!r}")
    if x < minimum:
        raise MDPError(f"{name} must be an integer >= {minimum}, got {x}")
    return int(x)


def _check_gamma(gamma: Any) -> float:
    if isinstance(gamma, bool) or not isinstance(gamma, int | float | np.integer | np.floating):
        raise MDPError(f"gamma must be a number in (0, 1], got {gamma!r}")
    g = float(gamma)
    if not (0.0 < g <= 1.0) or math.isnan(g):
        raise MDPError(f"gamma must be in (0, 1], got {g}")
    return g


def _make_rng(seed: Any) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise MDPError(f"seed must be an int or a numpy.random.Generator, got {seed!r}")
    if seed < 0:
        raise MDPError(f"seed must be a non-negative int, got {seed}")
    return np.random.default_rng(int(seed))


def _space_size(env: Any, space: str) -> int:
    sp = getattr(env, space, None)
    n = getattr(sp, "n", None)
    if sp is None or isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise MDPError(
            f"env.{space} must be a Discrete space with an integer size n >= 1, got {sp!r}"
        )
    start = getattr(sp, "start", 0)
    if start != 0:
        raise MDPError(f"env.{space} must number its elements from 0, got start={start!r}")
    return int(n)


@dataclass
class _Source:
    mdp: TabularMDP | None
    env: Any
    n_states: int
    n_actions: int
    gamma: float


def _source(mdp_or_env: Any, gamma: Any, start: Any) -> _Source:
    if isinstance(mdp_or_env, TabularMDP):
        mdp = mdp_or_env
        g = mdp.gamma if gamma is None else _check_gamma(gamma)
        return _Source(mdp, None, mdp.n_states, mdp.n_actions, g)
    env = mdp_or_env
    if not (callable(getattr(env, "reset", None)) and callable(getattr(env, "step", None))):
        raise MDPError(
            "mdp_or_env must be a TabularMDP or an environment with reset() and step(), "
            f"got {type(env).__name__}"
        )
    n_states = _space_size(env, "observation_space")
    n_actions = _space_size(env, "action_space")
    if gamma is None:
        raise MDPError("gamma is required when learning from an environment, got None")
    if start is not None:
        raise MDPError(
            f"start is for a TabularMDP only (an environment picks its start in reset()), "
            f"got {start!r}"
        )
    return _Source(None, env, n_states, n_actions, _check_gamma(gamma))


def _starts(mdp: TabularMDP, start: Any) -> NDArray[np.int64]:
    term = mdp.terminal_mask
    if start is None:
        starts = np.flatnonzero(~term).astype(np.int64)
        if starts.size == 0:
            raise MDPError("every state is terminal: there is no state to start an episode in")
        return starts
    if isinstance(start, bool) or not isinstance(start, int | np.integer):
        raise MDPError(f"start must be a state index or None, got {start!r}")
    if not (0 <= start < mdp.n_states):
        raise MDPError(f"start = {start} is out of range [0, {mdp.n_states})")
    if term[start]:
        raise MDPError(f"start = {start} is a terminal state")
    return np.array([start], dtype=np.int64)


def _check_q0(Q0: ArrayLike | None, n_states: int, n_actions: int) -> NDArray[np.float64]:
    if Q0 is None:
        return np.zeros((n_states, n_actions), dtype=np.float64)
    q = np.array(Q0, dtype=np.float64)  # a copy: the caller's array is not touched
    if q.shape != (n_states, n_actions):
        raise MDPError(f"Q0 must have shape ({n_states}, {n_actions}), got {q.shape}")
    if not np.isfinite(q).all():
        raise MDPError("Q0 must be finite")
    return np.ascontiguousarray(q)


def _check_policy(policy: Any, n_states: int, n_actions: int) -> NDArray[np.int64]:
    pi = np.asarray(policy)
    if pi.shape != (n_states,):
        raise MDPError(f"policy must have shape ({n_states},), got {pi.shape}")
    if not np.issubdtype(pi.dtype, np.integer):
        raise MDPError(f"policy must hold integer actions, got dtype {pi.dtype}")
    bad = (pi < 0) | (pi >= n_actions)
    if bad.any():
        s = int(np.argmax(bad))
        raise MDPError(f"policy[{s}] = {pi[s]} is not an action in [0, {n_actions})")
    return np.ascontiguousarray(pi, dtype=np.int64)


def _counts(alpha: Schedule, n_states: int, n_actions: int) -> NDArray[np.int64]:
    # visit counts are only read by a VisitCount step size; others get a dummy
    if alpha.kind == KIND_VISIT_COUNT:
        return np.zeros((n_states, n_actions), dtype=np.int64)
    return np.zeros((1, 1), dtype=np.int64)


@dataclass
class _Common:
    src: _Source
    n_steps: int
    alpha: Schedule
    epsilon: Schedule
    max_ep: int
    rng: np.random.Generator
    starts: NDArray[np.int64] | None
    budget: Budget


def _common(
    mdp_or_env: Any,
    n_steps: Any,
    alpha: Any,
    epsilon: Any,
    gamma: Any,
    seed: Any,
    start: Any,
    max_episode_steps: Any,
    time_limit_s: Any,
) -> _Common:
    budget = Budget(check_time_limit(time_limit_s))
    n = _check_int(n_steps, "n_steps", 1)
    max_ep = _check_int(max_episode_steps, "max_episode_steps", 1)
    alpha_s = as_schedule(alpha, "alpha")
    eps_s = as_schedule(epsilon, "epsilon")
    src = _source(mdp_or_env, gamma, start)
    starts = _starts(src.mdp, start) if src.mdp is not None else None
    rng = _make_rng(seed)
    return _Common(src, n, alpha_s, eps_s, max_ep, rng, starts, budget)


# =========================================================================== drivers
KernelCall = Callable[[int, int, NDArray[np.float64], int], tuple[int, int]]


#: Steps in the first chunk of a time-limited run.
FIRST_CHUNK = 1 << 14


@dataclass
class _Run:
    """How far a run got: steps done, episode returns recorded, whether time ran out."""

    returns: NDArray[np.float64]
    seconds: float
    steps: int
    timed_out: bool

    @property
    def stopped_by(self) -> str:
        return TIME_LIMIT if self.timed_out else N_STEPS


def _drive(call: KernelCall, n_steps: int, progress: Progress, budget: Budget) -> _Run:
    """Run a kernel for ``n_steps`` real steps, in chunks when reporting progress or
    bounded in time (see :mod:`auvplan.mdp._budget`).

    ``call(t0, n, returns, n_ret)`` runs up to n steps from global step t0 and returns
    (steps done, episodes recorded); it stops early only when ``returns`` is full.
    """
    returns = np.empty(min(n_steps, _FIRST_RETURNS_CAPACITY), dtype=np.float64)
    call(0, 0, returns, 0)  # compiles (or loads from cache) outside the timed loop
    chunk = PROGRESS_CHUNK if progress is not None else n_steps
    t = 0
    n_ret = 0

    def work(n: int) -> tuple[int, bool]:
        nonlocal t, n_ret, returns
        end = min(n_steps, t + n)
        t_start = t
        while t < end:
            target = min(end, (t // chunk + 1) * chunk)
            done, n_ret = call(t, target - t, returns, n_ret)
            t += done
            if t < target:  # the returns buffer is full: grow it and go on
                grown = np.empty(min(2 * returns.shape[0], n_steps), dtype=np.float64)
                grown[:n_ret] = returns[:n_ret]
                returns = grown
            elif progress is not None and (t % chunk == 0 or t == n_steps):
                progress(t)
        return t - t_start, t >= n_steps

    t_begin = time.perf_counter()
    _, _, timed = run_chunked(work, n_steps, budget, FIRST_CHUNK)
    seconds = time.perf_counter() - t_begin
    if timed and progress is not None and t % chunk != 0:
        progress(t)
    return _Run(returns[:n_ret].copy(), seconds, t, timed)


class _Buffer:
    """The Dyna model's transition arrays: allocated for every step up front, or, in a
    time-limited run, grown (doubling) as the steps come, so that a limit that stops a run
    early also bounds its memory."""

    def __init__(self, dtypes: tuple[Any, ...], n_steps: int, grow: bool) -> None:
        self.n_steps = n_steps
        size = min(n_steps, FIRST_CHUNK) if grow else n_steps
        self.arrays = tuple(np.zeros(size, dtype=d) for d in dtypes)

    def reserve(self, n: int) -> tuple[NDArray[Any], ...]:
        """The arrays, grown to hold at least n entries (their first entries kept)."""
        size = self.arrays[0].shape[0]
        if n > size:
            size = min(self.n_steps, max(n, 2 * size))
            grown = tuple(np.zeros(size, dtype=a.dtype) for a in self.arrays)
            for new, old in zip(grown, self.arrays, strict=True):
                new[: old.shape[0]] = old
            self.arrays = grown
        return self.arrays


#: A time-limited environment loop looks at the clock every this many steps.
ENV_CHECK_EVERY = 64


def _greedy_policy(Q: NDArray[np.float64]) -> NDArray[np.intp]:
    return np.argmax(Q, axis=1).astype(np.intp)


def _new_carry() -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    carry = np.zeros(4, dtype=np.int64)
    carry[K.C_RESET] = 1
    return carry, np.zeros(1, dtype=np.float64)


def _obs_index(obs: Any, n_states: int) -> int:
    try:
        s = operator.index(obs.item() if isinstance(obs, np.ndarray) else obs)
    except (TypeError, ValueError) as exc:
        raise MDPError(f"env returned observation {obs!r}, not a Discrete state index") from exc
    if not (0 <= s < n_states):
        raise MDPError(f"env returned observation {s}, out of range [0, {n_states})")
    return s


def _run_env(
    algo: str,
    c: _Common,
    table: NDArray[np.float64],
    counts: NDArray[np.int64],
    policy: NDArray[np.int64] | None,
    planning_steps: int,
    progress: Progress,
) -> _Run:
    """The generic loop over an environment's ``reset``/``step`` (any learner); with a time
    limit it is checked every ``ENV_CHECK_EVERY`` steps."""
    env, n_states = c.src.env, c.src.n_states
    gamma = c.src.gamma
    rng = seed_state(c.rng)
    env_seed = int(c.rng.integers(0, 2**31 - 1))
    alpha_s, eps_s = c.alpha.encode(), c.epsilon.encode()
    n_steps = c.n_steps
    dtypes = (np.int64, np.int64, np.float64, np.int64, np.bool_) if algo == "dyna" else ()
    buf = _Buffer(dtypes, n_steps, c.budget.limited)
    returns: list[float] = []
    first = True
    reset = True
    s = a = 0
    ep_len = 0
    ep_ret = 0.0
    t_begin = time.perf_counter()
    for t in range(n_steps):
        if t % ENV_CHECK_EVERY == 0 and t > 0 and c.budget.expired():
            break
        if reset:
            obs, _info = env.reset(seed=env_seed) if first else env.reset()
            first = False
            s = _obs_index(obs, n_states)
            ep_len, ep_ret, reset = 0, 0.0, False
            if algo == "sarsa":
                a = K.env_epsilon_greedy(table, s, eps_s, t, rng)
        if algo == "td0":
            assert policy is not None
            a = int(policy[s])
        elif algo != "sarsa":
            a = K.env_epsilon_greedy(table, s, eps_s, t, rng)
        obs2, r, terminated, truncated, _info = env.step(a)
        s2 = _obs_index(obs2, n_states)
        r = float(r)
        done = bool(terminated)
        if algo == "td0":
            K.env_td0_update(table, counts, s, r, s2, done, alpha_s, t, gamma)
        elif algo == "sarsa":
            a2 = 0 if done else K.env_epsilon_greedy(table, s2, eps_s, t, rng)
            K.env_sarsa_update(table, counts, s, a, r, s2, a2, done, alpha_s, t, gamma)
        else:
            K.env_q_update(table, counts, s, a, r, s2, done, alpha_s, t, gamma)
            if algo == "dyna":
                buf_s, buf_a, buf_r, buf_s2, buf_done = buf.reserve(t + 1)
                buf_s[t], buf_a[t], buf_r[t], buf_s2[t], buf_done[t] = s, a, r, s2, done
                K.plan_updates(
                    table,
                    counts,
                    buf_s,
                    buf_a,
                    buf_r,
                    buf_s2,
                    buf_done,
                    t + 1,
                    planning_steps,
                    alpha_s,
                    t,
                    gamma,
                    rng,
                )
        ep_ret += r
        ep_len += 1
        if done or bool(truncated) or ep_len >= c.max_ep:
            returns.append(ep_ret)
            reset = True
        else:
            s = s2
            if algo == "sarsa":
                a = a2
        if progress is not None and ((t + 1) % PROGRESS_CHUNK == 0 or t + 1 == n_steps):
            progress(t + 1)
    else:
        t = n_steps
    seconds = time.perf_counter() - t_begin
    timed = t < n_steps
    if timed and progress is not None:
        progress(t)
    return _Run(np.asarray(returns, dtype=np.float64), seconds, t, timed)


# =========================================================================== learners
def _control(
    algo: str,
    mdp_or_env: Any,
    n_steps: Any,
    alpha: Any,
    epsilon: Any,
    gamma: Any,
    seed: Any,
    start: Any,
    max_episode_steps: Any,
    Q0: Any,
    planning_steps: int,
    progress: Progress,
    time_limit_s: Any,
) -> LearningResult:
    c = _common(
        mdp_or_env, n_steps, alpha, epsilon, gamma, seed, start, max_episode_steps, time_limit_s
    )
    src = c.src
    Q = _check_q0(Q0, src.n_states, src.n_actions)
    counts = _counts(c.alpha, src.n_states, src.n_actions)
    if src.mdp is None:
        run = _run_env(algo, c, Q, counts, None, planning_steps, progress)
    else:
        run = _drive(
            _kernel_call(algo, c, src.mdp, Q, counts, planning_steps), c.n_steps, progress, c.budget
        )
    return LearningResult(
        Q=Q,
        policy=_greedy_policy(Q),
        episode_returns=run.returns,
        steps=run.steps,
        planning_updates=run.steps * planning_steps,
        seconds=run.seconds,
        stopped_by=run.stopped_by,
    )


def _kernel_call(
    algo: str,
    c: _Common,
    mdp: TabularMDP,
    Q: NDArray[np.float64],
    counts: NDArray[np.int64],
    planning_steps: int,
) -> KernelCall:
    """The compiled loop of a control learner on a TabularMDP, as a KernelCall."""
    term = mdp.terminal_mask
    Q[term] = 0.0  # a terminal state's value is 0; its row is never updated
    masked = mdp.action_mask is not None
    if mdp.action_mask is not None:
        Q[~mdp.action_mask] = -np.inf  # never greedy, never explored (epsilon_greedy_masked)
    assert c.starts is not None
    rng = seed_state(c.rng)
    carry, ep_ret = _new_carry()
    args = (
        mdp.next_state,
        mdp.prob,
        mdp.reward,
        term,
        c.starts,
        Q,
        counts,
        c.alpha.encode(),
        c.epsilon.encode(),
        c.src.gamma,
        c.max_ep,
    )
    if algo == "dyna":
        idx = mdp.next_state.dtype
        buf = _Buffer((idx, np.int32, idx), c.n_steps, c.budget.limited)

        def dyna(t0: int, n: int, ret: NDArray[np.float64], n_ret: int) -> tuple[int, int]:
            b_s, b_a, b_s2 = buf.reserve(t0 + n)
            return K.dyna_q_kernel(
                *args, t0, n, rng, carry, ep_ret, ret, n_ret, b_s, b_a, b_s2, planning_steps, masked
            )

        return dyna
    kernel = K.q_learning_kernel if algo == "q" else K.sarsa_kernel

    def call(t0: int, n: int, ret: NDArray[np.float64], n_ret: int) -> tuple[int, int]:
        return kernel(*args, t0, n, rng, carry, ep_ret, ret, n_ret, masked)

    return call


def q_learning(
    mdp_or_env: Any,
    *,
    n_steps: int,
    alpha: float | Schedule = 0.1,
    epsilon: float | Schedule = 0.1,
    gamma: float | None = None,
    seed: Seed,
    start: int | None = None,
    max_episode_steps: int = 1000,
    Q0: ArrayLike | None = None,
    progress: Progress = None,
    time_limit_s: float | None = None,
) -> LearningResult:
    """Tabular Q-learning (thesis eq. 3.11) with epsilon-greedy behaviour.

    Q(s, a) <- Q(s, a) + alpha [r + gamma max_a' Q(s', a') - Q(s, a)],
    the max dropped when s' is terminal.

    Parameters
    ----------
    mdp_or_env : TabularMDP, or an environment with Gymnasium's API over Discrete spaces.
    n_steps : real environment steps, >= 1.
    alpha : step size in (0, 1]: a float or a Schedule (VisitCount for stochastic MDPs).
    epsilon : exploration rate in [0, 1]: a float or a Schedule (may decay with the steps).
        A greedy choice breaks ties between equal Q values uniformly at random.
    gamma : discount; defaults to ``mdp.gamma``, required for an environment.
    seed : int or numpy Generator (required); the same seed gives bit-identical results.
    start : start state of every episode, or None for a uniformly random non-terminal one
        (TabularMDP only).
    max_episode_steps : an episode is truncated after this many steps (>= 1).
    Q0 : initial (S, A) action values, default zeros (copied; a TabularMDP's terminal rows
        are set to 0).
    progress : called with the number of steps done after every ``PROGRESS_CHUNK`` steps
        and at the end; the results do not depend on it.
    time_limit_s : wall-clock limit in seconds, or None (no limit). The run stops at the
        chunk boundary where the next chunk would end after it and returns what it learned
        so far, with
        ``steps`` < ``n_steps`` and ``stopped_by="time_limit"``; a run that ends within the
        limit is bit-identical to an unlimited one (see the module docstring).
    """
    return _control(
        "q",
        mdp_or_env,
        n_steps,
        alpha,
        epsilon,
        gamma,
        seed,
        start,
        max_episode_steps,
        Q0,
        0,
        progress,
        time_limit_s,
    )


def sarsa(
    mdp_or_env: Any,
    *,
    n_steps: int,
    alpha: float | Schedule = 0.1,
    epsilon: float | Schedule = 0.1,
    gamma: float | None = None,
    seed: Seed,
    start: int | None = None,
    max_episode_steps: int = 1000,
    Q0: ArrayLike | None = None,
    progress: Progress = None,
    time_limit_s: float | None = None,
) -> LearningResult:
    """On-policy SARSA: the target is r + gamma Q(s', a') with a' the next behaviour action.

    Q(s, a) <- Q(s, a) + alpha [r + gamma Q(s', a') - Q(s, a)]. It learns the value of the
    epsilon-greedy policy it follows; with epsilon decaying to 0 (a ``Linear`` or
    ``Exponential`` schedule) its greedy policy tends to the optimal one. The parameters
    are those of :func:`q_learning`.
    """
    return _control(
        "sarsa",
        mdp_or_env,
        n_steps,
        alpha,
        epsilon,
        gamma,
        seed,
        start,
        max_episode_steps,
        Q0,
        0,
        progress,
        time_limit_s,
    )


def dyna_q(
    mdp_or_env: Any,
    *,
    n_steps: int,
    alpha: float | Schedule = 0.1,
    epsilon: float | Schedule = 0.1,
    gamma: float | None = None,
    seed: Seed,
    start: int | None = None,
    max_episode_steps: int = 1000,
    Q0: ArrayLike | None = None,
    planning_steps: int = 10,
    progress: Progress = None,
    time_limit_s: float | None = None,
) -> LearningResult:
    """Dyna-Q (Sutton 1990; Sutton & Barto 2018, section 8.2).

    After each real step (a Q-learning update, eq. 3.11) the learner makes
    ``planning_steps`` simulated Q-learning updates from its model. The model is the buffer
    of every real transition (s, a, r, s') seen so far, and a simulated update uses one
    drawn uniformly from it: an empirical (sample) model, so repeated outcomes of a
    stochastic (s, a) are replayed in their observed proportions, which is correct for
    stochastic MDPs too. The buffer is preallocated for ``n_steps`` transitions: 12 bytes
    each, (s, a, s'), on a TabularMDP (whose R(s, a) and terminal flags are known), 21 on an
    environment (r and the episode end are stored too).

    ``steps`` of the result counts real steps only; ``planning_updates`` is
    ``n_steps * planning_steps``. A planning update uses the step size of the real step it
    follows (a VisitCount step size counts planning updates as updates of the pair).
    Other parameters as :func:`q_learning`.
    """
    ps = _check_int(planning_steps, "planning_steps", 0)
    return _control(
        "dyna",
        mdp_or_env,
        n_steps,
        alpha,
        epsilon,
        gamma,
        seed,
        start,
        max_episode_steps,
        Q0,
        ps,
        progress,
        time_limit_s,
    )


def td0(
    mdp_or_env: Any,
    policy: ArrayLike,
    *,
    n_steps: int,
    alpha: float | Schedule,
    gamma: float | None = None,
    seed: Seed,
    start: int | None = None,
    max_episode_steps: int = 1000,
    progress: Progress = None,
    time_limit_s: float | None = None,
) -> TDResult:
    """TD(0) evaluation of a deterministic policy (thesis eq. 3.8).

    V(s) <- V(s) + alpha [r + gamma V(s') - V(s)], following ``policy`` (an (S,) array of
    actions) with no exploration; V(s') is taken as 0 when s' is terminal. States the
    policy never reaches keep V = 0. On a masked TabularMDP a policy that takes a masked
    action is refused (MDPError). Other parameters (``time_limit_s`` too) as
    :func:`q_learning`.
    """
    c = _common(
        mdp_or_env, n_steps, alpha, 0.0, gamma, seed, start, max_episode_steps, time_limit_s
    )
    src = c.src
    pi = _check_policy(policy, src.n_states, src.n_actions)
    if src.mdp is not None and src.mdp.action_mask is not None:
        src.mdp.check_policy(pi)  # refuses a masked action
    V = np.zeros(src.n_states, dtype=np.float64)
    counts = _counts(c.alpha, src.n_states, 1)
    if src.mdp is None:
        run = _run_env("td0", c, V, counts, pi, 0, progress)
    else:
        mdp = src.mdp
        assert c.starts is not None
        rng = seed_state(c.rng)
        carry, ep_ret = _new_carry()
        args = (
            mdp.next_state,
            mdp.prob,
            mdp.reward,
            mdp.terminal_mask,
            c.starts,
            pi,
            V,
            counts,
            c.alpha.encode(),
            src.gamma,
            c.max_ep,
        )

        def call(t0: int, n: int, ret: NDArray[np.float64], n_ret: int) -> tuple[int, int]:
            return K.td0_kernel(*args, t0, n, rng, carry, ep_ret, ret, n_ret)

        run = _drive(call, c.n_steps, progress, c.budget)
    return TDResult(
        V=V,
        episode_returns=run.returns,
        steps=run.steps,
        seconds=run.seconds,
        stopped_by=run.stopped_by,
    )
