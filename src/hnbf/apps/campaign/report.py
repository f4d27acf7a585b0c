"""What a campaign's ``results.csv`` adds up to: summary.json, report.md, figures.

:func:`summarize` groups the rows by parameter cell and gives, per cell, the collision,
stall and deadlock rates with 95 % Wilson score intervals (:func:`wilson_interval`), min h
(the smallest over the cell's runs, and the median), and the filter's intervention: the mean
over the runs of mean_t ‖u − u_nom‖ and the share of steps where it exceeds 1e-6. The same
numbers per (mode, controller) make the headline, and per value of each swept parameter the
"by parameter" tables (with the worst min h, the worst clearance, collisions, runs with
inadmissible jumps, runs relaxed and runs recovering (some step with h < 0, status
``"recovering"``): for the control period ``dt`` of the continuous-time filter, that is the
sampled-data gap table of docs/reliability.md). Deadlocks are listed by scenario and seed,
each with a scenario file to replay it with ``hnbf simulate``.

:func:`write_report` writes ``summary.json``, ``report.md``, the deadlock scenarios under
``deadlocks/`` and, with matplotlib, one line figure per metric against each swept parameter
(``figures/<metric>.png``, one line per controller and mode) and a heat map of each metric
over the first two swept numeric parameters (``figures/heatmap.png``, one panel per
metric). matplotlib is imported only when figures are made.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from operator import itemgetter
from pathlib import Path
from typing import Any

import numpy as np

from hnbf.apps.campaign.spec import CampaignSpec

__all__ = ["METRICS", "summarize", "wilson_interval", "write_report"]

Z_95 = 1.959963984540054
"""The 97.5 % quantile of the standard normal: 95 % two-sided intervals."""

METRICS = ("collision_rate", "stall_rate", "min_h", "mean_intervention", "mean_intervention_p")
"""The metrics of the figures."""


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """The Wilson score interval of a binomial rate (95 % by default).

    Args:
        successes: the count k, 0 ≤ k ≤ n.
        trials: n; with n = 0 the interval is (0, 1).
        z: the normal quantile.

    Returns:
        (low, high), within [0, 1]; it stays informative at k = 0 (for example
        (0, 0.0370) for 0 of 100), where the normal approximation collapses to a point.
    """
    if trials <= 0:
        return (0.0, 1.0)
    p = successes / trials
    z2 = z * z
    centre = (p + z2 / (2 * trials)) / (1 + z2 / trials)
    half = z * math.sqrt(p * (1 - p) / trials + z2 / (4 * trials * trials)) / (1 + z2 / trials)
    low = 0.0 if successes <= 0 else max(0.0, centre - half)
    high = 1.0 if successes >= trials else min(1.0, centre + half)
    return (low, high)


def _rate(
    rows: Sequence[Mapping[str, Any]], test: Callable[[Mapping[str, Any]], bool]
) -> dict[str, Any]:
    count = sum(1 for row in rows if test(row))
    low, high = wilson_interval(count, len(rows))
    return {
        "count": count,
        "rate": count / len(rows) if rows else None,
        "ci95": [low, high],
    }


def _group(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The numbers of one group of rows (errors counted, then left out)."""
    valid = [row for row in rows if not row["error"]]
    min_h = [
        row["min_h"] for row in valid if row["min_h"] is not None and math.isfinite(row["min_h"])
    ]
    clearance = [row["min_clearance"] for row in valid if row["min_clearance"] is not None]
    intervention = [
        row["mean_intervention"] for row in valid if row["mean_intervention"] is not None
    ]
    intervention_p = [
        row["mean_intervention_p"] for row in valid if row["mean_intervention_p"] is not None
    ]
    share = [row["intervention_rate"] for row in valid if row["intervention_rate"] is not None]
    return {
        "runs": len(rows),
        "errors": len(rows) - len(valid),
        "collisions": _rate(valid, lambda row: bool(row["collided"])),
        "stalls": _rate(valid, lambda row: bool(row["stalled"])),
        "deadlocks": _rate(valid, lambda row: bool(row["deadlock"])),
        "reached": _rate(valid, lambda row: row["outcome"] == "reached"),
        "min_h": min(min_h) if min_h else None,
        "median_min_h": float(np.median(min_h)) if min_h else None,
        "min_clearance": min(clearance) if clearance else None,
        "mean_intervention": float(np.mean(intervention)) if intervention else None,
        "mean_intervention_p": float(np.mean(intervention_p)) if intervention_p else None,
        "intervention_share": float(np.mean(share)) if share else None,
        "relaxed_runs": sum(1 for row in valid if row["relaxed_steps"]),
        "recovering_runs": sum(1 for row in valid if row["recovering_steps"]),
        "jump_violation_runs": sum(1 for row in valid if row["jump_violations"]),
    }


