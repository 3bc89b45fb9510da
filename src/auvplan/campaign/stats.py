"""Statistics of campaign rows: rates with Wilson intervals, means with t intervals,
latency percentiles, grouped by any field.

Rows are the dicts of the store's `runs` table (:meth:`auvplan.campaign.store.Store.rows`,
or ``RunResult.row``). A group's rates count the runs that have a result (no `error`);
the runs with an error are counted apart.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = [
    "Z95",
    "field_value",
    "group_fields",
    "group_rows",
    "group_stats",
    "mean_ci",
    "percentiles",
    "whale_statistics",
    "wilson",
]

Z95 = 1.959963984540054  # the standard normal's 97.5 % quantile

#: Fields of a row one can group by, besides the override paths.
ROW_FIELDS = (
    "campaign",
    "mission",
    "scenario",
    "mission_type",
    "algorithm",
    "replan",
    "seed",
    "repeat",
    "host",
    "outcome",
    "auvplan_version",
)


def wilson(successes: int, n: int, z: float = Z95) -> tuple[float | None, float | None]:
    """The Wilson score interval of a binomial proportion (95 % by default); (None, None)
    when n is 0. Unlike the normal approximation it stays inside [0, 1] and is sensible at
    0 and n successes."""
    if n <= 0:
        return None, None
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return lo, hi


def mean_ci(values: Sequence[float], confidence: float = 0.95) -> dict[str, float | None]:
    """Mean, standard deviation and the Student-t confidence interval of the mean."""
    xs = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    n = len(xs)
    if n == 0:
        return {"n": 0, "mean": None, "sd": None, "lo": None, "hi": None, "median": None}
    mean = sum(xs) / n
    ordered = sorted(xs)
    median = (ordered[(n - 1) // 2] + ordered[n // 2]) / 2
    if n == 1:
        return {"n": 1, "mean": mean, "sd": None, "lo": None, "hi": None, "median": median}
    from scipy.stats import t

    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / (n - 1))
    half = float(t.ppf(0.5 + confidence / 2, n - 1)) * sd / math.sqrt(n)
    return {"n": n, "mean": mean, "sd": sd, "lo": mean - half, "hi": mean + half, "median": median}


def percentiles(values: Sequence[float], qs: Sequence[float] = (50, 95, 99)) -> dict[str, Any]:
    """Percentiles (linear interpolation, numpy's default) and the maximum."""
    xs = [float(v) for v in values]
    out: dict[str, Any] = {"n": len(xs)}
    if not xs:
        out.update({f"p{q:g}": None for q in qs})
        out["max"] = None
        return out
    import numpy as np

    arr = np.asarray(xs)
    for q in qs:
        out[f"p{q:g}"] = float(np.percentile(arr, q))
    out["max"] = float(arr.max())
    return out


# ---------------------------------------------------------------------- grouping
def field_value(row: Mapping[str, Any], name: str) -> Any:
    """A row's value of a grouping field: a column, or an override path (None where the
    run did not set it)."""
    if name in row and name not in ("overrides",):
        return row[name]
    overrides = row.get("overrides") or {}
    if isinstance(overrides, str):
        overrides = json.loads(overrides)
    return overrides.get(name)


def group_fields(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The fields one can group these rows by: row fields, then every override path."""
    paths: list[str] = []
    for r in rows:
        for p in r.get("overrides") or {}:
            if p not in paths:
                paths.append(p)
    return [*ROW_FIELDS, *paths]


def default_fields(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The grouping when none is asked for: the mission, then whatever varies of the
    replan setting and the override paths."""
    out = ["mission"]
    for name in ["replan", *group_fields(rows)[len(ROW_FIELDS) :]]:
        values = {_hashable(field_value(r, name)) for r in rows}
        if len(values) > 1:
            out.append(name)
    return out


def _hashable(v: Any) -> Any:
    return json.dumps(v, sort_keys=True) if isinstance(v, dict | list) else v


def _sort_key(v: Any) -> tuple[int, Any]:
    if v is None:
        return (3, "")
    if isinstance(v, bool):
        return (0, int(v))
    if isinstance(v, int | float):
        return (1, v)
    return (2, str(v))


def group_rows(
    rows: Sequence[Mapping[str, Any]], by: Sequence[str]
) -> list[tuple[tuple[Any, ...], list[Mapping[str, Any]]]]:
    """Rows grouped by the values of `by`, the groups in order of those values (numbers
    from high to low: 100 % perception first)."""
    groups: dict[tuple[Any, ...], list[Mapping[str, Any]]] = {}
    for r in rows:
        k = tuple(_hashable(field_value(r, f)) for f in by)
        groups.setdefault(k, []).append(r)

    def order(item: tuple[tuple[Any, ...], list[Any]]) -> list[tuple[int, Any]]:
        out = []
        for v in item[0]:
            kind, val = _sort_key(v)
            out.append((kind, -val if kind in (0, 1) else val))
        return out

    return sorted(groups.items(), key=order)


def _rate(rows: Sequence[Mapping[str, Any]], test: Callable[[Mapping[str, Any]], bool]) -> dict:
    n = len(rows)
    k = sum(1 for r in rows if test(r))
    lo, hi = wilson(k, n)
    return {"k": k, "n": n, "rate": (k / n) if n else None, "lo": lo, "hi": hi}


def _pooled_ratio(num: Sequence[Any], den: Sequence[Any]) -> float | None:
    """sum(num) / sum(den) over the pairs where both are known; None when den sums to 0."""
    pairs = [(float(a), float(b)) for a, b in zip(num, den, strict=True) if None not in (a, b)]
    total = sum(b for _, b in pairs)
    return sum(a for a, _ in pairs) / total if total > 0 else None


def group_stats(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The statistics of one group of rows."""
    ok = [r for r in rows if r.get("error") is None]
    latencies = [x for r in ok for x in (r.get("latencies_s") or [])]
    whale = [r for r in ok if r.get("mission_type") == "whale_tracking"]
    pipeline = [r for r in ok if r.get("mission_type") == "pipeline_tracking"]
    out: dict[str, Any] = {
        "runs": len(rows),
        "errors": len(rows) - len(ok),
        "timeouts": sum(1 for r in rows if str(r.get("error") or "").startswith("timeout")),
        "outcomes": {
            o: sum(1 for r in ok if r.get("outcome") == o)
            for o in ("completed", "aborted", "failed")
        },
        "success": _rate(ok, lambda r: r.get("outcome") == "completed"),
        "energy_wh": mean_ci([r["energy_used"] for r in ok if r.get("energy_used") is not None]),
        "steps": mean_ci([r["steps"] for r in ok if r.get("steps") is not None]),
        "duration_s": mean_ci([r["duration_s"] for r in ok if r.get("duration_s") is not None]),
        "replans": mean_ci([r["replans"] for r in ok if r.get("replans") is not None]),
        "latency_s": percentiles(latencies),
        "wall_s": mean_ci([r["wall_s"] for r in ok if r.get("wall_s") is not None]),
    }
    if whale:
        seen = [r for r in whale if r.get("first_perceived_step") is not None]
        out["whale"] = {
            "runs": len(whale),
            "perceived": _rate(whale, lambda r: r.get("first_perceived_step") is not None),
            "returned_to_start": _rate(whale, lambda r: bool(r.get("returned_to_start"))),
            "first_perceived_step": mean_ci([r["first_perceived_step"] for r in seen]),
            "tracking_steps": mean_ci([r.get("tracking_steps") or 0 for r in whale]),
            "lost": _rate(whale, lambda r: r.get("track_lost_step") is not None),
            "energy_per_step_followed_wh": _pooled_ratio(
                [r.get("follow_energy_wh") for r in whale], [r.get("follow_steps") for r in whale]
            ),
        }
    if pipeline:
        out["pipeline"] = {
            "runs": len(pipeline),
            "inspected_fraction": mean_ci(
                [
                    r["inspected_fraction"]
                    for r in pipeline
                    if r.get("inspected_fraction") is not None
                ]
            ),
        }
    return out


def grouped(rows: Sequence[Mapping[str, Any]], by: Sequence[str]) -> list[dict[str, Any]]:
    """One dict per group: the grouping values under `group` and the group's statistics."""
    return [
        {"group": dict(zip(by, key, strict=True)), **group_stats(members)}
        for key, members in group_rows(rows, by)
    ]


# ---------------------------------------------------------------------- the demo's table
def _mean3(values: Sequence[float]) -> float | None:
    return round(sum(values) / len(values), 3) if values else None


def whale_statistics(scenario: str, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The demo's statistics of one whale scenario over seeds, from campaign rows (the
    thesis pattern is one of rates: how often the track is lost and the vehicle returns,
    how late the whale is seen), with the Wilson 95 % interval of each rate."""
    n = len(rows)
    first = [r["first_perceived_step"] for r in rows if r.get("first_perceived_step") is not None]
    tracking = [r.get("tracking_steps") or 0 for r in rows]

    def rate(k: int) -> float | None:
        return round(k / n, 4) if n else None

    def ci(k: int) -> list[float] | None:
        lo, hi = wilson(k, n)
        return None if lo is None or hi is None else [round(lo, 4), round(hi, 4)]

    completed = sum(1 for r in rows if r.get("outcome") == "completed")
    returned = sum(1 for r in rows if bool(r.get("returned_to_start")))
    return {
        "scenario": scenario,
        "runs": n,
        "seeds": sorted(int(r["seed"]) for r in rows),
        "completed_rate": rate(completed),
        "perceived_rate": rate(len(first)),
        "returned_to_start_rate": rate(returned),
        "mean_first_perceived_step": _mean3(first),
        "mean_tracking_steps": _mean3(tracking),
        "min_tracking_steps": min(tracking) if tracking else None,
        "max_tracking_steps": max(tracking) if tracking else None,
        "completed_rate_ci95": ci(completed),
        "returned_to_start_rate_ci95": ci(returned),
    }
