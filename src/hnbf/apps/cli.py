"""The ``hnbf`` command line (also ``python -m hnbf``).

Subcommands::

    hnbf demo [--out DIR] [--format png|pdf|svg] [--dpi DPI] [--animate [FILE]]
        Run the experiment of Sec. V (Fig. 2, Fig. 3): the paper scenario with the
        safety filter, and once more with the nominal controller alone.
    hnbf simulate SCENARIO.toml [--out DIR] [--no-plots] [--nominal-only]
            [--format png|pdf|svg] [--dpi DPI] [--animate [FILE]] [--frames N]
            [--write-bag OUT.bag]
        Run one scenario file (layout in docs/scenarios.md); a file with [[robots]]
        tables runs every robot under hnbf.MultiRobotFilter (docs/scenarios.md,
        Multi-robot scenarios). --write-bag also writes the run's /scan, /odom and
        nominal /cmd_vel as a ROS 1 bag for ``hnbf replay`` (docs/ros.md).
    hnbf campaign --scenarios N [--workers W] [--out DIR] [--seed S]
        Run N random scenarios in parallel, filtered and nominal-only, and write
        campaign.csv and summary.json (docs/reliability.md).
    hnbf campaign SPEC.toml --out DIR [--scheduler local|dask] [--address ADDR] [--resume]
            [--workers W] [--no-figures]
        Expand a campaign file into runs (a sweep over filter, sensor and controller
        parameters), run them locally or on Dask, streaming results.csv; then write
        summary.json, report.md and figures (docs/campaigns.md).
    hnbf bench [--out DIR] [--quick]
        Run every benchmark of the source checkout's benchmarks/ package and write
        report.md and bench.png (docs/benchmarks.md).
    hnbf ros [ROS ARGS ...]
        The ROS 1 safety node (rospy): scan, odom, cmd_vel_nominal in; cmd_vel and
        safety_status out; remappings and _param:=value as ROS arguments (docs/ros.md).
    hnbf replay BAG --scan-topic /scan [--odom-topic T] [--cmd-topic T] --out DIR
        [--write-bag OUT]
        Run the node's core over a ROS 1 or ROS 2 bag, no ROS needed: summary.json,
        replay.csv, h.png, command.png, scan_min_h.png (docs/ros.md).

Each run writes into DIR: ``summary.json``, ``trajectory.csv`` and, unless
``--no-plots``, ``trajectory.png`` (Fig. 2 style) and ``barrier.png`` (Fig. 3 style), in
the ``--format`` and at the ``--dpi`` given. ``--animate`` also writes ``animation.gif``
(or the FILE given, inside DIR when relative; ``.mp4`` needs ffmpeg) of at most
``--frames`` frames (default 120).

A run that stalls (less than ``sim.stall_progress`` of progress towards its waypoint over
``sim.stall_window``, docs/scenarios.md) prints a ``STALLED`` line and sets ``stalled`` in
summary.json; a stall is not a failure of the safety filter, so it keeps exit status 0. A
fleet prints a line per robot still stalled at the end and one line for those that got going
again; ``-v``/``--verbose`` (before or after the subcommand) lists each of them, and lets
Dask's INFO log of a ``--scheduler dask`` campaign through.

Exit status: 0 on success, 1 when the robot collided (for ``campaign``: when a filtered
run collided), 2 for bad input (a malformed scenario, an unusable parameter, ``bench``
outside a source checkout): the message goes to stderr, without a traceback.

Adding a subcommand is one function: write ``add_<name>_command(subparsers)``, which
creates its parser with ``subparsers.add_parser`` and sets ``func`` (a callable taking
the parsed namespace and returning the exit status), and append it to
:data:`SUBCOMMANDS`.
"""

from __future__ import annotations

import argparse
import bisect
import logging
import math
import os
import sys
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hnbf.errors import HNBFError, InvalidParameterError, MissingExtraWarning

