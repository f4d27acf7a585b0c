"""Closed-loop simulation of N LIDAR unicycles under :class:`hnbf.MultiRobotFilter`.

The loop is the single-robot one (:mod:`hnbf.apps.sim.simulate`) run for every robot at once,
with one filter call per step for the whole fleet:

* every robot has its own simulated LIDAR (:func:`~hnbf.apps.sim.simulate.build_lidar`, seed
  ``lidar.seed + k``), which scans the obstacles, every ``lidar.period``: the static ones,
  and the moving ones (:attr:`MultiScenario.moving`) where they are at the scan time
  (:meth:`MultiScenario.world_at`); the measured points, put in the world frame with the
  pose at the scan (the estimate (15) with exact odometry), are that robot's obstacle
  barrier until its next scan;
* by default each scan's point velocities are estimated from the robot's previous scan and
  odometry (``use_velocities = true``: the true ones), the stored points move with them and
  :meth:`hnbf.MultiRobotFilter.filter` gets them as ``velocities=``. With
  ``use_velocities = false`` moving obstacles are **quasi-static**: the filter gets
  points but no point velocities, so a scan's points stay where they were at the scan τ_k
  until the next one (the paper's static treatment, ∂h/∂t = 0), and ``summary()`` says
  ``"moving_obstacles": "quasi-static"``. Sampled-data reasoning: a surface moving at
  speed ≤ v is at most v (t − τ_k) ≤ v T_s from its scanned points (T_s =
  ``lidar.period``), and ‖s_i − m‖ ≥ ‖p_i − m‖ − l; so after an admissible scan
  (h_i(τ_k) ≥ 0), while the filter keeps ‖p_i − m̂‖ ≥ d for the scanned points m̂, the
  body keeps ‖s_i − m(t)‖ ≥ d − l − v T_s ≥ r_i whenever v T_s ≤ d − r_i − l. That is one
  scan interval: a robot held at the boundary of an obstacle that keeps closing in sees each
  new scan as an inadmissible jump (h_i < 0, in ``h`` and ``min_h``): the distance drops by
  up to v T_s, so h by up to 2 d v T_s [m²]; α(h) = γh³ pushes it back only weakly, and over
  n such scans the margin needed is n v T_s; nothing is guaranteed against an obstacle
  faster than the robot can get out of its way (for the NID point, l ω_max sideways). The
  single-robot filter's point velocities (``[filter] use_velocities``) are the exact
  treatment;
* the other robots are not in the scans: the pairwise barriers
  h_ij = ‖p_i − p_j‖² − d_ij² come from the robots' known positions, exchanged at every
  control step (perfect communication). A scanned robot body would be a stale moving
  obstacle between scans, an inadmissible jump each time it came closer, and would
  duplicate the exact pairwise constraint;
* every robot follows its own :class:`~hnbf.apps.sim.controllers.WaypointController`
  (:func:`~hnbf.apps.sim.simulate.build_controller`), and a robot that has reached its last
  waypoint holds u_nom = 0 but is still filtered (it gets out of the way when pushed);
* the plant of each robot is integrated exactly over ``dt`` (ZOH).

Collisions: robot i collides with an obstacle when World.distance(s_i) < r_i, with every
moving obstacle where it is at t_j (a collision with it is an obstacle collision), and
robots i and j collide when ‖s_i − s_j‖ < r_i + r_j. A collided robot halts where it is
(u = 0 from then on) and the others go on. The run ends when every robot is done or has
collided, or at ``sim.duration``.

Stalls are checked per robot with :func:`~hnbf.apps.sim.simulate.stall_steps`, the
single-robot rule. A deadlock (robots blocking each other for good) is a stall of each
robot involved, and the summary says ``deadlock`` when every robot that is neither done
nor collided is stalled at the end.
"""

from __future__ import annotations

import csv
import json
import math
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.apps.sim.multi_scenario import MultiScenario
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.simulate import (
    _min_or_nan,
    _percentiles_us,
    build_controller,
    build_lidar,
    scenario_stall_steps,
)
from hnbf.apps.sim.world import Circle, Motion, Obstacle, World
from hnbf.errors import HNBFError, ScenarioError

