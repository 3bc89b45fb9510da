"""numba kernels of the goal-directed planners (see :mod:`auvplan.mdp.goal_directed`).

They work on the successor arrays (``ns`` (S, A, K), ``pr`` (S, A, K)) and the effective
reward ``rw`` (S, A) (-inf at masked actions), update ``V`` and the flag arrays in place,
and trust their caller to have validated everything. Ties between actions go to the lowest
index, as ``numpy.argmax``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit

from auvplan.mdp._rng import load, next_float, store


@njit(cache=True, inline="always")
def _best(ns: Any, pr: Any, rw: Any, gamma: float, V: Any, s: int) -> Any:
    """(max_a Q(s, a), the lowest argmax) for the current V."""
    A = ns.shape[1]
    K = ns.shape[2]
    best = -np.inf
    arg = 0
    for a in range(A):
        acc = 0.0
        for k in range(K):
            acc += pr[s, a, k] * V[ns[s, a, k]]
        q = rw[s, a] + gamma * acc
        if q > best:
            best = q
            arg = a
    return best, arg


@njit(cache=True)
def lrtdp(
    ns: Any,
    pr: Any,
    rw: Any,
    gamma: float,
    V: Any,
    solved: Any,
    touched: Any,
    start: int,
    thr: float,
    max_trials: int,
    max_depth: int,
    rng: Any,
) -> Any:
    """Labelled RTDP trials with CheckSolved (Bonet & Geffner 2003) until ``start`` is
    solved or ``max_trials`` trials. Returns (trials, Q-row evaluations)."""
    S = ns.shape[0]
    K = ns.shape[2]
    visited = np.empty(max_depth, dtype=np.int64)
    open_ = np.empty(S, dtype=np.int64)
    closed = np.empty(S, dtype=np.int64)
    stamp = np.zeros(S, dtype=np.int64)
    stamp_id = 0
    st = load(rng)
    trials = 0
    evals = 0
    while not solved[start] and trials < max_trials:
        trials += 1
        n = 0
        s = start
        while not solved[s] and n < max_depth:
            visited[n] = s
            n += 1
            q, a = _best(ns, pr, rw, gamma, V, s)
            touched[s] = True
            evals += 1
            V[s] = q
            u, st = next_float(st)
            total = 0.0
            for k in range(K):
                total += pr[s, a, k]
            u *= total
            c = 0.0
            nxt = ns[s, a, 0]
            for k in range(K):
                p = pr[s, a, k]
                if p > 0.0:
                    c += p
                    nxt = ns[s, a, k]
                    if u < c:
                        break
            s = nxt
        while n > 0:
            n -= 1
            s = visited[n]
            if solved[s]:
                continue
            # CheckSolved(s)
            stamp_id += 1
            stamp[s] = stamp_id
            open_[0] = s
            n_open = 1
            n_closed = 0
            ok = True
            while n_open > 0:
                n_open -= 1
                v = open_[n_open]
                closed[n_closed] = v
                n_closed += 1
                q, a = _best(ns, pr, rw, gamma, V, v)
                touched[v] = True
                evals += 1
                if abs(q - V[v]) > thr:
                    ok = False
                    continue
                for k in range(K):
                    if pr[v, a, k] > 0.0:
                        t = ns[v, a, k]
                        if not solved[t] and stamp[t] != stamp_id:
                            stamp[t] = stamp_id
                            open_[n_open] = t
                            n_open += 1
            if ok:
                for i in range(n_closed):
                    solved[closed[i]] = True
            else:
                for i in range(n_closed - 1, -1, -1):
                    v = closed[i]
                    q, a = _best(ns, pr, rw, gamma, V, v)
                    evals += 1
                    V[v] = q
                break
    store(rng, st)
    return trials, evals


@njit(cache=True)
def ilao(
    ns: Any,
    pr: Any,
    rw: Any,
    gamma: float,
    V: Any,
    terminal: Any,
    touched: Any,
    start: int,
    thr: float,
    max_iter: int,
    expanded: Any,
    stamp: Any,
    it0: int,
) -> Any:
    """ILAO* (Hansen & Zilberstein 2001): depth-first passes over the best partial solution
    graph, expanding its tips and backing up in postorder, until a pass expands nothing and
    the solution graph is closed with every residual < ``thr``, or ``max_iter`` passes.
    ``expanded`` and ``stamp`` (S,) carry the explicit graph and the pass stamps between
    calls, ``it0`` the passes made before (so a chunked run equals one call). Returns
    (passes, Q-row evaluations, converged)."""
    S = ns.shape[0]
    K = ns.shape[2]
    st_s = np.empty(S, dtype=np.int64)
    st_a = np.empty(S, dtype=np.int64)
    st_k = np.empty(S, dtype=np.int64)
    graph = np.empty(S, dtype=np.int64)
    it = it0
    evals = 0
    converged = bool(terminal[start])
    while not converged and it < it0 + max_iter:
        it += 1
        expansions = 0
        n_graph = 0
        depth = 0
        stamp[start] = it
        # enter(start)
        st_s[0] = start
        st_k[0] = 0
        if not expanded[start]:
            expanded[start] = True
            expansions += 1
            st_a[0] = -1
        else:
            q, a = _best(ns, pr, rw, gamma, V, start)
            evals += 1
            st_a[0] = a
        depth = 1
        while depth > 0:
            s = st_s[depth - 1]
            a = st_a[depth - 1]
            k = st_k[depth - 1]
            if a >= 0 and k < K:
                st_k[depth - 1] = k + 1
                if pr[s, a, k] > 0.0:
                    t = ns[s, a, k]
                    if stamp[t] != it and not terminal[t]:
                        stamp[t] = it
                        st_s[depth] = t
                        st_k[depth] = 0
                        if not expanded[t]:
                            expanded[t] = True
                            expansions += 1
                            st_a[depth] = -1
                        else:
                            q, b = _best(ns, pr, rw, gamma, V, t)
                            evals += 1
                            st_a[depth] = b
                        depth += 1
                continue
            depth -= 1
            graph[n_graph] = s
            n_graph += 1
            q, b = _best(ns, pr, rw, gamma, V, s)
            evals += 1
            touched[s] = True
            V[s] = q
        if expansions > 0:
            continue
        ok = True
        for i in range(n_graph):
            s = graph[i]
            q, a = _best(ns, pr, rw, gamma, V, s)
            evals += 1
            if abs(q - V[s]) >= thr:
                ok = False
                break
            for k in range(K):
                if pr[s, a, k] > 0.0:
                    t = ns[s, a, k]
                    if stamp[t] != it and not terminal[t]:
                        ok = False  # a greedy successor outside this pass's graph
            if not ok:
                break
        converged = ok
    return it - it0, evals, converged
