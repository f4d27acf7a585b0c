"""Switching sequences {τ_k} (paper Def. 1).

A switching sequence is strictly increasing, unbounded and starts at τ_1 = t_0. The
sequence here is the finite log of the switches seen so far, so unboundedness cannot be
checked: the last interval [τ_K, ∞) is open-ended, and it stays the interval of every
later time until the next :meth:`SwitchingSequence.append`.

Indexing is 0-based: index ``k`` into :attr:`SwitchingSequence.times` is the paper's
interval k + 1, so ``times[0]`` is τ_1 = t_0 and interval ``k`` is [times[k], times[k+1]).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterator

from hnbf._validation import as_scalar
from hnbf.errors import InvalidParameterError, SwitchingError


def _finite_time(value: float, name: str) -> float:
    if type(value) is float and math.isfinite(value):
        return value  # every query of a hybrid barrier passes here: skip the general check
    # The shared check (it also refuses bools and numeric strings), raised as Def. 1's error.
    try:
        return as_scalar(value, name)
    except InvalidParameterError as error:
        raise SwitchingError(f"{error} (a time [s])") from error


class SwitchingSequence:
    """The switching times τ_1 = t_0 < τ_2 < … of Def. 1, logged as they happen.

    Args:
        t0: initial time t_0 = τ_1 [s].

    Raises:
        SwitchingError: if ``t0`` is not a finite number.

    Example:
        >>> sequence = SwitchingSequence(0.0)
        >>> sequence.append(0.2)
        >>> sequence.interval(0.1), sequence.interval(0.2), sequence.interval(5.0)
        (0, 1, 1)
    """

    __slots__ = ("_times",)

    def __init__(self, t0: float) -> None:
        self._times: list[float] = [_finite_time(t0, "t0")]

    @property
    def t0(self) -> float:
        """Initial time t_0 = τ_1 [s]."""
        return self._times[0]

    @property
    def times(self) -> tuple[float, ...]:
        """The switching times (τ_1, …, τ_K) [s], strictly increasing."""
        return tuple(self._times)

    @property
    def last(self) -> float:
        """The latest switching time τ_K [s], where the open-ended last interval starts."""
        return self._times[-1]

    def __len__(self) -> int:
        return len(self._times)

    def __iter__(self) -> Iterator[float]:
        return iter(tuple(self._times))

    def __getitem__(self, k: int) -> float:
        return self._times[k]

    def append(self, tau: float) -> None:
        """Log the next switch τ_{K+1}.

        Args:
            tau: switching time [s]; must be finite and strictly greater than τ_K.

        Raises:
            SwitchingError: if ``tau`` is not finite or not strictly greater than the last time.
        """
        self._times.append(self.check_next(tau))

    def forget(self, count: int) -> None:
        """Drop the first ``count`` intervals: t_0 becomes τ_{count+1} (bounded memory).

        Raises:
            SwitchingError: if ``count`` is not in 0 … K − 1 (the last interval stays).
        """
        if isinstance(count, bool) or not isinstance(count, int) or not 0 <= count < len(self):
            raise SwitchingError(
                f"count: got {count!r}, expected an int in 0..{len(self) - 1} (the last "
                "interval is always kept)"
            )
        del self._times[:count]

    def check_next(self, tau: float) -> float:
        """Validate a candidate next switching time without logging it.

        Returns:
            ``tau`` as a float.

        Raises:
            SwitchingError: if ``tau`` is not finite or not strictly greater than the last time.
        """
        time = _finite_time(tau, "tau")
        if not time > self._times[-1]:
            raise SwitchingError(
                f"tau: got {time!r}, expected a time strictly greater than the last switching "
                f"time {self._times[-1]!r} (Def. 1: switching times strictly increase)"
            )
        return time

    def interval(self, t: float) -> int:
        """The 0-based index k of the interval [τ_{k+1}, τ_{k+2}) (paper numbering) holding t.

        In the 0-based numbering of :attr:`times`, the result k satisfies
        ``times[k] <= t < times[k + 1]``, with ``times[K]`` = +∞ for the last interval.

        Args:
            t: time [s], t ≥ t_0.

        Raises:
            SwitchingError: if ``t`` is not finite or lies before t_0.
        """
        time = _finite_time(t, "t")
        if time < self._times[0]:
            raise SwitchingError(
                f"t: got {time!r}, expected a time ≥ t0 = {self._times[0]!r} "
                "(the switching sequence starts at t0)"
            )
        return bisect.bisect_right(self._times, time) - 1

    def bounds(self, k: int) -> tuple[float, float]:
        """The interval [τ_k, τ_{k+1}) of 0-based index k; the last one ends at +∞ [s]."""
        if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < len(self._times):
            raise SwitchingError(
                f"k: got {k!r}, expected an interval index in 0..{len(self._times) - 1}"
            )
        end = self._times[k + 1] if k + 1 < len(self._times) else math.inf
        return self._times[k], end

    def intervals_until(self, t1: float) -> int:
        """K_{t_1} of Def. 1: how many intervals meet [t_0, t_1].

        This is the number of switching times τ_k ≤ t_1, i.e. ``interval(t1) + 1``. The paper
        covers [t_0, t_1] with closed intervals [τ_k, τ_{k+1}], which would count one interval
        fewer when t_1 is exactly a switching time; the half-open count used here also
        includes the jump at τ_k = t_1, which the proof of Thm. 1 needs for the state at t_1.

        Raises:
            SwitchingError: if ``t1`` is not finite or lies before t_0.
        """
        return self.interval(t1) + 1

    def __repr__(self) -> str:
        shown = ", ".join(f"{t:g}" for t in self._times[:8])
        more = ", ..." if len(self._times) > 8 else ""
        return f"SwitchingSequence([{shown}{more}])"


__all__ = ["SwitchingSequence"]
