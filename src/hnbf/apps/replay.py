"""``hnbf replay``: the safety node's core over a recorded ROS 1 or ROS 2 bag, with no ROS.

The bag is read with ``rosbags`` (:class:`rosbags.highlevel.AnyReader`). Its messages are fed,
in recording order, to a :class:`~hnbf.robots.ros.SafetyNodeCore` exactly as the live node feeds it,
with the bag's receive time as the node's clock: each ``sensor_msgs/LaserScan`` on the scan
topic is one step (:meth:`~hnbf.robots.ros.SafetyNodeCore.on_scan`), each ``nav_msgs/Odometry`` on
the odometry topic updates the pose, and each ``geometry_msgs/Twist`` (or ``TwistStamped``) on the
command topic is the nominal command. Without a command topic the nominal is the constant
:data:`DEFAULT_NOMINAL` (or ``nominal=``), given fresh at every scan.

Outputs (:meth:`ReplayResult.write`): ``summary.json`` (keys ``scans``, ``statuses``,
``min_h``, ``step_time_us`` and a few more), ``replay.csv`` (one row per scan) and three
plots, ``h.png`` (h over time), ``command.png`` (how much the filter changed the command) and
``scan_min_h.png`` (a polar view of the scan where h was smallest). :func:`write_bag` writes a
copy of the bag with the filtered command as one more ``geometry_msgs/Twist`` topic, and
:func:`write_simulation_bag` (``hnbf simulate SCENARIO --write-bag OUT.bag``) a ROS 1 bag of a
simulated run to replay: its scans, odometry and nominal commands.
"""

from __future__ import annotations

import csv
import json
import math
import struct
import time as _time
import warnings
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from hnbf.errors import HNBFError, InvalidParameterError, MissingExtraWarning
from hnbf.robots.laser_scan import _ORIGIN, LaserScan
from hnbf.robots.ros.core import NODE_STATUSES, NodeCommand, NodeParameters, SafetyNodeCore
from hnbf.robots.ros.messages import nominal_from_twist, pose_from_odometry, scan_command_of
from hnbf.robots.ros.scan_wire import (
    ROS1_LASER_SCAN_MD5,
    ROS2_LASER_SCAN_MD5,
    cdr_laser_scan,
    ros1_laser_scan,
)

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from hnbf.apps.sim.simulate import SimulationResult

__all__ = [
    "DEFAULT_FILTERED_TOPIC",
    "DEFAULT_NOMINAL",
    "BagError",
    "ReplayRecord",
    "ReplayResult",
    "ReplayStep",
    "iter_replay",
    "replay_bag",
    "write_bag",
    "write_simulation_bag",
]

DEFAULT_NOMINAL = (0.2, 0.0)
"""Nominal command (v [m/s], ω [rad/s]) of a bag without a command topic: straight ahead at
0.2 m/s, just under the TurtleBot3 Burger's 0.22 m/s."""

DEFAULT_FILTERED_TOPIC = "/cmd_vel_filtered"
"""Topic of the filtered command in the bag written by :func:`write_bag`."""

CSV_COLUMNS = (
    "index",
    "time",
    "status",
    "h",
    "rows",
    "v_nominal",
    "omega_nominal",
    "v",
    "omega",
    "delta_v",
    "delta_omega",
    "solve_time_us",
    "step_time_us",
)
"""Columns of ``replay.csv``: time [s] from the bag's start, h [m²], v [m/s], ω [rad/s]."""


class BagError(HNBFError, ValueError):
    """A bag cannot be read, or lacks the topic or message type the replay needs."""


@dataclass(frozen=True)
class ReplayStep:
    """One scan of the replay.

    Attributes:
        time: receive time in the bag, from its first message [s].
        stamp: the bag's receive time [ns] (for :func:`write_bag`).
        command: what the node would have published.
        wall_time: the replay's wall time of this step [s], from the previous step's command
            to this one: reading and deserialising the scan (and the odometry and command
            messages before it), converting it and the node's step; the first step also
            holds what the bag's first read costs. NaN when not measured.
    """

    time: float
    stamp: int
    command: NodeCommand
    wall_time: float = math.nan


class ReplayRecord(NamedTuple):
    """What the replay's outputs read of one step (``replay.csv``, ``summary.json``, the plots,
    :func:`write_bag`): its times and its command's numbers, without the filter result.

    Attributes:
        time: receive time in the bag, from its first message [s].
        stamp: the bag's receive time [ns].
        status: the node's status.
        h: h = min_i h_i of the scan [m²] (NaN when unknown).
        rows: almost-active rows of QP (14).
        v: linear velocity commanded [m/s].
        omega: angular velocity commanded [rad/s].
        v_nominal: the nominal v filtered [m/s].
        omega_nominal: the nominal ω filtered [rad/s].
        solve_time: time in the QP solver [s].
        step_time: wall time of the node's step [s].
        wall_time: the replay's wall time of the step [s] (:attr:`ReplayStep.wall_time`).
    """

    time: float
    stamp: int
    status: str
    h: float
    rows: int
    v: float
    omega: float
    v_nominal: float
    omega_nominal: float
    solve_time: float
    step_time: float
    wall_time: float

    @classmethod
    def of(cls, step: ReplayStep) -> ReplayRecord:
        """The record of a step (h, rows and the solve time as its command reports them)."""
        return _record(step.time, step.stamp, step.command, step.wall_time)