if TYPE_CHECKING:
    from hnbf.apps.sim.multi import MultiSimulationResult
    from hnbf.apps.sim.multi_scenario import MultiScenario
    from hnbf.apps.sim.scenario import Scenario
    from hnbf.apps.sim.simulate import SimulationResult

__all__ = ["EXIT_BAD_INPUT", "EXIT_COLLISION", "EXIT_OK", "SUBCOMMANDS", "build_parser", "main"]

EXIT_OK = 0
EXIT_COLLISION = 1
EXIT_BAD_INPUT = 2

SubParsers = Any  # argparse._SubParsersAction, which is private


class _Progress:
    """A tqdm bar on stderr that only appears on a terminal, once a run takes > 1 s."""

    def __init__(self, label: str, delay: float = 1.0) -> None:
        self.label = label
        self.delay = delay
        self.enabled = sys.stderr.isatty()
        self.started = time.perf_counter()
        self.bar: Any = None

    def __call__(self, t: float, duration: float) -> None:
        if not self.enabled:
            return
        if self.bar is None:
            if time.perf_counter() - self.started < self.delay:
                return
            from tqdm import tqdm

            self.bar = tqdm(
                total=round(duration, 3), desc=self.label, unit="s", leave=False, file=sys.stderr
            )
        self.bar.n = round(min(t, duration), 3)
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def _run(scenario: Scenario, *, nominal_only: bool, label: str) -> SimulationResult:
    from hnbf.apps.sim.simulate import simulate

    progress = _Progress(label)
    try:
        return simulate(scenario, nominal_only=nominal_only, progress=progress)
    finally:
        progress.close()


def _write(result: SimulationResult, out: Path, *, prefix: str = "") -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    return [
        result.write_summary(out / f"{prefix}summary.json"),
        result.write_csv(out / f"{prefix}trajectory.csv"),
    ]


def _describe(result: SimulationResult) -> str:
    summary = result.summary()
    timing = summary["filter_time_us"]
    mode = "nominal only" if result.nominal_only else "filtered"
    lines = [
        f"{result.scenario.name} ({mode}): {summary['final_time']:.2f} s simulated in "
        f"{result.wall_time:.1f} s, {summary['steps']} steps",
    ]
    if result.collided:
        lines.append(f"  COLLISION at t = {result.collision_time:.2f} s")
    if result.stalled:
        lines.append(_describe_stall(result))
    lines.append(
        f"  collided: {'yes' if summary['collided'] else 'no'}   "
        f"stalled: {'yes' if summary['stalled'] else 'no'}   "
        f"min clearance: {summary['min_clearance']:.4f} m   "
        f"min h: {summary['min_h']:.4g} m²"
    )
    lines.append(
        f"  waypoints: {summary['waypoints_reached']}/{summary['waypoints_total']}   "
        f"switches: {result.switch_times.size} ({summary['jump_violations']} inadmissible)   "
        f"relaxed steps: {summary['relaxed_steps']}   "
        f"recovering steps (h < 0): {summary['recovering_steps']}"
    )
    if timing["median"] is not None:
        lines.append(
            f"  filter time per step: median {timing['median']:.0f} µs, "
            f"p99 {timing['p99']:.0f} µs, max {timing['max']:.0f} µs"
        )
    return "\n".join(lines)


def _describe_stall(result: SimulationResult) -> str:
    """The STALLED line: when and where, the rule that fired and whether it lasted."""
    sim = result.scenario.sim
    when, where = result.stall_time, result.stall_position
    assert when is not None  # only called for a stalled run
    assert where is not None
    # The step at a switch time already heads for the next waypoint (stall_steps).
    heading_for = bisect.bisect_right(result.waypoint_times, when)
    total = len(result.scenario.controller.waypoints)
    ending = "still stalled at the end" if result.stalled_at_end else "it got going again later"
    return (
        f"  STALLED at t = {when:.2f} s at (x, y) = ({where[0]:.3f}, {where[1]:.3f}) m: less "
        f"than {sim.stall_progress:g} m closer to waypoint {heading_for % total + 1} in "
        f"{sim.stall_window:g} s; {ending}"
    )


