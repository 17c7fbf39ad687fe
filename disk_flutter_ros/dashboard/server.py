"""The dashboard's web server: one page, its script and style, the map, a WebSocket.

Why aiohttp: it is one package (plus its small pure dependencies) that gives both an
asyncio HTTP server and server-side WebSockets, with no framework or ASGI server to add;
the standard library has no WebSocket server, and websockets + a hand-rolled HTTP
handler would be two half-solutions.

Routes (all GET):
  /                the page (self-contained: no CDN, script and style served from here)
  /static/NAME     dashboard.js, dashboard.css from the package
  /api/map         the Campbell diagram of the loaded map (JSON)
  /api/snapshot    the current view of every saw (JSON), as pushed on the WebSocket
  /healthz         "ok" while the ROS thread runs (503 otherwise)
  /ws              WebSocket: a ``hello`` (map, namespaces), then an ``update`` every
                   1/push_hz s. Cross-origin WebSocket requests are refused.

The page is served with a strict Content-Security-Policy (scripts and styles from this
origin only, no inline script), so even a string that slipped into markup could not run.

Every request must name an allowed host in its ``Host`` header (the bound address and the
loopback names by default; more with ``--allow-host``): a DNS-rebinding page, whose
requests carry its own name (``Host: evil.example:8771``), gets 421 and never the saws'
status, nor a WebSocket (whose Origin must also name an allowed host). No request header
is ever copied into a response header (the CSP's connect-src is 'self'). A malformed HTTP
request is logged as one line, not aiohttp's traceback (:func:`one_line_request_errors`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from collections.abc import Awaitable, Callable, Collection
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

from aiohttp import WSCloseCode, WSMsgType, web

from .viewmodel import DashboardHub

STATIC_FILES = {
    "dashboard.js": "text/javascript",
    "dashboard.css": "text/css",
}
PUSH_HZ = 5.0

_LOG = logging.getLogger("disk_flutter_ros.dashboard")


class _OneLine(logging.Filter):
    """aiohttp's request errors as one line (the exception's type and text), no traceback."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info:
            exc = record.exc_info[1]
            record.msg = f"malformed or failed request: {type(exc).__name__}: {exc}"
            record.msg = record.msg.replace("\n", " ")[:300]
            record.args = ()
            record.exc_info = None
            record.exc_text = None
        return True


def one_line_request_errors() -> None:
    """Make aiohttp log a malformed request as one line (called when the server starts;
    idempotent)."""
    logger = logging.getLogger("aiohttp.server")
    if not any(isinstance(f, _OneLine) for f in logger.filters):
        logger.addFilter(_OneLine())


HUB: web.AppKey[DashboardHub] = web.AppKey("hub", DashboardHub)
PUSHER: web.AppKey[asyncio.Task[None]] = web.AppKey("pusher", asyncio.Task)


def _asset(name: str) -> bytes:
    return resources.files(__package__).joinpath("static", name).read_bytes()


def _dumps(obj: Any) -> str:
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


#: Host names always allowed in the Host header (the loopback names).
LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "::1")


def host_name(value: str | None) -> str | None:
    """The host name of a ``Host`` header value (``name``, ``name:port``, ``[v6]:port``),
    lower case; None if it is not one."""
    if not value or len(value) > 300:
        return None
    try:
        parts = urlsplit("//" + value)
        _ = parts.port  # raises ValueError on a bad port
    except ValueError:
        return None
    return parts.hostname


def _security_headers(request: web.Request) -> dict[str, str]:
    # connect-src 'self' covers ws:// and wss:// of this origin (CSP level 3): nothing of
    # the request (its Host header) is copied into the header
    return {
        "Content-Security-Policy": (
            "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
            "connect-src 'self'; base-uri 'none'; form-action 'none'; frame-ancestors 'none'"
        ),
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
        "Cache-Control": "no-store",
    }