def _record(time: float, stamp: int, c: NodeCommand, wall_time: float) -> ReplayRecord:
    """:meth:`ReplayRecord.of` of a step's fields (a tuple's own constructor: one per scan)."""
    return _new_tuple(ReplayRecord, (
        time, stamp, c.status, c.h, c.rows, c.v, c.omega, c.v_nominal, c.omega_nominal,
        c.solve_time, c.step_time, wall_time,
    ))  # fmt: skip


def _step(time: float, stamp: int, command: NodeCommand, wall_time: float) -> ReplayStep:
    """The :class:`ReplayStep` of a step's fields."""
    # The frozen dataclass's __init__ sets each field through object.__setattr__; its
    # __dict__ filled at once is the same step at a fraction of the cost.
    step = _new(ReplayStep)
    fields = step.__dict__
    fields["time"] = time
    fields["stamp"] = stamp
    fields["command"] = command
    fields["wall_time"] = wall_time
    return step


_new = object.__new__
_new_tuple = tuple.__new__


@dataclass
class ReplayResult:
    """The replay of one bag.

    Attributes:
        bag: the bag's path.
        scan_topic: the scan topic.
        odom_topic: the odometry topic, or None.
        cmd_topic: the nominal command topic, or None (then ``nominal`` was used).
        nominal: the constant nominal (v [m/s], ω [rad/s]) when ``cmd_topic`` is None.
        parameters: the node's parameters.
        steps: one :class:`ReplayStep` per scan, each with its filter result; empty when
            the replay kept records instead (``replay_bag(..., keep_steps=False)``).
        min_h_scan: the scan where h was smallest (None when no scan had a finite h).
        records: one :class:`ReplayRecord` per scan when the replay did not keep its steps,
            else None (:meth:`step_records` forms them from ``steps``).
        min_h: the step where h was smallest, with its filter result, whichever was kept
            (None when no step had a finite h, or for a result built without it).
    """

    bag: Path
    scan_topic: str
    odom_topic: str | None
    cmd_topic: str | None
    nominal: tuple[float, float]
    parameters: NodeParameters
    steps: list[ReplayStep] = field(default_factory=list)
    min_h_scan: LaserScan | None = None
    records: list[ReplayRecord] | None = None
    min_h: ReplayStep | None = None

    def step_records(self) -> list[ReplayRecord]:
        """One :class:`ReplayRecord` per scan: ``records``, or those of ``steps``."""
        if self.records is not None:
            return self.records
        return [ReplayRecord.of(step) for step in self.steps]

    def min_h_step(self) -> ReplayStep | None:
        """The step with the smallest finite h (the first of equals), or None."""
        if self.min_h is not None or not self.steps:
            return self.min_h
        finite = [step for step in self.steps if math.isfinite(step.command.h)]
        return min(finite, key=lambda step: step.command.h) if finite else None

    def summary(self) -> dict[str, Any]:
        """The content of ``summary.json``.

        Keys: ``scans`` (steps), ``statuses`` (count per node status, zeros included, in
        :data:`~hnbf.robots.ros.core.NODE_STATUSES` order; ``"recovering"`` counts the scans
        with h < 0, the robot already within d of a point),
        ``min_h`` [m²] and ``min_h_time`` [s] (None without a finite h), ``step_time_us``
        ({``median``, ``p99``, ``max``} of the wall time of one step [µs]), ``modified``
        (steps whose command differs from the nominal), ``bag``, ``scan_topic``,
        ``odom_topic``, ``cmd_topic``, ``nominal`` and ``parameters``.
        """
        records = self.step_records()
        counts: Counter[str] = Counter(record.status for record in records)
        times = np.array([record.step_time * 1e6 for record in records])
        worst = self.min_h_step()
        return {
            "bag": str(self.bag),
            "scan_topic": self.scan_topic,
            "odom_topic": self.odom_topic,
            "cmd_topic": self.cmd_topic,
            "nominal": None if self.cmd_topic is not None else list(self.nominal),
            "scans": len(records),
            "statuses": {status: counts.get(status, 0) for status in NODE_STATUSES},
            "min_h": None if worst is None else worst.command.h,
            "min_h_time": None if worst is None else worst.time,
            "modified": sum(1 for r in records if (r.v, r.omega) != (r.v_nominal, r.omega_nominal)),
            "step_time_us": {
                "median": float(np.median(times)) if times.size else None,
                "p99": float(np.percentile(times, 99)) if times.size else None,
                "max": float(times.max()) if times.size else None,
            },
            "parameters": {
                key: list(value) if isinstance(value, tuple) else value
                for key, value in asdict(self.parameters).items()
            },
        }

    def write(self, out: Path, *, plots: bool = True) -> list[Path]:
        """Write ``summary.json``, ``replay.csv`` and (``plots``) the three PNGs into ``out``.

        Without matplotlib (the ``plot`` extra) the PNGs are skipped with a
        :class:`~hnbf.errors.MissingExtraWarning` that says what to install.

        Returns:
            The written paths.
        """
        out.mkdir(parents=True, exist_ok=True)
        summary_path = out / "summary.json"
        summary_path.write_text(json.dumps(self.summary(), indent=2) + "\n", encoding="utf-8")
        csv_path = out / "replay.csv"
        with csv_path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(CSV_COLUMNS)
            for index, c in enumerate(self.step_records()):
                writer.writerow(
                    (
                        index, f"{c.time:.6f}", c.status, repr(c.h), c.rows,
                        repr(c.v_nominal), repr(c.omega_nominal), repr(c.v), repr(c.omega),
                        repr(c.v - c.v_nominal), repr(c.omega - c.omega_nominal),
                        f"{c.solve_time * 1e6:.2f}", f"{c.step_time * 1e6:.2f}",
                    )
                )  # fmt: skip
        written = [summary_path, csv_path]
        if plots:
            missing = _missing_matplotlib()
            if missing:
                warnings.warn(
                    f"replay: no plots: matplotlib is not importable ({missing}); wrote "
                    "summary.json and replay.csv, skipped h.png, command.png and "
                    'scan_min_h.png. Install the plot extra (pip install -e ".[plot]" from a '
                    "clone) or pass --no-plots",
                    MissingExtraWarning,
                    stacklevel=2,
                )
            else:
                written += self.save_plots(out)
        return written

    def save_plots(self, out: Path) -> list[Path]:
        """Write ``h.png``, ``command.png`` and ``scan_min_h.png`` (needs matplotlib)."""
        out.mkdir(parents=True, exist_ok=True)
        paths = []
        for name, figure in (
            ("h.png", self.h_figure()),
            ("command.png", self.command_figure()),
            ("scan_min_h.png", self.scan_figure()),
        ):
            path = out / name
            figure.savefig(path)
            paths.append(path)
        return paths

    def _series(self) -> tuple[np.ndarray[Any, Any], list[ReplayRecord]]:
        records = self.step_records()
        return np.array([record.time for record in records]), records

    def h_figure(self) -> Figure:
        """h = min_i h_i over time [m²], log scale, fail-safe steps and the minimum marked."""
        figure, axes = _figure(7.0, 3.2)
        t, commands = self._series()
        h = np.array([c.h for c in commands])
        finite = np.isfinite(h)
        axes.plot(t[finite], h[finite], lw=1.0, color="tab:blue", label="$h$ (measured)")
        for status, color in (("blind", "tab:red"), ("stale", "tab:orange")):
            mask = np.array([c.status == status for c in commands], dtype=bool)
            if mask.any():
                axes.scatter(t[mask], np.zeros(int(mask.sum())), s=12, color=color, label=status)
        axes.axhline(0.0, color="black", lw=0.8)
        if finite.any() and float(h[finite].min()) > 0:
            axes.set_yscale("log")
        worst = self.min_h_step()
        if worst is not None:
            axes.scatter(
                [worst.time], [worst.command.h], s=60, marker="v", color="tab:red", zorder=3,
                label=f"minimum $h$ = {worst.command.h:.3g} m² at t = {worst.time:.2f} s",
            )  # fmt: skip
            axes.annotate(
                f"min {worst.command.h:.3g} m²\nt = {worst.time:.2f} s",
                (worst.time, worst.command.h),
                xytext=(12, 10), textcoords="offset points", fontsize=8, color="tab:red",
            )  # fmt: skip
        axes.set_xlabel("time in the bag [s]")
        axes.set_ylabel(r"$h = \min_i \|q_i\|^2 - d^2$ [m²]")
        axes.set_title(f"{self.bag.name}: barrier value per scan")
        axes.legend(loc="best", fontsize=8)
        return figure

    def command_figure(self) -> Figure:
        """v and ω, nominal against filtered, over time."""
        figure, (top, bottom) = _figure(7.0, 4.6, rows=2)
        t, commands = self._series()
        for axes, key, unit in ((top, "v", "m/s"), (bottom, "omega", "rad/s")):
            nominal = np.array([getattr(c, f"{key}_nominal") for c in commands])
            filtered = np.array([getattr(c, key) for c in commands])
            axes.plot(t, nominal, lw=1.0, color="0.6", ls="--", label="nominal")
            axes.plot(t, filtered, lw=1.0, color="tab:green", label="filtered")
            axes.fill_between(t, nominal, filtered, color="tab:green", alpha=0.2)
            axes.set_ylabel(f"{'v' if key == 'v' else 'ω'} [{unit}]")
            axes.legend(loc="best", fontsize=8)
        top.set_title(f"{self.bag.name}: nominal and filtered command")
        bottom.set_xlabel("time in the bag [s]")
        return figure

    def scan_figure(self) -> Figure:
        """Polar view (robot frame, forward up) of the scan where h was smallest: points,
        :math:`I_\varepsilon`, the d-circle and the closest point, zoomed to the closest
        approach."""
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.ticker import FuncFormatter

        figure = Figure(figsize=(5.6, 6.2), dpi=120, layout="constrained")
        FigureCanvasAgg(figure)
        axes: Any = figure.add_subplot(projection="polar")
        step, scan = self.min_h_step(), self.min_h_scan
        if step is None or scan is None:
            axes.set_title("no scan with a finite h")
            return figure
        p = self.parameters
        points = scan.points()
        qx = p.nid_offset - points[:, 0]
        qy = -points[:, 1]
        h_i = qx * qx + qy * qy - p.safe_distance**2
        almost = np.abs(h_i - step.command.h) <= p.eps
        angle = np.arctan2(points[:, 1], points[:, 0])
        radius = np.hypot(points[:, 0], points[:, 1])
        axes.set_theta_zero_location("N")  # forward (+x of the robot) up, left (+y) left
        axes.set_theta_direction(1)
        axes.scatter(angle, radius, s=3, color="0.4", label="obstacle points")
        axes.scatter(
            angle[almost], radius[almost], s=14, color="tab:red",
            label=r"almost active $I_\varepsilon$",
        )  # fmt: skip
        circle = np.linspace(0.0, 2.0 * math.pi, 181)
        cx = p.nid_offset + p.safe_distance * np.cos(circle)
        cy = p.safe_distance * np.sin(circle)
        axes.plot(
            np.arctan2(cy, cx), np.hypot(cx, cy), color="tab:blue", lw=1.2,
            label=r"$\|p - m\| = d$",
        )  # fmt: skip
        axes.scatter([0.0], [p.nid_offset], s=25, marker="+", color="tab:blue", label="$p$ (NID)")
        closest = int(np.argmin(h_i)) if h_i.size else None
        rmax = 1.0
        if closest is not None:
            near = float(radius[closest])
            axes.scatter(
                [angle[closest]], [near], s=90, marker="*", color="black", zorder=3,
                label=f"closest to $p$: {near:.3f} m at {math.degrees(angle[closest]):.0f}°",
            )  # fmt: skip
            # Zoom on the closest approach: the d-circle, the nearest point and I_ε with room.
            reach = float(radius[almost].max()) if almost.any() else near
            rmax = max(2.0 * (p.nid_offset + p.safe_distance), 1.3 * reach, 3.0 * near)
            rmax = min(rmax, float(radius.max()) * 1.05)
        axes.set_rmax(rmax)
        axes.set_rlabel_position(200.0)
        axes.yaxis.set_major_formatter(FuncFormatter(lambda r, _: f"{r:g}"))
        axes.tick_params(axis="y", labelsize=7)
        axes.text(
            math.radians(203.0), rmax, "range [m]", fontsize=8, ha="left", va="center",
            bbox={"facecolor": "white", "edgecolor": "none", "pad": 1.0},
        )  # fmt: skip
        axes.annotate(
            "forward", xy=(0.0, rmax), xytext=(0.0, rmax * 0.82), ha="center", fontsize=8,
            arrowprops={"arrowstyle": "->", "color": "black"},
        )  # fmt: skip
        c = step.command
        figure.suptitle(
            f"scan at t = {step.time:.2f} s, $h$ = {c.h:.3g} m², {c.status}\n"
            f"$u_{{nom}}$ = ({c.v_nominal:.3g} m/s, {c.omega_nominal:.3g} rad/s) → "
            f"$u$ = ({c.v:.3g} m/s, {c.omega:.3g} rad/s)",
            fontsize=9,
        )
        figure.legend(loc="outside lower center", fontsize=7, ncol=2)
        return figure


