"""The ``record`` command's options, importable without rclpy (the CLI's parser is built
without ROS; only running the recorder needs it)."""

from __future__ import annotations

import argparse

from ..vocabulary import DEFAULT_NAMESPACE


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``record`` options (also used by ``python -m disk_flutter_ros.ros.recorder``)."""
    p.add_argument("--out", required=True, metavar="BAG", help="x.mcap or a bag directory")
    p.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="saw namespace (/saw1)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    p.add_argument(
        "--flush-interval",
        type=float,
        default=1.0,
        metavar="S",
        help="flush the chunk in progress every S s (a kill loses at most that)",
    )
    p.add_argument("--json", action="store_true", help="print the counts as one JSON line")
