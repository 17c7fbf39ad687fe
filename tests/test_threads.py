"""The package's BLAS thread limit: in force in the CLI process and inside library calls,
released for the caller's own code when a call returns.

Each case runs in a fresh interpreter whose environment asks for OPENBLAS_NUM_THREADS=3 (a
user's own choice; OpenBLAS caps it at the machine's cores). On a one-core machine the
user's count and the package's are both 1 and the release checks cannot tell them apart:
they are skipped there.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

CLI = str(Path(sys.executable).with_name("disk-flutter"))
USER_THREADS = 3


def _env(**extra: str) -> dict[str, str]:
    env = {
        k: v
        for k, v in os.environ.items()
        if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "DISK_FLUTTER_BLAS_THREADS")
    }
    env.update(OPENBLAS_NUM_THREADS=str(USER_THREADS), **extra)
    return env


def _python(code: str, **extra: str) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        env=_env(**extra),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _user_pools(pools: list[int]) -> list[int]:
    """The user's own pools: numpy's and scipy's, more than one thread (else skip)."""
    assert len(pools) == 2 and pools[0] == pools[1], pools
    assert pools[0] <= USER_THREADS
    if pools[0] == 1:
        pytest.skip("one core: the user's thread count equals the package's")
    return pools


PRELUDE = """
import json
import numpy.linalg, scipy.linalg
from threadpoolctl import threadpool_info

def pools():
    return sorted(p["num_threads"] for p in threadpool_info() if p["user_api"] == "blas")
"""


def test_cli_process_runs_on_one_blas_thread() -> None:
    proc = subprocess.run(
        [CLI, "info", "--json"], env=_env(), capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    blas = [p for p in info["thread_pools"] if p["user_api"] == "blas"]
    assert len(blas) >= 2  # numpy's and scipy's own OpenBLAS
    assert all(p["num_threads"] == 1 for p in blas), blas
    assert info["blas_threads"] == 1


def test_cli_thread_count_setting_and_bad_value() -> None:
    ok = subprocess.run(
        [CLI, "info", "--json"],
        env=_env(DISK_FLUTTER_BLAS_THREADS="2"),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert ok.returncode == 0, ok.stderr
    assert {p["num_threads"] for p in json.loads(ok.stdout)["thread_pools"]} == {2}
    bad = subprocess.run(
        [CLI, "info"], env=_env(DISK_FLUTTER_BLAS_THREADS="zero"), capture_output=True, text=True
    )
    assert bad.returncode == 2
    assert "DISK_FLUTTER_BLAS_THREADS = 'zero'" in bad.stderr
    assert "Traceback" not in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_library_call_limits_inside_and_releases_after() -> None:
    code = (
        PRELUDE
        + """
from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.diskfile import load_disk

seen = set()
before = pools()
fmap = compute_map(load_disk(), progress=lambda done, total: seen.update(pools()),
                   max_rpm=600.0)
print(json.dumps({"before": before, "inside": sorted(seen), "after": pools()}))
"""
    )
    out = _python(code)
    user = _user_pools(out["before"])
    assert out["inside"] == [1]
    assert out["after"] == user


def test_generator_is_limited_only_while_it_computes() -> None:
    code = (
        PRELUDE
        + """
from disk_flutter_ros.threads import blas_limited, limited

@blas_limited
def gen():
    for _ in range(3):
        yield pools()
    return "done"

between = []
inside = []
for item in gen():
    inside.append(item)
    between.append(pools())
with limited():
    with limited():
        nested = pools()
    still = pools()
print(json.dumps({"inside": inside, "between": between, "nested": nested, "still": still,
                  "after": pools()}))
"""
    )
    out = _python(code)
    user = _user_pools(out["after"])
    assert out["inside"] == [[1, 1]] * 3
    assert out["between"] == [user] * 3
    assert out["nested"] == [1, 1] and out["still"] == [1, 1]


@pytest.mark.parametrize("text", ["0", "-2", "1.5", "many"])
def test_bad_thread_count_named(text: str) -> None:
    from disk_flutter_ros.errors import ConfigError
    from disk_flutter_ros.threads import ENV_VARIABLE, blas_threads

    old = os.environ.get(ENV_VARIABLE)
    os.environ[ENV_VARIABLE] = text
    try:
        with pytest.raises(ConfigError, match=ENV_VARIABLE):
            blas_threads()
    finally:
        if old is None:
            del os.environ[ENV_VARIABLE]
        else:
            os.environ[ENV_VARIABLE] = old
