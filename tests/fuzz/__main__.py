"""Run the fuzz targets: ``python -m tests.fuzz [TARGET ...] --seconds S``.

Each target runs in its own process for ``--seconds`` under the engine chosen:

* ``atheris`` (the default when it imports): coverage-guided, libFuzzer's bytes drive the
  generators, hnbf's modules are instrumented; the corpus is kept in ``OUT/corpus/TARGET``
  so a later run starts where this one stopped (install with ``pip install -e ".[fuzz]"``);
* ``random``: the same generators on :class:`random.Random` (a fallback, no coverage).

Every new finding is printed when found; at the end a table gives the executions per
target, the typed errors and the findings, and ``OUT/TARGET.json`` holds the numbers and
each finding's reproducer and traceback. The exit status is 1 when anything was found.
``--replay FILE`` runs one atheris input (an ``OUT/corpus`` file) and prints its snippet.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import random
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

NAMES = ("laser_scan", "scenario", "lidar", "safety_filter")
REPO = Path(__file__).resolve().parents[2]
DEFAULT_TIME_LIMIT = 10.0
"""Seconds per input before it counts as a hang (as :data:`.harness.DEFAULT_TIME_LIMIT`,
not imported here: the atheris worker imports hnbf only under instrumentation)."""
NATIVE_GRACE = 5.0
"""Seconds past the per-input limit after which a worker stuck in C code is killed."""


def _engine(requested: str) -> str:
    if requested != "auto":
        return requested
    try:
        importlib.import_module("atheris")
    except ImportError:
        return "random"
    return "atheris"


class _Run:
    """One worker's bookkeeping: the stats, the file of the input in flight, the clock."""

    def __init__(self, name: str, engine: str, seconds: float, out: Path, resume: bool) -> None:
        from .harness import Stats

        path = out / f"{name}.json"
        if resume and path.exists():
            self.stats = Stats.from_json(json.loads(path.read_text(encoding="utf-8")))
        else:
            self.stats = Stats(name, engine)
        self.path = path
        self.out = out
        self.seconds = seconds
        self.start = time.monotonic()
        self.offset = self.stats.seconds
        self.saved = self.start
        self._current = os.open(out / f"{name}.current", os.O_WRONLY | os.O_CREAT, 0o644)

    def before(self, source: str) -> None:
        """Record the input about to run (read by the parent if it hangs in native code)."""
        data = source.encode("utf-8", "backslashreplace")
        os.ftruncate(self._current, 0)
        os.pwrite(self._current, data, 0)

    def after(self, outcome: Any) -> bool:
        """Count the outcome; save now and then; True when the time is up."""
        new = self.stats.add(outcome)
        now = time.monotonic()
        if new is not None:
            print(new.report(), flush=True)
        if new is not None or now - self.saved > 2.0:
            self.save()
        return now - self.start >= self.seconds

    def save(self) -> None:
        self.saved = time.monotonic()
        self.stats.seconds = self.offset + self.saved - self.start
        text = json.dumps(self.stats.to_json(), indent=1)
        temporary = self.path.with_suffix(".tmp")
        temporary.write_text(text, encoding="utf-8")
        temporary.replace(self.path)


def _worker_random(run: _Run, seed: int, limit: float, skip: list[str]) -> None:
    from .harness import run_case
    from .source import RandomSource
    from .targets import SKIP_BACKENDS, TARGETS

    SKIP_BACKENDS.update(skip)
    target = TARGETS[run.stats.target]
    rng = random.Random(seed)
    while True:
        case = target.generate(RandomSource(rng))
        run.before(case.source)
        if run.after(run_case(case, limit)):
            break
    run.save()


