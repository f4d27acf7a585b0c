"""QP safety-filter synthesis for control-affine systems (Alg. 1, QP (11), [12, Thm. 3]).

Given ẋ = f(x) + g(x)u, a composed barrier h, a nominal input u_nom and a class-K α, the
filter solves

    u* = argmin_u ‖G(u − u_nom)‖²
    s.t. ∇h_i(x, t)ᵀ (f(x) + g(x)u) + ∂h_i/∂t(x, t) ≥ −α(·)   for every i ∈ I_ε(x, t),
         lb ≤ u ≤ ub,

with one row per almost-active smooth component (no convex hull is formed: [12, Thm. 3]
shows the component rows suffice). In qpsolvers' form ½uᵀPu + qᵀu, P = 2GᵀG and
q = −2GᵀG u_nom, and the rows read −a_iᵀu ≤ −b_i with a_i = g(x)ᵀ∇h_i.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Literal

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.backends._check import check_point
from hnbf.barriers import ActiveSet, Barrier
from hnbf.class_k import ClassKFunction, as_class_k
from hnbf.errors import DimensionError, InfeasibleError, InvalidParameterError, SolverError
from hnbf.systems import check_system, dynamics

if TYPE_CHECKING:
    from collections.abc import Callable

    from qpsolvers import Problem

    from hnbf.backends.dense_ import DenseQP
    from hnbf.systems import ControlAffineSystem

_LOGGER = logging.getLogger(__name__)

Status = Literal["optimal", "relaxed", "infeasible", "unconstrained"]
InfeasiblePolicy = Literal["raise", "relax", "brake"]
AlphaArgument = Literal["composite", "component"]

#: Margin added to the relaxed rows of stage 2 of the relaxation [units of h/s], so that
#: rounding in the stage-1 command cannot make stage 2 infeasible.
FEASIBILITY_TOLERANCE = 1e-9
#: Weight of the deviation term while the violation is minimised (stage 1 of the relaxation).
RELAXATION_REGULARIZATION = 1e-6
#: Backend of stage 1 of the relaxation, a QP in m + k variables (a core dependency).
RELAXATION_BACKEND = "clarabel"
#: Backend of stage 2 of the relaxation (exact); it is the ``backend`` of a relaxed result.
RELAXATION_STAGE_TWO_BACKEND = "dense"


@dataclass(frozen=True)
class FilterResult:
    """What the safety filter did at one call.

    Attributes:
        u: the command to apply, shape (m,); always finite.
        status: ``"optimal"`` (QP solved), ``"relaxed"`` (infeasible QP, a relaxed command was
            returned, see ``slack``), ``"infeasible"`` (carried by :class:`~hnbf.InfeasibleError`)
            or ``"unconstrained"`` (no almost-active rows, u = u_nom within the bounds).
        h: composite barrier value h(x, t).
        active: the almost-active set whose rows formed the QP.
        residual: largest violation of the barrier rows and bounds by ``u`` (0 when satisfied).
        slack: (k,) violation of each barrier row by ``u``; non-zero only when relaxed.
        backend: the QP backend that produced ``u``: ``"dense"`` for a relaxed result, whose
            last stage is always solved exactly (:func:`solve_relaxed`), and for a QP that
            the chosen backend called infeasible but the exact dense method solved.
        solve_time: time spent in the QP solver(s) alone [s], without the build.
        u_nominal: the nominal input that was filtered.
    """

    u: FloatArray
    status: Status
    h: float
    active: ActiveSet
    residual: float
    slack: FloatArray
    backend: str
    solve_time: float
    u_nominal: FloatArray = field(default_factory=lambda: np.zeros(0))

    @property
    def modified(self) -> bool:
        """Whether the filter changed the nominal input."""
        return bool(self.u_nominal.shape != self.u.shape or np.any(self.u != self.u_nominal))


@dataclass(frozen=True)
class RelaxedSolution:
    """Outcome of :func:`solve_relaxed`: the command, the row violations and the time [s]."""

    u: FloatArray
    slack: FloatArray
    solve_time: float


def weight_matrix(weight: ArrayLike | None, dim: int) -> FloatArray:
    """Validate the objective weight G of ‖G(u − u_nom)‖² (identity when None).

    G must be square and nonsingular, so that P = 2GᵀG is positive definite and the QP is
    strictly convex. A *symmetric* G must also be positive definite: a symmetric matrix with a
    negative eigenvalue is almost always a weight GᵀG passed by mistake.

    Raises:
        DimensionError: if G is not (m, m).
        InvalidParameterError: if G is non-finite, singular, or symmetric but not positive definite.
    """
    if weight is None:
        return np.eye(dim)
    matrix = as_matrix(weight, "weight", (dim, dim))
    singular = np.linalg.svd(matrix, compute_uv=False)
    if singular[-1] <= 1e-12 * max(1.0, singular[0]):
        raise InvalidParameterError(
            f"weight: got a singular matrix (singular values {singular}), expected a nonsingular G "
            "so that ‖G(u − u_nom)‖² is strictly convex"
        )
    if np.allclose(matrix, matrix.T) and np.linalg.eigvalsh(matrix)[0] <= 0.0:
        raise InvalidParameterError(
            f"weight: got a symmetric matrix with eigenvalues {np.linalg.eigvalsh(matrix)}, "
            "expected a positive-definite G"
        )
    return matrix


def input_bounds_arrays(
    input_bounds: tuple[ArrayLike, ArrayLike] | None, dim: int
) -> tuple[FloatArray | None, FloatArray | None]:
    """Validate (lower, upper) input bounds; ±inf entries mean unbounded.

    Raises:
        DimensionError: if a bound is not an m-vector.
        InvalidParameterError: if a bound is NaN or lower > upper.
    """
    if input_bounds is None:
        return None, None
    try:
        lower_raw, upper_raw = input_bounds
    except (TypeError, ValueError) as error:
        raise InvalidParameterError(
            f"input_bounds: got {input_bounds!r}, expected a pair (lower, upper) of arrays"
        ) from error
    bounds = []
    for name, raw in (("lower", lower_raw), ("upper", upper_raw)):
        array = np.asarray(raw, dtype=np.float64).reshape(-1)
        if array.shape == (1,) and dim > 1:
            array = np.full(dim, array[0])
        if array.shape != (dim,):
            raise DimensionError(f"input_bounds {name}: got shape {array.shape}, expected ({dim},)")
        if np.any(np.isnan(array)):
            raise InvalidParameterError(f"input_bounds {name}: got NaN in {array}")
        bounds.append(array)
    lower, upper = bounds
    if np.any(lower > upper):
        raise InvalidParameterError(
            f"input_bounds: got lower {lower} > upper {upper}, expected lower ≤ upper"
        )
    return lower, upper


def backend_name(backend: str) -> str:
    """The installed backend that ``backend`` names (``"auto"`` resolved), without importing it.

    Raises:
        BackendNotFound: if the name is unknown or the backend is not installed.
    """
    from hnbf.backends._registry import is_installed, not_found, resolve

    spec = resolve(backend)
    if not is_installed(spec):
        raise not_found(spec.name)
    return spec.name


def _problem(
    P: FloatArray,
    q: FloatArray,
    G: FloatArray | None,
    h: FloatArray | None,
    lb: FloatArray | None,
    ub: FloatArray | None,
) -> Problem:
    from qpsolvers import Problem

    return Problem(P, q, G, h, lb=lb, ub=ub)


def _violations(
    G: FloatArray | None,
    h: FloatArray | None,
    lower: FloatArray | None,
    upper: FloatArray | None,
    u: FloatArray,
) -> float:
    """The largest violation of G u ≤ h and lower ≤ u ≤ upper (0 when u satisfies all)."""
    worst = 0.0 if G is None or h is None else float((G @ u - h).max(initial=0.0))
    if lower is not None:
        worst = max(worst, float((lower - u).max(initial=0.0)))
    if upper is not None:
        worst = max(worst, float((u - upper).max(initial=0.0)))
    return worst


def _solve(problem: Problem, backend: str) -> tuple[FloatArray | None, float]:
    from hnbf import backends

    start = time.perf_counter()
    solution = backends.solve(problem, backend)
    elapsed = time.perf_counter() - start
    if not solution.found or solution.x is None:
        return None, elapsed
    return np.asarray(solution.x, dtype=np.float64), elapsed


def _bound_rows(
    lower: FloatArray | None, upper: FloatArray | None, m: int
) -> tuple[FloatArray, FloatArray]:
    """Finite input bounds as rows C u ≤ d (infinite entries dropped)."""
    rows, limits = [np.zeros((0, m))], [np.zeros(0)]
    for bound, sign in ((upper, 1.0), (lower, -1.0)):
        if bound is not None:
            finite = np.isfinite(bound)
            rows.append(sign * np.eye(m)[finite])
            limits.append(sign * bound[finite])
    return np.vstack(rows), np.concatenate(limits)


def solve_relaxed(problem: Problem, policy: InfeasiblePolicy) -> RelaxedSolution:
    """Least-violating command of an infeasible safety QP, lexicographically.

    Stage 1 finds the smallest row violation s* = argmin ‖s‖² over G u − s ≤ h, s ≥ 0 and the
    (hard) input bounds; ‖s‖² is strictly convex in s, so s* is unique. A small
    regularisation (:data:`RELAXATION_REGULARIZATION` times the secondary objective) makes the
    stage-1 QP strictly convex in u too. It has m + k variables, so it is solved by
    :data:`RELAXATION_BACKEND`, an interior-point method that scales to hundreds of rows; its
    answer is accurate to the solver's tolerance (about 1e-8). When it stalls (badly scaled
    rows), the exact dense method solves stage 1 instead. The stage-1 command is moved into
    the bounds before it sets the relaxation level. Stage 2 then minimises the
    secondary objective subject to G u ≤ h + s, where s is the violation of the stage-1
    command, so stage 2 is feasible by construction. Its feasible set is a thin sliver, which
    only an exact method handles reliably, so stage 2 always runs on the exact ``"dense"``
    backend (m variables, k rows: microseconds):

    * ``"relax"``: the deviation ‖G(u − u_nom)‖² (the problem's own objective);
    * ``"brake"``: the input norm ‖u‖² (the smallest command, for example stopping).

    Bounds are never relaxed: they are the platform's physical limits.

    Args:
        problem: the infeasible QP (rows in G, h; bounds in lb, ub).
        policy: ``"relax"`` or ``"brake"`` (``"raise"`` behaves like ``"relax"``).

    Returns:
        The command, its per-row violation max(0, G u − h) and the solver time [s].
    """
    P, q = np.asarray(problem.P, dtype=np.float64), np.asarray(problem.q, dtype=np.float64)
    if policy == "brake":
        P, q = 2.0 * np.eye(P.shape[0]), np.zeros(P.shape[0])
    G = np.asarray(problem.G, dtype=np.float64)
    h = np.asarray(problem.h, dtype=np.float64)
    k, m = G.shape
    C, d = _bound_rows(problem.lb, problem.ub, m)
    weight = RELAXATION_REGULARIZATION / max(1.0, float(np.abs(P).max()))
    stage_one = _problem(
        P=np.block([[weight * P, np.zeros((m, k))], [np.zeros((k, m)), 2.0 * np.eye(k)]]),
        q=np.concatenate([weight * q, np.zeros(k)]),
        G=np.block(
            [
                [G, -np.eye(k)],
                [np.zeros((k, m)), -np.eye(k)],
                [C, np.zeros((C.shape[0], k))],
            ]
        ),
        h=np.concatenate([h, np.zeros(k), d]),
        lb=None,
        ub=None,
    )
    z, first_time = _solve(stage_one, RELAXATION_BACKEND)
    if z is None:
        # The interior-point method can stall on badly scaled rows (obstacles appearing
        # inside d with a large γ); the exact active-set method always succeeds, slowly.
        z, fallback_time = _solve(stage_one, RELAXATION_STAGE_TWO_BACKEND)
        first_time += fallback_time
    if z is None:
        raise SolverError(
            "both the interior-point and the exact backend failed on the slack-relaxed QP, "
            "which is always feasible",
            backend=RELAXATION_STAGE_TWO_BACKEND,
            problem=stage_one,
        )
    # Stage 1 is solved to a tolerance: move its command into the bounds before it defines
    # the relaxation level, so that stage 2 is feasible by construction.
    anchor = z[:m]
    if problem.lb is not None:
        anchor = np.maximum(anchor, problem.lb)
    if problem.ub is not None:
        anchor = np.minimum(anchor, problem.ub)
    slack = np.maximum(G @ anchor - h, 0.0)
    stage_two = _problem(P, q, G, h + slack + FEASIBILITY_TOLERANCE, problem.lb, problem.ub)
    u, second_time = _solve(stage_two, RELAXATION_STAGE_TWO_BACKEND)
    if u is None:
        raise SolverError(
            f"backend {RELAXATION_STAGE_TWO_BACKEND!r} found no solution of the relaxed QP, "
            "although the stage-1 point satisfies it",
            backend=RELAXATION_STAGE_TWO_BACKEND,
            problem=stage_two,
        )
    return RelaxedSolution(
        u=u, slack=np.maximum(G @ u - h, 0.0), solve_time=first_time + second_time
    )


class SafetyFilter:
    """Minimally invasive QP safety filter, Alg. 1 / QP (11) for any control-affine system.

    Args:
        system: any object with ``f``, ``g``, ``state_dim`` and ``input_dim``.
        barrier: the composed (possibly hybrid) barrier h(x, t).
        alpha: extended class-K function α (or a positive γ for α(h) = γh). A barrier that
            prescribes its own α^k (a :class:`~hnbf.HybridBarrier` mode) overrides it.
        eps: almost-active margin ε ≥ 0 [units of h].
        weight: objective weight G (m, m); identity by default.
        input_bounds: (lower, upper) input limits, enforced as QP constraints (never clipped).
        backend: QP backend name, see :func:`hnbf.backends.available`; ``"auto"`` picks the
            fastest exact one for this filter: ``"dense"`` for one to three inputs (its
            closed-form and unrolled kernels on the raw arrays, no ``qpsolvers.Problem``), else
            :func:`hnbf.backends.auto_backend` (DAQP when installed). Measured end to end in
            ``benchmarks/bench_filter.py`` (``docs/benchmarks.md``).
        on_infeasible: ``"raise"`` (raise :class:`~hnbf.InfeasibleError`), ``"relax"``
            (least violation, then least deviation) or ``"brake"`` (least violation, then
            smallest input). See :func:`solve_relaxed`.
        alpha_argument: ``"composite"`` uses α(h) with the composite h in every row, as in
            Alg. 1; ``"component"`` uses α(h_i) in row i, as in (13)/(14).

    Both α arguments are valid for a min (∧) composition. Every almost-active row has h_i ≥ h,
    so α(h_i) ≥ α(h): the component rows are weaker than the composite ones, yet any component
    that becomes active (h_i = h) is in I_ε and satisfies ḣ_i ≥ −α(h_i) = −α(h), which is what
    the min needs (its Dini derivative is the min over the active components). Under a max
    (∨) or a negation, almost-active rows may have h_i < h and the component rows are the
    more conservative choice.
    """

    def __init__(
        self,
        system: ControlAffineSystem,
        barrier: Barrier,
        *,
        alpha: ClassKFunction | float,
        eps: float = 0.0,
        weight: ArrayLike | None = None,
        input_bounds: tuple[ArrayLike, ArrayLike] | None = None,
        backend: str = "auto",
        on_infeasible: InfeasiblePolicy = "raise",
        alpha_argument: AlphaArgument = "composite",
    ) -> None:
        self.system = check_system(system)
        if not isinstance(barrier, Barrier):
            raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
        if barrier.dim != self.system.state_dim:
            raise DimensionError(
                f"barrier: got state dimension {barrier.dim}, expected the system's "
                f"{self.system.state_dim}"
            )
        self.barrier = barrier
        self.alpha = as_class_k(alpha)
        self.eps = as_scalar(eps, "eps", nonnegative=True)
        m = self.system.input_dim
        self.weight = weight_matrix(weight, m)
        self._P = 2.0 * self.weight.T @ self.weight
        self.lower, self.upper = input_bounds_arrays(input_bounds, m)
        if on_infeasible not in ("raise", "relax", "brake"):
            raise InvalidParameterError(
                f"on_infeasible: got {on_infeasible!r}, expected 'raise', 'relax' or 'brake'"
            )
        self.on_infeasible: InfeasiblePolicy = on_infeasible
        if alpha_argument not in ("composite", "component"):
            raise InvalidParameterError(
                f"alpha_argument: got {alpha_argument!r}, expected 'composite' or 'component'"
            )
        self.alpha_argument: AlphaArgument = alpha_argument
        self.backend = "dense" if backend == "auto" and m <= 3 else backend_name(backend)
        self._dense: DenseQP | None = None
        if self.backend == "dense":
            from hnbf.backends.dense_ import DenseQP

            # P = 2GᵀG is fixed: factorise it once and call the solver on the raw arrays.
            self._dense = DenseQP(self._P)

    def rows(self, x: ArrayLike, t: float = 0.0) -> tuple[ActiveSet, FloatArray, FloatArray]:
        """The almost-active set and the rows A u ≥ b of the safety constraint.

        a_i = g(x)ᵀ∇h_i and b_i = −α(·) − ∇h_iᵀ f(x) − ∂h_i/∂t.
        """
        state = as_vector(x, "x", self.system.state_dim)
        time_ = as_scalar(t, "t")
        active = self.barrier.almost_active(state, time_, self.eps)
        drift, gain = dynamics(self.system, state)
        if not len(active):
            decay = np.zeros(0)
        elif not active.prescribed:
            alpha = self.alpha
            if self.alpha_argument == "composite":
                decay = np.full(len(active), alpha(active.value))
            else:
                decay = np.array([alpha(v) for v in active.values.tolist()])
        else:  # rows of hybrid modes with their own α^k (Thm. 1)
            alphas = active.class_k(self.alpha)
            if self.alpha_argument == "composite":
                decay = np.array([alpha(active.value) for alpha in alphas])
            else:
                decay = np.array(
                    [alpha(v) for alpha, v in zip(alphas, active.values.tolist(), strict=True)]
                )
        A = active.gradients @ gain
        b = -decay - active.gradients @ drift - active.time_derivatives
        if not (np.isfinite(A).all() and np.isfinite(b).all()):
            raise InvalidParameterError(
                f"the safety rows are not finite at x = {state}, t = {time_} "
                f"(h = {active.value}); check the barrier and α"
            )
        return active, A, b

    def _nominal(self, u_nom: ArrayLike) -> FloatArray:
        return as_vector(u_nom, "u_nom", self.system.input_dim)

    def _build(self, A: FloatArray, b: FloatArray, u_nom: FloatArray) -> Problem:
        G, h = (-A, -b) if A.shape[0] else (None, None)
        return _problem(self._P, -self._P @ u_nom, G, h, self.lower, self.upper)

    def _solve(
        self,
        q: FloatArray,
        G: FloatArray | None,
        h: FloatArray | None,
        problem: Callable[[], Problem],
    ) -> tuple[FloatArray | None, float]:
        """Solve the QP with the filter's backend: the solution and the solve time [s].

        The ``"dense"`` backend is called on the arrays with its factorisation of P kept
        from the constructor, and its answer passes the check of :func:`hnbf.backends.solve`
        (:func:`~hnbf.backends._check.check_point`) without a ``qpsolvers.Problem`` being
        built; other backends go through :func:`hnbf.backends.solve`.
        """
        if self._dense is None:
            return _solve(problem(), self.backend)
        start = time.perf_counter()
        solution = self._dense.solve(q, G, h, lb=self.lower, ub=self.upper)
        elapsed = time.perf_counter() - start
        if not solution.found or solution.x is None:
            return None, elapsed
        check_point(
            solution.x, q.shape[0], G, h, lb=self.lower, ub=self.upper, backend="dense",
            problem=problem,
        )  # fmt: skip
        return solution.x, elapsed

    def build(self, x: ArrayLike, u_nom: ArrayLike, t: float = 0.0) -> Problem:
        """Build the QP at (x, t) without solving it.

        Returns:
            ``qpsolvers.Problem`` with P = 2GᵀG, q = −P u_nom, G = −A, h = −b and the bounds.
        """
        nominal = self._nominal(u_nom)
        _, A, b = self.rows(x, t)
        return self._build(A, b, nominal)

    def filter(self, x: ArrayLike, u_nom: ArrayLike, t: float = 0.0) -> FilterResult:
        """Filter the nominal input at (x, t).

        Returns:
            The :class:`FilterResult`; its ``u`` is always finite.

        Raises:
            InfeasibleError: if the QP is infeasible and ``on_infeasible="raise"``.
            SolverError: if the backend fails or returns a point that violates the rows.
        """
        nominal = self._nominal(u_nom)
        active, A, b = self.rows(x, t)
        constrained = A.shape[0] > 0
        G, h = (-A, -b) if constrained else (None, None)
        q = -self._P @ nominal
        built: list[Problem] = []

        def problem() -> Problem:
            # Built on first use only: the dense backend and the result need the arrays.
            if not built:
                built.append(self._build(A, b, nominal))
            return built[0]

        def result(
            u: FloatArray, status: Status, slack: FloatArray, solve_time: float
        ) -> FilterResult:
            return FilterResult(
                u=u,
                status=status,
                h=active.value,
                active=active,
                residual=_violations(G, h, self.lower, self.upper, u),
                slack=slack,
                backend=self.backend,
                solve_time=solve_time,
                u_nominal=nominal,
            )

        within_bounds = (self.lower is None or bool((nominal >= self.lower).all())) and (
            self.upper is None or bool((nominal <= self.upper).all())
        )
        if not constrained and within_bounds:
            return result(nominal.copy(), "unconstrained", np.zeros(0), 0.0)
        u, solve_time = self._solve(q, G, h, problem)
        if u is not None:
            status: Status = "optimal" if constrained else "unconstrained"
            return result(u, status, np.zeros(A.shape[0]), solve_time)
        if not constrained:
            raise SolverError(
                f"backend {self.backend!r} found no solution of a bound-constrained QP, "
                "which is always feasible",
                backend=self.backend,
                problem=problem(),
            )
        if self.backend != "dense":
            # Only the exact dual active-set method certifies infeasibility. When another
            # backend calls a QP infeasible that it solves, its (exact) answer is returned
            # and labelled, instead of relaxing a feasible problem.
            exact, exact_time = _solve(problem(), "dense")
            if exact is not None:
                _LOGGER.warning(
                    "backend %r reported the safety QP infeasible but 'dense' solved it; "
                    "returning the dense solution",
                    self.backend,
                )
                return replace(
                    result(exact, "optimal", np.zeros(A.shape[0]), solve_time + exact_time),
                    backend="dense",
                )
        relaxed = solve_relaxed(problem(), self.on_infeasible)
        filtered = replace(
            result(relaxed.u, "relaxed", relaxed.slack, solve_time + relaxed.solve_time),
            backend=RELAXATION_STAGE_TWO_BACKEND,
        )
        if self.on_infeasible == "raise":
            raise InfeasibleError(
                f"the safety QP is infeasible at x = {np.asarray(x)}, t = {t} "
                f"(h = {active.value:.6g}, {A.shape[0]} rows): the least violation is "
                f"{filtered.residual:.6g}. Use on_infeasible='relax' or 'brake' to get a "
                "relaxed command instead",
                problem=problem(),
                h=active.value,
                result=replace(filtered, status="infeasible"),
            )
        return filtered

    def __repr__(self) -> str:
        return (
            f"SafetyFilter({self.system!r}, {self.barrier!r}, alpha={self.alpha!r}, "
            f"eps={self.eps:g}, backend={self.backend!r}, on_infeasible={self.on_infeasible!r})"
        )


__all__ = [
    "FEASIBILITY_TOLERANCE",
    "AlphaArgument",
    "FilterResult",
    "InfeasiblePolicy",
    "RelaxedSolution",
    "SafetyFilter",
    "Status",
    "backend_name",
    "input_bounds_arrays",
    "solve_relaxed",
    "weight_matrix",
]
