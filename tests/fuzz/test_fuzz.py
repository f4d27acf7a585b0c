"""The bounded fuzz pass of the test suite: each target on a fixed number of inputs.

The same generators as ``make fuzz`` (:mod:`.targets`), driven by hypothesis with a fixed
seed (``derandomize=True``), no example database and no shrinking, so the pass is
deterministic and bounded: each target takes a few seconds on two cores (at most 20 s,
checked below). A failure prints the reproducer snippet; make it a regression test in
``test_regressions.py``. Longer, coverage-guided runs: ``make fuzz``.
"""

from __future__ import annotations

import time
import warnings

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from .harness import Stats, run_case
from .source import HypothesisSource
from .targets import TARGETS

EXAMPLES = {"laser_scan": 300, "scenario": 150, "lidar": 100, "safety_filter": 60}
"""Inputs per target in the suite pass (a few seconds each on two cores)."""

BUDGET_S = 20.0
"""The most a target may take in the suite pass (issue 11)."""


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_fuzz_pass(name: str) -> None:
    target = TARGETS[name]
    stats = Stats(name, "hypothesis")

    @settings(
        max_examples=EXAMPLES[name],
        derandomize=True,
        database=None,
        deadline=None,
        phases=(Phase.explicit, Phase.generate),
        suppress_health_check=list(HealthCheck),
    )
    @given(st.data())
    def one_input(data: st.DataObject) -> None:
        with warnings.catch_warnings():  # numpy's overflow in the float32 casts of inputs
            warnings.simplefilter("ignore", RuntimeWarning)
            case = target.generate(HypothesisSource(data))
        outcome = run_case(case)
        stats.add(outcome)
        if outcome.finding is not None:
            pytest.fail(outcome.finding.report(), pytrace=False)

    start = time.perf_counter()
    one_input()
    elapsed = time.perf_counter() - start
    print(f"{name}: {stats.executions} inputs, {stats.typed} typed errors in {elapsed:.2f} s")
    assert stats.executions >= EXAMPLES[name] // 2
    assert elapsed <= BUDGET_S, f"{name}: the fuzz pass took {elapsed:.1f} s > {BUDGET_S} s"
