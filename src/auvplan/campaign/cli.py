"""`auvplan campaign`: run many missions on Ray into SQLite, resume, report.

    auvplan campaign run SPEC.yaml --store results.sqlite [--address ADDRESS] [--workers N]
                                   [--timeout-s T] [--no-logs] [--inline] [--retry-failed]
                                   [--dry-run] [--json] [--quiet]
    auvplan campaign report results.sqlite --out DIR [--by FIELD ...] [--format csv|parquet]
    auvplan campaign schema

Exit codes: 0 success, 1 (`run`) some runs are stored with an error, 2 a user error (the
message on stderr, no traceback), 130 interrupted. The heavy modules (Ray, the simulator,
matplotlib) are imported inside the commands. The reference is docs/campaigns.md.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from auvplan.cli_errors import error, user_errors

if TYPE_CHECKING:  # pragma: no cover
    from auvplan.campaign.engine import CampaignSummary
    from auvplan.campaign.runs import RunResult

campaign_app = typer.Typer(
    name="campaign",
    help="Run thousands of missions over seeds and parameters (on Ray), store them in "
    "SQLite, resume, report statistics.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)

EXIT_OK, EXIT_RUNS_FAILED, EXIT_INTERRUPTED = 0, 1, 130


def _isatty(stream: Any) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class _Bar:
    """The rich progress bar of `campaign run`: runs done, failed, runs/s, ETA."""

    def __init__(self) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.progress = Progress(
            TextColumn("[bold]campaign"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("[red]{task.fields[failed]} failed[/red]"),
            TextColumn("{task.fields[rate]} runs/s"),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            TimeElapsedColumn(),
            TextColumn("[dim]{task.fields[skipped]}"),
            console=Console(stderr=False, highlight=False),
            transient=False,
        )
        self.task: Any = None
        self.waiting: Any = None
        self.failed = 0
        self.done = 0
        self.t0 = 0.0

    def note(self, text: str) -> None:
        self.waiting = self.progress.console.status(text)
        self.waiting.start()

    def start(self, total: int, skipped: int, planned: int) -> None:
        import time

        self.t0 = time.monotonic()
        note = f"{skipped} of {planned} stored before" if skipped else ""
        if self.waiting is not None:
            self.waiting.stop()
            self.waiting = None
        self.progress.start()
        self.task = self.progress.add_task("", total=total, failed=0, rate="-", skipped=note)

    def advance(self, result: RunResult) -> None:
        import time

        self.done += 1
        self.failed += int(result.failed)
        elapsed = max(time.monotonic() - self.t0, 1e-9)
        self.progress.update(
            self.task, advance=1, failed=self.failed, rate=f"{self.done / elapsed:.2f}"
        )

    def stop(self) -> None:
        if self.waiting is not None:
            self.waiting.stop()
            self.waiting = None
        self.progress.stop()


@campaign_app.command("run")
def run_command(
    spec: Annotated[
        Path, typer.Argument(metavar="SPEC.yaml", help="The campaign spec.", show_default=False)
    ],
    store: Annotated[
        Path,
        typer.Option("--store", metavar="FILE", help="The SQLite store (created if needed)."),
    ],
    address: Annotated[
        str | None,
        typer.Option(
            "--address",
            metavar="ADDRESS",
            help="Join a running Ray cluster: auto, host:port or ray://host:port. "
            "Default: start a local Ray on this machine.",
        ),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(
            "--workers",
            min=1,
            help="Runs at a time (local Ray: its CPUs; default: this machine's cores, or "
            "the cluster's CPUs).",
        ),
    ] = None,
    timeout_s: Annotated[
        float | None,
        typer.Option(
            "--timeout-s",
            min=0.001,
            max=86400.0,
            metavar="T",
            help="Seconds one run may take; a run past it is stored with its error "
            "(default: the spec's timeout_s, else no limit).",
        ),
    ] = None,
    no_logs: Annotated[
        bool, typer.Option("--no-logs", help="Do not store the runs' full logs.")
    ] = False,
    inline: Annotated[
        bool,
        typer.Option("--inline", help="No Ray: one run after the other in this process."),
    ] = False,
    retry_failed: Annotated[
        bool, typer.Option("--retry-failed", help="Run again the stored runs that have an error.")
    ] = False,
    dry_run: Annotated[
        bool,
        typer.Option(
            "--dry-run", help="Check the spec, count the runs and those stored; run nothing."
        ),
    ] = False,
    json_output: Annotated[
        bool, typer.Option("--json", help="Print the summary as one JSON object.")
    ] = False,
    quiet: Annotated[
        bool, typer.Option("--quiet", "-q", help="No progress bar and no summary.")
    ] = False,
) -> None:
    """Run every run of SPEC.yaml whose key is not in the store yet.

    Exit code: 0 every run of the campaign is stored without an error, 1 some are stored
    with an error, 2 user error, 130 interrupted (the store keeps every finished run).
    """
    with user_errors():
        from auvplan.campaign.spec import CampaignError, load_campaign

        if address is not None and inline:
            raise CampaignError("--inline and --address: choose one")
        if address is not None and not address.strip():
            raise CampaignError("--address: empty; give auto, host:port or ray://host:port")
        loaded = load_campaign(spec)
        if dry_run:
            _dry_run(loaded, store, json_output)
            return
        from auvplan.campaign.engine import (
            InlineEngine,
            RayEngine,
            run_campaign,
            sigterm_interrupts,
        )

        sigterm_interrupts()  # SIGTERM ends the driver as Ctrl-C does
        engine: Any = (
            InlineEngine()
            if inline
            else RayEngine(address=address, workers=workers, interrupt_on_sigterm=True)
        )
        show = not quiet and not json_output and _isatty(sys.stdout)
        bar = _Bar() if show else None
        try:
            summary = run_campaign(
                loaded,
                store,
                engine,
                timeout_s=timeout_s,
                store_logs=not no_logs,
                retry_failed=retry_failed,
                progress=bar,
            )
        except KeyboardInterrupt:
            if bar is not None:
                bar.stop()
            error("interrupted: the runs finished so far are stored; run again to resume")
            raise typer.Exit(EXIT_INTERRUPTED) from None
        finally:
            if bar is not None:
                bar.stop()
    if json_output:
        from auvplan.report import json_text

        sys.stdout.write(json_text(summary.to_dict()) + "\n")
    elif not quiet:
        _print_summary(summary)
    raise typer.Exit(EXIT_RUNS_FAILED if summary.failed_stored else EXIT_OK)


def _dry_run(loaded: Any, store: Path, json_output: bool) -> None:
    from auvplan.campaign.spec import expand
    from auvplan.campaign.store import Store

    runs = expand(loaded.spec, loaded.base_dir, loaded.source)
    stored: set[str] = set()
    if store.exists():
        with Store(store) as db:
            stored = db.keys()
    done = sum(1 for r in runs if r.key in stored)
    missions = sorted({r.mission for r in runs})
    info = {
        "name": loaded.spec.name,
        "spec_hash": loaded.hash,
        "runs": len(runs),
        "stored": done,
        "to_run": len(runs) - done,
        "missions": missions,
    }
    if json_output:
        typer.echo(json.dumps(info, allow_nan=False))
    else:
        typer.echo(
            f"campaign {info['name']}: {info['runs']} runs over {len(missions)} missions, "
            f"{done} stored in {store}, {info['to_run']} to run"
        )


def _print_summary(s: CampaignSummary) -> None:
    if s.planned == s.skipped:
        typer.echo(f"campaign {s.name}: all {s.planned} runs are stored already; nothing to run")
    else:
        rate = f"{s.runs_per_s:.2f} runs/s" if s.runs_per_s else "-"
        ray = "a local Ray" if s.address is None else f"Ray at {s.address}"
        where = (
            "in this process"
            if s.engine == "inline"
            else f"on {ray} ({s.cluster}), {s.workers} workers"
        )
        typer.echo(
            f"campaign {s.name}: {s.planned} runs, {s.skipped} stored before, {s.done} run "
            f"now ({s.failed} with an error) in {s.wall_s:.1f} s, {rate}, {where}"
        )
    if s.failed_stored:
        typer.echo(
            f"{s.failed_stored} runs of the campaign are stored with an error (see "
            "`auvplan campaign report`, or run again with --retry-failed)"
        )
    typer.echo(f"store: {s.store}")


@campaign_app.command("report")
def report_command(
    store: Annotated[
        Path,
        typer.Argument(metavar="STORE", help="The campaign store (SQLite).", show_default=False),
    ],
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Directory for the report.")],
    by: Annotated[
        list[str] | None,
        typer.Option(
            "--by",
            metavar="FIELD",
            help="Group by this field (repeat for several): an override path "
            "(vehicle.sensors.camera.detection_prob) or a column (mission, replan, "
            "algorithm, campaign, seed, host). Default: the mission and what varies.",
        ),
    ] = None,
    formats: Annotated[
        list[str] | None,
        typer.Option(
            "--format", metavar="csv|parquet", help="Also export the runs table (repeatable)."
        ),
    ] = None,
    campaign: Annotated[
        list[str] | None,
        typer.Option("--campaign", metavar="NAME", help="Only this campaign's runs (repeatable)."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing.")] = False,
) -> None:
    """Write the report of a campaign store: tables, figures, md, json, html.

    Tables grouped by any field (success rate with its Wilson 95 % interval, energy with
    its 95 % interval, replans, latency percentiles), figures, report.md, report.json,
    report.html; with --format, the runs table as CSV or Parquet.

    Exit code: 0 written, 2 user error.
    """
    with user_errors():
        from auvplan.campaign.report import write_report

        files = write_report(store, out, by or (), formats or (), campaign or ())
    if not quiet:
        for p in files:
            typer.echo(f"wrote {p}")


@campaign_app.command("schema")
def schema_command() -> None:
    """Print the JSON Schema of the campaign spec."""
    from auvplan.campaign.spec import CampaignSpec

    typer.echo(json.dumps(CampaignSpec.model_json_schema(), indent=2, allow_nan=False))
