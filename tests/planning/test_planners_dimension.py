"""Planners on 1-D and 3-D property spaces with units, where the right action is known."""

import numpy as np
import pytest

from beliefplan.belief import MixtureBelief
from beliefplan.errors import InvalidInputError
from beliefplan.perception import Observation
from beliefplan.planning import GreedyPlanner, MCPlanner, RandomPlanner, SVRNNPlanner
from beliefplan.planning.tree import TreePlanner
from beliefplan.properties import PropertySpace
from beliefplan.rewards import RewardTable

FORCE = PropertySpace(["break_force"], low=0.0, high=40.0, units=["N"])
SPACE3 = PropertySpace(["break_force", "stiffness", "stickiness"], low=[0.0, 0.0, 0.0],
                       high=[40.0, 1.0, 1.0], units=["N", "", ""])


@pytest.fixture(scope="module")
def table1():
    """1-D: a knife cuts soft food (5 N), a saw hard food (35 N); probing is worth 0.4."""
    return RewardTable("force", ["soft", "hard"], [[5.0], [35.0]],
                       ["pierce", "cut_knife", "cut_saw"], ["info", "task", "task"],
                       [None, "cut", "cut"], [[0.4, 0.4], [1.0, -1.0], [-0.5, 1.0]],
                       properties=FORCE)


@pytest.fixture(scope="module")
def table3():
    """3-D: A and B differ by 2 N (5 % of the force range) and 0.8 in stiffness."""
    return RewardTable("three", ["A", "B"], [[10.0, 0.1, 0.5], [12.0, 0.9, 0.5]],
                       ["bend", "lift", "scoop"], ["info", "task", "task"],
                       [None, "move", "move"], [[0.0, 0.0], [1.0, -1.0], [-1.0, 1.0]],
                       properties=SPACE3)


def belief1(weights, var=0.25):
    return MixtureBelief(weights=weights, means=[[5.0], [35.0]], covs=[[[var]], [[var]]])


def belief3(weights):
    cov = np.diag([0.25, 1e-4, 1e-4])
    return MixtureBelief(weights=weights, means=[[10.0, 0.1, 0.5], [12.0, 0.9, 0.5]],
                         covs=[cov, cov])


# A point where raw units and normalized ones disagree: 1.5 N from A, 0.5 N from B, but
# A's stiffness. Normalized, A is at distance 0.0625, B at 0.75; in raw units A is at 1.5
# and B at 0.9.
NEAR_A = [11.5, 0.15, 0.5]


def rng(seed=0):
    return np.random.default_rng(seed)


# -- greedy ----------------------------------------------------------------------------------------


def test_greedy_1d(table1):
    p = GreedyPlanner(table1, n_samples=2000)
    assert p.choose(belief1([0.0, 1.0]), "cut", rng()) == "cut_saw"
    assert p.choose(belief1([1.0, 0.0]), "cut", rng()) == "cut_knife"
    # 50/50: knife 0, saw 0.25, pierce 0.4: look first
    assert p.choose(belief1([0.5, 0.5]), "cut", rng()) == "pierce"
    assert p.choose(belief1([0.5, 0.5]), "cut", rng(), history=["pierce"]) == "cut_saw"
    values = p.explain(belief1([0.5, 0.5]), "cut", rng(), n_samples=4000)
    assert values["cut_saw"] == pytest.approx(0.25, abs=0.04)


def test_greedy_clips_to_the_table_space(table1):
    # mostly hard food near the top of the range: clipped to [0, 40] N it stays hard;
    # clipped to [0, 1] (the default space's range) it would all look soft
    b = MixtureBelief(weights=[1.0], means=[[38.0]], covs=[[[25.0]]])
    assert GreedyPlanner(table1, clip=True).choose(b, "cut", rng()) == "cut_saw"


def test_greedy_3d_measures_distances_in_normalized_units(table3):
    b = MixtureBelief(weights=[1.0], means=[NEAR_A], covs=[np.diag([0.01, 1e-4, 1e-4])])
    assert GreedyPlanner(table3).choose(b, "move", rng()) == "lift"
    assert GreedyPlanner(table3).choose(belief3([0.0, 1.0]), "move", rng()) == "scoop"


# -- SVR-NN ----------------------------------------------------------------------------------------


