"""Support for the hostile-input tests (issue 18): a bounded child process, and MCAP files
built byte by byte (records, chunks, summaries) so that every input is made in the test.

``run_bounded`` runs a command with an address-space limit (RLIMIT_AS) and a timeout, and
returns its exit code, output, wall time and peak resident memory (from ``wait4``): a hang
or a memory blow-up is a failed test, not a stuck CI.
"""

from __future__ import annotations

import os
import resource
import selectors
import struct
import subprocess
import sys
import time
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from disk_flutter_ros.bag import BagWriter

NS = 1_000_000_000
T0 = 1_700_000_000 * NS
REPO = Path(__file__).resolve().parent.parent
CLI = [sys.executable, "-m", "disk_flutter_ros.cli"]
#: Address-space limit of a bounded child (MiB): python + numpy + scipy map about 600 MiB
#: of it before any work.
DEFAULT_MEM_MB = 1500

MAGIC = b"\x89MCAP0\r\n"
SEP = "=" * 80
SPEED_TYPE = "disk_flutter_msgs/msg/SpindleSpeed"
PROBE_TYPE = "disk_flutter_msgs/msg/ProbeFrame"


@dataclass
class Run:
    code: int
    out: str
    err: str
    wall_s: float
    max_rss_mb: float
    timed_out: bool

    @property
    def text(self) -> str:
        return self.out + self.err


def run_bounded(
    args: Sequence[str],
    *,
    mem_mb: int = DEFAULT_MEM_MB,
    timeout_s: float = 60.0,
    env: dict[str, str] | None = None,
) -> Run:
    """Run ``args`` with RLIMIT_AS = ``mem_mb`` MiB and a timeout (then SIGKILL)."""
    limit = mem_mb * 1024 * 1024

    def limits() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    child_env = dict(os.environ if env is None else env)
    child_env.setdefault("PYTHONPATH", str(REPO))
    child_env["OPENBLAS_NUM_THREADS"] = "1"
    child_env["OMP_NUM_THREADS"] = "1"
    t0 = time.monotonic()
    proc = subprocess.Popen(
        list(args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        preexec_fn=limits,
        env=child_env,
        cwd=str(REPO),
    )
    assert proc.stdout is not None and proc.stderr is not None
    out, err = bytearray(), bytearray()
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ, out)
    sel.register(proc.stderr, selectors.EVENT_READ, err)
    timed_out = False
    while sel.get_map():
        left = timeout_s - (time.monotonic() - t0)
        if left <= 0:
            timed_out = True
            proc.kill()
            break
        for key, _ in sel.select(timeout=min(left, 0.5)):
            data = os.read(key.fd, 65536)
            if not data:
                sel.unregister(key.fileobj)
            else:
                key.data.extend(data)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    wall = time.monotonic() - t0
    measured = os.environ.get("HOSTILE_MEASURE")
    if measured:  # a record of the bounds met, for docs/reliability.md
        with open(measured, "a") as f:
            f.write(
                f"{os.environ.get('PYTEST_CURRENT_TEST', '?').split(' ')[0]}\t{wall:.2f}\t"
                f"{usage.ru_maxrss / 1024.0:.0f}\t{proc.returncode}\n"
            )
    return Run(
        proc.returncode,
        out.decode(errors="replace"),
        err.decode(errors="replace"),
        wall,
        usage.ru_maxrss / 1024.0,
        timed_out,
    )


def assert_clean(run: Run, *, max_s: float | None = None, max_rss_mb: float | None = None) -> None:
    """No timeout, no traceback, and (if given) within the time and memory bounds."""
    assert not run.timed_out, f"timed out after {run.wall_s:.0f} s:\n{run.text[-2000:]}"
    assert "Traceback" not in run.text, run.text[-4000:]
    assert run.code >= 0, f"killed by signal {-run.code}:\n{run.text[-2000:]}"
    if max_s is not None:
        assert run.wall_s < max_s, f"{run.wall_s:.1f} s"
    if max_rss_mb is not None:
        assert run.max_rss_mb < max_rss_mb, f"peak RSS {run.max_rss_mb:.0f} MB"


