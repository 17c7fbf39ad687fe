"""Named scenarios, placed relative to the loaded disk's own flutter map.

==================== ========================================================================
name                 what happens
==================== ========================================================================
runup-through-zone   hold a stable speed ``lead_rpm`` below the first flutter zone, ramp
                     through it at ``ramp_rpm_s`` to the middle of the stable window above,
                     hold there.
steady-stable        hold the middle of the widest stable window (clear of zones and
                     critical speeds, above ``min_fraction`` of the map's range).
lock-in              like the run-up, but slowly through the zone with a weak drive: once
                     the flutter exceeds ``lock_fraction`` of the zone's limit-cycle
                     amplitude the achieved speed stops following the command and stays
                     in the zone (see :mod:`.drive`); later the command runs down below
                     it, the speed follows down out of the zone and the flutter decays.
sensor-fault         the steady-stable hold; probe ``fault_probe_id`` gives a NaN burst,
                     then saturation (pegged at full scale), then a flat line, then
                     recovers.
critical-pass        ramp through the first critical speed (stable: no zone nearby).
saturating-flutter   the run-up through the first zone with probes whose range is
                     ``range_fraction`` of the flutter's limit-cycle amplitude: the flutter
                     saturates them (an amplitude beyond their range, not a sensor fault).
cutting              the steady-stable speed with a cutting episode (compressive rim load).
heating              a long cut in which the rim heats up (``rise_k`` above the eye, the
                     hot-rim shape): the zones move down through the operating speed,
                     which the nominal map calls stable (the monitor's map stays nominal;
                     the truth is the heated saw's).
==================== ========================================================================

Each :class:`Scenario` carries its profile, the SimConfig changes it needs
(:meth:`Scenario.sim_config`), and its ground truth (:meth:`Scenario.ground_truth`):
plain data for the bag metadata. The planned truth uses the commanded speed; given the
run's :class:`~disk_flutter_ros.sim.simulator.RunLog` it uses the achieved speed and the
observed lock-in instead (they differ only with a weak drive).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..solver.analysis import compute_map
from ..solver.eigen import rad_s_from_rpm, zero_mode_tolerance
from ..solver.flutter_map import FlutterMap, SpeedWindow
from ..solver.model import DiskModel
from ..solver.prestress import Thermal, hot_rim
from ..solver.system import DiskSystem, assemble
from ..solver.zones import Zone
from .config import ProbeFault, SimConfig
from .integrator import state_matrix
from .profile import Segment, SpeedProfile
from .simulator import RunLog, heating_stiffness
from .truth import expected_timeline

#: Margins (rpm) of the ground truth: approaching a zone, at a critical speed.
APPROACH_MARGIN_RPM = 50.0
CRITICAL_MARGIN_RPM = 20.0
#: Time step (s) at which the planned speed is sampled for the ground truth.
TRUTH_STEP_S = 0.001


@dataclass(frozen=True)
class Scenario:
    """A named run: profile, the config it needs, and its ground truth.

    Attributes
    ----------
    name, description : str
    profile : SpeedProfile
        The commanded speed.
    flutter_map : FlutterMap
        The map it was placed on.
    probe_faults : tuple of ProbeFault
        Scripted faults (sensor-fault).
    lock_in_amplitude_m : callable or None
        Maps a base SimConfig to the weak drive's lock-in threshold (m); None: strong.
    approach_margin_rpm, critical_margin_rpm : float
        Margins of the ground truth.
    probe_range_m : callable or None
        Maps a base SimConfig to the probes' full scale (m); None: the base's.
    """

    name: str
    description: str
    profile: SpeedProfile
    flutter_map: FlutterMap
    probe_faults: tuple[ProbeFault, ...] = ()
    lock_in_amplitude_m: Callable[[SimConfig], float] | None = None
    approach_margin_rpm: float = APPROACH_MARGIN_RPM
    critical_margin_rpm: float = CRITICAL_MARGIN_RPM
    probe_range_m: Callable[[SimConfig], float] | None = None
    heating: HeatingPlan | None = None

    def sim_config(self, base: SimConfig | None = None) -> SimConfig:
        """``base`` (default SimConfig()) with this scenario's faults, drive and probe range."""
        base = base if base is not None else SimConfig()
        lock = self.lock_in_amplitude_m(base) if self.lock_in_amplitude_m else None
        rng = self.probe_range_m(base) if self.probe_range_m else base.probe_range_m
        heat = self.heating.rim_heating_k if self.heating is not None else base.rim_heating_k
        return dataclasses.replace(
            base,
            probe_faults=self.probe_faults,
            lock_in_amplitude_m=lock,
            probe_range_m=rng,
            rim_heating_k=heat,
        )

    # -- ground truth ----------------------------------------------------------------------
    def zones_crossed(
        self, low_rpm: float | None = None, high_rpm: float | None = None
    ) -> list[Zone]:
        """Map zones that overlap the speed range the run covers."""
        lo = self.profile.min_rpm if low_rpm is None else low_rpm
        hi = self.profile.max_rpm if high_rpm is None else high_rpm
        return [z for z in self.flutter_map.zones if z.start_rpm <= hi and z.end_rpm >= lo]

    def _planned_lock(self) -> list[tuple[float, float]]:
        """Planned lock-in: from where the command leaves a zone upwards until it comes
        back down to it (a strong drive would be out of the zone meanwhile)."""
        if self.lock_in_amplitude_m is None:
            return []
        t = np.arange(0.0, self.profile.duration_s, TRUTH_STEP_S)
        v = self.profile.speed_rpm(t)
        out = []
        for z in self.zones_crossed():
            above = v > z.end_rpm
            rising = np.flatnonzero(~above[:-1] & above[1:])
            falling = np.flatnonzero(above[:-1] & ~above[1:])
            for r in rising:
                later = falling[falling > r]
                end = t[later[0] + 1] if later.size else self.profile.duration_s
                out.append((float(t[r + 1]), float(end)))
        return out

    def ground_truth(self, run: RunLog | None = None) -> dict[str, Any]:
        """Ground truth as plain data.

        Parameters
        ----------
        run : RunLog, optional
            The simulator's log of this scenario's run. Without it the truth is planned
            from the commanded speed; with it, from the achieved speed and the observed
            lock-in.

        Returns
        -------
        dict
            ``scenario``, ``description``, ``profile`` (text), ``duration_s``,
            ``events`` (list of ``{t_s, expected_state, speed_rpm, note}``),
            ``zones_crossed`` (zone dicts), ``critical_speeds_crossed`` (``{n, s, rpm}``),
            ``probe_faults``, ``source`` ("plan" or "simulation").
        """
        if run is None or len(run.block_start_s) < 2:
            t = np.arange(0.0, self.profile.duration_s, TRUTH_STEP_S)
            v = self.profile.speed_rpm(t)
            locked = self._planned_lock()
            source = "plan"
            extra = " (planned from the commanded speed)"
        else:
            t = np.asarray(run.block_start_s, dtype=float)
            v = np.asarray(run.block_speed_rpm, dtype=float)
            locked = run.locked_intervals_s()
            source = "simulation"
            extra = " (achieved speed in the simulation)"
        events = expected_timeline(
            t,
            v,
            self.flutter_map,
            self.approach_margin_rpm,
            self.critical_margin_rpm,
            locked,
            self.probe_faults,
            extra,
        )
        lo, hi = float(np.min(v)), float(np.max(v))
        crit = [c.to_dict() for c in self.flutter_map.critical_speeds if lo <= c.rpm <= hi]
        zones = [z.to_dict() for z in self.zones_crossed(lo, hi)]
        extra_truth: dict[str, Any] = {}
        if self.heating is not None:
            events = self.heating.events()
            zones = [self.heating.hot_zone.to_dict()]
            extra_truth = {"heating": self.heating.to_dict()}
        return {
            "scenario": self.name,
            "description": self.description,
            "profile": self.profile.to_text(),
            "duration_s": self.profile.duration_s,
            "events": events,
            "zones_crossed": zones,
            "critical_speeds_crossed": crit,
            "probe_faults": [f.to_dict() for f in self.probe_faults],
            "source": source,
            **extra_truth,
        }


