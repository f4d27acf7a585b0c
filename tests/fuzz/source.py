"""Where the fuzz inputs come from: one small interface over three engines.

A target draws every choice it makes from a :class:`Source`, so the same generator runs
under atheris (the bytes of libFuzzer, coverage-guided), hypothesis (shrinking, a fixed
seed in the test suite) and :mod:`random` (a fallback). :func:`py` writes any generated
value back as Python source, so a finding prints as a reproducer that can be pasted into a
regression test.
"""

from __future__ import annotations

import math
import random
import struct
from collections.abc import Sequence
from types import SimpleNamespace
from typing import Any, Protocol, TypeVar

import numpy as np

T = TypeVar("T")


class Source(Protocol):
    """The primitive choices of a generator."""

    def integer(self, low: int, high: int) -> int:
        """An integer in [low, high]."""
        ...

    def boolean(self) -> bool:
        """True or False."""
        ...

    def raw_float(self) -> float:
        """Any double, NaN and ±inf included."""
        ...

    def text(self, max_length: int) -> str:
        """A string of at most ``max_length`` characters."""
        ...

    def raw_bytes(self, max_length: int) -> bytes:
        """Bytes, at most ``max_length`` of them."""
        ...


def pick(source: Source, options: Sequence[T]) -> T:
    """One of ``options``."""
    return options[source.integer(0, len(options) - 1)]


class AtherisSource:
    """A :class:`Source` over ``atheris.FuzzedDataProvider`` (libFuzzer's bytes)."""

    def __init__(self, provider: Any) -> None:
        self._provider = provider

    def integer(self, low: int, high: int) -> int:
        return int(self._provider.ConsumeIntInRange(low, high))

    def boolean(self) -> bool:
        return bool(self._provider.ConsumeBool())

    def raw_float(self) -> float:
        return float(self._provider.ConsumeFloat())

    def text(self, max_length: int) -> str:
        return str(self._provider.ConsumeUnicodeNoSurrogates(self.integer(0, max_length)))

    def raw_bytes(self, max_length: int) -> bytes:
        return bytes(self._provider.ConsumeBytes(self.integer(0, max_length)))


class HypothesisSource:
    """A :class:`Source` over hypothesis' ``st.data()`` (so hypothesis can shrink)."""

    def __init__(self, data: Any) -> None:
        from hypothesis import strategies as st

        self._data = data
        self._st = st

    def integer(self, low: int, high: int) -> int:
        return int(self._data.draw(self._st.integers(low, high)))

    def boolean(self) -> bool:
        return bool(self._data.draw(self._st.booleans()))

    def raw_float(self) -> float:
        return float(self._data.draw(self._st.floats(allow_nan=True, allow_infinity=True)))

    def text(self, max_length: int) -> str:
        return str(self._data.draw(self._st.text(max_size=max_length)))

    def raw_bytes(self, max_length: int) -> bytes:
        return bytes(self._data.draw(self._st.binary(max_size=max_length)))


class RandomSource:
    """A :class:`Source` over :class:`random.Random` (the fallback engine)."""

    def __init__(self, rng: random.Random) -> None:
        self._rng = rng

    def integer(self, low: int, high: int) -> int:
        return self._rng.randint(low, high)

    def boolean(self) -> bool:
        return self._rng.random() < 0.5

    def raw_float(self) -> float:
        value: float = struct.unpack("<d", self._rng.getrandbits(64).to_bytes(8, "little"))[0]
        return value

    def text(self, max_length: int) -> str:
        length = self._rng.randint(0, max_length)
        alphabet = "abcxyz_-=.,[]{}\"'#\n \t0123456789+-einfa\u00e9\u03b8\U0001f600\x00"
        return "".join(self._rng.choice(alphabet) for _ in range(length))

    def raw_bytes(self, max_length: int) -> bytes:
        return self._rng.randbytes(self._rng.randint(0, max_length))


def often(source: Source, n: int) -> bool:
    """True with probability n / (n + 1) under uniform draws, and for the smallest draw (0),
    which atheris gives for exhausted bytes and hypothesis prefers: the ordinary branch."""
    return source.integer(0, n) != n


