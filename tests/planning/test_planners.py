"""Planners: greedy (the paper's), Random, SVR-NN, and the registry."""

import numpy as np
import pytest

from beliefplan.belief import HapticCategories, MixtureBelief
from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.perception import Observation
from beliefplan.planning import (
    GreedyPlanner,
    Planner,
    RandomPlanner,
    SVRNNPlanner,
    make,
    normalize_history,
    planner_names,
    register,
)
from beliefplan.planning.registry import unregister
from beliefplan.rewards import RewardTable

BUILTIN = ("greedy", "random", "svr-nn")


@pytest.fixture(scope="module")
def table():
    return RewardTable.load("expert")


def _belief(table, weights=None, var=1e-5):
    k = len(table.categories)
    cats = HapticCategories(
        means=table.prototypes,
        covs=np.tile(np.eye(6) * var, (k, 1, 1)),
        counts=np.ones(k, dtype=int),
        actions=np.array(["pierce"] * k),
    )
    w = "uniform" if weights is None else np.asarray(weights, dtype=float)
    return MixtureBelief.from_categories(cats, weights=w)


def _point_belief(table, k, var=1e-5):
    w = np.full(len(table.categories), 1e-9)
    w[k] = 1.0
    return _belief(table, w / w.sum(), var)


def _best_task(table, subgoal, k):
    rows = [table.action_index(a) for a in table.actions_for(subgoal)]
    return table.actions[rows[int(np.argmax(table.rewards[rows, k]))]]


def _obs(mean, action="pierce"):
    return Observation(action, np.asarray(mean, dtype=float), np.eye(6) * 1e-3)


def _allowed(table, subgoal):
    return set(table.info_actions) | set(table.actions_for(subgoal))


# -- greedy -----------------------------------------------------------------------------------


def test_greedy_point_belief_takes_the_categorys_best_task_action(table):
    planner = GreedyPlanner(table, n_samples=200)
    rng = np.random.default_rng(0)
    for k in range(len(table.categories)):
        belief = _point_belief(table, k)
        for subgoal in table.subgoals:
            best = _best_task(table, subgoal, k)
            if table.rewards[table.action_index(best), k] <= 0:
                continue  # no task action succeeds here (cream cheese cannot be flipped)
            assert planner.choose(belief, subgoal, rng) == best, (table.categories[k], subgoal)


def test_greedy_flat_belief_gathers_information(table):
    belief = _belief(table, var=0.05)  # uniform weights, broad components
    planner = GreedyPlanner(table)
    rng = np.random.default_rng(1)
    for subgoal in table.subgoals:
        assert planner.choose(belief, subgoal, rng) in table.info_actions


@pytest.mark.slow
def test_greedy_matches_brute_force_on_the_same_samples(table):
    rng_w = np.random.default_rng(5)
    belief = _belief(table, rng_w.dirichlet(np.ones(len(table.categories))), var=0.02)
    planner = GreedyPlanner(table, n_samples=300)
    for seed in range(6):
        for subgoal in table.subgoals:
            choice = planner.choose(belief, subgoal, np.random.default_rng(seed))
            samples = belief.sample(300, np.random.default_rng(seed))
            allowed = [a for a in table.actions if a in _allowed(table, subgoal)]
            means = [np.mean([table.reward(a, samples[i:i + 1])[0]
                              for i in range(len(samples))]) for a in allowed]
            assert choice == allowed[int(np.argmax(means))]
            explained = planner.explain(belief, subgoal, np.random.default_rng(seed))
            assert list(explained) == allowed
            np.testing.assert_allclose(list(explained.values()), means, rtol=1e-12)


def test_greedy_ties_go_to_table_order():
    data = {
        "name": "ties",
        "categories": {"a": [0.0] * 6, "b": [1.0] * 6},
        "actions": {
            "probe": {"kind": "info", "subgoal": None, "rewards": {"a": 0.0, "b": 0.0}},
            "t2": {"kind": "task", "subgoal": "go", "rewards": {"a": 1.0, "b": 1.0}},
            "t1": {"kind": "task", "subgoal": "go", "rewards": {"a": 1.0, "b": 1.0}},
        },
    }
    tied = RewardTable.from_dict(data)
    belief = _belief(tied, var=0.01)
    assert GreedyPlanner(tied).choose(belief, "go", np.random.default_rng(0)) == "t2"


