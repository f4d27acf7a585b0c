"""The unicycle's near-identity diffeomorphism (Sec. IV-A, eq. (12))."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import hnbf
from hnbf import DimensionError, InvalidParameterError, NearIdentityDiffeomorphism
from hnbf.core.barriers import MappedBarrier, OffsetPointMap, PositionMap
from hnbf.core.systems import Unicycle
from hnbf.robots.unicycle import rotation

offsets = st.floats(1e-3, 1.0)
angles = st.floats(-10.0, 10.0, allow_nan=False)
speeds = st.floats(-5.0, 5.0, allow_nan=False)


def test_lazy_export() -> None:
    assert hnbf.NearIdentityDiffeomorphism is NearIdentityDiffeomorphism


@given(offsets)
def test_l_matrix_and_its_inverse(offset: float) -> None:
    nid = NearIdentityDiffeomorphism(offset)
    np.testing.assert_array_equal(nid.L, np.diag([1.0, 1.0 / offset]))
    np.testing.assert_array_equal(nid.L_inv, np.diag([1.0, offset]))
    np.testing.assert_allclose(nid.L @ nid.L_inv, np.eye(2), rtol=1e-15)
    assert nid.offset == offset
    with pytest.raises(ValueError, match="read-only"):
        nid.L[0, 0] = 2.0


@given(offsets, speeds, speeds, angles)
def test_to_unicycle_inverts_to_point_velocity(
    offset: float, v: float, omega: float, theta: float
) -> None:
    nid = NearIdentityDiffeomorphism(offset)
    p_dot = nid.to_point_velocity([v, omega], theta)
    back = nid.to_unicycle(p_dot, theta)
    np.testing.assert_allclose(back, (v, omega), atol=1e-12 * (1.0 + abs(v) + abs(omega)) / offset)
    # ṗ = R(θ) L⁻¹ u and u = L R(−θ) ṗ, written with the matrices.
    np.testing.assert_allclose(p_dot, rotation(theta) @ nid.L_inv @ [v, omega], atol=1e-12)
    np.testing.assert_allclose(
        back, nid.L @ rotation(-theta) @ p_dot, atol=1e-12 * (1.0 + abs(omega)) / offset
    )


@given(angles, angles)
def test_rotation_is_a_group(a: float, b: float) -> None:
    R = rotation(a)
    np.testing.assert_allclose(R @ R.T, np.eye(2), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(rotation(a) @ rotation(b), rotation(a + b), atol=1e-12)
    np.testing.assert_allclose(rotation(a) @ [1.0, 0.0], [math.cos(a), math.sin(a)])


@given(offsets, st.floats(-5, 5), st.floats(-5, 5), angles)
def test_point_is_s_plus_l_rotated_e1(offset: float, x: float, y: float, theta: float) -> None:
    nid = NearIdentityDiffeomorphism(offset)
    state = np.array([x, y, theta])
    expected = np.array([x, y]) + offset * rotation(theta) @ [1.0, 0.0]
    np.testing.assert_allclose(nid.point(state), expected, atol=1e-14)
    np.testing.assert_array_equal(nid.position(state), nid.point(state))
    np.testing.assert_allclose(nid.point(state), OffsetPointMap(offset).position(state))


@given(offsets, angles, st.integers(0, 2**32 - 1))
def test_jacobian_matches_finite_differences(offset: float, theta: float, seed: int) -> None:
    nid = NearIdentityDiffeomorphism(offset)
    state = np.array([*np.random.default_rng(seed).uniform(-2, 2, 2), theta])
    step = 1e-6
    numeric = np.column_stack(
        [
            (nid.point(state + step * e) - nid.point(state - step * e)) / (2 * step)
            for e in np.eye(3)
        ]
    )
    np.testing.assert_allclose(nid.jacobian(state), numeric, atol=1e-8)


@given(offsets, angles, speeds, speeds)
def test_jacobian_times_g_is_rotation_times_l_inverse(
    offset: float, theta: float, v: float, omega: float
) -> None:
    # (∂p/∂x) g(x) u = ṗ: the NID turns the unicycle into a single integrator for p.
    nid = NearIdentityDiffeomorphism(offset)
    state = np.array([0.3, -0.2, theta])
    gain = nid.jacobian(state) @ Unicycle().g(state)
    np.testing.assert_allclose(gain, rotation(theta) @ nid.L_inv, atol=1e-14)
    np.testing.assert_allclose(
        gain @ [v, omega], nid.to_point_velocity([v, omega], theta), atol=1e-12
    )


def test_point_velocity_matches_the_unicycle_flow() -> None:
    # d/dt p(x(t)) along ẋ = (v cos θ, v sin θ, ω), by a central difference in time.
    nid = NearIdentityDiffeomorphism(0.07)
    state, u = np.array([1.0, 2.0, 0.4]), np.array([0.3, -1.1])

    def flow(t: float) -> np.ndarray:
        theta = state[2] + u[1] * t
        # exact arc for constant (v, ω)
        x = state[0] + u[0] / u[1] * (math.sin(theta) - math.sin(state[2]))
        y = state[1] - u[0] / u[1] * (math.cos(theta) - math.cos(state[2]))
        return np.array([x, y, theta])

    dt = 1e-6
    numeric = (nid.point(flow(dt)) - nid.point(flow(-dt))) / (2 * dt)
    np.testing.assert_allclose(nid.to_point_velocity(u, state[2]), numeric, atol=1e-8)


def test_is_a_position_map_for_mapped_barrier() -> None:
    nid = NearIdentityDiffeomorphism(0.05)
    assert isinstance(nid, PositionMap)
    assert (nid.state_dim, nid.output_dim) == (3, 2)
    points = np.array([[0.5, 0.1], [0.4, -0.3], [2.0, 2.0]])
    ours = MappedBarrier(hnbf.PointSetBarrier(points, 0.2), nid)
    theirs = MappedBarrier(hnbf.PointSetBarrier(points, 0.2), OffsetPointMap(0.05))
    state = np.array([0.1, 0.0, 0.3])
    assert ours.value(state) == pytest.approx(theirs.value(state), abs=1e-15)
    a, b = ours.almost_active(state, eps=0.5), theirs.almost_active(state, eps=0.5)
    np.testing.assert_allclose(a.gradients, b.gradients, atol=1e-15)
    assert a.leaves == b.leaves


def test_equality_hash_repr() -> None:
    a, b = NearIdentityDiffeomorphism(0.05), NearIdentityDiffeomorphism(0.05)
    assert a == b
    assert hash(a) == hash(b)
    assert a != NearIdentityDiffeomorphism(0.06)
    assert a != OffsetPointMap(0.05)
    assert repr(a) == "NearIdentityDiffeomorphism(offset=0.05)"


@pytest.mark.parametrize("offset", [0.0, -0.05, math.nan, math.inf, -math.inf, "0.05", True, None])
def test_bad_offset_raises(offset: object) -> None:
    with pytest.raises(InvalidParameterError, match="offset"):
        NearIdentityDiffeomorphism(offset)  # type: ignore[arg-type]


def test_bad_inputs_raise() -> None:
    nid = NearIdentityDiffeomorphism(0.05)
    with pytest.raises(DimensionError):
        nid.to_unicycle([1.0, 2.0, 3.0], 0.0)
    with pytest.raises(DimensionError):
        nid.to_point_velocity([1.0], 0.0)
    with pytest.raises(InvalidParameterError):
        nid.to_unicycle([math.nan, 0.0], 0.0)
    with pytest.raises(InvalidParameterError, match="theta"):
        nid.to_unicycle([0.1, 0.0], math.inf)
    with pytest.raises(DimensionError):
        nid.point([0.0, 0.0])
    with pytest.raises(InvalidParameterError):
        nid.jacobian([0.0, 0.0, math.nan])
    with pytest.raises(InvalidParameterError, match="theta"):
        rotation(math.nan)
