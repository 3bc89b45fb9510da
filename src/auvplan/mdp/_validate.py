"""A one-pass check that an MDP's arrays are valid, so large models validate quickly.

It only answers "is everything valid?"; when it is not, TabularMDP runs its numpy checks to
find and describe the first problem in the documented order.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def arrays_valid(next_state, prob, reward, n_states, tolerance):  # pragma: no cover - compiled
    S, A, K = next_state.shape
    for s in range(S):
        for a in range(A):
            if not np.isfinite(reward[s, a]):
                return False
            total = 0.0
            for k in range(K):
                j = next_state[s, a, k]
                p = prob[s, a, k]
                if j < 0 or j >= n_states or not np.isfinite(p) or p < 0.0:
                    return False
                total += p
            if abs(total - 1.0) > tolerance:
                return False
    return True
