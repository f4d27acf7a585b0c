"""The four fuzz targets: generators of Python snippets, and the checks the snippets call.

Each generator draws from a :class:`~.source.Source` and writes the input as a short Python
snippet that binds ``result``. The snippet is what runs (``exec`` in :data:`NAMESPACE`), so
the reproducer printed for a finding is exactly the input that failed and can be pasted
into a regression test (``from tests.fuzz.targets import NAMESPACE``).
"""

from __future__ import annotations

import math
import os
import pickle
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from hnbf import (
    DiskBarrier,
    HalfSpaceBarrier,
    LaserScan,
    LidarSafetyFilter,
    Not,
    PointSetBarrier,
    SafetyFilter,
    all_of,
    any_of,
)
from hnbf.apps.sim.scenario import Scenario, load_scenario
from hnbf.core.barriers.mapped import MappedBarrier, OffsetPointMap
from hnbf.core.class_k import cubic, linear
from hnbf.core.systems import SingleIntegrator, Unicycle
from hnbf.errors import HNBFError
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

from .harness import Case, PropertyFailure
from .source import Source, call, moderate, often, pick, py, rare, real, scalar

REPO = Path(__file__).resolve().parents[2]
SCENARIO_DIR = REPO / "examples" / "scenarios"


class ToSec:
    """A stamp with only a ``to_sec()`` method (rospy.Time-like) returning ``value``."""

    def __init__(self, value: Any) -> None:
        self.value = value

    def to_sec(self) -> Any:
        return self.value

    def __repr__(self) -> str:
        return f"ToSec({py(self.value)})"


# ------------------------------------------------------------------ the checks
def exercise_scan(scan: LaserScan) -> LaserScan:
    """Read every derived quantity of ``scan`` and check that they agree."""
    counts = scan.invalid_counts
    n = scan.n_beams
    if counts.n_beams != n or not 0 <= counts.n_invalid <= n:
        raise PropertyFailure(f"counts: {counts} for {n} beams")
    if scan.n_valid + scan.n_free + counts.n_invalid != n:
        raise PropertyFailure(f"counts: obstacle + free + invalid != {n}: {counts}")
    obstacle, free, usable = scan.valid_mask, scan.free_mask, scan.usable_mask
    if (obstacle & free).any() or not np.array_equal(usable, obstacle | free):
        raise PropertyFailure("masks: obstacle and free overlap, or usable != obstacle | free")
    ranges = scan.obstacle_ranges
    kept = ranges[obstacle]
    if kept.shape != (scan.n_valid,) or not np.isfinite(kept).all():
        raise PropertyFailure(f"obstacle ranges: got {kept!r} for the obstacle beams")
    if (kept < scan.range_min).any():
        raise PropertyFailure(f"obstacle ranges: {kept!r} below range_min {scan.range_min}")
    if not np.isinf(ranges[~obstacle]).all():
        raise PropertyFailure("obstacle ranges: a non-obstacle beam is not +inf")
    points = scan.points()
    if points.shape != (scan.n_valid, 2):
        raise PropertyFailure(f"points: shape {points.shape}, expected ({scan.n_valid}, 2)")
    if not np.isfinite(points).all():
        raise PropertyFailure(f"points: non-finite robot-frame points {points[:4]!r}")
    if scan.valid_ranges().shape != (scan.n_valid,) or scan.angles().shape != (n,):
        raise PropertyFailure("valid_ranges/angles: wrong shape")
    scan.check()
    scan.check(0.5, no_return_is_fault=True)
    repr(scan)
    copy = pickle.loads(pickle.dumps(scan))
    if not np.array_equal(copy.ranges, scan.ranges, equal_nan=True) or (
        copy.n_valid,
        copy.n_free,
        copy.sensor_pose,
    ) != (scan.n_valid, scan.n_free, scan.sensor_pose):
        raise PropertyFailure("pickle: the copy differs")
    return scan


_TEMP: list[str] = []


def _temp_file() -> Path:
    if not _TEMP:
        directory = tempfile.mkdtemp(prefix="hnbf-fuzz-")
        _TEMP.append(directory)
    return Path(_TEMP[0]) / f"scenario-{os.getpid()}.toml"


