"""The compiled LIDAR step (hnbf.robots.lidar_jit) against the NumPy pipeline it replaces.

The kernel claims the same command bit for bit, the same status, h, residual and almost-active
rows, and to leave every case it does not decide (bad input, overflow, degenerate or
infeasible QPs) to the NumPy pipeline. Each test builds the same filter twice: compiled, and
with ``HNBF_JIT=0`` (the NumPy path), and compares what a user sees.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hnbf
from hnbf import InvalidParameterError, LaserScan, LidarSafetyFilter, SensorError, _jit
from hnbf.core.class_k import power
from hnbf.robots import laser_scan
from hnbf.robots.lidar import PLANAR_BACKEND, TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.lidar_rows import point_rows, unit_vectors
from hnbf.robots.lidar_sampled import almost_active_margin, call_timing, decay

if not _jit.enabled():
    pytest.skip(
        "the compiled kernels need numba (the fast extra) and HNBF_JIT not set to 0",
        allow_module_level=True,
    )

seeds = st.integers(0, 2**32 - 1)


def pair(**options: Any) -> tuple[LidarSafetyFilter, LidarSafetyFilter]:
    """(the compiled filter, the same filter on the NumPy path)."""
    options.setdefault("backend", "planar")
    compiled = LidarSafetyFilter(0.05, 0.2, **options)
    assert compiled._kernels is not None
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("HNBF_JIT", "0")
        reference = LidarSafetyFilter(0.05, 0.2, **options)
    assert reference._kernels is None
    return compiled, reference


def assert_same(found: hnbf.FilterResult, expected: hnbf.FilterResult) -> None:
    """Everything a user reads, equal: the command bit for bit, the rows exactly."""
    assert np.array_equal(found.u, expected.u), (found.u, expected.u)
    assert (found.status, found.backend, found.detail) == (
        expected.status,
        expected.backend,
        expected.detail,
    )
    assert found.h == expected.h or (math.isnan(found.h) and math.isnan(expected.h))
    assert found.residual == expected.residual
    assert np.array_equal(found.slack, expected.slack)
    assert np.array_equal(found.u_nominal, expected.u_nominal)
    assert found.active.leaves == expected.active.leaves
    assert np.array_equal(found.active.values, expected.active.values)
    assert np.array_equal(found.active.gradients, expected.active.gradients)
    assert np.array_equal(found.active.time_derivatives, expected.active.time_derivatives)


def scene(rng: np.random.Generator, count: int) -> np.ndarray:
    """``count`` robot-frame points, most 0.21–0.6 m away (binding rows), some far."""
    radius = np.where(rng.uniform(size=count) < 0.8, rng.uniform(0.21, 0.6, count), 3.0)
    angle = rng.uniform(-math.pi, math.pi, count)
    return np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))


PERIODS = (None, 0.02, 0.1, 0.2)
"""control_period [s]: None (continuous rows) or the sampled rows of ``hnbf.core.sampled``."""


def options_of(rng: np.random.Generator) -> dict[str, Any]:
    """Random filter options the kernel serves: bounds or none, a diagonal or full weight,
    α = γ h^p with p ∈ {1, 3, 5} and a recovery rate κ ∈ {0, 10, 50} [1/s] below h = 0
    (points within 0.21 m of the sensor are inside d of the look-ahead point), ε from 0 to
    0.5, and a control period from :data:`PERIODS` with a latency τ ∈ {0, 5, 30} ms (bounds
    then, which the sampled margin needs)."""
    options: dict[str, Any] = {
        "eps": float(rng.choice([0.0, 0.05, 0.2, 0.5])),
        "alpha": power(
            float(rng.uniform(1.0, 300.0)),
            int(rng.choice([1, 3, 5])),
            recovery=float(rng.choice([0.0, 10.0, 50.0])),
        ),
    }
    period = PERIODS[int(rng.integers(len(PERIODS)))]
    if period is not None:
        options["control_period"] = period
        options["latency"] = float(rng.choice([0.0, 0.005, 0.03]))
    if period is not None or rng.uniform() < 0.7:
        options["input_bounds"] = TURTLEBOT3_INPUT_BOUNDS
    kind = rng.integers(3)
    if kind == 1:
        options["weight"] = np.array([1.0, float(rng.uniform(0.02, 1.0))])
    elif kind == 2:
        options["weight"] = np.array([[1.0, 0.3], [0.0, 0.2]])
    return options


@settings(max_examples=60, deadline=None)
@given(seeds)
def test_points_give_the_numpy_pipelines_result_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    compiled, reference = pair(**options_of(rng))
    for count in (1, 2, 7, 40, 360):
        points = scene(rng, count)
        u_nom = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-3.0, 3.0)])
        assert_same(compiled.filter(points, u_nom), reference.filter(points, u_nom))
        assert compiled.last_h == reference.last_h


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_scans_give_the_numpy_pipelines_result_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    compiled, reference = pair(**options_of(rng), on_blind="ignore")
    for beams in (8, 90, 360):
        ranges = rng.uniform(0.21, 1.5, beams)
        draw = rng.uniform(size=beams)
        ranges[draw < 0.1] = math.inf  # nothing within range
        ranges[(draw >= 0.1) & (draw < 0.15)] = math.nan  # dropped beams
        stamp = float(rng.uniform(0.0, 100.0))
        scan = LaserScan(ranges, -math.pi, 2 * math.pi / beams, 0.12, 3.5, stamp)
        u_nom = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3.0, 3.0)))
        # With control_period the scan's age at ``time`` adds to the latency (0: a fresh scan).
        for now in (None, stamp, stamp + float(rng.uniform(0.0, 0.3))):
            with warnings.catch_warnings():  # a blind scan warns under on_blind="ignore"
                warnings.simplefilter("ignore", hnbf.SensorWarning)
                assert_same(
                    compiled.filter(scan, u_nom, time=now), reference.filter(scan, u_nom, time=now)
                )


def buffers(count: int) -> tuple[np.ndarray[Any, Any], np.ndarray[Any, Any], np.ndarray[Any, Any]]:
    """The output buffers of a compiled step: the values (N,), the indices (N,) and u (2,)."""
    return np.empty(count), np.empty(count, dtype=np.int64), np.empty(2)


def test_binding_steps_are_solved_by_the_kernel_and_move_u_nom() -> None:
    """The kernel decides the hard case itself (no fallback): obstacles 0.25–0.4 m ahead."""
    compiled, reference = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    rng = np.random.default_rng(7)
    solved = 0
    for _ in range(200):
        radius, angle = rng.uniform(0.25, 0.4, 32), rng.uniform(-0.6, 0.6, 32)
        points = np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))
        u_nom = (float(rng.uniform(0.11, 0.22)), float(rng.uniform(-1.0, 1.0)))
        kernel = compiled._kernels[0](  # type: ignore[index]
            points, *u_nom, 0.0, 0.0, compiled._kernel_parameters, compiled._kernel_bounds,
            *buffers(points.shape[0]),
        )  # fmt: skip
        found = compiled.filter(points, u_nom)
        assert_same(found, reference.filter(points, u_nom))
        if kernel[0] == 2:  # SOLVED
            solved += 1
            assert found.modified
            assert found.status == "optimal"
            assert found.backend == PLANAR_BACKEND
            assert found.solve_time > 0.0
    assert solved >= 180


def test_binding_steps_with_every_point_or_some_almost_active_match_numpy() -> None:
    """bench_peers' binding scene (K up to 360 points 0.25–0.42 m ahead, ε = 0.2): where I_ε
    holds every point the solve takes the first pass's rows as they are, else they are
    gathered in place; both give the NumPy pipeline's result bit for bit, and the kernel
    solves the QP itself."""
    compiled, reference = pair(gamma=100.0, eps=0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    rng = np.random.default_rng(11)
    every = some = 0
    for count in (1, 8, 128, 360) * 10:
        radius, angle = rng.uniform(0.25, 0.42, count), rng.uniform(-0.6, 0.6, count)
        if rng.uniform() < 0.5:  # a few points farther out, beyond h + ε
            radius[rng.uniform(size=count) < 0.1] = 0.9
        points = np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))
        u_nom = np.array([rng.uniform(0.11, 0.22), rng.uniform(-1.0, 1.0)])
        outcome = compiled._kernels[0](  # type: ignore[index]
            points, *u_nom.tolist(), 0.0, 0.0, compiled._kernel_parameters,
            compiled._kernel_bounds, *buffers(count),
        )[0]  # fmt: skip
        found = compiled.filter(points, u_nom)
        assert_same(found, reference.filter(points, u_nom))
        if outcome == 2:  # SOLVED
            every += len(found.active) == count
            some += len(found.active) < count
    assert every >= 10
    assert some >= 10


def test_a_result_keeps_its_own_rows_after_later_steps() -> None:
    """The compiled step keeps no buffer that a result reads: the rows of a step, read after
    later steps on other points (and K), are those of its own points, as the NumPy path's."""
    compiled, reference = pair(gamma=100.0, eps=0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    rng = np.random.default_rng(5)
    steps = []
    for count in (360, 8, 128, 1, 32, 360):
        points = np.ascontiguousarray(scene(rng, count))
        u_nom = np.array([rng.uniform(0.11, 0.22), rng.uniform(-1.0, 1.0)])
        steps.append((compiled.filter(points, u_nom), points, u_nom))
    assert any(found.modified for found, _, _ in steps)
    for found, points, u_nom in steps:
        assert_same(found, reference.filter(points, u_nom))


@pytest.mark.parametrize("period", [0.02, 0.2])
def test_sampled_binding_steps_are_solved_by_the_kernel(period: float) -> None:
    """With ``control_period`` the kernel forms the sampled rows and solves the binding
    steps itself (no fallback), for fresh scans of any age."""
    compiled, reference = pair(
        input_bounds=TURTLEBOT3_INPUT_BOUNDS, control_period=period, latency=0.01
    )
    assert compiled._kernel_parameters[22] == period
    rng = np.random.default_rng(11)
    solved = 0
    for _ in range(100):
        beams = 90
        ranges = rng.uniform(1.0, 3.0, beams)
        ahead = np.abs(np.arange(beams) - beams // 2) < 8
        ranges[ahead] = rng.uniform(0.3, 0.45, int(ahead.sum()))
        scan = LaserScan(ranges, -math.pi, 2 * math.pi / beams, 0.12, 3.5, 5.0)
        u_nom = (float(rng.uniform(0.15, 0.22)), float(rng.uniform(-0.5, 0.5)))
        now = 5.0 + float(rng.uniform(0.0, 0.1))
        compiled._age = now - 5.0
        two_l_cos, directions = unit_vectors(compiled, scan)
        kernel = compiled._kernels[1](  # type: ignore[index]
            scan.obstacle_ranges, two_l_cos, directions, *u_nom, *call_timing(compiled),
            compiled._kernel_parameters, compiled._kernel_bounds, *buffers(beams),
        )  # fmt: skip
        found = compiled.filter(scan, u_nom, time=now)
        assert_same(found, reference.filter(scan, u_nom, time=now))
        if kernel[0] == 2:  # SOLVED
            solved += 1
            assert found.modified
            assert found.backend == PLANAR_BACKEND
    assert solved >= 90


@settings(max_examples=80, deadline=None)
@given(seeds)
def test_a_certified_nominal_meets_every_sampled_row(seed: int) -> None:
    """The certificate from h alone (``_certified``, the kernel's ``kept_nominal``) bounds
    the sampled right-hand side from below over h_i ∈ [h, h + ε']: whenever it certifies
    u_nom, u_nom meets every gathered sampled row, and both decide alike."""
    from hnbf.robots import lidar_jit

    rng = np.random.default_rng(seed)
    options = options_of(rng)
    options["control_period"] = float(rng.choice([0.02, 0.1, 0.2]))
    options["input_bounds"] = TURTLEBOT3_INPUT_BOUNDS
    compiled, _ = pair(**options)
    certified = 0
    for _ in range(20):
        count = int(rng.integers(1, 60))
        radius = rng.uniform(0.21, 0.25, count) * rng.choice([1.0, 2.0, 4.0, 8.0], count)
        angle = rng.uniform(-math.pi, math.pi, count)
        points = np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))
        u_nom = (float(rng.uniform(-0.22, 0.22)), float(rng.uniform(-2.84, 2.84)))
        compiled._age = float(rng.choice([0.0, 0.05, 0.3]))  # the scan's age of this call
        rows = point_rows(compiled, points)
        h_min = rows.h_min
        latency, reach = call_timing(compiled)
        margin = almost_active_margin(compiled, h_min)
        decided = compiled._certified(h_min, *u_nom)
        kernel = lidar_jit.kept_nominal(h_min, margin, latency, *u_nom, compiled._kernel_parameters)
        assert decided == (kernel == lidar_jit.KEPT)
        assert margin == lidar_jit.margin_of(h_min, reach, compiled._kernel_parameters)
        if not decided:
            continue
        certified += 1
        qx, qy, _ = rows.rows()
        slack = qx * (2.0 * u_nom[0]) + qy * (2.0 * compiled._l * u_nom[1])
        slack += decay(compiled, rows)
        assert (slack >= 0.0).all(), slack.min()
        # The filter keeps u_nom, unchanged, on the compiled and the NumPy path.
        assert np.array_equal(compiled._solve(rows, *u_nom).u, u_nom)
    compiled._age = 0.0


