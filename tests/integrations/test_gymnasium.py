"""hnbf.integrations.gymnasium: the wrapper, the LidarNav environment and their registration."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

gymnasium = pytest.importorskip(
    "gymnasium", reason="the Gymnasium integration needs gymnasium (the gym extra)"
)

from gymnasium import spaces  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402

import hnbf  # noqa: E402
from hnbf.apps.sim.random_scenarios import RandomScenarioConfig  # noqa: E402
from hnbf.core.systems import SingleIntegrator  # noqa: E402
from hnbf.errors import DimensionError, InvalidParameterError, ScenarioError  # noqa: E402
from hnbf.integrations import gymnasium as hg  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ROOT / "examples" / "scenarios"

#: What check_env may say about these environments: advice, not failures. The action Box is
#: in physical units ((v [m/s], ω [rad/s]) of a TurtleBot3), not normalised to [−1, 1].
ADVICE = (
    "we recommend using a symmetric and normalized space",
    "Not able to test alternative render modes",
    "is different from the unwrapped version",
)


def _checked(env: Any) -> None:
    """check_env(env) raises nothing and warns only the advice above."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)
    unexpected = [str(w.message) for w in caught if not any(a in str(w.message) for a in ADVICE)]
    assert not unexpected


# ---------------------------------------------------------------------- a plain Gymnasium env
DISKS = ((0.0, -0.2, 0.5), (1.2, 0.5, 0.3))  # (c_x [m], c_y [m], radius [m])
GOAL = np.array([2.0, 0.0])


class PointMass(gymnasium.Env[np.ndarray, np.ndarray]):
    """ẋ = u in the plane with disks to avoid, written as any Gymnasium user would."""

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012
    dt = 0.05

    def __init__(self) -> None:
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float64)
        self.observation_space = spaces.Box(-10.0, 10.0, shape=(2,), dtype=np.float64)
        self.x = np.array([-2.0, 0.0])
        self.steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self.x = np.array([-2.0, self.np_random.uniform(-0.1, 0.1)])
        self.steps = 0
        return self.x.copy(), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        u = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.x = self.x + self.dt * u
        self.steps += 1
        distance = float(np.linalg.norm(GOAL - self.x))
        return self.x.copy(), -distance, distance < 0.05, self.steps >= 200, {}


ROUNDING = 1e-12
"""h on the boundary, computed in floating point, is 0 within this [m²]."""


def true_h(x: np.ndarray) -> float:
    """min_i ‖x − c_i‖² − r_i² [m²]: < 0 inside a disk."""
    return min(float((x[0] - cx) ** 2 + (x[1] - cy) ** 2 - r * r) for cx, cy, r in DISKS)


def point_mass_filter(bounds: tuple[Any, Any] | None) -> hnbf.SafetyFilter:
    barrier = hnbf.all_of([hnbf.DiskBarrier((cx, cy), r) for cx, cy, r in DISKS])
    return hnbf.SafetyFilter(
        SingleIntegrator(2),
        barrier,
        alpha=5.0,
        eps=0.5,
        input_bounds=bounds,
        control_period=PointMass.dt,  # h ≥ 0 over each held step, not only at the samples
    )


def _state(env: Any) -> np.ndarray:
    return np.asarray(env.unwrapped.x)


def safe_point_mass() -> hg.SafetyFilterWrapper:
    return hg.SafetyFilterWrapper(PointMass(), point_mass_filter, state=_state)


def to_goal(x: np.ndarray) -> np.ndarray:
    """Straight at the goal, through the disk at the origin."""
    return np.clip(2.0 * (GOAL - x), -1.0, 1.0)


def test_point_mass_closed_loop_never_has_negative_h() -> None:
    env = safe_point_mass()
    _checked(env)
    reached = 0
    for seed in range(5):
        x, _ = env.reset(seed=seed)
        assert true_h(x) >= 0.0
        done = False
        while not done:
            x, _, terminated, truncated, info = env.step(to_goal(x))
            done = terminated or truncated
            assert info["hnbf"]["h"] >= -ROUNDING, info["hnbf"]
            assert true_h(x) >= -ROUNDING, (seed, x)
            assert env.action_space.contains(info["hnbf"]["action"])
        reached += int(terminated)
    assert env.total_statistics.interventions > 0  # the goal is behind the disk
    assert env.total_statistics.min_h >= -ROUNDING
    assert reached == 5  # and the filtered policy still gets there


