"""The old, flat module paths of hnbf, kept indefinitely and without a warning.

Before the layers (docs/architecture.md), every module sat in ``hnbf/`` itself:
``hnbf.lidar``, ``hnbf.sim.world``, ``hnbf.barriers.plan``, ``hnbf.campaign_spec``... Those
names are public and stay valid for good: a finder at the front of :data:`sys.meta_path`
maps each old name (and every submodule of an old package) to its new module and hands back
that very object, so ``import hnbf.lidar``, ``from hnbf.sim.world import World``,
``python -m hnbf.ros.ros2`` and ``hnbf.lidar is hnbf.robots.lidar`` all work, and nothing is
imported twice. No deprecation warning is given. New code should use the new paths
(type checkers only know those).

The table is written by the relayering script and is never rewritten by it.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Sequence
from types import CodeType, ModuleType

#: Old module name -> new module name. A package's submodules follow it
#: (``hnbf.sim.world`` -> ``hnbf.apps.sim.world``).
ALIASES: dict[str, str] = {
    "hnbf.barriers": "hnbf.core.barriers",
    "hnbf.batch": "hnbf.robots.batch",
    "hnbf.campaign": "hnbf.apps.campaign",
    "hnbf.campaign_engine": "hnbf.apps.campaign.engine",
    "hnbf.campaign_report": "hnbf.apps.campaign.report",
    "hnbf.campaign_spec": "hnbf.apps.campaign.spec",
    "hnbf.class_k": "hnbf.core.class_k",
    "hnbf.cli": "hnbf.apps.cli",
    "hnbf.collision": "hnbf.robots.collision",
    "hnbf.diagnostics": "hnbf.core.diagnostics",
    "hnbf.filtering": "hnbf.core.filtering",
    "hnbf.higher_order": "hnbf.core.higher_order",
    "hnbf.hybrid": "hnbf.core.hybrid",
    "hnbf.laser_scan": "hnbf.robots.laser_scan",
    "hnbf.lidar": "hnbf.robots.lidar",
    "hnbf.multi_robot": "hnbf.robots.multi_robot",
    "hnbf.plotting": "hnbf.apps.plotting",
    "hnbf.replay": "hnbf.apps.replay",
    "hnbf.ros": "hnbf.robots.ros",
    "hnbf.scan_velocity": "hnbf.robots.scan_velocity",
    "hnbf.sim": "hnbf.apps.sim",
    "hnbf.switching": "hnbf.core.switching",
    "hnbf.synthesis": "hnbf.core.synthesis",
    "hnbf.systems": "hnbf.core.systems",
    "hnbf.unicycle": "hnbf.robots.unicycle",
    "hnbf.verify": "hnbf.core.verify",
}

#: The old names that are packages (their submodules are aliased by prefix).
PACKAGES: frozenset[str] = frozenset(
    {
        "hnbf.barriers",
        "hnbf.campaign",
        "hnbf.filtering",
        "hnbf.ros",
        "hnbf.sim",
    }
)


def resolve(name: str) -> str | None:
    """The new module name of an old one, or None when ``name`` is not an old name."""
    new = ALIASES.get(name)
    if new is not None:
        return new
    head = name.rpartition(".")[0]
    while head:
        if head in PACKAGES:
            return f"{ALIASES[head]}.{name[len(head) + 1 :]}"
        head = head.rpartition(".")[0]
    return None


class _AliasLoader(importlib.abc.Loader):
    """Loads an old name as the module object of its new name."""

    def __init__(self, target: str) -> None:
        self.target = target
        self._spec: importlib.machinery.ModuleSpec | None = None

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        module = importlib.import_module(self.target)
        self._spec = module.__spec__
        return module

    def exec_module(self, module: ModuleType) -> None:
        # The import system set the old spec on the shared module: give it back its own.
        if self._spec is not None:
            module.__spec__ = self._spec

    def get_code(self, fullname: str) -> CodeType | None:
        """The new module's code, for ``python -m <old name>`` (runpy)."""
        spec = importlib.util.find_spec(self.target)
        get_code = getattr(spec.loader, "get_code", None) if spec is not None else None
        if get_code is None:
            raise ImportError(f"no code object for {self.target}", name=fullname)
        code: CodeType | None = get_code(self.target)
        return code


class AliasFinder(importlib.abc.MetaPathFinder):
    """Finds every old module name of hnbf (:data:`ALIASES`) as its new module."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        new = resolve(fullname)
        if new is None:
            return None
        real = importlib.util.find_spec(new)
        if real is None:
            return None
        spec = importlib.machinery.ModuleSpec(
            fullname,
            _AliasLoader(new),
            origin=real.origin,
            is_package=real.submodule_search_locations is not None,
        )
        return spec


def install() -> None:
    """Put the finder first on :data:`sys.meta_path` (once)."""
    if not any(isinstance(finder, AliasFinder) for finder in sys.meta_path):
        sys.meta_path.insert(0, AliasFinder())


install()

# The layer packages are attributes of `hnbf` at once (each is a docstring and a lazy
# __getattr__: importing them imports nothing else).
import hnbf.apps  # noqa: E402
import hnbf.core  # noqa: E402
import hnbf.robots  # noqa: E402, F401