def load_text(text: str | bytes) -> Scenario:
    """Write ``text`` to a file, :func:`load_scenario` it, and check ``to_dict`` round trip."""
    path = _temp_file()
    path.write_bytes(text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text)
    scenario = load_scenario(path)
    scenario.world()
    try:
        again = Scenario.from_dict(scenario.to_dict(), source="round trip")
    except HNBFError as error:
        raise PropertyFailure(f"round trip: from_dict(to_dict()) raised {error!r}") from error
    if again != scenario:
        raise PropertyFailure("round trip: from_dict(to_dict()) differs from the loaded scenario")
    return scenario


NAMESPACE: dict[str, Any] = {
    "math": math,
    "np": np,
    "SimpleNamespace": SimpleNamespace,
    "LaserScan": LaserScan,
    "LidarSafetyFilter": LidarSafetyFilter,
    "SafetyFilter": SafetyFilter,
    "DiskBarrier": DiskBarrier,
    "HalfSpaceBarrier": HalfSpaceBarrier,
    "PointSetBarrier": PointSetBarrier,
    "MappedBarrier": MappedBarrier,
    "OffsetPointMap": OffsetPointMap,
    "Not": Not,
    "all_of": all_of,
    "any_of": any_of,
    "cubic": cubic,
    "linear": linear,
    "SingleIntegrator": SingleIntegrator,
    "Unicycle": Unicycle,
    "ToSec": ToSec,
    "exercise_scan": exercise_scan,
    "load_text": load_text,
}
"""The names a snippet may use."""


def snippet_case(source: str, m: int = 2) -> Case:
    """A :class:`Case` that runs ``source`` and returns its ``result``."""

    def run() -> Any:
        scope = dict(NAMESPACE)
        exec(compile(source, "<fuzz input>", "exec"), scope)
        return scope.get("result")

    return Case(source, run, m)


def run_snippet(source: str) -> Any:
    """Run a reproducer as the fuzzer did, hnbf's warnings not silenced (for tests)."""
    return snippet_case(source).run()


# ------------------------------------------------------------------ laser_scan
def gen_ranges(source: Source) -> Any:
    """The ranges of a scan: mostly real arrays with special values, sometimes junk."""
    n = pick(source, (1, 1, 2, 3, 5, 8, 16, 32, 64)) if often(source, 20) else 721
    kind = source.integer(0, 11)
    if kind <= 5:
        values = [
            moderate(source, -0.5, 6.0) if often(source, 2) else real(source)
            for _ in range(min(n, 64))
        ]
        values += values[-1:] * (n - len(values))
        container = pick(source, ("f8", "f8", "f4", "list", "tuple"))
        if container == "list":
            return values
        if container == "tuple":
            return tuple(values)
        return np.array(values, dtype=container)
    if kind == 6:
        return np.array([source.integer(-3, 10) for _ in range(min(n, 16))], dtype=np.int32)
    if kind == 7:
        fill = pick(source, (math.nan, math.inf, -math.inf, 0.0, 1e308, -1.0, 5.0))
        return np.full(n, fill)
    if kind == 8:
        return [source.integer(-3, 10) for _ in range(min(n, 16))]
    if kind == 9:
        return np.array([real(source) for _ in range(min(n, 8))], dtype=np.float32)
    return pick(
        source,
        (
            None,
            "abc",
            [],
            [[1.0, 2.0]],
            [None],
            [1.0, "a"],
            {"a": 1.0},
            np.array([1.0 + 1j]),
            np.array([True, False]),
            np.zeros((2, 2)),
            np.array([], dtype=np.float64),
            [1.0, [2.0]],
            b"\x00\x01",
            1.0,
            [10**400],
        ),
    )


def _maybe_scalar(source: Source, sensible: float) -> Any:
    return sensible if often(source, 3) else scalar(source)