def test_the_unfiltered_point_mass_goes_through_the_disk() -> None:
    env = PointMass()
    x, _ = env.reset(seed=0)
    worst = math.inf
    for _ in range(200):
        x, *_ = env.step(to_goal(x))
        worst = min(worst, true_h(x))
    assert worst < 0.0  # what the filter prevents above


def test_the_factory_gets_the_box_bounds() -> None:
    env = safe_point_mass()
    assert isinstance(env.safety_filter, hnbf.SafetyFilter)
    np.testing.assert_array_equal(env.safety_filter.lower, [-1.0, -1.0])
    np.testing.assert_array_equal(env.safety_filter.upper, [1.0, 1.0])


def test_statistics_per_episode_and_in_total() -> None:
    env = safe_point_mass()
    x, _ = env.reset(seed=0)
    for _ in range(3):
        x, *_ = env.step(to_goal(x))
    assert env.episode_statistics.steps == 3
    x, _ = env.reset(seed=1)
    assert env.episode_statistics.steps == 0
    env.step(to_goal(x))
    assert env.episode_statistics.steps == 1
    assert env.total_statistics.steps == 4
    assert env.total_statistics.episodes == 2
    assert sum(env.total_statistics.statuses.values()) == 4


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_action_is_a_filtered_stop(bad: float) -> None:
    env = safe_point_mass()
    x, _ = env.reset(seed=0)
    x_next, _, _, _, info = env.step(np.array([bad, 0.5]))
    report = info["hnbf"]
    assert report["status"] == "invalid_action"
    assert report["modified"] is True
    np.testing.assert_array_equal(report["action"], [0.0, 0.0])  # the stop, safe here
    np.testing.assert_array_equal(x_next, x)
    assert not np.isfinite(report["nominal_action"][0])  # reported as the policy gave it
    assert env.episode_statistics.statuses["invalid_action"] == 1
    assert env.episode_statistics.interventions == 1


def test_a_non_finite_action_on_the_lidar_env_is_a_stop() -> None:
    env = hg.make_safe_env(max_steps=5)
    env.reset(seed=3)
    pose = env.unwrapped.pose.copy()
    _, _, _, _, info = env.step(np.array([math.nan, math.nan], dtype=np.float32))
    assert info["hnbf"]["status"] == "invalid_action"
    np.testing.assert_array_equal(info["hnbf"]["action"], [0.0, 0.0])
    np.testing.assert_allclose(env.unwrapped.pose, pose)


def test_the_unwrapped_env_refuses_a_non_finite_action() -> None:
    env = hg.LidarNavEnv(max_steps=5)
    env.reset(seed=0)
    with pytest.raises(InvalidParameterError, match="SafetyFilterWrapper"):
        env.step(np.array([math.nan, 0.0], dtype=np.float32))
    with pytest.raises(DimensionError, match="expected"):
        env.step(np.zeros(3, dtype=np.float32))


def test_a_missing_or_non_finite_input_is_an_unfiltered_stop() -> None:
    env = hg.SafetyFilterWrapper(
        PointMass(), point_mass_filter, state=lambda e: np.array([math.nan, 0.0])
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 0.0]))
    assert info["hnbf"]["status"] == "invalid_input"
    assert math.isnan(info["hnbf"]["h"])
    np.testing.assert_array_equal(info["hnbf"]["action"], [0.0, 0.0])

    lidar = hg.make_safe_env(max_steps=5).safety_filter
    # A sensor that delivered nothing.
    blind = hg.SafetyFilterWrapper(hg.LidarNavEnv(max_steps=5), lidar, obstacles=lambda e: None)
    blind.reset(seed=0)
    _, _, _, _, info = blind.step(np.array([0.22, 0.0], dtype=np.float32))
    assert info["hnbf"]["status"] == "invalid_input"
    np.testing.assert_array_equal(info["hnbf"]["action"], [0.0, 0.0])


