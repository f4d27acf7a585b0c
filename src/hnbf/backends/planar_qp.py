"""The planar method as a raw-array solver of two-variable QPs (:class:`PlanarQP`).

Any strictly convex QP in two variables, min ½uᵀPu + qᵀu s.t. G u ≤ h, lb ≤ u ≤ ub, is the
planar method's problem after the change of variable w = W(u − u_nom) with P = 2 WᵀW and
u_nom = −P⁻¹q (:func:`hnbf.backends.planar_jit.solve_qp`, compiled by numba). It is exact
(a dual active-set method in closed form) and takes one compiled call; where it gives up
(infeasible, or rows degenerate beyond its tolerances) or its command fails the acceptance
tolerance, the dense Goldfarb–Idnani solver answers instead, so a "not found" is always the
dense method's certificate of infeasibility. The generic :class:`~hnbf.SafetyFilter` uses it
for two inputs when numba is installed (``backend="auto"`` or ``"planar"``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hnbf._typing import ArrayLike
from hnbf.backends._check import CONSTRAINT_TOLERANCE
from hnbf.backends.daqp_ import DirectSolution
from hnbf.backends.dense_ import DenseQP
from hnbf.errors import DimensionError

__all__ = ["NAME", "PlanarQP"]

NAME = "planar"
_NO_BOUNDS = np.zeros(0)


def _kernel_array(value: Any) -> Any:
    """``value`` as the kernel takes it: a writable C-ordered float64 array (numba types a
    read-only array apart, and the kernel's signature names writable ones)."""
    array = np.ascontiguousarray(value, dtype=np.float64)
    return array if array.flags.writeable else array.copy()


class PlanarQP:
    """The planar method on the raw arrays of a two-variable QP with a fixed Hessian ``P``.

    Args:
        P: (2, 2) symmetric positive-definite Hessian.

    Raises:
        DimensionError: if ``P`` is not 2 × 2.
        InvalidParameterError: if ``P`` is not finite, symmetric and positive definite (as
            :class:`~hnbf.backends.dense_.DenseQP`, which checks it).
    """

    __slots__ = ("_constants", "_dense", "_kernel")

    def __init__(self, P: ArrayLike) -> None:
        self._dense = DenseQP(P)  # checks P, and answers where the planar method gives up
        matrix = np.array(P, dtype=np.float64)
        if matrix.shape != (2, 2):
            raise DimensionError(f"P: got shape {matrix.shape}, expected (2, 2) for the planar QP")
        # P = 2 WᵀW with W upper triangular: W = Lᵀ/√2 for the Cholesky factor L of P.
        W = np.linalg.cholesky(matrix).T / np.sqrt(2.0)
        self._constants = np.ascontiguousarray(
            np.concatenate((np.linalg.inv(matrix).ravel(), np.linalg.inv(W).ravel()))
        )
        from hnbf.backends.planar_jit import planar_qp

        self._kernel = planar_qp()

    @property
    def compiled(self) -> bool:
        """Whether the planar method runs compiled (numba): :meth:`planar` can answer."""
        return self._kernel is not None

    @property
    def constants(self) -> Any:
        """The compiled kernel's constants (P⁻¹, then W⁻¹, row-major; not to be written): the last
        argument of :func:`hnbf.backends.planar_jit.solve_qp`."""
        return self._constants

    def planar(self, q: Any, G: Any, h: Any, lb: Any = None, ub: Any = None) -> Any:
        """The planar method's command on C-ordered float64 arrays (G (k, 2), h (k,), q (2,);
        ``lb``, ``ub`` (2,) or None), or None where it gives up or its residual exceeds
        :data:`~hnbf.backends._check.CONSTRAINT_TOLERANCE` (then :meth:`solve` has the
        dense method answer). The raw step of :meth:`solve`, for a caller whose arrays are
        already in that form (:class:`~hnbf.SafetyFilter`'s rows): no copy, no check."""
        kernel = self._kernel
        if kernel is None:
            return None
        found, u1, u2, residual = kernel(
            G, h, q, _NO_BOUNDS if lb is None else lb, _NO_BOUNDS if ub is None else ub,
            self._constants,
        )  # fmt: skip
        if found and residual <= CONSTRAINT_TOLERANCE:  # NaN (not measured) fails
            return np.array((u1, u2))
        return None

    def solve(
        self, q: Any, G: Any = None, h: Any = None, *, lb: Any = None, ub: Any = None
    ) -> DirectSolution:
        """Solve; ``found`` is False only when the dense method finds the QP infeasible.

        The planar answer is kept when its residual, in the constraints' own units, is at
        most :data:`~hnbf.backends._check.CONSTRAINT_TOLERANCE` (every scale of the scaled
        test is at least 1, so it passes the filters' acceptance test too)."""
        if G is not None and h is not None:
            u = self.planar(
                _kernel_array(q),
                _kernel_array(G),
                _kernel_array(h),
                None if lb is None else _kernel_array(lb),
                None if ub is None else _kernel_array(ub),
            )
            if u is not None:
                return DirectSolution(u, True, 1)
        result = self._dense.solve(q, G, h, lb=lb, ub=ub)
        return DirectSolution(result.x, bool(result.found), 1 if result.found else 0)
