"""The interactive HTML report: one self-contained page, built from the RunLog only.

The unit tests read the page's text and the plotly figures embedded in it. The tests marked
``browser`` load the page in a real headless Chromium (Debian's ``chromium`` and
``chromium-driver``) through selenium, wait for plotly to draw, check the browser console
and take a screenshot. Without Chromium they fail, saying what to install: the project's
test script installs it.
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from auvplan.report.html import render_html, write_html
from auvplan.sim.log import EventRecord, ReplanRecord, RunLog, SceneInfo, StepRecord

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"


def synthetic_log() -> RunLog:
    """A hand-made log with every kind of thing the page shows."""
    traj = [(1, 1, 0), (1, 1, 1), (1, 1, 2), (2, 1, 2), (3, 1, 2), (3, 2, 2), (3, 2, 1), (3, 2, 0)]
    prims = ["depth(z=2)", "depth(z=2)", "goto(x=3, y=2)", "goto(x=3, y=2)", "goto(x=3, y=2)"]
    prims += ["emergencySurface()", "emergencySurface()"]
    records = [
        StepRecord(
            i,
            prims[i],
            "down" if i < 2 else "forward",
            traj[i + 1],
            "E",
            100.0 - 3 * (i + 1),
            3.0,
            pushed=i == 3,
            whale_cell=(5, 5, 3),
            whale_perceived=i % 2 == 0,
        )
        for i in range(len(traj) - 1)
    ]
    return RunLog(
        scenario="synthetic",
        mission_type="whale_tracking",
        seed=4,
        replanner=True,
        outcome="aborted",
        reason="emergency surface: test <reason> & more",
        steps=len(records),
        energy_used_wh=21.0,
        battery_start_wh=100.0,
        trajectory=traj,
        step_records=records,
        adapter_calls=[
            ReplanRecord(
                "initial plan", 0, 0.01, 10, "value_iteration", 3, True, 12, kind="initial"
            ),
            ReplanRecord("deviation: drift <felt>", 3, 0.02, 1234, "value_iteration", 3, True, 7),
            ReplanRecord("camera failed", 5, 0.0, 0, "value_iteration", 0, False),
        ],
        events=[
            EventRecord(4, "camera_fails", "camera failed"),
            EventRecord(4, "sonar_fails", "imaging_sonar failed"),
            EventRecord(2, "perception", "whale perceived at [5, 5, 3]"),
        ],
        plan=["depth(z=2)", "goto(x=3, y=2)"],
        final_plan=["emergencySurface()"],
        scene=SceneInfo(
            size=(10, 10, 10),
            start=(1, 1, 0),
            pipeline=[(2, 2, 8), (3, 2, 8), (4, 2, 8)],
            currents=[
                {
                    "lo": [4, 4, 4],
                    "hi": [6, 6, 6],
                    "direction": [-1, 0, 0],
                    "strength": 1.0,
                    "name": "flow",
                }
            ],
            obstacles=[(7, 7, 7), (7, 8, 7)],
            area=((0, 0, 1), (9, 9, 9)),
        ),
        whale={
            "whale_path": [[5, 5, 3], [6, 5, 3], [], [7, 5, 3], [7, 5, 3], [7, 6, 3]],
            "first_perceived_step": 2,
            "tracking_steps": 2,
            "track_lost_step": 5,
            "returned_to_start": False,
            "mean_follow_distance": 2.5,
        },
    )


# ---------------------------------------------------------------------- reading the page
def figure(doc: str, div_id: str) -> dict[str, Any]:
    """The plotly figure (data, layout) drawn into `div_id`."""
    at = doc.find(f'<div id="{div_id}" class="plot"></div>')
    assert at >= 0, f"no #{div_id}"
    m = re.compile(
        r"<script>\(function \(\) \{\n  var fig = (\{.*?\});\n  Plotly\.newPlot\(\"([^\"]+)\"", re.S
    ).search(doc, at)
    assert m is not None and m.group(2) == div_id, f"no figure for #{div_id}"
    fig: dict[str, Any] = json.loads(m.group(1))
    return fig


def traces(fig: dict[str, Any], **match: Any) -> list[dict[str, Any]]:
    return [t for t in fig["data"] if all(t.get(k) == v for k, v in match.items())]


def one(fig: dict[str, Any], **match: Any) -> dict[str, Any]:
    found = traces(fig, **match)
    assert len(found) == 1, (match, [(t.get("type"), t.get("name")) for t in fig["data"]])
    return found[0]


def summary_values(doc: str) -> dict[str, str]:
    table = re.search(r'<table class="kv" id="summary-table">(.*?)</table>', doc, re.S)
    assert table is not None
    rows = re.findall(
        r'<tr data-key="([^"]+)"><th scope="row">[^<]*</th><td>([^<]*)</td></tr>', table.group(1)
    )
    return dict(rows)


def page_without_plotlyjs(doc: str) -> str:
    """The page with the inlined plotly.js library cut out (its source names URLs)."""
    start = doc.index('<script type="text/javascript">/**')
    end = doc.index("</script>", start)
    return doc[:start] + doc[end:]


# ---------------------------------------------------------------------- unit tests
def test_write_html_writes_one_file(tmp_path: Path, pipeline_log: RunLog) -> None:
    target = tmp_path / "run.html"
    path = write_html(pipeline_log, target)
    assert path == target and target.is_file()
    doc = target.read_text(encoding="utf-8")
    assert doc.startswith("<!DOCTYPE html>")
    assert doc.rstrip().endswith("</html>")
    assert "<title>tiny-pipeline | auvplan run report</title>" in doc
    assert len(doc) > 1_000_000  # plotly.js is inside
    assert [p.name for p in tmp_path.iterdir()] == ["run.html"]  # no temporary file left
    assert oct(target.stat().st_mode & 0o777) == "0o644"


def test_page_is_self_contained(pipeline_log: RunLog) -> None:
    doc = render_html(pipeline_log)
    # nothing is loaded from elsewhere: no script, style sheet, font, image or frame
    assert not re.search(r"<script\b[^>]*\bsrc\s*=", doc, re.I)
    assert not re.search(r"<link\b", doc, re.I)
    assert not re.search(r"@import", doc, re.I)
    assert not re.search(r"<(img|iframe|embed|object|source|video|audio)\b", doc, re.I)
    assert not re.search(r"url\(\s*['\"]?(https?:)?//", doc, re.I)
    assert not re.search(r"@font-face", doc, re.I)
    # plotly.js inline, exactly once; the figures drawn with it
    assert len(re.findall(r"\* plotly\.js v\d", doc)) == 1
    assert doc.count("Plotly.newPlot(") == 2
    # outside plotly.js's own source, no URL at all
    rest = page_without_plotlyjs(doc)
    assert "http://" not in rest and "https://" not in rest
    # every script element closes where it should: three (plotly.js, two figures)
    assert doc.count("<script") == doc.count("</script>") == 3


def test_scene_has_the_3d_traces(pipeline_log: RunLog) -> None:
    doc = render_html(pipeline_log)
    fig = figure(doc, "scene-plot")
    path = one(fig, type="scatter3d", name="vehicle path")
    assert len(path["x"]) == len(pipeline_log.trajectory)
    assert [path["x"][0], path["y"][0], path["z"][0]] == list(pipeline_log.trajectory[0])
    hover = path["hovertext"]
    assert hover[0].startswith("<b>start</b>")
    first = pipeline_log.step_records[0]
    assert f"<b>step {first.step}</b>" in hover[1]
    assert first.action in hover[1] and "battery" in hover[1]
    assert first.primitive.split("(")[0] in hover[1]
    one(fig, type="scatter3d", name="pipeline")
    one(fig, type="scatter3d", name="start")
    one(fig, type="scatter3d", name="end")
    assert traces(fig, type="mesh3d")  # the current's translucent box
    assert traces(fig, type="cone")  # its direction
    scene = fig["layout"]["scene"]
    lo_z, hi_z = scene["zaxis"]["range"]
    assert lo_z > hi_z  # reversed: depth grows downwards, the surface on top
    assert hi_z <= 0.0
    assert "depth" in scene["zaxis"]["title"]["text"]


def test_scene_draws_everything_of_the_synthetic_log() -> None:
    log = synthetic_log()
    fig = figure(render_html(log), "scene-plot")
    names = {t.get("name") for t in fig["data"]}
    for name in (
        "vehicle path",
        "pipeline",
        "sea current (arrow: flow)",
        "obstacles",
        "mission area",
        "whale",
        "whale perceived",
        "replan (numbered)",
        "fault / event",
        "emergency surface",
        "pushed by a current",
        "start",
        "end",
    ):
        assert name in names, name
    obstacles = one(fig, type="mesh3d", name="obstacles")
    assert len(obstacles["x"]) == 8 * len(log.scene.obstacles)  # type: ignore[union-attr]
    replans = one(fig, name="replan (numbered)")
    assert replans["text"] == ["1", "2"]  # the initial plan is not a replan
    assert "deviation: drift &lt;felt&gt;" in replans["hovertext"][0]
    faults = one(fig, name="fault / event")
    assert faults["text"] == ["camera fails, sonar fails"]  # one label per place
    whale = one(fig, type="scatter3d", name="whale")
    assert whale["x"][2] is None  # a step without a whale cell is a gap


def test_timeline_shows_replans_events_and_battery() -> None:
    log = synthetic_log()
    fig = figure(render_html(log), "timeline-plot")
    calls = one(fig, name="adapter call")
    assert calls["x"] == [r.step for r in log.adapter_calls]
    hover = calls["hovertext"]
    assert "initial plan" in hover[0]
    assert "replan 1" in hover[1] and "cause: deviation" in hover[1]
    assert "20.0 ms" in hover[1] and "1,234 states" in hover[1]
    assert "value_iteration" in hover[1] and "7 iterations" in hover[1]
    assert "NO feasible plan" in hover[2]
    faults = one(fig, name="faults, events")
    assert faults["x"] == [4, 4] and "camera_fails" in faults["hovertext"][0]
    perception = one(fig, name="perceptions")
    assert perception["x"] == [2]
    bars = one(fig, type="bar")
    assert bars["base"] == [0, 2, 5] and bars["x"] == [2, 3, 2]
    assert bars["text"] == ["depth", "goto", "emergencySurface"]
    battery = one(fig, name="battery (Wh)")
    assert battery["x"][0] == 0 and battery["y"][0] == log.battery_start_wh
    assert battery["y"][-1] == log.step_records[-1].battery_wh
    assert len(battery["x"]) == log.steps + 1
    one(fig, name="distance to whale")
    # the replans (not the initial plan) and the emergency surface as vertical lines
    shapes = fig["layout"]["shapes"]
    assert sorted({s["x0"] for s in shapes}) == [3, 5]
    titles = [
        ax.get("title", {}).get("text") for k, ax in fig["layout"].items() if k.startswith("xaxis")
    ]
    assert titles.count("step") == 1  # under the lowest panel; the x axis is shared


def test_summary_table_values(pipeline_log: RunLog, whale_log: RunLog) -> None:
    values = summary_values(render_html(pipeline_log))
    assert values["outcome"] == pipeline_log.outcome
    assert values["reason"] == pipeline_log.reason.replace("&", "&amp;")
    assert values["steps"] == str(pipeline_log.steps)
    assert values["energy_used_wh"] == f"{pipeline_log.energy_used_wh:.3f} Wh"
    n = len(pipeline_log.replans)
    assert values["replans"] == str(n)
    total = sum(r.seconds for r in pipeline_log.adapter_calls) * 1000
    assert values["planning_ms_total"] == f"{round(total, 3):.1f} ms"
    assert values["planning_ms_max"].endswith(" ms")
    assert values["inspected_fraction"].endswith("%")
    assert "tracking_steps" not in values

    w = summary_values(render_html(whale_log))
    whale = whale_log.whale or {}
    assert w["tracking_steps"] == str(whale["tracking_steps"])
    first = whale.get("first_perceived_step")
    assert w["first_perceived_step"] == ("–" if first is None else str(first))
    assert w["returned_to_start"] == ("yes" if whale["returned_to_start"] else "no")
    assert "track_lost_step" in w and "mean_follow_distance" in w
    assert "inspected_fraction" not in w


def test_replans_and_events_are_listed() -> None:
    log = synthetic_log()
    doc = render_html(log)
    table = re.search(r'<table class="grid" id="replans-table">(.*?)</table>', doc, re.S)
    assert table is not None
    rows = re.findall(r"<tr[^>]*><td>", table.group(1))
    assert len(rows) == len(log.adapter_calls)
    assert "deviation: drift &lt;felt&gt;" in table.group(1)
    assert "none found" in table.group(1)
    events = re.search(r'<table class="grid" id="events-table">(.*?)</table>', doc, re.S)
    assert events is not None
    assert events.group(1).count("<tr class=") == len(log.events)
    assert "camera fails" in events.group(1) and "imaging_sonar failed" in events.group(1)
    # the headings a reader navigates by
    for heading in ("The mission in 3D", "Timeline", "Summary", "Replans", "Events", "Legend"):
        assert f">{heading}</h" in doc, heading
    assert 'class="badge warn" id="outcome">aborted<' in doc


def test_text_from_the_log_is_escaped() -> None:
    log = synthetic_log()
    log.scenario = "evil</script><script>alert(1)</script>"
    log.adapter_calls[1].cause = "</script><img src=x onerror=alert(1)>"
    doc = render_html(log, title="<b>title</b>")
    assert doc.count("<script") == doc.count("</script>") == 3
    assert "<img" not in doc and "<b>title</b>" not in doc
    assert "&lt;b&gt;title&lt;/b&gt;" in doc
    figure(doc, "scene-plot")  # the embedded JSON still parses


def test_title_replaces_the_heading(pipeline_log: RunLog) -> None:
    doc = render_html(pipeline_log, title="Fig. 5.3 my run")
    assert "<h1>Fig. 5.3 my run " in doc
    assert "<title>Fig. 5.3 my run | auvplan run report</title>" in doc
    no_replan = copy.deepcopy(pipeline_log)
    no_replan.replanner = False
    assert "tiny-pipeline (no replanner)" in render_html(no_replan)


def test_logs_without_scene_or_steps_still_render(tmp_path: Path) -> None:
    bare = RunLog(scenario="bare", mission_type="pipeline_tracking", seed=0, replanner=False)
    doc = write_html(bare, tmp_path / "bare.html").read_text(encoding="utf-8")
    assert "The mission adapter was never called." in doc
    figure(doc, "scene-plot")
    figure(doc, "timeline-plot")
    log = synthetic_log()
    log.scene = None
    log.whale = None
    fig = figure(render_html(log), "scene-plot")
    assert one(fig, name="vehicle path")


def test_write_is_atomic(tmp_path: Path, pipeline_log: RunLog, monkeypatch: Any) -> None:
    target = tmp_path / "run.html"
    target.write_text("old", encoding="utf-8")

    def boom(*args: Any, **kwargs: Any) -> str:
        raise RuntimeError("interrupted")

    import auvplan.report.html as html_mod

    monkeypatch.setattr(html_mod, "render_html", boom)
    with pytest.raises(RuntimeError):
        write_html(pipeline_log, target)
    assert target.read_text(encoding="utf-8") == "old"
    monkeypatch.undo()
    write_html(pipeline_log, target)
    assert target.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert [p.name for p in tmp_path.iterdir()] == ["run.html"]
    with pytest.raises(OSError):
        write_html(pipeline_log, tmp_path / "missing" / "run.html")


# ---------------------------------------------------------------------- in a real browser
def missing_browser() -> str | None:
    """Why the browser tests cannot run here, or None."""
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.access(p, os.X_OK)]
    if missing:
        return (
            f"browser tests need Chromium: {', '.join(missing)} not found. Install it: "
            "apt-get install -y chromium chromium-driver (Debian's packages)"
        )
    try:
        import selenium  # noqa: F401
    except ImportError:  # pragma: no cover
        return "browser tests need selenium: pip install -e '.[dev]'"
    return None


@pytest.fixture(scope="module")
def chrome() -> Iterator[Any]:
    """A headless Chromium driven by selenium, offline: the system's chromium and
    chromedriver, never one that selenium-manager would download. Without them: the reason,
    for the test to fail with (a failure, not a skip: the test script installs them)."""
    reason = missing_browser()
    if reason is not None:
        yield reason
        return
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix="auvplan-chromium-")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        # plotly's 3D view needs WebGL: software rendering, as there is no GPU
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--window-size=1400,1000",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SE_OFFLINE", "1")  # selenium-manager must not fetch a browser or driver
        driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
        driver.set_page_load_timeout(60)
        try:
            yield driver
        finally:
            driver.quit()
            shutil.rmtree(profile, ignore_errors=True)


RENDERED = """
return document.querySelectorAll('.js-plotly-plot').length >= 2
    && document.querySelector('#scene-plot .gl-container canvas') !== null
    && document.querySelectorAll('#timeline-plot .main-svg .trace').length > 0