def test_a_wrongly_shaped_action_raises() -> None:
    env = safe_point_mass()
    env.reset(seed=0)
    with pytest.raises(DimensionError, match=r"expected the action space's \(2,\)"):
        env.step(np.zeros(3))
    with pytest.raises(InvalidParameterError, match="numeric"):
        env.step("forward")


def test_filter_bounds_wider_than_the_box_are_refused() -> None:
    with pytest.raises(InvalidParameterError, match="wider than the action space"):
        hg.SafetyFilterWrapper(
            PointMass(), point_mass_filter(([-2.0, -1.0], [2.0, 1.0])), state=_state
        )


def test_a_filter_without_bounds_is_refused() -> None:
    flt = hnbf.SafetyFilter(SingleIntegrator(2), hnbf.DiskBarrier((0.0, 0.0), 0.5), alpha=5.0)
    with pytest.raises(InvalidParameterError, match="box_bounds"):
        hg.SafetyFilterWrapper(PointMass(), flt, state=_state)


def test_narrower_filter_bounds_are_accepted() -> None:
    env = hg.SafetyFilterWrapper(
        PointMass(), point_mass_filter(([-0.5, -0.5], [0.5, 0.5])), state=_state
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([1.0, 1.0]))
    # The QP's bounds, to the solver's rounding (DAQP without numba lands a unit in the last
    # place over them, inside the acceptance tolerance).
    np.testing.assert_allclose(info["hnbf"]["action"], [0.5, 0.5], rtol=0.0, atol=1e-12)
    assert info["hnbf"]["modified"] is True


def test_box_mismatches_are_typed_errors() -> None:
    three = PointMass()
    three.action_space = spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float64)
    with pytest.raises(DimensionError, match=r"expected \(2,\)"):
        hg.SafetyFilterWrapper(three, point_mass_filter, state=_state)
    discrete = PointMass()
    discrete.action_space = spaces.Discrete(4)  # type: ignore[assignment]
    with pytest.raises(InvalidParameterError, match="Box"):
        hg.SafetyFilterWrapper(discrete, point_mass_filter, state=_state)


def test_missing_functions_and_bad_stops_are_refused() -> None:
    with pytest.raises(InvalidParameterError, match="state"):
        hg.SafetyFilterWrapper(PointMass(), point_mass_filter)
    lidar = hg.make_safe_env(max_steps=5).safety_filter
    with pytest.raises(InvalidParameterError, match="obstacles"):
        hg.SafetyFilterWrapper(hg.LidarNavEnv(max_steps=5), lidar, state=lambda e: e.pose)
    with pytest.raises(InvalidParameterError, match="outside the action space"):
        hg.SafetyFilterWrapper(PointMass(), point_mass_filter, state=_state, stop=[2.0, 0.0])
    with pytest.raises(InvalidParameterError, match="factory"):
        hg.SafetyFilterWrapper(PointMass(), 3.0, state=_state)  # type: ignore[arg-type]


# ---------------------------------------------------------------------- the LidarNav env
def test_check_env_passes_on_the_env_and_the_wrapped_env() -> None:
    _checked(hg.LidarNavEnv(max_steps=20))
    _checked(hg.make_safe_env(max_steps=20))


def test_the_ids_are_registered_on_import() -> None:
    assert hg.ENV_ID in gymnasium.registry
    env = gymnasium.make(hg.ENV_ID, max_steps=10)
    assert isinstance(env.unwrapped, hg.LidarNavEnv)
    _checked(env)
    safe = gymnasium.make(hg.SAFE_ENV_ID, max_steps=10)
    safe.reset(seed=0)
    _, _, _, _, info = safe.step(safe.action_space.sample())
    assert "hnbf" in info


def test_observation_and_spaces() -> None:
    env = hg.LidarNavEnv(max_steps=10)
    observation, info = env.reset(seed=4)
    assert observation.dtype == np.float32
    assert observation.shape == (362,)  # 360 ranges and the goal (x, y) in the robot frame
    assert env.observation_space.contains(observation)
    assert np.isfinite(observation).all()
    np.testing.assert_allclose(env.action_space.high, [0.22, 2.84], rtol=1e-6)
    x, y, theta = env.pose
    gx, gy = env.goal
    local = (math.cos(theta) * (gx - x) + math.sin(theta) * (gy - y),)
    assert observation[-2] == pytest.approx(local[0], abs=1e-5)
    assert info["distance_to_goal"] == pytest.approx(math.hypot(gx - x, gy - y))
    assert info["clearance"] > 0.0


