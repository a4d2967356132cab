"""A real server on loopback: a burst of malformed requests, and a real browser."""

from __future__ import annotations

import os
import time
from pathlib import Path

import httpx
import pytest

CHROMIUM = Path("/usr/bin/chromium")
BROWSER_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]


def test_server_survives_a_burst_of_malformed_requests(live_server: str) -> None:
    bad_requests = [
        ("POST", "/api/targets", b"{not json"),
        ("POST", "/api/targets", b'{"level_pct": [1, 2]}'),
        ("POST", "/api/targets", b'{"level_pct": 1e999}'),
        ("POST", "/api/manual", b'{"devices": [null, 1, 2, 3, 4]}'),
        ("POST", "/api/reset", b'{"initial_condition": {"pressure_kgcm2": -5}}'),
        ("POST", "/api/speed", b"\x00\xff\xfe"),
        ("POST", "/api/controller", b'{"mode": "' + b"x" * 5000 + b'"}'),
        ("POST", "/api/step", b'{"minutes": 99999999}'),
        ("GET", "/api/state?trend_from=abc", b""),
        ("DELETE", "/api/state", b""),
        ("GET", "/static/../../etc/passwd", b""),
        ("GET", "/nowhere", b""),
    ]
    started = time.time()
    with httpx.Client(base_url=live_server, timeout=10) as http:
        before = http.get("/api/state").json()["time_s"]
        for i in range(240):  # bounded burst, loopback only
            method, path, body = bad_requests[i % len(bad_requests)]
            response = http.request(
                method, path, content=body, headers={"content-type": "application/json"}
            )
            assert 400 <= response.status_code < 500, (path, response.status_code)
        assert time.time() - started < 60
        time.sleep(1.0)
        state = http.get("/api/state")
        assert state.status_code == 200
        assert state.json()["time_s"] > before  # still running


def test_browser_drives_the_console(live_server: str, tmp_path: Path) -> None:
    if not CHROMIUM.exists():
        if os.environ.get("CI"):
            pytest.fail("Debian chromium missing: .ci/run installs it")
        pytest.skip("Debian chromium not installed here (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), args=BROWSER_ARGS)
        page = browser.new_page(viewport={"width": 1300, "height": 900})
        page.goto(live_server + "/")
        page.wait_for_function(
            "window.consoleState && window.consoleState.trend_points > 2", timeout=30_000
        )
        points = page.evaluate("window.consoleState.trend_points")
        # new targets; the refusal of a bad one is shown to the operator
        page.fill("#t-v", "150")
        page.click("#apply-targets")
        page.wait_for_function(
            "document.getElementById('message').textContent.includes('allowed range')"
        )
        page.fill("#t-p", "29")
        page.fill("#t-v", "55")
        page.click("#apply-targets")
        page.wait_for_function(
            "window.consoleState.target.level_pct === 55 && "
            "window.consoleState.target.pressure_kgcm2 === 29"
        )
        page.wait_for_function(
            f"window.consoleState.trend_points > {points + 3}", timeout=30_000
        )  # the trend goes on with the new band
        # manual mode, then move a slider
        page.check("input[name=mode][value=manual]")
        page.wait_for_function("window.consoleState.mode === 'manual'")
        page.eval_on_selector(
            "#slider-heater", "s => { s.value = 0.9; s.dispatchEvent(new Event('change')); }"
        )
        page.wait_for_function("window.consoleState.setpoints.heater === 0.9")
        page.wait_for_function("window.consoleState.devices.heater > 0.89", timeout=30_000)
        shot = tmp_path / "console.png"
        page.screenshot(path=str(shot))
        assert shot.stat().st_size > 20_000
        browser.close()
