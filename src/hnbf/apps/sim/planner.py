"""Grid path planning on a scenario's known map, for the planning nominal controller.

:func:`plan_path` finds a shortest collision-free path for the NID point p between two points
of a :class:`~hnbf.apps.sim.world.World`. The plane around the obstacles is laid out as a grid of
square cells; a cell is free when its centre is at least ``clearance`` + cell·(1/√2 + 1/8)
from every obstacle (the map *inflated* by ``clearance``, with the slack that lets the
line-of-sight check below certify the straight legs between free cells). Free cells connect
to their 8 neighbours (a diagonal step only when both side cells are free too, so a path
never cuts a corner), with edge
lengths ``cell`` and ``cell·√2``. The shortest path on that graph comes from
``scipy.sparse.csgraph.dijkstra`` (A* with a zero heuristic: the same path, and a vectorised,
well-kept implementation). The grid path is then shortened by line of sight: from each
vertex, the path jumps to the farthest later vertex whose straight segment keeps the
clearance, so what the waypoint tracker follows is a few straight legs, not a staircase.

The robot's body is a disk of radius r about s, and the safety filter keeps p at least d ≥
r + l from every measured point; :class:`~hnbf.apps.sim.controllers.PlannerController` therefore
plans with a clearance a little above d, falling back to d and then r when no path exists
(a narrow gap), and to the straight line when even r finds none.
"""

from __future__ import annotations

import math

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar, as_vector
from hnbf.apps.sim.world import World

__all__ = ["GridMap", "plan_path", "segment_clearance"]


def segment_clearance(world: World, a: ArrayLike, b: ArrayLike, step: float) -> float:
    """The smallest clearance [m] of the points of segment a–b, sampled every ``step`` [m].

    Args:
        world: the obstacles.
        a: first end point (x, y) [m].
        b: second end point (x, y) [m].
        step: sampling interval along the segment [m], > 0.
    """
    start = as_vector(a, "a", dim=2)
    end = as_vector(b, "b", dim=2)
    length = math.hypot(*(end - start))
    count = max(2, math.ceil(length / step) + 1)
    fractions = np.linspace(0.0, 1.0, count)[:, None]
    points = start + fractions * (end - start)
    return float(np.min(world.distances(points)))


class GridMap:
    """The clearance of every cell centre of a grid over a world: built once, planned on often.

    Args:
        world: the known map.
        points: (k, 2) points [m] the grid must cover (start, goals), with ``pad`` around
            them and around the obstacles.
        cell: grid cell size [m], > 0.
        pad: margin of the grid [m], ≥ 0.

    Attributes:
        world: the map.
        cell: the cell size [m].
        centres: (nx·ny, 2) cell centres [m], row-major in (i, j).
        clearance: (nx, ny) World.distances of the centres [m].
    """

    def __init__(self, world: World, points: ArrayLike, *, cell: float = 0.05, pad: float = 0.5):
        from hnbf._validation import as_matrix

        corners = as_matrix(points, "points", (None, 2))
        self.world = world
        self.cell = as_scalar(cell, "cell", positive=True)
        pad = as_scalar(pad, "pad", nonnegative=True)
        if world.obstacles:
            x_min, y_min, x_max, y_max = world.bounds()
            corners = np.vstack((corners, [[x_min, y_min], [x_max, y_max]]))
        x_min, y_min = corners.min(axis=0) - pad
        x_max, y_max = corners.max(axis=0) + pad
        xs = np.arange(x_min + 0.5 * self.cell, x_max, self.cell)
        ys = np.arange(y_min + 0.5 * self.cell, y_max, self.cell)
        self.shape = (xs.size, ys.size)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        self.centres: FloatArray = np.column_stack((gx.ravel(), gy.ravel()))
        self.clearance: FloatArray = world.distances(self.centres).reshape(self.shape)

    def path(self, start: ArrayLike, goal: ArrayLike, clearance: float) -> FloatArray | None:
        """A shortest path from ``start`` to ``goal`` keeping ``clearance`` [m].

        See :func:`plan_path` (this one plans on the grid built once).
        """
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        a = as_vector(start, "start", dim=2)
        b = as_vector(goal, "goal", dim=2)
        clearance = as_scalar(clearance, "clearance", positive=True)
        cell = self.cell
        if segment_clearance(self.world, a, b, 0.5 * cell) >= clearance:
            return np.array([a, b])
        # Cells free with the slack of the line-of-sight bound (cell/√2 + cell/8), so that the
        # segments between neighbouring free cells pass :meth:`segment_lower_bound`.
        free = self.clearance >= clearance + self.cell * (1.0 / math.sqrt(2.0) + 0.125)
        if not free.any():
            return None
        nx, ny = self.shape
        index = np.arange(nx * ny).reshape(nx, ny)
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        weights: list[np.ndarray] = []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            i0, i1 = 0, nx - di
            j0, j1 = max(0, -dj), ny - max(0, dj)
            ok = free[i0:i1, j0:j1] & free[i0 + di : i1 + di, j0 + dj : j1 + dj]
            if di and dj:  # no corner cutting: both side cells free as well
                ok &= free[i0 + di : i1 + di, j0:j1] & free[i0:i1, j0 + dj : j1 + dj]
            src = index[i0:i1, j0:j1][ok]
            dst = index[i0 + di : i1 + di, j0 + dj : j1 + dj][ok]
            rows += [src, dst]
            cols += [dst, src]
            length = cell * (math.sqrt(2.0) if di and dj else 1.0)
            weights += [np.full(2 * src.size, length)]
        graph = coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
            shape=(nx * ny, nx * ny),
        ).tocsr()
        free_flat = np.flatnonzero(free.ravel())

        def nearest_free(point: FloatArray) -> int:
            gaps = np.hypot(*(self.centres[free_flat] - point).T)
            return int(free_flat[int(np.argmin(gaps))])

        source, target = nearest_free(a), nearest_free(b)
        distances, predecessors = dijkstra(
            graph, directed=False, indices=source, return_predecessors=True
        )
        if not math.isfinite(float(distances[target])):
            return None
        chain = [target]
        while chain[-1] != source:
            chain.append(int(predecessors[chain[-1]]))
        chain.reverse()
        vertices = np.vstack((a, self.centres[chain], b))
        return _shortcut(self, vertices, clearance)

    def lower_bound(self, points: ArrayLike) -> FloatArray:
        """A lower bound of the clearance [m] of each point: its cell's value − cell/√2.

        World.distances is 1-Lipschitz and a point lies within cell/√2 of its cell's centre;
        points off the grid get −inf.
        """
        from hnbf._validation import as_matrix

        q = as_matrix(points, "points", (None, 2))
        origin = self.centres[0] - 0.5 * self.cell
        i = np.floor((q[:, 0] - origin[0]) / self.cell).astype(int)
        j = np.floor((q[:, 1] - origin[1]) / self.cell).astype(int)
        nx, ny = self.shape
        inside = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
        bound = np.full(q.shape[0], -math.inf)
        bound[inside] = self.clearance[i[inside], j[inside]] - self.cell / math.sqrt(2.0)
        return bound

    def segment_lower_bound(self, a: FloatArray, b: FloatArray) -> float:
        """A lower bound of the clearance [m] along segment a–b (samples every cell/4)."""
        length = math.hypot(*(b - a))
        count = max(2, math.ceil(4.0 * length / self.cell) + 1)
        points = a + np.linspace(0.0, 1.0, count)[:, None] * (b - a)
        # between two samples a point is within cell/8 of one of them
        return float(np.min(self.lower_bound(points))) - self.cell / 8.0