# -- placement helpers ---------------------------------------------------------------------
def _first_flutter_zone_with_exit(fm: FlutterMap, scenario: str) -> tuple[Zone, SpeedWindow]:
    """The lowest flutter zone that has a stable window above it, and that window."""
    windows = fm.safe_windows(0.0)
    for z in sorted(fm.flutter_zones, key=lambda z: z.start_rpm):
        above = [w for w in windows if w.start_rpm >= z.end_rpm]
        if not z.open_end and above:
            return z, above[0]
    raise ConfigError(
        f"scenario {scenario}",
        fm.model.name,
        "the disk's map has no flutter zone with a stable speed above it",
    )


def _across_first_zone(fm: FlutterMap, scenario: str, lead_rpm: float) -> tuple[Zone, float, float]:
    """The first flutter zone with a stable window above it, a stable start speed about
    ``lead_rpm`` below it and the middle of that window (rpm)."""
    zone, above = _first_flutter_zone_with_exit(fm, scenario)
    start = _stable_below(fm, zone, lead_rpm)
    return zone, start, 0.5 * (above.start_rpm + above.end_rpm)


def _stable_below(fm: FlutterMap, zone: Zone, lead_rpm: float) -> float:
    """A stable speed about ``lead_rpm`` below ``zone`` (never inside another zone)."""
    target = max(zone.start_rpm - lead_rpm, 0.0)
    for w in reversed(fm.safe_windows(0.0)):
        if w.end_rpm <= zone.start_rpm:
            return w.clamp(target)
    return 0.0


