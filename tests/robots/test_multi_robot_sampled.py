"""MultiRobotFilter at the real control rate: the sampled rows (control_period, latency), the
received positions' age, non-cooperative robots and per-robot input bounds, in closed loops
with the command held between samples (exact unicycle integration) and positions delivered
late; true distances are checked at ten points of every held interval."""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from hnbf import DimensionError, InvalidParameterError, JumpWarning
from hnbf.robots.multi_robot import MultiRobotFilter

TURTLEBOT = ((-0.22, -2.84), (0.22, 2.84))
"""TurtleBot3-like bounds on (v [m/s], ω [rad/s])."""
L = 0.05
DT = 0.02
"""Control period T [s]: 50 Hz."""
LATENCY = 0.01
"""τ [s] from the measurement to the start of the held command."""
SUBSTEPS = 10
"""Points at which the true distances are checked per control period (2 ms apart)."""


def _advance(x: np.ndarray, u: np.ndarray, dt: float, unicycle: bool) -> np.ndarray:
    """x after ``dt`` under the held u: exact for the unicycle (arcs) and for ẋ = u."""
    if not unicycle:
        return x + dt * u
    v, w = u[:, 0], u[:, 1]
    theta = x[:, 2]
    after = theta + w * dt
    turning = np.abs(w) > 1e-9
    safe = np.where(turning, w, 1.0)
    dx = np.where(turning, v / safe * (np.sin(after) - np.sin(theta)), v * dt * np.cos(theta))
    dy = np.where(turning, -v / safe * (np.cos(after) - np.cos(theta)), v * dt * np.sin(theta))
    return np.column_stack((x[:, 0] + dx, x[:, 1] + dy, after))


@dataclass
class Run:
    """What a closed loop measured."""

    collisions: set[tuple[int, int]] = field(default_factory=set)
    """Pairs (i < j) whose true distance fell below d_ij at some checked instant."""
    min_gap: float = math.inf
    """min over checked instants and pairs of ‖p_i − p_j‖ − d_ij [m]."""
    dishonest: int = 0
    """Robot-steps with status "optimal" or "unconstrained" while the robot's true pair h < 0."""
    outside: int = 0
    """Robot-steps with true pair h < 0 at the filter call."""
    statuses: dict[str, int] = field(default_factory=dict)
    progress: float = 0.0
    """Mean fraction of the way to the goal covered."""
    rushing_gap: float = math.inf
    """min of ‖p_0 − p_j‖ − d_0j over checked instants when robot 0 rushes [m]."""


