"""The export of runs: RunLog.from_dict, the renderer-neutral timeline, the Foxglove MCAP
file (read back with the `mcap` reader), the layout, and the CLI's `--mcap`, `export` and
`layout` (docs/reports.md, "Open a run in Foxglove, rviz or ros2 bag")."""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any

import pytest

from auvplan.cli import main
from auvplan.errors import AuvplanError
from auvplan.export import topics
from auvplan.export.scene import (
    LogEntry,
    PlanPath,
    SceneParams,
    Status,
    VehiclePose,
    build_timeline,
)
from auvplan.report import json_text
from auvplan.sim.log import RunLog
from test_export_helpers import params, position, protobuf_decoder, run_log

pytest.importorskip("foxglove")
mcap_reader = pytest.importorskip("mcap.reader")

SCENARIOS = ("pipeline-current", "pipeline-camera-loss", "whale-p100")


def _json(log: RunLog) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(json_text(log.to_dict()))
    return data


def _later_plans(log: RunLog) -> int:
    """The plans after the one the run started with: one per adapter call but the
    initial plan (a whale's first follow policy is a plan of its own)."""
    return sum(1 for r in log.adapter_calls if r.cause != "initial plan")


# ---------------------------------------------------------------------- RunLog.from_dict
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_from_dict_is_the_inverse_of_to_dict(scenario: str) -> None:
    log = run_log(scenario)
    data = _json(log)
    back = RunLog.from_dict(data)
    assert _json(back) == data
    assert back.trajectory == log.trajectory
    assert back.step_records == log.step_records
    assert back.adapter_calls == log.adapter_calls
    assert back.events == log.events
    assert back.whale == (json.loads(json_text(log.whale)) if log.whale else None)
    assert back.scene is not None and log.scene is not None
    assert (back.scene.size, back.scene.start, back.scene.pipeline, back.scene.area) == (
        log.scene.size,
        log.scene.start,
        log.scene.pipeline,
        log.scene.area,
    )


@pytest.mark.parametrize(
    ("change", "named"),
    [
        (lambda d: d.pop("steps"), "field 'steps' is missing"),
        (lambda d: d.update(seed="one"), "field 'seed': expected int"),
        (lambda d: d.update(outcome="won"), "field 'outcome': expected completed"),
        (lambda d: d.update(trajectory=[[1, 2]]), "field 'trajectory': expected a cell"),
        (lambda d: d["step_records"][0].update(colour=1), "field 'step_records': unknown keys"),
        (lambda d: d.update(energy_unit="J"), "field 'energy_unit': expected 'Wh'"),
        (lambda d: d.update(scene=[1]), "field 'scene': expected an object"),
    ],
)
def test_from_dict_names_the_bad_field(change: Any, named: str) -> None:
    data = _json(run_log("pipeline-current"))
    change(data)
    with pytest.raises(AuvplanError) as exc:
        RunLog.from_dict(data)
    assert str(exc.value).startswith("run log: ") and named in str(exc.value)


def test_from_dict_wants_an_object() -> None:
    with pytest.raises(AuvplanError, match="expected a JSON object"):
        RunLog.from_dict([1, 2])  # type: ignore[arg-type]


# ---------------------------------------------------------------------- the timeline
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_timeline_counts_times_and_frames(scenario: str) -> None:
    log = run_log(scenario)
    p = params(scenario)
    tl = build_timeline(log, p)
    dt = round(p.step_seconds * 1e9)
    times = [i.t_ns for i in tl.items]
    assert times == sorted(times)

    poses = tl.of(VehiclePose)
    assert len(poses) == log.steps + 1 == len(log.trajectory)
    for k, (item, cell) in enumerate(zip(poses, log.trajectory, strict=True)):
        assert item.t_ns == k * dt and item.step == k
        assert item.pose.position == position(cell)
    statuses = tl.of(Status)
    assert len(statuses) == log.steps + 1
    assert statuses[0].values["battery_wh"] == log.battery_start_wh
    assert [s.values["battery_wh"] for s in statuses[1:]] == [
        r.battery_wh for r in log.step_records
    ]
    assert [s.values["depth_m"] for s in statuses] == [
        float(c[2]) * p.cell_size_m for c in log.trajectory
    ]

    plans = tl.of(PlanPath)
    assert len(plans) == 1 + _later_plans(log)
    assert [pl.number for pl in plans] == list(range(len(plans)))
    for pl in plans:
        if pl.feasible:
            assert pl.poses and pl.poses[0].position == position(log.trajectory[pl.step])

    logs = tl.of(LogEntry)
    em = 1 if log.emergency_step() is not None else 0
    assert len(logs) == len(log.events) + len(log.adapter_calls) + 1 + em
    causes = [e.data.get("cause") for e in logs if e.source == "adapter"]
    assert causes == [r.cause for r in log.adapter_calls]
    assert logs[-1].kind == "end" and log.outcome in logs[-1].message


