"""Lookahead planning: Tiger against value iteration, value of information on food."""

import functools

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.planning import GreedyPlanner, MCPlanner, make
from beliefplan.planning.lookahead import decide, stationary_continuation
from beliefplan.planning.tiger import TigerProblem

GAMMA, ACC = 0.95, 0.85


def _tiger_vi(repeated: bool, k_max: int = 40) -> float:
    """Exact value iteration over the reachable beliefs (net count of consistent listens)."""
    ks = np.arange(-k_max, k_max + 1)
    ratio = ACC / (1 - ACC)
    b = 1.0 / (1.0 + ratio ** (-ks.astype(float)))  # P(tiger left) after net k left-hearings
    open_best = np.maximum(b * -100 + (1 - b) * 10, (1 - b) * -100 + b * 10)
    p_left = b * ACC + (1 - b) * (1 - ACC)
    v = np.zeros_like(b)
    for _ in range(5000):
        cont = GAMMA * v[k_max] if repeated else 0.0
        up = np.append(v[1:], v[-1])
        down = np.insert(v[:-1], 0, v[0])
        new = np.maximum(open_best + cont, -1 + GAMMA * (p_left * up + (1 - p_left) * down))
        if np.max(np.abs(new - v)) < 1e-12:
            break
        v = new
    return float(v[k_max])


def _policy(problem, depth):
    @functools.cache
    def act(b):
        return decide(problem, b, depth, 0, np.random.default_rng(0)).action
    return lambda b: act(round(b, 12))


def _episodes(policy, problem, repeated, n, seed, steps=150):
    rng = np.random.default_rng(seed)
    total = 0.0
    for _ in range(n):
        left, b, g, ret = rng.random() < 0.5, 0.5, 1.0, 0.0
        for _ in range(steps):
            a = policy(b)
            if a == "listen":
                ret -= g
                b = problem.hear(b, (rng.random() < ACC) == left)[1]
            else:
                ret += g * (10.0 if (a == "open-left") != left else -100.0)
                if not repeated:
                    break
                left, b = rng.random() < 0.5, 0.5
            g *= GAMMA
        total += ret
    return total / n


def test_value_iteration_reproduces_the_known_tiger_values():
    assert _tiger_vi(repeated=True) == pytest.approx(19.3714, abs=1e-3)
    assert _tiger_vi(repeated=False) == pytest.approx(3.770, abs=1e-3)


def test_repeated_tiger_reaches_the_optimal_value():
    depth = 3
    cont = stationary_continuation(lambda c: TigerProblem(continuation=c), 0.5, depth)
    problem = TigerProblem(continuation=cont)
    policy = _policy(problem, depth)
    assert [policy(x) for x in (0.5, 0.85)] == ["listen", "listen"]
    assert policy(0.9698) == "open-right" and policy(1 - 0.9698) == "open-left"
    mean = _episodes(policy, problem, repeated=True, n=3000, seed=1)
    assert abs(mean - _tiger_vi(repeated=True)) <= 0.05 * 19.3714


def test_episodic_tiger_reaches_its_value_iteration_value():
    problem = TigerProblem()
    policy = _policy(problem, 4)
    mean = _episodes(policy, problem, repeated=False, n=6000, seed=2)
    exact = _tiger_vi(repeated=False)
    assert abs(mean - exact) <= 0.02 * exact + 0.2  # 2 % plus ~2 standard errors of the mean


def test_lookahead_depth_zero_acts_and_reports_value_of_information():
    problem = TigerProblem()
    out = decide(problem, 0.5, 0, 0, np.random.default_rng(0))
    assert out.action.startswith("open")
    out = decide(problem, 0.5, 3, 0, np.random.default_rng(0))
    assert out.action == "listen" and out.value_of_information["listen"] > 0
    assert out.act_now == pytest.approx(-45.0)


# -- food ------------------------------------------------------------------------------


def test_greedy_never_probes_on_a_cost_only_table_but_mc_does(cost_only, belief_over):
    k = len(cost_only.categories)
    flat = belief_over(cost_only, np.full(k, 1.0 / k), 1e-3)
    rng = np.random.default_rng(0)
    greedy = GreedyPlanner(cost_only, n_samples=400)
    mc = MCPlanner(cost_only, depth=2, n_samples=300, n_obs=6)
    for subgoal in cost_only.subgoals:
        assert cost_only.kinds[cost_only.action_index(greedy.choose(flat, subgoal, rng))] == "task"
    probes = [mc.choose(flat, s, rng) for s in cost_only.subgoals]
    assert sum(cost_only.kinds[cost_only.action_index(a)] == "info" for a in probes) >= 3


def test_mc_acts_on_a_pointbelief_over(cost_only, belief_over):
    k = cost_only.category_index("cucumber")
    w = np.full(len(cost_only.categories), 1e-9)
    w[k] = 1.0
    point = belief_over(cost_only, w / w.sum(), 1e-5)
    mc = MCPlanner(cost_only, depth=2, n_samples=200, n_obs=4)
    assert mc.choose(point, "cut", np.random.default_rng(0)) == "cut_knife_fork"
    out = mc.plan(point, "cut", np.random.default_rng(0))
    assert max(out.value_of_information.values()) < 0  # probing costs and changes nothing


