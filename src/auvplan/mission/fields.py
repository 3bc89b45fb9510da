"""The mission file's shared field types: the strict base model, bounded scalars, a box of
cells and a current's spec.

They live apart from mission/schema.py so that the event kinds (mission/events/, one
module each) can build their specs on them while the schema builds its ``Event`` union
from the events' registry. Imports: pydantic only (importing the schema stays light).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, Strict, model_validator

MAX_STEPS = 1_000_000  # any count of steps (115 days of 10 s steps)
MAX_COORDINATE = 10_000  # |coordinate| of a cell (the geometry check wants it in the world)

Coordinate = Annotated[int, Strict(), Field(ge=-MAX_COORDINATE, le=MAX_COORDINATE)]
Point = tuple[Coordinate, Coordinate, Coordinate]
Direction = Literal["+x", "-x", "+y", "-y", "up", "down"]
Int = Annotated[int, Strict()]  # no booleans, floats or strings
Real = Annotated[float, Strict()]  # an int or a float; no booleans or strings
Probability = Annotated[float, Strict(), Field(ge=0.0, le=1.0)]
CapabilityName = Annotated[str, Field(min_length=1, max_length=100)]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Box(_Strict):
    """An inclusive box of cells, lo..hi on each axis."""

    lo: Point = Field(description="the low corner, a cell inside the world")
    hi: Point = Field(description="the high corner, a cell inside the world, >= lo")

    @model_validator(mode="after")
    def _ordered(self) -> Box:
        for axis in range(3):
            if self.lo[axis] > self.hi[axis]:
                raise ValueError(f"lo {list(self.lo)} must not exceed hi {list(self.hi)}")
        return self

    @property
    def volume(self) -> int:
        """The number of cells in the box."""
        return (
            (self.hi[0] - self.lo[0] + 1)
            * (self.hi[1] - self.lo[1] + 1)
            * (self.hi[2] - self.lo[2] + 1)
        )


class CurrentSpec(Box):
    direction: Direction
    strength: Probability = Field(description="push probability per step; in [0, 1]")
    speed_mps: Real | None = Field(
        default=None,
        ge=0.0,
        le=10.0,
        description="continuous mode: the flow's speed in m/s (default strength * "
        "cell_size_m / step_seconds); grid mode ignores it; in [0, 10]",
    )
    name: str = Field(
        default="current", max_length=200, description="a label; at most 200 characters"
    )
