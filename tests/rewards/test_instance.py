"""Outcome models read at the instance (``learn_table(instance=True)``)."""

import pickle

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError
from beliefplan.rewards import RewardTable
from beliefplan.rewards.instance import InstanceOutcomes
from beliefplan.rewards.learned import learn_table

ACTIONS = ("cut_a", "cut_b", "flip_a")
SUBGOALS = ("cut", "cut", "flip")


def _ripeness(n=20, seed=0):
    """Two categories; within each, cut_a works only on the instances of low hardness."""
    rng = np.random.default_rng(seed)
    protos = np.array([[0.3] * 6, [0.7] * 6])
    X = np.concatenate([p + 0.08 * rng.standard_normal((n, 6)) for p in protos])
    X = np.clip(X, 0, 1)
    cat = np.repeat(np.arange(2), n)
    soft = X[:, 0] < np.where(cat == 0, 0.3, 0.7)  # the softer half of each category
    success = np.stack([soft, ~soft, np.ones(len(X), bool)], axis=1)
    return protos, X, success


def test_instance_table_reads_the_outcome_at_the_sample():
    protos, X, success = _ripeness()
    t = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a", "b"),
                    instance=True)
    plain = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a", "b"))
    # at the prototypes the two tables agree (the same models, the same fits)
    assert np.allclose(t.rewards, plain.rewards, atol=1e-4)
    # inside one category the interpolated table cannot tell a soft instance from a hard
    # one; the instance table can
    soft, hard = np.array([0.18, *[0.3] * 5]), np.array([0.42, *[0.3] * 5])
    j = t.action_index("cut_a")
    assert abs(plain.reward("cut_a", soft) - plain.reward("cut_a", hard)) < 0.3
    assert t.reward("cut_a", soft) > 0.5 and t.reward("cut_a", hard) < -0.5
    both = t.rewards_all(np.stack([soft, hard]))
    assert both.shape == (2, 4) and np.allclose(both[:, j], [t.reward("cut_a", soft),
                                                              t.reward("cut_a", hard)])
    # info actions stay interpolated from the prototypes
    i = t.action_index("pierce")
    assert np.allclose(both[:, i], plain.rewards_all(np.stack([soft, hard]))[:, i])
    # one class only (flip_a always worked): Laplace's rate everywhere
    assert np.allclose(both[:, t.action_index("flip_a")], 2 * (41 / 42) - 1)


def test_instance_table_round_trips_and_pickles(tmp_path):
    protos, X, success = _ripeness()
    t = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a", "b"),
                    instance=True)
    y = np.random.default_rng(1).uniform(0, 1, (50, 6))
    again = RewardTable.load(t.save(tmp_path / "t.json"))
    # the kernel is fixed on reload: the same probabilities, bit for bit
    assert np.array_equal(again.rewards_all(y), t.rewards_all(y))
    assert np.array_equal(pickle.loads(pickle.dumps(t)).rewards_all(y), t.rewards_all(y))
    # the copies the runner makes keep the models
    assert t.without_categories(["b"]).outcomes is t.outcomes
    assert t.with_rewards("pierce", [0.1, 0.2]).outcomes is t.outcomes


def test_instance_outcomes_refuse_bad_input(tmp_path):
    protos, X, success = _ripeness()
    t = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a", "b"),
                    instance=True)
    data = t.to_dict()
    data["instance_outcomes"]["success"]["cut_a"] = [True, False]
    path = tmp_path / "bad.json"
    RewardTable.from_dict(t.to_dict())  # the good one loads
    with pytest.raises(InvalidInputError, match=r"instance_outcomes\.success\.cut_a.*40 "
                                                r"booleans"):
        RewardTable.from_dict(data, source=str(path))
    data = t.to_dict()
    del data["instance_outcomes"]["kernels"]["cut_b"]
    with pytest.raises(InvalidInputError, match="missing the fitted kernel of cut_b"):
        RewardTable.from_dict(data)
    data = t.to_dict()
    data["instance_outcomes"]["success"]["lift"] = data["instance_outcomes"]["success"][
        "flip_a"]
    with pytest.raises(InvalidInputError, match="'lift', which is not one of its task"):
        RewardTable.from_dict(data)
    with pytest.raises(InvalidInputError, match="finite"):
        InstanceOutcomes(np.full((3, 6), np.nan), {"cut_a": np.ones(3, bool)})
