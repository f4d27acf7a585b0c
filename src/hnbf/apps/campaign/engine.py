"""The campaign engine: runs of a :class:`~hnbf.apps.campaign.spec.CampaignSpec` as independent
tasks.

:func:`execute_run` is the task: a top-level function of one
:class:`~hnbf.apps.campaign.spec.RunSpec` that builds the scenario, applies the cell's parameters,
simulates and returns one row of :data:`RESULT_COLUMNS`. It never raises: a run that fails
is a row with its ``error`` and ``traceback``. :func:`run_spec_campaign` sends the runs to a
scheduler and appends each row to ``results.csv`` the moment it comes back, so the table on
disk grows run by run and survives an interrupted campaign:

* ``scheduler="local"``: a ``concurrent.futures.ProcessPoolExecutor`` on this machine;
* ``scheduler="dask"``: ``dask.distributed`` (the ``hnbf[dask]`` extra): the cluster at
  ``address`` (``tcp://HOST:PORT``), or a ``LocalCluster`` started and closed here. Dask's
  scheduler retries a task whose worker died, so a killed worker loses no run.

With ``resume=True`` the rows already in ``results.csv`` are kept (a torn last line is
dropped) and only the missing runs are sent; every run is written at most once, keyed by its
``run_id``, so a campaign interrupted and resumed, or one that lost a worker, ends with
every run exactly once. The engine schedules nothing itself: no queue, no RPC of its own.
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import socket
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from dataclasses import replace as _replace
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hnbf.apps.campaign.spec import CampaignSpec, RunSpec
from hnbf.errors import InvalidParameterError

__all__ = [
    "PARAMETER_COLUMNS",
    "RESULT_COLUMNS",
    "SCHEDULERS",
    "CampaignRun",
    "ResultsTable",
    "build_run_scenario",
    "execute_run",
    "read_results",
    "run_spec_campaign",
]

logger = logging.getLogger(__name__)

SCHEDULERS = ("local", "dask")
"""The values of ``--scheduler``."""

PARAMETER_COLUMNS = (
    "mode",
    "controller",
    "nominal_kind",
    "eps",
    "gamma",
    "safe_distance",
    "nid_offset",
    "dt",
    "control_period",
    "latency",
    "lidar_period",
    "noise_std",
    "dropout",
    "duration",
    "robot_radius",
    "beams",
    "obstacles",
    "waypoints_total",
)
"""The run's full parameters, as applied (swept or the scenario's own)."""

OUTCOME_COLUMNS = (
    "collided",
    "min_h",
    "min_clearance",
    "mean_intervention",
    "mean_intervention_p",
    "intervention_rate",
    "relaxed_steps",
    "recovering_steps",
    "jump_violations",
    "waypoints_reached",
    "reachable_waypoints",
    "stalled",
    "stall_time",
    "deadlock",
    "outcome",
    "final_time",
    "steps",
    "wall_time",
    "host",
    "error",
    "traceback",
)

RESULT_COLUMNS = (
    "run",
    "run_id",
    "cell",
    "scenario",
    "scenario_seed",
    "seed",
    "hnbf_version",
    *PARAMETER_COLUMNS,
    *OUTCOME_COLUMNS,
)
"""The columns of ``results.csv``, one row per run (documented in docs/campaigns.md)."""

_INT = {"run", "scenario_seed", "seed", "beams", "obstacles", "waypoints_total"}
_INT |= {"relaxed_steps", "recovering_steps", "jump_violations", "waypoints_reached"}
_INT |= {"reachable_waypoints", "steps"}
_BOOL = {"collided", "stalled", "deadlock"}
_FLOAT = {
    "eps",
    "gamma",
    "safe_distance",
    "nid_offset",
    "dt",
    "control_period",
    "latency",
    "lidar_period",
    "noise_std",
    "dropout",
    "duration",
    "robot_radius",
    "min_h",
    "min_clearance",
    "mean_intervention",
    "mean_intervention_p",
    "intervention_rate",
    "stall_time",
    "final_time",
    "wall_time",
}
VOLATILE_COLUMNS = ("wall_time", "host")
"""Columns that differ between two executions of the same run."""


# ---------------------------------------------------------------------- one run
def build_run_scenario(run: RunSpec) -> tuple[Any, Any]:
    """The scenario of ``run`` with its cell applied, and its nominal controller override.

    Returns:
        (scenario, controller): the :class:`~hnbf.apps.sim.scenario.Scenario` and a fresh
        nominal callable for the random generator's non-waypoint kinds (None otherwise).

    Raises:
        ScenarioError: when the cell's values make an impossible scenario (d < r + l).
    """
    from hnbf.apps.sim.random_scenarios import random_scenario

    controller = None
    kind = "waypoint"
    if run.scenario is not None:
        scenario = run.scenario
    else:
        assert run.generator is not None
        assert run.scenario_seed is not None
        case = random_scenario(run.scenario_seed, run.generator)
        scenario, kind = case.scenario, case.controller
        controller = case.nominal
    values = dict(run.cell)
    robot = _replace(scenario.robot, nid_offset=values.get("nid_offset", scenario.robot.nid_offset))
    filter_ = _replace(
        scenario.filter,
        eps=values.get("eps", scenario.filter.eps),
        gamma=values.get("gamma", scenario.filter.gamma),
        safe_distance=values.get("safe_distance", scenario.filter.safe_distance),
        control_period=_control_period(values, scenario.filter.control_period),
    )
    lidar = _replace(
        scenario.lidar,
        period=values.get("lidar_period", scenario.lidar.period),
        noise_std=values.get("noise_std", scenario.lidar.noise_std),
        dropout=values.get("dropout", scenario.lidar.dropout),
        seed=run.seed,
    )
    sim = _replace(
        scenario.sim,
        dt=values.get("dt", scenario.sim.dt),
        duration=scenario.sim.duration if run.duration is None else run.duration,
        stall_window=run.stall_window,
        stall_progress=run.stall_progress,
    )
    nominal = _replace(scenario.controller, type=values.get("controller", scenario.controller.type))
    scenario = scenario.replace(
        robot=robot, filter=filter_, lidar=lidar, sim=sim, controller=nominal
    )
    fresh = None if kind == "waypoint" or controller is None else controller()
    return scenario, (kind, fresh)


def _control_period(values: dict[str, Any], own: float | None) -> float | None:
    """``[filter] control_period`` of a cell: ``"dt"`` is None (the run's dt), ``"none"`` 0
    (the continuous-time filter), a number itself; the scenario's own when not swept."""
    if "control_period" not in values:
        return own
    value = values["control_period"]
    if value == "dt":
        return None
    return 0.0 if value == "none" else float(value)


def _version() -> str:
    from hnbf import __version__

    return str(__version__)


def execute_run(run: RunSpec) -> dict[str, Any]:
    """Run one campaign run; return its row (keys :data:`RESULT_COLUMNS`). Never raises.

    An exception anywhere (building the scenario, planning, the filter) is caught and the row
    carries ``error`` (type and message) and ``traceback``, with empty outcome columns.
    """
    from hnbf.apps.campaign import classify, reachable_waypoints
    from hnbf.apps.sim.simulate import simulate

    values = dict(run.cell)
    mode = values.get("mode", "filtered")
    row: dict[str, Any] = dict.fromkeys(RESULT_COLUMNS)
    row.update(
        run=run.index,
        run_id=run.run_id,
        cell=run.cell_key,
        scenario=run.scenario_label,
        scenario_seed=run.scenario_seed,
        seed=run.seed,
        hnbf_version=_version(),
        mode=mode,
        host=f"{socket.gethostname()}:{os.getpid()}",
        error="",
        traceback="",
    )
    started = time.perf_counter()
    try:
        scenario, (kind, controller) = build_run_scenario(run)
        robot, filter_, lidar, sim = scenario.robot, scenario.filter, scenario.lidar, scenario.sim
        row.update(
            controller=scenario.controller.type,
            nominal_kind=kind,
            eps=filter_.eps,
            gamma=filter_.gamma,
            safe_distance=filter_.safe_distance,
            nid_offset=robot.nid_offset,
            dt=sim.dt,
            control_period=scenario.control_period or 0.0,  # 0: the continuous-time filter
            latency=filter_.latency,
            lidar_period=lidar.period,
            noise_std=lidar.noise_std,
            dropout=lidar.dropout,
            duration=sim.duration,
            robot_radius=robot.radius,
            beams=lidar.beams,
            obstacles=len(scenario.obstacles),
            waypoints_total=len(scenario.controller.waypoints),
        )
        reachable = reachable_waypoints(scenario, run.grid_cell)
        result = simulate(scenario, nominal_only=mode == "nominal", controller=controller)
        outcome = classify(result, reachable) if controller is None else _other(result)
        change = result.inputs - result.nominal_inputs
        gap = np.hypot(change[:, 0], change[:, 1])
        # ṗ = R(θ) diag(1, l) u: the change of the NID point's velocity [m/s]
        gap_p = np.hypot(change[:, 0], robot.nid_offset * change[:, 1])
        row.update(
            collided=bool(result.collided),
            min_h=float(result.min_h),
            min_clearance=float(result.min_clearance),
            mean_intervention=float(np.mean(gap)) if gap.size else 0.0,
            mean_intervention_p=float(np.mean(gap_p)) if gap.size else 0.0,
            intervention_rate=float(np.mean(gap > 1e-6)) if gap.size else 0.0,
            relaxed_steps=int(result.relaxed_steps),
            recovering_steps=int(result.recovering_steps),
            jump_violations=int(result.jump_violations),
            waypoints_reached=int(result.waypoints_reached),
            reachable_waypoints=int(sum(reachable)),
            stalled=bool(result.stalled),
            stall_time=result.stall_time,
            deadlock=outcome == "deadlock",
            outcome=outcome,
            final_time=float(result.final_time),
            steps=int(result.steps),
        )
    except Exception as error:
        logger.warning("run %s (%s) failed: %s", run.index, run.scenario_label, error)
        row["error"] = f"{type(error).__name__}: {error}"
        row["traceback"] = traceback.format_exc()
    row["wall_time"] = time.perf_counter() - started
    return row


def _other(result: Any) -> str:
    """The outcome of a run of a nominal without waypoints (charge, random, spin)."""
    return "collided" if result.collided else "timeout"


# ---------------------------------------------------------------------- the table on disk
def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)  # round-trips exactly
    return str(value)


