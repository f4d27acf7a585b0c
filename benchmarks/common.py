"""Helpers shared by the benchmarks: CPU model, timing statistics, fresh scans, output."""

from __future__ import annotations

import argparse
import json
import platform
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hnbf import LaserScan


def cpu_model() -> str:
    """The CPU model from /proc/cpuinfo (or the platform's description elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def median_p99_us(samples_ns: list[int]) -> tuple[float, float]:
    """Median and 99th percentile [µs] of timings given in nanoseconds."""
    values = np.asarray(samples_ns, dtype=np.float64) / 1e3
    return float(np.median(values)), float(np.percentile(values, 99))


def fresh_scan(scan: LaserScan) -> LaserScan:
    """A fresh scan object with the same message, as a driver would deliver it."""
    return LaserScan(
        scan.ranges, scan.angle_min, scan.angle_increment, scan.range_min, scan.range_max
    )


def write_results(
    out_dir: Path | None, name: str, results: list[dict[str, Any]], table: str
) -> None:
    """Write ``<name>.json`` and ``<name>.md`` into ``out_dir`` (nothing when it is None)."""
    if out_dir is None:
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{name}.json").write_text(json.dumps(results, indent=2))
    (out_dir / f"{name}.md").write_text(table + "\n")


def command_line(
    description: str,
    quick_sizes: dict[str, Any],
    run: Callable[..., list[dict[str, Any]]],
    markdown_table: Callable[[list[dict[str, Any]]], str],
    argv: list[str] | None = None,
) -> None:
    """The standalone command of one benchmark: ``--out DIR`` and ``--quick``."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=None, help="folder for json and md")
    parser.add_argument("--quick", action="store_true", help="fewer samples (smoke test)")
    args = parser.parse_args(argv)
    sizes = quick_sizes if args.quick else {}
    print(markdown_table(run(args.out, **sizes)))  # a command line: print is its output


def irsim_or_none(install: str) -> Any:
    """``irsim`` (IR-SIM, not an hnbf dependency), or None with ``install`` printed."""
    import importlib

    try:
        return importlib.import_module("irsim")
    except ImportError:
        print(install, file=sys.stderr)
        return None
