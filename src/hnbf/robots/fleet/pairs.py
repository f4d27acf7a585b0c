"""The pair rows of the fleet filter (:mod:`hnbf.robots.multi_robot`): h_ij = ‖p_i − p_j‖² − d_ij²
for every pair at once, the per-robot composites and the almost-active pairs, their rows
2 (p_i − p_j)ᵀ(ṗ_i − ṗ_j) ≥ −α(h_ij), and the test that u_nom solves every QP.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.class_k import (
    Power,
)
from hnbf.robots.fleet.scene import (
    _I,
    BoolArray,
    ComplexArray,
    IntArray,
    _all,
    _as_complex,
    _min,
    _Obstacles,
    _Rows,
    _Scene,
)

if TYPE_CHECKING:
    from hnbf.robots.multi_robot import MultiRobotFilter


def _points(self: MultiRobotFilter, x: FloatArray) -> tuple[ComplexArray | None, ComplexArray]:
    """The controlled points as complex numbers p = x + iy, with e = exp(iθ) and p = s + l e
    for the NID point (unicycles; e is None for single integrators)."""
    e: ComplexArray | None = None
    z = _as_complex(x)
    if self.dynamics == "unicycle":
        e = np.exp(x[:, 2] * _I)
        z = z + self.nid_offset * e
    return e, z


def _composite(
    self: MultiRobotFilter,
    pair_min: FloatArray,
    obstacles: _Obstacles | None,
    blind: BoolArray | None,
) -> tuple[FloatArray, FloatArray]:
    """(N,) h_i = min(h_i^obs, min_j h_ij) [m²] from ``pair_min`` = min_j h_ij, and the
    almost-active threshold h_i + ε; a blind robot's threshold is from its pairs alone and its
    h is NaN (unknown)."""
    composite = pair_min if obstacles is None else np.minimum(obstacles[0], pair_min)
    reach = composite + self.eps
    if blind is not None and blind.any():
        reach[blind] = pair_min[blind] + self.eps
        composite = composite.copy()
        composite[blind] = math.nan
    return composite, reach


def _compose(
    self: MultiRobotFilter, x: FloatArray, obstacles: _Obstacles | None, blind: BoolArray | None
) -> _Scene:
    """Pair barriers (N, N), per-robot composites and the almost-active rows."""
    e, z = self._points(x)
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
    composite, reach = self._composite(_min(H, axis=1), obstacles, blind)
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


def _rows(self: MultiRobotFilter, scene: _Scene) -> _Rows:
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


def _settled(self: MultiRobotFilter, scene: _Scene, nominal: FloatArray) -> bool:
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


def _alpha(self: MultiRobotFilter, h: FloatArray) -> FloatArray:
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


def _side_gains(
    self: MultiRobotFilter, dz: ComplexArray, e: ComplexArray | None, I: IntArray, J: IntArray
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
