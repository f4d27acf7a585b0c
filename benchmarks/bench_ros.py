"""Where users meet hnbf (issue 23): a ROS LaserScan message to a command, in one process.

Four rows, each on a *free* case (every point 1.5–3.5 m away: no row binds) and a *binding*
one (a cluster 0.25–0.42 m ahead, within ±0.6 rad, of a robot driving forward at 0.11–0.22
m/s: QP (14) moves u_nom), with the filter of :mod:`benchmarks.bench_peers`
(``LidarSafetyFilter(0.05, 0.2, gamma=100, eps=0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)``)
and 360-beam scans as a ROS 1 driver publishes them: float32 ranges (3 % +inf, no return)
and float32 angles (``angle_min`` = −π, ``angle_increment`` = 2π/360, ``angle_max``), every
message fresh (a tuple of Python floats, as rospy deserialises ``float32[]``):

1. ``message``: ``LidarSafetyFilter.filter(LaserScan.from_message(msg), u_nom).u`` against
   the floor: the twenty lines a user could write instead, ``numpy.asarray(msg.ranges)``,
   the beam angles, the finite in-range beams, their points, then the rows and ``daqp.solve``
   of :func:`benchmarks.bench_peers.floor_solver` (the same QP). Ratio: hnbf ÷ floor.
2. ``fresh scan``: ``filter(scan, u_nom)`` on a LaserScan built just before (not timed) and
   filtered for the first time, against the same call on a scan built and filtered before
   (the floor of this row). Reported: the difference of the medians [µs] and the ratio.
3. ``node core``: :meth:`SafetyNodeCore.on_scan` (the scan built before, not timed; the
   nominal given before each scan) with the node's default parameters (no odometry), against
   the filter step of that same node's filter, ``core.lidar.filter(scan, u_nom)`` on a
   prebuilt scan. Two more rows with odometry (a robot that drives ahead 0.2 m/s between
   scans): ``velocities="none"`` and ``velocities="estimated"`` (point velocities from the
   previous scan, :func:`hnbf.robots.scan_velocity.estimate_point_velocities`), the latter
   to show what the estimate costs.
4. ``replay``: :func:`hnbf.apps.replay.replay_bag` over a ROS 1 bag of the same messages
   (written once with ``rosbags``) as ``hnbf replay`` runs it (``keep_steps=False``: a
   :class:`~hnbf.apps.replay.ReplayRecord` a step), per step: the ``wall_time`` of every step
   but the first (reading one scan with rosbags, its bytes straight to a LaserScan with
   :func:`hnbf.robots.ros.scan_wire.ros1_laser_scan`, :meth:`SafetyNodeCore.on_scan` and the
   step's record), against the node's filter step as in row 3; beside it, in the same rounds,
   the step of a replay that keeps every step (``kept_median_us``, ``kept_ratio``: the
   default of :func:`~hnbf.apps.replay.replay_bag`, whose results a long bag piles up).
   What a replay costs before its steps (opening the bag with rosbags, the node's start) is
   the row's ``start_ms``: the wall time of the whole replay less those steps [ms], median
   over replays, reported beside the row rather than spread over its scans, and so is what
   its result keeps per step (``tracemalloc`` over the checked replay: every step's command
   with its filter result, whose rows are made when read from the scan's arrays) [kB], which
   a long bag multiplies, and with ``keep_steps=False`` (a record a step, as ``hnbf replay``).
   Beside it too, in the same rounds: a replay's step without the node (``read_median_us``
   and ``read_ratio``, its ÷ the filter step), each scan read with rosbags and decoded as the
   replay decodes it, which any replay through rosbags pays before its filter; and the replay
   of the same scans from ROS 2 bags (``ros2_sqlite3_median_us``, ``ros2_sqlite3_ratio``, and
   the same for ``mcap``: Humble's default storage and MCAP), whose commands must equal the
   ROS 1 bag's, bit for bit.
5. The three node rows on a real scanner (case ``real 240° log``, no goal; skipped without
   ``../shared/data/real_scans``): the first 200 scans of BreezySLAM's ``exp1`` log (a Hokuyo
   URG-04LX: 240°, 682 beams at 10 Hz, about 55 % of the readings invalid, wheel odometry;
   credited in that folder's README), fed at their log times, a new core per round, against
   the node's filter step on the same scans (``changed_share``: the share of scans whose
   command the filter changed, the QP or the unseen bounds binding): what a partial field of
   view, scan memory
   (odometry, ``velocities="none"``) and the velocity estimate cost where the LDS-01 rows
   above see all of them at their cheapest (a full 360° view leaves memory nothing to do).

Every answer is checked before anything is timed: hnbf's and the floor's commands against
quadprog on the floor's QP to 1e-12 (relative, as :mod:`benchmarks.bench_peers`); the fresh
scan's command equal to the prebuilt scan's, bit for bit; the node's command (no odometry)
equal to a plain ``LidarSafetyFilter`` of the node's parameters on the same scan to 1e-12; the
replay's commands equal, bit for bit, to a :class:`SafetyNodeCore` fed the same messages as
``rosbags`` deserialises them; the real log's node commands (no odometry) equal to a plain
``LidarSafetyFilter`` of the node's parameters to 1e-12.
Timing: ``rounds`` rounds, the implementations of a row in an order that rotates from round
to round, every call timed alone with the garbage collector off; medians and 99th
percentiles in µs.

Run ``python -m benchmarks.bench_ros [--out DIR] [--quick]``; :func:`run` is the entry point
for the aggregate runner (``python -m benchmarks``).
"""

