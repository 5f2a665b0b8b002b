import numpy as np
import pytest

from robosculpt.model import Robot
from robosculpt.tasks import TaskSpec


@pytest.fixture(scope="session")
def robot():
    return Robot.default()


@pytest.fixture(scope="session")
def task1_spec():
    return TaskSpec.load("task1")


@pytest.fixture(scope="session")
def task1(task1_spec):
    return task1_spec.sample()


@pytest.fixture(scope="session")
def task2():
    return TaskSpec.load("task2").sample()


def random_q(rng, n=1000):
    q = rng.uniform(-np.pi, np.pi, (n, 7))
    q[:, 6] = rng.uniform(0.0, 0.08, n)
    return q
