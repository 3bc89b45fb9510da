"""Numba kernels behind :mod:`auvplan.mdp.planners`.

Every kernel works on the successor arrays of a :class:`~auvplan.mdp.model.TabularMDP`
(``ns`` (S, A, K) state indices, ``pr`` (S, A, K) probabilities, ``rw`` (S, A) rewards) and
loops over s, a, k in compiled code: no Python loop over states and no S x S matrix.
Padded successors carry probability 0 and contribute ``0 * V[ns]`` (V is always finite).

The kernels are private: they trust their caller (``planners``) to have validated shapes,
dtypes and parameters, and they are compiled with ``cache=True`` so that only the first run
on a machine pays the compile time.

Value iteration has two families of kernels. The *reference* kernels (:func:`vi_jacobi`,
:func:`vi_jacobi_k1`, :func:`vi_gauss_seidel`) are the plain loops; the tests check every
fast kernel against them. The *fast* kernels (section "fast value iteration" below) compute
the same iterates with fewer instructions:

* state indices arrive as an unsigned view of ``next_state`` (``uint32`` for the int32
  arrays), so no negative-index wraparound code is generated around the gathers;
* the maximum over actions is a balanced tree (A = 4, 6, 8 unrolled, selected once per
  call) and the sup-norm of the change is kept in two accumulators over pairs of states, so
  the loop-carried dependency chains are short;
* for deterministic models (K = 1, every probability exactly 1) the kernels keep
  W = gamma V next to V, so a backup is ``max_a R[s, a] + W[next[s, a]]``: no probability
  load and no multiplication per pair. Since gamma * 1.0 * V[j] == gamma * V[j] exactly,
  the iterates are bit-identical to the reference kernels';
* the arithmetic is never reassociated or contracted (``fastmath`` is limited to the
  no-NaN and no-signed-zero flags, which only let max/abs compile to min/max instructions),
  so each fast kernel returns the reference kernel's V bit for bit;
* Jacobi sweeps can run on all cores (``parallel=True``: numba ``prange`` over blocks of
  states; the result does not depend on the number of threads).

Gauss-Seidel kernels sweep in place, forward, or alternately forward and backward
(symmetric Gauss-Seidel), which carries values along paths of either index direction in
one pair of sweeps.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

# --------------------------------------------------------------------------- value iteration


@njit(cache=True)
def vi_jacobi(ns, pr, rw, gamma, V, threshold, max_iter):
    """Jacobi value iteration, V_{n+1} = T V_n (eq. 3.6), until ||V_{n+1} - V_n|| < threshold.

    Each sweep is one fused pass: for every state the backup max_a (R + gamma sum_k p V[ns])
    and the sup-norm of the change. Returns (V_{n+1}, sweeps, last change).
    """
    S, A, K = ns.shape
    cur = V.copy()
    nxt = np.empty_like(cur)
    delta = np.inf
    it = 0
    while it < max_iter:
        it += 1
        delta = 0.0
        for s in range(S):
            best = -np.inf
            for a in range(A):
                acc = 0.0
                for k in range(K):
                    acc += pr[s, a, k] * cur[ns[s, a, k]]
                q = rw[s, a] + gamma * acc
                if q > best:
                    best = q
            nxt[s] = best
            d = abs(best - cur[s])
            if d > delta:
                delta = d
        cur, nxt = nxt, cur
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True)
def vi_jacobi_k1(ns2, pr2, rw, gamma, V, threshold, max_iter):
    """:func:`vi_jacobi` for K == 1 (one successor per pair), with (S, A) arrays."""
    S, A = ns2.shape
    cur = V.copy()
    nxt = np.empty_like(cur)
    delta = np.inf
    it = 0
    while it < max_iter:
        it += 1
        delta = 0.0
        for s in range(S):
            best = -np.inf
            for a in range(A):
                q = rw[s, a] + gamma * pr2[s, a] * cur[ns2[s, a]]
                if q > best:
                    best = q
            nxt[s] = best
            d = abs(best - cur[s])
            if d > delta:
                delta = d
        cur, nxt = nxt, cur
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True)
def vi_gauss_seidel(ns, pr, rw, gamma, V, threshold, max_iter):
    """Gauss-Seidel value iteration: the backup of state s reads the values already updated
    in this sweep for states < s. Same stopping rule and return value as :func:`vi_jacobi`."""
    S, A, K = ns.shape
    cur = V.copy()
    delta = np.inf
    it = 0
    while it < max_iter:
        it += 1
        delta = 0.0
        for s in range(S):
            best = -np.inf
            for a in range(A):
                acc = 0.0
                for k in range(K):
                    acc += pr[s, a, k] * cur[ns[s, a, k]]
                q = rw[s, a] + gamma * acc
                if q > best:
                    best = q
            d = abs(best - cur[s])
            cur[s] = best
            if d > delta:
                delta = d
        if delta < threshold:
            break
    return cur, it, delta


# --------------------------------------------------------------------------- fast value iteration
# Only the no-NaN / no-signed-zero flags: max and abs become maxsd / andpd, while additions
# and multiplications keep IEEE semantics and their order (no reassociation, no FMA).
_FM = {"nnan", "nsz"}


@njit(cache=True, fastmath=_FM, inline="always")
def _det_best(ns, rw, W, b, A):
    """max_a rw[b + a] + W[ns[b + a]] over the A entries of one state (K = 1 layout)."""
    if A == 4:
        q0 = rw[b] + W[ns[b]]
        q1 = rw[b + 1] + W[ns[b + 1]]
        q2 = rw[b + 2] + W[ns[b + 2]]
        q3 = rw[b + 3] + W[ns[b + 3]]
        return max(max(q0, q1), max(q2, q3))
    if A == 6:
        q0 = rw[b] + W[ns[b]]
        q1 = rw[b + 1] + W[ns[b + 1]]
        q2 = rw[b + 2] + W[ns[b + 2]]
        q3 = rw[b + 3] + W[ns[b + 3]]
        q4 = rw[b + 4] + W[ns[b + 4]]
        q5 = rw[b + 5] + W[ns[b + 5]]
        return max(max(max(q0, q1), max(q2, q3)), max(q4, q5))
    if A == 8:
        q0 = rw[b] + W[ns[b]]
        q1 = rw[b + 1] + W[ns[b + 1]]
        q2 = rw[b + 2] + W[ns[b + 2]]
        q3 = rw[b + 3] + W[ns[b + 3]]
        q4 = rw[b + 4] + W[ns[b + 4]]
        q5 = rw[b + 5] + W[ns[b + 5]]
        q6 = rw[b + 6] + W[ns[b + 6]]
        q7 = rw[b + 7] + W[ns[b + 7]]
        return max(max(max(q0, q1), max(q2, q3)), max(max(q4, q5), max(q6, q7)))
    best0 = rw[b] + W[ns[b]]
    best1 = best0
    j = b + 1
    end = b + A
    while j + 1 < end:
        best0 = max(best0, rw[j] + W[ns[j]])
        best1 = max(best1, rw[j + 1] + W[ns[j + 1]])
        j += 2
    if j < end:
        best0 = max(best0, rw[j] + W[ns[j]])
    return max(best0, best1)


@njit(cache=True, fastmath=_FM, inline="always")
def _gen_best(ns, pr, rw, gamma, V, s, A, K):
    """max_a rw[s, a] + gamma sum_k pr[s, a, k] V[ns[s, a, k]], summed in k order (the
    reference kernels' arithmetic)."""
    best = 0.0
    for a in range(A):
        acc = 0.0
        for k in range(K):
            acc += pr[s, a, k] * V[ns[s, a, k]]
        q = rw[s, a] + gamma * acc
        best = q if a == 0 else max(best, q)
    return best


@njit(cache=True, fastmath=_FM, inline="always")
def _jacobi_det_block(ns, rw, A, gamma, cur, W, nxt, Wn, s0, s1):
    """One Jacobi sweep over states [s0, s1) of a deterministic model; returns the largest
    |change|."""
    d0 = 0.0
    d1 = 0.0
    s = s0
    while s + 1 < s1:
        b0 = _det_best(ns, rw, W, s * A, A)
        b1 = _det_best(ns, rw, W, s * A + A, A)
        nxt[s] = b0
        nxt[s + 1] = b1
        Wn[s] = gamma * b0
        Wn[s + 1] = gamma * b1
        d0 = max(d0, abs(b0 - cur[s]))
        d1 = max(d1, abs(b1 - cur[s + 1]))
        s += 2
    if s < s1:
        b0 = _det_best(ns, rw, W, s * A, A)
        nxt[s] = b0
        Wn[s] = gamma * b0
        d0 = max(d0, abs(b0 - cur[s]))
    return max(d0, d1)


@njit(cache=True, fastmath=_FM, inline="always")
def _jacobi_gen_block(ns, pr, rw, gamma, cur, nxt, s0, s1):
    """One Jacobi sweep over states [s0, s1) of a general model; returns the largest
    |change|."""
    A = ns.shape[1]
    K = ns.shape[2]
    d0 = 0.0
    d1 = 0.0
    s = s0
    while s + 1 < s1:
        b0 = _gen_best(ns, pr, rw, gamma, cur, s, A, K)
        b1 = _gen_best(ns, pr, rw, gamma, cur, s + 1, A, K)
        nxt[s] = b0
        nxt[s + 1] = b1
        d0 = max(d0, abs(b0 - cur[s]))
        d1 = max(d1, abs(b1 - cur[s + 1]))
        s += 2
    if s < s1:
        b0 = _gen_best(ns, pr, rw, gamma, cur, s, A, K)
        nxt[s] = b0
        d0 = max(d0, abs(b0 - cur[s]))
    return max(d0, d1)


@njit(cache=True, fastmath=_FM, inline="always")
def _jacobi_det_run(ns, rw, A, gamma, V, threshold, max_iter):
    S = V.shape[0]
    cur = V.copy()
    nxt = np.empty_like(cur)
    W = gamma * cur
    Wn = np.empty_like(cur)
    delta = 0.0
    it = 0
    while it < max_iter:
        it += 1
        delta = _jacobi_det_block(ns, rw, A, gamma, cur, W, nxt, Wn, 0, S)
        cur, nxt = nxt, cur
        W, Wn = Wn, W
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True, fastmath=_FM)
def vi_jacobi_det(ns, rw, gamma, V, threshold, max_iter):
    """Jacobi value iteration of a deterministic model (K = 1, probabilities exactly 1).

    ``ns`` and ``rw`` are the flat (S * A,) views of ``next_state`` (unsigned) and
    ``reward``. Same iterates, stopping rule and return value as :func:`vi_jacobi_k1`.
    """
    A = ns.shape[0] // V.shape[0]
    if A == 4:
        return _jacobi_det_run(ns, rw, 4, gamma, V, threshold, max_iter)
    if A == 6:
        return _jacobi_det_run(ns, rw, 6, gamma, V, threshold, max_iter)
    if A == 8:
        return _jacobi_det_run(ns, rw, 8, gamma, V, threshold, max_iter)
    return _jacobi_det_run(ns, rw, A, gamma, V, threshold, max_iter)


