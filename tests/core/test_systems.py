"""Control-affine systems (paper eq. (1), (12))."""

from __future__ import annotations

import numpy as np
import pytest

from hnbf import DimensionError, InvalidParameterError
from hnbf.core.systems import ControlAffine, SingleIntegrator, Unicycle, check_system, dynamics


def test_unicycle_matches_eq_12() -> None:
    f, g = dynamics(Unicycle(), np.array([1.0, 2.0, np.pi / 3]))
    np.testing.assert_allclose(f, 0.0)
    np.testing.assert_allclose(g @ [2.0, 0.5], [2.0 * 0.5, 2.0 * np.sqrt(3) / 2, 0.5])


def test_single_integrator() -> None:
    f, g = dynamics(SingleIntegrator(3), np.zeros(3))
    np.testing.assert_allclose(g, np.eye(3))
    assert not f.any()


def test_user_system_outputs_are_checked() -> None:
    wrong = ControlAffine(lambda x: np.zeros(3), lambda x: np.eye(2), 2, 2)
    with pytest.raises(DimensionError, match=r"expected \(2,\)"):
        dynamics(wrong, np.zeros(2))
    nan = ControlAffine(lambda x: np.zeros(2), lambda x: np.full((2, 2), np.nan), 2, 2)
    with pytest.raises(InvalidParameterError, match="not finite"):
        dynamics(nan, np.zeros(2))
    with pytest.raises(InvalidParameterError, match="positive integer"):
        SingleIntegrator(0)
    with pytest.raises(InvalidParameterError, match="expected an object with f, g"):
        check_system(object())