def test_yaw_follows_enu_headings() -> None:
    log = run_log("pipeline-current")
    tl = build_timeline(log, params("pipeline-current"))
    yaw = {"E": 0.0, "N": math.pi / 2, "W": math.pi, "S": -math.pi / 2}
    poses = tl.of(VehiclePose)
    for item, rec in zip(poses[1:], log.step_records, strict=True):
        assert item.pose.yaw == pytest.approx(yaw[rec.heading])
        qx, qy, qz, qw = item.pose.quaternion
        assert (qx, qy) == (0.0, 0.0) and qz * qz + qw * qw == pytest.approx(1.0)


def test_step_length_and_cell_size_scale_time_and_space() -> None:
    log = run_log("pipeline-current")
    tl = build_timeline(log, SceneParams(step_seconds=4.0, cell_size_m=2.5))
    poses = tl.of(VehiclePose)
    assert poses[7].t_ns == 28_000_000_000
    assert poses[7].pose.position == position(log.trajectory[7], 2.5)
    pipe = next(e for e in tl.scene("world")[0].entities if e.id == "pipeline")
    assert log.scene is not None
    assert pipe.lines[0].points[0] == position(log.scene.pipeline[0], 2.5)


def test_scene_world_layer_adds_what_appears_at_its_step() -> None:
    log = run_log("pipeline-current")
    assert log.scene is not None
    scene = dataclasses.replace(
        log.scene,
        currents=[*log.scene.currents, {**log.scene.currents[0], "name": "late", "step": 30}],
        obstacle_boxes=[{"lo": [3, 3, 3], "hi": [4, 4, 4], "except": [[3, 3, 3]], "step": 12}],
    )
    late = dataclasses.replace(log, scene=scene)
    tl = build_timeline(late, params("pipeline-current"))
    world = tl.scene("world")
    assert [c.step for c in world] == [0, 12, 30]
    ids = [[e.id for e in c.entities] for c in world]
    assert ids[0] == ["pipeline", "current/0"]
    assert ids[1] == ["pipeline", "current/0", "obstacle/0"]
    assert ids[2] == ["pipeline", "current/0", "obstacle/0", "current/1"]
    obstacle = world[1].entities[2]
    assert len(obstacle.boxes) == 7  # 2 x 2 x 2 cells but the one the vehicle stood in
    current = world[0].entities[1]
    assert current.arrows and all(a.direction == (-1.0, 0.0, 0.0) for a in current.arrows)
    assert ("strength", "1") in current.info


def test_camera_view_goes_when_the_camera_fails() -> None:
    log = run_log("pipeline-camera-loss")
    tl = build_timeline(log, params("pipeline-camera-loss"))
    layer = tl.scene("vehicle")
    fail = next(e.step for e in log.events if e.kind == "camera_fails")
    assert [c.step for c in layer] == [0, fail]
    assert [e.id for e in layer[0].entities] == ["vehicle", "camera"]
    assert [e.id for e in layer[1].entities] == ["vehicle"] and layer[1].deleted == ("camera",)
    camera = layer[0].entities[1]
    assert camera.frame == "vehicle" and camera.triangles
    reach = 6.0 * 5.0  # the scenario's camera range, 6 cells of world.cell_size_m = 5 m
    far = max(math.hypot(p[0], p[1]) for p in camera.triangles[0].points)
    assert far == pytest.approx(reach)


def test_whale_layer_every_step_and_the_belief_cloud() -> None:
    log = run_log("whale-p100")
    assert log.whale is not None
    belief = [
        {"step": 3, "mean": [10.0, 10.0, 5.0], "spread": 0.5, "particles": [[10, 10, 5]] * 4},
        {"step": 4, "mean": [10.5, 10.0, 5.0], "spread": 0.6},
    ]
    tl = build_timeline(dataclasses.replace(log, whale={**log.whale, "belief": belief}))
    layer = tl.scene("whale")
    assert len(layer) == log.steps + 1
    by_step = {c.step: c for c in layer}
    assert {e.id for e in by_step[3].entities} == {"whale", "whale/belief", "whale/particles"}
    assert len(by_step[3].entities[-1].points[0].points) == 4
    assert by_step[4].deleted == ("whale/particles",)
    assert by_step[5].deleted == ("whale/belief",)
    seen = [r.step + 1 for r in log.step_records if r.whale_perceived]
    assert seen and ("perceived", "yes") in by_step[seen[0]].entities[0].info


