"""The backend table: names, packages, install hints, and lazy loading.

Availability is detected with :func:`importlib.util.find_spec`, which locates a package
without executing it, so listing the backends imports no solver. A backend module is
imported the first time :func:`load` is asked for it.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol, cast

import numpy as np

from hnbf.errors import BackendNotFound, SolverError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

    from hnbf._typing import FloatArray


AUTO_PREFERENCE = ("daqp", "dense")
"""What ``backend="auto"`` resolves to: the first installed of these (see :func:`auto_backend`).

Both are exact active-set methods (no stopping tolerance to tune). Through
:func:`hnbf.backends.solve` on a ``qpsolvers.Problem``, DAQP's compiled solver beat the
numpy ``"dense"`` solver by 10–50 % on the LIDAR QPs (docs/backends.md) and both beat the
interior-point and ADMM solvers by one to three orders of magnitude; ``"dense"`` is
always installed. (On the hot path, :class:`hnbf.backends.DenseQP` called directly
without a Problem is several times faster than either.)
"""


@dataclass(frozen=True)
class BackendSpec:
    """One row of the backend table.

    Attributes:
        name: hnbf's name for the backend.
        module: the hnbf module that implements it.
        packages: import names that must be findable for it to be available.
        pip: the ``pip install`` argument that provides it.
        extra: the hnbf extra that provides it, if any (None: a core dependency).
        exact: True for active-set methods, whose answer is exact up to rounding;
            False for interior-point and first-order methods, exact only to their
            stopping tolerances.
        solver: qpsolvers' name for it (None for the native ``"dense"``).
    """

    name: str
    module: str
    packages: tuple[str, ...]
    pip: str
    extra: str | None
    exact: bool
    solver: str | None


BACKENDS: tuple[BackendSpec, ...] = (
    BackendSpec("dense", "hnbf.backends.dense_", (), "hnbf", None, True, None),
    BackendSpec("daqp", "hnbf.backends.daqp_", ("qpsolvers", "daqp"), "daqp", "fast", True, "daqp"),
    BackendSpec(
        "quadprog",
        "hnbf.backends.quadprog_",
        ("qpsolvers", "quadprog"),
        "quadprog",
        "fast",
        True,
        "quadprog",
    ),
    BackendSpec(
        "clarabel",
        "hnbf.backends.clarabel_",
        ("qpsolvers", "clarabel"),
        "clarabel",
        None,
        False,
        "clarabel",
    ),
    BackendSpec("piqp", "hnbf.backends.piqp_", ("qpsolvers", "piqp"), "piqp", None, False, "piqp"),
    BackendSpec(
        "proxsuite",
        "hnbf.backends.proxsuite_",
        ("qpsolvers", "proxsuite"),
        "proxsuite",
        None,
        False,
        "proxqp",
    ),
    BackendSpec(
        "osqp", "hnbf.backends.osqp_", ("qpsolvers", "osqp"), "osqp", "osqp", False, "osqp"
    ),
    BackendSpec(
        "cvxopt",
        "hnbf.backends.cvxopt_",
        ("qpsolvers", "cvxopt"),
        "cvxopt",
        "cvxopt",
        False,
        "cvxopt",
    ),
)
"""Every backend hnbf knows, fastest first (see docs/backends.md for the timings)."""

_BY_NAME = {spec.name: spec for spec in BACKENDS}


class BackendModule(Protocol):
    """What a backend module provides (see the recipe in docs/backends.md)."""

    NAME: str
    SETTINGS: Mapping[str, Any]

    def solve(self, problem: Problem) -> Solution:
        """Solve ``problem``; hnbf.backends.solve checks the answer afterwards."""
        ...


_loaded: dict[str, BackendModule] = {}


def _findable(package: str) -> bool:
    try:
        return importlib.util.find_spec(package) is not None
    except (ImportError, ValueError):
        return False


def is_installed(spec: BackendSpec) -> bool:
    """True if every package the backend needs can be found (nothing is imported)."""
    return all(_findable(package) for package in spec.packages)


def available() -> list[str]:
    """Names of the installed backends, ``"dense"`` first, fastest first."""
    return [spec.name for spec in BACKENDS if is_installed(spec)]


def install_hint(spec: BackendSpec) -> str:
    """The exact command that installs ``spec``'s packages."""
    if spec.extra is None:
        return f'`pip install {spec.pip}` (a core dependency: `pip install "hnbf"` installs it)'
    return f'`pip install {spec.pip}` or `pip install "hnbf[{spec.extra}]"`'


