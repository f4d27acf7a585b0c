"""The tiled constants of the NumPy LIDAR rows (``lidar_rows._tiles``): the same floats as the
broadcast operands they replace, for any offset and any sequence of point counts."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from hnbf import LidarSafetyFilter
from hnbf.robots.lidar_rows import _tiles, point_rows

offsets = st.sampled_from([0.05, 0.1, 0.3, 1e-3])
counts = st.lists(st.integers(0, 300), min_size=1, max_size=6)


@settings(max_examples=40, deadline=None)
@given(offset=offsets, sizes=counts, seed=st.integers(0, 2**32 - 1))
def test_rows_and_gradients_equal_the_broadcast_ones_bit_for_bit(
    offset: float, sizes: list[int], seed: int
) -> None:
    rng = np.random.default_rng(seed)
    lidar = LidarSafetyFilter(offset, 0.2, eps=1e9)  # every point almost active: no gather
    nid, scale = np.array((offset, 0.0)), np.array((2.0, 2.0 * offset))
    for count in sizes:
        rows, gradient_scale = _tiles(offset, count)
        assert rows.shape == gradient_scale.shape == (count, 2)
        assert not rows.flags.writeable
        assert not gradient_scale.flags.writeable
        assert np.array_equal(rows, np.broadcast_to(nid, (count, 2)))
        assert np.array_equal(gradient_scale, np.broadcast_to(scale, (count, 2)))
        if not count:
            continue
        points = rng.uniform(-5.0, 5.0, (count, 2)) * rng.choice([1e-3, 1.0, 1e3], (count, 1))
        differences = points - nid
        local = point_rows(lidar, points)
        squares = differences * differences
        expected_h = squares[:, 0] + squares[:, 1] - 0.2 * 0.2
        assert local.h.tobytes() == expected_h.tobytes()
        found = local.gradient_rows(scale, np.array((2.0 * offset, 0.0)))
        assert found.tobytes() == (differences * scale).tobytes()