def _print_written(paths: Sequence[Path]) -> None:
    for path in paths:
        print(f"  wrote {path}")


def _animation_path(args: argparse.Namespace, out: Path) -> Path | None:
    """Where ``--animate`` writes (inside ``out`` when relative), or None without it."""
    if args.animate is None:
        return None
    path = Path(args.animate)
    return path if path.is_absolute() else out / path


def _animate_single(result: SimulationResult, args: argparse.Namespace, out: Path) -> list[Path]:
    target = _animation_path(args, out)
    if target is None:
        return []
    from hnbf.apps.plotting import animate, scanned_trace

    return [animate(scanned_trace(result), target, max_frames=args.frames)]


def _command_demo(args: argparse.Namespace) -> int:
    from hnbf.apps.plotting import save_plots
    from hnbf.apps.sim.scenario import paper_scenario

    scenario = paper_scenario()
    out = Path(args.out)
    result = _run(scenario, nominal_only=False, label="filtered")
    nominal = _run(scenario, nominal_only=True, label="nominal only")
    written = _write(result, out)
    written += _write(nominal, out, prefix="nominal_")
    written += save_plots(result, out, nominal=nominal, format=args.format, dpi=args.dpi)
    written += _animate_single(result, args, out)
    print(_describe(result))
    print(_describe(nominal))
    _print_written(written)
    return EXIT_COLLISION if result.collided else EXIT_OK


def _command_simulate(args: argparse.Namespace) -> int:
    from hnbf.apps.sim.multi_scenario import MultiScenario, load_any_scenario

    scenario = load_any_scenario(args.scenario)
    out = Path(args.out) if args.out is not None else Path("out") / scenario.name
    if isinstance(scenario, MultiScenario):
        if args.write_bag is not None:
            raise HNBFError(
                f"{scenario.source}: got --write-bag for a multi-robot file ([[robots]]), "
                "expected a single-robot file (a bag holds one robot's scan, odom and cmd_vel)"
            )
        return _simulate_fleet(scenario, args, out)
    bag = None if args.write_bag is None else Path(args.write_bag)
    if bag is not None and bag.exists():  # before the run, not after it
        raise HNBFError(f"--write-bag: got {str(bag)!r}, expected a path that does not exist yet")
    label = "nominal only" if args.nominal_only else "filtered"
    result = _run(scenario, nominal_only=args.nominal_only, label=label)
    written = _write(result, out)
    if bag is not None:
        from hnbf.apps.replay import write_simulation_bag

        written.append(write_simulation_bag(result, bag))
    if not args.no_plots:
        from hnbf.apps.plotting import save_plots

        written += save_plots(result, out, format=args.format, dpi=args.dpi)
    written += _animate_single(result, args, out)
    print(_describe(result))
    _print_written(written)
    return EXIT_COLLISION if result.collided else EXIT_OK


def _simulate_fleet(scenario: MultiScenario, args: argparse.Namespace, out: Path) -> int:
    """``hnbf simulate`` of a multi-robot file: every robot under one MultiRobotFilter."""
    from hnbf.apps.sim.multi import simulate_multi

    if args.nominal_only:
        raise HNBFError(
            f"{scenario.source}: got --nominal-only for a multi-robot file ([[robots]]), "
            "expected a single-robot file; the fleet always runs filtered"
        )
    animation = _animation_path(args, out)
    progress = _Progress(f"{scenario.n_robots} robots")
    try:
        result = simulate_multi(scenario, progress=progress, record_scans=animation is not None)
    finally:
        progress.close()
    out.mkdir(parents=True, exist_ok=True)
    # At most about 200,000 rows: every step for a small fleet, every k-th for a large one.
    every = max(1, math.ceil(result.n_robots * result.steps / 200_000))
    written = [
        result.write_summary(out / "summary.json"),
        result.write_csv(out / "trajectory.csv", every=every),
    ]
    if not args.no_plots or animation is not None:
        from hnbf.apps.plotting import Trace

        traces = Trace.from_multi(result)
    if not args.no_plots:
        from hnbf.apps.plotting import save_plots

        written += save_plots(traces, out, format=args.format, dpi=args.dpi)
    if animation is not None:
        from hnbf.apps.plotting import animate

        pairs = result.almost_active_pairs
        written.append(animate(traces, animation, pairs=pairs, max_frames=args.frames))
    print(_describe_fleet(result, verbose=args.verbose))
    _print_written(written)
    return EXIT_COLLISION if result.any_collision else EXIT_OK


