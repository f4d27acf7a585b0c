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

import math
import time
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np

from hnbf import _jit
from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_matrix, as_scalar, as_vector
from hnbf.core.barriers import ActiveSet, Barrier
from hnbf.core.barriers.plan import CompositePlan, PlanCache, RowPlan, compile_plan
from hnbf.core.class_k import ClassKFunction, Power, as_class_k
from hnbf.core.filtering import policy
from hnbf.core.filtering.qp import ACCEPT_TOLERANCE, SafetyQP, residual_of
from hnbf.core.filtering.relaxation import (
    FEASIBILITY_TOLERANCE,
    RELAXATION_BACKEND,
    RELAXATION_REGULARIZATION,
    RELAXATION_STAGE_TWO_BACKEND,
    InfeasiblePolicy,
    RelaxedSolution,
    solve_relaxed,
)
from hnbf.core.filtering.result import FilterResult, Status
from hnbf.core.filtering.solve import (
    PLANAR,
    DirectSolver,
    direct_solver,
    planar_solver,
    solve,
)
from hnbf.core.hybrid import HybridBarrier
from hnbf.core.sampled import LeafTable, SampledData, motion_bound, sampled_data, sampled_decay
from hnbf.core.systems import SingleIntegrator, check_system, dynamics
from hnbf.errors import DimensionError, InvalidParameterError

if TYPE_CHECKING:
    from collections.abc import Callable

    from qpsolvers import Problem

    from hnbf.core.barriers.plan_flat import _FlatKernel
    from hnbf.core.systems import ControlAffineSystem

AlphaArgument = Literal["composite", "component"]

_sum = np.add.reduce  # a ufunc reduction: less per-call overhead than ndarray.sum
_empty = np.empty


_clock = time.perf_counter
_NO_LIMITS = np.zeros(0)  # the compiled kernels' "no bounds"


class _DiskStep(NamedTuple):
    """What :meth:`SafetyFilter._stepped` passes to its compiled call, and what it checks."""

    step: Any  # solve_jit.disk_step, compiled
    plan: RowPlan
    kernel: _FlatKernel
    shape: tuple[int, int]  # (K, n) of the gradients
    table: FloatArray  # (c_i, r_i²) per row
    settings: FloatArray  # (σ, is_min, γ, component)
    alpha: Power  # the α it was built for (self.alpha may be replaced)
    argument: AlphaArgument


class _PlainStep(NamedTuple):
    """What :meth:`SafetyFilter._plain_step` runs without numba: the flat kernel's rows and
    one raw-array solve, with the stages' own checks (:meth:`SafetyFilter._plain_rows`)."""

    plan: RowPlan
    kernel: _FlatKernel
    direct: DirectSolver
    rows_only: Callable[[FloatArray, FloatArray, FloatArray], FloatArray | None] | None
    alpha: Power  # the α it was built for (self.alpha may be replaced)
    argument: AlphaArgument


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


def _auto_backend(m: int) -> str:
    """The backend ``"auto"`` picks for ``m`` inputs: for two inputs with numba installed the
    compiled planar method (:class:`~hnbf.backends.planar_qp.PlanarQP`, exact, one compiled
    call); else DAQP on the raw arrays when installed (a compiled dual active-set method,
    exact to rounding), else the dense kernels for one to three inputs, else
    :func:`hnbf.backends.auto_backend`."""
    from hnbf.backends._registry import is_installed, resolve

    if m == 2 and _jit.enabled():
        return PLANAR
    if is_installed(resolve("daqp")):
        return "daqp"
    return "dense" if m <= 3 else backend_name("auto")


_FLOAT_SUM = 32
"""Entries up to which :func:`_finite_rows` sums G or h in Python floats (fewer calls)."""


def _finite_rows(G: FloatArray, h: FloatArray) -> bool:
    """Whether every entry of G and h is finite: a finite sum has only finite terms, and an
    overflowing one is checked entry by entry. Few entries are summed in Python floats."""
    total: float = sum(h.tolist()) if h.shape[0] <= _FLOAT_SUM else float(_sum(h))
    total += sum(G.ravel().tolist()) if G.size <= _FLOAT_SUM else float(_sum(G, axis=None))
    return math.isfinite(total) or bool(np.isfinite(G).all() and np.isfinite(h).all())