def gen_scan_kwargs(source: Source, ranges: Any, n: int, *, junk: bool = True) -> dict[str, Any]:
    """Keyword arguments of a scan (``junk=False``: finite, mostly valid parameters)."""
    pert: Callable[[Source, float], Any] = _maybe_scalar if junk else (lambda _s, v: v)
    kwargs: dict[str, Any] = {
        "ranges": ranges,
        "angle_min": pert(source, moderate(source, -math.pi, 0.5)),
        "angle_increment": pert(source, moderate(source, 0.001, 0.5)),
        "range_min": pert(source, moderate(source, 0.0, 0.3)),
        "range_max": pert(source, moderate(source, 0.5, 12.0)),
    }
    if source.boolean():
        kwargs["time"] = pert(source, moderate(source, 0.0, 100.0))
    if rare(source, 2):
        length = n if not junk or often(source, 3) else n + source.integer(-1, 1)
        mask = [often(source, 3) for _ in range(max(length, 0))]
        kwargs["valid"] = (
            np.array(mask, dtype=bool)
            if not junk or often(source, 4)
            else pick(source, (mask, np.array(mask, dtype=np.int8), "yes", None))
        )
    if rare(source, 2):
        pose: Any = (
            moderate(source, -0.2, 0.2),
            moderate(source, -0.2, 0.2),
            moderate(source, -math.pi, math.pi),
        )
        if junk and rare(source, 3):
            pose = pick(
                source,
                (
                    (real(source), real(source), real(source)),
                    (0.0, 0.0),
                    (10**400, 0.0, 0.0),
                    "x",
                    None,
                    (0.0, 0.0, 0.0, 0.0),
                    [[0.0, 0.0, 0.0]],
                    (scalar(source), 0.0, 0.0),
                ),
            )
        kwargs["sensor_pose"] = pose
    rules = (
        ("below_min", ("invalid", "obstacle")),
        ("at_max", ("obstacle", "free", "invalid")),
        ("above_max", ("invalid", "free")),
    )
    for name, choices in rules:
        if rare(source, 2):
            bad: tuple[Any, ...] = ("nonsense", None, 1, "INVALID") if junk else ()
            kwargs[name] = pick(source, (*choices, *bad))
    return kwargs


def _n_of(ranges: Any) -> int:
    try:
        return int(np.asarray(ranges).shape[0])
    except Exception:
        return 1


def gen_stamp(source: Source) -> Any:
    kind = source.integer(0, 9)
    if kind == 0:
        return real(source)
    if kind == 1:
        return scalar(source)
    if kind in (2, 3):
        return SimpleNamespace(
            sec=_maybe_scalar(source, source.integer(0, 2**31)),
            nanosec=_maybe_scalar(source, source.integer(0, 10**9 - 1)),
        )
    if kind in (4, 5):
        return SimpleNamespace(
            secs=_maybe_scalar(source, source.integer(0, 2**31)),
            nsecs=_maybe_scalar(source, source.integer(0, 10**9 - 1)),
        )
    if kind == 6:
        return ToSec(scalar(source))
    if kind == 7:
        return SimpleNamespace(sec=scalar(source))
    if kind == 8:
        return pick(source, ({"sec": 1, "nanosec": 2}, [1, 2], "1.5", None, True))
    return source.integer(-(2**40), 2**40)


def gen_laser_scan(source: Source) -> Case:
    ranges = gen_ranges(source)
    kwargs = gen_scan_kwargs(source, ranges, _n_of(ranges))
    if often(source, 2):
        return snippet_case(f"result = exercise_scan({call('LaserScan', **kwargs)})")
    fields = {k: kwargs.pop(k) for k in ("ranges", "angle_min", "angle_increment")}
    fields.update({k: kwargs.pop(k) for k in ("range_min", "range_max")})
    kwargs.pop("time", None)
    for name in list(fields):
        if rare(source, 15):
            del fields[name]
    header_kind = source.integer(0, 9)
    if header_kind <= 6:
        fields["header"] = SimpleNamespace(stamp=gen_stamp(source))
    elif header_kind == 7:
        fields["header"] = SimpleNamespace(frame_id="laser")
    elif header_kind == 8:
        fields["header"] = None
    msg: Any = SimpleNamespace(**fields)
    if rare(source, 30):
        msg = pick(source, (None, "msg", {"ranges": [1.0]}, 1.0))
    return snippet_case(
        f"msg = {py(msg)}\nresult = exercise_scan({call('LaserScan.from_message', msg, **kwargs)})"
    )


# -------------------------------------------------------------------- scenario
def _scenario_texts() -> list[str]:
    return [path.read_text(encoding="utf-8") for path in sorted(SCENARIO_DIR.glob("*.toml"))]