def not_found(name: str) -> BackendNotFound:
    """The BackendNotFound for ``name``: what is installed and how to install the rest."""
    installed = ", ".join(available())
    spec = _BY_NAME.get(name)
    if spec is None:
        known = ", ".join(["auto", *_BY_NAME])
        return BackendNotFound(
            f"QP backend: got {name!r}, expected one of {known}. Installed: {installed}. "
            'Install the optional ones with `pip install "hnbf[fast,osqp,cvxopt]"`'
        )
    return BackendNotFound(
        f"QP backend {name!r} is not installed (installed: {installed}); "
        f"install it with {install_hint(spec)}"
    )


def auto_backend() -> str:
    """The backend ``"auto"`` stands for: the first installed of :data:`AUTO_PREFERENCE`."""
    for name in AUTO_PREFERENCE:
        if is_installed(_BY_NAME[name]):
            return name
    return "dense"


def resolve(name: str) -> BackendSpec:
    """Return the spec for ``name`` (``"auto"`` → :func:`auto_backend`)."""
    if name == "auto":
        name = auto_backend()
    spec = _BY_NAME.get(name)
    if spec is None:
        raise not_found(name)
    return spec


def load(name: str) -> BackendModule:
    """Import the backend module for ``name`` on first use.

    Raises:
        BackendNotFound: if ``name`` is unknown or its packages are not installed.
    """
    module = _loaded.get(name)
    if module is not None:
        return module
    spec = resolve(name)
    if not is_installed(spec):
        raise not_found(spec.name)
    try:
        imported: ModuleType = importlib.import_module(spec.module)
        if spec.solver is not None:
            import qpsolvers

            if spec.solver not in qpsolvers.available_solvers:
                raise ImportError(f"qpsolvers cannot import {spec.solver!r}")
    except ImportError as error:
        raise BackendNotFound(
            f"QP backend {spec.name!r} is installed but failed to import ({error}); "
            f"reinstall it with {install_hint(spec)}"
        ) from error
    module = cast("BackendModule", imported)
    _loaded[spec.name] = module
    _loaded[name] = module
    return module


def _dense(matrix: Any) -> Any:
    if matrix is None:
        return None
    if hasattr(matrix, "toarray"):  # scipy.sparse
        matrix = matrix.toarray()
    return np.asarray(matrix, dtype=np.float64)


def _row_scales(rows: FloatArray, rhs: FloatArray) -> FloatArray:
    """``1 / max(‖row‖∞, |rhs|)`` per row (1 for an all-zero row; infinite rhs ignored)."""
    finite_rhs = np.where(np.isfinite(rhs), np.abs(rhs), 0.0)
    size = np.maximum(np.abs(rows).max(axis=1, initial=0.0), finite_rhs)
    scales: FloatArray = 1.0 / np.where(size > 0.0, size, 1.0)
    return scales


