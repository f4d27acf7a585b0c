"""Campaign specifications: one TOML file expands into the runs of a parameter sweep.

A campaign file names where the scenarios come from (the random generator of
:mod:`hnbf.apps.sim.random_scenarios`, or a list of scenario files) and a sweep over filter,
sensor and controller parameters; :func:`load_spec` reads it and :meth:`CampaignSpec.runs`
expands it into one :class:`RunSpec` per (cell, scenario, seed), the cells being the
Cartesian product of the swept values. Every key is documented in ``docs/campaigns.md``::

    [campaign]
    name = "eps-gamma"            # a label for the report (default: the file stem)
    duration = 10.0               # sim.duration of every run [s] (default: the scenario's)
    stall_window = 5.0            # W [s] of the stall check
    stall_progress = 0.05         # δ [m]
    grid_cell = 0.025             # cell of the reachability grid [m]

    [scenarios]
    generator = "random"          # or: files = ["../scenarios/u_trap.toml", ...]
    count = 10                    # random scenarios, seeds from scenario_seeds(seed, count)
    seed = 0

    [scenarios.random]            # optional: fields of RandomScenarioConfig
    arena = 3.0
    obstacle_count = [1, 15]

    [sweep]                       # each key a value, a list, or a range table
    eps = [0.05, 0.2, 0.5]
    gamma = { start = 1.0, stop = 1000.0, num = 4, log = true }
    dt = [0.01, 0.05]             # the simulator's control step [s]
    control_period = ["none", "dt"]  # the filter's T [s]: continuous, or = dt (or seconds)
    controller = ["waypoints", "planner"]
    seeds = 3                     # LIDAR seeds 0, 1, 2 (or a list)

The swept keys are :data:`SWEEP_KEYS`: ``eps``, ``gamma``, ``safe_distance``, ``nid_offset``,
``dt`` (the simulator's control step [s]), ``control_period`` (the filter's T [s], a number
≥ 0, ``"dt"``: the run's dt, ``"none"`` or 0: the continuous-time filter; ``[filter]
control_period`` of docs/scenarios.md), ``lidar_period`` (scan period [s]), ``noise_std`` [m],
``dropout``, ``controller`` (``"waypoints"`` or ``"planner"``), ``mode`` (``"filtered"`` or
``"nominal"``, the nominal controller alone) and ``seeds`` (the LIDAR noise seeds). A key
left out keeps each scenario's own value. A range table is ``{start, stop, num}`` (linear,
both ends included), with ``log = true`` for a geometric range, or ``{start, stop, step}``.

Errors name the file and the dotted key, as the scenario loader's do
(:class:`CampaignSpecError`, a :class:`~hnbf.errors.ScenarioError`), for example
``sweep.toml: sweep.eps[1]: got 'a' (str), expected a positive number``. A cross-key problem
of one run (a ``safe_distance`` below r + l of some scenario) is not an error of the file: that
run is recorded with its error, like any run that raises.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from hnbf.apps.sim.random_scenarios import RandomScenarioConfig
from hnbf.apps.sim.scenario import (
    CONTROLLER_TYPES,
    Scenario,
    _describe,
    _Reader,
    load_scenario,
    read_toml,
)
from hnbf.errors import ScenarioError

__all__ = [
    "MODES",
    "SWEEP_KEYS",
    "CampaignSpec",
    "CampaignSpecError",
    "RunSpec",
    "load_spec",
    "spec_from_dict",
]

MODES = ("filtered", "nominal")
"""The values of the ``mode`` axis: with the safety filter, or the nominal controller alone."""

SWEEP_KEYS = (
    "eps",
    "gamma",
    "safe_distance",
    "nid_offset",
    "dt",
    "control_period",
    "lidar_period",
    "noise_std",
    "dropout",
    "controller",
    "mode",
)
"""The parameters a ``[sweep]`` table may list (``seeds`` besides), in the cells' order."""

