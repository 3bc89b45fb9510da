"""A run as one MCAP file for Foxglove: `auvplan run --mcap`, `auvplan export --mcap`,
`auvplan demo --mcap`.

Written with the Foxglove SDK (``foxglove-sdk``, the ``viz`` extra): the topics of
export/topics.py with Foxglove's well-known protobuf schemas and the JSON /status, stamped
in simulation time; the run's identity as an MCAP metadata record ``auvplan``, and the run
log itself (`RunLog.to_dict()`) as the attachment ``run-log.json``. The file is written
beside the target and renamed over it when complete.
"""

from __future__ import annotations

from pathlib import Path

from auvplan.export import files
from auvplan.export.scene import Timeline
from auvplan.sim.log import RunLog

__all__ = ["write_mcap"]


def write_mcap(
    timeline: Timeline, path: str | Path, log: RunLog | None = None, option: str = "--mcap"
) -> Path:
    """Write `timeline` to the MCAP file `path` (replaced if it exists); with `log`, attach
    the run log as JSON. Returns the path."""
    import foxglove
    from foxglove.mcap import MCAPWriteOptions

    from auvplan.export.foxglove_msgs import Channels, messages

    target = Path(path)
    with files.atomic_file(target, option) as tmp:
        context = foxglove.Context()
        writer = foxglove.open_mcap(
            tmp, context=context, writer_options=MCAPWriteOptions(compression_threads=0)
        )
        try:
            channels = Channels(context)
            for topic, message, t_ns in messages(timeline):
                channels.log(topic, message, t_ns)
            writer.write_metadata("auvplan", timeline.metadata())
            if log is not None:
                from auvplan.report import json_text

                writer.attach(
                    log_time=0,
                    create_time=0,
                    name="run-log.json",
                    media_type="application/json",
                    data=json_text(log.to_dict()).encode(),
                )
            channels.close()
        finally:
            writer.close()
    return target


def write_run_mcap(log: RunLog, path: str | Path, mission: str | None = None) -> Path:
    """Write one run log as MCAP, with the scene parameters of `mission` (a bundled
    scenario's name or a mission file; None: see outputs.scene_params)."""
    from auvplan.export.outputs import scene_params
    from auvplan.export.scene import build_timeline

    spec = None
    if mission is not None:
        from auvplan.mission.mission import load_mission

        spec = load_mission(mission)
    params, _ = scene_params(log, spec)
    return write_mcap(build_timeline(log, params), path, log)
