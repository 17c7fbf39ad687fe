"""The per-bag job of a fleet run: one bag through the SAME replay and Monitor as
``disk-flutter replay``, boiled down to what the fleet report needs (plain data).

:func:`analyse_bag` is pure apart from its result file: given the bag, the map file and the
output folder it always gives the same result, so Dask may run it twice (a worker lost
mid-job) and a later run may skip it (:func:`done_result`: the result file is kept with the
bag's size and modification time, the map's hash and the calibration asked for). Memory is
bounded: the replay streams the bag and keeps bounded tables (replay/decimate.py).

With ``calibrate_fit`` (``fleet --calibrate-fit``) the same replay also collects the peaks
of steady running, exactly as ``disk-flutter calibrate`` does (``replay.peaks.bag_peaks``:
a passive observer, so the replay's own result is the same as without it), and the bag's
parameters are fitted to them (``solver.calibration.calibrate``, at calibrate's default
resolution): the same numbers as ``disk-flutter calibrate BAG --fit NAMES`` on the map's
disk model.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..bag import PROJECT_METADATA, read_metadata
from ..bag.reader import bag_files
from ..errors import ConfigError, DiskFlutterError
from ..replay.peaks import bag_peaks
from ..replay.run import ReplayResult, replay
from ..solver.calibration import PARAMETERS, Observation, calibrate
from ..solver.flutter_map import FlutterMap, model_hash
from ..solver.model import DiskModel
from ..threads import limit_process
from ..vocabulary import STATE_LEVEL, State
from .discover import SHIFT_HOURS, bag_info

#: Version of the result file's layout (a change makes older results be recomputed).
#: 2: ``calibrate_fit`` and ``calibration`` added (version 1 is version 2 without a
#: calibration: its results are still reused by a run without ``--calibrate-fit``).
RESULT_VERSION = 2
#: Older layouts still reused by a run without calibration (the same content).
UNCALIBRATED_VERSIONS = (1,)
#: Frequency resolution (Hz) of the peaks given to the fit: ``disk-flutter calibrate``'s
#: default (``--resolution-hz``), so that the fleet's estimates are calibrate's.
CALIBRATION_RESOLUTION_HZ = 0.5
#: Speed bins (rpm) of the measured mode frequencies.
SPEED_BIN_RPM = 50.0
#: A measured peak counts for a predicted line within this relative distance.
MATCH_FRACTION = 0.08
#: Lines below this frequency (Hz) are left out of the trend: a spectrum bin (about 1 Hz)
#: is too coarse a measure of them.
MIN_LINE_HZ = 20.0
#: Peaks this close (relative) to a runout order (k x the rotation frequency) are runout.
RUNOUT_FRACTION = 0.01
#: Runout orders considered.
RUNOUT_ORDERS = 12
#: A peak must stand this many times above the spectrum's median.
PEAK_OVER_MEDIAN = 5.0

#: Fleet severity of the states (worst first in a report): flutter above sensor faults
#: above lost data above warnings.
SEVERITY = {
    State.OK: 0,
    State.APPROACHING: 1,
    State.RESONANCE: 2,
    State.STALE: 3,
    State.SENSOR_FAULT: 4,
    State.FLUTTER: 5,
    State.LOCKED_IN: 6,
}

_maps: dict[str, tuple[str, FlutterMap]] = {}
_maps_lock = threading.Lock()
_limited = False


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def bag_stamp(path: str | Path) -> dict[str, int]:
    """Size (bytes) and newest modification time (ns) of a bag's files."""
    files = bag_files(path)
    stats = [f.stat() for f in files]
    return {
        "bag_size": sum(s.st_size for s in stats),
        "bag_mtime_ns": max(s.st_mtime_ns for s in stats),
    }


def result_path(out_dir: str | Path, bag: str | Path) -> Path:
    """Where the result of ``bag`` is kept: ``results/<name>-<hash of the path>.json``."""
    p = Path(bag).resolve()
    digest = hashlib.sha1(str(p).encode()).hexdigest()[:12]
    return Path(out_dir) / "results" / f"{p.stem}-{digest}.json"


