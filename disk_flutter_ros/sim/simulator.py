"""The simulated saw: the solver's modal model integrated in time along a speed profile.

Physics per block of ``SimConfig.block_duration_s`` (see :mod:`.integrator`):

1. The drive (:mod:`.drive`) turns the commanded speed into the achieved speed over the
   block (linear in time within it; blocks are also split at the profile's segment
   boundaries, so a strong drive reproduces the piecewise-linear command exactly); with
   a weak drive, flutter can hold it back.
2. The block is integrated at one constant speed: the mid-block achieved speed, rounded
   to ``speed_resolution_rpm`` while the speed changes (exact when it does not), with
   the cutting traction of a ``cut`` segment added to the outer edge, and the rim heating
   of ``SimConfig.rim_heating_k`` at mid-block (rounded to ``temperature_resolution_k``)
   added as the hot-rim eigenstrain stiffness (linear in the temperature). The modal basis
   (eigen-decomposition) is cached per (speed, traction, heating) (least recently used dropped
   beyond ``eigen_cache_size``); when it changes, the physical state x = [q, q'] carries
   over exactly (projected on the new kept modes). The rounding makes the block speed at
   most speed_resolution_rpm / 2 off: at the default 10 rpm, a frequency error below
   0.9 Hz for the default disk, and on a ramp through a flutter zone a probe envelope
   within about 10-20 % of the unquantized integrator's (tests/test_sim_speedup.py). The
   bases of the speeds the command will reach are computed ahead in a background thread
   (``prefetch``), the same bytes as without it.
3. Forces: band-limited white-noise point forces at fixed points (turbulence), plus a
   cutting point force during cuts (:mod:`.excitation`).
4. Saturating nonlinearity: every eigenmode j gets an amplitude-dependent damping
   beta |a_j|^2, a_j its peak rim displacement, so its growth rate becomes
   sigma_j - beta |a_j|^2 (the Landau equation) and an unstable mode settles on a limit
   cycle at a* = sqrt(sigma_j / beta); beta = 1 / saturation_amplitude_m^2 per second.
   Per block it is applied as the constant extra decay that makes the free Landau
   equation end the block exactly (:func:`landau_decay_1_s`), starting from the block
   start's amplitudes: exact on the limit cycle and stable for any block length.
5. Readout at every probe: the disk's lateral displacement w = phi(r_p, theta_p) . q,
   plus 1x runout (using the rotor angle integrated from the smooth achieved speed),
   white noise, clipping to +-probe_range_m, and scripted faults (:mod:`.probes`).

Determinism: everything random comes from two ``numpy.random.SeedSequence(seed)``
children (the forces; the probe noise), so a seed gives the same bytes every run.
"""

from __future__ import annotations

import itertools
import math
import os
from collections import OrderedDict, deque
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from ..solver.eigen import rad_s_from_rpm
from ..solver.model import DiskModel
from ..solver.prestress import hot_rim
from ..solver.system import DiskSystem, assemble, prestress_stiffness
from ..threads import blas_limited
from ..vocabulary import State
from .config import SimConfig
from .drive import Drive
from .events import ProbeFrameData, SimEvent, SpeedSample
from .excitation import HeldNoise, excitation_points
from .integrator import (
    BlockPropagator,
    ModalBasis,
    modal_basis,
    rim_matrix,
    shape_matrix,
    state_matrix,
)
from .probes import FaultInjector, Probe, Runout, check_probes, default_probes
from .profile import SpeedProfile, parse_profile

FloatArray = npt.NDArray[np.float64]

#: Above this condition estimate of V the eigenbasis is re-solved at a speed nudged by
#: ``NUDGE_RPM`` (an exceptional point -- two coalescing eigenvalues -- makes V singular).
CONDITION_LIMIT = 1e10
NUDGE_RPM = (1e-6, -1e-6, 1e-4, -1e-4)
#: Amplitude-dependent damping rates below this (1/s) are skipped: they are far below
#: every mode's own damping (>= 0.01 1/s for any sensible disk) and cost time.
NONLINEAR_MIN_RATE_1_S = 1e-3
#: Eigen-decompositions the prefetch thread may hold ahead of the blocks that need them
#: (about 1 MB each for the default disk), on top of the ``eigen_cache_size`` cached ones.
PREFETCH_AHEAD = 8

