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

from hnbf.errors import BackendNotFound, SolverError

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution


AUTO_BACKEND = "dense"
"""What ``backend="auto"`` resolves to.

``"dense"`` is exact (an active-set method, no tolerance to tune), always installed, and
the fastest backend measured on the safety QPs: see ``docs/backends.md``, where it beats
the compiled active-set solvers (daqp, quadprog) because they pay qpsolvers' per-call
conversion overhead, and the interior-point and ADMM solvers by an order of magnitude.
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


def resolve(name: str) -> BackendSpec:
    """Return the spec for ``name`` (``"auto"`` → :data:`AUTO_BACKEND`)."""
    if name == "auto":
        name = AUTO_BACKEND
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


def solve_with_qpsolvers(
    problem: Problem, backend: str, solver: str, settings: Mapping[str, Any]
) -> Solution:
    """Call ``qpsolvers.solve_problem(problem, solver, **settings)``.

    Exceptions from qpsolvers or the solver become :class:`SolverError` (``from`` the
    original), so callers catch one type.
    """
    from qpsolvers import solve_problem

    try:
        return solve_problem(problem, solver=solver, **settings)
    except Exception as error:
        raise SolverError(
            f"{backend}: the solver raised {type(error).__name__}: {error}",
            backend=backend,
            problem=problem,
        ) from error


__all__ = [
    "AUTO_BACKEND",
    "BACKENDS",
    "BackendModule",
    "BackendSpec",
    "available",
    "install_hint",
    "load",
    "not_found",
    "resolve",
    "solve_with_qpsolvers",
]
