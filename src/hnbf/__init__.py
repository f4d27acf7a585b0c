"""hnbf: hybrid nonsmooth barrier functions for provably safe, composable robot control.

Implements P. Glotfelter, I. Buckley and M. Egerstedt, "Hybrid Nonsmooth Barrier Functions
With Applications to Provably Safe and Composable Collision Avoidance for Robotic Systems",
IEEE Robotics and Automation Letters, 2019.

``import hnbf`` is light: it loads numpy and the barrier algebra only. Everything else is
imported on first attribute access, and QP solvers and matplotlib only when they are used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from hnbf import _aliases  # noqa: F401
from hnbf.core.barriers import (
    ActiveSet,
    AllOf,
    AnyOf,
    Barrier,
    DiskBarrier,
    HalfSpaceBarrier,
    MovingDiskBarrier,
    MovingPointSetBarrier,
    Not,
    OccupancyGridBarrier,
    PairwiseSeparationBarrier,
    PointSetBarrier,
    SmoothBarrier,
    VectorizedBarrier,
    all_of,
    any_of,
)
from hnbf.errors import (
    BackendNotFound,
    BarrierDerivativeError,
    CompilationWarning,
    DimensionError,
    HNBFError,
    HNBFWarning,
    InfeasibleError,
    InvalidParameterError,
    JumpWarning,
    ScanIntegrityError,
    ScenarioError,
    SensorError,
    SensorWarning,
    SolverError,
    SwitchingError,
)

__version__ = "0.1.0"

# name -> module that defines it; loaded on first access (PEP 562).
_LAZY = {
    "FilterResult": "hnbf.core.synthesis",
    "SafetyFilter": "hnbf.core.synthesis",
    "SwitchingSequence": "hnbf.core.switching",
    "HybridBarrier": "hnbf.core.hybrid",
    "Jump": "hnbf.core.hybrid",
    "CollisionAvoidance": "hnbf.robots.collision",
    "NearIdentityDiffeomorphism": "hnbf.robots.unicycle",
    "LaserScan": "hnbf.robots.laser_scan",
    "LidarSafetyFilter": "hnbf.robots.lidar",
    "MultiRobotFilter": "hnbf.robots.multi_robot",
    "MultiRobotResult": "hnbf.robots.multi_robot",
    "BatchFilterResult": "hnbf.robots.batch",
    "ScanGeometry": "hnbf.robots.batch",
    "check_barrier": "hnbf.core.diagnostics",
    "BarrierCheck": "hnbf.core.diagnostics",
    "HigherOrderBarrier": "hnbf.core.higher_order",
}
_LAZY_MODULES = {
    "backends",
    "check_barrier",
    "class_k",
    "diagnostics",
    "systems",
    "verify",
    "sim",
    "synthesis",
    "switching",
    "hybrid",
    "collision",
    "unicycle",
    "laser_scan",
    "lidar",
    "higher_order",
    "scan_velocity",
}

if TYPE_CHECKING:
    from hnbf import backends
    from hnbf.core import class_k, diagnostics, systems, verify
    from hnbf.core.diagnostics import BarrierCheck, check_barrier
    from hnbf.core.higher_order import HigherOrderBarrier
    from hnbf.core.hybrid import HybridBarrier, Jump
    from hnbf.core.switching import SwitchingSequence
    from hnbf.core.synthesis import FilterResult, SafetyFilter
    from hnbf.robots.batch import BatchFilterResult, ScanGeometry
    from hnbf.robots.collision import CollisionAvoidance
    from hnbf.robots.laser_scan import LaserScan
    from hnbf.robots.lidar import LidarSafetyFilter
    from hnbf.robots.multi_robot import MultiRobotFilter, MultiRobotResult
    from hnbf.robots.unicycle import NearIdentityDiffeomorphism


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    if name in _LAZY_MODULES:
        return importlib.import_module(f"hnbf.{name}")
    raise AttributeError(f"module 'hnbf' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY, *_LAZY_MODULES])


__all__ = [
    "ActiveSet",
    "AllOf",
    "AnyOf",
    "BackendNotFound",
    "Barrier",
    "BarrierCheck",
    "BarrierDerivativeError",
    "BatchFilterResult",
    "CollisionAvoidance",
    "CompilationWarning",
    "DimensionError",
    "DiskBarrier",
    "FilterResult",
    "HNBFError",
    "HNBFWarning",
    "HalfSpaceBarrier",
    "HigherOrderBarrier",
    "HybridBarrier",
    "InfeasibleError",
    "InvalidParameterError",
    "Jump",
    "JumpWarning",
    "LaserScan",
    "LidarSafetyFilter",
    "MovingDiskBarrier",
    "MovingPointSetBarrier",
    "MultiRobotFilter",
    "MultiRobotResult",
    "NearIdentityDiffeomorphism",
    "Not",
    "OccupancyGridBarrier",
    "PairwiseSeparationBarrier",
    "PointSetBarrier",
    "SafetyFilter",
    "ScanGeometry",
    "ScanIntegrityError",
    "ScenarioError",
    "SensorError",
    "SensorWarning",
    "SmoothBarrier",
    "SolverError",
    "SwitchingError",
    "SwitchingSequence",
    "VectorizedBarrier",
    "all_of",
    "any_of",
    "backends",
    "check_barrier",
    "class_k",
    "diagnostics",
    "systems",
    "verify",
]
