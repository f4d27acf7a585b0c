"""Every script in examples/ runs to completion (exit 0) and writes what it promises."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))

#: Files each example must write into the output directory given as its argument.
OUTPUTS = {
    "paper_experiment": ["summary.json", "trajectory.csv", "trajectory.png", "barrier.png"],
    "wrap_your_controller": ["trajectory.png", "barrier.png"],
}


def test_the_documented_examples_exist() -> None:
    names = {path.stem for path in EXAMPLES}
    assert {"paper_experiment", "wrap_your_controller"} <= names


@pytest.mark.parametrize("script", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_runs(script: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, str(script), str(out)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env={**os.environ, "MPLBACKEND": "Agg"},
        timeout=300,
    )
    assert result.returncode == 0, f"stdout:\n{result.stdout}\nstderr:\n{result.stderr}"
    assert result.stdout.strip(), "an example should say what it did"
    assert "Traceback" not in result.stderr
    for name in OUTPUTS.get(script.stem, []):
        path = out / name
        assert path.is_file(), f"{script.name} did not write {name}"
        assert path.stat().st_size > 0
