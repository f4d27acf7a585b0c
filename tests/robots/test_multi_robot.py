"""MultiRobotFilter: both modes against an independent solver, the almost-active rule,
communication as hybrid switches, blind scans, infeasibility and closed-loop safety."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from qpsolvers import solve_qp

import hnbf
from hnbf import DimensionError, InvalidParameterError, LaserScan, LidarSafetyFilter
from hnbf.robots.batch import ScanGeometry
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.multi_robot import MultiRobotFilter

L = 0.05
D = 0.1
GAMMA = 100.0
EPS = 0.05
BOUNDS = (np.array(TURTLEBOT3_INPUT_BOUNDS[0]), np.array(TURTLEBOT3_INPUT_BOUNDS[1]))


def _scene(seed: int, n: int, dynamics: str) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """N robots with the discs of radius D about their points disjoint, and obstacle points."""
    rng = np.random.default_rng(seed)
    states: list[np.ndarray] = []
    while len(states) < n:
        state = np.array([*rng.uniform(-0.6, 0.6, 2), rng.uniform(-math.pi, math.pi)])
        point = _point(state, dynamics)
        if all(np.linalg.norm(point - _point(other, dynamics)) > 2 * D + 0.01 for other in states):
            states.append(state)
    x = np.array(states)
    if dynamics == "single_integrator":
        x = x[:, :2]
        u = rng.uniform(-0.3, 0.3, (n, 2))
    else:
        u = np.column_stack((rng.uniform(-0.3, 0.3, n), rng.uniform(-3.0, 3.0, n)))
    # Obstacle points at least D + 0.01 from each robot's point (robot frame / world-aligned).
    points = []
    for _ in range(n):
        candidates = rng.uniform(-0.8, 0.8, (int(rng.integers(0, 8)), 2))
        offset = np.array([L, 0.0]) if dynamics == "unicycle" else np.zeros(2)
        keep = np.linalg.norm(candidates - offset, axis=1) > D + 0.01
        points.append(candidates[keep])
    return x, u, points


def _point(state: np.ndarray, dynamics: str) -> np.ndarray:
    if dynamics == "single_integrator":
        return state[:2]
    return state[:2] + L * np.array([math.cos(state[2]), math.sin(state[2])])


def _gain(state: np.ndarray, dynamics: str) -> np.ndarray:
    """M_i with ṗ_i = M_i u_i."""
    if dynamics == "single_integrator":
        return np.eye(2)
    c, s = math.cos(state[2]), math.sin(state[2])
    return np.array([[c, -s], [s, c]]) @ np.diag([1.0, L])


def _reference(
    x: np.ndarray,
    u_nom: np.ndarray,
    points: list[np.ndarray],
    dynamics: str,
    mode: str,
    distances: np.ndarray | None = None,
    alpha: Any = None,
) -> np.ndarray:
    """The QP(s) written from the definitions in world coordinates, solved by quadprog (an
    exact active-set method); d_i = ``distances`` (D for all by default), d_ij = d_i + d_j,
    and α = ``alpha`` (γh³ by default)."""
    pytest.importorskip("quadprog", reason="the independent reference solver (the fast extra)")
    if alpha is None:
        alpha = lambda h: GAMMA * h**3  # noqa: E731
    n = x.shape[0]
    d = np.full(n, D) if distances is None else distances
    p = np.array([_point(state, dynamics) for state in x])
    M = [_gain(state, dynamics) for state in x]
    world = []
    for i in range(n):
        if dynamics == "unicycle":
            c, s = math.cos(x[i, 2]), math.sin(x[i, 2])
            world.append(x[i, :2] + points[i] @ np.array([[c, s], [-s, c]]))
        else:
            world.append(p[i] + points[i])
    h_obs = [np.sum((p[i] - world[i]) ** 2, axis=1) - d[i] ** 2 for i in range(n)]
    h_pair = np.full((n, n), math.inf)
    for i in range(n):
        for j in range(n):
            if i != j:
                h_pair[i, j] = np.sum((p[i] - p[j]) ** 2) - (d[i] + d[j]) ** 2
    composite = [min([*h_obs[i].tolist(), *h_pair[i].tolist(), math.inf]) for i in range(n)]
    rows: list[tuple[np.ndarray, float]] = []  # (gain over all 2n inputs, α)
    for i in range(n):
        for k in np.flatnonzero(h_obs[i] <= composite[i] + EPS):
            a = np.zeros(2 * n)
            a[2 * i : 2 * i + 2] = 2.0 * (p[i] - world[i][k]) @ M[i]
            rows.append((a, alpha(h_obs[i][k])))
    weight = np.diag([1.0, L]) if dynamics == "unicycle" else np.eye(2)
    lb = np.tile(BOUNDS[0], n) if dynamics == "unicycle" else None
    ub = np.tile(BOUNDS[1], n) if dynamics == "unicycle" else None
    for i in range(n):
        for j in range(i + 1, n):
            if h_pair[i, j] <= max(composite[i], composite[j]) + EPS:
                a = np.zeros(2 * n)
                a[2 * i : 2 * i + 2] = 2.0 * (p[i] - p[j]) @ M[i]
                a[2 * j : 2 * j + 2] = 2.0 * (p[j] - p[i]) @ M[j]
                rows.append((a, alpha(h_pair[i, j])))
    P = 2.0 * np.kron(np.eye(n), weight.T @ weight)
    if mode == "centralized":
        G = np.array([-a for a, _ in rows]).reshape(-1, 2 * n)
        h = np.array([b for _, b in rows])
        return np.asarray(
            solve_qp(P, -P @ u_nom.reshape(-1), G if len(rows) else None,
                     h if len(rows) else None, lb=lb, ub=ub, solver="quadprog"),
        ).reshape(n, 2)  # fmt: skip
    # Decentralized: each robot its own rows, the pair rows with half of α.
    out = np.empty((n, 2))
    for i in range(n):
        own = []
        for a, b in rows:
            gain = a[2 * i : 2 * i + 2]
            others = np.delete(a.reshape(n, 2), i, axis=0)
            if np.any(gain != 0.0):
                half = 0.5 if np.any(others != 0.0) else 1.0
                own.append((gain, half * b))
        Pi = 2.0 * weight.T @ weight
        G = np.array([-g for g, _ in own]).reshape(-1, 2)
        h = np.array([b for _, b in own])
        out[i] = solve_qp(
            Pi, -Pi @ u_nom[i], G if own else None, h if own else None,
            lb=None if lb is None else lb[:2], ub=None if ub is None else ub[:2], solver="quadprog",
        )  # fmt: skip
    return out


def _filter(n: int, dynamics: Any, mode: Any, backend: str = "auto") -> MultiRobotFilter:
    bounds = TURTLEBOT3_INPUT_BOUNDS if dynamics == "unicycle" else None
    return MultiRobotFilter(
        n, dynamics=dynamics, nid_offset=L, safe_distance=D, gamma=GAMMA, eps=EPS,
        input_bounds=bounds, mode=mode, backend=backend,
    )  # fmt: skip


@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 7),
    st.sampled_from(["unicycle", "single_integrator"]),
    st.sampled_from(["centralized", "decentralized"]),
)
def test_against_an_independent_solver(seed: int, n: int, dynamics: str, mode: str) -> None:
    x, u_nom, points = _scene(seed, n, dynamics)
    result = _filter(n, dynamics, mode).filter(x, u_nom, points=points)
    np.testing.assert_allclose(result.u, _reference(x, u_nom, points, dynamics, mode), atol=1e-6)
    assert set(result.status.tolist()) <= {"optimal", "unconstrained"}


@settings(max_examples=40)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(2, 8),
    st.sampled_from(["unicycle", "single_integrator"]),
    st.sampled_from(["centralized", "decentralized"]),
    st.floats(0.5, 1.0),
)
def test_per_robot_distances_and_empty_point_sets(
    seed: int, n: int, dynamics: Any, mode: Any, shrink: float
) -> None:
    """Robots of different safe distances d_i (one pass over all points with d_i² per row),
    some without obstacle points, crowded so that pair groups form: still the reference."""
    x, u_nom, points = _scene(seed, n, dynamics)
    rng = np.random.default_rng(seed)
    distances = D * rng.choice([shrink, 1.0], n)
    points = [p if rng.random() < 0.6 else np.zeros((0, 2)) for p in points]
    flt = MultiRobotFilter(
        n, dynamics=dynamics, nid_offset=L, safe_distance=distances, gamma=GAMMA, eps=EPS,
        input_bounds=TURTLEBOT3_INPUT_BOUNDS if dynamics == "unicycle" else None, mode=mode,
    )  # fmt: skip
    result = flt.filter(x, u_nom, points=points)
    expected = _reference(x, u_nom, points, dynamics, mode, distances)
    np.testing.assert_allclose(result.u, expected, atol=1e-6)
    kept_pairs = np.bincount(result.pairs.reshape(-1), minlength=n)
    assert (result.active_count >= kept_pairs).all()
    assert ((result.status == "optimal") == (result.active_count > 0)).all()


@settings(max_examples=30)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 6),
    st.sampled_from(["centralized", "decentralized"]),
    st.sampled_from(["linear", "cubic", "scalar"]),
)
def test_a_class_k_alpha_replaces_the_cubic(seed: int, n: int, mode: Any, kind: str) -> None:
    """alpha= sets α of every row (pairs and obstacles): a linear γh, the cubic γh³ given
    explicitly, or a callable that only takes floats; each equals the reference with it."""
    from hnbf.core.class_k import cubic, linear

    x, u_nom, points = _scene(seed, n, "unicycle")
    alpha: Any = {
        "linear": linear(3.0),
        "cubic": cubic(GAMMA),
        "scalar": lambda h: 2.0 * math.atan(h),  # math.atan refuses arrays
    }[kind]
    flt = MultiRobotFilter(
        n, nid_offset=L, safe_distance=D, gamma=GAMMA, alpha=alpha, eps=EPS,
        input_bounds=TURTLEBOT3_INPUT_BOUNDS, mode=mode,
    )  # fmt: skip
    result = flt.filter(x, u_nom, points=points)
    expected = _reference(x, u_nom, points, "unicycle", mode, alpha=alpha)
    np.testing.assert_allclose(result.u, expected, atol=1e-6)


def test_alpha_defaults_to_the_cubic_and_rejects_non_class_k() -> None:
    from hnbf.core.class_k import Power

    flt = MultiRobotFilter(2, gamma=7.0)
    assert isinstance(flt.alpha, Power)
    assert (flt.alpha.p, flt.alpha.gamma) == (3, 7.0)
    assert MultiRobotFilter(2, alpha=2.0).alpha(0.5) == pytest.approx(1.0)  # γ → γh
    for bad in (lambda h: -h, lambda h: 1.0, "fast", True):
        with pytest.raises(InvalidParameterError, match="alpha"):
            MultiRobotFilter(2, alpha=bad)  # type: ignore[arg-type]


def test_point_sets_in_any_real_form_give_the_same_answer() -> None:
    """Nested lists, float32 and (N, K, 2) arrays are checked one by one and equal the float64
    fast path; a NaN point or a wrong shape is a typed error, never a command."""
    x, u_nom, points = _scene(3, 4, "unicycle")
    flt = _filter(4, "unicycle", "centralized")
    fast = flt.filter(x, u_nom, points=points)
    lists = flt.filter(x, u_nom, points=[p.tolist() for p in points])
    single = flt.filter(x, u_nom, points=[p.astype(np.float32).astype(np.float64) for p in points])
    np.testing.assert_array_equal(fast.u, lists.u)
    np.testing.assert_array_equal(fast.u, single.u)
    same = np.zeros((4, 3, 2)) + 0.5
    np.testing.assert_array_equal(
        flt.filter(x, u_nom, points=same).u,  # type: ignore[arg-type]
        flt.filter(x, u_nom, points=list(same)).u,
    )
    bad = [p.copy() for p in points]
    bad[1] = np.array([[0.3, math.nan]])
    with pytest.raises(InvalidParameterError, match="point coordinate"):
        flt.filter(x, u_nom, points=bad)
    with pytest.raises(DimensionError, match=r"\(N, 2\)"):
        flt.filter(x, u_nom, points=[np.zeros((2, 3))] * 4)
    with pytest.raises(InvalidParameterError):
        flt.filter(x, np.full((4, 2), math.nan), points=points)


@pytest.mark.parametrize("mode", ["centralized", "decentralized"])
@pytest.mark.parametrize("dynamics", ["unicycle", "single_integrator"])
def test_empty_point_sets_are_no_points(dynamics: str, mode: str) -> None:
    """N empty point sets (the no-row shortcut) give what points=None gives, settled or not;
    a wrong count or shape of empty sets is still a typed error."""
    for seed in range(6):
        x, u_nom, _ = _scene(seed, 5, dynamics)
        u_nom = (seed % 3) * u_nom  # stopped, as drawn, or pushed into their pairs
        flt = _filter(5, dynamics, mode)
        bare = flt.filter(x, u_nom)
        for empty in (
            [np.zeros((0, 2))] * 5,
            (np.zeros((0, 2)),) * 5,
            [np.zeros((0, 2), "f4")] * 5,
        ):
            result = flt.filter(x, u_nom, points=empty)  # type: ignore[arg-type]
            np.testing.assert_array_equal(result.u, bare.u)
            np.testing.assert_array_equal(result.h, bare.h)
            np.testing.assert_array_equal(result.status, bare.status)
            np.testing.assert_array_equal(result.pairs, bare.pairs)
            np.testing.assert_array_equal(result.active_count, bare.active_count)
        np.testing.assert_allclose(
            bare.u, _reference(x, u_nom, [np.zeros((0, 2))] * 5, dynamics, mode), atol=1e-6
        )
        p = flt.points_of(x)
        h_pair = np.sum((p[:, None] - p[None]) ** 2, axis=2) - (2 * D) ** 2
        np.fill_diagonal(h_pair, math.inf)
        np.testing.assert_allclose(bare.h, h_pair.min(axis=1), rtol=1e-12, atol=1e-12)
        with pytest.raises(DimensionError):
            flt.filter(x, u_nom, points=[np.zeros((0, 2))] * 4)
        with pytest.raises(DimensionError):
            flt.filter(x, u_nom, points=[np.zeros((0, 3))] * 5)


@settings(max_examples=15)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(["clarabel", "piqp", "osqp", "proxsuite", "cvxopt", "daqp"]),
)
def test_every_backend_solves_the_one_qp(seed: int, backend: str) -> None:
    assume(backend in hnbf.backends.available())  # an optional backend's extra
    x, u_nom, points = _scene(seed, 6, "unicycle")
    whole = _filter(6, "unicycle", "centralized", backend).filter(x, u_nom, points=points)
    blocks = _filter(6, "unicycle", "centralized").filter(x, u_nom, points=points)
    np.testing.assert_allclose(whole.u, blocks.u, atol=1e-6)
    assert whole.status.tolist() == blocks.status.tolist()


def test_almost_active_pairs_follow_the_rule() -> None:
    x, u_nom, points = _scene(7, 8, "single_integrator")
    flt = _filter(8, "single_integrator", "centralized")
    result = flt.filter(x, u_nom, points=points)
    p = flt.points_of(x)
    for (i, j), h in zip(result.pairs.tolist(), result.pair_h.tolist(), strict=True):
        assert h == pytest.approx(np.sum((p[i] - p[j]) ** 2) - (2 * D) ** 2)
        assert h <= max(result.h[i], result.h[j]) + EPS
    for i in range(8):
        pair_values = [np.sum((p[i] - p[j]) ** 2) - (2 * D) ** 2 for j in range(8) if j != i]
        obstacle = np.sum(points[i] ** 2, axis=1) - D**2
        assert result.h[i] == pytest.approx(min([*pair_values, *obstacle.tolist()]))


def test_single_robot_equals_the_lidar_filter() -> None:
    geometry = ScanGeometry(-math.pi, 2 * math.pi / 90, 0.05, 3.5)
    ranges = np.full((1, 90), 0.4)
    ranges[0, 40:50] = 0.2
    lidar = LidarSafetyFilter(L, D, gamma=GAMMA, eps=EPS, input_bounds=TURTLEBOT3_INPUT_BOUNDS)
    flt = _filter(1, "unicycle", "centralized")
    for u in ([0.2, 0.0], [0.1, 2.0], [-0.2, -1.0]):
        single = lidar.filter(geometry.scan(ranges[0]), u)
        result = flt.filter(np.zeros((1, 3)), np.array([u]), scans=ranges, geometry=geometry)
        np.testing.assert_allclose(result.u[0], single.u, atol=1e-9)
        assert result.status[0] == single.status
        assert result.h[0] == pytest.approx(single.h)


def test_laser_scans_equal_their_range_array() -> None:
    geometry = ScanGeometry(-math.pi, 2 * math.pi / 60, 0.05, 3.5)
    ranges = np.random.default_rng(5).uniform(0.2, 2.0, (3, 60))
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 1.0], [0.0, 1.0, -1.0]])
    u = np.array([[0.2, 0.5], [0.1, -1.0], [0.2, 0.0]])
    flt = _filter(3, "unicycle", "centralized")
    by_array = flt.filter(x, u, scans=ranges, geometry=geometry)
    by_scans = flt.filter(x, u, scans=[geometry.scan(row) for row in ranges])
    np.testing.assert_array_equal(by_array.u, by_scans.u)
    other = ScanGeometry(-math.pi, 2 * math.pi / 60, 0.1, 3.5)
    with pytest.raises(InvalidParameterError):
        flt.filter(x, u, scans=[geometry.scan(ranges[0]), *(other.scan(r) for r in ranges[1:])])


def test_a_blind_scan_stops_its_robot() -> None:
    geometry = ScanGeometry(-math.pi, 2 * math.pi / 90, 0.05, 3.5)
    ranges = np.full((2, 90), 2.0)
    ranges[1] = math.nan
    for mode in ("centralized", "decentralized"):
        flt = _filter(2, "unicycle", mode)
        x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
        result = flt.filter(x, np.array([[0.2, 0.0], [0.2, 0.0]]), scans=ranges, geometry=geometry)
        assert result.status.tolist() == ["optimal", "blind"]
        assert result.u[1].tolist() == [0.0, 0.0]
        assert math.isnan(result.h[1])


def test_overlapping_robots_are_relaxed_and_say_they_are_recovering() -> None:
    """h_i < 0: "recovering", whatever the QP did (the relaxation happened: codes say so)."""
    for mode in ("centralized", "decentralized"):
        flt = MultiRobotFilter(2, dynamics="single_integrator", safe_distance=0.2,
                               input_bounds=((-0.1, -0.1), (0.1, 0.1)), mode=mode)  # fmt: skip
        result = flt.filter(np.array([[0.0, 0.0], [0.05, 0.0]]), np.zeros((2, 2)))
        assert (result.h < 0.0).all()
        assert result.status.tolist() == ["recovering", "recovering"]
        assert result.u[0, 0] < 0.0 < result.u[1, 0]  # they push apart


def test_communication_is_a_hybrid_switch() -> None:
    flt = _filter(3, "single_integrator", "decentralized")
    near = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    jumps = flt.communicate(near, 0.0)
    assert all(jump.admissible for jump in jumps)
    assert jumps[0].value == pytest.approx(1.0 - (2 * D) ** 2)
    bumped = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 1.0]])
    with pytest.warns(hnbf.JumpWarning, match=r"robot [01]'s jump .* inadmissible") as caught:
        jumps = flt.communicate(bumped, 0.2)
    assert sorted(str(w.message).split("'")[0] for w in caught) == [
        "communicate: robot 0",
        "communicate: robot 1",
    ]
    assert [jump.admissible for jump in jumps] == [False, False, True]
    assert len(flt.jumps[0]) == 2
    value = flt.hybrid_barriers[2].value(np.array([0.0, 1.0]), 0.3)
    assert value == pytest.approx(1.0 - (2 * D) ** 2)
    # Between messages robot 0 sees the others where they were received.
    now = np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 5.0]])
    result = flt.filter(now, np.array([[0.1, 0.0]] * 3), time=0.3)
    assert result.h[0] == pytest.approx(0.01 - (2 * D) ** 2)
    # Without the time, the messages' age is unknown: a typed error, never u_nom.
    with pytest.raises(InvalidParameterError, match="messages' age"):
        flt.filter(now, np.array([[0.1, 0.0]] * 3))


def test_stale_scans_stop_their_robots_and_unstamped_scans_with_a_time_are_refused() -> None:
    """A LaserScan older than max_scan_age at the filter's time stops its robot ("stale"),
    the others are filtered; an unstamped scan with a time, or one from the future, is a
    typed error."""
    flt = MultiRobotFilter(2, max_scan_age=0.5)
    x = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, math.pi]])
    u_nom = np.array([[0.2, 0.0], [0.2, 0.0]])
    ranges = np.full(360, 3.0)

    def scan(time: float | None) -> LaserScan:
        return LaserScan(ranges, -math.pi, 2 * math.pi / 360, 0.12, 3.5, time=time)

    result = flt.filter(x, u_nom, scans=[scan(0.0), scan(9.8)], time=10.0)
    assert result.status.tolist() == ["stale", "optimal"]
    assert not result.u[0].any()  # the stale robot stops
    np.testing.assert_allclose(result.u[1], u_nom[1], atol=1e-12)  # far from everything
    assert "stale scans: robots 0" in result.detail
    fresh = flt.filter(x, u_nom, scans=[scan(9.9), scan(9.8)], time=10.0)
    assert fresh.status.tolist() == ["optimal", "optimal"]
    with pytest.raises(InvalidParameterError, match="has no time"):
        flt.filter(x, u_nom, scans=[scan(None), scan(9.8)], time=10.0)
    with pytest.raises(InvalidParameterError, match="at or after"):
        flt.filter(x, u_nom, scans=[scan(10.5), scan(9.8)], time=10.0)


SAMPLED_DATA_TOLERANCE = 1e-3
"""Smallest h [m²] a closed loop may reach: between samples the input is held, so h can fall
below what the QP guarantees at the sample by at most ½ max|ḧ| dt². With |ṗ| ≤ 0.26 m/s
(unicycle: v ≤ 0.22 m/s, l ω ≤ 0.142 m/s) or ≤ 0.43 m/s (single integrator, ±0.3 m/s per
axis), |p̈| ≤ ω|ṗ| ≤ 0.74 m/s² and ‖p_i − p_j‖ ≤ 0.3 m near contact,
|ḧ| = |2‖ṗ_i − ṗ_j‖² + 2 (p_i − p_j)ᵀ(p̈_i − p̈_j)| ≤ 1.5 m²/s², so ½ |ḧ| dt² ≤ 3e-4 m² at
dt = 20 ms; once h < 0 the rows push it back up (ḣ ≥ −γh³ > 0), and the bound does not add
up over steps because here α(h) dt ≤ h (γh²dt ≤ 1: h ≤ 0.71 m² at γ = 100, dt = 20 ms), the
premise under which a held step does not overshoot; it fails at large γ or long periods,
where control_period= (tests/robots/test_multi_robot_sampled.py) is needed. The test allows
1e-3 m², three times that."""


@settings(max_examples=16)
@given(
    st.integers(0, 2**32 - 1),
    st.sampled_from(["centralized", "decentralized"]),
    st.sampled_from(["unicycle", "single_integrator"]),
)
def test_closed_loop_keeps_every_robot_safe(seed: int, mode: Any, dynamics: Any) -> None:
    """Six robots swap places on a circle through the centre, past three obstacle points on a
    ring between them: no pair and no robot-obstacle distance ever below d_ij or d by more
    than :data:`SAMPLED_DATA_TOLERANCE` (16 scenes of 300 steps of 20 ms, both modes and
    dynamics)."""
    n, dt = 6, 0.02
    rng = np.random.default_rng(seed)
    angles = rng.uniform(0, 2 * math.pi) + 2 * math.pi * np.arange(n) / n  # random phase
    start = 0.8 * np.column_stack((np.cos(angles), np.sin(angles)))
    goal = -start
    ring = rng.uniform(0, 2 * math.pi, 3)
    obstacles = 0.4 * np.column_stack((np.cos(ring), np.sin(ring)))
    unicycle = dynamics == "unicycle"
    bounds = TURTLEBOT3_INPUT_BOUNDS if unicycle else ((-0.3, -0.3), (0.3, 0.3))
    flt = MultiRobotFilter(
        n, dynamics=dynamics, nid_offset=L, safe_distance=D, gamma=GAMMA, eps=EPS,
        input_bounds=bounds, mode=mode,
    )  # fmt: skip
    x = np.column_stack((start, angles + math.pi)) if unicycle else start.copy()
    worst_pair = worst_obstacle = math.inf
    for _ in range(300):
        p = flt.points_of(x)
        error = goal - p
        if unicycle:
            c, s = np.cos(x[:, 2]), np.sin(x[:, 2])
            u_nom = np.column_stack((c * error[:, 0] + s * error[:, 1],
                                     (-s * error[:, 0] + c * error[:, 1]) / L))  # fmt: skip
            views = [(obstacles - x[i, :2]) @ np.array([[c[i], -s[i]], [s[i], c[i]]])
                     for i in range(n)]  # fmt: skip
        else:
            u_nom = 0.5 * error
            views = [obstacles - p[i] for i in range(n)]
        u = flt.filter(x, u_nom, points=views).u
        if unicycle:
            x = x + dt * np.column_stack((u[:, 0] * np.cos(x[:, 2]), u[:, 0] * np.sin(x[:, 2]),
                                          u[:, 1]))  # fmt: skip
        else:
            x = x + dt * u
        p = flt.points_of(x)
        gaps = [np.sum((p[i] - p[j]) ** 2) - (2 * D) ** 2 for i in range(n) for j in range(i)]
        clearances = np.sum((p[:, None, :] - obstacles[None]) ** 2, axis=2) - D**2
        worst_pair = min(worst_pair, *gaps)
        worst_obstacle = min(worst_obstacle, float(clearances.min()))
    assert worst_pair >= -SAMPLED_DATA_TOLERANCE
    assert worst_obstacle >= -SAMPLED_DATA_TOLERANCE


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"mode": "swarm"}, InvalidParameterError),
        ({"dynamics": "car"}, InvalidParameterError),
        ({"safe_distance": [0.1, 0.2]}, DimensionError),
        ({"pair_distance": [[0.1, 0.2, 0.3]] * 3}, InvalidParameterError),
        ({"backend": "no-such-solver"}, Exception),
        ({"gamma": -1.0}, InvalidParameterError),
    ],
)
def test_bad_parameters_raise(kwargs: dict[str, object], error: type) -> None:
    with pytest.raises(error):
        MultiRobotFilter(3, **kwargs)  # type: ignore[arg-type]


def test_bad_inputs_raise() -> None:
    flt = MultiRobotFilter(2)
    with pytest.raises(DimensionError):
        flt.filter(np.zeros((3, 3)), np.zeros((2, 2)))
    with pytest.raises(DimensionError):
        flt.filter(np.zeros((2, 3)), np.zeros((2, 2)), points=[np.zeros((0, 2))])
    with pytest.raises(InvalidParameterError):
        flt.filter(np.zeros((2, 3)), np.zeros((2, 2)), scans=np.ones((2, 4)))
    with pytest.raises(InvalidParameterError):
        MultiRobotFilter(2, dynamics="single_integrator").filter(
            np.zeros((2, 2)), np.zeros((2, 2)), scans=np.ones((2, 4)),
            geometry=ScanGeometry(0.0, 0.1, 0.1, 4.0),
        )  # fmt: skip


def test_a_masked_laser_scan_is_blind() -> None:
    """The valid= mask of a LaserScan is kept: an all-masked scan is blind, not obstacles."""
    geometry = ScanGeometry(-math.pi, 2 * math.pi / 90, 0.05, 3.5)
    scans = [geometry.scan(np.full(90, 2.0)), geometry.scan(np.full(90, 2.0))]
    masked = scans[1]
    from hnbf.robots.laser_scan import LaserScan

    scans[1] = LaserScan(
        masked.ranges, masked.angle_min, masked.angle_increment, masked.range_min,
        masked.range_max, valid=np.zeros(90, dtype=bool),
    )  # fmt: skip
    single = LidarSafetyFilter(L, D, gamma=GAMMA, eps=EPS).filter(scans[1], np.array([0.2, 0.0]))
    assert single.status == "blind"
    for mode in ("centralized", "decentralized"):
        flt = _filter(2, "unicycle", mode)
        x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
        result = flt.filter(x, np.array([[0.2, 0.0], [0.2, 0.0]]), scans=scans)
        assert result.status.tolist() == ["optimal", "blind"]
        assert result.u[1].tolist() == [0.0, 0.0]


def test_one_by_one_solves_end_in_the_shared_policy_tail(monkeypatch: pytest.MonkeyPatch) -> None:
    """A QP solved one robot (or group) at a time concludes through policy.conclude, the
    one tail of every solve, not a copy of it."""
    from hnbf.core.filtering import policy

    calls: list[str] = []
    original = policy.conclude

    def spy(*args: Any, **kwargs: Any) -> Any:
        calls.append(kwargs["where"])
        return original(*args, **kwargs)

    monkeypatch.setattr(policy, "conclude", spy)
    for mode in ("centralized", "decentralized"):
        calls.clear()
        flt = MultiRobotFilter(2, dynamics="single_integrator", safe_distance=0.2,
                               input_bounds=((-0.1, -0.1), (0.1, 0.1)), mode=mode)  # fmt: skip
        result = flt.filter(np.array([[0.0, 0.0], [0.05, 0.0]]), np.zeros((2, 2)))
        assert result.status.tolist() == ["recovering", "recovering"]  # relaxed, and h < 0
        assert calls


def test_an_unsolved_bound_only_whole_qp_is_a_solver_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """The one centralized QP with no barrier row is always feasible: a backend that finds
    no solution of it has failed (policy.infeasible's rule), never a relaxed command."""
    from hnbf import SolverError
    from hnbf.robots.fleet import groups

    monkeypatch.setattr(groups, "solve", lambda qp, backend, direct=None: (None, 0.0))
    flt = MultiRobotFilter(1, dynamics="single_integrator", safe_distance=0.1,
                           input_bounds=((-0.1, -0.1), (0.1, 0.1)), backend="dense")  # fmt: skip
    with pytest.raises(SolverError):
        flt.filter(np.array([[0.0, 0.0]]), np.zeros((1, 2)))


def test_stale_messages_stop_every_robot() -> None:
    """Decentralized: at a time more than max_message_age after the last communicate, every
    robot is "stale" and gets the fail-safe stop, never u_nom; within the limit, or with no
    limit, the QPs run on the received positions."""
    from hnbf.core.filtering.policy import stop_command

    bounds = ((-0.1, -0.2), (0.2, -0.05))  # the stop is moved into the bounds: (0, -0.05)
    flt = MultiRobotFilter(3, dynamics="single_integrator", safe_distance=D, gamma=GAMMA,
                           eps=EPS, input_bounds=bounds, mode="decentralized",
                           max_message_age=0.3)  # fmt: skip
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    u_nom = np.array([[0.1, -0.1]] * 3)
    flt.communicate(x, 1.0)
    fresh = flt.filter(x, u_nom, time=1.25)
    assert "stale" not in fresh.status.tolist()
    np.testing.assert_array_equal(fresh.u, u_nom)  # far apart: u_nom meets every row
    stale = flt.filter(x, u_nom, time=1.31)
    assert stale.status.tolist() == ["stale"] * 3
    stop = stop_command(np.array(bounds[0]), np.array(bounds[1]), 2)
    np.testing.assert_array_equal(stale.u, np.tile(stop, (3, 1)))
    assert "max_message_age = 0.3 s" in stale.detail
    flt.communicate(x, 2.0)  # a new message makes them fresh again
    assert "stale" not in flt.filter(x, u_nom, time=2.1).status.tolist()
    unlimited = MultiRobotFilter(3, dynamics="single_integrator", mode="decentralized",
                                 max_message_age=None)  # fmt: skip
    unlimited.communicate(x, 0.0)
    assert "stale" not in unlimited.filter(x, u_nom, time=1e6).status.tolist()
    # Centralized robots see the current states: a time is checked, never stale.
    central = MultiRobotFilter(3, dynamics="single_integrator", max_message_age=0.3)
    assert "stale" not in central.filter(x, u_nom, time=50.0).status.tolist()


def test_stale_robots_stop_with_scans_and_obstacles() -> None:
    """A stale robot stops even when its QP would move it, and a blind one stays blind."""
    geometry = ScanGeometry(-math.pi, 2 * math.pi / 90, 0.05, 3.5)
    ranges = np.full((2, 90), 0.3)
    ranges[1] = math.nan
    flt = _filter(2, "unicycle", "decentralized")
    x = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    flt.communicate(flt.points_of(x), 0.0)
    u_nom = np.array([[0.2, 0.0], [0.2, 0.0]])
    assert flt.max_message_age == 0.5  # DEFAULT_MAX_MESSAGE_AGE
    moving = flt.filter(x, u_nom, scans=ranges, geometry=geometry, time=0.5)
    assert moving.status.tolist() == ["optimal", "blind"]
    result = flt.filter(x, u_nom, scans=ranges, geometry=geometry, time=0.6)
    assert result.status.tolist() == ["stale", "stale"]
    assert result.u.tolist() == [[0.0, 0.0], [0.0, 0.0]]


@pytest.mark.parametrize(
    ("age", "match"),
    [(0.0, "positive"), (-1.0, "positive"), (math.inf, "finite"), (True, "real number"),
     ("1", "real number")],
)  # fmt: skip
def test_bad_message_ages_raise(age: object, match: str) -> None:
    with pytest.raises(InvalidParameterError, match=match):
        MultiRobotFilter(2, mode="decentralized", max_message_age=age)  # type: ignore[arg-type]


def test_bad_filter_times_raise() -> None:
    """A time before any message, before the last message, or not a finite number is a typed
    error that says what to pass, never a command."""
    from hnbf import SwitchingError

    flt = MultiRobotFilter(2, dynamics="single_integrator", mode="decentralized")
    x, u = np.array([[0.0, 0.0], [1.0, 0.0]]), np.zeros((2, 2))
    with pytest.raises(SwitchingError, match=r"communicate\(positions, time\)"):
        flt.filter(x, u, time=0.0)
    flt.communicate(x, 1.0)
    with pytest.raises(InvalidParameterError, match="at or after the last message"):
        flt.filter(x, u, time=0.5)
    for bad in (math.nan, math.inf, "soon"):
        with pytest.raises(InvalidParameterError):
            flt.filter(x, u, time=bad)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError):
        MultiRobotFilter(2).filter(np.zeros((2, 3)), np.zeros((2, 2)), time=math.nan)


