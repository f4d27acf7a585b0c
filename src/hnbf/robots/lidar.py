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

The hot path is vectorised over beams (no Python loop over them) and hands QP (14) to the
pipeline's planar stage (:func:`~hnbf.core.filtering.planar.solve_rows`), an exact closed-form
active-set method for two inputs (:func:`~hnbf.backends.planar.solve_planar`): the
Goldfarb–Idnani dual method specialised to the plane, where every working set has at most two
rows and each step picks the minimum-norm KKT point of a ≤ 3-row subproblem in closed form.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import replace
from time import perf_counter as _perf_counter
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_positive, as_scalar
from hnbf.core.barriers import ActiveSet
from hnbf.core.class_k import (
    DEFAULT_RECOVERY,
    ClassKFunction,
    as_class_k,
    cubic,
    vectorises,
)
from hnbf.core.filtering import policy
from hnbf.core.filtering.relaxation import InfeasiblePolicy
from hnbf.core.filtering.result import FilterResult, Status
from hnbf.core.filtering.solve import PLANAR, installed
from hnbf.core.hybrid import HybridBarrier, Jump
from hnbf.core.sampled import SampledData, sampled_data
from hnbf.core.synthesis import backend_name, input_bounds_arrays, weight_matrix
from hnbf.errors import (
    InvalidParameterError,
    SensorError,
    SensorWarning,
    SwitchingError,
)
from hnbf.robots import lidar_map, lidar_solve, lidar_store
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar_compiled import (
    compiled_filter,
    compiled_fresh_scan,
    compiled_kernels,
    compiled_moved,
    compiled_points,
    compiled_scan,
    moved_result,
    with_bounds,
)
from hnbf.robots.lidar_coverage import DEFAULT_BLIND_SECTOR as DEFAULT_BLIND_SECTOR
from hnbf.robots.lidar_coverage import DEFAULT_MIN_OBSTACLE_WIDTH as DEFAULT_MIN_OBSTACLE_WIDTH
from hnbf.robots.lidar_coverage import DEFAULT_MIN_USABLE_FRACTION as DEFAULT_MIN_USABLE_FRACTION
from hnbf.robots.lidar_coverage import DEFAULT_UNSEEN_GAIN as DEFAULT_UNSEEN_GAIN
from hnbf.robots.lidar_coverage import NoReturnsPolicy as NoReturnsPolicy
from hnbf.robots.lidar_coverage import UnseenPolicy as UnseenPolicy
from hnbf.robots.lidar_coverage import (
    _Coverage,
    seen_only,
    unseen_limits,
)
from hnbf.robots.lidar_coverage import _coverage_of as _coverage_of
from hnbf.robots.lidar_coverage import unseen_policy as unseen_policy
from hnbf.robots.lidar_deferred import DeferredScan
from hnbf.robots.lidar_inputs import (
    MAX_COORDINATE,
    _length,
    _nominal,
    _pose,
    _sensor_pose,
)
from hnbf.robots.lidar_inputs import _as_points as _as_points
from hnbf.robots.lidar_inputs import _velocities as _velocities
from hnbf.robots.lidar_memory import DEFAULT_MEMORY as DEFAULT_MEMORY
from hnbf.robots.lidar_memory import MEMORY_STEP as MEMORY_STEP
from hnbf.robots.lidar_memory import remember_scan
from hnbf.robots.lidar_moving import fastest_point, filter_moving, moving_derivatives, solve_moving
from hnbf.robots.lidar_rows import (
    _NO_POSE,
    _Frame,
    _LocalRows,
    _no_rows,
    _readonly,
    active_set,
    moved_rows,
    point_rows,
    scan_rows,
)
from hnbf.robots.lidar_rows import BoolArray as BoolArray
from hnbf.robots.lidar_sampled import (
    call_timing,
    decay,
    scan_age,
)
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

if TYPE_CHECKING:
    from collections.abc import Sequence

    from qpsolvers import Problem

    from hnbf.robots.batch import BatchFilterResult, ScanGeometry
    from hnbf.robots.lidar_memory import _Seen

__all__ = ["MAX_COORDINATE", "PLANAR_BACKEND", "TURTLEBOT3_INPUT_BOUNDS", "LidarSafetyFilter"]

# The names of the filter's concepts that callers import from here are re-exported above
# (`import ... as ...`): batch, the fleet filter and the node use them.

