"""The live Foxglove server (`auvplan run --live`): a WebSocket client (the `websockets`
package) speaks the Foxglove WebSocket protocol to it on 127.0.0.1: it reads the server
info and the advertised channels, subscribes to the pose channel and receives the run's
messages, in order, as binary message frames. The server shuts down cleanly."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pytest
import websockets

from auvplan.errors import AuvplanError
from auvplan.export import topics
from auvplan.export.live import LiveServer
from auvplan.export.scene import build_timeline
from test_export_helpers import free_port, params, port_is_free, position, protobuf_decoder, run_log

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
OP_MESSAGE_DATA = 0x01
QUIET_S = 1.5  # the stream has ended when nothing came for this long (not a timing check)


async def _subscribe_and_receive(
    url: str, topic: str, want: int, connect_s: float = 20.0
) -> tuple[dict[str, Any], list[tuple[int, bytes]]]:
    """Connect, subscribe to `topic`, collect `want` message frames (log time, payload) or
    what came until the stream went quiet; also returns the advertised channel."""
    deadline = time.monotonic() + connect_s
    while True:
        try:
            ws = await websockets.connect(url, subprotocols=SUBPROTOCOLS, open_timeout=5)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.1)
    async with ws:
        assert ws.subprotocol in SUBPROTOCOLS
        info = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert info["op"] == "serverInfo"
        channels: dict[str, Any] = {}
        while topic not in channels:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 10))
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        chan = channels[topic]
        await ws.send(
            json.dumps({"op": "subscribe", "subscriptions": [{"id": 7, "channelId": chan["id"]}]})
        )
        got: list[tuple[int, bytes]] = []
        while len(got) < want:
            try:
                frame = await asyncio.wait_for(ws.recv(), QUIET_S if got else 20)
            except TimeoutError:
                break
            if isinstance(frame, bytes) and frame[0] == OP_MESSAGE_DATA:
                sub, t_ns = struct.unpack_from("<IQ", frame, 1)
                assert sub == 7
                got.append((t_ns, frame[13:]))
        # nothing beyond the run's messages: no duplicates
        try:
            while True:
                frame = await asyncio.wait_for(ws.recv(), 0.3)
                if isinstance(frame, bytes) and frame[0] == OP_MESSAGE_DATA:
                    got.append((struct.unpack_from("<Q", frame, 5)[0], frame[13:]))
        except TimeoutError:
            pass
        return {**chan, "all": channels}, got


def _check_poses(chan: dict[str, Any], got: list[tuple[int, bytes]], scenario: str) -> None:
    import base64

    log = run_log(scenario)
    assert chan["schemaName"] == "foxglove.PoseInFrame" and chan["encoding"] == "protobuf"
    decode = protobuf_decoder(chan["schemaName"], base64.b64decode(chan["schema"]))
    dt = round(params(scenario).step_seconds * 1e9)
    assert [t for t, _ in got] == [k * dt for k in range(log.steps + 1)]
    for (_, data), cell in zip(got, log.trajectory, strict=True):
        p = decode(data).pose.position
        assert (p.x, p.y, p.z) == position(cell)
    assert set(chan["all"]) == set(topics.FOXGLOVE)


def test_live_server_streams_the_run_in_order_to_early_and_late_clients() -> None:
    scenario = "pipeline-nominal"
    log = run_log(scenario)
    n = log.steps + 1
    tl = build_timeline(log, params(scenario))
    server = LiveServer(port=0).start()
    port = server.port
    assert server.url == f"ws://127.0.0.1:{port}"
    started = threading.Event()

    def serve() -> None:
        started.wait(30)
        server.publish(tl, realtime=2000.0)  # paced: the early client sees it live
        server.hold()

    thread = threading.Thread(target=serve)
    thread.start()
    try:

        async def go() -> None:
            await asyncio.sleep(0.3)
            started.set()

        async def early() -> Any:
            return await _subscribe_and_receive(server.url, topics.POSE, n)

        # a client there from the start sees the run live, in order
        (chan, got), _ = asyncio.run(_both(early(), go()))
        _check_poses(chan, got, scenario)

        # a client that comes after the run (alone on the channel) gets all of it, in order
        chan, got = asyncio.run(_subscribe_and_receive(server.url, topics.POSE, n))
        _check_poses(chan, got, scenario)

        # a client that joins another one gets the latest pose (the other sees no history twice)
        async def shared() -> tuple[Any, Any]:
            # the first client stays on (it waits for one message more than the run has)
            first = asyncio.create_task(_subscribe_and_receive(server.url, topics.POSE, n + 1))
            await asyncio.sleep(0.5)
            second = await _subscribe_and_receive(server.url, topics.POSE, 1)
            return await first, second

        (_, got_first), (_, got_second) = asyncio.run(shared())
        assert [t for t, _ in got_first][:n] == [t for t, _ in got][:n]
        dt = round(params(scenario).step_seconds * 1e9)
        assert [t for t, _ in got_second] == [(n - 1) * dt]
    finally:
        started.set()
        server.stop()
        thread.join(30)
    assert not thread.is_alive()
    assert port_is_free(port)


async def _both(a: Any, b: Any) -> tuple[Any, Any]:
    x, y = await asyncio.gather(a, b)
    return x, y


def test_a_port_in_use_is_a_user_error() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(AuvplanError, match=rf"--port: cannot serve on 127.0.0.1:{port}"):
            LiveServer(port=port).start()


def _auvplan(*args: str) -> list[str]:
    return [sys.executable, "-c", "from auvplan.cli import main; main()", *args]


def test_cli_live_serves_until_ctrl_c_and_exits_cleanly(tmp_path: Path) -> None:
    scenario = "pipeline-nominal"
    log = run_log(scenario)
    port = free_port()
    mcap = tmp_path / "run.mcap"
    proc = subprocess.Popen(
        _auvplan("run", scenario, "--live", "--port", str(port), "--mcap", str(mcap)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "120"},
    )
    try:
        chan, got = asyncio.run(
            _subscribe_and_receive(f"ws://127.0.0.1:{port}", topics.POSE, log.steps + 1, 60)
        )
        _check_poses(chan, got, scenario)
    finally:
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err  # the mission completed; Ctrl-C is how --live ends
    assert "Traceback" not in err
    assert f"serving the run on ws://127.0.0.1:{port}" in err
    assert "live server stopped" in err
    assert "completed" in out and f"wrote {mcap}" in out
    assert mcap.exists()
    assert port_is_free(port)


def test_cli_live_on_a_port_in_use_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        mcap = tmp_path / "run.mcap"
        done = subprocess.run(
            _auvplan("run", "pipeline-nominal", "--live", "--port", str(port), "--mcap", str(mcap)),
            capture_output=True,
            text=True,
            timeout=120,
        )
    assert done.returncode == 2
    assert f"--port: cannot serve on 127.0.0.1:{port} (in use)" in done.stderr
    assert "Traceback" not in done.stderr and done.stdout == ""
    assert list(tmp_path.iterdir()) == []
