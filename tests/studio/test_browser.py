"""The studio (issue 16) in real headless Chromium, driven by Selenium like a user.

One ``robosculpt studio`` process and one browser serve the whole module (the page takes a few
seconds to load under SwiftShader); the tests run in file order on that page. The widgets are
found by their labels and texts, as a user finds them. Without Chromium or chromedriver they skip.
"""

from __future__ import annotations

import io
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from oracles.processes import start_studio

from robosculpt.cli import main
from robosculpt.view import find_chromium
from robosculpt.view.browser import CHROMIUM_FLAGS

CHROMEDRIVER = shutil.which("chromedriver") or ("/usr/bin/chromedriver" if os.path.exists("/usr/bin/chromedriver") else None)
pytestmark = [
    pytest.mark.browser,
    pytest.mark.subprocess,
    pytest.mark.skipif(
        find_chromium() is None or CHROMEDRIVER is None,
        reason="Chromium or chromedriver is not installed (apt-get install -y chromium chromium-driver)",
    ),
]


def _wait(predicate, timeout=30.0, period=0.2):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(period)
    return predicate()


def _browser_pids(profile: str) -> list[int]:
    """Processes whose command line names the browser's profile folder (what is left of the browser)."""
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if profile.encode() in (entry / "cmdline").read_bytes():
                    out.append(int(entry.name))
            except OSError:
                pass
    return out


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    """(driver, url, stem, proc, started, stderr file): the studio on the committed DH table and Task 1, and a browser
    on the URL it printed (with its token)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    folder = tmp_path_factory.mktemp("studio")
    stem = folder / "design"
    log = folder / "stderr.txt"
    with open(log, "w") as err:
        started = start_studio("task1", "--port", "0", "--seconds", "600", "--save-as", str(stem), stderr=err)
    proc, url = started.proc, started.url
    profile = tempfile.mkdtemp(prefix="robosculpt-selenium-")
    options = Options()
    options.binary_location = find_chromium()
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={profile}/user-data")
    options.add_argument("--window-size=1400,1000")
    options.set_capability("goog:loggingPrefs", {"performance": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(CHROMEDRIVER))
    try:
        driver.get(url)
        assert _wait(lambda: "Connected" in driver.execute_script("return document.body.innerText"), 60)
        yield driver, url, stem, proc, started, log
    finally:
        driver.quit()
        proc.terminate()
        proc.communicate(timeout=30)
        assert _wait(lambda: not _browser_pids(profile), 10), _browser_pids(profile)
        shutil.rmtree(profile, ignore_errors=True)


def _canvas_pixels(driver) -> np.ndarray:
    """The 3-D view's pixels (RGB), without the top-left corner where notifications appear."""
    from PIL import Image

    rect = driver.execute_script(
        "const r = document.querySelector('canvas').getBoundingClientRect(); return [r.left, r.top, r.width, r.height];"
    )
    image = np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB")).astype(int)
    x, y, w, h = (int(round(v)) for v in rect)
    view = image[y : y + h, x : x + w].copy()
    view[:200, :360] = 255  # notifications
    return view


def _arm_pixels(view: np.ndarray) -> int:
    """Pixels of the links' blue (URDF rgba 0.25 0.45 0.80)."""
    r, g, b = view[..., 0], view[..., 1], view[..., 2]
    return int(((b - r > 80) & (b > 150) & (g > 80) & (g < 160)).sum())


def _settled(driver) -> np.ndarray:
    """The 3-D view once two shots a moment apart agree (the last update drawn)."""
    last = _canvas_pixels(driver)
    for _ in range(20):
        time.sleep(0.5)
        now = _canvas_pixels(driver)
        if (np.abs(now - last).max(axis=2) > 40).sum() < 20:
            return now
        last = now
    return last


def _number_input(driver, label: str):
    """The number box beside the slider labelled ``label``."""
    return driver.execute_script(
        """
        const label = Array.from(document.querySelectorAll('label')).find(l => l.textContent === arguments[0]);
        if (!label) return null;
        let node = label;
        while (node && !node.querySelector('input:not([type=hidden])')) node = node.parentElement;
        const input = node.querySelector('input:not([type=hidden])');
        input.scrollIntoView({block: 'center'});
        return input;
        """,
        label,
    )


def _type(driver, label: str, text: str) -> None:
    from selenium.common.exceptions import ElementClickInterceptedException
    from selenium.webdriver.common.keys import Keys

    box = _number_input(driver, label)
    assert box is not None, label
    for _ in range(25):  # a folder that has just opened is still sliding: click once it has come to rest
        try:
            box.click()
            break
        except ElementClickInterceptedException:
            time.sleep(0.2)
            box = _number_input(driver, label)
    else:
        box.click()  # still covered: let Selenium say by what
    box.send_keys(Keys.CONTROL, "a")
    box.send_keys(text)
    box.send_keys(Keys.ENTER)