from __future__ import annotations

import gc
import logging
import math
import platform
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_peers import (
    EPS,
    EXACT_TOLERANCE,
    GAMMA,
    NID_OFFSET,
    SAFE_DISTANCE,
    floor_solver,
    lidar_rows,
    reference_solve,
    relative_error,
)
from benchmarks.common import command_line, cpu_model, median_p99_us, write_results
from hnbf import LaserScan, LidarSafetyFilter
from hnbf._typing import FloatArray
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS
from hnbf.robots.ros.core import NodeCommand, NodeParameters, SafetyNodeCore
from hnbf.robots.ros.messages import scan_command

logger = logging.getLogger(__name__)

BEAMS = 360
RANGE_MIN, RANGE_MAX = 0.12, 3.5  # LDS-01 [m]
SCAN_PERIOD = 0.2  # s between scans (5 Hz)
NO_RETURN_SHARE = 0.03
CASES = ("free", "binding")
GOALS: dict[str, tuple[str, float]] = {
    # row: (the goal's text, its limit on the row's ratio or difference)
    "message": ("≤ 0.5× floor", 0.5),
    "fresh scan": ("≤ +3 µs", 3.0),
    "node core": ("≤ 2× filter step", 2.0),
    "replay": ("≤ 2× filter step", 2.0),
}
"""The goals of issue 23 per row (rows without a goal are measured for reference)."""

Call = Callable[[Any], object]


def _float32(value: float) -> float:
    return float(np.float32(value))


ANGLE_MIN = _float32(-math.pi)
ANGLE_INCREMENT = _float32(2.0 * math.pi / BEAMS)
ANGLE_MAX = _float32(-math.pi + (BEAMS - 1) * 2.0 * math.pi / BEAMS)


@dataclass
class _Stamp:
    secs: int
    nsecs: int


@dataclass
class _Header:
    stamp: _Stamp
    frame_id: str = "base_scan"


@dataclass
class Message:
    """A ``sensor_msgs/LaserScan`` as rospy delivers it (``ranges`` a tuple of floats)."""

    header: _Header
    angle_min: float
    angle_max: float
    angle_increment: float
    time_increment: float
    scan_time: float
    range_min: float
    range_max: float
    ranges: tuple[float, ...]
    intensities: tuple[float, ...] = ()


def draw_ranges(rng: np.random.Generator, binding: bool) -> FloatArray:
    """360 ranges [m], float32 values: 1.5–3.49 m, a cluster ahead (binding), 3 % +inf."""
    ranges = rng.uniform(1.5, 3.49, BEAMS)
    if binding:
        ahead = np.abs(ANGLE_MIN + ANGLE_INCREMENT * np.arange(BEAMS)) <= 0.6
        ranges[ahead] = rng.uniform(0.25, 0.42, int(ahead.sum()))
    ranges[rng.uniform(size=BEAMS) < NO_RETURN_SHARE] = math.inf
    result: FloatArray = ranges.astype(np.float32).astype(np.float64)
    return result


def message(ranges: FloatArray, stamp: float) -> Message:
    """A fresh message of ``ranges`` [m] stamped ``stamp`` [s]."""
    secs = math.floor(stamp)
    return Message(
        _Header(_Stamp(secs, round((stamp - secs) * 1e9))),
        ANGLE_MIN, ANGLE_MAX, ANGLE_INCREMENT, 0.0, SCAN_PERIOD,
        RANGE_MIN, RANGE_MAX, tuple(ranges.tolist()),
    )  # fmt: skip


def nominal(rng: np.random.Generator) -> FloatArray:
    """u_nom: v 0.11–0.22 m/s, ω −1…1 rad/s."""
    return np.array([rng.uniform(0.11, 0.22), rng.uniform(-1.0, 1.0)])


