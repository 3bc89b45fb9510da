"""The `auvplan` command line: run a mission, run the thesis demo, list scenarios, print the
mission file schema, and run the mission adapter as a ROS 1 node (`ros-adapter`).

Exit codes: 0 success (`run`: the mission completed; `demo`: every run matched the thesis),
1 a mission that did not complete / a run that did not match, 2 a user error (unknown
scenario, invalid mission file, bad option): the message goes to stderr, without a
traceback. The reference is docs/cli.md.

The heavy modules (the simulator, numba, matplotlib) are imported inside the commands, so
`auvplan --version`, `auvplan scenarios` and `auvplan schema` answer at once.
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
from collections.abc import Iterator, Sequence
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from auvplan import __version__
from auvplan.campaign.cli import campaign_app
from auvplan.cli_errors import EXIT_USAGE, error, user_errors
from auvplan.errors import AuvplanError
from auvplan.ros import cli as ros_cli

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console

    from auvplan.adapter.adapter import ProgressFactory
    from auvplan.mission.mission import Mission
    from auvplan.sim.log import RunLog

app = typer.Typer(
    name="auvplan",
    help="Adaptive mission planning for autonomous underwater vehicles (AUVs).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

EXIT_OK = 0
EXIT_MISSION = 1


# ---------------------------------------------------------------------- helpers


def _console(stderr: bool = False) -> Console:
    from rich.console import Console

    return Console(stderr=stderr, highlight=False)


def _prepare_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise AuvplanError(f"--out: '{out}' exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AuvplanError(f"--out: cannot create directory '{out}' ({exc.strerror})") from None


def _file_stem(name: str) -> str:
    """A mission's name made safe as a file name."""
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._")
    return stem or "mission"


_SENTENCE_END = re.compile(r"(?<=[.!?])\s+(?=[A-Z(])")
_FIGURE_REF = re.compile(r"^Thesis figures? [\d.]+( and [\d.]+)?\.$")


def _first_sentence(text: str) -> str:
    """The description's first sentence; a bare figure reference ("Thesis figure 5.1.")
    keeps the sentence after it, which says what happens."""
    parts = _SENTENCE_END.split(" ".join(text.split()))
    if len(parts) > 1 and _FIGURE_REF.match(parts[0]):
        return f"{parts[0]} {parts[1]}"
    return parts[0] if parts else ""


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"auvplan {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_version_callback,
            is_eager=True,
            help="Print the version and exit.",
        ),
    ] = False,
) -> None:
    """Adaptive mission planning for autonomous underwater vehicles (AUVs)."""


# ---------------------------------------------------------------------- run
McapOption = Annotated[
    Path | None,
    typer.Option("--mcap", metavar="FILE", help="Write the run as an MCAP file for Foxglove."),
]
Rosbag2Option = Annotated[
    Path | None,
    typer.Option("--rosbag2", metavar="DIR", help="Write the run as a ROS 2 bag (MCAP)."),
]
Rosbag1Option = Annotated[
    Path | None, typer.Option("--rosbag1", metavar="FILE", help="Write the run as a ROS 1 bag.")
]
SeedOption = Annotated[
    int | None,
    typer.Option("--seed", min=0, help="Random seed (default: the mission file's seed)."),
]
JsonOption = Annotated[
    bool, typer.Option("--json", help="Print the run log as one JSON object, nothing else.")
]
QuietOption = Annotated[
    bool, typer.Option("--quiet", "-q", help="Print nothing but errors (and --json).")
]


class Dynamics(StrEnum):
    """`auvplan run --dynamics`: the mission file's `dynamics`, overridden."""

    grid = "grid"
    continuous = "continuous"


