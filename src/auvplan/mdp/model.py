"""A finite Markov decision process stored as successor arrays.

A :class:`TabularMDP` is the tuple (S, A, T, R, gamma) of thesis section 3.1.3: S states,
A actions, a transition function T(s, a, s') and an expected immediate reward R(s, a).
T is kept sparse as *successor lists*: for each (s, a) the K states that can follow and
their probabilities,

    T(s, a, next_state[s, a, k]) = prob[s, a, k],   k = 0 .. K-1,

so memory is O(S A K) and no S x S matrix is ever built. Rows with fewer than K successors
pad with probability 0 (the padded index is ignored by every algorithm).

Terminal states are absorbing with zero reward: on construction their rows are rewritten to
a self-loop of probability 1 and reward 0, so every planner and learner treats them alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from auvplan.errors import AuvplanError
from auvplan.mdp._validate import arrays_valid

ROW_SUM_TOLERANCE = 1e-9


class MDPError(AuvplanError):
    """An MDP's arrays or parameters are inconsistent; the message says which and where."""


def _first_bad(mask: NDArray[np.bool_]) -> tuple[int, ...]:
    return tuple(int(i) for i in np.argwhere(mask)[0])


def _check_gamma(gamma: float) -> float:
    try:
        g = float(gamma)
    except (TypeError, ValueError) as exc:
        raise MDPError(f"gamma must be a number in (0, 1], got {gamma!r}") from exc
    if not (0.0 < g <= 1.0):
        raise MDPError(f"gamma must be in (0, 1], got {g}")
    return g


def _state_index_dtype(n_states: int) -> type[np.signedinteger[Any]]:
    return np.int32 if n_states < 2**31 - 1 else np.int64


