"""The Boolean algebra of nonsmooth barrier functions (paper Sec. II-C)."""

from hnbf.core.barriers.active_set import ActiveSet, LeafPath
from hnbf.core.barriers.base import Barrier
from hnbf.core.barriers.composition import AllOf, AnyOf, Not, all_of, any_of
from hnbf.core.barriers.grid import OccupancyGridBarrier
from hnbf.core.barriers.leaves import (
    DiskBarrier,
    HalfSpaceBarrier,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SmoothBarrier,
    SmoothLeaf,
)
from hnbf.core.barriers.mapped import IdentityMap, MappedBarrier, OffsetPointMap, PositionMap
from hnbf.core.barriers.moving import MovingDiskBarrier, MovingPointSetBarrier
from hnbf.core.barriers.vectorized import VectorizedBarrier

__all__ = [
    "ActiveSet",
    "AllOf",
    "AnyOf",
    "Barrier",
    "DiskBarrier",
    "HalfSpaceBarrier",
    "IdentityMap",
    "LeafPath",
    "MappedBarrier",
    "MovingDiskBarrier",
    "MovingPointSetBarrier",
    "Not",
    "OccupancyGridBarrier",
    "OffsetPointMap",
    "PairwiseSeparationBarrier",
    "PointSetBarrier",
    "PositionMap",
    "SmoothBarrier",
    "SmoothLeaf",
    "VectorizedBarrier",
    "all_of",
    "any_of",
]
