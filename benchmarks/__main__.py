"""``python -m benchmarks [--out DIR] [--quick]``: every benchmark, one report."""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from benchmarks import run_all


def main(argv: list[str] | None = None) -> int:
    """Command line: run every benchmark, print report.md and the written paths."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks", description="Run hnbf's benchmarks and write a report."
    )
    parser.add_argument("--out", type=Path, default=Path("out/bench"), help="output folder")
    parser.add_argument("--quick", action="store_true", help="few samples (a smoke test)")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    written = run_all(args.out, quick=args.quick)
    # A command line: printing the report is its output.
    print(written[0].read_text(encoding="utf-8"))
    for path in written:
        print(f"  wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
