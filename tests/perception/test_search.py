"""Feature families and kernel chosen by grouped CV for recordings that are not the kitchen's."""

import pickle

import numpy as np
import pytest

from beliefplan.data.labs import make_lab, physical_rmse
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception.families import MAX_CROSS_CHANNELS
from beliefplan.perception.rbf import grouped_folds
from beliefplan.perception.search import (
    NULL_KERNEL,
    RIDGE_KERNEL,
    SELECTION_RULE,
    WINSOR_Z,
    Search,
)
from beliefplan.perception.svr import SVRPerceiver
from beliefplan.properties import PropertySpace
from beliefplan.recording import HapticRecording, arm_channels

FAST = {"n_trees": 20, "cv_oof": 5}


def _rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


@pytest.fixture(scope="module")
def squeeze():
    train, test = make_lab("squeeze", 32, seed=0), make_lab("squeeze", 30, seed=1)
    model = SVRPerceiver(properties=train.properties, **FAST).fit(
        train.recordings, train.y, train.groups)
    return train, test, model


def test_the_default_reads_a_stiffness_from_the_force_position_slope(squeeze):
    train, test, model = squeeze
    # measured: cross-channel slopes (with spectra), linear; .143 N/mm against the
    # physical model's .203 and the training mean's .80
    assert model.kernel_ == {"squeeze": ("linear",)}
    assert "cross" in model.feature_family_["squeeze"][0]
    assert any(name.startswith("slope_on[") for _, name in model.selected_features_["squeeze"])
    rmse = _rmse(model.predict(test.recordings), test.y)
    assert rmse < 0.2 * _rmse(train.y.mean(), test.y)
    assert rmse < 0.85 * physical_rmse(train, test)
    assert model.selection_rule_ == SELECTION_RULE
    # continuous labels, none shared: the calibration measures delta to every one
    np.testing.assert_allclose(model.prototypes_, np.unique(train.y, axis=0))
    scored = model.search_["squeeze"][0]
    assert {c["kernel"] for c in scored} == {"linear", "rbf", RIDGE_KERNEL, NULL_KERNEL}
    assert {"feature_family", "cv_rmse", "cv_se", "n_features", "C", "nu"} <= set(scored[0])


def test_a_searched_model_predicts_the_same_after_pickling(squeeze):
    _, test, model = squeeze
    again = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(again.predict(test.recordings), model.predict(test.recordings))
    obs = again.observe(test.recordings[0])
    assert obs.mean.shape == (1,) and obs.meta["feature_distance"] < obs.meta[
        "feature_distance_limit"]


@pytest.mark.slow
def test_a_resonance_is_read_by_its_frequency():
    train, test = make_lab("tap", 32, seed=0), make_lab("tap", 30, seed=1)
    model = SVRPerceiver(properties=train.properties, **FAST).fit(
        train.recordings, train.y, train.groups)
    # measured: the frequency family alone, 3.85 Hz against the physical model's 3.80; the
    # kitchen's configuration (Table I bands end at 16 Hz) reads nothing
    assert model.feature_family_["tap"] == ("frequency",)
    assert _rmse(model.predict(test.recordings), test.y) < 1.1 * physical_rmse(train, test)
    kitchen = SVRPerceiver(properties=train.properties, kernel="rbf", feature_family="spectra",
                           **FAST).fit(train.recordings, train.y, train.groups)
    assert kitchen.search_ == {"tap": ([],)}
    assert _rmse(kitchen.predict(test.recordings), test.y) > 0.8 * _rmse(train.y.mean(), test.y)


def test_labels_without_signal_get_the_training_mean():
    rng = np.random.default_rng(0)
    recs = [HapticRecording(rng.normal(size=(100, 2)), ("a.b.x", "a.b.y"), 50.0, "noise")
            for _ in range(40)]
    y = rng.uniform(0, 1, (40, 1))
    model = SVRPerceiver(properties=PropertySpace(["p"]), **FAST).fit(recs, y)
    assert model.kernel_ == {"noise": (NULL_KERNEL,)}
    np.testing.assert_allclose(model.predict(recs[:3]).ravel(), y.mean())
    assert model.selected_features_ == {"noise": ()}


def _dense_weak_signal(seed, noise):
    # a label spread over 60 features, each carrying little of it: what a ridge reads
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(60, 60))
    signal = X @ rng.normal(size=60)
    y = (0.5 + 0.08 * signal / signal.std() + noise * rng.normal(size=60))[:, None]
    return {"time": X}, y


