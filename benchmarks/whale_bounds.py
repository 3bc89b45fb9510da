"""Whale tracking on a belief: the tracker's losses beside what its belief allows.

    python -m benchmarks.whale_bounds [--seeds N] [--first S] [--levels 100,75,50,25]

For each perception level (the `whale-pXX-belief` scenarios) and seeds S .. S+N-1, four
trackers share the world model's particle filter (`Mission.new_whale_belief`, the run's
seed), the camera (`Camera.perceive`, one Bernoulli draw a step in view, from
`default_rng(seed)`) and the mission's whale; a run is lost when the belief's RMS spread
exceeds `belief.spread_limit` before `follow_steps` steps have passed since the first
sighting (the tracker's rule):

- `tracker`: the simulator (`auvplan run`): the vehicle moves a cell or turns a quarter a
  step, as followTarget plans it on the belief;
- `truth`: before the first sighting the vehicle holds its start pose, as waitForTarget
  does; after it, it is placed each step BACK cells behind the true whale on its course,
  facing along it: the filter sees the whale whenever the camera can, so its losses are
  the filter's own (its motion model and the give-up rule), whatever the planner;
- `mean`: placed BACK cells behind the belief's mean (moved a step by its mean velocity),
  facing the mean velocity's horizontal axis: certainty-equivalent following, with
  perfect control;
- `look`: placed at the pose (a cell within REACH cells of the predicted mean at its depth,
  any heading) that sees the most belief mass a step on, sum_i w_i [round(p_i + v_i) in
  view]: the greedy search a planner with perfect control could do on the belief.

`mean` and `look` bound what planning on this belief can achieve without the vehicle's
dynamics; `truth` bounds the filter. Placed poses are clipped into the mission area.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import WhaleMission
from auvplan.sim.runner import run_mission
from auvplan.world.frames import heading_of_yaw
from auvplan.world.grid import HEADING_VECTORS, N_HEADINGS, Cell
from auvplan.world.model import WorldModel
from auvplan.world.whale_belief import WhaleBelief

BACK = 3  # cells behind the whale (or the mean) that `truth` and `mean` place the vehicle
REACH = 6  # cells around the predicted mean that `look` searches
Pose = tuple[Cell, int]


@dataclass(frozen=True)
class Outcome:
    lost: bool
    followed: int  # steps since the first sighting, until lost or follow_steps


def _heading_along(v: np.ndarray, default: int) -> int:
    """The heading nearest the horizontal direction of `v` (`default` for none)."""
    if float(np.hypot(v[0], v[1])) < 1e-9:
        return default
    return int(heading_of_yaw(float(np.arctan2(v[1], v[0]))))


def _behind(point: np.ndarray, heading: int) -> Cell:
    c = np.rint(point - BACK * HEADING_VECTORS[heading]).astype(int)
    return (int(c[0]), int(c[1]), int(c[2]))


def place_truth(mission: Mission, belief: WhaleBelief, step: int, pose: Pose) -> Pose:
    """BACK cells behind the true whale at `step`, facing its course (two steps ahead)."""
    assert mission.whale is not None
    here = np.asarray(mission.whale.position(step), dtype=float)
    ahead = np.asarray(mission.whale.position(step + 2), dtype=float)
    heading = _heading_along(ahead - here, pose[1])
    return _behind(here, heading), heading


def place_mean(mission: Mission, belief: WhaleBelief, step: int, pose: Pose) -> Pose:
    """BACK cells behind the belief's mean a step on, facing its mean velocity."""
    v = belief.mean_velocity
    heading = _heading_along(v, pose[1])
    return _behind(belief.mean + v, heading), heading


def place_look(mission: Mission, belief: WhaleBelief, step: int, pose: Pose) -> Pose:
    """The pose near the predicted mean that sees the most belief mass a step on."""
    assert mission.camera is not None
    whales = belief.cells_at(1)
    centre = np.rint(belief.mean + belief.mean_velocity).astype(np.int64)
    g = np.arange(-REACH, REACH + 1)
    dx, dy = np.meshgrid(g, g, indexing="ij")
    cells = centre + np.stack([dx.ravel(), dy.ravel(), np.zeros(dx.size, int)], axis=1)
    offsets = whales[None, :, :] - cells[:, None, :]  # (cells, n, 3)
    mass = np.stack(
        [mission.camera.sees(offsets, h) @ belief.w for h in range(N_HEADINGS)], axis=1
    )  # (cells, headings)
    i, h = np.unravel_index(int(np.argmax(mass)), mass.shape)
    c = cells[i]
    return (int(c[0]), int(c[1]), int(c[2])), int(h)


