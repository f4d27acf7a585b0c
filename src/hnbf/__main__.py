"""``python -m hnbf``: the command line of :mod:`hnbf.cli`."""

from __future__ import annotations

from hnbf.cli import main

raise SystemExit(main())
