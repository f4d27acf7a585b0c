"""The ``"dense"`` backend: hnbf's native exact Goldfarb–Idnani solver (numpy only).

The backend module the registry loads for ``backend="dense"``, like the other ``*_``
modules: it provides :data:`NAME`, :data:`SETTINGS` and :func:`solve` (a
``qpsolvers.Problem`` in, a ``qpsolvers.Solution`` out). The solver itself lives in the
package :mod:`hnbf.backends.dense` (the public API in :mod:`hnbf.backends.dense.api`, one
kernel module each for ``m = 1``, ``2``, ``3`` and the general case); this module
re-exports its public names, so ``from hnbf.backends.dense_ import DenseQP`` keeps working.
New code can import them from :mod:`hnbf.backends` or :mod:`hnbf.backends.dense`.
"""

from __future__ import annotations

from hnbf.backends.dense import (
    DEPENDENCE_EPS,
    FEASIBILITY_EPS,
    NAME,
    SETTINGS,
    DenseQP,
    DenseResult,
    solve,
    solve_dense,
)

__all__ = [
    "DEPENDENCE_EPS",
    "FEASIBILITY_EPS",
    "NAME",
    "SETTINGS",
    "DenseQP",
    "DenseResult",
    "solve",
    "solve_dense",
]
