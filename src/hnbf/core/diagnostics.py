"""Check a barrier's gradient and ∂h/∂t against finite differences of its value.

The safety filter trusts the rows (h_j, ∇h_j, ∂h_j/∂t) of the almost-active set: a gradient
with the wrong sign, or a moving obstacle written without its ∂h/∂t, gives a QP that the
solver solves to ``status="optimal"`` while the robot drives into the obstacle. Nothing in the
QP can tell. :func:`check_barrier` compares every row with central finite differences of its
own value at sample states and times; :func:`validate_rows` does the same for the rows of one
filter call (``SafetyFilter(..., validate=True)``).

What is compared. Each row is one smooth component of the tree (a :class:`~hnbf.SmoothLeaf`,
one point of a :class:`~hnbf.PointSetBarrier`), signed by the negations above it and, under a
:class:`~hnbf.core.barriers.MappedBarrier`, composed with the map: the row the filter receives,
(h_p(φ(x)), J_φ(x)ᵀ∇h_p(φ(x)), ∂h_p/∂t). Its value is differenced on its own, with every
component of the tree collected at every stencil point (the rows are matched by their leaf
path), so a tie between components (the kink of a min or max) never enters a difference.

The skipping rule. Rows are smooth, so the only kinks a stencil can straddle are:

* a switch of a :class:`~hnbf.HybridBarrier` in time: the time derivative is then taken
  with a one-sided second-order stencil on the side that stays in the mode active at t
  (forward at t = τ_k, since mode k holds on [τ_k, τ_{k+1})); when neither side fits (two
  switches within 2δ_t) it is skipped;
* a row that is missing at a stencil point (a barrier subclass whose set of components
  changes with x or t): that row's check at that sample is skipped.

Skipped checks are counted in :attr:`BarrierCheck.skipped`, never reported as failures.

Steps and tolerances. The step of coordinate i is δ_i = ε^{1/3} max(1, |x_i|) and the time
step δ_t = ε^{1/3} max(1, |t|), with ε the float64 machine epsilon (ε^{1/3} ≈ 6.1e-6): it
balances the O(δ²) truncation error of the central difference against its O(ε|h|/δ)
rounding error, so for the quadratic leaves the difference is exact up to rounding. A row
passes when ‖analytic − numerical‖ ≤ atol + rtol · max(‖analytic‖, ‖numerical‖) + the
rounding bound 16 ε (|h(x − δ)| + |h(x + δ)|)/(2δ), with the defaults ``rtol = 1e-4`` and
``atol = 1e-6`` [units of h per unit of x, or per s]: five orders of magnitude above the
difference's own error on smooth leaves, and far below the size of a real mistake (a sign,
a factor 2, a missing term).
"""

from __future__ import annotations

import math
import sys
from collections.abc import Iterator
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.core.barriers.active_set import ActiveSet, LeafPath
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not
from hnbf.core.barriers.leaves import PairwiseSeparationBarrier, PointSetBarrier
from hnbf.core.barriers.mapped import MappedBarrier
from hnbf.core.hybrid import HybridBarrier
from hnbf.errors import BarrierDerivativeError, DimensionError, InvalidParameterError

DEFAULT_RTOL = 1e-4
"""Default relative tolerance of :func:`check_barrier` and :func:`validate_rows`."""

DEFAULT_ATOL = 1e-6
"""Default absolute tolerance [units of h per unit of x, or per s]."""

STEP = float(np.finfo(np.float64).eps ** (1.0 / 3.0))
"""Relative finite-difference step ε^{1/3} ≈ 6.1e-6 (scaled by max(1, |x_i|) or max(1, |t|))."""

_EVERY_ROW = sys.float_info.max  # an ε that makes every component almost active
_ROUNDING = 16.0 * float(np.finfo(np.float64).eps)

Quantity = Literal["gradient", "time_derivative"]