def _widest_window(
    fm: FlutterMap, margin_rpm: float, critical_margin_rpm: float, min_fraction: float
) -> SpeedWindow:
    windows = fm.safe_windows(
        margin_rpm, min_rpm=min_fraction * fm.max_rpm, critical_margin_rpm=critical_margin_rpm
    )
    if not windows:
        raise ConfigError("scenario steady-stable", fm.model.name, "no stable speed window")
    return max(windows, key=lambda w: w.end_rpm - w.start_rpm)


def _profile(*parts: tuple[str, float, float, float]) -> SpeedProfile:
    """Segments from (kind, start_rpm, end_rpm, duration_s); zero-length ones dropped."""
    segs = tuple(Segment(kind, d, a, b) for kind, a, b, d in parts if d > 0)
    return SpeedProfile(segs)


def _ramp_s(a: float, b: float, rate_rpm_s: float) -> float:
    return abs(b - a) / rate_rpm_s


# -- the scenarios -------------------------------------------------------------------------
def runup_through_zone(
    fm: FlutterMap, ramp_rpm_s: float = 10.0, lead_rpm: float = 100.0, hold_s: float = 3.0
) -> Scenario:
    """Run up from a stable speed through the first flutter zone to a stable speed above.

    Parameters
    ----------
    fm : FlutterMap
        The loaded disk's map.
    ramp_rpm_s : float
        Ramp rate, rpm/s (slow enough for the flutter to grow visibly in the zone).
    lead_rpm : float
        How far below the zone the run starts, rpm.
    hold_s : float
        Holds before and after the ramp, s.
    """
    zone, start, end = _across_first_zone(fm, "runup-through-zone", lead_rpm)
    profile = _profile(
        ("hold", start, start, hold_s),
        ("ramp", start, end, _ramp_s(start, end, ramp_rpm_s)),
        ("hold", end, end, hold_s),
    )
    return Scenario(
        "runup-through-zone",
        f"run-up {start:.0f} -> {end:.0f} rpm at {ramp_rpm_s:g} rpm/s through the flutter "
        f"zone {zone.start_rpm:.0f}-{zone.end_rpm:.0f} rpm ({zone.frequency_hz:.2f} Hz): "
        "the flutter grows in the zone and decays above it",
        profile,
        fm,
    )


def steady_stable(
    fm: FlutterMap,
    hold_s: float = 10.0,
    margin_rpm: float = 50.0,
    critical_margin_rpm: float = 50.0,
    min_fraction: float = 0.25,
) -> Scenario:
    """Hold the middle of the widest stable window.

    Parameters
    ----------
    fm : FlutterMap
    hold_s : float
        Duration, s.
    margin_rpm, critical_margin_rpm : float
        Clearance from zones and critical speeds, rpm.
    min_fraction : float
        Lowest speed considered, as a fraction of the map's range.
    """
    w = _widest_window(fm, margin_rpm, critical_margin_rpm, min_fraction)
    speed = 0.5 * (w.start_rpm + w.end_rpm)
    return Scenario(
        "steady-stable",
        f"steady {speed:.0f} rpm, the middle of the widest stable window "
        f"{w.start_rpm:.0f}-{w.end_rpm:.0f} rpm: bounded noise-driven vibration only",
        _profile(("hold", speed, speed, hold_s)),
        fm,
    )