SCENARIO_TEXTS: list[str] = _scenario_texts()
"""The example scenarios, the seeds of the mutations."""

TOML_VALUES: tuple[str, ...] = (
    "0",
    "-1",
    "1",
    "0.0",
    "-0.0",
    "1e-300",
    "5e-324",
    "1e400",
    "-1e400",
    "1.7976931348623157e308",
    "nan",
    "+nan",
    "-nan",
    "inf",
    "-inf",
    "9223372036854775807",
    "-9223372036854775808",
    "99999999999999999999",
    "0x7fffffffffffffff",
    "1_000_000",
    "true",
    "false",
    '"abc"',
    '""',
    '"auto"',
    "'lit'",
    '"""multi\nline"""',
    "[]",
    "[1.0]",
    "[1.0, 2.0]",
    "[1.0, 2.0, 3.0]",
    "[1.0, 2.0, 3.0, 4.0]",
    '[1.0, "a", 3.0]',
    "[[1.0, 2.0], [3.0]]",
    "[[0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]",
    "[[nan, 0.0], [1.0, 0.0], [0.0, 1.0]]",
    "[[1e308, 1e308], [-1e308, 1e308], [0.0, -1e308]]",
    "[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]",
    "[[1e400, 0.0], [1.0, 0.0]]",
    "{}",
    "{ a = 1 }",
    "{ kind = 'circle', center = [0.0, 0.0], radius = 1.0 }",
    "1979-05-27T07:32:00Z",
    "1979-05-27",
    "07:32:00",
    "[true, false, true]",
    "[99999999999999999999, 0.0, 0.0]",
    "1" + "0" * 400,
    "1" + "0" * 5000,
)
"""TOML value texts that break a loader: wrong types, huge and non-finite numbers."""

KEYS: tuple[str, ...] = (
    "start",
    "radius",
    "nid_offset",
    "max_speed",
    "max_turn_rate",
    "beams",
    "range_min",
    "range_max",
    "period",
    "noise_std",
    "dropout",
    "seed",
    "safe_distance",
    "gamma",
    "eps",
    "backend",
    "on_infeasible",
    "waypoints",
    "gain",
    "threshold",
    "loop",
    "dt",
    "duration",
    "stall_window",
    "stall_progress",
    "kind",
    "center",
    "vertices",
    "points",
    "unknown_key",
)

HEADERS: tuple[str, ...] = (
    "[robot]",
    "[lidar]",
    "[filter]",
    "[controller]",
    "[sim]",
    "[[obstacles]]",
    "[obstacles]",
    "[[robot]]",
    "[robot.extra]",
    "[extra]",
    "[[obstacles.inner]]",
)


def _value_text(source: Source) -> str:
    kind = source.integer(0, 5)
    if kind <= 2:
        return pick(source, TOML_VALUES)
    if kind == 3:
        value = real(source)
        text = py(value).replace("math.", "")
        return text if "e" in text or "." in text or "n" in text else text + ".0"
    if kind == 4:
        return str(source.integer(-(2**70), 2**70))
    depth = pick(source, (1, 2, 10, 100, 1000, 3000))
    return "[" * depth + "]" * depth