@dataclass(frozen=True)
class DerivativeMismatch:
    """One comparison of a row's derivative with its finite difference (the worst one).

    Attributes:
        quantity: ``"gradient"`` (∇_x h_j) or ``"time_derivative"`` (∂h_j/∂t).
        leaf: where the row comes from, in words: the leaf's ``repr``, the point of a point
            set, the negations, maps and hybrid mode above it.
        path: the row's leaf path (:data:`~hnbf.core.barriers.active_set.LeafPath`).
        sample: index of the sample in ``states``.
        state: the state x of that sample.
        time: its time t [s].
        analytic: what the barrier returned: ∇h_j, shape (n,), or ∂h_j/∂t.
        numerical: the finite difference of h_j's value, same shape.
        error: ‖analytic − numerical‖.
        tolerance: the error the check allows there (see the module docstring).
        hint: a likely cause and fix, in words.
    """

    quantity: Quantity
    leaf: str
    path: LeafPath
    sample: int
    state: FloatArray
    time: float
    analytic: FloatArray | float
    numerical: FloatArray | float
    error: float
    tolerance: float
    hint: str

    @property
    def ratio(self) -> float:
        """error / tolerance: above 1 the check fails."""
        if self.tolerance > 0.0:
            return self.error / self.tolerance
        return math.inf if self.error > 0.0 else 0.0

    @property
    def failed(self) -> bool:
        """Whether the error exceeds the tolerance."""
        return self.error > self.tolerance

    def message(self) -> str:
        """The whole finding in one paragraph: which leaf, where, both values, how to fix it."""
        symbol = "∇h" if self.quantity == "gradient" else "∂h/∂t"
        return (
            f"{self.leaf} (leaf path {self.path}): the {self.quantity.replace('_', ' ')} "
            f"disagrees with central finite differences of the value at sample {self.sample}, "
            f"x = {_format(self.state)}, t = {self.time:.6g} s: got analytic {symbol} = "
            f"{_format(self.analytic)}, expected the numerical {_format(self.numerical)} "
            f"(error {self.error:.3g} > tolerance {self.tolerance:.3g}): {self.hint}"
        )


@dataclass(frozen=True)
class BarrierCheck:
    """What :func:`check_barrier` found.

    Attributes:
        ok: every checked row agreed with its finite difference within the tolerance.
        worst: the comparison with the largest error / tolerance, failed or not; ``None`` when
            nothing could be checked (no rows at any sample).
        failed: how many (sample, row, quantity) comparisons exceeded the tolerance.
        checked: how many comparisons were made.
        skipped: how many were skipped by the rule in the module docstring.
        samples: the number of samples S.
        rtol: the relative tolerance used.
        atol: the absolute tolerance used.
    """

    ok: bool
    worst: DerivativeMismatch | None
    failed: int
    checked: int
    skipped: int
    samples: int
    rtol: float
    atol: float

    def raise_if_failed(self) -> None:
        """Raise when the check failed.

        Raises:
            BarrierDerivativeError: naming the worst leaf, the sample, the analytic and the
                numerical value, and a likely fix.
        """
        if not self.ok and self.worst is not None:
            raise BarrierDerivativeError(
                f"{self.worst.message()} ({self.failed} of {self.checked} comparisons failed)"
            )

    def __str__(self) -> str:
        if self.ok:
            worst = "" if self.worst is None else f", worst error/tolerance {self.worst.ratio:.2g}"
            return (
                f"BarrierCheck ok: {self.checked} comparisons at {self.samples} samples "
                f"({self.skipped} skipped{worst})"
            )
        assert self.worst is not None  # a failure always has a worst comparison
        return f"BarrierCheck failed ({self.failed} of {self.checked}): {self.worst.message()}"


