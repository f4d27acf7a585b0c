"""The near-identity diffeomorphism (NID) of the unicycle (paper Sec. IV-A, eq. (12)).

The unicycle ẋ = v cos θ, ẏ = v sin θ, θ̇ = ω (eq. (12)) cannot move sideways, so a
barrier on its centre s = (x, y) has a relative degree that changes with θ. The paper
instead controls the point

.. math::

    p = s + l R(θ) e_1

a distance ``l`` ahead of the centre. Its velocity is ṗ = R(θ) L⁻¹ u with
u = [v, ω]ᵀ and L = diag(1, 1/l), an invertible map, so the point behaves like a
single integrator and the unicycle input follows from u = L R(−θ) ṗ. With robot radius r,
keeping p at least d ≥ r + l away from every obstacle keeps the whole body out of
collision (Sec. IV-A).

:class:`OffsetPointMap` is the position map ``x ↦ p`` with its Jacobian, the one
implementation of the map, which :class:`hnbf.core.barriers.MappedBarrier` takes (any finite l);
:class:`NearIdentityDiffeomorphism` adds the input transformation of both directions for
l > 0 and delegates ``point``/``position``/``jacobian`` to it.
"""

from __future__ import annotations

import math

import numpy as np

from hnbf._typing import ArrayLike, FloatArray
from hnbf._validation import as_scalar, as_vector
from hnbf.core.barriers.mapped import OffsetPointMap  # p = s + l R(θ) e1, re-exported here
from hnbf.errors import InvalidParameterError

__all__ = ["NearIdentityDiffeomorphism", "OffsetPointMap", "rotation"]


def rotation(theta: float) -> FloatArray:
    """Return the planar rotation R(θ) = [[cos θ, −sin θ], [sin θ, cos θ]].

    Args:
        theta: angle θ [rad], counter-clockwise.

    Returns:
        The (2, 2) rotation matrix.

    Raises:
        InvalidParameterError: if ``theta`` is not a finite real number.
    """
    angle = as_scalar(theta, "theta")
    cos, sin = math.cos(angle), math.sin(angle)
    return np.array([[cos, -sin], [sin, cos]])


class NearIdentityDiffeomorphism:
    """The unicycle's NID with offset l: p = s + l R(θ) e1 and u = L R(−θ) ṗ (Sec. IV-A).

    Args:
        offset: the offset l > 0 [m] of the controlled point ahead of the centre s.

    Raises:
        InvalidParameterError: if ``offset`` is not a finite positive number.

    Example:
        >>> nid = NearIdentityDiffeomorphism(0.05)
        >>> v, omega = nid.to_unicycle([0.1, 0.0], theta=0.0)
        >>> round(v, 12), round(omega, 12)
        (0.1, 0.0)
    """

    __slots__ = ("_L", "_L_inv", "_map", "_offset")

    def __init__(self, offset: float) -> None:
        value = as_scalar(offset, "offset")
        if value <= 0.0:
            raise InvalidParameterError(
                f"offset: got {value} m, expected a positive NID offset l > 0 (the point "
                "p = s + l R(θ) e1 must lie strictly ahead of the centre)"
            )
        self._offset = value
        self._map = OffsetPointMap(value)
        L = np.diag([1.0, 1.0 / value])
        L_inv = np.diag([1.0, value])
        L.setflags(write=False)
        L_inv.setflags(write=False)
        self._L = L
        self._L_inv = L_inv

    def __repr__(self) -> str:
        return f"NearIdentityDiffeomorphism(offset={self._offset:g})"

    @property
    def offset(self) -> float:
        """The offset l [m]."""
        return self._offset

    @property
    def L(self) -> FloatArray:  # noqa: N802 - the paper's symbol
        """L = diag(1, 1/l), read-only; u = L R(−θ) ṗ."""
        return self._L

    @property
    def L_inv(self) -> FloatArray:  # noqa: N802 - the paper's symbol
        """L⁻¹ = diag(1, l), read-only; ṗ = R(θ) L⁻¹ u."""
        return self._L_inv

    @property
    def state_dim(self) -> int:
        """Dimension of the unicycle state x = (x, y, θ): 3."""
        return 3

    @property
    def output_dim(self) -> int:
        """Dimension of the controlled point p: 2."""
        return 2

    def __eq__(self, other: object) -> bool:
        return isinstance(other, NearIdentityDiffeomorphism) and other._offset == self._offset

    def __hash__(self) -> int:
        return hash((NearIdentityDiffeomorphism, self._offset))

    def to_unicycle(self, p_dot: ArrayLike, theta: float) -> tuple[float, float]:
        """Return the unicycle input u = (v, ω) = L R(−θ) ṗ that moves p with velocity ṗ.

        Args:
            p_dot: desired velocity ṗ of the point p, shape (2,) [m/s].
            theta: heading θ [rad].

        Returns:
            (v [m/s], ω [rad/s]).

        Raises:
            DimensionError: if ``p_dot`` does not have shape (2,).
            InvalidParameterError: if an entry or ``theta`` is not finite.
        """
        velocity = as_vector(p_dot, "p_dot", 2)
        angle = as_scalar(theta, "theta")
        cos, sin = math.cos(angle), math.sin(angle)
        px, py = float(velocity[0]), float(velocity[1])
        # R(−θ) ṗ, then scale its second (lateral) component by 1/l.
        return cos * px + sin * py, (cos * py - sin * px) / self._offset

    def to_point_velocity(self, u: ArrayLike, theta: float) -> FloatArray:
        """Return the velocity ṗ = R(θ) L⁻¹ u [m/s] of p under the input u = (v, ω).

        Args:
            u: unicycle input (v [m/s], ω [rad/s]), shape (2,).
            theta: heading θ [rad].

        Returns:
            ṗ, shape (2,).
        """
        command = as_vector(u, "u", 2)
        angle = as_scalar(theta, "theta")
        cos, sin = math.cos(angle), math.sin(angle)
        forward, lateral = float(command[0]), self._offset * float(command[1])
        return np.array([cos * forward - sin * lateral, sin * forward + cos * lateral])

    def point(self, state: ArrayLike) -> FloatArray:
        """Return p = s + l R(θ) e1 [m] for the unicycle state (x, y, θ).

        Args:
            state: (x [m], y [m], θ [rad]), shape (3,).

        Returns:
            p, shape (2,).
        """
        return self._map.position(as_vector(state, "state", 3))

    def position(self, x: ArrayLike) -> FloatArray:
        """Position map x ↦ p(x) = s + l R(θ) e1; same as :meth:`point`."""
        return self.point(x)

    def jacobian(self, x: ArrayLike) -> FloatArray:
        """Return ∂p/∂x = [I₂, l R(θ) e2], shape (2, 3).

        With the unicycle's input matrix g(x) = [[cos θ, 0], [sin θ, 0], [0, 1]] this gives
        (∂p/∂x) g(x) = R(θ) L⁻¹, the map behind ṗ = R(θ) L⁻¹ u.
        """
        return self._map.jacobian(as_vector(x, "x", 3))