def check_fit(names: Sequence[str], flag: str = "--calibrate-fit") -> tuple[str, ...]:
    """The parameter names to calibrate, checked (known, each once), as a tuple; raises a
    ConfigError naming ``flag`` and the value."""
    fit = tuple(n.strip() for n in names if n.strip())
    if not fit:
        raise ConfigError(flag, ",".join(names), f"name a parameter: {', '.join(PARAMETERS)}")
    for n in fit:
        if n not in PARAMETERS:
            raise ConfigError(flag, n, f"unknown parameter (known: {', '.join(PARAMETERS)})")
    if len(set(fit)) != len(fit):
        raise ConfigError(flag, ",".join(fit), "a parameter is named twice")
    return fit


def done_result(
    out_dir: str | Path, bag: str | Path, map_sha256: str, calibrate_fit: Sequence[str] = ()
) -> dict[str, Any] | None:
    """The kept result of ``bag`` if it is still valid (same bag size, mtime, map and
    calibrated parameters), else None."""
    path = result_path(out_dir, bag)
    try:
        kept = json.loads(path.read_text())
        stamp = bag_stamp(bag)
    except (OSError, ValueError):
        return None
    if not isinstance(kept, dict):
        return None
    key = {**stamp, "map_sha256": map_sha256}
    if any(kept.get(k) != v for k, v in key.items()):
        return None
    fit = list(calibrate_fit)
    if kept.get("version") == RESULT_VERSION:
        return kept if list(kept.get("calibrate_fit") or []) == fit else None
    if not fit and kept.get("version") in UNCALIBRATED_VERSIONS:
        return kept
    return None


def _load_map(map_file: str) -> tuple[str, FlutterMap]:
    with _maps_lock:
        if map_file not in _maps:
            _maps[map_file] = (file_sha256(map_file), FlutterMap.load(map_file))
        return _maps[map_file]


def analyse_bag(
    bag: str,
    map_file: str,
    out_dir: str | None = None,
    shift_hours: float = SHIFT_HOURS,
    calibrate_fit: Sequence[str] = (),
) -> dict[str, Any]:
    """Replay ``bag`` on the map in ``map_file`` and summarise it (see ``summarise``); the
    result is also written to ``result_path(out_dir, bag)`` (atomically) when ``out_dir``
    is given. A damaged bag gives a result with its errors; it does not raise. With
    ``calibrate_fit`` (parameter names) the result also has ``calibrate_fit`` and
    ``calibration`` (see :func:`calibrate_bag`); without, it is as before."""
    global _limited
    if not _limited:  # a Dask worker process: one BLAS thread (threads.py)
        limit_process()
        _limited = True
    wall0, cpu0, thread0 = time.perf_counter(), time.process_time(), time.thread_time()
    faults0 = _page_faults()
    map_sha, fmap = _load_map(map_file)
    info = bag_info(bag, shift_hours)
    fit = tuple(calibrate_fit)
    observations: list[Observation] = []
    if fit:  # the same replay, with calibrate's passive peak collector
        observations, result = bag_peaks([bag], fmap)
    else:
        result = replay([bag], fmap, map_source=f"map file {Path(map_file).name}")
    out = summarise(result, fmap)
    if fit:
        out["calibrate_fit"] = list(fit)
        out["calibration"] = calibrate_bag(fmap.model, observations, fit)
    mismatch = _map_mismatch(bag, fmap)
    if mismatch:
        out["errors"].insert(0, mismatch)
    out.update(
        {
            "path": str(bag),
            "saw": info.saw,
            "shift": info.shift,
            "start_ns": info.start_ns,
            "map_sha256": map_sha,
            "version": RESULT_VERSION,
            "worker_pid": os.getpid(),
        }
    )
    # the cost of the bag where it ran: not part of the result's content. CPU of the whole
    # process (s; in a Dask worker its event loop too) and of the thread that ran the bag
    # (s), and that thread's minor page faults (-1 where the OS does not count per thread)
    out["analysis_wall_s"] = time.perf_counter() - wall0
    out["analysis_cpu_s"] = time.process_time() - cpu0
    out["analysis_thread_cpu_s"] = time.thread_time() - thread0
    faults1 = _page_faults()
    out["analysis_page_faults"] = faults1 - faults0 if faults0 >= 0 and faults1 >= 0 else -1
    try:
        out.update(bag_stamp(bag))
    except OSError as exc:
        out["errors"].append(f"{bag}: {exc}")
    if out_dir is not None:
        path = result_path(out_dir, bag)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(out, indent=1) + "\n")
        tmp.replace(path)
    return out