def _parse(name: str, text: str) -> Any:
    if text == "" and name not in ("error", "traceback", "cell", "scenario"):
        return None
    if name in _BOOL:
        return text == "true"
    if name in _INT:
        return int(text)
    if name in _FLOAT:
        return float(text)
    return text


def read_results(path: str | Path) -> list[dict[str, Any]]:
    """The complete rows of a ``results.csv``, typed, in file order.

    A row that an interruption tore (no final newline, a quoted field left open, too few
    fields) is dropped.

    Raises:
        InvalidParameterError: if the header is not :data:`RESULT_COLUMNS`.
    """
    file = Path(path)
    text = file.read_text(encoding="utf-8")
    if not text:
        return []
    complete = text if text.endswith("\n") else text[: text.rfind("\n") + 1]
    # strict: a row torn inside a quoted field (a traceback's lines) ends the data
    reader = csv.reader(io.StringIO(complete, newline=""), strict=True)
    try:
        header = next(reader)
    except (StopIteration, csv.Error):
        return []
    if tuple(header) != RESULT_COLUMNS:
        raise InvalidParameterError(
            f"{file}: got columns {header[:4]}..., expected the results.csv columns "
            f"{list(RESULT_COLUMNS[:4])}..."
        )
    rows = []
    while True:
        try:
            fields_ = next(reader)
        except (StopIteration, csv.Error):
            break
        if len(fields_) != len(RESULT_COLUMNS):
            continue
        rows.append(
            {name: _parse(name, value) for name, value in zip(RESULT_COLUMNS, fields_, strict=True)}
        )
    return rows


