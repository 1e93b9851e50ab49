"""The operator console in a real browser: headless Chromium from the system's package,
driven by Playwright's Python API (no browser of Playwright's own). Skips with one line
where no chromium is installed. Screenshots go to ``runs/screenshots/``."""

from __future__ import annotations

import shutil
import signal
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
    duration: float,
    out: Path | None = None,
    runs: int = 1,
    scenario: str = "direct",
    settings: tuple[str, ...] = ("delay=0.2",),
    autostart: bool = True,
    seed: int = 0,
) -> tuple[threading.Thread, dict[str, Any], threading.Event]:
    """A console of ``scenario`` for ``duration`` [s] (0: the scenario's own) in a thread (its
    page in ``got`` once ready, its first run once done, and all its ``runs``), and the
    event that ends it early."""
    settings = (*settings, f"duration={duration}")
    port = free_port()
    got: dict[str, Any] = {}
    ready = threading.Event()
    stop = threading.Event()

    def on_ready(page: Any) -> None:
        got["page"] = page
        ready.set()

    def run() -> None:
        got["runs"] = run_console(
            scenario,
            settings,
            port=port,
            stop=stop,
            on_ready=on_ready,
            out=out,
            runs=runs,
            autostart=autostart,
            seed=seed,
        )
        got["run"] = got["runs"][0]

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    assert ready.wait(30.0), "the console did not start"
    got["url"] = f"http://127.0.0.1:{port}"
    return thread, got, stop


def _browser(p: Any) -> Any:
    return p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox", "--enable-unsafe-swiftshader"])


