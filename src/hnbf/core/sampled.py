"""Sampled-data safety: a command held for a control period, applied after a latency.

The paper's guarantee (Thms. 1–2) is in continuous time. A robot computes u_k from the state
x_k at t_k and holds it (zero-order hold) on [t_k + τ, t_k + τ + T], T the control period and τ
the latency from measurement to actuation [s]. This module turns each almost-active row of the
continuous filter into a row that keeps h ≥ 0 at every instant of that interval.

**The row.** Let Θ = T + τ be the horizon and, over it and every admissible input (the input
bounds), let S_i ≥ |ḣ_i| (the speed of component i), M⁻_i ≥ −ḧ_i under a held input (its
curvature, one-sided), and M×_i ≥ |d/ds ḣ_i(x(s), u)| for u fixed while x(s) moves under any
admissible input (the drift of the row during the latency). With a_i the row's argument (h for
``alpha_argument="composite"``, h_i for ``"component"``) and α the filter's class-K function,
the sampled row is

    ḣ_i(x_k, u) ≥ −min(α(a_i), (a_i − τ S_i) / T) + ½ T M⁻_i + τ M×_i.

**Theorem (held interval).** If h_i(t_k + τ) ≥ 0 and a_i ≤ h_i, the row keeps h_i ≥ 0 on
[t_k + τ, t_k + τ + T]. *Proof.* φ(s) = h_i(t_k + τ + s) has φ(0) ≥ 0, φ'(0) ≥ ḣ_i(x_k, u) − τ M×_i
and φ'' ≥ −M⁻_i, so φ(s) ≥ φ(0) + s φ'(0) − ½ s² M⁻_i, a concave bound whose minimum on [0, T] is
at an end: φ(0) ≥ 0, and, with φ(0) ≥ h_i − τ S_i and the row,
φ(T) ≥ h_i − τ S_i − (a_i − τ S_i) = h_i − a_i ≥ 0. ∎ The premise h_i(t_k + τ) ≥ 0 is the previous
command's interval, which ends there; the first command needs h ≥ 0 on [t_0, t_0 + τ].

**Lemma (nonsmooth composition).** With negations pushed to the leaves, let S̄ ≥ S_j for every
component j of the tree and keep the rows of I_ε' with ε' = max(ε, Θ S̄ − h). If h(x_k) ≥ 0 and
every kept row holds, h ≥ 0 on the held interval. *Proof*, by induction on a node N whose path
is kept and v_N ≥ h: a leaf is a kept row with a_i ≤ h_i; a min node's children have v_c ≥ v_N ≥ h,
and each is either kept (induction) or has v_c > h + ε' ≥ Θ S̄, so it cannot reach 0 within Θ;
a max node's maximising child has v_c = v_N and is kept (induction); the root has v = h. ∎ So
every component that can decide the sign of h within the horizon has its row in the QP.

For a component with h_i < 0 the same row asks h_i to rise by |a_i| within one period (the
status is then ``"recovering"``, :data:`~hnbf.core.filtering.result.Status`). With τ = 0,
M⁻_i = 0 and α(a) ≤ a/T, the row is the continuous one: the margin costs nothing where the
geometry has no curvature against the robot (a single integrator outside a disk).

**The constants** come from the geometry and the input bounds. The system gives V ≥ ‖ẋ‖ and
A ≥ ‖J_{f+gu}(x) ẋ'‖ (the acceleration a held input causes) over the horizon
(:func:`motion_bound`); a leaf gives H⁻ ≥ λ_max(−∇²h_i) and H ≥ ‖∇²h_i‖ (:func:`leaf_bounds`).
With the gradient bounded along the horizon by G_i = ‖∇h_i(x_k)‖ + H Θ V and a point moving at
w_i (a moving obstacle's speed):

    S_i = G_i (V + w_i),   M⁻_i = H⁻ (V + w_i)² + G_i A,   M×_i = H (V + w_i)² + G_i A.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from hnbf._typing import FloatArray
from hnbf._validation import as_scalar
from hnbf.core.barriers.active_set import LeafPath
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not
from hnbf.core.barriers.leaves import (
    DiskBarrier,
    HalfSpaceBarrier,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SmoothBarrier,
    SmoothLeaf,
)
from hnbf.core.barriers.moving import MovingDiskBarrier, MovingPointSetBarrier
from hnbf.core.class_k import Power
from hnbf.core.higher_order import HigherOrderBarrier
from hnbf.core.systems import DoubleIntegrator, SingleIntegrator, Unicycle
from hnbf.errors import InvalidParameterError

if TYPE_CHECKING:
    from hnbf.core.systems import ControlAffineSystem

__all__ = [
    "LeafBound",
    "LeafTable",
    "MotionBound",
    "SampledData",
    "input_radius",
    "leaf_bounds",
    "motion_bound",
    "sampled_data",
    "sampled_decay",
]


@dataclass(frozen=True)
class SampledData:
    """The timing a sampled-data filter covers.

    Attributes:
        control_period: T > 0 [s], how long each command is held.
        latency: τ ≥ 0 [s], from the measurement to the start of the command.
    """

    control_period: float
    latency: float = 0.0

    @property
    def horizon(self) -> float:
        """Θ = T + τ [s]: how far ahead of the measurement the command must keep h ≥ 0."""
        return self.control_period + self.latency


def sampled_data(control_period: float | None, latency: float | None) -> SampledData | None:
    """Validate ``control_period`` and ``latency``; None for the continuous-time filter.

    Raises:
        InvalidParameterError: for a non-positive or non-finite period, a negative or
            non-finite latency, or a latency without a period.
    """
    if control_period is None:
        if latency not in (None, 0, 0.0):
            raise InvalidParameterError(
                f"latency: got {latency!r} s without a control_period, expected control_period= "
                "too (the margin covers the held interval after the latency)"
            )
        return None
    period = as_scalar(control_period, "control_period", positive=True)
    delay = 0.0 if latency is None else as_scalar(latency, "latency", nonnegative=True)
    if not (math.isfinite(period) and math.isfinite(delay)):
        raise InvalidParameterError(
            f"control_period, latency: got {period!r} s and {delay!r} s, expected finite seconds"
        )
    return SampledData(period, delay)


class MotionBound(NamedTuple):
    """How fast the state can move over the horizon, for every admissible input.

    Attributes:
        speed: V ≥ ‖ẋ‖ [state units/s].
        acceleration: A ≥ ‖J_{f+gu}(x) ẋ'‖ for admissible u and ẋ' [state units/s²] (0 when
            f + g u is affine in x with a constant Jacobian times a zero-order hold, as for
            ẋ = u).
    """

    speed: float
    acceleration: float


def input_radius(lower: FloatArray | None, upper: FloatArray | None, m: int) -> FloatArray:
    """max(|lb_j|, |ub_j|) per input (+inf where unbounded)."""
    if lower is None or upper is None:
        return np.full(m, math.inf)
    radius: FloatArray = np.maximum(np.abs(lower), np.abs(upper))
    return radius


def motion_bound(
    system: ControlAffineSystem,
    x: FloatArray,
    lower: FloatArray | None,
    upper: FloatArray | None,
    horizon: float,
) -> MotionBound:
    """V and A of :class:`MotionBound` for ``system`` at ``x`` over ``horizon`` [s].

    * ẋ = u: V = ‖ū‖ (ū_j = max(|lb_j|, |ub_j|)), A = 0.
    * the unicycle ẋ = (v cos θ, v sin θ, ω): V = ‖(v̄, ω̄)‖, A = v̄ ω̄.
    * the double integrator (ṗ, v̇ = u): V = √((‖v‖ + Θ ‖ū‖)² + ‖ū‖²), A = ‖ū‖.
    * any other system: its own ``motion_bound(x, lower, upper, horizon)`` method.

    Raises:
        InvalidParameterError: for a system without a known bound.
    """
    radius = input_radius(lower, upper, system.input_dim)
    norm = float(np.linalg.norm(radius)) if np.isfinite(radius).all() else math.inf
    if type(system) is SingleIntegrator:
        return MotionBound(norm, 0.0)
    if type(system) is Unicycle:
        v, omega = float(radius[0]), float(radius[1])
        return MotionBound(math.hypot(v, omega), v * omega)
    if type(system) is DoubleIntegrator:
        n = system.input_dim
        velocity = float(np.linalg.norm(x[n:])) + horizon * norm
        return MotionBound(math.hypot(velocity, norm), norm)
    own = getattr(system, "motion_bound", None)
    if callable(own):
        speed, acceleration = own(x, lower, upper, horizon)
        return MotionBound(float(speed), float(acceleration))
    raise InvalidParameterError(
        f"control_period: no motion bound for {system!r}; give the system a method "
        "motion_bound(x, lower, upper, horizon) → (V ≥ ‖ẋ‖, A ≥ ‖J_(f+gu) ẋ'‖) over the horizon, "
        "or use a SingleIntegrator, Unicycle or DoubleIntegrator"
    )


class LeafBound(NamedTuple):
    """Curvature bounds of one signed component s·h_i (negations pushed to the leaves).

    Attributes:
        lower_curvature: H⁻ ≥ λ_max(−s ∇²h_i) ≥ 0 over the state space.
        curvature: H ≥ ‖s ∇²h_i‖ over the state space.
        point_speed: w_i ≥ 0 [m/s], the speed of a moving obstacle (0 for a static leaf).
    """

    lower_curvature: float
    curvature: float
    point_speed: float = 0.0


def _quadratic(sign: float, scale: float, speed: float = 0.0) -> LeafBound:
    """s·(scale·‖y‖² + affine): Hessian 2·scale·s I (scale ≥ 0)."""
    return LeafBound(2.0 * scale if sign < 0.0 else 0.0, 2.0 * scale, speed)


def leaf_bounds(leaf: Barrier, sign: float) -> Callable[[int], LeafBound]:
    """The :class:`LeafBound` of each component of ``leaf`` under ``sign``, by index.

    Disks, point sets and constant-velocity moving leaves have ∇²h = 2 I; a half-space 0; a
    pair ‖y_F − y_S‖² − d² has ‖∇²h‖ = 4; a :class:`~hnbf.SmoothBarrier` gives
    ``hessian_bound`` (a bound on ‖∇²h‖ for every x).

    Raises:
        InvalidParameterError: for a leaf without known bounds (a map, a callable-centre
            moving disk, a time-varying or unbounded user barrier).
    """
    if type(leaf) is DiskBarrier or type(leaf) is PointSetBarrier:
        return _constant(_quadratic(sign, 1.0))
    if type(leaf) is HalfSpaceBarrier:
        return _constant(LeafBound(0.0, 0.0))
    if type(leaf) is PairwiseSeparationBarrier:
        return _constant(_quadratic(sign, 2.0))
    if type(leaf) is MovingPointSetBarrier:
        speeds = np.linalg.norm(leaf.velocities, axis=1).tolist()
        return lambda index: _quadratic(sign, 1.0, speeds[index])
    if type(leaf) is MovingDiskBarrier:
        velocity = leaf.constant_velocity
        if velocity is None:
            raise InvalidParameterError(
                f"control_period: {leaf!r} has a callable centre, whose speed over a period is "
                "unknown; use the constant-velocity form MovingDiskBarrier((c0, v), r) or a "
                "MovingPointSetBarrier"
            )
        return _constant(_quadratic(sign, 1.0, float(np.linalg.norm(velocity))))
    if isinstance(leaf, SmoothBarrier):
        if leaf.time_varying:
            raise InvalidParameterError(
                f"control_period: {leaf!r} is time-varying, and its time curvature over a period "
                "is unknown; use a MovingDiskBarrier((c0, v), r) or MovingPointSetBarrier"
            )
        if leaf.hessian_bound is None:
            raise InvalidParameterError(
                f"control_period: {leaf!r} has no hessian_bound; give SmoothBarrier(..., "
                "hessian_bound=H) with H ≥ ‖∇²h(x)‖ for every x, so the margin over a held "
                "command can be bounded"
            )
        return _constant(LeafBound(leaf.hessian_bound, leaf.hessian_bound))
    raise InvalidParameterError(
        f"control_period: no curvature bound for {leaf!r} ({type(leaf).__name__}); the "
        "sampled-data filter knows disks, half-spaces, point sets, pairs, constant-velocity "
        "moving leaves and SmoothBarrier(..., hessian_bound=) under ∧, ∨ and ¬"
    )


def _constant(bound: LeafBound) -> Callable[[int], LeafBound]:
    """The same bound for every component."""
    return lambda _: bound


class LeafTable:
    """The :class:`LeafBound` of every row of a barrier tree, looked up by leaf path.

    Args:
        barrier: an ∧/∨/¬ tree of the leaves :func:`leaf_bounds` knows.

    Raises:
        InvalidParameterError: for a node or leaf without known bounds.
    """

    def __init__(self, barrier: Barrier) -> None:
        self._leaves: dict[LeafPath, tuple[Callable[[int], LeafBound], bool]] = {}
        self.components = 0
        if isinstance(barrier, HigherOrderBarrier):
            self._higher_order(barrier)
        else:
            self._visit(barrier, 1.0, ())

    def _higher_order(self, psi: HigherOrderBarrier) -> None:
        """The bounds of ψ_i = ∇h_iᵀ f + α₁(h_i) for the double integrator with α₁ = γ₁ h.

        With ∇²h_i = s λ I (λ = 2 for disks and points, 4 along a pair's difference, 0 for a
        half-space) and f = (v, 0), ∇²ψ_i = [[γ₁ ∇²h_i, ∇²h_i], [∇²h_i, 0]] in (p, v), whose
        eigenvalues are s λ (γ₁ ± √(γ₁² + 4)) / 2: H = λ (γ₁ + √(γ₁² + 4)) / 2 and H⁻ the
        same with −γ₁ for s = +1.
        """
        alpha = psi.alphas[0]
        if (
            type(psi.system) is not DoubleIntegrator
            or type(alpha) is not Power
            or alpha.p != 1
            or alpha.recovery
        ):
            raise InvalidParameterError(
                f"control_period: {psi!r} needs a DoubleIntegrator and a linear α₁ (got "
                f"{psi.system!r} and {alpha!r}), whose ψ has a constant Hessian"
            )
        gamma = alpha.gamma
        root = math.sqrt(gamma * gamma + 4.0)
        for block in psi._blocks(psi._root):
            leaf = block.leaf
            if type(leaf) in (DiskBarrier, PointSetBarrier):
                scale = 1.0
            elif type(leaf) is PairwiseSeparationBarrier:
                scale = 2.0
            elif type(leaf) is HalfSpaceBarrier:
                scale = 0.0
            else:
                raise InvalidParameterError(
                    f"control_period: no curvature bound for ψ of {leaf!r} in {psi!r}; the "
                    "sampled-data filter knows ψ of disks, point sets, half-spaces and pairs"
                )
            bound = LeafBound(
                scale * (root - gamma if block.sign > 0.0 else root + gamma),
                scale * (root + gamma),
            )
            points = not isinstance(leaf, SmoothLeaf)
            self._leaves[block.path] = (_constant(bound), points)
            self.components += block.stop - block.start

    def _visit(self, barrier: Barrier, sign: float, path: LeafPath) -> None:
        if isinstance(barrier, (AllOf, AnyOf)):
            for index, child in enumerate(barrier.children):
                self._visit(child, sign, (*path, index))
        elif isinstance(barrier, Not):
            self._visit(barrier.child, -sign, path)
        else:
            block = isinstance(
                barrier, (PointSetBarrier, PairwiseSeparationBarrier, MovingPointSetBarrier)
            )
            self._leaves[path] = (leaf_bounds(barrier, sign), block)
            self.components += len(barrier) if block else 1  # type: ignore[arg-type]

    def bound(self, path: LeafPath) -> LeafBound:
        """The bound of the row at ``path`` (a block's last entry is the component)."""
        found = self._leaves.get(path)
        if found is not None and not found[1]:
            return found[0](0)
        bounds, _ = self._leaves[path[:-1]]
        return bounds(path[-1])

    def arrays(self, paths: tuple[LeafPath, ...]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(H⁻, H, w) of the rows at ``paths``."""
        table = np.array([self.bound(path) for path in paths], dtype=np.float64).reshape(-1, 3)
        return table[:, 0], table[:, 1], table[:, 2]


def sampled_decay(
    decay: FloatArray,
    argument: FloatArray,
    speed: FloatArray,
    curvature: FloatArray,
    drift: FloatArray,
    timing: SampledData,
) -> FloatArray:
    """The sampled rows' right-hand side: min(α(a_i), (a_i − τS_i)/T) − ½T M⁻_i − τ M×_i.

    Args:
        decay: α(a_i) of the continuous rows.
        argument: a_i, the value each row's α is taken of [units of h].
        speed: S_i [units of h/s].
        curvature: M⁻_i [units of h/s²].
        drift: M×_i [units of h/s²].
        timing: T and τ.
    """
    T, tau = timing.control_period, timing.latency
    reach = argument - tau * speed if tau else argument.copy()
    reach /= T
    out: FloatArray = np.minimum(decay, reach)
    out -= (0.5 * T) * curvature
    if tau:
        out -= tau * drift
    return out