def make_filter() -> LidarSafetyFilter:
    """The filter of :mod:`benchmarks.bench_peers`."""
    return LidarSafetyFilter(
        NID_OFFSET, SAFE_DISTANCE, gamma=GAMMA, eps=EPS, input_bounds=TURTLEBOT3_INPUT_BOUNDS
    )


def _qp() -> tuple[FloatArray, tuple[FloatArray, FloatArray]]:
    L_inv = np.diag([1.0, NID_OFFSET])
    lower, upper = TURTLEBOT3_INPUT_BOUNDS
    return 2.0 * L_inv.T @ L_inv, (np.array(lower, float), np.array(upper, float))


def floor_points(msg: Message) -> FloatArray:
    """The floor's conversion: the robot-frame points of the finite in-range beams [m]."""
    r = np.asarray(msg.ranges, dtype=np.float64)
    a = msg.angle_min + msg.angle_increment * np.arange(r.shape[0], dtype=np.float64)
    keep = np.isfinite(r) & (r >= msg.range_min) & (r <= msg.range_max)
    r, a = r[keep], a[keep]
    return np.column_stack((r * np.cos(a), r * np.sin(a)))


def _scan(msg: Message) -> LaserScan:
    return LaserScan.from_message(msg)


# ---------------------------------------------------------------------------- timing
Step = tuple[Callable[[], Any], Callable[[Any], object]]
"""One timed call: (setup, call); ``call(setup())`` is timed, ``setup()`` is not."""


def timed_rounds(steps: dict[str, Callable[[], list[Step]]], rounds: int) -> dict[str, list[int]]:
    """Each implementation's steps (built fresh per round) once per round, call by call [ns].

    The order of the implementations rotates from round to round; every call is timed alone
    with the garbage collector off.
    """
    names = list(steps)
    timings: dict[str, list[int]] = {name: [] for name in names}
    clock = time.perf_counter_ns
    for index in range(rounds):
        shift = index % len(names)
        for name in names[shift:] + names[:shift]:
            found, prepared = timings[name], steps[name]()
            gc.collect()
            gc.disable()
            try:
                for setup, call in prepared:
                    args = setup()
                    start = clock()
                    call(args)
                    found.append(clock() - start)
            finally:
                gc.enable()
    return timings


def _entry(row: str, case: str, status: str, timings: dict[str, list[int]]) -> dict[str, Any]:
    """A row's JSON entry: hnbf's and the floor's median and p99 [µs], ratio, difference."""
    entry: dict[str, Any] = {"row": row, "case": case, "status": status}
    for name in ("hnbf", "floor"):
        median, p99 = median_p99_us(timings[name]) if timings.get(name) else (None, None)
        entry[f"{name}_median_us"], entry[f"{name}_p99_us"] = median, p99
    mine, other = entry["hnbf_median_us"], entry["floor_median_us"]
    measured = mine is not None and other is not None
    entry["ratio"] = mine / other if measured else None
    entry["difference_us"] = mine - other if measured else None
    goal = GOALS.get(row)
    entry["goal"] = "–" if goal is None else goal[0]
    if goal is None or not measured:
        entry["met"] = "–"
    else:
        value = entry["difference_us"] if row == "fresh scan" else entry["ratio"]
        entry["met"] = "met" if value <= goal[1] else "not met"
    return entry


def _constant(value: Any) -> Callable[[], Any]:
    return lambda: value


# ---------------------------------------------------------------------------- rows
def message_row(
    case: str, ranges: list[FloatArray], nominals: list[FloatArray], rounds: int
) -> dict[str, Any]:
    """Row 1: from_message + filter against the NumPy + DAQP floor on the same message."""
    lidar = make_filter()
    H, bounds = _qp()
    floor_qp = floor_solver(H, lidar_rows, bounds)
    pairs = list(zip(ranges, nominals, strict=True))
    error = 0.0
    for k, (r, u) in enumerate(pairs):
        msg = message(r, k * SCAN_PERIOD)
        reference = reference_solve(H, lidar_rows, bounds, floor_points(msg), u)
        error = max(
            error,
            relative_error(lidar.filter(LaserScan.from_message(msg), u).u, reference),
            relative_error(floor_qp(floor_points(msg), u), reference),
        )
    status = "ok" if error <= EXACT_TOLERANCE else f"wrong (error {error:.2g})"

    def hnbf_call(sample: tuple[Message, FloatArray]) -> object:
        return lidar.filter(LaserScan.from_message(sample[0]), sample[1]).u

    def floor_call(sample: tuple[Message, FloatArray]) -> object:
        return floor_qp(floor_points(sample[0]), sample[1])

    def steps(call: Callable[[Any], object]) -> Callable[[], list[Step]]:
        return lambda: [
            (_constant((message(r, k * SCAN_PERIOD), u)), call) for k, (r, u) in enumerate(pairs)
        ]

    timings = (
        timed_rounds({"hnbf": steps(hnbf_call), "floor": steps(floor_call)}, rounds)
        if status == "ok"
        else {}
    )
    entry = _entry("message", case, status, timings)
    entry["error"] = error
    return entry


