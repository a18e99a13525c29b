"""Beliefs, observations and haptic categories in property spaces of any dimension d >= 1."""

import pickle
import warnings

import numpy as np
import pytest
from scipy.stats import multivariate_normal, norm

from beliefplan.belief import HapticCategories, MixtureBelief, discover_categories
from beliefplan.errors import InvalidInputError
from beliefplan.perception.base import Observation
from beliefplan.properties import PropertySpace

FORCE = PropertySpace(["break_force"], low=0.0, high=40.0, units=["N"])


@pytest.fixture(autouse=True)
def _no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        yield


def belief_1d(rule="bayes"):
    """Two 1-D components in newtons: N(8, 2^2) and N(30, 3^2), weights 0.3 / 0.7."""
    return MixtureBelief(weights=[0.3, 0.7], means=[[8.0], [30.0]],
                         covs=[[[4.0]], [[9.0]]], rule=rule)


def belief_3d():
    rng = np.random.default_rng(3)
    means = np.array([[0.2, 5.0, -1.0], [0.8, 2.0, 1.0]])
    a = rng.standard_normal((2, 3, 3))
    covs = np.einsum("kij,klj->kil", a, a) * 0.05 + 0.01 * np.eye(3)
    return MixtureBelief(weights=[0.4, 0.6], means=means, covs=covs)


# -- Observation -------------------------------------------------------------------------------


def test_observation_takes_its_dimension_from_the_mean():
    o1 = Observation("pierce", [20.0], [[4.0]])
    assert o1.mean.shape == (1,) and o1.cov.shape == (1, 1)
    o3 = Observation("pierce", np.zeros(3), np.eye(3))
    assert o3.mean.shape == (3,)
    with pytest.raises(InvalidInputError, match=r"cov must have shape \(3, 3\).*\(2, 2\)"):
        Observation("pierce", np.zeros(3), np.eye(2))
    with pytest.raises(InvalidInputError, match=r"mean must have shape \(d,\)"):
        Observation("pierce", np.zeros(0), np.zeros((0, 0)))
    with pytest.raises(InvalidInputError, match=r"mean must have shape \(d,\)"):
        Observation("pierce", np.zeros((2, 2)), np.eye(2))
    with pytest.raises(InvalidInputError, match="positive definite"):
        Observation("pierce", [1.0], [[0.0]])


# -- the 1-D update against closed forms ----------------------------------------------------


def test_1d_bayes_update_is_the_gaussian_product():
    b = belief_1d()
    y, r = 12.0, 5.0
    post = b.update(Observation("pierce", [y], [[r]]))
    m = np.array([8.0, 30.0])
    s2 = np.array([4.0, 9.0])
    # per component: the product of two Gaussians, N(m, s2) N(y; ., r)
    np.testing.assert_allclose(post.means[:, 0], (m * r + y * s2) / (s2 + r), rtol=1e-12)
    np.testing.assert_allclose(post.covs[:, 0, 0], s2 * r / (s2 + r), rtol=1e-12)
    # weights: w_k N(y; m_k, s2_k + r), normalized
    lik = np.array([0.3, 0.7]) * norm.pdf(y, m, np.sqrt(s2 + r))
    np.testing.assert_allclose(post.weights, lik / lik.sum(), rtol=1e-10)
    assert post.dim == 1 and post.n_observations == 1
    assert post.history_means.shape == (1, 1) and post.history_covs.shape == (1, 1, 1)
    assert post.prior().history_means.shape == (0, 1)


def test_1d_paper_update_weights_the_fixed_categories():
    b = belief_1d(rule="paper")
    y1, y2 = 25.0, 10.0
    post = b.update(Observation("pierce", [y1], [[1.0]])).update(
        Observation("pierce", [y2], [[1.0]]))
    m, sd = np.array([8.0, 30.0]), np.array([2.0, 3.0])
    # log w = log pi + log N(y2) + 0.9 log N(y1): the older observation decays
    log_w = np.log([0.3, 0.7]) + norm.logpdf(y2, m, sd) + 0.9 * norm.logpdf(y1, m, sd)
    w = np.exp(log_w - log_w.max())
    np.testing.assert_allclose(post.weights, w / w.sum(), rtol=1e-10)
    np.testing.assert_array_equal(post.means, b.means)


