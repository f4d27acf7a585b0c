"""hnbf._jit.LazyEntry: a compiled kernel resolved once, at its first call."""

from __future__ import annotations

import sys
import types
from typing import Any

import pytest

from hnbf import _jit


@pytest.fixture
def kernels(monkeypatch: pytest.MonkeyPatch) -> tuple[str, list[int]]:
    """A module of two ``compiled_*`` functions (one counts its calls), importable by name."""
    calls: list[int] = []
    module = types.ModuleType("lazy_kernels_for_tests")

    def compiled_add() -> Any:
        calls.append(1)
        return _jit.compile_kernel(lambda x: x + 1.0, "float64(float64)")

    module.compiled_add = compiled_add  # type: ignore[attr-defined]
    module.compiled_none = lambda: None  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    return module.__name__, calls


def test_lazy_entry_loads_once_and_can_be_switched_off(kernels: tuple[str, list[int]]) -> None:
    name, calls = kernels
    lazy = _jit.LazyEntry(name, "compiled_add")
    assert not calls  # nothing is imported or compiled before the first call
    first = lazy()
    assert lazy() is first
    if _jit.enabled():
        assert calls == [1]
        assert first is not None
        assert first(1.5) == 2.5
    else:
        assert calls == []
        assert first is None
    lazy.kernel = None  # the NumPy path from now on
    assert lazy() is None
    assert len(calls) <= 1


def test_lazy_entry_of_a_function_without_a_kernel_is_none(
    kernels: tuple[str, list[int]],
) -> None:
    assert _jit.LazyEntry(kernels[0], "compiled_none")() is None
