"""Multi-robot collision avoidance with hybrid nonsmooth barrier functions.

N robots, unicycles with the near-identity point p_i = s_i + l R(θ_i) e1 (Sec. IV-A) or single
integrators with p_i their position, keep apart and clear of their own obstacles:

* **pairs**: h_ij = ‖p_i − p_j‖² − d_ij², with ḣ_ij = 2 (p_i − p_j)ᵀ(ṗ_i − ṗ_j) and
  ṗ_i = R(θ_i) L⁻¹ u_i (unicycle, L⁻¹u = (v, l ω)) or ṗ_i = u_i. In robot i's frame,
  2 (p_i − p_j)ᵀ ṗ_i = 2 q_ijᵀ L⁻¹ u_i with q_ij = R(−θ_i)(p_i − p_j): the row of an obstacle
  point at p_j (:mod:`hnbf.robots.lidar`).
* **obstacles**: robot i's own robot-frame points or LaserScan, rows 2 q_kᵀ L⁻¹ u_i ≥ −α(h_k)
  exactly as :class:`~hnbf.LidarSafetyFilter` forms them (for a single integrator the points
  are the world-aligned vectors m_k − p_i, and q_k = p_i − m_k).
* **composition**: robot i's composite barrier is the conjunction
  h_i = (∧_k h_k^obs) ∧ (∧_{j≠i} h_ij) = min(min_k h_k^obs, min_j h_ij), and the whole team's
  is ∧_i h_i. The almost-active rule of the paper is applied per robot composite: a row of
  robot i is kept when its value is within ε of h_i (|h_row − h_i| ≤ ε, h_row ≥ h_i), and a
  pair row (i, j) is kept when it is almost active for i *or* for j,
  h_ij ≤ max(h_i, h_j) + ε, so both robots see the same pairs. Dropping the others is the
  paper's I_ε at each robot's root: the composite's value is decided by the kept rows.
* **communication**: other robots' positions reach a robot at communication times; each
  message is a switch of that robot's :class:`~hnbf.HybridBarrier` whose mode is
  ∧_j ‖p − p̂_j‖² − d_ij² over the received p̂_j, and its jump h^k(p_i(τ_k)) ≥ 0 is recorded
  (:meth:`MultiRobotFilter.communicate`; an inadmissible one warns with
  :class:`~hnbf.JumpWarning`).

Two modes:

* ``"centralized"``: one QP over all 2N inputs, min Σ_i ‖G_i(u_i − u_nom,i)‖² subject to every
  kept obstacle row, every kept pair row 2 (p_i − p_j)ᵀ(ṗ_i − ṗ_j) ≥ −α(h_ij) and the input
  bounds. Its rows are sparse (each touches one or two robots). ``backend="auto"`` solves it
  exactly by its independent blocks: a robot without a kept pair is a block, and so is each
  connected group of paired robots. A block whose u_nom meets all its rows and bounds is
  solved by u_nom (when all are, this is checked on the (N, N) pair arrays and no row is
  formed); the single robots left are one block-diagonal QP for DAQP on the raw arrays (up
  to :data:`SMALL_BLOCK` of them; more go through the batched planar kernel,
  :func:`hnbf.robots.batch.solve_rows`), and the groups left one QP (DAQP when installed, else the
  dense method). Any other ``backend`` solves the one QP over all 2N inputs with
  ``scipy.sparse`` rows (clarabel, piqp, osqp, proxsuite) or dense arrays (the dense
  solvers).
* ``"decentralized"``: each robot solves its own two-input QP. The pair constraint is split
  as in the decentralized safety barrier certificates of Wang, Ames & Egerstedt (IEEE T-RO
  33(3), 2017, Sec. IV-B, the certificates of the Robotarium): robot i takes half,
  2 (p_i − p_j)ᵀ ṗ_i ≥ −α(h_ij)/2, robot j the other half, so that their sum is the pair
  constraint whenever both hold. The QPs that u_nom does not solve go through the batched
  kernel at once (or one DAQP block, as above).

**At the control rate** (``control_period``, ``latency``, ``cooperative``, per-robot
``input_bounds``; ``docs/multi_robot.md`` gives the derivations). The rows above are the
continuous filter's; whenever one of these is given, a robust path replaces them:

* speed bounds from each robot's own input bounds (ū = max(|lb|, |ub|)): the NID point's
  ‖ṗ_i‖ ≤ V_i = ‖(v̄, l ω̄)‖ and, under a held input, ‖p̈_i‖ ≤ A_i = ω̄ V_i (a single
  integrator V_i = ‖ū‖, A_i = 0);
* with ``control_period`` T and ``latency`` τ every pair and obstacle row is the sampled row
  of :mod:`hnbf.core.sampled` (:func:`~hnbf.core.sampled.sampled_decay`), which keeps h ≥ 0
  on the whole held interval: with Θ = T + τ and r' = ‖p_i − p_j‖ + Θ (V_i + V_j),
  S = 2 r' (V_i + V_j), M⁻ = 2 r' (A_i + A_j), M× = 2 (V_i + V_j)² + M⁻ (obstacles:
  V_j = A_j = 0), and every row that can reach 0 within Θ is kept,
  h_row ≤ max(h_i + ε, (d + Θ V_rel)² − d²). A decentralized half (and an obstacle row, and
  a row against a non-cooperative robot) pays the held-input curvature of its own turning,
  T r' V_i |ω_i| (‖p̈_i‖ = |ω_i| ‖ṗ_i‖), as two linear rows, instead of its share of M⁻;
* **message age** (decentralized): at ``filter(..., time=t)`` the received positions are
  a = t − τ_k old. Premise: each robot's point moves at most V_j, own positions are current,
  all robots filter at the same instants with the same T and τ, and ``communicate`` gets
  the positions at their send time τ_k. The true p_j lies within ρ = a V_j of p̂_j: the
  pair's value and the α argument are h_lo = max(‖p_i − p̂_j‖ − ρ, 0)² − d_ij² ≤ h_ij, the
  distance bound adds ρ, and each side's row is made robust to the offset
  (:meth:`MultiRobotFilter._robust_rows`), so the two halves still add up to the true
  pair row: h_ij ≥ 0 is guaranteed under the premise while no QP is relaxed;
* ``cooperative[j] = False``: robot j ignores the filter (its command is u_nom, status
  ``"unconstrained"``); the others take the **whole** pair row against it, moving anyhow at
  up to V_j: 2 (p_i − p_j)ᵀṗ_i ≥ −D + 2 ‖p_i − p_j‖ V_j with M⁻ = 2 (V_i + V_j)² (plus
  its own turning) and M× = 2 (V_i + V_j)² + 2 r' A_i. A stopped (blind, stale) robot is
  treated alike;
* honest status: a robot with h_i < 0 at the call (h_lo for stale positions) is
  ``"recovering"``, never ``"optimal"``, ``"unconstrained"`` or ``"relaxed"``.

Statuses follow :data:`hnbf.core.filtering.result.Status`; an infeasible QP goes through
:func:`hnbf.core.filtering.policy.infeasible` (relaxation or :class:`~hnbf.InfeasibleError`), and a
blind scan stops its robot (:func:`hnbf.core.filtering.policy.stop_command`), which the other robots
see as a robot that does not move. In the decentralized mode, a :meth:`MultiRobotFilter.filter`
at a time more than ``max_message_age`` after the last :meth:`~MultiRobotFilter.communicate`
stops every robot with the status ``"stale"``: the received positions are too old to keep
the pairs apart.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from time import perf_counter
from typing import Any, Literal, get_args

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_matrix, as_positive, as_scalar, as_vector
from hnbf.core.barriers import ActiveSet, Barrier, PointSetBarrier, all_of
from hnbf.core.class_k import (
    DEFAULT_RECOVERY,
    ClassKFunction,
    Power,
    as_class_k,
    cubic,
    vectorises,
)
from hnbf.core.filtering import policy
from hnbf.core.filtering.qp import SafetyQP
from hnbf.core.filtering.relaxation import InfeasiblePolicy
from hnbf.core.filtering.result import RECOVERING_STATUSES, Status
from hnbf.core.filtering.solve import direct_solver, installed, solve
from hnbf.core.hybrid import HybridBarrier, Jump
from hnbf.core.sampled import SampledData, sampled_data, sampled_decay
from hnbf.core.synthesis import input_bounds_arrays
from hnbf.errors import DimensionError, InvalidParameterError, JumpWarning, SwitchingError
from hnbf.robots.batch import (
    BatchRows,
    ScanGeometry,
    blind_scans,
    is_scan_list,
    padded_rows,
    point_values,
    scan_rows,
    solve_rows,
    stack_scans,
    within_ball,
)
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar import (
    DEFAULT_MAX_SCAN_AGE,
    MAX_COORDINATE,
    UnseenPolicy,
    unseen_policy,
)

# The reductions of the hot path as ufunc methods (no Python wrapper in between).
_sum, _all, _min = np.add.reduce, np.logical_and.reduce, np.minimum.reduce
_FLOAT64 = np.dtype(np.float64)
_SMALL = 64
"""Most entries of an input array whose finiteness is summed in Python floats."""
_I = np.array(1j)  # i as a 0-d array (a Python complex costs a conversion per product)

__all__ = ["DEFAULT_MAX_MESSAGE_AGE", "SPARSE_BACKENDS", "MultiRobotFilter", "MultiRobotResult"]

Dynamics = Literal["unicycle", "single_integrator"]
Mode = Literal["centralized", "decentralized"]

SPARSE_BACKENDS = frozenset({"clarabel", "piqp", "osqp", "proxsuite"})
"""Backends handed the centralized QP with ``scipy.sparse`` rows and Hessian."""

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]
CodeArray = np.ndarray[Any, np.dtype[np.int8]]
ComplexArray = np.ndarray[Any, np.dtype[np.complex128]]
_Obstacles = tuple[FloatArray, IntArray, FloatArray, FloatArray, FloatArray]
"""Obstacle rows, flat: (h_i^obs (N,), robot, a1, a2, h) with ``robot`` ascending."""
_Flat = tuple[IntArray, FloatArray, FloatArray, FloatArray, FloatArray]
"""One-robot rows a1 u_1 + a2 u_2 ≥ −α, flat: (robot, a1, a2, α, slack at u_nom), ``robot``
ascending."""

SMALL_BLOCK = 16
"""Most robots whose own QPs are solved as one block-diagonal QP by DAQP rather than by the
batched planar kernel (:meth:`MultiRobotFilter._singles`); a chosen threshold that no
benchmark sweep backs (``bench_multi`` times the default)."""

DEFAULT_MAX_MESSAGE_AGE = 0.5
"""Default ``max_message_age`` [s]: 2.5 periods of 5 Hz position messages (the rate of
``LidarSafetyFilter``'s default ``max_scan_age``), so one dropped message is tolerated and
two are not."""


_STATUSES: tuple[Status, ...] = get_args(Status)
_CODE: dict[str, int] = {name: code for code, name in enumerate(_STATUSES)}
_STATUS_NAMES = np.array(_STATUSES, dtype="<U13")
OPTIMAL, UNCONSTRAINED = _CODE["optimal"], _CODE["unconstrained"]
BLIND, STALE = _CODE["blind"], _CODE["stale"]
_RECOVERING_CODES = np.array([_CODE[name] for name in RECOVERING_STATUSES], dtype=np.int8)
RELAXED, RECOVERING = _CODE["relaxed"], _CODE["recovering"]


class MultiRobotResult:
    """What :meth:`MultiRobotFilter.filter` did for the N robots.

    The arrays ``h``, ``status``, ``pairs`` and ``active_count`` are built on first read.

    Attributes:
        u: (N, 2) commands ((v [m/s], ω [rad/s]) or (ẋ, ẏ) [m/s]).
        status: (N,) statuses (:data:`hnbf.core.filtering.result.Status`).
        h: (N,) composite barrier values h_i [m²] (NaN for a blind scan's robot; with
            received positions of age a > 0 in the robust path, the lower bound over where
            the others may be, h_lo).
        pairs: (P, 2) almost-active pairs (i < j), in the rule of :mod:`hnbf.robots.multi_robot`.
        pair_h: (P,) their h_ij [m²] (h_lo, the smaller of the two robots' views, with aged
            positions).
        active_count: (N,) almost-active rows of each robot (obstacles and pairs).
        backend: what solved the QP(s).
        solve_time: time spent solving [s].
        detail: why robots were stopped (a ``"stale"`` status), in words; empty otherwise.
    """

    __slots__ = ("_codes", "_count", "_load", "_pairs", "_scene", "_status", "backend",
                 "detail", "solve_time", "u")  # fmt: skip

    def __init__(
        self,
        u: FloatArray,
        codes: CodeArray | None,
        scene: _Scene,
        rows: Callable[[], _Rows],
        backend: str,
        solve_time: float,
        detail: str = "",
    ) -> None:
        self.u = u
        self.detail = detail
        self._scene = scene
        self.backend = backend
        self.solve_time = solve_time
        self._codes = codes  # None: "optimal" where a row was kept, else "unconstrained"
        self._load = rows
        self._status: np.ndarray[Any, np.dtype[np.str_]] | None = None
        self._pairs: IntArray | None = None
        self._count: IntArray | None = None

    @property
    def h(self) -> FloatArray:
        return self._scene.composite()[0]

    @property
    def status(self) -> np.ndarray[Any, np.dtype[np.str_]]:
        if self._status is None:
            codes = self._codes
            if codes is None:
                codes = np.where(self.active_count > 0, OPTIMAL, UNCONSTRAINED)
            # h_i < 0: outside its safe set, "recovering" whatever the QP did (as FilterResult).
            outside = (self.h < 0.0) & np.isin(codes, _RECOVERING_CODES)
            if outside.any():
                codes = np.where(outside, RECOVERING, codes)
            self._status = _STATUS_NAMES[codes]
        return self._status

    @property
    def pairs(self) -> IntArray:
        if self._pairs is None:
            rows = self._load()
            self._pairs = np.column_stack((rows.pi, rows.pj))
        return self._pairs

    @property
    def pair_h(self) -> FloatArray:
        return self._load().pair_h

    @property
    def active_count(self) -> IntArray:
        if self._count is None:
            rows = self._load()
            N = rows.h.shape[0]
            count: IntArray = np.bincount(rows.robot, minlength=N)
            count += np.bincount(rows.pi, minlength=N)
            count += np.bincount(rows.pj, minlength=N)
            self._count = count
        return self._count

    def __repr__(self) -> str:
        return (
            f"MultiRobotResult(n_robots={self.u.shape[0]}, status={self.status.tolist()}, "
            f"pairs={self.pairs.tolist()}, backend={self.backend!r})"
        )


@dataclass(slots=True)
class _Scene:
    """One call's geometry: exp(iθ_i) (``e``, unicycles), (N, N) p_i − p_j as complex
    numbers (``dz``), h_ij (``H``, +inf on the
    diagonal) and the thresholds h_i + ε (``reach``), the obstacle rows (flat, as
    :class:`_Rows`) with the kept ones marked in ``keep``, the composites ``h`` and, once
    built, the flat rows (with α(h_o) and the slack at u_nom of every obstacle row, once
    :meth:`MultiRobotFilter._settled` computed them). Without obstacle rows, blind scans or
    received points, ``h`` and ``reach`` are None until :meth:`composite` forms them from
    ``H``."""

    e: ComplexArray | None
    dz: ComplexArray
    H: FloatArray
    reach: FloatArray | None
    robot: IntArray
    a1: FloatArray
    a2: FloatArray
    h_o: FloatArray
    keep: BoolArray
    h: FloatArray | None
    eps: float = 0.0
    rows: _Rows | None = None
    alpha_o: FloatArray | None = None
    slack_o: FloatArray | None = None

    def composite(self) -> tuple[FloatArray, FloatArray]:
        """(N,) h_i [m²] and h_i + ε: h_i = min_j h_ij when they were left out."""
        if self.h is None or self.reach is None:
            self.h = _min(self.H, axis=1)
            self.reach = self.h + self.eps
        return self.h, self.reach


@dataclass(slots=True)
class _Rows:
    """The kept rows of one call, flat. Obstacle row e of robot ``robot[e]`` (ascending):
    a1 u_1 + a2 u_2 ≥ −α(h_o); pair row (pi, pj), pi < pj:
    gi1 u_i,1 + gi2 u_i,2 + gj1 u_j,1 + gj2 u_j,2 ≥ −α(pair_h); h the composites (N,).
    α(h_o), α(pair_h) and the obstacle rows' slack at u_nom are filled once, when first
    computed (:meth:`MultiRobotFilter._alphas`, :meth:`MultiRobotFilter._settled`)."""

    robot: IntArray
    a1: FloatArray
    a2: FloatArray
    h_o: FloatArray
    pi: IntArray
    pj: IntArray
    pair_h: FloatArray
    gi1: FloatArray
    gi2: FloatArray
    gj1: FloatArray
    gj2: FloatArray
    h: FloatArray
    alpha_o: FloatArray | None = None
    alpha_p: FloatArray | None = None
    slack_o: FloatArray | None = None


class MultiRobotFilter:
    """Collision avoidance for N robots with pairwise and obstacle barriers (see the module).

    Args:
        n_robots: N ≥ 1.
        dynamics: ``"unicycle"`` (states (x, y, θ), inputs (v, ω), the NID point) or
            ``"single_integrator"`` (states (x, y), inputs (ẋ, ẏ)).
        nid_offset: l > 0 [m] of the NID point (unicycle only).
        safe_distance: d_i [m] of each robot to its obstacles, one number or (N,).
        pair_distance: d_ij [m], one number or a symmetric (N, N) array; by default
            d_ij = d_i + d_j, so that the discs of radius d_i about p_i never overlap.
        gamma: γ > 0 of α(h) = γh³ [1/(s·m⁴)] (Sec. V), for every row.
        alpha: the class-K function α of every row instead (:func:`hnbf.core.class_k.as_class_k`:
            a number γ means γh [1/s]; a callable is evaluated on arrays when it vectorises,
            else entry by entry); None (default) for γh³ with ``gamma`` and the recovery
            branch min(γh³, κh) below 0 (κ = :data:`~hnbf.core.class_k.DEFAULT_RECOVERY`).
        eps: almost-active margin ε ≥ 0 [m²].
        input_bounds: (lower, upper) on each robot's input: 2-vectors shared by all robots,
            or (N, 2) and (N, 2) arrays, one row per robot (a mixed fleet: each robot's QP
            and its speed bounds V_i, A_i use its own row); None for none.
        mode: ``"centralized"`` or ``"decentralized"``.
        backend: ``"auto"`` (see the module; ``"planar"`` means the same) or a backend of
            :func:`hnbf.backends.available` for the one centralized QP; the decentralized
            mode always uses the batched kernel and the exact dense method for its
            fallbacks.
        on_infeasible: ``"relax"``, ``"brake"`` or ``"raise"`` (:mod:`hnbf.core.filtering.policy`).
        max_message_age: decentralized mode: the oldest message [s] a robot may act on
            (:data:`DEFAULT_MAX_MESSAGE_AGE`); at a :meth:`filter` time t more than this
            after the last :meth:`communicate`, every robot is ``"stale"`` and stops, and
            once a message was received :meth:`filter` needs its ``time``. None for no limit.
        max_scan_age: the oldest ``LaserScan`` [s] a robot may act on when :meth:`filter`
            is given a ``time`` (:data:`hnbf.robots.lidar.DEFAULT_MAX_SCAN_AGE`); an older
            scan makes its robot ``"stale"`` and stop. None for no limit.
        control_period: T > 0 [s] each command is held (zero-order hold), or None (the
            default) for the continuous-time filter, bit for bit. With T every row is the
            sampled row of :mod:`hnbf.core.sampled` (see the module); every input must be
            bounded.
        latency: τ ≥ 0 [s] from the measurement to the start of the held command (with
            ``control_period`` only).
        cooperative: (N,) booleans, False for a robot that ignores the filter (it keeps
            u_nom; the others take the whole pair row against its worst-case motion at its
            speed bound, so its inputs must be bounded); None: all cooperate.
        unseen: ``"bound"`` (default): a robot whose ``LaserScan`` does not see every
            direction (a 240° or 270° field of view, a run of unusable beams) may not
            translate towards what it has not seen, exactly as
            :class:`~hnbf.LidarSafetyFilter`'s rule (v_lo ≤ v ≤ v_hi from its virtual
            points, rows of that robot's QP); ``"ignore"``: the scan's points only. Scans that
            see everything change nothing.
        scan_velocities: ``"estimated"`` (default): unicycles given stamped ``LaserScan``s
            get their points' velocities estimated from the robot's previous scan and the
            states as odometry (:func:`~hnbf.robots.scan_velocity.estimate_point_velocities`,
            the state at the first :meth:`filter` call with a scan is its pose), so that the
            rows carry ∂h/∂t as :class:`~hnbf.LidarSafetyFilter`'s moving points; a static
            world estimates 0 everywhere and changes nothing. ``"none"``: the paper's static
            treatment. Range arrays carry no stamps and are never estimated.

    Raises:
        InvalidParameterError: for a bad parameter; one naming ``input_bounds`` where a
            margin needs a speed bound that unbounded inputs do not give.
        DimensionError: for per-robot bounds or ``cooperative`` of the wrong shape.
    """

    def __init__(
        self,
        n_robots: int,
        *,
        dynamics: Dynamics = "unicycle",
        nid_offset: float = 0.05,
        safe_distance: float | ArrayLike = 0.2,
        pair_distance: float | ArrayLike | None = None,
        gamma: float = 100.0,
        alpha: ClassKFunction | float | None = None,
        eps: float = 0.2,
        input_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        mode: Mode = "centralized",
        backend: str = "auto",
        on_infeasible: InfeasiblePolicy = "relax",
        max_message_age: float | None = DEFAULT_MAX_MESSAGE_AGE,
        max_scan_age: float | None = DEFAULT_MAX_SCAN_AGE,
        control_period: float | None = None,
        latency: float | None = None,
        cooperative: ArrayLike | None = None,
        unseen: UnseenPolicy = "bound",
        scan_velocities: Literal["estimated", "none"] = "estimated",
    ) -> None:
        self.n_robots = as_integer(n_robots, "n_robots", minimum=1)
        N = self.n_robots
        if dynamics not in ("unicycle", "single_integrator"):
            raise InvalidParameterError(
                f"dynamics: got {dynamics!r}, expected 'unicycle' or 'single_integrator'"
            )
        self.dynamics: Dynamics = dynamics
        if mode not in ("centralized", "decentralized"):
            raise InvalidParameterError(
                f"mode: got {mode!r}, expected 'centralized' or 'decentralized'"
            )
        self.mode: Mode = mode
        self.nid_offset = as_scalar(nid_offset, "nid_offset", positive=True)
        distances = np.asarray(safe_distance, dtype=np.float64)
        if distances.ndim == 0:
            distances = np.full(N, float(distances))
        self.safe_distance = as_vector(distances, "safe_distance", N)
        if not (self.safe_distance > 0.0).all():
            raise InvalidParameterError(
                f"safe_distance: got {self.safe_distance}, expected positive distances [m]"
            )
        if pair_distance is None:
            pair = self.safe_distance[:, None] + self.safe_distance[None, :]
        else:
            raw = np.asarray(pair_distance, dtype=np.float64)
            pair = np.full((N, N), float(raw)) if raw.ndim == 0 else raw
            pair = as_matrix(pair, "pair_distance", (N, N))
            if not np.array_equal(pair, pair.T) or not (pair > 0.0).all():
                raise InvalidParameterError(
                    "pair_distance: got a matrix that is not symmetric and positive, expected "
                    "d_ij = d_ji > 0 [m]"
                )
        self.pair_distance: FloatArray = pair
        self.gamma = as_scalar(gamma, "gamma", positive=True)
        self.alpha: ClassKFunction = (
            cubic(self.gamma, DEFAULT_RECOVERY) if alpha is None else as_class_k(alpha)
        )
        self._vectorised = vectorises(self.alpha)
        self._cubic = isinstance(self.alpha, Power) and self.alpha.p == 3
        # κ of the cubic's recovery branch below h = 0 (0: none).
        self._recovery = self.alpha.recovery if isinstance(self.alpha, Power) else 0.0
        self.eps = as_scalar(eps, "eps", nonnegative=True)
        per_robot = _per_robot_bounds(input_bounds, N)
        if per_robot is None:
            self.lower, self.upper = input_bounds_arrays(input_bounds, 2)
            self._stop = policy.stop_command(self.lower, self.upper, 2)
            self._lower_n = np.tile(
                np.full(2, -math.inf) if self.lower is None else self.lower, (N, 1)
            )
            self._upper_n = np.tile(
                np.full(2, math.inf) if self.upper is None else self.upper, (N, 1)
            )
        else:
            self._lower_n, self._upper_n = per_robot
            self.lower, self.upper = self._lower_n, self._upper_n
            self._stop = np.zeros(2)  # unused: the robust path stops each robot in its bounds
        self._stop_n = np.array(
            [
                policy.stop_command(lo, up, 2)
                for lo, up in zip(self._lower_n, self._upper_n, strict=True)
            ]
        ).reshape(N, 2)
        self.timing: SampledData | None = sampled_data(control_period, latency)
        self.control_period = None if self.timing is None else self.timing.control_period
        self.latency = None if self.timing is None else self.timing.latency
        self.cooperative: BoolArray = _cooperative(cooperative, N)
        self.max_message_age: float | None = None
        if max_message_age is not None:
            self.max_message_age = as_positive(max_message_age, "max_message_age", "s")
        self.max_scan_age: float | None = (
            None if max_scan_age is None else as_positive(max_scan_age, "max_scan_age", "s")
        )
        self.on_infeasible: InfeasiblePolicy = policy.check_policy(on_infeasible)
        if backend == "planar":  # LidarSafetyFilter's name for the planar kernel
            backend = "auto"
        if backend != "auto":
            from hnbf.core.synthesis import backend_name

            backend = backend_name(backend)
        self.backend = backend
        unicycle = dynamics == "unicycle"
        self._offset = self.nid_offset if unicycle else 0.0
        self._gain = self.nid_offset if unicycle else 1.0
        # The objective weight G: L⁻¹ (as LidarSafetyFilter) for the unicycle, I otherwise.
        self.weight = np.diag([1.0, self._gain])
        self._inverse_weight = np.diag([1.0, 1.0 / self._gain])
        self._P = 2.0 * self.weight.T @ self.weight
        self._weight_diagonal = np.array([1.0, self._gain])
        self._inverse_square = 1.0 / (self._gain * self._gain)
        self._state_shape = (N, 3 if unicycle else 2)
        self._groups = [
            np.flatnonzero(self.safe_distance == d) for d in np.unique(self.safe_distance)
        ]
        # The pairs i < j once: their flat indices (i, j) and (j, i) in an (N, N) array, and
        # d_ij² with −inf on the diagonal (so that h_ii = +inf).
        self._iu, self._ju = np.triu_indices(N, 1)
        self._upper_flat = self._iu * N + self._ju
        self._lower_flat = self._ju * N + self._iu
        self._d2 = self.pair_distance**2
        np.fill_diagonal(self._d2, -math.inf)
        self._empty = np.zeros(0)
        self._robots = np.arange(N)
        distinct = np.unique(self.safe_distance)
        self._obstacle_d2 = (
            np.float64(distinct[0] ** 2) if distinct.size == 1 else self.safe_distance**2
        )
        self._empty_robot = np.zeros(0, dtype=np.intp)
        self._no_rows = np.zeros(0, dtype=bool)
        self._bounded = self.lower is not None or self.upper is not None
        # L⁻¹u as x + iy, u_1 + i l u_2; the cubic's halved test compares slack / (γ/2)
        # (γ/4 for the decentralized halves) with h³, so that factor goes in here.
        self._to_complex = np.array([1.0, 1j * self._gain])
        if self._cubic:
            self._to_complex /= self.gamma / (4.0 if mode == "decentralized" else 2.0)
        self._lidars: dict[float, Any] = {}
        self._solvers: dict[tuple[int, str], tuple[FloatArray, Any]] = {}
        # The exact solver of the paired groups of backend="auto" (raw arrays).
        self._block_backend = "daqp" if installed("daqp") else "dense"
        self._hybrid: list[HybridBarrier] | None = None
        self._received_time: float | None = None  # and its time τ [s]
        self._received_z: ComplexArray | None = None  # the positions as x + iy
        # The robust path (the sampled rows, message age, non-cooperative robots, per-robot
        # bounds): anything else keeps the continuous filter above bit for bit.
        self._robust = (
            self.timing is not None or not self.cooperative.all() or per_robot is not None
        )
        self.unseen: UnseenPolicy = unseen_policy(unseen)
        if scan_velocities not in ("estimated", "none"):
            raise InvalidParameterError(
                f"scan_velocities: got {scan_velocities!r}, expected 'estimated' (from "
                "consecutive scans) or 'none' (the static treatment)"
            )
        self.scan_velocities: Literal["estimated", "none"] = scan_velocities
        # Per robot, its last stamped scan: (stamp [s], points, pose, velocities).
        self._last_scans: list[tuple[float, FloatArray, FloatArray, FloatArray] | None] = [None] * N
        self._speed, self._accel = self._motion_bounds()
        self._check_bounds_needed()
        self.warmup()

    def warmup(self) -> MultiRobotFilter:
        """Make every path of :meth:`filter` ready (no obstacles, points, scans, the robust
        and sampled rows, the exact block solver, the relaxation): a throwaway 4-robot filter
        of this configuration runs them once per process and configuration
        (:mod:`hnbf._warmup`; about 1 s for the first filter of a process once numba's cache
        is warm, nothing for the next ones), and the per-distance LIDAR rules of the unseen
        bound are built. The constructor calls it; this filter's state is untouched.

        Returns:
            This filter.
        """
        from hnbf import _warmup

        _warmup.fleet(self)
        if self.unseen == "bound" and self.dynamics == "unicycle":
            for distance in np.unique(self.safe_distance).tolist():
                self._lidar(distance)
        return self

    def __repr__(self) -> str:
        return (
            f"MultiRobotFilter(n_robots={self.n_robots}, dynamics={self.dynamics!r}, "
            f"mode={self.mode!r}, alpha={self.alpha!r}, eps={self.eps:g}, "
            f"backend={self.backend!r})"
        )

    # ------------------------------------------------------------------ geometry
    def points_of(self, states: ArrayLike) -> FloatArray:
        """The controlled points p_i [m], (N, 2): NID points or positions."""
        x = self._states(states)
        if self.dynamics == "single_integrator":
            positions: FloatArray = x.copy()
            return positions
        l = self.nid_offset
        points: FloatArray = np.column_stack(
            (x[:, 0] + l * np.cos(x[:, 2]), x[:, 1] + l * np.sin(x[:, 2]))
        )
        return points

    def _states(self, states: ArrayLike) -> FloatArray:
        width = 3 if self.dynamics == "unicycle" else 2
        return as_matrix(states, "states", (self.n_robots, width))

    # ------------------------------------------------------------------ communication
    @property
    def hybrid_barriers(self) -> list[HybridBarrier]:
        """Each robot's :class:`~hnbf.HybridBarrier` of received positions (one mode per
        :meth:`communicate`), over its controlled point p_i; empty before the first."""
        return [] if self._hybrid is None else list(self._hybrid)

    @property
    def jumps(self) -> list[list[Jump]]:
        """Per robot, the jumps of its hybrid barrier (τ_k, h^k(p_i(τ_k)), admissibility)."""
        return [hybrid.jumps for hybrid in self.hybrid_barriers]

    def communicate(self, positions: ArrayLike, time: float) -> list[Jump]:
        """Deliver the robots' controlled points p_j [m] (N, 2) at communication time τ [s].

        ``positions`` must be where the robots were at τ (their send time), delivered when
        they arrive: the decentralized rows of the robust path cover the age t − τ at each
        later :meth:`filter`.

        Every robot i switches its hybrid barrier to the mode ∧_j (‖p − p_j‖² − d_ij²) over
        the other robots' received points, with the filter's α, and the jump is checked at its own
        received p_i. In the decentralized mode the pair barriers of later :meth:`filter`
        calls use robot i's current point and the *received* points of the others (what a
        robot knows between messages); the centralized mode always uses the current states.

        Returns:
            The N recorded jumps.

        Raises:
            DimensionError, InvalidParameterError: for bad positions.
            SwitchingError: if ``time`` does not increase strictly.

        Warns:
            JumpWarning: once per robot whose jump is inadmissible (h^k(p_i(τ_k)) < 0),
                naming the robot and h.
        """
        N = self.n_robots
        received = as_matrix(positions, "positions", (N, 2))
        tau = as_scalar(time, "time")
        if self._hybrid is None:
            self._hybrid = [HybridBarrier(tau, dim=2) for _ in range(N)]
        jumps: list[Jump] = []
        alpha = self.alpha
        for i in range(N):
            others = np.delete(np.arange(N), i)
            mode: Barrier
            if others.size == 0:
                mode = PointSetBarrier(np.full((1, 2), 1e100), 1.0)  # nothing to avoid
            else:
                distances = self.pair_distance[i, others]
                mode = all_of(
                    PointSetBarrier(received[others[distances == d]], float(d))
                    for d in np.unique(distances)
                )
            jump = self._hybrid[i].switch(tau, mode, alpha, received[i], warn=False)
            if jump.admissible is False and jump.value is not None:
                warnings.warn(
                    f"communicate: robot {i}'s jump at τ = {tau:g} s is inadmissible: "
                    f"h^k(p_{i}(τ_k)) = {jump.value:.6g} m² < 0 (the received positions put "
                    "another robot inside its pair distance)",
                    JumpWarning,
                    stacklevel=2,
                )
            jumps.append(jump)
        self._received_time = tau
        self._received_z = _as_complex(received)
        return jumps

    # ------------------------------------------------------------------ filtering
    def filter(
        self,
        states: ArrayLike,
        u_nom: ArrayLike,
        *,
        points: Sequence[ArrayLike] | None = None,
        scans: ArrayLike | Sequence[LaserScan] | None = None,
        geometry: ScanGeometry | LaserScan | None = None,
        time: float | None = None,
        velocities: Sequence[ArrayLike] | None = None,
    ) -> MultiRobotResult:
        """Filter the N nominal inputs (see the module for the QPs).

        Args:
            states: (N, 3) unicycle states (x [m], y [m], θ [rad]) or (N, 2) positions [m].
            u_nom: (N, 2) nominal inputs.
            points: per robot, its obstacle points [m] ((K_i, 2), robot frame for a unicycle,
                world-aligned m − p_i for a single integrator), or None.
            scans: unicycle only: N LaserScans of one geometry, or an (N, K) range array [m]
                with ``geometry``; a blind scan stops its robot.
            geometry: the :class:`~hnbf.robots.batch.ScanGeometry` of (N, K) ``scans``.
            time: the current time t [s], on the clock of :meth:`communicate` and of the
                scans' stamps. In the decentralized mode, when the last message is older than
                ``max_message_age`` at t, every robot (N ≥ 2) is ``"stale"`` and stops
                (:func:`hnbf.core.filtering.policy.stop_command`), never u_nom; it is required
                there once a message was received (with ``max_message_age`` set). A robot
                whose ``LaserScan`` is older than ``max_scan_age`` at t is ``"stale"`` too.
                The centralized mode, which sees the current states, checks only the scans.
            velocities: per robot, the (K_i, 2) velocity [m/s] of each of its points (of
                ``points[i]``, or of ``scans[i].points()``), in its robot frame: the rows
                a·u ≥ −α(h) − ∂h/∂t with ∂h/∂t = −2 qᵀv as :class:`~hnbf.LidarSafetyFilter`'s
                moving points (with ``control_period``, the sampled rows with the relative
                speed V_i + ‖v‖). None: estimated from the scans (``scan_velocities``) or 0.

        Returns:
            The :class:`MultiRobotResult`.

        Raises:
            DimensionError, InvalidParameterError: for bad shapes or values, a ``time``
                before the last message or a scan, no ``time`` in the decentralized mode
                after a message, or unstamped scans with a ``time``.
            SwitchingError: for a ``time`` in the decentralized mode before any message.
            InfeasibleError: if a QP is infeasible and ``on_infeasible="raise"``.
        """
        N = self.n_robots
        x = _checked(states, "states", self._state_shape)
        nominal = _checked(u_nom, "u_nom", (N, 2))
        if points is not None and scans is not None:
            raise InvalidParameterError("points, scans: got both, expected at most one")
        moving = (
            None
            if points is None and scans is None
            else self._moving_points(points, scans, geometry, x, velocities)
        )
        if moving is None:
            obstacles, blind = (
                (None, None)
                if points is None and scans is None
                else self._obstacle_rows(points, scans, geometry, nominal)
            )
        else:
            blind = None if scans is None else self._scan_rows(scans, geometry, nominal)[1]
            obstacles = self._point_rows(moving[0])
        limits = None if scans is None else self._unseen_limits(scans, geometry)
        halt, detail = self._stale(time)
        if time is not None and scans is not None:
            halt, detail = self._stale_scans(scans, time, halt, detail)
        if self._robust or limits is not None or moving is not None:
            if blind is not None and blind.any():
                halt = np.where(blind, BLIND, -1).astype(np.int8) if halt is None else halt
            speeds = None if moving is None else moving[1]
            return self._robust_filter(
                x, nominal, obstacles, blind, halt, detail, time, limits, speeds
            )
        scene = self._compose(x, obstacles, blind)
        if blind is not None and blind.any():
            halt = np.where(blind, BLIND, -1).astype(np.int8) if halt is None else halt
        start = perf_counter()
        if (
            halt is None
            and (self.backend == "auto" or self.mode == "decentralized")
            and self._settled(scene, nominal)
        ):
            return MultiRobotResult(nominal.copy(), None, scene, partial(self._rows, scene),
                                    "batched planar", perf_counter() - start)  # fmt: skip
        rows = self._rows(scene)
        if self.mode == "decentralized":
            u, codes, backend = self._decentralized(rows, nominal, halt)
        elif self.backend == "auto":
            u, codes, backend = self._blocks(rows, nominal, halt)
        else:
            u, codes, backend = self._whole(rows, nominal, halt)
        return MultiRobotResult(
            u, codes, scene, partial(self._rows, scene), backend, perf_counter() - start, detail
        )

    def _stale(self, time: float | None) -> tuple[CodeArray | None, str]:
        """(N,) ``STALE`` codes when the decentralized mode's last message is too old at
        ``time``, else None; and why, in words.

        Raises:
            InvalidParameterError: if ``time`` is None in the decentralized mode once a
                message was received and ``max_message_age`` is set: its age could not be
                checked, and acting on a message of unknown age fails open.
        """
        if time is None:
            if (
                self.mode == "decentralized"
                and self._received_time is not None
                and self.max_message_age is not None
                and self.n_robots >= 2
            ):
                raise InvalidParameterError(
                    "time: got None, expected the current time t [s] on the clock of "
                    "communicate, so that the messages' age can be checked against "
                    f"max_message_age = {self.max_message_age:g} s (or max_message_age=None)"
                )
            return None, ""
        now = as_scalar(time, "time")
        if self.mode != "decentralized":
            return None, ""
        if self._received_time is None:
            raise SwitchingError(
                "time: got a time, but no positions were communicated yet, expected "
                "communicate(positions, time) before filter(..., time=t) (or no time)"
            )
        age = now - self._received_time
        if age < 0.0:
            raise InvalidParameterError(
                f"time: got {now!r} s, expected a time at or after the last message's "
                f"{self._received_time!r} s (one clock for communicate and filter)"
            )
        limit = self.max_message_age
        if limit is None or age <= limit or self.n_robots < 2:
            return None, ""
        reason = (
            f"stale messages: the newest positions are {age:.3g} s old at t = {now:g} s, "
            f"expected at most max_message_age = {limit:g} s"
        )
        return np.full(self.n_robots, STALE, dtype=np.int8), reason

    def _stale_scans(
        self,
        scans: ArrayLike | Sequence[LaserScan],
        time: float,
        halt: CodeArray | None,
        detail: str,
    ) -> tuple[CodeArray | None, str]:
        """``halt`` with ``STALE`` for each robot whose ``LaserScan`` is older than
        ``max_scan_age`` at ``time``, and why. An (N, K) range array carries no times and is
        taken as current.

        Raises:
            InvalidParameterError: if a ``LaserScan`` has no time, or one after ``time``.
        """
        if not isinstance(scans, Sequence) or not all(isinstance(s, LaserScan) for s in scans):
            return halt, detail
        now = as_scalar(time, "time")
        ages = []
        for i, scan in enumerate(scans):
            assert isinstance(scan, LaserScan)
            if scan.time is None:
                raise InvalidParameterError(
                    f"scans: the scan of robot {i} has no time, expected stamped scans "
                    "(LaserScan(..., time=τ)) when filter is given a time, so that their age "
                    "can be checked"
                )
            if scan.time > now:
                raise InvalidParameterError(
                    f"time: got {now!r} s, expected a time at or after robot {i}'s scan at "
                    f"{scan.time!r} s (one clock for scans and filter)"
                )
            ages.append(now - scan.time)
        limit = self.max_scan_age
        old = np.array(ages) > (math.inf if limit is None else limit)
        if not old.any():
            return halt, detail
        codes = np.full(self.n_robots, -1, dtype=np.int8) if halt is None else halt.copy()
        codes[old & (codes < 0)] = STALE
        robots = ", ".join(str(i) for i in np.flatnonzero(old).tolist())
        reason = (
            f"stale scans: robots {robots} have scans older than max_scan_age = {limit:g} s "
            f"at t = {now:g} s"
        )
        return codes, f"{detail}; {reason}" if detail else reason

    # ------------------------------------------------------------------ the robust path
    def _motion_bounds(self) -> tuple[FloatArray, FloatArray]:
        """(N,) V_i ≥ ‖ṗ_i‖ [m/s] and A_i ≥ ‖p̈_i‖ under a held input [m/s²] of each robot's
        controlled point, from its input bounds (ū = max(|lb|, |ub|), +inf where unbounded):
        the NID point's ṗ = R(θ)(v, l ω) gives V = ‖(v̄, l ω̄)‖ and p̈ = ω J ṗ gives A = ω̄ V;
        a single integrator V = ‖ū‖ and A = 0."""
        radius = np.maximum(np.abs(self._lower_n), np.abs(self._upper_n))
        if self.dynamics == "unicycle":
            speed = np.hypot(radius[:, 0], self.nid_offset * radius[:, 1])
            with np.errstate(invalid="ignore"):
                accel = np.where(radius[:, 1] == 0.0, 0.0, radius[:, 1] * speed)
        else:
            speed = np.hypot(radius[:, 0], radius[:, 1])
            accel = np.zeros(self.n_robots)
        return speed, accel

    def _check_bounds_needed(self) -> None:
        """Raise where a margin needs a speed bound that unbounded inputs do not give."""
        unbounded = ~np.isfinite(self._speed)
        if not unbounded.any():
            return
        robots = np.flatnonzero(unbounded).tolist()
        if self.timing is not None:
            raise InvalidParameterError(
                f"input_bounds: robots {robots} have unbounded inputs, expected finite "
                "(lower, upper) on every input with control_period= (the sampled-data margin "
                "needs each robot's speed bound V_i over the held interval)"
            )
        loose = np.flatnonzero(unbounded & ~self.cooperative).tolist()
        if loose:
            raise InvalidParameterError(
                f"input_bounds: robots {loose} are non-cooperative (cooperative[j] = False) "
                "but their inputs are unbounded, expected finite input_bounds for them (the "
                "others avoid each at its speed bound V_j)"
            )
        if self._robust and self.mode == "decentralized":
            raise InvalidParameterError(
                f"input_bounds: robots {robots} have unbounded inputs, expected finite "
                "input_bounds in the decentralized mode with control_period, cooperative or "
                "per-robot bounds (the received positions' age is covered with each robot's "
                "speed bound V_j)"
            )

    def _robust_filter(
        self,
        x: FloatArray,
        nominal: FloatArray,
        obstacles: _Obstacles | None,
        blind: BoolArray | None,
        halt: CodeArray | None,
        detail: str,
        time: float | None,
        limits: FloatArray | None = None,
        speeds: FloatArray | None = None,
    ) -> MultiRobotResult:
        """The filter with the sampled rows, the message age, non-cooperative robots and
        per-robot bounds (the module's *At the control rate*), the unseen rule's
        (N, 2) bounds (v_lo, v_hi) on each robot's v as rows of its QP, and moving points
        (``speeds``: the (K, 2) velocity of every obstacle row, in the rows' order)."""
        start = perf_counter()
        N = self.n_robots
        timing = self.timing
        V = self._speed
        e: ComplexArray | None = None
        z = _as_complex(x)
        if self.dynamics == "unicycle":
            e = np.exp(x[:, 2] * _I)
            z = z + self.nid_offset * e
        age = 0.0
        other = z
        if self.mode == "decentralized" and self._received_z is not None and N >= 2:
            if time is None:
                raise InvalidParameterError(
                    "time: got None, expected the current time t [s] on the clock of "
                    "communicate, so that the messages' age can be covered by the rows"
                )
            age = float(time) - float(self._received_time or 0.0)
            other = self._received_z
        # Robot i's view (N, N): p_i − p̂_j, and bounds on the true distance.
        dz = z[:, None] - other[None, :]
        r = np.abs(dz)
        d = self.pair_distance
        if age > 0.0:
            moved = age * V  # ‖p_j − p̂_j‖ ≤ a V_j
            r_lo = np.maximum(r - moved, 0.0)
            r_up = r + moved
        else:
            r_lo = r_up = r
        arg = r_lo * r_lo
        arg -= d * d
        np.fill_diagonal(arg, math.inf)  # h_lo ≤ h_ij: the row's argument and the pair value
        pair_min = _min(arg, axis=1)
        composite = pair_min if obstacles is None else np.minimum(obstacles[0], pair_min)
        reach = composite + self.eps
        if blind is not None and blind.any():
            reach[blind] = pair_min[blind] + self.eps
            composite = composite.copy()
            composite[blind] = math.nan
        filtered = self.cooperative.copy()
        if halt is not None:
            filtered &= halt < 0
        Vs = V[:, None] + V[None, :]
        horizon = 0.0 if timing is None else timing.horizon
        # The pairs that can reach 0 within the horizon, (d + Θ V_rel)² − d², are kept too.
        within = (d + horizon * Vs) ** 2 - d * d if timing is not None else None
        value = np.minimum(arg, arg.T)
        threshold = np.maximum(reach[:, None], reach[None, :])
        if within is not None:
            threshold = np.maximum(threshold, within)
        keep = value <= threshold
        np.fill_diagonal(keep, False)
        I, J = np.nonzero(keep)  # both orders: (i, j) is robot i's side of the pair
        g1, g2 = self._side_gains(dz, e, I, J)
        alpha_pair, turn_pair = self._pair_decay(I, J, arg, r_up, Vs, filtered)
        # Obstacle rows of the filtered robots.
        point_speed = None if speeds is None else np.hypot(speeds[:, 0], speeds[:, 1])
        robot_o, a1_o, a2_o, h_o, keep_o = self._robust_obstacles(
            obstacles, reach, filtered, point_speed
        )
        kept_speed = None if point_speed is None else point_speed[keep_o]
        alpha_o, turn_o = self._obstacle_decay(robot_o[keep_o], h_o[keep_o], kept_speed)
        if speeds is not None:
            # ∂h/∂t = −2 qᵀv with a1 = 2 q_x and a2 = 2·gain·q_y: −(a1 v_x + a2 v_y / gain).
            moved = speeds[keep_o]
            alpha_o = alpha_o - (a1_o[keep_o] * moved[:, 0] + a2_o[keep_o] * moved[:, 1]
                                 / self._gain)  # fmt: skip
        upper = I < J
        pi, pj = I[upper], J[upper]
        lookup = np.full((N, N), -1, dtype=np.intp)
        lookup[I, J] = np.arange(I.size)
        lower_side = lookup[pj, pi]
        rows = _Rows(
            robot_o[keep_o], a1_o[keep_o], a2_o[keep_o], h_o[keep_o], pi, pj, value[pi, pj],
            g1[upper], g2[upper], g1[lower_side], g2[lower_side], composite,
        )  # fmt: skip
        scene = _Scene(e, dz, value, reach, robot_o, a1_o, a2_o, h_o, keep_o, composite,
                       self.eps, rows)  # fmt: skip
        u = nominal.copy()
        codes = np.full(N, UNCONSTRAINED, dtype=np.int8)
        mine = filtered[I]
        joint = mine & filtered[J] & (self.mode == "centralized")
        single = mine & ~joint
        robot = np.concatenate((rows.robot, I[single]))
        a1 = np.concatenate((rows.a1, g1[single]))
        a2 = np.concatenate((rows.a2, g2[single]))
        alpha = np.concatenate((alpha_o, alpha_pair[single]))
        spread = np.zeros(robot.size)
        if age > 0.0:
            spread[rows.robot.size :] = age * V[J[single]]
        turn = np.concatenate((turn_o, turn_pair[single]))
        if robot.size and (age > 0.0 or turn.any()):
            robot, a1, a2, alpha = self._robust_rows(robot, a1, a2, alpha, spread, turn)
        if limits is not None:
            # v ≥ v_lo is 1·v + 0·ω ≥ −(−v_lo); v ≤ v_hi is −1·v ≥ −v_hi (rows A u ≥ −α).
            lo = np.flatnonzero(np.isfinite(limits[:, 0]) & filtered)
            hi = np.flatnonzero(np.isfinite(limits[:, 1]) & filtered)
            robot = np.concatenate((robot, lo, hi))
            a1 = np.concatenate((a1, np.ones(lo.size), -np.ones(hi.size)))
            a2 = np.concatenate((a2, np.zeros(lo.size + hi.size)))
            alpha = np.concatenate((alpha, -limits[lo, 0], limits[hi, 1]))
        order = np.argsort(robot, kind="stable")
        robot, a1, a2, alpha = robot[order], a1[order], a2[order], alpha[order]
        codes[robot] = OPTIMAL
        both = joint & (I < J)
        codes[I[both]] = OPTIMAL
        codes[J[both]] = OPTIMAL
        if halt is not None:
            stopped = halt >= 0
            u[stopped] = self._stop_n[stopped]
            codes[stopped] = halt[stopped]
        pairs = _Rows(
            self._empty_robot, self._empty, self._empty, self._empty, I[both], J[both],
            arg[I[both], J[both]], g1[both], g2[both], g1[lookup[J[both], I[both]]],
            g2[lookup[J[both], I[both]]], composite,
        )  # fmt: skip
        alpha_joint = alpha_pair[both]
        backend = self._robust_solve(robot, a1, a2, alpha, pairs, alpha_joint, filtered,
                                     nominal, u, codes)  # fmt: skip
        with np.errstate(invalid="ignore"):
            outside = composite < 0.0
        honest = outside & ((codes == OPTIMAL) | (codes == UNCONSTRAINED) | (codes == RELAXED))
        codes[honest] = RECOVERING
        return MultiRobotResult(u, codes, scene, partial(self._rows, scene), backend,
                                perf_counter() - start, detail)  # fmt: skip

    def _side_gains(
        self, dz: ComplexArray, e: ComplexArray | None, I: IntArray, J: IntArray
    ) -> tuple[FloatArray, FloatArray]:
        """The gains of 2 (p_i − p̂_j)ᵀ ṗ_i per unit input u_i of the sides (I, J)."""
        dd = dz[I, J]
        ddx, ddy = dd.real, dd.imag
        if e is None:
            return 2.0 * ddx, 2.0 * ddy
        # (2 qx, 2 l qy), q = R(−θ_i)(p_i − p̂_j).
        rotation = e[I]
        c, s = rotation.real, rotation.imag
        g1 = c * ddx
        g1 += s * ddy
        g1 *= 2.0
        g2 = c * ddy
        g2 -= s * ddx
        g2 *= 2.0 * self.nid_offset
        return g1, g2

    def _pair_decay(
        self,
        I: IntArray,
        J: IntArray,
        arg: FloatArray,
        r_up: FloatArray,
        Vs: FloatArray,
        filtered: BoolArray,
    ) -> tuple[FloatArray, FloatArray]:
        """(b, c) of each side's row g·u_i − c |ω_i| ≥ −b (the joint row's g·u ≥ −b in the
        centralized mode), with a the lower bound on h_ij, r̄ ≥ ‖p_i − p_j‖ and
        D(M⁻) = min(α(a), (a − τS)/T) − ½T M⁻ − τ M× (α(a) without a period):

        * both filtered, centralized: the joint row, b = D(2 r' (A_i + A_j)), c = 0;
        * both filtered, decentralized: robot i's half, b = ½ D(0), and its own curvature
          c = T r' V_i: ḧ ≥ −2 r' (‖p̈_i‖ + ‖p̈_j‖) with ‖p̈_i‖ = |ω_i| ‖ṗ_i‖ ≤ |ω_i| V_i under
          the held input, so each robot pays ½T·2 r' V_i |ω_i| for its own turning and the
          halves still add up to the sampled row (a stop pays none);
        * j not filtered (non-cooperative or stopped, its motion not held): the whole row
          against j moving at V_j, b = D(2 (V_i + V_j)²) − 2 r̄ V_j, c = T r' V_i.

        The constants, with r' = r̄ + Θ (V_i + V_j): S = 2 r' (V_i + V_j); both filtered
        M× = 2 (V_i + V_j)² + 2 r' (A_i + A_j); j not filtered M× = 2 (V_i + V_j)² + 2 r' A_i.
        c is 0 for single integrators (A = 0) and without a period. With received positions
        of age a_g > 0, :meth:`_robust_rows` makes each side's row robust to
        ‖p_j − p̂_j‖ ≤ a_g V_j."""
        V, A = self._speed, self._accel
        a = arg[I, J]
        rr = r_up[I, J]
        vs = Vs[I, J]
        Vj = V[J]
        worst = ~filtered[J]
        D = self._alpha(a)
        timing = self.timing
        turn = np.zeros(I.size)
        centralized = self.mode == "centralized"
        if timing is not None:
            rp = rr + timing.horizon * vs
            S = 2.0 * rp * vs
            own = 2.0 * rp * A[I]
            shared = own + 2.0 * rp * A[J]
            square = 2.0 * vs * vs
            X = np.where(worst, square + own, square + shared)
            unicycle = self.dynamics == "unicycle"
            # The held-input curvature: a robot's own turning moves into c (unicycles).
            if unicycle:
                M = np.where(worst, square, shared if centralized else 0.0)
                turn = timing.control_period * rp * V[I]
                if centralized:
                    turn = np.where(worst, turn, 0.0)
            else:
                M = np.where(worst, square + own, shared)
            D = sampled_decay(D, a, S, M, X, timing)
        chase = 2.0 * rr * Vj
        if centralized:
            out: FloatArray = np.where(worst, D - chase, D)
            return out, turn
        out = np.where(worst, D - chase, 0.5 * D)
        return out, turn

    def _robust_rows(
        self,
        robot: IntArray,
        a1: FloatArray,
        a2: FloatArray,
        alpha: FloatArray,
        spread: FloatArray,
        turn: FloatArray,
    ) -> tuple[IntArray, FloatArray, FloatArray, FloatArray]:
        """Rows a·u − 2ρ‖ṗ_i‖ − c |u_2| ≥ −b as linear rows, with ρ = a_g V_j (``spread``,
        the received position's offset bound: min over ‖p_j − p̂_j‖ ≤ ρ of
        2 (p_i − p_j)ᵀṗ_i = 2 (p_i − p̂_j)ᵀṗ_i − 2ρ‖ṗ_i‖) and c (``turn``) from
        :meth:`_pair_decay`. ‖ṗ_i‖ = ‖(v, l ω)‖ ≤ |v| + l|ω| (‖u‖ ≤ |u_1| + |u_2| for a single
        integrator), so with s_1 = 2ρ and s_2 = 2ρ l + c the row is
        a·u − s_1|u_1| − s_2|u_2| ≥ −b = min over σ ∈ {±1}² of
        (a_1 − σ_1 s_1) u_1 + (a_2 − σ_2 s_2) u_2 ≥ −b: four linear rows (two when every
        s_1 = 0) that imply it, and that a stop meets whenever b ≥ 0."""
        s1 = 2.0 * spread
        s2 = s1 * self._gain + turn
        if not s1.any():
            return (
                np.concatenate((robot, robot)),
                np.concatenate((a1, a1)),
                np.concatenate((a2 - s2, a2 + s2)),
                np.concatenate((alpha, alpha)),
            )
        return (
            np.concatenate((robot, robot, robot, robot)),
            np.concatenate((a1 - s1, a1 - s1, a1 + s1, a1 + s1)),
            np.concatenate((a2 - s2, a2 + s2, a2 - s2, a2 + s2)),
            np.concatenate((alpha, alpha, alpha, alpha)),
        )

    def _robust_obstacles(
        self,
        obstacles: _Obstacles | None,
        reach: FloatArray,
        filtered: BoolArray,
        point_speed: FloatArray | None = None,
    ) -> tuple[IntArray, FloatArray, FloatArray, FloatArray, BoolArray]:
        """The obstacle rows and the kept ones: h_k ≤ h_i + ε, or, with a period,
        h_k ≤ (d_i + Θ (V_i + ‖v_k‖))² − d_i² (it can reach 0 within the horizon; ‖v_k‖ the
        point's speed); filtered robots only."""
        if obstacles is None:
            empty = self._empty
            return self._empty_robot, empty, empty, empty, self._no_rows
        _, robot, a1, a2, h_o = obstacles
        threshold = reach[robot]
        if self.timing is not None:
            d = self.safe_distance[robot]
            relative = (
                self._speed[robot] if point_speed is None else self._speed[robot] + point_speed
            )
            threshold = np.maximum(threshold, (d + self.timing.horizon * relative) ** 2 - d * d)
        keep = (h_o <= threshold) & filtered[robot]
        return robot, a1, a2, h_o, keep

    def _obstacle_decay(
        self, robot: IntArray, h: FloatArray, point_speed: FloatArray | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """(b, c) of the obstacle rows 2 qᵀL⁻¹u − c |ω| ≥ −b: α(h) and 0, or the sampled row
        with the relative speed W = V_i + ‖v_k‖ (V_i for a static point), r' = ‖q‖ + Θ W,
        S = 2 r' W, M× = 2 W² + 2 r' A_i and the held-input curvature 2 r' ‖p̈_i‖ ≤
        2 r' V_i |ω| paid as c = T r' V_i (unicycles; a single integrator has none). A moving
        point's ∂h/∂t is added by the caller."""
        decay = self._alpha(h)
        timing = self.timing
        turn = np.zeros(h.size)
        if timing is None or not h.size:
            return decay, turn
        V, A = self._speed[robot], self._accel[robot]
        W = V if point_speed is None else V + point_speed
        d = self.safe_distance[robot]
        rp = np.sqrt(np.maximum(h + d * d, 0.0)) + timing.horizon * W
        drift = 2.0 * W * W + 2.0 * rp * A
        if self.dynamics == "unicycle":
            turn = timing.control_period * rp * V
        b = sampled_decay(decay, h, 2.0 * rp * W, np.zeros(h.size), drift, timing)
        return b, turn

    def _robust_solve(
        self,
        robot: IntArray,
        a1: FloatArray,
        a2: FloatArray,
        alpha: FloatArray,
        pairs: _Rows,
        alpha_joint: FloatArray,
        filtered: BoolArray,
        nominal: FloatArray,
        u: FloatArray,
        codes: CodeArray,
    ) -> str:
        """Solve the robust path's QPs: one-robot rows (flat, ``robot`` ascending) and, in
        the centralized mode, the joint pair rows of ``pairs``; writes ``u`` and ``codes``."""
        lower, upper = self._lower_n, self._upper_n
        bad, slack = _unsettled(robot, a1, a2, alpha, nominal, lower, upper)
        bad &= filtered
        flat = (robot, a1, a2, alpha, slack)
        self._solve_open(flat, pairs, alpha_joint, nominal, lower, upper, bad, None, u, codes,
                         self._robust_singles, split=False)  # fmt: skip
        if pairs.pi.size:
            return f"batched planar + {self._block_backend}"
        return "batched planar"

    def _robust_singles(self, flat: _Flat, nominal: FloatArray, robots: IntArray,
                        u: FloatArray, codes: CodeArray) -> None:  # fmt: skip
        """The two-input QPs of ``robots`` with each robot's own bounds: the batched kernel
        per set of robots that share their bounds, the exact dense method and the policy for
        the robots it leaves."""
        bounds = np.hstack((self._lower_n[robots], self._upper_n[robots]))
        _, label = np.unique(bounds, axis=0, return_inverse=True)
        for index in np.unique(label).tolist():
            members = robots[label.reshape(-1) == index]
            lower, upper = self._lower_n[members[0]], self._upper_n[members[0]]
            self._batched(flat, nominal, members, lower, upper, u, codes)

    def _batched(
        self,
        flat: _Flat,
        nominal: FloatArray,
        robots: IntArray,
        lower: FloatArray | None,
        upper: FloatArray | None,
        u: FloatArray,
        codes: CodeArray,
    ) -> None:
        """The two-input QPs of ``robots``, which share the bounds (``lower``, ``upper``), by
        the batched kernel on their padded rows (``flat``: robot, a1, a2, α and the slack at
        u_nom, ``robot`` ascending); the robots it leaves one by one through the exact dense
        method and the policy. Writes ``u`` and ``codes``."""
        robot, a1, a2, alpha, slack = flat
        A1, A2, ALPHA, SLACK = padded_rows(
            ((a1, 0.0), (a2, 0.0), (alpha, math.inf), (slack, math.inf)), robot, robots,
            self.n_robots,
        )  # fmt: skip
        solved, ok = solve_rows(A1, A2, ALPHA, nominal[robots], self._inverse_weight, lower,
                                upper, SLACK)  # fmt: skip
        u[robots] = solved
        for index in np.flatnonzero(~ok).tolist():
            i = int(robots[index])
            kept = ALPHA[index] < math.inf
            G = -np.column_stack((A1[index, kept], A2[index, kept]))
            qp = self._qp(G, ALPHA[index, kept], nominal[i], lower, upper)
            u[i], state = self._solve_one(qp, nominal[i], f"robot {i}")
            codes[i] = _CODE[state]

    # ------------------------------------------------------------------ rows
    def _unseen_limits(
        self, scans: ArrayLike | Sequence[LaserScan], geometry: ScanGeometry | LaserScan | None
    ) -> FloatArray | None:
        """(N, 2) bounds (v_lo, v_hi) [m/s] that the unseen rule of
        :class:`~hnbf.LidarSafetyFilter` puts on each robot's v (±inf: none), or None when no
        scan has an unseen direction (or ``unseen="ignore"``)."""
        if self.unseen != "bound" or self.dynamics != "unicycle":
            return None
        from hnbf.robots.lidar import _coverage_of

        messages = list(scans) if isinstance(scans, Sequence) else []
        if messages and all(isinstance(scan, LaserScan) for scan in messages):
            typed = [scan for scan in messages if isinstance(scan, LaserScan)]
        else:
            if geometry is None:
                return None
            shared = ScanGeometry.of(geometry) if isinstance(geometry, LaserScan) else geometry
            typed = [shared.scan(row) for row in np.atleast_2d(np.asarray(scans, dtype=float))]
        limits = np.full((self.n_robots, 2), (-math.inf, math.inf))
        found = False
        for i, scan in enumerate(typed[: self.n_robots]):
            lidar = self._lidar(float(self.safe_distance[i]))
            bounds = lidar._unseen_limits(_coverage_of(scan, (0.0, 0.0, 0.0)), None)
            if bounds is not None:
                limits[i] = bounds
                found = True
        return limits if found else None

    def _lidar(self, distance: float) -> Any:
        lidar = self._lidars.get(distance)
        if lidar is None:
            from hnbf.robots.lidar import LidarSafetyFilter

            lidar = LidarSafetyFilter(
                self.nid_offset,
                distance,
                gamma=self.gamma,
                eps=self.eps,
                alpha=self.alpha,
                backend="dense",
            )
            self._lidars[distance] = lidar
        return lidar

    def _moving_points(
        self,
        points: Sequence[ArrayLike] | None,
        scans: ArrayLike | Sequence[LaserScan] | None,
        geometry: ScanGeometry | LaserScan | None,
        states: FloatArray,
        velocities: Sequence[ArrayLike] | None,
    ) -> tuple[list[FloatArray], FloatArray] | None:
        """(each robot's points, the (K, 2) stacked velocities) where some point moves:
        ``velocities`` when given, else the estimate of ``scan_velocities``; None when every
        point is static (the rows of the static world, bit for bit)."""
        N = self.n_robots
        typed = _typed_scans(scans)
        if velocities is None and (
            self.scan_velocities != "estimated" or typed is None or self.dynamics != "unicycle"
        ):
            return None
        if points is not None:
            sets, _ = self._point_sets(points)
        elif typed is not None:
            sets = [self._lidar(float(self.safe_distance[i]))._scan_points(scan)
                    for i, scan in enumerate(typed)]  # fmt: skip
        else:
            shared = ScanGeometry.of(geometry) if isinstance(geometry, LaserScan) else geometry
            if shared is None:
                return None
            sets = [shared.scan(row).points() for row in np.atleast_2d(np.asarray(scans, float))]
        if len(sets) != N:
            raise DimensionError(f"points, scans: got {len(sets)} sets, expected {N}")
        if velocities is not None:
            if len(velocities) != N:
                raise DimensionError(
                    f"velocities: got {len(velocities)} arrays, expected {N}: one (K_i, 2) "
                    "array of point velocities [m/s] per robot"
                )
            from hnbf.robots.lidar import _velocities

            speeds = [_velocities(v, s.shape[0]) for v, s in zip(velocities, sets, strict=True)]
        else:
            assert typed is not None
            speeds = [self._estimate(i, scan, sets[i], states[i]) for i, scan in enumerate(typed)]
        stacked = np.concatenate(speeds) if speeds else np.zeros((0, 2))
        if not stacked.any():
            return None
        return sets, stacked

    def _estimate(
        self, robot: int, scan: LaserScan, points: FloatArray, state: FloatArray
    ) -> FloatArray:
        """The velocities of ``points`` (robot ``robot``'s scan) from its previous stamped
        scan and the states as odometry; 0 for an unstamped or first scan. The same scan
        again gives the same velocities. A scan older than the stored one (a late message) gets
        0 and leaves the stored one in place, so that the next scan is estimated from the
        newest: its age is :meth:`filter`'s ``max_scan_age`` check, with ``time``."""
        stamp = scan.time
        last = self._last_scans[robot]
        if stamp is None:
            return np.zeros_like(points)
        if last is not None and last[0] == stamp:
            return last[3]
        if last is not None and stamp < last[0]:
            return np.zeros_like(points)
        speeds = np.zeros_like(points)
        if last is not None:
            from hnbf.robots.scan_velocity import estimate_point_velocities

            speeds = estimate_point_velocities(
                last[1], points, stamp - last[0], previous_pose=last[2], current_pose=state
            ).velocities
        self._last_scans[robot] = (stamp, points, state.copy(), speeds)
        return speeds

    def _obstacle_rows(
        self,
        points: Sequence[ArrayLike] | None,
        scans: ArrayLike | Sequence[LaserScan] | None,
        geometry: ScanGeometry | LaserScan | None,
        nominal: FloatArray,
    ) -> tuple[_Obstacles | None, BoolArray | None]:
        """Each robot's obstacle rows (None without obstacles) and the blind scans (None
        without scans)."""
        if scans is not None:
            rows, blind = self._scan_rows(scans, geometry, nominal)
            a1, a2, h, robot, _ = rows.flat
            return (rows.h_min, robot, a1, a2, h), blind
        if points is None or _no_points(points, self.n_robots):
            return None, None  # no point: the rows of points=None (h_i^obs = +inf)
        return self._point_rows(points), None

    def _point_rows(self, points: Sequence[ArrayLike]) -> _Obstacles:
        """The rows of every point, as :meth:`LidarSafetyFilter.filter` forms them: point z
        of robot i gives q = offset·e1 − z, h = ‖q‖² − d_i² [m²] and the row
        2 qx u_1 + 2·gain·qy u_2 ≥ −α(h) (offset = gain = l for the unicycle, 0 and 1 for a
        single integrator), and h_i^obs = min h (+inf without points). The almost-active
        selection is the composite's (:meth:`_compose`), within ε of min h_i^obs too."""
        sets, stacked = self._point_sets(points)
        sizes = [p.shape[0] for p in sets]
        robot = np.repeat(self._robots, sizes)
        d2 = self._obstacle_d2 if self._obstacle_d2.ndim == 0 else self._obstacle_d2[robot]
        qx, qy, h, h_min = point_values(stacked, sizes, self._offset, d2)
        qx *= 2.0
        qy *= 2.0 * self._gain
        return h_min, robot, qx, qy, h

    def _point_sets(self, points: Sequence[ArrayLike]) -> tuple[list[FloatArray], FloatArray]:
        """The N point sets as finite (K_i, 2) float64 arrays, and all of them stacked (one
        check for float64 arrays)."""
        N = self.n_robots
        if isinstance(points, list | tuple) and len(points) == N:
            for p in points:
                if not (
                    type(p) is np.ndarray and p.dtype == np.float64 and p.ndim == 2
                    and p.shape[1] == 2
                ):  # fmt: skip
                    break
            else:
                sets: list[FloatArray] = list(points)
                stacked = np.concatenate(sets)
                if not stacked.size or (
                    stacked.min() >= -MAX_COORDINATE and stacked.max() <= MAX_COORDINATE
                ):  # NaN fails both comparisons
                    return sets, stacked
        from hnbf.robots.batch import as_point_batch

        point_sets = as_point_batch(points)
        if len(point_sets) != N:
            raise DimensionError(f"points: got {len(point_sets)} point sets, expected {N}")
        return point_sets, np.concatenate(point_sets)

    def _scan_rows(
        self,
        scans: ArrayLike | Sequence[LaserScan],
        geometry: ScanGeometry | LaserScan | None,
        nominal: FloatArray,
    ) -> tuple[BatchRows, BoolArray]:
        """The rows of N scans and which of them are blind."""
        N = self.n_robots
        from hnbf.robots.batch import as_range_batch

        if self.dynamics != "unicycle":
            raise InvalidParameterError(
                "scans: got LIDAR scans for single integrators, expected points (world-"
                "aligned m − p_i) or the unicycle dynamics"
            )
        if is_scan_list(scans):
            assert isinstance(scans, list | tuple)
            if len(scans) != N:
                raise DimensionError(
                    f"scans: got {len(scans)} LaserScans, expected one per robot ({N})"
                )
            ranges, scan_geometry = stack_scans(scans, "scans")
        else:
            if geometry is None:
                raise InvalidParameterError(
                    "geometry: got None for an (N, K) range array, expected its ScanGeometry"
                )
            ranges = as_range_batch(scans)
            scan_geometry = (
                ScanGeometry.of(geometry) if isinstance(geometry, LaserScan) else geometry
            )
        if ranges.shape[0] != N:
            raise DimensionError(f"scans: got {ranges.shape[0]} scans, expected {N}")
        if scan_geometry.sensor_pose != (0.0, 0.0, 0.0):
            raise InvalidParameterError(
                "geometry: got a sensor off the axle, expected the LIDAR at the robot's "
                "reference point for the multi-robot filter (pass robot-frame points)"
            )
        blind = np.zeros(N, dtype=bool)
        parts: list[tuple[IntArray, BatchRows]] = []
        for group in self._groups:
            lidar = self._lidar(float(self.safe_distance[group[0]]))
            rows, usable = scan_rows(lidar, scan_geometry, ranges[group])
            blind[group] = blind_scans(lidar, scan_geometry, usable, nominal[group])
            parts.append((group, rows))
        return _merge(parts, N), blind

    def _compose(
        self, x: FloatArray, obstacles: _Obstacles | None, blind: BoolArray | None
    ) -> _Scene:
        """Pair barriers (N, N), per-robot composites and the almost-active rows."""
        # Points as complex numbers p = x + iy, with e = exp(iθ) and p = s + l e (NID).
        e: ComplexArray | None = None
        z = _as_complex(x)
        if self.dynamics == "unicycle":
            e = np.exp(x[:, 2] * _I)
            z = z + self.nid_offset * e
        received = self._received_z if self.mode == "decentralized" else None
        # (N, N) p_i − p_j (received p_j when decentralized) and h_ij (+inf on the diagonal).
        dz = z[:, None] - (z if received is None else received)
        H = np.abs(dz)
        H *= H
        H -= self._d2
        if obstacles is None and received is None:  # h_i = min_j h_ij, formed when read
            empty = self._empty
            return _Scene(e, dz, H, None, self._empty_robot, empty, empty, empty,
                          self._no_rows, None, self.eps)  # fmt: skip
        pair_min = _min(H, axis=1)
        composite = pair_min if obstacles is None else np.minimum(obstacles[0], pair_min)
        # The almost-active threshold h_i + ε (a blind robot's from its pairs alone).
        reach = composite + self.eps
        if blind is not None and blind.any():
            reach[blind] = pair_min[blind] + self.eps
            composite = composite.copy()
            composite[blind] = math.nan  # a blind scan's h is unknown
        if obstacles is None:
            empty = self._empty
            robot, a1, a2, h_o, keep = self._empty_robot, empty, empty, empty, self._no_rows
        else:
            _, robot, a1, a2, h_o = obstacles
            keep = h_o <= reach[robot]
            if blind is not None:
                keep &= ~blind[robot]  # a stopped robot's own rows are not solved
        # The pair {i, j} is kept (in _rows) when h_ij ≤ max(h_i, h_j) + ε, with h_ij =
        # min(h_ij, h_ji) when decentralized (the received points make the two differ).
        if received is not None:
            H = np.minimum(H, H.T)
        return _Scene(e, dz, H, reach, robot, a1, a2, h_o, keep, composite, self.eps)

    def _rows(self, scene: _Scene) -> _Rows:
        """The flat rows of ``scene`` (built once)."""
        if scene.rows is not None:
            return scene.rows
        robot, a1, a2, h_o, keep = scene.robot, scene.a1, scene.a2, scene.h_o, scene.keep
        alpha_o, slack_o = scene.alpha_o, scene.slack_o
        if not keep.all():
            robot, a1, a2, h_o = robot[keep], a1[keep], a2[keep], h_o[keep]
            alpha_o = None if alpha_o is None else alpha_o[keep]
            slack_o = None if slack_o is None else slack_o[keep]
        values = scene.H.reshape(-1)[self._upper_flat]
        h, reach = scene.composite()
        kept = np.flatnonzero(values <= np.maximum(reach[self._iu], reach[self._ju]))
        P = kept.size
        if not P:
            empty = self._empty
            scene.rows = _Rows(robot, a1, a2, h_o, self._empty_robot, self._empty_robot,
                               empty, empty, empty, empty, empty, h, alpha_o, empty,
                               slack_o)  # fmt: skip
            return scene.rows
        pi, pj = self._iu[kept], self._ju[kept]
        # Both sides at once: entries < P are (i, p_i − p_j), the others (j, p_j − p_i).
        side = np.concatenate((pi, pj))
        g1, g2 = self._side_gains(scene.dz, scene.e, side, np.concatenate((pj, pi)))
        pair_h = values[kept]
        scene.rows = _Rows(robot, a1, a2, h_o, pi, pj, pair_h, g1[:P], g2[:P], g1[P:], g2[P:],
                           h, alpha_o, None, slack_o)  # fmt: skip
        return scene.rows

    def _settled(self, scene: _Scene, nominal: FloatArray) -> bool:
        """Whether u_nom meets every kept obstacle row, every pair row (kept or not: a
        sufficient test) and the bounds, so that it solves every QP (the one centralized QP
        or each robot's), checked on the (N, N) arrays without forming rows.

        The pair row's slack at u_nom is 2 (p_i − p_j)ᵀ(ṗ_i − ṗ_j) + α(h_ij) (centralized)
        or 2 (p_i − p̂_j)ᵀṗ_i + α(h_ij)/2 (each robot's half), with ṗ_i = R(θ_i) L⁻¹ u_i
        the NID point's velocity [m/s] (u_i for a single integrator); for the cubic α = γh³
        the slack is divided by γ/2 (γ/4), and the test is slack' + h³ ≥ 0."""
        if self._bounded and not _all(
            np.greater_equal(nominal, self._lower_n) & np.less_equal(nominal, self._upper_n),
            axis=None,
        ):
            return False
        if scene.robot.size:
            u1, u2 = nominal[:, 0], nominal[:, 1]
            scene.alpha_o = self._alpha(scene.h_o)
            slack = scene.a1 * u1[scene.robot]
            slack += scene.a2 * u2[scene.robot]
            slack += scene.alpha_o
            scene.slack_o = slack
            if not _min(slack, axis=None, where=scene.keep, initial=math.inf) >= 0.0:  # NaN fails
                return False
        # ṗ = e (v + i l ω) for the NID point, u_1 + i u_2 for a single integrator.
        w = nominal @ self._to_complex  # divided by γ/2 or γ/4 for the cubic
        if scene.e is not None:
            w *= scene.e
        if self.mode == "decentralized":
            slack = (scene.dz * w.conj()[:, None]).real
        else:
            dw = w[:, None] - w
            slack = (scene.dz * dw.conj()).real
        H = scene.H
        if self._cubic and self._recovery and not _min(H, axis=None) >= 0.0:
            return False  # a pair inside d: below 0 α is min(γh³, κh), not the halved test's
        if self._cubic:
            cube = H * H
            cube *= H
            slack += cube
        else:
            slack *= 4.0 if self.mode == "decentralized" else 2.0
            slack += self._alpha(H)
        return bool(_min(slack, axis=None) >= 0.0)

    def _alpha(self, h: FloatArray) -> FloatArray:
        """α(h) entry by entry: γh³ in place, a vectorising α on the array, any other α on
        each float (+inf stays +inf: a padding or diagonal entry never binds)."""
        with np.errstate(over="ignore", invalid="ignore"):
            if self._cubic:
                values = self.gamma * h * h * h
                if self._recovery:
                    assert isinstance(self.alpha, Power)
                    self.alpha.recover(h, values)
                return values
            if self._vectorised:
                values = np.asarray(self.alpha(h), dtype=np.float64)  # type: ignore[arg-type]
            else:
                alpha = self.alpha
                flat = h.reshape(-1).tolist()
                values = np.array([alpha(v) for v in flat], dtype=np.float64).reshape(h.shape)
            return np.where(h == math.inf, math.inf, values)

    # ------------------------------------------------------------------ solving
    def _bounds(self, halt: CodeArray | None) -> tuple[FloatArray, FloatArray]:
        """(N, 2) lower and upper bounds; a stopped robot's are its stop."""
        if halt is None:
            return self._lower_n, self._upper_n
        stopped = halt >= 0
        lower, upper = self._lower_n.copy(), self._upper_n.copy()
        lower[stopped] = self._stop
        upper[stopped] = self._stop
        return lower, upper

    def _start(
        self, nominal: FloatArray, halt: CodeArray | None, constrained: IntArray
    ) -> tuple[FloatArray, CodeArray]:
        """u = u_nom and the codes ``"optimal"`` for the robots in ``constrained`` (else
        ``"unconstrained"``), with the stopped robots at their stop and their code."""
        u = nominal.copy()
        codes = np.full(self.n_robots, UNCONSTRAINED, dtype=np.int8)
        codes[constrained] = OPTIMAL
        if halt is not None:
            stopped = halt >= 0
            u[stopped] = self._stop
            codes[stopped] = halt[stopped]
        return u, codes

    def _alphas(self, rows: _Rows) -> tuple[FloatArray, FloatArray]:
        """α(h) of the obstacle rows and of the pairs of ``rows``, computed once."""
        if rows.alpha_o is None:
            rows.alpha_o = self._alpha(rows.h_o)
        if rows.alpha_p is None:
            rows.alpha_p = self._alpha(rows.pair_h)
        return rows.alpha_o, rows.alpha_p

    def _decentralized(
        self, rows: _Rows, nominal: FloatArray, halt: CodeArray | None
    ) -> tuple[FloatArray, CodeArray, str]:
        """Each robot's own QP: its obstacle rows and its half of each pair row."""
        alpha_o, alpha_p = self._alphas(rows)
        half = 0.5 * alpha_p
        robot = np.concatenate((rows.robot, rows.pi, rows.pj))
        a1 = np.concatenate((rows.a1, rows.gi1, rows.gj1))
        a2 = np.concatenate((rows.a2, rows.gi2, rows.gj2))
        alpha = np.concatenate((alpha_o, half, half))
        if rows.pi.size:
            order = np.argsort(robot, kind="stable")
            robot, a1, a2, alpha = robot[order], a1[order], a2[order], alpha[order]
        u, codes = self._start(nominal, halt, robot)
        slack_o = None if rows.pi.size else rows.slack_o
        bad, slack = _unsettled(robot, a1, a2, alpha, nominal, self._lower_n, self._upper_n,
                                slack_o)  # fmt: skip
        if halt is not None:
            bad &= halt < 0
        if bad.any():
            self._singles((robot, a1, a2, alpha, slack), nominal, np.flatnonzero(bad), u, codes)
        return u, codes, "batched planar"

    def _singles(
        self, flat: _Flat, nominal: FloatArray, robots: IntArray, u: FloatArray, codes: CodeArray
    ) -> None:
        """Solve the two-input QPs of ``robots`` (ascending) on their rows (``flat``, ``robot``
        ascending); writes ``u`` and ``codes``. Up to :data:`SMALL_BLOCK` robots are one
        block-diagonal QP for DAQP on the raw arrays (the batched kernel's fixed cost is
        larger); more, or a block DAQP does not solve, go through the batched kernel, and
        the robots it leaves one by one through the exact dense method and the policy."""
        if robots.size <= SMALL_BLOCK and self._block_backend == "daqp":
            group = np.zeros(self.n_robots, dtype=bool)
            group[robots] = True
            qp, _ = self._block_qp(flat, None, robots, group, nominal, self._lower_n,
                                   self._upper_n)  # fmt: skip
            command, _ = solve(qp, "daqp", self._solver(qp.q.shape[0], "daqp")[1])
            if command is not None:
                u[robots] = command.reshape(-1, 2)
                return
        self._batched(flat, nominal, robots, self.lower, self.upper, u, codes)

    def _blocks(
        self, rows: _Rows, nominal: FloatArray, halt: CodeArray | None
    ) -> tuple[FloatArray, CodeArray, str]:
        """The centralized QP by its independent blocks (exact). A robot without a kept pair
        is its own block, solved by the batched kernel; the paired robots form blocks, the
        connected groups of the kept pairs. A block whose robots' u_nom meet all its rows and
        bounds is solved by u_nom; the others are one QP (their groups do not interact, so
        its optimum is each group's); only an infeasible one is split into its groups, to
        relax each on its own."""
        lower, upper = self._bounds(halt)
        u, codes = self._start(nominal, halt, np.concatenate((rows.robot, rows.pi, rows.pj)))
        alpha_o, alpha_p = self._alphas(rows)
        slack_o = rows.slack_o if halt is None else None
        bad, slack = _unsettled(rows.robot, rows.a1, rows.a2, alpha_o, nominal, lower, upper,
                                slack_o)  # fmt: skip
        flat = (rows.robot, rows.a1, rows.a2, alpha_o, slack)
        self._solve_open(flat, rows, alpha_p, nominal, lower, upper, bad, halt, u, codes,
                         self._singles, split=True)  # fmt: skip
        if rows.pi.size:
            return u, codes, f"batched planar + {self._block_backend}"
        return u, codes, "batched planar"

    def _solve_open(
        self,
        flat: _Flat,
        pairs: _Rows,
        alpha_p: FloatArray,
        nominal: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        bad: BoolArray,
        halt: CodeArray | None,
        u: FloatArray,
        codes: CodeArray,
        singles: Callable[[_Flat, FloatArray, IntArray, FloatArray, CodeArray], None],
        *,
        split: bool,
    ) -> None:
        """The QPs of the centralized blocks that u_nom does not solve: ``bad`` marks the
        robots whose one-robot rows (``flat``) or bounds u_nom violates; a violated joint
        pair row of ``pairs`` (≥ −``alpha_p``) marks both its robots. A marked robot without a
        pair (and not stopped by ``halt``) is a single QP (``singles``), the others the
        connected groups of the pairs (:meth:`_groups_qp`). Writes ``u`` and ``codes``."""
        pi, pj = pairs.pi, pairs.pj
        pair_slack = self._empty
        if pi.size:
            u1, u2 = nominal[:, 0], nominal[:, 1]
            pair_slack = pairs.gi1 * u1[pi]
            pair_slack += pairs.gi2 * u2[pi]
            pair_slack += pairs.gj1 * u1[pj]
            pair_slack += pairs.gj2 * u2[pj]
            pair_slack += alpha_p
            violated = ~(pair_slack >= 0.0)  # NaN is violated
            bad[pi[violated]] = True
            bad[pj[violated]] = True
        if not bad.any():
            return
        paired = np.zeros(self.n_robots, dtype=bool)
        paired[pi] = True
        paired[pj] = True
        single = bad & ~paired
        if halt is not None:
            single &= halt < 0
        if single.any():
            singles(flat, nominal, np.flatnonzero(single), u, codes)
        group = bad & paired
        if group.any():
            self._groups_qp(flat, pairs, alpha_p, pair_slack, nominal, lower, upper, halt,
                            group, u, codes, split)  # fmt: skip

    def _groups_qp(
        self,
        flat: _Flat,
        pairs: _Rows,
        alpha_p: FloatArray,
        pair_slack: FloatArray,
        nominal: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        halt: CodeArray | None,
        group: BoolArray,
        u: FloatArray,
        codes: CodeArray,
        split: bool,
    ) -> None:
        """One QP over the connected groups of the pairs that hold a robot of ``group``; if
        its solver finds no answer, the policy decides: per group (``split``, each relaxed
        on its own) or for all of them at once with the exact dense method."""
        pi, pj = pairs.pi, pairs.pj
        group = _connected(group, pi, pj)
        robots = np.flatnonzero(group)
        block = (pairs, alpha_p, pair_slack)
        backend = self._block_backend
        qp, z_nom = self._block_qp(flat, block, robots, group, nominal, lower, upper)
        command, _ = solve(qp, backend, self._solver(qp.q.shape[0], backend)[1])
        if command is not None:
            u[robots] = command.reshape(-1, 2)
            return
        if not split:
            command, state = self._solve_one(qp, z_nom, f"robots {robots.tolist()}")
            u[robots] = command.reshape(-1, 2)
            codes[robots] = _CODE[state]
            return
        left = group.copy()
        while left.any():  # each connected group, by its lowest robot
            mine = np.zeros(self.n_robots, dtype=bool)
            mine[int(np.argmax(left))] = True
            mine = _connected(mine, pi, pj)
            left &= ~mine
            members = np.flatnonzero(mine)
            qp, z_nom = self._block_qp(flat, block, members, mine, nominal, lower, upper)
            command, state = self._solve_one(qp, z_nom, f"robots {members.tolist()}", backend)
            u[members] = command.reshape(-1, 2)
            codes[members] = (
                _CODE[state]
                if halt is None
                else np.where(halt[members] >= 0, halt[members], _CODE[state])
            )

    def _block_qp(
        self,
        flat: _Flat,
        block: tuple[_Rows, FloatArray, FloatArray] | None,
        robots: IntArray,
        group: BoolArray,
        nominal: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> tuple[SafetyQP, FloatArray]:
        """The dense QP of ``robots`` (ascending, marked in ``group``) with their one-robot
        rows of ``flat`` and the pair rows of ``block`` (the pairs, their α and slack at
        u_nom) among them, G u ≤ h over their inputs, and its u_nom."""
        robot, a1, a2, alpha, slack = flat
        local = np.full(self.n_robots, -1, dtype=np.intp)
        local[robots] = np.arange(robots.size)
        mine = group[robot]
        slack = slack[mine]
        if block is None:
            G, h = _triplets(robot[mine], a1[mine], a2[mine], alpha[mine], local)
        else:
            pairs, alpha_p, pair_slack = block
            inside = group[pairs.pi]
            G, h = _triplets(robot[mine], a1[mine], a2[mine], alpha[mine], local, pairs,
                             alpha_p, inside=inside)  # fmt: skip
            slack = np.concatenate((slack, pair_slack[inside]))
        u_group = nominal[robots]
        z_nom = u_group.reshape(-1)
        lb, ub = lower[robots].reshape(-1), upper[robots].reshape(-1)
        # When the stop z = 0 is feasible (every h = α(h_i) ≥ 0, 0 within the bounds), the
        # optimum lies in the ball ‖W(z − z_nom)‖ ≤ ‖W z_nom‖; a row that holds on all of it
        # cannot be active and is left out (exactly, as in hnbf.robots.batch).
        if (lb <= 0.0).all() and (ub >= 0.0).all() and (h >= 0.0).all():
            scaled = u_group * self._weight_diagonal
            radius = math.sqrt(float(np.einsum("ij,ij->", scaled, scaled)))
            squares = G * G
            squares[:, 1::2] *= self._inverse_square
            keep = within_ball(slack, np.sqrt(squares.sum(axis=1)), radius)
            if not keep.all():
                G, h = G[keep], h[keep]
        return self._qp(G, h, z_nom, lb, ub), z_nom

    def _whole(
        self, rows: _Rows, nominal: FloatArray, halt: CodeArray | None
    ) -> tuple[FloatArray, CodeArray, str]:
        """The one centralized QP over all 2N inputs (sparse rows for the sparse backends)."""
        from scipy import sparse

        N = self.n_robots
        lower, upper = self._bounds(halt)
        alpha_o, alpha_p = self._alphas(rows)
        G, h = _triplets(rows.robot, rows.a1, rows.a2, alpha_o, None, rows, alpha_p,
                         sparse_shape=2 * N)  # fmt: skip
        P = sparse.block_diag([self._P] * N, format="csc")
        z_nom = nominal.reshape(-1)
        q = -(P @ z_nom)
        lb, ub = lower.reshape(-1), upper.reshape(-1)
        sparse_input = self.backend in SPARSE_BACKENDS
        has_rows = G.shape[0] > 0
        rows_h = h if has_rows else None
        if sparse_input:
            qp = SafetyQP(P, q, G if has_rows else None, rows_h, lb, ub)
        else:
            qp = SafetyQP(P.toarray(), q, G.toarray() if has_rows else None, rows_h, lb, ub)
        command, _ = solve(qp, self.backend)
        _, codes = self._start(nominal, None, np.concatenate((rows.robot, rows.pi, rows.pj)))
        if command is None:
            # No barrier row: G = None, so the policy's "always feasible" rule applies.
            dense = SafetyQP(qp.P if not sparse_input else P.toarray(), q,
                             G.toarray() if has_rows else None, rows_h, lb, ub)  # fmt: skip
            active = ActiveSet.lazy(math.nan, dense.rows, _unknown_rows(dense.rows, 2 * N))
            relaxed = policy.infeasible(
                dense, active=active, u_nominal=z_nom, policy=self.on_infeasible,
                backend=self.backend, solve_time=0.0, where=f"{N} robots",
            )  # fmt: skip
            command = relaxed.u
            codes[:] = _CODE[relaxed.status]
        if halt is not None:
            stopped = halt >= 0
            codes[stopped] = halt[stopped]
        return np.asarray(command, dtype=np.float64).reshape(N, 2), codes, self.backend

    def _qp(
        self,
        G: FloatArray,
        h: FloatArray,
        nominal: FloatArray,
        lower: FloatArray | None,
        upper: FloatArray | None,
    ) -> SafetyQP:
        """QP of ``m/2`` robots: ½uᵀPu + qᵀu, G u ≤ h, bounds (dense arrays)."""
        P = self._solver(nominal.shape[0], "none")[0]
        q = -P @ nominal
        if not G.shape[0]:
            return SafetyQP(P, q, None, None, lower, upper)
        return SafetyQP(P, q, G, h, lower, upper)

    def _solve_one(
        self, qp: SafetyQP, nominal: FloatArray, where: str, backend: str = "dense"
    ) -> tuple[FloatArray, str]:
        """One QP through the pipeline: solve, then :func:`policy.conclude` (the one tail)."""
        command, solve_time = solve(qp, backend, self._solver(qp.q.shape[0], backend)[1])
        rows = qp.rows
        active = ActiveSet.lazy(math.nan, rows, _unknown_rows(rows, qp.q.shape[0]))
        concluded = policy.conclude(
            qp, command, active=active, u_nominal=nominal, policy=self.on_infeasible,
            backend=backend, solve_time=solve_time, where=where,
        )  # fmt: skip
        return concluded.u, concluded.status

    def _solver(self, m: int, backend: str) -> tuple[FloatArray, Any]:
        """The Hessian of ``m/2`` robots and its raw-array solver (``"dense"`` or ``"daqp"``;
        None for another backend), kept per size."""
        key = (m, backend)
        cached = self._solvers.get(key)
        if cached is None:
            P = np.kron(np.eye(m // 2), self._P)
            cached = self._solvers[key] = (P, direct_solver(backend, P))
        return cached


def _as_complex(a: FloatArray) -> ComplexArray:
    """The first two columns (x, y) of ``a`` as x + iy (a view when they are contiguous)."""
    if a.strides[1] == a.itemsize:
        view: ComplexArray = a[:, :2].view(np.complex128)[:, 0]
        return view
    return a[:, 0] + 1j * a[:, 1]


def _checked(value: ArrayLike, name: str, shape: tuple[int, int]) -> FloatArray:
    """``value`` as a finite float64 array of ``shape`` (one sum for a float64 array: in
    Python floats up to :data:`_SMALL` entries, where the reduction's fixed cost is more)."""
    if type(value) is np.ndarray and value.dtype == _FLOAT64 and value.shape == shape:
        total = sum(value.ravel().tolist()) if value.size <= _SMALL else _sum(value, axis=None)
        if math.isfinite(total):  # NaN, ±inf (or an overflow, then checked one by one)
            return value
    return as_matrix(value, name, shape)


def _no_points(points: Sequence[ArrayLike], N: int) -> bool:
    """Whether ``points`` is N empty (0, 2) float64 arrays (a list or tuple; no row at all)."""
    if (type(points) is not list and type(points) is not tuple) or len(points) != N:
        return False
    for p in points:
        if type(p) is not np.ndarray or p.shape != (0, 2) or p.dtype != _FLOAT64:
            return False
    return True


def _unsettled(
    robot: IntArray,
    a1: FloatArray,
    a2: FloatArray,
    alpha: FloatArray,
    nominal: FloatArray,
    lower: FloatArray,
    upper: FloatArray,
    slack: FloatArray | None = None,
) -> tuple[BoolArray, FloatArray]:
    """(N,) whether u_nom of a robot violates one of its rows a1 u_1 + a2 u_2 ≥ −alpha (flat)
    or a bound, the robots whose QP is not solved by u_nom; and each row's slack at u_nom,
    a1 u_1 + a2 u_2 + alpha (``slack`` when it was computed already)."""
    with np.errstate(invalid="ignore"):
        bad: BoolArray = np.asarray(((nominal < lower) | (nominal > upper)).any(axis=1))
        if slack is None:
            slack = a1 * nominal[robot, 0]
            slack += a2 * nominal[robot, 1]
            slack += alpha
        if robot.size:
            bad[robot[~(slack >= 0.0)]] = True  # NaN is violated
    return bad, slack


def _connected(group: BoolArray, pi: IntArray, pj: IntArray) -> BoolArray:
    """``group`` (N,) grown to the connected groups of the pairs (pi, pj) that hold one of its
    robots: one pass per step of their diameter (at tens to a thousand robots faster than
    ``scipy.sparse.csgraph.connected_components``, whose fixed cost is about 80 µs)."""
    group = group.copy()
    count = int(np.count_nonzero(group))
    while True:
        touch = group[pi] | group[pj]
        group[pi[touch]] = True
        group[pj[touch]] = True
        grown = int(np.count_nonzero(group))
        if grown == count:
            return group
        count = grown


def _triplets(
    robot: IntArray,
    a1: FloatArray,
    a2: FloatArray,
    alpha_o: FloatArray,
    local: IntArray | None,
    pairs: _Rows | None = None,
    alpha_p: FloatArray | None = None,
    sparse_shape: int | None = None,
    inside: BoolArray | None = None,
) -> tuple[Any, FloatArray]:
    """G u ≤ h of the one-robot rows a1 u_1 + a2 u_2 ≥ −alpha_o and the pair rows of
    ``pairs`` (≥ −alpha_p; those marked in ``inside``, None for all) over the 2n inputs of
    the robots (``local``: each robot's index in them, None for all N): dense, or
    ``scipy.sparse`` CSC with ``sparse_shape`` = 2N."""
    pi = pj = robot[:0]
    gains: tuple[FloatArray, ...] = ()
    if pairs is not None:
        pi, pj = pairs.pi, pairs.pj
        gains = (pairs.gi1, pairs.gi2, pairs.gj1, pairs.gj2)
        if inside is not None:
            pi, pj, gains = pi[inside], pj[inside], tuple(g[inside] for g in gains)
            alpha_p = None if alpha_p is None else alpha_p[inside]
    if local is not None:
        robot, pi, pj = local[robot], local[pi], local[pj]
    K, P = robot.size, pi.size
    r = np.repeat(np.arange(K), 2)
    c = np.column_stack((2 * robot, 2 * robot + 1)).reshape(-1)
    v = -np.column_stack((a1, a2)).reshape(-1)
    h = alpha_o
    if pairs is not None and alpha_p is not None and P:
        r = np.concatenate((r, np.repeat(np.arange(K, K + P), 4)))
        c = np.concatenate(
            (c, np.column_stack((2 * pi, 2 * pi + 1, 2 * pj, 2 * pj + 1)).reshape(-1))
        )
        v = np.concatenate((v, -np.column_stack(gains).reshape(-1)))
        h = np.concatenate((alpha_o, alpha_p))
    if sparse_shape is not None:
        from scipy import sparse

        return sparse.csc_matrix((v, (r, c)), shape=(K + P, sparse_shape)), h
    n = 0 if local is None else int(local.max(initial=-1)) + 1
    G = np.zeros((K + P, 2 * n))
    G[r, c] = v
    return G, h


def _merge(parts: list[tuple[IntArray, BatchRows]], N: int) -> BatchRows:
    """Rows of robot groups, in robot order."""
    if len(parts) == 1 and parts[0][0].size == N:
        return parts[0][1]
    width = max((rows.a1.shape[1] for _, rows in parts), default=0)
    a1 = np.zeros((N, width))
    a2 = np.zeros((N, width))
    h = np.full((N, width), math.inf)
    h_min = np.full(N, math.inf)
    count = np.zeros(N, dtype=np.intp)
    for group, rows in parts:
        w = rows.a1.shape[1]
        a1[group, :w], a2[group, :w], h[group, :w] = rows.a1, rows.a2, rows.h
        h_min[group], count[group] = rows.h_min, rows.count
    return BatchRows(a1, a2, h, h_min, count)


def _unknown_rows(count: int, n: int) -> Any:
    """The loader of an ActiveSet whose rows the multi-robot result does not expose."""

    def load() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
        return np.zeros(count), np.zeros((count, n)), np.zeros(count), ((),) * count

    return load


def _per_robot_bounds(
    input_bounds: tuple[ArrayLike, ArrayLike] | None, N: int
) -> tuple[FloatArray, FloatArray] | None:
    """Per-robot (N, 2) lower and upper input bounds, or None for shared 2-vectors (or none).

    Raises:
        DimensionError: for a two-dimensional bound that is not (N, 2), or one shared and
            one per-robot bound.
        InvalidParameterError: for NaN, or lower > upper for a robot.
    """
    if input_bounds is None:
        return None
    try:
        lower_raw, upper_raw = input_bounds
    except (TypeError, ValueError):
        return None  # input_bounds_arrays names the problem
    lower = np.array(lower_raw, dtype=np.float64)
    upper = np.array(upper_raw, dtype=np.float64)
    if lower.ndim < 2 and upper.ndim < 2:
        return None
    for name, array in (("lower", lower), ("upper", upper)):
        if array.shape != (N, 2):
            raise DimensionError(
                f"input_bounds {name}: got shape {array.shape}, expected (2,) for bounds "
                f"shared by every robot or ({N}, 2) for per-robot bounds (both alike)"
            )
        if np.isnan(array).any():
            raise InvalidParameterError(f"input_bounds {name}: got NaN in {array.tolist()}")
    wrong = np.flatnonzero((lower > upper).any(axis=1)).tolist()
    if wrong:
        raise InvalidParameterError(
            f"input_bounds: robots {wrong} have lower > upper, expected lower ≤ upper for "
            "every robot and input"
        )
    return lower, upper


def _cooperative(cooperative: ArrayLike | None, N: int) -> BoolArray:
    """(N,) whether each robot applies the filter (None: all of them).

    Raises:
        DimensionError: for a shape other than (N,).
        InvalidParameterError: for entries that are not booleans.
    """
    if cooperative is None:
        return np.ones(N, dtype=bool)
    flags = np.asarray(cooperative)
    if flags.shape != (N,):
        raise DimensionError(
            f"cooperative: got shape {flags.shape}, expected ({N},) booleans (one per robot)"
        )
    if flags.dtype != np.bool_:
        raise InvalidParameterError(
            f"cooperative: got dtype {flags.dtype}, expected booleans (True: the robot "
            "applies the filter, False: it ignores it)"
        )
    out: BoolArray = flags.copy()
    return out


def _typed_scans(scans: ArrayLike | Sequence[LaserScan] | None) -> list[LaserScan] | None:
    """``scans`` as a list of LaserScans, or None for a range array (or no scans)."""
    if scans is None or not isinstance(scans, Sequence):
        return None
    messages = list(scans)
    if messages and all(isinstance(scan, LaserScan) for scan in messages):
        return [scan for scan in messages if isinstance(scan, LaserScan)]
    return None
