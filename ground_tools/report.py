"""The benchmark's summary: the paper's Table 5 (statistics of every metric per method and definition), as
rows for ``summary.csv``, as markdown, and as box plots.

Statistics over the rows of one method: ``n`` finite values, min, max, mean and the sample standard deviation
(``ddof=1``; empty for n < 2). Which rows count:

- ``planning/success``: every query (1 solved, 0 not: a query refused for the robot's radius counts as
  not solved), so its mean is the success rate;
- ``planning/reachable``: every query (1 when start and goal share a 4-connected free region);
  ``planning/cspace_ends``, ``planning/cspace_reachable``: the same for the robot's configuration space
  (both ends admit the disc; the disc can fly from one to the other);
- ``planning/path_clearance_m``: the solved queries (the planned polyline's least distance to a wall);
- ``barn/tortuosity_chord_over_arc``: 1 / BARN's arc / chord per solved query (for the dominance check);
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

__all__ = [
    "summarize",
    "markdown",
    "boxplots",
    "pareto",
    "dominance",
    "SUMMARY_COLUMNS",
    "PAPER_TABLE5",
    "PAPER_BEST",
    "FLIGHT_METRICS",
]

SUMMARY_COLUMNS = ("method", "group", "metric", "n", "min", "max", "mean", "std")

#: The paper's Table 5 means (SkelUnet, Zhang-Suen, A*), paper definitions.
PAPER_TABLE5: dict[str, dict[str, float]] = {
    "skelunet": dict(zip(PAPER_KEYS, (8.32, 18.17, 0.25, 22.70, 0.68), strict=True)),
    "zhang-suen": dict(zip(PAPER_KEYS, (8.78, 18.60, 0.36, 23.63, 0.67), strict=True)),
    "astar": dict(zip(PAPER_KEYS, (6.06, 17.54, 1.17, 22.01, 0.78), strict=True)),
}

#: The best of the paper's three columns per metric, and whether larger is better: the dominance aim.
PAPER_BEST: dict[str, tuple[float, bool]] = {
    k: ((min if k == "dispersion" else max)(t[k] for t in PAPER_TABLE5.values()), k != "dispersion")
    for k in PAPER_KEYS
}
#: The BARN metrics compared with PAPER_BEST (tortuosity turned into chord / arc per query).
_BARN_DOMINANCE_KEYS = (*BARN_KEYS[:4], "tortuosity_chord_over_arc")

#: Flight columns summarised (``flight`` group), in order.
FLIGHT_METRICS = (
    "flown_ok", "flight_time_s", "airborne_time_s", "collisions", "collision_events", "near_collisions",
    "endpoint_collisions", "planned_collisions", "min_clearance_m", "tracking_rms_m", "tracking_max_m",
    "goal_error_m", "speedup",
)  # fmt: skip
_PLANNING = ("success", "reachable", "cspace_ends", "cspace_reachable", "length_m", "path_clearance_m",
             "build_ms", "query_ms")  # fmt: skip
_OVER_SOLVED = ("length_m", "path_clearance_m")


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
                vals = [_num(r.get(metric)) for r in (ok if metric in _OVER_SOLVED else mine)]
            out.append({"method": m, "group": "planning", "metric": metric, **_stats(vals)})
        for group, keys in (("paper", PAPER_KEYS), ("barn", BARN_KEYS)):
            for k in keys:
                vals = [_num(r.get(f"{group}_{k}")) for r in ok]
                out.append({"method": m, "group": group, "metric": k, **_stats(vals)})
        arc = (_num(r.get("barn_tortuosity_arc_over_chord")) for r in ok)
        inv = [1.0 / v if v > 0 else math.nan for v in arc]
        out.append({"method": m, "group": "barn", "metric": "tortuosity_chord_over_arc", **_stats(inv)})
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


def dominance(summary: list[dict[str, Any]], method: str) -> dict[str, bool]:
    """Whether ``method``'s means reach :data:`PAPER_BEST` on each metric, under the paper's definitions
    (``paper/<metric>``) and BARN's (``barn/<metric>``, tortuosity as chord / arc); a missing mean fails."""
    get = {(r["method"], r["group"], r["metric"]): r.get("mean", "") for r in summary}
    out: dict[str, bool] = {}
    for group, keys in (("paper", PAPER_KEYS), ("barn", _BARN_DOMINANCE_KEYS)):
        for k, pk in zip(keys, PAPER_KEYS, strict=True):
            v = _num(get.get((method, group, k), ""))
            best, larger = PAPER_BEST[pk]
            out[f"{group}/{pk}"] = math.isfinite(v) and (v >= best if larger else v <= best)
    return out


def _count(get: dict[tuple[str, str, str], dict[str, Any]], m: str, metric: str) -> str:
    r = get.get((m, "planning", metric), {})
    if r.get("n", 0) == 0 or r.get("mean", "") == "":
        return "–"
    return f"{round(float(r['mean']) * int(r['n']))}/{r['n']}"


