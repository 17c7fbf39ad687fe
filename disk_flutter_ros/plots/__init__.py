"""Figures of results and the report pages that show them; they draw, never compute.

  campbell.py  the Campbell diagram of a FlutterMap
  replay.py    a replay's figures (timeline, envelope, Campbell overlay)
  report.py    the replay report folder (HTML + figures; without matplotlib, HTML only)
  fleet.py     the fleet report's trend figure

matplotlib is the ``[plots]`` extra: :func:`require_matplotlib` says so in one line when it
is missing, and :func:`matplotlib_available` lets a report leave its figures out.
"""

from __future__ import annotations

import importlib.util

from ..errors import MissingDependencyError

INSTALL_HINT = "pip install 'disk_flutter_ros[plots]'"


def matplotlib_available() -> bool:
    """True when matplotlib can be imported."""
    return importlib.util.find_spec("matplotlib") is not None


def require_matplotlib(what: str) -> None:
    """Raise a one-line :class:`MissingDependencyError` if matplotlib is not installed."""
    if not matplotlib_available():
        raise MissingDependencyError(f"{what} needs matplotlib: {INSTALL_HINT}")
