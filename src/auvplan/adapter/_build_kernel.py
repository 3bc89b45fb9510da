"""The numba kernel that writes the pipeline MDP's rows (see adapter/pipeline.py).

It computes, for each given box cell, heading and action, the successors (the move, then the
believed current's push), their probabilities, and the expected reward of the module
docstring of adapter/pipeline.py, straight into the MDP's arrays: no temporaries the size of
the MDP, so a 100^3 world builds in the memory of its own arrays.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _progress(
    du: float, level: float, advance: bool, last: bool, top: float, lost: float, completion: float
) -> float:
    if np.isnan(level):
        r = lost
    else:
        r = level * max(du, 0.0)
    r -= top * max(-du, 0.0)
    if last and advance:
        r += completion
    return r


@njit(cache=True)
def write_rows(
    rows,
    nbr,
    move_id,
    new_h,
    push,
    strength,
    done,
    advance_base,
    last,
    offset,
    along,
    level,
    tracking,
    top,
    lost,
    entrance,
    completion,
    e0,
    ek,
    energy_weight,
    next_state,
    prob,
    reward,
):  # pragma: no cover - compiled
    n_h, n_a = move_id.shape
    K = next_state.shape[2]
    for i in range(rows.shape[0]):
        c = rows[i]
        st = strength[c] if K == 2 else 0.0
        for h in range(n_h):
            s = offset + c * n_h + h
            for a in range(n_a):
                nh = new_h[h, a]
                c1 = nbr[c, move_id[h, a]]
                expected = 0.0
                for k in range(K):
                    if k == 0:
                        succ, p = c1, 1.0 - st
                    else:
                        succ, p = nbr[c1, push[c]], st
                    adv = done[succ]
                    if adv:
                        nxt = advance_base[succ] + (0 if last else nh)
                    else:
                        nxt = offset + succ * n_h + nh
                    if tracking:
                        r = _progress(
                            along[succ] - along[c], level[succ], adv, last, top, lost, completion
                        )
                    else:
                        r = entrance if adv else 0.0
                    next_state[s, a, k] = nxt
                    prob[s, a, k] = p
                    expected += p * r
                reward[s, a] = expected - energy_weight * (e0[h, a] + st * ek[push[c], h, a])


@njit(cache=True)
def box_neighbours(cells, own, moves, lo, box_shape, blocked):  # pragma: no cover - compiled
    """(m, len(moves)) box-local index reached from each cell by each unit move; a move out
    of the box (which lies inside the grid), or into a blocked cell, stays at the cell
    (`own`). `blocked` is the box's own occupancy (box_shape), indexed box-locally."""
    bx, by, bz = box_shape
    out = np.empty((cells.shape[0], moves.shape[0]), dtype=np.int64)
    for i in range(cells.shape[0]):
        for d in range(moves.shape[0]):
            rx = cells[i, 0] + moves[d, 0] - lo[0]
            ry = cells[i, 1] + moves[d, 1] - lo[1]
            rz = cells[i, 2] + moves[d, 2] - lo[2]
            ok = 0 <= rx < bx and 0 <= ry < by and 0 <= rz < bz
            if ok and not blocked[rx, ry, rz]:
                out[i, d] = (rx * by + ry) * bz + rz
            else:
                out[i, d] = own[i]
    return out
