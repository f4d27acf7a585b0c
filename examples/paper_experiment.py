"""The experiment of Sec. V (Fig. 2, Fig. 3) through the Python API.

A TurtleBot3 visits four waypoints in an obstacle field. The nominal proportional
controller alone drives straight into an obstacle (left image of Fig. 2); filtered by
the LIDAR safety filter of Alg. 2 (ε = 0.2, γ = 100, G = L⁻¹, d = 0.2 m) it reaches
every waypoint without collision and min_t h(p(t), t) ≥ 0 (Fig. 3).

This is what ``hnbf demo`` does, written out step by step.

Run: ``python examples/paper_experiment.py [OUT_DIR]`` (default ``out/paper_experiment``).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hnbf.apps.plotting import plot_barrier, plot_trajectory
from hnbf.apps.sim.scenario import paper_scenario
from hnbf.apps.sim.simulate import simulate


def main(out: Path) -> int:
    scenario = paper_scenario()  # the same as examples/scenarios/paper.toml
    filtered = simulate(scenario)
    nominal = simulate(scenario, nominal_only=True)

    out.mkdir(parents=True, exist_ok=True)
    filtered.write_summary(out / "summary.json")
    filtered.write_csv(out / "trajectory.csv")
    plot_trajectory(filtered, out / "trajectory.png", nominal=nominal)
    plot_barrier(filtered, out / "barrier.png", nominal=nominal)

    for label, run in (("with the safety filter", filtered), ("nominal controller only", nominal)):
        summary = run.summary()
        outcome = f"collision at t = {run.collision_time:.2f} s" if run.collided else "no collision"
        print(
            f"{label:24s}: {outcome}, {summary['waypoints_reached']}/"
            f"{summary['waypoints_total']} waypoints, min h = {summary['min_h']:.4f} m², "
            f"min clearance = {summary['min_clearance']:.3f} m"
        )
    timing = filtered.summary()["filter_time_us"]
    print(f"filter time per step: median {timing['median']:.0f} µs, p99 {timing['p99']:.0f} µs")
    report = filtered.invariance  # hnbf.core.verify.hybrid_forward_invariance on the logged run
    held = report is not None and report.implication_held
    print(f"Def. 2 (hybrid forward invariance) held on the recorded run: {held}")
    print(f"outputs in {out}")
    return 1 if filtered.collided or filtered.min_h < 0.0 else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/paper_experiment")))
