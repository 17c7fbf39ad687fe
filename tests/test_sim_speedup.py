"""What the simulator's speed-ups must not change: the prefetch thread, the bounded
caches, the speed quantum, the LU-based modal projection and the bag serialisation.

References: the same simulator with the prefetch thread off, the unquantized integrator
(speed_resolution_rpm = 0: an eigen-decomposition at every block's exact speed), the
explicit inverse of the eigenvector matrix, and the bag's own CDR codec.
"""

from __future__ import annotations

import hashlib
import threading
import time

import numpy as np
import pytest

import disk_flutter_ros.sim.simulator as simulator_module
from disk_flutter_ros.bag import read_raw_messages
from disk_flutter_ros.bag.schemas import codec
from disk_flutter_ros.sim import (
    ProbeFrameData,
    SimConfig,
    SimEvent,
    Simulator,
    SpeedSample,
    build_scenario,
    collect,
)
from disk_flutter_ros.sim.integrator import modal_basis, rim_matrix, shape_matrix, state_matrix
from disk_flutter_ros.sim.to_bag import (
    PROBE_TYPE,
    SPEED_TYPE,
    probe_message,
    speed_message,
    write_sim_bag,
)
from disk_flutter_ros.solver.eigen import rad_s_from_rpm

FS = 10_000.0
QUIET = {"sample_rate_hz": FS, "runout_amplitude_m": 0.0, "probe_noise_rms_m": 1e-9}


def _digest(events) -> str:
    h = hashlib.sha256()
    for ev in events:
        if isinstance(ev, ProbeFrameData):
            h.update(ev.probe_id.encode() + ev.stamp_ns.to_bytes(8, "little"))
            h.update(ev.samples_m.tobytes())
        else:
            h.update(ev.stamp_ns.to_bytes(8, "little") + np.float64(ev.speed_rpm).tobytes())
    return h.hexdigest()


def _envelope(y: np.ndarray, n: int = 1000) -> np.ndarray:
    """RMS over the probes and ``n`` samples (0.1 s at FS)."""
    m = y.shape[1] // n * n
    return np.sqrt((y[:, :m].astype(float).reshape(y.shape[0], -1, n) ** 2).mean(axis=(0, 2)))


def test_prefetch_thread_gives_the_same_bytes(default_model, system, zone):
    """Ramps, a cut, holds: the bases computed ahead in the thread are the same."""
    cfg = SimConfig(sample_rate_hz=FS)
    prof = (
        f"hold {zone.start_rpm - 30:.3f} 0.3s; ramp {zone.start_rpm - 30:.3f} "
        f"{zone.end_rpm + 30:.3f} 2s; cut 0.3s -1e6; ramp {zone.end_rpm + 30:.3f} 1500 1s"
    )
    runs = {}
    for prefetch in (False, True):
        sim = Simulator(default_model, config=cfg, seed=7, system=system, prefetch=prefetch)
        runs[prefetch] = (_digest(sim.run(prof)), sim.last_run.eigen_solves)
        assert sim.prefetch == prefetch
    assert runs[True] == runs[False]
    assert runs[True][1] > 10


def test_prefetch_follows_a_drive_that_leaves_the_plan(default_model, default_map, system):
    """Lock-in holds the achieved speed while the command goes on: the planned (command)
    speeds are not the ones used, and the run is still the same bytes."""
    sc = build_scenario("lock-in", default_map)
    cfg = sc.sim_config(SimConfig(sample_rate_hz=FS))
    runs = {}
    for prefetch in (False, True):
        sim = Simulator(default_model, config=cfg, seed=2, system=system, prefetch=prefetch)
        runs[prefetch] = (_digest(sim.run(sc.profile)), sim.last_run.eigen_solves)
        assert any(change == "engaged" for _, change in sim.last_run.lock_changes)
    assert runs[True] == runs[False]


