"""Scenario: kitchen probes -> nu-SVR -> haptic categories -> a belief that learns the object."""

import numpy as np
import pytest

from beliefplan.belief import MixtureBelief, discover_categories
from beliefplan.perception import SVRPerceiver
from beliefplan.sim import Kitchen
from beliefplan.sim.food.catalog import get_category

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def fitted(small_dataset):
    train, _ = small_dataset
    model = SVRPerceiver(kernel="linear", feature_sets="C+D", nu_grid=(0.5,),
                             C_grid=(0.01, 0.1)).fit(
        train.recordings, train.y, train.groups)
    cats = discover_categories(model.oof_, concentration=1.0, random_state=0)
    return model, cats


@pytest.mark.parametrize("rule", ["bayes", "paper"])
def test_probes_move_the_belief_towards_the_object(fitted, small_dataset, rule):
    model, cats = fitted
    _, test = small_dataset
    prior = MixtureBelief.from_categories(cats, rule=rule)
    before, after = [], []
    for g in np.unique(test.groups):
        rows = np.flatnonzero(test.groups == g)
        belief = prior
        for i in rows:
            belief = belief.update(model.observe(test.recordings[i]))
        label = test.y[rows[0]]
        before.append(np.linalg.norm(prior.mean() - label))
        after.append(np.linalg.norm(belief.mean() - label))
        assert np.isclose(belief.weights.sum(), 1.0) and np.all(np.isfinite(belief.weights))
    assert np.mean(after) < 0.6 * np.mean(before)


def test_unseen_tofu_ends_as_a_mixture_of_what_it_resembles(fitted):
    model, cats = fitted
    tofu = get_category("tofu").label
    with Kitchen(seed=3) as kitchen:
        obj = kitchen.sample_object("tofu", rng=np.random.default_rng(9))
        belief = MixtureBelief.from_categories(cats, rule="bayes")
        prior_error = np.linalg.norm(belief.mean() - tofu)
        for action in ("split", "bend"):
            rec = kitchen.probe(obj, action, rng=np.random.default_rng(10))
            belief = belief.update(model.observe(rec))
    assert np.linalg.norm(belief.mean() - tofu) < prior_error
    # no tofu category exists: the belief spreads over several of the trained ones
    assert np.sum(belief.weights > 0.05) >= 2
