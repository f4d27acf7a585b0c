"""What a safety filter returns: :class:`FilterResult` and its statuses."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers import ActiveSet

Status = Literal[
    "optimal", "relaxed", "infeasible", "unconstrained", "blind", "stale", "recovering"
]
"""Outcome of one filter call.

* ``"optimal"``: the QP was solved; ``u`` is its exact optimum.
* ``"unconstrained"``: no almost-active rows; ``u`` = u_nom (or its projection onto the bounds).
* ``"relaxed"``: the QP was infeasible and a least-violating command was returned.
* ``"infeasible"``: carried by :class:`~hnbf.InfeasibleError` under ``on_infeasible="raise"``.
* ``"blind"``: the sensor does not see enough of where the robot would move; ``u`` is the
  fail-safe command (a stop) unless the filter's policy says otherwise.
* ``"stale"``: the newest measurement is older than the filter allows; ``u`` is a stop.
* ``"recovering"``: h(x, t) < 0 at the call: the robot is already outside its safe set, and
  ``u`` is the QP's command, which pushes h back up at the rate the rows ask (−α(h) > 0).
  It replaces ``"optimal"``, ``"unconstrained"`` and ``"relaxed"`` whenever h < 0, so that no
  call outside the safe set reads as normal; ``detail`` gives h. A QP that was also
  infeasible keeps that news: :attr:`FilterResult.relaxed` is True, ``slack`` is non-zero and
  ``detail`` says "relaxed". Blind, stale and infeasible (raised) calls keep their status.
"""

RECOVERING_STATUSES: frozenset[str] = frozenset({"optimal", "unconstrained", "relaxed"})
"""Statuses that become ``"recovering"`` when the call's h is negative."""


def recovering_detail(h: float, status: str, detail: str) -> str:
    """The ``detail`` of a ``"recovering"`` result: h, and what the status would have been."""
    note = f"h = {h:.6g} < 0: the robot is outside its safe set"
    if status == "relaxed":
        return f"{note}; relaxed: {detail or 'the safety QP is infeasible; least violation'}"
    return f"{note}; {detail}" if detail else note


_new = object.__new__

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
        if h < 0.0 and status in RECOVERING_STATUSES:
            detail = recovering_detail(h, status, detail)
            status = "recovering"
        result = _new(cls)
        fields = result.__dict__  # item stores: a third of the cost of dict.update(**kwargs)
        fields["u"] = u
        fields["status"] = status
        fields["h"] = h
        fields["active"] = active
        fields["residual"] = residual
        fields["slack"] = slack
        fields["backend"] = backend
        fields["solve_time"] = solve_time
        fields["u_nominal"] = u_nominal
        fields["detail"] = detail
        return result

    def __post_init__(self) -> None:
        if self.h < 0.0 and self.status in RECOVERING_STATUSES:
            object.__setattr__(self, "detail", recovering_detail(self.h, self.status, self.detail))
            object.__setattr__(self, "status", "recovering")

    @property
    def relaxed(self) -> bool:
        """Whether ``u`` is a least-violation command of an infeasible QP: status
        ``"relaxed"``, or ``"recovering"`` with a violated row (non-zero ``slack``)."""
        return self.status == "relaxed" or (
            self.status == "recovering" and bool(np.any(self.slack > 0.0))
        )

    @property
    def modified(self) -> bool:
        """Whether the filter changed the nominal input."""
        return bool(self.u_nominal.shape != self.u.shape or np.any(self.u != self.u_nominal))

    @property
    def fail_safe(self) -> bool:
        """Whether ``u`` is the fail-safe command of a blind or stale sensor."""
        return self.status in FAIL_SAFE_STATUSES


__all__ = [
    "FAIL_SAFE_STATUSES",
    "RECOVERING_STATUSES",
    "FilterResult",
    "Status",
    "recovering_detail",
]
