"""Step-size and exploration schedules for the model-free learners.

A schedule maps the number ``t`` of real environment steps done so far (and, for
:class:`VisitCount`, the number ``n`` of earlier updates of the state-action pair) to a value:

==================================  ==========================================================
``Constant(value)``                 ``value``
``Linear(start, end, steps)``       ``start + (end - start) * min(t, steps) / steps``
``Exponential(start, end, rate)``   ``max(end, start * rate**t)``
``VisitCount(scale, power)``        ``scale / (1 + n(s, a))**power`` (a step size only)
==================================  ==========================================================

Every schedule is a small frozen dataclass. Inside the numba kernels it travels as a float64
array ``(kind, p0, p1, p2)`` (:meth:`Schedule.encode`) and is evaluated by
:func:`schedule_value`, so the kernels need no Python objects.

:func:`as_schedule` turns a plain float into a :class:`Constant` and checks the range: an
exploration rate epsilon must lie in [0, 1], a step size alpha in (0, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvplan.mdp.model import MDPError

KIND_CONSTANT = 0
KIND_LINEAR = 1
KIND_EXPONENTIAL = 2
KIND_VISIT_COUNT = 3


class Schedule:
    """Base class of the schedules; see the module docstring for the formulas."""

    kind: ClassVar[int]

    def encode(self) -> NDArray[np.float64]:
        """The numba form: float64 array (kind, p0, p1, p2)."""
        raise NotImplementedError

    def at(self, t: int, n: int = 0) -> float:
        """The value after ``t`` real steps, for a pair updated ``n`` times before."""
        return float(_value(self.encode(), float(t), float(n)))

    def bounds(self) -> tuple[float, float]:
        """The smallest and largest value the schedule can take."""
        raise NotImplementedError


def _number(x: Any, what: str) -> float:
    if isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise MDPError(f"{what} must be a number, got {x!r}")
    v = float(x)
    if not math.isfinite(v):
        raise MDPError(f"{what} must be finite, got {v}")
    return v


@dataclass(frozen=True)
class Constant(Schedule):
    """The same value at every step."""

    value: float

    kind: ClassVar[int] = KIND_CONSTANT

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _number(self.value, "Constant value"))

    def encode(self) -> NDArray[np.float64]:
        return np.array([KIND_CONSTANT, self.value, 0.0, 0.0], dtype=np.float64)

    def bounds(self) -> tuple[float, float]:
        return (self.value, self.value)


@dataclass(frozen=True)
class Linear(Schedule):
    """From ``start`` to ``end`` linearly over ``steps`` real steps, then ``end``."""

    start: float
    end: float
    steps: int

    kind: ClassVar[int] = KIND_LINEAR

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _number(self.start, "Linear start"))
        object.__setattr__(self, "end", _number(self.end, "Linear end"))
        if isinstance(self.steps, bool) or not isinstance(self.steps, int | np.integer):
            raise MDPError(f"Linear steps must be an integer >= 1, got {self.steps!r}")
        if self.steps < 1:
            raise MDPError(f"Linear steps must be an integer >= 1, got {self.steps}")
        object.__setattr__(self, "steps", int(self.steps))

    def encode(self) -> NDArray[np.float64]:
        return np.array([KIND_LINEAR, self.start, self.end, self.steps], dtype=np.float64)

    def bounds(self) -> tuple[float, float]:
        return (min(self.start, self.end), max(self.start, self.end))


@dataclass(frozen=True)
class Exponential(Schedule):
    """``max(end, start * rate**t)``: geometric decay from ``start`` down to ``end``."""

    start: float
    end: float
    rate: float

    kind: ClassVar[int] = KIND_EXPONENTIAL

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _number(self.start, "Exponential start"))
        object.__setattr__(self, "end", _number(self.end, "Exponential end"))
        rate = _number(self.rate, "Exponential rate")
        if not (0.0 < rate <= 1.0):
            raise MDPError(f"Exponential rate must be in (0, 1], got {rate}")
        object.__setattr__(self, "rate", rate)

    def encode(self) -> NDArray[np.float64]:
        return np.array([KIND_EXPONENTIAL, self.start, self.end, self.rate], dtype=np.float64)

    def bounds(self) -> tuple[float, float]:
        # the value starts at max(start, end) and never goes below end
        return (min(self.start, self.end), max(self.start, self.end))


@dataclass(frozen=True)
class VisitCount(Schedule):
    """A per state-action step size ``scale / (1 + n(s, a))**power``.

    ``n(s, a)`` counts the earlier updates of the pair, so its first update uses ``scale``.
    With 0.5 < power <= 1 the step sizes satisfy the Robbins-Monro conditions, which is
    what tabular Q-learning needs to converge on a stochastic MDP.
    """

    scale: float = 1.0
    power: float = 0.6

    kind: ClassVar[int] = KIND_VISIT_COUNT

    def __post_init__(self) -> None:
        object.__setattr__(self, "scale", _number(self.scale, "VisitCount scale"))
        power = _number(self.power, "VisitCount power")
        if power <= 0.0:
            raise MDPError(f"VisitCount power must be > 0, got {power}")
        object.__setattr__(self, "power", power)

    def encode(self) -> NDArray[np.float64]:
        return np.array([KIND_VISIT_COUNT, self.scale, self.power, 0.0], dtype=np.float64)

    def bounds(self) -> tuple[float, float]:
        return (0.0, self.scale)  # tends to 0, never reaches it


def as_schedule(x: float | Schedule, name: str, *, allow_zero: bool | None = None) -> Schedule:
    """A :class:`Schedule` from a float (-> :class:`Constant`) or a schedule, range-checked.

    ``name`` is the parameter's name, used in error messages. Values must lie in [0, 1] when
    ``allow_zero`` (the default for names starting with ``"epsilon"``) and in (0, 1] otherwise
    (step sizes: a zero step would learn nothing). :class:`VisitCount` is a per state-action
    step size and is refused for an epsilon.
    """
    if allow_zero is None:
        allow_zero = name.startswith("epsilon")
    if isinstance(x, Schedule):
        sched = x
    elif isinstance(x, bool) or not isinstance(x, int | float | np.integer | np.floating):
        raise MDPError(f"{name} must be a float or a Schedule, got {x!r}")
    else:
        v = float(x)
        if not math.isfinite(v):
            raise MDPError(f"{name} must be finite, got {v}")
        sched = Constant(v)
    if allow_zero and isinstance(sched, VisitCount):
        raise MDPError(
            f"{name} cannot be a VisitCount schedule (a per state-action step size), got {sched!r}"
        )
    lo, hi = sched.bounds()
    if allow_zero:
        ok = 0.0 <= lo and hi <= 1.0
        rng = "[0, 1]"
    else:
        ok = 0.0 < hi <= 1.0 and (lo > 0.0 or isinstance(sched, VisitCount))
        rng = "(0, 1]"
    if not ok:
        shown = sched.value if isinstance(sched, Constant) else sched
        raise MDPError(f"{name} must lie in {rng}, got {shown!r}")
    return sched


@njit(cache=True, inline="always")
def schedule_value(sched: Any, t: float, n: float) -> float:
    """Evaluate an encoded schedule after ``t`` real steps, for a pair updated ``n`` times."""
    kind = sched[0]
    if kind == KIND_CONSTANT:
        return sched[1]
    if kind == KIND_LINEAR:
        steps = sched[3]
        frac = t / steps if t < steps else 1.0
        return sched[1] + (sched[2] - sched[1]) * frac
    if kind == KIND_EXPONENTIAL:
        v = sched[1] * sched[3] ** t
        return v if v > sched[2] else sched[2]
    return sched[1] / (1.0 + n) ** sched[2]


_value = schedule_value
