"""The dense solver's public API: :class:`DenseQP`, :func:`solve_dense` and :func:`solve`.

:class:`DenseQP` checks its arguments once per call and hands them, as Python floats and
float arrays, to the kernel for the input dimension ``m`` (all imported into this module's
globals, so the dispatch costs one global lookup):

========================================  ==============================================
case                                      kernel
========================================  ==============================================
``m = 1``, no equalities, ≤ 64 rows       :func:`~hnbf.backends.dense._m1.interval_1d`
``m = 2``, no equalities                  :func:`~hnbf.backends.dense._m2.goldfarb_idnani_2d`
``m = 3``, no equalities                  :func:`~hnbf.backends.dense._m3.goldfarb_idnani_3d`
anything else                             :func:`~hnbf.backends.dense._general.goldfarb_idnani`
========================================  ==============================================

:func:`solve` is the ``"dense"`` backend's entry point for :func:`hnbf.backends.solve`
(a ``qpsolvers.Problem`` in, a ``qpsolvers.Solution`` out); the registry reaches it
through the backend module :mod:`hnbf.backends.dense_`.
"""

from __future__ import annotations

import functools
import math
import time
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.backends.dense._common import (
    DEPENDENCE_EPS,
    FEASIBILITY_EPS,
    INF,
    NAME,
    DenseResult,
)
from hnbf.backends.dense._general import goldfarb_idnani
from hnbf.backends.dense._m1 import interval_1d
from hnbf.backends.dense._m2 import goldfarb_idnani_2d
from hnbf.backends.dense._m3 import goldfarb_idnani_3d
from hnbf.errors import DimensionError, InvalidParameterError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

SETTINGS: Mapping[str, Any] = MappingProxyType({})
"""None: an active-set method has no stopping tolerance to tune (see FEASIBILITY_EPS)."""

INTERVAL_ROWS = 64
"""Rows up to which the m = 1 closed form (a Python loop) beats the general kernel's
vectorised passes; measured 7–9 µs against 23–38 µs at 2–12 rows, 125 against 75 µs at 360."""


def _check_rows(
    G: ArrayLike | None, h: ArrayLike | None, m: int, names: tuple[str, str]
) -> tuple[FloatArray, FloatArray]:
    """Return ``(G, h)`` as float arrays of shapes ``(k, m)`` and ``(k,)``, ``G`` finite.

    ``h`` is checked inside the iteration instead (NaN and ``-inf`` always surface as
    the largest violation), which saves a pass over it on the hot path.
    """
    name_G, name_h = names
    if G is None and h is None:
        return np.empty((0, m)), np.empty(0)
    if G is None or h is None:
        missing, given = (name_G, name_h) if G is None else (name_h, name_G)
        raise InvalidParameterError(
            f"got {given} without {missing}, expected both or neither; pass {missing} too"
        )
    G_array = np.asarray(G, dtype=np.float64)
    h_array = np.asarray(h, dtype=np.float64)
    if G_array.ndim == 1 and G_array.shape[0] == m:
        G_array = G_array.reshape(1, m)
    if h_array.ndim == 0:
        h_array = h_array.reshape(1)
    if G_array.ndim != 2 or G_array.shape[1] != m:
        raise DimensionError(f"{name_G}: got shape {G_array.shape}, expected shape (k, {m})")
    if h_array.shape != (G_array.shape[0],):
        raise DimensionError(
            f"{name_h}: got shape {h_array.shape}, expected shape ({G_array.shape[0]},) "
            f"to match {name_G}"
        )
    if not np.isfinite(G_array).all():
        raise InvalidParameterError(f"{name_G}: got non-finite entries, expected finite values")
    return G_array, h_array


def _check_bound(value: ArrayLike | None, m: int, name: str, free: float) -> list[float]:
    """Return a bound as a list of ``m`` floats; None means ``free`` (±inf) everywhere."""
    if value is None:
        return [free] * m
    array = np.asarray(value, dtype=np.float64)
    if array.ndim == 0:
        return _check_bound(np.full(m, float(array)), m, name, free)
    if array.shape != (m,):
        raise DimensionError(f"{name}: got shape {array.shape}, expected shape ({m},)")
    entries: list[float] = array.tolist()
    for entry in entries:
        if entry != entry or entry == -free:
            raise InvalidParameterError(
                f"{name}: got {entries}, expected numbers or {free} (no NaN, no {-free})"
            )
    return entries


