"""SVRPerceiver's RBF configuration (the default) on synthetic haptic recordings
(``svr_data``): the features it reads, its fast predict, its calibrated covariance, the
grouped folds, and a perceiver pickled before the RBF kernel."""

import numpy as np
import pytest
from svr_data import ACTIONS, make_data

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception import SVRPerceiver, nrmse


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
        # measured 40 on both actions, the larger of the grid's two (10, 40)
        k = fitted_rbf.best_params_[a][0]["n_features"]
        assert k == 40 and len(fitted_rbf.selected_features_[a]) == k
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
