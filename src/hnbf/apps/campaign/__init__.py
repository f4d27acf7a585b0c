"""Falsification campaigns: many random scenarios, filtered and nominal-only, in parallel.

:func:`run_campaign` draws ``n`` random scenarios (:mod:`hnbf.apps.sim.random_scenarios`, one
integer seed each), runs every one twice, with the LIDAR safety filter and with the nominal
waypoint controller alone, and collects one row per scenario: the drawn parameters, and for
both runs whether the robot collided, min_t h(p(t), t), the smallest true clearance, the
relaxed steps, the recovering steps (h < 0), the inadmissible jumps, the waypoints reached,
whether and when it stalled, the outcome and the final time.

The runs go through any executor with the ``concurrent.futures.Executor.map`` signature:
``ProcessPoolExecutor`` (the default, on the local cores), ``ThreadPoolExecutor``, a Dask
``Client.get_executor()``, or an adapter for another scheduler (docs/reliability.md shows one
for Ray). Each task is a top-level function of a seed and a picklable config, so it travels.

Liveness is reported next to safety. A run *stalled* when the simulator saw it make less
than ``stall_progress`` of progress towards its waypoint over ``stall_window`` seconds
(:func:`hnbf.apps.sim.simulate.stall_steps`, the ``stalled`` of ``summary.json``); the
``stalled`` column counts every such run, including one that got going again. The outcome
of a run is, first match wins:

* ``"collided"``: the true clearance went below 0;
* ``"reached"``: every waypoint was reached (perhaps after a stall);
* ``"deadlock"``: the run hit the time limit still stalled, and the waypoint it was heading
  for is reachable (a path for p with clearance ≥ d exists, certified on a grid,
  :func:`reachable_waypoints`): the robot is stuck short of a reachable goal;
* ``"unreachable"``: the time limit, and no path to that waypoint could be certified;
* ``"timeout"``: the time limit, a path certified, and the robot not stalled at the end
  (still making progress, too slowly).

So a deadlock is a stall that lasts to the end in front of a goal that could be reached; the
stall alone says nothing about the map. Stalls are judged for the waypoint controller only:
the other nominal controllers head for no waypoint, so their runs never stall or deadlock.

Usage::

    from concurrent.futures import ThreadPoolExecutor
    from hnbf.apps.campaign import run_campaign

    with ThreadPoolExecutor(2) as pool:
        result = run_campaign(4, executor=pool, seed=1)
    print(result.format_summary())
    result.write("out/campaign")
"""

from __future__ import annotations

import csv
import json
import logging
import math
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from dataclasses import replace as _replace
from itertools import repeat
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hnbf._typing import FloatArray
from hnbf._validation import as_integer, as_scalar
from hnbf.apps.sim.random_scenarios import RandomScenarioConfig, random_scenario
from hnbf.apps.sim.scenario import DEFAULT_STALL_PROGRESS, DEFAULT_STALL_WINDOW, Scenario
from hnbf.apps.sim.simulate import SimulationResult, simulate
from hnbf.errors import HNBFError
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

__all__ = [
    "CSV_COLUMNS",
    "OUTCOMES",
    "CampaignConfig",
    "CampaignResult",
    "Executor",
    "classify",
    "reachable_waypoints",
    "run_campaign",
    "run_scenario",
    "scenario_seeds",
]

logger = logging.getLogger(__name__)

OUTCOMES = ("reached", "collided", "deadlock", "timeout", "unreachable")
"""The outcomes of one run (see the module docstring for the definitions)."""

PARAMETER_COLUMNS = (
    "controller",
    "obstacles",
    "requested_obstacles",
    "waypoints",
    "robot_radius",
    "nid_offset",
    "safe_distance",
    "eps",
    "gamma",
    "dt",
    "lidar_period",
    "beams",
    "duration",
)
RUN_COLUMNS = (
    "collided",
    "min_h",
    "min_clearance",
    "relaxed_steps",
    "recovering_steps",
    "jump_violations",
    "waypoints_reached",
    "waypoints_total",
    "stalled",
    "stall_time",
    "deadlock",
    "outcome",
    "final_time",
    "wall_time",
)
CSV_COLUMNS = (
    "index",
    "seed",
    *PARAMETER_COLUMNS,
    "reachable_waypoints",
    *(f"filtered_{name}" for name in RUN_COLUMNS),
    *(f"nominal_{name}" for name in RUN_COLUMNS),
    "error",
)
"""The columns of ``campaign.csv``: one row per scenario, both runs side by side."""