@dataclass(eq=False)
class TabularMDP:
    """A finite MDP as successor arrays (see the module docstring for the layout).

    Parameters
    ----------
    next_state : int array (S, A, K)
        Successor state indices.
    prob : float array (S, A, K)
        Their probabilities; each (s, a) row sums to 1 within 1e-9.
    reward : float array (S, A)
        Expected immediate reward R(s, a) = sum_s' T(s, a, s') r(s, a, s').
    gamma : float in (0, 1]
        Discount factor. The discounted planners need gamma < 1.
    terminal : bool array (S,) or None
        Absorbing, zero-reward states.
    action_names : optional sequence of A names, used in plans and reports.
    action_mask : bool array (S, A) or None
        Which actions are available in each state (True = allowed). Every non-terminal
        state must keep at least one; terminal rows are set to all True (their actions
        are the absorbing self-loop). Planners and learners never choose a masked action:
        in every maximum over actions a masked Q(s, a) counts as -inf (see
        :attr:`effective_reward`). None: every action everywhere.
    """

    next_state: NDArray[np.integer[Any]]
    prob: NDArray[np.float64]
    reward: NDArray[np.float64]
    gamma: float
    terminal: NDArray[np.bool_] | None = None
    action_names: tuple[str, ...] | None = None
    action_mask: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        self.gamma = _check_gamma(self.gamma)
        ns = np.asarray(self.next_state)
        pr = np.asarray(self.prob, dtype=np.float64)
        rw = np.asarray(self.reward, dtype=np.float64)
        self._check_shapes(ns, pr, rw)
        if not np.issubdtype(ns.dtype, np.integer):
            raise MDPError(f"next_state must hold integers, got dtype {ns.dtype}")
        n_states = ns.shape[0]
        self._check_values(ns, pr, rw, n_states)
        ns = np.ascontiguousarray(ns, dtype=_state_index_dtype(n_states))
        pr = np.ascontiguousarray(pr)
        rw = np.ascontiguousarray(rw)
        term = self._check_terminal(n_states)
        if term is not None and term.any():
            ns, pr, rw = _make_absorbing(ns, pr, rw, term)
        if self.action_names is not None:
            names = tuple(str(n) for n in self.action_names)
            if len(names) != ns.shape[1]:
                raise MDPError(f"action_names has {len(names)} names for {ns.shape[1]} actions")
            self.action_names = names
        self.next_state, self.prob, self.reward, self.terminal = ns, pr, rw, term
        self.action_mask = self._check_mask(ns.shape[0], ns.shape[1], term)
        self._effective_reward: NDArray[np.float64] | None = None

    # ----------------------------------------------------------------- validation
    @staticmethod
    def _check_shapes(ns: np.ndarray, pr: np.ndarray, rw: np.ndarray) -> None:
        if ns.ndim != 3:
            raise MDPError(f"next_state must have shape (S, A, K), got shape {ns.shape}")
        if pr.shape != ns.shape:
            raise MDPError(
                f"prob must have the shape of next_state {ns.shape}, got shape {pr.shape}"
            )
        if rw.shape != ns.shape[:2]:
            raise MDPError(f"reward must have shape (S, A) = {ns.shape[:2]}, got {rw.shape}")
        if ns.shape[0] == 0 or ns.shape[1] == 0 or ns.shape[2] == 0:
            raise MDPError(f"an MDP needs at least one state, action and successor: {ns.shape}")

    @staticmethod
    def _check_values(ns: np.ndarray, pr: np.ndarray, rw: np.ndarray, n_states: int) -> None:
        if ns.dtype in (np.int32, np.int64) and arrays_valid(
            np.ascontiguousarray(ns),
            np.ascontiguousarray(pr),
            np.ascontiguousarray(rw),
            n_states,
            ROW_SUM_TOLERANCE,
        ):
            return
        bad = (ns < 0) | (ns >= n_states)
        if bad.any():
            s, a, k = _first_bad(bad)
            raise MDPError(
                f"next_state[{s}, {a}, {k}] = {ns[s, a, k]} is out of range [0, {n_states})"
            )
        if not np.isfinite(pr).all():
            s, a, k = _first_bad(~np.isfinite(pr))
            raise MDPError(f"prob[{s}, {a}, {k}] = {pr[s, a, k]} is not finite")
        if (pr < 0).any():
            s, a, k = _first_bad(pr < 0)
            raise MDPError(f"prob[{s}, {a}, {k}] = {pr[s, a, k]} is negative")
        row_sum = pr.sum(axis=2)
        off = np.abs(row_sum - 1.0) > ROW_SUM_TOLERANCE
        if off.any():
            s, a = _first_bad(off)
            raise MDPError(
                f"probabilities of state {s}, action {a} sum to {float(row_sum[s, a])!r}, not 1"
            )
        if not np.isfinite(rw).all():
            s, a = _first_bad(~np.isfinite(rw))
            raise MDPError(f"reward[{s}, {a}] = {rw[s, a]} is not finite")

    def _check_terminal(self, n_states: int) -> NDArray[np.bool_] | None:
        if self.terminal is None:
            return None
        term = np.asarray(self.terminal)
        if term.shape != (n_states,):
            raise MDPError(f"terminal must have shape ({n_states},), got {term.shape}")
        if term.dtype != np.bool_:
            raise MDPError(f"terminal must be a boolean array, got dtype {term.dtype}")
        return np.ascontiguousarray(term)

    def _check_mask(
        self, n_states: int, n_actions: int, term: NDArray[np.bool_] | None
    ) -> NDArray[np.bool_] | None:
        if self.action_mask is None:
            return None
        mask = np.asarray(self.action_mask)
        if mask.shape != (n_states, n_actions):
            raise MDPError(
                f"action_mask must have shape (S, A) = ({n_states}, {n_actions}), got {mask.shape}"
            )
        if mask.dtype != np.bool_:
            raise MDPError(f"action_mask must be a boolean array, got dtype {mask.dtype}")
        mask = np.array(mask, dtype=bool, order="C")  # a copy: terminal rows are set below
        if term is not None:
            mask[term] = True
        empty = ~mask.any(axis=1)
        if empty.any():
            s = int(np.argmax(empty))
            raise MDPError(
                f"action_mask[{s}] masks every action of non-terminal state {s}; keep at least one"
            )
        return mask

    # ----------------------------------------------------------------- properties
    @property
    def n_states(self) -> int:
        return int(self.next_state.shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.next_state.shape[1])

    @property
    def n_successors(self) -> int:
        return int(self.next_state.shape[2])

    @property
    def terminal_mask(self) -> NDArray[np.bool_]:
        """The terminal flags as an array, all False when the MDP has none."""
        if self.terminal is None:
            return np.zeros(self.n_states, dtype=bool)
        return self.terminal

    @property
    def effective_reward(self) -> NDArray[np.float64]:
        """R(s, a) with masked actions set to -inf (``reward`` itself when there is no
        mask): the reward array every planner maximises over, so a masked action never
        wins a max or an argmax. Computed once and cached."""
        if self.action_mask is None:
            return self.reward
        if self._effective_reward is None:
            self._effective_reward = np.where(self.action_mask, self.reward, -np.inf)
        return self._effective_reward

    @property
    def nbytes(self) -> int:
        return int(self.next_state.nbytes + self.prob.nbytes + self.reward.nbytes)

    def with_gamma(self, gamma: float) -> TabularMDP:
        """The same model with another discount factor (arrays are shared, not copied)."""
        return TabularMDP(
            self.next_state,
            self.prob,
            self.reward,
            gamma,
            self.terminal,
            self.action_names,
            self.action_mask,
        )

    # ----------------------------------------------------------------- Bellman
    def q_values(self, V: ArrayLike) -> NDArray[np.float64]:
        """Q(s, a) = R(s, a) + gamma * sum_k prob[s, a, k] V(next_state[s, a, k]) (eq. 3.9);
        -inf for a masked action."""
        v = np.asarray(V, dtype=np.float64)
        if v.shape != (self.n_states,):
            raise MDPError(f"V must have shape ({self.n_states},), got {v.shape}")
        expected = np.einsum("sak,sak->sa", self.prob, v[self.next_state])
        return self.effective_reward + self.gamma * expected

    def bellman_residual(self, V: ArrayLike) -> float:
        """max_s |max_a Q(s, a) - V(s)|, the sup-norm of T V - V."""
        v = np.asarray(V, dtype=np.float64)
        return float(np.max(np.abs(self.q_values(v).max(axis=1) - v)))

    # ----------------------------------------------------------------- conversions
    @classmethod
    def deterministic(
        cls,
        next_state: ArrayLike,
        reward: ArrayLike,
        gamma: float,
        terminal: ArrayLike | None = None,
        action_names: Sequence[str] | None = None,
        action_mask: ArrayLike | None = None,
    ) -> TabularMDP:
        """A deterministic MDP from an (S, A) successor table (K = 1, probability 1)."""
        ns = np.asarray(next_state)
        if ns.ndim != 2:
            raise MDPError(f"next_state must have shape (S, A), got {ns.shape}")
        term = None if terminal is None else np.asarray(terminal)
        names = tuple(action_names) if action_names else None
        rw = np.asarray(reward, dtype=np.float64)
        mask = None if action_mask is None else np.asarray(action_mask)
        return cls(ns[:, :, None], np.ones((*ns.shape, 1)), rw, gamma, term, names, mask)

    @classmethod
    def from_dense(
        cls,
        P: ArrayLike,
        R: ArrayLike,
        gamma: float,
        terminal: ArrayLike | None = None,
        action_names: Sequence[str] | None = None,
        action_mask: ArrayLike | None = None,
    ) -> TabularMDP:
        """Build from pymdptoolbox's layout: P (A, S, S); R (S, A), (S,) or (A, S, S)."""
        P_arr = np.asarray(P, dtype=np.float64)
        if P_arr.ndim != 3 or P_arr.shape[1] != P_arr.shape[2]:
            raise MDPError(f"P must have shape (A, S, S), got {P_arr.shape}")
        return cls.from_sparse(
            [sp.csr_matrix(P_arr[a]) for a in range(P_arr.shape[0])],
            R,
            gamma,
            terminal,
            action_names,
            action_mask,
        )

    @classmethod
    def from_sparse(
        cls,
        P_list: Sequence[Any],
        R: ArrayLike | Sequence[Any],
        gamma: float,
        terminal: ArrayLike | None = None,
        action_names: Sequence[str] | None = None,
        action_mask: ArrayLike | None = None,
    ) -> TabularMDP:
        """Build from a length-A list of scipy.sparse (S, S) transition matrices.

        R is (S, A), (S,) (the same for every action), or per-transition rewards: an
        (A, S, S) array or a length-A list of (S, S) matrices, reduced to the expected
        reward R(s, a) = sum_s' P_a(s, s') r_a(s, s').
        """
        if len(P_list) == 0:
            raise MDPError("P_list must hold one (S, S) matrix per action, got none")
        # copy: sum_duplicates below works in place and must not touch the caller's matrices
        mats = [sp.csr_matrix(P_a, dtype=np.float64, copy=True) for P_a in P_list]
        n_states = mats[0].shape[0]
        for a, m in enumerate(mats):
            if m.shape != (n_states, n_states):
                raise MDPError(f"P[{a}] must have shape ({n_states}, {n_states}), got {m.shape}")
            m.sum_duplicates()
        reward = _expected_reward(R, mats, n_states)
        n_succ = max(1, max(int(np.diff(m.indptr).max(initial=0)) for m in mats))
        ns = np.zeros((n_states, len(mats), n_succ), dtype=_state_index_dtype(n_states))
        pr = np.zeros((n_states, len(mats), n_succ), dtype=np.float64)
        for a, m in enumerate(mats):
            counts = np.diff(m.indptr)
            rows = np.repeat(np.arange(n_states), counts)
            slot = np.arange(m.nnz) - np.repeat(m.indptr[:-1], counts)
            ns[rows, a, slot] = m.indices
            pr[rows, a, slot] = m.data
            # rows with no entry at all keep probability 0 and are reported by validation
        term = None if terminal is None else np.asarray(terminal)
        mask = None if action_mask is None else np.asarray(action_mask)
        names = tuple(action_names) if action_names else None
        return cls(ns, pr, reward, gamma, term, names, mask)

    def to_sparse(self) -> list[sp.csr_matrix]:
        """The transition matrices as a length-A list of scipy.sparse CSR (S, S) matrices."""
        S, A, K = self.next_state.shape
        rows = np.repeat(np.arange(S), K)
        out = []
        for a in range(A):
            m = sp.csr_matrix(
                (self.prob[:, a, :].ravel(), (rows, self.next_state[:, a, :].ravel())),
                shape=(S, S),
            )
            m.eliminate_zeros()
            out.append(m)
        return out

    def policy_matrix(self, policy: ArrayLike) -> sp.csr_matrix:
        """P_pi as a sparse (S, S) matrix: P_pi(s, s') = T(s, pi(s), s')."""
        pi = np.asarray(policy)
        S = self.n_states
        idx = np.arange(S)
        ns, pr = self.next_state[idx, pi], self.prob[idx, pi]
        rows = np.repeat(idx, self.n_successors)
        m = sp.csr_matrix((pr.ravel(), (rows, ns.ravel())), shape=(S, S))
        m.eliminate_zeros()
        return m

    def check_policy(self, policy: ArrayLike, name: str = "policy") -> NDArray[np.intp]:
        """Validate a deterministic stationary policy: shape (S,), actions in range and
        not masked."""
        pi = np.asarray(policy)
        if pi.shape != (self.n_states,):
            raise MDPError(f"{name} must have shape ({self.n_states},), got {pi.shape}")
        if not np.issubdtype(pi.dtype, np.integer):
            raise MDPError(f"{name} must hold integer actions, got dtype {pi.dtype}")
        bad = (pi < 0) | (pi >= self.n_actions)
        if bad.any():
            s = int(np.argmax(bad))
            raise MDPError(f"{name}[{s}] = {pi[s]} is not an action in [0, {self.n_actions})")
        if self.action_mask is not None:
            masked = ~self.action_mask[np.arange(self.n_states), pi]
            if masked.any():
                s = int(np.argmax(masked))
                raise MDPError(f"{name}[{s}] = {pi[s]} is a masked action of state {s}")
        return pi.astype(np.intp)


