"""Collection rules for the whole repository (tests/ and the doctests of src/hnbf)."""

from __future__ import annotations

import importlib.util


def _installed(name: str) -> bool:
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):  # a finder that refuses it, or a None in sys.modules
        return False


# The doctests of hnbf.integrations.gymnasium import Gymnasium (the gym extra, in dev).
collect_ignore = [] if _installed("gymnasium") else ["src/hnbf/integrations/gymnasium.py"]
