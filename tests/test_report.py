"""Figures and summaries read only the RunLog: they draw something, and tables are right."""

from __future__ import annotations

import copy
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from auvplan import demo as demo_mod
from auvplan.campaign.stats import whale_statistics
from auvplan.report import atomic_path, atomic_write_text
from auvplan.report.figures import count_replans, plot_energy, plot_run, plot_side_by_side
from auvplan.report.summary import (
    ScenarioResult,
    matches,
    summary_table,
    write_summary_json,
    write_summary_md,
)
from auvplan.sim.log import EventRecord, ReplanRecord, RunLog, SceneInfo, StepRecord
from conftest import TINY_PIPELINE, TINY_WHALE, tiny_run


def synthetic_log() -> RunLog:
    """A hand-made log with every kind of thing a figure draws."""
    traj = [(1, 1, 0), (1, 1, 1), (1, 1, 2), (2, 1, 2), (3, 1, 2), (3, 2, 2), (3, 2, 1), (3, 2, 0)]
    prims = ["depth", "depth", "goto", "goto", "goto", "emergencySurface()", "emergencySurface()"]
    records = [
        StepRecord(
            i,
            prims[i],
            "forward",
            traj[i + 1],
            "E",
            100.0 - 3 * i,
            3.0,
            whale_cell=(5, 5, 3),
            whale_perceived=i % 2 == 0,
        )
        for i in range(len(traj) - 1)
    ]
    return RunLog(
        scenario="synthetic",
        mission_type="pipeline_tracking",
        seed=0,
        replanner=True,
        outcome="aborted",
        reason="emergency surface: test",
        steps=len(records),
        energy_used_wh=21.0,
        battery_start_wh=100.0,
        trajectory=traj,
        step_records=records,
        adapter_calls=[
            ReplanRecord("initial plan", 0, 0.01, 10, "value_iteration", 3, True, kind="initial"),
            ReplanRecord("deviation", 3, 0.02, 10, "value_iteration", 3, True),
            ReplanRecord("camera failed", 5, 0.0, 0, "value_iteration", 0, False),
        ],
        events=[EventRecord(4, "camera_fails", "camera failed")],
        plan=["goto(x=3, y=2)"],
        scene=SceneInfo(
            size=(10, 10, 10),
            start=(1, 1, 0),
            pipeline=[(2, 2, 8), (3, 2, 8), (4, 2, 8)],
            currents=[
                {
                    "lo": [4, 4, 4],
                    "hi": [6, 6, 6],
                    "direction": [-1, 0, 0],
                    "strength": 1.0,
                    "name": "flow",
                }
            ],
            obstacles=[(7, 7, 7), (7, 8, 7)],
            area=((0, 0, 1), (9, 9, 9)),
        ),
        whale={"whale_path": [[5, 5, 3], [6, 5, 3], [], [7, 5, 3]], "tracking_steps": 2},
    )