def test_greedy_max_info_uses_excludes_performed_info_actions(table):
    belief = _belief(table, var=0.05)
    rng = np.random.default_rng(2)
    free = GreedyPlanner(table, max_info_uses=None)
    first = free.choose(belief, "cut", rng)
    assert first in table.info_actions
    # without the limit the same info action may be repeated
    assert free.choose(belief, "cut", np.random.default_rng(2), history=[first]) == first
    once = GreedyPlanner(table)  # the default: once per object, as the runner runs it
    assert once.max_info_uses == 1
    second = once.choose(belief, "cut", np.random.default_rng(2), history=[first])
    assert second != first
    used_up = list(table.info_actions)
    assert once.choose(belief, "cut", rng, history=used_up) in table.actions_for("cut")
    assert set(table.info_actions).isdisjoint(table.actions[j] for j in
                                              once.candidates("cut", used_up))


def test_greedy_held_to_one_probe_chooses_it_as_greedy_and_then_acts(table):
    from beliefplan.planning import make

    belief = _belief(table, var=0.05)  # flat: greedy probes
    greedy, one = GreedyPlanner(table), make("greedy-1probe", table)
    assert one.max_probes == 1 and greedy.max_probes is None
    first = greedy.choose(belief, "cut", np.random.default_rng(2))
    assert first in table.info_actions
    assert one.choose(belief, "cut", np.random.default_rng(2)) == first
    # greedy would probe again; held to one probe, it must act
    assert greedy.choose(belief, "cut", np.random.default_rng(2), [first]) in table.info_actions
    assert one.choose(belief, "cut", np.random.default_rng(2), [first]) in table.actions_for(
        "cut")
    assert GreedyPlanner(table, max_probes=0).choose(
        belief, "cut", np.random.default_rng(2)) in table.actions_for("cut")
    for bad in (-1, 1.5, True):
        with pytest.raises(InvalidInputError, match="max_probes"):
            GreedyPlanner(table, max_probes=bad)


def test_greedy_with_a_horizon_acts_at_the_last_step_or_stops(table):
    belief = _belief(table, var=0.05)  # flat: the paper's greedy would probe
    paper = GreedyPlanner(table)
    assert paper.max_steps is None and paper.no_act_value is None
    probed = ["pierce", "split"]
    assert paper.choose(belief, "cut", np.random.default_rng(3), probed) in table.info_actions
    aware = GreedyPlanner(table, max_steps=3)
    assert aware.choose(belief, "cut", np.random.default_rng(3), probed[:1]) in (
        table.info_actions)  # a step is left after the next one: probing is still allowed
    last = aware.choose(belief, "cut", np.random.default_rng(3), probed)
    assert last in table.actions_for("cut")
    assert set(table.info_actions).isdisjoint(table.actions[j] for j in
                                              aware.candidates("cut", probed))
    # cream cheese cannot be flipped: every flip is rated below zero, so it stops there
    k = table.category_index("cream_cheese")
    cheese = _point_belief(table, k)
    stopper = GreedyPlanner(table, max_steps=3, no_act_value=0.0)
    assert stopper.choose(cheese, "flip", np.random.default_rng(4), probed) is None
    assert aware.choose(cheese, "flip", np.random.default_rng(4), probed) in (
        table.actions_for("flip"))  # without no_act_value it must act
    # where a task action is worth more than not acting it acts, as the paper's does
    k = table.category_index("tomato")
    assert stopper.choose(_point_belief(table, k), "cut", np.random.default_rng(5), probed) == (
        _best_task(table, "cut", k))


def test_greedy_rejects_bad_parameters(table):
    for bad in (0, -3, 2.5, True, "500"):
        with pytest.raises(InvalidInputError, match="n_samples"):
            GreedyPlanner(table, n_samples=bad)
    with pytest.raises(InvalidInputError, match="max_info_uses"):
        GreedyPlanner(table, max_info_uses=-1)
    with pytest.raises(InvalidInputError, match="max_steps"):
        GreedyPlanner(table, max_steps=0)
    with pytest.raises(InvalidInputError, match="no_act_value"):
        GreedyPlanner(table, no_act_value="zero")
    # without the horizon it could never stop: refused rather than silently ignored
    with pytest.raises(InvalidInputError, match="no_act_value needs max_steps"):
        GreedyPlanner(table, no_act_value=0.0)
    with pytest.raises(InvalidInputError, match="table"):
        GreedyPlanner(object())
    planner = GreedyPlanner(table)
    belief = _belief(table)
    with pytest.raises(InvalidInputError, match="rng"):
        planner.choose(belief, "cut", 0)
    with pytest.raises(InvalidInputError, match="belief"):
        planner.choose(np.zeros(6), "cut", np.random.default_rng(0))
    with pytest.raises(InvalidInputError, match="history"):
        planner.choose(belief, "cut", np.random.default_rng(0), history=[3])
    with pytest.raises(InvalidInputError, match="history"):
        planner.choose(belief, "cut", np.random.default_rng(0), history="pierce")


