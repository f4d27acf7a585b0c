"""Closed-loop simulation of the LIDAR safety filter on a unicycle (Sec. IV–V).

One run couples four real components:

* the plant (12), integrated exactly under zero-order hold over each control period
  ``dt`` (:func:`hnbf.apps.sim.plant.integrate_unicycle`);
* the LIDAR (:class:`hnbf.apps.sim.lidar.LidarModel`), which scans every ``period``
  seconds, independently of ``dt``; each scan is a switch τ_k of the hybrid barrier;
* the nominal controller (:class:`~hnbf.apps.sim.controllers.WaypointController` or any
  callable ``(state, t) -> u_nom``);
* the safety filter (:class:`hnbf.LidarSafetyFilter`, Alg. 2 / QP (14)), which between
  scans uses the local state estimate (15) from odometry; in the simulator the
  odometry is the true pose, so (15) is exact.

At every control step t_j = j·dt the loop takes a scan if one is due (t_j ≥ next
scan time), asks the controller for u_nom, filters it, records everything and
integrates the plant over [t_j, t_j + dt). It stops after the step at which the
robot collides (true clearance < 0), after the step at which the last waypoint is
reached, or at ``sim.duration``.

A robot that stops short of its waypoint is not a collision, so the run goes on, but the
result says so: it is *stalled* at t_j when, while waypoints remain, p got less than
``sim.stall_progress`` closer to its waypoint over the last ``sim.stall_window`` seconds
(:func:`stall_steps`); ``summary.json`` reports ``stalled``, ``stall_time`` and
``stall_position``.

A scan due between two control steps is taken at the next control step, so the
switching times are multiples of ``dt`` (exactly every ``period`` when ``period``
is a multiple of ``dt``, as in the defaults 0.2 s and 0.01 s).
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time as _time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.apps.sim.controllers import WaypointController
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.scenario import Scenario
from hnbf.apps.sim.world import Motion, Obstacle, World, world_at
from hnbf.errors import (
    DimensionError,
    HNBFError,
    InvalidParameterError,
    ScenarioError,
)
from hnbf.robots.scan_velocity import estimate_point_velocities

if TYPE_CHECKING:
    from hnbf.core.barriers.grid import OccupancyGridBarrier
    from hnbf.core.verify import HybridInvarianceReport
    from hnbf.robots.lidar import LidarSafetyFilter

__all__ = [
    "SUMMARY_KEYS",
    "SimulationResult",
    "build_controller",
    "build_filter",
    "build_lidar",
    "point_velocities",
    "scenario_stall_steps",
    "simulate",
    "stall_steps",
]

logger = logging.getLogger(__name__)

ProgressCallback = Callable[[float, float], None]
"""Called as ``progress(t, duration)`` after every control step [s]."""

NominalControl = Callable[[FloatArray, float], ArrayLike]

ObstacleEvents = Callable[[float, FloatArray], Iterable[Obstacle]]
"""Called as ``obstacle_events(t, state)`` each step; returns the obstacles appearing then."""

SUMMARY_KEYS = (
    "collided",
    "min_clearance",
    "min_h",
    "waypoints_reached",
    "waypoints_total",
    "stalled",
    "stall_time",
    "stall_position",
    "final_time",
    "steps",
    "jump_violations",
    "relaxed_steps",
    "recovering_steps",
    "filter_time_us",
)
"""The keys of :meth:`SimulationResult.summary`, in order."""

CSV_COLUMNS = (
    "time",
    "x",
    "y",
    "theta",
    "v_nom",
    "omega_nom",
    "v",
    "omega",
    "h",
    "clearance",
    "status",
    "filter_time_us",
)
"""The columns of :meth:`SimulationResult.write_csv`."""


def _percentiles_us(seconds: FloatArray) -> dict[str, float | None]:
    finite = seconds[np.isfinite(seconds)] * 1e6
    if finite.size == 0:
        return {"median": None, "p99": None, "max": None}
    return {
        "median": float(np.median(finite)),
        "p99": float(np.percentile(finite, 99)),
        "max": float(np.max(finite)),
    }


def _min_or_nan(values: FloatArray) -> float:
    finite = values[~np.isnan(values)]
    return float(np.min(finite)) if finite.size else math.nan


@dataclass(frozen=True)
class SimulationResult:
    """Everything recorded in one closed-loop run; row j is the control step at t_j.

    Attributes:
        scenario: the scenario that was run.
        nominal_only: whether the nominal input was applied unfiltered.
        times: (N,) control-step times t_j [s].
        states: (N, 3) true poses (x [m], y [m], θ [rad]) at t_j.
        nominal_inputs: (N, 2) u_nom = (v [m/s], ω [rad/s]) at t_j.
        inputs: (N, 2) applied inputs on [t_j, t_j + dt): the filtered command, or
            u_nom when ``nominal_only``.
        h: (N,) composite barrier h(p(t_j), t_j) measured by the filter from the last
            scan and the estimate (15) [m²]; h ≥ 0 means ‖p − m_i‖ ≥ d for every
            measured point m_i.
        clearance: (N,) true clearance World.distance(s) − r [m]; < 0 is a collision.
        statuses: (N,) filter status per step ("optimal", "relaxed", "unconstrained",
            "recovering" where h < 0, ...), or "nominal" when ``nominal_only``.
        filter_times: (N,) wall time of each filter call [s] (NaN when ``nominal_only``).
        switch_times: (K,) scan times τ_k [s].
        jump_values: (K,) h^k(p(τ_k)) right after each switch [m²].
        jump_admissible: (K,) whether each switch was admissible (h^k(p(τ_k)) ≥ 0).
        waypoint_times: times [s] at which waypoints were reached (empty for a
            custom controller).
        waypoints_reached: number of waypoints reached.
        waypoints_total: number of waypoints (0 for a custom controller).
        collided: whether the true clearance went below 0.
        wall_time: wall-clock duration of the run [s].
        invariance: report of :func:`hnbf.core.verify.hybrid_forward_invariance` for the
            filtered run, or None.
        stall: (N,) whether the run was stalled at t_j (:func:`stall_steps` with the
            scenario's ``sim.stall_window`` and ``sim.stall_progress``); all False for a
            custom controller, which has no waypoints to make progress towards.
        relaxed: (N,) whether the command of step j was a least-violation relaxation
            (:attr:`hnbf.core.filtering.FilterResult.relaxed`: status "relaxed", or
            "recovering" with a violated row); all False when ``nominal_only``.
    """

    scenario: Scenario
    nominal_only: bool
    times: FloatArray
    states: FloatArray
    nominal_inputs: FloatArray
    inputs: FloatArray
    h: FloatArray
    clearance: FloatArray
    statuses: tuple[str, ...]
    filter_times: FloatArray
    switch_times: FloatArray
    jump_values: FloatArray
    jump_admissible: np.ndarray[Any, np.dtype[np.bool_]]
    waypoint_times: tuple[float, ...]
    waypoints_reached: int
    waypoints_total: int
    collided: bool
    wall_time: float
    invariance: HybridInvarianceReport | None = field(default=None, compare=False)
    stall: np.ndarray[Any, np.dtype[np.bool_]] = field(
        default_factory=lambda: np.zeros(0, dtype=bool), compare=False
    )
    relaxed: np.ndarray[Any, np.dtype[np.bool_]] = field(
        default_factory=lambda: np.zeros(0, dtype=bool), compare=False
    )

    @property
    def steps(self) -> int:
        """Number of control steps recorded."""
        return int(self.times.shape[0])

    @property
    def final_time(self) -> float:
        """Time of the last recorded step [s]."""
        return float(self.times[-1]) if self.steps else 0.0

    @property
    def collision_time(self) -> float | None:
        """First time [s] with clearance < 0, or None."""
        hits = np.flatnonzero(self.clearance < 0.0)
        return float(self.times[hits[0]]) if hits.size else None

    @property
    def stalled(self) -> bool:
        """Whether the run stalled at any step (:func:`stall_steps`).

        A run can stall and get going again later (``waypoints_reached`` then says how far
        it got); :attr:`stalled_at_end` tells whether it was still stalled when it ended.
        """
        return bool(np.any(self.stall))

    @property
    def stalled_at_end(self) -> bool:
        """Whether the run was stalled at its last step."""
        return bool(self.stall.size and self.stall[-1])

    @property
    def stall_time(self) -> float | None:
        """The first time t_j at which the run was stalled [s], or None.

        It is the time the stall was detected: p had made less than
        ``sim.stall_progress`` of progress over [t_j − W, t_j], W = ``sim.stall_window``;
        the robot was already slow at the start of that window.
        """
        hits = np.flatnonzero(self.stall)
        return float(self.times[hits[0]]) if hits.size else None

    @property
    def stall_position(self) -> tuple[float, float] | None:
        """The robot's position (x [m], y [m]) at :attr:`stall_time`, or None."""
        hits = np.flatnonzero(self.stall)
        if not hits.size:
            return None
        x, y = self.states[hits[0], :2]
        return float(x), float(y)

    @property
    def min_h(self) -> float:
        """min_t h(p(t), t) over the recorded steps [m²] (Fig. 3)."""
        return _min_or_nan(self.h)

    @property
    def min_clearance(self) -> float:
        """Smallest true clearance [m]."""
        return _min_or_nan(self.clearance)

    @property
    def jump_violations(self) -> int:
        """Number of switches with h^k(p(τ_k)) < 0 (not admissible, Def. 2)."""
        return int(np.count_nonzero(~self.jump_admissible))

    @property
    def relaxed_steps(self) -> int:
        """Number of steps at which the QP was infeasible and relaxed (:attr:`relaxed`: with
        h ≥ 0 the status is "relaxed", with h < 0 "recovering")."""
        if self.relaxed.shape[0] == self.steps:
            return int(np.count_nonzero(self.relaxed))
        return sum(1 for s in self.statuses if s == "relaxed")

    @property
    def recovering_steps(self) -> int:
        """Number of steps with status "recovering": h < 0 at the call, the robot already
        outside the safe set its last scan measured (relaxed or not)."""
        return sum(1 for s in self.statuses if s == "recovering")

    def summary(self) -> dict[str, Any]:
        """Return the JSON-ready summary; its keys are exactly :data:`SUMMARY_KEYS`.

        ``filter_time_us`` holds the median, 99th percentile and maximum wall time of
        one filter call [µs] (None each when ``nominal_only``). ``stalled``,
        ``stall_time`` [s] and ``stall_position`` ((x, y) [m]) are :attr:`stalled`,
        :attr:`stall_time` and :attr:`stall_position` (None when the run never stalled).
        ``relaxed_steps`` counts the least-violation commands (:attr:`relaxed_steps`) and
        ``recovering_steps`` the steps with h < 0 (:attr:`recovering_steps`); a step can be
        in both.
        """
        position = self.stall_position
        return {
            "collided": bool(self.collided),
            "min_clearance": self.min_clearance,
            "min_h": self.min_h,
            "waypoints_reached": int(self.waypoints_reached),
            "waypoints_total": int(self.waypoints_total),
            "stalled": self.stalled,
            "stall_time": self.stall_time,
            "stall_position": None if position is None else list(position),
            "final_time": self.final_time,
            "steps": self.steps,
            "jump_violations": self.jump_violations,
            "relaxed_steps": self.relaxed_steps,
            "recovering_steps": self.recovering_steps,
            "filter_time_us": _percentiles_us(self.filter_times),
        }

    def write_summary(self, path: str | Path) -> Path:
        """Write :meth:`summary` as JSON to ``path``; return the path."""
        target = Path(path)
        summary = self.summary()
        # JSON has no NaN; an empty measurement is written as null.
        for key in ("min_clearance", "min_h"):
            if isinstance(summary[key], float) and not math.isfinite(summary[key]):
                summary[key] = None
        target.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        return target

    def write_csv(self, path: str | Path) -> Path:
        """Write one row per control step with the columns :data:`CSV_COLUMNS`; return the path."""
        target = Path(path)
        with target.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(CSV_COLUMNS)
            for j in range(self.steps):
                writer.writerow(
                    [
                        f"{self.times[j]:.6f}",
                        *(f"{value:.9g}" for value in self.states[j]),
                        *(f"{value:.9g}" for value in self.nominal_inputs[j]),
                        *(f"{value:.9g}" for value in self.inputs[j]),
                        f"{self.h[j]:.9g}",
                        f"{self.clearance[j]:.9g}",
                        self.statuses[j],
                        f"{self.filter_times[j] * 1e6:.3f}",
                    ]
                )
        return target


def build_lidar(scenario: Scenario) -> LidarModel:
    """The :class:`~hnbf.apps.sim.lidar.LidarModel` of ``scenario.lidar`` (360° field of view)."""
    config = scenario.lidar
    return LidarModel(
        beams=config.beams,
        range_min=config.range_min,
        range_max=config.range_max,
        noise_std=config.noise_std,
        dropout=config.dropout,
        period=config.period,
        seed=config.seed,
    )


def build_controller(scenario: Scenario) -> WaypointController:
    """The nominal controller of ``scenario.controller``, acting through p.

    A :class:`WaypointController`, or for ``type = "planner"`` a
    :class:`~hnbf.apps.sim.controllers.PlannerController` planned on the scenario's obstacles.

    Raises:
        ScenarioError: for ``type = "planner"`` with ``loop``.
    """
    config, robot = scenario.controller, scenario.robot
    if config.type == "planner":
        from hnbf.apps.sim.controllers import PlannerController

        if config.loop:
            raise ScenarioError(
                f'{scenario.source}: controller.loop: got true with type = "planner", '
                "expected false"
            )
        return PlannerController(
            config.waypoints,
            scenario.world(),
            robot.start,
            safe_distance=scenario.filter.safe_distance,
            robot_radius=robot.radius,
            gain=config.gain,
            threshold=config.threshold,
            nid_offset=robot.nid_offset,
            max_speed=robot.max_speed,
            max_turn_rate=robot.max_turn_rate,
        )
    return WaypointController(
        config.waypoints,
        gain=config.gain,
        threshold=config.threshold,
        loop=config.loop,
        nid_offset=robot.nid_offset,
        max_speed=robot.max_speed,
        max_turn_rate=robot.max_turn_rate,
    )


MAP_MARGIN = 1.0
"""Free space [m] the simulator's static map adds around the obstacles, start and waypoints."""


def build_map(scenario: Scenario) -> OccupancyGridBarrier | None:
    """The static map of ``scenario`` (``[filter] map``), or None without one.

    The world's static obstacles (not the moving ones) rasterised by
    :func:`~hnbf.apps.sim.grid_map.rasterise` at ``filter.map_resolution`` ρ over the box of
    the obstacles, the start and the waypoints, :data:`MAP_MARGIN` wider on each side, with
    d = ``filter.safe_distance``. Outside that box the world is free, and so is the map
    (``unknown="free"``): the simulator knows its whole world. With a control period the
    outside is occupied instead (``unknown="occupied"``: the sampled map row needs a curvature
    bound wherever the robot can go, and the free continuation beyond the map's band has a
    kink, :mod:`hnbf.robots.lidar_map`), so the map's edge, :data:`MAP_MARGIN` beyond the
    start, the waypoints and the obstacles, is a wall to the filter. h_map ≥ 0 keeps the NID
    point at least d − 0.78 ρ from every static obstacle.
    """
    config = scenario.filter
    if not config.map:
        return None
    from hnbf.apps.sim.grid_map import grid_barrier

    corners = [scenario.robot.start[:2], *scenario.controller.waypoints]
    boxes = [o.bounds() for o in scenario.obstacles]
    xs = [c[0] for c in corners] + [b[0] for b in boxes] + [b[2] for b in boxes]
    ys = [c[1] for c in corners] + [b[1] for b in boxes] + [b[3] for b in boxes]
    bounds = (
        min(xs) - MAP_MARGIN,
        min(ys) - MAP_MARGIN,
        max(xs) + MAP_MARGIN,
        max(ys) + MAP_MARGIN,
    )
    return grid_barrier(
        world_at(scenario.obstacles, (), 0.0), bounds, config.map_resolution,
        config.safe_distance, unknown="free" if scenario.control_period is None else "occupied",
    )  # fmt: skip


def build_filter(scenario: Scenario) -> LidarSafetyFilter:
    """The safety filter of Sec. V for ``scenario``: QP (14) with G = L⁻¹ = diag(1, l).

    ``robot.max_speed`` and ``robot.max_turn_rate``, when given, become the QP's
    input bounds, so the filtered command respects them without clipping. The control period
    is :attr:`Scenario.control_period` (by default ``sim.dt``, for which the loop holds each
    command) and the latency ``filter.latency``: the rows then keep h ≥ 0 over every held
    step, not only at the steps (:mod:`hnbf.core.sampled`). With ``[filter] map`` the filter
    has the static map of :func:`build_map` (:meth:`simulate` passes the true pose).

    Raises:
        ScenarioError: if the filter rejects a parameter (for example an unknown
            backend); the message names the scenario.
    """
    from hnbf.core.class_k import cubic
    from hnbf.robots.lidar import LidarSafetyFilter

    robot, config = scenario.robot, scenario.filter
    try:
        return LidarSafetyFilter(
            robot.nid_offset,
            config.safe_distance,
            gamma=config.gamma,
            alpha=cubic(config.gamma, config.recovery),
            eps=config.eps,
            weight=np.diag([1.0, robot.nid_offset]),
            input_bounds=robot.input_bounds,
            robot_radius=robot.radius,
            backend=config.backend,
            on_infeasible=config.on_infeasible,  # type: ignore[arg-type]
            history=None,  # every scan's mode, for the offline verification of the run
            control_period=scenario.control_period,
            latency=config.latency if scenario.control_period is not None else None,
            static_map=build_map(scenario),
        )
    except (HNBFError, LookupError, ValueError) as error:
        if isinstance(error, ScenarioError):
            raise
        raise ScenarioError(f"{scenario.source}: [filter]: {error}") from error


def simulate(
    scenario: Scenario,
    *,
    nominal_only: bool = False,
    controller: NominalControl | None = None,
    progress: ProgressCallback | None = None,
    obstacle_events: ObstacleEvents | None = None,
    use_velocities: bool | Literal["estimated"] | None = None,
) -> SimulationResult:
    """Run the closed loop of ``scenario``.

    Args:
        scenario: what to simulate.
        nominal_only: apply u_nom without the safety filter (the left image of
            Fig. 2); h is still measured by the filter, which only observes.
        controller: a nominal controller ``(state, t) -> u_nom`` to use instead of
            the scenario's waypoint controller; the run then ends at a collision or
            at ``sim.duration``.
        progress: called as ``progress(t, duration)`` after every step [s].
        obstacle_events: called as ``obstacle_events(t, state)`` at the start of every
            control step, before a due scan; the obstacles it returns join the world from
            that step on (the LIDAR sees them from the next scan, the clearance at once).
            An obstacle that appears inside d of p makes that scan an inadmissible jump
            (Def. 2), which the result counts in ``jump_violations``. The result's
            ``scenario`` lists only the original obstacles.
        use_velocities: give the filter the true velocity of every obstacle point
            (:func:`point_velocities`) with each scan, ``update_scan(..., velocities=...)``,
            and filter with ``filter_at(..., time=t)``; ``"estimated"`` the velocities
            estimated from the previous scan and odometry
            (:func:`~hnbf.robots.scan_velocity.estimate_point_velocities`, zero at the first
            scan); False is the paper's static treatment. None (the default) takes
            :attr:`Scenario.uses_velocities` (``[filter] use_velocities``, else True exactly
            when the scenario has moving obstacles).

    Moving obstacles (:attr:`Scenario.moving`) are where they are at each time: the LIDAR
    scans :meth:`Scenario.world_at` at the scan time, and the clearance (and so the
    collision check) of every step is measured against the true shapes at t_j.

    Returns:
        the recorded :class:`SimulationResult`.

    Raises:
        ScenarioError: if the filter rejects the scenario's parameters.
        InfeasibleError: if the QP is infeasible and ``filter.on_infeasible`` is "raise".
    """
    started = _time.perf_counter()
    static = scenario.world()
    moving = scenario.moving
    velocities: bool | str = (
        scenario.uses_velocities
        if use_velocities is None
        else ("estimated" if use_velocities == "estimated" else bool(use_velocities))
    )
    previous: tuple[FloatArray, FloatArray, float] | None = None  # for "estimated"
    world = static
    lidar = build_lidar(scenario)
    safety = build_filter(scenario)
    mapped = scenario.filter.map  # the true pose is the map pose (the map is the world's)
    waypoints: WaypointController | None = None
    nominal: NominalControl
    if controller is None:
        waypoints = build_controller(scenario)
        nominal = waypoints
    else:
        nominal = controller
    dt, duration, radius = scenario.sim.dt, scenario.sim.duration, scenario.robot.radius
    period = scenario.lidar.period
    n_max = math.floor(duration / dt + 1e-9) + 1

    times = np.empty(n_max)
    states = np.empty((n_max, 3))
    nominal_inputs = np.empty((n_max, 2))
    inputs = np.empty((n_max, 2))
    h_values = np.empty(n_max)
    clearance = np.empty(n_max)
    filter_times = np.full(n_max, np.nan)
    relaxed = np.zeros(n_max, dtype=bool)
    statuses: list[str] = []

    state = np.array(scenario.robot.start, dtype=np.float64)
    next_scan = 0.0
    collided = False
    # A scan is due when t_j reaches the next scan time; the tolerance absorbs j·dt rounding.
    due_tolerance = 1e-9 * max(dt, 1.0)
    steps = 0
    # Every switch is recorded with its admissibility (jump_violations), so the scans are
    # stored with warn=False: one JumpWarning per inadmissible scan would only repeat that,
    # and silencing it with warnings.catch_warnings would not be thread-safe.
    for j in range(n_max):
        t = j * dt
        if obstacle_events is not None:
            appeared = tuple(obstacle_events(t, state.copy()))
            if appeared:
                static = static.extended(appeared)
                logger.info("%d obstacle(s) appeared at t = %.3f s", len(appeared), t)
        world = world_at(static.obstacles, moving, t) if moving else static
        if t + due_tolerance >= next_scan:
            scan = lidar.scan(world, state, time=t)
            speeds = None
            if velocities == "estimated":
                points = scan.points()
                speeds = np.zeros_like(points)
                if previous is not None and t > previous[2]:
                    speeds = estimate_point_velocities(
                        previous[0], points, t - previous[2], previous_pose=previous[1],
                        current_pose=state,
                    ).velocities  # fmt: skip
                previous = (points, state.copy(), t)
            elif velocities:
                speeds = point_velocities(scan.points(), state, static.obstacles, moving, t)
            jump = safety.update_scan(scan, state, time=t, warn=False, velocities=speeds)
            if jump.admissible is False:
                logger.info("inadmissible switch at t = %.3f s: h = %.4g", t, jump.value)
            while next_scan <= t + due_tolerance:
                next_scan += period
        u_nom = _nominal_input(nominal, state, t)
        if nominal_only:
            u = u_nom
            h_values[j] = _measured_h(safety, state, t)
            statuses.append("nominal")
        else:
            call_start = _time.perf_counter()
            result = safety.filter_at(
                state, u_nom, time=t if velocities else None, map_pose=state if mapped else None
            )
            filter_times[j] = _time.perf_counter() - call_start
            u = result.u
            h_values[j] = result.h
            relaxed[j] = result.relaxed
            statuses.append(result.status)
        gap = world.distance(state[:2]) - radius
        times[j] = t
        states[j] = state
        nominal_inputs[j] = u_nom
        inputs[j] = u
        clearance[j] = gap
        steps = j + 1
        if progress is not None:
            progress(t, duration)
        if gap < 0.0:
            collided = True
            logger.info("collision at t = %.3f s (clearance %.4f m)", t, gap)
            break
        if waypoints is not None and waypoints.done:
            break
        if j + 1 < n_max:
            state = integrate_unicycle(state, u, dt)

    jumps = safety.jumps
    switch_times = np.array([jump.time for jump in jumps], dtype=np.float64)
    jump_values = np.array(
        [math.nan if jump.value is None else jump.value for jump in jumps], dtype=np.float64
    )
    jump_admissible = np.array([jump.admissible is not False for jump in jumps], dtype=bool)
    invariance = None
    if not nominal_only:
        invariance = _invariance_report(times[:steps], states[:steps], safety)
    stall = np.zeros(steps, dtype=bool)
    if waypoints is not None:
        stall = scenario_stall_steps(scenario, waypoints, times[:steps], states[:steps])

    return SimulationResult(
        scenario=scenario,
        nominal_only=nominal_only,
        times=times[:steps].copy(),
        states=states[:steps].copy(),
        nominal_inputs=nominal_inputs[:steps].copy(),
        inputs=inputs[:steps].copy(),
        h=h_values[:steps].copy(),
        clearance=clearance[:steps].copy(),
        statuses=tuple(statuses),
        filter_times=filter_times[:steps].copy(),
        switch_times=switch_times,
        jump_values=jump_values,
        jump_admissible=jump_admissible,
        waypoint_times=waypoints.goal_times if waypoints is not None else (),
        waypoints_reached=waypoints.goals_reached if waypoints is not None else 0,
        waypoints_total=len(scenario.controller.waypoints) if waypoints is not None else 0,
        collided=collided,
        wall_time=_time.perf_counter() - started,
        invariance=invariance,
        stall=stall,
        relaxed=relaxed[:steps].copy(),
    )


def point_velocities(
    points: ArrayLike,
    pose: ArrayLike,
    static: Sequence[Obstacle],
    moving: Sequence[Motion],
    t: float,
) -> FloatArray:
    """The true velocity of each scanned point, in the robot frame at the scan.

    Each point is put in the world frame and given to the obstacle whose surface is
    nearest to it (smallest absolute signed distance, :meth:`World.distances` of each
    shape at t): a static obstacle gives 0, a moving one its velocity
    :meth:`Motion.velocity` at t, turned into the robot frame by R(θ)ᵀ.

    Args:
        points: (N, 2) robot-frame points [m] (``LaserScan.points()``).
        pose: robot pose (x [m], y [m], θ [rad]) at the scan.
        static: the static obstacles.
        moving: the moving obstacles.
        t: the scan time [s].

    Returns:
        (N, 2) velocities [m/s] in the robot frame.
    """
    z = as_matrix(points, "points", (None, 2))
    x, y, theta = as_vector(pose, "pose", dim=3)
    result = np.zeros_like(z)
    if not moving or z.shape[0] == 0:
        return result
    cos, sin = math.cos(theta), math.sin(theta)
    world = np.column_stack((x + cos * z[:, 0] - sin * z[:, 1], y + sin * z[:, 0] + cos * z[:, 1]))
    shapes: list[Obstacle] = [*static, *(m.at(t) for m in moving)]
    gaps = np.vstack([np.abs(World((shape,)).distances(world)) for shape in shapes])
    nearest = np.argmin(gaps, axis=0) - len(static)
    for k, motion in enumerate(moving):
        vx, vy = motion.velocity(t).tolist()
        rows = nearest == k
        result[rows, 0] = cos * vx + sin * vy
        result[rows, 1] = -sin * vx + cos * vy
    return result


def scenario_stall_steps(
    scenario: Scenario, controller: WaypointController, times: ArrayLike, states: ArrayLike
) -> np.ndarray[Any, np.dtype[np.bool_]]:
    """:func:`stall_steps` of a run of ``scenario`` driven by ``controller``.

    Args:
        scenario: gives l, ``sim.stall_window``, ``sim.stall_progress`` and ``loop``.
        controller: the run's waypoint controller (its waypoints and switch times).
        times: (N,) step times [s].
        states: (N, 3) poses (x [m], y [m], θ [rad]).
    """
    return stall_steps(
        times,
        states,
        controller.waypoints,
        controller.switch_times,
        nid_offset=scenario.robot.nid_offset,
        window=scenario.sim.stall_window,
        progress=scenario.sim.stall_progress,
        loop=scenario.controller.loop,
    )


def stall_steps(
    times: ArrayLike,
    states: ArrayLike,
    waypoints: ArrayLike,
    switch_times: Sequence[float],
    *,
    nid_offset: float,
    window: float,
    progress: float,
    loop: bool = False,
) -> np.ndarray[Any, np.dtype[np.bool_]]:
    """Whether the robot is stalled at each recorded step t_j.

    Progress is how much closer the NID point p = s + l R(θ) e1 has come to the waypoint
    it is heading for, the point the waypoint controller drives and the one its switching
    threshold is checked on. With e(t) = ‖p(t) − z‖ and b(t) = min over s ≤ t of e(s),
    the closest p has been to z since z became the target, the run is stalled at t_j when

        t_j − t_z ≥ W   and   b(t_j − W) − b(t_j) < δ,

    t_z being the step at which z became the target: over the last W seconds p got less
    than δ closer to z than it had ever been. The distance travelled would not do: a robot
    that circles or rocks back and forth in front of an obstacle travels but is stuck, and
    the best distance b only falls when p gets closer than ever before. The window starts
    afresh at each waypoint, and no step after the last one (waypoints done) is stalled.

    Args:
        times: (N,) step times t_j [s], increasing.
        states: (N, 3) poses (x [m], y [m], θ [rad]) at t_j.
        waypoints: (n, 2) waypoints z_1 … z_n [m] in the order visited.
        switch_times: times [s] at which the controller moved on to the next waypoint
            (:attr:`~hnbf.apps.sim.controllers.WaypointController.switch_times`); the step at a
            switch time already heads for the next one.
        nid_offset: l [m].
        window: W [s], > 0.
        progress: δ [m], > 0.
        loop: whether the waypoints repeat after z_n.

    Returns:
        (N,) booleans.
    """
    t = as_vector(times, "times")
    pose = as_matrix(states, "states", (t.size, 3))
    points = as_matrix(waypoints, "waypoints", (None, 2))
    window = as_scalar(window, "window", positive=True)
    progress = as_scalar(progress, "progress", positive=True)
    stalled = np.zeros(t.size, dtype=bool)
    n = points.shape[0]
    if t.size == 0 or n == 0:
        return stalled
    p = pose[:, :2] + nid_offset * np.column_stack((np.cos(pose[:, 2]), np.sin(pose[:, 2])))
    switched = np.searchsorted(np.asarray(switch_times, dtype=np.float64), t, side="right")
    # Each run of steps with the same count of switches heads for the same waypoint.
    starts = np.flatnonzero(np.diff(switched, prepend=-1))
    ends = np.append(starts[1:], t.size)
    tolerance = 1e-9 * max(window, 1.0)
    for start, end in zip(starts, ends, strict=True):
        count = int(switched[start])
        if count >= n and not loop:
            break  # the last waypoint is reached: nothing remains to make progress to
        best = np.minimum.accumulate(np.hypot(*(p[start:end] - points[count % n]).T))
        local = t[start:end]
        # Index of the latest step at or before t_j − W, within this waypoint's steps.
        back = np.searchsorted(local, local - window + tolerance, side="right") - 1
        old = local - local[0] >= window - tolerance
        stalled[start:end] = old & (best[np.maximum(back, 0)] - best < progress)
    return stalled


def _nominal_input(nominal: NominalControl, state: FloatArray, t: float) -> FloatArray:
    try:
        return as_vector(nominal(state.copy(), t), "u_nom", dim=2)
    except (DimensionError, InvalidParameterError) as error:
        raise type(error)(
            f"nominal controller at t = {t:.3f} s: {error}; it must return a finite "
            "(v [m/s], ω [rad/s])"
        ) from error


def _measured_h(safety: LidarSafetyFilter, state: FloatArray, t: float) -> float:
    """h(p(t), t) from the latest scan, as the filter would measure it, without solving the QP."""
    barrier = safety.hybrid_barrier
    if barrier is None:  # pragma: no cover - a scan is always taken at t_0
        return math.nan
    return barrier.value(state, t)


def _invariance_report(
    times: FloatArray, states: FloatArray, safety: LidarSafetyFilter
) -> HybridInvarianceReport | None:
    """Check Def. 2 on the recorded run with :func:`hnbf.core.verify.hybrid_forward_invariance`."""
    from hnbf.core.verify import hybrid_forward_invariance

    barrier = safety.hybrid_barrier
    if barrier is None or times.shape[0] == 0:  # pragma: no cover - a scan is taken at t_0
        return None
    return hybrid_forward_invariance(times, states, barrier)
