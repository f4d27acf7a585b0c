"""Compose safety constraints with Boolean logic (paper eq. (8)).

A car-like robot at state x = (p_x [m], p_y [m], speed [m/s]) must

    stay in its lane  AND  (stay below the speed limit OR be in the overtaking zone)
                      AND  NOT be inside the keep-out disk,

that is h = h_lane ∧ (h_speed ∨ h_zone) ∧ ¬h_disk with ∧ = min, ∨ = max and ¬ = negation.
The script prints the composite value and the almost-active set I_ε at a few states.

Run: ``python examples/compose_constraints.py``
"""

from __future__ import annotations

import numpy as np

import hnbf


def build_constraint() -> hnbf.Barrier:
    """h_lane ∧ (h_speed ∨ h_zone) ∧ ¬h_disk over x = (p_x, p_y, speed)."""
    lane_left = hnbf.HalfSpaceBarrier([0.0, -1.0, 0.0], -1.5)  # p_y ≤ 1.5 m
    lane_right = hnbf.HalfSpaceBarrier([0.0, 1.0, 0.0], -1.5)  # p_y ≥ −1.5 m
    speed_limit = hnbf.HalfSpaceBarrier([0.0, 0.0, -1.0], -13.9)  # speed ≤ 13.9 m/s (50 km/h)
    overtaking_zone = hnbf.HalfSpaceBarrier([1.0, 0.0, 0.0], 100.0)  # p_x ≥ 100 m
    # Inside the keep-out disk means ‖(p_x, p_y) − c‖ ≤ 1 m; its negation is "outside".
    keep_out = hnbf.SmoothBarrier(
        lambda x: 1.0 - (x[0] - 60.0) ** 2 - x[1] ** 2,
        lambda x: np.array([-2.0 * (x[0] - 60.0), -2.0 * x[1], 0.0]),
        dim=3,
        name="inside_keep_out",
    )
    return (lane_left & lane_right) & (speed_limit | overtaking_zone) & ~keep_out


def main() -> None:
    constraint = build_constraint()
    print(f"h = {constraint!r}\n")
    states = {
        "cruising in lane": [20.0, 0.0, 12.0],
        "speeding before the zone": [50.0, 0.5, 15.0],
        "speeding in the zone": [120.0, 0.5, 18.0],
        "next to the keep-out disk": [60.0, 1.1, 10.0],
        "inside the keep-out disk": [60.3, 0.2, 10.0],
        "drifting out of the lane": [30.0, 1.45, 10.0],
    }
    names = {
        (0,): "lane, left edge",
        (1,): "lane, right edge",
        (2, 0): "speed limit",
        (2, 1): "overtaking zone",
        (3,): "not keep-out",
    }
    for label, state in states.items():
        active = constraint.almost_active(state, eps=0.5)
        verdict = "safe" if active.value >= 0 else "UNSAFE"
        print(f"{label:28s} x = {state}  h = {active.value:+8.3f}  ({verdict})")
        for leaf, value, gradient in zip(
            active.leaves, active.values, active.gradients, strict=True
        ):
            print(
                f"    row from leaf {leaf!s:8s} {names[leaf]:16s} h_i = {value:+8.3f}  "
                f"∇h_i = {(np.round(gradient, 3) + 0.0).tolist()}"
            )


if __name__ == "__main__":
    main()