def test_the_ridge_replaces_the_mean_when_its_paired_gain_exceeds_a_standard_error():
    blocks, y = _dense_weak_signal(4, 0.16)
    folds = grouped_folds(3, y, np.arange(60))

    def search(kernels):
        s = Search(blocks, y, folds, {"C": None, "nu": None}, 20, 0)
        return s, s.choose(0, kernels, ("time",), False)

    # measured: no candidate beats the mean by an unpaired standard error (folds' spread)
    # and the SVRs alone give the mean; the ridge's paired gain is 1.97 standard errors
    _, (without, _) = search(("linear", "rbf"))
    assert without.kernel == NULL_KERNEL
    s, (chosen, scored) = search(("linear", "rbf", RIDGE_KERNEL))
    best = min((c for c in scored if c.kernel != NULL_KERNEL), key=lambda c: c.cv_rmse)
    assert s.null(0).cv_rmse <= best.cv_rmse + best.cv_se  # the rule alone: the mean
    gain, se = s.paired_gain(0)
    assert 1.5 * se < gain < 2.5 * se
    assert chosen.kernel == RIDGE_KERNEL and chosen.params["n_features"] == 60


def test_the_paired_gain_is_over_objects():
    blocks, y = _dense_weak_signal(0, 0.1)
    # one probe an object: the plain standard error of the mean difference
    s = Search(blocks, y, grouped_folds(4, y, np.arange(60)), {"C": None, "nu": None}, 10, 0)
    s.score(("time",), RIDGE_KERNEL, 0)
    s.null(0)
    d = s._sq[(NULL_KERNEL, 0)] - s._sq[(RIDGE_KERNEL, 0)]
    assert s.paired_gain(0) == pytest.approx((d.mean(), d.std(ddof=1) / np.sqrt(60)))
    # each object probed three times, alike: as many differences, a third of the
    # independent ones, and the standard error grows by about sqrt(3)
    tripled = np.repeat(y, 3, axis=0) + np.random.default_rng(1).normal(0, 1e-3, (180, 1))
    groups = np.repeat(np.arange(60), 3)
    s3 = Search({"time": np.repeat(blocks["time"], 3, axis=0)}, tripled,
                grouped_folds(4, tripled, groups), {"C": None, "nu": None}, 10, 0,
                groups=groups)
    s3.score(("time",), RIDGE_KERNEL, 0)
    s3.null(0)
    d3 = s3._sq[(NULL_KERNEL, 0)] - s3._sq[(RIDGE_KERNEL, 0)]
    gain, se = s3.paired_gain(0)
    assert gain == pytest.approx(d3.mean())
    naive = d3.std(ddof=1) / np.sqrt(180)
    assert 1.5 * naive < se < 2.0 * naive


def test_a_candidate_s_standard_error_is_over_objects():
    from beliefplan.perception.search import rmse_se

    rng = np.random.default_rng(2)
    sq = rng.exponential(0.01, 60)
    # one probe an object: the delta method on the plain standard error of the MSE
    want = sq.std(ddof=1) / np.sqrt(60) / (2 * np.sqrt(sq.mean()))
    assert rmse_se(sq, np.arange(60)) == pytest.approx(want)
    assert rmse_se(np.zeros(5), np.arange(5)) == 0.0


@pytest.mark.slow
def test_forward_selection_reads_a_steady_standard_error():
    # measured on this draw: the three folds' spread put time+cross's standard error at
    # 0.0019 and catch22 was added (held out: 0.160 N/mm, the physical model 0.155); over
    # the objects it is not, and the error is 0.113
    train, test = make_lab("squeeze", 48, seed=2), make_lab("squeeze", 40, seed=3)
    model = SVRPerceiver(properties=train.properties).fit(train.recordings, train.y,
                                                          train.groups)
    assert model.feature_family_["squeeze"] == ("time+cross",)
    assert _rmse(model.predict(test.recordings), test.y) < 0.8 * physical_rmse(train, test)


def test_the_ridge_penalty_leaves_out_objects():
    from sklearn.linear_model import Ridge

    from beliefplan.perception.search import RIDGE_ALPHAS, grouped_loo_alpha

    rng = np.random.default_rng(0)
    Z = rng.normal(size=(40, 15))
    y = 0.5 * Z[:, 0] + rng.normal(size=40)

    def brute(groups):  # refit without each object in turn
        err = [sum(np.sum((Ridge(alpha=a).fit(Z[groups != k], y[groups != k]).predict(
            Z[groups == k]) - y[groups == k]) ** 2) for k in np.unique(groups))
            for a in RIDGE_ALPHAS]
        return RIDGE_ALPHAS[int(np.flatnonzero(np.asarray(err) <= min(err) * (1 + 1e-9))[-1])]

    # measured: 1778 one probe an object; 1e4 when pairs of probes are one object's
    for groups in (np.arange(40), np.repeat(np.arange(20), 2)):
        assert grouped_loo_alpha(Z, y, groups) == brute(groups)
    assert grouped_loo_alpha(Z, y, np.arange(40)) < grouped_loo_alpha(
        Z, y, np.repeat(np.arange(20), 2))


