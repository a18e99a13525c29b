"""Reward tables: file format, loading, interpolation, the built-in expert table."""

import copy
import json
import pickle
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.runner import observable_table
from beliefplan.properties import PROPERTIES
from beliefplan.rewards import (
    BUILTIN_TABLES,
    MAX_ABS_REWARD,
    RewardFileError,
    RewardTable,
    UnknownRewardTableError,
    UnknownSubgoalError,
    load_table,
)
from beliefplan.sim.food.catalog import category_names, label_matrix

SUBGOAL_ACTIONS = {
    "cut": ("cut_knife_fork", "cut_saw", "cut_knife_gripper"),
    "split": ("split_forks", "split_hands", "split_knife_lever"),
    "flip": ("flip_spatula", "flip_gripper"),
    "move": ("move_spatula", "move_gripper"),
}
INFO = ("pierce", "split", "bend", "cut")


@pytest.fixture(scope="module")
def expert():
    return RewardTable.load("expert")


@pytest.fixture(scope="module")
def expert_dict(expert):
    return expert.to_dict()


def _write(tmp_path, data, name="table.json"):
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data, indent=2))
    return path


def _train_idx(table):
    return [table.category_index(c) for c in category_names(include_unseen=False)]


# ------------------------------------------------------------------------------ loading
def test_load_by_name_and_path(expert, tmp_path):
    assert "expert" in BUILTIN_TABLES
    assert load_table("expert").actions == expert.actions
    path = expert.save(tmp_path / "copy.json")
    for arg in (path, str(path)):
        t = RewardTable.load(arg)
        assert t.actions == expert.actions and t.categories == expert.categories
        np.testing.assert_array_equal(t.rewards, expert.rewards)


def test_round_trip_save_load(expert, tmp_path):
    edited = expert.with_rewards("cut_saw", {"tomato": 0.123456789012345})
    t = RewardTable.load(edited.save(tmp_path / "t.json"))
    np.testing.assert_array_equal(t.rewards, edited.rewards)  # floats written exactly
    np.testing.assert_array_equal(t.prototypes, edited.prototypes)
    assert (t.name, t.kinds, t.action_subgoals, t.k, t.power) == (
        edited.name, edited.kinds, edited.action_subgoals, edited.k, edited.power)
    assert dict(t.notes) == dict(edited.notes) and t.table_notes == edited.table_notes
    assert t.to_dict() == edited.to_dict()


def test_pickle_round_trip(expert):
    t = pickle.loads(pickle.dumps(expert))
    np.testing.assert_array_equal(t.rewards, expert.rewards)
    assert t.actions == expert.actions


def test_minimal_file_defaults(tmp_path):
    data = {"categories": {"a": [0] * 6, "b": [1] * 6},
            "actions": {"go": {"kind": "task", "subgoal": "move", "rewards": {"a": 1, "b": 0}}}}
    t = RewardTable.load(_write(tmp_path, data, "mine.json"))
    assert t.name == "mine" and t.k == 2 and t.power == 2.0  # k clipped to K
    assert t.subgoals == ("move",) and t.info_actions == ()


# --------------------------------------------------------------------------- interpolation
def test_reward_at_prototype_is_exact(expert):
    for a in expert.actions:
        row = expert.rewards[expert.action_index(a)]
        got = expert.reward(a, expert.prototypes)
        np.testing.assert_array_equal(got, row)
        for c, r in zip(expert.categories, row, strict=True):
            assert expert.reward(a, expert.prototypes[expert.category_index(c)]) == r


def test_interpolation_between_two_prototypes(expert):
    # bread and soft bun are each other's nearest neighbours; with k = 2 every point of the
    # segment between them interpolates between just these two
    t2 = RewardTable.from_dict({**expert.to_dict(), "interpolation": {"k": 2, "power": 2.0}})
    i, j = expert.category_index("bread"), expert.category_index("soft_bun")
    s = np.linspace(0.05, 0.95, 19)[:, None]
    y = (1 - s) * expert.prototypes[i] + s * expert.prototypes[j]
    r_all = t2.rewards_all(y)
    lo = np.minimum(t2.rewards[:, i], t2.rewards[:, j])
    hi = np.maximum(t2.rewards[:, i], t2.rewards[:, j])
    assert np.all((r_all >= lo - 1e-12) & (r_all <= hi + 1e-12))
    # with the expert's k = 3 the segment still stays within each action's range and
    # close to an end's reward near that end
    for a in expert.actions:
        row = expert.rewards[expert.action_index(a)]
        r = expert.reward(a, y)
        assert np.all((r >= row.min() - 1e-12) & (r <= row.max() + 1e-12))
        near_i = 0.999 * expert.prototypes[i] + 0.001 * expert.prototypes[j]
        assert abs(expert.reward(a, near_i) - row[i]) < 1e-3


