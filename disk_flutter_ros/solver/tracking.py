"""Branch tracking across a speed sweep (Campbell diagram).

Eigenvalues are matched from one speed to the next by an assignment (Hungarian) on a cost
that mixes the eigenvector correlation (MAC) and the distance to the linearly
extrapolated eigenvalue, so crossing branches keep their identity instead of being
re-sorted by frequency. A backward wave whose frequency passes through zero is folded
back to positive frequency (it becomes the reflected wave), and tracked through the fold.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import linear_sum_assignment

from ..vocabulary import Wave, mode_label
from .eigen import ModeSet, rpm_from_rad_s

FloatArray = npt.NDArray[np.float64]

#: Frequency (rad/s) added to |lambda| when normalising the eigenvalue distance.
_FREQ_FLOOR = 2 * np.pi * 5.0


@dataclass(frozen=True)
class Branch:
    """One tracked eigenvalue branch: its dominant mode and its values along the sweep.

    ``wave`` holds the wave type at each point (a BW turns into RW past its critical speed).
    """

    n: int
    s: int
    speed_rpm: FloatArray
    freq_hz: FloatArray
    growth_rate_1_s: FloatArray
    wave: tuple[str, ...]
    label: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "s": self.s,
            "label": self.label,
            "speed_rpm": self.speed_rpm.tolist(),
            "freq_hz": self.freq_hz.tolist(),
            "growth_rate_1_s": self.growth_rate_1_s.tolist(),
            "wave": list(self.wave),
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Branch:
        return cls(
            n=int(d["n"]),
            s=int(d["s"]),
            speed_rpm=np.asarray(d["speed_rpm"], dtype=float),
            freq_hz=np.asarray(d["freq_hz"], dtype=float),
            growth_rate_1_s=np.asarray(d["growth_rate_1_s"], dtype=float),
            wave=tuple(str(w) for w in d["wave"]),
            label=str(d["label"]),
        )


def _fold(lam: npt.NDArray[np.complex128]) -> npt.NDArray[np.complex128]:
    return np.where(lam.imag < 0, np.conj(lam), lam)


def match(prev: ModeSet, predicted: npt.NDArray[np.complex128], new: ModeSet) -> dict[int, int]:
    """Assignment prev index -> new index."""
    overlap = np.abs(prev.vectors.conj().T @ new.vectors) ** 2
    overlap_c = np.abs(prev.vectors.T @ new.vectors) ** 2  # folded (conjugated) partner
    mac = np.maximum(overlap, overlap_c)
    pred = _fold(predicted)
    dist = np.abs(pred[:, None] - new.eigenvalues[None, :])
    dist /= np.abs(pred)[:, None] + _FREQ_FLOOR
    cost = (1.0 - mac) + dist
    rows, cols = linear_sum_assignment(cost)
    return {int(r): int(c) for r, c in zip(rows, cols, strict=True)}


def track_paths(sets: Sequence[ModeSet]) -> list[list[int]]:
    """Branch paths through ``sets``: ``paths[b][k]`` is an index into ``sets[k]``, or -1."""
    if not sets:
        return []
    K = len(sets)
    # paths[b][k] = index into sets[k] or -1
    paths = [[j] + [-1] * (K - 1) for j in range(sets[0].eigenvalues.size)]
    current = {j: j for j in range(sets[0].eigenvalues.size)}  # branch -> index at k-1
    for k in range(1, K):
        prev, new = sets[k - 1], sets[k]
        alive = sorted(current)
        idx_prev = np.array([current[b] for b in alive], dtype=int)
        lam_prev = prev.eigenvalues[idx_prev]
        pred = lam_prev.copy()
        if k >= 2:
            j2 = np.array([paths[b][k - 2] for b in alive], dtype=int)
            has = j2 >= 0
            earlier = _fold(sets[k - 2].eigenvalues[j2[has]])
            pred[has] = lam_prev[has] + (lam_prev[has] - earlier)
        sub_prev = ModeSet(
            speed_rad_s=prev.speed_rad_s,
            eigenvalues=lam_prev,
            vectors=prev.vectors[:, idx_prev],
            n=prev.n[idx_prev],
            s=prev.s[idx_prev],
            wave=tuple(prev.wave[i] for i in idx_prev),
            energy=prev.energy[idx_prev],
            zero_mode=prev.zero_mode[idx_prev],
        )
        assignment = match(sub_prev, pred, new)
        taken = set()
        nxt: dict[int, int] = {}
        for i, b in enumerate(alive):
            if i in assignment:
                paths[b][k] = assignment[i]
                nxt[b] = assignment[i]
                taken.add(assignment[i])
        for j in range(new.eigenvalues.size):
            if j not in taken:
                paths.append([-1] * k + [j] + [-1] * (K - 1 - k))
                nxt[len(paths) - 1] = j
        current = nxt
    return paths


def track(sets: Sequence[ModeSet], paths: list[list[int]] | None = None) -> list[Branch]:
    """Tracked eigenvalue branches through ``sets`` (mode sets at increasing speeds)."""
    if paths is None:
        paths = track_paths(sets)
    return [_branch(sets, p) for p in paths]


def _branch(sets: Sequence[ModeSet], path: list[int]) -> Branch:
    ks = [k for k, j in enumerate(path) if j >= 0]
    lam = np.array([sets[k].eigenvalues[path[k]] for k in ks])
    points = [
        (int(sets[k].n[path[k]]), int(sets[k].s[path[k]]), sets[k].wave[path[k]].value) for k in ks
    ]
    # The branch is named by its most frequent (n, s); its wave type by the most frequent
    # travelling label of that (n, s) (a BW turning RW keeps the name it had most).
    (n, s), _ = Counter((p[0], p[1]) for p in points).most_common(1)[0]
    waves = [p[2] for p in points if (p[0], p[1]) == (n, s)]
    travelling = [w for w in waves if w != Wave.ST.value] if n > 0 else []
    wave = Counter(travelling or waves).most_common(1)[0][0]
    return Branch(
        n=n,
        s=s,
        speed_rpm=np.array([rpm_from_rad_s(sets[k].speed_rad_s) for k in ks]),
        freq_hz=lam.imag / (2 * np.pi),
        growth_rate_1_s=lam.real,
        wave=tuple(p[2] for p in points),
        label=mode_label(wave, n, s),
    )
