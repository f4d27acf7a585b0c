"""Submodules on first attribute access, for the layer packages (``hnbf.core.verify`` after a
plain ``import hnbf``, as ``hnbf.verify`` always was); nothing is imported before that."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType


def submodule_getattr(package: str) -> Callable[[str], ModuleType]:
    """The module ``__getattr__`` (PEP 562) of ``package`` that imports ``package.<name>``."""

    def submodule(name: str) -> ModuleType:
        if name.startswith("__"):
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        try:
            return importlib.import_module(f"{package}.{name}")
        except ModuleNotFoundError as error:
            if error.name == f"{package}.{name}":
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
            raise

    return submodule
