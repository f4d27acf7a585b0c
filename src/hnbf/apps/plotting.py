"""Figures of a simulated run in the style of the paper's Fig. 2 and Fig. 3.

* :func:`plot_trajectory` (Fig. 2): the obstacles, the waypoints z_1 … z_n, the
  nominal straight-line path of the output point p, the path of the robot centre s,
  and robot footprints (radius r, with the heading) spaced evenly along the path and
  numbered in time order, as the progress numbers of Fig. 2. An unfiltered
  (nominal-only) run can be drawn on top to show where it collides.
* :func:`plot_barrier` (Fig. 3): the measured composite barrier h(p(t), t) against
  time with the switching times τ_k (scans) marked, and the true clearance below.

Every function takes a :class:`Trace`: the run as plain arrays (times, poses, barrier
values, inputs, ...), so a user's own simulation loop gets the same figures as
:func:`hnbf.apps.sim.simulate.simulate`. A :class:`~hnbf.apps.sim.simulate.SimulationResult` is
accepted too and converted with :meth:`Trace.from_result`.

matplotlib is imported inside the functions and drives an off-screen Agg canvas,
so ``import hnbf.apps.plotting`` is cheap and no global backend is changed.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.apps.sim.simulate import SimulationResult
from hnbf.apps.sim.world import Circle, Obstacle, Polygon, Segment, World
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from hnbf.apps.sim.multi import MultiSimulationResult
    from hnbf.apps.sim.simulate import SimulationResult

__all__ = [
    "ANIMATION_FORMATS",
    "FIGURE_FORMATS",
    "Trace",
    "animate",
    "as_trace",
    "plot_barrier",
    "plot_robot_barriers",
    "plot_robots",
    "plot_trajectory",
    "save_plots",
    "scanned_trace",
]

_OBSTACLE_FACE = "#8c8c8c"
_OBSTACLE_EDGE = "#404040"
_FILTERED = "#1f5fbf"
_NOMINAL = "#d62728"
_PATH = "#2ca02c"
_KEY = "#777777"  # legend entries that stand for every robot's colour

FIGURE_FORMATS = ("png", "pdf", "svg")
"""The file formats :func:`save_plots` writes (matplotlib infers the format from the suffix)."""

ANIMATION_FORMATS = ("gif", "mp4")
"""The file formats :func:`animate` writes: GIF with pillow, MP4 with ffmpeg when installed."""

BoolArray = np.ndarray[Any, np.dtype[np.bool_]]


def _frozen(array: FloatArray) -> FloatArray:
    array.flags.writeable = False
    return array


def _series(
    value: ArrayLike | None, name: str, rows: int, columns: int | None = None
) -> FloatArray:
    """``value`` as a float array of ``rows`` rows (NaN and ±inf allowed), NaN when None."""
    shape = (rows,) if columns is None else (rows, columns)
    if value is None:
        return np.full(shape, np.nan)
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected real numbers") from error
    if array.shape != shape:
        expected = f"({rows},)" if columns is None else f"({rows}, {columns})"
        raise DimensionError(
            f"{name}: got shape {array.shape}, expected shape {expected} (one row per time)"
        )
    array.flags.writeable = False
    return array


class Trace:
    """One robot's run as plain arrays: what the figures draw.

    Build it from any simulation loop (arrays are copied, checked and made read-only),
    or from a :class:`~hnbf.apps.sim.simulate.SimulationResult` with :meth:`from_result`. Only
    ``t`` and ``poses`` are required; a missing series is NaN and is not drawn.

    Args:
        t: (N,) times t_j [s], non-decreasing.
        poses: (N, 3) poses (x [m], y [m], θ [rad]) at t_j.
        h: (N,) barrier values h(p(t_j), t_j) [m²] (NaN or ±inf allowed), or None.
        u: (N, 2) applied inputs (v [m/s], ω [rad/s]), or None.
        u_nominal: (N, 2) nominal inputs (v [m/s], ω [rad/s]), or None.
        clearance: (N,) true clearance [m] (< 0 is a collision), or None.
        radius: robot radius r [m], > 0.
        nid_offset: NID offset l [m] of the output point p = s + l R(θ) e1, > 0.
        waypoints: (n, 2) waypoints z_1 … z_n [m] (none for a custom controller).
        waypoints_reached: how many waypoints were reached.
        obstacles: the obstacles of the world.
        switch_times: (K,) switching times τ_k (scans) [s].
        jump_values: (K,) h^k(p(τ_k)) right after each switch [m²]; NaN when None.
        jump_admissible: (K,) whether each switch was admissible; all True when None.
        collided: whether the robot collided (a cross at the last pose).
        nominal_only: whether the run applied the nominal input unfiltered.
        name: label used in the default titles.
        start: the start pose (x [m], y [m], θ [rad]); ``poses[0]`` when None.
        scan_points: for the animation, one (M_k, 2) array of measured obstacle points
            [m] in the world frame per switch τ_k (None for a scan not recorded), or None.
        scan_origins: (K, 2) sensor positions [m] at each τ_k (the rays start there),
            or None (the robot's position at τ_k).
        safe_distance: d [m] of h_i = ‖p − m_i‖² − d², to highlight the almost-active
            points in the animation, or None.
        eps: ε of the almost-active set I_ε, or None.
        obstacle_paths: one (M, 2) track [m] per moving obstacle (its centre, or vertex
            mean, over the run), drawn dotted by :func:`plot_trajectory`; empty for none.

    Raises:
        DimensionError: if an array has the wrong shape ("got shape X, expected shape Y").
        InvalidParameterError: if a pose, time or waypoint is not finite, the times
            decrease, or the radius or offset is not positive.
    """

    t: FloatArray
    poses: FloatArray
    h: FloatArray
    u: FloatArray
    u_nominal: FloatArray
    clearance: FloatArray
    radius: float
    nid_offset: float
    waypoints: FloatArray
    waypoints_reached: int
    obstacles: tuple[Obstacle, ...]
    switch_times: FloatArray
    jump_values: FloatArray
    jump_admissible: BoolArray
    collided: bool
    nominal_only: bool
    name: str
    start: FloatArray
    scan_points: tuple[FloatArray | None, ...] | None
    scan_origins: FloatArray | None
    safe_distance: float | None
    eps: float | None
    obstacle_paths: tuple[FloatArray, ...]

    def __init__(
        self,
        t: ArrayLike,
        poses: ArrayLike,
        *,
        h: ArrayLike | None = None,
        u: ArrayLike | None = None,
        u_nominal: ArrayLike | None = None,
        clearance: ArrayLike | None = None,
        radius: float = 0.105,
        nid_offset: float = 0.05,
        waypoints: ArrayLike | None = None,
        waypoints_reached: int = 0,
        obstacles: Sequence[Obstacle] = (),
        switch_times: ArrayLike | None = None,
        jump_values: ArrayLike | None = None,
        jump_admissible: ArrayLike | None = None,
        collided: bool = False,
        nominal_only: bool = False,
        name: str = "run",
        start: ArrayLike | None = None,
        scan_points: Sequence[ArrayLike | None] | None = None,
        scan_origins: ArrayLike | None = None,
        safe_distance: float | None = None,
        eps: float | None = None,
        obstacle_paths: Sequence[ArrayLike] = (),
    ) -> None:
        times = as_vector(np.asarray(t, dtype=np.float64).reshape(-1), "t")
        if times.size > 1 and np.any(np.diff(times) < 0.0):
            raise InvalidParameterError("t: got decreasing times, expected non-decreasing [s]")
        n = times.size
        self.t = _frozen(times.copy())
        self.poses = _frozen(as_matrix(poses, "poses", (n, 3)).copy())
        self.h = _series(h, "h", n)
        self.u = _series(u, "u", n, 2)
        self.u_nominal = _series(u_nominal, "u_nominal", n, 2)
        self.clearance = _series(clearance, "clearance", n)
        self.radius = as_scalar(radius, "radius", positive=True)
        self.nid_offset = as_scalar(nid_offset, "nid_offset", positive=True)
        points = np.zeros((0, 2)) if waypoints is None else waypoints
        self.waypoints = _frozen(
            as_matrix(np.asarray(points, dtype=np.float64).reshape(-1, 2), "waypoints", (None, 2))
        )
        self.waypoints_reached = int(waypoints_reached)
        self.obstacles = tuple(obstacles)
        switches = np.zeros(0) if switch_times is None else switch_times
        self.switch_times = _frozen(
            as_vector(np.asarray(switches, dtype=np.float64).reshape(-1), "switch_times").copy()
        )
        k = self.switch_times.size
        self.jump_values = _series(jump_values, "jump_values", k)
        admissible = (
            np.ones(k, dtype=bool) if jump_admissible is None else np.array(jump_admissible, bool)
        )
        if admissible.shape != (k,):
            raise DimensionError(
                f"jump_admissible: got shape {admissible.shape}, expected shape ({k},)"
            )
        admissible.flags.writeable = False
        self.jump_admissible = admissible
        self.collided = bool(collided)
        self.nominal_only = bool(nominal_only)
        self.name = str(name)
        if start is None:
            self.start = _frozen(self.poses[0].copy() if n else np.zeros(3))
        else:
            self.start = _frozen(as_vector(start, "start", dim=3).copy())
        self.obstacle_paths = tuple(
            _frozen(as_matrix(np.asarray(path, dtype=np.float64), "obstacle_paths", (None, 2)))
            for path in obstacle_paths
        )
        self._set_scans(scan_points, scan_origins, safe_distance, eps)

    def _set_scans(
        self,
        scan_points: Sequence[ArrayLike | None] | None,
        scan_origins: ArrayLike | None,
        safe_distance: float | None,
        eps: float | None,
    ) -> None:
        k = self.switch_times.size
        self.scan_points = None
        if scan_points is not None:
            if len(scan_points) != k:
                raise DimensionError(
                    f"scan_points: got {len(scan_points)} scans, expected {k} (one per switch)"
                )
            self.scan_points = tuple(
                None
                if points is None
                else _frozen(as_matrix(points, f"scan_points[{j}]", (None, 2)).copy())
                for j, points in enumerate(scan_points)
            )
        self.scan_origins = (
            None
            if scan_origins is None
            else _frozen(as_matrix(scan_origins, "scan_origins", (k, 2)).copy())
        )
        self.safe_distance = (
            None
            if safe_distance is None
            else as_scalar(safe_distance, "safe_distance", positive=True)
        )
        self.eps = None if eps is None else as_scalar(eps, "eps", nonnegative=True)

    def __repr__(self) -> str:
        return f"Trace({self.name!r}, {self.steps} steps, r = {self.radius:g} m)"

    def with_scans(
        self,
        scan_points: Sequence[ArrayLike | None],
        scan_origins: ArrayLike | None = None,
        *,
        safe_distance: float | None = None,
        eps: float | None = None,
    ) -> Trace:
        """A copy with the scans (and d, ε) that :func:`animate` draws; see the class Args."""
        twin = copy.copy(self)
        twin._set_scans(scan_points, scan_origins, safe_distance, eps)
        return twin

    @classmethod
    def from_multi(cls, result: MultiSimulationResult) -> list[Trace]:
        """One :class:`Trace` per robot of a multi-robot run, for the figures and the animation.

        A trace's ``clearance`` is the least of the obstacle clearance and the gap to the
        nearest robot, ‖s_i − s_j‖ − r_i − r_j [m]; both are < 0 only at a collision. A
        moving obstacle is one of its ``obstacles`` where it is at the last step, and its
        track over the run is one of its ``obstacle_paths``, as in
        :meth:`hnbf.apps.plotting.Trace.from_result`.
        """
        radii = np.array([r.robot.radius for r in result.scenario.robots])
        moving = result.scenario.moving
        obstacles = (*result.scenario.obstacles, *(m.at(result.final_time) for m in moving))
        tracks = [result.obstacle_positions[:, k] for k in range(len(moving))]
        traces = []
        for i, robot in enumerate(result.scenario.robots):
            others = result.nearest_robot[:, i]
            gap = result.nearest[:, i] - radii[i] - np.where(others >= 0, radii[others], 0.0)
            points = None if result.scan_points is None else result.scan_points[i]
            traces.append(
                cls(
                    result.times,
                    result.states[:, i],
                    h=result.h[:, i],
                    u=result.inputs[:, i],
                    u_nominal=result.nominal_inputs[:, i],
                    clearance=np.minimum(result.clearance[:, i], gap),
                    radius=robot.robot.radius,
                    nid_offset=robot.robot.nid_offset,
                    waypoints=np.asarray(robot.controller.waypoints),
                    waypoints_reached=result.waypoints_reached[i],
                    obstacles=obstacles,
                    obstacle_paths=tracks,
                    switch_times=result.switch_times[i],
                    collided=bool(result.collided[i]),
                    name=result.scenario.name,
                    start=np.asarray(robot.robot.start),
                    scan_points=points,
                    scan_origins=result.scan_origins[i],
                    safe_distance=robot.filter.safe_distance,
                    eps=robot.filter.eps,
                )
            )
        return traces

    @classmethod
    def from_result(cls, result: SimulationResult) -> Trace:
        """The :class:`Trace` of a simulated run (its arrays, geometry and outcome)."""
        scenario = result.scenario
        waypoints = (
            np.asarray(scenario.controller.waypoints, dtype=np.float64).reshape(-1, 2)
            if result.waypoints_total
            else np.zeros((0, 2))
        )
        return cls(
            result.times,
            result.states,
            h=result.h,
            u=result.inputs,
            u_nominal=result.nominal_inputs,
            clearance=result.clearance,
            radius=scenario.robot.radius,
            nid_offset=scenario.robot.nid_offset,
            waypoints=waypoints,
            waypoints_reached=result.waypoints_reached,
            # A moving obstacle is drawn where it is at the end of the run, with its path.
            obstacles=(*scenario.obstacles, *(m.at(result.final_time) for m in scenario.moving)),
            obstacle_paths=[
                np.array([m.reference + m.offset(float(t)) for t in result.times]).reshape(-1, 2)
                for m in scenario.moving
            ],
            switch_times=result.switch_times,
            jump_values=result.jump_values,
            jump_admissible=result.jump_admissible,
            collided=result.collided,
            nominal_only=result.nominal_only,
            name=scenario.name,
            start=np.asarray(scenario.robot.start, dtype=np.float64),
        )

    @property
    def steps(self) -> int:
        """Number of recorded times N."""
        return int(self.t.shape[0])

    @property
    def min_h(self) -> float:
        """min_t h [m²] over the non-NaN values (NaN when there are none)."""
        finite = self.h[~np.isnan(self.h)]
        return float(finite.min()) if finite.size else math.nan


def as_trace(run: SimulationResult | Trace) -> Trace:
    """``run`` as a :class:`Trace` (a :class:`SimulationResult` is converted)."""
    if isinstance(run, Trace):
        return run
    return Trace.from_result(run)


def _new_figure(width: float, height: float, rows: int = 1) -> tuple[Figure, list[Axes]]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=120, layout="constrained")
    FigureCanvasAgg(figure)
    if rows == 1:
        return figure, [figure.add_subplot(1, 1, 1)]
    axes = figure.subplots(rows, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    return figure, list(axes)


_OBSTACLE_STYLE = {"facecolor": _OBSTACLE_FACE, "edgecolor": _OBSTACLE_EDGE, "linewidth": 1.0}


def _shape_patch(shape: Obstacle, **style: Any) -> Any | None:
    """A matplotlib patch of a circle (centre, radius [m]) or a polygon (vertices [m]) in
    ``style``; None for a segment, which is drawn as a line."""
    from matplotlib.patches import Circle as CirclePatch
    from matplotlib.patches import Polygon as PolygonPatch

    if isinstance(shape, Circle):
        return CirclePatch(shape.center, shape.radius, **style)
    if isinstance(shape, Polygon):
        return PolygonPatch(np.asarray(shape.vertices), closed=True, **style)
    return None


def _key(ax: Axes, label: str, marker: str, color: Any, **style: Any) -> None:
    """A legend entry of one ``marker`` in ``color`` and ``style`` (nothing drawn on the map)."""
    ax.plot([], [], marker=marker, linestyle="none", color=color, label=label, **style)


def _number(
    ax: Axes,
    number: int,
    at: tuple[float, float],
    color: Any,
    *,
    zorder: float,
    size: float = 7.0,
    lift: float | None = None,
    **style: Any,
) -> None:
    """The bold ``number`` (a time order, a robot's) at ``at`` [m]: centred on it, or ``lift``
    [points] above it."""
    placed: dict[str, Any] = {"va": "center"}
    if lift is not None:
        placed = {"xytext": (0, lift), "textcoords": "offset points", "va": "bottom"}
    ax.annotate(
        str(number),
        at,
        ha="center",
        fontsize=size,
        fontweight="bold",
        color=color,
        zorder=zorder,
        **placed,
        **style,
    )


def _frame_map(ax: Axes, limits: tuple[float, float, float, float], grid: float = 0.5) -> None:
    """A map's frame: ``limits`` (x0, x1, y0, y1) [m] at equal aspect, axis labels in metres
    and a light grid of opacity ``grid``."""
    x0, x1, y0, y1 = limits
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, linewidth=0.4, alpha=grid)


def _draw_obstacles(ax: Axes, obstacles: Sequence[Any]) -> None:
    labelled = False
    for obstacle in obstacles:
        label = None if labelled else "obstacle"
        labelled = True
        patch = _shape_patch(obstacle, label=label, **_OBSTACLE_STYLE)
        if patch is not None:
            ax.add_patch(patch)
        elif isinstance(obstacle, Segment):
            (x0, y0), (x1, y1) = obstacle.a, obstacle.b
            ax.plot([x0, x1], [y0, y1], color=_OBSTACLE_EDGE, linewidth=3.0, label=label)


def _moving(run: Trace) -> list[tuple[Obstacle, FloatArray]]:
    """``run``'s moving obstacles: each shape where it is at the last step, with its track [m].

    They are the last ``len(run.obstacle_paths)`` of ``run.obstacles``, as
    :meth:`Trace.from_result` (and ``MultiSimulationResult.traces``) put them.
    """
    count = len(run.obstacle_paths)
    if not count:
        return []
    return list(zip(run.obstacles[len(run.obstacles) - count :], run.obstacle_paths, strict=True))


def _moved(shape: Obstacle, offset: FloatArray) -> Obstacle:
    """``shape`` translated by ``offset`` [m] (a segment is not moved)."""
    if isinstance(shape, Circle):
        x, y = shape.center
        return Circle((x + offset[0], y + offset[1]), shape.radius)
    if isinstance(shape, Polygon):
        return Polygon(np.asarray(shape.vertices) + offset)
    return shape


def _draw_tracks(ax: Axes, run: Trace, label: str) -> None:
    """Each moving obstacle's track (its centre, or vertex mean), dotted; one legend entry."""
    for k, track in enumerate(run.obstacle_paths):
        ax.plot(
            track[:, 0],
            track[:, 1],
            color=_OBSTACLE_EDGE,
            linestyle=":",
            label=label if k == 0 else None,
        )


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


def _draw_footprint(ax: Axes, pose: FloatArray, radius: float, color: Any, *, width: float) -> None:
    """One footprint: a disc of radius r [m] at (x, y) and a tick along the heading θ."""
    from matplotlib.patches import Circle as CirclePatch

    x, y, theta = pose
    ax.add_patch(
        CirclePatch(
            (x, y),
            radius,
            facecolor=color,
            alpha=0.18,
            edgecolor=color,
            linewidth=width,
            zorder=3,
        )
    )
    # The heading θ: a triangle on the rim pointing along it (a tick from the centre would
    # lie on the path and vanish); rotated from its upward default by θ − 90°.
    ax.plot(
        x + radius * math.cos(theta),
        y + radius * math.sin(theta),
        marker=(3, 0, math.degrees(theta) - 90.0),
        markersize=4.0 + 4.0 * width,
        color=color,
        markeredgecolor="white",
        markeredgewidth=0.4,
        linestyle="none",
        zorder=5,
    )


def _draw_footprints(
    ax: Axes, states: FloatArray, indices: Sequence[int], radius: float, color: str
) -> None:
    """Footprints (radius r, heading tick) at ``indices``, numbered 1, 2, … in time order."""
    for number, k in enumerate(indices, start=1):
        x, y, _ = states[k]
        _draw_footprint(ax, states[k], radius, color, width=1.0)
        _number(ax, number, (x, y + radius), color, zorder=5, size=8.0, lift=3.0)


def plot_trajectory(
    result: SimulationResult | Trace | Sequence[Trace],
    path: str | Path | None = None,
    *,
    nominal: SimulationResult | Trace | None = None,
    samples: int | None = None,
    title: str | None = None,
    dpi: float | None = None,
) -> Figure:
    """Draw the run in the style of Fig. 2.

    Args:
        result: the (filtered) run to draw: a :class:`Trace`, a ``SimulationResult``, or
            a sequence of traces, one per robot of a multi-robot run
            (:func:`plot_robots`).
        path: where to save the figure (PNG, PDF or SVG by the suffix), or None to only
            return it.
        nominal: an unfiltered run of the same scenario to overlay (its collision
            is marked with a cross), or None.
        samples: number of robot footprints to draw along the path (default 12; for
            several robots, the number of common times, default 6).
        title: figure title; by default the scenario name and the outcome.
        dpi: resolution of the saved raster [dots per inch]; the figure's 120 when None.

    Returns:
        the matplotlib Figure (on an Agg canvas).
    """
    if not isinstance(result, (Trace, SimulationResult)):
        return plot_robots(
            result, path, samples=6 if samples is None else samples, title=title, dpi=dpi
        )
    run = as_trace(result)
    other = None if nominal is None else as_trace(nominal)
    samples = 12 if samples is None else samples
    x0, x1, y0, y1 = _limits(run, other)
    # Size the canvas to the data's aspect ratio so the equal-aspect map fills it:
    # the longer side of the map gets 6 in, plus room for labels, title and legend.
    ratio = (y1 - y0) / (x1 - x0)
    map_width, map_height = (6.0, max(6.0 * ratio, 1.6)) if ratio <= 1.0 else (6.0 / ratio, 6.0)
    figure, (ax,) = _new_figure(max(map_width, 4.5) + 1.0, map_height + 2.6)
    _draw_obstacles(ax, run.obstacles)
    _draw_tracks(ax, run, "moving obstacle's centre (drawn at the end)")

    start = run.start
    waypoints = run.waypoints
    radius = run.radius
    time_key: list[str] = []
    if waypoints.size:
        p0 = NearIdentityDiffeomorphism(run.nid_offset).point(start)
        line = np.vstack([p0, waypoints])
        ax.plot(
            line[:, 0],
            line[:, 1],
            linestyle="--",
            color=_PATH,
            linewidth=1.3,
            label="nominal straight-line path of $p$ through the $z_k$",
            zorder=2,
        )

    if other is not None and other.steps:
        ax.plot(
            other.poses[:, 0],
            other.poses[:, 1],
            color=_NOMINAL,
            linewidth=1.4,
            label="nominal only (no filter)",
            zorder=3,
        )
        if other.collided:
            x, y = other.poses[-1, :2]
            ax.add_patch(_circle_outline((x, y), other.radius, _NOMINAL))
            ax.plot(x, y, marker="x", color=_NOMINAL, markersize=10, mew=2.5, zorder=6)
            _key(ax, "collision", "x", _NOMINAL, mew=2.5)

    if run.steps:
        ax.plot(
            run.poses[:, 0],
            run.poses[:, 1],
            color=_FILTERED,
            linewidth=1.6,
            label="robot centre $s$ (filtered)" if not run.nominal_only else "robot centre $s$",
            zorder=4,
        )
        color = _NOMINAL if run.nominal_only else _FILTERED
        indices = _footprint_indices(run.poses, samples, radius)
        _draw_footprints(ax, run.poses, indices, radius, color)
        footprint = f"footprint $r$ = {radius:g} m, ▲ heading $\\theta$, $k$ at time $t_k$"
        _key(ax, footprint, "o", color, alpha=0.4, markersize=9)
        stamps = [f"{k}: {run.t[i]:.1f}" for k, i in enumerate(indices, start=1)]
        time_key = [
            ("footprint times $t_k$ [s]:   " if row == 0 else "")
            + "    ".join(stamps[row : row + 7])
            for row in range(0, len(stamps), 7)
        ]
        if run.collided:
            x, y = run.poses[-1, :2]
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
        from matplotlib.patheffects import withStroke

        line = np.vstack([NearIdentityDiffeomorphism(run.nid_offset).point(start), waypoints])
        for k, (x, y) in enumerate(waypoints, start=1):
            dx, dy = _away_from_path(line, k, run.poses[:, :2] if run.steps else None)
            ax.annotate(
                f"$z_{{{k}}}$",
                (x, y),
                xytext=(13.0 * dx, 13.0 * dy),
                textcoords="offset points",
                ha="center",
                va="center",
                fontsize=11,
                zorder=7,
                path_effects=[withStroke(linewidth=3, foreground="white")],
            )

    _frame_map(ax, (x0, x1, y0, y1))
    if title is None:
        outcome = "collision" if run.collided else "no collision"
        mode = "nominal only" if run.nominal_only else "filtered"
        title = (
            f"{run.name}: {mode}, {outcome}, "
            f"{run.waypoints_reached}/{run.waypoints.shape[0]} waypoints"
        )
    ax.set_title(title, fontsize=10)
    from matplotlib.font_manager import FontProperties

    kept = " $d$" if run.safe_distance is None else f" $d$ = {run.safe_distance:g} m"
    notes = [
        "$p = s + l\\,(\\cos\\theta, \\sin\\theta)$: the point that the filter keeps"
        f"{kept} from the obstacles, $l$ = {run.nid_offset:g} m ahead of the centre $s$"
    ]
    if time_key:
        notes = [*time_key, *notes]
    legend = figure.legend(loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    legend.set_title("\n".join(notes), prop=FontProperties(size=8))
    legend.get_title().set_multialignment("left")
    _save(figure, path, dpi)
    return figure


def _away_from_path(line: FloatArray, k: int, poses: FloatArray | None) -> tuple[float, float]:
    """A unit direction for waypoint z_k's label, away from the nominal legs into and out of
    z_k (``line`` = p0, z_1, …, z_n) and from the robot's path near it."""
    here = line[k]
    pull = np.zeros(2)
    for neighbour in (line[k - 1], line[k + 1] if k + 1 < line.shape[0] else None):
        if neighbour is not None and np.any(neighbour != here):
            pull += (neighbour - here) / np.linalg.norm(neighbour - here)
    if poses is not None and poses.shape[0]:
        near = poses[np.linalg.norm(poses - here, axis=1) < 0.4]
        for point in near[:: max(1, near.shape[0] // 20)]:
            gap = point - here
            distance = float(np.linalg.norm(gap))
            if distance > 1e-9:
                pull += 0.5 * gap / distance / max(1, near.shape[0] // 20 + 1) * 4.0
    norm = float(np.linalg.norm(pull))
    if norm < 1e-9:
        return (0.7, -0.7)
    return (float(-pull[0] / norm), float(-pull[1] / norm))


def _save(figure: Figure, path: str | Path | None, dpi: float | None) -> None:
    """Save ``figure`` to ``path`` (format from the suffix) at ``dpi``, when a path is given."""
    if path is None:
        return
    if dpi is not None:
        dpi = as_scalar(dpi, "dpi", positive=True)
    figure.savefig(path, dpi="figure" if dpi is None else dpi)


def _circle_outline(center: tuple[float, float], radius: float, color: str) -> Any:
    from matplotlib.patches import Circle as CirclePatch

    return CirclePatch(center, radius, facecolor="none", edgecolor=color, linewidth=1.5, zorder=6)


def _limits(*runs: Trace | None) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) [m] that show the obstacles, waypoints and the runs."""
    drawn = [run for run in runs if run is not None]
    pieces = []
    for run in drawn:
        pieces += [run.waypoints, run.start[:2].reshape(1, 2)]
        if run.steps:
            pieces.append(run.poses[:, :2])
    points = np.vstack(pieces)
    low, high = points.min(axis=0), points.max(axis=0)
    first = drawn[0]
    if first.obstacles:
        x0, y0, x1, y1 = World(first.obstacles).bounds()
        low = np.minimum(low, [x0, y0])
        high = np.maximum(high, [x1, y1])
    for shape, track in _moving(first):  # the whole sweep of each moving shape
        x0, y0, x1, y1 = World((shape,)).bounds()
        low = np.minimum(low, track.min(axis=0) + np.array([x0, y0]) - track[-1])
        high = np.maximum(high, track.max(axis=0) + np.array([x1, y1]) - track[-1])
    margin = 0.25 + max(run.radius for run in drawn)
    return (
        float(low[0] - margin),
        float(high[0] + margin),
        float(low[1] - margin),
        float(high[1] + margin),
    )


def plot_barrier(
    result: SimulationResult | Trace | Sequence[Trace],
    path: str | Path | None = None,
    *,
    nominal: SimulationResult | Trace | None = None,
    title: str | None = None,
    dpi: float | None = None,
) -> Figure:
    """Draw h(p(t), t) against t in the style of Fig. 3, with the true clearance below.

    The switching times τ_k (one per scan) are the ticks along the time axis, and
    the value h^k(p(τ_k)) right after each switch is a dot (a red cross where the
    switch was not admissible, h^k < 0).

    Args:
        result: the run to draw: a :class:`Trace`, a ``SimulationResult``, or a sequence
            of traces, one per robot (:func:`plot_robot_barriers`).
        path: where to save the figure (PNG, PDF or SVG by the suffix), or None to only
            return it.
        nominal: an unfiltered run to overlay, or None.
        title: figure title; by default one stating min_t h.
        dpi: resolution of the saved raster [dots per inch]; the figure's 120 when None.

    Returns:
        the matplotlib Figure (on an Agg canvas).
    """
    if not isinstance(result, (Trace, SimulationResult)):
        return plot_robot_barriers(result, path, title=title, dpi=dpi)
    run = as_trace(result)
    other = None if nominal is None else as_trace(nominal)
    figure, (top, bottom) = _new_figure(7.0, 5.8, rows=2)
    color = _NOMINAL if run.nominal_only else _FILTERED
    label = "nominal only" if run.nominal_only else "filtered"
    top.axhline(0.0, color="black", linewidth=0.9, label="h = 0")
    if other is not None and other.steps:
        top.plot(
            other.t,
            other.h,
            color=_NOMINAL,
            linewidth=1.2,
            alpha=0.9,
            label="h(p(t), t), nominal only",
        )
    top.plot(run.t, run.h, color=color, linewidth=1.4, label=f"h(p(t), t), {label}")
    if run.switch_times.size:
        good = run.jump_admissible
        top.plot(
            run.switch_times[good],
            run.jump_values[good],
            linestyle="none",
            marker="o",
            markersize=2.0,
            color="#555555",
            alpha=0.8,
            label="$h^k(p(\\tau_k))$ at a scan (switch)",
        )
        if np.any(~good):
            top.plot(
                run.switch_times[~good],
                run.jump_values[~good],
                linestyle="none",
                marker="x",
                markersize=6,
                color=_NOMINAL,
                mew=1.8,
                label="inadmissible switch ($h^k < 0$)",
            )
        if run.switch_times.size <= 80:  # denser ticks would merge into a bar
            top.plot(
                run.switch_times,
                np.zeros_like(run.switch_times),
                linestyle="none",
                marker="|",
                markersize=6,
                color="#888888",
                transform=top.get_xaxis_transform(),
            )
    if other is not None and np.any(~other.jump_admissible):
        bad = ~other.jump_admissible
        top.plot(
            other.switch_times[bad],
            other.jump_values[bad],
            linestyle="none",
            marker="x",
            markersize=6,
            color=_NOMINAL,
            mew=1.8,
            label="inadmissible switch, nominal only ($h^k < 0$)",
        )
    finite = run.h[np.isfinite(run.h)]
    if finite.size:
        min_h = float(finite.min())
        k = int(np.nanargmin(run.h))
        top.plot(
            run.t[k],
            min_h,
            marker="v",
            color="black",
            markersize=6,
            linestyle="none",
            label=f"min h = {min_h:.3g} m² at t = {run.t[k]:.1f} s",
        )
        values = [finite]
        if other is not None and other.steps:
            values.append(other.h[np.isfinite(other.h)])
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
            f"{run.name}: measured barrier, "
            f"min over t of h(p(t), t) = {run.min_h:.3g} m² "
            f"({run.switch_times.size} switches)"
        )
    top.set_title(title, fontsize=10)

    bottom.axhline(0.0, color="black", linewidth=0.9)
    if other is not None and other.steps:
        bottom.plot(other.t, other.clearance, color=_NOMINAL, linewidth=1.2, label="nominal only")
    bottom.plot(run.t, run.clearance, color=color, linewidth=1.4, label=label)
    bottom.set_xlabel("t [s]")
    bottom.set_ylabel("true clearance [m]")
    bottom.grid(True, linewidth=0.4, alpha=0.5)
    _save(figure, path, dpi)
    return figure


def save_plots(
    result: SimulationResult | Trace | Sequence[Trace],
    out_dir: str | Path,
    *,
    nominal: SimulationResult | Trace | None = None,
    format: str = "png",
    dpi: float | None = None,
) -> list[Path]:
    """Write ``trajectory.<format>`` and ``barrier.<format>`` into ``out_dir``.

    Args:
        result: the run (a :class:`Trace`, a ``SimulationResult``, or one trace per robot).
        out_dir: the output directory (created when missing).
        nominal: an unfiltered run to overlay, or None (single robot only).
        format: one of :data:`FIGURE_FORMATS`.
        dpi: resolution of the raster [dots per inch]; 120 when None.

    Returns:
        the two paths written.

    Raises:
        InvalidParameterError: for an unknown format or a dpi that is not positive.
    """
    if format not in FIGURE_FORMATS:
        options = ", ".join(repr(f) for f in FIGURE_FORMATS)
        raise InvalidParameterError(f"format: got {format!r}, expected one of {options}")
    if dpi is not None:
        dpi = as_scalar(dpi, "dpi", positive=True)
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    trajectory = directory / f"trajectory.{format}"
    barrier = directory / f"barrier.{format}"
    plot_trajectory(result, trajectory, nominal=nominal, dpi=dpi)
    plot_barrier(result, barrier, nominal=nominal, dpi=dpi)
    return [trajectory, barrier]


_EXTRA_COLORS = ("#000075", "#808000", "#00a6a6", "#e6194b", "#9a6324", "#f032e6", "#3cb44b",
                 "#4363d8", "#ffd8b1", "#469990")  # fmt: skip
"""Ten colours unlike tab10's (and each other's) for robots 11–20."""


def _robot_colors(count: int) -> list[Any]:
    """One distinct colour per robot: tab10 up to 10 robots, then ten others up to 20, then
    around the hsv wheel (tab20 pairs a dark and a light shade of each hue, which read as one
    colour on a busy map)."""
    from matplotlib import colormaps
    from matplotlib.colors import to_rgba

    if count <= 20:
        palette = [colormaps["tab10"](k) for k in range(10)] + [to_rgba(c) for c in _EXTRA_COLORS]
        return palette[:count]
    wheel = colormaps["hsv"]
    return [wheel(k / count) for k in range(count)]


def _as_traces(traces: Sequence[Trace] | SimulationResult | Trace) -> list[Trace]:
    if isinstance(traces, (Trace, SimulationResult)):
        return [as_trace(traces)]
    runs = [as_trace(run) for run in traces]
    if not runs:
        raise InvalidParameterError("traces: got none, expected at least one Trace")
    return runs


def _common_indices(runs: Sequence[Trace], samples: int) -> list[int]:
    """Up to ``samples`` step indices evenly spaced in time over the longest run."""
    steps = max(run.steps for run in runs)
    if steps == 0:
        return []
    count = max(1, min(int(samples), steps))
    return sorted({int(k) for k in np.linspace(0, steps - 1, count).round()})


def plot_robots(
    traces: Sequence[Trace],
    path: str | Path | None = None,
    *,
    samples: int = 6,
    title: str | None = None,
    dpi: float | None = None,
) -> Figure:
    """Draw a multi-robot run: every robot's path, start, goal and footprints.

    Each robot has its own colour. Its centre path runs from its start (a square) to its
    last waypoint (a star); footprints (radius r, heading tick) are drawn at ``samples``
    common times, the same for every robot, so robots drawn at the same number were there
    at the same time (numbered when there are at most 8 robots). A collided robot gets a
    cross at its last pose. The obstacles are those of the first trace.

    Args:
        traces: one :class:`Trace` per robot, over the same times.
        path: where to save the figure (PNG, PDF or SVG by the suffix), or None.
        samples: number of common times with footprints, ≥ 1.
        title: figure title; by default the name, the robot count and the outcome.
        dpi: resolution of the saved raster [dots per inch]; 120 when None.

    Returns:
        the matplotlib Figure (on an Agg canvas).
    """

    runs = _as_traces(traces)
    x0, x1, y0, y1 = _limits(*runs)
    ratio = (y1 - y0) / (x1 - x0)
    map_width, map_height = (6.5, max(6.5 * ratio, 1.6)) if ratio <= 1.0 else (6.5 / ratio, 6.5)
    figure, (ax,) = _new_figure(max(map_width, 4.5) + 1.0, map_height + 1.8)
    _draw_obstacles(ax, runs[0].obstacles)
    colors = _robot_colors(len(runs))
    indices = _common_indices(runs, samples)
    numbered = len(runs) <= 8
    _draw_moving_at(ax, runs[0], indices, numbered=numbered)
    for robot, (run, color) in enumerate(zip(runs, colors, strict=True)):
        if run.steps:
            ax.plot(run.poses[:, 0], run.poses[:, 1], color=color, linewidth=1.2, zorder=4)
        for number, k in enumerate(indices, start=1):
            if k >= run.steps:
                continue
            x, y, _ = run.poses[k]
            _draw_footprint(ax, run.poses[k], run.radius, color, width=0.8)
            if numbered:
                _number(ax, number, (x, y), color, zorder=5)
        _draw_goal(ax, run, color, size=10.0, zorder=6)
        _draw_start(ax, run, color, robot, zorder=8)
        if run.collided and run.steps:
            x, y = run.poses[-1, :2]
            ax.plot(x, y, marker="x", color=_NOMINAL, markersize=10, mew=2.5, zorder=7)
    times = [runs[0].t[k] for k in indices if k < runs[0].steps]
    ax.plot([], [], color=_KEY, linewidth=1.2, label="robot centre paths $s_i$ (one colour each)")
    start = "start, with the robot's number $i$ (drawn above the goals)"
    _key(ax, start, "s", _KEY, markeredgecolor="white", markersize=9)
    _key(ax, "goal (last waypoint), with $i$", "*", _KEY, markeredgecolor="black", markersize=10)
    if times:
        stamps = ", ".join(f"{t:.3g}" for t in times)
        _key(ax, f"footprints at t = {stamps} s", "o", _KEY, alpha=0.4, markersize=9)
    if any(run.collided for run in runs):
        _key(ax, "collision", "x", _NOMINAL, mew=2.5)
    _frame_map(ax, (x0, x1, y0, y1))
    if title is None:
        collided = sum(run.collided for run in runs)
        reached = sum(run.waypoints_reached for run in runs)
        total = sum(run.waypoints.shape[0] for run in runs)
        title = (
            f"{runs[0].name}: {len(runs)} robots, {collided} collided, {reached}/{total} waypoints"
        )
    ax.set_title(title, fontsize=10)
    figure.legend(loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    _save(figure, path, dpi)
    return figure


def _draw_moving_at(ax: Axes, run: Trace, indices: Sequence[int], *, numbered: bool) -> None:
    """Each moving obstacle's track, and its outline (numbered) at the footprint times."""
    moving = _moving(run)
    if not moving:
        return
    _draw_tracks(ax, run, "moving obstacle: centre path, outlines at the footprint times")
    style = {"facecolor": "none", "edgecolor": _OBSTACLE_EDGE, "linestyle": "--", "zorder": 3}
    for shape, track in moving:
        for number, k in enumerate(indices, start=1):
            if k >= track.shape[0]:
                continue
            patch = _shape_patch(_moved(shape, track[k] - track[-1]), linewidth=0.8, **style)
            if patch is not None:
                ax.add_patch(patch)
            if numbered:
                _number(ax, number, tuple(track[k]), _OBSTACLE_EDGE, zorder=3)


def _draw_start(ax: Axes, run: Trace, color: Any, robot: int, *, zorder: int) -> None:
    """Robot ``robot``'s start: a square in its colour, white-edged, with its number inside."""
    from matplotlib.patheffects import withStroke

    x, y = run.start[:2]
    ax.plot(
        x,
        y,
        marker="s",
        color=color,
        markeredgecolor="white",
        markeredgewidth=0.8,
        markersize=9,
        zorder=zorder,
    )
    _number(ax, robot, (x, y), "white", zorder=zorder + 1, size=5.5)
    if run.waypoints.size:
        gx, gy = run.waypoints[-1]
        halo = [withStroke(linewidth=2, foreground="white")]
        _number(
            ax, robot, (gx, gy), color, zorder=zorder - 1, size=6.0, lift=7.0, path_effects=halo
        )


def _draw_goal(
    ax: Axes, run: Trace, color: Any, *, size: float, zorder: int, every: bool = False
) -> None:
    """A star in the robot's colour at its last waypoint (at each one with ``every``)."""
    if run.waypoints.size:
        chosen = run.waypoints if every else run.waypoints[-1:]
        ax.plot(
            chosen[:, 0],
            chosen[:, 1],
            linestyle="none",
            marker="*",
            color=color,
            markeredgecolor="black",
            markersize=size,
            markeredgewidth=0.5,
            zorder=zorder,
        )


def plot_robot_barriers(
    traces: Sequence[Trace],
    path: str | Path | None = None,
    *,
    title: str | None = None,
    dpi: float | None = None,
) -> Figure:
    """Draw every robot's h(t) and true clearance against t, with their minimum over robots.

    Args:
        traces: one :class:`Trace` per robot, over the same times.
        path: where to save the figure (PNG, PDF or SVG by the suffix), or None.
        title: figure title; by default one stating min over robots and t of h.
        dpi: resolution of the saved raster [dots per inch]; 120 when None.

    Returns:
        the matplotlib Figure (on an Agg canvas).
    """
    runs = _as_traces(traces)
    figure, (top, bottom) = _new_figure(7.0, 5.8, rows=2)
    colors = _robot_colors(len(runs))
    width = 1.0 if len(runs) <= 10 else 0.6
    top.axhline(0.0, color="black", linewidth=0.9, label="h = 0")
    bottom.axhline(0.0, color="black", linewidth=0.9)
    for k, (run, color) in enumerate(zip(runs, colors, strict=True)):
        label = "h_i(t), one colour per robot" if k == 0 else None
        top.plot(run.t, run.h, color=color, linewidth=width, alpha=0.8, label=label)
        bottom.plot(run.t, run.clearance, color=color, linewidth=width, alpha=0.8)
    longest = max(runs, key=lambda run: run.steps)
    if longest.steps:
        with np.errstate(invalid="ignore"):
            h = np.array([_padded(run.h, longest.steps) for run in runs])
            gap = np.array([_padded(run.clearance, longest.steps) for run in runs])
            low_h = _nanmin_rows(h)
            low_gap = _nanmin_rows(gap)
        top.plot(longest.t, low_h, color="black", linewidth=1.6, label="min over robots")
        bottom.plot(longest.t, low_gap, color="black", linewidth=1.6)
        finite = low_h[np.isfinite(low_h)]
        if finite.size:
            span = max(float(finite.max()) - min(float(finite.min()), 0.0), 0.05)
            top.set_ylim(min(float(finite.min()), 0.0) - 0.06 * span, finite.max() + 0.06 * span)
    top.set_ylabel("h(p(t), t) [m²]")
    bottom.set_ylabel("true clearance [m]")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(True, linewidth=0.4, alpha=0.5)
    if title is None:
        lowest = min((run.min_h for run in runs if not math.isnan(run.min_h)), default=math.nan)
        title = f"{runs[0].name}: {len(runs)} robots, min over robots and t of h = {lowest:.3g} m²"
    top.set_title(title, fontsize=10)
    figure.legend(
        handles=top.get_legend_handles_labels()[0],
        loc="outside lower center",
        ncol=3,
        fontsize=8,
        frameon=False,
    )
    _save(figure, path, dpi)
    return figure


def _padded(values: FloatArray, length: int) -> FloatArray:
    out = np.full(length, np.nan)
    out[: values.size] = values
    return out


def _nanmin_rows(values: FloatArray) -> FloatArray:
    """Column-wise minimum ignoring NaN (NaN where a column is all NaN), without warnings."""
    filled = np.where(np.isnan(values), np.inf, values)
    low: FloatArray = filled.min(axis=0)
    low[np.all(np.isnan(values), axis=0)] = np.nan
    return low


def animate(
    traces: Sequence[Trace] | Trace | SimulationResult,
    path: str | Path,
    *,
    pairs: Sequence[Sequence[tuple[int, int]]] | None = None,
    max_frames: int = 120,
    fps: int = 12,
    rays: int | None = None,
    dpi: float = 80.0,
    title: str | None = None,
) -> Path:
    """Write a GIF or MP4 of the run: robots, footprints, scan rays, almost-active points.

    Each frame shows every robot's waypoints (stars), footprint (radius r, heading tick)
    and path so far,
    the rays of its latest scan from the sensor to the measured points (grey), and the
    points of that scan that are almost active at the frame's time in red: those with
    h_i(p) = ‖p − m_i‖² − d² ≤ h + ε, h being the robot's recorded composite h(p(t), t)
    (the I_ε rule; without a recorded h, the least h_i). It needs the trace's
    ``scan_points``, ``safe_distance`` and ``eps``; without them only the robots are drawn.
    ``pairs`` (per recorded step, the robot pairs (i, j) whose pairwise barrier was almost
    active) are drawn as red lines between the two centres.

    To stay fast the run is subsampled: at most ``max_frames`` frames, evenly spaced over
    the recorded steps (the last step is always a frame), and at most ``rays`` rays per
    robot and frame (every k-th beam of the scan; all points are still drawn), by default
    60 for up to 8 robots and 480 / N for more (at least 8), so a large fleet's frame stays
    legible and its GIF small. The defaults give a 10 s clip of any run.

    Args:
        traces: one :class:`Trace` per robot over the same times, or a single run.
        path: the output file; its suffix, ``.gif`` (pillow) or ``.mp4`` (ffmpeg), picks
            the format.
        pairs: for each recorded step, the almost-active robot pairs, or None.
        max_frames: most frames, ≥ 1.
        fps: frames per second of the clip [1/s], ≥ 1.
        rays: most rays drawn per robot and frame, ≥ 0, or None for the default above.
        dpi: resolution [dots per inch] of the 6.5 in wide frame, > 0.
        title: a title above the map; the run's name by default. The frame's time is
            appended.

    Returns:
        the path written.

    Raises:
        InvalidParameterError: for another suffix, an MP4 without ffmpeg, or a bad count.
    """
    from matplotlib import animation
    from matplotlib.collections import EllipseCollection, LineCollection

    target = Path(path)
    suffix = target.suffix.lower().lstrip(".")
    if suffix not in ANIMATION_FORMATS:
        options = ", ".join(f".{f}" for f in ANIMATION_FORMATS)
        raise InvalidParameterError(f"path: got suffix {target.suffix!r}, expected {options}")
    if suffix == "mp4" and not animation.writers.is_available("ffmpeg"):
        raise InvalidParameterError(
            f"path: got {target.name!r}, but an MP4 needs ffmpeg, which is not installed; "
            "expected a .gif (written with pillow) or ffmpeg on the PATH"
        )
    if isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 1:
        raise InvalidParameterError(f"max_frames: got {max_frames!r}, expected an integer ≥ 1")
    if rays is not None and (isinstance(rays, bool) or not isinstance(rays, int) or rays < 0):
        raise InvalidParameterError(f"rays: got {rays!r}, expected an integer ≥ 0 or None")
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1:
        raise InvalidParameterError(f"fps: got {fps!r}, expected an integer ≥ 1 [1/s]")
    dpi = as_scalar(dpi, "dpi", positive=True)
    runs = _as_traces(traces)
    if rays is None:
        rays = 60 if len(runs) <= 8 else max(8, 480 // len(runs))
    frames = _common_indices(runs, max_frames)
    if frames and frames[-1] != max(run.steps for run in runs) - 1:
        frames.append(max(run.steps for run in runs) - 1)
    if pairs is not None and len(pairs) < max(run.steps for run in runs):
        raise DimensionError(
            f"pairs: got {len(pairs)} steps, expected {max(run.steps for run in runs)} "
            "(one list of pairs per recorded step)"
        )

    x0, x1, y0, y1 = _limits(*runs)
    ratio = (y1 - y0) / (x1 - x0)
    height = min(max(6.5 * ratio, 2.0), 8.0) + 1.0
    figure, (ax,) = _new_figure(6.5, height)
    moving_shapes = _moving(runs[0])
    _draw_obstacles(ax, runs[0].obstacles[: len(runs[0].obstacles) - len(moving_shapes)])
    shapes = _moving_patches(ax, moving_shapes)
    colors = _robot_colors(len(runs))
    for run, color in zip(runs, colors, strict=True):
        _draw_goal(ax, run, color, size=8.0, zorder=2, every=True)
    diameters = np.array([2.0 * run.radius for run in runs])
    bodies = EllipseCollection(
        diameters,
        diameters,
        np.zeros(len(runs)),
        units="xy",
        offsets=np.zeros((len(runs), 2)),
        offset_transform=ax.transData,
        facecolors=[(*c[:3], 0.5) for c in colors],
        edgecolors=colors,
        linewidths=1.0,
        zorder=5,
    )
    ax.add_collection(bodies)
    headings = LineCollection([], colors=colors, linewidths=1.2, zorder=6)
    trails = LineCollection([], colors=colors, linewidths=0.9, alpha=0.7, zorder=4)
    beams = LineCollection([], colors="#9a9a9a", linewidths=0.4, alpha=0.5, zorder=1)
    links = LineCollection([], colors=_NOMINAL, linewidths=1.4, linestyles="--", zorder=6)
    for collection in (headings, trails, beams, links):
        ax.add_collection(collection)
    hits = ax.scatter([], [], s=3, color="#555555", zorder=2, label="scan points")
    active = ax.scatter([], [], s=14, color=_NOMINAL, zorder=7, label="almost-active points")
    ax.plot([], [], color="#9a9a9a", linewidth=0.8, label="scan rays")
    if pairs is not None:
        ax.plot([], [], color=_NOMINAL, linestyle="--", label="almost-active pairs")
    _frame_map(ax, (x0, x1, y0, y1), grid=0.4)
    figure.legend(loc="outside lower center", ncol=3, fontsize=9, frameon=False, markerscale=1.6)
    heading = ax.set_title("", fontsize=10)
    label = runs[0].name if title is None else title

    def draw(k: int) -> None:
        centres, ticks, paths = [], [], []
        ray_segments: list[FloatArray] = []
        scan_hits: list[FloatArray] = []
        hot: list[FloatArray] = []
        for run in runs:
            j = min(k, run.steps - 1)
            x, y, theta = run.poses[j]
            centres.append((x, y))
            ticks.append(
                [(x, y), (x + run.radius * math.cos(theta), y + run.radius * math.sin(theta))]
            )
            # every stride-th pose and the current one: ≤ about 400 vertices per trail
            stride = max(1, run.steps // 400)
            paths.append(np.vstack([run.poses[:j:stride, :2], run.poses[j, :2]]))
            found = _scan_at(run, float(run.t[j]))
            if found is None:
                continue
            origin, points = found
            if points.shape[0] == 0:
                continue
            scan_hits.append(points)
            step = max(1, math.ceil(points.shape[0] / rays)) if rays else 0
            if step:
                chosen = points[::step]
                ray_segments.append(
                    np.stack([np.broadcast_to(origin, chosen.shape), chosen], axis=1)
                )
            if run.safe_distance is not None and run.eps is not None:
                p = np.array(
                    [x + run.nid_offset * math.cos(theta), y + run.nid_offset * math.sin(theta)]
                )
                h_i = np.sum((points - p) ** 2, axis=1) - run.safe_distance**2
                root = float(run.h[j]) if math.isfinite(run.h[j]) else float(h_i.min())
                hot.append(points[h_i <= root + run.eps])
        bodies.set_offsets(np.array(centres))
        headings.set_segments(ticks)
        trails.set_segments(paths)
        beams.set_segments([seg for block in ray_segments for seg in block])
        hits.set_offsets(np.vstack(scan_hits) if scan_hits else np.zeros((0, 2)))
        active.set_offsets(np.vstack(hot) if hot else np.zeros((0, 2)))
        if pairs is not None:
            links.set_segments(
                [[centres[a], centres[b]] for a, b in pairs[k] if a < len(runs) and b < len(runs)]
            )
        heading.set_text(f"{label}: t = {runs[0].t[min(k, runs[0].steps - 1)]:.2f} s")
        for patch, (shape, track) in zip(shapes, moving_shapes, strict=True):
            offset = track[min(k, track.shape[0] - 1)] - track[-1]
            if isinstance(shape, Circle):
                patch.set_center(np.add(shape.center, offset))
            elif isinstance(shape, Polygon):
                patch.set_xy(np.asarray(shape.vertices) + offset)

    moving = [*shapes, beams, hits, trails, bodies, headings, links, active, heading]  # zorder
    target.parent.mkdir(parents=True, exist_ok=True)
    figure.set_dpi(dpi)
    if suffix == "mp4":
        writer = animation.FFMpegWriter(fps=fps)
        with writer.saving(figure, str(target), dpi):
            for number, k in enumerate(frames):
                draw(k)
                writer.grab_frame()
                if number == 0:
                    figure.set_layout_engine("none")  # keep the first frame's layout
        return target
    # GIF: draw the still parts once and blit the moving artists onto a copy of them for
    # every frame, a few times faster than redrawing the whole figure per frame.
    for artist in moving:
        artist.set_animated(True)
    canvas = figure.canvas
    canvas.draw()
    figure.set_layout_engine("none")  # the layout of the first draw holds for every frame
    background = canvas.copy_from_bbox(figure.bbox)  # type: ignore[attr-defined]
    images = []
    for k in frames:
        draw(k)
        canvas.restore_region(background)  # type: ignore[attr-defined]
        for artist in moving:
            figure.draw_artist(artist)
        images.append(_gif_frame(np.asarray(canvas.buffer_rgba())))  # type: ignore[attr-defined]
    images[0].save(
        target,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
    )
    return target


def _moving_patches(ax: Axes, moving: Sequence[tuple[Obstacle, FloatArray]]) -> list[Any]:
    """One obstacle patch per moving circle or polygon, moved to each frame by ``animate``."""
    patches: list[Any] = []
    for k, (shape, _) in enumerate(moving):
        label = "moving obstacle" if k == 0 else None
        patch = _shape_patch(shape, label=label, **_OBSTACLE_STYLE)
        if patch is not None:
            patches.append(ax.add_patch(patch))
    return patches


def _gif_frame(rgba: Any) -> Any:
    """A pillow image of one RGBA frame, quantized to a 256-colour palette.

    Fast octree quantization: ten times faster than pillow's default median cut, and a
    figure's few flat colours survive it.
    """
    from PIL import Image

    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]))
    return image.quantize(colors=256, method=Image.Quantize.FASTOCTREE)


def _scan_at(run: Trace, t: float) -> tuple[FloatArray, FloatArray] | None:
    """(origin, points) of the latest recorded scan at or before t, or None."""
    if run.scan_points is None or run.switch_times.size == 0:
        return None
    j = int(np.searchsorted(run.switch_times, t, side="right")) - 1
    if j < 0 or run.scan_points[j] is None:
        return None
    points = run.scan_points[j]
    assert points is not None
    if run.scan_origins is not None:
        origin = run.scan_origins[j]
    else:
        k = min(int(np.searchsorted(run.t, run.switch_times[j])), run.steps - 1)
        origin = run.poses[k, :2]
    return origin, points


def scanned_trace(result: SimulationResult) -> Trace:
    """The :class:`Trace` of a single-robot run with its scans, for the animation.

    The scans are cast again from the recorded poses at the switch times with a fresh
    LIDAR of the scenario (same seed, same order), so with noise and dropout they are the
    scans the filter saw, moving obstacles where they were at each scan
    (:meth:`~hnbf.apps.sim.scenario.Scenario.world_at`). Obstacles added during the run
    (``obstacle_events``) are not in them.
    """
    from hnbf.apps.sim.multi import world_points
    from hnbf.apps.sim.simulate import build_lidar

    scenario = result.scenario
    lidar = build_lidar(scenario)
    steps = np.searchsorted(result.times, result.switch_times - 1e-9).clip(0, result.steps - 1)
    poses = result.states[steps] if result.steps else np.zeros((0, 3))
    points = [
        world_points(lidar.scan(scenario.world_at(float(t)), pose, time=float(t)), pose)
        for pose, t in zip(poses, result.switch_times, strict=True)
    ]
    return Trace.from_result(result).with_scans(
        points,
        poses[:, :2],
        safe_distance=scenario.filter.safe_distance,
        eps=scenario.filter.eps,
    )
