"""The whale trackers a mission can choose (`mission.tracker`), by name."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from auvplan.adapter.adapter import MissionAdapter
from auvplan.following import WhaleFollower
from auvplan.following_belief import BeliefFollower
from auvplan.mission.mission import Mission
from auvplan.mission.schema import WhaleMission

TRACKERS: dict[str, Callable[[Mission, MissionAdapter, Any], WhaleFollower]] = {
    "thesis": WhaleFollower,
    "belief": BeliefFollower,
}
"""The whale trackers by `mission.tracker`; a new tracker is one class and one entry."""


def make_tracker(mission: Mission, adapter: MissionAdapter, record: object) -> WhaleFollower:
    """The tracker a whale mission asks for (`mission.tracker`)."""
    spec = mission.spec.mission
    assert isinstance(spec, WhaleMission), "only whale missions track a target"
    return TRACKERS[spec.tracker](mission, adapter, record)
