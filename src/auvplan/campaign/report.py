"""The report of a campaign store: tables grouped by any field, figures, Markdown, JSON,
an offline HTML page, and the runs table as CSV or Parquet.

`write_report(store, out, by)` reads the `runs` table only (never the logs) and writes
into `out`:

* `report.md`, `report.json` (strict JSON: a NaN is null), `report.html` (one page, no
  network: the figures are inlined as PNG data URIs, the style sheet is in the page);
* `success_rates.png`: the share of runs completed per group with its Wilson 95 %
  interval (and, for whale missions, the share that returned to the start);
* `energy.png`: the energy used per group (box plots, the mean and its 95 % interval);
* `latency.png`: the histogram of the replanning latencies (every replan of every run);
* with `formats`, `runs.csv` and/or `runs.parquet`: one line per run, every column of the
  table, and one column per override path (for pandas or polars).

Every file is written atomically.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import json
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from auvplan.campaign.spec import CampaignError
from auvplan.campaign.stats import ROW_FIELDS, default_fields, group_fields, group_rows, grouped
from auvplan.campaign.store import COLUMN_NAMES, Store
from auvplan.report import atomic_path, atomic_write_text, json_text

__all__ = ["FORMATS", "export_runs", "load_rows", "write_report"]

FORMATS = ("csv", "parquet")
MAX_FIGURE_GROUPS = 40  # groups drawn in one figure; the tables list them all
MAX_ERRORS_LISTED = 20


def load_rows(store: str | Path, campaigns: Sequence[str] = ()) -> tuple[list[dict], list[dict]]:
    """(runs, campaigns) of a store, optionally only the named campaigns."""
    with Store(store) as db:
        rows = db.rows(campaigns)
        camps = db.campaigns()
    if campaigns:
        known = {c["name"] for c in camps}
        missing = [c for c in campaigns if c not in known]
        if missing:
            raise CampaignError(
                f"--campaign: no campaign {missing[0]!r} in '{store}' (it has: "
                f"{', '.join(sorted(known)) or 'none'})"
            )
        camps = [c for c in camps if c["name"] in campaigns]
    return rows, camps


def check_fields(rows: Sequence[Mapping[str, Any]], by: Sequence[str]) -> list[str]:
    available = group_fields(rows)
    for name in by:
        if name not in available:
            raise CampaignError(
                f"--by: no field {name!r} in the runs (fields: {', '.join(available)})"
            )
    return list(dict.fromkeys(by))


# ---------------------------------------------------------------------- formatting
def _short(name: str) -> str:
    return name.rsplit(".", 1)[-1]


def _value(v: Any) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def group_label(group: Mapping[str, Any]) -> str:
    parts = []
    for k, v in group.items():
        if k == "replan":
            parts.append("replan" if v else "no replan")
        elif k in ("mission", "scenario", "campaign", "algorithm", "mission_type"):
            parts.append(_value(v))
        else:
            parts.append(f"{_short(k)} {_value(v)}")
    return " · ".join(parts) or "all runs"


def _pct(rate: Mapping[str, Any]) -> str:
    if rate.get("rate") is None:
        return "–"
    return f"{100 * rate['rate']:.1f} % [{100 * rate['lo']:.1f}, {100 * rate['hi']:.1f}]"


def _mean(m: Mapping[str, Any], digits: int = 1) -> str:
    if m.get("mean") is None:
        return "–"
    if m.get("lo") is None:
        return f"{m['mean']:.{digits}f}"
    return f"{m['mean']:.{digits}f} [{m['lo']:.{digits}f}, {m['hi']:.{digits}f}]"


def _ms(v: Any) -> str:
    return "–" if v is None else f"{1000 * v:.1f}"


def _tables(
    groups: Sequence[Mapping[str, Any]], by: Sequence[str]
) -> list[tuple[str, list[str], list[list[str]]]]:
    """(title, header, rows) of each table of the report."""
    heads = [_short(b) for b in by]
    main = []
    for g in groups:
        lat = g["latency_s"]
        main.append(
            [
                *(_value(g["group"][b]) for b in by),
                str(g["runs"]),
                str(g["errors"]),
                _pct(g["success"]),
                _mean(g["energy_wh"]),
                _mean(g["replans"], 2),
                _ms(lat.get("p50")),
                _ms(lat.get("p95")),
                _ms(lat.get("max")),
            ]
        )
    tables = [
        (
            "Outcomes, energy and replanning",
            [
                *heads,
                "runs",
                "errors",
                "success [95 % CI]",
                "energy Wh, mean [95 % CI]",
                "replans, mean [95 % CI]",
                "latency p50 ms",
                "latency p95 ms",
                "latency max ms",
            ],
            main,
        )
    ]
    whale = [g for g in groups if "whale" in g]
    if whale:
        tables.append(
            (
                "Whale tracking",
                [
                    *heads,
                    "runs",
                    "perceived [95 % CI]",
                    "returned to start [95 % CI]",
                    "first seen, step [95 % CI]",
                    "tracked, steps [95 % CI]",
                    "track lost [95 % CI]",
                    "Wh per step followed",
                ],
                [
                    [
                        *(_value(g["group"][b]) for b in by),
                        str(g["whale"]["runs"]),
                        _pct(g["whale"]["perceived"]),
                        _pct(g["whale"]["returned_to_start"]),
                        _mean(g["whale"]["first_perceived_step"]),
                        _mean(g["whale"]["tracking_steps"]),
                        _pct(g["whale"]["lost"]),
                        _value(
                            None
                            if g["whale"]["energy_per_step_followed_wh"] is None
                            else round(g["whale"]["energy_per_step_followed_wh"], 4)
                        ),
                    ]
                    for g in whale
                ],
            )
        )
    pipe = [g for g in groups if "pipeline" in g]
    if pipe:
        tables.append(
            (
                "Pipeline inspection",
                [
                    *heads,
                    "runs",
                    "inspected share, mean [95 % CI]",
                    "steps, mean",
                    "mission time s, mean",
                ],
                [
                    [
                        *(_value(g["group"][b]) for b in by),
                        str(g["pipeline"]["runs"]),
                        _mean(g["pipeline"]["inspected_fraction"], 3),
                        _mean(g["steps"]),
                        _mean(g["duration_s"], 0),
                    ]
                    for g in pipe
                ],
            )
        )
    return tables


def _md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    def esc(s: str) -> str:
        return s.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(esc(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


# ---------------------------------------------------------------------- figures
def _figure_groups(groups: Sequence[Mapping[str, Any]]) -> tuple[list[Mapping[str, Any]], str]:
    shown = list(groups[:MAX_FIGURE_GROUPS])
    note = f" (first {len(shown)} of {len(groups)} groups)" if len(groups) > len(shown) else ""
    return shown, note


def _success_figure(groups: Sequence[Mapping[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown, note = _figure_groups(groups)
    labels = [group_label(g["group"]) for g in shown]
    has_whale = any("whale" in g for g in shown)
    panels = [("completed", lambda g: g["success"])]
    if has_whale:
        panels.append(
            ("returned to the start (whale)", lambda g: g.get("whale", {}).get("returned_to_start"))
        )
    height = max(2.5, 0.42 * len(shown) + 1.6)
    fig, axes = plt.subplots(
        1, len(panels), figsize=(6.5 * len(panels), height), sharey=True, squeeze=False
    )
    ys = list(range(len(shown)))[::-1]
    for ax, (title, get) in zip(axes[0], panels, strict=True):
        for y, g in zip(ys, shown, strict=True):
            r = get(g)
            if not r or r.get("rate") is None:
                continue
            rate = 100 * r["rate"]
            lo, hi = 100 * r["lo"], 100 * r["hi"]
            ax.barh(y, rate, color="#4c78a8", alpha=0.75, height=0.6)
            ax.errorbar(
                rate, y, xerr=[[rate - lo], [hi - rate]], fmt="none", ecolor="black", capsize=4
            )
            ax.text(min(hi + 1.5, 101), y, f"{rate:.0f} %  n={r['n']}", va="center", fontsize=8)
        ax.set_xlim(0, 118)
        ax.set_xticks([0, 25, 50, 75, 100])
        ax.set_xlabel("% of runs (Wilson 95 % interval)")
        ax.set_title(title)
        ax.grid(axis="x", alpha=0.3)
    axes[0][0].set_yticks(ys)
    axes[0][0].set_yticklabels(labels, fontsize=8)
    fig.suptitle("Success rates" + note)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _energy_figure(
    groups: Sequence[Mapping[str, Any]], members: Sequence[Sequence[float]], path: Path
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown, note = _figure_groups(groups)
    data = [list(m) for m in members[: len(shown)]]
    labels = [group_label(g["group"]) for g in shown]
    height = max(2.5, 0.42 * len(shown) + 1.6)
    fig, ax = plt.subplots(figsize=(8, height))
    ys = list(range(1, len(shown) + 1))[::-1]
    filled = [(y, d) for y, d in zip(ys, data, strict=True) if d]
    if filled:
        import inspect

        horizontal: dict[str, Any] = (
            {"orientation": "horizontal"}
            if "orientation" in inspect.signature(ax.boxplot).parameters
            else {"vert": False}  # matplotlib < 3.10
        )
        ax.boxplot(
            [d for _, d in filled],
            positions=[y for y, _ in filled],
            widths=0.55,
            showfliers=True,
            flierprops={"markersize": 3, "alpha": 0.5},
            **horizontal,
        )
    for y, g in zip(ys, shown, strict=True):
        e = g["energy_wh"]
        if e.get("mean") is not None:
            ax.plot(e["mean"], y, "D", color="#e45756", markersize=5, zorder=3)
            if e.get("lo") is not None:
                ax.hlines(y, e["lo"], e["hi"], color="#e45756", linewidth=3, zorder=3)
    ax.set_yticks(ys)
    ax.set_yticklabels(labels, fontsize=8)
    ax.set_xlabel("energy used per run, Wh (box: quartiles; red: mean and its 95 % interval)")
    ax.set_title("Energy" + note)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _latency_figure(
    groups: Sequence[Mapping[str, Any]], members: Sequence[Sequence[float]], path: Path
) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    pooled = [1000 * x for m in members for x in m if x > 0]
    fig, ax = plt.subplots(figsize=(8, 4.2))
    if pooled:
        lo, hi = max(min(pooled), 1e-3), max(pooled)
        log_x = hi > lo * 1.5
        bins: Any = np.geomspace(lo, hi * 1.0001, 40).tolist() if log_x else 30
        ax.hist(pooled, bins=bins, color="#bab0ac", label=f"all replans (n={len(pooled)})")
        if len(groups) <= 8 and len(groups) > 1:
            for g, m in zip(groups, members, strict=False):
                xs = [1000 * x for x in m if x > 0]
                if xs:
                    ax.hist(
                        xs, bins=bins, histtype="step", linewidth=1.4, label=group_label(g["group"])
                    )
        for q, style in ((50, "--"), (95, ":")):
            v = float(np.percentile(pooled, q))
            ax.axvline(v, color="black", linestyle=style, linewidth=1)
            ax.text(v, ax.get_ylim()[1] * 0.95, f" p{q} {v:.1f} ms", fontsize=8, va="top")
        if log_x:
            from matplotlib.ticker import FuncFormatter

            ax.set_xscale("log")
            plain = FuncFormatter(lambda v, _: f"{v:g}")
            ax.xaxis.set_major_formatter(plain)
            ax.xaxis.set_minor_formatter(
                FuncFormatter(lambda v, _: f"{v:g}" if f"{v:g}"[0] in "25" else "")
            )
        ax.legend(fontsize=7, loc="upper right")
    else:
        ax.text(
            0.5, 0.5, "no replans in these runs", ha="center", va="center", transform=ax.transAxes
        )
    ax.set_xlabel("replanning latency, ms (ReplanRecord.seconds)")
    ax.set_ylabel("replans")
    ax.set_title("Replanning latency")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


# ---------------------------------------------------------------------- exports
def _flat_rows(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], list[dict[str, Any]]]:
    paths = group_fields(rows)[len(ROW_FIELDS) :]
    names = list(COLUMN_NAMES)
    columns = {p: (p if p not in names else f"override.{p}") for p in paths}
    out = []
    for r in rows:
        flat: dict[str, Any] = {}
        for n in names:
            v = r.get(n)
            flat[n] = json.dumps(v, sort_keys=True) if isinstance(v, dict | list) else v
        ov = r.get("overrides") or {}
        for p, col in columns.items():
            v = ov.get(p)
            flat[col] = json.dumps(v, sort_keys=True) if isinstance(v, dict | list) else v
        out.append(flat)
    # a column whose values are of mixed kinds (numbers and names) is written as text
    for col in columns.values():
        kinds = {type(f[col]) for f in out if f[col] is not None}
        if len(kinds) > 1 and not kinds <= {int, float}:
            for f in out:
                if f[col] is not None:
                    f[col] = json.dumps(f[col]) if not isinstance(f[col], str) else f[col]
    return [*names, *columns.values()], out


def export_runs(rows: Sequence[Mapping[str, Any]], out: Path, fmt: str) -> Path:
    """Write the runs table to `out/runs.<fmt>` (csv or parquet)."""
    header, flat = _flat_rows(rows)
    if fmt == "csv":
        target = out / "runs.csv"
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n")
        w.writeheader()
        for f in flat:
            w.writerow({k: ("" if v is None else v) for k, v in f.items()})
        atomic_write_text(target, buf.getvalue())
        return target
    if fmt == "parquet":
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            raise CampaignError(
                "--format parquet needs pyarrow: pip install 'auvplan[parquet]' (or pyarrow)"
            ) from None
        target = out / "runs.parquet"
        table = pa.Table.from_pylist(flat) if flat else pa.table({h: [] for h in header})
        table = table.select(header) if flat else table
        with atomic_path(target) as tmp:
            pq.write_table(table, tmp)
        return target
    raise CampaignError(f"--format: must be one of {', '.join(FORMATS)} (got {fmt!r})")


# ---------------------------------------------------------------------- the report
def _png_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Roboto,'Helvetica Neue',Arial,sans-serif;
margin:2em auto;max-width:1200px;padding:0 1em;color:#222}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:1.6em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.6em 0;font-size:.88em}
th,td{border:1px solid #ccc;padding:.25em .55em;text-align:right}
th{background:#f3f3f3}td:first-child,th:first-child{text-align:left}
img{max-width:100%;border:1px solid #eee;margin:.5em 0}
code{background:#f6f6f6;padding:0 .2em}.note{color:#555;font-size:.9em}
"""


