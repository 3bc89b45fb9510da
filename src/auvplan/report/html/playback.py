"""Playing a continuous run back on a time slider.

A run whose scene has a sampled path (``build_scene(log, cell_size_m)`` of a continuous
run: one pose a second, with its time and yaw) gets, in the 3D view, the vehicle's pose at
time t (a dot with a line along its yaw), the camera's field of view at t (the horizontal
fan it sees, while the camera works) and the sea currents that flow at t (a current that
appears during the run is hidden before its step); in the timeline, a cursor at t. The
page puts a slider (and a play button) above the 3D view: moving it, or clicking the
timeline, sets t, and the pose, the camera's view, the currents and the cursor follow.

The geometry at t is that of the scene description: the poses are the scene's samples, the
fan is :meth:`~auvplan.report.scene.CameraView.footprint` (the script below computes the
same fan in the browser), the currents' steps and the step length are the scene's; a
whale mission also shows the whale at t (its position after the steps done by then). A grid
run has no slider (its path has no times).
"""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

from auvplan.report.html.common import VEHICLE, WHALE
from auvplan.report.scene import Scene

if TYPE_CHECKING:  # pragma: no cover
    from plotly.graph_objects import Figure

__all__ = [
    "CAMERA",
    "add_pose_traces",
    "cursor_shape",
    "playable",
    "player_html",
    "player_script",
]

CAMERA = "#e0a800"
FAN_POINTS = 16


def playable(scene: Scene) -> bool:
    """Whether the scene can be played back: a sampled path with times and yaws."""
    path = scene.vehicle
    return bool(path.times) and len(path.yaws) == len(path.points) == len(path.times)


def add_pose_traces(fig: Figure, scene: Scene) -> None:
    """The pose and the camera's fan at t = 0 (moved by the page's script), tagged
    ``meta.role`` "pose" and "camera"."""
    import plotly.graph_objects as go

    if not playable(scene):
        return
    point, yaw = scene.vehicle.points[0], scene.vehicle.yaws[0]
    fig.add_trace(
        go.Scatter3d(
            **_pose_xyz(scene, point, yaw),
            mode="lines+markers",
            line={"color": "black", "width": 6},
            marker={"size": [10, 0], "color": VEHICLE, "line": {"color": "black", "width": 1}},
            name="vehicle at t",
            hoverinfo="skip",
            meta={"role": "pose"},
        )
    )
    whale = _whale_at(scene)
    if whale:
        first = next((p for p in whale if p is not None), None)
        fig.add_trace(
            go.Scatter3d(
                x=[None if first is None else first[0]],
                y=[None if first is None else first[1]],
                z=[None if first is None else first[2]],
                mode="markers",
                marker={"size": 10, "color": WHALE, "line": {"color": "black", "width": 1}},
                name="whale at t",
                hoverinfo="skip",
                meta={"role": "whale"},
            )
        )
    if scene.camera is not None:
        fan = scene.camera.footprint(point, yaw, FAN_POINTS)
        fig.add_trace(
            go.Mesh3d(
                x=[p[0] for p in fan],
                y=[p[1] for p in fan],
                z=[p[2] for p in fan],
                i=[0] * FAN_POINTS,
                j=list(range(1, FAN_POINTS + 1)),
                k=list(range(2, FAN_POINTS + 2)),
                color=CAMERA,
                opacity=0.35,
                name="camera view at t",
                showlegend=True,
                hoverinfo="skip",
                meta={"role": "camera"},
            )
        )


def _whale_at(scene: Scene) -> list[Any]:
    """The whale's position after each step (index: steps done), None where unknown."""
    if scene.whale is None:
        return []
    return [None if p is None else [round(v, 3) for v in p] for p in scene.whale.positions]


def _pose_xyz(scene: Scene, point: Any, yaw: float) -> dict[str, list[float]]:
    import math

    reach = 1.5 * scene.pitch
    tip = (point[0] + reach * math.cos(yaw), point[1] + reach * math.sin(yaw), point[2])
    return {"x": [point[0], tip[0]], "y": [point[1], tip[1]], "z": [point[2], tip[2]]}


def cursor_shape(scene: Scene) -> dict[str, Any] | None:
    """The timeline's cursor at t = 0 (x in steps), named "time-cursor"."""
    if not playable(scene):
        return None
    return {
        "type": "line",
        "name": "time-cursor",
        "xref": "x",
        "yref": "paper",
        "x0": 0.0,
        "x1": 0.0,
        "y0": 0.0,
        "y1": 1.0,
        "line": {"color": "#111111", "width": 2},
    }


def _data(scene: Scene) -> dict[str, Any]:
    path = scene.vehicle
    cam = scene.camera
    step_s = scene.step_s or 1.0
    return {
        "t": [round(t, 3) for t in path.times],
        "x": [round(p[0], 3) for p in path.points],
        "y": [round(p[1], 3) for p in path.points],
        "z": [round(p[2], 3) for p in path.points],
        "yaw": [round(a, 4) for a in path.yaws],
        "step_s": step_s,
        "reach": 1.5 * scene.pitch,
        "fan": FAN_POINTS,
        "whale": _whale_at(scene),
        "camera": None
        if cam is None
        else {
            "range": cam.range_m,
            "fov": cam.fov_deg,
            "lost_t": None if cam.lost_step is None else cam.lost_step * step_s,
        },
    }