def mutate_toml(source: Source, text: str) -> str:
    """Apply a few random edits to TOML text."""
    lines = text.split("\n")
    for _ in range(source.integer(0, 6)):
        if not lines:
            lines = [""]
        i = source.integer(0, len(lines) - 1)
        line = lines[i]
        op = source.integer(0, 11)
        if op in (0, 1) and "=" in line:  # replace a value
            key = line.split("=", 1)[0]
            lines[i] = f"{key}= {_value_text(source)}"
        elif op == 2:
            del lines[i]
        elif op == 3:
            lines.insert(i, line)
        elif op == 4 and "=" in line:  # rename a key
            value = line.split("=", 1)[1]
            lines[i] = f"{pick(source, KEYS)} ={value}"
        elif op == 5:
            position = source.integer(0, len(line))
            lines[i] = line[:position] + source.text(12) + line[position:]
        elif op == 6:
            j = source.integer(0, len(lines) - 1)
            lines[i], lines[j] = lines[j], lines[i]
        elif op == 7:
            lines.insert(i, pick(source, HEADERS))
        elif op == 8:
            lines.insert(i, f"{pick(source, KEYS)} = {_value_text(source)}")
        elif op == 9 and "kind" in line:
            lines[i] = "kind = " + pick(source, ('"circle"', '"polygon"', '"segment"', '"x"'))
        elif op == 10:
            lines = lines[: i + 1]
        elif op == 11 and "[" in line and "," in line:  # edit one number inside an array
            parts = line.split(",")
            k = source.integer(0, len(parts) - 1)
            prefix = "[" * parts[k].count("[")
            suffix = "]" * parts[k].count("]")
            comment = parts[k].split("#", 1)[1] if "#" in parts[k] else ""
            parts[k] = f"{prefix}{_value_text(source)}{suffix}" + (
                f" #{comment}" if comment else ""
            )
            lines[i] = ",".join(parts)
    return "\n".join(lines)


def gen_scenario(source: Source) -> Case:
    if rare(source, 40):
        return snippet_case(f"result = load_text({py(source.raw_bytes(64))})")
    base = pick(source, SCENARIO_TEXTS)
    return snippet_case(f"result = load_text({py(mutate_toml(source, base))})")


# ----------------------------------------------------------------------- lidar
SKIP_BACKENDS: set[str] = set()
"""Backends the generators no longer pick: ``make fuzz`` adds one after it hangs in native
code, so that the rest of the run is not spent restarting workers on the same hang."""


def _backend(source: Source, names: tuple[str, ...]) -> str:
    name = pick(source, names)
    return "dense" if name in SKIP_BACKENDS else name


def _points(source: Source) -> Any:
    n = pick(source, (0, 1, 2, 3, 5, 10, 30))
    kind = source.integer(0, 9)
    if kind <= 5:
        return np.array(
            [
                [moderate(source, -1.0, 1.0), moderate(source, -1.0, 1.0)]
                if often(source, 3)
                else [real(source), real(source)]
                for _ in range(n)
            ],
            dtype=np.float64,
        ).reshape(n, 2)
    if kind == 6:
        return [[real(source), real(source)] for _ in range(n)]
    if kind == 7:
        return np.full((n, 2), pick(source, (math.nan, math.inf, 1e150, 1e300, 0.0, 0.05)))
    return pick(
        source,
        (np.zeros((3,)), np.zeros((2, 3)), [[1.0, "a"]], None, np.zeros((0, 2)), [[]], "pts"),
    )


def _vector(source: Source, length: int, low: float, high: float) -> Any:
    kind = source.integer(0, 9)
    if kind <= 5:
        return tuple(moderate(source, low, high) for _ in range(length))
    if kind <= 8:
        return tuple(real(source) for _ in range(length))
    return pick(
        source,
        (
            tuple(range(length + 1)),
            (1.0,) * (length - 1),
            None,
            "u",
            (10**400,) * length,
            np.array([[0.0] * length]),
            (scalar(source),) * length,
        ),
    )


def _lidar_kwargs(source: Source) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    options: tuple[tuple[str, Callable[[], Any]], ...] = (
        ("gamma", lambda: pick(source, (1.0, 1e-3, 1e6, 1e300, real(source)))),
        ("eps", lambda: pick(source, (0.0, 0.05, 1e3, 1e300, real(source)))),
        ("alpha", lambda: pick(source, (None, 1.0, real(source)))),
        ("weight", lambda: pick(source, (None, (1.0, 2.0), ((1.0, 0.0), (0.5, 1.0)), (0.0, 1.0)))),
        (
            "input_bounds",
            lambda: pick(
                source,
                (
                    None,
                    TURTLEBOT3_INPUT_BOUNDS,
                    ((-math.inf, -1.0), (math.inf, 1.0)),
                    ((0.0, 0.0), (0.0, 0.0)),
                    ((0.1, -1.0), (0.2, 1.0)),
                    ((1.0, 1.0), (0.0, 0.0)),
                    ((math.nan, 0.0), (1.0, 1.0)),
                ),
            ),
        ),
        ("robot_radius", lambda: pick(source, (None, 0.0, 0.1, real(source)))),
        ("backend", lambda: _backend(source, ("auto", "planar", "dense", "daqp", "clarabel", "x"))),
        ("on_infeasible", lambda: pick(source, ("relax", "brake", "raise", "x"))),
        ("on_blind", lambda: pick(source, ("stop", "raise", "ignore", "x"))),
        ("max_scan_age", lambda: pick(source, (None, 0.5, 1e-9, 1e300, real(source)))),
        ("history", lambda: pick(source, (None, 1, 2, 64, 0, True))),
        ("min_usable_fraction", lambda: pick(source, (0.0, 0.25, 1.0, real(source)))),
        ("blind_sector", lambda: pick(source, (math.pi, 0.1, real(source)))),
        ("sensor_pose", lambda: _vector(source, 3, -0.2, 0.2)),
    )
    for name, make in options:
        if rare(source, 4):
            kwargs[name] = make()
    return kwargs


