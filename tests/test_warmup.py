"""Issue 22: every kernel, module and solver a filter's calls reach is ready after construction.

No test here times anything (``benchmarks/first_calls.py`` does): they check that the first
calls of a fresh process add no numba overload (compiled or loaded from the cache) and import
no module, and that construction left the kernels compiled.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import hnbf
from hnbf import _jit, _warmup

ROOT = Path(__file__).resolve().parents[1]


def needs_numba() -> None:
    pytest.importorskip("numba", reason="the compiled kernels need numba (the fast extra)")
    if not _jit.enabled():
        pytest.skip("HNBF_JIT=0: no compiled kernels")


@pytest.mark.parametrize(
    "case", ["lidar scan", "lidar moving points", "generic R² disks", "16 robots scans sampled"]
)
def test_the_first_calls_of_a_fresh_process_compile_and_import_nothing(case: str) -> None:
    """A fresh process builds the filter, then its first calls (free, binding and infeasible
    scenes) find every kernel loaded and every module imported."""
    needs_numba()
    environment = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), *sys.path])}
    completed = subprocess.run(
        [sys.executable, "-m", "benchmarks.first_calls", "--measure", case],
        capture_output=True, text=True, check=True, cwd=ROOT, env=environment, timeout=600,
    )  # fmt: skip
    measured = json.loads(completed.stdout.strip().splitlines()[-1])
    assert measured["call_overloads"] == []
    assert measured["call_imports"] == []


def test_construction_leaves_the_kernels_compiled() -> None:
    needs_numba()
    from hnbf.backends import planar_jit
    from hnbf.core.filtering import qp
    from hnbf.robots import lidar_jit

    lidar = hnbf.LidarSafetyFilter(0.05, 0.2, input_bounds=((-0.22, -2.84), (0.22, 2.84)))
    assert lidar.backend == "planar"
    for kernel in (
        lidar_jit.compiled_points_step(),
        lidar_jit.compiled_scan_step(),
        lidar_jit.compiled_moved_step(),
        planar_jit.planar_rows(),
    ):
        assert kernel.signatures  # compiled (or loaded) for its signature
    violation = qp._violation_kernel()
    assert violation is not None
    assert violation.signatures


def test_warmup_runs_once_per_configuration_and_leaves_the_filter_as_built() -> None:
    lidar = hnbf.LidarSafetyFilter(0.05, 0.2)
    assert lidar.warmup() is lidar
    assert lidar.last_h == np.inf
    assert lidar.hybrid_barrier is None
    fleet = hnbf.MultiRobotFilter(3, safe_distance=0.1)
    assert fleet.warmup() is fleet
    assert not any(fleet.jumps)  # no message
    calls: list[int] = []
    _warmup.warm(("test", id(calls)), lambda: calls.append(1))
    _warmup.warm(("test", id(calls)), lambda: calls.append(1))
    assert calls == [1]
    assert _warmup.warmed(("test", id(calls)))


def test_a_failing_warm_up_call_never_breaks_construction() -> None:
    def broken() -> None:
        raise RuntimeError("a scene this configuration refuses")

    _warmup.warm(("test", "broken"), broken)  # logged, not raised
    assert _warmup.warmed(("test", "broken"))
