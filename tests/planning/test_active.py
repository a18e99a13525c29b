"""Active probes: the cross-entropy method over an information action's parameters.

Small models (as in tests/test_scenario_salad.py) are fitted once for the module; every
search uses a tiny budget (2 iterations x 4 candidates x 1 object).
"""

import math

import numpy as np
import pytest

from beliefplan.belief import MixtureBelief
from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.planning.active import (
    ProbeChoice,
    choose_probe_parameters,
    expected_entropy_reduction,
    probe_diagnostics,
)
from beliefplan.sim import Kitchen
from beliefplan.sim.actions import ACTIONS

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

BUDGET = {"n_objects": 1, "population": 4, "elite": 2, "iterations": 2, "n_entropy": 256}


@pytest.fixture(scope="module")
def models(small_models):
    return small_models


@pytest.fixture(scope="module")
def sim(models):
    k = Kitchen(seed=models.kitchen_seed)  # the training kitchen's sensor gains
    yield k
    k.close()


@pytest.fixture(scope="module")
def belief(models):
    return MixtureBelief.from_categories(models.categories)


@pytest.fixture(scope="module")
def tools(models, sim):
    return {"kitchen": sim, "perceiver": models.perceiver}


def _choose(action, belief, tools, seed, **kw):
    return choose_probe_parameters(action, belief, rng=np.random.default_rng(seed),
                                   **tools, **{**BUDGET, **kw})


@pytest.fixture(scope="module")
def split_choice(belief, tools):
    return _choose("split", belief, tools, seed=3)


def _inside(action, params):
    spec = ACTIONS[action].params
    assert set(params) == set(spec)
    return all(spec[n].low <= v <= spec[n].high for n, v in params.items())


def test_parameters_stay_in_their_safe_ranges_and_the_trace_is_reported(split_choice):
    r = split_choice
    assert isinstance(r, ProbeChoice) and r.action == "split"
    assert _inside("split", r.params)
    assert r.default_params == {n: p.default for n, p in ACTIONS["split"].params.items()}
    assert r.initial_params == r.default_params  # no params given: start at the defaults
    assert r.default_score == r.initial_score  # one evaluation, not two noisy ones
    assert len(r.trace) == BUDGET["iterations"] == len(r.mean_scores)
    for it in r.trace:
        assert _inside("split", it.mean)
        assert all(s > 0 for s in it.std.values())
        assert it.best_score >= it.elite_score >= it.mean_score
        assert all(math.isfinite(x) for x in (it.mean_score, it.best_score, it.elite_score))
    # at most the initial mean plus every candidate, each probing one object
    assert 1 <= r.n_evaluations <= 1 + BUDGET["population"] * BUDGET["iterations"]
    assert r.n_probes == r.n_evaluations * BUDGET["n_objects"]
    d = r.to_dict()
    assert d["params"] == r.params and len(d["trace"]) == len(r.trace)


def test_the_choice_scores_at_least_as_well_as_the_initial_mean(split_choice):
    r = split_choice
    assert r.score >= r.initial_score
    assert r.score >= max(it.best_score for it in r.trace)
    assert r.gain == pytest.approx(r.score - r.default_score)


def test_the_score_is_reproduced_by_the_evaluation_alone(split_choice, belief, tools):
    # the same generator state draws the same objects, noise and entropy seed
    again = expected_entropy_reduction(
        "split", belief, split_choice.params, rng=np.random.default_rng(3),
        n_objects=BUDGET["n_objects"], n_entropy=BUDGET["n_entropy"], **tools)
    assert again == split_choice.score


def test_the_search_is_deterministic_in_the_generator(split_choice, belief, tools):
    assert _choose("split", belief, tools, seed=3).to_dict() == split_choice.to_dict()
    other = _choose("split", belief, tools, seed=4)
    assert other.to_dict() != split_choice.to_dict()
    assert _inside("split", other.params)


def test_a_given_initial_mean_is_used_and_the_belief_is_unchanged(belief, tools):
    before = belief.weights.copy()
    r = _choose("pierce", belief, tools, seed=5, params={"speed": 0.01}, iterations=1)
    assert r.initial_params == {"speed": 0.01, "depth": ACTIONS["pierce"].params["depth"].default}
    assert r.initial_params != r.default_params and r.score >= r.initial_score
    assert _inside("pierce", r.params)
    np.testing.assert_array_equal(belief.weights, before)


@pytest.mark.parametrize(("kw", "error", "names"), [
    ({"action": "poke"}, UnknownNameError, "poke"),
    ({"params": {"depth": 0.5}}, ParameterRangeError, "depth"),
    ({"params": {"force": 1.0}}, UnknownNameError, "force"),
    ({"params": [0.01]}, InvalidInputError, "params"),
    ({"population": 2, "elite": 3}, InvalidInputError, "population"),
    ({"population": 0}, InvalidInputError, "population"),
    ({"elite": 0}, InvalidInputError, "elite"),
    ({"iterations": 0}, InvalidInputError, "iterations"),
    ({"n_objects": 1.5}, InvalidInputError, "n_objects"),
    ({"n_entropy": 0}, InvalidInputError, "n_entropy"),
    ({"init_std": 0.0}, ParameterRangeError, "init_std"),
    ({"min_std": 0.5, "init_std": 0.3}, ParameterRangeError, "min_std"),
    ({"rng": 0}, InvalidInputError, "rng"),
    ({"categories": ["apple", "durian"]}, UnknownNameError, "durian"),
    ({"belief": object()}, InvalidInputError, "belief"),
    ({"kitchen": object()}, InvalidInputError, "kitchen"),
])
def test_bad_input_is_a_typed_error_naming_the_parameter(belief, tools, kw, error, names):
    args = {"action": "pierce", "belief": belief, "rng": np.random.default_rng(0),
            **tools, **BUDGET, **kw}
    action, b = args.pop("action"), args.pop("belief")
    with pytest.raises(error, match=names):
        choose_probe_parameters(action, b, **args)


def test_diagnostics_agree_with_the_objective_and_check_the_truth(split_choice, belief, tools):
    d = probe_diagnostics("split", belief, split_choice.params, rng=np.random.default_rng(3),
                          n_objects=BUDGET["n_objects"], n_entropy=BUDGET["n_entropy"], **tools)
    assert set(d) == {"entropy_reduction", "truth_log_density_gain", "failed"}
    assert d["entropy_reduction"] == split_choice.score
    assert math.isfinite(d["truth_log_density_gain"]) and d["failed"] in (0, 1)