@pytest.mark.parametrize(
    "bad",
    [math.nan, math.inf, -math.inf, 1e120, -2e100],
)
def test_invalid_points_raise_the_same_typed_error(bad: float) -> None:
    compiled, reference = pair()
    points = np.array([[0.3, 0.0], [0.5, bad], [1.0, 1.0]])
    messages = []
    for lidar in (compiled, reference):
        with pytest.raises(InvalidParameterError, match="point coordinate") as error:
            lidar.filter(points, (0.1, 0.0))
        messages.append(str(error.value))
    assert messages[0] == messages[1]


def test_undecided_cases_fall_back_to_the_pipeline() -> None:
    """An infeasible QP (a point inside the safe set's boundary, bounds that cannot escape)
    and an α that overflows are left to the NumPy pipeline, which relaxes or drops rows."""
    compiled, reference = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    inside = np.array([[0.1, 0.0], [0.12, 0.02]])  # h < 0: the robot is too close
    assert_same(compiled.filter(inside, (0.2, 0.0)), reference.filter(inside, (0.2, 0.0)))
    compiled, reference = pair(alpha=power(1e300, 5), eps=1e6)
    far = np.array([[0.25, 0.0], [1e40, 0.0]])  # α(h) = +inf on the far row
    assert_same(compiled.filter(far, (0.2, 0.0)), reference.filter(far, (0.2, 0.0)))