# ---------------------------------------------------------------------- MCAP
def _read_mcap(path: Path) -> tuple[Any, list[tuple[Any, Any, Any]]]:
    with path.open("rb") as f:
        reader = mcap_reader.make_reader(f)
        summary = reader.get_summary()
        messages = list(reader.iter_messages(log_time_order=False))
        meta = list(reader.iter_metadata())
        attachments = list(reader.iter_attachments())
    return (summary, meta, attachments), messages


@pytest.mark.parametrize("scenario", ["pipeline-current", "whale-p100"])
def test_mcap_reads_back_as_documented(tmp_path: Path, scenario: str) -> None:
    from auvplan.export.mcap import write_mcap

    log = run_log(scenario)
    tl = build_timeline(log, params(scenario))
    path = write_mcap(tl, tmp_path / "run.mcap", log)
    (summary, meta, attachments), messages = _read_mcap(path)

    expected = dict(topics.FOXGLOVE)
    if log.whale is None:
        del expected[topics.SCENE_WHALE]  # no whale, no messages, no channel
    channels = {c.topic: c for c in summary.channels.values()}
    assert {t: summary.schemas[c.schema_id].name for t, c in channels.items()} == expected
    for topic, c in channels.items():
        encoding = "json" if topic == topics.STATUS else "protobuf"
        assert c.message_encoding == encoding
        assert summary.schemas[c.schema_id].encoding == (
            "jsonschema" if encoding == "json" else "protobuf"
        )

    counts: dict[str, int] = {}
    times = [m.log_time for _, _, m in messages]
    assert times == sorted(times)  # written in time order
    for _, channel, m in messages:
        counts[channel.topic] = counts.get(channel.topic, 0) + 1
        assert m.publish_time == m.log_time
    n = log.steps + 1
    assert counts[topics.TF] == counts[topics.POSE] == counts[topics.STATUS] == n
    assert counts[topics.PLAN] == 1 + _later_plans(log)
    assert counts[topics.LOG] == len(log.events) + len(log.adapter_calls) + 1 + (
        1 if log.emergency_step() is not None else 0
    )
    assert counts[topics.SCENE] == len(tl.scene("world"))
    assert counts[topics.SCENE_VEHICLE] == len(tl.scene("vehicle"))
    if log.whale is not None:
        assert counts[topics.SCENE_WHALE] == n
    assert sum(summary.statistics.channel_message_counts.values()) == len(messages)

    schemas = {c.topic: summary.schemas[c.schema_id] for c in channels.values()}
    decode = {
        t: protobuf_decoder(s.name, s.data) for t, s in schemas.items() if s.encoding == "protobuf"
    }
    dt = round(params(scenario).step_seconds * 1e9)
    poses = [
        (m.log_time, decode[topics.POSE](m.data))
        for _, ch, m in messages
        if ch.topic == topics.POSE
    ]
    for k, ((t, pose), cell) in enumerate(zip(poses, log.trajectory, strict=True)):
        assert t == k * dt
        assert pose.frame_id == "world"
        assert pose.timestamp.seconds * 10**9 + pose.timestamp.nanos == t
        p = pose.pose.position
        assert (p.x, p.y, p.z) == position(cell)
    tfs = [decode[topics.TF](m.data) for _, ch, m in messages if ch.topic == topics.TF]
    assert {(f.parent_frame_id, f.child_frame_id) for f in tfs} == {("world", "vehicle")}
    last = tfs[-1].translation
    assert (last.x, last.y, last.z) == position(log.trajectory[-1])

    status = [json.loads(m.data) for _, ch, m in messages if ch.topic == topics.STATUS]
    assert [s["step"] for s in status] == list(range(n))
    assert [s["battery_wh"] for s in status[1:]] == [r.battery_wh for r in log.step_records]

    lines = [decode[topics.LOG](m.data) for _, ch, m in messages if ch.topic == topics.LOG]
    text = "\n".join(line.message for line in lines)
    for r in log.replans:
        if r.cause != "initial plan":
            assert r.cause in text
    for e in log.events:
        assert e.detail in text

    scene = [decode[topics.SCENE](m.data) for _, ch, m in messages if ch.topic == topics.SCENE]
    ids = {e.id for e in scene[0].entities}
    assert ("pipeline" in ids) == bool(log.scene and log.scene.pipeline)
    assert ("area" in ids) == (log.whale is not None)

    assert meta[0].name == "auvplan" and meta[0].metadata["outcome"] == log.outcome
    assert [a.name for a in attachments] == ["run-log.json"]
    assert _json(RunLog.from_dict(json.loads(attachments[0].data))) == _json(log)


