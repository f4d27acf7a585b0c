"""Hybrid forward invariance (Def. 2, Thm. 1–2) of the sampled LIDAR loop on random scenarios.

The theorems are about continuous time: u(t) solves QP (14) at every instant. The simulator
(like the robot of Sec. V) solves it every control period T and holds u for T. These
properties measure how much of the guarantee survives sampling, on random obstacle fields
(:mod:`hnbf.apps.sim.random_scenarios`) with random filter parameters and random or adversarial
nominal controllers.

The sampled-data lemma
----------------------
Notation: one filter call at t_j with the scan of the current interval [τ_k, τ_{k+1}),
points m_i, h_i = ‖p(t_j) − m_i‖² − d² and h_j = min_i h_i; the command u = (v, ω) is held
on [t_j, t_j + τ], 0 < τ ≤ T. With u held, ṗ = R(θ) L⁻¹u has constant length
v_p = ‖(v, l ω)‖ and turns at rate ω, so ‖p̈‖ = |ω| v_p. For one point at ρ0 = ‖p(t_j) − m_i‖
(ρ0² = h_i + d²):

* Lipschitz: ‖p(t) − m_i‖ ≥ ρ0 − a with a = v_p τ, so h_i(t_j + τ) ≥ L(h_i) :=
  max(ρ0 − a, 0)² − d², whatever u is.
* Second order: ḧ_i = 2‖ṗ‖² + 2 (p − m_i)ᵀ p̈ ≥ 2 v_p² − 2 (ρ0 + v_p s)|ω| v_p at time
  t_j + s, so h_i(t_j + τ) ≥ h_i + τ ḣ_i(t_j) − E(h_i) with
  E = v_p (ρ0 |ω| − v_p) τ² + v_p² |ω| τ³ / 3.
* QP (14): every i ∈ I_ε (h_i ≤ h_j + ε) has ḣ_i(t_j) ≥ −γ h_i³, so
  h_i(t_j + τ) ≥ F(h_i) := h_i − τγ h_i³ − E(h_i). Points outside I_ε have h_i > h_j + ε,
  so h_i(t_j + τ) ≥ L(h_j + ε) (L increases with h_i).

Hence the one-step bound, checked at every step and sub-step below (odometry is exact in the
simulator, so eq. (15) is exact):

    h(t_j + τ) ≥ min( min_{x ∈ [h_j, h_j + ε]} max(F(x), L(x)),  L(h_j + ε) ),

and only h(t_j + τ) ≥ L(h_j) on a step whose QP was relaxed (infeasible). It needs no
assumption on T: it is the sampled-data version of ḣ ≥ −α(h), tight when a row is active.

The tolerance of Property 1
---------------------------
With the input bounds |v| ≤ v̄, |ω| ≤ ω̄ write v̄_p = √(v̄² + l²ω̄²) ≤ v̄ + l ω̄ (the issue's
‖ṗ‖ ≤ v_max + l ω_max) and a = v̄_p T. Let x* = 2 a d + a², the h_i above which L(h_i) ≥ 0:
such a point cannot reach h < 0 within one step, whatever the input. Assume

    (C)  ε ≥ max(x*, 2 a √(ε + d²))   and   γ x*² T ≤ 1.

Then for a point with h_i ∈ [0, x*], h_i − Tγh_i³ ≥ 0 and F(h_i) ≥ −ē; a point with h_i < 0
has F(h_i) ≥ h_i − ē; a point outside I_ε stays above min(h_j, 0) (first half of (C));
ρ0 ≤ d + a in all these cases, so

    h(t_j + τ) ≥ min(h_j, 0) − ē,   ē = v̄_p ω̄ T² (d + 4 v̄_p T / 3).

An admissible jump restarts the interval at h(τ_k) ≥ 0, and an interval has at most
n̄ = ⌈P / T⌉ control steps (P the LIDAR period, a scan is taken at the first control step at
or after it is due), so, with every jump admissible and no relaxed step,

    min_t h(p(t), t) ≥ −tol,   tol = n̄ · ē.

This is the issue's per-step estimate 2‖p − m_i‖·‖ṗ‖·T + ‖ṗ‖²T² with the first-order part
removed by the QP: for T = 10 ms, P = 0.2 s, d = 0.35 m and the TurtleBot3 bounds
(0.22 m/s, 2.84 rad/s, l = 0.1 m) tol ≈ 7e-4 m². (C) holds for every parameter drawn here
(T ≤ 10 ms, ε ≥ 0.01, d ≤ 0.35 m give x* ≤ 0.0026); the test asserts it. Points that enter
I_ε between calls are the points outside I_ε above; a new scan is the jump, whose
admissibility is the premise.

No collision: h ≥ −tol gives ‖p − m_i‖ ≥ √(d² − tol) and ‖s − m_i‖ ≥ √(d² − tol) − l ≥
r + margin − 4 mm for every measured point (d = r + l + margin, margin ≥ 2 cm). The true
surface lies within a few millimetres of the beams at these ranges for blunt corners and
walls at least 2 cm thick (:mod:`hnbf.apps.sim.random_scenarios`), so the body stays clear.

Running the suite: the "ci" profile (default) is derandomized and bounded (about 195
examples in all, each a few seconds of simulated time). ``pytest
tests/core/test_invariance_properties.py --hypothesis-profile=thorough`` (or
``HYPOTHESIS_PROFILE=thorough``) runs a far larger search. Each run writes what it measured
to ``out/invariance/`` (properties.json, sampled_data_gap.md); the tests never write docs/.
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import Phase, event, given, settings, target
from hypothesis import strategies as st

from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.random_scenarios import (
    CONTROLLER_KINDS,
    ChargeNearestObstacle,
    ObstacleInjection,
    RandomScenario,
    RandomScenarioConfig,
    scenarios,
)
from hnbf.apps.sim.scenario import Scenario, SimConfig
from hnbf.apps.sim.simulate import SimulationResult, build_lidar, simulate
from hnbf.apps.sim.world import Obstacle, World
from hnbf.robots.unicycle import NearIdentityDiffeomorphism

ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "out" / "invariance"
ROUNDING = 1e-9
"""Slack for floating-point rounding and the QP's accepted residual (≤ 1e-9 relative) [m²]."""
SUB_STEPS = 4
"""h is also evaluated at τ = T/4, T/2, 3T/4 inside each step, on the exact ZOH arc."""


