"""Nominal controllers: the primary objective that the safety filter minimally modifies.

The filter of Alg. 2 is independent of the objective, so any callable
``(state, t) -> u_nom`` with state = (x, y, θ) and u_nom = (v, ω) is a nominal
controller (:class:`NominalController`). :class:`WaypointController` is the one of
Sec. V: a proportional controller that visits the points z_1, …, z_n in order, driving p
straight at each. :class:`PlannerController` plans first: a grid shortest path on the known
map inflated by the robot's clearance (:func:`hnbf.apps.sim.planner.plan_path`) between the
goals, then the same tracker along the path's vertices (``[controller] type = "planner"``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.errors import InvalidParameterError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

if TYPE_CHECKING:
    from hnbf.apps.sim.world import World

__all__ = ["NominalController", "PlannerController", "WaypointController", "saturate_unicycle"]


class NominalController(Protocol):
    """Anything that maps the unicycle state and time to a nominal input."""

    def __call__(self, state: FloatArray, t: float) -> ArrayLike:
        """u_nom = (v [m/s], ω [rad/s]) at state (x [m], y [m], θ [rad]) and time t [s]."""
        ...


def saturate_unicycle(
    u: FloatArray, max_speed: float | None = None, max_turn_rate: float | None = None
) -> FloatArray:
    """Scale u = (v, ω) uniformly so that |v| ≤ max_speed and |ω| ≤ max_turn_rate.

    Scaling both components by one factor keeps the direction of ṗ = R(θ) L⁻¹ u,
    so a controller that drives p along a straight line still does so when
    saturated (clipping each component would bend the path).

    Args:
        u: (v [m/s], ω [rad/s]).
        max_speed: bound on |v| [m/s], or None.
        max_turn_rate: bound on |ω| [rad/s], or None.
    """
    scale = 1.0
    if max_speed is not None and abs(u[0]) > max_speed:
        scale = min(scale, max_speed / abs(u[0]))
    if max_turn_rate is not None and abs(u[1]) > max_turn_rate:
        scale = min(scale, max_turn_rate / abs(u[1]))
    result: FloatArray = u * scale
    return result


class WaypointController:
    """Proportional waypoint follower acting through the NID point (Sec. IV–V).

    With p = s + l R(θ) e1 the output point and z the current waypoint, the
    controller asks for ṗ = −k (p − z) and maps it to the unicycle with the
    near-identity diffeomorphism u = L R(−θ) ṗ, L = diag(1, 1/l). The point p then
    moves along the straight segment towards z, which is the "nominal path" of
    Fig. 2. When ‖p − z‖ ≤ ``threshold`` it switches to the next waypoint; after the
    last one it stops (u = 0) or, with ``loop``, starts again at z_1.

    The optional bounds saturate u_nom only (by a common factor, see
    :func:`saturate_unicycle`); the safety QP applies its own input bounds, so this
    never clips a filtered command.

    Args:
        waypoints: the (n, 2) points z_1 … z_n [m], n ≥ 1.
        gain: k [1/s], > 0.
        threshold: switching radius [m], > 0.
        loop: restart at z_1 after z_n instead of stopping.
        nid_offset: l [m], > 0; use the same l as the safety filter.
        max_speed: bound on |v| [m/s], or None.
        max_turn_rate: bound on |ω| [rad/s], or None.

    Attributes:
        reached: how many waypoints have been reached so far (counts on past n with
            ``loop``).
    """

    def __init__(
        self,
        waypoints: ArrayLike | Sequence[Sequence[float]],
        gain: float = 1.0,
        threshold: float = 0.1,
        loop: bool = False,
        nid_offset: float = 0.05,
        *,
        max_speed: float | None = None,
        max_turn_rate: float | None = None,
    ) -> None:
        points = as_matrix(waypoints, "waypoints", (None, 2))
        if points.shape[0] == 0:
            raise InvalidParameterError("waypoints: got no points, expected at least one (x, y)")
        self._waypoints: FloatArray = points.copy()
        self._waypoints.flags.writeable = False
        self.gain = as_scalar(gain, "gain", positive=True)
        self.threshold = as_scalar(threshold, "threshold", positive=True)
        self.loop = bool(loop)
        self.nid = NearIdentityDiffeomorphism(as_scalar(nid_offset, "nid_offset", positive=True))
        self.max_speed = (
            None if max_speed is None else as_scalar(max_speed, "max_speed", positive=True)
        )
        self.max_turn_rate = (
            None
            if max_turn_rate is None
            else as_scalar(max_turn_rate, "max_turn_rate", positive=True)
        )
        self.reached = 0
        self.switch_times: list[float] = []

    def __repr__(self) -> str:
        return (
            f"WaypointController({self._waypoints.tolist()!r}, gain={self.gain}, "
            f"threshold={self.threshold}, loop={self.loop}, nid_offset={self.nid_offset})"
        )

    @property
    def nid_offset(self) -> float:
        """The NID offset l [m] of the output point p (read-only)."""
        return self.nid.offset

    @property
    def waypoints(self) -> FloatArray:
        """The (n, 2) waypoints [m] (read-only)."""
        return self._waypoints

    @property
    def goals(self) -> FloatArray:
        """The (n, 2) goals [m]: the waypoints themselves (a planner adds path vertices)."""
        return self._waypoints

    @property
    def goals_reached(self) -> int:
        """How many goals have been reached (:attr:`reached` here)."""
        return self.reached

    @property
    def goal_times(self) -> tuple[float, ...]:
        """The times [s] at which goals were reached (:attr:`switch_times` here)."""
        return tuple(self.switch_times)

    @property
    def done(self) -> bool:
        """True once the last waypoint is reached (never with ``loop``)."""
        return not self.loop and self.reached >= self._waypoints.shape[0]

    @property
    def target(self) -> FloatArray | None:
        """The current waypoint z [m], or None when done."""
        if self.done:
            return None
        target: FloatArray = self._waypoints[self.reached % self._waypoints.shape[0]]
        return target

    def reset(self) -> None:
        """Start again at z_1."""
        self.reached = 0
        self.switch_times.clear()

    def output_point(self, state: ArrayLike) -> FloatArray:
        """p = s + l R(θ) e1 [m] for state (x, y, θ)."""
        return self.nid.point(state)

    def __call__(self, state: FloatArray, t: float) -> FloatArray:
        """Return u_nom = (v [m/s], ω [rad/s]) at ``state`` (x, y, θ) and time ``t`` [s].

        Advances to the next waypoint first if p is within ``threshold`` of the
        current one (at most one switch per call, so every waypoint is seen).
        """
        state = as_vector(state, "state", dim=3)
        p = self.nid.point(state)
        target = self.target
        if target is not None and math.hypot(*(p - target)) <= self.threshold:
            self.reached += 1
            self.switch_times.append(float(t))
            target = self.target
        if target is None:
            return np.zeros(2)
        p_dot = -self.gain * (p - target)
        u = np.array(self.nid.to_unicycle(p_dot, float(state[2])))
        return saturate_unicycle(u, self.max_speed, self.max_turn_rate)


class PlannerController(WaypointController):
    """A nominal that plans: grid shortest paths between the goals, then the waypoint tracker.

    At construction the path from the start's NID point p through the goals z_1 … z_n is
    planned on ``world``, the scenario's known map, with
    :func:`hnbf.apps.sim.planner.plan_path`. The map is inflated by the filter's d plus
    ``margin``; when a leg has no path at that clearance it is planned again at d, then at d
    on a grid of half the cell (narrow passages), then at the robot radius r, and when even
    that fails the leg is the straight line (what :class:`WaypointController` drives). The
    tracker of :class:`WaypointController` then visits every vertex of the path in order: the
    *tracked* points are :attr:`waypoints` (vertices and goals), the stall check of the
    simulator measures progress towards the next vertex, and :attr:`goals_reached` counts
    the goals only.

    Args:
        goals: the (n, 2) goals z_1 … z_n [m], n ≥ 1.
        world: the known map (the obstacles of the scenario).
        start: the start pose (x [m], y [m], θ [rad]); the plan starts at its NID point.
        safe_distance: d [m] of the safety filter, > 0.
        robot_radius: r [m], > 0 (the last inflation tried).
        margin: extra inflation above d of the first try [m], ≥ 0.
        cell: grid cell [m], > 0.
        gain: k [1/s], > 0.
        threshold: switching radius [m], > 0.
        nid_offset: l [m], > 0.
        max_speed: bound on |v| [m/s], or None.
        max_turn_rate: bound on |ω| [rad/s], or None.

    The planner does not loop: it stops after z_n (a scenario with ``loop = true`` and
    ``type = "planner"`` is rejected by the loader).

    Attributes:
        clearances: the inflation [m] each leg was planned with (0.0 for a straight leg
            without a path).
    """

    def __init__(
        self,
        goals: ArrayLike | Sequence[Sequence[float]],
        world: World,
        start: ArrayLike,
        *,
        safe_distance: float,
        robot_radius: float,
        margin: float = 0.05,
        cell: float = 0.05,
        gain: float = 1.0,
        threshold: float = 0.1,
        nid_offset: float = 0.05,
        max_speed: float | None = None,
        max_turn_rate: float | None = None,
    ) -> None:
        from hnbf.apps.sim.planner import GridMap

        targets = as_matrix(goals, "goals", (None, 2))
        if targets.shape[0] == 0:
            raise InvalidParameterError("goals: got no points, expected at least one (x, y)")
        d = as_scalar(safe_distance, "safe_distance", positive=True)
        r = as_scalar(robot_radius, "robot_radius", positive=True)
        extra = as_scalar(margin, "margin", nonnegative=True)
        cell = as_scalar(cell, "cell", positive=True)
        nid = NearIdentityDiffeomorphism(as_scalar(nid_offset, "nid_offset", positive=True))
        here = nid.point(as_vector(start, "start", dim=3))
        # (clearance, cell) in order: the narrow passages that only a finer grid resolves
        # are tried at d before falling back to r
        tries = list(dict.fromkeys([(d + extra, cell), (d, cell), (d, 0.5 * cell), (r, cell)]))
        legs = [targets[k] for k in range(targets.shape[0])]
        corners = np.vstack((here, targets))
        grids: dict[float, GridMap] = {}
        vertices: list[FloatArray] = []
        goal_index: list[int] = []
        self.clearances: list[float] = []
        for target in legs:
            path: FloatArray | None = None
            used = 0.0
            for clearance, size in tries:
                if size not in grids:  # built when first needed
                    grids[size] = GridMap(world, corners, cell=size)
                path = grids[size].path(here, target, clearance)
                if path is not None:
                    used = clearance
                    break
            if path is None:
                path = np.array([here, target])
            self.clearances.append(used)
            vertices.extend(path[1:])
            goal_index.append(len(vertices) - 1)
            here = target
        super().__init__(
            np.array(vertices),
            gain=gain,
            threshold=threshold,
            loop=False,
            nid_offset=nid.offset,
            max_speed=max_speed,
            max_turn_rate=max_turn_rate,
        )
        self._goals: FloatArray = targets.copy()
        self._goals.flags.writeable = False
        self._goal_vertices = frozenset(goal_index)

    def __repr__(self) -> str:
        return (
            f"PlannerController({self._goals.tolist()!r}, vertices={self.waypoints.shape[0]}, "
            f"clearances={self.clearances!r}, gain={self.gain}, threshold={self.threshold}, "
            f"nid_offset={self.nid_offset})"
        )

    @property
    def goals(self) -> FloatArray:
        """The (n, 2) goals z_1 … z_n [m] (read-only)."""
        return self._goals

    def _goal_switches(self) -> list[int]:
        """Indices into :attr:`switch_times` of the switches that reached a goal."""
        return [k for k in range(self.reached) if k in self._goal_vertices]

    @property
    def goals_reached(self) -> int:
        """How many goals have been reached (vertices of the path not counted)."""
        return len(self._goal_switches())

    @property
    def goal_times(self) -> tuple[float, ...]:
        """The times [s] at which goals were reached."""
        return tuple(self.switch_times[k] for k in self._goal_switches())