def test_caches_are_bounded(default_model, system, zone, monkeypatch):
    """The LRU cache keeps eigen_cache_size bases; the prefetcher holds at most
    PREFETCH_AHEAD results; an abandoned run stops its thread."""
    most = [0]
    fill = simulator_module._Prefetcher._fill

    def watched(self):
        fill(self)
        most[0] = max(most[0], len(self._pending))

    monkeypatch.setattr(simulator_module._Prefetcher, "_fill", watched)
    monkeypatch.setattr(simulator_module, "PREFETCH_AHEAD", 3)
    cfg = SimConfig(sample_rate_hz=FS, eigen_cache_size=4, speed_resolution_rpm=5.0)
    sim = Simulator(default_model, config=cfg, seed=1, system=system, prefetch=True)
    prof = f"ramp {zone.start_rpm:.3f} {zone.start_rpm + 100:.3f} 2s"
    events = list(sim.run(prof))
    assert sim.last_run.eigen_solves >= 15
    assert len(sim._cache) == 4
    assert 1 <= most[0] <= 3
    # abandoned after the first frames: the generator's close shuts the thread down
    run = sim.run("ramp 1000 1300 2s")
    next(run)
    assert any(t.name.startswith("sim-eigen") for t in threading.enumerate())
    run.close()
    deadline = time.monotonic() + 10.0
    while any(t.name.startswith("sim-eigen") for t in threading.enumerate()):
        assert time.monotonic() < deadline, "the prefetch thread outlived its run"
        time.sleep(0.01)
    assert sum(isinstance(e, ProbeFrameData) for e in events) == 4 * round(2 * FS) // 1000


def test_speed_quantum_error_against_the_unquantized_integrator(default_model, system, zone):
    """A 4 s ramp through the first flutter zone (~28 rpm/s, 1.4 rpm per block).

    With the default speed_resolution_rpm (10 rpm: the block speed is at most 5 rpm off)
    the 0.1 s RMS envelope of the probes stays within 10 % of the unquantized integrator
    (an eigen-decomposition at every block's exact speed) and its peak within 3 %, with
    an eighth of the eigen-decompositions. (On slower ramps the error grows: the speed
    error lasts longer; at 10 rpm/s over the whole zone it is 15-20 %.)
    """
    prof = f"ramp {zone.start_rpm - 20:.3f} {zone.end_rpm + 20:.3f} 4s"
    env, solves = {}, {}
    for q in (0.0, 10.0):
        cfg = SimConfig(**QUIET, speed_resolution_rpm=q)
        sim = Simulator(default_model, config=cfg, seed=3, system=system)
        env[q] = _envelope(collect(sim.run(prof)).samples_m)
        solves[q] = sim.last_run.eigen_solves
    assert solves[0.0] == 80 and solves[10.0] <= 12
    ratio = env[10.0] / env[0.0]
    assert np.all(np.abs(ratio - 1) < 0.10)
    assert env[10.0].max() == pytest.approx(env[0.0].max(), rel=0.03)
    assert env[0.0].max() > 20 * env[0.0][:3].mean()  # the zone's flutter did grow


@pytest.mark.parametrize("max_freq_hz", [np.inf, 800.0])
def test_lu_projection_matches_the_explicit_inverse(system, max_freq_hz):
    """V^-1 is applied through the LU factors of the real eigenvector basis: the input
    gains, the projection of a state and the rows of V^-1 match the explicit inverse."""
    m = system.size
    Fi = shape_matrix(system, [(0.2, 0.3), (0.25, 2.0)])
    Co = shape_matrix(system, [(0.266, 0.7)])
    A = state_matrix(system, rad_s_from_rpm(2450.0))
    basis = modal_basis(A, Fi, Co, rim_matrix(system), max_freq_hz)
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    # the kept modes, matched to the full decomposition by eigenvalue
    rows = [int(np.argmin(np.abs(lam - x))) for x in basis.eigenvalues]
    assert len(set(rows)) == basis.size
    if np.isfinite(max_freq_hz):
        assert basis.dropped > 0
    scale = np.abs(W).max()
    np.testing.assert_allclose(basis.left, W[rows], rtol=0, atol=1e-8 * scale)
    np.testing.assert_allclose(
        basis.input_gain, W[rows][:, m:] @ Fi.T, rtol=0, atol=1e-8 * np.abs(W[:, m:]).max()
    )
    x = np.random.default_rng(2).standard_normal(2 * m)
    np.testing.assert_allclose(basis.from_state(x), W[rows] @ x, rtol=0, atol=1e-8 * scale)
    # V^-1 V = I on the kept modes
    np.testing.assert_allclose(basis.left @ basis.right, np.eye(basis.size), atol=1e-9)
    assert 1.0 <= basis.condition < 1e10


