"""Higher-order barriers for relative degree two (beyond the paper; issue 14).

The paper proves its results for barriers whose rows the input can move, L_g h ≠ 0
(relative degree one). For a double integrator or a unicycle driven by its acceleration, a
barrier on the position has L_g h ≡ 0: the QP row of h is 0·u ≥ b, which the filter names
(``FilterResult.detail``) but cannot use. The usual remedy (exponential / higher-order
control barrier functions: Nguyen & Sreenath 2016, Xiao & Belta 2019) is one more derivative:

    ψ(x, t) = ḣ + α₁(h) = ∇hᵀ f(x) + ∂h/∂t + α₁(h),

whose derivative ψ̇ = ∇ψᵀ (f + g u) + ∂ψ/∂t does depend on u, with

    ∇ψ = ∇²h f + (∂f/∂x)ᵀ ∇h + ∇(∂h/∂t) + α₁'(h) ∇h,
    ∂ψ/∂t = ∇(∂h/∂t)ᵀ f + ∂²h/∂t² + α₁'(h) ∂h/∂t.

:class:`HigherOrderBarrier` is that ψ as a :class:`~hnbf.Barrier` on the full state: a tree of
the same shape as h (negations pushed to the leaves), with every smooth component w_i = s_i h_i
(a leaf, one point of a point set) replaced by its own ψ_i. A
:class:`~hnbf.SafetyFilter` over it gives one row per almost-active ψ_i,
∇ψ_iᵀ(f + g u) + ∂ψ_i/∂t ≥ −α₂(·), with α₂ prescribed by the barrier. What this proves, and
what is only usual practice, is in docs/theory.md ("Higher-order barriers").

Derivatives. The leaves give their Hessians (analytic for disks, half-spaces, point sets and
moving leaves; ``hessian=`` or central differences for a :class:`~hnbf.SmoothBarrier`, see
:meth:`~hnbf.SmoothLeaf.hessian`); ∂f/∂x is the system's ``jacobian(x)`` when it has one
(:class:`~hnbf.core.systems.DoubleIntegrator`, :class:`~hnbf.core.systems.DynamicUnicycle`), else
central differences (:func:`~hnbf.core.systems.drift_jacobian`); α₁' is exact for
:class:`~hnbf.core.class_k.Power`, else a central difference. :func:`hnbf.check_barrier` on a
:class:`HigherOrderBarrier` compares every ∇ψ_i and ∂ψ_i/∂t with finite differences of ψ_i.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not
from hnbf.core.barriers.leaves import (
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SmoothLeaf,
    pair_gradients,
)
from hnbf.core.barriers.mapped import IdentityMap, MappedBarrier
from hnbf.core.barriers.moving import MovingPointSetBarrier
from hnbf.core.class_k import ClassKFunction, Power, as_class_k
from hnbf.core.systems import CoordinateMap, check_system, drift_jacobian, dynamics
from hnbf.errors import DimensionError, InvalidParameterError

if TYPE_CHECKING:
    from hnbf.core.synthesis import SafetyFilter
    from hnbf.core.systems import ControlAffineSystem

__all__ = ["RELATIVE_DEGREE_TOLERANCE", "HigherOrderBarrier"]

RELATIVE_DEGREE_TOLERANCE = 1e-9
"""‖L_g h_i‖ above this times max(1, ‖∇h_i‖ ‖g‖) means relative degree one: ψ is refused."""

_STEP = float(np.finfo(np.float64).eps ** (1.0 / 3.0))


@dataclass(frozen=True)
class _Block:
    """Components [start, stop) of one leaf or point set, signed and mapped by p = M x."""

    start: int
    stop: int
    op: str  # "min" or "max": how a point set's components combine under its sign
    sign: float
    matrix: FloatArray | None  # M (p, n); None for the identity
    leaf: Barrier
    path: LeafPath


@dataclass(frozen=True)
class _Node:
    op: str
    children: tuple[_Node | _Block, ...]


def _alpha_arrays(alpha: ClassKFunction, w: FloatArray) -> tuple[FloatArray, FloatArray]:
    """α(w) and α'(w), exact for a power, else evaluated point by point (central differences)."""
    if isinstance(alpha, Power):
        p = alpha.p
        value: FloatArray = alpha.gamma * w**p
        slope: FloatArray = (
            alpha.gamma * p * w ** (p - 1) if p > 1 else np.full_like(w, alpha.gamma)
        )
        if alpha.recovery:  # min(γ w^p, κ w) below 0: slope κ where the line is below
            line = (w < 0.0) & (alpha.recovery * w < value)
            value = np.where(line, alpha.recovery * w, value)
            slope = np.where(line, alpha.recovery, slope)
        return value, slope
    values = np.array([alpha(float(v)) for v in w.tolist()])
    slopes = np.empty_like(w)
    for i, v in enumerate(w.tolist()):
        step = _STEP * max(1.0, abs(v))
        slopes[i] = (alpha(v + step) - alpha(v - step)) / (2.0 * step)
    return values, slopes


