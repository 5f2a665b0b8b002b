"""The meshcat scene (issue 6) and its collision visuals (issue 7, item 4).

Scene contents are read back from the exported page (the msgpack commands that
meshcat embeds), so the checks see what the browser gets. Exporting a page starts
a meshcat server process, so those tests are marked ``subprocess``. The browser
tests run Debian's Chromium headless and look at the pixels; without Chromium they skip.
"""

import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from oracles.processes import gone, listeners
from oracles.wire import status

from robosculpt.cli import main
from robosculpt.errors import InvalidInput, ViewerError
from robosculpt.ik import run_spec
from robosculpt.task import preset_path
from robosculpt.view import (
    PATHS,
    MeshcatServer,
    RunView,
    Scene,
    SceneOptions,
    decimate,
    export_html,
    find_chromium,
    play,
    read_static_html,
    screenshot,
    session_processes,
)

needs_chromium = pytest.mark.skipif(find_chromium() is None, reason="Chromium is not installed (apt-get install -y chromium)")


@pytest.fixture(scope="module")
def task1_run(robot, task1_spec):
    return run_spec(robot, task1_spec).result


@pytest.fixture(scope="module")
def page(robot, task1_run, tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "task1.html"
    export = export_html(robot, RunView.from_result(task1_run), path)
    return export, read_static_html(path), path.read_text()


def _obj(nodes, key):
    obj = nodes[PATHS[key]]["object"]
    return obj["geometries"][0], obj


def _positions(nodes, key) -> np.ndarray:
    geom, _ = _obj(nodes, key)
    return np.asarray(geom["data"]["attributes"]["position"]["array"], dtype=float).reshape(-1, 3)


# ------------------------------------------------------------------------- pure helpers
def test_decimate_keeps_every_kth_and_the_last():
    assert decimate(10, 100).tolist() == list(range(10))
    idx = decimate(48001, 4000)
    assert idx[0] == 0 and idx[-1] == 48000
    assert np.all(np.diff(idx)[:-1] == 13)  # ceil(48001 / 4000)
    assert len(idx) == len(range(0, 48001, 13)) + 1  # 48000 is not a multiple of 13
    assert decimate(0, 5).size == 0
    with pytest.raises(InvalidInput, match="max_points"):
        decimate(10, 0)


def test_run_view_validates_shapes(task1_run):
    view = RunView.from_result(task1_run)
    with pytest.raises(InvalidInput, match="q"):
        RunView(view.name, view.t, view.q[:-1], view.p_desired, view.R_desired, view.cone)
    with pytest.raises(InvalidInput, match="p"):
        RunView(view.name, view.t, view.q, view.p_desired[:, :2], view.R_desired, view.cone)
    bare = RunView(view.name, view.t, view.q[:, :6], None, None, None)  # a 6-joint robot's bare trajectory
    assert bare.patient_model() is None and bare.between(1.0, 2.0).p_desired is None
    q = view.q.copy()
    q[7, 2] = np.nan
    with pytest.raises(InvalidInput, match="sample 7"):
        RunView(view.name, view.t, q, view.p_desired, view.R_desired, view.cone)
    t = view.t.copy()
    t[5] = t[4]
    with pytest.raises(InvalidInput, match="times must increase"):
        RunView(view.name, t, view.q, view.p_desired, view.R_desired, view.cone)
    window = view.between(10.0, 11.0)
    assert window.t[0] >= 10.0 and window.t[-1] <= 11.0 and window.n == 801
    with pytest.raises(InvalidInput, match="no samples"):
        view.between(100.0, 200.0)
    with pytest.raises(InvalidInput, match="fps"):
        SceneOptions(fps=0)


# ------------------------------------------------------------------------- scene contents
@pytest.mark.subprocess
def test_cone_section_opening_and_sphere(page, task1_run):
    _, nodes, _ = page
    cone = task1_run.task.cone
    geom, _ = _obj(nodes, "cone")
    assert geom["type"] == "CylinderGeometry"
    assert geom["radiusTop"] == pytest.approx(0.030, abs=1e-15)  # r_b
    assert geom["height"] == pytest.approx(0.060, abs=1e-15)  # h_c
    assert geom["radiusBottom"] == pytest.approx(0.030 - 0.5 * 0.060, abs=1e-15)  # r_b - (r_b - r_s)/hbar_s * h_c
    T = nodes[PATHS["cone"]]["transform"]
    assert np.allclose(T[:3, 1], cone.z_axis, atol=1e-12)  # three.js y (towards radiusTop) along z_s
    assert np.allclose(T[:3, 3], cone.origin + (0.020 - 0.030) * cone.z_axis, atol=1e-12)  # o_b - h_c/2 z_s
    section, _ = _obj(nodes, "section")
    assert section["radiusTop"] == pytest.approx(0.020) and section["radiusBottom"] == pytest.approx(0.020)
    assert np.allclose(nodes[PATHS["section"]]["transform"][:3, 3], cone.origin, atol=1e-12)
    ring = _positions(nodes, "opening")
    rel = ring - cone.opening_centre
    assert ring.shape == (97, 3)
    assert np.allclose(np.linalg.norm(rel, axis=1), 0.030, atol=1e-6)  # float32 vertices
    assert np.allclose(rel @ cone.z_axis, 0.0, atol=1e-6)
    sphere, _ = _obj(nodes, "clearance_sphere")
    assert sphere["radius"] == pytest.approx(np.sqrt(0.030**2 + 0.020**2) + 0.005, abs=1e-15)  # (4.21)
    assert np.allclose(nodes[PATHS["clearance_sphere"]]["transform"][:3, 3], cone.origin, atol=1e-12)
    assert nodes[PATHS["clearance_sphere"]]["properties"]["visible"] is True


@pytest.mark.subprocess
def test_head_is_a_translucent_ellipsoid_on_the_opening(page, task1_run):
    _, nodes, _ = page
    cone = task1_run.task.cone
    geom, obj = _obj(nodes, "head")
    assert geom["type"] == "SphereGeometry" and geom["radius"] == 1.0
    intrinsic = np.array(obj["object"]["matrix"]).reshape(4, 4)
    assert np.allclose(np.diag(intrinsic)[:3], [0.08, 0.10, 0.12])
    material = obj["materials"][0]
    assert material["transparent"] is True and material["opacity"] < 0.5
    T = nodes[PATHS["head"]]["transform"]
    assert np.allclose(T[:3, 3], cone.opening_centre - 0.12 * cone.z_axis, atol=1e-12)
    assert np.allclose(T[:3, :3], cone.rotation, atol=1e-12)


@pytest.mark.subprocess
def test_paths_have_one_vertex_per_kept_sample(page, task1_run):
    export, nodes, _ = page
    keep = decimate(task1_run.n, 4000)
    desired = _positions(nodes, "desired")
    achieved = _positions(nodes, "achieved")
    assert desired.shape == achieved.shape == (len(keep), 3) == (export.path_vertices, 3)
    assert np.allclose(desired, task1_run.task.p[keep], atol=1e-6)
    # the achieved path is FK of q: it differs from p_d by the tracking error (< 6e-6 m) and float32 rounding
    assert np.abs(achieved - desired).max() < 7e-6
    axes = _positions(nodes, "tool_axes").reshape(-1, 2, 3)
    assert axes.shape[0] == 40
    lengths = np.linalg.norm(axes[:, 1] - axes[:, 0], axis=1)
    assert np.allclose(lengths, 0.060, atol=1e-6)  # L = h_c
    sample = np.unique(np.linspace(0, task1_run.n - 1, 40).round().astype(int))
    z_d = task1_run.task.R[sample][:, :, 2]
    assert np.allclose((axes[:, 1] - axes[:, 0]) / lengths[:, None], z_d, atol=1e-5)


@pytest.mark.subprocess
def test_triads_and_the_scene_shift(page, task1_run, robot):
    _, nodes, _ = page
    cone = task1_run.task.cone
    for key in ("o_s", "tool", "frame6"):
        assert nodes[PATHS[key]]["object"]["object"]["type"] == "LineSegments"
    T_os = nodes[PATHS["o_s"]]["transform"]
    assert np.allclose(T_os[:3, :3], cone.rotation) and np.allclose(T_os[:3, 3], cone.origin)
    assert np.allclose(nodes[PATHS["tool"]]["transform"], robot.fk(task1_run.q[0]), atol=1e-12)
    assert np.allclose(nodes[PATHS["frame6"]]["transform"], robot.frame_pose(task1_run.q[0], "frame6"), atol=1e-12)
    shift = nodes["meshcat"]["transform"]  # the whole scene moves by -c; the camera looks at the origin
    centre = -shift[:3, 3]
    assert np.allclose(shift[:3, :3], np.eye(3))
    assert np.linalg.norm(centre - cone.origin) < 0.2  # c lies between the base and the cavity
    assert "position" in nodes["Cameras/default/rotated/<object>"]["properties"]


@pytest.mark.subprocess
def test_animation_replays_the_run(page, task1_run, robot):
    export, nodes, _ = page
    clips = nodes[""]["animation"]
    assert export.frames == 60 * 20 + 1  # one frame per 1/20 s of the 60 s run, plus the last sample
    tool = clips[PATHS["tool"]]
    assert tool["fps"] == 20.0
    tracks = {tr["name"]: tr for tr in tool["tracks"]}
    assert set(tracks) == {".position", ".quaternion"}
    keys = tracks[".position"]["keys"]
    assert len(keys) == export.frames and keys[-1]["time"] == export.frames - 1
    assert np.allclose(keys[-1]["value"], robot.fk(task1_run.q[-1])[:3, 3], atol=1e-12)
    k = 400  # frame 400 is t = 20 s, sample 16000
    assert np.allclose(keys[k]["value"], robot.fk(task1_run.q[16000])[:3, 3], atol=1e-12)
    x, y, z, w = tracks[".quaternion"]["keys"][k]["value"]
    R = robot.fk(task1_run.q[16000])[:3, :3]
    assert np.allclose(
        [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w)], [2 * (x * y + z * w), 1 - 2 * (x * x + z * z)]], R[:2, :2], atol=1e-12
    )
    links = [p for p in clips if p.startswith(PATHS["visuals"]) and not p.endswith("violation")]
    assert len(links) == 13  # every visual geometry of the URDF moves