def swap(
    n: int,
    *,
    unicycle: bool = True,
    control_period: float | None = DT,
    latency: float | None = LATENCY,
    delays: tuple[float, float] = (0.1, 0.3),
    seconds: float = 10.0,
    radius: float | None = None,
    safe_distance: float = 0.1,
    seed: int = 0,
    cooperative: np.ndarray | None = None,
    input_bounds: Any = None,
    mode: str = "decentralized",
    rushing: int | None = None,
    rushing_speed: float = 0.0,
    gamma: float = 100.0,
) -> Run:
    """N robots on a circle swap to the antipodes under one MultiRobotFilter.

    Positions are sent at 10 Hz and delivered ``delays`` s late (uniform; a message older
    than the last delivered one is dropped), ``communicate(positions at send time, send
    time)`` at delivery; the filter runs at 50 Hz and each command is held for DT after the
    simulated latency. Robot ``rushing`` (if any) ignores the filter and drives straight to
    its goal at ``rushing_speed`` (single integrator)."""
    rng = np.random.default_rng(seed)
    d_pair = 2.0 * safe_distance
    if radius is None:  # initial spacing 1.5 d_ij along the circle
        radius = max(1.0, 1.5 * d_pair * n / (2.0 * math.pi))
    angles = 2.0 * math.pi * (np.arange(n) + rng.uniform(-0.1, 0.1, n)) / n
    start = radius * np.column_stack((np.cos(angles), np.sin(angles)))
    goal = -start
    if input_bounds is None:
        input_bounds = TURTLEBOT if unicycle else ((-0.5, -0.5), (0.5, 0.5))
    flt = MultiRobotFilter(
        n, dynamics="unicycle" if unicycle else "single_integrator", nid_offset=L,
        safe_distance=safe_distance, gamma=gamma, input_bounds=input_bounds, mode=mode,  # type: ignore[arg-type]
        control_period=control_period, latency=latency, cooperative=cooperative,
    )  # fmt: skip
    lower = np.broadcast_to(np.asarray(input_bounds[0], dtype=float), (n, 2))
    upper = np.broadcast_to(np.asarray(input_bounds[1], dtype=float), (n, 2))
    if unicycle:
        x = np.column_stack((start - L * np.column_stack((np.cos(angles + math.pi),
                             np.sin(angles + math.pi))), angles + math.pi))  # fmt: skip
    else:
        x = start.copy()
    iu, ju = np.triu_indices(n, 1)
    d = flt.pair_distance[iu, ju]
    run = Run()
    steps = round(seconds / DT)
    tau = 0.0 if latency is None else latency
    switch = round(tau / DT * SUBSTEPS)
    u_prev = np.zeros((n, 2))
    outbox: list[tuple[float, float, np.ndarray]] = []  # (delivery, send, positions)
    flt.communicate(flt.points_of(x), 0.0)
    last_sent = 0.0
    for k in range(steps):
        t = k * DT
        p = flt.points_of(x)
        if k % 5 == 0 and k > 0:  # 10 Hz
            outbox.append((t + rng.uniform(*delays), t, p.copy()))
        outbox.sort(key=lambda item: item[0])
        while outbox and outbox[0][0] <= t + 1e-12:
            _, sent, positions = outbox.pop(0)
            if sent > last_sent:
                flt.communicate(positions, sent)
                last_sent = sent
        error = goal - p
        if unicycle:
            c, s = np.cos(x[:, 2]), np.sin(x[:, 2])
            u_nom = np.column_stack((c * error[:, 0] + s * error[:, 1],
                                     (-s * error[:, 0] + c * error[:, 1]) / L))  # fmt: skip
        else:
            u_nom = error.copy()
        if rushing is not None:
            direction = error[rushing] / max(float(np.linalg.norm(error[rushing])), 1e-9)
            u_nom[rushing] = rushing_speed * direction
        u_nom = np.clip(u_nom, lower, upper)
        result = flt.filter(x, u_nom, time=t)
        u = result.u.copy()
        if rushing is not None:
            u[rushing] = u_nom[rushing]  # it ignores the filter, whatever the filter says
        status = result.status
        for name in status.tolist():
            run.statuses[name] = run.statuses.get(name, 0) + 1
        gaps = np.linalg.norm(p[:, None] - p[None, :], axis=2)
        h = gaps**2 - flt.pair_distance**2
        np.fill_diagonal(h, math.inf)
        out = h.min(axis=1) < 0.0
        run.outside += int(out.sum())
        run.dishonest += int((out & np.isin(status, ["optimal", "unconstrained"])).sum())
        for m in range(SUBSTEPS):  # the true distances at every 2 ms
            x = _advance(x, u_prev if m < switch else u, DT / SUBSTEPS, unicycle)
            q = flt.points_of(x)
            gap = np.linalg.norm(q[iu] - q[ju], axis=1) - d
            run.min_gap = min(run.min_gap, float(gap.min()))
            if rushing is not None:
                run.rushing_gap = min(run.rushing_gap, float(gap[iu == rushing].min()))
            for index in np.flatnonzero(gap < 0.0).tolist():
                run.collisions.add((int(iu[index]), int(ju[index])))
        u_prev = u
    travelled = 1.0 - np.linalg.norm(goal - flt.points_of(x), axis=1) / (2.0 * radius)
    run.progress = float(travelled.mean())
    return run


