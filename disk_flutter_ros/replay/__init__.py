"""Bag replay analysis: the live Monitor fed from recorded bags, and its report."""

from .run import ReplayResult, replay

__all__ = ["ReplayResult", "replay"]