def test_a_ridge_perceiver_reads_every_feature_winsorized():
    train, test = make_lab("squeeze", 32, seed=0), make_lab("squeeze", 30, seed=1)
    model = SVRPerceiver(properties=train.properties, kernel="ridge", **FAST).fit(
        train.recordings, train.y, train.groups)
    assert model.kernel_ == {"squeeze": (RIDGE_KERNEL,)}
    assert model.feature_family_["squeeze"] == ("spectra+time+frequency+cross+catch22",)
    n = model.best_params_["squeeze"][0]["n_features"]
    assert len(model.selected_features_["squeeze"]) == n == model.models_["squeeze"][0][
        "take"].kw_args["indices"].size
    # measured: .280 N/mm against the mean's .798 and the physical model's .203
    rmse = _rmse(model.predict(test.recordings), test.y)
    assert rmse < 0.4 * _rmse(train.y.mean(), test.y)
    assert rmse < 1.5 * physical_rmse(train, test)
    # a feature 100 standard deviations out moves the estimate as one at WINSOR_Z does
    pipe = model.models_["squeeze"][0]
    Z = np.zeros((2, n))
    Z[0, 0], Z[1, 0] = 100.0, WINSOR_Z
    ridge = pipe.named_steps["ridge"]
    assert ridge.predict(Z[:1]) == pytest.approx(ridge.predict(Z[1:]))
    again = pickle.loads(pickle.dumps(model))
    np.testing.assert_array_equal(again.predict(test.recordings), model.predict(test.recordings))


def test_forward_selection_does_not_add_a_family_of_noise():
    rng = np.random.default_rng(3)
    n = 48
    signal = rng.normal(size=(n, 4))
    y = (signal[:, 0] * 0.2 + 0.5)[:, None]
    blocks = {"time": signal, "catch22": rng.normal(size=(n, 30))}
    groups = np.arange(n)
    search = Search(blocks, y, grouped_folds(3, y, groups), {"C": None, "nu": None}, 20, 0)
    chosen, scored = search.choose(0, ("linear", "rbf"), ("time", "catch22"), True)
    assert chosen.families == ("time",) and chosen.kernel == "linear"
    assert chosen.cv_rmse < 0.2 * search.null(0).cv_rmse
    assert any(c.families == ("time", "catch22") for c in scored)  # tried, not kept



def test_threads_search_the_properties_as_one_thread_does():
    # n_jobs runs the properties' searches in threads that share the folds' rankings: the
    # choices and every candidate's score are those of one thread, in property order
    rng = np.random.default_rng(4)
    n = 36
    signal = rng.normal(size=(n, 3))
    y = np.column_stack([0.5 + 0.2 * signal[:, 0], 0.5 + 0.1 * np.tanh(signal[:, 1]),
                         rng.uniform(size=n)])
    blocks = {"time": np.hstack([signal, rng.normal(size=(n, 5))]),
              "catch22": rng.normal(size=(n, 12))}
    folds = grouped_folds(3, y, np.arange(n))

    def search(n_jobs):
        return Search(blocks, y, folds, {"C": None, "nu": None}, 10, 0, n_jobs).choose_all(
            ("linear", "rbf", RIDGE_KERNEL), ("time", "catch22"), True)

    one, two = search(None), search(2)
    assert [c for c, _ in one] == [c for c, _ in two]
    assert [[c.to_dict() for c in s] for _, s in one] == [[c.to_dict() for c in s]
                                                          for _, s in two]
    # the first two properties read the signal's family; the third has none to read
    assert [c.families for c, _ in one[:2]] == [("time",), ("time",)]
    assert one[2][0].kernel == NULL_KERNEL


def test_a_perceiver_fits_the_same_in_two_threads():
    # the properties' searches and the out-of-fold fits run in threads with n_jobs
    train = make_lab("squeeze", 30, seed=3)
    y = np.column_stack([train.y[:, 0], train.y[:, 0] ** 2 / 4.0])
    space = PropertySpace(["stiffness", "square"], low=[0.0, 0.0], high=[5.0, 7.0])
    one, two = (SVRPerceiver(properties=space, n_jobs=n, **FAST).fit(
        train.recordings, y, train.groups) for n in (None, 2))
    assert one.best_params_ == two.best_params_ and one.search_ == two.search_
    np.testing.assert_array_equal(one.oof_["squeeze"], two.oof_["squeeze"])
    np.testing.assert_array_equal(one.predict(train.recordings), two.predict(train.recordings))


