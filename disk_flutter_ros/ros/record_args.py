"""The ``record`` command's options, importable without rclpy (the CLI's parser is built
without ROS; only running the recorder needs it)."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..vocabulary import DEFAULT_NAMESPACE


def _positive(flag: str) -> Any:
    """argparse type of ``flag``: a finite number > 0 (seconds)."""

    def convert(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"invalid value {text!r}: not a number") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(
                f"invalid value {text!r}: must be a finite number > 0 (s)"
            )
        return v

    return convert


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The ``record`` options (also used by ``python -m disk_flutter_ros.ros.recorder``)."""
    p.add_argument("--out", required=True, metavar="BAG", help="x.mcap or a bag directory")
    p.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="saw namespace (/saw1)")
    p.add_argument(
        "--duration", type=_positive("--duration"), default=None, metavar="S", help="stop after S s"
    )
    p.add_argument("--force", action="store_true", help="overwrite an existing .mcap bag")
    p.add_argument(
        "--flush-interval",
        type=_positive("--flush-interval"),
        default=1.0,
        metavar="S",
        help="flush the chunk in progress every S s (a kill loses at most that)",
    )
    p.add_argument("--json", action="store_true", help="print the counts as one JSON line")
