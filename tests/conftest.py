"""Shared fixtures. Tests do not depend on the working directory: data paths come from
:mod:`robosculpt._resources`, and ``tests/`` is put on ``sys.path`` for :mod:`oracles`."""

import signal
import sys
from pathlib import Path

import numpy as np
import pytest

TESTS = Path(__file__).resolve().parent
if str(TESTS) not in sys.path:
    sys.path.insert(0, str(TESTS))

from robosculpt.model import Robot  # noqa: E402
from robosculpt.task import load_spec  # noqa: E402

#: Folder of the tests' own data (the baseline of the CLI's output).
DATA = TESTS / "data"


def pytest_configure(config):
    """The processes the tests start rely on SIGINT reaching them as Ctrl-C would: a suite started with
    SIGINT ignored (a background job of a script, some CI runners) would pass that on to every child,
    whose Python then never raises KeyboardInterrupt. Catch it here, so that children start with the
    default disposition, whatever this process was started with."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def robot():
    return Robot.default()


@pytest.fixture(scope="session")
def task1_spec():
    return load_spec("task1")


@pytest.fixture(scope="session")
def task1(task1_spec):
    return task1_spec.sample()


@pytest.fixture(scope="session")
def task2():
    return load_spec("task2").sample()


def random_q(rng, n=1000):
    q = rng.uniform(-np.pi, np.pi, (n, 7))
    q[:, 6] = rng.uniform(0.0, 0.08, n)
    return q


def pytest_collection_modifyitems(config, items):
    """The suite runs on every core (pytest-xdist, ``--dist loadgroup``): tests are dealt out one by one,
    but those of a module that shares a module-scoped fixture (a run, a plan, a server) stay on one
    worker, so that the fixture is made once. Those groups are dealt out first, the single tests after
    them fill the workers up evenly (a long group dealt last would leave the other worker idle). Without
    xdist the group mark is inert and the order is the modules' own."""
    grouped = set()
    for item in items:
        defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
        if any(d.scope == "module" for chain in defs.values() for d in chain):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
            grouped.add(item.nodeid)
    if config.pluginmanager.hasplugin("xdist") and getattr(config.option, "numprocesses", None):
        items.sort(key=lambda item: item.nodeid not in grouped)  # stable: each module's order is kept


@pytest.fixture(scope="session")
def mastoid_run_file(tmp_path_factory):
    """``robosculpt ik mastoid -o run.npz``, made once a session (about 15 s): a mesh task's run."""
    from robosculpt.cli import main

    path = tmp_path_factory.mktemp("mastoid_run") / "run.npz"
    assert main(["ik", "mastoid", "-o", str(path), "--quiet"]) == 0
    return path


@pytest.fixture(scope="session")
def task1_run_file(tmp_path_factory):
    """``robosculpt ik task1 -o run.npz``, made once a session (about 5 s): a cone task's run (thesis mode)."""
    from robosculpt.cli import main

    path = tmp_path_factory.mktemp("task1_run") / "run.npz"
    assert main(["ik", "task1", "-o", str(path), "--quiet"]) == 0
    return path
