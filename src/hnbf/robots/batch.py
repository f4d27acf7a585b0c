"""Alg. 2 for many independent robots at once: :func:`filter_batch` and its batched kernel.

B robots, each with its own scan (or robot-frame points) and nominal input, are filtered in
one call. Every stage of :meth:`hnbf.LidarSafetyFilter.filter` is vectorised over the batch:

1. **minima** (:class:`ScanMinima`): the beams of B scans of one geometry are a (B, K) array;
   g_i = r_i (r_i − 2 l cos α_i), h_b = min_i g_i + l² − d² and the almost-active set
   I_ε,b = {i : g_i ≤ min g + ε} take about eight passes over the readings, with the same
   floating-point operations as the single-robot filter. Only the scans with an unusual
   reading (NaN, −inf or one below range_min, a finite one at or above range_max) are classified by
   :class:`~hnbf.LaserScan`'s rules; a healthy scan's ranges are its obstacle ranges. With
   numba one compiled pass classifies every beam by those rules and forms the same arrays
   (:mod:`hnbf.robots.batch_rows_jit`);
2. **blindness**: the travel-sector coverage rule of :meth:`~hnbf.LidarSafetyFilter.filter`
   over the batch, from the usable-beam counts (a healthy full-circle scan is never blind);
3. **certificate**: the single filter's test α(h_b) > 2 √(h_b + ε + d²) ‖L⁻¹u_nom‖ settles
   most robots (u = u_nom) before any row is gathered; the rows 2 q_iᵀ L⁻¹ u ≥ −α(h_i) of
   the others are gathered (q_i = (l − r_i cos α_i, −r_i sin α_i), or h_i = ‖q_i‖² − d² for
   explicit points, bit for bit the single filter's) and u_nom is kept where it meets them
   and the bounds;
4. **QP** (14) of the rest, min ‖G(u − u_nom)‖² s.t. the rows and lb ≤ u ≤ ub, by the exact
   dual active-set method of :func:`hnbf.backends.planar.solve_planar` (Goldfarb–Idnani in
   the plane, every working set of at most two rows) run in lockstep over the robots
   (:func:`hnbf.backends.planar_batch.solve_rows`, reached through the pipeline's
   :func:`hnbf.core.filtering.solve.solve_planar_batch`), each step a handful of (B, k) array
   operations, on the rows that can be active (those that hold on the ball
   ‖G(u − u_nom)‖ ≤ ‖G u_nom‖ cannot, :func:`within_ball`);
5. **acceptance**: each command's residual against its rows and bounds, the one test of
   :meth:`hnbf.core.filtering.SafetyQP.accept` (:data:`~hnbf.core.filtering.qp.ACCEPT_TOLERANCE`).

With numba and the single filter's compiled planar step (``backend="auto"`` or ``"planar"``
with α = γ hᵖ, continuous time), a batch of scans replaces stages 3's rows, 4 and 5 for the
robots the certificate does not settle: each takes the single filter's own compiled step on
its obstacle ranges (:func:`hnbf.robots.lidar_jit.scan_step`: its rows, certificate, planar
method and reported residual, accepted as :func:`~hnbf.robots.lidar_compiled.compiled_result`
accepts it), all in one compiled loop (:mod:`hnbf.robots.batch_jit`), so a decided robot's
command is the loop's bit for bit (``tests/robots/test_batch.py``); the step leaves a robot
it does not decide to the single filter as below. A batch of point sets goes through the
single filter's compiled points step for every robot instead of stages 1, 3, 4 and 5
(:func:`hnbf.robots.batch_jit.point_steps`: the coordinates' check, h_b, |I_ε,b|, the
certificate and the QP in one compiled loop). Other backends and a plain install keep the
lockstep method.

A robot whose case is not the common one (a blind scan, an α that overflows, a degenerate or
infeasible QP, a row violated at u_nom by less than :data:`MARGINAL_SLACK`, a sensor mounted
off the axle, every robot of a filter with ``control_period``, whose rows are the sampled
ones of :mod:`hnbf.core.sampled`) is handed to :meth:`LidarSafetyFilter.filter` itself, one
robot at a time, so statuses, the relaxation and the ``on_blind``/``on_infeasible`` policies
are those of the pipeline, never a second copy; so are the QPs of a batch with at most
:data:`FEW_QPS` of them (cheaper one by one). The result equals the loop
``[lidar.filter(scan_b, u_b) for b in range(B)]`` up to rounding (both are the exact optimum
of the same QP), with the same statuses: ``"recovering"`` wherever h_b < 0, as
:meth:`~hnbf.core.filtering.FilterResult.of` makes it.

This module is the front end; stages 1 and 3's rows are built in :mod:`hnbf.robots.batch_rows`,
stage 2's rule is :mod:`hnbf.robots.batch_coverage`, and stage 4's QPs go to the pipeline
(:func:`hnbf.core.filtering.solve.solve_planar_batch`, or through the compiled step its
compiled planar stage).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix
from hnbf.core.class_k import Power
from hnbf.core.filtering.qp import ACCEPT_TOLERANCE
from hnbf.core.filtering.solve import solve_planar_batch
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.robots.batch_coverage import _blindness, _maybe_unseen, blind_scans, unseen_room
from hnbf.robots.batch_rows import (
    BatchRows,
    FlatRows,
    ScanGeometry,
    ScanMinima,
    pad_rows,
    point_rows,
    row_slots,
    scan_rows,
    stacked_points,
)
from hnbf.robots.batch_rows import padded_rows as padded_rows
from hnbf.robots.batch_rows import point_values as point_values
from hnbf.robots.batch_rows import within_ball as within_ball
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar_inputs import _bound_coordinates
from hnbf.robots.lidar_rows import beam_vectors

if TYPE_CHECKING:
    from hnbf.robots.lidar import LidarSafetyFilter

# Imported "as" themselves: names this module held before the rows moved to batch_rows.
__all__ = [
    "BatchFilterResult",
    "BatchRows",
    "ScanGeometry",
    "ScanMinima",
    "blind_scans",
    "filter_batch",
    "point_rows",
    "scan_rows",
    "solve_rows",
]

solve_rows = solve_planar_batch
"""The batched planar kernel (:func:`hnbf.core.filtering.solve.solve_planar_batch`): B
two-input QPs in lockstep."""

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

MARGINAL_SLACK = 1e-9
"""Largest violation a1 v + a2 ω + α < 0 of a row at u_nom [units of the rows] that the batch
hands to the single filter: below its backend's tolerance (DAQP's primal_tol is 1e-11) the
loop may keep u_nom where the exact optimum moves by ~1e-11, so that filter decides."""

FEW_QPS = 6
"""At most this many robots that need the QP are solved by the single filter instead (the
lockstep method has a fixed cost of about a hundred small array operations per step). A
chosen threshold: ``bench_multi`` times the default only, no sweep backs the value."""


@dataclass(frozen=True)
class BatchFilterResult:
    """What :func:`filter_batch` did for each of B robots.

    Attributes:
        u: (B, 2) commands (v [m/s], ω [rad/s]), always finite.
        status: (B,) statuses (:data:`hnbf.core.filtering.result.Status` strings).
        h: (B,) composite barrier values h_b = min_i h_i [m²] (+inf with no point, NaN for a
            blind scan).
        active_count: (B,) number of almost-active rows |I_ε,b|.
        fallback: (B,) True for the robots solved one at a time by
            :meth:`LidarSafetyFilter.filter` (the uncommon cases, see :mod:`hnbf.robots.batch`, and
            the QPs of a batch with at most :data:`FEW_QPS` of them).
        solve_time: time spent in the QP stage of the whole batch [s] (batched kernel and
            fallbacks), without the row building.
        relaxed: (B,) whether u_b is a least-violation command of an infeasible QP
            (:attr:`hnbf.core.filtering.FilterResult.relaxed`: status ``"relaxed"``, or
            ``"recovering"`` with a violated row); only a fallback robot can be.
    """

    u: FloatArray
    status: np.ndarray[Any, np.dtype[np.str_]]
    h: FloatArray
    active_count: IntArray
    fallback: BoolArray
    solve_time: float
    relaxed: BoolArray

    def __len__(self) -> int:
        return int(self.u.shape[0])


def alpha_values(lidar: LidarSafetyFilter, h: FloatArray) -> FloatArray | None:
    """α(h_i) element-wise for a Power α (the filter's default γh³); None for another α,
    whose robots go through the single filter. Padding (h = +inf) gives +inf."""
    if not isinstance(lidar.alpha, Power):
        return None
    with np.errstate(over="ignore", invalid="ignore"):
        return lidar._alpha_values(h)  # the single filter's own operations, bit for bit


# ---------------------------------------------------------------------- the front end
def is_scan_list(value: Any) -> bool:
    """Whether ``value`` is a non-empty list or tuple whose first item is a LaserScan."""
    return isinstance(value, list | tuple) and bool(value) and isinstance(value[0], LaserScan)


def stack_scans(scans: Sequence[Any], name: str) -> tuple[FloatArray, ScanGeometry]:
    """The (B, K) ranges [m] of B :class:`~hnbf.LaserScan` messages of one geometry, and it.

    A beam with ``valid=False`` is invalid whatever it reads (LaserScan's rule): it reads NaN
    in the range array, which carries no mask, and NaN is invalid there too.

    Args:
        scans: B ≥ 1 LaserScans sharing one :class:`ScanGeometry` and beam count K.
        name: the argument's name, for the messages.

    Raises:
        InvalidParameterError: for an item that is not a LaserScan, or the first scan whose
            geometry differs from scan 0's (the message names the fields that differ).
        DimensionError: for no scans, or the first scan whose beam count differs.
    """
    if not scans:
        raise DimensionError(f"{name}: got no LaserScans, expected at least one")
    first = scans[0]
    if not isinstance(first, LaserScan):
        raise InvalidParameterError(
            f"{name}[0]: got {type(first).__name__}, expected a LaserScan like the others"
        )
    shared = ScanGeometry.of(first)
    beams = first.ranges.shape[0]
    rows: list[FloatArray] = []
    for b, scan in enumerate(scans):
        if not isinstance(scan, LaserScan):
            raise InvalidParameterError(
                f"{name}[{b}]: got {type(scan).__name__} in a sequence of LaserScans, expected "
                "LaserScans only (or a (B, K) range array with geometry=, or point arrays only)"
            )
        geometry = ScanGeometry.of(scan) if b else shared
        if geometry != shared:
            fields = ", ".join(
                f"{key} {getattr(geometry, key)!r} (scan 0: {getattr(shared, key)!r})"
                for key in ScanGeometry.__dataclass_fields__
                if getattr(geometry, key) != getattr(shared, key)
            )
            raise InvalidParameterError(
                f"{name}[{b}]: got a LaserScan of another geometry than {name}[0]: {fields}; "
                "expected scans of one geometry (filter the others in their own call)"
            )
        if scan.ranges.shape[0] != beams:
            raise DimensionError(
                f"{name}[{b}]: got {scan.ranges.shape[0]} beams, expected {beams} as "
                f"{name}[0] (scans of one geometry have one beam count)"
            )
        rows.append(
            scan.ranges if scan.valid is None else np.where(scan.valid, scan.ranges, np.nan)
        )
    return np.stack(rows).astype(np.float64, copy=False), shared


def as_range_batch(value: Any) -> FloatArray:
    from hnbf.robots.laser_scan import _real_array

    raw = _real_array(value, "scans_or_points", "a (B, K) array of ranges [m]", "real ranges [m]")
    if raw.ndim != 2 or raw.shape[1] == 0:
        raise DimensionError(
            f"scans_or_points: got an array of shape {raw.shape}, expected (B, K) ranges [m] "
            "of B scans with K ≥ 1 beams each (one geometry)"
        )
    return np.ascontiguousarray(raw, dtype=np.float64)


def as_point_batch(value: Any, *, bounded: bool = True) -> list[FloatArray]:
    """The B point arrays (K_b, 2) [m] of ``scans_or_points``, their coordinates checked
    (:func:`~hnbf.robots.lidar_inputs._bound_coordinates`) unless ``bounded`` is False."""
    from hnbf.robots.lidar import _as_points

    if isinstance(value, np.ndarray) and value.ndim == 3:
        return [
            _as_points(value[b], f"scans_or_points[{b}]", bounded=bounded)
            for b in range(value.shape[0])
        ]
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray):
        raise InvalidParameterError(
            f"scans_or_points: got {type(value).__name__}, expected a list of B LaserScans, a "
            "(B, K) range array with geometry=, or a sequence of B (K_b, 2) robot-frame point "
            "arrays [m]"
        )
    return [
        _as_points(points, f"scans_or_points[{b}]", bounded=bounded)
        for b, points in enumerate(value)
    ]


def filter_batch(
    lidar: LidarSafetyFilter,
    scans_or_points: ArrayLike | Sequence[ArrayLike],
    u_nom: ArrayLike,
    *,
    geometry: ScanGeometry | LaserScan | None = None,
) -> BatchFilterResult:
    """Filter B robots' nominal inputs against their own scans in one call (Alg. 2, batched).

    Robot b gets exactly what ``lidar.filter(scan_b, u_nom[b])`` gives it (same command up to
    rounding, same status and h); the filter's own state (stored scans, :attr:`last_h`) is
    not used. See :mod:`hnbf.robots.batch` for what is vectorised. The batched kernel is exact
    whatever ``lidar.backend`` is: with an exact backend (``auto``, ``planar``, ``dense``,
    ``daqp``, ``quadprog``) the loop gives the same command to rounding; with an iterative
    one (``cvxopt``, ``osqp``, ...) the loop's command is within that backend's tolerance of
    the batch's.

    Args:
        lidar: the filter whose parameters (l, d, α, ε, G, bounds, policies) every robot uses.
        scans_or_points: a list or tuple of B :class:`~hnbf.LaserScan` messages of one
            geometry (their ``valid`` masks kept), a (B, K) array of ranges [m], B scans of
            the one ``geometry``, or a sequence of B robot-frame point arrays (K_b, 2) [m]
            of any sizes (a (B, K, 2) array is taken as B point arrays).
        u_nom: (B, 2) nominal inputs (v [m/s], ω [rad/s]).
        geometry: with ranges, the :class:`ScanGeometry` the scans share (or a
            :class:`~hnbf.LaserScan` whose geometry they share); None for point arrays and
            LaserScans (which bring their own; if given it must be theirs).

    Returns:
        The :class:`BatchFilterResult`.

    Raises:
        DimensionError: for shapes that disagree (B rows of ``u_nom``, (B, K) ranges,
            LaserScans with different beam counts).
        InvalidParameterError: for non-finite inputs or points, as the single filter, or
            LaserScans of different geometries (naming the first that differs).
        InfeasibleError, SensorError: as :meth:`LidarSafetyFilter.filter` under
            ``on_infeasible="raise"`` or ``on_blind="raise"``, for the first such robot.
    """
    nominal = as_matrix(u_nom, "u_nom", (None, 2))
    B = nominal.shape[0]
    scan_geometry: ScanGeometry | None = None
    point_kernel: Any = None  # the compiled points step of every robot, for point sets
    points: list[FloatArray] = []
    ranges: FloatArray | None = None
    if is_scan_list(scans_or_points):
        assert isinstance(scans_or_points, list | tuple)
        ranges, scan_geometry = stack_scans(scans_or_points, "scans_or_points")
        if geometry is not None and _geometry_of(geometry) != scan_geometry:
            raise InvalidParameterError(
                "geometry: got a geometry other than the LaserScans' own, expected None (a "
                "list of LaserScans brings its geometry) or theirs"
            )
        count_in = ranges.shape[0]
    elif geometry is not None:
        scan_geometry = _geometry_of(geometry)
        ranges = as_range_batch(scans_or_points)
        count_in = ranges.shape[0]
    else:
        point_kernel = _compiled_route(lidar, _point_steps_kernel)
        points = as_point_batch(scans_or_points, bounded=point_kernel is None)
        count_in = len(points)
    if count_in != B:
        raise DimensionError(
            f"u_nom: got {B} nominal inputs for {count_in} scans, expected one per scan"
        )
    # With control_period the rows are the sampled ones (hnbf.core.sampled), which only the
    # single filter builds: every robot is its case.
    fallback = np.full(B, lidar.timing is not None)
    unseen = np.zeros(B, dtype=bool)  # scans that may have directions they do not see
    gather: Callable[[IntArray], FlatRows]
    steps: Callable[[IntArray, FloatArray], tuple[FloatArray, BoolArray]] | None = None
    solved: tuple[FloatArray, BoolArray] | None = None  # (u, decided), when already solved
    usable_of: Callable[[IntArray], BoolArray] | None = None  # the scans' usable masks
    if ranges is not None:
        assert scan_geometry is not None
        effective = lidar.sensor_pose or scan_geometry.sensor_pose
        if effective != (0.0, 0.0, 0.0):
            # A sensor off the axle: the rows come from the moved points (no shortcut).
            fallback[:] = True
            h_min, count = np.full(B, math.inf), np.zeros(B, dtype=np.intp)
            gather = _no_rows
        else:
            minima = ScanMinima.of(lidar, scan_geometry, ranges, scratch=True)
            h_min, count = minima.h_min, minima.count
            fallback |= _blindness(
                lidar, scan_geometry, ranges.shape[1], minima.n_usable, minima.usable_of, nominal
            )
            unseen = _maybe_unseen(lidar, scan_geometry, ranges.shape[1], minima.n_usable)
            gather = partial(minima.rows, lidar, scan_geometry, ranges)
            usable_of = minima.usable_of
            kernel = _compiled_route(lidar, _steps_kernel)
            if kernel is not None and minima.exact.size == B:  # every robot's obstacle ranges
                steps = partial(_compiled_steps, kernel, lidar, scan_geometry, minima.obstacle)
    elif point_kernel is not None:  # every robot's own compiled step: no row is gathered
        start = time.perf_counter()
        u_all, decided, h_min, count = _point_steps(lidar, point_kernel, points, nominal)
        solved = u_all, decided
        gather = _no_rows
    else:
        l = lidar.nid_offset
        rows = point_rows(points, l, l, lidar.safe_distance, lidar.eps)
        h_min, count = rows.h_min, rows.count
        gather = partial(_subset, rows)

    if solved is None:
        start = time.perf_counter()
        solved = _solve_batch(lidar, h_min, count, gather, nominal, fallback, steps)
    u, ok = solved
    fallback |= ~ok
    if ranges is not None and unseen.any():
        # The single filter bounds v where a scan does not see; where the batch's v meets
        # those bounds it is the single filter's answer too (the same convex QP), else it
        # hands the robot over.
        from hnbf.robots.lidar import _coverage_of

        assert scan_geometry is not None
        assert usable_of is not None
        check = np.flatnonzero(unseen & ~fallback)
        if check.size:  # a |v| below the rule's smallest possible bound meets it
            room = unseen_room(lidar, scan_geometry, usable_of(check))
            check = check[~(np.abs(u[check, 0]) < room)]
        for b in check.tolist():
            coverage = _coverage_of(scan_geometry.scan(ranges[b]), (0.0, 0.0, 0.0))
            limits = lidar._unseen_limits(coverage, None)
            if limits is not None and not limits[0] <= u[b, 0] <= limits[1]:
                fallback[b] = True
    status = np.where(count > 0, "optimal", "unconstrained").astype("<U13")
    # h_b < 0: outside the safe set, "recovering" as FilterResult.of makes it in the loop.
    status[h_min < 0.0] = "recovering"
    h = h_min.copy()
    relaxed = np.zeros(B, dtype=bool)
    for b in np.flatnonzero(fallback).tolist():
        if ranges is not None:
            assert scan_geometry is not None
            single = lidar.filter(scan_geometry.scan(ranges[b]), nominal[b])
        else:
            single = lidar.filter(points[b], nominal[b])
        u[b] = single.u
        status[b] = single.status
        h[b] = single.h
        relaxed[b] = single.relaxed
    solve_time = time.perf_counter() - start
    return BatchFilterResult(u, status, h, count, fallback, solve_time, relaxed)


def _geometry_of(geometry: ScanGeometry | LaserScan) -> ScanGeometry:
    """``geometry`` as a ScanGeometry (that of a LaserScan)."""
    if isinstance(geometry, LaserScan):
        return ScanGeometry.of(geometry)
    if not isinstance(geometry, ScanGeometry):
        raise InvalidParameterError(
            f"geometry: got {type(geometry).__name__}, expected a ScanGeometry or LaserScan"
        )
    return geometry


def _no_rows(robots: IntArray) -> FlatRows:
    none = np.zeros(0)
    return none, none, none, np.zeros(0, dtype=np.intp)


def _subset(rows: BatchRows, robots: IntArray) -> FlatRows:
    """The flat rows of ``robots`` (ascending) among ``rows``."""
    a1, a2, h, robot, _ = rows.flat
    mine = np.zeros(rows.size, dtype=bool)
    mine[robots] = True
    keep = mine[robot]
    return a1[keep], a2[keep], h[keep], robot[keep]


def _certified(lidar: LidarSafetyFilter, h_min: FloatArray, nominal: FloatArray) -> BoolArray:
    """Whether each u_nom meets every row of its I_ε, from h_b alone (the test of
    :meth:`LidarSafetyFilter._certified`, vectorised): α(h_b) > 2 √(h_b + ε + d²) ‖L⁻¹u_nom‖
    with margin, or α(h_b) = +inf. ``lidar.alpha`` is a Power."""
    with np.errstate(over="ignore", invalid="ignore"):
        alpha = lidar._alpha_values(h_min)
        demand = np.maximum(h_min + lidar.eps, 0.0)
        demand += lidar.safe_distance * lidar.safe_distance
        np.sqrt(demand, out=demand)
        demand *= 2.0 * np.hypot(nominal[:, 0], lidar.nid_offset * nominal[:, 1])
        margin = np.abs(alpha)
        margin += demand
        margin += 1.0
        margin *= 1e-12
        certified: BoolArray = alpha - demand > margin
    certified |= alpha == math.inf
    return certified


def _solve_batch(
    lidar: LidarSafetyFilter,
    h_min: FloatArray,
    count: IntArray,
    gather: Callable[[IntArray], FlatRows],
    nominal: FloatArray,
    fallback: BoolArray,
    steps: Callable[[IntArray, FloatArray], tuple[FloatArray, BoolArray]] | None = None,
) -> tuple[FloatArray, BoolArray]:
    """QP (14) of every robot not in ``fallback``, given h_b, |I_ε,b| and ``gather`` (the flat
    rows of some robots, |I_ε,b| each): u_nom where it is certified (:func:`_certified`) or
    meets every row and bound, the lockstep dual method on the padded rows of the rest. Only
    the rows of the robots that are not certified are gathered. With ``steps``
    (:func:`_compiled_steps`), the robots that are not certified take the single filter's
    compiled step instead, where it decides."""
    B = h_min.shape[0]
    u = nominal.copy()
    ok = np.ones(B, dtype=bool)
    if not isinstance(lidar.alpha, Power):  # another α: the single filter decides every robot
        return u, np.zeros(B, dtype=bool)
    in_bounds = _within_bounds(lidar, nominal)
    open_ = ~fallback
    open_ &= (count > 0) | ~in_bounds
    candidates = np.flatnonzero(open_)
    candidates = candidates[~(in_bounds[candidates] & _certified(
        lidar, h_min[candidates], nominal[candidates]
    ))]  # fmt: skip
    if candidates.size == 0:
        return u, ok
    if steps is not None:
        u[candidates], ok[candidates] = steps(candidates, nominal)
        return u, ok
    # From here on robots are numbered among the candidates, and per-robot values reach
    # their rows by np.repeat (the rows come robot by robot, |I_ε,b| each).
    a1, a2, h, _ = gather(candidates)
    sizes = count[candidates]
    mine_nominal = nominal[candidates]
    alphas = alpha_values(lidar, h)
    assert alphas is not None
    with np.errstate(invalid="ignore"):
        slack = a1 * np.repeat(mine_nominal[:, 0], sizes)
        slack += a2 * np.repeat(mine_nominal[:, 1], sizes)
        slack += alphas
    starts = np.zeros(candidates.size, dtype=np.intp)
    np.cumsum(sizes[:-1], out=starts[1:])
    worst = np.full(candidates.size, math.inf)
    nonempty = np.flatnonzero(sizes)
    if nonempty.size:
        worst[nonempty] = np.minimum.reduceat(slack, starts[nonempty])
        # An α(h_i) that overflowed (a row beyond any demand) is the single filter's case.
        finite = np.minimum.reduceat(np.isfinite(alphas), starts[nonempty])
        ok[candidates[nonempty[~finite]]] = False
    ok[candidates[(worst < 0.0) & (worst >= -MARGINAL_SLACK)]] = False
    unsettled = ~(worst >= 0.0)  # NaN is never settled
    unsettled |= ~in_bounds[candidates]
    unsettled &= ok[candidates]
    solve = np.flatnonzero(unsettled)
    if solve.size <= FEW_QPS:
        ok[candidates[solve]] = False
        return u, ok
    rest = candidates[solve]
    inverse = np.array(lidar._inverse_weight).reshape(2, 2)  # G⁻¹, the single filter's
    take = np.repeat(unsettled, sizes)
    take &= _relevant(lidar, a1, a2, sizes, h_min[candidates], mine_nominal, slack, inverse)
    kept = np.zeros(candidates.size, dtype=np.intp)
    if nonempty.size:
        kept[nonempty] = np.add.reduceat(take, starts[nonempty], dtype=np.intp)
    kept = kept[solve]
    shape = (rest.size, int(kept.max(initial=0)))
    place = np.repeat(np.arange(rest.size) * shape[1], kept)
    place += row_slots(np.repeat(np.arange(rest.size), kept), kept)
    u[rest], ok[rest] = solve_planar_batch(
        pad_rows(a1[take], place, shape, 0.0),
        pad_rows(a2[take], place, shape, 0.0),
        pad_rows(alphas[take], place, shape, math.inf),
        nominal[rest], inverse, lidar.lower, lidar.upper,
        pad_rows(slack[take], place, shape, math.inf),
    )  # fmt: skip
    return u, ok


def _compiled_route(lidar: LidarSafetyFilter, steps: _jit.LazyEntry) -> Any:
    """The compiled ``steps`` where they are the single filter's own step (its compiled
    planar step: numba, the planar backend, α = γ hᵖ, continuous time), else None."""
    if lidar._kernels is None or lidar.timing is not None:
        return None
    return steps()


def _compiled_steps(
    kernel: Any,
    lidar: LidarSafetyFilter,
    geometry: ScanGeometry,
    obstacle: FloatArray,
    robots: IntArray,
    nominal: FloatArray,
) -> tuple[FloatArray, BoolArray]:
    """The single filter's compiled step (:func:`~hnbf.robots.batch_jit.scan_steps`,
    ``kernel``) for ``robots`` on their rows of the (B, K) ``obstacle`` ranges [m]: their
    commands and whether each is decided (:func:`_decided`)."""
    two_l_cos, negative_directions = beam_vectors(
        lidar, obstacle.shape[1], geometry.angle_min, geometry.angle_increment
    )
    held = obstacle.view()
    held.setflags(write=False)  # the step's type: a scan's read-only obstacle ranges
    n = robots.shape[0]
    u, outcome, residual = np.empty((n, 2)), np.empty(n, np.int64), np.empty(n)
    kernel(
        held, robots.astype(np.int64, copy=False), nominal, two_l_cos, negative_directions,
        0.0, 0.0, lidar._kernel_parameters, lidar._kernel_bounds, u, outcome, residual,
    )  # fmt: skip
    return u, _decided(outcome, residual)


def _point_steps(
    lidar: LidarSafetyFilter, kernel: Any, points: list[FloatArray], nominal: FloatArray
) -> tuple[FloatArray, BoolArray, FloatArray, IntArray]:
    """Every robot's point set through the single filter's compiled points step
    (:func:`~hnbf.robots.batch_jit.point_steps`, ``kernel``), its certificate from h alone
    included: (u, decided, h_b, |I_ε,b|). A robot without a point keeps u_nom where it is
    within the bounds (no row: "unconstrained"), and is undecided otherwise.

    Raises:
        InvalidParameterError: for the first set with a coordinate that is not finite or
            beyond :data:`~hnbf.robots.lidar_inputs.MAX_COORDINATE`, as the single filter.
    """
    stacked, offsets = stacked_points(points)
    B = nominal.shape[0]
    u, outcome, residual = np.empty((B, 2)), np.empty(B, np.int64), np.empty(B)
    h_min, count = np.empty(B), np.empty(B, np.intp)
    invalid = kernel(
        stacked, offsets, nominal, lidar._kernel_parameters, lidar._kernel_bounds, u, outcome,
        residual, h_min, count,
    )  # fmt: skip
    if invalid >= 0:  # the single filter's typed error (the same test of the coordinates)
        _bound_coordinates(points[invalid], f"scans_or_points[{invalid}]")
        raise AssertionError("the compiled step and _bound_coordinates disagree")
    decided = _decided(outcome, residual)
    empty = offsets[1:] == offsets[:-1]
    if empty.any():
        decided[empty] = _within_bounds(lidar, nominal[empty])
    return u, decided, h_min, count


def _within_bounds(lidar: LidarSafetyFilter, nominal: FloatArray) -> BoolArray:
    """Whether each u_nom (n, 2) lies within the filter's input bounds."""
    inside = np.ones(nominal.shape[0], dtype=bool)
    if lidar.lower is not None:
        inside &= (nominal >= lidar.lower).all(axis=1)
    if lidar.upper is not None:
        inside &= (nominal <= lidar.upper).all(axis=1)
    return inside