if TYPE_CHECKING:
    from hnbf.robots.multi_robot import MultiRobotFilter, MultiRobotResult

__all__ = [
    "MOVING_TREATMENT",
    "MOVING_TREATMENTS",
    "MULTI_CSV_COLUMNS",
    "MULTI_MOVING_KEYS",
    "MULTI_ROBOT_KEYS",
    "MULTI_TOTAL_KEYS",
    "MultiSimulationResult",
    "build_fleet_filter",
    "simulate_multi",
    "world_points",
]

BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

ProgressCallback = Callable[[float, float], None]
"""Called as ``progress(t, duration)`` after every control step [s]."""

MULTI_TOTAL_KEYS = (
    "robots",
    "mode",
    "collisions_obstacle",
    "collisions_robot",
    "min_pairwise_distance",
    "min_clearance",
    "min_h",
    "waypoints_reached",
    "waypoints_total",
    "stalled",
    "stalled_at_end",
    "deadlock",
    "final_time",
    "steps",
    "relaxed_steps",
    "recovering_steps",
    "filter_time_us",
    "wall_time",
    "moving_obstacles",
)
"""The keys of ``summary()["total"]``, in order."""

MOVING_TREATMENT = "quasi-static"
"""``summary()["total"]["moving_obstacles"]`` with ``use_velocities = false``: the filter sees
each scan's points where they were at the scan (no point velocities; module docstring)."""

MOVING_TREATMENTS = {"estimated": "estimated velocities", True: "true velocities"}
"""``summary()["total"]["moving_obstacles"]`` for the other ``use_velocities``: the points
move with their velocity since the scan and the rows carry ∂h/∂t."""

MULTI_MOVING_KEYS = ("obstacle", "kind", "start", "end", "min_clearance", "robots_hit")
"""The keys of each entry of ``summary()["moving"]`` (one per moving obstacle), in order."""

MULTI_ROBOT_KEYS = (
    "robot",
    "collided_obstacle",
    "collided_robot",
    "collided_with",
    "collision_time",
    "min_clearance",
    "min_pairwise_distance",
    "nearest_robot",
    "min_h",
    "waypoints_reached",
    "waypoints_total",
    "stalled",
    "stall_time",
    "stall_position",
    "stalled_at_end",
    "relaxed_steps",
    "recovering_steps",
)
"""The keys of each entry of ``summary()["per_robot"]``, in order."""