# -- random -----------------------------------------------------------------------------------


def test_random_returns_allowed_actions_and_covers_them(table):
    planner = RandomPlanner(table)
    rng = np.random.default_rng(3)
    belief = _belief(table)
    for subgoal in table.subgoals:
        picks = [planner.choose(belief, subgoal, rng) for _ in range(400)]
        assert set(picks) == _allowed(table, subgoal)
        assert set(planner.allowed_actions(subgoal)) == _allowed(table, subgoal)


def test_random_is_deterministic_for_a_seeded_rng(table):
    planner = RandomPlanner(table)
    a = [planner.choose(None, "split", np.random.default_rng(9)) for _ in range(3)]
    rng1, rng2 = np.random.default_rng(4), np.random.default_rng(4)
    seq1 = [planner.choose(None, "flip", rng1) for _ in range(50)]
    seq2 = [planner.choose(None, "flip", rng2) for _ in range(50)]
    assert len(set(a)) == 1 and seq1 == seq2


def test_random_info_probability(table):
    rng = np.random.default_rng(6)
    assert {RandomPlanner(table, 1.0).choose(None, "move", rng)
            for _ in range(100)} == set(table.info_actions)
    assert {RandomPlanner(table, 0.0).choose(None, "move", rng)
            for _ in range(100)} == set(table.actions_for("move"))
    with pytest.raises(ParameterRangeError, match="info_probability"):
        RandomPlanner(table, 1.5)


# -- SVR-NN -----------------------------------------------------------------------------------


def test_svrnn_without_an_estimate_gathers_information(table):
    planner = SVRNNPlanner(table)
    rng = np.random.default_rng(7)
    picks = {planner.choose(None, "cut", rng) for _ in range(200)}
    assert picks == set(table.info_actions)
    # a history of actions without observations gives no estimate either
    assert planner.choose(None, "cut", rng, history=["pierce"]) in table.info_actions


def test_svrnn_estimate_at_a_prototype_takes_its_best_task_action(table):
    planner = SVRNNPlanner(table)
    rng = np.random.default_rng(8)
    for k, proto in enumerate(table.prototypes):
        for subgoal in table.subgoals:
            for history in ([_obs(proto)], [("split", _obs(proto, "split"))],
                            [_obs(np.full(6, 5.0)), "cut_saw", _obs(proto + 1e-3)]):
                assert planner.choose(None, subgoal, rng, history) == _best_task(
                    table, subgoal, k)


def test_svrnn_far_estimate_gathers_new_information(table):
    planner = SVRNNPlanner(table)
    far = np.full(6, 3.0)
    _, dist = planner.nearest_category(far)
    assert dist > planner.threshold
    rng = np.random.default_rng(10)
    picks = {planner.choose(None, "flip", rng, [_obs(far, "pierce")]) for _ in range(100)}
    # a new info action: not the one that gave the rejected estimate
    assert picks == set(table.info_actions) - {"pierce"}
    repeat = SVRNNPlanner(table, prefer_new_info=False)
    assert {repeat.choose(None, "flip", rng, [_obs(far, "pierce")])
            for _ in range(100)} == set(table.info_actions)


def test_svrnn_threshold_is_half_the_mean_prototype_distance(table):
    p = table.prototypes
    d = [np.linalg.norm(p[i] - p[j]) for i in range(len(p)) for j in range(i + 1, len(p))]
    assert SVRNNPlanner(table).threshold == pytest.approx(0.5 * np.mean(d))
    with pytest.raises(ParameterRangeError, match="threshold_factor"):
        SVRNNPlanner(table, threshold_factor=0)
    # a string is not a number, as for every other numeric parameter (check_scalar)
    with pytest.raises(InvalidInputError, match=r"^threshold_factor must be a number > 0.0; "
                                                r"got '0.5'"):
        make("svr-nn", table, threshold_factor="0.5")


