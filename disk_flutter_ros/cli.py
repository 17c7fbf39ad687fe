"""The ``disk-flutter`` command line: wires the solver (and later the node) together."""

from __future__ import annotations

import argparse
import contextlib
import difflib
import importlib.util
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TextIO

from .errors import ConfigError, DiskFlutterError, MissingDependencyError, UsageError, printable
from .threads import limit_process
from .vocabulary import DEFAULT_NAMESPACE, DEFAULT_SAW_ID, SCENARIO_NAMES

#: Figure formats ``map --plot`` writes (matplotlib's, by the file's suffix).
PLOT_SUFFIXES = (".png", ".svg", ".pdf")
#: The simulator's probe sampling rates (Hz) the command line accepts.
SAMPLE_RATE_RANGE_HZ = (1000.0, 100_000.0)
#: The first four bytes of every MCAP file.
MCAP_MAGIC = b"\x89MCA"


class _Parser(argparse.ArgumentParser):
    """argparse with a one-line error (no usage block): ``prog: error: ... (see --help)``."""

    def error(self, message: str) -> Any:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _number(text: str, flag: str, lo: float, hi: float = math.inf, lo_open: bool = False) -> float:
    """``text`` as a finite number in [lo, hi] (``lo_open``: > lo), else a UsageError."""
    try:
        v = float(text)
    except ValueError:
        raise UsageError(f"{flag} {text}: not a number") from None
    low_ok = v > lo if lo_open else v >= lo
    if not math.isfinite(v) or not low_ok or v > hi:
        low = f"> {lo:g}" if lo_open else f">= {lo:g}"
        rng = low if math.isinf(hi) else f"{low} and <= {hi:g}"
        raise UsageError(f"{flag} {text}: must be a finite number {rng}")
    return v


def _type(
    flag: str, lo: float, hi: float = math.inf, lo_open: bool = False
) -> Callable[[str], float]:
    """argparse type for ``flag``: a finite number in range (see :func:`_number`)."""

    def convert(text: str) -> float:
        try:
            return _number(text, flag, lo, hi, lo_open)
        except UsageError as exc:
            why = str(exc).split(": ", 1)[1]
            raise argparse.ArgumentTypeError(f"invalid value {text!r}: {why}") from None

    convert.__name__ = "number"
    return convert


def _writable_file(flag: str, path: str | None, suffixes: Sequence[str] = ()) -> None:
    """A file ``flag`` will write: its folder exists and is a folder, it is no folder."""
    if not path:
        return
    p = Path(path)
    if suffixes and p.suffix.lower() not in suffixes:
        raise UsageError(
            f"{flag} {path}: unsupported file type {p.suffix or '(none)'!r} "
            f"(use {', '.join(suffixes)})"
        )
    if p.is_dir():
        raise UsageError(f"{flag} {path}: is a folder, not a file")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or _is_pseudo_fs(parent):
        raise UsageError(f"{flag} {path}: folder {parent} is not writable")


def _is_pseudo_fs(p: Path) -> bool:
    """/proc, /sys: folders nothing can be written into (even as root)."""
    top = p.resolve().parts[1:2]
    return top in (("proc",), ("sys",))


def _output_folder(flag: str, path: str | None) -> None:
    """A folder ``flag`` will create or fill: not a file; its parent exists and is writable."""
    if not path:
        return
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{flag} {path}: is a file, not a folder")
    parent = p if p.is_dir() else (p.parent if str(p.parent) else Path("."))
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK) or _is_pseudo_fs(parent):
        raise UsageError(f"{flag} {path}: folder {parent} is not writable")


def _bag_output(flag: str, path: str, force: bool) -> None:
    """A bag to write (x.mcap or a bag folder): the folder it goes into exists, and it does
    not exist yet unless ``force`` (a bare .mcap only: a bag folder is never replaced)."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: folder {parent} does not exist (create it first)")
    if not os.access(parent, os.W_OK | os.X_OK) or _is_pseudo_fs(parent):
        raise UsageError(f"{flag} {path}: folder {parent} is not writable")
    if p.suffix == ".mcap":
        if p.is_dir():
            raise UsageError(f"{flag} {path}: is a folder, not an .mcap file")
        if p.exists() and not force:
            raise UsageError(f"{flag} {path}: exists already (--force replaces it)")
    elif p.exists() and (not p.is_dir() or any(p.iterdir())):
        raise UsageError(f"{flag} {path}: exists already and is not an empty folder")


def _bag_input(path: str) -> None:
    """A bag to read: exists; a file must be an MCAP file (a folder is a rosbag2 bag)."""
    p = Path(path)
    if not p.exists():
        raise UsageError(f"BAG {path}: no such file or folder")
    if p.is_file():
        try:
            with p.open("rb") as f:
                head = f.read(len(MCAP_MAGIC))
        except OSError as exc:
            raise UsageError(f"BAG {path}: cannot be read ({exc.strerror or exc})") from None
        if head != MCAP_MAGIC:
            raise UsageError(f"BAG {path}: not an MCAP file (a bag is x.mcap or a bag folder)")


def friendly(exc: DiskFlutterError) -> str:
    """The one-line text of ``exc`` for a person: no internal names, the nearest key
    suggested for an unknown one."""
    if isinstance(exc, ConfigError):
        m = re.match(r"unknown (key|section) \(known: \[(.*)\]\)$", exc.reason)
        if m:
            known = [k.strip().strip("'\"") for k in m.group(2).split(",")]
            known = [k for k in known if k and not k.startswith("_")]
            name = exc.field.rsplit(".", 1)[-1]
            near = difflib.get_close_matches(name, known, n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            return f"{exc.field}: unknown {m.group(1)}{hint} (known: {', '.join(known)})"
        if exc.value is None and exc.reason.startswith("missing"):
            return f"{exc.field}: {exc.reason}"
    return str(exc)


class ProgressBar:
    """A one-line progress bar on a terminal stream; silent when disabled."""

    def __init__(self, stream: TextIO, enabled: bool, label: str = "sweep") -> None:
        self.stream, self.enabled, self.label = stream, enabled, label

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        width = 30
        fill = int(width * done / max(total, 1))
        self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {done}/{total}")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


def _count(text: str) -> int:
    """argparse type: a whole number >= 0."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be a whole number >= 0")
    return value