QUANTILES = (0.0, 0.01, 0.05, 0.25, 0.5, 0.75, 1.0)


class Executor(Protocol):
    """What :func:`run_campaign` needs of an executor: ``concurrent.futures.Executor.map``."""

    def map(self, fn: Callable[..., Any], /, *iterables: Iterable[Any]) -> Iterator[Any]:
        """Apply ``fn`` to the zipped ``iterables``; yield the results in order."""
        ...


@dataclass(frozen=True)
class CampaignConfig:
    """What a campaign draws and how it judges liveness.

    Attributes:
        scenario: the ranges of the random scenarios (waypoint controller, 60 s by default).
        stall_window: W [s] of the stall check, set as ``sim.stall_window`` of every
            scenario (the simulator's default, 5 s).
        stall_progress: δ [m]: a run is stalled when p got less than this closer to its
            waypoint over W (``sim.stall_progress``, default 0.05 m).
        grid_cell: cell size of the reachability grid [m].
    """

    scenario: RandomScenarioConfig = field(default_factory=RandomScenarioConfig)
    stall_window: float = DEFAULT_STALL_WINDOW
    stall_progress: float = DEFAULT_STALL_PROGRESS
    grid_cell: float = 0.025

    def __post_init__(self) -> None:
        for name in ("stall_window", "stall_progress", "grid_cell"):
            as_scalar(getattr(self, name), f"CampaignConfig.{name}", positive=True)


def scenario_seeds(seed: int, n: int) -> list[int]:
    """The integer seed of each of the ``n`` scenarios of campaign ``seed``.

    Seed k comes from ``numpy.random.SeedSequence([seed, k])``, so it depends on (seed, k)
    only: a longer campaign starts with the same scenarios.
    """
    return [int(np.random.SeedSequence([seed, k]).generate_state(1)[0]) for k in range(n)]


# ---------------------------------------------------------------------- liveness
def reachable_waypoints(scenario: Scenario, cell: float = 0.025) -> tuple[bool, ...]:
    """Whether the NID point p can provably reach each waypoint, in order, from the start.

    p is fully actuated through the NID (ṗ = R(θ) L⁻¹ u), so p can follow any path that
    keeps World.distance ≥ d. The check lays a grid of ``cell`` over the bounding box of the
    obstacles, the start and the waypoints, padded by 2d + 0.5 m. A cell is free when its
    centre has distance ≥ d + cell/√2 (so the whole cell is), and free cells connect through
    shared sides (the segment between two such centres stays in the two cells). A waypoint
    counts as reachable when a free cell connected to the start's cell has its centre within
    ``threshold`` − cell/√2 of it. The check is conservative: True means a path exists;
    False means none was found on this grid.

    Returns:
        One flag per waypoint; all False when the start's own cell is not free.
    """
    from scipy import ndimage

    world = scenario.world()
    d = scenario.filter.safe_distance
    threshold = scenario.controller.threshold
    start_p = NearIdentityDiffeomorphism(scenario.robot.nid_offset).point(scenario.robot.start)
    points = np.array([start_p, *scenario.controller.waypoints])
    if world.obstacles:
        x_min, y_min, x_max, y_max = world.bounds()
    else:
        x_min, y_min = points.min(axis=0) - 1.0
        x_max, y_max = points.max(axis=0) + 1.0
    # Paths may leave the obstacles' box (around a U, say): pad it by 2d + 0.5 m.
    pad = 2.0 * d + 0.5
    x_min, x_max = min(x_min, points[:, 0].min()) - pad, max(x_max, points[:, 0].max()) + pad
    y_min, y_max = min(y_min, points[:, 1].min()) - pad, max(y_max, points[:, 1].max()) + pad
    xs = np.arange(x_min + 0.5 * cell, x_max, cell)
    ys = np.arange(y_min + 0.5 * cell, y_max, cell)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    centres = np.column_stack((gx.ravel(), gy.ravel()))
    half_diagonal = cell / math.sqrt(2.0)
    free = (world.distances(centres) >= d + half_diagonal).reshape(gx.shape)
    labels, _ = ndimage.label(free)  # 4-connectivity by default

    def cell_of(point: FloatArray) -> tuple[int, int]:
        i = int(np.clip(np.floor((point[0] - x_min) / cell), 0, xs.size - 1))
        j = int(np.clip(np.floor((point[1] - y_min) / cell), 0, ys.size - 1))
        return i, j

    i, j = cell_of(points[0])
    start_label = int(labels[i, j])
    # p lies in its own cell, within cell/√2 of the centre: the cell must be free.
    if start_label == 0 or math.hypot(points[0, 0] - gx[i, j], points[0, 1] - gy[i, j]) > (
        half_diagonal + 1e-12
    ):
        return tuple(False for _ in scenario.controller.waypoints)
    component = labels == start_label
    reach = max(threshold - half_diagonal, 0.0)
    flags = []
    for waypoint in points[1:]:
        near = np.hypot(gx - waypoint[0], gy - waypoint[1]) <= reach
        flags.append(bool(np.any(component & near)))
    return tuple(flags)