class DenseQP:
    """Strictly convex QP with a fixed cost Hessian ``P``, solved by Goldfarb–Idnani.

    The constructor checks and factorises ``P = LLᵀ`` once and keeps ``J₀ = L⁻ᵀ``; each
    :meth:`solve` call starts the dual active-set iteration from it, so only the linear
    term and the constraints change between calls (the safety filter's ``u_nom`` and
    its rows (14)).

    Args:
        P: symmetric positive-definite cost matrix, shape ``(m, m)``.

    Raises:
        DimensionError: if ``P`` is not square.
        InvalidParameterError: if ``P`` is not finite, not symmetric or not positive
            definite.
    """

    __slots__ = ("_P", "_inverse_factor", "dim")

    def __init__(self, P: ArrayLike) -> None:
        P_array = np.array(P, dtype=np.float64)
        if P_array.ndim != 2 or P_array.shape[0] != P_array.shape[1] or P_array.shape[0] == 0:
            raise DimensionError(f"P: got shape {P_array.shape}, expected a square (m, m) matrix")
        if not np.isfinite(P_array).all():
            raise InvalidParameterError("P: got non-finite entries, expected finite values")
        scale = float(np.abs(P_array).max())
        if np.abs(P_array - P_array.T).max() > 1e-12 * scale:
            raise InvalidParameterError(
                "P: got a non-symmetric matrix, expected P = Pᵀ; pass (P + P.T) / 2"
            )
        try:
            lower = np.linalg.cholesky(P_array)
        except np.linalg.LinAlgError as error:
            raise InvalidParameterError(
                f"P: got a matrix that is not positive definite (eigenvalues "
                f"{np.linalg.eigvalsh(P_array)}), expected P ≻ 0; the dense backend "
                "solves strictly convex QPs only"
            ) from error
        self._P = P_array
        self.dim: int = P_array.shape[0]
        self._inverse_factor: list[list[float]] = np.linalg.inv(lower).T.tolist()

    @property
    def P(self) -> FloatArray:  # noqa: N802 - the paper's symbol
        """A copy of the cost matrix ``P``."""
        copy: FloatArray = self._P.copy()
        return copy

    def objective(self, x: ArrayLike, q: ArrayLike) -> float:
        """Return ``½ xᵀPx + qᵀx``."""
        x_array = np.asarray(x, dtype=np.float64)
        return float(0.5 * x_array @ self._P @ x_array + np.asarray(q, dtype=np.float64) @ x_array)

    def solve(
        self,
        q: ArrayLike,
        G: ArrayLike | None = None,
        h: ArrayLike | None = None,
        *,
        A: ArrayLike | None = None,
        b: ArrayLike | None = None,
        lb: ArrayLike | None = None,
        ub: ArrayLike | None = None,
    ) -> DenseResult:
        """Minimise ``½ xᵀPx + qᵀx`` s.t. ``Gx ≤ h``, ``Ax = b``, ``lb ≤ x ≤ ub``.

        Args:
            q: linear cost, shape ``(m,)``.
            G: inequality rows, shape ``(k, m)``, finite; ``k = 0`` and None are allowed.
            h: inequality right-hand sides, shape ``(k,)``; ``+inf`` marks a row that
                never binds.
            A: equality rows, shape ``(p, m)`` (keyword only, like the rest).
            b: equality right-hand sides, shape ``(p,)``.
            lb: lower bounds, shape ``(m,)`` or a scalar; ``-inf`` entries are free.
            ub: upper bounds, shape ``(m,)`` or a scalar; ``+inf`` entries are free.

        Returns:
            The :class:`DenseResult`; ``found`` is False exactly when the QP is
            infeasible (then ``x`` is None).

        Raises:
            DimensionError: if a shape does not match ``m``.
            InvalidParameterError: if an entry is NaN or an infinity where none is allowed.
            SolverError: if the iteration limit is reached, which only numerically
                degenerate data can cause.
        """
        m = self.dim
        q_array = np.asarray(q, dtype=np.float64)
        if q_array.shape != (m,):
            raise DimensionError(f"q: got shape {q_array.shape}, expected shape ({m},)")
        q_list: list[float] = q_array.tolist()
        if not all(map(math.isfinite, q_list)):
            raise InvalidParameterError(f"q: got {q_list}, expected finite values")
        G_array, h_array = _check_rows(G, h, m, ("G", "h"))
        lower = _check_bound(lb, m, "lb", -INF)
        upper = _check_bound(ub, m, "ub", INF)
        if A is None and b is None:
            if m == 1 and G_array.shape[0] <= INTERVAL_ROWS:
                return interval_1d(self._inverse_factor, q_list, G_array, h_array, lower, upper)
            if m == 2:
                return goldfarb_idnani_2d(
                    self._inverse_factor, q_list, G_array, h_array, lower, upper
                )
            if m == 3:
                return goldfarb_idnani_3d(
                    self._inverse_factor, q_list, G_array, h_array, lower, upper
                )
            A_array, b_array = np.empty((0, m)), np.empty(0)
        else:
            A_array, b_array = _check_rows(A, b, m, ("A", "b"))
            if not np.isfinite(b_array).all():
                raise InvalidParameterError(f"b: got {b_array}, expected finite values")
        return goldfarb_idnani(
            self._inverse_factor, q_list, G_array, h_array, A_array, b_array, lower, upper
        )