"""


def open_page(driver: Any, path: Path) -> list[dict[str, Any]]:
    """Load `path`, wait for plotly to draw; return the browser console's entries."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get_log("browser")  # drop what earlier pages logged
    driver.get(path.resolve().as_uri())
    WebDriverWait(driver, 60, poll_frequency=0.2).until(lambda d: d.execute_script(RENDERED))
    # the WebGL scene draws on the next animation frames
    driver.execute_async_script(
        "var done = arguments[arguments.length - 1];"
        "requestAnimationFrame(function () { requestAnimationFrame(function () { done(); }); });"
    )
    logs: list[dict[str, Any]] = driver.get_log("browser")
    return logs


def assert_quiet_and_offline(driver: Any, logs: list[dict[str, Any]]) -> None:
    """No console errors, and every resource the page loaded is the page itself (no
    network)."""
    severe = [e for e in logs if e.get("level") == "SEVERE"]
    assert not severe, severe
    resources = driver.execute_script(
        "return performance.getEntriesByType('resource').map(function (e) { return e.name; });"
    )
    assert all(not str(r).startswith(("http:", "https:")) for r in resources), resources


def load_png(data: bytes) -> np.ndarray:
    import io

    import matplotlib.image as mpimg

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    return np.asarray(mpimg.imread(io.BytesIO(data), format="png"))[..., :3]


