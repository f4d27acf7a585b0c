"""A vectorised 2-D LIDAR: casts every beam of a scan against a :class:`~hnbf.apps.sim.world.World`.

Each beam is the ray s + t·(cos(θ + α_k), sin(θ + α_k)), t ≥ 0, from the robot
centre s at heading θ (the LIDAR sits at s, Fig. 1). Its range is the smallest t at
which it meets an obstacle surface: a circle, a polygon edge or a wall. Every beam is
intersected with every circle and every edge at once, as (beams × obstacles)
arrays, so one scan costs a handful of NumPy operations.

The result is a :class:`~hnbf.robots.laser_scan.LaserScan` in the robot frame, as a real
driver publishes it. A beam that meets nothing within ``range_max`` reads +inf
(REP 117, "no return"). A surface closer than ``range_min`` gives its true
distance, which the scan counts as an invalid ``below_min`` beam. A robot whose
centre is inside a solid obstacle is already in collision; there each beam reads the
distance to where it leaves the obstacle.
"""

from __future__ import annotations

import math

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_integer, as_scalar, as_vector
from hnbf.apps.sim.world import World
from hnbf.errors import InvalidParameterError
from hnbf.robots.laser_scan import LaserScan

__all__ = ["LidarModel", "cast_rays"]

_TWO_PI = 2.0 * math.pi
_EDGE_SLACK = 1e-12
"""Relative slack on the edge parameter, so that a beam through a polygon vertex
is not lost to rounding between the two edges that share it."""


def cast_rays(
    world: World,
    origin: ArrayLike,
    angles: ArrayLike,
    range_max: float = math.inf,
) -> FloatArray:
    """Return the distance along each ray to the first obstacle surface it meets.

    Ray k is origin + t·(cos α_k, sin α_k), t ≥ 0, with α_k in the world frame.
    For a circle with centre c and radius r the hit solves
    t² + 2t·dᵀ(o − c) + ‖o − c‖² − r² = 0; for an edge a + σ(b − a), σ ∈ [0, 1],
    it solves o + t d = a + σ(b − a) with 2-D cross products. A ray lying along
    an edge hits it at the edge's nearest end (or at 0 when the origin is on it).

    Args:
        world: the obstacles.
        origin: the ray origin (x, y) [m].
        angles: (K,) world-frame ray directions [rad].
        range_max: hits farther than this [m] are reported as +inf.

    Returns:
        (K,) distances [m], +inf where a ray meets nothing within ``range_max``.
    """
    o = as_vector(origin, "origin", dim=2)
    alpha = as_vector(angles, "angles")
    limit = float(range_max)
    if math.isnan(limit) or limit < 0.0:
        raise InvalidParameterError(f"range_max: got {limit}, expected a non-negative number")
    dx = np.cos(alpha)[:, None]
    dy = np.sin(alpha)[:, None]
    best = np.full(alpha.shape[0], np.inf)

    if world.circle_radii.shape[0]:
        oc = o[None, :] - world.circle_centers  # (C, 2)
        b = dx * oc[:, 0] + dy * oc[:, 1]  # (K, C): dᵀ(o − c)
        c = np.sum(oc**2, axis=1) - world.circle_radii**2  # (C,)
        disc = b * b - c
        sq = np.sqrt(np.maximum(disc, 0.0))
        # Roots q and c/q avoid the cancellation of −b ± √disc when the origin is near a surface.
        q = -(b + np.copysign(sq, b))
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            other = np.where(q != 0.0, c / q, 0.0)
        near = np.minimum(q, other)
        far = np.maximum(q, other)
        t = np.where(near >= 0.0, near, np.where(far >= 0.0, far, np.inf))
        t[disc < 0.0] = np.inf
        np.minimum(best, t.min(axis=1), out=best)

    if world.edge_starts.shape[0]:
        a = world.edge_starts
        e = world.edge_ends - a  # (E, 2)
        w = a - o[None, :]  # (E, 2): from the origin to each edge start
        e_length = np.hypot(e[:, 0], e[:, 1])
        denom = dx * e[:, 1] - dy * e[:, 0]  # (K, E): d × e
        w_cross_d = w[:, 0] * dy - w[:, 1] * dx  # (K, E): w × d, minus the line offset
        parallel = np.abs(denom) <= 1e-12 * e_length
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / denom  # (w × e)/(d × e)
            sigma = w_cross_d / denom
        hit = ~parallel & (t >= 0.0) & (sigma >= -_EDGE_SLACK) & (sigma <= 1.0 + _EDGE_SLACK)
        t = np.where(hit, t, np.inf)
        # A ray along an edge: it first meets the edge at its nearer end, or at 0 from on it.
        collinear = parallel & (np.abs(w_cross_d) <= 1e-12 * (1.0 + np.hypot(w[:, 0], w[:, 1])))
        if np.any(collinear):
            t_start = dx * w[:, 0] + dy * w[:, 1]
            t_end = t_start + dx * e[:, 0] + dy * e[:, 1]
            lo = np.minimum(t_start, t_end)
            hi = np.maximum(t_start, t_end)
            along = np.where(hi < 0.0, np.inf, np.maximum(lo, 0.0))
            t = np.where(collinear, np.minimum(t, along), t)
        np.minimum(best, t.min(axis=1), out=best)

    best[best > limit] = np.inf
    return best


