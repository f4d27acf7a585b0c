"""Regression tests: the inputs the fuzz targets found, each reduced to its minimum.

Each test states the contract of issue 11 for its input: a typed error
(:class:`hnbf.HNBFError`, named where one is clearly right) or a finite command with a
documented status, in bounded time. Tests of bugs that are still open fail until the
library is fixed; nothing here is marked xfail.
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hnbf import (
    DiskBarrier,
    HalfSpaceBarrier,
    HNBFError,
    InvalidParameterError,
    LaserScan,
    LidarSafetyFilter,
    PointSetBarrier,
    SafetyFilter,
    ScenarioError,
    any_of,
)
from hnbf.apps.sim.scenario import load_scenario
from hnbf.core.systems import SingleIntegrator

from .harness import STATUSES, Hang, time_limit
from .targets import SCENARIO_DIR, run_snippet

POINT = np.array([[0.5, 0.0]])
"""One LIDAR point 0.5 m ahead of the robot."""

HUGE_INT = 10**400
"""An int that float() cannot convert (OverflowError)."""


def typed_or_finite(call: Callable[[], Any]) -> None:
    """``call()`` raises an HNBFError or returns results with a finite ``u`` and a
    documented status (hnbf's warnings allowed)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = call()
        except HNBFError:
            return
    for item in result if isinstance(result, list) else [result]:
        assert np.isfinite(item.u).all(), f"u = {item.u} with status {item.status!r}"
        assert item.status in STATUSES


# ------------------------------------------------------------ LaserScan (fixed)
def test_scan_sensor_pose_with_a_huge_int() -> None:
    # Was OverflowError from np.asarray(..., dtype=float64) in _validation.as_vector.
    with pytest.raises(InvalidParameterError):
        LaserScan([1.0], 0.0, 0.1, 0.0, 2.0, sensor_pose=(HUGE_INT, 0.0, 0.0))


# ------------------------------------------- huge ints in vectors (open: as_vector)
def _disk_filter() -> SafetyFilter:
    return SafetyFilter(SingleIntegrator(2), DiskBarrier([0.0, 0.0], 1.0), alpha=1.0)


@pytest.mark.parametrize(
    "call",
    [
        pytest.param(
            lambda: LidarSafetyFilter(0.05, 0.2).filter(POINT, (HUGE_INT, 0.0)), id="u_nom"
        ),
        pytest.param(
            lambda: LidarSafetyFilter(0.05, 0.2, sensor_pose=(HUGE_INT, 0.0, 0.0)),
            id="filter-sensor_pose",
        ),
        pytest.param(
            lambda: LidarSafetyFilter(0.05, 0.2).update_scan(POINT, (HUGE_INT, 0.0, 0.0)),
            id="update_scan-pose",
        ),
        pytest.param(
            lambda: _disk_filter().filter([HUGE_INT, 0.0], [0.0, 0.0]), id="SafetyFilter-x"
        ),
        pytest.param(
            lambda: _disk_filter().filter([2.0, 0.0], [HUGE_INT, 0.0]), id="SafetyFilter-u_nom"
        ),
    ],
)
def test_huge_int_in_a_vector_is_a_typed_error(call: Callable[[], Any]) -> None:
    # OverflowError: int too large to convert to float, at src/hnbf/_validation.py:21
    # (as_vector: np.asarray(value, dtype=np.float64) catches TypeError/ValueError only).
    with pytest.raises(InvalidParameterError):
        call()


def test_filter_at_pose_with_a_huge_int() -> None:
    lidar = LidarSafetyFilter(0.05, 0.2)
    lidar.update_scan(POINT, (0.0, 0.0, 0.0), time=0.0)
    with pytest.raises(InvalidParameterError):
        lidar.filter_at((HUGE_INT, 0.0, 0.0), (0.1, 0.0), time=0.1)


# --------------------------------------------- r² overflows (open: barriers, lidar)
def test_lidar_huge_safe_distance_filter() -> None:
    # OverflowError: (34, 'Numerical result out of range') at src/hnbf/robots/lidar.py
    # LidarSafetyFilter._certified: ``self.safe_distance**2`` (float ** raises).
    typed_or_finite(lambda: LidarSafetyFilter(0.05, 1e200).filter(POINT, (0.1, 0.0)))


def test_lidar_huge_safe_distance_update_scan() -> None:
    # OverflowError at src/hnbf/core/barriers/leaves.py:368, PointSetBarrier._components:
    # ``squared - self._radius**2``, reached from update_scan's jump check.
    typed_or_finite(
        lambda: LidarSafetyFilter(0.05, 1e200).update_scan(POINT, (0.0, 0.0, 0.0), time=0.0)
    )


def test_disk_with_a_huge_radius() -> None:
    # OverflowError at src/hnbf/core/barriers/leaves.py:85, DiskBarrier._value:
    # ``float(delta @ delta) - self._radius**2``.
    sf = SafetyFilter(SingleIntegrator(2), DiskBarrier([0.0, 0.0], 1e200), alpha=1.0)
    typed_or_finite(lambda: sf.filter([0.0, 0.0], [0.0, 0.0]))


@pytest.mark.parametrize(
    "call",
    [
        pytest.param(lambda: DiskBarrier([0.0], 1e200).value([0.0]), id="DiskBarrier.value"),
        pytest.param(
            lambda: PointSetBarrier([[0.0, 0.0]], 1e200).value([1.0, 0.0]),
            id="PointSetBarrier.value",
        ),
        pytest.param(
            lambda: SafetyFilter(
                SingleIntegrator(2), PointSetBarrier([[0.0, 0.0]], 1e200), alpha=1.0
            ).filter([1.0, 0.0], [0.0, 0.0]),
            id="SafetyFilter-PointSetBarrier",
        ),
        pytest.param(
            lambda: SafetyFilter(
                SingleIntegrator(1), DiskBarrier([-1.092], 2.4937846696361805e306), alpha=1.0
            ).filter([-3.0], [-2.0]),
            id="SafetyFilter-DiskBarrier",
        ),
    ],
)
def test_squared_radius_overflow_is_typed(call: Callable[[], Any]) -> None:
    # OverflowError from ``radius**2`` (float ** raises where float * gives inf):
    # src/hnbf/core/barriers/leaves.py (DiskBarrier._value, PointSetBarrier._components) and
    # src/hnbf/core/barriers/plan.py (the plan's visit of DiskBarrier / PointSetBarrier, at
    # SafetyFilter construction).
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = call()
        except HNBFError:
            return
    if isinstance(result, float):
        assert not math.isnan(result)
    else:
        typed_or_finite(lambda: result)


def test_disk_with_a_huge_radius_in_a_composition() -> None:
    # OverflowError at src/hnbf/core/barriers/plan.py:132 (visit):
    # ``offset = np.array([sign * barrier.radius**2])``.
    sf = SafetyFilter(
        SingleIntegrator(1),
        any_of([DiskBarrier([0.532], 1.0981473634399474e308)]),
        alpha=1e300,
        input_bounds=([-1.0], [1.0]),
    )
    typed_or_finite(lambda: sf.filter([0.552], [-0.636]))


# ------------------------------------------------- u_nom at the float maximum
def test_lidar_u_nom_at_the_float_maximum() -> None:
    # Found as u = [nan, nan] with status "optimal" (a LaserScan, below_min="obstacle",
    # u_nom = (1.797e308, π)); now a typed SolverError. q = −P u_nom overflows.
    lidar = LidarSafetyFilter(0.05, 0.3)
    typed_or_finite(lambda: lidar.filter(np.array([[0.3, 0.0]]), (1.7976931348623157e308, 0.0)))
    typed_or_finite(lambda: lidar.filter(np.array([[0.3, 0.0]]), (1.7976931348623157e308, math.pi)))


def test_lidar_u_nom_at_the_float_maximum_on_a_scan() -> None:
    scan = LaserScan(
        np.array([0.1, math.nan, -math.inf, 0.28, 3.5, math.inf], dtype=np.float32),
        angle_min=-0.607,
        angle_increment=0.0982,
        range_min=0.2496,
        range_max=1.489,
        below_min="obstacle",
    )
    lidar = LidarSafetyFilter(0.05, 0.3, gamma=1.0, eps=0.0, alpha=1.0, history=1)
    typed_or_finite(lambda: lidar.filter(scan, (1.7976931348623157e308, math.pi)))


def test_lidar_bound_projection_of_a_huge_u_nom() -> None:
    # u = [inf, -1.0] with status "unconstrained" (backend daqp): ω = −20 breaks the bound,
    # the G-norm projection onto the bounds overflows v, and SafetyQP.accept
    # (src/hnbf/core/filtering/qp.py, the residual fast path) passes it: inf − inf is NaN and
    # max(0.0, nan) is 0.0, so the residual reads 0 for a non-finite u.
    lidar = LidarSafetyFilter(0.05, 0.3, input_bounds=((-math.inf, -1.0), (math.inf, 1.0)))
    typed_or_finite(lambda: lidar.filter(np.zeros((0, 2)), (1.7976931348623157e308, -20.0)))


def test_lidar_bound_projection_of_a_huge_u_nom_on_a_scan() -> None:
    # As found (atheris): u = [inf, -1.0] with status "optimal".
    lidar = LidarSafetyFilter(
        0.05,
        0.3,
        input_bounds=((-math.inf, -1.0), (math.inf, 1.0)),
        robot_radius=0.1,
        max_scan_age=1e300,
        history=2,
    )
    scan = LaserScan(
        np.array([3.284, 2.632, 0.184, 3.888], dtype=np.float32),
        angle_min=-0.5014379797371933,
        angle_increment=1.5707963267948966,
        range_min=0.2856,
        range_max=7.515,
        time=35.4,
        sensor_pose=(-0.1572, 0.18, 2.3750440461138833),
    )
    typed_or_finite(lambda: lidar.filter(scan, (1.7976931348623157e308, -20.0)))


def test_safety_filter_row_bound_past_the_float_range() -> None:
    # u = [inf] with status "optimal" (backend dense): the row 1e-12·u ≥ α(−h) ≈ 1.8e301
    # needs u ≥ 1.8e313; the 1-D dense solver returns inf
    # (src/hnbf/backends/dense/_m1.py, interval_1d) and SafetyQP.accept lets it through.
    sf = SafetyFilter(SingleIntegrator(1), HalfSpaceBarrier([1e-12], 18.28), alpha=1e300)
    typed_or_finite(lambda: sf.filter([-3.0], [-2.0]))


# ------------------------------------------ slow relaxation (open: lidar / dense)
SLOW_SCAN_RANGES = (
    "nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 1.844 0.0 "
    "0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "1.844 0.0 0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 1.844 0.0 0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 1.844 0.0 0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 1.844 0.0 0.004 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 nan 1.432 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 1.844 0.0 0.004 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 nan 1.432 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 1.844 0.0 0.004 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 nan 1.432 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 1.844 0.0 0.004 "
    "0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 1.844 0.0 "
    "0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "1.844 0.0 0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 1.844 0.0 0.004 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 0.096 "
    "0.096 0.096 0.096 0.096 0.096 nan 1.432 0.096 0.096 0.096 0.096 0.096 0.096 "
)
"""The 360 ranges [m] (float32, space-separated) of the scan the atheris run found."""


def test_lidar_relaxed_huge_u_nom_on_a_full_scan_is_not_a_hang() -> None:
    # 18.6 s (uninstrumented, two loaded cores) in LidarSafetyFilter.filter -> _solve ->
    # the relaxation on the dense solver (src/hnbf/backends/dense/_general.py,
    # goldfarb_idnani / step_directions) for 303 almost-active rows and u_nom = (1e300,
    # 1e300); it ends "relaxed" with u = (8.5e293, 1.0). The same scan takes 0.07 s at
    # u_nom = (1e10, 1e10). The per-input alarm interrupts the pure-Python solver at 5 s.
    ranges = np.array([float(r) for r in SLOW_SCAN_RANGES.split()], dtype=np.float32)
    lidar = LidarSafetyFilter(
        0.05,
        0.3,
        input_bounds=((-math.inf, -1.0), (math.inf, 1.0)),
        backend="planar",
        on_blind="ignore",
    )
    scan = LaserScan(
        ranges,
        angle_min=-3.054194429903638,
        angle_increment=0.012975999999999998,
        range_min=0.007199999999999999,
        range_max=0.776,
        time=2.4,
    )
    try:
        with time_limit(5.0):
            typed_or_finite(lambda: lidar.filter(scan, (1e300, 1e300)))
    except Hang:
        pytest.fail("LidarSafetyFilter.filter ran longer than 5 s")


# ------------------------------------------------ a slow backend (open: proxsuite)
PROXSUITE_CASES = textwrap.dedent(
    """
    import sys, warnings
    warnings.simplefilter("ignore")
    from hnbf import DiskBarrier, HalfSpaceBarrier, SafetyFilter
    from hnbf.core.class_k import cubic, linear
    from hnbf.core.systems import SingleIntegrator
    # 1 (fixed): 15-35 s on a 1-D QP with q ≈ 1e10 before the dense fallback.
    sf = SafetyFilter(SingleIntegrator(1), HalfSpaceBarrier([4.093], -1.136),
                      alpha=linear(10.0), backend="proxsuite")
    result = sf.filter([-2.994], [-1e10])
    assert abs(result.u[0] - 27.16452968) < 1e-6, result
    print("case 1 done", flush=True)
    # 2 (open): 15 s for u_nom = (-1.4, 1e150) against the bounds [-1, 0]^2.
    sf = SafetyFilter(SingleIntegrator(2), DiskBarrier([0.68, 0.732], 5e-324),
                      alpha=cubic(10.0), eps=7.699,
                      input_bounds=([-1.0, -1.0], [0.0, 0.0]), backend="proxsuite")
    result = sf.filter([0.246, 1.628], [-1.368, 1e150])
    assert list(result.u) == [-1.0, 0.0], result
    print("case 2 done", flush=True)
    """
)


def test_proxsuite_on_huge_nominal_inputs_is_not_a_hang() -> None:
    # The fuzzer's per-input limit could not stop these: ProxQP iterates in native code
    # (max_iter = 10 000, eps_abs = 1e-12, src/hnbf/backends/proxsuite_.py) before hnbf
    # falls back to the dense solver. One fresh interpreter for both cases, so that the
    # suite pays at most the timeout (native code cannot be interrupted in-process).
    pytest.importorskip("proxsuite")
    try:
        subprocess.run(
            [sys.executable, "-c", PROXSUITE_CASES],
            check=True,
            timeout=10.0,
            capture_output=True,
            text=True,
        )
    except subprocess.TimeoutExpired as error:
        done = error.stdout if isinstance(error.stdout, str) else (error.stdout or b"").decode()
        pytest.fail(f"SafetyFilter(backend='proxsuite') ran past 10 s; finished: {done!r}")
    except subprocess.CalledProcessError as error:
        pytest.fail(f"the ProxQP cases failed:\n{error.stdout}{error.stderr}")


# ------------------------------------------------------------- scenario (fixed)
def _scenario_with(tmp_path: Path, key: str, value: str) -> Path:
    text = (SCENARIO_DIR / "paper.toml").read_text(encoding="utf-8")
    lines = [
        f"{key} = {value}" if line.startswith(f"{key} ") else line for line in text.split("\n")
    ]
    path = tmp_path / "mutated.toml"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        # RecursionError from tomllib's recursive parse_array.
        ("start", "[" * 3000 + "]" * 3000, "nested too deeply"),
        ("start", "{a=" * 2000 + "1" + "}" * 2000, "nested too deeply"),
        # OverflowError from float(int) in scenario._as_number.
        ("radius", "1" + "0" * 400, "robot.radius: got an integer of 1329 bits"),
        ("start", "[0.3, 0.3, 1" + "0" * 400 + "]", "robot.start"),
        # ValueError (int()'s 4300-digit limit) escaping tomllib.
        ("radius", "1" + "0" * 5000, "not valid TOML"),
    ],
    ids=["deep-array", "deep-table", "huge-int", "huge-int-in-array", "int-digit-limit"],
)
def test_scenario_loader_typed_errors(tmp_path: Path, key: str, value: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message):
        load_scenario(_scenario_with(tmp_path, key, value))


def test_snippets_run_as_reproducers() -> None:
    # The reproducers that the fuzzer prints are runnable as they are.
    scan = run_snippet("result = LaserScan([1.0, math.nan], 0.0, 0.1, 0.0, 2.0)")
    assert scan.n_valid == 1