@app.command()
def run(
    mission: Annotated[
        str,
        typer.Argument(
            metavar="SCENARIO_OR_FILE",
            help="A bundled scenario's name (see `auvplan scenarios`) or a mission file.",
            show_default=False,
        ),
    ],
    no_replan: Annotated[
        bool, typer.Option("--no-replan", help="Run without the mission adapter's replanner.")
    ] = False,
    seed: SeedOption = None,
    dynamics: Annotated[
        Dynamics | None,
        typer.Option(
            "--dynamics",
            help="grid (the thesis's cells) or continuous (a 4-DOF vehicle in metres); "
            "default: the mission file's `dynamics`.",
        ),
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            metavar="DIR",
            help="Write <scenario>.png (the state evolution) and <scenario>.json there.",
        ),
    ] = None,
    html_file: Annotated[
        Path | None,
        typer.Option(
            "--html",
            metavar="FILE",
            help="Write the interactive report (one self-contained HTML page) to FILE.",
        ),
    ] = None,
    json_output: JsonOption = False,
    quiet: QuietOption = False,
    mcap: McapOption = None,
    live: Annotated[
        bool,
        typer.Option(
            "--live", help="Serve the run to Foxglove on ws://127.0.0.1:PORT until Ctrl-C."
        ),
    ] = False,
    port: Annotated[
        int | None,
        typer.Option(
            "--port", min=0, max=65535, help="--live: the port (default 8765; 0: a free one)."
        ),
    ] = None,
    realtime: Annotated[
        float | None,
        typer.Option(
            "--realtime",
            metavar="FACTOR",
            help="--live: publish at FACTOR times real time (default: full speed).",
        ),
    ] = None,
    rosbag2: Rosbag2Option = None,
    rosbag1: Rosbag1Option = None,
) -> None:
    """Run one mission and report how it went.

    Exit code: 0 completed, 1 aborted or failed, 2 user error.
    """
    server = None
    try:
        with user_errors():
            from auvplan.mission.mission import load_mission

            if out is not None:
                _prepare_out(out)
            if html_file is not None:
                _check_html_target(html_file)
            outputs = _check_exports(mcap, rosbag2, rosbag1, live, port, realtime)
            spec = load_mission(mission)
            from auvplan.sim.runner import run_mission

            if live:
                from auvplan.export.live import LiveServer

                server = LiveServer(8765 if port is None else port).start()
                if not quiet:
                    _live_notice(f"serving the run on {server.url} (Foxglove: Open connection)")
            with _run_progress(spec, quiet=quiet, json_output=json_output) as learning:
                replan = False if no_replan else None
                log = run_mission(
                    spec,
                    replan=replan,
                    seed=seed,
                    learning_progress=learning,
                    dynamics=None if dynamics is None else dynamics.value,
                )
            data = log.to_dict()
            written: list[Path] = []
            scene = _report_scene(log, spec.frame.cell_size_m)
            if out is not None:
                written = _write_run(log, data, out, scene)
            if html_file is not None:
                written.append(_write_html(log, html_file, scene))
            timeline = None
            if outputs.wanted() or server is not None:
                from auvplan.export.scene import SceneParams, build_timeline

                timeline = build_timeline(log, SceneParams.from_mission(spec))
                written += outputs.write(log, timeline.params, timeline)
        _report_run(log, data, written, json_output, quiet)
        if server is not None and timeline is not None:
            _serve_live(server, timeline, realtime, quiet)
    finally:
        if server is not None:
            server.stop()
    raise typer.Exit(EXIT_OK if log.outcome == "completed" else EXIT_MISSION)


def _report_run(
    log: RunLog, data: dict[str, Any], written: list[Path], json_output: bool, quiet: bool
) -> None:
    if json_output:
        from auvplan.report import json_text

        sys.stdout.write(json_text(data) + "\n")
        sys.stdout.flush()
        if written and not quiet:
            for p in written:
                sys.stderr.write(f"wrote {p}\n")
    elif not quiet:
        _print_run(_console(), log, written)


