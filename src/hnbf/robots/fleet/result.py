"""What :meth:`hnbf.MultiRobotFilter.filter` returns: :class:`MultiRobotResult` and the
status codes behind it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, get_args

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.filtering.result import RECOVERING_STATUSES, Status
from hnbf.robots.fleet.scene import (
    CodeArray,
    IntArray,
    _Rows,
    _Scene,
)

if TYPE_CHECKING:
    pass

_STATUSES: tuple[Status, ...] = get_args(Status)


_CODE: dict[str, int] = {name: code for code, name in enumerate(_STATUSES)}


_STATUS_NAMES = np.array(_STATUSES, dtype="<U13")


OPTIMAL, UNCONSTRAINED = _CODE["optimal"], _CODE["unconstrained"]


BLIND, STALE = _CODE["blind"], _CODE["stale"]


_RECOVERING_CODES = np.array([_CODE[name] for name in RECOVERING_STATUSES], dtype=np.int8)


RELAXED, RECOVERING = _CODE["relaxed"], _CODE["recovering"]


class MultiRobotResult:
    """What :meth:`MultiRobotFilter.filter` did for the N robots.

    The arrays ``h``, ``status``, ``pairs`` and ``active_count`` are built on first read.

    Attributes:
        u: (N, 2) commands ((v [m/s], ω [rad/s]) or (ẋ, ẏ) [m/s]).
        status: (N,) statuses (:data:`hnbf.core.filtering.result.Status`).
        h: (N,) composite barrier values h_i [m²] (NaN for a blind scan's robot; with
            received positions of age a > 0 in the robust path, the lower bound over where
            the others may be, h_lo).
        pairs: (P, 2) almost-active pairs (i < j), in the rule of :mod:`hnbf.robots.multi_robot`.
        pair_h: (P,) their h_ij [m²] (h_lo, the smaller of the two robots' views, with aged
            positions).
        active_count: (N,) almost-active rows of each robot (obstacles and pairs).
        backend: what solved the QP(s).
        solve_time: time spent solving [s].
        detail: why robots were stopped (a ``"stale"`` status), in words; empty otherwise.
    """

    __slots__ = ("_codes", "_count", "_load", "_pairs", "_scene", "_status", "backend",
                 "detail", "solve_time", "u")  # fmt: skip

    def __init__(
        self,
        u: FloatArray,
        codes: CodeArray | None,
        scene: _Scene,
        rows: Callable[[], _Rows],
        backend: str,
        solve_time: float,
        detail: str = "",
    ) -> None:
        self.u = u
        self.detail = detail
        self._scene = scene
        self.backend = backend
        self.solve_time = solve_time
        self._codes = codes  # None: "optimal" where a row was kept, else "unconstrained"
        self._load = rows
        self._status: np.ndarray[Any, np.dtype[np.str_]] | None = None
        self._pairs: IntArray | None = None
        self._count: IntArray | None = None

    @property
    def h(self) -> FloatArray:
        return self._scene.composite()[0]

    @property
    def status(self) -> np.ndarray[Any, np.dtype[np.str_]]:
        if self._status is None:
            codes = self._codes
            if codes is None:
                codes = np.where(self.active_count > 0, OPTIMAL, UNCONSTRAINED)
            # h_i < 0: outside its safe set, "recovering" whatever the QP did (as FilterResult).
            outside = (self.h < 0.0) & np.isin(codes, _RECOVERING_CODES)
            if outside.any():
                codes = np.where(outside, RECOVERING, codes)
            self._status = _STATUS_NAMES[codes]
        return self._status

    @property
    def pairs(self) -> IntArray:
        if self._pairs is None:
            rows = self._load()
            self._pairs = np.column_stack((rows.pi, rows.pj))
        return self._pairs

    @property
    def pair_h(self) -> FloatArray:
        return self._load().pair_h

    @property
    def active_count(self) -> IntArray:
        if self._count is None:
            rows = self._load()
            N = rows.h.shape[0]
            count: IntArray = np.bincount(rows.robot, minlength=N)
            count += np.bincount(rows.pi, minlength=N)
            count += np.bincount(rows.pj, minlength=N)
            self._count = count
        return self._count

    def __repr__(self) -> str:
        return (
            f"MultiRobotResult(n_robots={self.u.shape[0]}, status={self.status.tolist()}, "
            f"pairs={self.pairs.tolist()}, backend={self.backend!r})"
        )
