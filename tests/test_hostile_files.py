"""Hostile map and disk files (issue 18, items 13 and 14): every file is built in the test,
every command runs as its own process with an address-space limit and a timeout. Each must
end with exit code 2 and one line naming the file and the field, never a traceback.
"""

from __future__ import annotations

import json
import os

import pytest
from hostile_support import CLI, REPO, assert_clean, run_bounded

from disk_flutter_ros.errors import MapError
from disk_flutter_ros.solver.flutter_map import CONTENT_KEY, FlutterMap, content_hash

DEFAULT_TOML = (REPO / "disk_flutter_ros" / "data" / "default_disk.toml").read_text()
#: ROS domain of the node start-up cases (issue 18 tests use 40-49).
DOMAIN = 41


def one_line_exit_2(run, *words: str) -> str:
    assert_clean(run)
    assert run.code == 2, (run.code, run.text[-2000:])
    lines = [ln for ln in run.err.strip().splitlines() if "error" in ln]
    assert len(lines) == 1, run.err[-3000:]
    line = lines[0]
    assert len(line) < 800, line[:1000]
    for w in words:
        assert w in line, line
    return line


# -- 13: the map file's whole content is checked, and its zones -----------------------------
@pytest.fixture(scope="module")
def map_dict(default_map, tmp_path_factory) -> dict:
    path = tmp_path_factory.mktemp("m") / "map.json"
    default_map.save(path)
    d = json.loads(path.read_text())
    assert d[CONTENT_KEY] == content_hash(d)
    return d


def _edited(d: dict, case: str) -> dict:
    d = json.loads(json.dumps(d))
    if case == "zones_deleted":
        d["flutter_zones"] = []
    elif case == "zones_deleted_checksum_removed":
        d["flutter_zones"] = []
        del d[CONTENT_KEY]
    elif case == "nan_edge":
        d["flutter_zones"][0]["end_rpm"] = float("nan")
    elif case == "reversed_zone_checksum_recomputed":
        z = d["flutter_zones"][0]
        z["start_rpm"], z["end_rpm"] = z["end_rpm"], z["start_rpm"]
        d[CONTENT_KEY] = content_hash(d)
    elif case == "zone_beyond_the_map_checksum_recomputed":
        d["flutter_zones"][0]["end_rpm"] = 1e9
        d[CONTENT_KEY] = content_hash(d)
    elif case == "zone_kind_unknown_checksum_recomputed":
        d["flutter_zones"][0]["kind"] = "harmless"
        d[CONTENT_KEY] = content_hash(d)
    return d


MAP_EDITS = {
    "zones_deleted": f"{CONTENT_KEY} does not match the map's content",
    "zones_deleted_checksum_removed": f"no {CONTENT_KEY}",
    "nan_edge": "must be finite",
    "reversed_zone_checksum_recomputed": "needs 0 <= start_rpm < end_rpm <= max_rpm",
    "zone_beyond_the_map_checksum_recomputed": "needs 0 <= start_rpm < end_rpm <= max_rpm",
    "zone_kind_unknown_checksum_recomputed": "kind must be 'flutter' or 'divergence'",
}


@pytest.mark.parametrize("case", sorted(MAP_EDITS))
def test_an_edited_map_is_refused_on_load(case, map_dict, tmp_path):
    path = tmp_path / f"{case}.json"
    path.write_text(json.dumps(_edited(map_dict, case)))
    with pytest.raises(MapError) as err:
        FlutterMap.load(path)
    assert str(path) in str(err.value) and MAP_EDITS[case] in str(err.value), str(err.value)


def test_a_replay_on_a_map_without_its_zones_is_refused(map_dict, tmp_path):
    """Before: a map with its zones deleted was accepted, and a replay through the real
    zone never said FLUTTER. Now the replay refuses the map (exit 2, one line)."""
    path = tmp_path / "no_zones.json"
    path.write_text(json.dumps(_edited(map_dict, "zones_deleted")))
    bag = REPO / "bags" / "runup-through-zone.mcap"
    run = run_bounded([*CLI, "replay", str(bag), "--map", str(path)], timeout_s=60)
    one_line_exit_2(run, str(path), "does not match the map's content")


