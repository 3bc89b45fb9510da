"""numba kernels of the model-free learners (see :mod:`auvplan.mdp.learners`).

Each kernel runs up to ``n`` real steps of one learner on a :class:`TabularMDP`'s arrays and
returns ``(steps_done, n_returns)``. Everything a run needs to continue is kept in arrays
that the kernel updates in place: the value table, the visit counts, the xoshiro256** state
``rng``, ``carry`` (int64: state, action, episode length, needs-reset flag) and ``ep_ret``
(float64: return of the running episode). So a run split into chunks (to report progress)
is bit-identical to a run in one call.

Inside the loop the generator state is a tuple in registers (see :mod:`auvplan.mdp._rng`)
and the schedules' kinds and constants are read once before the loop, so the common case
(constant alpha and epsilon) costs no branch the compiler cannot hoist.

A kernel stops early, before starting a new episode, when the ``returns`` buffer is full;
the caller grows the buffer and calls again.

The loops allocate nothing. Transition sampling has a fast path for K == 1 (deterministic
MDPs draw no random number for the successor).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from auvplan.mdp._rng import load, next_float, next_int, store
from auvplan.mdp.schedules import KIND_CONSTANT, KIND_VISIT_COUNT, schedule_value

# carry slots
C_STATE = 0
C_ACTION = 1
C_EP_LEN = 2
C_RESET = 3


# --------------------------------------------------------------------------- helpers
# Every helper that draws random numbers takes the generator state ``st`` and returns it
# advanced, as the last element of its result.
@njit(cache=True, inline="always")
def sample_next(next_state: Any, prob: Any, s: int, a: int, st: Any) -> Any:
    """s' drawn from prob[s, a, :] by inverse CDF (no draw when K == 1)."""
    K = next_state.shape[2]
    if K == 1:
        return int(next_state[s, a, 0]), st
    u, st = next_float(st)
    c = 0.0
    last = 0
    for k in range(K):
        p = prob[s, a, k]
        if p > 0.0:
            c += p
            last = k
            if u < c:
                return int(next_state[s, a, k]), st
    # u fell beyond the rounded row sum (at most 1e-9 away): take the last real successor
    return int(next_state[s, a, last]), st


@njit(cache=True, inline="always")
def q_max(Q: Any, s: int) -> float:
    A = Q.shape[1]
    m = Q[s, 0]
    for a in range(1, A):
        q = Q[s, a]
        if q > m:
            m = q
    return m


@njit(cache=True, inline="always")
def greedy(Q: Any, s: int, st: Any) -> Any:
    """argmax_a Q(s, a), ties broken uniformly at random (one draw, only on a tie)."""
    A = Q.shape[1]
    best = Q[s, 0]
    arg = 0
    ties = 1
    for a in range(1, A):
        q = Q[s, a]
        if q > best:
            best = q
            arg = a
            ties = 1
        elif q == best:
            ties += 1
    if ties == 1:
        return arg, st
    k, st = next_int(st, ties)
    for a in range(A):
        if Q[s, a] == best:
            if k == 0:
                return a, st
            k -= 1
    return arg, st


@njit(cache=True, inline="always")
def epsilon_greedy(Q: Any, s: int, eps: float, st: Any) -> Any:
    """A uniformly random action with probability eps, else a greedy one (no draw at eps 0)."""
    if eps > 0.0:
        u, st = next_float(st)
        if u < eps:
            return next_int(st, Q.shape[1])
    return greedy(Q, s, st)


@njit(cache=True, inline="always")
def epsilon_greedy_masked(Q: Any, s: int, eps: float, st: Any) -> Any:
    """:func:`epsilon_greedy` for a masked model, whose masked actions have Q = -inf (see
    :mod:`auvplan.mdp.learners`): greedy never picks one, and a random draw that hits one
    is drawn again, so the random action is uniform over the allowed ones."""
    if eps > 0.0:
        u, st = next_float(st)
        if u < eps:
            a, st = next_int(st, Q.shape[1])
            while Q[s, a] == -np.inf:
                a, st = next_int(st, Q.shape[1])
            return a, st
    return greedy(Q, s, st)


