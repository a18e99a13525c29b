"""SVRPerceiver with property spaces and channel patterns, on synthetic haptic recordings
(``svr_data``)."""

import numpy as np
import pytest
from svr_data import ACTIONS, CHANNELS, SMALL_RBF

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception import SVRPerceiver


@pytest.mark.slow
def test_a_perceiver_pickled_before_property_spaces_observes_as_before(fitted_rbf, test_data):
    import pickle

    old = pickle.loads(pickle.dumps(fitted_rbf))
    for name in ("properties_", "_norm_prototypes", "cv_rmse_", "cv_nrmse_per_property_",
                 "properties"):
        del old.__dict__[name]  # what an earlier release's pickle lacks
    revived = pickle.loads(pickle.dumps(old))
    recs = test_data[0][:6]
    np.testing.assert_array_equal(revived.predict(recs), fitted_rbf.predict(recs))
    for rec in recs:
        a, b = revived.observe(rec), fitted_rbf.observe(rec)
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.cov, b.cov)


@pytest.mark.slow
def test_a_scaled_space_gives_the_unit_models_estimates_in_its_units(train, test_data,
                                                                      fitted_rbf):
    from beliefplan.properties import PROPERTIES, PropertySpace

    # the same labels in other units: every property on [0, 4], y' = 4 y. A power of two
    # normalizes back to the very same floats; any rounding would be amplified by the
    # random extra-trees ranking (a 1e-16 change of the labels moved out-of-sample
    # estimates by .05 when measured), so the comparison can be exact.
    space = PropertySpace(PROPERTIES, low=0.0, high=4.0, units="mm")
    recs, y, groups = train
    scaled = SVRPerceiver(**{**fitted_rbf.get_params(), "properties": space}).fit(
        recs, 4.0 * y, groups)
    test = test_data[0][:8]
    np.testing.assert_array_equal(scaled.predict(test), 4.0 * fitted_rbf.predict(test))
    a, b = scaled.observe(test[0]), fitted_rbf.observe(test[0])
    np.testing.assert_allclose(a.cov, 16.0 * b.cov, rtol=1e-12)
    for action in ACTIONS:
        np.testing.assert_array_equal(scaled.oof_[action], 4.0 * fitted_rbf.oof_[action])
        np.testing.assert_allclose(scaled.cv_rmse_[action],
                                   4.0 * fitted_rbf.cv_nrmse_per_property_[action], rtol=1e-12)
        assert scaled.cv_nrmse_[action] == pytest.approx(fitted_rbf.cv_nrmse_[action])
    assert scaled.predict(test).max() <= 4.0 and fitted_rbf.predict(test).max() <= 1.0


def test_labels_outside_the_space_are_refused(train):
    from beliefplan.properties import PropertySpace

    recs, y, groups = train
    space = PropertySpace(["f"], low=0.0, high=0.5)
    with pytest.raises(InvalidInputError, match=r"'f' \(row \d+\) is 0.\d+, outside \[0, 0.5\]"):
        SVRPerceiver(properties=space).fit(recs, y[:, 0], groups)
    with pytest.raises(InvalidInputError, match=r"y must have shape \(\d+, 1\) or \(\d+,\)"):
        SVRPerceiver(properties=PropertySpace(["f"])).fit(recs, y[:, 0][:-1], groups)


def test_channel_patterns_choose_among_named_sets(train, test_data):
    recs, y, groups = train
    sets = {"forces": ["right.D1.*", "right.D2.*"], "poses": ["right.C1.*", "right.C2.*"]}
    fitted = SVRPerceiver(**SMALL_RBF, feature_sets=sets).fit(recs, y, groups)
    # the labels drive the D channels only (make_data), so the force set wins
    assert fitted.feature_set_ == {"bend": "forces", "pierce": "forces"}
    assert all(c.split(".")[1] in ("D1", "D2") for c in fitted.channels_["bend"])
    assert set(fitted.set_scores_["bend"]) == {"forces", "poses"}
    every = SVRPerceiver(**SMALL_RBF, feature_sets="all").fit(recs, y, groups)
    assert every.channels_["bend"] == CHANNELS


@pytest.mark.parametrize("sets, match", [
    ({"forces": []}, r"feature set 'forces' must list channel patterns"),
    ({"none": ["gripper.*"]}, r"feature set 'none' selects none of the channels"),
    ("bogus", r"unknown feature set 'bogus'; known: auto, best, all, C"),
])
def test_bad_channel_patterns_are_refused(train, sets, match):
    recs, y, groups = train
    with pytest.raises((InvalidInputError, UnknownNameError), match=match):
        SVRPerceiver(**SMALL_RBF, feature_sets=sets).fit(recs, y, groups)