def test_bag_messages_are_the_codecs_bytes(default_model, system, tmp_path):
    """The template serialisation writes exactly what the bag's CDR codec would, for
    full frames, the short last frame and the speed samples."""
    cfg = SimConfig(sample_rate_hz=FS, samples_per_frame=700, start_ns=1_700_000_000_123_456_789)
    events = list(
        Simulator(default_model, config=cfg, seed=3, system=system).run("hold 1500 0.36s")
    )
    frames = [e for e in events if isinstance(e, ProbeFrameData)]
    assert frames[-1].samples_m.size < 700
    counts = write_sim_bag(tmp_path / "bag", events, "/saw1", "saw1", lambda: {"x": 1})
    assert sum(counts.values()) == len(events)
    got = [bytes(m.data) for m in read_raw_messages(tmp_path / "bag")]
    want = [
        codec(PROBE_TYPE).encode(probe_message(e))
        if isinstance(e, ProbeFrameData)
        else codec(SPEED_TYPE).encode(speed_message(e, "saw1"))
        for e in events
    ]
    assert got == want


def test_bag_falls_back_to_the_codec(tmp_path):
    """Samples that are not little-endian float32 arrays go through the codec."""
    events: list[SimEvent] = [
        SpeedSample(5, 1200.5),
        ProbeFrameData("p0", 5, 1e4, 0.28, 0.5, np.array([1e-5, 2e-5], dtype=np.float32)),
        ProbeFrameData("p0", 6, 1e4, 0.28, 0.5, np.array([1e-5, -3e-5])),  # float64
        ProbeFrameData("p0", 7, 1e4, 0.28, 0.5, np.array([4e-5], dtype=">f4")),
    ]
    write_sim_bag(tmp_path / "bag", events, "/saw1", "saw1", lambda: {})
    got = [bytes(m.data) for m in read_raw_messages(tmp_path / "bag")]
    want = [codec(SPEED_TYPE).encode(speed_message(SpeedSample(5, 1200.5), "saw1"))]
    want += [
        codec(PROBE_TYPE).encode(probe_message(e)) for e in events if isinstance(e, ProbeFrameData)
    ]
    assert got == want


def test_prefetcher_pauses_off_the_plan_and_resumes_on_it():
    """The planned keys are computed once each, in order, at most ``ahead`` waiting; a key
    off the plan drops what has not started and stops the prefetch until the plan is
    back."""
    gate = threading.Event()
    calls: list[tuple[float, float]] = []

    def compute(key):
        gate.wait(10.0)
        calls.append(key)
        return ("entry", key)

    keys = [(float(i), 0.0) for i in range(12)]
    ahead = simulator_module._Prefetcher(compute, keys, ahead=3, start=1)
    try:
        assert ahead.take(keys[0]) is None  # planned, but the caller's (start=1)
        assert len(ahead._pending) == 3  # keys 1, 2, 3: 1 is running, held at the gate
        assert ahead.take((99.0, 0.0)) is None  # off the plan
        assert list(ahead._pending) == [keys[1]]  # 2 and 3 were dropped before starting
        gate.set()
        assert ahead.take(keys[1]) == ("entry", keys[1])  # back on the plan
        assert ahead.take(keys[4]) == ("entry", keys[4])  # 2 and 3 skipped
        assert ahead.take(keys[5]) == ("entry", keys[5])
        assert len(ahead._pending) <= 3
    finally:
        ahead.close()
    assert len(calls) == len(set(calls))
    assert calls[0] == keys[1] and keys[0] not in calls
