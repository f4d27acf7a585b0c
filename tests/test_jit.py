"""hnbf._jit.LazyEntry: a compiled kernel resolved once, at its first call."""

from __future__ import annotations

from typing import Any

from hnbf import _jit


def test_lazy_entry_loads_once_and_can_be_switched_off() -> None:
    calls: list[int] = []

    def load() -> Any:
        calls.append(1)
        return _jit.compile_kernel(lambda x: x + 1.0, "float64(float64)")

    lazy = _jit.LazyEntry(load)
    assert not calls  # nothing is compiled before the first call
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


def test_lazy_entry_of_a_load_without_a_kernel_is_none() -> None:
    assert _jit.LazyEntry(lambda: None)() is None