def calibrate_bag(
    model: DiskModel, observations: Sequence[Observation], fit: Sequence[str]
) -> dict[str, Any]:
    """The parameters ``fit`` of ``model`` fitted to a bag's peaks (plain data):
    ``estimates`` {NAME: {value, std, nominal}} (SI), ``residual_hz_rms``, ``peaks_used``,
    ``peaks_rejected``, ``peaks_measured``, ``warnings``, ``refused`` (None, or why the fit
    was refused: too few peaks, parameters the data do not determine, a disk without the
    parameter) and ``fit_wall_s``."""
    t0 = time.perf_counter()
    out: dict[str, Any] = {
        "estimates": {},
        "residual_hz_rms": None,
        "peaks_used": 0,
        "peaks_rejected": 0,
        "peaks_measured": len(observations),
        "warnings": [],
        "refused": None,
    }
    try:
        cal = calibrate(model, observations, fit, resolution_hz=CALIBRATION_RESOLUTION_HZ)
    except DiskFlutterError as exc:
        out["refused"] = str(exc)
    else:
        out.update(cal.to_dict())
        out["warnings"] = list(cal.warnings)
    out["fit_wall_s"] = time.perf_counter() - t0
    return out


def _page_faults() -> int:
    """Minor page faults of the calling thread so far (Linux), else -1."""
    try:
        import resource

        return int(resource.getrusage(resource.RUSAGE_THREAD).ru_minflt)
    except (ImportError, AttributeError, OSError):
        return -1


def _map_mismatch(bag: str, fmap: FlutterMap) -> str:
    """An error when the bag records another disk model than the map's (as ``replay --map``
    refuses it: MAP MISMATCH), else ''. The bag is still analysed on the map given."""
    try:
        record = read_metadata(bag, on_damage="report").get(PROJECT_METADATA, {})
        recorded = model_hash(DiskModel.from_dict(json.loads(record["disk_model"])))
    except (KeyError, ValueError, DiskFlutterError):
        return ""
    if recorded == fmap.model_sha256:
        return ""
    return (
        f"{bag}: MAP MISMATCH: recorded on disk model {recorded[:12]}, analysed on the map of "
        f"{fmap.model_sha256[:12]} ({fmap.model.name!r})"
    )


def summarise(result: ReplayResult, fmap: FlutterMap) -> dict[str, Any]:
    """The fleet's view of one replay (plain data): message counts as ``replay --json``,
    the worst state (the start-up STALE before the first data left out), time in each
    state (s), zones entered with their time inside (s), lock-ins, alarms (events at WARN
    level or above), the worst amplitude (m), errors, and the measured mode frequencies
    per speed bin (``modes``)."""
    events = result.events
    end = result.duration_s
    time_in: dict[str, float] = {}
    for i, e in enumerate(events):
        t1 = events[i + 1].t_s if i + 1 < len(events) else end
        time_in[e.state.value] = time_in.get(e.state.value, 0.0) + max(t1 - e.t_s, 0.0)
    counted = events[1:] if len(events) > 1 and events[0].state == State.STALE else events
    worst = max((e.state for e in counted), key=SEVERITY.__getitem__, default=None)
    zones = [
        {
            "zone": z.zone,
            "t_enter_s": z.t_enter_s,
            "time_s": (z.t_leave_s if z.t_leave_s is not None else end) - z.t_enter_s,
            "max_state": z.max_state.value,
        }
        for z in result.zones_entered
    ]
    amps = [a for a in result.timeline.amplitude_m if math.isfinite(a)]
    return {
        "duration_s": end,
        "message_counts": result.message_counts,
        "worst_state": None if worst is None else worst.value,
        "time_in_state_s": time_in,
        "zones_entered": zones,
        "lockins": result.lockins,
        "alarms": [
            {"t_s": e.t_s, "state": e.state.value, "message": e.message}
            for e in events
            if 1 <= STATE_LEVEL[e.state] <= 2
        ],
        "worst_amplitude_m": max(amps) if amps else None,
        "errors": list(result.errors),
        "modes": measured_modes(result, fmap),
    }


