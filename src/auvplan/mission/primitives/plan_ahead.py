"""planAhead: the end of a plan that covers only the next stretch of the route; asks the
mission adapter for the stretch after it. Instant.

No parameters. The mission adapter ends a plan with it instead of ``surface`` when it plans
a long route one stretch at a time (``adapter.horizon``, the receding horizon of
docs/missions.md); an operator's plan may end with it too, handing the rest of the mission
to the adapter from wherever the vehicle then is. Its capability check is the battery for
the way up and the reserve. With the replanner off nothing can plan the next stretch: the
mission ends as failed, with an emergency surface.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from auvplan.mission.primitives.base import Context, Decision, Primitive
from auvplan.vehicle import VehicleState

#: The cause the executive hands the task (and the run log records) on reaching planAhead.
HORIZON_REACHED = "the planned stretch is done (planAhead): plan the next stretch"


@dataclass(kw_only=True)
class PlanAhead(Primitive):
    name: ClassVar[str] = "planAhead"

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        return False

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        ctx.fail(HORIZON_REACHED)
        return Decision(None, self.describe())
