"""ROS 2 and ROS 1 bags of runs (`--rosbag2`, `--rosbag1`), decoded with `rosbags` (and
with Debian's ROS 1 `rosbag` where it is installed) and compared with the run log."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from auvplan.cli import main
from auvplan.errors import AuvplanError
from auvplan.export import topics
from auvplan.export.ros import write_rosbag1, write_rosbag2
from auvplan.export.scene import LogEntry, build_timeline
from test_export_helpers import params, position, run_log


def _read(path: Path) -> dict[str, list[tuple[int, str, Any]]]:
    """topic -> [(log time, msgtype, message)] in file order."""
    out: dict[str, list[tuple[int, str, Any]]] = {}
    with AnyReader([path], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for conn, t, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (t, conn.msgtype, reader.deserialize(raw, conn.msgtype))
            )
    return out


def _stamp(header: Any) -> int:
    return int(header.stamp.sec) * 10**9 + int(header.stamp.nanosec)


def _check_bag(bag: dict[str, list[tuple[int, str, Any]]], scenario: str) -> None:
    log = run_log(scenario)
    tl = build_timeline(log, params(scenario))
    expected = dict(topics.ROS2)
    if log.whale is None:
        del expected[topics.SCENE_WHALE]
    assert {t: msgs[0][1] for t, msgs in bag.items()} == expected
    n = log.steps + 1
    dt = round(params(scenario).step_seconds * 1e9)

    poses = bag[topics.POSE]
    assert len(poses) == n
    for k, ((t, _, msg), cell) in enumerate(zip(poses, log.trajectory, strict=True)):
        assert t == _stamp(msg.header) == k * dt
        assert msg.header.frame_id == "world"
        p = msg.pose.position
        assert (p.x, p.y, p.z) == position(cell)
    tfs = bag[topics.TF]
    assert len(tfs) == n
    for (_, _, msg), cell in zip(tfs, log.trajectory, strict=True):
        (tf,) = msg.transforms
        assert (tf.header.frame_id, tf.child_frame_id) == ("world", "vehicle")
        v = tf.transform.translation
        assert (v.x, v.y, v.z) == position(cell)

    status = [json.loads(m.data) for _, _, m in bag[topics.STATUS]]
    assert [s["battery_wh"] for s in status[1:]] == [r.battery_wh for r in log.step_records]
    events = [json.loads(m.data) for _, _, m in bag[topics.EVENTS]]
    assert len(events) == len(tl.of(LogEntry))
    assert [e["data"]["cause"] for e in events if e["source"] == "adapter"] == [
        r.cause for r in log.adapter_calls
    ]
    assert events[-1]["kind"] == "end" and events[-1]["data"]["outcome"] == log.outcome

    plans = bag[topics.PLAN]
    assert len(plans) == 1 + sum(1 for r in log.adapter_calls if r.cause != "initial plan")
    first = plans[0][2]
    assert first.poses and first.poses[0].pose.position.x == position(log.trajectory[0])[0]

    scene = bag[topics.SCENE]
    assert len(scene) == len(tl.scene("world"))
    markers = scene[0][2].markers
    namespaces = {m.ns for m in markers}
    if log.scene is not None and log.scene.pipeline:
        (pipe,) = [m for m in markers if m.ns == "pipeline"]
        assert pipe.type == 4 and len(pipe.points) == len(log.scene.pipeline)  # LINE_STRIP
    if log.whale is not None:
        assert "area" in namespaces
        assert len(bag[topics.SCENE_WHALE]) == n
    vehicle = bag[topics.SCENE_VEHICLE][0][2].markers
    assert {m.ns for m in vehicle} >= {"vehicle"}
    assert all(m.frame_locked and m.header.frame_id == "vehicle" for m in vehicle)

    times = [t for msgs in bag.values() for t, _, _ in msgs]
    assert min(times) == 0 and max(times) == tl.end_ns


@pytest.mark.parametrize("scenario", ["pipeline-current", "whale-p100"])
def test_rosbag2_decodes_to_the_run_log(tmp_path: Path, scenario: str) -> None:
    tl = build_timeline(run_log(scenario), params(scenario))
    bag = write_rosbag2(tl, tmp_path / "bag")
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]
    meta = (bag / "metadata.yaml").read_text()
    assert "storage_identifier: mcap" in meta and "serialization_format: cdr" in meta
    _check_bag(_read(bag), scenario)


def test_rosbag2_scene_topics_are_latched(tmp_path: Path) -> None:
    from rosbags.interfaces import QosDurability
    from rosbags.rosbag2 import Reader

    tl = build_timeline(run_log("pipeline-current"), params("pipeline-current"))
    with Reader(write_rosbag2(tl, tmp_path / "bag")) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos[topics.SCENE][0].durability == QosDurability.TRANSIENT_LOCAL
    assert qos[topics.POSE] == []


@pytest.mark.parametrize("scenario", ["pipeline-current", "whale-p100"])
def test_rosbag1_decodes_to_the_run_log(tmp_path: Path, scenario: str) -> None:
    tl = build_timeline(run_log(scenario), params(scenario))
    path = write_rosbag1(tl, tmp_path / "run.bag")
    assert path.read_bytes()[:13] == b"#ROSBAG V2.0\n"
    _check_bag(_read(path), scenario)


def test_rosbag1_reads_in_debians_rosbag(tmp_path: Path) -> None:
    import rosbag  # Debian's python3-rosbag (scripts/system-deps.sh)

    log = run_log("pipeline-current")
    path = write_rosbag1(build_timeline(log, params("pipeline-current")), tmp_path / "run.bag")
    with rosbag.Bag(str(path)) as bag:
        info = bag.get_type_and_topic_info().topics
        assert info[topics.TF].msg_type == "tf2_msgs/TFMessage"
        assert {t: i.msg_type for t, i in info.items()} == {
            t: topics.ros1_type(m) for t, m in topics.ROS2.items() if t != topics.SCENE_WHALE
        }
        got = [
            (m.pose.position.x, m.pose.position.y, m.pose.position.z)
            for _, m, _ in bag.read_messages(topics=[topics.POSE])
        ]
    assert got == [position(c) for c in log.trajectory]


def test_bag_failures_leave_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from auvplan.export import ros

    tl = build_timeline(run_log("pipeline-current"), params("pipeline-current"))
    real = ros.RosMessages.messages

    def broken(self: Any, timeline: Any) -> Any:
        for k, m in enumerate(real(self, timeline)):
            if k == 40:
                raise OSError(5, "Input/output error")
            yield m

    monkeypatch.setattr(ros.RosMessages, "messages", broken)
    with pytest.raises(AuvplanError, match="--rosbag2: cannot write"):
        write_rosbag2(tl, tmp_path / "bag")
    with pytest.raises(AuvplanError, match="--rosbag1: cannot write"):
        write_rosbag1(tl, tmp_path / "run.bag")
    assert list(tmp_path.iterdir()) == []


def test_cli_run_and_export_write_both_bags(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(
            [
                "run",
                "pipeline-current",
                "--json",
                "--rosbag2",
                str(tmp_path / "bag2"),
                "--rosbag1",
                str(tmp_path / "run.bag"),
            ]
        )
    assert exc.value.code == 0
    captured = capsys.readouterr()
    (tmp_path / "run.json").write_text(captured.out)
    _check_bag(_read(tmp_path / "bag2"), "pipeline-current")
    _check_bag(_read(tmp_path / "run.bag"), "pipeline-current")

    with pytest.raises(SystemExit) as exc:
        main(
            [
                "export",
                str(tmp_path / "run.json"),
                "--rosbag2",
                str(tmp_path / "again"),
                "--rosbag1",
                str(tmp_path / "again.bag"),
            ]
        )
    assert exc.value.code == 0
    assert _read(tmp_path / "again").keys() == _read(tmp_path / "bag2").keys()
    _check_bag(_read(tmp_path / "again.bag"), "pipeline-current")

    with pytest.raises(SystemExit) as exc:  # a bag directory is never overwritten
        main(["export", str(tmp_path / "run.json"), "--rosbag2", str(tmp_path / "again")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"--rosbag2: '{tmp_path / 'again'}' exists" in err