@njit(cache=True, inline="always")
def choose(Q: Any, s: int, eps: float, st: Any, masked: bool) -> Any:
    """The behaviour action; ``masked`` is a compile-time constant in every kernel, so an
    unmasked run compiles to plain :func:`epsilon_greedy`."""
    if masked:
        return epsilon_greedy_masked(Q, s, eps, st)
    return epsilon_greedy(Q, s, eps, st)


@njit(cache=True, inline="always")
def draw_start(starts: Any, st: Any) -> Any:
    n = starts.shape[0]
    if n == 1:
        return int(starts[0]), st
    k, st = next_int(st, n)
    return int(starts[k]), st


@njit(cache=True, inline="always")
def step_size(
    kind: int, p1: float, p2: float, sched: Any, t: int, counts: Any, s: int, a: int
) -> float:
    """alpha for an update of (s, a) at real step t; counts the update for VisitCount.

    ``kind``, ``p1``, ``p2`` are ``sched[0]``, ``sched[1]``, ``sched[2]``, read once before
    the loop.
    """
    if kind == KIND_CONSTANT:
        return p1
    if kind == KIND_VISIT_COUNT:
        c = counts[s, a]
        counts[s, a] = c + 1
        return p1 / (1.0 + c) ** p2
    return schedule_value(sched, float(t), 0.0)


@njit(cache=True, inline="always")
def explore_rate(kind: int, p1: float, sched: Any, t: int) -> float:
    if kind == KIND_CONSTANT:
        return p1
    return schedule_value(sched, float(t), 0.0)


# --------------------------------------------------------------------------- Q-learning
@njit(cache=True, inline="always")
def _q_learning_loop(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    Q: Any,
    counts: Any,
    alpha_s: Any,
    eps_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    al_kind: int,
    ep_kind: int,
    masked: bool,
) -> tuple[int, int]:
    """Q(s,a) += alpha (r + gamma max_a' Q(s',a') - Q(s,a))  (thesis eq. 3.11)."""
    cap = returns.shape[0]
    al_p1, al_p2 = alpha_s[1], alpha_s[2]
    ep_p1 = eps_s[1]
    st = load(rng)
    s = carry[C_STATE]
    ep_len = carry[C_EP_LEN]
    reset = carry[C_RESET]
    ep_ret = ep_ret_a[0]
    i = 0
    while i < n:
        if reset:
            if n_ret >= cap:
                break
            s, st = draw_start(starts, st)
            ep_len = 0
            ep_ret = 0.0
            reset = 0
        t = t0 + i
        a, st = choose(Q, s, explore_rate(ep_kind, ep_p1, eps_s, t), st, masked)
        s2, st = sample_next(next_state, prob, s, a, st)
        r = reward[s, a]
        done = terminal[s2]
        target = r if done else r + gamma * q_max(Q, s2)
        alpha = step_size(al_kind, al_p1, al_p2, alpha_s, t, counts, s, a)
        Q[s, a] += alpha * (target - Q[s, a])
        ep_ret += r
        ep_len += 1
        i += 1
        if done or ep_len >= max_ep:
            returns[n_ret] = ep_ret
            n_ret += 1
            reset = 1
        else:
            s = s2
    store(rng, st)
    carry[C_STATE] = s
    carry[C_EP_LEN] = ep_len
    carry[C_RESET] = reset
    ep_ret_a[0] = ep_ret
    return i, n_ret


