"""Damage-aware planners: a probe that may spoil the subgoal is weighed against its loss."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.planning import GreedyPlanner, MCPlanner, make
from beliefplan.planning.base import check_probe_damage, spoil_probabilities
from beliefplan.planning.lookahead import q_values
from beliefplan.planning.mc import FoodProblem


def _damage(table, action="split", p=0.9, on=("tomato",), subgoals=("cut", "split")):
    """``action`` spoils ``subgoals`` of the categories ``on`` with probability ``p``."""
    return {s: {action: {c: (p if c in on else 0.0) for c in table.categories}}
            for s in subgoals}


def _flat(table, belief_over, var=0.004):
    k = len(table.categories)
    return belief_over(table, np.full(k, 1.0 / k), var)


def test_no_damage_is_the_blind_planner_to_the_bit(expert, belief_over):
    belief = _flat(expert, belief_over)
    zero = _damage(expert, p=0.0)
    for blind, aware in ((GreedyPlanner(expert), GreedyPlanner(expert, probe_damage=zero)),
                         (MCPlanner(expert, n_samples=100, n_obs=3),
                          MCPlanner(expert, n_samples=100, n_obs=3, probe_damage=zero))):
        for subgoal in ("cut", "flip"):
            a = blind.explain(belief, subgoal, np.random.default_rng(3))
            b = aware.explain(belief, subgoal, np.random.default_rng(3))
            assert a == b
            assert (blind.choose(belief, subgoal, np.random.default_rng(4))
                    == aware.choose(belief, subgoal, np.random.default_rng(4)))


def test_greedy_weighs_a_probe_by_its_chance_to_spoil(expert, belief_over):
    """At a point belief on the tomato, the split probe's value is (1 - p) R + p V."""
    k = expert.category_index("tomato")
    w = np.full(len(expert.categories), 1e-9)
    w[k] = 1.0
    w /= w.sum()
    belief = belief_over(expert, w, 1e-8)
    p, v = 0.9, -1.0
    planner = GreedyPlanner(expert, probe_damage=_damage(expert, p=p), spoil_value=v)
    blind = GreedyPlanner(expert).explain(belief, "cut", np.random.default_rng(0))
    aware = planner.explain(belief, "cut", np.random.default_rng(0))
    reward = expert.rewards[expert.action_index("split"), k]
    assert aware["split"] == pytest.approx((1 - p) * reward + p * v, abs=1e-6)
    assert aware["split"] < blind["split"] - 0.5
    # the other probes and the task actions are untouched; a subgoal it cannot spoil too
    assert {a: x for a, x in aware.items() if a != "split"} == {
        a: x for a, x in blind.items() if a != "split"}
    assert (planner.explain(belief, "flip", np.random.default_rng(0))
            == GreedyPlanner(expert).explain(belief, "flip", np.random.default_rng(0)))


def test_greedy_safe_avoids_the_probe_that_tears_the_object(expert, belief_over):
    belief = _flat(expert, belief_over)
    blind = GreedyPlanner(expert)
    first = blind.choose(belief, "cut", np.random.default_rng(0))
    assert expert.kinds[expert.action_index(first)] == "info"
    # the blind planner's favourite probe spoils everything: the aware one takes another
    aware = make("greedy-safe", expert,
                 probe_damage=_damage(expert, first, 1.0, expert.categories))
    second = aware.choose(belief, "cut", np.random.default_rng(0))
    assert second != first and expert.kinds[expert.action_index(second)] == "info"
    # held to one probe, it chooses that probe as well, and then must act
    one = make("greedy-safe-1probe", expert,
               probe_damage=_damage(expert, first, 1.0, expert.categories))
    assert one.choose(belief, "cut", np.random.default_rng(0)) == second
    assert aware.choose(belief, "cut", np.random.default_rng(0), [second]) in (
        expert.info_actions)
    assert one.choose(belief, "cut", np.random.default_rng(0), [second]) in (
        expert.actions_for("cut"))


def test_mc_spoil_values_agree_level_by_level_and_by_recursion(expert):
    rng = np.random.default_rng(0)
    cats = len(expert.categories)
    particles = np.clip(expert.prototypes[rng.integers(0, cats, 150)]
                        + 0.05 * rng.standard_normal((150, 6)), 0, 1)
    planner = MCPlanner(expert, probe_damage=_damage(expert, p=0.8))
    rows = planner.allowed_indices("cut")
    spoil = spoil_probabilities(expert, planner._damage["cut"], particles)[:, rows]
    covs = {a: np.eye(6) * 0.01 for a in expert.info_actions}
    qs = []
    for s in (None, spoil):
        prob = FoodProblem(expert, rows, particles, covs, max_info_uses=1, spoil=s)
        np.testing.assert_allclose(
            prob.root_q(prob.root(), 2, 4, np.random.default_rng(1)),
            q_values(prob, prob.root(), 2, 4, np.random.default_rng(1)), atol=1e-12)
        qs.append(prob.root_q(prob.root(), 1, 32, np.random.default_rng(1)))
    split = list(prob.actions).index("split")
    tomato = spoil[:, split].mean()  # the particles' mean chance that the split tears
    assert 0.05 < tomato < 0.2
    # a tomato found by the split would have been sawn (reward .9): spoiled, it is -1, so
    # the probe loses about tomato x 1.9 (sampled over 32 simulated estimates)
    assert 1.5 * tomato < qs[0][split] - qs[1][split] < 2.5 * tomato
    others = [j for j in range(len(rows)) if j != split]
    np.testing.assert_array_equal(qs[0][others], qs[1][others])


