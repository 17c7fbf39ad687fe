"""Checks of raw input values (stamps, speeds, sample rates, samples) before they are used.

Every check returns plain words for a fault instead of raising: the monitor never raises
on bad data, it records a fault.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from .config import MonitorConfig
from .spectrum import band_bins, segment_length

FloatArray = npt.NDArray[np.float64]

#: Largest accepted stamp (ns): about 146 years.
MAX_STAMP_NS = 2**62


def as_stamp(v: object) -> int | None:
    """A non-negative integer stamp (ns) from ``v``, or None if it is not one.

    Integers (Python or numpy) and finite integral-valued floats are accepted; booleans,
    NaN, negative or absurdly large values are not.
    """
    if type(v) is int:  # the usual case, first (bool is not int by type)
        return v if 0 <= v < MAX_STAMP_NS else None
    if isinstance(v, bool):
        return None
    finite_float = isinstance(v, float | np.floating) and math.isfinite(float(v))
    if not (isinstance(v, int | np.integer) or finite_float):
        return None
    iv = int(v)  # type: ignore[call-overload]
    return iv if 0 <= iv < MAX_STAMP_NS else None


def as_float(v: object) -> float | None:
    """``v`` as a float if it is a real number (not a bool), else None."""
    if type(v) is float:  # the usual case, first
        return v
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        return None
    try:
        return float(v)
    except (OverflowError, ValueError):
        return None


def speed_problem(speed_rpm: object, config: MonitorConfig) -> str | None:
    """Why a speed value (rpm) is impossible, or None if it is plausible."""
    v = as_float(speed_rpm)
    if v is None or not math.isfinite(v) or v < 0 or v > config.max_speed_rpm:
        return f"impossible value {speed_rpm!r:.40} rpm (valid: 0 to {config.max_speed_rpm:g} rpm)"
    return None


#: Lowest usable probe sample rate (Hz): below it no analysis band fits in a segment.
MIN_SAMPLE_RATE_HZ = 1.0


def rate_problem(sample_rate_hz: object, config: MonitorConfig) -> str | None:
    """Why a sample rate (Hz) cannot be used, or None if it can."""
    fs = as_float(sample_rate_hz)
    if (
        fs is None
        or not math.isfinite(fs)
        or fs < MIN_SAMPLE_RATE_HZ
        or fs > config.max_sample_rate_hz
    ):
        # (a rate of 5e-324 Hz is > 0, and its sample period overflows to inf)
        return (
            f"impossible sample rate {sample_rate_hz!r:.40} Hz "
            f"(valid: {MIN_SAMPLE_RATE_HZ:g} to {config.max_sample_rate_hz:g})"
        )
    nperseg = segment_length(fs, config.segment_s)
    lo, hi = band_bins(fs, nperseg, config.min_freq_hz, config.max_freq_hz)
    if hi - lo < 4:
        return f"sample rate {fs:g} Hz too low for the analysis band from {config.min_freq_hz:g} Hz"
    return None


def sample_problems(
    samples_m: object, config: MonitorConfig
) -> tuple[FloatArray | None, dict[str, str]]:
    """The samples as a float array and the problems found, keyed by fault kind.

    A float32 array (as a ProbeFrame carries them) is kept as it is: every float32 value
    is exactly a float64, so the checks and the buffer read the same values; anything
    else becomes float64. Kinds: ``"samples"`` (not numbers / not 1-D), ``"empty"``,
    ``"nan"`` (NaN or inf), ``"saturated"`` (``|x| >= saturation_m``). The array is None
    when there is a problem.
    """
    x, problems, _ = frame_check(samples_m, config)
    return (None, problems) if problems else (x, problems)


def frame_check(
    samples_m: object, config: MonitorConfig
) -> tuple[FloatArray | None, dict[str, str], float]:
    """:func:`sample_problems` plus the frame's peak ``|x|`` (m, NaN when unknown).

    Unlike :func:`sample_problems`, a saturated frame keeps its array (the monitor decides
    whether the saturation is a sensor fault or an amplitude beyond the probe's range).
    A sample counts as saturated from ``saturation_m * (1 - 1e-6)`` on: a probe pegged at
    its full scale reads it back through float32, a few 1e-8 below the float64 value.
    """
    try:
        if isinstance(samples_m, np.ndarray) and samples_m.dtype in _KEPT_DTYPES:
            x = samples_m
        else:
            x = np.asarray(samples_m, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        return None, {"samples": "samples are not numbers"}, math.nan
    if x.ndim != 1:
        return None, {"samples": f"samples must be a 1-D array, got shape {x.shape}"}, math.nan
    if x.size == 0:
        return None, {"empty": "empty frame"}, math.nan
    # One pass each for the largest and the smallest sample: both are finite exactly when
    # every sample is (NaN propagates, inf is inf), and they give the peak |x|.
    hi, lo = float(_MAX(x)), float(_MIN(x))
    if not (math.isfinite(hi) and math.isfinite(lo)):
        bad = int(x.size - np.count_nonzero(np.isfinite(x)))
        return None, {"nan": f"{bad} of {x.size} samples are NaN/inf"}, math.nan
    peak = max(hi, -lo)
    if peak >= config.saturation_m * SATURATION_REL:
        return (
            x,
            {"saturated": f"saturated: |x| reached {peak:.3g} m (range {config.saturation_m:g} m)"},
            peak,
        )
    return x, {}, peak


#: A sample at or above this fraction of ``saturation_m`` is saturated (see frame_check).
SATURATION_REL = 1.0 - 1e-6
#: Sample arrays used as they are (other types are converted to float64).
_KEPT_DTYPES = (np.dtype(np.float64), np.dtype(np.float32))
#: ``x.max()`` / ``x.min()`` without their Python-level wrappers (same values).
_MAX, _MIN = np.maximum.reduce, np.minimum.reduce