class ResultsTable:
    """``results.csv``, appended to one row at a time (flushed), each ``run_id`` at most once.

    Args:
        path: the file.
        resume: keep the complete rows already there (rewritten without a torn last line or
            duplicates); otherwise the file must not hold any run yet.

    Attributes:
        done: the ``run_id`` of every row in the file.

    Raises:
        InvalidParameterError: without ``resume``, when the file already holds runs.
    """

    def __init__(self, path: str | Path, *, resume: bool) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        kept: list[dict[str, Any]] = []
        if self.path.exists():
            existing = read_results(self.path)
            if existing and not resume:
                raise InvalidParameterError(
                    f"{self.path}: got {len(existing)} runs already there, expected an empty "
                    "output folder; pass --resume to finish that campaign, or another --out"
                )
            seen: set[str] = set()
            for row in existing:
                if row["run_id"] not in seen:
                    seen.add(row["run_id"])
                    kept.append(row)
        temporary = self.path.with_suffix(".csv.tmp")
        with temporary.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(RESULT_COLUMNS)
            for row in kept:
                writer.writerow([_text(row.get(name)) for name in RESULT_COLUMNS])
        os.replace(temporary, self.path)
        self.done: set[str] = {row["run_id"] for row in kept}
        self._handle: TextIO = self.path.open("a", newline="", encoding="utf-8")
        self._writer = csv.writer(self._handle)

    def append(self, row: dict[str, Any]) -> bool:
        """Write ``row`` unless its run is there already; True when it was written."""
        if row["run_id"] in self.done:
            return False
        self._writer.writerow([_text(row.get(name)) for name in RESULT_COLUMNS])
        self._handle.flush()
        self.done.add(row["run_id"])
        return True

    def close(self) -> None:
        """Close the file."""
        self._handle.close()

    def __enter__(self) -> ResultsTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------- schedulers
