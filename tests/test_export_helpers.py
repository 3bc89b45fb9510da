"""Shared helpers of the export tests (no tests here): run logs of bundled scenarios
(cached per session), a Foxglove protobuf decoder built from an MCAP schema, free ports."""

from __future__ import annotations

import functools
import socket
import time
from typing import Any

from auvplan.export.scene import SceneParams
from auvplan.mission.mission import load_mission
from auvplan.sim.log import RunLog
from auvplan.sim.runner import run_mission
from auvplan.world.frames import DEFAULT_CELL_SIZE_M


@functools.cache
def run_log(scenario: str) -> RunLog:
    return run_mission(load_mission(scenario))


@functools.cache
def params(scenario: str) -> SceneParams:
    return SceneParams.from_mission(load_mission(scenario))


def position(cell: Any, cell_size: float = DEFAULT_CELL_SIZE_M) -> tuple[float, float, float]:
    """A cell's centre in the world frame: x east, y north, z up = -depth; by default at
    the map's default cell size (world.cell_size_m, 5 m), which every bundled scenario has."""
    return (cell[0] * cell_size, cell[1] * cell_size, -cell[2] * cell_size)


def protobuf_decoder(schema_name: str, schema_data: bytes) -> Any:
    """A FromString for the protobuf message `schema_name` of an MCAP schema record (a
    serialized FileDescriptorSet)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet.FromString(schema_data)
    pool = descriptor_pool.DescriptorPool()
    pending = list(fds.file)
    while pending:  # add each file after the files it imports
        progress = False
        for f in list(pending):
            try:
                pool.Add(f)
            except TypeError:
                continue
            pending.remove(f)
            progress = True
        if not progress:
            raise AssertionError(f"cannot build the descriptors of {schema_name}")
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
    return cls.FromString


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def port_is_free(port: int, wait_s: float = 10.0) -> bool:
    """Whether nothing listens on 127.0.0.1:`port` (SO_REUSEADDR: closed connections in
    TIME_WAIT do not count), waiting up to `wait_s` for a closing server to let go."""
    deadline = time.monotonic() + wait_s
    while True:
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                s.bind(("127.0.0.1", port))
                s.listen()
            except OSError:
                if time.monotonic() > deadline:
                    return False
            else:
                return True
        time.sleep(0.05)