def measured_modes(result: ReplayResult, fmap: FlutterMap) -> list[dict[str, Any]]:
    """Measured frequencies of the predicted lines, per speed bin of ``SPEED_BIN_RPM``.

    The spectrogram rows (dominant probe) of a bin are averaged; for each predicted line at
    the bin's speed (``MIN_LINE_HZ`` up to the spectrogram's band) the highest local maximum
    within ``MATCH_FRACTION`` of it that stands ``PEAK_OVER_MEDIAN`` times over the median is
    its measured frequency (parabolic interpolation between bins), unless it is a runout
    order; a peak explains only the line nearest to it. Returns
    ``[{"speed_rpm", "rows", "lines": {label: {"predicted_hz", "measured_hz"}}}]``.
    """
    sg = result.spectrogram
    if sg.freq_hz is None or not sg.rows:
        return []
    freq = np.asarray(sg.freq_hz, dtype=float)
    bins: dict[float, list[np.ndarray]] = {}
    for rpm, row in zip(sg.speed_rpm, sg.rows, strict=True):
        if math.isfinite(rpm):
            bins.setdefault(round(rpm / SPEED_BIN_RPM) * SPEED_BIN_RPM, []).append(row)
    out = []
    for rpm, rows in sorted(bins.items()):
        spec = np.mean(np.vstack(rows).astype(float), axis=0)
        floor = float(np.median(spec)) * PEAK_OVER_MEDIAN
        runout = (rpm / 60.0) * np.arange(1, RUNOUT_ORDERS + 1)
        claims: dict[float, tuple[float, str, float]] = {}  # peak -> (distance, label, f)
        for line in fmap.predicted_lines(rpm):
            f = line.freq_hz
            if not MIN_LINE_HZ <= f <= freq[-1] * (1 - MATCH_FRACTION):
                continue
            got = _peak_near(freq, spec, f, floor, runout)
            # a peak explains one line: the nearest of those claiming it
            if got is not None and (got not in claims or abs(got - f) < claims[got][0]):
                claims[got] = (abs(got - f), line.label, f)
        lines: dict[str, dict[str, float]] = {}
        for got, (_d, label, f) in sorted(claims.items()):
            if label not in lines:
                lines[label] = {"predicted_hz": f, "measured_hz": got}
        out.append({"speed_rpm": rpm, "rows": len(rows), "lines": lines})
    return out


def _peak_near(
    freq: np.ndarray, spec: np.ndarray, f: float, floor: float, runout: np.ndarray
) -> float | None:
    """The highest local maximum over ``floor`` within MATCH_FRACTION of ``f`` that is not a
    runout order (Hz, interpolated), or None."""
    lo, hi = np.searchsorted(freq, [f * (1 - MATCH_FRACTION), f * (1 + MATCH_FRACTION)])
    lo, hi = max(int(lo), 1), min(int(hi), freq.size - 1)
    if hi <= lo:
        return None
    seg = spec[lo:hi]
    is_max = (seg >= spec[lo - 1 : hi - 1]) & (seg >= spec[lo + 1 : hi + 1]) & (seg > floor)
    if not is_max.any():
        return None
    near_runout = np.min(np.abs(freq[lo:hi, None] - runout[None, :]), axis=1)
    is_max &= near_runout > RUNOUT_FRACTION * freq[lo:hi]
    if not is_max.any():
        return None
    k = lo + int(np.argmax(np.where(is_max, seg, -np.inf)))
    a, b, c = spec[k - 1], spec[k], spec[k + 1]
    denom = a - 2 * b + c
    shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
    return float(freq[k] + shift * (freq[k + 1] - freq[k]))
