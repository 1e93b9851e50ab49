"""The operator console in a real browser: headless Chromium from the system's package,
driven by Playwright's Python API (no browser of Playwright's own). Skips with one line
where no chromium is installed. Screenshots go to ``runs/screenshots/``."""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagless.console.app import run_console
from lagless.console.replay import replay
from served import free_port

SCREENSHOTS = Path(__file__).resolve().parent.parent / "runs" / "screenshots"
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium here (apt-get install chromium)")


def _console(
    duration: float, out: Path | None = None, runs: int = 1
) -> tuple[threading.Thread, dict[str, Any], threading.Event]:
    """A console of ``direct`` for ``duration`` [s] in a thread (its page in ``got`` once
    ready, its first run once done, and all its ``runs``), and the event that ends it early."""
    settings = [f"duration={duration}", "delay=0.2"]
    port = free_port()
    got: dict[str, Any] = {}
    ready = threading.Event()
    stop = threading.Event()

    def on_ready(page: Any) -> None:
        got["page"] = page
        ready.set()

    def run() -> None:
        got["runs"] = run_console(
            "direct", settings, port=port, stop=stop, on_ready=on_ready, out=out, runs=runs
        )
        got["run"] = got["runs"][0]

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(30.0), "the console did not start"
    got["url"] = f"http://127.0.0.1:{port}"
    return thread, got, stop


def test_the_page_loads_and_shows_the_scene_and_a_reload_and_second_tab_break_nothing() -> None:
    from playwright.sync_api import sync_playwright

    thread, got, stop = _console(90.0)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / "console_direct.png"
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            page.goto(got["url"])
            page.wait_for_selector("canvas", timeout=20_000)
            page.get_by_text("round trip").first.wait_for(timeout=20_000)  # the status panel came
            second = browser.new_page(viewport={"width": 640, "height": 400})  # a second tab
            second.goto(got["url"])
            second.get_by_text("round trip").first.wait_for(timeout=20_000)
            second.get_by_text("Observing").first.wait_for(timeout=20_000)  # read-only
            driver = got["page"].driver
            page.reload()  # and a reload of the first: it drives again
            page.get_by_text("round trip").first.wait_for(timeout=20_000)
            page.get_by_text("Reset").first.wait_for(timeout=20_000)
            assert got["page"].driver not in (None, driver)
            assert second.get_by_text("Take the controls").count() == 1
            before = got["page"].updates
            time.sleep(1.0)
            assert got["page"].updates > before  # still updated, both tabs open
            page.screenshot(path=str(shot))
            second.screenshot(path=str(SCREENSHOTS / "console_direct_second_tab.png"))
        finally:
            browser.close()
    stop.set()
    thread.join(30.0)
    run = got["run"]
    print(f"screenshot: {shot}; page updates {run.page_rate_hz:.1f} Hz")
    assert run.page_rate_hz >= 30.0
    image = shot.read_bytes()
    assert image[:8] == b"\x89PNG\r\n\x1a\n" and len(image) > 10_000
    shown = got["page"]
    objects = (shown.scenario.wall, shown.scenario.robot, shown.command, shown.force)
    names = {h.name for h in objects}
    assert names == {"/scene/wall", "/remote/robot", "/operator/command", "/operator/force"}
    assert all(h.visible for h in objects)
    pixels = np.frombuffer(image, dtype=np.uint8)
    assert pixels.std() > 10  # not a blank page


def _browser(p: Any) -> Any:
    return p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--enable-unsafe-swiftshader"])


def test_a_drag_of_the_gizmo_moves_the_robot_and_letting_go_holds_it(tmp_path: Path) -> None:
    """The page's gizmo dragged along x with the mouse (the deadman held while dragging):
    the robot, as the operator's side sees it reported, goes where the handle was put, and
    once the drag ends the robot side holds (the safety layer's watchdog state HOLDING or
    the deadman's release) within its 0.25 s timeout. The saved run replays bit for bit."""
    from playwright.sync_api import sync_playwright

    from lagless.safety import SafetyState

    thread, got, stop = _console(90.0, out=tmp_path)
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            page.goto(got["url"])
            page.get_by_text("round trip").first.wait_for(timeout=20_000)
            time.sleep(1.0)
            page.mouse.move(612, 397)  # on the gizmo's x arrow, from the console's initial camera
            page.mouse.down()
            for k in range(1, 16):
                page.mouse.move(612 + 3 * k, 397 - 0.8 * k)
                time.sleep(0.02)
            time.sleep(2.0)  # held still: the deadman stays held
            page.screenshot(path=str(SCREENSHOTS / "console_direct_drag.png"))
            page.mouse.up()
            time.sleep(1.0)
        finally:
            browser.close()
    stop.set()
    thread.join(30.0)
    s = got["run"].series
    enabled = s["enabled"] > 0.5
    assert enabled.any(), "the drag never held the deadman"
    first, last = int(np.argmax(enabled)), len(enabled) - 1 - int(np.argmax(enabled[::-1]))
    moved = s["command"][last] - s["command"][first]
    print(f"command moved {1e3 * moved} mm; drag rate {got['run'].drag_rate_hz:.0f} Hz")
    assert moved[0] > 0.005 and abs(moved[1]) < 0.005  # along x, by centimetres
    # the robot, as reported, where the handle was put (before the drag's end)
    assert np.linalg.norm(s["reported"][last] - s["command"][last]) < 0.003
    # let go: the robot side holds within its watchdog's timeout of the last command
    after = s["time"] > s["time"][last] + 0.3
    state = s["safety_state"][after]
    assert len(state) and (state != SafetyState.ACTIVE).all()

    done = replay(got["run"].folder)
    assert done.same and done.compared > 20, done.differ


def test_pause_stops_the_run_and_reset_starts_a_new_one_with_the_knobs() -> None:
    """Pause on the page stops the run's time; Start resumes it; a new round trip in the
    knob and Reset end the run and make a new one with it, which waits for Start."""
    from playwright.sync_api import sync_playwright

    thread, got, stop = _console(90.0, runs=2)
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 800})
            page.goto(got["url"])
            page.get_by_role("button", name="Pause").wait_for(timeout=20_000)
            page.get_by_role("button", name="Pause").click()
            page.get_by_role("button", name="Start").wait_for(timeout=5_000)
            time.sleep(0.3)
            text = page.get_by_text("round trip").first.inner_text()
            time.sleep(1.0)
            assert page.get_by_text("round trip").first.inner_text() == text  # the run's time stood
            page.get_by_role("button", name="Start").click()
            page.get_by_role("button", name="Pause").wait_for(timeout=5_000)
            knob = page.get_by_label("round trip [s]")
            knob.fill("0.4")
            knob.press("Enter")
            time.sleep(0.3)
            page.get_by_role("button", name="Reset").click()
            page.get_by_text("press Start").first.wait_for(timeout=10_000)
            page.get_by_role("button", name="Start").click()
            time.sleep(1.5)
            page.screenshot(path=str(SCREENSHOTS / "console_direct_controls.png"))
        finally:
            browser.close()
    stop.set()
    thread.join(30.0)
    first, second = got["runs"]
    assert first.ended == "reset" and second.ended == "stopped"
    assert first.result.config["delay"] == 0.2 and second.result.config["delay"] == 0.4
    assert second.ticks > 500  # it ran once started