def test_two_prototype_interpolation_lies_between():
    t = RewardTable("two", ["a", "b"], [[0.0] * 6, [1.0] * 6], ["x"], ["task"], ["cut"],
                    [[-0.5, 0.7]], k=2, power=2.0)
    s = np.linspace(0, 1, 41)[:, None]
    r = t.reward("x", s * np.ones(6))
    assert r[0] == -0.5 and r[-1] == 0.7
    assert np.all((r >= -0.5) & (r <= 0.7))
    assert np.all(np.diff(r) > 0)  # monotone along the segment
    assert r[20] == pytest.approx(0.1)  # midpoint: equal weights


def test_vectorized_shapes_and_rewards_all_equals_stacked(expert, rng):
    y = rng.uniform(0, 1, size=(257, 6))
    assert expert.reward("cut_saw", y).shape == (257,)
    assert isinstance(expert.reward("cut_saw", y[0]), float)
    all_ = expert.rewards_all(y)
    assert all_.shape == (257, len(expert.actions))
    stacked = np.stack([expert.reward(a, y) for a in expert.actions], axis=1)
    np.testing.assert_allclose(all_, stacked, rtol=0, atol=1e-14)
    assert expert.rewards_all(y[3]).shape == (len(expert.actions),)
    np.testing.assert_allclose(expert.rewards_all(y[3]), all_[3], rtol=0, atol=1e-14)


def test_points_outside_unit_cube_are_allowed(expert):
    # Gaussian belief samples can leave [0, 1]^6; the interpolation stays a convex combination
    r = expert.rewards_all(np.array([[-0.3, 1.2, 0.5, 0.5, 1.5, -0.1]]))
    assert np.all(np.isfinite(r))


@settings(max_examples=60, deadline=None, derandomize=True)
@given(y=arrays(np.float64, (5, 6), elements=st.floats(0.0, 1.0)),
       a=st.integers(0, 13))
def test_rewards_within_table_range(y, a):
    table = RewardTable.load("expert")
    action = table.actions[a]
    row = table.rewards[a]
    r = table.reward(action, y)
    assert np.all(r >= row.min() - 1e-12) and np.all(r <= row.max() + 1e-12)


# --------------------------------------------------------------------------- the expert
def test_expert_covers_catalog_and_actions(expert):
    # the experts labelled the training categories only: tofu, never seen, has no column
    assert expert.categories == category_names(include_unseen=False)
    assert "tofu" not in expert.categories
    np.testing.assert_array_equal(expert.prototypes, label_matrix(expert.categories))
    assert expert.info_actions == INFO
    assert expert.subgoals == tuple(SUBGOAL_ACTIONS)
    for s, acts in SUBGOAL_ACTIONS.items():
        assert expert.actions_for(s) == acts
    assert len(expert.actions) == 14
    assert np.all(np.abs(expert.rewards) <= 1.0)
    assert set(expert.notes) == set(expert.actions)


def test_expert_subgoals_have_clear_best_and_worst(expert):
    for s in expert.subgoals:
        rows = expert.rewards[[expert.action_index(a) for a in expert.actions_for(s)]]
        for c in category_names(include_unseen=False):
            col = rows[:, expert.category_index(c)]
            assert col.max() - col.min() >= 0.3 - 1e-12, (s, c)
            assert np.sum(col == col.max()) == 1 and np.sum(col == col.min()) == 1, (s, c)


@pytest.mark.parametrize(("category", "subgoal", "best", "worst"), [
    ("bread", "cut", "cut_saw", "cut_knife_fork"),
    ("soft_bun", "cut", "cut_saw", "cut_knife_fork"),
    ("apple", "cut", "cut_knife_fork", None),
    ("cucumber", "cut", "cut_knife_fork", None),
    ("cream_cheese", "flip", None, "flip_spatula"),
    ("cream_cheese", "move", None, "move_spatula"),
    ("peeled_banana", "flip", None, "flip_gripper"),
    ("peeled_banana", "move", None, "move_gripper"),
])
def test_expert_food_knowledge(expert, category, subgoal, best, worst):
    acts = expert.actions_for(subgoal)
    col = expert.rewards[[expert.action_index(a) for a in acts], expert.category_index(category)]
    if best:
        assert acts[int(np.argmax(col))] == best
    if worst:
        assert acts[int(np.argmin(col))] == worst


