"""MixtureBelief: moments, sampling, entropy and the "bayes" and "paper" update rules."""

import dataclasses
import pickle
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.stats import multivariate_normal

from beliefplan.belief import HapticCategories, MixtureBelief
from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.perception.base import Observation

LOW, HIGH = np.full(6, 0.3), np.full(6, 0.7)
COV = 0.01 * np.eye(6)


def two_cats(counts=(10, 30)):
    return HapticCategories(
        means=np.stack([LOW, HIGH]),
        covs=np.stack([COV, COV]),
        counts=list(counts),
        actions=["pierce", "bend"],
    )


def belief(rule="bayes", weights="uniform", decay=0.9):
    return MixtureBelief.from_categories(two_cats(), weights=weights, rule=rule, decay=decay)


def obs(y, var=0.01):
    return Observation("pierce", np.asarray(y, dtype=float) * np.ones(6), var * np.eye(6))


@pytest.fixture(autouse=True)
def _no_warnings():
    # any unexpected RuntimeWarning (overflow, degeneration) fails the test
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


# -- construction ---------------------------------------------------------------------------


def test_from_categories_weights():
    np.testing.assert_allclose(belief().weights, [0.5, 0.5])
    np.testing.assert_allclose(belief(weights="counts").weights, [0.25, 0.75])
    b = MixtureBelief.from_categories(two_cats(), weights=np.array([0.1, 0.9]))
    np.testing.assert_allclose(b.weights, [0.1, 0.9])
    assert b.n_components == 2 and b.n_observations == 0
    with pytest.raises(UnknownNameError):
        MixtureBelief.from_categories(two_cats(), weights="bogus")
    with pytest.raises(InvalidInputError, match="HapticCategories"):
        MixtureBelief.from_categories({"means": LOW})


@pytest.mark.parametrize(
    "kwargs, err, match",
    [
        ({"weights": [0.5, 0.6]}, InvalidInputError, "sum to 1"),
        ({"weights": [1.5, -0.5]}, InvalidInputError, ">= 0"),
        ({"weights": [np.nan, 1.0]}, InvalidInputError, "NaN"),
        ({"means": np.zeros((3, 6))}, InvalidInputError, r"one entry per component \(3\); got 2"),
        ({"covs": np.stack([COV, -COV])}, InvalidInputError, "positive definite"),
        ({"rule": "kalman"}, UnknownNameError, "bayes"),
        ({"decay": 0.0}, ParameterRangeError, "decay"),
        ({"decay": 1.5}, ParameterRangeError, "decay"),
        ({"prior_weights": [1.0]}, InvalidInputError, "prior"),
        ({"history_means": np.zeros((1, 6))}, InvalidInputError, "history_covs"),
    ],
)
def test_constructor_validation(kwargs, err, match):
    base = {"weights": [0.5, 0.5], "means": np.stack([LOW, HIGH]), "covs": np.stack([COV, COV])}
    with pytest.raises(err, match=match):
        MixtureBelief(**{**base, **kwargs})


# -- immutability ---------------------------------------------------------------------------


