"""Benchmark of the generic safety filter end to end: ``SafetyFilter.filter(x, u_nom, t)``.

What a user calls who wraps an arbitrary controller on an arbitrary control-affine system
(Alg. 1, QP (11)): the timed call is one ``hnbf.SafetyFilter.filter(x, u_nom)``, that is
input checks, the walk of the barrier tree for h and the almost-active set I_ε, the rows
a_i = g(x)ᵀ∇h_i, b_i = −α(h) − ∇h_iᵀ f(x), the QP (a ``qpsolvers.Problem`` for backends
other than ``dense``), the backend's solve and its check, and the checked
:class:`~hnbf.FilterResult`. Four realistic setups, each with states drawn by a seeded
``numpy`` Generator so that h ≥ 0 at every state and the nominal input drives into a
constraint (most QPs have a binding row):

1. ``single integrator, 3 disks & half-space``: ẋ = u in R², h = three disks ∧ a wall,
   α(h) = h, ε = 0.3; u_nom points into the nearest obstacle at 0.5–1.5 m/s.
2. ``unicycle NID, 8 disks, wheel bounds``: the unicycle (12), the disks on its look-ahead
   point p = s + l R(θ) e1 (l = 0.05 m, Sec. IV-A), α(h) = 100 h³, ε = 0.05, G = L⁻¹ and the
   TurtleBot3 limits as QP bounds (Sec. V); u_nom = (0.22 m/s, ω), heading at an obstacle.
3. ``boolean: lane & (speed | zone) & ~keep-out``: the composition of
   ``examples/compose_constraints.py`` (eq. (8): ∧ = min, ∨ = max, ¬ = negation) on a
   lane-keeping model x = (p_x, p_y, v), ṗ_x = v, ṗ_y = u_1, v̇ = u_2 (drift f ≠ 0),
   α(h) = 3h, ε = 1; u_nom steers out of the lane, speeds up before the overtaking zone, or
   steers into the keep-out disk while passing it.
4. ``single integrator R^3, 12 balls``: ẋ = u in R³ among 12 balls, α(h) = h, ε = 1, so
   that mostly 3–6 rows are almost active and the m = 3 dual active-set kernel takes steps;
   u_nom points at the nearest ball.

For each case one filter per backend: ``auto`` (what ``SafetyFilter`` resolves it to), every
installed exact backend among ``dense``, ``daqp`` and ``quadprog``, and ``cvxopt`` (the paper's
solver, the baseline) when installed. Every backend times the same states: a state on which
any of them raises a :class:`~hnbf.SolverError` or :class:`~hnbf.InfeasibleError` (the drift
of case 3 can make a QP infeasible) is left out of all and counted. Per (case, backend): the
median and 99th percentile [µs] over the states × repeats (garbage collector off, the backends
taking turns state by state), "× cvxopt" (cvxopt's median over this one's, same run), the
median |I_ε| (rows of the QP) and the share of states on which u differs from u_nom by more
than 1e-6 (the table leaves it out for cvxopt: an interior-point method returns u_nom only to
its tolerance, so its share counts unconstrained states too).

Run ``python -m benchmarks.bench_filter [--out DIR] [--quick]``; :func:`run` is the entry
point for the aggregate runner (``python -m benchmarks``).
"""

from __future__ import annotations

import gc
import logging
import math
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import hnbf
from benchmarks.common import command_line, cpu_model, median_p99_us, write_results
from hnbf import backends
from hnbf._typing import FloatArray
from hnbf.core import class_k
from hnbf.core.barriers import Barrier, DiskBarrier, HalfSpaceBarrier, MappedBarrier, OffsetPointMap
from hnbf.core.systems import ControlAffine, ControlAffineSystem, SingleIntegrator, Unicycle
from hnbf.errors import InfeasibleError, SolverError
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

logger = logging.getLogger(__name__)

CASES = (
    "single integrator, 3 disks & half-space",
    "unicycle NID, 8 disks, wheel bounds",
    "boolean: lane & (speed | zone) & ~keep-out",
    "single integrator R^3, 12 balls",
)
SHORT_LABELS = ("R², 3 disks ∧ wall", "unicycle NID, 8 disks", "boolean lane", "R³, 12 balls")
"""Axis labels of the cases, in the order of :data:`CASES`."""

EXACT = ("dense", "daqp", "quadprog")
BASELINE = "cvxopt"
CHANGED_TOLERANCE = 1e-6  # |u − u_nom| above which the filter changed the command
NID_OFFSET = 0.05  # l [m]

Sample = tuple[FloatArray, FloatArray]  # (x, u_nom)


