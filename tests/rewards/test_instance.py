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


def _wide(n=40, seed=0):
    """One category; a grasp (cut_a) fails on the instances wider than 8 cm, which no
    property tells apart."""
    rng = np.random.default_rng(seed)
    X = np.clip(0.5 + 0.05 * rng.standard_normal((n, 6)), 0, 1)
    width = rng.uniform(0.05, 0.11, n)
    extent = np.stack([width, 1.2 * width, 0.8 * width], axis=1)
    fits = width < 0.08
    success = np.stack([fits, np.ones(n, bool), rng.random(n) < 0.5], axis=1)
    return np.array([[0.5] * 6]), X, extent, success


def test_outcome_models_read_the_measured_extent(tmp_path):
    protos, X, extent, success = _wide()
    t = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a",),
                    instance=True, extent=extent)
    plain = learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a",),
                        instance=True)
    # the columns come from the models over the properties alone: the same table
    assert np.array_equal(t.rewards, plain.rewards) and t.reads_extent
    assert not plain.reads_extent and plain.seeing([0.06, 0.07, 0.05]) is plain
    y = np.full((5, 6), 0.5)
    with pytest.raises(InvalidInputError, match=r"read the object's measured extent.*seeing"):
        t.rewards_all(y)
    narrow, wide = t.seeing([0.06, 0.072, 0.048]), t.seeing([0.10, 0.12, 0.08])
    assert not narrow.reads_extent
    j = t.action_index("cut_a")
    # the properties cannot tell (40 % of the instances fit: the plain models give both
    # objects one reward, -0.48); the extent does, on either side of 8 cm
    blind, fits, too_wide = (tab.reward("cut_a", y[0]) for tab in (plain, narrow, wide))
    assert fits > 0.6 and too_wide < -0.6
    assert fits - blind > 1.0 and blind - too_wide > 0.3
    assert np.allclose(narrow.rewards_all(y)[:, j], narrow.reward("cut_a", y[0]))
    # the extent travels with the models: saved, loaded and pickled, bit for bit
    again = RewardTable.load(t.save(tmp_path / "t.json"))
    assert again.reads_extent
    assert np.array_equal(again.seeing([0.1, 0.12, 0.08]).rewards_all(y), wide.rewards_all(y))
    assert np.array_equal(pickle.loads(pickle.dumps(t)).seeing([0.1, 0.12, 0.08])
                          .rewards_all(y), wide.rewards_all(y))
    # a seen table pickles with its extent (as a worker process gets it)
    again = pickle.loads(pickle.dumps(wide))
    assert np.array_equal(again.seen_extent, [0.1, 0.12, 0.08])
    assert np.array_equal(again.rewards_all(y), wide.rewards_all(y))
    with pytest.raises(InvalidInputError, match="already read at one object's extent"):
        wide.seeing([0.06, 0.07, 0.05])
    for bad in ("abc", [60, 72, 48], [0.1, -0.1, 0.1], [0.1, 0.2]):  # millimetres, negative
        with pytest.raises(InvalidInputError, match=r"extent must be 3 lengths in metres"):
            t.seeing(bad)


def test_extent_models_refuse_bad_input():
    protos, X, extent, success = _wide()
    outcomes = {a: success[:, j] for j, a in enumerate(ACTIONS)}
    with pytest.raises(InvalidInputError, match=r"extent must be a finite \(n, c\) array "
                                                r"with n = 40"):
        InstanceOutcomes(X, outcomes, extent=extent[:3])
    with pytest.raises(InvalidInputError, match="pass instance=True"):
        learn_table(X, success, ACTIONS, SUBGOALS, ("pierce",), protos, ("a",),
                    extent=extent)
    models = InstanceOutcomes(X, outcomes, extent=extent)
    with pytest.raises(InvalidInputError, match=r"extent must be an \(n, c\) array"):
        InstanceOutcomes(X, outcomes, extent=[["a"] * 3] * 40)
    with pytest.raises(InvalidInputError, match="fitted without an extent"):
        InstanceOutcomes(X, outcomes).seeing([0.1, 0.1, 0.1])
    data = models.to_dict()
    data["extent"] = data["extent"][:5]
    with pytest.raises(InvalidInputError, match=r"instance_outcomes\.extent: expected 40"):
        InstanceOutcomes.from_dict(data)
    data = models.to_dict()
    del data["extent"]  # the kernels then have three length scales too many
    with pytest.raises(InvalidInputError, match=r"kernels\.cut_a.*\[6 numbers\]"):
        InstanceOutcomes.from_dict(data)