def _missing_matplotlib() -> str:
    """Why matplotlib (with its Agg backend) cannot be imported, or "" when it can."""
    try:
        import matplotlib.backends.backend_agg  # noqa: F401
    except ImportError as error:
        return str(error)
    return ""


def _figure(width: float, height: float, rows: int = 1) -> tuple[Figure, Any]:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=120, layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.subplots(rows, 1, sharex=True) if rows > 1 else figure.add_subplot()
    return figure, axes


def _reader(bag: Path) -> Any:
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as error:
        raise BagError(
            f"replay: got no module 'rosbags' ({error}), expected it installed: "
            "pip install 'hnbf[ros]'"
        ) from error
    if not bag.exists():
        raise BagError(
            f"replay: got {str(bag)!r}, expected a ROS 1 .bag file or a ROS 2 bag folder"
        )
    try:
        return AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
    except Exception as error:
        raise BagError(f"replay: cannot open {str(bag)!r}: {error}") from error


def _connections(reader: Any, topic: str | None, types: Sequence[str], role: str) -> list[Any]:
    if topic is None:
        return []
    found = [c for c in reader.connections if c.topic == topic]
    if not found:
        topics = sorted({c.topic for c in reader.connections})
        raise BagError(f"replay: {role} topic: got {topic!r}, expected one of the bag's {topics}")
    wrong = [c.msgtype for c in found if c.msgtype not in types]
    if wrong:
        raise BagError(
            f"replay: {role} topic {topic!r}: got {wrong[0]}, expected {' or '.join(types)}"
        )
    return found


