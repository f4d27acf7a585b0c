"""``[filter] use_velocities = "estimated"`` (issue 21): point velocities from consecutive
scans, as a real robot has them, against walking and crossing disks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hnbf.apps.sim.scenario import Scenario
from hnbf.apps.sim.simulate import simulate
from hnbf.errors import ScenarioError


def scenario(speed: float, seed: int, crossing: bool, mode: object = "estimated") -> Scenario:
    """A TurtleBot3 that waits (head-on: a disk walks at it) or drives along y = 0 to (3, 0)
    (crossing: a disk crosses its path), 360 beams at 5 Hz, control every 20 ms."""
    rng = np.random.default_rng(seed)
    if crossing:
        center, velocity, goal = [rng.uniform(1.2, 1.8), -1.2], [0.0, speed], [3.0, 0.0]
    else:
        center, velocity, goal = (
            [rng.uniform(1.0, 1.6), rng.uniform(-0.05, 0.05)],
            [-speed, 0.0],
            [0.0, 0.0],
        )
    return Scenario.from_dict(
        {
            "robot": {"start": [0.0, 0.0, 0.0], "radius": 0.105, "nid_offset": 0.05,
                      "max_speed": 0.22, "max_turn_rate": 2.84},
            "lidar": {"beams": 360, "period": 0.2},
            "filter": {"safe_distance": 0.2, "gamma": 100.0, "eps": 0.2, "use_velocities": mode},
            "controller": {"waypoints": [goal], "gain": 1.0, "threshold": 0.1},
            "sim": {"dt": 0.02, "duration": 12.0},
            "obstacles": [
                {"kind": "circle", "center": center, "radius": 0.15, "velocity": velocity}
            ],
        },
        source="estimated velocities",
    )  # fmt: skip


def _wait(state: np.ndarray, t: float) -> tuple[float, float]:
    """The head-on nominal: stand still for the whole run (a goal at the start would end the
    run at its first step)."""
    return (0.0, 0.0)


def collisions(speed: float, crossing: bool, mode: object = "estimated") -> int:
    count = 0
    for seed in range(10):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # clarabel's "AlmostSolved" in relaxed steps
            result = simulate(
                scenario(speed, seed, crossing, mode), controller=None if crossing else _wait
            )
        assert crossing or result.collided or result.times[-1] >= 11.9  # it ran to the end
        count += result.collided
    return count


@pytest.mark.parametrize("speed", [0.1, 0.15, 0.2])
def test_a_disk_walking_head_on_at_a_waiting_robot_never_hits_it(speed: float) -> None:
    assert collisions(speed, crossing=False) == 0


def test_without_velocities_the_walking_disk_hits_the_waiting_robot() -> None:
    # The control of the test above (measured: 10 of 10 at 0.2 m/s under the default
    # control period): the static treatment is what the estimate mends.
    assert collisions(0.2, crossing=False, mode=False) >= 8


def test_a_disk_crossing_at_0_3_m_s_hits_at_most_one_run_in_ten() -> None:
    assert collisions(0.3, crossing=True) <= 1


def test_the_scenario_file_takes_estimated_true_or_false() -> None:
    assert scenario(0.1, 0, False).uses_velocities == "estimated"
    assert scenario(0.1, 0, False, True).uses_velocities is True
    with pytest.raises(ScenarioError, match="estimated"):
        scenario(0.1, 0, False, "guessed")


def _static_continuous(speed: float, recovery: float) -> int:
    """Head-on runs of the continuous-time filter (control_period "none") with the static
    treatment (no velocities): what the α below h = 0 alone can do."""
    count = 0
    for seed in range(6):
        data = scenario(speed, seed, False, False).to_dict()
        data["filter"].update(control_period="none", recovery=recovery)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = simulate(Scenario.from_dict(data, source="recovery"), controller=_wait)
        count += result.collided
    return count


def test_the_default_alpha_steps_away_where_the_papers_cubic_does_not() -> None:
    # Measured (issue 21): at 0.1 m/s, 0 of 6 collide with min(γh³, 10h) below 0, 4 of 6
    # with the paper's γh³, whose push-back γ|h|³ is about 1e-4 m²/s at h = −0.01 m²;
    # at 0.15 m/s 1 and 6 of 6.
    assert _static_continuous(0.1, recovery=10.0) == 0
    assert _static_continuous(0.1, recovery=0.0) >= 3
