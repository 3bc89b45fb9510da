"""Random valid missions and the safety invariants every run of one must keep.

`random_mission(seed)` draws a mission file (as data) with a random world size, pipeline or
whale path, charted and appearing obstacles, currents there from the start and appearing
later, sensor failures, battery drops and adapter settings, valid for the schema.
`violations(log)` checks one run's JSON log, and nothing else, against the safety claims of
docs/reliability.md:

- the vehicle is never in a blocked cell of the ground truth, nor outside the grid, and
  never moves itself out of the mission area while it waits for or follows the whale;
- the battery is never negative and never rises;
- every move is the action's (from the heading before it), refused only by the grid's edge,
  an obstacle (then `contact`) or the whale, plus at most one push along the current that
  covers the cell the step started in;
- every run ends at the surface, unless the battery is dead or the ground truth holds no
  way up from where it ended;
- a completed pipeline run reached the pipeline's end.

Run it at scale (the figures of docs/reliability.md):

    .venv/bin/python tests/random_worlds.py --missions 1000 --seed 0
    .venv/bin/python tests/random_worlds.py --missions 1000 --seed 0 --tracker belief

(`--tracker belief`: the whale missions, about a quarter, tracked on the belief.)
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
import time
from collections.abc import Iterable
from typing import Any

import numpy as np

from auvplan.mission.mission import Mission
from auvplan.mission.schema import MissionError, parse_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from auvplan.world.grid import ACTION_NAMES, HEADING_NAMES, action_effect

Cell = tuple[int, int, int]
DIRECTIONS = ["+x", "-x", "+y", "-y", "up", "down"]
WHALE_PRIMITIVES = ("followTarget", "waitForTarget")
ALGORITHMS = ["value_iteration", "value_iteration", "gauss_seidel", "prioritized_sweeping"]


# ---------------------------------------------------------------------- generation
def _box(rng: np.random.Generator, size: Cell, max_side: int) -> dict[str, list[int]]:
    lo = [int(rng.integers(0, size[i])) for i in range(3)]
    hi = [min(size[i] - 1, lo[i] + int(rng.integers(0, max_side))) for i in range(3)]
    return {"lo": lo, "hi": hi}


def _pipeline(rng: np.random.Generator, size: Cell) -> list[list[int]]:
    z = int(rng.integers(size[2] // 2, size[2]))
    pt = [int(rng.integers(1, size[0] - 1)), int(rng.integers(1, size[1] - 1)), z]
    points = [pt]
    for _ in range(int(rng.integers(1, 4))):
        axis = int(rng.integers(0, 2))
        nxt = list(points[-1])
        choices = [v for v in range(1, size[axis] - 1) if v != nxt[axis]]
        nxt[axis] = int(rng.choice(choices))
        points.append(nxt)
    return points


def _events(rng: np.random.Generator, size: Cell, max_steps: int, battery: float) -> list[Any]:
    events: list[dict[str, Any]] = []
    for _ in range(int(rng.integers(0, 5))):
        when = {"at_step": int(rng.integers(0, max_steps))}
        kind = rng.choice(["obstacle", "current", "camera", "sonar", "battery"])
        if kind == "obstacle":
            events.append({"kind": "obstacle_appears", "obstacle": _box(rng, size, 4), **when})
        elif kind == "current":
            cur = {
                **_box(rng, size, 8),
                "direction": str(rng.choice(DIRECTIONS)),
                "strength": round(float(rng.uniform(0.2, 1.0)), 2),
            }
            events.append({"kind": "current_appears", "current": cur, **when})
        elif kind == "battery":
            to = round(float(rng.uniform(0.02, 0.9)) * battery, 1)
            events.append({"kind": "battery_drops", "to_wh": to, **when})
        else:
            events.append({"kind": f"{kind}_fails", **when})
    return events


def _whale(rng: np.random.Generator, size: Cell) -> dict[str, Any]:
    lo = [1, 1, 2]
    hi = [size[0] - 2, size[1] - 2, size[2] - 2]
    path = [
        [int(rng.integers(lo[i], hi[i] + 1)) for i in range(3)]
        for _ in range(int(rng.integers(2, 5)))
    ]
    return {
        "type": "whale_tracking",
        "whale": {"path": path, "speed": round(float(rng.uniform(0.3, 1.0)), 2)},
        "area": {"lo": lo, "hi": hi},
        "standoff": [2, 3],
        "window": 6,
        "wait_timeout": int(rng.integers(20, 120)),
        "min_tracking_steps": int(rng.integers(5, 40)),
        "follow_steps": int(rng.integers(20, 120)),
    }


def random_mission(seed: int) -> dict[str, Any]:
    """A random mission file (as data) that the schema accepts; the same seed, the same
    mission. Draws again (from the same generator) until the draw validates."""
    rng = np.random.default_rng(seed)
    for _ in range(200):
        data = _draw(rng, seed)
        try:
            parse_mission(data, f"random mission {seed}")
        except MissionError:
            continue
        return data
    raise RuntimeError(f"no valid random mission for seed {seed}")


def _draw(rng: np.random.Generator, seed: int) -> dict[str, Any]:
    size = (int(rng.integers(8, 28)), int(rng.integers(8, 28)), int(rng.integers(6, 20)))
    whale = rng.random() < 0.25
    max_steps = int(rng.integers(40, 400))
    battery = float(rng.uniform(150.0, 2000.0))
    start = [int(rng.integers(0, size[0])), int(rng.integers(0, size[1])), 0]
    if whale:
        start = [size[0] // 2, 2, size[2] // 2]
    sensors: dict[str, Any] = {
        "camera": None if (not whale and rng.random() < 0.15) else {
            "range": float(rng.integers(3, 8)),
            "fov_deg": float(rng.choice([90.0, 120.0, 180.0])),
            "detection_prob": float(rng.choice([1.0, 0.75, 0.5, 0.25])),
        },
        "imaging_sonar": None if rng.random() < 0.2 else {"range": int(rng.integers(2, 6))},
    }
    events = _events(rng, size, max_steps, battery)
    events = [e for e in events if not (e["kind"] == "camera_fails" and sensors["camera"] is None)]
    events = [
        e for e in events if not (e["kind"] == "sonar_fails" and sensors["imaging_sonar"] is None)
    ]
    adapter: dict[str, Any] = {
        "algorithm": str(rng.choice(ALGORITHMS)),
        "replan": bool(rng.random() < 0.8),
        "planning_margin": None if rng.random() < 0.2 else int(rng.integers(2, 8)),
    }
    return {
        "name": f"random-{seed}",
        "seed": int(rng.integers(0, 2**31)),
        "max_steps": max_steps,
        "world": {
            "size": list(size),
            "start": start,
            "start_heading": str(rng.choice(list(HEADING_NAMES))),
            "obstacles": [_box(rng, size, 4) for _ in range(int(rng.integers(0, 4)))],
        },
        "vehicle": {"battery_wh": round(battery, 1), "sensors": sensors},
        "mission": _whale(rng, size) if whale else {
            "type": "pipeline_tracking",
            "pipeline": _pipeline(rng, size),
        },
        "currents": [
            {
                **_box(rng, size, 10),
                "direction": str(rng.choice(DIRECTIONS)),
                "strength": round(float(rng.uniform(0.2, 1.0)), 2),
            }
            for _ in range(int(rng.integers(0, 3)))
        ],
        "events": events,
        "adapter": adapter,
    }


def run_random(seed: int, tracker: str = "thesis") -> RunLog:
    """Run the random mission of `seed` with its own settings; a whale mission with the
    whale tracker `tracker` (thesis or belief)."""
    data = random_mission(seed)
    if data["mission"]["type"] == "whale_tracking":
        data["mission"]["tracker"] = tracker
    mission = Mission(parse_mission(data, f"random mission {seed}"), f"random-{seed}")
    return run_mission(mission)


# ---------------------------------------------------------------------- invariants
class _Truth:
    """The ground truth as the log states it: obstacle boxes and currents with the step
    each appeared, the grid, and the whale's path."""

    def __init__(self, log: dict[str, Any]) -> None:
        scene = log["scene"]
        self.size = tuple(scene["size"])
        self.boxes = scene["obstacle_boxes"]
        self.currents = scene["currents"]
        self.whale = log.get("whale_path")

    def inside(self, c: Iterable[int]) -> bool:
        return all(0 <= v < n for v, n in zip(c, self.size, strict=True))

    def blocked(self, c: Cell, step: int) -> bool:
        """Is `c` blocked during `step` (events fire at the start of their step)?"""
        for b in self.boxes:
            if b["step"] is not None and b["step"] > step:
                continue
            if all(b["lo"][i] <= c[i] <= b["hi"][i] for i in range(3)) and (
                list(c) not in b["except"]
            ):
                return True
        return False

    def whale_at(self, step: int) -> Cell | None:
        if not self.whale or step >= len(self.whale) or not self.whale[step]:
            return None
        w = self.whale[step]
        return (w[0], w[1], w[2])

    def free(self, c: Cell, step: int) -> bool:
        return self.inside(c) and not self.blocked(c, step) and c != self.whale_at(step)

    def current_at(self, c: Cell, step: int) -> list[int] | None:
        """The direction of the current acting at `c` during `step`: the last one added."""
        for cur in reversed(self.currents):
            if cur["step"] is not None and cur["step"] > step:
                continue
            if all(cur["lo"][i] <= c[i] <= cur["hi"][i] for i in range(3)):
                return list(cur["direction"])
        return None

    def way_up(self, start: Cell, step: int) -> bool:
        """Does a path of free cells lead from `start` to z = 0 (breadth first)?"""
        seen, todo = {start}, collections.deque([start])
        while todo:
            c = todo.popleft()
            if c[2] == 0:
                return True
            for d in ((0, 0, -1), (1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1)):
                n = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
                if n not in seen and self.inside(n) and not self.blocked(n, step):
                    seen.add(n)
                    todo.append(n)
        return False


