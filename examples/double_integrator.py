"""A double integrator among static and moving obstacles, with a higher-order barrier.

The robot is a point mass, p̈ = u (state x = (p [m], ṗ [m/s]), input u [m/s²]). A barrier on
its position, h(p, t) = min(‖p − c‖² − r², ‖p − m(t)‖² − r²), has relative degree two: the
acceleration does not enter ḣ, and a plain safety filter can only say so. The
:class:`hnbf.HigherOrderBarrier` filters on ψ = ḣ + α₁(h) instead: one row
ψ̇_i ≥ −α₂(ψ) per almost-active obstacle, with the moving obstacle's exact ∂h/∂t.

The script drives the robot to a goal behind the obstacles with a PD controller, prints the
lowest h and ψ and where the filter acted, and, given an output folder, writes
``trajectory.csv`` (t, p, ṗ, u, h, ψ).

Run: ``python examples/double_integrator.py [OUT_DIR]``
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import hnbf
from hnbf.core.systems import DoubleIntegrator


def main(out: Path | None) -> None:
    system = DoubleIntegrator(2)
    rock = hnbf.DiskBarrier([1.5, 0.05], 0.4)
    walker = hnbf.MovingDiskBarrier(([2.5, -1.5], [0.0, 0.5]), 0.3)  # 0.5 m/s upwards
    psi = hnbf.HigherOrderBarrier(rock & walker, system, alphas=(2.0, 4.0))
    safety = psi.safety_filter(eps=1.0, input_bounds=([-3.0, -3.0], [3.0, 3.0]))

    goal, x, dt = np.array([4.0, 0.0]), np.array([0.0, 0.0, 0.0, 0.0]), 0.01
    if psi.value(x) < 0.0 or psi.barrier.value(x) < 0.0:
        raise SystemExit("the premise fails: the start needs h ≥ 0 and ψ ≥ 0")
    rows, acted = [], 0
    for step in range(800):
        t = step * dt
        u_nom = 2.0 * (goal - x[:2]) - 2.5 * x[2:]
        result = safety.filter(x, u_nom, t)
        acted += not np.allclose(result.u, u_nom)
        rows.append([t, *x, *result.u, psi.barrier.value(x, t), psi.value(x, t)])
        x = x + dt * np.concatenate((x[2:], result.u))
    log = np.array(rows)
    print(
        f"reached p = {np.round(x[:2], 3).tolist()} (goal {goal.tolist()}); lowest h = "
        f"{log[:, 7].min():.4f} m², lowest ψ = {log[:, 8].min():.4f}; the filter changed "
        f"the input at {acted} of {len(rows)} steps"
    )
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        header = "t,px,py,vx,vy,ax,ay,h,psi"
        np.savetxt(out / "trajectory.csv", log, delimiter=",", header=header, comments="")
        print(f"wrote {out / 'trajectory.csv'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else None)