def test_mcap_replaces_a_file_and_a_failure_leaves_nothing(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from auvplan.export import foxglove_msgs
    from auvplan.export.mcap import write_mcap

    tl = build_timeline(run_log("pipeline-current"), params("pipeline-current"))
    target = tmp_path / "run.mcap"
    target.write_bytes(b"old")
    write_mcap(tl, target)
    assert target.read_bytes()[:8] == b"\x89MCAP0\r\n"
    good = target.read_bytes()

    real = foxglove_msgs.messages

    def broken(timeline: Any) -> Any:
        for k, m in enumerate(real(timeline)):
            if k == 50:
                raise OSError(28, "No space left on device")
            yield m

    monkeypatch.setattr(foxglove_msgs, "messages", broken)
    with pytest.raises(AuvplanError, match=r"--mcap: cannot write .*No space left"):
        write_mcap(tl, target)
    assert target.read_bytes() == good  # the old file, whole
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]  # no temporary left
    with pytest.raises(AuvplanError):
        write_mcap(tl, tmp_path / "new.mcap")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mcap"]


# ---------------------------------------------------------------------- layout
def _panels(node: Any) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_layout_matches_the_topics() -> None:
    from auvplan.export.foxglove_msgs import STATUS_SCHEMA
    from auvplan.export.layout import layout

    data = layout()
    panels = data["configById"]
    assert sorted(_panels(data["layout"])) == sorted(panels)
    kinds = {p.split("!")[0] for p in panels}
    assert {"3D", "Plot", "RosOut"} <= kinds
    three_d = panels["3D!auvplan"]
    assert set(three_d["topics"]) <= set(topics.FOXGLOVE)
    assert {topics.SCENE, topics.POSE, topics.PLAN} <= set(three_d["topics"])
    assert three_d["followTf"] == "world"
    paths = [
        p["value"]
        for pid, cfg in panels.items()
        if pid.startswith(("Plot", "StateTransitions"))
        for p in cfg["paths"]
    ]
    assert paths and all(p.startswith(topics.STATUS + ".") for p in paths)
    assert {p.split(".", 1)[1] for p in paths} <= set(STATUS_SCHEMA["properties"])
    assert "/status.battery_wh" in paths
    assert panels["RosOut!log"]["topicToRender"] == topics.LOG


def test_cli_layout_prints_it(capsys: pytest.CaptureFixture[str]) -> None:
    from auvplan.export.layout import layout

    with pytest.raises(SystemExit) as exc:
        main(["layout"])
    assert exc.value.code == 0
    assert json.loads(capsys.readouterr().out) == layout()


# ---------------------------------------------------------------------- CLI
def test_cli_run_mcap_and_export_from_the_json_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run_mcap = tmp_path / "run.mcap"
    with pytest.raises(SystemExit) as exc:
        main(["run", "pipeline-current", "--json", "--mcap", str(run_mcap)])
    assert exc.value.code == 0
    captured = capsys.readouterr()
    log_json = tmp_path / "run.json"
    log_json.write_text(captured.out)
    assert f"wrote {run_mcap}" in captured.err

    again = tmp_path / "again.mcap"
    with pytest.raises(SystemExit) as exc:
        main(["export", str(log_json), "--mcap", str(again)])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"wrote {again}"
    (s1, _, _), m1 = _read_mcap(run_mcap)
    (s2, _, _), m2 = _read_mcap(again)
    assert s1.statistics.channel_message_counts == s2.statistics.channel_message_counts
    assert [m.data for _, _, m in m1] == [m.data for _, _, m in m2]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--mcap", "{d}"], "--mcap: '{d}' is a directory"),
        (["--mcap", "{d}/missing/run.mcap"], "--mcap: directory '{d}/missing' does not exist"),
        (["--mcap", "{d}/file.txt/run.mcap"], "--mcap: '{d}/file.txt' is not a directory"),
        (["--rosbag2", "{d}/file.txt"], "--rosbag2: '{d}/file.txt' exists"),
        (["--rosbag1", "{d}"], "--rosbag1: '{d}' is a directory"),
        (["--mcap", "{d}/a", "--rosbag1", "{d}/a"], "give each a different path"),
        (["--port", "9000"], "--port: only with --live"),
        (["--realtime", "2"], "--realtime: only with --live"),
        (["--live", "--realtime", "0"], "--realtime: must be a factor > 0"),
    ],
)
def test_cli_bad_export_arguments_exit_2_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    (tmp_path / "file.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.iterdir())
    argv = ["run", "pipeline-nominal", *[a.format(d=tmp_path) for a in args]]
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr()
    assert message.format(d=tmp_path) in err.err
    assert err.out == "" and "Traceback" not in err.err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "cannot read the run log"),
        ("{not json", "not a run log (invalid JSON"),
        ('{"scenario": "x"}', "run log: field 'mission_type' is missing"),
    ],
)
def test_cli_export_bad_log_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str | None, message: str
) -> None:
    log = tmp_path / "log.json"
    if content is not None:
        log.write_text(content)
    with pytest.raises(SystemExit) as exc:
        main(["export", str(log), "--mcap", str(tmp_path / "out.mcap")])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "out.mcap").exists()


