"""The moving primitives' common behaviour: a planned expansion, followed step by step.

heading, depth, goto and trackPipeline run an expansion: the simple actions the adapter
planned for them (`steps`), or, in an operator's plan, the steps that steer to their targets
in still water (`targets`, simulated from where the primitive starts). Each step the status
monitor compares the state reached with the expected one. Without a replanner a deviation
is met by steering back, in closed loop, to the planned state the vehicle missed; after
`adapter.patience` steps without getting there the primitive fails.

With `closed_loop` (and a target `to`) there is no expansion: the primitive steers to the
target each step, turning away from a tracked target (the whale) that comes near, and
fails after four times the straight-line number of steps (plus slack).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from auvplan.mission.primitives.base import (
    Context,
    Decision,
    PlannedStep,
    Primitive,
    energy_need,
)
from auvplan.mission.primitives.steering import steer, steer_heading
from auvplan.vehicle import VehicleState
from auvplan.world.grid import HEADING_NAMES, Cell, action_effect, chebyshev

if TYPE_CHECKING:
    from auvplan.mission.mission import Mission


@dataclass(kw_only=True)
class PlannedPrimitive(Primitive):
    """A primitive that moves the vehicle along a planned expansion (module docstring)."""

    _expansion: list[PlannedStep] = field(
        default_factory=list, init=False, compare=False, repr=False
    )
    _cursor: int = field(default=0, init=False, compare=False, repr=False)
    _deviated: bool = field(default=False, init=False, compare=False, repr=False)
    _recovering: int = field(default=0, init=False, compare=False, repr=False)
    _taken: int = field(default=0, init=False, compare=False, repr=False)
    _limit: int = field(default=0, init=False, compare=False, repr=False)

    # ------------------------------------------------------------------ the expansion
    def targets(self, cell: Cell, mission: Mission) -> list[Cell]:
        """The cells an operator's primitive steers to, in order, from `cell`."""
        return [] if self.target is None else [self.target]

    def _steer(self, cell: Cell, heading: int, target: Cell) -> int | None:
        return steer(cell, heading, target)

    def expand(self, cell: Cell, heading: int, mission: Mission) -> list[PlannedStep]:
        """Steps of the primitive from (cell, heading), simulated in still water."""
        targets = self.targets(cell, mission)
        steps: list[PlannedStep] = []
        limit = 4 * sum(mission.grid.shape)
        for target in targets:
            while len(steps) < limit * len(targets):
                a = self._steer(cell, heading, target)
                if a is None:
                    break
                delta, new_h = action_effect(a, heading)
                nxt = (cell[0] + int(delta[0]), cell[1] + int(delta[1]), cell[2] + int(delta[2]))
                cell = nxt if mission.grid.contains(nxt) else cell
                heading = int(new_h)
                steps.append(PlannedStep(a, cell, heading))
        return steps

    def energy_steps(self, vehicle: VehicleState, mission: Mission) -> list[PlannedStep]:
        if self.steps is not None:
            return list(self.steps)
        return self.expand(vehicle.cell, vehicle.heading, mission)

    # ------------------------------------------------------------------ the protocol
    def start(self, vehicle: VehicleState, ctx: Context) -> None:
        self._cursor = self._taken = self._recovering = 0
        self._deviated = False
        if self.steps is not None:
            self._expansion = list(self.steps)
        elif self.closed_loop:
            self._expansion = []
        else:
            self._expansion = self.expand(vehicle.cell, vehicle.heading, ctx.mission)

    def done(self, vehicle: VehicleState, ctx: Context) -> bool:
        if self.closed_loop:
            target = self.target
            assert target is not None, f"{self.describe()}: closed loop without a target"
            return steer(vehicle.cell, vehicle.heading, target) is None
        if self._deviated:
            missed = self._expansion[self._cursor - 1]
            if vehicle.cell != missed.cell or vehicle.heading != missed.heading:
                return False
            self._deviated, self._recovering = False, 0  # regained: resume the plan
        return self._cursor >= len(self._expansion)

    def step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        if self.closed_loop:
            return self._closed_loop_step(vehicle, ctx)
        if self._deviated:
            return self._recover(vehicle, ctx)
        planned = self._expansion[self._cursor]
        self._cursor += 1
        self._taken += 1
        return Decision(planned.action, self.describe(), planned)

    def battery_short(self, vehicle: VehicleState, ctx: Context) -> str | None:
        rest = self._expansion[self._cursor - 1 :]
        need = energy_need(rest, vehicle, ctx.mission)
        if need <= vehicle.battery_wh:
            return None
        return (
            f"capability check failed for {self.describe()}: the rest needs {need:.1f} Wh "
            f"with surfacing and reserve, {vehicle.battery_wh:.1f} Wh left"
        )

    def remaining(self) -> list[PlannedStep]:
        return self._expansion[self._cursor :]

    def on_deviation(self) -> None:
        self._deviated = True

    # ------------------------------------------------------------------ closed loop
    def _closed_loop_step(self, vehicle: VehicleState, ctx: Context) -> Decision:
        """Steer to the target, away from the tracked target when it is near; fail after
        4 times the straight-line number of steps."""
        target = self.target
        assert target is not None
        a = steer(vehicle.cell, vehicle.heading, target)
        assert a is not None  # done() said the target is not reached
        self._taken += 1
        if self._taken == 1:
            self._limit = 4 * (chebyshev(vehicle.cell, target) + 4)
        if self._taken > self._limit:
            ctx.fail(f"{self.describe()} did not reach {list(target)} in {self._limit} steps")
            return Decision(None, self.describe())
        return Decision(ctx.avoid_target(vehicle, a), self.describe(), None)

    def _recover(self, vehicle: VehicleState, ctx: Context) -> Decision:
        """No replanner: steer back in closed loop to the planned state the vehicle missed;
        give up after `patience` steps without getting there."""
        missed = self._expansion[self._cursor - 1]
        a = steer(vehicle.cell, vehicle.heading, missed.cell)
        if a is None:
            a = steer_heading(vehicle.heading, missed.heading)
        self._recovering += 1
        if a is None or self._recovering > ctx.mission.spec.adapter.patience:
            ctx.fail(
                f"{self.describe()} could not be completed: {self._recovering - 1} steps spent "
                f"steering back to {list(missed.cell)} {HEADING_NAMES[missed.heading]}, the "
                f"vehicle is at {list(vehicle.cell)}"
            )
            return Decision(None, self.describe())
        return Decision(a, self.describe(), None)
