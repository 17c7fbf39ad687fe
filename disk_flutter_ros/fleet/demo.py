"""A simulated mill for ``make fleet-demo``, the fleet tests and the benchmark.

``saws`` saws, each recorded over ``shifts`` shifts (one bag per saw and shift, starting at
06:00 UTC and every ``SHIFT_HOURS`` after), holding the steady-stable speed of the default
disk. Every bag records the NOMINAL disk model (what the mill's map is made from), while the
simulated "true saw" of ``drift_saw`` gets softer shift by shift (Young's modulus lowered by
``drift_per_shift`` per shift: a stand-in for lost tension until the tensioning stresses are
modelled). One bag (``damaged``: saw and shift) is cut short after writing, as a bag of a
recorder killed mid-write would be.

    python -m disk_flutter_ros.fleet.demo OUT_DIR [--saws 4] [--shifts 2] [--duration-s 8]
"""

from __future__ import annotations

import argparse
import calendar
import dataclasses
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..errors import DiskFlutterError
from ..vocabulary import NS_PER_S

#: The first shift starts at this time (UTC): 2026-12-16 06:00.
FIRST_SHIFT_S = calendar.timegm((2026, 12, 16, 6, 0, 0, 0, 0, 0))
SHIFT_HOURS = 8.0


def simulate_fleet(
    out_dir: str | Path,
    saws: int = 4,
    shifts: int = 2,
    duration_s: float = 8.0,
    drift_saw: str | None = "saw4",
    drift_per_shift: float = 0.06,
    damaged: tuple[str, int] | None = ("saw3", 2),
    seed: int = 1,
    sample_rate_hz: float = 10000.0,
) -> list[Path]:
    """Write the bags (``out_dir/<saw>/<saw>_shift<k>.mcap``); returns their paths.

    The Young's modulus of ``drift_saw``'s true saw in shift k (1-based) is the nominal one
    times ``(1 - drift_per_shift) ** (k - 1)``.
    """
    from ..sim import SimConfig, Simulator, build_scenario, default_probes, parse_profile
    from ..sim.to_bag import run_metadata, write_sim_bag
    from ..solver.analysis import compute_map
    from ..solver.diskfile import load_disk

    nominal = load_disk()
    fmap = compute_map(nominal)
    scenario = build_scenario("steady-stable", fmap)
    rpm = scenario.profile.segments[0].start_rpm
    profile = parse_profile(f"hold {rpm:.3f} {duration_s:g}s")
    probes = default_probes(nominal)[:2]
    paths = []
    for i in range(1, saws + 1):
        saw = f"saw{i}"
        for k in range(1, shifts + 1):
            factor = (1.0 - drift_per_shift) ** (k - 1) if saw == drift_saw else 1.0
            true = dataclasses.replace(
                nominal,
                material=dataclasses.replace(
                    nominal.material,
                    youngs_modulus_pa=nominal.material.youngs_modulus_pa * factor,
                ),
            )
            start_s = FIRST_SHIFT_S + (k - 1) * SHIFT_HOURS * 3600 + 60 * i
            config = dataclasses.replace(
                SimConfig(), start_ns=int(start_s * NS_PER_S), sample_rate_hz=sample_rate_hz
            )
            run_seed = seed + 100 * i + k
            sim = Simulator(true, probes=probes, config=config, seed=run_seed)
            path = Path(out_dir) / saw / f"{saw}_shift{k}.mcap"
            truth: dict[str, Any] = {
                "profile": profile.to_text(),
                "true_youngs_modulus_pa": true.material.youngs_modulus_pa,
                "youngs_modulus_factor": factor,
            }

            meta = {
                **run_metadata(nominal, "fleet-demo", config, run_seed, truth),
                "saw_id": saw,
            }
            write_sim_bag(path, sim.run(profile), f"/{saw}", saw, meta.copy, overwrite=True)
            if damaged == (saw, k):
                data = path.read_bytes()
                path.write_bytes(data[: int(len(data) * 0.6)])
            paths.append(path)
    return paths


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m disk_flutter_ros.fleet.demo")
    p.add_argument("out", metavar="OUT_DIR")
    p.add_argument("--saws", type=int, default=4)
    p.add_argument("--shifts", type=int, default=2)
    p.add_argument("--duration-s", type=float, default=8.0)
    args = p.parse_args(argv)
    from ..threads import limit_process

    try:
        limit_process()
        paths = simulate_fleet(args.out, args.saws, args.shifts, args.duration_s)
    except DiskFlutterError as exc:
        sys.stderr.write(f"fleet demo: error: {exc}\n")
        return 2
    sys.stderr.write(f"fleet demo: {len(paths)} bags in {args.out}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
