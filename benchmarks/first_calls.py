"""Benchmark of the first calls (issue 22): construction time and the slowest of the first calls.

A robot must never wait for its first safe command. Each case runs in a fresh Python process
(numba's on-disk cache as the previous run left it): it builds its inputs (plain NumPy, no
simulator), imports hnbf, times the construction of one filter, then times its first
:data:`CALLS` calls on varied inputs (free, binding and too-close scenes, so that every branch
of the path runs: the kept nominal, a solved QP, a relaxed one). A scan case builds each
:class:`~hnbf.LaserScan` inside the timed call, as a driver delivers it.

Reported per case: ``import`` [s], ``build`` [s] (the constructor, warm-up included), the first
call [ms], the slowest of the first calls [ms] and which one it was, their median [µs], and
what happened inside the calls that should have happened at construction: numba overloads
added (compiled or loaded from the cache) and modules imported. The acceptance of issue 22:
build ≤ :data:`BUILD_LIMIT_S`, slowest call ≤ :data:`CALL_LIMIT_MS`
(:data:`FLEET_CALL_LIMIT_MS` for 16 robots, a fleet or a batch of 16); the table says ``ok`` or
``over``. Nothing is asserted: the first run of a fresh environment compiles every kernel
(seconds), so the numbers mean something only from the second run on (``--repeat`` runs every
case again).

Run ``python -m benchmarks.first_calls [--out DIR] [--quick] [--case NAME] [--repeat N]``;
:func:`run` is the entry point for an aggregate runner.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np

CALLS = 50
"""The calls timed after construction."""
ROBOTS = 16
"""The fleet of the MultiRobotFilter cases."""
BEAMS = 360
NID_OFFSET = 0.05  # l [m]
SAFE_DISTANCE = 0.2  # d [m]
BUILD_LIMIT_S = 2.0
CALL_LIMIT_MS = 5.0
FLEET_CALL_LIMIT_MS = 20.0
BOUNDS = ((-0.22, -2.84), (0.22, 2.84))  # the TurtleBot3's (v, ω) limits

Call = Callable[[Any, int], Any]
"""Call number k (0-based) of a case on its filter."""


# ---------------------------------------------------------------------- inputs (plain NumPy)
def _ranges(rng: np.random.Generator, close: bool) -> np.ndarray:
    """A 360-beam scan from the centre of a box with four circles (1 % dropped beams); with
    ``close`` a circle 0.1 m from the robot (inside the safe distance)."""
    angles = -math.pi + (2.0 * math.pi / BEAMS) * np.arange(BEAMS)
    c, s = np.cos(angles), np.sin(angles)
    half = rng.uniform(1.0, 2.5, 2)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, half[0], -half[0]) / c
        ty = np.where(s > 0, half[1], -half[1]) / s
    ranges = np.minimum(np.abs(tx), np.abs(ty))
    centres = rng.uniform(-1.0, 1.0, (4, 2))
    radii = rng.uniform(0.05, 0.3, 4)
    if close:
        centres[0] = (0.35, 0.0)
        radii[0] = 0.25
    for (cx, cy), radius in zip(centres, radii, strict=True):
        along = cx * c + cy * s
        gap = along * along - (cx * cx + cy * cy - radius * radius)
        hit = (gap >= 0.0) & (along > 0.0)
        distance = along - np.sqrt(np.maximum(gap, 0.0))
        ranges = np.where(hit & (distance > 0.0), np.minimum(ranges, distance), ranges)
    ranges = ranges + rng.normal(0.0, 0.005, BEAMS)
    ranges[rng.random(BEAMS) < 0.01] = math.nan
    clipped: np.ndarray = np.clip(ranges, 0.13, None)
    return clipped


def _points(rng: np.random.Generator, close: bool) -> np.ndarray:
    """Robot-frame obstacle points: an arc ahead and scattered ones (one inside d if ``close``)."""
    angle = rng.uniform(-0.6, 0.6, 40)
    distance = rng.uniform(0.3, 0.6)
    arc = distance * np.column_stack((np.cos(angle), np.sin(angle)))
    scattered = rng.uniform(-2.0, 2.0, (20, 2))
    points = np.concatenate((arc, scattered))
    if close:
        points[0] = (0.1, 0.0)
    return points


def _nominal(rng: np.random.Generator) -> np.ndarray:
    return np.array([rng.uniform(0.05, 0.22), rng.uniform(-1.0, 1.0)])


def _close(k: int) -> bool:
    return k % 10 == 7  # every tenth call a scene inside the safe distance


# ---------------------------------------------------------------------- cases
def _lidar(**options: Any) -> Any:
    from hnbf import LidarSafetyFilter

    return LidarSafetyFilter(NID_OFFSET, SAFE_DISTANCE, input_bounds=BOUNDS, **options)


def _scan(ranges: np.ndarray, stamp: float | None = None) -> Any:
    from hnbf import LaserScan

    return LaserScan(ranges, -math.pi, 2.0 * math.pi / BEAMS, 0.12, 3.5, stamp)


def _lidar_case(path: str) -> tuple[Callable[[], Any], Call]:
    rng = np.random.default_rng(22)
    ranges = [_ranges(rng, _close(k)) for k in range(CALLS)]
    points = [_points(rng, _close(k)) for k in range(CALLS)]
    nominal = [_nominal(rng) for _ in range(CALLS)]
    velocities = [rng.normal(0.0, 0.3, p.shape) for p in points]
    sampled = path.endswith("sampled")
    options: dict[str, Any] = {"control_period": 0.02} if sampled else {}

    def build() -> Any:
        return _lidar(**options)

    if path.startswith("points"):
        return build, lambda f, k: f.filter(points[k], nominal[k])
    if path.startswith("scan"):
        return build, lambda f, k: f.filter(_scan(ranges[k], 0.01 * k), nominal[k], time=0.01 * k)
    if path.startswith("moving"):
        return build, lambda f, k: f.filter(points[k], nominal[k], velocities[k])
    if path.startswith("between"):  # the ROS node's step: a scan every 5th call, filter_at
        poses = np.cumsum(rng.normal(0.0, 0.004, (CALLS, 3)), axis=0)

        def between(f: Any, k: int) -> Any:
            if k % 5 == 0:
                f.update_scan(_scan(ranges[k], 0.01 * k), poses[k], time=0.01 * k)
            return f.filter_at(poses[k], nominal[k], time=0.01 * k)

        return build, between
    if path.startswith("batch"):
        from hnbf.robots.batch import ScanGeometry

        batch = np.stack(ranges[:ROBOTS])
        geometry = ScanGeometry(-math.pi, 2.0 * math.pi / BEAMS, 0.12, 3.5)
        u = np.stack(nominal[:ROBOTS])
        if path.startswith("batch points"):
            return build, lambda f, k: f.filter_batch(
                [points[(k + b) % CALLS] for b in range(ROBOTS)], u
            )
        return build, lambda f, k: f.filter_batch(np.roll(batch, k, axis=0), u, geometry=geometry)
    raise ValueError(path)


def _generic_case(path: str) -> tuple[Callable[[], Any], Call]:
    rng = np.random.default_rng(22)
    centres = rng.uniform(-1.5, 1.5, (8, 2))
    radii = rng.uniform(0.25, 0.45, 8)
    states, nominal = [], []
    for k in range(CALLS):
        which = k % 8
        gap = 0.01 if _close(k) else rng.uniform(0.05, 0.4)
        direction = rng.uniform(-math.pi, math.pi)
        p = centres[which] + (radii[which] + gap) * np.array(
            [math.cos(direction), math.sin(direction)]
        )
        towards = math.atan2(*(centres[which] - p)[::-1])
        if path.startswith("unicycle"):
            states.append(np.array([*p, towards + rng.normal(0.0, 0.3)]))
            nominal.append(np.array([0.22, rng.uniform(-1.0, 1.0)]))
        else:
            states.append(p)
            nominal.append(rng.uniform(0.5, 1.5) * np.array([math.cos(towards), math.sin(towards)]))
    sampled = path.endswith("sampled")

    def build() -> Any:
        import hnbf
        from hnbf.core import class_k
        from hnbf.core.barriers import DiskBarrier, MappedBarrier, OffsetPointMap
        from hnbf.core.systems import SingleIntegrator, Unicycle

        disks = hnbf.all_of(DiskBarrier(c, r) for c, r in zip(centres, radii, strict=True))
        options: dict[str, Any] = {"control_period": 0.02} if sampled else {}
        if path.startswith("unicycle"):
            from hnbf.robots.unicycle import NearIdentityDiffeomorphism

            return hnbf.SafetyFilter(
                Unicycle(), MappedBarrier(disks, OffsetPointMap(NID_OFFSET)),
                alpha=class_k.cubic(100.0), eps=0.05,
                weight=NearIdentityDiffeomorphism(NID_OFFSET).L_inv,
                input_bounds=BOUNDS, on_infeasible="relax", **options,
            )  # fmt: skip
        return hnbf.SafetyFilter(
            SingleIntegrator(2), disks, alpha=class_k.linear(1.0), eps=0.3,
            input_bounds=((-1.5, -1.5), (1.5, 1.5)), on_infeasible="relax", **options,
        )  # fmt: skip

    return build, lambda f, k: f.filter(states[k], nominal[k])


def _fleet_case(path: str) -> tuple[Callable[[], Any], Call]:
    rng = np.random.default_rng(22)
    grid = np.stack(np.meshgrid(np.linspace(-1.5, 1.5, 4), np.linspace(-1.5, 1.5, 4)), -1)
    base = grid.reshape(-1, 2)
    states, nominal, ranges, points = [], [], [], []
    for k in range(CALLS):
        xy = base + rng.normal(0.0, 0.08, base.shape)
        if _close(k):
            xy[1] = xy[0] + (0.3, 0.0)  # two robots closer than d_ij
        states.append(np.column_stack((xy, rng.uniform(-math.pi, math.pi, ROBOTS))))
        nominal.append(
            np.column_stack((rng.uniform(0.05, 0.22, ROBOTS), rng.uniform(-1, 1, ROBOTS)))
        )
        ranges.append(np.stack([_ranges(rng, _close(k) and i == 0) for i in range(ROBOTS)]))
        points.append([_points(rng, _close(k) and i == 0) for i in range(ROBOTS)])
    mode: Literal["centralized", "decentralized"] = (
        "decentralized" if "decentralized" in path else "centralized"
    )
    sampled = path.endswith("sampled")

    def build() -> Any:
        from hnbf import MultiRobotFilter

        options: dict[str, Any] = {"control_period": 0.02} if sampled else {}
        return MultiRobotFilter(
            ROBOTS, nid_offset=NID_OFFSET, safe_distance=SAFE_DISTANCE / 2, input_bounds=BOUNDS,
            mode=mode, max_message_age=None, **options,
        )  # fmt: skip

    if path.startswith("points"):
        return build, lambda f, k: f.filter(states[k], nominal[k], points=points[k])
    if path.startswith("scans"):

        def scans(f: Any, k: int) -> Any:
            return f.filter(states[k], nominal[k], scans=[_scan(row) for row in ranges[k]])

        return build, scans
    return build, lambda f, k: f.filter(states[k], nominal[k])


CASES: dict[str, tuple[str, Callable[[str], tuple[Callable[[], Any], Call]], str]] = {
    "lidar points": ("LidarSafetyFilter", _lidar_case, "points"),
    "lidar scan": ("LidarSafetyFilter", _lidar_case, "scan"),
    "lidar moving points": ("LidarSafetyFilter", _lidar_case, "moving"),
    "lidar between scans": ("LidarSafetyFilter", _lidar_case, "between"),
    "lidar batch ranges": ("LidarSafetyFilter", _lidar_case, "batch"),
    "lidar batch points": ("LidarSafetyFilter", _lidar_case, "batch points"),
    "lidar scan sampled": ("LidarSafetyFilter", _lidar_case, "scan sampled"),
    "lidar points sampled": ("LidarSafetyFilter", _lidar_case, "points sampled"),
    "generic R² disks": ("SafetyFilter", _generic_case, "integrator"),
    "generic unicycle disks": ("SafetyFilter", _generic_case, "unicycle"),
    "generic R² disks sampled": ("SafetyFilter", _generic_case, "integrator sampled"),
    "16 robots alone": ("MultiRobotFilter", _fleet_case, "none"),
    "16 robots points": ("MultiRobotFilter", _fleet_case, "points"),
    "16 robots scans": ("MultiRobotFilter", _fleet_case, "scans"),
    "16 robots scans decentralized": ("MultiRobotFilter", _fleet_case, "scans decentralized"),
    "16 robots points sampled": ("MultiRobotFilter", _fleet_case, "points sampled"),
    "16 robots scans sampled": ("MultiRobotFilter", _fleet_case, "scans sampled"),
}
"""Name → (filter class, case builder, path): every path a robot's first calls may take."""

