"""Running one fuzz input and judging what hnbf did with it.

A generator returns a :class:`Case`: the Python source that reproduces the input and a
function that runs it. :func:`run_case` runs it under a time limit with hnbf's own
warnings silenced (a blind scan legitimately warns) and returns a :class:`Finding` for

* an exception outside :class:`hnbf.errors.HNBFError` (``crash``);
* a :class:`~hnbf.FilterResult` whose ``u`` is not finite or has the wrong shape, or
  whose status is not one of :data:`hnbf.core.filtering.result.Status` (``bad-result``);
* a property the target checks itself (``property``, raised as :class:`PropertyFailure`);
* an input that runs past the limit (``hang``).
"""

from __future__ import annotations

import math
import signal
import sys
import traceback
import typing
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np

from hnbf.core.filtering.result import FilterResult, Status
from hnbf.errors import HNBFError

STATUSES: frozenset[str] = frozenset(typing.get_args(Status))
"""The documented statuses of :class:`~hnbf.FilterResult`."""

DEFAULT_TIME_LIMIT = 10.0
"""Seconds one input may run before it counts as a hang: first calls import solvers, and
atheris' instrumentation slows hnbf's pure-Python dense solver several times."""

_SRC = str(Path(__file__).resolve().parents[2] / "src")


class Hang(BaseException):
    """Raised by the alarm when an input runs past its time limit (a BaseException, so a
    library ``except Exception`` cannot swallow it)."""


class PropertyFailure(AssertionError):  # noqa: N818 - a failed check, not an error
    """A target's own check failed (for example a result that should have been finite)."""


@dataclass
class Case:
    """One generated input: how to write it down and how to run it.

    Attributes:
        source: Python statements that reproduce the input (see :func:`.source.py`).
        run: runs the input and returns what hnbf returned (checked by :func:`run_case`).
        m: the expected length of a command ``u``, when ``run`` returns a FilterResult.
    """

    source: str
    run: Callable[[], Any]
    m: int = 2


@dataclass
class Finding:
    """A failure: its kind, where it happened, the reproducer and the traceback."""

    kind: str
    signature: str
    message: str
    source: str
    traceback: str = ""
    count: int = 1

    def report(self) -> str:
        tail = "\n".join(self.traceback.strip().splitlines()[-8:])
        return (
            f"[{self.kind}] {self.signature} (seen {self.count}x)\n  {self.message}\n"
            f"--- reproducer\n{self.source}\n--- traceback (last lines)\n{tail}\n"
        )


@dataclass
class Outcome:
    """What one input gave: ``"ok"``, ``"typed"`` (an HNBFError) or a finding."""

    kind: str
    finding: Finding | None = None
    detail: str = ""


@dataclass
class Stats:
    """Counts of one target's run."""

    target: str
    engine: str
    executions: int = 0
    ok: int = 0
    typed: int = 0
    findings: dict[str, Finding] = field(default_factory=dict)
    errors: dict[str, int] = field(default_factory=dict)
    statuses: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0

    def add(self, outcome: Outcome) -> Finding | None:
        """Count one outcome; return the finding when its signature is new."""
        self.executions += 1
        if outcome.kind == "ok":
            self.ok += 1
            if outcome.detail:
                self.statuses[outcome.detail] = self.statuses.get(outcome.detail, 0) + 1
            return None
        if outcome.kind == "typed":
            self.typed += 1
            self.errors[outcome.detail] = self.errors.get(outcome.detail, 0) + 1
            return None
        finding = outcome.finding
        assert finding is not None
        known = self.findings.get(finding.signature)
        if known is None:
            self.findings[finding.signature] = finding
            return finding
        known.count += 1
        if len(finding.source) < len(known.source):  # keep the shortest reproducer
            known.source, known.traceback = finding.source, finding.traceback
        return None

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Stats:
        """The stats written by :meth:`to_json` (to resume a restarted worker)."""
        stats = cls(data["target"], data["engine"], data["executions"], data["ok"])
        stats.typed = data["typed_errors"]
        stats.errors = dict(data["errors"])
        stats.statuses = dict(data["statuses"])
        stats.seconds = data["seconds"]
        for item in data["findings"]:
            stats.findings[item["signature"]] = Finding(
                item["kind"],
                item["signature"],
                item["message"],
                item["source"],
                item["traceback"],
                item["count"],
            )
        return stats

    def to_json(self) -> dict[str, Any]:
        return {
            "target": self.target,
            "engine": self.engine,
            "executions": self.executions,
            "ok": self.ok,
            "typed_errors": self.typed,
            "errors": self.errors,
            "statuses": self.statuses,
            "seconds": round(self.seconds, 3),
            "findings": [
                {
                    "kind": f.kind,
                    "signature": f.signature,
                    "message": f.message,
                    "count": f.count,
                    "source": f.source,
                    "traceback": f.traceback,
                }
                for f in self.findings.values()
            ],
        }


