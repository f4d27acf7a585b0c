"""Two untrained policies in the Gymnasium LidarNav environment, with and without the filter.

The same 100 seeded episodes (a random world each, 20 s at 10 Hz) are run four times: a
random policy and a goal-seeking one, each on ``LidarNavEnv`` alone and on
``make_safe_env`` (the same environment inside ``SafetyFilterWrapper`` with the simulator's
LIDAR filter). Neither policy looks at the ranges, so every collision avoided is the
filter's doing. The table gives collisions, goals reached, the mean return and how often
the filter changed the action.

* random: uniform (v, ω) in the action Box, each held for 5–20 steps (0.5–2 s); an action
  drawn anew at every step is a random walk that hardly leaves the start;
* goal-seeking: turn to the goal (its bearing in the observation) and drive when facing it.

Needs the ``gym`` extra (``pip install "hnbf[gym]"``). About 30 s on one core.

Run: ``python examples/gymnasium_random_policy.py [OUT_DIR]`` (default
``out/gymnasium_random_policy``); writes ``results.json`` there.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

EPISODES = 100
MAX_STEPS = 200  # 20 s at dt = 0.1 s

Policy = Callable[[np.ndarray], np.ndarray]


class HeldRandom:
    """Uniform actions in [low, high], each held for 5–20 steps."""

    def __init__(self, low: np.ndarray, high: np.ndarray, seed: int) -> None:
        self.low, self.high = low, high
        self.rng = np.random.default_rng(seed)
        self.action = np.zeros_like(low)
        self.left = 0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        if self.left == 0:
            self.action = self.rng.uniform(self.low, self.high).astype(np.float32)
            self.left = int(self.rng.integers(5, 21))
        self.left -= 1
        return self.action


def goal_seeking(observation: np.ndarray) -> np.ndarray:
    """ω = 2·bearing, v = 0.22 m/s · max(cos(bearing), 0): the goal's (x, y) are the last two
    entries of the observation, in the robot frame."""
    gx, gy = float(observation[-2]), float(observation[-1])
    bearing = math.atan2(gy, gx)
    return np.array([0.22 * max(math.cos(bearing), 0.0), 2.0 * bearing], dtype=np.float32)


def run(env: Any, policy_name: str) -> dict[str, Any]:
    """The 100 episodes of one policy on one environment."""
    collisions = goals = steps = 0
    returns = []
    started = time.perf_counter()
    low, high = env.action_space.low, env.action_space.high
    for seed in range(EPISODES):
        observation, _ = env.reset(seed=seed)
        policy: Policy = HeldRandom(low, high, seed) if policy_name == "random" else goal_seeking
        total, done = 0.0, False
        while not done:
            observation, reward, terminated, truncated, info = env.step(policy(observation))
            total += float(reward)
            steps += 1
            done = terminated or truncated
        collisions += int(info["collided"])
        goals += int(info["reached_goal"])
        returns.append(total)
    seconds = time.perf_counter() - started
    row: dict[str, Any] = {
        "policy": policy_name,
        "collisions": collisions,
        "goals": goals,
        "mean_return": float(np.mean(returns)),
        "steps": steps,
        "seconds": seconds,
        "interventions": None,
        "statuses": None,
        "min_h": None,
    }
    stats = getattr(env, "total_statistics", None)
    if stats is not None:
        row["interventions"] = stats.interventions
        row["statuses"] = dict(stats.statuses)
        row["min_h"] = stats.min_h
    return row


def main(out: Path) -> None:
    from hnbf.integrations.gymnasium import LidarNavEnv, make_safe_env

    rows = []
    for policy in ("random", "goal-seeking"):
        for wrapped in (False, True):
            env: Any = (
                make_safe_env(max_steps=MAX_STEPS) if wrapped else LidarNavEnv(max_steps=MAX_STEPS)
            )
            row = run(env, policy)
            row["wrapped"] = wrapped
            rows.append(row)
    print(f"{EPISODES} seeded episodes of {MAX_STEPS} steps (20 s) per row, random worlds")
    header = (
        f"{'policy':<13} {'filter':<7} {'collisions':>10} {'goals':>6} {'mean return':>12} "
        f"{'interventions':>18} {'min h [m²]':>11} {'time [s]':>9}"
    )
    print(header)
    print("-" * len(header))
    for row in rows:
        if row["wrapped"]:
            share = row["interventions"] / row["steps"]
            interventions = f"{row['interventions']} ({share:.1%})"
            min_h = f"{row['min_h']:.4f}"
        else:
            interventions, min_h = "-", "-"
        print(
            f"{row['policy']:<13} {'on' if row['wrapped'] else 'off':<7} "
            f"{row['collisions']:>10} {row['goals']:>6} {row['mean_return']:>12.3f} "
            f"{interventions:>18} {min_h:>11} {row['seconds']:>9.1f}"
        )
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out / 'results.json'}")


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/gymnasium_random_policy")
    try:
        import gymnasium  # noqa: F401
    except ImportError:
        print('skipped: this example needs gymnasium, pip install -e ".[gym]"')
        sys.exit(0)
    main(target)
