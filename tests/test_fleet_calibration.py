"""disk-flutter fleet --calibrate-fit: each bag's parameters fitted to its own peaks, the
trend per saw flagging a saw whose true disk changed between shifts, the same numbers as
disk-flutter calibrate (and replay --calibrate-fit within their std), results without the
flag unchanged and results reused only with the same options."""

from __future__ import annotations

import csv
import json
import math
import subprocess

import pytest

pytest.importorskip("distributed")

from fleet_support import BIN, COMPARED, ENV

from disk_flutter_ros.fleet.calibration_trend import calibration_trends
from disk_flutter_ros.fleet.demo import simulate_fleet
from disk_flutter_ros.fleet.report import CSV_COLUMNS
from disk_flutter_ros.fleet.task import RESULT_VERSION, done_result, file_sha256, result_path

from rosproc import REPO

E = "youngs_modulus_pa"
#: The keys of a per-bag result without --calibrate-fit (as before the flag existed).
PLAIN_KEYS = {
    "duration_s",
    "message_counts",
    "worst_state",
    "time_in_state_s",
    "zones_entered",
    "lockins",
    "alarms",
    "worst_amplitude_m",
    "errors",
    "modes",
    "path",
    "saw",
    "shift",
    "start_ns",
    "map_sha256",
    "version",
    "worker_pid",
    "analysis_wall_s",
    "analysis_cpu_s",
    "analysis_thread_cpu_s",
    "analysis_page_faults",
    "bag_size",
    "bag_mtime_ns",
}


def cli(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN / "disk-flutter"), *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
        cwd=REPO,
    )


@pytest.fixture(scope="module")
def mill(tmp_path_factory):
    """2 saws x 2 shifts of 10 s; saw2's true saw 6 % lower in E in shift 2. Runs fleet
    without the flag, then with it, on one --out (a LocalCluster of 2 workers each)."""
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    root = tmp_path_factory.mktemp("fleetcal")
    bags = simulate_fleet(
        root / "bags", saws=2, shifts=2, duration_s=10.0, drift_saw="saw2", damaged=None
    )
    map_file = root / "map.json"
    compute_map(load_disk()).save(map_file)
    out = root / "out"
    common = ("fleet", str(root / "bags"), "--workers", "2", "--map", str(map_file))
    plain = cli(*common, "--out", str(out), "--json")
    assert plain.returncode == 0, plain.stderr
    plain_kept = json.loads((out / "fleet.json").read_text())
    plain_csv = (out / "fleet.csv").read_text()
    cal = cli(*common, "--out", str(out), "--calibrate-fit", E, "--json")
    assert cal.returncode == 0, cal.stderr
    return {
        "bags": bags,
        "map": map_file,
        "out": out,
        "plain": json.loads(plain.stdout),
        "plain_kept": plain_kept,
        "plain_csv": plain_csv,
        "cal": json.loads(cal.stdout),
        "cal_kept": json.loads((out / "fleet.json").read_text()),
    }


def test_the_saw_whose_true_disk_changed_is_flagged_and_the_steady_one_is_not(mill):
    saws = mill["cal"]["saws"]
    drift = saws["saw2"]["calibration"]["parameters"][E]
    steady = saws["saw1"]["calibration"]["parameters"][E]
    assert drift["drifting"] and saws["saw2"]["calibration"]["drifting"]
    assert "DRIFTING" in drift["verdict"] and "saw filer" in drift["verdict"]
    assert not steady["drifting"] and not saws["saw1"]["calibration"]["drifting"]
    # the true change is -6 %; the 10 s fits see it within their std
    assert drift["change_relative"] == pytest.approx(-0.06, abs=3 * drift["change_std"] / 2e11)
    assert abs(steady["change_relative"]) < 0.03
    for t in (drift, steady):
        assert [p["shift"] for p in t["points"]] == sorted(p["shift"] for p in t["points"])
        assert all(p["value"] is not None and p["std"] > 0 for p in t["points"])
    # the CSV has a column per estimate and its std, the report a figure per parameter
    with open(mill["out"] / "fleet.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        assert float(r[f"calibrated_{E}"]) > 1e11 and float(r[f"calibrated_{E}_std"]) > 0
    assert (mill["out"] / f"calibration_{E}.png").stat().st_size > 1000
    page = (mill["out"] / "index.html").read_text()
    assert "Calibrated parameters per saw" in page and f"calibration_{E}.png" in page


def test_the_estimates_are_those_of_calibrate_and_of_replay_calibrate_fit(mill):
    by_path = {b["path"]: b for b in mill["cal"]["bags"]}
    bag = str(next(b for b in mill["bags"] if b.name == "saw2_shift2.mcap"))
    fleet_est = by_path[bag]["calibration"]["estimates"][E]
    got = cli("calibrate", bag, "--fit", E, "--json")
    assert got.returncode == 0, got.stderr
    ref = json.loads(got.stdout)
    # the same peaks and the same fit: the same numbers (to rounding of the eigen-solves)
    assert fleet_est["value"] == pytest.approx(ref["estimates"][E]["value"], rel=1e-6)
    assert fleet_est["std"] == pytest.approx(ref["estimates"][E]["std"], rel=1e-3)
    assert by_path[bag]["calibration"]["peaks_used"] == ref["peaks_used"]
    # the live calibration (its last 5 s window) agrees within the combined std
    live = cli("replay", bag, "--map", str(mill["map"]), "--calibrate-fit", E, "--json")
    assert live.returncode == 0, live.stderr
    last = json.loads(live.stdout)["calibration"]["final"]["estimates"][E]
    assert abs(last["value"] - fleet_est["value"]) < 3 * math.hypot(last["std"], fleet_est["std"])


def test_without_the_flag_the_results_are_unchanged(mill):
    plain, cal = mill["plain"], mill["cal"]
    plain_kept, cal_kept = mill["plain_kept"], mill["cal_kept"]
    for b in plain_kept["bags"]:
        assert set(b) == PLAIN_KEYS
    assert all("calibration" not in b for b in plain["bags"])
    assert all("calibration" not in t for t in plain["saws"].values())
    assert mill["plain_csv"].splitlines()[0] == ",".join(CSV_COLUMNS)
    # the flag adds the calibration and changes nothing of the analysis
    for p, c in zip(plain_kept["bags"], cal_kept["bags"], strict=True):
        assert p["path"] == c["path"]
        for k in COMPARED:
            assert p[k] == c[k], k
    for saw, t in plain["saws"].items():
        assert {k: v for k, v in cal["saws"][saw].items() if k != "calibration"} == t


def test_results_are_reused_only_with_the_same_calibration(mill, tmp_path):
    out, bag = mill["out"], mill["bags"][0]
    sha = file_sha256(mill["map"])
    # the run with the flag analysed every bag again (the plain results were not reused) ...
    assert all(b["calibrate_fit"] == [E] for b in mill["cal_kept"]["bags"])
    kept = done_result(out, bag, sha, (E,))
    assert kept is not None and kept["version"] == RESULT_VERSION
    # ... and its results serve only a run with the same names
    assert done_result(out, bag, sha, ()) is None
    assert done_result(out, bag, sha, ("rim_temperature_rise_k",)) is None
    assert done_result(out, bag, sha, (E, "rim_temperature_rise_k")) is None
    # a result of the layout before the flag (version 1) is reused without the flag only
    old = {k: v for k, v in kept.items() if k not in ("calibrate_fit", "calibration")}
    old["version"] = 1
    path = result_path(tmp_path, bag)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(old))
    assert done_result(tmp_path, bag, sha, ()) == old
    assert done_result(tmp_path, bag, sha, (E,)) is None


