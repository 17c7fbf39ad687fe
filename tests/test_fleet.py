"""disk-flutter fleet on a real Dask cluster: a scheduler and two workers started as
separate processes on loopback (the dask CLI), a worker killed mid-job, a damaged bag, the
results against a serial replay bag for bag, the stiffness trend against the solver's modes
of the simulated true saw, a resumed run on a LocalCluster, and fleet without dask."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

pytest.importorskip("distributed")

from fleet_support import BIN, COMPARED, ENV

from disk_flutter_ros.bag import PROJECT_METADATA, read_metadata
from disk_flutter_ros.fleet.demo import simulate_fleet
from disk_flutter_ros.fleet.task import analyse_bag
from disk_flutter_ros.replay.run import replay

from rosproc import REPO


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    """3 saws x 2 shifts of 10 s bags; saw3 6 % softer (E) in shift 2; saw2's shift 2 cut."""
    from disk_flutter_ros.solver.analysis import compute_map
    from disk_flutter_ros.solver.diskfile import load_disk

    root = tmp_path_factory.mktemp("fleet")
    bags = simulate_fleet(
        root / "bags", saws=3, shifts=2, duration_s=10.0, drift_saw="saw3", damaged=("saw2", 2)
    )
    map_file = root / "map.json"
    compute_map(load_disk()).save(map_file)
    return root, bags, map_file


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A dask scheduler and two workers (no nanny: a killed worker stays dead), loopback."""
    d = tmp_path_factory.mktemp("cluster")
    sched_file = d / "scheduler.json"
    procs = [
        subprocess.Popen(
            [
                str(BIN / "dask"),
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--dashboard-address",
                "127.0.0.1:0",
                "--scheduler-file",
                str(sched_file),
            ],
            env=ENV,
            stdout=subprocess.DEVNULL,
            stderr=open(d / "scheduler.log", "w"),  # noqa: SIM115
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [
                        str(BIN / "dask"),
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--no-nanny",
                        "--host",
                        "127.0.0.1",
                        "--name",
                        f"w{i}",
                        "--no-dashboard",
                    ],
                    env=ENV,
                    stdout=subprocess.DEVNULL,
                    stderr=open(d / f"worker{i}.log", "w"),  # noqa: SIM115
                )
            )
        yield address, procs
    finally:
        for p in procs:  # ours, holding nothing worth a clean shutdown
            p.kill()
        for p in procs:
            p.wait(timeout=30)


def fleet_cli(*args: str, timeout: float = 180) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(BIN / "disk-flutter"), "fleet", *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
        cwd=REPO,
    )


def kill_a_worker_running_a_bag(address: str, procs: list[subprocess.Popen[str]]) -> dict:
    """Watch the scheduler; SIGKILL the first worker seen processing a bag's task."""
    from distributed import Client

    mine = {p.pid: p for p in procs[1:]}
    out: dict = {}
    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        pids = client.run(os.getpid)  # {worker address: its process id}
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not out:
            for worker, keys in client.processing().items():
                if any(str(k).startswith("bag-") for k in keys):
                    pid = pids[worker]
                    assert pid in mine, (pid, list(mine))
                    os.kill(pid, signal.SIGKILL)
                    out = {"pid": pid, "keys": [str(k) for k in keys]}
                    break
            time.sleep(0.005)
    return out


@pytest.fixture(scope="module")
def killed_run(fleet, cluster):
    """fleet --json on the scheduler (the bags given as a glob of the saws' folders) while a
    watcher SIGKILLs the first worker seen running a bag's task."""
    import threading

    root, _bags, map_file = fleet
    address, procs = cluster
    out = root / "out-cluster"
    killed: dict = {}
    watcher = threading.Thread(
        target=lambda: killed.update(kill_a_worker_running_a_bag(address, procs))
    )
    watcher.start()
    proc = fleet_cli(
        str(root / "bags" / "saw*"),
        "--scheduler",
        address,
        "--map",
        str(map_file),
        "--out",
        str(out),
        "--json",
    )
    watcher.join(timeout=150)
    return proc, killed, out


