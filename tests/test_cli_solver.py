"""The disk-flutter map / modes command lines: the JSON contracts others rely on."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}


def run(*args, check=True):
    proc = subprocess.run(
        [sys.executable, "-m", "disk_flutter_ros.cli", *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=300,
    )
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


@pytest.fixture(scope="module")
def map_json(tmp_path_factory):
    out = tmp_path_factory.mktemp("map")
    proc = run("map", "--json", "--out", str(out / "map.json"), "--plot", str(out / "c.png"))
    return json.loads(proc.stdout), out, proc


def test_map_json_has_the_contract_keys(map_json):
    d, out, proc = map_json
    for key in (
        "natural_frequencies_hz",
        "critical_speeds_rpm",
        "flutter_zones",
        "interlacing",
        "disk",
        "warnings",
    ):
        assert key in d
    assert d["natural_frequencies_hz"]["0,0"] == 0.0
    assert d["natural_frequencies_hz"]["2,0"] > 10.0
    assert {"n", "s", "rpm"} <= set(d["critical_speeds_rpm"][0])
    z = d["flutter_zones"][0]
    assert {"start_rpm", "end_rpm", "modes", "frequency_hz", "max_growth_rate_1_s"} <= set(z)
    assert {"first_critical_rpm", "bound_rpm", "constraints", "holds"} <= set(d["interlacing"])
    assert d["disk"]["geometry"]["thickness_m"] == 0.0017
    assert (out / "map.json").stat().st_size > 1000
    assert (out / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert proc.stderr == ""  # no progress bar when stderr is not a terminal


def test_flags_override_the_disk_file():
    d = json.loads(
        run("map", "--json", "--rpm-max", "2000", "--thickness-m", "0.002", "--no-guides").stdout
    )
    assert d["disk"]["geometry"]["thickness_m"] == 0.002
    assert d["disk"]["guides"] == []
    assert d["flutter_zones"] == []
    assert any("rigid-body" in w for w in d["warnings"])
    d = json.loads(
        run(
            "map",
            "--json",
            "--rpm-max",
            "2000",
            "--guide",
            "0.26,0,1e5",
            "--guide",
            "0.26,120,1e5",
            "--guide",
            "0.26,240,1e5",
        ).stdout
    )
    assert [g["angle_deg"] for g in d["disk"]["guides"]] == [0.0, 120.0, 240.0]
    assert d["interlacing"]["constraints"] == 3


def test_modes_json_lists_labelled_eigenvalues():
    d = json.loads(run("modes", "--rpm", "1800", "--json", "--no-guides").stdout)
    labels = {m["label"] for m in d["modes"]}
    assert {"FW(2,0)", "RW(2,0)", "BW(3,0)"} <= labels
    assert any(m["zero_mode"] for m in d["modes"])


def test_bad_input_gives_a_clear_error_and_exit_code_2(tmp_path):
    proc = run("map", "--thickness-m", "-1", check=False)
    assert proc.returncode == 2
    assert "geometry.thickness_m = -1.0" in proc.stderr
    proc = run("map", "--disk", str(tmp_path / "nope.toml"), check=False)
    assert proc.returncode == 2 and "nope.toml" in proc.stderr
    proc = run("modes", "--rpm", "100", "--guide", "1,2", check=False)
    assert proc.returncode == 2 and "--guide" in proc.stderr


def test_example_disk_file_in_repo_is_valid():
    example = Path(__file__).parent.parent / "examples" / "disk_3_guides.toml"
    d = json.loads(run("map", "--json", "--disk", str(example), "--rpm-max", "2500").stdout)
    assert d["disk"]["name"].startswith("example")
    # an example to copy is a saw that can run: its rim load does not buckle it at rest
    assert not any("statically unstable at rest" in w for w in d["warnings"]), d["warnings"]


@pytest.mark.parametrize("value", ["-1", "x", "1.5"])
def test_sim_wait_for_subscribers_must_be_a_count(value):
    proc = run("sim", "--ros", "--wait-for-subscribers", value, check=False)
    assert proc.returncode == 2
    assert f"--wait-for-subscribers: '{value}': must be a whole number >= 0" in proc.stderr
