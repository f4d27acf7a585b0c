"""The robot adapters: fast row builders for particular robots and sensors.

The near-identity diffeomorphism of a unicycle (:mod:`hnbf.robots.unicycle`), laser scans
(:mod:`hnbf.robots.laser_scan`, :mod:`hnbf.robots.scan_velocity`), the paper's Alg. 2
(:mod:`hnbf.robots.lidar`), batches of scans (:mod:`hnbf.robots.batch`), many robots
(:mod:`hnbf.robots.multi_robot`), Alg. 1 (:mod:`hnbf.robots.collision`) and the ROS node
(:mod:`hnbf.robots.ros`). Each front end builds its rows and hands a QP to the shared stages
of :mod:`hnbf.core.filtering`.

The import rule, one way only: ``hnbf.core`` imports nothing from ``hnbf.robots`` or
``hnbf.apps``; ``hnbf.robots`` imports ``hnbf.core`` (never ``hnbf.backends``: the pipeline
owns solving); ``hnbf.apps`` imports everything. ``hnbf.backends`` imports none of the
three. All may import the base modules ``hnbf.errors``, ``hnbf._typing`` and
``hnbf._validation`` (tests/test_layers.py).

The old flat paths (``hnbf.lidar``, ...) stay importable and are the same module objects
(:mod:`hnbf._aliases`, docs/architecture.md).
"""

from __future__ import annotations

from hnbf._lazy import submodule_getattr

__getattr__ = submodule_getattr(__name__)
