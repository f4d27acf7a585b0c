"""Figures of a simulated run in the style of the paper's Fig. 2 and Fig. 3.

* :func:`plot_trajectory` (Fig. 2): the obstacles, the waypoints z_1 … z_n, the
  nominal straight-line path of the output point p, the path of the robot centre s,
  and robot footprints (radius r, with the heading) spaced evenly along the path and
  numbered in time order, as the progress numbers of Fig. 2. An unfiltered
  (nominal-only) run can be drawn on top to show where it collides.
* :func:`plot_barrier` (Fig. 3): the measured composite barrier h(p(t), t) against
  time with the switching times τ_k (scans) marked, and the true clearance below.

matplotlib is imported inside the functions and drives an off-screen Agg canvas,
so ``import hnbf.plotting`` is cheap and no global backend is changed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.sim.world import Circle, Polygon, Segment
from hnbf.unicycle import NearIdentityDiffeomorphism

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from hnbf.sim.simulate import SimulationResult

__all__ = ["plot_barrier", "plot_trajectory", "save_plots"]

_OBSTACLE_FACE = "#8c8c8c"
_OBSTACLE_EDGE = "#404040"
_FILTERED = "#1f5fbf"
_NOMINAL = "#d62728"
_PATH = "#2ca02c"


def _new_figure(width: float, height: float, rows: int = 1) -> tuple[Figure, list[Axes]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=120, layout="constrained")
    FigureCanvasAgg(figure)
    if rows == 1:
        return figure, [figure.add_subplot(1, 1, 1)]
    axes = figure.subplots(rows, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    return figure, list(axes)


def _draw_obstacles(ax: Axes, obstacles: Sequence[Any]) -> None:
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    style = {"facecolor": _OBSTACLE_FACE, "edgecolor": _OBSTACLE_EDGE, "linewidth": 1.0}
    labelled = False
    for obstacle in obstacles:
        label = None if labelled else "obstacle"
        labelled = True
        if isinstance(obstacle, Circle):
            ax.add_patch(CirclePatch(obstacle.center, obstacle.radius, label=label, **style))
        elif isinstance(obstacle, Polygon):
            ax.add_patch(
                PolygonPatch(np.asarray(obstacle.vertices), closed=True, label=label, **style)
            )
        elif isinstance(obstacle, Segment):
            (x0, y0), (x1, y1) = obstacle.a, obstacle.b
            ax.plot([x0, x1], [y0, y1], color=_OBSTACLE_EDGE, linewidth=3.0, label=label)


def _footprint_indices(states: FloatArray, samples: int, radius: float) -> list[int]:
    """Indices of up to ``samples`` poses evenly spaced along the path, first and last included.

    Spacing by arc length (not time) keeps the footprints apart wherever the robot
    slowed down; they are at least 2r apart so none overlap.
    """
    if states.shape[0] == 0:
        return []
    steps = np.hypot(*np.diff(states[:, :2], axis=0).T)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    length = float(arc[-1])
    if length == 0.0:
        return [0]
    count = max(2, min(samples, int(length / (2.0 * radius)) + 1))
    targets = np.linspace(0.0, length, count)
    indices = np.searchsorted(arc, targets).clip(0, states.shape[0] - 1)
    return sorted({int(k) for k in indices})


def _draw_footprints(
    ax: Axes, states: FloatArray, indices: Sequence[int], radius: float, color: str
) -> None:
    """Footprints (radius r, heading tick) at ``indices``, numbered 1, 2, … in time order."""
    from matplotlib.patches import Circle as CirclePatch

    for number, k in enumerate(indices, start=1):
        x, y, theta = states[k]
        ax.add_patch(
            CirclePatch(
                (x, y),
                radius,
                facecolor=color,
                alpha=0.18,
                edgecolor=color,
                linewidth=1.0,
                zorder=3,
            )
        )
        ax.plot(
            [x, x + radius * math.cos(theta)],
            [y, y + radius * math.sin(theta)],
            color=color,
            linewidth=1.2,
            zorder=4,
        )
        ax.annotate(
            str(number),
            (x, y + radius),
            xytext=(0, 3),
            textcoords="offset points",
            ha="center",
            va="bottom",
            fontsize=8,
            fontweight="bold",
            color=color,
            zorder=5,
        )


def plot_trajectory(
    result: SimulationResult,
    path: str | Path | None = None,
    *,
    nominal: SimulationResult | None = None,
    samples: int = 12,
    title: str | None = None,
) -> Figure:
    """Draw the run in the style of Fig. 2.

    Args:
        result: the (filtered) run to draw.
        path: where to save the PNG, or None to only return the figure.
        nominal: an unfiltered run of the same scenario to overlay (its collision
            is marked with a cross), or None.
        samples: number of robot footprints to draw along ``result``.
        title: figure title; by default the scenario name and the outcome.

    Returns:
        the matplotlib Figure (on an Agg canvas).
    """
    scenario = result.scenario
    x0, x1, y0, y1 = _limits(result, nominal)
    # Size the canvas to the data's aspect ratio so the equal-aspect map fills it:
    # the longer side of the map gets 6 in, plus room for labels, title and legend.
    ratio = (y1 - y0) / (x1 - x0)
    map_width, map_height = (6.0, max(6.0 * ratio, 1.6)) if ratio <= 1.0 else (6.0 / ratio, 6.0)
    figure, (ax,) = _new_figure(max(map_width, 4.5) + 1.0, map_height + 2.0)
    _draw_obstacles(ax, scenario.obstacles)

    start = np.asarray(scenario.robot.start)
    waypoints = _waypoints(result)
    if result.waypoints_total:
        p0 = NearIdentityDiffeomorphism(scenario.robot.nid_offset).point(start)
        line = np.vstack([p0, waypoints])
        ax.plot(
            line[:, 0],
            line[:, 1],
            linestyle="--",
            color=_PATH,
            linewidth=1.3,
            label="nominal straight-line path of p",
            zorder=2,
        )

    if nominal is not None and nominal.steps:
        ax.plot(
            nominal.states[:, 0],
            nominal.states[:, 1],
            color=_NOMINAL,
            linewidth=1.4,
            label="nominal only (no filter)",
            zorder=3,
        )
        if nominal.collided:
            x, y = nominal.states[-1, :2]
            ax.add_patch(_circle_outline((x, y), scenario.robot.radius, _NOMINAL))
            ax.plot(x, y, marker="x", color=_NOMINAL, markersize=10, mew=2.5, zorder=6)
            ax.plot(
                [], [], marker="x", color=_NOMINAL, linestyle="none", mew=2.5, label="collision"
            )

    if result.steps:
        ax.plot(
            result.states[:, 0],
            result.states[:, 1],
            color=_FILTERED,
            linewidth=1.6,
            label="robot centre s (filtered)" if not result.nominal_only else "robot centre s",
            zorder=4,
        )
        color = _NOMINAL if result.nominal_only else _FILTERED
        indices = _footprint_indices(result.states, samples, scenario.robot.radius)
        _draw_footprints(ax, result.states, indices, scenario.robot.radius, color)
        ax.plot(
            [],
            [],
            marker="o",
            color=color,
            alpha=0.4,
            linestyle="none",
            markersize=9,
            label=f"footprint r = {scenario.robot.radius:g} m, numbered along the path",
        )
        if result.collided:
            x, y = result.states[-1, :2]
            ax.plot(x, y, marker="x", color=_NOMINAL, markersize=10, mew=2.5, zorder=6)

    ax.plot(
        start[0],
        start[1],
        marker="s",
        color="black",
        markersize=7,
        linestyle="none",
        label="start",
        zorder=6,
    )
    if waypoints.size:
        ax.plot(
            waypoints[:, 0],
            waypoints[:, 1],
            marker="*",
            color="#ff9f1c",
            markeredgecolor="black",
            markersize=15,
            linestyle="none",
            label="waypoints",
            zorder=6,
        )
        for k, (x, y) in enumerate(waypoints, start=1):
            ax.annotate(
                f"$z_{k}$",
                (x, y),
                xytext=(7, -12),
                textcoords="offset points",
                fontsize=11,
                zorder=7,
            )

    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    if title is None:
        outcome = "collision" if result.collided else "no collision"
        mode = "nominal only" if result.nominal_only else "filtered"
        title = (
            f"{scenario.name}: {mode}, {outcome}, "
            f"{result.waypoints_reached}/{result.waypoints_total} waypoints"
        )
    ax.set_title(title, fontsize=10)
    figure.legend(loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    if path is not None:
        figure.savefig(path)
    return figure


def _circle_outline(center: tuple[float, float], radius: float, color: str) -> Any:
    from matplotlib.patches import Circle as CirclePatch

    return CirclePatch(center, radius, facecolor="none", edgecolor=color, linewidth=1.5, zorder=6)


def _waypoints(result: SimulationResult) -> FloatArray:
    """The (n, 2) waypoints the run followed; none for a custom nominal controller."""
    if not result.waypoints_total:
        return np.zeros((0, 2))
    return np.asarray(result.scenario.controller.waypoints, dtype=np.float64).reshape(-1, 2)


def _limits(
    result: SimulationResult, nominal: SimulationResult | None
) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) [m] that show the obstacles, waypoints and both runs."""
    scenario = result.scenario
    pieces = [_waypoints(result)]
    pieces.append(np.asarray(scenario.robot.start[:2]).reshape(1, 2))
    for run in (result, nominal):
        if run is not None and run.steps:
            pieces.append(run.states[:, :2])
    points = np.vstack(pieces)
    low, high = points.min(axis=0), points.max(axis=0)
    if scenario.obstacles:
        x0, y0, x1, y1 = scenario.world().bounds()
        low = np.minimum(low, [x0, y0])
        high = np.maximum(high, [x1, y1])
    margin = 0.25 + scenario.robot.radius
    return (
        float(low[0] - margin),
        float(high[0] + margin),
        float(low[1] - margin),
        float(high[1] + margin),
    )


