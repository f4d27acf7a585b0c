"""Helpers shared by the benchmarks: the CPU model, timing statistics, fresh scans."""

from __future__ import annotations

import platform
from pathlib import Path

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
