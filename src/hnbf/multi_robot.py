"""Multi-robot collision avoidance with hybrid nonsmooth barrier functions.

N robots, unicycles with the near-identity point p_i = s_i + l R(θ_i) e1 (Sec. IV-A) or single
integrators with p_i their position, keep apart and clear of their own obstacles:

* **pairs**: h_ij = ‖p_i − p_j‖² − d_ij², with ḣ_ij = 2 (p_i − p_j)ᵀ(ṗ_i − ṗ_j) and
  ṗ_i = R(θ_i) L⁻¹ u_i (unicycle, L⁻¹u = (v, l ω)) or ṗ_i = u_i. In robot i's frame,
  2 (p_i − p_j)ᵀ ṗ_i = 2 q_ijᵀ L⁻¹ u_i with q_ij = R(−θ_i)(p_i − p_j): the row of an obstacle
  point at p_j (:mod:`hnbf.lidar`).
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
  (:meth:`MultiRobotFilter.communicate`).

Two modes:

* ``"centralized"``: one QP over all 2N inputs, min Σ_i ‖G_i(u_i − u_nom,i)‖² subject to every
  kept obstacle row, every kept pair row 2 (p_i − p_j)ᵀ(ṗ_i − ṗ_j) ≥ −α(h_ij) and the input
  bounds. Its rows are sparse (each touches one or two robots). ``backend="auto"`` solves it
  exactly by its independent blocks: robots without a kept pair by the batched planar kernel
  (:func:`hnbf.batch.solve_rows`), each connected group of paired robots as one QP (DAQP on
  the raw arrays when installed, else the dense method); any other ``backend`` solves the one
  QP over all 2N inputs with ``scipy.sparse`` rows (clarabel, piqp, osqp, proxsuite) or dense
  arrays (the dense solvers).
* ``"decentralized"``: each robot solves its own two-input QP. The pair constraint is split
  as in the decentralized safety barrier certificates of Wang, Ames & Egerstedt (IEEE T-RO
  33(3), 2017, Sec. IV-B, the certificates of the Robotarium): robot i takes half,
  2 (p_i − p_j)ᵀ ṗ_i ≥ −α(h_ij)/2, robot j the other half, so that their sum is the pair
  constraint whenever both hold. All N QPs go through the batched kernel at once.

Statuses follow :data:`hnbf.filtering.result.Status`; an infeasible QP goes through
:func:`hnbf.filtering.policy.infeasible` (relaxation or :class:`~hnbf.InfeasibleError`), and a
blind scan stops its robot (:func:`hnbf.filtering.policy.stop_command`), which the other robots
see as a robot that does not move.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_matrix, as_scalar, as_vector
from hnbf.barriers import ActiveSet, Barrier, PointSetBarrier, all_of
from hnbf.batch import (
    BatchRows,
    ScanGeometry,
    blind_scans,
    point_rows,
    scan_rows,
    solve_rows,
)
from hnbf.errors import DimensionError, InvalidParameterError
from hnbf.filtering import policy
from hnbf.filtering.qp import SafetyQP
from hnbf.filtering.relaxation import InfeasiblePolicy
from hnbf.filtering.solve import direct_solver, solve
from hnbf.hybrid import HybridBarrier, Jump
from hnbf.laser_scan import LaserScan
from hnbf.synthesis import input_bounds_arrays

__all__ = ["SPARSE_BACKENDS", "MultiRobotFilter", "MultiRobotResult"]

Dynamics = Literal["unicycle", "single_integrator"]
Mode = Literal["centralized", "decentralized"]

SPARSE_BACKENDS = frozenset({"clarabel", "piqp", "osqp", "proxsuite"})
"""Backends handed the centralized QP with ``scipy.sparse`` rows and Hessian."""

IntArray = np.ndarray[Any, np.dtype[np.intp]]
BoolArray = np.ndarray[Any, np.dtype[np.bool_]]


@dataclass(frozen=True)
class MultiRobotResult:
    """What :meth:`MultiRobotFilter.filter` did for the N robots.

    Attributes:
        u: (N, 2) commands ((v [m/s], ω [rad/s]) or (ẋ, ẏ) [m/s]).
        status: (N,) statuses (:data:`hnbf.filtering.result.Status`).
        h: (N,) composite barrier values h_i [m²] (NaN for a blind scan's robot).
        pairs: (P, 2) almost-active pairs (i < j), in the rule of :mod:`hnbf.multi_robot`.
        pair_h: (P,) their h_ij [m²].
        active_count: (N,) almost-active rows of each robot (obstacles and pairs).
        backend: what solved the QP(s).
        solve_time: time spent solving [s].
    """

    u: FloatArray
    status: np.ndarray[Any, np.dtype[np.str_]]
    h: FloatArray
    pairs: IntArray
    pair_h: FloatArray
    active_count: IntArray
    backend: str
    solve_time: float


@dataclass
class _Rows:
    """Robot-centric padded rows a1 u_1 + a2 u_2 ≥ −alpha (alpha = +inf: padding), with the
    robot-frame gains of the pair rows ((P,) each, i side then j side)."""

    obstacles: BatchRows
    pairs: IntArray
    pair_h: FloatArray
    gain_i: FloatArray  # (P, 2) gains on u_i of the pair row
    gain_j: FloatArray  # (P, 2) gains on u_j
    h: FloatArray
    keep_obstacle: BoolArray  # (N, W) obstacle rows kept against the composite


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
        eps: almost-active margin ε ≥ 0 [m²].
        input_bounds: (lower, upper) on each robot's input (2-vectors), or None.
        mode: ``"centralized"`` or ``"decentralized"``.
        backend: ``"auto"`` (see the module; ``"planar"`` means the same) or a backend of
            :func:`hnbf.backends.available` for the one centralized QP; the decentralized
            mode always uses the batched kernel and the exact dense method for its
            fallbacks.
        on_infeasible: ``"relax"``, ``"brake"`` or ``"raise"`` (:mod:`hnbf.filtering.policy`).

    Raises:
        InvalidParameterError: for a bad parameter.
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
        eps: float = 0.2,
        input_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        mode: Mode = "centralized",
        backend: str = "auto",
        on_infeasible: InfeasiblePolicy = "relax",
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
        self.eps = as_scalar(eps, "eps", nonnegative=True)
        self.lower, self.upper = input_bounds_arrays(input_bounds, 2)
        self.on_infeasible: InfeasiblePolicy = policy.check_policy(on_infeasible)
        if backend == "planar":  # LidarSafetyFilter's name for the planar kernel
            backend = "auto"
        if backend != "auto":
            from hnbf.synthesis import backend_name

            backend = backend_name(backend)
        self.backend = backend
        unicycle = dynamics == "unicycle"
        self._offset = self.nid_offset if unicycle else 0.0
        self._gain = self.nid_offset if unicycle else 1.0
        # The objective weight G: L⁻¹ (as LidarSafetyFilter) for the unicycle, I otherwise.
        self.weight = np.diag([1.0, self._gain])
        self._inverse_weight = np.diag([1.0, 1.0 / self._gain])
        self._P = 2.0 * self.weight.T @ self.weight
        self._lidars: dict[float, Any] = {}
        self._solvers: dict[tuple[int, str], tuple[FloatArray, Any]] = {}
        from hnbf.backends._registry import is_installed, resolve

        # The exact solver of the paired groups of backend="auto" (raw arrays).
        self._block_backend = "daqp" if is_installed(resolve("daqp")) else "dense"
        self._hybrid: list[HybridBarrier] | None = None
        self._received: FloatArray | None = None  # positions of the last communication

    def __repr__(self) -> str:
        return (
            f"MultiRobotFilter(n_robots={self.n_robots}, dynamics={self.dynamics!r}, "
            f"mode={self.mode!r}, gamma={self.gamma:g}, eps={self.eps:g}, "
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

        Every robot i switches its hybrid barrier to the mode ∧_j (‖p − p_j‖² − d_ij²) over
        the other robots' received points, with α = γh³, and the jump is checked at its own
        received p_i. In the decentralized mode the pair barriers of later :meth:`filter`
        calls use robot i's current point and the *received* points of the others (what a
        robot knows between messages); the centralized mode always uses the current states.

        Returns:
            The N recorded jumps.

        Raises:
            DimensionError, InvalidParameterError: for bad positions.
            SwitchingError: if ``time`` does not increase strictly.
        """
        N = self.n_robots
        received = as_matrix(positions, "positions", (N, 2))
        tau = as_scalar(time, "time")
        from hnbf.class_k import cubic

        if self._hybrid is None:
            self._hybrid = [HybridBarrier(tau, dim=2) for _ in range(N)]
        jumps: list[Jump] = []
        alpha = cubic(self.gamma)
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
            jumps.append(self._hybrid[i].switch(tau, mode, alpha, received[i], warn=False))
        self._received = received.copy()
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
    ) -> MultiRobotResult:
        """Filter the N nominal inputs (see the module for the QPs).

        Args:
            states: (N, 3) unicycle states (x [m], y [m], θ [rad]) or (N, 2) positions [m].
            u_nom: (N, 2) nominal inputs.
            points: per robot, its obstacle points [m] ((K_i, 2), robot frame for a unicycle,
                world-aligned m − p_i for a single integrator), or None.
            scans: unicycle only: N LaserScans of one geometry, or an (N, K) range array [m]
                with ``geometry``; a blind scan stops its robot.
            geometry: the :class:`~hnbf.batch.ScanGeometry` of (N, K) ``scans``.

        Returns:
            The :class:`MultiRobotResult`.

        Raises:
            DimensionError, InvalidParameterError: for bad shapes or values.
            InfeasibleError: if a QP is infeasible and ``on_infeasible="raise"``.
        """
        N = self.n_robots
        x = self._states(states)
        nominal = as_matrix(u_nom, "u_nom", (N, 2))
        if points is not None and scans is not None:
            raise InvalidParameterError("points, scans: got both, expected at most one")
        blind = np.zeros(N, dtype=bool)
        obstacles = self._obstacle_rows(points, scans, geometry, nominal, blind)
        p = self.points_of(x)
        rows = self._compose(x, p, obstacles, blind)
        lower = np.broadcast_to(
            np.full(2, -math.inf) if self.lower is None else self.lower, (N, 2)
        ).copy()
        upper = np.broadcast_to(
            np.full(2, math.inf) if self.upper is None else self.upper, (N, 2)
        ).copy()
        stop = policy.stop_command(self.lower, self.upper, 2)
        lower[blind] = stop
        upper[blind] = stop
        start = time.perf_counter()
        if self.mode == "decentralized":
            u, status, backend = self._decentralized(rows, nominal, blind)
        elif self.backend == "auto":
            u, status, backend = self._blocks(rows, nominal, lower, upper, blind)
        else:
            u, status, backend = self._whole(rows, nominal, lower, upper, blind)
        solve_time = time.perf_counter() - start
        count = np.count_nonzero(rows.keep_obstacle, axis=1)
        np.add.at(count, rows.pairs[:, 0], 1)
        np.add.at(count, rows.pairs[:, 1], 1)
        return MultiRobotResult(
            u, status, rows.h, rows.pairs, rows.pair_h, count, backend, solve_time
        )

    # ------------------------------------------------------------------ rows
    def _lidar(self, distance: float) -> Any:
        lidar = self._lidars.get(distance)
        if lidar is None:
            from hnbf.lidar import LidarSafetyFilter

            lidar = LidarSafetyFilter(
                self.nid_offset, distance, gamma=self.gamma, eps=self.eps, backend="dense"
            )
            self._lidars[distance] = lidar
        return lidar

    def _obstacle_rows(
        self,
        points: Sequence[ArrayLike] | None,
        scans: ArrayLike | Sequence[LaserScan] | None,
        geometry: ScanGeometry | LaserScan | None,
        nominal: FloatArray,
        blind: BoolArray,
    ) -> BatchRows:
        """Each robot's obstacle rows (padded), as LidarSafetyFilter forms them."""
        N = self.n_robots
        from hnbf.batch import _as_point_batch, _as_range_batch

        groups = [np.flatnonzero(self.safe_distance == d) for d in np.unique(self.safe_distance)]
        if scans is not None:
            if self.dynamics != "unicycle":
                raise InvalidParameterError(
                    "scans: got LIDAR scans for single integrators, expected points (world-"
                    "aligned m − p_i) or the unicycle dynamics"
                )
            messages = list(scans) if isinstance(scans, Sequence) else []
            if messages and all(isinstance(scan, LaserScan) for scan in messages):
                typed = [scan for scan in messages if isinstance(scan, LaserScan)]
                shared = [ScanGeometry.of(scan) for scan in typed]
                if len(shared) != N or any(g != shared[0] for g in shared):
                    raise InvalidParameterError(
                        "scans: got LaserScans of different geometries (or not one per "
                        f"robot, {N}), expected N scans of one geometry"
                    )
                # A beam with valid=False is invalid whatever it reads (LaserScan's rule):
                # NaN keeps it so in the range array, which carries no mask.
                ranges = np.stack(
                    [
                        scan.ranges
                        if scan.valid is None
                        else np.where(scan.valid, scan.ranges, np.nan)
                        for scan in typed
                    ]
                )
                scan_geometry = shared[0]
            else:
                if geometry is None:
                    raise InvalidParameterError(
                        "geometry: got None for an (N, K) range array, expected its ScanGeometry"
                    )
                ranges = _as_range_batch(scans)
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
            parts: list[tuple[IntArray, BatchRows]] = []
            for group in groups:
                lidar = self._lidar(float(self.safe_distance[group[0]]))
                rows, usable = scan_rows(lidar, scan_geometry, ranges[group])
                blind[group] = blind_scans(lidar, scan_geometry, usable, nominal[group])
                parts.append((group, rows))
            return _merge(parts, N)
        if points is None:
            empty = np.zeros((N, 0))
            return BatchRows(empty, empty, empty, np.full(N, math.inf), np.zeros(N, np.intp))
        point_sets = _as_point_batch(points)
        if len(point_sets) != N:
            raise DimensionError(f"points: got {len(point_sets)} point sets, expected {N}")
        parts = []
        for group in groups:
            distance = float(self.safe_distance[group[0]])
            subset = [point_sets[i] for i in group]
            parts.append((group, point_rows(subset, self._offset, self._gain, distance, self.eps)))
        return _merge(parts, N)

    def _compose(
        self, x: FloatArray, p: FloatArray, obstacles: BatchRows, blind: BoolArray
    ) -> _Rows:
        """Pair barriers, per-robot composites and the almost-active rows."""
        N = self.n_robots
        others = p
        if self.mode == "decentralized" and self._received is not None:
            others = self._received
        diff = p[:, None, :] - others[None, :, :]  # p_i − p_j (received p_j when decentralized)
        h_pair = np.einsum("ijk,ijk->ij", diff, diff) - self.pair_distance**2
        np.fill_diagonal(h_pair, math.inf)
        h_obstacle = obstacles.h_min.copy()
        h_obstacle[blind] = math.nan  # a blind scan's h is unknown
        pair_min = h_pair.min(axis=1, initial=math.inf)
        composite = np.minimum(h_obstacle, pair_min)  # NaN for a blind robot
        # The almost-active threshold h_i + ε (a blind robot's from its pairs alone).
        reach = np.where(np.isnan(composite), pair_min, composite) + self.eps
        iu, ju = np.triu_indices(N, 1)
        values = h_pair[iu, ju]
        if self.mode == "decentralized" and self._received is not None:
            values = np.minimum(values, h_pair[ju, iu])
        keep = values <= np.maximum(reach[iu], reach[ju])
        pairs = np.column_stack((iu[keep], ju[keep])).astype(np.intp)
        pair_h = values[keep]
        gain_i = self._gains(x, diff[pairs[:, 0], pairs[:, 1]], pairs[:, 0])
        gain_j = self._gains(x, diff[pairs[:, 1], pairs[:, 0]], pairs[:, 1])
        keep_obstacle = obstacles.h <= reach[:, None]
        keep_obstacle[blind] = False  # a stopped robot's own rows are not solved
        return _Rows(obstacles, pairs, pair_h, gain_i, gain_j, composite, keep_obstacle)

    def _gains(self, x: FloatArray, delta: FloatArray, robot: IntArray) -> FloatArray:
        """2 (p_i − p_j)ᵀ ṗ_i per unit input: (2 qx, 2 l qy), q = R(−θ_i)(p_i − p_j)."""
        if self.dynamics == "single_integrator":
            return 2.0 * delta
        theta = x[robot, 2]
        cos, sin = np.cos(theta), np.sin(theta)
        qx = cos * delta[:, 0] + sin * delta[:, 1]
        qy = -sin * delta[:, 0] + cos * delta[:, 1]
        return np.column_stack((2.0 * qx, 2.0 * self.nid_offset * qy))

    def _alpha(self, h: FloatArray) -> FloatArray:
        with np.errstate(over="ignore", invalid="ignore"):
            return self.gamma * h * h * h

    # ------------------------------------------------------------------ solving
    def _robot_rows(self, rows: _Rows, half: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per robot padded (a1, a2, alpha): kept obstacle rows, then pair rows (halved α in
        the decentralized split)."""
        N = self.n_robots
        a1_obstacle, a2_obstacle, alpha_obstacle = self._obstacle_arrays(rows)
        robot = np.concatenate((rows.pairs[:, 0], rows.pairs[:, 1]))
        gains = np.concatenate((rows.gain_i, rows.gain_j))
        alpha_pair = np.tile(self._alpha(rows.pair_h) * (0.5 if half else 1.0), 2)
        order = np.argsort(robot, kind="stable")
        robot, gains, alpha_pair = robot[order], gains[order], alpha_pair[order]
        count = np.bincount(robot, minlength=N)
        width = int(count.max(initial=0))
        from hnbf.batch import _slots

        place = robot * width + _slots(robot, count)
        shape = (N, width)
        a1p = np.zeros(shape)
        a2p = np.zeros(shape)
        alp = np.full(shape, math.inf)
        a1p.reshape(-1)[place] = gains[:, 0]
        a2p.reshape(-1)[place] = gains[:, 1]
        alp.reshape(-1)[place] = alpha_pair
        return (
            np.concatenate((a1_obstacle, a1p), axis=1),
            np.concatenate((a2_obstacle, a2p), axis=1),
            np.concatenate((alpha_obstacle, alp), axis=1),
        )

    def _obstacle_arrays(self, rows: _Rows) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Per robot padded (a1, a2, alpha) of the obstacle rows kept against the composite."""
        keep = rows.keep_obstacle
        obstacles = rows.obstacles
        return (
            np.where(keep, obstacles.a1, 0.0),
            np.where(keep, obstacles.a2, 0.0),
            np.where(keep, self._alpha(obstacles.h), math.inf),
        )

    def _decentralized(
        self, rows: _Rows, nominal: FloatArray, blind: BoolArray
    ) -> tuple[FloatArray, np.ndarray[Any, np.dtype[np.str_]], str]:
        a1, a2, alpha = self._robot_rows(rows, half=True)
        u, status = self._independent(a1, a2, alpha, nominal, blind)
        return u, status, "batched planar"

    def _independent(
        self,
        a1: FloatArray,
        a2: FloatArray,
        alpha: FloatArray,
        nominal: FloatArray,
        blind: BoolArray,
    ) -> tuple[FloatArray, np.ndarray[Any, np.dtype[np.str_]]]:
        """Independent two-input QPs by the batched kernel, the rest one by one."""
        u, ok = solve_rows(a1, a2, alpha, nominal, self._inverse_weight, self.lower, self.upper)
        has_rows = (alpha < math.inf).any(axis=1)
        status = np.where(has_rows, "optimal", "unconstrained").astype("<U13")
        for i in np.flatnonzero(~ok & ~blind).tolist():
            kept = alpha[i] < math.inf
            A = np.column_stack((a1[i, kept], a2[i, kept]))
            qp = self._qp(A, alpha[i, kept], nominal[i], self.lower, self.upper)
            command, state = self._solve_one(qp, nominal[i], f"robot {i}")
            u[i], status[i] = command, state
        stop = policy.stop_command(self.lower, self.upper, 2)
        u[blind] = stop
        status[blind] = "blind"
        return u, status

    def _qp(
        self,
        A: FloatArray,
        alpha: FloatArray,
        nominal: FloatArray,
        lower: FloatArray | None,
        upper: FloatArray | None,
    ) -> SafetyQP:
        """QP of ``m/2`` robots: ½uᵀPu + qᵀu, −A u ≤ α, bounds (dense arrays)."""
        P = self._solver(nominal.shape[0], "none")[0]
        q = -P @ nominal
        G = -A if A.shape[0] else None
        return SafetyQP(P, q, G, alpha.copy() if G is not None else None, lower, upper)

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

    def _pair_matrix(self, rows: _Rows, robots: IntArray | None = None) -> tuple[Any, Any, Any]:
        """COO triplets (row, column, value) and α of the pair rows −a·u ≤ α."""
        pairs = rows.pairs
        if robots is not None:
            local = np.full(self.n_robots, -1, dtype=np.intp)
            local[robots] = np.arange(robots.size)
            pairs = local[pairs]
        P = pairs.shape[0]
        r = np.repeat(np.arange(P), 4)
        c = np.column_stack(
            (2 * pairs[:, 0], 2 * pairs[:, 0] + 1, 2 * pairs[:, 1], 2 * pairs[:, 1] + 1)
        ).reshape(-1)
        v = -np.column_stack((rows.gain_i, rows.gain_j)).reshape(-1)
        return r, c, v

    def _whole(
        self,
        rows: _Rows,
        nominal: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        blind: BoolArray,
    ) -> tuple[FloatArray, np.ndarray[Any, np.dtype[np.str_]], str]:
        """The one centralized QP over all 2N inputs (sparse rows for the sparse backends)."""
        from scipy import sparse

        N = self.n_robots
        obstacles = rows.obstacles
        robot_o, slot_o = np.nonzero(rows.keep_obstacle)
        K = robot_o.size
        r_o = np.repeat(np.arange(K), 2)
        c_o = np.column_stack((2 * robot_o, 2 * robot_o + 1)).reshape(-1)
        v_o = -np.column_stack(
            (obstacles.a1[robot_o, slot_o], obstacles.a2[robot_o, slot_o])
        ).reshape(-1)
        r_p, c_p, v_p = self._pair_matrix(rows)
        values = np.concatenate((v_o, v_p))
        where = (np.concatenate((r_o, r_p + K)), np.concatenate((c_o, c_p)))
        G = sparse.csc_matrix((values, where), shape=(K + rows.pairs.shape[0], 2 * N))
        h = np.concatenate((self._alpha(obstacles.h[robot_o, slot_o]), self._alpha(rows.pair_h)))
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
        counts = np.count_nonzero(rows.keep_obstacle, axis=1)
        np.add.at(counts, rows.pairs.reshape(-1), 1)
        status = np.where(counts > 0, "optimal", "unconstrained").astype("<U13")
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
            status[:] = relaxed.status
        status[blind] = "blind"
        return np.asarray(command, dtype=np.float64).reshape(N, 2), status, self.backend

    def _blocks(
        self,
        rows: _Rows,
        nominal: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
        blind: BoolArray,
    ) -> tuple[FloatArray, np.ndarray[Any, np.dtype[np.str_]], str]:
        """The centralized QP by its independent blocks (exact): single robots by the batched
        kernel, each connected group of paired robots as one QP."""
        N = self.n_robots
        a1, a2, alpha = self._obstacle_arrays(rows)
        u, status = self._independent(a1, a2, alpha, nominal, blind)
        if rows.pairs.shape[0] == 0:
            return u, status, "batched planar"
        paired = np.zeros(N, dtype=bool)
        paired[rows.pairs.reshape(-1)] = True
        backend = self._block_backend
        # All paired robots in one QP: their groups do not interact, so its optimum is each
        # group's; only an infeasible one is split into its groups, to relax each on its own.
        robots = np.flatnonzero(paired)
        qp, z_nom = self._group(rows, robots, np.ones(rows.pairs.shape[0], dtype=bool),
                                nominal, lower, upper)  # fmt: skip
        command, _ = solve(qp, backend, self._solver(qp.q.shape[0], backend)[1])
        if command is not None:
            u[robots] = command.reshape(-1, 2)
            status[robots] = np.where(blind[robots], "blind", "optimal")
            return u, status, f"batched planar + {backend}"
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import connected_components

        graph = coo_matrix(
            (np.ones(rows.pairs.shape[0]), (rows.pairs[:, 0], rows.pairs[:, 1])), shape=(N, N)
        )
        _, labels = connected_components(graph, directed=False)
        for label in np.unique(labels[paired]).tolist():
            robots = np.flatnonzero(labels == label)
            qp, z_nom = self._group(rows, robots, labels[rows.pairs[:, 0]] == label,
                                    nominal, lower, upper)  # fmt: skip
            command, state = self._solve_one(qp, z_nom, f"robots {robots.tolist()}", backend)
            u[robots] = command.reshape(-1, 2)
            status[robots] = np.where(blind[robots], "blind", state)
        return u, status, f"batched planar + {backend}"

    def _group(
        self,
        rows: _Rows,
        robots: IntArray,
        in_block: BoolArray,
        nominal: FloatArray,
        lower: FloatArray,
        upper: FloatArray,
    ) -> tuple[SafetyQP, FloatArray]:
        """The dense QP of ``robots`` (their kept obstacle rows and the pairs ``in_block``)."""
        block = _Rows(rows.obstacles, rows.pairs[in_block], rows.pair_h[in_block],
                      rows.gain_i[in_block], rows.gain_j[in_block], rows.h,
                      rows.keep_obstacle)  # fmt: skip
        robot_o, slot_o = np.nonzero(rows.keep_obstacle[robots])
        z_nom = nominal[robots].reshape(-1)
        lb, ub = lower[robots].reshape(-1), upper[robots].reshape(-1)
        a1 = rows.obstacles.a1[robots[robot_o], slot_o]
        a2 = rows.obstacles.a2[robots[robot_o], slot_o]
        h_o = rows.obstacles.h[robots[robot_o], slot_o]
        # When the stop z = 0 is feasible (every h ≥ 0, 0 within the bounds), the optimum lies
        # in the ball ‖W(z − z_nom)‖ ≤ ‖W z_nom‖; an obstacle row that holds on all of it
        # cannot be active and is left out (exactly, as in hnbf.batch).
        if (
            (lb <= 0.0).all() and (ub >= 0.0).all() and (h_o >= 0.0).all()
            and (block.pair_h >= 0.0).all()
        ):  # fmt: skip
            radius = float(np.linalg.norm(z_nom.reshape(-1, 2) @ self.weight.T))
            u_o = nominal[robots[robot_o]]
            slack = a1 * u_o[:, 0] + a2 * u_o[:, 1] + self._alpha(h_o)
            gains = np.hypot(a1 * self._inverse_weight[0, 0], a2 * self._inverse_weight[1, 1])
            keep = slack <= gains * radius * (1.0 + 1e-9) + 1e-12
            robot_o, slot_o, a1, a2, h_o = (
                robot_o[keep],
                slot_o[keep],
                a1[keep],
                a2[keep],
                h_o[keep],
            )
        K = robot_o.size
        A = np.zeros((K + block.pairs.shape[0], 2 * robots.size))
        A[np.arange(K), 2 * robot_o] = a1
        A[np.arange(K), 2 * robot_o + 1] = a2
        r_p, c_p, v_p = self._pair_matrix(block, robots)
        A[r_p + K, c_p] = -v_p
        h = np.concatenate((self._alpha(h_o), self._alpha(block.pair_h)))
        return self._qp(A, h, z_nom, lb, ub), z_nom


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