QUICK = ("lidar scan", "generic R² disks", "16 robots points")
"""The cases of ``--quick``."""


# ---------------------------------------------------------------------- one fresh process
def _watch_overloads() -> list[str]:
    """Record every numba overload added from now on (compiled or loaded from the cache)."""
    added: list[str] = []
    try:
        from numba.core.dispatcher import Dispatcher
    except ImportError:
        return added
    original = Dispatcher.add_overload

    def add_overload(self: Any, cres: Any) -> None:
        added.append(getattr(self.py_func, "__qualname__", "?"))
        original(self, cres)

    Dispatcher.add_overload = add_overload  # type: ignore[method-assign]
    return added


def measure(name: str, calls: int = CALLS) -> dict[str, Any]:
    """Run case ``name`` in this process (meant to be a fresh one): its timings and what its
    calls compiled or imported."""
    kind, case, path = CASES[name]
    build, call = case(path)  # the inputs: NumPy only
    started = time.perf_counter()
    import hnbf  # noqa: F401

    imported = time.perf_counter() - started
    added = _watch_overloads()
    started = time.perf_counter()
    flt = build()
    built = time.perf_counter() - started
    before_modules = set(sys.modules)
    before_overloads = len(added)
    times: list[float] = []
    for k in range(calls):
        started = time.perf_counter()
        call(flt, k)
        times.append(time.perf_counter() - started)
    slowest = int(np.argmax(times))
    return {
        "case": name,
        "filter": kind,
        "import_s": imported,
        "build_s": built,
        "first_ms": times[0] * 1e3,
        "max_ms": times[slowest] * 1e3,
        "max_call": slowest,
        "median_us": float(np.median(times)) * 1e6,
        "build_overloads": before_overloads,
        "call_overloads": sorted(set(added[before_overloads:])),
        "call_imports": sorted(m for m in set(sys.modules) - before_modules if "." not in m),
        # A batch call filters ROBOTS robots at once: the 16-robot limit, as the fleet's.
        "limit_ms": (
            FLEET_CALL_LIMIT_MS if kind == "MultiRobotFilter" or "batch" in name else CALL_LIMIT_MS
        ),
    }