@dataclass(frozen=True)
class Case:
    """One benchmark setup: the filter's ingredients and the (x, u_nom) it is timed on."""

    name: str
    system: ControlAffineSystem
    barrier: Barrier
    options: dict[str, Any]  # SafetyFilter keyword arguments other than the backend
    samples: list[Sample]


def _draw_states(count: int, barrier: Barrier, draw: Callable[[], Sample]) -> list[Sample]:
    """``count`` draws of ``draw()`` with h(x) ≥ 0 (rejection sampling)."""
    samples: list[Sample] = []
    for _ in range(200 * count):
        if len(samples) == count:
            break
        x, u_nom = draw()
        if barrier.value(x) >= 0.0:
            samples.append((x, u_nom))
    if len(samples) < count:
        raise RuntimeError(f"found {len(samples)} safe states, expected {count}")
    return samples


def _unit(angle: float) -> FloatArray:
    return np.array([math.cos(angle), math.sin(angle)])


def _disks_and_wall(rng: np.random.Generator, count: int) -> Case:
    disks = [((1.0, 0.0), 0.3), ((-0.6, 0.8), 0.4), ((-0.4, -0.9), 0.35)]
    wall_height = -1.5  # the half-space y ≥ −1.5 m
    barrier = (
        DiskBarrier(*disks[0])
        & DiskBarrier(*disks[1])
        & DiskBarrier(*disks[2])
        & HalfSpaceBarrier([0.0, 1.0], wall_height)
    )

    def draw() -> Sample:
        speed = rng.uniform(0.5, 1.5)
        which = int(rng.integers(len(disks) + 1))
        if which == len(disks):  # next to the wall, driving at it
            x = np.array([rng.uniform(-1.5, 1.5), wall_height + rng.uniform(0.02, 0.4)])
            return x, speed * _unit(-math.pi / 2 + rng.normal(0.0, 0.4))
        center, radius = np.asarray(disks[which][0]), disks[which][1]
        x = center + (radius + rng.uniform(0.02, 0.4)) * _unit(rng.uniform(-math.pi, math.pi))
        towards = math.atan2(*(center - x)[::-1])
        return x, speed * _unit(towards + rng.normal(0.0, 0.3))

    options = {"alpha": class_k.linear(1.0), "eps": 0.3}
    system = SingleIntegrator(2)
    return Case(CASES[0], system, barrier, options, _draw_states(count, barrier, draw))


def _unicycle_disks(rng: np.random.Generator, count: int) -> Case:
    # Eight obstacles in a 3 m × 3 m room; a disk's radius is the obstacle's plus d.
    centers = rng.uniform(-1.5, 1.5, (8, 2))
    radii = rng.uniform(0.25, 0.45, 8)
    points = MappedBarrier(
        hnbf.all_of(DiskBarrier(c, r) for c, r in zip(centers, radii, strict=True)),
        OffsetPointMap(NID_OFFSET),
    )

    def draw() -> Sample:
        which = int(rng.integers(len(radii)))
        p = centers[which] + (radii[which] + rng.uniform(0.01, 0.15)) * _unit(
            rng.uniform(-math.pi, math.pi)
        )
        theta = math.atan2(*(centers[which] - p)[::-1]) + rng.normal(0.0, 0.3)
        x = np.array([*(p - NID_OFFSET * _unit(theta)), theta])
        return x, np.array([TURTLEBOT3_INPUT_BOUNDS[1][0], rng.uniform(-1.0, 1.0)])

    options = {
        "alpha": class_k.cubic(100.0),
        "eps": 0.05,
        "weight": NearIdentityDiffeomorphism(NID_OFFSET).L_inv,  # G = L⁻¹ (Sec. V)
        "input_bounds": TURTLEBOT3_INPUT_BOUNDS,
    }
    return Case(CASES[1], Unicycle(), points, options, _draw_states(count, points, draw))


def lane_constraint() -> Barrier:
    """h_lane ∧ (h_speed ∨ h_zone) ∧ ¬h_disk over x = (p_x [m], p_y [m], v [m/s]), eq. (8).

    The constraint of ``examples/compose_constraints.py``: stay in the 3 m lane, and below
    13.9 m/s unless past p_x = 100 m (the overtaking zone), and outside the 1 m keep-out disk
    at (60, 0) m, written as the negation of "inside".
    """
    lane_left = HalfSpaceBarrier([0.0, -1.0, 0.0], -1.5)  # p_y ≤ 1.5 m
    lane_right = HalfSpaceBarrier([0.0, 1.0, 0.0], -1.5)  # p_y ≥ −1.5 m
    speed_limit = HalfSpaceBarrier([0.0, 0.0, -1.0], -13.9)  # v ≤ 13.9 m/s
    overtaking_zone = HalfSpaceBarrier([1.0, 0.0, 0.0], 100.0)  # p_x ≥ 100 m
    inside_keep_out = hnbf.SmoothBarrier(
        lambda x: 1.0 - (x[0] - 60.0) ** 2 - x[1] ** 2,
        lambda x: np.array([-2.0 * (x[0] - 60.0), -2.0 * x[1], 0.0]),
        dim=3,
        name="inside_keep_out",
    )
    return (lane_left & lane_right) & (speed_limit | overtaking_zone) & ~inside_keep_out