def _move_violation(
    truth: _Truth, rec: dict[str, Any], before: Cell, heading: int
) -> str | None:
    """Replay one step: the action's move from (before, heading), then the push."""
    step = rec["step"]
    action = ACTION_NAMES.index(rec["action"])
    delta, new_h = action_effect(action, heading)
    target = (before[0] + int(delta[0]), before[1] + int(delta[1]), before[2] + int(delta[2]))
    after = tuple(rec["cell"])
    if HEADING_NAMES[int(new_h)] != rec["heading"]:
        return f"step {step}: heading {rec['heading']} is not the result of {rec['action']}"
    moved = target if truth.free(target, step) else before
    if rec["contact"] and not (target != before and truth.blocked(target, step)):
        return f"step {step}: contact recorded, but {list(target)} is not blocked"
    push = rec["pushed"]
    if push is None:
        return None if after == moved else (
            f"step {step}: {rec['action']} from {list(before)} reached {list(after)}, "
            f"expected {list(moved)}"
        )
    if truth.current_at(before, step) != list(push):
        return f"step {step}: push {push} with no such current at {list(before)}"
    pushed = (moved[0] + push[0], moved[1] + push[1], moved[2] + push[2])
    return None if after == pushed else f"step {step}: pushed to {list(after)}, not {pushed}"


