"""Task specs: the built-in food and salad tasks, user specs by path, strict errors."""

import json
import pickle
from collections import Counter

import pytest

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.tasks import DATASET_TEST, TaskSpec, TaskSpecError, load_task, task_names


def test_builtin_names():
    assert {"food", "salad"} <= set(task_names())


def test_salad_is_the_papers_table_iii():
    spec = load_task("salad")
    assert spec.name == "salad" and spec.max_steps == 6
    assert spec.headline == "success" and spec.no_task_action == "failure"
    assert len(spec.trials) == 60
    assert Counter(s for _, s in spec.trials) == {"flip": 9, "move": 7, "split": 15, "cut": 29}
    cats = {c for c, _ in spec.trials}
    assert "tofu" in cats and {"tomato", "cucumber", "lettuce", "cheddar"} <= cats
    # a short prefix already mixes subgoals (small runs see every kind of task action)
    assert {s for _, s in spec.trials[:6]} == {"cut", "split", "flip", "move"}


def test_food_is_every_test_object_times_four_subgoals():
    spec = load_task("food")
    assert spec.max_steps == 3 and spec.uses_dataset_test
    assert spec.headline == "failure" and spec.no_task_action == "undecided"
    assert spec.subgoals == ("cut", "split", "flip", "move")
    base = spec.base_trials(("a", "b"))
    assert base == [(o, s) for o in ("a", "b") for s in spec.subgoals]