_NUMBER_RULES: Mapping[str, tuple[str, str]] = {
    "eps": ("positive", ""),
    "gamma": ("positive", ""),
    "safe_distance": ("positive", " [m]"),
    "nid_offset": ("positive", " [m]"),
    "dt": ("positive", " [s]"),
    "lidar_period": ("positive", " [s]"),
    "noise_std": ("nonnegative", " [m]"),
    "dropout": ("probability", ""),
}


class CampaignSpecError(ScenarioError):
    """A campaign file that cannot be read or holds a bad key (names the file and the key)."""


class _Table(_Reader):
    """The scenario loader's typed table access, raising :class:`CampaignSpecError`."""

    def __init__(self, data: Any, path: str, source: str) -> None:
        try:
            super().__init__(data, path, source)
        except ScenarioError as error:  # not a table
            raise CampaignSpecError(str(error)) from None

    def fail(self, name: str, message: str) -> CampaignSpecError:
        return CampaignSpecError(f"{self.source}: {self.key(name)}: {message}")

    def finish(self, known: Sequence[str] = ()) -> None:
        self.used.update(known)
        super().finish()


def _number(value: Any, rule: str, unit: str, fail: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"got {_describe(value)}, expected a {rule} number{unit}")
    try:
        number = float(value)
    except OverflowError:
        raise fail(f"got an integer of {int(value).bit_length()} bits, expected a number") from None
    if not math.isfinite(number):
        raise fail(f"got {number}, expected a finite number{unit}")
    if rule == "positive" and number <= 0.0:
        raise fail(f"got {number}, expected a positive number{unit}")
    if rule == "nonnegative" and number < 0.0:
        raise fail(f"got {number}, expected a non-negative number{unit}")
    if rule == "probability" and not 0.0 <= number < 1.0:
        raise fail(f"got {number}, expected a probability in [0, 1)")
    return number


def _values(table: _Table, name: str) -> tuple[Any, ...]:
    """The values of one sweep key: a scalar, a list or a range table."""
    value = table.raw(name)
    key = table.key(name)

    def fail_at(suffix: str = "") -> Any:
        return lambda message: CampaignSpecError(f"{table.source}: {key}{suffix}: {message}")

    if name == "control_period":
        items = value if isinstance(value, list) else [value]
        if not items:
            raise fail_at()("got an empty list, expected at least one value")
        periods: list[Any] = []
        for k, item in enumerate(items):
            fail = fail_at(f"[{k}]" if isinstance(value, list) else "")
            if isinstance(item, str) and item not in ("none", "dt"):
                raise fail(
                    f"got {_describe(item)}, expected a number ≥ 0 [s], 'dt' (the run's dt) "
                    "or 'none' (the continuous-time filter)"
                )
            periods.append(
                item if isinstance(item, str) else _number(item, "nonnegative", " [s]", fail)
            )
        return tuple(dict.fromkeys(periods))
    if name in ("controller", "mode"):
        choices = CONTROLLER_TYPES if name == "controller" else MODES
        items = value if isinstance(value, list) else [value]
        if not items:
            raise fail_at()("got an empty list, expected at least one value")
        for k, item in enumerate(items):
            if item not in choices:
                options = ", ".join(repr(c) for c in choices)
                raise fail_at(f"[{k}]" if isinstance(value, list) else "")(
                    f"got {_describe(item)}, expected one of {options}"
                )
        return tuple(dict.fromkeys(items))
    rule, unit = _NUMBER_RULES[name]
    if isinstance(value, Mapping):
        return _range(value, rule, unit, key, table.source)
    if isinstance(value, list):
        if not value:
            raise fail_at()("got an empty list, expected at least one value")
        numbers = [_number(item, rule, unit, fail_at(f"[{k}]")) for k, item in enumerate(value)]
        return tuple(dict.fromkeys(numbers))
    return (_number(value, rule, unit, fail_at()),)


