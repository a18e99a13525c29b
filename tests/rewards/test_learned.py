"""Reward tables learned from outcomes: the outcome model and the info rule."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError
from beliefplan.rewards import RewardTable
from beliefplan.rewards.learned import learn_table, outcome_probabilities

ACTIONS = ("cut_a", "cut_b", "flip_a")
SUBGOALS = ("cut", "cut", "flip")


def _clusters(n=12, seed=0):
    """Three categories' instances around three prototypes."""
    rng = np.random.default_rng(seed)
    protos = np.array([[0.1] * 6, [0.5] * 6, [0.9] * 6])
    X = np.concatenate([p + 0.03 * rng.standard_normal((n, 6)) for p in protos])
    cat = np.repeat(np.arange(3), n)
    return protos, X, cat


def test_outcome_model_separates_where_an_action_works():
    protos, X, cat = _clusters()
    p = outcome_probabilities(X, cat == 0, protos)
    assert p[0] > 0.8 and p[1] < 0.2 and p[2] < 0.2
    # one class only: Laplace's rule, not a classifier
    assert np.allclose(outcome_probabilities(X, np.ones(len(X), bool), protos),
                       (len(X) + 1) / (len(X) + 2))


def test_learned_table_rewards_and_info_rule():
    protos, X, cat = _clusters()
    success = np.stack([cat == 0, cat != 0, np.ones(len(X), bool)], axis=1)
    t = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a", "b", "c"),
                    margin=0.05)
    assert isinstance(t, RewardTable) and t.categories == ("a", "b", "c")
    r = {a: t.rewards[t.action_index(a)] for a in t.actions}
    # 2p - 1: the action that works on "a" only is good there and bad elsewhere
    assert r["cut_a"][0] > 0.6 and np.all(r["cut_a"][1:] < -0.6)
    assert r["cut_b"][0] < -0.6 and np.all(r["cut_b"][1:] > 0.6)
    # info: the median over subgoals of the best task reward, less the margin
    best = np.stack([np.maximum(r["cut_a"], r["cut_b"]), r["flip_a"]])
    assert np.allclose(r["pierce"], np.median(best, 0) - 0.05, atol=2e-4)  # 4 decimals
    assert t.learned_from == ("a", "b", "c")
    assert RewardTable.from_dict(t.to_dict()).learned_from == ("a", "b", "c")


def test_learned_table_refuses_bad_shapes():
    protos, X, _ = _clusters()
    with pytest.raises(InvalidInputError, match="shape"):
        learn_table(X, np.ones((len(X), 2), bool), ACTIONS, SUBGOALS, ("pierce",), protos,
                    ("a", "b", "c"))
    with pytest.raises(InvalidInputError, match="margin"):
        learn_table(X, np.ones((len(X), 3), bool), ACTIONS, SUBGOALS, ("pierce",), protos,
                    ("a", "b", "c"), margin=1.5)


def test_learned_from_must_be_a_list_of_names(tmp_path):
    data = RewardTable.load("expert").to_dict()
    data["learned_from"] = "bread"
    with pytest.raises(InvalidInputError, match="learned_from"):
        RewardTable.from_dict(data, source="x")
