"""Task actions in the kitchen: outcomes from the material model and the knife press."""

import copy

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.rewards import RewardTable
from beliefplan.sim.food.catalog import category_names, prototype_object
from beliefplan.sim.manipulation import TASK_ACTIONS, Mechanics, Outcome


@pytest.fixture(scope="module")
def expert():
    return RewardTable.load("expert")


def test_task_actions_match_the_expert_table(expert):
    assert set(TASK_ACTIONS) == set(expert.task_actions)
    for name, spec in TASK_ACTIONS.items():
        assert expert.action_subgoals[expert.action_index(name)] == spec.subgoal


@pytest.mark.parametrize("category", category_names(include_unseen=False))
def test_best_action_succeeds_and_worst_fails_on_prototypes(kitchen, expert, category):
    """The expert's best action for each subgoal succeeds on the category's prototype and
    the worst fails (where the expert rates them as success and failure)."""
    obj = prototype_object(category)
    for subgoal in expert.subgoals:
        actions = expert.actions_for(subgoal)
        r = np.array([float(expert.reward(a, obj.label[None])[0]) for a in actions])
        best, worst = actions[int(r.argmax())], actions[int(r.argmin())]
        if r.max() > 0:
            out = kitchen.execute(obj, best)
            assert out.success, f"{category}/{subgoal}: best {best} failed: {out.reason}"
        if r.min() < 0:
            out = kitchen.execute(obj, worst)
            assert not out.success, f"{category}/{subgoal}: worst {worst} succeeded"


@pytest.mark.slow
def test_every_training_subgoal_has_a_feasible_action_on_most_categories(kitchen, expert):
    feasible = 0
    cats = category_names(include_unseen=False)
    for c in cats:
        obj = prototype_object(c)
        for sg in expert.subgoals:
            feasible += any(kitchen.execute(obj, a).success for a in expert.actions_for(sg))
    # soft cream cheese can be neither flipped nor moved without damage
    assert feasible >= 4 * len(cats) - 2


def test_outcome_is_deterministic_and_leaves_the_object_alone(kitchen):
    obj = prototype_object("cheddar")
    before = copy.deepcopy(obj.state)
    a = kitchen.execute(obj, "cut_knife_fork")
    b = kitchen.execute(obj, "cut_knife_fork")
    assert isinstance(a, Outcome) and a == b
    assert obj.state == before
    assert a.details["press.press_force"] > 1.0


def test_reasons_name_the_failing_phase(kitchen):
    out = kitchen.execute(prototype_object("bread"), "move_gripper")
    assert not out.success and "too wide" in out.reason
    out = kitchen.execute(prototype_object("peeled_banana"), "flip_gripper")
    assert not out.success and "crush" in out.reason
    out = kitchen.execute(prototype_object("cream_cheese"), "move_spatula")
    assert not out.success and "stuck" in out.reason
    out = kitchen.execute(prototype_object("bread"), "cut_knife_fork")
    assert not out.success and "squash" in out.reason


def test_softer_food_is_crushed_by_a_lighter_grip():
    soft, firm = prototype_object("cheddar"), prototype_object("cheddar")
    soft.properties = soft.properties.copy()
    soft.properties[0] = 0.1
    assert (Mechanics(soft).grasp("move")["crush"]
            > Mechanics(firm).grasp("move")["crush"])


def test_bad_input_is_named(kitchen):
    with pytest.raises(UnknownNameError, match="cut_knife_fork"):
        kitchen.execute(prototype_object("apple"), "cut_with_laser")
    with pytest.raises(InvalidInputError, match="FoodObject"):
        kitchen.execute("apple", "move_gripper")


@pytest.mark.parametrize(("field", "value", "words"), [
    ("properties", np.array([0.5, 0.5, np.nan, 0.5, 0.5, 0.5]), "finite"),
    ("properties", np.array([0.5, 0.5, 0.5, 0.5, 0.5, -1.0]), r"\[0, 1\]"),
    ("properties", np.full(5, 0.5), "6 finite"),
    ("mass", 0.0, "mass"),
    ("shape", "torus", "shape"),
])
def test_unphysical_objects_are_refused_before_any_physics(kitchen, field, value, words):
    obj = prototype_object("cheddar")
    setattr(obj, field, value)
    for call in (lambda: kitchen.execute(obj, "move_gripper"),
                 lambda: kitchen.probe(obj, "pierce"),
                 lambda: kitchen.press_knife(obj, True)):
        with pytest.raises(InvalidInputError, match=words):
            call()


def test_non_string_actions_are_unknown_names(kitchen):
    obj = prototype_object("cheddar")
    with pytest.raises(UnknownNameError):
        kitchen.execute(obj, ["cut_saw"])
    with pytest.raises(UnknownNameError):
        kitchen.probe(obj, {})
    with pytest.raises(InvalidInputError, match="steady"):
        kitchen.press_knife(obj, "no")


def test_an_object_already_in_pieces_counts_as_split(kitchen):
    obj = prototype_object("apple")
    obj.state.pieces = 2
    assert kitchen.execute(obj, "split_hands").success