def _describe_fleet(result: MultiSimulationResult, *, verbose: bool = False) -> str:
    """The fleet's summary lines: one STALLED line per robot still stalled at the end, and
    one line for those that got going again (each of them with ``verbose``)."""
    summary = result.summary()
    total = summary["total"]
    timing = total["filter_time_us"]
    distance = total["min_pairwise_distance"]
    lines = [
        f"{result.scenario.name} ({total['robots']} robots, {total['mode']}): "
        f"{total['final_time']:.2f} s simulated in {result.wall_time:.1f} s, "
        f"{total['steps']} steps",
        f"  collisions: {total['collisions_obstacle']} with obstacles, "
        f"{total['collisions_robot']} between robots   min pairwise distance: "
        + ("none" if distance is None else f"{distance:.4f} m")
        + "   min h: "
        + ("none" if total["min_h"] is None else f"{total['min_h']:.4g} m²"),
        f"  waypoints: {total['waypoints_reached']}/{total['waypoints_total']}   "
        f"stalled: {total['stalled']} robots ({total['stalled_at_end']} at the end)"
        + ("   DEADLOCK" if total["deadlock"] else "")
        + f"   relaxed steps: {total['relaxed_steps']}"
        + f"   recovering steps (h < 0): {total['recovering_steps']}",
    ]
    recovered: list[dict[str, Any]] = []
    for robot in summary["per_robot"]:
        if robot["collision_time"] is not None:
            lines.append(
                f"  COLLISION robot {robot['robot']} at t = {robot['collision_time']:.2f} s"
                + (f" with robots {robot['collided_with']}" if robot["collided_with"] else "")
            )
        if robot["stalled"] and not (robot["stalled_at_end"] or verbose):
            recovered.append(robot)
        elif robot["stalled"]:
            x, y = robot["stall_position"]
            ending = "still stalled at the end" if robot["stalled_at_end"] else "got going again"
            lines.append(
                f"  STALLED robot {robot['robot']} at t = {robot['stall_time']:.2f} s at "
                f"(x, y) = ({x:.3f}, {y:.3f}) m; {ending}"
            )
    if recovered:
        times = [robot["stall_time"] for robot in recovered]
        lines.append(
            f"  STALLED and got going again: {_robot_list([r['robot'] for r in recovered])} "
            f"(stalls from t = {min(times):.2f} to {max(times):.2f} s; -v lists each)"
        )
    if timing["median"] is not None:
        lines.append(
            f"  filter time per step (all robots): median {timing['median']:.0f} µs, "
            f"p99 {timing['p99']:.0f} µs, max {timing['max']:.0f} µs"
        )
    return "\n".join(lines)


def _robot_list(robots: Sequence[int]) -> str:
    """ "robot 3", or "robots 0–15" for a run of numbers, "robots 1, 4, 7" otherwise."""
    if len(robots) == 1:
        return f"robot {robots[0]}"
    if list(robots) == list(range(robots[0], robots[-1] + 1)):
        return f"{len(robots)} robots ({robots[0]}–{robots[-1]})"
    return f"{len(robots)} robots ({', '.join(str(r) for r in robots)})"


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a positive number") from None
    if not value > 0.0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"got {text}, expected a positive finite number")
    return value