@pytest.mark.subprocess
def test_collision_visuals(page, task1_run):
    """Issue 7 item 4: the witness segment per frame and links red while within the margin (Task 1: link5_0 - head)."""
    _, nodes, text = page
    clips = nodes[""]["animation"]
    witness = {tr["name"]: tr["keys"] for tr in clips[PATHS["witness"]]["tracks"]}
    assert set(witness) == {".position", ".quaternion", ".scale"}
    lengths = np.array([k["value"][1] for k in witness[".scale"]])
    assert lengths.min() > 0 and lengths.max() < 0.2
    red = clips[f"{PATHS['visuals']}/link5_0/violation"]["tracks"][0]
    assert red["name"] == ".visible" and red["type"] == "boolean"
    shown = np.array([k["value"] for k in red["keys"]])
    t = np.arange(len(shown)) / 20.0
    # the arm-head distance first drops below 5 mm at t = 7.67 s, and link5's housing is the closest body
    assert not shown[t < 7.6].any() and shown[(t > 32.5) & (t < 33.5)].all()
    never = f"{PATHS['visuals']}/base_link_0/violation"
    assert never not in clips and nodes[never]["properties"]["visible"] is False
    assert "closest pair link5_0 - head: -2.9" in text


@pytest.mark.subprocess
def test_page_is_self_contained(page):
    _, _, text = page
    assert "<title>robosculpt - task1</title>" in text
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", text, re.I)
    assert "new MeshCat.Viewer" in text and "robosculpt-legend" in text