# --------------------------------------------------------------------------- SARSA
@njit(cache=True, inline="always")
def _sarsa_loop(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    Q: Any,
    counts: Any,
    alpha_s: Any,
    eps_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    al_kind: int,
    ep_kind: int,
    masked: bool,
) -> tuple[int, int]:
    """Q(s,a) += alpha (r + gamma Q(s',a') - Q(s,a)), a' the next behaviour action."""
    cap = returns.shape[0]
    al_p1, al_p2 = alpha_s[1], alpha_s[2]
    ep_p1 = eps_s[1]
    st = load(rng)
    s = carry[C_STATE]
    a = carry[C_ACTION]
    ep_len = carry[C_EP_LEN]
    reset = carry[C_RESET]
    ep_ret = ep_ret_a[0]
    i = 0
    while i < n:
        t = t0 + i
        eps = explore_rate(ep_kind, ep_p1, eps_s, t)
        if reset:
            if n_ret >= cap:
                break
            s, st = draw_start(starts, st)
            a, st = choose(Q, s, eps, st, masked)
            ep_len = 0
            ep_ret = 0.0
            reset = 0
        s2, st = sample_next(next_state, prob, s, a, st)
        r = reward[s, a]
        done = terminal[s2]
        if done:
            a2 = 0
            target = r
        else:
            a2, st = choose(Q, s2, eps, st, masked)
            target = r + gamma * Q[s2, a2]
        alpha = step_size(al_kind, al_p1, al_p2, alpha_s, t, counts, s, a)
        Q[s, a] += alpha * (target - Q[s, a])
        ep_ret += r
        ep_len += 1
        i += 1
        if done or ep_len >= max_ep:
            returns[n_ret] = ep_ret
            n_ret += 1
            reset = 1
        else:
            s = s2
            a = a2
    store(rng, st)
    carry[C_STATE] = s
    carry[C_ACTION] = a
    carry[C_EP_LEN] = ep_len
    carry[C_RESET] = reset
    ep_ret_a[0] = ep_ret
    return i, n_ret


# --------------------------------------------------------------------------- Dyna-Q
@njit(cache=True, inline="always")
def _plan(
    Q: Any,
    counts: Any,
    buf_s: Any,
    buf_a: Any,
    buf_r: Any,
    buf_s2: Any,
    buf_done: Any,
    n_stored: int,
    n_plan: int,
    al_kind: int,
    al_p1: float,
    al_p2: float,
    alpha_s: Any,
    t: int,
    gamma: float,
    st: Any,
) -> Any:
    for _ in range(n_plan):
        j, st = next_int(st, n_stored)
        ps = buf_s[j]
        pa = buf_a[j]
        pr = buf_r[j]
        target = pr if buf_done[j] else pr + gamma * q_max(Q, buf_s2[j])
        alpha = step_size(al_kind, al_p1, al_p2, alpha_s, t, counts, ps, pa)
        Q[ps, pa] += alpha * (target - Q[ps, pa])
    return st


@njit(cache=True, inline="always")
def _plan_model(
    Q: Any,
    counts: Any,
    buf_s: Any,
    buf_a: Any,
    buf_s2: Any,
    reward: Any,
    terminal: Any,
    n_stored: int,
    n_plan: int,
    al_kind: int,
    al_p1: float,
    al_p2: float,
    alpha_s: Any,
    t: int,
    gamma: float,
    st: Any,
) -> Any:
    """:func:`_plan` for a TabularMDP, whose reward R(s, a) and terminal flags are known: the
    buffer then holds only (s, a, s'), 12 bytes a step instead of 21, and the updates are the
    same, bit for bit."""
    for _ in range(n_plan):
        j, st = next_int(st, n_stored)
        ps = buf_s[j]
        pa = buf_a[j]
        ps2 = buf_s2[j]
        pr = reward[ps, pa]
        target = pr if terminal[ps2] else pr + gamma * q_max(Q, ps2)
        alpha = step_size(al_kind, al_p1, al_p2, alpha_s, t, counts, ps, pa)
        Q[ps, pa] += alpha * (target - Q[ps, pa])
    return st