def _add_figure_options(parser: argparse.ArgumentParser, *, frames: bool = True) -> None:
    """``--format``, ``--dpi``, ``--animate`` (and ``--frames``) for a command that draws."""
    parser.add_argument(
        "--format",
        choices=("png", "pdf", "svg"),
        default="png",
        help="file format of the figures (default: png)",
    )
    parser.add_argument(
        "--dpi", type=_positive_float, default=None, help="raster resolution (default: 120)"
    )
    parser.add_argument(
        "--animate",
        nargs="?",
        const="animation.gif",
        default=None,
        metavar="FILE",
        help="also write an animation (default FILE: animation.gif in the output directory; "
        ".mp4 needs ffmpeg)",
    )
    if frames:
        parser.add_argument(
            "--frames",
            type=_positive_int,
            default=120,
            help="most frames of the animation, evenly spaced in time (default: 120)",
        )


def add_demo_command(subparsers: SubParsers) -> None:
    """``hnbf demo``: the experiment of Sec. V."""
    parser = subparsers.add_parser(
        "demo",
        help="run the paper experiment (Sec. V, Fig. 2 and Fig. 3)",
        description=(
            "Run the paper scenario twice, with the LIDAR safety filter and with the nominal "
            "controller alone, and write summary.json, trajectory.csv, trajectory.png and "
            "barrier.png (plus nominal_summary.json and nominal_trajectory.csv)."
        ),
    )
    parser.add_argument("--out", default="out/demo", help="output directory (default: out/demo)")
    _add_figure_options(parser)
    parser.set_defaults(func=_command_demo)


def add_simulate_command(subparsers: SubParsers) -> None:
    """``hnbf simulate``: run one scenario file."""
    parser = subparsers.add_parser(
        "simulate",
        help="simulate a scenario TOML file",
        description=(
            "Simulate a scenario file (layout: docs/scenarios.md); a file with [[robots]] "
            "tables runs every robot under hnbf.MultiRobotFilter and reports each robot and "
            "the total in summary.json (docs/scenarios.md, Multi-robot scenarios)."
        ),
    )
    parser.add_argument("scenario", type=Path, help="the scenario .toml file")
    parser.add_argument("--out", default=None, help="output directory (default: out/<name>)")
    parser.add_argument("--no-plots", action="store_true", help="skip trajectory.png/barrier.png")
    parser.add_argument(
        "--nominal-only", action="store_true", help="apply the nominal controller unfiltered"
    )
    parser.add_argument(
        "--write-bag",
        default=None,
        metavar="OUT.bag",
        help="also write the run as a ROS 1 bag for `hnbf replay`: /scan (LaserScan), /odom "
        "(Odometry), /cmd_vel (the nominal Twist); needs rosbags (the ros extra)",
    )
    _add_figure_options(parser)
    parser.set_defaults(func=_command_simulate)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"got {text!r}, expected a positive integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"got {value}, expected a positive integer")
    return value


def _command_campaign_spec(args: argparse.Namespace) -> int:
    from hnbf.apps.campaign.engine import read_results, run_spec_campaign
    from hnbf.apps.campaign.report import write_report
    from hnbf.apps.campaign.spec import load_spec

    spec = load_spec(args.spec)
    progress = _CountProgress("runs")
    try:
        done = run_spec_campaign(
            spec,
            Path(args.out),
            scheduler=args.scheduler,
            address=args.address,
            workers=args.workers,
            resume=args.resume,
            progress=progress,
        )
    finally:
        progress.close()
    rows = read_results(done.results)
    written = [done.results]
    written += write_report(spec, rows, Path(args.out), figures=not args.no_figures)
    collisions = sum(1 for row in rows if row["mode"] == "filtered" and row["collided"])
    errors = sum(1 for row in rows if row["error"])
    print(
        f"campaign {spec.name}: {done.total} runs ({done.skipped} resumed, {done.executed} "
        f"run now in {done.wall_time:.1f} s, {done.runs_per_second:.2f} runs/s); "
        f"{collisions} filtered runs collided, {errors} failed"
    )
    _print_written(written)
    return EXIT_COLLISION if collisions else EXIT_OK