def plot_barrier(
    result: SimulationResult,
    path: str | Path | None = None,
    *,
    nominal: SimulationResult | None = None,
    title: str | None = None,
) -> Figure:
    """Draw h(p(t), t) against t in the style of Fig. 3, with the true clearance below.

    The switching times τ_k (one per scan) are the ticks along the time axis, and
    the value h^k(p(τ_k)) right after each switch is a dot (a red cross where the
    switch was not admissible, h^k < 0).

    Args:
        result: the run to draw.
        path: where to save the PNG, or None to only return the figure.
        nominal: an unfiltered run to overlay, or None.
        title: figure title; by default one stating min_t h.

    Returns:
        the matplotlib Figure (on an Agg canvas).
    """
    figure, (top, bottom) = _new_figure(7.0, 5.8, rows=2)
    color = _NOMINAL if result.nominal_only else _FILTERED
    label = "nominal only" if result.nominal_only else "filtered"
    top.axhline(0.0, color="black", linewidth=0.9, label="h = 0")
    if nominal is not None and nominal.steps:
        top.plot(
            nominal.times,
            nominal.h,
            color=_NOMINAL,
            linewidth=1.2,
            alpha=0.9,
            label="h(p(t), t), nominal only",
        )
    top.plot(result.times, result.h, color=color, linewidth=1.4, label=f"h(p(t), t), {label}")
    if result.switch_times.size:
        good = result.jump_admissible
        top.plot(
            result.switch_times[good],
            result.jump_values[good],
            linestyle="none",
            marker="o",
            markersize=2.0,
            color="#555555",
            alpha=0.8,
            label="$h^k(p(\\tau_k))$ at a scan (switch)",
        )
        if np.any(~good):
            top.plot(
                result.switch_times[~good],
                result.jump_values[~good],
                linestyle="none",
                marker="x",
                markersize=6,
                color=_NOMINAL,
                mew=1.8,
                label="inadmissible switch ($h^k < 0$)",
            )
        if result.switch_times.size <= 80:  # denser ticks would merge into a bar
            top.plot(
                result.switch_times,
                np.zeros_like(result.switch_times),
                linestyle="none",
                marker="|",
                markersize=6,
                color="#888888",
                transform=top.get_xaxis_transform(),
            )
    if nominal is not None and np.any(~nominal.jump_admissible):
        bad = ~nominal.jump_admissible
        top.plot(
            nominal.switch_times[bad],
            nominal.jump_values[bad],
            linestyle="none",
            marker="x",
            markersize=6,
            color=_NOMINAL,
            mew=1.8,
            label="inadmissible switch, nominal only ($h^k < 0$)",
        )
    finite = result.h[np.isfinite(result.h)]
    if finite.size:
        min_h = float(finite.min())
        k = int(np.nanargmin(result.h))
        top.plot(
            result.times[k],
            min_h,
            marker="v",
            color="black",
            markersize=6,
            linestyle="none",
            label=f"min h = {min_h:.3g} m² at t = {result.times[k]:.1f} s",
        )
        values = [finite]
        if nominal is not None and nominal.steps:
            values.append(nominal.h[np.isfinite(nominal.h)])
        lowest = min(float(v.min()) for v in values if v.size)
        highest = max(float(v.max()) for v in values if v.size)
        span = max(highest - min(lowest, 0.0), 0.05)
        top.set_ylim(min(lowest, 0.0) - 0.06 * span, highest + 0.06 * span)
    top.set_ylabel("h(p(t), t) [m²]")
    top.grid(True, linewidth=0.4, alpha=0.5)
    figure.legend(
        handles=top.get_legend_handles_labels()[0],
        loc="outside lower center",
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    if title is None:
        title = (
            f"{result.scenario.name}: measured barrier, "
            f"min over t of h(p(t), t) = {result.min_h:.3g} m² "
            f"({result.switch_times.size} switches)"
        )
    top.set_title(title, fontsize=10)

    bottom.axhline(0.0, color="black", linewidth=0.9)
    if nominal is not None and nominal.steps:
        bottom.plot(
            nominal.times, nominal.clearance, color=_NOMINAL, linewidth=1.2, label="nominal only"
        )
    bottom.plot(result.times, result.clearance, color=color, linewidth=1.4, label=label)
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel("true clearance [m]")
    bottom.grid(True, linewidth=0.4, alpha=0.5)
    if path is not None:
        figure.savefig(path)
    return figure


def save_plots(
    result: SimulationResult, out_dir: str | Path, *, nominal: SimulationResult | None = None
) -> list[Path]:
    """Write ``trajectory.png`` and ``barrier.png`` into ``out_dir``; return their paths."""
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    trajectory = directory / "trajectory.png"
    barrier = directory / "barrier.png"
    plot_trajectory(result, trajectory, nominal=nominal)
    plot_barrier(result, barrier, nominal=nominal)
    return [trajectory, barrier]
