"""The memory budget of an adapter call: how big a planning model may grow, and the region
the pipeline MDP is planned in so that it fits.

Before a model is built its memory is estimated from its size alone (no allocation):

    bytes = S * (A * (K * 12 + 8)         the MDP: next_state int32, prob float64, reward
                 + solver(algorithm, K))  what the solver allocates per state
          + cells * BYTES_PER_CELL        the box tables and the box's world-model facts
          + learner buffers               Dyna-Q's model of real steps

with S states, A = 7 actions and K successors (1 in still water, 2 with a believed
current). The figures are upper bounds of the peak resident memory the build and solve
add, measured with ``resource.getrusage`` on the pipeline MDP (1.7 M states; policy
iteration at 125 k - 343 k states): the estimate is 1.3 - 2 times the measured growth
(see docs/performance.md).

If the estimate exceeds ``adapter.memory_limit_mb``, :func:`planning_region` tries smaller
regions, in this order, and takes the first that fits:

1. the configured region: ``adapter.planning_margin`` (None: the whole grid), one approach box;
2. at the same margin, the approach as a corridor of 2, 4, 8, ... boxes along the straight
   line from the vehicle to the entrance (see adapter/pipeline.py), down to boxes about a
   margin long;
3. the same with the margin halved, down to the sensor's view + 1 (the least that keeps
   every cell the sensor sees the pipeline from inside the legs' boxes).

When even the smallest region does not fit, the adapter refuses, naming the settings.

**Widening** (completeness). A region is a choice made for speed, so a region whose model
has no plan to the pipeline's end proves nothing about the world model. The adapter then
widens it (:func:`widening_regions`), solving again in each wider region that fits
``adapter.memory_limit_mb`` and the time left of ``adapter.time_budget_s``, until a plan
is found:

1. the coarse search's path (adapter/search.py) joins every phase's box, at the margin used;
2. the same with the margin doubled, again and again;
3. the whole grid (``margin = None``).

The coarse search also proves when *no* plan exists (no path of free cells to a phase's
goal); then the adapter says so at once. Otherwise it reports no plan only after the whole
grid had none, or names the memory limit or the time budget that stopped the widening. The
region that gave the plan is kept for the next replans of the same phase, so the cached
model is patched there instead of widened again.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

from auvplan.adapter.pipeline import PhaseBox, SensorLevels, effective_margin, phase_boxes
from auvplan.world.grid import N_ACTIONS, Cell, Grid, chebyshev
from auvplan.world.objects import Pipeline
from auvplan.world.occupancy import Occupancy

MB = 1 << 20

#: Box tables (cells, neighbours, leg geometry, completion, successor bases) and the box's
#: facts (occupancy, believed current), with the transient arrays of their construction.
BYTES_PER_CELL = 200

#: What each solver allocates per state and per (action x successor) pair on top of the
#: MDP (values, Q, policy; a policy's sparse matrix and its LU factors; predecessor lists).
SOLVER_BYTES: dict[str, tuple[int, int]] = {
    "value_iteration": (64, 8),
    "gauss_seidel": (64, 8),
    "prioritized_sweeping": (96, 24),
    "policy_iteration": (1400, 32),
    "q_learning": (48, 8),
    "dyna_q": (48, 8),
}

#: Dyna-Q's real steps per second, at most (to bound its model buffer within the time
#: budget; the buffer grows by doubling, hence the factor 2 below).
DYNA_STEPS_PER_S = 5_000_000
DYNA_BYTES_PER_STEP = 12


def model_bytes(n_states: int, n_cells: int, K: int, spec: Any) -> int:
    """The estimated peak memory of building and solving a model of `n_states` states over
    `n_cells` box cells with K successors, with the adapter settings `spec`."""
    per_state, per_pair = SOLVER_BYTES.get(spec.algorithm, SOLVER_BYTES["policy_iteration"])
    pairs = N_ACTIONS * K
    est = n_states * (N_ACTIONS * (K * 12 + 8) + per_state + pairs * per_pair)
    est += n_cells * BYTES_PER_CELL
    if spec.algorithm == "dyna_q":
        steps = min(spec.learning_steps, int(DYNA_STEPS_PER_S * spec.time_budget_s))
        est += 2 * steps * DYNA_BYTES_PER_STEP
    return int(est)


@dataclass(frozen=True)
class Region:
    """A planning region: its boxes, the margin and number of approach boxes it was made
    with, and the estimated bytes of its model."""

    boxes: list[PhaseBox]
    margin: int | None
    pieces: int
    bytes: int
    shrunk: bool
    widened: bool = False
    #: a receding horizon's stretch (adapter/horizon.py): "cut" (it ends at a waypoint),
    #: "rest" (the rest of the route, in its search path's boxes), "" (none)
    horizon: str = ""

    @property
    def ahead(self) -> bool:
        """Does the region end at a waypoint, so that its plan ends with planAhead?"""
        return self.horizon == "cut"

    @property
    def n_states(self) -> int:
        return self.boxes[-1].offset + self.boxes[-1].n_states + 1

    def describe(self) -> str:
        """ "" for the configured region, else what was made smaller or wider, or the
        stretch of a receding horizon."""
        if self.horizon:
            to = f"stretch to {self.boxes[-1].goal}" if self.ahead else "rest of the route"
            return f"horizon: {to}, margin {self.margin} ({self.n_states} states)"
        if not (self.shrunk or self.widened):
            return ""
        margin = "the whole grid" if self.margin is None else f"margin {self.margin}"
        corridor = f", approach corridor of {self.pieces} boxes" if self.pieces > 1 else ""
        how = "widened: search path, " if self.widened and self.margin is not None else ""
        how = "widened: " if self.widened and self.margin is None else how
        return f"{how}{margin}{corridor} ({self.n_states} states, ~{self.bytes / MB:.0f} MB)"


def _margins(configured: int | None, smallest: int, grid: Grid) -> list[int | None]:
    """The configured margin, then halvings down to the smallest one allowed."""
    out: list[int | None] = [configured]
    m = max(grid.shape) if configured is None else configured
    while m // 2 > smallest:
        m //= 2
        out.append(m)
    if smallest not in out:
        out.append(smallest)
    return out


def _pieces(margin: int | None, first_phase: int, vehicle: Cell, entrance: Cell) -> list[int]:
    """1, 2, 4, ... approach boxes, while a box spans about a margin of the line or more."""
    if margin is None or first_phase > 0:
        return [1]
    most = max(1, chebyshev(vehicle, entrance) // max(margin, 1))
    out, n = [1], 2
    while n <= most:
        out.append(n)
        n *= 2
    return out


def candidate_regions(
    grid: Grid,
    pipeline: Pipeline,
    first_phase: int,
    vehicle: Cell,
    sensor: SensorLevels,
    blocked: Occupancy,
    K: int,
    spec: Any,
) -> Iterator[Region]:
    """The regions of the module docstring's ladder, largest first, with their estimates."""
    configured = effective_margin(spec.planning_margin, sensor)
    for margin in _margins(configured, sensor.view + 1, grid):
        for pieces in _pieces(margin, first_phase, vehicle, pipeline.entrance):
            boxes = phase_boxes(grid, pipeline, first_phase, vehicle, margin, pieces, blocked)
            n_states = boxes[-1].offset + boxes[-1].n_states + 1
            n_cells = sum(b.n_cells for b in boxes)
            est = model_bytes(n_states, n_cells, K, spec)
            shrunk = margin != configured or pieces > 1
            yield Region(boxes, margin, pieces, est, shrunk)