# ---------------------------------------------------------------------- image checks
def load_png(path: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    assert path.is_file()
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(str(path))
    return np.asarray(img)[..., :3]


def assert_not_blank(img: np.ndarray, min_w: int = 400, min_h: int = 300) -> None:
    h, w, _ = img.shape
    assert w >= min_w and h >= min_h, img.shape
    assert float(img.std()) > 0.05
    q = np.round(img.reshape(-1, 3) * 31).astype(int)
    assert len({tuple(c) for c in q[:: max(1, len(q) // 50_000)]}) > 30  # many colours


def red_pixels(img: np.ndarray) -> int:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.8) & (g < 0.25) & (b < 0.25)))


def green_pixels(img: np.ndarray) -> int:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((g > 0.35) & (r < 0.25) & (b < 0.25)))


# ---------------------------------------------------------------------- figures
def test_plot_run_real_pipeline(tmp_path: Path, pipeline_log: RunLog) -> None:
    path = plot_run(pipeline_log, tmp_path / "run.png")
    img = load_png(path)
    assert_not_blank(img)
    assert red_pixels(img) > 200  # the vehicle's path
    assert [p.name for p in tmp_path.iterdir()] == ["run.png"]  # no temp file left


def test_plot_run_synthetic_draws_everything(tmp_path: Path) -> None:
    img = load_png(plot_run(synthetic_log(), tmp_path / "s.png", title="custom title"))
    assert_not_blank(img)
    assert red_pixels(img) > 50
    assert green_pixels(img) > 50  # the current and the whale


def test_plot_run_without_scene(tmp_path: Path) -> None:
    log = synthetic_log()
    log.scene = None
    log.whale = None
    assert_not_blank(load_png(plot_run(log, tmp_path / "n.png")))


def test_plot_side_by_side(tmp_path: Path, whale_log: RunLog) -> None:
    other = tiny_run(TINY_WHALE, seed=2)
    path = plot_side_by_side([whale_log, other], tmp_path / "two.png", ["seed 1", "seed 2"])
    img = load_png(path)
    single = load_png(plot_run(whale_log, tmp_path / "one.png"))
    assert_not_blank(img)
    assert img.shape[1] > 1.5 * single.shape[1]  # two panels side by side
    assert red_pixels(img) > 200
    assert green_pixels(img) > 50  # the whale's circles


def test_plot_side_by_side_rejects_mismatched_titles(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="titles"):
        plot_side_by_side([synthetic_log()], tmp_path / "x.png", ["a", "b"])
    with pytest.raises(ValueError):
        plot_side_by_side([], tmp_path / "x.png", [])


def test_plot_energy(tmp_path: Path, pipeline_log: RunLog) -> None:
    img = load_png(plot_energy(pipeline_log, tmp_path / "e.png"))
    assert_not_blank(img, min_w=300, min_h=200)
    assert red_pixels(img) > 100
    assert_not_blank(load_png(plot_energy(synthetic_log(), tmp_path / "e2.png")), 300, 200)


def test_count_replans_skips_initial_plan() -> None:
    assert count_replans(synthetic_log()) == 2


def test_atomic_write_leaves_old_file_on_error(tmp_path: Path) -> None:
    target = tmp_path / "f.txt"
    atomic_write_text(target, "old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["f.txt"]


# ---------------------------------------------------------------------- summaries
def results_for(pipeline_log: RunLog, whale_log: RunLog) -> list[ScenarioResult]:
    return [
        ScenarioResult(
            "tiny-pipeline",
            pipeline_log,
            {"outcome": pipeline_log.outcome},
            "as it came",
            "run.png",
        ),
        ScenarioResult("tiny-pipeline --no-replan", pipeline_log, {"outcome": "no such"}, "never"),
        ScenarioResult("tiny-whale", whale_log),
        ScenarioResult("synthetic", synthetic_log(), {"outcome": "aborted"}, "aborted"),
    ]


def test_summary_table_rows(pipeline_log: RunLog, whale_log: RunLog) -> None:
    rows = summary_table(results_for(pipeline_log, whale_log))
    assert [r["scenario"] for r in rows] == [
        "tiny-pipeline",
        "tiny-pipeline --no-replan",
        "tiny-whale",
        "synthetic",
    ]
    assert [r["matched"] for r in rows] == [True, False, None, True]
    syn = rows[3]
    assert syn["replans"] == 2 and syn["adapter_calls"] == 3
    assert syn["planning_ms_total"] == pytest.approx(30.0)
    assert syn["planning_ms_max"] == pytest.approx(20.0)
    assert syn["energy_used_wh"] == 21.0
    w = rows[2]
    assert w["mission_type"] == "whale_tracking"
    assert w["tracking_steps"] == whale_log.whale["tracking_steps"]  # type: ignore[index]
    assert "returned_to_start" in w and "first_perceived_step" in w
    assert rows[0]["first_perceived_step"] is None


def test_write_summary_json_and_md(tmp_path: Path, pipeline_log: RunLog, whale_log: RunLog) -> None:
    results = results_for(pipeline_log, whale_log)
    logs = [whale_log, tiny_run(TINY_WHALE, seed=5)]
    stats = [whale_statistics("tiny-whale", [log.to_dict() for log in logs])]
    js = write_summary_json(results, tmp_path / "summary.json", stats)
    md = write_summary_md(results, tmp_path / "summary.md", stats)
    doc = json.loads(js.read_text())
    assert len(doc["scenarios"]) == len(results)
    assert doc["all_matched"] is False and doc["checked"] == 3 and doc["matched"] == 2
    assert doc["whale_statistics"][0]["runs"] == 2
    text = md.read_text()
    table = [ln for ln in text.splitlines() if ln.startswith("| ")]
    # the scenario table: header + one row per result; then the statistics: header + 1 row
    assert len(table) == 1 + len(results) + 1 + 1
    assert all(ln.count(" | ") == table[0].count(" | ") for ln in table[: 1 + len(results)])
    for r in results:
        assert any(ln.startswith(f"| {r.key} |") for ln in table), r.key


def test_whale_statistics(whale_log: RunLog) -> None:
    logs = [whale_log, tiny_run(TINY_WHALE, seed=4)]
    s = whale_statistics("tiny-whale", [log.to_dict() for log in logs])
    assert s["runs"] == 2 and s["seeds"] == sorted(log.seed for log in logs)
    for k in ("returned_to_start_rate", "completed_rate", "perceived_rate"):
        assert 0.0 <= s[k] <= 1.0
    tracking = [log.whale["tracking_steps"] for log in logs]  # type: ignore[index]
    assert s["mean_tracking_steps"] == pytest.approx(sum(tracking) / 2, abs=1e-3)
    empty = whale_statistics("none", [])
    assert empty["runs"] == 0 and empty["mean_tracking_steps"] is None


def test_matches() -> None:
    log = synthetic_log()
    assert matches(log, {"outcome": "aborted", "steps": 7})
    assert not matches(log, {"outcome": "completed"})
    assert not matches(log, {"no_such_key": 1})


# ---------------------------------------------------------------------- the demo, on tiny runs
def test_expectations_cover_every_experiment() -> None:
    keys = [e.key for e in demo_mod.EXPERIMENTS]
    assert set(keys) == set(demo_mod.EXPECTED)
    for _, fig_keys, titles in demo_mod.FIGURES:
        assert set(fig_keys) <= set(keys) and len(fig_keys) == len(titles)


def test_demo_writes_every_file(
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    pipeline_log: RunLog,
    whale_log: RunLog,
) -> None:
    """run_demo with each mission run replaced by a tiny one: files, summary, exit code."""
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import parse_mission
    from auvplan.sim.runner import run_mission

    tiny = Mission(parse_mission(TINY_PIPELINE, "test"), "test")
    continuous_log = run_mission(tiny, dynamics="continuous")

    def fake_run(scenario: str, replan: bool | None, seed: int | None) -> RunLog:
        log = copy.deepcopy(whale_log if scenario.startswith("whale") else pipeline_log)
        log.scenario = scenario
        log.replanner = replan is not False
        log.seed = 0 if seed is None else seed
        return log

    def fake_continuous(scenario: str, replan: bool | None, seed: int | None) -> RunLog:
        log = copy.deepcopy(continuous_log)
        log.scenario = scenario
        log.replanner = replan is not False
        log.seed = 0 if seed is None else seed
        return log

    monkeypatch.setattr(demo_mod, "_run_one", fake_run)
    monkeypatch.setattr(demo_mod, "_run_one_continuous", fake_continuous)
    monkeypatch.setattr(demo_mod, "_scenario_seed", lambda name: 10)
    from auvplan.cli import app

    out = tmp_path / "demo"
    result = CliRunner().invoke(app, ["demo", "--out", str(out), "--seeds", "3", "--quiet"])
    # the tiny runs do not all match the thesis: exit 1, and the summary says which
    assert result.exit_code == 1, result.output
    assert result.stdout.strip() == str(out / "summary.md")
    names = {p.name for p in out.iterdir()}
    expected = {name for name, _, _ in demo_mod.FIGURES} | {"summary.json", "summary.md"}
    expected |= {name for name, _ in demo_mod.ENERGY_FIGURES}
    assert expected <= names
    assert not [n for n in names if n.startswith(".")]
    doc = json.loads((out / "summary.json").read_text())
    assert [r["scenario"] for r in doc["scenarios"]] == [e.key for e in demo_mod.EXPERIMENTS]
    assert [s["scenario"] for s in doc["whale_statistics"]] == list(demo_mod.WHALE_SCENARIOS)
    assert all(s["runs"] == 3 for s in doc["whale_statistics"])
    assert all(
        s["seeds"] == [10, 11, 12] or s["seeds"] == [0, 11, 12] for s in doc["whale_statistics"]
    )
    assert_not_blank(load_png(out / "fig5_4_whale_p100_p75.png"))
    # the continuous twins: figures in metres, reports with the slider, side by side
    stems = [demo_mod.report_name(e.key).removesuffix(".html") for e in demo_mod.EXPERIMENTS]
    cont = {p.name for p in (out / demo_mod.CONTINUOUS_DIR).iterdir()}
    assert cont == {f"{s}{x}" for s in stems for x in (".png", "-time.png", ".html")}
    assert_not_blank(load_png(out / "continuous" / "pipeline-current-time.png"))
    assert 'id="time-slider"' in (out / "continuous" / "pipeline-current.html").read_text()
    rows = doc["continuous"]["scenarios"]
    assert [r["scenario"] for r in rows] == [e.key for e in demo_mod.EXPERIMENTS]
    assert all(r["dynamics"] == "continuous" and r["duration_s"] > 0 for r in rows)
    assert doc["scenarios"][0]["dynamics"] == "grid"
    assert doc["scenarios"][0]["duration_s"] == doc["scenarios"][0]["steps"] * 10.0
    modes = doc["modes"]
    assert [m["scenario"] for m in modes] == [e.key for e in demo_mod.EXPERIMENTS]
    assert (
        set(modes[0]["grid"])
        == set(modes[0]["continuous"])
        == {
            "outcome",
            "matched",
            "energy_used_wh",
            "duration_s",
            "replans",
            "planning_ms_total",
        }
    )
    assert modes[2]["continuous"]["replans"] == len(continuous_log.replans)
    cstats = doc["continuous"]["whale_statistics"]
    assert [s["scenario"] for s in cstats] == list(demo_mod.WHALE_SCENARIOS)
    assert all(s["runs"] == 3 for s in cstats)
    assert doc["checked"] == doc["continuous"]["checked"] + 10
    md = (out / "summary.md").read_text()
    assert "## Grid and continuous side by side" in md
    assert "## Whale tracking over seeds, continuous" in md
    assert "continuous/pipeline-current-time.png" in md


# ---------------------------------------------------------------------- the scene description
def test_scene_description_of_the_synthetic_log() -> None:
    from auvplan.report.scene import Box, build_scene

    log = synthetic_log()
    scene = build_scene(log)
    assert scene.unit == "cell" and scene.pitch == 1.0 and scene.unit_label == "cells"
    assert scene.world == Box((-0.5, -0.5, -0.5), (9.5, 9.5, 9.5))
    assert scene.start == (1.0, 1.0, 0.0)
    assert scene.pipeline == ((2.0, 2.0, 8.0), (3.0, 2.0, 8.0), (4.0, 2.0, 8.0))
    (cur,) = scene.currents
    assert cur.name == "flow" and cur.strength == 1.0 and cur.step is None
    assert cur.box == Box((3.5, 3.5, 3.5), (6.5, 6.5, 6.5))
    assert cur.direction == (-1.0, 0.0, 0.0)
    assert len(cur.box.cell_centres(scene.pitch)) == 27
    assert scene.blocked == ((7.0, 7.0, 7.0), (7.0, 8.0, 7.0))
    (loose,) = scene.obstacles  # no declared box: the blocked cells as one obstacle
    assert loose.key == "obstacle/cells" and loose.cells == scene.blocked and not loose.whole
    assert scene.area == Box((-0.5, -0.5, 0.5), (9.5, 9.5, 9.5))
    # the whale by time (t: after step t - 1), a gap where the log has no cell
    assert scene.whale is not None
    assert scene.whale.positions[2] is None and scene.whale.positions[3] == (7.0, 5.0, 3.0)
    assert scene.whale.visits() == [(5.0, 5.0, 3.0), (6.0, 5.0, 3.0), (7.0, 5.0, 3.0)]
    assert [t for t, _ in scene.whale.sightings()] == [1, 3]  # after steps 0 and 2
    assert scene.vehicle.points[0] == (1.0, 1.0, 0.0) and len(scene.vehicle.points) == 8
    assert scene.vehicle.steps[:3] == (None, 0, 1)
    assert [(r.number, r.point, r.feasible) for r in scene.replans] == [
        (1, (2.0, 1.0, 2.0), True),
        (2, (3.0, 2.0, 2.0), False),
    ]
    (place,) = scene.events
    assert place.label == "camera fails" and place.point == (3.0, 1.0, 2.0)
    assert scene.emergency is not None and scene.emergency.step == 5


def test_scene_in_metres_is_one_conversion() -> None:
    from auvplan.report.scene import build_scene

    cells = build_scene(synthetic_log())
    m = cells.to_metres(2.5)
    assert m.unit == "m" and m.pitch == 2.5 and m.unit_label == "m"
    assert m.to_metres(3.0) is m  # already metric
    assert m.pipeline[0] == (5.0, 5.0, 20.0)
    assert m.currents[0].box.lo == (8.75, 8.75, 8.75)
    assert m.blocked == tuple((2.5 * x, 2.5 * y, 2.5 * z) for x, y, z in cells.blocked)
    assert m.whale is not None and m.whale.positions[2] is None
    assert m.vehicle.points[-1] == (7.5, 5.0, 0.0)
    assert m.replans[0].point == (5.0, 2.5, 5.0) and m.emergency is not None
    assert m.world.hi == (23.75, 23.75, 23.75)
    with pytest.raises(ValueError, match="cell_size_m"):
        cells.to_metres(0.0)


def test_figures_draw_a_metric_scene(tmp_path: Path) -> None:
    from auvplan.report.scene import build_scene

    log = synthetic_log()
    path = plot_run(log, tmp_path / "m.png", top_view=True, scene=build_scene(log).to_metres(2.0))
    img = load_png(path)
    assert_not_blank(img)
    assert red_pixels(img) > 50 and green_pixels(img) > 50


def test_a_continuous_run_in_metres_is_drawn_along_its_samples(tmp_path: Path) -> None:
    from auvplan.report.html import render_html
    from auvplan.report.scene import build_scene

    log = synthetic_log()  # 7 steps; in metres, with a cell of 2 m, one sample a second
    log.dynamics, log.duration_s = "continuous", 70.0
    keys = ("t", "x", "y", "z", "yaw", "u", "v", "w", "r")
    log.samples = [dict.fromkeys(keys, 0.0) | {"t": t, "x": 0.1 * t} for t in range(71)]
    assert build_scene(log).vehicle.points == tuple(map(tuple, log.trajectory))  # cells
    scene = build_scene(log, cell_size_m=2.0)
    assert scene.unit == "m" and len(scene.vehicle.points) == 71
    assert scene.vehicle.points[70] == (7.0, 0.0, 0.0)
    steps = scene.vehicle.steps
    assert steps[0] is None and steps[1] == steps[10] == 0 and steps[11] == 1 and steps[70] == 6
    assert scene.vehicle.step_ends() == list(range(0, 71, 10))  # a mark per step
    assert scene.pipeline[0] == (4.0, 4.0, 16.0)  # the rest of the scene: cells times 2 m
    img = load_png(plot_run(log, tmp_path / "c.png", top_view=True, scene=scene))
    assert_not_blank(img)
    assert "x (m)" in render_html(log, scene=scene)


# ---------------------------------------------------------------------- continuous runs
def yellow_pixels(img: np.ndarray) -> int:
    """Gold, or gold washed out (the camera's translucent footprint)."""
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.9) & (g > 0.75) & (b < g - 0.06)))


