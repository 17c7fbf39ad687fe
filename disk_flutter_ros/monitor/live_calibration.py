"""Live calibration: the monitor keeps its map true while the saw runs.

Pure and time-injected (no ROS, no clock, no threads of its own): the caller feeds every
:class:`Assessment` (:meth:`LiveCalibration.observe`) and calls :meth:`LiveCalibration.poll`
once per update with its clock. The slow work -- the least-squares fit of the model to the
measured peaks (:func:`~disk_flutter_ros.solver.calibration.calibrate`) and the flutter map
of the fitted disk -- runs through an injected ``submit(fn, *args) -> future`` (the live
node: a worker process, so the update loop is never blocked; the replay: :func:`run_now`,
so the same decisions are taken in bag time, deterministically).

What it does:

1. Collects the peaks of stable, steady running (the rules of ``disk-flutter calibrate``:
   the speed within ``steady_rpm`` over the spectrum's window, runout orders left out;
   and no flutter: OK, APPROACHING or RESONANCE only), one set per new spectrum, over the
   last ``window_s`` of data time: a saw that heats up is followed, not averaged over
   the shift.
2. Every ``interval_s`` (data time), when at least ``min_peaks`` peaks are at hand and no
   job runs, submits a fit of ``fit`` (names of ``--fit``) starting from the model in use.
3. When a fit returns, compares each estimate with the one the map in use was made with:
   if some estimate moved by more than its uncertainty (its std; and by more than
   ``MIN_CHANGE`` of the parameter's scale), the zones move. With ``first_order`` (the
   node) they move at once: :meth:`poll` hands back the exact map in use with its zone
   edges and critical speeds moved by the sensitivities (computed in the background for
   that map, :func:`~disk_flutter_ros.solver.parameter_sensitivity.map_sensitivity`); the
   exact map of the fitted disk is computed when the estimate is ``EXACT_LIMIT`` scales
   from the exact map in use, or when it has settled (``SETTLED_FITS`` fits in a row that
   moved nothing, or no stable data any more). Without it the exact map is computed for
   every move. Each map is handed back by :meth:`poll` (the caller swaps it into its
   Monitor). A fit the data cannot support is reported (``state`` "refused") and changes
   nothing.

The status (estimates, std, residual, zones nominal and in use) is plain data for
/diagnostics and the latched calibration topic.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from ..errors import ConfigError, DiskFlutterError
from ..solver.calibration import PARAMETERS, SCALE, Observation, calibrate, parameter_value
from ..solver.flutter_map import FlutterMap, model_hash
from ..solver.model import DiskModel
from ..solver.parameter_sensitivity import shifted_map
from ..vocabulary import NS_PER_S, PeakKind, State
from .assessment import Assessment

#: States whose spectra are stable running: the saw's own modes, driven by the noise of
#: the cut. Unlike ``disk-flutter calibrate`` (which keeps them), no FLUTTER or LOCKED_IN:
#: under a limit-cycle flutter the other lines come out scattered by a hertz or two and
#: biased low (on the heating scenario the rim estimate came out 0.25 K, 3.6 std, too hot
#: from such data), so the live fit keeps the estimate of the stable running before it.
USABLE = frozenset({State.OK, State.APPROACHING, State.RESONANCE})
#: Peaks kept at most (the oldest dropped first).
MAX_PEAKS = 4000
#: With first-order moves, the exact map of a fitted disk is computed when an estimate is
#: this many parameter scales (calibration.SCALE: 3 K, 3e-4 strain, 6 GPa, 60 um) from the
#: exact map in use, or when the estimates have settled on a first-order map.
EXACT_LIMIT = 3.0
#: Fits in a row that moved nothing after which the estimates count as settled (and a
#: first-order map in use is made exact): one alone happens in the middle of a change.
SETTLED_FITS = 3
#: Relative tolerance of the live fits (the command line's are 1e-8): a saw that changes
#: as it runs is followed fit by fit, far more coarsely than 1e-5.
FIT_TOLERANCE = 1e-5
#: An estimate moves the zones only when it changed by more than its std and by more than
#: this fraction of its parameter's typical scale (calibration.SCALE: 0.01 K, 1e-6 strain,
#: 0.01 % of E, 0.2 um): a fit of near-perfect data has a vanishing std.
MIN_CHANGE = 0.01


class FutureLike(Protocol):
    def done(self) -> bool: ...

    def result(self) -> Any: ...


Submit = Callable[..., FutureLike]


class Completed:
    """A finished job (what :func:`run_now` returns): its value, or the error it raised."""

    def __init__(self, value: Any = None, error: BaseException | None = None) -> None:
        self._value, self._error = value, error

    def done(self) -> bool:
        return True

    def result(self) -> Any:
        if self._error is not None:
            raise self._error
        return self._value


def run_now(fn: Callable[..., Any], *args: Any) -> Completed:
    """``submit`` that runs the job at once (replay: decisions in bag time, deterministic)."""
    try:
        return Completed(fn(*args))
    except Exception as exc:  # reported by the caller like a worker's error
        return Completed(error=exc)


# -- the jobs (plain data in and out: they may run in another process) ------------------------
def fit_job(
    model: dict[str, Any],
    peaks: Sequence[tuple[float, float]],
    fit: Sequence[str],
    resolution_hz: float,
) -> dict[str, Any]:
    """Fit ``fit`` of the disk ``model`` (its dict) to ``peaks`` ((rpm, Hz) pairs).

    Returns ``{"ok": True, "model": fitted disk dict, "estimates": {name: {value, std}},
    "residual_hz_rms", "peaks_used", "warnings"}`` or ``{"ok": False, "error": reason}``
    (the data cannot determine the parameters, too few peaks explained, ...)."""
    try:
        result = calibrate(
            DiskModel.from_dict(model),
            [Observation(float(r), float(f)) for r, f in peaks],
            list(fit),
            resolution_hz=resolution_hz,
            tolerance=FIT_TOLERANCE,
        )
    except DiskFlutterError as exc:
        return {"ok": False, "error": str(exc)}
    return {
        "ok": True,
        "model": result.model.to_dict(),
        "estimates": {k: {"value": e.value, "std": e.std} for k, e in result.estimates.items()},
        "residual_hz_rms": result.residual_hz_rms,
        "peaks_used": result.peaks_used,
        "warnings": list(result.warnings),
    }


def map_job(model: dict[str, Any], max_rpm: float, names: Sequence[str] = ()) -> dict[str, Any]:
    """The flutter map of the disk ``model`` from 0 to ``max_rpm``, and (with ``names``) its
    zone-edge and critical-speed sensitivities to those parameters: ``{"map": map dict,
    "sensitivity": dict or None}``."""
    from ..solver.analysis import compute_map
    from ..solver.parameter_sensitivity import map_sensitivity

    fmap = compute_map(DiskModel.from_dict(model), max_rpm=max_rpm)
    sens = map_sensitivity(fmap, names) if names else None
    return {"map": fmap.to_dict(), "sensitivity": sens}


def sensitivity_job(fmap: dict[str, Any], names: Sequence[str]) -> dict[str, Any]:
    """The zone-edge and critical-speed sensitivities of the map ``fmap`` (its dict)."""
    from ..solver.parameter_sensitivity import map_sensitivity

    return map_sensitivity(FlutterMap.from_dict(fmap, source="map"), names)


# -- settings and status ---------------------------------------------------------------------
@dataclass(frozen=True)
class CalibrationSettings:
    """How the live calibration runs.

    Attributes
    ----------
    fit : tuple of str
        Parameters to fit (names of ``disk-flutter calibrate --fit``).
    window_s : float
        Peaks of the last ``window_s`` seconds of data are fitted (s, > 0).
    interval_s : float
        Fewest seconds of data time between two fits.
    min_peaks : int
        Fewest peaks at hand before a fit is tried.
    resolution_hz : float
        Frequency resolution of the peaks (the fit's loss scale, Hz).
    steady_rpm : float
        The speed must stay within this (rpm) over the spectrum's window.
    spectrum_window_s : float
        The monitor's spectrum window (s): MonitorConfig.window_s.
    """

    fit: tuple[str, ...] = ("rim_temperature_rise_k",)
    window_s: float = 5.0
    interval_s: float = 2.0
    min_peaks: int = 12
    resolution_hz: float = 0.5
    steady_rpm: float = 2.0
    spectrum_window_s: float = 2.0

    def __post_init__(self) -> None:
        if isinstance(self.fit, str) or not isinstance(self.fit, tuple | list) or not self.fit:
            raise ConfigError(
                "calibrate_fit", self.fit, f"name at least one of {', '.join(PARAMETERS)}"
            )
        object.__setattr__(self, "fit", tuple(self.fit))
        for name in self.fit:
            if name not in PARAMETERS:
                raise ConfigError(
                    "calibrate_fit", name, f"unknown parameter (known: {', '.join(PARAMETERS)})"
                )
        if len(set(self.fit)) != len(self.fit):
            raise ConfigError("calibrate_fit", ",".join(self.fit), "a parameter is named twice")
        for name, lo in (
            ("window_s", 0.0),
            ("interval_s", 0.0),
            ("resolution_hz", 0.0),
            ("steady_rpm", 0.0),
            ("spectrum_window_s", 0.0),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ConfigError(f"calibrate_{name}", v, "must be a finite number")
            if not v > lo:
                raise ConfigError(f"calibrate_{name}", v, f"must be > {lo:g}")
        if isinstance(self.min_peaks, bool) or not isinstance(self.min_peaks, int):
            raise ConfigError("calibrate_min_peaks", self.min_peaks, "must be an integer")
        if self.min_peaks < 2 * len(self.fit) + 2:
            raise ConfigError(
                "calibrate_min_peaks",
                self.min_peaks,
                f"must be >= {2 * len(self.fit) + 2} to fit {len(self.fit)} parameter(s)",
            )


def parse_fit(text: str) -> tuple[str, ...]:
    """``"a,b"`` -> ("a", "b") (blanks dropped)."""
    return tuple(n.strip() for n in str(text).split(",") if n.strip())


@dataclass(frozen=True)
class CalibrationStatus:
    """What the live calibration knows (plain data).

    ``state``: "collecting" (no fit yet), "nominal" (fitted, and no estimate moved beyond
    its uncertainty from the nominal disk), "calibrated" (the map in use is a fitted
    one), "refused" (the last fit or map failed: ``message`` says why). ``job``: "fitting",
    "mapping" (the map of a fitted disk is being computed) or "" (idle). ``estimates``:
    {name: {value, std, nominal, in_use}} of the last fit (``in_use``: the value the map in
    use was made with).
    """

    state: str
    job: str
    message: str
    fit: tuple[str, ...]
    estimates: dict[str, dict[str, float]]
    residual_hz_rms: float
    peaks_used: int
    peaks_at_hand: int
    fits: int
    maps: int
    shifts: int
    last_fit_s: float
    map_sha256: str
    nominal_zones: tuple[tuple[float, float], ...]
    zones: tuple[tuple[float, float], ...]
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "state": self.state,
            "job": self.job,
            "message": self.message,
            "fit": list(self.fit),
            "estimates": {
                k: {kk: num(vv) for kk, vv in v.items()} for k, v in self.estimates.items()
            },
            "residual_hz_rms": num(self.residual_hz_rms),
            "peaks_used": self.peaks_used,
            "peaks_at_hand": self.peaks_at_hand,
            "fits": self.fits,
            "maps": self.maps,
            "shifts": self.shifts,
            "last_fit_s": num(self.last_fit_s),
            "map_sha256": self.map_sha256,
            "nominal_zones_rpm": [list(z) for z in self.nominal_zones],
            "zones_rpm": [list(z) for z in self.zones],
            "warnings": list(self.warnings),
        }

    def key_values(self) -> dict[str, str]:
        """Flat ``calibration_*`` strings for /diagnostics."""
        out = {
            "calibration_state": self.state,
            "calibration_job": self.job or "idle",
            "calibration_message": self.message,
            "calibration_fit": ",".join(self.fit),
            "calibration_residual_hz_rms": _fmt(self.residual_hz_rms),
            "calibration_peaks_used": str(self.peaks_used),
            "calibration_fits": str(self.fits),
            "calibration_zones_rpm": _zones(self.zones),
            "calibration_nominal_zones_rpm": _zones(self.nominal_zones),
        }
        for name, e in self.estimates.items():
            out[f"calibration_{name}"] = _fmt(e["value"])
            out[f"calibration_{name}_std"] = _fmt(e["std"])
        return out


def _fmt(x: float) -> str:
    return f"{x:.6g}" if math.isfinite(x) else "nan"


def _zones(zones: Sequence[tuple[float, float]]) -> str:
    return ", ".join(f"{a:.0f}-{b:.0f}" for a, b in zones) or "none"


def _flutter_zones(fmap: FlutterMap) -> tuple[tuple[float, float], ...]:
    return tuple((z.start_rpm, z.end_rpm) for z in fmap.flutter_zones)


_JOB_WORDS = {"fit": "fitting", "map": "mapping", "sens": "sensitivities"}


@dataclass
class _Job:
    kind: str  # "fit" or "map"
    future: FutureLike
    started_ns: int
    fit: dict[str, Any] = field(default_factory=dict)  # the fit a map job is for


class LiveCalibration:
    """Calibrates a Monitor's disk model in the background (see module docstring).

    Parameters
    ----------
    fmap : FlutterMap
        The nominal map the Monitor starts on.
    settings : CalibrationSettings
    submit : callable
        ``submit(fn, *args)`` -> an object with ``done()`` and ``result()`` (e.g. a
        ``concurrent.futures`` executor's submit, or :func:`run_now`).
    first_order : bool
        Move the zones at once when a fit moved, to first order from the sensitivities of
        the exact map in use (computed in the background beforehand), then to the exact
        map when it is done (see the module docstring). The replay runs the same way.
    """

    def __init__(
        self,
        fmap: FlutterMap,
        settings: CalibrationSettings,
        submit: Submit,
        first_order: bool = True,
    ) -> None:
        self._nominal = fmap
        self._map = fmap
        #: the last exact map, the estimates it was made with, and its sensitivities
        self._exact = fmap
        self._first_order = bool(first_order)
        self._sens: dict[str, Any] | None = None
        self._sens_requested = False
        self._still = 0  # fits in a row that moved nothing
        self._cfg = settings
        self._submit = submit
        model = fmap.model
        # the values the map in use was made with; raises for a parameter the disk lacks
        self._nominal_values = {n: float(parameter_value(model, n)) for n in settings.fit}
        self._in_use = dict(self._nominal_values)
        self._exact_values = dict(self._nominal_values)
        self._shifts = 0
        self._peaks: deque[tuple[int, float, float]] = deque(maxlen=MAX_PEAKS)
        self._speeds: deque[tuple[int, float]] = deque()
        self._last_spectrum: int | None = None
        self._job: _Job | None = None
        self._last_submit_ns: int | None = None
        self._t0_ns: int | None = None
        self._state = "collecting"
        self._message = "collecting peaks of steady running"
        self._last: dict[str, Any] = {}
        self._fits = 0
        self._maps = 0
        self._last_fit_ns: int | None = None
        #: (data time s, status dict) at each change of the map in use (for reports)
        self.history: list[dict[str, Any]] = []

    @property
    def flutter_map(self) -> FlutterMap:
        """The map in use (the nominal one until a calibrated map was adopted)."""
        return self._map

    @property
    def nominal_map(self) -> FlutterMap:
        return self._nominal

    @property
    def busy(self) -> bool:
        return self._job is not None

    # -- input -------------------------------------------------------------------------------
    def observe(self, a: Assessment) -> None:
        """Take the steady peaks of one Assessment (each spectrum once)."""
        if self._t0_ns is None:
            self._t0_ns = a.stamp_ns
        window_ns = round(self._cfg.spectrum_window_s * NS_PER_S)
        self._speeds.append((a.stamp_ns, a.speed_rpm))
        while self._speeds and self._speeds[0][0] < a.stamp_ns - window_ns:
            self._speeds.popleft()
        spec = a.spectrum
        if spec is None or spec.end_stamp_ns == self._last_spectrum:
            return
        self._last_spectrum = spec.end_stamp_ns
        if a.state not in USABLE or not math.isfinite(a.speed_rpm):
            return
        speeds = [s for _, s in self._speeds]
        if not all(math.isfinite(s) for s in speeds):
            return
        if max(speeds) - min(speeds) > self._cfg.steady_rpm:
            return  # the window spans a speed change: its lines are smeared
        for p in a.peaks:
            if p.kind != PeakKind.RUNOUT and math.isfinite(p.freq_hz):
                self._peaks.append((spec.end_stamp_ns, a.speed_rpm, p.freq_hz))
        self._recent(spec.end_stamp_ns)  # drop what left the window

    def _recent(self, now_ns: int) -> list[tuple[float, float]]:
        horizon = now_ns - round(self._cfg.window_s * NS_PER_S)
        while self._peaks and self._peaks[0][0] < horizon:
            self._peaks.popleft()
        return [(rpm, f) for _, rpm, f in self._peaks]

    # -- the background work ------------------------------------------------------------------
    def poll(self, now_ns: int) -> FlutterMap | None:
        """Take finished work and start new work; a new map to run on, or None. Never
        blocks (unless ``submit`` runs jobs at once) and never raises."""
        adopted: FlutterMap | None = None
        for _ in range(6):  # with run_now a fit and its map finish within one poll
            job = self._job
            if job is not None:
                if not job.future.done():
                    return adopted
                self._job = None
                new = self._finish(job, now_ns)
                adopted = new if new is not None else adopted
                if self._job is not None:
                    continue  # a map job was started for the fit
            if not self._start_fit(now_ns):
                return adopted
        return adopted

    def _start_fit(self, now_ns: int) -> bool:
        if self._first_order and not self._sens_requested:
            # first the sensitivities of the nominal map (while peaks are collected); it
            # also starts a fresh worker process before the first fit is due
            self._sens_requested = True
            try:
                fut = self._submit(sensitivity_job, self._map.to_dict(), list(self._cfg.fit))
            except Exception as exc:
                self._state, self._message = "refused", f"calibration worker failed: {exc}"
                return False
            self._job = _Job("sens", fut, now_ns)
            return True
        peaks = self._recent(now_ns)
        due = self._last_submit_ns is None or now_ns - self._last_submit_ns >= round(
            self._cfg.interval_s * NS_PER_S
        )
        if len(peaks) < self._cfg.min_peaks:
            if self._map is not self._exact and self._last.get("ok"):
                # no stable data any more (flutter, a speed change): the estimates have
                # settled for now, so the first-order map in use is made exact
                self._start_map(self._last, now_ns)
                return self._job is not None
            return False
        if not due:
            return False
        self._last_submit_ns = now_ns
        try:
            fut = self._submit(
                fit_job,
                self._map.model.to_dict(),
                peaks,
                list(self._cfg.fit),
                self._cfg.resolution_hz,
            )
        except Exception as exc:  # a broken worker must not stop the monitor
            self._state, self._message = "refused", f"calibration worker failed: {exc}"
            return False
        self._job = _Job("fit", fut, now_ns)
        self._message = f"fitting {len(peaks)} peaks"
        return True

    def _finish(self, job: _Job, now_ns: int) -> FlutterMap | None:
        try:
            out = job.future.result()
        except Exception as exc:
            self._state = "refused"
            self._message = f"calibration {job.kind} failed: {type(exc).__name__}: {exc}"[:300]
            return None
        if job.kind == "sens":
            self._sens = out if isinstance(out, dict) else None
            return None
        if job.kind == "fit":
            self._fits += 1
            self._last_fit_ns = now_ns
            if not out.get("ok"):
                self._state, self._message = "refused", str(out.get("error", "fit failed"))
                return None
            self._last = out
            moved = [
                n
                for n, e in out["estimates"].items()
                if abs(e["value"] - self._in_use[n]) > max(e["std"], MIN_CHANGE * SCALE[n])
            ]
            if not moved:
                self._still += 1
                self._state = "calibrated" if self._maps or self._shifts else "nominal"
                self._message = "estimates within their uncertainty of the map in use"
                if self._map is not self._exact and self._still >= SETTLED_FITS:
                    self._start_map(self._last, now_ns)  # settled on a first-order map
                return None
            self._still = 0
            self._message = f"{', '.join(moved)} moved beyond its uncertainty"
            delta = {
                n: float(e["value"]) - self._exact_values[n] for n, e in out["estimates"].items()
            }
            far = any(abs(v) > EXACT_LIMIT * SCALE[n] for n, v in delta.items())
            if self._sens is None or far:
                self._start_map(out, now_ns)
            if self._sens is None:
                return None
            # at once, to first order from the exact map in use
            try:
                shifted = shifted_map(
                    self._exact, self._sens, delta, DiskModel.from_dict(out["model"])
                )
            except DiskFlutterError as exc:
                self._message += f" (no first-order shift: {exc})"
                return None
            self._map = shifted
            self._shifts += 1
            self._in_use = {n: float(e["value"]) for n, e in out["estimates"].items()}
            self._state = "calibrated"
            self._message += "; zones moved to first order" + (
                ", the exact map follows" if self._job is not None else ""
            )
            self._record(now_ns, first_order=True)
            return shifted
        # a map job
        try:
            fmap = FlutterMap.from_dict(out["map"], source="calibrated map")
        except (DiskFlutterError, KeyError, TypeError) as exc:
            self._state, self._message = "refused", f"calibrated map rejected: {exc}"
            return None
        self._map = fmap
        self._exact = fmap
        self._sens = out.get("sensitivity") if self._first_order else None
        self._maps += 1
        self._in_use = {n: float(e["value"]) for n, e in job.fit["estimates"].items()}
        self._exact_values = dict(self._in_use)
        self._state = "calibrated"
        self._message = "zones moved to the calibrated map"
        self._record(now_ns, first_order=False)
        return fmap

    def _start_map(self, fit: dict[str, Any], now_ns: int) -> None:
        """Submit the exact map (and its sensitivities) of the disk of ``fit``."""
        names = list(self._cfg.fit) if self._first_order else []
        try:
            fut = self._submit(map_job, fit["model"], self._nominal.max_rpm, names)
        except Exception as exc:
            self._state, self._message = "refused", f"calibration worker failed: {exc}"
            return
        self._job = _Job("map", fut, now_ns, fit)

    def _record(self, now_ns: int, first_order: bool) -> None:
        t0 = self._t0_ns if self._t0_ns is not None else now_ns
        self.history.append(
            {
                "t_s": (now_ns - t0) / NS_PER_S,
                "stamp_ns": now_ns,
                "first_order": first_order,
                **self.status().to_dict(),
            }
        )

    # -- output -------------------------------------------------------------------------------
    def status(self) -> CalibrationStatus:
        est: dict[str, dict[str, float]] = {}
        for n in self._cfg.fit:
            e = self._last.get("estimates", {}).get(n)
            est[n] = {
                "value": math.nan if e is None else float(e["value"]),
                "std": math.nan if e is None else float(e["std"]),
                "nominal": self._nominal_values[n],
                "in_use": self._in_use[n],
            }
        t0 = self._t0_ns
        last = (
            (self._last_fit_ns - t0) / NS_PER_S
            if self._last_fit_ns is not None and t0 is not None
            else math.nan
        )
        job = self._job
        return CalibrationStatus(
            state=self._state,
            job="" if job is None else _JOB_WORDS[job.kind],
            message=self._message,
            fit=self._cfg.fit,
            estimates=est,
            residual_hz_rms=float(self._last.get("residual_hz_rms", math.nan)),
            peaks_used=int(self._last.get("peaks_used", 0)),
            peaks_at_hand=len(self._peaks),
            fits=self._fits,
            maps=self._maps,
            shifts=self._shifts,
            last_fit_s=last,
            map_sha256=model_hash(self._map.model),
            nominal_zones=_flutter_zones(self._nominal),
            zones=_flutter_zones(self._map),
            warnings=tuple(self._last.get("warnings", ())),
        )
