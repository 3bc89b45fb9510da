"""A run served live to Foxglove: `auvplan run --live [--port N] [--realtime FACTOR]`.

The Foxglove SDK's WebSocket server (``foxglove.start_server``, protocol
``foxglove.sdk.v1``, the successor of ``foxglove.websocket.v1``) bound to 127.0.0.1 serves
the channels of export/topics.py, the same messages as the MCAP file. The run's timeline
is published in simulation time: at full speed, or paced at FACTOR times real time
(``realtime``); the server's clock (the ``time`` capability) follows the simulation.

A client that subscribes to a channel late (Foxglove opened after the run started, or a
panel added midway) is brought up to date: when it is the channel's only subscriber, it
first gets every message the channel has carried so far, in order, then the rest live;
when other clients already follow the channel (they must not see the history twice), it
gets the channel's latest message for the topics that hold state (scene, plan, pose, tf)
and the rest live. After the last message the server stays up until
:meth:`LiveServer.stop` (the CLI: Ctrl-C), so the run can still be opened.

(The SDK's Python API does not tell which sink a client is, so a message goes to every
subscriber of its channel; that is why a history is replayed only to a sole subscriber. A
subscription that lands inside a full-speed burst may get the few messages published in
the meantime before the replay of the earlier ones.)
"""

from __future__ import annotations

import queue
import threading
import time
from collections import defaultdict
from typing import Any

from auvplan.errors import AuvplanError
from auvplan.export import topics
from auvplan.export.scene import Timeline

__all__ = ["LiveServer"]

HOST = "127.0.0.1"
#: Topics whose latest message is the state (a shared late subscriber gets it).
_STATEFUL = (*topics.SCENE_TOPICS.values(), topics.PLAN, topics.POSE, topics.TF)


class _Listener:
    """The server's callbacks (on its own threads): note who follows which channel."""

    def __init__(self, server: LiveServer):
        self.server = server

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.server._subscribed(int(client.id), int(channel.id))

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        self.server._unsubscribed(int(client.id), int(channel.id))


class LiveServer:
    """A Foxglove WebSocket server on 127.0.0.1:`port` (0: any free port) for one run.

    Start it (`start`, which raises AuvplanError when the port is taken) before the run, so
    a bad port fails at once; then `publish` the timeline, `hold` until stopped, `stop`.
    All publishing happens on the thread that calls `publish` and `hold`.
    """

    def __init__(self, port: int = 8765, name: str = "auvplan"):
        self.requested_port = port
        self.name = name
        # (channel id, messages sent so far, whether others follow it) per new subscriber
        self._events: queue.Queue[tuple[int, int, bool]] = queue.Queue()
        self._history: dict[int, list[tuple[Any, int]]] = defaultdict(list)
        self._subscribers: dict[int, set[int]] = defaultdict(set)  # channel id -> clients
        self._stop = threading.Event()
        self._server: Any = None
        self._channels: Any = None
        self._context: Any = None
        self._topic_ids: dict[str, int] = {}
        self._topic_of: dict[int, str] = {}
        self._now = 0

    # -------------------------------------------------------------- lifecycle
    def start(self) -> LiveServer:
        import foxglove

        from auvplan.export.foxglove_msgs import Channels

        context = self._context = foxglove.Context()  # kept: the server lives as long as it
        self._channels = Channels(context)
        self._topic_ids = {t: ch.id() for t, ch in self._channels.by_topic.items()}
        self._topic_of = {i: t for t, i in self._topic_ids.items()}
        try:
            self._server = foxglove.start_server(
                name=self.name,
                host=HOST,
                port=self.requested_port,
                context=context,
                server_listener=_Listener(self),  # type: ignore[arg-type]
                capabilities=[foxglove.Capability.Time],
            )
        except RuntimeError as exc:
            text = str(exc)
            why = "in use" if "in use" in text.lower() else text
            raise AuvplanError(
                f"--port: cannot serve on {HOST}:{self.requested_port} ({why}); "
                "pick another port with --port"
            ) from None
        return self

    @property
    def port(self) -> int:
        return int(self._server.port) if self._server is not None else self.requested_port

    @property
    def url(self) -> str:
        return f"ws://{HOST}:{self.port}"

    def stop(self) -> None:
        """Stop publishing and shut the server down (idempotent)."""
        self._stop.set()
        if self._server is not None:
            self._server.stop()
            self._server = None

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    # -------------------------------------------------------------- publishing
    def publish(self, timeline: Timeline, realtime: float | None = None) -> bool:
        """Publish the timeline: at full speed (`realtime` None) or at `realtime` times real
        time. Returns False if stopped before the end."""
        from auvplan.export.foxglove_msgs import messages

        if self._channels is None:
            raise RuntimeError("LiveServer.start() first")
        t0_wall = time.monotonic()
        t0_sim: int | None = None
        for topic, message, t_ns in messages(timeline):
            if t0_sim is None:
                t0_sim = t_ns
            if realtime is not None:
                due = t0_wall + (t_ns - t0_sim) / 1e9 / realtime
                while not self._stop.is_set():
                    self._serve_subscriptions()
                    left = due - time.monotonic()
                    if left <= 0:
                        break
                    self._stop.wait(min(left, 0.05))
            if self._stop.is_set():
                return False
            self._serve_subscriptions()
            self._send(topic, message, t_ns)
        self._serve_subscriptions()
        return not self._stop.is_set()

    def hold(self, seconds: float | None = None) -> None:
        """Keep serving (late subscribers get the run so far) until stopped, or for
        `seconds`."""
        end = None if seconds is None else time.monotonic() + seconds
        while not self._stop.is_set() and (end is None or time.monotonic() < end):
            self._serve_subscriptions()
            self._stop.wait(0.05)

    def _send(self, topic: str, message: Any, t_ns: int) -> None:
        self._history[self._topic_ids[topic]].append((message, t_ns))
        self._channels.log(topic, message, t_ns)
        if t_ns > self._now:
            self._now = t_ns
            if self._server is not None:
                self._server.broadcast_time(t_ns)

    # the server's threads
    def _subscribed(self, client: int, cid: int) -> None:
        others = bool(self._subscribers[cid] - {client})
        self._subscribers[cid].add(client)
        self._events.put((cid, len(self._history[cid]), others))

    def _unsubscribed(self, client: int, cid: int) -> None:
        self._subscribers[cid].discard(client)

    # the publishing thread
    def _serve_subscriptions(self) -> None:
        """Bring each new subscriber up to date (see the module docstring)."""
        while True:
            try:
                cid, sent, others = self._events.get_nowait()
            except queue.Empty:
                return
            topic = self._topic_of.get(cid)
            if topic is None or sent == 0:
                continue
            history = self._history[cid][:sent]
            if others:
                history = history[-1:] if topic in _STATEFUL else []
            for message, t_ns in history:
                self._channels.log(topic, message, t_ns)
            if history and self._server is not None:
                self._server.broadcast_time(self._now)
