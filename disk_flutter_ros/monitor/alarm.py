"""The alarm state machine: one latch per condition, hysteresis, dwell, priority.

Each alarm condition is evaluated twice per update: ``entry`` (the strict test, used to
raise it) and ``hold`` (the relaxed test with hysteresis on the margins, used to keep it).
A latch rises when ``entry`` held on ``confirm_count`` consecutive updates (STALE and
SENSOR_FAULT: at once) and falls only after ``hold`` has been false for ``min_dwell_s``
on the injected clock. The state is the most severe raised latch:

    SENSOR_FAULT > STALE > LOCKED_IN > FLUTTER > RESONANCE > APPROACHING > OK

so escalation is immediate and de-escalation waits for the dwell: a condition flickering
around its threshold cannot make the state chatter. Before any data, STALE is raised.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from ..vocabulary import State

#: Most severe first.
PRIORITY: tuple[State, ...] = (
    State.SENSOR_FAULT,
    State.STALE,
    State.LOCKED_IN,
    State.FLUTTER,
    State.RESONANCE,
    State.APPROACHING,
)

#: Raised without confirmation.
IMMEDIATE = frozenset({State.SENSOR_FAULT, State.STALE})


@dataclass(frozen=True)
class Condition:
    """One alarm condition at one update: ``entry`` raises, ``hold`` keeps (hold >= entry)."""

    entry: bool
    hold: bool


_FALSE = Condition(False, False)


@dataclass
class _Latch:
    raised: bool = False
    streak: int = 0
    clear_since_ns: int | None = None


class AlarmStateMachine:
    """Latches per condition and the resulting state (see module docstring).

    Parameters
    ----------
    min_dwell_s : float
        Time (s) a raised condition must have been clear before it falls.
    confirm_count : int
        Consecutive updates a signal condition's entry test must pass to rise.
    """

    def __init__(self, min_dwell_s: float, confirm_count: int) -> None:
        self._dwell_ns = round(min_dwell_s * 1e9)
        self._confirm = confirm_count
        self._latches = {s: _Latch() for s in PRIORITY}
        self._latches[State.STALE].raised = True
        self.state = State.STALE
        self.transitions = 0

    def raised(self, state: State) -> bool:
        """Whether the latch of ``state`` is raised."""
        latch = self._latches.get(state)
        return latch is not None and latch.raised

    def step(self, now_ns: int, conditions: Mapping[State, Condition]) -> State:
        """Advance every latch with this update's conditions and return the state.

        Conditions missing from ``conditions`` count as false.
        """
        for s, latch in self._latches.items():
            c = conditions.get(s, _FALSE)
            if not latch.raised:
                latch.streak = latch.streak + 1 if c.entry else 0
                need = 1 if s in IMMEDIATE else self._confirm
                if latch.streak >= need:
                    latch.raised = True
                    latch.clear_since_ns = None
            elif c.hold or c.entry:
                latch.clear_since_ns = None
            else:
                if latch.clear_since_ns is None or now_ns < latch.clear_since_ns:
                    latch.clear_since_ns = now_ns
                if now_ns - latch.clear_since_ns >= self._dwell_ns:
                    latch.raised = False
                    latch.streak = 0
                    latch.clear_since_ns = None
        new = next((s for s in PRIORITY if self._latches[s].raised), State.OK)
        if new != self.state:
            self.transitions += 1
            self.state = new
        return new