def _by(
    rows: Sequence[Mapping[str, Any]], key: Callable[[Mapping[str, Any]], Any]
) -> dict[Any, list[Mapping[str, Any]]]:
    groups: dict[Any, list[Mapping[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[key(row)].append(row)
    return dict(groups)


def _nominal(row: Mapping[str, Any]) -> str:
    """``mode nominal``: the controller type, or the generator's kind when not a waypoint one."""
    kind = row["nominal_kind"]
    nominal = row["controller"] if kind in (None, "waypoint") else kind
    return f"{row['mode']} {nominal or '?'}"


def summarize(spec: CampaignSpec, rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The JSON-ready summary of a campaign's rows (see the module docstring).

    Args:
        spec: the campaign (for the cells' order and the swept parameters).
        rows: the rows of ``results.csv`` (:func:`hnbf.apps.campaign.engine.read_results`).
    """
    ordered = sorted(rows, key=lambda row: row["run"])
    cells = {cell: None for cell in (row["cell"] for row in ordered)}
    by_cell = _by(ordered, lambda row: row["cell"])
    headline = {label: _group(group) for label, group in sorted(_by(ordered, _nominal).items())}
    by_parameter = {}
    for name in spec.swept:
        # a run that failed before its parameters were applied has None there: left out
        groups = _by([row for row in ordered if row[name] is not None], itemgetter(name))
        by_parameter[name] = {
            f"{value:g}" if isinstance(value, float) else str(value): _group(groups[value])
            for value in sorted(groups)
        }
    deadlocks = [
        {
            "run": row["run"],
            "run_id": row["run_id"],
            "scenario": row["scenario"],
            "seed": row["seed"],
            "cell": row["cell"],
            "controller": row["controller"],
            "stall_time": row["stall_time"],
            "replay": f"hnbf simulate deadlocks/{row['run_id']}.toml",
        }
        for row in ordered
        if row["deadlock"]
    ]
    errors = [
        {"run": row["run"], "scenario": row["scenario"], "cell": row["cell"], "error": row["error"]}
        for row in ordered
        if row["error"]
    ]
    cell_summaries = {cell: _group(by_cell[cell]) for cell in cells}
    worst = _worst(cell_summaries)
    return {
        "campaign": spec.name,
        "spec": spec.source,
        "runs": len(ordered),
        "errors": len(errors),
        "swept": list(spec.swept),
        "headline": headline,
        "worst_cell": worst,
        "cells": cell_summaries,
        "by_parameter": by_parameter,
        "deadlocks": deadlocks,
        "failed_runs": errors,
        "definitions": {
            "collision_rate": "runs whose true clearance went below 0",
            "stall_rate": "runs that stalled at some time (hnbf.apps.campaign; waypoint goals "
            "only)",
            "deadlock_rate": "runs stalled at the time limit with the next goal reachable",
            "min_h": "min over the cell's runs of min_t h(p(t), t) [m²]",
            "mean_intervention": "mean over runs of mean_t ‖u − u_nom‖, u = (v [m/s], ω [rad/s])",
            "mean_intervention_p": "mean over runs of mean_t ‖ṗ − ṗ_nom‖ [m/s] of the NID point",
            "intervention_share": "mean over runs of the share of steps with ‖u − u_nom‖ > 1e-6",
            "ci95": "95 % Wilson score interval",
        },
    }


def _worst(cells: Mapping[str, Mapping[str, Any]]) -> dict[str, Any] | None:
    """The cell with the most collisions, then the lowest min h, then the most stalls."""
    if not cells:
        return None

    def badness(item: tuple[str, Mapping[str, Any]]) -> tuple[float, float, float]:
        _, part = item
        min_h = part["min_h"] if part["min_h"] is not None else math.inf
        return (-(part["collisions"]["rate"] or 0.0), min_h, -(part["stalls"]["rate"] or 0.0))

    cell, part = min(cells.items(), key=badness)
    return {"cell": cell, **part}


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}g}"
    return str(value)


def _rate_text(part: Mapping[str, Any]) -> str:
    low, high = part["ci95"]
    rate = part["rate"]
    if rate is None:
        return "–"
    return f"{100 * rate:.1f} % [{100 * low:.1f}, {100 * high:.1f}]"


_TABLE_HEAD = (
    "| {label} | runs | collisions | stall rate [95 % CI] | deadlock rate [95 % CI] | "
    "min h [m²] | mean ‖u − u_nom‖ | mean ‖ṗ − ṗ_nom‖ [m/s] | intervening steps |\n"
    "|---|---:|---:|---:|---:|---:|---:|---:|---:|\n"
)


def _table_row(label: str, part: Mapping[str, Any]) -> str:
    share = part["intervention_share"]
    return (
        f"| {label} | {part['runs']} | {part['collisions']['count']} | "
        f"{_rate_text(part['stalls'])} | {_rate_text(part['deadlocks'])} | "
        f"{_fmt(part['min_h'])} | {_fmt(part['mean_intervention'])} | "
        f"{_fmt(part['mean_intervention_p'])} | "
        f"{_fmt(None if share is None else 100 * share, 3)} % |\n"
    )


def format_report(summary: Mapping[str, Any], wall_time: float | None = None) -> str:
    """report.md: the headline, the worst cell, per-parameter tables, cells, deadlocks."""
    lines = [f"# Campaign {summary['campaign']}\n\n"]
    lines.append(
        f"{summary['runs']} runs from `{summary['spec']}`, {summary['errors']} failed"
        + (f", {wall_time:.1f} s wall time" if wall_time is not None else "")
        + f"; swept: {', '.join(summary['swept']) or 'nothing'}.\n\n"
    )
    lines.append("## Headline\n\n" + _TABLE_HEAD.format(label="mode, nominal"))
    lines += [_table_row(name, part) for name, part in summary["headline"].items()]
    worst = summary["worst_cell"]
    if worst is not None:
        lines.append(
            f"\n**Worst cell** (most collisions, then lowest min h): `{worst['cell']}`: "
            f"{worst['collisions']['count']} collisions in {worst['runs']} runs, min h "
            f"{_fmt(worst['min_h'])} m², stall rate {_rate_text(worst['stalls'])}.\n"
        )
    for name, groups in summary["by_parameter"].items():
        lines.append(f"\n## By {name}\n\n")
        lines.append(
            f"| {name} | runs | worst min h [m²] | worst clearance [m] | collisions | "
            "runs with inadmissible jumps | runs relaxed | runs recovering (h < 0) | "
            "stall rate [95 % CI] | mean ‖u − u_nom‖ |\n"
            "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
        )
        for value, part in groups.items():
            lines.append(
                f"| {value} | {part['runs']} | {_fmt(part['min_h'])} | "
                f"{_fmt(part['min_clearance'])} | {part['collisions']['count']} | "
                f"{part['jump_violation_runs']} | {part['relaxed_runs']} | "
                f"{part['recovering_runs']} | "
                f"{_rate_text(part['stalls'])} | {_fmt(part['mean_intervention'])} |\n"
            )
    lines.append("\n## Cells\n\n" + _TABLE_HEAD.format(label="cell"))
    lines += [_table_row(f"`{cell}`", part) for cell, part in summary["cells"].items()]
    lines.append(f"\n## Deadlocks ({len(summary['deadlocks'])})\n\n")
    if summary["deadlocks"]:
        lines.append("| run | scenario | LIDAR seed | cell | replay |\n|---:|---|---:|---|---|\n")
        lines += [
            f"| {d['run']} | {d['scenario']} | {d['seed']} | `{d['cell']}` | `{d['replay']}` |\n"
            for d in summary["deadlocks"]
        ]
    else:
        lines.append("None.\n")
    if summary["failed_runs"]:
        lines.append(f"\n## Failed runs ({len(summary['failed_runs'])})\n\n")
        lines += [
            f"- run {e['run']} ({e['scenario']}, `{e['cell']}`): {e['error']}\n"
            for e in summary["failed_runs"][:50]
        ]
    return "".join(lines)


# ---------------------------------------------------------------------- files
def _write_deadlocks(spec: CampaignSpec, summary: Mapping[str, Any], out: Path) -> list[Path]:
    from hnbf.apps.campaign.engine import build_run_scenario
    from hnbf.apps.sim.multi_scenario import to_toml

    wanted = {d["run_id"] for d in summary["deadlocks"]}
    if not wanted:
        return []
    folder = out / "deadlocks"
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for run in spec.runs():
        if run.run_id in wanted:
            scenario, _ = build_run_scenario(run)
            path = folder / f"{run.run_id}.toml"
            comment = (
                f"{spec.name}: run {run.index}, {run.scenario_label}, LIDAR seed {run.seed}, "
                f"{run.cell_key}\nreplay: hnbf simulate {path.name}"
            )
            path.write_text(to_toml(scenario.to_dict(), comment=comment), encoding="utf-8")
            written.append(path)
    return written


def _figures(spec: CampaignSpec, rows: Sequence[Mapping[str, Any]], out: Path) -> list[Path]:
    numeric = [name for name in spec.swept if name not in ("controller", "mode")]
    if not numeric:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    valid = [row for row in rows if not row["error"]]
    series = _by(valid, _nominal)
    labels = {
        "collision_rate": "collision rate",
        "stall_rate": "stall rate",
        "min_h": "min h [m²]",
        "mean_intervention": "mean ‖u − u_nom‖",
        "mean_intervention_p": "mean ‖ṗ − ṗ_nom‖ [m/s]",
    }

    def metric(group: Sequence[Mapping[str, Any]], name: str) -> float:
        if name == "collision_rate":
            return float(np.mean([bool(r["collided"]) for r in group]))
        if name == "stall_rate":
            return float(np.mean([bool(r["stalled"]) for r in group]))
        values = [r[name] for r in group if r[name] is not None and math.isfinite(r[name])]
        if not values:
            return math.nan
        return float(np.min(values)) if name == "min_h" else float(np.mean(values))

    written = []
    for name in METRICS:
        fig, axes = plt.subplots(1, len(numeric), figsize=(4.2 * len(numeric), 3.4), squeeze=False)
        for ax, axis in zip(axes[0], numeric, strict=True):
            for label, group in sorted(series.items()):
                groups = _by(group, itemgetter(axis))
                xs = sorted(groups)
                ax.plot(xs, [metric(groups[x], name) for x in xs], marker="o", label=label)
            ax.set_xlabel(axis)
            values = sorted({row[axis] for row in valid if row[axis] is not None})
            if axis in ("gamma", "eps") and values and values[0] > 0:
                ax.set_xscale("log")
                ax.minorticks_off()
            ax.set_xticks(values, [f"{x:.3g}" for x in values])
            ax.set_ylabel(labels[name])
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=8)
        how = "min over the runs" if name == "min_h" else "mean over the runs"
        fig.suptitle(f"{spec.name}: {labels[name]}, {how}", fontsize=10)
        fig.tight_layout()
        path = folder / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    if len(numeric) >= 2:
        a, b = numeric[0], numeric[1]
        xs = sorted({row[a] for row in valid})
        ys = sorted({row[b] for row in valid})
        cells = _by(valid, lambda row: (row[a], row[b]))
        fig, axes = plt.subplots(1, len(METRICS), figsize=(4.4 * len(METRICS), 3.8), squeeze=False)
        for ax, name in zip(axes[0], METRICS, strict=True):
            grid = np.array(
                [
                    [
                        metric(cells.get((x, y), []), name) if (x, y) in cells else math.nan
                        for x in xs
                    ]
                    for y in ys
                ]
            )
            image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [f"{x:.3g}" for x in xs], rotation=45)
            ax.set_yticks(range(len(ys)), [f"{y:.3g}" for y in ys])
            ax.set_xlabel(a)
            ax.set_ylabel(b)
            ax.set_title(labels[name])
            fig.colorbar(image, ax=ax)
        fig.suptitle(f"{spec.name}: {a} × {b}, all other parameters pooled")
        fig.tight_layout()
        path = folder / "heatmap.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


def write_report(
    spec: CampaignSpec,
    rows: Sequence[Mapping[str, Any]],
    out_dir: str | Path,
    *,
    wall_time: float | None = None,
    figures: bool = True,
) -> list[Path]:
    """Write summary.json, report.md, deadlocks/*.toml and (with matplotlib) the figures.

    Args:
        spec: the campaign.
        rows: the rows of its ``results.csv``.
        out_dir: the output folder.
        wall_time: the campaign's wall time [s], for the report.
        figures: draw the figures (needs matplotlib, the ``plot`` extra).

    Returns:
        The paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(spec, rows)
    if wall_time is not None:
        summary["wall_time_s"] = wall_time
    summary_path = out / "summary.json"
    summary_path.write_text(json.dumps(_json_ready(summary), indent=2) + "\n", encoding="utf-8")
    report = out / "report.md"
    report.write_text(format_report(summary, wall_time), encoding="utf-8")
    written = [summary_path, report, *_write_deadlocks(spec, summary, out)]
    if figures:
        written += _figures(spec, rows, out)
    return written


def _json_ready(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(key): _json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(item) for item in value]
    return value