def test_every_form_of_the_inputs_gives_the_pipelines_result() -> None:
    """The one-call lane of ``filter`` (a C-contiguous float64 array and a float64 pair or a
    tuple of floats) and every other form of the same inputs, which run the whole filter:
    one result, bit for bit, and the same typed errors."""
    compiled, reference = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    rng = np.random.default_rng(11)
    for count in (1, 3, 40):
        points = np.ascontiguousarray(scene(rng, count))
        expected = reference.filter(points, (0.2, 0.5))
        fortran = np.asfortranarray(points)
        assert count == 1 or not fortran.flags.c_contiguous
        every_other = np.repeat(points, 2, axis=0)[::2]
        forms = [points, fortran, every_other, points.tolist(), list(map(tuple, points))]
        forms.append(np.asarray(points, dtype=np.dtype(">f8")))  # big-endian: the same floats
        for form in forms:
            for u_nom in ((0.2, 0.5), np.array([0.2, 0.5]), [0.2, 0.5], (0.2, np.float64(0.5))):
                assert_same(compiled.filter(form, u_nom), expected)
    for other in (np.array([[1, 0], [0, 1]]), np.float32(points)):  # other dtypes: converted
        assert_same(compiled.filter(other, (0.2, 0.5)), reference.filter(other, (0.2, 0.5)))
    for bad in ((math.nan, 0.0), (0.1, math.inf), np.array([0.1, -math.inf])):
        for lidar in (compiled, reference):
            with pytest.raises(InvalidParameterError, match="u_nom"):
                lidar.filter(points, bad)
    for lidar in (compiled, reference):
        for shape in ((3, 3), (2,), (3, 1), (2, 2, 2)):
            with pytest.raises(hnbf.DimensionError):
                lidar.filter(np.ones(shape), (0.1, 0.0))
        with pytest.raises(hnbf.DimensionError):
            lidar.filter(points, np.zeros(3))


def test_auto_is_the_compiled_planar_step(monkeypatch: pytest.MonkeyPatch) -> None:
    assert LidarSafetyFilter(0.05, 0.2).backend == PLANAR_BACKEND
    with monkeypatch.context() as patch:
        patch.setenv("HNBF_JIT", "0")
        auto = "daqp" if "daqp" in hnbf.backends.available() else PLANAR_BACKEND
        assert LidarSafetyFilter(0.05, 0.2).backend == auto
    # A class-K function the kernel does not compile keeps the NumPy pipeline.
    custom = LidarSafetyFilter(0.05, 0.2, alpha=lambda h: 100.0 * h**3)
    assert custom._kernels is None


@pytest.mark.parametrize("timing", [{}, {"control_period": 0.1, "latency": 0.03}])
def test_the_kernel_source_runs_as_python_too(timing: dict[str, float]) -> None:
    """numba compiles the source it is given: run uncompiled (``py_func``, and every helper
    it calls as plain Python), the step gives the compiled result."""
    from hnbf.backends.planar_jit import solve_planar_rows
    from hnbf.robots import lidar_jit

    compiled, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS, **timing)
    rng = np.random.default_rng(3)
    points = np.ascontiguousarray(scene(rng, 25))
    arguments = (
        points, 0.2, 0.4, *call_timing(compiled), compiled._kernel_parameters,
        compiled._kernel_bounds,
    )  # fmt: skip
    fast_outputs, slow_outputs = buffers(points.shape[0]), buffers(points.shape[0])
    fast = compiled._kernels[0](*arguments, *fast_outputs)  # type: ignore[index]
    with pytest.MonkeyPatch.context() as python:  # every helper it calls uncompiled too
        helpers = (
            "select", "margin_of", "certify", "finish", "kept_nominal", "solve_rows",
            "points_rows",
        )  # fmt: skip
        for name in (*helpers, "sampled_terms", "sampled_rhs", "_alpha", "_power", "_row_alpha"):
            python.setattr(lidar_jit, name, getattr(lidar_jit, name).py_func)
        python.setattr(lidar_jit, "planar_rows_kernel", solve_planar_rows)
        slow = lidar_jit.compiled_points_step().py_func(*arguments, *slow_outputs)
        if not timing:  # filter_step: the same step with buffers of its own
            command = np.empty(2)
            step = lidar_jit.compiled_filter_step().py_func(
                points, 0.2, 0.4, compiled._kernel_parameters, compiled._kernel_bounds, command
            )
            assert step == slow
            assert np.array_equal(command, slow_outputs[2])
    assert fast == slow
    count = fast[2]  # the first k entries of the index buffer are I_ε
    assert np.array_equal(fast_outputs[0], slow_outputs[0])
    assert np.array_equal(fast_outputs[1][:count], slow_outputs[1][:count])
    assert np.array_equal(fast_outputs[2], slow_outputs[2])


