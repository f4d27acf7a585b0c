"""Each robot's own two-input QP in the fleet filter: the decentralized halves of the pair rows
(Wang, Ames & Egerstedt 2017), and the robots without a kept pair of the centralized blocks,
by one DAQP block or the batched planar kernel.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.filtering.solve import solve, solve_planar_batch
from hnbf.robots.batch_rows import padded_rows
from hnbf.robots.fleet.groups import (
    _unsettled,
)
from hnbf.robots.fleet.result import (
    _CODE,
)
from hnbf.robots.fleet.scene import (
    CodeArray,
    IntArray,
    _Flat,
    _Rows,
)

if TYPE_CHECKING:
    from hnbf.robots.multi_robot import MultiRobotFilter

SMALL_BLOCK = 16
"""Most robots whose own QPs are solved as one block-diagonal QP by DAQP rather than by the
batched planar kernel (:meth:`MultiRobotFilter._singles`); a chosen threshold that no
benchmark sweep backs (``bench_multi`` times the default)."""


def _decentralized(
    self: MultiRobotFilter, rows: _Rows, nominal: FloatArray, halt: CodeArray | None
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
    self: MultiRobotFilter,
    flat: _Flat,
    nominal: FloatArray,
    robots: IntArray,
    u: FloatArray,
    codes: CodeArray,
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


def _batched(
    self: MultiRobotFilter,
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
    solved, ok = solve_planar_batch(A1, A2, ALPHA, nominal[robots], self._inverse_weight,
                                    lower, upper, SLACK)  # fmt: skip
    u[robots] = solved
    for index in np.flatnonzero(~ok).tolist():
        i = int(robots[index])
        kept = ALPHA[index] < math.inf
        G = -np.column_stack((A1[index, kept], A2[index, kept]))
        qp = self._qp(G, ALPHA[index, kept], nominal[i], lower, upper)
        u[i], state = self._solve_one(qp, nominal[i], f"robot {i}")
        codes[i] = _CODE[state]