def _worker_atheris(
    name: str, seconds: float, out: Path, limit: float, resume: bool, skip: list[str]
) -> None:
    atheris: Any = importlib.import_module("atheris")

    with atheris.instrument_imports(include=["hnbf"]):
        from .harness import run_case
        from .source import AtherisSource
        from .targets import SKIP_BACKENDS, TARGETS

    SKIP_BACKENDS.update(skip)
    target = TARGETS[name]
    run = _Run(name, "atheris", seconds, out, resume)
    corpus = out / "corpus" / name
    if not corpus.exists():  # seed with random bytes, so the first inputs reach deep branches
        corpus.mkdir(parents=True)
        rng = random.Random(0)
        for k in range(32):
            (corpus / f"seed-{k}").write_bytes(rng.randbytes(rng.randint(16, 512)))

    def one_input(data: bytes) -> None:
        case = target.generate(AtherisSource(atheris.FuzzedDataProvider(data)))
        run.before(case.source)
        if run.after(run_case(case, limit)):
            run.save()
            sys.stdout.flush()
            os._exit(0)

    args = [
        sys.argv[0],
        str(corpus),
        f"-max_total_time={int(seconds) + 30}",
        "-timeout=0",  # the per-input limit is the harness' own alarm
        "-rss_limit_mb=4096",
        "-max_len=4096",
        f"-artifact_prefix={out}/{name}-",
        "-print_final_stats=0",
    ]
    atheris.Setup(args, one_input)
    atheris.Fuzz()


def _record_native_hang(out: Path, name: str, engine: str, limit: float) -> str:
    """Add the input in flight to the stats as a hang the Python alarm could not stop;
    return the backend it names ("" when none)."""
    from .harness import Finding, Stats

    path = out / f"{name}.json"
    stats = (
        Stats.from_json(json.loads(path.read_text(encoding="utf-8")))
        if path.exists()
        else Stats(name, engine)
    )
    current = out / f"{name}.current"
    source = current.read_text(encoding="utf-8") if current.exists() else "?"
    backend = re.search(r"backend='([^']*)'", source)
    where = f"backend {backend.group(1)!r}" if backend else "a call"
    finding = Finding(
        "hang",
        f"hang in native code in {where} (the per-input alarm could not interrupt it)",
        f"no result after {limit:g} s + {NATIVE_GRACE:g} s; the worker was killed",
        source,
    )
    from .harness import Outcome

    stats.add(Outcome("finding", finding))
    print(finding.report(), flush=True)
    path.write_text(json.dumps(stats.to_json(), indent=1), encoding="utf-8")
    return backend.group(1) if backend else ""


def _fuzz_target(name: str, engine: str, args: argparse.Namespace, out: Path) -> str:
    """Run one target's workers for ``args.seconds``, restarting after a native hang."""
    (out / f"{name}.json").unlink(missing_ok=True)
    current = out / f"{name}.current"
    deadline = time.monotonic() + args.seconds
    note = ""
    restarts = 0
    skip: list[str] = []
    while True:
        left = deadline - time.monotonic()
        if left < 2.0:
            return note
        command = [sys.executable, "-m", "tests.fuzz", "--worker", name, "--engine", engine]
        command += ["--seconds", f"{left:.1f}", "--out", str(out), "--time-limit"]
        command += [str(args.time_limit), "--seed", str(args.seed + restarts)]
        if restarts:
            command.append("--resume")
        for backend in skip:
            command += ["--skip-backend", backend]
        current.unlink(missing_ok=True)
        with (out / f"{name}.log").open("ab") as log:  # libFuzzer's progress lines
            worker = subprocess.Popen(command, cwd=REPO, stderr=log)
        hung = False
        while worker.poll() is None:
            time.sleep(0.5)
            try:
                idle = time.time() - current.stat().st_mtime
            except FileNotFoundError:
                idle = 0.0
            if idle > args.time_limit + NATIVE_GRACE or time.monotonic() > deadline + 120.0:
                worker.kill()
                worker.wait()
                hung = True
        if hung:
            backend = _record_native_hang(out, name, engine, args.time_limit)
            if backend and backend not in skip:
                skip.append(backend)
            restarts += 1
            skipped = f", then without backend(s) {', '.join(skip)}" if skip else ""
            note = f"{restarts} worker restart(s) after a native hang{skipped}"
            continue
        if worker.returncode != 0:
            return f"worker exited with {worker.returncode} (artifacts in {out})"
        return note


