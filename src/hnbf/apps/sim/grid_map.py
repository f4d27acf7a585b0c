"""Rasterise a simulated world into an occupancy grid (a static map, issue 24).

A cell is marked occupied (100) when the world's clearance at its centre is at most half the
cell's diagonal, ρ/√2: every cell that an obstacle touches is then occupied (conservative,
the map's obstacles contain the world's), and a cell whose centre is farther than ρ/√2 from
every obstacle is free (0). The result is what a nav_msgs/OccupancyGrid from map_server holds
(row i along y, column j along x, cell (0, 0)'s corner at the origin) and feeds
:class:`hnbf.OccupancyGridBarrier`.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hnbf._validation import as_scalar
from hnbf.apps.sim.world import World
from hnbf.core.barriers.grid import Metric, OccupancyGridBarrier, Unknown
from hnbf.errors import InvalidParameterError

__all__ = ["grid_barrier", "rasterise"]

_CHUNK = 4096


def rasterise(
    world: World, bounds: tuple[float, float, float, float], resolution: float
) -> tuple[npt.NDArray[np.int8], tuple[float, float, float]]:
    """The occupancy grid of ``world`` over ``bounds``: cells 100 (occupied) or 0 (free).

    Args:
        world: the obstacles.
        bounds: (x_min, y_min, x_max, y_max) [m] of the map; it is covered by
            ⌈(x_max − x_min)/ρ⌉ × ⌈(y_max − y_min)/ρ⌉ cells from (x_min, y_min).
        resolution: cell side ρ > 0 [m/cell].

    Returns:
        The (H, W) int8 grid and the origin (x_min, y_min, 0).

    Raises:
        InvalidParameterError: if ρ ≤ 0 or the bounds are empty or not finite.
    """
    rho = as_scalar(resolution, "resolution", nonnegative=True)
    if rho <= 0.0:
        raise InvalidParameterError(f"resolution: got {rho:g}, expected a cell size > 0 [m/cell]")
    x_min, y_min, x_max, y_max = (as_scalar(b, "bounds") for b in bounds)
    if not (x_max > x_min and y_max > y_min):
        raise InvalidParameterError(
            f"bounds: got {bounds!r}, expected (x_min, y_min, x_max, y_max) with "
            "x_max > x_min and y_max > y_min [m]"
        )
    cols = max(1, math.ceil((x_max - x_min) / rho - 1e-9))
    rows = max(1, math.ceil((y_max - y_min) / rho - 1e-9))
    jj, ii = np.meshgrid(np.arange(cols), np.arange(rows))
    centres = np.column_stack((x_min + (jj.ravel() + 0.5) * rho, y_min + (ii.ravel() + 0.5) * rho))
    clearance = np.concatenate(
        [world.distances(centres[k : k + _CHUNK]) for k in range(0, centres.shape[0], _CHUNK)]
    )
    occupied = clearance <= rho / math.sqrt(2.0)
    grid = np.where(occupied, 100, 0).astype(np.int8).reshape(rows, cols)
    return grid, (x_min, y_min, 0.0)


def grid_barrier(
    world: World,
    bounds: tuple[float, float, float, float],
    resolution: float,
    distance: float,
    *,
    unknown: Unknown = "occupied",
    metric: Metric = "squared",
) -> OccupancyGridBarrier:
    """:class:`~hnbf.OccupancyGridBarrier` of ``world`` rasterised over ``bounds`` (see
    :func:`rasterise`): h ≥ 0 keeps the true clearance ≥ d − 0.78 ρ (the map's obstacles
    contain the world's)."""
    grid, origin = rasterise(world, bounds, resolution)
    return OccupancyGridBarrier(
        grid, resolution, distance, origin=origin, unknown=unknown, metric=metric
    )