def _add_disk_flags(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("disk (flags override the file)")
    g.add_argument("--disk", metavar="FILE", help="disk description (TOML); default: embedded")
    for flag in (
        "inner-radius-m",
        "outer-radius-m",
        "thickness-m",
        "youngs-modulus-pa",
        "poisson-ratio",
        "density-kg-m3",
    ):
        g.add_argument(f"--{flag}", type=float, metavar="X")
    g.add_argument("--no-guides", action="store_true", help="remove every guide pad")
    g.add_argument(
        "--guide",
        action="append",
        default=None,
        metavar="R_M,ANGLE_DEG,STIFFNESS_N_M",
        help="a point guide (repeatable; replaces the file's guides)",
    )
    g.add_argument(
        "--temperature-rise-k",
        metavar="R_M:RISE_K,...",
        help="radial temperature rise profile, piecewise linear (replaces the file's [thermal])",
    )
    g.add_argument(
        "--tension-band",
        action="append",
        default=None,
        metavar="R_M,WIDTH_M,EIGENSTRAIN",
        help="a roll-tensioned band (repeatable; replaces the file's [[tensioning]])",
    )


def load_model(args: argparse.Namespace, max_speed_rpm: float | None = None) -> Any:
    from .solver.diskfile import (
        Overrides,
        parse_guide,
        parse_temperature_rise,
        parse_tension_band,
        read_disk_data,
    )
    from .solver.model import DiskModel

    over = Overrides(
        inner_radius_m=args.inner_radius_m,
        outer_radius_m=args.outer_radius_m,
        thickness_m=args.thickness_m,
        youngs_modulus_pa=args.youngs_modulus_pa,
        poisson_ratio=args.poisson_ratio,
        density_kg_m3=args.density_kg_m3,
        no_guides=args.no_guides,
        guides=tuple(parse_guide(g) for g in (args.guide or [])),
        temperature_rise=(
            parse_temperature_rise(args.temperature_rise_k) if args.temperature_rise_k else ()
        ),
        tension_bands=tuple(parse_tension_band(b) for b in (args.tension_band or [])),
        max_speed_rpm=max_speed_rpm,
    )
    return DiskModel.from_dict(over.apply(read_disk_data(args.disk)))


def cmd_map(args: argparse.Namespace) -> int:
    from .solver.analysis import compute_map

    _writable_file("--out", args.out)
    _writable_file("--plot", args.plot, PLOT_SUFFIXES)
    if args.plot:
        from .plots import require_matplotlib

        require_matplotlib("map --plot")
    from .solver.cost import check_map_cost

    model = load_model(args, args.rpm_max)
    check_map_cost(model)  # a map of hours is refused with its estimate, not started
    bar = ProgressBar(sys.stderr, sys.stderr.isatty() and not args.quiet, "flutter map")
    t0 = time.perf_counter()
    fmap = compute_map(model, progress=bar)
    seconds = time.perf_counter() - t0
    if args.out:
        fmap.save(args.out)
    if args.plot:
        from .plots.campbell import plot_campbell

        plot_campbell(fmap, args.plot)
    if args.json:
        d = fmap.to_dict()
        d.pop("branches")
        d["compute_time_s"] = seconds
        json.dump(d, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(fmap.summary(seconds))
        for what, path in (("map", args.out), ("Campbell plot", args.plot)):
            if path:
                sys.stdout.write(f"{what} written to {path}\n")
    return 0


def unique_labels(ms: Any, system: Any) -> list[str]:
    """Labels of ``ms`` with each label given once.

    Where guided mixtures read as the same mode, the one with the largest share of that
    plate mode keeps the label; each other one is labelled by the strongest plate mode of
    its own that no mode has taken yet (wave type by the solver's rule: ST for n = 0, FW
    above n Omega, else RW or BW by the Krein energy sign), with its share in percent,
    e.g. ``BW(4,0) 38%``; if every plate mode it contains is taken, ``FW(6,0) #2``.
    """
    import numpy as np

    from .solver.eigen import mode_shares, wave_label

    labels = ms.labels()
    s_max = int(system.dofs.s.max())
    shares = mode_shares(system, ms.vectors)
    by_label: dict[str, list[int]] = {}
    for j, lab in enumerate(labels):
        if not ms.zero_mode[j]:
            by_label.setdefault(lab, []).append(j)
    out = list(labels)
    taken = set(labels)

    def label_of(j: int, key: int) -> str:
        return wave_label(ms, j, *divmod(key, s_max + 1))

    for lab, js in by_label.items():
        if len(js) < 2:
            continue
        key = int(ms.n[js[0]]) * (s_max + 1) + int(ms.s[js[0]])
        keep = max(js, key=lambda j: shares[key, j])
        extra = 1
        for j in js:
            if j == keep:
                continue
            total = float(shares[:, j].sum()) or 1.0
            for k in np.argsort(-shares[:, j]):
                alt = label_of(j, int(k))
                if alt not in taken:
                    out[j] = f"{alt} {100 * shares[k, j] / total:.0f}%"
                    taken.add(alt)
                    break
            else:  # every plate mode it contains has its label: the family's next branch
                extra += 1
                out[j] = f"{lab} #{extra}"
    return out


def cmd_info(args: argparse.Namespace) -> int:
    """Versions and the BLAS thread pools in force in this (CLI) process: what a bug report
    needs, and the check that the package's thread limit holds (see ``threads``)."""
    import platform

    import numpy
    import scipy
    from threadpoolctl import threadpool_info

    from . import __version__
    from .threads import blas_threads

    pools = [
        {k: pool.get(k) for k in ("internal_api", "user_api", "prefix", "version", "num_threads")}
        for pool in threadpool_info()
    ]
    info = {
        "disk_flutter_ros": __version__,
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "blas_threads": blas_threads(),
        "thread_pools": pools,
    }
    if args.json:
        sys.stdout.write(json.dumps(info) + "\n")
        return 0
    for key in ("disk_flutter_ros", "python", "numpy", "scipy", "blas_threads"):
        sys.stdout.write(f"{key:18s} {info[key]}\n")
    for pool in pools:
        sys.stdout.write(
            f"thread pool        {pool['internal_api']} {pool['version']} ({pool['prefix']}):"
            f" {pool['num_threads']} threads\n"
        )
    return 0


def cmd_modes(args: argparse.Namespace) -> int:
    from .solver.eigen import mode_set, rad_s_from_rpm
    from .solver.system import assemble

    model = load_model(args)
    system = assemble(model)
    ms = mode_set(system, rad_s_from_rpm(args.rpm))
    rows = [
        {
            "label": lab,
            "n": int(n),
            "s": int(s),
            "wave": w.value,
            "freq_hz": float(f),
            "growth_rate_1_s": float(g),
            "zero_mode": bool(z),
        }
        for lab, n, s, w, f, g, z in zip(
            unique_labels(ms, system),
            ms.n,
            ms.s,
            ms.wave,
            ms.freq_hz,
            ms.growth_rate_1_s,
            ms.zero_mode,
            strict=True,
        )
    ]
    if args.json:
        json.dump(
            {"speed_rpm": args.rpm, "modes": rows, "disk": model.to_dict()}, sys.stdout, indent=1
        )
        sys.stdout.write("\n")
    else:
        sys.stdout.write(f"{model.name} at {args.rpm:g} rpm\n")
        sys.stdout.write(f"  {'mode':12s} {'freq (Hz)':>12s} {'growth (1/s)':>14s}\n")
        for r in rows:
            flag = "  UNSTABLE" if r["growth_rate_1_s"] > 1e-6 and not r["zero_mode"] else ""
            flag += "  (rigid-body, free)" if r["zero_mode"] else ""
            sys.stdout.write(
                f"  {r['label']:12s} {r['freq_hz']:12.3f} {r['growth_rate_1_s']:14.4g}{flag}\n"
            )
    return 0


#: How ``sensitivity`` prints each parameter's derivatives: column heading, the unit of
#: the parameter per which they are shown, and its size in SI.
_SENSITIVITY_COLUMNS = {
    "rim_temperature_rise_k": ("rim dT", "K", 1.0),
    "tensioning_eigenstrain": ("tension", "1e-4", 1e-4),
    "youngs_modulus_pa": ("E", "GPa", 1e9),
    "thickness_m": ("h", "0.1 mm", 1e-4),
    "inner_traction_pa": ("p spline", "MPa", 1e6),
    "outer_traction_pa": ("p rim", "MPa", 1e6),
}


def cmd_sensitivity(args: argparse.Namespace) -> int:
    """Sensitivities of eigenvalues, critical speeds and zone edges to the saw's physical
    parameters at one speed (solver/parameter_sensitivity.py)."""
    from .solver.analysis import compute_map
    from .solver.cost import check_map_cost
    from .solver.sensitivity_report import sensitivity_report

    model = load_model(args)
    if args.rpm > model.speed.max_speed_rpm:
        raise UsageError(
            f"--rpm {args.rpm:g}: above the disk's max speed {model.speed.max_speed_rpm:g} rpm"
        )
    check_map_cost(model)
    report = sensitivity_report(compute_map(model), args.rpm, labels=unique_labels)
    if args.json:
        json.dump(report, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    names = list(report["parameters"])
    cols = [(n, report["parameters"][n]["unit"], *_SENSITIVITY_COLUMNS[n]) for n in names]
    out = sys.stdout
    out.write(f"{model.name} at {args.rpm:g} rpm\n  parameters now:")
    out.write(", ".join(f" {n} = {report['parameters'][n]['value']:.6g}" for n in names) + "\n")
    head = "".join(f" {h:>11s}" for _, _, h, _, _ in cols)
    per = "".join(f" {'/' + u:>11s}" for _, _, _, u, _ in cols)

    def row(values: list[float | None]) -> str:
        return "".join(
            f" {v * c[4]:11.4g}" if v is not None else f" {'(range end)':>11s}"
            for v, c in zip(values, cols, strict=True)
        )

    out.write(f"Eigenvalues: change of frequency (Hz)\n  {'mode':14s} {'freq Hz':>8s}{head}\n")
    out.write(f"  {'':14s} {'':8s}{per}\n")
    for e in [e for e in report["eigenvalues"] if e["freq_hz"] > 0][:12]:
        vals = [e["per_parameter"][n][f"d_freq_hz_per_{u}"] for n, u, *_ in cols]
        out.write(f"  {e['label']:14s} {e['freq_hz']:8.2f}{row(vals)}\n")
    out.write(f"Critical speeds: change (rpm)\n  {'mode':14s} {'rpm':>8s}{head}\n")
    for c in report["critical_speeds"]:
        vals = [c["per_parameter"][n][f"d_rpm_per_{u}"] for n, u, *_ in cols]
        mode = f"({c['n']},{c['s']})"
        out.write(f"  {mode:14s} {c['rpm']:8.1f}{row(vals)}\n")
    out.write(f"Flutter zone edges: change (rpm)\n  {'edge':14s} {'rpm':>8s}{head}\n")
    for z in report["flutter_zones"]:
        for edge in ("start", "end"):
            vals = [z["per_parameter"][n][f"d_{edge}_rpm_per_{u}"] for n, u, *_ in cols]
            out.write(f"  {edge:14s} {z[edge + '_rpm']:8.1f}{row(vals)}\n")
    for w in report["warnings"]:
        out.write(f"warning: {w}\n")
    return 0


def _map_for(args: argparse.Namespace, model: Any) -> Any:
    """The flutter map: --map FILE (checked against the disk) or computed for ``model``."""
    from .solver.resolve import resolve_map

    return resolve_map(getattr(args, "map", None), model, model_source="the disk given").flutter_map


def cmd_sim(args: argparse.Namespace) -> int:
    import dataclasses

    from .sim import SimConfig, Simulator, build_scenario, load_profile, parse_profile
    from .sim.probes import DEFAULT_PROBE_ANGLES_DEG

    n_default = len(DEFAULT_PROBE_ANGLES_DEG)
    if args.probes is not None and not 1 <= args.probes <= n_default:
        raise UsageError(f"--probes {args.probes}: must be 1 to {n_default} (the default probes)")
    if args.out:
        _bag_output("--out", args.out, args.force)
    if args.profile_file and not Path(args.profile_file).is_file():
        raise UsageError(f"--profile-file {args.profile_file}: no such file")
    model = load_model(args)
    profile = None
    if args.profile or args.profile_file:
        profile = parse_profile(args.profile) if args.profile else load_profile(args.profile_file)
        top = model.speed.max_speed_rpm
        if profile.max_rpm > top:
            flag = "--profile" if args.profile else "--profile-file"
            raise UsageError(
                f"{flag}: {profile.max_rpm:g} rpm is above the disk's max speed {top:g} rpm "
                "(speed.max_speed_rpm of the disk file)"
            )
    fmap = _map_for(args, model)
    physics = model
    if args.true_disk:
        from .solver.diskfile import load_disk

        physics = load_disk(args.true_disk)
    if profile is not None:
        scenario = None
        base = SimConfig()
    else:
        # the heating scenario heats the simulated saw (its truth is about that saw)
        options = {"saw": physics} if args.scenario == "heating" else {}
        scenario = build_scenario(args.scenario, fmap, **options)
        profile = scenario.profile
        base = scenario.sim_config(SimConfig())
    start_ns = 0
    if args.ros:
        from .ros.sim_publisher import clock_now_ns

        start_ns = clock_now_ns()
    over: dict[str, Any] = {"start_ns": start_ns}
    if args.sample_rate_hz is not None:
        over["sample_rate_hz"] = args.sample_rate_hz
        # The excitation is band-limited below Nyquist: at low rates the band shrinks with it.
        over["excitation_bandwidth_hz"] = min(base.excitation_bandwidth_hz, args.sample_rate_hz / 2)
    config = dataclasses.replace(base, **over)
    probes = None
    if args.probes is not None:
        from .sim import default_probes

        probes = default_probes(model)[: args.probes]
    sim = Simulator(physics, probes=probes, config=config, seed=args.seed)
    name = scenario.name if scenario is not None else "profile"
    sys.stderr.write(
        f"disk-flutter sim: {name}: {profile.to_text()} ({profile.duration_s:.1f} s)\n"
    )
    events = sim.run(profile)
    if args.ros:
        from .ros.sim_publisher import publish_live

        counts = publish_live(
            events,
            start_ns,
            args.saw_id,
            args.namespace,
            args.speedup,
            args.ros_args,
            wait_for_subscribers=args.wait_for_subscribers,
        )
    else:
        from .sim.to_bag import run_metadata, write_sim_bag

        def metadata() -> dict[str, Any]:
            truth = (
                scenario.ground_truth(sim.last_run)
                if scenario is not None
                else {"profile": profile.to_text()}
            )
            if physics is not model:  # the saw differs from the model: only the truth says so
                truth = {**truth, "true_disk_model": physics.to_dict()}
            return run_metadata(model, name, config, args.seed, truth)

        t0 = time.perf_counter()
        counts = write_sim_bag(
            args.out, events, args.namespace, args.saw_id, metadata, overwrite=args.force
        )
        wall = time.perf_counter() - t0
        sys.stderr.write(
            f"disk-flutter sim: wrote {args.out}: {sum(counts.values())} messages, "
            f"{profile.duration_s / max(wall, 1e-9):.0f}x real time\n"
        )
    if args.json:
        json.dump({"scenario": name, "message_counts": counts}, sys.stdout)
        sys.stdout.write("\n")
    return 0


def _recorded_map_id(bag: str) -> str:
    """The map id in the first flutter status of the bag that carries one ('' if none)."""
    from .bag import BagReader
    from .vocabulary import STATUS_TOPIC

    try:
        reader = BagReader(bag, on_damage="report")
        topics = [t for t in reader.summary().topics if t.rsplit("/", 1)[-1] == STATUS_TOPIC]
        for _topic, _type, _log_ns, msg in reader.messages(topics):
            if getattr(msg, "map_id", ""):
                return str(msg.map_id)
    except DiskFlutterError:
        return ""
    return ""


def replay_map(args: argparse.Namespace, bag: str) -> tuple[Any, str]:
    """The map for a replay: --map (checked against the bag's disk: its recorded disk
    model, or the map id of the monitor that recorded its status), else computed for
    --disk, the disk model in the bag, else the default disk."""
    from .bag import PROJECT_METADATA, read_metadata
    from .solver.diskfile import load_disk
    from .solver.resolve import DEFAULT_DISK_SOURCE, Identity, resolve_map

    try:
        record = read_metadata(bag).get(PROJECT_METADATA, {})
    except DiskFlutterError:
        record = {}
    model, source, expected = None, DEFAULT_DISK_SOURCE, []
    if args.disk:
        model, source = load_disk(args.disk), f"disk file {args.disk}"
    elif "disk_model" in record:
        model = bag_disk_model(bag, record["disk_model"])
        source = "disk model recorded in the bag"
    elif args.map:  # a recorded bag: the map id the live monitor published in its status
        theirs = _recorded_map_id(bag)
        if theirs:
            expected.append(Identity(theirs, f"the bag {bag} was recorded on"))
    got = resolve_map(
        args.map,
        model,
        model_source=source,
        expected=expected,
        hint="leave out --map to use the bag's own disk model",
    )
    return got.flutter_map, got.source


#: Longest ``disk_model`` metadata text a replay parses (the default disk's is about 1 KB).
MAX_DISK_MODEL_TEXT = 1 << 20


def bag_disk_model(bag: str, text: str) -> Any:
    """The disk model a bag's metadata records, validated and bounded: bad or deeply nested
    JSON, a model that does not validate, or one whose map would take long (more than
    solver.cost.MAX_BAG_MODES modes) is refused with one line naming the bag and asking for
    --map or --disk (a bag is a file: it does not get to order an hour of computing)."""
    from .errors import MapError
    from .solver.cost import MAX_BAG_MODES, check_map_cost
    from .solver.model import DiskModel

    hint = "give --map MAP_JSON or --disk FILE"
    where = f"{printable(bag)}: metadata disk_model"
    if len(text) > MAX_DISK_MODEL_TEXT:
        raise MapError(
            f"{where} is {len(text)} characters long (at most {MAX_DISK_MODEL_TEXT}): {hint}"
        )
    try:
        data = json.loads(text)
    except RecursionError:
        raise MapError(f"{where} is JSON nested too deeply: {hint}") from None
    except ValueError as exc:
        raise MapError(f"{where} is not valid JSON ({exc}): {hint}") from None
    try:
        model = DiskModel.from_dict(data)
        check_map_cost(model, MAX_BAG_MODES, "a bag's disk model gets ")
    except DiskFlutterError as exc:
        raise MapError(f"{where}: {exc}: {hint}") from None
    except (TypeError, KeyError, AttributeError, ValueError, RecursionError) as exc:
        raise MapError(f"{where} is not a disk model ({type(exc).__name__}): {hint}") from None
    return model


def cmd_replay(args: argparse.Namespace) -> int:
    if args.republish:
        for bag in args.bags:
            _bag_input(bag)
        from .ros.republish import republish

        counts = republish(args.bags, args.speedup, args.ros_args)
        if args.json:
            json.dump({"message_counts": counts}, sys.stdout)
            sys.stdout.write("\n")
        return 0
    from pathlib import Path

    from .plots.report import write_report
    from .replay import recording_runs, replay

    for bag in args.bags:
        _bag_input(bag)
    _output_folder("--report", args.report)
    for flag in ("map", "disk"):
        path = getattr(args, flag, None)
        if path and not Path(path).is_file():
            raise UsageError(f"--{flag} {path}: no such file")
    runs = recording_runs(args.bags)
    maps: dict[str, tuple[Any, str]] = {}  # the map per disk, computed once
    outputs = []
    failed = False
    t_all = time.perf_counter()
    for run in runs:
        fmap, source = _cached_replay_map(args, str(run[0]), maps)
        t0 = time.perf_counter()
        result = replay(run, fmap, map_source=source, calibration=_replay_calibration(args, fmap))
        wall = time.perf_counter() - t0
        failed = failed or bool(result.errors)
        if args.report:
            folder = Path(args.report)
            if len(runs) > 1:  # one report per bag, each in its own folder
                folder = folder / _report_name(run[0], [r[0] for r in runs])
            try:
                page = write_report(result, fmap, folder)
            except OSError as exc:
                raise UsageError(
                    f"--report {args.report}: cannot write the report ({exc.strerror or exc})"
                ) from None
            sys.stderr.write(f"report written to {page}\n")
        if args.json:
            d = result.to_dict()
            d["replay_wall_s"] = wall
            outputs.append(d)
        else:
            if len(runs) > 1:
                sys.stdout.write(f"{', '.join(str(p) for p in run)}:\n")
            _print_replay(result, wall, source)
    if args.json:
        # one run: its result at the top level (as before); several: one per run under "bags"
        doc: dict[str, Any] = outputs[0] if len(outputs) == 1 else {"bags": outputs}
        if len(outputs) > 1:
            doc["replay_wall_s"] = time.perf_counter() - t_all
        json.dump(doc, sys.stdout, indent=1)
        sys.stdout.write("\n")
    return 1 if failed else 0


def _replay_calibration(args: argparse.Namespace, fmap: Any) -> Any:
    """``--calibrate-fit``: the live node's calibration, its jobs run at once in bag time."""
    if not args.calibrate_fit:
        return None
    from .monitor import MonitorConfig
    from .monitor.live_calibration import (
        CalibrationSettings,
        LiveCalibration,
        parse_fit,
        run_now,
    )

    settings = CalibrationSettings(
        fit=parse_fit(args.calibrate_fit), spectrum_window_s=MonitorConfig().window_s
    )
    return LiveCalibration(fmap, settings, run_now)


def _cached_replay_map(
    args: argparse.Namespace, bag: str, maps: dict[str, tuple[Any, str]]
) -> tuple[Any, str]:
    """``replay_map`` computed once per disk (several bags of one saw share their map)."""
    from .bag import PROJECT_METADATA, read_metadata

    key = ""  # the recorded disk model (each one checked against --map, or mapped once)
    if not args.disk:
        try:
            key = (
                read_metadata(bag, on_damage="report")
                .get(PROJECT_METADATA, {})
                .get("disk_model", "")
            )
        except DiskFlutterError:
            key = ""
    if key not in maps:
        maps[key] = replay_map(args, bag)
    return maps[key]


def _report_name(first: Any, firsts: list[Any]) -> str:
    """A run's report folder: its bag's name, with its place if two bags share a name."""
    names = [p.stem if p.suffix == ".mcap" else p.name for p in firsts]
    i = firsts.index(first)
    return names[i] if names.count(names[i]) == 1 else f"{i + 1:02d}_{names[i]}"


def _print_replay(result: Any, wall: float, source: str) -> None:
    speed = result.duration_s / max(wall, 1e-9)
    # Names and messages come from the bag (topic names, probe ids, metadata): control
    # characters are printed as escapes, never raw.
    sys.stdout.write(
        f"replayed {result.duration_s:.1f} s of bag time in {wall:.2f} s ({speed:.0f}x)"
        f" on the map of the {printable(source)}\n"
    )
    for e in result.events:
        rpm = "" if e.speed_rpm is None else f"{e.speed_rpm:8.1f} rpm"
        sys.stdout.write(
            f"  {e.t_s:8.2f} s {rpm:>12s}  {e.state.value:12s} {printable(e.message)}\n"
        )
    for z in result.zones_entered:
        sys.stdout.write(
            f"  zone entered: {z.zone} at {z.t_enter_s:.1f} s (worst state {z.max_state.value})\n"
        )
    for err in result.errors:
        sys.stdout.write(f"  error: {printable(err)}\n")
    for topic, n in sorted(result.message_counts.items()):
        sys.stdout.write(
            f"  {printable(topic)}: {n['analysed']} of {n['present']} messages analysed\n"
        )
    cal = result.calibration
    if cal is not None:
        for h in cal["history"]:
            est = ", ".join(
                f"{k} {v['value']:.4g} +- {v['std']:.2g}" for k, v in h["estimates"].items()
            )
            zones = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in h["zones_rpm"]) or "none"
            sys.stdout.write(f"  {h['t_s']:8.2f} s  calibrated: {est}; zones {zones} rpm\n")
        final = cal["final"]
        nominal = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in cal["nominal_zones_rpm"]) or "none"
        zones = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in cal["zones_rpm"]) or "none"
        sys.stdout.write(
            f"  calibration: {final['state']} ({final['message']}), {final['fits']} fits; "
            f"flutter zones nominal {nominal} rpm, at the end {zones} rpm\n"
        )