def _expected_reward(R: Any, mats: list[sp.csr_matrix], n_states: int) -> NDArray[np.float64]:
    n_actions = len(mats)
    if isinstance(R, list | tuple) and len(R) == n_actions and sp.issparse(R[0]):
        return np.column_stack(
            [
                np.asarray(m.multiply(sp.csr_matrix(r)).sum(axis=1)).ravel()
                for m, r in zip(mats, R, strict=True)
            ]
        )
    r = np.asarray(R, dtype=np.float64)
    if r.shape == (n_states, n_actions):
        return r
    if r.shape == (n_states,):
        return np.repeat(r[:, None], n_actions, axis=1)
    if r.shape == (n_actions, n_states, n_states):
        return np.column_stack(
            [np.asarray(mats[a].multiply(r[a]).sum(axis=1)).ravel() for a in range(n_actions)]
        )
    raise MDPError(
        f"R must have shape (S, A) = ({n_states}, {n_actions}), (S,) or (A, S, S); got {r.shape}"
    )


def _make_absorbing(
    ns: np.ndarray, pr: np.ndarray, rw: np.ndarray, term: NDArray[np.bool_]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    idx = np.flatnonzero(term)
    unit = np.zeros(pr.shape[1:])
    unit[:, 0] = 1.0
    if np.all(ns[idx][:, :, 0] == idx[:, None]) and np.all(pr[idx] == unit) and not np.any(rw[idx]):
        return ns, pr, rw  # already absorbing with zero reward: nothing to copy
    ns, pr, rw = ns.copy(), pr.copy(), rw.copy()
    ns[idx] = idx[:, None, None]
    pr[idx] = 0.0
    pr[idx, :, 0] = 1.0
    rw[idx] = 0.0
    return ns, pr, rw
