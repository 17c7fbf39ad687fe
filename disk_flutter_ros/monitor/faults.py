"""FaultLog: the sensor faults currently active or recently cleared.

A fault has a key (source, kind), e.g. ``("probe p1", "nan")``, and a plain-words text.
Conditions are ``set`` while they hold and ``clear``-ed when good data arrives; one-shot
events (a gap, a sample-rate change) are ``pulse``-d. Cleared faults and pulses stay
listed for ``hold_s`` on the injected clock. The data callbacks do not know the clock, so
the time of a clear or pulse is the ``now_ns`` of the next :meth:`FaultLog.tick`: a fault
is always seen by at least one update.
"""

from __future__ import annotations

Key = tuple[str, str]


class FaultLog:
    """Active and held faults (see module docstring).

    Parameters
    ----------
    hold_s : float
        How long (s) a cleared fault or a pulse stays listed.
    """

    def __init__(self, hold_s: float) -> None:
        self._hold_ns = round(hold_s * 1e9)
        self._active: dict[Key, str] = {}
        self._held: dict[Key, tuple[str, int | None]] = {}

    def set(self, key: Key, text: str) -> None:
        """Mark a condition fault as present (until :meth:`clear`)."""
        self._active[key] = text
        self._held.pop(key, None)

    def clear(self, key: Key) -> None:
        """The condition went away: keep it listed for the hold time."""
        text = self._active.pop(key, None)
        if text is not None:
            self._held[key] = (text, None)

    def discard(self, key: Key) -> None:
        """Withdraw a fault at once (it was not one: no hold time)."""
        self._active.pop(key, None)
        self._held.pop(key, None)

    def clear_source(self, source: str, kinds: frozenset[str] | None = None) -> None:
        """Clear every active fault of ``source`` (only ``kinds`` if given)."""
        if not self._active:
            return
        for key in [k for k in self._active if k[0] == source]:
            if kinds is None or key[1] in kinds:
                self.clear(key)

    def pulse(self, key: Key, text: str) -> None:
        """Record a one-shot event (listed for the hold time)."""
        self._held[key] = (text, None)

    def is_active(self, key: Key) -> bool:
        return key in self._active

    def tick(self, now_ns: int) -> None:
        """Time-stamp new clears / pulses with ``now_ns`` and drop the expired ones."""
        for key, (text, t) in list(self._held.items()):
            if t is None:
                self._held[key] = (text, now_ns)
            elif now_ns - t > self._hold_ns or now_ns < t - self._hold_ns:
                del self._held[key]

    def messages(self) -> tuple[str, ...]:
        """Texts of the active faults, then of the held ones (stable order)."""
        active = [self._active[k] for k in sorted(self._active)]
        held = [self._held[k][0] + " (recent)" for k in sorted(self._held)]
        return tuple(active + held)

    def __bool__(self) -> bool:
        return bool(self._active) or bool(self._held)