# -- good data -----------------------------------------------------------------------------
def probe_msg(k: int, t_ns: int, probe: str = "p0", n: int = 500, rate: float = 10_000.0):
    rng = np.random.default_rng(k)
    x = 2e-6 * np.sin(2 * np.pi * 17.6 * (t_ns / NS + np.arange(n) / rate))
    samples = (x + 1e-7 * rng.standard_normal(n)).astype(np.float32)
    return {
        "header": {"stamp": {"sec": t_ns // NS, "nanosec": t_ns % NS}},
        "probe_id": probe,
        "sample_rate_hz": rate,
        "radius_m": 0.25,
        "angle_rad": 0.0,
        "samples_m": samples,
    }


def speed_msg(t_ns: int, rpm: float):
    return {"header": {"stamp": {"sec": t_ns // NS, "nanosec": t_ns % NS}}, "speed_rpm": rpm}


def write_saw(
    w: BagWriter,
    seconds: float,
    t0: int = T0,
    rpm: float = 1055.0,
    ns: str = "/saw1",
    probes: Sequence[str] = ("p0", "p1"),
) -> int:
    """A healthy saw into ``w``: speed every 25 ms, 500-sample 10 kHz frames per probe."""
    n = 0
    frames = round(seconds / 0.05)
    for k in range(frames):
        t = t0 + k * 50_000_000
        for j in (0, 1):
            ts = t + j * 25_000_000
            w.write(f"{ns}/spindle_speed", SPEED_TYPE, speed_msg(ts, rpm), ts)
            n += 1
        for p in probes:
            w.write(f"{ns}/probes", PROBE_TYPE, probe_msg(k, t, p), t + 1)
            n += 1
    return n


# -- MCAP records by hand ------------------------------------------------------------------
def s32(text: str | bytes) -> bytes:
    b = text.encode() if isinstance(text, str) else text
    return struct.pack("<I", len(b)) + b


def record(opcode: int, body: bytes, length: int | None = None) -> bytes:
    return struct.pack("<BQ", opcode, len(body) if length is None else length) + body


def header_record() -> bytes:
    return record(0x01, s32("ros2") + s32("hostile-test"))


def schema_record(sid: int, name: str, text: str, encoding: str = "ros2msg") -> bytes:
    return record(0x03, struct.pack("<H", sid) + s32(name) + s32(encoding) + s32(text))


def channel_record(cid: int, sid: int, topic: str) -> bytes:
    return record(0x04, struct.pack("<HH", cid, sid) + s32(topic) + s32("cdr") + s32(b""))


def message_record(cid: int, t_ns: int, data: bytes, seq: int = 0) -> bytes:
    return record(0x05, struct.pack("<HIQQ", cid, seq, t_ns, t_ns) + data)


def chunk_record(
    records: bytes,
    compression: str = "",
    *,
    t0: int = T0,
    t1: int = T0,
    declared_size: int | None = None,
    compressed: bytes | None = None,
    crc: int | None = None,
) -> bytes:
    """A chunk of ``records`` (compressed as named, or the given ``compressed`` bytes)."""
    if compressed is None:
        if compression == "zstd":
            import zstandard

            compressed = zstandard.ZstdCompressor().compress(records)
        elif compression == "lz4":
            import lz4.frame

            compressed = lz4.frame.compress(records)
        else:
            compressed = records
    size = len(records) if declared_size is None else declared_size
    c = zlib.crc32(records) if crc is None else crc
    body = (
        struct.pack("<QQQI", t0, t1, size, c)
        + s32(compression)
        + struct.pack("<Q", len(compressed))
        + compressed
    )
    return record(0x06, body)


def data_end() -> bytes:
    return record(0x0F, struct.pack("<I", 0))


def footer(summary_start: int = 0) -> bytes:
    return record(0x02, struct.pack("<QQI", summary_start, 0, 0))


def mcap_file(*records: bytes) -> bytes:
    """Magic, a header, the records, data end, an empty footer, magic."""
    return MAGIC + header_record() + b"".join(records) + data_end() + footer() + MAGIC


def cdr(payload: bytes) -> bytes:
    return b"\x00\x01\x00\x00" + payload