def _kitchen_noise():
    """Twelve recordings on the kitchen's right-arm channels, six uniform labels."""
    rng = np.random.default_rng(1)
    channels = arm_channels("right")
    recs = [HapticRecording(rng.normal(size=(64, len(channels))), channels, 40.0, "bend")
            for _ in range(12)]
    return recs, rng.uniform(0, 1, (12, 6))


def test_the_kitchen_recordings_keep_table_ii_models():
    recs, y = _kitchen_noise()
    model = SVRPerceiver(feature_sets="D", n_trees=10, cv_oof=3, C_grid=(1.0,),
                         n_features_grid=(10,)).fit(recs, y)
    assert model.families_ == {"bend": ("spectra",)}
    assert model.kernel_ == {"bend": ("rbf",) * 6}
    assert model.search_ == {"bend": ([],) * 6}


def test_the_ridge_fits_the_kitchen_recordings_on_their_spectra():
    # not Table II's models: the search's ridge (or the mean) per property, on the spectra
    recs, y = _kitchen_noise()
    model = SVRPerceiver(feature_sets="D", kernel="ridge", cv_oof=3).fit(recs, y)
    assert model.families_ == {"bend": ("spectra",)}
    assert set(model.kernel_["bend"]) <= {RIDGE_KERNEL, NULL_KERNEL}
    assert model.predict(recs[:2]).shape == (2, 6)


def test_cross_is_left_out_of_the_search_beyond_its_channels_and_refused_when_asked():
    n = MAX_CROSS_CHANNELS + 1
    rng = np.random.default_rng(2)
    chans = tuple(f"arm.f{i}.x" for i in range(n))
    recs = [HapticRecording(rng.normal(size=(40, n)), chans, 50.0, "push") for _ in range(12)]
    y = rng.uniform(0, 1, (12, 1))
    space = PropertySpace(["p"])
    model = SVRPerceiver(properties=space, kernel="linear", feature_family=["time", "cross"],
                         n_trees=10, cv_oof=3).fit(recs, y)
    assert all(c["feature_family"] != "cross" for c in model.search_["push"][0])
    with pytest.raises(InvalidInputError, match=f"at most {MAX_CROSS_CHANNELS} channels"):
        SVRPerceiver(properties=space, feature_family="cross", n_trees=10, cv_oof=3).fit(recs, y)


@pytest.mark.parametrize("kw, error, match", [
    ({"feature_family": "wavelets"}, UnknownNameError, "wavelets"),
    ({"feature_family": 3}, InvalidInputError, "feature_family"),
    ({"kernel": "poly"}, UnknownNameError, "auto, rbf, linear, ridge"),
    ({"kernel": "ridge", "C_grid": (1.0,)}, InvalidInputError, "C_grid.*ridge"),
])
def test_bad_search_settings_are_named(kw, error, match):
    lab = make_lab("squeeze", 4, seed=0)
    with pytest.raises(error, match=match):
        SVRPerceiver(properties=lab.properties, **kw).fit(lab.recordings, lab.y, lab.groups)


def test_cross_is_searched_on_a_small_set_of_a_wide_recording():
    # 14 channels: too many to pair, but the pattern set "pair" holds two of them
    rng = np.random.default_rng(6)
    chans = tuple(f"s.c{i}.x" for i in range(MAX_CROSS_CHANNELS + 2))
    recs, y = [], []
    for _ in range(30):
        k = rng.uniform(0.2, 0.8)
        x = rng.normal(size=(60, len(chans)))
        x[:, 1] = k * x[:, 0] + rng.normal(0, 0.01, 60)  # c1's slope on c0 is the label
        recs.append(HapticRecording(x, chans, 50.0, "press"))
        y.append([k])
    model = SVRPerceiver(properties=PropertySpace(["k"]), n_trees=10, cv_oof=3,
                         feature_sets={"pair": ["s.c0.*", "s.c1.*"]}).fit(recs, np.array(y))
    assert any("cross" in c["feature_family"] for c in model.search_["press"][0])
    assert "cross" in model.feature_family_["press"][0]


def test_a_kitchen_run_may_search_families_and_default_keys_stay_as_they_were():
    from beliefplan.experiment.models import perception_settings

    assert "feature_family" not in perception_settings(None)
    got = perception_settings({"feature_family": ["spectra", "time"]})
    assert got["feature_family"] == ["spectra", "time"] and got["kernel"] == "rbf"