def test_1d_densities_moments_and_entropy():
    b = belief_1d()
    y = np.array([[0.0], [10.0], [31.5]])
    expected = np.log(0.3 * norm.pdf(y[:, 0], 8, 2) + 0.7 * norm.pdf(y[:, 0], 30, 3))
    np.testing.assert_allclose(b.log_pdf(y), expected, rtol=1e-12)
    assert b.component_log_likelihood([10.0]).shape == (1, 2)  # (d,) is one point
    np.testing.assert_allclose(b.mean(), [0.3 * 8 + 0.7 * 30])
    single = MixtureBelief(weights=[1.0], means=[[3.0]], covs=[[[2.0]]])
    h = 0.5 * np.log(2 * np.pi * np.e * 2.0)
    assert single.entropy(method="upper") == pytest.approx(h, rel=1e-12)
    assert single.entropy(n_samples=20000, rng=1) == pytest.approx(h, abs=0.03)


# -- 3-D ------------------------------------------------------------------------------------------


def test_3d_sample_mean_and_cov_match_the_moments():
    b = belief_3d()
    y = b.sample(200_000, np.random.default_rng(0))
    assert y.shape == (200_000, 3)
    np.testing.assert_allclose(y.mean(axis=0), b.mean(), atol=0.01)
    np.testing.assert_allclose(np.cov(y.T), b.cov(), atol=0.02)
    # the mixture moments themselves, by hand
    mu = b.weights @ b.means
    between = sum(w * np.outer(m - mu, m - mu) for w, m in zip(b.weights, b.means,
                                                                strict=True))
    np.testing.assert_allclose(b.cov(), np.einsum("k,kij->ij", b.weights, b.covs) + between)