# ---------------------------------------------------------------------- closed loops
@pytest.mark.parametrize(("n", "radius", "seconds"), [(20, 1.3, 12.0), (50, 2.4, 14.0)])
def test_decentralized_swaps_with_late_positions_never_collide(
    n: int, radius: float, seconds: float
) -> None:
    """TurtleBot-like unicycles swap to the antipodes; positions at 10 Hz arrive 0.1–0.3 s
    late, control at 50 Hz with control_period=0.02 and latency=0.01: no pair ever closer
    than d_ij at any 2 ms instant, every jump admissible (a JumpWarning is an error here),
    and no robot reads "optimal" or "unconstrained" while its true pair h is negative."""
    run = swap(n, radius=radius, seconds=seconds)
    assert run.collisions == set()
    assert run.min_gap > 0.0
    assert run.dishonest == 0
    assert run.progress > 0.1  # they do move toward their goals, not only stop


@pytest.mark.filterwarnings("ignore::hnbf.errors.JumpWarning")
def test_the_continuous_filter_collides_in_the_same_loop() -> None:
    """The control: the same loop with control_period=None (no margin, no message age)."""
    run = swap(20, radius=1.3, seconds=12.0, control_period=None, latency=None)
    assert len(run.collisions) >= 3
    assert run.dishonest > 0  # "optimal" while inside a pair


def _rushing_fleet(n: int) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    lower, upper = np.full((n, 2), -0.5), np.full((n, 2), 0.5)
    lower[0], upper[0] = -0.35, 0.35  # robot 0 is slower than the others in every direction
    cooperative = np.ones(n, dtype=bool)
    cooperative[0] = False
    return cooperative, (lower, upper)


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_a_non_cooperative_robot_is_avoided(mode: str) -> None:
    """Robot 0 ignores the filter and drives straight through the swap at 0.35 m/s (its
    speed limit); the 19 others (|u_k| ≤ 0.5 m/s, so at least 0.5 m/s in every direction,
    ≥ its speed bound V_0 = 0.35√2) avoid it: no collision at all."""
    cooperative, bounds = _rushing_fleet(20)
    run = swap(20, unicycle=False, radius=1.3, seconds=8.0, cooperative=cooperative,
               input_bounds=bounds, rushing=0, rushing_speed=0.35, mode=mode)  # fmt: skip
    assert run.collisions == set()
    assert run.rushing_gap > 0.0
    assert run.dishonest == 0


@pytest.mark.filterwarnings("ignore::hnbf.errors.JumpWarning")
def test_a_robot_that_ignores_the_continuous_filter_hits_the_others() -> None:
    """The control: the same rushing robot, undeclared (every robot takes half of each
    pair row, the continuous filter): the others collide with it."""
    run = swap(20, unicycle=False, radius=1.3, seconds=8.0, control_period=None,
               latency=None, input_bounds=((-0.5, -0.5), (0.5, 0.5)), rushing=0,
               rushing_speed=0.35, mode="centralized")  # fmt: skip
    assert sum(1 for pair in run.collisions if 0 in pair) >= 3
    assert run.rushing_gap < 0.0


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_a_mixed_fleet_keeps_each_robot_in_its_own_bounds(mode: str) -> None:
    """Per-robot (N, 2) bounds: four TurtleBots and four slower robots (v ≤ 0.1 m/s,
    ω ≤ 1 rad/s) swap without a collision, and every command lies in its robot's bounds."""
    n = 8
    lower = np.tile(np.array(TURTLEBOT[0]), (n, 1))
    upper = np.tile(np.array(TURTLEBOT[1]), (n, 1))
    lower[1::2], upper[1::2] = (-0.1, -1.0), (0.1, 1.0)
    flt = MultiRobotFilter(n, nid_offset=L, safe_distance=0.1, input_bounds=(lower, upper),
                           mode=mode, control_period=DT)  # type: ignore[arg-type]  # fmt: skip
    assert flt._speed[1] == pytest.approx(math.hypot(0.1, L * 1.0))
    angles = 2 * math.pi * np.arange(n) / n
    x = np.column_stack((0.3 * np.cos(angles), 0.3 * np.sin(angles), angles + math.pi))
    result = flt.filter(x, np.tile([0.3, 3.0], (n, 1)))
    assert (result.u >= lower - 1e-9).all()
    assert (result.u <= upper + 1e-9).all()
    run = swap(n, radius=0.6, seconds=6.0, input_bounds=(lower, upper), mode=mode)
    assert run.collisions == set()
    assert run.dishonest == 0


