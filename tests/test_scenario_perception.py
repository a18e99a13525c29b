"""Scenario: a small data set from the kitchen -> nu-SVR regressors -> Table II figures."""

import numpy as np
import pytest

from beliefplan.perception import SVRPerceiver
from beliefplan.perception.evaluate import nrmse, perception_table

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def data(small_dataset):
    return small_dataset


def test_regressors_beat_the_mean_predictor(data):
    train, test = data
    table = perception_table(train.recordings, train.y, train.groups, test.recordings, test.y,
                             feature_sets=("C", "C+D"), kernels=("linear",), nu_grid=(0.5,),
                             C_grid=(0.01, 0.1))
    for action in ("split", "bend"):
        best = min(table["actions"][action].values())
        assert best < 0.7 * table["mean_predictor"][action], table


def test_observations_in_property_space(data):
    train, test = data
    # the default configuration (RBF on ranked features), with fewer trees and folds
    model = SVRPerceiver(n_trees=30, cv_oof=4, n_features_grid=(25, 50)).fit(
        train.recordings, train.y, train.groups)
    obs = [model.observe(r) for r in test.recordings[:10]]
    means = np.array([o.mean for o in obs])
    assert np.all((means >= 0) & (means <= 1))
    for o in obs:
        assert np.all(np.linalg.eigvalsh(o.cov) > 0)
    assert nrmse(test.y[:10], means) < 0.3


def test_a_recording_missing_a_channel_is_named(data):
    from beliefplan.errors import RecordingError
    from beliefplan.recording import HapticRecording

    train, test = data
    model = SVRPerceiver(kernel="linear", feature_sets="D", nu_grid=(0.5,), C_grid=(0.1,)).fit(
        train.recordings, train.y, train.groups)
    rec = test.recordings[0]
    keep = [c for c in rec.channels if c != "right.D1.fz"]
    short = HapticRecording(rec.select(keep), keep, rec.rate, rec.action)
    with pytest.raises(RecordingError, match=r"right\.D1\.fz"):
        model.observe(short)
