"""The ``hnbf ros`` node on a live ROS 1 graph: a real rosmaster on loopback, real scans.

One rosmaster on a free 127.0.0.1 port, two nodes (``hnbf ros`` as subprocesses: A on the
root namespace, B under ``/b``) and a driver process (``live_driver.py``) that publishes 150
real scans of the CCNY bag (indices 120–269, 15 s at the recorded 10 Hz, through the closest
approach of the recording at 18 s) plus 35 more for the fault phases, and nominal Twists at
20 Hz. Checked here, after the run:

* every ``cmd_vel`` of a filtered command equals ``LidarSafetyFilter.filter`` on the same
  scan and nominal to 1e-9, and every scan got its command;
* scan silent → a stop, status "stale", within max_scan_age + one period (+ 0.1 s for the two
  loopback hops and the scheduling of a loaded 2-core machine); zeros until scans resume;
* nominal silent → zero, status "no_nominal";
* all-NaN scans → zero, status "blind";
* SIGKILL (node B) → no command after the kill; SIGINT (node A) → exactly one zero command,
  status "shutdown", and nothing after it;
* ``examples/ros/hnbf_safety/launch/turtlebot3_safety.launch`` under roslaunch (skipped
  without roslaunch) starts the node with the model's parameters and exits on SIGINT.

The scan-in → command-out latency (driver publish → driver receipt, two loopback hops) is
printed, not asserted. Every process is started here and ended here by its own pid. The test
skips where rospy or rosmaster is absent (``make ros-env``, docs/ros.md).
"""

from __future__ import annotations

import itertools
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hnbf import LidarSafetyFilter
from real_scans import BAG_NAME, iter_bag_scans, require_shared_data_dir

FIRST = 120
COUNT = 150
MAX_SCAN_AGE = 0.5
MAX_COMMAND_AGE = 0.5
RATE = 50.0
PERIOD = 1.0 / RATE
MARGIN = 0.1
FILTERED = ("optimal", "unconstrained", "relaxed", "recovering")
SUPERSEDED = 0.05  # [s]: a scan followed this soon by the next may be dropped (queue_size=1)


def _require_ros() -> None:
    try:
        import rospy  # noqa: F401
    except ImportError as error:
        pytest.skip(
            f"ROS 1 not importable ({error}): apt-get install python3-rospy python3-rosmaster "
            "python3-sensor-msgs python3-geometry-msgs python3-nav-msgs python3-std-msgs "
            "python3-diagnostic-msgs, then make ros-env (docs/ros.md)"
        )
    if shutil.which("rosmaster") is None:
        pytest.skip("rosmaster not on PATH: apt-get install python3-rosmaster")


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _stop(process: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> None:
    """End one process we started, by its pid: ``sig``, then SIGKILL after 5 s."""
    if process.poll() is None:
        os.kill(process.pid, sig)
        try:
            process.wait(5.0)
        except subprocess.TimeoutExpired:
            os.kill(process.pid, signal.SIGKILL)
            process.wait(5.0)


@pytest.fixture(scope="module")
def ros_env(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, str]]:
    """A rosmaster on a free loopback port; the environment that points at it."""
    _require_ros()
    home = tmp_path_factory.mktemp("ros_home")
    port = _free_port()
    env = dict(os.environ)
    env.update(
        ROS_MASTER_URI=f"http://127.0.0.1:{port}",
        ROS_IP="127.0.0.1",
        ROS_HOME=str(home),
        ROS_LOG_DIR=str(home / "log"),
        PYTHONUNBUFFERED="1",
    )
    env.pop("ROS_HOSTNAME", None)
    master = subprocess.Popen(
        ["rosmaster", "--core", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        proxy = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])
        deadline = time.monotonic() + 20.0
        while True:
            try:
                proxy.getPid("/hnbf_test")
                break
            except OSError:
                if time.monotonic() > deadline or master.poll() is not None:
                    pytest.fail("rosmaster did not answer within 20 s")
                time.sleep(0.1)
        yield env
    finally:
        _stop(master)