def test_fleet_on_a_scheduler_and_worker_processes_survives_a_killed_worker(
    fleet, cluster, killed_run
):
    root, bags, map_file = fleet
    address, procs = cluster
    proc, killed, out = killed_run
    assert killed, "no worker was seen running a bag"
    assert sum(p.poll() is not None for p in procs[1:]) == 1  # one worker is gone
    # the job completed: every bag has a result, the damaged one with its error (exit 1)
    assert proc.returncode == 1, proc.stderr
    doc = json.loads((out / "fleet.json").read_text())
    assert doc["scheduler"] == address
    assert [b["path"] for b in doc["bags"]] == [str(b) for b in sorted(bags)]
    by_path = {b["path"]: b for b in doc["bags"]}
    # the killed worker's bag(s) were rerun elsewhere: done by the surviving worker
    rerun = [k for k in killed["keys"] if k.startswith("bag-")]
    done_by = {b["path"]: b["worker_pid"] for b in doc["bags"]}
    assert rerun and killed["pid"] not in {done_by[str(b)] for b in bags if b.stem in rerun[0]}
    # identical to a serial replay, bag for bag
    for bag in bags:
        serial = analyse_bag(str(bag), str(map_file))
        got = by_path[str(bag)]
        for key in COMPARED:
            assert got[key] == serial[key], (bag.name, key)
    # the damaged bag is reported (file and byte), not fatal; the others are clean
    cut = by_path[str(root / "bags" / "saw2" / "saw2_shift2.mcap")]
    assert cut["errors"] and "saw2_shift2.mcap" in cut["errors"][0]
    assert "byte" in cut["errors"][0]
    assert all(not b["errors"] for p, b in by_path.items() if p != cut["path"])
    assert json.loads(proc.stdout)["bags"] == [
        {k: b[k] for k in json.loads(proc.stdout)["bags"][0]} for b in doc["bags"]
    ]


