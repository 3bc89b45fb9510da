"""Mission kinds as task objects (tasks/base.py), by the mission file's `mission.type`.

A new kind of mission is one module and one line in :data:`TASKS`.
"""

from __future__ import annotations

from auvplan.adapter.adapter import MissionAdapter
from auvplan.mission.mission import Mission
from auvplan.tasks.base import RecordCall, Task, TaskPlan
from auvplan.tasks.pipeline_tracking import PipelineTracking
from auvplan.tasks.whale_tracking import WhaleTracking

TASKS: dict[str, type[Task]] = {cls.kind: cls for cls in (PipelineTracking, WhaleTracking)}
"""The task class of every mission kind (`mission.type`)."""


def make_task(mission: Mission, adapter: MissionAdapter, record: RecordCall) -> Task:
    """The task of `mission`'s kind."""
    return TASKS[mission.kind](mission, adapter, record)


__all__ = ["TASKS", "RecordCall", "Task", "TaskPlan", "make_task"]
