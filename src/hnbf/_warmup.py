"""Warm-up at construction: nothing a filter's calls can reach is compiled, loaded, imported or
run for the first time on the control path (issue 22).

The first call of a path used to pay for everything done once per process: numba loading (or
compiling) a kernel for the types it is first called with, ``qpsolvers`` and its backends
imported by the first relaxed QP (hundreds of ms), DAQP's first import, a solver's first
solve. :func:`warm` runs a throwaway filter of the same kind and configuration through
every path (free, binding and infeasible scenes; points, scans, moving points, stored scans,
batches; the sampled rows) once per process and configuration, so that the filter's own
first call costs what its hundredth does. The caller's filter is never called: its state
(stored scans, messages, memory) stays as constructed.

A failure of a warm-up call (a configuration the throwaway scenes do not suit) only leaves
that path cold: it is logged, never raised. Warnings of the throwaway calls are dropped,
except :class:`~hnbf.errors.CompilationWarning` (a broken numba install), which is passed on.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import warnings
from collections.abc import Callable, Hashable
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf import _jit
from hnbf.errors import CompilationWarning

logger = logging.getLogger(__name__)

__all__ = ["fleet", "lidar", "safety", "warm", "warmed"]

_done: set[tuple[Hashable, bool]] = set()
_lock = threading.Lock()  # one warm-up at a time; a filter built meanwhile waits for it
_inside = threading.local()  # ``active`` in the thread running one: its filters skip theirs


def warmed(key: Hashable) -> bool:
    """Whether the warm-up ``key`` ran in this process (with numba as it is enabled now)."""
    return (key, _jit.enabled()) in _done


def warm(key: Hashable, run: Callable[[], object]) -> None:
    """Run ``run()`` once per process and ``key`` (and state of :func:`hnbf._jit.enabled`);
    never inside another warm-up (the throwaway filters it builds skip theirs).

    The throwaway calls' warnings are caught with :class:`warnings.catch_warnings`, which
    acts on the whole process: for the duration of a warm-up (the first filter of each
    configuration), other threads' warnings are caught too (docs/wrapping.md, Threads).
    """
    done = (key, _jit.enabled())
    if done in _done or getattr(_inside, "active", False):
        return
    with _lock:
        if done in _done:  # another thread warmed it while this one waited
            return
        _inside.active = True
        started = time.perf_counter()
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    run()
                except Exception as error:  # a cold path costs time later, never a filter
                    logger.warning("hnbf: warm-up %r stopped early: %r", key, error)
        finally:
            _inside.active = False
        _done.add(done)
    for warning in caught:
        if issubclass(warning.category, CompilationWarning):
            warnings.warn(warning.message, warning.category, stacklevel=3)
    logger.debug("warm-up %r took %.3f s", key, time.perf_counter() - started)


def _quiet(call: Callable[..., object], *args: Any, **options: Any) -> None:
    """``call(*args, **options)``; a typed hnbf error (a throwaway scene the configuration
    refuses) is fine."""
    from hnbf.errors import HNBFError

    try:
        call(*args, **options)
    except HNBFError as error:
        logger.debug("warm-up call refused: %s", error)


# ---------------------------------------------------------------------- scenes
def ranges(beams: int = 360, close: bool = False) -> np.ndarray:
    """A scan from inside a 2 m × 3 m box with one circle ahead (0.1 m away with ``close``)."""
    angles = -math.pi + (2.0 * math.pi / beams) * np.arange(beams)
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        out = np.minimum(
            np.abs(np.where(c > 0, 1.0, -1.0) / c), np.abs(np.where(s > 0, 1.5, -1.5) / s)
        )
    cx, radius = (0.35, 0.25) if close else (0.6, 0.2)
    along = cx * c
    gap = along * along - (cx * cx - radius * radius)
    hit = (gap >= 0.0) & (along > 0.0)
    out = np.where(hit, np.minimum(out, along - np.sqrt(np.maximum(gap, 0.0))), out)
    out[::37] = math.nan  # dropped beams
    return np.clip(out, 0.13, 3.4)


def points(close: bool = False) -> np.ndarray:
    """Robot-frame points: an arc 0.3 m ahead and a few others (one inside d with ``close``)."""
    angle = np.linspace(-0.5, 0.5, 9)
    arc = 0.3 * np.column_stack((np.cos(angle), np.sin(angle)))
    out = np.concatenate((arc, [[1.0, 1.0], [-1.2, 0.4], [0.2, -1.5]]))
    if close:
        out[4] = (0.1, 0.0)
    return out


def _scan(
    values: np.ndarray, stamp: float | None = None, field: float = 2.0 * math.pi
) -> LaserScan:
    """A LaserScan of ``values`` spread over ``field`` [rad] centred ahead."""
    from hnbf.robots.laser_scan import LaserScan

    count = values.shape[0]
    return LaserScan(values, -field / 2.0, field / count, 0.12, 3.5, stamp)


# ---------------------------------------------------------------------- the filters
def lidar(flt: LidarSafetyFilter) -> None:
    """Warm every path of a :class:`~hnbf.LidarSafetyFilter` configured as ``flt``."""
    key = (
        "lidar", flt.backend, flt.timing is not None, type(flt.alpha).__name__,
        flt.on_infeasible, flt.lower is not None, flt.unseen,
    )  # fmt: skip
    warm(key, lambda: _lidar_paths(flt))


def _lidar_paths(flt: LidarSafetyFilter) -> None:
    from hnbf.robots.batch import ScanGeometry
    from hnbf.robots.lidar import LidarSafetyFilter

    timing = flt.timing
    twin = LidarSafetyFilter(
        flt.nid_offset, flt.safe_distance, alpha=flt.alpha, eps=flt.eps, weight=flt.weight,
        input_bounds=None if flt.lower is None or flt.upper is None else (flt.lower, flt.upper),
        backend=flt.backend, on_infeasible=flt.on_infeasible, on_blind="stop",
        control_period=None if timing is None else timing.control_period,
        latency=None if timing is None else timing.latency, unseen=flt.unseen,
    )  # fmt: skip
    from hnbf.robots.scan_velocity import estimate_point_velocities

    # The velocity estimate of the node and the simulator (velocities="estimated"): its
    # imports (scipy's k-d tree and graph components) and its static test.
    cloud = points(close=True)
    _quiet(estimate_point_velocities, cloud, cloud + 0.04, 0.2)
    nominals = ((0.2, 0.0), (0.0, 0.0), (-0.2, 1.0), (0.2, -2.0))
    for close in (False, True):
        cloud = points(close)
        moving = np.tile((-0.3, 0.1), (cloud.shape[0], 1))
        for u in nominals:
            _quiet(twin.filter, cloud, u)
            _quiet(twin.filter, _scan(ranges(close=close), 0.0), u, time=0.01)
            _quiet(twin.filter, cloud, u, moving)
    narrow = ranges(270, close=False)
    _quiet(twin.filter, _scan(narrow, 0.0, 1.5 * math.pi), (0.2, 0.0), time=0.0)
    _quiet(twin.filter, _scan(narrow, 0.0, 1.5 * math.pi), (-0.2, 0.0), time=0.0)
    _quiet(twin.filter, _scan(np.full(360, math.nan), 0.0), (0.2, 0.0), time=0.0)
    pose = np.zeros(3)
    for step, close in enumerate((False, True, False)):
        scan = _scan(ranges(close=close), 0.1 * step)
        _quiet(twin.update_scan, scan, pose, time=0.1 * step, warn=False)
        for u in nominals:
            _quiet(twin.filter_at, np.array((0.01, 0.0, 0.02)), u, time=0.1 * step + 0.01)
    moving_scan = _scan(ranges(), 0.5)
    count = len(moving_scan.points())
    _quiet(
        twin.update_scan, moving_scan, pose, time=0.5, warn=False, velocities=np.zeros((count, 2))
    )
    _quiet(twin.filter_at, pose, (0.2, 0.0), time=0.51)
    geometry = ScanGeometry(-math.pi, 2.0 * math.pi / 360, 0.12, 3.5)
    batch = np.stack([ranges(close=bool(b % 2)) for b in range(4)])
    u_batch = np.array(nominals)
    _quiet(twin.filter_batch, batch, u_batch, geometry=geometry)
    _quiet(twin.filter_batch, [points(bool(b % 2)) for b in range(4)], u_batch)


def fleet(flt: MultiRobotFilter) -> None:
    """Warm every path of a :class:`~hnbf.MultiRobotFilter` configured as ``flt``."""
    per_robot = flt.lower is not None and flt.lower.ndim == 2
    key = (
        "fleet", flt.dynamics, flt.mode, flt.backend, flt.timing is not None, per_robot,
        bool(flt.cooperative.all()), type(flt.alpha).__name__, flt.on_infeasible,
        flt.lower is not None, flt.unseen, flt.scan_velocities,
    )  # fmt: skip
    warm(key, lambda: _fleet_paths(flt))


def _fleet_paths(flt: MultiRobotFilter) -> None:
    from hnbf.robots.batch import ScanGeometry
    from hnbf.robots.multi_robot import MultiRobotFilter

    N = 4
    bounds = None
    if flt.lower is not None and flt.upper is not None:
        lower, upper = flt.lower, flt.upper
        if lower.ndim == 2:
            lower, upper = np.tile(lower[0], (N, 1)), np.tile(upper[0], (N, 1))
        bounds = (lower, upper)
    twin = MultiRobotFilter(
        N, dynamics=flt.dynamics, nid_offset=flt.nid_offset,
        safe_distance=float(flt.safe_distance.min()), gamma=flt.gamma, alpha=flt.alpha,
        eps=flt.eps, input_bounds=bounds, mode=flt.mode, backend=flt.backend,
        on_infeasible=flt.on_infeasible, max_message_age=None, max_scan_age=None,
        control_period=flt.control_period, latency=flt.latency,
        cooperative=None if flt.cooperative.all() else [False, True, True, True],
        unseen=flt.unseen, scan_velocities=flt.scan_velocities,
    )  # fmt: skip
    unicycle = flt.dynamics == "unicycle"
    gap = 2.0 * float(flt.pair_distance.min())
    layouts = (
        np.array([[0.0, 0.0, 0.0], [3.0, 0.0, math.pi], [0.0, 3.0, 0.0], [3.0, 3.0, 1.0]]),
        np.array([[0.0, 0.0, 0.0], [gap, 0.0, math.pi], [0.0, gap, -1.5], [gap, gap, 2.0]]),
        np.array([[0.0, 0.0, 0.0], [0.5 * gap, 0.0, math.pi], [0.0, 3.0, 0.0], [3.0, 3.0, 0.0]]),
    )
    nominals = (np.tile((0.2, 0.0), (N, 1)), np.tile((0.2, 1.0), (N, 1)), np.zeros((N, 2)))
    geometry = ScanGeometry(-math.pi, 2.0 * math.pi / 360, 0.12, 3.5)
    for index, layout in enumerate(layouts):
        states = layout if unicycle else layout[:, :2]
        clouds = [points(i == 0) for i in range(N)]
        if flt.mode == "decentralized":
            _quiet(twin.communicate, states[:, :2], index + 1.0)
        for u in nominals:
            _quiet(twin.filter, states, u)
            _quiet(twin.filter, states, u, points=clouds)
            moving = [np.full((cloud.shape[0], 2), -0.2) for cloud in clouds]
            _quiet(twin.filter, states, u, points=clouds, velocities=moving)
            if unicycle:
                rows = np.stack([ranges(close=i == 0) for i in range(N)])
                _quiet(twin.filter, states, u, scans=rows, geometry=geometry)
                scans = [_scan(row) for row in rows]
                scans[1] = _scan(ranges(270), None, 1.5 * math.pi)
                scans[2] = _scan(np.full(360, math.nan))
                _quiet(twin.filter, states, u, scans=scans)
                # Stamped scans one period apart: the estimate of scan_velocities="estimated",
                # a disk that came 4 cm closer.
                for stamp, shift in ((10.0 * index, 0.0), (10.0 * index + 0.2, 0.04)):
                    near = ranges(close=True) - shift
                    _quiet(twin.filter, states, u, scans=[_scan(near, stamp)] * N, time=stamp)


def safety(flt: SafetyFilter) -> None:
    """Warm the solver, check and policy paths of a :class:`~hnbf.SafetyFilter` configured
    as ``flt`` (its own barrier's plan is compiled, and its kernel loaded, at construction)."""
    m = flt.system.input_dim
    key = (
        "safety", flt.backend, m, flt.timing is not None, flt.on_infeasible,
        flt.lower is not None, flt.upper is not None,
    )  # fmt: skip
    warm(key, lambda: _safety_paths(flt))


def _safety_paths(flt: SafetyFilter) -> None:
    from hnbf.core.barriers import DiskBarrier
    from hnbf.core.synthesis import SafetyFilter
    from hnbf.core.systems import SingleIntegrator

    m = flt.system.input_dim
    timing = flt.timing
    unit = np.eye(m)[0]
    barrier = DiskBarrier(0.5 * unit, 0.6) & DiskBarrier(-0.5 * unit, 0.6)
    bounds = None
    if flt.lower is not None or flt.upper is not None or timing is not None:
        bounds = (np.full(m, -1.0), np.full(m, 1.0))
    twin = SafetyFilter(
        SingleIntegrator(m), barrier, alpha=1.0, eps=0.3, input_bounds=bounds,
        backend=flt.backend, on_infeasible=flt.on_infeasible,
        control_period=None if timing is None else timing.control_period,
        latency=None if timing is None else timing.latency,
    )  # fmt: skip
    for x in (3.0 * unit, 1.2 * unit, 1.11 * unit, np.zeros(m)):
        for u in (-unit, unit, np.zeros(m), 2.0 * np.ones(m)):
            _quiet(twin.filter, x, u)


if TYPE_CHECKING:
    from hnbf.core.synthesis import SafetyFilter
    from hnbf.robots.laser_scan import LaserScan
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.multi_robot import MultiRobotFilter