@njit(cache=True, fastmath=_FM)
def vi_jacobi_fast(ns, pr, rw, gamma, V, threshold, max_iter):
    """Jacobi value iteration of a general model (``ns`` an unsigned view); the iterates of
    :func:`vi_jacobi`."""
    S = V.shape[0]
    cur = V.copy()
    nxt = np.empty_like(cur)
    delta = 0.0
    it = 0
    while it < max_iter:
        it += 1
        delta = _jacobi_gen_block(ns, pr, rw, gamma, cur, nxt, 0, S)
        cur, nxt = nxt, cur
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True, fastmath=_FM)
def vi_sgs_range(ns, pr, rw, gamma, V, s0, s1, threshold, max_iter, first_sweep):
    """Symmetric Gauss-Seidel sweeps (:func:`vi_gauss_seidel_fast`'s backups in place,
    alternately forward and backward, the direction of sweep number ``first_sweep`` first)
    over the states [s0, s1) only, every other value held (the block's successors outside
    it are final), until the block's largest change < threshold. Returns (V, sweeps, last
    change)."""
    A = ns.shape[1]
    K = ns.shape[2]
    cur = V.copy()
    delta = 0.0
    it = 0
    n = s1 - s0
    while it < max_iter:
        backward = (first_sweep + it) % 2 == 1
        it += 1
        delta = 0.0
        for i in range(n):
            s = s1 - 1 - i if backward else s0 + i
            b = _gen_best(ns, pr, rw, gamma, cur, s, A, K)
            delta = max(delta, abs(b - cur[s]))
            cur[s] = b
        if delta < threshold:
            break
    return cur, it, delta