@pytest.mark.parametrize("mode", ["centralized", "decentralized"])
def test_many_unsettled_robots_go_through_the_batched_kernel(
    monkeypatch: pytest.MonkeyPatch, mode: Any
) -> None:
    """Beyond SMALL_BLOCK robots whose u_nom violates a row, their own QPs go through the
    batched planar kernel instead of one DAQP block: the same answers (the reference)."""
    from hnbf.robots.fleet import singles

    for small in (0, singles.SMALL_BLOCK):
        monkeypatch.setattr(singles, "SMALL_BLOCK", small)
        for seed in range(12):
            for dynamics in ("unicycle", "single_integrator"):
                x, u_nom, points = _scene(seed, 5, dynamics)
                result = _filter(5, dynamics, mode).filter(x, u_nom, points=points)
                expected = _reference(x, u_nom, points, dynamics, mode)
                np.testing.assert_allclose(result.u, expected, atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 40), st.integers(0, 60), st.integers(0, 2**31))
def test_the_connected_groups_are_those_of_scipy(n: int, pairs: int, seed: int) -> None:
    """_connected (the grown groups of the block decomposition) marks exactly the connected
    components of scipy.sparse.csgraph that hold a robot of the seed group."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from hnbf.robots.fleet import groups

    rng = np.random.default_rng(seed)
    pi, pj = rng.integers(0, n, pairs), rng.integers(0, n, pairs)
    seed_group = rng.random(n) < 0.2
    grown = groups._connected(seed_group, pi, pj)
    graph = coo_matrix((np.ones(pairs), (pi, pj)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    np.testing.assert_array_equal(grown, np.isin(labels, labels[seed_group]))
