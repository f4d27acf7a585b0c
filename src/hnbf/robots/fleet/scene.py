"""One call's data in the fleet filter: the geometry (``_Scene``), the kept rows
(``_Rows``), the array types and the reductions of the hot path.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray

if TYPE_CHECKING:
    pass

# The reductions of the hot path as ufunc methods (no Python wrapper in between).
_sum, _all, _min = np.add.reduce, np.logical_and.reduce, np.minimum.reduce


_FLOAT64 = np.dtype(np.float64)


_SMALL = 64
"""Most entries of an input array whose finiteness is summed in Python floats."""


_I = np.array(1j)  # i as a 0-d array (a Python complex costs a conversion per product)


IntArray = np.ndarray[Any, np.dtype[np.intp]]


BoolArray = np.ndarray[Any, np.dtype[np.bool_]]


CodeArray = np.ndarray[Any, np.dtype[np.int8]]


ComplexArray = np.ndarray[Any, np.dtype[np.complex128]]


_Obstacles = tuple[FloatArray, IntArray, FloatArray, FloatArray, FloatArray]
"""Obstacle rows, flat: (h_i^obs (N,), robot, a1, a2, h) with ``robot`` ascending."""


_Flat = tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray]
"""One-robot rows a1 u_1 + a2 u_2 ≥ −α, flat: (robot, a1, a2, α, slack at u_nom), ``robot``
ascending."""


@dataclass(slots=True)
class _Scene:
    """One call's geometry: exp(iθ_i) (``e``, unicycles), (N, N) p_i − p_j as complex
    numbers (``dz``), h_ij (``H``, +inf on the
    diagonal) and the thresholds h_i + ε (``reach``), the obstacle rows (flat, as
    :class:`_Rows`) with the kept ones marked in ``keep``, the composites ``h`` and, once
    built, the flat rows (with α(h_o) and the slack at u_nom of every obstacle row, once
    :meth:`MultiRobotFilter._settled` computed them). Without obstacle rows, blind scans or
    received points, ``h`` and ``reach`` are None until :meth:`composite` forms them from
    ``H``."""

    e: ComplexArray | None
    dz: ComplexArray
    H: FloatArray
    reach: FloatArray | None
    robot: IntArray
    a1: FloatArray
    a2: FloatArray
    h_o: FloatArray
    keep: BoolArray
    h: FloatArray | None
    eps: float = 0.0
    rows: _Rows | None = None
    alpha_o: FloatArray | None = None
    slack_o: FloatArray | None = None

    def composite(self) -> tuple[FloatArray, FloatArray]:
        """(N,) h_i [m²] and h_i + ε: h_i = min_j h_ij when they were left out."""
        if self.h is None or self.reach is None:
            self.h = _min(self.H, axis=1)
            self.reach = self.h + self.eps
        return self.h, self.reach


@dataclass(slots=True)
class _Rows:
    """The kept rows of one call, flat. Obstacle row e of robot ``robot[e]`` (ascending):
    a1 u_1 + a2 u_2 ≥ −α(h_o); pair row (pi, pj), pi < pj:
    gi1 u_i,1 + gi2 u_i,2 + gj1 u_j,1 + gj2 u_j,2 ≥ −α(pair_h); h the composites (N,).
    α(h_o), α(pair_h) and the obstacle rows' slack at u_nom are filled once, when first
    computed (:meth:`MultiRobotFilter._alphas`, :meth:`MultiRobotFilter._settled`)."""

    robot: IntArray
    a1: FloatArray
    a2: FloatArray
    h_o: FloatArray
    pi: IntArray
    pj: IntArray
    pair_h: FloatArray
    gi1: FloatArray
    gi2: FloatArray
    gj1: FloatArray
    gj2: FloatArray
    h: FloatArray
    alpha_o: FloatArray | None = None
    alpha_p: FloatArray | None = None
    slack_o: FloatArray | None = None


def _as_complex(a: FloatArray) -> ComplexArray:
    """The first two columns (x, y) of ``a`` as x + iy (a view when they are contiguous)."""
    if a.strides[1] == a.itemsize:
        view: ComplexArray = a[:, :2].view(np.complex128)[:, 0]
        return view
    return a[:, 0] + 1j * a[:, 1]
