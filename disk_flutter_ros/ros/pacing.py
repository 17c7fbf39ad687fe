"""Publishing at a pace (the simulated saw, bag republishing): waiting for subscribers to
match, and sleeping until the next message is due. Wall-clock time: this is the edge of
the system, where data is played out in real time."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

#: Longest sleep (s) between checks, so that a shutdown is noticed soon.
SLEEP_STEP_S = 0.05


def wait_for_subscribers(publishers: Sequence[Any], n: int, timeout_s: float) -> bool:
    """Wait until every publisher has at least ``n`` matched subscriptions, at most
    ``timeout_s``; True if they have. Discovery runs in the middleware's own threads: no
    spinning is needed."""
    deadline = time.monotonic() + timeout_s
    while any(p.get_subscription_count() < n for p in publishers):
        if time.monotonic() >= deadline:
            return False
        time.sleep(SLEEP_STEP_S)
    return True


def sleep_until(due_s: float) -> None:
    """Sleep until ``time.monotonic()`` reaches ``due_s`` (s), in short steps."""
    while (lag := due_s - time.monotonic()) > 0:
        time.sleep(min(lag, SLEEP_STEP_S))
