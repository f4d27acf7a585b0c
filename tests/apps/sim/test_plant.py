"""Tests of hnbf.apps.sim.plant: exact zero-order-hold integration of the unicycle (12)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from hnbf.apps.sim.plant import compose_pose, integrate_unicycle, relative_pose
from hnbf.errors import DimensionError, InvalidParameterError

poses = st.tuples(
    st.floats(-10.0, 10.0), st.floats(-10.0, 10.0), st.floats(-2 * math.pi, 2 * math.pi)
)
inputs = st.tuples(st.floats(-1.0, 1.0), st.floats(-5.0, 5.0))
steps = st.floats(0.0, 2.0)


def textbook_arc(state: np.ndarray, v: float, omega: float, dt: float) -> np.ndarray:
    """x + (v/ω)(sin θ' − sin θ), y − (v/ω)(cos θ' − cos θ), θ' = θ + ω dt (ω ≠ 0)."""
    x, y, theta = state
    end = theta + omega * dt
    return np.array(
        [x + v / omega * (math.sin(end) - math.sin(theta)),
         y - v / omega * (math.cos(end) - math.cos(theta)),
         end]
    )  # fmt: skip


def unicycle_rhs(_: float, s: np.ndarray, v: float, omega: float) -> list[float]:
    return [v * math.cos(s[2]), v * math.sin(s[2]), omega]


@pytest.mark.parametrize(
    ("v", "omega", "dt"), [(0.5, 1.0, 0.3), (-0.2, -2.0, 1.0), (1.0, 0.5, 7.0)]
)
def test_matches_closed_form_arc(v: float, omega: float, dt: float) -> None:
    state = np.array([1.0, -2.0, 0.4])
    got = integrate_unicycle(state, (v, omega), dt)
    np.testing.assert_allclose(got, textbook_arc(state, v, omega, dt), atol=1e-13)


def test_full_circle_returns_home() -> None:
    omega = 2.0
    got = integrate_unicycle((1.0, 2.0, 0.3), (0.7, omega), 2 * math.pi / omega)
    np.testing.assert_allclose(got, [1.0, 2.0, 0.3 + 2 * math.pi], atol=1e-14)


def test_straight_line_and_turn_in_place() -> None:
    np.testing.assert_allclose(
        integrate_unicycle((0.0, 0.0, math.pi / 2), (2.0, 0.0), 0.5), [0.0, 1.0, math.pi / 2],
        atol=1e-15,
    )  # fmt: skip
    np.testing.assert_array_equal(integrate_unicycle((1.0, 2.0, 3.0), (0.0, 4.0), 0.5), [1, 2, 5])
    np.testing.assert_array_equal(integrate_unicycle((1.0, 2.0, 3.0), (0.7, 4.0), 0.0), [1, 2, 3])


@settings(deadline=None, max_examples=60)
@given(poses, inputs, steps)
def test_two_half_steps_equal_one_step(
    pose: tuple[float, float, float], u: tuple[float, float], dt: float
) -> None:
    full = integrate_unicycle(pose, u, dt)
    halves = integrate_unicycle(integrate_unicycle(pose, u, dt / 2), u, dt / 2)
    np.testing.assert_allclose(halves, full, rtol=0.0, atol=1e-12)


@settings(deadline=None, max_examples=25)
@given(poses, inputs, st.floats(0.01, 1.0))
def test_matches_fine_rk45(
    pose: tuple[float, float, float], u: tuple[float, float], dt: float
) -> None:
    solution = solve_ivp(
        unicycle_rhs, (0.0, dt), list(pose), method="RK45", rtol=1e-12, atol=1e-12, args=u
    )
    assert solution.success
    np.testing.assert_allclose(integrate_unicycle(pose, u, dt), solution.y[:, -1], atol=1e-9)