@njit(cache=True)
def plan_updates(
    Q: Any,
    counts: Any,
    buf_s: Any,
    buf_a: Any,
    buf_r: Any,
    buf_s2: Any,
    buf_done: Any,
    n_stored: int,
    n_plan: int,
    alpha_s: Any,
    t: int,
    gamma: float,
    rng: Any,
) -> None:
    """``n_plan`` Q-learning updates on transitions drawn uniformly from the first
    ``n_stored`` entries of the buffer (the empirical model of Dyna-Q)."""
    st = load(rng)
    st = _plan(
        Q,
        counts,
        buf_s,
        buf_a,
        buf_r,
        buf_s2,
        buf_done,
        n_stored,
        n_plan,
        int(alpha_s[0]),
        alpha_s[1],
        alpha_s[2],
        alpha_s,
        t,
        gamma,
        st,
    )
    store(rng, st)


@njit(cache=True, inline="always")
def _dyna_q_loop(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    Q: Any,
    counts: Any,
    alpha_s: Any,
    eps_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    buf_s: Any,
    buf_a: Any,
    buf_s2: Any,
    n_plan: int,
    al_kind: int,
    ep_kind: int,
    masked: bool,
) -> tuple[int, int]:
    """Q-learning on each real step, then ``n_plan`` updates from the stored transitions.

    The transition of real step t is stored at buffer index t, so after it the model holds
    t + 1 transitions.
    """
    cap = returns.shape[0]
    al_p1, al_p2 = alpha_s[1], alpha_s[2]
    ep_p1 = eps_s[1]
    st = load(rng)
    s = carry[C_STATE]
    ep_len = carry[C_EP_LEN]
    reset = carry[C_RESET]
    ep_ret = ep_ret_a[0]
    i = 0
    while i < n:
        if reset:
            if n_ret >= cap:
                break
            s, st = draw_start(starts, st)
            ep_len = 0
            ep_ret = 0.0
            reset = 0
        t = t0 + i
        a, st = choose(Q, s, explore_rate(ep_kind, ep_p1, eps_s, t), st, masked)
        s2, st = sample_next(next_state, prob, s, a, st)
        r = reward[s, a]
        done = terminal[s2]
        target = r if done else r + gamma * q_max(Q, s2)
        alpha = step_size(al_kind, al_p1, al_p2, alpha_s, t, counts, s, a)
        Q[s, a] += alpha * (target - Q[s, a])
        buf_s[t] = s
        buf_a[t] = a
        buf_s2[t] = s2
        st = _plan_model(
            Q,
            counts,
            buf_s,
            buf_a,
            buf_s2,
            reward,
            terminal,
            t + 1,
            n_plan,
            al_kind,
            al_p1,
            al_p2,
            alpha_s,
            t,
            gamma,
            st,
        )
        ep_ret += r
        ep_len += 1
        i += 1
        if done or ep_len >= max_ep:
            returns[n_ret] = ep_ret
            n_ret += 1
            reset = 1
        else:
            s = s2
    store(rng, st)
    carry[C_STATE] = s
    carry[C_EP_LEN] = ep_len
    carry[C_RESET] = reset
    ep_ret_a[0] = ep_ret
    return i, n_ret


# --------------------------------------------------------------------------- TD(0)
@njit(cache=True, inline="always")
def _td0_loop(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    policy: Any,
    V: Any,
    counts: Any,
    alpha_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    al_kind: int,
) -> tuple[int, int]:
    """V(s) += alpha (r + gamma V(s') - V(s)) following ``policy``  (thesis eq. 3.8).

    ``counts`` has shape (S, 1): the visit count of (s, policy(s)).
    """
    cap = returns.shape[0]
    al_p1, al_p2 = alpha_s[1], alpha_s[2]
    st = load(rng)
    s = carry[C_STATE]
    ep_len = carry[C_EP_LEN]
    reset = carry[C_RESET]
    ep_ret = ep_ret_a[0]
    i = 0
    while i < n:
        if reset:
            if n_ret >= cap:
                break
            s, st = draw_start(starts, st)
            ep_len = 0
            ep_ret = 0.0
            reset = 0
        t = t0 + i
        a = policy[s]
        s2, st = sample_next(next_state, prob, s, a, st)
        r = reward[s, a]
        done = terminal[s2]
        target = r if done else r + gamma * V[s2]
        alpha = step_size(al_kind, al_p1, al_p2, alpha_s, t, counts, s, 0)
        V[s] += alpha * (target - V[s])
        ep_ret += r
        ep_len += 1
        i += 1
        if done or ep_len >= max_ep:
            returns[n_ret] = ep_ret
            n_ret += 1
            reset = 1
        else:
            s = s2
    store(rng, st)
    carry[C_STATE] = s
    carry[C_EP_LEN] = ep_len
    carry[C_RESET] = reset
    ep_ret_a[0] = ep_ret
    return i, n_ret