def _click(driver, text: str, selector: str = "button") -> None:
    """Click the element (a button, or a folder's header with ``selector="div"``) whose text is ``text``."""
    element = driver.execute_script(
        """
        const all = Array.from(document.querySelectorAll(arguments[1]));
        const hit = all.find(e => e.textContent.trim() === arguments[0] && e.children.length <= 1);
        if (hit) hit.scrollIntoView({block: 'center'});
        return hit;
        """,
        text,
        selector,
    )
    assert element is not None, text
    element.click()


def _body(driver) -> str:
    return driver.execute_script("return document.body.innerText")


def _joint_origin_and_limits(path: Path, joint: str):
    import yourdfpy

    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_scene_graph=False)
    j = urdf.joint_map[joint]
    return np.asarray(j.origin)[:3, 3], (j.limit.lower, j.limit.upper)


# ------------------------------------------------------------------------ the tests, in order
def test_page_draws_the_arm_and_loads_offline(studio):
    driver, url, *_ = studio
    view = _settled(driver)
    assert _arm_pixels(view) > 1000, _arm_pixels(view)
    assert (view.min(axis=2) < 235).sum() > 20000  # arm, cone, head, gizmo: much more than background
    # no request left the machine: the page, its scripts and its socket are the server's, or inline data
    import json

    urls = set()
    for entry in driver.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] in ("Network.requestWillBeSent", "Network.webSocketCreated"):
            urls.add(message["params"].get("request", {}).get("url") or message["params"].get("url"))
    assert urls, "the performance log saw no request"
    host = url.split("//")[1].split("/")[0]
    network = [u for u in urls if u.split(":", 1)[0] in ("http", "https", "ws", "wss")]  # not data:, blob:, chrome:
    assert url in network, network
    foreign = [u for u in network if u.split("/")[2] != host]
    assert not foreign, foreign


def test_d3_slider_redraws_the_arm_and_save_urdf_writes_it(studio):
    driver, _, stem, *_ = studio
    before = _settled(driver)
    again = _settled(driver)
    assert (np.abs(again - before).max(axis=2) > 40).sum() < 50  # a still page gives the same shot
    _type(driver, "d3 (m)", "0.13")
    changed = _wait(lambda: int((np.abs(_settled(driver) - before).max(axis=2) > 40).sum()) > 1500, 20)
    assert changed, "the arm did not change on screen"
    _click(driver, "Save URDF")
    urdf = Path(f"{stem}.urdf")
    assert _wait(lambda: urdf.is_file() and f"wrote {urdf}" in _body(driver), 20)
    origin, _ = _joint_origin_and_limits(urdf, "joint3")
    # standard DH: joint3's origin is Tx(a2) Rx(alpha2) Tz(d3) of its parent link, alpha2 = -pi/2 -> (0, d3, 0)
    a2, alpha2, d3 = 0.0, -math.pi / 2, 0.13
    assert np.allclose(origin, [a2, -math.sin(alpha2) * d3, math.cos(alpha2) * d3], atol=1e-12)


@pytest.mark.parametrize(
    ("joint", "label", "text", "cli"), [("joint3", "upper3 (rad)", "-4", "-4"), ("joint7", "upper7 (m)", "-1", "-1")]
)
def test_invalid_limit_is_refused_with_the_cli_message(studio, tmp_path, capfd, joint, label, text, cli):
    """upper < lower (joint 3) and a negative stroke (joint 7): refused, the CLI's line shown, the model kept."""
    driver, _, stem, *_ = studio
    from robosculpt._resources import default_table_path

    assert main(["dh", "edit", str(default_table_path()), "--joint", joint, "--upper", cli, "-o", str(tmp_path / "x.toml")]) == 2
    expected = capfd.readouterr().err.strip()
    assert expected.startswith("robosculpt: error:") and "lower limit must be below upper limit" in expected
    folder = f"{joint} ({'prismatic' if joint == 'joint7' else 'revolute'})"
    shown = lambda: (lambda box: box is not None and box.is_displayed())(_number_input(driver, label))  # noqa: E731
    if not shown():
        _click(driver, folder, "div")
        assert _wait(shown, 10), f"{folder} did not open"
    _type(driver, label, text)
    assert _wait(lambda: expected in _body(driver), 20), _body(driver)[-2000:]
    urdf = Path(f"{stem}.urdf")
    urdf.unlink()
    _click(driver, "Save URDF")
    assert _wait(urdf.is_file, 20)
    origin, limits = _joint_origin_and_limits(urdf, joint)
    assert limits == ((-math.pi, math.pi) if joint == "joint3" else (0.0, 0.080))  # the model stayed as it was
    assert origin[1] == pytest.approx(0.13 if joint == "joint3" else origin[1])  # and keeps the accepted d3
    box = _number_input(driver, label)
    assert _wait(lambda: float(box.get_attribute("value")) > 0, 10)  # the box shows the model's value again


