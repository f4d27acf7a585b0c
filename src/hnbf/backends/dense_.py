"""Native exact QP solver: the Goldfarb–Idnani dual active-set method in numpy.

This is hnbf's default backend (``"dense"``). It needs nothing beyond numpy and solves
the strictly convex QP behind the safety filter (QP (11) and its local form (14))

.. math::

    \\min_u \\tfrac12 u^\\top P u + q^\\top u \\quad\\text{s.t.}\\quad
    G u \\le h,\\; A u = b,\\; lb \\le u \\le ub,

with :math:`P \\succ 0` (``P = 2 WᵀW`` for the cost ``‖W(u − u_nom)‖²``), to machine
precision in finitely many steps.

The method (D. Goldfarb and A. Idnani, "A numerically stable dual method for solving
strictly convex quadratic programs", Math. Programming 27, 1983) starts at the
unconstrained minimum ``u = −P⁻¹q``, which is dual feasible, and adds the most violated
constraint one at a time. Every step keeps the multipliers ``λ ≥ 0`` and holds the
working set at equality; the dual objective increases strictly, so no working set
repeats and the method ends after finitely many steps, either at the optimum (every row
satisfied) or with a certificate that the QP is infeasible (a violated row that no
primal or dual step can reach). The factorisation ``J = L⁻ᵀQ`` (``P = LLᵀ``, ``Q`` from
the QR factorisation ``L⁻¹N = QR`` of the working normals ``N``) is updated by Givens
rotations, never recomputed.

Why it is fast at ``m = 2`` and ``m = 3``: the safety QP has two inputs ``u = [v, ω]``
(a unicycle) or three (a quadrotor's or an omnidirectional base's velocity) and at most
``m`` independent active rows, so the ``m × m`` algebra runs on Python floats (numpy's
per-call overhead, about 1 µs, dwarfs a 3 × 3 product) in an unrolled kernel for each of
the two sizes. Each iteration makes exactly one vectorised numpy evaluation of all ``k``
row violations ``G u − h``, so a solve costs a few microseconds plus a term linear in
``k``. Bounds are checked on Python floats as ``2m`` implicit rows, never stacked under
``G``. One input has a closed form (:func:`_interval_1d`: the clipped free minimiser on
the interval the rows leave). Other dimensions, and problems with equalities, use the same
method on lists of floats (``m`` up to a dozen or so), several times slower per step.

Use :func:`solve_dense` for one-off problems. On a hot path where ``P`` is fixed (the
LIDAR filter's ``P = 2 L⁻ᵀL⁻¹``), build a :class:`DenseQP` once: it keeps ``L⁻ᵀ`` and
each :meth:`DenseQP.solve` call starts from it.
"""

from __future__ import annotations

import functools
import math
import time
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.errors import DimensionError, InvalidParameterError, SolverError

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence

    from qpsolvers import Problem, Solution

NAME = "dense"
SETTINGS: Mapping[str, Any] = MappingProxyType({})
"""None: an active-set method has no stopping tolerance to tune (see FEASIBILITY_EPS)."""

FEASIBILITY_EPS = 1e-13
"""Relative violation below which a row counts as satisfied inside the iteration.

The most violated row ``i`` stops the iteration when
``G_i u − h_i ≤ FEASIBILITY_EPS · (1 + |h_i| + Σ_j |G_ij u_j|)``: a few hundred times the
rounding error of evaluating the row, so rounding noise never triggers a step, and the
optimum is exact to ~1e-13 relative to the row's scale.
"""

DEPENDENCE_EPS = 1e-20
"""A new normal counts as linearly dependent on the working set when the squared norm of
its component outside the working set, in the ``L⁻¹`` metric, is below this fraction of
its squared norm (an angle below 1e-10 rad)."""

_BACKEND = NAME
_INF = math.inf
_INTERVAL_ROWS = 64
"""Rows up to which the m = 1 closed form (a Python loop) beats the general kernel's
vectorised passes; measured 7–9 µs against 23–38 µs at 2–12 rows, 125 against 75 µs at 360."""


class DenseResult(NamedTuple):
    """Outcome of the dense Goldfarb–Idnani solve.

    Attributes:
        x: the minimiser ``u*``, or None if the QP is infeasible.
        found: True if ``x`` is the optimum, False if the QP is infeasible.
        iterations: primal and dual steps taken.
        active: indices of the rows of ``G`` in the final working set (held at equality),
            sorted. Active bounds show in ``bound_multipliers``.
        multipliers: Lagrange multipliers ``λ ≥ 0`` of the rows of ``G`` (length ``k``,
            zero outside the working set), with
            ``P x + q + Gᵀλ + Aᵀν + z_box = 0``.
        bound_multipliers: ``z_box`` (length ``m``): positive where ``x_j = ub_j`` is
            active, negative where ``x_j = lb_j`` is active, zero otherwise (the sign
            convention of ``qpsolvers.Solution.z_box``).
        equality_multipliers: ``ν`` for the rows of ``A`` (any sign).
    """

    x: FloatArray | None
    found: bool
    iterations: int
    active: tuple[int, ...]
    multipliers: FloatArray
    bound_multipliers: FloatArray
    equality_multipliers: FloatArray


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


