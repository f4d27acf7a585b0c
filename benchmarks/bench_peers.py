"""Benchmark against peers: hnbf, a hand-written NumPy + DAQP floor and cbfpy, on identical QPs.

The goals of issue 10 ("Performance goals"): a library whose point is a fast exact filter
should never be slower than the twenty lines a user could write instead. Three
implementations solve the same QPs in one process:

* ``hnbf``: the public API as a user calls it, ``LidarSafetyFilter.filter(points, u_nom).u``
  or ``SafetyFilter.filter(x, u_nom).u`` (the filter built once, outside the timed call,
  default backend: with numba installed, the LIDAR filter's compiled step, :mod:`hnbf._jit`;
  ``HNBF_JIT=0`` times the NumPy pipeline instead);
* ``floor``: the hand-written version a user could write instead: the rows built with NumPy
  inside the call, then ``daqp.solve`` (H and the bounds prepared once) with ``primal_tol``
  1e-9 (:data:`FLOOR_PRIMAL_TOLERANCE`: DAQP's default gives wrong answers on 360 points);
* ``cbfpy``: `cbfpy <https://pypi.org/project/cbfpy/>`_ (JAX, jit-compiled) with its
  ``elastiqp`` backend, when both are installed (``pip install -e .[peers]``; Python ≥ 3.11);
  otherwise its column says why it was skipped. The timed call is
  ``np.asarray(cbf.safety_filter(z, u_nom, ...))``, so JAX's asynchronous dispatch is waited
  for. cbfpy solves the ℓ1-relaxed (elastic) QP; with its default penalties (10³ per barrier
  row, 10⁵ per bound) above every multiplier of these QPs, the relaxation is exact and its
  answer is the QP's. The process sets ``JAX_ENABLE_X64`` (elastiqp needs float64),
  ``JAX_PLATFORMS=cpu`` and single-threaded Eigen before it first imports JAX (unless they are
  set already), as cbfpy's README recommends for the CPU.

Problems (the table of issue 10):

1. ``LIDAR binding``: Alg. 2 (QP (14)) with ``LidarSafetyFilter(0.05, 0.2, gamma=100,
   eps=0.2, input_bounds=TURTLEBOT3_INPUT_BOUNDS)`` on K = 1, 8, 32, 128, 360 robot-frame
   points 0.25–0.42 m ahead (bearing within ±0.6 rad) of a robot driving forward (v = 0.11–0.22
   m/s, ω = −1…1 rad/s), so that rows bind. The floor forms q_i = l e1 − z_i, h_i = ‖q_i‖² −
   d², keeps |h_i − h| ≤ ε (h = min_i h_i), and solves min ‖L⁻¹(u − u_nom)‖² s.t. 2 q_iᵀ L⁻¹ u
   ≥ −γ h_i³ and the bounds, with L⁻¹ = diag(1, l). cbfpy's barrier is the same h_i of the
   pose z (at the origin) with the points as an argument; inside the jitted function it
   replaces every point outside I_ε by the minimising one, so its QP has the same feasible set
   (I_ε and duplicates of its minimising row) at a fixed shape.
2. ``LIDAR not binding``: the same with the points 1.5–3.5 m away all around.
3. ``LaserScan 360``: ``LaserScan(ranges, angle_min, angle_increment, range_min, range_max)``
   from a 360-beam ranges array (hnbf only); its ratio column is its median over hnbf's
   median filter step on 360 points of problems 1 and 2 (binding / not binding). Beside it, in
   the same rounds, the next scan of a driver's sweep, ``sweep.with_ranges(ranges)``
   (``with_ranges_median_us``: the same scan, bit for bit, with only the ranges checked).
4. ``disks``: ``SafetyFilter(SingleIntegrator(2), all_of(DiskBarrier(c_i, r_i)), alpha=h,
   eps=10⁶, alpha_argument="component")`` with 3 and 12 disks, rows 2(x − c_i)ᵀu ≥ −h_i with
   h_i = ‖x − c_i‖² − r_i², objective ‖u − u_nom‖², no bounds; states 0.02–0.4 m outside a
   disk with u_nom (0.5–1.5 m/s) pointing into it. ε = 10⁶ keeps every disk a row, which is
   the QP cbfpy (that has no almost-active set) and the floor write.
5. ``6 robots``: six single integrators in the plane (x ∈ R¹², u ∈ R¹²), the 15 pairwise
   barriers ‖p_i − p_j‖² − d² (d = 0.3 m) as one ``PairwiseSeparationBarrier(6, d)`` (every
   pair i < j a component, evaluated in one vectorised expression), α(h) = h, every pair a
   row (ε = 10⁶ as above); the robots drive at the centre (0.5–1 m/s).

Every answer is checked before anything is timed. The reference solves the floor's QP (the
same rows) with quadprog (an exact dual active-set method independent of hnbf's and DAQP's):
hnbf and the floor must agree to :data:`EXACT_TOLERANCE` (1e-12), cbfpy (run with solver
tolerance :data:`CBFPY_SOLVER_TOLERANCE`) to :data:`CBFPY_TOLERANCE` (1e-6), both as
‖u − u_ref‖∞ ≤ tol · (1 + ‖u_ref‖∞). An implementation that gives a wrong answer (or raises)
on any state is reported as such and not timed. The scans of problem 3 are checked against the
polar formula.

Timing: ``rounds`` interleaved rounds; in each round every implementation (in an order that
rotates from round to round) calls once on every state, each call timed alone with the garbage
collector off. Medians and 99th percentiles are in µs; "hnbf ÷ floor" and "hnbf ÷ cbfpy"
divide hnbf's median by the other's (below 1: hnbf is faster). Each goal of issue 10 is marked
met or not met.

Run ``python -m benchmarks.bench_peers [--out DIR] [--quick]``; :func:`run` is the entry
point for the aggregate runner (``python -m benchmarks``).
"""

from __future__ import annotations

import argparse
import functools
import gc
import importlib
import importlib.util
import logging
import math
import os
import platform
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import hnbf
from benchmarks.bench_filter import _draw_states, _unit
from benchmarks.common import command_line, cpu_model, median_p99_us, write_results
from hnbf import LaserScan, LidarSafetyFilter
from hnbf._typing import FloatArray
from hnbf.core import class_k
from hnbf.core.barriers import (
    Barrier,
    DiskBarrier,
    PairwiseSeparationBarrier,
    SmoothBarrier,
    VectorizedBarrier,
)
from hnbf.core.systems import SingleIntegrator
from hnbf.robots.lidar import TURTLEBOT3_INPUT_BOUNDS

logger = logging.getLogger(__name__)

