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
from collections.abc import Sequence
from functools import partial
from time import perf_counter
from typing import Any, Literal

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_matrix, as_positive, as_scalar, as_vector
from hnbf.core.barriers import Barrier, PointSetBarrier, all_of
from hnbf.core.class_k import (
    DEFAULT_RECOVERY,
    ClassKFunction,
    Power,
    as_class_k,
    cubic,
    vectorises,
)
from hnbf.core.filtering import policy
from hnbf.core.filtering.relaxation import InfeasiblePolicy
from hnbf.core.filtering.solve import installed
from hnbf.core.hybrid import HybridBarrier, Jump
from hnbf.core.sampled import SampledData, sampled_data
from hnbf.core.synthesis import input_bounds_arrays
from hnbf.errors import DimensionError, InvalidParameterError, JumpWarning, SwitchingError
from hnbf.robots.batch import ScanGeometry
from hnbf.robots.fleet import groups, obstacles, pairs, robust, singles
from hnbf.robots.fleet.groups import SPARSE_BACKENDS
from hnbf.robots.fleet.result import (
    BLIND,
    STALE,
    MultiRobotResult,
)
from hnbf.robots.fleet.result import OPTIMAL as OPTIMAL
from hnbf.robots.fleet.result import RECOVERING as RECOVERING
from hnbf.robots.fleet.result import RELAXED as RELAXED
from hnbf.robots.fleet.result import UNCONSTRAINED as UNCONSTRAINED
from hnbf.robots.fleet.scene import (
    _FLOAT64,
    _SMALL,
    BoolArray,
    CodeArray,
    ComplexArray,
    _as_complex,
    _sum,
)
from hnbf.robots.fleet.scene import IntArray as IntArray
from hnbf.robots.fleet.singles import SMALL_BLOCK as SMALL_BLOCK
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar import (
    DEFAULT_MAX_SCAN_AGE,
    UnseenPolicy,
    unseen_policy,
)

# Imported "as" themselves: names this module held before its parts moved to hnbf.robots.fleet.
__all__ = ["DEFAULT_MAX_MESSAGE_AGE", "SPARSE_BACKENDS", "MultiRobotFilter", "MultiRobotResult"]

Dynamics = Literal["unicycle", "single_integrator"]
Mode = Literal["centralized", "decentralized"]

DEFAULT_MAX_MESSAGE_AGE = 0.5
"""Default ``max_message_age`` [s]: 2.5 periods of 5 Hz position messages (the rate of
``LidarSafetyFilter``'s default ``max_scan_age``), so one dropped message is tolerated and
two are not."""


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
    # (hnbf.robots.fleet.robust)
    _motion_bounds = robust._motion_bounds
    _check_bounds_needed = robust._check_bounds_needed
    _robust_filter = robust._robust_filter
    _pair_decay = robust._pair_decay
    _robust_rows = robust._robust_rows
    _robust_obstacles = robust._robust_obstacles
    _obstacle_decay = robust._obstacle_decay
    _robust_solve = robust._robust_solve
    _robust_singles = robust._robust_singles

    # ------------------------------------------------------------------ rows
    # The obstacle rows (hnbf.robots.fleet.obstacles).
    _unseen_limits = obstacles._unseen_limits
    _lidar = obstacles._lidar
    _moving_points = obstacles._moving_points
    _estimate = obstacles._estimate
    _obstacle_rows = obstacles._obstacle_rows
    _point_rows = obstacles._point_rows
    _point_sets = obstacles._point_sets
    _scan_rows = obstacles._scan_rows
    # The pair rows (hnbf.robots.fleet.pairs).
    _points = pairs._points
    _composite = pairs._composite
    _compose = pairs._compose
    _rows = pairs._rows
    _settled = pairs._settled
    _alpha = pairs._alpha
    _side_gains = pairs._side_gains

    # ------------------------------------------------------------------ solving
    # Each robot's own QP (hnbf.robots.fleet.singles).
    _decentralized = singles._decentralized
    _singles = singles._singles
    _batched = singles._batched
    # The centralized QP (hnbf.robots.fleet.groups).
    _bounds = groups._bounds
    _start = groups._start
    _alphas = groups._alphas
    _blocks = groups._blocks
    _solve_open = groups._solve_open
    _groups_qp = groups._groups_qp
    _block_qp = groups._block_qp
    _whole = groups._whole
    _qp = groups._qp
    _solve_one = groups._solve_one
    _solver = groups._solver


def _checked(value: ArrayLike, name: str, shape: tuple[int, int]) -> FloatArray:
    """``value`` as a finite float64 array of ``shape`` (one sum for a float64 array: in
    Python floats up to :data:`_SMALL` entries, where the reduction's fixed cost is more)."""
    if type(value) is np.ndarray and value.dtype == _FLOAT64 and value.shape == shape:
        total = sum(value.ravel().tolist()) if value.size <= _SMALL else _sum(value, axis=None)
        if math.isfinite(total):  # NaN, ±inf (or an overflow, then checked one by one)
            return value
    return as_matrix(value, name, shape)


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
