"""Bag replay analysis: the live Monitor fed from recorded bags, and its report."""

from .run import ReplayResult, recording_runs, replay

__all__ = ["ReplayResult", "recording_runs", "replay"]
