"""Bounded buffers: probe sample rings with stamp continuity, and stamped scalar series.

A probe frame carries the stamp of its first sample and a sample rate; the next frame is
expected at ``stamp + n / rate``. :class:`ProbeStream` checks each frame against that
expectation (gap, overlap, sample-rate change) and keeps the newest samples in a ring
whose size is fixed by the configuration, so memory stays bounded whatever arrives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..vocabulary import NS_PER_S

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


class RingBuffer:
    """The newest ``capacity`` samples of a stream, readable as one contiguous view.

    Every sample is stored twice (at ``i`` and ``i + capacity``) so the newest ``n``
    samples are always one slice: no copy, no concatenation on read.

    Parameters
    ----------
    capacity : int
        Number of samples kept (>= 1).
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self._data = np.zeros(2 * self.capacity)
        self._pos = 0  # next write index in [0, capacity)
        self.count = 0  # valid samples, <= capacity
        #: Samples written since creation (never reset): ``written - 1`` is the absolute
        #: index of the newest sample, so equal indices always hold the same sample.
        self.written = 0

    def clear(self) -> None:
        """Forget every sample (the memory is kept; ``written`` keeps counting)."""
        self._pos = 0
        self.count = 0

    def extend(self, x: FloatArray) -> None:
        """Append samples (only the newest ``capacity`` of ``x`` are kept)."""
        n = x.size
        if n == 0:
            return
        self.written += n
        cap, p, data = self.capacity, self._pos, self._data
        if n > cap:
            x = x[-cap:]
            n = cap
        end = p + n
        if end <= cap:  # the usual case: no wrap
            data[p:end] = x
            data[p + cap : end + cap] = x
        else:
            first = cap - p
            data[p:cap] = x[:first]
            data[p + cap :] = x[:first]
            data[: n - first] = x[first:]
            data[cap : cap + n - first] = x[first:]
        self._pos = end % cap
        self.count = min(self.count + n, cap)

    def latest(self, n: int) -> FloatArray:
        """Read-only view of the newest ``min(n, count)`` samples, oldest first."""
        n = min(int(n), self.count)
        end = self._pos + self.capacity
        view = self._data[end - n : end]
        view.flags.writeable = False
        return view

    def last(self) -> float:
        """The newest sample (NaN when empty)."""
        if self.count == 0:
            return math.nan
        return float(self._data[self._pos + self.capacity - 1])


class TimeSeries:
    """Stamped scalar samples (ns, value) in a fixed-capacity ring, oldest dropped first.

    Parameters
    ----------
    capacity : int
        Number of samples kept (>= 2).
    """

    def __init__(self, capacity: int) -> None:
        self.capacity = int(capacity)
        self._t = np.zeros(self.capacity, dtype=np.int64)
        self._v = np.zeros(self.capacity)
        self._pos = 0
        self.count = 0
        self._sorted = True  # stamps held are non-decreasing (the usual case)
        self._last_t: int | None = None
        self._last: tuple[int, float] | None = None  # the newest sample, as read back

    def clear(self) -> None:
        self._pos = 0
        self.count = 0
        self._sorted = True
        self._last_t = None
        self._last = None

    def append(self, stamp_ns: int, value: float) -> None:
        if self._last_t is not None and stamp_ns < self._last_t:
            self._sorted = False
        self._last_t = stamp_ns
        pos = self._pos
        self._t[pos] = stamp_ns
        self._v[pos] = value
        if type(stamp_ns) is int and type(value) is float:  # stored exactly
            self._last = (stamp_ns, value)
        else:
            self._last = (int(self._t[pos]), float(self._v[pos]))
        self._pos = (pos + 1) % self.capacity
        if self.count < self.capacity:
            self.count += 1

    def last(self) -> tuple[int, float] | None:
        """The newest (stamp_ns, value), or None when empty."""
        return self._last if self.count else None

    def since(self, start_ns: int) -> tuple[IntArray, FloatArray]:
        """Copies of the samples with stamp >= ``start_ns``, oldest first."""
        if not self._sorted:
            idx = (self._pos - self.count + np.arange(self.count)) % self.capacity
            t = self._t[idx]
            keep = t >= start_ns
            return t[keep], self._v[idx][keep]
        # Stamps are ordered: the samples wanted are the tail, found by bisection in the
        # (at most two) contiguous parts of the ring.
        cap, pos, count = self.capacity, self._pos, self.count
        first = (pos - count) % cap
        if first + count <= cap:
            i = first + int(self._t[first : first + count].searchsorted(start_ns))
            return self._t[i : first + count].copy(), self._v[i : first + count].copy()
        older = self._t[first:]  # then self._t[:pos]
        if older.size and older[-1] >= start_ns:
            i = first + int(older.searchsorted(start_ns))
            return (
                np.concatenate((self._t[i:], self._t[:pos])),
                np.concatenate((self._v[i:], self._v[:pos])),
            )
        i = int(self._t[:pos].searchsorted(start_ns))
        return self._t[i:pos].copy(), self._v[i:pos].copy()