@settings(max_examples=30, deadline=None)
@given(seeds)
def test_the_stored_scan_at_a_new_pose_gives_the_numpy_result_bit_for_bit(seed: int) -> None:
    """Eq. (15) between scans (``filter_at``): the compiled moved step against the NumPy
    rows of the stored scan, at poses that drift from the scan's."""
    rng = np.random.default_rng(seed)
    compiled, reference = pair(**options_of(rng), on_blind="ignore")
    beams = int(rng.choice([16, 90, 360]))
    ranges = rng.uniform(0.22, 1.2, beams)
    ranges[rng.uniform(size=beams) < 0.1] = math.inf
    scan = LaserScan(ranges, -math.pi, 2 * math.pi / beams, 0.12, 3.5)
    pose = rng.uniform(-1.0, 1.0, 3)
    with warnings.catch_warnings():  # blind scans and inadmissible jumps are not the point
        warnings.simplefilter("ignore", hnbf.errors.HNBFWarning)
        for lidar in (compiled, reference):
            lidar.update_scan(scan, pose, time=10.0)
        for step in range(5):
            moved = pose + rng.normal(0.0, [0.05, 0.05, 0.2])
            u_nom = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3.0, 3.0)))
            now = None if step % 2 else 10.0 + 0.05 * step  # within max_scan_age
            found = compiled.filter_at(moved, u_nom, time=now)
            assert_same(found, reference.filter_at(moved, u_nom, time=now))


@settings(max_examples=40, deadline=None)
@given(seeds, st.sampled_from([120.0, 240.0, 270.0, 360.0]), st.booleans())
def test_a_partial_view_gives_the_numpy_result_bit_for_bit(
    seed: int, fov_degrees: float, on_filter: bool
) -> None:
    """A scan that does not see every direction (a 120–270° field of view, or dropped beams
    of a 360° one), from a sensor on the axle or mounted off it (on the scan or the filter):
    ``filter`` and, once stored, ``filter_at`` at drifting poses solve QP (14) compiled under
    the unseen limits (``seen_only``, whose second solve tightens the bounds on v) and give
    the NumPy path's result bit for bit, the limits' detail included."""
    rng = np.random.default_rng(seed)
    mount = (0.0, 0.0, 0.0) if rng.uniform() < 0.3 else (-0.03, 0.01, float(rng.uniform(-1, 1)))
    options: dict[str, Any] = {"sensor_pose": mount} if on_filter else {}
    compiled, reference = pair(**options_of(rng), on_blind="ignore", **options)
    beams = int(rng.choice([30, 240, 682]))
    fov = math.radians(fov_degrees)
    ranges = rng.uniform(0.22, 1.5, beams)
    draw = rng.uniform(size=beams)
    ranges[draw < 0.1] = math.inf
    ranges[(draw >= 0.1) & (draw < float(rng.choice([0.0, 0.1, 0.5])) + 0.1)] = math.nan
    increment = fov / beams if fov_degrees == 360.0 else fov / (beams - 1)
    scan = LaserScan(
        ranges, -fov / 2, increment, 0.12, 3.5, 10.0,
        sensor_pose=(0.0, 0.0, 0.0) if on_filter else mount,
    )  # fmt: skip
    constants = compiled._kernel_parameters.copy(), compiled._kernel_bounds.copy()
    with warnings.catch_warnings():  # blind scans and inadmissible jumps are not the point
        warnings.simplefilter("ignore", hnbf.errors.HNBFWarning)
        for _ in range(3):
            u_nom = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3.0, 3.0)))
            found = compiled.filter(scan, u_nom, time=10.0)
            assert_same(found, reference.filter(scan, u_nom, time=10.0))
        pose = rng.uniform(-1.0, 1.0, 3)
        for lidar in (compiled, reference):
            lidar.update_scan(scan, pose, time=10.0)
        for step in range(4):
            moved = pose + rng.normal(0.0, [0.05, 0.05, 0.2])
            u_nom = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3.0, 3.0)))
            found = compiled.filter_at(moved, u_nom, time=10.0 + 0.05 * step)
            assert_same(found, reference.filter_at(moved, u_nom, time=10.0 + 0.05 * step))
    # The bounds the limits installed for a second solve are the platform's again.
    assert np.array_equal(compiled._kernel_parameters, constants[0], equal_nan=True)
    assert np.array_equal(compiled._kernel_bounds, constants[1])


@pytest.mark.parametrize("beams", [4, 240])
def test_a_mounted_sensors_far_returns_are_the_numpy_paths_not_an_error(beams: int) -> None:
    """A valid scan of a scanner whose range_max is 1e200 m, with returns at 1e150 m (beyond
    the bound the filter puts on explicit points), mounted off the axle: the compiled points
    step leaves such points to the NumPy rows (which take them as beyond reach) rather than
    refusing them as a caller's absurd points, with a full view and with a partial one."""
    compiled, reference = pair(on_blind="ignore")
    fov = 2.0 * math.pi if beams == 4 else math.radians(240.0)
    ranges = np.linspace(1.0, 2.0, beams)
    ranges[::2] = 1e150
    increment = fov / beams if beams == 4 else fov / (beams - 1)
    scan = LaserScan(ranges, -fov / 2, increment, 0.1, 1e200, sensor_pose=(0.1, 0.0, 0.0))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", hnbf.errors.HNBFWarning)
        assert_same(compiled.filter(scan, (0.1, 0.0)), reference.filter(scan, (0.1, 0.0)))


def test_the_unseen_limits_are_solved_compiled_from_a_mounted_sensor(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A 240° scanner mounted off the axle whose view has a gap of dropped beams ahead:
    driving into it, the unseen limits bind (a second solve with v bounded), and the compiled
    filter answers ``filter`` and ``filter_at`` without the NumPy rows (their solve fails
    here), the NumPy path's result bit for bit."""
    compiled, reference = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS, on_blind="ignore")
    beams, fov = 240, math.radians(240.0)
    ranges = np.full(beams, 2.0)
    ranges[110:130] = math.nan  # about 20° ahead not seen
    scan = LaserScan(
        ranges, -fov / 2, fov / (beams - 1), 0.12, 3.5, 10.0, sensor_pose=(-0.03, 0.0, 0.0)
    )
    u_nom = (0.22, 0.0)
    expected = reference.filter(scan, u_nom)
    assert "unseen is not free" in expected.detail
    assert expected.u[0] < 0.22

    def numpy_rows(*args: Any) -> Any:
        raise AssertionError("the NumPy rows were solved")

    monkeypatch.setattr(compiled, "_solve", numpy_rows)
    assert_same(compiled.filter(scan, u_nom), expected)
    for lidar in (compiled, reference):
        lidar.update_scan(scan, (0.0, 0.0, 0.0), time=10.0)
    moved = (0.02, 0.0, 0.05)
    assert_same(compiled.filter_at(moved, u_nom), reference.filter_at(moved, u_nom))


def assert_same_store(found: LidarSafetyFilter, expected: LidarSafetyFilter) -> None:
    """The stored scans of two filters: the same pose, and the same read-only arrays."""
    assert found._stored is not None
    assert expected._stored is not None
    *arrays, at = found._stored
    *others, expected_at = expected._stored
    assert at == expected_at
    for array, other in zip(arrays, others, strict=True):
        assert np.array_equal(array, other)
        assert array.shape == other.shape
        assert not array.flags.writeable