MULTI_CSV_COLUMNS = (
    "time",
    "robot",
    "x",
    "y",
    "theta",
    "v_nom",
    "omega_nom",
    "v",
    "omega",
    "h",
    "clearance",
    "nearest_distance",
    "status",
)
"""The columns of :meth:`MultiSimulationResult.write_csv` (one row per step and robot)."""


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class MultiSimulationResult:
    """Everything recorded in one multi-robot run; index [j, i] is step t_j, robot i.

    Attributes:
        scenario: the scenario that was run.
        times: (T,) control-step times t_j [s].
        states: (T, N, 3) true poses (x [m], y [m], θ [rad]).
        nominal_inputs: (T, N, 2) u_nom = (v [m/s], ω [rad/s]).
        inputs: (T, N, 2) applied (filtered) inputs on [t_j, t_j + dt).
        h: (T, N) each robot's composite barrier h_i [m²] as the filter measured it
            (its scanned points and its pairwise barriers).
        clearance: (T, N) true clearance from the obstacles World.distance(s_i) − r_i [m].
        nearest: (T, N) centre distance ‖s_i − s_j‖ to the nearest other robot [m]
            (inf for a single robot).
        nearest_robot: (T, N) index of that robot (−1 for a single robot).
        statuses: (T, N) filter status per step and robot.
        filter_times: (T,) wall time of each fleet filter call [s].
        almost_active_pairs: per step, the robot pairs (i, j), i < j, whose pairwise
            barrier was almost active.
        collision_obstacle: (N,) step index of robot i's first obstacle collision, −1 if none.
        collision_robot: (N,) step index of robot i's first robot collision, −1 if none.
        collided_with: per robot, the robots it collided with.
        waypoint_times: per robot, the times [s] its waypoints were reached.
        stall: (T, N) whether robot i was stalled at t_j (:func:`stall_steps`).
        switch_times: per robot, its scan times τ_k [s].
        scan_points: per robot and scan, the measured points [m] in the world frame when
            recorded (``record_scans``), else None.
        scan_origins: per robot, (K, 2) sensor positions [m] at its scans.
        wall_time: wall-clock duration of the run [s].
        obstacle_positions: (T, M, 2) reference point [m] of each moving obstacle at t_j
            (a circle's centre, a polygon's vertex mean; :attr:`MultiScenario.moving`
            order).
        moving_clearance: (T, N, M) clearance of robot i's body from moving obstacle k at
            t_j [m] (< 0 is a collision, counted in ``collision_obstacle``).
    """

    scenario: MultiScenario
    times: FloatArray
    states: FloatArray
    nominal_inputs: FloatArray
    inputs: FloatArray
    h: FloatArray
    clearance: FloatArray
    nearest: FloatArray
    nearest_robot: np.ndarray[Any, np.dtype[np.int64]]
    statuses: np.ndarray[Any, np.dtype[np.str_]]
    filter_times: FloatArray
    almost_active_pairs: tuple[tuple[tuple[int, int], ...], ...]
    collision_obstacle: np.ndarray[Any, np.dtype[np.int64]]
    collision_robot: np.ndarray[Any, np.dtype[np.int64]]
    collided_with: tuple[tuple[int, ...], ...]
    waypoint_times: tuple[tuple[float, ...], ...]
    stall: BoolArray
    switch_times: tuple[FloatArray, ...]
    scan_points: tuple[tuple[FloatArray, ...], ...] | None
    scan_origins: tuple[FloatArray, ...]
    wall_time: float = field(compare=False, default=0.0)
    obstacle_positions: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 2)))
    moving_clearance: FloatArray = field(default_factory=lambda: np.zeros((0, 0, 0)))

    @property
    def steps(self) -> int:
        """Number of control steps T."""
        return int(self.times.shape[0])

    @property
    def n_robots(self) -> int:
        """Number of robots N."""
        return self.scenario.n_robots

    @property
    def final_time(self) -> float:
        """Time of the last recorded step [s]."""
        return float(self.times[-1]) if self.steps else 0.0

    @property
    def collided(self) -> BoolArray:
        """(N,) whether robot i collided with an obstacle or a robot."""
        hit: BoolArray = (self.collision_obstacle >= 0) | (self.collision_robot >= 0)
        return hit

    @property
    def any_collision(self) -> bool:
        """Whether any robot collided."""
        return bool(self.collided.any())

    @property
    def waypoints_reached(self) -> tuple[int, ...]:
        """Per robot, the number of waypoints reached."""
        return tuple(len(times) for times in self.waypoint_times)

    @property
    def min_pairwise_distance(self) -> float:
        """min over t and pairs of the centre distance ‖s_i − s_j‖ [m] (inf for N = 1)."""
        return float(self.nearest.min()) if self.steps else math.inf

    @property
    def stalled_at_end(self) -> BoolArray:
        """(N,) whether robot i was stalled at the last step."""
        if not self.steps:
            return np.zeros(self.n_robots, dtype=bool)
        last: BoolArray = self.stall[-1].copy()
        return last

    @property
    def deadlock(self) -> bool:
        """Whether every robot still under way (not done, not collided) is stalled at the end.

        The run would then not finish however long it went on: the robots block one another,
        or one is caught at an obstacle (a local minimum of its nominal controller).
        """
        totals = [len(r.controller.waypoints) for r in self.scenario.robots]
        going = [
            i
            for i in range(self.n_robots)
            if self.waypoints_reached[i] < totals[i] and not self.collided[i]
        ]
        return bool(going) and all(self.stalled_at_end[i] for i in going)

    def robot_summary(self, i: int) -> dict[str, Any]:
        """The summary of robot i; its keys are exactly :data:`MULTI_ROBOT_KEYS`."""
        stall = np.flatnonzero(self.stall[:, i])
        hits = [k for k in (self.collision_obstacle[i], self.collision_robot[i]) if k >= 0]
        nearest = int(np.argmin(self.nearest[:, i])) if self.steps else 0
        position = None
        if stall.size:
            position = [float(v) for v in self.states[stall[0], i, :2]]
        return {
            "robot": i,
            "collided_obstacle": bool(self.collision_obstacle[i] >= 0),
            "collided_robot": bool(self.collision_robot[i] >= 0),
            "collided_with": list(self.collided_with[i]),
            "collision_time": float(self.times[min(hits)]) if hits else None,
            "min_clearance": _finite_or_none(_min_or_nan(self.clearance[:, i])),
            "min_pairwise_distance": _finite_or_none(float(self.nearest[nearest, i]))
            if self.steps
            else None,
            "nearest_robot": int(self.nearest_robot[nearest, i]) if self.steps else -1,
            "min_h": _finite_or_none(_min_or_nan(self.h[:, i])),
            "waypoints_reached": self.waypoints_reached[i],
            "waypoints_total": len(self.scenario.robots[i].controller.waypoints),
            "stalled": bool(stall.size),
            "stall_time": float(self.times[stall[0]]) if stall.size else None,
            "stall_position": position,
            "stalled_at_end": bool(self.stalled_at_end[i]),
            "relaxed_steps": int(np.count_nonzero(self.statuses[:, i] == "relaxed")),
            "recovering_steps": int(np.count_nonzero(self.statuses[:, i] == "recovering")),
        }

    def moving_summary(self, k: int) -> dict[str, Any]:
        """The summary of moving obstacle k; its keys are exactly :data:`MULTI_MOVING_KEYS`.

        ``start`` and ``end`` are its reference point [m] at the first and last step,
        ``min_clearance`` the least body clearance of any robot from it [m], and
        ``robots_hit`` the robots whose body overlapped it.
        """
        motion = self.scenario.moving[k]
        clearance = self.moving_clearance[:, :, k]
        track = self.obstacle_positions[:, k]
        return {
            "obstacle": k,
            "kind": "circle" if isinstance(motion.shape, Circle) else "polygon",
            "start": [float(v) for v in track[0]] if self.steps else None,
            "end": [float(v) for v in track[-1]] if self.steps else None,
            "min_clearance": _finite_or_none(_min_or_nan(clearance.reshape(-1))),
            "robots_hit": [int(i) for i in np.flatnonzero((clearance < 0.0).any(axis=0))],
        }

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary: ``{"total": {...}, "per_robot": [...], "moving": [...]}``.

        ``total`` has the keys :data:`MULTI_TOTAL_KEYS`: ``collisions_obstacle`` (robots
        that hit an obstacle), ``collisions_robot`` (pairs of robots that touched),
        ``min_pairwise_distance`` (least centre distance ‖s_i − s_j‖ [m]; bodies touch
        below r_i + r_j), ``min_clearance`` [m] and ``min_h`` [m²] over robots and time,
        the waypoint counts, ``stalled`` and ``stalled_at_end`` (robot counts),
        ``deadlock``, ``relaxed_steps`` (robot-steps with status "relaxed") and
        ``recovering_steps`` (robot-steps with status "recovering": h_i < 0, the robot
        outside its safe set, relaxed or not), the filter time per step of the whole fleet
        [µs], and
        ``moving_obstacles``: how moving obstacles are treated when the scenario has any
        (:data:`MOVING_TREATMENTS`, :data:`MOVING_TREATMENT`), else None. Each
        ``per_robot`` entry has the keys
        :data:`MULTI_ROBOT_KEYS` (a collision with a moving obstacle is an obstacle
        collision), each ``moving`` entry :data:`MULTI_MOVING_KEYS`
        (:meth:`moving_summary`). Non-finite values are None (JSON has no inf).
        """
        per_robot = [self.robot_summary(i) for i in range(self.n_robots)]
        pairs = {
            (min(i, j), max(i, j)) for i in range(self.n_robots) for j in self.collided_with[i]
        }
        total = {
            "robots": self.n_robots,
            "mode": self.scenario.mode,
            "collisions_obstacle": int(np.count_nonzero(self.collision_obstacle >= 0)),
            "collisions_robot": len(pairs),
            "min_pairwise_distance": _finite_or_none(self.min_pairwise_distance),
            "min_clearance": _finite_or_none(_min_or_nan(self.clearance.reshape(-1))),
            "min_h": _finite_or_none(_min_or_nan(self.h.reshape(-1))),
            "waypoints_reached": sum(r["waypoints_reached"] for r in per_robot),
            "waypoints_total": sum(r["waypoints_total"] for r in per_robot),
            "stalled": sum(r["stalled"] for r in per_robot),
            "stalled_at_end": sum(r["stalled_at_end"] for r in per_robot),
            "deadlock": self.deadlock,
            "final_time": self.final_time,
            "steps": self.steps,
            "relaxed_steps": int(np.count_nonzero(self.statuses == "relaxed")),
            "recovering_steps": int(np.count_nonzero(self.statuses == "recovering")),
            "filter_time_us": _percentiles_us(self.filter_times),
            "wall_time": self.wall_time,
            "moving_obstacles": (
                MOVING_TREATMENTS.get(self.scenario.robots[0].uses_velocities, MOVING_TREATMENT)
                if self.scenario.moving
                else None
            ),
        }
        moving = [self.moving_summary(k) for k in range(len(self.scenario.moving))]
        return {"total": total, "per_robot": per_robot, "moving": moving}

    def write_summary(self, path: str | Path) -> Path:
        """Write :meth:`summary` as JSON to ``path``; return the path."""
        target = Path(path)
        target.write_text(json.dumps(self.summary(), indent=2) + "\n", encoding="utf-8")
        return target

    def write_csv(self, path: str | Path, *, every: int = 1) -> Path:
        """Write one row per step and robot, columns :data:`MULTI_CSV_COLUMNS`.

        Args:
            path: the output file.
            every: write every ``every``-th step only (the last step is always written).
        """
        target = Path(path)
        rows = list(range(0, self.steps, max(1, every)))
        if self.steps and rows[-1] != self.steps - 1:
            rows.append(self.steps - 1)
        with target.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(MULTI_CSV_COLUMNS)
            for j in rows:
                for i in range(self.n_robots):
                    writer.writerow(
                        [
                            f"{self.times[j]:.6f}",
                            i,
                            *(f"{v:.9g}" for v in self.states[j, i]),
                            *(f"{v:.9g}" for v in self.nominal_inputs[j, i]),
                            *(f"{v:.9g}" for v in self.inputs[j, i]),
                            f"{self.h[j, i]:.9g}",
                            f"{self.clearance[j, i]:.9g}",
                            f"{self.nearest[j, i]:.9g}",
                            self.statuses[j, i],
                        ]
                    )
        return target


def build_fleet_filter(scenario: MultiScenario) -> MultiRobotFilter:
    """The :class:`hnbf.MultiRobotFilter` of ``scenario``: unicycles, its mode, d_ij and d.

    The obstacle barriers use ``filter.safe_distance`` d, γ, ε, ``filter.backend`` and
    ``filter.on_infeasible``; the pairwise ones ``fleet.pair_distance`` d_ij. The control
    period is ``[filter] control_period`` (by default ``sim.dt``, for which the loop holds
    every command; ``"none"`` for the continuous-time filter) and the latency
    ``filter.latency``, as in the single-robot simulator
    (:attr:`~hnbf.apps.sim.scenario.Scenario.control_period`). No positions
    are communicated (:meth:`~hnbf.MultiRobotFilter.communicate` is not called): every
    filter call sees the current poses of all robots, perfect communication at the
    control rate.

    Raises:
        ScenarioError: if the filter rejects a parameter; the message names the scenario.
    """
    from hnbf.core.class_k import cubic
    from hnbf.robots.multi_robot import MultiRobotFilter

    first = scenario.robots[0]
    try:
        return MultiRobotFilter(
            scenario.n_robots,
            dynamics="unicycle",
            nid_offset=scenario.nid_offset,
            safe_distance=first.filter.safe_distance,
            pair_distance=scenario.pair_distance,
            gamma=first.filter.gamma,
            alpha=cubic(first.filter.gamma, first.filter.recovery),
            eps=first.filter.eps,
            input_bounds=first.robot.input_bounds,
            mode=scenario.mode,  # type: ignore[arg-type]
            backend=first.filter.backend,
            on_infeasible=first.filter.on_infeasible,  # type: ignore[arg-type]
            control_period=first.control_period,
            latency=first.filter.latency if first.control_period is not None else None,
        )
    except (HNBFError, LookupError, ValueError) as error:
        if isinstance(error, ScenarioError):
            raise
        raise ScenarioError(f"{scenario.source}: [fleet]/[filter]: {error}") from error


def world_points(scan: Any, pose: FloatArray) -> FloatArray:
    """The scan's obstacle points [m] in the world frame, the LIDAR at the pose (x, y, θ)."""
    local = np.asarray(scan.points(), dtype=np.float64).reshape(-1, 2)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    rotation = np.array([[c, -s], [s, c]])
    world: FloatArray = local @ rotation.T + pose[:2]
    return world