def check_barrier(
    barrier: Barrier,
    states: ArrayLike,
    times: ArrayLike | None = None,
    *,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> BarrierCheck:
    """Compare every row's gradient and ∂h/∂t with central finite differences of its value.

    Every smooth component of the tree is checked at every sample, whether or not it is
    almost active there (see the module docstring for the rows, the skipping rule, the
    steps and the tolerances). Cost: at most 2n + 4 evaluations of the whole tree per sample.

    Args:
        barrier: the barrier h(x, t), composed or not.
        states: (S, n) sample states.
        times: (S,) sample times [s]; ``None`` means t = 0 for every sample.
        rtol: relative tolerance ≥ 0.
        atol: absolute tolerance ≥ 0 [units of h per unit of x, or per s].

    Returns:
        The :class:`BarrierCheck`; call :meth:`BarrierCheck.raise_if_failed` to turn a
        failure into an error.

    Raises:
        InvalidParameterError: if ``barrier`` is not a barrier, or a state, time or tolerance
            is not finite (or a tolerance is negative).
        DimensionError: if ``states`` is not (S, n) with S ≥ 1 and n = ``barrier.dim``, or
            ``times`` is not (S,).
        SwitchingError: if a time precedes the t_0 of a :class:`~hnbf.HybridBarrier` in the
            tree, or that barrier has no mode yet.

    Example:
        >>> import numpy as np, hnbf
        >>> wrong = hnbf.SmoothBarrier(lambda x: x @ x - 1.0, lambda x: -2.0 * x, dim=2)
        >>> hnbf.check_barrier(wrong, [[2.0, 0.0]]).ok
        False
        >>> hnbf.check_barrier(hnbf.DiskBarrier([0.0, 0.0], 1.0), [[2.0, 0.0]]).ok
        True
    """
    if not isinstance(barrier, Barrier):
        raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
    samples = as_matrix(states, "states", (None, barrier.dim))
    count = samples.shape[0]
    if count == 0:
        raise DimensionError(
            f"states: got shape {samples.shape}, expected at least one sample (S, {barrier.dim})"
        )
    stamps = np.zeros(count) if times is None else as_vector(times, "times", count)
    relative = as_scalar(rtol, "rtol", nonnegative=True)
    absolute = as_scalar(atol, "atol", nonnegative=True)
    worst: DerivativeMismatch | None = None
    failed = checked = skipped = 0
    for index in range(count):
        for item in _compare(
            barrier, samples[index], float(stamps[index]), None, index, relative, absolute
        ):
            if item is None:
                skipped += 1
                continue
            checked += 1
            failed += item.failed
            if worst is None or item.ratio > worst.ratio:
                worst = item
    return BarrierCheck(
        ok=failed == 0,
        worst=None if worst is None else _explain(barrier, worst),
        failed=failed,
        checked=checked,
        skipped=skipped,
        samples=count,
        rtol=relative,
        atol=absolute,
    )


def validate_rows(
    barrier: Barrier,
    x: ArrayLike,
    t: float = 0.0,
    *,
    active: ActiveSet | None = None,
    eps: float = 0.0,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
) -> None:
    """Check the rows of one filter call against finite differences (debug mode, slow).

    This is what ``SafetyFilter(..., validate=True)`` runs on every call: the almost-active
    rows at (x, t), the ones the QP gets, are compared as in :func:`check_barrier`. It
    evaluates the whole tree up to 2n + 4 times, which costs far more than the QP itself: use it
    while writing a barrier, not in a deployed control loop.

    Args:
        barrier: the filter's barrier.
        x: state, shape (n,).
        t: time [s].
        active: the rows to check, as the filter computed them
            (``barrier.almost_active(x, t, eps)``); computed here when ``None``.
        eps: almost-active margin ε ≥ 0 used when ``active`` is ``None``.
        rtol: relative tolerance ≥ 0.
        atol: absolute tolerance ≥ 0.

    Raises:
        BarrierDerivativeError: if a row's gradient or ∂h/∂t disagrees with its finite
            difference; the message names the leaf, the values and a likely fix.
        DimensionError: if ``x`` or ``active`` does not match ``barrier.dim``.
        InvalidParameterError: if an argument is not finite, or a tolerance is negative.
    """
    if not isinstance(barrier, Barrier):
        raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
    state = as_vector(x, "x", barrier.dim)
    time = as_scalar(t, "t")
    relative = as_scalar(rtol, "rtol", nonnegative=True)
    absolute = as_scalar(atol, "atol", nonnegative=True)
    rows = barrier.almost_active(state, time, eps) if active is None else active
    if not isinstance(rows, ActiveSet):
        raise InvalidParameterError(f"active: got {rows!r}, expected a hnbf.ActiveSet or None")
    if len(rows) and rows.dim != barrier.dim:
        raise DimensionError(
            f"active: got gradients of dimension {rows.dim}, expected {barrier.dim}"
        )
    for item in _compare(barrier, state, time, rows, 0, relative, absolute):
        if item is not None and item.failed:
            message = _explain(barrier, item).message()
            raise BarrierDerivativeError(f"SafetyFilter(validate=True): {message}")


# -- the comparison ------------------------------------------------------------------------


def _format(value: FloatArray | float) -> str:
    if isinstance(value, np.ndarray):
        return np.array2string(value, precision=6, separator=", ")
    return f"{value:.6g}"


def _all_rows(barrier: Barrier, x: FloatArray, t: float) -> dict[LeafPath, float]:
    """Every component's signed value at (x, t), by leaf path."""
    rows = barrier.almost_active(x, t, _EVERY_ROW)
    return dict(zip(rows.leaves, rows.values.tolist(), strict=True))


def _hybrids(node: Barrier, t: float) -> Iterator[HybridBarrier]:
    """The hybrid barriers whose mode decides the rows at time t."""
    if isinstance(node, HybridBarrier):
        yield node
        yield from _hybrids(node.mode(t).barrier, t)
    elif isinstance(node, (AllOf, AnyOf)):
        for child in node.children:
            yield from _hybrids(child, t)
    elif isinstance(node, Not):
        yield from _hybrids(node.child, t)
    elif isinstance(node, MappedBarrier):
        yield from _hybrids(node.inner, t)


def _same_modes(hybrids: list[HybridBarrier], modes: list[int], time: float) -> bool:
    for hybrid, mode in zip(hybrids, modes, strict=True):
        if time < hybrid.t0 or hybrid.mode(time).k != mode:
            return False
    return True


def _time_stencil(barrier: Barrier, t: float) -> tuple[tuple[float, ...], FloatArray] | None:
    """Times and weights of the ∂/∂t difference that stays in the modes active at t."""
    step = (t + STEP * max(1.0, abs(t))) - t
    hybrids = list(_hybrids(barrier, t))
    modes = [hybrid.mode(t).k for hybrid in hybrids]
    for offsets, weights in (
        ((-1.0, 1.0), (-0.5, 0.5)),  # central
        ((0.0, 1.0, 2.0), (-1.5, 2.0, -0.5)),  # forward, second order
        ((-2.0, -1.0, 0.0), (0.5, -2.0, 1.5)),  # backward, second order
    ):
        stamps = tuple(t + k * step for k in offsets)
        if all(_same_modes(hybrids, modes, s) for s in stamps):
            return stamps, np.array(weights) / step
    return None


def _locate(barrier: Barrier, path: LeafPath, t: float) -> str:
    """The row at ``path`` in words: its leaf and the nodes above it that change the row."""
    node, rest, above = barrier, path, []
    while True:
        if isinstance(node, HybridBarrier):
            mode = node.mode(t)
            above.append(f"mode {mode.k} of a HybridBarrier")
            node = mode.barrier
        elif isinstance(node, Not):
            above.append("negated")
            node = node.child
        elif isinstance(node, MappedBarrier):
            above.append(f"mapped by {node.position_map!r}, row J_φ(x)ᵀ∇h_p")
            node = node.inner
        elif isinstance(node, (AllOf, AnyOf)) and rest:
            node, rest = node.children[rest[0]], rest[1:]
        else:
            break
    if isinstance(node, PointSetBarrier) and rest:
        text = f"point {rest[0]} {node.points[rest[0]].tolist()} of {node!r}"
    elif isinstance(node, PairwiseSeparationBarrier) and rest:
        i, j = node.pairs[rest[0]].tolist()
        text = f"pair {rest[0]} (points {i} and {j}) of {node!r}"
    else:
        text = repr(node)
    return text + (f" ({'; '.join(above)})" if above else "")


def _gradient_hint(analytic: FloatArray, numerical: FloatArray, mapped: bool) -> str:
    size_a, size_n = float(np.linalg.norm(analytic)), float(np.linalg.norm(numerical))
    if size_a > 0.0 and size_n > 0.0:
        cosine = float(analytic @ numerical) / (size_a * size_n)
        if cosine < -0.99:
            return (
                "the gradient has the wrong sign? It is anti-parallel to the finite difference: "
                "return ∇h (pointing into the safe set, where h grows), not −∇h."
            )
        if cosine > 0.99:
            return (
                f"the gradient is off by a factor {size_a / size_n:.3g}? It is parallel to the "
                "finite difference but of another length (∇‖x‖² = 2x, not x)."
            )
    if size_a == 0.0:
        return "the gradient is zero, but the value changes with x: return ∇_x h."
    if mapped:
        return (
            "the row is J_φ(x)ᵀ∇h_p: check the inner barrier's gradient and the map's "
            "jacobian(x) = ∂φ/∂x against its position(x)."
        )
    return "check the gradient formula against the value function (one entry per state)."


def _time_hint(analytic: float, numerical: float) -> str:
    if analytic == 0.0:
        return (
            "missing ∂h/∂t? The time derivative is 0 but the value changes with t: pass "
            "time_derivative=(x, t) ↦ ∂h/∂t to SmoothBarrier (the filter needs it for a "
            "moving obstacle)."
        )
    if numerical != 0.0 and analytic * numerical < 0.0:
        return "∂h/∂t has the wrong sign? It is opposite to the finite difference."
    if numerical == 0.0:
        return (
            "the time derivative is not 0 but the value does not change with t: does the "
            "value function take t (a second parameter without a default, or "
            "time_varying=True)?"
        )
    return "check the time_derivative formula against the value function."


def _compare(
    barrier: Barrier,
    x: FloatArray,
    t: float,
    active: ActiveSet | None,
    sample: int,
    rtol: float,
    atol: float,
) -> Iterator[DerivativeMismatch | None]:
    """One comparison per (row, quantity) at (x, t); ``None`` for a skipped one."""
    rows = barrier.almost_active(x, t, _EVERY_ROW) if active is None else active
    if not len(rows):
        return
    paths = rows.leaves
    n = x.shape[0]
    numerical = np.full((len(paths), n), np.nan)
    noise = np.zeros((len(paths), n))
    for i in range(n):
        plus, minus = x.copy(), x.copy()
        plus[i] += STEP * max(1.0, abs(x[i]))
        minus[i] -= STEP * max(1.0, abs(x[i]))
        above, below = _all_rows(barrier, plus, t), _all_rows(barrier, minus, t)
        high = np.array([above.get(p, np.nan) for p in paths])
        low = np.array([below.get(p, np.nan) for p in paths])
        width = plus[i] - minus[i]  # the exact step between the two floats
        numerical[:, i] = (high - low) / width
        noise[:, i] = _ROUNDING * (np.abs(high) + np.abs(low)) / width
    stencil = _time_stencil(barrier, t)
    rate = np.full(len(paths), np.nan)
    rate_noise = np.zeros(len(paths))
    if stencil is not None:
        stamps, weights = stencil
        stamped = [_all_rows(barrier, x, s) for s in stamps]
        grid = np.array([[values.get(p, np.nan) for p in paths] for values in stamped])
        rate = weights @ (grid - grid[0])  # Σ w = 0: a constant gives exactly 0
        rate_noise = _ROUNDING * np.abs(weights) @ np.abs(grid)
    state = x.copy()
    state.setflags(write=False)
    for j, path in enumerate(paths):
        analytic = np.array(rows.gradients[j], dtype=np.float64)
        difference = numerical[j]
        if not np.isfinite(difference).all():
            yield None
        else:
            scale = max(float(np.linalg.norm(analytic)), float(np.linalg.norm(difference)))
            yield DerivativeMismatch(
                quantity="gradient",
                leaf="",
                path=path,
                sample=sample,
                state=state,
                time=t,
                analytic=analytic,
                numerical=difference,
                error=float(np.linalg.norm(analytic - difference)),
                tolerance=atol + rtol * scale + float(np.linalg.norm(noise[j])),
                hint="",
            )
        given, numeric = float(rows.time_derivatives[j]), float(rate[j])
        if not math.isfinite(numeric):
            yield None
            continue
        yield DerivativeMismatch(
            quantity="time_derivative",
            leaf="",
            path=path,
            sample=sample,
            state=state,
            time=t,
            analytic=given,
            numerical=numeric,
            error=abs(given - numeric),
            tolerance=atol + rtol * max(abs(given), abs(numeric)) + float(rate_noise[j]),
            hint="",
        )


def _explain(barrier: Barrier, item: DerivativeMismatch) -> DerivativeMismatch:
    """``item`` with its leaf described and, when it failed, a hint (only the reported one)."""
    leaf = _locate(barrier, item.path, item.time)
    hint = ""
    if item.failed and isinstance(item.analytic, np.ndarray):
        assert isinstance(item.numerical, np.ndarray)
        hint = _gradient_hint(item.analytic, item.numerical, "mapped by" in leaf)
    elif item.failed:
        hint = _time_hint(float(item.analytic), float(item.numerical))
    return replace(item, leaf=leaf, hint=hint)


__all__ = [
    "DEFAULT_ATOL",
    "DEFAULT_RTOL",
    "STEP",
    "BarrierCheck",
    "DerivativeMismatch",
    "check_barrier",
    "validate_rows",
]