POINTS = (1, 8, 32, 128, 360)
DISKS = (3, 12)
ROBOTS = 6
IMPLEMENTATIONS = ("hnbf", "floor", "strict floor", "cbfpy")
NID_OFFSET = 0.05  # l [m]
SAFE_DISTANCE = 0.2  # d [m]
GAMMA = 100.0  # α(h) = γh³ [1/(s·m⁴)]
EPS = 0.2  # ε [m²] of the LIDAR filter
ALL_ROWS_EPS = 1e6  # ε of the generic problems: every barrier is almost active
ROBOT_DISTANCE = 0.3  # d of the pairwise barriers [m]
SCAN_BEAMS = 360
SCAN_RANGE = (0.12, 3.5)  # LDS-01 range_min, range_max [m]

EXACT_TOLERANCE = 1e-12
"""Largest ‖u − u_ref‖∞ / (1 + ‖u_ref‖∞) of hnbf and the floor against quadprog."""
FLOOR_PRIMAL_TOLERANCE = 1e-9
"""DAQP's ``primal_tol`` in the floor. Its default, 1e-6, lets DAQP stop on a point that violates
a row by up to 1e-6, which on the 360-point LIDAR QPs (where a row's ω coefficient 2 l q_y is
small) is up to 4e-5 away from the optimum in ω: a wrong answer. With 1e-9 every answer is
exact (measured: below 1e-14 relative)."""
CBFPY_SOLVER_TOLERANCE = 1e-9
"""``solver_tol`` of cbfpy's configuration (elastiqp's ``eps_abs``)."""
CBFPY_TOLERANCE = 1e-6
"""Largest ‖u − u_ref‖∞ / (1 + ‖u_ref‖∞) of cbfpy against quadprog."""
BINDING_TOLERANCE = 1e-6  # ‖u_ref − u_nom‖∞ above which the QP had binding rows

