"""The import rule of the layers (docs/architecture.md), checked on the source."""

from __future__ import annotations

import ast
from pathlib import Path

import hnbf

SRC = Path(hnbf.__file__).resolve().parent
#: layer -> the layers (besides the base modules) it may import.
ALLOWED = {
    "core": {"core", "backends"},
    "backends": {"backends"},
    # A front end builds rows and hands its QPs to hnbf.core.filtering (the pipeline owns
    # solving, the planar stage and the compiled kernels included): no robot imports a backend.
    "robots": {"core", "robots"},
    "apps": {"core", "backends", "robots", "apps"},
    # Adapters to other frameworks (Gymnasium): above everything, imported by no layer.
    "integrations": {"core", "backends", "robots", "apps", "integrations"},
}
#: Known exceptions (importer module, imported module), each to be removed, not added to.
KNOWN: set[tuple[str, str]] = set()


def _imports() -> set[tuple[str, str, str]]:
    """(layer, importer module, imported module) of every absolute import under the layers."""
    found = set()
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC)
        if len(rel.parts) < 2 or rel.parts[0] not in ALLOWED:
            continue
        importer = ".".join(("hnbf", *rel.with_suffix("").parts)).removesuffix(".__init__")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                # ``from hnbf import backends`` imports hnbf.backends as much as ``import`` does.
                names = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
            else:
                continue
            found.update((rel.parts[0], importer, name) for name in names)
    return found


def _violations() -> set[tuple[str, str]]:
    found = set()
    for layer, importer, name in _imports():
        parts = name.split(".")
        inside = len(parts) > 1 and parts[0] == "hnbf" and parts[1] in ALLOWED
        if inside and parts[1] not in ALLOWED[layer]:
            found.add((importer, name))
    return found


def test_each_layer_imports_only_the_layers_it_may() -> None:
    assert _violations() <= KNOWN, sorted(_violations() - KNOWN)


def test_the_simulator_knows_no_figure() -> None:
    # apps/sim produces results; apps/plotting draws them (Trace.from_multi, scanned_trace).
    found = set()
    for path in sorted((SRC / "apps" / "sim").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module == "hnbf.apps.plotting":
                found.add(path.name)
            if isinstance(node, ast.Import) and any(
                alias.name == "hnbf.apps.plotting" for alias in node.names
            ):
                found.add(path.name)
    assert not found, sorted(found)