def test_expert_info_rewards_make_an_unsure_robot_look_first(expert):
    train = _train_idx(expert)
    info = [expert.action_index(a) for a in expert.info_actions]
    # uniform prior over the training categories: every info action beats acting blindly
    blind = max(expert.rewards[[expert.action_index(a) for a in expert.actions_for(s)]]
                [:, train].mean(1).max() for s in expert.subgoals)
    looking = expert.rewards[info][:, train].mean(1)
    assert 0.1 <= looking.min() - blind <= 0.3
    # ... and a sure robot acts: the best task action beats every info action on each category
    # where the subgoal is feasible (soft cream cheese can be neither flipped nor moved)
    for s in expert.subgoals:
        best = expert.rewards[[expert.action_index(a) for a in expert.actions_for(s)]].max(0)
        feasible = best > 0
        assert feasible.sum() >= len(best) - 1, s
        assert np.all(best[feasible] > expert.rewards[info].max(0)[feasible]), s
    # probes that damage an object are worth less on it
    for action, damaged in (("pierce", "tomato"), ("pierce", "apple"), ("bend", "apple"),
                            ("split", "cream_cheese")):
        row = expert.rewards[expert.action_index(action)]
        assert row[expert.category_index(damaged)] < np.median(row)


# ----------------------------------------------------------------------------- errors
def _broken(expert_dict, edit):
    data = copy.deepcopy(expert_dict)
    edit(data)
    return data


@pytest.mark.parametrize(("edit", "field", "words"), [
    (lambda d: d["actions"]["cut_saw"]["rewards"].pop("bread"),
     "actions.cut_saw.rewards", "bread"),
    (lambda d: d["categories"]["apple"].pop(), "categories.apple", "6"),
    (lambda d: d["actions"]["bend"].update(kind="probe"), "actions.bend.kind", "probe"),
    (lambda d: d["actions"]["flip_gripper"].update(subgoal=None),
     "actions.flip_gripper.subgoal", "string"),
    (lambda d: d["actions"]["pierce"].update(subgoal="cut"), "actions.pierce.subgoal", "null"),
    (lambda d: d["actions"]["move_gripper"]["rewards"].update(pizza=0.1),
     "actions.move_gripper.rewards", "pizza"),
    (lambda d: d["actions"]["move_gripper"]["rewards"].update(bread="high"),
     "actions.move_gripper.rewards.bread", "number"),
    (lambda d: d["actions"]["move_gripper"]["rewards"].update(bread=True),
     "actions.move_gripper.rewards.bread", "number"),
    (lambda d: d["actions"]["cut"].pop("rewards"), "actions.cut", "rewards"),
    (lambda d: d["actions"]["cut"].update(reward={}), "actions.cut", "reward"),
    (lambda d: d.pop("categories"), None, "categories"),
    (lambda d: d.update(interpolation={"k": 0}), "interpolation.k", ">= 1"),
    (lambda d: d.update(interpolation={"power": -1}), "interpolation.power", "> 0"),
])
def test_malformed_file_names_file_and_field(expert_dict, tmp_path, edit, field, words):
    path = _write(tmp_path, _broken(expert_dict, edit))
    with pytest.raises(InvalidInputError) as err:
        RewardTable.load(path)
    assert isinstance(err.value, RewardFileError)
    msg = str(err.value)
    assert str(path) in msg and words in msg
    assert err.value.field == field
    if field:
        assert repr(field) in msg


def test_non_finite_number_is_rejected(expert_dict, tmp_path):
    text = json.dumps(expert_dict, indent=2).replace('"bagel": 0.9', '"bagel": NaN', 1)
    with pytest.raises(RewardFileError, match="finite") as err:
        RewardTable.load(_write(tmp_path, text))
    assert err.value.field == "actions.cut_saw.rewards.bagel"