def markdown(
    summary: list[dict[str, Any]],
    methods: Sequence[str],
    *,
    coverage_rows: list[dict[str, Any]] | None = None,
    timing: dict[str, Any] | None = None,
) -> str:
    """``summary.md``: Table 5 (means, paper definitions) beside the paper's, the BARN means, the refusals
    and the dominance check, then every statistic."""
    get = {(r["method"], r["group"], r["metric"]): r for r in summary}
    lines = ["# Benchmark summary", ""]
    if timing:
        lines += [f"{timing['maps']} maps, {timing['queries']} queries, {timing['workers']} workers; "
                  "planning "
                  f"{timing['planning_wall_s']:.1f} s wall"
                  + (f", flying {timing['flying_wall_s']:.1f} s wall" if timing.get("flying_wall_s") else ""),
                  ""]  # fmt: skip
        if "robot_radius_m" in timing:
            smooth = timing.get("smooth_clearance_px")
            sampled = timing.get("sample_radius_m", 0.0)
            where = f"in the C-space of a {sampled:g} m disc" if sampled else "on the map as drawn"
            lines += [f"Robot radius {timing['robot_radius_m']:g} m (every method on the same configuration "
                      f"space), clearance weight {timing['clearance_weight']:g}, smoothing "
                      + ("off" if smooth is None else f"on (keeping {smooth:g} cells)")
                      + f"; queries drawn {where}", ""]  # fmt: skip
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
    sr = [_count(get, m, "success") + (" | –" if m in PAPER_TABLE5 else "") for m in methods]
    lines.append("| success | " + " | ".join(sr) + " |")
    lines += ["", "## Table 5: means, BARN definitions (densified paths)", "",
              "| metric | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]  # fmt: skip
    for k in (*_BARN_DOMINANCE_KEYS[:4], "tortuosity_arc_over_chord", "tortuosity_chord_over_arc"):
        cells = [_fmt(get.get((m, "barn", k), {}).get("mean", ""), 2) for m in methods]
        lines.append(f"| {k} | " + " | ".join(cells) + " |")
    lines += ["", "## Queries, refusals and clearance", "",
              "| | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]  # fmt: skip
    for label, metric in (("solved", "success"), ("reachable (map as drawn)", "reachable"),
                          ("both ends admit the disc", "cspace_ends"),
                          ("joined in the configuration space", "cspace_reachable")):  # fmt: skip
        lines.append(f"| {label} | " + " | ".join(_count(get, m, metric) for m in methods) + " |")
    for label, metric in (("mean length m", "length_m"), ("mean least clearance m", "path_clearance_m")):
        means = [_fmt(get.get((m, "planning", metric), {}).get("mean", ""), 3) for m in methods]
        lines.append(f"| {label} | " + " | ".join(means) + " |")
    best = ", ".join(f"{k} {'≥' if larger else '≤'} {v:.2f}" for k, (v, larger) in PAPER_BEST.items())
    lines += ["", "## Dominance over the paper's three columns", "", f"Aim: {best}, under both definitions.",
              "", "| method | paper: metrics reached | BARN: metrics reached | all ten |",
              "|---|---|---|---|"]  # fmt: skip
    for m in methods:
        d = dominance(summary, m)
        pp = sum(v for k, v in d.items() if k.startswith("paper/"))
        bb = sum(v for k, v in d.items() if k.startswith("barn/"))
        miss = [k for k, v in d.items() if not v]
        verdict = "yes" if not miss else "no (" + ", ".join(miss) + ")"
        lines.append(f"| {m} | {pp}/5 | {bb}/5 | {verdict} |")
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


def pareto(rows: list[dict[str, Any]], methods: Sequence[str], out_png: Path, *,
           robot_radius_m: float = 0.0) -> None:  # fmt: skip
    """One PNG, two panels: left, each solved query's least clearance (m, x) against its length (m, y), a
    colour per method, the means as diamonds; right, the means alone (zoomed, labelled). The robot's radius
    is a dashed line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, axm) = plt.subplots(1, 2, figsize=(13, 5.5))
    cmap = plt.get_cmap("tab10")
    means: list[tuple[str, float, float, Any]] = []
    for i, m in enumerate(methods):
        ok = [r for r in rows if r["method"] == m and int(r["success"]) == 1]
        x = np.array([_num(r.get("path_clearance_m")) for r in ok])
        y = np.array([_num(r.get("length_m")) for r in ok])
        keep = np.isfinite(x) & np.isfinite(y)
        if not keep.any():
            continue
        c = cmap(i % 10)
        ax.scatter(x[keep], y[keep], s=6, alpha=0.18, color=c)
        mx, my = float(x[keep].mean()), float(y[keep].mean())
        means.append((m, mx, my, c))
        label = f"{m}: {mx:.3f} m, {my:.2f} m ({int(keep.sum())})"
        ax.scatter([mx], [my], s=110, marker="D", color=c, edgecolor="k", zorder=3, label=label)
        axm.scatter([mx], [my], s=110, marker="D", color=c, edgecolor="k", zorder=3)
    for m, mx, my, c in means:
        axm.annotate(m, (mx, my), textcoords="offset points", xytext=(6, 4), fontsize=7, color=c)
    if robot_radius_m > 0:
        ax.axvline(robot_radius_m, ls="--", color="0.4", lw=1, label=f"robot radius {robot_radius_m:g} m")
    for a_ in (ax, axm):
        a_.set_xlabel("least clearance of the planned path, m (to an obstacle cell's square)")
        a_.set_ylabel("path length, m")
        a_.grid(alpha=0.3)
    ax.set_title("solved queries; means as diamonds", fontsize=10)
    axm.set_title("means over the solved queries (zoomed)", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(out_png, dpi=90)
    plt.close(fig)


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