def _scan_velocities(
    mode: bool | str,
    scan: Any,
    pose: FloatArray,
    t: float,
    previous: tuple[FloatArray, FloatArray, float] | None,
    static: Sequence[Obstacle],
    moving: Sequence[Motion],
) -> tuple[FloatArray, tuple[FloatArray, FloatArray, float]]:
    """The world-frame velocity [m/s] of each point of a robot's new scan, and what the
    next scan's estimate needs: ``"estimated"`` from the previous scan and the pose as
    odometry (:func:`~hnbf.robots.scan_velocity.estimate_point_velocities`, 0 at the first
    scan), True the true velocities (:func:`~hnbf.apps.sim.simulate.point_velocities`)."""
    from hnbf.apps.sim.simulate import point_velocities
    from hnbf.robots.scan_velocity import estimate_point_velocities

    local = np.asarray(scan.points(), dtype=np.float64).reshape(-1, 2)
    if mode == "estimated":
        robot_frame = np.zeros_like(local)
        if previous is not None and t > previous[2]:
            robot_frame = estimate_point_velocities(
                previous[0], local, t - previous[2], previous_pose=previous[1], current_pose=pose
            ).velocities
    else:
        robot_frame = point_velocities(local, pose, static, moving, t)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    world: FloatArray = robot_frame @ np.array([[c, -s], [s, c]]).T
    return world, (local, pose.copy(), t)


