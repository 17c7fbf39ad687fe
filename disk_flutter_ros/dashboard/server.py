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
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import Callable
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

HUB: web.AppKey[DashboardHub] = web.AppKey("hub", DashboardHub)
PUSHER: web.AppKey[asyncio.Task[None]] = web.AppKey("pusher", asyncio.Task)


def _asset(name: str) -> bytes:
    return resources.files(__package__).joinpath("static", name).read_bytes()


def _dumps(obj: Any) -> str:
    return json.dumps(obj, allow_nan=False, separators=(",", ":"))


def _security_headers(request: web.Request) -> dict[str, str]:
    host = request.host
    return {
        "Content-Security-Policy": (
            "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
            f"connect-src 'self' ws://{host} wss://{host}; base-uri 'none'; form-action 'none'; "
            "frame-ancestors 'none'"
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
) -> web.Application:
    """The aiohttp application (serve it with an AppRunner or aiohttp.test_utils)."""
    app = web.Application()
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
        if origin is not None and urlsplit(origin).netloc != request.host:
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
