"""The robot-local LIDAR safety filter (Alg. 2, QP (14), eq. (15))."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import nnls

import hnbf
from hnbf import (
    BackendNotFound,
    DimensionError,
    InfeasibleError,
    InvalidParameterError,
    JumpWarning,
    LaserScan,
    LidarSafetyFilter,
    SafetyFilter,
    SwitchingError,
)
from hnbf.core.barriers import (
    MappedBarrier,
    MovingPointSetBarrier,
    OffsetPointMap,
    PointSetBarrier,
)
from hnbf.core.class_k import cubic, linear
from hnbf.core.hybrid import HybridBarrier
from hnbf.core.systems import Unicycle
from hnbf.robots.lidar import PLANAR_BACKEND, TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.unicycle import rotation

OFFSET = 0.05
SAFE = 0.2
seeds = st.integers(0, 2**32 - 1)


def world_scene(
    rng: np.random.Generator, count: int, near: float = 0.27
) -> tuple[np.ndarray, np.ndarray]:
    """A random pose and ``count`` world points at ranges [near, 1.5] m from the centre."""
    pose = np.array([*rng.uniform(-3.0, 3.0, 2), rng.uniform(-math.pi, math.pi)])
    angle = rng.uniform(-math.pi, math.pi, count)
    distance = rng.uniform(near, 1.5, count)
    points = pose[:2] + np.column_stack((distance * np.cos(angle), distance * np.sin(angle)))
    return pose, points


def robot_frame(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """z_i = R(−θ)(m_i − s)."""
    return (points - pose[:2]) @ rotation(float(pose[2]))


def random_u_nom(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform([-0.3, -3.5], [0.3, 3.5])


def generic_filter(
    points: np.ndarray, *, bounds: Any = None, policy: str = "relax", alpha: Any = None
) -> SafetyFilter:
    """The world-frame SafetyFilter whose QP Alg. 2 reproduces in robot coordinates."""
    barrier = MappedBarrier(hnbf.PointSetBarrier(points, SAFE), OffsetPointMap(OFFSET))
    return SafetyFilter(
        Unicycle(),
        barrier,
        alpha=cubic(100.0) if alpha is None else alpha,
        eps=0.2,
        weight=np.diag([1.0, OFFSET]),
        input_bounds=bounds,
        backend="dense",
        on_infeasible=policy,  # type: ignore[arg-type]
        alpha_argument="component",
    )


def independent_qp14(
    points: np.ndarray,
    u_nom: np.ndarray,
    *,
    offset: float = OFFSET,
    safe: float = SAFE,
    gamma: float = 100.0,
    eps: float = 0.2,
    bounds: Any = None,
) -> np.ndarray | None:
    """QP (14) written out from the paper and solved by quadprog; None if infeasible."""
    quadprog = pytest.importorskip("quadprog")
    q = -points + np.array([offset, 0.0])
    h = np.einsum("ij,ij->i", q, q) - safe**2
    active = np.abs(h - h.min()) <= eps
    L_inv = np.diag([1.0, offset])
    # quadprog: min ½xᵀHx − aᵀx s.t. Cᵀx ≥ b, with H = 2 L⁻ᵀL⁻¹ for ‖L⁻¹(u − u_nom)‖².
    H = 2.0 * L_inv.T @ L_inv
    a = H @ u_nom
    rows = [2.0 * q[active] @ L_inv]
    rhs = [-gamma * h[active] ** 3]
    if bounds is not None:
        lower, upper = (np.asarray(b, dtype=float) for b in bounds)
        rows += [np.eye(2), -np.eye(2)]
        rhs += [lower, -upper]
    try:
        return np.asarray(quadprog.solve_qp(H, a, np.vstack(rows).T, np.concatenate(rhs))[0])
    except ValueError as error:  # "constraints are inconsistent, no solution"
        if "inconsistent" not in str(error):
            raise
        return None


def row_violation(points: np.ndarray, u: np.ndarray, eps: float = 0.2) -> float:
    """Largest violation of the rows 2 q_iᵀ L⁻¹ u ≥ −γ h_i³ of QP (14) at u."""
    q = -points + np.array([OFFSET, 0.0])
    h = np.einsum("ij,ij->i", q, q) - SAFE**2
    active = h - h.min() <= eps
    lhs = 2.0 * q[active] @ np.diag([1.0, OFFSET]) @ u + 100.0 * h[active] ** 3
    return float(max(0.0, -lhs.min()))


def random_scan(rng: np.random.Generator, beams: int) -> LaserScan:
    """A LaserScan with random returns and every kind of invalid beam."""
    ranges = rng.uniform(0.2, 3.0, beams)
    kinds = rng.random(beams)
    ranges[kinds < 0.05] = np.nan
    ranges[(kinds >= 0.05) & (kinds < 0.15)] = np.inf
    ranges[(kinds >= 0.15) & (kinds < 0.2)] = 0.01  # below range_min
    ranges[(kinds >= 0.2) & (kinds < 0.25)] = 9.0  # above range_max
    return LaserScan(
        ranges,
        angle_min=rng.uniform(-math.pi, 0.0),
        angle_increment=2.0 * math.pi / beams,
        range_min=0.12,
        range_max=3.5,
    )


# ---------------------------------------------------------------------------- frame invariance
@settings(max_examples=80)
@given(seed=seeds, count=st.integers(1, 60), bounded=st.booleans())
def test_robot_frame_filter_equals_world_frame_safety_filter(
    seed: int, count: int, bounded: bool
) -> None:
    rng = np.random.default_rng(seed)
    pose, points = world_scene(rng, count)
    u_nom = random_u_nom(rng)
    bounds = TURTLEBOT3_INPUT_BOUNDS if bounded else None
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=bounds)
    local = lidar.filter(robot_frame(points, pose), u_nom)
    world = generic_filter(points, bounds=bounds).filter(pose, u_nom)

    assert local.status == world.status
    np.testing.assert_allclose(local.u, world.u, rtol=0, atol=1e-9)
    assert local.h == pytest.approx(world.h, rel=1e-12, abs=1e-12)
    assert lidar.last_h == local.h
    assert set(local.active.leaves) == set(world.active.leaves)
    order = np.argsort([leaf[-1] for leaf in world.active.leaves])
    np.testing.assert_allclose(local.active.values, world.active.values[order], atol=1e-12)
    # The rows agree too: ∇h_i g in the robot frame (pose at 0) and in the world frame.
    local_rows = local.active.gradients @ Unicycle().g(np.zeros(3))
    world_rows = world.active.gradients @ Unicycle().g(pose)
    np.testing.assert_allclose(local_rows, world_rows[order], atol=1e-12)
    np.testing.assert_array_equal(local.u_nominal, u_nom)
    assert np.all(np.isfinite(local.u))


@settings(max_examples=40)
@given(seed=seeds)
def test_relaxed_commands_match_the_world_frame_filter(seed: int) -> None:
    # Points inside the safe distance on several sides: QP (14) is often infeasible.
    rng = np.random.default_rng(seed)
    pose, points = world_scene(rng, 8, near=0.02)
    points[:, :] = pose[:2] + 0.2 * rng.uniform(-1.0, 1.0, (8, 2))
    u_nom = random_u_nom(rng)
    for policy in ("relax", "brake"):
        lidar = LidarSafetyFilter(
            OFFSET,
            SAFE,
            input_bounds=TURTLEBOT3_INPUT_BOUNDS,
            on_infeasible=policy,  # type: ignore[arg-type]
        )
        local = lidar.filter(robot_frame(points, pose), u_nom)
        # The default α, min(γh³, κh) below 0, in both filters: its recovery branch binds here.
        world = generic_filter(
            points, bounds=TURTLEBOT3_INPUT_BOUNDS, policy=policy, alpha=lidar.alpha
        ).filter(pose, u_nom)
        assert local.status == world.status
        assert local.relaxed == world.relaxed
        np.testing.assert_allclose(local.u, world.u, atol=1e-6)
        assert np.all(np.isfinite(local.u))
        if local.relaxed:
            assert local.slack.shape == (len(local.active),)
            assert np.all(local.slack >= 0.0)
            assert local.residual > 0.0
            np.testing.assert_allclose(
                local.slack,
                world.slack[np.argsort([leaf[-1] for leaf in world.active.leaves])],
                atol=1e-6,
            )


# ---------------------------------------------------------------------------- optimality
@pytest.mark.parametrize("backend", ["auto", "dense"])
def test_matches_an_independent_solve_of_qp14_on_hundreds_of_scans(backend: str) -> None:
    rng = np.random.default_rng(20190125)
    # min_usable_fraction=0 and unseen="ignore": this test is about QP (14) with the paper's
    # γh³; the random scans' invalid beams would make some of them blind or bound v
    # (test_lidar_fail_safe.py and test_unseen.py test those), and the default α's recovery
    # branch below 0 is tested against the world-frame filter in test_class_k.py's terms.
    bounded = LidarSafetyFilter(
        OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, backend=backend,
        min_usable_fraction=0.0, unseen="ignore", alpha=cubic(100.0),
    )  # fmt: skip
    free = LidarSafetyFilter(
        OFFSET, SAFE, backend=backend, min_usable_fraction=0.0, unseen="ignore",
        alpha=cubic(100.0),
    )  # fmt: skip
    statuses: dict[str, int] = {}
    relaxed = 0
    for trial in range(300):
        scan = random_scan(rng, int(rng.choice([8, 90, 360])))
        u_nom = random_u_nom(rng)
        lidar, bounds = (bounded, TURTLEBOT3_INPUT_BOUNDS) if trial % 2 else (free, None)
        result = lidar.filter(scan, u_nom)
        points = scan.points()
        statuses[result.status] = statuses.get(result.status, 0) + 1
        assert np.all(np.isfinite(result.u))
        if points.shape[0] == 0:
            assert result.status == "unconstrained"
            continue
        expected = independent_qp14(points, u_nom, bounds=bounds)
        # h < 0 (a point inside d) reads "recovering", relaxed or not.
        assert (result.status == "recovering") == (result.h < 0.0)
        if expected is None:
            assert result.relaxed
            assert result.status == ("recovering" if result.h < 0.0 else "relaxed")
            relaxed += 1
            continue
        assert not result.relaxed
        assert result.status == ("recovering" if result.h < 0.0 else "optimal")
        np.testing.assert_allclose(result.u, expected, atol=1e-6)
        assert result.residual <= 1e-9
        assert row_violation(points, result.u) <= 1e-9
        if bounds is not None:
            assert np.all(result.u >= np.array(bounds[0]) - 1e-12)
            assert np.all(result.u <= np.array(bounds[1]) + 1e-12)
    # The scans exercise both outcomes (a filter that never acts would pass trivially).
    assert statuses.get("optimal", 0) > 100
    assert relaxed > 0


@settings(max_examples=60)
@given(seed=seeds, count=st.integers(1, 40))
def test_kkt_conditions_hold_at_the_result(seed: int, count: int) -> None:
    # Exact optimality without any reference solver: G^T G (u − u_nom) + Σ λ_i ∇ = 0, λ ≥ 0.
    rng = np.random.default_rng(seed)
    pose, points = world_scene(rng, count)
    z = robot_frame(points, pose)
    u_nom = random_u_nom(rng)
    lidar = LidarSafetyFilter(OFFSET, SAFE)
    result = lidar.filter(z, u_nom)
    q = -z + np.array([OFFSET, 0.0])
    h = np.einsum("ij,ij->i", q, q) - SAFE**2
    a = 2.0 * q[h - h.min() <= 0.2] @ np.diag([1.0, OFFSET])  # rows a_iᵀu ≥ b_i
    b = -100.0 * h[h - h.min() <= 0.2] ** 3
    slack = a @ result.u - b
    assert slack.min() >= -1e-9
    tight = slack <= 1e-7 * (1.0 + np.abs(b))
    W = np.diag([1.0, OFFSET])
    gradient = 2.0 * W.T @ W @ (result.u - u_nom)
    if not tight.any():
        np.testing.assert_allclose(gradient, 0.0, atol=1e-12)
        return
    # Stationarity: ∇f = Σ λ_i a_i with λ ≥ 0 over the tight rows (non-negative least squares).
    multipliers, distance = nnls(a[tight].T, gradient)
    assert multipliers.min() >= 0.0
    assert distance <= 1e-9 * (1.0 + np.linalg.norm(gradient))


@pytest.mark.parametrize("backend", ["quadprog", "daqp", "clarabel"])
def test_qpsolvers_backends_agree_with_the_planar_solver(backend: str) -> None:
    if backend not in hnbf.backends.available():
        pytest.skip(f"backend {backend!r} not installed")
    rng = np.random.default_rng(7)
    fast = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    other = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, backend=backend)
    for _ in range(30):
        pose, points = world_scene(rng, int(rng.integers(1, 50)))
        z, u_nom = robot_frame(points, pose), random_u_nom(rng)
        ours, theirs = fast.filter(z, u_nom), other.filter(z, u_nom)
        assert ours.status == theirs.status
        assert theirs.backend == backend
        np.testing.assert_allclose(ours.u, theirs.u, atol=1e-6)


def test_weight_alpha_and_eps_follow_the_generic_filter() -> None:
    rng = np.random.default_rng(11)
    weight = np.array([[1.0, 0.2], [0.0, 0.3]])
    for _ in range(40):
        pose, points = world_scene(rng, int(rng.integers(1, 30)))
        u_nom = random_u_nom(rng)
        lidar = LidarSafetyFilter(OFFSET, SAFE, alpha=linear(3.0), weight=weight, eps=0.5)
        barrier = MappedBarrier(hnbf.PointSetBarrier(points, SAFE), OffsetPointMap(OFFSET))
        generic = SafetyFilter(
            Unicycle(),
            barrier,
            alpha=linear(3.0),
            eps=0.5,
            weight=weight,
            backend="dense",
            alpha_argument="component",
            on_infeasible="relax",
        )
        np.testing.assert_allclose(
            lidar.filter(robot_frame(points, pose), u_nom).u,
            generic.filter(pose, u_nom).u,
            atol=1e-9,
        )


def test_scalar_only_alpha_is_applied_per_row() -> None:
    def saturated(h: float) -> float:
        return math.tanh(h)  # rejects arrays, so the filter must call it per row

    lidar = LidarSafetyFilter(OFFSET, SAFE, alpha=saturated)
    reference = LidarSafetyFilter(OFFSET, SAFE, alpha=np.tanh)  # vectorised
    rng = np.random.default_rng(5)
    for _ in range(20):
        pose, points = world_scene(rng, 20)
        z, u_nom = robot_frame(points, pose), random_u_nom(rng)
        np.testing.assert_allclose(lidar.filter(z, u_nom).u, reference.filter(z, u_nom).u)


def test_diagonal_weight_shorthand() -> None:
    z = np.array([[0.4, 0.1], [0.5, -0.2]])
    a = LidarSafetyFilter(OFFSET, SAFE, weight=[1.0, 0.5]).filter(z, (0.2, 0.5))
    b = LidarSafetyFilter(OFFSET, SAFE, weight=np.diag([1.0, 0.5])).filter(z, (0.2, 0.5))
    np.testing.assert_array_equal(a.u, b.u)


# ---------------------------------------------------------------------------- scans and bounds
def test_laser_scan_and_its_points_give_the_same_result() -> None:
    rng = np.random.default_rng(3)
    # unseen="ignore": explicit points have no field of view (test_unseen.py).
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS, unseen="ignore")
    for _ in range(50):
        scan = random_scan(rng, 360)
        u_nom = random_u_nom(rng)
        from_scan = lidar.filter(scan, u_nom)
        from_points = lidar.filter(scan.points(), u_nom)
        assert from_scan.status == from_points.status
        np.testing.assert_allclose(from_scan.u, from_points.u, atol=1e-12)
        assert from_scan.h == pytest.approx(from_points.h, abs=1e-12)
        # Leaves index scan.points(), whichever input was given.
        assert from_scan.active.leaves == from_points.active.leaves
        assert from_scan.active.gradients.shape == (len(from_scan.active), 3)
        np.testing.assert_array_equal(from_scan.active.time_derivatives, 0.0)


def test_active_set_is_a_complete_active_set() -> None:
    z = np.array([[0.4, 0.05], [0.45, -0.1], [2.0, 0.0]])
    result = LidarSafetyFilter(OFFSET, SAFE).filter(z, (0.2, 0.0))
    active = result.active
    assert isinstance(active, hnbf.ActiveSet)
    assert len(active) == 2
    assert active.dim == 3
    assert active.value == result.h
    assert "rows=2" in repr(active)
    q = -z[:2] + [OFFSET, 0.0]
    np.testing.assert_allclose(active.values, np.einsum("ij,ij->i", q, q) - SAFE**2)
    np.testing.assert_allclose(
        active.gradients, np.column_stack((2 * q[:, 0], 2 * q[:, 1], 2 * OFFSET * q[:, 1]))
    )
    assert active == active
    assert not active.values.flags.writeable
    with pytest.raises(AttributeError):
        active.no_such_field  # noqa: B018


def test_input_bounds_are_constraints_not_a_clip() -> None:
    z = np.array([[0.274, -0.205]])
    u_nom = (0.2, 2.2)
    unbounded = LidarSafetyFilter(OFFSET, SAFE).filter(z, u_nom)
    lower, upper = np.array(TURTLEBOT3_INPUT_BOUNDS)
    assert unbounded.u[1] > upper[1]  # the unbounded optimum breaks the platform limit
    clipped = np.clip(unbounded.u, lower, upper)
    assert row_violation(z, clipped) > 1e-4  # and clipping it breaks the barrier row
    bounded = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    result = bounded.filter(z, u_nom)
    assert result.status == "optimal"
    assert row_violation(z, result.u) <= 1e-12
    assert np.all((lower <= result.u) & (result.u <= upper))
    np.testing.assert_allclose(
        result.u, independent_qp14(z, np.array(u_nom), bounds=TURTLEBOT3_INPUT_BOUNDS), atol=1e-9
    )


def test_empty_scan_returns_u_nom_unconstrained() -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    nothing = LaserScan(np.full(360, np.inf), 0.0, math.pi / 180, 0.12, 3.5)
    with pytest.warns(hnbf.SensorWarning, match="no return at all"):  # once per filter
        lidar.filter(nothing, (0.1, -0.5))
    for scan in (nothing, np.zeros((0, 2))):
        result = lidar.filter(scan, (0.1, -0.5))
        assert result.status == "unconstrained"
        np.testing.assert_array_equal(result.u, [0.1, -0.5])
        assert result.h == math.inf
        assert len(result.active) == 0
        assert result.active.leaves == ()
        assert lidar.last_h == math.inf
    # A nominal input beyond the platform limits is still brought inside them.
    result = lidar.filter(nothing, (0.5, 0.0))
    assert result.status == "unconstrained"
    np.testing.assert_allclose(result.u, [0.22, 0.0])


def test_far_obstacles_leave_u_nom_unchanged() -> None:
    z = np.array([[3.0, 0.0], [0.0, 3.0], [-3.0, -1.0]])
    result = LidarSafetyFilter(OFFSET, SAFE).filter(z, (0.2, 0.3))
    assert result.status == "optimal"
    np.testing.assert_array_equal(result.u, [0.2, 0.3])
    assert not result.modified
    assert result.residual == 0.0


def test_build_and_rows_describe_the_solved_qp() -> None:
    z = np.array([[0.4, 0.05], [0.45, -0.1], [2.0, 0.0]])
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    active, A, b = lidar.rows(z)
    assert active.leaves == ((0,), (1,))
    q = -z[:2] + [OFFSET, 0.0]
    np.testing.assert_allclose(A, 2.0 * q @ np.diag([1.0, OFFSET]))
    np.testing.assert_allclose(b, -100.0 * (np.einsum("ij,ij->i", q, q) - SAFE**2) ** 3)
    problem = lidar.build(z, (0.2, 0.0))
    np.testing.assert_allclose(problem.G, -A)
    np.testing.assert_allclose(problem.h, -b)
    np.testing.assert_allclose(problem.P, 2.0 * np.diag([1.0, OFFSET**2]))
    x = hnbf.backends.solve(problem, "dense").x
    np.testing.assert_allclose(lidar.filter(z, (0.2, 0.0)).u, x, atol=1e-12)


# ---------------------------------------------------------------------------- eq. (15)
@settings(max_examples=60)
@given(seed=seeds)
def test_reexpressed_points_equal_a_fresh_scan_from_the_new_pose(seed: int) -> None:
    rng = np.random.default_rng(seed)
    old_pose, points = world_scene(rng, 30)
    new_pose = old_pose + np.array([*rng.uniform(-0.3, 0.3, 2), rng.uniform(-1.0, 1.0)])
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    lidar.update_scan(robot_frame(points, old_pose), old_pose, time=1.0)
    fresh = robot_frame(points, new_pose)  # what the LIDAR would read at the new pose
    np.testing.assert_allclose(lidar.local_points(new_pose), fresh, atol=1e-12)
    u_nom = random_u_nom(rng)
    moved = lidar.filter_at(new_pose, u_nom)
    direct = lidar.filter(fresh, u_nom)
    assert moved.status == direct.status
    np.testing.assert_allclose(moved.u, direct.u, atol=1e-9)
    # The hybrid barrier's mode is the same scan in the odometry frame.
    assert lidar.hybrid_barrier is not None
    assert lidar.hybrid_barrier.value(new_pose, 1.0) == pytest.approx(moved.h, abs=1e-12)
    assert lidar.last_h == direct.h  # the latest call
    assert moved.h == pytest.approx(direct.h, abs=1e-12)


def test_update_scan_switches_the_hybrid_barrier() -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE)
    assert lidar.hybrid_barrier is None
    assert lidar.jumps == []
    with pytest.raises(SwitchingError, match="update_scan"):
        lidar.filter_at([0.0, 0.0, 0.0], (0.1, 0.0))
    far = LaserScan([1.0, 1.0, 1.0], -0.1, 0.1, 0.1, 5.0, time=10.0)
    jump = lidar.update_scan(far, [0.0, 0.0, 0.0])
    assert (jump.index, jump.time, jump.admissible) == (0, 10.0, True)
    assert jump.value == pytest.approx((1.0 - OFFSET) ** 2 - SAFE**2, abs=0.02)
    # A scan without a time uses the explicit time, then the counter.
    lidar.update_scan(np.array([[0.8, 0.0]]), [0.1, 0.0, 0.0], time=10.2)
    close = np.array([[0.1, 0.0]])  # p is 0.05 m from it: an inadmissible jump
    with pytest.warns(JumpWarning, match="inadmissible"):
        jump = lidar.update_scan(close, [0.2, 0.0, 0.0], time=10.4)
    assert jump.admissible is False
    assert [j.time for j in lidar.jumps] == [10.0, 10.2, 10.4]
    quiet = lidar.update_scan(close, [0.2, 0.0, 0.0], time=10.5, warn=False)  # no warning
    assert quiet.admissible is False
    assert lidar.jumps[-1] == quiet
    assert lidar.hybrid_barrier is not None
    assert lidar.hybrid_barrier.switching_times == (10.0, 10.2, 10.4, 10.5)
    with pytest.raises(SwitchingError):
        lidar.update_scan(far, [0.0, 0.0, 0.0], time=10.5)  # not strictly increasing
    counted = LidarSafetyFilter(OFFSET, SAFE)
    counted.update_scan(np.array([[1.0, 0.0]]), [0.0, 0.0, 0.0])
    counted.update_scan(np.array([[1.0, 0.0]]), [0.0, 0.0, 0.0])
    assert [j.time for j in counted.jumps] == [0.0, 1.0]


@settings(max_examples=60)
@given(seed=seeds, count=st.integers(0, 40), moving=st.booleans(), at_origin=st.booleans())
def test_update_scan_jump_and_mode_equal_the_generic_switch(
    seed: int, count: int, moving: bool, at_origin: bool
) -> None:
    # The jump value comes from the robot-frame rows and the mode is built when read: both
    # equal a HybridBarrier switched with the eagerly built mode, evaluated generically.
    rng = np.random.default_rng(seed)
    pose = np.zeros(3) if at_origin else np.array([*rng.uniform(-50.0, 50.0, 2), rng.normal()])
    points = rng.uniform(-2.0, 2.0, (count, 2))
    points[: count // 4] = rng.uniform(-0.3, 0.3, (count // 4, 2))  # some inadmissible
    speeds = rng.normal(0.0, 0.3, (count, 2)) if moving and count else None
    lidar = LidarSafetyFilter(OFFSET, SAFE)
    jump = lidar.update_scan(points, pose, time=2.0, warn=False, velocities=speeds)
    cos, sin = math.cos(pose[2]), math.sin(pose[2])
    world = np.empty_like(points)
    world[:, 0] = pose[0] + cos * points[:, 0] - sin * points[:, 1]
    world[:, 1] = pose[1] + sin * points[:, 0] + cos * points[:, 1]
    leaf: hnbf.Barrier = PointSetBarrier(world, SAFE)
    if speeds is not None:
        turned = np.column_stack(
            (cos * speeds[:, 0] - sin * speeds[:, 1], sin * speeds[:, 0] + cos * speeds[:, 1])
        )
        leaf = MovingPointSetBarrier(world, turned, SAFE, 2.0)
    eager = HybridBarrier(2.0)
    expected = eager.switch(
        2.0, MappedBarrier(leaf, OffsetPointMap(OFFSET)), lidar.alpha, pose, warn=False
    )
    assert jump.admissible == expected.admissible
    assert jump.value is not None
    assert expected.value is not None
    if at_origin or count == 0:
        assert jump.value == expected.value  # the same arithmetic, bit for bit
    else:  # the world frame rounds at the odometry coordinates' scale
        assert jump.value == pytest.approx(expected.value, rel=1e-12, abs=1e-11)
    hybrid = lidar.hybrid_barrier
    assert hybrid is not None
    expected_mode = eager.modes[0]
    assert repr(hybrid.modes[0]) == repr(expected_mode)
    mode = hybrid.mode(2.0).barrier
    assert isinstance(mode, MappedBarrier)
    assert isinstance(expected_mode, MappedBarrier)
    assert type(mode.inner) is type(expected_mode.inner)
    inner, expected_inner = mode.inner, expected_mode.inner
    assert isinstance(inner, PointSetBarrier | MovingPointSetBarrier)
    assert isinstance(expected_inner, PointSetBarrier | MovingPointSetBarrier)
    np.testing.assert_array_equal(inner.points, expected_inner.points)
    for t in (2.0, 2.3):
        state = pose + rng.normal(0.0, 0.1, 3)
        assert hybrid.value(state, t) == eager.value(state, t)


def test_filter_at_uses_the_latest_scan() -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE)
    lidar.update_scan(np.array([[0.3, 0.0]]), [0.0, 0.0, 0.0], time=0.0)
    lidar.update_scan(np.array([[2.0, 0.0]]), [0.0, 0.0, 0.0], time=0.2)
    result = lidar.filter_at([0.0, 0.0, 0.0], (0.2, 0.0))
    np.testing.assert_array_equal(result.u, [0.2, 0.0])  # the obstacle moved away
    assert result.h == pytest.approx((2.0 - OFFSET) ** 2 - SAFE**2)


# ---------------------------------------------------------------------------- infeasibility
def surrounded() -> np.ndarray:
    """Points at 0.1 m all around p: every direction is blocked, QP (14) is infeasible."""
    angle = np.linspace(0.0, 2.0 * math.pi, 12, endpoint=False)
    return np.column_stack((OFFSET + 0.1 * np.cos(angle), 0.1 * np.sin(angle)))


def test_infeasible_policies() -> None:
    z = surrounded()
    bounds = TURTLEBOT3_INPUT_BOUNDS
    assert independent_qp14(z, np.array([0.2, 0.0]), bounds=bounds) is None
    relaxed = LidarSafetyFilter(OFFSET, SAFE, input_bounds=bounds).filter(z, (0.2, 0.0))
    # Every point is inside d (h < 0): "recovering", with the relaxation in .relaxed.
    assert relaxed.status == "recovering"
    assert relaxed.relaxed
    assert "relaxed" in relaxed.detail
    assert np.all(np.isfinite(relaxed.u))
    assert relaxed.residual > 0.0
    assert relaxed.slack.max() == pytest.approx(relaxed.residual, rel=1e-6)
    braked = LidarSafetyFilter(OFFSET, SAFE, input_bounds=bounds, on_infeasible="brake").filter(
        z, (0.2, 0.0)
    )
    assert braked.status == "recovering"
    assert braked.relaxed
    assert np.linalg.norm(braked.u) <= np.linalg.norm(relaxed.u) + 1e-9
    with pytest.raises(InfeasibleError) as raised:
        LidarSafetyFilter(OFFSET, SAFE, input_bounds=bounds, on_infeasible="raise").filter(
            z, (0.2, 0.0)
        )
    assert raised.value.result.status == "infeasible"
    assert raised.value.h == pytest.approx(0.1**2 - SAFE**2)
    assert raised.value.problem is not None


@settings(max_examples=100)
@given(
    points=st.lists(
        st.tuples(st.floats(-4, 4, allow_nan=False), st.floats(-4, 4, allow_nan=False)),
        min_size=0,
        max_size=30,
    ),
    v=st.floats(-1.0, 1.0),
    omega=st.floats(-5.0, 5.0),
)
def test_never_returns_nan(points: list[tuple[float, float]], v: float, omega: float) -> None:
    lidar = LidarSafetyFilter(OFFSET, SAFE, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    result = lidar.filter(np.array(points, dtype=float).reshape(-1, 2), (v, omega))
    assert np.all(np.isfinite(result.u))
    if result.h < 0.0:  # a point inside d
        assert result.status == "recovering"
    else:
        assert result.status in ("optimal", "relaxed", "unconstrained")
    if not result.relaxed:
        assert result.residual <= 1e-9


def test_a_point_exactly_at_p_is_handled() -> None:
    # q_i = 0: the row 0 ≥ −α(−d²) > 0 can never hold, and its normal is zero.
    z = np.array([[OFFSET, 0.0], [1.0, 0.0]])
    for bounds in (None, TURTLEBOT3_INPUT_BOUNDS):
        result = LidarSafetyFilter(OFFSET, SAFE, input_bounds=bounds).filter(z, (0.2, 0.0))
        assert result.status == "recovering"  # h = −d² < 0
        assert result.relaxed
        assert np.all(np.isfinite(result.u))
        assert result.h == pytest.approx(-(SAFE**2))


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "u_nom", [(math.nan, 0.0), (0.1, math.inf), np.array([0.1, math.nan]), ("a", 0.0)]
)
def test_non_finite_u_nom_raises(u_nom: Any) -> None:
    with pytest.raises(InvalidParameterError, match="u_nom"):
        LidarSafetyFilter(OFFSET, SAFE).filter(np.array([[1.0, 0.0]]), u_nom)


@pytest.mark.parametrize("u_nom", [(0.1,), (0.1, 0.0, 0.0), np.zeros((2, 1)), 0.1])
def test_u_nom_of_wrong_shape_raises(u_nom: Any) -> None:
    with pytest.raises(DimensionError, match="u_nom"):
        LidarSafetyFilter(OFFSET, SAFE).filter(np.array([[1.0, 0.0]]), u_nom)


@pytest.mark.parametrize(
    "points",
    [np.zeros((4, 3)), np.zeros(4), np.zeros((2, 2, 2)), [[1.0, 2.0, 3.0]]],
)
def test_points_of_wrong_shape_raise(points: Any) -> None:
    with pytest.raises(DimensionError, match=r"\(N, 2\)"):
        LidarSafetyFilter(OFFSET, SAFE).filter(points, (0.1, 0.0))


@pytest.mark.parametrize(
    "points",
    [
        np.array([["a", "b"]]),
        np.array([[1 + 1j, 0.0]]),
        np.array([[None, 1.0]], dtype=object),
        np.array([[True, False]]),
        np.array([[math.nan, 1.0]]),
        np.array([[math.inf, 1.0]]),
    ],
)
def test_points_of_wrong_dtype_or_value_raise(points: Any) -> None:
    with pytest.raises(InvalidParameterError, match="scan_or_points"):
        LidarSafetyFilter(OFFSET, SAFE).filter(points, (0.1, 0.0))


@pytest.mark.parametrize("offset", [0.0, -0.05, math.nan, math.inf, True])
def test_bad_nid_offset_raises(offset: Any) -> None:
    with pytest.raises(InvalidParameterError, match="nid_offset"):
        LidarSafetyFilter(offset, SAFE)


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("safe_distance", 0.0),
        ("safe_distance", -0.2),
        ("safe_distance", math.nan),
        ("gamma", 0.0),
        ("gamma", -1.0),
        ("gamma", math.inf),
        ("eps", -0.1),
        ("eps", math.nan),
    ],
)
def test_bad_parameters_raise(name: str, value: float) -> None:
    kwargs: dict[str, Any] = {"safe_distance": SAFE}
    kwargs[name] = value
    with pytest.raises(InvalidParameterError, match=name):
        LidarSafetyFilter(OFFSET, **kwargs)


def test_safe_distance_below_radius_plus_offset_raises_with_the_numbers() -> None:
    with pytest.raises(InvalidParameterError, match=r"d = 0\.2 m < r \+ l = 0\.17 \+ 0\.05"):
        LidarSafetyFilter(0.05, 0.2, robot_radius=0.17)
    LidarSafetyFilter(0.05, 0.2, robot_radius=0.15)  # d = r + l is allowed


def test_other_bad_configuration_raises() -> None:
    with pytest.raises(BackendNotFound):
        LidarSafetyFilter(OFFSET, SAFE, backend="no-such-solver")
    with pytest.raises(InvalidParameterError, match="on_infeasible"):
        LidarSafetyFilter(OFFSET, SAFE, on_infeasible="ignore")  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="weight"):
        LidarSafetyFilter(OFFSET, SAFE, weight=[[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(InvalidParameterError, match="alpha"):
        LidarSafetyFilter(OFFSET, SAFE, alpha=lambda h: h * h)
    with pytest.raises(InvalidParameterError, match="input_bounds"):
        LidarSafetyFilter(OFFSET, SAFE, input_bounds=((0.2, 0.0), (-0.2, 1.0)))
    with pytest.raises(TypeError):
        LidarSafetyFilter(OFFSET, SAFE, gama=100.0)  # type: ignore[call-arg]
    with pytest.raises(InvalidParameterError, match="odometry_pose"):
        LidarSafetyFilter(OFFSET, SAFE).update_scan(np.zeros((0, 2)), [0.0, math.nan, 0.0])
    lidar = LidarSafetyFilter(OFFSET, SAFE)
    lidar.update_scan(np.zeros((0, 2)), [0.0, 0.0, 0.0])
    with pytest.raises(DimensionError, match="odometry_pose"):
        lidar.filter_at([0.0, 0.0], (0.1, 0.0))


def test_public_names_and_defaults() -> None:
    assert hnbf.LidarSafetyFilter is LidarSafetyFilter
    lidar = LidarSafetyFilter(OFFSET, SAFE)
    # auto: the compiled planar step with numba (the fast extra), else DAQP on the raw arrays
    # when it is installed, else the planar kernel in NumPy (tests/robots/test_lidar_jit.py).
    if hnbf._jit.enabled():
        auto = PLANAR_BACKEND
    else:
        auto = "daqp" if "daqp" in hnbf.backends.available() else PLANAR_BACKEND
    assert (lidar.eps, lidar.alpha, lidar.backend) == (0.2, cubic(100.0, 10.0), auto)
    np.testing.assert_array_equal(lidar.weight, np.diag([1.0, OFFSET]))
    assert lidar.nid_offset == OFFSET
    assert lidar.on_infeasible == "relax"
    assert "LidarSafetyFilter(nid_offset=0.05" in repr(lidar)


@pytest.mark.parametrize(
    "bad",
    [math.nan, math.inf, -math.inf, 2e100, -1.5e100],
    ids=["nan", "inf", "-inf", "2e100", "-1.5e100"],
)
def test_a_point_beyond_the_coordinate_bound_is_refused_wherever_it_is(bad: float) -> None:
    """The hot path bounds the points through h (‖q‖² ≤ (M/2)²); beyond that each coordinate
    is checked: an invalid one raises, among valid points and at either coordinate."""
    lidar = LidarSafetyFilter(0.05, 0.2, gamma=100.0, eps=0.2)
    for point in ([bad, 0.3], [0.3, bad]):
        points = np.array([[0.5, 0.0], point, [1.0, 1.0]])
        with pytest.raises(hnbf.InvalidParameterError, match="coordinate"):
            lidar.filter(points, (0.1, 0.0))


def test_points_between_half_and_the_whole_coordinate_bound_are_accepted() -> None:
    """Coordinates in (M/2, M] miss the h shortcut but pass the per-coordinate check."""
    lidar = LidarSafetyFilter(0.05, 0.2, gamma=100.0, eps=0.2)
    points = np.array([[0.5, 0.0], [0.7e100, -0.9e100]])
    result = lidar.filter(points, (0.1, 0.0))
    assert result.status == "optimal"
    assert np.all(np.isfinite(result.u))
    assert result.h == pytest.approx(0.45**2 - 0.04)


def test_absurd_points_raise_the_typed_error_even_when_warnings_are_errors() -> None:
    """Squaring a coordinate beyond 1e154 overflows, and under ``-W error`` numpy's
    RuntimeWarning is an exception: the filter still raises its typed error."""
    lidar = LidarSafetyFilter(0.05, 0.2, gamma=100.0, eps=0.2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(hnbf.InvalidParameterError, match="coordinate"):
            lidar.filter(np.array([[1e300, -1e300], [0.5, 0.1]]), (0.1, 0.0))


def test_update_and_filter_is_the_two_calls_with_or_without_numba() -> None:
    """``update_and_filter`` gives the jump and result of ``update_scan`` then ``filter_at``
    at the scan's pose and time, bit for bit, on whichever path this process runs (the
    compiled one-call step with numba, the two calls with ``HNBF_JIT=0``)."""
    rng = np.random.default_rng(4)
    options = {"input_bounds": TURTLEBOT3_INPUT_BOUNDS, "control_period": 0.1, "memory": None}
    fused = LidarSafetyFilter(0.05, 0.2, **options)  # type: ignore[arg-type]
    two = LidarSafetyFilter(0.05, 0.2, **options)  # type: ignore[arg-type]
    for k in range(12):
        ranges = rng.uniform(0.25, 2.0, 180)
        ranges[:: 7 + k] = math.inf
        pose = (float(rng.uniform(-1, 1)), float(rng.uniform(-1, 1)), float(rng.uniform(-3, 3)))
        u_nom = (float(rng.uniform(0.0, 0.22)), float(rng.uniform(-2.0, 2.0)))
        scans = [LaserScan(ranges, -math.pi, 2 * math.pi / 180, 0.12, 3.5) for _ in range(2)]
        jump, result = fused.update_and_filter(scans[0], pose, u_nom, 1.0 + k, warn=False)
        assert jump == two.update_scan(scans[1], pose, 1.0 + k, warn=False)
        expected = two.filter_at(pose, u_nom, time=1.0 + k)
        assert np.array_equal(result.u, expected.u)
        assert (result.status, result.h, result.residual) == (
            expected.status, expected.h, expected.residual,
        )  # fmt: skip
        assert np.array_equal(result.active.values, expected.active.values)


def test_jump_warnings_point_at_the_callers_line() -> None:
    """An inadmissible jump's JumpWarning and a scan-without-returns SensorWarning name the
    line that called hnbf, through ``update_scan``, ``update_and_filter`` and ``filter_at``
    (with numba or without: the one-call step and the two calls)."""
    lidar = LidarSafetyFilter(0.05, 0.2, memory=None)
    near = np.full(90, 0.15)  # every point inside d: h < 0, an inadmissible jump
    calls = (
        lambda: lidar.update_scan(LaserScan(near, -math.pi, math.pi / 45, 0.12, 3.5), _O, 1.0),
        lambda: lidar.update_and_filter(
            LaserScan(near, -math.pi, math.pi / 45, 0.12, 3.5), _O, (0.1, 0.0), 2.0
        ),
    )
    for call in calls:
        with pytest.warns(hnbf.JumpWarning) as record:
            call()
        assert [entry.filename for entry in record] == [__file__]
    dark = np.full(90, math.inf)  # no return at all, warned once per filter
    fused = LidarSafetyFilter(0.05, 0.2, memory=None)
    with pytest.warns(hnbf.SensorWarning) as record:
        fused.update_and_filter(LaserScan(dark, -math.pi, math.pi / 45, 0.12, 3.5), _O, (0.1, 0.0))
    assert {entry.filename for entry in record} == {__file__}
    later = LidarSafetyFilter(0.05, 0.2, memory=None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        later.update_scan(LaserScan(dark, -math.pi, math.pi / 45, 0.12, 3.5), _O, 1.0)
    later._warned_no_returns = False  # the once-only note, again for filter_at
    with pytest.warns(hnbf.SensorWarning) as record:
        later.filter_at(_O, (0.1, 0.0), time=1.0)
    assert {entry.filename for entry in record} == {__file__}


_O = (0.0, 0.0, 0.0)
