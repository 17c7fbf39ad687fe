"""Run a fleet of bags on Dask distributed (the only module of the package importing dask).

The cluster: a ``LocalCluster`` of worker processes on this PC (loopback only, one thread
per worker, BLAS limited to one thread) by default, or an existing scheduler by address
(``tcp://host:8786``; bags, maps and the output folder must then be on a file system every
worker sees, at the same paths). The flutter maps (one per disk model found in the bags) are
tasks too; then each bag is a task of its own (``task.analyse_bag``) with ``retries``: a
task whose worker died is rerun by the scheduler on another worker (that is Dask's own
fault tolerance), a bag that is damaged gives a result with its errors, and a task that
still fails is reported as that bag's error. Results already in ``out_dir`` for the same
bag (size, mtime), map and calibrated parameters are reused (a resumed run).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..bag import PROJECT_METADATA, BagError, read_metadata
from ..errors import ConfigError, MissingDependencyError
from ..solver.flutter_map import SCHEMA_VERSION
from .discover import SHIFT_HOURS, bag_info, find_bags
from .task import analyse_bag, check_fit, done_result, file_sha256

INSTALL_HINT = "pip install 'disk_flutter_ros[fleet]'"
#: Reruns of a bag's task after an error (a lost worker is rerun by Dask besides these).
RETRIES = 2
#: Where the dask dashboard is asked to listen (loopback; another port if taken).
DASHBOARD_ADDRESS = "127.0.0.1:8787"

Progress = Callable[[int, int], None]

#: Dask settings of the local cluster (and, for a cluster's workers, docs/fleet-dask.yaml),
#: each for a cost measured on this project's bags (8 bags x 60 s, 2 probes at 10 kHz, a
#: 2-core PC; CPU time per bag as the task reports it, the two compared runs at the same
#: time so that they share the machine's other load; ``benchmarks/bench_fleet.py``):
#:
#: - ``MALLOC_TRIM_THRESHOLD_``: dask's nanny sets it to 65536 in every worker's environment
#:   (to return freed memory to the OS). Setting it turns off glibc's adaptive mmap
#:   threshold: every array over 128 kB (the spectra's FFT buffers: 4 x 10000 samples) is
#:   then a fresh ``mmap``, zeroed page by page: 38 000 page faults and 0.15 s of system time
#:   per bag instead of 700-900 and 0.01 s, and cold caches: a worker took 22-27 % more CPU
#:   per bag than a plain process beside it (1.94 s vs 1.52-1.59 s), 6-9 % more without the
#:   variable; a plain process given the variable has the same 38 000 faults. ``None``
#:   leaves glibc's defaults, as in ``disk-flutter replay``; the replay streams the bag and
#:   its tables are bounded, so a worker's memory stays bounded anyway.
#: - the event-loop health check every 20 ms (``admin.tick``), the system monitor every
#:   500 ms and the memory monitor every 100 ms wake each worker, each nanny and the
#:   scheduler: an idle worker took 27 ms of CPU per second and the driver process (client,
#:   scheduler, nannies) 44-57 ms per second; with 1 s, 2 s and 500 ms, 5 ms and 9 ms. On
#:   2 cores that was up to a tenth of the CPU the bags need. (A loop blocked for longer
#:   than ``admin.tick.limit``, 3 s, is still reported; a worker over its memory limit is
#:   still stopped, within 0.5 s.)
#: - the workers' statistical profiler samples the task thread every 10 ms (GIL and CPU
#:   taken from the bags); the dashboard's profile page is empty without it.
LOCAL_CLUSTER_CONFIG: dict[str, Any] = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "500ms",
    "distributed.worker.profile.enabled": False,
}


def require_dask(what: str = "fleet") -> None:
    """Raise a one-line :class:`MissingDependencyError` without dask and distributed."""
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError as exc:
        raise MissingDependencyError(f"{what} needs dask and distributed: {INSTALL_HINT}") from exc


@dataclass
class FleetRun:
    """What a fleet run did: the scheduler's address, the workers, the dashboard (``""``
    when disabled), per-bag results in bag order, how many were reused from ``out_dir``."""

    scheduler: str
    workers: int
    dashboard: str
    results: list[dict[str, Any]] = field(default_factory=list)
    reused: int = 0


def _model_key(bag: Path) -> str:
    """The disk model JSON recorded in a bag ('' if none or unreadable)."""
    try:
        return str(
            read_metadata(bag, on_damage="report").get(PROJECT_METADATA, {}).get("disk_model", "")
        )
    except BagError:
        return ""


def _write_map(model_json: str, disk_file: str | None, path: str) -> str:
    """Compute the map of a disk model (JSON text; '' = ``disk_file`` or the default disk)
    and save it at ``path`` (atomically); returns ``path``. Runs as a Dask task."""
    from ..solver.analysis import compute_map
    from ..solver.diskfile import load_disk
    from ..solver.model import DiskModel
    from ..threads import limit_process

    limit_process()
    model = DiskModel.from_dict(json.loads(model_json)) if model_json else load_disk(disk_file)
    tmp = f"{path}.{os.getpid()}.tmp"
    compute_map(model).save(tmp)
    os.replace(tmp, path)
    return path


def _prepare_worker() -> int:
    """On each worker once the cluster is up: the BLAS limit and the imports a bag's task
    needs (so the first bag of each worker does not pay them). Returns the process id."""
    from ..threads import limit_process
    from . import task  # noqa: F401

    limit_process()
    return os.getpid()


def _client(scheduler: str | None, workers: int | None) -> tuple[Any, Any]:
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="30s")
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ConfigError("--scheduler", scheduler, f"cannot connect: {reason}") from None
        if workers:
            try:
                client.wait_for_workers(workers, timeout=120)
            except TimeoutError:
                client.close()
                raise ConfigError(
                    "--workers", workers, "that many workers did not join within 120 s"
                ) from None
        return client, None
    import dask

    n = workers or max(os.cpu_count() or 1, 1)
    # The settings hold while the cluster is made: the nanny copies the config and the
    # pre-spawn environment then, and gives them to every worker it (re)starts.
    options = {
        "n_workers": n,
        "threads_per_worker": 1,
        "processes": True,
        "host": "127.0.0.1",
        "silence_logs": logging.ERROR,
    }
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        try:
            cluster = LocalCluster(dashboard_address=DASHBOARD_ADDRESS, **options)
        except OSError:  # the dashboard could not bind: run without it
            cluster = LocalCluster(dashboard_address=None, **options)
    return Client(cluster), cluster


def _dashboard(client: Any) -> str:
    try:
        if "dashboard" not in client.scheduler_info().get("services", {}):
            return ""
        return str(client.dashboard_link)
    except Exception:  # informative only
        return ""


def _failed(bag: Path, shift_hours: float, exc: BaseException) -> dict[str, Any]:
    info = bag_info(bag, shift_hours)
    return {
        "path": str(bag),
        "saw": info.saw,
        "shift": info.shift,
        "start_ns": info.start_ns,
        "message_counts": {},
        "worst_state": None,
        "zones_entered": [],
        "lockins": [],
        "alarms": [],
        "time_in_state_s": {},
        "worst_amplitude_m": None,
        "duration_s": 0.0,
        "modes": [],
        "errors": [f"{bag}: the analysis failed: {type(exc).__name__}: {exc}"],
    }


def run_fleet(
    patterns: Sequence[str],
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    map_file: str | None = None,
    disk_file: str | None = None,
    shift_hours: float = SHIFT_HOURS,
    retries: int = RETRIES,
    progress: Progress | None = None,
    on_cluster: Callable[[str, int, str], None] | None = None,
    calibrate_fit: Sequence[str] = (),
) -> FleetRun:
    """Analyse every bag under ``patterns`` on Dask; results are also kept in
    ``out_dir/results`` (see the module docstring). ``on_cluster(address, workers,
    dashboard)`` is called once the cluster is up. ``calibrate_fit``: parameter names to
    calibrate from each bag too (``task.calibrate_bag``); a kept result is reused only if
    it was made with the same names."""
    require_dask()
    fit = check_fit(calibrate_fit) if calibrate_fit else ()
    if workers is not None and workers < 1:
        raise ConfigError("--workers", workers, "must be a whole number >= 1")
    if not shift_hours > 0 or 24.0 % shift_hours > 1e-9:
        raise ConfigError("--shift-hours", shift_hours, "must divide 24 h")
    bags = find_bags(patterns)
    out = Path(out_dir)
    (out / "maps").mkdir(parents=True, exist_ok=True)
    # the map of each bag: --map, else its recorded disk model (else --disk / the default)
    bag_models = {b: ("" if map_file else _model_key(b)) for b in bags}
    client, cluster = _client(scheduler, workers)
    try:
        address = str(client.scheduler.address)
        client.run(_prepare_worker)
        n_workers = len(client.scheduler_info().get("workers", {}))
        run = FleetRun(address, n_workers, _dashboard(client))
        if on_cluster is not None:
            on_cluster(run.scheduler, run.workers, run.dashboard)
        map_of: dict[str, str] = {}
        pending = {}
        for key in sorted(set(bag_models.values())):
            if map_file:
                map_of[key] = str(Path(map_file).resolve())
                continue
            # The map format's version is in the key: a resumed run never reuses a map that an
            # older solver computed for the same disk.
            ident = hashlib.sha256(
                f"{SCHEMA_VERSION}|{key}|{disk_file or ''}".encode()
            ).hexdigest()[:16]
            path = str((out / "maps" / f"map-{ident}.json").resolve())
            map_of[key] = path
            if not Path(path).is_file():
                pending[key] = client.submit(
                    _write_map, key, disk_file, path, key=f"map-{ident}", retries=retries
                )
        for f in pending.values():
            f.result()  # a map that cannot be computed is an error of the run (bad disk)
        shas = {k: file_sha256(p) for k, p in map_of.items()}
        results: dict[Path, dict[str, Any]] = {}
        futures = {}
        for b in bags:
            kept = done_result(out, b, shas[bag_models[b]], fit)
            if kept is not None:
                results[b] = kept
                continue
            digest = hashlib.sha1(str(b.resolve()).encode()).hexdigest()[:12]
            # the options are in the task's key: a scheduler never hands back the result of
            # the same bag analysed with other options
            opts = "-cal-" + hashlib.sha1(",".join(fit).encode()).hexdigest()[:8] if fit else ""
            futures[b] = client.submit(
                analyse_bag,
                str(b),
                map_of[bag_models[b]],
                str(out.resolve()),
                shift_hours,
                fit,
                key=f"bag-{b.stem}-{digest}-{shas[bag_models[b]][:8]}{opts}",
                retries=retries,
                pure=False,
            )
        run.reused = len(results)
        total = len(bags)
        if progress is not None:
            progress(len(results), total)
        from distributed import as_completed

        which = {f.key: b for b, f in futures.items()}
        for fut in as_completed(list(futures.values())):
            b = which[fut.key]
            try:
                results[b] = fut.result()
            except Exception as exc:  # reported as that bag's error
                results[b] = _failed(b, shift_hours, exc)
            if progress is not None:
                progress(len(results), total)
        run.workers = max(run.workers, len(client.scheduler_info().get("workers", {})))
        run.results = [results[b] for b in bags]
        return run
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