#: States per parallel work item (a multiple of 2; 4096 states = 32 KiB of V).
PARALLEL_BLOCK = 4096


@njit(cache=True, fastmath=_FM, inline="always")
def _jacobi_det_par_run(ns, rw, A, gamma, V, threshold, max_iter):
    S = V.shape[0]
    cur = V.copy()
    nxt = np.empty_like(cur)
    W = gamma * cur
    Wn = np.empty_like(cur)
    n_blocks = (S + PARALLEL_BLOCK - 1) // PARALLEL_BLOCK
    block_delta = np.zeros(n_blocks)
    delta = 0.0
    it = 0
    while it < max_iter:
        it += 1
        for ib in prange(n_blocks):
            s0 = ib * PARALLEL_BLOCK
            s1 = min(s0 + PARALLEL_BLOCK, S)
            block_delta[ib] = _jacobi_det_block(ns, rw, A, gamma, cur, W, nxt, Wn, s0, s1)
        delta = block_delta.max()
        cur, nxt = nxt, cur
        W, Wn = Wn, W
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True, fastmath=_FM, parallel=True)
def vi_jacobi_det_parallel(ns, rw, gamma, V, threshold, max_iter):
    """:func:`vi_jacobi_det` with each sweep split over threads (blocks of states)."""
    A = ns.shape[0] // V.shape[0]
    if A == 6:
        return _jacobi_det_par_run(ns, rw, 6, gamma, V, threshold, max_iter)
    return _jacobi_det_par_run(ns, rw, A, gamma, V, threshold, max_iter)


