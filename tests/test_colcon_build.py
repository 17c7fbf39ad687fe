"""``colcon build`` from the repository root builds both ROS 2 packages (disk_flutter_msgs and
disk_flutter_ros) into a fresh install space, the node runs from there, and the launch files
start the executables the install space has.

colcon comes from PyPI into a venv of its own (colcon-core needs setuptools < 80, the ROS
wheels' venv has a newer one); the ROS 2 wheels and their CMake files come from the project
venv (made by ``make install``), as ``AMENT_PREFIX_PATH``. The source is a copy of the
repository's tracked files: a clean checkout, without .venv or build folders. ``launch`` and
``launch_ros`` are not installable here, so the launch files are checked by parsing them.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import venv
from pathlib import Path

import pytest

from rosproc import REPO, Listener, processes, ros_env

COLCON = (
    "colcon-core",
    "colcon-ros",
    "colcon-cmake",
    "colcon-python-setup-py",
    "colcon-defaults",
    "colcon-recursive-crawl",
)
EXECUTABLES = ("monitor", "sim", "record", "dashboard")
DOMAIN = 69
PY = f"python{sys.version_info.major}.{sys.version_info.minor}"


@pytest.fixture(scope="module")
def install_space(tmp_path_factory: pytest.TempPathFactory) -> Path:
    tmp = tmp_path_factory.mktemp("colcon")
    tool = tmp / "colcon-venv"
    venv.create(tool, with_pip=True)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    pip = subprocess.run(
        [str(tool / "bin" / "python"), "-m", "pip", "install", "-q", *COLCON],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if pip.returncode != 0:
        pytest.skip(f"colcon cannot be installed here: {pip.stderr.strip()[-300:]}")
    src = tmp / "src"
    src.mkdir()
    files = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout.split(b"\0")
    tar = subprocess.run(
        ["tar", "-cf", "-", "--null", "-T", "-"],
        cwd=REPO,
        input=b"\0".join(f for f in files if f and (REPO / f.decode()).exists()),
        capture_output=True,
        check=True,
    ).stdout
    subprocess.run(["tar", "-xf", "-"], cwd=src, input=tar, check=True)
    prefix = Path(sys.prefix)
    env.update(AMENT_PREFIX_PATH=str(prefix), CMAKE_PREFIX_PATH=str(prefix))
    build = subprocess.run(
        [
            str(tool / "bin" / "colcon"),
            *("--log-base", str(tmp / "log"), "build", "--merge-install"),
            *("--build-base", str(tmp / "build"), "--install-base", str(tmp / "install")),
            "--cmake-args",
            f"-DPython3_EXECUTABLE={sys.executable}",
            f"-DPYTHON_EXECUTABLE={sys.executable}",
            "-DBUILD_TESTING=OFF",
        ],
        cwd=src,  # the repository root: colcon_defaults.yaml names both packages
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert build.returncode == 0, build.stdout[-3000:] + build.stderr[-3000:]
    for package in ("disk_flutter_msgs", "disk_flutter_ros"):
        assert f"Finished <<< {package}" in build.stdout, build.stdout[-2000:]
    return tmp / "install"


def test_both_packages_installed_where_ros_tools_look(install_space: Path) -> None:
    share = install_space / "share"
    index = share / "ament_index" / "resource_index" / "packages"
    assert (index / "disk_flutter_ros").is_file() and (index / "disk_flutter_msgs").is_file()
    assert (share / "disk_flutter_ros" / "package.xml").is_file()
    assert (share / "disk_flutter_ros" / "config" / "monitor_params.yaml").is_file()
    for exe in EXECUTABLES:
        path = install_space / "lib" / "disk_flutter_ros" / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    site = install_space / "lib" / PY / "site-packages"
    assert (site / "disk_flutter_msgs" / "msg" / "_flutter_status.py").is_file()
    assert sorted(p.name for p in (site / "disk_flutter_ros" / "msg").glob("*.msg")) == sorted(
        p.name for p in (REPO / "msg_schemas" / "msg").glob("*.msg")
    )


def test_node_runs_from_the_install_space(install_space: Path, tmp_path: Path) -> None:
    from disk_flutter_ros.ros import qos

    env = ros_env(DOMAIN, tmp_path / "log")
    site = install_space / "lib" / PY / "site-packages"
    env["PYTHONPATH"] = str(site)
    env["LD_LIBRARY_PATH"] = os.pathsep.join(
        [str(install_space / "lib"), env.get("LD_LIBRARY_PATH", "")]
    )
    where = subprocess.run(
        [
            sys.executable,
            "-c",
            "import disk_flutter_ros, disk_flutter_msgs.msg as m;"
            "print(disk_flutter_ros.__file__); print(m.__file__)",
        ],
        env=env,
        cwd=tmp_path,  # not the checkout: its disk_flutter_ros would come first
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert where.returncode == 0, where.stderr
    assert all(line.startswith(str(site)) for line in where.stdout.split()), where.stdout
    from disk_flutter_msgs.msg import FlutterStatus

    listener = Listener(DOMAIN)
    topic = "/saw7/flutter_status"
    listener.subscribe(FlutterStatus, topic, qos.LATCHED)
    exe = install_space / "lib" / "disk_flutter_ros" / "monitor"
    try:
        with processes() as start:
            start([str(exe), "--ros-args", "-r", "__ns:=/saw7"], env, tmp_path / "node.log")
            first = listener.wait_for_first(topic, 60.0, tmp_path / "node.log")
            assert first.state == "STALE" and first.saw_id == "saw1"
    finally:
        listener.close()


def _launch_nodes(path: Path) -> list[dict[str, object]]:
    """The keyword arguments (constants only) of every ``Node(...)`` call in a launch file,
    with ``PACKAGE`` resolved from the module's constant."""
    tree = ast.parse(path.read_text(), filename=str(path))
    consts = {
        t.id: n.value.value
        for n in tree.body
        if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)
        for t in n.targets
        if isinstance(t, ast.Name)
    }
    nodes = []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw: dict[str, object] = {}
            for k in call.keywords:
                if isinstance(k.value, ast.Constant):
                    kw[str(k.arg)] = k.value.value
                elif isinstance(k.value, ast.Name) and k.value.id in consts:
                    kw[str(k.arg)] = consts[k.value.id]
            nodes.append(kw)
    return nodes


@pytest.mark.parametrize("name", ["monitor.launch.py", "mill.launch.py"])
def test_launch_files_start_installed_executables(install_space: Path, name: str) -> None:
    path = install_space / "share" / "disk_flutter_ros" / "launch" / name
    assert path.read_text() == (REPO / "launch" / name).read_text()
    tree = ast.parse(path.read_text())
    assert any(
        isinstance(f, ast.FunctionDef) and f.name == "generate_launch_description"
        for f in tree.body
    )
    nodes = _launch_nodes(path)
    assert nodes, f"{name}: no Node(...)"
    for kw in nodes:
        assert kw["package"] == "disk_flutter_ros"
        exe = install_space / "lib" / "disk_flutter_ros" / str(kw["executable"])
        assert exe.is_file(), exe