def _replay(path: Path, name: str, limit: float) -> int:
    atheris: Any = importlib.import_module("atheris")

    from .harness import run_case
    from .source import AtherisSource
    from .targets import TARGETS

    data = path.read_bytes()
    case = TARGETS[name].generate(AtherisSource(atheris.FuzzedDataProvider(data)))
    print(case.source)
    outcome = run_case(case, limit)
    print(f"--> {outcome.kind} {outcome.detail}")
    if outcome.finding is not None:
        print(outcome.finding.report())
    return 0 if outcome.finding is None else 1


def _summary(out: Path, names: list[str], crashed: dict[str, str]) -> int:
    rows = []
    found = 0
    for name in names:
        path = out / f"{name}.json"
        if not path.exists():
            rows.append((name, "-", 0, 0, 0, 0.0, crashed.get(name, "no result")))
            continue
        data = json.loads(path.read_text(encoding="utf-8"))
        n = len(data["findings"])
        found += n
        rate = data["executions"] / max(data["seconds"], 1e-9)
        note = crashed.get(name, "")
        rows.append((name, data["engine"], data["executions"], data["typed_errors"], n, rate, note))
    print(f"\n{'target':<14} {'engine':<8} {'execs':>9} {'typed':>9} {'found':>6} {'exec/s':>8}")
    for name, engine, execs, typed, n, rate, note in rows:
        print(f"{name:<14} {engine:<8} {execs:>9} {typed:>9} {n:>6} {rate:>8.0f} {note}")
    for name in names:
        path = out / f"{name}.json"
        if path.exists():
            for finding in json.loads(path.read_text(encoding="utf-8"))["findings"]:
                print(f"  {name}: [{finding['kind']}] {finding['signature']} x{finding['count']}")
    print(f"\nfindings: {found} (details and reproducers in {out}/<target>.json)")
    return 1 if found else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m tests.fuzz", description=__doc__.split("\n")[0]
    )
    parser.add_argument("targets", nargs="*", metavar="TARGET", help=", ".join(NAMES))
    parser.add_argument("--seconds", type=float, default=60.0, help="per target (default 60)")
    parser.add_argument("--engine", choices=("auto", "atheris", "random"), default="auto")
    parser.add_argument("--out", type=Path, default=Path("out/fuzz"))
    parser.add_argument("--seed", type=int, default=0, help="seed of the random engine")
    parser.add_argument(
        "--time-limit", type=float, default=DEFAULT_TIME_LIMIT, help="per input [s]"
    )
    parser.add_argument("--worker", choices=NAMES, help=argparse.SUPPRESS)
    parser.add_argument("--resume", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--skip-backend", action="append", default=[], help=argparse.SUPPRESS)
    parser.add_argument("--replay", type=Path, help="run one atheris input of --worker")
    args = parser.parse_args(argv)
    unknown = [name for name in args.targets if name not in NAMES]
    if unknown:
        parser.error(f"unknown target {unknown[0]!r}, expected one of {', '.join(NAMES)}")
    out: Path = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    engine = _engine(args.engine)
    if args.replay is not None:
        return _replay(args.replay, args.worker or "laser_scan", args.time_limit)
    if args.worker:
        import logging
        import warnings

        logging.disable(logging.WARNING)  # the solvers' fallback notes, once per input
        warnings.simplefilter("ignore")  # numpy's overflow in the generators' float32 casts
        if engine == "atheris":
            _worker_atheris(
                args.worker, args.seconds, out, args.time_limit, args.resume, args.skip_backend
            )
        else:
            run = _Run(args.worker, "random", args.seconds, out, args.resume)
            _worker_random(run, args.seed, args.time_limit, args.skip_backend)
        return 0
    names = list(args.targets) or list(NAMES)
    print(f"fuzzing {', '.join(names)} for {args.seconds:g} s each with {engine}", flush=True)
    crashed: dict[str, str] = {}
    for name in names:
        print(f"\n== {name}", flush=True)
        note = _fuzz_target(name, engine, args, out)
        if note:
            crashed[name] = note
    return _summary(out, names, crashed)


if __name__ == "__main__":
    sys.exit(main())
