"""Switching sequences (paper Def. 1): strictly increasing, finite, τ_1 = t_0."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

import hnbf
from hnbf import SwitchingError, SwitchingSequence

finite_time = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
# Gaps bounded away from 0 so that t0 + sum(gaps) stays strictly increasing in floating point.
gaps = st.lists(st.floats(1e-3, 10.0), min_size=0, max_size=12)


def build(t0: float, increments: list[float]) -> SwitchingSequence:
    sequence = SwitchingSequence(t0)
    tau = t0
    for gap in increments:
        tau += gap
        sequence.append(tau)
    return sequence


def test_public_name_and_error_type() -> None:
    assert hnbf.SwitchingSequence is SwitchingSequence
    assert issubclass(SwitchingError, ValueError)
    assert issubclass(SwitchingError, hnbf.HNBFError)


@given(finite_time, gaps)
def test_times_are_the_appended_ones_and_start_at_t0(t0: float, increments: list[float]) -> None:
    sequence = build(t0, increments)
    times = sequence.times
    assert isinstance(times, tuple)
    assert times[0] == sequence.t0 == t0
    assert len(sequence) == len(times) == len(increments) + 1
    assert all(a < b for a, b in itertools.pairwise(times))
    assert sequence.last == times[-1]
    assert list(sequence) == list(times)


@given(finite_time, gaps, st.floats(0.0, 1.0), st.data())
def test_interval_maps_every_time_to_its_interval(
    t0: float, increments: list[float], fraction: float, data: st.DataObject
) -> None:
    sequence = build(t0, increments)
    times = sequence.times
    k = data.draw(st.integers(0, len(times) - 1))
    start, end = sequence.bounds(k)
    assert start == times[k]
    # A time inside [τ_k, τ_{k+1}), its left end, and for the last interval a far-future time.
    inside = start + fraction * ((end if math.isfinite(end) else start + 100.0) - start)
    if inside >= end:  # rounding can push start + 1.0 * gap onto τ_{k+1}
        inside = start
    for t in (start, inside):
        found = sequence.interval(t)
        assert found == k
        assert times[found] <= t
        assert found + 1 == len(times) or t < times[found + 1]
    assert sequence.interval(times[-1] + 1e9) == len(times) - 1
    assert sequence.intervals_until(start) == k + 1


@given(finite_time, gaps, st.floats(0.0, 2.0))
def test_append_rejects_times_not_strictly_after_the_last(
    t0: float, increments: list[float], back: float
) -> None:
    sequence = build(t0, increments)
    before = sequence.times
    with pytest.raises(SwitchingError, match="strictly greater"):
        sequence.append(sequence.last - back)
    assert sequence.times == before  # a rejected switch changes nothing


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "soon", "1.5", True, 1j, None])
def test_non_finite_or_non_numeric_times_are_rejected(bad: object) -> None:
    sequence = SwitchingSequence(0.0)
    with pytest.raises(SwitchingError):
        sequence.append(bad)  # type: ignore[arg-type]
    with pytest.raises(SwitchingError):
        SwitchingSequence(bad)  # type: ignore[arg-type]
    with pytest.raises(SwitchingError):
        sequence.interval(bad)  # type: ignore[arg-type]
    assert sequence.times == (0.0,)


def test_time_before_t0_raises_and_last_interval_is_open_ended() -> None:
    sequence = SwitchingSequence(1.0)
    with pytest.raises(SwitchingError, match="t0"):
        sequence.interval(0.999)
    assert sequence.interval(1.0) == 0
    assert sequence.bounds(0) == (1.0, math.inf)
    sequence.append(2.0)
    assert sequence.bounds(0) == (1.0, 2.0)
    assert [sequence.interval(t) for t in (1.0, 1.5, 2.0 - 1e-12, 2.0, 1e12)] == [0, 0, 0, 1, 1]
    with pytest.raises(SwitchingError, match="index"):
        sequence.bounds(2)
    assert repr(sequence) == "SwitchingSequence([1, 2])"


def test_intervals_until_is_def1_k_t1() -> None:
    sequence = build(0.0, [1.0, 1.0])  # τ = 0, 1, 2
    assert [sequence.intervals_until(t) for t in (0.0, 0.5, 1.0, 1.5, 2.0, 9.0)] == [
        1,
        1,
        2,
        2,
        3,
        3,
    ]