def _fresh(name: str) -> dict[str, Any]:
    """:func:`measure` in a new Python process."""
    root = Path(__file__).resolve().parents[1]
    environment = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]),
    }
    completed = subprocess.run(
        [sys.executable, "-m", "benchmarks.first_calls", "--measure", name],
        capture_output=True, text=True, check=False, cwd=root, env=environment,
    )  # fmt: skip
    if completed.returncode:
        return {"case": name, "error": completed.stderr.strip().splitlines()[-1]}
    result: dict[str, Any] = json.loads(completed.stdout.strip().splitlines()[-1])
    return result


def run(
    out_dir: Path | None = None, *, cases: tuple[str, ...] | None = None, repeat: int = 1
) -> list[dict[str, Any]]:
    """Every case (or ``cases``) in its own fresh process, ``repeat`` times (the last kept).

    Returns:
        One dict per case (see :func:`measure`), with ``ok``: build and slowest call within
        the limits of issue 22.
    """
    from benchmarks.common import write_results

    rows = []
    for name in cases or tuple(CASES):
        for _ in range(max(1, repeat)):
            row = _fresh(name)
        row["ok"] = "error" not in row and (
            row["build_s"] <= BUILD_LIMIT_S and row["max_ms"] <= row["limit_ms"]
        )
        rows.append(row)
    write_results(out_dir, "first_calls", rows, markdown_table(rows))
    return rows