def test_mc_stops_where_every_task_action_is_rated_below_not_acting(expert, belief_over):
    # cream cheese: the table rates both flips below zero, so with not acting worth 0 the
    # robot does not flip it, and where it must act it takes the lesser evil
    k = expert.category_index("cream_cheese")
    w = np.full(len(expert.categories), 1e-9)
    w[k] = 1.0
    point = belief_over(expert, w / w.sum(), 1e-5)
    stopper = MCPlanner(expert, depth=1, n_samples=200, n_obs=4, no_act_value=0.0)
    out = stopper.plan(point, "flip", np.random.default_rng(0))
    assert out.action is None and out.stop == 0.0 and out.act_now < 0
    assert all(v < 0 for v in out.value_of_information.values())  # against stopping
    assert stopper.choose(point, "cut", np.random.default_rng(0)) == "cut_knife_fork"
    must = MCPlanner(expert, depth=1, n_samples=200, n_obs=4)
    assert must.plan(point, "flip", np.random.default_rng(0)).stop == -np.inf
    assert must.choose(point, "flip", np.random.default_rng(0)) == "flip_gripper"


def test_mc_never_plans_a_probe_past_the_step_limit(cost_only, belief_over):
    k = len(cost_only.categories)
    flat = belief_over(cost_only, np.full(k, 1.0 / k), 1e-3)
    mc = MCPlanner(cost_only, depth=2, n_samples=200, n_obs=4, max_steps=3)
    assert [mc.plan_depth(h) for h in ([], ["cut"], ["cut", "bend"])] == [2, 1, 0]
    kinds = {cost_only.kinds[cost_only.action_index(mc.choose(flat, s, np.random.default_rng(0),
                                                              ["cut", "bend"]))]
             for s in cost_only.subgoals}
    assert kinds == {"task"}  # the last step: act, since a probe would leave no step to act
    assert mc.plan_depth(["cut", "bend", "split"]) == 0  # its own budget spent: act now


def test_mc_is_deterministic_in_its_generator(expert, belief_over):
    k = len(expert.categories)
    flat = belief_over(expert, np.full(k, 1.0 / k), 1e-3)
    mc = make("mc", expert, n_samples=200, n_obs=4)
    a = mc.plan(flat, "split", np.random.default_rng(5), history=["pierce"])
    b = mc.plan(flat, "split", np.random.default_rng(5), history=["pierce"])
    assert a == b and "pierce" not in a.value_of_information  # used up (max_info_uses=1)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"depth": 9}, "depth"), ({"depth": -1}, "depth"), ({"n_obs": 0}, "n_obs"),
    ({"n_samples": 0}, "n_samples"), ({"discount": 1.5}, "discount"),
    ({"info_cost": -1.0}, "info_cost"), ({"obs_covs": {"pierce": np.eye(6)}}, "obs_covs"),
    ({"max_steps": 0}, "max_steps"), ({"max_steps": 2.5}, "max_steps"),
    ({"no_act_value": float("nan")}, "no_act_value"), ({"no_act_value": "0"}, "no_act_value"),
])
def test_bad_parameters_are_named(expert, kwargs, name):
    with pytest.raises((InvalidInputError, ParameterRangeError), match=name):
        MCPlanner(expert, **kwargs)


def _random_belief(k, rng):
    from beliefplan.belief import MixtureBelief

    a = rng.normal(scale=0.05, size=(k, 6, 6))
    return MixtureBelief(weights=rng.dirichlet(np.ones(k)), means=rng.uniform(0.1, 0.9, (k, 6)),
                         covs=a @ a.transpose(0, 2, 1) + 0.01 * np.eye(6))


@pytest.mark.parametrize("depth, uses", [(0, 1), (1, 1), (2, 1), (2, None), (3, 1)])
def test_mc_level_by_level_values_are_the_recursions(expert, depth, uses):
    from beliefplan.planning.lookahead import q_values

    for seed in range(6):
        rng = np.random.default_rng(seed)
        belief = _random_belief(int(rng.integers(1, 25)), rng)
        planner = MCPlanner(expert, depth=depth, n_samples=int(rng.integers(20, 300)),
                            n_obs=int(rng.integers(1, 7)), max_info_uses=uses)
        for subgoal in ("cut", "flip"):
            r1, r2 = np.random.default_rng(seed + 9), np.random.default_rng(seed + 9)
            prob = planner.problem(belief, subgoal, r1, history=["cut"] if seed % 2 else ())
            planner.problem(belief, subgoal, r2, history=["cut"] if seed % 2 else ())
            ref = q_values(prob, prob.root(), depth, planner.n_obs, r1)
            got = prob.root_q(prob.root(), depth, planner.n_obs, r2)
            finite = np.isfinite(ref)
            assert np.array_equal(finite, np.isfinite(got))
            np.testing.assert_allclose(got[finite], ref[finite], rtol=0, atol=1e-12)
            assert np.argmax(got) == np.argmax(ref)
            assert r1.random() == r2.random()  # the same draws, in the same order


def test_mc_too_large_a_tree_takes_the_recursion(expert, monkeypatch):
    import beliefplan.planning.mc as mc

    rng = np.random.default_rng(0)
    belief = _random_belief(5, rng)
    planner = MCPlanner(expert, depth=2, n_samples=50, n_obs=3)
    fast = planner.plan(belief, "cut", np.random.default_rng(1))
    monkeypatch.setattr(mc, "BATCH_LIMIT", 0)
    calls = []
    monkeypatch.setattr(mc.FoodProblem, "branches",
                        lambda self, *a, _b=mc.FoodProblem.branches: calls.append(1) or _b(
                            self, *a))
    slow = planner.plan(belief, "cut", np.random.default_rng(1))
    assert calls and slow.action == fast.action
    assert slow.q == pytest.approx(fast.q, abs=1e-12)
