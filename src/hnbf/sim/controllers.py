"""Nominal controllers: the primary objective that the safety filter minimally modifies.

The filter of Alg. 2 is independent of the objective, so any callable
``(state, t) -> u_nom`` with state = (x, y, θ) and u_nom = (v, ω) is a nominal
controller (:class:`NominalController`). :class:`WaypointController` is the one of
Sec. V: a proportional controller that visits the points z_1, …, z_n in order.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.errors import InvalidParameterError
from hnbf.unicycle import NearIdentityDiffeomorphism

__all__ = ["NominalController", "WaypointController", "saturate_unicycle"]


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
