"""``python -m hnbf``: the command line of :mod:`hnbf.apps.cli`."""

from __future__ import annotations

from hnbf.apps.cli import main

raise SystemExit(main())
