"""The calibrated covariance: recovering a known error model and its coverage."""

import numpy as np
import pytest
from scipy.stats import chi2

from beliefplan.errors import InvalidInputError
from beliefplan.perception.uncertainty import (
    MIN_VARIANCE,
    category_labels,
    coverage_shares,
    fit_distance_scale,
    mahalanobis_sq,
    nearest_distance,
)


def _errors(n, c0, c1, seed):
    rng = np.random.default_rng(seed)
    delta = rng.uniform(0.0, 0.4, size=n)
    sd = np.sqrt(c0 + c1 * delta**2)
    return rng.normal(size=(n, 6)) * sd[:, None], delta


def test_recovers_a_known_error_model():
    r, delta = _errors(20000, 2e-3, 0.3, seed=1)
    c0, c1 = fit_distance_scale(r, delta)
    # two quantiles of 20000 draws pin both numbers to a few per cent
    assert c0 == pytest.approx(2e-3, rel=0.15)
    assert c1 == pytest.approx(0.3, rel=0.1)
    # and fresh draws of the same model fall inside at the nominal rates
    r2, d2 = _errors(20000, 2e-3, 0.3, seed=2)
    var = c0 + c1 * d2**2
    shares = coverage_shares((r2**2).sum(1) / var, 6)
    assert shares["0.5"] == pytest.approx(0.5, abs=0.02)
    assert shares["0.9"] == pytest.approx(0.9, abs=0.01)


def test_heavy_tails_get_a_distance_term_a_single_scale_cannot_match():
    # errors equal to the distance (an estimate right next to a label it belongs to) plus
    # a minority of confusions: one scale matches one level, the two-term model both
    rng = np.random.default_rng(3)
    n = 4000
    delta = rng.uniform(0.0, 0.3, size=n)
    direction = rng.normal(size=(n, 6))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    r = direction * delta[:, None] + 0.01 * rng.normal(size=(n, 6))
    confused = rng.uniform(size=n) < 0.08  # the real data: 82-96 % nearest-label accuracy
    r[confused] += rng.normal(0.0, 0.15, size=(confused.sum(), 6))
    c0, c1 = fit_distance_scale(r, delta)
    d2 = (r**2).sum(1) / (c0 + c1 * delta**2)
    shares = coverage_shares(d2, 6)
    assert shares["0.5"] == pytest.approx(0.5, abs=0.02)
    assert shares["0.9"] == pytest.approx(0.9, abs=0.02)
    scale = np.median((r**2).sum(1)) / chi2.ppf(0.5, 6)  # one scale matched at 50 %
    assert coverage_shares((r**2).sum(1) / scale, 6)["0.9"] < 0.8  # measured 0.72



def test_a_tail_no_distance_explains_gets_its_upper_level():
    # continuous labels: every estimate lies next to some training label (delta near zero),
    # and 40 % of the estimates are exact (a label at a bound, the estimate clipped to it).
    # No c0 / c1 matches both levels; the median alone would put 64 % inside the 90 %
    # ellipsoid, so the upper level is matched and the lower holds more than half
    rng = np.random.default_rng(5)
    n = 4000
    delta = rng.uniform(0.0, 0.01, size=n)
    r = np.where(rng.uniform(size=n) < 0.4, 0.0, rng.normal(0.0, 0.1, size=n))[:, None]
    c0, c1 = fit_distance_scale(r, delta)
    shares = coverage_shares((r**2).sum(1) / (c0 + c1 * delta**2), 1)
    assert shares["0.9"] == pytest.approx(0.9, abs=0.005)
    assert shares["0.5"] == pytest.approx(0.656, abs=0.01)  # measured .656
    scale = np.median((r**2).sum(1)) / chi2.ppf(0.5, 1)
    assert coverage_shares((r**2).sum(1) / scale, 1)["0.9"] < 0.7  # measured .639

def test_floor_and_degenerate_inputs():
    c0, c1 = fit_distance_scale(np.zeros((10, 6)), np.zeros(10))
    assert (c0, c1) == (MIN_VARIANCE, 0.0)
    r, delta = _errors(500, 1e-8, 0.2, seed=4)
    c0, _ = fit_distance_scale(r, delta)
    assert c0 >= MIN_VARIANCE
    with pytest.raises(InvalidInputError, match="shape"):
        fit_distance_scale(np.zeros((5, 6)), np.zeros(4))
    with pytest.raises(InvalidInputError, match="NaN"):
        fit_distance_scale(np.full((5, 6), np.nan), np.zeros(5))
    with pytest.raises(InvalidInputError, match="no observations"):
        coverage_shares([], 6)