def planning_region(
    grid: Grid,
    pipeline: Pipeline,
    first_phase: int,
    vehicle: Cell,
    sensor: SensorLevels,
    blocked: Occupancy,
    K: int,
    spec: Any,
) -> tuple[Region | None, str]:
    """The first region of the ladder whose model fits ``spec.memory_limit_mb``, or None
    and the reason (naming the settings to change) when even the smallest does not."""
    limit = spec.memory_limit_mb * MB
    last: Region | None = None
    for region in candidate_regions(grid, pipeline, first_phase, vehicle, sensor, blocked, K, spec):
        if region.bytes <= limit:
            return region, ""
        last = region
    assert last is not None
    reason = (
        f"the planning model would need about {last.bytes / MB:.0f} MB even in the smallest "
        f"planning region ({last.n_states} states: margin {last.margin}, the least the "
        f"sensor allows, and {last.pieces} approach boxes), more than "
        f"adapter.memory_limit_mb = {spec.memory_limit_mb:g}; raise adapter.memory_limit_mb "
        "(adapter.planning_margin cannot shrink it further) or choose a lighter "
        "adapter.algorithm"
    )
    return None, reason


def region_of(boxes: list[PhaseBox], margin: int | None, K: int, spec: Any) -> Region:
    """A widened region (see the module docstring) of these boxes, with its estimate."""
    n_states = boxes[-1].offset + boxes[-1].n_states + 1
    est = model_bytes(n_states, sum(b.n_cells for b in boxes), K, spec)
    return Region(boxes, margin, 1, est, False, widened=True)


def widening_regions(
    grid: Grid,
    pipeline: Pipeline,
    first_phase: int,
    vehicle: Cell,
    K: int,
    spec: Any,
    margin: int | None,
    extra: dict[int, list[Cell]],
) -> Iterator[Region]:
    """The widening ladder of the module docstring from `margin` (the margin of the region
    that had no plan): the search path's cells `extra` at that margin, then doubled margins
    while a box can still grow, then the whole grid; largest last."""
    if margin is None:
        return
    m = margin
    while m < max(grid.shape):
        boxes = phase_boxes(grid, pipeline, first_phase, vehicle, m, 1, None, extra)
        yield region_of(boxes, m, K, spec)
        m *= 2
    boxes = phase_boxes(grid, pipeline, first_phase, vehicle, None)
    yield region_of(boxes, None, K, spec)