def classify(result: SimulationResult, reachable: Sequence[bool]) -> str:
    """The outcome of one run, one of :data:`OUTCOMES` (definitions in the module docstring).

    The stall rule is the run's own (``sim.stall_window`` and ``sim.stall_progress`` of its
    scenario, :attr:`~hnbf.apps.sim.simulate.SimulationResult.stalled_at_end`).

    Args:
        result: the run.
        reachable: :func:`reachable_waypoints` of its scenario.
    """
    if result.collided:
        return "collided"
    total = len(result.scenario.controller.waypoints)
    if result.waypoints_reached >= total:
        return "reached"
    heading_for = result.waypoints_reached
    if not reachable[heading_for]:
        return "unreachable"
    return "deadlock" if result.stalled_at_end else "timeout"


def _run_row(result: SimulationResult, outcome: str) -> dict[str, Any]:
    return {
        "collided": bool(result.collided),
        "min_h": result.min_h,
        "min_clearance": result.min_clearance,
        "relaxed_steps": result.relaxed_steps,
        "recovering_steps": result.recovering_steps,
        "jump_violations": result.jump_violations,
        "waypoints_reached": int(result.waypoints_reached),
        "waypoints_total": int(result.waypoints_total),
        "stalled": result.stalled,
        "stall_time": result.stall_time,  # None (an empty cell) when it never stalled
        "deadlock": outcome == "deadlock",
        "outcome": outcome,
        "final_time": result.final_time,
        "wall_time": result.wall_time,
    }


def run_scenario(seed: int, config: CampaignConfig | None = None) -> dict[str, Any]:
    """Generate scenario ``seed``, run it filtered and nominal-only; return its CSV row.

    A failure of a run (an exception from the filter, for example) does not stop the
    campaign: the row then carries the message in ``error`` and empty run columns.
    """
    config = CampaignConfig() if config is None else config
    case = random_scenario(seed, config.scenario)
    scenario = case.scenario.replace(
        sim=_replace(
            case.scenario.sim,
            stall_window=config.stall_window,
            stall_progress=config.stall_progress,
        )
    )
    row: dict[str, Any] = {"seed": int(seed), **case.parameters(), "error": ""}
    try:
        reachable = reachable_waypoints(scenario, config.grid_cell)
        row["reachable_waypoints"] = sum(reachable)
        for prefix, nominal_only in (("filtered", False), ("nominal", True)):
            result = simulate(scenario, nominal_only=nominal_only, controller=case.nominal())
            outcome = classify(result, reachable)
            for key, value in _run_row(result, outcome).items():
                row[f"{prefix}_{key}"] = value
    except (HNBFError, ArithmeticError, ValueError, RuntimeError) as error:
        logger.warning("scenario %d failed: %s", seed, error)
        row["error"] = f"{type(error).__name__}: {error}"
    return row


