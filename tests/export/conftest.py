"""Fixtures of the export tests: the committed URDF read independently (tests/oracles/urdf_fk.py)."""

import pytest
from oracles.urdf_fk import committed_urdf


@pytest.fixture(scope="session")
def urdf():
    return committed_urdf()
