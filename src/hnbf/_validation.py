"""Input checks shared by every module: finite arrays of the right shape, close names."""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.errors import DimensionError, InvalidParameterError


def as_vector(value: ArrayLike, name: str, dim: int | None = None) -> FloatArray:
    """Return ``value`` as a finite 1-D float64 array.

    Raises:
        DimensionError: if it is not 1-D or its length is not ``dim``.
        InvalidParameterError: if it holds NaN or inf.
    """
    if getattr(getattr(value, "dtype", None), "kind", "") == "c":
        raise InvalidParameterError(f"{name}: got {value!r}, expected a real vector")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected a real vector") from error
    if array.ndim == 0 and dim == 1:
        array = array.reshape(1)
    if array.ndim != 1:
        raise DimensionError(f"{name}: got an array of shape {array.shape}, expected a 1-D vector")
    if dim is not None and array.shape[0] != dim:
        raise DimensionError(f"{name}: got length {array.shape[0]}, expected length {dim}")
    if not np.isfinite(array).all():
        raise InvalidParameterError(
            f"{name}: got non-finite entries {array}, expected finite values"
        )
    return array


def as_matrix(value: ArrayLike, name: str, shape: tuple[int | None, int | None]) -> FloatArray:
    """Return ``value`` as a finite 2-D float64 array with the given shape (None = any)."""
    if getattr(getattr(value, "dtype", None), "kind", "") == "c":
        raise InvalidParameterError(f"{name}: got {value!r}, expected a real matrix")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected a real matrix") from error
    if array.ndim != 2 or any(
        want is not None and got != want for got, want in zip(array.shape, shape, strict=True)
    ):
        expected = "x".join("N" if s is None else str(s) for s in shape)
        raise DimensionError(f"{name}: got shape {array.shape}, expected shape ({expected})")
    if not np.isfinite(array).all():
        raise InvalidParameterError(f"{name}: got non-finite entries, expected finite values")
    return array


def as_scalar(
    value: float,
    name: str,
    *,
    positive: bool = False,
    nonnegative: bool = False,
) -> float:
    """Return ``value`` as a finite float, optionally > 0 or ≥ 0.

    Booleans, strings and complex numbers are rejected even though ``float`` would take some.
    """
    if isinstance(value, (bool, np.bool_, str, bytes, complex, np.complexfloating)):
        raise InvalidParameterError(f"{name}: got {value!r}, expected a real number")
    try:
        number = float(value)
    except OverflowError as error:  # an int beyond the float range
        raise InvalidParameterError(f"{name}: got {value!r}, expected a finite number") from error
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected a real number") from error
    if not math.isfinite(number):
        raise InvalidParameterError(f"{name}: got {number}, expected a finite number")
    if positive and number <= 0.0:
        raise InvalidParameterError(f"{name}: got {number}, expected a positive number")
    if nonnegative and number < 0.0:
        raise InvalidParameterError(f"{name}: got {number}, expected a non-negative number")
    return number


def as_integer(value: int, name: str, *, minimum: int | None = None) -> int:
    """Return ``value`` as an int (numpy integers accepted, bools rejected), ≥ ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InvalidParameterError(f"{name}: got {value!r}, expected an integer")
    if minimum is not None and value < minimum:
        expected = "a positive integer" if minimum == 1 else f"an integer ≥ {minimum}"
        raise InvalidParameterError(f"{name}: got {value}, expected {expected}")
    return int(value)


def as_positive(value: float, name: str, unit: str) -> float:
    """``value`` as a finite float > 0, or an error naming its unit [``unit``]."""
    number = as_scalar(value, name)  # rejects booleans, strings and non-finite values
    if number <= 0.0:
        raise InvalidParameterError(
            f"{name}: got {number} {unit}, expected a finite positive number [{unit}]"
        )
    return number


def closest_name(name: str, known: Iterable[str]) -> str | None:
    """The name in ``known`` closest to a misspelled ``name`` (difflib's ratio ≥ 0.6), or None.

    The one helper for "did you mean ...?" in error messages (scenario keys, ROS parameters).

    Example:
        >>> closest_name("max_linaer", ["max_linear", "max_angular"])
        'max_linear'
        >>> closest_name("colour", ["radius"]) is None
        True
    """
    import difflib

    matches = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return matches[0] if matches else None