#: (block speed rpm, extra outer traction Pa, rim heating K): what a block's linear system
#: depends on.
CacheKey = tuple[float, float, float]


def _cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@dataclass(frozen=True)
class _Entry:
    """A cached linear system: its modal basis, block propagator and eigen solves."""

    basis: ModalBasis
    propagator: BlockPropagator
    solves: int


class _Prefetcher:
    """Computes the entries of planned keys in one background thread, in plan order.

    At most ``ahead`` results wait to be taken. Taking a key drops the planned keys
    before it that were never taken. A key outside the plan (the achieved speed left the
    command: lock-in) is the caller's to compute, and pauses the prefetch (what was not
    started yet is dropped) until a planned key is taken again.
    """

    def __init__(
        self,
        compute: Callable[[CacheKey], _Entry],
        keys: Sequence[CacheKey],
        ahead: int,
        start: int = 0,
    ) -> None:
        self._compute = compute
        self._keys = list(keys)
        self._index = {k: i for i, k in enumerate(self._keys)}
        self._next = start  # the keys before are planned but left to the caller
        self._ahead = max(1, ahead)
        self._paused = False
        self._pending: dict[CacheKey, Future[_Entry]] = {}
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-eigen")
        self._fill()

    def _fill(self) -> None:
        while (
            not self._paused and self._next < len(self._keys) and len(self._pending) < self._ahead
        ):
            key = self._keys[self._next]
            self._next += 1
            if key not in self._pending:
                self._pending[key] = self._pool.submit(self._compute, key)

    def take(self, key: CacheKey) -> _Entry | None:
        """The entry of ``key`` (waits for it; re-raises its error), None if not planned."""
        i = self._index.get(key)
        if i is None:
            self._pause()
            return None
        for k in [k for k in self._pending if self._index[k] < i]:
            self._pending.pop(k).cancel()
        fut = self._pending.pop(key, None)
        self._next = max(self._next, i + 1)
        self._paused = False
        self._fill()
        return None if fut is None else fut.result()

    def _pause(self) -> None:
        self._paused = True
        for k in [k for k, fut in self._pending.items() if fut.cancel()]:
            del self._pending[k]
            self._next = min(self._next, self._index[k])

    def close(self) -> None:
        for fut in self._pending.values():
            fut.cancel()
        self._pending.clear()
        self._pool.shutdown(wait=False, cancel_futures=True)


@dataclass
class RunLog:
    """What happened in the last run (filled while the generator is consumed).

    Attributes
    ----------
    block_start_s, block_speed_rpm : list of float
        Start time of every block and the achieved speed there (the achieved speed is
        linear within a block); the final entry is the end of the run.
    truth_events : list of dict
        Events observed in the dynamics: lock-in engaged / released, as
        ``{t_s, expected_state, speed_rpm, note}``.
    lock_changes : list of (float, str)
        (time s, "engaged" or "released") of the drive's lock.
    eigen_solves : int
        Eigen-decompositions computed for the run's blocks (cache misses; one computed
        ahead by the prefetch thread counts when a block uses it).
    dropped_modes : int
        Most positive-frequency modes dropped by the cut-off in any block.
    """

    block_start_s: list[float] = field(default_factory=list)
    block_speed_rpm: list[float] = field(default_factory=list)
    truth_events: list[dict[str, Any]] = field(default_factory=list)
    lock_changes: list[tuple[float, str]] = field(default_factory=list)
    eigen_solves: int = 0
    dropped_modes: int = 0

    def locked_intervals_s(self) -> list[tuple[float, float]]:
        """(start, end) times (s) during which the drive was locked."""
        out: list[tuple[float, float]] = []
        start: float | None = None
        for t, change in self.lock_changes:
            if change == "engaged":
                start = t
            elif start is not None:
                out.append((start, t))
                start = None
        if start is not None:
            out.append((start, self.block_start_s[-1] if self.block_start_s else start))
        return out