def test_the_metric_scene_of_a_continuous_run(continuous_log: RunLog) -> None:
    from auvplan.report.scene import build_scene

    log = continuous_log
    scene = build_scene(log, 5.0)
    path = scene.vehicle
    assert len(path.times) == len(path.yaws) == len(path.points) == len(log.samples)
    assert scene.step_s == pytest.approx(10.0)
    (cur,) = scene.currents
    assert cur.strength is not None
    assert cur.speed_mps == pytest.approx(1.2)  # pipeline-current's speed_mps: the flow met
    assert log.scene is not None
    plain = [{k: v for k, v in c.items() if k != "speed_mps"} for c in log.scene.currents]
    no_speed = replace(log, scene=replace(log.scene, currents=plain))
    (drift,) = build_scene(no_speed, 5.0).currents  # no speed given: the strength's drift
    assert drift.speed_mps == pytest.approx(cur.strength * 5.0 / 10.0)
    assert scene.camera is not None and scene.camera.range_m == pytest.approx(30.0)
    # the replans where the sampled vehicle was when the adapter was called
    assert len(scene.replans) == len(log.replans) > 0
    for r in scene.replans:
        pose = path.pose_at(r.record.step * 10.0)
        assert pose is not None and r.point == pose[0] and r.point in path.points
    fan = scene.camera.footprint((0.0, 0.0, 5.0), 0.0, 4)
    assert fan[0] == (0.0, 0.0, 5.0) and len(fan) == 6
    assert all(math.isclose(math.hypot(x, y), 30.0) and z == 5.0 for x, y, z in fan[1:])
    # the grid scene of the same log has none of it
    cells = build_scene(log)
    assert cells.camera is None and cells.step_s is None and cells.vehicle.times == ()