def _as_seed(seed: int) -> int:
    return as_integer(seed, "seed")


class LidarModel:
    """A planar LIDAR that produces :class:`~hnbf.robots.laser_scan.LaserScan` readings.

    The defaults are the TurtleBot3 LDS-01: 360 beams at 1°, 0.12–3.5 m, 5 Hz.

    Beam layout: for a full circle (``fov`` = 2π) ``angle_min`` = 0 and
    ``angle_increment`` = 2π/``beams``, as the LDS-01 driver publishes it, so no
    direction is scanned twice. For a partial fan (``fov`` < 2π) the beams are
    centred on the heading: ``angle_min`` = −fov/2 and ``angle_increment`` =
    fov/(beams − 1), so the last beam is at +fov/2.

    Noise: every beam that hits a surface within ``range_max`` gets independent
    Gaussian noise N(0, ``noise_std``²) (clipped at 0 m); then each beam is
    dropped independently with probability ``dropout`` and reads +inf; a surface closer than
    ``range_min`` reads −inf (REP 117: too close to measure). The random
    generator is seeded once with ``seed`` and kept in the model, so successive
    scans differ but a run is reproducible; :meth:`reset` restarts it.

    Args:
        beams: number of beams, ≥ 2.
        fov: field of view [rad], in (0, 2π].
        range_min: smallest valid range [m], ≥ 0.
        range_max: largest valid range [m], > ``range_min``.
        noise_std: standard deviation of the range noise [m], ≥ 0.
        dropout: probability that a beam returns nothing, in [0, 1].
        period: time between scans [s], > 0 (0.2 s = 5 Hz).
        seed: seed of the noise generator.
    """

    __slots__ = (
        "_angle_increment",
        "_angle_min",
        "_beams",
        "_dropout",
        "_fov",
        "_noise_std",
        "_period",
        "_range_max",
        "_range_min",
        "_rng",
        "_seed",
    )

    def __init__(
        self,
        beams: int = 360,
        fov: float = _TWO_PI,
        range_min: float = 0.12,
        range_max: float = 3.5,
        noise_std: float = 0.0,
        dropout: float = 0.0,
        period: float = 0.2,
        seed: int = 0,
    ) -> None:
        beams = as_integer(beams, "beams", minimum=2)
        fov_ = as_scalar(fov, "fov", positive=True)
        if fov_ > _TWO_PI * (1.0 + 1e-12):
            raise InvalidParameterError(f"fov: got {fov_} rad, expected a value in (0, 2π]")
        self._range_min = as_scalar(range_min, "range_min", nonnegative=True)
        self._range_max = as_scalar(range_max, "range_max", positive=True)
        if self._range_max <= self._range_min:
            raise InvalidParameterError(
                f"range_max: got {self._range_max} m, expected a value > range_min = "
                f"{self._range_min} m"
            )
        self._noise_std = as_scalar(noise_std, "noise_std", nonnegative=True)
        self._dropout = as_scalar(dropout, "dropout", nonnegative=True)
        if self._dropout > 1.0:
            raise InvalidParameterError(f"dropout: got {self._dropout}, expected a probability")
        self._period = as_scalar(period, "period", positive=True)
        self._seed = _as_seed(seed)
        self._beams = int(beams)
        if fov_ >= _TWO_PI * (1.0 - 1e-12):
            self._fov = _TWO_PI
            self._angle_min = 0.0
            self._angle_increment = _TWO_PI / self._beams
        else:
            self._fov = fov_
            self._angle_min = -0.5 * fov_
            self._angle_increment = fov_ / (self._beams - 1)
        self._rng = np.random.default_rng(self._seed)

    def __repr__(self) -> str:
        return (
            f"LidarModel(beams={self._beams}, fov={self._fov:.6g}, range_min={self._range_min}, "
            f"range_max={self._range_max}, noise_std={self._noise_std}, "
            f"dropout={self._dropout}, period={self._period}, seed={self._seed})"
        )

    @property
    def beams(self) -> int:
        """Number of beams."""
        return self._beams

    @property
    def fov(self) -> float:
        """Field of view [rad]."""
        return self._fov

    @property
    def angle_min(self) -> float:
        """Robot-frame angle of beam 0 [rad]."""
        return self._angle_min

    @property
    def angle_increment(self) -> float:
        """Angle between consecutive beams [rad]."""
        return self._angle_increment

    @property
    def range_min(self) -> float:
        """Smallest valid range [m]."""
        return self._range_min

    @property
    def range_max(self) -> float:
        """Largest valid range [m]."""
        return self._range_max

    @property
    def noise_std(self) -> float:
        """Standard deviation of the Gaussian range noise [m]."""
        return self._noise_std

    @property
    def dropout(self) -> float:
        """Probability that a beam returns nothing."""
        return self._dropout

    @property
    def period(self) -> float:
        """Time between scans [s]."""
        return self._period

    @property
    def seed(self) -> int:
        """Seed the noise generator started from."""
        return self._seed

    def reset(self, seed: int | None = None) -> None:
        """Restart the noise generator from ``seed`` (default: the model's own seed)."""
        if seed is not None:
            self._seed = _as_seed(seed)
        self._rng = np.random.default_rng(self._seed)

    def angles(self) -> FloatArray:
        """Return the robot-frame beam angles α_k = ``angle_min`` + k·``angle_increment`` [rad]."""
        return self._angle_min + self._angle_increment * np.arange(self._beams, dtype=np.float64)

    def scan(self, world: World, pose: ArrayLike, time: float | None = None) -> LaserScan:
        """Return the scan seen from ``pose``, in the robot frame.

        Args:
            world: the obstacles.
            pose: the robot pose (x [m], y [m], θ [rad]); the LIDAR sits at (x, y).
            time: the acquisition time [s] stored in the scan, or None.

        Returns:
            a scan whose beam k points at robot-frame angle α_k and reads the
            (noisy) distance to the first surface along world-frame angle θ + α_k,
            or +inf for no hit within ``range_max`` and for dropped beams, and −inf for a
            surface closer than ``range_min`` (REP 117).
        """
        x, y, theta = as_vector(pose, "pose", dim=3)
        ranges = cast_rays(world, (x, y), theta + self.angles(), self._range_max)
        hit = np.isfinite(ranges)
        # Draw for every beam, hit or not, so the random stream does not depend on the geometry.
        if self._noise_std > 0.0:
            noise = self._rng.normal(0.0, self._noise_std, size=self._beams)
            ranges[hit] = np.maximum(ranges[hit] + noise[hit], 0.0)
        if self._dropout > 0.0:
            ranges[self._rng.random(self._beams) < self._dropout] = np.inf
        # REP 117: a surface closer than range_min reads −inf ("too close to measure"), which
        # the filter takes as an obstacle at range_min, as a real driver reports it.
        ranges[ranges < self._range_min] = -np.inf
        return LaserScan(
            ranges,
            angle_min=self._angle_min,
            angle_increment=self._angle_increment,
            range_min=self._range_min,
            range_max=self._range_max,
            time=time,
        )