def _robot_frame(points: FloatArray, pose: FloatArray) -> FloatArray:
    """World-frame points [m] in the frame of the robot at pose (x, y, θ): R(−θ)(m − s)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    local: FloatArray = (points - pose[:2]) @ np.array([[c, -s], [s, c]])
    return local


def _nearest(centres: FloatArray) -> tuple[FloatArray, np.ndarray[Any, np.dtype[np.int64]]]:
    """Per robot, the centre distance to the nearest other robot and its index."""
    n = centres.shape[0]
    if n < 2:
        return np.full(n, np.inf), np.full(n, -1, dtype=np.int64)
    gaps = np.hypot(*(centres[:, None, :] - centres[None, :, :]).transpose(2, 0, 1))
    gaps[np.diag_indices(n)] = np.inf
    index = np.argmin(gaps, axis=1).astype(np.int64)
    return gaps[np.arange(n), index], index


def simulate_multi(
    scenario: MultiScenario,
    *,
    progress: ProgressCallback | None = None,
    record_scans: bool = False,
) -> MultiSimulationResult:
    """Run the closed loop of a multi-robot scenario (module docstring).

    Args:
        scenario: what to simulate.
        progress: called as ``progress(t, duration)`` after every step [s].
        record_scans: keep every scan's points (world frame) for the animation.

    Returns:
        the recorded :class:`MultiSimulationResult`.

    Raises:
        ScenarioError: if the filter rejects the scenario's parameters.
    """
    started = _time.perf_counter()
    robots = scenario.robots
    n = len(robots)
    moving = scenario.moving
    m = len(moving)
    world = static = World(scenario.obstacles)
    lidars = [build_lidar(robot) for robot in robots]
    controllers = [build_controller(robot) for robot in robots]
    safety = build_fleet_filter(scenario)
    radii = np.array([robot.robot.radius for robot in robots])
    dt, duration = scenario.sim.dt, scenario.sim.duration
    period = scenario.lidar.period
    n_max = math.floor(duration / dt + 1e-9) + 1

    times = np.empty(n_max)
    states = np.empty((n_max, n, 3))
    nominal_inputs = np.empty((n_max, n, 2))
    inputs = np.empty((n_max, n, 2))
    h_values = np.empty((n_max, n))
    clearance = np.empty((n_max, n))
    nearest = np.empty((n_max, n))
    nearest_robot = np.empty((n_max, n), dtype=np.int64)
    statuses = np.empty((n_max, n), dtype=object)
    filter_times = np.empty(n_max)
    obstacle_positions = np.empty((n_max, m, 2))
    moving_clearance = np.empty((n_max, n, m))
    pairs_log: list[tuple[tuple[int, int], ...]] = []
    hit_obstacle = np.full(n, -1, dtype=np.int64)
    hit_robot = np.full(n, -1, dtype=np.int64)
    collided_with: list[set[int]] = [set() for _ in range(n)]
    switch_times: list[list[float]] = [[] for _ in range(n)]
    origins: list[list[FloatArray]] = [[] for _ in range(n)]
    recorded: list[list[FloatArray]] = [[] for _ in range(n)]

    state = np.array([robot.robot.start for robot in robots], dtype=np.float64)
    points: list[FloatArray] = [np.zeros((0, 2)) for _ in range(n)]
    # Per robot, the world-frame velocity of each scanned point [m/s] and the scan time.
    mode = robots[0].uses_velocities
    speeds: list[FloatArray] = [np.zeros((0, 2)) for _ in range(n)]
    scanned = np.zeros(n)
    previous: list[tuple[FloatArray, FloatArray, float] | None] = [None] * n
    next_scan = 0.0
    due_tolerance = 1e-9 * max(dt, 1.0)
    steps = 0
    for j in range(n_max):
        t = j * dt
        if moving:
            shapes = [motion.at(t) for motion in moving]
            world = static.extended(shapes)
            for k, (motion, shape) in enumerate(zip(moving, shapes, strict=True)):
                obstacle_positions[j, k] = motion.reference + motion.offset(t)
                moving_clearance[j, :, k] = World((shape,)).distances(state[:, :2]) - radii
        if t + due_tolerance >= next_scan:
            for i in range(n):
                scan = lidars[i].scan(world, state[i], time=t)
                points[i] = world_points(scan, state[i])
                if mode:
                    speeds[i], previous[i] = _scan_velocities(
                        mode, scan, state[i], t, previous[i], static.obstacles, moving
                    )
                    scanned[i] = t
                switch_times[i].append(t)
                origins[i].append(state[i, :2].copy())
                if record_scans:
                    recorded[i].append(points[i].astype(np.float32).astype(np.float64))
            while next_scan <= t + due_tolerance:
                next_scan += period
        halted = (hit_obstacle >= 0) | (hit_robot >= 0)
        u_nom = np.zeros((n, 2))
        for i in range(n):
            if not halted[i]:
                u_nom[i] = controllers[i](state[i].copy(), t)
        velocities = None
        if any(v.any() for v in speeds):
            # The stored points move with their velocity since their scan (eq. (15) with a
            # moving world, as LidarSafetyFilter.filter_at), in each robot's current frame.
            local = [
                _robot_frame(points[i] + speeds[i] * (t - scanned[i]), state[i]) for i in range(n)
            ]
            velocities = [_robot_frame(speeds[i], np.array((0.0, 0.0, state[i, 2])))
                          for i in range(n)]  # fmt: skip
        else:
            local = [_robot_frame(points[i], state[i]) for i in range(n)]
        call_start = _time.perf_counter()
        result = safety.filter(state, u_nom, points=local, velocities=velocities)
        filter_times[j] = _time.perf_counter() - call_start
        u = np.array(result.u, dtype=np.float64).reshape(n, 2)
        u[halted] = 0.0
        centres = state[:, :2]
        gap = world.distances(centres) - radii if world.obstacles else np.full(n, np.inf)
        near, index = _nearest(centres)
        times[j] = t
        states[j] = state
        nominal_inputs[j] = u_nom
        inputs[j] = u
        h_values[j] = np.asarray(result.h, dtype=np.float64).reshape(n)
        statuses[j] = [str(s) for s in result.status]
        clearance[j] = gap
        nearest[j] = near
        nearest_robot[j] = index
        pairs_log.append(_pairs(result))
        steps = j + 1
        hit_obstacle[(gap < 0.0) & (hit_obstacle < 0)] = j
        touching = near < radii + np.where(index >= 0, radii[index], 0.0)
        for hit in np.flatnonzero(touching):
            collided_with[int(hit)].update(_touching(centres, radii, int(hit)))
        hit_robot[touching & (hit_robot < 0)] = j
        if progress is not None:
            progress(t, duration)
        done = [c.done for c in controllers]
        halted = (hit_obstacle >= 0) | (hit_robot >= 0)
        if all(d or h for d, h in zip(done, halted, strict=True)):
            break
        if j + 1 < n_max:
            state = integrate_unicycle(state, u, dt)

    stall = np.zeros((steps, n), dtype=bool)
    for i, (robot, controller) in enumerate(zip(robots, controllers, strict=True)):
        stall[:, i] = scenario_stall_steps(robot, controller, times[:steps], states[:steps, i])
    return MultiSimulationResult(
        scenario=scenario,
        times=times[:steps].copy(),
        states=states[:steps].copy(),
        nominal_inputs=nominal_inputs[:steps].copy(),
        inputs=inputs[:steps].copy(),
        h=h_values[:steps].copy(),
        clearance=clearance[:steps].copy(),
        nearest=nearest[:steps].copy(),
        nearest_robot=nearest_robot[:steps].copy(),
        statuses=statuses[:steps].astype(str),
        filter_times=filter_times[:steps].copy(),
        almost_active_pairs=tuple(pairs_log),
        collision_obstacle=hit_obstacle,
        collision_robot=hit_robot,
        collided_with=tuple(tuple(sorted(s)) for s in collided_with),
        waypoint_times=tuple(tuple(c.switch_times) for c in controllers),
        stall=stall,
        switch_times=tuple(np.array(s, dtype=np.float64) for s in switch_times),
        scan_points=tuple(tuple(r) for r in recorded) if record_scans else None,
        scan_origins=tuple(np.array(o, dtype=np.float64).reshape(-1, 2) for o in origins),
        wall_time=_time.perf_counter() - started,
        obstacle_positions=obstacle_positions[:steps].copy(),
        moving_clearance=moving_clearance[:steps].copy(),
    )


def _touching(centres: FloatArray, radii: FloatArray, i: int) -> list[int]:
    """The robots whose bodies overlap robot i's."""
    distance = np.hypot(*(centres - centres[i]).T)
    overlap = distance < radii + radii[i]
    overlap[i] = False
    return [int(k) for k in np.flatnonzero(overlap)]


def _pairs(result: MultiRobotResult) -> tuple[tuple[int, int], ...]:
    """The almost-active pairs (i, j), i < j, of a filter result."""
    pairs = np.asarray(result.pairs).reshape(-1, 2)
    return tuple((min(int(a), int(b)), max(int(a), int(b))) for a, b in pairs)
