"""Operator dashboard: a local web page with the live flutter state of one or more saws.

``run(args)`` is ``disk-flutter dashboard`` (see :mod:`.app`); the pure view model is in
:mod:`.viewmodel` (no ROS, no web server), the rclpy subscriber in :mod:`.bridge`, the
aiohttp server in :mod:`.server`, the page in ``static/``.
"""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    """``disk-flutter dashboard`` (imports rclpy and aiohttp only when called)."""
    from .app import run as _run

    return _run(args)


__all__ = ["run"]