# -- 14: disk and map files that are not what they claim ---------------------------------
def _toml(case: str) -> bytes:
    t = DEFAULT_TOML
    if case == "nested_100k_deep":
        return ("a = " + "[" * 100_000 + "]" * 100_000 + "\n").encode()
    if case == "binary":
        return bytes(range(256)) * 40
    if case == "huge_2MB":
        return (t + "\n# " + "x" * (2 << 20) + "\n").encode()
    if case == "density_1e-300":
        return t.replace("density_kg_m3 = 7850.0", "density_kg_m3 = 1e-300").encode()
    if case == "stiffness_1e300":
        return t.replace("stiffness_n_m = 5.0e5", "stiffness_n_m = 1e300", 1).encode()
    if case == "youngs_modulus_1e300":
        return t.replace("youngs_modulus_pa = 2.0e11", "youngs_modulus_pa = 1e300").encode()
    if case == "traction_1e300":
        return t.replace("outer_traction_pa = 0.0", "outer_traction_pa = 1e300").encode()
    if case == "N40_S20_R60":
        return (
            t.replace("nodal_diameters = 8", "nodal_diameters = 40")
            .replace("nodal_circles = 3", "nodal_circles = 20")
            .replace("radial_basis_size = 18", "radial_basis_size = 60")
        ).encode()
    raise AssertionError(case)


DISK_CASES = {
    "nested_100k_deep": "TOML nested too deeply",
    "binary": "not UTF-8 text",
    "huge_2MB": "larger than 1048576 bytes",
    "density_1e-300": "material.density_kg_m3 = 1e-300: must be in [10, 100000]",
    "stiffness_1e300": "guides[0].stiffness_n_m = 1e+300: must be in [0, 1e+10]",
    "youngs_modulus_1e300": "material.youngs_modulus_pa = 1e+300: must be in [1e+06, 1e+13]",
    "traction_1e300": "edge_loads.outer_traction_pa = 1e+300: must be in",
    "N40_S20_R60": "1701 basis modes",
}


@pytest.mark.parametrize("case", sorted(DISK_CASES))
def test_hostile_disk_files_get_one_line_and_exit_2(case, tmp_path):
    disk = tmp_path / f"{case}.toml"
    disk.write_bytes(_toml(case))
    # before: RecursionError / UnicodeDecodeError / IndexError tracebacks, "none in range"
    # with exit 0, or (N = 40, S = 20, R = 60) over 300 s with no output
    run = run_bounded([*CLI, "map", "--disk", str(disk), "--quiet"], timeout_s=60)
    assert run.wall_s < 30 and run.max_rss_mb < 600, (run.wall_s, run.max_rss_mb)
    one_line_exit_2(run, DISK_CASES[case])


def _map_file(case: str, map_dict: dict) -> bytes:
    if case == "binary":
        return bytes(range(256)) * 400
    if case == "digits_100k":
        return ('{"schema": ' + "9" * 100_000 + "}").encode()
    if case == "nested_100k_deep":
        return ("[" * 100_000 + "]" * 100_000).encode()
    raise AssertionError(case)


MAP_CASES = {
    "binary": "not UTF-8 text",
    "digits_100k": "not a map file",
    "nested_100k_deep": "JSON nested too deeply",
}


@pytest.mark.parametrize("case", sorted(MAP_CASES))
def test_hostile_map_files_get_one_line_and_exit_2(case, map_dict, tmp_path):
    path = tmp_path / f"{case}.json"
    path.write_bytes(_map_file(case, map_dict))
    bag = REPO / "bags" / "steady-stable.mcap"
    run = run_bounded([*CLI, "replay", str(bag), "--map", str(path)], timeout_s=60)
    one_line_exit_2(run, str(path), MAP_CASES[case])


def test_a_fifo_as_a_disk_file_is_refused_not_opened(tmp_path):
    fifo = tmp_path / "disk.toml"
    os.mkfifo(fifo)
    run = run_bounded([*CLI, "map", "--disk", str(fifo), "--quiet"], timeout_s=30)
    one_line_exit_2(run, "not a regular file")


@pytest.mark.parametrize("which", ["map_file_binary", "disk_file_nested"])
def test_the_node_refuses_hostile_files_with_one_line(which, map_dict, tmp_path):
    from rosproc import ros_env

    if which == "map_file_binary":
        path = tmp_path / "map.json"
        path.write_bytes(_map_file("binary", map_dict))
        param, words = f"map_file:={path}", ("not UTF-8 text",)
    else:
        path = tmp_path / "disk.toml"
        path.write_bytes(_toml("nested_100k_deep"))
        param, words = f"disk_file:={path}", ("TOML nested too deeply",)
    env = ros_env(DOMAIN, tmp_path / "log")
    env["PYTHONPATH"] = str(REPO)
    run = run_bounded([*CLI, "monitor", "--ros-args", "-p", param], timeout_s=60, env=env)
    line = one_line_exit_2(run, str(path), *words)
    assert line.startswith("disk-flutter monitor: error:"), line
