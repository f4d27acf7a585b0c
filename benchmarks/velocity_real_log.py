"""The two-scan velocity estimate on a real log (docs/moving_obstacles.md): how often it moves
a static world.

BreezySLAM's ``exp1`` (``../shared/data/real_scans``: a Hokuyo URG-04LX, 240°, 682 beams at
10 Hz, about 55 % of the readings invalid, wheel odometry) in a building. Reported:

* how far the odometry's motion leaves each scan from the next (the median distance of the
  previous scan's points, moved by the two odometry poses, to their nearest current point;
  and unmoved, for comparison) [m];
* per ``surface_tolerance``, the scan pairs where
  :func:`~hnbf.robots.scan_velocity.estimate_point_velocities` gives some cluster a velocity,
  the moving points a scan (median) and their speed (median of each scan's median) [m/s];
* the node (:class:`~hnbf.robots.ros.core.SafetyNodeCore`, a constant nominal of 0.2 m/s
  straight ahead, each scan with its odometry), with ``velocities="estimated"`` and
  ``"none"``: the scans where v > 0, where the unseen rule limits the command (its detail),
  and the scans its memory holds (mean); for ``"estimated"``, the scans whose command
  exceeds that scan's own static rows A u ≥ b (a filter without memory; the largest excess),
  and where its v is below and above ``"none"``'s.

Run ``python -m benchmarks.velocity_real_log [--scans N]``: prints the numbers (the folder
absent: says so and exits 0).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from benchmarks.bench_ros import _again, _real_log
from hnbf.robots.ros.core import NodeParameters, SafetyNodeCore
from hnbf.robots.scan_velocity import _into_current, estimate_point_velocities

TOLERANCES = (0.005, 0.01, 0.02, 0.05)
"""The ``surface_tolerance`` values [m] tried (0.005: the default)."""


def main(argv: list[str] | None = None) -> None:
    """Command line: print the alignment, the estimate per tolerance and the node's commands."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.velocity_real_log")
    parser.add_argument("--scans", type=int, default=756, help="scans of the log (756: all)")
    parser.add_argument("--node-scans", type=int, default=400, help="scans fed to the node")
    args = parser.parse_args(argv)
    log = _real_log(args.scans)
    if log is None:
        print("../shared/data/real_scans is absent: nothing to measure")
        return
    from scipy.spatial import cKDTree

    lidar = NodeParameters().make_filter()
    points = [lidar._scan_points(scan) for _, scan, _ in log]
    times = [t for t, _, _ in log]
    poses = [pose for _, _, pose in log]
    moved, unmoved = [], []
    for k in range(1, len(log)):
        tree = cKDTree(points[k])
        moved.append(np.median(tree.query(_into_current(points[k - 1], poses[k - 1], poses[k]))[0]))
        unmoved.append(np.median(tree.query(points[k - 1])[0]))
    print(
        f"odometry alignment, each pair's median point distance: median {np.median(moved):.4f} m"
        f" (90th percentile of the pairs {np.percentile(moved, 90):.4f} m); unmoved "
        f"{np.median(unmoved):.4f} m"
    )
    beams = float(np.median([p.shape[0] for p in points]))
    for tolerance in TOLERANCES:
        labels, pairs, counts, speeds = None, 0, [], []
        for k in range(1, len(log)):
            estimate = estimate_point_velocities(
                points[k - 1], points[k], times[k] - times[k - 1], previous_pose=poses[k - 1],
                current_pose=poses[k], previous_labels=labels, surface_tolerance=tolerance,
            )  # fmt: skip
            labels = estimate.labels
            speed = np.hypot(estimate.velocities[:, 0], estimate.velocities[:, 1])
            if speed.max(initial=0.0) > 0.0:
                pairs += 1
                counts.append(int(np.count_nonzero(speed)))
                speeds.append(float(np.median(speed[speed > 0.0])))
        count = float(np.median(counts)) if counts else 0.0
        median = float(np.median(speeds)) if speeds else 0.0
        print(
            f"surface_tolerance {tolerance:g} m: {pairs} of {len(log) - 1} pairs move a cluster, "
            f"{count:g} points a scan ({count / beams:.0%} of a scan's median {beams:g}) at "
            f"{median:.2f} m/s"
        )
    commands: dict[str, list[Any]] = {}
    for velocities in ("estimated", "none"):
        core = SafetyNodeCore(NodeParameters(velocities=velocities))
        commands[velocities] = []
        remembered = 0
        for time_s, scan, pose in log[: args.node_scans]:
            now = 10.0 + time_s - log[0][0]
            core.on_nominal((0.2, 0.0), now - 0.01)
            core.on_odometry(pose, now - 0.005)
            commands[velocities].append(core.on_scan(_again(scan), now))
            remembered += len(core.lidar._remembered)
        sent = commands[velocities]
        moving = sum(c.v > 0.0 for c in sent)
        unseen = sum("unseen is not free" in c.detail for c in sent)
        print(
            f"node, velocities={velocities!r}, {len(sent)} scans: v > 0 at {moving}, the unseen "
            f"rule limits {unseen}, memory holds {remembered / len(sent):.1f} scans (mean)"
        )
    static = NodeParameters(velocities="none").make_filter()
    excess, slower, faster = [], 0, 0
    for (_, scan, _), estimated, plain in zip(
        log, commands["estimated"], commands["none"], strict=False
    ):
        _, A, b = static.rows(scan)
        if A.shape[0]:
            worst = float((A @ np.array([estimated.v, estimated.omega]) - b).min())
            if worst < 0.0:
                excess.append(-worst)
        slower += estimated.v < plain.v
        faster += estimated.v > plain.v
    print(
        f"node, velocities='estimated': beyond its scan's static rows at {len(excess)} scans "
        f"(largest excess {max(excess, default=0.0):.3g}); v below 'none''s at {slower}, above "
        f"at {faster}"
    )


if __name__ == "__main__":
    main()
