"""SVRPerceiver, Observation and perception_table on synthetic haptic recordings
(``svr_data``): the estimator contract, the linear configuration's estimates and the errors
of a bad fit.

The RBF configuration and the calibrated covariance are in ``test_svr_rbf.py``, recordings
unlike the training data in ``test_svr_distribution.py``, property spaces and channel
patterns in ``test_svr_spaces.py``.
"""

import json

import numpy as np
import pytest
from svr_data import ACTIONS, CHANNELS, RATE, SMALL_GRID, SMALL_RBF, T

from beliefplan.errors import (
    InvalidInputError,
    NotFittedError,
    ParameterRangeError,
    UnknownNameError,
)
from beliefplan.perception import (
    Observation,
    Perceiver,
    SVRPerceiver,
    check_is_fitted,
    format_table,
    nrmse,
    perception_table,
)
from beliefplan.perception.features import FEATURE_SETS
from beliefplan.recording import HapticRecording, channel_set

# -- Observation ------------------------------------------------------------------------


def test_observation_validates():
    obs = Observation("pierce", np.full(6, 0.5), 0.01 * np.eye(6))
    assert obs.mean.shape == (6,) and not obs.cov.flags.writeable and obs.latent is None
    with pytest.raises(InvalidInputError, match="mean"):
        Observation("pierce", np.zeros(5), np.eye(6))
    with pytest.raises(InvalidInputError, match="NaN"):
        Observation("pierce", np.array([np.nan, 0, 0, 0, 0, 0]), np.eye(6))
    with pytest.raises(InvalidInputError, match="cov"):
        Observation("pierce", np.zeros(6), np.eye(5))
    asym = np.eye(6)
    asym[0, 1] = 0.5
    with pytest.raises(InvalidInputError, match="symmetric"):
        Observation("pierce", np.zeros(6), asym)
    with pytest.raises(InvalidInputError, match="positive definite"):
        Observation("pierce", np.zeros(6), np.diag([1, 1, 1, 1, 1, 0.0]))
    with pytest.raises(InvalidInputError, match="action"):
        Observation("", np.zeros(6), np.eye(6))
    with pytest.raises(InvalidInputError, match="latent"):
        Observation("pierce", np.zeros(6), np.eye(6), latent=[np.inf])


# -- the estimator contract -------------------------------------------------------------


def test_init_only_stores_parameters():
    m = SVRPerceiver(feature_sets="D", cv=4)
    assert m.get_params() == {
        "feature_sets": "D",
        "kernel": "auto",
        "nu_grid": None,
        "C_grid": None,
        "n_features_grid": (25, 50, 100),
        "cv": 4,
        "cv_oof": 10,
        "uncertainty": "calibrated",
        "n_trees": 100,
        "random_state": 0,
        "n_jobs": None,
        "properties": None,
        "feature_family": "auto",
    }
    assert not [k for k in vars(m) if k.endswith("_")]
    assert repr(m) == "SVRPerceiver(cv=4, feature_sets='D')"  # scikit-learn's: the changed ones
    assert isinstance(m, Perceiver)


@pytest.mark.slow
def test_a_scikit_learn_estimator(train, test_data):
    from sklearn.base import BaseEstimator, clone
    from sklearn.model_selection import GridSearchCV, GroupKFold

    m = SVRPerceiver(feature_sets="D", cv=4)
    assert isinstance(m, BaseEstimator)
    twin = clone(m)
    assert twin is not m and twin.get_params() == m.get_params()
    assert m.get_params(deep=True) == m.get_params(deep=False)
    assert m.set_params(cv=5, kernel="linear") is m and (m.cv, m.kernel) == (5, "linear")
    with pytest.raises(ValueError, match="Invalid parameter 'depth'"):
        m.set_params(depth=3)
    # a grid search over a perceiver's parameters, scored by held-out NRMSE
    recs, y, groups = train
    search = GridSearchCV(
        SVRPerceiver(**SMALL_GRID, feature_sets="D"), {"nu_grid": [(0.25,), (0.75,)]},
        scoring=lambda est, X, Y: -nrmse(Y, est.predict(X)), cv=GroupKFold(2))
    search.fit(recs, y, groups=groups)
    # the two nus tie here (CV NRMSE .1525 both, measured): the search must score each at
    # the perceiver's precision and keep the better
    scores = search.cv_results_["mean_test_score"]
    assert scores == pytest.approx([-0.152, -0.152], abs=0.015)
    test_recs, test_y, _ = test_data
    mean = nrmse(test_y, np.broadcast_to(y.mean(axis=0), test_y.shape))
    assert mean == pytest.approx(0.266, abs=0.01)
    # measured .105: the regressor recovers y from the band energies to 40 % of the mean's error
    assert nrmse(test_y, search.best_estimator_.predict(test_recs)) < 0.13