@njit(cache=True, fastmath=_FM, parallel=True)
def vi_jacobi_parallel(ns, pr, rw, gamma, V, threshold, max_iter):
    """:func:`vi_jacobi_fast` with each sweep split over threads (blocks of states)."""
    S = V.shape[0]
    cur = V.copy()
    nxt = np.empty_like(cur)
    n_blocks = (S + PARALLEL_BLOCK - 1) // PARALLEL_BLOCK
    block_delta = np.zeros(n_blocks)
    delta = 0.0
    it = 0
    while it < max_iter:
        it += 1
        for ib in prange(n_blocks):
            s0 = ib * PARALLEL_BLOCK
            s1 = min(s0 + PARALLEL_BLOCK, S)
            block_delta[ib] = _jacobi_gen_block(ns, pr, rw, gamma, cur, nxt, s0, s1)
        delta = block_delta.max()
        cur, nxt = nxt, cur
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True, fastmath=_FM, inline="always")
def _gs_det_run(ns, rw, A, gamma, V, threshold, max_iter, symmetric, first_sweep):
    S = V.shape[0]
    cur = V.copy()
    W = gamma * cur
    delta = 0.0
    it = 0
    while it < max_iter:
        backward = symmetric and (first_sweep + it) % 2 == 1
        it += 1
        d0 = 0.0
        d1 = 0.0
        i = 0
        while i + 1 < S:
            s = S - 1 - i if backward else i
            b = _det_best(ns, rw, W, s * A, A)
            d0 = max(d0, abs(b - cur[s]))
            cur[s] = b
            W[s] = gamma * b
            s = S - 2 - i if backward else i + 1
            b = _det_best(ns, rw, W, s * A, A)
            d1 = max(d1, abs(b - cur[s]))
            cur[s] = b
            W[s] = gamma * b
            i += 2
        if i < S:
            s = S - 1 - i if backward else i
            b = _det_best(ns, rw, W, s * A, A)
            d0 = max(d0, abs(b - cur[s]))
            cur[s] = b
            W[s] = gamma * b
        delta = max(d0, d1)
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True, fastmath=_FM)
def vi_gauss_seidel_det(ns, rw, gamma, V, threshold, max_iter, symmetric, first_sweep):
    """Gauss-Seidel value iteration of a deterministic model (flat unsigned ``ns``, flat
    ``rw``, as :func:`vi_jacobi_det`). Forward sweeps (state 0 first) when ``symmetric`` is
    False, the iterates of :func:`vi_gauss_seidel`; else sweeps alternate direction,
    sweep number ``first_sweep`` (0-based) being forward when even. Same stopping rule."""
    A = ns.shape[0] // V.shape[0]
    if A == 6:
        return _gs_det_run(ns, rw, 6, gamma, V, threshold, max_iter, symmetric, first_sweep)
    if A == 4:
        return _gs_det_run(ns, rw, 4, gamma, V, threshold, max_iter, symmetric, first_sweep)
    return _gs_det_run(ns, rw, A, gamma, V, threshold, max_iter, symmetric, first_sweep)


