"""Put the LIDAR safety filter around any controller: here, "drive straight at full speed".

The filter of Alg. 2 never looks inside the nominal controller; it only needs the
command u_nom = (v, ω) and returns the closest command that keeps h ≥ 0. So any function
``(state, t) -> (v, ω)`` works, from a joystick to a learned policy.

Two ways are shown:

1. ``simulate(scenario, controller=...)``: the simulator runs the loop;
2. a hand-written loop, as on a robot: ``update_scan`` whenever a scan arrives (a switch of
   the hybrid barrier), ``filter_at`` at every control step with the odometry pose
   (eq. (15) moves the last scan into the current robot frame).

Run: ``python examples/wrap_your_controller.py [OUT_DIR]`` (default ``out/wrap_your_controller``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

import hnbf
from hnbf.apps.plotting import plot_barrier, plot_trajectory
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.scenario import SimConfig, load_scenario
from hnbf.apps.sim.simulate import simulate

SCENARIOS = Path(__file__).resolve().parent / "scenarios"


def full_speed_ahead(state: np.ndarray, t: float) -> tuple[float, float]:
    """The nominal controller: ignore the world and drive straight at 0.22 m/s."""
    return (0.22, 0.0)


def wobbly_full_speed(state: np.ndarray, t: float) -> tuple[float, float]:
    """Another one: full speed while weaving left and right."""
    return (0.22, 1.2 * math.sin(0.8 * t))


def hand_written_loop(duration: float = 20.0) -> tuple[float, float]:
    """The robot-side loop without the simulator's help; returns (min h, min clearance)."""
    scenario = load_scenario(SCENARIOS / "corridor.toml")
    world = scenario.world()
    lidar = LidarModel(period=0.2)
    safety = hnbf.LidarSafetyFilter(
        nid_offset=0.05,
        safe_distance=0.2,
        gamma=100.0,
        eps=0.2,
        input_bounds=((-0.22, -2.84), (0.22, 2.84)),  # QP constraints, never a clip
        robot_radius=0.105,
    )
    state = np.array(scenario.robot.start)
    dt, next_scan = 0.01, 0.0
    min_h, min_clearance = math.inf, math.inf
    for step in range(round(duration / dt)):
        t = step * dt
        if t >= next_scan - 1e-9:  # a new scan: switch to the next mode h^k
            safety.update_scan(lidar.scan(world, state, time=t), odometry_pose=state, time=t)
            next_scan += lidar.period
        result = safety.filter_at(state, wobbly_full_speed(state, t))
        min_h = min(min_h, result.h)
        min_clearance = min(min_clearance, world.distance(state[:2]) - 0.105)
        state = integrate_unicycle(state, result.u, dt)
    return min_h, min_clearance


def main(out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    scenario = load_scenario(SCENARIOS / "u_trap.toml").replace(
        sim=SimConfig(dt=0.01, duration=15.0)
    )
    filtered = simulate(scenario, controller=full_speed_ahead)
    unfiltered = simulate(scenario, controller=full_speed_ahead, nominal_only=True)
    plot_trajectory(
        filtered,
        out / "trajectory.png",
        nominal=unfiltered,
        title="drive straight at full speed, filtered",
    )
    plot_barrier(filtered, out / "barrier.png", nominal=unfiltered)
    print(
        f"full speed ahead, unfiltered: collided = {unfiltered.collided} "
        f"at t = {unfiltered.final_time:.2f} s"
    )
    print(
        f"full speed ahead, filtered:   collided = {filtered.collided}, stopped "
        f"{filtered.clearance[-1]:.3f} m from the wall, min h = {filtered.min_h:.4f} m²"
    )
    min_h, min_clearance = hand_written_loop()
    print(
        f"hand-written loop, weaving in the corridor: min h = {min_h:.4f} m², "
        f"min clearance = {min_clearance:.3f} m"
    )
    print(f"plots in {out}")
    safe = not filtered.collided and filtered.min_h >= 0.0 and min_h >= 0.0
    return 0 if safe and unfiltered.collided else 1


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/wrap_your_controller")))
