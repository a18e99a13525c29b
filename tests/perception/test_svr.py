"""SVRPerceiver, Observation and perception_table on synthetic haptic recordings.

The synthetic "physics": an object has hidden properties y in [0, 1]^6. Its D channels carry
a sinusoid plus a decay whose log-amplitude is a fixed linear function of y (one per action)
and whose frequency and time constant follow one property each; C and E channels are white
noise of random scale, unrelated to y. Recordings of one object share a group id.
"""

import json

import numpy as np
import pytest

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
from beliefplan.recording import HapticRecording, arm_channels, channel_set

RATE = 40.0
T = 320
CHANNELS = arm_channels("right")
_SETS = np.array([channel_set(c) for c in CHANNELS])
D_IDX = np.flatnonzero(_SETS == "D")
CE_IDX = np.flatnonzero(_SETS != "D")
ACTIONS = ("bend", "pierce")
_MIX = np.random.default_rng(20240)
W = {a: _MIX.normal(size=(D_IDX.size, 6)) for a in ACTIONS}
FREQ_PROP = {a: _MIX.integers(0, 6, size=D_IDX.size) for a in ACTIONS}
SMALL_GRID = {"kernel": "linear", "nu_grid": (0.25, 0.75), "C_grid": (0.1, 1.0)}
#: A small RBF configuration: few trees and out-of-fold folds keep the tests fast.
SMALL_RBF = {"n_trees": 20, "cv_oof": 4, "C_grid": (1.0,), "n_features_grid": (20,)}


def make_data(n_objects, reps=2, seed=0, first_id=0):
    """Recordings, labels (n, 6) and object ids (n,) for ``n_objects`` x 2 actions x reps."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / RATE
    recs, ys, groups = [], [], []
    for i, y in enumerate(rng.uniform(size=(n_objects, 6))):
        for a in ACTIONS:
            for _ in range(reps):
                data = 0.05 * rng.normal(size=(T, len(CHANNELS)))
                data[:, CE_IDX] *= rng.lognormal(0.0, 0.7, size=CE_IDX.size)
                amp = 10.0 ** (0.6 * W[a] @ y + rng.normal(0.0, 0.05, size=D_IDX.size))
                f = 0.8 + 8.0 * y[FREQ_PROP[a]]
                tau = 0.2 + 2.0 * y[(FREQ_PROP[a] + 1) % 6]
                phase = rng.uniform(0.0, 2 * np.pi, size=D_IDX.size)
                data[:, D_IDX] += amp * (np.sin(2 * np.pi * f * t + phase) + np.exp(-t / tau))
                recs.append(HapticRecording(data, CHANNELS, RATE, a, meta={"object": i}))
                ys.append(y)
                groups.append(first_id + i)
    return recs, np.array(ys), np.array(groups)


@pytest.fixture(scope="module")
def train():
    return make_data(16, seed=1)


@pytest.fixture(scope="module")
def test_data():
    return make_data(8, seed=2, first_id=100)


@pytest.fixture(scope="module")
def fitted(train):
    """The paper's linear configuration, choosing among all feature sets."""
    return SVRPerceiver(**SMALL_GRID).fit(*train)


@pytest.fixture(scope="module")
def fitted_rbf(train):
    """The default configuration: RBF on the features a tree ranking keeps."""
    return SVRPerceiver(C_grid=(1.0, 10.0), n_features_grid=(10, 40), n_trees=30,
                        cv_oof=5).fit(*train)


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
    assert search.best_score_ == scores.max()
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


# -- the RBF configuration --------------------------------------------------------------


@pytest.mark.slow
def test_rbf_reads_the_informative_channels(fitted_rbf, train, test_data):
    recs, y, _ = test_data
    pred = fitted_rbf.predict(recs)
    actions = np.array([r.action for r in recs])
    train_actions = np.array([r.action for r in train[0]])
    usage = fitted_rbf.feature_usage()
    for a in ACTIONS:
        m = actions == a
        mean = train[1][train_actions == a].mean(axis=0)
        baseline = nrmse(y[m], np.broadcast_to(mean, y[m].shape))
        # the synthetic log-amplitudes are linear in y and 16 objects are few for an RBF
        # model: measured 0.68 of the baseline (the linear model: below 0.6)
        assert nrmse(y[m], pred[m]) < 0.75 * baseline
        assert fitted_rbf.feature_set_[a] == "C+E+D"  # "auto": the ranking chooses
        k = fitted_rbf.best_params_[a][0]["n_features"]
        assert k in (10, 40) and len(fitted_rbf.selected_features_[a]) == k
        # the C and E channels are noise: the ranking keeps (almost) only D features
        d_share = sum(v for code, v in usage[a]["inputs"].items() if code.startswith("D"))
        assert d_share >= 0.9
        assert sum(usage[a]["bands"].values()) == pytest.approx(1.0)


