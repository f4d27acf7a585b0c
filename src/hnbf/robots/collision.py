"""Composable collision avoidance from piecewise-constant measurements (paper Sec. III-B, Alg. 1).

A sensor or a map delivers a finite point set M(τ_k) at each switching time τ_k. On
[τ_k, τ_{k+1}) the robot must keep the point p = φ(x) at least d from every m_i ∈ M(τ_k):

    h_i^k(x) = ‖φ(x) − m_i‖² − d²,   h^k = ⋀_i h_i^k = min_i h_i^k          (eq. (9))

and h(x, t) = h^k(x) on [τ_k, τ_{k+1}) is a candidate CHNBF (eq. (10), Thm. 2). Alg. 1 then
filters a nominal input through the QP (11) over the almost-active points I_ε^k(x):

    u = argmin ‖G(u − u_nom)‖²  s.t.  ∇h_i^kᵀ (f(x) + g(x)u) ≥ −α^k(h^k(x)),  i ∈ I_ε^k(x).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.leaves import PointSetBarrier
from hnbf.core.barriers.mapped import IdentityMap, MappedBarrier, PositionMap
from hnbf.core.hybrid import ClassK, HybridBarrier, Jump
from hnbf.errors import DimensionError, SwitchingError

if TYPE_CHECKING:
    from qpsolvers import Problem

    from hnbf.core.synthesis import FilterResult, InfeasiblePolicy, SafetyFilter
    from hnbf.core.systems import ControlAffineSystem


class CollisionAvoidance:
    """Alg. 1: collision-free control of a control-affine system from point measurements.

    Feed each new measurement with :meth:`update` (a switch of the hybrid barrier, eq. (10))
    and filter the nominal input with :meth:`filter` at every control step. The first
    :meth:`update` sets t_0 = τ_1.

    Args:
        system: the control-affine system ẋ = f(x) + g(x)u (eq. (1)), any object with ``f``,
            ``g``, ``state_dim`` and ``input_dim``.
        position_map: the point p = φ(x) that must avoid the measurements, e.g.
            :class:`~hnbf.core.barriers.OffsetPointMap` for a unicycle; ``None`` means p = x.
        safe_distance: d in eq. (9) [m], the distance p keeps from every point (d ≥ r + l for a
            robot of radius r whose point p is l ahead of its centre, Sec. IV-A). The default
            0.2 m is the value of the paper's experiment (Sec. V).
        alpha: extended class-K α^k used on every interval unless :meth:`update` gives one (a
            positive number γ means α(h) = γh).
        eps: almost-active margin ε ≥ 0 [m²], the units of h.
        weight: objective weight G (m, m); identity by default.
        input_bounds: (lower, upper) input limits, enforced inside the QP.
        backend: QP backend name, see :func:`hnbf.backends.available`.
        on_infeasible: ``"raise"``, ``"relax"`` or ``"brake"``, see :class:`~hnbf.SafetyFilter`.

    Raises:
        DimensionError: if the position map's state dimension is not the system's.
        InvalidParameterError: if a parameter is invalid (checked here, before any measurement).
    """

    def __init__(
        self,
        system: ControlAffineSystem,
        position_map: PositionMap | None = None,
        safe_distance: float = 0.2,
        *,
        alpha: ClassK | float,
        eps: float,
        weight: ArrayLike | None = None,
        input_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        backend: str = "auto",
        on_infeasible: InfeasiblePolicy = "raise",
    ) -> None:
        from hnbf.core.synthesis import SafetyFilter
        from hnbf.core.systems import check_system

        self._system = check_system(system)
        if position_map is None:
            position_map = IdentityMap(self._system.state_dim)
        self._identity = isinstance(position_map, IdentityMap)
        # p, the dimension of the measured points (MappedBarrier checks it against the map).
        self._point_dim = int(getattr(position_map, "output_dim", self._system.state_dim))
        probe_inner = PointSetBarrier(np.zeros((0, self._point_dim)), 0.0)
        probe: Barrier = MappedBarrier(probe_inner, position_map)
        if probe.dim != self._system.state_dim:
            raise DimensionError(
                f"position_map: got state dimension {probe.dim}, expected the system's "
                f"{self._system.state_dim}"
            )
        self._map = position_map
        self._safe_distance = as_scalar(safe_distance, "safe_distance", nonnegative=True)
        # One filter over the hybrid barrier, built here so that a bad parameter fails at
        # once; the first measurement's τ becomes t_0 (Def. 1).
        self._barrier = HybridBarrier(dim=self._system.state_dim)
        self._filter = SafetyFilter(
            self._system,
            self._barrier,
            alpha=alpha,
            eps=eps,
            weight=weight,
            input_bounds=input_bounds,
            backend=backend,
            on_infeasible=on_infeasible,
        )

    @property
    def system(self) -> ControlAffineSystem:
        """The controlled system."""
        return self._system

    @property
    def position_map(self) -> PositionMap:
        """The map φ from the state to the avoiding point p."""
        return self._map

    @property
    def safe_distance(self) -> float:
        """d of eq. (9) [m]."""
        return self._safe_distance

    @property
    def alpha(self) -> ClassK:
        """The default class-K function α."""
        return self._filter.alpha

    @property
    def eps(self) -> float:
        """Almost-active margin ε [m²]."""
        return self._filter.eps

    def _require_measurement(self) -> tuple[HybridBarrier, SafetyFilter]:
        if not len(self._barrier):
            raise SwitchingError(
                "CollisionAvoidance has no measurement yet: call update(t0, points) first"
            )
        return self._barrier, self._filter

    @property
    def barrier(self) -> HybridBarrier:
        """The hybrid barrier h of eq. (10), one mode per measurement.

        Raises:
            SwitchingError: before the first :meth:`update`.
        """
        return self._require_measurement()[0]

    @property
    def safety_filter(self) -> SafetyFilter:
        """The QP filter over :attr:`barrier`, built once with the object."""
        return self._require_measurement()[1]

    @property
    def jumps(self) -> list[Jump]:
        """One :class:`~hnbf.Jump` per measurement (empty before the first)."""
        return self._barrier.jumps

    @property
    def switching_times(self) -> tuple[float, ...]:
        """The measurement times (τ_1, …, τ_K) [s]."""
        return self._barrier.switching_times

    @staticmethod
    def _points(points: ArrayLike, dim: int) -> FloatArray:
        array = np.asarray(points, dtype=np.float64)
        if array.size == 0:
            return np.zeros((0, dim))
        return as_matrix(array, "points", (None, dim))

    def update(
        self,
        tau: float,
        points: ArrayLike,
        state: ArrayLike | None = None,
        *,
        alpha: ClassK | float | None = None,
        warn: bool = True,
    ) -> Jump:
        """A new measurement M(τ_k): switch to h^k = ⋀_i (‖φ(x) − m_i‖² − d²) at τ_k.

        Args:
            tau: measurement time τ_k [s]; the first one is t_0, later ones strictly increase.
            points: (N_k, p) points m_i to avoid, in the frame of φ(x); an empty set means no
                constraint on this interval.
            state: the state x(τ_k), shape (n,), to check the jump h^k(x(τ_k)) ≥ 0.
            alpha: α^k for this interval; ``None`` uses the constructor's α.
            warn: emit :class:`~hnbf.JumpWarning` for an inadmissible jump (see
                :meth:`hnbf.HybridBarrier.switch`); ``False`` leaves it to the caller.

        Returns:
            The recorded :class:`~hnbf.Jump`.

        Raises:
            SwitchingError: if ``tau`` breaks Def. 1.
            DimensionError: if ``points`` is not (N, p) or ``state`` is not (n,).

        Warns:
            JumpWarning: if a point lies closer than d to φ(x(τ_k)) (an inadmissible jump)
                and ``warn``.
        """
        leaf = PointSetBarrier(self._points(points, self._point_dim), self._safe_distance)
        mode: Barrier = leaf if self._identity else MappedBarrier(leaf, self._map)
        return self._barrier._switch(tau, mode, alpha, state, warn=warn)

    def filter(self, x: ArrayLike, u_nom: ArrayLike, t: float) -> FilterResult:
        """Alg. 1 at (x, t): the input closest to ``u_nom`` that satisfies QP (11).

        Args:
            x: state, shape (n,).
            u_nom: nominal input u_k^nom(x), shape (m,).
            t: time [s], t ≥ t_0; selects the measurement M(τ_k) with t ∈ [τ_k, τ_{k+1}).

        Returns:
            The :class:`~hnbf.FilterResult`.

        Raises:
            SwitchingError: before the first :meth:`update` or for t < t_0.
            InfeasibleError: if the QP is infeasible and ``on_infeasible="raise"``.
        """
        return self._require_measurement()[1].filter(x, u_nom, t)

    def build(self, x: ArrayLike, u_nom: ArrayLike, t: float) -> Problem:
        """The QP (11) at (x, t) as a ``qpsolvers.Problem``, without solving it."""
        return self._require_measurement()[1].build(x, u_nom, t)

    def __repr__(self) -> str:
        return (
            f"CollisionAvoidance({self._system!r}, {self._map!r}, "
            f"safe_distance={self._safe_distance:g}, {len(self.switching_times)} measurements)"
        )


__all__ = ["CollisionAvoidance"]
