"""The simulated robot: unicycle dynamics (12) integrated exactly under zero-order hold.

The differential-drive robot of Sec. IV follows

    ẋ = v cos θ,   ẏ = v sin θ,   θ̇ = ω,                                  (12)

and its controller holds u = (v, ω) constant over each control period dt. With u
constant, (12) has the closed-form solution of a circular arc, so the simulator
needs no numerical integrator and adds no integration error of its own.
"""

from __future__ import annotations

import math

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar, as_vector
from hnbf.errors import DimensionError, InvalidParameterError

__all__ = ["compose_pose", "integrate_unicycle", "relative_pose"]

_SERIES_THRESHOLD = 1e-4
"""Below this |ω dt / 2| the sinc factor uses its Taylor series 1 − a²/6 + a⁴/120
(truncation error < a⁶/5040 ≈ 2e-28), which is exact at ω = 0."""


def _as_trailing(value: ArrayLike, name: str, size: int, meaning: str) -> FloatArray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected {meaning}") from error
    if array.ndim == 0 or array.shape[-1] != size:
        raise DimensionError(
            f"{name}: got an array of shape {array.shape}, expected shape (..., {size}): {meaning}"
        )
    if not np.isfinite(array).all():
        raise InvalidParameterError(f"{name}: got non-finite entries, expected finite values")
    return array


def _sinc(a: FloatArray) -> FloatArray:
    """sin(a)/a, with its Taylor series near 0."""
    small = np.abs(a) < _SERIES_THRESHOLD
    a2 = a * a
    series = 1.0 - a2 / 6.0 * (1.0 - a2 / 20.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = np.sin(a) / a
    result: FloatArray = np.where(small, series, exact)
    return result


def integrate_unicycle(state: ArrayLike, u: ArrayLike, dt: float) -> FloatArray:
    """Return the exact state of (12) after ``dt`` with u = (v, ω) held constant.

    With a = ω·dt/2 the solution is the circular arc

        θ(dt) = θ + ω dt,
        x(dt) = x + v dt · sinc(a) · cos(θ + a),
        y(dt) = y + v dt · sinc(a) · sin(θ + a),

    with sinc(a) = sin(a)/a. This equals the textbook form x + (v/ω)(sin θ(dt) − sin θ),
    y − (v/ω)(cos θ(dt) − cos θ), but does not cancel as ω → 0, where it becomes the
    straight line x + v dt cos θ, y + v dt sin θ continuously. The heading is not
    wrapped, so two steps compose exactly into one.

    Args:
        state: pose (x [m], y [m], θ [rad]), shape (3,) or a batch (..., 3).
        u: input (v [m/s], ω [rad/s]), shape (2,) or a batch (..., 2) that
            broadcasts against ``state``.
        dt: hold time [s], ≥ 0.

    Returns:
        the new pose(s), float64, with the broadcast shape (..., 3).

    Raises:
        DimensionError: if the last axis of ``state`` is not 3 or of ``u`` is not 2,
            or the batches do not broadcast.
        InvalidParameterError: if an entry is non-finite or ``dt`` < 0.
    """
    x = _as_trailing(state, "state", 3, "poses (x [m], y [m], θ [rad])")
    command = _as_trailing(u, "u", 2, "inputs (v [m/s], ω [rad/s])")
    step = as_scalar(dt, "dt", nonnegative=True)
    try:
        shape = np.broadcast_shapes(x.shape[:-1], command.shape[:-1])
    except ValueError as error:
        raise DimensionError(
            f"state and u: got batch shapes {x.shape[:-1]} and {command.shape[:-1]}, "
            "expected shapes that broadcast"
        ) from error
    v, omega = command[..., 0], command[..., 1]
    theta = x[..., 2]
    half_turn = 0.5 * omega * step
    distance = v * step * _sinc(half_turn)
    chord_heading = theta + half_turn
    out = np.empty((*shape, 3), dtype=np.float64)
    out[..., 0] = x[..., 0] + distance * np.cos(chord_heading)
    out[..., 1] = x[..., 1] + distance * np.sin(chord_heading)
    out[..., 2] = theta + omega * step
    return out


def _wrap(angle: float) -> float:
    """Wrap an angle to [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def relative_pose(pose_a: ArrayLike, pose_b: ArrayLike) -> FloatArray:
    """Return pose b expressed in the frame of pose a.

    The result is (R(−θ_a)(p_b − p_a), θ_b − θ_a), with the angle wrapped to
    [−π, π). It is what a robot at a measures of b: R(−θ)(m − s) in Fig. 1's notation.

    Args:
        pose_a: reference pose (x [m], y [m], θ [rad]).
        pose_b: the other pose (x [m], y [m], θ [rad]).
    """
    xa, ya, ta = as_vector(pose_a, "pose_a", dim=3)
    xb, yb, tb = as_vector(pose_b, "pose_b", dim=3)
    c, s = math.cos(ta), math.sin(ta)
    dx, dy = xb - xa, yb - ya
    return np.array([c * dx + s * dy, -s * dx + c * dy, _wrap(tb - ta)])


def compose_pose(pose: ArrayLike, delta: ArrayLike) -> FloatArray:
    """Return the pose reached by applying ``delta`` (given in ``pose``'s frame) to ``pose``.

    The inverse of :func:`relative_pose`: compose_pose(a, relative_pose(a, b)) = b up
    to the wrapping of the heading, which is wrapped to [−π, π).

    Args:
        pose: base pose (x [m], y [m], θ [rad]).
        delta: displacement (dx [m], dy [m], dθ [rad]) in the base pose's frame.
    """
    x, y, theta = as_vector(pose, "pose", dim=3)
    dx, dy, dtheta = as_vector(delta, "delta", dim=3)
    c, s = math.cos(theta), math.sin(theta)
    return np.array([x + c * dx - s * dy, y + s * dx + c * dy, _wrap(theta + dtheta)])
