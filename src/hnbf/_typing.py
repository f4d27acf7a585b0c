"""Array aliases shared by every hnbf module."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
"""A float64 array of any shape."""

ArrayLike = npt.ArrayLike
"""Anything ``numpy.asarray`` turns into a numeric array."""

AnyArray = npt.NDArray[Any]

__all__ = ["AnyArray", "ArrayLike", "FloatArray"]