def test_a_console_session_in_two_tabs(tmp_path: Path) -> None:
    """One console of ``direct``, in one browser, step by step:

    1. the page loads with its objects; a second tab is a read-only observer; a reload of
       the first tab drives again; both stay updated;
    2. the gizmo dragged along x with the mouse (the deadman held while dragging): the robot
       starts one forward delay after the command and, as the operator's side sees it
       reported, goes where the handle was put; once the drag ends the robot side holds (the
       watchdog's HOLDING or the deadman's release) within its 0.25 s timeout;
    3. Pause stops the run's time and Start resumes it; a new round trip in the knob and
       Reset end the run and make a new one with it, which waits for Start;
    4. the first run, saved, replays bit for bit.
    """
    from playwright.sync_api import sync_playwright

    from lagless.safety import SafetyState

    thread, got, stop = _console(90.0, out=tmp_path, runs=2, autostart=False)  # (the tabs load quicker)
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    shot = SCREENSHOTS / "console_direct.png"
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(got["url"])
            page.wait_for_selector("canvas", timeout=20_000)
            page.get_by_text("round trip").first.wait_for(timeout=20_000)  # the status panel came
            second = browser.new_page(viewport={"width": 640, "height": 400})  # a second tab
            second.goto(got["url"])
            second.get_by_text("round trip").first.wait_for(timeout=20_000)
            second.get_by_text("Observing").first.wait_for(timeout=20_000)  # read-only
            driver = got["page"].driver
            page.reload()  # and a reload of the first: it drives again
            page.get_by_role("button", name="Start").wait_for(timeout=20_000)
            assert got["page"].driver not in (None, driver)
            assert second.get_by_text("Take the controls").count() == 1
            before = got["page"].updates
            time.sleep(1.0)
            assert got["page"].updates > before  # still updated, both tabs open
            page.screenshot(path=str(shot))
            second.screenshot(path=str(SCREENSHOTS / "console_direct_second_tab.png"))
            second.close()  # (two tabs rendering in software starve the two cores)
            page.get_by_role("button", name="Start").click()
            page.get_by_role("button", name="Pause").wait_for(timeout=5_000)
            time.sleep(0.5)

            camera = next(iter(got["page"].server.get_clients().values())).camera
            page.mouse.move(*_project(camera, (0.035, 0.0, 0.0)))  # on the gizmo's x arrow
            page.mouse.down()
            for k in range(1, 6):  # 3 cm along x, on the screen
                page.mouse.move(*_project(camera, (0.035 + 0.006 * k, 0.0, 0.0)))
            time.sleep(1.5)  # held still: the deadman stays held
            page.screenshot(path=str(SCREENSHOTS / "console_direct_drag.png"))
            page.mouse.up()
            time.sleep(1.0)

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
            time.sleep(1.0)
            page.screenshot(path=str(SCREENSHOTS / "console_direct_controls.png"))
        finally:
            browser.close()
    stop.set()
    thread.join(30.0)
    first, again = got["runs"]
    print(f"screenshot: {shot}; page updates {first.page_rate_hz:.1f} Hz; drag {first.drag_rate_hz:.0f} Hz")
    # 1. the page and its objects
    assert first.page_rate_hz >= 30.0
    image = shot.read_bytes()
    assert image[:8] == b"\x89PNG\r\n\x1a\n" and len(image) > 10_000
    assert np.frombuffer(image, dtype=np.uint8).std() > 10  # not a blank page
    shown = got["page"]
    objects = (shown.scenario.wall, shown.scenario.robot, shown.command, shown.force)
    assert {h.name for h in objects} == {
        "/scene/wall",
        "/remote/robot",
        "/operator/command",
        "/operator/force",
    }
    assert all(h.visible for h in objects)
    # 2. the drag moved the robot, and letting go held it
    s = first.series
    enabled = s["enabled"] > 0.5
    assert enabled.any(), "the drag never held the deadman"
    start, last = int(np.argmax(enabled)), len(enabled) - 1 - int(np.argmax(enabled[::-1]))
    moved = s["command"][last] - s["command"][start]
    print(f"command moved {1e3 * moved} mm")
    assert moved[0] > 0.005 and abs(moved[1]) < 0.005  # along x, by centimetres
    assert np.linalg.norm(s["reported"][last] - s["command"][last]) < 0.003  # the robot, reported, there
    # the robot starts one forward delay (0.1 s) after the command: not before, and after at
    # most the safety layer's start of its ramp back from the hold
    began = s["time"][start + int(np.argmax(s["command"][start:, 0] > s["command"][start, 0] + 5e-4))]
    t, robot = first.result.time, first.result.series["robot_position"][:, 0]
    base = robot[np.argmin(np.abs(t - began))]
    followed = t[np.argmax((t > began) & (robot > base + 5e-4))]
    print(f"the robot followed {1e3 * (followed - began):.0f} ms after the command")
    assert 0.1 <= followed - began <= 0.35
    after = (s["time"] > s["time"][last] + 0.3) & (s["time"] < s["time"][last] + 1.0)
    state = s["safety_state"][after]
    assert len(state) and (state != SafetyState.ACTIVE).all()
    # 3. the controls
    assert first.ended == "reset" and again.ended == "stopped"
    assert first.result.config["delay"] == 0.2 and again.result.config["delay"] == 0.4
    # 4. the replay
    done = replay(first.folder)
    assert done.same and done.compared > 20, done.differ


VIEWPORT = {"width": 840, "height": 520}  # small: software rendering draws its frames quicker


def _project(camera: Any, point: tuple[float, float, float]) -> tuple[float, float]:
    """The pixel where the tab's ``camera`` (viser's, a vertical field of view) shows the
    scene's ``point`` [m], in a :data:`VIEWPORT` page."""
    eye, target, up = (
        np.asarray(v, dtype=float) for v in (camera.position, camera.look_at, camera.up_direction)
    )
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    d = np.asarray(point, dtype=float) - eye
    scale = np.tan(camera.fov / 2) * float(d @ forward)
    width, height = VIEWPORT["width"], VIEWPORT["height"]
    x = float(d @ right) / (scale * width / height)
    y = float(d @ true_up) / scale
    return (x + 1) / 2 * width, (1 - y) / 2 * height