def make_app(
    hub: DashboardHub,
    campbell: dict[str, Any],
    clock: Callable[[], float] = time.monotonic,
    healthy: Callable[[], bool] = lambda: True,
    push_hz: float = PUSH_HZ,
    allowed_hosts: Collection[str] = LOOPBACK_HOSTS,
) -> web.Application:
    """The aiohttp application (serve it with an AppRunner or aiohttp.test_utils).

    ``allowed_hosts``: the host names a request's Host header (and a WebSocket's Origin)
    may name; any other gets 421 Misdirected Request."""
    allowed = frozenset(h.strip("[]").lower() for h in allowed_hosts)

    @web.middleware
    async def host_check(
        request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
    ) -> web.StreamResponse:
        if host_name(request.headers.get("Host")) not in allowed:
            _LOG.warning("refused a request for another host name (DNS rebinding?)")
            return web.Response(status=421, text="this dashboard does not serve that host name\n")
        return await handler(request)

    app = web.Application(middlewares=[host_check])
    app[HUB] = hub
    sockets: set[web.WebSocketResponse] = set()
    page = _asset("index.html")
    assets = {name: (_asset(name), ctype) for name, ctype in STATIC_FILES.items()}
    hello = _dumps(
        {
            "type": "hello",
            "namespaces": list(hub.namespaces),
            "stale_after_s": hub.stale_after_s,
            "map": campbell,
        }
    )

    async def index(request: web.Request) -> web.Response:
        return web.Response(
            body=page,
            content_type="text/html",
            charset="utf-8",
            headers=_security_headers(request),
        )

    async def static(request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in assets:
            raise web.HTTPNotFound()
        body, ctype = assets[name]
        return web.Response(
            body=body, content_type=ctype, charset="utf-8", headers=_security_headers(request)
        )

    async def favicon(request: web.Request) -> web.Response:
        return web.Response(status=204)

    async def api_map(request: web.Request) -> web.Response:
        return web.Response(text=_dumps(campbell), content_type="application/json")

    async def api_snapshot(request: web.Request) -> web.Response:
        snap = hub.snapshot(clock())
        return web.Response(text=_dumps(snap), content_type="application/json")

    async def healthz(request: web.Request) -> web.Response:
        ok = healthy()
        return web.Response(text="ok" if ok else "ros thread stopped", status=200 if ok else 503)

    async def ws_handler(request: web.Request) -> web.StreamResponse:
        origin = request.headers.get("Origin")
        if origin is not None and (
            urlsplit(origin).netloc != request.host
            or host_name(urlsplit(origin).netloc) not in allowed
        ):
            raise web.HTTPForbidden(text="cross-origin WebSocket refused")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(request)
        await ws.send_str(hello)
        await ws.send_str(_dumps(hub.snapshot(clock())))
        sockets.add(ws)
        try:
            async for msg in ws:  # the page sends nothing that matters; drain until closed
                if msg.type == WSMsgType.ERROR:
                    break
        finally:
            sockets.discard(ws)
        return ws

    async def push_loop() -> None:
        period = 1.0 / push_hz
        while True:
            await asyncio.sleep(period)
            open_ = [ws for ws in sockets if not ws.closed]
            if not open_:
                continue
            text = _dumps(hub.snapshot(clock()))
            for ws in open_:
                with contextlib.suppress(ConnectionError, RuntimeError):
                    await ws.send_str(text)

    async def on_startup(app: web.Application) -> None:
        app[PUSHER] = asyncio.get_running_loop().create_task(push_loop())

    async def on_shutdown(app: web.Application) -> None:
        app[PUSHER].cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await app[PUSHER]
        for ws in list(sockets):
            await ws.close(code=WSCloseCode.GOING_AWAY, message=b"dashboard stopping")

    app.on_startup.append(on_startup)
    app.on_shutdown.append(on_shutdown)
    app.router.add_get("/", index)
    app.router.add_get("/static/{name}", static)
    app.router.add_get("/favicon.ico", favicon)
    app.router.add_get("/api/map", api_map)
    app.router.add_get("/api/snapshot", api_snapshot)
    app.router.add_get("/healthz", healthz)
    app.router.add_get("/ws", ws_handler)
    return app
