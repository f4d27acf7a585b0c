"""The parts of the fleet filter, :class:`hnbf.MultiRobotFilter` (its front end is
:mod:`hnbf.robots.multi_robot`), one concept a module:

* :mod:`~hnbf.robots.fleet.scene`: one call's geometry and kept rows, the array types;
* :mod:`~hnbf.robots.fleet.result`: :class:`~hnbf.MultiRobotResult` and the status codes;
* :mod:`~hnbf.robots.fleet.obstacles`: each robot's obstacle rows (points, scans, the unseen
  bound, the points' velocities);
* :mod:`~hnbf.robots.fleet.pairs`: the pair rows, the composites and the almost-active pairs;
* :mod:`~hnbf.robots.fleet.singles`: each robot's own QP, the decentralized halves;
* :mod:`~hnbf.robots.fleet.groups`: the centralized QP by its blocks, or whole;
* :mod:`~hnbf.robots.fleet.robust`: the rows at the control rate (sampled rows, message age,
  non-cooperative robots, per-robot bounds).

Each module's functions are :class:`~hnbf.MultiRobotFilter`'s methods (bound in its class
body), so they read and call the filter as ``self``.
"""