PLANAR_BACKEND = PLANAR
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

Backend = Literal["auto", "dense", "planar"] | str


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
            the joined rows go to the planar stage (with the map row's own ‖q_map‖, not
            √(h_map + d²)), or with moving points to the exact dense method. With
            ``control_period`` the map row is a sampled row too, from the grid's curvature
            bound over the disk the NID point can reach within the horizon
            (:mod:`hnbf.robots.lidar_map`; a grid with ``unknown="occupied"``, or a
            :class:`~hnbf.SmoothBarrier` with ``hessian_bound``).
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
        self._nid_point = _readonly(np.array((l, 0.0)))  # l e1, the NID point in the robot frame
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
        # The fused scan step's (pose given, pose, frame, Δ) of its last tuple pose, its
        # (latency, reach) at age 0 (_fresh_step) and the direction tables of the last scan
        # geometry (_beam_tables).
        self._fresh_pose: tuple[Any, tuple[float, float, float], Any, float] | None = None
        self._fresh_timing: tuple[float, float] | None = None
        self._fresh_geometry: tuple[int, float, float, float, tuple[Any, Any]] | None = None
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
        self._kernels, self._kernel_parameters, self._kernel_bounds = compiled_kernels(self)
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
        # A scan stored by filter_and_defer whose _stored and _stored_coverage are made on
        # the first read (_settle), or None.
        self._deferred: DeferredScan | None = None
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
        if getattr(self, "_kernels", None) is not None:  # the compiled steps' bounds too
            self._kernel_parameters, self._kernel_bounds = with_bounds(
                self, self._kernel_parameters
            )

    def _unseen_limits(
        self, coverage: _Coverage | None, frame: tuple[float, float, float, float] | None
    ) -> tuple[float, float] | None:
        """The bounds (v_lo ≤ 0 ≤ v_hi) [m/s] the unseen directions put on v, or None
        (:func:`hnbf.robots.lidar_coverage.unseen_limits`; the batch and the fleet filter ask
        the filter)."""
        return unseen_limits(self, coverage, frame)

    # ------------------------------------------------------------------ properties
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

    @property
    def static_map(self) -> object | None:
        """The static map leaf (the ``static_map`` argument), or None."""
        return None if self._static_map is None else self._static_map.barrier

    def set_static_map(self, static_map: object | None) -> None:
        """Install a static map (a new map message), or remove it with None: as the
        constructor's ``static_map``; the stored scans and the hybrid barrier are kept.

        Raises:
            InvalidParameterError: for a leaf that is not a smooth 2-D one in m², or with
                ``control_period`` one without a curvature bound
                (:class:`~hnbf.robots.lidar_map.StaticMap`).
        """
        if static_map is None:
            self._static_map = None
            return
        self._static_map = lidar_map.StaticMap(static_map, self._l, self.timing, self._motion)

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
            rows 2 q_iᵀ L⁻¹ of this call (formed when first read, from a copy of a writable
            points array that the caller may fill again). With no points at all the status is
            ``"unconstrained"`` and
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
        if (
            type(scan_or_points) is np.ndarray
            and velocities is None
            and map_pose is None
            and self._static_map is None
            and self.timing is None
        ):  # the common step: points, a static world, no map and continuous rows
            if self._kernels is None:  # NumPy: the points' rows straight to the pipeline
                v, omega = _nominal(u_nom)
                points = _as_points(scan_or_points, "scan_or_points", bounded=False)
                return self._solve(point_rows(self, points, "scan_or_points"), v, omega)
            result = compiled_filter(self, scan_or_points, u_nom)  # in one compiled call
            if result is not None:  # or None: the whole pipeline below
                return result
        v, omega = _nominal(u_nom)
        if self._static_map is not None or map_pose is not None:
            missing = self._locate(map_pose)
            if missing:
                return self._degraded("blind", missing, None, v, omega)
        if self.timing is not None:
            self._age, self._fastest = scan_age(self, scan_or_points, time), 0.0
        if velocities is not None:
            moving = filter_moving(self, scan_or_points, velocities, v, omega)
            if moving is not None:
                return moving
        if isinstance(scan_or_points, LaserScan):
            scan = scan_or_points
            pose = self._effective_pose(scan)
            if scan._classes is None:  # new: classified and filtered in one call, or classified
                result = compiled_fresh_scan(self, scan, pose, v, omega)
                if result is not None:
                    return result
            coverage = _Coverage(scan, pose[2], (pose[0], pose[1]))
            reason = coverage.blind(self, v, omega, 0.0)
            if reason:
                return self._degraded("blind", reason, scan_rows(self, scan), v, omega)
            limits = unseen_limits(self, coverage, None)
            if limits is not None:
                return seen_only(self, limits, v, lambda: self._scan_step(scan, pose, v, omega))
            return self._scan_step(scan, pose, v, omega)
        points = _as_points(scan_or_points, "scan_or_points", bounded=False)
        if self._kernels is not None and points.shape[0]:
            result = compiled_points(self, points, v, omega)
            if result is not None:
                return result
        return self._solve(point_rows(self, points, "scan_or_points"), v, omega)

    def _scan_step(
        self, scan: LaserScan, pose: tuple[float, float, float], v: float, omega: float
    ) -> FilterResult:
        """QP (14) on a scan's rows (:func:`scan_rows`, the sensor at ``pose``), compiled when
        the kernels decide it: the scan's beams (:func:`compiled_scan`) for a sensor on the
        axle, its robot-frame points (:func:`compiled_points`) for one mounted elsewhere."""
        if self._kernels is not None and scan.n_valid:
            result = (
                compiled_scan(self, scan, v, omega)
                if pose == _NO_POSE
                else compiled_points(self, self._scan_points(scan), v, omega, None)
            )
            if result is not None:
                return result
        return self._solve(scan_rows(self, scan), v, omega)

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
        ∂h_i/∂t of moving points' rows, see :func:`~hnbf.robots.lidar_moving.solve_moving`)."""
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
                else solve_moving(self, rows, time_derivatives, v, omega)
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
        h^k(x(τ_k)) ≥ 0 is checked at the odometry pose, at once (from the robot-frame points;
        the mode's barrier itself is built when the hybrid barrier's mode is first read).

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
        jump = self._update_scan(scan, odometry_pose, time, warn, remember, velocities)
        assert jump is not None  # recorded
        return jump

    # ------------------------------------------------------------------ the stored scan
    # A new scan kept as the hybrid barrier's mode switched at τ_k, its rows, jump value and
    # coverage: hnbf.robots.lidar_store, bound here as the filter's methods.
    _update_scan = lidar_store.store_scan
    _keep = lidar_store.keep_scan
    _defer = lidar_store.defer_scan
    _settle = lidar_store.settle
    _check_switch = lidar_store.check_switch
    _switch_time = lidar_store.switch_time
    _takes_fresh = lidar_store.takes_fresh
    _beam_tables = lidar_store.beam_tables
    _compiled_rows = lidar_store.compiled_rows
    _fresh_store = lidar_store.fresh_store
    _jump_value = lidar_store.jump_value
    _mode_builder = lidar_store.mode_builder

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
        if self._deferred is not None:
            self._settle()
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
            now = time if type(time) is float and time - time == 0.0 else as_scalar(time, "time")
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
        return self._filter_frame(self._frame(odometry_pose), v, omega, time)

    def update_and_filter(
        self,
        scan: LaserScan | ArrayLike,
        odometry_pose: ArrayLike,
        u_nom: ArrayLike,
        time: float | None = None,
        *,
        warn: bool = True,
        remember: bool = True,
        velocities: ArrayLike | None = None,
        map_pose: ArrayLike | None = None,
    ) -> tuple[Jump, FilterResult]:
        """Store a scan and filter ``u_nom`` at once, at the pose and time it was taken.

        The step of a controller that runs when a scan arrives: the same jump and result as
        ``update_scan(scan, odometry_pose, time, warn=..., remember=..., velocities=...)``
        followed by ``filter_at(odometry_pose, u_nom, time=τ_k, map_pose=map_pose)`` (τ_k the
        stored scan's time, or None without one), bit for bit, without the second call's
        checks of a pose and a time that are the stored scan's own (Δ = 0, the scan's age 0),
        and for a scan not classified yet in one compiled call (numba). For a later
        control step at another pose, call :meth:`filter_at`.

        Args:
            scan: as :meth:`update_scan`: a :class:`~hnbf.LaserScan` or (N, 2) points [m].
            odometry_pose: (x [m], y [m], θ [rad]) when the scan was taken, and now.
            u_nom: nominal input (v [m/s], ω [rad/s]).
            time: the scan time τ_k [s], as :meth:`update_scan`.
            warn: as :meth:`update_scan`.
            remember: as :meth:`update_scan`.
            velocities: as :meth:`update_scan`.
            map_pose: as :meth:`filter_at`, with a ``static_map``.

        Returns:
            The recorded :class:`~hnbf.Jump` and the :class:`~hnbf.FilterResult`.

        Raises:
            SwitchingError, DimensionError, InvalidParameterError, SensorError: as
                :meth:`update_scan` and :meth:`filter_at`; a bad ``u_nom`` before anything is
                stored.
        """
        jump, result = self._update_and_filter(
            scan, odometry_pose, u_nom, time, warn=warn, remember=remember,
            velocities=velocities, map_pose=map_pose, record=True,
        )  # fmt: skip
        assert jump is not None  # recorded
        return jump, result

    def _update_and_filter(
        self,
        scan: LaserScan | ArrayLike,
        odometry_pose: ArrayLike,
        u_nom: ArrayLike,
        time: float | None,
        *,
        warn: bool,
        remember: bool,
        velocities: ArrayLike | None,
        map_pose: ArrayLike | None,
        record: bool,
    ) -> tuple[Jump | None, FilterResult]:
        """:meth:`update_and_filter`; without ``record`` (a caller that drops the jump, the
        node) a scan stored in one compiled call may leave its switch waiting in the hybrid
        barrier until it is read (:meth:`_keep`), and its jump is None."""
        v, omega = _nominal(u_nom)
        if (
            type(scan) is LaserScan
            and map_pose is None
            and self._static_map is None
            and self._takes_fresh(scan, velocities)
        ):
            fused = self._fresh_step(scan, odometry_pose, time, v, omega, warn, remember, record)
            if fused is not None:
                return fused
        jump = self._update_scan(scan, odometry_pose, time, warn, remember, velocities, record)
        if self._static_map is not None or map_pose is not None:  # the map's pose: filter_at
            return jump, self.filter_at(
                odometry_pose, (v, omega), time=self._stored_time, map_pose=map_pose
            )
        self._age = self._fastest = 0.0
        stored = self._stored
        assert stored is not None
        return jump, self._filter_frame(self._frame(stored[4]), v, omega, self._stored_time)

    def _fresh_step(
        self,
        laser: LaserScan,
        odometry_pose: ArrayLike,
        time: float | None,
        v: float,
        omega: float,
        warn: bool,
        remember: bool,
        record: bool = True,
    ) -> tuple[Jump | None, FilterResult] | None:
        """:meth:`update_and_filter` of a scan not classified yet, in one compiled call
        (:func:`~hnbf.robots.lidar_jit.fresh_moved_step`): classified, stored as
        :meth:`update_scan` stores it and filtered at its own pose as :meth:`filter_at`
        filters it, bit for bit; None, with nothing stored, when its beams are not all in
        range or +inf without a ``valid=`` mask (the scan keeps that pass's classification, and
        the caller runs the two steps). With
        ``remember`` and memory, remembered points that join the scan's own (a scan that does
        not see every direction) are stored with them, and filtered as :meth:`filter_at`
        does. The result's ``solve_time`` is the compiled call's, the scan's classification
        and store included."""
        kernels = self._kernels
        assert kernels is not None
        # The scan's fields are read directly (its properties, without their calls).
        mount = laser._sensor_pose if self.sensor_pose is None else self._effective_pose(laser)
        at = self._fresh_pose
        if at is not None and odometry_pose is at[0]:  # the same tuple again (the node's origin)
            _, pose, frame, delta = at
        else:
            pose = _pose(odometry_pose)
            frame, delta = _frame_between(pose, pose)
            given: Any = odometry_pose
            if type(given) is tuple and all(type(c) is float for c in given):
                # Immutable all through: the same object is the same pose.
                self._fresh_pose = (odometry_pose, pose, frame, delta)
        scan_time = laser._time
        tau = self._switch_time(time, scan_time)
        self._age = self._fastest = 0.0  # filter_at's: the robot is where the scan was taken
        timing = self._fresh_timing
        if timing is None:  # (latency, reach) at age 0 and no point speed: the filter's own
            timing = self._fresh_timing = call_timing(self)
        latency, reach = timing
        ranges = laser._ranges
        n = ranges.shape[0]
        masks, z, stored = _empty((2, n), _BOOL), _empty((n, 2)), _empty((3, n))
        g_all, kept, command = _empty(n), _empty(n, _INDEX), _empty(2)
        cos, sin = self._beam_tables(laser, mount[2])
        start = _clock()
        n_in, n_positive_inf, smallest, state, h_min, count, residual = kernels[7](
            ranges, laser._range_min, laser._in_range_limit(), masks, cos, sin, mount[0],
            mount[1], z, stored, frame, v, omega, latency, reach, self._kernel_parameters,
            self._kernel_bounds, g_all, kept, command,
        )  # fmt: skip
        elapsed = _clock() - start
        if not laser._adopt_masks(masks, n_in, n_positive_inf):
            return None
        stored.setflags(write=False)  # its rows inherit it (half the cost of flags.writeable)
        zx, zy, norm2 = stored[0, :n_in], stored[1, :n_in], stored[2, :n_in]
        coverage = _Coverage(laser, mount[2], (mount[0], mount[1]))
        points = z[:n_in]
        if remember and self.memory is not None:
            self._check_switch(tau)  # a scan the switch refuses is not remembered either
            own = points
            points = remember_scan(self, laser, own, coverage, pose, tau)
            if points is not own:  # remembered points joined: the rows of all (never full)
                points, stored, smallest = self._compiled_rows(points)
                zx, zy, norm2 = stored[0], stored[1], stored[2]
        # Every beam is usable here: a scan that returned something is never blind.
        blind = coverage.blind_overall(self) if coverage.no_returns else ""
        value = None if blind else smallest - self._d2
        timed = time is not None or scan_time is not None
        jump = self._keep(
            (points, zx, zy, norm2, pose), tau, timed, value, blind, coverage, None, warn, record
        )
        result = None
        if coverage.full and not coverage.no_returns and n_in:
            outcome = (state, h_min, count, residual)
            result = moved_result(
                self, zx, zy, frame, outcome, g_all[:n_in], kept, command, v, omega, elapsed
            )
        if result is None:  # filter_at's whole step on what is stored now
            result = self._filter_frame(
                (points, zx, zy, norm2, frame, delta), v, omega, tau if timed else None
            )
        return jump, result

    def _filter_frame(
        self, frame: _Frame, v: float, omega: float, time: float | None
    ) -> FilterResult:
        """:meth:`filter_at`'s step once its pose and time are checked: the stored scan's
        rows at ``frame`` (eq. (15)), its coverage, and QP (14) on them."""
        coverage = self._stored_coverage
        # The stored scan, rotated into the current frame by Δ, must still see the travel; a
        # scan that sees every direction and returned something is never blind and leaves
        # nothing unseen (blind and unseen_limits, without their calls).
        if coverage is None or (coverage.full and not coverage.no_returns):
            reason, limits = "", None
        else:
            reason = coverage.blind(self, v, omega, frame[5])
            limits = unseen_limits(self, coverage, frame[4])
        static = self._stored_velocities is None
        compiled = not reason and static and self._kernels is not None and frame[0].shape[0]
        if compiled and limits is None:
            result = compiled_moved(self, frame, v, omega)
            if result is not None:
                return result
        if compiled and limits is not None:
            return seen_only(self, limits, v, lambda: self._moved_step(frame, v, omega))
        rows, derivatives = self._current_rows(frame, time)
        if reason:
            return self._degraded("blind", reason, rows, v, omega, derivatives)
        if derivatives is not None:
            moving = derivatives
            if limits is not None:
                return seen_only(
                    self, limits, v, lambda: solve_moving(self, rows, moving, v, omega)
                )
            return solve_moving(self, rows, derivatives, v, omega)
        if limits is not None:
            return seen_only(self, limits, v, lambda: self._solve(rows, v, omega))
        return self._solve(rows, v, omega)

    def _moved_step(self, frame: _Frame, v: float, omega: float) -> FilterResult:
        """QP (14) on the stored scan's rows at ``frame`` (eq. (15)), compiled
        (:func:`compiled_moved`) when the kernel decides it, else :func:`moved_rows`'."""
        result = compiled_moved(self, frame, v, omega)
        return self._solve(moved_rows(self, frame), v, omega) if result is None else result

    def _current_rows(
        self, frame: _Frame, time: float | None
    ) -> tuple[_LocalRows, FloatArray | None]:
        """The stored scan's rows at the current pose (eq. (15)) and, for a scan stored with
        velocities, their ∂h_i/∂t (else None).

        Moving points: z_i(t) = z_i + v_i (t − τ_k) in the frame of τ_k, then eq. (15); in the
        current frame the velocity is R(Δ) v_i with Δ = θ_τk − θ, so ∂h_i/∂t = −2 q_iᵀ R(Δ) v_i.
        """
        if self._stored_velocities is None:
            return moved_rows(self, frame), None
        assert time is not None
        assert self._stored_time is not None
        _, zx, zy, _, (cos_d, sin_d, bx, by), _ = frame
        vx, vy = self._stored_velocities
        age = as_scalar(time, "time") - self._stored_time
        x = zx + vx * age - bx
        y = zy + vy * age - by
        points = np.column_stack((cos_d * x - sin_d * y, sin_d * x + cos_d * y))
        speeds = np.column_stack((cos_d * vx - sin_d * vy, sin_d * vx + cos_d * vy))
        self._fastest = fastest_point(self, speeds)
        rows = point_rows(self, points)
        return rows, moving_derivatives(self, rows, speeds)

    def _frame(self, odometry_pose: ArrayLike) -> _Frame:
        """The stored (z, z_x, z_y, ‖z‖²), (cos Δ, sin Δ, b_x, b_y) and Δ of eq. (15).

        Δ = θ_τk − θ and b = R(−θ_τk)(s − s_τk), so that R(−θ)(m_i − s) = R(Δ)(z_i − b).
        """
        if self._deferred is not None:
            self._settle()
        if self._stored is None:
            raise SwitchingError(
                "filter_at: no scan stored yet, expected update_scan(scan, odometry_pose) first"
            )
        stacked, zx, zy, norm2, scan_pose = self._stored
        frame, delta = _frame_between(scan_pose, _pose(odometry_pose))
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
        return active_set(self, rows), A, -decay(self, rows)

    def build(self, scan_or_points: LaserScan | ArrayLike, u_nom: ArrayLike) -> Problem:
        """Build QP (14) as a ``qpsolvers.Problem`` without solving it.

        Returns:
            P = 2GᵀG, q = −P u_nom, G = −A, h = −b (see :meth:`rows`) and the input bounds.
        """
        v, omega = _nominal(u_nom)
        rows = self._rows_of(scan_or_points)
        return self._problem(rows, decay(self, rows), v, omega)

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
    def _rows_of(self, scan_or_points: LaserScan | ArrayLike) -> _LocalRows:
        self._age = self._fastest = 0.0  # a fresh scan, static points (rows and build)
        if isinstance(scan_or_points, LaserScan):
            return scan_rows(self, scan_or_points)
        return point_rows(self, _as_points(scan_or_points, "scan_or_points"))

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

    # ------------------------------------------------------------------ QP (14)
    # The QP on the almost-active rows, the static map's row joined when it is almost active:
    # hnbf.robots.lidar_solve, bound here as the filter's methods.
    _alpha_values = lidar_solve.alpha_values
    _qp = lidar_solve.safety_qp
    _solve = lidar_solve.solve
    _map_value = lidar_solve.map_value
    _with_map = lidar_solve.solve_with_map
    _nominal_result = lidar_solve.nominal_result
    _direct = lidar_solve.direct
    _direct_for = lidar_solve.direct_for
    _certified = lidar_solve.certified
    _planar = lidar_solve.planar_stage

    # ------------------------------------------------------------------ static map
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
def _frame_between(
    scan_pose: tuple[float, float, float], pose: tuple[float, float, float]
) -> tuple[tuple[float, float, float, float], float]:
    """(cos Δ, sin Δ, b_x, b_y) and Δ [rad] of eq. (15) from the pose a scan was taken at,
    (x_τk [m], y_τk [m], θ_τk [rad]), to the current ``pose``: Δ = θ_τk − θ and
    b = R(−θ_τk)(s − s_τk)."""
    x_k, y_k, theta_k = scan_pose
    x, y, theta = pose
    delta = theta_k - theta
    cos_k, sin_k = math.cos(theta_k), math.sin(theta_k)
    dx, dy = x - x_k, y - y_k
    frame = (
        math.cos(delta),
        math.sin(delta),
        cos_k * dx + sin_k * dy,
        -sin_k * dx + cos_k * dy,
    )
    return frame, delta


_clock = _perf_counter
_empty = np.empty
_BOOL = np.dtype(np.bool_)
_INDEX = np.dtype(np.int64)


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
