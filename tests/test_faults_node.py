"""Bad messages sent to a real node process over real DDS: never OK, named, recovered.

For each group of faults a fresh node runs on the default disk's map and
tests/fault_publisher.py (a separate process) publishes a healthy saw at 1055 rpm (stable)
for 2 s, then each fault for 1 s followed by 2.5 s of good data. From the latched status
received here: no OK while the data is bad (after the time the node needs to see it), the
fault named in the status message, OK again before the next fault, and the node still
running at the end with exit code 0 on SIGINT. docs/reliability.md has the table.

Two faults hit known Monitor bugs (see docs/reliability.md): a stamp far in the future and
a probe id that was never configured; those tests check what holds and mark the missing
recovery as an expected failure, so they pass once the Monitor is fixed.
"""

from __future__ import annotations

import pytest
from test_faults_support import (
    PUBLISHER,
    assert_faults_handled,
    fault_findings,
    listener_for,
    node_args,
    read_schedule,
    statuses,
    timeline,
    wait_for_status,
)

from rosproc import processes, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial


CONTENT = ["nan", "inf", "empty", "saturated", "flat", "huge"]
RATES = ["rate_zero", "rate_nan", "rate_negative", "rate_huge", "rate_wrong", "rate_changing"]
STAMPS = ["duplicate", "out_of_order", "bad_stamp", "unconfigured_probe"]
SPEED = [
    "speed_negative",
    "speed_nan",
    "speed_absurd",
    "speed_beyond_map",
    "speed_duplicate",
    "speed_out_of_order",
]
FUTURE = ["future_stamp", "speed_future"]


@pytest.fixture(scope="module")
def map_file(default_map, tmp_path_factory):
    path = tmp_path_factory.mktemp("faults") / "map.json"
    default_map.save(path)
    return path


def run_faults(domain, faults, map_file, tmp_path, extra=None, good_s=2.5):
    """Node + fault publisher; returns (statuses, schedule) once the publisher is done."""
    env = ros_env(domain, tmp_path / "log")
    listener = listener_for(domain)
    try:
        with processes() as start:
            node_log = tmp_path / "node.log"
            node = start(node_args(map_file, extra), env, node_log)
            wait_for_status(listener, 30.0, node_log)
            first = statuses(listener)[0]
            assert first.state == "STALE", first  # no data is never OK
            sched = tmp_path / "schedule.json"
            pub_log = tmp_path / "pub.log"
            pub = start(
                [
                    PUBLISHER,
                    "/saw1",
                    "--faults",
                    ",".join(faults),
                    "--warmup-s",
                    "2.0",
                    "--bad-s",
                    "1.0",
                    "--good-s",
                    str(good_s),
                    "--schedule",
                    str(sched),
                ],
                env,
                pub_log,
            )
            budget = 10.0 + 2.0 + len(faults) * (1.0 + good_s)
            listener.spin_until(lambda: pub.poll() is not None, budget)
            assert pub.returncode == 0, pub_log.read_text()
            listener.spin_until(lambda: False, 0.3)  # the last statuses in flight
            assert node.poll() is None, "the node must keep running:\n" + node_log.read_text()
        assert node.returncode == 0, node_log.read_text()
        assert "Traceback" not in node_log.read_text(), node_log.read_text()
        return statuses(listener), read_schedule(sched)
    finally:
        listener.close()


def test_bad_probe_content_nan_inf_empty_saturated_flat_huge(map_file, tmp_path):
    sts, schedule = run_faults(92, CONTENT, map_file, tmp_path)
    assert_faults_handled(sts, schedule, CONTENT)


def test_wrong_and_changing_sample_rates(map_file, tmp_path):
    sts, schedule = run_faults(93, RATES, map_file, tmp_path)
    assert_faults_handled(sts, schedule, RATES)


def test_duplicate_out_of_order_and_bad_stamps_and_unconfigured_probe_id(map_file, tmp_path):
    """With ``max_probes`` = the expected probes, frames of an unknown id are refused."""
    sts, schedule = run_faults(94, STAMPS, map_file, tmp_path, {"monitor.max_probes": "2"})
    assert_faults_handled(sts, schedule, STAMPS)


def test_absurd_speeds_and_speed_stamps(map_file, tmp_path):
    sts, schedule = run_faults(95, SPEED, map_file, tmp_path)
    assert_faults_handled(sts, schedule, SPEED)


def test_stamps_far_in_the_future(map_file, tmp_path):
    """One probe frame, then one speed sample, stamped 1 h ahead; good data after each."""
    sts, schedule = run_faults(96, FUTURE, map_file, tmp_path)
    found = fault_findings(sts, schedule)
    t0 = schedule["faults"][0]["start_ns"]
    for name in FUTURE:
        r = found[name]
        assert r["not_ok_seen"] and r["named"], (name, r, timeline(sts, t0))
        # Refused without moving the stream's ordering: the good data after it is taken.
        assert r["recovered"], (name, r["states"], timeline(sts, t0))
    assert any("ahead of the clock: refused" in s.message for s in sts)


def test_probe_id_never_configured(map_file, tmp_path):
    """expected_probes = [p0, p1] and the default max_probes: frames from p9 must be a fault
    while they come, and the node must recover once they stop."""
    sts, schedule = run_faults(101, ["unconfigured_probe"], map_file, tmp_path)
    r = fault_findings(sts, schedule)["unconfigured_probe"]
    assert not r["ok_while_bad"] and r["recovered"], r["states"]
    assert any("probe p9: not in expected_probes (p0, p1): ignored" in s.message for s in sts)
    assert_faults_handled(sts, schedule, ["unconfigured_probe"])