@pytest.mark.subprocess
def test_witness_segment_matches_the_distance(robot, task1_run):
    view = RunView.from_result(task1_run).between(32.0, 34.0)
    with MeshcatServer() as server:
        scene = Scene(server.visualizer(), robot, view)
    f = int(np.argmin(scene.safety.distance))
    a, b = scene.safety.witness[f]
    assert scene.safety.distance[f] < 0  # penetration of link5's housing into the head
    assert np.linalg.norm(a - b) == pytest.approx(abs(scene.safety.distance[f]), abs=1e-9)
    assert scene.safety.pair[f] == ("link5_0", "head")


# ------------------------------------------------------------------------- server and live playback


class _FakeClock:
    """perf_counter and sleep for the scene's pacing: time passes only when the scene sleeps."""

    def __init__(self):
        self.now = 0.0

    def perf_counter(self):
        return self.now

    def sleep(self, seconds):
        assert seconds > 0
        self.now += seconds


@pytest.mark.subprocess
def test_server_listens_on_loopback_only_and_stops(robot, task1_run, monkeypatch):
    import robosculpt.view.scene

    server = MeshcatServer().start()
    pid = server.pid
    try:
        port = int(re.search(r":(\d+)/", server.web_url).group(1))
        assert server.web_url.startswith("http://127.0.0.1:")
        assert listeners(port) == ["0100007F"]  # 127.0.0.1, and nothing on :: or 0.0.0.0
        assert server.zmq_url.startswith("tcp://127.0.0.1:")
        server.set_legend("<div>legend of the test</div>")
        with urllib.request.urlopen(server.page_url, timeout=10) as reply:
            assert "legend of the test" in reply.read().decode()
        legend_file = server._legend
        view = RunView.from_result(task1_run).between(0.0, 1.0)
        clock = _FakeClock()
        monkeypatch.setattr(robosculpt.view.scene, "time", clock)
        scene = play(server.visualizer(), robot, view, SceneOptions(fps=20), speed=10.0)  # 21 frames at 200 frames/s
        monkeypatch.undo()
        assert clock.now == pytest.approx(20 / 200.0, rel=1e-9)  # the last frame is shown 20 periods after the first
        state = read_static_html(server.visualizer().static_html())
        last = scene.poses(view.q[-1])
        for path in (PATHS["tool"], f"{PATHS['visuals']}/link3_0"):
            assert np.allclose(state[path]["transform"], last[path], atol=1e-12)
    finally:
        server.stop()
    assert gone(pid) and not session_processes(pid)
    assert not os.path.exists(legend_file)
    server.stop()  # twice is fine