def lane_model() -> ControlAffine:
    """ṗ_x = v, ṗ_y = u_1 (lateral speed [m/s]), v̇ = u_2 (acceleration [m/s²])."""
    gain = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    return ControlAffine(lambda x: np.array([x[2], 0.0, 0.0]), lambda x: gain, 3, 2)


def _boolean_lane(rng: np.random.Generator, count: int) -> Case:
    barrier = lane_constraint()

    def draw() -> Sample:
        side = float(rng.choice([-1.0, 1.0]))
        situation = int(rng.integers(3))
        if situation == 0:  # drifting out of the lane
            x = np.array(
                [rng.uniform(20.0, 140.0), side * rng.uniform(1.1, 1.49), rng.uniform(8.0, 13.5)]
            )
            return x, np.array([side * rng.uniform(1.0, 2.5), rng.uniform(-1.0, 1.0)])
        if situation == 1:  # accelerating past the limit before the zone
            x = np.array(
                [rng.uniform(20.0, 99.0), rng.uniform(-1.0, 1.0), rng.uniform(13.0, 13.85)]
            )
            return x, np.array([rng.uniform(-0.3, 0.3), rng.uniform(1.0, 3.0)])
        # passing the keep-out disk slowly, steering into it
        x = np.array([rng.uniform(59.2, 60.8), side * rng.uniform(1.05, 1.45), rng.uniform(1, 4)])
        return x, np.array([-side * rng.uniform(0.5, 2.0), rng.uniform(-1.0, 1.0)])

    options = {"alpha": class_k.linear(3.0), "eps": 1.0}
    return Case(CASES[2], lane_model(), barrier, options, _draw_states(count, barrier, draw))


def _balls(rng: np.random.Generator, count: int) -> Case:
    centers = rng.uniform(-1.0, 1.0, (12, 3))
    radii = rng.uniform(0.25, 0.4, 12)
    leaves = [DiskBarrier(c, r) for c, r in zip(centers, radii, strict=True)]
    barrier = hnbf.all_of(leaves)

    def draw() -> Sample:
        # Close to the obstacles (h ≤ 0.3), heading at the nearest one.
        for _ in range(1000):
            x = rng.uniform(-1.0, 1.0, 3)
            if barrier.value(x) <= 0.3:
                break
        nearest = centers[int(np.argmin([leaf.value(x) for leaf in leaves]))]
        return x, (nearest - x) / np.linalg.norm(nearest - x)

    options = {"alpha": class_k.linear(1.0), "eps": 1.0}
    return Case(CASES[3], SingleIntegrator(3), barrier, options, _draw_states(count, barrier, draw))


def make_cases(states: int, seed: int = 0) -> list[Case]:
    """The four cases of the module docstring with ``states`` samples each.

    Each case has its own Generator (seeded by ``(seed, case index)``), which draws its
    geometry and then its states.
    """
    builders = (_disks_and_wall, _unicycle_disks, _boolean_lane, _balls)
    return [
        build(np.random.default_rng([seed, index]), states) for index, build in enumerate(builders)
    ]


def backend_names() -> list[str]:
    """``auto``, the installed exact backends, then ``cvxopt`` when installed."""
    installed = backends.available()
    names = ["auto", *(name for name in EXACT if name in installed)]
    if BASELINE in installed:
        names.append(BASELINE)
    return names


def _first_results(
    filters: dict[str, hnbf.SafetyFilter], samples: list[Sample]
) -> tuple[list[Sample], dict[str, list[hnbf.FilterResult]]]:
    """The states every backend solves, and each backend's result on them.

    A SolverError or InfeasibleError of any backend drops the state from all, so all time
    the same steps. The calls double as warm-up (imports, caches)."""
    kept: list[Sample] = []
    results: dict[str, list[hnbf.FilterResult]] = {name: [] for name in filters}
    for x, u_nom in samples:
        try:
            first = {name: safety.filter(x, u_nom) for name, safety in filters.items()}
        except (SolverError, InfeasibleError):
            continue
        kept.append((x, u_nom))
        for name, result in first.items():
            results[name].append(result)
    return kept, results


