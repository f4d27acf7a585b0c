"""Gymnasium integration: a safety-filter wrapper and the LIDAR navigation environment.

Needs the ``gym`` extra (``pip install "hnbf[gym]"``, Gymnasium ≥ 1.0); ``import hnbf`` never
imports this module, and this module imports Gymnasium when it is imported.

* :class:`SafetyFilterWrapper` passes every action of a policy through a
  :class:`~hnbf.SafetyFilter` (state x from the environment, ``filter(x, u)``) or a
  :class:`~hnbf.LidarSafetyFilter` (a scan or points from the environment, ``filter(scan, u)``)
  and reports what the filter did in ``info["hnbf"]``.
* :class:`LidarNavEnv` is hnbf's own simulator as an environment: a TurtleBot3-like unicycle
  (12) in a world of a scenario file or of the random scenario generator, observing its
  LIDAR ranges and the goal in its own frame.
* :func:`make_safe_env` is that environment wrapped in the simulator's LIDAR filter
  (:func:`hnbf.apps.sim.simulate.build_filter`).

Importing this module registers :data:`ENV_ID` (``"hnbf/LidarNav-v0"``, the environment) and
:data:`SAFE_ENV_ID` (``"hnbf/SafeLidarNav-v0"``, the filtered one) with Gymnasium, so that
``gymnasium.make("hnbf/LidarNav-v0")`` works after ``import hnbf.integrations.gymnasium``.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from dataclasses import replace as _replace
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium
import numpy as np
import numpy.typing as npt
from gymnasium import spaces

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_positive, as_scalar
from hnbf.apps.sim.lidar import LidarModel
from hnbf.apps.sim.plant import integrate_unicycle
from hnbf.apps.sim.random_scenarios import RandomScenarioConfig, random_scenario
from hnbf.apps.sim.scenario import Scenario, load_scenario
from hnbf.apps.sim.simulate import build_filter, build_lidar
from hnbf.apps.sim.world import World
from hnbf.core.filtering.policy import stop_command
from hnbf.core.filtering.result import FilterResult
from hnbf.core.synthesis import SafetyFilter
from hnbf.errors import DimensionError, InvalidParameterError, ScenarioError, SolverError
from hnbf.robots.laser_scan import LaserScan
from hnbf.robots.lidar import LidarSafetyFilter

__all__ = [
    "DEFAULT_NAV_CONFIG",
    "ENV_ID",
    "SAFE_ENV_ID",
    "WRAPPER_STATUSES",
    "FilterStatistics",
    "LidarNavEnv",
    "SafetyFilterWrapper",
    "box_bounds",
    "make_safe_env",
    "register_envs",
]

ENV_ID = "hnbf/LidarNav-v0"
"""Gymnasium id of :class:`LidarNavEnv` (keyword arguments of ``gymnasium.make`` go to it)."""

SAFE_ENV_ID = "hnbf/SafeLidarNav-v0"
"""Gymnasium id of :func:`make_safe_env` (the environment inside :class:`SafetyFilterWrapper`)."""

WRAPPER_STATUSES = ("invalid_action", "invalid_input")
"""Statuses of ``info["hnbf"]["status"]`` besides the filter's own
(:data:`hnbf.core.filtering.result.Status`).

* ``"invalid_action"``: the policy's action held NaN or inf; the filter's stop command
  (u = 0, moved into the input bounds) was filtered in its place, never the action.
* ``"invalid_input"``: the ``state`` or ``obstacles`` function returned None or a non-finite
  value; the action is the stop command, unfiltered (there is nothing to filter with).