def _valid_scan(source: Source) -> str:
    """A LaserScan constructor call with finite parameters (ranges with special values)."""
    n = pick(source, (1, 4, 16, 64, 360))
    values = [
        moderate(source, 0.0, 4.0)
        if often(source, 3)
        else pick(source, (math.nan, math.inf, -math.inf, 0.0, 1e300, -1.0, 3.5))
        for _ in range(min(n, 32))
    ]
    values = (values * (n // len(values) + 1))[:n]
    kwargs = gen_scan_kwargs(source, np.array(values, dtype=np.float32), n, junk=False)
    if rare(source, 3):
        kwargs["angle_increment"] = 2.0 * math.pi / n
    return call("LaserScan", **kwargs)


def _scan_or_points(source: Source) -> str:
    return _valid_scan(source) if often(source, 2) else py(_points(source))


def gen_lidar(source: Source) -> Case:
    offset = pick(source, (0.05, 0.1, real(source)))
    distance = pick(source, (0.2, 0.3, real(source)))
    lines = [f"lidar = {call('LidarSafetyFilter', offset, distance, **_lidar_kwargs(source))}"]
    lines.append("result = []")
    if often(source, 2):
        for _ in range(source.integer(1, 3)):
            lines.append(
                f"result.append(lidar.filter({_scan_or_points(source)}, "
                f"{py(_vector(source, 2, -0.3, 0.3))}))"
            )
        return snippet_case("\n".join(lines))
    now = 0.0
    for _ in range(source.integer(1, 4)):
        scan = _scan_or_points(source)
        pose = py(_vector(source, 3, -1.0, 1.0))
        step = pick(source, (None, 0.2, 0.0, -0.1, real(source)))
        time_text = "" if step is None else f", time={py(now + step)}"
        now = now + (step or 0.2)
        lines.append(f"lidar.update_scan({scan}, {pose}{time_text})")
        for _ in range(source.integer(0, 2)):
            delay = pick(source, (None, 0.0, 0.1, 0.6, 1e300, -0.5, real(source)))
            at = "" if delay is None else f", time={py(now + delay)}"
            lines.append(
                f"result.append(lidar.filter_at({py(_vector(source, 3, -1.0, 1.0))}, "
                f"{py(_vector(source, 2, -0.3, 0.3))}{at}))"
            )
    return snippet_case("\n".join(lines))


# --------------------------------------------------------------- safety_filter
def _barrier(source: Source, system: str, dim: int, depth: int) -> str:
    kind = source.integer(0, 9 if depth < 3 else 5)
    if kind <= 2:
        center = [
            moderate(source, -2.0, 2.0) if often(source, 4) else real(source) for _ in range(dim)
        ]
        radius = moderate(source, 0.0, 1.0) if often(source, 4) else real(source)
        return call("DiskBarrier", center, radius)
    if kind <= 4:
        normal = [
            moderate(source, -1.0, 1.0) if often(source, 4) else real(source) for _ in range(dim)
        ]
        offset = moderate(source, -2.0, 2.0) if often(source, 4) else real(source)
        return call("HalfSpaceBarrier", normal, offset)
    if kind == 5 and system == "unicycle":
        inner = (
            call(
                "PointSetBarrier",
                np.array(
                    [[moderate(source, -2, 2), moderate(source, -2, 2)] for _ in range(3)]
                    + [[real(source), real(source)]][: source.integer(0, 1)]
                ),
                moderate(source, 0.0, 0.5),
            )
            if source.boolean()
            else _barrier(source, "single", 2, 3)
        )
        offset = pick(source, (0.05, 0.1, real(source)))
        return f"MappedBarrier({inner}, OffsetPointMap({py(offset)}))"
    if kind == 5:
        return _barrier(source, system, dim, depth + 1)
    if kind == 6:
        return f"Not({_barrier(source, system, dim, depth + 1)})"
    children = ", ".join(
        _barrier(source, system, dim, depth + 1) for _ in range(source.integer(1, 3))
    )
    return f"{pick(source, ('all_of', 'any_of'))}([{children}])"


def gen_safety_filter(source: Source) -> Case:
    system = pick(source, ("single", "single", "unicycle"))
    if system == "single":
        n = source.integer(1, 3)
        system_text, dim, m = f"SingleIntegrator({n})", n, n
    else:
        system_text, dim, m = "Unicycle()", 3, 2
    barrier = _barrier(source, system, dim if system == "single" else 2, 0)
    if system == "unicycle" and not barrier.startswith("MappedBarrier"):
        barrier = f"MappedBarrier({barrier}, OffsetPointMap(0.05))"
    kwargs: dict[str, Any] = {
        "alpha": pick(source, (1.0, 100.0, 1e-6, 1e300, real(source), "cubic", "linear"))
    }
    if source.boolean():
        kwargs["eps"] = pick(source, (0.0, 0.1, 1e3, real(source)))
    if rare(source, 2):
        low = [pick(source, (-1.0, -math.inf, 0.0, 0.5)) for _ in range(m)]
        high = [pick(source, (1.0, math.inf, 0.0, 2.0)) for _ in range(m)]
        kwargs["input_bounds"] = (low, high)
    if rare(source, 2):
        kwargs["weight"] = pick(
            source, (np.eye(m) * 2.0, np.eye(m) * 1e-150, np.eye(m) * 1e150, np.ones((m, m)))
        )
    if rare(source, 2):
        kwargs["on_infeasible"] = pick(source, ("raise", "relax", "brake"))
    if rare(source, 2):
        kwargs["alpha_argument"] = pick(source, ("composite", "component"))
    if rare(source, 3):
        kwargs["backend"] = _backend(
            source, ("dense", "daqp", "quadprog", "clarabel", "piqp", "proxsuite", "osqp")
        )
    alpha = kwargs.pop("alpha")
    alpha_text = f"{alpha}(10.0)" if alpha in ("cubic", "linear") else py(alpha)
    extra = "".join(f", {key}={py(value)}" for key, value in kwargs.items())
    lines = [
        f"barrier = {barrier}",
        f"sf = SafetyFilter({system_text}, barrier, alpha={alpha_text}{extra})",
        "result = []",
    ]
    for _ in range(source.integer(1, 3)):
        x = [moderate(source, -3.0, 3.0) if often(source, 3) else real(source) for _ in range(dim)]
        u = [moderate(source, -2.0, 2.0) if often(source, 3) else real(source) for _ in range(m)]
        t = "" if often(source, 3) else f", t={py(real(source))}"
        lines.append(f"result.append(sf.filter({py(np.array(x))}, {py(u)}{t}))")
    return snippet_case("\n".join(lines), m=m)


# ---------------------------------------------------------------------- table
@dataclass(frozen=True)
class Target:
    """A named generator of fuzz cases."""

    name: str
    generate: Callable[[Source], Case]
    description: str


TARGETS: dict[str, Target] = {
    target.name: target
    for target in (
        Target("laser_scan", gen_laser_scan, "LaserScan(...) and LaserScan.from_message"),
        Target("scenario", gen_scenario, "load_scenario on mutated example TOML"),
        Target("lidar", gen_lidar, "LidarSafetyFilter.filter, update_scan, filter_at"),
        Target("safety_filter", gen_safety_filter, "SafetyFilter.filter over barrier trees"),
    )
}
"""Every target by name."""

__all__ = ["NAMESPACE", "TARGETS", "Target", "ToSec", "exercise_scan", "load_text", "run_snippet"]