def precondition(problem: Problem) -> tuple[Problem, FloatArray, FloatArray, FloatArray]:
    """Return an equivalent, better scaled QP and the scalings that map back.

    With ``x = D x̃``, ``D = diag(P_jj)^(-1/2)`` (unit curvature along every input) and
    each row of ``G D`` and ``A D`` divided by ``max(‖row‖∞, |rhs|)`` (rows and slacks of
    order one)::

        P̃ = DPD, q̃ = Dq, G̃ = S G D, h̃ = S h, Ã = T A D, b̃ = T b, lb̃ = D⁻¹lb, ub̃ = D⁻¹ub.

    The feasible set and the minimiser are the same (``x* = D x̃*``); the multipliers map
    back as ``z = S z̃``, ``y = T ỹ``, ``z_box = D⁻¹ z̃_box``.

    Returns:
        ``(scaled problem, d, s, t)``: the diagonals of ``D``, ``S`` and ``T``.
    """
    from qpsolvers import Problem

    P, q, G, h, A, b, lb, ub = (_dense(part) for part in problem.unpack())
    diagonal = np.diag(P).copy()
    d = np.where(diagonal > 0.0, 1.0 / np.sqrt(np.where(diagonal > 0.0, diagonal, 1.0)), 1.0)
    s = np.ones(0)
    t = np.ones(0)
    if G is not None:
        G = G * d
        s = _row_scales(G, h)
        G = G * s[:, None]
        h = h * s
    if A is not None:
        A = A * d
        t = _row_scales(A, b)
        A = A * t[:, None]
        b = b * t
    scaled = Problem(
        P * d[:, None] * d[None, :],
        q.reshape(-1) * d,
        G,
        h,
        A,
        b,
        None if lb is None else lb / d,
        None if ub is None else ub / d,
    )
    return scaled, d, s, t


def _as_sparse(problem: Problem) -> Problem:
    """The same QP with ``P``, ``G``, ``A`` as CSC matrices (for sparse-only solvers)."""
    from qpsolvers import Problem
    from scipy import sparse

    P, q, G, h, A, b, lb, ub = problem.unpack()
    return Problem(
        sparse.csc_matrix(P),
        q,
        None if G is None else sparse.csc_matrix(G),
        h,
        None if A is None else sparse.csc_matrix(A),
        b,
        lb,
        ub,
    )


def solve_with_qpsolvers(
    problem: Problem,
    backend: str,
    solver: str,
    settings: Mapping[str, Any],
    *,
    scale: bool = False,
    sparse: bool = False,
) -> Solution:
    """Call ``qpsolvers.solve_problem(problem, solver, **settings)``.

    Args:
        problem: the QP.
        backend: hnbf's name of the backend, for error messages.
        solver: qpsolvers' name of the solver.
        settings: keyword arguments for the solver.
        scale: solve the :func:`precondition` ed problem and map the solution back.
        sparse: hand the solver CSC matrices (solvers that only take sparse input
            otherwise make qpsolvers convert them with a warning on every call).

    Returns:
        The solution; ``Solution.problem`` is always ``problem``.

    Raises:
        SolverError: if qpsolvers or the solver raises (``from`` the original), so
            callers catch one type.
    """
    from qpsolvers import solve_problem

    try:
        to_solve = problem
        if scale:
            to_solve, d, s, t = precondition(problem)
        if sparse:
            to_solve = _as_sparse(to_solve)
        solution = solve_problem(to_solve, solver=solver, **settings)
    except Exception as error:
        raise SolverError(
            f"{backend}: the solver raised {type(error).__name__}: {error}",
            backend=backend,
            problem=problem,
        ) from error
    solution.problem = problem
    if scale:
        restore(solution, d, s, t)
    return solution


def restore(solution: Solution, d: FloatArray, s: FloatArray, t: FloatArray) -> None:
    """Map a solution of the :func:`precondition` ed problem back, in place."""
    if solution.x is not None:
        solution.x = np.asarray(solution.x, dtype=np.float64) * d
    if solution.z is not None and np.size(solution.z) == np.size(s):
        solution.z = np.asarray(solution.z) * s
    if solution.y is not None and np.size(solution.y) == np.size(t):
        solution.y = np.asarray(solution.y) * t
    if solution.z_box is not None and np.size(solution.z_box) == np.size(d):
        solution.z_box = np.asarray(solution.z_box) / d


__all__ = [
    "AUTO_PREFERENCE",
    "BACKENDS",
    "BackendModule",
    "BackendSpec",
    "auto_backend",
    "available",
    "install_hint",
    "load",
    "not_found",
    "precondition",
    "resolve",
    "restore",
    "solve_with_qpsolvers",
]
