"""Random scenarios: the invariants every generated scenario keeps, and the controllers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from hnbf.apps.sim.random_scenarios import (
    CONTROLLER_KINDS,
    ChargeNearestObstacle,
    NumpySampler,
    ObstacleInjection,
    PiecewiseConstantInputs,
    RandomScenario,
    RandomScenarioConfig,
    Spin,
    generate_scenario,
    random_scenario,
    scenarios,
)
from hnbf.apps.sim.scenario import Scenario
from hnbf.apps.sim.simulate import simulate
from hnbf.apps.sim.world import Circle, Polygon, Segment, World
from hnbf.errors import InvalidParameterError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

CONFIG = RandomScenarioConfig(controllers=CONTROLLER_KINDS, duration=5.0, dt=(0.002, 0.01))


def check_invariants(case: RandomScenario, config: RandomScenarioConfig) -> None:
    scenario = case.scenario
    robot, filter_ = scenario.robot, scenario.filter
    r, l, d = robot.radius, robot.nid_offset, filter_.safe_distance
    assert d >= r + l  # Sec. IV-A
    assert config.margin[0] - 1e-12 <= d - r - l <= config.margin[1] + 1e-12
    assert config.eps[0] <= filter_.eps <= config.eps[1]
    assert config.gamma[0] * (1 - 1e-12) <= filter_.gamma <= config.gamma[1] * (1 + 1e-12)
    assert config.nid_offset[0] <= l <= config.nid_offset[1]
    assert config.dt[0] <= scenario.sim.dt <= config.dt[1]
    assert scenario.lidar.range_min < d - l  # every point within d of p is a valid beam
    assert case.controller in config.controllers
    world = scenario.world()
    # The start: ‖s − m‖ ≥ d + l, so p is d clear at every heading (h^1(p(τ_1)) ≥ 0).
    assert world.distance(robot.start[:2]) >= d + l + config.start_margin - 1e-9
    for waypoint in scenario.controller.waypoints:
        assert world.distance(waypoint) >= d + config.waypoint_margin - 1e-9
    walls = [o for o in scenario.obstacles if isinstance(o, Segment)]
    assert len(walls) == 4  # the arena; interior walls are solid rectangles
    interior = len(scenario.obstacles) - 4
    assert interior <= case.requested_obstacles <= config.obstacle_count[1]
    assert all(isinstance(o, (Circle, Polygon)) for o in scenario.obstacles[:interior])
    assert config.waypoint_count[0] <= len(scenario.controller.waypoints)


@settings(max_examples=40)
@given(case=scenarios(CONFIG))
def test_every_hypothesis_scenario_keeps_the_invariants(case: RandomScenario) -> None:
    check_invariants(case, CONFIG)


@pytest.mark.parametrize("seed", range(12))
def test_every_seeded_scenario_keeps_the_invariants(seed: int) -> None:
    check_invariants(random_scenario(seed, CONFIG), CONFIG)


def test_a_seed_gives_the_same_scenario_and_another_seed_another() -> None:
    first, again, other = random_scenario(7), random_scenario(7), random_scenario(8)
    assert first == again
    assert first.scenario != other.scenario
    assert first.parameters() == again.parameters()


def test_random_scenarios_are_valid_scenario_files() -> None:
    case = random_scenario(3)
    rebuilt = Scenario.from_dict(case.scenario.to_dict(), source="again")
    assert rebuilt == case.scenario


def test_generate_takes_any_sampler() -> None:
    case = generate_scenario(NumpySampler(np.random.default_rng(5)), CONFIG, source="mine")
    assert case == random_scenario(5, CONFIG)  # the same draws; the label is not compared
    assert case.scenario.source == "mine"
    check_invariants(case, CONFIG)
    assert case.parameters()["obstacles"] == len(case.scenario.obstacles) - 4


@pytest.mark.parametrize(
    "changes",
    [
        {"controllers": ("teleport",)},
        {"obstacle_kinds": ()},
        {"eps": (0.5, 0.1)},
        {"gamma": (0.0, 1.0)},
        {"obstacle_count": (5, 2)},
        {"waypoint_count": (0, 2)},
        {"dt": (0.01, 2.0), "duration": 1.0},
    ],
)
def test_bad_configurations_are_rejected(changes: dict[str, object]) -> None:
    with pytest.raises(InvalidParameterError, match="RandomScenarioConfig"):
        RandomScenarioConfig(**changes)  # type: ignore[arg-type]


def test_an_arena_too_small_for_the_start_is_rejected() -> None:
    with pytest.raises(InvalidParameterError, match="arena"):
        random_scenario(0, RandomScenarioConfig(arena=0.5))


# --------------------------------------------------------------------------- controllers
def test_charge_drives_p_at_full_speed_towards_the_nearest_obstacle() -> None:
    world = World([Circle((1.0, 0.5), 0.2)])
    charge = ChargeNearestObstacle(world, 0.05, 0.22, 2.84)
    nid = NearIdentityDiffeomorphism(0.05)
    for theta in np.linspace(-math.pi, math.pi, 9):
        state = np.array([0.0, 0.0, theta])
        u = charge(state, 0.0)
        assert max(abs(u[0]) / 0.22, abs(u[1]) / 2.84) == pytest.approx(1.0)
        p_dot = nid.to_point_velocity(u, theta)
        towards = np.array([1.0, 0.5]) - nid.point(state)
        cosine = p_dot @ towards / (np.linalg.norm(p_dot) * np.linalg.norm(towards))
        assert cosine == pytest.approx(1.0, abs=1e-6)
    assert np.array_equal(ChargeNearestObstacle(World(), 0.05, 0.22, 2.84)(state, 0.0), [0, 0])


def test_piecewise_constant_inputs_are_bounded_held_and_reproducible() -> None:
    inputs = PiecewiseConstantInputs(4, 0.22, 2.84, hold=(0.1, 0.5), duration=5.0)
    again = PiecewiseConstantInputs(4, 0.22, 2.84, hold=(0.1, 0.5), duration=5.0)
    state = np.zeros(3)
    times = np.linspace(0.0, 6.0, 601)
    values = np.array([inputs(state, t) for t in times])
    assert np.all(np.abs(values[:, 0]) <= 0.22)
    assert np.all(np.abs(values[:, 1]) <= 2.84)
    np.testing.assert_array_equal(values, [again(state, t) for t in times])
    gaps = np.diff(inputs.switch_times)
    assert np.all((gaps >= 0.1) & (gaps <= 0.5))
    middle = 0.5 * (inputs.switch_times[1] + inputs.switch_times[2])
    np.testing.assert_array_equal(inputs(state, inputs.switch_times[1]), inputs(state, middle))
    assert len(np.unique(values, axis=0)) > 5


def test_spin_is_constant() -> None:
    spin = Spin(0.05, -2.84)
    assert np.array_equal(spin(np.zeros(3), 0.0), spin(np.ones(3), 9.0))
    assert np.array_equal(spin(np.zeros(3), 0.0), [0.05, -2.84])


@pytest.mark.parametrize("kind", CONTROLLER_KINDS)
def test_each_controller_kind_runs_in_the_simulator(kind: str) -> None:
    config = RandomScenarioConfig(controllers=(kind,), duration=1.0)
    case = random_scenario(11, config)
    nominal = case.nominal()
    assert (nominal is None) == (kind == "waypoint")
    result = simulate(case.scenario, controller=nominal)
    assert result.steps > 1
    assert not result.collided


# --------------------------------------------------------------------------- injection
def test_an_injected_obstacle_appears_once_inside_d_and_clear_of_the_body() -> None:
    injection = ObstacleInjection(0.4, 0.05, 0.3, 0.1, nid_offset=0.05, robot_radius=0.105)
    state = np.array([1.0, 2.0, 0.7])
    assert injection(0.39, state) == ()
    (circle,) = injection(0.4, state)
    assert injection(0.5, state) == ()
    assert isinstance(circle, Circle)
    p = NearIdentityDiffeomorphism(0.05).point(state)
    assert World([circle]).distance(p) == pytest.approx(injection.placed_gap)
    assert World([circle]).distance(state[:2]) >= 0.105 + 0.01 - 1e-12


def test_the_gap_grows_until_the_body_is_clear() -> None:
    """Behind the robot p is l further from the obstacle than s: the gap must grow."""
    injection = ObstacleInjection(0.0, 0.0, math.pi, 0.1, nid_offset=0.05, robot_radius=0.105)
    (circle,) = injection(0.0, np.zeros(3))
    assert injection.placed_gap is not None
    assert injection.placed_gap > 0.05 + 0.105
    assert World([circle]).distance((0.0, 0.0)) >= 0.115 - 1e-12


@pytest.mark.filterwarnings("ignore:a scan has no return at all")  # an empty arena
def test_simulate_counts_the_injected_obstacle_as_an_inadmissible_jump() -> None:
    tables = {
        "robot": {"start": [0.0, 0.0, 0.0], "max_speed": 0.22, "max_turn_rate": 2.84},
        "controller": {"waypoints": [[3.0, 0.0]]},
        "lidar": {"range_min": 0.02},
        # the paper's continuous-time filter: γh³ barely moves the robot inside d
        "filter": {"control_period": "none"},
        "sim": {"duration": 1.0},
    }
    scenario = Scenario.from_dict(tables, source="open")
    clean = simulate(scenario, controller=Spin(0.0, 0.0))
    assert clean.jump_violations == 0
    assert np.all(np.isinf(clean.h))
    injection = ObstacleInjection(0.4, 0.05, 0.0, 0.1, nid_offset=0.05, robot_radius=0.105)
    result = simulate(scenario, controller=Spin(0.0, 0.0), obstacle_events=injection)
    # The robot stands still inside d: the injection scan and every later one are inadmissible.
    assert result.switch_times[~result.jump_admissible].tolist() == pytest.approx(
        [0.4, 0.6, 0.8, 1.0]
    )
    assert result.jump_violations == 4
    before, after = result.times < 0.4 - 1e-9, result.times >= 0.4 - 1e-9
    assert np.all(np.isinf(result.h[before]))
    assert np.all(result.h[after] < 0.0)  # inside d: h^k < 0 from the injection scan on
    # the clearance sees the new obstacle at once
    assert np.all(result.clearance[before] == np.inf)
    assert np.all(result.clearance[after] < 1.0)
    # Every step inside d reads "recovering" and is counted in summary.json.
    assert result.recovering_steps == np.count_nonzero(after)
    assert result.summary()["recovering_steps"] == result.recovering_steps
    assert {result.statuses[j] for j in np.flatnonzero(after)} == {"recovering"}


@pytest.mark.filterwarnings("ignore:a scan has no return at all")  # an empty arena
def test_the_sampled_data_filter_recovers_from_the_injected_obstacle_sooner() -> None:
    """With T = dt (the default) a row with h_i < 0 asks h_i back up within one period, so the
    same robot leaves d at full speed (relaxed, under the bounds): fewer inadmissible scans."""
    scenario = Scenario.from_dict(
        {
            "robot": {"start": [0.0, 0.0, 0.0], "max_speed": 0.22, "max_turn_rate": 2.84},
            "controller": {"waypoints": [[3.0, 0.0]]},
            "lidar": {"range_min": 0.02},
            "sim": {"duration": 1.0},
        },
        source="open",
    )
    assert scenario.control_period == scenario.sim.dt
    injection = ObstacleInjection(0.4, 0.05, 0.0, 0.1, nid_offset=0.05, robot_radius=0.105)
    result = simulate(scenario, controller=Spin(0.0, 0.0), obstacle_events=injection)
    assert 1 <= result.jump_violations < 4
    negative = result.h < 0.0
    assert result.recovering_steps == np.count_nonzero(negative) > 0
    assert result.summary()["recovering_steps"] == result.recovering_steps
    assert result.relaxed_steps > 0  # the escape rate is beyond the input bounds
    assert np.all(result.h[result.relaxed] < 0.0)
    assert not result.collided
