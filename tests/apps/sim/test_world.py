"""Tests of hnbf.apps.sim.world: obstacle validation and exact signed distances."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf.apps.sim.world import Circle, Polygon, Segment, World, box_walls
from hnbf.errors import DimensionError, InvalidParameterError

from .strategies import coordinate, star_polygons, worlds

SQUARE = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)]
# A "U" opening upwards: the notch 1 < x < 2, 1 < y < 3 is outside the polygon.
U_SHAPE = [(0, 0), (3, 0), (3, 3), (2, 3), (2, 1), (1, 1), (1, 3), (0, 3)]


def winding_number(vertices: np.ndarray, point: np.ndarray) -> int:
    """Independent inside test: total turning angle of the outline seen from the point."""
    rel = vertices - point
    angles = np.arctan2(rel[:, 1], rel[:, 0])
    turns = np.diff(np.concatenate([angles, angles[:1]]))
    turns = (turns + math.pi) % (2.0 * math.pi) - math.pi
    return round(float(turns.sum()) / (2.0 * math.pi))


def boundary_samples(vertices: np.ndarray, per_edge: int) -> np.ndarray:
    ends = np.roll(vertices, -1, axis=0)
    s = np.linspace(0.0, 1.0, per_edge)[None, :, None]
    return (vertices[:, None, :] + s * (ends - vertices)[:, None, :]).reshape(-1, 2)


# -------------------------------------------------------------- validation
@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: Circle((0.0, 0.0), 0.0), "radius"),
        (lambda: Circle((0.0, 0.0), -1.0), "radius"),
        (lambda: Circle((0.0, 0.0), math.nan), "radius"),
        (lambda: Circle((0.0, math.inf), 1.0), "center"),
        (lambda: Circle((0.0, 0.0, 0.0), 1.0), "center"),
        (lambda: Circle("ab", 1.0), "center"),
        (lambda: Segment((0.0, 0.0), (0.0, 0.0)), "different"),
        (lambda: Segment((0.0, math.nan), (1.0, 0.0)), "Segment.a"),
        (lambda: Polygon([(0.0, 0.0), (1.0, 0.0)]), "at least 3"),
        (lambda: Polygon([(0.0, 0.0), (1.0, 0.0), (0.0, 0.0)]), "at least 3"),
        (lambda: Polygon([(0.0, 0.0), (1.0, 0.0), (2.0, 0.0)]), "fold|zero area"),
        (lambda: Polygon([(0.0, 0.0), (1.0, 1.0), (1.0, 0.0), (0.0, 1.0)]), "cross or touch"),
        (lambda: Polygon([(0, 0), (2, 0), (2, 2), (1, 0), (0, 2)]), "cross or touch"),
        (lambda: Polygon([(0.0, 0.0), (1.0, 0.0), (1.0, 0.0), (0.0, 1.0)]), "repeated"),
        (lambda: Polygon([(0.0, 0.0), (2.0, 0.0), (1.0, 0.0), (1.0, 1.0)]), "folds back"),
        (lambda: Polygon([(0.0, 0.0), (1.0, math.inf), (0.0, 1.0)]), "non-finite"),
        (lambda: Polygon([0.0, 1.0, 2.0]), "shape"),
        (lambda: World([Circle((0, 0), 1), "wall"]), "obstacles\\[1\\]"),
        (lambda: box_walls(1.0, 0.0, 0.0, 1.0), "x_min < x_max"),
    ],
)
def test_bad_obstacles_raise(factory: object, match: str) -> None:
    with pytest.raises(InvalidParameterError, match=match):
        factory()  # type: ignore[operator]


def test_obstacles_are_frozen_and_hashable() -> None:
    circle = Circle(np.array([1, 2]), 3)
    assert circle.center == (1.0, 2.0)
    assert circle.radius == 3.0
    with pytest.raises(AttributeError):
        circle.radius = 1.0  # type: ignore[misc]
    polygon = Polygon([*SQUARE, SQUARE[0]])  # closing vertex dropped
    assert len(polygon.vertices) == 4
    assert polygon.area == pytest.approx(1.0)
    assert Polygon(SQUARE) == polygon
    world = World([circle, polygon, Segment((0, 0), (1, 0))])
    assert hash(world) == hash(World(world.obstacles))
    assert "Circle(center=(1.0, 2.0), radius=3.0)" in repr(world)


def test_rectangle_helper() -> None:
    rect = Polygon.rectangle((1.0, 2.0), 4.0, 2.0, angle=math.pi / 2)
    np.testing.assert_allclose(rect.bounds(), (0.0, 0.0, 2.0, 4.0), atol=1e-12)
    assert rect.area == pytest.approx(8.0)


# --------------------------------------------------------- analytic values
def test_circle_signed_distance() -> None:
    world = World([Circle((1.0, 2.0), 0.5)])
    assert world.distance((4.0, 6.0)) == pytest.approx(5.0 - 0.5)
    assert world.distance((1.5, 2.0)) == pytest.approx(0.0, abs=1e-15)
    assert world.distance((1.2, 2.0)) == pytest.approx(-0.3)
    assert world.contains((1.2, 2.0))
    assert not world.contains((1.5, 2.0))


@pytest.mark.parametrize("vertices", [SQUARE, SQUARE[::-1]], ids=["ccw", "cw"])
def test_square_signed_distance_both_orientations(vertices: list[tuple[float, float]]) -> None:
    world = World([Polygon(vertices)])
    cases = {
        (2.0, 0.5): 1.0,  # beside an edge
        (2.0, 2.0): math.sqrt(2.0),  # beyond a corner
        (-0.5, -1.0): math.hypot(0.5, 1.0),
        (0.5, 0.25): -0.25,  # inside: minus the depth
        (0.5, 0.5): -0.5,
        (1.0, 0.3): 0.0,  # on an edge
        (0.0, 0.0): 0.0,  # on a vertex
    }
    points = np.array(list(cases))
    np.testing.assert_allclose(world.distances(points), list(cases.values()), atol=1e-15)


def test_non_convex_polygon() -> None:
    world = World([Polygon(U_SHAPE)])
    # In the notch: outside, nearest to the notch walls / floor.
    assert world.distance((1.5, 2.0)) == pytest.approx(0.5)
    assert world.distance((1.5, 1.2)) == pytest.approx(0.2)
    assert world.distance((1.5, 3.5)) == pytest.approx(math.hypot(0.5, 0.5))
    # In the arms and the base: inside.
    assert world.distance((0.5, 2.0)) == pytest.approx(-0.5)
    assert world.distance((2.7, 2.5)) == pytest.approx(-0.3)
    assert world.distance((1.5, 0.4)) == pytest.approx(-0.4)
    assert not world.contains((1.5, 2.0))
    assert world.contains((1.5, 0.5))


def test_segment_distance() -> None:
    world = World([Segment((0.0, 0.0), (2.0, 0.0))])
    np.testing.assert_allclose(
        world.distances([(1.0, 0.5), (1.0, -0.5), (-1.0, 0.0), (3.0, 4.0), (0.5, 0.0)]),
        [0.5, 0.5, 1.0, math.hypot(1.0, 4.0), 0.0],
    )
    assert not world.contains((1.0, 0.0))  # a wall has no inside


def test_world_takes_min_and_handles_empty() -> None:
    circle = Circle((0.0, 0.0), 1.0)
    square = Polygon([(3.0, -1.0), (5.0, -1.0), (5.0, 1.0), (3.0, 1.0)])
    wall = Segment((0.0, 3.0), (4.0, 3.0))
    world = World([circle, square, wall])
    assert world.distance((2.0, 0.0)) == pytest.approx(1.0)  # circle and square tie
    assert world.distance((2.0, 2.5)) == pytest.approx(0.5)  # the wall
    assert world.bounds() == (-1.0, -1.0, 5.0, 3.0)
    assert World().distance((1.0, 2.0)) == math.inf
    np.testing.assert_array_equal(World().distances(np.zeros((3, 2))), np.full(3, math.inf))
    with pytest.raises(InvalidParameterError, match="without obstacles"):
        World().bounds()
    bigger = World([circle]).extended([square, wall])
    assert bigger == world


def test_box_walls_enclose_the_arena() -> None:
    world = World(box_walls(-2.0, -1.0, 2.0, 1.0))
    assert world.distance((0.0, 0.0)) == pytest.approx(1.0)
    assert world.distance((1.5, 0.5)) == pytest.approx(0.5)
    assert world.distance((3.0, 0.0)) == pytest.approx(1.0)


def test_query_shapes() -> None:
    world = World([Circle((0.0, 0.0), 1.0)])
    assert world.distances((2.0, 0.0)).shape == (1,)
    assert world.distances(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(DimensionError):
        world.distances(np.zeros((3, 3)))
    with pytest.raises(InvalidParameterError):
        world.distances([(math.nan, 0.0)])
    with pytest.raises(InvalidParameterError):
        world.distance((1.0, 2.0, 3.0))


# -------------------------------------------------------------- properties
@settings(deadline=None, max_examples=60)
@given(star_polygons(), st.lists(st.tuples(coordinate, coordinate), min_size=1, max_size=20))
def test_polygon_distance_matches_brute_force(
    polygon: Polygon, points: list[tuple[float, float]]
) -> None:
    vertices = np.asarray(polygon.vertices)
    q = np.asarray(points)
    got = World([polygon]).distances(q)
    samples = boundary_samples(vertices, per_edge=2001)
    brute = np.min(np.linalg.norm(q[:, None, :] - samples[None, :, :], axis=2), axis=1)
    # The exact distance is below the sampled one, by at most half the sample spacing.
    spacing = np.max(np.linalg.norm(np.roll(vertices, -1, axis=0) - vertices, axis=1)) / 2000
    assert np.all(np.abs(got) <= brute + 1e-12)
    assert np.all(np.abs(got) >= brute - spacing)
    for point, value in zip(q, got, strict=True):
        if abs(value) > 1e-9:
            assert (value < 0) == (winding_number(vertices, point) != 0)


@settings(deadline=None, max_examples=60)
@given(worlds(), st.tuples(coordinate, coordinate), st.tuples(coordinate, coordinate))
def test_distance_is_1_lipschitz_and_vectorised(
    world: World, p: tuple[float, float], q: tuple[float, float]
) -> None:
    dp, dq = world.distances([p, q])
    assert dp == world.distance(p)
    assert dq == world.distance(q)
    assert abs(dp - dq) <= math.dist(p, q) + 1e-12
    # Any surface point bounds the distance from above.
    for obstacle in world.obstacles:
        if isinstance(obstacle, Polygon):
            surface = obstacle.vertices[0]
        elif isinstance(obstacle, Segment):
            surface = obstacle.b
        else:
            surface = (obstacle.center[0] + obstacle.radius, obstacle.center[1])
        assert dp <= math.dist(p, surface) + 1e-12


def test_world_pickles() -> None:
    world = World([Circle((0, 0), 1), Polygon(U_SHAPE), Segment((0, 5), (1, 5))])
    copy = pickle.loads(pickle.dumps(world))
    assert copy == world
    points = [(1.5, 2.0), (0.0, 0.0), (0.5, 4.0)]
    np.testing.assert_array_equal(copy.distances(points), world.distances(points))