def _bad_h(value: float) -> InvalidParameterError:
    return InvalidParameterError(
        f"h: got an entry {value} (a row that can never hold), expected finite values or +inf"
    )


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
        lower = _check_bound(lb, m, "lb", -_INF)
        upper = _check_bound(ub, m, "ub", _INF)
        if A is None and b is None:
            if m == 1 and G_array.shape[0] <= _INTERVAL_ROWS:
                return _interval_1d(self._inverse_factor, q_list, G_array, h_array, lower, upper)
            if m == 2:
                return _goldfarb_idnani_2d(
                    self._inverse_factor, q_list, G_array, h_array, lower, upper
                )
            if m == 3:
                return _goldfarb_idnani_3d(
                    self._inverse_factor, q_list, G_array, h_array, lower, upper
                )
            A_array, b_array = np.empty((0, m)), np.empty(0)
        else:
            A_array, b_array = _check_rows(A, b, m, ("A", "b"))
            if not np.isfinite(b_array).all():
                raise InvalidParameterError(f"b: got {b_array}, expected finite values")
        return _goldfarb_idnani(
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


def _dense_array(matrix: Any) -> FloatArray | None:
    if matrix is None:
        return None
    if hasattr(matrix, "toarray"):  # scipy.sparse, without importing scipy here
        matrix = matrix.toarray()
    return np.asarray(matrix, dtype=np.float64)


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

    ``z``, ``y`` and ``z_box`` follow qpsolvers' conventions; ``extras`` holds
    ``iterations`` and ``active`` (see :class:`DenseResult`). ``build_time`` covers the
    conversion and the factorisation of ``P`` (cached across calls with the same ``P``),
    ``solve_time`` the iteration [s].
    """
    from qpsolvers import Solution

    start = time.perf_counter()
    P, q, G, h, A, b, lb, ub = (_dense_array(part) for part in problem.unpack())
    if P is None or q is None:
        raise InvalidParameterError("problem: got no P or q, expected both")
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


def _iteration_limit(iterations: int) -> SolverError:
    return SolverError(
        f"dense: got {iterations} active-set iterations, expected far fewer; the QP data "
        "are numerically degenerate (near-duplicate rows or a nearly singular P); scale "
        "or deduplicate the rows",
        backend=_BACKEND,
    )


def _infeasible(iterations: int, k: int, m: int, n_eq: int) -> DenseResult:
    return DenseResult(None, False, iterations, (), np.zeros(k), np.zeros(m), np.zeros(n_eq))


def _result(
    x: list[float],
    iterations: int,
    working: list[int],
    u: list[float],
    k: int,
    m: int,
    n_eq: int,
) -> DenseResult:
    """Pack the final working set and multipliers (ids as in :func:`_goldfarb_idnani`)."""
    multipliers = np.zeros(k)
    bound_multipliers = np.zeros(m)
    equality_multipliers = np.zeros(n_eq)
    active: list[int] = []
    for c, value in zip(working, u, strict=True):
        if c < 0:
            equality_multipliers[-1 - c] = value
        elif c < k:
            multipliers[c] = value if value > 0.0 else 0.0
            active.append(c)
        elif c < k + m:
            bound_multipliers[c - k] = value if value > 0.0 else 0.0
        else:
            bound_multipliers[c - k - m] = -value if value > 0.0 else 0.0
    active.sort()
    return DenseResult(
        np.array(x),
        True,
        iterations,
        tuple(active),
        multipliers,
        bound_multipliers,
        equality_multipliers,
    )


def _most_violated_row(
    G: FloatArray, h: FloatArray, point: Sequence[float], working: list[int], eps: float
) -> tuple[int, float, list[float], float]:
    """The row of ``G u ≤ h`` outside the working set that ``u`` violates most.

    Returns ``(i, G_i u − h_i, G_i, h_i)``, or ``i = −1`` when the worst row holds within
    ``eps (1 + |h_i| + Σ_j |G_ij u_j|)``. One vectorised pass over the rows; the rows held
    at equality are masked only when rounding makes one of them the largest.

    Raises:
        InvalidParameterError: if ``h`` holds NaN or −inf (a row that can never hold).
    """
    violations = G.dot(point)
    violations -= h
    i = int(violations.argmax())
    value = float(violations[i])
    if not value < _INF:  # NaN or +inf: argmax always surfaces them
        raise _bad_h(float(h[i]))
    while value > 0.0:
        row: list[float] = G[i].tolist()
        h_i = float(h[i])
        scale = 1.0 + abs(h_i) + sum([abs(g * x) for g, x in zip(row, point, strict=True)])
        if value <= eps * scale:
            break
        if i not in working:
            return i, value, row, h_i
        # Rounding noise on a row held at equality: look past the working set.
        violations[[c for c in working if 0 <= c < G.shape[0]]] = -_INF
        i = int(violations.argmax())
        value = float(violations[i])
    return -1, 0.0, [], 0.0


def _interval_1d(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """The m = 1 QP in closed form: u* = clip(−q/p, lower, upper), for up to 64 rows.

    One input (a cruise controller's acceleration) leaves the rows g_i u ≤ h_i an interval:
    lower = max(lb, max_{g_i<0} h_i/g_i) and upper = min(ub, min_{g_i>0} h_i/g_i). The
    minimiser of ½pu² + qu over it is the clipped free minimiser; the bound that clips it
    holds the multiplier −(pu + q)/g_i (or ∓(pu + q) for ub, lb). The answer is checked with
    the iteration's row tolerance, which also decides rows with g_i = 0 and an empty interval
    (infeasible). Ids and multipliers are those of :func:`_goldfarb_idnani`.
    """
    k = G.shape[0]
    p = 1.0 / J0[0][0] ** 2
    free = -q[0] / p
    lower, upper = lb[0], ub[0]
    lower_id, upper_id = k + 1, k
    if k:
        # Python floats: a one-input filter has a handful of rows.
        for i, (g_i, h_i) in enumerate(zip(G[:, 0].tolist(), h.tolist(), strict=True)):
            if not h_i > -_INF:  # NaN or −inf: a row that can never hold
                raise _bad_h(h_i)
            if g_i > 0.0 and h_i / g_i < upper:
                upper, upper_id = h_i / g_i, i
            elif g_i < 0.0 and h_i / g_i > lower:
                lower, lower_id = h_i / g_i, i
    u = min(max(free, lower), upper)
    eps = FEASIBILITY_EPS
    for g_i, h_i in zip(G[:, 0].tolist(), h.tolist(), strict=True):
        if g_i * u - h_i > eps * (1.0 + abs(h_i) + abs(g_i * u)):
            return _infeasible(1, k, 1, 0)
    if u - ub[0] > eps * (1.0 + abs(ub[0])) or lb[0] - u > eps * (1.0 + abs(lb[0])):
        return _infeasible(1, k, 1, 0)
    gradient = p * u + q[0]
    if u == upper and free > upper:
        multiplier = -gradient / float(G[upper_id, 0]) if upper_id < k else -gradient
        return _result([u], 1, [upper_id], [multiplier], k, 1, 0)
    if u == lower and free < lower:
        multiplier = -gradient / float(G[lower_id, 0]) if lower_id < k else gradient
        return _result([u], 1, [lower_id], [multiplier], k, 1, 0)
    return _result([u], 0, [], [], k, 1, 0)


def _goldfarb_idnani_2d(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """:func:`_goldfarb_idnani` unrolled for ``m = 2`` without equalities (the hot path).

    ``J = [[j00, j01], [j10, j11]]`` and the upper-triangular ``R = [[r00, r01], [0, r11]]``
    live in local floats; the working set holds at most two rows.
    """
    (j00, j01), (j10, j11) = J0
    q0, q1 = q
    w0 = j00 * q0 + j10 * q1
    w1 = j01 * q0 + j11 * q1
    x0 = -(j00 * w0 + j01 * w1)
    x1 = -(j10 * w0 + j11 * w1)
    lb0, lb1 = lb
    ub0, ub1 = ub
    k = G.shape[0]
    r00 = r01 = r11 = 0.0
    working: list[int] = []
    working_rows: list[tuple[float, float, float]] = []
    u: list[float] = []
    iq = 0
    iterations = 0
    max_iterations = 50 + 10 * (k + 4)
    eps = FEASIBILITY_EPS

    while True:
        # Step 1: the most violated constraint, one vectorised pass over the rows of G.
        p = -1
        worst = 0.0
        n0 = n1 = c0 = 0.0
        if k:
            i, value, row, h_i = _most_violated_row(G, h, (x0, x1), working, eps)
            if i >= 0:
                p, worst, n0, n1, c0 = i, value, -row[0], -row[1], h_i
        if ub0 < _INF:
            value = x0 - ub0
            if value > worst and value > eps * (1.0 + abs(ub0)) and k not in working:
                p, worst, n0, n1, c0 = k, value, -1.0, 0.0, ub0
        if ub1 < _INF:
            value = x1 - ub1
            if value > worst and value > eps * (1.0 + abs(ub1)) and k + 1 not in working:
                p, worst, n0, n1, c0 = k + 1, value, 0.0, -1.0, ub1
        if lb0 > -_INF:
            value = lb0 - x0
            if value > worst and value > eps * (1.0 + abs(lb0)) and k + 2 not in working:
                p, worst, n0, n1, c0 = k + 2, value, 1.0, 0.0, -lb0
        if lb1 > -_INF:
            value = lb1 - x1
            if value > worst and value > eps * (1.0 + abs(lb1)) and k + 3 not in working:
                p, worst, n0, n1, c0 = k + 3, value, 0.0, 1.0, -lb1
        if p < 0:
            if iq:
                # Project onto the working set, δ = −J₁R⁻ᵀs, to remove the rounding drift
                # of the accumulated steps (the multipliers move by −R⁻¹R⁻ᵀs to match).
                m0, m1, c = working_rows[0]
                y0 = (m0 * x0 + m1 * x1 + c) / r00
                if iq == 1:
                    x0 -= j00 * y0
                    x1 -= j10 * y0
                    u[0] -= y0 / r00
                else:
                    m0, m1, c = working_rows[1]
                    y1 = (m0 * x0 + m1 * x1 + c - r01 * y0) / r11
                    x0 -= j00 * y0 + j01 * y1
                    x1 -= j10 * y0 + j11 * y1
                    w1 = y1 / r11
                    u[1] -= w1
                    u[0] -= (y0 - r01 * w1) / r00
            return _result([x0, x1], iterations, working, u, k, 2, 0)

        slack = -worst
        u_plus = 0.0
        while True:
            # Step 2: move primal and dual until p holds or a working multiplier hits zero.
            iterations += 1
            if iterations > max_iterations:
                raise _iteration_limit(iterations)
            d0 = j00 * n0 + j10 * n1
            d1 = j01 * n0 + j11 * n1
            partial = _INF
            leaving = -1
            if iq == 0:
                z0 = j00 * d0 + j01 * d1
                z1 = j10 * d0 + j11 * d1
                outside = d0 * d0 + d1 * d1
            elif iq == 1:
                z0 = j01 * d1
                z1 = j11 * d1
                outside = d1 * d1
                rho0 = d0 / r00
                if rho0 > 0.0:
                    partial, leaving = u[0] / rho0, 0
            else:
                z0 = z1 = outside = 0.0
                rho1 = d1 / r11
                rho0 = (d0 - r01 * rho1) / r00
                if rho0 > 0.0:
                    partial, leaving = u[0] / rho0, 0
                if rho1 > 0.0 and u[1] / rho1 < partial:
                    partial, leaving = u[1] / rho1, 1
            dependent = outside <= DEPENDENCE_EPS * (d0 * d0 + d1 * d1)
            full = _INF if dependent else -slack / outside
            t = full if full < partial else partial
            if t == _INF:
                return _infeasible(iterations, k, 2, 0)
            if iq:
                u[0] -= t * rho0
                if iq == 2:
                    u[1] -= t * rho1
            u_plus += t
            if not dependent:
                x0 += t * z0
                x1 += t * z1
                if full <= partial:
                    # Add p: rotate d onto J's first free column; d[:iq+1] is R's new column.
                    if iq == 0:
                        if d1 != 0.0:
                            hyp = math.hypot(d0, d1)
                            cos, sin = d0 / hyp, d1 / hyp
                            j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                            j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                            r00 = hyp
                        else:
                            r00 = d0
                        iq = 1
                    else:
                        r01, r11 = d0, d1
                        iq = 2
                    working.append(p)
                    working_rows.append((n0, n1, c0))
                    u.append(u_plus)
                    break
            # Drop the blocking row `leaving`, keeping R upper triangular.
            working.pop(leaving)
            working_rows.pop(leaving)
            u.pop(leaving)
            if iq == 2 and leaving == 0:
                if r11 != 0.0:
                    hyp = math.hypot(r01, r11)
                    cos, sin = r01 / hyp, r11 / hyp
                    j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                    j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                    r00 = hyp
                else:
                    r00 = r01
            iq -= 1
            if not dependent:
                slack = n0 * x0 + n1 * x1 + c0


def _goldfarb_idnani_3d(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """:func:`_goldfarb_idnani` unrolled for ``m = 3`` without equalities.

    Three inputs are a quadrotor's or an omnidirectional base's velocity command. ``J``
    (3 × 3) and the upper-triangular ``R`` live in local floats and the working set holds
    at most three rows; the steps, constraint ids and tolerances are those of the general
    kernel, whose per-step list arithmetic costs several times more at this size.
    """
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = J0
    q0, q1, q2 = q
    w0 = j00 * q0 + j10 * q1 + j20 * q2
    w1 = j01 * q0 + j11 * q1 + j21 * q2
    w2 = j02 * q0 + j12 * q1 + j22 * q2
    x0 = -(j00 * w0 + j01 * w1 + j02 * w2)
    x1 = -(j10 * w0 + j11 * w1 + j12 * w2)
    x2 = -(j20 * w0 + j21 * w1 + j22 * w2)
    k = G.shape[0]
    # Bound rows (id, j, c₀, n): u_j ≤ ub_j is n = −e_j, c₀ = ub_j; −u_j ≤ −lb_j is n = e_j,
    # c₀ = −lb_j (the ids of the general kernel).
    unit = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    bounds = [(k + j, j, ub[j], (-unit[j][0], -unit[j][1], -unit[j][2]))
              for j in range(3) if ub[j] < _INF]  # fmt: skip
    bounds += [(k + 3 + j, j, -lb[j], unit[j]) for j in range(3) if lb[j] > -_INF]
    r00 = r01 = r02 = r11 = r12 = r22 = 0.0
    working: list[int] = []
    working_rows: list[tuple[float, float, float, float]] = []
    u: list[float] = []
    iq = 0
    iterations = 0
    max_iterations = 50 + 10 * (k + 6)
    eps = FEASIBILITY_EPS

    while True:
        # Step 1: the most violated constraint, one vectorised pass over the rows of G.
        p = -1
        worst = 0.0
        n0 = n1 = n2 = c0 = 0.0
        if k:
            i, value, row, h_i = _most_violated_row(G, h, (x0, x1, x2), working, eps)
            if i >= 0:
                p, worst, n0, n1, n2, c0 = i, value, -row[0], -row[1], -row[2], h_i
        if bounds:
            point = (x0, x1, x2)
            for index, j, c, normal in bounds:
                value = -normal[j] * point[j] - c  # aᵀu − b with a = −n, b = c₀
                if value > worst and value > eps * (1.0 + abs(c)) and index not in working:
                    p, worst, c0 = index, value, c
                    n0, n1, n2 = normal
        if p < 0:
            if iq:
                # Project onto the working set, δ = −J₁R⁻ᵀs, to remove the rounding drift
                # of the accumulated steps (the multipliers move by −R⁻¹R⁻ᵀs to match).
                m0, m1, m2, c = working_rows[0]
                y0 = (m0 * x0 + m1 * x1 + m2 * x2 + c) / r00
                y1 = y2 = 0.0
                if iq >= 2:
                    m0, m1, m2, c = working_rows[1]
                    y1 = (m0 * x0 + m1 * x1 + m2 * x2 + c - r01 * y0) / r11
                if iq == 3:
                    m0, m1, m2, c = working_rows[2]
                    y2 = (m0 * x0 + m1 * x1 + m2 * x2 + c - r02 * y0 - r12 * y1) / r22
                x0 -= j00 * y0 + j01 * y1 + j02 * y2
                x1 -= j10 * y0 + j11 * y1 + j12 * y2
                x2 -= j20 * y0 + j21 * y1 + j22 * y2
                # v = R⁻¹y on the first iq entries.
                if iq == 1:
                    u[0] -= y0 / r00
                elif iq == 2:
                    v1 = y1 / r11
                    u[1] -= v1
                    u[0] -= (y0 - r01 * v1) / r00
                else:
                    v2 = y2 / r22
                    v1 = (y1 - r12 * v2) / r11
                    u[2] -= v2
                    u[1] -= v1
                    u[0] -= (y0 - r01 * v1 - r02 * v2) / r00
            return _result([x0, x1, x2], iterations, working, u, k, 3, 0)

        slack = -worst
        u_plus = 0.0
        while True:
            # Step 2: move primal and dual until p holds or a working multiplier hits zero.
            iterations += 1
            if iterations > max_iterations:
                raise _iteration_limit(iterations)
            d0 = j00 * n0 + j10 * n1 + j20 * n2
            d1 = j01 * n0 + j11 * n1 + j21 * n2
            d2 = j02 * n0 + j12 * n1 + j22 * n2
            # z = J[:, iq:] d[iq:] and the rates r = R⁻¹ d[:iq] of the working multipliers.
            rho0 = rho1 = rho2 = 0.0
            if iq == 0:
                z0 = j00 * d0 + j01 * d1 + j02 * d2
                z1 = j10 * d0 + j11 * d1 + j12 * d2
                z2 = j20 * d0 + j21 * d1 + j22 * d2
                outside = d0 * d0 + d1 * d1 + d2 * d2
            elif iq == 1:
                z0 = j01 * d1 + j02 * d2
                z1 = j11 * d1 + j12 * d2
                z2 = j21 * d1 + j22 * d2
                outside = d1 * d1 + d2 * d2
                rho0 = d0 / r00
            elif iq == 2:
                z0 = j02 * d2
                z1 = j12 * d2
                z2 = j22 * d2
                outside = d2 * d2
                rho1 = d1 / r11
                rho0 = (d0 - r01 * rho1) / r00
            else:
                z0 = z1 = z2 = outside = 0.0
                rho2 = d2 / r22
                rho1 = (d1 - r12 * rho2) / r11
                rho0 = (d0 - r01 * rho1 - r02 * rho2) / r00
            partial = _INF
            leaving = -1
            if iq >= 1 and rho0 > 0.0:
                partial, leaving = u[0] / rho0, 0
            if iq >= 2 and rho1 > 0.0 and u[1] / rho1 < partial:
                partial, leaving = u[1] / rho1, 1
            if iq == 3 and rho2 > 0.0 and u[2] / rho2 < partial:
                partial, leaving = u[2] / rho2, 2
            dependent = outside <= DEPENDENCE_EPS * (d0 * d0 + d1 * d1 + d2 * d2)
            full = _INF if dependent else -slack / outside
            t = full if full < partial else partial
            if t == _INF:
                return _infeasible(iterations, k, 3, 0)
            if iq >= 1:
                u[0] -= t * rho0
                if iq >= 2:
                    u[1] -= t * rho1
                    if iq == 3:
                        u[2] -= t * rho2
            u_plus += t
            if not dependent:
                x0 += t * z0
                x1 += t * z1
                x2 += t * z2
                if full <= partial:
                    # Add p: rotate d[iq:] onto d[iq] by Givens rotations of J's columns
                    # (last pair first); d[:iq+1] is then R's new column.
                    if iq <= 1 and d2 != 0.0:
                        hyp = math.hypot(d1, d2)
                        cos, sin = d1 / hyp, d2 / hyp
                        j01, j02 = cos * j01 + sin * j02, cos * j02 - sin * j01
                        j11, j12 = cos * j11 + sin * j12, cos * j12 - sin * j11
                        j21, j22 = cos * j21 + sin * j22, cos * j22 - sin * j21
                        d1 = hyp
                    if iq == 0:
                        if d1 != 0.0:
                            hyp = math.hypot(d0, d1)
                            cos, sin = d0 / hyp, d1 / hyp
                            j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                            j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                            j20, j21 = cos * j20 + sin * j21, cos * j21 - sin * j20
                            d0 = hyp
                        r00 = d0
                    elif iq == 1:
                        r01, r11 = d0, d1
                    else:
                        r02, r12, r22 = d0, d1, d2
                    iq += 1
                    working.append(p)
                    working_rows.append((n0, n1, n2, c0))
                    u.append(u_plus)
                    break
            # Drop the blocking row `leaving`: delete its column of R; Givens rotations of
            # R's rows (the same on J's columns) make the upper Hessenberg rest triangular.
            working.pop(leaving)
            working_rows.pop(leaving)
            u.pop(leaving)
            if leaving == 0 and iq == 2:
                # R's column is now (r01, r11): rotate rows 0, 1.
                if r11 != 0.0:
                    hyp = math.hypot(r01, r11)
                    cos, sin = r01 / hyp, r11 / hyp
                    j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                    j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                    j20, j21 = cos * j20 + sin * j21, cos * j21 - sin * j20
                    r00 = hyp
                else:
                    r00 = r01
            elif leaving == 0 and iq == 3:
                # Columns (r01, r11, 0) and (r02, r12, r22): rotate rows 0, 1, then rows 1, 2.
                if r11 != 0.0:
                    hyp = math.hypot(r01, r11)
                    cos, sin = r01 / hyp, r11 / hyp
                    j00, j01 = cos * j00 + sin * j01, cos * j01 - sin * j00
                    j10, j11 = cos * j10 + sin * j11, cos * j11 - sin * j10
                    j20, j21 = cos * j20 + sin * j21, cos * j21 - sin * j20
                    r00, r01, r11 = hyp, cos * r02 + sin * r12, cos * r12 - sin * r02
                else:
                    r00, r01, r11 = r01, r02, r12
                if r22 != 0.0:
                    hyp = math.hypot(r11, r22)
                    cos, sin = r11 / hyp, r22 / hyp
                    j01, j02 = cos * j01 + sin * j02, cos * j02 - sin * j01
                    j11, j12 = cos * j11 + sin * j12, cos * j12 - sin * j11
                    j21, j22 = cos * j21 + sin * j22, cos * j22 - sin * j21
                    r11 = hyp
            elif leaving == 1 and iq == 3:
                # Columns (r00, 0, 0) and (r02, r12, r22): rotate rows 1, 2.
                r01 = r02
                if r22 != 0.0:
                    hyp = math.hypot(r12, r22)
                    cos, sin = r12 / hyp, r22 / hyp
                    j01, j02 = cos * j01 + sin * j02, cos * j02 - sin * j01
                    j11, j12 = cos * j11 + sin * j12, cos * j12 - sin * j11
                    j21, j22 = cos * j21 + sin * j22, cos * j22 - sin * j21
                    r11 = hyp
                else:
                    r11 = r12
            # Dropping the last column leaves the leading block of R as it is.
            iq -= 1
            if not dependent:
                slack = n0 * x0 + n1 * x1 + n2 * x2 + c0


def _goldfarb_idnani(
    J0: list[list[float]],
    q: list[float],
    G: FloatArray,
    h: FloatArray,
    A: FloatArray,
    b: FloatArray,
    lb: list[float],
    ub: list[float],
) -> DenseResult:
    """The Goldfarb–Idnani iteration on checked data, any ``m`` (see the module docstring).

    Constraint ids: ``0 ≤ c < k`` is row ``c`` of ``G``; ``k + j`` is ``x_j ≤ ub_j``;
    ``k + m + j`` is ``−x_j ≤ −lb_j``; ``−1 − i`` is equality ``i``. Each constraint
    ``aᵀx ≤ β`` is handled as ``nᵀx + c₀ ≥ 0`` with ``n = −a``, ``c₀ = β``, which makes
    the multipliers those of ``Px + q + Σ λ a = 0``.
    """
    m = len(q)
    k = G.shape[0]
    n_eq = A.shape[0]
    rng = range(m)
    J = [row[:] for row in J0]
    # Unconstrained minimum x = −P⁻¹q = −J Jᵀ q.
    w = [sum([J[i][j] * q[i] for i in rng]) for j in rng]
    x = [-sum([J[i][j] * w[j] for j in rng]) for i in rng]

    R = [[0.0] * m for _ in rng]
    working: list[int] = []
    u: list[float] = []
    iq = 0
    iterations = 0
    max_iterations = 50 + 10 * (k + 2 * m + n_eq)
    eps = FEASIBILITY_EPS

    def normal(c: int) -> tuple[list[float], float]:
        if c < 0:
            return [-value for value in A[-1 - c].tolist()], float(b[-1 - c])
        if c < k:
            return [-value for value in G[c].tolist()], float(h[c])
        if c < k + m:
            return [-1.0 if i == c - k else 0.0 for i in rng], ub[c - k]
        return [1.0 if i == c - k - m else 0.0 for i in rng], -lb[c - k - m]

    def row_tolerance(n: list[float], c0: float) -> float:
        return eps * (1.0 + abs(c0) + sum([abs(n[j] * x[j]) for j in rng]))

    def most_violated() -> tuple[int, float]:
        """Return ``(id, violation)`` of the worst row outside the working set, or -1."""
        held = set(working)
        p, worst = -1, 0.0
        if k:
            i, value, _, _ = _most_violated_row(G, h, x, working, eps)
            if i >= 0:
                p, worst = i, value
        for j in rng:
            value = x[j] - ub[j]
            if value > worst and k + j not in held and value > eps * (1.0 + abs(ub[j])):
                p, worst = k + j, value
            value = lb[j] - x[j]
            if value > worst and k + m + j not in held and value > eps * (1.0 + abs(lb[j])):
                p, worst = k + m + j, value
        return p, worst

    def step_directions(
        n: list[float],
    ) -> tuple[list[float], list[float], list[float], float, float]:
        # d = Jᵀn; z = J[:, iq:] d[iq:] (primal direction in the working set's null space);
        # r = R⁻¹ d[:iq] (rate at which the working multipliers decrease).
        d = [sum([J[i][j] * n[i] for i in rng]) for j in rng]
        z = [sum([J[i][j] * d[j] for j in range(iq, m)]) for i in rng]
        r = [0.0] * iq
        for i in range(iq - 1, -1, -1):
            acc = d[i]
            row = R[i]
            for j in range(i + 1, iq):
                acc -= row[j] * r[j]
            r[i] = acc / row[i]
        outside = sum([d[j] * d[j] for j in range(iq, m)])
        total = sum([value * value for value in d])
        return d, z, r, outside, total

    def add(d: list[float]) -> None:
        nonlocal iq
        # Rotate d[iq:] onto its first entry (columns iq.. of J); d[:iq+1] is R's new column.
        for j in range(m - 1, iq, -1):
            a, c = d[j - 1], d[j]
            if c == 0.0:
                continue
            hyp = math.hypot(a, c)
            cos, sin = a / hyp, c / hyp
            d[j - 1], d[j] = hyp, 0.0
            for row in J:
                left, right = row[j - 1], row[j]
                row[j - 1] = cos * left + sin * right
                row[j] = cos * right - sin * left
        for i in range(iq + 1):
            R[i][iq] = d[i]
        iq += 1

    def drop(position: int) -> None:
        nonlocal iq
        working.pop(position)
        u.pop(position)
        for row in R[:iq]:
            del row[position]
            row.append(0.0)
        iq -= 1
        # R is upper Hessenberg from `position` on; Givens rotations on its rows (and the
        # same rotations on J's columns) make it triangular again.
        for j in range(position, iq):
            a, c = R[j][j], R[j + 1][j]
            if c == 0.0:
                continue
            hyp = math.hypot(a, c)
            cos, sin = a / hyp, c / hyp
            top, bottom = R[j], R[j + 1]
            for col in range(j, iq):
                left, right = top[col], bottom[col]
                top[col] = cos * left + sin * right
                bottom[col] = cos * right - sin * left
            bottom[j] = 0.0
            for row in J:
                left, right = row[j], row[j + 1]
                row[j] = cos * left + sin * right
                row[j + 1] = cos * right - sin * left

    def project_onto_working_set() -> None:
        # δ = −J₁R⁻ᵀs removes the rounding drift of the accumulated steps from the rows
        # held at equality; the multipliers move by −R⁻¹R⁻ᵀs to keep stationarity.
        y = [0.0] * iq
        for i in range(iq):
            n, c0 = normal(working[i])
            acc = sum([n[j] * x[j] for j in rng]) + c0
            for j in range(i):
                acc -= R[j][i] * y[j]
            y[i] = acc / R[i][i]
        for i in rng:
            x[i] -= sum([J[i][j] * y[j] for j in range(iq)])
        for i in range(iq - 1, -1, -1):
            acc = y[i]
            for j in range(i + 1, iq):
                acc -= R[i][j] * y[j]
            y[i] = acc / R[i][i]
            u[i] -= y[i]

    # Equalities first: full steps of either sign, never dropped afterwards.
    n_working_eq = 0
    for i in range(n_eq):
        iterations += 1
        n, c0 = normal(-1 - i)
        d, z, r, outside, total = step_directions(n)
        slack = sum([n[j] * x[j] for j in rng]) + c0
        if outside <= DEPENDENCE_EPS * total:
            if abs(slack) <= row_tolerance(n, c0):
                continue  # redundant: implied by the equalities already held
            return _infeasible(iterations, k, m, n_eq)
        t = -slack / outside
        for j in rng:
            x[j] += t * z[j]
        for j in range(iq):
            u[j] -= t * r[j]
        add(d)
        working.append(-1 - i)
        u.append(t)
        n_working_eq += 1

    while True:
        p, worst = most_violated()
        if p < 0:
            project_onto_working_set()
            return _result(x, iterations, working, u, k, m, n_eq)
        n, c0 = normal(p)
        slack = -worst
        u_plus = 0.0
        while True:
            # Step 2: move primal and dual until p holds or a working multiplier hits zero.
            iterations += 1
            if iterations > max_iterations:
                raise _iteration_limit(iterations)
            d, z, r, outside, total = step_directions(n)
            partial, leaving = _INF, -1
            for j in range(n_working_eq, iq):
                if r[j] > 0.0 and u[j] / r[j] < partial:
                    partial, leaving = u[j] / r[j], j
            dependent = outside <= DEPENDENCE_EPS * total
            full = _INF if dependent else -slack / outside
            t = min(partial, full)
            if t == _INF:
                return _infeasible(iterations, k, m, n_eq)
            for j in range(iq):
                u[j] -= t * r[j]
            u_plus += t
            if not dependent:
                for j in rng:
                    x[j] += t * z[j]
                if full <= partial:
                    add(d)
                    working.append(p)
                    u.append(u_plus)
                    break
            drop(leaving)
            slack = sum([n[j] * x[j] for j in rng]) + c0


__all__ = [
    "DEPENDENCE_EPS",
    "FEASIBILITY_EPS",
    "NAME",
    "SETTINGS",
    "DenseQP",
    "DenseResult",
    "solve",
    "solve_dense",
]
