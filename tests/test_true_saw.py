"""The monitor against a saw that is not its model (``sim --true-disk``).

The true saw is the default disk with a rim 3 K hotter than the eye (quadratic): its first
flutter zone lies about 7 % lower than the nominal map's, so at 2290 rpm the nominal map
says "127 rpm below the nearest zone" while the real saw flutters. The monitor, given only
the nominal disk, must not keep reading OK there; the nominal saw at the same speed must
not raise an alarm. The zone positions come from the solver's map of each disk.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from disk_flutter_ros.bag import PROJECT_METADATA, read_metadata
from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.diskfile import DEFAULT_DISK_RESOURCE, load_disk
from disk_flutter_ros.solver.prestress import hot_rim

CLI = str(Path(sys.executable).with_name("disk-flutter"))
SPEED_RPM = 2290.0


@pytest.fixture(scope="module")
def true_disk(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from importlib import resources

    base = load_disk()
    g = base.geometry
    rim = hot_rim(g.inner_radius_m, g.outer_radius_m, 3.0)
    text = resources.files("disk_flutter_ros.data").joinpath(DEFAULT_DISK_RESOURCE).read_text()
    text += (
        "\n[thermal]\n"
        f"radii_m = {list(rim.radii_m)}\n"
        f"temperature_rise_k = {list(rim.temperature_rise_k)}\n"
    )
    path = tmp_path_factory.mktemp("true_saw") / "hot_rim.toml"
    path.write_text(text)
    return path


def _first_zone(model) -> tuple[float, float]:
    z = min((z for z in compute_map(model, max_rpm=2600.0).zones), key=lambda z: z.start_rpm)
    return z.start_rpm, z.end_rpm


def test_the_speed_is_in_the_true_zone_and_outside_the_nominal_one(true_disk: Path) -> None:
    nominal = _first_zone(load_disk())
    true = _first_zone(load_disk(true_disk))
    assert true[0] < SPEED_RPM < true[1]
    assert nominal[0] - 50 > SPEED_RPM


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    p = subprocess.run([CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return p


@pytest.mark.parametrize("saw", ["true", "nominal"])
def test_monitor_given_the_nominal_disk(true_disk: Path, tmp_path: Path, saw: str) -> None:
    sim = ["sim", "--profile", f"hold {SPEED_RPM:g} 20s", "--probes", "2"]
    sim += ["--sample-rate-hz", "10000", "--seed", "1", "--out", "run.mcap"]
    if saw == "true":
        sim += ["--true-disk", str(true_disk)]
    _run(sim, tmp_path)
    meta = read_metadata(tmp_path / "run.mcap")[PROJECT_METADATA]
    assert json.loads(meta["disk_model"]) == load_disk().to_dict()  # the monitor's model
    truth = json.loads(meta["ground_truth"])
    assert ("true_disk_model" in truth) == (saw == "true")
    result = json.loads(_run(["replay", "run.mcap", "--json"], tmp_path).stdout)
    states = [(e["t_s"], e["state"]) for e in result["events"]]
    alarms = [t for t, s in states if s in ("FLUTTER", "LOCKED_IN")]
    if saw == "true":
        # the real saw flutters where the model says stable: not OK for long
        assert alarms and alarms[0] < 12.0, states
        assert states[-1][1] in ("FLUTTER", "LOCKED_IN"), states
    else:
        assert not alarms, states
        assert states[-1][1] == "OK", states
    assert np.isfinite([t for t, _ in states]).all()
