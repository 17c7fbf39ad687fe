"""The dashboard's web server without a browser and without ROS: routes, headers, the
WebSocket protocol (hello, then live updates), cross-origin refusal, CLI errors."""

from __future__ import annotations

import asyncio
import json

import pytest
from aiohttp import WSMsgType
from aiohttp.test_utils import TestClient, TestServer

from disk_flutter_ros.dashboard.app import main
from disk_flutter_ros.dashboard.server import make_app
from disk_flutter_ros.dashboard.viewmodel import DashboardHub, campbell_view


@pytest.fixture(scope="module")
def campbell(default_map):
    return campbell_view(default_map)


def status(state, message="m"):
    return {"saw_id": "saw1", "state": state, "level": 0, "speed_rpm": 1000.0, "message": message}


def call(app, fn):
    async def go():
        async with TestClient(TestServer(app)) as client:
            return await fn(client)

    return asyncio.run(go())


def test_page_and_assets_with_a_strict_content_security_policy(campbell):
    app = make_app(DashboardHub(["/saw1"]), campbell)

    async def fn(c):
        r = await c.get("/")
        assert r.status == 200 and r.content_type == "text/html"
        csp = r.headers["Content-Security-Policy"]
        assert "script-src 'self'" in csp and "unsafe-inline" not in csp
        assert r.headers["X-Content-Type-Options"] == "nosniff"
        body = await r.text()
        assert '<script src="/static/dashboard.js"></script>' in body
        assert 'id="indicator"' in body
        r = await c.get("/static/dashboard.js")
        assert r.status == 200 and r.content_type == "text/javascript"
        r = await c.get("/static/dashboard.css")
        assert r.status == 200 and r.content_type == "text/css"
        for bad in ("/static/index.html", "/static/..%2fserver.py", "/static/nope.js"):
            assert (await c.get(bad)).status == 404, bad
        assert (await c.get("/favicon.ico")).status == 204
        r = await c.get("/api/map")
        assert await r.json() == json.loads(json.dumps(campbell))
        r = await c.get("/api/snapshot")
        snap = await r.json()
        assert [s["namespace"] for s in snap["saws"]] == ["/saw1"]
        assert snap["saws"][0]["indicator"] == "stale"
        assert (await c.get("/healthz")).status == 200

    call(app, fn)


def test_health_reports_a_dead_ros_thread(campbell):
    app = make_app(DashboardHub(["/saw1"]), campbell, healthy=lambda: False)

    async def fn(c):
        r = await c.get("/healthz")
        assert r.status == 503

    call(app, fn)


def test_websocket_hello_then_live_updates(campbell):
    hub = DashboardHub(["/saw1", "/saw2"])
    now = [100.0]
    app = make_app(hub, campbell, clock=lambda: now[0], push_hz=20.0)

    async def fn(c):
        ws = await c.ws_connect("/ws")
        hello = json.loads((await ws.receive(timeout=5)).data)
        assert hello["type"] == "hello"
        assert hello["namespaces"] == ["/saw1", "/saw2"]
        assert hello["stale_after_s"] == 2.0
        assert len(hello["map"]["branches"]) == len(campbell["branches"])
        first = json.loads((await ws.receive(timeout=5)).data)
        assert first["type"] == "update"
        assert [s["indicator"] for s in first["saws"]] == ["stale", "stale"]
        hub.on_status("/saw2", status("FLUTTER", "<b>x</b>"), now=100.0)
        hub.on_status("/saw1", status("OK"), now=100.0)
        for _ in range(50):
            msg = json.loads((await ws.receive(timeout=5)).data)
            if msg["saws"][1]["indicator"] == "error":
                break
        assert msg["saws"][0]["indicator"] == "ok"
        assert msg["saws"][1]["reason"][0] == "<b>x</b>"
        now[0] = 102.5  # no status for 2.5 s: pushed as stale without any new message
        for _ in range(50):
            msg = json.loads((await ws.receive(timeout=5)).data)
            if msg["saws"][0]["indicator"] == "stale":
                break
        assert [s["indicator"] for s in msg["saws"]] == ["stale", "stale"]
        await ws.close()
        assert ws.closed

    call(app, fn)


def test_cross_origin_websocket_is_refused(campbell):
    app = make_app(DashboardHub(["/saw1"]), campbell)

    async def fn(c):
        r = await c.get(
            "/ws",
            headers={
                "Origin": "http://evil.example",
                "Connection": "Upgrade",
                "Upgrade": "websocket",
                "Sec-WebSocket-Version": "13",
                "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
            },
        )
        assert r.status == 403
        host = f"{c.server.host}:{c.server.port}"
        ws = await c.ws_connect("/ws", headers={"Origin": f"http://{host}"})
        msg = await ws.receive(timeout=5)
        assert msg.type == WSMsgType.TEXT and json.loads(msg.data)["type"] == "hello"
        await ws.close()

    call(app, fn)


def test_cli_reports_bad_options(capsys, tmp_path):
    assert main(["--map", str(tmp_path / "missing.json")]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err
    assert main(["--namespace", "/bad name"]) == 2
    assert "--namespace" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--map", "a.json", "--disk", "b.toml"])  # mutually exclusive


def test_port_in_use_is_an_error_and_ros_is_shut_down(capsys, tmp_path, monkeypatch, default_map):
    import socket
    import threading

    monkeypatch.setenv("ROS_DOMAIN_ID", "87")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path / "log"))
    map_file = tmp_path / "map.json"
    default_map.save(map_file)
    threads = threading.active_count()
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        assert main(["--map", str(map_file), "--port", str(port)]) == 2
    err = capsys.readouterr().err
    assert "cannot listen" in err and str(port) in err
    assert threading.active_count() <= threads  # the ROS thread was stopped