@settings(max_examples=30, deadline=None)
@given(seeds)
def test_a_stored_scan_and_its_jump_are_the_numpy_paths_bit_for_bit(seed: int) -> None:
    """update_scan's compiled store (z, ‖z‖² and the jump value from a scan's beams, or from
    explicit points) against the NumPy lines: the same stored arrays, jumps and admissibility,
    for scans with and without a mount pose (the scan's own or the filter's)."""
    rng = np.random.default_rng(seed)
    mount = (float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1)), 0.3)
    on_filter = bool(rng.integers(2))
    options: dict[str, Any] = {"sensor_pose": mount} if on_filter else {}
    compiled, reference = pair(**options_of(rng), on_blind="ignore", **options)
    with warnings.catch_warnings():  # blind scans and inadmissible jumps are not the point
        warnings.simplefilter("ignore", hnbf.errors.HNBFWarning)
        for step in range(6):
            beams = int(rng.choice([1, 16, 90, 360]))
            ranges = rng.uniform(0.0, 1.2, beams)  # below range_min too: invalid beams
            ranges[rng.uniform(size=beams) < 0.1] = math.inf
            own = (0.0, 0.0, 0.0) if on_filter or step % 2 else mount
            scan: LaserScan | np.ndarray = LaserScan(
                ranges, -math.pi, 2 * math.pi / beams, 0.12, 3.5, sensor_pose=own
            )
            if step == 5:
                scan = scene(rng, beams)
            pose = rng.uniform(-1.0, 1.0, 3)
            for lidar in (compiled, reference):
                lidar.update_scan(scan, pose, time=10.0 + step)
            assert_same_store(compiled, reference)
    assert compiled.jumps == reference.jumps


def test_a_kernel_that_fails_to_compile_leaves_the_numpy_path_with_a_warning() -> None:
    """A broken numba install (here: a compile that raises) never breaks a filter: one
    CompilationWarning, then every filter of the process on its NumPy path."""
    from hnbf import _jit

    def broken(kernel: Any, signature: Any, inline: bool) -> Any:
        raise RuntimeError("LLVM is missing")

    points = np.array([[0.3, 0.05], [0.32, -0.1]])
    expected = pair()[1].filter(points, (0.2, 0.5))
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_jit, "_compiled", broken)
        patch.setattr(_jit, "_broken", [])
        with pytest.warns(hnbf.CompilationWarning, match="LLVM is missing"):
            assert _jit.compile_kernel(lambda: None, "void()") is None
        assert not _jit.enabled()
        lidar = LidarSafetyFilter(0.05, 0.2, backend="planar")
        assert lidar._kernels is None
        assert_same(lidar.filter(points, (0.2, 0.5)), expected)
        safety = hnbf.SafetyFilter(
            hnbf.core.systems.SingleIntegrator(2), hnbf.DiskBarrier([1.0, 0.0], 0.5), alpha=1.0
        )
        assert safety.backend != "planar"
    assert _jit.enabled()


def fresh_scan(
    rng: np.random.Generator, beams: int, mount: tuple[float, float, float]
) -> LaserScan:
    """A scan as a driver sends it, now and then with what no compiled pass classifies: NaN,
    −inf, readings below range_min or at and above range_max, a ``valid=`` mask, no return."""
    ranges = rng.uniform(0.13, 1.2, beams)
    ranges[rng.uniform(size=beams) < 0.1] = math.inf
    kind = int(rng.integers(6))
    if kind == 1:
        ranges[rng.integers(beams)] = float(rng.choice([math.nan, -math.inf, 0.05, 3.5, 9.0]))
    elif kind == 2:
        ranges[:] = math.inf
    valid = rng.uniform(size=beams) < 0.9 if kind == 3 else None
    return LaserScan(
        ranges, -math.pi, 2 * math.pi / beams, 0.12, 3.5, valid=valid, sensor_pose=mount
    )


@settings(max_examples=40, deadline=None)
@given(seeds)
def test_update_and_filter_is_update_scan_then_filter_at_bit_for_bit(seed: int) -> None:
    """The scan step in one call (:meth:`LidarSafetyFilter.update_and_filter`, one compiled
    pass for a scan not classified yet) against update_scan then filter_at at the scan's pose
    and time, compiled and on the NumPy path: the same results, jumps and stored arrays, for
    scans the compiled pass takes and scans it leaves to the two steps (odd readings, a
    ``valid=`` mask, no return), with and without memory, a mount pose and a scan time."""
    rng = np.random.default_rng(seed)
    options = options_of(rng)
    on_filter = bool(rng.integers(2))
    mount = (float(rng.uniform(-0.1, 0.1)), float(rng.uniform(-0.1, 0.1)), 0.3)
    if on_filter:
        options["sensor_pose"] = mount
    options["memory"] = None if rng.integers(2) else 2.0
    fused, reference = pair(**options, on_blind="ignore")
    two_steps = LidarSafetyFilter(0.05, 0.2, backend="planar", **options, on_blind="ignore")
    remember = bool(rng.integers(2))
    with warnings.catch_warnings():  # blind scans and inadmissible jumps are not the point
        warnings.simplefilter("ignore", hnbf.errors.HNBFWarning)
        for step in range(6):
            beams = int(rng.choice([1, 16, 90, 360]))
            own = (0.0, 0.0, 0.0) if on_filter or step % 2 else mount
            ranges = fresh_scan(rng, beams, own)
            pose = tuple(float(v) for v in rng.uniform(-1.0, 1.0, 3))
            u_nom = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3.0, 3.0)))
            time = None if step == 0 else 10.0 + step  # None: the scan count (0) as its time
            results = []
            for lidar in (fused, reference):
                scan = LaserScan(
                    ranges.ranges,
                    ranges.angle_min,
                    ranges.angle_increment,
                    0.12,
                    3.5,
                    valid=ranges.valid,
                    sensor_pose=own,
                )  # fmt: skip  (fresh: not classified yet)
                jump, result = lidar.update_and_filter(
                    scan, pose, u_nom, time, warn=False, remember=remember
                )
                assert jump == lidar.jumps[-1]
                results.append(result)
            expected_jump = two_steps.update_scan(ranges, pose, time, warn=False, remember=remember)
            expected = two_steps.filter_at(pose, u_nom, time=two_steps._stored_time)
            for result in results:
                assert_same(result, expected)
            for lidar in (fused, reference):
                assert lidar.jumps[-1] == expected_jump
                assert_same_store(lidar, two_steps)
                assert lidar._stored_time == two_steps._stored_time
                assert lidar._stored_coverage is not None
    assert fused.jumps == reference.jumps == two_steps.jumps