def _messages(reader: Any, connections: list[Any]) -> Iterator[tuple[Any, int, Any]]:
    """``reader.messages(connections=connections)``: (connection, time [ns], bytes) in time
    order. Connections of one bag come from that bag's own reader, the same messages in the
    same order without ``AnyReader``'s merge of several bags (a key call and a heap step per
    message)."""
    owners = {id(connection.owner) for connection in connections}
    if len(owners) == 1:
        messages: Iterator[tuple[Any, int, Any]] = connections[0].owner.messages(
            connections=connections
        )
        return messages
    everything: Iterator[tuple[Any, int, Any]] = reader.messages(connections=connections)
    return everything


def _scan_reader(
    reader: Any, connection: Any, sensor_pose: tuple[float, float, float]
) -> Callable[[bytes], LaserScan]:
    """How the replay turns a scan connection's bytes into the :class:`~hnbf.LaserScan` at
    ``sensor_pose`` that the live node would filter.

    The standard ``sensor_msgs/LaserScan`` (ROS 1: the connection's md5sum and the reader's
    definition both :data:`~hnbf.robots.ros.scan_wire.ROS1_LASER_SCAN_MD5`; ROS 2: CDR and the
    reader's definition :data:`~hnbf.robots.ros.scan_wire.ROS2_LASER_SCAN_MD5`) goes straight
    from its bytes to the scan (:func:`~hnbf.robots.ros.scan_wire.ros1_laser_scan`,
    :func:`~hnbf.robots.ros.scan_wire.cdr_laser_scan`: the scan of the message ``rosbags``
    gives, bit for bit, a few times faster); any other definition through ``rosbags`` and
    :func:`~hnbf.robots.ros.messages.scan_from_message`. Either way bytes that do not decode,
    and a message that is not a usable scan, raise :class:`~hnbf.errors.InvalidParameterError`,
    which the replay makes an "invalid" stop.
    """

    def cdr_scan(raw: bytes) -> LaserScan:
        return cdr_laser_scan(raw, sensor_pose)

    def ros1_scan(raw: bytes) -> LaserScan:
        return ros1_laser_scan(raw, sensor_pose)

    try:
        digest = reader.typestore.generate_msgdef(connection.msgtype)[1]
        if reader.is2:
            if connection.ext.serialization_format == "cdr" and digest == ROS2_LASER_SCAN_MD5:
                return cdr_scan
        elif connection.digest == ROS1_LASER_SCAN_MD5 and digest == ROS1_LASER_SCAN_MD5:
            return ros1_scan
    except Exception:  # an older rosbags without generate_msgdef, an odd definition: rosbags
        pass
    from rosbags.highlevel import AnyReaderError

    deserialize, msgtype = reader.deserialize, connection.msgtype

    def rosbags_scan(raw: bytes) -> LaserScan:
        try:
            msg = deserialize(raw, msgtype)
        except AnyReaderError as error:
            raise InvalidParameterError(
                f"LaserScan message: got {len(raw)} bytes that rosbags cannot deserialise "
                f"({error}), expected a serialised {msgtype}"
            ) from None
        return LaserScan.from_message(msg, sensor_pose=sensor_pose)

    return rosbags_scan