def _check_exports(
    mcap: Path | None,
    rosbag2: Path | None,
    rosbag1: Path | None,
    live: bool,
    port: int | None,
    realtime: float | None,
) -> Any:
    """The export options of `run`, checked before the run (docs/cli.md)."""
    from auvplan.export.outputs import Outputs, require

    if not live and port is not None:
        raise AuvplanError("--port: only with --live")
    if not live and realtime is not None:
        raise AuvplanError("--realtime: only with --live")
    if realtime is not None and not (0 < realtime < float("inf")):
        raise AuvplanError(f"--realtime: must be a factor > 0 (got {realtime})")
    if live:
        require("--live")
    outputs = Outputs(mcap, rosbag2, rosbag1)
    outputs.check()
    return outputs


def _live_notice(text: str) -> None:
    sys.stderr.write(f"auvplan: {text}\n")
    sys.stderr.flush()


def _serve_live(server: Any, timeline: Any, realtime: float | None, quiet: bool) -> None:
    """Publish the run (paced by `realtime`), then keep serving until Ctrl-C (or SIGTERM)."""
    import signal

    def _terminate(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        server.publish(timeline, realtime=realtime)
        if not quiet:
            _live_notice(f"the run is published on {server.url}; Ctrl-C stops the server")
        server.hold()
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
    server.stop()
    if not quiet:
        _live_notice("live server stopped")


def _report_scene(log: RunLog, cell_size_m: float) -> Any:
    """The scene the figures and the HTML report draw: a continuous run's in metres
    (``build_scene(log, cell_size_m)``, along its samples), None (in cells) for a grid run."""
    if log.dynamics != "continuous":
        return None
    from auvplan.report.scene import build_scene

    return build_scene(log, cell_size_m)


def _write_run(log: RunLog, data: dict[str, Any], out: Path, scene: Any = None) -> list[Path]:
    """<stem>.png and <stem>.json; a continuous run also <stem>-time.png (against time)."""
    from auvplan.report import atomic_write_text, json_text
    from auvplan.report.figures import plot_run, plot_timeseries

    stem = _file_stem(log.scenario)
    written = [plot_run(log, out / f"{stem}.png", top_view=True, scene=scene)]
    if log.dynamics == "continuous" and log.samples:
        written.append(plot_timeseries(log, out / f"{stem}-time.png", scene=scene))
    js = out / f"{stem}.json"
    atomic_write_text(js, json_text(data, indent=2) + "\n")
    return [*written, js]


def _check_html_target(path: Path) -> None:
    """--html FILE: FILE must not be a directory, and its directory must exist (checked
    before the run, so a long run does not end in a write error)."""
    if path.is_dir():
        raise AuvplanError(f"--html: '{path}' is a directory; give the path of a file")
    parent = path.parent
    if not parent.exists():
        raise AuvplanError(f"--html: directory '{parent}' does not exist")
    if not parent.is_dir():
        raise AuvplanError(f"--html: '{parent}' is not a directory")


def _write_html(log: RunLog, path: Path, scene: Any = None) -> Path:
    from auvplan.report.html import write_html

    try:
        return write_html(log, path, scene=scene)
    except OSError as exc:
        raise AuvplanError(f"--html: cannot write '{path}' ({exc.strerror or exc})") from None


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no such method, or a closed stream
        return False


@contextlib.contextmanager
def _run_progress(
    spec: Mission, quiet: bool, json_output: bool
) -> Iterator[ProgressFactory | None]:
    """A progress bar while the adapter trains a learner for many steps: only on a
    terminal, never with --quiet; with --json on stderr, so stdout stays one JSON object."""
    from auvplan.progress import learning_progress, wants_learning_progress

    adapter = spec.spec.adapter
    stream = sys.stderr if json_output else sys.stdout
    show = (
        not quiet
        and _isatty(sys.stdout)
        and _isatty(stream)
        and wants_learning_progress(adapter.algorithm, adapter.learning_steps)
    )
    if not show:
        yield None
        return
    with learning_progress(_console(stderr=json_output)) as factory:
        yield factory


_OUTCOME_STYLE = {"completed": "bold green", "aborted": "bold yellow", "failed": "bold red"}


def _print_run(console: Console, log: RunLog, written: Sequence[Path]) -> None:
    from rich.markup import escape
    from rich.table import Table

    style = _OUTCOME_STYLE.get(log.outcome, "bold")
    replanner = "on" if log.replanner else "off"
    console.print(
        f"[bold]{escape(log.scenario)}[/bold]  ({log.mission_type}, seed {log.seed}, "
        f"replanner {replanner})"
    )
    info = Table.grid(padding=(0, 2))
    info.add_column(style="dim", no_wrap=True)
    info.add_column()
    info.add_row("outcome", f"[{style}]{log.outcome}[/{style}]")
    info.add_row("reason", escape(log.reason))
    info.add_row("steps", str(log.steps))
    if log.dynamics == "continuous":
        info.add_row("dynamics", f"continuous, {log.duration_s:,.0f} s simulated")
    info.add_row("energy used", f"{log.energy_used_wh:.1f} Wh of {log.battery_start_wh:.1f} Wh")
    if log.pipeline:
        frac = log.pipeline.get("inspected_fraction")
        used = ", ".join(log.pipeline.get("inspected_with") or []) or "nothing"
        if frac is not None:
            info.add_row("inspected", f"{100 * frac:.1f} % of the pipeline (with {used})")
    if log.whale:
        w = log.whale
        info.add_row("whale first seen", f"step {w.get('first_perceived_step')}")
        info.add_row("whale followed", f"{w.get('tracking_steps')} steps")
        info.add_row("returned to start", "yes" if w.get("returned_to_start") else "no")
    info.add_row("plan", escape(" -> ".join(log.plan)) or "(none)")
    console.print(info)

    if log.adapter_calls:
        table = Table(title="adapter calls", title_justify="left", show_edge=False)
        table.add_column("#", justify="right")
        table.add_column("step", justify="right")
        table.add_column("cause")
        table.add_column("ms", justify="right")
        table.add_column("states", justify="right")
        table.add_column("plan", justify="center")
        n = 0
        for r in log.adapter_calls:
            if r.kind == "initial":
                number = "-"
            else:
                n += 1
                number = str(n)
            table.add_row(
                number,
                str(r.step),
                escape(r.cause),
                f"{1000 * r.seconds:.1f}",
                str(r.n_states),
                "ok" if r.feasible else "[red]none[/red]",
            )
        console.print(table)
    if log.events:
        events = Table(title="events", title_justify="left", show_edge=False)
        events.add_column("step", justify="right")
        events.add_column("kind")
        events.add_column("detail")
        for e in log.events:
            events.add_row(str(e.step), e.kind, escape(e.detail))
        console.print(events)
    for p in written:
        console.print(f"wrote {escape(str(p))}")


# ---------------------------------------------------------------------- demo
@app.command()
def demo(
    out: Annotated[
        Path, typer.Option("--out", metavar="DIR", help="Directory for figures and summaries.")
    ] = Path("auvplan-demo"),
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bar and no table.")
    ] = False,
    seeds: Annotated[
        int,
        typer.Option(
            "--seeds",
            min=0,
            help="Runs per whale scenario for the per-level statistics (0: none).",
        ),
    ] = 20,
    jobs: Annotated[
        int, typer.Option("--jobs", "-j", min=1, help="Worker processes for the runs.")
    ] = 1,
    mcap: Annotated[
        bool, typer.Option("--mcap", help="Also write <run>.mcap (Foxglove) for each run.")
    ] = False,
    continuous: Annotated[
        bool,
        typer.Option(
            "--continuous/--grid-only",
            help="Also fly every experiment with the continuous vehicle (figures and "
            "reports in DIR/continuous/, the two modes side by side in the summary).",
        ),
    ] = True,
) -> None:
    """Run the thesis experiments (chapter 5) on the grid and with the continuous vehicle:
    figures 5.1-5.5, one interactive HTML report per run, summary.json, summary.md.

    Exit code: 0 every run matched the thesis, 1 some did not, 2 user error.
    """
    from auvplan.demo import count_runs, run_demo

    show = not quiet and sys.stdout.isatty()
    with user_errors():
        if mcap:
            from auvplan.export.outputs import require

            require("--mcap")
        if show:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
            )

            with Progress(
                TextColumn("[bold]demo"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeElapsedColumn(),
                TextColumn("{task.description}"),
                console=_console(),
                transient=False,
            ) as progress:
                task = progress.add_task("", total=count_runs(seeds, continuous))

                def advance(label: str) -> None:
                    progress.update(task, advance=1, description=label)

                result = run_demo(
                    out, seeds=seeds, jobs=jobs, on_run=advance, mcap=mcap, continuous=continuous
                )
        else:
            result = run_demo(out, seeds=seeds, jobs=jobs, mcap=mcap, continuous=continuous)
    if not quiet:
        _print_demo(_console(), result)
    typer.echo(str(result.summary_md))
    raise typer.Exit(EXIT_OK if result.all_matched else EXIT_MISSION)


def _print_demo(console: Console, result: Any) -> None:
    from rich.markup import escape
    from rich.table import Table

    from auvplan.report.figures import count_replans

    modes = [("", result.results)]
    if result.continuous:  # one table a mode: both in one are too wide for a terminal
        modes = [("grid", result.results), ("continuous", result.continuous)]
    match = {True: "[green]match[/green]", False: "[red]DIFFERS[/red]", None: "-"}
    for mode, runs in modes:
        table = Table(title=mode or None, title_justify="left", show_edge=False, pad_edge=False)
        table.add_column("scenario", no_wrap=True)
        table.add_column("outcome", no_wrap=True, min_width=9)
        table.add_column("steps", justify="right", min_width=5)
        table.add_column("Wh", justify="right", min_width=6)
        table.add_column("replans", justify="right", min_width=7)
        table.add_column("thesis", no_wrap=True, min_width=5)
        for r in runs:
            log = r.log
            style = _OUTCOME_STYLE.get(log.outcome, "bold")
            table.add_row(
                escape(r.key),
                f"[{style}]{log.outcome}[/{style}]",
                str(log.steps),
                f"{log.energy_used_wh:.1f}",
                str(count_replans(log)),
                match[r.matched],
            )
        console.print(table)
    both = [("", result.whale_stats), ("continuous ", result.continuous_whale_stats)]
    for mode, s in ((m, s) for m, stats in both for s in stats):
        first = s.get("mean_first_perceived_step")
        console.print(
            f"{mode}{s['scenario']} over {s['runs']} seeds: returned to start "
            f"{100 * (s.get('returned_to_start_rate') or 0):.0f} %, completed "
            f"{100 * (s.get('completed_rate') or 0):.0f} %, first seen at step "
            f"{first if first is not None else '-'}, tracked "
            f"{s.get('mean_tracking_steps')} steps (mean)"
        )


# ---------------------------------------------------------------------- scenarios, schema
@app.command()
def scenarios() -> None:
    """List the bundled scenarios: name and the first sentence of the description."""
    from auvplan.mission.mission import bundled_scenarios
    from auvplan.mission.schema import load_mission_file

    found = bundled_scenarios()
    width = max((len(n) for n in found), default=0)
    bad = False
    for name, path in found.items():
        try:
            text = _first_sentence(load_mission_file(path).description)
        except AuvplanError as exc:
            text = f"(invalid mission file: {str(exc).splitlines()[0]})"
            bad = True
        typer.echo(f"{name.ljust(width)}  {text}".rstrip())
    if bad:
        raise typer.Exit(EXIT_USAGE)


@app.command()
def schema() -> None:
    """Print the JSON Schema of the mission file."""
    from auvplan.mission.schema import MissionFile

    typer.echo(json.dumps(MissionFile.model_json_schema(), indent=2, allow_nan=False))


# ---------------------------------------------------------------------- export, layout
@app.command("export")
def export_log(
    log_file: Annotated[
        str,
        typer.Argument(
            metavar="LOG.json",
            help="A saved run log (auvplan run --json, or --out DIR's JSON); - reads stdin.",
            show_default=False,
        ),
    ],
    mcap: McapOption = None,
    rosbag2: Rosbag2Option = None,
    rosbag1: Rosbag1Option = None,
    mission: Annotated[
        str | None,
        typer.Option(
            "--mission",
            metavar="SCENARIO_OR_FILE",
            help="The run's mission, for step length, cell size and camera (default: the "
            "bundled scenario of the log's name).",
        ),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")] = False,
) -> None:
    """Convert a saved JSON run log to MCAP (Foxglove) or ROS 2 / ROS 1 bags.

    Exit code: 0 written, 2 user error.
    """
    with user_errors():
        from auvplan.export.outputs import Outputs, scene_params

        outputs = Outputs(mcap, rosbag2, rosbag1)
        if not outputs.wanted():
            raise AuvplanError("export: give at least one of --mcap, --rosbag2, --rosbag1")
        outputs.check()
        log = _read_log(log_file)
        spec = None
        if mission is not None:
            from auvplan.mission.mission import load_mission

            spec = load_mission(mission)
        params, note = scene_params(log, spec)
        if note and not quiet:
            _live_notice(note)
        written = outputs.write(log, params)
    if not quiet:
        for p in written:
            typer.echo(f"wrote {p}")


def _read_log(name: str) -> RunLog:
    from auvplan.sim.log import RunLog

    where = "stdin" if name == "-" else name
    try:
        text = sys.stdin.read() if name == "-" else Path(name).read_text(encoding="utf-8")
    except OSError as exc:
        raise AuvplanError(f"{where}: cannot read the run log ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise AuvplanError(f"{where}: not a run log (not UTF-8 text)") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise AuvplanError(f"{where}: not a run log (invalid JSON: {exc})") from None
    try:
        return RunLog.from_dict(data)
    except AuvplanError as exc:
        raise AuvplanError(f"{where}: {exc}") from None


@app.command()
def layout() -> None:
    """Print the Foxglove layout for auvplan's runs: `auvplan layout > auvplan.json`."""
    from auvplan.export.layout import layout_text

    sys.stdout.write(layout_text())
    sys.stdout.flush()


@app.command("ros-sim")
def ros_sim(
    mission: Annotated[
        str | None,
        typer.Option(
            "--mission",
            "-m",
            metavar="SCENARIO_OR_FILE",
            help="The mission to fly (default: the node's ~mission; it must be the node's).",
        ),
    ] = None,
    node: Annotated[
        str, typer.Option("--node", help="The mission adapter node's name.")
    ] = "/auvplan_adapter",
    seed: SeedOption = None,
    timeout: Annotated[
        float,
        typer.Option(
            "--timeout", min=0.1, max=3600.0, help="Seconds to wait for each answer of the node."
        ),
    ] = 20.0,
    json_output: JsonOption = False,
    quiet: QuietOption = False,
) -> None:
    """Fly a pipeline mission with the continuous simulator against a
    running `auvplan ros-adapter` node, closed loop over its topics
    (poses and perceptions in metres, faults; the node's plans), and
    report how it went, as `run` does.

    The node's ~frame_id must be metric (e.g. _frame_id:=map). The exit
    code is 0 when the mission completed, 1 when it was aborted or
    failed, and 2 when ROS, the master or the node is missing, or on a
    user error. The reference is docs/ros.md.
    """
    with user_errors():
        from auvplan.ros.lifecycle import fly_mission

        log = fly_mission(mission, node, timeout, seed)
    _report_run(log, log.to_dict(), [], json_output, quiet)
    raise typer.Exit(EXIT_OK if log.outcome == "completed" else EXIT_MISSION)


ros_cli.register(app)
app.add_typer(campaign_app, name="campaign")


# ---------------------------------------------------------------------- entry point
def main(argv: Sequence[str] | None = None) -> None:
    """The `auvplan` console script."""
    try:
        app(args=list(argv) if argv is not None else None, prog_name="auvplan")
    except AuvplanError as exc:  # a user error that escaped a command
        error(str(exc))
        sys.exit(EXIT_USAGE)


if __name__ == "__main__":  # pragma: no cover
    main()