@njit(cache=True, fastmath=_FM)
def vi_gauss_seidel_fast(ns, pr, rw, gamma, V, threshold, max_iter, symmetric, first_sweep):
    """Gauss-Seidel value iteration of a general model (``ns`` an unsigned view); forward
    sweeps give the iterates of :func:`vi_gauss_seidel`, ``symmetric`` alternates the
    direction as in :func:`vi_gauss_seidel_det`."""
    S, A, K = ns.shape
    cur = V.copy()
    delta = 0.0
    it = 0
    while it < max_iter:
        backward = symmetric and (first_sweep + it) % 2 == 1
        it += 1
        d0 = 0.0
        d1 = 0.0
        i = 0
        while i + 1 < S:
            s = S - 1 - i if backward else i
            b = _gen_best(ns, pr, rw, gamma, cur, s, A, K)
            d0 = max(d0, abs(b - cur[s]))
            cur[s] = b
            s = S - 2 - i if backward else i + 1
            b = _gen_best(ns, pr, rw, gamma, cur, s, A, K)
            d1 = max(d1, abs(b - cur[s]))
            cur[s] = b
            i += 2
        if i < S:
            s = S - 1 - i if backward else i
            b = _gen_best(ns, pr, rw, gamma, cur, s, A, K)
            d0 = max(d0, abs(b - cur[s]))
            cur[s] = b
        delta = max(d0, d1)
        if delta < threshold:
            break
    return cur, it, delta


@njit(cache=True, fastmath=_FM)
def greedy_q_det(ns, rw, gamma, V):
    """:func:`greedy_q` of a deterministic model (flat unsigned ``ns`` and flat ``rw``):
    Q = rw + (gamma V)[ns], equal bit for bit since gamma * 1.0 * V[j] == gamma * V[j]."""
    S = V.shape[0]
    A = ns.shape[0] // S
    W = gamma * V
    Q = np.empty((S, A))
    policy = np.empty(S, dtype=np.intp)
    residual = 0.0
    for s in range(S):
        b = s * A
        best = rw[b] + W[ns[b]]
        Q[s, 0] = best
        arg = 0
        for a in range(1, A):
            q = rw[b + a] + W[ns[b + a]]
            Q[s, a] = q
            if q > best:
                best = q
                arg = a
        policy[s] = arg
        residual = max(residual, abs(best - V[s]))
    return Q, policy, residual


@njit(cache=True)
def greedy_q(ns, pr, rw, gamma, V):
    """Q(s, a) = rw + gamma sum_k pr V[ns] (k in order), the greedy policy (lowest action
    on a tie, as ``numpy.argmax``) and the Bellman residual max_s |max_a Q(s, a) - V(s)|,
    in one pass."""
    S, A, K = ns.shape
    Q = np.empty((S, A))
    policy = np.empty(S, dtype=np.intp)
    residual = 0.0
    for s in range(S):
        best = -np.inf
        arg = 0
        for a in range(A):
            acc = 0.0
            for k in range(K):
                acc += pr[s, a, k] * V[ns[s, a, k]]
            q = rw[s, a] + gamma * acc
            Q[s, a] = q
            if q > best:
                best = q
                arg = a
        policy[s] = arg
        d = abs(best - V[s])
        if d > residual:
            residual = d
    return Q, policy, residual


# --------------------------------------------------------------------------- fixed policy


@njit(cache=True)
def policy_sweeps(ns, pr, rw, gamma, pi, V, n_sweeps):
    """Apply the fixed-policy operator T_pi V = R_pi + gamma P_pi V n_sweeps times (Jacobi)."""
    S, _, K = ns.shape
    cur = V.copy()
    nxt = np.empty_like(cur)
    for _ in range(n_sweeps):
        for s in range(S):
            a = pi[s]
            acc = 0.0
            for k in range(K):
                acc += pr[s, a, k] * cur[ns[s, a, k]]
            nxt[s] = rw[s, a] + gamma * acc
        cur, nxt = nxt, cur
    return cur


# --------------------------------------------------------------------------- average reward