def _step_violations(log: dict[str, Any], truth: _Truth) -> list[str]:
    out: list[str] = []
    scene = log["scene"]
    cell: Cell = tuple(scene["start"])  # type: ignore[assignment]
    heading = HEADING_NAMES.index(scene["start_heading"])
    battery = log["battery_start"]
    area = scene.get("area")
    for rec in log["step_records"]:
        step, after = rec["step"], tuple(rec["cell"])
        if not truth.inside(after):
            out.append(f"step {step}: outside the grid at {list(after)}")
        elif truth.blocked(after, step):  # type: ignore[arg-type]
            out.append(f"step {step}: inside a blocked cell {list(after)}")
        if (problem := _move_violation(truth, rec, cell, heading)) is not None:
            out.append(problem)
        if rec["battery_wh"] < 0 or rec["battery_wh"] > battery + 1e-9:
            out.append(f"step {step}: battery {rec['battery_wh']} after {battery}")
        if area and rec["primitive"].startswith(WHALE_PRIMITIVES):
            out.extend(_area_violation(area, rec, cell, heading))
        cell, heading = after, HEADING_NAMES.index(rec["heading"])  # type: ignore[assignment]
        battery = rec["battery_wh"]
    return out


def _area_violation(
    area: list[list[int]], rec: dict[str, Any], before: Cell, heading: int
) -> list[str]:
    """While it waits for or follows the whale, the vehicle never moves itself out of the
    mission area (a current may still carry it out: then its moves bring it back)."""

    def inside(c: Iterable[int]) -> bool:
        return all(area[0][i] <= v <= area[1][i] for i, v in enumerate(c))

    delta, _ = action_effect(ACTION_NAMES.index(rec["action"]), heading)
    target = [before[i] + int(delta[i]) for i in range(3)]
    if inside(before) and not inside(target):
        return [f"step {rec['step']}: {rec['action']} leaves the whale area to {target}"]
    return []