@settings(max_examples=30, deadline=None)
@given(seeds, st.sampled_from([180.0, 240.0, 270.0]))
def test_update_and_filter_with_memory_on_a_partial_view_is_the_two_steps(
    seed: int, fov_degrees: float
) -> None:
    """A scanner that does not see every direction, every beam in range or +inf (the one
    compiled pass takes it) and scan memory on, the robot turning so that what a scan saw
    leaves the next one's view: remembered points join a scan's own in the store, and
    update_and_filter (compiled and NumPy) is update_scan then filter_at, bit for bit."""
    rng = np.random.default_rng(seed)
    options = options_of(rng)
    fused, reference = pair(**options, on_blind="ignore")
    two_steps = LidarSafetyFilter(0.05, 0.2, backend="planar", **options, on_blind="ignore")
    fov = math.radians(fov_degrees)
    beams = int(rng.integers(60, 400))
    joined = False
    with warnings.catch_warnings():  # blind scans and inadmissible jumps are not the point
        warnings.simplefilter("ignore", hnbf.errors.HNBFWarning)
        for step in range(8):
            ranges = rng.uniform(0.25, 1.5, beams)
            ranges[rng.uniform(size=beams) < 0.1] = math.inf
            pose = (0.03 * step, -0.02 * step, 0.4 * step)
            u_nom = (float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-3.0, 3.0)))
            time = 10.0 + 0.2 * step
            results = []
            for lidar in (fused, reference):
                scan = LaserScan(ranges, -fov / 2, fov / (beams - 1), 0.12, 3.5)
                results.append(lidar.update_and_filter(scan, pose, u_nom, time, warn=False))
            scan = LaserScan(ranges, -fov / 2, fov / (beams - 1), 0.12, 3.5)
            expected_jump = two_steps.update_scan(scan, pose, time, warn=False)
            expected = two_steps.filter_at(pose, u_nom, time=time)
            for lidar, (jump, result) in zip((fused, reference), results, strict=True):
                assert_same(result, expected)
                assert jump == expected_jump == lidar.jumps[-1]
                assert_same_store(lidar, two_steps)
            assert fused._stored is not None
            joined = joined or fused._stored[0].shape[0] > scan.n_valid
    assert joined  # remembered points did join a scan's own


def test_update_and_filter_checks_before_it_stores() -> None:
    """A bad u_nom or a scan time that does not increase raises its typed error and stores
    nothing: the filter keeps the scan it had."""
    fused, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    scan = LaserScan(np.full(90, 0.8), -math.pi, 2 * math.pi / 90, 0.12, 3.5)
    fused.update_and_filter(scan, (0.0, 0.0, 0.0), (0.1, 0.0), 1.0)
    before = (fused._stored, len(fused.jumps))
    fresh = LaserScan(np.full(90, 0.5), -math.pi, 2 * math.pi / 90, 0.12, 3.5)
    with pytest.raises(InvalidParameterError, match="u_nom"):
        fused.update_and_filter(fresh, (0.0, 0.0, 0.0), (math.nan, 0.0), 2.0)
    with pytest.raises(hnbf.SwitchingError, match="tau"):
        fused.update_and_filter(fresh, (0.0, 0.0, 0.0), (0.1, 0.0), 1.0)
    assert (fused._stored, len(fused.jumps)) == before


def test_the_fused_scan_step_source_runs_as_python_too() -> None:
    """:func:`lidar_jit.fresh_moved_step` uncompiled (``py_func``, its helpers as plain
    Python) gives the compiled call's outputs."""
    from hnbf.backends.planar_jit import solve_planar_rows
    from hnbf.robots import laser_scan_jit, lidar_jit
    from hnbf.robots.laser_scan import _directions

    compiled, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS, control_period=0.1)
    rng = np.random.default_rng(5)
    ranges = rng.uniform(0.3, 0.6, 90)
    ranges[::7] = math.inf
    scan = LaserScan(ranges, -math.pi, 2 * math.pi / 90, 0.12, 3.5)
    cos, sin = _directions(90, scan.angle_min, scan.angle_increment, 0.0)

    def arguments() -> tuple[Any, ...]:
        return (
            scan._ranges, scan.range_min, scan._in_range_limit(), np.empty((2, 90), np.bool_),
            cos, sin, 0.0, 0.0, np.empty((90, 2)), np.empty((3, 90)), (1.0, 0.0, 0.0, 0.0),
            0.2, 0.4, *call_timing(compiled), compiled._kernel_parameters,
            compiled._kernel_bounds, *buffers(90),
        )  # fmt: skip

    fast_arguments, slow_arguments = arguments(), arguments()
    fast = compiled._kernels[7](*fast_arguments)  # type: ignore[index]
    with pytest.MonkeyPatch.context() as python:
        helpers = (
            "select", "margin_of", "certify", "finish", "kept_nominal", "solve_rows",
            "sampled_terms", "sampled_rhs", "_alpha", "_power", "_row_alpha", "store_rows",
            "row_buffers",
        )  # fmt: skip
        for name in helpers:
            python.setattr(lidar_jit, name, getattr(lidar_jit, name).py_func)
        python.setattr(lidar_jit, "planar_rows_kernel", solve_planar_rows)
        python.setattr(lidar_jit, "classify_beams", laser_scan_jit.classify)
        python.setattr(lidar_jit, "beam_points", laser_scan_jit.points)
        python.setattr(lidar_jit, "fresh_store_step_rows", lidar_jit.fresh_store_step)
        python.setattr(lidar_jit, "moved_rows", lidar_jit.moved_step)
        slow = lidar_jit.compiled_fresh_moved_step().py_func(*slow_arguments)
    assert fast[3] == lidar_jit.SOLVED
    assert fast == slow
    n, count = fast[0], fast[5]
    for index in (3, 19):  # the masks, u
        assert np.array_equal(fast_arguments[index], slow_arguments[index])
    assert np.array_equal(fast_arguments[8][:n], slow_arguments[8][:n])  # the points
    assert np.array_equal(fast_arguments[9][:, :n], slow_arguments[9][:, :n])  # z_x, z_y, ‖z‖²
    assert np.array_equal(fast_arguments[17][:n], slow_arguments[17][:n])  # g_i
    assert np.array_equal(fast_arguments[18][:count], slow_arguments[18][:count])  # I_ε


