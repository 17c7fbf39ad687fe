"""The dashboard page in a real headless browser (Playwright, Debian's /usr/bin/chromium).

1. In-process server fed by the test (no ROS): markup in the data is shown as text and
   never runs, saws are selectable, no status for > 2 s turns the page grey, and so does a
   lost connection to the dashboard (which it then re-establishes).
2. End to end over real DDS, every part its own process: the monitor node, the
   dashboard, the scenario publisher. The page must turn red when the simulated saw
   enters the flutter zone, grey once the publisher stops, say so when the node is gone,
   and come back when the node restarts. A screenshot is saved as a test artefact.

Chromium missing is a FAILURE with instructions, never a skip: CI installs it.
"""

from __future__ import annotations

import asyncio
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from rosproc import REPO, monitor_args, processes, ros_env

#: ROS 2 processes on timelines: run alone, in make test's serial pass.
pytestmark = pytest.mark.serial

CHROMIUM = os.environ.get("DASHBOARD_CHROMIUM", "/usr/bin/chromium")
ARTIFACTS = Path(os.environ.get("DASHBOARD_ARTIFACTS", REPO / "tests" / "artifacts"))
DOMAIN = 86
NS = "/saw7"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    """A Playwright browser context on Debian's chromium (fresh user-data dir)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail(
            "Playwright is missing: /work/main/.venv/bin/pip install playwright==1.66.0 "
            "(the browser itself comes from Debian, see below; no `playwright install`)"
        )
    if not (Path(CHROMIUM).is_file() and os.access(CHROMIUM, os.X_OK)):
        pytest.fail(
            f"Chromium not found at {CHROMIUM}: install Debian's browser with "
            "`apt-get update && apt-get install -y chromium` (or point DASHBOARD_CHROMIUM at "
            "a chromium binary). The dashboard's browser tests need it; they are not skipped."
        )
    pw = sync_playwright().start()
    try:
        ctx = pw.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")),
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1400, "height": 900},
        )
        try:
            yield ctx
        finally:
            ctx.close()
    finally:
        pw.stop()


@pytest.fixture
def page(browser):
    pg = browser.new_page()
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.errors = errors  # type: ignore[attr-defined]
    yield pg
    pg.close()
    assert not errors, errors


class ServerThread:
    """The dashboard's aiohttp app on 127.0.0.1:<free port>, in a thread of its own."""

    def __init__(self, app) -> None:
        self.app = app
        self.loop = asyncio.new_event_loop()
        self.ready = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.url = ""

    def _run(self) -> None:
        from aiohttp import web

        asyncio.set_event_loop(self.loop)
        self.runner = web.AppRunner(self.app, handle_signals=False)
        self.loop.run_until_complete(self.runner.setup())
        site = web.TCPSite(self.runner, "127.0.0.1", 0)
        self.loop.run_until_complete(site.start())
        self.url = f"http://127.0.0.1:{self.runner.addresses[0][1]}/"
        self.ready.set()
        self.loop.run_forever()
        self.loop.run_until_complete(self.runner.cleanup())
        self.loop.close()

    def __enter__(self) -> ServerThread:
        self.thread.start()
        assert self.ready.wait(10), "the dashboard server did not start"
        return self

    def __exit__(self, *exc: object) -> None:
        self.loop.call_soon_threadsafe(self.loop.stop)
        self.thread.join(10)


def status(state, message="", saw_id="saw1", speed=2000.0, dom=33.0):
    return {
        "saw_id": saw_id,
        "state": state,
        "level": 0,
        "speed_rpm": speed,
        "zone": "RW(2,0)+ST(0,0) 2417-2474 rpm",
        "zone_start_rpm": 2417.0,
        "zone_end_rpm": 2474.0,
        "dominant_freq_hz": dom,
        "message": message,
    }