def test_cli_export_needs_an_output(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["export", "whatever.json"])
    assert exc.value.code == 2
    assert "give at least one of --mcap, --rosbag2, --rosbag1" in capsys.readouterr().err


def test_export_of_an_unknown_mission_says_what_it_assumed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = _json(run_log("pipeline-current"))
    data["scenario"] = "my own mission"
    log = tmp_path / "log.json"
    log.write_text(json.dumps(data))
    out = tmp_path / "out.mcap"
    with pytest.raises(SystemExit) as exc:
        main(["export", str(log), "--mcap", str(out)])
    assert exc.value.code == 0
    assert "10 s steps, 1 m cells and no camera view assumed" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["export", str(log), "--mcap", str(out), "--mission", "pipeline-current", "-q"])
    assert exc.value.code == 0
    assert capsys.readouterr() == ("", "")


def test_demo_writes_one_mcap_per_run_with_the_scenario_parameters(tmp_path: Path) -> None:
    from auvplan.export.mcap import write_run_mcap

    log = run_log("pipeline-camera-loss")
    path = write_run_mcap(log, tmp_path / "pipeline-camera-loss.mcap", mission=log.scenario)
    _, messages = _read_mcap(path)
    vehicle = [m for _, ch, m in messages if ch.topic == topics.SCENE_VEHICLE]
    assert len(vehicle) == 2  # the camera view, then its removal when the camera fails


def test_a_missing_viz_extra_is_a_user_error_before_any_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import importlib.util

    from auvplan.export import outputs

    real = importlib.util.find_spec
    monkeypatch.setattr(
        outputs.importlib.util,
        "find_spec",
        lambda name, *a: None if name in ("foxglove", "rosbags") else real(name, *a),
    )
    for argv in (
        ["run", "pipeline-nominal", "--mcap", str(tmp_path / "x.mcap")],
        ["run", "pipeline-nominal", "--live"],
        ["run", "pipeline-nominal", "--rosbag2", str(tmp_path / "bag")],
        ["demo", "--mcap", "--out", str(tmp_path / "demo"), "--seeds", "0", "-q"],
    ):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2, argv
        assert "pip install 'auvplan[viz]'" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_an_unwritable_directory_is_a_user_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """A directory the user may not write to (root may write anywhere, so the permission
    answer is the operating system's as an unprivileged user would get it)."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    real_access = os.access

    def access(path: Any, mode: int, *args: Any, **kwargs: Any) -> bool:
        if Path(path) == locked and mode & os.W_OK:
            return False
        return real_access(path, mode, *args, **kwargs)

    monkeypatch.setattr(os, "access", access)
    try:
        with pytest.raises(SystemExit) as exc:
            main(["run", "pipeline-nominal", "--mcap", str(locked / "run.mcap")])
        assert exc.value.code == 2
        assert f"--mcap: cannot write to directory '{locked}'" in capsys.readouterr().err
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


def test_the_exported_scene_is_the_reports_scene_description() -> None:
    """One description: the Foxglove world layer is the report's scene, in metres, z up."""
    from auvplan.report.scene import build_scene

    log = run_log("pipeline-current")
    tl = build_timeline(log, SceneParams(cell_size_m=2.0))
    world = {e.id: e for e in tl.scene("world")[0].entities}
    scene = build_scene(log).to_metres(2.0)
    assert world["pipeline"].lines[0].points == tuple((x, y, -z) for x, y, z in scene.pipeline)
    (box,) = world["current/0"].boxes
    cur = scene.currents[0].box
    assert box.size == pytest.approx(cur.size)
    assert box.centre == pytest.approx((cur.centre[0], cur.centre[1], -cur.centre[2]))
