"""The tree search as a food planner: the same decisions as the lookahead where they are
clear-cut, deterministic in its generator, bounded by the step limit, made by the registry."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.planning import GreedyPlanner, Planner, make
from beliefplan.planning.tree import TreePlanner


def _point(table, category, belief_over):
    w = np.full(len(table.categories), 1e-9)
    w[table.category_index(category)] = 1.0
    return belief_over(table, w / w.sum(), 1e-5)


def test_made_by_the_registry_as_a_planner(expert):
    planner = make("pouct", expert, simulations=300)
    assert isinstance(planner, Planner) and isinstance(planner, TreePlanner)
    assert planner.simulations == 300 and planner.max_info_uses == 1


def test_acts_on_a_point_belief_with_the_categorys_best_action(cost_only, belief_over):
    tree = TreePlanner(cost_only, simulations=600, n_samples=100, n_obs=4, max_steps=3)
    greedy = GreedyPlanner(cost_only, n_samples=100)
    for category, subgoal, best in [("cucumber", "cut", "cut_knife_fork"),
                                    ("bread", "flip", "flip_spatula"),
                                    ("tomato", "split", "split_forks")]:
        point = _point(cost_only, category, belief_over)
        assert greedy.choose(point, subgoal, np.random.default_rng(0)) == best  # clear-cut
        assert tree.choose(point, subgoal, np.random.default_rng(0)) == best


def test_probes_where_the_belief_is_torn_and_probing_is_only_a_cost(cost_only, belief_over):
    # greedy never probes on a table whose probes only cost; the search values what a
    # probe changes in the decision, as mc does
    k = len(cost_only.categories)
    flat = belief_over(cost_only, np.full(k, 1.0 / k), 1e-3)
    tree = TreePlanner(cost_only, n_samples=200, n_obs=6, max_steps=3)  # 4000 simulations
    picks = {s: tree.choose(flat, s, np.random.default_rng(1)) for s in cost_only.subgoals}
    # measured: it probes before cutting and splitting (where the foods' best actions differ
    # most), and flips and moves at once with the gripper; the 11-way branching of its
    # observations needs thousands of simulations to see what mc's lookahead sees
    assert {s for s, a in picks.items() if a in cost_only.info_actions} == {"cut", "split"}


def test_the_last_step_acts_and_used_probes_are_not_offered(cost_only, belief_over):
    k = len(cost_only.categories)
    flat = belief_over(cost_only, np.full(k, 1.0 / k), 1e-3)
    tree = TreePlanner(cost_only, simulations=500, n_samples=100, n_obs=4, max_steps=3)
    for s in cost_only.subgoals:
        a = tree.choose(flat, s, np.random.default_rng(0), ["cut", "bend"])
        assert cost_only.kinds[cost_only.action_index(a)] == "task"
    _, names = tree.search(flat, "cut", np.random.default_rng(0), ["pierce"])
    assert "pierce" not in names and "bend" in names


def test_stops_where_every_task_action_is_rated_below_not_acting(expert, belief_over):
    point = _point(expert, "cream_cheese", belief_over)
    stopper = TreePlanner(expert, simulations=400, n_samples=100, n_obs=4, max_steps=3,
                          no_act_value=0.0)
    assert stopper.choose(point, "flip", np.random.default_rng(0)) is None
    must = TreePlanner(expert, simulations=400, n_samples=100, n_obs=4, max_steps=3)
    assert must.choose(point, "flip", np.random.default_rng(0)) == "flip_gripper"


def test_deterministic_in_its_generator(expert, belief_over):
    k = len(expert.categories)
    flat = belief_over(expert, np.full(k, 1.0 / k), 1e-3)
    tree = make("pouct", expert, simulations=400, n_samples=100, n_obs=4, max_steps=3)
    a, names = tree.search(flat, "split", np.random.default_rng(5), ["pierce"])
    b, _ = tree.search(flat, "split", np.random.default_rng(5), ["pierce"])
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.visits, b.visits)
    assert a.visits.sum() == 400 and len(names) == len(a.q)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"simulations": 0}, "simulations"), ({"n_obs": 0}, "n_obs"),
    ({"n_samples": 0}, "n_samples"), ({"discount": 1.5}, "discount"),
    ({"exploration": -1.0}, "exploration"), ({"info_cost": -1.0}, "info_cost"),
    ({"obs_covs": {"pierce": np.eye(6)}}, "obs_covs"), ({"max_steps": 0}, "max_steps"),
    ({"max_info_uses": -1}, "max_info_uses"), ({"no_act_value": "0"}, "no_act_value"),
])
def test_bad_parameters_are_named(expert, kwargs, name):
    with pytest.raises((InvalidInputError, ParameterRangeError), match=name):
        TreePlanner(expert, **kwargs)


def test_bad_table_is_refused():
    with pytest.raises(InvalidInputError, match="table"):
        TreePlanner(object())
