"""BagWriter's direct Message records (writer._DirectMessages) against the ``mcap``
writer's own ``add_message``: the same file, byte for byte, over chunk boundaries, explicit
flushes, several channels, out-of-order log times and a bag directory."""

from __future__ import annotations

import numpy as np
import pytest

from disk_flutter_ros.bag import BagWriter, read_raw_messages, schemas
from disk_flutter_ros.bag import writer as writer_mod

SPEED = "disk_flutter_msgs/msg/SpindleSpeed"
PROBE = "disk_flutter_msgs/msg/ProbeFrame"
T0 = 1_700_000_000 * 1_000_000_000


def _write(path, direct: bool, chunk_size: int) -> None:
    rng = np.random.default_rng(3)
    with BagWriter(path, {"disk_flutter_ros": {"k": "v"}}, chunk_size=chunk_size) as w:
        if not direct:
            w._direct = None  # the mcap writer's add_message for every message
        else:
            assert w._direct is not None
        w.add_topic("/saw1/spindle_speed", SPEED)
        speed = schemas.codec(SPEED)
        for i in range(300):
            t = T0 + i * 20_000_000 + (7_000_000 if i % 17 == 5 else 0)  # some out of order
            w.write_raw(
                "/saw1/spindle_speed",
                SPEED,
                speed.encode({"speed_rpm": float(i)}),
                t,
                publish_time_ns=t + 3,
                sequence=i,
            )
            if i % 3 == 0:
                frame = {
                    "probe_id": f"p{i % 2}",
                    "sample_rate_hz": 20000.0,
                    "samples_m": rng.standard_normal(200).astype(np.float32),
                }
                w.write(f"/saw{1 + i % 2}/probes", PROBE, frame, t + 1)
            if i == 150:
                w.flush()
        w.write_raw("/saw1/spindle_speed", "disk_flutter_msgs/SpindleSpeed", speed.encode({}), T0)


@pytest.mark.parametrize("chunk_size", [1 << 20, 2000])
@pytest.mark.parametrize("name", ["bag.mcap", "bagdir"])
def test_direct_messages_write_the_same_bytes(tmp_path, chunk_size, name):
    a, b = tmp_path / "a" / name, tmp_path / "b" / name
    _write(a, direct=True, chunk_size=chunk_size)
    _write(b, direct=False, chunk_size=chunk_size)
    files_a = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*.*"))
    files_b = sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*.*"))
    assert files_a == files_b and files_a
    for rel in files_a:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel
    got = list(read_raw_messages(a))
    assert len(got) == 300 + 100 + 1


def test_direct_messages_fall_back_without_the_writer_internals(monkeypatch):
    class Other:
        pass

    assert writer_mod._DirectMessages.attach(Other()) is None  # type: ignore[arg-type]