def test_page_shows_markup_as_text_selects_saws_and_greys_out(page, default_map):
    from disk_flutter_ros.dashboard.server import make_app
    from disk_flutter_ros.dashboard.viewmodel import DashboardHub, campbell_view

    evil = '<img src=x onerror="window.__pwned=1"><script>window.__pwned=2</script>&lt;b&gt;'
    ns2 = "/saw2"
    hub = DashboardHub(["/saw1", ns2])
    feeding = threading.Event()
    feeding.set()

    def feed():  # the "ROS" side: statuses at 10 Hz while feeding is set
        while feeding.is_set():
            now = time.monotonic()
            hub.on_status("/saw1", status("FLUTTER", message=evil, saw_id=evil), now)
            hub.on_safe_speed(
                "/saw1",
                {
                    "recommended_rpm": 2339.0,
                    "window_start_rpm": 2016.0,
                    "window_end_rpm": 2339.0,
                    "direction": -1,
                    "stop_recommended": False,
                    "reason": evil,
                },
                now,
            )
            hub.on_status(ns2, status("APPROACHING", message="near a zone"), now)
            time.sleep(0.1)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    server = ServerThread(make_app(hub, campbell_view(default_map)))
    try:
        with server:
            page.goto(server.url)
            page.wait_for_selector('#indicator[data-state="error"]', timeout=10_000)
            # Markup in the data is shown as text, and nothing of it runs.
            reason = page.locator("#reason p")
            assert reason.nth(0).text_content() == evil
            assert reason.count() == 1  # the safe-speed reason is under the advice, once
            assert page.text_content("#advice-reason") == evil
            assert page.locator("#reason img, #reason script, #indicator img").count() == 0
            assert page.locator("img").count() == 0
            assert page.evaluate("window.__pwned") is None
            assert evil[:40] in page.text_content("#indicator-saw")
            assert page.text_content("#advice") == "Lower by 339 rpm to 2339 rpm"
            assert page.get_attribute("#indicator", "data-label") == "ERROR"
            assert page.text_content("#headline") == "Blade flutter"
            tab2 = page.locator(f'button.saw-tab[data-ns="{ns2}"]')
            assert tab2.get_attribute("data-state") == "warn"
            # Select the other saw.
            tab2.click()
            page.wait_for_selector('#indicator[data-state="warn"]', timeout=5_000)
            assert page.text_content("#indicator-state") == "APPROACHING · WARN"
            assert page.text_content("#reason p") == "near a zone"
            assert tab2.get_attribute("aria-pressed") == "true"
            # No status for > 2 s: grey, with the reason.
            feeding.clear()
            feeder.join(5)
            t0 = time.monotonic()
            page.wait_for_selector('#indicator[data-state="stale"]', timeout=5_000)
            assert time.monotonic() - t0 < 3.5
            assert page.get_attribute("#indicator", "data-fresh") == "false"
            assert "No flutter status for" in page.text_content("#reason")
            assert page.text_content("#advice") == ""
            assert page.locator('button.saw-tab[data-state="stale"]').count() == 2
        # The dashboard itself went away: grey, "connection lost".
        page.wait_for_selector('#conn[data-conn="lost"]', timeout=10_000)
        assert page.get_attribute("#indicator", "data-state") == "stale"
        assert page.text_content("#indicator-state") == "NO CONNECTION"
        assert page.get_attribute("#speed", "data-stale") == "true"
    finally:
        feeding.clear()


