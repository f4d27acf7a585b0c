"""Hypothesis strategies for random simulated worlds, shared by the tests of hnbf.apps.sim."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import strategies as st

from hnbf.apps.sim.world import Circle, Obstacle, Polygon, Segment, World

coordinate = st.floats(-5.0, 5.0, allow_nan=False, allow_infinity=False)


@st.composite
def circles(draw: st.DrawFn) -> Circle:
    return Circle((draw(coordinate), draw(coordinate)), draw(st.floats(0.05, 1.5)))


@st.composite
def star_polygons(draw: st.DrawFn) -> Polygon:
    """A polygon that is star-shaped about its centre, so simple, and usually non-convex."""
    n = draw(st.integers(3, 9))
    centre = np.array([draw(coordinate), draw(coordinate)])
    # Sorted angles with every gap below π keep the outline simple.
    gaps = np.array([draw(st.floats(0.6, 1.0)) for _ in range(n)])
    angles = np.cumsum(gaps / gaps.sum() * 2.0 * math.pi) + draw(st.floats(0.0, 2.0 * math.pi))
    radii = np.array([draw(st.floats(0.2, 1.5)) for _ in range(n)])
    vertices = centre + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    if draw(st.booleans()):
        vertices = vertices[::-1]  # clockwise
    return Polygon(vertices)


@st.composite
def segments(draw: st.DrawFn) -> Segment:
    a = (draw(coordinate), draw(coordinate))
    length = draw(st.floats(0.1, 4.0))
    heading = draw(st.floats(0.0, 2.0 * math.pi))
    b = (a[0] + length * math.cos(heading), a[1] + length * math.sin(heading))
    return Segment(a, b)


obstacles = st.one_of(circles(), star_polygons(), segments())


@st.composite
def worlds(draw: st.DrawFn, min_size: int = 1, max_size: int = 6) -> World:
    items: list[Obstacle] = draw(st.lists(obstacles, min_size=min_size, max_size=max_size))
    return World(items)