def test_not_fitted(train):
    m = SVRPerceiver()
    with pytest.raises(NotFittedError, match=r"SVRPerceiver.*call fit"):
        m.observe(train[0][0])
    with pytest.raises(NotFittedError):
        check_is_fitted(m)
    with pytest.raises(AttributeError):  # NotFittedError is an AttributeError too
        m.predict(train[0][:2])


@pytest.mark.slow
def test_fit_returns_self_and_learned_attributes(fitted):
    assert fitted.actions_ == ACTIONS
    check_is_fitted(fitted)
    for a in ACTIONS:
        assert fitted.feature_set_[a] in FEATURE_SETS
        assert len(fitted.models_[a]) == 6
        assert set(fitted.set_scores_[a]) == set(FEATURE_SETS)
        scores = fitted.set_scores_[a]
        assert fitted.feature_set_[a] == min(scores, key=scores.__getitem__)
        chosen = fitted.feature_set_[a].split("+")
        assert all(channel_set(c) in chosen for c in fitted.channels_[a])


# -- quality ----------------------------------------------------------------------------


@pytest.mark.slow
def test_beats_mean_predictor_on_held_out_objects(fitted, train, test_data):
    recs, y, _ = test_data
    pred = fitted.predict(recs)
    assert pred.shape == (len(recs), 6)
    actions = np.array([r.action for r in recs])
    train_actions = np.array([r.action for r in train[0]])
    for a in ACTIONS:
        m = actions == a
        mean = train[1][train_actions == a].mean(axis=0)
        baseline = nrmse(y[m], np.broadcast_to(mean, y[m].shape))
        # measured .111 (bend) and .099 (pierce) against the mean predictor's .266
        assert nrmse(y[m], pred[m]) < 0.5 * baseline
        assert "D" in fitted.feature_set_[a]  # the informative channels are chosen


@pytest.mark.slow
def test_observation_from_observe(fitted, test_data):
    for rec in test_data[0][:4]:
        obs = fitted.observe(rec)
        assert isinstance(obs, Observation)
        assert obs.action == rec.action
        assert np.all((obs.mean >= 0) & (obs.mean <= 1))
        np.testing.assert_array_equal(obs.cov, obs.cov.T)
        assert np.all(np.linalg.eigvalsh(obs.cov) > 0)
        np.testing.assert_array_equal(obs.mean, fitted.predict([rec])[0])


@pytest.mark.slow
def test_cov_reflects_cv_error(fitted):
    for a in ACTIONS:
        # trace / 6 is the mean squared out-of-fold error (+ jitter)
        assert np.trace(fitted.cov_[a]) / 6 == pytest.approx(fitted.cv_nrmse_[a] ** 2 + 1e-4)


@pytest.mark.slow
def test_unknown_action(fitted):
    rec = HapticRecording(np.zeros((T, len(CHANNELS))), CHANNELS, RATE, "juggle")
    with pytest.raises(UnknownNameError, match="unknown action 'juggle'; known: bend, pierce"):
        fitted.observe(rec)


@pytest.mark.slow
def test_missing_channel_at_observe(fitted):
    keep = [i for i, c in enumerate(CHANNELS) if c != "right.D1.fz"]
    rec = HapticRecording(np.zeros((T, len(keep))), [CHANNELS[i] for i in keep], RATE, "bend")
    with pytest.raises(InvalidInputError, match=r"right\.D1\.fz"):
        fitted.observe(rec)


def test_deterministic(train, test_data):
    kw = {"feature_sets": {"bend": "D", "pierce": "C+D"}, **SMALL_RBF, "C_grid": (0.1, 1.0)}
    a = SVRPerceiver(**kw).fit(*train)
    b = SVRPerceiver(**kw).fit(*train)
    np.testing.assert_array_equal(a.predict(test_data[0]), b.predict(test_data[0]))
    for act in ACTIONS:
        np.testing.assert_array_equal(a.cov_[act], b.cov_[act])
    assert a.feature_set_ == {"bend": "D", "pierce": "C+D"}


def test_groups_none_means_one_group_per_recording(train):
    recs, y, _ = train
    m = SVRPerceiver(feature_sets="D", **SMALL_RBF).fit(recs, y)
    assert m.feature_set_ == {"bend": "D", "pierce": "D"}