@pytest.mark.subprocess
def test_server_answers_only_its_own_origin_with_the_token():
    """DNS rebinding (a foreign Host), a page of another origin, no token or a wrong one: 403 for the legend page,
    the viewer's files and the websocket; the printed URLs with the token get in, and set the token's cookie."""
    with MeshcatServer() as server:
        port = int(re.search(r":(\d+)/", server.web_url).group(1))
        token, own = server.token, f"http://127.0.0.1:{port}"
        assert re.fullmatch(r"[0-9a-f]{48}", token) and server.web_url.endswith(f"/static/?token={token}")
        cookie = f"robosculpt-meshcat-{port}={token}"
        ok = f"?token={token}"
        cases = {
            "page with the token": ({"target": f"/robosculpt/{ok}"}, 200),
            "viewer with the token": ({"target": f"/static/{ok}"}, 200),
            "script with the cookie": ({"target": "/static/main.min.js", "cookie": cookie}, 200),
            "page as localhost": ({"target": f"/robosculpt/{ok}", "host": f"localhost:{port}"}, 200),
            "websocket with the cookie": ({"target": "/", "cookie": cookie, "origin": own, "websocket": True}, 101),
            "page without token": ({"target": "/robosculpt/"}, 403),
            "viewer without token": ({"target": "/static/"}, 403),
            "script without token": ({"target": "/static/main.min.js"}, 403),
            "page, wrong token": ({"target": "/robosculpt/?token=" + "0" * 48}, 403),
            "page, foreign Host": ({"target": f"/robosculpt/{ok}", "host": f"evil.example:{port}"}, 403),
            "viewer, foreign Host": ({"target": f"/static/{ok}", "host": f"evil.example:{port}"}, 403),
            "websocket, foreign Origin": (
                {"target": "/", "cookie": cookie, "origin": "http://evil.example", "websocket": True},
                403,
            ),
            "websocket, no Origin": ({"target": "/", "cookie": cookie, "websocket": True}, 403),
            "websocket, no token": ({"target": "/", "origin": own, "websocket": True}, 403),
            "websocket, foreign Host": (
                {"target": f"/{ok}", "host": f"evil.example:{port}", "origin": f"http://evil.example:{port}", "websocket": True},
                403,
            ),
        }
        got = {name: status(port, **kwargs) for name, (kwargs, _) in cases.items()}
        assert got == {name: expected for name, (_, expected) in cases.items()}
        with urllib.request.urlopen(server.page_url, timeout=10) as reply:
            set_cookie = reply.headers["Set-Cookie"]
        assert set_cookie.split(";")[0] == cookie and "HttpOnly" in set_cookie and "SameSite=Strict" in set_cookie


