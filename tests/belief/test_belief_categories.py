"""Haptic-category discovery with the variational Dirichlet-process mixture."""

import dataclasses

import numpy as np
import pytest

from beliefplan.belief import HapticCategories, discover_categories
from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError

CENTRES = np.array(
    [
        [0.2, 0.2, 0.2, 0.2, 0.2, 0.2],
        [0.8, 0.8, 0.8, 0.8, 0.8, 0.8],
        [0.2, 0.8, 0.2, 0.8, 0.2, 0.8],
    ]
)
SPREAD = 0.03


def blobs(n_per=40, seed=0, centres=CENTRES):
    rng = np.random.default_rng(seed)
    return np.concatenate([c + SPREAD * rng.standard_normal((n_per, 6)) for c in centres])


@pytest.fixture(scope="module")
def cats():
    return discover_categories({"pierce": blobs(40, 0), "bend": blobs(30, 1)})


def test_three_blobs_give_three_categories_per_action(cats):
    assert cats.n_components == 6 == len(cats)
    for action, n in (("bend", 90), ("pierce", 120)):
        sel = cats.actions == action
        assert sel.sum() == 3
        assert cats.counts[sel].sum() == n  # every sample assigned to a kept category
        # each centre is recovered by exactly one category of this action
        d = np.linalg.norm(cats.means[sel][:, None] - CENTRES[None], axis=2)
        assert sorted(d.argmin(axis=1)) == [0, 1, 2]
        # sampling error plus the variational mean prior's slight shrinkage to the data mean
        assert d.min(axis=1).max() < 0.06
        np.testing.assert_array_equal(np.sort(cats.counts[sel]), [n // 3] * 3)


def test_covariances_are_spd_and_near_the_blob_spread(cats):
    vals = np.linalg.eigvalsh(cats.covs)
    assert np.all(vals >= 1e-3 - 1e-12)  # the reg_covar floor
    np.testing.assert_allclose(cats.covs, np.swapaxes(cats.covs, 1, 2))
    np.linalg.cholesky(cats.covs)
    # variances of the order of SPREAD**2 (plus the floor), not of the whole cloud
    diag = np.diagonal(cats.covs, axis1=1, axis2=2)
    assert np.all(diag < 0.01)


def test_actions_are_tagged_and_sorted(cats):
    assert cats.actions.dtype.kind == "U"
    assert list(cats.actions) == ["bend"] * 3 + ["pierce"] * 3


def test_prior_weights(cats):
    np.testing.assert_allclose(cats.prior_weights(), np.full(6, 1 / 6))
    np.testing.assert_allclose(cats.prior_weights("uniform"), np.full(6, 1 / 6))
    w = cats.prior_weights("counts")
    np.testing.assert_allclose(w, cats.counts / cats.counts.sum())
    assert w.sum() == pytest.approx(1.0)
    with pytest.raises(UnknownNameError, match="uniform"):
        cats.prior_weights("bogus")


def test_arrays_read_only_and_frozen(cats):
    for arr in (cats.means, cats.covs, cats.counts, cats.actions):
        assert not arr.flags.writeable
    with pytest.raises(ValueError):
        cats.means[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        cats.means = np.zeros((1, 6))


def test_deterministic_and_order_independent():
    a, b = blobs(20, 3), blobs(25, 4)
    c1 = discover_categories({"x": a, "y": b}, random_state=5)
    c2 = discover_categories({"y": b, "x": a}, random_state=5)
    np.testing.assert_array_equal(c1.means, c2.means)
    np.testing.assert_array_equal(c1.covs, c2.covs)
    np.testing.assert_array_equal(c1.actions, c2.actions)


def test_generator_random_state_and_tiny_inputs():
    cats = discover_categories({"cut": blobs(1, 0)[:2]}, random_state=np.random.default_rng(0))
    assert cats.n_components == 1
    assert cats.counts.sum() == 2


def test_degenerate_data_is_regularized():
    # all samples identical: the empirical covariance is zero
    y = np.full((10, 6), 0.5)
    cats = discover_categories({"bend": y}, reg_covar=1e-3)
    assert np.all(np.linalg.eigvalsh(cats.covs) >= 1e-3 - 1e-12)
    np.testing.assert_allclose(cats.means, 0.5, atol=1e-9)


def test_higher_concentration_never_fewer_components():
    y = blobs(15, 2)
    low = discover_categories({"a": y}, concentration=0.01)
    high = discover_categories({"a": y}, concentration=10.0)
    assert low.n_components >= 1
    assert high.n_components >= low.n_components


@pytest.mark.parametrize(
    "estimates, match",
    [
        ({}, "empty"),
        ([np.zeros((3, 6))], "mapping"),
        # any d >= 1 fits, but every action's estimates must share one d
        ({"a": np.zeros((3, 6)), "b": np.zeros((3, 5))},
         r"estimates\['b'\] has d = 5.*estimates\['a'\] has d = 6"),
        ({"a": np.zeros((3, 5, 2))}, r"shape \(n, d\).*\(3, 5, 2\)"),
        ({"a": np.zeros(6)}, "shape"),
        ({"a": np.zeros((1, 6))}, "n >= 2"),
        ({"a": np.array([[np.nan] * 6, [0.0] * 6])}, "NaN"),
        ({"": np.zeros((3, 6))}, "action names"),
    ],
)
def test_invalid_estimates(estimates, match):
    with pytest.raises(InvalidInputError, match=match):
        discover_categories(estimates)


@pytest.mark.parametrize(
    "kwargs, err",
    [
        ({"concentration": 0.0}, ParameterRangeError),
        ({"concentration": np.nan}, ParameterRangeError),
        ({"reg_covar": -1.0}, ParameterRangeError),
        ({"max_components": 0}, ParameterRangeError),
        ({"max_components": 2.5}, InvalidInputError),  # not an integer: the wrong kind
        ({"random_state": None}, InvalidInputError),
        ({"concentration": "x"}, InvalidInputError),
    ],
)
def test_invalid_parameters(kwargs, err):
    with pytest.raises(err):
        discover_categories({"a": blobs(5, 0)}, **kwargs)


def test_direct_construction_is_validated():
    good = dict(
        means=np.zeros((2, 6)), covs=np.stack([np.eye(6)] * 2), counts=[1, 2], actions=["a", "b"]
    )
    cats = HapticCategories(**good)
    assert cats.counts.dtype == np.int64
    bad_cov = np.stack([np.eye(6), -np.eye(6)])
    with pytest.raises(InvalidInputError, match=r"covs\[1\] must be positive definite"):
        HapticCategories(**{**good, "covs": bad_cov})
    with pytest.raises(InvalidInputError, match="counts"):
        HapticCategories(**{**good, "counts": [1, -1]})
    with pytest.raises(InvalidInputError, match="actions"):
        HapticCategories(**{**good, "actions": ["a"]})
    with pytest.raises(InvalidInputError, match="means"):
        HapticCategories(**{**good, "means": np.zeros((2, 5))})
    zero = HapticCategories(**{**good, "counts": [0, 0]})
    with pytest.raises(InvalidInputError, match="counts"):
        zero.prior_weights("counts")