# -- shared contract --------------------------------------------------------------------------


@pytest.mark.parametrize("name", BUILTIN)
def test_unknown_subgoal_lists_the_known_ones(table, name):
    planner = make(name, table)
    with pytest.raises(UnknownNameError, match=r"subgoal 'peel'.*cut, split, flip, move"):
        planner.choose(_belief(table), "peel", np.random.default_rng(0))
    with pytest.raises(UnknownNameError, match="subgoal"):
        planner.explain(_belief(table), "peel", np.random.default_rng(0))


@pytest.mark.parametrize("name", BUILTIN)
def test_same_seed_same_choice(table, name):
    planner = make(name, table)
    belief = _belief(table, var=0.02)
    history = [_obs(table.prototypes[3] + 0.2)]
    for subgoal in table.subgoals:
        runs = [[planner.choose(belief, subgoal, rng, history) for _ in range(10)]
                for rng in (np.random.default_rng(11), np.random.default_rng(11))]
        assert runs[0] == runs[1]
        assert set(runs[0]) <= _allowed(table, subgoal)
    planner.reset()  # stateless planners: a no-op


def test_normalize_history_forms(table):
    o = _obs(table.prototypes[0])
    assert normalize_history(["cut_saw", o, ("bend", None), ("split", o)]) == (
        ("cut_saw", None), ("pierce", o), ("bend", None), ("split", o))
    with pytest.raises(InvalidInputError, match=r"history\[0\]\[1\]"):
        normalize_history([("pierce", 3.0)])


# -- registry ---------------------------------------------------------------------------------


def test_make_builds_the_builtin_planners(table):
    assert set(BUILTIN) <= set(planner_names())
    assert isinstance(make("greedy", table), GreedyPlanner)
    assert isinstance(make("random", table), RandomPlanner)
    assert isinstance(make("svr-nn", table), SVRNNPlanner)
    assert make("greedy", table, n_samples=64).n_samples == 64


def test_make_unknown_name_lists_the_registered_ones(table):
    with pytest.raises(UnknownNameError, match=r"planner 'pomcp'.*greedy, random, svr-nn"):
        make("pomcp", table)
    with pytest.raises(InvalidInputError, match="accepts: n_samples"):
        make("greedy", table, samples=10)


class _AlwaysFirst(Planner):
    """A user planner: the first allowed action."""

    def __init__(self, table, offset=0):
        super().__init__(table)
        self.offset = offset

    def choose(self, belief, subgoal, rng, history=()):
        return self.allowed_actions(subgoal)[self.offset]


def test_register_a_callable_and_a_module_path(table):
    try:
        register("test-first-callable", lambda t, **kw: _AlwaysFirst(t, **kw), offset=1)
        register("test-first-path", f"{__name__}:_AlwaysFirst")
        assert {"test-first-callable", "test-first-path"} <= set(planner_names())
        rng = np.random.default_rng(0)
        assert make("test-first-callable", table).choose(None, "cut", rng) == "split"
        assert make("test-first-path", table).choose(None, "cut", rng) == "pierce"
        assert make("test-first-path", table, offset=4).choose(None, "cut", rng) == \
            "cut_knife_fork"
        with pytest.raises(InvalidInputError, match="already registered"):
            register("test-first-path", _AlwaysFirst)
        register("test-first-path", _AlwaysFirst, override=True, offset=2)
        assert make("test-first-path", table).choose(None, "cut", rng) == "bend"
    finally:
        for name in ("test-first-callable", "test-first-path"):
            if name in planner_names():
                unregister(name)
    assert "test-first-path" not in planner_names()


def test_register_rejects_bad_entry_points(table):
    with pytest.raises(InvalidInputError, match="module:attribute"):
        register("test-bad", "no_colon_here")
    try:
        register("test-missing", "beliefplan.planning.greedy:NoSuchPlanner")
        with pytest.raises(InvalidInputError, match="NoSuchPlanner"):
            make("test-missing", table)
        register("test-not-planner", lambda t: "greedy", override=True)
        with pytest.raises(InvalidInputError, match="not a Planner"):
            make("test-not-planner", table)
    finally:
        for name in ("test-missing", "test-not-planner"):
            if name in planner_names():
                unregister(name)


def test_an_unknown_planner_argument_is_named_alone(table):
    from beliefplan.errors import InvalidInputError
    from beliefplan.planning import make

    with pytest.raises(InvalidInputError, match=r"arguments \['bogus'\]"):
        make("greedy", table, bogus=1, max_info_uses=1)