@pytest.mark.subprocess
def test_server_dies_with_its_parent(tmp_path):
    code = (
        "import sys, time; from robosculpt.view import MeshcatServer; s = MeshcatServer().start(); "
        "print(s.pid, flush=True); time.sleep(60)"
    )
    # the killed parent cannot remove its legend file: keep it in tmp_path
    env = {**os.environ, "TMPDIR": str(tmp_path)}
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, env=env)
    pid = int(parent.stdout.readline())
    assert not gone(pid)
    parent.kill()  # no atexit, no finally: only the parent-death signal can stop the server
    parent.wait()
    deadline = time.monotonic() + 10
    while not gone(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert gone(pid)


# ------------------------------------------------------------------------- real browser
def _colours(png):
    from PIL import Image

    a = np.asarray(Image.open(png).convert("RGB")).astype(int)
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    return {
        "orange": int(((r > 150) & (r - b > 70) & (g > 60) & (g < r - 30)).sum()),  # the cone (0xE8740C)
        "blue": int(((b - r > 80) & (b > 120)).sum()),  # the links (URDF rgba 0.25 0.45 0.80)
        "red": int(((r > 180) & (g < 90) & (b < 90)).sum()),  # links within the margin
    }


@pytest.mark.slow
@pytest.mark.browser
@pytest.mark.subprocess
@needs_chromium
def test_browser_shows_arm_cone_and_replays_the_collision(robot, task1_run, tmp_path):
    """Link 5 enters the 5 mm margin at t = 7.67 s: a clip before it draws no red link, a clip after it does.

    Each clip lies wholly on one side of 7.67 s, so what the shot shows does not depend on how far the
    animation ran before the shot (the page runs in real time: further on a loaded machine)."""
    before, after = tmp_path / "before.html", tmp_path / "after.html"
    export_html(robot, RunView.from_result(task1_run).between(6.5, 7.2), before)
    export_html(robot, RunView.from_result(task1_run).between(8.0, 9.5), after)
    # real time after the load event, at least three WebGL frames drawn on the CPU (SwiftShader): 5-8 s a shot here
    early = screenshot(before, tmp_path / "early.png", wait_ms=200)
    late = screenshot(after, tmp_path / "late.png", wait_ms=1000)
    for pid in early.pids + late.pids:
        assert gone(pid) and not session_processes(pid)
    c0, c1 = _colours(early.path), _colours(late.path)
    assert c0["orange"] > 600 and c0["blue"] > 3000, c0
    assert c0["red"] < 200, c0  # only the legend's swatch: nothing is within the margin before t = 7.67 s
    assert c1["red"] > 800, c1  # link 5's housing is red: within the margin from t = 7.67 s on


@pytest.mark.browser
@pytest.mark.subprocess
@needs_chromium
def test_browser_control_page_without_arm_and_cone(robot, task1_run, tmp_path):
    """The colour counts come from the arm and the cone: hide both and they vanish."""
    path = tmp_path / "empty.html"
    options = SceneOptions(show_arm=False, show_cavity=False, collisions=False)
    export_html(robot, RunView.from_result(task1_run).between(6.5, 7.0), path, options)
    c = _colours(screenshot(path, tmp_path / "empty.png", wait_ms=200).path)
    assert c["orange"] < 300 and c["blue"] < 300, c  # the legend swatches and the triads' axes remain


@pytest.mark.browser
@pytest.mark.subprocess
@needs_chromium
def test_view_open_serves_live_and_leaves_no_process(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "robosculpt", "view", "task2", "--open", "--seconds", "120", "--quiet"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(tmp_path)},  # the legend file stays in tmp_path should the process be killed
    )
    try:
        line = proc.stdout.readline()
        match = re.search(r"serving (http://127\.0\.0\.1:\d+/robosculpt/\?token=[0-9a-f]{48}) \(meshcat server pid (\d+)", line)
        assert match, line + proc.stderr.read() if proc.poll() is not None else line
        url, server_pid = match.group(1), int(match.group(2))
        with urllib.request.urlopen(url, timeout=10) as reply:
            live = reply.read().decode()
        assert 'iframe src="/static/"' in live and "<b>task2</b>" in live and "closest pair link6_0 - head" in live
        port, query = int(re.search(r":(\d+)/", url).group(1)), url[url.index("?") :]
        cookie = f"robosculpt-meshcat-{port}={query.removeprefix('?token=')}"
        assert status(port, "/robosculpt/") == 403  # no token
        assert status(port, f"/robosculpt/{query}", host=f"evil.example:{port}") == 403  # DNS rebinding
        assert status(port, "/", origin="http://evil.example", cookie=cookie, websocket=True) == 403  # another page's socket
        assert status(port, "/", origin=f"http://127.0.0.1:{port}", cookie=cookie, websocket=True) == 101
        for wait_ms in (1500, 4000, 10000):  # the live scene arrives over the websocket: slower on a loaded machine
            shot = screenshot(url, tmp_path / "live.png", wait_ms=wait_ms)
            c = _colours(shot.path)
            if c["orange"] > 600 and c["red"] > 300:
                break
        assert c["orange"] > 600 and c["blue"] > 3000, c
        assert c["red"] > 300, c  # Task 2 starts with link 6's housing 0.2 mm inside the head
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "meshcat server stopped" in out
    assert gone(server_pid) and not session_processes(server_pid)
    assert all(gone(pid) and not session_processes(pid) for pid in shot.pids)