# ---------------------------------------------------------------------- the campaign
@dataclass(frozen=True)
class CampaignResult:
    """The rows of a campaign and what they add up to.

    Attributes:
        rows: one dict per scenario with the keys :data:`CSV_COLUMNS`, in scenario order.
        seed: the campaign seed.
        config: the campaign configuration.
        wall_time: wall-clock duration of the campaign [s].
    """

    rows: tuple[dict[str, Any], ...]
    seed: int
    config: CampaignConfig
    wall_time: float

    def summary(self) -> dict[str, Any]:
        """The JSON-ready summary: counts, rates and the min h distribution, per mode."""
        valid = [row for row in self.rows if not row["error"]]
        summary: dict[str, Any] = {
            "scenarios": len(self.rows),
            "seed": self.seed,
            "errors": len(self.rows) - len(valid),
            "wall_time_s": self.wall_time,
            "definitions": {
                "stalled": (
                    f"at some time p got less than {self.config.stall_progress} m closer to "
                    f"its waypoint over {self.config.stall_window} s (waypoint controller "
                    "only; the run may have got going again)"
                ),
                "deadlock": (
                    f"time limit reached still stalled, the next waypoint provably reachable "
                    f"(grid {self.config.grid_cell} m, clearance d)"
                ),
                "timeout": ("time limit reached, next waypoint reachable, not stalled at the end"),
                "unreachable": "time limit reached, no path to the next waypoint certified",
                "reached": "every waypoint reached",
                "collided": "true clearance below 0",
            },
        }
        for mode in ("filtered", "nominal"):
            summary[mode] = _mode_summary(valid, mode)
        return summary

    def write(self, out_dir: str | Path) -> list[Path]:
        """Write ``campaign.csv`` and ``summary.json`` into ``out_dir``; return the paths."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        table = out / "campaign.csv"
        with table.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS, restval="")
            writer.writeheader()
            for row in self.rows:
                writer.writerow({key: _cell(row.get(key, "")) for key in CSV_COLUMNS})
        summary = out / "summary.json"
        summary.write_text(json.dumps(_json_ready(self.summary()), indent=2) + "\n")
        return [table, summary]

    def format_summary(self) -> str:
        """The summary as a few lines of text (what ``hnbf campaign`` prints)."""
        summary = self.summary()
        lines = [
            f"{summary['scenarios']} scenarios (seed {self.seed}) in {self.wall_time:.1f} s, "
            f"{summary['errors']} failed"
        ]
        for mode in ("filtered", "nominal"):
            part = summary[mode]
            if not part["runs"]:
                continue
            quantiles = part["min_h"]
            outcomes = ", ".join(f"{name} {count}" for name, count in part["outcomes"].items())
            lines += [
                f"{mode}: {part['collisions']}/{part['runs']} collided; "
                f"reached all waypoints {100 * part['reached_goal_rate']:.0f} %, "
                f"stalled {part['stalls']} ({100 * part['stall_rate']:.0f} %), "
                f"deadlock {100 * part['deadlock_rate']:.0f} %",
                f"  outcomes: {outcomes}",
                f"  min h [m²]: min {quantiles['min']:.4g}, 1 % {quantiles['q01']:.4g}, "
                f"5 % {quantiles['q05']:.4g}, median {quantiles['median']:.4g}",
                f"  relaxed steps: {part['relaxed_steps']['total']} in "
                f"{part['relaxed_steps']['runs']} runs; recovering steps (h < 0): "
                f"{part['recovering_steps']['total']} in {part['recovering_steps']['runs']} "
                "runs; inadmissible jumps: "
                f"{part['jump_violations']['total']} in {part['jump_violations']['runs']} runs",
            ]
        return "\n".join(lines)


def _quantiles(values: Sequence[float]) -> dict[str, float | None]:
    finite = np.array([v for v in values if isinstance(v, float) and math.isfinite(v)])
    names = ("min", "q01", "q05", "q25", "median", "q75", "max")
    if finite.size == 0:
        return dict.fromkeys(names, None)
    return {name: float(np.quantile(finite, q)) for name, q in zip(names, QUANTILES, strict=True)}


def _mode_summary(rows: Sequence[dict[str, Any]], mode: str) -> dict[str, Any]:
    def column(name: str) -> list[Any]:
        return [row[f"{mode}_{name}"] for row in rows]

    runs = len(rows)
    outcomes = column("outcome")
    counts = {name: outcomes.count(name) for name in OUTCOMES}

    def rate(name: str) -> float:
        return counts[name] / runs if runs else math.nan

    relaxed, jumps = column("relaxed_steps"), column("jump_violations")
    recovering = column("recovering_steps")
    stalls = sum(1 for stalled in column("stalled") if stalled)
    return {
        "runs": runs,
        "collisions": counts["collided"],
        "collision_rate": rate("collided"),
        "stalls": stalls,
        "stall_rate": stalls / runs if runs else math.nan,
        "reached_goal_rate": rate("reached"),
        "deadlock_rate": rate("deadlock"),
        "timeout_rate": rate("timeout"),
        "unreachable_rate": rate("unreachable"),
        "outcomes": counts,
        "min_h": _quantiles(column("min_h")),
        "runs_with_negative_min_h": sum(1 for v in column("min_h") if v < 0.0),
        "min_clearance": _quantiles(column("min_clearance")),
        "relaxed_steps": {"total": sum(relaxed), "runs": sum(1 for v in relaxed if v)},
        "recovering_steps": {"total": sum(recovering), "runs": sum(1 for v in recovering if v)},
        "jump_violations": {"total": sum(jumps), "runs": sum(1 for v in jumps if v)},
        "waypoints_reached": sum(column("waypoints_reached")),
        "waypoints_total": sum(column("waypoints_total")),
    }


def _cell(value: Any) -> Any:
    if isinstance(value, float):
        return f"{value:.9g}"
    return value


def _json_ready(value: Any) -> Any:
    """NaN and inf have no JSON spelling: write them as null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {key: _json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(item) for item in value]
    return value


