"""Hostile requests to the dashboard (issue 18, item 16): a foreign Host header (DNS
rebinding), a WebSocket from that origin, the Host copied into headers, malformed HTTP.
Without a browser and without ROS (aiohttp's test server and a raw socket)."""

from __future__ import annotations

import asyncio
import logging
import socket

import pytest
from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer

from disk_flutter_ros.dashboard.server import host_name, make_app, one_line_request_errors
from disk_flutter_ros.dashboard.viewmodel import DashboardHub, campbell_view

EVIL = "evil.example:8771"


@pytest.fixture(scope="module")
def campbell(default_map):
    return campbell_view(default_map)


def call(app, fn):
    async def go():
        async with TestClient(TestServer(app)) as client:
            return await fn(client)

    return asyncio.run(go())


def test_a_foreign_host_name_gets_nothing(campbell):
    """Before: 200 with `Host: evil.example:8771`, and the WebSocket opened when Origin
    equalled Host: a DNS-rebinding page could read the saws' status."""
    app = make_app(DashboardHub(["/saw1"]), campbell)

    async def fn(c):
        for path in ("/", "/api/snapshot", "/api/map", "/static/dashboard.js", "/healthz"):
            r = await c.get(path, headers={"Host": EVIL})
            body = await r.text()
            assert r.status == 421, (path, r.status)
            assert "evil" not in body and all("evil" not in v for v in r.headers.values())
        r = await c.get(
            "/ws",
            headers={
                "Host": EVIL,
                "Origin": f"http://{EVIL}",
                "Connection": "Upgrade",
                "Upgrade": "websocket",
                "Sec-WebSocket-Version": "13",
                "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
            },
        )
        assert r.status == 421
        # the loopback names with any port are served
        for host in ("127.0.0.1:8771", "localhost:8771", "[::1]:8771", "LOCALHOST"):
            assert (await c.get("/healthz", headers={"Host": host})).status == 200, host
        for bad in ("", "a" * 400, "127.0.0.1:99999", "127.0.0.1:x"):
            assert (await c.get("/healthz", headers={"Host": bad})).status == 421, bad

    call(app, fn)


def test_configured_host_names_are_served_and_nothing_is_echoed(campbell):
    app = make_app(DashboardHub(["/saw1"]), campbell, allowed_hosts=("saw-hall.local",))

    async def fn(c):
        r = await c.get("/", headers={"Host": "saw-hall.local:8765"})
        assert r.status == 200
        csp = r.headers["Content-Security-Policy"]
        # before: "connect-src 'self' ws://<Host> wss://<Host>"
        assert "saw-hall" not in csp and "connect-src 'self';" in csp
        assert all("saw-hall" not in v for v in r.headers.values())
        assert (await c.get("/", headers={"Host": "127.0.0.1:8765"})).status == 421

    call(app, fn)


def test_host_name_parsing():
    assert host_name("127.0.0.1:80") == "127.0.0.1" and host_name("[::1]:80") == "::1"
    assert host_name("Example.ORG") == "example.org"
    assert host_name(None) is None and host_name("x:70000") is None


def test_a_malformed_request_is_logged_as_one_line(campbell, caplog):
    """Before: aiohttp logged a full traceback per malformed request."""
    one_line_request_errors()
    app = make_app(DashboardHub(["/saw1"]), campbell)

    async def go():
        runner = web.AppRunner(app, handle_signals=False)
        await runner.setup()
        site = web.TCPSite(runner, "127.0.0.1", 0)
        await site.start()
        port = runner.addresses[0][1]
        loop = asyncio.get_running_loop()
        replies = []
        for raw in (
            b"GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Length: nope\r\n\r\n",
            b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03" + bytes(64),  # TLS to plain HTTP
            b"GET /" + b"A" * 20000 + b" HTTP/1.1\r\n\r\n",
        ):
            s = socket.create_connection(("127.0.0.1", port), timeout=5)
            await loop.run_in_executor(None, s.sendall, raw)
            replies.append(await loop.run_in_executor(None, s.recv, 200))
            s.close()
        await asyncio.sleep(0.2)
        await runner.cleanup()
        return replies

    with caplog.at_level(logging.DEBUG, logger="aiohttp"):
        replies = asyncio.run(go())
    assert all(r.startswith(b"HTTP/1.") and b" 400 " in r[:20] for r in replies), replies
    records = [r for r in caplog.records if r.name.startswith("aiohttp.server")]
    assert records, "aiohttp logs nothing about them?"
    for r in records:
        assert r.exc_info is None and r.exc_text is None, r.getMessage()
        assert "\n" not in r.getMessage() and len(r.getMessage()) <= 300
