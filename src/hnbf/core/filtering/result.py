"""What a safety filter returns: :class:`FilterResult` and its statuses."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers import ActiveSet

Status = Literal["optimal", "relaxed", "infeasible", "unconstrained", "blind", "stale"]
"""Outcome of one filter call.

* ``"optimal"``: the QP was solved; ``u`` is its exact optimum.
* ``"unconstrained"``: no almost-active rows; ``u`` = u_nom (or its projection onto the bounds).
* ``"relaxed"``: the QP was infeasible and a least-violating command was returned.
* ``"infeasible"``: carried by :class:`~hnbf.InfeasibleError` under ``on_infeasible="raise"``.
* ``"blind"``: the sensor does not see enough of where the robot would move; ``u`` is the
  fail-safe command (a stop) unless the filter's policy says otherwise.
* ``"stale"``: the newest measurement is older than the filter allows; ``u`` is a stop.
"""

FAIL_SAFE_STATUSES: frozenset[str] = frozenset({"blind", "stale"})
"""Statuses whose command does not come from the QP but from the fail-safe policy."""


@dataclass(frozen=True)
class FilterResult:
    """What the safety filter did at one call.

    Attributes:
        u: the command to apply, shape (m,); always finite.
        status: see :data:`Status`.
        h: composite barrier value h(x, t) (+inf with no obstacle; NaN when unknown, as for
            a blind scan).
        active: the almost-active set whose rows formed the QP.
        residual: largest violation of the barrier rows and bounds by ``u`` (0 when satisfied).
        slack: (k,) violation of each barrier row by ``u``; non-zero only when relaxed.
        backend: the QP backend that produced ``u``: ``"dense"`` for a relaxed result, whose
            last stage is always solved exactly (:func:`~hnbf.core.filtering.solve_relaxed`), and
            for a QP that the chosen backend called infeasible but the exact dense method
            solved; ``"fail-safe"`` for a blind or stale stop.
        solve_time: time spent in the QP solver(s) alone [s], without the build.
        u_nominal: the nominal input that was filtered.
        detail: why, in words, when the status is not ``"optimal"`` or ``"unconstrained"``
            (empty otherwise).
    """

    u: FloatArray
    status: Status
    h: float
    active: ActiveSet
    residual: float
    slack: FloatArray
    backend: str
    solve_time: float
    u_nominal: FloatArray = field(default_factory=lambda: np.zeros(0))
    detail: str = ""

    @classmethod
    def of(
        cls,
        u: FloatArray,
        status: Status,
        h: float,
        active: ActiveSet,
        residual: float,
        slack: FloatArray,
        backend: str,
        solve_time: float,
        u_nominal: FloatArray,
        detail: str = "",
    ) -> FilterResult:
        """The same result as the constructor, built in one step: a frozen dataclass's
        ``__init__`` sets each field through ``object.__setattr__``, which costs more than
        a filter's bookkeeping on its hot path."""
        result = object.__new__(cls)
        result.__dict__.update(
            u=u, status=status, h=h, active=active, residual=residual, slack=slack,
            backend=backend, solve_time=solve_time, u_nominal=u_nominal, detail=detail,
        )  # fmt: skip
        return result

    @property
    def modified(self) -> bool:
        """Whether the filter changed the nominal input."""
        return bool(self.u_nominal.shape != self.u.shape or np.any(self.u != self.u_nominal))

    @property
    def fail_safe(self) -> bool:
        """Whether ``u`` is the fail-safe command of a blind or stale sensor."""
        return self.status in FAIL_SAFE_STATUSES


__all__ = ["FAIL_SAFE_STATUSES", "FilterResult", "Status"]