def _vector(value: ArrayLike, name: str, shape: tuple[int]) -> FloatArray:
    """``value`` as a finite vector of ``shape`` (n,): :func:`as_vector` with a fast path.

    A float64 ndarray of shape (n,) whose entries have a finite sum (as Python floats: no
    numpy warning) is finite and is returned as it is; anything else, including finite
    entries whose sum overflows, goes through the full check.
    """
    if (
        type(value) is np.ndarray
        and value.dtype.char == "d"
        and value.shape == shape
        and math.isfinite(sum(value.tolist()))
    ):
        return value
    return as_vector(value, name, shape[0])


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
            fastest exact one for this filter: ``"planar"`` for two inputs when numba is
            installed (the compiled planar method, :class:`~hnbf.backends.planar_qp.PlanarQP`;
            ``"planar"`` may be named for two inputs, and without numba it is the dense
            method), else ``"daqp"`` when installed, called on the raw arrays (no
            ``qpsolvers.Problem``), else ``"dense"`` for one to three inputs (its
            closed-form and unrolled kernels, also on the raw arrays), else
            :func:`hnbf.backends.auto_backend`. Measured end to end in
            ``benchmarks/bench_filter.py`` and ``benchmarks/bench_peers.py``
            (``docs/benchmarks.md``).
        on_infeasible: ``"raise"`` (raise :class:`~hnbf.InfeasibleError`), ``"relax"``
            (least violation, then least deviation) or ``"brake"`` (least violation, then
            smallest input). See :func:`solve_relaxed`.
        alpha_argument: ``"composite"`` uses α(h) with the composite h in every row, as in
            Alg. 1; ``"component"`` uses α(h_i) in row i, as in (13)/(14).
        validate: a debug mode: check every leaf's gradient and ∂h/∂t against central finite
            differences at each call (:func:`hnbf.check_barrier`), raising
            :class:`~hnbf.BarrierDerivativeError` on a mismatch. Slow (several barrier
            evaluations per leaf and call): for development, not for a robot.
        control_period: T [s] for which each command is held (zero-order hold), or None for
            the continuous-time filter of the paper (bit for bit). With T, every row becomes
            ḣ_i ≥ −min(α(a_i), (a_i − τS_i)/T) + ½T M⁻_i + τ M×_i and the almost-active margin
            grows to ε' = max(ε, Θ S̄ − h), which keeps h ≥ 0 at every instant of the held
            interval, not only at the samples (:mod:`hnbf.core.sampled`, docs/theory.md).
            The constants come from the leaves' curvature and the system's motion bound
            under ``input_bounds``, which must then be finite unless the tree is a single
            component of a single integrator with no curvature against it.
        latency: τ ≥ 0 [s] from the measurement of x to the start of the held command
            (needs ``control_period``); the margin then covers the horizon Θ = T + τ.

    Both α arguments are valid for a min (∧) composition. Every almost-active row has h_i ≥ h,
    so α(h_i) ≥ α(h): the component rows are weaker than the composite ones, yet any component
    that becomes active (h_i = h) is in I_ε and satisfies ḣ_i ≥ −α(h_i) = −α(h), which is what
    the min needs (its Dini derivative is the min over the active components). Under a max
    (∨) or a negation, almost-active rows may have h_i < h and the component rows are the
    more conservative choice.

    Compile once, call many: the barrier tree is compiled at construction into a flat
    :class:`~hnbf.core.barriers.plan.RowPlan` (its disks, points and half-spaces evaluated in one
    vectorised expression, on x or on a mapped output φ(x), ∧/∨/¬ as reductions;
    :attr:`plan`), which gives the rows of ``barrier.almost_active`` at every call. A tree the
    plan cannot hold (a map below a map, a user callable below a map, a barrier class of its
    own) is walked instead; a :class:`~hnbf.HybridBarrier` gets one
    plan per mode (:class:`~hnbf.core.barriers.plan.PlanCache`: walked on the mode's first use,
    compiled on its second, kept for the modes used last), and a mode that shares children
    with earlier ones (``static_map & new_points``) compiles only its new children
    (:class:`~hnbf.core.barriers.plan.CompositePlan`).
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
        validate: bool = False,
        control_period: float | None = None,
        latency: float | None = None,
    ) -> None:
        self.system = check_system(system)
        if not isinstance(barrier, Barrier):
            raise InvalidParameterError(f"barrier: got {barrier!r}, expected a hnbf.Barrier")
        if isinstance(barrier, HybridBarrier):  # one built before its first switch
            barrier.adopt_dim(self.system.state_dim)
        if barrier.dim != self.system.state_dim:
            raise DimensionError(
                f"barrier: got state dimension {barrier.dim}, expected the system's "
                f"{self.system.state_dim}"
            )
        self.barrier = barrier
        self.alpha = as_class_k(alpha)
        # Rows: one compiled plan, one per hybrid mode (cached by identity), or the walk.
        self._modes: PlanCache | None = None
        self._plan: RowPlan | None = None
        if isinstance(barrier, HybridBarrier):
            self._modes = PlanCache()
        else:
            self._plan = compile_plan(barrier)
        # Whether a row may have ∂h_i/∂t ≠ 0 (added to h); a plan knows when none can.
        self._timed = self._plan is None or not self._plan.time_invariant
        # ẋ = u: f = 0 and g = I, so a_i = ∇h_i and b_i = −α − ∂h_i/∂t without f(x), g(x).
        self._integrator = type(self.system) is SingleIntegrator
        self._state_shape = (self.system.state_dim,)
        self._input_shape = (self.system.input_dim,)
        self.eps = as_scalar(eps, "eps", nonnegative=True)
        m = self.system.input_dim
        self.weight = weight_matrix(weight, m)
        self._P = 2.0 * self.weight.T @ self.weight
        self._minus_P = -self._P
        self.lower, self.upper = input_bounds_arrays(input_bounds, m)
        self.on_infeasible: InfeasiblePolicy = policy.check_policy(on_infeasible)
        if alpha_argument not in ("composite", "component"):
            raise InvalidParameterError(
                f"alpha_argument: got {alpha_argument!r}, expected 'composite' or 'component'"
            )
        self.alpha_argument: AlphaArgument = alpha_argument
        if not isinstance(validate, bool):
            raise InvalidParameterError(f"validate: got {validate!r}, expected True or False")
        self.validate = validate
        if backend == "auto":
            self.backend = _auto_backend(m)
        elif backend == PLANAR:
            if m != 2:
                raise InvalidParameterError(
                    f"backend: got 'planar' for {m} inputs, expected two inputs (the planar "
                    "method solves QPs in the plane); use 'auto', 'dense' or 'daqp'"
                )
            self.backend = PLANAR
        else:
            self.backend = backend_name(backend)
        # P = 2GᵀG is fixed: prepare it once and call the solver on the raw arrays.
        self._direct: DirectSolver | None = direct_solver(self.backend, self._P)
        # The compiled planar step, called on the rows and bounds as they are (None without
        # numba, or for bounds that are not writable C-ordered arrays, as its kernel takes).
        self._planar = (
            planar_solver(self._direct)
            if all(
                bound is None or (bound.flags.c_contiguous and bound.flags.writeable)
                for bound in (self.lower, self.upper)
            )
            else None
        )
        self._step: _DiskStep | None = None  # set once timing is known (below)
        # Sampled data (control_period, latency): the leaves' curvature bounds, per mode.
        self.timing: SampledData | None = sampled_data(control_period, latency)
        self._tables: dict[int, tuple[Barrier, LeafTable]] = {}
        if self.timing is not None:
            for mode in barrier.modes if isinstance(barrier, HybridBarrier) else (barrier,):
                self._table(mode)
            motion_bound(self.system, np.zeros(self.system.state_dim), self.lower, self.upper, 0.0)
        self._step = self._disk_step()
        self._plain = self._plain_step() if self._step is None else None
        self.warmup()

    def warmup(self) -> SafetyFilter:
        """Make the solver, check and policy paths of :meth:`filter` ready: import the
        backend, run its first solve, load the residual kernel and the relaxation of an
        infeasible QP (``qpsolvers``, Clarabel), so that no control step pays for a first use.
        The constructor calls it; the barrier's plan and its kernel are compiled there too.

        It runs a throwaway filter of this backend, input dimension, bounds, policy and
        ``control_period`` on two disks (:mod:`hnbf._warmup`), once per process and
        configuration: about 0.5 s for the first filter of a process once numba's cache is
        warm, nothing for the next ones. This filter's own state is untouched.

        Returns:
            This filter.
        """
        from hnbf import _warmup

        _warmup.safety(self)
        return self

    def _disk_step(self) -> _DiskStep | None:
        """The one compiled call of the common case (:func:`solve_jit.disk_step`), or None:
        ẋ = u with two inputs, the compiled planar method, a flat plan of disks and points
        on x with its compiled kernel, a linear α without recovery, continuous time."""
        plan, alpha = self._plan, self.alpha
        if (
            plan is None
            or self.timing is not None
            or not self._integrator
            or self._planar is None
            or type(alpha) is not Power
            or alpha.p != 1
            or alpha.recovery
        ):
            return None
        kernel = plan.flat_kernel
        if kernel is None or kernel.pairs is not None or kernel.compiled is None:
            return None
        from hnbf.core.filtering.solve_jit import compiled_disk_step

        step = compiled_disk_step()
        if step is None:
            return None
        _, shape, _ = kernel.compiled
        table = np.column_stack((kernel.centers, kernel.offsets))  # (c_i, r_i²), as the kernel's
        component = self.alpha_argument == "component"
        settings = np.array([kernel.sign, float(kernel.is_min), alpha.gamma, float(component)])
        return _DiskStep(step, plan, kernel, shape, table, settings, alpha, self.alpha_argument)

    def _plain_step(self) -> _PlainStep | None:
        """The NumPy path of the common case, or None: ẋ = u, a flat plan of disks and points
        on x (no map, no ∂h/∂t), α(h) = γh without recovery, continuous time, and a raw-array
        solver other than the compiled planar method (DAQP or the dense kernels)."""
        plan, alpha, direct = self._plan, self.alpha, self._direct
        if (
            plan is None
            or direct is None
            or self._planar is not None
            or self.timing is not None
            or not self._integrator
            or self._timed
            or type(alpha) is not Power
            or alpha.p != 1
            or alpha.recovery
        ):
            return None
        kernel = plan.flat_kernel
        if kernel is None or kernel.pairs is not None or kernel.mapped is not None:
            return None
        if not kernel.offsets.shape[0]:
            return None
        # DAQP on rows alone: its solve without the bound buffers' bookkeeping or a
        # DirectSolution (measured: through DaqpQP.solve, 12 disks 1.46–1.48× → 1.53–1.54× the
        # strict floor of bench_peers without numba).
        rows_only = getattr(direct, "solve_rows", None)
        return _PlainStep(plan, kernel, direct, rows_only, alpha, self.alpha_argument)

    def _plain_rows(
        self, plain: _PlainStep, state: FloatArray, nominal: FloatArray, x: ArrayLike, t: float
    ) -> FilterResult | None:
        """:meth:`filter` of :meth:`_plain_step`'s case: the kernel's rows, G = −∇h_i and
        h_i = γ w_i (γ h for ``"composite"``), one solve, the acceptance test, and the policy stage
        for a QP the solver finds no optimum of; None where the stages decide (a w or a row
        that is not finite: they raise or walk). ``x``, ``t``: as given, for the messages.
        The same floats as the stages' path: −(2σ δ_i) is the kernel's gradient negated."""
        kernel = plain.kernel
        values, delta, _ = kernel.values(state)
        value, every, kept, largest = kernel.own_root(values, self.eps)
        alpha = plain.alpha
        rows = values if every else values[kept]
        if plain.argument == "component":
            # γ > 0 and rounding is monotone: γ max |w_i| finite means every γ w_i is, and a
            # finite w_i = σ(‖δ_i‖² − r_i²) means a finite ‖δ_i‖², hence finite rows 2σ δ_i.
            if not math.isfinite(alpha.gamma * largest):
                return None
            # α(h) = h: γ w_i is w_i itself (a product by 1 is exact), and no stage writes h.
            h = rows if alpha.gamma == 1.0 else alpha.gamma * rows
        else:
            h = self._decay(alpha, value, rows)
            if not math.isfinite(largest) or not math.isfinite(h.item(0)):  # γ h in every row
                return None
        G = (-2.0 * kernel.sign) * (delta if every else delta[kept])  # −(2σ δ_i), exactly
        count = h.shape[0]
        still = kernel.still if every else np.zeros(count)  # ∂w/∂t = 0
        plan = plain.plan

        def load() -> tuple[FloatArray, FloatArray, FloatArray, tuple[Any, ...]]:
            return rows, -G, still, plan.leaves(kept)  # ∇h_i = 2σ δ_i, the kernel's rows

        active = ActiveSet.lazy(value, count, load)
        lower, upper = self.lower, self.upper
        q = self._minus_P.dot(nominal)
        rows_only = plain.rows_only
        start = _clock()
        if rows_only is not None and lower is None and upper is None:
            u = rows_only(q, G, h)
        else:
            solution = plain.direct.solve(q, G, h, lb=lower, ub=upper)
            u = solution.x if solution.found else None
        solve_time = _clock() - start
        if u is None:  # the policy stage, on the same QP
            return policy.conclude(
                SafetyQP(self._P, q, G, h, lower, upper), None, active=active, u_nominal=nominal,
                policy=self.on_infeasible, backend=self.backend, solve_time=solve_time,
                where=lambda: f"x = {np.asarray(x)}, t = {t}",
            )  # fmt: skip
        # SafetyQP.accept's test; its SafetyQP is built only for a command it may refuse
        # (policy.solve_and_conclude on the raw arrays: building the SafetyQP and that call
        # first measured 1.2 µs more, 8 % of this step).
        residual = residual_of(G, h, u, lower, upper) if type(u) is np.ndarray else math.nan
        if not residual <= ACCEPT_TOLERANCE or u.shape != q.shape:
            qp = SafetyQP(self._P, q, G, h, lower, upper)
            u = qp.accept(u, self.backend)
            residual = qp.residual(u)
        return FilterResult.of(
            u, "optimal", value, active, residual, np.zeros(count), self.backend, solve_time,
            nominal, policy.relative_degree_note(G, h),
        )  # fmt: skip

    def _stepped(
        self, step: _DiskStep, state: FloatArray, nominal: FloatArray
    ) -> FilterResult | None:
        """:meth:`filter` in one compiled call (:meth:`_disk_step`), or None where the
        pipeline's stages decide (a w or an α(·) that is not finite, a QP that the planar
        method gives up): the same result, bit for bit, with ``solve_time`` the whole call's."""
        count = step.shape[0]
        rows, gradients, kept = _empty(count), _empty(step.shape), _empty(count, np.intp)
        h, u = _empty(count), _empty(2)
        lower, upper = self.lower, self.upper
        planar = self._planar
        assert planar is not None
        start = _clock()
        k, value, residual = step.step(
            state, self.eps, rows, gradients, kept, step.table, step.settings, h,
            self._minus_P.dot(nominal), _NO_LIMITS if lower is None else lower,
            _NO_LIMITS if upper is None else upper, planar.constants, u,
        )  # fmt: skip
        solve_time = _clock() - start
        if not residual <= ACCEPT_TOLERANCE:  # NaN: undecided
            return None
        plan = step.plan
        active = plan.lazy(*step.kernel.compiled_rows(k, value, rows, gradients, kept))
        if k < count:
            gradients, h = gradients[:k], h[:k]
        return FilterResult.of(
            u, "optimal", value, active, residual, np.zeros(k), self.backend, solve_time,
            nominal, policy.relative_degree_note(gradients, h),  # |G| = |∇h|
        )  # fmt: skip

    @property
    def control_period(self) -> float | None:
        """T [s], or None for the continuous-time filter."""
        return None if self.timing is None else self.timing.control_period

    @property
    def latency(self) -> float:
        """τ [s] (0 for the continuous-time filter)."""
        return 0.0 if self.timing is None else self.timing.latency

    def _table(self, barrier: Barrier) -> LeafTable:
        """The curvature bounds of ``barrier``'s rows, built once per mode (by identity)."""
        entry = self._tables.get(id(barrier))
        if entry is None or entry[0] is not barrier:
            if len(self._tables) > 64:
                self._tables.clear()
            entry = self._tables[id(barrier)] = (barrier, LeafTable(barrier))
        return entry[1]

    @property
    def plan(self) -> RowPlan | None:
        """The compiled plan of the barrier's rows, or None when they come from the walk
        (a tree the plan cannot hold) or from one plan per mode (a hybrid barrier)."""
        return self._plan

    def rows(self, x: ArrayLike, t: float = 0.0) -> tuple[ActiveSet, FloatArray, FloatArray]:
        """The almost-active set and the rows A u ≥ b of the safety constraint.

        a_i = g(x)ᵀ∇h_i and b_i = −α(·) − ∇h_iᵀ f(x) − ∂h_i/∂t.
        """
        state = _vector(x, "x", self._state_shape)
        active, G, h = self._constraints(state, self._time(t))
        return active, -G, -h

    @staticmethod
    def _time(t: float) -> float:
        return t if type(t) is float and math.isfinite(t) else as_scalar(t, "t")

    def _constraints(self, state: FloatArray, t: float) -> tuple[ActiveSet, FloatArray, FloatArray]:
        """The almost-active set and its rows in the QP's form G u ≤ h: G = −A, h = −b
        (:meth:`rows`), formed directly, with no negation of A and b on the hot path.

        Raises:
            InvalidParameterError: if a row is not finite.
        """
        active, gradients, time_derivatives, decay = self._active(state, t)
        if self.timing is not None:
            active, gradients, time_derivatives, decay = self._sampled(
                state, t, active, gradients, time_derivatives, decay
            )
        return self._checked_rows(state, t, (active, gradients, time_derivatives, decay))

    def _checked_rows(
        self,
        state: FloatArray,
        t: float,
        rows: tuple[ActiveSet, FloatArray, FloatArray, FloatArray],
    ) -> tuple[ActiveSet, FloatArray, FloatArray]:
        """The rows G = −g(x)ᵀ∇h_i, h = α(·) + ∇h_iᵀ f(x) + ∂h_i/∂t of :meth:`_constraints`
        from (the active set, ∇h_i, ∂h_i/∂t, α(·)), checked finite.

        Raises:
            InvalidParameterError: if h is NaN or a row is not finite.
        """
        active, gradients, time_derivatives, decay = rows
        if self._integrator:
            G = -gradients
            h = decay
        else:
            drift, gain = dynamics(self.system, state)
            G = gradients @ gain
            np.negative(G, out=G)
            h = decay + gradients @ drift
        if self._timed:
            h += time_derivatives
        if not active.value == active.value:  # never "unconstrained" on a NaN barrier value
            raise InvalidParameterError(
                f"the barrier value is NaN at x = {state}, t = {t}; check the barrier (a leaf "
                "whose value is not a number, or inf − inf)"
            )
        if not _finite_rows(G, h):
            raise InvalidParameterError(
                f"the safety rows are not finite at x = {state}, t = {t} "
                f"(h = {active.value}); check the barrier and α"
            )
        return active, G, h

    def _sampled(
        self,
        state: FloatArray,
        t: float,
        active: ActiveSet,
        gradients: FloatArray,
        time_derivatives: FloatArray,
        decay: FloatArray,
    ) -> tuple[ActiveSet, FloatArray, FloatArray, FloatArray]:
        """The rows of the sampled-data filter (:mod:`hnbf.core.sampled`): I_ε' and the decay
        min(α(a_i), (a_i − τS_i)/T) − ½T M⁻_i − τ M×_i of each row.

        Raises:
            InvalidParameterError: if a bound the rows need is infinite (unbounded inputs).
        """
        assert self.timing is not None
        if math.isnan(active.value):  # _constraints names a NaN barrier, not as a margin
            return active, gradients, time_derivatives, decay
        timing = self.timing
        horizon = timing.horizon
        barrier = (
            self.barrier.mode(t).barrier
            if isinstance(self.barrier, HybridBarrier)
            else self.barrier
        )
        table = self._table(barrier)
        motion = motion_bound(self.system, state, self.lower, self.upper, horizon)
        if table.components > 1 and math.isfinite(active.value):
            # The composition lemma: every component j may move by Θ S_j within the horizon.
            every = self._active(state, t, math.inf)
            speeds, _, _ = self._bounds(table, every[0], every[1], motion, horizon)
            wider = max(self.eps, horizon * float(speeds.max()) - active.value)
            if not math.isfinite(wider):
                raise InvalidParameterError(self._unbounded_message(motion))
            if wider > self.eps:
                active, gradients, time_derivatives, decay = self._active(state, t, wider)
        if not active.values.shape[0]:
            return active, gradients, time_derivatives, decay
        speed, curvature, drift = self._bounds(table, active, gradients, motion, horizon)
        argument = (
            active.values
            if self.alpha_argument == "component"
            else np.full(active.values.shape[0], active.value)
        )
        sampled = sampled_decay(decay, argument, speed, curvature, drift, timing)
        if not np.isfinite(sampled).all():
            raise InvalidParameterError(self._unbounded_message(motion))
        return active, gradients, time_derivatives, sampled

    def _unbounded_message(self, motion: tuple[float, float]) -> str:
        return (
            f"control_period: the margin over a held command is unbounded (speed bound V = "
            f"{motion[0]:g}, acceleration bound A = {motion[1]:g}) with input_bounds = "
            f"({self.lower}, {self.upper}); give finite input_bounds, so that the motion "
            "within one period is bounded"
        )

    @staticmethod
    def _bounds(
        table: LeafTable,
        active: ActiveSet,
        gradients: FloatArray,
        motion: tuple[float, float],
        horizon: float,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(S_i, M⁻_i, M×_i) of the rows of ``active`` (:mod:`hnbf.core.sampled`): with
        G_i = ‖∇h_i‖ + H_i Θ (V + w_i), S_i = G_i (V + w_i), M⁻_i = H⁻_i (V + w_i)² + G_i A and
        M×_i = H_i (V + w_i)² + G_i A. A zero factor times an infinite bound is zero."""
        lower, upper, point_speed = table.arrays(active.leaves)
        speed, acceleration = motion
        relative = speed + point_speed
        with np.errstate(invalid="ignore"):
            square = np.where(relative > 0.0, relative * relative, 0.0)
            grow = np.where(upper > 0.0, upper * horizon * relative, 0.0)
            norms = np.sqrt(np.einsum("ij,ij->i", gradients, gradients)) + grow
            push = np.where(norms > 0.0, norms * acceleration, 0.0) if acceleration else 0.0
            speeds = np.where(norms > 0.0, norms * relative, 0.0)
            curvature = np.where(lower > 0.0, lower * square, 0.0) + push
            drift = np.where(upper > 0.0, upper * square, 0.0) + push
        return speeds, curvature, drift

    def _active(
        self, state: FloatArray, t: float, eps: float | None = None
    ) -> tuple[ActiveSet, FloatArray, FloatArray, FloatArray]:
        """The active set, its gradients and ∂h/∂t, and the decay α(·) of each row, with the
        almost-active margin ``eps`` (the filter's ε when None)."""
        if eps is None:
            eps = self.eps
        plan: RowPlan | CompositePlan | None = self._plan
        prescribed = None
        if self._modes is not None:
            assert isinstance(self.barrier, HybridBarrier)
            mode = self.barrier.mode(t)
            plan, prescribed = self._modes.get(mode.barrier), mode.alpha
        if plan is not None:
            if type(plan) is RowPlan:
                h, values, gradients, time_derivatives, kept = plan.evaluate(state, t, eps)
                active = plan.lazy(h, values, gradients, time_derivatives, kept, prescribed)
            else:  # a mode from the plans of its parts (hybrid switches compile what changed)
                assert isinstance(plan, CompositePlan)
                h, values, gradients, time_derivatives, parts = plan.evaluate(state, t, eps)
                active = plan.lazy(h, values, gradients, time_derivatives, parts, prescribed)
                if prescribed is None and active.prescribed:  # α^k of nested hybrid modes
                    return active, gradients, time_derivatives, self._prescribed_decay(active)
            alpha = self.alpha if prescribed is None else prescribed
            return active, gradients, time_derivatives, self._decay(alpha, h, values)
        active = self.barrier.almost_active(state, t, eps)
        if not active.prescribed:
            decay = self._decay(self.alpha, active.value, active.values)
        else:
            decay = self._prescribed_decay(active)
        return active, active.gradients, active.time_derivatives, decay

    def _prescribed_decay(self, active: ActiveSet) -> FloatArray:
        """α^k(·) per row, for rows of hybrid modes with their own α^k (Thm. 1)."""
        alphas = active.class_k(self.alpha)
        if self.alpha_argument == "composite":
            return np.array([alpha(active.value) for alpha in alphas])
        return np.array([alpha(v) for alpha, v in zip(alphas, active.values.tolist(), strict=True)])

    def _decay(self, alpha: ClassKFunction, h: float, values: FloatArray) -> FloatArray:
        """α(h) in every row ("composite") or α(h_i) in row i ("component")."""
        k = values.shape[0]
        if not k:
            return np.zeros(0)
        if self.alpha_argument == "composite":
            value = alpha(h)
            if type(value) is not float:  # np.full keeps the dtype of what α returned
                return np.full(k, value)
            filled = _empty(k)  # np.full(k, value), with less overhead
            filled.fill(value)
            return filled
        if type(alpha) is Power and alpha.p == 1 and not alpha.recovery:  # γ h_i, as γ·h_i**1
            decay: FloatArray = alpha.gamma * values
            return decay
        return np.array([alpha(v) for v in values.tolist()])

    def _nominal(self, u_nom: ArrayLike) -> FloatArray:
        return _vector(u_nom, "u_nom", self._input_shape)

    def _qp(self, G: FloatArray, h: FloatArray, u_nom: FloatArray) -> SafetyQP:
        # q = −P u_nom by ndarray.dot: the same BLAS product as ``@``, with less overhead.
        if not h.shape[0]:
            return SafetyQP(self._P, self._minus_P.dot(u_nom), None, None, self.lower, self.upper)
        return SafetyQP(self._P, self._minus_P.dot(u_nom), G, h, self.lower, self.upper)

    def build(self, x: ArrayLike, u_nom: ArrayLike, t: float = 0.0) -> Problem:
        """Build the QP at (x, t) without solving it.

        Returns:
            ``qpsolvers.Problem`` with P = 2GᵀG, q = −P u_nom, G = −A, h = −b and the bounds.
        """
        nominal = self._nominal(u_nom)
        state = _vector(x, "x", self._state_shape)
        _, G, h = self._constraints(state, self._time(t))
        return self._qp(G, h, nominal).problem()

    def filter(self, x: ArrayLike, u_nom: ArrayLike, t: float = 0.0) -> FilterResult:
        """Filter the nominal input at (x, t): rows → QP → solve → policy → result.

        Returns:
            The :class:`FilterResult`; its ``u`` is always finite. When every almost-active
            row has L_g h ≈ 0 (relative degree ≥ 2: the input cannot change ḣ), its
            ``detail`` says so.

        Raises:
            InfeasibleError: if the QP is infeasible and ``on_infeasible="raise"``.
            SolverError: if the backend fails or returns a point that violates the rows.
            BarrierDerivativeError: with ``validate=True``, if a leaf's gradient or ∂h/∂t
                disagrees with finite differences at (x, t).
        """
        nominal = _vector(u_nom, "u_nom", self._input_shape)  # self._nominal, inlined
        state = _vector(x, "x", self._state_shape)
        if type(t) is not float or not math.isfinite(t):  # self._time, inlined
            t = as_scalar(t, "t")
        fast: _PlainStep | _DiskStep | None = self._step if self._plain is None else self._plain
        if (
            fast is not None
            and fast.alpha is self.alpha
            and fast.argument == self.alpha_argument
            and not self.validate
        ):  # the common case: one compiled call, or without numba one NumPy pass and a solve
            done = None
            if type(fast) is _PlainStep:
                if fast.direct is self._direct:
                    done = self._plain_rows(fast, state, nominal, x, t)
            elif self._direct is self._planar:
                assert isinstance(fast, _DiskStep)
                done = self._stepped(fast, state, nominal)
            if done is not None:
                return done
        plan = self._plan
        if plan is not None and self.timing is None:  # one plan: _constraints, inlined
            h_value, values, gradients, time_derivatives, kept = plan.evaluate(state, t, self.eps)
            active, G, h = self._checked_rows(state, t, (
                plan.lazy(h_value, values, gradients, time_derivatives, kept),
                gradients, time_derivatives, self._decay(self.alpha, h_value, values),
            ))  # fmt: skip
        else:
            active, G, h = self._constraints(state, t)
        if self.validate:
            from hnbf.core.diagnostics import validate_rows

            validate_rows(self.barrier, x, t, active=active, eps=self.eps)
        qp = self._qp(G, h, nominal)
        if qp.G is None:
            if (self.lower is None or bool((nominal >= self.lower).all())) and (
                self.upper is None or bool((nominal <= self.upper).all())
            ):  # no row, and u_nom within the bounds
                return policy.result(
                    qp, nominal.copy(), "unconstrained", active=active, u_nominal=nominal,
                    backend=self.backend, solve_time=0.0,
                )  # fmt: skip
            u, solve_time = solve(qp, self.backend, self._direct)
        else:  # the rows are C-ordered float64 when h is: the planar kernel takes them as they are
            planar = self._planar
            if planar is not self._direct or h.dtype.char != "d":
                planar = None
            u, solve_time = solve(qp, self.backend, self._direct, planar)
        if u is not None and qp.G is not None:  # solved: policy.conclude's "optimal", inlined
            return FilterResult.of(
                u, "optimal", active.value, active, qp.residual(u), np.zeros(h.shape[0]),
                self.backend, solve_time, nominal, policy.relative_degree_note(G, h),
            )  # fmt: skip
        return policy.conclude(
            qp, u, active=active, u_nominal=nominal, policy=self.on_infeasible,
            backend=self.backend, solve_time=solve_time,
            where=lambda: f"x = {np.asarray(x)}, t = {t}",
            detail=lambda: policy.relative_degree_note(G, h),  # |G| = |A|, |h| = |b|
        )  # fmt: skip

    def __repr__(self) -> str:
        return (
            f"SafetyFilter({self.system!r}, {self.barrier!r}, alpha={self.alpha!r}, "
            f"eps={self.eps:g}, backend={self.backend!r}, on_infeasible={self.on_infeasible!r})"
        )


__all__ = [
    "FEASIBILITY_TOLERANCE",
    "RELAXATION_BACKEND",
    "RELAXATION_REGULARIZATION",
    "RELAXATION_STAGE_TWO_BACKEND",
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
