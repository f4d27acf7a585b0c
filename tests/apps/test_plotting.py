"""Fig. 2 / Fig. 3 style plots: written, readable PNGs with the expected content."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hnbf.apps.plotting import plot_barrier, plot_trajectory, save_plots
from hnbf.apps.sim.scenario import paper_scenario
from hnbf.apps.sim.simulate import SimulationResult, simulate

pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def runs() -> tuple[SimulationResult, SimulationResult]:
    scenario = paper_scenario()
    return simulate(scenario), simulate(scenario, nominal_only=True)


def read_png(path: Path) -> np.ndarray:
    import matplotlib.image

    assert path.stat().st_size > 10_000
    image = np.asarray(matplotlib.image.imread(path))
    assert image.ndim == 3
    assert image.shape[2] in (3, 4)
    assert min(image.shape[:2]) > 300
    return image


def test_save_plots_writes_two_non_empty_pngs(
    runs: tuple[SimulationResult, SimulationResult], tmp_path: Path
) -> None:
    filtered, nominal = runs
    paths = save_plots(filtered, tmp_path / "out", nominal=nominal)
    assert [p.name for p in paths] == ["trajectory.png", "barrier.png"]
    for path in paths:
        image = read_png(path)
        # not a blank canvas: many distinct colours are drawn
        colours = np.unique(image[..., :3].reshape(-1, 3).round(2), axis=0)
        assert colours.shape[0] > 20


def test_trajectory_figure_content(runs: tuple[SimulationResult, SimulationResult]) -> None:
    filtered, nominal = runs
    figure = plot_trajectory(filtered, nominal=nominal, samples=8)
    (ax,) = figure.axes
    assert ax.get_xlabel() == "x [m]"
    assert ax.get_ylabel() == "y [m]"
    assert ax.get_aspect() == 1.0
    (legend,) = figure.legends
    labels = [t.get_text() for t in legend.get_texts()]
    for expected in ("obstacle", "waypoints", "start", "collision"):
        assert any(expected in label for label in labels), labels
    assert any("nominal straight-line path" in label for label in labels)
    # the nominal path of p starts at p(x_0) = s_0 + l R(θ_0) e1, not at the centre s_0
    (path,) = [line for line in ax.get_lines() if "straight-line" in str(line.get_label())]
    x_0, y_0, theta_0 = filtered.scenario.robot.start
    offset = filtered.scenario.robot.nid_offset
    assert path.get_xdata()[0] == pytest.approx(x_0 + offset * np.cos(theta_0))
    assert path.get_ydata()[0] == pytest.approx(y_0 + offset * np.sin(theta_0))
    numbers = [t.get_text() for t in ax.texts]
    assert {"1", "8"} <= set(numbers)  # progress numbers of the footprints
    assert {f"$z_{{{k}}}$" for k in range(1, 5)} <= set(numbers)  # braces: z_{10} too
    # the time key of the numbered footprints, and what p and s are
    key = legend.get_title().get_text()
    assert "footprint times $t_k$ [s]:   1: 0.0" in key
    assert "8: " in key
    assert "$p = s + l" in key
    # a heading triangle on each footprint's rim (8 of the filtered run)
    assert sum(isinstance(line.get_marker(), tuple) for line in ax.get_lines()) == 8
    # every obstacle is inside the view
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    bx0, by0, bx1, by1 = filtered.scenario.world().bounds()
    assert x0 < bx0
    assert y0 < by0
    assert bx1 < x1
    assert by1 < y1


def test_barrier_figure_content(runs: tuple[SimulationResult, SimulationResult]) -> None:
    filtered, nominal = runs
    figure = plot_barrier(filtered, nominal=nominal)
    top, bottom = figure.axes
    assert top.get_ylabel() == "h(p(t), t) [m²]"
    assert bottom.get_xlabel() == "t [s]"
    assert "min over t" in top.get_title()
    (legend,) = figure.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert any("switch" in label for label in labels)
    assert any("min h" in label for label in labels)
    # the h curve of the filtered run is drawn with every recorded step
    lengths = [len(line.get_xdata()) for line in top.get_lines()]
    assert filtered.steps in lengths
    # the view includes h = 0 and the nominal run's negative values
    low, high = top.get_ylim()
    assert low < nominal.min_h < 0.0 < high


def test_plotting_does_not_import_pyplot() -> None:
    """Figures live on their own Agg canvas: no global pyplot state, no backend switch."""
    code = (
        "import sys\n"
        "from hnbf.apps.plotting import plot_trajectory\n"
        "from hnbf.apps.sim.scenario import paper_scenario\n"
        "from hnbf.apps.sim.simulate import simulate\n"
        "s = paper_scenario().replace(sim=type(paper_scenario().sim)(dt=0.01, duration=0.5))\n"
        "plot_trajectory(simulate(s))\n"
        "print('matplotlib.pyplot' in sys.modules)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"


def test_import_hnbf_plotting_is_light() -> None:
    code = "import sys, hnbf.apps.plotting\nprint('matplotlib' in sys.modules)\n"
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    )
    assert result.stdout.strip() == "False"


@pytest.mark.filterwarnings("ignore:a scan has no return at all")  # an empty world
def test_plots_of_an_empty_world_and_a_custom_controller(tmp_path: Path) -> None:
    from hnbf.apps.sim.scenario import Scenario

    empty = Scenario.from_dict(
        {"robot": {"start": [0.0, 0.0, 0.0]}, "controller": {"waypoints": [[1.0, 0.0]]}},
        source="empty",
    )
    result = simulate(empty, controller=lambda state, t: (0.2, 0.5))
    assert result.min_h == float("inf")  # nothing was ever measured
    paths = save_plots(result, tmp_path)
    for path in paths:
        read_png(path)
    figure = plot_trajectory(result)
    (legend,) = figure.legends
    labels = [t.get_text() for t in legend.get_texts()]
    assert "waypoints" not in labels  # a custom controller follows no waypoints


def test_a_trace_from_plain_arrays_draws_the_same_figures(
    runs: tuple[SimulationResult, SimulationResult], tmp_path: Path
) -> None:
    """A user's own loop, given as arrays, gets the figure of the simulator's result."""
    from hnbf.apps.plotting import Trace

    filtered, _ = runs
    scenario = filtered.scenario
    trace = Trace(
        filtered.times.tolist(),
        filtered.states.tolist(),
        h=filtered.h.tolist(),
        u=filtered.inputs,
        u_nominal=filtered.nominal_inputs,
        clearance=filtered.clearance,
        radius=scenario.robot.radius,
        nid_offset=scenario.robot.nid_offset,
        waypoints=np.asarray(scenario.controller.waypoints),
        waypoints_reached=filtered.waypoints_reached,
        obstacles=scenario.obstacles,
        switch_times=filtered.switch_times,
        jump_values=filtered.jump_values,
        jump_admissible=filtered.jump_admissible,
        name=scenario.name,
    )
    import matplotlib.image

    for function in (plot_trajectory, plot_barrier):
        function(filtered, tmp_path / "result.png")
        function(trace, tmp_path / "trace.png")
        a = matplotlib.image.imread(tmp_path / "result.png")
        b = matplotlib.image.imread(tmp_path / "trace.png")
        assert a.shape == b.shape
        assert np.array_equal(a, b), function.__name__


def test_a_minimal_trace_needs_only_times_and_poses(tmp_path: Path) -> None:
    from hnbf.apps.plotting import Trace

    t = np.linspace(0.0, 4.0, 41)
    poses = np.column_stack([0.25 * t, np.sin(t) * 0.2, np.cos(t)])
    trace = Trace(t, poses)
    assert np.isnan(trace.h).all()
    assert trace.steps == 41
    assert trace.start.tolist() == poses[0].tolist()
    assert not trace.poses.flags.writeable
    for path in save_plots(trace, tmp_path):
        read_png(path)


@pytest.mark.parametrize("fmt", ["pdf", "svg"])
def test_save_plots_writes_vector_formats(fmt: str, tmp_path: Path) -> None:
    from hnbf.apps.plotting import Trace

    t = np.linspace(0.0, 1.0, 11)
    trace = Trace(t, np.column_stack([t, t, t]), h=1.0 - t)
    paths = save_plots(trace, tmp_path, format=fmt)
    assert [p.name for p in paths] == [f"trajectory.{fmt}", f"barrier.{fmt}"]
    head = paths[0].read_bytes()[:400]
    assert head.startswith(b"%PDF") if fmt == "pdf" else b"<svg" in head


def test_dpi_scales_the_raster(tmp_path: Path) -> None:
    import matplotlib.image

    from hnbf.apps.plotting import Trace

    t = np.linspace(0.0, 1.0, 11)
    trace = Trace(t, np.column_stack([t, t, t]))
    small = matplotlib.image.imread(save_plots(trace, tmp_path / "a", dpi=60)[0])
    large = matplotlib.image.imread(save_plots(trace, tmp_path / "b", dpi=240)[0])
    assert large.shape[0] == pytest.approx(4 * small.shape[0], rel=0.02)


def test_trace_and_save_plots_reject_bad_input(tmp_path: Path) -> None:
    from hnbf.apps.plotting import Trace
    from hnbf.errors import DimensionError, InvalidParameterError

    t = np.linspace(0.0, 1.0, 5)
    poses = np.zeros((5, 3))
    with pytest.raises(DimensionError, match=r"poses: got shape \(4, 3\), expected shape \(5x3\)"):
        Trace(t, poses[:4])
    with pytest.raises(DimensionError, match=r"h: got shape \(3,\), expected shape \(5,\)"):
        Trace(t, poses, h=[0.0, 1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="decreasing"):
        Trace(t[::-1], poses)
    with pytest.raises(InvalidParameterError, match="radius"):
        Trace(t, poses, radius=0.0)
    with pytest.raises(InvalidParameterError, match="format: got 'jpg'"):
        save_plots(Trace(t, poses), tmp_path, format="jpg")
    with pytest.raises(InvalidParameterError, match="dpi"):
        save_plots(Trace(t, poses), tmp_path, dpi=-1.0)
