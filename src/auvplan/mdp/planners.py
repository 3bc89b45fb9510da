"""Planners: solve a known :class:`~auvplan.mdp.model.TabularMDP` (thesis section 3.1.3).

Notation: T is the Bellman optimality operator of eq. 3.6,

    (T V)(s) = max_a [ R(s, a) + gamma * sum_s' T(s, a, s') V(s') ],

T_pi the fixed-policy operator (T_pi V)(s) = R(s, pi(s)) + gamma (P_pi V)(s), and
||.|| the sup-norm. For gamma < 1 both are gamma-contractions with fixed points V* and V^pi.

Value iteration and policy iteration accept gamma = 1 when the MDP has terminal states: a
*stochastic shortest path* problem (SSP; Bertsekas & Tsitsiklis 1991). It must be proper
in the weak sense that every state can reach a terminal state under some policy (checked
by a reverse breadth-first search from the terminal states over the transitions of
positive probability and unmasked actions); otherwise MDPError names a state that cannot.
Prioritized sweeping refuses gamma = 1; :func:`finite_horizon` accepts it (the horizon
bounds the sum) and :func:`relative_value_iteration` ignores gamma (average-reward
criterion, eq. 3.4).

Action masks (``TabularMDP(..., action_mask=...)``): every planner maximises over
:attr:`TabularMDP.effective_reward`, where a masked (s, a) has reward -inf, so a masked
action never wins a max or an argmax and its Q is -inf. Without a mask that array *is*
``reward`` and the kernels are exactly the unmasked ones.

Every planner returns a :class:`PlanningResult`. The iterative ones run their loops in
numba kernels (:mod:`auvplan.mdp._kernels`) over the successor arrays, never forming an
S x S matrix; :func:`policy_evaluation` solves a sparse linear system.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla
from numpy.typing import ArrayLike, NDArray

from auvplan.mdp import _kernels
from auvplan.mdp._budget import (
    CONVERGED,
    GUESS_S_PER_TERM,
    MAX_ITER,
    TIME_LIMIT,
    Budget,
    check_time_limit,
    run_chunked,
)
from auvplan.mdp.model import MDPError, TabularMDP

__all__ = [
    "PlanningResult",
    "finite_horizon",
    "lower_bound_values",
    "policy_evaluation",
    "policy_iteration",
    "prioritized_sweeping",
    "proper_policy",
    "relative_value_iteration",
    "value_iteration",
    "warm_up",
]

#: Policy improvement switches action only when the gain exceeds this relative margin.
IMPROVEMENT_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)
class PlanningResult:
    """What a planner found.

    Attributes
    ----------
    V : float array
        Values: (S,) for the stationary planners; (horizon + 1, S) for
        :func:`finite_horizon`; the bias (relative values) for
        :func:`relative_value_iteration`.
    policy : int array
        Greedy deterministic policy, (S,); (horizon, S) for :func:`finite_horizon`.
    iterations : int
        Sweeps (value iteration, relative VI), improvement steps (policy iteration),
        time steps (finite horizon) or single-state backups (prioritized sweeping).
    converged : bool
        Whether the stopping rule was met before the iteration cap.
    seconds : float
        Wall-clock time of the call (``time.perf_counter``).
    Q : float array (S, A) or None
        Action values of the returned V (for relative VI: R + P bias, the average-reward
        optimality equation's right-hand side without the gain).
    gain : float or None
        Average reward per step (relative value iteration only).
    bias : float array (S,) or None
        Bias h with h[reference_state] = 0 (relative value iteration only).
    bellman_residual : float or None
        ||T V - V|| of the returned V (for relative VI: the span of T'h - h at the stop).
    algorithm : str
        Which planner and variant produced it.
    stopped_by : str
        Why it stopped: ``"converged"`` (the stopping rule was met; also a finished
        finite horizon), ``"max_iter"`` (the iteration cap) or ``"time_limit"`` (the
        ``time_limit_s`` passed: the values and policy are those reached so far).
    """

    V: NDArray[np.float64]
    policy: NDArray[np.intp]
    iterations: int
    converged: bool
    seconds: float
    Q: NDArray[np.float64] | None = None
    gain: float | None = None
    bias: NDArray[np.float64] | None = None
    bellman_residual: float | None = None
    algorithm: str = ""
    stopped_by: str = CONVERGED


# --------------------------------------------------------------------------- validation


def _require_discounted(mdp: TabularMDP, planner: str) -> float:
    """gamma, for a planner that needs gamma < 1."""
    if not isinstance(mdp, TabularMDP):
        raise MDPError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    if mdp.gamma >= 1.0:
        raise MDPError(
            f"{planner} needs a discounted MDP (gamma < 1), got gamma = {mdp.gamma}; use "
            "finite_horizon or relative_value_iteration for undiscounted problems"
        )
    return mdp.gamma


def _check_positive(value: Any, name: str) -> float:
    if isinstance(value, bool):
        raise MDPError(f"{name} must be a positive number, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise MDPError(f"{name} must be a positive number, got {value!r}") from exc
    if not (v > 0.0 and np.isfinite(v)):
        raise MDPError(f"{name} must be a positive finite number, got {value!r}")
    return v


def _check_int(value: Any, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise MDPError(f"{name} must be an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise MDPError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def _check_values(mdp: TabularMDP, V0: ArrayLike | None, name: str = "V0") -> NDArray[np.float64]:
    if V0 is None:
        return np.zeros(mdp.n_states)
    try:
        v = np.array(V0, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MDPError(f"{name} must be a float array of shape ({mdp.n_states},)") from exc
    if v.shape != (mdp.n_states,):
        raise MDPError(f"{name} must have shape ({mdp.n_states},), got {v.shape}")
    if not np.isfinite(v).all():
        s = int(np.argmax(~np.isfinite(v)))
        raise MDPError(f"{name}[{s}] = {v[s]} is not finite")
    return v


def _greedy(Q: NDArray[np.float64]) -> NDArray[np.intp]:
    return np.argmax(Q, axis=1).astype(np.intp)


def _residual(Q: NDArray[np.float64], V: NDArray[np.float64]) -> float:
    return float(np.max(np.abs(Q.max(axis=1) - V)))


def _require_ssp_or_discounted(mdp: TabularMDP, planner: str) -> float:
    """gamma, for a planner that takes gamma < 1, or gamma = 1 on a stochastic shortest path
    problem (terminal states that every state can reach: see :func:`proper_policy`)."""
    if not isinstance(mdp, TabularMDP):
        raise MDPError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    if mdp.gamma >= 1.0:
        if not mdp.terminal_mask.any():
            raise MDPError(
                f"{planner} needs gamma < 1 or terminal states (a stochastic shortest path "
                f"problem), got gamma = {mdp.gamma} and no terminal state; use "
                "finite_horizon or relative_value_iteration for undiscounted problems "
                "without terminal states"
            )
        proper_policy(mdp)  # raises MDPError when some state cannot terminate
    return mdp.gamma


def proper_policy(mdp: TabularMDP) -> NDArray[np.intp]:
    """A policy that reaches a terminal state with probability 1 from every state, or
    MDPError naming a state from which no policy can reach one.

    A reverse breadth-first search from the terminal states over the transitions
    (s, a) -> s' with T(s, a, s') > 0 and a unmasked gives each state s its BFS layer d(s)
    (the fewest steps in which some policy can reach a terminal state with positive
    probability) and a successor one layer closer; the policy takes an action that reaches
    that successor. Under it every state moves to a lower layer with positive probability
    at every step, so it terminates with probability 1. O(S A K) time and memory.
    """
    S, A, K = mdp.next_state.shape
    term = mdp.terminal_mask
    if not term.any():
        raise MDPError("proper_policy needs terminal states, the MDP has none")
    live = mdp.prob > 0.0
    if mdp.action_mask is not None:
        live &= mdp.action_mask[:, :, None]
    src = np.broadcast_to(np.arange(S)[:, None, None], (S, A, K))[live]
    dst = mdp.next_state[live].astype(np.int64)
    n_term = int(term.sum())
    # reversed edges s' -> s, plus a super-node S pointing at every terminal state
    rows = np.concatenate([dst, np.full(n_term, S, dtype=np.int64)])
    cols = np.concatenate([src.astype(np.int64), np.flatnonzero(term)])
    graph = sp.csr_matrix((np.ones(rows.size), (rows, cols)), shape=(S + 1, S + 1))
    order, pred = csgraph.breadth_first_order(graph, S, directed=True, return_predecessors=True)
    ok = np.zeros(S + 1, dtype=bool)
    ok[order] = True
    bad = np.flatnonzero(~ok[:S])
    if bad.size:
        s_bad = int(bad[0])
        raise MDPError(
            f"the problem is improper: with gamma = {mdp.gamma} every state must be able to "
            f"reach a terminal state under some policy, and state {s_bad} cannot "
            f"({bad.size} such states)"
        )
    target = pred[:S]
    hit = ((mdp.next_state == target[:, None, None]) & live).any(axis=2)
    if mdp.action_mask is not None:
        hit &= mdp.action_mask
    pi = np.argmax(hit, axis=1).astype(np.intp)
    pi[term] = 0
    return pi


# --------------------------------------------------------------------------- value iteration


VIVariant = Literal["jacobi", "gauss-seidel", "symmetric-gauss-seidel"]
_VI_VARIANTS = ("jacobi", "gauss-seidel", "symmetric-gauss-seidel")


def lower_bound_values(mdp: TabularMDP) -> NDArray[np.float64]:
    """A lower bound L <= V* with T L >= L: min(0, min R) / (1 - gamma) for non-terminal
    states, 0 for terminal ones (every return is at least the smallest reward, or 0, at
    every step). Value iteration started there rises monotonically to V*."""
    gamma = _require_discounted(mdp, "lower_bound_values")
    low = min(0.0, float(mdp.reward.min())) / (1.0 - gamma)
    return np.where(mdp.terminal_mask, 0.0, low)


def _unsigned(a: NDArray[np.integer[Any]]) -> NDArray[np.unsignedinteger[Any]]:
    """A zero-copy unsigned view of non-negative state indices (lets the kernels index
    without the negative-index wraparound code)."""
    a = np.ascontiguousarray(a)
    return a.view(np.dtype(f"u{a.dtype.itemsize}"))


def _is_deterministic(mdp: TabularMDP) -> bool:
    """K = 1 and every probability exactly 1 (then gamma * p * V == gamma * V bit for bit)."""
    return mdp.n_successors == 1 and bool(np.all(mdp.prob == 1.0))


def _greedy_q(
    mdp: TabularMDP, V: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.intp], float]:
    """Q = mdp.q_values(V), its greedy policy (lowest action on a tie) and the Bellman
    residual ||max_a Q - V||, in one compiled pass."""
    ns = _unsigned(mdp.next_state)
    rw = np.ascontiguousarray(mdp.effective_reward)
    if _is_deterministic(mdp):
        Q, policy, residual = _kernels.greedy_q_det(ns.reshape(-1), rw.reshape(-1), mdp.gamma, V)
    else:
        Q, policy, residual = _kernels.greedy_q(
            ns, np.ascontiguousarray(mdp.prob), rw, mdp.gamma, V
        )
    return Q, policy, float(residual)


#: The Q / policy pass after the sweeps costs about this many sweeps (it writes Q).
FINAL_PASS_SWEEPS = 2.0

VIKernel = Callable[[NDArray[np.float64], float, int, int], tuple[Any, Any, Any]]
"""``run(V, threshold, n, first_sweep)`` -> (V after at most n sweeps, sweeps, last change)."""


def _vi_kernel(mdp: TabularMDP, variant: str, parallel: bool) -> VIKernel:
    """The kernel for the model and variant: deterministic (K = 1, p = 1) or general;
    Jacobi (sequential or parallel), forward or symmetric Gauss-Seidel. ``first_sweep`` is
    the number of sweeps already done (the symmetric variant's direction follows it)."""
    gamma = mdp.gamma
    ns = _unsigned(mdp.next_state)
    rw = np.ascontiguousarray(mdp.effective_reward)
    pr = np.ascontiguousarray(mdp.prob)
    fns, frw = ns.reshape(-1), rw.reshape(-1)
    det = _is_deterministic(mdp)
    sym = variant == "symmetric-gauss-seidel"
    k = _kernels
    if variant == "jacobi" and det:
        jd = k.vi_jacobi_det_parallel if parallel else k.vi_jacobi_det
        return lambda V, th, n, first: jd(fns, frw, gamma, V, th, n)
    if variant == "jacobi":
        jg = k.vi_jacobi_parallel if parallel else k.vi_jacobi_fast
        return lambda V, th, n, first: jg(ns, pr, rw, gamma, V, th, n)
    if det:
        return lambda V, th, n, first: k.vi_gauss_seidel_det(fns, frw, gamma, V, th, n, sym, first)
    return lambda V, th, n, first: k.vi_gauss_seidel_fast(ns, pr, rw, gamma, V, th, n, sym, first)


def _sweep_guess(mdp: TabularMDP) -> float:
    """A pessimistic guess of the seconds one sweep takes (see auvplan.mdp._budget)."""
    return mdp.n_states * mdp.n_actions * mdp.n_successors * GUESS_S_PER_TERM


def _iterate_values(
    run: VIKernel,
    v0: NDArray[np.float64],
    threshold: float,
    n_max: int,
    budget: Budget,
    first: int = 1,
) -> tuple[NDArray[np.float64], int, float, str]:
    """Sweep until the change is below ``threshold``, ``n_max`` sweeps, or the budget ran
    out at a chunk boundary (each chunk starts from the last one's V: the same iterates as
    one call). Returns (V, sweeps, last change, why it stopped)."""
    V, it, delta = v0, 0, np.inf

    def work(n: int) -> tuple[int, bool]:
        nonlocal V, it, delta
        V, done, delta = run(V, threshold, n, it)
        it += int(done)
        return int(done), bool(delta < threshold)

    _, finished, timed = run_chunked(work, n_max, budget, first, tail=FINAL_PASS_SWEEPS)
    return V, it, float(delta), _why(finished, timed)


def _why(finished: bool, timed: bool) -> str:
    return CONVERGED if finished else (TIME_LIMIT if timed else MAX_ITER)


def value_iteration(
    mdp: TabularMDP,
    epsilon: float = 1e-6,
    max_iter: int = 100_000,
    variant: VIVariant = "jacobi",
    V0: ArrayLike | Literal["lower-bound"] | None = None,
    parallel: bool = False,
    *,
    time_limit_s: float | None = None,
    blocks: ArrayLike | None = None,
) -> PlanningResult:
    """Value iteration: repeated Bellman optimality backups (thesis eq. 3.6),

        V_{n+1}(s) = max_a [ R(s, a) + gamma * sum_s' T(s, a, s') V_n(s') ],

    then the greedy policy of eq. 3.7, pi(s) = argmax_a [ R(s, a) + gamma sum_s' T V(s') ].

    Stopping rule: stop at the first n with ||V_{n+1} - V_n|| < epsilon (1 - gamma) / gamma.
    Bound: as V_{n+1} = T V_n and T is a gamma-contraction,
    ||V_{n+1} - V*|| <= gamma / (1 - gamma) ||V_{n+1} - V_n|| < epsilon, and the Bellman
    residual ||T V_{n+1} - V_{n+1}|| <= gamma ||V_{n+1} - V_n|| < epsilon (1 - gamma); the
    greedy policy's value is then within 2 epsilon of V*.

    Stochastic shortest paths (gamma = 1 with terminal states; see the module docstring):
    the stopping rule is the residual ||V_{n+1} - V_n|| < epsilon. T is then no
    contraction in the sup-norm, so this is *not* a bound on ||V - V*|| in general (a
    slowly draining loop can leave V far from V* with small changes). What is guaranteed:
    ||T V_n - V_n|| < epsilon for the returned V = V_{n+1} (up to one sweep); when every
    policy that never terminates has return -inf (e.g. all rewards < 0 outside terminal
    states), T is a contraction in a weighted sup-norm and the iterates converge to V*
    from any start (Bertsekas & Tsitsiklis 1991), so V -> V* as epsilon -> 0. When
    ``max_iter`` is reached with gamma = 1, some positive reward, the change per sweep no
    longer shrinking and the values still rising, the values diverge (a policy collects
    positive reward forever without terminating) and MDPError says so.

    ``variant="jacobi"`` backs up every state from V_n; ``"gauss-seidel"`` updates V in
    place, so later states in a sweep already read the new values; ``"symmetric-gauss-seidel"``
    does the same with sweeps alternately forward (state 0 first) and backward, so values
    travel along paths of increasing and of decreasing state index within two sweeps. Each
    Gauss-Seidel sweep (either direction) is a gamma-contraction with fixed point V*, and
    the same stopping rule gives the same two bounds.

    ``parallel=True`` splits each Jacobi sweep over numba's threads (the result is the same
    as the sequential one, bit for bit); it is for ``variant="jacobi"`` only.

    Deterministic models (K = 1, probabilities exactly 1) run a specialised kernel; every
    kernel computes the same iterates as the plain loops of :mod:`auvplan.mdp._kernels`.

    Parameters
    ----------
    mdp : a discounted model (gamma < 1), or gamma = 1 with terminal states every state
        can reach (MDPError names a state that cannot). Masked actions are never chosen.
    epsilon : target accuracy of the returned V in the sup-norm, > 0.
    max_iter : cap on sweeps, >= 1; ``converged`` is False when it is reached first.
    variant : "jacobi", "gauss-seidel" or "symmetric-gauss-seidel".
    V0 : initial values (S,) (a warm start, e.g. the previous plan's V), zeros if None, or
        ``"lower-bound"`` for :func:`lower_bound_values` (values then rise monotonically;
        with Gauss-Seidel sweeps this is usually the fastest cold start, see
        docs/performance.md).
    parallel : run Jacobi sweeps on all of numba's threads.
    blocks : None, or the first state of each block of an ordered partition of the states
        into index ranges [b_i, b_{i+1}) (b_0 = 0, increasing) such that no state moves
        to an earlier block: T(s, a, s') > 0 only for s' >= b_i when s >= b_i (a model
        of phases done in order; MDPError names a state that breaks it). For
        ``variant="jacobi"`` (not parallel) only. The blocks are then solved first, one at
        a time from the last, each by symmetric Gauss-Seidel sweeps over its own states
        (the later blocks' values held: they are final) until its change is below the
        threshold (topological value iteration's order, Dai & Goldsmith 2007, on the
        blocks given); from those values the Jacobi sweeps above run with their stopping
        rule, which alone decides when to stop, so the bounds above hold as they are (it
        usually stops after one sweep). A warm start whose change lies in one block then
        costs sweeps of that block, not of the whole model. ``iterations`` counts the
        block pass in sweeps of every state (its state backups / S, rounded up) plus the
        Jacobi sweeps.
    time_limit_s : wall-clock limit of the call in seconds, or None (no limit). With a
        limit the sweeps run in chunks (see :mod:`auvplan.mdp._budget`), each started from
        the last chunk's V, so a run that converges within the limit returns exactly what an
        unlimited one does; it stops at the chunk boundary where the next sweep would end
        after the limit (less the final Q / policy pass; at least one sweep is always made)
        and returns the V reached and its greedy policy with ``converged=False`` and
        ``stopped_by="time_limit"``.
    """
    start = time.perf_counter()
    gamma = _require_ssp_or_discounted(mdp, "value_iteration")
    budget = Budget(check_time_limit(time_limit_s), start)
    eps = _check_positive(epsilon, "epsilon")
    n_max = _check_int(max_iter, "max_iter", 1)
    if variant not in _VI_VARIANTS:
        raise MDPError(
            "variant must be 'jacobi' or 'gauss-seidel' or 'symmetric-gauss-seidel', "
            f"got {variant!r}"
        )
    if not isinstance(parallel, bool | np.bool_):
        raise MDPError(f"parallel must be True or False, got {parallel!r}")
    if parallel and variant != "jacobi":
        raise MDPError(
            f"parallel=True is for variant='jacobi' (a Gauss-Seidel sweep is sequential), "
            f"got variant={variant!r}"
        )
    if isinstance(V0, str):
        if V0 != "lower-bound":
            raise MDPError(f"V0 must be an array of shape (S,), None or 'lower-bound', got {V0!r}")
        v0 = lower_bound_values(mdp)
    else:
        v0 = _check_values(mdp, V0)
    threshold = eps * (1.0 - gamma) / gamma if gamma < 1.0 else eps
    run = _vi_kernel(mdp, variant, bool(parallel))
    first = budget.first_chunk(_sweep_guess(mdp))
    block_work = 0
    if blocks is not None:
        if variant != "jacobi" or parallel:
            raise MDPError(
                "blocks are for variant='jacobi' without parallel=True, "
                f"got variant={variant!r}, parallel={parallel!r}"
            )
        v0, block_work = _solve_blocks(
            mdp, _check_blocks(mdp, blocks), v0, threshold, n_max, budget
        )
    V, it, delta, why = _iterate_values(run, v0, threshold, n_max, budget, first)
    it += -(-block_work // mdp.n_states)  # the block pass in sweeps of every state
    if gamma >= 1.0 and why == MAX_ITER:
        _check_divergence(mdp, run, V, it)
    Q, policy, residual = _greedy_q(mdp, V)
    name = variant + (", parallel" if parallel else "")
    return PlanningResult(
        V=V,
        policy=policy,
        iterations=int(it),
        converged=bool(delta < threshold),
        seconds=time.perf_counter() - start,
        Q=Q,
        bellman_residual=float(residual),
        algorithm=f"value_iteration[{name}]",
        stopped_by=why,
    )


def _check_blocks(mdp: TabularMDP, blocks: ArrayLike) -> NDArray[np.int64]:
    """The block starts of value_iteration's `blocks`, checked: integers, b_0 = 0, strictly
    increasing below S, and no successor (probability > 0) in an earlier block."""
    b = np.asarray(blocks)
    S = mdp.n_states
    if b.ndim != 1 or len(b) == 0 or not np.issubdtype(b.dtype, np.integer):
        raise MDPError(f"blocks must be a 1-D array of integer state indices, got {blocks!r}")
    starts = b.astype(np.int64)
    if starts[0] != 0 or np.any(np.diff(starts) <= 0) or starts[-1] >= S:
        raise MDPError(
            f"blocks must start at 0 and increase strictly below n_states = {S}, got {blocks!r}"
        )
    lo = np.repeat(starts, np.diff(np.append(starts, S)))
    back = (mdp.next_state < lo[:, None, None]) & (mdp.prob > 0.0)
    if back.any():
        s, a, _ = np.argwhere(back)[0]
        raise MDPError(
            f"blocks: state {s} (block from {lo[s]}) moves under action {a} to state "
            f"{mdp.next_state[s, a].min()}, in an earlier block"
        )
    return starts


def _solve_blocks(
    mdp: TabularMDP,
    starts: NDArray[np.int64],
    v0: NDArray[np.float64],
    threshold: float,
    n_max: int,
    budget: Budget,
) -> tuple[NDArray[np.float64], int]:
    """value_iteration's block pass: symmetric Gauss-Seidel sweeps over each block alone,
    the last block first, until its change < threshold (or the budget ends). Returns
    (V, state backups made)."""
    gamma = mdp.gamma
    ns = _unsigned(mdp.next_state)
    rw = np.ascontiguousarray(mdp.effective_reward)
    pr = np.ascontiguousarray(mdp.prob)
    ends = np.append(starts[1:], mdp.n_states)
    V, sweeps = v0, 0
    for lo, hi in zip(starts[::-1].tolist(), ends[::-1].tolist(), strict=True):

        def run(
            V: NDArray[np.float64], th: float, n: int, first: int, lo: int = lo, hi: int = hi
        ) -> tuple[Any, Any, Any]:
            return _kernels.vi_sgs_range(ns, pr, rw, gamma, V, lo, hi, th, n, first)

        V, it, _, why = _iterate_values(run, V, threshold, n_max, budget)
        sweeps += it * (hi - lo)
        if why == TIME_LIMIT:
            break
    return V, sweeps


def _check_divergence(mdp: TabularMDP, run: VIKernel, V: NDArray[np.float64], it: int) -> None:
    """After max_iter undiscounted sweeps: MDPError when the values are diverging upwards
    (possible only with a positive reward): two more sweeps whose changes do not shrink
    and raise the maximum value."""
    live = ~mdp.terminal_mask
    if not (mdp.effective_reward[live] > 0.0).any():
        return  # with rewards <= 0 and every state able to terminate, V* is finite
    V1, _, d1 = run(V, 0.0, 1, it)
    V2, _, d2 = run(V1, 0.0, 1, it + 1)
    if d2 >= d1 > 0.0 and V2.max() > V1.max() > V.max():
        raise MDPError(
            f"value_iteration with gamma = 1 did not converge in max_iter = {it} sweeps and "
            f"its values still grow (max V {float(V2.max()):.6g}, change per sweep "
            f"{float(d2):.6g}): they diverge, so some policy collects positive reward "
            "forever without terminating; the problem is improper for gamma = 1"
        )


def warm_up(parallel: bool = False) -> float:
    """Load (or, on a machine's first run, compile) every value-iteration kernel by solving
    two tiny models, so that no mission pays for it later; returns the seconds it took.

    Compiled kernels are cached on disk (numba ``cache=True``), so this is a cache load
    (milliseconds) except on a fresh install. ``parallel=True`` also loads the parallel
    kernels (and starts numba's thread pool).
    """
    start = time.perf_counter()
    det = TabularMDP.deterministic(
        np.array([[1, 0], [1, 1]]),
        np.array([[-1.0, 0.0], [0.0, 0.0]]),
        0.9,
        np.array([False, True]),
    )
    stoch = TabularMDP(
        np.array([[[0, 1]], [[1, 1]]]),
        np.array([[[0.5, 0.5]], [[1.0, 0.0]]]),
        np.array([[-1.0], [0.0]]),
        0.9,
    )
    for mdp in (det, stoch):
        for variant in _VI_VARIANTS:
            value_iteration(mdp, variant=variant)  # type: ignore[arg-type]
        if parallel:
            value_iteration(mdp, parallel=True)
    return time.perf_counter() - start


# --------------------------------------------------------------------------- policy iteration


def _policy_reward(mdp: TabularMDP, pi: NDArray[np.intp]) -> NDArray[np.float64]:
    return mdp.reward[np.arange(mdp.n_states), pi]


def _improper_state(mdp: TabularMDP, P_pi: sp.csr_matrix) -> int | None:
    """A state from which no terminal state is reachable under P_pi, or None."""
    S = mdp.n_states
    term = mdp.terminal_mask
    if not term.any():
        return 0
    # reversed graph of P_pi plus a super-node S pointing at every terminal state
    rev = P_pi.T.tocsr()
    extra = sp.csr_matrix(
        (np.ones(int(term.sum())), (np.full(int(term.sum()), S), np.flatnonzero(term))),
        shape=(S + 1, S + 1),
    )
    graph = sp.bmat([[rev, None], [None, sp.csr_matrix((1, 1))]], format="csr") + extra
    reached = csgraph.breadth_first_order(graph, S, directed=True, return_predecessors=False)
    ok = np.zeros(S + 1, dtype=bool)
    ok[reached] = True
    bad = np.flatnonzero(~ok[:S])
    return int(bad[0]) if bad.size else None


def _evaluate(mdp: TabularMDP, pi: NDArray[np.intp]) -> NDArray[np.float64]:
    """Solve (I - gamma P_pi) V = R_pi, with V(t) = 0 pinned for terminal states t."""
    return _solve(mdp, mdp.policy_matrix(pi), _policy_reward(mdp, pi))


def _stochastic_policy(mdp: TabularMDP, policy: NDArray[Any]) -> NDArray[np.float64]:
    """Validate an (S, A) stochastic policy: finite, non-negative rows summing to 1, and
    no probability on a masked action."""
    S, A = mdp.n_states, mdp.n_actions
    if policy.shape != (S, A):
        raise MDPError(
            f"a stochastic policy must have shape (S, A) = ({S}, {A}), got {policy.shape}"
        )
    try:
        pi = np.asarray(policy, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise MDPError(f"policy must hold probabilities, got dtype {policy.dtype}") from exc
    if not np.isfinite(pi).all():
        s, a = (int(i) for i in np.argwhere(~np.isfinite(pi))[0])
        raise MDPError(f"policy[{s}, {a}] = {pi[s, a]} is not finite")
    if (pi < 0).any():
        s, a = (int(i) for i in np.argwhere(pi < 0)[0])
        raise MDPError(f"policy[{s}, {a}] = {pi[s, a]} is negative")
    row = pi.sum(axis=1)
    off = np.abs(row - 1.0) > 1e-9
    if off.any():
        s = int(np.argmax(off))
        raise MDPError(f"policy[{s}] sums to {float(row[s])!r}, not 1")
    if mdp.action_mask is not None:
        bad = (pi > 0) & ~mdp.action_mask
        if bad.any():
            s, a = (int(i) for i in np.argwhere(bad)[0])
            raise MDPError(
                f"policy[{s}, {a}] = {pi[s, a]} puts probability on a masked action of state {s}"
            )
    return pi


def _evaluate_stochastic(mdp: TabularMDP, pi: NDArray[np.float64]) -> NDArray[np.float64]:
    """(I - gamma P_pi) V = R_pi with P_pi = sum_a pi(s, a) T(s, a, .) and
    R_pi = sum_a pi(s, a) R(s, a)."""
    S, A, K = mdp.next_state.shape
    w = pi[:, :, None] * mdp.prob
    rows = np.repeat(np.arange(S), A * K)
    P_pi = sp.csr_matrix((w.ravel(), (rows, mdp.next_state.ravel())), shape=(S, S))
    P_pi.eliminate_zeros()
    r_pi = np.einsum("sa,sa->s", pi, np.where(pi > 0, mdp.reward, 0.0))
    return _solve(mdp, P_pi, r_pi)


def _solve(mdp: TabularMDP, P_pi: sp.csr_matrix, r_pi: NDArray[np.float64]) -> NDArray[np.float64]:
    S = mdp.n_states
    gamma = mdp.gamma
    if gamma >= 1.0:
        s_bad = _improper_state(mdp, P_pi)
        if s_bad is not None:
            raise MDPError(
                "with gamma = 1 the value of a policy is finite only if every state reaches a "
                f"terminal state under it; state {s_bad} does not "
                + ("(the MDP has no terminal states)" if not mdp.terminal_mask.any() else "")
            )
    keep = sp.diags((~mdp.terminal_mask).astype(np.float64))
    M = (sp.identity(S, format="csr") - gamma * (keep @ P_pi)).tocsc()
    b = np.where(mdp.terminal_mask, 0.0, r_pi)
    with warnings.catch_warnings():
        warnings.simplefilter("error", spla.MatrixRankWarning)
        try:
            V = np.asarray(spla.spsolve(M, b), dtype=np.float64).reshape(S)
        except (spla.MatrixRankWarning, RuntimeError) as exc:
            raise MDPError(
                f"policy evaluation: I - gamma P_pi is singular (gamma = {gamma}); with "
                "gamma = 1 every state must reach a terminal state under the policy"
            ) from exc
    if not np.isfinite(V).all():
        raise MDPError(
            f"policy evaluation: I - gamma P_pi is singular (gamma = {gamma}); the "
            "linear system has no finite solution"
        )
    return V


def policy_evaluation(mdp: TabularMDP, policy: ArrayLike) -> NDArray[np.float64]:
    """Exact value of a stationary policy, deterministic (S,) or stochastic (S, A): the
    solution of

        (I - gamma P_pi) V = R_pi,   P_pi(s, s') = T(s, pi(s), s'),  R_pi(s) = R(s, pi(s)),

    or, for a stochastic policy pi(a | s) (an (S, A) array whose rows are distributions:
    finite, non-negative, summing to 1 within 1e-9, with no probability on a masked
    action), P_pi(s, s') = sum_a pi(a | s) T(s, a, s') and R_pi(s) = sum_a pi(a | s) R(s, a),

    by a sparse LU solve (scipy.sparse.linalg.spsolve) on the matrix from
    :meth:`TabularMDP.policy_matrix`. Terminal states are pinned to V = 0 (the same
    solution when gamma < 1).

    gamma = 1 is accepted when the system is solvable: every state must reach a terminal
    state under the policy (a proper policy); otherwise MDPError names a state that does not.
    A deterministic policy is validated with :meth:`TabularMDP.check_policy` (a masked
    action is refused).
    """
    if not isinstance(mdp, TabularMDP):
        raise MDPError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    arr = np.asarray(policy)
    if arr.ndim == 2:
        return _evaluate_stochastic(mdp, _stochastic_policy(mdp, arr))
    pi = mdp.check_policy(arr)
    return _evaluate(mdp, pi)


def _improve(Q: NDArray[np.float64], pi: NDArray[np.intp]) -> NDArray[np.intp]:
    """Greedy policy, keeping pi(s) unless another action beats it by > 1e-12 (1 + |Q|)."""
    idx = np.arange(Q.shape[0])
    best = _greedy(Q)
    q_cur = Q[idx, pi]
    better = Q[idx, best] > q_cur + IMPROVEMENT_TOLERANCE * (1.0 + np.abs(q_cur))
    return np.where(better, best, pi).astype(np.intp)


def policy_iteration(
    mdp: TabularMDP,
    policy0: ArrayLike | None = None,
    max_iter: int = 1000,
    evaluation: Literal["exact", "modified"] = "exact",
    eval_sweeps: int = 20,
    epsilon: float = 1e-6,
    *,
    time_limit_s: float | None = None,
) -> PlanningResult:
    """Policy iteration (thesis section 3.1.3).

    ``evaluation="exact"`` is Howard's algorithm: evaluate pi_n exactly,
    V_n = (I - gamma P_{pi_n})^{-1} R_{pi_n} (see :func:`policy_evaluation`), then improve,
    pi_{n+1}(s) = argmax_a [ R(s, a) + gamma sum_s' T(s, a, s') V_n(s') ] (eq. 3.7), keeping
    pi_n(s) unless another action is better by more than 1e-12 (1 + |Q(s, pi_n(s))|).
    It stops when the policy no longer changes; then V_n = V* up to that tolerance and the
    solver's rounding (``epsilon`` is not used). At most ``max_iter`` evaluations.

    ``evaluation="modified"`` is modified policy iteration (Puterman 1994, section 6.5):
    from V_0 = min R / (1 - gamma) (so that T V_0 >= V_0), each step computes u = T V_n
    and the improved policy pi_{n+1}, then V_{n+1} = T_{pi_{n+1}}^{m} u with
    m = ``eval_sweeps`` partial-evaluation sweeps (m = 0 is value iteration). Stopping rule,
    as for value iteration: ||T V_n - V_n|| < epsilon (1 - gamma) / gamma; then the returned
    V = T V_n has ||V - V*|| < epsilon.

    ``time_limit_s`` (seconds, or None for no limit) is checked after every improvement
    step (the chunk of this planner): when another step, timed as the last one, would end
    after it, the last evaluated policy is returned with its values, ``converged=False``
    and ``stopped_by="time_limit"``. One step is always made, and a run within the limit
    is exactly an unlimited run.

    ``policy0`` defaults to the greedy policy for V = 0 (argmax_a R(s, a) over unmasked
    actions).

    Stochastic shortest paths (gamma = 1 with terminal states, see the module docstring):
    ``policy0`` defaults to :func:`proper_policy` (one that terminates from every state),
    and a given ``policy0`` must be proper. Each improvement keeps the policy proper when
    every improper policy has return -inf (Bertsekas & Tsitsiklis 1991); when it does not
    (e.g. a zero-reward loop beats terminating), the evaluation of the improper policy
    has no finite solution and MDPError names a state that never terminates.
    Modified evaluation starts from V_0 = V^{policy0} (so T V_0 >= V_0) and stops at
    ||T V_n - V_n|| < epsilon, a residual, not a bound on ||V - V*|| (see
    :func:`value_iteration`).
    """
    start = time.perf_counter()
    gamma = _require_ssp_or_discounted(mdp, "policy_iteration")
    n_max = _check_int(max_iter, "max_iter", 1)
    eps = _check_positive(epsilon, "epsilon")
    if evaluation not in ("exact", "modified"):
        raise MDPError(f"evaluation must be 'exact' or 'modified', got {evaluation!r}")
    m = _check_int(eval_sweeps, "eval_sweeps", 0)
    budget = Budget(check_time_limit(time_limit_s), start)
    if policy0 is None:
        pi = proper_policy(mdp) if gamma >= 1.0 else _greedy(mdp.effective_reward)
    else:
        pi = mdp.check_policy(policy0, name="policy0")
    if evaluation == "exact":
        V, Q, pi, it, why = _howard(mdp, pi, n_max, budget)
        name = "policy_iteration[exact]"
    else:
        threshold = eps * (1.0 - gamma) / gamma if gamma < 1.0 else eps
        V, Q, pi, it, why = _modified_pi(mdp, pi, n_max, m, threshold, budget)
        name = f"policy_iteration[modified, m={m}]"
    return PlanningResult(
        V=V,
        policy=pi,
        iterations=it,
        converged=why == CONVERGED,
        seconds=time.perf_counter() - start,
        Q=Q,
        bellman_residual=_residual(Q, V),
        algorithm=name,
        stopped_by=why,
    )


PIState = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.intp], int, str]


def _howard(mdp: TabularMDP, pi: NDArray[np.intp], n_max: int, budget: Budget) -> PIState:
    """Exact evaluation and improvement until the policy is stable, ``n_max`` evaluations or
    the budget ran out; the last evaluated policy with its V and Q."""
    it = 0
    while True:
        it += 1
        t = time.perf_counter()
        V = _evaluate(mdp, pi)
        Q = mdp.q_values(V)
        new_pi = _improve(Q, pi)
        if np.array_equal(new_pi, pi):
            return V, Q, pi, it, CONVERGED
        if it >= n_max:
            return V, Q, pi, it, MAX_ITER  # the last evaluated policy, consistent with V, Q
        if not budget.room_for(time.perf_counter() - t):
            return V, Q, pi, it, TIME_LIMIT
        pi = new_pi


def _modified_pi(
    mdp: TabularMDP,
    pi: NDArray[np.intp],
    n_max: int,
    m: int,
    threshold: float,
    budget: Budget,
) -> PIState:
    """Modified policy iteration from the lower bound min R / (1 - gamma)."""
    gamma = mdp.gamma
    if gamma < 1.0:
        V = np.full(mdp.n_states, float(mdp.reward.min()) / (1.0 - gamma))
    else:
        V = _evaluate(mdp, pi)  # a proper policy's value: T V >= V
    why, it = MAX_ITER, 0
    while it < n_max:
        it += 1
        t = time.perf_counter()
        Q = mdp.q_values(V)
        u = Q.max(axis=1)
        pi = _improve(Q, pi)
        if float(np.max(np.abs(u - V))) < threshold:
            V, why = u, CONVERGED
            break
        V = _kernels.policy_sweeps(mdp.next_state, mdp.prob, mdp.reward, gamma, pi, u, m)
        if it < n_max and not budget.room_for(time.perf_counter() - t):
            why = TIME_LIMIT
            break
    Q = mdp.q_values(V)
    return V, Q, _improve(Q, pi), it, why


# --------------------------------------------------------------------------- finite horizon


def finite_horizon(mdp: TabularMDP, horizon: int) -> PlanningResult:
    """Backward induction for a finite horizon (thesis eq. 3.2):

        V_H(s) = 0,
        V_t(s) = max_a [ R(s, a) + gamma * sum_s' T(s, a, s') V_{t+1}(s') ],  t = H-1 .. 0,

    with the non-stationary optimal policy pi_t(s) = argmax of the same bracket. ``V`` has
    shape (H + 1, S) (row t = optimal return with H - t steps left, row H = 0) and
    ``policy`` shape (H, S) (row t = action at time t, H - t steps left). gamma = 1 is
    accepted (gamma is the per-step discount). Ties go to the lowest action index.
    ``iterations`` = H and ``converged`` = True.
    """
    start = time.perf_counter()
    if not isinstance(mdp, TabularMDP):
        raise MDPError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    H = _check_int(horizon, "horizon", 1)
    S = mdp.n_states
    V = np.zeros((H + 1, S))
    policy = np.zeros((H, S), dtype=np.intp)
    rw = mdp.effective_reward
    Q = rw
    for t in range(H - 1, -1, -1):
        Q = rw + mdp.gamma * np.einsum("sak,sak->sa", mdp.prob, V[t + 1][mdp.next_state])
        policy[t] = np.argmax(Q, axis=1)
        V[t] = Q.max(axis=1)
    return PlanningResult(
        V=V,
        policy=policy,
        iterations=H,
        converged=True,
        seconds=time.perf_counter() - start,
        Q=Q,
        algorithm="finite_horizon",
    )


# --------------------------------------------------------------------------- average reward


def relative_value_iteration(
    mdp: TabularMDP,
    epsilon: float = 1e-6,
    max_iter: int = 100_000,
    tau: float = 0.5,
    reference_state: int = 0,
    *,
    time_limit_s: float | None = None,
) -> PlanningResult:
    """Relative value iteration for the average-reward criterion (thesis eq. 3.4),

        g* = max_pi lim_{N -> inf} (1/N) E[ sum_{t<N} r_t ],

    solving the optimality equation g + h(s) = max_a [ R(s, a) + sum_s' T(s, a, s') h(s') ].

    It iterates on the aperiodicity-transformed model P' = tau P + (1 - tau) I (same
    rewards), which has the same gain and optimal policies and bias h = tau h':
    u = T'h, d = u - h, h <- u - u(ref), with
    (T'h)(s) = max_a [ R(s, a) + tau sum_s' T(s, a, s') h(s') ] + (1 - tau) h(s).
    Stopping rule: span(d) = max d - min d < epsilon. Bound: min d <= g* <= max d, so the
    returned gain = (max d + min d) / 2 has |gain - g*| <= span(d) / 2 < epsilon / 2, and
    the greedy policy's gain is at least min d.

    The result's ``gain`` is that midpoint, ``bias`` (also ``V``) the relative values
    tau h' with bias[reference_state] = 0, ``bellman_residual`` the final span.
    gamma is ignored (gamma = 1 is fine). Assumes a unichain or weakly communicating MDP
    (the optimal gain is the same from every state); on a multichain model with several
    optimal gains the span does not shrink and ``converged`` is False at ``max_iter``.

    ``time_limit_s`` (seconds, or None) runs the sweeps in chunks as
    :func:`value_iteration` does and stops at the chunk boundary where the next sweep
    would end after it (``stopped_by="time_limit"``); within the limit the result is an
    unlimited run's.
    """
    start = time.perf_counter()
    budget = Budget(check_time_limit(time_limit_s), start)
    if not isinstance(mdp, TabularMDP):
        raise MDPError(f"mdp must be a TabularMDP, got {type(mdp).__name__}")
    eps = _check_positive(epsilon, "epsilon")
    n_max = _check_int(max_iter, "max_iter", 1)
    try:
        t = float(tau)
    except (TypeError, ValueError) as exc:
        raise MDPError(f"tau must be a number in (0, 1], got {tau!r}") from exc
    if isinstance(tau, bool) or not (0.0 < t <= 1.0):
        raise MDPError(f"tau must be in (0, 1], got {tau!r}")
    if (
        isinstance(reference_state, bool)
        or not isinstance(reference_state, int | np.integer)
        or not (0 <= reference_state < mdp.n_states)
    ):
        raise MDPError(
            f"reference_state must be a state index in [0, {mdp.n_states}), got {reference_state!r}"
        )
    ref = int(reference_state)
    h, it, dmin, dmax, why = _relative_sweeps(mdp, t, ref, eps, n_max, budget)
    span = float(dmax - dmin)
    bias = t * h
    Q = mdp.effective_reward + np.einsum("sak,sak->sa", mdp.prob, bias[mdp.next_state])
    return PlanningResult(
        V=bias,
        policy=_greedy(Q),
        iterations=int(it),
        converged=bool(span < eps),
        seconds=time.perf_counter() - start,
        Q=Q,
        gain=float(0.5 * (dmax + dmin)),
        bias=bias,
        bellman_residual=span,
        algorithm=f"relative_value_iteration[tau={t}]",
        stopped_by=why,
    )


def _relative_sweeps(
    mdp: TabularMDP, tau: float, ref: int, eps: float, n_max: int, budget: Budget
) -> tuple[NDArray[np.float64], int, float, float, str]:
    """Relative VI sweeps from h = 0 in chunks (each from the last chunk's h)."""
    h, it, dmin, dmax = np.zeros(mdp.n_states), 0, -np.inf, np.inf

    def work(n: int) -> tuple[int, bool]:
        nonlocal h, it, dmin, dmax
        h, done, dmin, dmax = _kernels.relative_vi(
            mdp.next_state, mdp.prob, mdp.effective_reward, tau, h, ref, eps, n
        )
        it += int(done)
        return int(done), bool(dmax - dmin < eps)

    first = budget.first_chunk(_sweep_guess(mdp))
    _, finished, timed = run_chunked(work, n_max, budget, first, tail=FINAL_PASS_SWEEPS)
    return h, it, float(dmin), float(dmax), _why(finished, timed)


# --------------------------------------------------------------------------- prioritized sweeping


def _predecessors(mdp: TabularMDP) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Predecessor lists as CSR arrays: the states p with T(p, a, s) > 0 for some a are
    ``idx[ptr[s]:ptr[s + 1]]`` (each listed once, sorted); a compiled counting sort."""
    ptr, idx = _kernels.predecessor_lists(mdp.next_state, mdp.prob)
    return ptr, idx


def prioritized_sweeping(
    mdp: TabularMDP,
    epsilon: float = 1e-6,
    max_updates: int | None = None,
    V0: ArrayLike | None = None,
    *,
    time_limit_s: float | None = None,
) -> PlanningResult:
    """Model-based prioritized sweeping / prioritized value iteration (Moore & Atkeson 1993;
    Wingate & Seppi 2005): asynchronous Bellman backups (eq. 3.6) of one state at a time,

        V(s) <- max_a [ R(s, a) + gamma * sum_s' T(s, a, s') V(s') ],

    always of the state with the largest Bellman error |max_a Q(s, a) - V(s)|. The errors are
    kept in a numba binary max-heap with a position index; after a backup of s the errors of
    s and of all its predecessors (precomputed CSR lists) are recomputed, so the heap's top
    is exactly ||T V - V||.

    Stopping rule: stop when the largest error < epsilon (1 - gamma). Bound:
    ||V - V*|| <= ||T V - V|| / (1 - gamma) < epsilon.

    Warm-started from a previous V (``V0``) after a small model change, only the states whose
    error the change raises are backed up, so it converges in few updates.
    ``iterations`` counts single-state backups; ``max_updates`` caps them
    (None: 1000 S + 10^6). gamma = 1 raises MDPError.

    ``time_limit_s`` (seconds, or None) runs the backups in chunks that keep the heap
    between them (so a run within the limit is exactly an unlimited run) and stops at the
    chunk boundary where the next backups would end after it, with
    ``stopped_by="time_limit"``.
    """
    start = time.perf_counter()
    gamma = _require_discounted(mdp, "prioritized_sweeping")
    budget = Budget(check_time_limit(time_limit_s), start)
    eps = _check_positive(epsilon, "epsilon")
    S = mdp.n_states
    cap = 1000 * S + 10**6 if max_updates is None else _check_int(max_updates, "max_updates", 1)
    v0 = _check_values(mdp, V0)
    ptr, idx = _predecessors(mdp)
    threshold = eps * (1.0 - gamma)
    V, updates, top, why = _sweep_by_priority(mdp, v0, ptr, idx, threshold, cap, budget)
    Q = mdp.q_values(V)
    return PlanningResult(
        V=V,
        policy=_greedy(Q),
        iterations=int(updates),
        converged=bool(top < threshold),
        seconds=time.perf_counter() - start,
        Q=Q,
        bellman_residual=_residual(Q, V),
        algorithm="prioritized_sweeping",
        stopped_by=why,
    )


#: Backups in the first chunk of a time-limited prioritized sweep.
PS_FIRST_CHUNK = 4096


def _sweep_by_priority(
    mdp: TabularMDP,
    v0: NDArray[np.float64],
    ptr: NDArray[np.int64],
    idx: NDArray[np.int64],
    threshold: float,
    cap: int,
    budget: Budget,
) -> tuple[NDArray[np.float64], int, float, str]:
    """The prioritized backups in chunks; the heap lives across them."""
    ns, pr, rw, gamma = mdp.next_state, mdp.prob, mdp.effective_reward, mdp.gamma
    t = time.perf_counter()
    V, key, heap, pos = _kernels.ps_init(ns, pr, rw, gamma, v0)
    tail_s = FINAL_PASS_SWEEPS * (time.perf_counter() - t)  # ps_init is about one sweep
    top = np.inf

    def work(n: int) -> tuple[int, bool]:
        nonlocal top
        done, top = _kernels.ps_run(ns, pr, rw, gamma, V, key, heap, pos, ptr, idx, threshold, n)
        return int(done), bool(top < threshold)

    updates, finished, timed = run_chunked(work, cap, budget, PS_FIRST_CHUNK, tail_s=tail_s)
    return V, updates, float(top), _why(finished, timed)
