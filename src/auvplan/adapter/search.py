"""The coarse search that chooses where the pipeline MDP is planned when its local region
has no solution (the hierarchical step of adapter/budget.py's widening).

The map is cut into blocks of f x f x f cells (f = 1 up to ``COARSE_CELLS`` cells, else the
smallest f that brings the block grid under it). A block is *open* unless every cell in it
is known blocked, and carries the strongest believed current of its cells (direction and
strength). A* runs on the 6-connected block grid from the vehicle's block through every
remaining phase's goal in turn (the entrance; then the block box of the cells that complete
each leg: within the sensor's view of the leg's end, at or past it), with the cost of a
move out of a block b along unit move m

    c(b, m) = 1                          outside a current, or with it
            = 1 / max(1 - strength, 1e-3)  against it or across it (a full counter-flow:
                                           ~1000 moves)

in block moves: inside a current of strength p every step is pushed one cell along the flow
with probability p, so a move across it drifts p cells downstream on average, which cost
p / (1 - p) moves against the flow to win back: 1 + p / (1 - p) = 1 / (1 - p), the price of
a move against it (pricing a crossing at 1 + p / 2 led the receding horizon's stretches
through walls of believed counter-flow, probe after probe). The heuristic is the L1
distance in blocks to the goal box (consistent,
since every move costs at least 1), so A* returns a least-cost block path.

Three uses:

* **Region.** The cells of each phase's block path join that phase's planning box
  (adapter/pipeline.py ``phase_boxes``'s ``extra``), so the way round a current or an
  obstacle is inside the model even when it lies far outside the margin.
* **Proof that no plan exists.** Every cell of a path the vehicle can take is free, so its
  block is open, and consecutive cells lie in the same block or in 6-adjacent ones: a path
  of cells gives a path of open blocks. So when A* finds no open-block path to a goal,
  there is no path of free cells either, and no plan in the world model can reach the
  pipeline's end (currents only add pushes to free cells). The search reports this, and
  the adapter says so without solving the whole map.
* **A region without a way.** :func:`reaches` checks, before a region's model is solved,
  that its `done` state can be reached from the vehicle's state at all.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import NDArray

from auvplan.world.grid import Cell, Grid
from auvplan.world.model import WorldModel
from auvplan.world.objects import Pipeline

#: The block grid's size at most (cells of the block grid), which bounds the search's
#: memory (about 14 bytes a block) and time.
COARSE_CELLS = 125_000

#: Unit moves of the block grid (index = move id), as adapter/pipeline.py's first six.
MOVES = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, -1], [0, 0, 1]], dtype=np.int64
)
NONE = 6  # no current


def block_size(grid: Grid) -> int:
    """The block edge f: 1 while the grid has at most COARSE_CELLS cells, else the least f
    with ceil(nx/f) ceil(ny/f) ceil(nz/f) <= COARSE_CELLS."""
    f = 1
    while math.prod(-(-n // f) for n in grid.shape) > COARSE_CELLS:
        f += 1
    return f


@dataclass(frozen=True)
class SearchResult:
    """Per remaining phase, the cells (fine coordinates: the blocks' corner cells, lo and
    hi) its block path covers, and the path itself (``paths``: its blocks in order, from
    the block where the phase begins); or ``unreachable`` = the phase whose goal no
    open-block path reaches (then no plan exists)."""

    extra: dict[int, list[Cell]]
    unreachable: int | None
    block: int
    expanded: int
    paths: dict[int, NDArray[np.int64]] = field(default_factory=dict)


def goal_box(grid: Grid, pipeline: Pipeline, phase: int, view: int) -> tuple[Cell, Cell]:
    """The inclusive cell box that completes `phase` (adapter/pipeline.py ``leg_done``):
    the entrance; or, for leg j, the cells within Chebyshev `view` of its end whose
    projection on the leg is at or past the end (an axis-aligned leg: a box)."""
    if phase == 0:
        return pipeline.entrance, pipeline.entrance
    seg = pipeline.segments[phase - 1]
    end = np.asarray(seg.end, dtype=np.int64)
    lo = np.maximum(end - view, 0)
    hi = np.minimum(end + view, np.asarray(grid.shape) - 1)
    d = np.asarray(seg.direction, dtype=np.int64)
    ax = int(np.flatnonzero(d)[0])
    if d[ax] > 0:
        lo[ax] = end[ax]
    else:
        hi[ax] = end[ax]
    return (int(lo[0]), int(lo[1]), int(lo[2])), (int(hi[0]), int(hi[1]), int(hi[2]))


#: The last open-block grid: (occupancy object, its count of blocked cells, f) -> open.
_OPEN_CACHE: dict[str, tuple[tuple[int, int, int], NDArray[np.bool_]]] = {}


def _open_blocks(grid: Grid, model: WorldModel, f: int) -> NDArray[np.bool_]:
    """Which blocks are open (not every cell known blocked), a fresh array. The last one
    is kept, keyed on the occupancy object and its count of blocked cells: the world
    model's occupancy only grows (cells are added, never freed), so an unchanged count is
    an unchanged map, and a replan does not reduce the whole grid again."""
    key = (id(model.blocked), len(model.blocked), f)
    kept = _OPEN_CACHE.get("last")
    if kept is not None and kept[0] == key:
        return kept[1].copy()
    shape = tuple(-(-n // f) for n in grid.shape)
    blocked = model.blocked.box((0, 0, 0), (grid.nx - 1, grid.ny - 1, grid.nz - 1))
    if f == 1:
        open_ = np.logical_not(blocked)
    else:
        pad = [(0, s * f - n) for s, n in zip(shape, grid.shape, strict=True)]
        full = np.pad(blocked, pad, constant_values=True)
        every = full.reshape(shape[0], f, shape[1], f, shape[2], f).all(axis=(1, 3, 5))
        open_ = np.logical_not(every)
    _OPEN_CACHE["last"] = (key, open_)
    return open_.copy()


def _blocks(
    grid: Grid, model: WorldModel, f: int
) -> tuple[NDArray[np.bool_], NDArray[np.int8], NDArray[np.float32]]:
    """(open, current move id, current strength) of every block."""
    shape = tuple(-(-n // f) for n in grid.shape)
    open_ = _open_blocks(grid, model, f)
    cur = np.full(shape, NONE, dtype=np.int8)
    strength = np.zeros(shape, dtype=np.float32)
    for c in model.currents:
        if not c.cells:
            continue
        cells, values = c.field()
        mid = int(np.flatnonzero((MOVES == np.asarray(c.direction)).all(axis=1))[0])
        b = cells // f
        order = np.argsort(values, kind="stable")  # the strongest written last
        b, v = b[order], values[order]
        cur[b[:, 0], b[:, 1], b[:, 2]] = mid
        strength[b[:, 0], b[:, 1], b[:, 2]] = np.maximum(strength[b[:, 0], b[:, 1], b[:, 2]], v)
    return np.ascontiguousarray(open_), cur, strength


def search_path(
    grid: Grid,
    model: WorldModel,
    pipeline: Pipeline,
    first_phase: int,
    vehicle: Cell,
    view: int,
) -> SearchResult:
    """The block paths of the module docstring, phase after phase from the vehicle."""
    f = block_size(grid)
    open_, cur, strength = _blocks(grid, model, f)
    start = np.asarray(vehicle, dtype=np.int64) // f
    open_[start[0], start[1], start[2]] = True  # the vehicle's own block is open
    extra: dict[int, list[Cell]] = {}
    paths: dict[int, NDArray[np.int64]] = {}
    expanded = 0
    top = np.asarray(grid.shape, dtype=np.int64) - 1
    for p in range(first_phase, len(pipeline.segments) + 1):
        lo, hi = goal_box(grid, pipeline, p, view)
        glo, ghi = np.asarray(lo) // f, np.asarray(hi) // f
        glo, ghi = glo.astype(np.int64), ghi.astype(np.int64)
        path, n = _astar(open_, cur, strength, start, glo, ghi, *_scratch(open_.size))
        expanded += int(n)
        if path.shape[0] == 0:
            return SearchResult(extra, p, f, expanded, paths)
        cells_lo = path * f
        cells_hi = np.minimum(path * f + f - 1, top)
        both = cells_lo if f == 1 else np.concatenate([cells_lo, cells_hi])
        extra[p] = [(int(a), int(b), int(c)) for a, b, c in both]
        paths[p] = path
        start = path[-1]
    return SearchResult(extra, None, f, expanded, paths)


#: The search's per-block arrays, kept between calls: (g, parent, stamp, generation).
_SCRATCH: dict[str, tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], int]] = {}


def _scratch(n: int) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.int64], int]:
    """The A* arrays for `n` blocks and a fresh generation: a block's g and parent hold for
    this search only where its stamp is the generation (2 g + 1: seen, 2 g + 2: closed), so
    a search initialises nothing the size of the block grid."""
    kept = _SCRATCH.get("last")
    if kept is None or kept[0].size != n:
        kept = (np.empty(n), np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.int64), 0)
    g, parent, stamp, gen = kept
    _SCRATCH["last"] = (g, parent, stamp, gen + 1)
    return g, parent, stamp, gen + 1


@njit(cache=True)
def _cost(cur: int, strength: float, m: int) -> float:
    if cur == 6:
        return 1.0
    if m == cur:
        return 1.0
    if (m // 2) == (cur // 2):  # the opposite move: against the flow
        return 1.0 / max(1.0 - strength, 1e-3)
    return 1.0 / max(1.0 - strength, 1e-3)  # across: the drift won back against it


@njit(cache=True)
def _gap(v: int, lo: int, hi: int) -> int:  # pragma: no cover - compiled
    return lo - v if v < lo else (v - hi if v > hi else 0)


@njit(cache=True)
def _h(x: int, y: int, z: int, glo, ghi) -> float:  # pragma: no cover - compiled
    return float(_gap(x, glo[0], ghi[0]) + _gap(y, glo[1], ghi[1]) + _gap(z, glo[2], ghi[2]))


@njit(cache=True)
def _astar(open_, cur, strength, start, glo, ghi, g, parent, stamp, gen):  # pragma: no cover
    """A* on the block grid from `start` to any block of the box glo..ghi; returns the
    path's blocks (n, 3), empty when none is reachable, and the blocks expanded. `g`,
    `parent`, `stamp`: scratch arrays (see _scratch), valid where stamp >= 2 gen + 1."""
    nx, ny, nz = open_.shape
    seen, done = 2 * gen + 1, 2 * gen + 2
    s = (start[0] * ny + start[1]) * nz + start[2]
    g[s] = 0.0
    parent[s] = -1
    stamp[s] = seen
    heap = [(_h(start[0], start[1], start[2], glo, ghi), s)]
    expanded = 0
    goal = -1
    while len(heap) > 0:
        _, u = heapq.heappop(heap)
        if stamp[u] == done:
            continue
        stamp[u] = done
        expanded += 1
        x, yz = divmod(u, ny * nz)
        y, z = divmod(yz, nz)
        if glo[0] <= x <= ghi[0] and glo[1] <= y <= ghi[1] and glo[2] <= z <= ghi[2]:
            goal = u
            break
        c = cur[x, y, z]
        st = strength[x, y, z]
        for m in range(6):
            dx, dy, dz = 0, 0, 0
            if m == 0:
                dx = 1
            elif m == 1:
                dx = -1
            elif m == 2:
                dy = 1
            elif m == 3:
                dy = -1
            elif m == 4:
                dz = -1
            else:
                dz = 1
            a, b, e = x + dx, y + dy, z + dz
            if a < 0 or a >= nx or b < 0 or b >= ny or e < 0 or e >= nz:
                continue
            if not open_[a, b, e]:
                continue
            v = (a * ny + b) * nz + e
            if stamp[v] == done:
                continue
            nd = g[u] + _cost(c, st, m)
            if stamp[v] != seen or nd < g[v]:
                stamp[v] = seen
                g[v] = nd
                parent[v] = u
                heapq.heappush(heap, (nd + _h(a, b, e, glo, ghi), v))
    if goal < 0:
        return np.empty((0, 3), dtype=np.int64), expanded
    length = 0
    v = goal
    while v >= 0:
        length += 1
        v = parent[v]
    out = np.empty((length, 3), dtype=np.int64)
    v = goal
    i = length - 1
    while v >= 0:
        x, yz = divmod(v, ny * nz)
        y, z = divmod(yz, nz)
        out[i, 0], out[i, 1], out[i, 2] = x, y, z
        i -= 1
        v = parent[v]
    return out, expanded


def reaches(mdp: Any, start: int, goal: int) -> bool:
    """Can `goal` be reached from `start` in the MDP at all, by some actions and some
    outcomes of positive probability? If not, no policy reaches it and the model has no
    plan: the adapter widens the region without solving it (a solve of a model with no
    plan is the slowest kind: with gamma near 1 its values converge at rate gamma)."""
    return bool(_reaches(mdp.next_state, mdp.prob, int(start), int(goal)))


@njit(cache=True)
def _reaches(ns, pr, start, goal):  # pragma: no cover - compiled
    """Breadth-first search over the successors of positive probability, to `goal`."""
    S, A, K = ns.shape
    seen = np.zeros(S, dtype=np.bool_)
    queue = np.empty(S, dtype=np.int64)
    queue[0] = start
    seen[start] = True
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        if s == goal:
            return True
        for a in range(A):
            for k in range(K):
                if pr[s, a, k] > 0.0:
                    t = ns[s, a, k]
                    if not seen[t]:
                        seen[t] = True
                        queue[tail] = t
                        tail += 1
    return False