def run_campaign(
    n: int,
    *,
    executor: Executor | None = None,
    seed: int = 0,
    workers: int | None = None,
    config: CampaignConfig | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> CampaignResult:
    """Run ``n`` random scenarios, filtered and nominal-only, on ``executor``.

    Args:
        n: number of scenarios, ≥ 1.
        executor: anything with ``map(fn, *iterables)`` like ``concurrent.futures.Executor``
            (a Dask ``Client.get_executor()`` works as is); its lifetime is the caller's.
            None: a ``ProcessPoolExecutor(workers)`` on the local cores, shut down at the end.
        seed: the campaign seed; scenario k uses ``scenario_seeds(seed, n)[k]``.
        workers: processes of the default executor (None: one per core); ignored when an
            executor is given.
        config: what to draw and how to judge liveness; :class:`CampaignConfig` by default.
        progress: called as ``progress(done, n)`` after each scenario comes back.

    Returns:
        The :class:`CampaignResult`, rows in scenario order, whatever order they ran in.

    Raises:
        InvalidParameterError: if ``n`` < 1 or ``workers`` < 1.
    """
    n = as_integer(n, "n", minimum=1)
    if workers is not None:
        workers = as_integer(workers, "workers", minimum=1)
    config = CampaignConfig() if config is None else config
    seeds = scenario_seeds(seed, n)
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []

    def collect(pool: Executor) -> None:
        for index, row in enumerate(pool.map(run_scenario, seeds, repeat(config, n))):
            rows.append({"index": index, **row})
            if progress is not None:
                progress(index + 1, n)

    if executor is None:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            collect(pool)
    else:
        collect(executor)
    return CampaignResult(
        rows=tuple(rows), seed=int(seed), config=config, wall_time=time.perf_counter() - started
    )
