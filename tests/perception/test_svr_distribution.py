"""SVRPerceiver on recordings unlike its training data (synthetic, ``svr_data``): the
feature distance, the out-of-distribution warning and the observation's meta."""

import numpy as np
import pytest
from svr_data import ACTIONS, CHANNELS, RATE, T, make_data

from beliefplan.errors import InvalidInputError
from beliefplan.perception import Observation
from beliefplan.recording import HapticRecording


def _unlike_training(action):
    """An all-zero and a unit white-noise recording of the training channels."""
    noise = np.random.default_rng(3).normal(size=(T, len(CHANNELS)))
    return {"all-zero": HapticRecording(np.zeros((T, len(CHANNELS))), CHANNELS, RATE, action),
            "white noise": HapticRecording(noise, CHANNELS, RATE, action)}


@pytest.mark.slow
def test_recordings_unlike_the_training_data_warn(fitted_rbf, fitted):
    import warnings

    from beliefplan.errors import OutOfDistributionWarning
    from beliefplan.perception.svr import OOD_MARGIN

    assert issubclass(OutOfDistributionWarning, UserWarning)
    # the default configuration (all channels); measured 13.5-15.8 and 3.4-4.5
    for a in ACTIONS:
        for kind, rec in _unlike_training(a).items():
            with pytest.warns(OutOfDistributionWarning,
                              match=rf"^a recording of action '{a}' lies far outside the "
                                    rf"training data \(feature distance above 1\.5"):
                obs = fitted_rbf.observe(rec)
            assert obs.meta["out_of_distribution"] is True, kind
            assert obs.meta["feature_distance"] > 2 * OOD_MARGIN
            assert obs.meta["feature_distance_limit"] == OOD_MARGIN
            assert obs.meta["feature_distance"] == fitted_rbf.feature_distance([rec])[0]
            # only a warning: the estimate is what it was
            np.testing.assert_array_equal(obs.mean, fitted_rbf.predict([rec])[0])
    # the linear model on the D channels alone sees white noise at 1.9-2.6 and zeros at 16
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for a in ACTIONS:
            assert all(fitted.observe(r).meta["out_of_distribution"]
                       for r in _unlike_training(a).values())
    assert len(caught) == 2 * len(ACTIONS)
    assert all(w.category is OutOfDistributionWarning for w in caught)


@pytest.mark.slow
def test_held_out_probes_do_not_warn(fitted_rbf, fitted, test_data):
    import warnings

    from beliefplan.errors import OutOfDistributionWarning

    more = make_data(20, seed=3, first_id=300)[0]  # 20 more held-out objects
    for model in (fitted_rbf, fitted):
        with warnings.catch_warnings():
            warnings.simplefilter("error", OutOfDistributionWarning)
            for rec in test_data[0]:
                assert model.observe(rec).meta["out_of_distribution"] is False
        # measured at most 1.22 (1 is the farthest held-out training recording)
        assert model.feature_distance(test_data[0] + more).max() < 1.3


@pytest.mark.slow
def test_feature_spread_is_learned_out_of_fold(fitted_rbf, train):
    from beliefplan.perception.features import FEATURES_PER_INPUT
    from beliefplan.perception.svr import OOD_MARGIN

    assert set(fitted_rbf.feature_spread_) == set(ACTIONS)
    actions = np.array([r.action for r in train[0]])
    for a, spread in fitted_rbf.feature_spread_.items():
        n_features = len(fitted_rbf.channels_[a]) * FEATURES_PER_INPUT
        assert spread["mean"].shape == spread["std"].shape == (n_features,)
        assert spread["axes"].shape[1] == n_features and 1 <= len(spread["axes"]) < n_features
        assert spread["oof_distance"].shape == (np.sum(actions == a),)
        assert spread["oof_distance"].max() == pytest.approx(1.0)  # the scale's definition
        assert spread["limit"] == OOD_MARGIN
        # in-sample distances are smaller than held-out ones
        own = [r for r in train[0] if r.action == a]
        assert fitted_rbf.feature_distance(own).max() < 1.0  # measured 0.92 for both


@pytest.mark.slow
def test_a_perceiver_pickled_before_the_distribution_check_still_observes(fitted_rbf, test_data):
    import pickle
    import warnings

    old = pickle.loads(pickle.dumps(fitted_rbf))
    del old.__dict__["feature_spread_"]  # what an earlier release's pickle lacks
    revived = pickle.loads(pickle.dumps(old))
    rec = _unlike_training("bend")["all-zero"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obs = revived.observe(rec)
    assert obs.meta == {}
    np.testing.assert_array_equal(obs.mean, fitted_rbf.predict([rec])[0])
    assert np.isnan(revived.feature_distance([rec, test_data[0][0]])).all()


def test_observation_meta():
    obs = Observation("pierce", np.full(6, 0.5), 0.01 * np.eye(6))
    assert obs.meta == {}
    given = {"feature_distance": 0.4}
    obs = Observation("pierce", np.full(6, 0.5), 0.01 * np.eye(6), meta=given)
    given["feature_distance"] = 9.0
    assert obs.meta == {"feature_distance": 0.4}  # a copy
    with pytest.raises(InvalidInputError, match=r"^meta must be a mapping; got list$"):
        Observation("pierce", np.zeros(6), np.eye(6), meta=[("a", 1)])
