"""Calibration from a saw's own spectra (``disk-flutter calibrate``, solver/calibration.py).

The bag comes from a TRUE saw that is not the model: the default disk with its rim 3 K
hotter than the eye (quadratic) and Young's modulus 2 % low, held at five speeds. The
calibration starts from the nominal disk and sees only the bag. The truth is what the
simulator integrated; the reference zone is the solver's map of the true disk.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import tomllib
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from disk_flutter_ros.errors import ConfigError
from disk_flutter_ros.solver.calibration import Observation, calibrate, model_frequencies
from disk_flutter_ros.solver.diskfile import DEFAULT_DISK_RESOURCE, load_disk
from disk_flutter_ros.solver.model import DiskModel
from disk_flutter_ros.solver.prestress import hot_rim

CLI = str(Path(sys.executable).with_name("disk-flutter"))
TRUE_RIM_K = 3.0
TRUE_E_FACTOR = 0.98
PROFILE = (
    "hold 900 6s; ramp 900 1300 2s; hold 1300 6s; ramp 1300 1700 2s; hold 1700 6s; "
    "ramp 1700 2000 2s; hold 2000 6s; ramp 2000 2150 1s; hold 2150 6s"
)


def _true_model() -> DiskModel:
    base = load_disk()
    g = base.geometry
    return dataclasses.replace(
        base,
        thermal=hot_rim(g.inner_radius_m, g.outer_radius_m, TRUE_RIM_K),
        material=dataclasses.replace(
            base.material, youngs_modulus_pa=TRUE_E_FACTOR * base.material.youngs_modulus_pa
        ),
    )


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict, Path]:
    tmp = tmp_path_factory.mktemp("calibration")
    true = _true_model()
    text = resources.files("disk_flutter_ros.data").joinpath(DEFAULT_DISK_RESOURCE).read_text()
    text = text.replace(
        "youngs_modulus_pa = 2.0e11", f"youngs_modulus_pa = {true.material.youngs_modulus_pa!r}"
    )
    assert true.thermal is not None
    text += (
        f"\n[thermal]\nradii_m = {list(true.thermal.radii_m)}\n"
        f"temperature_rise_k = {list(true.thermal.temperature_rise_k)}\n"
    )
    (tmp / "true.toml").write_text(text)
    assert load_disk(tmp / "true.toml") == true
    sim = [CLI, "sim", "--true-disk", "true.toml", "--profile", PROFILE, "--probes", "2"]
    sim += ["--sample-rate-hz", "10000", "--seed", "2", "--out", "run.mcap"]
    p = subprocess.run(sim, cwd=tmp, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    cal = [CLI, "calibrate", "run.mcap", "--fit", "rim_temperature_rise_k,youngs_modulus_pa"]
    cal += ["--json", "--out", "calibrated.toml"]
    p = subprocess.run(cal, cwd=tmp, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout), tmp


def test_estimates_within_two_sigma_of_the_truth(calibrated: tuple[dict, Path]) -> None:
    result, _ = calibrated
    est = result["estimates"]
    rim, e = est["rim_temperature_rise_k"], est["youngs_modulus_pa"]
    true_e = TRUE_E_FACTOR * load_disk().material.youngs_modulus_pa
    assert abs(rim["value"] - TRUE_RIM_K) <= 2 * rim["std"], rim
    assert abs(e["value"] - true_e) <= 2 * e["std"], e
    # and the uncertainty is informative, not a wide net
    assert rim["std"] < 0.5 and e["std"] < 0.01 * true_e
    assert result["residual_hz_rms"] < 1.0 and result["peaks_used"] >= 10
    assert not [w for w in result["warnings"] if "does not describe" in w]


def test_calibrated_first_zone_within_one_percent_of_the_true_saw(
    calibrated: tuple[dict, Path],
) -> None:
    from disk_flutter_ros.solver.analysis import compute_map

    result, tmp = calibrated
    first = min(result["zones"], key=lambda z: z["start_rpm"])
    nominal = min(result["nominal_zones"], key=lambda z: z["start_rpm"])
    true = min(compute_map(_true_model()).flutter_zones, key=lambda z: z.start_rpm)
    for key, ref in (("start_rpm", true.start_rpm), ("end_rpm", true.end_rpm)):
        assert abs(first[key] - ref) <= 0.01 * ref, (key, first[key], ref)
        assert abs(nominal[key] - ref) > 0.05 * ref  # the nominal map was far off
    # the calibrated disk file is a disk file: it loads, with the fitted values
    data = tomllib.loads((tmp / "calibrated.toml").read_text())
    model = DiskModel.from_dict(data)
    est = result["estimates"]
    assert model.material.youngs_modulus_pa == pytest.approx(est["youngs_modulus_pa"]["value"])
    assert model.thermal is not None
    assert model.thermal.temperature_k(model.geometry.outer_radius_m) == pytest.approx(
        est["rim_temperature_rise_k"]["value"]
    )


def test_refuses_what_the_data_cannot_determine() -> None:
    """At rest and without guides the plate's frequencies scale exactly as E h^2 (Kirchhoff):
    E and h cannot be told apart from them, however many peaks there are."""
    model = dataclasses.replace(load_disk(), guides=())
    freqs = model_frequencies(model, [0.0])[0]
    obs = [Observation(0.0, float(f)) for f in freqs[(freqs > 5) & (freqs < 1500)]]
    assert len(obs) > 10
    with pytest.raises(ConfigError, match="youngs_modulus_pa,thickness_m"):
        calibrate(model, obs, ["youngs_modulus_pa", "thickness_m"])
    # one of them alone is determined, and exactly (the peaks are the model's own)
    one = calibrate(model, obs, ["youngs_modulus_pa"])
    est = one.estimates["youngs_modulus_pa"]
    assert est.value == pytest.approx(model.material.youngs_modulus_pa, rel=1e-6)


@pytest.mark.parametrize(
    "fit, match",
    [
        ([], "name at least one"),
        (["stiffness"], "unknown parameter"),
        (["youngs_modulus_pa", "youngs_modulus_pa"], "named twice"),
        (["tensioning_eigenstrain"], "no \\[\\[tensioning\\]\\] bands"),
    ],
)
def test_bad_fit_names(fit: list[str], match: str) -> None:
    model = load_disk()
    obs = [Observation(1000.0, float(f)) for f in np.linspace(10, 200, 12)]
    with pytest.raises(ConfigError, match=match):
        calibrate(model, obs, fit)


def test_too_few_peaks() -> None:
    with pytest.raises(ConfigError, match="too few"):
        calibrate(load_disk(), [Observation(1000.0, 50.0)], ["youngs_modulus_pa"])


def test_only_persistent_peaks_are_lines():
    """At one steady speed: two lines seen in every look (jittering by 0.05 Hz), one weaker
    line seen in a third of them, and 60 noise peaks seen once each. The lines are kept, each
    once at its median; the noise is not."""
    from disk_flutter_ros.solver.calibration import _distinct_lines

    rng = np.random.default_rng(3)
    looks = 240
    obs = [Observation(1055.0, 7.9 + rng.uniform(-0.05, 0.05)) for _ in range(looks)]
    obs += [Observation(1055.2, 35.0 + rng.uniform(-0.05, 0.05)) for _ in range(looks)]
    obs += [Observation(1054.9, 54.0 + rng.uniform(-0.05, 0.05)) for _ in range(looks // 3)]
    noise = np.linspace(12.0, 30.0, 60)  # 0.3 Hz apart: each its own cluster
    obs += [Observation(1055.0, float(f)) for f in noise]
    lines = _distinct_lines(obs, resolution_hz=0.5)
    freqs = sorted(o.freq_hz for o in lines)
    assert len(freqs) == 3
    np.testing.assert_allclose(freqs, [7.9, 35.0, 54.0], atol=0.05)
    assert all(abs(o.speed_rpm - 1055.0) <= 0.25 for o in lines)