def test_continuous_figures_in_metres(tmp_path: Path, continuous_log: RunLog) -> None:
    from auvplan.report.figures import plot_timeseries
    from auvplan.report.scene import build_scene

    scene = build_scene(continuous_log, 5.0)
    img = load_png(plot_run(continuous_log, tmp_path / "run.png", top_view=True, scene=scene))
    assert_not_blank(img)
    assert red_pixels(img) > 200 and green_pixels(img) > 100
    blind = replace(scene, camera=None)
    no_fans = load_png(plot_run(continuous_log, tmp_path / "b.png", top_view=True, scene=blind))
    assert yellow_pixels(img) > yellow_pixels(no_fans) + 20_000  # the camera's footprints
    series = load_png(plot_timeseries(continuous_log, tmp_path / "time.png", scene=scene))
    assert_not_blank(series)
    assert red_pixels(series) > 200  # the cross-track error
    with pytest.raises(ValueError, match="continuous"):
        plot_timeseries(synthetic_log(), tmp_path / "grid.png")
    assert not (tmp_path / "grid.png").exists()


def test_the_continuous_samples_have_power_and_cross_track(continuous_log: RunLog) -> None:
    log = continuous_log
    assert all(len(p["power_w"]) == 5 and p["xte"] >= 0.0 for p in log.samples)
    # the thrusters work (power above zero somewhere), and never above their rating
    peak = max(max(p["power_w"]) for p in log.samples)
    assert 0.0 < peak <= 1000.0 + 1e-6
    # the current pushes the vehicle off its legs: an error of a metre or more somewhere
    assert max(p["xte"] for p in log.samples) > 1.0
    again = RunLog.from_dict(json.loads(json.dumps(log.to_dict())))
    assert again.samples == log.samples and again.camera == log.camera