def examples(share: float) -> int:
    """A share of the active profile's max_examples ("ci": 60, "thorough": 2000)."""
    return max(5, round(settings.default.max_examples * share))


PHASES = (Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink)
"""No explain phase: re-running a failing simulation hundreds of times to explain it costs
minutes; the shrunk example is what matters."""


# --------------------------------------------------------------------------- the bounds
def point_speed(inputs: np.ndarray, nid_offset: float) -> np.ndarray:
    """v_p = ‖ṗ‖ = ‖(v, l ω)‖ for each input row [m/s]."""
    return np.hypot(inputs[..., 0], nid_offset * inputs[..., 1])


def one_step_bound(
    h: np.ndarray,
    inputs: np.ndarray,
    tau: float,
    relaxed: np.ndarray,
    scenario: Scenario,
    grid: int = 48,
) -> np.ndarray:
    """The lower bound on h(t_j + τ) of the module docstring, for every step j at once.

    min over x ∈ [h_j, h_j + ε] of max(F, L) is bounded rigorously on a grid: on a cell
    [x_k, x_{k+1}], L ≥ L(x_k) (L increases), E ≤ E(x_{k+1}) (E increases) and
    x − τγx³ ≥ its smaller end value for x ≥ 0 (concave) or ≥ x_k for x ≤ 0.
    """
    d = scenario.filter.safe_distance
    eps, gamma = scenario.filter.eps, scenario.filter.gamma
    v_p = point_speed(inputs, scenario.robot.nid_offset)[:, None]
    omega = np.abs(inputs[:, 1])[:, None]
    a = v_p * tau

    def lipschitz(x: np.ndarray) -> np.ndarray:
        rho = np.sqrt(np.maximum(x + d * d, 0.0))
        result: np.ndarray = np.maximum(rho - a, 0.0) ** 2 - d * d
        return result

    def second_order(x: np.ndarray) -> np.ndarray:
        rho = np.sqrt(np.maximum(x + d * d, 0.0))
        result: np.ndarray = v_p * (rho * omega - v_p) * tau**2 + v_p**2 * omega * tau**3 / 3.0
        return result

    x = h[:, None] + np.linspace(0.0, eps, grid + 1)[None, :]
    lower, upper = x[:, :-1], x[:, 1:]

    def cubic_step(value: np.ndarray) -> np.ndarray:
        result: np.ndarray = value - tau * gamma * value**3
        return result

    concave_min = np.minimum(cubic_step(lower), cubic_step(upper))
    # A cell that straddles 0: split the bound at 0 (x ≤ 0 gives ≥ lower, x ≥ 0 ≥ min ends).
    straddle = (lower < 0.0) & (upper > 0.0)
    cubic_min = np.where(
        lower >= 0.0,
        concave_min,
        np.where(straddle, np.minimum(lower, np.minimum(0.0, cubic_step(upper))), lower),
    )
    qp_branch = cubic_min - second_order(upper)
    cell = np.maximum(qp_branch, lipschitz(lower))
    inside = cell.min(axis=1)
    outside = lipschitz(h[:, None] + eps)[:, 0]
    bound = np.minimum(inside, outside)
    relaxed_bound = lipschitz(h[:, None])[:, 0]
    result: np.ndarray = np.where(relaxed, relaxed_bound, bound)
    return result