def _range(data: Mapping[str, Any], rule: str, unit: str, key: str, source: str) -> tuple[Any, ...]:
    table = _Table(data, key, source)
    start = _number(table.raw("start"), rule, unit, lambda m: table.fail("start", m))
    stop = _number(table.raw("stop"), rule, unit, lambda m: table.fail("stop", m))
    log = table.raw("log", False)
    if not isinstance(log, bool):
        raise table.fail("log", f"got {_describe(log)}, expected true or false")
    num, step = table.raw("num"), table.raw("step")
    table.finish()
    if (num is None) == (step is None):
        raise table.fail("num", "got both or neither of num and step, expected exactly one")
    if num is not None:
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise table.fail("num", f"got {_describe(num)}, expected an integer ≥ 1")
        if num == 1:
            return (start,)
        if log:
            if start <= 0.0 or stop <= 0.0:
                raise table.fail("log", "got log = true, expected positive start and stop")
            ratio = (stop / start) ** (1.0 / (num - 1))
            values = [start * ratio**k for k in range(num - 1)] + [stop]
        else:
            values = [start + (stop - start) * k / (num - 1) for k in range(num)]
        return tuple(dict.fromkeys(float(f"{v:.12g}") for v in values))
    size = _number(step, "positive", unit, lambda m: table.fail("step", m))
    if log:
        raise table.fail("log", "got log = true with step, expected num for a geometric range")
    count = math.floor((stop - start) / size + 1e-9) + 1
    if count < 1:
        raise table.fail("stop", f"got {stop}, expected ≥ start = {start}")
    if count > 100_000:
        raise table.fail("step", f"got {count} values, expected at most 100000")
    return tuple(dict.fromkeys(float(f"{start + k * size:.12g}") for k in range(count)))