def landau_decay_1_s(
    sigma_1_s: FloatArray, amplitude_m: FloatArray, beta: float, duration_s: float
) -> FloatArray:
    """Extra decay rate (1/s) that makes a block end where the Landau equation would.

    For da/dt = (sigma - beta a^2) a, u = 1/a^2 obeys u' = 2 beta - 2 sigma u exactly, so
    a(T)^2 = a0^2 e^(2 sigma T) / (1 + beta a0^2 g),  g = (e^(2 sigma T) - 1) / sigma
    (g -> 2T as sigma -> 0). The linear integrator already applies e^(sigma T); the extra
    uniform decay d = ln(1 + beta a0^2 g) / (2T) completes it. For small T it is beta a0^2;
    on the limit cycle a0 = sqrt(sigma / beta) it is exactly sigma; for any block length it
    never overshoots (no numerical instability of the amplitude).
    """
    two_t = 2.0 * duration_s
    x = sigma_1_s * two_t
    small = np.abs(x) < 1e-8
    g = np.where(small, two_t * (1 + x / 2), np.expm1(x) / np.where(small, 1.0, sigma_1_s))
    return np.log1p(beta * amplitude_m * amplitude_m * g) / two_t


def heating_stiffness(system: DiskSystem) -> FloatArray:
    """d K / d(rim temperature rise) (per K) of the hot-rim shape T ((r - a)/(b - a))^2 on
    ``system``'s basis: eigenstrain stresses are linear in the temperature, so a rim heated
    by T adds T times this to the stiffness, on top of the model's own stresses."""
    g = system.model.geometry
    return prestress_stiffness(system, hot_rim(g.inner_radius_m, g.outer_radius_m, 1.0), ())