def markdown_table(rows: list[dict[str, Any]]) -> str:
    """The table of :func:`run`."""
    lines = [
        f"| case | import [s] | build [s] | first call [ms] | slowest of {CALLS} [ms] (call) "
        "| median [µs] | compiled or loaded in the calls | imported in the calls | |",
        "|---|---:|---:|---:|---:|---:|---|---|---|",
    ]
    for row in rows:
        if "error" in row:
            lines.append(f"| {row['case']} | failed: {row['error']} |||||||")
            continue
        lines.append(
            f"| {row['case']} | {row['import_s']:.2f} | {row['build_s']:.2f} | "
            f"{row['first_ms']:.2f} | {row['max_ms']:.2f} ({row['max_call']}) | "
            f"{row['median_us']:.0f} | {', '.join(row['call_overloads']) or '—'} | "
            f"{', '.join(row['call_imports']) or '—'} | {'ok' if row['ok'] else 'over'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Command line: ``--measure NAME`` (one case here, JSON), else the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for json and md")
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    parser.add_argument("--case", action="append", choices=tuple(CASES), help="a case (repeatable)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per case (the last kept)")
    parser.add_argument("--measure", choices=tuple(CASES), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(args.measure)))  # the parent reads this line
        return 0
    cases = tuple(args.case) if args.case else (QUICK if args.quick else None)
    print(markdown_table(run(args.out, cases=cases, repeat=args.repeat)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
