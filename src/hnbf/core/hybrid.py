"""Piecewise-constant hybrid nonsmooth barrier functions (paper eq. (10), Thm. 2).

A :class:`HybridBarrier` is the function h(x, t) = h^k(x, t) for t ∈ [τ_k, τ_{k+1}) built
from one barrier h^k per interval of a switching sequence (Def. 1). By Thm. 2, if each
h^k is a valid control NBF under u^k and α^k, then h is a valid control HNBF (Def. 5) under
u(x, t) = u^k(x): the set {h ≥ 0} is hybrid forward invariant (Def. 2) provided every jump
is admissible, h^k(x(τ_k), τ_k) ≥ 0. :meth:`HybridBarrier.switch` checks that premise when it
is given the state at the switch, records the outcome in :attr:`HybridBarrier.jumps` and
warns with :class:`~hnbf.JumpWarning` when it fails.

Indexing is 0-based throughout: mode k here is the paper's h^{k+1} on [τ_{k+1}, τ_{k+2}).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import NamedTuple

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_vector
from hnbf._warnings import warn_at_caller
from hnbf.core.barriers.active_set import LeafPath, RowCollector
from hnbf.core.barriers.base import Barrier
from hnbf.core.class_k import ClassKFunction, as_class_k
from hnbf.core.switching import SwitchingSequence
from hnbf.errors import DimensionError, InvalidParameterError, JumpWarning, SwitchingError

ClassK = ClassKFunction
"""An extended class-K function α (the alias of :data:`hnbf.core.class_k.ClassKFunction`)."""


@dataclass(frozen=True)
class Jump:
    """One switch τ_k of a hybrid barrier and whether it was admissible (premise of Def. 2).

    Attributes:
        index: 0-based mode index k (the paper's k + 1).
        time: switching time τ_k [s].
        value: h^k(x(τ_k), τ_k), the new mode's value at the state at the switch; ``None`` when
            the switch was made without a state, so admissibility is unknown.
        admissible: ``value >= 0``, or ``None`` when ``value`` is unknown. An inadmissible jump
            means an obstacle appeared closer than the safe distance: Thm. 1 gives no
            guarantee on that interval (the set {h ≥ 0} is only attractive there).
    """

    index: int
    time: float
    value: float | None
    admissible: bool | None


class Mode(NamedTuple):
    """The mode of a hybrid barrier on one interval: (k, h^k, α^k), with 0-based k."""

    k: int
    barrier: Barrier
    alpha: ClassK | None


class _Deferred:
    """A mode recorded by :meth:`HybridBarrier._switch_deferred`: ``build()`` makes its
    barrier on the first read (a LIDAR filter switches at every scan and reads modes rarely)."""

    __slots__ = ("build",)

    def __init__(self, build: Callable[[], Barrier]) -> None:
        self.build = build


_Pending = tuple[
    float, Callable[[], Barrier], ClassK | None, float | Callable[[], float | None] | None
]
"""A switch :meth:`HybridBarrier._wait` left waiting: (τ [s], the mode's builder, α, the
jump's value [m²] or None, or the function that gives it when the switch is recorded)."""


class HybridBarrier(Barrier):
    """h(x, t) = h^k(x, t) on [τ_k, τ_{k+1}): the piecewise-constant HNBF of eq. (10).

    Start each interval with :meth:`switch`; the first switch must be at t_0 (τ_1 = t_0 in
    Def. 1) and later switches strictly increase. The last interval is open-ended: the
    latest mode is in force for every t ≥ τ_K until the next switch.

    :meth:`value` and :meth:`almost_active` delegate to the mode active at t, with the leaf
    paths of that mode. :meth:`class_k_at` returns that mode's α^k, which a
    :class:`~hnbf.SafetyFilter` uses instead of its own α, so the filter built over this
    barrier at t in interval k is the filter of Thm. 2 for (h^k, α^k).

    Querying a hybrid barrier before its first switch, or at a time before t_0, raises
    :class:`~hnbf.SwitchingError` (a ``ValueError``). Its state dimension :attr:`dim` is known
    before the first switch when it is given (``dim=n``) or adopted from a system
    (:meth:`adopt_dim`), so a :class:`~hnbf.SafetyFilter` can be built over it first.

    Args:
        t0: initial time t_0 = τ_1 [s]; ``None`` lets the first switch set it.
        history: keep at most this many modes (and their jumps), forgetting the oldest, so
            that a barrier switched for hours on a robot uses bounded memory; t_0 then moves
            to the oldest kept τ_k, and earlier times raise :class:`~hnbf.SwitchingError`.
            ``None`` keeps every mode (offline verification). :attr:`Jump.index` keeps
            counting from the first switch ever made.
        dim: the state dimension n of every mode, known before the first switch; ``None``
            takes it from the first mode (or from :meth:`adopt_dim`).

    Raises:
        SwitchingError: if ``t0`` is not finite.
        InvalidParameterError: if ``history`` is not a positive int or None, or ``dim`` is
            not a positive int or None.
    """

    __slots__ = (
        "_alphas", "_dim", "_forgotten", "_history", "_jumps", "_modes", "_pending", "_sequence",
        "_skipped",
    )  # fmt: skip

    def __init__(
        self, t0: float | None = None, *, history: int | None = None, dim: int | None = None
    ) -> None:
        if history is not None and (
            isinstance(history, bool) or not isinstance(history, int) or history < 1
        ):
            raise InvalidParameterError(
                f"history: got {history!r}, expected a positive int (modes kept) or None (all)"
            )
        # None until the first switch when t0 is not given: that switch's τ becomes t0.
        self._sequence: SwitchingSequence | None = None if t0 is None else SwitchingSequence(t0)
        self._modes: list[Barrier | _Deferred] = []  # a _Deferred until it is read
        self._alphas: list[ClassK | None] = []
        self._jumps: list[Jump] = []
        self._history = history
        self._forgotten = 0
        # Switches not recorded yet (_wait): at most `history`, the newest; _skipped
        # counts the older ones, which a record would have forgotten by now.
        self._pending: deque[_Pending] | None = None
        self._skipped = 0
        self._dim: int | None = None if dim is None else as_integer(dim, "dim", minimum=1)

    # -- construction ----------------------------------------------------------------------

    def switch(
        self,
        tau: float,
        barrier: Barrier,
        alpha: ClassK | float | None = None,
        state: ArrayLike | None = None,
        *,
        warn: bool = True,
    ) -> Jump:
        """Start a new interval [τ, ·) with mode h^k = ``barrier`` and class-K α^k = ``alpha``.

        Args:
            tau: switching time τ_k [s]; t_0 for the first switch, then strictly increasing.
            barrier: the barrier h^k on this interval; every mode has the same state dimension.
            alpha: extended class-K α^k (validated by :func:`hnbf.core.class_k.as_class_k`; a
                positive number γ means α(h) = γh), or ``None`` to let the filter use its own.
            state: the state x(τ_k), shape (n,), to check the jump h^k(x(τ_k), τ_k) ≥ 0;
                ``None`` records the jump with unknown admissibility.
            warn: emit :class:`~hnbf.JumpWarning` for an inadmissible jump. Callers that
                read :attr:`Jump.admissible` themselves pass ``False``; this is thread-safe,
                unlike silencing the warning with :func:`warnings.catch_warnings`, which
                changes the filters of the whole process.

        Returns:
            The recorded :class:`Jump`.

        Raises:
            SwitchingError: if ``tau`` is not finite, the first switch is not at t_0, or
                ``tau`` is not strictly greater than the last switching time.
            DimensionError: if ``barrier`` or ``state`` disagrees with the state dimension.
            InvalidParameterError: if ``barrier`` is not a barrier or ``alpha`` is not class-K.

        Warns:
            JumpWarning: if h^k(x(τ_k), τ_k) < 0 (the jump is inadmissible) and ``warn``.
        """
        return self._switch(tau, barrier, alpha, state, warn=warn)

    def _switch(
        self,
        tau: float,
        barrier: Barrier,
        alpha: ClassK | float | None,
        state: ArrayLike | None,
        *,
        warn: bool,
    ) -> Jump:
        self._sync()
        # Everything is validated before anything changes, so a failed switch leaves the
        # barrier as it was.
        if not isinstance(barrier, Barrier):
            raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
        if barrier is self:
            raise InvalidParameterError("barrier: got the hybrid barrier itself as its own mode")
        if self._dim is not None and barrier.dim != self._dim:
            raise DimensionError(
                f"barrier: got state dimension {barrier.dim}, expected {self._dim}, the hybrid "
                "barrier's (all modes of a hybrid barrier share the state)"
            )
        class_k: ClassK | None = None
        if alpha is not None:
            class_k = as_class_k(alpha)
        time = self._next_time(tau)
        value: float | None = None
        if state is not None:
            x = as_vector(state, "state", barrier.dim)
            value = barrier._value(x, time)
        return self._record(time, barrier, barrier.dim, class_k, value, warn)

    def _switch_deferred(
        self,
        tau: float,
        build: Callable[[], Barrier],
        dim: int,
        alpha: ClassK | None,
        value: float | None,
        *,
        warn: bool,
        wait: bool = False,
    ) -> Jump | None:
        """:meth:`switch` to the mode ``build()``, made on the first read of that mode.

        For a caller that has validated what :meth:`switch` validates: ``build()`` returns a
        barrier of state dimension ``dim``, ``alpha`` is class-K (or None) and ``value`` is
        h^k(x(τ_k), τ_k) at a validated state (None: unknown), as :meth:`switch` would
        compute it. The jump, its admissibility and its warning are those of :meth:`switch`.

        With ``wait`` and without ``warn``, for a caller that drops the jump (a robot's node,
        which switches at every scan and rarely reads the barrier), the switch may wait
        (:meth:`_wait`) and be recorded when the barrier is next read (any of its properties
        and methods), with the jump, index and history it would have had now: None then.

        Raises:
            SwitchingError: as :meth:`switch`.
            DimensionError: if ``dim`` disagrees with the state dimension.
        """
        if wait and not warn and self._wait(dim, (tau, build, alpha, value)):
            return None
        self._sync()
        if self._dim is not None and dim != self._dim:
            raise DimensionError(
                f"barrier: got state dimension {dim}, expected {self._dim}, the hybrid "
                "barrier's (all modes of a hybrid barrier share the state)"
            )
        return self._record(self._checked_time(tau), _Deferred(build), dim, alpha, value, warn)

    def _wait(self, dim: int, switch: _Pending) -> bool:
        """Leave ``switch`` (τ, builder, α, value) waiting where it can be checked now: a mode
        of dimension ``dim`` exists and τ is a float after the last switch, waiting or
        recorded. Returns whether it waits (else nothing changed).

        At most ``history`` switches wait, the newest (an older one would have been forgotten
        by the time it is read; ``_skipped`` counts them). The switching sequence takes τ at
        once (trimmed to the history, as recording trims it): a :attr:`sequence` held by a
        caller stays the barrier's own."""
        tau = switch[0]
        if dim != self._dim or not self._follows(tau):
            return False
        sequence = self._sequence
        assert sequence is not None  # (a mode was recorded)
        times = sequence._times
        pending = self._pending
        if pending is None:
            pending = self._pending = deque(maxlen=self._history)
        elif len(pending) == pending.maxlen:
            self._skipped += 1  # the oldest waiting switch leaves the history unrecorded
        pending.append(switch)
        times.append(tau)
        history = self._history
        if history is not None and len(times) > history:
            del times[: len(times) - history]
        return True

    def _sync(self) -> None:
        """Record the switches :meth:`_wait` left waiting, in order: their jumps,
        indices (counting those beyond the history, never recorded) and history trim."""
        pending = self._pending
        if not pending:
            return
        self._pending = None
        self._forgotten += self._skipped
        self._skipped = 0
        dim = self._dim
        assert dim is not None  # a switch waits only for a barrier with modes
        for tau, build, alpha, value in pending:
            known = value() if callable(value) else value  # (a value found on the read)
            self._record(tau, _Deferred(build), dim, alpha, known, False, logged=True)
        pending.clear()  # (a shallow copy sharing the deque records none of them again)

    def _follows(self, tau: float) -> bool:
        """Whether ``tau`` is a float after the last switch, waiting or recorded (the
        sequence's last time), and finite: check_next's test, inline (a LIDAR filter switches
        at every scan). False also before the first mode."""
        sequence = self._sequence
        return (
            type(tau) is float
            and bool(self._modes)
            and sequence is not None
            and sequence._times[-1] < tau < math.inf
        )

    def _checked_time(self, tau: float) -> float:
        """τ as the next switching time, or the :class:`~hnbf.SwitchingError` of
        :meth:`switch` (a time that is not finite or does not increase strictly)."""
        if self._follows(tau):
            return tau
        self._sync()  # +inf, NaN and the rest: _next_time's check and message
        return self._next_time(tau)

    def _record(
        self,
        time: float,
        mode: Barrier | _Deferred,
        dim: int,
        class_k: ClassK | None,
        value: float | None,
        warn: bool,
        logged: bool = False,
    ) -> Jump:
        """Append the validated mode switched at ``time`` and its jump (value ``value``);
        ``logged``: its time is in the sequence already (:meth:`_wait` put it
        there, and trimmed the sequence to the history)."""
        admissible = None if value is None else bool(value >= 0.0)
        modes = self._modes
        sequence = self._sequence
        if sequence is None:
            sequence = self._sequence = SwitchingSequence(time)
        elif modes and not logged:
            sequence._times.append(time)  # checked by _next_time: logged without a call
        # A frozen dataclass's __init__ sets each field through object.__setattr__; its
        # __dict__ filled by item stores is the same Jump at a third of the cost (one per scan).
        jump = _new(Jump)
        fields = jump.__dict__
        fields["index"] = self._forgotten + len(modes)
        fields["time"] = time
        fields["value"] = value
        fields["admissible"] = admissible
        modes.append(mode)
        if self._dim is None:
            self._dim = dim
        self._alphas.append(class_k)
        self._jumps.append(jump)
        history = self._history
        if history is not None and len(modes) > history:
            drop = len(modes) - history  # 0 < drop < K: the sequence has one time per mode
            if not logged:
                del sequence._times[:drop]
            del modes[:drop], self._alphas[:drop], self._jumps[:drop]
            self._forgotten += drop
        if warn and admissible is False:
            warn_at_caller(
                f"inadmissible jump at tau = {time:g} s (mode {jump.index}): the new barrier "
                f"value at the state is h = {value:.6g} < 0, so an obstacle appeared closer than "
                "the safe distance; Thm. 1 does not cover this interval and the safe set is "
                "only attractive until h ≥ 0 again",
                JumpWarning,
            )
        return jump

    def _next_time(self, tau: float) -> float:
        if self._modes:
            return self._times().check_next(tau)
        first = SwitchingSequence(tau).t0  # same finiteness check and message
        if self._sequence is not None and first != self._sequence.t0:
            raise SwitchingError(
                f"tau: got {first!r} for the first switch, expected t0 = {self._sequence.t0!r} "
                "(Def. 1: τ_1 = t0)"
            )
        return first

    # -- queries ---------------------------------------------------------------------------

    def _require_modes(self) -> None:
        self._sync()
        if not self._modes:
            raise SwitchingError(
                f"{self._name()} has no mode yet: call switch(t0, barrier) before evaluating it"
            )

    def _index(self, t: float) -> int:
        self._require_modes()
        return self._times().interval(t)

    def _mode(self, k: int) -> Barrier:
        """The barrier of mode k (an index into the kept modes), built if it was deferred."""
        mode = self._modes[k]
        if type(mode) is _Deferred:
            mode = self._modes[k] = mode.build()
        assert isinstance(mode, Barrier)
        return mode

    @property
    def t0(self) -> float:
        """Initial time t_0 = τ_1 [s]."""
        return self._times().t0

    @property
    def sequence(self) -> SwitchingSequence:
        """The switching sequence (Def. 1); empty of modes until the first switch."""
        return self._times()

    @property
    def switching_times(self) -> tuple[float, ...]:
        """(τ_1, …, τ_K) [s]: one entry per switch made so far (empty before the first)."""
        return self._times().times if self._modes else ()  # (_times records what waits)

    @property
    def jumps(self) -> list[Jump]:
        """One :class:`Jump` per switch, in order (a copy)."""
        self._sync()
        return list(self._jumps)

    @property
    def modes(self) -> tuple[Barrier, ...]:
        """The barriers (h^1, …, h^K), one per interval."""
        self._sync()
        return tuple(self._mode(k) for k in range(len(self._modes)))

    def __len__(self) -> int:
        self._sync()
        return len(self._modes)

    def mode(self, t: float) -> Mode:
        """The mode (k, h^k, α^k) in force at t, with 0-based k.

        Raises:
            SwitchingError: if there is no mode yet or ``t`` lies before t_0.
        """
        k = self._index(t)
        return Mode(k, self._mode(k), self._alphas[k])

    @property
    def dim(self) -> int:
        """State dimension n: given as ``dim``, adopted (:meth:`adopt_dim`) or the first mode's.

        Raises:
            SwitchingError: if there is no mode yet and no dimension was given or adopted.
        """
        if self._dim is None:
            raise SwitchingError(
                f"{self._name()} has no mode yet and no state "
                "dimension: pass dim=n, or call switch(t0, barrier) before using it"
            )
        return self._dim

    def adopt_dim(self, dim: int) -> None:
        """Take the state dimension n = ``dim`` when it is not known yet (no ``dim``, no mode).

        A filter over a system calls this with the system's state dimension, so that a hybrid
        barrier can be given to it before its first switch; a known dimension is left as it
        is (the caller then compares it with :attr:`dim`).

        Raises:
            InvalidParameterError: if ``dim`` is not a positive int.
        """
        dim = as_integer(dim, "dim", minimum=1)
        if self._dim is None:
            self._dim = dim

    def _value(self, x: FloatArray, t: float) -> float:
        return self._mode(self._index(t))._value(x, t)

    def _collect(
        self, x: FloatArray, t: float, eps: float, sign: float, path: LeafPath, rows: RowCollector
    ) -> float:
        # The hybrid node is transparent in leaf paths and in the almost-active test (its
        # value is the mode's, the root's value passes through): rows carry the active mode's
        # paths, and the mode's α^k, so it survives composition (h_hybrid & h_geofence).
        k = self._index(t)
        start = len(rows)
        value = self._mode(k)._collect(x, t, eps, sign, path, rows)
        rows.prescribe(start, self._alphas[k])
        return value

    def class_k_at(self, t: float) -> ClassK | None:
        """α^k of the mode active at t (``None`` if that switch gave none)."""
        k = self._index(t)
        alpha = self._alphas[k]
        return alpha if alpha is not None else self._mode(k).class_k_at(t)

    def leaves(self) -> Iterator[tuple[LeafPath, Barrier]]:
        """The leaves of the latest mode, the one in force from τ_K on.

        Leaves are time-independent only within a mode; use ``mode(t).barrier.leaves()``
        for another interval.
        """
        self._require_modes()
        return self._mode(-1).leaves()

    def _times(self) -> SwitchingSequence:
        self._sync()
        if self._sequence is None:
            raise SwitchingError(
                "HybridBarrier() has no t0 yet: its first switch sets it, call switch(t0, barrier)"
            )
        return self._sequence

    def _name(self) -> str:
        self._sync()
        t0 = "unset" if self._sequence is None else f"{self._sequence.t0:g}"
        return f"HybridBarrier(t0={t0})"

    def __repr__(self) -> str:
        self._sync()
        if not self._modes:
            return f"{self._name()[:-1]}, no modes)"
        sequence = self._times()
        return (
            f"HybridBarrier(t0={sequence.t0:g}, {len(self._modes)} modes, "
            f"latest at tau={sequence.last:g}: {self._mode(-1)!r})"
        )


__all__ = ["HybridBarrier", "Jump", "Mode"]


_new = object.__new__
