"""What the CLI asks of the exports: check the targets before a run, then write them.

`Outputs.check` raises AuvplanError (exit 2) for a missing optional dependency, a target
that is a directory, a directory that does not exist or cannot be written, and a ROS 2 bag
directory that exists already, so a long run never ends in a write error; `Outputs.write`
writes every file atomically (export/files.py).
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auvplan.errors import AuvplanError
from auvplan.export import files
from auvplan.export.scene import SceneParams, Timeline, build_timeline
from auvplan.sim.log import RunLog

__all__ = ["Outputs", "require", "scene_params"]

_NEEDS = {
    "--mcap": ("foxglove", "foxglove-sdk"),
    "--live": ("foxglove", "foxglove-sdk"),
    "--rosbag2": ("rosbags", "rosbags"),
    "--rosbag1": ("rosbags", "rosbags"),
}


def require(option: str) -> None:
    """Raise AuvplanError when the package `option` needs is not installed."""
    module, dist = _NEEDS[option]
    if importlib.util.find_spec(module) is None:
        raise AuvplanError(
            f"{option} needs the optional dependency {dist}: pip install 'auvplan[viz]'"
        )


@dataclass
class Outputs:
    """The files one run is exported to (None: not asked for)."""

    mcap: Path | None = None
    rosbag2: Path | None = None
    rosbag1: Path | None = None

    def wanted(self) -> bool:
        return any(p is not None for p in (self.mcap, self.rosbag2, self.rosbag1))

    def check(self) -> None:
        """Dependencies and targets, before the run (AuvplanError names the option)."""
        targets = [p for p in (self.mcap, self.rosbag2, self.rosbag1) if p is not None]
        resolved = [p.resolve() for p in targets]
        if len(set(resolved)) != len(resolved):
            raise AuvplanError("--mcap, --rosbag2, --rosbag1: give each a different path")
        if self.mcap is not None:
            require("--mcap")
            files.check_file_target(self.mcap, "--mcap")
        if self.rosbag2 is not None:
            require("--rosbag2")
            files.check_dir_target(self.rosbag2, "--rosbag2")
        if self.rosbag1 is not None:
            require("--rosbag1")
            files.check_file_target(self.rosbag1, "--rosbag1")

    def write(
        self, log: RunLog, params: SceneParams, timeline: Timeline | None = None
    ) -> list[Path]:
        """Write every file asked for; returns their paths. A failure leaves no part of the
        file that failed (and the files written before it, whole)."""
        tl = timeline if timeline is not None else build_timeline(log, params)
        written: list[Path] = []
        if self.mcap is not None:
            from auvplan.export.mcap import write_mcap

            written.append(write_mcap(tl, self.mcap, log))
        if self.rosbag2 is not None:
            from auvplan.export.ros import write_rosbag2

            written.append(write_rosbag2(tl, self.rosbag2))
        if self.rosbag1 is not None:
            from auvplan.export.ros import write_rosbag1

            written.append(write_rosbag1(tl, self.rosbag1))
        return written


def scene_params(log: RunLog, mission: Any | None = None) -> tuple[SceneParams, str | None]:
    """The scene parameters of a saved run log: from `mission` (a loaded Mission) if
    given, else from the bundled scenario of the log's name if there is one, else the
    defaults (10 s steps, 1 m cells, no camera field of view). The second value is a note
    for the user when the defaults were taken."""
    if mission is not None:
        return SceneParams.from_mission(mission), None
    from auvplan.mission.mission import bundled_scenarios, load_mission

    if log.scenario in bundled_scenarios():
        return SceneParams.from_mission(load_mission(log.scenario)), None
    note = (
        f"'{log.scenario}' is not a bundled scenario: 10 s steps, 1 m cells and no camera "
        "view assumed (give the mission file with --mission)"
    )
    return SceneParams(), note