def test_a_scenario_file_is_a_fixed_world() -> None:
    env = hg.LidarNavEnv(SCENARIOS / "paper.toml", max_steps=5)
    first, _ = env.reset(seed=0)
    second, _ = env.reset(seed=1)
    np.testing.assert_array_equal(first, second)  # the same start, world and goal
    np.testing.assert_allclose(env.goal, env.scenario.controller.waypoints[-1])
    assert env.scenario.control_period == pytest.approx(env.dt)
    with pytest.raises(ScenarioError, match="moving obstacle"):
        hg.LidarNavEnv(SCENARIOS / "moving_crossing.toml")


def test_random_robot_parameters_are_refused() -> None:
    with pytest.raises(InvalidParameterError, match=r"config\.robot_radius"):
        hg.LidarNavEnv(config=RandomScenarioConfig(robot_radius=(0.05, 0.15)))


def test_goal_seeking_reaches_the_goal_in_free_space() -> None:
    config = hg.DEFAULT_NAV_CONFIG.replace(obstacle_count=(0, 0))
    env = hg.LidarNavEnv(config=config, max_steps=400)
    observation, _ = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        gx, gy = observation[-2:]
        bearing = math.atan2(gy, gx)
        action = np.array([0.22 * max(math.cos(bearing), 0.0), 2.0 * bearing], dtype=np.float32)
        observation, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        done = terminated or truncated
    assert info["reached_goal"]
    assert terminated
    start = env.scenario.robot.start
    progress = math.hypot(env.goal[0] - start[0], env.goal[1] - start[1]) - env.goal_tolerance
    assert total == pytest.approx(10.0 * progress, abs=0.1)  # progress_reward = 10 /m


def held_random_episode(env: Any, seed: int) -> tuple[bool, float]:
    """A random policy: uniform actions, each held for 5–20 steps (0.5–2 s).

    Independent actions at every step (``action_space.sample()``) average out to a random
    walk that barely leaves the start (no collision in 30 episodes of 20 s), so they would
    not test the filter.
    """
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    low, high = env.action_space.low, env.action_space.high
    done, left, worst = False, 0, math.inf
    action = np.zeros(2, dtype=np.float32)
    while not done:
        if left == 0:
            action = rng.uniform(low, high).astype(np.float32)
            left = int(rng.integers(5, 21))
        left -= 1
        _, _, terminated, truncated, info = env.step(action)
        worst = min(worst, info["clearance"])
        done = terminated or truncated
    return bool(info["collided"]), worst


def test_random_policy_never_collides_when_wrapped() -> None:
    # 20 seeded episodes of 20 s (the example runs 100): about 4 s for both envs on one core.
    seeds = range(20)
    raw = hg.LidarNavEnv(max_steps=200)
    safe = hg.make_safe_env(max_steps=200)
    unwrapped = [held_random_episode(raw, seed) for seed in seeds]
    wrapped = [held_random_episode(safe, seed) for seed in seeds]
    collisions_unwrapped = sum(c for c, _ in unwrapped)
    collisions_wrapped = sum(c for c, _ in wrapped)
    print(f"collisions: unwrapped {collisions_unwrapped}/20, wrapped {collisions_wrapped}/20")
    assert collisions_unwrapped > 0  # the same worlds and actions hit obstacles unfiltered
    assert collisions_wrapped == 0
    assert min(w for _, w in wrapped) >= 0.0
    assert safe.total_statistics.min_h >= 0.0
    assert safe.total_statistics.interventions > 0


def test_sync_vector_env_runs_the_wrapped_env() -> None:
    vector = gymnasium.vector.SyncVectorEnv([lambda: hg.make_safe_env(max_steps=5)] * 2)
    observations, _ = vector.reset(seed=0)
    assert observations.shape == (2, 362)
    for _ in range(7):  # past the end of an episode: autoreset
        _, rewards, _, _, infos = vector.step(vector.action_space.sample())
    assert rewards.shape == (2,)
    assert "hnbf" in infos
    vector.close()
