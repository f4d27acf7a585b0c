"""Ground-truth 2-D geometry of the simulated world: circles, polygons and walls.

The simulator needs two exact quantities that the robot itself never sees: the
clearance of the robot centre s from every obstacle surface (to check that the
safe set of Sec. III-C, ‖p − m‖ ≥ d for every obstacle point m, really is kept),
and the first surface point met by each LIDAR beam (:mod:`hnbf.apps.sim.lidar`).

Obstacles are solid :class:`Circle` and :class:`Polygon` shapes and
zero-thickness :class:`Segment` walls. :meth:`World.distances` returns, for each
query point, the minimum over obstacles of the signed distance to the obstacle's
surface: positive outside, 0 on the boundary and minus the distance to the
boundary inside a solid shape, so a clearance < 0 means a collision. Outside every
obstacle this is exactly the Euclidean distance to the nearest obstacle point.

All queries are vectorised over points and over the edges of every obstacle, whose
arrays are built once when the :class:`World` is created.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, TypeAlias

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf.errors import DimensionError, InvalidParameterError

__all__ = ["Circle", "Motion", "Obstacle", "Polygon", "Segment", "World", "box_walls", "world_at"]


def _as_point(value: ArrayLike, name: str) -> tuple[float, float]:
    """Return a finite 2-D point as a tuple of floats."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(
            f"{name}: got {value!r}, expected a 2-D point (x, y) [m]"
        ) from error
    if array.shape != (2,):
        raise InvalidParameterError(
            f"{name}: got an array of shape {array.shape}, expected a 2-D point (x, y) [m]"
        )
    if not np.isfinite(array).all():
        raise InvalidParameterError(f"{name}: got {array.tolist()}, expected finite coordinates")
    return (float(array[0]), float(array[1]))


