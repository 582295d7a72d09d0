"""The benchmark's summary: the paper's Table 5 (statistics of every metric per method and definition), as
rows for ``summary.csv``, as markdown, and as box plots.

Statistics over the rows of one method: ``n`` finite values, min, max, mean and the sample standard deviation
(``ddof=1``; empty for n < 2). Which rows count:

- ``planning/success``: every query (1 solved, 0 not), so its mean is the success rate;
- ``planning/reachable``: every query (1 when start and goal share a 4-connected free region);
- ``planning/query_ms``: every query; ``planning/build_ms``: one value per map (the roadmap is built once);
- ``planning/length_m`` and the ``paper``/``barn`` metrics: the solved queries;
- ``flight/*``: the flown paths (``flight/flown_ok`` over every flight tried).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ground_tools.metrics import BARN_KEYS, PAPER_KEYS

__all__ = ["summarize", "markdown", "boxplots", "SUMMARY_COLUMNS", "PAPER_TABLE5", "FLIGHT_METRICS"]

SUMMARY_COLUMNS = ("method", "group", "metric", "n", "min", "max", "mean", "std")

#: The paper's Table 5 means (SkelUnet, Zhang-Suen, A*), paper definitions.
PAPER_TABLE5: dict[str, dict[str, float]] = {
    "skelunet": dict(zip(PAPER_KEYS, (8.32, 18.17, 0.25, 22.70, 0.68), strict=True)),
    "zhang-suen": dict(zip(PAPER_KEYS, (8.78, 18.60, 0.36, 23.63, 0.67), strict=True)),
    "astar": dict(zip(PAPER_KEYS, (6.06, 17.54, 1.17, 22.01, 0.78), strict=True)),
}

#: Flight columns summarised (``flight`` group), in order.
FLIGHT_METRICS = (
    "flown_ok", "flight_time_s", "airborne_time_s", "collisions", "collision_events", "near_collisions",
    "endpoint_collisions", "planned_collisions", "min_clearance_m", "tracking_rms_m", "tracking_max_m",
    "goal_error_m", "speedup",
)  # fmt: skip
_PLANNING = ("success", "reachable", "length_m", "build_ms", "query_ms")


def _num(v: Any) -> float:
    if v is None or v == "":
        return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _stats(values: Sequence[float]) -> dict[str, Any]:
    a = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if a.size == 0:
        return {"n": 0, "min": "", "max": "", "mean": "", "std": ""}
    return {
        "n": int(a.size),
        "min": float(a.min()),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "std": float(a.std(ddof=1)) if a.size > 1 else "",
    }


def summarize(rows: list[dict[str, Any]], methods: Sequence[str]) -> list[dict[str, Any]]:
    """Summary rows (:data:`SUMMARY_COLUMNS`) for each method: planning, paper, barn and, where any path
    was flown, flight statistics (module docstring)."""
    out: list[dict[str, Any]] = []
    for m in methods:
        mine = [r for r in rows if r["method"] == m]
        ok = [r for r in mine if int(r["success"]) == 1]
        for metric in _PLANNING:
            if metric == "build_ms":
                seen: dict[str, float] = {}
                for r in mine:
                    seen.setdefault(r["map"], _num(r["build_ms"]))
                vals = list(seen.values())
            else:
                vals = [_num(r.get(metric)) for r in (ok if metric == "length_m" else mine)]
            out.append({"method": m, "group": "planning", "metric": metric, **_stats(vals)})
        for group, keys in (("paper", PAPER_KEYS), ("barn", BARN_KEYS)):
            for k in keys:
                vals = [_num(r.get(f"{group}_{k}")) for r in ok]
                out.append({"method": m, "group": group, "metric": k, **_stats(vals)})
        tried = [r for r in mine if r.get("flown") in (0, 1, "0", "1")]
        if tried:
            flown = [r for r in tried if int(r["flown"]) == 1]
            for k in FLIGHT_METRICS:
                if k == "flown_ok":
                    vals = [float(r["flown"]) for r in tried]
                else:
                    vals = [_num(r.get(k)) for r in flown]
                out.append({"method": m, "group": "flight", "metric": k, **_stats(vals)})
    return out


def _fmt(v: Any, digits: int = 3) -> str:
    if v == "" or v is None:
        return "–"
    if isinstance(v, int):
        return str(v)
    return f"{float(v):.{digits}f}"


def markdown(
    summary: list[dict[str, Any]],
    methods: Sequence[str],
    *,
    coverage_rows: list[dict[str, Any]] | None = None,
    timing: dict[str, Any] | None = None,
) -> str:
    """``summary.md``: Table 5 (means, paper definitions) beside the paper's, then every statistic."""
    get = {(r["method"], r["group"], r["metric"]): r for r in summary}
    lines = ["# Benchmark summary", ""]
    if timing:
        lines += [f"{timing['maps']} maps, {timing['queries']} queries, {timing['workers']} workers; "
                  "planning "
                  f"{timing['planning_wall_s']:.1f} s wall"
                  + (f", flying {timing['flying_wall_s']:.1f} s wall" if timing.get("flying_wall_s") else ""),
                  ""]  # fmt: skip
    lines += ["## Table 5: means, paper definitions (this run | the paper)", ""]
    heads = [f"{m} | {m} (paper)" if m in PAPER_TABLE5 else m for m in methods]
    lines.append("| metric | " + " | ".join(heads) + " |")
    lines.append("|---|" + "---|" * sum(2 if m in PAPER_TABLE5 else 1 for m in methods))
    for k in PAPER_KEYS:
        cells = []
        for m in methods:
            ours = _fmt(get.get((m, "paper", k), {}).get("mean", ""), 2)
            ref = PAPER_TABLE5.get(m, {}).get(k)
            cells.append(f"{ours} | {ref:.2f}" if ref is not None else ours)
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    sr = [_fmt(get.get((m, "planning", "success"), {}).get("mean", ""), 3)
          + (" | –" if m in PAPER_TABLE5 else "")
          for m in methods]  # fmt: skip
    lines.append("| success rate | " + " | ".join(sr) + " |")
    lines += ["", "## Every statistic", "", "| method | group | metric | n | min | max | mean | std |",
              "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for r in summary:
        lines.append(
            f"| {r['method']} | {r['group']} | {r['metric']} | {r['n']} | {_fmt(r['min'])} "
            f"| {_fmt(r['max'])} "
            f"| {_fmt(r['mean'])} | {_fmt(r['std'])} |"
        )
    if coverage_rows:
        lines += ["", "## Roadmap coverage of the free space (share of free cells that see a vertex within "
                  "the radius)", "", "| roadmap | maps | mean vertices | radius m | mean coverage |",
                  "|---|---|---|---|---|"]  # fmt: skip
        by: dict[tuple[str, float], list[dict[str, Any]]] = {}
        for r in coverage_rows:
            by.setdefault((r["roadmap"], float(r["radius_m"])), []).append(r)
        for (name, radius), rs in sorted(by.items(), key=lambda kv: (kv[0][1], kv[0][0])):
            v = np.mean([float(r["vertices"]) for r in rs])
            c = np.mean([float(r["coverage"]) for r in rs])
            lines.append(f"| {name} | {len(rs)} | {v:.1f} | {radius:g} | {c:.3f} |")
    return "\n".join(lines) + "\n"


def boxplots(
    rows: list[dict[str, Any]], methods: Sequence[str], out_png: Path, *, flown: bool = False
) -> None:
    """One PNG, a panel per metric (paper row, BARN row, with ``flown`` a flight row), a box per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [("paper", k) for k in PAPER_KEYS] + [("barn", k) for k in BARN_KEYS]
    if flown:
        panels += [("flight", k) for k in ("collisions", "near_collisions", "tracking_rms_m", "flight_time_s",
                                           "speedup")]  # fmt: skip
    ncols = 5
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(4 * ncols, 3.3 * nrows), squeeze=False)
    for ax, (group, k) in zip(axes.ravel(), panels, strict=False):
        data, labels = [], []
        for m in methods:
            if group == "flight":
                src = [r for r in rows if r["method"] == m and str(r.get("flown")) == "1"]
                vals = [_num(r.get(k)) for r in src]
            else:
                src = [r for r in rows if r["method"] == m and int(r["success"]) == 1]
                vals = [_num(r.get(f"{group}_{k}")) for r in src]
            data.append([v for v in vals if math.isfinite(v)] or [math.nan])
            labels.append(m)
        ax.boxplot(data, showmeans=True)
        ax.set_xticks(range(1, len(labels) + 1), labels, rotation=20, fontsize=8)
        ax.set_title(f"{group}: {k}", fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)