def condition_c(scenario: Scenario) -> bool:
    """(C) of the module docstring for the scenario's T, ε, γ, d, l and input bounds."""
    robot, filter_ = scenario.robot, scenario.filter
    assert robot.max_speed is not None
    assert robot.max_turn_rate is not None
    d, eps, T = filter_.safe_distance, filter_.eps, scenario.sim.dt
    a = math.hypot(robot.max_speed, robot.nid_offset * robot.max_turn_rate) * T
    x_star = 2.0 * a * d + a * a
    return eps >= max(x_star, 2.0 * a * math.sqrt(eps + d * d)) and (
        filter_.gamma * x_star**2 * T <= 1.0
    )


def invariance_tolerance(scenario: Scenario) -> float:
    """tol = n̄ · ē = ⌈P/T⌉ · v̄_p ω̄ T² (d + 4 v̄_p T / 3) [m²] (module docstring)."""
    robot = scenario.robot
    assert robot.max_speed is not None
    assert robot.max_turn_rate is not None
    T, P, d = scenario.sim.dt, scenario.lidar.period, scenario.filter.safe_distance
    v_bar = math.hypot(robot.max_speed, robot.nid_offset * robot.max_turn_rate)
    per_step = v_bar * robot.max_turn_rate * T * T * (d + 4.0 * v_bar * T / 3.0)
    return math.ceil(P / T - 1e-9) * per_step


def per_step_gap(inputs: np.ndarray, scenario: Scenario) -> np.ndarray:
    """ē_j: the worst second-order gap E of step j at ρ0 = d + a, with its own input [m²]."""
    T, d = scenario.sim.dt, scenario.filter.safe_distance
    v_p = point_speed(inputs, scenario.robot.nid_offset)
    omega = np.abs(inputs[:, 1])
    rho = d + v_p * T
    gap: np.ndarray = np.maximum(v_p * (rho * omega - v_p) * T**2 + v_p**2 * omega * T**3 / 3, 0)
    return gap


# --------------------------------------------------------------------------- replaying h
def switch_indices(result: SimulationResult) -> np.ndarray:
    """Index of the control step at which each scan was taken."""
    indices: np.ndarray = np.searchsorted(result.times, result.switch_times - 1e-12)
    return indices


def replay(
    result: SimulationResult, world: World, injected: Sequence[tuple[float, Obstacle]] = ()
) -> tuple[np.ndarray, np.ndarray]:
    """Recompute h from the scans in the world frame, at each step and inside each step.

    Returns (h at t_j, shape (N,)) and (h at t_j + τ for τ = 0, T/4, T/2, 3T/4, shape
    (N, SUB_STEPS)), both from each interval's scan (taken again: the LIDAR is noise-free).
    Each (time, obstacle) of ``injected`` joins the scanned world from that time on.
    """
    scenario = result.scenario
    lidar = build_lidar(scenario)
    d, l, T = scenario.filter.safe_distance, scenario.robot.nid_offset, scenario.sim.dt
    starts = [*switch_indices(result).tolist(), result.steps]
    inside = np.empty((result.steps, SUB_STEPS))
    for k in range(len(starts) - 1):
        j0, j1 = starts[k], starts[k + 1]
        pose = result.states[j0]
        appeared = [obstacle for time, obstacle in injected if result.times[j0] + 1e-9 >= time]
        seen = world.extended(appeared) if appeared else world
        local = lidar.scan(seen, pose).points()
        c, s = math.cos(pose[2]), math.sin(pose[2])
        points = pose[:2] + local @ np.array([[c, s], [-s, c]])
        states, inputs = result.states[j0:j1], result.inputs[j0:j1]
        arcs = np.stack(
            [
                integrate_unicycle(states, inputs, T * q / SUB_STEPS) if q else states
                for q in range(SUB_STEPS)
            ],
            axis=1,
        )
        p = arcs[..., :2] + l * np.stack((np.cos(arcs[..., 2]), np.sin(arcs[..., 2])), axis=-1)
        if points.shape[0] == 0:
            inside[j0:j1] = np.inf
            continue
        squared = np.sum((p[:, :, None, :] - points[None, None, :, :]) ** 2, axis=-1)
        inside[j0:j1] = squared.min(axis=-1) - d * d
    return inside[:, 0].copy(), inside


