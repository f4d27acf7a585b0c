"""QP (14) of many robots in one compiled loop (numba, the ``fast`` extra).

:func:`scan_steps` runs the single filter's compiled step on a scan's obstacle ranges
(:func:`hnbf.robots.lidar_jit.scan_step`, what :func:`hnbf.robots.lidar_compiled.compiled_scan`
calls for one robot), and :func:`point_steps` its step on robot-frame points
(:func:`hnbf.robots.lidar_jit.filter_step`, what
:func:`hnbf.robots.lidar_compiled.compiled_filter` calls), for each robot of
:func:`hnbf.robots.batch.filter_batch` that u_nom does not settle at once: the same rows,
certificate and planar method, so the same command, bit for bit, without a Python call per
robot. Import this module only when :func:`hnbf._jit.enabled`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hnbf._jit import compile_kernel
from hnbf.robots.lidar_jit import INVALID, UNDECIDED, points_rows, scan_rows_step

__all__ = [
    "POINT_STEPS_SIGNATURE", "STEPS_SIGNATURE", "compiled_point_steps", "compiled_scan_steps",
    "point_steps", "scan_steps",
]  # fmt: skip

_READ_ONLY_1D = "Array(float64, 1, 'C', readonly=True)"
STEPS_SIGNATURE = (
    f"void(Array(float64, 2, 'C', readonly=True), int64[::1], float64[:, ::1], {_READ_ONLY_1D}, "
    "Array(float64, 2, 'C', readonly=True), float64, float64, float64[::1], float64[:, ::1], "
    "float64[:, ::1], int64[::1], float64[::1])"
)


def scan_steps(
    obstacle: Any,
    robots: Any,
    nominal: Any,
    two_l_cos: Any,
    negative_directions: Any,
    latency: float,
    reach: float,
    parameters: Any,
    bound_rows: Any,
    u: Any,
    outcome: Any,
    residual: Any,
) -> None:
    """For each robot b = ``robots[j]``: the compiled step on its obstacle ranges
    ``obstacle[b]`` [m] (+inf: no obstacle) and u_nom = ``nominal[b]`` (v [m/s], ω [rad/s]),
    with the filter's tables, timing, ``parameters`` and ``bound_rows``
    (:func:`~hnbf.robots.lidar_jit.scan_step`). Writes its command to ``u[j]``, its outcome
    (:data:`~hnbf.robots.lidar_jit.KEPT`, ``SOLVED``, ``UNDECIDED`` or ``INVALID``) to
    ``outcome[j]`` and the solved command's residual to ``residual[j]``."""
    beams = obstacle.shape[1]
    g_all = np.empty(beams)
    kept = np.empty(beams, np.int64)
    command = np.empty(2)
    for j in range(robots.shape[0]):
        b = robots[j]
        state, _, _, violation = scan_rows_step(
            obstacle[b], two_l_cos, negative_directions, nominal[b, 0], nominal[b, 1],
            latency, reach, parameters, bound_rows, g_all, kept, command,
        )  # fmt: skip
        outcome[j] = state
        residual[j] = violation
        u[j, 0] = command[0]
        u[j, 1] = command[1]


POINT_STEPS_SIGNATURE = (
    "int64(float64[:, ::1], int64[::1], float64[:, ::1], float64[::1], float64[:, ::1], "
    "float64[:, ::1], int64[::1], float64[::1], float64[::1], int64[::1])"
)


def point_steps(
    points: Any,
    offsets: Any,
    nominal: Any,
    parameters: Any,
    bound_rows: Any,
    u: Any,
    outcome: Any,
    residual: Any,
    h_min: Any,
    count: Any,
) -> int:
    """For each robot b, the compiled step on its robot-frame points ``points[offsets[b]:
    offsets[b + 1]]`` [m] and u_nom = ``nominal[b]`` (:func:`~hnbf.robots.lidar_jit.filter_step`,
    its certificate from h alone included), written as :func:`scan_steps` writes it, with
    h_b [m²] to ``h_min[b]`` and |I_ε,b| to ``count[b]``. A robot without a point is
    :data:`~hnbf.robots.lidar_jit.UNDECIDED`, at h_b = +inf with no row (the single filter's
    compiled step takes none).

    Returns:
        The first robot with a coordinate that is not finite or beyond the filter's bound (the
        step's :data:`~hnbf.robots.lidar_jit.INVALID`: its typed error is the caller's), or −1.
    """
    largest = 0
    for b in range(offsets.shape[0] - 1):
        largest = max(largest, offsets[b + 1] - offsets[b])
    h_all = np.empty(largest)
    kept = np.empty(largest, np.int64)
    command = np.empty(2)
    for b in range(offsets.shape[0] - 1):
        first, size = offsets[b], offsets[b + 1] - offsets[b]
        state, smallest, rows, violation = UNDECIDED, np.inf, 0, 0.0
        command[0] = nominal[b, 0]
        command[1] = nominal[b, 1]
        if size:
            state, smallest, rows, violation = points_rows(
                points[first : first + size], nominal[b, 0], nominal[b, 1], 0.0, 0.0,
                parameters, bound_rows, h_all[:size], kept[:size], command,
            )  # fmt: skip
            if state == INVALID:
                return b
        outcome[b] = state
        residual[b] = violation
        h_min[b] = smallest
        count[b] = rows
        u[b, 0] = command[0]
        u[b, 1] = command[1]
    return -1


def compiled_point_steps() -> Any:
    """:func:`point_steps` compiled (None without numba)."""
    return compile_kernel(point_steps, POINT_STEPS_SIGNATURE)


def compiled_scan_steps() -> Any:
    """:func:`scan_steps` compiled (None without numba)."""
    return compile_kernel(scan_steps, STEPS_SIGNATURE)
