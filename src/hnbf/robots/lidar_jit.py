"""One compiled call for Alg. 2 (numba, the ``fast`` extra).

:func:`points_step` does what :class:`~hnbf.LidarSafetyFilter` does in NumPy for an (N, 2)
array of robot-frame points with α(h) = γ h^p and the planar backend (:func:`scan_step` for
a scan's beams and :func:`moved_step` for the stored scan at the current pose, eq. (15),
alike), in one pass over the points and with no temporary array: the bound on the
coordinates, h_i = ‖q_i‖² − d² with q_i = l e1 − z_i, h = min h_i and I_ε = {i : h_i ≤ h +
ε}, the certificate from h alone, the check of u_nom on every row, and QP (14) by the
compiled planar method, reached through the pipeline's planar stage
(:func:`hnbf.core.filtering.planar.compiled_rows_kernel`). Every float operation is the NumPy
path's, in the same order, so both give the same command bit for bit
(``tests/robots/test_lidar_jit.py``).

It decides only the common outcomes: u_nom kept (certified or checked) or QP (14) solved
exactly. Anything else (no point, a coordinate beyond :data:`~hnbf.robots.lidar.MAX_COORDINATE`
or not finite, an α(h_i) that overflows, a degenerate or infeasible QP) returns
:data:`UNDECIDED` and the filter runs its NumPy pipeline, which raises the typed error or
applies the policy: one policy, written once. Import this module only when
:func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hnbf._jit import compile_kernel
from hnbf.core.filtering.planar import compiled_rows_kernel, ratio_screen
from hnbf.robots import laser_scan_jit

__all__ = [
    "INVALID", "KEPT", "PARAMETERS", "SOLVED", "UNDECIDED", "compiled_filter_step",
    "compiled_fresh_moved_step", "compiled_fresh_scan_step", "compiled_fresh_store_step",
    "compiled_moved_step", "compiled_points_step", "compiled_scan_step",
    "compiled_scan_store_step", "compiled_store_step", "filter_step", "fresh_moved_step",
    "fresh_scan_step", "fresh_store_step", "moved_step", "points_step", "scan_step",
    "scan_store_step", "store_rows", "store_step",
]  # fmt: skip

UNDECIDED = 0
"""The kernel leaves the call to the NumPy pipeline."""
KEPT = 1
"""u_nom satisfies every row of I_ε and the bounds: u = u_nom, status ``"optimal"``."""
SOLVED = 2
"""QP (14) was solved by the planar method: u is finite and its residual (in the rows' own
units) is returned for the acceptance test (:func:`hnbf.core.filtering.qp.within_tolerance`)."""
INVALID = -1
"""A point coordinate is not finite or beyond the bound: the filter raises the typed error."""

PARAMETERS = (
    "l", "d2", "eps", "gamma", "p", "t11", "t12", "t21", "t22", "g11", "g12", "g21", "g22",
    "n_scale", "orthogonal_scale", "bounded", "v_min", "omega_min", "v_max", "omega_max",
    "max_coordinate", "recovery", "control_period", "speed_bound", "turn_bound",
)  # fmt: skip
"""The entries of the kernel's ``parameters`` vector, in order (NaN orthogonal_scale: none).

