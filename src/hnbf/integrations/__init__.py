"""Adapters from hnbf's safety filters to other frameworks, each an optional extra.

* :mod:`hnbf.integrations.gymnasium` (the ``gym`` extra, ``pip install "hnbf[gym]"``): a
  Gymnasium wrapper that filters every action
  (:class:`~hnbf.integrations.gymnasium.SafetyFilterWrapper`) and the LIDAR navigation
  environment of hnbf's simulator, registered as ``"hnbf/LidarNav-v0"``.

Nothing here is imported by ``import hnbf``, and this package imports no framework itself:
each framework is imported by its own module, when that module is imported.
"""

from __future__ import annotations

__all__: list[str] = []