def _wait(page, selector: str, timeout_s: float, logs: dict[str, Path]) -> None:
    """page.wait_for_selector, failing with the processes' logs and the page's text."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    try:
        page.wait_for_selector(selector, timeout=timeout_s * 1000)
    except PlaywrightTimeout:
        tails = "\n".join(
            f"--- {name} ---\n" + "\n".join(p.read_text().splitlines()[-15:])
            for name, p in logs.items()
            if p.exists()
        )
        raise AssertionError(
            f"{selector} not seen within {timeout_s} s; indicator "
            f"{page.get_attribute('#indicator', 'data-state')}/"
            f"{page.text_content('#indicator-state')}, reason {page.text_content('#reason')!r}\n"
            f"{tails}"
        ) from None


def _wait_for_url(log: Path, proc: subprocess.Popen[str], timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for line in log.read_text().splitlines():
            if line.startswith("dashboard: http://"):
                return line.split(" ", 1)[1].strip()
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    raise AssertionError(f"the dashboard did not come up:\n{log.read_text()}")


def test_end_to_end_red_in_the_zone_grey_when_stale_back_after_restart(
    page, default_map, tmp_path, capsys
):
    map_file = tmp_path / "map.json"
    default_map.save(map_file)
    env = ros_env(DOMAIN, tmp_path / "log")
    node_args = monitor_args(
        {"map_file": map_file, "saw_id": "saw7", "publish_spectrum": "true"}, NS
    )
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTIFACTS / "dashboard_flutter.png"
    logs = {n: tmp_path / f"{n}.log" for n in ("node", "dashboard", "pub", "node2")}
    t_start = time.monotonic()
    with processes() as start:
        node = start(node_args, env, tmp_path / "node.log")
        dash_log = tmp_path / "dashboard.log"
        dash = start(
            [
                "-m",
                "disk_flutter_ros.dashboard",
                "--map",
                str(map_file),
                "--namespace",
                NS,
                "/saw2",
                "--port",
                "0",
            ],
            env,
            dash_log,
        )
        url = _wait_for_url(dash_log, dash, 30.0)
        page.goto(url + f"#{NS}")
        _wait(page, "#conn[data-conn='live']", 10, logs)
        # The node is up and has no data yet: it publishes STALE (latched) -> grey, fresh.
        _wait(page, "#indicator[data-state='stale'][data-fresh='true']", 20, logs)
        assert page.locator('button.saw-tab[data-ns="/saw2"][data-state="stale"]').count() == 1

        pub = start(
            [
                str(REPO / "tests" / "ros_scenario_publisher.py"),
                str(map_file),
                NS,
            ],
            env,
            tmp_path / "pub.log",
        )
        t_pub = time.monotonic()
        # Inside the zone from t2 = 10 s on: red within ~30 s.
        _wait(page, "#indicator[data-state='error']", 30, logs)
        t_red = time.monotonic() - t_pub
        assert page.text_content("#indicator-state").startswith(("FLUTTER", "LOCKED_IN"))
        assert page.get_attribute("#indicator", "class") == "indicator error"
        zone = next(z for z in default_map.flutter_zones if not z.open_start and not z.open_end)
        assert page.text_content("#speed") == f"{zone.peak_rpm:.0f} rpm"
        rec = page.text_content("#recommended")
        assert rec.endswith(" rpm") and not zone.start_rpm <= float(rec.split()[0]) <= zone.end_rpm
        assert page.text_content("#advice").startswith(("Lower by", "Raise by"))
        assert "FLUTTER" in page.text_content("#reason")
        page.wait_for_timeout(1500)  # let the trail and the spectrum peaks build up
        page.screenshot(path=str(shot), full_page=True)
        history = page.text_content("#transitions")
        assert "FLUTTER" in history and "APPROACHING" in history, history

        # The publisher stops: the node goes STALE, the page grey.
        assert pub.wait(timeout=40) == 0, (tmp_path / "pub.log").read_text()
        t_stop = time.monotonic()
        _wait(page, "#indicator[data-state='stale']", 10, logs)
        t_grey = time.monotonic() - t_stop
        assert page.get_attribute("#indicator", "data-label") == "STALE"
        page.screenshot(path=str(ARTIFACTS / "dashboard_stale.png"), full_page=True)

        # The node goes away: still grey, and the page says no status arrives.
        os.killpg(node.pid, signal.SIGINT)
        assert node.wait(timeout=10) == 0
        _wait(page, "#indicator[data-fresh='false']", 6, logs)
        assert "No flutter status for" in page.text_content("#reason")
        # The node restarts: its latched status comes back on the same page.
        node2 = start(node_args, env, tmp_path / "node2.log")
        _wait(page, "#indicator[data-fresh='true']", 30, logs)
        assert page.get_attribute("#indicator", "data-state") == "stale"  # no sensor data
        assert "NO DATA" in page.text_content("#reason")
        assert dash.poll() is None and node2.poll() is None
    assert dash.returncode == 0, dash_log.read_text()
    with capsys.disabled():
        sys.stdout.write(
            f"\n[dashboard e2e] red {t_red:.1f} s after the publisher started, grey "
            f"{t_grey:.1f} s after it stopped, total {time.monotonic() - t_start:.1f} s\n"
            f"[dashboard e2e] screenshot: {shot}\n"
        )
    assert shot.stat().st_size > 10_000
    if shutil.which("file"):
        assert "PNG" in subprocess.run(["file", str(shot)], capture_output=True, text=True).stdout


#: Screenshots of each state (copies are committed under docs/dashboard/).
DOCS = ARTIFACTS / "dashboard"


def _safe(rec, direction, reason, crossing=""):
    return {
        "recommended_rpm": rec,
        "window_start_rpm": 2016.0,
        "window_end_rpm": 2339.0,
        "direction": direction,
        "stop_recommended": False,
        "reason": reason,
        "crossing": crossing,
    }


def test_stale_values_greyed_map_mismatch_and_a_screenshot_of_each_state(page, default_map):
    """Each state as the operator sees it (screenshots in tests/artifacts/dashboard/,
    copies committed in docs/dashboard/), the old values of a blind node greyed with their
    age, and a map of another disk shown as a fault."""
    from disk_flutter_ros.dashboard.server import make_app
    from disk_flutter_ros.dashboard.viewmodel import DashboardHub, campbell_view
    from disk_flutter_ros.vocabulary import STATE_LEVEL, State, map_id

    mine = map_id(default_map.model_sha256)
    hub = DashboardHub(["/saw1"], map_id=mine)
    scene = {"status": None, "safe": None, "speed": None}
    feeding = threading.Event()
    feeding.set()

    def feed():
        while feeding.is_set():
            now = time.monotonic()
            if scene["status"] is not None:
                hub.on_status("/saw1", scene["status"], now)
            if scene["safe"] is not None:
                hub.on_safe_speed("/saw1", scene["safe"], now)
            if scene["speed"] is not None:
                hub.on_speed("/saw1", scene["speed"], now)
                st = scene["status"] or {}
                level = int(STATE_LEVEL.get(State(st.get("state", "STALE")), 3))
                hub.on_diagnostic(level, "/saw1/flutter_monitor", st.get("message", ""), now)
            time.sleep(0.1)

    def show(state, speed, message, safe, dom=6.4, **extra):
        st = status(state, message=message, speed=speed, dom=dom)
        st.update(map_id=mine, matched_line="RW(2,0)", matched_line_freq_hz=6.42)
        st.update(amplitude_m=4.6e-4 if state in ("FLUTTER", "LOCKED_IN") else 2e-5)
        st.update(extra)
        scene.update(status=st, safe=safe, speed=speed)

    DOCS.mkdir(parents=True, exist_ok=True)
    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    stay = _safe(2200.0, 0, "2200 rpm is in the stable window 2016-2339 rpm: stay")
    down = _safe(
        2339.0,
        -1,
        "2456 rpm is inside flutter zone RW(2,0)+ST(0,0) 2417-2474 rpm; the nearest stable "
        "speed is 2339 rpm (117 rpm below, window 2016-2339 rpm)",
        "on the way: critical speed 2384 rpm; no stable speed short of it: pass quickly with "
        "no feed, or stop the saw and restart",
    )
    scenes = [
        ("ok", "OK", 2200.0, "OK at 2200 rpm: 217 rpm from the nearest zone.", stay, 33.0),
        ("approaching", "APPROACHING", 2390.0,
         "APPROACHING flutter zone RW(2,0)+ST(0,0) 2417-2474 rpm: 2390 rpm is 27 rpm below "
         "it: lower the speed to 2339 rpm.", _safe(2339.0, -1, "27 rpm below the zone"), 6.9),
        ("flutter", "FLUTTER", 2456.0,
         "FLUTTER at 2456 rpm in zone RW(2,0)+ST(0,0) 2417-2474 rpm: 6.4 Hz component "
         "growing at 0.45 1/s (460 µm): lower the speed to 2339 rpm now.", down, 6.4),
        ("sensor_fault", "SENSOR_FAULT", 2200.0,
         "SENSOR FAULT: probe p1: flat line (std 0 m over 0.50 s). Flutter monitoring is "
         "unreliable: check that sensor, its cable and its settings.", stay, 33.0),
    ]  # fmt: skip
    server = ServerThread(make_app(hub, campbell_view(default_map)))
    try:
        with server:
            page.goto(server.url + "#/saw1")
            for name, state, speed, message, safe, dom in scenes:
                show(state, speed, message, safe, dom=dom)
                want = {"OK": "ok", "APPROACHING": "warn", "FLUTTER": "error"}.get(state, "fault")
                page.wait_for_selector(f'#indicator[data-state="{want}"]', timeout=5_000)
                page.wait_for_timeout(400)
                page.screenshot(path=str(DOCS / f"{name}.png"), full_page=True)
            assert page.text_content("#headline") == "Sensor fault: monitoring unreliable"
            # A sensor fault is not flutter's red.
            fault_bg = page.eval_on_selector(
                "#indicator", "e => getComputedStyle(e).backgroundColor"
            )
            show("FLUTTER", 2456.0, scenes[2][3], down)
            page.wait_for_selector('#indicator[data-state="error"]', timeout=5_000)
            flutter_bg = page.eval_on_selector(
                "#indicator", "e => getComputedStyle(e).backgroundColor"
            )
            assert fault_bg != flutter_bg
            # The biggest number is the recommended speed, with direction and change.
            assert page.text_content("#recommended") == "2339 rpm"
            assert page.text_content("#advice") == "Lower by 117 rpm to 2339 rpm"
            assert "critical speed 2384 rpm" in page.text_content("#crossing")
            sizes = page.evaluate(
                """() => [...document.querySelectorAll('#status-panel *')]
                   .filter(e => e.textContent.trim() && e.children.length === 0)
                   .map(e => [e.id, parseFloat(getComputedStyle(e).fontSize)])"""
            )
            numbers = {i: f for i, f in sizes if i in ("recommended", "speed")}
            assert numbers["recommended"] == max(f for i, f in sizes if i != "headline")
            # The same sentence is not repeated: the message once on the page.
            assert page.text_content("#status-panel").count("6.4 Hz component growing") == 1
            assert "reflected wave" in page.text_content("#details")

            # The saw stops: the node goes on publishing STALE with its last values.
            show("STALE", 2456.0, "NO DATA: speed: no data for 3.0 s. The monitor is blind.",
                 down)  # fmt: skip
            scene["speed"] = None
            page.wait_for_selector(
                '#indicator[data-state="stale"][data-fresh="true"]', timeout=5_000
            )
            page.wait_for_timeout(2500)
            assert page.get_attribute("#speed", "data-stale") == "true"
            age = page.text_content("#speed .age")
            assert age.endswith(" s old") and float(age.split()[0]) >= 2.0, age
            assert page.get_attribute("#details", "data-stale") == "true"
            assert "not live" in page.text_content("#details-age")
            colour = page.eval_on_selector("#speed", "e => getComputedStyle(e).color")
            assert colour == "rgb(156, 163, 175)"  # greyed
            assert page.get_attribute("#recommend-box", "data-stale") == "true"
            rec_colour = page.eval_on_selector("#recommended", "e => getComputedStyle(e).color")
            assert rec_colour == "rgb(156, 163, 175)"  # old advice greyed too
            rows = page.text_content("#details")
            assert "Measured values" in rows and "s old (the monitor has no current data)" in rows
            page.screenshot(path=str(DOCS / "stale_values.png"), full_page=True)

            # The node runs another disk's map: a fault, and nothing drawn on the diagram.
            show("OK", 2200.0, scenes[0][3], stay, dom=33.0, map_id="0123456789abcdef")
            scene["speed"] = 2200.0
            page.wait_for_selector('#indicator[data-state="fault"]', timeout=5_000)
            assert page.text_content("#indicator-state").startswith("MAP MISMATCH")
            assert page.text_content("#headline") == "Wrong map on this display"
            assert "0123456789abcdef" in page.text_content("#reason")
            assert mine in page.text_content("#reason")
            page.wait_for_timeout(400)
            page.screenshot(path=str(DOCS / "map_mismatch.png"), full_page=True)

            # No status at all any more: grey, "no status".
            scene.update(status=None, safe=None, speed=None)
            page.wait_for_selector('#indicator[data-fresh="false"]', timeout=6_000)
            assert "No flutter status for" in page.text_content("#reason")
            page.screenshot(path=str(DOCS / "no_status.png"), full_page=True)
    finally:
        feeding.clear()
        feeder.join(5)


def test_calibrated_zones_beside_the_nominal_ones(page, default_map, tmp_path):
    """With the node's live calibration (its latched ``calibration`` topic), the page says
    the estimate and draws the calibrated zones (violet) beside the map's nominal ones."""
    import json

    from disk_flutter_ros.dashboard.server import make_app
    from disk_flutter_ros.dashboard.viewmodel import DashboardHub, campbell_view

    hub = DashboardHub(["/saw1"])
    cal = {
        "state": "calibrated",
        "estimates": {"rim_temperature_rise_k": {"value": 2.82, "std": 0.09}},
        "zones_rpm": [[2260.0, 2328.0], [2449.0, 2512.0]],
        "nominal_zones_rpm": [[z.start_rpm, z.end_rpm] for z in default_map.flutter_zones],
    }
    feeding = threading.Event()
    feeding.set()

    def feed():
        while feeding.is_set():
            now = time.monotonic()
            st = status("LOCKED_IN", message="locked in the calibrated zone", speed=2282.0)
            st.update(zone="RW(2,0)+ST(0,0) 2260-2328 rpm", zone_start_rpm=2260.0)
            st.update(zone_end_rpm=2328.0, dominant_freq_hz=6.8)
            hub.on_status("/saw1", st, now)
            hub.on_calibration("/saw1", json.dumps(cal), now)
            time.sleep(0.1)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        with ServerThread(make_app(hub, campbell_view(default_map))) as server:
            page.goto(server.url)
            page.wait_for_selector('#indicator[data-state="error"]', timeout=10_000)
            page.wait_for_function(
                "document.getElementById('calibration').textContent.length > 0", timeout=5_000
            )
            text = page.text_content("#calibration")
            assert "Calibration calibrated" in text and "2.82 ± 0.09" in text, text
            artifacts = Path(__file__).parent / "artifacts"
            artifacts.mkdir(exist_ok=True)
            page.screenshot(path=str(artifacts / "dashboard_calibrated.png"), full_page=True)
    finally:
        feeding.clear()
        feeder.join(5)