# --------------------------------------------------------------------------- kernels
# Each kernel calls its (inlined) loop twice: once with the schedule kinds as the literal
# KIND_CONSTANT, which lets the compiler fold the schedule code away in the common case
# of a constant alpha and epsilon, and once with the kinds read at run time.
@njit(cache=True)
def q_learning_kernel(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    Q: Any,
    counts: Any,
    alpha_s: Any,
    eps_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    masked: bool,
) -> tuple[int, int]:
    """Run up to ``n`` Q-learning steps from global step ``t0`` (see the module docstring);
    ``masked``: the model has an action mask (its masked Q are -inf)."""
    al_kind = int(alpha_s[0])
    ep_kind = int(eps_s[0])
    if masked:
        return _q_learning_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            Q,
            counts,
            alpha_s,
            eps_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            al_kind,
            ep_kind,
            True,
        )
    if al_kind == KIND_CONSTANT and ep_kind == KIND_CONSTANT:
        return _q_learning_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            Q,
            counts,
            alpha_s,
            eps_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            KIND_CONSTANT,
            KIND_CONSTANT,
            False,
        )
    return _q_learning_loop(
        next_state,
        prob,
        reward,
        terminal,
        starts,
        Q,
        counts,
        alpha_s,
        eps_s,
        gamma,
        max_ep,
        t0,
        n,
        rng,
        carry,
        ep_ret_a,
        returns,
        n_ret,
        al_kind,
        ep_kind,
        False,
    )


@njit(cache=True)
def sarsa_kernel(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    Q: Any,
    counts: Any,
    alpha_s: Any,
    eps_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    masked: bool,
) -> tuple[int, int]:
    """Run up to ``n`` SARSA steps from global step ``t0``."""
    al_kind = int(alpha_s[0])
    ep_kind = int(eps_s[0])
    if masked:
        return _sarsa_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            Q,
            counts,
            alpha_s,
            eps_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            al_kind,
            ep_kind,
            True,
        )
    if al_kind == KIND_CONSTANT and ep_kind == KIND_CONSTANT:
        return _sarsa_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            Q,
            counts,
            alpha_s,
            eps_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            KIND_CONSTANT,
            KIND_CONSTANT,
            False,
        )
    return _sarsa_loop(
        next_state,
        prob,
        reward,
        terminal,
        starts,
        Q,
        counts,
        alpha_s,
        eps_s,
        gamma,
        max_ep,
        t0,
        n,
        rng,
        carry,
        ep_ret_a,
        returns,
        n_ret,
        al_kind,
        ep_kind,
        False,
    )


@njit(cache=True)
def dyna_q_kernel(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    Q: Any,
    counts: Any,
    alpha_s: Any,
    eps_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
    buf_s: Any,
    buf_a: Any,
    buf_s2: Any,
    n_plan: int,
    masked: bool,
) -> tuple[int, int]:
    """Run up to ``n`` real Dyna-Q steps (each followed by ``n_plan`` planning updates)."""
    al_kind = int(alpha_s[0])
    ep_kind = int(eps_s[0])
    if masked:
        return _dyna_q_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            Q,
            counts,
            alpha_s,
            eps_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            buf_s,
            buf_a,
            buf_s2,
            n_plan,
            al_kind,
            ep_kind,
            True,
        )
    if al_kind == KIND_CONSTANT and ep_kind == KIND_CONSTANT:
        return _dyna_q_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            Q,
            counts,
            alpha_s,
            eps_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            buf_s,
            buf_a,
            buf_s2,
            n_plan,
            KIND_CONSTANT,
            KIND_CONSTANT,
            False,
        )
    return _dyna_q_loop(
        next_state,
        prob,
        reward,
        terminal,
        starts,
        Q,
        counts,
        alpha_s,
        eps_s,
        gamma,
        max_ep,
        t0,
        n,
        rng,
        carry,
        ep_ret_a,
        returns,
        n_ret,
        buf_s,
        buf_a,
        buf_s2,
        n_plan,
        al_kind,
        ep_kind,
        False,
    )