def _decided(outcome: IntArray, residual: FloatArray) -> BoolArray:
    """Which compiled steps decided their robot, as
    :func:`~hnbf.robots.lidar_compiled.compiled_result` decides: u_nom kept, or a solved
    command within the acceptance tolerance (:func:`~hnbf.core.filtering.qp.within_tolerance`)."""
    from hnbf.robots.lidar_jit import KEPT, SOLVED

    decided: BoolArray = outcome == KEPT
    decided |= (outcome == SOLVED) & (residual <= ACCEPT_TOLERANCE)
    return decided


_steps_kernel = _jit.LazyEntry("hnbf.robots.batch_jit", "compiled_scan_steps")
"""The compiled :func:`~hnbf.robots.batch_jit.scan_steps`, or None without numba."""

_point_steps_kernel = _jit.LazyEntry("hnbf.robots.batch_jit", "compiled_point_steps")
"""The compiled :func:`~hnbf.robots.batch_jit.point_steps`, or None without numba."""


def _relevant(
    lidar: LidarSafetyFilter,
    a1: FloatArray,
    a2: FloatArray,
    sizes: IntArray,
    h_min: FloatArray,
    nominal: FloatArray,
    slack: FloatArray,
    inverse: FloatArray,
) -> BoolArray:
    """Which flat rows (a1, a2; ``sizes[b]`` rows of robot b in turn, with their ``slack`` at
    u_nom) can be active at the optimum of their robot's QP.

    When the stop u = 0 is feasible (every h_i ≥ 0, so α(h_i) ≥ 0, and 0 within the bounds),
    the optimum w* = G(u* − u_nom) has ‖w*‖ ≤ R = ‖G u_nom‖, and so has the optimum of the QP
    without the rows that hold on the whole ball ‖w‖ ≤ R (c_i ≥ ‖n_i‖ R, n_i = −G⁻ᵀa_i): it is
    feasible for every row, hence the same optimum. Those rows are left out (exactly).
    """
    zero = np.zeros(2)
    if (lidar.lower is not None and not (lidar.lower <= zero).all()) or (
        lidar.upper is not None and not (zero <= lidar.upper).all()
    ):
        return np.ones(a1.shape[0], dtype=bool)
    weighted = nominal @ lidar.weight.T
    radius = np.hypot(weighted[:, 0], weighted[:, 1])
    radius[~(h_min >= 0.0)] = math.inf  # the stop may be infeasible: keep every row
    n1 = inverse[0, 0] * a1
    n1 += inverse[1, 0] * a2
    n2 = inverse[0, 1] * a1
    n2 += inverse[1, 1] * a2
    with np.errstate(over="ignore"):
        norm = n1
        norm *= n1
        n2 *= n2
        norm += n2
    np.sqrt(norm, out=norm)
    return within_ball(slack, norm, np.repeat(radius, sizes))
