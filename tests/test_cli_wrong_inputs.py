"""Every wrong input gets one line and exit 2: no traceback, nothing created (issue 13).

Each case runs the real command line in a fresh folder holding a few prepared files (a
good bag, a non-MCAP file, a text file, bad disk files); afterwards the folder must hold
exactly those files again.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from disk_flutter_ros.cli import main

REPO = Path(__file__).resolve().parents[1]
GOOD_BAG = REPO / "bags" / "steady-stable.mcap"
ENV = {
    **os.environ,
    "OPENBLAS_NUM_THREADS": "1",
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
    "ROS_DOMAIN_ID": "52",
}

#: (id, arguments, text the one line must contain). {dir} is the case's folder.
CASES = [
    ("map-out-missing-dir", ["map", "--quiet", "--out", "/nonexistent/dir/map.json"],
     "--out /nonexistent/dir/map.json: folder /nonexistent/dir does not exist"),
    ("map-plot-txt", ["map", "--quiet", "--plot", "x.txt"], "--plot x.txt: unsupported file type"),
    ("map-rpm-max-neg", ["map", "--quiet", "--rpm-max", "-5"], "--rpm-max"),
    ("replay-report-file", ["replay", "b.mcap", "--report", "README.md"],
     "--report README.md: is a file, not a folder"),
    ("replay-report-proc", ["replay", "b.mcap", "--report", "/proc/nope"],
     "--report /proc/nope: folder /proc is not writable"),
    ("replay-not-mcap", ["replay", "notmcap.mcap"], "BAG notmcap.mcap: not an MCAP file"),
    ("replay-missing-bag", ["replay", "nope.mcap"], "BAG nope.mcap: no such file"),
    ("replay-map-missing", ["replay", "b.mcap", "--map", "nomap.json"], "--map nomap.json"),
    ("republish-speedup-0", ["replay", "b.mcap", "--republish", "--speedup", "0"], "--speedup"),
    ("sim-ros-speedup-0", ["sim", "--ros", "--speedup", "0"],
     "argument --speedup: invalid value '0'"),
    ("sim-ros-speedup-neg", ["sim", "--ros", "--speedup", "-1"],
     "argument --speedup: invalid value '-1'"),
    ("sim-ros-speedup-nan", ["sim", "--ros", "--speedup", "nan"], "argument --speedup"),
    ("sim-unknown-flag", ["sim", "--no-such-flag", "1", "--out", "x.mcap"],
     "unrecognized arguments: --no-such-flag 1"),
    ("sim-unknown-before-ros-args", ["sim", "--ros", "--bogus", "--ros-args", "-p", "a:=1"],
     "unrecognized arguments: --bogus"),
    ("sim-probes-0", ["sim", "--probes", "0", "--out", "x.mcap"], "--probes 0: must be 1 to 4"),
    ("sim-probes-neg", ["sim", "--probes", "-3", "--out", "x.mcap"], "--probes -3: must be 1 to 4"),
    ("sim-probes-99", ["sim", "--probes", "99", "--out", "x.mcap"], "--probes 99: must be 1 to 4"),
    ("sim-profile-too-fast", ["sim", "--profile", "hold 99999 2s", "--out", "x.mcap"],
     "--profile: 99999 rpm is above the disk's max speed 3000 rpm"),
    ("sim-out-missing-dir", ["sim", "--out", "/nonexistent/x.mcap"],
     "--out /nonexistent/x.mcap: folder /nonexistent does not exist"),
    ("sim-out-exists", ["sim", "--out", "b.mcap"],
     "--out b.mcap: exists already (--force replaces it)"),
    ("sim-sample-rate-low", ["sim", "--sample-rate-hz", "999", "--out", "x.mcap"],
     "argument --sample-rate-hz: invalid value '999'"),
    ("sim-profile-file-missing", ["sim", "--profile-file", "nope.txt", "--out", "x.mcap"],
     "--profile-file nope.txt: no such file"),
    ("record-duration-neg", ["record", "--duration", "-1", "--out", "r.mcap"],
     "argument --duration: invalid value '-1'"),
    ("record-out-exists", ["record", "--out", "b.mcap", "--duration", "1"],
     "--out b.mcap: exists already (--force replaces it)"),
    ("record-out-missing-dir", ["record", "--out", "/nonexistent/r.mcap"],
     "--out /nonexistent/r.mcap: folder /nonexistent does not exist"),
    ("modes-rpm-neg", ["modes", "--rpm", "-100"], "argument --rpm: invalid value '-100'"),
    ("modes-rpm-inf", ["modes", "--rpm", "inf"], "argument --rpm: invalid value 'inf'"),
    ("modes-rpm-nan", ["modes", "--rpm", "nan"], "argument --rpm: invalid value 'nan'"),
    ("modes-rpm-text", ["modes", "--rpm", "fast"], "argument --rpm: invalid value 'fast'"),
    ("map-ros-args", ["map", "--quiet", "--ros-args", "-p", "a:=1"], "map takes no --ros-args"),
    ("disk-unknown-key", ["map", "--quiet", "--disk", "typo_key.toml"],
     "geometry.outer_radius_mm: unknown key; did you mean 'outer_radius_m'?"),
    ("disk-unknown-section", ["map", "--quiet", "--disk", "typo_section.toml"],
     "materal: unknown section; did you mean 'material'?"),
    ("disk-missing-section", ["map", "--quiet", "--disk", "no_geometry.toml"],
     "geometry: missing section"),
]  # fmt: skip


def _prepare(d: Path) -> None:
    shutil.copy(GOOD_BAG, d / "b.mcap")
    (d / "notmcap.mcap").write_text("hello, not a bag\n")
    (d / "README.md").write_text("a file, not a folder\n")
    (d / "typo_key.toml").write_text("[geometry]\nouter_radius_mm = 3\n")
    (d / "typo_section.toml").write_text(
        "[geometry]\ninner_radius_m = 0.05\nouter_radius_m = 0.2\nthickness_m = 0.002\n"
        "[materal]\nE = 1\n"
    )
    (d / "no_geometry.toml").write_text('name = "x"\n')


def _listing(d: Path) -> dict[str, int]:
    return {str(p.relative_to(d)): p.stat().st_size for p in sorted(d.rglob("*"))}


@pytest.mark.parametrize(("args", "expected"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_wrong_input_one_line_exit_2_nothing_created(tmp_path, monkeypatch, capsys, args, expected):
    # In this process (one import for all cases): an uncaught exception would fail the test
    # as a traceback does on the command line; test_a_wrong_input_in_a_process checks
    # the real process.
    _prepare(tmp_path)
    before = _listing(tmp_path)
    monkeypatch.chdir(tmp_path)
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    lines = (out + err).splitlines()
    assert code == 2, (code, out, err)
    assert len(lines) == 1, lines
    assert "error:" in lines[0] and expected in lines[0], lines[0]
    assert _listing(tmp_path) == before, "the failed command created or changed files"
    assert not Path("/nonexistent").exists()


@pytest.mark.parametrize("case", ["sim-ros-speedup-0", "replay-report-proc", "modes-rpm-nan"])
def test_a_wrong_input_in_a_process(tmp_path, case):
    _, args, expected = next(c for c in CASES if c[0] == case)
    _prepare(tmp_path)
    before = _listing(tmp_path)
    proc = _cli(*args, cwd=tmp_path)
    lines = (proc.stdout + proc.stderr).splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and expected in lines[0], lines
    assert "Traceback" not in proc.stderr and "DGEBAL" not in proc.stderr
    assert _listing(tmp_path) == before


def _cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "disk_flutter_ros.cli", *args],
        capture_output=True,
        text=True,
        env=ENV,
        cwd=cwd,
        timeout=300,
    )


def test_sample_rate_at_the_bottom_of_its_range_works(tmp_path):
    out = tmp_path / "s.mcap"
    proc = _cli(
        "sim", "--scenario", "steady-stable", "--sample-rate-hz", "1000", "--probes", "1",
        "--out", str(out), "--json",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    counts = json.loads(proc.stdout)["message_counts"]
    assert sum(counts.values()) > 0 and out.stat().st_size > 0


def test_modes_labels_each_branch_once():
    proc = _cli("modes", "--rpm", "1500", "--json")
    assert proc.returncode == 0, proc.stderr
    labels = [m["label"] for m in json.loads(proc.stdout)["modes"] if not m["zero_mode"]]
    assert len(labels) == len(set(labels)), sorted(lab for lab in labels if labels.count(lab) > 1)
    assert sum(lab == "FW(2,0)" for lab in labels) == 1


def test_interlacing_on_a_disk_with_a_free_tilt_is_explained():
    proc = _cli("map", "--quiet", "--no-guides")
    assert proc.returncode == 0, proc.stderr
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("Interlacing"))
    assert "not informative here" in line and "free rigid-body motion" in line
    guided = _cli("map", "--quiet")
    line = next(ln for ln in guided.stdout.splitlines() if ln.startswith("Interlacing"))
    assert "not informative" not in line


def test_replay_map_of_another_disk_is_a_mismatch(tmp_path, monkeypatch, capsys, default_map):
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.model import DiskModel

    d = default_map.model.to_dict()
    d["geometry"]["thickness_m"] = 1.8e-3
    other = compute_map(DiskModel.from_dict(d))
    other.save(tmp_path / "other.json")
    default_map.save(tmp_path / "same.json")
    _prepare(tmp_path)
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["replay", "b.mcap", "--map", "other.json"])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2 and len((out + err).splitlines()) == 1, (out, err)
    assert "MAP MISMATCH" in err and other.model_sha256[:16] in err
    assert default_map.model_sha256[:16] in err
    assert main(["replay", "b.mcap", "--map", "same.json"]) == 0
    out, _ = capsys.readouterr()
    assert f"(map {default_map.model_sha256[:16]})" in out.splitlines()[0]


def test_replay_map_of_another_disk_than_a_recorded_monitor_used(tmp_path, capsys, default_map):
    """A bag made by `record` carries no disk model, but the live monitor's statuses carry
    the id of its map: `replay --map` of another disk is a MAP MISMATCH there too."""
    from disk_flutter_ros.bag import BagWriter
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.model import DiskModel
    from disk_flutter_ros.vocabulary import map_id

    d = default_map.model.to_dict()
    d["geometry"]["thickness_m"] = 1.8e-3
    other = compute_map(DiskModel.from_dict(d))
    other.save(tmp_path / "other.json")
    default_map.save(tmp_path / "same.json")
    bag = tmp_path / "recorded.mcap"
    status = {
        "header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": ""},
        "saw_id": "saw1",
        "state": "STALE",
        "map_id": map_id(default_map.model_sha256),
    }
    with BagWriter(bag) as w:
        w.write("/saw1/flutter_status", "disk_flutter_msgs/msg/FlutterStatus", status, 10**9)
        w.write("/saw1/spindle_speed", "disk_flutter_msgs/msg/SpindleSpeed", {}, 2 * 10**9)
    code = main(["replay", str(bag), "--map", str(tmp_path / "other.json")])
    _, err = capsys.readouterr()
    assert code == 2 and "MAP MISMATCH" in err and map_id(other.model_sha256) in err
    assert map_id(default_map.model_sha256) in err
    main(["replay", str(bag), "--map", str(tmp_path / "same.json")])
    _, err = capsys.readouterr()
    assert "MAP MISMATCH" not in err
