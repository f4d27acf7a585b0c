"""Hybrid forward invariance (paper Def. 2) checked on logged trajectories."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hnbf import (
    DimensionError,
    DiskBarrier,
    HalfSpaceBarrier,
    HybridBarrier,
    InvalidParameterError,
    JumpWarning,
    PointSetBarrier,
    SwitchingError,
)
from hnbf.core import verify
from hnbf.core.verify import HybridInvarianceReport, hybrid_forward_invariance

UNIT_DISK = DiskBarrier([0.0, 0.0], 1.0)


def test_plain_barrier_violation_is_found_at_its_first_time() -> None:
    times = [0.0, 1.0, 2.0, 3.0]
    states = [[2.0, 0.0], [1.5, 0.0], [0.5, 0.0], [2.0, 0.0]]  # h = 3, 1.25, −0.75, 3
    report = verify.hybrid_forward_invariance(times, states, UNIT_DISK)
    assert isinstance(report, HybridInvarianceReport)
    assert dict(report.interval_min) == {0: -0.75}
    assert report.switching_times == (0.0,)
    assert report.jump_values == (3.0,)
    assert report.jump_admissible == (True,)
    assert report.all_jumps_admissible
    assert not report.implication_held
    assert not report.hybrid_forward_invariant
    assert report.first_violation == 2.0
    assert report.premise_until == math.inf
    assert report.min_h == -0.75
    assert report.tol == 0.0
    # A tolerance at least as large as the dip accepts the log.
    assert hybrid_forward_invariance(times, states, UNIT_DISK, tol=0.75).implication_held


def test_report_is_frozen() -> None:
    report = hybrid_forward_invariance([0.0], [[2.0, 0.0]], UNIT_DISK)
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.min_h = 0.0  # type: ignore[misc]
    with pytest.raises(TypeError):
        report.interval_min[0] = 1.0  # type: ignore[index]


def test_plain_barrier_with_switching_times_and_interpolated_jumps() -> None:
    times = [0.0, 1.0, 2.0, 3.0]
    states = [[3.0, 0.0], [1.0, 0.0], [2.0, 0.0], [0.0, 0.0]]
    report = hybrid_forward_invariance(times, states, UNIT_DISK, switching_times=[0.0, 1.5, 9.0])
    assert dict(report.interval_min) == {0: 0.0, 1: -1.0}
    # x(1.5) is interpolated between [1, 0] and [2, 0]; the switch at 9 s is after the log.
    assert report.jump_values == (8.0, pytest.approx(1.25))
    assert report.switching_times == (0.0, 1.5, 9.0)
    assert report.first_violation == 3.0
    with pytest.raises(SwitchingError):
        hybrid_forward_invariance(times, states, UNIT_DISK, switching_times=[0.0, 0.0])
    with pytest.raises(SwitchingError):
        hybrid_forward_invariance(times, states, UNIT_DISK, switching_times=[])


def test_hybrid_barrier_inadmissible_jump_makes_the_rest_vacuous() -> None:
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([5.0, 0.0], 1.0), state=[0.0, 0.0])
    with pytest.warns(JumpWarning):
        hybrid.switch(1.0, DiskBarrier([1.2, 0.0], 1.0), state=[1.0, 0.0])
    times = [0.0, 0.5, 1.0, 1.5, 2.0]
    states = [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0], [0.8, 0.0], [0.1, 0.0]]
    report = hybrid_forward_invariance(times, states, hybrid)
    assert report.jump_admissible == (True, False)
    assert report.jump_values == (24.0, pytest.approx(-0.96))
    assert not report.all_jumps_admissible
    assert report.premise_until == 1.0
    # h < 0 at 1.0 and 1.5, but the premise of Def. 2 fails from τ_2 = 1 on.
    assert report.implication_held
    assert report.first_violation is None
    assert report.interval_min[1] == pytest.approx(-0.96)
    assert report.min_h == pytest.approx(-0.96)
    with pytest.raises(InvalidParameterError, match="switching_times"):
        hybrid_forward_invariance(times, states, hybrid, switching_times=[0.0])


def _rounding_jump_log() -> tuple[HybridBarrier, list[float], list[list[float]]]:
    """A jump that misses h ≥ 0 by rounding (h = −5.6e-17), then a sample at h = −1."""
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([5.0, 0.0], 1.0), state=[0.0, 0.0])
    # h = x_1 − (0.1 + 0.2) at x_1 = 0.3 is 0 in exact arithmetic, −5.6e-17 in floats.
    boundary = HalfSpaceBarrier([1.0, 0.0], 0.1 + 0.2)
    jump = hybrid.switch(1.0, boundary, state=[0.3, 0.0], warn=False)
    assert jump.value is not None
    assert -1e-15 < jump.value < 0.0
    times = [0.0, 0.5, 1.0, 1.5]
    states = [[0.0, 0.0], [0.15, 0.0], [0.3, 0.0], [-0.7, 0.0]]  # h = −1 at 1.5 s
    return hybrid, times, states


def test_a_jump_missing_admissibility_by_rounding_is_judged_with_tol() -> None:
    hybrid, times, states = _rounding_jump_log()
    report = hybrid_forward_invariance(times, states, hybrid, tol=1e-9)
    assert report.jump_admissible == (True, True)
    assert report.all_jumps_admissible
    assert report.premise_until == math.inf
    # The premise holds, so the sample at h = −1 refutes Def. 2.
    assert not report.implication_held
    assert report.first_violation == 1.5
    assert report.unsafe_times == (1.5,)
    # A plain barrier whose switch is read from the log is judged the same way.
    plain = hybrid_forward_invariance(
        times[2:], states[2:], hybrid.modes[1], tol=1e-9, switching_times=[1.0]
    )
    assert plain.jump_admissible == (True,)
    assert plain.first_violation == 1.5


def test_samples_after_an_inadmissible_jump_are_still_reported() -> None:
    hybrid, times, states = _rounding_jump_log()
    report = hybrid_forward_invariance(times, states, hybrid)  # tol = 0: the jump fails
    assert report.jump_admissible == (True, False)
    assert report.premise_until == 1.0
    assert report.implication_held  # Def. 2 is vacuous from τ_2 = 1 s on ...
    assert report.first_violation is None
    assert report.unsafe_times == (1.0, 1.5)  # ... but the unsafe samples are reported
    assert report.first_unsafe == 1.0
    assert report.min_h == pytest.approx(-1.0)
    safe = hybrid_forward_invariance(times[:2], states[:2], hybrid)
    assert safe.unsafe_times == ()
    assert safe.first_unsafe is None


def test_hybrid_barrier_unknown_jump_values_come_from_the_log() -> None:
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([5.0, 0.0], 1.0))
    hybrid.switch(1.0, DiskBarrier([1.2, 0.0], 1.0))
    hybrid.switch(5.0, DiskBarrier([0.0, 0.0], 1.0))
    times = [0.0, 0.5, 1.0, 1.0, 1.5]  # the switching time is logged twice
    states = [[0.0, 0.0], [0.5, 0.0], [3.0, 0.0], [3.0, 0.0], [0.8, 0.0]]
    report = hybrid_forward_invariance(times, states, hybrid, tol=0.1)
    assert report.jump_values == (24.0, pytest.approx(2.24))
    assert report.jump_admissible == (True, True)
    assert report.all_jumps_admissible
    assert report.switching_times == (0.0, 1.0, 5.0)
    assert not report.implication_held
    assert report.first_violation == 1.5


def test_log_starting_after_t0_leaves_unrecorded_jumps_unknown() -> None:
    hybrid = HybridBarrier(0.0)
    hybrid.switch(0.0, DiskBarrier([5.0, 0.0], 1.0))
    report = hybrid_forward_invariance([0.5, 1.0], [[0.0, 0.0], [0.0, 0.0]], hybrid)
    assert report.jump_admissible == (None,)
    assert not report.all_jumps_admissible  # not established
    assert report.implication_held  # unknown counts as admissible: h ≥ 0 was still checked
    with pytest.raises(SwitchingError, match="t0"):
        hybrid_forward_invariance([-1.0], [[0.0, 0.0]], hybrid)


@pytest.mark.parametrize(
    ("times", "states", "tol", "error"),
    [
        ([[0.0, 1.0]], [[2.0, 0.0], [2.0, 0.0]], 0.0, DimensionError),
        ([], np.zeros((0, 2)), 0.0, DimensionError),
        ([0.0, 1.0], [[2.0, 0.0]], 0.0, DimensionError),
        ([0.0, 1.0], [[2.0, 0.0, 1.0], [2.0, 0.0, 1.0]], 0.0, DimensionError),
        ([0.0, math.nan], [[2.0, 0.0], [2.0, 0.0]], 0.0, InvalidParameterError),
        ([0.0, 1.0], [[2.0, math.inf], [2.0, 0.0]], 0.0, InvalidParameterError),
        ([1.0, 0.0], [[2.0, 0.0], [2.0, 0.0]], 0.0, InvalidParameterError),
        ([0.0, 1.0], [[2.0, 0.0], [2.0, 0.0]], -1e-3, InvalidParameterError),
        ([0.0, 1.0], [[2.0, 0.0], [2.0, 0.0]], math.nan, InvalidParameterError),
    ],
)
def test_invalid_logs_are_rejected(
    times: object, states: object, tol: float, error: type[Exception]
) -> None:
    with pytest.raises(error):
        hybrid_forward_invariance(times, states, UNIT_DISK, tol=tol)  # type: ignore[arg-type]


def test_barrier_must_be_a_barrier() -> None:
    with pytest.raises(InvalidParameterError, match="Barrier"):
        hybrid_forward_invariance([0.0], [[0.0, 0.0]], "disk")  # type: ignore[arg-type]


coordinate = st.floats(-2.0, 2.0, allow_nan=False, allow_infinity=False)
point2 = st.tuples(coordinate, coordinate)


@given(
    st.lists(st.lists(point2, min_size=1, max_size=4), min_size=1, max_size=4),
    st.lists(point2, min_size=1, max_size=30),
    st.floats(0.0, 0.5),
)
def test_report_is_consistent_with_the_log(
    sets: list[list[tuple[float, float]]], log: list[tuple[float, float]], tol: float
) -> None:
    hybrid = HybridBarrier(0.0)
    for k, points in enumerate(sets):
        hybrid.switch(float(k), PointSetBarrier(points, 0.5))
    times = np.linspace(0.0, len(sets), len(log))
    states = np.array(log)
    values = [hybrid.value(x, t) for t, x in zip(times, states, strict=True)]
    report = hybrid_forward_invariance(times, states, hybrid, tol=tol)
    assert report.min_h == min(values)
    assert min(report.interval_min.values()) == report.min_h
    assert set(report.interval_min) <= set(range(len(sets)))
    # Jumps without a recorded state are read from the log, so they are all known here.
    assert all(a is not None for a in report.jump_admissible)
    if report.all_jumps_admissible:
        assert report.implication_held == (report.min_h >= -tol)
    unsafe = tuple(float(t) for t, v in zip(times, values, strict=True) if v < -tol)
    assert report.unsafe_times == unsafe
    if report.first_violation is not None:
        assert report.first_violation in report.unsafe_times
        index = int(np.flatnonzero(times == report.first_violation)[0])
        assert values[index] < -tol
        assert all(v >= -tol for v in values[:index])


def test_theory_map_names_existing_tests() -> None:
    """docs/theory.md maps Sec. III to test node ids; each must name a test that exists."""
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    text = (root / "docs" / "theory.md").read_text(encoding="utf-8")
    node_ids = set(re.findall(r"(tests/(?:\w+/)*test_\w+\.py)::(test_\w+)", text))
    assert len(node_ids) >= 15
    for path, name in sorted(node_ids):
        source = (root / path).read_text(encoding="utf-8")
        assert re.search(rf"^def {name}\(", source, re.MULTILINE), f"{path}::{name}"
    for item in ("Def. 1", "Def. 2", "Def. 3", "Def. 4", "Def. 5", "Thm. 1", "Thm. 2"):
        assert f"| {item}" in text, item
    for item in ("eq. (9)", "eq. (10)", "eq. (11)", "Alg. 1"):
        assert f"| {item} |" in text, item