class Simulator:
    """A simulated guided splined saw with displacement probes.

    Parameters
    ----------
    model : DiskModel
        The disk (the solver's model; its edge loads apply throughout).
    probes : sequence of Probe, optional
        None: :func:`~disk_flutter_ros.sim.probes.default_probes` of the model.
    config : SimConfig, optional
        None: the defaults.
    seed : int
        Seed of every random stream.
    system : DiskSystem, optional
        The model's assembled matrices, if already at hand.
    prefetch : bool
        Compute the eigen-decompositions of upcoming blocks (the speeds the command asks
        for) in one background thread, at most ``PREFETCH_AHEAD`` ahead, while the blocks
        before them are integrated (LAPACK releases the GIL). The results are the same
        bytes either way; off on a single-CPU machine.

    Raises
    ------
    ConfigError
        Probes off the plate or duplicated, a fault on an unknown probe, a cut point off
        the plate.
    """

    def __init__(
        self,
        model: DiskModel,
        probes: Sequence[Probe] | None = None,
        config: SimConfig | None = None,
        seed: int = 0,
        system: DiskSystem | None = None,
        prefetch: bool = True,
    ) -> None:
        from ..errors import ConfigError

        self.model = model
        self.config = config if config is not None else SimConfig()
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ConfigError("seed", seed, "must be an integer >= 0")
        self.seed = seed
        self.probes = check_probes(probes if probes is not None else default_probes(model), model)
        FaultInjector(self.probes, self.config.probe_faults, self.config.probe_range_m)
        a, b = model.geometry.inner_radius_m, model.geometry.outer_radius_m
        cut_r = self.config.cut_radius_fraction * b
        if cut_r < a:
            raise ConfigError(
                "sim.cut_radius_fraction",
                self.config.cut_radius_fraction,
                f"puts the cutting force at {cut_r:g} m, inside the hole (a = {a} m)",
            )
        self.system = system if system is not None else assemble(model)
        cfg = self.config
        points = excitation_points(model, cfg.excitation_points)
        points.append((cut_r, cfg.cut_angle_rad))
        self._input_shapes = shape_matrix(self.system, points)
        self._output_shapes = shape_matrix(
            self.system, [(p.radius_m, p.angle_rad) for p in self.probes]
        )
        self._rim_shapes = rim_matrix(self.system)
        self._max_freq_hz = min(cfg.mode_cutoff_hz, cfg.sample_rate_hz / 2)
        #: d K / d(rim temperature rise) per K of the hot-rim shape (None: no heating).
        self._k_heat = heating_stiffness(self.system) if cfg.rim_heating_k else None
        self._cache: OrderedDict[CacheKey, _Entry] = OrderedDict()
        self.prefetch = bool(prefetch) and _cpus() > 1
        self.last_run = RunLog()

    # -- modal bases -----------------------------------------------------------------------
    def basis(
        self, speed_rpm: float, traction_pa: float = 0.0, heating_k: float = 0.0
    ) -> ModalBasis:
        """The (cached) kept eigenmodes at ``speed_rpm`` with an extra outer traction (Pa)
        and rim heating (K, hot-rim shape; needs ``rim_heating_k`` in the config)."""
        return self._entry((float(speed_rpm), float(traction_pa), float(heating_k))).basis

    def _entry(self, key: CacheKey, ahead: _Prefetcher | None = None) -> _Entry:
        """The cached basis and propagator of ``key``: from the cache (least recently used
        dropped beyond ``eigen_cache_size``), else from the prefetcher, else computed."""
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        entry = ahead.take(key) if ahead is not None else None
        if entry is None:
            entry = self._compute(key)
        self.last_run.eigen_solves += entry.solves
        self._cache[key] = entry
        if len(self._cache) > self.config.eigen_cache_size:
            self._cache.popitem(last=False)
        return entry

    def _compute(self, key: CacheKey) -> _Entry:
        """Eigen-decomposition (nudged off an exceptional point) and propagator of ``key``.

        Reads only the immutable set-up, so the prefetch thread may run it."""
        best = self._solve(*key)
        solves = 1
        for nudge in NUDGE_RPM:
            if best.condition <= CONDITION_LIMIT:
                break
            trial = self._solve(key[0] + nudge, key[1], key[2])
            solves += 1
            if trial.condition < best.condition:
                best = trial
        cfg = self.config
        hold = cfg.force_hold_samples
        prop = BlockPropagator(best, 1.0 / cfg.sample_rate_hz, hold, cfg.block_samples // hold)
        return _Entry(best, prop, solves)

    def _solve(self, speed_rpm: float, traction_pa: float, heating_k: float = 0.0) -> ModalBasis:
        A = state_matrix(self.system, rad_s_from_rpm(speed_rpm), traction_pa)
        if heating_k != 0.0:
            if self._k_heat is None:
                raise ValueError("rim heating needs SimConfig.rim_heating_k")
            m = self.system.size
            A[m:, :m] -= heating_k * self._k_heat
        return modal_basis(
            A, self._input_shapes, self._output_shapes, self._rim_shapes, self._max_freq_hz
        )

    def _block_speed(self, s0: float, s1: float) -> float:
        """The speed (rpm) a block's linear system is built at, from the speeds at its
        edges: the mean, rounded to ``speed_resolution_rpm`` while the speed changes."""
        mid = 0.5 * (s0 + s1)
        q = self.config.speed_resolution_rpm
        if s0 == s1 or q == 0:
            return mid
        return round(mid / q) * q

    # -- the run ---------------------------------------------------------------------------
    def _stamp(self, seconds_num: int, rate: float) -> int:
        """start_ns + round(count / rate seconds), ns."""
        return self.config.start_ns + round(seconds_num * 1e9 / rate)

    @blas_limited
    def run(self, profile: SpeedProfile | str) -> Generator[SimEvent, None, None]:
        """Simulate ``profile``; yield SpeedSample and ProbeFrameData events.

        Events come in non-decreasing ``stamp_ns`` order (a speed sample before a frame
        with the same stamp; frames of one instant in probe order). Every probe frame has
        ``samples_per_frame`` samples except possibly the last. Speed samples are taken at
        k / speed_rate_hz for times before the profile's end. ``last_run`` is reset at the
        start and filled as the generator is consumed (one run at a time per Simulator;
        the eigen-decomposition cache is kept across runs). A run left unfinished stops
        its prefetch thread when the generator is closed (or garbage-collected).

        Parameters
        ----------
        profile : SpeedProfile or str
            The commanded speed (profile-language text is parsed).
        """
        if isinstance(profile, str):
            profile = parse_profile(profile)
        return self._run(profile)

    def _run(self, profile: SpeedProfile) -> Generator[SimEvent, None, None]:
        cfg = self.config
        log = RunLog()
        self.last_run = log
        fs = cfg.sample_rate_hz
        dt = 1.0 / fs
        block = cfg.block_samples
        total = max(1, round(profile.duration_s * fs))
        # blocks on a regular grid, also split at every segment boundary so that a block
        # never mixes segments (speed linear, traction and cutting constant within it)
        edges = np.round(profile.boundaries_s[1:-1] * fs).astype(np.int64)
        starts = np.unique(np.concatenate([np.arange(0, total, block), edges]))
        starts = starts[(starts >= 0) & (starts < total)]
        command = profile.speed_rpm(np.append(starts, total) * dt).tolist()
        mids = 0.5 * (starts + np.append(starts[1:], total)) * dt
        tractions = profile.traction_pa(mids).tolist()
        heating = self.config.heating_at(mids).tolist()
        cutting = profile.cutting(mids).tolist()
        tau_full: FloatArray = np.arange(block, dtype=np.float64) * dt

        ahead: _Prefetcher | None = None
        if self.prefetch:
            # the block keys if the achieved speed follows the command (a strong drive)
            speeds = [self._block_speed(a, b) for a, b in itertools.pairwise(command)]
            plan = dict.fromkeys(zip(speeds, tractions, heating, strict=True))
            keys = [k for k in plan if k not in self._cache]
            if len(keys) > 1:  # the first one is computed here meanwhile
                ahead = _Prefetcher(self._compute, keys, PREFETCH_AHEAD, start=1)
        try:
            yield from self._blocks(
                profile, starts, command, tractions, heating, cutting, tau_full, ahead, log
            )
        finally:
            if ahead is not None:
                ahead.close()

    def _blocks(
        self,
        profile: SpeedProfile,
        starts: npt.NDArray[np.int64],
        command: list[float],
        tractions: list[float],
        heating: list[float],
        cutting: list[bool],
        tau_full: FloatArray,
        ahead: _Prefetcher | None,
        log: RunLog,
    ) -> Iterator[SimEvent]:
        """The run, block by block: drive, linear system, forces and nonlinearity, probe
        readout, framing (one helper each; this loop only sequences them)."""
        cfg = self.config
        fs = cfg.sample_rate_hz
        dt = 1.0 / fs
        block = cfg.block_samples
        total = max(1, round(profile.duration_s * fs))
        t_end = total / fs
        ends = np.append(starts[1:], total)
        forces_rng, noise_rng = (
            np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(2)
        )
        forcing = _Forcing(cfg, forces_rng)
        readout = _Readout(self, noise_rng)
        speeds = _SpeedSamples(self, t_end)
        framer = _Framer(self)
        drive = Drive(
            float(profile.speed_rpm(0.0)),
            cfg.lock_in_amplitude_m,
            cfg.lock_in_release_fraction,
            cfg.drive_catch_up_rpm_s,
        )
        modes = _ModalState()
        for ib, (g0, g1) in enumerate(zip(starts.tolist(), ends.tolist(), strict=True)):
            n = g1 - g0
            t0, t1 = g0 * dt, (g0 + n) * dt
            # 1. drive
            amp = modes.unstable_amplitude_m()
            step = drive.step(command[ib], command[ib + 1], t1 - t0, amp)
            s0, s1 = step.start_rpm, step.end_rpm
            log.block_start_s.append(t0)
            log.block_speed_rpm.append(s0)
            if step.change is not None:
                log.lock_changes.append((t0, step.change))
                log.truth_events.append(
                    self._lock_event(step.change, t0, s0, amp, modes.any_unstable)
                )
            speeds.add_block(g0 + n, s0, s1, t0, t1)
            # 2. the block's linear system
            key = (self._block_speed(s0, s1), tractions[ib], heating[ib])
            if key != modes.key:
                modes.switch(key, self._entry(key, ahead))
                log.dropped_modes = max(log.dropped_modes, modes.dropped)
            # 3. forces, 4. nonlinearity
            u = forcing.take(n, cutting[ib])
            decay = forcing.decay(modes, n * dt)
            y = modes.advance(u, n, decay)
            # 5. probes
            tau = tau_full[:n] if n < block else tau_full
            y32 = readout.read(y, tau, s0, s1, t0, t1)
            yield from framer.push(y32, speeds)
        log.block_start_s.append(t_end)
        log.block_speed_rpm.append(drive.speed_rpm)
        yield from framer.flush(speeds)

    def _lock_event(
        self, change: str, t_s: float, speed_rpm: float, amplitude_m: float, unstable: bool
    ) -> dict[str, Any]:
        engaged = change == "engaged"
        state = State.LOCKED_IN if engaged else (State.FLUTTER if unstable else State.OK)
        note = (
            f"lock-in engaged: flutter rim amplitude {amplitude_m:.3g} m above "
            f"{self.config.lock_in_amplitude_m:g} m; the drive cannot raise the speed"
            if engaged
            else f"lock-in released: flutter rim amplitude {amplitude_m:.3g} m; the drive "
            "catches up with the command"
        )
        return {
            "t_s": t_s,
            "expected_state": state.value,
            "speed_rpm": speed_rpm,
            "note": note,
        }


class _ModalState:
    """The modal state of the run: the current basis and propagator, the modal
    coordinates ``z`` in it, and the growth rates of its modes (1/s)."""

    def __init__(self) -> None:
        self.key: CacheKey | None = None
        self.basis: ModalBasis | None = None
        self.propagator: BlockPropagator | None = None
        self.z = np.zeros(0, dtype=complex)
        self.sigma = np.zeros(0)  # growth rates of the basis' modes, 1/s
        self.sigma_max = 0.0  # the largest, >= 0
        self.unstable = np.zeros(0, dtype=bool)
        self.any_unstable = False
        self.dropped = 0

    def amplitudes_m(self) -> FloatArray:
        """The peak rim amplitude of every mode now (m)."""
        return self.basis.amplitudes_m(self.z) if self.basis is not None else self.z.real

    def unstable_amplitude_m(self) -> float:
        """The largest amplitude of an unstable mode (m; 0 if none is unstable)."""
        return float(self.amplitudes_m()[self.unstable].max()) if self.any_unstable else 0.0

    def switch(self, key: CacheKey, entry: _Entry) -> None:
        """Another linear system: the physical state carries over exactly (projected on
        the new basis' kept modes)."""
        new = entry.basis
        self.z = (
            np.zeros(new.size, dtype=complex)
            if self.basis is None
            else new.from_state(self.basis.to_state(self.z))
        )
        self.basis, self.key, self.propagator = new, key, entry.propagator
        self.sigma = new.eigenvalues.real
        self.unstable = self.sigma > 0
        self.sigma_max = max(float(self.sigma.max(initial=0.0)), 0.0)
        self.any_unstable = bool(self.unstable.any())
        self.dropped = new.dropped

    def advance(self, u: FloatArray, n: int, decay: FloatArray | None) -> FloatArray:
        """Integrate ``n`` samples under the held forces ``u``; the probe displacements."""
        assert self.propagator is not None
        y, self.z = self.propagator.advance(self.z, u, n, decay)
        return y


class _Forcing:
    """The forces (turbulence at fixed points, the cut during cuts) and the saturating
    nonlinearity's extra decay per block."""

    def __init__(self, cfg: SimConfig, rng: np.random.Generator) -> None:
        self.hold = cfg.force_hold_samples
        self.noise = HeldNoise(rng, cfg.excitation_points + 1)
        self.rms_idle = np.full(cfg.excitation_points + 1, cfg.excitation_force_rms_n)
        self.rms_idle[-1] = 0.0
        self.rms_cut = self.rms_idle.copy()
        self.rms_cut[-1] = cfg.cut_force_rms_n
        inf = math.isinf(cfg.saturation_amplitude_m)
        self.beta = 0.0 if inf else cfg.nonlinear_damping_1_s_m2

    def take(self, n: int, cutting: bool) -> FloatArray:
        """The held force values of a block of ``n`` samples."""
        return self.noise.take(-(-n // self.hold), self.rms_cut if cutting else self.rms_idle)

    def decay(self, modes: _ModalState, block_s: float) -> FloatArray | None:
        """Each mode's extra decay over the block (1/s), None when all are negligible."""
        amps = modes.amplitudes_m()
        beta = self.beta
        if not (beta > 0 and amps.size):
            return None
        # the decay of a mode is at most beta a^2 max(1, e^(2 sigma T)): only the modes
        # where that reaches the threshold need the exact rate
        bound = beta * math.exp(2.0 * modes.sigma_max * block_s)
        if bound * float(amps.max()) ** 2 < 0.999 * NONLINEAR_MIN_RATE_1_S:
            return None
        idx = np.flatnonzero(bound * amps * amps >= 0.999 * NONLINEAR_MIN_RATE_1_S)
        rate = landau_decay_1_s(modes.sigma[idx], amps[idx], beta, block_s)
        rate[rate < NONLINEAR_MIN_RATE_1_S] = 0.0
        if not rate.any():
            return None
        decay = np.zeros(amps.size)
        decay[idx] = rate
        return decay


class _Readout:
    """What the probes read: the displacement plus 1x runout (rotor angle integrated from
    the achieved speed), white noise, clipping to the range, scripted faults."""

    def __init__(self, sim: Simulator, rng: np.random.Generator) -> None:
        cfg = sim.config
        self.rng = rng
        self.n_p = len(sim.probes)
        self.lo, self.hi = np.float32(-cfg.probe_range_m), np.float32(cfg.probe_range_m)
        self.noise_rms = np.float32(cfg.probe_noise_rms_m)
        self.faults = (
            FaultInjector(sim.probes, cfg.probe_faults, cfg.probe_range_m)
            if cfg.probe_faults
            else None
        )
        self.runout = (
            Runout(
                sim.probes,
                cfg.runout_amplitude_m,
                cfg.runout_phase_rad,
                sim.model.geometry.outer_radius_m,
            )
            if cfg.runout_amplitude_m > 0
            else None
        )
        self.rotor = 0.0

    def read(
        self, y: FloatArray, tau: FloatArray, s0: float, s1: float, t0: float, t1: float
    ) -> npt.NDArray[np.float32]:
        """The probe samples (float32, probes x samples) of a block from ``t0`` to ``t1``
        (s), sample times ``t0 + tau``, the speed going from ``s0`` to ``s1`` (rpm)."""
        w0 = rad_s_from_rpm(s0)
        alpha = (rad_s_from_rpm(s1) - w0) / (t1 - t0)
        if self.runout is not None:
            y += self.runout(self.rotor + tau * (w0 + 0.5 * alpha * tau))
        self.rotor = (self.rotor + (t1 - t0) * (w0 + 0.5 * alpha * (t1 - t0))) % (2 * np.pi)
        y32 = y.astype(np.float32)
        if self.noise_rms > 0:
            noise = self.rng.standard_normal((self.n_p, y.shape[1]), dtype=np.float32)
            noise *= self.noise_rms
            y32 += noise
        np.clip(y32, self.lo, self.hi, out=y32)
        if self.faults is not None:
            self.faults.apply(y32, t0 + tau)
        return y32


class _SpeedSamples:
    """The speed samples (at ``speed_rate_hz``, before the run's end ``t_end`` s) of the
    blocks integrated so far, waiting to be emitted in stamp order with the frames."""

    def __init__(self, sim: Simulator, t_end: float) -> None:
        self.sim = sim
        self.fs = sim.config.sample_rate_hz
        self.rate = sim.config.speed_rate_hz
        self.next = 0
        last = math.ceil(t_end * self.rate) - 1  # index of the last sample < t_end
        while last >= 0 and last / self.rate >= t_end:
            last -= 1
        self.last = last
        self.pending: deque[SpeedSample] = deque()

    def add_block(self, end_sample: int, s0: float, s1: float, t0: float, t1: float) -> None:
        """The samples up to the block's end (sample index ``end_sample``), the speed
        linear from ``s0`` at ``t0`` to ``s1`` at ``t1`` (rpm, s)."""
        j_hi = min(math.ceil(end_sample * self.rate / self.fs) - 1, self.last)
        if j_hi >= self.next:
            slope = (s1 - s0) / (t1 - t0)
            self.pending.extend(
                SpeedSample(self.sim._stamp(j, self.rate), s0 + slope * (j / self.rate - t0))
                for j in range(self.next, j_hi + 1)
            )
            self.next = j_hi + 1

    def until(self, stamp_ns: int) -> Iterator[SpeedSample]:
        """The pending samples stamped at or before ``stamp_ns``."""
        pending = self.pending
        while pending and pending[0].stamp_ns <= stamp_ns:
            yield pending.popleft()

    def rest(self) -> Iterator[SpeedSample]:
        yield from self.pending
        self.pending.clear()


class _Framer:
    """Cuts the probe samples into frames of ``samples_per_frame`` and emits each with the
    speed samples due before it."""

    def __init__(self, sim: Simulator) -> None:
        self.sim = sim
        self.fs = sim.config.sample_rate_hz
        self.frame_len = sim.config.samples_per_frame
        self.frame = np.empty((len(sim.probes), self.frame_len), dtype=np.float32)
        self.fill = 0
        self.first = 0  # sample index of the frame's first sample

    def _frames(self, stamp: int, length: int) -> list[ProbeFrameData]:
        fs, frame = self.fs, self.frame
        return [
            ProbeFrameData(p.probe_id, stamp, fs, p.radius_m, p.angle_rad, frame[i, :length].copy())
            for i, p in enumerate(self.sim.probes)
        ]

    def push(self, y32: npt.NDArray[np.float32], speeds: _SpeedSamples) -> Iterator[SimEvent]:
        """A block's samples: every frame it completes, after the speed samples due."""
        n, pos, frame_len = y32.shape[1], 0, self.frame_len
        while pos < n:
            k = min(frame_len - self.fill, n - pos)
            self.frame[:, self.fill : self.fill + k] = y32[:, pos : pos + k]
            self.fill += k
            pos += k
            if self.fill == frame_len:
                stamp = self.sim._stamp(self.first, self.fs)
                yield from speeds.until(stamp)
                yield from self._frames(stamp, frame_len)
                self.first += frame_len
                self.fill = 0
        if speeds.pending:
            yield from speeds.until(self.sim._stamp(self.first, self.fs))

    def flush(self, speeds: _SpeedSamples) -> Iterator[SimEvent]:
        """The last, partial frame and the remaining speed samples."""
        if self.fill:
            stamp = self.sim._stamp(self.first, self.fs)
            yield from speeds.until(stamp)
            yield from self._frames(stamp, self.fill)
        yield from speeds.rest()