def check_one_step_lemma(
    result: SimulationResult,
    world: World,
    until: float = math.inf,
    injected: Sequence[tuple[float, Obstacle]] = (),
) -> tuple[float, np.ndarray]:
    """Assert the one-step bound at every step and sub-step before ``until``.

    Returns the smallest slack (measured h − bound) and the replayed (N, SUB_STEPS) h.
    """
    scenario = result.scenario
    T = scenario.sim.dt
    h_samples, h_inside = replay(result, world, injected)
    # eq. (15) with exact odometry is the world-frame h of the hybrid barrier.
    finite = np.isfinite(result.h)
    np.testing.assert_allclose(h_samples[finite], result.h[finite], rtol=0, atol=1e-9)
    relaxed = result.relaxed  # "relaxed", or "recovering" with a violated row
    h = np.where(np.isfinite(result.h), result.h, 1e6)  # no points: nothing to bound
    # Step j's bound covers t_j + τ up to the next filter call; the sample at a scan
    # time belongs to the new mode, so the transition into it is not bounded.
    new_mode = np.zeros(result.steps, dtype=bool)
    new_mode[switch_indices(result)] = True
    before = result.times < until
    slack = math.inf
    for q in range(1, SUB_STEPS + 1):
        tau = T * q / SUB_STEPS
        bound = one_step_bound(h[:-1], result.inputs[:-1], tau, relaxed[:-1], scenario)
        if q < SUB_STEPS:
            measured, valid = h_inside[:-1, q], before[:-1]
        else:
            measured, valid = h_samples[1:], before[1:] & ~new_mode[1:]
        valid = valid & np.isfinite(measured)
        if not valid.any():
            continue
        gap = measured[valid] - bound[valid]
        worst = int(np.argmin(gap))
        assert gap[worst] >= -ROUNDING, (
            f"sampled-data lemma broken at step {np.flatnonzero(valid)[worst]} (τ = {tau:g} s):"
            f" h = {measured[valid][worst]:.9g} < bound {bound[valid][worst]:.9g}"
        )
        slack = min(slack, float(gap[worst]))
    return slack, h_inside


def first_inadmissible(result: SimulationResult) -> float:
    """Time of the first inadmissible switch (+inf if none): where Def. 2's premise ends."""
    bad = result.switch_times[~result.jump_admissible]
    return float(bad[0]) if bad.size else math.inf


# --------------------------------------------------------------------------- artifacts
RECORDS: dict[str, list[dict[str, Any]]] = {"property1": [], "property2": [], "property3": []}
"""What every example measured (a module global, not a fixture argument, so that hypothesis
does not print it with a failing example)."""


@pytest.fixture(scope="module", autouse=True)
def write_artifacts() -> Iterator[None]:
    """Write RECORDS to out/invariance/ when the module ends (only what was recorded)."""
    for log in RECORDS.values():
        log.clear()
    yield
    if not any(RECORDS.values()):
        return
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / "properties.json").write_text(json.dumps(summarise(RECORDS), indent=2) + "\n")
    if RECORDS["property3"]:
        (ARTIFACTS / "sampled_data_gap.md").write_text(gap_table(RECORDS["property3"]) + "\n")