def _write(tmp_path, data, name="mine.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


GOOD = {"max_steps": 4, "headline": "success", "no_task_action": "failure",
        "trials": [{"category": "tomato", "subgoal": "cut"},
                   {"category": "tofu", "subgoal": "flip", "notes": "unseen"}]}


def test_user_spec_by_path(tmp_path):
    path = _write(tmp_path, GOOD)
    for ref in (path, str(path)):
        spec = load_task(ref)
        assert spec.name == "mine" and spec.trials == (("tomato", "cut"), ("tofu", "flip"))
        assert spec.source == str(path) and spec.all_subgoals == ("cut", "flip")
    assert load_task(spec) is spec
    cross = {**GOOD, "trials": None}
    del cross["trials"]
    cross.update(objects=["apple", "bread"], subgoals=["move", "cut"])
    spec = load_task(_write(tmp_path, cross, "cross.json"))
    assert spec.base_trials() == [("apple", "move"), ("apple", "cut"), ("bread", "move"),
                                  ("bread", "cut")]
    assert TaskSpec.from_dict({**cross, "objects": DATASET_TEST}).uses_dataset_test


@pytest.mark.parametrize("change, field, words", [
    ({"max_steps": 0}, "max_steps", "integer in [1, 100]"),
    ({"max_steps": True}, "max_steps", "integer"),
    ({"headline": "win"}, "headline", "success"),
    ({"no_task_action": None}, "no_task_action", "undecided"),
    ({"colour": "red"}, None, "unknown field 'colour'"),
    ({"trials": []}, "trials", "non-empty list"),
    ({"trials": [{"category": "durian", "subgoal": "cut"}]}, "trials[0].category",
     "unknown food category 'durian'"),
    ({"trials": [{"category": "tomato"}]}, "trials[0]", "missing the field 'subgoal'"),
    ({"trials": [{"category": "tomato", "subgoal": ""}]}, "trials[0].subgoal", "non-empty"),
    ({"trials": ["tomato"]}, "trials[0]", "JSON object"),
    ({"objects": "dataset_test", "subgoals": ["cut"]}, None, "not both"),
])
def test_bad_spec_names_file_and_field(tmp_path, change, field, words):
    path = _write(tmp_path, {**GOOD, **change})
    with pytest.raises(TaskSpecError) as info:
        load_task(path)
    msg = str(info.value)
    assert str(path) in msg and words in msg
    assert info.value.field == field
    if field is not None:
        assert repr(field) in msg
    assert isinstance(info.value, InvalidInputError) and isinstance(info.value, ValueError)


@pytest.mark.parametrize("change, field, words", [
    ({"objects": "everything"}, "objects", "dataset_test"),
    ({"objects": ["apple", "durian"]}, "objects[1]", "durian"),
    ({"subgoals": ["cut", "cut"]}, "subgoals", "duplicate subgoal 'cut'"),
    ({"subgoals": []}, "subgoals", "non-empty list"),
])
def test_bad_cross_spec(tmp_path, change, field, words):
    data = {k: v for k, v in GOOD.items() if k != "trials"}
    data.update({"objects": ["apple"], "subgoals": ["cut"], **change})
    with pytest.raises(TaskSpecError, match=words) as info:
        load_task(_write(tmp_path, data))
    assert info.value.field == field


def test_neither_trials_nor_objects(tmp_path):
    data = {k: v for k, v in GOOD.items() if k != "trials"}
    with pytest.raises(TaskSpecError, match="neither"):
        load_task(_write(tmp_path, data))
    with pytest.raises(TaskSpecError, match="missing the field 'subgoals'"):
        load_task(_write(tmp_path, {**data, "objects": ["apple"]}))


def test_duplicate_key_and_syntax_error_and_missing_file(tmp_path):
    dup = '{"max_steps": 3, "max_steps": 4, "headline": "success", ' \
          '"no_task_action": "failure", "trials": [{"category": "apple", "subgoal": "cut"}]}'
    with pytest.raises(TaskSpecError, match="duplicate key 'max_steps'"):
        load_task(_write(tmp_path, dup))
    with pytest.raises(TaskSpecError, match="line 3") as info:
        load_task(_write(tmp_path, '{\n"max_steps": 3,\n oops\n}'))
    assert info.value.line == 3
    with pytest.raises(TaskSpecError, match="cannot read"):
        load_task(tmp_path / "absent.json")
    with pytest.raises(TaskSpecError, match="missing the field 'max_steps'"):
        load_task(_write(tmp_path, {k: v for k, v in GOOD.items() if k != "max_steps"}))


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(UnknownNameError) as info:
        load_task("picnic")
    assert "food" in str(info.value) and "salad" in str(info.value)
    with pytest.raises(InvalidInputError):
        load_task(42)


def test_errors_pickle_for_worker_processes(tmp_path):
    err = TaskSpecError("f.json", "trials[0]", "bad", line=2)
    back = pickle.loads(pickle.dumps(err))
    assert str(back) == str(err) and back.field == "trials[0]"


def test_a_spec_may_name_the_foods_of_a_users_catalog(tmp_path):
    from pathlib import Path

    from beliefplan.sim.food.catalogs import Catalog

    examples = Path(__file__).resolve().parents[2] / "docs" / "examples"
    catalog = Catalog.load(examples / "soft_cheese.json")
    spec = load_task(examples / "soft_cheese_task.json", catalog=catalog)
    assert spec.objects == ("soft_cheese", "cheddar", "cream_cheese")
    # by the catalog's path too, and as explicit trials
    data = {**GOOD, "trials": [{"category": "soft_cheese", "subgoal": "cut"}]}
    path = _write(tmp_path, data)
    assert load_task(path, catalog=examples / "soft_cheese.json").trials == (
        ("soft_cheese", "cut"),)
    # without the catalog the new food is unknown, and the message says where it lives
    with pytest.raises(TaskSpecError) as err:
        load_task(path)
    assert err.value.field == "trials[0].category" and "--catalog FILE" in str(err.value)
    # a spec built before is checked against the catalog it is run with
    built = TaskSpec.from_dict(data, catalog=catalog)
    assert load_task(built, catalog=catalog) is built
    with pytest.raises(TaskSpecError, match="soft_cheese") as err:
        load_task(built, catalog=Catalog.builtin())
    assert err.value.field == "trials[0].category"
    with pytest.raises(TaskSpecError) as err:
        load_task(spec, catalog=Catalog.builtin())
    assert err.value.field == "objects[0]"
