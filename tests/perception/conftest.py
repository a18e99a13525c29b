"""Shared fixtures of the SVRPerceiver tests: the synthetic training and test recordings
(``svr_data``) and the two configurations fitted on them, once per test process."""

import pytest
from svr_data import SMALL_GRID, make_data

from beliefplan.perception import SVRPerceiver


@pytest.fixture(scope="session")
def train():
    return make_data(16, seed=1)


@pytest.fixture(scope="session")
def test_data():
    return make_data(8, seed=2, first_id=100)


@pytest.fixture(scope="session")
def fitted(train):
    """The paper's linear configuration, choosing among all feature sets."""
    return SVRPerceiver(**SMALL_GRID).fit(*train)


@pytest.fixture(scope="session")
def fitted_rbf(train):
    """The default configuration: RBF on the features a tree ranking keeps."""
    return SVRPerceiver(C_grid=(1.0, 10.0), n_features_grid=(10, 40), n_trees=30,
                        cv_oof=5).fit(*train)