def test_run_task1_at_100hz_shows_the_plots_and_finishes(studio):
    driver, *_ = studio
    _click(driver, "Run")
    assert _wait(lambda: "status: finished" in _body(driver), 60), _body(driver)[-1500:]
    charts = _wait(
        lambda: (
            driver.execute_script(
                "const u = (window.__viserTestpoints || {}).uplots || {};"
                "return Object.values(u).map(p => [p.chart.series.map(s => s.label), p.chart.data[0].length]);"
            )
            if len(driver.execute_script("return Object.keys((window.__viserTestpoints || {}).uplots || {})")) >= 3
            else None
        ),
        20,
    )
    assert charts, "no plots"
    labels = [set(series) for series, _ in charts]
    assert any({"|e_p| (m)", "|e_o| (rad)"} <= s for s in labels)
    assert any({"sigma_min", "mu1"} <= s for s in labels)
    assert any({"arm_head (m)", "margin (m)"} <= s for s in labels)
    assert all(n > 100 for _, n in charts)


def _log_lines(log: Path, before: int, expected: int) -> list[str]:
    assert _wait(lambda: len(log.read_text().splitlines()) >= before + expected, 20)
    time.sleep(0.5)  # and no more than that
    return log.read_text().splitlines()[before:]


def test_malformed_messages_from_another_client_leave_the_page_working(studio):
    """Frames viser cannot decode, each on its own raw connection: one line each on stderr, and the page works on."""
    import asyncio

    from oracles.wire import MALFORMED, ViserPage

    driver, _, stem, _, started, log = studio
    before = len(log.read_text().splitlines())

    async def send_all() -> None:
        for frame in MALFORMED:
            async with ViserPage(started.port, started.token) as page:
                await page.ws.send(frame)
                await page.read(seconds=1.0)

    asyncio.run(send_all())
    lines = _log_lines(log, before, len(MALFORMED))
    assert len(lines) == len(MALFORMED), lines
    assert all(line.startswith("robosculpt: studio: dropped a websocket connection after a malformed message") for line in lines)
    assert "Connected" in _body(driver)
    urdf = Path(f"{stem}.urdf")
    urdf.unlink()
    _click(driver, "Save URDF")  # the page still drives the studio
    assert _wait(urdf.is_file, 20)


@pytest.mark.slow
def test_a_page_of_another_origin_cannot_open_the_studio_websocket(studio, tmp_path):
    """A page on 127.0.0.1 at another port (same site: the browser sends the studio's cookie along) opens a
    websocket to the studio: refused for its Origin. The studio's own page opening the same websocket gets in."""
    import http.server
    import threading

    import viser

    driver, url, _, _, started, log = studio
    script = (
        f"const ws = new WebSocket('ws://127.0.0.1:{started.port}/', ['viser-v{viser.__version__}']);"
        "ws.onopen = () => { document.title = 'open'; }; ws.onerror = () => { document.title = 'refused'; };"
    )
    (tmp_path / "index.html").write_text(f"<html><head><title>trying</title></head><body><script>{script}</script></body></html>")
    handler = lambda *a, **k: http.server.SimpleHTTPRequestHandler(*a, directory=str(tmp_path), **k)  # noqa: E731
    evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=evil.serve_forever, daemon=True)
    thread.start()
    before = len(log.read_text().splitlines())
    try:
        driver.get(f"http://127.0.0.1:{evil.server_address[1]}/")
        assert _wait(lambda: driver.title != "trying", 20)
        assert driver.title == "refused"
    finally:
        evil.shutdown()
        evil.server_close()
    lines = _log_lines(log, before, 1)
    assert lines == [
        f"robosculpt: studio: refused a websocket: Origin 'http://127.0.0.1:{evil.server_address[1]}' is not this "
        f"server's (http://127.0.0.1:{started.port}) (403)"
    ], lines
    driver.get(url)  # the studio's own page, and the same script run in it
    assert _wait(lambda: "Connected" in _body(driver), 60)
    driver.execute_script(script)
    assert _wait(lambda: driver.title == "open", 20), driver.title
