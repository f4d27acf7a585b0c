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

import importlib
from types import ModuleType


def __getattr__(name: str) -> ModuleType:
    # A submodule on first attribute access, as `hnbf.<module>` always was (`import hnbf`
    # then `hnbf.core.verify`); nothing is imported before that.
    if name.startswith("__"):
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as error:
        if error.name == f"{__name__}.{name}":
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
        raise
