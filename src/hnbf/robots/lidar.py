"""The robot-local LIDAR safety filter of Alg. 2 (paper Sec. IV-B, eqs. (13)–(15)).

A unicycle with the near-identity diffeomorphism p = s + l R(θ) e1 (Sec. IV-A,
:class:`~hnbf.robots.unicycle.NearIdentityDiffeomorphism`) sees the obstacle points m_i through
its LIDAR as robot-frame vectors z_i = R(−θ)(m_i − s). Everything the safety QP needs can
be written with them alone, so neither the pose nor a map is required:

* q_i = R(−θ)(p − m_i) = −z_i + l e1 and h_i = ‖q_i‖² − d² (eq. (9) at p, in the robot frame);
* ḣ_i = 2 (p − m_i)ᵀ ṗ = 2 q_iᵀ L⁻¹ u, since ṗ = R(θ) L⁻¹ u;
* QP (14), one row per almost-active point i ∈ I_ε = {i : |h_i − h| ≤ ε}, h = min_i h_i:

  .. math::

      u^* = \\arg\\min_u \\|G(u - u_{nom})\\|^2 \\quad\\text{s.t.}\\quad
      2 q_i^\\top L^{-1} u \\ge -α(h_i),\\; i ∈ I_ε, \\qquad lb \\le u \\le ub,

  with α(h) = γh³ and G = L⁻¹ in the paper's experiment (Sec. V).

These rows are exactly those of the generic :class:`~hnbf.SafetyFilter` for the unicycle with
barrier ``MappedBarrier(PointSetBarrier(m, d), OffsetPointMap(l))``, ``alpha_argument=
"component"``, evaluated in world coordinates: 2 (p − m_i)ᵀ R(θ) L⁻¹ u = 2 q_iᵀ L⁻¹ u.

Eq. (15), local state estimation: the LIDAR runs at about 5 Hz, the controller at ≥ 100 Hz.
Between scans the stored measurements are moved into the current robot frame with the
odometry pose: R(−θ)(m_i − s) = R(θ_τk − θ)(z_i − R(−θ_τk)(s − s_τk)), where z_i and
(s_τk, θ_τk) are the measurement and the odometry pose at the scan time τ_k. Each scan starts
a new mode of a :class:`~hnbf.HybridBarrier` (eq. (10)), whose jumps record whether the new
scan was admissible, h^k(x(τ_k)) ≥ 0 (Thm. 2).

The hot path is vectorised over beams (no Python loop over them) and solves QP (14) with an
exact closed-form active-set method for two inputs
(:func:`~hnbf.backends.planar.solve_planar`): the Goldfarb–Idnani dual method specialised
to the plane, where every working set has at most two rows and each step picks the
minimum-norm KKT point of a ≤ 3-row subproblem in closed form.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_positive, as_scalar, as_vector
from hnbf.backends.planar import solve_planar
from hnbf.core.barriers import ActiveSet, Barrier, MovingPointSetBarrier, PointSetBarrier
from hnbf.core.barriers.mapped import MappedBarrier
from hnbf.core.class_k import (
    DEFAULT_RECOVERY,
    ClassKFunction,
    Power,
    as_class_k,
    cubic,
    vectorises,
)
from hnbf.core.filtering import policy
from hnbf.core.filtering.qp import SafetyQP, accepts_reported
from hnbf.core.filtering.relaxation import InfeasiblePolicy
from hnbf.core.filtering.result import FilterResult, Status
from hnbf.core.filtering.solve import DIRECT_BACKENDS, direct_solver, installed, solve
from hnbf.core.hybrid import HybridBarrier, Jump
from hnbf.core.sampled import SampledData, sampled_data, sampled_decay
from hnbf.core.synthesis import backend_name, input_bounds_arrays, weight_matrix
from hnbf.errors import (
    DimensionError,
    InvalidParameterError,
    SensorError,
    SensorWarning,
    SolverError,
    SwitchingError,
)
from hnbf.robots import lidar_map
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.unicycle import NearIdentityDiffeomorphism, OffsetPointMap

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from qpsolvers import Problem

    from hnbf.robots.batch import BatchFilterResult, ScanGeometry

__all__ = ["MAX_COORDINATE", "PLANAR_BACKEND", "TURTLEBOT3_INPUT_BOUNDS", "LidarSafetyFilter"]

PLANAR_BACKEND = "planar"
"""Name reported in :attr:`FilterResult.backend` for the closed-form two-input solver."""

TURTLEBOT3_INPUT_BOUNDS: tuple[tuple[float, float], tuple[float, float]] = (
    (-0.22, -2.84),
    (0.22, 2.84),
)
"""TurtleBot3 Burger platform limits (lower, upper) for (v [m/s], ω [rad/s])."""

BlindPolicy = Literal["stop", "raise", "ignore"]
"""What a blind or stale scan gives: a stop, :class:`~hnbf.SensorError`, or the QP on what
is visible with a :class:`~hnbf.SensorWarning` (the status says ``"blind"``/``"stale"``)."""

DEFAULT_MAX_SCAN_AGE = 0.5
"""Default ``max_scan_age`` [s]: 2.5 periods of a 5 Hz LIDAR (TurtleBot3 LDS-01), so one
dropped scan is tolerated and two are not."""

DEFAULT_HISTORY = 64
"""Default ``history``: hybrid modes (scans) kept, 12.8 s at 5 Hz."""

DEFAULT_MIN_USABLE_FRACTION = 0.25
"""Default ``min_usable_fraction`` of the travel sector a scan must cover (see
:meth:`LidarSafetyFilter.filter`). Chosen from the real recordings in
``../shared/data/real_scans`` (forward half-plane, ±90°): the CCNY ROS 1 bag covers at least
82 % in every scan (median 98 %); the two BreezySLAM URG-04LX logs, whose driver writes 0 for
43–46 % of the beams that are not masked by the robot, cover 48–51 % at the median and 25 % at
the 5th percentile. A quarter flags a window that is blocked, a driver that lost sync or an
all-NaN scan, and the worst few percent of those noisy logs, not a working sensor."""

DEFAULT_MIN_OBSTACLE_WIDTH = 0.05
"""Default ``min_obstacle_width`` [m]: the narrowest obstacle the scan must resolve (premise 5 of
docs/reliability.md: walls and posts a few centimetres thick). An obstacle hidden in a run of
unusable beams of angular width w is then at least this width / w from the sensor."""

DEFAULT_UNSEEN_GAIN = 1.0
"""Default ``unseen_gain`` κ [1/s]: the centre may approach what a scan has not seen at κ times
the room left (an exponential stop, 1 s time constant; κ T ≤ 1 keeps it under a held command)."""

UnseenPolicy = Literal["bound", "ignore"]
"""What directions a scan does not see do: bound the motion, or nothing (see
:class:`LidarSafetyFilter`)."""


def unseen_policy(value: object) -> UnseenPolicy:
    """``value`` as an :data:`UnseenPolicy` (the LIDAR and the fleet filters' ``unseen``).

    Raises:
        InvalidParameterError: for anything but "bound" or "ignore".
    """
    if value == "bound" or value == "ignore":
        return "bound" if value == "bound" else "ignore"
    raise InvalidParameterError(
        f"unseen: got {value!r}, expected 'bound' (directions the scan does not see bound the "
        "motion) or 'ignore' (the paper's rows only)"
    )


DEFAULT_MEMORY = 2.0
"""Default ``memory`` [s]: 10 scans at 5 Hz, long enough to turn around in place at 2.84 rad/s
(1.1 s) and short enough that a person walking at 1 m/s has moved at most 2 m."""

MEMORY_STEP = 0.05
"""Step [m] along a virtual point's ray when memory pushes it through space seen free; the
point stops at the last step seen free (never beyond what was seen)."""

NoReturnsPolicy = Literal["free", "blind"]
"""What a scan with no return at all means: open space (REP 117), or a blind sensor."""

DEFAULT_BLIND_SECTOR = math.pi / 2
"""Default half-width [rad] of the travel sector: the half-plane the NID point moves into."""

_GEOMETRY_CACHE_SIZE = 8
"""Scan geometries (beam count, first angle, increment) whose cos/sin tables are kept."""

Backend = Literal["auto", "dense", "planar"] | str


class _LocalRows:
    """The almost-active set I_ε of one filter call, in the robot frame.

    ``indices`` are point indices, or beam indices when ``valid_mask`` is given (a scan's
    beams, of which the valid ones are the points). The rows q_i = (qx_i, qy_i) and h_i of
    I_ε are gathered from ``source`` on first use, h apart from q: a call whose nominal input
    is certified safe from h alone (:meth:`LidarSafetyFilter._certified`) needs neither.

    ``source`` is ``("scan", ranges, g, −(cos α, sin α), l, l² − d²)`` for a scan (q = (l, 0) −
    r (cos α, sin α), h = g + l² − d²), ``("moved", zx, zy, cos Δ, sin Δ, b_x, b_y, l, ‖c‖² −
    d², g)`` for a stored scan re-expressed by eq. (15), or ``("points", qx, qy, h, z, l)`` for
    explicit points z (qx and qy None when the compiled kernel made h: gathered from z).
    """

    __slots__ = ("_gathered", "_h", "_source", "count", "h_min", "indices", "valid_mask")

    def __init__(
        self,
        indices: np.ndarray[Any, np.dtype[np.intp]] | None,
        h_min: float,
        valid_mask: np.ndarray[Any, np.dtype[np.bool_]] | None,
        source: tuple[Any, ...],
        count: int = -1,
    ) -> None:
        # indices None: every point is almost active (count of them).
        self.indices = indices
        self.count = int(indices.shape[0]) if indices is not None else count
        self.h_min = h_min
        self.valid_mask = valid_mask
        self._source = source
        self._gathered: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self._h: FloatArray | None = None

    @property
    def index(self) -> np.ndarray[Any, np.dtype[np.intp]]:
        """The indices of the almost-active points (or beams)."""
        if self.indices is None:
            self.indices = np.arange(self.count)
        return self.indices

    @property
    def h(self) -> FloatArray:
        """h_i of the almost-active points, gathered once (without q)."""
        if self._h is None:
            if self._gathered is not None:
                self._h = self._gathered[2]
            elif self._source[0] == "points":
                h_all = self._source[3]
                self._h = h_all if self.indices is None else h_all[self.indices]
            else:
                self._h = self.rows()[2]
        return self._h

    def rows(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(qx, qy, h) of the almost-active points, gathered once."""
        if self._gathered is None:
            kind = self._source[0]
            if kind == "scan":
                indices = self.index
                _, ranges, g, negative_directions, offset, h_offset = self._source
                # One gather and one product give (−r cos α, −r sin α) = (qx − l, qy).
                q = negative_directions.take(indices, axis=1)
                q *= ranges[indices]
                qx = q[0]
                qx += offset
                h = g[indices]
                h += h_offset
                self._gathered = (qx, q[1], h)
            elif kind == "moved":
                indices = self.index
                _, zx, zy, cos_d, sin_d, bx, by, offset, h_offset, g = self._source
                # q = l e1 − R(Δ)(z − b), eq. (15), for the selected points only.
                x = zx[indices] - bx
                y = zy[indices] - by
                qx = offset - (cos_d * x - sin_d * y)
                qy = -(sin_d * x + cos_d * y)
                h = g[indices]
                h += h_offset
                self._gathered = (qx, qy, h)
            else:
                _, qx_all, qy_all, _, z, offset = self._source
                if qx_all is None:  # q_i = l e1 − z_i of the kept points only
                    kept = z if self.indices is None else z[self.indices]
                    self._gathered = (offset - kept[:, 0], -kept[:, 1], self.h)
                elif self.indices is None:  # every point is almost active
                    self._gathered = (qx_all, qy_all, self.h)
                else:
                    self._gathered = (qx_all[self.indices], qy_all[self.indices], self.h)
        return self._gathered

    def gradient_rows(self, scale: FloatArray, shift: FloatArray) -> FloatArray:
        """The (k, 2) rows G_i = −2 q_iᵀ L⁻¹ = −q_i ⊙ ``scale`` of QP (14), ``scale`` = (2, 2 l);
        for explicit points z_i = l e1 − q_i straight from them, G_i = z_i ⊙ ``scale`` −
        ``shift`` with ``shift`` = (2 l, 0), without gathering q."""
        if self._source[0] == "points" and self._gathered is None:
            z = self._source[4]
            G: FloatArray = (z if self.indices is None else z[self.indices]) * scale
            G -= shift
            return G
        qx, qy, _ = self.rows()
        G = np.column_stack((qx, qy))
        G *= -scale
        return G

    def subset(self, keep: np.ndarray[Any, np.dtype[np.bool_]]) -> _LocalRows:
        """The rows selected by ``keep`` (a mask over the gathered rows), gathered already."""
        qx, qy, h = self.rows()
        kept = _LocalRows(self.index[keep], self.h_min, self.valid_mask, self._source)
        kept._gathered = (qx[keep], qy[keep], h[keep])
        return kept

    @property
    def qx(self) -> FloatArray:
        return self.rows()[0]

    @property
    def qy(self) -> FloatArray:
        return self.rows()[1]


def _readonly(array: FloatArray) -> FloatArray:
    array.flags.writeable = False
    return array


class LidarSafetyFilter:
    """Alg. 2: the LIDAR safety filter of a unicycle, in robot-local coordinates.

    Every call takes the LIDAR points z_i = R(−θ)(m_i − s) (a :class:`~hnbf.LaserScan` or
    an (N, 2) array), forms q_i = −z_i + l e1 and h_i = ‖q_i‖² − d², keeps the almost-active
    points |h_i − h| ≤ ε with h = min_i h_i, and solves QP (14)

        min ‖G(u − u_nom)‖²  s.t.  2 q_iᵀ L⁻¹ u ≥ −α(h_i)  (i ∈ I_ε),  lb ≤ u ≤ ub,

    over u = (v [m/s], ω [rad/s]), with α(h) = γh³ unless ``alpha`` is given and G = L⁻¹ unless
    ``weight`` is given (Sec. V). The result is the same command as the generic
    :class:`~hnbf.SafetyFilter` on :class:`~hnbf.core.systems.Unicycle` with barrier
    ``MappedBarrier(PointSetBarrier(world points, d), OffsetPointMap(l))`` and
    ``alpha_argument="component"``, but needs no pose and runs in a few microseconds.

    Args:
        nid_offset: NID offset l > 0 [m] of the controlled point p = s + l R(θ) e1.
        safe_distance: d > 0 [m], the smallest allowed distance from p to an obstacle point.
        gamma: γ > 0 of α(h) = γh³ [1/(s·m⁴)] (ignored when ``alpha`` is given).
        eps: almost-active margin ε ≥ 0 [m²].
        alpha: an extended class-K function α replacing the default, γh³ for h ≥ 0 and
            min(γh³, κh) below 0 with κ = :data:`~hnbf.core.class_k.DEFAULT_RECOVERY` (a number
            means α(h) = γh, see :func:`hnbf.core.class_k.as_class_k`; ``cubic(γ)`` is the
            paper's); applied per row, α(h_i), as in (13)/(14).
        weight: objective weight G, (2, 2) nonsingular, or a length-2 diagonal; L⁻¹ when None.
        input_bounds: platform limits (lower, upper) on (v, ω), e.g.
            :data:`TURTLEBOT3_INPUT_BOUNDS`; constraints of the QP, never a clip afterwards.
        robot_radius: r ≥ 0 [m]; when given, d ≥ r + l is checked (Sec. IV-A).
        backend: ``"auto"``: ``"planar"`` as one compiled call per step when numba is
            installed (the ``fast`` extra, :mod:`hnbf.robots.lidar_jit`), else ``"daqp"`` on
            the raw arrays when daqp is installed, else ``"planar"`` in NumPy; ``"planar"``
            (the exact closed-form solver for two inputs, falling back to ``"dense"`` on numerically
            degenerate data), ``"dense"`` (hnbf's native Goldfarb–Idnani solver, called
            directly), ``"daqp"`` (called directly) or any name of
            :func:`hnbf.backends.available` (through ``qpsolvers.Problem``).
        on_infeasible: ``"relax"`` (least violation, then least deviation), ``"brake"``
            (least violation, then smallest input) or ``"raise"``; see
            :func:`hnbf.core.synthesis.solve_relaxed`.

        control_period: T [s] for which each command is held (zero-order hold), or None for the
            paper's continuous-time rows (bit for bit). With T, row i becomes
            2 q_iᵀ L⁻¹ u ≥ −min(α(h_i), (h_i − τS_i)/T) + ½T M⁻_i + τ M×_i
            (:mod:`hnbf.core.sampled`) with, for the NID point (‖ṗ‖ ≤ V = ‖(v̄, l ω̄)‖,
            ‖p̈‖ ≤ ω̄ V under a held input) and a point moving at w_i, ρ_i = ‖q_i‖ + Θ(V + w_i):
            S_i = 2ρ_i(V + w_i), M⁻_i = max over s ∈ [0, V] of 2ρ_i ω̄ s − 2s² (2ρ_i ω̄ V for
            a moving point) and M×_i = 2(V + w_i)² + 2ρ_i ω̄ V; every point with
            h_i ≤ (d + Θ(V + w̄))² − d² is kept too (it could reach d within Θ). h ≥ 0 then holds at
            every instant of the held interval. Needs finite ``input_bounds``; the compiled
            step is not used.
        latency: τ ≥ 0 [s] from the scan to the start of the command (needs
            ``control_period``). :meth:`filter` with ``time=`` adds the scan's age.
        unseen: ``"bound"`` (default): what a :class:`~hnbf.LaserScan` does not see is not
            free. Every direction φ it does not see (outside its field of view, or a run of
            unusable beams) gets virtual points m_φ = R_φ (cos φ, sin φ) about the sensor, at
            the nearest range an unseen obstacle could have: R_φ = d − l outside the field of
            view (the robot's own footprint, r ≤ d − l), max(d − l, w_min / w) inside a run of
            angular width w (``min_obstacle_width`` w_min: a wider obstacle would have hit a
            neighbouring beam), capped at ``range_max``. They keep the robot's *centre* at
            ρ = d − l ≥ r from each: the centre translates along ±e1, and a point in that path
            (|m_y| < ρ) leaves it s = |m_x| − √(ρ² − m_y²) to travel, so v sign(m_x) ≤ κ s
            (κ = ``unseen_gain``). That bounds v alone, as input bounds: rotation in place
            moves no disk-shaped body (d ≥ r + l). At the scan pose every unseen direction
            outside the field of view has s = 0, so the robot may not translate towards it
            at all; between scans the points move with eq. (15). A 360° scan with every
            beam usable has none and gives the paper's command. ``"ignore"``: only the blind
            rule. Explicit points are the caller's and have no field of view.
        min_obstacle_width: w_min [m] (:data:`DEFAULT_MIN_OBSTACLE_WIDTH`).
        memory: how long [s] :meth:`update_scan` remembers what older scans saw (at most
            ``history`` of them), or None for the newest scan alone. Moved into the current
            frame by odometry (eq. (15) applied to older scans): an obstacle point of an older
            scan that lies in a direction the new scan does not see is kept as a point of the
            new one (an obstacle that left the field of view still constrains), and the new
            scan's virtual unseen points are pushed out along their rays through space an
            older scan saw free (free space seen before may be entered). Only LaserScans
            without ``velocities`` are remembered (a static world: a person who walked into
            space seen free is not); a full 360° scan with every beam usable sees every
            direction, so memory changes nothing for it (:data:`DEFAULT_MEMORY`).
        on_no_returns: a scan with no return at all (every beam +inf, as a covered, dirty or
            dead sensor also reports): ``"free"`` (default, REP 117: open space) or
            ``"blind"`` (the blind stop, ``on_blind``). Either way one
            :class:`~hnbf.SensorWarning` per filter says so.
        unseen_gain: κ > 0 [1/s] (:data:`DEFAULT_UNSEEN_GAIN`): the speed allowed towards an
            unseen direction per metre of seen room (1 s⁻¹: 0.22 m/s from 0.22 m away).
        static_map: a smooth 2-D leaf h_map(p) [m²] over map-frame positions, in practice
            an :class:`~hnbf.OccupancyGridBarrier` (``metric="squared"``), or None (the
            default: the scan alone, bit for bit). :meth:`filter` and :meth:`filter_at` then
            need ``map_pose``, the robot's (x, y, θ) in the map frame, and the rows are those
            of scan ∧ map (:mod:`hnbf.robots.lidar_map`): the map row
            2 q_mapᵀ L⁻¹ u ≥ −α(h_map) with q_map = ½ R(−θ)∇h_map(p), p = s + l R(θ) e1,
            joins I_ε when h_map ≤ h + ε with h = min(min_i h_i, h_map). Its leaf in
            ``active.leaves`` is :data:`~hnbf.robots.lidar_map.MAP_LEAF` (last), ``detail``
            says whether it binds, and :attr:`last_h` is the min. A missing or non-finite
            ``map_pose`` is blind (status ``"blind"``, the ``on_blind`` policy: the stop by
            default), never the nominal command. While the map row is not almost active the
            QP is the scan's and takes the scan's path (compiled step included); when it is,
            the exact dense method (no certificate or planar shortcut: the map row's
            ‖q_map‖ is not √(h_map + d²)). Not with ``control_period``: the sampled margin
            of the point rows assumes ∇²h_i = 2I, which a grid does not have, so the two are
            refused together.
            :meth:`update_scan`'s modes and jumps are the scans' alone; :meth:`filter_batch`
            refuses a filter with a map (one pose per robot is not part of its call).

    Raises:
        InvalidParameterError: for non-finite or non-positive ``nid_offset``,
            ``safe_distance`` or ``gamma``, negative ``eps``, a bad ``alpha``, ``weight``,
            ``input_bounds`` or policy, or d < r + l.
        BackendNotFound: for an unknown or uninstalled backend.

    Attributes:
        nid: the :class:`~hnbf.robots.unicycle.NearIdentityDiffeomorphism` with offset l.
        safe_distance: d [m].
        eps: ε.
        alpha: the class-K function α.
        weight: G, (2, 2).
        lower, upper: the input bounds, or None.
        backend: the backend name.
        on_infeasible: the policy.

    Example:
        >>> lidar = LidarSafetyFilter(0.05, 0.2)
        >>> wall = [[0.3, y] for y in np.linspace(-1.0, 1.0, 41)]
        >>> result = lidar.filter(np.array(wall), (0.2, 0.0))
        >>> result.status, bool(result.u[0] < 0.2)
        ('optimal', True)
    """

    _bounds: tuple[float, float, float, float] | None
    _bound_rows: list[tuple[float, float, float, float, int]]

    def __init__(
        self,
        nid_offset: float,
        safe_distance: float,
        *,
        gamma: float = 100.0,
        eps: float = 0.2,
        alpha: ClassKFunction | float | None = None,
        weight: ArrayLike | None = None,
        input_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        robot_radius: float | None = None,
        backend: Backend = "auto",
        on_infeasible: InfeasiblePolicy = "relax",
        on_blind: BlindPolicy = "stop",
        max_scan_age: float | None = DEFAULT_MAX_SCAN_AGE,
        history: int | None = DEFAULT_HISTORY,
        min_usable_fraction: float = DEFAULT_MIN_USABLE_FRACTION,
        blind_sector: float = DEFAULT_BLIND_SECTOR,
        sensor_pose: ArrayLike | None = None,
        control_period: float | None = None,
        latency: float | None = None,
        unseen: UnseenPolicy = "bound",
        on_no_returns: NoReturnsPolicy = "free",
        memory: float | None = DEFAULT_MEMORY,
        min_obstacle_width: float = DEFAULT_MIN_OBSTACLE_WIDTH,
        unseen_gain: float = DEFAULT_UNSEEN_GAIN,
        static_map: object | None = None,
    ) -> None:
        self.nid = NearIdentityDiffeomorphism(_length(nid_offset, "nid_offset"))
        l = self.nid.offset
        self.safe_distance = _length(safe_distance, "safe_distance")
        d = self.safe_distance
        self.gamma = as_positive(gamma, "gamma", "1/(s·m⁴)")
        self.eps = as_scalar(eps, "eps", nonnegative=True)
        self.robot_radius: float | None = None
        if robot_radius is not None:
            radius = as_scalar(robot_radius, "robot_radius", nonnegative=True)
            if d < radius + l:
                raise InvalidParameterError(
                    f"safe_distance: got d = {d:g} m < r + l = {radius:g} + {l:g} = "
                    f"{radius + l:g} m, expected d ≥ r + l (Sec. IV-A) so that keeping p at d "
                    "keeps the whole robot body clear; increase safe_distance or reduce "
                    "nid_offset"
                )
            self.robot_radius = radius
        self.alpha: ClassKFunction = (
            cubic(self.gamma, DEFAULT_RECOVERY) if alpha is None else as_class_k(alpha)
        )
        self._alpha_vectorised = vectorises(self.alpha)

        if weight is not None:
            raw = np.asarray(weight, dtype=np.float64)
            if raw.shape == (2,):
                weight = np.diag(raw)
        self.weight = weight_matrix(self.nid.L_inv if weight is None else weight, 2)
        self.lower, self.upper = input_bounds_arrays(input_bounds, 2)
        self.on_infeasible: InfeasiblePolicy = policy.check_policy(on_infeasible)
        self.backend = _resolve_backend(backend)
        if on_blind not in ("stop", "raise", "ignore"):
            raise InvalidParameterError(
                f"on_blind: got {on_blind!r}, expected 'stop', 'raise' or 'ignore'"
            )
        self.on_blind: BlindPolicy = on_blind
        self.max_scan_age: float | None = (
            None if max_scan_age is None else as_positive(max_scan_age, "max_scan_age", "s")
        )
        if history is not None and (
            isinstance(history, bool) or not isinstance(history, int) or history < 1
        ):
            raise InvalidParameterError(
                f"history: got {history!r}, expected a positive int (modes kept) or None (all)"
            )
        self.history: int | None = history
        self.min_usable_fraction = as_scalar(min_usable_fraction, "min_usable_fraction")
        if not 0.0 <= self.min_usable_fraction <= 1.0:
            raise InvalidParameterError(
                f"min_usable_fraction: got {self.min_usable_fraction}, expected a number in [0, 1]"
            )
        self.blind_sector = as_positive(blind_sector, "blind_sector", "rad")
        if self.blind_sector > math.pi:
            raise InvalidParameterError(
                f"blind_sector: got {self.blind_sector} rad, expected a half-width in (0, π]"
            )
        self.sensor_pose: tuple[float, float, float] | None = (
            None if sensor_pose is None else _sensor_pose(sensor_pose, "sensor_pose")
        )

        # Precomputed data of the hot path, all in Python floats (see _solve).
        self._l = l
        self._d2 = d * d
        self._h_offset = l * l - d * d  # h_i = r² − 2 l r cos α + l² − d²
        # G_i = z_i ⊙ (2, 2 l) − (2 l, 0) for explicit points z_i (see _LocalRows.gradient_rows).
        self._row_affine = (np.array((2.0, 2.0 * l)), np.array((2.0 * l, 0.0)))
        inverse = np.linalg.inv(self.weight)
        self._inverse_weight = (
            float(inverse[0, 0]),
            float(inverse[0, 1]),
            float(inverse[1, 0]),
            float(inverse[1, 1]),
        )
        # Row i in w = G(u − u_nom): −2 q_iᵀ L⁻¹ G⁻¹ w ≤ c_i, so n_i = Tᵀ q_i, T = −2 L⁻¹ G⁻¹.
        T = -2.0 * self.nid.L_inv @ inverse
        self._T = (float(T[0, 0]), float(T[0, 1]), float(T[1, 0]), float(T[1, 1]))
        self._n_scale = float(np.abs(T).max())
        gram = T @ T.T
        self._orthogonal_scale = (
            math.sqrt(float(gram[0, 0]))
            if abs(gram[0, 1]) <= 1e-14 * gram[0, 0]
            and abs(gram[0, 0] - gram[1, 1]) <= 1e-14 * gram[0, 0]
            else None
        )
        self._P = 2.0 * self.weight.T @ self.weight
        self._P_entries = tuple(float(value) for value in self._P.reshape(-1))
        self._install_bounds(self.lower, self.upper)
        self.unseen: UnseenPolicy = unseen_policy(unseen)
        if on_no_returns not in ("free", "blind"):
            raise InvalidParameterError(
                f"on_no_returns: got {on_no_returns!r}, expected 'free' (REP 117: no return "
                "is open space) or 'blind' (a scan without any return stops the robot)"
            )
        self.on_no_returns: NoReturnsPolicy = on_no_returns
        self.memory: float | None = None if memory is None else as_positive(memory, "memory", "s")
        self._remembered: list[_Seen] = []
        self._warned_no_returns = False
        self.min_obstacle_width = as_positive(min_obstacle_width, "min_obstacle_width", "m")
        self.unseen_gain = as_positive(unseen_gain, "unseen_gain", "1/s")
        self._direct_solvers: dict[str, Any] = {}  # backend → raw-array solver
        # Sampled data: V = ‖(v̄, l ω̄)‖ and ω̄ of the NID point under the input bounds.
        self.timing: SampledData | None = sampled_data(control_period, latency)
        self._age = 0.0  # the scan's age at the current filter(..., time=) call [s]
        self._fastest = 0.0  # the fastest moving point of the current call [m/s]
        self._row_speeds: FloatArray | None = None  # ‖v_i‖ of its kept moving points
        self._motion = (0.0, 0.0)
        if self.timing is not None:
            if self._bounds is None or not all(map(math.isfinite, self._bounds)):
                raise InvalidParameterError(
                    f"control_period: got input_bounds = ({self.lower}, {self.upper}), expected "
                    "finite bounds on (v, ω): the margin over a held command grows with the "
                    "speed and the turn rate, e.g. TURTLEBOT3_INPUT_BOUNDS"
                )
            v_bar = max(abs(self._bounds[0]), abs(self._bounds[2]))
            omega_bar = max(abs(self._bounds[1]), abs(self._bounds[3]))
            self._motion = (math.hypot(v_bar, l * omega_bar), omega_bar)
        self._kernels, self._kernel_parameters, self._kernel_bounds = self._compiled_kernels()
        self._static_map: lidar_map.StaticMap | None = None
        self._map_at: tuple[float, float, float] | None = None  # the call's map_pose
        self._map_row: lidar_map.MapRow | None = None  # h_map there, once per call
        if static_map is not None:
            self.set_static_map(static_map)
        self._geometry: dict[tuple[int, float, float], tuple[FloatArray, FloatArray]] = {}

        # Eq. (15): the stored scan and the hybrid barrier of all scans so far.
        self._hybrid: HybridBarrier | None = None
        # (z (N, 2), z_x, z_y, ‖z‖², odometry pose) of the latest scan.
        self._stored: (
            tuple[FloatArray, FloatArray, FloatArray, FloatArray, tuple[float, float, float]] | None
        ) = None
        self._scan_count = 0
        self._last_h = math.inf
        # Coverage of the stored scan, its time (None when the caller gave none) and the
        # reason it is blind in every direction ("" when it is not).
        self._stored_coverage: _Coverage | None = None
        self._stored_time: float | None = None
        # Velocities (v_x, v_y) [m/s] of the stored points, robot frame at τ_k, or None.
        self._stored_velocities: tuple[FloatArray, FloatArray] | None = None
        self.warmup()

    def warmup(self) -> LidarSafetyFilter:
        """Make every path of :meth:`filter`, :meth:`filter_at`, :meth:`update_scan` and
        :meth:`filter_batch` ready: compile or load its numba kernels, import its solvers and
        run each once (the relaxation of an infeasible QP included), so that no control step
        pays for a first use. The constructor calls it.

        It runs a throwaway filter of this configuration (backend, α, bounds, policy,
        ``control_period``) through points, scans, moving points, stored scans and batches
        (:mod:`hnbf._warmup`), once per process and configuration: about 0.5–1 s for the
        first filter of a process once numba's cache is warm (seconds more on a cold cache),
        nothing for the next ones. This filter's own state is untouched.

        Returns:
            This filter.
        """
        from hnbf import _warmup

        _warmup.lidar(self)
        return self

    def __repr__(self) -> str:
        return (
            f"LidarSafetyFilter(nid_offset={self._l:g}, safe_distance={self.safe_distance:g}, "
            f"alpha={self.alpha!r}, eps={self.eps:g}, backend={self.backend!r}, "
            f"on_infeasible={self.on_infeasible!r})"
        )

    def _install_bounds(self, lower: FloatArray | None, upper: FloatArray | None) -> None:
        """Set the input bounds and what the hot path derives from them."""
        self.lower, self.upper = lower, upper
        g11, g12, g21, g22 = self._inverse_weight
        rows: list[tuple[float, float, float, float, int]] = []
        if lower is not None and upper is not None:
            for j, (a1, a2) in enumerate(((g11, g12), (g21, g22))):
                if math.isfinite(upper[j]):
                    rows.append((a1, a2, float(upper[j]), 1.0, j))
                if math.isfinite(lower[j]):
                    rows.append((-a1, -a2, float(lower[j]), -1.0, j))
        self._bound_rows = rows
        self._bounds = (
            None
            if lower is None or upper is None
            else (float(lower[0]), float(lower[1]), float(upper[0]), float(upper[1]))
        )

    def _remember(
        self,
        scan: LaserScan,
        points: FloatArray,
        coverage: _Coverage,
        pose: tuple[float, float, float],
        tau: float,
    ) -> FloatArray:
        """The new scan's points with the remembered ones it does not see, and its virtual
        points pushed through remembered free space (see ``memory``); remembers it."""
        assert self.memory is not None
        kept = [seen for seen in self._remembered if tau - seen.time <= self.memory]
        if self.history is not None:
            kept = kept[-(self.history - 1) :] if self.history > 1 else []
        sensor = self._effective_pose(scan)
        seen = _Seen(tau, pose, sensor, points, scan)
        if kept and not coverage.full:
            old = np.concatenate([entry.points_in(pose) for entry in kept])
            if old.shape[0]:
                points = np.concatenate((points, old[coverage.unseen(old)]))
            radius = self.safe_distance - self._l
            virtual = coverage.virtual_points(radius, self.min_obstacle_width)
            if virtual.shape[0]:
                coverage.set_virtual_points(
                    radius, self.min_obstacle_width, _push(virtual, coverage, kept, pose)
                )
        self._remembered = [*kept, seen]
        return points

    def _note_no_returns(self, coverage: _Coverage) -> None:
        """One :class:`~hnbf.SensorWarning` per filter for a scan without any return."""
        if not coverage.no_returns or self._warned_no_returns:
            return
        self._warned_no_returns = True
        meaning = (
            "treated as open space (REP 117); pass on_no_returns='blind' to stop instead"
            if self.on_no_returns == "free"
            else "treated as blind: the robot stops"
        )
        warnings.warn(
            f"a scan has no return at all ({coverage.n_usable} beams, every one +inf): a "
            f"covered, dirty or dead sensor looks like this too; {meaning} (warned once)",
            SensorWarning,
            stacklevel=4,
        )

    def _unseen_limits(
        self, coverage: _Coverage | None, frame: tuple[float, float, float, float] | None
    ) -> tuple[float, float] | None:
        """The bounds (v_lo ≤ 0 ≤ v_hi) [m/s] the unseen directions put on v, or None.

        The centre translates along ±e1. A virtual point m_j (robot frame, moved by ``frame``
        = (cos Δ, sin Δ, b_x, b_y) of eq. (15) between scans) with |m_jy| < ρ = d − l lies in
        that path: the centre may travel s_j = |m_jx| − √(ρ² − m_jy²) towards it before it is
        ρ away, and v sign(m_jx) ≤ κ s_j (κ = ``unseen_gain``) keeps s_j ≥ 0. A point with
        |m_jy| ≥ ρ is beside the path and bounds nothing.
        """
        if self.unseen != "bound" or coverage is None or coverage.full:
            return None
        radius = self.safe_distance - self._l
        points = coverage.virtual_points(radius, self.min_obstacle_width)
        if not points.shape[0]:
            return None
        mx, my = points[:, 0], points[:, 1]
        if frame is not None:
            cos_d, sin_d, bx, by = frame
            x, y = mx - bx, my - by
            mx, my = cos_d * x - sin_d * y, sin_d * x + cos_d * y
        path = (np.abs(my) < radius) & (np.abs(mx) > _SIDEWAYS * np.hypot(mx, my))
        if not path.any():
            return None
        mx, my = mx[path], my[path]
        room = np.maximum(np.abs(mx) - np.sqrt(np.maximum(radius * radius - my * my, 0.0)), 0.0)
        room *= self.unseen_gain
        ahead = mx > 0.0
        v_hi = float(room[ahead].min()) if ahead.any() else math.inf
        v_lo = float(-room[~ahead].min()) if (~ahead).any() else -math.inf
        return v_lo, v_hi

    def _seen_only(
        self, limits: tuple[float, float], v: float, solve: Callable[[], FilterResult]
    ) -> FilterResult:
        """``solve()``, and when its v leaves [v_lo, v_hi] of :meth:`_unseen_limits`, ``solve()``
        again with those added to the input bounds and the reason in ``detail``. (A convex
        QP whose optimum meets an added constraint keeps that optimum, so the first answer
        stands, to the bit, whenever the limits do not bind.)"""
        v_lo, v_hi = limits
        first = solve()
        refused = float(first.u[0])
        if v_lo <= refused <= v_hi:
            return first
        saved = self.lower, self.upper
        lower = np.full(2, -math.inf) if saved[0] is None else saved[0].copy()
        upper = np.full(2, math.inf) if saved[1] is None else saved[1].copy()
        # Never wider than the platform's bounds; where they leave no v in [v_lo, v_hi]
        # (a platform that cannot stop), the admissible v closest to a stop.
        lower[0], upper[0] = max(lower[0], v_lo), min(upper[0], v_hi)
        if lower[0] > upper[0]:
            lower[0] = upper[0] = policy.stop_command(saved[0], saved[1], 2)[0]
        self._install_bounds(lower, upper)
        try:
            result = solve()
        finally:
            self._install_bounds(*saved)
        side = "behind" if refused < v_lo else "ahead of"
        note = (
            f"unseen is not free: the scan does not see every direction {side} the robot, "
            f"which limits v to [{v_lo:.3g}, {v_hi:.3g}] m/s (v = {refused:.3g} m/s refused)"
        )
        return replace(result, detail=f"{result.detail}; {note}" if result.detail else note)

    # ------------------------------------------------------------------ properties
    @property
    def static_map(self) -> object | None:
        """The static map leaf (the ``static_map`` argument), or None."""
        return None if self._static_map is None else self._static_map.barrier

    def set_static_map(self, static_map: object | None) -> None:
        """Install a static map (a new map message), or remove it with None: as the
        constructor's ``static_map``; the stored scans and the hybrid barrier are kept.

        Raises:
            InvalidParameterError: for a map with ``control_period``, or a leaf that is not
                a smooth 2-D one in m² (:class:`~hnbf.robots.lidar_map.StaticMap`).
        """
        if static_map is None:
            self._static_map = None
            return
        if self.timing is not None:
            raise InvalidParameterError(
                "static_map: got a map with control_period, expected one of them: the "
                "sampled margin assumes the point rows' ∇²h_i = 2I, which the map's "
                "h_map has not; pass control_period=None with a map"
            )
        self._static_map = lidar_map.StaticMap(static_map, self._l)

    @property
    def nid_offset(self) -> float:
        """The NID offset l [m]."""
        return self._l

    @property
    def last_h(self) -> float:
        """The measured h = min_i h_i of the latest filter call (+inf before any, or with no
        points): h(p(t), t) as the robot itself sees it [m²]."""
        return self._last_h

    @property
    def hybrid_barrier(self) -> HybridBarrier | None:
        """The :class:`~hnbf.HybridBarrier` with one mode per stored scan (eq. (10)), in the
        odometry frame over the state (x, y, θ); None before the first :meth:`update_scan`."""
        return self._hybrid

    @property
    def jumps(self) -> list[Jump]:
        """One :class:`~hnbf.Jump` per stored scan: τ_k, h^k(x(τ_k)) and its admissibility."""
        return [] if self._hybrid is None else self._hybrid.jumps

    # ------------------------------------------------------------------ filtering
    def filter(
        self,
        scan_or_points: LaserScan | ArrayLike,
        u_nom: ArrayLike,
        velocities: ArrayLike | None = None,
        time: float | None = None,
        *,
        map_pose: ArrayLike | None = None,
    ) -> FilterResult:
        """Filter ``u_nom`` against one LIDAR scan (Alg. 2).

        A :class:`~hnbf.LaserScan` is first checked for blindness: the scan must cover at
        least ``min_usable_fraction`` of the *travel sector*, the directions within
        ``blind_sector`` of the direction in which u_nom moves the NID point,
        ṗ = (v, l ω) in the robot frame (the whole circle when u_nom = 0). Covered means a
        usable beam (an obstacle or free space, :attr:`LaserScan.usable_mask`) per
        ``angle_increment``; directions outside the field of view count as not covered. A
        blind scan gives status ``"blind"`` and the ``on_blind`` policy. Explicit points are
        the caller's responsibility and are never blind.

        Args:
            scan_or_points: a :class:`~hnbf.LaserScan` (its obstacle beams are the points) or
                an (N, 2) array of robot-frame points z_i [m].
            u_nom: nominal input (v [m/s], ω [rad/s]).
            velocities: optional (N, 2) velocity v_i [m/s] of each point, in the robot frame
                at scan time (the point's own motion, not the robot's), in the order of the
                points (``LaserScan.points()`` for a scan). Row i then carries
                ∂h_i/∂t = −2 q_iᵀ v_i: 2 q_iᵀ L⁻¹ u − 2 q_iᵀ v_i ≥ −α(h_i). Such rows are
                solved by the exact dense method (no certificate or planar shortcut); the
                result's ``active.time_derivatives`` are the −2 q_iᵀ v_i. ``None`` (the
                default) is the paper's static world, unchanged.
            time: the current time [s], on the clock of the scan's ``time``; with
                ``control_period``, the scan's age at ``time`` is added to the latency (the
                robot may have moved since the scan). Ignored without ``control_period``.
            map_pose: the robot's (x [m], y [m], θ [rad]) in the map frame, with a
                ``static_map`` (required then: None or non-finite is blind, see the class).

        Returns:
            The :class:`~hnbf.FilterResult`. Its ``active`` rows are indexed by point
            (the order of ``LaserScan.points()``), with gradients taken with respect to the
            robot-frame state (pose at the origin), so ``active.gradients @ g(0)`` are the
            rows 2 q_iᵀ L⁻¹. With no points at all the status is ``"unconstrained"`` and
            ``u`` is ``u_nom`` (or, if ``u_nom`` breaks the input bounds, the
            closest admissible input in the G-norm).

        Raises:
            DimensionError: if the points are not (N, 2) or ``u_nom`` is not a 2-vector.
            InvalidParameterError: if they are not finite real numbers.
            InfeasibleError: if QP (14) is infeasible and ``on_infeasible="raise"``.
            SensorError: if the scan is blind and ``on_blind="raise"``.
            SolverError: if a backend fails or returns a point that violates the rows.

        Warns:
            SensorWarning: if the scan is blind and ``on_blind="ignore"``.
        """
        v, omega = _nominal(u_nom)
        if self._static_map is not None or map_pose is not None:
            missing = self._locate(map_pose)
            if missing:
                return self._degraded("blind", missing, None, v, omega)
        if self.timing is not None:
            self._age, self._fastest = self._scan_age(scan_or_points, time), 0.0
        if velocities is not None:
            moving = self._filter_moving(scan_or_points, velocities, v, omega)
            if moving is not None:
                return moving
        if isinstance(scan_or_points, LaserScan):
            scan = scan_or_points
            pose = self._effective_pose(scan)
            coverage = _Coverage(scan, pose[2], (pose[0], pose[1]))
            reason = coverage.blind(self, v, omega, 0.0)
            if reason:
                return self._degraded("blind", reason, self._scan_rows(scan), v, omega)
            limits = self._unseen_limits(coverage, None)
            if limits is not None:
                return self._seen_only(
                    limits, v, lambda: self._solve(self._scan_rows(scan), v, omega)
                )
            if self._kernels is not None and pose == _NO_POSE and scan.n_valid:
                result = self._compiled_scan(scan, v, omega)
                if result is not None:
                    return result
            return self._solve(self._scan_rows(scan), v, omega)
        points = _as_points(scan_or_points, "scan_or_points", bounded=False)
        if self._kernels is not None and points.shape[0]:
            result = self._compiled_points(points, v, omega)
            if result is not None:
                return result
        return self._solve(self._point_rows(points, "scan_or_points"), v, omega)

    def _scan_age(self, scan_or_points: LaserScan | ArrayLike, time: float | None) -> float:
        """The scan's age at ``time`` [s] (0 without a time or a scan time).

        Raises:
            InvalidParameterError: if ``time`` is before the scan's time.
        """
        if time is None or not isinstance(scan_or_points, LaserScan):
            return 0.0
        stamp = scan_or_points.time
        if stamp is None:
            return 0.0
        age = as_scalar(time, "time") - stamp
        if age < 0.0:
            raise InvalidParameterError(
                f"time: got {time!r} s, expected a time at or after the scan's {stamp!r} s"
            )
        return age

    def _margin(self, h_min: float) -> float:
        """The almost-active margin of a call: ε, or with ``control_period`` also every point
        that could reach d within Θ, h_i ≤ (d + Θ(V + w̄))² − d² (w̄ the fastest point)."""
        if self.timing is None:
            return self.eps
        return max(self.eps, self._reach() - h_min)

    def _reach(self) -> float:
        """(d + (Θ + age)(V + w̄))² − d² of the current call (``control_period`` only), so
        that the margin is max(ε, this − h)."""
        assert self.timing is not None
        speed = self._motion[0] + self._fastest
        reach = self.safe_distance + (self.timing.horizon + self._age) * speed
        return reach * reach - self._d2

    def _latency(self) -> float:
        """τ of the current call's sampled rows [s]: the latency plus the scan's age."""
        assert self.timing is not None
        return self.timing.latency + self._age if self._age else self.timing.latency

    def _call_timing(self) -> tuple[float, float]:
        """The per-call arguments ``latency`` and ``reach`` of the compiled steps
        (:mod:`hnbf.robots.lidar_jit`): (:meth:`_latency`, :meth:`_reach`), (0, 0) without
        ``control_period``. They are arguments, not kernel parameters, because the scan's age
        changes with every call."""
        if self.timing is None:
            return 0.0, 0.0
        return self._latency(), self._reach()

    def _decay(self, rows: _LocalRows, speeds: FloatArray | None = None) -> FloatArray:
        """The right-hand side of each row: α(h_i), or the sampled rows' (:meth:`_sampled_alphas`)
        with ``control_period``; ``speeds`` the rows' point speeds ‖v_i‖ (moving points)."""
        if self.timing is None:
            return self._alpha_values(rows.h)
        return self._sampled_alphas(rows, speeds)

    def _sampled_alphas(self, rows: _LocalRows, speeds: FloatArray | None = None) -> FloatArray:
        """The sampled rows' right-hand side (:mod:`hnbf.core.sampled`) for the NID point:
        min(α(h_i), (h_i − τS_i)/T) − ½T M⁻_i − τ M×_i, τ the latency plus the scan's age."""
        assert self.timing is not None
        timing = self.timing
        if self._age:
            timing = SampledData(timing.control_period, timing.latency + self._age)
        V, omega_bar = self._motion
        qx, qy, h = rows.rows()
        relative = V if speeds is None else V + speeds
        # ‖q_i‖ as √(qx² + qy²), the compiled step's operations (np.hypot rounds otherwise).
        norm = qx * qx
        norm += qy * qy
        np.sqrt(norm, out=norm)
        rho = norm + timing.horizon * relative
        speed = 2.0 * rho * relative
        # ḧ_i = 2‖ṗ − ṁ_i‖² + 2(p − m_i)ᵀp̈ with ‖p̈‖ ≤ ω̄ ‖ṗ‖ (m̈_i = 0). A static point gives
        # −ḧ_i ≤ 2ρ ω̄ ‖ṗ‖ − 2‖ṗ‖², whose largest value over ‖ṗ‖ ∈ [0, V] is ρ² ω̄² / 2 when
        # ρ ω̄ ≤ 2V, else 2ρ ω̄ V − 2V²; a moving one 2ρ ω̄ V (the square may vanish).
        turn = rho * omega_bar
        if speeds is None:
            curvature = np.where(turn <= 2.0 * V, 0.5 * turn * turn, 2.0 * V * (turn - V))
        else:
            curvature = 2.0 * V * turn
        drift = 2.0 * relative * relative + 2.0 * turn * V
        return sampled_decay(self._alpha_values(h), h, speed, curvature, drift, timing)

    def _compiled_kernels(self) -> tuple[tuple[Any, Any, Any] | None, FloatArray, FloatArray]:
        """The compiled steps of :mod:`hnbf.robots.lidar_jit` (points, scan, stored scan at
        the current pose) and their constants, or None.

        They serve the planar backend with α(h) = γ h^p (the default γh³ included) when
        numba is installed (:func:`hnbf._jit.enabled`), with or without ``control_period``
        (the sampled rows of static points: T, V and ω̄ are constants, τ + the scan's age and
        the margin's reach are passed per call, :meth:`_call_timing`). The first filter of a process
        compiles them (a few seconds in a fresh environment, about 0.35 s from numba's cache
        on this project's test machine), here at construction
        rather than at the first control step.
        """
        alpha = self.alpha
        if self.backend != PLANAR_BACKEND or type(alpha) is not Power or not _jit.enabled():
            return None, _EMPTY, _EMPTY.reshape(0, 5)
        from hnbf.robots import lidar_jit

        bounds = self._bounds if self._bounds is not None else (math.nan,) * 4
        orthogonal = math.nan if self._orthogonal_scale is None else self._orthogonal_scale
        parameters = np.array(
            (self._l, self._d2, self.eps, alpha.gamma, float(alpha.p), *self._T,
             *self._inverse_weight, self._n_scale, orthogonal, float(self._bounds is not None),
             *bounds, MAX_COORDINATE, alpha.recovery,
             0.0 if self.timing is None else self.timing.control_period, *self._motion),
        )  # fmt: skip
        assert parameters.shape == (len(lidar_jit.PARAMETERS),)
        rows = np.array(self._bound_rows, dtype=np.float64).reshape(-1, 5)
        kernels = (
            lidar_jit.compiled_points_step(),
            lidar_jit.compiled_scan_step(),
            lidar_jit.compiled_moved_step(),
        )
        if any(kernel is None for kernel in kernels):  # numba failed to compile: NumPy
            return None, _EMPTY, _EMPTY.reshape(0, 5)
        return kernels, parameters, rows

    def _compiled_points(self, points: FloatArray, v: float, omega: float) -> FilterResult | None:
        """Alg. 2 on explicit points in one compiled call (:func:`lidar_jit.points_step`):
        the command of :meth:`_solve` on :meth:`_point_rows`, bit for bit, or None when the
        kernel leaves the call to them (invalid points, an overflow, a degenerate or
        infeasible QP, or a command the acceptance test refuses)."""
        assert self._kernels is not None
        if not points.flags.c_contiguous:
            points = np.ascontiguousarray(points)
        latency, reach = self._call_timing()
        start = time.perf_counter()
        outcome, h_min, count, u_v, u_omega, residual, h_all, kept = self._kernels[0](
            points, v, omega, latency, reach, self._kernel_parameters, self._kernel_bounds
        )
        elapsed = time.perf_counter() - start
        if outcome <= 0:  # UNDECIDED, or INVALID: an absurd or non-finite coordinate
            if outcome:
                _bound_coordinates(points, "scan_or_points")  # raises the typed error
            return None
        rows = _LocalRows(
            None if count == h_all.shape[0] else kept[:count], h_min, None,
            ("points", None, None, h_all, points, self._l), count,
        )  # fmt: skip
        return self._compiled_result(outcome, rows, v, omega, u_v, u_omega, residual, elapsed)

    def _compiled_scan(self, scan: LaserScan, v: float, omega: float) -> FilterResult | None:
        """:meth:`_compiled_points` for a scan's beams (:func:`lidar_jit.scan_step`): the
        command of :meth:`_solve` on :meth:`_scan_rows`, bit for bit, or None."""
        assert self._kernels is not None
        two_l_cos, negative_directions = self._unit_vectors(scan)
        ranges = scan.obstacle_ranges
        latency, reach = self._call_timing()
        start = time.perf_counter()
        outcome, h_min, count, u_v, u_omega, residual, g_all, kept = self._kernels[1](
            ranges, two_l_cos, negative_directions, v, omega, latency, reach,
            self._kernel_parameters, self._kernel_bounds,
        )  # fmt: skip
        elapsed = time.perf_counter() - start
        if not outcome:  # UNDECIDED
            return None
        rows = _LocalRows(
            kept[:count], h_min, scan.valid_mask,
            ("scan", ranges, g_all, negative_directions, self._l, self._h_offset),
        )  # fmt: skip
        return self._compiled_result(outcome, rows, v, omega, u_v, u_omega, residual, elapsed)

    def _compiled_moved(self, frame: _Frame, v: float, omega: float) -> FilterResult | None:
        """:meth:`_compiled_points` for the stored scan at the current pose, eq. (15)
        (:func:`lidar_jit.moved_step`): the command of :meth:`_solve` on :meth:`_moved_rows`,
        bit for bit, or None."""
        assert self._kernels is not None
        _, zx, zy, norm2, (cos_d, sin_d, bx, by), _ = frame
        latency, reach = self._call_timing()
        start = time.perf_counter()
        outcome, h_min, count, u_v, u_omega, residual, g_all, kept = self._kernels[2](
            zx, zy, norm2, (cos_d, sin_d, bx, by), v, omega, latency, reach,
            self._kernel_parameters, self._kernel_bounds,
        )  # fmt: skip
        elapsed = time.perf_counter() - start
        if not outcome:  # UNDECIDED
            return None
        l = self._l
        cx, cy = bx + l * cos_d, by - l * sin_d
        h_offset = cx * cx + cy * cy - self._d2
        rows = _LocalRows(
            kept[:count], h_min, None,
            ("moved", zx, zy, cos_d, sin_d, bx, by, l, h_offset, g_all),
        )  # fmt: skip
        return self._compiled_result(outcome, rows, v, omega, u_v, u_omega, residual, elapsed)

    def _compiled_result(
        self, outcome: int, rows: _LocalRows, v: float, omega: float, u_v: float,
        u_omega: float, residual: float, elapsed: float,
    ) -> FilterResult | None:  # fmt: skip
        """The result of a compiled step that kept u_nom or solved QP (14) (``outcome``),
        or None when the solved command fails the acceptance test or a static map's row is
        almost active (the scan's QP is not the whole QP then: :meth:`_with_map`)."""
        if self._static_map is not None:
            static_map, row = self._map_value()
            if static_map.joins(row, rows.h_min, self.eps):
                return None
        if outcome == 1:  # KEPT: u_nom satisfies every row and the bounds
            self._last_h = rows.h_min
            return self._nominal_result(rows, v, omega, "optimal")
        command = np.array((u_v, u_omega))
        if not accepts_reported(command, residual):
            return None
        self._last_h = rows.h_min
        return policy.result(
            None, command, "optimal", active=self._active_set(rows),
            u_nominal=np.array((v, omega)), backend=PLANAR_BACKEND, solve_time=elapsed,
            residual=residual,
        )  # fmt: skip

    def _degraded(
        self,
        status: Status,
        reason: str,
        rows: _LocalRows | None,
        v: float,
        omega: float,
        time_derivatives: FloatArray | None = None,
    ) -> FilterResult:
        """A blind or stale call under the ``on_blind`` policy (``time_derivatives``: the
        ∂h_i/∂t of moving points' rows, see :meth:`_solve_moving`)."""
        if self.on_blind == "raise":
            raise SensorError(
                f"{reason}; on_blind='raise'. Use on_blind='stop' to stop the robot instead",
                status=status,
            )
        if self.on_blind == "ignore" and rows is not None:
            warnings.warn(
                f"{reason}; filtering with what is visible (on_blind='ignore')",
                SensorWarning,
                stacklevel=3,
            )
            solved = (
                self._solve(rows, v, omega)
                if time_derivatives is None
                else self._solve_moving(rows, time_derivatives, v, omega)
            )
            return replace(solved, status=status, detail=reason)
        if self.on_blind == "ignore":
            warnings.warn(f"{reason}; stopping (nothing to filter with)", SensorWarning, 3)
        unknown = ActiveSet.lazy(math.nan, 0, _no_rows)
        return policy.fail_safe(
            status, u_nominal=np.array((v, omega)), lower=self.lower, upper=self.upper,
            active=unknown, detail=reason,
        )  # fmt: skip

    def update_scan(
        self,
        scan: LaserScan | ArrayLike,
        odometry_pose: ArrayLike,
        time: float | None = None,
        *,
        warn: bool = True,
        remember: bool = True,
        velocities: ArrayLike | None = None,
    ) -> Jump:
        """Store a scan with the odometry pose (x_τk, y_τk, θ_τk) at which it was taken (eq. (15)).

        The scan becomes mode k of :attr:`hybrid_barrier`:
        ``MappedBarrier(PointSetBarrier(m, d), OffsetPointMap(l))`` with the points
        m_i = s_τk + R(θ_τk) z_i in the odometry frame, switched at τ_k with α, and the jump
        h^k(x(τ_k)) ≥ 0 is checked at the odometry pose.

        Args:
            scan: the LIDAR scan, a :class:`~hnbf.LaserScan` or (N, 2) robot-frame points [m].
            odometry_pose: (x [m], y [m], θ [rad]) from odometry when the scan was taken.
            time: the scan time τ_k [s]; defaults to ``scan.time``, else to the number of
                scans stored before (0, 1, 2, …). Must increase strictly (Def. 1).
            remember: add the scan to the ``memory`` (default). Pass False when
                ``odometry_pose`` is not a measured pose (a robot without odometry):
                older scans cannot be moved into the current frame then.
            warn: emit :class:`~hnbf.JumpWarning` for an inadmissible jump; ``False`` leaves
                it to the caller, who reads :attr:`Jump.admissible` (thread-safe, unlike
                :func:`warnings.catch_warnings`).
            velocities: optional (N, 2) velocity v_i [m/s] of each point, in the robot frame
                at τ_k, in the order of the points. The stored points then move,
                z_i(t) = z_i + v_i (t − τ_k), before eq. (15) takes them to the current frame,
                and every row of :meth:`filter_at` carries ∂h_i/∂t = −2 q_iᵀ R(θ_τk − θ) v_i;
                the mode is ``MappedBarrier(MovingPointSetBarrier(m, R(θ_τk) v, d, τ_k),
                OffsetPointMap(l))``. Needs a scan time (``time`` or ``scan.time``), and
                :meth:`filter_at` then needs ``time``. ``None`` (the default) is the paper's
                static world, unchanged.

        Returns:
            The recorded :class:`~hnbf.Jump`.

        Raises:
            SwitchingError: if ``time`` does not increase strictly.
            DimensionError, InvalidParameterError: for bad points or pose, velocities that are
                not one finite (N, 2) row per point, or velocities without a scan time.

        Warns:
            JumpWarning: if the new scan puts p closer than d to an obstacle point
                (h^k(x(τ_k)) < 0, an inadmissible jump) and ``warn``.
        """
        if isinstance(scan, LaserScan):
            points = self._scan_points(scan)
            scan_time = scan.time
            coverage: _Coverage | None = _coverage_of(scan, self._effective_pose(scan))
        else:
            points = _as_points(scan, "scan")
            scan_time = None
            coverage = None
        pose = as_vector(odometry_pose, "odometry_pose", 3)
        if time is not None:
            tau = as_scalar(time, "time")
        elif scan_time is not None:
            tau = scan_time
        else:
            tau = float(self._scan_count)
        x, y, theta = float(pose[0]), float(pose[1]), float(pose[2])
        cos, sin = math.cos(theta), math.sin(theta)
        speeds = None if velocities is None else _velocities(velocities, points.shape[0])
        if speeds is not None and not speeds.any():
            speeds = None  # every point at rest (an estimate in a static world): static rows
        if speeds is not None and time is None and scan_time is None:
            raise InvalidParameterError(
                "velocities: got velocities for a scan without a time, expected "
                "update_scan(..., time=τ) or a LaserScan with a stamp, so that the points "
                "can be moved by v (t − τ)"
            )
        if remember and self.memory is not None and isinstance(scan, LaserScan) and speeds is None:
            assert coverage is not None
            points = self._remember(scan, points, coverage, (x, y, theta), tau)
        world = np.empty_like(points)
        world[:, 0] = x + cos * points[:, 0] - sin * points[:, 1]
        world[:, 1] = y + sin * points[:, 0] + cos * points[:, 1]
        leaf: Barrier = PointSetBarrier(world, self.safe_distance)
        if speeds is not None:
            moving = np.column_stack(
                (cos * speeds[:, 0] - sin * speeds[:, 1], sin * speeds[:, 0] + cos * speeds[:, 1])
            )
            leaf = MovingPointSetBarrier(world, moving, self.safe_distance, tau)
        mode = MappedBarrier(leaf, OffsetPointMap(self._l))
        hybrid = (
            self._hybrid if self._hybrid is not None else HybridBarrier(tau, history=self.history)
        )
        blind = coverage.blind_overall(self) if coverage is not None else ""
        # A blind scan's h is unknown, not +inf: its jump is recorded with unknown
        # admissibility (and a SensorWarning), never as an admissible one.
        jump = hybrid.switch(tau, mode, alpha=self.alpha, state=None if blind else pose, warn=warn)
        if blind and warn:
            warnings.warn(
                f"{blind}: the jump at tau = {jump.time:g} s is not admissible as far as the "
                "filter knows (h unknown)",
                SensorWarning,
                stacklevel=2,
            )
        self._hybrid = hybrid
        zx = np.ascontiguousarray(points[:, 0])
        zy = np.ascontiguousarray(points[:, 1])
        stacked = np.ascontiguousarray(points, dtype=np.float64)
        norm2 = zx * zx
        norm2 += zy * zy
        self._stored = (
            _readonly(stacked),
            _readonly(zx),
            _readonly(zy),
            _readonly(norm2),
            (x, y, theta),
        )
        self._stored_coverage = coverage
        self._stored_time = tau if (time is not None or scan_time is not None) else None
        self._stored_velocities = (
            None
            if speeds is None
            else (
                _readonly(np.ascontiguousarray(speeds[:, 0])),
                _readonly(np.ascontiguousarray(speeds[:, 1])),
            )
        )
        self._scan_count += 1
        return jump

    def local_points(self, odometry_pose: ArrayLike) -> FloatArray:
        """The stored scan's points in the current robot frame, eq. (15).

        R(−θ)(m_i − s) = R(θ_τk − θ)(z_i − R(−θ_τk)(s − s_τk)) for the current odometry
        pose (s, θ) = ``odometry_pose``. Points stored with ``velocities`` are given where
        they were at τ_k (:meth:`filter_at` moves them by v_i (t − τ_k)).

        Returns:
            (N, 2) robot-frame points [m].

        Raises:
            SwitchingError: if no scan was stored yet.
        """
        _, zx, zy, _, (cos_d, sin_d, bx, by), _ = self._frame(odometry_pose)
        x = zx - bx
        y = zy - by
        return np.column_stack((cos_d * x - sin_d * y, sin_d * x + cos_d * y))

    def filter_at(
        self,
        odometry_pose: ArrayLike,
        u_nom: ArrayLike,
        time: float | None = None,
        *,
        map_pose: ArrayLike | None = None,
    ) -> FilterResult:
        """Filter ``u_nom`` at the current odometry pose with the latest stored scan (eq. (15)).

        Args:
            odometry_pose: current (x [m], y [m], θ [rad]) in the odometry frame.
            u_nom: nominal input (v [m/s], ω [rad/s]).
            time: the current time [s], on the clock of the scans' times. When given and the
                stored scan is older than ``max_scan_age``, the result is ``"stale"`` and
                follows the ``on_blind`` policy (a stop by default). Required when the scan
                was stored with ``velocities``: the points are moved by v_i (t − τ_k) and the
                rows carry ∂h_i/∂t (see :meth:`update_scan`).
            map_pose: the robot's current (x [m], y [m], θ [rad]) in the map frame, with a
                ``static_map`` (required then: None or non-finite is blind, see the class).

        Returns:
            The :class:`~hnbf.FilterResult`, as :meth:`filter` on :meth:`local_points`,
            including the blindness check on the stored scan, rotated into the current frame.

        Raises:
            SwitchingError: if no scan was stored yet (call :meth:`update_scan`).
            InvalidParameterError: if ``time`` is given but the stored scan has no time, or
                ``time`` is before the scan's time, or it is missing for a scan stored with
                velocities.
            SensorError: if the scan is stale or blind and ``on_blind="raise"``.
        """
        v, omega = _nominal(u_nom)
        if self._static_map is not None or map_pose is not None:
            missing = self._locate(map_pose)
            if missing:
                return self._degraded("blind", missing, None, v, omega)
        self._age = self._fastest = 0.0  # odometry moves the stored scan to this pose
        if time is None and self._stored_velocities is not None:
            raise InvalidParameterError(
                "time: got None, but the stored scan has velocities, expected the current "
                "time [s] so that its points can be moved by v (t − τ_k)"
            )
        if time is not None:
            now = as_scalar(time, "time")
            if self._stored is None:
                raise SwitchingError(
                    "filter_at: no scan stored yet, expected update_scan(scan, odometry_pose) first"
                )
            if self._stored_time is None:
                raise InvalidParameterError(
                    "time: got a time, but the stored scan has none, expected update_scan(..., "
                    "time=τ) or a LaserScan with a stamp so that its age can be measured"
                )
            age = now - self._stored_time
            if age < 0.0:
                raise InvalidParameterError(
                    f"time: got {now!r} s, expected a time at or after the stored scan's "
                    f"{self._stored_time!r} s (one clock for scans and control)"
                )
            if self.max_scan_age is not None and age > self.max_scan_age:
                reason = (
                    f"stale scan: the newest scan is {age:.3g} s old at t = {now:g} s, "
                    f"expected at most max_scan_age = {self.max_scan_age:g} s"
                )
                if self.on_blind != "ignore":
                    return self._degraded("stale", reason, None, v, omega)
                rows, derivatives = self._current_rows(self._frame(odometry_pose), now)
                return self._degraded("stale", reason, rows, v, omega, derivatives)
        frame = self._frame(odometry_pose)
        coverage = self._stored_coverage
        # The stored scan, rotated into the current frame by Δ, must still see the travel.
        reason = "" if coverage is None else coverage.blind(self, v, omega, frame[5])
        static = self._stored_velocities is None
        limits = self._unseen_limits(coverage, frame[4])
        if (
            not reason
            and limits is None
            and static
            and self._kernels is not None
            and frame[0].shape[0]
        ):
            result = self._compiled_moved(frame, v, omega)
            if result is not None:
                return result
        rows, derivatives = self._current_rows(frame, time)
        if reason:
            return self._degraded("blind", reason, rows, v, omega, derivatives)
        if derivatives is not None:
            moving = derivatives
            if limits is not None:
                return self._seen_only(
                    limits, v, lambda: self._solve_moving(rows, moving, v, omega)
                )
            return self._solve_moving(rows, derivatives, v, omega)
        if limits is not None:
            return self._seen_only(limits, v, lambda: self._solve(rows, v, omega))
        return self._solve(rows, v, omega)

    def _current_rows(
        self, frame: _Frame, time: float | None
    ) -> tuple[_LocalRows, FloatArray | None]:
        """The stored scan's rows at the current pose (eq. (15)) and, for a scan stored with
        velocities, their ∂h_i/∂t (else None).

        Moving points: z_i(t) = z_i + v_i (t − τ_k) in the frame of τ_k, then eq. (15); in the
        current frame the velocity is R(Δ) v_i with Δ = θ_τk − θ, so ∂h_i/∂t = −2 q_iᵀ R(Δ) v_i.
        """
        if self._stored_velocities is None:
            return self._moved_rows(frame), None
        assert time is not None
        assert self._stored_time is not None
        _, zx, zy, _, (cos_d, sin_d, bx, by), _ = frame
        vx, vy = self._stored_velocities
        age = as_scalar(time, "time") - self._stored_time
        x = zx + vx * age - bx
        y = zy + vy * age - by
        points = np.column_stack((cos_d * x - sin_d * y, sin_d * x + cos_d * y))
        speeds = np.column_stack((cos_d * vx - sin_d * vy, sin_d * vx + cos_d * vy))
        self._fastest = self._fastest_point(speeds)
        rows = self._point_rows(points)
        return rows, self._moving_derivatives(rows, speeds)

    def _moved_rows(self, frame: _Frame) -> _LocalRows:
        """Almost-active rows of the stored scan at the current pose, eq. (15).

        With b = R(−θ_τk)(s − s_τk) and Δ = θ_τk − θ, q_i = l e1 − R(Δ)(z_i − b), so
        ‖q_i‖ = ‖z_i − c‖ with c = b + l R(−Δ) e1: h_i = ‖z_i‖² − 2 z_iᵀc + ‖c‖² − d² needs
        one product with the stored (N, 2) points; q_i is formed for I_ε only.
        """
        stacked, zx, zy, norm2, (cos_d, sin_d, bx, by), _ = frame
        if stacked.shape[0] == 0:
            return _EMPTY_ROWS
        l = self._l
        cx, cy = bx + l * cos_d, by - l * sin_d
        # z_x (−2 c_x) + z_y (−2 c_y) + ‖z‖², in this order (as the compiled step).
        g = zx * (-2.0 * cx)
        g += zy * (-2.0 * cy)
        g += norm2
        g_min = float(_minimum(g))
        if not g_min < math.inf:
            return _EMPTY_ROWS
        h_offset = cx * cx + cy * cy - self._d2
        indices = (g <= g_min + self._margin(g_min + h_offset)).nonzero()[0]
        return _LocalRows(
            indices,
            g_min + h_offset,
            None,
            ("moved", zx, zy, cos_d, sin_d, bx, by, l, h_offset, g),
        )

    def _frame(self, odometry_pose: ArrayLike) -> _Frame:
        """The stored (z, z_x, z_y, ‖z‖²), (cos Δ, sin Δ, b_x, b_y) and Δ of eq. (15).

        Δ = θ_τk − θ and b = R(−θ_τk)(s − s_τk), so that R(−θ)(m_i − s) = R(Δ)(z_i − b).
        """
        if self._stored is None:
            raise SwitchingError(
                "filter_at: no scan stored yet, expected update_scan(scan, odometry_pose) first"
            )
        stacked, zx, zy, norm2, (x_k, y_k, theta_k) = self._stored
        x, y, theta = _pose(odometry_pose)
        delta = theta_k - theta
        cos_k, sin_k = math.cos(theta_k), math.sin(theta_k)
        dx, dy = x - x_k, y - y_k
        frame = (
            math.cos(delta),
            math.sin(delta),
            cos_k * dx + sin_k * dy,
            -sin_k * dx + cos_k * dy,
        )
        return stacked, zx, zy, norm2, frame, delta

    # ------------------------------------------------------------------ building
    def rows(
        self, scan_or_points: LaserScan | ArrayLike
    ) -> tuple[ActiveSet, FloatArray, FloatArray]:
        """The almost-active set and the rows A u ≥ b of QP (14), as in SafetyFilter.rows.

        A_i = 2 q_iᵀ L⁻¹ (shape (k, 2)) and b_i = −α(h_i), or with ``control_period`` the
        sampled rows' −min(α(h_i), (h_i − τS_i)/T) + ½T M⁻_i + τ M×_i (what :meth:`filter`
        solves for a fresh scan).
        """
        rows = self._rows_of(scan_or_points)
        A = np.column_stack((2.0 * rows.qx, 2.0 * self._l * rows.qy))
        return self._active_set(rows), A, -self._decay(rows)

    def build(self, scan_or_points: LaserScan | ArrayLike, u_nom: ArrayLike) -> Problem:
        """Build QP (14) as a ``qpsolvers.Problem`` without solving it.

        Returns:
            P = 2GᵀG, q = −P u_nom, G = −A, h = −b (see :meth:`rows`) and the input bounds.
        """
        v, omega = _nominal(u_nom)
        rows = self._rows_of(scan_or_points)
        return self._problem(rows, self._decay(rows), v, omega)

    def _problem(self, rows: _LocalRows, alphas: FloatArray, v: float, omega: float) -> Problem:
        from qpsolvers import Problem

        nominal = np.array((v, omega))
        G = np.column_stack((-2.0 * rows.qx, -2.0 * self._l * rows.qy)) if rows.count else None
        return Problem(
            self._P,
            -self._P @ nominal,
            G,
            alphas.copy() if G is not None else None,
            lb=self.lower,
            ub=self.upper,
        )

    # ------------------------------------------------------------------ hot path
    def _unit_vectors(self, scan: LaserScan) -> tuple[FloatArray, FloatArray]:
        """(2 l cos α_k) and the (2, N) stack (−cos α_k, −sin α_k) of the scan's beams, cached
        per geometry (beam count, first angle, increment)."""
        key = (scan.n_beams, scan.angle_min, scan.angle_increment)
        tables = self._geometry.get(key)
        if tables is None:
            # LaserScan's own angles, so the rows use the directions of scan.points().
            angles = scan.angles()
            cos = np.cos(angles)
            tables = (
                _readonly(2.0 * self._l * cos),
                _readonly(np.stack((-cos, -np.sin(angles)))),
            )
            if len(self._geometry) >= _GEOMETRY_CACHE_SIZE:
                self._geometry.pop(next(iter(self._geometry)))
            self._geometry[key] = tables
        return tables

    def _scan_rows(self, scan: LaserScan) -> _LocalRows:
        """Almost-active rows straight from the polar ranges.

        Beam k with range r and angle α has z = r (cos α, sin α), so q = (l − r cos α,
        −r sin α) and h = g + l² − d² with g = r (r − 2 l cos α). Beams without an obstacle
        have r = +∞ in :attr:`LaserScan.obstacle_ranges`, hence g = +∞, which keeps them out
        of the minimum and of I_ε without a gather. A sensor mounted off the axle (a
        ``sensor_pose`` on the scan or the filter) goes through the robot-frame points.
        """
        if self._effective_pose(scan) != _NO_POSE:
            return self._point_rows(self._scan_points(scan))
        if scan.n_valid == 0:
            return _EMPTY_ROWS
        two_l_cos, negative_directions = self._unit_vectors(scan)
        ranges = scan.obstacle_ranges
        g = ranges - two_l_cos
        g *= ranges
        g_min = float(_minimum(g))
        if not g_min < math.inf:  # every point beyond the reach of float64: none binds
            return _EMPTY_ROWS
        indices = (g <= g_min + self._margin(g_min + self._h_offset)).nonzero()[0]
        return _LocalRows(
            indices,
            g_min + self._h_offset,
            scan.valid_mask,
            ("scan", ranges, g, negative_directions, self._l, self._h_offset),
        )

    def _rows_of(self, scan_or_points: LaserScan | ArrayLike) -> _LocalRows:
        self._age = self._fastest = 0.0  # a fresh scan, static points (rows and build)
        if isinstance(scan_or_points, LaserScan):
            return self._scan_rows(scan_or_points)
        return self._point_rows(_as_points(scan_or_points, "scan_or_points"))

    def _effective_pose(self, scan: LaserScan) -> tuple[float, float, float]:
        """The sensor mount pose of ``scan`` in the robot frame: the scan's own, else the
        filter's ``sensor_pose``, else (0, 0, 0).

        Raises:
            InvalidParameterError: if the scan and the filter give different poses.
        """
        own = scan.sensor_pose
        if self.sensor_pose is None:
            return own
        if own != _NO_POSE and own != self.sensor_pose:
            raise InvalidParameterError(
                f"sensor_pose: the scan says {own} and the filter {self.sensor_pose}, expected "
                "one mount pose; give it on the scan or on the filter, not both"
            )
        return self.sensor_pose

    def _scan_points(self, scan: LaserScan) -> FloatArray:
        """The scan's obstacle points in the robot frame, with the mount pose applied."""
        points = scan.points()  # the scan's own sensor_pose is applied there
        if self.sensor_pose is None or scan.sensor_pose != _NO_POSE:
            return points
        x, y, yaw = self.sensor_pose
        cos, sin = math.cos(yaw), math.sin(yaw)
        moved = np.empty_like(points)
        moved[:, 0] = x + cos * points[:, 0] - sin * points[:, 1]
        moved[:, 1] = y + sin * points[:, 0] + cos * points[:, 1]
        return moved

    def _point_rows(self, points: FloatArray, unchecked: str | None = None) -> _LocalRows:
        """Almost-active rows from q_i = l e1 − z_i of every point: h_i = ‖q_i‖² − d².

        ``unchecked`` names points whose coordinates :func:`_as_points` has not bounded yet:
        h bounds them instead (h_i + d² ≤ (M/2)² gives |z_i| ≤ M = :data:`MAX_COORDINATE`;
        NaN fails), and only points beyond that are checked one by one, raising for the name.
        An absurd coordinate (beyond 1e154) overflows its square first: numpy warns (once),
        and under ``-W error`` that warning is caught and the typed error raised instead. A
        bound checked before the squares (two reductions, or ``np.errstate``) costs 1–1.5 µs
        on every call, a tenth of a certified LIDAR step.
        """
        if points.shape[0] == 0:
            return _EMPTY_ROWS
        # Columns first: contiguous vectors beat a reduction along the short axis of (N, 2).
        qx_all = self._l - points[:, 0]
        qy_all = -points[:, 1]
        try:
            h = qx_all * qx_all
            h += qy_all * qy_all
        except RuntimeWarning:  # warnings are errors and an absurd coordinate overflowed
            if unchecked is None:
                raise
            _bound_coordinates(points, unchecked)  # raises the typed error
            raise
        h -= self._d2
        h_min, h_max = float(_minimum(h)), float(_maximum(h))
        if unchecked is not None and not h_max <= _HALF_COORDINATE_SQUARED - self._d2:
            _bound_coordinates(points, unchecked)
        if not h_min < math.inf:  # every point beyond the reach of float64: none binds
            return _EMPTY_ROWS
        source = ("points", qx_all, qy_all, h, points, self._l)
        margin = self._margin(h_min)
        if h_max <= h_min + margin:  # every point is almost active: no gather
            return _LocalRows(None, h_min, None, source, int(h.shape[0]))
        return _LocalRows((h <= h_min + margin).nonzero()[0], h_min, None, source)

    def _alpha_values(self, h: FloatArray) -> FloatArray:
        """α(h_i) for every row, vectorised when α allows it."""
        alpha = self.alpha
        if isinstance(alpha, Power):
            values = h * h if alpha.p > 1 else h.copy()
            for _ in range(alpha.p - 2):  # p − 1 products, as the compiled step
                values *= h
            values *= alpha.gamma
            alpha.recover(h, values)
            return values
        if self._alpha_vectorised:
            values = np.asarray(alpha(h), dtype=np.float64)  # type: ignore[arg-type]
        else:
            values = np.array([alpha(value) for value in h.tolist()], dtype=np.float64)
        if values.shape != h.shape or not np.isfinite(values).all():
            raise InvalidParameterError(
                f"alpha: got {values!r} for h = {h!r}, expected finite values of the same shape"
            )
        return values

    def _active_set(self, rows: _LocalRows) -> ActiveSet:
        """The rows as a lazy :class:`~hnbf.core.barriers.ActiveSet`: ``values`` (h_i),
        ``gradients`` (2 q_iᵀ [I₂, l e2], the gradient of h_i with respect to the robot-frame
        state at the origin), ``time_derivatives`` (0) and ``leaves`` ((i,), i the point
        index) are computed the first time one is read."""
        offset = self._l

        def load() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
            qx, qy, h = rows.rows()
            count = rows.count
            gradients = np.empty((count, 3))
            np.multiply(qx, 2.0, out=gradients[:, 0])
            np.multiply(qy, 2.0, out=gradients[:, 1])
            np.multiply(qy, 2.0 * offset, out=gradients[:, 2])
            indices = rows.index
            if rows.valid_mask is not None and count:
                indices = np.cumsum(rows.valid_mask)[indices] - 1
            return h.copy(), gradients, np.zeros(count), tuple(zip(indices.tolist()))

        return ActiveSet.lazy(rows.h_min, rows.count, load)

    def _qp(self, rows: _LocalRows, alphas: FloatArray, v: float, omega: float) -> SafetyQP:
        """QP (14) in qpsolvers' form: G_i = −2 q_iᵀ L⁻¹ = (−2 qx_i, −2 l qy_i), h_i = α(h_i)."""
        G = rows.gradient_rows(*self._row_affine) if rows.count else None
        p11, p12, p21, p22 = self._P_entries
        q = np.array((-(p11 * v + p12 * omega), -(p21 * v + p22 * omega)))
        return SafetyQP(self._P, q, G, alphas if G is not None else None, self.lower, self.upper)

    def _solve(
        self, rows: _LocalRows, v: float, omega: float, joined: bool = False
    ) -> FilterResult:
        """QP (14) on the almost-active rows: QP → solve → policy → result (the pipeline of
        :mod:`hnbf.core.filtering`, with the planar kernel and the certificate as shortcuts)."""
        if self._static_map is not None and not joined:
            return self._with_map(rows, None, v, omega)
        self._last_h = rows.h_min
        count = rows.count
        bounds = self._bounds
        in_bounds = bounds is None or (
            bounds[0] <= v <= bounds[2] and bounds[1] <= omega <= bounds[3]
        )
        fast = self.backend in (PLANAR_BACKEND, "dense", "daqp")
        if in_bounds and (count == 0 or (fast and self._certified(rows.h_min, v, omega))):
            status: Status = "optimal" if count else "unconstrained"
            return self._nominal_result(rows, v, omega, status)
        alphas = self._decay(rows)
        # α is increasing and h ≤ h_i ≤ h + ε: one scalar α tells whether any α(h_i) overflowed.
        if (
            count
            and not math.isfinite(self.alpha(rows.h_min + self.eps))
            and not (np.isfinite(alphas).all())
        ):
            # α(h_i) overflowed: those rows are far (h_i huge) and hold for every input.
            rows = rows.subset(np.isfinite(alphas))
            alphas = alphas[np.isfinite(alphas)]
            return self._solve(rows, v, omega)
        backend = self.backend
        nominal = np.array((v, omega))
        u: FloatArray | None
        if backend == PLANAR_BACKEND:
            qx, qy = rows.qx, rows.qy
            # c_i = α(h_i) + 2 q_iᵀ L⁻¹ u_nom: the slack of row i at u = u_nom.
            c = qx * (2.0 * v)
            c += qy * (2.0 * self._l * omega)
            c += alphas
            first = int(c.argmin()) if count else -1
            if in_bounds and (count == 0 or c[first] >= 0.0):  # u_nom is the optimum, exactly
                return self._nominal_result(rows, v, omega, "optimal")
        elif fast:
            qp = self._qp(rows, alphas, v, omega)
            if in_bounds and qp.G is not None:
                # G_i u_nom − α(h_i) ≤ 0 for every row: u_nom is the optimum, exactly.
                excess = qp.G @ nominal
                excess -= alphas
                if float(_maximum(excess)) <= 0.0:
                    return self._nominal_result(rows, v, omega, "optimal")
        if backend == PLANAR_BACKEND:
            start = time.perf_counter()
            planar = self._planar(rows, alphas, c, first, v, omega)
            solve_time = time.perf_counter() - start
            if planar is not None:
                command, residual = planar
                if not accepts_reported(command, residual):
                    qp = self._qp(rows, alphas, v, omega)
                    try:
                        command = qp.accept(command, PLANAR_BACKEND)
                    except SolverError:
                        # Its one tolerance for rows of very different scales (α(h_i) near
                        # the float limit beside the bounds) let the method stop early.
                        planar = None
                    else:
                        residual = qp.residual(command)
                if planar is not None:
                    return policy.result(
                        None, command, "optimal" if count else "unconstrained",
                        active=self._active_set(rows), u_nominal=nominal,
                        backend=PLANAR_BACKEND, solve_time=solve_time, residual=residual,
                    )  # fmt: skip
            # Degenerate, infeasible or refused: the general exact method decides.
            backend = "dense"
            qp = self._qp(rows, alphas, v, omega)
            u, dense_time = solve(qp, "dense", self._direct_for("dense"))
            solve_time += dense_time
        else:
            if not fast:
                qp = self._qp(rows, alphas, v, omega)
            u, solve_time = solve(qp, backend, self._direct())
        return policy.conclude(
            qp, u, active=self._active_set(rows), u_nominal=nominal, policy=self.on_infeasible,
            backend=backend, solve_time=solve_time,
            where=lambda: f"the robot (h = {rows.h_min:.6g}, {count} almost-active points)",
        )  # fmt: skip

    # ------------------------------------------------------------------ moving points
    def _filter_moving(
        self, scan_or_points: LaserScan | ArrayLike, velocities: ArrayLike, v: float, omega: float
    ) -> FilterResult | None:
        """:meth:`filter` with a velocity per point: the rows of the points, with ∂h_i/∂t; None
        when every velocity is 0 (checked first): static points, the static rows (compiled)."""
        if isinstance(scan_or_points, LaserScan):
            scan = scan_or_points
            points = self._scan_points(scan)
            coverage: _Coverage | None = _coverage_of(scan, self._effective_pose(scan))
        else:
            points = _as_points(scan_or_points, "scan_or_points")
            coverage = None
        speeds = _velocities(velocities, points.shape[0])
        if not speeds.any():
            return None
        self._fastest = self._fastest_point(speeds)
        rows = self._point_rows(points)
        derivatives = self._moving_derivatives(rows, speeds)
        if coverage is not None:
            reason = coverage.blind(self, v, omega, 0.0)
            if reason:
                return self._degraded("blind", reason, rows, v, omega, derivatives)
            limits = self._unseen_limits(coverage, None)
            if limits is not None:
                return self._seen_only(
                    limits, v, lambda: self._solve_moving(rows, derivatives, v, omega)
                )
        return self._solve_moving(rows, derivatives, v, omega)

    def _fastest_point(self, speeds: FloatArray) -> float:
        """The largest ‖v_i‖ [m/s] of moving points, for the sampled margin (0 without T)."""
        if self.timing is None or not speeds.shape[0]:
            return 0.0
        return float(np.hypot(speeds[:, 0], speeds[:, 1]).max())

    def _moving_derivatives(self, rows: _LocalRows, speeds: FloatArray) -> FloatArray:
        """∂h_i/∂t = −2 q_iᵀ v_i of the almost-active rows: q_i = l e1 − z_i, ż_i = v_i."""
        if not rows.count:
            return np.zeros(0)
        kept = speeds[rows.index]
        self._row_speeds = np.hypot(kept[:, 0], kept[:, 1])
        derivatives: FloatArray = rows.qx * kept[:, 0]
        derivatives += rows.qy * kept[:, 1]
        derivatives *= -2.0
        return derivatives

    def _solve_moving(
        self,
        rows: _LocalRows,
        time_derivatives: FloatArray,
        v: float,
        omega: float,
        joined: bool = False,
    ) -> FilterResult:
        """QP (14) with moving points: 2 q_iᵀ L⁻¹ u ≥ −α(h_i) − ∂h_i/∂t, solved exactly.

        The certificate from h alone and the planar kernel assume ∂h_i/∂t = 0, so these rows
        go to the exact dense method (or the configured qpsolvers backend) through the same
        acceptance test and policy stage as :meth:`_solve`. ``joined``: the rows hold the
        static map's already (:meth:`_with_map`).
        """
        if self._static_map is not None and not joined:
            return self._with_map(rows, time_derivatives, v, omega)
        self._last_h = rows.h_min
        nominal = np.array((v, omega))
        bounds = self._bounds
        in_bounds = bounds is None or (
            bounds[0] <= v <= bounds[2] and bounds[1] <= omega <= bounds[3]
        )
        right = self._decay(rows, self._row_speeds) if rows.count else np.zeros(0)
        right = right + time_derivatives
        if rows.count and not np.isfinite(right).all():
            # α(h_i) = +inf: the point is beyond any demand and its row holds for every input.
            keep = np.isfinite(right)
            rows, right = rows.subset(keep), right[keep]
            time_derivatives = time_derivatives[keep]
        active = self._moving_active_set(rows, time_derivatives)
        if in_bounds and not rows.count:
            return replace(self._nominal_result(rows, v, omega, "unconstrained"), active=active)
        backend = "dense" if self.backend == PLANAR_BACKEND else self.backend
        qp = self._qp(rows, right, v, omega)
        u, solve_time = solve(qp, backend, self._direct_for(backend))
        return policy.conclude(
            qp, u, active=active, u_nominal=nominal, policy=self.on_infeasible,
            backend=backend, solve_time=solve_time,
            where=lambda: (
                f"the robot (h = {rows.h_min:.6g}, {rows.count} moving almost-active points)"
            ),
        )  # fmt: skip

    def _locate(self, map_pose: ArrayLike | None) -> str:
        """Set the call's map-frame pose; why it is unusable in words ("" when it is fine).

        Raises:
            InvalidParameterError: for a ``map_pose`` without a ``static_map``.
        """
        if self._static_map is None:
            raise InvalidParameterError(
                f"map_pose: got {map_pose!r} for a filter without a static_map, expected "
                "None, or LidarSafetyFilter(..., static_map=...)"
            )
        self._map_at = lidar_map.map_pose(map_pose)
        self._map_row = None
        if self._map_at is None:
            return (
                f"no map pose: got map_pose = {map_pose!r}, expected the robot's finite "
                "(x, y, θ) in the map frame of the static map (localisation lost or not yet "
                "received)"
            )
        return ""

    def _map_value(self) -> tuple[lidar_map.StaticMap, lidar_map.MapRow]:
        """The static map and h_map at the call's map pose (evaluated once per call)."""
        assert self._static_map is not None
        assert self._map_at is not None
        if self._map_row is None:
            self._map_row = self._static_map.row(self._map_at)
        return self._static_map, self._map_row

    def _with_map(
        self, rows: _LocalRows, time_derivatives: FloatArray | None, v: float, omega: float
    ) -> FilterResult:
        """QP (14) on scan ∧ map (:mod:`hnbf.robots.lidar_map`) at the call's map pose:
        the scan's rows within ε of the joint h and the map row, by the exact method; a map
        row that is not almost active leaves the scan's QP as it is (its own solve)."""
        static_map, row = self._map_value()
        if not static_map.joins(row, rows.h_min, self.eps):
            if time_derivatives is None:
                return self._solve(rows, v, omega, joined=True)
            return self._solve_moving(rows, time_derivatives, v, omega, joined=True)
        index = rows.index
        if rows.valid_mask is not None and rows.count:
            index = np.cumsum(rows.valid_mask)[index] - 1  # beam → point index
        joined = static_map.join(
            static_map.with_gradient(row),
            rows.rows() if rows.count else (_EMPTY, _EMPTY, _EMPTY),
            index.astype(np.intp), time_derivatives, rows.h_min, self.eps,
        )  # fmt: skip
        merged = _LocalRows(
            joined.index, joined.h_min, None, ("points", None, None, joined.h, None, self._l)
        )
        merged._gathered = (joined.qx, joined.qy, joined.h)
        bounds = self._bounds
        if (
            merged.count
            and (
                bounds is None or (bounds[0] <= v <= bounds[2] and bounds[1] <= omega <= bounds[3])
            )
            and lidar_map.holds(joined, self._alpha_values(joined.h), v, omega, self._l)
        ):  # u_nom satisfies every row and the bounds: it is the optimum, exactly
            self._last_h = joined.h_min
            return lidar_map.describe(self._nominal_result(merged, v, omega, "optimal"), joined)
        result = self._solve_moving(merged, joined.time_derivatives, v, omega, joined=True)
        return lidar_map.describe(result, joined)

    def _moving_active_set(self, rows: _LocalRows, time_derivatives: FloatArray) -> ActiveSet:
        """:meth:`_active_set` with the rows' ∂h_i/∂t in ``time_derivatives``."""
        static = self._active_set(rows)

        def load() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
            return static.values, static.gradients, time_derivatives.copy(), static.leaves

        return ActiveSet.lazy(rows.h_min, rows.count, load)

    def _nominal_result(
        self, rows: _LocalRows, v: float, omega: float, status: Status
    ) -> FilterResult:
        """u = u_nom, when it satisfies every row (certified or checked) and the bounds."""
        return FilterResult.of(
            np.array((v, omega)), status, rows.h_min, self._active_set(rows), 0.0,
            np.zeros(rows.count), self.backend, 0.0, np.array((v, omega)),
        )  # fmt: skip

    def _direct(self) -> Any:
        """The raw-array solver of the filter's backend (dense or DAQP), or None."""
        return self._direct_for(self.backend)

    def _direct_for(self, backend: str) -> Any:
        """The raw-array solver of ``backend`` (:func:`~hnbf.core.filtering.solve.direct_solver`,
        made once per backend), or None for a backend that runs through qpsolvers."""
        if backend not in DIRECT_BACKENDS:
            return None
        solver = self._direct_solvers.get(backend)
        if solver is None:
            solver = self._direct_solvers[backend] = direct_solver(backend, self._P)
        return solver

    def _certified(self, h_min: float, v: float, omega: float) -> bool:
        """Whether u_nom satisfies every row of I_ε, decided from h alone (no gather).

        Row i holds at u_nom when 2 q_iᵀ L⁻¹ u_nom + α(h_i) ≥ 0. Since α is increasing and
        h ≤ h_i ≤ h + ε, α(h_i) ≥ α(h); by Cauchy–Schwarz 2 q_iᵀ L⁻¹ u_nom ≥ −2 ‖q_i‖ ‖L⁻¹ u_nom‖
        with ‖q_i‖² = h_i + d² ≤ h + ε + d². So α(h) > 2 √(h + ε + d²) ‖L⁻¹ u_nom‖ implies every
        row, and u_nom is the optimum of QP (14). With obstacles beyond about 0.45 m (d = 0.2,
        γ = 100, |v| ≤ 0.22) this settles most control steps at the cost of a few float
        operations. The margin absorbs rounding in the computed h_i.

        With ``control_period`` the rows are the sampled ones over I_ε' (ε' of
        :meth:`_margin`) and the bound is their right-hand side's lower bound over
        h_i ∈ [h, h + ε'] (:func:`_sampled_floor`, proved in
        :func:`hnbf.robots.lidar_jit.kept_nominal`). The operations are the compiled
        step's, so both decide alike bit for bit.
        """
        alpha = self.alpha
        alpha_min = _power_alpha(alpha, h_min) if type(alpha) is Power else float(alpha(h_min))
        timing = self.timing
        margin = self.eps if timing is None else self._margin(h_min)
        q_bar = math.sqrt(max(h_min + margin, 0.0) + self._d2)
        demand = 2.0 * q_bar
        demand *= math.hypot(v, self._l * omega)
        if timing is None:
            if alpha_min == math.inf:  # α overflowed: h is beyond any demand
                return True
            return alpha_min - demand > 1e-12 * (abs(alpha_min) + demand + 1.0)
        floor, scale = _sampled_floor(
            alpha_min, h_min, q_bar, self._latency(), timing.control_period, *self._motion
        )
        return floor - demand > 1e-12 * (scale + demand + 1.0)

    def _planar(
        self, rows: _LocalRows, alphas: FloatArray, c: FloatArray, first: int, v: float,
        omega: float,
    ) -> tuple[FloatArray, float | None] | None:  # fmt: skip
        """QP (14) by the exact closed-form planar method (:func:`solve_planar`).

        Returns:
            (u, the largest violation of the rows and bounds by u in their own units, or None
            when the kernel did not measure it), or None when the planar method reports a
            degenerate or infeasible case.
        """
        nominal = (v, omega)
        # Bound j in w: ±(G⁻¹ w)_j ≤ ±(limit − u_nom_j).
        extra = [
            (a1, a2, sign * (limit - nominal[j])) for a1, a2, limit, sign, j in self._bound_rows
        ]
        # α is increasing and every h_i lies in [h, h + ε]: this bounds |α(h_i)|, unless α(h + ε)
        # overflows (the rows past it were dropped): then the largest |α(h_i)| of the rows.
        alpha_scale = (
            max(abs(self.alpha(rows.h_min)), abs(self.alpha(rows.h_min + self.eps)))
            if rows.count
            else 0.0
        )
        if alpha_scale == math.inf:
            alpha_scale = float(_maximum(np.abs(alphas)))
        # Cheap scales for the tolerances: |q_i|² = h_i + d² ≤ h + ε + d².
        q_max = math.sqrt(max(rows.h_min + self.eps, 0.0) + self._d2) if rows.count else 0.0
        c_scale = 1.0 + alpha_scale + 2.0 * q_max * (abs(v) + self._l * abs(omega))
        for _, _, b in extra:
            c_scale = max(c_scale, abs(b))
        n_scale = max(q_max * self._n_scale * 2.0, 1.0 if extra else 0.0)
        norms = None
        # h_i + d² ≥ h + d² > 0 keeps every norm positive (no point exactly at p).
        if self._orthogonal_scale is not None and rows.count and rows.h_min + self._d2 > 0.0:
            # ‖n_i‖ = ‖Tᵀq_i‖ = s ‖q_i‖ = s √(h_i + d²) when T Tᵀ = s² I (G = L⁻¹).
            norms = rows.h + self._d2
            np.sqrt(norms, out=norms)
            norms *= self._orthogonal_scale
            first = int((c / norms).argmin())
        solution = solve_planar(rows.qx, rows.qy, c, self._T, extra, c_scale, n_scale, first, norms)
        if solution is None:
            return None
        g11, g12, g21, g22 = self._inverse_weight  # u = u_nom + G⁻¹ w
        w1, w2 = solution.w1, solution.w2
        return np.array((v + g11 * w1 + g12 * w2, omega + g21 * w1 + g22 * w2)), solution.residual

    # ------------------------------------------------------------------ batches
    def filter_batch(
        self,
        scans_or_points: ArrayLike | Sequence[ArrayLike],
        u_nom: ArrayLike,
        *,
        geometry: ScanGeometry | LaserScan | None = None,
    ) -> BatchFilterResult:
        """Filter B robots at once: robot b gets ``filter(scan_b, u_nom[b])`` (to rounding).

        See :func:`hnbf.robots.batch.filter_batch`: ``scans_or_points`` is a list of B
        :class:`~hnbf.LaserScan` messages of one geometry, a (B, K) range array [m] of B scans
        of one ``geometry`` (a :class:`~hnbf.robots.batch.ScanGeometry` or a
        :class:`~hnbf.LaserScan` whose geometry they share), or B robot-frame point arrays
        (K_b, 2) [m]; ``u_nom`` is (B, 2).

        Returns:
            The :class:`~hnbf.robots.batch.BatchFilterResult` (``u`` (B, 2), ``status`` (B,),
            ``h`` (B,), ``solve_time`` [s]).
        """
        from hnbf.robots.batch import filter_batch

        if self._static_map is not None:
            raise InvalidParameterError(
                "filter_batch: got a filter with a static_map, expected one without: a batch "
                "call carries no map pose per robot; call filter(..., map_pose=...) per robot"
            )
        return filter_batch(self, scans_or_points, u_nom, geometry=geometry)


# ---------------------------------------------------------------------- helpers
def _length(value: float, name: str) -> float:
    """A positive length [m] of at most :data:`MAX_COORDINATE` (its square stays finite)."""
    number = as_positive(value, name, "m")
    if number > MAX_COORDINATE:
        raise InvalidParameterError(
            f"{name}: got {number} m, expected a length of at most {MAX_COORDINATE:g} m"
        )
    return number


def _resolve_backend(backend: str) -> str:
    if backend == "auto":
        if _jit.enabled():  # the compiled planar step beats every solver call
            return PLANAR_BACKEND
        return "daqp" if installed("daqp") else PLANAR_BACKEND
    if backend == "planar":
        return PLANAR_BACKEND
    if backend == "dense":
        return "dense"
    return backend_name(backend)


def _nominal(u_nom: ArrayLike) -> tuple[float, float]:
    """(v, ω) as finite floats, quickly for the usual tuple or float64 array."""
    if isinstance(u_nom, tuple) and len(u_nom) == 2:
        v, omega = u_nom
        if type(v) is not float or type(omega) is not float:
            vector = as_vector(u_nom, "u_nom", 2)
            return float(vector[0]), float(vector[1])
    elif type(u_nom) is np.ndarray and u_nom.dtype == np.float64 and u_nom.shape == (2,):
        v, omega = u_nom.tolist()
    else:
        vector = as_vector(u_nom, "u_nom", 2)
        return float(vector[0]), float(vector[1])
    if not (math.isfinite(v) and math.isfinite(omega)):
        raise InvalidParameterError(
            f"u_nom: got ({v}, {omega}), expected a finite (v [m/s], ω [rad/s])"
        )
    return v, omega


def _pose(odometry_pose: ArrayLike) -> tuple[float, float, float]:
    if (
        type(odometry_pose) is np.ndarray
        and odometry_pose.dtype == np.float64
        and odometry_pose.shape == (3,)
    ):
        x, y, theta = odometry_pose.tolist()
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(theta):
            return x, y, theta
    pose = as_vector(odometry_pose, "odometry_pose", 3)
    return float(pose[0]), float(pose[1]), float(pose[2])


def _as_points(value: LaserScan | ArrayLike, name: str, *, bounded: bool = True) -> FloatArray:
    """Robot-frame points as a finite (N, 2) float64 array (its coordinates bounded by
    :func:`_bound_coordinates` unless ``bounded`` is False: the caller does it then)."""
    if type(value) is np.ndarray and value.dtype == np.float64:
        array = value
    else:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"{name}: got {value!r}, expected a LaserScan or an (N, 2) array of points [m]"
            ) from error
        if raw.dtype.kind not in "fiu":
            raise InvalidParameterError(
                f"{name}: got an array of dtype {raw.dtype}, expected real robot-frame "
                "points [m] (a LaserScan or an (N, 2) float array)"
            )
        array = raw.astype(np.float64, copy=False)
    if array.ndim != 2 or array.shape[1] != 2:
        raise DimensionError(
            f"{name}: got an array of shape {array.shape}, expected (N, 2) robot-frame points "
            "[m]; pass a LaserScan for raw ranges"
        )
    if bounded:
        _bound_coordinates(array, name)
    return array


