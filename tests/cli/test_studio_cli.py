"""``robosculpt studio``'s process lifecycle (issue 16): 127.0.0.1 only, port fallback, and no process
or listening socket left after ``--seconds``, SIGINT, SIGTERM or the parent's death; bad options in one line."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import pytest
from oracles.processes import gone, listeners, start_studio

from robosculpt.cli import main


def _start(tmp_path, *extra: str) -> tuple[subprocess.Popen[str], int, int]:
    proc, port, pid, _ = start_studio("task2", "--save-as", str(tmp_path / "s"), *extra)
    return proc, port, pid


@pytest.mark.subprocess
def test_seconds_stops_it_and_it_binds_loopback_only(tmp_path):
    studio = start_studio("task2", "--save-as", str(tmp_path / "s"), "--port", "0", "--seconds", "4")
    proc, port, pid = studio.proc, studio.port, studio.pid
    assert pid == proc.pid
    assert listeners(port) == ["0100007F"]  # 127.0.0.1, and nothing on 0.0.0.0 or ::
    with urllib.request.urlopen(studio.url, timeout=10) as reply:
        assert b"<title>Viser</title>" in reply.read()
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.strip().endswith("studio stopped") and err == ""
    assert gone(pid) and not listeners(port)


@pytest.mark.subprocess
def test_each_start_prints_a_new_token(tmp_path):
    tokens = set()
    for _ in range(2):
        studio = start_studio("task2", "--save-as", str(tmp_path / "s"), "--port", "0", "--seconds", "1")
        studio.proc.communicate(timeout=60)
        tokens.add(studio.token)
    assert len(tokens) == 2


@pytest.mark.subprocess
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_it(tmp_path, sig):
    proc, port, pid = _start(tmp_path, "--port", "0")
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "studio stopped" in out
    assert gone(pid) and not listeners(port)


@pytest.mark.subprocess
def test_the_port_falls_back_when_taken(tmp_path):
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        busy = taken.getsockname()[1]
        proc, port, _ = _start(tmp_path, "--port", str(busy), "--seconds", "2")
        out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert port > busy


@pytest.mark.subprocess
def test_it_dies_with_its_parent(tmp_path):
    code = (
        "import subprocess, sys; p = subprocess.Popen([sys.executable, '-m', 'robosculpt', 'studio', '--port', '0', "
        f"'--save-as', {str(tmp_path / 's')!r}], stdout=subprocess.PIPE, text=True); "
        "print(p.stdout.readline(), flush=True); import time; time.sleep(120)"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    line = parent.stdout.readline()
    match = re.search(r":(\d+)/\?token=[0-9a-f]{48} \(studio pid (\d+)", line)
    assert match, line
    port, pid = int(match.group(1)), int(match.group(2))
    assert not gone(pid)
    parent.kill()  # no finally, no atexit: only the parent-death signal stops the studio
    parent.wait()
    deadline = time.monotonic() + 30
    while not gone(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert gone(pid) and not listeners(port)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["studio", "--port", "70000"], "--port"),
        (["studio", "--seconds", "-1"], "--seconds"),
        (["studio", "nope"], "nope"),
        (["studio", "--dh", "missing.toml"], "missing.toml"),
        (["studio", "--rate", "0"], "rate"),
        (["studio", "--save-as", "no/such/folder/x"], "output folder does not exist"),
        (["studio", "--formulation", "sideways"], "sideways"),
    ],
)
def test_bad_options_one_line_exit_2(args, needle, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    try:
        status = main(args)
    except SystemExit as exc:  # argparse's own refusals (the Parser's one line)
        status = exc.code
    assert status == 2
    err = capfd.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("robosculpt: error:") and needle in err[0], err


def test_studio_needs_no_viser_to_build_the_parser():
    code = "import sys; from robosculpt.cli import build_parser; build_parser(); print('viser' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=os.environ)
    assert out.stdout.strip() == "False", out.stderr


@pytest.mark.subprocess
def test_children_start_with_sigint_at_its_default():
    """What the signal tests rely on, even when the suite itself was started with SIGINT ignored
    (tests/conftest.py): a child Python gets Ctrl-C as KeyboardInterrupt."""
    code = "import signal; print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    assert out.strip() == "True"


def test_the_studio_reads_the_task_given_at_start_and_each_preset_when_selected():
    """Start-up reads only the task given (the patient preset's segmentations cost seconds); the page lists every
    preset after it, and a preset selected is the task its own name loads."""
    import numpy as np

    from robosculpt._resources import preset_names
    from robosculpt.cli.studio import _Tasks
    from robosculpt.errors import InvalidInput
    from robosculpt.task import load_spec

    tasks = _Tasks("task2")
    assert list(tasks) == ["task2", *(n for n in preset_names() if n != "task2")]
    assert "patient" in tasks and len(tasks) == len(preset_names())
    assert set(tasks._loaded) == {"task2"}  # nothing else read yet
    np.testing.assert_allclose(tasks["task1"].cone.origin, load_spec("task1").cone.origin, atol=0.0)
    assert set(tasks._loaded) == {"task2", "task1"}
    with pytest.raises(KeyError):
        tasks["no_such_task"]
    with pytest.raises(InvalidInput):  # the task given is checked at start
        _Tasks("no_such_task")
