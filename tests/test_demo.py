"""`disk-flutter demo`: the whole product end to end, and a clean stop on Ctrl-C."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rosproc import REPO, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial


def _children_alive(marker: str) -> list[str]:
    out = subprocess.run(["pgrep", "-af", marker], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if "pgrep" not in line]


def test_demo_runs_end_to_end_and_leaves_nothing_behind(tmp_path):
    out = tmp_path / "demo_e2e"
    t0 = time.monotonic()
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "disk_flutter_ros.cli",
            "demo",
            "--scenario",
            "runup-through-zone",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        env=ros_env(72, tmp_path / "log"),
        timeout=240,
        cwd=REPO,
    )
    took = time.monotonic() - t0
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert took < 120.0
    text = proc.stdout
    live = text.split("live run")[1].split("recorded")[0]
    # One line per change, not a flood; the states of a run-up through the zone.
    assert 3 <= live.count(" rpm ") + live.count("--- rpm") <= 40
    for state in ("APPROACHING", "FLUTTER"):
        assert state in live
    assert "report:" in text
    page = Path(text.rsplit("report:", 1)[1].strip())
    assert page.exists() and (page.parent / "campbell_overlay.png").exists()
    assert (out / "run.mcap").stat().st_size > 100_000
    assert not _children_alive(str(out))


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_demo_stops_every_process_on_ctrl_c(tmp_path):
    """Started with SIGINT ignored, as a script's background job is (Python then installs
    no KeyboardInterrupt handler: CI once ran the demo to its end through a SIGINT), the
    demo still stops every process on SIGINT."""
    out = tmp_path / "demo_int"
    proc = subprocess.Popen(
        [sys.executable, "-m", "disk_flutter_ros.cli", "demo", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=ros_env(76, tmp_path / "log"),
        cwd=REPO,
        start_new_session=True,
        preexec_fn=_ignore_sigint,
    )
    try:
        deadline = time.monotonic() + 90
        # The demo itself and its three children carry the output folder in their arguments.
        while time.monotonic() < deadline and len(_children_alive(str(out))) < 4:
            time.sleep(0.5)
        assert len(_children_alive(str(out))) >= 4, "monitor, recorder, sim not all started"
        time.sleep(2.0)
        os.kill(proc.pid, signal.SIGINT)  # what Ctrl-C sends to the foreground process
        text, _ = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        time.sleep(0.5)
        left = _children_alive(str(out))
        for line in left:  # the children have process groups of their own
            os.kill(int(line.split()[0]), signal.SIGKILL)
    assert not left, left
    assert proc.returncode == 130, text[-2000:]
    assert "interrupted" in text
