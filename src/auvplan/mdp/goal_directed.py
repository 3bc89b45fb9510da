"""Goal-directed planners: solve only the part of a :class:`TabularMDP` that matters.

For a problem with a start state and terminal (goal) states, most states of a large model
may be unreachable from the start, or reachable only under bad policies. These planners
back up (evaluate the Q row of) only some states and return values that are exact, within
``epsilon``, on the states that the returned policy can reach from the start:

* :func:`lrtdp` -- labelled real-time dynamic programming (Bonet & Geffner 2003);
* :func:`lao_star` -- improved LAO* (ILAO*, Hansen & Zilberstein 2001);
* :func:`topological_value_iteration` -- value iteration one strongly connected
  component at a time, in reverse topological order (Dai & Goldsmith 2007); with a
  ``start`` it solves only the states reachable from it under any policy.

**Sign convention.** auvplan MDPs *maximise* reward. A heuristic h is *admissible* when it
is an upper bound on the optimal value, h(s) >= V*(s) for every state (the reward-
maximising mirror of a lower bound on cost-to-go), with h = 0 at terminal states (forced).
LRTDP and LAO* start from V = h and only ever lower it towards V*: a Bellman backup of an
upper bound is again an upper bound (T is monotone and T V* = V*).

Default heuristic (``heuristic=None``): for gamma < 1, h(s) = max(0, R_max) / (1 - gamma)
with R_max the largest reward of an unmasked action of a non-terminal state: no return
sum_t gamma^t r_t can exceed it. For gamma = 1 (a stochastic shortest path problem), h = 0
when every such reward is <= 0 (a return is then a sum of non-positive rewards). With
gamma = 1 and a positive reward no bound follows from R_max alone (a proper policy can
loop through a positive reward for arbitrarily long), so a heuristic must be given and
MDPError says so.

Masked actions (``action_mask``) are never chosen: every maximum is over
:attr:`TabularMDP.effective_reward`, where they have reward -inf.

Trials, traversals and the component solves run in numba kernels
(:mod:`auvplan.mdp._goal_kernels`, :mod:`auvplan.mdp._kernels`) over the successor arrays;
only the set-up and the final greedy policy are numpy.

The result's ``V`` is the full (S,) array: final values on the touched states, the
heuristic (LRTDP, LAO*) or 0 (topological VI) elsewhere; ``policy`` is the greedy policy on
the touched states and -1 on the others.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
from numpy.typing import ArrayLike, NDArray

from auvplan.mdp import _goal_kernels, _kernels
from auvplan.mdp._budget import (
    CONVERGED,
    MAX_ITER,
    TIME_LIMIT,
    Budget,
    check_time_limit,
    run_chunked,
)
from auvplan.mdp._rng import seed_state
from auvplan.mdp.model import MDPError, TabularMDP
from auvplan.mdp.planners import (
    _check_int,
    _check_positive,
    _check_values,
    _require_ssp_or_discounted,
)

__all__ = ["GoalDirectedResult", "lao_star", "lrtdp", "topological_value_iteration"]


@dataclass(frozen=True, eq=False)
class GoalDirectedResult:
    """What a goal-directed planner found.

    Attributes
    ----------
    V : float array (S,)
        Values; exact within epsilon on the states reachable from the start under
        ``policy`` (see each planner's guarantee); elsewhere the heuristic (LRTDP, LAO*)
        or 0 (topological VI on states it never reached).
    policy : int array (S,)
        Greedy policy on the touched states, -1 on the others.
    converged : bool
        Whether the stopping rule was met before the cap (trials, iterations, sweeps).
    states_touched : int
        Distinct states whose Q row the planner evaluated (a Bellman backup or a residual
        check).
    touched : bool array (S,)
        Which states those are.
    backups : int
        Single-state Q-row evaluations (backups and residual checks together).
    iterations : int
        Trials (LRTDP), depth-first passes (LAO*) or strongly connected components solved
        (TVI).
    seconds : float
        Wall-clock time of the call.
    algorithm : str
        Which planner produced it.
    stopped_by : str
        "converged", "max_iter" (the trial or traversal cap) or "time_limit"
        (``time_limit_s`` ran out: V is still an upper bound where the heuristic was one,
        the policy greedy on it).
    """

    V: NDArray[np.float64]
    policy: NDArray[np.intp]
    converged: bool
    states_touched: int
    touched: NDArray[np.bool_]
    backups: int
    iterations: int
    seconds: float
    algorithm: str = ""
    stopped_by: str = ""


# --------------------------------------------------------------------------- shared pieces


def _check_start(mdp: TabularMDP, start: Any) -> int:
    if isinstance(start, bool) or not isinstance(start, int | np.integer):
        raise MDPError(f"start must be a state index, got {start!r}")
    if not (0 <= start < mdp.n_states):
        raise MDPError(f"start = {start} is out of range [0, {mdp.n_states})")
    return int(start)


def _graph(mdp: TabularMDP) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    mask = mdp.action_mask
    use = mask is not None
    m = mask if mask is not None else np.ones((1, 1), dtype=bool)
    ptr, idx = _kernels.successor_graph(mdp.next_state, mdp.prob, m, use)
    return ptr, idx


def _check_problem(mdp: TabularMDP, start: int, planner: str) -> None:
    """gamma < 1, or gamma = 1 with every state reachable from ``start`` able to reach a
    terminal state (checked on the reachable part only)."""
    if not isinstance(mdp, TabularMDP):
        raise MDPError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    if mdp.gamma < 1.0:
        return
    term = mdp.terminal_mask
    if not term.any():
        raise MDPError(
            f"{planner} needs gamma < 1 or terminal states (a stochastic shortest path "
            f"problem), got gamma = {mdp.gamma} and no terminal state"
        )
    ptr, idx = _graph(mdp)
    reach = _kernels.reachable_from(ptr, idx, start)
    n = reach.size
    local = np.full(mdp.n_states, -1, dtype=np.int64)
    local[reach] = np.arange(n)
    edge_src = local[np.repeat(np.arange(mdp.n_states), np.diff(ptr))]
    keep = edge_src >= 0  # edges out of reachable states (their ends are reachable too)
    src, dst = edge_src[keep], local[idx[keep]]
    goals = np.flatnonzero(term[reach])
    # reversed edges plus a super-node n pointing at the reachable terminal states
    rows = np.concatenate([dst, np.full(goals.size, n)])
    cols = np.concatenate([src, goals])
    g = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(n + 1, n + 1))
    ok = np.zeros(n + 1, dtype=bool)
    ok[csgraph.breadth_first_order(g, n, directed=True, return_predecessors=False)] = True
    bad = np.flatnonzero(~ok[:n])
    if bad.size:
        raise MDPError(
            f"the problem is improper: with gamma = 1 every state reachable from start = "
            f"{start} must be able to reach a terminal state, and state {int(reach[bad[0]])} "
            f"cannot ({bad.size} such states)"
        )


def _heuristic(mdp: TabularMDP, heuristic: ArrayLike | None) -> NDArray[np.float64]:
    """The admissible upper bound to start from (see the module docstring)."""
    term = mdp.terminal_mask
    if heuristic is None:
        live = mdp.effective_reward[~term]
        r_max = float(live.max()) if live.size else 0.0
        if mdp.gamma < 1.0:
            h = np.full(mdp.n_states, max(0.0, r_max) / (1.0 - mdp.gamma))
        elif r_max <= 0.0:
            h = np.zeros(mdp.n_states)
        else:
            raise MDPError(
                f"with gamma = 1 and a positive reward (R_max = {r_max}) no admissible "
                "heuristic follows from the rewards alone: give heuristic, an upper bound "
                "on V* of shape (S,)"
            )
    else:
        h = _check_values(mdp, heuristic, "heuristic")  # a checked copy
    h[term] = 0.0
    return h


def _residual_threshold(mdp: TabularMDP, eps: float) -> float:
    """Bellman residual below which a state counts as solved: epsilon (1 - gamma) for
    gamma < 1 (then V - V^pi <= residual / (1 - gamma) < epsilon on a closed greedy set),
    epsilon for gamma = 1."""
    return eps * (1.0 - mdp.gamma) if mdp.gamma < 1.0 else eps


class _Rows:
    """The touched flags and Q-row evaluation count of a run, and its greedy policy."""

    def __init__(self, mdp: TabularMDP, V: NDArray[np.float64]) -> None:
        self.ns, self.pr = mdp.next_state, mdp.prob
        self.rw, self.gamma = mdp.effective_reward, mdp.gamma
        self.V = V
        self.touched = np.zeros(mdp.n_states, dtype=bool)
        self.count = 0

    def policy(self) -> NDArray[np.intp]:
        pol = np.full(self.V.shape[0], -1, dtype=np.intp)
        idx = np.flatnonzero(self.touched)
        if idx.size:
            Q = self.rw[idx] + self.gamma * np.einsum(
                "sak,sak->sa", self.pr[idx], self.V[self.ns[idx]]
            )
            pol[idx] = np.argmax(Q, axis=1)
        return pol


# --------------------------------------------------------------------------- LRTDP


def lrtdp(
    mdp: TabularMDP,
    start: int,
    heuristic: ArrayLike | None = None,
    epsilon: float = 1e-6,
    seed: int | np.random.Generator = 0,
    max_trials: int = 1_000_000,
    max_depth: int | None = None,
    *,
    time_limit_s: float | None = None,
) -> GoalDirectedResult:
    """Labelled RTDP (Bonet & Geffner 2003).

    Trials start at ``start``; each follows the greedy action, backing up every state on
    its way with the Bellman optimality backup (thesis eq. 3.6)

        V(s) <- max_a [ R(s, a) + gamma sum_s' T(s, a, s') V(s') ],

    and sampling the next state from T(s, a, .), until it reaches a state labelled solved
    (terminal states are) or ``max_depth`` steps (None: min(10 S, 10^5)). Then CheckSolved
    runs on the trial's states, last first: from s it searches the states reachable by
    greedy actions that are not yet solved; if every one has residual
    |max_a Q(s, a) - V(s)| <= r they are all labelled solved, else they are backed up (in
    reverse order) and the trial's remaining states are left for the next trial.

    Stopping rule: ``start`` is labelled solved, with r = epsilon (1 - gamma) for gamma < 1
    and r = epsilon for gamma = 1.

    Guarantee (gamma < 1, admissible heuristic): every solved state s has
    V*(s) <= V(s) < V^pi(s) + epsilon <= V*(s) + epsilon, pi the returned greedy policy
    (the solved states are closed under pi and each has residual <= epsilon (1 - gamma)),
    so V is within epsilon of V* on every state pi can reach from ``start``. For gamma = 1
    (a proper SSP, admissible h) the labelled values are within residual epsilon and
    converge to V* as epsilon -> 0 (Bonet & Geffner, theorem 6); the residual is not a
    bound on |V - V*| in general. ``converged`` is False when ``max_trials`` ran out first.

    Parameters
    ----------
    mdp : gamma < 1, or gamma = 1 with terminal states every state reachable from
        ``start`` can reach (else MDPError names one that cannot).
    start : the start state.
    heuristic : admissible upper bound on V* (S,), or None (see the module docstring).
    epsilon : > 0, as in the stopping rule.
    seed : int or numpy Generator for the successor sampling; same seed, same result.
    max_trials : cap on trials, >= 1.
    max_depth : cap on a trial's length, >= 1 (None: min(10 S, 10^5); the trial buffer
        holds max_depth states). A cut trial only delays labelling, it changes no guarantee.
    time_limit_s : wall-clock limit (None: none); the trials run in chunks between which
        the clock is read (docs/mdp.md, time limits), bit-identical to an unlimited run
        while within it.
    """
    t0 = time.perf_counter()
    s0 = _check_start(mdp, start)
    _check_problem(mdp, s0, "lrtdp")
    eps = _check_positive(epsilon, "epsilon")
    n_trials_max = _check_int(max_trials, "max_trials", 1)
    depth = (
        min(10 * mdp.n_states, 100_000)
        if max_depth is None
        else _check_int(max_depth, "max_depth", 1)
    )
    if isinstance(seed, np.random.Generator):
        rng = seed
    elif isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise MDPError(f"seed must be a non-negative int or a numpy Generator, got {seed!r}")
    else:
        rng = np.random.default_rng(int(seed))
    budget = Budget(check_time_limit(time_limit_s))
    thr = _residual_threshold(mdp, eps)
    V = _heuristic(mdp, heuristic)
    rows = _Rows(mdp, V)
    solved = mdp.terminal_mask.copy()
    rw = np.ascontiguousarray(mdp.effective_reward)
    rng_state = seed_state(rng)

    def work(n: int) -> tuple[int, bool]:
        trials, evals = _goal_kernels.lrtdp(
            mdp.next_state,
            mdp.prob,
            rw,
            mdp.gamma,
            V,
            solved,
            rows.touched,
            s0,
            thr,
            n,
            depth,
            rng_state,
        )
        rows.count += int(evals)
        return int(trials), bool(solved[s0])

    trials, done, out_of_time = run_chunked(work, n_trials_max, budget, first=16)
    return GoalDirectedResult(
        V=V,
        policy=rows.policy(),
        converged=done,
        states_touched=int(rows.touched.sum()),
        touched=rows.touched,
        backups=rows.count,
        iterations=int(trials),
        seconds=time.perf_counter() - t0,
        algorithm="lrtdp",
        stopped_by=CONVERGED if done else (TIME_LIMIT if out_of_time else MAX_ITER),
    )


# --------------------------------------------------------------------------- LAO*


def lao_star(
    mdp: TabularMDP,
    start: int,
    heuristic: ArrayLike | None = None,
    epsilon: float = 1e-6,
    max_iter: int = 1_000_000,
    *,
    time_limit_s: float | None = None,
) -> GoalDirectedResult:
    """Improved LAO* (ILAO*, Hansen & Zilberstein 2001).

    The explicit graph starts as {start}, with V = h (the heuristic). Each iteration is a
    depth-first traversal of the best partial solution graph (the states reachable from
    ``start`` by greedy actions through expanded states): an unexpanded state met is
    expanded (added to the explicit graph; its successors stay tips until a later
    traversal reaches them), and every state is backed up in postorder with the Bellman
    optimality backup (thesis eq. 3.6),

        V(s) <- max_a [ R(s, a) + gamma sum_s' T(s, a, s') V(s') ].

    Stopping rule: a traversal that expands nothing, after which every state of the best
    solution graph has Bellman residual |max_a Q(s, a) - V(s)| < r and every greedy
    successor is in the graph or terminal (the graph is closed): r = epsilon (1 - gamma) for
    gamma < 1, r = epsilon for gamma = 1.

    Guarantee (gamma < 1, admissible heuristic): on the solution graph, which is closed
    under the returned greedy policy pi and holds every state pi can reach from ``start``,
    V*(s) <= V(s) < V^pi(s) + epsilon <= V*(s) + epsilon. For gamma = 1 (a proper SSP)
    the residual is below epsilon, which is not a bound on |V - V*| in general; V -> V* as
    epsilon -> 0. ``converged`` is False when ``max_iter`` traversals ran out first.

    Parameters as :func:`lrtdp` (``max_iter``: cap on traversals, >= 1; ``time_limit_s``:
    the traversals run in chunks, the expanded graph kept between them).
    """
    t0 = time.perf_counter()
    s0 = _check_start(mdp, start)
    _check_problem(mdp, s0, "lao_star")
    eps = _check_positive(epsilon, "epsilon")
    n_max = _check_int(max_iter, "max_iter", 1)
    budget = Budget(check_time_limit(time_limit_s))
    thr = _residual_threshold(mdp, eps)
    V = _heuristic(mdp, heuristic)
    rows = _Rows(mdp, V)
    rw = np.ascontiguousarray(mdp.effective_reward)
    expanded = np.zeros(mdp.n_states, dtype=np.bool_)
    stamp = np.zeros(mdp.n_states, dtype=np.int64)
    passes = [0]

    def work(n: int) -> tuple[int, bool]:
        it, evals, ok = _goal_kernels.ilao(
            mdp.next_state,
            mdp.prob,
            rw,
            mdp.gamma,
            V,
            mdp.terminal_mask,
            rows.touched,
            s0,
            thr,
            n,
            expanded,
            stamp,
            passes[0],
        )
        passes[0] += int(it)
        rows.count += int(evals)
        return int(it), bool(ok)

    it, converged, out_of_time = run_chunked(work, n_max, budget, first=4)
    return GoalDirectedResult(
        V=V,
        policy=rows.policy(),
        converged=bool(converged),
        states_touched=int(rows.touched.sum()),
        touched=rows.touched,
        backups=rows.count,
        iterations=int(it),
        seconds=time.perf_counter() - t0,
        algorithm="lao_star",
        stopped_by=CONVERGED if converged else (TIME_LIMIT if out_of_time else MAX_ITER),
    )


# --------------------------------------------------------------------------- topological VI


def topological_value_iteration(
    mdp: TabularMDP,
    epsilon: float = 1e-6,
    max_iter: int = 100_000,
    start: int | None = None,
) -> GoalDirectedResult:
    """Topological value iteration (Dai & Goldsmith 2007).

    Tarjan's algorithm finds the strongly connected components (SCCs) of the successor
    graph (edges s -> s' with T(s, a, s') > 0 for an unmasked a) and emits them in reverse
    topological order, so each component comes after every component it can reach. Each
    is solved as soon as it is emitted, by Gauss-Seidel value iteration (thesis eq. 3.6)

        V(s) <- max_a [ R(s, a) + gamma sum_s' T(s, a, s') V(s') ],   s in the SCC,

    over its own states only, the values of the components below it being final; a single
    state without a self-loop needs one backup. V starts at 0. With ``start`` only the
    states reachable from it (under any policy) are solved; None solves every state.

    Stopping rule, per component: the largest change of a sweep < tau, with
    tau = epsilon (1 - gamma)^2 / gamma for gamma < 1 and tau = epsilon for gamma = 1.

    Guarantee (gamma < 1): within a component the sweeps are a gamma-contraction, so its
    values are within epsilon (1 - gamma) of the fixed point given the values below it, and
    an error delta below adds at most gamma delta; along any chain of components the errors
    sum to less than epsilon (1 - gamma) / (1 - gamma), so ||V - V*|| < epsilon on every
    solved state. For gamma = 1 (a proper SSP) each component stops at residual epsilon,
    not a bound on ||V - V*|| in general. ``converged`` is False when a component reached
    ``max_iter`` sweeps.
    """
    t0 = time.perf_counter()
    if start is None:
        _require_ssp_or_discounted(mdp, "topological_value_iteration")
        roots = np.arange(mdp.n_states, dtype=np.int64)
    else:
        s0 = _check_start(mdp, start)
        _check_problem(mdp, s0, "topological_value_iteration")
        roots = np.array([s0], dtype=np.int64)
    eps = _check_positive(epsilon, "epsilon")
    n_max = _check_int(max_iter, "max_iter", 1)
    g = mdp.gamma
    tau = eps * (1.0 - g) ** 2 / g if g < 1.0 else eps
    ptr, idx = _graph(mdp)
    rw = np.ascontiguousarray(mdp.effective_reward)
    V, touched, n_comp, backups, ok = _kernels.topological_vi(
        mdp.next_state, mdp.prob, rw, g, mdp.terminal_mask, ptr, idx, roots, tau, n_max
    )
    rows = _Rows(mdp, V)
    rows.touched = touched
    return GoalDirectedResult(
        V=V,
        policy=rows.policy(),
        converged=bool(ok),
        states_touched=int(touched.sum()),
        touched=touched,
        backups=int(backups),
        iterations=int(n_comp),
        seconds=time.perf_counter() - t0,
        algorithm="topological_value_iteration",
    )