def summarise(log: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    one, two = log["property1"], log["property2"]
    summary: dict[str, Any] = {"profile": settings.default.max_examples}
    if one:
        margins = [r["min_h_continuous"] + r["tol"] for r in one]
        summary["property1"] = {
            "examples": len(one),
            "with_inadmissible_jumps": sum(r["jump_violations"] > 0 for r in one),
            "with_relaxed_steps": sum(r["relaxed_steps"] > 0 for r in one),
            "collisions": sum(r["collided"] for r in one),
            "min_h_sampled": min(r["min_h"] for r in one),
            "min_h_continuous": min(r["min_h_continuous"] for r in one),
            "min_h_negative_runs": sum(r["min_h_continuous"] < 0 for r in one),
            "tol_range": [min(r["tol"] for r in one), max(r["tol"] for r in one)],
            "smallest_margin_to_tol": min(margins),
            "smallest_lemma_slack": min(r["lemma_slack"] for r in one),
        }
    if two:
        recovered = [r for r in two if r["recovery_time"] is not None]
        summary["property2"] = {
            "examples": len(two),
            "jump_values": [min(r["jump_value"] for r in two), max(r["jump_value"] for r in two)],
            "recovered": len(recovered),
            "recovery_time_median": (
                float(np.median([r["recovery_time"] for r in recovered])) if recovered else None
            ),
            "with_relaxed_steps": sum(r["relaxed_steps"] > 0 for r in two),
            "pinched": sum(r["pinch"] for r in two),
            "pinched_with_relaxed_steps": sum(r["pinch"] and r["relaxed_steps"] > 0 for r in two),
            "collisions": sum(r["collided"] for r in two),
            "largest_drop_at_later_scans": max(r["drop_at_scans"] for r in two),
        }
    summary["property3"] = gap_rows(log["property3"])
    return summary


def gap_rows(three: list[dict[str, Any]]) -> list[dict[str, Any]]:
    rows = []
    for period in sorted({r["dt"] for r in three}):
        runs = [r for r in three if r["dt"] == period]
        worst = min(runs, key=lambda r: r["min_h"])
        rows.append(
            {
                "dt": period,
                "runs": len(runs),
                "worst_min_h": worst["min_h"],
                "worst_min_h_before_bad_jump": min(r["min_h_premise"] for r in runs),
                "largest_fall_below_start": max(r["h_start"] - r["min_h"] for r in runs),
                "worst_clearance": min(r["min_clearance"] for r in runs),
                "collisions": sum(r["collided"] for r in runs),
                "runs_with_inadmissible_jumps": sum(r["jump_violations"] > 0 for r in runs),
                "runs_with_relaxed_steps": sum(r["relaxed_steps"] > 0 for r in runs),
                "worst_case": {k: worst[k] for k in ("controller", "gamma", "eps", "d")},
            }
        )
    return rows


def gap_table(three: list[dict[str, Any]]) -> str:
    lines = [
        "| control period T | runs | worst min h [m²] | worst min h before a bad jump [m²] "
        "| largest fall of h below its start [m²] | worst clearance [m] | collisions "
        "| runs with inadmissible jumps | runs relaxed |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in gap_rows(three):
        lines.append(
            f"| {row['dt'] * 1000:.0f} ms | {row['runs']} | {row['worst_min_h']:.4g} | "
            f"{row['worst_min_h_before_bad_jump']:.4g} | {row['largest_fall_below_start']:.4g} | "
            f"{row['worst_clearance']:.4f} | "
            f"{row['collisions']} | {row['runs_with_inadmissible_jumps']} | "
            f"{row['runs_with_relaxed_steps']} |"
        )
    return "\n".join(lines)


# --------------------------------------------------------------------------- Property 1
FINE = RandomScenarioConfig(
    arena=3.0,
    duration=3.0,
    dt=(0.002, 0.01),
    lidar_period=(0.05, 0.3),
    controllers=CONTROLLER_KINDS,
    start_margin=0.005,
)


@settings(max_examples=examples(1.6), phases=PHASES)
@given(case=scenarios(FINE))
def test_property1_hybrid_forward_invariance_at_fine_control_periods(
    case: RandomScenario,
) -> None:
    """Admissible jumps and T ≤ 10 ms: no collision and min_t h(p(t), t) ≥ −tol (docstring).

    Def. 2 is an implication over the switches up to t_1, so a run is checked up to its
    first inadmissible switch (the premise fails from there on); how many runs had one is
    recorded in out/invariance/properties.json.
    """
    scenario = case.scenario
    world = scenario.world()
    result = simulate(scenario, controller=case.nominal())
    assert condition_c(scenario)
    until = first_inadmissible(result)
    premise = result.times < until
    slack, h_inside = check_one_step_lemma(result, world, until)
    tol = invariance_tolerance(scenario)
    relaxed = bool(result.relaxed[premise].any())
    min_continuous = float(h_inside[premise].min()) if np.isfinite(h_inside[premise]).any() else 0.0
    if not relaxed:  # the tolerance assumes QP (14) was feasible at every step
        assert min_continuous >= -tol - ROUNDING
    assert np.all(result.clearance[premise] >= 0.0), "collision while every jump was admissible"
    event(f"{case.controller} controller")
    if result.jump_violations:
        event("an inadmissible jump (checked up to it)")
    RECORDS["property1"].append(
        {
            "controller": case.controller,
            "dt": scenario.sim.dt,
            "tol": tol,
            "min_h": result.min_h,
            "min_h_continuous": min_continuous,
            "lemma_slack": slack,
            "jump_violations": result.jump_violations,
            "relaxed_steps": result.relaxed_steps,
            "collided": result.collided,
        }
    )


# --------------------------------------------------------------------------- Property 2
INJECTION = RandomScenarioConfig(
    arena=3.0,
    obstacle_count=(0, 10),
    duration=3.0,
    dt=(0.01, 0.01),
    controllers=CONTROLLER_KINDS,
)


@settings(max_examples=examples(0.65), phases=PHASES)
@given(
    case=scenarios(INJECTION),
    dt=st.sampled_from([0.005, 0.01]),
    scan=st.integers(1, 5),
    gap_fraction=st.floats(0.05, 0.9),
    bearing=st.floats(-math.pi, math.pi),
    radius=st.floats(0.03, 0.3),
    pinch=st.one_of(st.none(), st.floats(0.05, 0.9)),
)
def test_property2_an_inadmissible_jump_is_reported_and_recovered_from(
    case: RandomScenario,
    dt: float,
    scan: int,
    gap_fraction: float,
    bearing: float,
    radius: float,
    pinch: float | None,
) -> None:
    """An obstacle appears inside d at a scan: the jump is counted, then h never decreases.

    After the jump h < 0 and QP (14) asks ḣ_i ≥ γ|h_i|³ > 0 of the violated rows. Sampled,
    that is h_{j+1} ≥ h_j − ē_j while h_j < 0 (module docstring, with (C)), on every step
    whose QP was feasible. With ``pinch`` a second obstacle appears on the opposite side, so
    moving away from one means moving towards the other: a step whose QP is infeasible (the
    bounded inputs cannot give the rates that γ|h|³ asks) is reported as relaxed
    (``result.relaxed``: status "recovering" with a violated row), which is what says why h
    may fall, and only happens while h < 0. Every step with h < 0 reads "recovering". A
    later scan of the same obstacle samples it a little differently (a jump of its own), so
    monotonicity is checked within scan intervals; the drop at later scans is recorded, as
    is whether the body touched the obstacle: inside d the guarantee d ≥ r + l no longer
    covers the body.
    """
    # The recovery of the paper's continuous-time filter (its rows ask γ|h_i|³ of the
    # violated rows, the bound below); the sampled rows of T = dt ask |h_i|/T instead.
    scenario = continuous(case.scenario.replace(sim=SimConfig(dt=dt, duration=3.0)))
    time = scan * scenario.lidar.period
    robot = scenario.robot
    injections = [
        ObstacleInjection(
            time,
            fraction * scenario.filter.safe_distance,
            bearing + (math.pi if k else 0.0),
            radius,
            nid_offset=robot.nid_offset,
            robot_radius=robot.radius,
            min_range=scenario.lidar.range_min,
        )
        for k, fraction in enumerate([gap_fraction] if pinch is None else [gap_fraction, pinch])
    ]

    def appear(t: float, state: np.ndarray) -> list[Obstacle]:
        return [obstacle for injection in injections for obstacle in injection(t, state)]

    # The static world of Def. 2: an obstacle that appears is not a moving one (no estimate).
    result = simulate(
        scenario, controller=case.nominal(), obstacle_events=appear, use_velocities=False
    )
    placed = [injection.placed for injection in injections if injection.placed is not None]
    if not placed:
        assert result.final_time < time  # the run ended first (the last waypoint reached)
        event("the run ended before the injection")
        return
    at = int(np.flatnonzero(np.isclose(result.switch_times, time, atol=1e-9))[0])
    # The jump at the injection scan: recorded, inadmissible, and h there is its value.
    assert not result.jump_admissible[at]
    assert result.jump_values[at] < 0.0
    assert result.jump_violations >= 1
    j0 = int(np.flatnonzero(np.isclose(result.times, time, atol=1e-9))[0])
    assert result.h[j0] == pytest.approx(result.jump_values[at], abs=1e-12)
    # The one-step lemma holds whatever the premise; with (C) it gives the monotonicity.
    assert condition_c(scenario)
    check_one_step_lemma(result, scenario.world(), injected=[(time, o) for o in placed])
    relaxed = result.relaxed
    assert np.all(result.h[relaxed] < 0.0), "QP (14) is feasible (u = 0) whenever h ≥ 0"
    negative = result.h < 0.0
    assert all(result.statuses[j] == "recovering" for j in np.flatnonzero(negative))
    assert result.recovering_steps == np.count_nonzero(negative)
    starts = set(switch_indices(result).tolist())
    gaps = per_step_gap(result.inputs, scenario)
    recovery = None
    drop_at_scans = 0.0
    for j in range(j0, result.steps - 1):
        if result.h[j] >= 0.0:
            recovery = float(result.times[j] - time)
            break
        if j + 1 in starts:
            drop_at_scans = max(drop_at_scans, float(result.h[j] - result.h[j + 1]))
            continue
        if not relaxed[j]:
            assert result.h[j + 1] >= result.h[j] - gaps[j] - ROUNDING, (
                f"h decreased at t = {result.times[j]:.3f} s while h < 0: "
                f"{result.h[j]:.6g} → {result.h[j + 1]:.6g}"
            )
    event("recovered (h ≥ 0 again)" if recovery is not None else "still recovering at the end")
    if result.relaxed_steps:
        event("relaxed steps (QP infeasible under the input bounds)")
    RECORDS["property2"].append(
        {
            "controller": case.controller,
            "pinch": pinch is not None,
            "jump_value": float(result.jump_values[at]),
            "recovery_time": recovery,
            "relaxed_steps": result.relaxed_steps,
            "collided": result.collided,
            "drop_at_scans": drop_at_scans,
        }
    )


# --------------------------------------------------------------------------- Property 3
COARSE = RandomScenarioConfig(
    arena=3.0,
    duration=10.0,
    lidar_period=(0.2, 0.2),
    controllers=CONTROLLER_KINDS,
    start_margin=0.0,  # the start may be on the boundary h = 0: where a hold hurts most
)


@pytest.mark.parametrize("dt", [0.05, 0.1, 0.15, 0.2])
def test_property3_sampled_data_gap_at_coarse_control_periods(dt: float) -> None:
    """A counter-example hunt: at T = 50–200 ms hypothesis steers towards the lowest min h.

    The violations are recorded (out/invariance/sampled_data_gap.md), not asserted: Thm. 1
    needs u(t) from QP (14) at every instant and says nothing about a 200 ms hold. What is
    asserted is the one-step lemma, which holds for any T.
    """

    @settings(max_examples=examples(0.25), phases=PHASES)
    @given(case=scenarios(COARSE.replace(dt=(dt, dt))))
    def hunt(case: RandomScenario) -> None:
        # The gap is the paper's continuous-time filter's (control_period = "none"); the
        # simulator's default T = dt closes it (the test below).
        scenario = continuous(case.scenario)
        result = simulate(scenario, controller=case.nominal())
        until = first_inadmissible(result)
        check_one_step_lemma(result, scenario.world())
        premise = result.times < until
        target(-result.min_h, label="violation of h ≥ 0 [m²]")
        RECORDS["property3"].append(
            {
                "dt": dt,
                "controller": case.controller,
                "gamma": scenario.filter.gamma,
                "eps": scenario.filter.eps,
                "d": scenario.filter.safe_distance,
                "min_h": result.min_h,
                "h_start": float(result.h[0]),
                # Empty when the very first scan is inadmissible (a surface inside range_min
                # at the start reads −inf since REP 117 handling, an obstacle at range_min).
                "min_h_premise": float(np.min(result.h[premise])) if premise.any() else math.nan,
                "min_clearance": result.min_clearance,
                "collided": result.collided,
                "jump_violations": result.jump_violations,
                "relaxed_steps": result.relaxed_steps,
            }
        )

    hunt()


def continuous(scenario: Scenario) -> Scenario:
    """``scenario`` with the continuous-time filter of the paper (``control_period = 0``)."""
    return scenario.replace(filter=dataclasses.replace(scenario.filter, control_period=0.0))


@pytest.mark.parametrize("dt", [0.05, 0.2])
def test_property3_the_sampled_data_filter_keeps_h_between_the_steps(dt: float) -> None:
    """With the default control period T = dt (:mod:`hnbf.core.sampled`), h ≥ 0 holds at every
    step and at every sub-step of the held command while every jump is admissible and every QP
    feasible: the gap of the test above is closed, at the same coarse periods."""

    @settings(max_examples=examples(0.1), phases=PHASES)
    @given(case=scenarios(COARSE.replace(dt=(dt, dt))))
    def hunt(case: RandomScenario) -> None:
        scenario = case.scenario
        assert scenario.control_period == dt
        result = simulate(scenario, controller=case.nominal())
        until = first_inadmissible(result)
        premise = result.times < until
        target(-result.min_h, label="violation of h ≥ 0 [m²]")
        if not premise.any() or not np.isfinite(result.h[0]) or result.h[0] < 0.0:
            return  # no premise: an inadmissible first scan or a start inside d
        if result.relaxed[premise].any():
            event("a relaxed step before the first inadmissible jump")
            return
        _, h_inside = replay(result, scenario.world(), ())
        inside = h_inside[premise[: h_inside.shape[0]]]
        finite = inside[np.isfinite(inside)]
        assert finite.size == 0 or finite.min() >= -ROUNDING, (
            f"h < 0 inside a held step: {finite.min():.3g} m² (T = {dt} s)"
        )
        assert np.all(result.h[premise][np.isfinite(result.h[premise])] >= -ROUNDING)

    hunt()


# --------------------------------------------------------------------------- the oracle
def test_the_lemma_rejects_a_filter_that_approaches_faster_than_its_alpha_allows() -> None:
    """The one-step lemma can fail: a run filtered with γ = 100 breaks the bound for γ = 1.

    The robot charges a wall; with the larger γ it is allowed to approach faster, which
    the bound computed for α(h) = h³ must reject (while it accepts the run's own γ).
    """
    wall = Scenario.from_dict(
        {
            "robot": {"start": [0.0, 0.0, 0.0], "max_speed": 0.22, "max_turn_rate": 2.84},
            "controller": {"waypoints": [[2.0, 0.0]]},
            "filter": {"gamma": 100.0},
            "sim": {"dt": 0.01, "duration": 4.0},
            "obstacles": [
                {"kind": "polygon", "vertices": [[0.6, -1], [0.7, -1], [0.7, 1], [0.6, 1]]}
            ],
        },
        source="wall",
    )
    charge = ChargeNearestObstacle(wall.world(), 0.05, 0.22, 2.84)
    result = simulate(wall, controller=charge)
    check_one_step_lemma(result, wall.world())
    slow = wall.replace(filter=dataclasses.replace(wall.filter, gamma=1.0))
    with pytest.raises(AssertionError, match="sampled-data lemma broken"):
        check_one_step_lemma(dataclasses.replace(result, scenario=slow), wall.world())


def test_a_priori_tolerance_matches_the_worked_example() -> None:
    """tol = ⌈P/T⌉ v̄_p ω̄ T² (d + 4 v̄_p T/3) ≈ 7.24e-4 m² for T = 10 ms, P = 0.2 s, d = 0.35 m,
    l = 0.1 m (docs/reliability.md), its pieces taken from the library: T, P, d and the
    bounds as the scenario reads them, ⌈P/T⌉ as the held steps between two scans of the
    simulator, v̄_p as the largest point speed of the library's NID map over the input box."""
    scenario = Scenario.from_dict(
        {
            "robot": {
                "start": [0.0, 0.0, 0.0],
                "radius": 0.15,
                "nid_offset": 0.1,
                "max_speed": 0.22,
                "max_turn_rate": 2.84,
            },
            "controller": {"waypoints": [[1.0, 0.0]]},
            "filter": {"safe_distance": 0.35, "eps": 0.01, "gamma": 500.0},
            "sim": {"duration": 1.0},
            "obstacles": [{"kind": "circle", "center": [3.0, 0.0], "radius": 0.2}],
        },
        source="example",
    )
    robot, T, d = scenario.robot, scenario.sim.dt, scenario.filter.safe_distance
    assert robot.max_speed is not None
    assert robot.max_turn_rate is not None
    result = simulate(scenario)
    scan_steps = np.searchsorted(result.times, result.switch_times - 1e-12)
    held = int(np.diff(scan_steps).max())  # control steps of one held scan interval
    nid = NearIdentityDiffeomorphism(robot.nid_offset)
    corners = [(v, w) for v in (-robot.max_speed, robot.max_speed)
               for w in (-robot.max_turn_rate, robot.max_turn_rate)]  # fmt: skip
    v_p = max(
        float(np.linalg.norm(nid.to_point_velocity(u, theta)))
        for u in corners
        for theta in np.linspace(-math.pi, math.pi, 7)
    )
    tol = held * v_p * robot.max_turn_rate * T**2 * (d + 4.0 * v_p * T / 3.0)
    assert (held, T, scenario.lidar.period) == (20, 0.01, 0.2)
    assert invariance_tolerance(scenario) == pytest.approx(tol, rel=1e-12)
    assert tol == pytest.approx(7.24e-4, abs=0.005e-4)
    assert condition_c(scenario)  # the tightest corner of the drawn ranges


@pytest.mark.parametrize("control_period", ["none", "dt"])
@pytest.mark.parametrize("gamma", [148.4131591025766, 403.4287934927351])
def test_the_relaxation_survives_an_obstacle_appearing_next_to_p(
    gamma: float, control_period: str
) -> None:
    """Regression: the shrunk counter-example of Property 2 (thorough profile).

    A 25 cm circle appears 1.7 cm from p while the robot charges it: every almost-active row
    asks for more than the input bounds give, and the relaxation of QP (14) used to raise a
    SolverError instead of returning the least-violation command.
    """
    walls = [[[-1.5, -1.5], [1.5, -1.5]], [[1.5, -1.5], [1.5, 1.5]], [[1.5, 1.5], [-1.5, 1.5]]]
    walls.append([[-1.5, 1.5], [-1.5, -1.5]])
    l, r = 0.09375, 0.125
    scenario = Scenario.from_dict(
        {
            "robot": {
                "start": [0.0, 0.0, 0.0],
                "radius": r,
                "nid_offset": l,
                "max_speed": 0.22,
                "max_turn_rate": 2.84,
            },
            "controller": {"waypoints": [[0.0, 0.0]]},
            "lidar": {"range_min": 0.109375},
            "filter": {
                "safe_distance": 0.3125,
                "gamma": gamma,
                "eps": 0.5,
                "control_period": control_period,
            },
            "sim": {"dt": 0.005, "duration": 3.0},
            "obstacles": [{"kind": "segment", "points": wall} for wall in walls],
        },
        source="relaxation",
    )
    injection = ObstacleInjection(
        0.2, 0.0546875 * 0.3125, 0.0, 0.25, nid_offset=l, robot_radius=r, min_range=0.109375
    )
    charge = ChargeNearestObstacle(scenario.world(), l, 0.22, 2.84)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # clarabel: "AlmostSolved"
        result = simulate(
            scenario, controller=charge, obstacle_events=injection, use_velocities=False
        )
    assert result.relaxed_steps > 0
    # Every relaxation happens inside d (h < 0), where the status reads "recovering".
    assert np.all(result.h[result.relaxed] < 0.0)
    assert {result.statuses[j] for j in np.flatnonzero(result.relaxed)} == {"recovering"}
    assert result.recovering_steps >= result.relaxed_steps
    assert np.all(np.abs(result.inputs[:, 0]) <= 0.22 + 1e-9)
    assert np.all(np.abs(result.inputs[:, 1]) <= 2.84 + 1e-9)