def plan_path(
    world: World,
    start: ArrayLike,
    goal: ArrayLike,
    *,
    clearance: float,
    cell: float = 0.05,
    pad: float = 0.5,
) -> FloatArray | None:
    """A shortest path from ``start`` to ``goal`` keeping ``clearance`` from the obstacles.

    Builds a :class:`GridMap` over the obstacles, start and goal and plans on it (to plan
    several legs on one map, build the :class:`GridMap` once and call its ``path``).

    Args:
        world: the known map.
        start: start point (x, y) [m].
        goal: goal point (x, y) [m].
        clearance: least distance of the path's cells from every obstacle [m], > 0.
        cell: grid cell size [m], > 0.
        pad: margin of the grid around the obstacles, start and goal [m], ≥ 0.

    Returns:
        The (k, 2) vertices [m] from ``start`` to ``goal`` (both included, the inner ones cell
        centres), shortened by line of sight; None when the grid connects no free cell near
        the start to one near the goal. When start or goal lies inside the inflated map,
        the path begins (ends) at the nearest free cell.

    Raises:
        InvalidParameterError: for a bad point, clearance, cell or pad.
    """
    a = as_vector(start, "start", dim=2)
    b = as_vector(goal, "goal", dim=2)
    return GridMap(world, np.array([a, b]), cell=cell, pad=pad).path(a, b, clearance)


def _shortcut(grid: GridMap, vertices: FloatArray, clearance: float) -> FloatArray:
    """Greedy line-of-sight shortening: from each vertex, on to the last one in plain sight.

    From vertex i the later vertices are tried in order and the last one before the first
    that is out of sight is kept (string pulling: O(k) segment checks per kept vertex). A
    segment is in sight when it keeps ``clearance``, or, for a segment from the start or to
    the goal (which may lie inside the inflated map), the clearance of its end points;
    clearances come from :meth:`GridMap.lower_bound`, so the check is conservative.
    """
    kept = [0]
    last = vertices.shape[0] - 1
    ends = grid.lower_bound(vertices)
    while kept[-1] < last:
        i = kept[-1]
        best = i + 1
        for j in range(i + 2, last + 1):
            needed = min(clearance, float(ends[i]), float(ends[j])) - 1e-9
            if grid.segment_lower_bound(vertices[i], vertices[j]) < needed:
                break
            best = j
        kept.append(best)
    path: FloatArray = vertices[kept]
    return path
