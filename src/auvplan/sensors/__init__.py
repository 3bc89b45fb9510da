"""The vehicle's sensors in metres (the continuous world; frame in world/frames.py).

- camera.py: :func:`view_cone`, the one view geometry (the grid camera in
  world/perception.py uses it too), :class:`MetricCamera`, water :class:`Visibility`,
  :class:`PipelineView` (the camera looking down);
- sonar.py: :class:`MetricSonar`, obstacle boxes within range;
- navigation.py: :class:`Navigation`, pose fixes with seeded Gaussian noise.

Imports: numpy and auvplan.errors only.
"""

from auvplan.sensors.camera import (
    CLEAR_WATER,
    MetricCamera,
    PipelineSighting,
    PipelineView,
    SensorError,
    Visibility,
    VisibilityChange,
    view_cone,
    yaw_forward,
)
from auvplan.sensors.navigation import NavFix, Navigation
from auvplan.sensors.sonar import MetricSonar, SonarContact

__all__ = [
    "CLEAR_WATER",
    "MetricCamera",
    "MetricSonar",
    "NavFix",
    "Navigation",
    "PipelineSighting",
    "PipelineView",
    "SensorError",
    "SonarContact",
    "Visibility",
    "VisibilityChange",
    "view_cone",
    "yaw_forward",
]
