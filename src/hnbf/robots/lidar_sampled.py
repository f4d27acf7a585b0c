"""The right-hand sides of the LIDAR rows: α(h_i), or with ``control_period`` the sampled-data
rows of :mod:`hnbf.core.sampled` for the NID point, and the almost-active margin, the latency
and the reach of one call (the scan's age included)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar
from hnbf.core.sampled import SampledData, sampled_decay
from hnbf.errors import InvalidParameterError
from hnbf.robots.laser_scan import LaserScan

if TYPE_CHECKING:
    from hnbf.core.class_k import Power
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.lidar_rows import _LocalRows

__all__ = [
    "almost_active_margin", "call_latency", "call_reach", "call_timing", "decay",
    "sampled_alphas", "scan_age",
]  # fmt: skip


def scan_age(
    lidar: LidarSafetyFilter, scan_or_points: LaserScan | ArrayLike, time: float | None
) -> float:
    """The scan's age at ``time`` [s] (0 without a time or a scan time).

    Raises:
        InvalidParameterError: if ``time`` is before the scan's time.
    """
    if time is None or not isinstance(scan_or_points, LaserScan):
        return 0.0
    stamp = scan_or_points.time
    if stamp is None:
        return 0.0
    age = as_scalar(time, "time") - stamp
    if age < 0.0:
        raise InvalidParameterError(
            f"time: got {time!r} s, expected a time at or after the scan's {stamp!r} s"
        )
    return age


def almost_active_margin(lidar: LidarSafetyFilter, h_min: float) -> float:
    """The almost-active margin of a call: ε, or with ``control_period`` also every point
    that could reach d within Θ, h_i ≤ (d + Θ(V + w̄))² − d² (w̄ the fastest point)."""
    if lidar.timing is None:
        return lidar.eps
    return max(lidar.eps, call_reach(lidar) - h_min)


def call_reach(lidar: LidarSafetyFilter) -> float:
    """(d + (Θ + age)(V + w̄))² − d² of the current call (``control_period`` only), so
    that the margin is max(ε, this − h)."""
    assert lidar.timing is not None
    speed = lidar._motion[0] + lidar._fastest
    reach = lidar.safe_distance + (lidar.timing.horizon + lidar._age) * speed
    return reach * reach - lidar._d2


def call_latency(lidar: LidarSafetyFilter) -> float:
    """τ of the current call's sampled rows [s]: the latency plus the scan's age."""
    assert lidar.timing is not None
    return lidar.timing.latency + lidar._age if lidar._age else lidar.timing.latency


def call_timing(lidar: LidarSafetyFilter) -> tuple[float, float]:
    """The per-call arguments ``latency`` and ``reach`` of the compiled steps
    (:mod:`hnbf.robots.lidar_jit`): (:func:`call_latency`, :func:`call_reach`), (0, 0) without
    ``control_period``. They are arguments, not kernel parameters, because the scan's age
    changes with every call."""
    if lidar.timing is None:
        return 0.0, 0.0
    return call_latency(lidar), call_reach(lidar)


def decay(
    lidar: LidarSafetyFilter, rows: _LocalRows, speeds: FloatArray | None = None
) -> FloatArray:
    """The right-hand side of each row: α(h_i), or the sampled rows' (:func:`sampled_alphas`)
    with ``control_period``; ``speeds`` the rows' point speeds ‖v_i‖ (moving points)."""
    if lidar.timing is None:
        return lidar._alpha_values(rows.h, rows.h_min)
    return sampled_alphas(lidar, rows, speeds)


def sampled_alphas(
    lidar: LidarSafetyFilter, rows: _LocalRows, speeds: FloatArray | None = None
) -> FloatArray:
    """The sampled rows' right-hand side (:mod:`hnbf.core.sampled`) for the NID point:
    min(α(h_i), (h_i − τS_i)/T) − ½T M⁻_i − τ M×_i, τ the latency plus the scan's age."""
    assert lidar.timing is not None
    timing = lidar.timing
    if lidar._age:
        timing = SampledData(timing.control_period, timing.latency + lidar._age)
    V, omega_bar = lidar._motion
    qx, qy, h = rows.rows()
    relative = V if speeds is None else V + speeds
    # ‖q_i‖ as √(qx² + qy²), the compiled step's operations (np.hypot rounds otherwise).
    norm = qx * qx
    norm += qy * qy
    np.sqrt(norm, out=norm)
    rho = norm + timing.horizon * relative
    speed = 2.0 * rho * relative
    # ḧ_i = 2‖ṗ − ṁ_i‖² + 2(p − m_i)ᵀp̈ with ‖p̈‖ ≤ ω̄ ‖ṗ‖ (m̈_i = 0). A static point gives
    # −ḧ_i ≤ 2ρ ω̄ ‖ṗ‖ − 2‖ṗ‖², whose largest value over ‖ṗ‖ ∈ [0, V] is ρ² ω̄² / 2 when
    # ρ ω̄ ≤ 2V, else 2ρ ω̄ V − 2V²; a moving one 2ρ ω̄ V (the square may vanish).
    turn = rho * omega_bar
    if speeds is None:
        curvature = np.where(turn <= 2.0 * V, 0.5 * turn * turn, 2.0 * V * (turn - V))
    else:
        curvature = 2.0 * V * turn
    drift = 2.0 * relative * relative + 2.0 * turn * V
    return sampled_decay(lidar._alpha_values(h), h, speed, curvature, drift, timing)


def _power_alpha(alpha: Power, h: float) -> float:
    """α(h) = γ h^p (min with κ h below 0) by p − 1 products, as ``_alpha_values`` and the
    compiled step (``h ** p`` can differ from them in the last bit)."""
    value = h
    for _ in range(alpha.p - 1):
        value *= h
    value = alpha.gamma * value
    if h < 0.0 and alpha.recovery * h < value:
        return alpha.recovery * h
    return value


def _sampled_floor(
    alpha: float, h: float, norm: float, latency: float, period: float, speed_bound: float,
    turn_bound: float,
) -> tuple[float, float]:  # fmt: skip
    """min(α, (h − τS)/T) − ½T M⁻ − τ M× of a static point at h with ‖q‖ = ``norm`` (the
    sampled row of :func:`sampled_alphas`, S, M⁻, M× at ρ = ‖q‖ + ΘV), and
    the sum of its terms' magnitudes: ``lidar_jit.sampled_rhs``, operation by operation. With
    α = α(h), h = min h_i and ``norm`` = √(h + ε' + d²) it bounds every kept row's right-hand
    side from below."""
    V = speed_bound
    rho = norm + (period + latency) * V
    turn = rho * turn_bound
    speed = 2.0 * rho * V
    curvature = 0.5 * turn * turn if turn <= 2.0 * V else 2.0 * V * (turn - V)
    drift = 2.0 * V * V + 2.0 * turn * V
    reach = h - latency * speed if latency else h
    reach /= period
    low = alpha if (alpha <= reach or math.isnan(alpha)) else reach
    held = 0.5 * period * curvature
    value = low - held
    late = 0.0
    if latency:
        late = latency * drift
        value -= late
    return value, abs(low) + held + late