def _bound_coordinates(array: FloatArray, name: str) -> None:
    """Raise unless every coordinate of the (N, 2) points is finite and at most
    :data:`MAX_COORDINATE` in magnitude."""
    if array.shape[0] and not (
        _minimum(array, axis=None) >= -MAX_COORDINATE
        and _maximum(array, axis=None) <= MAX_COORDINATE
    ):  # NaN fails both comparisons
        worst = array[~(np.abs(array) <= MAX_COORDINATE)][0]
        raise InvalidParameterError(
            f"{name}: got a point coordinate {worst!r} [m], expected finite robot-frame "
            f"coordinates of at most {MAX_COORDINATE:g} m in magnitude; drop invalid beams "
            "(LaserScan.points() does)"
        )


def _velocities(value: ArrayLike, count: int) -> FloatArray:
    """Per-point velocities as a finite (N, 2) float64 array [m/s], one row per point."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(
            f"velocities: got {value!r}, expected an ({count}, 2) array of velocities [m/s]"
        ) from error
    if array.shape != (count, 2):
        raise DimensionError(
            f"velocities: got an array of shape {array.shape}, expected ({count}, 2): one "
            "robot-frame velocity [m/s] per point"
        )
    if not np.isfinite(array).all():
        raise InvalidParameterError(
            f"velocities: got non-finite entries in {array!r}, expected finite velocities [m/s]"
        )
    return array


_minimum = np.minimum.reduce
_maximum = np.maximum.reduce
_EMPTY = _readonly(np.zeros(0))
_EMPTY_ROWS = _LocalRows(
    np.zeros(0, dtype=np.intp),
    math.inf,
    None,
    ("points", _EMPTY, _EMPTY, _EMPTY, _readonly(np.zeros((0, 2))), 0.0),
)


_NO_POSE = (0.0, 0.0, 0.0)
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]

_Frame = tuple[
    FloatArray, FloatArray, FloatArray, FloatArray, tuple[float, float, float, float], float
]
"""The stored scan in the current frame (:meth:`LidarSafetyFilter._frame`): (z, z_x, z_y,
‖z‖²), (cos Δ, sin Δ, b_x, b_y) and Δ [rad]."""

MAX_COORDINATE = 1e100
"""Largest accepted |coordinate| of an explicit point [m]: beyond it h = ‖q‖² − d² and α(h)
would leave the float range, and no sensor measures anything that far."""

_HALF_COORDINATE_SQUARED = (MAX_COORDINATE / 2) ** 2
"""‖q_i‖² = h_i + d² up to which every coordinate of z_i = l e1 − q_i is within the bound."""


def _sensor_pose(value: ArrayLike, name: str) -> tuple[float, float, float]:
    """A mount pose (x [m], y [m], yaw [rad]) as three finite floats."""
    pose = as_vector(value, name, 3)
    return float(pose[0]), float(pose[1]), float(pose[2])


def _no_rows() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
    return np.zeros(0), np.zeros((0, 3)), np.zeros(0), ()


_SIDEWAYS = math.sin(math.radians(5.0))
_TURN_TOLERANCE = 2.0 * math.pi * 2.0**-22
"""How far short of 2π [rad] N·Δ may fall for N beams every Δ to tile a turn: a ROS message
carries Δ as a float32, rounded by up to 2⁻²⁴ of itself, so a 360-beam scan every 2π/360 spans
2π − 4.9e-8 rad (four such roundings, about 1.5e-6 rad, are allowed)."""
"""|m_x| / ‖m‖ below which a virtual point is beside the path (within 5° of ±90°): translating
along ±e1 brings the centre at most ρ (1 − cos 5°) ≈ 0.4 % of ρ inside its keep-out radius."""


_NO_RETURNS = (
    "blind scan: no beam returned anything (every beam is +inf), which a covered, "
    "dirty or dead sensor also reports; on_no_returns='blind'"
)


class _Seen:
    """What one remembered scan saw: its points in its robot frame and odometry pose, and
    how far each beam saw free (its obstacle range, ``range_max`` for a free beam, 0 for an
    unusable one), for ``memory``."""

    __slots__ = ("extent", "first", "increment", "n_beams", "pose", "sensor", "time", "world")

    def __init__(
        self,
        time: float,
        pose: tuple[float, float, float],
        sensor: tuple[float, float, float],
        points: FloatArray,
        scan: LaserScan,
    ) -> None:
        self.time = time
        self.pose = pose
        self.sensor = sensor
        x, y, theta = pose
        cos, sin = math.cos(theta), math.sin(theta)
        self.world = np.column_stack(
            (
                x + cos * points[:, 0] - sin * points[:, 1],
                y + sin * points[:, 0] + cos * points[:, 1],
            )
        )
        self.extent = np.where(
            scan.valid_mask,
            scan.obstacle_ranges,
            np.where(scan.free_mask, scan.range_max, 0.0),
        )
        self.first = scan.angle_min
        self.increment = scan.angle_increment
        self.n_beams = scan.n_beams

    def points_in(self, pose: tuple[float, float, float]) -> FloatArray:
        """Its points in the robot frame of ``pose``: R(−θ)(m − s)."""
        x, y, theta = pose
        cos, sin = math.cos(theta), math.sin(theta)
        dx, dy = self.world[:, 0] - x, self.world[:, 1] - y
        return np.column_stack((cos * dx + sin * dy, -sin * dx + cos * dy))

    def sees_free(self, world: FloatArray) -> BoolArray:
        """Whether each world point lay inside a beam this scan saw free (short of its hit)."""
        x, y, theta = self.pose
        sx, sy, yaw = self.sensor
        cos, sin = math.cos(theta), math.sin(theta)
        dx, dy = world[..., 0] - x, world[..., 1] - y
        bx, by = cos * dx + sin * dy - sx, -sin * dx + cos * dy - sy  # robot frame, from sensor
        angle = np.arctan2(by, bx) - yaw - self.first
        index = np.rint(np.remainder(angle, 2.0 * math.pi) / self.increment).astype(np.intp)
        inside = index < self.n_beams
        index = np.where(inside, index, 0)
        result: BoolArray = inside & (np.hypot(bx, by) < self.extent[index] - MEMORY_STEP)
        return result


def _push(
    virtual: FloatArray,
    coverage: _Coverage,
    kept: list[_Seen],
    pose: tuple[float, float, float],
) -> FloatArray:
    """Virtual points moved out along their rays (from the sensor) to the last step that an
    older scan saw free; a point whose first step no older scan saw free stays."""
    ox, oy = coverage.origin
    dx, dy = virtual[:, 0] - ox, virtual[:, 1] - oy
    start = np.hypot(dx, dy)
    ux, uy = dx / start, dy / start
    steps = np.arange(0.0, max(coverage.range_max - float(start.min()), 0.0), MEMORY_STEP)
    if not steps.shape[0]:  # every point already at range_max: nothing seen beyond it
        return virtual
    reach = start[:, None] + steps[None, :]  # (J, S) ranges along each ray
    reach = np.minimum(reach, coverage.range_max)
    local = np.stack((ox + reach * ux[:, None], oy + reach * uy[:, None]), axis=-1)
    x, y, theta = pose
    cos, sin = math.cos(theta), math.sin(theta)
    world = np.stack(
        (
            x + cos * local[..., 0] - sin * local[..., 1],
            y + sin * local[..., 0] + cos * local[..., 1],
        ),
        axis=-1,
    )
    free = np.zeros(reach.shape, dtype=bool)
    for entry in kept:
        free |= entry.sees_free(world)
    # The run of free steps from the start: the first step not seen free ends it.
    blocked = ~free
    first_blocked = np.where(blocked.any(axis=1), blocked.argmax(axis=1), steps.shape[0])
    last_free = np.maximum(first_blocked - 1, 0)
    moved = np.where(first_blocked > 0, reach[np.arange(reach.shape[0]), last_free], start)
    return np.column_stack((ox + moved * ux, oy + moved * uy))


def _power_alpha(alpha: Power, h: float) -> float:
    """α(h) = γ h^p (min with κ h below 0) by p − 1 products, as ``_alpha_values`` and the
    compiled step (``h ** p`` can differ from them in the last bit)."""
    value = h
    for _ in range(alpha.p - 1):
        value *= h
    value = alpha.gamma * value
    if h < 0.0 and alpha.recovery * h < value:
        return alpha.recovery * h
    return value


def _sampled_floor(
    alpha: float, h: float, norm: float, latency: float, period: float, speed_bound: float,
    turn_bound: float,
) -> tuple[float, float]:  # fmt: skip
    """min(α, (h − τS)/T) − ½T M⁻ − τ M× of a static point at h with ‖q‖ = ``norm`` (the
    sampled row of :meth:`LidarSafetyFilter._sampled_alphas`, S, M⁻, M× at ρ = ‖q‖ + ΘV), and
    the sum of its terms' magnitudes: ``lidar_jit.sampled_rhs``, operation by operation. With
    α = α(h), h = min h_i and ``norm`` = √(h + ε' + d²) it bounds every kept row's right-hand
    side from below."""
    V = speed_bound
    rho = norm + (period + latency) * V
    turn = rho * turn_bound
    speed = 2.0 * rho * V
    curvature = 0.5 * turn * turn if turn <= 2.0 * V else 2.0 * V * (turn - V)
    drift = 2.0 * V * V + 2.0 * turn * V
    reach = h - latency * speed if latency else h
    reach /= period
    low = alpha if (alpha <= reach or math.isnan(alpha)) else reach
    held = 0.5 * period * curvature
    value = low - held
    late = 0.0
    if latency:
        late = latency * drift
        value -= late
    return value, abs(low) + held + late


def _coverage_of(scan: LaserScan, pose: tuple[float, float, float]) -> _Coverage:
    """The :class:`_Coverage` of ``scan`` with the sensor at ``pose`` in the robot frame."""
    return _Coverage(scan, pose[2], (pose[0], pose[1]))


class _Coverage:
    """Which directions one scan covers, for the blindness rule of
    :meth:`LidarSafetyFilter.filter`.

    A healthy scan whose beams span the whole circle covers every direction (``full``) and
    costs nothing per call; otherwise the robot-frame angles of the usable beams are kept.
    """

    __slots__ = (
        "_virtual",
        "angles",
        "first",
        "full",
        "increment",
        "n_beams",
        "n_usable",
        "no_returns",
        "origin",
        "range_max",
        "turn",
    )

    def __init__(
        self, scan: LaserScan, yaw: float, origin: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        self.n_beams = scan.n_beams
        self.n_usable = scan.n_usable
        self.increment = scan.angle_increment
        self.full = (
            self.n_usable == self.n_beams
            and self.n_beams * self.increment >= 2.0 * math.pi - _TURN_TOLERANCE
        )
        self.angles: FloatArray | None = None
        self._virtual: dict[tuple[float, float], FloatArray] = {}
        # For the virtual points: the first beam's direction, whether the beams tile a turn,
        # the sensor's position in the robot frame and its range.
        self.no_returns = scan.n_free == scan.n_beams  # every beam +inf: no return at all
        self.first = scan.angle_min + yaw
        self.turn = self.n_beams * self.increment >= 2.0 * math.pi - _TURN_TOLERANCE
        self.origin = origin
        self.range_max = scan.range_max
        if not self.full:
            self.angles = scan.angles()[scan.usable_mask] + yaw

    def virtual_points(self, footprint: float, width: float) -> FloatArray:
        """(J, 2) virtual points [m] of the unseen directions (robot frame at scan time, about
        the sensor), one per increment (at most 1°) across every gap between usable beams
        wider than 1.5 increments: at ``footprint`` (d − l) where the gap leaves the field of
        view, else at max(footprint, ``width`` / w) for a run of angular width w, capped at
        ``range_max``. Cached per scan."""
        key = (footprint, width)
        found = self._virtual.get(key)
        if found is not None:
            return found
        assert self.angles is not None
        if not self.angles.shape[0]:
            starts, widths, inside = np.array([0.0]), np.array([2.0 * math.pi]), np.array([False])
        else:
            order = np.argsort(np.remainder(self.angles - self.first, 2.0 * math.pi))
            ordered = self.angles[order]
            following = np.append(ordered[1:], ordered[0] + 2.0 * math.pi)
            gap = np.remainder(following - ordered, 2.0 * math.pi)
            gap[gap == 0.0] = 2.0 * math.pi if ordered.shape[0] == 1 else 0.0
            wide = gap > 1.5 * self.increment
            # The last usable beam to the first wraps through the directions outside the
            # field of view when the scan is less than a turn.
            inside = np.ones(ordered.shape[0], dtype=bool)
            inside[-1] = self.turn
            starts, widths, inside = ordered[wide], gap[wide], inside[wide]
        blocks = []
        step = min(self.increment, math.radians(1.0))
        for start, span, within in zip(
            starts.tolist(), widths.tolist(), inside.tolist(), strict=True
        ):
            count = max(math.ceil(span / step) - 1, 1)
            angles = start + span * np.arange(1, count + 1) / (count + 1)
            reach = max(footprint, width / span) if within else footprint
            reach = min(reach, self.range_max)
            blocks.append(
                np.column_stack(
                    (
                        self.origin[0] + reach * np.cos(angles),
                        self.origin[1] + reach * np.sin(angles),
                    )
                )
            )
        points = np.concatenate(blocks) if blocks else np.zeros((0, 2))
        self._virtual[key] = points
        return points

    def set_virtual_points(self, footprint: float, width: float, points: FloatArray) -> None:
        """Replace the cached virtual points (memory pushed them out)."""
        self._virtual[(footprint, width)] = points

    def unseen(self, points: FloatArray) -> BoolArray:
        """Whether each robot-frame point lies in a direction (from the sensor) that no usable
        beam covers within 0.75 increments."""
        if self.full:
            return np.zeros(points.shape[0], dtype=bool)
        assert self.angles is not None
        if not self.angles.shape[0]:
            return np.ones(points.shape[0], dtype=bool)
        ordered = np.sort(np.remainder(self.angles, 2.0 * math.pi))
        query = np.remainder(
            np.arctan2(points[:, 1] - self.origin[1], points[:, 0] - self.origin[0]), 2.0 * math.pi
        )
        where = np.searchsorted(ordered, query)
        after = ordered[np.minimum(where, ordered.shape[0] - 1)]
        before = ordered[where - 1]  # index −1 wraps to the last beam
        gap_after = np.remainder(after - query, 2.0 * math.pi)
        gap_before = np.remainder(query - before, 2.0 * math.pi)
        result: BoolArray = np.minimum(gap_after, gap_before) > 0.75 * self.increment
        return result

    def fraction(self, heading: float | None, half_width: float) -> float:
        """Covered share of the sector |angle − heading| ≤ half_width (the whole circle when
        ``heading`` is None): usable beams over the beams that would tile the sector."""
        if self.full:
            return 1.0
        assert self.angles is not None
        if heading is None:
            return min(1.0, self.n_usable * self.increment / (2.0 * math.pi))
        offset = self.angles - (heading - math.pi)
        np.remainder(offset, 2.0 * math.pi, out=offset)
        offset -= math.pi
        np.abs(offset, out=offset)
        covered = int(np.count_nonzero(offset <= half_width))
        return min(1.0, covered * self.increment / (2.0 * half_width))

    def blind_overall(self, lidar: LidarSafetyFilter) -> str:
        """Why the scan is blind in its own field of view ("" when it is not): fewer than
        ``min_usable_fraction`` of its beams are usable, or no beam returned anything and
        ``on_no_returns="blind"``. Such a scan's h is unknown."""
        lidar._note_no_returns(self)
        if self.no_returns and lidar.on_no_returns == "blind":
            return _NO_RETURNS
        if self.n_usable >= lidar.min_usable_fraction * self.n_beams and self.n_usable:
            return ""
        return (
            f"blind scan: {self.n_usable} of {self.n_beams} beams usable, expected at least "
            f"{lidar.min_usable_fraction:.0%}"
        )

    def blind(self, lidar: LidarSafetyFilter, v: float, omega: float, rotation: float) -> str:
        """Why the scan is blind for the motion (v, ω), in words ("" when it is not).

        Args:
            lidar: the filter (its l, ``blind_sector`` and ``min_usable_fraction``).
            v, omega: the nominal input; the travel direction is that of ṗ = (v, l ω).
            rotation: θ_τk − θ, the rotation from the scan's frame to the current one.
        """
        if self.no_returns:
            lidar._note_no_returns(self)
            if lidar.on_no_returns == "blind":
                return _NO_RETURNS
        if self.full:
            return ""
        vy = lidar.nid_offset * omega
        heading = None if v == 0.0 and vy == 0.0 else math.atan2(vy, v) - rotation
        share = self.fraction(heading, lidar.blind_sector)
        if share >= lidar.min_usable_fraction:
            return ""
        where = (
            "around the robot"
            if heading is None
            else f"within ±{math.degrees(lidar.blind_sector):.0f}° of the direction of travel"
        )
        return (
            f"blind scan: {self.n_usable} of {self.n_beams} beams usable, covering "
            f"{share:.0%} of the directions {where}, expected at least "
            f"{lidar.min_usable_fraction:.0%}"
        )