def test_duplicate_key_is_rejected(expert_dict, tmp_path):
    text = json.dumps(expert_dict, indent=2).replace(
        '"bagel": 0.9,', '"bagel": 0.9,\n        "bagel": 0.1,', 1)
    with pytest.raises(RewardFileError, match="duplicate key 'bagel'") as err:
        RewardTable.load(_write(tmp_path, text))
    assert err.value.field == "actions.cut_saw.rewards"


def test_bad_json_names_the_line(tmp_path):
    text = '{\n  "name": "x",\n  "categories": {\n    "a": [0, 0, 0, 0, 0, 0],,\n  }\n}\n'
    path = _write(tmp_path, text)
    with pytest.raises(InvalidInputError) as err:
        RewardTable.load(path)
    assert err.value.line == 4
    assert str(path) in str(err.value) and "line 4" in str(err.value)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.json"
    with pytest.raises(InvalidInputError, match=r"nope\.json"):
        RewardTable.load(path)


def test_notes_and_underscore_keys_are_ignored(expert_dict, tmp_path):
    data = copy.deepcopy(expert_dict)
    data["_comment"] = "for humans"
    data["actions"]["_disabled_action"] = {"anything": 1}
    data["actions"]["cut_saw"]["_why"] = "because"
    data["categories"]["_note"] = "prototypes from the catalog"
    data["actions"]["cut_saw"]["rewards"]["_src"] = "expert"
    t = RewardTable.load(_write(tmp_path, data))
    assert t.actions == tuple(expert_dict["actions"])
    assert t.categories == tuple(expert_dict["categories"])


def test_unknown_names(expert):
    with pytest.raises(UnknownNameError) as err:
        expert.reward("juggle", np.zeros(6))
    assert "juggle" in str(err.value) and all(a in str(err.value) for a in expert.actions)
    assert isinstance(err.value, KeyError)
    with pytest.raises(UnknownNameError, match="expert"):
        RewardTable.load("experts")
    with pytest.raises(UnknownNameError, match="cut, split, flip, move"):
        expert.actions_for("stir")
    with pytest.raises(UnknownNameError, match="tomato"):
        expert.with_rewards("cut_saw", {"pizza": 0.0})
    with pytest.raises(UnknownNameError, match="cut_saw"):
        expert.with_rewards("saw", {"bread": 0.0})


def test_bad_y(expert):
    with pytest.raises(InvalidInputError, match="shape"):
        expert.reward("cut_saw", np.zeros((3, 5)))
    with pytest.raises(InvalidInputError, match="NaN"):
        expert.rewards_all(np.full(6, np.nan))


# --------------------------------------------------------------------------- immutability
def test_immutable(expert):
    with pytest.raises(ValueError):
        expert.rewards[0, 0] = 5.0
    with pytest.raises(ValueError):
        expert.prototypes[0, 0] = 5.0
    with pytest.raises(AttributeError):
        expert.rewards = np.zeros_like(expert.rewards)
    with pytest.raises(AttributeError):
        expert.k = 1
    with pytest.raises(TypeError):
        expert.notes["cut_saw"] = "x"
    assert isinstance(expert.categories, tuple) and isinstance(expert.actions, tuple)


def test_with_rewards_returns_modified_copy(expert):
    before = expert.rewards.copy()
    t = expert.with_rewards("cut_saw", {"bread": -1.0})
    assert t.rewards[t.action_index("cut_saw"), t.category_index("bread")] == -1.0
    np.testing.assert_array_equal(expert.rewards, before)
    row = np.linspace(-1, 1, len(expert.categories))
    t2 = expert.with_rewards("bend", row)
    np.testing.assert_array_equal(t2.rewards[t2.action_index("bend")], row)
    assert t2.reward("bend", expert.prototypes[0]) == row[0]
    with pytest.raises(InvalidInputError, match="shape"):
        expert.with_rewards("bend", row[:-1])
    with pytest.raises(InvalidInputError, match="finite"):
        expert.with_rewards("bend", {"tomato": float("inf")})


def test_interpolation_stays_finite_for_extreme_powers_and_distances():
    from beliefplan.rewards import load_table

    base = load_table("expert")
    steep = RewardTable.from_dict({**base.to_dict(), "interpolation": {"k": 3, "power": 400.0}})
    near = base.prototypes[0] + 1.3e-12
    far = base.prototypes[0] + 5.0
    for table in (base, steep):
        out = table.rewards_all(np.stack([near, far, np.full(6, 1e150)]))
        assert np.all(np.isfinite(out))
        row = table.rewards
        assert np.all(out >= row.min(axis=1) - 1e-12) and np.all(out <= row.max(axis=1) + 1e-12)