def _command_campaign(args: argparse.Namespace) -> int:
    if args.spec is not None:
        if args.scenarios is not None:
            raise InvalidParameterError(
                f"--scenarios: got {args.scenarios} with {args.spec}, expected one of them"
            )
        return _command_campaign_spec(args)
    if args.scenarios is None:
        raise InvalidParameterError(
            "campaign: got neither a SPEC.toml nor --scenarios N, expected one of them"
        )
    if args.scheduler != "local" or args.address is not None or args.resume:
        raise InvalidParameterError(
            "--scheduler/--address/--resume: got them with --scenarios, expected a SPEC.toml"
        )
    from hnbf.apps.campaign import CampaignConfig, run_campaign
    from hnbf.apps.sim.random_scenarios import RandomScenarioConfig

    config = CampaignConfig(scenario=RandomScenarioConfig(duration=args.duration))
    progress = _CountProgress("scenarios")
    try:
        result = run_campaign(
            args.scenarios,
            workers=args.workers,
            seed=args.seed,
            config=config,
            progress=progress,
        )
    finally:
        progress.close()
    written = result.write(Path(args.out))
    print(result.format_summary())
    _print_written(written)
    return EXIT_COLLISION if result.summary()["filtered"]["collisions"] else EXIT_OK


class _CountProgress:
    """A tqdm bar over finished tasks on stderr, only on a terminal."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        if not sys.stderr.isatty():
            return
        if self.bar is None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=self.label, leave=False, file=sys.stderr)
        self.bar.n = done
        self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


def add_campaign_command(subparsers: SubParsers) -> None:
    """``hnbf campaign``: a falsification campaign on random scenarios."""
    parser = subparsers.add_parser(
        "campaign",
        help="run many random scenarios in parallel (falsification campaign)",
        description=(
            "With SPEC.toml: expand the campaign file (a scenario generator or scenario files, "
            "and a sweep over eps, gamma, safe_distance, nid_offset, dt, lidar_period, "
            "noise_std, dropout, controller, mode, seeds) into runs, run them on local "
            "processes or Dask, stream DIR/results.csv (one row per run), and write "
            "summary.json, report.md and figures (docs/campaigns.md). With --scenarios N: draw "
            "N random scenarios (1-40 obstacles, random filter parameters, random "
            "waypoints), run each with the safety filter and with the nominal controller "
            "alone on W local processes, and write campaign.csv (one row per scenario) and "
            "summary.json; the summary is printed. Definitions: docs/reliability.md."
        ),
    )
    parser.add_argument(
        "spec",
        nargs="?",
        default=None,
        help="a campaign file SPEC.toml (docs/campaigns.md); without it, --scenarios N",
    )
    parser.add_argument(
        "--scenarios", type=_positive_int, default=None, help="number of random scenarios N"
    )
    parser.add_argument(
        "--workers", type=_positive_int, default=None, help="processes (default: one per core)"
    )
    parser.add_argument("--out", default="out/campaign", help="output directory")
    parser.add_argument("--seed", type=int, default=0, help="campaign seed (default: 0)")
    parser.add_argument(
        "--duration", type=float, default=60.0, help="simulated time per run [s] (default: 60)"
    )
    parser.add_argument(
        "--scheduler",
        choices=("local", "dask"),
        default="local",
        help="local processes (default) or Dask (pip install 'hnbf[dask]'); SPEC.toml only",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="Dask scheduler tcp://HOST:PORT (default: a LocalCluster started here)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="keep the runs in DIR/results.csv, run the rest"
    )
    parser.add_argument(
        "--no-figures", action="store_true", help="write no figures (no matplotlib needed)"
    )
    parser.set_defaults(func=_command_campaign)


def _benchmarks_module() -> Any:
    """Import the source checkout's top-level ``benchmarks`` package.

    ``benchmarks/`` is not installed with hnbf; it sits at the repository root, next to
    ``src/``. When this file is ``<root>/src/hnbf/apps/cli.py`` and ``<root>/benchmarks`` exists,
    the root goes on ``sys.path``.
    """
    import importlib

    root = Path(__file__).resolve().parents[3]
    if (root / "benchmarks" / "__init__.py").is_file() and (root / "src" / "hnbf").is_dir():
        if str(root) not in sys.path:
            sys.path.insert(0, str(root))
        module = importlib.import_module("benchmarks")
        found = getattr(module, "__file__", None)
        if found is not None and Path(found).resolve().parent == root / "benchmarks":
            return module
    raise HNBFError(
        "the benchmarks live in the source checkout, not in the installed package: got hnbf "
        f"from {Path(__file__).resolve().parent}, expected <checkout>/src/hnbf next to "
        "<checkout>/benchmarks/; clone the repository and install it with `pip install -e .`"
    )


def _command_bench(args: argparse.Namespace) -> int:
    benchmarks = _benchmarks_module()
    written = benchmarks.run_all(Path(args.out), quick=args.quick)
    print(Path(written[0]).read_text(encoding="utf-8"))
    _print_written(written)
    return EXIT_OK


def add_bench_command(subparsers: SubParsers) -> None:
    """``hnbf bench``: every benchmark, one report (source checkout only)."""
    parser = subparsers.add_parser(
        "bench",
        help="run the benchmarks (source checkout only)",
        description=(
            "Run the QP backend, LIDAR step, eps and safety-filter benchmarks in one process "
            "(the same as `python -m benchmarks`) and write report.md, bench.png and the raw "
            "JSON into DIR. Needs the repository's benchmarks/ folder next to src/."
        ),
    )
    parser.add_argument("--out", default="out/bench", help="output directory (default: out/bench)")
    parser.add_argument(
        "--quick", action="store_true", help="few samples per case (a smoke test, not numbers)"
    )
    parser.set_defaults(func=_command_bench)


def _command_ros(args: argparse.Namespace) -> int:
    from hnbf.robots.ros.ros1 import main as ros1_main

    return ros1_main(["hnbf", *args.ros_args])


def add_ros_command(subparsers: SubParsers) -> None:
    """``hnbf ros``: the ROS 1 safety node."""
    parser = subparsers.add_parser(
        "ros",
        help="run the safety filter as a ROS 1 node (rospy)",
        description=(
            "Subscribe to scan (sensor_msgs/LaserScan), odom (nav_msgs/Odometry, optional) "
            "and cmd_vel_nominal (geometry_msgs/Twist); publish cmd_vel (geometry_msgs/Twist) "
            "and safety_status (diagnostic_msgs/DiagnosticArray). Private parameters "
            "~nid_offset, ~safe_distance, ~gamma, ~eps, ~max_linear, ~max_angular, "
            "~max_scan_age, ~max_command_age, ~rate, ~on_blind, ~sensor_pose (docs/ros.md)."
        ),
    )
    parser.add_argument(
        "ros_args",
        nargs=argparse.REMAINDER,
        help="ROS arguments: remappings (scan:=/base_scan), __name:=, __ns:=, _rate:=50",
    )
    parser.set_defaults(func=_command_ros)


def _command_replay(args: argparse.Namespace) -> int:
    from hnbf.apps.replay import replay_bag, write_bag

    result = replay_bag(
        args.bag,
        scan_topic=args.scan_topic,
        odom_topic=args.odom_topic,
        cmd_topic=args.cmd_topic,
        nominal=args.nominal,
        keep_steps=False,  # a record a scan: what the outputs read, for a bag of any length
    )
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MissingExtraWarning)
        written = result.write(Path(args.out), plots=not args.no_plots)
    for warning in caught:
        print(f"hnbf replay: warning: {warning.message}", file=sys.stderr)
    if args.write_bag is not None:
        written.append(write_bag(result, args.write_bag, topic=args.filtered_topic))
    summary = result.summary()
    timing = summary["step_time_us"]
    statuses = ", ".join(f"{k} {v}" for k, v in summary["statuses"].items() if v)
    min_h = "none" if summary["min_h"] is None else f"{summary['min_h']:.4g} m²"
    print(
        f"{result.bag.name}: {summary['scans']} scans ({statuses}); min h {min_h}; "
        f"{summary['modified']} commands changed; step median {timing['median']:.0f} µs, "
        f"p99 {timing['p99']:.0f} µs"
    )
    _print_written(written)
    return EXIT_OK


def add_replay_command(subparsers: SubParsers) -> None:
    """``hnbf replay``: the node's core over a recorded bag."""
    from hnbf.apps.replay import DEFAULT_FILTERED_TOPIC, DEFAULT_NOMINAL

    parser = subparsers.add_parser(
        "replay",
        help="run the safety filter over a ROS 1 or ROS 2 bag (no ROS needed)",
        description=(
            "Feed a recorded bag's scans (and odometry and nominal commands, when given) to "
            "the safety node's core and write summary.json, replay.csv, h.png, command.png "
            "and scan_min_h.png into DIR (docs/ros.md)."
        ),
    )
    parser.add_argument("bag", type=Path, help="a ROS 1 .bag file or a ROS 2 bag folder")
    parser.add_argument("--scan-topic", default="/scan", help="LaserScan topic (default: /scan)")
    parser.add_argument("--odom-topic", default=None, help="Odometry topic (default: none)")
    parser.add_argument(
        "--cmd-topic",
        default=None,
        help="Twist/TwistStamped topic of the nominal command (default: the constant --nominal)",
    )
    parser.add_argument(
        "--nominal",
        type=float,
        nargs=2,
        metavar=("V", "OMEGA"),
        default=DEFAULT_NOMINAL,
        help=(
            f"constant nominal v [m/s], ω [rad/s] without --cmd-topic "
            f"(default: {DEFAULT_NOMINAL[0]:g} {DEFAULT_NOMINAL[1]:g})"
        ),
    )
    parser.add_argument("--out", default="out/replay", help="output directory")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    parser.add_argument(
        "--write-bag", default=None, help="write a copy of the bag with the filtered command"
    )
    parser.add_argument(
        "--filtered-topic",
        default=DEFAULT_FILTERED_TOPIC,
        help=f"topic of the filtered command in --write-bag (default: {DEFAULT_FILTERED_TOPIC})",
    )
    parser.set_defaults(func=_command_replay)