def test_a_planner_made_by_name_has_the_runners_defaults(table):
    # a user's own loop over make(name) behaves as `beliefplan run`
    from beliefplan.experiment.runner import DEFAULT_PLANNER_OPTIONS
    from beliefplan.planning import make

    for name, options in DEFAULT_PLANNER_OPTIONS.items():
        planner = make(name, table)
        assert {k: getattr(planner, k) for k in options} == options


# -- planners from other packages (entry points) ------------------------------------------------


def test_an_entry_point_is_a_planner_imported_only_when_made(table, plugin_site):
    import sys

    plugin_site.install_planner("beliefplan-last", "0.3", "last", "bp_last_planner")
    names = planner_names()
    assert names[:len(BUILTIN)] == BUILTIN and names[-1] == "last"
    from beliefplan.planning.registry import spec

    s = spec("last")
    assert (s.entry_point, s.origin.distribution, s.origin.version) == (
        "bp_last_planner:make", "beliefplan-last", "0.3")
    assert s.origin.to_dict()["group"] == "beliefplan.planners"
    assert "bp_last_planner" not in sys.modules  # discovered, not imported
    planner = make("last", table)
    assert type(planner).__name__ == "LastPlanner" and "bp_last_planner" in sys.modules
    rng = np.random.default_rng(0)
    assert planner.choose(None, "cut", rng) == table.info_actions[-1]
    assert planner.choose(None, "cut", rng, history=["pierce"]) == table.actions_for("cut")[-1]
    assert make("last", table, probe=False).choose(None, "cut", rng) == \
        table.actions_for("cut")[-1]
    with pytest.raises(InvalidInputError, match=r"planner 'last' does not accept.*'bogus'"):
        make("last", table, bogus=1)
    with pytest.raises(UnknownNameError, match=r"unknown planner 'lost'; known: .*, last$"):
        make("lost", table)
    plugin_site.uninstall("beliefplan-last")
    assert "last" not in planner_names()


def test_a_builtin_name_wins_over_an_entry_point_with_a_warning(table, plugin_site):
    from beliefplan.planning.registry import spec

    plugin_site.install_planner("beliefplan-fake-greedy", "1.0", "greedy", "bp_fake_greedy")
    assert planner_names().count("greedy") == 1
    with pytest.warns(UserWarning, match=r"'beliefplan.planners' entry point 'greedy' of "
                                         r"beliefplan-fake-greedy 1.0 is ignored"):
        assert spec("greedy").origin is None
    assert isinstance(make("greedy", table), GreedyPlanner)


def test_two_distributions_with_one_name_are_an_error_until_one_goes(table, plugin_site):
    plugin_site.install_planner("beliefplan-twin-a", "1.0", "twin", "bp_twin_a")
    plugin_site.install_planner("beliefplan-twin-b", "2.0", "twin", "bp_twin_b")
    assert planner_names().count("twin") == 1
    with pytest.raises(InvalidInputError, match=r"planner 'twin' is declared by several "
                       r"'beliefplan.planners' entry points: beliefplan-twin-a 1.0 "
                       r"\(bp_twin_a:make\), beliefplan-twin-b 2.0 \(bp_twin_b:make\); "
                       r"uninstall"):
        make("twin", table)
    try:  # registering the name decides
        register("twin", "bp_twin_b:make")
        with pytest.warns(UserWarning, match="is ignored"):
            assert type(make("twin", table)).__name__ == "LastPlanner"
    finally:
        unregister("twin")
    plugin_site.uninstall("beliefplan-twin-a")
    assert type(make("twin", table)).__name__ == "LastPlanner"


def test_a_broken_entry_point_names_its_distribution(table, plugin_site):
    plugin_site.install("beliefplan-broken", "0.1",
                        {"beliefplan.planners": {"broken": "bp_broken:nothing_here",
                                                 "nomodule": "bp_not_a_module:make"}},
                        {"bp_broken": "x = 1\n"})
    with pytest.raises(InvalidInputError, match=r"planner 'broken' \('beliefplan.planners' "
                       r"entry point 'broken' of beliefplan-broken 0.1\).*no attribute"):
        make("broken", table)
    with pytest.raises(InvalidInputError, match=r"of beliefplan-broken 0.1\): cannot import"):
        make("nomodule", table)
