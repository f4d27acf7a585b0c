"""Every old module path of hnbf imports, silently, as the very module of its new path."""

from __future__ import annotations

import importlib
import importlib.util
import pkgutil
import subprocess
import sys
import warnings

import pytest

from hnbf._aliases import ALIASES, PACKAGES, resolve


def _old_names() -> list[str]:
    """Every old name: the table, and each submodule of an old package."""
    names = set(ALIASES)
    for old in PACKAGES:
        package = importlib.import_module(ALIASES[old])
        for info in pkgutil.walk_packages(package.__path__, prefix=f"{old}."):
            names.add(info.name)
    return sorted(names)


OLD_NAMES = _old_names()


def _importable(new: str) -> bool:
    try:
        importlib.import_module(new)
    except ImportError:  # an optional dependency (rospy, rclpy) is missing
        return False
    return True


@pytest.mark.parametrize("old", OLD_NAMES)
def test_old_path_is_the_new_module(old: str) -> None:
    new = resolve(old)
    assert new is not None
    if not _importable(new):
        pytest.skip(f"{new} needs an optional dependency")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        module = importlib.import_module(old)
    assert module is importlib.import_module(new)
    assert module.__name__ == new
    assert module.__spec__ is not None
    assert module.__spec__.name == new
    parent, _, leaf = old.rpartition(".")
    assert getattr(sys.modules[parent], leaf) is module


def test_old_paths_in_a_fresh_interpreter_before_any_new_one() -> None:
    code = """
import warnings
warnings.simplefilter("error")
import hnbf.lidar
from hnbf.sim.world import World
from hnbf.barriers.plan import RowPlan
import hnbf.campaign_spec, hnbf.ros.core, hnbf.synthesis, hnbf.filtering.policy
import hnbf
assert hnbf.lidar is hnbf.robots.lidar
assert World is hnbf.apps.sim.world.World
assert RowPlan is hnbf.core.barriers.plan.RowPlan
assert hnbf.campaign_spec is hnbf.apps.campaign.spec
assert hnbf.synthesis.SafetyFilter is hnbf.SafetyFilter
assert hnbf.filtering.policy is hnbf.core.filtering.policy
import sys
by_file = {}
for name, module in list(sys.modules.items()):
    file = getattr(module, "__file__", None)
    if file and name.startswith("hnbf"):
        assert by_file.setdefault(file, module) is module, f"{file} loaded twice"
"""
    result = subprocess.run(
        [sys.executable, "-W", "error", "-c", code], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""


def test_python_dash_m_runs_an_old_path_as_the_new_one() -> None:
    # hnbf.cli has no __main__ block: `python -m` of it runs its code and exits 0.
    result = subprocess.run(
        [sys.executable, "-W", "error", "-m", "hnbf.cli"], capture_output=True, text=True
    )
    assert (result.returncode, result.stderr) == (0, "")


@pytest.mark.skipif(
    importlib.util.find_spec("rclpy") is not None, reason="with rclpy the node would start"
)
def test_python_dash_m_of_the_old_ros2_path_is_the_ros2_node() -> None:
    new = subprocess.run(
        [sys.executable, "-m", "hnbf.robots.ros.ros2"], capture_output=True, text=True
    )
    old = subprocess.run([sys.executable, "-m", "hnbf.ros.ros2"], capture_output=True, text=True)
    assert (old.returncode, old.stdout) == (new.returncode, new.stdout)
    assert "RosUnavailableError" in old.stderr
    assert old.stderr.replace("hnbf.ros.", "hnbf.robots.ros.") == new.stderr


def test_lazy_attributes_of_old_and_new_names() -> None:
    import hnbf

    assert hnbf.verify is hnbf.core.verify
    assert hnbf.sim is hnbf.apps.sim
    with pytest.raises(AttributeError):
        _ = hnbf.core.no_such_module