def cutting(
    fm: FlutterMap,
    lead_s: float = 6.0,
    cut_s: float = 8.0,
    traction_pa: float = -2.0e6,
    tail_s: float = 6.0,
) -> Scenario:
    """A cutting episode at the steady stable speed: the cut's compressive rim load
    (``traction_pa``, Pa, < 0) and cutting forces for ``cut_s`` s, between idling holds."""
    base = steady_stable(fm)
    speed = base.profile.segments[0].start_rpm
    profile = SpeedProfile(
        (
            Segment("hold", lead_s, speed, speed),
            Segment("cut", cut_s, speed, speed, traction_pa),
            Segment("hold", tail_s, speed, speed),
        )
    )
    return Scenario(
        "cutting",
        f"steady {speed:.0f} rpm (stable), a {cut_s:g} s cut with a {traction_pa / 1e6:g} MPa "
        "rim traction and cutting forces, then idling again",
        profile,
        fm,
    )


def lock_in(
    fm: FlutterMap,
    approach_rpm_s: float = 20.0,
    zone_rpm_s: float = 4.0,
    lead_rpm: float = 100.0,
    lock_fraction: float = 0.3,
    hold_s: float = 5.0,
    rundown_rpm_s: float = 20.0,
) -> Scenario:
    """Run up slowly into the first flutter zone with a drive too weak to pull through.

    Parameters
    ----------
    fm : FlutterMap
    approach_rpm_s : float
        Ramp rate up to the zone's start, rpm/s.
    zone_rpm_s : float
        Commanded ramp rate from the zone's start to the stable speed above, rpm/s.
    lead_rpm : float
        Start this far below the zone, rpm.
    lock_fraction : float
        The drive locks when the flutter exceeds this fraction of the limit-cycle rim
        amplitude at the zone's peak, saturation_amplitude_m * sqrt(peak growth * 1 s).
    hold_s : float
        Commanded hold above the zone (the saw stays locked in), and at the end, s.
    rundown_rpm_s : float
        Commanded run-down rate back to the start speed, rpm/s.
    """
    if not 0 < lock_fraction < 1:
        raise ConfigError("lock_fraction", lock_fraction, "must be in (0, 1)")
    zone, start, end = _across_first_zone(fm, "lock-in", lead_rpm)
    entry = zone.start_rpm
    profile = _profile(
        ("hold", start, start, 2.0),
        ("ramp", start, entry, _ramp_s(start, entry, approach_rpm_s)),
        ("ramp", entry, end, _ramp_s(entry, end, zone_rpm_s)),
        ("hold", end, end, hold_s),
        ("ramp", end, start, _ramp_s(end, start, rundown_rpm_s)),
        ("hold", start, start, hold_s),
    )
    growth = zone.max_growth_rate_1_s

    def threshold(cfg: SimConfig) -> float:
        sat = cfg.saturation_amplitude_m
        if math.isinf(sat):
            raise ConfigError(
                "sim.saturation_amplitude_m",
                sat,
                "lock-in needs a finite saturation amplitude (a bounded limit cycle)",
            )
        return lock_fraction * sat * math.sqrt(growth)

    return Scenario(
        "lock-in",
        f"weak drive: commanded {start:.0f} -> {end:.0f} rpm, slowly ({zone_rpm_s:g} rpm/s) "
        f"through the zone {zone.start_rpm:.0f}-{zone.end_rpm:.0f} rpm; the flutter holds "
        "the speed in the zone (lock-in) until the command runs down below it",
        profile,
        fm,
        lock_in_amplitude_m=threshold,
    )


