"""The receding horizon: a long route planned one stretch at a time (``adapter.horizon``).

Planning hierarchically: the coarse level is adapter/search.py's least-cost block path from
the vehicle through every remaining phase's goal, over the whole map (believed currents
priced by their push, blocks known blocked closed); the fine level is the pipeline MDP
(adapter/pipeline.py) on a bounded stretch of that path. With H = ``adapter.horizon`` cells
and f the block edge, the path of phase p is its blocks b_0 .. b_n (n f cells long):

* when the whole rest of the route is at most H cells long, the stretch is the rest of the
  route: every phase in its box around its search path (from the vehicle on, as in
  adapter/budget.py's widening: the part of the vehicle's leg behind it is left out), and
  the plan ends with ``surface``;
* else the phases whose paths end within the first H cells keep their usual boxes, and the
  phase p in which cell H falls, at block b_k (k = max(1, ceil(left / f)), left = H less the
  phases before), gets the box of the cells of b_0 .. b_k (and the vehicle, on its first
  phase) grown by the margin, whose goal is the *waypoint* W: the cell of b_k nearest the
  leg (on the approach: nearest the entrance), or the nearest free cell to it within the
  margin when it is known blocked. Reaching W ends the stretch's model, and pays the
  *exit value* gamma h(p, W) instead of the entrance or completion bonus: h is
  adapter/heuristic.py's bound on the value of the rest of the route from W (the
  energy-weighted map distance to the goals, the inspection reward still ahead and the
  completion bonus, in the reward's units).

The waypoint is the stretch's one exit, so the exit value is the same for every plan of the
stretch: the plan is the best way to W by the mission's own rewards, with the discount's
pull towards arriving earlier that the rest of the route gives. It must be there: without
it, a stretch of a leg would rather track past W to its box's edge and hover there than end
(the progress reward stops at W). With h, ending at W is worth at least as much as any
plan of the stretch that does not end (h counts every cell of progress still ahead, and
the hover's energy is at least the least energy a step that h charges).

The plan ends with ``planAhead``; on reaching it the executive asks for the next stretch,
from wherever the vehicle is. So a
replan costs the stretch's model, about (H + 2 margin) (2 margin + 1)^2 x 4 states along a
straight path, whatever the size of the world.

Completeness is the whole-route planner's: when the stretch's model has no plan (the path
is a coarse one: a block open for the search may hold no way through at full resolution),
the adapter plans the whole route, with adapter/budget.py's widening; and a search that
finds no path proves that no plan exists (adapter/search.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from auvplan.adapter.budget import Region, model_bytes
from auvplan.adapter.heuristic import phase_bound
from auvplan.adapter.pipeline import (
    PhaseBox,
    PipelineRewardSpec,
    SensorLevels,
    _cell,
    _free_near,
    _grown_box,
    phase_boxes,
)
from auvplan.adapter.search import SearchResult
from auvplan.vehicle import EnergyModel
from auvplan.world.grid import Cell, Grid
from auvplan.world.objects import Pipeline
from auvplan.world.occupancy import Occupancy

#: ``horizon: auto``: the stretch length, cells, on a map of at least AUTO_MAP_CELLS cells.
AUTO_HORIZON = 32
#: ``horizon: auto``: the smallest map (cells) planned with the receding horizon, 63^3. Below
#: it (the thesis's 30^3 = 27,000 cells) the whole route is planned every call, as it always
#: was; on a larger map a whole-route replan round a current sweeps 10^5 states and more
#: (120 x 120 x 60 = 864,000 cells: replans median 43-58 ms, p95 0.27-0.33 s, over the
#: targets of 50 ms and 0.2 s; docs/performance.md).
AUTO_MAP_CELLS = 250_000


def horizon_cells(setting: int | str | None, grid: Grid) -> int | None:
    """The horizon H in cells for the mission's ``adapter.horizon`` on `grid`: an int as
    given; ``null``: None (the whole route); ``auto``: AUTO_HORIZON when the map holds at
    least AUTO_MAP_CELLS cells, else None."""
    if setting == "auto":
        return AUTO_HORIZON if grid.n_cells >= AUTO_MAP_CELLS else None
    assert setting is None or isinstance(setting, int)
    return setting


def stretch_boxes(
    grid: Grid,
    pipeline: Pipeline,
    first_phase: int,
    vehicle: Cell,
    margin: int,
    found: SearchResult,
    horizon: int,
    blocked: Occupancy,
    exit_value: Callable[[int, Cell], float],
) -> tuple[list[PhaseBox], bool]:
    """The boxes of the stretch of the module docstring, and whether it was cut at a
    waypoint (False: the whole rest of the route, at most `horizon` cells long, in the
    boxes of its search path). `exit_value(p, W)` is the value paid on reaching the
    waypoint W of phase p."""
    full = phase_boxes(grid, pipeline, first_phase, vehicle, margin, 1, None, found.extra)
    f, left = found.block, horizon
    out: list[PhaseBox] = []
    for box in full:
        path = found.paths[box.phase]
        k = max(1, math.ceil(left / f))
        if k >= len(path) - 1:  # the whole phase lies within the stretch
            out.append(box)
            left -= (len(path) - 1) * f
            continue
        cut = _cut_box(grid, pipeline, box, path[: k + 1], f, vehicle, margin, blocked)
        assert cut.goal is not None
        out.append(replace(cut, exit_value=exit_value(cut.phase, cut.goal)))
        return out, True
    return out, False


def _cut_box(
    grid: Grid,
    pipeline: Pipeline,
    box: PhaseBox,
    path: np.ndarray,
    f: int,
    vehicle: Cell,
    margin: int,
    blocked: Occupancy,
) -> PhaseBox:
    """The box of the phase the stretch ends in: its path's cells to the waypoint's block."""
    top = np.asarray(grid.shape, dtype=np.int64) - 1
    lo_cells, hi_cells = path * f, np.minimum(path * f + f - 1, top)
    pts = [_cell(c) for c in np.concatenate([lo_cells, hi_cells])]
    inside = [vehicle] if box.offset == 0 else []
    lo, hi = _grown_box(grid, pts, margin, inside)
    goal = waypoint(pipeline, box.phase, _cell(lo_cells[-1]), _cell(hi_cells[-1]), margin, blocked)
    return PhaseBox(box.phase, lo, hi, box.offset, goal)


def waypoint(
    pipeline: Pipeline, phase: int, lo: Cell, hi: Cell, margin: int, blocked: Occupancy
) -> Cell:
    """The waypoint W in the block lo..hi (module docstring): its cell nearest the leg of
    `phase` (the entrance on the approach; the lowest index among equals), moved to the
    nearest free cell within `margin` when known blocked."""
    cells = Grid(hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1).all_cells()
    cells = cells + np.asarray(lo, dtype=np.int64)
    if phase == 0:
        dist = np.abs(cells - np.asarray(pipeline.entrance)).sum(axis=1)
    else:
        dist = pipeline.segments[phase - 1].offset(cells)
    return _free_near(_cell(cells[int(np.argmin(dist))]), margin, blocked)


def exit_values(
    pipeline: Pipeline,
    sensor: SensorLevels,
    rewards: PipelineRewardSpec,
    energy: EnergyModel,
    gamma: float,
    K: int,
) -> Callable[[int, Cell], float]:
    """The exit value gamma h(p, W) of the module docstring, as a function of (p, W)."""

    def value(p: int, cell: Cell) -> float:
        w = np.asarray([cell], dtype=np.int64)
        return gamma * float(phase_bound(pipeline, sensor, rewards, energy, gamma, K, p, w)[0])

    return value


def stretch_region(boxes: list[PhaseBox], margin: int, K: int, spec: object, cut: bool) -> Region:
    """The stretch as a planning region, with its memory estimate; `cut`: it ends at a
    waypoint (its plan ends with planAhead), else it is the rest of the route."""
    n_states = boxes[-1].offset + boxes[-1].n_states + 1
    est = model_bytes(n_states, sum(b.n_cells for b in boxes), K, spec)
    return Region(boxes, margin, 1, est, False, horizon="cut" if cut else "rest")