def _node(env: dict[str, str], *ros_args: str, log: Path) -> subprocess.Popen[bytes]:
    handle = log.open("wb")
    return subprocess.Popen(
        [
            sys.executable, "-m", "hnbf", "ros",
            f"_rate:={RATE}", f"_max_scan_age:={MAX_SCAN_AGE}",
            f"_max_command_age:={MAX_COMMAND_AGE}", *ros_args,
        ],
        env=env, stdout=handle, stderr=subprocess.STDOUT,
    )  # fmt: skip


@pytest.fixture(scope="module")
def live_run(ros_env: dict[str, str], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Run nodes A and B and the driver once; return the driver's record."""
    bag = require_shared_data_dir(BAG_NAME)
    folder = tmp_path_factory.mktemp("live")
    node_a = _node(ros_env, log=folder / "node_a.log")
    node_b = _node(
        ros_env, "__name:=hnbf_safety_filter_b", "__ns:=/b", "_base_frame:=base_b",
        log=folder / "node_b.log",
    )  # fmt: skip
    record = folder / "record.json"
    driver = subprocess.Popen(
        [
            sys.executable, str(Path(__file__).with_name("live_driver.py")),
            "--bag", str(bag), "--first", str(FIRST), "--count", str(COUNT),
            "--node-a", str(node_a.pid), "--node-b", str(node_b.pid), "--out", str(record),
        ],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:
        output, _ = driver.communicate(timeout=90.0)
        # The driver sent SIGINT: A must exit by itself. rospy's shutdown (unregistering,
        # joining its threads) took over 10 s once on a loaded CI machine: 30 s of slack.
        node_a.wait(30.0)
        logs = "".join((folder / f"node_{n}.log").read_text(errors="replace")[-2000:] for n in "ab")
        assert driver.returncode == 0, output.decode(errors="replace") + logs
        assert node_a.returncode == 0, logs
        assert node_b.wait(5.0) == -signal.SIGKILL
    finally:
        for process in (driver, node_a, node_b):
            _stop(process)
    data: dict[str, Any] = json.loads(record.read_text(encoding="utf-8"))
    data["phase"] = dict(data["phases"])
    data["logs"] = {n: (folder / f"node_{n}.log").read_text(errors="replace") for n in "ab"}
    return data


def _reference(sensor_pose: tuple[float, float, float] | None = None) -> LidarSafetyFilter:
    return LidarSafetyFilter(
        0.05,
        0.2,
        gamma=100.0,
        eps=0.2,
        input_bounds=((-0.22, -2.84), (0.22, 2.84)),
        max_scan_age=MAX_SCAN_AGE,
        control_period=1.0 / RATE,  # the node's default ~control_period
        sensor_pose=sensor_pose,
    )


def _stamp(secs: int, nsecs: int) -> float:
    return secs + nsecs * 1e-9


def _commands(data: dict[str, Any], node: str) -> list[tuple[float, float, float, dict[str, str]]]:
    """(receive time, v, ω, status values) per command.

    The node publishes ``cmd_vel`` and then its status, so the k-th of one is the k-th of the
    other, up to the message in flight on one topic when the driver cleared its logs: the
    offset (at most 1) is the one at which every pair agrees on (v, ω).
    """
    cmds, statuses = data[f"{node}_cmd"], data[f"{node}_status"]
    sequences = [int(values["sequence"]) for _, values in statuses]
    assert sequences == list(range(sequences[0], sequences[0] + len(sequences)))  # none lost
    for offset in (0, 1, -1):
        pairs = [
            (cmds[k], statuses[k + offset])
            for k in range(len(cmds))
            if 0 <= k + offset < len(statuses)
        ]
        if all((c[1], c[2]) == (float(s[1]["v"]), float(s[1]["omega"])) for c, s in pairs):
            assert len(pairs) >= len(cmds) - 1
            return [(t, v, omega, values) for (t, v, omega), (_, values) in pairs]
    raise AssertionError("cmd_vel and safety_status do not pair up")


def test_every_command_is_the_filters_answer(live_run: dict[str, Any]) -> None:
    scans = list(iter_bag_scans())
    reference = _reference()
    published = {
        round(_stamp(s["secs"], s["nsecs"]), 6): s for s in live_run["scans"] if s["node"] == "a"
    }
    nominals = {(v, omega) for _, node, v, omega in live_run["nominals"] if node == "a"}
    answered: set[float] = set()
    checked = 0
    for _, v, omega, values in _commands(live_run, "a"):
        if values["status"] not in FILTERED:
            continue
        key = round(float(values["scan_stamp"]), 6)
        scan_record = published[key]
        assert not scan_record["nan"]
        nominal = (float(values["v_nominal"]), float(values["omega_nominal"]))
        assert nominal in nominals
        expected = reference.filter(scans[scan_record["bag_index"]], nominal)
        assert expected.status == values["status"]
        assert abs(v - expected.u[0]) <= 1e-9
        assert abs(omega - expected.u[1]) <= 1e-9
        answered.add(key)
        checked += 1
    real = {k for k, s in published.items() if not s["nan"] and not s.get("malformed")}
    commanded = {
        round(float(values["scan_stamp"]), 6)
        for *_, values in _commands(live_run, "a")
        if values["scan_stamp"] and values["status"] in (*FILTERED, "no_nominal")
    }
    # Every real scan got a command, unless the next scan (real, NaN or malformed) came less
    # than SUPERSEDED s after it: the subscriber's queue holds one message (queue_size=1, the
    # newest view of the world wins), and the driver publishes back to back where a phase
    # starts, so on a loaded machine that scan may be read only after the next one replaced it.
    order = sorted(published)
    superseded = {key for key, later in itertools.pairwise(order) if later - key < SUPERSEDED}
    assert real - superseded <= commanded, sorted(real - superseded - commanded)
    assert checked >= COUNT
    modified = sum(
        1
        for _, v, omega, values in _commands(live_run, "a")
        if values["status"] in FILTERED
        and (v, omega) != (float(values["v_nominal"]), float(values["omega_nominal"]))
    )
    assert modified > 0  # the subset holds the recording's closest approach


def test_scan_silent_stops_within_max_scan_age_and_a_period(live_run: dict[str, Any]) -> None:
    phase = live_run["phase"]
    last_scan = max(
        s["published"]
        for s in live_run["scans"]
        if s["node"] == "a" and s["published"] < phase["scan_silent"]
    )
    during = [c for c in _commands(live_run, "a") if last_scan < c[0] < phase["resume"]]
    stale = [c for c in during if c[3]["status"] == "stale"]
    assert stale, "no stale stop while the scan topic was silent"
    delay = stale[0][0] - last_scan
    print(f"\nscan silent: first stop {delay * 1e3:.0f} ms after the last scan")
    assert delay <= MAX_SCAN_AGE + PERIOD + MARGIN
    assert delay >= MAX_SCAN_AGE
    after = [c for c in during if c[0] >= stale[0][0]]
    assert all(c[1] == 0.0 and c[2] == 0.0 and c[3]["status"] == "stale" for c in after)


def test_nominal_silent_gives_zero(live_run: dict[str, Any]) -> None:
    phase = live_run["phase"]
    last_nominal = max(
        t for t, node, *_ in live_run["nominals"] if node == "a" and t < phase["nominal_resumed"]
    )
    late = [
        c
        for c in _commands(live_run, "a")
        if last_nominal + MAX_COMMAND_AGE + PERIOD + MARGIN < c[0] < phase["nominal_resumed"]
    ]
    assert late, "no command while the nominal was silent"
    assert all(c[1] == 0.0 and c[2] == 0.0 and c[3]["status"] == "no_nominal" for c in late)


def test_nan_scan_stops_with_status_blind(live_run: dict[str, Any]) -> None:
    nan_stamps = {
        round(_stamp(s["secs"], s["nsecs"]), 6)
        for s in live_run["scans"]
        if s["node"] == "a" and s["nan"]
    }
    assert len(nan_stamps) == 3
    blind = [
        c
        for c in _commands(live_run, "a")
        if c[3]["scan_stamp"] and round(float(c[3]["scan_stamp"]), 6) in nan_stamps
    ]
    assert blind
    assert all(c[1] == 0.0 and c[2] == 0.0 and c[3]["status"] == "blind" for c in blind)
    # Every NaN scan that a tick used gave a blind stop; on a loaded machine the next scan can
    # replace one before the node's next tick, and that scan then has no command of its own.
    covered = {round(float(c[3]["scan_stamp"]), 6) for c in blind}
    assert covered <= nan_stamps
    assert len(covered) >= 2


def test_a_malformed_scan_stops_with_status_invalid(live_run: dict[str, Any]) -> None:
    """Two scans whose angle_increment is doubled (issue 21's malformed message): the node
    stops with "invalid" at once, never crashes, and resumes on the next real scan."""
    start, end = live_run["phase"]["malformed"], live_run["phase"]["kill_b_scans"]
    window = [c for c in _commands(live_run, "a") if start <= c[0] <= end]
    invalid = [c for c in window if c[3]["status"] == "invalid"]
    assert len(invalid) >= 2
    assert all(c[1] == 0.0 and c[2] == 0.0 for c in invalid)
    assert all("describe" in c[3]["detail"] for c in invalid)  # the numbers, in words
    # The real scans after them are filtered again (the node is alive and resumed).
    assert window[-1][3]["status"] != "invalid"
    assert sum(s["malformed"] for s in live_run["scans"]) == 2


def test_the_mount_pose_comes_from_tf_or_is_warned_about_once(live_run: dict[str, Any]) -> None:
    """Node B (``_base_frame:=base_b``) reads the LIDAR's mount, 3.2 cm behind the axle, from
    the driver's static TF; node A (base_footprint, no transform from it to ``laser``, no
    ``~sensor_pose``) takes the LIDAR at the base and says so once."""
    if not live_run["tf"]:
        pytest.skip("tf2_ros is not installed (apt-get install python3-tf2-ros)")
    assert live_run["logs"]["a"].count("is not the base frame") == 1
    assert "is not the base frame" not in live_run["logs"]["b"]
    scans = list(iter_bag_scans())
    mounted = _reference(sensor_pose=(-0.032, 0.0, 0.0))
    published = {
        round(_stamp(s["secs"], s["nsecs"]), 6): s for s in live_run["scans"] if s["node"] == "b"
    }
    checked = 0
    for _, v, omega, values in _commands(live_run, "b"):
        if values["status"] not in FILTERED:
            continue
        record = published[round(float(values["scan_stamp"]), 6)]
        nominal = (float(values["v_nominal"]), float(values["omega_nominal"]))
        expected = mounted.filter(scans[record["bag_index"]], nominal)
        assert abs(v - expected.u[0]) <= 1e-9
        assert abs(omega - expected.u[1]) <= 1e-9
        checked += 1
    assert checked > 0


def test_killed_node_sends_nothing_after(live_run: dict[str, Any]) -> None:
    killed = live_run["phase"]["killed_b"]
    commands = _commands(live_run, "b")
    filtered = [c for c in commands if c[3]["status"] in FILTERED]
    assert filtered, "node B never filtered a scan"
    assert not [c for c in commands if c[0] > killed + 0.02]


def test_shutdown_sends_one_zero_and_nothing_after(live_run: dict[str, Any]) -> None:
    sigint = live_run["phase"]["sigint_a"]
    after = [c for c in _commands(live_run, "a") if c[0] >= sigint]
    assert len(after) >= 1
    *_, last = after
    assert last[3]["status"] == "shutdown"
    assert (last[1], last[2]) == (0.0, 0.0)
    assert [c[3]["status"] for c in after].count("shutdown") == 1


def test_latency_scan_in_command_out(live_run: dict[str, Any]) -> None:
    """Reported, not asserted (docs/ros.md quotes a run)."""
    published = {
        round(_stamp(s["secs"], s["nsecs"]), 6): s["published"]
        for s in live_run["scans"]
        if s["node"] == "a" and not s["nan"]
    }
    latency = []
    step = []
    seen: set[float] = set()
    for t, _, _, values in _commands(live_run, "a"):
        if values["status"] not in FILTERED:
            continue
        key = round(float(values["scan_stamp"]), 6)
        if key in seen or key not in published:
            continue
        seen.add(key)
        latency.append(t - published[key])
        step.append(float(values["step_time_us"]))
    ms = np.array(latency) * 1e3
    print(
        f"\nlive ROS 1 latency, scan published → cmd_vel received ({ms.size} scans): "
        f"median {np.median(ms):.2f} ms, p99 {np.percentile(ms, 99):.2f} ms, "
        f"max {ms.max():.2f} ms; in-node step median {np.median(step):.0f} µs, "
        f"p99 {np.percentile(step, 99):.0f} µs"
    )
    assert all(math.isfinite(x) and x > 0 for x in latency)


def test_turtlebot3_launch_file_starts_the_node(
    ros_env: dict[str, str], live_run: dict[str, Any], tmp_path: Path
) -> None:
    """examples/ros/hnbf_safety/launch/turtlebot3_safety.launch under roslaunch (after live_run,
    whose node A had the same name and has exited)."""
    if shutil.which("roslaunch") is None:
        pytest.skip("roslaunch not on PATH: apt-get install python3-roslaunch")
    root = Path(__file__).resolve().parents[3]
    env = dict(ros_env)
    env["ROS_PACKAGE_PATH"] = str(root / "examples" / "ros")
    env["HNBF"] = str(Path(sys.executable).with_name("hnbf"))
    if not Path(env["HNBF"]).is_file():
        pytest.skip(f"no hnbf executable next to {sys.executable}")
    log = (tmp_path / "roslaunch.log").open("wb")
    launch = subprocess.Popen(
        ["roslaunch", "hnbf_safety", "turtlebot3_safety.launch", "model:=waffle"],
        env=env, stdout=log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    proxy = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])

    def publishers(topic: str) -> list[str]:
        for name, nodes in proxy.getSystemState("/hnbf_test")[2][0]:
            if name == topic:
                return list(nodes)
        return []

    try:
        deadline = time.monotonic() + 30.0
        while "/hnbf_safety_filter" not in publishers("/cmd_vel"):
            assert launch.poll() is None, (tmp_path / "roslaunch.log").read_text()
            assert time.monotonic() < deadline, "the launched node never advertised /cmd_vel"
            time.sleep(0.2)
        assert "/hnbf_safety_filter" in publishers("/hnbf/safety_status")
        code, _, pose = proxy.getParam("/hnbf_test", "/hnbf_safety_filter/sensor_pose")
        assert (code, pose) == (1, [-0.064, 0.0, 0.0])
        code, _, limit = proxy.getParam("/hnbf_test", "/hnbf_safety_filter/max_linear")
        assert (code, limit) == (1, 0.26)
        os.kill(launch.pid, signal.SIGINT)
        assert launch.wait(20.0) == 0
        assert "/hnbf_safety_filter" not in publishers("/cmd_vel")
    finally:
        _stop(launch, signal.SIGINT)


def test_the_node_logs_its_parameters_and_each_status_change(live_run: dict[str, Any]) -> None:
    """rospy's log of node A (its terminal output): the parameters and topics once at start,
    then one line per change of status, at most one per second per status."""
    log = live_run["logs"]["a"]
    started = [line for line in log.splitlines() if "hnbf: /hnbf_safety_filter started:" in line]
    assert len(started) == 1, log[-3000:]
    assert started[0].startswith("[INFO]")
    assert f"~rate = {RATE:g} [Hz]" in started[0]
    assert "~max_linear = 0.22 [m/s]" in started[0]
    assert "scan ← /scan" in started[0]
    assert "cmd_vel → /cmd_vel" in started[0]
    changes = [line for line in log.splitlines() if "hnbf: status " in line]
    print(f"\nnode A: {len(changes)} status lines, e.g.\n  " + "\n  ".join(changes[:4]))
    for status, level in (("stale", "[ERROR]"), ("blind", "[ERROR]"), ("invalid", "[ERROR]"),
                          ("no_nominal", "[WARN]"), ("shutdown", "[WARN]")):  # fmt: skip
        lines = [line for line in changes if f"→ {status}" in line]
        assert lines, f"no line for {status!r} in:\n" + "\n".join(changes)
        assert all(line.startswith(level) for line in lines)
    # Throttled: the fault phases change status a few dozen times, not once per command.
    assert len(changes) <= 80


def test_a_misspelled_parameter_exits_2_naming_the_closest(ros_env: dict[str, str]) -> None:
    """``hnbf ros _max_linaer:=0.3`` (issue 22): exit status 2 and "did you mean"; the
    misspelled parameter it set is removed again, so that the corrected command starts."""
    proxy = xmlrpc.client.ServerProxy(ros_env["ROS_MASTER_URI"])
    run = subprocess.run(
        [sys.executable, "-m", "hnbf", "ros", "__name:=hnbf_typo", "_max_linaer:=0.3"],
        env=ros_env, capture_output=True, text=True, timeout=60.0,
    )  # fmt: skip
    print(f"\nexit status {run.returncode}: {run.stderr.strip()}")
    assert run.returncode == 2, run.stdout + run.stderr
    assert "~max_linaer (did you mean ~max_linear?) of /hnbf_typo" in run.stderr
    assert "Traceback" not in run.stderr
    assert proxy.hasParam("/hnbf_test", "/hnbf_typo/max_linaer")[2] is False
    # A stale one on the parameter server (a launch file, an earlier run) is named too, and
    # the message says how to remove it.
    proxy.setParam("/hnbf_test", "/hnbf_typo/safe_distnce", 0.3)
    try:
        run = subprocess.run(
            [sys.executable, "-m", "hnbf", "ros", "__name:=hnbf_typo"],
            env=ros_env, capture_output=True, text=True, timeout=60.0,
        )  # fmt: skip
    finally:
        proxy.deleteParam("/hnbf_test", "/hnbf_typo/safe_distnce")
    assert run.returncode == 2, run.stdout + run.stderr
    assert "~safe_distnce (did you mean ~safe_distance?)" in run.stderr
    assert "rosparam delete /hnbf_typo/safe_distnce" in run.stderr


def _node_and_driver(
    env: dict[str, str], log: Path, node_args: list[str], driver: str, driver_args: list[str]
) -> dict[str, Any]:
    """Run ``hnbf ros`` with ``node_args`` (its output to ``log``) and the driver script beside
    this file with ``driver_args``, ``--node`` and ``--out``; return the driver's record."""
    handle = log.open("wb")
    node = subprocess.Popen(
        [sys.executable, "-m", "hnbf", "ros", f"_rate:={RATE}", *node_args],
        env=env, stdout=handle, stderr=subprocess.STDOUT,
    )  # fmt: skip
    record = log.with_suffix(".json")
    process = subprocess.Popen(
        [
            sys.executable, str(Path(__file__).with_name(driver)), *driver_args,
            "--node", str(node.pid), "--out", str(record),
        ],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip
    try:
        output, _ = process.communicate(timeout=60.0)
        assert process.returncode == 0, output.decode(errors="replace") + log.read_text()
        assert node.wait(30.0) == 0, log.read_text()
    finally:
        for running in (process, node):
            _stop(running)
    data: dict[str, Any] = json.loads(record.read_text(encoding="utf-8"))
    return data


def test_a_nan_nominal_stops_and_rosout_says_why(ros_env: dict[str, str], tmp_path: Path) -> None:
    """A planner that sends NaN: the node stops (status no_nominal) and its status and
    ``/rosout`` say that the nominal was rejected, which field and what value; the node's
    start line and status changes are on ``/rosout`` too. Synthetic scans, no bag needed."""
    log = tmp_path / "node_c.log"
    data = _node_and_driver(
        ros_env, log, ["__name:=hnbf_c", "__ns:=/c"], "rosout_driver.py",
        ["--ns", "/c", "--name", "/c/hnbf_c"],
    )  # fmt: skip
    phase = dict(data["phases"])
    # Margins for a loaded machine: a status a few hundred ms late still belongs to its phase.
    during = [v for t, v in data["statuses"] if phase["nan"] + 0.3 < t < phase["resumed"]]
    assert during, "no status while the nominal was NaN"
    assert all(v["status"] == "no_nominal" for v in during)
    assert all(float(v["v"]) == 0.0 and float(v["omega"]) == 0.0 for v in during)
    assert all("rejected the newest nominal command" in v["detail"] for v in during)
    assert all("linear.x = nan m/s" in v["detail"] for v in during)
    after = [v for t, v in data["statuses"] if phase["resumed"] + 0.4 < t < phase["sigint"]]
    assert after
    assert all(v["status"] != "no_nominal" for v in after)
    assert float(after[-1]["v"]) > 0.0
    # /rosout (rosgraph_msgs/Log levels: 2 INFO, 4 WARN, 8 ERROR).
    lines = [(level, text) for _, level, text in data["rosout"]]
    print("\n/rosout of /c/hnbf_c:\n  " + "\n  ".join(f"{lv} {tx[:150]}" for lv, tx in lines))
    # The start line leaves before the driver's /rosout subscription connects (/rosout is not
    # latched): it is checked on the node's terminal output.
    terminal = log.read_text(errors="replace")
    assert "[INFO]" in terminal
    assert "hnbf: /c/hnbf_c started: ~nid_offset = 0.05 [m]" in terminal
    assert "cmd_vel_nominal ← /c/cmd_vel_nominal" in terminal
    assert any(lv == 8 and "rejected a nominal command" in tx and "linear.x = nan" in tx
               for lv, tx in lines)  # fmt: skip
    rejected = [tx for lv, tx in lines if lv == 4 and "→ no_nominal: rejected" in tx]
    assert rejected
    assert any("→ shutdown" in tx for _, tx in lines)
    assert "→ no_nominal: rejected" in terminal  # and on the terminal


def test_a_latched_map_and_a_map_pose_topic(ros_env: dict[str, str], tmp_path: Path) -> None:
    """``~use_map`` with ``~map_pose_source:=topic``: a latched map, no pose (the stop, stale),
    a pose far from the map's wall (the nominal), one at d from it (held back), and a pose
    that stops coming (the stop again). Synthetic messages, no bag needed."""
    log = tmp_path / "node_m.log"
    data = _node_and_driver(
        ros_env, log, ["__name:=hnbf_m", "__ns:=/m", "_use_map:=true", "_map_pose_source:=topic"],
        "map_driver.py", ["--ns", "/m"],
    )  # fmt: skip
    phase = dict(data["phases"])

    def during(start: str, end: str, settle: float) -> list[dict[str, str]]:
        values = [v for t, v in data["statuses"] if phase[start] + settle < t < phase[end]]
        assert values, f"no status in {start}"
        return values

    for value in during("no_pose", "far", 0.5):
        assert (value["status"], float(value["v"])) == ("stale", 0.0)
        assert "no map pose yet" in value["detail"]
    far = during("far", "near", 0.3)
    assert all(v["status"] == "optimal" and float(v["v"]) == 0.2 for v in far)
    near = during("near", "silent", 0.3)
    assert all(float(v["v"]) < 0.05 for v in near)
    assert all("static map row almost active" in v["detail"] for v in near)
    for value in during("silent", "sigint", 0.6):
        assert (value["status"], float(value["v"])) == ("stale", 0.0)
        assert "stale map pose" in value["detail"]
    assert "~use_map = True" in log.read_text(errors="replace")
