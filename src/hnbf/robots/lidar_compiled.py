"""The LIDAR filter's compiled steps (:mod:`hnbf.robots.lidar_jit`, numba): their constants,
one call each for explicit points, a scan's beams and the stored scan at the current pose, and
the result of the outcomes they decide (u_nom kept, QP (14) solved and accepted)."""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf import _jit
from hnbf._typing import FloatArray
from hnbf.core.barriers import ActiveSet
from hnbf.core.class_k import Power
from hnbf.core.filtering.qp import within_tolerance
from hnbf.core.filtering.result import FilterResult
from hnbf.core.filtering.solve import PLANAR
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar_coverage import _TURN
from hnbf.robots.lidar_inputs import MAX_COORDINATE, _bound_coordinates
from hnbf.robots.lidar_rows import _EMPTY, _NO_POSE, _LocalRows, unit_vectors
from hnbf.robots.lidar_sampled import call_timing

if TYPE_CHECKING:
    from collections.abc import Callable

    from hnbf.core.barriers.active_set import RowData
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.lidar_rows import _Frame

__all__ = [
    "compiled_filter",
    "compiled_fresh_scan",
    "compiled_kernels",
    "compiled_moved",
    "compiled_points",
    "compiled_result",
    "compiled_scan",
    "moved_result",
    "scan_result",
    "with_bounds",
]


def compiled_kernels(
    lidar: LidarSafetyFilter,
) -> tuple[tuple[Any, ...] | None, FloatArray, FloatArray]:
    """The compiled steps of :mod:`hnbf.robots.lidar_jit` (points, scan, stored scan at
    the current pose, the store of new points or of a new scan's beams, the points' step of
    :func:`compiled_filter`, the store of a scan not classified yet and the fused scan step of
    ``LidarSafetyFilter.update_and_filter``, then the scan step's machine code for a
    :class:`~hnbf.LaserScan` itself and the fresh scan's step of :func:`compiled_fresh_scan`)
    and their constants, or None.

    They serve the planar backend with α(h) = γ h^p (the default γh³ included) when
    numba is installed (:func:`hnbf._jit.enabled`), with or without ``control_period``
    (the sampled rows of static points: T, V and ω̄ are constants, τ + the scan's age and
    the margin's reach are passed per call, :func:`~hnbf.robots.lidar_sampled.call_timing`).
    The first filter of a process compiles them (a few seconds in a fresh environment, about
    0.35 s from numba's cache on this project's test machine), here at construction rather
    than at the first control step.
    """
    alpha = lidar.alpha
    if lidar.backend != PLANAR or type(alpha) is not Power or not _jit.enabled():
        return None, _EMPTY, _EMPTY.reshape(0, 5)
    from hnbf.robots import lidar_jit

    orthogonal = math.nan if lidar._orthogonal_scale is None else lidar._orthogonal_scale
    parameters = np.array(
        (lidar._l, lidar._d2, lidar.eps, alpha.gamma, float(alpha.p), *lidar._T,
         *lidar._inverse_weight, lidar._n_scale, orthogonal, 0.0, *(math.nan,) * 4,
         MAX_COORDINATE, alpha.recovery,
         0.0 if lidar.timing is None else lidar.timing.control_period, *lidar._motion),
    )  # fmt: skip
    assert parameters.shape == (len(lidar_jit.PARAMETERS),)
    assert lidar_jit.PARAMETERS[_BOUNDED] == "bounded"
    parameters, rows = with_bounds(lidar, parameters)
    kernels = (
        lidar_jit.compiled_points_step(),
        lidar_jit.compiled_scan_step(),
        lidar_jit.compiled_moved_step(),
        lidar_jit.compiled_store_step(),
        lidar_jit.compiled_scan_store_step(),
        lidar_jit.compiled_filter_step(),
        lidar_jit.compiled_fresh_store_step(),
        lidar_jit.compiled_fresh_moved_step(),
        lidar_jit.compiled_fresh_scan_step(),
    )
    if any(kernel is None for kernel in kernels):  # numba failed to compile: NumPy
        return None, _EMPTY, _EMPTY.reshape(0, 5)
    # The scan steps of a LaserScan take only arrays of its own and of the filter's caches,
    # of their signatures' types (LidarSafetyFilter._fresh_step for the fused step, appended
    # for compiled_scan): their machine code is called without numba's dispatch, which types
    # every argument (about 0.5 µs of a scan's step for the dozen of compiled_scan).
    entry = _jit.entry_point
    return (*kernels[:7], entry(kernels[7]), entry(kernels[1]), entry(kernels[8])), parameters, rows


