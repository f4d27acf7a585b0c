"""The applications: the simulator, campaigns, figures and the ``hnbf`` command.

The simulator and its scenarios (:mod:`hnbf.apps.sim`), falsification campaigns
(:mod:`hnbf.apps.campaign`: ``spec``, ``engine``, ``report``), figures
(:mod:`hnbf.apps.plotting`), bag replay (:mod:`hnbf.apps.replay`) and the command line
(:mod:`hnbf.apps.cli`).

The import rule, one way only: ``hnbf.core`` imports nothing from ``hnbf.robots`` or
``hnbf.apps``; ``hnbf.robots`` imports ``hnbf.core`` and ``hnbf.backends``; ``hnbf.apps``
imports everything. ``hnbf.backends`` imports none of the three. All may import the base
modules ``hnbf.errors``, ``hnbf._typing`` and ``hnbf._validation`` (tests/test_layers.py).

The old flat paths (``hnbf.sim``, ...) stay importable and are the same module objects
(:mod:`hnbf._aliases`, docs/architecture.md).
"""

from __future__ import annotations

from hnbf._lazy import submodule_getattr

__getattr__ = submodule_getattr(__name__)