_SCRIPT = """
(function () {
  var D = %(data)s;
  var scene = document.getElementById("scene-plot");
  var timeline = document.getElementById("timeline-plot");
  var slider = document.getElementById("time-slider");
  var label = document.getElementById("time-label");
  var button = document.getElementById("time-play");
  var n = D.t.length, pending = false, timer = null;
  function find(gd, role) {
    var out = [];
    (gd.data || []).forEach(function (tr, i) {
      if (tr.meta && tr.meta.role === role) { out.push(i); }
    });
    return out;
  }
  function fan(i) {
    var half = D.camera.fov * Math.PI / 360, yaw = D.yaw[i], xs = [D.x[i]], ys = [D.y[i]],
        zs = [D.z[i]];
    for (var k = 0; k <= D.fan; k++) {
      var a = yaw - half + 2 * half * k / D.fan;
      xs.push(D.x[i] + D.camera.range * Math.cos(a));
      ys.push(D.y[i] + D.camera.range * Math.sin(a));
      zs.push(D.z[i]);
    }
    return [xs, ys, zs];
  }
  function show(i) {
    pending = false;
    var t = D.t[i], yaw = D.yaw[i];
    label.textContent = "t = " + t.toFixed(0) + " s (step " + Math.floor(t / D.step_s) + ")";
    var pose = find(scene, "pose"), cam = find(scene, "camera"), cur = find(scene, "current");
    if (pose.length) {
      Plotly.restyle(scene, {
        x: [[D.x[i], D.x[i] + D.reach * Math.cos(yaw)]],
        y: [[D.y[i], D.y[i] + D.reach * Math.sin(yaw)]],
        z: [[D.z[i], D.z[i]]]
      }, pose);
    }
    if (cam.length && D.camera) {
      var f = fan(i), on = D.camera.lost_t === null || t < D.camera.lost_t;
      Plotly.restyle(scene, {x: [f[0]], y: [f[1]], z: [f[2]], visible: on}, cam);
    }
    var wh = find(scene, "whale");
    if (wh.length && D.whale.length) {
      var w = D.whale[Math.min(D.whale.length - 1, Math.floor(t / D.step_s + 1e-9))];
      Plotly.restyle(scene, {x: [[w ? w[0] : null]], y: [[w ? w[1] : null]],
                             z: [[w ? w[2] : null]]}, wh);
    }
    if (cur.length) {
      var vis = cur.map(function (k) {
        var s = scene.data[k].meta.step;
        var was = scene.data[k].visible;
        if (s !== null && s * D.step_s > t) { return false; }
        return was === "legendonly" ? "legendonly" : true;
      });
      Plotly.restyle(scene, {visible: vis}, cur);
    }
    var shapes = (timeline.layout && timeline.layout.shapes) || [];
    for (var k = 0; k < shapes.length; k++) {
      if (shapes[k].name === "time-cursor") {
        var upd = {};
        upd["shapes[" + k + "].x0"] = t / D.step_s;
        upd["shapes[" + k + "].x1"] = t / D.step_s;
        Plotly.relayout(timeline, upd);
      }
    }
    slider.setAttribute("aria-valuetext", label.textContent);
    scene.setAttribute("data-time", String(t));
  }
  function request() {
    if (!pending) { pending = true; requestAnimationFrame(function () { show(+slider.value); }); }
  }
  function stop() {
    if (timer !== null) { clearInterval(timer); timer = null; }
    button.textContent = "play";
  }
  slider.addEventListener("input", request);
  slider.addEventListener("change", request);
  button.addEventListener("click", function () {
    if (timer !== null) { stop(); return; }
    if (+slider.value >= n - 1) { slider.value = 0; }
    button.textContent = "pause";
    var stride = Math.max(1, Math.round(n / 400));
    timer = setInterval(function () {
      var v = Math.min(n - 1, +slider.value + stride);
      slider.value = v; request();
      if (v >= n - 1) { stop(); }
    }, 50);
  });
  timeline.on && timeline.on("plotly_click", function (ev) {
    if (!ev || !ev.points || !ev.points.length) { return; }
    var t = (+ev.points[0].x) * D.step_s, best = 0;
    for (var i = 0; i < n; i++) { if (D.t[i] <= t + 1e-6) { best = i; } }
    stop(); slider.value = best; request();
  });
  show(0);
})();
"""


def player_html(scene: Scene) -> str:
    """The slider, its label and the play button (above the 3D view)."""
    n = len(scene.vehicle.times)
    end = scene.vehicle.times[-1] if n else 0.0
    return (
        '<div class="player" id="player">'
        '<button type="button" id="time-play">play</button>'
        f'<input type="range" id="time-slider" min="0" max="{max(0, n - 1)}" value="0" '
        f'step="1" aria-label="time">'
        '<span id="time-label" class="time-label">t = 0 s (step 0)</span>'
        f'<span class="note">of {end:,.0f} s</span>'
        "</div>"
    )


def player_script(scene: Scene) -> str:
    """The script that moves the pose, the camera's fan, the currents and the cursor with
    the slider (after both plots' scripts)."""
    data = json.dumps(_data(scene), separators=(",", ":"))
    data = data.replace("</", "<\\/")
    return f"<script>{_SCRIPT % {'data': data}}</script>"
