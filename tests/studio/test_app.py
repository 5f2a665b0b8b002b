"""The studio's state and runs (issue 16), in-process, against independent oracles: the plain DH
product (3.4) for the rebuilt arm, yourdfpy for the saved URDF, the CLI for messages and run files."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from robosculpt._resources import default_table_path
from robosculpt.cli import main
from robosculpt.errors import InvalidInput
from robosculpt.ik import run_spec
from robosculpt.io import load_npz
from robosculpt.model import DHTable
from robosculpt.studio.design import DesignState, error_line
from robosculpt.studio.run import Cancelled, RunRequest, RunWorker, execute
from robosculpt.studio.run_panel import sample_at
from robosculpt.task import load_spec


@pytest.fixture()
def state():
    return DesignState(DHTable.load(default_table_path()))


def test_a_change_rebuilds_the_arm_as_the_dh_product(state):
    rng = np.random.default_rng(16)
    state.set_field("joint3", "d", 0.13)
    state.set_field("joint5", "a", 0.02)
    table = DHTable.load(default_table_path()).with_joint("joint3", d=0.13).with_joint("joint5", a=0.02)
    for _ in range(20):
        q = np.r_[rng.uniform(-np.pi, np.pi, 6), rng.uniform(0.0, 0.08)]
        assert np.allclose(state.robot.fk(q), table.fk(q), atol=1e-12)  # Pinocchio of the new URDF == (3.4)
    state.set_base((0.1, -0.05, 0.2), (0.0, 0.0, 0.3))
    q = np.r_[rng.uniform(-1, 1, 6), 0.04]
    assert np.allclose(state.robot.fk(q)[:3, 3], _based(table, q), atol=1e-12)  # world -> base: Rz(0.3), then xyz


def _based(table: DHTable, q: np.ndarray) -> np.ndarray:
    c, s = math.cos(0.3), math.sin(0.3)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return R @ table.fk(q)[:3, 3] + np.array([0.1, -0.05, 0.2])


@pytest.mark.parametrize(
    ("joint", "key", "value"),
    [("joint7", "upper", -0.01), ("joint3", "upper", -4.0), ("joint3", "lower", 4.0), ("joint2", "d", 1e3)],
)
def test_a_refused_value_leaves_the_model_and_says_what_the_cli_says(state, tmp_path, capfd, joint, key, value):
    before = state.current
    with pytest.raises(InvalidInput) as caught:
        state.set_field(joint, key, value)
    assert state.current is before and not state.can_undo
    assert (
        main(["dh", "edit", str(default_table_path()), "--joint", joint, f"--{key}", repr(value), "-o", str(tmp_path / "x.toml")])
        == 2
    )
    assert error_line(caught.value) == capfd.readouterr().err.strip()


def test_undo_and_redo(state):
    d0 = state.current.value("joint3", "d")
    state.set_field("joint3", "d", 0.10)
    state.set_field("joint3", "d", 0.12)
    assert state.undo().value("joint3", "d") == 0.10
    assert state.undo().value("joint3", "d") == d0 and state.undo() is None
    assert state.redo().value("joint3", "d") == 0.10 and state.can_redo
    state.set_field("joint4", "a", 0.01)  # a new change drops the redo stack
    assert not state.can_redo and state.current.value("joint3", "d") == 0.10


def test_saved_files_are_the_design(state, tmp_path):
    import yourdfpy

    state.set_field("joint3", "d", 0.13)
    urdf = state.save_urdf(tmp_path / "d3.urdf")
    toml = state.save_table(tmp_path / "d3.toml")
    joint3 = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_scene_graph=False).joint_map["joint3"]
    # joint3's origin is Tx(a2) Rx(alpha2) Tz(d3) in its parent link (dh_to_urdf's layout): (0, d3, 0) for alpha2 = -pi/2
    assert np.allclose(np.asarray(joint3.origin)[:3, 3], [0.0, 0.13, 0.0], atol=1e-12)
    assert DHTable.load(toml) == state.table
    out = tmp_path / "again.urdf"
    assert main(["dh2urdf", str(toml), "-o", str(out)]) == 0
    assert out.read_text() == urdf.read_text()  # the same URDF as the CLI's
    with pytest.raises(InvalidInput, match="output folder does not exist"):
        state.save_urdf(tmp_path / "nope" / "x.urdf")


def test_a_run_is_run_spec_and_its_file_opens_everywhere(robot, tmp_path, capsys):
    spec = load_spec("task1")
    done = execute(robot, RunRequest(spec, 100.0), threading.Event())
    reference = run_spec(robot, spec.with_rate(100.0)).result
    assert np.array_equal(done.run.result.q, reference.q)
    assert done.collisions is not None and done.collisions.first_violation["arm_head"] is not None  # the thesis's 2.9 mm
    path = done.save(tmp_path / "run.npz")
    data = load_npz(path)
    assert str(data["robot_sha256"]) == robot.sha256 and str(data["result_kind"]) == "run"
    assert np.array_equal(data["q"], reference.q)
    assert main(["collisions", str(path)]) == 4  # the margin is violated (exit 4): link 5 2.9 mm into the head
    assert "arm_head   min -0.00294" in capsys.readouterr().out
    assert main(["view", str(path), "--html", str(tmp_path / "s.html"), "--no-collisions"]) == 0


def test_cancel_stops_a_run(robot):
    cancel = threading.Event()
    cancel.set()
    with pytest.raises(Cancelled):
        execute(robot, RunRequest(load_spec("task1"), 800.0), cancel)
    said: list[tuple[str, bool]] = []
    worker = RunWorker(lambda f, s: None, lambda done: said.append(("done", False)), lambda m, c: said.append((m, c)))
    assert worker.start(robot, RunRequest(load_spec("task1"), 800.0, "constrained"))
    assert not worker.start(robot, RunRequest(load_spec("task1"), 100.0))  # one at a time
    worker.cancel()
    worker.join(60)
    assert said == [("run cancelled", True)]


def test_bad_run_settings_are_reported(robot):
    said = []
    worker = RunWorker(lambda f, s: None, lambda done: None, lambda m, c: said.append((m, c)))
    worker.start(robot, RunRequest(load_spec("task1"), 100.0, "sideways"))
    worker.join(30)
    assert len(said) == 1 and said[0][0].startswith("robosculpt: error:") and "sideways" in said[0][0]


def test_sample_at_picks_the_nearest_sample():
    t = np.array([0.0, 0.1, 0.2, 0.3])
    assert [sample_at(t, x) for x in (-1.0, 0.04, 0.06, 0.29, 5.0)] == [0, 0, 1, 3, 3]


# ------------------------------------------------------------------------ where the page's saves go (issue 21)
def test_a_typed_name_is_a_file_of_the_studio_folder(tmp_path, monkeypatch):
    from robosculpt.studio.io import SaveFolder

    saves, elsewhere = tmp_path / "saves", tmp_path / "elsewhere"
    (saves / "sub").mkdir(parents=True)
    elsewhere.mkdir()
    (saves / "out").symlink_to(elsewhere, target_is_directory=True)
    files, stem = SaveFolder.of_stem(saves / "design")
    monkeypatch.chdir(elsewhere)  # the process's current folder does not matter
    assert (files.folder, stem) == (saves, "design")
    assert files.path("a_run.npz", "run file") == saves / "a_run.npz"
    assert files.path("  sub/b.toml ", "save as") == saves / "sub" / "b.toml"
    assert files.path("sub/../c.urdf", "save as") == saves / "c.urdf"  # inside after all
    for out in ("../x.npz", "out/x.npz", "sub/../../x.npz", ".."):
        with pytest.raises(InvalidInput, match="leads out of the studio's folder") as caught:
            files.path(out, "run file")
        assert caught.value.field == "run file" and str(saves) in str(caught.value)
    for empty in ("", "   ", "sub/", ".", "sub/.."):
        with pytest.raises(InvalidInput, match="needs a file name"):
            files.path(empty, "save as")
    assert files.path(str(elsewhere / "typed.npz"), "run file") == elsewhere / "typed.npz"  # typed in full: as typed
    monkeypatch.setenv("HOME", str(elsewhere))
    assert files.path("~/home.npz", "run file") == elsewhere / "home.npz"


def test_save_run_writes_in_the_studio_folder(robot, tmp_path, monkeypatch):
    from robosculpt.studio import Studio
    from robosculpt.studio.server import StudioServer

    saves = tmp_path / "saves"
    saves.mkdir()
    monkeypatch.chdir(tmp_path)
    spec = load_spec("task1")
    with StudioServer(port=0) as server:
        studio = Studio(server.server, robot, {"task1": spec}, None, str(saves / "stem"))
        try:
            assert studio.panel.save_as.value == "stem_run.npz"  # the box holds the name; the folder is the studio's
            studio.last_run = execute(robot, RunRequest(spec, 20.0, collisions=False), threading.Event())
            studio.save_run(str(studio.panel.save_as.value))
            assert str(load_npz(saves / "stem_run.npz")["result_kind"]) == "run"
            studio.save_run("../escaped.npz")
            assert not (tmp_path / "escaped.npz").exists()
        finally:
            studio.close()


def test_the_gate_is_installed_in_the_installed_viser():
    """The one reach into viser (robosculpt/studio/_viser_guard.py): this fails if viser stops building its server through
    websockets.asyncio.server.serve, or stops passing its requests through process_request."""
    import viser
    import websockets.asyncio.server
    from oracles.wire import status

    from robosculpt.studio.server import StudioServer

    serve = websockets.asyncio.server.serve
    with StudioServer(port=0) as server:
        ws = {"websocket": True, "subprotocol": f"viser-v{viser.__version__}"}
        own = f"http://127.0.0.1:{server.port}"
        assert status(server.port, f"/?token={server.token}", origin=own, **ws) == 101
        assert status(server.port, f"/?token={server.token}", origin="http://evil.example", **ws) == 403
        assert status(server.port, "/") == 403
        assert status(server.port, f"/?token={server.token}") == 200
    assert websockets.asyncio.server.serve is serve  # put back


def test_without_the_gate_there_is_no_studio(monkeypatch):
    import viser

    from robosculpt.errors import ViewerError
    from robosculpt.studio._viser_guard import guarded_viser
    from robosculpt.view.loopback import Gate, new_token

    stopped = []

    class ServesItsOwnWay:  # a viser that would no longer call websockets.asyncio.server.serve
        def __init__(self, **kwargs):
            pass

        def stop(self):
            stopped.append(True)

    monkeypatch.setattr(viser, "ViserServer", ServesItsOwnWay)
    with pytest.raises(ViewerError, match="cannot be installed"):
        guarded_viser(Gate(new_token(), "studio"), host="127.0.0.1", port=0)
    assert stopped == [True]


@pytest.mark.parametrize(
    ("host", "ok"),
    [
        ("127.0.0.1:8080", True),
        ("LOCALHOST:8080", True),
        ("[::1]", True),
        ("localhost", True),
        ("127.0.0.1:8081", False),
        ("evil.example:8080", False),
        ("localhost.evil.example:8080", False),
        ("[::1]:80", False),
        ("", False),
        (None, False),
    ],
)
def test_the_gate_knows_this_machine_by_three_names(host, ok):
    from robosculpt.view.loopback import host_allowed, origin_allowed

    assert host_allowed(host, 8080) is ok
    assert origin_allowed(None if host is None else f"http://{host}", 8080) is (ok and host is not None and ":8080" in host)