def sensor_fault(fm: FlutterMap, fault_probe_id: str = "p1", hold_s: float = 28.0) -> Scenario:
    """A stable hold during which one probe fails three ways and recovers.

    The faults: NaN burst 6.0-6.5 s, saturation 12.5-13.5 s, flat line 19.5-21 s (scaled
    with ``hold_s`` / 28). Six seconds of good data separate them: the monitor holds a
    fault for ``fault_hold_s`` and de-escalates only after ``min_dwell_s`` clear.
    """
    base = steady_stable(fm, hold_s=hold_s)
    k = hold_s / 28.0
    faults = (
        ProbeFault(fault_probe_id, "nan", 6.0 * k, 0.5 * k),
        ProbeFault(fault_probe_id, "saturate", 12.5 * k, 1.0 * k),
        ProbeFault(fault_probe_id, "flat", 19.5 * k, 1.5 * k),
    )
    for i, f in enumerate(faults):
        f.validate(f"probe_faults[{i}]")
    speed = base.profile.segments[0].start_rpm
    return Scenario(
        "sensor-fault",
        f"steady {speed:.0f} rpm (stable); probe {fault_probe_id}: NaN burst, then "
        "saturation, then a flat line, then it recovers",
        base.profile,
        fm,
        probe_faults=faults,
    )


def critical_pass(
    fm: FlutterMap,
    span_rpm: float = 150.0,
    ramp_rpm_s: float = 15.0,
    hold_s: float = 2.0,
    zone_margin_rpm: float = 50.0,
) -> Scenario:
    """Ramp through the first (lowest) critical speed, staying clear of every zone.

    Parameters
    ----------
    fm : FlutterMap
    span_rpm : float
        Start and end this far below / above the critical speed (shortened to keep
        ``zone_margin_rpm`` from every zone), rpm.
    ramp_rpm_s : float
    hold_s : float
    zone_margin_rpm : float
    """
    if not fm.critical_speeds:
        raise ConfigError("scenario critical-pass", fm.model.name, "the map has no critical speed")
    c = min(fm.critical_speeds, key=lambda c: c.rpm)
    lo, hi = max(c.rpm - span_rpm, 0.0), min(c.rpm + span_rpm, fm.max_rpm)
    for z in fm.zones:
        if z.end_rpm + zone_margin_rpm < c.rpm:
            lo = max(lo, z.end_rpm + zone_margin_rpm)
        elif z.start_rpm - zone_margin_rpm > c.rpm:
            hi = min(hi, z.start_rpm - zone_margin_rpm)
        else:
            raise ConfigError(
                "scenario critical-pass",
                c.rpm,
                f"the first critical speed lies within {zone_margin_rpm:g} rpm of a zone",
            )
    profile = _profile(
        ("hold", lo, lo, hold_s),
        ("ramp", lo, hi, _ramp_s(lo, hi, ramp_rpm_s)),
        ("hold", hi, hi, hold_s),
    )
    return Scenario(
        "critical-pass",
        f"ramp {lo:.0f} -> {hi:.0f} rpm through the first critical speed ({c.n},{c.s}) "
        f"{c.rpm:.0f} rpm: a backward wave passes 0 Hz; stable",
        profile,
        fm,
    )


def saturating_flutter(
    fm: FlutterMap, range_fraction: float = 0.5, ramp_rpm_s: float = 10.0, lead_rpm: float = 100.0
) -> Scenario:
    """The run-up through the first flutter zone, read by probes too short for it.

    Parameters
    ----------
    fm : FlutterMap
    range_fraction : float
        The probes' full scale as a fraction of the flutter's limit-cycle rim amplitude at
        the zone's peak, saturation_amplitude_m * sqrt(peak growth * 1 s); below 1 the
        flutter drives them into saturation.
    ramp_rpm_s, lead_rpm : float
        As for ``runup-through-zone``.
    """
    if not 0 < range_fraction < 1:
        raise ConfigError("range_fraction", range_fraction, "must be in (0, 1)")
    base = runup_through_zone(fm, ramp_rpm_s=ramp_rpm_s, lead_rpm=lead_rpm)
    zone = _across_first_zone(fm, "saturating-flutter", lead_rpm)[0]
    growth = zone.max_growth_rate_1_s

    def probe_range(cfg: SimConfig) -> float:
        sat = cfg.saturation_amplitude_m
        if math.isinf(sat):
            raise ConfigError(
                "sim.saturation_amplitude_m", sat, "saturating-flutter needs a bounded limit cycle"
            )
        return range_fraction * sat * math.sqrt(growth)

    return Scenario(
        "saturating-flutter",
        base.description + f"; the probes' range is {range_fraction:g} of the flutter's "
        "limit-cycle amplitude, so the flutter saturates them",
        base.profile,
        fm,
        probe_range_m=probe_range,
    )


