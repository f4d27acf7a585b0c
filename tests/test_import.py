"""`import hnbf` stays light: no QP solver, no scipy.optimize, no matplotlib, no ROS."""

from __future__ import annotations

import subprocess
import sys

HEAVY = (
    "qpsolvers",
    "clarabel",
    "piqp",
    "proxsuite",
    "daqp",
    "quadprog",
    "osqp",
    "cvxopt",
    "scipy.optimize",
    "matplotlib",
    "rospy",
    "rclpy",
    "rosbags",
    "hnbf.robots.ros",
    "gymnasium",
    "hnbf.integrations",
)


def test_import_hnbf_loads_no_heavy_module() -> None:
    code = (
        "import sys, hnbf\n"
        f"heavy = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "print(','.join(heavy))\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == ""


def test_lazy_names_resolve() -> None:
    import hnbf

    assert "SafetyFilter" in dir(hnbf)
    for name in hnbf.__all__:
        assert getattr(hnbf, name) is not None, name
    assert hnbf.LidarSafetyFilter.__module__ == "hnbf.robots.lidar"


def test_the_integrations_package_imports_no_framework() -> None:
    code = "import sys, hnbf.integrations\nprint('gymnasium' in sys.modules)\n"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"
