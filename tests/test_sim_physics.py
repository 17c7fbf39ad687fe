"""The simulated saw against the solver's predictions and against closed-form references.

Predictions come from the solver (mode_set / eigenvalues / the flutter map), never from
the simulator's own eigen-decomposition; the measurements are made on the emitted probe
frames only (spectra, envelopes), as a monitor would.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
import scipy.signal as ss
from scipy.stats import norm

from disk_flutter_ros.sim import (
    ProbeFrameData,
    SimConfig,
    Simulator,
    SpeedSample,
    collect,
    default_probes,
    parse_profile,
)
from disk_flutter_ros.solver.eigen import eigenvalues, mode_set, rad_s_from_rpm
from disk_flutter_ros.solver.model import DiskModel, EdgeLoads
from disk_flutter_ros.solver.system import assemble

FS = 10_000.0
QUIET = {"sample_rate_hz": FS, "runout_amplitude_m": 0.0, "probe_noise_rms_m": 1e-9}


@pytest.fixture(scope="module")
def stable_rpm(default_map) -> float:
    """Middle of the widest window clear of zones and critical speeds (from the map)."""
    windows = default_map.safe_windows(50.0, min_rpm=750.0, critical_margin_rpm=50.0)
    w = max(windows, key=lambda w: w.end_rpm - w.start_rpm)
    return float(round(0.5 * (w.start_rpm + w.end_rpm)))


@pytest.fixture(scope="module")
def first_zone(default_map):
    return min(default_map.flutter_zones, key=lambda z: z.start_rpm)


def _peaks_hz(y: np.ndarray, count: int) -> tuple[np.ndarray, float]:
    f, P = ss.welch(y, fs=FS, nperseg=2**14, axis=1)
    P = P.sum(axis=0)
    pk, _ = ss.find_peaks(np.log(P), prominence=1.0)
    top = pk[np.argsort(P[pk])[::-1][:count]]
    return f[top], float(f[1])


def _assert_peaks_predicted(
    peaks: np.ndarray, predicted: np.ndarray, df: float, half_width: np.ndarray | None = None
) -> None:
    """Every peak within 1.5 bins of a predicted line, or within that line's half-power
    half-width |sigma| / (2 pi) (Hz) when given: a strongly damped line's peak is pulled
    within its bandwidth by the tails of its neighbours."""
    for f in peaks:
        allowed = 1.5 * df + (0.0 if half_width is None else half_width)
        assert np.any(np.abs(predicted - f) <= allowed), (
            f"peak at {f:.2f} Hz is {np.min(np.abs(predicted - f)):.2f} Hz from every "
            "predicted line"
        )


def test_spectrum_peaks_at_predicted_frequencies(default_model, system, stable_rpm):
    cfg = SimConfig(**QUIET)
    rec = collect(
        Simulator(default_model, config=cfg, seed=2, system=system).run(f"hold {stable_rpm} 12s")
    )
    peaks, df = _peaks_hz(rec.samples_m[:, int(2 * FS) :], 12)
    ms = mode_set(system, rad_s_from_rpm(stable_rpm))
    predicted = ms.freq_hz[ms.freq_hz > 0]
    half_width = np.abs(ms.growth_rate_1_s[ms.freq_hz > 0]) / (2 * np.pi)
    assert len(peaks) == 12
    _assert_peaks_predicted(peaks, predicted, df, half_width)
    # and a wrong speed's lines do not explain them (the test can fail)
    other = mode_set(system, rad_s_from_rpm(stable_rpm + 200.0)).freq_hz
    misses = [np.min(np.abs(other - f)) > 1.5 * df for f in peaks]
    assert sum(misses) >= 4


def test_cut_traction_moves_the_lines_as_the_solver_predicts(default_model, system, stable_rpm):
    traction = -1e6  # compressive, still stable at this speed (-2e6 Pa is not)
    cfg = SimConfig(**QUIET, cut_force_rms_n=0.0)
    prof = f"hold {stable_rpm} 1s; cut 12s {traction}"
    rec = collect(Simulator(default_model, config=cfg, seed=5, system=system).run(prof))
    peaks, df = _peaks_hz(rec.samples_m[:, int(3 * FS) :], 8)
    loaded = DiskModel(
        geometry=default_model.geometry,
        material=default_model.material,
        speed=default_model.speed,
        guides=default_model.guides,
        edge_loads=EdgeLoads(0.0, default_model.edge_loads.outer_traction_pa + traction),
        damping=default_model.damping,
        discretisation=default_model.discretisation,
    )
    omega = rad_s_from_rpm(stable_rpm)
    predicted = mode_set(assemble(loaded), omega).freq_hz
    _assert_peaks_predicted(peaks, predicted, df)
    unloaded = mode_set(system, omega).freq_hz
    assert any(np.min(np.abs(unloaded - f)) > 1.5 * df for f in peaks)


def _envelope(y: np.ndarray, f0: float) -> np.ndarray:
    sos = ss.butter(2, [max(f0 - 2.0, 0.5), f0 + 2.0], btype="band", fs=FS, output="sos")
    return np.abs(ss.hilbert(ss.sosfiltfilt(sos, y, axis=1), axis=1))


def test_flutter_grows_at_predicted_rate_then_saturates(default_model, system, first_zone):
    rpm = first_zone.peak_rpm
    lam = eigenvalues(system, rad_s_from_rpm(rpm))
    j = int(np.argmax(lam.real))
    sigma, f0 = float(lam[j].real), abs(float(lam[j].imag)) / (2 * np.pi)
    assert sigma > 0.2
    cfg = SimConfig(**QUIET, excitation_force_rms_n=0.02)
    # The growth out of random excitation, fitted on one run, scatters by about 20 % from
    # seed to seed (the stable partner of the merging pair is 0.1 Hz away and the noise
    # keeps exciting it): the mean of two runs is compared.
    slopes = []
    for seed in (4, 5):
        rec = collect(
            Simulator(default_model, config=cfg, seed=seed, system=system).run(f"hold {rpm!r} 14s")
        )
        env = _envelope(rec.samples_m, f0)
        mean_env = env.max(axis=0)[:140_000].reshape(140, 1000).mean(axis=1)  # 0.1 s means
        t = (np.arange(mean_env.size) + 0.5) * 0.1
        final = float(np.median(mean_env[-30:-5]))
        floor = float(mean_env[5:20].min())
        fit = (t > 0.5) & (mean_env > 5 * floor) & (mean_env < 0.1 * final)
        fit &= np.cumsum(mean_env >= 0.1 * final) == 0  # only the growth before saturation
        assert fit.sum() >= 8, "no clean exponential stretch"
        slopes.append(np.polyfit(t[fit], np.log(mean_env[fit]), 1)[0])
    assert float(np.mean(slopes)) == pytest.approx(sigma, rel=0.15)
    # saturated: steady, and at the Landau level a* = saturation_amplitude * sqrt(sigma)
    late = mean_env[-40:-5]
    assert late.std() / late.mean() < 0.05
    assert final < 0.5 * cfg.probe_range_m  # bounded well inside the probe's range
    ms = mode_set(system, rad_s_from_rpm(rpm))
    v = ms.vectors[:, int(np.argmax(ms.eigenvalues.real))]
    b = default_model.geometry.outer_radius_m
    rim = max(abs(system.shape_vector(b, th) @ v) for th in np.linspace(0, 2 * np.pi, 360, False))
    a_star = cfg.saturation_amplitude_m * np.sqrt(sigma)
    for i, p in enumerate(default_probes(default_model)):
        want = a_star * abs(system.shape_vector(p.radius_m, p.angle_rad) @ v) / rim
        got = float(env[i, -30_000:-5_000].mean())
        assert got == pytest.approx(want, rel=0.1)


def test_outside_zones_the_vibration_stays_bounded(default_model, system, default_map, first_zone):
    above = next(w for w in default_map.safe_windows(0.0) if w.start_rpm >= first_zone.end_rpm)
    for rpm in (0.5 * (above.start_rpm + above.end_rpm), 1200.0):
        assert default_map.zone_at(rpm) is None
        cfg = SimConfig(**QUIET)
        rec = collect(
            Simulator(default_model, config=cfg, seed=6, system=system).run(f"hold {rpm} 12s")
        )
        # in a zone the amplitude would grow by exp(sigma * 4 s) > 100 between these halves
        y = rec.samples_m
        early = np.sqrt(np.mean(y[:, int(4 * FS) : int(8 * FS)] ** 2))
        late = np.sqrt(np.mean(y[:, int(8 * FS) :] ** 2))
        assert 0.6 < late / early < 1.6
        assert np.abs(rec.samples_m).max() < 3e-4


def test_runout_is_a_1x_line_with_the_probe_geometry(default_model, system):
    rpm, amp, phase = 1500.0, 2e-5, 0.4
    cfg = SimConfig(
        sample_rate_hz=FS,
        excitation_force_rms_n=0.0,
        cut_force_rms_n=0.0,
        probe_noise_rms_m=0.0,
        runout_amplitude_m=amp,
        runout_phase_rad=phase,
    )
    rec = collect(Simulator(default_model, config=cfg, system=system).run(f"hold {rpm} 0.5s"))
    t = rec.t_s
    omega = rad_s_from_rpm(rpm)
    b = default_model.geometry.outer_radius_m
    for i, p in enumerate(default_probes(default_model)):
        want = amp * p.radius_m / b * np.cos(p.angle_rad - omega * t - phase)
        np.testing.assert_allclose(rec.samples_m[i], want, atol=1e-11)


def test_probe_noise_level_and_clipping(default_model, system):
    cfg = SimConfig(
        sample_rate_hz=FS,
        excitation_force_rms_n=0.0,
        runout_amplitude_m=0.0,
        probe_noise_rms_m=2e-6,
        probe_range_m=3e-6,
    )
    rec = collect(Simulator(default_model, config=cfg, system=system).run("hold 1000 1s"))
    y = rec.samples_m
    assert np.abs(y).max() <= 3e-6 * (1 + 1e-6)
    c = 1.5  # the range in units of the noise RMS: a normal clipped at +-c
    var = (2 * norm.cdf(c) - 1) - 2 * c * norm.pdf(c) + 2 * c**2 * norm.sf(c)
    assert np.std(y) == pytest.approx(2e-6 * np.sqrt(var), rel=0.02)
    assert np.mean(np.abs(y) >= 3e-6 * (1 - 1e-6)) == pytest.approx(2 * norm.sf(c), abs=0.01)


def _digest(events) -> str:
    h = hashlib.sha256()
    for ev in events:
        if isinstance(ev, ProbeFrameData):
            h.update(ev.probe_id.encode() + ev.stamp_ns.to_bytes(8, "little"))
            h.update(ev.samples_m.tobytes())
        else:
            h.update(ev.stamp_ns.to_bytes(8, "little") + np.float64(ev.speed_rpm).tobytes())
    return h.hexdigest()


def test_same_seed_same_bytes_other_seed_other_bytes(default_model, system):
    cfg = SimConfig(sample_rate_hz=FS)
    prof = "hold 1500 0.3s; ramp 1500 1560 0.4s; cut 0.2s -1e6"

    def run(seed: int) -> str:
        return _digest(Simulator(default_model, config=cfg, seed=seed, system=system).run(prof))

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_event_stream_order_stamps_and_frames(default_model, system):
    cfg = SimConfig(
        sample_rate_hz=FS, samples_per_frame=700, speed_rate_hz=50.0, start_ns=1_000_000_000_000
    )
    prof = parse_profile("hold 1500 0.5s; ramp 1500 1800 0.73s")
    sim = Simulator(default_model, config=cfg, system=system)
    events = list(sim.run(prof))
    stamps = [e.stamp_ns for e in events]
    assert stamps == sorted(stamps)
    frames = [e for e in events if isinstance(e, ProbeFrameData)]
    speeds = [e for e in events if isinstance(e, SpeedSample)]
    total = round(prof.duration_s * FS)
    for p in default_probes(default_model):
        mine = [f for f in frames if f.probe_id == p.probe_id]
        assert sum(f.samples_m.size for f in mine) == total
        assert all(f.samples_m.size == 700 for f in mine[:-1]) and mine[-1].samples_m.size <= 700
        assert all(f.samples_m.dtype == np.float32 for f in mine)
        assert [f.stamp_ns for f in mine] == [
            cfg.start_ns + round(k * 700 * 1e9 / FS) for k in range(len(mine))
        ]
        assert (mine[0].radius_m, mine[0].angle_rad) == (p.radius_m, p.angle_rad)
    assert len(speeds) == int(np.ceil(prof.duration_s * 50.0))
    t = np.array([(s.stamp_ns - cfg.start_ns) * 1e-9 for s in speeds])
    np.testing.assert_allclose(t, np.arange(len(speeds)) / 50.0, atol=1e-9)
    np.testing.assert_allclose([s.speed_rpm for s in speeds], prof.speed_rpm(t), atol=1e-9)
    # the log of the run: block speeds, eigen solves (cache), and a second run reuses them
    assert sim.last_run.eigen_solves >= 2
    list(sim.run(prof))
    assert sim.last_run.eigen_solves == 0


def test_mode_cutoff_drops_high_modes(default_model, system, stable_rpm):
    cfg = SimConfig(**QUIET, mode_cutoff_hz=300.0)
    sim = Simulator(default_model, config=cfg, seed=1, system=system)
    rec = collect(sim.run(f"hold {stable_rpm} 3s"))
    assert sim.last_run.dropped_modes > 10
    f, P = ss.welch(rec.samples_m, fs=FS, nperseg=4096, axis=1)
    P = P.sum(axis=0)
    assert P[f > 400].max() < 1e-6 * P[f < 300].max()