@dataclass(frozen=True)
class HeatingPlan:
    """The truth of the heating scenario (the heated saw, not the monitor's model).

    Attributes
    ----------
    rim_heating_k : tuple of (t_s, rise_k)
        The rim temperature rise over time (SimConfig.rim_heating_k).
    speed_rpm : float
        The operating speed (held throughout).
    onset_s, onset_k : float
        When, and at what rim rise, the saw at ``speed_rpm`` turns unstable (its largest
        growth rate crosses 0; NaN if it never does).
    hot_zone : Zone
        The heated saw's zone around ``speed_rpm`` at the final rise.
    nominal_distance_rpm : float
        How far the nominal map puts ``speed_rpm`` from its nearest zone.
    """

    rim_heating_k: tuple[tuple[float, float], ...]
    speed_rpm: float
    onset_s: float
    onset_k: float
    hot_zone: Zone
    nominal_distance_rpm: float

    def events(self) -> list[dict[str, Any]]:
        first = {
            "t_s": 0.0,
            "expected_state": "OK",
            "speed_rpm": self.speed_rpm,
            "note": f"cutting at {self.speed_rpm:.0f} rpm, cold rim: stable "
            f"({self.nominal_distance_rpm:.0f} rpm below the nominal zone)",
        }
        if not math.isfinite(self.onset_s):
            return [first]
        z = self.hot_zone
        return [
            first,
            {
                "t_s": self.onset_s,
                "expected_state": "FLUTTER",
                "speed_rpm": self.speed_rpm,
                "note": f"the rim is {self.onset_k:.2f} K above the eye: the heated saw's zone "
                f"{'+'.join(z.modes)} ({z.start_rpm:.0f}-{z.end_rpm:.0f} rpm when fully "
                f"hot) has moved down onto {self.speed_rpm:.0f} rpm",
            },
        ]

    def to_dict(self) -> dict[str, Any]:
        return {
            "rim_heating_k": [list(p) for p in self.rim_heating_k],
            "speed_rpm": self.speed_rpm,
            "onset_s": self.onset_s if math.isfinite(self.onset_s) else None,
            "onset_k": self.onset_k if math.isfinite(self.onset_k) else None,
            "hot_zone": self.hot_zone.to_dict(),
            "nominal_distance_rpm": self.nominal_distance_rpm,
        }


def heated_model(model: DiskModel, rise_k: float) -> DiskModel:
    """``model`` with its rim ``rise_k`` hotter (hot-rim shape, added to its own [thermal]
    profile; the sum of two piecewise-linear profiles on the union of their radii)."""
    g = model.geometry
    hot = hot_rim(g.inner_radius_m, g.outer_radius_m, rise_k)
    own = model.thermal
    if own is None:
        return dataclasses.replace(model, thermal=hot)
    radii = sorted(set(own.radii_m) | set(hot.radii_m))
    ratio = hot.expansion_coefficient_1_k / own.expansion_coefficient_1_k
    total = own.temperature_k(radii) + ratio * hot.temperature_k(radii)
    return dataclasses.replace(
        model,
        thermal=Thermal(tuple(radii), tuple(total.tolist()), own.expansion_coefficient_1_k),
    )


def _growth_at(system: DiskSystem, k_heat: np.ndarray, rpm: float, rise_k: float) -> float:
    """Largest growth rate (1/s) of the flexible eigenvalues at ``rpm`` with the rim
    ``rise_k`` K hotter (exactly what the simulator integrates)."""
    A = state_matrix(system, rad_s_from_rpm(rpm))
    m = system.size
    A[m:, :m] -= rise_k * k_heat
    lam = np.linalg.eigvals(A)
    tol = zero_mode_tolerance(system)
    return float(lam.real[np.abs(lam) > tol].max(initial=-np.inf))


