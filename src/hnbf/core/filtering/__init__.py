"""The filter pipeline that every safety filter of hnbf shares.

One call of a filter runs these stages, each owned by one module:

1. **rows**: the almost-active rows a_iᵀu ≥ b_i, with a_i = g(x)ᵀ∇h_i and
   b_i = −α(·) − ∇h_iᵀf(x) − ∂h_i/∂t. Each front end has its own row builder:
   :meth:`hnbf.SafetyFilter.rows` walks a barrier tree, :class:`hnbf.LidarSafetyFilter`
   forms the rows of Alg. 2 straight from a scan.
2. **QP** (:mod:`hnbf.core.filtering.qp`): :class:`SafetyQP`, QP (11)/(14) in qpsolvers' form,
   its residual and the one acceptance test of a returned command.
3. **solve** (:mod:`hnbf.core.filtering.solve`): the backend, with the exact dense kernels
   called on the raw arrays; :mod:`hnbf.core.filtering.planar` is the planar stage, two-input
   rows in the closed-form method's form (the LIDAR filter's), solved and concluded in one call.
4. **policy** (:mod:`hnbf.core.filtering.policy`): what an infeasible QP becomes (the exact
   arbiter, the relaxation of :mod:`hnbf.core.filtering.relaxation`, or
   :class:`~hnbf.InfeasibleError`) and the fail-safe stop of a blind or stale sensor.
5. **result** (:mod:`hnbf.core.filtering.result`): :class:`FilterResult` and its statuses.
"""

from __future__ import annotations

from hnbf.core.filtering.policy import InfeasiblePolicy, check_policy, fail_safe, infeasible
from hnbf.core.filtering.qp import SafetyQP
from hnbf.core.filtering.relaxation import (
    FEASIBILITY_TOLERANCE,
    RELAXATION_BACKEND,
    RELAXATION_REGULARIZATION,
    RELAXATION_STAGE_TWO_BACKEND,
    RelaxedSolution,
    solve_relaxed,
)
from hnbf.core.filtering.result import FilterResult, Status

__all__ = [
    "FEASIBILITY_TOLERANCE",
    "RELAXATION_BACKEND",
    "RELAXATION_REGULARIZATION",
    "RELAXATION_STAGE_TWO_BACKEND",
    "FilterResult",
    "InfeasiblePolicy",
    "RelaxedSolution",
    "SafetyQP",
    "Status",
    "check_policy",
    "fail_safe",
    "infeasible",
    "solve_relaxed",
]