def test_entry_point_is_the_kernels_machine_code_or_the_kernel() -> None:
    """:func:`hnbf._jit.entry_point`: one signature, its machine code (the same outputs as the
    dispatcher); anything else, the kernel itself."""
    from hnbf.robots import lidar_jit

    store = lidar_jit.compiled_store_step()  # two signatures: the dispatcher stays
    assert _jit.entry_point(store) is store
    assert _jit.entry_point(len) is len
    moved = lidar_jit.compiled_moved_step()
    entry = _jit.entry_point(moved)
    assert entry is not moved
    rng = np.random.default_rng(2)
    z = scene(rng, 40)
    stored = np.empty((3, 40))
    store(np.ascontiguousarray(z), 0.05, stored)
    stored.flags.writeable = False
    compiled, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    arguments = (
        stored[0], stored[1], stored[2], (1.0, 0.0, 0.0, 0.0), 0.2, 0.4, 0.0, 0.0,
        compiled._kernel_parameters, compiled._kernel_bounds,
    )  # fmt: skip
    first, second = buffers(40), buffers(40)
    assert moved(*arguments, *first) == entry(*arguments, *second)
    assert np.array_equal(first[2], second[2])
    # The filter calls the scan steps' machine code for a LaserScan (its own arrays, typed as
    # the signature says), numba's dispatch for a caller's arrays and a subclass's.
    assert compiled._kernels is not None
    scan_step = lidar_jit.compiled_scan_step()
    assert compiled._kernels[1] is scan_step
    assert compiled._kernels[8] is _jit.entry_point(scan_step) is not scan_step
    assert compiled._kernels[7] is not lidar_jit.compiled_fresh_moved_step()
    assert compiled._kernels[0] is lidar_jit.compiled_points_step()
    assert compiled._kernels[5] is lidar_jit.compiled_filter_step()
    scan = LaserScan(np.sqrt(rng.uniform(0.1, 9.0, 90)), -math.pi, 2 * math.pi / 90, 0.12, 3.5)
    tables = unit_vectors(compiled, scan)
    arguments = (
        scan.obstacle_ranges, *tables, 0.2, 0.4, 0.0, 0.0, compiled._kernel_parameters,
        compiled._kernel_bounds,
    )  # fmt: skip
    first, second = buffers(90), buffers(90)
    outcome = scan_step(*arguments, *first)
    assert outcome == compiled._kernels[8](*arguments, *second)
    count = outcome[2]
    assert np.array_equal(first[0], second[0])  # g_i of every beam
    assert np.array_equal(first[1][:count], second[1][:count])  # I_ε
    assert np.array_equal(first[2], second[2])  # u


_FRESH_READINGS = st.one_of(
    st.floats(0.12, 3.5),
    st.floats(0.2, 0.45),  # close enough to bind
    st.sampled_from([math.inf, math.inf, math.nan, 0.0, -math.inf, 3.5, 5.0]),
)


@pytest.mark.filterwarnings("ignore::hnbf.errors.SensorWarning")  # no return: warned per filter
@settings(deadline=None, max_examples=150)
@given(
    st.lists(_FRESH_READINGS, min_size=1, max_size=120),
    st.sampled_from([1.0, 1.0 - 2.0**-20, 0.75]),  # a turn (float32's 2π/N too), or less
    st.floats(-0.22, 0.22),
    st.floats(-2.0, 2.0),
    st.sampled_from([None, 0.1]),
    st.sampled_from([(0.0, 0.0, 0.0), (0.05, 0.0, 0.0)]),
    st.booleans(),
)
def test_a_new_scan_is_classified_and_filtered_in_one_call_as_in_two(
    readings: list[float],
    turn: float,
    v: float,
    omega: float,
    control_period: float | None,
    sensor_pose: tuple[float, float, float],
    with_mask: bool,
) -> None:
    """filter on a scan not classified yet (compiled_fresh_scan, one compiled call where the
    scan tiles a turn with every beam in range or +inf and one return) gives what the filter
    gives the same scan classified before, bit for bit, and the NumPy filter's answer; the
    scan keeps the classification a NumPy scan has, whole or not. The fused step is taken
    exactly where its premises hold."""
    options: dict[str, Any] = {"input_bounds": TURTLEBOT3_INPUT_BOUNDS}
    if control_period is not None:
        options["control_period"] = control_period
    compiled, reference = pair(**options)
    n = len(readings)
    valid = [k % 3 != 1 for k in range(n)] if with_mask else None

    def build() -> LaserScan:
        return LaserScan(
            readings, -math.pi, turn * 2.0 * math.pi / n, 0.12, 3.5, 1.0, valid=valid,
            sensor_pose=sensor_pose,
        )  # fmt: skip

    assert compiled._kernels is not None
    kernels = list(compiled._kernels)
    calls: list[int] = []
    fused = kernels[9]

    def counted(*arguments: Any) -> Any:
        calls.append(1)
        return fused(*arguments)

    kernels[9] = counted
    compiled._kernels = tuple(kernels)
    fresh, before = build(), build()
    before._classify()
    u_nom = (v, omega)
    try:
        found = compiled.filter(fresh, u_nom, time=1.05)
    except SensorError:
        with pytest.raises(SensorError):
            reference.filter(build(), u_nom, time=1.05)
        return
    assert_same(found, compiled.filter(before, u_nom, time=1.05))
    assert_same(found, reference.filter(build(), u_nom, time=1.05))
    classified = build()
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(laser_scan, "_KERNELS", [None, None])  # the NumPy classification
        classified._classify()
    for name in ("obstacle_ranges", "valid_mask", "free_mask", "usable_mask"):
        assert getattr(fresh, name).tobytes() == getattr(classified, name).tobytes(), name
    assert fresh.invalid_counts == classified.invalid_counts
    expected = turn == 1.0 or n * (turn * 2.0 * math.pi / n) >= 2.0 * math.pi * (1 - 2.0**-22)
    expected = expected and valid is None and sensor_pose == (0.0, 0.0, 0.0)
    assert len(calls) == int(expected)