def replay_bag(
    bag: str | Path,
    *,
    scan_topic: str = "/scan",
    odom_topic: str | None = None,
    cmd_topic: str | None = None,
    parameters: NodeParameters | None = None,
    nominal: Sequence[float] = DEFAULT_NOMINAL,
    limit: int | None = None,
    keep_steps: bool = True,
) -> ReplayResult:
    """Run the safety node's core over a bag (see the module docstring).

    With ``keep_steps`` the result keeps every step's command with its filter result, whose
    almost-active rows are made when read from the scan's arrays: about 17 kB a step on
    360-beam scans, 26 kB on 681, which a long bag multiplies. Without, it keeps a
    :class:`ReplayRecord` of each step (about 0.7 kB), and the step where h was smallest
    whole: everything ``hnbf replay`` writes. :func:`iter_replay` gives the steps one at a
    time.

    Args:
        bag: a ROS 1 ``.bag`` file or a ROS 2 bag folder.
        scan_topic: the ``sensor_msgs/LaserScan`` topic.
        odom_topic: a ``nav_msgs/Odometry`` topic, or None.
        cmd_topic: a ``geometry_msgs/Twist``/``TwistStamped`` topic for the nominal, or None.
        parameters: the node's parameters (the paper's defaults when None).
        nominal: the constant nominal (v [m/s], ω [rad/s]) used without ``cmd_topic``.
        limit: stop after this many scans (None: all).
        keep_steps: keep every :class:`ReplayStep` (``steps``), else a :class:`ReplayRecord`
            of each (``records``).

    Returns:
        The :class:`ReplayResult`.

    Raises:
        BagError: if the bag cannot be read, a topic is missing or of the wrong type, or the
            scan topic has no message.
        InvalidParameterError: for a bad ``nominal`` or ``limit``.
    """
    parameters = NodeParameters() if parameters is None else parameters
    constant = _nominal(nominal)
    steps = _replay_steps(
        Path(bag), scan_topic, odom_topic, cmd_topic, parameters, constant,
        _checked_limit(limit),
    )  # fmt: skip
    result = ReplayResult(
        Path(bag), scan_topic, odom_topic, cmd_topic, (constant[0], constant[1]), parameters
    )
    if keep_steps:
        kept: list[Any] = result.steps
    else:
        kept = result.records = []
    append = kept.append
    make: Callable[[float, int, NodeCommand, float], Any] = _step if keep_steps else _record
    best = math.inf
    for time, stamp, command, wall_time, scan in steps:
        kept_step = make(time, stamp, command, wall_time)
        append(kept_step)
        h = command.h
        if h < best:  # NaN never is: the first step of the smallest finite h
            best = h
            result.min_h = kept_step if keep_steps else _step(time, stamp, command, wall_time)
            if scan is not None:
                result.min_h_scan = scan
    return result


