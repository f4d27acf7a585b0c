"""Exceptions and warnings raised by hnbf.

Every error derives from :class:`HNBFError` and from the built-in exception that
describes it best, so ``except ValueError`` keeps working for users who do not know
hnbf's hierarchy. Messages follow the pattern "got X, expected Y".
"""

from __future__ import annotations

from typing import Any


class HNBFError(Exception):
    """Base class of every error raised by hnbf."""


class DimensionError(HNBFError, ValueError):
    """An array has the wrong shape or two objects disagree on a dimension."""


class InvalidParameterError(HNBFError, ValueError):
    """A parameter is non-finite, out of range or otherwise unusable."""


class BackendNotFound(HNBFError, LookupError):  # noqa: N818 - public API name
    """A QP backend name is unknown or its package is not installed."""


class SolverError(HNBFError, RuntimeError):
    """A QP backend failed or returned a point that violates the constraints.

    Attributes:
        backend: name of the backend that failed.
        problem: the QP that was being solved (a ``qpsolvers.Problem``), if any.
    """

    def __init__(self, message: str, *, backend: str, problem: Any = None) -> None:
        super().__init__(message)
        self.backend = backend
        self.problem = problem


class InfeasibleError(HNBFError, RuntimeError):
    """The safety QP has no solution and the filter's policy is ``"raise"``.

    Attributes:
        problem: the infeasible QP (a ``qpsolvers.Problem``).
        h: composite barrier value at the state where it happened.
        result: a :class:`~hnbf.FilterResult` with status ``"infeasible"`` holding the
            least-violating input, for callers that want to inspect it.
    """

    def __init__(
        self,
        message: str,
        *,
        problem: Any = None,
        h: float = float("nan"),
        result: Any = None,
    ) -> None:
        super().__init__(message)
        self.problem = problem
        self.h = h
        self.result = result


class SwitchingError(HNBFError, ValueError):
    """A switching time breaks Def. 1 (strictly increasing, finite, τ_1 = t_0)."""


class ScenarioError(HNBFError, ValueError):
    """A scenario file is malformed: unknown or missing key, wrong type, bad number."""


class SensorError(HNBFError, RuntimeError):
    """A sensor input cannot be used safely: a blind or stale scan under ``on_blind="raise"``.

    Attributes:
        status: the fail-safe status that was refused (``"blind"`` or ``"stale"``).
    """

    def __init__(self, message: str, *, status: str) -> None:
        super().__init__(message)
        self.status = status


class ScanIntegrityError(InvalidParameterError):
    """A laser scan's geometry contradicts itself: the beam count does not match
    ``angle_min``, ``angle_max`` and ``angle_increment``, or the beams span more than 2π.

    Such a scan would put obstacles at the wrong angles (a 0.5° scan read as 1° puts an
    obstacle ahead behind the robot), so it is refused rather than filtered.
    """


class BarrierDerivativeError(HNBFError, ValueError):
    """A barrier's gradient or ∂h/∂t disagrees with finite differences of its value.

    Raised by :meth:`hnbf.BarrierCheck.raise_if_failed` and by
    ``SafetyFilter(..., validate=True)``.
    """


class HNBFWarning(UserWarning):
    """Base class of every warning emitted by hnbf."""


class JumpWarning(HNBFWarning):
    """A switch was not admissible: h^k(x(τ_k)) < 0, so Thm. 1 does not cover it."""


class SensorWarning(HNBFWarning):
    """A sensor reading is suspicious, for example a scan that is mostly invalid."""


class MissingExtraWarning(HNBFWarning):
    """An optional extra is not installed, so part of an output was skipped (the message
    names the extra to install, e.g. ``plot`` for the figures of ``hnbf replay``)."""


class CompilationWarning(HNBFWarning):
    """numba is installed but could not compile a kernel: hnbf keeps its NumPy paths (the
    same answers, slower) for the rest of the process."""


__all__ = [
    "BackendNotFound",
    "BarrierDerivativeError",
    "CompilationWarning",
    "DimensionError",
    "HNBFError",
    "HNBFWarning",
    "InfeasibleError",
    "InvalidParameterError",
    "JumpWarning",
    "MissingExtraWarning",
    "ScanIntegrityError",
    "ScenarioError",
    "SensorError",
    "SensorWarning",
    "SolverError",
    "SwitchingError",
]
