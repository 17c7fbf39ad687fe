"""Benchmark: the flutter map of this tree next to another tree's (before / after), one run.

Each side runs in its own child process with ``PYTHONPATH`` set to its tree (so each
imports its own ``disk_flutter_ros``), one BLAS thread, a warm-up map first; the sides are
interleaved round by round (best of ``--repeat``), so both see the same load on a shared
machine. Prints wall and CPU seconds, the ratio, the eigen solves, and the zones and
critical speeds of both side by side (largest edge difference), per disk:

    .venv/bin/python benchmarks/bench_map_compare.py --base /tmp/old-tree [--disk F.toml ...]

``--base`` is a directory holding the other tree's ``disk_flutter_ros`` package (for
example ``git archive <commit> disk_flutter_ros | tar -x -C DIR``). ``--disk default``
(the default) is the embedded disk, with each tree's own default discretisation;
``--same-basis`` gives the base tree this tree's N, S; ``--plain`` runs this tree without
the guide pads' static correction (then both sides solve the same model: the search alone).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, sys, time, dataclasses
spec = json.loads(sys.argv[1])
from disk_flutter_ros.solver.analysis import compute_map
from disk_flutter_ros.solver.diskfile import load_disk
from disk_flutter_ros.solver.model import Discretisation
model = load_disk(spec["disk"])
if spec.get("disc"):
    model = dataclasses.replace(model, discretisation=Discretisation(*spec["disc"]))
if spec.get("plain") and hasattr(model.discretisation, "guide_static_correction"):
    plain = dataclasses.replace(model.discretisation, guide_static_correction=False)
    model = dataclasses.replace(model, discretisation=plain)
compute_map(model)
best_wall = best_cpu = float("inf")
for _ in range(spec["repeat"]):
    w0, c0 = time.perf_counter(), time.process_time()
    fmap = compute_map(model)
    best_wall = min(best_wall, time.perf_counter() - w0)
    best_cpu = min(best_cpu, time.process_time() - c0)
d = model.discretisation
conv = fmap.convergence
import disk_flutter_ros
print(json.dumps({"package": disk_flutter_ros.__file__,
    "wall_s": best_wall, "cpu_s": best_cpu, "eigen_solves": fmap.eigen_solves,
    "disc": [d.nodal_diameters, d.nodal_circles, d.radial_basis_size,
             getattr(d, "guide_static_correction", False)],
    "zones": [[z.kind, z.start_rpm, z.end_rpm, list(z.modes)] for z in fmap.zones],
    "critical_rpm": [c.rpm for c in fmap.critical_speeds],
    "convergence": None if conv is None else conv.to_dict(),
    "warnings": list(fmap.warnings),
}))
"""


def run_side(
    tree: Path, disk: str | None, disc: list[int] | None, repeat: int, plain: bool = False
) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    spec = json.dumps({"disk": disk, "disc": disc, "repeat": repeat, "plain": plain})
    # cwd = the tree: "python -c" puts the working directory first on sys.path.
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, spec],
        env=env,
        cwd=tree,
        capture_output=True,
        text=True,
        check=False,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{tree}: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def edge_difference(a: dict, b: dict) -> str:
    """Largest |edge difference| (rpm) between zones matched in order, or why not."""
    za, zb = a["zones"], b["zones"]
    if len(za) != len(zb):
        return f"zone count differs ({len(za)} vs {len(zb)})"
    kinds = all(x[0] == y[0] for x, y in zip(za, zb, strict=True))
    diff = max(
        (max(abs(x[1] - y[1]), abs(x[2] - y[2])) for x, y in zip(za, zb, strict=True)), default=0.0
    )
    modes = all(sorted(x[3]) == sorted(y[3]) for x, y in zip(za, zb, strict=True))
    return (
        f"same count, kinds {'same' if kinds else 'DIFFER'}, modes "
        f"{'same' if modes else 'differ'}, max edge diff {diff:.3f} rpm"
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", required=True, type=Path, help="tree of the other version")
    p.add_argument("--disk", action="append", help="disk TOML (repeatable; 'default')")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--rounds", type=int, default=2, help="interleaved rounds per side")
    p.add_argument("--same-basis", action="store_true", help="base uses this tree's N, S")
    p.add_argument(
        "--plain",
        action="store_true",
        help="this tree without the guides' static correction (the algorithm alone)",
    )
    args = p.parse_args()
    for disk_arg in args.disk or ["default"]:
        disk = None if disk_arg == "default" else str(Path(disk_arg).resolve())
        new: dict | None = None
        base: dict | None = None
        for _ in range(args.rounds):
            n = run_side(REPO, disk, None, args.repeat, plain=args.plain)
            b = run_side(args.base, disk, n["disc"][:3] if args.same_basis else None, args.repeat)
            base = b if base is None or b["cpu_s"] < base["cpu_s"] else base
            new = n if new is None or n["cpu_s"] < new["cpu_s"] else new
        assert base is not None and new is not None
        print(f"== {disk_arg}   (base: {base['package']}, new: {new['package']})")
        for name, r in (("base", base), ("new", new)):
            conv = r["convergence"] or {}
            print(
                f"  {name:4s}: N,S = {r['disc'][0]},{r['disc'][1]}"
                f"{' +corr' if r['disc'][3] else '      '}  wall {r['wall_s']:6.3f} s  "
                f"cpu {r['cpu_s']:6.3f} s  {r['eigen_solves']:4d} eigen solves  "
                f"{len(r['zones'])} zones  est. crit err {conv.get('critical_speed_rel_error')}  "
                f"est. edge err {conv.get('zone_edge_rel_error')}"
            )
        print(
            f"  ratio base/new: wall {base['wall_s'] / new['wall_s']:.2f}x, "
            f"cpu {base['cpu_s'] / new['cpu_s']:.2f}x"
        )
        print(f"  zones: {edge_difference(base, new)}")
        for x, y in zip(base["zones"], new["zones"], strict=False):
            print(
                f"    {x[0]:10s} {x[1]:9.2f}-{x[2]:9.2f} {'+'.join(x[3]):22s} | "
                f"{y[0]:10s} {y[1]:9.2f}-{y[2]:9.2f} {'+'.join(y[3])}"
            )
        for extra, who in (
            (base["zones"][len(new["zones"]) :], "base"),
            (new["zones"][len(base["zones"]) :], "new"),
        ):
            for z in extra:
                print(f"    only {who}: {z}")
        cb, cn = base["critical_rpm"], new["critical_rpm"]
        k = min(len(cb), len(cn))
        dc = max((abs(x - y) for x, y in zip(cb[:k], cn[:k], strict=True)), default=0.0)
        print(f"  critical speeds: {len(cb)} vs {len(cn)}, max diff {dc:.4f} rpm")
        wb, wn = set(base["warnings"]), set(new["warnings"])
        for w in sorted(wb - wn):
            print(f"  warning only base: {w[:150]}")
        for w in sorted(wn - wb):
            print(f"  warning only new:  {w[:150]}")


if __name__ == "__main__":
    main()