_BOUNDED = 15
"""Where the kernel's parameters hold the input bounds: bounded, v_min, ω_min, v_max, ω_max
(:data:`hnbf.robots.lidar_jit.PARAMETERS`)."""


def with_bounds(lidar: LidarSafetyFilter, parameters: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The kernel's ``parameters`` with the filter's input bounds now (its ``lower`` and
    ``upper``, as ``_install_bounds`` set them), and the (K, 5) rows of those bounds."""
    bounds = lidar._bounds
    parameters = parameters.copy()
    parameters[_BOUNDED] = float(bounds is not None)
    parameters[_BOUNDED + 1 : _BOUNDED + 5] = (math.nan,) * 4 if bounds is None else bounds
    return parameters, np.array(lidar._bound_rows, dtype=np.float64).reshape(-1, 5)


def compiled_points(
    lidar: LidarSafetyFilter,
    points: FloatArray,
    v: float,
    omega: float,
    name: str | None = "scan_or_points",
) -> FilterResult | None:
    """Alg. 2 on explicit points in one compiled call (:func:`lidar_jit.points_step`):
    the command of :meth:`LidarSafetyFilter._solve` on :func:`point_rows`, bit for bit, or
    None when the kernel leaves the call to them (an overflow, a degenerate or infeasible QP,
    or a command the acceptance test refuses). A coordinate beyond
    :data:`~hnbf.robots.lidar.MAX_COORDINATE` or not finite raises the typed error that names
    ``name`` (the caller's points), or, with ``name=None`` (a scan's own points, whose rows
    :func:`scan_rows` forms unchecked), leaves the call to them too."""
    assert lidar._kernels is not None
    if not points.flags.c_contiguous:
        points = np.ascontiguousarray(points)
    latency, reach = _NO_TIMING if lidar.timing is None else call_timing(lidar)
    n = points.shape[0]
    h_all, kept, command = _empty(n), _empty(n, _INDEX), _empty(2)
    start = _clock()
    outcome, h_min, count, residual = lidar._kernels[0](
        points, v, omega, latency, reach, lidar._kernel_parameters, lidar._kernel_bounds, h_all,
        kept, command,
    )  # fmt: skip
    elapsed = _clock() - start
    if outcome <= 0:  # UNDECIDED, or INVALID: an absurd or non-finite coordinate
        if outcome and name is not None:
            _bound_coordinates(points, name)  # raises the typed error
        return None
    rows = _LocalRows(
        None if count == n else kept[:count], h_min, None,
        ("points", None, h_all, points.copy() if points.flags.writeable else points, lidar._l),
        count,
    )  # fmt: skip
    return compiled_result(
        lidar, outcome, rows.h_min, rows.count, (_LocalRows.row_data, (rows,)), v, omega,
        command, residual, elapsed,
    )  # fmt: skip


def compiled_filter(lidar: LidarSafetyFilter, points: Any, u_nom: Any) -> FilterResult | None:
    """``LidarSafetyFilter.filter(points, u_nom)`` in the common case, with the least Python
    around one compiled call: a C-contiguous (N ≥ 1, 2) float64 array of points (the kernel's
    signatures check the dtype and the layout) and a float64 (2,) array or a tuple of two
    floats for u_nom, finite, on a filter without a static map or a control period (the caller
    checks those). The same result as :func:`compiled_points`
    bit for bit; None for anything else (other inputs, the kernel's undecided or invalid
    outcomes, a refused command), and the caller runs the whole filter, errors included.
    Its call and result repeat :func:`compiled_points` and :func:`compiled_result` inline on
    purpose: sharing them measured 0.5 µs more, a tenth of the binding step at K = 1. Its
    kernel (:func:`lidar_jit.filter_step`) keeps h_i and I_ε to itself: six arguments and
    one array to allocate; the active set forms its rows when first read
    (:func:`point_row_data`) from a copy of the caller's points (none for a read-only array,
    such as ``LaserScan.points()``), so they are the call's rows, as on the NumPy path."""
    if type(u_nom) is _ndarray:
        if u_nom.dtype is not _FLOAT or u_nom.shape != _PAIR:
            return None
        v, omega = u_nom.tolist()
        nominal = u_nom.copy()
    elif type(u_nom) is tuple and len(u_nom) == 2:
        v, omega = u_nom
        if type(v) is not float or type(omega) is not float:
            return None
        nominal = _empty(2)
        nominal[0] = v
        nominal[1] = omega
    else:
        return None
    shape = points.shape
    if not (_isfinite(v) and _isfinite(omega)) or len(shape) != 2 or shape[1] != 2:
        return None
    kernels = lidar._kernels
    if not shape[0] or kernels is None:
        return None
    command = _empty(2)
    start = _clock()
    try:
        outcome, h_min, count, residual = kernels[5](
            points, v, omega, lidar._kernel_parameters, lidar._kernel_bounds, command
        )
    except TypeError:  # not a C-contiguous float64 array: the kernel has no version for it
        return None
    elapsed = _clock() - start
    if outcome == 1:  # KEPT: u = u_nom satisfies every row and the bounds
        residual = elapsed = 0.0
    elif outcome != 2 or not within_tolerance(residual):  # SOLVED (u finite) and accepted
        return None
    lidar._last_h = h_min
    # The rows of I_ε are formed from the points again when read (the kernel keeps its own).
    # A caller's array may be filled again in place before the rows are read: its points now.
    rows = (
        points.copy() if points.flags.writeable else points,
        h_min,
        count,
        lidar._kernel_parameters,
    )
    return _result(
        command, "optimal", h_min, _lazy(h_min, count, point_row_data, (), rows), residual,
        _zeros(count), PLANAR, elapsed, nominal,
    )  # fmt: skip