# ------------------------------------------------------------------------- CLI and report
@pytest.mark.subprocess
def test_cli_view_html_from_a_run_file(tmp_path, capsys):
    run = tmp_path / "run.npz"
    task = tmp_path / "short.toml"
    task.write_text(preset_path("task2").read_text().replace("duration = 30.0", "duration = 2.0"))
    assert main(["ik", str(task), "-o", str(run), "--quiet"]) == 0
    out = tmp_path / "scene.html"
    assert main(["view", str(run), "--html", str(out), "--fps", "10", "--path-points", "500"]) == 0
    assert "41 path vertices" not in capsys.readouterr().out
    nodes = read_static_html(out)
    n = 2 * 2000 + 1
    assert _positions(nodes, "desired").shape[0] == len(decimate(n, 500))
    assert len(nodes[""]["animation"][PATHS["tool"]]["tracks"][0]["keys"]) == 21  # 2 s at 10 fps, plus the last


@pytest.mark.parametrize(
    "args,needle",
    [
        (["view", "task1"], "nothing to do"),
        (["view", "task1", "--html", "x.html", "--seconds", "3"], "--seconds"),
        (["view", "nope.npz", "--html", "x.html"], "no such result file"),
        (["view", "task1", "--html", "x.html", "--fps", "-1"], "fps"),
        (["report", "run.npz", "-o", "d"], "a report runs a task"),
        (["view", "task1", "--html", "x.html", "--window", "100", "200"], "no samples in this time window"),
    ],
)
def test_cli_view_errors(args, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error:") and needle in err[0], err


@pytest.mark.subprocess
def test_report_writes_every_file_it_lists(tmp_path, capsys):
    import json

    out = tmp_path / "report"
    assert main(["report", "task1", "-o", str(out), "--quiet"]) == 4  # link 5 enters the 5 mm margin (exit 4)
    captured = capsys.readouterr()
    assert "collision margin violated (arm_head)" in captured.err and "t = 7.67" in captured.err
    index = (out / "index.html").read_text()
    refs = set(re.findall(r'(?:src|href)="([^"]+)"', index))
    assert refs, index
    for ref in refs:
        assert (out / ref).is_file() and (out / ref).stat().st_size > 0, ref
    for stem in ("task_views", "desired_task", "joints", "errors", "singular_values", "collision_distances"):
        assert f"figures/{stem}.png" in refs and f"figures/{stem}.pdf" in refs
    assert {"scene.html", "run.npz", "summary.json"} <= refs
    assert "max position error" in index and "5.726e-06 m" in index
    assert "min distance arm_head" in index and "VIOLATED, first at t = 7.67" in index
    summary = json.loads((out / "summary.json").read_text())
    assert summary["max_err_pos_m"] == pytest.approx(5.73e-6, rel=1e-2)
    assert summary["collisions"]["first_violation_s"]["arm_head"] == pytest.approx(7.67, abs=0.01)
    assert summary["collisions"]["min_distance_m"]["self"] == pytest.approx(0.043, abs=1e-3)
    with np.load(out / "run.npz") as z:
        assert {"q", "collision_t", "min_distance_arm_head"} <= set(z.files)
    assert not list(out.rglob("*.tmp*"))  # atomic writes leave no temporaries
    # the time split (issue 25): every stage in its order, the parts adding up to the total printed beside them
    line = next(x for x in captured.out.splitlines() if "files beside it in" in x)
    total, split = re.search(r"in ([0-9.]+) s \((.*)\)$", line).groups()
    parts = [(name, float(sec)) for name, sec in re.findall(r"([a-zA-Z ]+?) ([0-9.]+) s(?:, |$)", split)]
    assert [name for name, _ in parts] == ["task", "IK", "collisions", "figures", "scene", "summary"], split
    assert sum(sec for _, sec in parts) == pytest.approx(float(total), abs=0.05 * len(parts) + 0.05)  # rounding: 0.05 each
    assert list(summary["seconds"]) == ["IK", "collisions", "figures", "scene"]  # written before the summary's own


@pytest.mark.subprocess
def test_no_progress_bar_when_not_a_terminal(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "robosculpt", "view", "task2", "--html", str(tmp_path / "s.html"), "--no-collisions"],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "COLUMNS": "80"},
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""  # stderr is a pipe: no bar
    assert "wrote" in proc.stdout


