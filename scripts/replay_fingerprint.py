"""Fingerprint of what replay says at every update of every bag in a folder.

    python scripts/replay_fingerprint.py BAG_DIR OUT_JSON

Each bag is replayed on the map ``disk-flutter replay`` would use; every Assessment's
stamp, state, level, message, speed, advice, dominant frequency and amplitude go into one
SHA-256 per bag. Run it before and after a refactoring and diff the two files: equal
hashes mean the same states at every update.
"""

import hashlib
import json
import sys
from pathlib import Path

from disk_flutter_ros.cli import build_parser, replay_map
from disk_flutter_ros.replay import replay


def fingerprint(bag: Path) -> dict:
    args = build_parser().parse_args(["replay", str(bag)])
    fmap, _ = replay_map(args, str(bag))
    rows = []

    def obs(a):
        r = a.recommendation
        advice = [repr(r.recommended_rpm), r.direction]
        rows.append([a.stamp_ns, a.state.value, int(a.level), a.message, repr(a.speed_rpm)])
        rows[-1] += [*advice, repr(a.dominant_freq_hz), repr(a.amplitude_m)]

    replay([bag], fmap, observer=obs)
    h = hashlib.sha256(json.dumps(rows).encode()).hexdigest()
    return {"updates": len(rows), "sha256": h, "states": sorted({r[1] for r in rows})}


out = {}
for bag in sorted(Path(sys.argv[1]).glob("*.mcap")):
    out[bag.name] = fingerprint(bag)
    print(bag.name, out[bag.name]["updates"], out[bag.name]["sha256"][:16], flush=True)
Path(sys.argv[2]).write_text(json.dumps(out, indent=1))