def test_an_unknown_parameter_name_is_a_usage_error_naming_the_flag(tmp_path):
    bags = tmp_path / "bags"
    bags.mkdir()
    (bags / "a.mcap").write_bytes(b"\x89MCAP0\r\n")
    got = cli("fleet", str(bags), "--out", str(tmp_path / "o"), "--calibrate-fit", "E,thickness_m")
    assert got.returncode == 2
    assert "--calibrate-fit" in got.stderr and "'E'" in got.stderr
    assert "youngs_modulus_pa" in got.stderr  # the known names
    assert not (tmp_path / "o").exists()


def _result(saw, shift, value, std, refused=None):
    cal = {"estimates": {}, "peaks_used": 0, "residual_hz_rms": None, "warnings": []}
    if refused:
        cal["refused"] = refused
    else:
        cal.update(
            estimates={E: {"value": value, "std": std, "nominal": 2e11}},
            peaks_used=20,
            residual_hz_rms=0.5,
        )
    return {
        "path": f"{saw}-{shift}.mcap",
        "saw": saw,
        "shift": shift,
        "start_ns": shift,
        "errors": [],
        "calibrate_fit": [E],
        "calibration": cal,
    }


def test_a_drift_needs_both_three_combined_std_and_the_physical_threshold():
    results = [
        # 6 % down, well resolved: drifting
        _result("a", 1, 2.00e11, 1e9),
        _result("a", 2, 1.88e11, 1e9),
        # 2 % down at 20 std: resolved but under the 3 % threshold
        _result("b", 1, 2.00e11, 1e8),
        _result("b", 2, 1.96e11, 1e8),
        # 6 % down within the scatter (std 4 %): not a measurement
        _result("c", 1, 2.00e11, 8e9),
        _result("c", 2, 1.88e11, 8e9),
        # the last bag refused: the trend runs from the first to the last estimate
        _result("d", 1, 2.00e11, 1e9),
        _result("d", 2, 1.88e11, 1e9),
        _result("d", 3, 0.0, 0.0, refused="peaks = 3: too few measured peaks"),
        # one estimate only: no trend
        _result("e", 1, 2.00e11, 1e9),
        _result("e", 2, 0.0, 0.0, refused="peaks = 0: too few measured peaks"),
    ]
    # a bag of unknown time (damaged before its first stamp) is listed last, not trended
    unknown = _result("a", 0, 1.5e11, 1e9)
    unknown["start_ns"], unknown["shift"] = -1, "unknown"
    results.insert(0, unknown)
    t = {saw: v["parameters"][E] for saw, v in calibration_trends(results, [E]).items()}
    assert t["a"]["drifting"] and t["d"]["drifting"]
    assert [p["shift"] for p in t["a"]["points"]] == [1, 2, "unknown"]
    assert t["a"]["first"] == 2.00e11 and "time unknown" in t["a"]["points"][-1]["note"]
    assert t["a"]["change_sigmas"] == pytest.approx(12e9 / math.hypot(1e9, 1e9))
    assert "6.0 % less stiff" in t["a"]["verdict"]
    assert not t["b"]["drifting"] and "under 3 %" in t["b"]["verdict"]
    assert not t["c"]["drifting"] and "scatter" in t["c"]["verdict"]
    assert t["d"]["points"][-1]["value"] is None and "refused" in t["d"]["points"][-1]["note"]
    assert t["e"]["change"] is None and not t["e"]["drifting"]
    assert t["e"]["verdict"].startswith("no trend: 1 of 2")
