"""An interactive report of one mission run: one self-contained HTML page.

`write_html` writes a page that a browser opens offline: plotly.js is inlined in the page,
and no script, style sheet, font or image is fetched from anywhere. It shows

* the key figures of the run (outcome, steps, energy, replans, planning time; the share of
  the pipeline inspected, or how long the whale was followed);
* a rotatable 3D view of the mission: the vehicle's path (hover: step, primitive, action,
  heading, battery), the pipeline, sea currents (translucent boxes with an arrow along the
  flow), obstacles, the whale's path, the mission area, replan points (numbered), faults
  and the emergency surface point; depth grows downwards (z = 0, the surface, on top);
* a timeline over the steps: the primitive being executed, the mission adapter's calls
  (hover: cause, time, states, algorithm), faults and perceptions, steps pushed by a
  current, the battery and, for whale missions, the distance to the whale;
* the summary table (the fields of :func:`auvplan.report.summary.summary_row`), the list
  of replans, the events and the plans.

The package's modules, one piece each:

* ``scene3d``: the 3D view, plotly traces drawn from the run's scene description
  (:mod:`auvplan.report.scene`, which the figures and the Foxglove export draw too);
* ``timeline``: the timeline's lanes and panels;
* ``page``: the page assembled around them (heading, tiles, legend, tables);
* ``common``: the colours, the font and the hover-text helpers they share;
* ``playback``: a continuous run's time slider (the pose, the camera's fan and the
  timeline's cursor at time t, and the page's script that moves them);
* ``style.css``: the page's style sheet, package data, inlined into every page.

Only the :class:`~auvplan.sim.log.RunLog` is read. plotly is imported inside the functions,
so importing this package stays light. The file is written atomically.
"""

from __future__ import annotations

from pathlib import Path

from auvplan.report import atomic_write_text
from auvplan.report.html.page import render_html
from auvplan.report.html.scene3d import scene_figure
from auvplan.report.html.timeline import timeline_figure
from auvplan.report.scene import Scene
from auvplan.sim.log import RunLog

__all__ = ["render_html", "scene_figure", "timeline_figure", "write_html"]


def write_html(
    log: RunLog, path: str | Path, title: str | None = None, scene: Scene | None = None
) -> Path:
    """Write the interactive report of `log` to `path` (one self-contained HTML file,
    atomically). `title` replaces the page's heading (default: the scenario's name);
    `scene` the scene description drawn (default: built from `log`). Returns the path."""
    target = Path(path)
    atomic_write_text(target, render_html(log, title, scene))
    return target
