"""Fuzz targets for hnbf's input boundaries (issue 11, "Fuzzing").

Four targets, each a generator of one input from a byte or choice :class:`~.source.Source`
and a check of what hnbf did with it (:mod:`.targets`):

* ``laser_scan``: :class:`hnbf.LaserScan` and :meth:`hnbf.LaserScan.from_message`;
* ``scenario``: :func:`hnbf.apps.sim.load_scenario` on mutated copies of ``examples/scenarios``;
* ``lidar``: :meth:`hnbf.LidarSafetyFilter.filter`, ``update_scan`` and ``filter_at``;
* ``safety_filter``: :meth:`hnbf.SafetyFilter.filter` over barrier trees and systems.

A finding is an exception outside :class:`hnbf.HNBFError`, a non-finite command, a status
outside :data:`hnbf.core.filtering.result.Status`, or an input that runs past the time limit.

Engines: atheris (coverage-guided, ``make fuzz``, the optional ``fuzz`` extra), hypothesis
(the bounded pass of the test suite, ``tests/fuzz/test_fuzz.py``) and a plain random
engine (a fallback where atheris does not install). Run ``python -m tests.fuzz --help``.
"""
