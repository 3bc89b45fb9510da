"""What the pieces of the HTML report share: colours, the font, plotly's configuration and
the helpers that write hover text. Imports no plotly."""

from __future__ import annotations

import html
import textwrap
from collections.abc import Sequence
from typing import Any

from auvplan.sim.log import ReplanRecord, RunLog

VEHICLE = "#d62728"
START = "#ffc107"
END = "#8b0000"
PIPELINE = "#1f77b4"
CURRENT = "#2ca02c"
BELIEF = "#8e44ad"
WHALE = "#138d75"
REPLAN = "#ff8c00"
INFEASIBLE = "#c0392b"
OBSTACLE = "#6e6e6e"
EMERGENCY = "#d100d1"
FAULT = "#222222"
AREA = "#8a8f99"
PERCEPTION = "#7b5ea7"

#: Primitive bars of the timeline, by primitive name (cycled).
PRIMITIVE_COLOURS = (
    "#8dd3c7",
    "#bebada",
    "#fdb462",
    "#80b1d3",
    "#b3de69",
    "#fccde5",
    "#ffffb3",
    "#bc80bd",
    "#ccebc5",
    "#d9d9d9",
)

PLOT_CONFIG: dict[str, Any] = {
    "displaylogo": False,
    "responsive": True,
    "scrollZoom": True,
    "toImageButtonOptions": {"format": "png", "scale": 2},
}

#: The plots' font; style.css names the same for the page.
FONT = (
    "system-ui, -apple-system, 'Segoe UI', Roboto, 'Helvetica Neue', Arial, "
    "'Noto Sans', 'Liberation Sans', sans-serif"
)


def esc(value: Any) -> str:
    """`value` as HTML text (quotes escaped too)."""
    return html.escape(str(value), quote=True)


def hover_text(text: str, width: int = 64) -> str:
    """Text for a plotly hover label: escaped, wrapped at `width` characters."""
    lines = textwrap.wrap(str(text), width=width) or [""]
    return "<br>".join(html.escape(line, quote=False) for line in lines)


def point_str(p: Sequence[float]) -> str:
    """A cell or a point: "(4, 4, 4)", "(2.5, 10, 3)"."""
    return "(" + ", ".join(f"{float(v):g}" for v in p) + ")"


def numbered_calls(log: RunLog) -> list[tuple[str, ReplanRecord]]:
    """(label, record) per adapter call: "initial" for the initial call, else 1, 2, ..."""
    out: list[tuple[str, ReplanRecord]] = []
    n = 0
    for r in log.adapter_calls:
        if r.kind == "initial":
            out.append(("initial", r))
        else:
            n += 1
            out.append((str(n), r))
    return out


def replan_hover(label: str, r: ReplanRecord) -> str:
    """The hover text of an adapter call ("initial" or its replan number)."""
    head = "initial plan" if label == "initial" else f"replan {label}"
    found = "plan found" if r.feasible else "NO feasible plan"
    return (
        f"<b>{head}</b> at step {r.step}<br>"
        f"cause: {hover_text(r.cause)}<br>"
        f"{1000.0 * r.seconds:.1f} ms, {r.n_states:,} states, {esc(r.algorithm)}"
        f" ({r.iterations} iterations)<br>"
        f"{found}, {r.plan_length} primitive{'s' if r.plan_length != 1 else ''}"
    )


def primitive_name(primitive: str) -> str:
    """ "goto(x=3, y=2)" -> "goto"."""
    return primitive.split("(", 1)[0] or primitive