@njit(cache=True)
def relative_vi(ns, pr, rw, tau, h, ref, epsilon, max_iter):
    """Relative value iteration on the aperiodicity-transformed model P' = tau P + (1-tau) I.

    u = T'h,  d = u - h,  h <- u - u[ref], until span(d) = max d - min d < epsilon.
    Returns (h, iterations, min d, max d).
    """
    S, A, K = ns.shape
    cur = h.copy()
    u = np.empty_like(cur)
    dmin = -np.inf
    dmax = np.inf
    it = 0
    while it < max_iter:
        it += 1
        dmin = np.inf
        dmax = -np.inf
        for s in range(S):
            best = -np.inf
            for a in range(A):
                acc = 0.0
                for k in range(K):
                    acc += pr[s, a, k] * cur[ns[s, a, k]]
                q = rw[s, a] + tau * acc
                if q > best:
                    best = q
            best += (1.0 - tau) * cur[s]
            u[s] = best
            d = best - cur[s]
            if d < dmin:
                dmin = d
            if d > dmax:
                dmax = d
        shift = u[ref]
        for s in range(S):
            cur[s] = u[s] - shift
        if dmax - dmin < epsilon:
            break
    return cur, it, dmin, dmax


# --------------------------------------------------------------------------- prioritized sweeping


@njit(cache=True)
def _backup(ns, pr, rw, gamma, V, s):
    """max_a Q(s, a) for the current V."""
    A = ns.shape[1]
    K = ns.shape[2]
    best = -np.inf
    for a in range(A):
        acc = 0.0
        for k in range(K):
            acc += pr[s, a, k] * V[ns[s, a, k]]
        q = rw[s, a] + gamma * acc
        if q > best:
            best = q
    return best


@njit(cache=True)
def _local_backup(ns, pr, rw, gamma, V, s):
    """Backup of state s that solves its own self-loop exactly:

        V(s) <- max_a [ R(s, a) + gamma sum_{s' != s} T(s, a, s') V(s') ]
                      / (1 - gamma T(s, a, s)).

    Each bracket is the fixed point in V(s) of R(s, a) + gamma sum_s' T(s, a, s') V(s'), so
    the maximum is the fixed point of the plain backup with the other states held fixed:
    the same V* as eq. 3.6, reached in one step where a plain backup of a state with a
    self-loop of probability p only shrinks its error by gamma p.
    """
    A = ns.shape[1]
    K = ns.shape[2]
    best = -np.inf
    for a in range(A):
        acc = 0.0
        p_self = 0.0
        for k in range(K):
            j = ns[s, a, k]
            if j == s:
                p_self += pr[s, a, k]
            else:
                acc += pr[s, a, k] * V[j]
        q = (rw[s, a] + gamma * acc) / (1.0 - gamma * p_self)
        if q > best:
            best = q
    return best


@njit(cache=True)
def _sift_up(heap, pos, key, i):
    item = heap[i]
    k = key[item]
    while i > 0:
        parent = (i - 1) >> 1
        p_item = heap[parent]
        if key[p_item] >= k:
            break
        heap[i] = p_item
        pos[p_item] = i
        i = parent
    heap[i] = item
    pos[item] = i


@njit(cache=True)
def _sift_down(heap, pos, key, i):
    n = heap.shape[0]
    item = heap[i]
    k = key[item]
    while True:
        child = 2 * i + 1
        if child >= n:
            break
        right = child + 1
        if right < n and key[heap[right]] > key[heap[child]]:
            child = right
        c_item = heap[child]
        if key[c_item] <= k:
            break
        heap[i] = c_item
        pos[c_item] = i
        i = child
    heap[i] = item
    pos[item] = i


@njit(cache=True)
def _set_key(heap, pos, key, s, new_key):
    """Change state s's priority and restore the max-heap order (raise or decrease)."""
    old = key[s]
    key[s] = new_key
    if new_key > old:
        _sift_up(heap, pos, key, pos[s])
    elif new_key < old:
        _sift_down(heap, pos, key, pos[s])