def cmd_fleet(args: argparse.Namespace) -> int:
    from .fleet.discover import find_bags
    from .fleet.driver import require_dask

    find_bags(args.paths)  # a path that names nothing is an error before anything starts
    fit: tuple[str, ...] = ()
    if args.calibrate_fit is not None:
        from .fleet.task import check_fit

        fit = check_fit(args.calibrate_fit.split(","))  # before any cluster starts
    require_dask("fleet")
    from .fleet.calibration_trend import add_calibration_trends
    from .fleet.driver import run_fleet
    from .fleet.report import fleet_document, write_fleet_report
    from .fleet.trend import saw_trends

    def on_cluster(address: str, workers: int, dashboard: str) -> None:
        board = dashboard or "disabled"
        if dashboard and importlib.util.find_spec("bokeh") is None:
            board += " (its pages need bokeh: pip install bokeh)"
        sys.stderr.write(f"fleet: scheduler {address}, {workers} workers, dashboard {board}\n")

    bar = ProgressBar(sys.stderr, sys.stderr.isatty(), "bags")
    run = run_fleet(
        args.paths,
        args.out,
        scheduler=args.scheduler,
        workers=args.workers,
        map_file=args.map,
        disk_file=args.disk,
        shift_hours=args.shift_hours,
        progress=bar,
        on_cluster=on_cluster,
        calibrate_fit=fit,
    )
    saws = saw_trends(run.results, args.reference_rpm, args.drift_percent / 100.0)
    if fit:
        add_calibration_trends(saws, run.results, fit)
    page = write_fleet_report(args.out, run.scheduler, run.workers, run.results, saws)
    damaged = [r for r in run.results if r["errors"]]
    if args.json:
        json.dump(fleet_document(run.scheduler, run.workers, run.results, saws), sys.stdout)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(
            f"{len(run.results)} bags ({run.reused} kept from {args.out}), {len(saws)} saws, "
            f"{len(damaged)} with errors; report {page}\n"
        )
        for saw, t in saws.items():
            change = t["frequency_change"]
            if change is None:
                text = f"{len(t['points'])} measured at the reference speed: no trend"
            else:
                verdict = "DRIFTING (maintenance: saw filer)" if t["drifting"] else "steady"
                text = f"frequency {100 * change:+.2f} %: {verdict}"
            sys.stdout.write(f"  {saw}: {len(t['bags'])} bags, {text}\n")
            for name, p in t.get("calibration", {}).get("parameters", {}).items():
                sys.stdout.write(f"    {name}: {printable(p['verdict'])}\n")
        for r in damaged:
            sys.stdout.write(f"  error: {r['errors'][0]}\n")
    return 1 if damaged else 0


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Fit model parameters to the peaks measured in the bags (see solver/calibration)."""
    import tomli_w

    from .errors import ConfigError
    from .replay.peaks import bag_peaks
    from .solver.analysis import compute_map
    from .solver.calibration import calibrate

    out_path = None
    if args.out:
        from pathlib import Path

        out_path = Path(args.out)
        if out_path.exists() and not args.force:
            raise ConfigError("--out", args.out, "exists already: use --force to replace it")
        if not out_path.parent.is_dir():
            raise ConfigError("--out", args.out, "its folder does not exist")
    model = load_model(args)
    fmap = compute_map(model)
    observations, result = bag_peaks(args.bags, fmap)
    names = [n.strip() for n in args.fit.split(",") if n.strip()]
    cal = calibrate(model, observations, names, resolution_hz=args.resolution_hz)
    calibrated = compute_map(cal.model, max_rpm=fmap.max_rpm)
    d = cal.to_dict()
    d["zones"] = [z.to_dict() for z in calibrated.flutter_zones]
    d["nominal_zones"] = [z.to_dict() for z in fmap.flutter_zones]
    warnings = [*cal.warnings, *calibrated.warnings, *result.errors]
    d["warnings"] = warnings
    d["peaks_measured"] = len(observations)
    if out_path is not None:
        out_path.write_text(tomli_w.dumps(cal.model.to_dict()))
    if args.json:
        json.dump(d, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    sys.stdout.write(
        f"calibrated from {cal.peaks_used} lines ({len(observations)} peaks measured, "
        f"{cal.peaks_rejected} lines unexplained), residual {cal.residual_hz_rms:.2f} Hz rms\n"
    )
    for name, e in cal.estimates.items():
        sys.stdout.write(f"  {name:24s} {e.value:12.6g} +- {e.std:.3g}  (model: {e.nominal:g})\n")
    for label, zones in (("nominal", fmap.flutter_zones), ("calibrated", calibrated.flutter_zones)):
        text = ", ".join(f"{z.start_rpm:.0f}-{z.end_rpm:.0f}" for z in zones) or "none"
        sys.stdout.write(f"  flutter zones, {label}: {text} rpm\n")
    for w in warnings:
        sys.stdout.write(f"  warning: {w}\n")
    if out_path is not None:
        sys.stdout.write(f"calibrated disk written to {out_path}\n")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from pathlib import Path

    from .ros.demo import run_demo

    return run_demo(args.scenario, args.disk, Path(args.out))


def cmd_record(args: argparse.Namespace) -> int:
    from .ros.recorder import run

    _bag_output("--out", args.out, args.force)

    return int(run(args))


def cmd_dashboard(args: argparse.Namespace) -> int:
    from .dashboard import run

    return int(run(args))


def cmd_monitor(args: argparse.Namespace) -> int:
    from .ros.node import run

    return run(["disk-flutter-monitor", *args.ros_args])


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="disk-flutter",
        description="Flutter prediction and monitoring of guided splined circular saws.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("map", help="compute the flutter map (Campbell, critical speeds, zones)")
    _add_disk_flags(p)
    p.add_argument(
        "--rpm-max",
        type=_type("--rpm-max", 0.0, 1e5, lo_open=True),
        metavar="R",
        help="top of the speed range (rpm)",
    )
    p.add_argument("--out", metavar="MAP_JSON", help="write the flutter map (JSON)")
    p.add_argument("--plot", metavar="PNG", help="write the Campbell diagram")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_map)

    p = sub.add_parser("calibrate", help="fit the disk model to the peaks measured in bags")
    p.add_argument("bags", nargs="+", metavar="BAG", help="bags of steady running")
    _add_disk_flags(p)
    p.add_argument(
        "--fit",
        required=True,
        metavar="NAME[,NAME...]",
        help="rim_temperature_rise_k, tensioning_eigenstrain, youngs_modulus_pa, thickness_m",
    )
    p.add_argument(
        "--resolution-hz",
        type=float,
        default=0.5,
        metavar="HZ",
        help="frequency resolution of the measured peaks (default 0.5)",
    )
    p.add_argument("--out", metavar="DISK_TOML", help="write the calibrated disk file")
    p.add_argument("--force", action="store_true", help="replace --out if it exists")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_calibrate)

    p = sub.add_parser("info", help="versions and the BLAS thread pools this process uses")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("modes", help="eigenvalues at one speed, with labels")
    _add_disk_flags(p)
    p.add_argument(
        "--rpm", type=_type("--rpm", 0.0, 1e5), required=True, metavar="X", help="speed (rpm)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_modes)

    p = sub.add_parser(
        "sensitivity",
        help="sensitivities of eigenvalues, critical speeds and zone edges to the saw's "
        "parameters (temperature, tensioning, E, h, edge loads)",
    )
    _add_disk_flags(p)
    p.add_argument(
        "--rpm", type=_type("--rpm", 0.0, 1e5), required=True, metavar="X", help="speed (rpm)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_sensitivity)

    p = sub.add_parser("sim", help="the simulated saw: live on ROS topics or into a bag")
    _add_disk_flags(p)
    p.add_argument(
        "--true-disk",
        metavar="FILE",
        help="simulate this saw (disk file) instead of the model: the bag's disk model, the "
        "map and the scenario stay the model's; the truth goes into the ground truth only",
    )
    p.add_argument("--map", metavar="MAP_JSON", help="flutter map of the disk (else computed)")
    src = p.add_mutually_exclusive_group()
    src.add_argument(
        "--scenario",
        default="runup-through-zone",
        choices=SCENARIO_NAMES,
        help="a named scenario placed on the disk's own map (default: %(default)s)",
    )
    src.add_argument(
        "--profile",
        metavar="TEXT",
        help="speed profile, e.g. 'hold 1500 2s; ramp 1500 2600 10s; cut 3s -2e6'",
    )
    src.add_argument("--profile-file", metavar="FILE", help="speed profile file")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same bytes)")
    p.add_argument(
        "--sample-rate-hz",
        type=_type("--sample-rate-hz", *SAMPLE_RATE_RANGE_HZ),
        metavar="R",
        help="probe sampling rate, 1000 to 100000 Hz",
    )
    p.add_argument("--probes", type=int, metavar="N", help="use the first N default probes (1-4)")
    out = p.add_mutually_exclusive_group(required=True)
    out.add_argument("--ros", action="store_true", help="publish live on the saw's topics")
    out.add_argument("--out", metavar="BAG", help="write a rosbag2 MCAP bag (x.mcap or a dir)")
    p.add_argument("--force", action="store_true", help="overwrite an existing bag")
    p.add_argument(
        "--speedup",
        type=_type("--speedup", 0.0, lo_open=True),
        default=1.0,
        help="live pace (x real time, > 0)",
    )
    p.add_argument(
        "--wait-for-subscribers",
        type=_count,
        default=0,
        metavar="N",
        help="with --ros: start once the speed and probe topics have N subscribers each "
        "(at most 30 s), so none misses the start (default: start at once)",
    )
    p.add_argument("--namespace", default=DEFAULT_NAMESPACE, help="the saw's namespace")
    p.add_argument("--saw-id", default=DEFAULT_SAW_ID)
    p.add_argument("--json", action="store_true", help="print message counts as JSON")
    p.set_defaults(func=cmd_sim, takes_ros_args=True)

    p = sub.add_parser("replay", help="analyse recorded bags with the live monitor")
    p.add_argument("bags", nargs="+", metavar="BAG")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--map", metavar="MAP_JSON", help="flutter map to use")
    g.add_argument("--disk", metavar="FILE", help="disk file to compute the map of")
    p.add_argument("--report", metavar="DIR", help="write an HTML report with figures")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument(
        "--calibrate-fit",
        metavar="NAME[,NAME...]",
        help="calibrate as the live node does (calibrate:=true): fit these parameters to the "
        "steady peaks as they come and move the zones (names as calibrate --fit)",
    )
    p.add_argument(
        "--republish",
        action="store_true",
        help="play the bag onto the live topics with /clock instead",
    )
    p.add_argument(
        "--speedup",
        type=_type("--speedup", 0.0, lo_open=True),
        default=1.0,
        help="republish pace (x real time, > 0)",
    )
    p.set_defaults(func=cmd_replay, takes_ros_args=True)

    p = sub.add_parser(
        "fleet",
        help="analyse a mill's bags (every saw, every shift) on Dask distributed",
        description="Finds the bags (recursively), groups them by saw and shift, replays each "
        "through the same Monitor on Dask workers and writes the fleet report (index.html, "
        "fleet.json, fleet.csv) into --out. Needs disk_flutter_ros[fleet].",
    )
    p.add_argument("paths", nargs="+", metavar="DIR_OR_GLOB")
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="an existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)",
    )
    p.add_argument(
        "--workers",
        type=_count,
        metavar="N",
        help="worker processes of the local cluster (default: one per CPU); with "
        "--scheduler: wait for N workers",
    )
    p.add_argument("--out", default="out/fleet", metavar="DIR", help="report and results")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--map", metavar="MAP_JSON", help="one flutter map for every bag")
    g.add_argument("--disk", metavar="FILE", help="disk file for bags without a disk model")
    p.add_argument("--shift-hours", type=float, default=8.0, metavar="H", help="shift length (h)")
    p.add_argument(
        "--reference-rpm",
        type=float,
        metavar="R",
        help="speed of the frequency trend (default: each saw's most measured speed)",
    )
    p.add_argument(
        "--drift-percent",
        type=float,
        default=1.0,
        metavar="P",
        help="frequency change that flags a drifting saw (%%, default %(default)s)",
    )
    p.add_argument(
        "--calibrate-fit",
        metavar="NAME[,NAME...]",
        help="also calibrate these parameters from each bag (names as calibrate --fit) and "
        "report their trend per saw",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_fleet)

    p = sub.add_parser(
        "demo",
        help="the whole product end to end: sim + node + recorder, then replay and report",
    )
    p.add_argument(
        "--scenario",
        default="runup-through-zone",
        choices=SCENARIO_NAMES,
    )
    p.add_argument("--disk", metavar="FILE", help="disk description (TOML); default: embedded")
    p.add_argument("--out", default="out/demo", metavar="DIR", help="output folder")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "record",
        help="record a saw's topics to a rosbag2-compatible MCAP bag",
        description="Records spindle_speed, spindle_speed_rpm, probes, flutter_status, "
        "safe_speed, spectrum in the saw namespace, /diagnostics and /clock until "
        "SIGINT/SIGTERM or --duration.",
    )
    from .ros.record_args import add_arguments as add_record_arguments

    add_record_arguments(p)
    p.set_defaults(func=cmd_record, takes_ros_args=True)

    p = sub.add_parser(
        "dashboard",
        help="operator dashboard: a local web page of the saws' flutter state",
        description="Live state, speeds, reason, Campbell diagram and history of one or more "
        "saws; ROS arguments after --ros-args.",
    )
    from .dashboard.app import add_arguments

    add_arguments(p)
    p.set_defaults(func=cmd_dashboard, takes_ros_args=True)

    p = sub.add_parser(
        "monitor",
        help="run the monitoring node (rclpy)",
        description="The flutter monitoring node. Parameters: --ros-args -p name:=value or "
        "--params-file FILE (see examples/monitor_params.yaml); namespace per saw with "
        "--ros-args -r __ns:=/saw2.",
    )
    p.set_defaults(func=cmd_monitor, takes_ros_args=True)
    return parser


def _live_command(args: argparse.Namespace) -> str:
    """The command as the user typed it, if it needs ROS 2; else ''."""
    if args.command in ("monitor", "record", "dashboard", "demo"):
        return str(args.command)
    if args.command == "sim" and args.ros:
        return "sim --ros"
    if args.command == "replay" and args.republish:
        return "replay --republish"
    return ""


def main(argv: Sequence[str] | None = None) -> int:
    """``disk-flutter``: everything from ``--ros-args`` on is rclpy's (for the commands that
    run ROS); any other argument the command does not know is an error."""
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args = parser.parse_args(argv[:cut])
    ros_args = argv[cut:]
    if ros_args and not getattr(args, "takes_ros_args", False):
        parser.error(f"{args.command} takes no --ros-args")
    args.ros_args = ros_args
    try:
        limit_process()
        live = _live_command(args)
        if live:
            from .ros.available import require_ros

            require_ros(live)
        if args.command == "dashboard" and importlib.util.find_spec("aiohttp") is None:
            raise MissingDependencyError(
                "dashboard needs aiohttp: pip install 'disk_flutter_ros[dashboard]'"
            )
        return int(args.func(args))
    except DiskFlutterError as exc:
        sys.stderr.write(f"disk-flutter {args.command}: error: {printable(friendly(exc))}\n")
        return 2
    except BrokenPipeError:  # the output's reader went away (e.g. `| head`)
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - no flush error at exit
        return 0
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
