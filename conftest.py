"""Collection rules for the whole repository (tests/ and the doctests of src/hnbf)."""

from __future__ import annotations

import importlib.util

# The doctests of hnbf.integrations.gymnasium import Gymnasium (the gym extra, in dev).
collect_ignore = (
    ["src/hnbf/integrations/gymnasium.py"] if importlib.util.find_spec("gymnasium") is None else []
)