def test_the_softening_saw_is_flagged_by_the_change_its_true_model_predicts(fleet, killed_run):
    """saw3's true saw is 6 % softer in shift 2: the measured frequency change at the
    reference speed matches the solver's modes of the true vs the nominal model there (an
    independent path: the solver's eigenvalues, not the simulated spectra), within 0.5 %
    of frequency; the other saws are steady."""
    from disk_flutter_ros.solver.eigen import mode_set, rad_s_from_rpm
    from disk_flutter_ros.solver.model import DiskModel
    from disk_flutter_ros.solver.system import assemble

    root, bags, map_file = fleet
    proc, _killed, _out = killed_run
    assert proc.returncode == 1, proc.stderr
    doc = json.loads(proc.stdout)
    assert set(doc) >= {"scheduler", "workers", "bags", "saws"}
    keys = {"path", "saw", "shift", "message_counts", "worst_state", "zones_entered", "errors"}
    assert all(keys <= set(b) for b in doc["bags"])
    shifts = {b["path"]: b["shift"] for b in doc["bags"]}
    cut = str(root / "bags" / "saw2" / "saw2_shift2.mcap")
    assert shifts.pop(cut) == "unknown"  # cut before its first complete chunk: no time
    assert sorted(set(shifts.values())) == ["2026-12-16/1", "2026-12-16/2"]
    assert doc["bags"][0]["message_counts"]["/saw1/probes"]["analysed"] == 200
    saws = doc["saws"]
    assert sorted(saws) == ["saw1", "saw2", "saw3"]
    assert not saws["saw1"]["drifting"] and abs(saws["saw1"]["frequency_change"]) < 0.005
    assert saws["saw2"]["frequency_change"] is None  # its second bag is cut: no trend
    t = saws["saw3"]
    assert t["drifting"]
    rpm = t["reference_rpm"]
    nominal = DiskModel.from_dict(
        json.loads(read_metadata(bags[-1])[PROJECT_METADATA]["disk_model"])
    )
    truth = json.loads(read_metadata(bags[-1])[PROJECT_METADATA]["ground_truth"])
    true = DiskModel.from_dict(
        {
            **nominal.to_dict(),
            "material": {
                **nominal.to_dict()["material"],
                "youngs_modulus_pa": truth["true_youngs_modulus_pa"],
            },
        }
    )

    from disk_flutter_ros.solver.flutter_map import FlutterMap

    def freqs(model):  # the modes at the reference speed, by frequency
        return mode_set(assemble(model), rad_s_from_rpm(rpm)).freq_hz

    f_nom, f_true = freqs(nominal), freqs(true)
    lines = {ln.label: ln.freq_hz for ln in FlutterMap.load(map_file).predicted_lines(rpm)}
    index = [int(np.argmin(np.abs(f_nom - lines[k]))) for k in t["lines"]]
    found = [(k, lines[k], float(f_nom[i])) for i, k in zip(index, t["lines"], strict=True)]
    assert all(abs(f / want_hz - 1) < 2e-3 for _k, want_hz, f in found), (rpm, found)
    predicted = sorted(f_true[i] / f_nom[i] - 1.0 for i in index)
    want = (
        predicted[len(predicted) // 2]
        if len(predicted) % 2
        else sum(predicted[len(predicted) // 2 - 1 : len(predicted) // 2 + 1]) / 2
    )
    assert want < -0.01
    assert math.isclose(t["frequency_change"], want, abs_tol=0.005), (t, predicted)


def test_a_local_cluster_run_then_a_resumed_run_keeps_the_results_done(fleet, cluster, tmp_path):
    """The default LocalCluster (loopback), then the same --out again (here on the running
    scheduler): the bag not touched is kept, the touched one is analysed again."""
    _root, bags, map_file = fleet
    address, _procs = cluster
    out = tmp_path / "out"
    one = [str(b) for b in bags if b.parent.name == "saw1"]
    first = fleet_cli(*one, "--workers", "1", "--map", str(map_file), "--out", str(out), "--json")
    assert first.returncode == 0, first.stderr
    d1 = json.loads(first.stdout)
    kept1 = json.loads((out / "fleet.json").read_text())  # everything, the tasks' costs too
    assert d1["scheduler"].startswith("tcp://127.0.0.1:") and d1["workers"] == 1
    assert "dashboard" in first.stderr
    # touch one bag: only that one is analysed again
    os.utime(bags[0], ns=(time.time_ns(), time.time_ns()))
    again = fleet_cli(*one, "--scheduler", address, "--map", str(map_file), "--out", str(out))
    assert again.returncode == 0, again.stderr
    assert "2 bags (1 kept from" in again.stdout
    d2 = json.loads((out / "fleet.json").read_text())
    assert [b["worst_state"] for b in d2["bags"]] == [b["worst_state"] for b in d1["bags"]]
    rows = (out / "fleet.csv").read_text().splitlines()
    assert rows[0].startswith("saw,shift,path") and len(rows) == 3
    assert "Fleet flutter report" in (out / "index.html").read_text()
    # The local cluster's workers run without dask's MALLOC_TRIM_THRESHOLD_ (driver.py): with
    # it every large array is a fresh mmap, 6000-8000 page faults for one of these bags
    # against a few hundred in a plain process (the first bag of a worker also loads the map)
    faults = [b["analysis_page_faults"] for b in kept1["bags"]]
    if min(faults) >= 0:  # counted per thread (Linux)
        serial = analyse_bag(one[1], str(map_file))["analysis_page_faults"]
        assert min(faults) < max(3000, 3 * serial), (faults, serial)


def test_the_worker_settings_for_a_cluster_are_those_of_the_local_cluster():
    """docs/fleet-dask.yaml (for the workers of a cluster) holds the local cluster's
    settings, and dask reads it to the same values."""
    import dask
    import yaml

    from disk_flutter_ros.fleet.driver import LOCAL_CLUSTER_CONFIG

    doc = yaml.safe_load((REPO / "docs" / "fleet-dask.yaml").read_text())
    with dask.config.set(doc):
        for key, value in LOCAL_CLUSTER_CONFIG.items():
            assert dask.config.get(key) == value, key
    flat = {}

    def walk(prefix, node):
        for k, v in node.items():
            if isinstance(v, dict):
                walk(f"{prefix}{k}.", v)
            else:
                flat[f"{prefix}{k}"] = v

    walk("", doc)
    assert flat == LOCAL_CLUSTER_CONFIG


def test_fleet_without_dask_says_what_to_install(tmp_path, monkeypatch, capsys):
    from disk_flutter_ros.cli import main

    monkeypatch.setitem(sys.modules, "dask", None)  # an import of it fails, as uninstalled
    monkeypatch.setitem(sys.modules, "distributed", None)
    assert main(["fleet", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "disk_flutter_ros[fleet]" in err
    assert "Traceback" not in err


def test_fleet_names_a_path_that_matches_nothing(tmp_path, capsys):
    from disk_flutter_ros.cli import main

    assert main(["fleet", str(tmp_path / "nope*"), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "DIR_OR_GLOB" in err and "nope*" in err and err.count("\n") == 1


def test_replay_of_several_bags_gives_one_run_each(fleet, tmp_path, capsys):
    """replay A B: per-bag results under "bags", each equal to replaying that bag alone;
    one report folder each."""
    _root, bags, map_file = fleet
    from disk_flutter_ros.cli import main

    a, b = str(bags[0]), str(bags[2])
    code = main(
        ["replay", a, b, "--map", str(map_file), "--json", "--report", str(tmp_path / "rep")]
    )
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert [r["bags"] for r in d["bags"]] == [[a], [b]]
    from disk_flutter_ros.solver.flutter_map import FlutterMap

    fmap = FlutterMap.load(map_file)
    for run in d["bags"]:
        alone = replay(run["bags"], fmap).to_dict()
        assert run["events"] == alone["events"]
        assert run["message_counts"] == alone["message_counts"]
        assert run["duration_s"] == alone["duration_s"] < 10.5  # not the two merged
    for name in ("saw1_shift1", "saw2_shift1"):
        assert (tmp_path / "rep" / name / "index.html").is_file()


def test_replay_chains_the_split_files_of_one_recording(fleet, tmp_path):
    """A recording split into rec_0.mcap and rec_1.mcap (rosbag2's names, the same project
    metadata), given in reverse order: one run, chained in time order, with exactly the
    events and counts of the unsplit bag."""
    from disk_flutter_ros.bag import BagReader, BagWriter
    from disk_flutter_ros.replay.run import recording_runs
    from disk_flutter_ros.solver.flutter_map import FlutterMap

    _root, bags, map_file = fleet
    src = bags[0]
    meta = read_metadata(src)[PROJECT_METADATA]
    msgs = list(BagReader(src).raw_messages())
    half = len(msgs) // 2
    parts = [tmp_path / "rec_0.mcap", tmp_path / "rec_1.mcap"]
    for path, chunk in zip(parts, (msgs[:half], msgs[half:]), strict=True):
        with BagWriter(path, {PROJECT_METADATA: meta}) as w:
            for m in chunk:
                w.write_raw(m.topic, m.type_name, m.data, m.log_time_ns)
    runs = recording_runs([parts[1], parts[0], bags[1]])
    assert runs == [[parts[0], parts[1]], [bags[1]]]
    fmap = FlutterMap.load(map_file)
    whole = replay([src], fmap).to_dict()
    chained = replay(runs[0], fmap).to_dict()
    assert chained["events"] == whole["events"]
    assert chained["message_counts"] == whole["message_counts"]
    assert chained["duration_s"] == whole["duration_s"]


def test_fleet_names_a_scheduler_it_cannot_use(fleet, tmp_path, capsys):
    from disk_flutter_ros.cli import main

    root, _bags, _map = fleet
    args = ["fleet", str(root / "bags"), "--scheduler", "nonsense://x", "--out", str(tmp_path)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert "--scheduler = 'nonsense://x': cannot connect" in err and err.count("\n") == 1


def test_a_bag_of_another_disk_than_the_map_is_reported_as_a_map_mismatch(fleet):
    import dataclasses

    from disk_flutter_ros.fleet.task import _map_mismatch
    from disk_flutter_ros.solver.flutter_map import FlutterMap

    _root, bags, map_file = fleet
    fmap = FlutterMap.load(map_file)
    assert _map_mismatch(str(bags[0]), fmap) == ""  # recorded on the map's own disk
    g = fmap.model.geometry
    other = dataclasses.replace(
        fmap.model, geometry=dataclasses.replace(g, thickness_m=g.thickness_m * 1.1)
    )
    err = _map_mismatch(str(bags[0]), dataclasses.replace(fmap, model=other))
    assert "MAP MISMATCH" in err and str(bags[0]) in err