def _html_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    h = "".join(f"<th>{html.escape(c)}</th>" for c in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><thead><tr>{h}</tr></thead><tbody>{body}</tbody></table>"


def _campaign_lines(camps: Sequence[Mapping[str, Any]]) -> list[list[str]]:
    return [
        [
            str(c.get("id")),
            str(c.get("name")),
            str(c.get("spec_hash"))[:12],
            str(c.get("engine")),
            str(c.get("address") or ("local" if c.get("engine") == "ray" else "in process")),
            str(c.get("cluster") or "–"),
            str(c.get("workers")),
            str(c.get("status")),
            str(c.get("runs_planned")),
            str(c.get("runs_skipped")),
            str(c.get("runs_done")),
            str(c.get("runs_failed")),
            str(c.get("started_at")),
        ]
        for c in camps
    ]


_CAMPAIGN_HEADER = [
    "id",
    "campaign",
    "spec hash",
    "engine",
    "address",
    "cluster",
    "workers",
    "status",
    "planned",
    "skipped",
    "ran",
    "errors",
    "started (UTC)",
]


def write_report(
    store: str | Path,
    out: str | Path,
    by: Sequence[str] = (),
    formats: Sequence[str] = (),
    campaigns: Sequence[str] = (),
) -> list[Path]:
    """Write the report of `store` into `out` (created); returns the files written."""
    from auvplan import __version__

    for fmt in formats:
        if fmt not in FORMATS:
            raise CampaignError(f"--format: must be one of {', '.join(FORMATS)} (got {fmt!r})")
    rows, camps = load_rows(store, campaigns)
    if not rows:
        raise CampaignError(f"'{store}' holds no runs yet")
    fields = check_fields(rows, by) if by else default_fields(rows)
    target = Path(out)
    if target.exists() and not target.is_dir():
        raise CampaignError(f"--out: '{target}' exists and is not a directory")
    try:
        target.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CampaignError(f"--out: cannot create directory '{target}' ({exc.strerror})") from None

    members = group_rows(rows, fields)
    groups = grouped(rows, fields)
    ok_members = [[r for r in m if r.get("error") is None] for _, m in members]
    energy = [[r["energy_used"] for r in m if r.get("energy_used") is not None] for m in ok_members]
    latency = [[x for r in m for x in (r.get("latencies_s") or [])] for m in ok_members]

    files: list[Path] = []
    figures = [
        _success_figure(groups, target / "success_rates.png"),
        _energy_figure(groups, energy, target / "energy.png"),
        _latency_figure(groups, latency, target / "latency.png"),
    ]
    files += figures
    for fmt in dict.fromkeys(formats):
        files.append(export_runs(rows, target, fmt))

    errors = [r for r in rows if r.get("error") is not None]
    tables = _tables(groups, fields)
    generated = datetime.now(UTC).isoformat(timespec="seconds")
    doc = {
        "auvplan_version": __version__,
        "generated_at": generated,
        "store": str(store),
        "campaigns": [
            {
                k: (json.loads(v) if k == "spec" and v else v)
                for k, v in c.items()
                if k != "spec_text"
            }
            for c in camps
        ],
        "runs": len(rows),
        "errors": len(errors),
        "by": fields,
        "groups": groups,
        "error_runs": [
            {k: r.get(k) for k in ("key", "mission", "overrides", "seed", "replan", "error")}
            for r in errors[:200]
        ],
        "figures": [p.name for p in figures],
        "exports": [p.name for p in files if p.suffix in (".csv", ".parquet")],
    }
    json_path = target / "report.json"
    atomic_write_text(json_path, json_text(doc, indent=2) + "\n")

    md = [
        "# Campaign report",
        "",
        f"auvplan {__version__}; store `{store}`; {len(rows)} runs, {len(errors)} with an "
        f"error; grouped by {', '.join(f'`{f}`' for f in fields)}. Generated {generated}.",
        "",
        "Rates count the runs that have a result; the interval is Wilson's 95 % score "
        "interval. Means come with the Student-t 95 % interval of the mean. Latencies are "
        "every replan of every run in the group (the adapter's calls after the initial plan).",
        "",
        "## Campaigns",
        "",
        _md_table(_CAMPAIGN_HEADER, _campaign_lines(camps)),
        "",
    ]
    for title, header, body in tables:
        md += [f"## {title}", "", _md_table(header, body), ""]
    md += [
        "## Figures",
        "",
        "![success rates](success_rates.png)",
        "",
        "![energy](energy.png)",
        "",
        "![latency](latency.png)",
        "",
    ]
    if errors:
        md += ["## Runs with an error", ""]
        md.append(
            _md_table(
                ["mission", "seed", "overrides", "error"],
                [
                    [str(r["mission"]), str(r["seed"]), json.dumps(r["overrides"]), str(r["error"])]
                    for r in errors[:MAX_ERRORS_LISTED]
                ],
            )
        )
        if len(errors) > MAX_ERRORS_LISTED:
            md.append(f"\n... and {len(errors) - MAX_ERRORS_LISTED} more (report.json).")
        md.append("")
    md_path = target / "report.md"
    atomic_write_text(md_path, "\n".join(md))

    title = ", ".join(dict.fromkeys(c["name"] for c in camps)) or str(store)
    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>Campaign report: {html.escape(title)}</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>Campaign report</h1>",
        f"<p>auvplan {html.escape(__version__)}; store <code>{html.escape(str(store))}</code>; "
        f"{len(rows)} runs, {len(errors)} with an error; grouped by "
        f"{html.escape(', '.join(fields))}. Generated {html.escape(generated)}.</p>",
        "<p class='note'>Rates count the runs that have a result, with Wilson's 95 % score "
        "interval; means come with the Student-t 95 % interval of the mean; latencies are "
        "every replan of every run in the group.</p>",
        "<h2>Campaigns</h2>",
        _html_table(_CAMPAIGN_HEADER, _campaign_lines(camps)),
    ]
    for title, header, body in tables:
        parts += [f"<h2>{html.escape(title)}</h2>", _html_table(header, body)]
    parts.append("<h2>Figures</h2>")
    for p in figures:
        parts.append(f"<img alt='{html.escape(p.stem)}' src='{_png_uri(p)}'>")
    if errors:
        parts.append("<h2>Runs with an error</h2>")
        parts.append(
            _html_table(
                ["mission", "seed", "overrides", "error"],
                [
                    [str(r["mission"]), str(r["seed"]), json.dumps(r["overrides"]), str(r["error"])]
                    for r in errors[:MAX_ERRORS_LISTED]
                ],
            )
        )
    parts.append("</body></html>\n")
    html_path = target / "report.html"
    atomic_write_text(html_path, "\n".join(parts))
    return [md_path, json_path, html_path, *files]
