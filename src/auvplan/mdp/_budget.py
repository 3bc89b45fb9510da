"""Wall-clock limits for the engine's iterative algorithms.

An algorithm given ``time_limit_s`` runs its compiled kernel in *chunks* of work units
(sweeps, backups, improvement steps, learning steps), each chunk warm-started from the
state the last one left, and stops at the first chunk boundary where the limit has passed
or the next chunk (even of one unit) would end after it. The kernels carry their whole
state between calls, so a chunked run that is not stopped computes exactly what one
uninterrupted call computes, bit for bit.

Chunk sizes adapt to the measured cost of a unit: the first chunk is sized at a pessimistic
guess of that cost (``GUESS_S_PER_TERM`` per successor term of a sweep), and each later
one is sized to take at most ``CHUNK_FRACTION`` of the limit and to end before it, keeping
back the time of the work that follows the loop (``tail``: e.g. value iteration's final
Q / policy pass, about two sweeps). So a run overshoots its limit only by the error of that
prediction (the first chunk aside: one unit is always done), and a run that is far from its
limit makes only a few calls more than an unlimited one.

Without a limit (``time_limit_s=None``) the work runs in one call, as it always has.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable
from typing import Any

from auvplan.mdp.model import MDPError

#: Each chunk after the first is sized to take at most this share of the time limit.
CHUNK_FRACTION = 0.02

#: A deliberately pessimistic guess of the cost of one successor term of a sweep (one
#: (s, a, k) of R + gamma p V[s']), to size a first chunk before anything is measured.
GUESS_S_PER_TERM = 10e-9

#: Why an iterative algorithm stopped.
CONVERGED, MAX_ITER, TIME_LIMIT, N_STEPS = "converged", "max_iter", "time_limit", "n_steps"

Work = Callable[[int], tuple[int, bool]]
"""``work(n)`` does up to n units and returns (units done, finished: nothing left to do)."""


def check_time_limit(value: Any, name: str = "time_limit_s") -> float | None:
    """None, or a finite number of seconds >= 0; else MDPError naming the parameter."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise MDPError(f"{name} must be None or a number of seconds >= 0, got {value!r}")
    v = float(value)
    if not (v >= 0.0 and math.isfinite(v)):
        raise MDPError(f"{name} must be None or a finite number of seconds >= 0, got {value!r}")
    return v


class Budget:
    """A deadline ``limit`` seconds after ``start`` (now by default); None: no limit."""

    def __init__(self, limit: float | None, start: float | None = None) -> None:
        self.limit = limit
        self.start = time.perf_counter() if start is None else start
        self.deadline = math.inf if limit is None else self.start + limit

    @property
    def limited(self) -> bool:
        return self.limit is not None

    def expired(self) -> bool:
        return time.perf_counter() >= self.deadline

    def first_chunk(self, guess_s_per_unit: float) -> int:
        """Units for a first chunk: CHUNK_FRACTION of the limit at a guessed cost per unit
        (at least 1), so a short run within a generous limit needs one call only."""
        if self.limit is None or guess_s_per_unit <= 0.0:
            return 1
        return max(1, int(CHUNK_FRACTION * self.limit / guess_s_per_unit))

    def room_for(self, seconds: float) -> bool:
        """Does work of `seconds` still end before the deadline?"""
        return time.perf_counter() + seconds <= self.deadline

    def next_chunk(
        self, seconds_per_unit: float, remaining: int, tail: float = 0.0, tail_s: float = 0.0
    ) -> int:
        """Units for the next chunk: CHUNK_FRACTION of the limit at the measured cost, at
        most ``remaining``, ending before the deadline less the time kept for the work after
        the loop (``tail`` units plus ``tail_s`` seconds); 0 when not even one unit fits
        (then the run stops)."""
        assert self.limit is not None
        per = max(seconds_per_unit, 0.0)
        left = self.deadline - time.perf_counter() - tail * per - tail_s
        if left <= 0.0 or left < per:
            return 0
        if per == 0.0:
            return remaining
        n = int(min(CHUNK_FRACTION * self.limit, left) / per)
        return max(1, min(remaining, n))


def run_chunked(
    work: Work,
    total: int,
    budget: Budget,
    first: int = 1,
    tail: float = 0.0,
    tail_s: float = 0.0,
) -> tuple[int, bool, bool]:
    """Run ``work`` for up to ``total`` units within ``budget``.

    Without a limit: one call ``work(total)``. With one: a first chunk of ``first`` units,
    then chunks sized by :meth:`Budget.next_chunk` (``tail`` units and ``tail_s`` seconds:
    the time to keep for the work after this loop), until the work is finished, ``total``
    units are done, or no further chunk fits before the deadline.
    Returns (units done, finished, stopped by the time limit).
    """
    if not budget.limited:
        done, finished = work(total)
        return done, finished, False
    done, n = 0, max(1, min(first, total))
    while True:
        t = time.perf_counter()
        d, finished = work(n)
        elapsed = time.perf_counter() - t
        done += d
        if finished or done >= total:
            return done, finished, False
        n = budget.next_chunk(elapsed / max(d, 1), total - done, tail, tail_s)
        if n == 0:
            return done, False, True