def point_row_data(
    points: FloatArray, h_min: float, count: int, parameters: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
    """The rows of :func:`compiled_filter`'s active set, those of the ``count`` points z_i
    with h_i = ‖z_i − l e1‖² − d² ≤ h + ε [m²] (l, d² and ε of the kernel's ``parameters``,
    h = ``h_min``), as :func:`~hnbf.robots.lidar_rows.point_rows` forms them, bit for bit
    (:meth:`_LocalRows.row_data`)."""
    l, d2 = float(parameters[0]), float(parameters[1])
    limit = h_min + float(parameters[2])
    differences = points - np.array((l, 0.0))
    squares = differences * differences
    h = squares[:, 0] + squares[:, 1]
    h -= d2
    indices = None if count == h.shape[0] else (h <= limit).nonzero()[0]
    source = ("points", differences, h, points, l)
    return _LocalRows(indices, h_min, None, source, count).row_data()


def compiled_scan(
    lidar: LidarSafetyFilter, scan: LaserScan, v: float, omega: float
) -> FilterResult | None:
    """:func:`compiled_points` for a scan's beams (:func:`lidar_jit.scan_step`): the
    command of :meth:`LidarSafetyFilter._solve` on :func:`scan_rows`, bit for bit, or None."""
    assert lidar._kernels is not None
    two_l_cos, negative_directions = unit_vectors(lidar, scan)
    ranges = scan.obstacle_ranges
    latency, reach = _NO_TIMING if lidar.timing is None else call_timing(lidar)
    n = ranges.shape[0]
    g_all, kept, command = _empty(n), _empty(n, _INDEX), _empty(2)
    # A LaserScan's obstacle ranges are read-only native float64, C-contiguous and aligned,
    # as the tables (unit_vectors): its step's machine code; a subclass's, numba's dispatch.
    kernels = lidar._kernels
    step = kernels[8] if type(scan) is LaserScan else kernels[1]
    start = _clock()
    outcome, h_min, count, residual = step(
        ranges, two_l_cos, negative_directions, v, omega, latency, reach,
        lidar._kernel_parameters, lidar._kernel_bounds, g_all, kept, command,
    )  # fmt: skip
    elapsed = _clock() - start
    if not outcome:  # UNDECIDED
        return None
    outputs = (g_all, kept, command)
    return scan_result(lidar, scan, ranges, negative_directions,
                       (outcome, h_min, count, residual), outputs, v, omega, elapsed)  # fmt: skip


def scan_result(
    lidar: LidarSafetyFilter, scan: LaserScan, ranges: FloatArray,
    negative_directions: FloatArray, outcome: tuple[int, float, int, float],
    outputs: tuple[FloatArray, Any, FloatArray], v: float, omega: float, elapsed: float,
) -> FilterResult | None:  # fmt: skip
    """The result of :func:`lidar_jit.scan_step`'s decided ``outcome`` (outcome, h, rows,
    residual) and ``outputs`` (g_i, I_ε, u) on ``scan``'s obstacle ``ranges``, or None
    (refused by :func:`compiled_result`): its rows formed from the beams when read."""
    state, h_min, count, residual = outcome
    g_all, kept, command = outputs
    rows = _LocalRows(
        kept[:count], h_min, scan.valid_mask,
        ("scan", ranges, g_all, negative_directions, lidar._l, lidar._h_offset),
    )  # fmt: skip
    return compiled_result(
        lidar, state, rows.h_min, rows.count, (_LocalRows.row_data, (rows,)), v, omega,
        command, residual, elapsed,
    )  # fmt: skip


def compiled_fresh_scan(
    lidar: LidarSafetyFilter, scan: LaserScan, pose: tuple[float, float, float], v: float,
    omega: float,
) -> FilterResult | None:  # fmt: skip
    """``LidarSafetyFilter.filter`` on a :class:`~hnbf.LaserScan` not classified yet, of
    its own class, without a ``valid=`` mask, whose beams tile a turn, seen from a sensor on
    the axle (``pose``, the scan's mount as the filter takes it, the origin): classified and
    filtered in one compiled call (:func:`lidar_jit.fresh_scan_step`). Where every beam is in
    range or +inf and one returns, the scan covers every direction and is not blind, so the
    filter's coverage rule leaves it to :func:`compiled_scan`, whose result this is, bit for
    bit; otherwise the scan keeps the classification (whole or not) and None leaves the rest
    to the filter. None at once, nothing changed, for a scan or filter outside those premises
    (numba off included)."""
    kernels = lidar._kernels
    ranges = scan._ranges
    n = ranges.shape[0]
    if (
        kernels is None
        or scan._classes is not None
        or type(scan) is not LaserScan
        or scan._mask is not None
        or pose != _NO_POSE
        or n * scan._angle_increment < _TURN  # a field of view short of a turn: the whole rule
    ):
        return None
    two_l_cos, negative_directions = unit_vectors(lidar, scan)
    latency, reach = _NO_TIMING if lidar.timing is None else call_timing(lidar)
    masks = _empty((2, n), _BOOL)
    g_all, kept, command = _empty(n), _empty(n, _INDEX), _empty(2)
    start = _clock()
    n_in, n_positive_inf, outcome, h_min, count, residual = kernels[9](
        ranges, scan._range_min, scan._in_range_limit(), masks, two_l_cos,
        negative_directions, v, omega, latency, reach, lidar._kernel_parameters,
        lidar._kernel_bounds, g_all, kept, command,
    )  # fmt: skip
    elapsed = _clock() - start
    if not scan._adopt_masks(masks, n_in, n_positive_inf) or not outcome:
        return None  # (other readings, no return, or UNDECIDED: the filter's whole step)
    outputs = (g_all, kept, command)
    return scan_result(lidar, scan, ranges, negative_directions,
                       (outcome, h_min, count, residual), outputs, v, omega, elapsed)  # fmt: skip


def compiled_moved(
    lidar: LidarSafetyFilter, frame: _Frame, v: float, omega: float
) -> FilterResult | None:
    """:func:`compiled_points` for the stored scan at the current pose, eq. (15)
    (:func:`lidar_jit.moved_step`): the command of :meth:`LidarSafetyFilter._solve` on
    :func:`moved_rows`, bit for bit, or None."""
    assert lidar._kernels is not None
    _, zx, zy, norm2, (cos_d, sin_d, bx, by), _ = frame
    latency, reach = _NO_TIMING if lidar.timing is None else call_timing(lidar)
    n = zx.shape[0]
    g_all, kept, command = _empty(n), _empty(n, _INDEX), _empty(2)
    start = _clock()
    outcome, h_min, count, residual = lidar._kernels[2](
        zx, zy, norm2, (cos_d, sin_d, bx, by), v, omega, latency, reach,
        lidar._kernel_parameters, lidar._kernel_bounds, g_all, kept, command,
    )  # fmt: skip
    elapsed = _clock() - start
    return moved_result(
        lidar, zx, zy, frame[4], (outcome, h_min, count, residual), g_all, kept, command, v,
        omega, elapsed,
    )  # fmt: skip


def moved_result(
    lidar: LidarSafetyFilter, zx: FloatArray, zy: FloatArray,
    frame: tuple[float, float, float, float], outcome: tuple[int, float, int, float],
    g_all: FloatArray, kept: Any, command: FloatArray, v: float, omega: float, elapsed: float,
) -> FilterResult | None:  # fmt: skip
    """The result of :func:`lidar_jit.moved_step`'s ``outcome`` (outcome, h, rows, residual)
    for the stored rows z_x, z_y at ``frame`` (cos Δ, sin Δ, b_x, b_y), or None (undecided, or
    refused by :func:`compiled_result`)."""
    state, h_min, count, residual = outcome
    if not state:  # UNDECIDED
        return None
    cos_d, sin_d, bx, by = frame
    l = lidar._l
    cx, cy = bx + l * cos_d, by - l * sin_d
    h_offset = cx * cx + cy * cy - lidar._d2
    # The rows of I_ε are gathered when read (moved_row_data), not per call.
    source = ("moved", zx, zy, cos_d, sin_d, bx, by, l, h_offset, g_all)
    return compiled_result(
        lidar, state, h_min, count, (moved_row_data, (kept[:count], h_min, source)), v, omega,
        command, residual, elapsed,
    )  # fmt: skip


def moved_row_data(
    indices: Any, h_min: float, source: tuple[Any, ...]
) -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
    """The rows of :func:`moved_result`'s active set: those of the stored points ``indices``
    with the ``source`` of :class:`~hnbf.robots.lidar_rows._LocalRows` (``"moved"``), made
    when they are first read (:meth:`_LocalRows.row_data`)."""
    return _LocalRows(indices, h_min, None, source).row_data()


def compiled_result(
    lidar: LidarSafetyFilter, outcome: int, h_min: float, count: int,
    rows: tuple[Callable[..., RowData], tuple[Any, ...]], v: float, omega: float,
    command: FloatArray, residual: float, elapsed: float,
) -> FilterResult | None:  # fmt: skip
    """The result of a compiled step that kept u_nom or solved QP (14) (``outcome``; the
    step wrote u to ``command``) with h = ``h_min`` and ``count`` almost-active rows, made by
    ``load(*args)`` = ``rows`` when first read, or None when the solved command fails the
    acceptance test or a static map's row is almost active (the scan's QP is not the whole
    QP then: ``LidarSafetyFilter._with_map``)."""
    if lidar._static_map is not None:
        static_map, row = lidar._map_value()
        if static_map.joins(row, h_min, lidar.eps):
            return None
    # The one acceptance test: a SOLVED command is finite (the kernels return UNDECIDED for an
    # overflow in forming u), so its reported residual decides, as in compiled_filter.
    if outcome != 1 and not within_tolerance(residual):
        return None
    nominal = _empty(2)
    nominal[0] = v
    nominal[1] = omega
    lidar._last_h = h_min
    # KEPT: u = u_nom satisfies every row and the bounds; SOLVED: the planar method's optimum
    # with its own residual (planar.accepted's result, built here in one step).
    if outcome == 1:
        residual, elapsed = 0.0, 0.0
    load, arguments = rows
    return _result(
        command, "optimal", h_min, _lazy(h_min, count, load, (), arguments), residual,
        _zeros(count), PLANAR, elapsed, nominal,
    )  # fmt: skip


_clock = time.perf_counter
_empty = np.empty
_zeros = np.zeros
_ndarray = np.ndarray
_FLOAT = np.dtype(np.float64)
_PAIR = (2,)
_result = FilterResult.of
_lazy = ActiveSet.lazy  # active_set's set, without its call
_isfinite = math.isfinite
_INDEX = np.dtype(np.int64)
_BOOL = np.dtype(np.bool_)
_NO_TIMING = (0.0, 0.0)
