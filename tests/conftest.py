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


@pytest.fixture(scope="session")
def small_dataset():
    """A small kitchen data set (split and bend on 60 instances), split by instance."""
    from beliefplan.data.dataset import DatasetConfig, generate

    cfg = DatasetConfig(n_probes=120, n_instances=60, actions=("split", "bend"), seed=2)
    ds = generate(cfg, workers=2, progress=False)
    return ds.subset(ds.train), ds.subset(~ds.train)
