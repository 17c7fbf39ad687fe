"""The node's bookkeeping of its own input: frames taken in late or missing, messages lost,
late updates, errors caught in callbacks (what the pure Monitor cannot see).

Pure logic, no rclpy and no clock of its own: every time is passed in by the caller (the
node: its clock for stamps and ticks, the system clock for the time a frame waited in the
input queue), so it is tested without processes (tests/test_faults_load.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..vocabulary import NS_PER_S

#: Per-probe stamp bookkeeping kept for at most this many probe ids (bounded memory).
MAX_TRACKED_PROBES = 64
#: A stamp jump longer than this is a pause of the stream, not missing frames.
MAX_MISSING_SPAN_NS = 5 * NS_PER_S


@dataclass
class InputHealth:
    """Transport health of the node: frames taken in late or missing, lost messages, late
    updates, errors caught in callbacks.

    Totals since the start, and the worst value / counts since the last /diagnostics (the
    window, ``w_*``). ``period_ns`` is one update period: a probe frame that waited longer
    than that in the node's input queue (from the middleware's receipt to the node taking
    it in, both on the system clock), or a timer tick more than that after it was due,
    means the node is behind. Missing frames are counted per probe id from the frame
    stamps (a frame that starts a frame or more after the newest one ended): frames lost
    on the way or dropped from the node's bounded input queue.
    """

    period_ns: int
    frames: int = 0
    late_frames: int = 0
    missing_frames: int = 0
    lost: int = 0
    late_updates: int = 0
    errors: int = 0
    last_error: str = ""
    w_max_lag_ns: int | None = None
    w_max_queue_ns: int | None = None
    w_late: int = 0
    w_missing: int = 0
    w_lost: int = 0
    w_late_updates: int = 0
    w_max_update_s: float = 0.0
    w_errors: int = 0
    #: Frames taken in, frames followed by a gap, and the data missing in the gaps (ns),
    #: in the window.
    w_frames: int = 0
    w_gaps: int = 0
    w_missing_ns: int = 0
    last_tick_ns: int | None = None
    _next: dict[str, tuple[int, int]] = field(default_factory=dict)

    def frame(
        self,
        probe_id: str,
        stamp_ns: int,
        duration_ns: int | None,
        now_ns: int,
        queue_delay_ns: int | None,
    ) -> None:
        """A probe frame whose first sample is at ``stamp_ns``, taken in at ``now_ns`` (node
        clock) after waiting ``queue_delay_ns`` in the input queue (None: unknown)."""
        self.frames += 1
        self.w_frames += 1
        if queue_delay_ns is not None:
            if self.w_max_queue_ns is None or queue_delay_ns > self.w_max_queue_ns:
                self.w_max_queue_ns = queue_delay_ns
            if queue_delay_ns > self.period_ns:
                self.late_frames += 1
                self.w_late += 1
        if stamp_ns < 0 or duration_ns is None or duration_ns <= 0:
            return
        lag = now_ns - stamp_ns - duration_ns
        if self.w_max_lag_ns is None or lag > self.w_max_lag_ns:
            self.w_max_lag_ns = lag
        expected = self._next.get(probe_id)
        skipped = 0
        if expected is not None:
            newest_end, newest_duration = expected
            skipped = stamp_ns - newest_end
            if 2 * skipped >= newest_duration and skipped <= MAX_MISSING_SPAN_NS:
                n = round(skipped / newest_duration)
                self.missing_frames += n
                self.w_missing += n
                self.w_gaps += 1
                self.w_missing_ns += skipped
        elif len(self._next) >= MAX_TRACKED_PROBES:
            self._next.clear()
        # Follow the newest frame (a late or repeated one does not move it back), unless
        # the stamps jumped far back: the stream started again.
        if (
            expected is None
            or stamp_ns + duration_ns > expected[0]
            or (skipped < -MAX_MISSING_SPAN_NS)
        ):
            self._next[probe_id] = (stamp_ns + duration_ns, duration_ns)

    def lost_messages(self, count: int) -> None:
        self.lost += count
        self.w_lost += count

    def tick(self, now_ns: int, update_s: float, check_late: bool = True) -> None:
        """A timer update at ``now_ns`` that took ``update_s`` (wall s). ``check_late``:
        False on simulated time (a paused /clock is not the node falling behind)."""
        last = self.last_tick_ns
        if check_late and last is not None and now_ns - last > 2 * self.period_ns:
            self.late_updates += 1
            self.w_late_updates += 1
        self.last_tick_ns = now_ns
        self.w_max_update_s = max(self.w_max_update_s, update_s)

    def error(self, where: str, exc: BaseException) -> None:
        self.errors += 1
        self.w_errors += 1
        self.last_error = f"{where}: {type(exc).__name__}: {exc}"[:200]

    def problems(self) -> str:
        """What went wrong in the current window, in words ("" if nothing)."""
        period = f"{self.period_ns / NS_PER_S:g} s"
        why = []
        if self.w_late:
            why.append(
                f"behind: {self.w_late} probe frames waited more than {period} in the input queue"
            )
        if self.w_late_updates:
            why.append(f"behind: {self.w_late_updates} updates more than {period} late")
        if self.w_gaps >= 3 and 2 * self.w_gaps >= self.w_frames:
            # a gap after most frames is no loss on the way (that is sporadic): frames (of
            # 1 sample, say) whose stamps do not follow each other at their sample rate
            why.append(
                f"stamps do not fit the data: {self.w_missing_ns / NS_PER_S:.3f} s of probe "
                f"data missing between {self.w_frames} frames (the sample rate does not "
                "match the stamps, or frames are lost)"
            )
        elif self.w_missing:
            why.append(
                f"dropping data: {self.w_missing} probe frames missing (lost on the way or "
                "dropped from the full input queue)"
            )
        if self.w_lost:
            why.append(f"dropping data: {self.w_lost} messages lost by the middleware")
        if self.w_errors:
            why.append(f"{self.w_errors} errors in the node ({self.last_error})")
        return "; ".join(why)

    def values(self) -> dict[str, str]:
        """The /diagnostics key/values of this window; starts a new window."""

        def secs(ns: int | None) -> str:
            return "nan" if ns is None else f"{ns / NS_PER_S:.4f}"

        out = {
            "input_status": self.problems() or "ok",
            "input_frames": str(self.frames),
            "input_late_frames": str(self.late_frames),
            "input_missing_frames": str(self.missing_frames),
            "input_lost_messages": str(self.lost),
            "input_max_queue_delay_s": secs(self.w_max_queue_ns),
            "input_max_lag_s": secs(self.w_max_lag_ns),
            "update_late": str(self.late_updates),
            "update_max_time_s": f"{self.w_max_update_s:.4f}",
            "node_errors": str(self.errors),
        }
        self.w_max_lag_ns = self.w_max_queue_ns = None
        self.w_late = self.w_missing = self.w_lost = self.w_late_updates = self.w_errors = 0
        self.w_frames = self.w_gaps = self.w_missing_ns = 0
        self.w_max_update_s = 0.0
        return out