def _seeds(table: _Table) -> tuple[int, ...]:
    value = table.raw("seeds", 1)
    if isinstance(value, bool) or not isinstance(value, (int, list)):
        raise table.fail("seeds", f"got {_describe(value)}, expected a count or a list of ints")
    if isinstance(value, int):
        if value < 1:
            raise table.fail("seeds", f"got {value}, expected a count ≥ 1")
        return tuple(range(value))
    if not value:
        raise table.fail("seeds", "got an empty list, expected at least one seed")
    for k, item in enumerate(value):
        if isinstance(item, bool) or not isinstance(item, int) or not 0 <= item < 2**32:
            raise CampaignSpecError(
                f"{table.source}: {table.key('seeds')}[{k}]: got {_describe(item)}, "
                "expected an integer in [0, 2^32)"
            )
    return tuple(dict.fromkeys(value))


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: a scenario, the cell's parameter values and a LIDAR seed.

    Everything a worker needs travels in here (the scenario itself, not a path), so a run
    can execute on any machine of a Dask cluster.

    Attributes:
        index: position in the expansion (cells outermost, then scenarios, then seeds).
        run_id: a stable key of the run: a hash of its scenario and parameters (what
            ``--resume`` matches).
        cell: the swept values of the run's cell, in :data:`SWEEP_KEYS` order.
        scenario_label: ``"random:<seed>"`` or the scenario file's path.
        seed: the LIDAR seed (noise and dropout).
        scenario: the scenario file's scenario, or None for the random generator.
        scenario_seed: the random generator's seed (None for a file).
        generator: the random generator's configuration (None for a file).
        duration: sim.duration [s], or None for the scenario's own.
        stall_window: W [s] of the stall check.
        stall_progress: δ [m] of the stall check.
        grid_cell: cell of the reachability grid [m].
    """

    index: int
    run_id: str
    cell: tuple[tuple[str, Any], ...]
    scenario_label: str
    seed: int
    scenario: Scenario | None = None
    scenario_seed: int | None = None
    generator: RandomScenarioConfig | None = None
    duration: float | None = None
    stall_window: float = 5.0
    stall_progress: float = 0.05
    grid_cell: float = 0.025

    @property
    def cell_key(self) -> str:
        """The cell as text, ``eps=0.1 gamma=10`` (``all`` for a sweep of one cell)."""
        return " ".join(f"{k}={v}" for k, v in self.cell) or "all"


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign file; :meth:`runs` expands it.

    Attributes:
        name: the campaign's label.
        source: the file it came from (for messages).
        sweep: the swept values per key, in :data:`SWEEP_KEYS` order (only the listed keys).
        seeds: the LIDAR seeds.
        scenario_files: the scenario files and their scenarios, or empty for the generator.
        generator: the random generator's configuration (None with files).
        count: how many random scenarios.
        scenario_seed: the seed of the random scenarios (``scenario_seeds(seed, count)``).
        duration: sim.duration of every run [s], or None for each scenario's own.
        stall_window: W [s].
        stall_progress: δ [m].
        grid_cell: reachability grid cell [m].
    """

    name: str
    source: str
    sweep: tuple[tuple[str, tuple[Any, ...]], ...]
    seeds: tuple[int, ...] = (0,)
    scenario_files: tuple[tuple[str, Scenario], ...] = ()
    generator: RandomScenarioConfig | None = None
    count: int = 0
    scenario_seed: int = 0
    duration: float | None = None
    stall_window: float = 5.0
    stall_progress: float = 0.05
    grid_cell: float = 0.025
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def swept(self) -> tuple[str, ...]:
        """The keys with more than one value (the axes of the figures)."""
        return tuple(name for name, values in self.sweep if len(values) > 1)

    def cells(self) -> list[tuple[tuple[str, Any], ...]]:
        """Every combination of the swept values, the last key varying fastest."""
        names = [name for name, _ in self.sweep]
        return [
            tuple(zip(names, combo, strict=True))
            for combo in itertools.product(*(values for _, values in self.sweep))
        ]

    def scenario_labels(self) -> list[str]:
        """The label of each scenario, in order."""
        if self.generator is None:
            return [path for path, _ in self.scenario_files]
        from hnbf.apps.campaign import scenario_seeds

        return [f"random:{s}" for s in scenario_seeds(self.scenario_seed, self.count)]

    def runs(self) -> list[RunSpec]:
        """The runs: cells × scenarios × seeds, with stable ``run_id`` values."""
        from hnbf.apps.campaign import scenario_seeds

        if self.generator is None:
            sources: list[tuple[str, Scenario | None, int | None]] = [
                (path, scenario, None) for path, scenario in self.scenario_files
            ]
        else:
            sources = [
                (f"random:{s}", None, s) for s in scenario_seeds(self.scenario_seed, self.count)
            ]
        generator_key = "" if self.generator is None else repr(self.generator)
        runs: list[RunSpec] = []
        for cell in self.cells():
            for label, scenario, scenario_seed in sources:
                for seed in self.seeds:
                    identity = json.dumps(
                        [
                            label,
                            generator_key,
                            list(cell),
                            seed,
                            self.duration,
                            self.stall_window,
                            self.stall_progress,
                            self.grid_cell,
                        ],
                        default=str,
                    )
                    run_id = hashlib.sha1(identity.encode()).hexdigest()[:16]
                    runs.append(
                        RunSpec(
                            index=len(runs),
                            run_id=run_id,
                            cell=cell,
                            scenario_label=label,
                            seed=seed,
                            scenario=scenario,
                            scenario_seed=scenario_seed,
                            generator=self.generator,
                            duration=self.duration,
                            stall_window=self.stall_window,
                            stall_progress=self.stall_progress,
                            grid_cell=self.grid_cell,
                        )
                    )
        return runs


def _random_config(data: Any, source: str, base: Mapping[str, Any]) -> RandomScenarioConfig:
    table = _Table(data, "scenarios.random", source)
    names = {f.name: f for f in fields(RandomScenarioConfig)}
    changes: dict[str, Any] = dict(base)
    for name, value in table.data.items():
        if name not in names:
            raise table.fail(name, f"unknown key; expected one of: {', '.join(sorted(names))}")
        table.used.add(name)
        changes[name] = tuple(value) if isinstance(value, list) else value
    try:
        return RandomScenarioConfig(**changes)
    except (TypeError, ValueError) as error:
        raise CampaignSpecError(f"{source}: scenarios.random: {error}") from error