def solve_dense(
    P: ArrayLike,
    q: ArrayLike,
    G: ArrayLike | None = None,
    h: ArrayLike | None = None,
    A: ArrayLike | None = None,
    b: ArrayLike | None = None,
    lb: ArrayLike | None = None,
    ub: ArrayLike | None = None,
) -> DenseResult:
    """Solve ``min ½ xᵀPx + qᵀx`` s.t. ``Gx ≤ h``, ``Ax = b``, ``lb ≤ x ≤ ub`` exactly.

    The arguments follow ``qpsolvers.Problem`` (dense arrays); see :meth:`DenseQP.solve`.
    This is the raw entry point of the ``"dense"`` backend, usable without qpsolvers.
    When ``P`` stays fixed across calls, :class:`DenseQP` saves its factorisation.

    Returns:
        The :class:`DenseResult` (``found`` False iff the QP is infeasible).
    """
    return DenseQP(P).solve(q, G, h, A=A, b=b, lb=lb, ub=ub)


def _factorised(P: FloatArray) -> DenseQP:
    """A :class:`DenseQP` for ``P``, reused while ``P`` stays the same.

    A safety filter solves with one cost matrix at every step; caching its factorisation
    saves the checks, the Cholesky factorisation and the inverse on each call. The cache
    (:func:`functools.lru_cache`, 8 entries) is keyed on the bytes of ``P`` and is safe to
    share between threads.
    """
    contiguous = np.ascontiguousarray(P, dtype=np.float64)
    return _factorised_bytes(contiguous.shape, contiguous.tobytes())


@functools.lru_cache(maxsize=8)
def _factorised_bytes(shape: tuple[int, ...], data: bytes) -> DenseQP:
    return DenseQP(np.frombuffer(data, dtype=np.float64).reshape(shape))


def solve(problem: Problem) -> Solution:
    """Solve a ``qpsolvers.Problem`` with the dense method, as a ``qpsolvers.Solution``.

    The matrices are read with ``problem.unpack_as_dense()``: ``P``, ``G`` and ``A`` may be
    numpy arrays or ``scipy.sparse.csc_matrix`` (the types ``qpsolvers.Problem`` takes);
    missing constraints are None. ``z``, ``y`` and ``z_box`` follow qpsolvers' conventions;
    ``extras`` holds ``iterations`` and ``active`` (see :class:`DenseResult`).
    ``build_time`` covers the conversion and the factorisation of ``P`` (cached across
    calls with the same ``P``), ``solve_time`` the iteration [s].
    """
    from qpsolvers import Solution

    start = time.perf_counter()
    P, q, G, h, A, b, lb, ub = problem.unpack_as_dense()
    qp = _factorised(P)
    solve_start = time.perf_counter()
    result = qp.solve(q.reshape(-1), G, h, A=A, b=b, lb=lb, ub=ub)
    end = time.perf_counter()
    solution = Solution(problem)
    solution.found = result.found
    solution.extras = {"iterations": result.iterations, "active": result.active}
    if result.x is not None:
        solution.x = result.x
        solution.obj = qp.objective(result.x, q.reshape(-1))
        solution.z = result.multipliers if G is not None else np.empty(0)
        solution.y = result.equality_multipliers if A is not None else np.empty(0)
        bounded = lb is not None or ub is not None
        solution.z_box = result.bound_multipliers if bounded else np.empty(0)
    solution.build_time = solve_start - start
    solution.solve_time = end - solve_start
    return solution


__all__ = [
    "DEPENDENCE_EPS",
    "FEASIBILITY_EPS",
    "INTERVAL_ROWS",
    "NAME",
    "SETTINGS",
    "DenseQP",
    "DenseResult",
    "solve",
    "solve_dense",
]