def test_svrnn_1d(table1):
    p = SVRNNPlanner(table1)
    assert p.threshold == pytest.approx(0.5 * 30 / 40)  # normalized: half the one distance
    assert p.choose(None, "cut", rng()) == "pierce"  # no estimate yet: probe
    hard = Observation("pierce", [33.0], [[1.0]])
    soft = Observation("pierce", [6.0], [[1.0]])
    assert p.choose(None, "cut", rng(), history=[hard]) == "cut_saw"
    assert p.choose(None, "cut", rng(), history=[hard, soft]) == "cut_knife"


def test_svrnn_3d_measures_distances_in_normalized_units(table3):
    p = SVRNNPlanner(table3)
    k, dist = p.nearest_category(NEAR_A)
    assert k == 0 and dist == pytest.approx(0.0625)
    obs = Observation("bend", NEAR_A, np.eye(3) * 0.01)
    assert p.choose(None, "move", rng(), history=[obs]) == "lift"
    # far from both (half-way in stiffness, sticky; 0.64 > threshold 0.40): probe again
    far = Observation("bend", [11.0, 0.5, 1.0], np.eye(3) * 0.01)
    assert p.choose(None, "move", rng(), history=[far]) == "bend"


# -- random ----------------------------------------------------------------------------------------


def test_random_any_dimension(table1, table3):
    assert RandomPlanner(table1, info_probability=1.0).choose(belief1([0.5, 0.5]), "cut",
                                                              rng()) == "pierce"
    picks = {RandomPlanner(table3, info_probability=0.0).choose(belief3([0.5, 0.5]), "move",
                                                                rng(s)) for s in range(20)}
    assert picks == {"lift", "scoop"}
    a = [RandomPlanner(table1).choose(None, "cut", rng(3)) for _ in range(3)]
    assert len(set(a)) == 1  # the same seed, the same choice


# -- Monte-Carlo lookahead ---------------------------------------------------------------------


def test_mc_1d_values_the_probe(table1):
    p = MCPlanner(table1, depth=1, n_samples=200)
    np.testing.assert_allclose(p.obs_covs["pierce"], [[16.0]])  # std 0.1 of the 40 N range
    assert p.choose(belief1([0.5, 0.5]), "cut", rng()) == "pierce"
    assert p.choose(belief1([0.0, 1.0]), "cut", rng()) == "cut_saw"
    assert MCPlanner(table1, depth=0, n_samples=200).choose(
        belief1([0.5, 0.5]), "cut", rng()) == "cut_saw"
    plan = p.plan(belief1([0.5, 0.5]), "cut", rng())
    # the probe tells soft from hard (30 N apart, error std 4 N): worth ~1 less its cost
    assert plan.q["pierce"] == pytest.approx(1.0 - 0.02, abs=0.02)
    assert plan.act_now == pytest.approx(0.25, abs=0.1)


def test_mc_3d(table3):
    p = MCPlanner(table3, depth=1, n_samples=200)
    np.testing.assert_allclose(p.obs_covs["bend"], np.diag([16.0, 0.01, 0.01]))
    assert p.choose(belief3([0.5, 0.5]), "move", rng()) == "bend"
    b = MixtureBelief(weights=[1.0], means=[NEAR_A], covs=[np.diag([0.01, 1e-4, 1e-4])])
    assert p.choose(b, "move", rng()) == "lift"


def test_mc_keeps_the_default_error_model():
    expert = RewardTable.load("expert")
    cov = MCPlanner(expert).obs_covs["pierce"]
    np.testing.assert_array_equal(cov, np.eye(6) * 0.1**2)


def test_tree_1d(table1):
    p = TreePlanner(table1, simulations=1500, n_samples=100)
    assert p.choose(belief1([0.0, 1.0]), "cut", rng()) == "cut_saw"
    assert p.choose(belief1([0.5, 0.5]), "cut", rng()) == "pierce"


# -- dimension mismatches --------------------------------------------------------------------------


def test_a_belief_of_another_dimension_is_refused(table1, table3):
    with pytest.raises(InvalidInputError, match=r"d = 3 .*d = 1.*break_force"):
        GreedyPlanner(table1).choose(belief3([0.5, 0.5]), "cut", rng())
    with pytest.raises(InvalidInputError, match=r"d = 1 .*d = 3"):
        MCPlanner(table3, n_samples=50).choose(belief1([0.5, 0.5]), "move", rng())
    with pytest.raises(InvalidInputError, match=r"shape \(2,\).*d = 1"):
        SVRNNPlanner(table1).choose(None, "cut", rng(),
                                    history=[Observation("pierce", [1.0, 2.0], np.eye(2))])
    with pytest.raises(InvalidInputError, match=r"1x1 .*d = 1"):
        MCPlanner(table1, obs_covs={"pierce": np.eye(2)})