PLACEMENTS: dict[str, Callable[[Mission, WhaleBelief, int, Pose], Pose]] = {
    "truth": place_truth,
    "mean": place_mean,
    "look": place_look,
}


def _inside(mission: Mission, cell: Cell) -> Cell:
    m = mission.spec.mission
    assert isinstance(m, WhaleMission)
    c = np.clip(np.asarray(cell), np.asarray(m.area.lo), np.asarray(m.area.hi))
    return (int(c[0]), int(c[1]), int(c[2]))


def placed_run(mission: Mission, seed: int, placement: str) -> Outcome:
    """One run of a placed tracker (module docstring)."""
    m = mission.spec.mission
    assert isinstance(m, WhaleMission) and mission.camera is not None
    assert mission.whale is not None
    place = PLACEMENTS[placement]
    model: WorldModel = mission.new_world_model(seed)
    belief = model.whale_belief
    assert belief is not None
    rng = np.random.default_rng(seed)
    pose: Pose = (mission.spec.world.start, mission.new_vehicle().heading)
    followed = 0
    for step in range(mission.spec.max_steps):
        whale = mission.whale.position(step)
        seen = mission.camera.perceive(pose[0], pose[1], whale, rng)
        model.observe_whale(mission.camera, pose[0], pose[1], whale if seen else None, step)
        if not belief.started:
            continue
        followed += 1
        if belief.spread > m.belief.spread_limit:
            return Outcome(True, followed)
        if followed >= m.follow_steps:
            return Outcome(False, followed)
        cell, heading = place(mission, belief, step + 1, pose)
        pose = (_inside(mission, cell), heading)
    return Outcome(False, followed)


def tracker_run(mission: Mission, seed: int) -> Outcome:
    """The simulator's run of the belief tracker (`auvplan run FILE --seed S`)."""
    log = run_mission(mission, seed=seed)
    w = log.to_dict()
    follow = [r for r in w["step_records"] if str(r["primitive"]).startswith("followTarget")]
    return Outcome(w["track_lost_step"] is not None, len(follow))


def level_row(level: int, seeds: range) -> dict[str, tuple[int, float]]:
    """{tracker: (runs lost, mean steps followed)} at one perception level."""
    mission = load_mission(f"whale-p{level}-belief")
    runs: dict[str, list[Outcome]] = {"tracker": [tracker_run(mission, s) for s in seeds]}
    for name in PLACEMENTS:
        runs[name] = [placed_run(mission, s, name) for s in seeds]
    return {
        k: (sum(o.lost for o in v), float(np.mean([o.followed for o in v])))
        for k, v in runs.items()
    }


LEVELS = (100, 75, 50, 25)


def levels_arg(text: str) -> list[int]:
    """`--levels`: perception levels in per cent, comma-separated, of those bundled."""
    try:
        levels = [int(x) for x in text.split(",")]
    except ValueError:
        levels = []
    if not levels or any(v not in LEVELS for v in levels):
        raise argparse.ArgumentTypeError(
            f"{text!r}: give per cent levels among {','.join(map(str, LEVELS))}, e.g. 50,25"
        )
    return levels


def count_arg(least: int) -> Callable[[str], int]:
    """An int option of at least `least`."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = least - 1
        if value < least:
            raise argparse.ArgumentTypeError(f"{text!r}: give an integer >= {least}")
        return value

    return parse


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.whale_bounds")
    ap.add_argument("--seeds", type=count_arg(1), default=50)
    ap.add_argument("--first", type=count_arg(0), default=0)
    ap.add_argument("--levels", type=levels_arg, default=list(LEVELS))
    args = ap.parse_args(argv)
    seeds = range(args.first, args.first + args.seeds)
    names = ["tracker", *PLACEMENTS]
    print(f"seeds {seeds.start}..{seeds.stop - 1}: lost runs (mean steps followed)")
    print("perception | " + " | ".join(names))
    for level in args.levels:
        row = level_row(level, seeds)
        cells = [f"{row[k][0]}/{len(seeds)} ({row[k][1]:.1f})" for k in names]
        print(f"{level} % | " + " | ".join(cells), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