def test_fit_input_errors(train):
    recs, y, groups = train
    with pytest.raises(InvalidInputError, match="object group"):
        SVRPerceiver(feature_sets="D", cv=3).fit(recs, y, np.arange(len(recs)) % 2)
    with pytest.raises(InvalidInputError, match="y must have shape"):
        SVRPerceiver().fit(recs, y[:-1], groups)
    with pytest.raises(InvalidInputError, match="groups"):
        SVRPerceiver().fit(recs, y, groups[:-1])
    with pytest.raises(UnknownNameError, match="feature set 'F'"):
        SVRPerceiver(feature_sets="F").fit(recs, y, groups)
    with pytest.raises(UnknownNameError, match="feature set 'X'"):
        SVRPerceiver(feature_sets={"bend": "X", "pierce": "D"}).fit(recs, y, groups)
    with pytest.raises(InvalidInputError, match="no entry for action 'pierce'"):
        SVRPerceiver(feature_sets={"bend": "D"}, **SMALL_RBF).fit(recs, y, groups)
    with pytest.raises(ParameterRangeError, match="nu_grid"):
        SVRPerceiver(nu_grid=(0.0,)).fit(recs, y, groups)
    with pytest.raises(ParameterRangeError, match="C_grid"):
        SVRPerceiver(C_grid=(-1.0,)).fit(recs, y, groups)
    with pytest.raises(InvalidInputError, match="cv"):
        SVRPerceiver(cv=1).fit(recs, y, groups)
    with pytest.raises(InvalidInputError, match="empty"):
        SVRPerceiver().fit([], np.zeros((0, 6)))


# -- evaluation -------------------------------------------------------------------------


def test_nrmse():
    assert nrmse(np.zeros((2, 6)), np.full((2, 6), 0.5)) == pytest.approx(0.5)
    assert nrmse([0.0, 1.0], [0.0, 1.0]) == 0.0
    with pytest.raises(InvalidInputError, match="same shape"):
        nrmse(np.zeros((2, 6)), np.zeros((3, 6)))
    with pytest.raises(InvalidInputError, match="empty"):
        nrmse(np.zeros((0, 6)), np.zeros((0, 6)))


@pytest.mark.slow
def test_perception_table(train, test_data):
    result = perception_table(
        *train,
        test_data[0],
        test_data[1],
        feature_sets=("C", "D"),
        nu_grid=(0.5,),
        C_grid=(0.1, 1.0),
        n_features_grid=(20,),
        n_trees=20,
        cv_oof=4,
    )
    assert set(result) == {"n_train", "n_test", "actions", "mean_predictor", "best_set",
                           "coverage", "feature_usage"}
    assert result["n_train"] == len(train[0]) and result["n_test"] == len(test_data[0])
    assert set(result["actions"]) == set(ACTIONS)
    for a in ACTIONS:
        row = result["actions"][a]
        assert set(row) == {"C", "D", "rbf C", "rbf D"}
        assert row["D"] < row["C"] and row["rbf D"] < row["rbf C"]  # dynamics carry y here
        # measured .111 (bend) and .099 (pierce) against the mean predictor's .266
        assert row["D"] < 0.13 and result["mean_predictor"][a] == pytest.approx(0.266, abs=0.01)
        assert result["best_set"][a] in ("D", "rbf D")
    assert set(result["coverage"]) == {"C", "D", "rbf C", "rbf D"}
    assert result["coverage"]["D"]["pooled"]["n"] == len(test_data[0])
    # no "rbf C+E+D" row here: the usage is the last row's, whose features are all D
    assert set(result["feature_usage"]["bend"]["inputs"]) <= {"D1", "D2", "D3"}
    assert json.loads(json.dumps(result)) == result

    text = format_table(result)
    lines = text.splitlines()
    assert any(line.startswith("mean predictor") for line in lines)
    best = next(line for line in lines if line.startswith("best set"))
    assert best.split()[2:] in (["D", "D"], ["rbf", "D", "rbf", "D"], ["D", "rbf", "D"],
                                ["rbf", "D", "D"])
    assert f"{result['actions']['bend']['D']:.3f}" in text
    assert "50 % / 90 % ellipsoids" in text and "bend (20 features): D" in text
    with pytest.raises(UnknownNameError, match="feature set"):
        perception_table(*train, test_data[0], test_data[1], feature_sets=("Z",))
    with pytest.raises(UnknownNameError, match="kernel"):
        perception_table(*train, test_data[0], test_data[1], kernels=("poly",))
