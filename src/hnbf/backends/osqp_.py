"""OSQP backend: an ADMM first-order solver (Stellato et al.); ``pip install "hnbf[osqp]"``.

At its defaults OSQP stops at 1e-3 accuracy: on the LIDAR QPs it returned ω off by
0.26 rad/s and violated rows by 2.5e-3. Tightening eps alone is not enough: with adaptive
rho it hit 100 000 iterations on 360-row LIDAR QPs without converging (nearly parallel
rows from neighbouring beams). A fixed rho = 1 converges on all of them, and polishing
(an exact solve on the detected active set) makes the answer exact when it succeeds.
"""

from __future__ import annotations

import contextlib
import functools
import os
import threading
from collections.abc import Iterator
from importlib.metadata import version
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from hnbf.backends._bridge import solve_with_qpsolvers

if TYPE_CHECKING:
    from collections.abc import Mapping

    from qpsolvers import Problem, Solution

NAME = "osqp"
SOLVER = "osqp"
"""qpsolvers' name for the solver."""

SETTINGS: Mapping[str, Any] = MappingProxyType(
    {
        "eps_abs": 1e-10,
        "eps_rel": 1e-10,
        "max_iter": 100_000,
        "adaptive_rho": False,
        "rho": 1.0,
        "polishing": True,
        "polish_refine_iter": 20,
        "delta": 1e-10,
    }
)
"""See the module docstring; ``polishing`` is spelled ``polish`` before OSQP 1.0 and translated."""


@functools.cache
def _installed_settings() -> Mapping[str, Any]:
    """:data:`SETTINGS` in the spelling of the installed OSQP (``polish`` before 1.0)."""
    settings = dict(SETTINGS)
    if int(version("osqp").split(".")[0]) >= 1:
        # Report failures through the status (found=False), the behaviour hnbf relies
        # on; OSQP 1.x warns that its default will change to raising.
        settings["raise_error"] = False
    else:
        settings["polish"] = settings.pop("polishing")
    return MappingProxyType(settings)


_STDOUT_LOCK = threading.Lock()
"""Serialises the swap of ``sys.stdout``, which is process-wide state."""


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Send ``sys.stdout`` to the null device while OSQP runs.

    OSQP prints "Polishing not needed ..." through Python's ``sys.stdout`` even with
    ``verbose=False``; a library must not write to its user's standard output. The swap is
    made under a lock: two threads swapping unlocked could restore each other's null file
    and leave ``sys.stdout`` closed. Other threads' prints during an OSQP solve (tens of
    microseconds) still go to the null device; use another backend where that matters.
    """
    with _STDOUT_LOCK, open(os.devnull, "w") as null, contextlib.redirect_stdout(null):
        yield


def solve(problem: Problem) -> Solution:
    """Solve ``problem`` with OSQP through qpsolvers, with :data:`SETTINGS`.

    OSQP works on sparse matrices; they are converted before qpsolvers sees them (it
    would warn about converting them itself).
    """
    with _quiet_stdout():
        return solve_with_qpsolvers(problem, NAME, SOLVER, _installed_settings(), sparse=True)


__all__ = ["NAME", "SETTINGS", "SOLVER", "solve"]