class HigherOrderBarrier(Barrier):
    """ψ = ḣ + α₁(h) of a relative-degree-two barrier h, as a barrier for the safety filter.

    Each smooth component w_i = s_i h_i of ``barrier`` becomes ψ_i = L_f w_i + ∂w_i/∂t + α₁(w_i),
    and ψ is the tree of h with the ψ_i in place of the w_i (min and max nodes, negations
    pushed to the components). Its almost-active rows are those of the paper's rule applied to
    the ψ values; each gives the row ∇ψ_iᵀ(f + g u) + ∂ψ_i/∂t ≥ −α₂(·), with α₂ prescribed
    (it overrides the filter's ``alpha``). :meth:`safety_filter` builds that filter.

    h ≥ 0 is kept from initial states with h ≥ 0 and ψ_i ≥ 0 for every component (ψ ≥ 0 for a
    conjunction) when h is a single leaf or a conjunction; for ∨ and ¬ of several components it
    is the usual practice, not a theorem (docs/theory.md).

    Supported trees: ∧, ∨, ¬ of :class:`~hnbf.SmoothLeaf` leaves (disks, half-spaces, user
    barriers, moving disks), :class:`~hnbf.PointSetBarrier`,
    :class:`~hnbf.MovingPointSetBarrier` and :class:`~hnbf.PairwiseSeparationBarrier` (robots
    kept apart), under linear maps (:class:`~hnbf.core.barriers.IdentityMap`,
    :class:`~hnbf.core.systems.CoordinateMap`). A
    :class:`~hnbf.HybridBarrier` is not (build one higher-order barrier per mode).

    Args:
        barrier: h, on the state (``barrier.dim`` = n) or on the system's position (then
            ``system.position_map`` maps it, as for :class:`~hnbf.core.systems.DoubleIntegrator`).
        system: the control-affine system.
        alphas: (α₁, α₂), class-K functions or positive gains (γ for α(h) = γh) [1/s].

    Raises:
        InvalidParameterError: for a tree it cannot differentiate twice, a bad α, or (at a
            call) a component with L_g h ≠ 0 (relative degree one: use h itself).
        DimensionError: if the barrier fits neither the state nor the system's position.

    Example:
        >>> import numpy as np, hnbf
        >>> from hnbf.core.systems import DoubleIntegrator
        >>> system = DoubleIntegrator(2)
        >>> psi = hnbf.HigherOrderBarrier(hnbf.DiskBarrier([2.0, 0.0], 0.5), system, alphas=(2, 2))
        >>> safety = psi.safety_filter()
        >>> x = np.array([0.0, 0.0, 1.0, 0.0])  # at the origin, 1 m/s towards the disk
        >>> round(psi.value(x), 6)  # ψ = 2 (p − c)ᵀ ṗ + α₁ h = −4 + 2·3.75
        3.5
        >>> bool(safety.filter(x, [0.0, 0.0]).u[0] <= 0.0)  # brakes
        True
    """

    __slots__ = ("_alpha1", "_alpha2", "_barrier", "_count", "_root", "_system")

    def __init__(
        self,
        barrier: Barrier,
        system: ControlAffineSystem,
        alphas: tuple[ClassKFunction | float, ClassKFunction | float],
    ) -> None:
        self._system = check_system(system)
        if not isinstance(barrier, Barrier):
            raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
        n = self._system.state_dim
        if barrier.dim != n:
            position = getattr(self._system, "position_map", None)
            if position is None or getattr(position, "output_dim", None) != barrier.dim:
                raise DimensionError(
                    f"barrier: got dimension {barrier.dim}, expected the state's {n} or a "
                    f"system with a position_map of that dimension ({self._system!r} has none)"
                )
            barrier = MappedBarrier(barrier, position)
        self._barrier = barrier
        try:
            first, second = alphas
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"alphas: got {alphas!r}, expected a pair (α₁, α₂) of class-K functions"
            ) from error
        self._alpha1 = as_class_k(first)
        self._alpha2 = as_class_k(second)
        self._count = 0
        self._root = self._flatten(barrier, 1.0, None, ())

    # ------------------------------------------------------------------ the tree
    def _flatten(
        self, node: Barrier, sign: float, matrix: FloatArray | None, path: LeafPath
    ) -> _Node | _Block:
        if isinstance(node, Not):
            return self._flatten(node.child, -sign, matrix, path)
        if isinstance(node, MappedBarrier):
            position = node.position_map
            if not isinstance(position, IdentityMap | CoordinateMap):
                raise InvalidParameterError(
                    f"barrier: got a map {position!r}, expected a linear one (IdentityMap, "
                    "hnbf.core.systems.CoordinateMap): the second derivatives of other maps are "
                    "not taken"
                )
            inner = np.asarray(position.jacobian(np.zeros(position.state_dim)), dtype=np.float64)
            combined = inner if matrix is None else inner @ matrix
            return self._flatten(node.inner, sign, combined, path)
        if isinstance(node, AllOf | AnyOf):
            op = "min" if isinstance(node, AllOf) == (sign > 0.0) else "max"
            return _Node(
                op,
                tuple(
                    self._flatten(child, sign, matrix, (*path, index))
                    for index, child in enumerate(node.children)
                ),
            )
        if isinstance(node, SmoothLeaf):
            size = 1
        elif isinstance(node, PointSetBarrier | MovingPointSetBarrier | PairwiseSeparationBarrier):
            size = len(node)
        else:
            raise InvalidParameterError(
                f"barrier: got {node!r} in the tree, expected ∧, ∨, ¬ and linear maps of smooth "
                "leaves, point sets and pairwise separations (a HybridBarrier: one "
                "HigherOrderBarrier per mode)"
            )
        start = self._count
        self._count += size
        op = "min" if sign > 0.0 else "max"
        return _Block(start, self._count, op, sign, matrix, node, path)

    def _blocks(self, node: _Node | _Block) -> Iterator[_Block]:
        if isinstance(node, _Block):
            yield node
        else:
            for child in node.children:
                yield from self._blocks(child)

    # ------------------------------------------------------------------ properties
    @property
    def barrier(self) -> Barrier:
        """h, on the full state."""
        return self._barrier

    @property
    def system(self) -> ControlAffineSystem:
        """The control-affine system."""
        return self._system

    @property
    def alphas(self) -> tuple[ClassKFunction, ClassKFunction]:
        """(α₁, α₂)."""
        return self._alpha1, self._alpha2

    @property
    def dim(self) -> int:
        return int(self._system.state_dim)

    def class_k_at(self, t: float) -> Callable[[float], float] | None:
        return self._alpha2

    def leaves(self) -> Iterator[tuple[LeafPath, Barrier]]:
        return self._barrier.leaves()

    def safety_filter(self, **options: Any) -> SafetyFilter:
        """``SafetyFilter(system, self, alpha=α₂, **options)``: the filter on ψ̇ ≥ −α₂(ψ)."""
        from hnbf.core.synthesis import SafetyFilter

        return SafetyFilter(self._system, self, alpha=self._alpha2, **options)

    # ------------------------------------------------------------------ ψ and its rows
    def _lie_derivative(
        self, gradients: FloatArray, hessian_drift: FloatArray, drift: FloatArray, jac: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """L_f w_i = ∇w_iᵀ f and its gradient ∇²w_i f + (∂f/∂x)ᵀ ∇w_i, for (k, n) ∇w_i."""
        gradient: FloatArray = hessian_drift + gradients @ jac
        return gradients @ drift, gradient

    def _components(self, x: FloatArray, t: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(ψ_i (N,), ∇ψ_i (N, n), ∂ψ_i/∂t (N,)) of every component, in tree order."""
        n = self.dim
        drift, gain = dynamics(self._system, x)
        jac = drift_jacobian(self._system, x)
        count = self._count
        w, wt, wtt = np.empty(count), np.empty(count), np.empty(count)
        grad, grad_t, hess_f = np.empty((count, n)), np.empty((count, n)), np.empty((count, n))
        for block in self._blocks(self._root):
            m = block.matrix
            p = x if m is None else m @ x
            rows = slice(block.start, block.stop)
            leaf, s = block.leaf, block.sign
            if isinstance(leaf, SmoothLeaf):
                h, g_p = leaf._value(p, t), leaf._gradient(p, t)
                h_t, g_t = leaf._time_derivative(p, t), leaf._time_gradient(p, t)
                hess, h_tt = leaf._hessian(p, t), leaf._time_curvature(p, t)
                values, gradients, times = np.array([h]), g_p[None, :], np.array([h_t])
                time_gradients, curvatures = g_t[None, :], np.array([h_tt])
                hessian_full = hess if m is None else m.T @ hess @ m
                hessian_drift = hessian_full @ drift
            elif isinstance(leaf, PairwiseSeparationBarrier):
                # h_ij = ‖p_i − p_j‖² − d_ij²: ∇h_ij = ±2(p_i − p_j) in p_i's and p_j's
                # columns, ∇²h_ij constant (component_hessians), no time dependence.
                # ∇²h_ij f = 2(f_i − f_j) in p_i's columns and its negative in p_j's, formed
                # without the (P, n, n) Hessians.
                values, delta = leaf._components(p)
                size = values.shape[0]
                first, second = leaf.pair_columns
                gradients = pair_gradients(2.0 * delta, first, second, leaf.dim)
                times, curvatures = np.zeros(size), np.zeros(size)
                time_gradients = np.zeros((size, leaf.dim))
                moved = drift if m is None else m @ drift  # the points' drift
                hessian_drift = pair_gradients(
                    2.0 * (moved[first] - moved[second]), first, second, leaf.dim
                )
                if m is not None:
                    hessian_drift = hessian_drift @ m
            else:
                assert isinstance(leaf, PointSetBarrier | MovingPointSetBarrier)
                if isinstance(leaf, MovingPointSetBarrier):
                    centres, speeds = leaf.points_at(t), leaf.velocities
                else:
                    centres, speeds = leaf.points, np.zeros_like(leaf.points)
                delta = p - centres
                values = np.einsum("ij,ij->i", delta, delta) - leaf.radius * leaf.radius
                gradients = 2.0 * delta
                times = -2.0 * np.einsum("ij,ij->i", delta, speeds)
                time_gradients = -2.0 * speeds
                curvatures = 2.0 * np.einsum("ij,ij->i", speeds, speeds)
                eye = leaf.component_hessian
                hessian_full = eye if m is None else m.T @ eye @ m
                hessian_drift = hessian_full @ drift
            if m is not None:
                gradients, time_gradients = gradients @ m, time_gradients @ m
            w[rows], wt[rows], wtt[rows] = s * values, s * times, s * curvatures
            grad[rows], grad_t[rows] = s * gradients, s * time_gradients
            hess_f[rows] = s * hessian_drift
        self._check_relative_degree(grad, gain, x)
        lie, lie_gradient = self._lie_derivative(grad, hess_f, drift, jac)
        alpha, slope = _alpha_arrays(self._alpha1, w)
        psi = lie + wt + alpha
        psi_gradient = lie_gradient + grad_t + slope[:, None] * grad
        psi_time = grad_t @ drift + wtt + slope * wt
        return psi, psi_gradient, psi_time

    def _check_relative_degree(
        self, gradients: FloatArray, gain: FloatArray, x: FloatArray
    ) -> None:
        if not gradients.shape[0]:
            return
        gains = np.abs(gradients @ gain).max(axis=1)
        scale = np.maximum(1.0, np.abs(gradients).max(axis=1) * max(1.0, float(np.abs(gain).max())))
        bad = np.flatnonzero(gains > RELATIVE_DEGREE_TOLERANCE * scale)
        if bad.shape[0]:
            raise InvalidParameterError(
                f"HigherOrderBarrier: got L_g h = {(gradients @ gain)[bad[0]].tolist()} ≠ 0 at "
                f"x = {x.tolist()} for component {int(bad[0])}, expected 0 (relative degree two); "
                "a barrier the input moves directly belongs in SafetyFilter as it is"
            )

    def _reduce(self, node: _Node | _Block, psi: FloatArray, memo: dict[int, float]) -> float:
        key = id(node)
        if key in memo:
            return memo[key]
        if isinstance(node, _Block):
            values = psi[node.start : node.stop]
            if not values.shape[0]:
                value = math.inf if node.op == "min" else -math.inf
            else:
                value = float(values.min() if node.op == "min" else values.max())
        else:
            children = [self._reduce(child, psi, memo) for child in node.children]
            value = min(children) if node.op == "min" else max(children)
        memo[key] = value
        return value

    def _value(self, x: FloatArray, t: float) -> float:
        return self._reduce(self._root, self._components(x, t)[0], {})

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        psi, gradient, time = self._components(x, t)
        memo: dict[int, float] = {}
        value = self._reduce(self._root, psi, memo)
        if rows.root is None:
            rows.root = sign * value
        center = sign * rows.root  # the root's ψ in this node's signed values
        kept: list[int] = []
        leaves: list[LeafPath] = []
        self._walk(self._root, psi, memo, center, eps, kept, leaves)
        start = len(rows)
        index = np.array(kept, dtype=np.intp)
        rows.add(
            sign * psi[index],
            sign * gradient[index],
            sign * time[index],
            [(*path, *leaf) for leaf in leaves],
        )
        rows.prescribe(start, self._alpha2)
        return value

    def _walk(
        self,
        node: _Node | _Block,
        psi: FloatArray,
        memo: dict[int, float],
        center: float,
        eps: float,
        kept: list[int],
        leaves: list[LeafPath],
    ) -> None:
        if isinstance(node, _Block):
            chosen = np.flatnonzero(np.abs(psi[node.start : node.stop] - center) <= eps)
            kept.extend((node.start + chosen).tolist())
            points = not isinstance(node.leaf, SmoothLeaf)
            leaves.extend((*node.path, int(i)) if points else node.path for i in chosen)
            return
        for child in node.children:
            if abs(self._reduce(child, psi, memo) - center) <= eps:
                self._walk(child, psi, memo, center, eps, kept, leaves)

    def __repr__(self) -> str:
        return (
            f"HigherOrderBarrier({self._barrier!r}, {self._system!r}, "
            f"alphas=({self._alpha1!r}, {self._alpha2!r}))"
        )