def test_3d_log_pdf_matches_scipy_and_update_is_kalman():
    b = belief_3d()
    pts = np.random.default_rng(1).normal(size=(4, 3))
    ref = np.log(sum(w * multivariate_normal(m, c).pdf(pts)
                     for w, m, c in zip(b.weights, b.means, b.covs, strict=True)))
    np.testing.assert_allclose(b.log_pdf(pts), ref, rtol=1e-10)
    y, r = np.array([0.5, 3.0, 0.0]), np.diag([0.1, 0.2, 0.3])
    post = b.update(Observation("bend", y, r))
    for k in range(2):
        s, p = b.covs[k], np.linalg.inv(b.covs[k] + r)
        np.testing.assert_allclose(post.means[k], b.means[k] + s @ p @ (y - b.means[k]),
                                   rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(post.covs[k], s - s @ p @ s, rtol=1e-9, atol=1e-12)
    lik = b.weights * np.array([multivariate_normal(m, c + r).pdf(y)
                                for m, c in zip(b.means, b.covs, strict=True)])
    np.testing.assert_allclose(post.weights, lik / lik.sum(), rtol=1e-9)
    again = pickle.loads(pickle.dumps(post))
    assert again.dim == 3 and not again.means.flags.writeable


def test_sample_clips_to_a_space_of_its_own():
    b = MixtureBelief(weights=[1.0], means=[[38.0]], covs=[[[25.0]]])
    y = b.sample(2000, np.random.default_rng(0), clip=FORCE)
    assert y.min() >= 0.0 and y.max() == 40.0 and y.min() < 38.0
    assert b.sample(50, np.random.default_rng(0), clip=True).max() == 1.0  # [0, 1] as ever
    with pytest.raises(InvalidInputError, match=r"d = 2 .*d = 1"):
        b.sample(5, 0, clip=PropertySpace(["a", "b"]))


# -- dimension mismatches name both dimensions ---------------------------------------------------


def test_observation_of_another_dimension_is_refused():
    b = belief_3d()
    with pytest.raises(InvalidInputError, match=r"shape \(3,\).*d = 2 .*d = 3"):
        b.update(Observation("pierce", np.zeros(2), np.eye(2)))
    with pytest.raises(InvalidInputError, match=r"shape \(1,\).*d = 6 .*d = 1"):
        belief_1d().update(Observation("pierce", np.zeros(6), np.eye(6)))


def test_components_of_mixed_dimensions_are_refused():
    with pytest.raises(InvalidInputError, match=r"prior_means have d = 2 .*d = 3"):
        MixtureBelief(weights=[1.0], means=np.zeros((1, 3)), covs=np.eye(3)[None],
                      prior_means=np.zeros((1, 2)), prior_covs=np.eye(2)[None])
    with pytest.raises(InvalidInputError, match=r"covs must have shape \(1, 3, 3\)"):
        MixtureBelief(weights=[1.0], means=np.zeros((1, 3)), covs=np.eye(2)[None])
    with pytest.raises(InvalidInputError, match=r"history_means must have shape \(m, 3\)"):
        MixtureBelief(weights=[1.0], means=np.zeros((1, 3)), covs=np.eye(3)[None],
                      history_means=np.zeros((1, 6)), history_covs=np.eye(6)[None])
    with pytest.raises(InvalidInputError, match=r"shape \(3,\) or \(n, 3\)"):
        belief_3d().log_pdf(np.zeros((2, 6)))


# -- haptic categories ---------------------------------------------------------------------------


def test_categories_fit_in_the_estimates_dimension():
    rng = np.random.default_rng(0)
    # 1-D break forces: two well-separated groups, around 6 N and 31 N
    force = np.concatenate([rng.normal(6.0, 0.5, 40), rng.normal(31.0, 0.5, 40)])[:, None]
    cats = discover_categories({"pierce": force}, reg_covar=1e-3)
    assert cats.dim == 1 and cats.means.shape[1] == 1 and cats.covs.shape[1:] == (1, 1)
    centres = np.sort(cats.means[cats.counts >= 10, 0])
    np.testing.assert_allclose(centres, [6.0, 31.0], atol=0.5)
    b = MixtureBelief.from_categories(cats)
    post = b.update(Observation("pierce", [30.0], [[1.0]]))
    near = np.argmin(np.abs(post.means[:, 0] - 31.0))
    assert post.weights[near] > 0.99
    # 3-D estimates of two actions give 3-D categories
    est = {a: rng.normal(size=(30, 3)) + off for a, off in (("bend", 0.0), ("split", 5.0))}
    cats3 = discover_categories(est)
    assert cats3.dim == 3 and cats3.covs.shape[1:] == (3, 3)
    assert set(cats3.actions) == {"bend", "split"}


def test_categories_refuse_covs_of_another_dimension():
    with pytest.raises(InvalidInputError, match=r"covs must have shape \(2, 1, 1\)"):
        HapticCategories(means=[[1.0], [2.0]], covs=np.tile(np.eye(2), (2, 1, 1)),
                         counts=[1, 1], actions=["a", "a"])


@pytest.mark.parametrize("span", [0.01, 100.0])
def test_categories_in_a_space_of_its_own_do_not_depend_on_its_units(span):
    rng = np.random.default_rng(4)
    centres = np.array([[0.2, 0.3], [0.5, 0.8], [0.8, 0.2]])
    unit = np.concatenate([c + 0.03 * rng.standard_normal((40, 2)) for c in centres])
    base = discover_categories({"squeeze": unit})
    space = PropertySpace(["a", "b"], low=[0.0, -1.0], high=[span, span - 1.0], units="N")
    scaled = discover_categories({"squeeze": space.denormalize(unit)}, properties=space)
    # the same three categories, their means and spreads in the space's units (without the
    # space, reg_covar's absolute floor of 1e-3 swamps a space 0.01 wide: one category)
    assert len(scaled.means) == len(base.means) == 3
    np.testing.assert_allclose(scaled.means, space.denormalize(base.means), rtol=1e-6,
                               atol=1e-9 * span)
    np.testing.assert_allclose(scaled.covs, space.denormalize_cov(base.covs), rtol=1e-6)
    np.testing.assert_array_equal(scaled.counts, base.counts)
    if span < 1:
        assert len(discover_categories({"squeeze": space.denormalize(unit)}).means) < 3
    with pytest.raises(InvalidInputError, match="properties has d = 1"):
        discover_categories({"squeeze": unit}, properties=PropertySpace(["a"]))