def _as_points(value: ArrayLike, name: str) -> FloatArray:
    """Return query points as a finite (N, 2) float64 array; a single (2,) point gives N = 1."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(f"{name}: got {value!r}, expected (N, 2) points [m]") from error
    if array.ndim == 1 and array.shape[0] == 2:
        array = array.reshape(1, 2)
    if array.ndim != 2 or array.shape[1] != 2:
        raise DimensionError(f"{name}: got an array of shape {array.shape}, expected (N, 2)")
    if not np.isfinite(array).all():
        raise InvalidParameterError(f"{name}: got non-finite coordinates, expected finite values")
    return array


def _cross(ax: Any, ay: Any, bx: Any, by: Any) -> Any:
    """z component of the 2-D cross product a × b (broadcasts over arrays)."""
    return ax * by - ay * bx


@dataclass(frozen=True, init=False)
class Circle:
    """A solid disc.

    Args:
        center: centre (x, y) [m].
        radius: radius [m], > 0.
    """

    center: tuple[float, float]
    radius: float

    def __init__(self, center: ArrayLike, radius: float) -> None:
        center_ = _as_point(center, "Circle.center")
        try:
            radius_ = float(radius)
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"Circle.radius: got {radius!r}, expected a positive number [m]"
            ) from error
        if not (math.isfinite(radius_) and radius_ > 0.0):
            raise InvalidParameterError(
                f"Circle.radius: got {radius_}, expected a finite positive number [m]"
            )
        object.__setattr__(self, "center", center_)
        object.__setattr__(self, "radius", radius_)

    def bounds(self) -> tuple[float, float, float, float]:
        """Return the bounding box (x_min, y_min, x_max, y_max) [m]."""
        (x, y), r = self.center, self.radius
        return (x - r, y - r, x + r, y + r)


@dataclass(frozen=True, init=False)
class Segment:
    """A zero-thickness wall from ``a`` to ``b``; it has no inside.

    Args:
        a: first end point (x, y) [m].
        b: second end point (x, y) [m], different from ``a``.
    """

    a: tuple[float, float]
    b: tuple[float, float]

    def __init__(self, a: ArrayLike, b: ArrayLike) -> None:
        a_ = _as_point(a, "Segment.a")
        b_ = _as_point(b, "Segment.b")
        if a_ == b_:
            raise InvalidParameterError(
                f"Segment: got a = b = {a_}, expected two different end points; "
                "model a point obstacle as a small Circle"
            )
        object.__setattr__(self, "a", a_)
        object.__setattr__(self, "b", b_)

    @property
    def length(self) -> float:
        """Length ‖b − a‖ [m]."""
        return math.hypot(self.b[0] - self.a[0], self.b[1] - self.a[1])

    def bounds(self) -> tuple[float, float, float, float]:
        """Return the bounding box (x_min, y_min, x_max, y_max) [m]."""
        return (
            min(self.a[0], self.b[0]),
            min(self.a[1], self.b[1]),
            max(self.a[0], self.b[0]),
            max(self.a[1], self.b[1]),
        )


@dataclass(frozen=True, init=False)
class Polygon:
    """A solid simple polygon, convex or not, with vertices in either orientation.

    The edges join consecutive vertices and the last vertex back to the first; a
    repeated closing vertex is dropped.

    Args:
        vertices: the (n, 2) vertices [m], n ≥ 3, finite.

    Raises:
        InvalidParameterError: if there are fewer than 3 distinct vertices, a
            repeated consecutive vertex, zero area, or crossing or touching edges
            (the polygon is not simple).
    """

    vertices: tuple[tuple[float, float], ...]
    area: float = field(compare=False, repr=False)

    def __init__(self, vertices: ArrayLike) -> None:
        try:
            array = np.asarray(vertices, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"Polygon.vertices: got {vertices!r}, expected an (n, 2) array of points [m]"
            ) from error
        if array.ndim != 2 or array.shape[1] != 2:
            raise InvalidParameterError(
                f"Polygon.vertices: got an array of shape {array.shape}, expected (n, 2)"
            )
        if not np.isfinite(array).all():
            raise InvalidParameterError("Polygon.vertices: got non-finite coordinates")
        if array.shape[0] > 1 and np.array_equal(array[0], array[-1]):
            array = array[:-1]
        if array.shape[0] < 3:
            raise InvalidParameterError(
                f"Polygon.vertices: got {array.shape[0]} distinct vertices, expected at least 3"
            )
        _check_simple(array)
        nxt = np.roll(array, -1, axis=0)
        area = 0.5 * float(np.sum(_cross(array[:, 0], array[:, 1], nxt[:, 0], nxt[:, 1])))
        object.__setattr__(self, "vertices", tuple((float(x), float(y)) for x, y in array))
        object.__setattr__(self, "area", abs(area))

    @classmethod
    def rectangle(
        cls,
        center: ArrayLike,
        width: float,
        height: float,
        angle: float = 0.0,
    ) -> Polygon:
        """Return a ``width`` × ``height`` [m] rectangle centred at ``center``.

        Args:
            center: centre (x, y) [m].
            width: side along the rectangle's own x axis [m], > 0.
            height: side along its own y axis [m], > 0.
            angle: rotation of the rectangle about its centre [rad], counter-clockwise.
        """
        cx, cy = _as_point(center, "Polygon.rectangle center")
        for name, value in (("width", width), ("height", height), ("angle", angle)):
            if not math.isfinite(value) or (name != "angle" and value <= 0.0):
                raise InvalidParameterError(
                    f"Polygon.rectangle {name}: got {value}, expected a finite "
                    + ("number [rad]" if name == "angle" else "positive number [m]")
                )
        half = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]) * 0.5
        corners = half * np.array([float(width), float(height)])
        c, s = math.cos(angle), math.sin(angle)
        rotated = corners @ np.array([[c, s], [-s, c]])
        return cls(rotated + np.array([cx, cy]))

    def bounds(self) -> tuple[float, float, float, float]:
        """Return the bounding box (x_min, y_min, x_max, y_max) [m]."""
        array = np.asarray(self.vertices)
        x_min, y_min = array.min(axis=0)
        x_max, y_max = array.max(axis=0)
        return (float(x_min), float(y_min), float(x_max), float(y_max))


def _check_simple(vertices: FloatArray) -> None:
    """Raise InvalidParameterError unless the closed polyline is a simple polygon."""
    n = vertices.shape[0]
    start = vertices
    end = np.roll(vertices, -1, axis=0)
    edge = end - start
    scale = float(np.max(np.abs(vertices))) + 1.0
    if np.any(np.all(edge == 0.0, axis=1)):
        raise InvalidParameterError("Polygon.vertices: got repeated consecutive vertices")
    nxt = np.roll(edge, -1, axis=0)
    # Adjacent edges share a vertex; they only overlap when one folds back onto the other.
    turn = _cross(edge[:, 0], edge[:, 1], nxt[:, 0], nxt[:, 1])
    fold = (turn == 0.0) & (np.sum(edge * nxt, axis=1) < 0.0)
    if np.any(fold):
        k = int(np.flatnonzero(fold)[0])
        raise InvalidParameterError(
            f"Polygon.vertices: edge {k} folds back onto edge {(k + 1) % n}, "
            "expected a simple polygon"
        )
    if n > 3:
        _check_edges_disjoint(start, end)
    # Checked last: a crossing outline (a bow tie) may also have zero signed area.
    area2 = float(np.sum(_cross(start[:, 0], start[:, 1], end[:, 0], end[:, 1])))
    if abs(area2) <= 1e-14 * scale * scale:
        raise InvalidParameterError("Polygon.vertices: got a polygon of zero area")


def _check_edges_disjoint(start: FloatArray, end: FloatArray) -> None:
    """Raise InvalidParameterError if two non-adjacent closed edges meet."""
    n = start.shape[0]
    # Every pair of non-adjacent edges must be disjoint (closed segments).
    i, j = np.triu_indices(n, k=2)
    keep = ~((i == 0) & (j == n - 1))
    i, j = i[keep], j[keep]
    a1, b1, a2, b2 = start[i], end[i], start[j], end[j]

    def orient(p: FloatArray, q: FloatArray, r: FloatArray) -> Any:
        return np.sign(
            _cross(q[:, 0] - p[:, 0], q[:, 1] - p[:, 1], r[:, 0] - p[:, 0], r[:, 1] - p[:, 1])
        )

    o1, o2 = orient(a1, b1, a2), orient(a1, b1, b2)
    o3, o4 = orient(a2, b2, a1), orient(a2, b2, b1)
    proper = (o1 * o2 <= 0) & (o3 * o4 <= 0)
    collinear = (o1 == 0) & (o2 == 0)
    # Collinear pairs pass the sign test; they only intersect when their boxes overlap.
    boxes_overlap = (
        (np.minimum(a1[:, 0], b1[:, 0]) <= np.maximum(a2[:, 0], b2[:, 0]))
        & (np.minimum(a2[:, 0], b2[:, 0]) <= np.maximum(a1[:, 0], b1[:, 0]))
        & (np.minimum(a1[:, 1], b1[:, 1]) <= np.maximum(a2[:, 1], b2[:, 1]))
        & (np.minimum(a2[:, 1], b2[:, 1]) <= np.maximum(a1[:, 1], b1[:, 1]))
    )
    intersects = proper & (~collinear | boxes_overlap)
    if np.any(intersects):
        k = int(np.flatnonzero(intersects)[0])
        raise InvalidParameterError(
            f"Polygon.vertices: edges {int(i[k])} and {int(j[k])} cross or touch, expected a "
            "simple polygon; split a self-intersecting outline into several polygons"
        )


Obstacle: TypeAlias = Circle | Polygon | Segment
"""Any obstacle a :class:`World` holds."""

_OBSTACLE_TYPES = (Circle, Polygon, Segment)


def box_walls(x_min: float, y_min: float, x_max: float, y_max: float) -> tuple[Segment, ...]:
    """Return the four walls of an axis-aligned rectangular arena [m], counter-clockwise."""
    if not (x_min < x_max and y_min < y_max):
        raise InvalidParameterError(
            f"box_walls: got x in [{x_min}, {x_max}], y in [{y_min}, {y_max}], expected "
            "x_min < x_max and y_min < y_max"
        )
    corners = [(x_min, y_min), (x_max, y_min), (x_max, y_max), (x_min, y_max)]
    return tuple(Segment(corners[k], corners[(k + 1) % 4]) for k in range(4))


def _read_only(array: FloatArray) -> FloatArray:
    array = np.ascontiguousarray(array, dtype=np.float64)
    array.flags.writeable = False
    return array


@dataclass(frozen=True, init=False)
class World:
    """A static set of obstacles with exact, vectorised distance queries.

    Args:
        obstacles: the :class:`Circle`, :class:`Polygon` and :class:`Segment`
            obstacles; an empty world is open space (every distance is +inf).

    Attributes:
        obstacles: the obstacles, in the given order.
        circle_centers: (C, 2) centres of the circles [m] (read-only).
        circle_radii: (C,) radii of the circles [m] (read-only).
        edge_starts: (E, 2) start points of every polygon edge, then of every
            segment [m] (read-only).
        edge_ends: (E, 2) end points of the same edges [m] (read-only).
    """

    obstacles: tuple[Obstacle, ...]
    circle_centers: FloatArray = field(compare=False, repr=False)
    circle_radii: FloatArray = field(compare=False, repr=False)
    edge_starts: FloatArray = field(compare=False, repr=False)
    edge_ends: FloatArray = field(compare=False, repr=False)
    _n_polygon_edges: int = field(compare=False, repr=False)
    _polygon_offsets: Any = field(compare=False, repr=False)
    _edge_vectors: FloatArray = field(compare=False, repr=False)
    _edge_inverse_sq_lengths: FloatArray = field(compare=False, repr=False)

    def __init__(self, obstacles: Iterable[Obstacle] = ()) -> None:
        items = tuple(obstacles)
        for k, item in enumerate(items):
            if not isinstance(item, _OBSTACLE_TYPES):
                raise InvalidParameterError(
                    f"World.obstacles[{k}]: got {type(item).__name__}, expected Circle, "
                    "Polygon or Segment"
                )
        circles = [o for o in items if isinstance(o, Circle)]
        polygons = [o for o in items if isinstance(o, Polygon)]
        segments = [o for o in items if isinstance(o, Segment)]

        centers = np.array([c.center for c in circles], dtype=np.float64).reshape(-1, 2)
        radii = np.array([c.radius for c in circles], dtype=np.float64)
        starts_list: list[FloatArray] = []
        offsets: list[int] = []
        count = 0
        for polygon in polygons:
            vertices = np.asarray(polygon.vertices, dtype=np.float64)
            offsets.append(count)
            starts_list.append(vertices)
            count += vertices.shape[0]
        ends_list = [np.roll(v, -1, axis=0) for v in starts_list]
        starts_list.append(np.array([s.a for s in segments], dtype=np.float64).reshape(-1, 2))
        ends_list.append(np.array([s.b for s in segments], dtype=np.float64).reshape(-1, 2))
        starts = np.concatenate(starts_list, axis=0)
        ends = np.concatenate(ends_list, axis=0)
        vectors = ends - starts

        set_ = object.__setattr__
        set_(self, "obstacles", items)
        set_(self, "circle_centers", _read_only(centers))
        set_(self, "circle_radii", _read_only(radii))
        set_(self, "edge_starts", _read_only(starts))
        set_(self, "edge_ends", _read_only(ends))
        set_(self, "_n_polygon_edges", count)
        set_(self, "_polygon_offsets", np.asarray(offsets, dtype=np.intp))
        set_(self, "_edge_vectors", _read_only(vectors))
        set_(self, "_edge_inverse_sq_lengths", _read_only(1.0 / np.sum(vectors**2, axis=1)))

    def __repr__(self) -> str:
        return f"World({list(self.obstacles)!r})"

    def extended(self, obstacles: Iterable[Obstacle]) -> World:
        """Return a new world with ``obstacles`` added (this one is unchanged)."""
        return World((*self.obstacles, *obstacles))

    def distances(self, points: ArrayLike) -> FloatArray:
        """Return the signed clearance of each point from the nearest obstacle surface.

        For each point q the result is min over obstacles of the signed distance
        to that obstacle's surface: ‖q − c‖ − r for a circle, ± the distance to the
        nearest edge for a polygon (negative inside) and the distance to a segment.
        It is the exact Euclidean distance to the nearest obstacle point when q is
        outside every obstacle, 0 on a boundary and negative (minus the penetration
        depth) inside a solid obstacle.

        Args:
            points: (N, 2) query points [m], or one (2,) point.

        Returns:
            (N,) clearances [m]; +inf for a world without obstacles.
        """
        q = _as_points(points, "points")
        n = q.shape[0]
        result = np.full(n, np.inf)
        if self.circle_radii.shape[0]:
            delta = q[:, None, :] - self.circle_centers[None, :, :]
            circle = np.hypot(delta[..., 0], delta[..., 1]) - self.circle_radii
            np.minimum(result, circle.min(axis=1), out=result)
        if self.edge_starts.shape[0]:
            # Distance to each closed edge via the clamped projection parameter.
            w = q[:, None, :] - self.edge_starts[None, :, :]
            t = np.sum(w * self._edge_vectors, axis=2) * self._edge_inverse_sq_lengths
            np.clip(t, 0.0, 1.0, out=t)
            gap = w - t[..., None] * self._edge_vectors
            edge = np.hypot(gap[..., 0], gap[..., 1])
            m = self._n_polygon_edges
            if m:
                polygon = np.minimum.reduceat(edge[:, :m], self._polygon_offsets, axis=1)
                inside = self._inside_polygons(q)
                polygon[inside] *= -1.0
                np.minimum(result, polygon.min(axis=1), out=result)
            if edge.shape[1] > m:
                np.minimum(result, edge[:, m:].min(axis=1), out=result)
        return result

    def distance(self, point: ArrayLike) -> float:
        """Return the signed clearance [m] of one point (x, y); see :meth:`distances`."""
        return float(self.distances(_as_point(point, "point"))[0])

    def contains(self, point: ArrayLike) -> bool:
        """Return True when the point (x, y) is strictly inside a solid obstacle."""
        return self.distance(point) < 0.0

    def bounds(self) -> tuple[float, float, float, float]:
        """Return the bounding box (x_min, y_min, x_max, y_max) [m] of all obstacles.

        Raises:
            InvalidParameterError: if the world has no obstacles.
        """
        if not self.obstacles:
            raise InvalidParameterError(
                "World.bounds: got a world without obstacles, expected at least one; "
                "choose the plot limits explicitly"
            )
        boxes = np.array([o.bounds() for o in self.obstacles])
        return (
            float(boxes[:, 0].min()),
            float(boxes[:, 1].min()),
            float(boxes[:, 2].max()),
            float(boxes[:, 3].max()),
        )

    def _inside_polygons(self, q: FloatArray) -> Any:
        """(N, P) even–odd test: does a ray from q towards +x cross an odd number of edges?"""
        m = self._n_polygon_edges
        a = self.edge_starts[None, :m, :]
        b = self.edge_ends[None, :m, :]
        qx, qy = q[:, None, 0], q[:, None, 1]
        straddles = (a[..., 1] > qy) != (b[..., 1] > qy)
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = a[..., 0] + (qy - a[..., 1]) * (b[..., 0] - a[..., 0]) / (
                b[..., 1] - a[..., 1]
            )
        crossings = (straddles & (qx < x_cross)).astype(np.intp)
        return (np.add.reduceat(crossings, self._polygon_offsets, axis=1) % 2).astype(bool)


class Motion:
    """A rigid translation of a :class:`Circle` or :class:`Polygon` over time (issue 14).

    Exactly one of:

    * ``velocity=(v_x, v_y)`` [m/s]: the shape moves at constant velocity, offset v t;
    * ``waypoints`` (K, 2) [m] with ``speed`` [m/s] > 0: the shape's reference point (a
      circle's centre, a polygon's vertex mean) runs round the closed polyline
      w_0 → w_1 → … → w_{K−1} → w_0 at that speed, starting at w_0 at t = 0 (the shape is first
      moved there).

    :meth:`at` gives the shape at time t (for the ray caster at scan time, and for the
    collision check against the true moving shape), :meth:`velocity` its exact velocity, and
    :func:`world_at` the whole world.

    Args:
        shape: the obstacle at t = 0 (before it is moved to w_0 for a path).
        velocity: constant velocity [m/s].
        waypoints: the looping path [m].
        speed: the speed along the path [m/s].

    Raises:
        InvalidParameterError: for another shape, both or neither motion, a speed ≤ 0, or a
            path of fewer than two distinct points.
    """

    def __init__(
        self,
        shape: Circle | Polygon,
        *,
        velocity: ArrayLike | None = None,
        waypoints: ArrayLike | None = None,
        speed: float | None = None,
    ) -> None:
        if not isinstance(shape, Circle | Polygon):
            raise InvalidParameterError(
                f"Motion.shape: got {type(shape).__name__}, expected a Circle or a Polygon"
            )
        if (velocity is None) == (waypoints is None):
            raise InvalidParameterError(
                "Motion: got both or neither of velocity and waypoints, expected exactly one"
            )
        self.shape = shape
        self.reference: FloatArray = (
            np.array(shape.center)
            if isinstance(shape, Circle)
            else np.asarray(shape.vertices, dtype=np.float64).mean(axis=0)
        )
        self._velocity: FloatArray | None = None
        self._path: tuple[FloatArray, FloatArray, FloatArray, float] | None = None
        self._speed: float | None = None
        if velocity is not None:
            self._velocity = np.array(_as_point(velocity, "Motion.velocity"))
            return
        assert waypoints is not None
        points = _as_points(waypoints, "Motion.waypoints")
        rate = float(speed) if speed is not None else math.nan
        if not (math.isfinite(rate) and rate > 0.0):
            raise InvalidParameterError(
                f"Motion.speed: got {speed!r}, expected a finite speed > 0 [m/s] with waypoints"
            )
        legs = np.roll(points, -1, axis=0) - points
        lengths = np.hypot(legs[:, 0], legs[:, 1])
        if points.shape[0] < 2 or not (lengths > 0.0).all():
            raise InvalidParameterError(
                f"Motion.waypoints: got {points.tolist()}, expected at least two points with "
                "no repeated consecutive point (the path loops back to the first)"
            )
        starts = np.concatenate(([0.0], np.cumsum(lengths)))
        self._speed = rate
        self._path = (
            points,
            legs / lengths[:, None] * rate,
            starts / rate,
            float(starts[-1]) / rate,
        )

    @property
    def constant_velocity(self) -> tuple[float, float] | None:
        """The constant velocity (v_x, v_y) [m/s], or None for a path."""
        if self._velocity is None:
            return None
        vx, vy = self._velocity.tolist()
        return (float(vx), float(vy))

    @property
    def waypoints(self) -> tuple[tuple[float, float], ...] | None:
        """The looping path's points [m], or None for a constant velocity."""
        if self._path is None:
            return None
        return tuple((float(x), float(y)) for x, y in self._path[0].tolist())

    @property
    def speed(self) -> float | None:
        """The speed along the path [m/s], or None for a constant velocity."""
        return self._speed

    def _leg(self, t: float) -> tuple[int, float]:
        assert self._path is not None
        _, _, times, period = self._path
        phase = t % period
        index = int(np.searchsorted(times, phase, side="right")) - 1
        return min(index, times.shape[0] - 2), phase

    def offset(self, t: float) -> FloatArray:
        """How far the shape has moved from ``shape`` at time t [m]."""
        if self._velocity is not None:
            moved: FloatArray = self._velocity * t
            return moved
        assert self._path is not None
        points, velocities, times, _ = self._path
        index, phase = self._leg(t)
        position: FloatArray = points[index] + velocities[index] * (phase - times[index])
        return position - self.reference

    def velocity(self, t: float) -> FloatArray:
        """The exact velocity at time t [m/s] (on a path: that of the current leg)."""
        if self._velocity is not None:
            constant: FloatArray = self._velocity.copy()
            return constant
        assert self._path is not None
        leg: FloatArray = self._path[1][self._leg(t)[0]].copy()
        return leg

    def at(self, t: float) -> Circle | Polygon:
        """The shape at time t."""
        dx, dy = self.offset(t).tolist()
        if isinstance(self.shape, Circle):
            x, y = self.shape.center
            return Circle((x + dx, y + dy), self.shape.radius)
        return Polygon(np.asarray(self.shape.vertices) + np.array((dx, dy)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Motion):
            return NotImplemented
        return (
            self.shape == other.shape
            and self.constant_velocity == other.constant_velocity
            and self.waypoints == other.waypoints
            and self.speed == other.speed
        )

    def __hash__(self) -> int:
        return hash((self.shape, self.constant_velocity, self.waypoints, self.speed))

    def __repr__(self) -> str:
        motion = (
            f"velocity={self._velocity.tolist()}"
            if self._velocity is not None
            else f"{len(self._path[0]) if self._path else 0} waypoints"
        )
        return f"Motion({self.shape!r}, {motion})"


def world_at(static: Iterable[Obstacle], moving: Iterable[Motion], t: float) -> World:
    """The world at time t: the static obstacles and every moving shape where it is then."""
    return World((*static, *(motion.at(t) for motion in moving)))