def test_omega_to_zero_is_continuous() -> None:
    state = np.array([0.3, -0.1, 1.1])
    v, dt = 0.8, 0.5
    straight = integrate_unicycle(state, (v, 0.0), dt)
    for omega in [1e-12, -1e-10, 1e-8, 1e-6, 1e-4, 1e-3]:
        turning = integrate_unicycle(state, (v, omega), dt)
        # Leaving the straight line costs a lateral offset of v ω dt²/2 to first order.
        assert np.max(np.abs(turning - straight)) <= abs(omega) * (v * dt * dt / 2 + dt) * 1.01
    # Both sides of the series threshold |ω dt/2| = 1e-4 agree to rounding.
    below = integrate_unicycle(state, (v, 2e-4 / dt * (1 - 1e-9)), dt)
    above = integrate_unicycle(state, (v, 2e-4 / dt * (1 + 1e-9)), dt)
    np.testing.assert_allclose(below, above, atol=1e-15)
    # Near ω = 0 the result keeps full precision, where (v/ω)(sin θ' − sin θ) would cancel.
    omega = 1e-7
    expected_y = state[1] + v * dt * math.sin(state[2] + omega * dt / 2)
    assert integrate_unicycle(state, (v, omega), dt)[1] == pytest.approx(expected_y, abs=1e-15)


def test_batches_broadcast() -> None:
    rng = np.random.default_rng(0)
    states = rng.normal(size=(5, 3))
    controls = rng.normal(size=(5, 2))
    batch = integrate_unicycle(states, controls, 0.1)
    assert batch.shape == (5, 3)
    for k in range(5):
        np.testing.assert_array_equal(batch[k], integrate_unicycle(states[k], controls[k], 0.1))
    shared = integrate_unicycle(states, (0.5, 0.2), 0.1)
    assert shared.shape == (5, 3)
    np.testing.assert_array_equal(shared[2], integrate_unicycle(states[2], (0.5, 0.2), 0.1))


@pytest.mark.parametrize(
    ("state", "u", "dt", "error"),
    [
        ((0.0, 0.0), (0.0, 0.0), 0.1, DimensionError),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.1, DimensionError),
        (np.zeros((3, 3)), np.zeros((2, 2)), 0.1, DimensionError),
        ((0.0, 0.0, math.nan), (0.0, 0.0), 0.1, InvalidParameterError),
        ((0.0, 0.0, 0.0), (math.inf, 0.0), 0.1, InvalidParameterError),
        ((0.0, 0.0, 0.0), (0.0, 0.0), -0.1, InvalidParameterError),
        ((0.0, 0.0, 0.0), (0.0, 0.0), math.nan, InvalidParameterError),
        (("a", 0.0, 0.0), (0.0, 0.0), 0.1, InvalidParameterError),
    ],
)
def test_bad_inputs_raise(state: object, u: object, dt: float, error: type[Exception]) -> None:
    with pytest.raises(error):
        integrate_unicycle(state, u, dt)  # type: ignore[arg-type]


def test_relative_pose_known_values() -> None:
    # b is 1 m ahead and 1 m to the left of a robot at (1, 1) heading +y.
    got = relative_pose((1.0, 1.0, math.pi / 2), (0.0, 2.0, math.pi))
    np.testing.assert_allclose(got, [1.0, 1.0, math.pi / 2], atol=1e-15)
    assert relative_pose((0, 0, 3.0), (0, 0, -3.0))[2] == pytest.approx(2 * math.pi - 6.0)


@settings(deadline=None, max_examples=60)
@given(poses, poses)
def test_compose_inverts_relative(
    a: tuple[float, float, float], b: tuple[float, float, float]
) -> None:
    back = compose_pose(a, relative_pose(a, b))
    np.testing.assert_allclose(back[:2], b[:2], atol=1e-12)
    assert math.cos(back[2] - b[2]) == pytest.approx(1.0)
    assert -math.pi <= back[2] < math.pi


@settings(deadline=None, max_examples=40)
@given(poses, inputs, steps)
def test_zoh_step_is_frame_invariant(
    pose: tuple[float, float, float], u: tuple[float, float], dt: float
) -> None:
    # The displacement seen from the starting pose depends only on u and dt.
    moved = integrate_unicycle(pose, u, dt)
    reference = integrate_unicycle((0.0, 0.0, 0.0), u, dt)
    np.testing.assert_allclose(relative_pose(pose, moved)[:2], reference[:2], atol=1e-11)
