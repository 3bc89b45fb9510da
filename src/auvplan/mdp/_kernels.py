"""Numba kernels behind :mod:`auvplan.mdp.planners`.

Every kernel works on the successor arrays of a :class:`~auvplan.mdp.model.TabularMDP`
(``ns`` (S, A, K) state indices, ``pr`` (S, A, K) probabilities, ``rw`` (S, A) rewards) and
loops over s, a, k in compiled code: no Python loop over states and no S x S matrix.
Padded successors carry probability 0 and contribute ``0 * V[ns]`` (V is always finite).

The kernels are private: they trust their caller (``planners``) to have validated shapes,
dtypes and parameters, and they are compiled with ``cache=True`` so that only the first run
on a machine pays the compile time.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
def prioritized_sweep(ns, pr, rw, gamma, V, pred_ptr, pred_idx, threshold, max_updates):
    """Prioritized sweeping with exact priorities: key[s] = |max_a Q(s, a) - V(s)|.

    Every state stays in a binary max-heap (``heap`` holds states, ``pos[s]`` is the slot of
    state s, so a key can be raised or lowered in O(log S)). The top state is backed up,
    then the keys of every predecessor of it (``pred_idx[pred_ptr[s]:pred_ptr[s+1]]``, which
    includes s itself whenever s is its own successor) and of s are recomputed, so the top
    key is always exactly ||T V - V||_inf. Stops when it drops below ``threshold``. The
    backup itself is :func:`_local_backup` (self-loops solved exactly).

    Returns (V, backups, final top key).
    """
    S = ns.shape[0]
    cur = V.copy()
    key = np.empty(S, dtype=np.float64)
    for s in range(S):
        key[s] = abs(_backup(ns, pr, rw, gamma, cur, s) - cur[s])
    heap = np.argsort(-key).astype(np.int64)  # sorted descending is a valid max-heap
    pos = np.empty(S, dtype=np.int64)
    for i in range(S):
        pos[heap[i]] = i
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
    return cur, updates, key[heap[0]]
