"""SimConfig / ProbeFault / Probe validation: every field, every error names it."""

from __future__ import annotations

import dataclasses
import math

import pytest

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.sim import Probe, ProbeFault, SimConfig, Simulator, default_probes

#: For every SimConfig field, values that must be rejected.
INVALID: dict[str, list[object]] = {
    "sample_rate_hz": [999.0, 1e5 + 1, math.nan, math.inf, "20k", True],
    "samples_per_frame": [0, -5, 1.5, 10_000_001, None],
    "speed_rate_hz": [0.0, -1.0, 10_001.0, math.inf],
    "start_ns": [-1, 1.0, 2**63, "0"],
    "block_duration_s": [0.0, 1e-6, 1.5, math.nan],
    "speed_resolution_rpm": [-1.0, 101.0, math.inf],
    "mode_cutoff_hz": [0.0, -1.0, math.nan, -math.inf],
    "eigen_cache_size": [0, 100_001, 2.0],
    "excitation_force_rms_n": [-0.1, math.inf, "x"],
    "excitation_points": [0, 65, 1.0],
    "excitation_bandwidth_hz": [0.0, 10_001.0, -5.0],
    "cut_force_rms_n": [-1.0, math.nan],
    "cut_radius_fraction": [0.0, 1.01, -0.5],
    "cut_angle_rad": [math.inf, math.nan, "0"],
    "saturation_amplitude_m": [0.0, -1e-3, math.nan, -math.inf],
    "lock_in_amplitude_m": [0.0, -1e-4, math.inf, "1"],
    "lock_in_release_fraction": [0.0, 1.0, 1.5],
    "drive_catch_up_rpm_s": [0.0, -10.0, math.inf],
    "runout_amplitude_m": [-1e-6, math.nan],
    "runout_phase_rad": [math.nan, math.inf],
    "probe_noise_rms_m": [-1e-9, math.inf],
    "probe_range_m": [0.0, -1.0, math.inf],
    "probe_faults": [[], (1,), (ProbeFault("p0", "melt", 1.0, 1.0),)],
    "rim_heating_k": ["hot", ((1.0,),), ((1.0, 2.0), (0.5, 3.0)), ((0.0, 200.0),)],
    "temperature_resolution_k": [-0.1, 11.0, math.nan],
}


def test_every_field_has_invalid_values():
    assert set(INVALID) == {f.name for f in dataclasses.fields(SimConfig)}


@pytest.mark.parametrize(
    ("name", "value"), [(n, v) for n, values in INVALID.items() for v in values]
)
def test_invalid_value_names_field_and_value(name, value):
    with pytest.raises(ConfigError) as info:
        SimConfig(**{name: value})
    assert info.value.field.startswith(f"sim.{name}")
    assert repr(info.value.value) in str(info.value) or name == "probe_faults"
    assert isinstance(info.value, ValueError)


def test_defaults_are_valid_and_derived_values():
    cfg = SimConfig()
    assert cfg.force_hold_samples == 5  # 20 kHz, 2 kHz bandwidth
    assert cfg.block_samples % cfg.force_hold_samples == 0
    assert cfg.block_samples == 1000  # 50 ms
    assert cfg.nonlinear_damping_1_s_m2 == pytest.approx(1 / 5e-4**2)
    assert SimConfig(lock_in_amplitude_m=None).lock_in_amplitude_m is None
    assert SimConfig(saturation_amplitude_m=math.inf).saturation_amplitude_m == math.inf
    assert SimConfig(mode_cutoff_hz=math.inf).mode_cutoff_hz == math.inf


@pytest.mark.parametrize(
    ("fault", "field"),
    [
        (ProbeFault("", "nan", 0.0, 1.0), "probe_id"),
        (ProbeFault("p0", "melt", 0.0, 1.0), "kind"),
        (ProbeFault("p0", "nan", -1.0, 1.0), "start_s"),
        (ProbeFault("p0", "nan", 0.0, 0.0), "duration_s"),
        (ProbeFault("p0", "flat", 0.0, math.nan), "duration_s"),
    ],
)
def test_probe_fault_fields(fault, field):
    with pytest.raises(ConfigError) as info:
        SimConfig(probe_faults=(fault,))
    assert info.value.field == f"sim.probe_faults[0].{field}"


def test_dict_round_trip_and_unknown_keys():
    cfg = SimConfig(sample_rate_hz=10_000.0, probe_faults=(ProbeFault("p1", "nan", 1.0, 0.5),))
    assert SimConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ConfigError, match=r"sim\.rate_hz"):
        SimConfig.from_dict({"rate_hz": 5})
    with pytest.raises(ConfigError, match=r"sim.probe_faults\[0\]"):
        SimConfig.from_dict({"probe_faults": [{"probe_id": "p0"}]})


def test_probe_validation():
    for kwargs, field in [
        ({"probe_id": "", "radius_m": 0.2, "angle_rad": 0.0}, "probe.probe_id"),
        ({"probe_id": "a", "radius_m": -0.2, "angle_rad": 0.0}, "probe a.radius_m"),
        ({"probe_id": "a", "radius_m": 0.2, "angle_rad": math.nan}, "probe a.angle_rad"),
    ]:
        with pytest.raises(ConfigError) as info:
            Probe(**kwargs)
        assert info.value.field == field


def test_default_probes_are_near_the_rim_and_clear_of_the_guides(default_model):
    probes = default_probes(default_model)
    assert [p.probe_id for p in probes] == ["p0", "p1", "p2", "p3"]
    b = default_model.geometry.outer_radius_m
    for p in probes:
        assert 0.9 * b <= p.radius_m <= b
        for g in default_model.guides:
            gap = abs((math.degrees(p.angle_rad) - g.angle_deg + 180) % 360 - 180)
            assert gap >= 15.0
    assert len({round(p.angle_rad, 6) for p in probes}) == 4
    assert default_probes() == probes  # None: the embedded default disk


def test_simulator_checks_probes_faults_and_cut_point(default_model):
    b = default_model.geometry.outer_radius_m
    with pytest.raises(ConfigError, match=r"probes\[0\].radius_m"):
        Simulator(default_model, probes=[Probe("x", b + 0.01, 0.0)])
    with pytest.raises(ConfigError, match="duplicate"):
        Simulator(default_model, probes=[Probe("x", 0.2, 0.0), Probe("x", 0.25, 1.0)])
    with pytest.raises(ConfigError, match="at least one probe"):
        Simulator(default_model, probes=[])
    with pytest.raises(ConfigError, match=r"probe_faults\[0\].probe_id"):
        Simulator(default_model, config=SimConfig(probe_faults=(ProbeFault("p9", "nan", 0, 1),)))
    with pytest.raises(ConfigError, match="cut_radius_fraction"):
        Simulator(default_model, config=SimConfig(cut_radius_fraction=0.1))
    with pytest.raises(ConfigError, match="seed"):
        Simulator(default_model, seed=-1)