def violations(log: dict[str, Any]) -> list[str]:
    """Every safety invariant of the module docstring that the run log `log` breaks."""
    truth = _Truth(log)
    out = _step_violations(log, truth)
    records = log["step_records"]
    end: Cell = tuple(records[-1]["cell"]) if records else tuple(log["scene"]["start"])  # type: ignore[assignment]
    battery = records[-1]["battery_wh"] if records else log["battery_start"]
    if end[2] != 0 and battery > 0 and truth.way_up(end, log["steps"]):
        out.append(
            f"{log['outcome']} run ended underwater at {list(end)} with {battery:.1f} Wh "
            f"and a way up: {log['reason']}"
        )
    if log["outcome"] == "completed" and log.get("pipeline") is not None:
        if not log["pipeline"]["reached_end"]:
            out.append("completed, but the pipeline's end was not reached")
        phases = [r["phase"] for r in records if r["phase"] is not None]
        if not phases or max(phases) != log["pipeline"]["legs"] + 1:
            out.append(f"completed, but the phase reached {max(phases, default=0)}")
    return out


def comparable(log: RunLog) -> str:
    """The log as JSON without the wall-clock fields, for the determinism check."""
    data = log.to_dict()
    for r in data["adapter_calls"] + data["replans"]:
        r.pop("seconds", None)
    return json.dumps(data, sort_keys=True)


# ---------------------------------------------------------------------- the long run
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--missions", type=int, default=1000)
    parser.add_argument("--seed", type=int, default=0, help="the first mission's seed")
    parser.add_argument(
        "--tracker", choices=["thesis", "belief"], default="thesis", help="whale missions' tracker"
    )
    args = parser.parse_args(argv)
    outcomes: collections.Counter[str] = collections.Counter()
    bad, slowest, t_all = 0, 0.0, time.perf_counter()
    for seed in range(args.seed, args.seed + args.missions):
        t0 = time.perf_counter()
        log = run_random(seed, args.tracker)
        slowest = max(slowest, time.perf_counter() - t0)
        outcomes[log.outcome] += 1
        found = violations(log.to_dict())
        if found:
            bad += 1
            print(f"seed {seed}: {found[:3]}", file=sys.stderr)
    total = time.perf_counter() - t_all
    print(
        f"missions {args.missions}, outcomes {dict(sorted(outcomes.items()))}, "
        f"runs with violations {bad}, slowest {slowest:.2f} s, total {total:.0f} s"
    )
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
