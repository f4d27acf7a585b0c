"""Hypothesis strategies for LIDAR readings of every kind LaserScan's rules tell apart."""

from __future__ import annotations

import math

from hypothesis import strategies as st


def readings(range_min: float, range_max: float, *extra: float) -> st.SearchStrategy[float]:
    """A reading in [range_min, range_max], or one at an edge of LaserScan's classes (NaN,
    ±inf, 0, the range limits, just above range_max, and ``extra``), or any in [−10, 10]."""
    edges = [math.nan, math.inf, -math.inf, 0.0, range_min, range_max, range_max * (1 + 2.0**-23)]
    return st.one_of(
        st.floats(range_min, range_max),
        st.sampled_from([*edges, *extra]),
        st.floats(-10.0, 10.0),
    )