def _blue_square(page: Any) -> tuple[float, float]:
    """The pixel centre of the handle's xy slider (drei's #2080ff square, drawn as
    (54, 142, 226)) on ``page``, once it is drawn."""
    import io

    import matplotlib.image as mpimg

    for _ in range(40):
        rgb = (mpimg.imread(io.BytesIO(page.screenshot()))[..., :3] * 255).astype(int)
        mask = (np.abs(rgb - np.array([54, 142, 226])) <= 16).all(axis=-1)
        mask[:, rgb.shape[1] - 360 :] = False  # not the control panel's blue buttons, on the right
        rows, cols = np.nonzero(mask)
        if len(rows) > 20:
            return float(np.median(cols)), float(np.median(rows))
        time.sleep(0.25)
    raise AssertionError("the handle's xy slider is not on the page")


def _homography(pixels: list[tuple[float, float]], points: list[np.ndarray]) -> np.ndarray:
    """The 3 x 3 map from pixels to plane points (the direct linear transform)."""
    rows = []
    for (u, v), (x, y) in zip(pixels, points, strict=True):
        rows.append([u, v, 1, 0, 0, 0, -x * u, -x * v, -x])
        rows.append([0, 0, 0, u, v, 1, -y * u, -y * v, -y])
    return np.linalg.svd(np.array(rows))[2][-1].reshape(3, 3)


SMOOTHING_LAG = 0.08  # [s]: the browser device's path behind 20 Hz events (lagless bench --console)


def _pointer_lag(
    sent: list[tuple[float, np.ndarray]], seen: list[tuple[float, np.ndarray]], lag: float
) -> float:
    """The lag [s] from the pointer moves ``sent`` (when, where) to the handle positions the
    page ``seen`` (when, where) over the last second: the shift that best lines them up, or
    ``lag`` while the handle has hardly moved."""
    now = seen[-1][0]
    recent = [(t, x) for t, x in seen if t > now - 1.0]
    if len(recent) < 20 or np.ptp([x for _, x in recent], axis=0).max() < 0.005:
        return lag
    times = np.array([t for t, _ in recent])
    where = np.array([x for _, x in recent])
    shifts = np.arange(0.0, 0.5, 0.01)
    misfit = [float(np.sum((where - _at(sent, times - shift)) ** 2)) for shift in shifts]
    return float(shifts[int(np.argmin(misfit))])


def _at(track: list[tuple[float, np.ndarray]], when: Any) -> np.ndarray:
    """``track``'s (when, where) points interpolated at ``when`` (a time or an array of them)."""
    t = np.array([t for t, _ in track])
    x = np.array([x for _, x in track])
    return np.stack([np.interp(when, t, x[:, i]) for i in range(x.shape[1])], axis=-1)


def _apply(h: np.ndarray, point: np.ndarray) -> np.ndarray:
    out = h @ np.array([point[0], point[1], 1.0])
    return out[:2] / out[2]


SEED = 3
"""The trial the pointer path replays: one the simulated operator catches with a margin
(since trials draw from streams of their own, seed 0's is a hit, and seed 1's catch was so
narrow that the pointer's replay of it hit in a full test run)."""


