"""Check hybrid forward invariance (paper Def. 2) on a logged trajectory.

Def. 2: the set C = {(x, t) : h(x, t) ≥ 0} is hybrid forward invariant if, for every
t_1, (x(τ_k), τ_k) ∈ C for every switch up to t_1 implies (x(t), t) ∈ C on [t_0, t_1].
A log cannot prove this (it samples one solution at finitely many times), but it can
refute it, and it tells which interval came closest to the boundary.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.core.barriers.base import Barrier
from hnbf.core.hybrid import HybridBarrier
from hnbf.core.switching import SwitchingSequence
from hnbf.errors import DimensionError, InvalidParameterError, SwitchingError


@dataclass(frozen=True)
class HybridInvarianceReport:
    """What :func:`hybrid_forward_invariance` found on a log.

    Intervals are 0-based: interval k is [τ_k, τ_{k+1}) with τ_0 = t_0 (the paper's k + 1).

    Attributes:
        interval_min: interval k ↦ min of h(x(t), t) over the logged t in that interval;
            intervals without a logged sample are absent.
        switching_times: the switching times τ_k that the check used [s].
        jump_values: h^k(x(τ_k), τ_k) for each switch up to the last logged time; ``None`` where
            it is unknown (no state recorded and the log does not cover τ_k).
        jump_admissible: ``value >= −tol`` per switch, ``None`` where unknown.
        all_jumps_admissible: every switch up to the last logged time is known to be admissible.
        implication_held: the implication of Def. 2 held at every logged t_1. Switches of
            unknown admissibility count as admissible here, so the check is never vacuous for
            lack of data.
        first_violation: the first logged t with h(x(t), t) < −tol while every earlier jump
            was admissible (where the implication failed), or ``None``.
        premise_until: time of the first inadmissible jump; from it on the premise of Def. 2
            is false, so later samples no longer count against :attr:`implication_held`
            (+inf if every jump is admissible) [s]. They are still checked: see
            :attr:`unsafe_times`.
        min_h: min of h(x(t), t) over all logged t.
        tol: the tolerance used: h ≥ −tol counts as inside C, for the samples and for the
            jumps alike (a jump at h = −1e-16 is admissible under tol = 1e-9).
        unsafe_times: every logged t with h(x(t), t) < −tol, in log order, whether or not the
            premise of Def. 2 held there [s]: samples after an inadmissible jump are reported
            here even though Def. 2 does not hold them against the barrier.
    """

    interval_min: Mapping[int, float]
    switching_times: tuple[float, ...]
    jump_values: tuple[float | None, ...]
    jump_admissible: tuple[bool | None, ...]
    all_jumps_admissible: bool
    implication_held: bool
    first_violation: float | None
    premise_until: float
    min_h: float
    tol: float
    unsafe_times: tuple[float, ...] = ()

    @property
    def hybrid_forward_invariant(self) -> bool:
        """Same as :attr:`implication_held`: the log does not refute Def. 2."""
        return self.implication_held

    @property
    def first_unsafe(self) -> float | None:
        """The first logged t with h(x(t), t) < −tol, before or after any inadmissible jump."""
        return self.unsafe_times[0] if self.unsafe_times else None


def _state_at(times: FloatArray, states: FloatArray, tau: float) -> FloatArray | None:
    """x(τ) from the log: the logged state at τ, else linear interpolation (x is continuous)."""
    if tau < times[0] or tau > times[-1]:
        return None
    index = int(np.searchsorted(times, tau, side="left"))
    if times[index] == tau:
        state: FloatArray = states[index]
        return state
    weight = (tau - times[index - 1]) / (times[index] - times[index - 1])
    interpolated: FloatArray = (1.0 - weight) * states[index - 1] + weight * states[index]
    return interpolated


def hybrid_forward_invariance(
    times: ArrayLike,
    states: ArrayLike,
    barrier: Barrier,
    tol: float = 0.0,
    *,
    switching_times: Sequence[float] | None = None,
) -> HybridInvarianceReport:
    """Check Def. 2 for ``barrier`` on the logged trajectory (times, states).

    Jump admissibility h^k(x(τ_k), τ_k) ≥ 0 comes from ``barrier.jumps`` when ``barrier`` is a
    :class:`~hnbf.HybridBarrier` and the jump was recorded with a state; otherwise h is
    evaluated at x(τ_k) taken from the log (linearly interpolated between samples when τ_k
    was not logged). Only switches up to the last logged time t_1 take part.

    Args:
        times: (T,) logged times [s], non-decreasing (a repeated time is allowed, e.g. a
            sample on each side of a switch).
        states: (T, n) logged states.
        barrier: h; a :class:`~hnbf.HybridBarrier` brings its own switching times.
        tol: h ≥ −tol counts as safe (≥ 0), in the units of h; it absorbs sampling, solver
            and rounding error. The same tolerance judges the jumps: h^k(x(τ_k), τ_k) ≥ −tol
            is admissible.
        switching_times: switching times for a plain barrier; default (times[0],), a single
            interval, so Def. 2 reduces to ordinary forward invariance from x(t_0). Must be
            ``None`` for a hybrid barrier.

    Returns:
        The :class:`HybridInvarianceReport`.

    Raises:
        DimensionError: if the shapes disagree with each other or with ``barrier.dim``.
        InvalidParameterError: if the input is not finite, ``times`` decreases, ``tol`` < 0 or
            ``barrier`` is not a barrier.
        SwitchingError: if ``switching_times`` breaks Def. 1 or a logged time precedes t_0.
    """
    if not isinstance(barrier, Barrier):
        raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
    time_log = as_vector(times, "times")
    if time_log.shape[0] == 0:
        raise DimensionError("times: got an empty log, expected at least one sample")
    if np.any(np.diff(time_log) < 0.0):
        first = int(np.flatnonzero(np.diff(time_log) < 0.0)[0])
        raise InvalidParameterError(
            f"times: got times[{first + 1}] = {time_log[first + 1]} < times[{first}] = "
            f"{time_log[first]}, expected non-decreasing times"
        )
    state_log = as_matrix(states, "states", (time_log.shape[0], barrier.dim))
    margin = as_scalar(tol, "tol", nonnegative=True)

    recorded: dict[float, float] = {}
    if isinstance(barrier, HybridBarrier):
        if switching_times is not None:
            raise InvalidParameterError(
                "switching_times: got a sequence for a HybridBarrier, expected None "
                "(the hybrid barrier's own switching times are used)"
            )
        taus = barrier.switching_times
        recorded = {jump.time: jump.value for jump in barrier.jumps if jump.value is not None}
    else:
        raw = (float(time_log[0]),) if switching_times is None else tuple(switching_times)
        if not raw:
            raise SwitchingError("switching_times: got an empty sequence, expected τ_1 = t0")
        sequence = SwitchingSequence(raw[0])
        for tau in raw[1:]:
            sequence.append(tau)
        taus = sequence.times
    if time_log[0] < taus[0]:
        raise SwitchingError(
            f"times: got a first sample at {time_log[0]}, expected times ≥ t0 = {taus[0]}"
        )

    values = np.array(
        [barrier.value(x, float(t)) for t, x in zip(time_log, state_log, strict=True)]
    )
    intervals = [bisect.bisect_right(taus, float(t)) - 1 for t in time_log]
    interval_min: dict[int, float] = {}
    for k, value in zip(intervals, values, strict=True):
        interval_min[k] = min(interval_min.get(k, math.inf), float(value))

    jump_values: list[float | None] = []
    for tau in taus:
        if tau > time_log[-1]:
            break
        if tau in recorded:
            jump_values.append(recorded[tau])
            continue
        state = _state_at(time_log, state_log, tau)
        jump_values.append(None if state is None else barrier.value(state, tau))
    # One tolerance for jumps and samples: a jump that misses h ≥ 0 by rounding is admissible.
    jump_admissible = tuple(None if v is None else bool(v >= -margin) for v in jump_values)

    premise_until = math.inf
    for tau, admissible in zip(taus, jump_admissible, strict=False):
        if admissible is False:
            premise_until = tau
            break
    unsafe = values < -margin
    checked = (time_log < premise_until) & unsafe
    first_violation = float(time_log[np.flatnonzero(checked)[0]]) if checked.any() else None

    return HybridInvarianceReport(
        interval_min=MappingProxyType(interval_min),
        switching_times=tuple(taus),
        jump_values=tuple(jump_values),
        jump_admissible=jump_admissible,
        all_jumps_admissible=all(a is True for a in jump_admissible),
        implication_held=first_violation is None,
        first_violation=first_violation,
        premise_until=premise_until,
        min_h=float(values.min()),
        tol=margin,
        unsafe_times=tuple(time_log[unsafe].tolist()),
    )


__all__ = ["HybridInvarianceReport", "hybrid_forward_invariance"]
