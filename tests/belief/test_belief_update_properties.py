"""Property test: any valid observation sequence leaves normalized, finite weights."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from beliefplan.belief import HapticCategories, MixtureBelief
from beliefplan.perception.base import Observation

_rng = np.random.default_rng(0)
_A = _rng.normal(size=(4, 6, 6))
CATS = HapticCategories(
    means=_rng.uniform(0.1, 0.9, (4, 6)),
    covs=0.002 * np.einsum("kij,klj->kil", _A, _A) + 1e-3 * np.eye(6),
    counts=[5, 10, 3, 7],
    actions=["pierce", "split", "bend", "cut"],
)
BELIEFS = {
    rule: MixtureBelief.from_categories(CATS, weights="counts", rule=rule)
    for rule in ("bayes", "paper")
}

unit = st.floats(-0.5, 1.5, allow_nan=False)
observations = st.builds(
    lambda mean, scales, mix, seed: _observation(mean, scales, mix, seed),
    st.lists(unit, min_size=6, max_size=6),
    st.lists(st.floats(1e-4, 1.0), min_size=6, max_size=6),
    st.floats(0.0, 1.0),
    st.integers(0, 2**16),
)


def _observation(mean, scales, mix, seed):
    # a random SPD covariance: diagonal spread plus a random correlated part
    b = np.random.default_rng(seed).normal(size=(6, 6))
    cov = np.diag(np.square(scales)) + mix * 0.01 * (b @ b.T)
    return Observation("pierce", np.array(mean), cov)


@settings(max_examples=60, deadline=None, derandomize=True)
@given(rule=st.sampled_from(["bayes", "paper"]), seq=st.lists(observations, min_size=1, max_size=4))
def test_updated_weights_are_a_distribution(rule, seq):
    b = BELIEFS[rule]
    for o in seq:
        b = b.update(o)
        assert np.all(np.isfinite(b.weights))
        assert np.all(b.weights >= 0)
        assert abs(b.weights.sum() - 1.0) < 1e-9
        assert np.all(np.isfinite(b.means)) and np.all(np.isfinite(b.covs))
        np.linalg.cholesky(b.covs)  # components stay SPD
    assert b.n_observations == len(seq)
