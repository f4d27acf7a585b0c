"""The backend table: names, packages, install hints, and lazy loading.

Availability is detected with :func:`importlib.util.find_spec`, which locates a package
without executing it, so listing the backends imports no solver. A backend module is
imported the first time :func:`load` is asked for it. How a backend module calls a solver
through qpsolvers (preconditioning, sparse input, error wrapping) is not the registry's
business: that is :mod:`hnbf.backends._bridge`.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass
from types import ModuleType
from typing import TYPE_CHECKING, Any, Protocol, cast

from hnbf.errors import BackendNotFound

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution


AUTO_PREFERENCE = ("daqp", "dense")
"""What ``backend="auto"`` resolves to: the first installed of these (see :func:`auto_backend`).

Both are exact active-set methods (no stopping tolerance to tune). Through
:func:`hnbf.backends.solve` on a ``qpsolvers.Problem``, DAQP's compiled solver beat the
numpy ``"dense"`` solver by 10–50 % on the LIDAR QPs (docs/backends.md) and both beat the
interior-point and ADMM solvers by one to three orders of magnitude; ``"dense"`` is
always installed. (On the hot path, :class:`hnbf.backends.DenseQP` called directly
without a Problem is several times faster than either.)
"""


@dataclass(frozen=True, kw_only=True)
class BackendSpec:
    """One row of the backend table, built with keyword arguments only.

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
    BackendSpec(
        name="dense",
        module="hnbf.backends.dense_",
        packages=(),
        pip="hnbf",
        extra=None,
        exact=True,
        solver=None,
    ),
    BackendSpec(
        name="daqp",
        module="hnbf.backends.daqp_",
        packages=("qpsolvers", "daqp"),
        pip="daqp",
        extra="fast",
        exact=True,
        solver="daqp",
    ),
    BackendSpec(
        name="quadprog",
        module="hnbf.backends.quadprog_",
        packages=("qpsolvers", "quadprog"),
        pip="quadprog",
        extra="fast",
        exact=True,
        solver="quadprog",
    ),
    BackendSpec(
        name="clarabel",
        module="hnbf.backends.clarabel_",
        packages=("qpsolvers", "clarabel"),
        pip="clarabel",
        extra=None,
        exact=False,
        solver="clarabel",
    ),
    BackendSpec(
        name="piqp",
        module="hnbf.backends.piqp_",
        packages=("qpsolvers", "piqp"),
        pip="piqp",
        extra=None,
        exact=False,
        solver="piqp",
    ),
    BackendSpec(
        name="proxsuite",
        module="hnbf.backends.proxsuite_",
        packages=("qpsolvers", "proxsuite"),
        pip="proxsuite",
        extra=None,
        exact=False,
        solver="proxqp",
    ),
    BackendSpec(
        name="osqp",
        module="hnbf.backends.osqp_",
        packages=("qpsolvers", "osqp"),
        pip="osqp",
        extra="osqp",
        exact=False,
        solver="osqp",
    ),
    BackendSpec(
        name="cvxopt",
        module="hnbf.backends.cvxopt_",
        packages=("qpsolvers", "cvxopt"),
        pip="cvxopt",
        extra="cvxopt",
        exact=False,
        solver="cvxopt",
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
            from hnbf.backends._bridge import require_solver

            require_solver(spec.solver)
    except ImportError as error:
        raise BackendNotFound(
            f"QP backend {spec.name!r} is installed but failed to import ({error}); "
            f"reinstall it with {install_hint(spec)}"
        ) from error
    module = cast("BackendModule", imported)
    _loaded[spec.name] = module
    _loaded[name] = module
    return module


__all__ = [
    "AUTO_PREFERENCE",
    "BACKENDS",
    "BackendModule",
    "BackendSpec",
    "auto_backend",
    "available",
    "install_hint",
    "is_installed",
    "load",
    "not_found",
    "resolve",
]