@pytest.mark.flaky(reruns=1)  # a pointer through software rendering on a shared machine
def test_a_scripted_pointer_path_through_the_page_catches_the_pod(tmp_path: Path) -> None:
    """``catching`` at 1 s round trip with full prediction, the pod pushed at 0.5 s: the
    mouse drags the handle's xy slider along the path the simulated operator's hand took in
    the same trial (:data:`SEED`), read ahead by the browser device's smoothing (80 ms) and by the
    pointer's own lag to the page, estimated as the drag goes. The handle's pixels are found
    on a screenshot and mapped to the device's plane by a homography from probe drags before
    the start; what the handle did against what was asked is taken up slowly into the aim,
    as an eye on the screen would. The pod is caught (the simulated run shows the margin: a
    path 0.4 s late, or 1 cm off in x, hits instead)."""
    from playwright.sync_api import sync_playwright

    from lagless.config import apply_overrides
    from lagless.run import run_plan
    from lagless.scenarios import get_scenario

    catching = get_scenario("catching")
    config = apply_overrides(catching.default_config(), ["delay=1", "mode=full", "trials=1"])
    simulated = run_plan(catching.plan(), config, seed=SEED)
    assert simulated.metrics["outcome"] == "catch"
    path_t, path = simulated.time, simulated.series["device_position"][:, :2]
    thread, got, stop = _console(
        0.0, tmp_path, scenario="catching", settings=("delay=1", "mode=full"), autostart=False, seed=SEED
    )
    shown = got["page"]
    with sync_playwright() as p:
        browser = _browser(p)
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.goto(got["url"])
            page.get_by_role("button", name="Start").wait_for(timeout=20_000)
            square = _blue_square(page)
            pixels, points = [], []
            page.mouse.move(*square)
            page.mouse.down()

            def probe(pixel: tuple[float, float]) -> None:
                page.mouse.move(*pixel)
                time.sleep(0.3)
                pixels.append(pixel)
                points.append(shown.held[:2])

            for du, dv in ((0, 0), (30, 0), (0, -30), (-30, 0), (0, 30)):  # near: a first map
                probe((square[0] + du, square[1] + dv))
            rough = np.linalg.inv(_homography(pixels, points))
            corners = [(path[:, 0].min(), 0.0), (path[:, 0].min(), path[:, 1].max()), (0.0, path[:, 1].max())]
            for corner in [*corners, (0.0, 0.0)]:  # then over the path's own span
                probe(tuple(_apply(rough, np.array(corner))))
            page.mouse.up()
            to_pixel = np.linalg.inv(_homography(pixels, points))
            misfit = max(
                np.linalg.norm(_apply(_homography(pixels, points), np.array(u)) - x)
                for u, x in zip(pixels, points, strict=True)
            )
            print(f"the pixel map fits its probes within {1e3 * misfit:.2f} mm")
            assert np.linalg.norm(points[-1]) < 2e-3  # back where it was pressed: the map is relative
            time.sleep(0.5)  # the handle back at the command (the device's origin)
            shown.controls.toggle()  # Start
            page.mouse.move(*square)
            page.mouse.down()
            shot = None
            lag = 0.1  # [s] from a pointer move to the page's handle: estimated as the drag goes
            correction = np.zeros(2)  # [m] added to the pointer's aim
            sent: list[tuple[float, np.ndarray]] = []
            seen: list[tuple[float, np.ndarray]] = []
            while thread.is_alive():
                now = shown.time + (time.monotonic() - shown.time_at)
                if now > path_t[-1] + 1.0:
                    break
                ahead = now + SMOOTHING_LAG + lag
                target = np.array([np.interp(ahead, path_t, path[:, i]) for i in (0, 1)])
                page.mouse.move(*_apply(to_pixel, target + correction))
                sent.append((time.monotonic(), target))
                seen.append((time.monotonic(), shown.held[:2].copy()))
                lag = _pointer_lag(sent, seen, lag)
                # like an eye on the screen: what the handle did against what was asked a lag
                # ago, taken up slowly into the pointer's aim (the pixel map's own error)
                asked = _at(sent, seen[-1][0] - lag)
                correction = np.clip(correction + 0.05 * (asked - seen[-1][1]), -0.01, 0.01)
                if shot is None and now > 2.8:
                    shot = SCREENSHOTS / "console_catching.png"
                    page.screenshot(path=str(shot))
                time.sleep(0.01)
            page.mouse.up()
        finally:
            browser.close()
    thread.join(30.0)
    stop.set()
    run = got["run"]
    s = run.series
    wanted = np.array([np.interp(s["time"], path_t, path[:, i]) for i in (0, 1)]).T
    held = (s["time"] > 0.5) & (s["time"] < path_t[-1])
    error = np.sqrt(np.mean(np.sum((s["command"][held, :2] - wanted[held]) ** 2, axis=1)))
    print(
        f"catching: {run.result.metrics['outcome']} ({run.ended}); drag {run.drag_rate_hz:.0f} Hz; "
        f"the command {1e3 * error:.1f} mm RMS from the path; {shot}"
    )
    assert run.ended == "over" and run.result.metrics["outcome"] == "catch"


