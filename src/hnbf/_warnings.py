"""Warnings that name the user's line: the first frame outside the hnbf package."""

from __future__ import annotations

import os
import sys
import warnings

__all__ = ["warn_at_caller"]

_PACKAGE = os.path.dirname(os.path.abspath(__file__)) + os.sep
"""Frames whose file lies under this folder are hnbf's own."""


def warn_at_caller(message: str, category: type[Warning]) -> None:
    """:func:`warnings.warn` at the first frame outside hnbf, however deep inside hnbf the
    warning is raised: the same line whichever entry point (``update_scan``,
    ``update_and_filter``, ``filter_at``, ``HybridBarrier.switch``) led there. Python 3.12's
    ``skip_file_prefixes`` does this; hnbf supports 3.10."""
    frame = sys._getframe(1)
    level = 2  # warn_at_caller's caller
    while frame.f_back is not None and frame.f_code.co_filename.startswith(_PACKAGE):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
