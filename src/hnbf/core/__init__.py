"""The core theory: the paper's objects and the one filter pipeline.

Barriers and their Boolean algebra (:mod:`hnbf.core.barriers`: leaves, ∧/∨/¬, maps, the
almost-active set, the compiled row plan), systems ẋ = f(x) + g(x)u
(:mod:`hnbf.core.systems`), class-K functions (:mod:`hnbf.core.class_k`), switching
sequences (:mod:`hnbf.core.switching`), hybrid barriers (:mod:`hnbf.core.hybrid`),
hybrid forward invariance (:mod:`hnbf.core.verify`), derivative checks
(:mod:`hnbf.core.diagnostics`), higher-order barriers (:mod:`hnbf.core.higher_order`), the
filter pipeline (:mod:`hnbf.core.filtering`: QP, solve, policy, relaxation, result) and its
generic front end :class:`~hnbf.SafetyFilter` (:mod:`hnbf.core.synthesis`).

The import rule, one way only: ``hnbf.core`` imports nothing from ``hnbf.robots`` or
``hnbf.apps``; ``hnbf.robots`` imports ``hnbf.core`` and ``hnbf.backends``; ``hnbf.apps``
imports everything. ``hnbf.backends`` imports none of the three. All may import the base
modules ``hnbf.errors``, ``hnbf._typing`` and ``hnbf._validation`` (tests/test_layers.py).

The old flat paths (``hnbf.barriers``, ...) stay importable and are the same module objects
(:mod:`hnbf._aliases`, docs/architecture.md).
"""

from __future__ import annotations

from hnbf._lazy import submodule_getattr

__getattr__ = submodule_getattr(__name__)