def _stderr_on_a_terminal(args, tmp_path) -> str:
    import fcntl
    import pty
    import struct
    import termios

    leader, follower = pty.openpty()
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # a 0x0 terminal gets an empty bar
    proc = subprocess.Popen([sys.executable, "-m", "robosculpt", *args], stdout=subprocess.DEVNULL, stderr=follower)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:  # EIO once the child has closed the terminal
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=300)
    os.close(leader)
    assert proc.returncode == 0
    return b"".join(chunks).decode(errors="replace")


@pytest.mark.subprocess
def test_progress_bar_on_a_terminal_and_quiet_flag(tmp_path):
    out = str(tmp_path / "r.npz")
    shown = _stderr_on_a_terminal(["ik", "task2", "-o", out], tmp_path)
    assert "IK task2" in shown and "step" in shown
    assert _stderr_on_a_terminal(["ik", "task2", "-o", out, "--quiet"], tmp_path) == ""


#: A stand-in for a browser that hangs once: the first call sleeps, later calls answer the DevTools pipe
#: (fd 3 in, fd 4 out, NUL-ended JSON) as Chromium does, with a fixed PNG as the page's picture.
_FAKE_BROWSER = """#!{python}
import base64, json, os, sys, time
flag, png = {flag!r}, {png!r}
if not os.path.exists(flag):
    open(flag, "w").close()
    time.sleep(60)
replies = {{"Target.getTargets": {{"targetInfos": [{{"type": "page", "targetId": "T"}}]}},
           "Target.attachToTarget": {{"sessionId": "S"}},
           "Page.captureScreenshot": {{"data": base64.b64encode(open(png, "rb").read()).decode()}}}}
buffer = b""
while True:
    chunk = os.read(3, 65536)
    if not chunk:
        break
    buffer += chunk
    while b"\\0" in buffer:
        raw, buffer = buffer.split(b"\\0", 1)
        message = json.loads(raw)
        os.write(4, json.dumps({{"id": message["id"], "result": replies.get(message["method"], {{}})}}).encode() + b"\\0")
        if message["method"] == "Page.navigate":
            os.write(4, json.dumps({{"method": "Page.loadEventFired", "params": {{}}}}).encode() + b"\\0")
"""


@pytest.mark.subprocess
def test_screenshot_retries_a_hung_browser_and_kills_it(tmp_path):
    """A browser that hangs is killed at the timeout and a fresh one is started; the picture is what it sent."""
    from PIL import Image

    png = tmp_path / "ok.png"
    Image.new("RGB", (4, 4), (255, 0, 0)).save(png)
    fake = tmp_path / "fake-chromium"
    fake.write_text(_FAKE_BROWSER.format(python=sys.executable, flag=str(tmp_path / "tried"), png=str(png)))
    fake.chmod(0o755)
    page = tmp_path / "p.html"
    page.write_text("<html><body>x</body></html>")
    shot = screenshot(page, tmp_path / "s.png", chromium=str(fake), timeout=2, attempts=2)
    assert len(shot.pids) == 2 and (tmp_path / "s.png").read_bytes() == png.read_bytes()
    assert all(gone(pid) for pid in shot.pids)  # the hung one was killed
    (tmp_path / "tried").unlink()
    with pytest.raises(ViewerError, match="did not finish within 2 s in 1 attempt"):
        screenshot(page, tmp_path / "s2.png", chromium=str(fake), timeout=2, attempts=1)
    with pytest.raises(InvalidInput, match="no such page"):
        screenshot(tmp_path / "missing.html", tmp_path / "s3.png", chromium=str(fake))
