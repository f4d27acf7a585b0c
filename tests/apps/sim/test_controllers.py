"""WaypointController: the proportional NID waypoint follower of Sec. V."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hnbf.apps.sim.controllers import WaypointController, saturate_unicycle
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

finite = st.floats(-5.0, 5.0, allow_nan=False)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


@given(x=finite, y=finite, theta=angles, zx=finite, zy=finite)
def test_point_velocity_is_proportional_to_the_error(
    x: float, y: float, theta: float, zx: float, zy: float
) -> None:
    """Unsaturated, the commanded u makes ṗ = R(θ) L⁻¹ u equal −k (p − z)."""
    l = 0.05
    controller = WaypointController(
        [[zx, zy], [zx + 10.0, zy]], gain=0.7, threshold=1e-3, nid_offset=l
    )
    state = np.array([x, y, theta])
    p = NearIdentityDiffeomorphism(l).point(state)
    if np.hypot(*(p - [zx, zy])) <= 1e-3:
        return
    u = controller(state, 0.0)
    p_dot = NearIdentityDiffeomorphism(l).to_point_velocity(u, theta)
    np.testing.assert_allclose(p_dot, -0.7 * (p - [zx, zy]), atol=1e-9)


@given(
    v=st.floats(-10, 10, allow_nan=False),
    w=st.floats(-50, 50, allow_nan=False),
    theta=angles,
)
def test_saturation_scales_without_bending_the_point_velocity(
    v: float, w: float, theta: float
) -> None:
    u = np.array([v, w])
    out = saturate_unicycle(u, 0.22, 2.84)
    assert abs(out[0]) <= 0.22 + 1e-12
    assert abs(out[1]) <= 2.84 + 1e-12
    nid = NearIdentityDiffeomorphism(0.05)
    before, after = nid.to_point_velocity(u, theta), nid.to_point_velocity(out, theta)
    # same direction: the 2-D cross product vanishes and the dot product is ≥ 0
    assert abs(before[0] * after[1] - before[1] * after[0]) <= 1e-9 * (1 + np.dot(before, before))
    assert np.dot(before, after) >= 0.0
    if abs(v) <= 0.22 and abs(w) <= 2.84:
        np.testing.assert_array_equal(out, u)


def test_visits_every_waypoint_in_order_then_stops() -> None:
    waypoints = [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
    controller = WaypointController(
        waypoints, gain=1.0, threshold=0.1, nid_offset=0.05, max_speed=0.22, max_turn_rate=2.84
    )
    state = np.array([0.0, 0.0, 0.0])
    visited: list[int] = []
    dt = 0.01
    for step in range(6000):
        u = controller(state, step * dt)
        assert abs(u[0]) <= 0.22 + 1e-12
        assert abs(u[1]) <= 2.84 + 1e-12
        if controller.reached and (not visited or visited[-1] != controller.reached):
            visited.append(controller.reached)
            p = controller.output_point(state)
            assert np.hypot(*(p - waypoints[controller.reached - 1])) <= 0.1
        if controller.done:
            break
        state = integrate_unicycle(state, u, dt)
    assert visited == [1, 2, 3]
    assert controller.done
    assert controller.target is None
    np.testing.assert_array_equal(controller(state, 60.0), [0.0, 0.0])
    assert len(controller.switch_times) == 3
    assert controller.switch_times == sorted(controller.switch_times)


def test_loop_restarts_at_the_first_waypoint() -> None:
    controller = WaypointController([[0.0, 0.0], [1.0, 0.0]], threshold=0.2, loop=True)
    at_first = np.array([-0.05, 0.0, 0.0])  # p = (0, 0)
    at_second = np.array([0.95, 0.0, 0.0])  # p = (1, 0)
    controller(at_first, 0.0)
    controller(at_second, 1.0)
    assert controller.reached == 2
    assert not controller.done
    np.testing.assert_array_equal(controller.target, [0.0, 0.0])
    controller.reset()
    assert controller.reached == 0


def test_switches_at_most_once_per_call() -> None:
    """Two waypoints within the threshold of p are still counted one per call."""
    controller = WaypointController([[0.05, 0.0], [0.06, 0.0], [3.0, 0.0]], threshold=0.1)
    state = np.zeros(3)
    controller(state, 0.0)
    assert controller.reached == 1
    controller(state, 0.01)
    assert controller.reached == 2


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"waypoints": []}, DimensionError),
        ({"waypoints": [[0.0, 0.0, 0.0]]}, DimensionError),
        ({"waypoints": [[math.nan, 0.0]]}, InvalidParameterError),
        ({"waypoints": [[1.0, 0.0]], "gain": 0.0}, InvalidParameterError),
        ({"waypoints": [[1.0, 0.0]], "threshold": -1.0}, InvalidParameterError),
        ({"waypoints": [[1.0, 0.0]], "nid_offset": 0.0}, InvalidParameterError),
        ({"waypoints": [[1.0, 0.0]], "max_speed": math.inf}, InvalidParameterError),
    ],
)
def test_rejects_bad_parameters(kwargs: dict[str, object], error: type[Exception]) -> None:
    with pytest.raises(error):
        WaypointController(**kwargs)  # type: ignore[arg-type]