SUBCOMMANDS: list[Callable[[SubParsers], None]] = [
    add_demo_command,
    add_simulate_command,
    add_campaign_command,
    add_bench_command,
    add_ros_command,
    add_replay_command,
]
"""Functions that each add one subcommand to the parser (see the module docstring)."""


def build_parser() -> argparse.ArgumentParser:
    """Return the ``hnbf`` argument parser with every subcommand of :data:`SUBCOMMANDS`."""
    from hnbf import __version__

    parser = argparse.ArgumentParser(
        prog="hnbf",
        description="Hybrid nonsmooth barrier functions: LIDAR safety filter simulations.",
    )
    parser.add_argument("--version", action="version", version=f"hnbf {__version__}")
    parser.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="log progress details (Dask's included) and list every stalled robot",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add_command in SUBCOMMANDS:
        add_command(subparsers)
    for command in subparsers.choices.values():  # -v also after the subcommand
        command.add_argument(
            "-v",
            "--verbose",
            action="store_true",
            default=argparse.SUPPRESS,
            help="log progress details and list every stalled robot (as hnbf -v)",
        )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 ok, 1 collision, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        status: int = args.func(args)
    except HNBFError as error:
        print(f"hnbf {args.command}: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        # The reader of stdout went away (``hnbf demo | head``); the outputs are written.
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - silence the flush at exit
        return EXIT_OK
    return status