@contextmanager
def time_limit(seconds: float | None) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread after ``seconds`` (None: no limit)."""
    if seconds is None or not hasattr(signal, "setitimer"):
        yield
        return

    def alarm(signum: int, frame: FrameType | None) -> None:
        raise Hang(f"input ran longer than {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


def _where(error: BaseException, *, line: bool = True) -> str:
    """file:line (function) of the innermost frame in hnbf's sources (else the innermost
    frame); without the line for a hang, which stops wherever the alarm finds it."""
    frames = traceback.extract_tb(error.__traceback__)
    ours = [frame for frame in frames if frame.filename.startswith(_SRC)]
    if not (ours or frames):
        return "?"
    frame = (ours or frames)[-1]
    name = frame.filename
    if name.startswith(_SRC):
        name = "src" + name[len(_SRC) :]
    return f"{name}:{frame.lineno} ({frame.name})" if line else f"{name} ({frame.name})"


def check_result(result: Any, m: int) -> str:
    """Why a :class:`FilterResult` (or each of a list) breaks the filter's contract ("" when
    it does not)."""
    if isinstance(result, list):
        return next((p for p in (check_result(item, m) for item in result) if p), "")
    if not isinstance(result, FilterResult):
        return ""
    u = np.asarray(result.u)
    if u.shape != (m,):
        return f"u has shape {u.shape}, expected ({m},)"
    if u.dtype.kind != "f" or not np.isfinite(u).all():
        return f"u = {u!r} is not finite (status {result.status!r})"
    if result.status not in STATUSES:
        return f"status {result.status!r} is not one of {sorted(STATUSES)}"
    return ""


def run_case(case: Case, time_limit_s: float | None = DEFAULT_TIME_LIMIT) -> Outcome:
    """Run one input and judge it (see the module docstring)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # HNBFWarning, solvers' UserWarning, numpy's
            with time_limit(time_limit_s):
                result = case.run()
        problem = check_result(result, case.m)
        if problem:
            return Outcome(
                "finding",
                Finding("bad-result", f"bad-result: {problem.split(' ')[0]}", problem, case.source),
            )
        last = result[-1] if isinstance(result, list) and result else result
        status = getattr(last, "status", "")
        return Outcome("ok", detail=status if isinstance(status, str) else "")
    except HNBFError as error:
        return Outcome("typed", detail=type(error).__name__)
    except Hang as error:
        return Outcome(
            "finding",
            Finding(
                "hang",
                f"hang in {_where(error, line=False)}",
                str(error),
                case.source,
                "".join(traceback.format_exception(error)),
            ),
        )
    except PropertyFailure as error:
        text = str(error)
        return Outcome(
            "finding",
            Finding(
                "property",
                f"property: {text.split(':')[0]}",
                text,
                case.source,
                "".join(traceback.format_exception(error)),
            ),
        )
    except (KeyboardInterrupt, SystemExit):
        raise
    except BaseException as error:
        message = f"{type(error).__name__}: {error}"
        return Outcome(
            "finding",
            Finding(
                "crash",
                f"{type(error).__name__} at {_where(error)}",
                message[:500],
                case.source,
                "".join(traceback.format_exception(error)),
            ),
        )


def finite(value: float) -> bool:
    """math.isfinite for anything float() takes."""
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError, OverflowError):
        return False


def python_version() -> str:
    return ".".join(str(part) for part in sys.version_info[:3])
