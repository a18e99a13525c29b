"""Shared fixtures: one kitchen per test session (building one takes a quarter second)."""

import numpy as np
import pytest

from beliefplan.sim import Kitchen


@pytest.fixture(scope="session")
def kitchen():
    k = Kitchen(seed=11)
    yield k
    k.close()


@pytest.fixture
def rng():
    return np.random.default_rng(1234)