def test_distances():
    protos = np.array([[0.0, 0.0], [1.0, 1.0]])
    np.testing.assert_allclose(nearest_distance([[0.1, 0.0], [0.9, 1.0]], protos), [0.1, 0.1])
    covs = np.stack([np.eye(2), 4 * np.eye(2)])
    np.testing.assert_allclose(mahalanobis_sq([[1.0, 0.0], [2.0, 0.0]], np.zeros((2, 2)), covs),
                               [1.0, 1.0])


def test_a_category_is_a_label_two_objects_share():
    # two objects hold 0, two hold 1; a mix of one object, probed twice, is no category
    y = np.array([[0.0], [0.0], [1.0], [1.0], [0.3], [0.3], [0.7]])
    groups = np.array([0, 1, 2, 3, 4, 4, 5])
    np.testing.assert_array_equal(category_labels(y, groups), [[0.0], [1.0]])
    # continuous labels, none shared: every distinct label
    np.testing.assert_array_equal(category_labels(y[4:], groups[4:]), [[0.3], [0.7]])
    # the imu lab: pure shakes (0) and twists (1) are categories, the mixes are not
    from beliefplan.data.labs import make_lab

    lab = make_lab("imu", 24, seed=0)
    np.testing.assert_array_equal(category_labels(lab.y, lab.groups), [[0.0], [1.0]])
    squeeze = make_lab("squeeze", 12, seed=0)
    assert len(category_labels(squeeze.y, squeeze.groups)) == 12
    # continuous labels rounded to 0.1: their few ties are no categories
    rounded = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2])[:, None]
    np.testing.assert_array_equal(category_labels(rounded, np.arange(13)), np.unique(
        rounded, axis=0))
    # objects named by strings
    named = np.array(["a", "b", "c", "d", "e", "e", "f"])
    np.testing.assert_array_equal(category_labels(y, named), [[0.0], [1.0]])
    with pytest.raises(InvalidInputError, match="groups of shape"):
        category_labels(y[:, 0], groups)
    with pytest.raises(InvalidInputError, match=r"\(7, 1\) and \(5,\)"):
        category_labels(y, groups[:5])


class _NoisyOracle:
    """A sequential perceiver whose error after k probes is N(0, s^2 / k I), as it says."""

    sequential = True

    def __init__(self, labels, sd, seed, honest=True):
        self.labels, self.sd, self.honest = labels, sd, honest
        self.rng = np.random.default_rng(seed)

    def observe(self, recording, context=None):
        from beliefplan.perception.base import Observation

        k = 1 if context is None else context.state + 1
        var = self.sd**2 / k
        mean = self.labels[recording] + self.rng.normal(0.0, np.sqrt(var), size=6)
        told = var if self.honest else var / 4  # a liar claims half the error
        return Observation("pierce", mean, told * np.eye(6), state=k)


def test_sequence_coverage_of_an_honest_and_an_overconfident_perceiver():
    from beliefplan.perception.evaluate import sequence_coverage

    rng = np.random.default_rng(5)
    labels = rng.uniform(size=(800, 6))
    index = np.arange(800).reshape(200, 4)  # recordings are plain indices here
    mask = np.ones((200, 4), dtype=bool)
    mask[:50, 3] = False  # a quarter of the sequences stop after three probes
    honest = sequence_coverage(_NoisyOracle(labels, 0.1, 0), list(range(800)), labels,
                               index, mask)
    assert [row["n"] for row in honest] == [200, 200, 200, 150]
    # 150-200 draws: a standard error of at most 0.04 at 0.5 and 0.025 at 0.9; measured
    # .475-.53 and .89-.933 on these seeded draws
    for row in honest:
        assert row["0.5"] == pytest.approx(0.5, abs=0.05)
        assert row["0.9"] == pytest.approx(0.9, abs=0.04)
    liar = sequence_coverage(_NoisyOracle(labels, 0.1, 0, honest=False), list(range(800)),
                             labels, index, mask)
    # told a quarter of the variance, the 90 % ellipsoid holds P(chi2_6 <= 10.64 / 4)
    assert liar[0]["0.9"] == pytest.approx(chi2.cdf(chi2.ppf(0.9, 6) / 4, 6), abs=0.07)
