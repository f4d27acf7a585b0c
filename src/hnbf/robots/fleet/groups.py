"""The centralized QP of the fleet filter: by its independent blocks (the connected groups of
the kept pairs, exactly) or as one QP over all 2N inputs, and the solve and policy tail of
each.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.barriers import ActiveSet
from hnbf.core.filtering import policy
from hnbf.core.filtering.qp import SafetyQP
from hnbf.core.filtering.solve import direct_solver, solve
from hnbf.robots.batch_rows import within_ball
from hnbf.robots.fleet.result import (
    _CODE,
    OPTIMAL,
    UNCONSTRAINED,
)
from hnbf.robots.fleet.scene import (
    BoolArray,
    CodeArray,
    IntArray,
    _Flat,
    _Rows,
)

if TYPE_CHECKING:
    from hnbf.robots.multi_robot import MultiRobotFilter

SPARSE_BACKENDS = frozenset({"clarabel", "piqp", "osqp", "proxsuite"})
"""Backends handed the centralized QP with ``scipy.sparse`` rows and Hessian."""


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


def _unknown_rows(count: int, n: int) -> Any:
    """The loader of an ActiveSet whose rows the multi-robot result does not expose."""

    def load() -> tuple[FloatArray, FloatArray, FloatArray, tuple[tuple[int, ...], ...]]:
        return np.zeros(count), np.zeros((count, n)), np.zeros(count), ((),) * count

    return load


def _bounds(self: MultiRobotFilter, halt: CodeArray | None) -> tuple[FloatArray, FloatArray]:
    """(N, 2) lower and upper bounds; a stopped robot's are its stop."""
    if halt is None:
        return self._lower_n, self._upper_n
    stopped = halt >= 0
    lower, upper = self._lower_n.copy(), self._upper_n.copy()
    lower[stopped] = self._stop
    upper[stopped] = self._stop
    return lower, upper


def _start(
    self: MultiRobotFilter, nominal: FloatArray, halt: CodeArray | None, constrained: IntArray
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


def _alphas(self: MultiRobotFilter, rows: _Rows) -> tuple[FloatArray, FloatArray]:
    """α(h) of the obstacle rows and of the pairs of ``rows``, computed once."""
    if rows.alpha_o is None:
        rows.alpha_o = self._alpha(rows.h_o)
    if rows.alpha_p is None:
        rows.alpha_p = self._alpha(rows.pair_h)
    return rows.alpha_o, rows.alpha_p


def _blocks(
    self: MultiRobotFilter, rows: _Rows, nominal: FloatArray, halt: CodeArray | None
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
    self: MultiRobotFilter,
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
    self: MultiRobotFilter,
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
    self: MultiRobotFilter,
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
    self: MultiRobotFilter, rows: _Rows, nominal: FloatArray, halt: CodeArray | None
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
    self: MultiRobotFilter,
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
    self: MultiRobotFilter, qp: SafetyQP, nominal: FloatArray, where: str, backend: str = "dense"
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


def _solver(self: MultiRobotFilter, m: int, backend: str) -> tuple[FloatArray, Any]:
    """The Hessian of ``m/2`` robots and its raw-array solver (``"dense"`` or ``"daqp"``;
    None for another backend), kept per size."""
    key = (m, backend)
    cached = self._solvers.get(key)
    if cached is None:
        P = np.kron(np.eye(m // 2), self._P)
        cached = self._solvers[key] = (P, direct_solver(backend, P))
    return cached
