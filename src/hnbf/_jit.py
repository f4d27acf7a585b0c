"""Optional compiled kernels: numba, when installed (the ``fast`` extra).

A kernel is written once, as plain Python on NumPy arrays and floats in the subset numba
compiles, and :func:`compile_kernel` turns it into machine code on first use (numba's
on-disk cache keeps the result between processes). Without numba, or with the environment
variable ``HNBF_JIT=0``, :func:`compile_kernel` returns None and the caller keeps its NumPy
path, which gives the same answers; so it does when numba fails to compile (a
:class:`~hnbf.errors.CompilationWarning` says so once). numba is imported only here, and
only when a kernel is first asked for, so ``import hnbf`` stays light.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import logging
import os
import warnings
from collections.abc import Callable
from typing import Any

from hnbf.errors import CompilationWarning

logger = logging.getLogger(__name__)

__all__ = ["LazyEntry", "compile_kernel", "enabled", "entry_point"]

DISABLE_VARIABLE = "HNBF_JIT"
"""Set it to ``0`` to keep every filter on its NumPy path (for comparison or debugging)."""


@functools.cache
def _numba_installed() -> bool:
    return importlib.util.find_spec("numba") is not None


_broken: list[str] = []  # why compiling failed in this process (then every kernel is off)


def enabled() -> bool:
    """Whether compiled kernels are used: numba is installed, ``HNBF_JIT`` is not ``0``,
    and no kernel failed to compile in this process."""
    return os.environ.get(DISABLE_VARIABLE, "1") != "0" and not _broken and _numba_installed()


@functools.cache
def _compiled(
    kernel: Callable[..., Any], signature: str | tuple[str, ...] | None, inline: bool
) -> Callable[..., Any]:
    import numba

    logger.debug("compiling %s.%s with numba", kernel.__module__, kernel.__qualname__)
    # error_model="numpy": IEEE results (inf, NaN) instead of Python's ZeroDivisionError, as in
    # the NumPy code the kernel replaces; no fastmath, so every float operation rounds as there.
    options: dict[str, Any] = {"cache": True, "nogil": True, "error_model": "numpy"}
    if inline:
        options["inline"] = "always"
    compiled: Callable[..., Any] = (
        numba.njit(**options)(kernel)
        if signature is None
        else numba.njit(list(signature) if isinstance(signature, tuple) else signature, **options)(
            kernel
        )
    )
    return compiled


def compile_kernel(
    kernel: Callable[..., Any],
    signature: str | tuple[str, ...] | None = None,
    *,
    inline: bool = False,
) -> Callable[..., Any] | None:
    """``kernel`` compiled for ``signature`` (numba's type string, or a tuple of them: one
    machine-code version each), or None without numba.

    With a signature it is compiled here, once per process (seconds, or a fraction of a
    second from numba's cache); without one, for the types of its first call (a
    helper that compiled kernels call is compiled with them). Later calls return the same
    dispatcher. ``inline``: a helper whose body numba puts into each compiled caller (for a
    small one called in a kernel's innermost loop, where a call's cost shows).
    """
    if not enabled():
        return None
    try:
        return _compiled(kernel, signature, inline)
    except Exception as error:  # a broken numba install: the NumPy paths give the same answers
        _broken.append(f"{type(error).__name__}: {error}")
        warnings.warn(
            f"hnbf: numba could not compile {kernel.__module__}.{kernel.__qualname__} "
            f"({_broken[-1]}); every filter keeps its NumPy path for this process (the same "
            f"answers, slower). Reinstall numba (pip install 'hnbf[fast]') or set "
            f"{DISABLE_VARIABLE}=0 to silence this",
            CompilationWarning,
            stacklevel=2,
        )
        return None


def entry_point(kernel: Callable[..., Any]) -> Callable[..., Any]:
    """The machine code of a kernel compiled for one signature, called without numba's
    dispatch (which types every argument: about 1 µs for twenty), or ``kernel`` itself when
    numba does not expose it.

    Only for a caller that passes exactly the types of that signature, arrays of its dtype,
    dimension and layout: the entry point converts the arguments as the signature says and
    checks nothing more.
    """
    overloads = getattr(kernel, "overloads", None)
    if not overloads or len(overloads) != 1:
        return kernel
    (compiled,) = overloads.values()
    found = getattr(compiled, "entry_point", None)
    return found if callable(found) else kernel


class LazyEntry:
    """The entry point (:func:`entry_point`) of the kernel that ``module.name()`` compiles
    (a ``compiled_*`` function of a ``*_jit`` module), resolved at the first call: the module,
    which needs numba, is imported only then. None without numba (:func:`enabled`) or when
    the function gives None.

    Set :attr:`kernel` to None to keep the NumPy path (tests compare both); the next call
    returns it.
    """

    __slots__ = ("_module", "_name", "kernel")

    def __init__(self, module: str, name: str) -> None:
        self._module, self._name = module, name
        self.kernel: Callable[..., Any] | object | None = _UNRESOLVED

    def __call__(self) -> Callable[..., Any] | None:
        kernel = self.kernel
        if kernel is _UNRESOLVED:
            compiled = (
                getattr(importlib.import_module(self._module), self._name)() if enabled() else None
            )
            kernel = self.kernel = None if compiled is None else entry_point(compiled)
        return kernel  # type: ignore[return-value]


_UNRESOLVED = object()