def _nominal(nominal: Sequence[float]) -> tuple[float, ...]:
    constant = tuple(float(v) for v in nominal)
    if len(constant) != 2 or not all(math.isfinite(v) for v in constant):
        raise InvalidParameterError(
            f"nominal: got {nominal!r}, expected two finite numbers (v [m/s], ω [rad/s])"
        )
    return constant


def iter_replay(
    bag: str | Path,
    *,
    scan_topic: str = "/scan",
    odom_topic: str | None = None,
    cmd_topic: str | None = None,
    parameters: NodeParameters | None = None,
    nominal: Sequence[float] = DEFAULT_NOMINAL,
    limit: int | None = None,
) -> Iterator[tuple[ReplayStep, LaserScan | None]]:
    """The steps of :func:`replay_bag` one at a time, each with the scan it filtered (None for
    a message that is not a usable scan: an ``"invalid"`` stop), in the memory of one step:
    a bag of any length, whose steps the caller keeps or drops.

    The arguments are those of :func:`replay_bag`, checked at the call; the bag is opened,
    and its errors raised, when the first step is asked for. Each step's ``wall_time``
    includes what the caller did between two steps, as :func:`replay_bag`'s includes its
    bookkeeping.

    Raises:
        BagError: if the bag cannot be read, a topic is missing or of the wrong type, or the
            scan topic has no message (when iterated).
        InvalidParameterError: for a bad ``nominal`` or ``limit`` (at the call).
    """
    constant = _nominal(nominal)
    steps = _replay_steps(
        Path(bag), scan_topic, odom_topic, cmd_topic,
        NodeParameters() if parameters is None else parameters, constant, _checked_limit(limit),
    )  # fmt: skip
    return ((_step(t, stamp, c, wall), scan) for t, stamp, c, wall, scan in steps)


def _checked_limit(limit: int | None) -> int | None:
    if limit is not None and (isinstance(limit, bool) or limit < 1):
        raise InvalidParameterError(f"limit: got {limit!r}, expected a positive int or None")
    return limit


_Fields = tuple[float, int, NodeCommand, float, LaserScan | None]
"""A replay step's (time [s], stamp [ns], command, wall time [s]) and the scan it filtered."""