Sample = tuple[FloatArray, FloatArray]  # (points or x, u_nom)
Solve = Callable[[FloatArray, FloatArray], FloatArray]  # (sample) → u
# A QP min ½uᵀHu + fᵀu s.t. A u ≥ b, lb ≤ u ≤ ub: (H, A, b, bounds); f = −H u_nom.
Bounds = tuple[FloatArray, FloatArray] | None
Rows = Callable[[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]

GOALS: dict[str, tuple[str, float | None, bool]] = {
    # problem: (the goal's text, hnbf ÷ floor at most, faster than cbfpy too)
    "LIDAR binding": ("≤ 1.0× floor", 1.0, False),
    "LIDAR not binding": ("≤ 0.7× floor", 0.7, False),
    "LaserScan 360": ("≤ 5 µs", None, False),
    "disks": ("≤ 1.0× strict floor, < cbfpy", 1.0, True),
    "6 robots": ("≤ 1.5× floor", 1.5, False),
}
"""The performance goals of issues 10 and 23, per problem. A problem with a strict floor
(:func:`disk_rows_all`) is held to the stricter of the two floors (issue 23)."""
SCAN_GOAL_US = 5.0


@dataclass(frozen=True)
class Case:
    """One problem at one size: the states and every implementation's solve."""

    problem: str
    size: int  # K points, disks, pairs or beams
    samples: list[Sample]
    H: FloatArray
    rows: Rows
    bounds: Bounds
    solvers: dict[str, Solve | str]  # name → solve, or why it is skipped


# ---------------------------------------------------------------------------- floor
def floor_solver(H: FloatArray, rows: Rows, bounds: Bounds) -> Solve:
    """The floor: the rows built by ``rows`` inside the call, then ``daqp.solve``.

    DAQP solves min ½uᵀHu + fᵀu s.t. blower ≤ (u, A u) ≤ bupper, where the leading entries of
    the bound vectors are simple bounds on u; a call raises RuntimeError unless DAQP's exit
    flag is 1 (optimal). It runs with ``primal_tol`` = :data:`FLOOR_PRIMAL_TOLERANCE`.
    """
    import daqp

    qp = daqp.solve

    def solve(first: FloatArray, u_nom: FloatArray) -> FloatArray:
        A, b = rows(first, u_nom)
        infinite = np.full(b.shape[0], math.inf)
        if bounds is None:
            upper, lower = infinite, b
        else:
            upper = np.concatenate((bounds[1], infinite))
            lower = np.concatenate((bounds[0], b))
        u, _, flag, _ = qp(H, -H @ u_nom, A, upper, lower, primal_tol=FLOOR_PRIMAL_TOLERANCE)
        if flag != 1:
            raise RuntimeError(f"daqp exit flag {flag}")
        result: FloatArray = u
        return result

    return solve


def reference_solve(
    H: FloatArray, rows: Rows, bounds: Bounds, first: FloatArray, u_nom: FloatArray
) -> FloatArray:
    """The reference answer: the floor's QP solved by quadprog (rows and bounds as Cᵀu ≥ b)."""
    import quadprog

    A, b = rows(first, u_nom)
    if bounds is not None:
        eye = np.eye(H.shape[0])
        A = np.vstack((A, eye, -eye))
        b = np.concatenate((b, bounds[0], -bounds[1]))
    if not A.shape[0]:  # quadprog needs a constraint: a vacuous one
        A, b = np.zeros((1, H.shape[0])), np.array([-1.0])
    answer: FloatArray = quadprog.solve_qp(H, H @ u_nom, A.T.copy(), b, 0)[0]
    return answer


def lidar_rows(first: FloatArray, u_nom: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Rows 2 q_iᵀ L⁻¹ u ≥ −γ h_i³ of the almost-active points (the floor's NumPy code)."""
    qx = NID_OFFSET - first[:, 0]
    qy = -first[:, 1]
    h = qx * qx + qy * qy - SAFE_DISTANCE * SAFE_DISTANCE
    keep = h <= h.min() + EPS
    h = h[keep]
    A = np.column_stack((2.0 * qx[keep], (2.0 * NID_OFFSET) * qy[keep]))
    return A, -GAMMA * h * h * h


def disk_rows(centers: FloatArray, radii: FloatArray) -> Rows:
    """Rows 2(x − c_i)ᵀu ≥ −h_i, h_i = ‖x − c_i‖² − r_i², of the almost-active disks."""
    squared = radii * radii

    def rows(x: FloatArray, u_nom: FloatArray) -> tuple[FloatArray, FloatArray]:
        delta = x - centers
        h = (delta * delta).sum(axis=1) - squared
        keep = h <= h.min() + ALL_ROWS_EPS
        return 2.0 * delta[keep], -h[keep]

    return rows


def disk_rows_all(centers: FloatArray, radii: FloatArray) -> Rows:
    """:func:`disk_rows` without the ε selection (at ε = 10⁶ it keeps every disk, and costs a
    few µs): the floor of the earlier benchmark, the *strict floor* (issue 23)."""
    squared = radii * radii

    def rows(x: FloatArray, u_nom: FloatArray) -> tuple[FloatArray, FloatArray]:
        delta = x - centers
        return 2.0 * delta, squared - (delta * delta).sum(axis=1)

    return rows


def robot_rows(robots: int) -> Rows:
    """Rows ∇h_ijᵀu ≥ −h_ij of the pairwise barriers h_ij = ‖p_i − p_j‖² − d² (every pair)."""
    first, second = np.triu_indices(robots, 1)  # the pairs i < j, in the order of all_of
    pairs = np.arange(first.shape[0])[:, None]
    columns_i = np.stack((2 * first, 2 * first + 1), axis=1)
    columns_j = np.stack((2 * second, 2 * second + 1), axis=1)

    def rows(x: FloatArray, u_nom: FloatArray) -> tuple[FloatArray, FloatArray]:
        positions = x.reshape(robots, 2)
        delta = positions[first] - positions[second]
        h = (delta * delta).sum(axis=1) - ROBOT_DISTANCE * ROBOT_DISTANCE
        A = np.zeros((first.shape[0], 2 * robots))
        A[pairs, columns_i] = 2.0 * delta
        A[pairs, columns_j] = -2.0 * delta
        return A, -h

    return rows


# ---------------------------------------------------------------------------- cbfpy
def cbfpy_reason() -> str | None:
    """Why cbfpy + elastiqp cannot run here, or None when they can."""
    for name in ("cbfpy", "elastiqp", "jax"):
        if importlib.util.find_spec(name) is None:
            return f"not installed ({name} missing; pip install -e .[peers])"
    return None


def _cbfpy() -> tuple[Any, Any]:
    """``(cbfpy, jax.numpy)``, with the JAX settings of the module docstring."""
    os.environ.setdefault("JAX_ENABLE_X64", "1")
    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false")
    jax = importlib.import_module("jax")
    jax.config.update("jax_enable_x64", True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # cbfpy's import-time advice on OPENBLAS_NUM_THREADS
        cbfpy = importlib.import_module("cbfpy")
    return cbfpy, importlib.import_module("jax.numpy")


def cbfpy_filter(
    n: int,
    m: int,
    barriers: Callable[..., Any],
    *,
    gain: Callable[[Any], Any] | None = None,
    alpha: Callable[[Any], Any] | None = None,
    weight: FloatArray | None = None,
    bounds: Bounds = None,
    seed: tuple[Any, ...] = (),
) -> Callable[..., Any]:
    """A jit-compiled cbfpy + elastiqp safety filter ``(z, u_nom, *args) → u``.

    Args:
        n, m: state and input dimensions.
        barriers: h_1(z, *args), the vector of barriers (JAX).
        gain: g(z); the identity when None (single integrators); f = 0.
        alpha: α applied to the vector of h_i; α(h) = h when None.
        weight: P of ½uᵀPu − (P u_nom)ᵀu; 2I when None.
        bounds: (lower, upper) input bounds, or None.
        seed: example ``args`` for cbfpy's checks at construction.
    """
    cbfpy, jnp = _cbfpy()
    P = None if weight is None else jnp.asarray(weight)

    def f(self: Any, z: Any, *args: Any) -> Any:
        return jnp.zeros(n)

    def g(self: Any, z: Any, *args: Any) -> Any:
        return jnp.eye(n, m) if gain is None else gain(z)

    def h_1(self: Any, z: Any, *args: Any) -> Any:
        return barriers(z, *args)

    methods: dict[str, Any] = {"f": f, "g": g, "h_1": h_1}
    if alpha is not None:
        methods["alpha"] = lambda self, h, *args: alpha(h)
    if P is not None:
        methods["P"] = lambda self, z, u_des, *args: P
        methods["q"] = lambda self, z, u_des, *args: -P @ u_des
    config_type: Any = type("PeerConfig", (cbfpy.CBFConfig,), methods)
    config = config_type.__new__(config_type)
    with warnings.catch_warnings():
        # cbfpy checks Lg h at x = (1, …, 1), where all six robots coincide: "Lgh is zero".
        warnings.filterwarnings("ignore", message=".*Lgh is zero")
        cbfpy.CBFConfig.__init__(
            config,
            n=n,
            m=m,
            u_min=None if bounds is None else bounds[0],
            u_max=None if bounds is None else bounds[1],
            backend="elastiqp",
            solver_tol=CBFPY_SOLVER_TOLERANCE,
            init_args=seed,
        )
        safety: Callable[..., Any] = cbfpy.CBF.from_config(config).safety_filter
    return safety


def _cbfpy_lidar(points: int) -> Solve:
    _, jnp = _cbfpy()
    jax = importlib.import_module("jax")

    def barriers(z: Any, scan: Any) -> Any:
        p = z[:2] + NID_OFFSET * jnp.array([jnp.cos(z[2]), jnp.sin(z[2])])

        def values(obstacles: Any) -> Any:
            delta = p - obstacles
            return (delta * delta).sum(axis=1) - SAFE_DISTANCE**2

        h = jax.lax.stop_gradient(values(scan))
        # Points outside I_ε become copies of the minimising one: the same feasible set.
        keep = h <= h.min() + EPS
        return values(jnp.where(keep[:, None], scan, scan[jnp.argmin(h)]))

    def gain(z: Any) -> Any:
        c, s = jnp.cos(z[2]), jnp.sin(z[2])
        return jnp.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    L_inv = np.diag([1.0, NID_OFFSET])
    safety = cbfpy_filter(
        3,
        2,
        barriers,
        gain=gain,
        alpha=lambda h: GAMMA * h**3,
        weight=2.0 * L_inv.T @ L_inv,
        bounds=_bounds(),
        seed=(np.ones((points, 2)),),
    )
    origin = np.zeros(3)

    def solve(first: FloatArray, u_nom: FloatArray) -> FloatArray:
        return np.asarray(safety(origin, u_nom, first))

    return solve


def _cbfpy_plain(n: int, barriers: Callable[[Any], Any]) -> Solve:
    safety = cbfpy_filter(n, n, barriers)

    def solve(x: FloatArray, u_nom: FloatArray) -> FloatArray:
        return np.asarray(safety(x, u_nom))

    return solve


def _cbfpy_disks(centers: FloatArray, radii: FloatArray) -> Solve:
    _, jnp = _cbfpy()
    c, squared = jnp.asarray(centers), jnp.asarray(radii * radii)

    def barriers(z: Any) -> Any:
        delta = z - c
        return (delta * delta).sum(axis=1) - squared

    return _cbfpy_plain(2, barriers)


def _cbfpy_robots(robots: int) -> Solve:
    _, jnp = _cbfpy()
    first, second = (jnp.asarray(side) for side in np.triu_indices(robots, 1))

    def barriers(z: Any) -> Any:
        positions = z.reshape(robots, 2)
        delta = positions[first] - positions[second]
        return (delta * delta).sum(axis=1) - ROBOT_DISTANCE**2

    return _cbfpy_plain(2 * robots, barriers)


def _peer(build: Callable[[], Solve]) -> Solve | str:
    """cbfpy's solve, or why it is skipped."""
    reason = cbfpy_reason()
    if reason is not None:
        return reason
    try:
        return build()
    except Exception as error:  # a peer that cannot be set up is reported, not fatal
        return f"setup failed: {type(error).__name__}: {error}"


# ---------------------------------------------------------------------------- problems
def _bounds() -> tuple[FloatArray, FloatArray]:
    lower, upper = TURTLEBOT3_INPUT_BOUNDS
    return np.array(lower, dtype=np.float64), np.array(upper, dtype=np.float64)


def _polar_points(
    rng: np.random.Generator, count: int, ranges: tuple[float, float], bearing: float
) -> FloatArray:
    """``count`` robot-frame points with h_i ≥ 0.005 m² (ranges [m], |bearing| ≤ ``bearing``)."""
    points: list[FloatArray] = []
    while len(points) < count:
        r, angle = rng.uniform(*ranges), rng.uniform(-bearing, bearing)
        z = r * _unit(angle)
        if (NID_OFFSET - z[0]) ** 2 + z[1] ** 2 - SAFE_DISTANCE**2 >= 0.005:
            points.append(z)
    return np.array(points)


def lidar_cases(
    rng: np.random.Generator, points: tuple[int, ...], states: int, *, binding: bool
) -> list[Case]:
    """Problem 1 (``binding``) or 2 for every K of ``points``."""
    L_inv = np.diag([1.0, NID_OFFSET])
    H = 2.0 * L_inv.T @ L_inv
    bounds = _bounds()
    lidar = LidarSafetyFilter(
        NID_OFFSET,
        SAFE_DISTANCE,
        gamma=GAMMA,
        eps=EPS,
        input_bounds=TURTLEBOT3_INPUT_BOUNDS,
    )

    def hnbf_solve(first: FloatArray, u_nom: FloatArray) -> FloatArray:
        return lidar.filter(first, u_nom).u

    cases = []
    for count in points:
        samples = [
            (
                _polar_points(rng, count, (0.25, 0.42), 0.6)
                if binding
                else _polar_points(rng, count, (1.5, 3.5), math.pi),
                np.array([rng.uniform(0.11, 0.22), rng.uniform(-1.0, 1.0)]),
            )
            for _ in range(states)
        ]
        solvers: dict[str, Solve | str] = {
            "hnbf": hnbf_solve,
            "floor": floor_solver(H, lidar_rows, bounds),
            "cbfpy": _peer(functools.partial(_cbfpy_lidar, count)),
        }
        name = "LIDAR binding" if binding else "LIDAR not binding"
        cases.append(Case(name, count, samples, H, lidar_rows, bounds, solvers))
    return cases


def _generic_case(
    problem: str,
    size: int,
    barrier: Barrier,
    rows: Rows,
    samples: list[Sample],
    peer: Callable[[], Solve],
    strict_rows: Rows | None = None,
) -> Case:
    n = barrier.dim
    safety = hnbf.SafetyFilter(
        SingleIntegrator(n),
        barrier,
        alpha=class_k.linear(1.0),
        eps=ALL_ROWS_EPS,
        alpha_argument="component",
    )

    def hnbf_solve(x: FloatArray, u_nom: FloatArray) -> FloatArray:
        return safety.filter(x, u_nom).u

    H = 2.0 * np.eye(n)
    solvers: dict[str, Solve | str] = {
        "hnbf": hnbf_solve,
        "floor": floor_solver(H, rows, None),
        "strict floor": (
            "not applicable" if strict_rows is None else floor_solver(H, strict_rows, None)
        ),
        "cbfpy": _peer(peer),
    }
    return Case(problem, size, samples, H, rows, None, solvers)


def disk_case(rng: np.random.Generator, disks: int, states: int) -> Case:
    """Problem 4 with ``disks`` disks in a 4 m × 4 m square (3: a fixed layout)."""
    if disks == 3:
        centers = np.array([[1.0, 0.0], [-0.6, 0.8], [-0.4, -0.9]])
        radii = np.array([0.3, 0.4, 0.35])
    else:
        centers = rng.uniform(-2.0, 2.0, (disks, 2))
        radii = rng.uniform(0.2, 0.4, disks)
    barrier = hnbf.all_of(DiskBarrier(c, r) for c, r in zip(centers, radii, strict=True))

    def draw() -> Sample:
        which = int(rng.integers(disks))
        x = centers[which] + (radii[which] + rng.uniform(0.02, 0.4)) * _unit(
            rng.uniform(-math.pi, math.pi)
        )
        towards = math.atan2(*(centers[which] - x)[::-1])
        return x, rng.uniform(0.5, 1.5) * _unit(towards + rng.normal(0.0, 0.3))

    return _generic_case(
        "disks",
        disks,
        barrier,
        disk_rows(centers, radii),
        _draw_states(states, barrier, draw),
        lambda: _cbfpy_disks(centers, radii),
        disk_rows_all(centers, radii),
    )


def robot_case(rng: np.random.Generator, states: int, robots: int = ROBOTS) -> Case:
    """Problem 5: ``robots`` single integrators in a 2 m × 2 m square driving at the centre."""
    # Every pair i < j of the stacked positions x = (p_1, …, p_robots), one vectorised leaf.
    barrier = PairwiseSeparationBarrier(robots, ROBOT_DISTANCE, point_dim=2)

    def draw() -> Sample:
        positions = rng.uniform(-1.0, 1.0, (robots, 2))
        speeds = rng.uniform(0.5, 1.0, robots)[:, None]
        directions = -positions / np.linalg.norm(positions, axis=1, keepdims=True)
        return positions.ravel(), (speeds * directions).ravel()

    return _generic_case(
        "6 robots" if robots == ROBOTS else f"{robots} robots",
        len(barrier),
        barrier,
        robot_rows(robots),
        _draw_states(states, barrier, draw),
        lambda: _cbfpy_robots(robots),
    )


def scan_samples(rng: np.random.Generator, states: int) -> list[FloatArray]:
    """360-beam range arrays: 0.2–3 m, 2 % beyond range (inf), 1 % dropped (nan)."""
    samples = []
    for _ in range(states):
        ranges = rng.uniform(0.2, 3.0, SCAN_BEAMS)
        draw = rng.uniform(size=SCAN_BEAMS)
        ranges[draw < 0.02] = math.inf
        ranges[(draw >= 0.02) & (draw < 0.03)] = math.nan
        samples.append(ranges)
    return samples


def make_cases(points: tuple[int, ...] = POINTS, states: int = 40, seed: int = 0) -> list[Case]:
    """Problems 1, 2, 4 and 5 (problem 3 is :func:`time_scans`), ``states`` states each."""
    cases = lidar_cases(np.random.default_rng([seed, 1]), points, states, binding=True)
    cases += lidar_cases(np.random.default_rng([seed, 2]), points, states, binding=False)
    cases += [disk_case(np.random.default_rng([seed, 4, d]), d, states) for d in DISKS]
    cases.append(robot_case(np.random.default_rng([seed, 5]), states))
    return cases


# ---------------------------------------------------------------------------- user barriers
# Issue 23: the 6 robots' 15 pairs written by a user, as 15 SmoothBarrier pairs of callables or
# as one VectorizedBarrier, against a floor that builds the rows in a loop over the same
# per-pair functions and the vectorised floor (robot_rows), and cbfpy.
USER_IMPLEMENTATIONS = ("smooth", "vectorized", "loop floor", "floor", "cbfpy")
"""Columns of the user-barrier table: hnbf with 15 ``SmoothBarrier``s, hnbf with one
``VectorizedBarrier``, the loop floor, the vectorised floor and cbfpy."""


def pair_functions(
    i: int, j: int, robots: int
) -> tuple[Callable[[FloatArray], float], Callable[[FloatArray], FloatArray]]:
    """h_ij(x) = ‖p_i − p_j‖² − d² [m²] and ∇h_ij over x = (p_1, …, p_robots), by hand."""

    def value(x: FloatArray) -> float:
        dx, dy = x[2 * i] - x[2 * j], x[2 * i + 1] - x[2 * j + 1]
        return float(dx * dx + dy * dy) - ROBOT_DISTANCE * ROBOT_DISTANCE

    def gradient(x: FloatArray) -> FloatArray:
        delta = 2.0 * (x[2 * i : 2 * i + 2] - x[2 * j : 2 * j + 2])
        result = np.zeros(2 * robots)
        result[2 * i : 2 * i + 2] = delta
        result[2 * j : 2 * j + 2] = -delta
        return result

    return value, gradient


def smooth_pair_barriers(robots: int) -> Barrier:
    """The pairs as a user writes them one by one: ``all_of`` of one SmoothBarrier per pair."""
    first, second = np.triu_indices(robots, 1)
    leaves = []
    for i, j in zip(first.tolist(), second.tolist(), strict=True):
        value, gradient = pair_functions(i, j, robots)
        leaves.append(SmoothBarrier(value, gradient, dim=2 * robots, name=f"pair {i}-{j}"))
    return hnbf.all_of(leaves)


def vectorized_pair_barrier(robots: int) -> VectorizedBarrier:
    """The pairs as one VectorizedBarrier: one call for the 15 values, one for the rows."""
    first, second = np.triu_indices(robots, 1)
    pairs = np.arange(first.shape[0])[:, None]
    columns_i = np.stack((2 * first, 2 * first + 1), axis=1)
    columns_j = np.stack((2 * second, 2 * second + 1), axis=1)
    squared = ROBOT_DISTANCE * ROBOT_DISTANCE

    def values(x: FloatArray) -> FloatArray:
        positions = x.reshape(robots, 2)
        delta = positions[first] - positions[second]
        result: FloatArray = (delta * delta).sum(axis=1) - squared
        return result

    def gradients(x: FloatArray) -> FloatArray:
        positions = x.reshape(robots, 2)
        delta = 2.0 * (positions[first] - positions[second])
        rows = np.zeros((first.shape[0], 2 * robots))
        rows[pairs, columns_i] = delta
        rows[pairs, columns_j] = -delta
        return rows

    return VectorizedBarrier(values, gradients, dim=2 * robots, size=first.shape[0], name="pairs")


def loop_rows(robots: int) -> Rows:
    """The loop floor's rows: every pair's hand-written h_ij and ∇h_ij called in a loop."""
    first, second = np.triu_indices(robots, 1)
    pairs = zip(first.tolist(), second.tolist(), strict=True)
    functions = [pair_functions(i, j, robots) for i, j in pairs]

    def rows(x: FloatArray, u_nom: FloatArray) -> tuple[FloatArray, FloatArray]:
        h = np.array([value(x) for value, _ in functions])
        A = np.array([gradient(x) for _, gradient in functions])
        return A, -h

    return rows


def user_barrier_cases(rng: np.random.Generator, states: int, robots: int = ROBOTS) -> list[Case]:
    """The 6 robots in a 2 m square: ``binding`` (every robot drives at the centre, 0.5–1 m/s,
    the rows bind) and ``free`` (spread ≥ 0.6 m apart, driving outwards at 0.05–0.2 m/s:
    the QP keeps u_nom); states whose reference does not match the case's kind are redrawn."""
    n = 2 * robots
    smooth, vectorized = smooth_pair_barriers(robots), vectorized_pair_barrier(robots)
    H = 2.0 * np.eye(n)
    floor_rows = robot_rows(robots)

    def filtered(barrier: Barrier) -> Solve:
        safety = hnbf.SafetyFilter(
            SingleIntegrator(n),
            barrier,
            alpha=class_k.linear(1.0),
            eps=ALL_ROWS_EPS,
            alpha_argument="component",
        )
        return lambda x, u_nom: safety.filter(x, u_nom).u

    def draw(binding: bool) -> Sample:
        while True:
            positions = rng.uniform(-1.0, 1.0, (robots, 2))
            directions = positions / np.linalg.norm(positions, axis=1, keepdims=True)
            if binding:
                u_nom = (-rng.uniform(0.5, 1.0, robots)[:, None] * directions).ravel()
            else:
                u_nom = (rng.uniform(0.05, 0.2, robots)[:, None] * directions).ravel()
            x = positions.ravel()
            if vectorized.value(x) < (0.0 if binding else 0.6**2 - ROBOT_DISTANCE**2):
                continue
            reference = reference_solve(H, floor_rows, None, x, u_nom)
            if (float(np.abs(reference - u_nom).max()) > BINDING_TOLERANCE) == binding:
                return x, u_nom

    cases = []
    for kind in ("binding", "free"):
        samples = [draw(kind == "binding") for _ in range(states)]
        solvers: dict[str, Solve | str] = {
            "smooth": filtered(smooth),
            "vectorized": filtered(vectorized),
            "loop floor": floor_solver(H, loop_rows(robots), None),
            "floor": floor_solver(H, floor_rows, None),
            "cbfpy": _peer(lambda: _cbfpy_robots(robots)),
        }
        problem = f"6 robots, user barriers, {kind}"
        cases.append(Case(problem, len(vectorized), samples, H, floor_rows, None, solvers))
    return cases


def run_user_barriers(
    out_dir: Path | None = None, *, states: int = 40, rounds: int = 20, seed: int = 0
) -> list[dict[str, Any]]:
    """Check and time the user-barrier problem (binding and free); optionally write it.

    Every implementation's answers are checked against quadprog first (the hnbf filters and
    both floors to :data:`EXACT_TOLERANCE`, cbfpy to :data:`CBFPY_TOLERANCE`), then the five
    are timed in interleaved rounds. Written as ``peers_user_barriers.json`` and ``.md``.

    Returns:
        One dict per case: ``problem``, ``size`` (pairs), ``states``, ``rounds``,
        ``binding_share``, per implementation of :data:`USER_IMPLEMENTATIONS`
        ``<name>_status``, ``<name>_median_us``, ``<name>_p99_us`` and ``<name>_error``, and
        the ratios ``<a>_over_<b>`` of the medians (None when either was not timed).
    """
    results: list[dict[str, Any]] = []
    for case in user_barrier_cases(np.random.default_rng([seed, 23]), states):
        entry = checked_timings(case, rounds, USER_IMPLEMENTATIONS)
        for mine in ("smooth", "vectorized"):
            for other in ("loop_floor", "floor", "cbfpy"):
                a, b = entry[f"{mine}_median_us"], entry[f"{other}_median_us"]
                entry[f"{mine}_over_{other}"] = None if a is None or b is None else a / b
        results.append(entry)
    write_results(out_dir, "peers_user_barriers", results, user_barrier_table(results))
    return results


def user_barrier_table(results: list[dict[str, Any]]) -> str:
    """The user-barrier results as a markdown table (µs, median (p99); ratios of medians)."""

    def cell(entry: dict[str, Any], key: str) -> str:
        status = entry[f"{key}_status"]
        if status == "ok":
            return f"{entry[f'{key}_median_us']:.1f} ({entry[f'{key}_p99_us']:.1f})"
        return "not installed" if status.startswith("not ") else f"**{status.split(':')[0]}**"

    def ratio(value: float | None) -> str:
        return "–" if value is None else f"{value:.2f}"

    lines = [
        "6 robots, 15 pairs written by a user: hnbf with 15 SmoothBarriers (`smooth`) or one "
        "VectorizedBarrier (`vector`), a floor calling the same per-pair functions in a loop "
        "(`loop`), the vectorised floor (`floor`) and cbfpy; µs per call, median (p99).",
        "",
        "| case | binding | smooth | vector | loop | floor | cbfpy | smooth ÷ loop "
        "| vector ÷ loop | vector ÷ floor | vector ÷ cbfpy | smooth ÷ cbfpy |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for entry in results:
        lines.append(
            f"| {entry['problem'].rsplit(', ', 1)[-1]} | {100 * entry['binding_share']:.0f} % | "
            + " | ".join(
                cell(entry, key) for key in ("smooth", "vectorized", "loop_floor", "floor", "cbfpy")
            )
            + " | "
            + " | ".join(
                ratio(entry[key])
                for key in (
                    "smooth_over_loop_floor",
                    "vectorized_over_loop_floor",
                    "vectorized_over_floor",
                    "vectorized_over_cbfpy",
                    "smooth_over_cbfpy",
                )
            )
            + " |"
        )
    return "\n".join(lines)


# ---------------------------------------------------------------------------- checks, timing
def relative_error(u: FloatArray, reference: FloatArray) -> float:
    """‖u − u_ref‖∞ / (1 + ‖u_ref‖∞)."""
    u = np.asarray(u, dtype=np.float64)
    if u.shape != reference.shape or not np.isfinite(u).all():
        return math.inf
    return float(np.abs(u - reference).max() / (1.0 + np.abs(reference).max()))


def check(case: Case) -> tuple[dict[str, str], dict[str, float], float]:
    """Every implementation's answers against the reference (also the warm-up: jit, caches).

    Returns:
        Per implementation, ``"ok"``, ``"wrong on k/N states"``, ``"failed: …"`` or the
        reason it is skipped; per implementation the largest relative error (NaN when not
        run); and the share of states on which the reference moved u_nom (binding rows).
    """
    references = [
        reference_solve(case.H, case.rows, case.bounds, first, u_nom)
        for first, u_nom in case.samples
    ]
    binding = [
        float(np.abs(ref - u_nom).max()) > BINDING_TOLERANCE
        for ref, (_, u_nom) in zip(references, case.samples, strict=True)
    ]
    status: dict[str, str] = {}
    errors: dict[str, float] = {}
    for name, solve in case.solvers.items():
        errors[name] = math.nan
        if isinstance(solve, str):
            status[name] = solve
            continue
        tolerance = CBFPY_TOLERANCE if name == "cbfpy" else EXACT_TOLERANCE
        try:
            found = [
                relative_error(solve(first, u_nom), ref)
                for (first, u_nom), ref in zip(case.samples, references, strict=True)
            ]
        except Exception as error:  # reported in the table, never timed
            status[name] = f"failed: {type(error).__name__}: {error}"
            logger.warning("%s on %s %d: %s", name, case.problem, case.size, status[name])
            continue
        errors[name] = max(found)
        wrong = sum(error > tolerance for error in found)
        status[name] = "ok" if not wrong else f"wrong on {wrong}/{len(found)} states"
        if wrong:
            logger.warning("%s on %s %d: %s", name, case.problem, case.size, status[name])
    return status, errors, sum(binding) / len(binding)


def interleaved(
    solvers: Mapping[str, Callable[..., object]], samples: list[tuple[Any, ...]], rounds: int
) -> dict[str, list[int]]:
    """Each solver on every sample once per round, ``rounds`` rounds, timed call by call [ns].

    The order of the solvers rotates from round to round, so load from other processes falls
    on all alike and none always runs first.
    """
    names = list(solvers)
    timings: dict[str, list[int]] = {name: [] for name in names}
    clock = time.perf_counter_ns
    for index in range(rounds):
        shift = index % len(names)
        for name in names[shift:] + names[:shift]:
            solve, samples_ns = solvers[name], timings[name]
            gc.disable()
            try:
                for sample in samples:
                    start = clock()
                    solve(*sample)
                    samples_ns.append(clock() - start)
            finally:
                gc.enable()
    return timings


def checked_timings(case: Case, rounds: int, names: Sequence[str]) -> dict[str, Any]:
    """Check, then time, every implementation of one case: its JSON entry with, per name
    (spaces as underscores), ``<name>_status``, ``_median_us``, ``_p99_us`` and ``_error``."""
    status, errors, binding = check(case)
    runnable = {
        name: solve
        for name, solve in case.solvers.items()
        if not isinstance(solve, str) and status[name] == "ok"
    }
    timings = interleaved(runnable, list(case.samples), rounds)
    entry: dict[str, Any] = {
        "problem": case.problem,
        "size": case.size,
        "states": len(case.samples),
        "rounds": rounds,
        "binding_share": binding,
    }
    for name in names:
        key = name.replace(" ", "_")
        median, p99 = median_p99_us(timings[name]) if name in timings else (None, None)
        entry[f"{key}_status"] = status.get(name, "not run")
        entry[f"{key}_median_us"], entry[f"{key}_p99_us"] = median, p99
        error = errors.get(name, math.nan)
        entry[f"{key}_error"] = None if math.isnan(error) else error
    return entry


def time_case(case: Case, rounds: int) -> dict[str, Any]:
    """Check, then time, every implementation of one case; the result's JSON entry."""
    entry = checked_timings(case, rounds, IMPLEMENTATIONS)
    for peer in ("floor", "strict floor", "cbfpy"):
        mine, other = entry["hnbf_median_us"], entry[f"{peer.replace(' ', '_')}_median_us"]
        ratio = None if mine is None or other is None else mine / other
        entry[f"hnbf_over_{peer.replace(' ', '_')}"] = ratio
    entry["goal"], entry["met"] = goal_status(entry)
    return entry


def scan_entry(
    rng: np.random.Generator, states: int, rounds: int, steps: dict[str, float | None]
) -> dict[str, Any]:
    """Problem 3: building a 360-beam LaserScan, checked against the polar formula, timed.

    Args:
        rng: draws the ranges.
        states: range arrays.
        rounds: timed constructions of each array.
        steps: hnbf's median 360-point step [µs] of problems 1 and 2 (None if not measured),
            keyed ``"binding"`` and ``"not binding"``.
    """
    angle_min, increment = -math.pi, 2.0 * math.pi / SCAN_BEAMS
    samples = scan_samples(rng, states)
    angles = angle_min + increment * np.arange(SCAN_BEAMS)

    def build(ranges: FloatArray) -> LaserScan:
        return LaserScan(ranges, angle_min, increment, *SCAN_RANGE)

    error = 0.0
    for ranges in samples:
        scan = build(ranges)
        valid = np.isfinite(ranges) & (ranges >= SCAN_RANGE[0]) & (ranges <= SCAN_RANGE[1])
        expected = ranges[valid, None] * np.column_stack((np.cos(angles), np.sin(angles)))[valid]
        error = max(error, relative_error(scan.points(), expected))
    sweep = LaserScan(samples[0], angle_min, increment, *SCAN_RANGE)
    status = "ok" if error <= EXACT_TOLERANCE else "wrong points"
    if any(sweep.with_ranges(r).points().tobytes() != build(r).points().tobytes() for r in samples):
        status = "with_ranges differs from the constructor"

    def build_again(ranges: FloatArray) -> LaserScan:
        return sweep.with_ranges(ranges)

    timings = (
        interleaved({"hnbf": build, "with_ranges": build_again}, [(r,) for r in samples], rounds)
        if status == "ok"
        else {}
    )
    median, p99 = median_p99_us(timings["hnbf"]) if timings else (None, None)
    entry: dict[str, Any] = {
        "problem": "LaserScan 360",
        "size": SCAN_BEAMS,
        "states": states,
        "rounds": rounds,
        "binding_share": None,
        "hnbf_status": status,
        "hnbf_median_us": median,
        "hnbf_p99_us": p99,
        "hnbf_error": error,
        "with_ranges_median_us": median_p99_us(timings["with_ranges"])[0] if timings else None,
    }
    for name in ("floor", "strict_floor", "cbfpy"):
        entry.update(
            {
                f"{name}_status": "not applicable",
                f"{name}_median_us": None,
                f"{name}_p99_us": None,
                f"{name}_error": None,
            }
        )
    entry["hnbf_over_floor"] = entry["hnbf_over_strict_floor"] = entry["hnbf_over_cbfpy"] = None
    for key, step in steps.items():
        ratio = None if median is None or step is None else median / step
        entry[f"over_{key.replace(' ', '_')}_step"] = ratio
    entry["goal"], entry["met"] = goal_status(entry)
    return entry


def goal_status(entry: dict[str, Any]) -> tuple[str, str]:
    """The goal of the entry's problem and ``"met"``, ``"not met"`` or why it is undecided."""
    text, limit, beat_peer = GOALS[entry["problem"]]
    if entry["problem"] == "LaserScan 360":
        median = entry["hnbf_median_us"]
        if median is None:
            return text, "– (not measured)"
        return text, "met" if median <= SCAN_GOAL_US else "not met"
    ratio = entry["hnbf_over_floor"]
    strict = entry.get("hnbf_over_strict_floor")
    if ratio is not None and strict is not None:
        ratio = max(ratio, strict)  # the stricter floor (issue 23)
    if ratio is None or limit is None:
        return text, "– (not measured)"
    met = ratio <= limit
    if not beat_peer:
        return text, "met" if met else "not met"
    peer = entry["hnbf_over_cbfpy"]
    if peer is None:
        return text, ("met" if met else "not met") + " (floor part; cbfpy not run)"
    return text, "met" if met and peer < 1.0 else "not met"


def run(
    out_dir: Path | None = None,
    *,
    points: tuple[int, ...] = POINTS,
    states: int = 40,
    rounds: int = 20,
    seed: int = 0,
) -> list[dict[str, Any]]:
    """Check and time hnbf, the floor and cbfpy on every problem; optionally write it.

    Args:
        out_dir: if given, ``peers.json`` and ``peers.md`` (the table) go there.
        points: the K of the LIDAR problems.
        states: states (point sets, range arrays) per problem.
        rounds: interleaved rounds; every implementation calls once per state per round.
        seed: seed of the state generators.

    Returns:
        One dict per (problem, size): ``problem``, ``size`` (K, disks, pairs or beams),
        ``states``, ``rounds``, ``binding_share`` (share of states where the reference moved
        u_nom), per implementation ``<name>_status`` (``"ok"``, a wrong answer, a failure or
        why it was skipped), ``<name>_median_us``, ``<name>_p99_us`` and ``<name>_error`` (its
        largest relative error; None when not run), ``hnbf_over_floor``, ``hnbf_over_cbfpy``,
        ``goal`` and ``met``; the LaserScan entry has ``over_binding_step`` and
        ``over_not_binding_step`` instead of the peers' ratios.
    """
    results: list[dict[str, Any]] = []
    for case in make_cases(points, states, seed):
        logger.info("checking and timing %s, size %d", case.problem, case.size)
        results.append(time_case(case, rounds))
    steps: dict[str, float | None] = {
        key: next(
            (
                e["hnbf_median_us"]
                for e in results
                if e["problem"] == f"LIDAR {key}" and e["size"] == SCAN_BEAMS
            ),
            None,
        )
        for key in ("binding", "not binding")
    }
    scan = scan_entry(np.random.default_rng([seed, 3]), states, rounds, steps)
    results.insert(2 * len(points), scan)
    write_results(out_dir, "peers", results, markdown_table(results))
    return results


def run_sections(
    out_dir: Path | None = None,
    *,
    points: tuple[int, ...] = POINTS,
    states: int = 40,
    rounds: int = 20,
    seed: int = 0,
) -> dict[str, list[dict[str, Any]]]:
    """Every table of the peers benchmark in one run: ``"peers"`` (:func:`run`),
    ``"user barriers"`` (:func:`run_user_barriers`: 15 ``SmoothBarrier`` pairs and the
    ``VectorizedBarrier``) and ``"ros"`` (:func:`benchmarks.bench_ros.run`: the message,
    fresh-scan, node-core and replay rows), each written into ``out_dir`` as its module does."""
    from benchmarks import bench_ros

    return {
        "peers": run(out_dir, points=points, states=states, rounds=rounds, seed=seed),
        "user barriers": run_user_barriers(out_dir, states=states, rounds=rounds, seed=seed),
        "ros": bench_ros.run(
            out_dir,
            states=states,
            rounds=rounds,
            replay_scans=min(300, 10 * states),
            replay_rounds=min(5, rounds),
            seed=seed,
        ),
    }


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    found = []
    for name in ("daqp", "quadprog", "numba", "cbfpy", "elastiqp", "jax"):
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            found.append(f"{name} not installed")
    from hnbf import _jit

    state = "on" if _jit.enabled() else "off (HNBF_JIT=0 or no numba)"
    found.append(f"hnbf's compiled kernels {state}")
    return ", ".join(found)


def _size(entry: dict[str, Any]) -> str:
    labels = {"LaserScan 360": "beams", "disks": "disks", "6 robots": "pairs"}
    label = labels.get(entry["problem"])
    return f"K = {entry['size']}" if label is None else f"{entry['size']} {label}"


def _cell(entry: dict[str, Any], name: str) -> str:
    name = name.replace(" ", "_")
    status = entry[f"{name}_status"]
    if status == "ok":
        return f"{entry[f'{name}_median_us']:.1f} ({entry[f'{name}_p99_us']:.1f})"
    if status.startswith("not "):
        return "–" if status in ("not applicable", "not run") else "not installed"
    return f"**{status.split(':')[0]}**"


def markdown_table(results: list[dict[str, Any]]) -> str:
    """The results as a markdown table, with the CPU and the versions in the header."""

    def ratio(value: float | None) -> str:
        return "–" if value is None else f"{value:.2f}"

    lines = [
        f"hnbf against a hand-written floor (NumPy rows + daqp.solve) and cbfpy + elastiqp; "
        f"CPU: {cpu_model()}; Python {platform.python_version()}, NumPy {np.__version__}, "
        f"{_versions()}; µs per call, median (p99).",
        "",
        "| problem | size | binding | hnbf µs | floor µs | strict floor µs | cbfpy µs "
        "| hnbf ÷ floor | hnbf ÷ strict floor | hnbf ÷ cbfpy | goal | met |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    for entry in results:
        share = entry["binding_share"]
        if entry["problem"] == "LaserScan 360":
            floor_ratio = (
                f"÷ step: {ratio(entry.get('over_binding_step'))} / "
                f"{ratio(entry.get('over_not_binding_step'))}"
            )
        else:
            floor_ratio = ratio(entry["hnbf_over_floor"])
        lines.append(
            f"| {entry['problem']} | {_size(entry)} | "
            f"{'–' if share is None else f'{100 * share:.0f} %'} | {_cell(entry, 'hnbf')} | "
            f"{_cell(entry, 'floor')} | {_cell(entry, 'strict floor')} | "
            f"{_cell(entry, 'cbfpy')} | {floor_ratio} | "
            f"{ratio(entry.get('hnbf_over_strict_floor'))} | "
            f"{ratio(entry['hnbf_over_cbfpy'])} | {entry['goal']} | {entry['met']} |"
        )
    notes = {
        f"{name}: {entry[f'{key}_status']}"
        for entry in results
        for name, key in ((n, n.replace(" ", "_")) for n in IMPLEMENTATIONS)
        if entry[f"{key}_status"] not in ("ok", "not applicable", "not run")
    }
    lines += [
        "",
        "Every answer was checked against quadprog on the same QP before timing (hnbf and the "
        f"floor to {EXACT_TOLERANCE:g}, cbfpy to {CBFPY_TOLERANCE:g}, relative); a bold cell "
        'is an implementation that failed the check and was not timed. "binding": share of '
        "states where the QP moved u_nom. The LaserScan row's ratio is its build over hnbf's "
        "360-point step (binding / not binding)."
        + "".join(
            f" The next scan of a sweep (LaserScan.with_ranges, the same scan) takes "
            f"{entry['with_ranges_median_us']:.1f} µs."
            for entry in results
            if entry.get("with_ranges_median_us") is not None
        ),
    ]
    if notes:
        lines += ["", *(f"- {note}" for note in sorted(notes))]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Command line: run the benchmark and print the markdown table (``--user-barriers``:
    only the user-written barriers' table, :func:`run_user_barriers`)."""
    from benchmarks import QUICK

    arguments = sys.argv[1:] if argv is None else argv
    if "--user-barriers" in arguments:
        rest = [argument for argument in arguments if argument != "--user-barriers"]
        quick = {key: QUICK["peers"][key] for key in ("states", "rounds")}
        title = "User-written barriers: SmoothBarrier per pair against VectorizedBarrier"
        command_line(title, quick, run_user_barriers, user_barrier_table, rest)
        return
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for json and md")
    parser.add_argument("--quick", action="store_true", help="fewer samples (smoke test)")
    args = parser.parse_args(arguments)
    from benchmarks import bench_ros

    sections = run_sections(args.out, **(QUICK["peers"] if args.quick else {}))
    tables = (
        markdown_table(sections["peers"]),
        user_barrier_table(sections["user barriers"]),
        bench_ros.markdown_table(sections["ros"]),
    )
    print("\n\n".join(tables))  # a command line: print is its output


if __name__ == "__main__":
    main()