@njit(cache=True)
def td0_kernel(
    next_state: Any,
    prob: Any,
    reward: Any,
    terminal: Any,
    starts: Any,
    policy: Any,
    V: Any,
    counts: Any,
    alpha_s: Any,
    gamma: float,
    max_ep: int,
    t0: int,
    n: int,
    rng: Any,
    carry: Any,
    ep_ret_a: Any,
    returns: Any,
    n_ret: int,
) -> tuple[int, int]:
    """Run up to ``n`` TD(0) steps following ``policy``."""
    al_kind = int(alpha_s[0])
    if al_kind == KIND_CONSTANT:
        return _td0_loop(
            next_state,
            prob,
            reward,
            terminal,
            starts,
            policy,
            V,
            counts,
            alpha_s,
            gamma,
            max_ep,
            t0,
            n,
            rng,
            carry,
            ep_ret_a,
            returns,
            n_ret,
            KIND_CONSTANT,
        )
    return _td0_loop(
        next_state,
        prob,
        reward,
        terminal,
        starts,
        policy,
        V,
        counts,
        alpha_s,
        gamma,
        max_ep,
        t0,
        n,
        rng,
        carry,
        ep_ret_a,
        returns,
        n_ret,
        al_kind,
    )


# --------------------------------------------------------------------------- env path
# Small compiled pieces the generic (Python-loop) environment path calls once per step, so
# it shares the RNG, tie-breaking and update arithmetic of the kernels above.
@njit(cache=True)
def env_epsilon_greedy(Q: Any, s: int, eps_s: Any, t: int, rng: Any) -> int:
    st = load(rng)
    a, st = epsilon_greedy(Q, s, explore_rate(int(eps_s[0]), eps_s[1], eps_s, t), st)
    store(rng, st)
    return a


@njit(cache=True)
def env_q_update(
    Q: Any,
    counts: Any,
    s: int,
    a: int,
    r: float,
    s2: int,
    done: bool,
    alpha_s: Any,
    t: int,
    gamma: float,
) -> None:
    target = r if done else r + gamma * q_max(Q, s2)
    alpha = step_size(int(alpha_s[0]), alpha_s[1], alpha_s[2], alpha_s, t, counts, s, a)
    Q[s, a] += alpha * (target - Q[s, a])


@njit(cache=True)
def env_sarsa_update(
    Q: Any,
    counts: Any,
    s: int,
    a: int,
    r: float,
    s2: int,
    a2: int,
    done: bool,
    alpha_s: Any,
    t: int,
    gamma: float,
) -> None:
    target = r if done else r + gamma * Q[s2, a2]
    alpha = step_size(int(alpha_s[0]), alpha_s[1], alpha_s[2], alpha_s, t, counts, s, a)
    Q[s, a] += alpha * (target - Q[s, a])


@njit(cache=True)
def env_td0_update(
    V: Any,
    counts: Any,
    s: int,
    r: float,
    s2: int,
    done: bool,
    alpha_s: Any,
    t: int,
    gamma: float,
) -> None:
    target = r if done else r + gamma * V[s2]
    alpha = step_size(int(alpha_s[0]), alpha_s[1], alpha_s[2], alpha_s, t, counts, s, 0)
    V[s] += alpha * (target - V[s])