@dataclass(frozen=True)
class StreamEvent:
    """Something a frame revealed about the stream's timing (reported as a fault).

    ``kind`` is ``"gap"`` (samples missing; ``filled`` tells whether it was bridged),
    ``"overlap"`` (the frame starts before the previous one ended) or ``"rate_change"``.
    """

    kind: str
    detail: str
    filled: bool = False


class ProbeStream:
    """Samples of one probe with continuity checks on the frame stamps.

    The caller validates the frame content and that stamps advance; this class owns the
    time bookkeeping (expected next stamp, data end time) and the ring.

    Parameters
    ----------
    window_s : float
        Data span (s) the ring must hold at any sample rate.
    gap_tolerance_s : float
        Allowed stamp jitter (s) before a gap / overlap is declared.
    gap_fill_max_s : float
        Longest gap (s) bridged by linear interpolation instead of a restart.
    """

    def __init__(self, window_s: float, gap_tolerance_s: float, gap_fill_max_s: float) -> None:
        self.window_s = window_s
        self.tol_ns = gap_tolerance_s * NS_PER_S
        self.fill_max_s = gap_fill_max_s
        self.sample_rate_hz = math.nan
        self.ring: RingBuffer | None = None
        self.expected_ns: float | None = None  # stamp the next frame should carry
        self.end_ns: int | None = None  # data time just after the newest sample
        self.last_stamp_ns: int | None = None  # newest frame stamp seen (ordering)
        self.generation = 0  # bumped at every restart of the contiguous data
        self.total = 0  # samples appended since creation (detects new data)

    # -- state -----------------------------------------------------------------------------
    @property
    def count(self) -> int:
        """Contiguous samples held."""
        return 0 if self.ring is None else self.ring.count

    def restart(self) -> None:
        """Drop the contiguous data (after bad data or a long gap); keep the ordering."""
        if self.ring is not None:
            self.ring.clear()
        self.expected_ns = None
        self.generation += 1

    def note_stamp(self, stamp_ns: int) -> None:
        """Record the stamp of a frame that was rejected for its content."""
        if self.last_stamp_ns is None or stamp_ns > self.last_stamp_ns:
            self.last_stamp_ns = stamp_ns

    # -- frames ----------------------------------------------------------------------------
    def push(self, stamp_ns: int, sample_rate_hz: float, x: FloatArray) -> list[StreamEvent]:
        """Append a valid frame (finite samples, valid positive rate, advancing stamp).

        Returns
        -------
        list of StreamEvent
            Timing problems the frame revealed (empty when it continues the stream).
        """
        events: list[StreamEvent] = []
        fs = float(sample_rate_hz)
        if self.ring is None or fs != self.sample_rate_hz:
            if self.ring is not None:
                events.append(
                    StreamEvent(
                        "rate_change",
                        f"sample rate changed from {self.sample_rate_hz:g} to {fs:g} Hz",
                    )
                )
            self.sample_rate_hz = fs
            self.ring = RingBuffer(max(math.ceil(self.window_s * fs), 2))
            self.restart()
        ring = self.ring
        if self.expected_ns is not None and ring.count > 0:
            dt_ns = stamp_ns - self.expected_ns
            if dt_ns > self.tol_ns:
                gap_s = dt_ns / NS_PER_S
                missing = round(gap_s * fs)
                if gap_s <= self.fill_max_s and missing > 0:
                    a, b = ring.last(), float(x[0])
                    frac = np.arange(1, missing + 1) / (missing + 1)
                    ring.extend(a + (b - a) * frac)
                    events.append(StreamEvent("gap", f"gap of {gap_s:.4f} s (bridged)", True))
                else:
                    events.append(StreamEvent("gap", f"gap of {gap_s:.4f} s (buffer restarted)"))
                    self.restart()
            elif dt_ns < -self.tol_ns:
                events.append(
                    StreamEvent(
                        "overlap",
                        f"frame starts {-dt_ns / NS_PER_S:.4f} s before the previous one ended "
                        "(buffer restarted)",
                    )
                )
                self.restart()
        ring.extend(x)
        n_ns = x.size * NS_PER_S / fs
        self.expected_ns = stamp_ns + n_ns
        self.end_ns = int(stamp_ns + round(n_ns))
        self.note_stamp(stamp_ns)
        self.total += x.size
        return events
