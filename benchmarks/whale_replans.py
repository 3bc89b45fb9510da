"""Whale replans: the filtered course and course library against the raw-estimate rule.

    python -m benchmarks.run --only whale

For a whale swimming at 0.7 cells a step (whale-p100 with `whale.speed: 0.7`) and for the
bundled whale scenarios, each row runs the missions with today's adapter (CourseFilter +
WhalePolicies) and counts its follow replans (adapter calls after the first follow policy)
per 100 steps followed, with their median and p95 time, and the time of the first follow
policy (it solves the course library). The peer is the rule it replaced,
measured on the same sightings in the same run: a new follow policy whenever the raw
estimate's (axis direction, speed rounded to 0.5) changes, each a cold build and solve of
the relative whale MDP. Targets (issue 11): median <= 10 ms, at most 10 replans per 100
steps at 0.7 cells a step.
"""

from __future__ import annotations

import statistics
import time
from typing import Any

from auvplan.adapter.adapter import solve
from auvplan.adapter.whale import WhaleRewardSpec, build_whale_mdp, dominant_direction
from auvplan.mission.mission import Mission, load_mission
from auvplan.mission.schema import WhaleMission, parse_mission
from auvplan.sim.runner import Simulation
from auvplan.world.model import WhaleTrack
from benchmarks.common import Config, Row, register_suite


def _mission(name: str, speed: float | None) -> Mission:
    base = load_mission(name).spec.model_dump(mode="json")
    if speed is not None:
        base["mission"]["whale"]["speed"] = speed
    return Mission(parse_mission(base, name), name)


def _quantile(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


class _Recorder:
    """Wraps WorldModel.see_whale to keep each sighting, for the peer to replay."""

    def __init__(self, sim: Simulation) -> None:
        self.sightings: list[tuple[tuple[int, int, int], int]] = []
        see = sim.model.see_whale

        def spy(cell: Any, step: int) -> None:
            self.sightings.append((tuple(cell), step))  # type: ignore[arg-type]
            see(cell, step)

        sim.model.see_whale = spy  # type: ignore[method-assign]


def _peer(mission: Mission, sightings: list[tuple[tuple[int, int, int], int]]) -> list[float]:
    """Seconds of each policy change under the raw-estimate rule, replaying `sightings`."""
    m = mission.spec.mission
    assert isinstance(m, WhaleMission) and mission.camera is not None
    spec = mission.spec.adapter
    rewards = WhaleRewardSpec.of(m)
    track, key, times = WhaleTrack([]), None, []
    for cell, step in sightings:
        track.add(cell, step)
        direction, speed = dominant_direction(track.velocity)
        new = (direction, round(speed * 2) / 2)
        if new == key:
            continue
        t0 = time.perf_counter()
        wm = build_whale_mdp(m.window, direction, speed, mission.camera, rewards, mission.energy,
                             spec.gamma)  # fmt: skip
        solve(wm.mdp, spec, 0, 0)
        if key is not None:  # the first is the initial follow policy, not a replan
            times.append(time.perf_counter() - t0)
        key = new
    return times


def _calls(log: Any) -> list[Any]:
    """Every adapter call of a run (the initial follow policy included)."""
    return list(getattr(log, "adapter_calls", None) or log.replans)


def _row(name: str, speed: float | None, seeds: int) -> Row:
    mission = _mission(name, speed)
    ours: list[float] = []
    first: list[float] = []
    peer: list[float] = []
    followed = 0
    for seed in range(seeds):
        sim = Simulation(mission, seed=seed)
        rec = _Recorder(sim)
        log = sim.run()
        follow = [r for r in log.replans if "course estimate changed" in r.cause]
        ours += [r.seconds for r in follow]
        first += [r.seconds for r in _calls(log) if r.cause.startswith("whale perceived")]
        peer += _peer(mission, rec.sightings)
        followed += int(log.whale["tracking_steps"])
    per100 = 100.0 / max(1, followed)
    return {
        "scenario": name if speed is None else f"{name} at {speed} cells/step",
        "seeds": seeds,
        "steps followed": followed,
        "replans/100 steps": round(len(ours) * per100, 1),
        "median ms": round(1e3 * statistics.median(ours), 3) if ours else None,
        "p95 ms": round(1e3 * _quantile(ours, 0.95), 3) if ours else None,
        "first policy ms": round(1e3 * statistics.median(first), 1) if first else None,
        "peer replans/100 steps": round(len(peer) * per100, 1),
        "peer median ms": round(1e3 * statistics.median(peer), 3) if peer else None,
        "peer p95 ms": round(1e3 * _quantile(peer, 0.95), 3) if peer else None,
    }


def run_whale(cfg: Config) -> list[Row]:
    seeds = 3 if cfg.quick else 10
    cases: list[tuple[str, float | None]] = [("whale-p100", 0.7)]
    cases += [(f"whale-p{p}", None) for p in (100, 75, 50, 25)]
    return [_row(name, speed, seeds) for name, speed in cases]


register_suite("whale", run_whale, "Whale replans: filtered course + library vs raw rule")