def rare(source: Source, n: int) -> bool:
    """The complement of :func:`often`: True with probability 1 / (n + 1)."""
    return source.integer(0, n) == n


# ----------------------------------------------------------------------- values
SPECIAL_FLOATS: tuple[float, ...] = (
    0.0,
    -0.0,
    1.0,
    -1.0,
    0.5,
    math.nan,
    math.inf,
    -math.inf,
    1e150,
    -1e150,
    1e300,
    -1e300,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    5e-324,
    -5e-324,
    1e-300,
    2.2250738585072014e-308,
    float(np.finfo(np.float32).max),
    float(np.finfo(np.float32).tiny),
    1e-12,
    math.pi,
    -math.pi,
    2.0 * math.pi,
)
"""Values that break arithmetic: zeros, NaN, ±inf, overflow and underflow limits."""


def real(source: Source, *, finite: bool = False) -> float:
    """A float: mostly ordinary, often a special value, sometimes any bit pattern."""
    kind = source.integer(0, 9)
    if kind <= 3:
        value = source.integer(-2000, 2000) / 100.0
    elif kind <= 5:
        value = source.integer(0, 10_000) / 1000.0
    elif kind <= 8:
        value = pick(source, SPECIAL_FLOATS)
    else:
        value = source.raw_float()
    if finite and not math.isfinite(value):
        return 1.0
    return value


def moderate(source: Source, low: float, high: float) -> float:
    """A float in [low, high] on a grid of 1001 points."""
    return low + (high - low) * source.integer(0, 1000) / 1000.0


def scalar(source: Source) -> Any:
    """A scalar parameter of any type a caller might pass: numbers and wrong types."""
    kind = source.integer(0, 15)
    if kind <= 8:
        return real(source)
    if kind == 9:
        return source.integer(-(2**70), 2**70) * pick(source, (1, 10**300))
    if kind == 10:
        return np.float32(real(source))
    if kind == 11:
        return source.boolean()
    if kind == 12:
        return pick(source, (None, "1.0", b"1", [1.0], (), complex(1.0, 0.0), {"a": 1}))
    if kind == 13:
        return np.int64(source.integer(-(2**63), 2**63 - 1))
    if kind == 14:
        return np.array(real(source))
    return source.integer(-5, 5)


def reals(source: Source, count: int, *, finite: bool = False) -> list[float]:
    """``count`` floats from :func:`real`."""
    return [real(source, finite=finite) for _ in range(count)]


# ----------------------------------------------------------------------- source
def py(value: Any) -> str:
    """``value`` as Python source (``math``, ``np`` and ``SimpleNamespace`` imported).

    >>> py([1.0, math.nan, -math.inf])
    '[1.0, math.nan, -math.inf]'
    >>> py(np.array([1.5], dtype=np.float32))
    'np.array([1.5], dtype=np.float32)'
    """
    if isinstance(value, bool) or value is None:
        return repr(value)
    if type(value) is float:
        if math.isnan(value):
            return "math.nan"
        if math.isinf(value):
            return "math.inf" if value > 0 else "-math.inf"
        return repr(value)
    if isinstance(value, np.ndarray):
        if value.ndim == 0:
            return f"np.array({py(value.item())}, dtype=np.{value.dtype})"
        return f"np.array({py(value.tolist())}, dtype=np.{value.dtype})"
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return f"np.{type(value).__name__}({py(value.item())})"
    if isinstance(value, list):
        return "[" + ", ".join(py(item) for item in value) + "]"
    if isinstance(value, tuple):
        inner = ", ".join(py(item) for item in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{py(k)}: {py(v)}" for k, v in value.items()) + "}"
    if isinstance(value, SimpleNamespace):
        inner = ", ".join(f"{k}={py(v)}" for k, v in vars(value).items())
        return f"SimpleNamespace({inner})"
    if isinstance(value, complex):
        return f"complex({py(value.real)}, {py(value.imag)})"
    return repr(value)


def call(name: str, *args: Any, **kwargs: Any) -> str:
    """``name(args..., key=value...)`` as Python source."""
    parts = [py(arg) for arg in args] + [f"{key}={py(value)}" for key, value in kwargs.items()]
    return f"{name}({', '.join(parts)})"
