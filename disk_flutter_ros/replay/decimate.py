"""Bounded tables for the replay's findings: a row per sample until a cap, then neighbours
merged, so a long bag keeps as many rows as a short one.

A :class:`Decimator` appends rows to column lists it does not own (a dataclass's own
lists, changed in place) and merges neighbouring rows when the cap is reached: every row
then holds twice as many original samples (its *stride*), and new samples are pooled into
the last row until it is full. A *pinned* row (an event: a state change) is never merged
with anything, and rows are never merged across it, so each stretch between two pinned
rows (a *run*) keeps at least one row of its own.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

#: Pooling rules of a column (see :class:`Decimator`).
MEAN, MAX, FIRST = "mean", "max", "first"


def _finite(x: Any) -> bool:
    return isinstance(x, int | float | np.floating | np.integer) and math.isfinite(x)


def _pool_mean(a: Any, wa: int, b: Any, wb: int) -> Any:
    """Mean of ``a`` and ``b`` weighted by the samples ``wa`` and ``wb`` they stand for; a
    NaN side is left out (the result is NaN only if both are)."""
    if not _finite(a):
        return b
    if not _finite(b):
        return a
    return (a * wa + b * wb) / (wa + wb)


def _pool_max(a: Any, _wa: int, b: Any, _wb: int) -> Any:
    """Largest of ``a`` and ``b``, element-wise for arrays; NaN is left out."""
    if isinstance(a, np.ndarray):
        return np.fmax(a, b)
    return float(np.fmax(a, b))


def _pool_first(a: Any, _wa: int, _b: Any, _wb: int) -> Any:
    return a


_POOL: dict[str, Callable[[Any, int, Any, int], Any]] = {
    MEAN: _pool_mean,
    MAX: _pool_max,
    FIRST: _pool_first,
}


class Decimator:
    """Keeps a growing table of rows bounded by merging neighbouring rows.

    Parameters
    ----------
    columns : Mapping[str, list]
        The column lists (all of the same length, empty at first). Rows are appended to
        them and merged in place: the lists stay the same objects.
    pooling : Mapping[str, str]
        The rule of each column when two rows are merged: ``"mean"`` (weighted by the
        original samples each row holds; NaN left out: use it for times in s and speeds in
        rpm, so a merged row sits at the mean time and speed of its samples), ``"max"``
        (element-wise for arrays; NaN left out: amplitudes in m, so a peak survives) or
        ``"first"`` (the first row's value: for columns constant between pinned rows).
    counts : list[int]
        The number of original samples in each row (appended to and merged in place).
    cap : int
        Most unpinned rows kept, plus one for each run beyond the first (a run between
        two pinned rows keeps at least one row). Without pinned rows: at most ``cap`` rows.

    Notes
    -----
    When the unpinned rows exceed the cap, the stride doubles and neighbours within a run
    are merged pairwise, which at least halves the rows beyond the first of each run. A
    column pooled by ``"mean"`` thus stays monotonic if its samples are (times).
    """

    def __init__(
        self,
        columns: Mapping[str, list[Any]],
        pooling: Mapping[str, str],
        counts: list[int],
        cap: int,
    ) -> None:
        if cap < 2:
            raise ValueError(f"cap = {cap}: expected at least 2 rows")
        if set(columns) != set(pooling):
            raise ValueError("every column needs a pooling rule, and only those")
        self.columns, self.counts, self.cap = dict(columns), counts, cap
        self.pool = {name: _POOL[rule] for name, rule in pooling.items()}
        #: Original samples per full row (doubles at each merge).
        self.stride = 1
        self._pinned: list[bool] = []
        self._runs = 0  # stretches of unpinned rows
        self._unpinned = 0

    def append(self, row: Mapping[str, Any], pin: bool = False) -> None:
        """Add one original sample (``{column: value}``); ``pin``: an event, kept as is."""
        last = len(self.counts) - 1
        if not pin and last >= 0 and not self._pinned[last] and self.counts[last] < self.stride:
            self._merge_into(last, row, 1)
            return
        for name, col in self.columns.items():
            col.append(row[name])
        self.counts.append(1)
        self._pinned.append(pin)
        if not pin:
            self._unpinned += 1
            if last < 0 or self._pinned[last]:
                self._runs += 1  # a new run starts
            # the first row of each run beyond the first one is not counted: it cannot go
            if self._unpinned - (self._runs - 1) > self.cap:
                self._halve()

    def _merge_into(self, i: int, row: Mapping[str, Any], n: int) -> None:
        """Pool ``row`` (standing for ``n`` samples) into row ``i``."""
        w = self.counts[i]
        for name, col in self.columns.items():
            col[i] = self.pool[name](col[i], w, row[name], n)
        self.counts[i] = w + n

    def _halve(self) -> None:
        """Double the stride and merge neighbouring rows within each run."""
        self.stride *= 2
        out = 0  # rows are compacted to the front
        for i in range(len(self.counts)):
            if (
                out > 0
                and not self._pinned[i]
                and not self._pinned[out - 1]
                and self.counts[out - 1] + self.counts[i] <= self.stride
            ):
                row = {name: col[i] for name, col in self.columns.items()}
                self._merge_into(out - 1, row, self.counts[i])
                continue
            for col in self.columns.values():
                col[out] = col[i]
            self.counts[out], self._pinned[out] = self.counts[i], self._pinned[i]
            out += 1
        for col in [*self.columns.values(), self.counts, self._pinned]:
            del col[out:]
        self._unpinned = out - sum(self._pinned)