def spec_from_dict(data: Mapping[str, Any], *, source: str = "<dict>") -> CampaignSpec:
    """Build a :class:`CampaignSpec` from parsed TOML tables.

    Args:
        data: the tables ``campaign`` (optional), ``scenarios`` and ``sweep`` (optional).
        source: the file name for messages; scenario files are relative to its folder.

    Raises:
        CampaignSpecError: naming ``source`` and the dotted key.
    """
    top = _Table(data, "", source)
    campaign = _Table(top.raw("campaign", {}), "campaign", source)
    name = campaign.raw("name", Path(source).stem)
    if not isinstance(name, str):
        raise campaign.fail("name", f"got {_describe(name)}, expected a string")
    duration_raw = campaign.raw("duration")
    duration = (
        None
        if duration_raw is None
        else _number(duration_raw, "positive", " [s]", lambda m: campaign.fail("duration", m))
    )
    liveness = {}
    for key, default, unit in (
        ("stall_window", 5.0, " [s]"),
        ("stall_progress", 0.05, " [m]"),
        ("grid_cell", 0.025, " [m]"),
    ):
        liveness[key] = _number(
            campaign.raw(key, default), "positive", unit, lambda m, k=key: campaign.fail(k, m)
        )
    campaign.finish()

    if "scenarios" not in top.data:
        raise top.fail("scenarios", "missing required table; add a [scenarios] section")
    scenarios = _Table(top.raw("scenarios"), "scenarios", source)
    files_raw, generator_raw = scenarios.raw("files"), scenarios.raw("generator")
    generator: RandomScenarioConfig | None = None
    files: list[tuple[str, Scenario]] = []
    count, scenario_seed = 0, 0
    if (files_raw is None) == (generator_raw is None):
        raise scenarios.fail(
            "generator", "got both or neither of generator and files, expected exactly one"
        )
    if generator_raw is not None:
        if generator_raw != "random":
            raise scenarios.fail("generator", f"got {_describe(generator_raw)}, expected 'random'")
        count = scenarios.raw("count", 1)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise scenarios.fail("count", f"got {_describe(count)}, expected an integer ≥ 1")
        scenario_seed = scenarios.raw("seed", 0)
        if isinstance(scenario_seed, bool) or not isinstance(scenario_seed, int):
            raise scenarios.fail("seed", f"got {_describe(scenario_seed)}, expected an integer")
        base = {} if duration is None else {"duration": duration}
        generator = _random_config(scenarios.raw("random", {}), source, base)
    else:
        if not isinstance(files_raw, list) or not files_raw:
            raise scenarios.fail("files", f"got {_describe(files_raw)}, expected a list of paths")
        folder = Path(source).parent
        for k, item in enumerate(files_raw):
            if not isinstance(item, str):
                raise CampaignSpecError(
                    f"{source}: scenarios.files[{k}]: got {_describe(item)}, expected a path"
                )
            path = Path(item) if Path(item).is_absolute() else folder / item
            try:
                files.append((item, load_scenario(path)))
            except ScenarioError as error:
                raise CampaignSpecError(f"{source}: scenarios.files[{k}]: {error}") from error
    scenarios.finish()

    sweep_table = _Table(top.raw("sweep", {}), "sweep", source)
    sweep = tuple(
        (name, _values(sweep_table, name)) for name in SWEEP_KEYS if name in sweep_table.data
    )
    seeds = _seeds(sweep_table)
    sweep_table.finish()
    top.finish()
    return CampaignSpec(
        name=name,
        source=source,
        sweep=sweep,
        seeds=seeds,
        scenario_files=tuple(files),
        generator=generator,
        count=count,
        scenario_seed=scenario_seed,
        duration=duration,
        raw=data,
        **liveness,
    )


def load_spec(path: str | Path) -> CampaignSpec:
    """Read a campaign TOML file (layout in the module docstring and docs/campaigns.md).

    Raises:
        CampaignSpecError: naming the file and the dotted key.
    """
    file = Path(path)
    try:
        data = read_toml(file)
    except ScenarioError as error:
        raise CampaignSpecError(str(error).replace("scenario file", "campaign file")) from error
    return spec_from_dict(data, source=str(file))
