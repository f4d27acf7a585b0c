"""Campaign files: expansion into runs, ranges, stable run ids, errors naming file and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from hnbf.apps.campaign import scenario_seeds
from hnbf.apps.campaign.report import wilson_interval
from hnbf.apps.campaign.spec import CampaignSpecError, load_spec, spec_from_dict

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "campaigns"


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_expansion_cells_scenarios_seeds(tmp_path: Path) -> None:
    spec = load_spec(
        write(
            tmp_path,
            """
            [campaign]
            duration = 4.0
            [scenarios]
            generator = "random"
            count = 3
            seed = 7
            [scenarios.random]
            arena = 3.0
            [sweep]
            eps = [0.1, 0.2]
            gamma = { start = 1.0, stop = 100.0, num = 3, log = true }
            dt = { start = 0.01, stop = 0.03, step = 0.01 }
            controller = ["waypoints", "planner"]
            seeds = 2
            """,
        )
    )
    assert spec.name == "spec"
    assert dict(spec.sweep)["gamma"] == (1.0, 10.0, 100.0)
    assert dict(spec.sweep)["dt"] == (0.01, 0.02, 0.03)
    assert spec.swept == ("eps", "gamma", "dt", "controller")
    assert spec.generator is not None
    assert spec.generator.arena == 3.0
    assert spec.generator.duration == 4.0
    runs = spec.runs()
    assert len(runs) == 2 * 3 * 3 * 2 * 3 * 2
    assert [run.index for run in runs] == list(range(len(runs)))
    assert len({run.run_id for run in runs}) == len(runs)
    assert runs[0].scenario_label == f"random:{scenario_seeds(7, 3)[0]}"
    assert runs[0].cell_key == "eps=0.1 gamma=1.0 dt=0.01 controller=waypoints"
    # the ids depend on the run alone: the same file gives the same ids
    again = load_spec(tmp_path / "spec.toml").runs()
    assert [run.run_id for run in again] == [run.run_id for run in runs]


def test_scenario_files_relative_to_the_spec() -> None:
    spec = load_spec(EXAMPLES / "tiny_files.toml")
    assert [label for label, _ in spec.scenario_files] == ["../scenarios/u_trap.toml"]
    assert spec.generator is None
    assert len(spec.runs()) == 2


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[sweep]\neps = [0.1]", r"spec.toml: scenarios: missing required table"),
        (
            '[scenarios]\ngenerator = "random"\n[sweep]\neps = [0.1, "a"]',
            r"spec.toml: sweep.eps\[1\]: got 'a' \(str\), expected a positive number",
        ),
        (
            '[scenarios]\ngenerator = "random"\n[sweep]\nepsilon = [0.1]',
            r"spec.toml: sweep.epsilon: unknown key",
        ),
        (
            '[scenarios]\ngenerator = "random"\n[sweep]\ncontroller = ["astar"]',
            r"spec.toml: sweep.controller\[0\]: got 'astar' \(str\), expected one of",
        ),
        (
            '[scenarios]\ngenerator = "random"\n[sweep]\ngamma = {start = 1, stop = 2}',
            r"spec.toml: sweep.gamma.num: got both or neither of num and step",
        ),
        (
            '[scenarios]\ngenerator = "random"\n[sweep]\ndropout = 1.5',
            r"spec.toml: sweep.dropout: got 1.5, expected a probability",
        ),
        (
            '[scenarios]\ngenerator = "random"\ncount = 0',
            r"spec.toml: scenarios.count: got 0 \(int\), expected an integer ≥ 1",
        ),
        (
            '[scenarios]\nfiles = ["missing.toml"]',
            r"spec.toml: scenarios.files\[0\]: .*missing.toml: cannot read",
        ),
        (
            '[scenarios]\ngenerator = "random"\n[scenarios.random]\narenas = 3.0',
            r"spec.toml: scenarios.random.arenas: unknown key",
        ),
        (
            '[scenarios]\ngenerator = "random"\n[sweep]\nseeds = []',
            r"spec.toml: sweep.seeds: got an empty list",
        ),
    ],
)
def test_errors_name_the_file_and_the_key(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(CampaignSpecError, match=message):
        load_spec(write(tmp_path, text))


def test_not_toml_and_not_a_table(tmp_path: Path) -> None:
    with pytest.raises(CampaignSpecError, match=r"spec.toml: not valid TOML"):
        load_spec(write(tmp_path, "[sweep\n"))
    with pytest.raises(CampaignSpecError, match=r"<x>: sweep: got 3 \(int\), expected a table"):
        spec_from_dict({"scenarios": {"generator": "random"}, "sweep": 3}, source="<x>")


def test_wilson_interval() -> None:
    low, high = wilson_interval(0, 100)
    assert low == pytest.approx(0.0, abs=1e-12)
    assert high == pytest.approx(0.0370, abs=1e-4)
    low, high = wilson_interval(50, 100)
    assert (low, high) == (pytest.approx(0.4038, abs=1e-4), pytest.approx(0.5962, abs=1e-4))
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_a_control_period_axis_is_applied_to_each_run(tmp_path: Path) -> None:
    from hnbf.apps.campaign.engine import build_run_scenario, execute_run

    spec = load_spec(
        write(
            tmp_path,
            """
            [campaign]
            duration = 0.5
            [scenarios]
            generator = "random"
            count = 1
            [sweep]
            dt = [0.02, 0.05]
            control_period = ["none", "dt", 0.1, 0]
            """,
        )
    )
    assert dict(spec.sweep)["control_period"] == ("none", "dt", 0.1, 0.0)
    assert spec.swept == ("dt", "control_period")
    runs = spec.runs()
    assert len(runs) == 2 * 4
    assert runs[1].cell_key == "dt=0.02 control_period=dt"
    applied = [build_run_scenario(run)[0] for run in runs]
    assert [scenario.control_period for scenario in applied] == [
        None, 0.02, 0.1, None, None, 0.05, 0.1, None,
    ]  # fmt: skip
    row = execute_run(runs[1])
    assert row["error"] == ""
    assert (row["dt"], row["control_period"], row["latency"]) == (0.02, 0.02, 0.0)
    assert isinstance(row["recovering_steps"], int)
    assert execute_run(runs[0])["control_period"] == 0.0  # the continuous-time filter


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ('"fast"', r"sweep.control_period: got 'fast' \(str\), expected a number ≥ 0"),
        ("[0.1, -0.1]", r"sweep.control_period\[1\]: got -0.1, expected a non-negative"),
        ("[]", r"sweep.control_period: got an empty list"),
    ],
)
def test_a_bad_control_period_axis_names_the_key(tmp_path: Path, value: str, message: str) -> None:
    text = f'[scenarios]\ngenerator = "random"\n[sweep]\ncontrol_period = {value}'
    with pytest.raises(CampaignSpecError, match=message):
        load_spec(write(tmp_path, text))