# ---------------------------------------------------------------------- value ranges
def _first_nonzero_field(table):
    i, j = np.argwhere(table.rewards != 0)[0]
    return f"actions.{table.actions[i]}.rewards.{table.categories[j]}", float(table.rewards[i, j])


def test_overflowing_rewards_are_refused_at_load(expert, expert_dict, tmp_path):
    # every reward times 1e307: finite, but two of them summed overflow
    data = copy.deepcopy(expert_dict)
    for spec in data["actions"].values():
        spec["rewards"] = {c: r * 1e307 for c, r in spec["rewards"].items()}
    path = _write(tmp_path, data)
    field, r = _first_nonzero_field(expert)
    expected = (f"reward table {path}, field {field!r}: expected the reward of action "
                f"{field.split('.')[1]!r} on category {field.split('.')[3]!r} to be a finite "
                f"number with |r| <= 1e+06, got {r * 1e307!r}")
    with pytest.raises(RewardFileError) as err:
        RewardTable.load(path)
    assert str(err.value) == expected and err.value.field == field
    assert isinstance(err.value, InvalidInputError) and "\n" not in str(err.value)
    with pytest.raises(RewardFileError) as err:
        RewardTable.from_dict(data, source="mine")
    assert str(err.value) == expected.replace(str(path), "mine")
    # the constructor, which every table goes through, names the table when no source is known
    with pytest.raises(RewardFileError, match=r"^reward table 'expert', field .*1e\+06"):
        RewardTable("expert", expert.categories, expert.prototypes, expert.actions,
                    expert.kinds, expert.action_subgoals, expert.rewards * 1e307)
    with pytest.raises(RewardFileError, match=r"field 'actions\.cut_saw\.rewards\.bread'"):
        expert.with_rewards("cut_saw", {"bread": 1e307})


def test_rewards_at_the_bound_are_accepted_and_interpolate_without_overflow(expert):
    assert MAX_ABS_REWARD == 1e6
    sign = np.where(np.arange(expert.rewards.size).reshape(expert.rewards.shape) % 2, 1, -1)
    big = RewardTable("big", expert.categories, expert.prototypes, expert.actions,
                      expert.kinds, expert.action_subgoals, sign * MAX_ABS_REWARD)
    y = np.concatenate([expert.prototypes + 1.3e-12, np.full((1, 6), 1e150),
                        np.random.default_rng(0).uniform(-2, 3, (50, 6))])
    with np.errstate(all="raise"):  # no overflow anywhere on the way
        out = big.rewards_all(y)
    assert np.all(np.abs(out) <= MAX_ABS_REWARD * (1 + 1e-12))
    just_over = np.nextafter(MAX_ABS_REWARD, np.inf)
    with pytest.raises(RewardFileError, match="1e\\+06"):
        big.with_rewards("cut_saw", {"bread": just_over})


@settings(max_examples=40, deadline=None, derandomize=True)
@given(rewards=arrays(np.float64, (3, 4),
                      elements=st.floats(-MAX_ABS_REWARD, MAX_ABS_REWARD)),
       y=arrays(np.float64, (4, 6), elements=st.floats(-1e6, 1e6)))
def test_any_accepted_table_interpolates_finitely(rewards, y):
    protos = np.array([[0.0] * 6, [1.0] * 6, [0.5] * 6, [0.2, 0.8, 0.1, 0.9, 0.3, 0.7]])
    t = RewardTable("t", "abcd", protos, ["x", "y", "z"], ["task"] * 3, ["cut"] * 3, rewards)
    out = t.rewards_all(y)
    assert np.all(np.isfinite(out))
    # rounding of a convex combination; subnormal rewards (5e-324) may underflow to 0
    tol = 1e-12 * np.abs(rewards).max(1) + 1e-300
    assert np.all((out >= rewards.min(1) - tol) & (out <= rewards.max(1) + tol))


