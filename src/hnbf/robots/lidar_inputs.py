"""Input checks of the LIDAR filter (:class:`~hnbf.LidarSafetyFilter`): lengths, the nominal
input (v [m/s], ω [rad/s]), odometry and mount poses, robot-frame points and their velocities,
each a fast path for the usual types and the typed :mod:`hnbf.errors` otherwise."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_positive, as_vector
from hnbf.errors import DimensionError, InvalidParameterError

if TYPE_CHECKING:
    from hnbf.robots.laser_scan import LaserScan

__all__ = ["MAX_COORDINATE"]

_minimum = np.minimum.reduce
_maximum = np.maximum.reduce

MAX_COORDINATE = 1e100
"""Largest accepted |coordinate| of an explicit point [m]: beyond it h = ‖q‖² − d² and α(h)
would leave the float range, and no sensor measures anything that far."""

_HALF_COORDINATE_SQUARED = (MAX_COORDINATE / 2) ** 2
"""‖q_i‖² = h_i + d² up to which every coordinate of z_i = l e1 − q_i is within the bound."""


def _sensor_pose(value: ArrayLike, name: str) -> tuple[float, float, float]:
    """A mount pose (x [m], y [m], yaw [rad]) as three finite floats."""
    pose = as_vector(value, name, 3)
    return float(pose[0]), float(pose[1]), float(pose[2])


def _length(value: float, name: str) -> float:
    """A positive length [m] of at most :data:`MAX_COORDINATE` (its square stays finite)."""
    number = as_positive(value, name, "m")
    if number > MAX_COORDINATE:
        raise InvalidParameterError(
            f"{name}: got {number} m, expected a length of at most {MAX_COORDINATE:g} m"
        )
    return number


def _nominal(u_nom: ArrayLike) -> tuple[float, float]:
    """(v, ω) as finite floats, quickly for the usual tuple or float64 array."""
    if isinstance(u_nom, tuple) and len(u_nom) == 2:
        v, omega = u_nom
        if type(v) is not float or type(omega) is not float:
            vector = as_vector(u_nom, "u_nom", 2)
            return float(vector[0]), float(vector[1])
    elif type(u_nom) is np.ndarray and u_nom.dtype == np.float64 and u_nom.shape == (2,):
        v, omega = u_nom.tolist()
    else:
        vector = as_vector(u_nom, "u_nom", 2)
        return float(vector[0]), float(vector[1])
    if not (math.isfinite(v) and math.isfinite(omega)):
        raise InvalidParameterError(
            f"u_nom: got ({v}, {omega}), expected a finite (v [m/s], ω [rad/s])"
        )
    return v, omega


def _pose(odometry_pose: ArrayLike) -> tuple[float, float, float]:
    """The pose (x [m], y [m], θ [rad]) as three finite floats, or the errors of
    :func:`~hnbf._validation.as_vector` named ``odometry_pose``."""
    given: Any = odometry_pose
    if type(given) is tuple and len(given) == 3:
        x, y, theta = given
        if (
            type(x) is float
            and type(y) is float
            and type(theta) is float
            and x - x + y - y + theta - theta == 0.0  # NaN for ±inf and NaN
        ):
            return x, y, theta
    if (
        type(odometry_pose) is np.ndarray
        and odometry_pose.dtype == np.float64
        and odometry_pose.shape == (3,)
    ):
        x, y, theta = odometry_pose.tolist()
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(theta):
            return x, y, theta
    pose = as_vector(odometry_pose, "odometry_pose", 3)
    return float(pose[0]), float(pose[1]), float(pose[2])


def _as_points(value: LaserScan | ArrayLike, name: str, *, bounded: bool = True) -> FloatArray:
    """Robot-frame points as a finite (N, 2) float64 array (its coordinates bounded by
    :func:`_bound_coordinates` unless ``bounded`` is False: the caller does it then)."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        array = value
    else:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"{name}: got {value!r}, expected a LaserScan or an (N, 2) array of points [m]"
            ) from error
        if raw.dtype.kind not in "fiu":
            raise InvalidParameterError(
                f"{name}: got an array of dtype {raw.dtype}, expected real robot-frame "
                "points [m] (a LaserScan or an (N, 2) float array)"
            )
        array = raw.astype(np.float64, copy=False)
    if array.ndim != 2 or array.shape[1] != 2:
        raise DimensionError(
            f"{name}: got an array of shape {array.shape}, expected (N, 2) robot-frame points "
            "[m]; pass a LaserScan for raw ranges"
        )
    if bounded:
        _bound_coordinates(array, name)
    return array


def _bound_coordinates(array: FloatArray, name: str) -> None:
    """Raise unless every coordinate of the (N, 2) points is finite and at most
    :data:`MAX_COORDINATE` in magnitude."""
    if array.shape[0] and not (
        _minimum(array, axis=None) >= -MAX_COORDINATE
        and _maximum(array, axis=None) <= MAX_COORDINATE
    ):  # NaN fails both comparisons
        worst = array[~(np.abs(array) <= MAX_COORDINATE)][0]
        raise InvalidParameterError(
            f"{name}: got a point coordinate {worst!r} [m], expected finite robot-frame "
            f"coordinates of at most {MAX_COORDINATE:g} m in magnitude; drop invalid beams "
            "(LaserScan.points() does)"
        )


def _velocities(value: ArrayLike, count: int) -> FloatArray:
    """Per-point velocities as a finite (N, 2) float64 array [m/s], one row per point."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(
            f"velocities: got {value!r}, expected an ({count}, 2) array of velocities [m/s]"
        ) from error
    if array.shape != (count, 2):
        raise DimensionError(
            f"velocities: got an array of shape {array.shape}, expected ({count}, 2): one "
            "robot-frame velocity [m/s] per point"
        )
    if not np.isfinite(array).all():
        raise InvalidParameterError(
            f"velocities: got non-finite entries in {array!r}, expected finite velocities [m/s]"
        )
    return array