def test_a_scan_with_other_readings_is_classified_once_by_the_fused_passes() -> None:
    """A new scan that the fused passes cannot take whole (NaN, 0 and −inf readings) keeps
    the classification they made: filter, update_scan and update_and_filter (the node's step)
    never classify it again, and it is the NumPy classification."""
    rng = np.random.default_rng(5)
    compiled, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    saved = list(laser_scan._KERNELS)
    assert saved[0] is not None
    calls: list[int] = []

    def counted(*arguments: Any) -> Any:
        calls.append(1)
        return saved[0](*arguments)

    for k, step in enumerate(("filter", "update_scan", "update_and_filter")):
        ranges = rng.uniform(0.3, 3.0, 90)
        ranges[rng.uniform(size=90) < 0.2] = rng.choice([math.nan, 0.0, -math.inf])
        scan = LaserScan(ranges, -math.pi, 2 * math.pi / 90, 0.12, 3.5)
        laser_scan._KERNELS[0] = counted
        try:
            if step == "filter":
                compiled.filter(scan, (0.1, 0.0))
            elif step == "update_scan":
                compiled.update_scan(scan, (0.0, 0.0, 0.0), 1.0 + k)
                compiled.filter_at((0.0, 0.0, 0.0), (0.1, 0.0), time=1.0 + k)
            else:
                compiled.update_and_filter(scan, (0.0, 0.0, 0.0), (0.1, 0.0), 1.0 + k)
        finally:
            laser_scan._KERNELS[:] = saved
        assert scan._classes is not None
        assert calls == [], step
        numpy_scan = LaserScan(ranges, -math.pi, 2 * math.pi / 90, 0.12, 3.5)
        laser_scan._KERNELS[:] = [None, None]
        try:
            numpy_scan._classify()
        finally:
            laser_scan._KERNELS[:] = saved
        for name in ("obstacle_ranges", "valid_mask", "free_mask", "usable_mask"):
            assert getattr(scan, name).tobytes() == getattr(numpy_scan, name).tobytes(), name
        assert scan.invalid_counts == numpy_scan.invalid_counts


class _Float32Scan(LaserScan):
    """A subclass whose angles and obstacle ranges are float32: not the compiled step's types."""

    __slots__ = ()

    def angles(self) -> np.ndarray[Any, Any]:
        return super().angles().astype(np.float32)

    @property
    def obstacle_ranges(self) -> np.ndarray[Any, Any]:
        return super().obstacle_ranges.astype(np.float32)


class _ColumnAngles(LaserScan):
    """A subclass whose angles() are an (N, 1) column."""

    __slots__ = ()

    def angles(self) -> np.ndarray[Any, Any]:
        return super().angles()[:, None]


class _ShortAngles(LaserScan):
    """A subclass whose angles() miss the last 30 beams."""

    __slots__ = ()

    def angles(self) -> np.ndarray[Any, Any]:
        return super().angles()[:-30]


class _TurnedAngles(LaserScan):
    """A subclass whose angles() are turned by 0.3 rad."""

    __slots__ = ()

    def angles(self) -> np.ndarray[Any, Any]:
        return super().angles() + 0.3


@pytest.mark.parametrize("subclass", [_Float32Scan, _ColumnAngles, _ShortAngles, _TurnedAngles])
def test_a_scan_subclass_leaves_the_compiled_steps_the_scans_own_geometry(
    subclass: type[LaserScan],
) -> None:
    """The scan step's machine code takes a LaserScan's own arrays unchecked; a subclass's
    go through numba's dispatch (its TypeError for float32 ranges, as before). The direction
    tables the filter caches per geometry, and the coverage's angles, come from the scan's own
    fields, whatever a subclass's angles() returns (float32, a column, too few, turned): a
    LaserScan of the same geometry filtered afterwards, fresh or classified, gets the answer
    of a filter that never saw the subclass (a column or a short table read by the machine
    code crashed the process, a turned one moved every row)."""
    compiled, reference = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    clean, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    rng = np.random.default_rng(3)
    for k in range(10):
        ranges = rng.uniform(0.25, 2.0, 90)
        if k % 2:
            ranges[rng.uniform(size=90) < 0.1] = math.nan  # coverage short of every direction
        u_nom = (0.2, float(rng.uniform(-1.0, 1.0)))
        odd = subclass(ranges, -math.pi, 2 * math.pi / 90, 0.12, 3.5)
        try:
            expected = reference.filter(odd, u_nom)
            assert_same(compiled.filter(odd, u_nom), expected)
        except TypeError:  # numba's dispatch refuses the float32 ranges, as before
            assert subclass is _Float32Scan
        for classified in (False, True):
            scan = LaserScan(ranges, -math.pi, 2 * math.pi / 90, 0.12, 3.5)
            if classified:
                scan._classify()
            found = compiled.filter(scan, u_nom)
            assert_same(
                found, clean.filter(LaserScan(ranges, -math.pi, 2 * math.pi / 90, 0.12, 3.5), u_nom)
            )
            assert_same(found, reference.filter(scan, u_nom))
        two_l_cos, directions = unit_vectors(compiled, scan)
        assert two_l_cos.dtype == np.float64
        assert two_l_cos.shape == (90,)
        assert directions.shape == (2, 90)


def test_the_fused_step_reads_a_pose_that_may_change_again() -> None:
    """The fused step keeps the frame of a pose tuple of floats it saw last (the same object
    is the same pose); a tuple holding an array, which can change in place, is read again."""
    fused, _ = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    x = np.array(0.3)
    pose = (x, 0.0, 0.0)
    for k, at in enumerate((0.3, 0.5)):
        x[()] = at
        scan = LaserScan(np.full(90, 0.8), -math.pi, 2 * math.pi / 90, 0.12, 3.5)
        fused.update_and_filter(scan, pose, (0.1, 0.0), 1.0 + k, remember=False)
        assert fused._stored is not None
        assert fused._stored[4] == (at, 0.0, 0.0)
    same = (0.1, 0.2, 0.3)
    for k in range(2):
        scan = LaserScan(np.full(90, 0.8), -math.pi, 2 * math.pi / 90, 0.12, 3.5)
        fused.update_and_filter(scan, same, (0.1, 0.0), 3.0 + k, remember=False)
        assert fused._stored is not None
        assert fused._stored[4] == same
    assert fused._fresh_pose is not None
    assert fused._fresh_pose[0] is same


def test_a_result_keeps_its_rows_when_the_caller_fills_its_array_again() -> None:
    """A caller that reuses one points array (filled again in place for the next scan) still
    reads each result's own rows, on the compiled lanes as on the NumPy path."""
    compiled, reference = pair(gamma=100.0, eps=0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    sampled, sampled_numpy = pair(input_bounds=TURTLEBOT3_INPUT_BOUNDS, control_period=0.1)
    rng = np.random.default_rng(9)
    buffer = np.empty((40, 2))

    def ahead() -> np.ndarray:  # binding points 0.3–0.6 m ahead, h > 0: the kernels decide
        radius, angle = rng.uniform(0.3, 0.6, 40), rng.uniform(-0.6, 0.6, 40)
        return np.column_stack((radius * np.cos(angle), radius * np.sin(angle)))

    for lidar, numpy_lidar in ((compiled, reference), (sampled, sampled_numpy)):
        buffer[:] = ahead()
        first = buffer.copy()
        u_nom = np.array([0.2, 0.3])
        found = lidar.filter(buffer, u_nom)
        assert type(found.active.__dict__["_values"]).__name__ == "_Pending"  # rows not read
        assert found.modified  # a binding step
        buffer[:] = ahead()  # the next scan, in the same array
        assert_same(found, numpy_lidar.filter(first, u_nom))
