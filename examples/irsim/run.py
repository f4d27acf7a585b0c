"""Drive an IR-SIM robot to a goal with and without hnbf's LIDAR safety filter.

Needs IR-SIM, which is not an hnbf dependency (``pip install -e ".[irsim]"``, docs/irsim.md)::

    MPLBACKEND=Agg python examples/irsim/run.py

The world (``world.yaml`` next to this file) puts two posts and a box between the robot and
its goal; the nominal controller drives the NID point straight at the goal. Each run prints
IR-SIM's collision steps and the smallest clearance between the robot's body and an obstacle.
"""

from __future__ import annotations

import importlib
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

import hnbf
from hnbf.integrations.irsim import IrsimSafetyController, action_of, input_bounds_of, pose_of

WORLD = Path(__file__).with_name("world.yaml")
GOAL = (5.4, 2.0)
NID_OFFSET, SAFE_DISTANCE, GAMMA = 0.1, 0.25, 1e4
"""l [m], d [m] (d ≥ body radius 0.105 m + l) and γ of α(h) = γh³."""


def go_to_goal(pose: tuple[float, float, float], limits: Any) -> np.ndarray:
    """Proportional control of the NID point p = s + l (cos θ, sin θ) to the goal."""
    _, (v_max, w_max) = limits
    x, y, theta = pose
    c, s = math.cos(theta), math.sin(theta)
    px = GOAL[0] - (x + NID_OFFSET * c)
    py = GOAL[1] - (y + NID_OFFSET * s)
    v, omega = c * px + s * py, (-s * px + c * py) / NID_OFFSET
    scale = min(1.0, v_max / max(abs(v), 1e-12), w_max / max(abs(omega), 1e-12))
    return np.array((v * scale, omega * scale))


def run(irsim: Any, filtered: bool, seconds: float = 25.0) -> str:
    """One run; returns a line with collisions, clearance and arrival."""
    shapely = importlib.import_module("shapely")  # installed with IR-SIM
    env = irsim.make(str(WORLD), headless=True, log_level="ERROR")
    robot = env.robot
    obstacles = shapely.union_all([obstacle.geometry for obstacle in env.obstacle_list])
    limits = input_bounds_of(robot)
    controller = IrsimSafetyController(
        hnbf.LidarSafetyFilter(
            NID_OFFSET,
            SAFE_DISTANCE,
            gamma=GAMMA,
            input_bounds=limits,
            robot_radius=0.105,
            control_period=env.step_time,
        )
    )
    collisions, clearance, arrived = 0, math.inf, None
    for k in range(round(seconds / env.step_time)):
        clearance = min(clearance, float(shapely.distance(robot.geometry, obstacles)))
        u_nom = go_to_goal(pose_of(robot), limits)
        action = controller.step(env, u_nom).action if filtered else action_of(u_nom)
        env.step(action, action_id=robot.id)
        collisions += bool(robot.collision)
        if math.dist(pose_of(robot)[:2], GOAL) < 0.15:
            arrived = (k + 1) * env.step_time
            break
    env.end(0)
    at_goal = "not at the goal" if arrived is None else f"at the goal after {arrived:.1f} s"
    name = "with the filter   " if filtered else "nominal only      "
    return f"{name} collision steps {collisions:3d}, min clearance {clearance:.3f} m, {at_goal}"


def main() -> int:
    try:
        irsim = importlib.import_module("irsim")
    except ImportError:
        print('This example needs IR-SIM: pip install -e ".[irsim]" (docs/irsim.md)')
        return 2
    for filtered in (False, True):
        print(run(irsim, filtered))
    return 0


if __name__ == "__main__":
    sys.exit(main())