"""

TURTLEBOT3_MAX_SPEED = 0.22
"""|v| bound of a TurtleBot3 Burger [m/s]."""

TURTLEBOT3_MAX_TURN_RATE = 2.84
"""|ω| bound of a TurtleBot3 Burger [rad/s]."""

AnyFilter = SafetyFilter | LidarSafetyFilter
"""The filters :class:`SafetyFilterWrapper` drives."""

FilterFactory = Callable[[tuple[FloatArray, FloatArray]], AnyFilter]
"""Builds a filter from input bounds (lower, upper) [units of the action]."""

EnvFunction = Callable[[gymnasium.Env[Any, Any]], Any]
"""Reads something from the wrapped environment (a state, a scan, a time)."""

Float32Array = npt.NDArray[np.float32]


def box_bounds(space: spaces.Space[Any]) -> tuple[FloatArray, FloatArray]:
    """The (lower, upper) bounds of a 1-D ``Box`` as float64 arrays, a filter's ``input_bounds``.

    Raises:
        InvalidParameterError: if ``space`` is not a ``gymnasium.spaces.Box``.
        DimensionError: if the Box is not 1-D.
    """
    if not isinstance(space, spaces.Box):
        raise InvalidParameterError(
            f"action_space: got {space!r}, expected a gymnasium.spaces.Box of the filter's "
            "inputs (a safety filter acts on continuous inputs)"
        )
    if len(space.shape) != 1:
        raise DimensionError(
            f"action_space: got a Box of shape {space.shape}, expected a 1-D Box (m,) of the "
            "filter's m inputs"
        )
    return space.low.astype(np.float64), space.high.astype(np.float64)


@dataclass
class FilterStatistics:
    """Counts of what :class:`SafetyFilterWrapper` did over some steps.

    Attributes:
        steps: actions filtered.
        interventions: steps whose applied action differs from the policy's (a non-finite
            action always counts).
        statuses: how many steps had each status (the filter's, or one of
            :data:`WRAPPER_STATUSES`).
        min_h: the smallest h reported [units of h], +inf before any finite one.
        episodes: resets seen (0 for an episode's own statistics).
    """

    steps: int = 0
    interventions: int = 0
    statuses: Counter[str] = field(default_factory=Counter)
    min_h: float = math.inf
    episodes: int = 0

    @property
    def intervention_rate(self) -> float:
        """interventions / steps (0 before the first step)."""
        return self.interventions / self.steps if self.steps else 0.0

    def record(self, status: str, modified: bool, h: float) -> None:
        """Count one step."""
        self.steps += 1
        self.interventions += int(modified)
        self.statuses[status] += 1
        if h < self.min_h:  # False for NaN
            self.min_h = h

    def copy(self) -> FilterStatistics:
        """An independent copy."""
        return _replace(self, statuses=Counter(self.statuses))


def _input_dim(safety_filter: AnyFilter) -> int:
    if isinstance(safety_filter, LidarSafetyFilter):
        return 2
    return int(safety_filter.system.input_dim)


def _check_bounds(safety_filter: AnyFilter, space: spaces.Box) -> None:
    """Refuse a filter without input bounds or with bounds wider than the action Box."""
    low, high = space.low, space.high
    name = type(safety_filter).__name__
    if safety_filter.lower is None or safety_filter.upper is None:
        raise InvalidParameterError(
            f"safety_filter: got a {name} without input_bounds, expected bounds inside the "
            f"action space [{low}, {high}] (the QP must keep the command in the Box; a clip "
            "afterwards would break the barrier condition). Build it with "
            "input_bounds=box_bounds(env.action_space), or pass a factory "
            "(lower, upper) -> filter as safety_filter"
        )
    # Compared in the Box's dtype: 0.22 and float32(0.22) are the same bound.
    lower = safety_filter.lower.astype(space.dtype)
    upper = safety_filter.upper.astype(space.dtype)
    if bool(np.any(lower < low)) or bool(np.any(upper > high)):
        raise InvalidParameterError(
            f"safety_filter: got input bounds [{safety_filter.lower}, {safety_filter.upper}], "
            f"wider than the action space [{low}, {high}]; expected bounds inside the Box, "
            "else the environment would clip a filtered command and break the barrier "
            "condition. Build the filter with input_bounds=box_bounds(env.action_space) or "
            "narrower"
        )


class SafetyFilterWrapper(gymnasium.Wrapper[Any, Any, Any, Any]):
    """Pass every action through a safety filter before the environment sees it.

    At each :meth:`step` the policy's action is the nominal input u_nom and the environment
    receives the filter's command u (QP (11) or (14)):

    * :class:`~hnbf.SafetyFilter`: ``u = filter(state(env), u_nom, time(env))``;
    * :class:`~hnbf.LidarSafetyFilter`: ``u = filter(obstacles(env), u_nom, time=time(env))``,
      with ``obstacles`` a :class:`~hnbf.LaserScan` or (N, 2) robot-frame points [m] seen from
      the current pose (the filter works in the robot frame: it needs no state).

    The action space must be a 1-D ``Box`` of the filter's inputs, and the filter's input
    bounds must lie inside it, so the command is in the Box by construction (the QP keeps
    it there; nothing is clipped afterwards). A filter without bounds is refused; give a
    factory ``(lower, upper) -> filter`` instead to build it with the Box's bounds.

    Fail safe: an action with NaN or inf is never passed on, its place is taken by the stop
    command (u = 0 moved into the bounds, filtered), status ``"invalid_action"``; a ``state``
    or ``obstacles`` function that returns None or non-finite values gives the unfiltered
    stop, status ``"invalid_input"``. A wrongly shaped action raises
    :class:`~hnbf.DimensionError` (a bug, not a measurement).

    ``info["hnbf"]`` of every step holds ``status`` (the filter's, or one of
    :data:`WRAPPER_STATUSES`), ``h`` (the filter's composite barrier value [units of h],
    NaN when unknown), ``nominal_action`` (the policy's action, float64), ``action`` (the
    command sent, in the Box's dtype) and ``modified`` (whether they differ).

    Statistics: :attr:`episode_statistics` counts the current episode (reset by
    :meth:`reset`), :attr:`total_statistics` every step since the wrapper was built.

    Args:
        env: the environment; its ``action_space`` must be a 1-D ``Box``.
        safety_filter: a :class:`~hnbf.SafetyFilter` or :class:`~hnbf.LidarSafetyFilter`
            with input bounds inside the Box, or a factory called once with
            :func:`box_bounds` of the action space.
        state: ``state(env)`` → x, the filter's state (needed by a SafetyFilter).
        obstacles: ``obstacles(env)`` → a LaserScan or (N, 2) points (needed by a
            LidarSafetyFilter).
        time: ``time(env)`` → t [s] of the filter call (0 when None; a SafetyFilter's
            time-varying barrier, or a LidarSafetyFilter's scan age).
        stop: the fail-safe command; by default u = 0 moved into the filter's bounds. It must
            lie in the Box.

    Raises:
        InvalidParameterError: for an action space that is not a Box, a filter that is none
            of the two classes, has no bounds or bounds wider than the Box, a missing
            ``state`` or ``obstacles`` function, or a stop outside the Box.
        DimensionError: if the Box's shape is not (m,) for the filter's m inputs.

    Example:
        >>> import gymnasium, hnbf.integrations.gymnasium as hg
        >>> env = hg.make_safe_env(max_steps=5)
        >>> observation, info = env.reset(seed=0)
        >>> observation, reward, terminated, truncated, info = env.step([0.22, 0.0])
        >>> sorted(info["hnbf"])
        ['action', 'h', 'modified', 'nominal_action', 'status']
        >>> env.episode_statistics.steps
        1
    """

    def __init__(
        self,
        env: gymnasium.Env[Any, Any],
        safety_filter: AnyFilter | FilterFactory,
        *,
        state: EnvFunction | None = None,
        obstacles: EnvFunction | None = None,
        time: EnvFunction | None = None,
        stop: ArrayLike | None = None,
    ) -> None:
        super().__init__(env)
        lower, upper = box_bounds(env.action_space)
        if not isinstance(safety_filter, (SafetyFilter, LidarSafetyFilter)):
            if not callable(safety_filter):
                raise InvalidParameterError(
                    f"safety_filter: got {safety_filter!r}, expected a SafetyFilter, a "
                    "LidarSafetyFilter or a factory (lower, upper) -> filter"
                )
            built = safety_filter((lower.copy(), upper.copy()))
            if not isinstance(built, (SafetyFilter, LidarSafetyFilter)):
                raise InvalidParameterError(
                    f"safety_filter: the factory returned {built!r}, expected a SafetyFilter "
                    "or a LidarSafetyFilter"
                )
            safety_filter = built
        self.safety_filter: AnyFilter = safety_filter
        box = env.action_space
        assert isinstance(box, spaces.Box)  # box_bounds checked it
        self._box = box
        m = _input_dim(safety_filter)
        if box.shape != (m,):
            raise DimensionError(
                f"action_space: got a Box of shape {box.shape}, expected ({m},): the "
                f"{type(safety_filter).__name__}'s inputs"
            )
        _check_bounds(safety_filter, box)
        if isinstance(safety_filter, LidarSafetyFilter):
            if obstacles is None:
                raise InvalidParameterError(
                    "obstacles: got None with a LidarSafetyFilter, expected a function "
                    "env -> LaserScan or (N, 2) robot-frame points [m] seen from the current pose"
                )
        elif state is None:
            raise InvalidParameterError(
                "state: got None with a SafetyFilter, expected a function env -> x (the "
                "filter's state)"
            )
        self._state = state
        self._obstacles = obstacles
        self._time = time
        if stop is None:
            self.stop: FloatArray = stop_command(safety_filter.lower, safety_filter.upper, m)
        else:
            self.stop = np.asarray(stop, dtype=np.float64).copy()
            if self.stop.shape != (m,) or not bool(np.isfinite(self.stop).all()):
                raise InvalidParameterError(
                    f"stop: got {stop!r}, expected a finite command of shape ({m},)"
                )
        if not box.contains(self.stop.astype(box.dtype)):
            raise InvalidParameterError(
                f"stop: got {self.stop}, outside the action space [{box.low}, {box.high}]; "
                "expected a command inside it"
            )
        self.stop.setflags(write=False)
        self.episode_statistics = FilterStatistics()
        self.total_statistics = FilterStatistics()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the environment and :attr:`episode_statistics`."""
        observation, info = self.env.reset(seed=seed, options=options)
        self.episode_statistics = FilterStatistics()
        self.total_statistics.episodes += 1
        return observation, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Filter ``action``, step the environment with the command, report in ``info["hnbf"]``.

        Raises:
            DimensionError: if the action does not have the Box's shape.
            InvalidParameterError: if it is not numeric.
        """
        nominal = self._nominal(action)
        command, status, h, modified = self.filter_action(nominal)
        observation, reward, terminated, truncated, info = self.env.step(command)
        info = dict(info)
        info["hnbf"] = {
            "status": status,
            "h": h,
            "nominal_action": nominal,
            "action": command.copy(),
            "modified": modified,
        }
        self.episode_statistics.record(status, modified, h)
        self.total_statistics.record(status, modified, h)
        return observation, reward, terminated, truncated, info

    def _nominal(self, action: Any) -> FloatArray:
        try:
            nominal = np.array(action, dtype=np.float64)
        except (TypeError, ValueError) as error:
            raise InvalidParameterError(
                f"action: got {action!r}, expected a numeric array of shape {self._box.shape}"
            ) from error
        if nominal.shape != self._box.shape:
            raise DimensionError(
                f"action: got shape {nominal.shape}, expected the action space's {self._box.shape}"
            )
        return nominal

    def filter_action(
        self, nominal: FloatArray
    ) -> tuple[Float32Array | FloatArray, str, float, bool]:
        """The command for the policy's action ``nominal`` in the current state.

        Returns:
            (command in the Box's dtype, status, h, modified); see the class docstring.

        Raises:
            SolverError: if the filter's command leaves the Box by more than rounding (it
                cannot with bounds inside the Box, so this is a solver failure).
        """
        finite = bool(np.isfinite(nominal).all())
        u_nom = nominal if finite else self.stop
        result = self._filter(u_nom)
        if result is None:
            return self._command(self.stop), "invalid_input", math.nan, True
        status: str = result.status if finite else "invalid_action"
        modified = (not finite) or result.modified
        return self._command(result.u, result), status, float(result.h), modified

    def _filter(self, u_nom: FloatArray) -> FilterResult | None:
        """The filter's result, or None when its input is missing or non-finite."""
        env = self.env
        t = 0.0 if self._time is None else float(self._time(env))
        if not math.isfinite(t):
            return None
        flt = self.safety_filter
        if isinstance(flt, LidarSafetyFilter):
            assert self._obstacles is not None  # checked in __init__
            seen = self._obstacles(env)
            if seen is None:
                return None
            if not isinstance(seen, LaserScan):
                points = np.asarray(seen, dtype=np.float64)
                if not bool(np.isfinite(points).all()):
                    return None
                seen = points
            return flt.filter(seen, u_nom, time=t)
        assert self._state is not None  # checked in __init__
        x = self._state(env)
        if x is None:
            return None
        state = np.asarray(x, dtype=np.float64)
        if not bool(np.isfinite(state).all()):
            return None
        return flt.filter(state, u_nom, t)

    def _command(
        self, u: FloatArray, result: FilterResult | None = None
    ) -> Float32Array | FloatArray:
        """``u`` in the Box's dtype; refused if it leaves the Box by more than rounding.

        The comparison is made in the Box's dtype, as the bounds check of ``__init__``: a
        filter bound of 2.84 and a float32 Box bound float32(2.84) are the same bound.
        """
        box = self._box
        cast = u.astype(box.dtype)
        excess = float(
            np.max(np.maximum(box.low - cast, cast - box.high).astype(np.float64), initial=0.0)
        )
        tolerance = 1e-9 * (1.0 + float(np.max(np.abs(u))))
        if not math.isfinite(excess) or excess > tolerance:
            raise SolverError(
                f"the filter's command {u} leaves the action space [{box.low}, {box.high}] by "
                f"{excess:.3g}; expected a command inside the Box (the filter's bounds are "
                "inside it)",
                backend="" if result is None else result.backend,
            )
        command: Float32Array | FloatArray = np.clip(cast, box.low, box.high)
        return command


# ---------------------------------------------------------------------- the environment
DEFAULT_NAV_CONFIG = RandomScenarioConfig(
    obstacle_count=(5, 30),
    robot_radius=(0.105, 0.105),
    nid_offset=(0.05, 0.05),
    margin=(0.05, 0.05),
    eps=(0.2, 0.2),
    gamma=(100.0, 100.0),
    waypoint_count=(1, 1),
    max_speed=TURTLEBOT3_MAX_SPEED,
    max_turn_rate=TURTLEBOT3_MAX_TURN_RATE,
)
"""The random worlds of :class:`LidarNavEnv`: a 4 m arena with 5–30 obstacles, a TurtleBot3
Burger (r = 0.105 m, l = 0.05 m, d = 0.205 m) and the filter of Sec. V (γ = 100, ε = 0.2);
its ``dt``, ``lidar_period`` and ``duration`` are set by the environment."""

_FIXED = ("robot_radius", "nid_offset", "margin", "eps", "gamma")


def _as_scenario(scenario: str | Path | Scenario) -> Scenario:
    if isinstance(scenario, Scenario):
        return scenario
    if isinstance(scenario, (str, Path)):
        return load_scenario(scenario)
    raise InvalidParameterError(
        f"scenario: got {scenario!r}, expected a scenario file path, a Scenario or None "
        "(random worlds)"
    )


class LidarNavEnv(gymnasium.Env[Float32Array, Float32Array]):
    """Drive a unicycle to a goal among obstacles, seeing them with a LIDAR (hnbf's simulator).

    The robot follows (12), integrated exactly over each step of ``dt`` with the action held
    (:func:`~hnbf.apps.sim.plant.integrate_unicycle`). Each reset places it in a world:

    * ``scenario`` given (a file or a :class:`~hnbf.apps.sim.scenario.Scenario`): that world,
      start ``robot.start`` and goal the last waypoint, every episode;
    * ``scenario=None``: a new random world per reset,
      :func:`~hnbf.apps.sim.random_scenarios.random_scenario` of a seed drawn from the
      environment's ``np_random`` with ``config`` (:data:`DEFAULT_NAV_CONFIG`); its start has
      h ≥ 0 and its goal is at least d + 5 cm from every obstacle.

    Spaces (float32):

    * action (v [m/s], ω [rad/s]) in the Box [−v̄, v̄] × [−ω̄, ω̄], the robot's bounds
      (a TurtleBot3's 0.22 m/s and 2.84 rad/s where the scenario has none); an action outside
      it is saturated, as a motor would; a non-finite one raises (wrap the environment in a
      :class:`SafetyFilterWrapper` to stop instead);
    * observation: the B LIDAR ranges [m] of a scan at the new pose (+inf, NaN → range_max;
      −inf, too close to measure → 0; clipped to [0, range_max]), then the goal g in the robot
      frame, R(−θ)(g − s) [m], shortened to at most ``goal_range``.

    Reward: ``progress_reward`` · (‖g − s_k‖ − ‖g − s_{k+1}‖) − ``collision_penalty`` on a
    collision. ``terminated`` on a collision (clearance World.distance(s) − r < 0 at one of
    ``collision_substeps`` instants of the step; the robot stays where it touched) or at the
    goal (‖g − s‖ ≤ ``goal_tolerance``); ``truncated`` after ``max_steps`` steps.

    ``info`` holds ``collided``, ``reached_goal``, ``clearance`` [m], ``distance_to_goal``
    [m] and ``time`` [s]. The current :attr:`pose`, :attr:`scan` (the LaserScan of the
    observation), :attr:`time` and :attr:`scenario` are attributes, for a filter.

    Args:
        scenario: a scenario file, a Scenario, or None for random worlds.
        config: the random worlds' ranges (only with ``scenario=None``); the robot and filter
            parameters must be fixed (min = max), since one filter serves every episode.
        dt: the step [s]; the LIDAR scans once per step and the filter's control period is dt.
        max_steps: steps per episode before ``truncated``.
        goal_tolerance: distance of s to the goal that ends the episode [m].
        progress_reward: reward per metre of progress to the goal [1/m].
        collision_penalty: subtracted at a collision.
        goal_range: largest goal distance the observation shows [m].
        collision_substeps: instants per step at which the clearance is checked.
        render_mode: None (rendering is not implemented).

    Raises:
        ScenarioError: for a scenario with moving obstacles (not supported) or a bad file.
        InvalidParameterError: for a bad number, or random robot or filter parameters.
    """

    metadata: dict[str, Any] = {"render_modes": []}  # noqa: RUF012 - Gymnasium's attribute

    def __init__(
        self,
        scenario: str | Path | Scenario | None = None,
        *,
        config: RandomScenarioConfig | None = None,
        dt: float = 0.1,
        max_steps: int = 300,
        goal_tolerance: float = 0.1,
        progress_reward: float = 10.0,
        collision_penalty: float = 10.0,
        goal_range: float = 10.0,
        collision_substeps: int = 5,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise InvalidParameterError(
                f"render_mode: got {render_mode!r}, expected None (LidarNavEnv does not render)"
            )
        self.render_mode = None
        self.dt = as_positive(dt, "dt", "s")
        self.max_steps = as_integer(max_steps, "max_steps", minimum=1)
        self.goal_tolerance = as_scalar(goal_tolerance, "goal_tolerance", nonnegative=True)
        self.progress_reward = as_scalar(progress_reward, "progress_reward")
        self.collision_penalty = as_scalar(collision_penalty, "collision_penalty")
        self.goal_range = as_positive(goal_range, "goal_range", "m")
        self.collision_substeps = as_integer(collision_substeps, "collision_substeps", minimum=1)
        n = self.collision_substeps
        self._fractions = (np.arange(1, n + 1, dtype=np.float64) / n)[:, None]
        self._clearance = math.nan
        duration = self.max_steps * self.dt
        self._config: RandomScenarioConfig | None = None
        if scenario is None:
            base = DEFAULT_NAV_CONFIG if config is None else config
            for name in _FIXED:
                low, high = getattr(base, name)
                if low != high:
                    raise InvalidParameterError(
                        f"config.{name}: got ({low}, {high}), expected a fixed value (min = "
                        "max): one safety filter serves every episode"
                    )
            self._config = base.replace(
                dt=(self.dt, self.dt), lidar_period=(self.dt, self.dt), duration=duration
            )
            template = random_scenario(0, self._config).scenario
        else:
            if config is not None:
                raise InvalidParameterError(
                    "config: got a RandomScenarioConfig with a scenario, expected one of them"
                )
            template = self._adapt(_as_scenario(scenario), duration)
        self.scenario: Scenario = template
        self._fixed = scenario is not None
        robot = template.robot
        assert robot.max_speed is not None
        assert robot.max_turn_rate is not None
        bound = np.array([robot.max_speed, robot.max_turn_rate], dtype=np.float32)
        self.action_space = spaces.Box(-bound, bound, dtype=np.float32)
        self._low, self._high = -bound.astype(np.float64), bound.astype(np.float64)
        self._beams = template.lidar.beams
        self._range_max = template.lidar.range_max
        low = np.concatenate((np.zeros(self._beams), [-self.goal_range] * 2))
        high = np.concatenate((np.full(self._beams, self._range_max), [self.goal_range] * 2))
        self.observation_space = spaces.Box(
            low.astype(np.float32), high.astype(np.float32), dtype=np.float32
        )
        self._lidar: LidarModel = build_lidar(template)
        self._world: World = template.world()
        self._goal = np.array(template.controller.waypoints[-1], dtype=np.float64)
        self.pose: FloatArray = np.array(template.robot.start, dtype=np.float64)
        self.time = 0.0
        self.steps = 0
        self.scan: LaserScan | None = None
        self._distance = math.inf
        self._done = True

    def _adapt(self, scenario: Scenario, duration: float) -> Scenario:
        """The scenario with the environment's clock, bounds and a scan per step."""
        if scenario.moving:
            raise ScenarioError(
                f"{scenario.source}: got {len(scenario.moving)} moving obstacle(s), expected "
                "a static world (LidarNavEnv filters each scan as a static world)"
            )
        robot = scenario.robot
        robot = _replace(
            robot,
            max_speed=TURTLEBOT3_MAX_SPEED if robot.max_speed is None else robot.max_speed,
            max_turn_rate=(
                TURTLEBOT3_MAX_TURN_RATE if robot.max_turn_rate is None else robot.max_turn_rate
            ),
        )
        return scenario.replace(
            robot=robot,
            lidar=_replace(scenario.lidar, period=self.dt),
            filter=_replace(scenario.filter, control_period=None),  # T = dt
            sim=_replace(scenario.sim, dt=self.dt, duration=duration),
        )

    @property
    def goal(self) -> FloatArray:
        """The goal g (x [m], y [m]) of the current episode."""
        goal: FloatArray = self._goal.copy()
        return goal

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Float32Array, dict[str, Any]]:
        """Start an episode (a new random world unless the scenario is fixed)."""
        super().reset(seed=seed)
        if not self._fixed:
            assert self._config is not None
            draw = int(self.np_random.integers(0, 2**31 - 1))
            self.scenario = random_scenario(draw, self._config).scenario
            self._world = self.scenario.world()
            self._goal = np.array(self.scenario.controller.waypoints[-1], dtype=np.float64)
        self._lidar.reset(int(self.np_random.integers(0, 2**31 - 1)))
        self.pose = np.array(self.scenario.robot.start, dtype=np.float64)
        self.time = 0.0
        self.steps = 0
        self._distance = self._goal_distance()
        self._done = False
        self._clearance = self._world.distance(self.pose[:2]) - self.scenario.robot.radius
        self.scan = self._lidar.scan(self._world, self.pose, time=self.time)
        return self._observation(), self._info(collided=False)

    def step(
        self, action: Float32Array
    ) -> tuple[Float32Array, SupportsFloat, bool, bool, dict[str, Any]]:
        """Hold (v, ω) for dt, then scan; see the class docstring for the reward and the ends.

        Raises:
            DimensionError: if the action is not a 2-vector.
            InvalidParameterError: if it is not finite.
        """
        u = np.array(action, dtype=np.float64)
        if u.shape != (2,):
            raise DimensionError(
                f"action: got shape {u.shape}, expected (2,): (v [m/s], ω [rad/s])"
            )
        if not bool(np.isfinite(u).all()):
            raise InvalidParameterError(
                f"action: got {u}, expected finite (v [m/s], ω [rad/s]); wrap the environment "
                "in SafetyFilterWrapper to stop on a non-finite action instead"
            )
        u = np.clip(u, self._low, self._high)
        # The pose after k·dt/n under u is the pose after dt under (k/n)·u: one batched call.
        poses = integrate_unicycle(self.pose, self._fractions * u, self.dt)
        clearances = self._world.distances(poses[:, :2]) - self.scenario.robot.radius
        hits = np.flatnonzero(clearances < 0.0)
        collided = bool(hits.size)
        last = int(hits[0]) if collided else -1  # the robot stays where it touched
        self.pose = poses[last].copy()
        self._clearance = float(clearances[last])
        self.steps += 1
        self.time = self.steps * self.dt
        self.scan = self._lidar.scan(self._world, self.pose, time=self.time)
        distance = self._goal_distance()
        reward = self.progress_reward * (self._distance - distance)
        if collided:
            reward -= self.collision_penalty
        self._distance = distance
        reached = (not collided) and distance <= self.goal_tolerance
        terminated = collided or reached
        truncated = (not terminated) and self.steps >= self.max_steps
        return self._observation(), float(reward), terminated, truncated, self._info(collided)

    def _goal_distance(self) -> float:
        return float(np.hypot(*(self._goal - self.pose[:2])))

    def _observation(self) -> Float32Array:
        assert self.scan is not None
        ranges = np.array(self.scan.ranges, dtype=np.float64)
        ranges[np.isnan(ranges) | (ranges == np.inf)] = self._range_max
        ranges[ranges == -np.inf] = 0.0
        np.clip(ranges, 0.0, self._range_max, out=ranges)
        x, y, theta = self.pose
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = self._goal[0] - x, self._goal[1] - y
        local = np.array([c * dx + s * dy, -s * dx + c * dy])
        length = float(np.hypot(*local))
        if length > self.goal_range:
            local *= self.goal_range / length
        observation: Float32Array = np.concatenate((ranges, local)).astype(np.float32)
        return observation

    def _info(self, collided: bool) -> dict[str, Any]:
        return {
            "collided": collided,
            "reached_goal": (not collided) and self._distance <= self.goal_tolerance,
            "clearance": self._clearance,
            "distance_to_goal": self._distance,
            "time": self.time,
        }


def make_safe_env(
    scenario: str | Path | Scenario | None = None, **kwargs: Any
) -> SafetyFilterWrapper:
    """A :class:`LidarNavEnv` in a :class:`SafetyFilterWrapper` with the simulator's filter.

    The filter is :func:`~hnbf.apps.sim.simulate.build_filter` of the environment's scenario:
    QP (14) with G = diag(1, l), the robot's bounds (the action Box) as constraints and the
    sampled-data rows of the control period dt (h ≥ 0 over each held step, not only at the
    steps). Each step filters the action against the environment's current scan
    (``env.unwrapped.scan``, taken at the current pose, ``time`` its time).

    Args:
        scenario: as :class:`LidarNavEnv`.
        **kwargs: the other arguments of :class:`LidarNavEnv`.
    """
    env = LidarNavEnv(scenario, **kwargs)
    return SafetyFilterWrapper(
        env, build_filter(env.scenario), obstacles=_current_scan, time=_current_time
    )


def _current_scan(env: gymnasium.Env[Any, Any]) -> LaserScan | None:
    inner = env.unwrapped
    assert isinstance(inner, LidarNavEnv)
    return inner.scan


def _current_time(env: gymnasium.Env[Any, Any]) -> float:
    inner = env.unwrapped
    assert isinstance(inner, LidarNavEnv)
    return inner.time


def register_envs() -> None:
    """Register :data:`ENV_ID` and :data:`SAFE_ENV_ID` with Gymnasium (once; import does it)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=f"{__name__}:LidarNavEnv")
    if SAFE_ENV_ID not in gymnasium.registry:
        gymnasium.register(id=SAFE_ENV_ID, entry_point=f"{__name__}:make_safe_env")


register_envs()