def test_bad_per_robot_bounds_raise_typed_errors() -> None:
    ok = np.zeros((3, 2))
    with pytest.raises(DimensionError, match=r"input_bounds lower: got shape \(3, 3\)"):
        MultiRobotFilter(3, input_bounds=(np.zeros((3, 3)), ok))
    with pytest.raises(DimensionError, match=r"input_bounds lower: got shape \(2,\).*\(3, 2\)"):
        MultiRobotFilter(3, input_bounds=(np.zeros(2), ok))
    upper = np.ones((3, 2))
    upper[1, 0] = -1.0
    with pytest.raises(InvalidParameterError, match=r"robots \[1\] have lower > upper"):
        MultiRobotFilter(3, input_bounds=(ok, upper))
    with pytest.raises(InvalidParameterError, match="NaN"):
        MultiRobotFilter(3, input_bounds=(np.full((3, 2), math.nan), upper))


@pytest.mark.parametrize(
    ("kwargs", "error", "match"),
    [
        ({"control_period": 0.02}, InvalidParameterError, "input_bounds: robots"),
        ({"cooperative": [True, False]}, InvalidParameterError, "non-cooperative"),
        ({"cooperative": [True, True, False]}, DimensionError, "cooperative: got shape"),
        ({"cooperative": [1, 0]}, InvalidParameterError, "expected booleans"),
        ({"latency": 0.01}, InvalidParameterError, "without a control_period"),
        ({"control_period": 0.0, "input_bounds": TURTLEBOT}, InvalidParameterError,
         "control_period"),
        ({"control_period": 0.02, "latency": -1.0, "input_bounds": TURTLEBOT},
         InvalidParameterError, "latency"),
    ],
)  # fmt: skip
def test_sampled_parameters_are_validated(kwargs: dict[str, Any], error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        MultiRobotFilter(2, **kwargs)


def test_communicate_warns_on_an_inadmissible_jump() -> None:
    flt = MultiRobotFilter(2, dynamics="single_integrator", safe_distance=0.1,
                           mode="decentralized")  # fmt: skip
    flt.communicate(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.0)
    with pytest.warns(JumpWarning, match=r"robot [01]'s jump at τ = 0.1 s .* = -0.03 m²") as caught:
        jumps = flt.communicate(np.array([[0.0, 0.0], [0.1, 0.0]]), 0.1)
    assert [jump.admissible for jump in jumps] == [False, False]
    assert len(caught) == 2  # one per robot, each naming it and its h


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_a_robot_inside_a_pair_is_recovering(mode: str) -> None:
    """h_i < 0 at the call: "recovering", never "optimal", "unconstrained" or "relaxed"."""
    flt = MultiRobotFilter(3, dynamics="single_integrator", safe_distance=0.2, mode=mode,
                           input_bounds=((-0.5, -0.5), (0.5, 0.5)), control_period=DT)  # fmt: skip
    x = np.array([[0.0, 0.0], [0.3, 0.0], [5.0, 0.0]])
    result = flt.filter(x, np.zeros((3, 2)))
    assert result.h[0] < 0.0
    assert result.h[1] < 0.0
    # The pair (0, 1) asks h to rise by 0.07 m² within one period: infeasible, relaxed,
    # still "recovering". Robot 2's composite is its pair with robot 1 (almost active for
    # it): its own QP is "optimal"; centralized it shares the relaxed QP of robot 1.
    third = "optimal" if mode == "decentralized" else "relaxed"
    assert result.status.tolist() == ["recovering", "recovering", third]
    assert result.u[0, 0] < 0.0 < result.u[1, 0]  # they push apart


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_none_keeps_the_continuous_filter(mode: str) -> None:
    """control_period=None, latency=None, cooperative=None is today's filter exactly."""
    rng = np.random.default_rng(3)
    x = np.column_stack((rng.uniform(-1, 1, (8, 2)), rng.uniform(-3, 3, 8)))
    u_nom = np.column_stack((rng.uniform(-0.3, 0.3, 8), rng.uniform(-3, 3, 8)))
    plain = MultiRobotFilter(8, input_bounds=TURTLEBOT, mode=mode)  # type: ignore[arg-type]
    explicit = MultiRobotFilter(8, input_bounds=TURTLEBOT, mode=mode,  # type: ignore[arg-type]
                                control_period=None, latency=None, cooperative=None)  # fmt: skip
    a, b = plain.filter(x, u_nom), explicit.filter(x, u_nom)
    assert np.array_equal(a.u, b.u)
    assert a.status.tolist() == b.status.tolist()
    assert not explicit._robust


def test_a_non_cooperative_robot_keeps_its_nominal_and_takes_no_half() -> None:
    """Robot 1 ignores the filter: its command is u_nom ("unconstrained"); robot 0 takes
    the whole pair row against it, with 2 ‖p_0 − p_1‖ V_1 for its worst-case motion."""
    bounds = ((-0.5, -0.5), (0.5, 0.5))
    flt = MultiRobotFilter(2, dynamics="single_integrator", safe_distance=0.1, gamma=10.0,
                           input_bounds=bounds, cooperative=[True, False])  # fmt: skip
    x = np.array([[0.0, 0.0], [0.7, 0.0]])
    u_nom = np.array([[0.5, 0.0], [-0.5, 0.0]])
    result = flt.filter(x, u_nom)
    assert result.status.tolist() == ["optimal", "unconstrained"]
    np.testing.assert_array_equal(result.u[1], u_nom[1])
    h = 0.49 - 0.04
    V1 = math.hypot(0.5, 0.5)
    # 2 (p_0 − p_1)ᵀ u_0 ≥ −α(h) + 2 ‖p_0 − p_1‖ V_1: −1.4 u_0x ≥ −10 h³ + 1.4 V_1.
    assert result.u[0, 0] == pytest.approx((10 * h**3 - 1.4 * V1) / 1.4, abs=1e-7)
    assert result.u[0, 1] == pytest.approx(0.0, abs=1e-9)


def test_decentralized_rows_cover_the_messages_age() -> None:
    """The other robot may have moved a·V_j since its message: the pair's value is the lower
    bound (‖p_i − p̂_j‖ − a V_j)² − d², and the time is required to know a."""
    bounds = ((-0.5, -0.5), (0.5, 0.5))
    flt = MultiRobotFilter(2, dynamics="single_integrator", safe_distance=0.1,
                           input_bounds=bounds, mode="decentralized", control_period=DT,
                           max_message_age=None)  # fmt: skip
    x = np.array([[0.0, 0.0], [1.0, 0.0]])
    flt.communicate(x, 0.0)
    V = math.hypot(0.5, 0.5)
    result = flt.filter(x, np.zeros((2, 2)), time=0.3)
    assert result.h[0] == pytest.approx((1.0 - 0.3 * V) ** 2 - 0.04)
    with pytest.raises(InvalidParameterError, match="messages' age"):
        flt.filter(x, np.zeros((2, 2)))


def test_an_obstacle_row_carries_the_sampled_margin() -> None:
    """A single integrator 0.5 m from a point: with Θ = T + τ, r' = ‖q‖ + Θ V,
    S = 2 r' V, M⁻ = 0 (A = 0) and M× = 2 V², the row 2 qᵀu ≥ −D reads
    u_x ≤ D = min(α(h), (h − τS)/T) − 2 τ V²."""
    bounds = ((-0.5, -0.5), (0.5, 0.5))
    flt = MultiRobotFilter(1, dynamics="single_integrator", safe_distance=0.1, gamma=1.0,
                           input_bounds=bounds, control_period=DT, latency=LATENCY)  # fmt: skip
    result = flt.filter(np.zeros((1, 2)), np.array([[0.5, 0.0]]), points=[np.array([[0.5, 0.0]])])
    h = 0.25 - 0.01
    V = math.hypot(0.5, 0.5)
    S = 2.0 * (0.5 + (DT + LATENCY) * V) * V
    D = min(h**3, (h - LATENCY * S) / DT) - 2.0 * LATENCY * V * V
    # 2 qᵀu with q = p − m = (−0.5, 0): −u_x ≥ −D.
    assert result.u[0, 0] == pytest.approx(D, abs=1e-9)
    assert result.status.tolist() == ["optimal"]
    continuous = MultiRobotFilter(1, dynamics="single_integrator", safe_distance=0.1,
                                  gamma=1.0, input_bounds=bounds)  # fmt: skip
    plain = continuous.filter(np.zeros((1, 2)), np.array([[0.5, 0.0]]),
                              points=[np.array([[0.5, 0.0]])])  # fmt: skip
    assert plain.u[0, 0] == pytest.approx(h**3, abs=1e-9)  # the margin is the difference


@pytest.mark.parametrize("unicycle", [True, False])
def test_one_held_interval_keeps_every_true_pair_apart(unicycle: bool) -> None:
    """The theorem, one step at a time: three robots near contact act on positions up to
    0.4 s old, each of the others anywhere within a·V_j of where it was received; during
    the latency the previous commands (any admissible ones) still act, then the filtered
    commands are held for T. Whenever the true h ≥ 0 at the start of the held interval (the
    premise) and no QP was relaxed, the true distances stay ≥ d_ij at every 1 ms of it."""
    rng = np.random.default_rng(11)
    n, d = 3, 0.2
    bounds = TURTLEBOT if unicycle else ((-0.5, -0.5), (0.5, 0.5))
    lower, upper = np.array(bounds[0]), np.array(bounds[1])
    checked, closest = 0, math.inf
    for trial in range(800):
        flt = MultiRobotFilter(
            n, dynamics="unicycle" if unicycle else "single_integrator", nid_offset=L,
            safe_distance=d / 2, input_bounds=bounds, mode="decentralized",
            control_period=DT, latency=LATENCY,
        )  # fmt: skip
        V = flt._speed[0]
        age = rng.uniform(0.0, 0.4)
        sent = rng.uniform(-0.25, 0.25, (n, 2))
        shift = rng.normal(size=(n, 2))
        shift *= (age * V * rng.uniform(0, 1, n) / np.linalg.norm(shift, axis=1))[:, None]
        now = sent + shift  # the true points at t_k
        if unicycle:
            theta = rng.uniform(-math.pi, math.pi, n)
            x = np.column_stack((now - L * np.column_stack((np.cos(theta), np.sin(theta))),
                                 theta))  # fmt: skip
        else:
            x = now.copy()
        gaps = np.linalg.norm(now[:, None] - now[None, :], axis=2) + 10 * np.eye(n)
        if gaps.min() < d:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", JumpWarning)
            flt.communicate(sent, 0.0)
        u_nom = rng.uniform(lower, upper, (n, 2))
        result = flt.filter(x, u_nom, time=age)
        if not set(result.status.tolist()) <= {"optimal", "unconstrained"}:
            continue
        previous = rng.uniform(lower, upper, (n, 2))
        state = _advance(x, previous, LATENCY, unicycle)
        p = flt.points_of(state)
        start = np.linalg.norm(p[:, None] - p[None, :], axis=2) + 10 * np.eye(n)
        if start.min() < d:
            continue  # the premise h(t_k + τ) ≥ 0 fails: nothing is claimed
        checked += 1
        closest = min(closest, float(start.min()) - d)
        for _ in range(20):
            state = _advance(state, result.u, DT / 20, unicycle)
            p = flt.points_of(state)
            gap = np.linalg.norm(p[:, None] - p[None, :], axis=2) + 10 * np.eye(n)
            assert gap.min() >= d - 1e-12, (trial, gap.min())
    assert checked >= 25
    assert closest < 0.03  # some intervals start within 3 cm of contact


def _chase(state: np.ndarray, u: np.ndarray, dt: float, speed: float) -> np.ndarray:
    """Robots 0 and 1 (single integrators) under u; robot 2's point at ``speed`` straight at
    the nearer of them."""
    out = state + dt * u
    target = out[:2][np.argmin(np.linalg.norm(out[:2] - state[2], axis=1))]
    heading = target - state[2]
    out[2] = state[2] + dt * speed * heading / max(float(np.linalg.norm(heading)), 1e-12)
    return out


@pytest.mark.parametrize("mode", ["decentralized", "centralized"])
def test_one_held_interval_against_a_robot_that_chases(mode: str) -> None:
    """Robot 2 ignores the filter and its point moves at its full speed bound V_2 straight at
    the nearest other robot, re-aimed every 1 ms (during the latency too); positions are up
    to 0.4 s old in the decentralized mode. Whenever the premise holds and no QP is
    relaxed, robots 0 and 1 keep every true pair distance ≥ d_ij."""
    rng = np.random.default_rng(5)
    n, d = 3, 0.2
    lower, upper = np.full((n, 2), -0.5), np.full((n, 2), 0.5)
    lower[2], upper[2] = -0.3, 0.3
    checked, closest = 0, math.inf
    for _ in range(900):
        flt = MultiRobotFilter(
            n, dynamics="single_integrator", safe_distance=d / 2, mode=mode,  # type: ignore[arg-type]
            input_bounds=(lower, upper), control_period=DT, latency=LATENCY,
            cooperative=[True, True, False],
        )  # fmt: skip
        V = flt._speed
        age = rng.uniform(0.0, 0.4) if mode == "decentralized" else 0.0
        sent = rng.uniform(-0.3, 0.3, (n, 2))
        shift = rng.normal(size=(n, 2))
        shift *= (age * V * rng.uniform(0, 1, n) / np.linalg.norm(shift, axis=1))[:, None]
        x = sent + shift
        gaps = np.linalg.norm(x[:, None] - x[None, :], axis=2) + 10 * np.eye(n)
        if gaps.min() < d:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", JumpWarning)
            flt.communicate(sent, 0.0)
        result = flt.filter(x, rng.uniform(lower, upper), time=age)
        if not set(result.status.tolist()) <= {"optimal", "unconstrained"}:
            continue
        previous = rng.uniform(lower, upper)
        state = x
        for _ in range(10):
            state = _chase(state, previous, LATENCY / 10, float(V[2]))
        start = np.linalg.norm(state[:, None] - state[None, :], axis=2) + 10 * np.eye(n)
        if start.min() < d:
            continue
        checked += 1
        closest = min(closest, float(start[2].min()) - d)  # the chaser's nearest
        for _ in range(20):
            state = _chase(state, result.u, DT / 20, float(V[2]))
            gap = np.linalg.norm(state[:, None] - state[None, :], axis=2) + 10 * np.eye(n)
            assert gap.min() >= d - 1e-12
    assert checked >= 15
    assert closest < 0.03  # some intervals start with the chaser within 3 cm of contact