def test_immutable_and_update_returns_new_object():
    src_means = np.stack([LOW, HIGH])
    b = MixtureBelief(weights=[0.5, 0.5], means=src_means, covs=np.stack([COV, COV]))
    src_means[0] = 0.0  # the belief holds its own copy
    np.testing.assert_allclose(b.means[0], LOW)
    before = (b.weights.copy(), b.means.copy(), b.covs.copy())
    b2 = b.update(obs(0.7))
    assert b2 is not b
    for old, now in zip(before, (b.weights, b.means, b.covs), strict=True):
        np.testing.assert_array_equal(old, now)
    assert b.n_observations == 0 and b2.n_observations == 1
    for arr in (b2.weights, b2.means, b2.covs, b2.prior_weights, b2.history_means, b2.history_covs):
        assert not arr.flags.writeable
    with pytest.raises(ValueError):
        b2.weights[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        b2.weights = np.array([1.0, 0.0])


# -- moments, densities, sampling, entropy -----------------------------------------------


def test_moments_match_hand_computation():
    b = belief(weights="counts")
    w = np.array([0.25, 0.75])
    mu = w[0] * LOW + w[1] * HIGH
    np.testing.assert_allclose(b.mean(), mu)
    expected = COV + sum(
        wk * np.outer(m - mu, m - mu) for wk, m in zip(w, (LOW, HIGH), strict=True)
    )
    np.testing.assert_allclose(b.cov(), expected)


def test_component_log_likelihood_matches_scipy():
    b = belief()
    y = np.random.default_rng(0).uniform(0, 1, (5, 6))
    ll = b.component_log_likelihood(y)
    assert ll.shape == (5, 2)
    for k, m in enumerate((LOW, HIGH)):
        np.testing.assert_allclose(ll[:, k], multivariate_normal(m, COV).logpdf(y))
    assert b.component_log_likelihood(y[0]).shape == (1, 2)
    np.testing.assert_allclose(b.log_pdf(y), np.log(0.5 * np.exp(ll).sum(axis=1)))
    with pytest.raises(InvalidInputError, match=r"shape \(6,\) or \(n, 6\)"):
        b.component_log_likelihood(np.zeros((2, 5)))
    with pytest.raises(InvalidInputError, match="NaN"):
        b.component_log_likelihood(np.full(6, np.nan))


def test_sample_shapes_and_determinism():
    b = belief(weights="counts")
    a1 = b.sample(50, np.random.default_rng(7))
    a2 = b.sample(50, np.random.default_rng(7))
    assert a1.shape == (50, 6)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(a1, b.sample(50, 7))  # an int is a seed
    assert not np.array_equal(a1, b.sample(50, np.random.default_rng(8)))
    assert b.sample(0, np.random.default_rng(0)).shape == (0, 6)
    wide = MixtureBelief(weights=[1.0], means=[np.full(6, 0.5)], covs=[np.eye(6)])
    clipped = wide.sample(200, np.random.default_rng(0), clip=True)
    assert clipped.min() >= 0.0 and clipped.max() <= 1.0
    with pytest.raises(InvalidInputError, match="rng"):
        b.sample(5, None)
    with pytest.raises(InvalidInputError, match="n must be"):
        b.sample(-1, 0)


def test_sample_moments_match_mixture_moments():
    b = belief(weights="counts")
    y = b.sample(40_000, np.random.default_rng(1))
    np.testing.assert_allclose(y.mean(axis=0), b.mean(), atol=0.005)
    np.testing.assert_allclose(np.cov(y.T), b.cov(), atol=0.005)


def test_entropy():
    single = MixtureBelief(weights=[1.0], means=[LOW], covs=[COV])
    exact = 0.5 * np.log((2 * np.pi * np.e) ** 6 * np.linalg.det(COV))
    assert single.entropy(method="upper") == pytest.approx(exact)
    assert single.entropy(n_samples=20_000) == pytest.approx(exact, abs=0.05)
    b = belief()
    mc = b.entropy(n_samples=20_000, rng=np.random.default_rng(0))
    assert mc <= b.entropy(method="upper") + 0.05
    assert b.entropy() == b.entropy()  # default seed: repeatable
    with pytest.raises(UnknownNameError):
        b.entropy(method="exact")


# -- the bayes rule -------------------------------------------------------------------------


def test_bayes_update_matches_hand_kalman_update():
    b = belief()
    o = Observation("bend", np.full(6, 0.68), 0.005 * np.eye(6) + 0.001)
    post = b.update(o)
    y, R = o.mean, o.cov
    # hand-computed Kalman update of each component, H = I
    for k, (m, P) in enumerate(((LOW, COV), (HIGH, COV))):
        S = P + R
        K = P @ np.linalg.inv(S)
        np.testing.assert_allclose(post.means[k], m + K @ (y - m), atol=1e-12)
        np.testing.assert_allclose(post.covs[k], (np.eye(6) - K) @ P, atol=1e-12)
        # the component's covariance shrinks: P - P+ is positive semi-definite
        assert np.linalg.eigvalsh(P - post.covs[k]).min() > -1e-12
        assert np.trace(post.covs[k]) < np.trace(P)
    like = np.array([multivariate_normal(m, COV + R).pdf(y) for m in (LOW, HIGH)])
    np.testing.assert_allclose(post.weights, like / like.sum(), rtol=1e-9)
    assert post.weights[1] > 0.999  # weight moved to the right component


def test_bayes_posterior_is_exact():
    # p(x | y) ∝ b(x) N(y; x, R): the log ratio must be the same at every point
    b = belief(weights="counts")
    o = obs(0.45, var=0.02)
    post = b.update(o)
    x = np.random.default_rng(3).uniform(0, 1, (20, 6))
    ratio = post.log_pdf(x) - b.log_pdf(x) - multivariate_normal(o.mean, o.cov).logpdf(x)
    np.testing.assert_allclose(ratio, ratio[0], atol=1e-9)


@pytest.mark.parametrize("rule", ["bayes", "paper"])
def test_repeated_observations_concentrate(rule):
    b = belief(rule)
    o = obs(0.52, var=0.02)  # a little nearer the high category
    log_odds, traces = [0.0], [np.trace(b.cov())]
    for _ in range(6):
        b = b.update(o)
        log_odds.append(np.log(b.weights[1] / b.weights[0]))
        traces.append(np.trace(b.cov()))
    assert np.all(np.diff(log_odds) > 0)
    assert np.all(np.diff(traces) < 0)
    assert b.weights[1] > 0.95
    assert b.n_observations == 6


@pytest.mark.parametrize("rule", ["bayes", "paper"])
def test_unseen_object_is_a_combination_of_categories(rule):
    # an object between two categories (the paper's tofu): the belief mixes both
    b = belief(rule)
    post = b.update(obs(0.495, var=0.01))
    assert np.all(post.weights > 0.1)
    assert np.all(post.mean() > LOW + 0.05) and np.all(post.mean() < HIGH - 0.05)


# -- the paper rule -------------------------------------------------------------------------


def test_paper_rule_keeps_components_and_matches_formula():
    b = belief("paper", weights="counts", decay=0.9)
    o1, o2 = obs(0.4), obs(0.62)
    post = b.update(o1).update(o2)
    np.testing.assert_array_equal(post.means, b.means)
    np.testing.assert_array_equal(post.covs, b.covs)
    ll1 = b.component_log_likelihood(o1.mean)[0]
    ll2 = b.component_log_likelihood(o2.mean)[0]
    log_w = np.log([0.25, 0.75]) + 0.9 * ll1 + ll2  # older observation decayed once
    expected = np.exp(log_w - log_w.max())
    np.testing.assert_allclose(post.weights, expected / expected.sum(), rtol=1e-9)
    np.testing.assert_allclose(post.history_means, [o1.mean, o2.mean])


def test_paper_rule_newer_observations_weigh_more():
    b = belief("paper", decay=0.9)
    near_low, near_high = obs(0.45), obs(0.55)  # symmetric around the midpoint
    low_last = b.update(near_high).update(near_low)
    high_last = b.update(near_low).update(near_high)
    assert low_last.weights[0] > 0.5 > low_last.weights[1]
    assert high_last.weights[1] > 0.5 > high_last.weights[0]
    np.testing.assert_allclose(low_last.weights, high_last.weights[::-1])
    # without decay the order does not matter (and the symmetric pair cancels)
    flat = belief("paper", decay=1.0)
    a = flat.update(near_high).update(near_low)
    c = flat.update(near_low).update(near_high)
    np.testing.assert_allclose(a.weights, c.weights)
    np.testing.assert_allclose(a.weights, [0.5, 0.5])


# -- degenerate input ---------------------------------------------------------------------


@pytest.mark.parametrize("rule", ["bayes", "paper"])
def test_far_observation_underflows_linearly_but_not_in_log_space(rule):
    b = belief(rule)
    far = Observation("cut", np.full(6, 4.0), 1e-10 * np.eye(6))
    with np.errstate(under="ignore"):
        assert np.all(np.exp(b.component_log_likelihood(far.mean)) == 0.0)
    post = b.update(far)  # no warning: log space normalizes it
    assert np.all(np.isfinite(post.weights))
    assert post.weights.sum() == pytest.approx(1.0)
    assert post.weights[1] == pytest.approx(1.0)  # the nearer category wins
    assert post.n_observations == 1


@pytest.mark.parametrize("rule", ["bayes", "paper"])
def test_unnormalizable_update_warns_and_returns_prior(rule):
    b = belief(rule, weights="counts").update(obs(0.6))
    # finite, but so far that every squared Mahalanobis distance overflows to inf
    hopeless = Observation("cut", np.full(6, 1e200), 1e-8 * np.eye(6))
    with pytest.warns(RuntimeWarning, match="degenerated"):
        back = b.update(hopeless)
    np.testing.assert_allclose(back.weights, [0.25, 0.75])
    np.testing.assert_array_equal(back.means, b.prior_means)
    np.testing.assert_array_equal(back.covs, b.prior_covs)
    assert back.n_observations == 0
    assert np.all(np.isfinite(back.weights))


@pytest.mark.parametrize(
    "bad, match",
    [
        (SimpleNamespace(mean=np.full(6, np.nan), cov=np.eye(6)), r"obs\.mean contains NaN"),
        (SimpleNamespace(mean=np.full(6, 0.5), cov=np.full((6, 6), np.inf)), r"obs\.cov"),
        (SimpleNamespace(mean=np.zeros(5), cov=np.eye(6)), r"obs\.mean must have shape \(6,\)"),
        (SimpleNamespace(mean=np.zeros(6), cov=np.eye(5)), r"obs\.cov must have shape"),
        (SimpleNamespace(mean=np.zeros(6), cov=-np.eye(6)), "positive definite"),
        (SimpleNamespace(mean=np.zeros(6), cov=np.triu(np.ones((6, 6)))), "symmetric"),
        (np.zeros(6), r"\.mean"),
    ],
)
def test_malformed_observation_rejected(bad, match):
    with pytest.raises(InvalidInputError, match=match):
        belief().update(bad)


def test_duck_typed_observation_accepted():
    post = belief().update(SimpleNamespace(mean=[0.7] * 6, cov=(0.01 * np.eye(6)).tolist()))
    assert post.weights[1] > 0.99


def test_prior_after_updates():
    b = belief("bayes", weights="counts")
    post = b.update(obs(0.3)).update(obs(0.35))
    p = post.prior()
    np.testing.assert_array_equal(p.weights, b.weights)
    np.testing.assert_array_equal(p.means, b.means)
    np.testing.assert_array_equal(p.covs, b.covs)
    assert p.rule == "bayes" and p.n_observations == 0
    assert "n_observations=2" in repr(post)


def test_pickle_round_trip_stays_immutable():
    post = belief("paper").update(obs(0.6))
    back = pickle.loads(pickle.dumps(post))
    np.testing.assert_array_equal(back.weights, post.weights)
    assert not back.weights.flags.writeable and not back.history_means.flags.writeable
    np.testing.assert_allclose(back.update(obs(0.4)).weights, post.update(obs(0.4)).weights)
    cats = pickle.loads(pickle.dumps(two_cats()))
    assert not cats.means.flags.writeable


def test_the_stacked_kalman_update_is_filterpys_bit_for_bit():
    # the belief runs filterpy's steps on the stack of components at once; one filterpy call
    # per component must give the same bits (the published figures were made with those)
    from filterpy.kalman import update

    from beliefplan.belief.gaussians import _kalman_updates

    rng = np.random.default_rng(7)
    for _ in range(200):
        k, d = int(rng.integers(1, 40)), int(rng.integers(1, 8))
        a = rng.normal(size=(k, d, d))
        covs = a @ np.swapaxes(a, 1, 2) + 0.01 * np.eye(d)
        means, y = rng.normal(size=(k, d)), rng.normal(size=d)
        b = rng.normal(size=(d, d))
        r = b @ b.T + 0.1 * np.eye(d)
        got_m, got_c = _kalman_updates(means, covs, y, r)
        for j in range(k):
            m, c = update(means[j], covs[j], y, r, np.eye(d))
            assert np.array_equal(m, got_m[j]) and np.array_equal(c, got_c[j])