def fresh_row(
    case: str, ranges: list[FloatArray], nominals: list[FloatArray], rounds: int
) -> dict[str, Any]:
    """Row 2: the first filter of a fresh scan against a prebuilt, filtered-before one."""
    lidar = make_filter()
    messages = [message(r, k * SCAN_PERIOD) for k, r in enumerate(ranges)]
    prebuilt = [_scan(msg) for msg in messages]
    same = all(
        np.array_equal(lidar.filter(_scan(msg), u).u, lidar.filter(scan, u).u)
        for msg, scan, u in zip(messages, prebuilt, nominals, strict=True)
    )
    status = "ok" if same else "wrong (fresh and prebuilt scans differ)"

    def call(sample: tuple[LaserScan, FloatArray]) -> object:
        return lidar.filter(sample[0], sample[1]).u

    def build(msg: Message, u: FloatArray) -> Callable[[], tuple[LaserScan, FloatArray]]:
        return lambda: (_scan(msg), u)

    def fresh() -> list[Step]:
        return [(build(m, u), call) for m, u in zip(messages, nominals, strict=True)]

    def again() -> list[Step]:
        return [(_constant(pair), call) for pair in zip(prebuilt, nominals, strict=True)]

    timings = timed_rounds({"hnbf": fresh, "floor": again}, rounds) if same else {}
    return _entry("fresh scan", case, status, timings)


def _node(
    ranges: list[FloatArray], nominals: list[FloatArray], odometry: bool, velocities: str
) -> tuple[SafetyNodeCore, list[Message], list[LaserScan], str]:
    """A node core, the messages, prebuilt scans and the check of its commands."""
    parameters = NodeParameters(velocities="estimated" if velocities == "estimated" else "none")
    core = SafetyNodeCore(parameters)
    messages = [message(r, k * SCAN_PERIOD) for k, r in enumerate(ranges)]
    prebuilt = [_scan(msg) for msg in messages]
    status = "ok"
    if not odometry:
        plain = parameters.make_filter()
        error = 0.0
        for k, (scan, u) in enumerate(zip(prebuilt, nominals, strict=True)):
            now = 10.0 + k * SCAN_PERIOD
            core.on_nominal(u, now - 0.01)
            command = core.on_scan(scan, now)
            assert command is not None
            expected = plain.filter(scan, u).u
            error = max(error, relative_error(np.array((command.v, command.omega)), expected))
        status = "ok" if error <= EXACT_TOLERANCE else f"wrong (error {error:.2g})"
    return core, messages, prebuilt, status


def node_row(
    case: str,
    ranges: list[FloatArray],
    nominals: list[FloatArray],
    rounds: int,
    *,
    odometry: bool = False,
    velocities: str = "none",
) -> dict[str, Any]:
    """Row 3: on_scan (inputs fed before, not timed) against the node's filter step."""
    core, messages, prebuilt, status = _node(ranges, nominals, odometry, velocities)
    clock = [100.0]

    def feed(msg: Message, u: FloatArray) -> Callable[[], tuple[LaserScan, float]]:
        def setup() -> tuple[LaserScan, float]:
            clock[0] += SCAN_PERIOD
            now = clock[0]
            core.on_nominal(u, now - 0.01)
            if odometry:
                core.on_odometry((0.2 * (now - 100.0), 0.0, 0.0), now - 0.005)
            return _scan(msg), now

        return setup

    def on_scan(sample: tuple[LaserScan, float]) -> object:
        return core.on_scan(*sample)

    def filter_step(sample: tuple[LaserScan, FloatArray]) -> object:
        return core.lidar.filter(*sample).u

    def node() -> list[Step]:
        return [(feed(m, u), on_scan) for m, u in zip(messages, nominals, strict=True)]

    def plain() -> list[Step]:
        return [(_constant(pair), filter_step) for pair in zip(prebuilt, nominals, strict=True)]

    timings = timed_rounds({"hnbf": node, "floor": plain}, rounds) if status == "ok" else {}
    row = "node core" if not odometry else f"node core + odometry, velocities={velocities}"
    return _entry(row, case, status, timings)