def test_mc_never_takes_a_probe_sure_to_spoil(expert, belief_over):
    belief = _flat(expert, belief_over)
    blind = MCPlanner(expert, n_samples=100, n_obs=3).plan(
        belief, "cut", np.random.default_rng(0))
    probe = max(blind.value_of_information, key=blind.value_of_information.get)
    aware = MCPlanner(expert, n_samples=100, n_obs=3,
                      probe_damage=_damage(expert, probe, 1.0, expert.categories)).plan(
        belief, "cut", np.random.default_rng(0))
    assert all(np.isfinite(v) for v in aware.q.values())
    # worth its cost (the expert's info rewards are positive) and a sure failure, and no
    # branch follows it, whatever the probe would have told
    assert expert.rewards[expert.action_index(probe)].min() > 0
    assert aware.q[probe] == pytest.approx(-0.02 - 1.0, abs=1e-12)
    assert aware.action != probe


def test_spoil_probabilities_interpolate_as_the_rewards_do(expert):
    d = check_probe_damage(expert, _damage(expert, p=0.6))
    assert set(d) == {"cut", "split"} and d["cut"].shape == (len(expert.categories),
                                                              len(expert.actions))
    y = expert.prototypes[[expert.category_index("tomato"), expert.category_index("apple")]]
    p = spoil_probabilities(expert, d["cut"], y)
    j = expert.action_index("split")
    np.testing.assert_allclose(p[:, j], [0.6, 0.0], atol=1e-9)
    assert np.all(np.delete(p, j, axis=1) == 0.0)


@pytest.mark.parametrize("damage, error, match", [
    ({"slice": {}}, UnknownNameError, "slice"),
    ({"cut": {"cut_saw": {}}}, UnknownNameError, "info action"),
    ({"cut": {"split": {"tomato": 0.5}}}, InvalidInputError, "lacks the table's categories"),
    ({"cut": {"split": "high"}}, InvalidInputError, "probe_damage\\['cut'\\]\\['split'\\]"),
    ([("cut", 1)], InvalidInputError, "must map subgoals"),
])
def test_bad_probe_damage_is_named(expert, damage, error, match):
    with pytest.raises(error, match=match):
        GreedyPlanner(expert, probe_damage=damage)


@pytest.mark.parametrize("bad", [1.5, -0.1, float("nan"), True, "0.5"])
def test_a_probability_out_of_range_names_the_cell(expert, bad):
    damage = _damage(expert, p=0.5)
    damage["cut"]["split"]["apple"] = bad
    with pytest.raises(InvalidInputError, match="\\['apple'\\] must be a probability"):
        MCPlanner(expert, probe_damage=damage)


@pytest.mark.parametrize("bad", [float("inf"), None, "low", False])
def test_a_bad_spoil_value_is_named(expert, bad):
    with pytest.raises(InvalidInputError, match="spoil_value"):
        GreedyPlanner(expert, spoil_value=bad)


def test_pouct_without_damage_is_the_blind_search_to_the_bit(expert, belief_over):
    from beliefplan.planning.tree import TreePlanner

    belief = _flat(expert, belief_over)
    kw = dict(simulations=300, n_samples=80, n_obs=3, max_steps=3)
    blind = TreePlanner(expert, **kw)
    aware = TreePlanner(expert, probe_damage=_damage(expert, p=0.0, subgoals=("flip",)), **kw)
    for subgoal in ("cut", "flip"):
        a, _ = blind.search(belief, subgoal, np.random.default_rng(5))
        b, _ = aware.search(belief, subgoal, np.random.default_rng(5))
        np.testing.assert_array_equal(a.q, b.q)


def test_pouct_safe_never_takes_a_probe_sure_to_spoil(expert, belief_over):
    belief = _flat(expert, belief_over)
    kw = dict(simulations=600, n_samples=80, n_obs=3, max_steps=3)
    blind = make("pouct", expert, **kw)
    result, names = blind.search(belief, "cut", np.random.default_rng(0))
    probe = names[result.action]
    assert expert.kinds[expert.action_index(probe)] == "info"  # the blind search probes
    aware = make("pouct-safe", expert,
                 probe_damage=_damage(expert, probe, 1.0, expert.categories), **kw)
    result, names = aware.search(belief, "cut", np.random.default_rng(0))
    # every simulation through the probe ends spoiled: its cost and a sure failure
    j = names.index(probe)
    assert result.q[j] == pytest.approx(-0.02 - 1.0, abs=1e-12)
    assert names[result.action] != probe