@njit(cache=True)
def predecessor_lists(ns, pr):
    """CSR predecessor lists: the states p with pr[p, a, k] > 0 and ns[p, a, k] = s for some
    a, k are ``idx[ptr[s]:ptr[s + 1]]``, each once, in increasing order (a counting sort in
    two passes over the successor arrays: O(S A K), no sort)."""
    S, A, K = ns.shape
    ptr = np.zeros(S + 1, dtype=np.int64)
    last = np.full(S, -1, dtype=np.int64)
    for s in range(S):
        for a in range(A):
            for k in range(K):
                if pr[s, a, k] > 0.0:
                    d = ns[s, a, k]
                    if last[d] != s:
                        last[d] = s
                        ptr[d + 1] += 1
    for s in range(S):
        ptr[s + 1] += ptr[s]
    idx = np.empty(ptr[S], dtype=np.int64)
    fill = ptr[:S].copy()
    last[:] = -1
    for s in range(S):
        for a in range(A):
            for k in range(K):
                if pr[s, a, k] > 0.0:
                    d = ns[s, a, k]
                    if last[d] != s:
                        last[d] = s
                        idx[fill[d]] = s
                        fill[d] += 1
    return ptr, idx


@njit(cache=True)
def ps_init(ns, pr, rw, gamma, V):
    """The state of a prioritized sweep from V: (values, keys, heap, heap positions), with
    key[s] = |max_a Q(s, a) - V(s)| and every state in a binary max-heap (``heap`` holds
    states, ``pos[s]`` is the slot of state s, so a key can be raised or lowered in
    O(log S))."""
    S = ns.shape[0]
    cur = V.copy()
    key = np.empty(S, dtype=np.float64)
    for s in range(S):
        key[s] = abs(_backup(ns, pr, rw, gamma, cur, s) - cur[s])
    heap = np.argsort(-key).astype(np.int64)  # sorted descending is a valid max-heap
    pos = np.empty(S, dtype=np.int64)
    for i in range(S):
        pos[heap[i]] = i
    return cur, key, heap, pos


@njit(cache=True)
def ps_run(ns, pr, rw, gamma, cur, key, heap, pos, pred_ptr, pred_idx, threshold, max_updates):
    """Up to ``max_updates`` prioritized backups, in place on the state of :func:`ps_init`
    (so a sweep split into calls is the same as one call).

    The top state is backed up, then the keys of every predecessor of it
    (``pred_idx[pred_ptr[s]:pred_ptr[s+1]]``, which includes s itself whenever s is its own
    successor) and of s are recomputed, so the top key is always exactly ||T V - V||_inf.
    Stops when it drops below ``threshold``. The backup itself is :func:`_local_backup`
    (self-loops solved exactly). Returns (backups, final top key).
    """
    updates = 0
    while updates < max_updates and key[heap[0]] >= threshold:
        s = heap[0]
        cur[s] = _local_backup(ns, pr, rw, gamma, cur, s)
        updates += 1
        _set_key(heap, pos, key, s, abs(_backup(ns, pr, rw, gamma, cur, s) - cur[s]))
        for j in range(pred_ptr[s], pred_ptr[s + 1]):
            p = pred_idx[j]
            if p != s:
                _set_key(heap, pos, key, p, abs(_backup(ns, pr, rw, gamma, cur, p) - cur[p]))
    return updates, key[heap[0]]


@njit(cache=True)
def prioritized_sweep(ns, pr, rw, gamma, V, pred_ptr, pred_idx, threshold, max_updates):
    """Prioritized sweeping with exact priorities, in one call: :func:`ps_init`, then
    :func:`ps_run`. Returns (V, backups, final top key)."""
    cur, key, heap, pos = ps_init(ns, pr, rw, gamma, V)
    updates, top = ps_run(
        ns, pr, rw, gamma, cur, key, heap, pos, pred_ptr, pred_idx, threshold, max_updates
    )
    return cur, updates, top


# --------------------------------------------------------------------------- goal-directed planning


@njit(cache=True)
def successor_graph(ns, pr, mask, use_mask):
    """CSR successor lists over the transitions of positive probability and unmasked
    actions: the successors of s are ``idx[ptr[s]:ptr[s + 1]]`` (repeats possible)."""
    S, A, K = ns.shape
    ptr = np.zeros(S + 1, dtype=np.int64)
    for s in range(S):
        n = 0
        for a in range(A):
            if use_mask and not mask[s, a]:
                continue
            for k in range(K):
                if pr[s, a, k] > 0.0:
                    n += 1
        ptr[s + 1] = ptr[s] + n
    idx = np.empty(ptr[S], dtype=np.int64)
    for s in range(S):
        j = ptr[s]
        for a in range(A):
            if use_mask and not mask[s, a]:
                continue
            for k in range(K):
                if pr[s, a, k] > 0.0:
                    idx[j] = ns[s, a, k]
                    j += 1
    return ptr, idx