def assert_not_blank(img: np.ndarray, min_w: int = 600, min_h: int = 400) -> None:
    h, w, _ = img.shape
    assert w >= min_w and h >= min_h, img.shape
    assert float(img.std()) > 0.05
    q = np.round(img.reshape(-1, 3) * 31).astype(int)
    assert len({tuple(c) for c in q[:: max(1, len(q) // 50_000)]}) > 30  # many colours


def red_pixels(img: np.ndarray) -> int:
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return int(np.count_nonzero((r > 0.7) & (g < 0.3) & (b < 0.3)))


@pytest.mark.browser
@pytest.mark.parametrize("which", ["pipeline", "whale", "synthetic"])
def test_page_renders_in_chromium(
    chrome: Any, tmp_path: Path, which: str, pipeline_log: RunLog, whale_log: RunLog
) -> None:
    if isinstance(chrome, str):
        pytest.fail(chrome, pytrace=False)
    log = {"pipeline": pipeline_log, "whale": whale_log, "synthetic": synthetic_log()}[which]
    page = write_html(log, tmp_path / f"{which}.html")
    logs = open_page(chrome, page)
    assert_quiet_and_offline(chrome, logs)
    assert chrome.execute_script("return typeof Plotly === 'object' && !!Plotly.newPlot;")
    assert chrome.title.endswith("| auvplan run report")

    # the 3D scene: a WebGL canvas that plotly drew the vehicle's path into
    scene = chrome.find_element("id", "scene-plot")
    assert scene.size["height"] > 500 and scene.size["width"] > 600
    scene_img = load_png(scene.screenshot_as_png)
    assert_not_blank(scene_img)
    assert red_pixels(scene_img) > 50, "no red vehicle path drawn in the 3D view"
    n3d = chrome.execute_script(
        "return document.getElementById('scene-plot').data"
        ".filter(function (t) { return t.type === 'scatter3d'; }).length;"
    )
    assert n3d >= 3

    # the timeline: one marker per adapter call, hover shows its cause
    calls = chrome.execute_script(
        "var d = document.getElementById('timeline-plot').data;"
        "for (var i = 0; i < d.length; i++) { if (d[i].name === 'adapter call') {"
        "  Plotly.Fx.hover('timeline-plot', [{curveNumber: i, pointNumber: 0}]);"
        "  return d[i].x.length; } } return 0;"
    )
    assert calls == len(log.adapter_calls)
    if calls:
        label = chrome.execute_script(
            "var h = document.querySelector('#timeline-plot .hoverlayer');"
            "return h ? h.textContent : '';"
        )
        assert log.adapter_calls[0].cause.split(":")[0] in label

    # the tables are on the page, readable
    text = chrome.find_element("tag name", "body").text
    assert "Summary" in text and "Replans" in text and log.reason.split(";")[0] in text

    shot = tmp_path / f"{which}.png"
    chrome.set_window_size(1400, 1000)
    assert chrome.save_screenshot(str(shot))
    full = load_png(shot.read_bytes())
    assert_not_blank(full)


def test_the_style_sheet_is_package_data_inlined_in_the_page(pipeline_log: RunLog) -> None:
    from importlib import resources

    css = resources.files("auvplan.report.html").joinpath("style.css").read_text("utf-8")
    assert ".tiles {" in css and "--accent" in css
    doc = render_html(pipeline_log)
    assert f"<style>\n{css}</style>" in doc


def test_the_3d_view_draws_a_metric_scene() -> None:
    from auvplan.report.scene import build_scene

    log = synthetic_log()
    fig = figure(render_html(log, scene=build_scene(log).to_metres(2.0)), "scene-plot")
    scene = fig["layout"]["scene"]
    assert scene["xaxis"]["title"]["text"] == "x (m)"
    assert scene["zaxis"]["title"]["text"] == "depth (m)"
    path = one(fig, type="scatter3d", name="vehicle path")
    assert path["x"] == [2.0 * c[0] for c in log.trajectory]
    obstacles = one(fig, type="mesh3d", name="obstacles")
    assert max(obstacles["x"]) - min(obstacles["x"]) == pytest.approx(2.0)  # one cell wide
    deepest, top = scene["zaxis"]["range"]
    assert top == pytest.approx(-1.0) and deepest > 0  # the surface: half a 2 m cell above 0


# ---------------------------------------------------------------------- a continuous run
def continuous_page(log: RunLog, appears_at: int | None = None) -> str:
    """The page of a continuous run in metres (5 m cells); `appears_at`: its current made
    to appear at that step."""
    from auvplan.report.scene import build_scene

    if appears_at is not None:
        log = copy.deepcopy(log)
        assert log.scene is not None
        log.scene.currents[0]["step"] = appears_at
    return render_html(log, scene=build_scene(log, 5.0))


def test_a_continuous_page_has_the_time_slider(continuous_log: RunLog) -> None:
    doc = continuous_page(continuous_log, appears_at=40)
    n = len(continuous_log.samples)
    assert f'id="time-slider" min="0" max="{n - 1}"' in doc and 'id="time-play"' in doc
    scene = figure(doc, "scene-plot")
    pose = one(scene, name="vehicle at t")
    first = continuous_log.samples[0]
    assert pose["x"][0] == first["x"] and pose["y"][0] == first["y"]
    camera = one(scene, name="camera view at t")
    assert camera["type"] == "mesh3d" and camera["meta"] == {"role": "camera"}
    currents = [t for t in scene["data"] if (t.get("meta") or {}).get("role") == "current"]
    assert currents and all(t["meta"]["step"] == 40 for t in currents)
    timeline = figure(doc, "timeline-plot")
    (cursor,) = [s for s in timeline["layout"]["shapes"] if s.get("name") == "time-cursor"]
    assert cursor["x0"] == 0.0 and cursor["yref"] == "paper"
    # the player's data: every sample's time and pose
    m = re.search(r"var D = (\{.*?\});\n", doc)
    assert m is not None
    data = json.loads(m.group(1))
    assert len(data["t"]) == n and data["step_s"] == pytest.approx(10.0)
    assert data["camera"]["range"] == pytest.approx(30.0)


def test_a_continuous_whale_page_plays_the_whale_too() -> None:
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import parse_mission
    from auvplan.report.scene import build_scene
    from auvplan.sim.runner import run_mission
    from conftest import TINY_WHALE

    log = run_mission(Mission(parse_mission(TINY_WHALE, "test"), "test"), dynamics="continuous")
    doc = render_html(log, scene=build_scene(log, 5.0))
    whale = one(figure(doc, "scene-plot"), name="whale at t")
    assert whale["meta"] == {"role": "whale"}
    m = re.search(r"var D = (\{.*?\});\n", doc)
    assert m is not None
    positions = json.loads(m.group(1))["whale"]
    assert len(positions) == log.steps + 1  # t = 0 .. steps: after step t - 1
    assert "the whale at t" in doc


def test_a_grid_page_has_no_slider(pipeline_log: RunLog) -> None:
    doc = render_html(pipeline_log)
    assert "time-slider" not in doc and "vehicle at t" not in doc
    assert not [
        s
        for s in figure(doc, "timeline-plot")["layout"].get("shapes", [])
        if s.get("name") == "time-cursor"
    ]


POSE = """
var gd = document.getElementById('scene-plot');
for (var i = 0; i < gd.data.length; i++) {
  if (gd.data[i].meta && gd.data[i].meta.role === 'pose') {
    return [gd.data[i].x[0], gd.data[i].y[0], gd.data[i].z[0]]; } }
return null;
"""

STATE = """
var gd = document.getElementById('scene-plot'), tl = document.getElementById('timeline-plot');
var cursor = null, cam = null, cur = [];
tl.layout.shapes.forEach(function (s) { if (s.name === 'time-cursor') { cursor = s.x0; } });
gd.data.forEach(function (t) {
  if (t.meta && t.meta.role === 'camera') { cam = t.visible; }
  if (t.meta && t.meta.role === 'current') { cur.push(t.visible); } });
return {cursor: cursor, camera: cam, currents: cur,
        label: document.getElementById('time-label').textContent};
"""


def move_slider(driver: Any, value: int) -> None:
    driver.execute_script(
        "var s = document.getElementById('time-slider'); s.value = arguments[0];"
        "s.dispatchEvent(new Event('input'));",
        value,
    )
    driver.execute_async_script(
        "var done = arguments[arguments.length - 1];"
        "requestAnimationFrame(function () { requestAnimationFrame(function () { done(); }); });"
    )


@pytest.mark.browser
def test_the_slider_moves_the_vehicle_in_chromium(
    chrome: Any, tmp_path: Path, continuous_log: RunLog
) -> None:
    if isinstance(chrome, str):
        pytest.fail(chrome, pytrace=False)
    log = continuous_log
    page = tmp_path / "continuous.html"
    page.write_text(continuous_page(log, appears_at=40), encoding="utf-8")
    logs = open_page(chrome, page)
    assert_quiet_and_offline(chrome, logs)

    s0 = log.samples[0]
    assert chrome.execute_script(POSE) == pytest.approx([s0["x"], s0["y"], s0["z"]], abs=1e-3)
    start = chrome.execute_script(STATE)
    assert start["cursor"] == 0 and start["label"].startswith("t = 0 s")
    assert start["currents"] and not any(start["currents"])  # it appears at step 40
    assert start["camera"] is True

    last = len(log.samples) - 1
    move_slider(chrome, last)
    end = log.samples[-1]
    assert chrome.execute_script(POSE) == pytest.approx([end["x"], end["y"], end["z"]], abs=1e-3)
    state = chrome.execute_script(STATE)
    assert state["cursor"] == pytest.approx(end["t"] / 10.0)
    assert all(v is True for v in state["currents"])
    assert state["label"].startswith(f"t = {end['t']:.0f} s")

    mid = len(log.samples) // 2
    move_slider(chrome, mid)
    m = log.samples[mid]
    assert chrome.execute_script(POSE) == pytest.approx([m["x"], m["y"], m["z"]], abs=1e-3)
    # the 3D view drew it: the page's scene still renders red (path) pixels
    scene_img = load_png(chrome.find_element("id", "scene-plot").screenshot_as_png)
    assert_not_blank(scene_img)
    assert red_pixels(scene_img) > 50
    assert not [e for e in chrome.get_log("browser") if e.get("level") == "SEVERE"]
    shot = tmp_path / "continuous.png"
    assert chrome.save_screenshot(str(shot))


WHALE = """
var gd = document.getElementById('scene-plot');
for (var i = 0; i < gd.data.length; i++) {
  if (gd.data[i].meta && gd.data[i].meta.role === 'whale') {
    return [gd.data[i].x[0], gd.data[i].y[0], gd.data[i].z[0]]; } }
return null;
"""


@pytest.mark.browser
def test_the_slider_moves_the_vehicle_and_the_whale_in_chromium(
    chrome: Any, tmp_path: Path
) -> None:
    """A continuous whale run's page: no console errors, offline; at every time the slider
    is moved to, the vehicle is at that sample's pose and the whale where it was after the
    steps done by then (the run log's whale cell, in metres), and both move."""
    from auvplan.mission.mission import Mission
    from auvplan.mission.schema import parse_mission
    from auvplan.report.scene import build_scene
    from auvplan.sim.runner import run_mission
    from conftest import TINY_WHALE

    if isinstance(chrome, str):
        pytest.fail(chrome, pytrace=False)
    log = run_mission(Mission(parse_mission(TINY_WHALE, "test"), "test"), dynamics="continuous")
    s = 5.0
    page = tmp_path / "whale-continuous.html"
    page.write_text(render_html(log, scene=build_scene(log, s)), encoding="utf-8")
    logs = open_page(chrome, page)
    assert_quiet_and_offline(chrome, logs)

    start_cell = TINY_WHALE["mission"]["whale"]["path"][0]
    step_s = log.duration_s / log.steps  # 10 s: no thruster was lost

    def whale_after(t: float) -> list[float]:
        """The whale after the steps done by time t (the run log's cells, in metres)."""
        k = min(log.steps, math.floor(t / step_s + 1e-9))
        cell = start_cell if k == 0 else log.step_records[k - 1].whale_cell
        assert cell is not None
        return [c * s for c in cell]

    seen = []
    for i in (0, len(log.samples) // 3, 2 * len(log.samples) // 3, len(log.samples) - 1):
        if i:
            move_slider(chrome, i)
        sample = log.samples[i]
        pose = chrome.execute_script(POSE)
        assert pose == pytest.approx([sample["x"], sample["y"], sample["z"]], abs=1e-3)
        whale = chrome.execute_script(WHALE)
        assert whale == pytest.approx(whale_after(sample["t"]), abs=1e-3)
        state = chrome.execute_script(STATE)
        assert state["cursor"] == pytest.approx(sample["t"] / step_s)
        assert state["label"].startswith(f"t = {sample['t']:.0f} s")
        assert state["camera"] is True
        seen.append((tuple(pose), tuple(whale)))
    assert len({p for p, _ in seen}) == len(seen)  # the vehicle moved between them
    assert len({w for _, w in seen}) >= 3  # and so did the whale
    assert not [e for e in chrome.get_log("browser") if e.get("level") == "SEVERE"]
    scene_img = load_png(chrome.find_element("id", "scene-plot").screenshot_as_png)
    assert_not_blank(scene_img)