def _local(runs: Sequence[RunSpec], workers: int | None) -> Iterator[dict[str, Any]]:
    """Rows as they finish, from a process pool on this machine."""
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        pending: set[Future[dict[str, Any]]] = {pool.submit(execute_run, run) for run in runs}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask(
    runs: Sequence[RunSpec], address: str | None, workers: int | None
) -> Iterator[dict[str, Any]]:
    """Rows as they finish, from a Dask cluster (at ``address``, or a LocalCluster here)."""
    import importlib

    try:
        distributed: Any = importlib.import_module("dask.distributed")  # untyped package
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise InvalidParameterError(
            "scheduler: got 'dask', expected dask.distributed installed: pip install 'hnbf[dask]'"
        ) from error
    if not logger.isEnabledFor(logging.INFO):
        # Dask logs every scheduler, nanny and connection event at INFO (about 30 lines for
        # a LocalCluster); hnbf's --verbose lets them through, the default shows warnings.
        logging.getLogger("distributed").setLevel(logging.WARNING)
    cluster = None
    if address is None:
        cluster = distributed.LocalCluster(
            n_workers=workers or os.cpu_count() or 1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
        )
        client = distributed.Client(cluster)
    else:
        client = distributed.Client(address)
    try:
        keys = [f"hnbf-run-{run.run_id}" for run in runs]
        futures = client.map(execute_run, list(runs), key=keys, pure=False)
        for future in distributed.as_completed(futures):
            yield future.result()
            future.release()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------- the campaign
@dataclass(frozen=True)
class CampaignRun:
    """What :func:`run_spec_campaign` did.

    Attributes:
        spec: the campaign.
        results: the path of ``results.csv``.
        total: runs in the campaign.
        skipped: runs already in the table (``resume``).
        executed: runs executed and written now.
        wall_time: duration [s].
    """

    spec: CampaignSpec
    results: Path
    total: int
    skipped: int
    executed: int
    wall_time: float

    @property
    def runs_per_second(self) -> float:
        """Runs executed now per wall-clock second."""
        return self.executed / self.wall_time if self.wall_time > 0 else math.nan


def run_spec_campaign(
    spec: CampaignSpec,
    out_dir: str | Path,
    *,
    scheduler: str = "local",
    address: str | None = None,
    workers: int | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    runs: Iterable[RunSpec] | None = None,
) -> CampaignRun:
    """Run every run of ``spec`` not yet in ``out_dir/results.csv``, streaming the rows.

    Args:
        spec: the campaign (:func:`hnbf.apps.campaign.spec.load_spec`).
        out_dir: the output folder; ``results.csv`` goes there.
        scheduler: ``"local"`` (processes on this machine) or ``"dask"``.
        address: the Dask scheduler ``tcp://HOST:PORT``; None starts a ``LocalCluster``.
        workers: processes (local pool or LocalCluster; None: one per core).
        resume: keep the runs already in ``results.csv`` and run only the others.
        progress: called as ``progress(done, total)`` after each row is written, done
            counting the resumed rows.
        runs: the runs to do (default ``spec.runs()``).

    Returns:
        The :class:`CampaignRun`; :func:`hnbf.apps.campaign.report.write_report` turns the table
        into summary.json, report.md and figures.

    Raises:
        InvalidParameterError: for an unknown scheduler, an ``address`` without Dask, bad
            ``workers``, or a non-empty table without ``resume``.
    """
    if scheduler not in SCHEDULERS:
        raise InvalidParameterError(f"scheduler: got {scheduler!r}, expected 'local' or 'dask'")
    if address is not None and scheduler != "dask":
        raise InvalidParameterError(
            f"address: got {address!r} with scheduler {scheduler!r}, expected scheduler 'dask'"
        )
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InvalidParameterError(f"workers: got {workers!r}, expected an integer ≥ 1")
    plan = list(spec.runs() if runs is None else runs)
    started = time.perf_counter()
    out = Path(out_dir)
    with ResultsTable(out / "results.csv", resume=resume) as table:
        known = {run.run_id for run in plan}
        foreign = table.done - known
        if foreign:
            raise InvalidParameterError(
                f"{table.path}: got {len(foreign)} runs of another campaign, expected only "
                f"runs of {spec.source}; use another --out"
            )
        todo = [run for run in plan if run.run_id not in table.done]
        skipped = len(plan) - len(todo)
        executed = 0
        if todo:
            rows = _local(todo, workers) if scheduler == "local" else _dask(todo, address, workers)
            for row in rows:
                if table.append(row):
                    executed += 1
                    if progress is not None:
                        progress(skipped + executed, len(plan))
    return CampaignRun(
        spec=spec,
        results=out / "results.csv",
        total=len(plan),
        skipped=skipped,
        executed=executed,
        wall_time=time.perf_counter() - started,
    )