def _time_case(
    case: Case, names: list[str], repeats: int, cvxopt_repeats: int
) -> list[dict[str, Any]]:
    filters = {
        name: hnbf.SafetyFilter(case.system, case.barrier, backend=name, **case.options)
        for name in names
    }
    kept, first = _first_results(filters, case.samples)
    if not kept:
        raise RuntimeError(f"{case.name}: every backend failed on every state")
    samples: dict[str, list[int]] = {name: [] for name in names}
    # The backends take turns state by state, so load from other processes hits all alike.
    for x, u_nom in kept:
        for name, safety in filters.items():
            timings = samples[name]
            gc.disable()
            try:
                for _ in range(cvxopt_repeats if name == BASELINE else repeats):
                    start = time.perf_counter_ns()
                    safety.filter(x, u_nom)
                    timings.append(time.perf_counter_ns() - start)
            finally:
                gc.enable()
    measured: list[dict[str, Any]] = []
    for name, safety in filters.items():
        median, p99 = median_p99_us(samples[name])
        changed = [
            float(np.max(np.abs(result.u - u_nom))) > CHANGED_TOLERANCE
            for result, (_, u_nom) in zip(first[name], kept, strict=True)
        ]
        measured.append(
            {
                "case": case.name,
                "backend": name,
                "solver": safety.backend,
                "median_us": median,
                "p99_us": p99,
                "rows_median": float(np.median([len(result.active) for result in first[name]])),
                "changed_share": sum(changed) / len(changed),
                "samples": len(samples[name]),
                "states": len(kept),
                "dropped": len(case.samples) - len(kept),
            }
        )
    reference = next((e["median_us"] for e in measured if e["backend"] == BASELINE), None)
    for entry in measured:
        entry["ratio_to_cvxopt"] = None if reference is None else reference / entry["median_us"]
    return measured


def run(
    out_dir: Path | None = None,
    *,
    states: int = 60,
    repeats: int = 50,
    cvxopt_repeats: int = 10,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Time ``SafetyFilter.filter`` on the four cases for every backend; optionally write it.

    Args:
        out_dir: if given, ``filter.json`` and ``filter.md`` (the table) go there.
        states: sampled (x, u_nom) per case, before dropping the unsolvable ones.
        repeats: timed calls per state for every backend but cvxopt.
        cvxopt_repeats: timed calls per state for cvxopt.
        seed: seed of the geometry and state generators.

    Returns:
        One dict per (case, backend): ``case``, ``backend``, ``solver`` (what the name
        resolved to), ``median_us``, ``p99_us``, ``ratio_to_cvxopt`` (cvxopt's median over
        this one's; None without cvxopt), ``rows_median`` (median |I_ε|), ``changed_share``,
        ``samples`` (timed calls), ``states`` (states kept) and ``dropped`` (states left out
        because a backend raised).
    """
    names = backend_names()
    results: list[dict[str, Any]] = []
    for case in make_cases(states, seed):
        logger.info("timing %s", case.name)
        results.extend(_time_case(case, names, repeats, cvxopt_repeats))
    write_results(out_dir, "filter", results, markdown_table(results))
    return results


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU in the header."""
    lines = [
        "SafetyFilter.filter end to end (tree walk, rows, QP, result); "
        f"CPU: {cpu_model()}; Python {platform.python_version()}; µs per call.",
        "",
        "| case | backend | median µs | p99 µs | × cvxopt | median rows | changed u_nom "
        "| states | dropped |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for entry in results:
        ratio = entry["ratio_to_cvxopt"]
        case = entry["case"].replace("|", "\\|")
        changed = "–" if entry["backend"] == BASELINE else f"{100 * entry['changed_share']:.0f} %"
        backend = entry["backend"]
        if backend == "auto":
            backend = f"auto → {entry['solver']}"  # "auto" depends on the input dimension
        lines.append(
            f"| {case} | {backend} | {entry['median_us']:.1f} | "
            f"{entry['p99_us']:.1f} | {'–' if ratio is None else f'{ratio:.1f}'} | "
            f"{entry['rows_median']:g} | {changed} | "
            f"{entry['states']} | {entry['dropped']} |"
        )
    lines += [
        "",
        '"dropped": states left out of every backend because one of them raised (an '
        'infeasible QP or a solver failure). "changed u_nom" is not shown for cvxopt, which '
        "returns u_nom only to its interior-point tolerance.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the markdown table."""
    from benchmarks import QUICK

    command_line(__doc__.splitlines()[0], QUICK["filter"], run, markdown_table, argv)


if __name__ == "__main__":
    main()
