"""Consensus labels from three experts' orderings (cvxpy quadratic program)."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.properties import PROPERTIES
from beliefplan.sim.food.catalog import label_matrix
from beliefplan.sim.food.consensus import _ranks, consensus_labels, expert_orderings, report


@pytest.fixture(scope="module")
def consensus():
    return consensus_labels(margin=0.02)


def test_three_experts_are_shipped_and_the_first_is_the_catalog():
    experts = expert_orderings()
    assert len(experts) == 3
    res = consensus_labels(margin=0.0)
    np.testing.assert_allclose(res.expert_labels["expert_a"], label_matrix(res.names))


def test_consensus_keeps_every_common_order_with_the_margin(consensus):
    experts = expert_orderings()
    names = consensus.names
    for j, prop in enumerate(PROPERTIES):
        ranks = [_ranks(o[prop]) for o in experts.values()]
        for a in names:
            for b in names:
                if all(r[a] < r[b] for r in ranks):
                    ia, ib = names.index(a), names.index(b)
                    assert consensus.labels[ia, j] + 0.02 <= consensus.labels[ib, j] + 1e-6


def test_consensus_lies_between_the_experts(consensus):
    mean = np.mean(list(consensus.expert_labels.values()), axis=0)
    single = label_matrix(consensus.names)
    assert consensus.distance(mean).max() <= consensus.distance(single).max() + 1e-9
    assert 0.0 < consensus.max_difference(single) < 0.2
    assert np.all((consensus.labels >= 0) & (consensus.labels <= 1))


def test_identical_experts_give_their_own_labels():
    a = expert_orderings()["expert_a"]
    res = consensus_labels({"x": a, "y": a}, margin=0.0)
    np.testing.assert_allclose(res.labels, label_matrix(res.names), atol=1e-6)


def test_an_impossible_margin_names_the_property():
    with pytest.raises(InvalidInputError, match=r"hardness.*infeasible"):
        consensus_labels(margin=0.5)
    with pytest.raises(ParameterRangeError, match="margin"):
        consensus_labels(margin=-0.1)
    with pytest.raises(InvalidInputError, match="adhesiveness"):
        consensus_labels({"x": {p: expert_orderings()["expert_a"][p] for p in PROPERTIES[:5]}})


def test_report_prints_the_distance_to_the_catalog():
    text = report()
    assert "overall RMS" in text and "hardness" in text
