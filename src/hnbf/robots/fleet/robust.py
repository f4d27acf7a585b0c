"""The fleet filter at the control rate (the robust path of :mod:`hnbf.robots.multi_robot`):
the speed bounds, the sampled pair and obstacle rows of :mod:`hnbf.core.sampled`, the
message age, non-cooperative robots and per-robot bounds.
"""

from __future__ import annotations

import math
from functools import partial
from time import perf_counter
from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import FloatArray
from hnbf.core.sampled import sampled_decay
from hnbf.errors import InvalidParameterError
from hnbf.robots.fleet.groups import (
    _unsettled,
)
from hnbf.robots.fleet.result import (
    OPTIMAL,
    RECOVERING,
    RELAXED,
    UNCONSTRAINED,
    MultiRobotResult,
)
from hnbf.robots.fleet.scene import (
    BoolArray,
    CodeArray,
    IntArray,
    _Flat,
    _min,
    _Obstacles,
    _Rows,
    _Scene,
)

if TYPE_CHECKING:
    from hnbf.robots.multi_robot import MultiRobotFilter


def _motion_bounds(self: MultiRobotFilter) -> tuple[FloatArray, FloatArray]:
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


def _check_bounds_needed(self: MultiRobotFilter) -> None:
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
    self: MultiRobotFilter,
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
    e, z = self._points(x)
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
    composite, reach = self._composite(_min(arg, axis=1), obstacles, blind)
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


def _pair_decay(
    self: MultiRobotFilter,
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
    self: MultiRobotFilter,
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
    self: MultiRobotFilter,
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
        relative = self._speed[robot] if point_speed is None else self._speed[robot] + point_speed
        threshold = np.maximum(threshold, (d + self.timing.horizon * relative) ** 2 - d * d)
    keep = (h_o <= threshold) & filtered[robot]
    return robot, a1, a2, h_o, keep


def _obstacle_decay(
    self: MultiRobotFilter, robot: IntArray, h: FloatArray, point_speed: FloatArray | None = None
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
    self: MultiRobotFilter,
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


def _robust_singles(self: MultiRobotFilter, flat: _Flat, nominal: FloatArray, robots: IntArray,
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
