"""bags/README.md's table is generated from the bags (recorded ground truth and replay):
the committed table must be what the bags give today (issue 13)."""

from __future__ import annotations

from disk_flutter_ros.replay import bagtable

from rosproc import REPO

README = REPO / "bags" / "README.md"


def test_the_bag_table_is_what_the_bags_and_the_replay_give():
    assert bagtable.render(README) == README.read_text(), (
        "bags/README.md is out of date: run python -m disk_flutter_ros.replay.bagtable "
        "bags/README.md"
    )


def test_the_table_lists_every_bag_with_both_sequences():
    text = README.read_text()
    table = text.split(bagtable.BEGIN, 1)[1].split(bagtable.END, 1)[0]
    rows = [ln for ln in table.splitlines() if ln.startswith("| `")]
    bags = sorted(p.name for p in (REPO / "bags").glob("*.mcap"))
    assert sorted(r.split("`")[1] for r in rows) == bags
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        truth, replayed = cells[4], cells[5]
        assert truth.startswith("OK @0.0s"), r
        assert replayed.startswith("STALE @"), r  # the monitor is blind until a spectrum