@njit(cache=True)
def reachable_from(ptr, idx, start):
    """The states reachable from ``start`` (itself included) in the CSR graph, in BFS order."""
    S = ptr.shape[0] - 1
    seen = np.zeros(S, dtype=np.bool_)
    order = np.empty(S, dtype=np.int64)
    order[0] = start
    seen[start] = True
    head = 0
    tail = 1
    while head < tail:
        s = order[head]
        head += 1
        for j in range(ptr[s], ptr[s + 1]):
            t = idx[j]
            if not seen[t]:
                seen[t] = True
                order[tail] = t
                tail += 1
    return order[:tail]


@njit(cache=True)
def _scc_solve(ns, pr, rw, gamma, V, comp, n, terminal, threshold, max_iter, has_loop):
    """Gauss-Seidel value iteration on the states comp[:n] of one strongly connected
    component, the values outside it held fixed, until the largest change < threshold.
    Returns the sweeps done (max_iter + 1 when the cap stopped it)."""
    A = ns.shape[1]
    K = ns.shape[2]
    if n == 1 and not has_loop:
        s = comp[0]
        if not terminal[s]:
            V[s] = _gen_best(ns, pr, rw, gamma, V, s, A, K)
        return 1
    it = 0
    while it < max_iter:
        it += 1
        delta = 0.0
        for i in range(n):
            s = comp[i]
            if terminal[s]:
                continue
            b = _gen_best(ns, pr, rw, gamma, V, s, A, K)
            delta = max(delta, abs(b - V[s]))
            V[s] = b
        if delta < threshold:
            return it
    return max_iter + 1


@njit(cache=True)
def topological_vi(ns, pr, rw, gamma, terminal, ptr, idx, roots, threshold, max_iter):
    """Topological value iteration (Dai & Goldsmith 2007) over the CSR successor graph:
    Tarjan's algorithm (iterative) from each root in turn; it emits the strongly connected
    components in reverse topological order (a component after every component it can
    reach), and each is solved by :func:`_scc_solve` as soon as it is emitted, its
    successors' values being final. Returns (V, touched, components, single-state
    backups, all components converged)."""
    S = ns.shape[0]
    V = np.zeros(S)
    index = np.full(S, -1, dtype=np.int64)
    low = np.zeros(S, dtype=np.int64)
    on_stack = np.zeros(S, dtype=np.bool_)
    stack = np.empty(S, dtype=np.int64)
    sp = 0
    call_s = np.empty(S, dtype=np.int64)
    call_j = np.empty(S, dtype=np.int64)
    comp = np.empty(S, dtype=np.int64)
    touched = np.zeros(S, dtype=np.bool_)
    counter = 0
    n_comp = 0
    backups = 0
    ok = True
    for r in range(roots.shape[0]):
        root = roots[r]
        if index[root] >= 0:
            continue
        depth = 0
        call_s[0] = root
        call_j[0] = ptr[root]
        index[root] = counter
        low[root] = counter
        counter += 1
        stack[sp] = root
        sp += 1
        on_stack[root] = True
        while depth >= 0:
            v = call_s[depth]
            j = call_j[depth]
            if j < ptr[v + 1]:
                call_j[depth] = j + 1
                w = idx[j]
                if index[w] < 0:
                    index[w] = counter
                    low[w] = counter
                    counter += 1
                    stack[sp] = w
                    sp += 1
                    on_stack[w] = True
                    depth += 1
                    call_s[depth] = w
                    call_j[depth] = ptr[w]
                elif on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
                continue
            # v is finished
            if low[v] == index[v]:
                n = 0
                while True:
                    sp -= 1
                    w = stack[sp]
                    on_stack[w] = False
                    comp[n] = w
                    n += 1
                    touched[w] = True
                    if w == v:
                        break
                has_loop = False
                if n == 1:
                    for jj in range(ptr[v], ptr[v + 1]):
                        if idx[jj] == v:
                            has_loop = True
                            break
                done = _scc_solve(
                    ns, pr, rw, gamma, V, comp, n, terminal, threshold, max_iter, has_loop
                )
                if done > max_iter:
                    ok = False
                    done = max_iter
                backups += done * n
                n_comp += 1
            depth -= 1
            if depth >= 0:
                u = call_s[depth]
                if low[v] < low[u]:
                    low[u] = low[v]
    return V, touched, n_comp, backups, ok