``control_period`` is T [s], 0 for the continuous-time rows; ``speed_bound`` V = ‖(v̄, l ω̄)‖
[m/s] and ``turn_bound`` ω̄ [rad/s] are the motion bound of the NID point under the input
bounds (``LidarSafetyFilter._motion``). What changes from call to call, τ + the scan's age and
the margin's reach, is not here: every step takes them as the scalars ``latency`` and
``reach`` (ignored when T = 0), so one parameters vector serves every call and thread."""

_OUTPUTS = "Tuple((int64, float64, int64, float64))"
_BUFFERS = "float64[::1], int64[::1], float64[::1]"
"""The caller's output buffers of every step: the values (N,), the indices (N,) and u (2,).
numba returns a scalar tuple at a fraction of the cost of boxing each array it allocates."""
POINTS_SIGNATURE = tuple(
    f"{_OUTPUTS}({points}, float64, float64, float64, float64, float64[::1], float64[:, ::1], "
    f"{_BUFFERS})"
    # A caller's array, or a read-only one (LaserScan.points()).
    for points in ("float64[:, ::1]", "Array(float64, 2, 'C', readonly=True)")
)
FILTER_SIGNATURE = tuple(
    f"{_OUTPUTS}({points}, float64, float64, float64[::1], float64[:, ::1], float64[::1])"
    for points in ("float64[:, ::1]", "Array(float64, 2, 'C', readonly=True)")
)
SCAN_SIGNATURE = _OUTPUTS + (
    # The scan's ranges and the filter's cached direction tables are read-only arrays.
    "(Array(float64, 1, 'C', readonly=True), Array(float64, 1, 'C', readonly=True), "
    "Array(float64, 2, 'C', readonly=True), float64, float64, float64, float64, float64[::1], "
    f"float64[:, ::1], {_BUFFERS})"
)

MOVED_SIGNATURE = _OUTPUTS + (
    # The stored scan's z_x, z_y and ‖z‖² are read-only; the frame is (cos Δ, sin Δ, b_x, b_y).
    "(Array(float64, 1, 'C', readonly=True), Array(float64, 1, 'C', readonly=True), "
    "Array(float64, 1, 'C', readonly=True), UniTuple(float64, 4), float64, float64, float64, "
    f"float64, float64[::1], float64[:, ::1], {_BUFFERS})"
)

STORE_SIGNATURE = tuple(
    f"float64({points}, float64, float64[:, ::1])"
    # A caller's array, or a read-only one (LaserScan.points()).
    for points in ("float64[:, ::1]", "Array(float64, 2, 'C', readonly=True)")
)
SCAN_STORE_SIGNATURE = (
    # The scan's obstacle ranges and mask, the cached direction tables (all read-only).
    "float64(Array(float64, 1, 'C', readonly=True), Array(boolean, 1, 'C', readonly=True), "
    "Array(float64, 1, 'C', readonly=True), Array(float64, 1, 'C', readonly=True), float64, "
    "float64, float64, float64[:, ::1], float64[:, ::1])"
)

FRESH_STORE_SIGNATURE = (
    # The scan's raw ranges and the cached direction tables are read-only.
    "Tuple((int64, int64, float64))(Array(float64, 1, 'C', readonly=True), float64, float64, "
    "boolean[:, ::1], Array(float64, 1, 'C', readonly=True), Array(float64, 1, 'C', "
    "readonly=True), float64, float64, float64, float64[:, ::1], float64[:, ::1])"
)

FRESH_MOVED_SIGNATURE = (
    "Tuple((int64, int64, float64, int64, float64, int64, float64))("
    "Array(float64, 1, 'C', readonly=True), float64, float64, boolean[:, ::1], "
    "Array(float64, 1, 'C', readonly=True), Array(float64, 1, 'C', readonly=True), float64, "
    "float64, float64[:, ::1], float64[:, ::1], UniTuple(float64, 4), float64, float64, "
    f"float64, float64, float64[::1], float64[:, ::1], {_BUFFERS})"
)

FRESH_SCAN_SIGNATURE = (
    "Tuple((int64, int64, int64, float64, int64, float64))("
    "Array(float64, 1, 'C', readonly=True), float64, float64, boolean[:, ::1], "
    "Array(float64, 1, 'C', readonly=True), Array(float64, 2, 'C', readonly=True), float64, "
    f"float64, float64, float64, float64[::1], float64[:, ::1], {_BUFFERS})"
)


def select(values: Any, limit: float, kept: Any) -> int:
    """Write the indices i with values_i ≤ ``limit`` (I_ε) to the head of ``kept``; their count."""
    k = 0
    for i in range(values.shape[0]):
        if values[i] <= limit:
            kept[k] = i
            k += 1
    return k


def margin_of(h_min: float, reach: float, parameters: Any) -> float:
    """The almost-active margin of a call (``LidarSafetyFilter._margin``): ε, or with a
    control period max(ε, ``reach`` − h), ``reach`` = (d + (Θ + age) V)² − d²."""
    eps: float = parameters[2]
    if parameters[22] == 0.0:
        return eps
    wide = reach - h_min
    return wide if wide > eps else eps  # Python's max(ε, wide), NaN included


def certify(
    values: Any, value_min: float, h_offset: float, v: float, omega: float, latency: float,
    reach: float, parameters: Any, kept: Any,
) -> tuple[int, float, int]:  # fmt: skip
    """After the values w_i (h_i = w_i + ``h_offset``) and their minimum: (outcome, h, k)
    with I_ε' = {i : w_i ≤ min w + ε'} written to the head of ``kept`` (ε' of
    :func:`margin_of`). ``outcome`` is :data:`UNDECIDED` when no w_i is below +inf,
    :data:`KEPT` when u_nom is certified from h, else −1 (u_nom within the bounds) or −2
    (outside): the rows must be formed."""
    if not value_min < math.inf:  # no point (or none within the float range)
        return UNDECIDED, math.inf, 0
    h_min = value_min + h_offset
    margin = margin_of(h_min, reach, parameters)
    k = select(values, value_min + margin, kept)
    nominal = kept_nominal(h_min, margin, latency, v, omega, parameters)
    return (KEPT if nominal == KEPT else nominal - 1), h_min, k


def finish(
    qx: Any, qy: Any, h: Any, state: int, h_min: float, v: float, omega: float, latency: float,
    parameters: Any, bound_rows: Any, command: Any,
) -> tuple[int, float, int, float]:  # fmt: skip
    """A step's result from the gathered rows of I_ε' (``state`` of :func:`certify`): the
    command written to ``command``, (outcome, h, k, residual) returned."""
    outcome, u_v, u_omega, residual = solve_rows(
        qx, qy, h, h_min, state == -1, v, omega, latency, parameters, bound_rows
    )
    command[0] = u_v
    command[1] = u_omega
    return outcome, h_min, qx.shape[0], residual


def row_buffers(k: int) -> tuple[Any, Any, Any]:
    """(qx, qy, h) buffers of k rows each, views of one allocation (a step's gathered rows)."""
    block = np.empty(3 * k)
    return block[:k], block[k : 2 * k], block[2 * k :]


def _power(h: float, p: float) -> float:
    """h^p for an odd integer p by p − 1 products, the operations of the NumPy pipeline's
    ``LidarSafetyFilter._alpha_values`` (``math.pow`` can differ from them in the last bit)."""
    value = h
    for _ in range(int(p) - 1):
        value *= h
    return value


def _alpha(h: float, gamma: float, p: float, recovery: float) -> float:
    """α(h) of :class:`~hnbf.core.class_k.Power`: γ h^p, min with κ h below 0."""
    value = gamma * _power(h, p)
    if h < 0.0 and recovery * h < value:
        return recovery * h
    return value


def _row_alpha(value: float, gamma: float, p: float, recovery: float) -> float:
    """α(h_i) of one row as :func:`solve_rows` forms it (γ h³ by two products when p = 3)."""
    alpha: float = (value * value * value if p == 3.0 else _power(value, p)) * gamma
    if value < 0.0 and recovery * value < alpha:  # the recovery branch of Power
        alpha = recovery * value
    return alpha


def sampled_terms(rho: float, parameters: Any) -> tuple[float, float, float]:
    """(S, M⁻, M×) of a static point at ρ = ‖q‖ + Θ V (``lidar_sampled.sampled_alphas``,
    in its order of operations): S = 2ρV, M⁻ = ρ²ω̄²/2 when ρω̄ ≤ 2V else 2V(ρω̄ − V),
    M× = 2V² + 2ρω̄V. Each is nondecreasing in ρ ≥ 0 (M⁻ is continuous at ρω̄ = 2V, where both
    branches give 2V², and each branch increases)."""
    V = parameters[23]
    turn = rho * parameters[24]
    speed = 2.0 * rho * V
    curvature = 0.5 * turn * turn if turn <= 2.0 * V else 2.0 * V * (turn - V)
    drift = 2.0 * V * V + 2.0 * turn * V
    return speed, curvature, drift


def sampled_rhs(
    alpha: float, h: float, norm: float, latency: float, parameters: Any
) -> tuple[float, float]:
    """The sampled row's right-hand side min(α(h), (h − τS)/T) − ½T M⁻ − τ M× of a static
    point with h, ‖q‖ = ``norm`` and τ = ``latency`` (:func:`hnbf.core.sampled.sampled_decay`,
    operation by operation), and the sum of the magnitudes of its three terms."""
    T = parameters[22]
    rho = norm + (T + latency) * parameters[23]
    speed, curvature, drift = sampled_terms(rho, parameters)
    reach = h - latency * speed if latency else h
    reach /= T
    low = alpha if (alpha <= reach or math.isnan(alpha)) else reach  # np.minimum
    held = 0.5 * T * curvature
    value = low - held
    late = 0.0
    if latency:
        late = latency * drift
        value -= late
    return value, abs(low) + held + late


def kept_nominal(
    h_min: float, margin: float, latency: float, v: float, omega: float, parameters: Any
) -> int:
    """:data:`KEPT` when u_nom is within the bounds and certified from h alone
    (``LidarSafetyFilter._certified``), 0 when it is within the bounds only, −1 outside.

    Row i of I_ε' (h ≤ h_i ≤ h + ε', ε' = ``margin``) holds at u_nom when 2 q_iᵀ L⁻¹ u_nom +
    r_i ≥ 0, r_i its right-hand side. By Cauchy–Schwarz 2 q_iᵀ L⁻¹ u_nom ≥ −2 Q ‖L⁻¹ u_nom‖
    with ‖q_i‖ ≤ Q = √(h + ε' + d²). Continuous rows: r_i = α(h_i) ≥ α(h), α increasing.
    Sampled rows (T > 0): r_i = min(α(h_i), (h_i − τS_i)/T) − ½T M⁻_i − τ M×_i with S_i, M⁻_i,
    M×_i of :func:`sampled_terms` at ρ_i = ‖q_i‖ + ΘV ≤ ρ̄ = Q + ΘV, each nondecreasing in ρ,
    so S_i ≤ S̄, M⁻_i ≤ M̄⁻, M×_i ≤ M̄× (their values at ρ̄); with α(h_i) ≥ α(h), h_i ≥ h,
    τ ≥ 0, T > 0 and min nondecreasing in each argument, r_i ≥ r̄ = min(α(h), (h − τS̄)/T) −
    ½T M̄⁻ − τ M̄×. So r̄ > 2 Q ‖L⁻¹ u_nom‖ implies every row; the margin 1e-12 (|r̄|'s terms +
    demand + 1) absorbs the rounding of the computed h_i, ‖q_i‖ and rows. ∎
    """
    if parameters[15] != 0.0 and not (
        parameters[16] <= v <= parameters[18] and parameters[17] <= omega <= parameters[19]
    ):
        return -1
    alpha_min = _alpha(h_min, parameters[3], parameters[4], parameters[21])
    q_bar = math.sqrt(max(h_min + margin, 0.0) + parameters[1])
    demand = 2.0 * q_bar
    demand *= math.hypot(v, parameters[0] * omega)
    if parameters[22] == 0.0:
        if alpha_min == math.inf:  # α overflowed: h is beyond any demand
            return KEPT
        if alpha_min - demand > 1e-12 * (abs(alpha_min) + demand + 1.0):
            return KEPT
        return 0
    floor, scale = sampled_rhs(alpha_min, h_min, q_bar, latency, parameters)
    if floor - demand > 1e-12 * (scale + demand + 1.0):
        return KEPT
    return 0


def row_alphas(qx: Any, qy: Any, h: Any, latency: float, parameters: Any, out: Any) -> None:
    """The right-hand side α(h_i) of each row of :func:`solve_rows` to ``out``: γ h_i^p (min
    with κ h_i below 0), or with a control period the sampled rows' (:func:`sampled_rhs`, τ =
    ``latency``). A loop of products and selections alone where p = 3 (vector instructions);
    the sampled rows in a loop of their own (a call in a loop costs it its registers)."""
    gamma = parameters[3]
    p = parameters[4]
    recovery = parameters[21]
    k = h.shape[0]
    if parameters[22] != 0.0:  # min(α, (h − τS)/T) − ½T M⁻ − τ M×: finite where α overflowed
        for j in range(k):
            x = qx[j]
            y = qy[j]
            out[j], _ = sampled_rhs(
                _row_alpha(h[j], gamma, p, recovery), h[j], math.sqrt(x * x + y * y), latency,
                parameters,
            )  # fmt: skip
    elif p == 3.0:  # _row_alpha's operations
        for j in range(k):
            value = h[j]
            alpha = value * value * value * gamma
            if value < 0.0 and recovery * value < alpha:  # the recovery branch of Power
                alpha = recovery * value
            out[j] = alpha
    else:
        for j in range(k):
            out[j] = _row_alpha(h[j], gamma, p, recovery)


def solve_rows(
    qx: Any, qy: Any, h: Any, h_min: float, in_bounds: bool, v: float, omega: float,
    latency: float, parameters: Any, bound_rows: Any,
) -> tuple[int, float, float, float]:  # fmt: skip
    """QP (14) on the rows q_i = (qx_i, qy_i), h_i of I_ε' (``LidarSafetyFilter._solve`` on
    the planar backend, then ``_planar``): (outcome, u_v, u_ω, residual). With a control
    period the right-hand sides are the sampled rows' (:func:`sampled_rhs`, τ = ``latency``)."""
    k = qx.shape[0]
    l = parameters[0]
    d2 = parameters[1]
    eps = parameters[2]
    gamma = parameters[3]
    p = parameters[4]
    recovery = parameters[21]
    # c_i = α(h_i) + 2 q_iᵀ L⁻¹ u_nom: the slack of row i at u = u_nom.
    # c, then ‖n_i‖ where needed: one allocation.
    use_norms = not math.isnan(parameters[14]) and h_min + d2 > 0.0
    block = np.empty(k * (1 + int(use_norms)))
    c = block[:k]
    two_v = 2.0 * v
    two_l_omega = 2.0 * l * omega
    orthogonal = parameters[14]
    # ‖n_i‖ = s √(h_i + d²) when G = L⁻¹ (s = ``orthogonal_scale``): the method starts from the
    # row farthest from u_nom, found in the scan of c below.
    norms = block[k : 2 * k] if use_norms else block[:0]
    if use_norms:  # a loop of square roots alone (vector instructions)
        for j in range(k):
            norms[j] = math.sqrt(h[j] + d2) * orthogonal
    # α(h_i) to c first (:func:`row_alphas`), then the slacks, in loops of their own.
    row_alphas(qx, qy, h, latency, parameters, c)
    overflow = False
    for j in range(k):
        alpha = c[j]
        overflow |= alpha - alpha != 0.0  # ±inf or NaN
    if overflow:  # the NumPy pipeline drops such rows
        return UNDECIDED, v, omega, 0.0
    for j in range(k):
        c[j] = qx[j] * two_v + qy[j] * two_l_omega + c[j]
    first = 0
    smallest = c[0] if k else 0.0  # c[first]
    farthest = 0
    best = c[0] / norms[0] if use_norms and k else math.inf
    # Past row 0 only a c_j < 0 takes part: where no c_j < 0 the start's −c ≤ 0 is no
    # violation (and c[first] ≥ 0 holds), whichever row NumPy's argmin gives, and a c_j ≥ 0 (a
    # ratio ≥ 0, or NaN) never beats a negative one; of those only the first, then those that
    # the screen of the planar method passes, are divided: the outcome of every row's.
    for j in range(1, k):
        slack = c[j]
        if slack < 0.0:
            if slack < smallest:
                first = j
                smallest = slack
            if use_norms and (not best < 0.0 or ratio_may_exceed(-slack, norms[j], -best)):
                ratio = slack / norms[j]
                if ratio < best:
                    best = ratio
                    farthest = j
    if in_bounds and c[first] >= 0.0:  # u_nom is the optimum, exactly
        return KEPT, v, omega, 0.0
    if use_norms:
        first = farthest
    # Bound j in w: ±(G⁻¹ w)_j ≤ ±(limit − u_nom_j).
    rows = bound_rows.shape[0]
    extra = np.empty((rows, 3))
    for r in range(rows):
        nominal = v if bound_rows[r, 4] == 0.0 else omega
        extra[r, 0] = bound_rows[r, 0]
        extra[r, 1] = bound_rows[r, 1]
        extra[r, 2] = bound_rows[r, 3] * (bound_rows[r, 2] - nominal)
    # α is increasing and every h_i lies in [h, h + ε]: this bounds |α(h_i)|, unless α(h + ε)
    # overflows: then the largest |α(h_i)| of the rows.
    alpha_scale = max(
        abs(_alpha(h_min, gamma, p, recovery)), abs(_alpha(h_min + eps, gamma, p, recovery))
    )
    if alpha_scale == math.inf:  # the largest |α(h_i)| of the rows, formed again (rare)
        alphas = np.empty(k)
        row_alphas(qx, qy, h, latency, parameters, alphas)
        alpha_scale = 0.0
        for j in range(k):
            alpha_scale = max(alpha_scale, abs(alphas[j]))
    q_max = math.sqrt(max(h_min + eps, 0.0) + d2)
    c_scale = 1.0 + alpha_scale + 2.0 * q_max * (abs(v) + l * abs(omega))
    for r in range(rows):
        c_scale = max(c_scale, abs(extra[r, 2]))
    n_scale = max(q_max * parameters[13] * 2.0, 1.0 if rows else 0.0)
    found, w1, w2, residual, _ = planar_rows_kernel(
        qx, qy, c, parameters[5], parameters[6], parameters[7], parameters[8], extra,
        c_scale, n_scale, first, norms, use_norms,
    )  # fmt: skip
    if not found:  # degenerate or infeasible: the exact dense method decides
        return UNDECIDED, v, omega, 0.0
    u_v = v + parameters[9] * w1 + parameters[10] * w2
    u_omega = omega + parameters[11] * w1 + parameters[12] * w2
    if not (math.isfinite(u_v) and math.isfinite(u_omega)):  # an overflow in forming u
        return UNDECIDED, v, omega, 0.0
    return SOLVED, u_v, u_omega, residual


def points_step(
    z: Any, v: float, omega: float, latency: float, reach: float, parameters: Any,
    bound_rows: Any, h_all: Any, kept: Any, command: Any,
) -> tuple[int, float, int, float]:  # fmt: skip
    """Alg. 2 for the points ``z`` (N, 2) [m] and u_nom = (v, ω).

    Args:
        z: robot-frame points, C-contiguous float64.
        v: nominal speed [m/s].
        omega: nominal turn rate [rad/s].
        latency: τ of the sampled rows [s]: the latency plus the scan's age (0 without a
            control period).
        reach: (d + (Θ + age) V)² − d² of the sampled margin, ε' = max(ε, reach − h) (any
            value without a control period).
        parameters: the filter's constants, in the order of :data:`PARAMETERS`.
        bound_rows: (B, 5) rows (a1, a2, limit, sign, j) of the input bounds in w (the
            filter's ``_bound_rows``).
        h_all: (N,) output: h_i of every point.
        kept: (N,) output: its first k entries are the indices of I_ε'.
        command: (2,) output: u = (u_v [m/s], u_ω [rad/s]).

    Returns:
        (outcome, h, k, residual). ``outcome`` is :data:`UNDECIDED`, :data:`KEPT`,
        :data:`SOLVED` or :data:`INVALID`; the rest, and the outputs, are meaningful only for
        KEPT and SOLVED.
    """
    return points_rows(z, v, omega, latency, reach, parameters, bound_rows, h_all, kept, command)


def filter_step(
    z: Any, v: float, omega: float, parameters: Any, bound_rows: Any, command: Any
) -> tuple[int, float, int, float]:  # fmt: skip
    """:func:`points_step` without a control period (τ = 0, no reach) and with its values
    and indices in buffers of its own (``LidarSafetyFilter.filter``'s common step, which
    keeps neither: its active set forms them again from ``z`` when read): fewer arguments to
    pass and no array for the caller to allocate."""
    n = z.shape[0]
    return points_rows(
        z, v, omega, 0.0, 0.0, parameters, bound_rows, np.empty(n), np.empty(n, np.int64),
        command,
    )  # fmt: skip


def points_rows(
    z: Any, v: float, omega: float, latency: float, reach: float, parameters: Any,
    bound_rows: Any, h_all: Any, kept: Any, command: Any,
) -> tuple[int, float, int, float]:  # fmt: skip
    """The body of :func:`points_step` (a helper, so that :func:`filter_step` shares it)."""
    n = z.shape[0]
    l = parameters[0]
    d2 = parameters[1]
    bound = parameters[20]
    h_min = math.inf
    for i in range(n):
        zx = z[i, 0]
        zy = z[i, 1]
        if not (abs(zx) <= bound and abs(zy) <= bound):  # NaN fails too: a typed error
            return INVALID, math.inf, 0, 0.0
        qx = l - zx
        qy = -zy
        h = qx * qx + qy * qy - d2
        h_all[i] = h
        if h < h_min:
            h_min = h
    state, h_min, k = certify(h_all, h_min, 0.0, v, omega, latency, reach, parameters, kept)
    if state > 0 or state == UNDECIDED:
        command[0] = v
        command[1] = omega
        return state, h_min, k, 0.0
    qx_k, qy_k, h_k = row_buffers(k)
    if k == n:  # every point (a binding step's common case): no indices, h_i as they are
        for i in range(n):
            qx_k[i] = l - z[i, 0]
            qy_k[i] = -z[i, 1]
        return finish(
            qx_k, qy_k, h_all, state, h_min, v, omega, latency, parameters, bound_rows, command
        )
    for j in range(k):
        i = kept[j]
        qx_k[j] = l - z[i, 0]
        qy_k[j] = -z[i, 1]
        h_k[j] = h_all[i]
    return finish(qx_k, qy_k, h_k, state, h_min, v, omega, latency, parameters, bound_rows, command)


def scan_step(
    ranges: Any, two_l_cos: Any, negative_directions: Any, v: float, omega: float,
    latency: float, reach: float, parameters: Any, bound_rows: Any, g_all: Any, kept: Any,
    command: Any,
) -> tuple[int, float, int, float]:  # fmt: skip
    """Alg. 2 for a scan's beams (``LidarSafetyFilter._scan_rows``, then ``_solve``).

    Beam i with range r_i (+inf without an obstacle) and angle α_i has g_i = r_i (r_i − 2 l
    cos α_i), h_i = g_i + l² − d² and q_i = (l − r_i cos α_i, −r_i sin α_i); I_ε is {i : g_i ≤
    min g + ε}. ``two_l_cos`` is (2 l cos α_i) and ``negative_directions`` the (2, N) stack
    (−cos α_i, −sin α_i). Returns and writes what :func:`points_step` does, with g_i in place
    of h_i (``g_all``) and beam indices.
    """
    n = ranges.shape[0]
    g_min = math.inf
    for i in range(n):
        r = ranges[i]
        g = (r - two_l_cos[i]) * r
        g_all[i] = g
        if g < g_min:
            g_min = g
    l = parameters[0]
    h_offset = l * l - parameters[1]
    state, h_min, k = certify(g_all, g_min, h_offset, v, omega, latency, reach, parameters, kept)
    if state > 0 or state == UNDECIDED:
        command[0] = v
        command[1] = omega
        return state, h_min, k, 0.0
    qx_k, qy_k, h_k = row_buffers(k)
    for j in range(k):
        i = kept[j]
        r = ranges[i]
        qx_k[j] = negative_directions[0, i] * r + l
        qy_k[j] = negative_directions[1, i] * r
        h_k[j] = g_all[i] + h_offset
    return finish(qx_k, qy_k, h_k, state, h_min, v, omega, latency, parameters, bound_rows, command)


def moved_step(
    zx: Any, zy: Any, norm2: Any, frame: Any, v: float, omega: float, latency: float,
    reach: float, parameters: Any, bound_rows: Any, g_all: Any, kept: Any, command: Any,
) -> tuple[int, float, int, float]:  # fmt: skip
    """Alg. 2 for the stored scan at the current pose, eq. (15) (``_moved_rows``, ``_solve``).

    With ``frame`` = (cos Δ, sin Δ, b_x, b_y) and c = b + l R(−Δ) e1, g_i = z_xi (−2 c_x) +
    z_yi (−2 c_y) + ‖z_i‖², h_i = g_i + ‖c‖² − d², I_ε = {i : g_i ≤ min g + ε}, and q_i = l e1
    − R(Δ)(z_i − b) for I_ε only. Returns and writes what :func:`points_step` does, with g_i.
    """
    n = zx.shape[0]
    l = parameters[0]
    cos_d = frame[0]
    sin_d = frame[1]
    bx = frame[2]
    by = frame[3]
    cx = bx + l * cos_d
    cy = by - l * sin_d
    ax = -2.0 * cx
    ay = -2.0 * cy
    g_min = math.inf
    for i in range(n):
        g = zx[i] * ax + zy[i] * ay + norm2[i]
        g_all[i] = g
        if g < g_min:
            g_min = g
    h_offset = cx * cx + cy * cy - parameters[1]
    state, h_min, k = certify(g_all, g_min, h_offset, v, omega, latency, reach, parameters, kept)
    if state > 0 or state == UNDECIDED:
        command[0] = v
        command[1] = omega
        return state, h_min, k, 0.0
    qx_k, qy_k, h_k = row_buffers(k)
    for j in range(k):
        i = kept[j]
        x = zx[i] - bx
        y = zy[i] - by
        qx_k[j] = l - (cos_d * x - sin_d * y)
        qy_k[j] = -(sin_d * x + cos_d * y)
        h_k[j] = g_all[i] + h_offset
    return finish(qx_k, qy_k, h_k, state, h_min, v, omega, latency, parameters, bound_rows, command)


def store_rows(z: Any, l: float, stored: Any) -> float:
    """Write the rows z_x, z_y and ‖z‖² = z_x² + z_y² of the points ``z`` (N, 2) [m] to
    ``stored`` (3, N); return min_i (l − z_xi)² + z_yi² [m²] (+inf without points), the terms
    of ``LidarSafetyFilter._jump_value``, each in the NumPy path's operations."""
    smallest = math.inf
    for i in range(z.shape[0]):
        x = z[i, 0]
        y = z[i, 1]
        stored[0, i] = x
        stored[1, i] = y
        y2 = y * y
        stored[2, i] = x * x + y2
        q = l - x
        squared = q * q + y2
        if squared < smallest:
            smallest = squared
    return smallest


def store_step(z: Any, l: float, stored: Any) -> float:
    """What :meth:`~hnbf.LidarSafetyFilter.update_scan` keeps of the points ``z`` (N, 2) [m]
    in one pass (:func:`store_rows`)."""
    return store_rows(z, l, stored)


def scan_store_step(
    ranges: Any, obstacle: Any, cos: Any, sin: Any, x: float, y: float, l: float, z: Any,
    stored: Any,
) -> float:  # fmt: skip
    """:func:`store_step` on a fresh scan's beams in one call: its points written to ``z``
    (N, 2) by :func:`hnbf.robots.laser_scan_jit.points` (``LaserScan.points()``'s pass, the
    scan's obstacle ranges and mask, the direction tables and the mount offset (x, y) [m]),
    then :func:`store_rows` on them."""
    scan_points(ranges, obstacle, cos, sin, x, y, z)
    return store_rows(z, l, stored)


def fresh_store_step(
    ranges: Any, range_min: float, max_low: float, masks: Any, cos: Any, sin: Any, x: float,
    y: float, l: float, z: Any, stored: Any,
) -> tuple[int, int, float]:  # fmt: skip
    """:func:`scan_store_step` on a scan not classified yet, in one call: the scan's raw
    ranges classified into the (2, N) ``masks`` (:func:`hnbf.robots.laser_scan_jit.classify`,
    limits range_min ≤ r < ``max_low`` [m]), then, when every beam is in range or +inf (the
    classification is then whole, ``LaserScan._adopt_masks``), the in-range beams' points
    written to the first rows of ``z`` (N, 2) and stored in the first columns of ``stored``
    (3, N) as :func:`scan_store_step` does.

    Returns:
        (the number of in-range beams, of +inf beams, and the smallest (l − z_x)² + z_y²
        [m²]); NaN for the last when the scan has other readings (nothing is stored then).
    """
    n_in, n_positive_inf = classify_beams(ranges, range_min, max_low, masks)
    if n_in + n_positive_inf != ranges.shape[0]:
        return n_in, n_positive_inf, math.nan
    beam_points(ranges, masks[0], cos, sin, x, y, z)
    return n_in, n_positive_inf, store_rows(z[:n_in], l, stored)


def fresh_moved_step(
    ranges: Any, range_min: float, max_low: float, masks: Any, cos: Any, sin: Any, x: float,
    y: float, z: Any, stored: Any, frame: Any, v: float, omega: float, latency: float,
    reach: float, parameters: Any, bound_rows: Any, g_all: Any, kept: Any, command: Any,
) -> tuple[int, int, float, int, float, int, float]:  # fmt: skip
    """A scan stored and filtered at once (``LidarSafetyFilter.update_and_filter``):
    :func:`fresh_store_step`, then :func:`moved_step` on the stored rows at ``frame``, the
    pose the scan was taken from, with the first n (the points) of the N entries of
    ``g_all`` and ``kept``.

    Returns:
        :func:`fresh_store_step`'s three values, then :func:`moved_step`'s four; the
        outcome is :data:`UNDECIDED` when nothing was stored (NaN smallest) or the scan has
        no point.
    """
    n_in, n_positive_inf, smallest = fresh_store_step_rows(
        ranges, range_min, max_low, masks, cos, sin, x, y, parameters[0], z, stored
    )
    if smallest != smallest or not n_in:
        return n_in, n_positive_inf, smallest, UNDECIDED, math.nan, 0, math.nan
    outcome, h_min, count, residual = moved_rows(
        stored[0, :n_in], stored[1, :n_in], stored[2, :n_in], frame, v, omega, latency, reach,
        parameters, bound_rows, g_all[:n_in], kept[:n_in], command,
    )  # fmt: skip
    return n_in, n_positive_inf, smallest, outcome, h_min, count, residual


planar_rows_kernel: Any = compiled_rows_kernel()
ratio_may_exceed: Any = ratio_screen()
_power = compile_kernel(_power)  # type: ignore[assignment]
_alpha = compile_kernel(_alpha)  # type: ignore[assignment]
_row_alpha = compile_kernel(_row_alpha)  # type: ignore[assignment]
select = compile_kernel(select)  # type: ignore[assignment]
row_buffers = compile_kernel(row_buffers)  # type: ignore[assignment]
margin_of = compile_kernel(margin_of)  # type: ignore[assignment]
sampled_terms = compile_kernel(sampled_terms)  # type: ignore[assignment]
sampled_rhs = compile_kernel(sampled_rhs)  # type: ignore[assignment]
row_alphas = compile_kernel(row_alphas)  # type: ignore[assignment]
certify = compile_kernel(certify)  # type: ignore[assignment]
finish = compile_kernel(finish)  # type: ignore[assignment]
kept_nominal = compile_kernel(kept_nominal)  # type: ignore[assignment]
store_rows = compile_kernel(store_rows)  # type: ignore[assignment]
scan_points: Any = laser_scan_jit.compiled_points()
# The scan's passes for a caller's own arrays (typed from its call, as every helper here).
classify_beams: Any = compile_kernel(laser_scan_jit.classify)
beam_points: Any = compile_kernel(laser_scan_jit.points)
solve_rows = compile_kernel(solve_rows)  # type: ignore[assignment]
points_rows = compile_kernel(points_rows)  # type: ignore[assignment]
fresh_store_step_rows: Any = compile_kernel(fresh_store_step)  # typed from its caller
moved_rows: Any = compile_kernel(moved_step)  # the stored rows as the fused step slices them
scan_rows_step: Any = compile_kernel(scan_step, SCAN_SIGNATURE)  # compiled_scan_step(), typed


def fresh_scan_step(
    ranges: Any, range_min: float, max_low: float, masks: Any, two_l_cos: Any,
    negative_directions: Any, v: float, omega: float, latency: float, reach: float,
    parameters: Any, bound_rows: Any, g_all: Any, kept: Any, command: Any,
) -> tuple[int, int, int, float, int, float]:  # fmt: skip
    """A scan not classified yet, classified and filtered at once (``LidarSafetyFilter.
    filter`` on a new scan): its raw ranges classified into the (2, N) ``masks``
    (:func:`hnbf.robots.laser_scan_jit.classify`, limits range_min ≤ r < ``max_low`` [m]),
    then, when every beam is in range or +inf and one is in range (the classification is
    whole, ``LaserScan._adopt_masks``, its obstacle ranges the raw ones, and the scan has a
    return), :func:`scan_step` on them.

    Returns:
        (the number of in-range beams, of +inf beams), then :func:`scan_step`'s four values;
        the outcome is :data:`UNDECIDED` where the scan step was not taken.
    """
    n_in, n_positive_inf = classify_beams(ranges, range_min, max_low, masks)
    if n_in + n_positive_inf != ranges.shape[0] or not n_in:
        return n_in, n_positive_inf, UNDECIDED, math.nan, 0, math.nan
    outcome, h_min, count, residual = scan_rows_step(
        ranges, two_l_cos, negative_directions, v, omega, latency, reach, parameters,
        bound_rows, g_all, kept, command,
    )  # fmt: skip
    return n_in, n_positive_inf, outcome, h_min, count, residual


def compiled_fresh_scan_step() -> Any:
    """:func:`fresh_scan_step` compiled (None without numba)."""
    return compile_kernel(fresh_scan_step, FRESH_SCAN_SIGNATURE)


def compiled_points_step() -> Any:
    """:func:`points_step` compiled (None without numba)."""
    return compile_kernel(points_step, POINTS_SIGNATURE)


def compiled_filter_step() -> Any:
    """:func:`filter_step` compiled (None without numba)."""
    return compile_kernel(filter_step, FILTER_SIGNATURE)


def compiled_moved_step() -> Any:
    """:func:`moved_step` compiled (None without numba)."""
    return compile_kernel(moved_step, MOVED_SIGNATURE)


def compiled_store_step() -> Any:
    """:func:`store_step` compiled (None without numba)."""
    return compile_kernel(store_step, STORE_SIGNATURE)


def compiled_scan_store_step() -> Any:
    """:func:`scan_store_step` compiled (None without numba)."""
    return compile_kernel(scan_store_step, SCAN_STORE_SIGNATURE)


def compiled_fresh_store_step() -> Any:
    """:func:`fresh_store_step` compiled (None without numba)."""
    return compile_kernel(fresh_store_step, FRESH_STORE_SIGNATURE)


def compiled_fresh_moved_step() -> Any:
    """:func:`fresh_moved_step` compiled (None without numba)."""
    return compile_kernel(fresh_moved_step, FRESH_MOVED_SIGNATURE)


def compiled_scan_step() -> Any:
    """:func:`scan_step` compiled (None without numba)."""
    return compile_kernel(scan_step, SCAN_SIGNATURE)