class _Camera:
    """A camera as viser's client reports one: the direct page's initial camera (its
    vertical field of view, viser's default 75 degrees)."""

    def __init__(self, wall_x: float) -> None:
        self.position = (wall_x - 0.16, -0.2, 0.12)
        self.look_at = (wall_x * 0.5, 0.0, 0.0)
        self.up_direction = (0.0, 0.0, 1.0)
        self.fov = np.radians(75.0)


def test_a_live_operators_side_is_driven_from_its_console(tmp_path: Path) -> None:
    """``lagless serve local direct --console`` beside ``lagless serve remote direct``, two
    processes over Zenoh: the page of the operator's side is dragged in a browser, the robot
    side's robot follows (its series, read back from its ``--out``), letting go holds it
    (a deadman release counted on the robot side), and the person's input stream is in the
    operator side's ``--out``."""
    from playwright.sync_api import sync_playwright

    from lagless.live.merge import load_side
    from lagless.systems.direct.scenario import DirectScenario
    from served import serve_pair

    port = free_port()
    common = ["--insecure", "--duration", "120", "--delay", "0.1"]  # ended by Ctrl-C below
    remote_out, local_out = tmp_path / "remote", tmp_path / "local"
    remote, local = serve_pair(
        tmp_path,
        common,
        remote=["--out", str(remote_out)],
        local=["--out", str(local_out), "--console", "--console-port", str(port)],
    )
    camera = _Camera(DirectScenario().default_config().wall_distance)
    try:
        with sync_playwright() as p:
            browser = _browser(p)
            try:
                page = browser.new_page(viewport=VIEWPORT)
                for _ in range(60):  # the side serves its page once it has started
                    try:
                        page.goto(f"http://127.0.0.1:{port}")
                        break
                    except Exception:  # (the connection is refused until then)
                        time.sleep(0.25)
                page.get_by_text("live: hold the handle").first.wait_for(timeout=30_000)
                time.sleep(1.0)
                page.mouse.move(*_project(camera, (0.035, 0.0, 0.0)))
                page.mouse.down()
                for k in range(1, 6):
                    page.mouse.move(*_project(camera, (0.035 + 0.006 * k, 0.0, 0.0)))
                time.sleep(1.5)
                page.screenshot(path=str(SCREENSHOTS / "console_live_direct.png"))
                page.mouse.up()
                time.sleep(1.5)
            finally:
                browser.close()
        for side in (local, remote):  # Ctrl-C: each side ends cleanly and writes its outputs
            side.proc.send_signal(signal.SIGINT)
        assert local.wait(60) == 0, local.stderr
        assert remote.wait(60) == 0, remote.stderr
    finally:
        local.kill()
        remote.kill()
    readings = np.load(local_out / "input.npz")["readings"]
    held = readings[:, 6] > 0.5  # the deadman, the page's button 0
    assert held.any(), "the drag never held the deadman"
    moved = readings[held, 0].max() - readings[held, 0][0]
    robot = load_side(remote_out)
    reached = robot.series["robot_position"][:, 0].max()
    print(
        f"live console: the handle moved {1e3 * moved:.1f} mm, the robot reached x = {1e3 * reached:.1f} mm"
    )
    assert moved > 0.01 and reached > 0.5 * moved
    assert robot.metrics["deadman_releases"] >= 1, local.stderr + remote.stderr