def _replay_steps(
    path: Path,
    scan_topic: str,
    odom_topic: str | None,
    cmd_topic: str | None,
    parameters: NodeParameters,
    constant: tuple[float, ...],
    limit: int | None,
) -> Iterator[_Fields]:
    """The replay's steps as fields (:data:`_Fields`), once the arguments are checked:
    :func:`iter_replay` makes them steps, :func:`replay_bag` steps or records."""
    core = SafetyNodeCore(parameters)
    count = 0
    with _reader(path) as reader:
        scans = _connections(reader, scan_topic, ("sensor_msgs/msg/LaserScan",), "scan")
        odometry = _connections(reader, odom_topic, ("nav_msgs/msg/Odometry",), "odometry")
        commands = _connections(
            reader,
            cmd_topic,
            ("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
            "command",
        )
        pose = parameters.sensor_pose
        if struct.pack("<3d", *pose) == struct.pack("<3d", *_ORIGIN):
            # The origin, bit for bit (no -0.0): LaserScan's own origin object, which it
            # need not check again at every scan.
            pose = _ORIGIN
        to_scan = {id(c): _scan_reader(reader, c, pose) for c in scans}
        odometry_ids = {id(c) for c in odometry}
        renew = None if cmd_topic is not None else core.renew_nominal
        if renew is not None:
            core.on_nominal(constant, 0.0)  # validated once; renewed at each scan's time
        start: int | None = None
        clock = _time.perf_counter
        previous = clock()
        for connection, stamp, raw in _messages(reader, [*scans, *odometry, *commands]):
            start = stamp if start is None else start
            now = stamp * 1e-9
            decode = to_scan.get(id(connection))
            if decode is not None:
                if renew is not None:
                    renew(now)
                # A malformed message is an "invalid" stop, as in the live node.
                command, scan, _ = scan_command_of(core, decode, raw, now)
                assert command is not None  # the core is never shut down here
                done = clock()
                count += 1
                yield (stamp - start) * 1e-9, stamp, command, done - previous, scan
                previous = done
                if limit is not None and count >= limit:
                    break
                continue
            msg = reader.deserialize(raw, connection.msgtype)
            if id(connection) in odometry_ids:
                core.on_odometry(pose_from_odometry(msg), now)
            else:
                try:
                    core.on_nominal(nominal_from_twist(msg), now)
                except InvalidParameterError as error:  # NaN or inf: a stop, as live
                    core.on_invalid_nominal(str(error), now)
    if not count:
        raise BagError(f"replay: got no message on {scan_topic!r} in {str(path)!r}, expected scans")


def write_bag(
    result: ReplayResult, out: str | Path, *, topic: str = DEFAULT_FILTERED_TOPIC
) -> Path:
    """Copy ``result.bag`` to ``out`` with the filtered commands as a ``geometry_msgs/Twist`` topic.

    Every message of the input is copied unchanged (same format: a ROS 1 bag gives a ROS 1
    bag, a ROS 2 bag a ROS 2 SQLite bag); each step adds one Twist at its scan's receive time.

    Args:
        result: a replay of the bag.
        out: the new bag (ROS 1: a ``.bag`` file; ROS 2: a folder that must not exist yet).
        topic: the topic of the filtered command.

    Returns:
        ``out`` as a path.

    Raises:
        BagError: if ``out`` exists or ``topic`` is already in the bag.
    """
    from rosbags.typesys import Stores, get_typestore

    target = Path(out)
    if target.exists():
        raise BagError(f"write_bag: got {str(target)!r}, expected a path that does not exist yet")
    with _reader(result.bag) as reader:
        if any(c.topic == topic for c in reader.connections):
            raise BagError(f"write_bag: got topic {topic!r}, expected one not in the bag already")
        if reader.is2:
            from rosbags.rosbag2 import Writer as Writer2

            store = get_typestore(Stores.ROS2_HUMBLE)
            writer: Any = Writer2(target, version=9)
        else:
            from rosbags.rosbag1 import Writer as Writer1

            store = get_typestore(Stores.ROS1_NOETIC)
            writer = Writer1(target)
        twist = store.types["geometry_msgs/msg/Twist"]
        vector = store.types["geometry_msgs/msg/Vector3"]
        with writer:
            copies = {}
            for c in reader.connections:
                if reader.is2:
                    copies[id(c)] = writer.add_connection(
                        c.topic, c.msgtype, typestore=reader.typestore,
                        serialization_format=c.ext.serialization_format,
                        offered_qos_profiles=c.ext.offered_qos_profiles,
                    )  # fmt: skip
                else:
                    copies[id(c)] = writer.add_connection(
                        c.topic, c.msgtype, msgdef=c.msgdef.data, md5sum=c.digest,
                        callerid=c.ext.callerid, latching=c.ext.latching,
                    )  # fmt: skip
            added = writer.add_connection(topic, "geometry_msgs/msg/Twist", typestore=store)
            steps = iter(result.step_records())
            pending = next(steps, None)

            def emit(until: int | None) -> None:
                nonlocal pending
                while pending is not None and (until is None or pending.stamp <= until):
                    c = pending
                    msg = twist(
                        linear=vector(x=c.v, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=c.omega)
                    )
                    data = (
                        store.serialize_cdr(msg, twist.__msgtype__)
                        if reader.is2
                        else store.serialize_ros1(msg, twist.__msgtype__)
                    )
                    writer.write(added, pending.stamp, data)
                    pending = next(steps, None)

            for connection, stamp, raw in reader.messages():
                emit(stamp - 1)
                writer.write(copies[id(connection)], stamp, raw)
                emit(stamp)
            emit(None)
    return target


SIMULATION_BAG_START = 1_700_000_000
"""The bag time [s since the epoch] of t = 0 in :func:`write_simulation_bag` (fixed, so
that the same run gives the same bag)."""


def write_simulation_bag(
    result: SimulationResult,
    out: str | Path,
    *,
    scan_topic: str = "/scan",
    odom_topic: str = "/odom",
    cmd_topic: str = "/cmd_vel",
) -> Path:
    """Write a simulated run as a ROS 1 bag that ``hnbf replay`` reads (through ``rosbags``).

    Topics: ``scan_topic`` (``sensor_msgs/LaserScan``, one per LIDAR scan, frame
    ``base_scan``: the scans the filter saw, cast again from the recorded poses with the
    scenario's LIDAR and seed, as :func:`~hnbf.apps.plotting.scanned_trace` does),
    ``odom_topic`` (``nav_msgs/Odometry``, the true pose and applied input at every control
    step, frame ``odom`` → ``base_footprint``) and ``cmd_topic`` (``geometry_msgs/Twist``, the
    nominal command u_nom of every control step). Time t of the run is bag time
    :data:`SIMULATION_BAG_START` + t; at one step the odometry comes first, then the nominal,
    then the scan (1 ns apart), the order in which the simulator used them. Replay it with
    ``hnbf replay OUT.bag --odom-topic /odom --cmd-topic /cmd_vel``.

    Args:
        result: a single-robot run (:func:`~hnbf.apps.sim.simulate.simulate`).
        out: the ``.bag`` file to write; must not exist yet.
        scan_topic: the scan topic.
        odom_topic: the odometry topic.
        cmd_topic: the nominal command topic.

    Returns:
        ``out`` as a path.

    Raises:
        BagError: if ``out`` exists, its folder does not, or ``rosbags`` is not installed.
    """
    target = Path(out)
    if target.exists():
        raise BagError(f"--write-bag: got {str(target)!r}, expected a path that does not exist yet")
    if not target.parent.is_dir():
        raise BagError(f"--write-bag: got {str(target)!r}, expected a file in an existing folder")
    try:
        from rosbags.rosbag1 import Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError as error:
        raise BagError(
            f"--write-bag: got no module 'rosbags' ({error}), expected it installed: "
            'pip install -e ".[ros]" from a clone'
        ) from error
    from hnbf.apps.sim.simulate import build_lidar

    store = get_typestore(Stores.ROS1_NOETIC)
    T = store.types
    scenario = result.scenario
    lidar = build_lidar(scenario)  # a fresh LIDAR: the same seed, the same noise stream
    start = SIMULATION_BAG_START * 10**9

    def header(t: float, frame: str, seq: int) -> Any:
        sec, nanosec = divmod(start + round(t * 1e9), 10**9)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)
        return T["std_msgs/msg/Header"](seq=seq, stamp=stamp, frame_id=frame)

    def vector(x: float, y: float, z: float) -> Any:
        return T["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def twist(v: float, omega: float) -> Any:
        return T["geometry_msgs/msg/Twist"](linear=vector(v, 0.0, 0.0), angular=vector(0, 0, omega))

    zeros = np.zeros(36)
    steps = np.searchsorted(result.times, result.switch_times - 1e-9).clip(0, result.steps - 1)
    scan_at = dict(zip(steps.tolist(), result.switch_times.tolist(), strict=True))
    with Writer(target) as writer:
        scans = writer.add_connection(scan_topic, "sensor_msgs/msg/LaserScan", typestore=store)
        odometry = writer.add_connection(odom_topic, "nav_msgs/msg/Odometry", typestore=store)
        nominal = writer.add_connection(cmd_topic, "geometry_msgs/msg/Twist", typestore=store)
        n_scans = 0
        for j in range(result.steps):
            t = float(result.times[j])
            x, y, theta = (float(value) for value in result.states[j])
            stamp = start + round(t * 1e9)
            pose = T["geometry_msgs/msg/Pose"](
                position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=T["geometry_msgs/msg/Quaternion"](
                    x=0.0, y=0.0, z=math.sin(theta / 2.0), w=math.cos(theta / 2.0)
                ),
            )
            v, omega = (float(value) for value in result.inputs[j])
            odom = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom", j),
                child_frame_id="base_footprint",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=zeros),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=twist(v, omega), covariance=zeros
                ),
            )
            writer.write(odometry, stamp, store.serialize_ros1(odom, odom.__msgtype__))
            u_nom = twist(*(float(value) for value in result.nominal_inputs[j]))
            writer.write(nominal, stamp + 1, store.serialize_ros1(u_nom, u_nom.__msgtype__))
            if j not in scan_at:
                continue
            scan = lidar.scan(scenario.world_at(scan_at[j]), result.states[j], time=scan_at[j])
            count = scan.ranges.shape[0]
            msg = T["sensor_msgs/msg/LaserScan"](
                header=header(t, "base_scan", n_scans),
                angle_min=scan.angle_min,
                angle_max=scan.angle_min + (count - 1) * scan.angle_increment,
                angle_increment=scan.angle_increment,
                time_increment=0.0,
                scan_time=scenario.lidar.period,
                range_min=scan.range_min,
                range_max=scan.range_max,
                ranges=scan.ranges.astype(np.float32),
                intensities=np.zeros(0, dtype=np.float32),
            )
            writer.write(scans, stamp + 2, store.serialize_ros1(msg, msg.__msgtype__))
            n_scans += 1
    return target
