"""``visibility_changes``: the water turns turbid (or clears), as labs test it (SUAVE).

Fields: ``factor``, the new multiplier of the camera's range, in (0, 10] (0.25: a quarter
of the clear-water range); ``ramp_steps``, the steps over which the factor moves linearly
from its value when the event fires to ``factor`` (0: at once).

The effect
----------
* the truth: the water's visibility schedule (``WorldTruth.visibility``, an
  :class:`auvplan.sensors.Visibility` in seconds: the change at the event's time, its ramp
  ``ramp_steps`` · Δt) scales what the camera sees, R(t) = k(t) · R: the continuous camera
  (``MetricCamera.perceive(..., visibility=k)``) and the grid's (``range_cells`` · k);
* what the vehicle notices, every step (``sense``): the contrast of its images gives it
  the factor, taken as exact: ``VehicleState.camera_range_factor`` = k(t);
* the adaptation. Pipeline tracking images the pipeline up to two cells to either side
  (the reward table's width, thesis 5.2): while the camera's range k · range falls below
  PIPELINE_CAMERA_RANGE_CELLS (2 cells) the ``camera`` capability counts as lost (a note
  says why), so the executive's capability check and the adapter's existing camera-loss
  path replan the inspection with the imaging sonar; when the water clears again above 2
  cells the camera counts as working again (unless it failed outright: ``camera_fails``),
  for the next plan. Whale tracking keeps the camera: the whale is seen only within the
  shrunken range, and the stand-off band the camera's range still covers is
  :func:`standoff_in_range`, which the adapter's whale model plans with (adapter/whale.py).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

from pydantic import Field

from auvplan.mission.events.base import EventEffect, EventSpec, EventWorld, Inside
from auvplan.mission.fields import MAX_STEPS, Int, Real

if TYPE_CHECKING:
    from auvplan.mission.schema import MissionFile

PIPELINE_CAMERA_RANGE_CELLS = 2.0  # the camera images the pipeline up to 2 cells aside


class VisibilityChanges(EventSpec):
    kind: Literal["visibility_changes"]
    factor: Real = Field(gt=0.0, le=10.0, description="the camera's range multiplier; in (0, 10]")
    ramp_steps: Int = Field(
        default=0,
        ge=0,
        le=MAX_STEPS,
        description=f"steps to ramp to the factor; an int in [0, {MAX_STEPS:,}] (0: at once)",
    )

    def check(self, where: str, m: MissionFile, inside: Inside, problems: list[str]) -> None:
        if m.vehicle.sensors.camera is None:
            problems.append(
                f"{where}: visibility_changes, but vehicle.sensors.camera is not fitted"
            )

    def apply(self, world: EventWorld) -> EventEffect:
        """{factor, at_s, ramp_s, range_cells: the camera's range once ramped}."""
        from auvplan.sensors import VisibilityChange

        step_s = world.mission.energy.step_seconds
        ramp_s = self.ramp_steps * step_s
        truth = world.truth
        truth.visibility = truth.visibility.with_change(
            VisibilityChange(world.time_s, float(self.factor), ramp_s)
        )
        type(self).sense(world)
        camera = world.mission.spec.vehicle.sensors.camera
        assert camera is not None  # validated
        cells = camera.range * self.factor
        detail = (
            f"visibility to {self.factor:g}x over {ramp_s:g} s: camera range "
            f"{cells:.2f} cells ({cells * world.mission.spec.world.cell_size_m:.1f} m)"
        )
        data = {
            "factor": float(self.factor),
            "at_s": round(world.time_s, 6),
            "ramp_s": ramp_s,
            "range_cells": round(cells, 6),
        }
        return EventEffect(detail, data)

    @classmethod
    def sense(cls, world: EventWorld) -> None:
        """The camera's range factor now, and the camera capability for pipeline inspection
        (module docstring)."""
        v, mission = world.vehicle, world.mission
        k = world.truth.visibility.factor(world.time_s)
        v.camera_range_factor = k
        camera = mission.spec.vehicle.sensors.camera
        if camera is None or mission.pipeline is None:
            return
        cells = camera.range * k
        ours = v.failure_notes.get("camera", "").startswith(TURBID)
        if cells < PIPELINE_CAMERA_RANGE_CELLS and v.has("camera"):
            v.capabilities["camera"] = False
            metres = cells * mission.spec.world.cell_size_m
            v.failure_notes["camera"] = (
                f"{TURBID}: its range is {cells:.2f} cells ({metres:.1f} m), below the "
                f"{PIPELINE_CAMERA_RANGE_CELLS:g} cells pipeline inspection needs"
            )
        elif cells >= PIPELINE_CAMERA_RANGE_CELLS and ours:
            v.capabilities["camera"] = True
            del v.failure_notes["camera"]


TURBID = "turbid water"


def standoff_in_range(band: tuple[int, int], range_cells: float) -> tuple[int, int]:
    """The stand-off band (lo, hi), cells, that a camera of range `range_cells` still
    covers: hi' = min(hi, floor(range_cells)), lo' = min(lo, hi'), at least 1 cell."""
    hi = max(1, min(band[1], math.floor(range_cells)))
    return (min(band[0], hi), hi)