@pytest.mark.parametrize("value", [1.5, -0.1, 1e307])
def test_prototype_outside_unit_interval_is_refused(expert, expert_dict, tmp_path, value):
    data = copy.deepcopy(expert_dict)
    data["categories"]["apple"][2] = value
    path = _write(tmp_path, data)
    with pytest.raises(RewardFileError) as err:
        RewardTable.load(path)
    assert str(err.value) == (f"reward table {path}, field 'categories.apple[2]': expected "
                              f"property {PROPERTIES[2]!r} of category 'apple' in [0, 1], "
                              f"got {value!r}")
    assert err.value.field == "categories.apple[2]"
    protos = np.array(expert.prototypes)
    protos[expert.category_index("apple"), 2] = value
    with pytest.raises(InvalidInputError, match=r"'elasticity' of category 'apple'"):
        RewardTable("x", expert.categories, protos, expert.actions, expert.kinds,
                    expert.action_subgoals, expert.rewards)


# ------------------------------------------------------------------ names in errors
def test_missing_subgoal_names_the_table_and_its_subgoals(expert_dict, tmp_path):
    data = copy.deepcopy(expert_dict)
    data["name"] = "no_flip"
    for a in SUBGOAL_ACTIONS["flip"]:
        del data["actions"][a]
    path = _write(tmp_path, data)
    table = RewardTable.load(path)
    with pytest.raises(UnknownSubgoalError) as err:
        table.actions_for("flip")
    assert str(err.value) == (f"reward table 'no_flip' ({path}) has no task action for "
                              "subgoal 'flip'; its subgoals: cut, split, move")
    # still an unknown name (a KeyError) with the known ones, also across processes
    assert isinstance(err.value, UnknownNameError) and isinstance(err.value, KeyError)
    assert (err.value.name, err.value.known) == ("flip", ("cut", "split", "move"))
    again = pickle.loads(pickle.dumps(err.value))
    assert type(again) is UnknownSubgoalError and str(again) == str(err.value)
    # the source survives editing and pickling; a table built in code is named alone
    assert pickle.loads(pickle.dumps(table.with_rewards("cut_saw", {"bread": 0.0}))).label \
        == f"'no_flip' ({path})"
    bare = RewardTable("bare", ["a"], [[0.0] * 6], ["go"], ["task"], ["move"], [[1.0]])
    with pytest.raises(UnknownSubgoalError, match=r"^reward table 'bare' has no .*: move$"):
        pickle.loads(pickle.dumps(bare)).actions_for("flip")


def test_unknown_table_name_lists_built_in_names(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(UnknownRewardTableError) as err:
        RewardTable.load("expertt")
    assert str(err.value) == ("no built-in reward table 'expertt' (built-in: "
                              f"{', '.join(BUILTIN_TABLES)}) and no such file")
    assert isinstance(err.value, UnknownNameError) and err.value.known == tuple(BUILTIN_TABLES)
    assert str(pickle.loads(pickle.dumps(err.value))) == str(err.value)
    # a path-like string that names no file: a file error, and the built-in names too
    with pytest.raises(RewardFileError) as err:
        RewardTable.load("expertt.json")
    assert str(err.value) == ("reward table expertt.json: no such file, and no built-in "
                              "table of that name (built-in: expert)")
    # an existing file of that name still loads
    RewardTable.load("expert").save(tmp_path / "expertt")
    assert RewardTable.load("expertt").actions == RewardTable.load("expert").actions


# ---------------------------------------------------- what the perceiver can observe
def test_unobservable_info_action_is_dropped_with_a_warning(expert_dict):
    data = copy.deepcopy(expert_dict)
    data["actions"]["sniff"] = {"kind": "info", "subgoal": None,
                                "rewards": dict.fromkeys(data["categories"], 0.2)}
    table = RewardTable.from_dict(data, source="sniffing.json")
    fitted_on = list(INFO)  # what a perceiver fitted on the kitchen's probes would list
    with pytest.warns(UserWarning) as record:
        seen = observable_table(table, fitted_on)
    assert len(record) == 1
    assert str(record[0].message) == (
        "reward table 'expert' (sniffing.json): dropping the info action(s) sniff, which the "
        "perceiver cannot observe (it was fitted on pierce, split, bend, cut)")
    assert record[0].filename == __file__  # stacklevel: points at the caller
    assert seen.info_actions == INFO and "sniff" not in seen.actions
    assert seen.task_actions == table.task_actions
    np.testing.assert_array_equal(seen.rewards, table.rewards[:-1])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert observable_table(seen, fitted_on) is seen  # nothing to drop: no warning
    with pytest.raises(InvalidInputError, match="observes none"):
        observable_table(table, ["squeeze"])