ROS2_STORAGES = ("sqlite3", "mcap")
"""The ROS 2 bag storages of the replay row's ROS 2 columns: Humble's default, then MCAP's."""


def write_bag(path: Path, ranges: list[FloatArray], storage: str | None = None) -> None:
    """A bag of one ``sensor_msgs/LaserScan`` per range array, 5 Hz, on ``/scan``: ROS 1
    (``storage`` None, a ``.bag`` file) or ROS 2 in ``storage`` (``"sqlite3"``, ``"mcap"``:
    a bag folder, CDR messages without the header's ``seq``)."""
    from rosbags.typesys import Stores, get_typestore

    ros1 = storage is None
    store = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    T = store.types
    if ros1:
        from rosbags.rosbag1 import Writer

        writer: Any = Writer(path)
    else:
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[str(storage)]
        writer = Writer2(path, version=9, storage_plugin=plugin)
    with writer:
        connection = writer.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=store)
        for k, r in enumerate(ranges):
            stamp = 10**9 * 100 + round(k * SCAN_PERIOD * 1e9)
            sec, nanosec = divmod(stamp, 10**9)
            header: dict[str, Any] = {
                "stamp": T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec),
                "frame_id": "base_scan",
                **({"seq": k} if ros1 else {}),
            }
            msg = T["sensor_msgs/msg/LaserScan"](
                header=T["std_msgs/msg/Header"](**header),
                angle_min=ANGLE_MIN, angle_max=ANGLE_MAX, angle_increment=ANGLE_INCREMENT,
                time_increment=0.0, scan_time=SCAN_PERIOD, range_min=RANGE_MIN,
                range_max=RANGE_MAX, ranges=r.astype(np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )  # fmt: skip
            data = (
                store.serialize_ros1(msg, msg.__msgtype__)
                if ros1
                else store.serialize_cdr(msg, msg.__msgtype__)
            )
            writer.write(connection, stamp, data)


def replay_row(case: str, ranges: list[FloatArray], rounds: int, scans: int) -> dict[str, Any]:
    """Row 4: replay_bag per step (its start apart) against the node's filter step."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from hnbf.apps.replay import DEFAULT_NOMINAL, replay_bag

    every = [ranges[k % len(ranges)] for k in range(scans)]
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / "scans.bag"
        write_bag(bag, every)
        replay_bag(bag, limit=2)  # rosbags' deserialisers made before what is measured
        ros2_bags = {storage: Path(folder) / f"scans_{storage}" for storage in ROS2_STORAGES}
        for storage, path in ros2_bags.items():
            write_bag(path, every, storage)
            replay_bag(path, limit=2)
        tracemalloc.start()
        result = replay_bag(bag)
        retained, _ = tracemalloc.get_traced_memory()  # what the result keeps [bytes]
        tracemalloc.stop()
        tracemalloc.start()
        slim = replay_bag(bag, keep_steps=False)
        records, _ = tracemalloc.get_traced_memory()  # hnbf replay's: a record a step
        tracemalloc.stop()
        recorded = len(slim.step_records())
        del slim
        # The same messages through a core directly: the replay's commands, bit for bit.
        core = SafetyNodeCore(NodeParameters())
        expected = []
        store = get_typestore(Stores.ROS2_HUMBLE)
        with AnyReader([bag], default_typestore=store) as reader:
            for connection, stamp, raw in reader.messages():
                now = stamp * 1e-9
                core.on_nominal(DEFAULT_NOMINAL, now)
                msg = reader.deserialize(raw, connection.msgtype)
                command, _, _ = scan_command(core, msg, NodeParameters(), now)
                assert command is not None
                expected.append((command.v, command.omega))
        got = [(step.command.v, step.command.omega) for step in result.steps]
        status = "ok" if got == expected else "wrong (replay and core differ)"
        for storage, path in ros2_bags.items():  # the same scans from a ROS 2 bag, bit for bit
            from_ros2 = replay_bag(path, keep_steps=False).step_records()
            if status == "ok" and [(r.v, r.omega) for r in from_ros2] != got:
                status = f"wrong (the {storage} bag's replay and the ROS 1 bag's differ)"
        lidar = NodeParameters().make_filter()
        prebuilt = [
            LaserScan(r.astype(np.float32), ANGLE_MIN, ANGLE_INCREMENT, RANGE_MIN, RANGE_MAX)
            for r in ranges
        ]
        u_nom = np.array(DEFAULT_NOMINAL)
        timings: dict[str, list[int]] = {"hnbf": [], "floor": []}
        reads: list[int] = []
        kept: list[int] = []
        starts: list[int] = []
        ros2: dict[str, list[int]] = {storage: [] for storage in ROS2_STORAGES}
        names = ("hnbf", "floor", "read", "kept", *ROS2_STORAGES)
        for index in range(rounds if status == "ok" else 0):
            shift = index % len(names)
            for name in names[shift:] + names[:shift]:
                gc.collect()
                if name == "read":
                    gc.disable()
                    try:
                        reads.extend(read_steps(bag, store))
                    finally:
                        gc.enable()
                    continue
                if name == "hnbf":
                    steps, whole = timed_replay(bag, keep_steps=False)
                    timings[name].extend(steps)
                    starts.append(whole - sum(steps))
                    continue
                if name in ros2:
                    ros2[name].extend(timed_replay(ros2_bags[name], keep_steps=False)[0])
                    continue
                if name == "kept":
                    kept.extend(timed_replay(bag, keep_steps=True)[0])
                    continue
                gc.disable()
                try:
                    for scan in prebuilt:
                        start = time.perf_counter_ns()
                        lidar.filter(scan, u_nom)
                        timings[name].append(time.perf_counter_ns() - start)
                finally:
                    gc.enable()
    entry = _entry("replay", case, status, timings)
    entry["scans"] = scans
    entry["start_ms"] = float(np.median(starts)) * 1e-6 if starts else None
    entry["retained_kb_per_step"] = retained / len(result.steps) * 1e-3
    entry["records_kb_per_step"] = records / recorded * 1e-3
    entry["node_step_median_us"] = float(
        np.median([step.command.step_time for step in result.steps]) * 1e6
    )
    read = median_p99_us(reads)[0] if reads else None
    entry["read_median_us"] = read
    floor = entry["floor_median_us"]
    entry["read_ratio"] = None if read is None or floor is None else read / floor
    keeping = median_p99_us(kept)[0] if kept else None
    entry["kept_median_us"] = keeping
    entry["kept_ratio"] = None if keeping is None or floor is None else keeping / floor
    for storage, samples in ros2.items():
        median = median_p99_us(samples)[0] if samples else None
        entry[f"ros2_{storage}_median_us"] = median
        entry[f"ros2_{storage}_ratio"] = None if median is None or floor is None else median / floor
    return entry


def timed_replay(bag: Path, *, keep_steps: bool) -> tuple[list[int], int]:
    """One ``replay_bag(bag, keep_steps=keep_steps)`` with the garbage collector off: the
    ``wall_time`` of every step but the first [ns] and the whole call's [ns]."""
    from hnbf.apps.replay import replay_bag

    gc.disable()
    try:
        start = time.perf_counter_ns()
        result = replay_bag(bag, keep_steps=keep_steps)
        whole = time.perf_counter_ns() - start
    finally:
        gc.enable()
    return [round(r.wall_time * 1e9) for r in result.step_records()[1:]], whole


def read_steps(bag: Path, store: Any) -> list[int]:
    """The replay's steps without the node [ns]: each scan of ``bag`` read with rosbags and
    decoded with :func:`~hnbf.robots.ros.scan_wire.ros1_laser_scan`, as
    :func:`~hnbf.apps.replay.replay_bag` reads and decodes it, timed from one step to the next
    (every step but the first): what a replay costs before its filter, for the row's floor."""
    from rosbags.highlevel import AnyReader

    from hnbf.robots.ros.scan_wire import ros1_laser_scan

    steps: list[int] = []
    clock = time.perf_counter_ns
    with AnyReader([bag], default_typestore=store) as reader:
        previous = clock()
        for _, _, raw in reader.messages():
            ros1_laser_scan(raw)
            done = clock()
            steps.append(done - previous)
            previous = done
    return steps[1:]


REAL_CASE = "real 240° log"
"""The case of the rows on recorded scans (:func:`real_rows`)."""


def _real_log(scans: int) -> list[tuple[float, LaserScan, tuple[float, float, float]]] | None:
    """(time [s], scan, odometry pose) of the first ``scans`` scans of BreezySLAM's ``exp1``
    log (``../shared/data/real_scans``: a Hokuyo URG-04LX, 240°, 682 beams at 10 Hz, about
    55 % of the readings invalid, wheel odometry), or None when the folder is absent."""
    from tests import real_scans

    if real_scans.shared_data_dir() is None:
        return None
    log = []
    pose = real_scans.BREEZYSLAM_SENSOR_POSE
    for entry in real_scans.iter_breezyslam_log(sensor_pose=pose):
        log.append(entry)
        if len(log) == scans:
            break
    return log


def _again(scan: LaserScan) -> LaserScan:
    """The same message as a new scan object (nothing classified yet), as a driver sends it."""
    return LaserScan(
        scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max,
        scan.time, sensor_pose=scan.sensor_pose,
    )  # fmt: skip


def real_rows(rounds: int, scans: int = 200) -> list[dict[str, Any]]:
    """The node core on a real 240° scanner (:func:`_real_log`), no goal: the three node
    rows, without odometry and with it (``velocities="none"``: scan memory works;
    ``"estimated"``), each scan fed at its log time with the nominal (0.2, 0) just before,
    a new core per round (memory starts empty), against the node's filter step on the same
    scans classified before. Empty when the log is absent."""
    log = _real_log(scans)
    if log is None:
        logger.warning("real-scan rows skipped: ../shared/data/real_scans is absent")
        return []
    u_nom = (0.2, 0.0)
    start = log[0][0]
    lidar = NodeParameters().make_filter().warmup()
    prebuilt = [_again(scan) for _, scan, _ in log]
    error = 0.0
    plain = NodeParameters(velocities="none").make_filter()
    core = SafetyNodeCore(NodeParameters(velocities="none"))
    for (time_s, _, _), scan in zip(log, prebuilt, strict=True):
        now = 10.0 + time_s - start
        core.on_nominal(u_nom, now - 0.01)
        command = core.on_scan(_again(scan), now)
        assert command is not None
        expected = plain.filter(scan, u_nom).u
        error = max(error, relative_error(np.array((command.v, command.omega)), expected))
    checked = "ok" if error <= EXACT_TOLERANCE else f"wrong (error {error:.2g})"
    results = []
    for odometry, velocities in ((False, "none"), (True, "none"), (True, "estimated")):
        parameters = NodeParameters(velocities="estimated" if velocities == "estimated" else "none")

        def node(parameters: NodeParameters = parameters, odometry: bool = odometry) -> list[Step]:
            core = SafetyNodeCore(parameters)

            def feed(time_s: float, scan: LaserScan, pose: tuple[float, float, float]) -> Any:
                def setup() -> tuple[LaserScan, float]:
                    now = 10.0 + time_s - start
                    core.on_nominal(u_nom, now - 0.01)
                    if odometry:
                        core.on_odometry(pose, now - 0.005)
                    return _again(scan), now

                return setup

            def on_scan(sample: tuple[LaserScan, float]) -> object:
                return core.on_scan(*sample)

            return [(feed(t, scan, pose), on_scan) for t, scan, pose in log]

        def filter_step() -> list[Step]:
            return [
                (_constant(scan), lambda scan: lidar.filter(scan, u_nom).u) for scan in prebuilt
            ]

        timings = (
            timed_rounds({"hnbf": node, "floor": filter_step}, rounds) if checked == "ok" else {}
        )
        row = "node core" if not odometry else f"node core + odometry, velocities={velocities}"
        entry = _entry(row, REAL_CASE, checked, timings)
        entry["met"] = entry["goal"] = "–"  # the goals are the LDS-01 cases'
        entry["scans"] = len(log)
        # How often the filter changed u_nom (the QP or the unseen bounds bind), one more
        # pass untimed: these rows are the binding case, not the free one.
        commands = [step(prepare()) for prepare, step in node()]
        entry["changed_share"] = sum(
            (c.v, c.omega) != u_nom for c in commands if isinstance(c, NodeCommand)
        ) / len(log)
        results.append(entry)
    return results


# ---------------------------------------------------------------------------- run
def run(
    out_dir: Path | None = None,
    *,
    states: int = 40,
    rounds: int = 20,
    replay_scans: int = 300,
    replay_rounds: int = 5,
    real_scans: int = 200,
    real_rounds: int = 3,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Check and time every row on the free and the binding case; optionally write it.

    Args:
        out_dir: if given, ``ros.json`` and ``ros.md`` (the table) go there.
        states: messages (range arrays and nominals) per case.
        rounds: timed rounds of rows 1–3.
        replay_scans: scans in the replayed bag.
        replay_rounds: replays of the bag timed (the filter step: as many rounds).
        real_scans: scans of the real log in the rows of :func:`real_rows` (0: none).
        real_rounds: their timed rounds.
        seed: seed of the draws.

    Returns:
        One dict per (row, case): ``row``, ``case``, ``status`` (``"ok"`` or why not timed),
        ``hnbf_median_us``/``hnbf_p99_us`` (the row's hnbf call), ``floor_median_us``/
        ``floor_p99_us`` (its floor: the NumPy + DAQP floor, the prebuilt scan or the node's
        filter step), ``ratio`` (hnbf ÷ floor), ``difference_us`` (hnbf − floor), ``goal``
        and ``met``.
    """
    results: list[dict[str, Any]] = []
    for case in CASES:
        rng = np.random.default_rng([seed, 23, CASES.index(case)])
        ranges = [draw_ranges(rng, case == "binding") for _ in range(states)]
        nominals = [nominal(rng) for _ in range(states)]
        logger.info("ROS rows, %s case", case)
        results.append(message_row(case, ranges, nominals, rounds))
        results.append(fresh_row(case, ranges, nominals, rounds))
        results.append(node_row(case, ranges, nominals, rounds))
        for velocities in ("none", "estimated"):
            results.append(
                node_row(case, ranges, nominals, rounds, odometry=True, velocities=velocities)
            )
        results.append(replay_row(case, ranges, replay_rounds, replay_scans))
    if real_scans:
        logger.info("ROS rows, %s", REAL_CASE)
        results.extend(real_rows(real_rounds, real_scans))
    write_results(out_dir, "ros", results, markdown_table(results))
    return results


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU and the versions in the header."""

    def number(value: float | None, digits: int = 1) -> str:
        return "–" if value is None else f"{value:.{digits}f}"

    floors = {
        "message": "NumPy + DAQP floor",
        "fresh scan": "prebuilt scan",
        "replay": "node's filter step",
    }
    lines = [
        f"ROS message to command (issue 23); CPU: {cpu_model()}; Python "
        f"{platform.python_version()}, NumPy {np.__version__}; µs per call, median (p99).",
        "",
        "| row | case | hnbf µs | floor | floor µs | hnbf ÷ floor | hnbf − floor µs | goal | met |",
        "|---|---|---:|---|---:|---:|---:|---|---|",
    ]
    for e in results:
        if e["status"] != "ok":
            hnbf = floor = f"**{e['status']}**"
        else:
            hnbf = f"{number(e['hnbf_median_us'])} ({number(e['hnbf_p99_us'])})"
            floor = f"{number(e['floor_median_us'])} ({number(e['floor_p99_us'])})"
        lines.append(
            f"| {e['row']} | {e['case']} | {hnbf} | {floors.get(e['row'], 'node filter step')} "
            f"| {floor} | {number(e['ratio'], 2)} | {number(e['difference_us'])} | {e['goal']} "
            f"| {e['met']} |"
        )

    def replay_notes(key: str, text: str) -> str:
        # The replay rows' ``key`` in ``text`` (a format of their entries), case by case.
        return ", ".join(
            f"{text.format(**e)} ({e['case']})"
            for e in results
            if e["row"] == "replay" and e.get(key) is not None
        )

    lines += [
        "",
        "Every answer was checked before timing (see the module docstring); a bold cell is a "
        "row that failed its check and was not timed. The replay row's hnbf time is per step "
        "(every step of every replay but the first) with a record a step, as hnbf replay "
        "keeps; with every step kept, a step takes "
        + replay_notes("kept_ratio", "{kept_median_us:.1f} µs, {kept_ratio:.2f}× the filter step")
        + ". Before its steps, a replay starts in "
        + replay_notes("start_ms", "{start_ms:.1f} ms")
        + " (opening the bag with rosbags, the node's start), and keeps "
        + replay_notes("retained_kb_per_step", "{retained_kb_per_step:.1f} kB")
        + " a step in its result (every step's command and filter result; tracemalloc), "
        + replay_notes("records_kb_per_step", "{records_kb_per_step:.2f} kB")
        + " with keep_steps=False (a record a step, as hnbf replay keeps). Reading and "
        "decoding a scan alone (rosbags and ros1_laser_scan, no node) takes "
        + replay_notes("read_ratio", "{read_median_us:.1f} µs, {read_ratio:.2f}× the filter step")
        + " of each replay step. The same scans replayed from a ROS 2 bag (its own reader in "
        "rosbags, the CDR bytes decoded by cdr_laser_scan; the same commands, bit for bit): "
        + replay_notes(
            "ros2_sqlite3_ratio", "{ros2_sqlite3_median_us:.1f} µs, {ros2_sqlite3_ratio:.2f}×"
        )
        + " the filter step from SQLite 3 (Humble's default storage), "
        + replay_notes("ros2_mcap_ratio", "{ros2_mcap_median_us:.1f} µs, {ros2_mcap_ratio:.2f}×")
        + " from MCAP."
        + "".join(
            f" The filter changed u_nom at {e['changed_share']:.0%} of the scans of "
            f"'{e['row']}, {e['case']}'."
            for e in results
            if e.get("changed_share") is not None
        ),
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the markdown table."""
    from benchmarks import QUICK

    command_line(__doc__.splitlines()[0], QUICK["ros"], run, markdown_table, argv)


if __name__ == "__main__":
    main()
