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
``G``. One input has a closed form (the clipped free minimiser on the interval the rows
leave). Other dimensions, and problems with equalities, use the same method on lists of
floats (``m`` up to a dozen or so), several times slower per step.

Use :func:`solve_dense` for one-off problems. On a hot path where ``P`` is fixed (the
LIDAR filter's ``P = 2 L⁻ᵀL⁻¹``), build a :class:`DenseQP` once: it keeps ``L⁻ᵀ`` and
each :meth:`DenseQP.solve` call starts from it.

The package, one module per role (numpy only; qpsolvers is imported by :func:`solve`
alone, when it is called):

* :mod:`hnbf.backends.dense.api`: :class:`DenseQP`, :func:`solve_dense`, :func:`solve`
  (``qpsolvers.Problem`` → ``qpsolvers.Solution``), argument checks, the kernel dispatch;
* ``_m1``: the m = 1 closed form; ``_m2`` and ``_m3``: the unrolled m = 2 and m = 3
  kernels; ``_general``: the method for any ``m`` and for equalities;
* ``_common``: the tolerances, :class:`DenseResult`, the row scan and the result packing
  that every kernel shares.

The backend module the registry loads, :mod:`hnbf.backends.dense_`, re-exports this API.
"""

from __future__ import annotations

from hnbf.backends.dense.api import (
    DEPENDENCE_EPS,
    FEASIBILITY_EPS,
    NAME,
    SETTINGS,
    DenseQP,
    DenseResult,
    solve,
    solve_dense,
)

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
