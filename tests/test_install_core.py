"""A plain ``pip install .`` (no ROS, no extras) into a fresh venv serves the analysis
commands, writes bags with the project's schemas, and the live commands say in one line what
to install.

One venv for the module (about a minute and a half: pip resolves the core dependencies with
constraints.txt, from the local pip cache when it is warm).
"""

from __future__ import annotations

import json
import os
import subprocess
import venv
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
MSG_DIR = REPO / "msg_schemas" / "msg"


def _clean_env(tmp: Path) -> dict[str, str]:
    drop = ("PYTHONPATH", "VIRTUAL_ENV", "AMENT_PREFIX_PATH", "LD_LIBRARY_PATH", "PYTHONHOME")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOG_DIR=str(tmp / "roslog"))
    return env


@pytest.fixture(scope="module")
def core(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str], Path]:
    tmp = tmp_path_factory.mktemp("core_install")
    env_dir = tmp / "venv"
    venv.create(env_dir, with_pip=True)
    env = _clean_env(tmp)
    pip = [str(env_dir / "bin" / "python"), "-m", "pip", "install", "-q"]
    proc = subprocess.run(
        [*pip, "-c", str(REPO / "constraints.txt"), str(REPO)],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    work = tmp / "work"
    work.mkdir()
    return env_dir / "bin", env, work


def _run(core: tuple[Path, dict[str, str], Path], *args: str) -> subprocess.CompletedProcess:
    bin_dir, env, work = core
    return subprocess.run(
        [str(bin_dir / "disk-flutter"), *args],
        env=env,
        cwd=work,
        capture_output=True,
        text=True,
        timeout=300,
    )


def test_no_ros_and_no_extras_installed(core: tuple[Path, dict[str, str], Path]) -> None:
    bin_dir, env, _ = core
    code = (
        "import importlib.util as u, json; "
        "print(json.dumps({m: u.find_spec(m) is not None for m in "
        "('rclpy', 'matplotlib', 'aiohttp', 'disk_flutter_ros')}))"
    )
    out = subprocess.run(
        [str(bin_dir / "python"), "-c", code], env=env, capture_output=True, text=True
    )
    assert json.loads(out.stdout) == {
        "rclpy": False,
        "matplotlib": False,
        "aiohttp": False,
        "disk_flutter_ros": True,
    }


def test_map_sim_replay_report_without_ros(core: tuple[Path, dict[str, str], Path]) -> None:
    _, _, work = core
    m = _run(core, "map", "--quiet", "--json", "--out", "map.json")
    assert m.returncode == 0, m.stderr
    fmap = json.loads(m.stdout)
    assert fmap["flutter_zones"] and fmap["critical_speeds_rpm"]
    s = _run(core, "sim", "--scenario", "steady-stable", "--probes", "1", "--out", "s.mcap")
    assert s.returncode == 0, s.stderr
    r = _run(core, "replay", "s.mcap", "--map", "map.json", "--json", "--report", "report")
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    counts = result["message_counts"]
    assert counts and all(c["analysed"] == c["present"] > 0 for c in counts.values())
    page = (work / "report" / "index.html").read_text()
    assert "Figures left out" in page and "disk_flutter_ros[plots]" in page
    assert (work / "report" / "replay.json").is_file()
    assert "Traceback" not in m.stderr + s.stderr + r.stderr


def test_bag_written_without_ros_carries_the_project_schemas(
    core: tuple[Path, dict[str, str], Path],
) -> None:
    from mcap.reader import make_reader

    _, _, work = core
    bag = work / "s.mcap"
    if not bag.exists():
        assert _run(core, "sim", "--scenario", "steady-stable", "--probes", "1", "--out", str(bag))
    with bag.open("rb") as f:
        schemas = {s.name: s.data.decode() for s in make_reader(f).get_summary().schemas.values()}
    probe = schemas["disk_flutter_msgs/msg/ProbeFrame"]
    assert probe.startswith((MSG_DIR / "ProbeFrame.msg").read_text())
    assert "MSG: std_msgs/Header" in probe


@pytest.mark.parametrize(
    "args, what",
    [
        (["monitor"], "monitor"),
        (["record", "--out", "r.mcap", "--duration", "1"], "record"),
        (["sim", "--ros", "--scenario", "steady-stable"], "sim --ros"),
        (["replay", "x.mcap", "--republish"], "replay --republish"),
        (["dashboard"], "dashboard"),
        (["demo"], "demo"),
    ],
)
def test_live_commands_say_what_to_install(
    core: tuple[Path, dict[str, str], Path], args: list[str], what: str
) -> None:
    p = _run(core, *args)
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1, p.stderr
    assert f"{what} needs ROS 2" in lines[0] and "disk_flutter_ros[ros]" in lines[0]
    assert not (core[2] / "r.mcap").exists()


def test_plot_needs_the_plots_extra(core: tuple[Path, dict[str, str], Path]) -> None:
    p = _run(core, "map", "--quiet", "--plot", "c.png")
    assert p.returncode == 2
    assert p.stderr.strip().splitlines() == [
        "disk-flutter map: error: map --plot needs matplotlib: "
        "pip install 'disk_flutter_ros[plots]'"
    ]
    assert not (core[2] / "c.png").exists()