def heating(
    fm: FlutterMap,
    rise_k: float = 3.0,
    idle_s: float = 4.0,
    heat_s: float = 16.0,
    hot_s: float = 20.0,
    margin_rpm: float = 60.0,
    saw: DiskModel | None = None,
) -> Scenario:
    """A long cut at one speed during which the rim heats up by ``rise_k`` K.

    The operating speed is the peak of the first flutter zone of the saw heated by
    ``rise_k`` (the hot-rim shape on top of the saw's own stresses), which the model's
    map must place at least ``margin_rpm`` from every zone (it calls it stable). The
    profile: ``idle_s`` s idling, then a cut (no rim traction, the cutting force only) in
    which the rim warms linearly to ``rise_k`` over ``heat_s`` s and stays hot for
    ``hot_s`` s. The monitor's model (and the bag's disk model) stays the nominal one;
    the ground truth has the heated saw: the heating, when the saw turns unstable, and its
    zone.

    Parameters
    ----------
    fm : FlutterMap
        The model's map.
    rise_k : float
        Final rim temperature rise above the eye, K (> 0).
    idle_s, heat_s, hot_s : float
        Durations, s.
    margin_rpm : float
        Least distance (rpm) the model's map must put the operating speed from its zones.
    saw : DiskModel, optional
        The simulated saw (``sim --true-disk``) if it is not the model: the heating and the
        truth are about it.
    """
    if not (isinstance(rise_k, int | float) and 0 < rise_k <= 20):
        raise ConfigError("rise_k", rise_k, "must be in (0, 20] K")
    model = fm.model if saw is None else saw
    hot_map = compute_map(heated_model(model, rise_k), max_rpm=fm.max_rpm)
    if hot_map.warnings and "statically unstable" in hot_map.warnings[0]:
        raise ConfigError("rise_k", rise_k, "buckles the saw at rest: choose a smaller rise")
    if not hot_map.flutter_zones:
        raise ConfigError("scenario heating", rise_k, "the heated saw has no flutter zone")
    zone = min(hot_map.flutter_zones, key=lambda z: z.start_rpm)
    speed = float(zone.peak_rpm)
    near, dist = fm.nearest_zone(speed)
    if near is None or dist < margin_rpm:
        raise ConfigError(
            "scenario heating",
            rise_k,
            f"the heated zone's peak {speed:.0f} rpm lies within {margin_rpm:g} rpm of a zone "
            "of the model's own map: choose another rise",
        )
    t_hot = idle_s + heat_s
    plan_k = ((idle_s, 0.0), (t_hot, float(rise_k)))
    # the truth: at which rim rise the saw at the operating speed turns unstable
    system = assemble(model)
    k_heat = heating_stiffness(system)
    onset_k = onset_s = math.nan
    if _growth_at(system, k_heat, speed, 0.0) < 0 < _growth_at(system, k_heat, speed, rise_k):
        lo, hi = 0.0, float(rise_k)
        while hi - lo > 1e-3:
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _growth_at(system, k_heat, speed, mid) < 0 else (lo, mid)
        onset_k = 0.5 * (lo + hi)
        onset_s = idle_s + heat_s * onset_k / rise_k
    plan = HeatingPlan(plan_k, speed, onset_s, onset_k, zone, float(dist))
    profile = SpeedProfile(
        tuple(
            seg
            for seg in (
                Segment("hold", idle_s, speed, speed),
                Segment("cut", heat_s + hot_s, speed, speed, 0.0),
            )
            if seg.duration_s > 0
        )
    )
    return Scenario(
        "heating",
        f"cutting at {speed:.0f} rpm ({dist:.0f} rpm from the model's nearest zone) while the "
        f"rim heats up by {rise_k:g} K over {heat_s:g} s: the heated saw's zone "
        f"{zone.start_rpm:.0f}-{zone.end_rpm:.0f} rpm moves down onto the operating speed",
        profile,
        fm,
        heating=plan,
    )


SCENARIOS: dict[str, Callable[..., Scenario]] = {
    "runup-through-zone": runup_through_zone,
    "steady-stable": steady_stable,
    "lock-in": lock_in,
    "sensor-fault": sensor_fault,
    "critical-pass": critical_pass,
    "cutting": cutting,
    "saturating-flutter": saturating_flutter,
    "heating": heating,
}


def build_scenario(name: str, flutter_map: FlutterMap, **options: Any) -> Scenario:
    """Build the named scenario on ``flutter_map`` (options: the builder's keywords)."""
    if name not in SCENARIOS:
        raise ConfigError("scenario", name, f"unknown (known: {sorted(SCENARIOS)})")
    return SCENARIOS[name](flutter_map, **options)
