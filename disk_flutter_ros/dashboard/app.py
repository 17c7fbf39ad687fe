"""``disk-flutter dashboard``: load the map, start the ROS bridge, serve the page.

    disk-flutter dashboard [--map MAP.json | --disk FILE] [--namespace /saw1 ...]
                           [--host 127.0.0.1] [--port 8765] [--ros-args ...]

(also ``python -m disk_flutter_ros.dashboard`` with the same arguments). Binds to
localhost by default; ``--port 0`` picks a free port. The URL is printed on stdout as
``dashboard: http://HOST:PORT/`` once the server listens. SIGINT / SIGTERM stop it
cleanly (the WebSockets are closed, the ROS node is destroyed, exit status 0).
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import re
import signal
import sys
from collections.abc import Sequence
from typing import Any

from ..errors import ConfigError
from ..vocabulary import DEFAULT_NAMESPACE

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
_NS_RE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The dashboard's options (the same in ``disk-flutter dashboard`` and ``-m``)."""
    src = p.add_mutually_exclusive_group()
    src.add_argument("--map", metavar="MAP_JSON", help="flutter map (from `disk-flutter map`)")
    src.add_argument(
        "--disk", metavar="FILE", help="disk description (TOML): its map is computed at start"
    )
    p.add_argument(
        "--namespace",
        action="extend",
        nargs="+",
        metavar="NS",
        help=f"saw namespace(s) to show (repeatable; default {DEFAULT_NAMESPACE})",
    )
    p.add_argument("--host", default=DEFAULT_HOST, help=f"address to bind (default {DEFAULT_HOST})")
    p.add_argument(
        "--port", type=int, default=DEFAULT_PORT, help=f"port (default {DEFAULT_PORT}; 0: any)"
    )
    p.add_argument(
        "--allow-host",
        action="append",
        default=[],
        metavar="NAME",
        help="another host name the page may be reached by (repeatable); the bound address "
        "and the loopback names are always allowed, any other Host header gets 421",
    )


def namespaces(raw: Sequence[str] | None) -> tuple[str, ...]:
    """Validated, de-duplicated absolute namespaces ("saw2" -> "/saw2")."""
    out: list[str] = []
    for item in raw or [DEFAULT_NAMESPACE]:
        for ns in item.split(","):
            ns = ns.strip()
            if not ns:
                continue
            ns = "/" + ns.strip("/")
            if not _NS_RE.match(ns):
                raise ConfigError(
                    "--namespace", ns, "not a ROS namespace (letters, digits, _ and /)"
                )
            if ns not in out:
                out.append(ns)
    if not out:
        raise ConfigError("--namespace", raw, "no namespace given")
    return tuple(out)


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def load_map(args: argparse.Namespace) -> Any:
    """The dashboard's map: --map (checked against --disk if both are given), else the map
    of --disk or of the embedded default disk."""
    from ..solver.diskfile import load_disk
    from ..solver.resolve import DEFAULT_DISK_SOURCE, resolve_map

    disk_file = getattr(args, "disk", None)
    disk = load_disk(disk_file) if disk_file else None
    source = f"disk file {disk_file}" if disk_file else DEFAULT_DISK_SOURCE
    return resolve_map(getattr(args, "map", None), disk, model_source=source).flutter_map


async def _serve(app: Any, host: str, port: int) -> None:
    from aiohttp import web

    runner = web.AppRunner(app, handle_signals=False)
    await runner.setup()
    try:
        site = web.TCPSite(runner, host, port)
        await site.start()
        addrs = runner.addresses
        bound = addrs[0][1] if addrs else port
        shown = f"[{host}]" if ":" in host else host
        sys.stdout.write(f"dashboard: http://{shown}:{bound}/\n")
        sys.stdout.flush()
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await stop.wait()
    finally:
        await runner.cleanup()


def run(args: argparse.Namespace) -> int:
    """Entry point of ``disk-flutter dashboard`` (``args.ros_args``: rclpy arguments)."""
    from ..ros.dashboard_bridge import RosBridge
    from ..vocabulary import map_id
    from .server import LOOPBACK_HOSTS, make_app, one_line_request_errors
    from .viewmodel import DashboardHub, campbell_view

    if not 0 <= args.port <= 65535:
        raise ConfigError("--port", args.port, "must be 0..65535")
    ns = namespaces(args.namespace)
    if not _is_loopback(args.host):
        sys.stderr.write(
            f"warning: serving on {args.host}, not loopback: anyone who can reach it sees the "
            "dashboard (it has no authentication)\n"
        )
    fmap = load_map(args)
    hub = DashboardHub(ns, map_id=map_id(fmap.model_sha256))
    bridge = RosBridge(hub, getattr(args, "ros_args", None) or [])
    bridge.start()
    try:
        one_line_request_errors()
        hosts = {*LOOPBACK_HOSTS, args.host, *(getattr(args, "allow_host", None) or [])}
        app = make_app(hub, campbell_view(fmap), healthy=bridge.alive, allowed_hosts=hosts)
        asyncio.run(_serve(app, args.host, args.port))
    except OSError as exc:  # the address is taken or cannot be bound
        raise ConfigError(
            "--host/--port", f"{args.host}:{args.port}", f"cannot listen: {exc.strerror or exc}"
        ) from exc
    finally:
        bridge.stop()
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m disk_flutter_ros.dashboard``: everything from ``--ros-args`` on is rclpy's."""
    from ..errors import DiskFlutterError
    from ..threads import limit_process

    argv = list(sys.argv[1:] if argv is None else argv)
    cut = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    parser = argparse.ArgumentParser(
        prog="disk-flutter dashboard", description="Operator dashboard (web page) of the saws."
    )
    add_arguments(parser)
    args = parser.parse_args(argv[:cut])
    args.ros_args = argv[cut:]
    try:
        limit_process()
        return run(args)
    except (DiskFlutterError, OSError) as exc:  # OSError: e.g. an unreadable map file
        sys.stderr.write(f"disk-flutter dashboard: error: {exc}\n")
        return 2
    except KeyboardInterrupt:  # during the map computation, before the server runs
        sys.stderr.write("interrupted\n")
        return 130
