"""Sensitivities to the saw's physical parameters (solver/parameter_sensitivity.py and
``disk-flutter sensitivity``), against central finite differences of models rebuilt from
scratch with the parameter changed (a new basis, new stresses, new matrices):

- eigenvalues: d lambda / dp from left/right eigenvectors vs the eigenvalues of the
  perturbed models;
- critical speeds: the pencil's Rayleigh-quotient derivative vs the critical speeds of the
  perturbed models (scipy's generalised eigenvalues);
- flutter-zone edges: the implicit-function derivative vs edges of the perturbed models
  found by plain bisection on the growth rate (no eigenvector, no zone finder).
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.calibration import parameter_value, with_parameter
from disk_flutter_ros.solver.critical import critical_speeds
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.eigen import eigenvalues, rad_s_from_rpm
from disk_flutter_ros.solver.model import DiskModel, EdgeLoads
from disk_flutter_ros.solver.parameter_sensitivity import (
    PARAMETERS,
    critical_speed_sensitivity,
    eigen_sensitivity,
    parameter_derivative,
    zone_edge_sensitivity,
)
from disk_flutter_ros.solver.prestress import TensioningBand, Thermal
from disk_flutter_ros.solver.system import DiskSystem, assemble

from solver_helpers import four_guides, plate

CLI = str(Path(sys.executable).with_name("disk-flutter"))

#: Central-difference steps: small enough for the curvature, large against round-off.
STEP = {
    "rim_temperature_rise_k": 0.02,
    "tensioning_eigenstrain": 2e-6,
    "youngs_modulus_pa": 2e8,
    "thickness_m": 2e-7,
    # 2e2 Pa, not 2e3: with the guide pads' correction the small saw's two (2,0) guided
    # critical speeds are 22 rpm apart and move 0.0085-0.013 rpm/Pa, so a 2e3 Pa step moves
    # one by most of the gap and the nearest root of the stepped model is the other one
    "inner_traction_pa": 2e2,
    "outer_traction_pa": 2e2,
}


def _set(model: DiskModel, name: str, value: float) -> DiskModel:
    if name == "inner_traction_pa":
        return dataclasses.replace(
            model, edge_loads=dataclasses.replace(model.edge_loads, inner_traction_pa=value)
        )
    if name == "outer_traction_pa":
        return dataclasses.replace(
            model, edge_loads=dataclasses.replace(model.edge_loads, outer_traction_pa=value)
        )
    return with_parameter(model, name, value)


def _get(model: DiskModel, name: str) -> float:
    if name == "inner_traction_pa":
        return model.edge_loads.inner_traction_pa
    if name == "outer_traction_pa":
        return model.edge_loads.outer_traction_pa
    return parameter_value(model, name)


def _real_saw(base: DiskModel) -> DiskModel:
    """A saw with every kind of stress: a temperature profile, a rolled band, edge loads."""
    return dataclasses.replace(
        base,
        thermal=Thermal((0.075, 0.2, 0.28), (0.0, 0.5, 2.0)),
        tensioning=(TensioningBand(0.2, 0.03, 1e-4),),
        edge_loads=EdgeLoads(2e5, -3e5),
    )


@pytest.fixture(scope="module")
def small_saw() -> DiskModel:
    return _real_saw(plate(guides=four_guides(2e5, 5.0), zeta=0.005, N=4, S=1))


@pytest.mark.parametrize("name", PARAMETERS)
@pytest.mark.parametrize("rpm", [700.0, 1900.0])
def test_eigenvalue_sensitivity_equals_finite_differences(
    small_saw: DiskModel, name: str, rpm: float
) -> None:
    om = rad_s_from_rpm(rpm)
    system = assemble(small_saw)
    sens = eigen_sensitivity(system, om, [parameter_derivative(system, name)])
    x0, h = _get(small_saw, name), STEP[name]
    lp = eigenvalues(assemble(_set(small_saw, name, x0 + h)), om)
    lm = eigenvalues(assemble(_set(small_saw, name, x0 - h)), om)
    checked = 0
    for lam, d in zip(sens.eigenvalues, sens.d_parameter[name], strict=True):
        if lam.imag <= 1.0:
            continue
        gap = np.sort(np.abs(sens.eigenvalues - lam))[1]
        if gap < 1.0 or gap < 50 * abs(d) * h:
            # nearly repeated (near a collision): the step moves it by more than a small
            # part of its distance to the next one, where first order does not hold
            continue
        fd = (lp[np.argmin(np.abs(lp - lam))] - lm[np.argmin(np.abs(lm - lam))]) / (2 * h)
        assert abs(fd - d) <= 2e-4 * abs(d) + 1e-9 * abs(lam) / abs(x0 or 1.0), (name, lam)
        checked += 1
    assert checked >= 8


def test_a_hot_rim_lowers_and_stiffer_steel_raises_the_low_frequencies(
    small_saw: DiskModel,
) -> None:
    system = assemble(small_saw)
    names = ["rim_temperature_rise_k", "youngs_modulus_pa"]
    sens = eigen_sensitivity(system, 0.0, [parameter_derivative(system, n) for n in names])
    low = (sens.eigenvalues.imag > 1.0) & (sens.eigenvalues.imag < 2 * math.pi * 60)
    assert low.sum() >= 4
    assert np.all(sens.d_parameter["youngs_modulus_pa"][low].imag > 0)
    # the n = 2 modes (lowest flexible) come down with the rim temperature
    lowest = np.argsort(np.where(low, sens.eigenvalues.imag, np.inf))[:2]
    assert np.all(sens.d_parameter["rim_temperature_rise_k"][lowest].imag < 0)


@pytest.mark.parametrize("name", PARAMETERS)
def test_critical_speed_sensitivity_equals_finite_differences(
    small_saw: DiskModel, name: str
) -> None:
    top = rad_s_from_rpm(3000.0)
    system = assemble(small_saw)
    crit = critical_speeds(system, top)
    assert len(crit) >= 4
    sens = critical_speed_sensitivity(system, top, [parameter_derivative(system, name)], crit)
    x0, h = _get(small_saw, name), STEP[name]
    plus = np.array([c.rpm for c in critical_speeds(assemble(_set(small_saw, name, x0 + h)), top)])
    minus = np.array([c.rpm for c in critical_speeds(assemble(_set(small_saw, name, x0 - h)), top)])
    rpms = np.array([c.rpm for c in crit])
    checked = 0
    for s in sens:
        rpm = s.critical.rpm
        if np.sort(np.abs(rpms - rpm))[1] < 1.0:  # a cos/sin pair nearly repeated
            continue
        fd = (plus[np.argmin(np.abs(plus - rpm))] - minus[np.argmin(np.abs(minus - rpm))]) / (2 * h)
        assert abs(fd - s.d_rpm[name]) <= 1e-3 * abs(s.d_rpm[name]) + 1e-6 * rpm / abs(x0 or 1.0), (
            name,
            rpm,
            fd,
            s.d_rpm[name],
        )
        checked += 1
    assert checked >= 2


def _growth(system: DiskSystem, rpm: float, f_hz: float) -> float:
    """Largest growth rate (1/s) of the eigenvalues within 2 % of ``f_hz``."""
    lam = eigenvalues(system, rad_s_from_rpm(rpm))
    near = np.abs(lam.imag / (2 * math.pi) - f_hz) <= max(1.0, 0.02 * f_hz)
    return float(lam.real[near & (lam.imag > 0)].max())


def _bisect_edge(model: DiskModel, lo: float, hi: float, f_hz: float) -> float:
    """The speed (rpm) in [lo, hi] where the growth rate near ``f_hz`` changes sign."""
    system = assemble(model)
    g_lo = _growth(system, lo, f_hz)
    assert g_lo * _growth(system, hi, f_hz) < 0
    while hi - lo > 1e-5:
        mid = 0.5 * (lo + hi)
        if (_growth(system, mid, f_hz) < 0) == (g_lo < 0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@pytest.fixture(scope="module")
def saw_zone() -> tuple[DiskModel, object]:
    """The default saw, slightly warm at the rim and lightly tensioned: its first zone."""
    model = dataclasses.replace(
        load_disk(),
        thermal=Thermal((0.075, 0.2, 0.28), (0.0, 0.1, 0.5)),
        tensioning=(TensioningBand(0.2, 0.03, 2e-5),),
    )
    fmap = compute_map(model, max_rpm=3000.0)
    return model, min(fmap.flutter_zones, key=lambda z: z.start_rpm)


@pytest.mark.parametrize("name", PARAMETERS)
def test_zone_edge_sensitivity_equals_finite_differences(saw_zone, name: str) -> None:
    model, zone = saw_zone
    system = assemble(model)
    start, end = zone_edge_sensitivity(system, zone, [parameter_derivative(system, name)])
    assert start is not None and end is not None
    x0 = _get(model, name)
    for edge, f_hz, rpm in (
        (start, zone.start_frequency_hz, zone.start_rpm),
        (end, zone.end_frequency_hz, zone.end_rpm),
    ):
        assert abs(edge.rpm - rpm) < 0.2  # the map's edge, put exactly on sigma = 0
        d = edge.d_rpm[name]
        h = 1.5 / abs(d)  # a step that moves the edge by about 1.5 rpm
        moved = []
        for s in (1.0, -1.0):
            centre = edge.rpm + s * 1.5 * math.copysign(1.0, d)
            moved.append(
                _bisect_edge(_set(model, name, x0 + s * h), centre - 1.0, centre + 1.0, f_hz)
            )
        fd = (moved[0] - moved[1]) / (2 * h)
        assert fd == pytest.approx(d, rel=2e-3), (name, rpm, fd, d)


def test_cli_sensitivity_json_keys(tmp_path: Path) -> None:
    disk = tmp_path / "saw.toml"
    from importlib import resources

    from disk_flutter_ros.solver.diskfile import DEFAULT_DISK_RESOURCE

    text = resources.files("disk_flutter_ros.data").joinpath(DEFAULT_DISK_RESOURCE).read_text()
    text += "\n[[tensioning]]\nradius_m = 0.2\nwidth_m = 0.03\neigenstrain = 1.0e-4\n"
    disk.write_text(text)
    p = subprocess.run(
        [CLI, "sensitivity", "--disk", str(disk), "--rpm", "1500", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert set(d["parameters"]) == set(PARAMETERS)
    e = d["eigenvalues"][0]
    assert {"label", "freq_hz", "growth_rate_1_s", "edge_load_power_w"} <= set(e)
    assert set(e["per_parameter"]["rim_temperature_rise_k"]) == {
        "d_freq_hz_per_k",
        "d_growth_rate_1_s_per_k",
    }
    assert "d_rpm_per_pa" in d["critical_speeds"][0]["per_parameter"]["youngs_modulus_pa"]
    z = d["flutter_zones"][0]["per_parameter"]["tensioning_eigenstrain"]
    assert set(z) == {"d_start_rpm_per_strain", "d_end_rpm_per_strain"}
    # a hot rim moves the first zone down (the physics)
    first = min(d["flutter_zones"], key=lambda z: z["start_rpm"])
    assert first["per_parameter"]["rim_temperature_rise_k"]["d_start_rpm_per_k"] < 0