@pytest.mark.slow
def test_rbf_fast_path_equals_the_pipeline(fitted_rbf, test_data):
    from beliefplan.perception.features import recording_features

    for a in ACTIONS:
        recs = [r for r in test_data[0] if r.action == a]
        X = np.stack([recording_features(r, fitted_rbf.channels_[a]).reshape(-1)
                      for r in recs])
        np.testing.assert_allclose(fitted_rbf.predict(recs),
                                   np.clip(fitted_rbf.models_[a].predict(X), 0, 1),
                                   rtol=0, atol=1e-10)


@pytest.mark.slow
def test_calibrated_cov_grows_with_the_distance_to_a_label(fitted_rbf, test_data):
    for rec in test_data[0][:6]:
        obs = fitted_rbf.observe(rec)
        c0, c1 = fitted_rbf.cov_scale_[rec.action]
        delta = np.min(np.linalg.norm(fitted_rbf.prototypes_ - obs.mean, axis=1))
        np.testing.assert_allclose(obs.cov, (c0 + c1 * delta**2) * np.eye(6), rtol=1e-12)
    with pytest.raises(UnknownNameError, match="uncertainty"):
        SVRPerceiver(uncertainty="guess").fit(*make_data(4))
    with pytest.raises(UnknownNameError, match="kernel"):
        SVRPerceiver(kernel="poly").fit(*make_data(4))
    with pytest.raises(InvalidInputError, match="n_features_grid"):
        SVRPerceiver(n_features_grid=(0,)).fit(*make_data(4))


@pytest.mark.slow
def test_calibrated_coverage_on_held_out_objects(fitted_rbf, test_data):
    from beliefplan.perception.evaluate import observation_coverage

    cov = observation_coverage(fitted_rbf, test_data[0], test_data[1])
    assert cov["pooled"]["n"] == len(test_data[0]) == 32
    # out-of-fold calibration on 16 objects, judged on 8 others (32 probes): a binomial
    # share of 32 has a standard error of 0.09 at 0.5 (measured: 0.69), so allow 2.2 of them
    assert abs(cov["pooled"]["0.5"] - 0.5) <= 0.2
    assert abs(cov["pooled"]["0.9"] - 0.9) <= 0.1


def test_folds_are_stratified_by_category():
    from beliefplan.perception.rbf import grouped_folds

    rng = np.random.default_rng(0)
    labels = rng.uniform(size=(5, 6))
    groups = np.repeat(np.arange(60), 2)  # 60 objects, two probes each
    y = labels[np.arange(60) % 5][groups]
    for train_idx, test_idx in grouped_folds(4, y, groups):
        assert not set(groups[train_idx]) & set(groups[test_idx])
        counts = [np.sum(np.all(y[test_idx] == lab, axis=1)) for lab in labels]
        assert min(counts) == max(counts) == 6  # 3 of each category's 12 objects
    y_cont = rng.uniform(size=(120, 6))  # continuous labels: plain grouped folds
    assert len(grouped_folds(4, y_cont, groups)) == 4


@pytest.mark.slow
def test_a_perceiver_pickled_before_the_rbf_kernel_still_observes(fitted, test_data):
    import pickle

    old = pickle.loads(pickle.dumps(fitted))
    for name in SVRPerceiver.added_params:  # what an earlier release's pickle lacks
        del old.__dict__[name]
    old.__dict__.pop("cov_scale_")
    revived = pickle.loads(pickle.dumps(old))
    assert revived.kernel == "linear" and revived.uncertainty == "residual"
    rec = test_data[0][0]
    obs = revived.observe(rec)
    np.testing.assert_array_equal(obs.mean, fitted.predict([rec])[0])
    np.testing.assert_array_equal(obs.cov, fitted.cov_[rec.action])


# -- recordings unlike the training data ------------------------------------------------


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


# -- property spaces and channel patterns ---------------------------------------------------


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
