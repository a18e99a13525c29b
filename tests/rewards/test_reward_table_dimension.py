"""Reward tables over property spaces of their own: any dimension d >= 1, with units."""

import json
import pickle

import numpy as np
import pytest

from beliefplan.errors import FileFieldError, InvalidInputError
from beliefplan.properties import DEFAULT_SPACE, PropertySpace
from beliefplan.rewards import RewardFileError, RewardTable
from beliefplan.rewards.calibrate import calibration_targets
from beliefplan.rewards.learned import learn_table

SPACE = PropertySpace(["break_force", "stiffness"], low=[0.0, 0.0], high=[40.0, 1.0],
                      units=["N", ""])


def table_dict(protos=None, properties=None):
    """A 2-D table in newtons and a unitless stiffness: categories A, B, C."""
    return {
        "name": "forces",
        "properties": SPACE.to_dict() if properties is None else properties,
        "categories": protos or {"A": [10.0, 0.2], "B": [30.0, 0.8], "C": [20.0, 0.9]},
        "actions": {
            "pierce": {"kind": "info", "subgoal": None,
                       "rewards": {"A": 0.1, "B": 0.1, "C": 0.1}},
            "cut_knife": {"kind": "task", "subgoal": "cut",
                          "rewards": {"A": 1.0, "B": -1.0, "C": 0.0}},
        },
        "interpolation": {"k": 3, "power": 2.0},
    }


def _write(tmp_path, data, name="forces.json"):
    path = tmp_path / name
    path.write_text(json.dumps(data, indent=2))
    return path


def test_custom_space_loads_from_a_file_and_interpolates_in_normalized_units(tmp_path):
    table = RewardTable.load(_write(tmp_path, table_dict()))
    assert table.properties == SPACE and table.properties.units == ("N", "")
    assert table.prototypes.shape == (3, 2)
    np.testing.assert_array_equal(table.prototypes[0], [10.0, 0.2])  # kept in newtons
    # y = (20 N, 0.2): normalized (0.5, 0.2); prototypes (0.25, 0.2), (0.75, 0.8), (0.5, 0.9)
    # squared distances 0.0625, 0.0625 + 0.36 = 0.4225, 0.49; weights 1 / d^2 (power 2)
    wa, wb, wc = 1 / 0.0625, 1 / 0.4225, 1 / 0.49
    expected = (wa * 1.0 + wb * -1.0 + wc * 0.0) / (wa + wb + wc)
    assert table.reward("cut_knife", [20.0, 0.2]) == pytest.approx(expected, rel=1e-12)
    # in raw units C (distance 0.7) would dominate A and B (distance 10): not what we want
    assert expected > 0.6
    np.testing.assert_allclose(table.interpolation_weights([[20.0, 0.2]])[0],
                               np.array([wa, wb, wc]) / (wa + wb + wc), rtol=1e-12)
    # exact at a prototype, and vectorized over (n, d)
    assert table.reward("cut_knife", [30.0, 0.8]) == -1.0
    out = table.rewards_all(np.array([[10.0, 0.2], [20.0, 0.9]]))
    np.testing.assert_array_equal(out, [[0.1, 1.0], [0.1, 0.0]])


def test_custom_space_round_trips_through_save_dict_and_pickle(tmp_path):
    table = RewardTable.from_dict(table_dict())
    assert table.to_dict()["properties"] == SPACE.to_dict()
    again = RewardTable.load(table.save(tmp_path / "again.json"))
    assert again.properties == SPACE
    np.testing.assert_array_equal(again.prototypes, table.prototypes)
    clone = pickle.loads(pickle.dumps(table))
    assert clone.properties == SPACE
    assert clone.with_rewards("pierce", [0.2, 0.2, 0.2]).properties == SPACE
    assert table.without_categories(["C"]).properties == SPACE


def test_default_tables_keep_their_format():
    expert = RewardTable.load("expert")
    assert expert.properties is DEFAULT_SPACE
    assert "properties" not in expert.to_dict()  # files without the entry stay as they are
    explicit = RewardTable(expert.name, expert.categories, expert.prototypes, expert.actions,
                           expert.kinds, expert.action_subgoals, expert.rewards,
                           k=expert.k, power=expert.power, properties=DEFAULT_SPACE)
    y = np.random.default_rng(0).uniform(-0.2, 1.2, (50, 6))
    np.testing.assert_array_equal(explicit.rewards_all(y), expert.rewards_all(y))


def test_a_table_built_in_python_with_a_space():
    force = PropertySpace(["break_force"], low=0.0, high=40.0, units="N")
    table = RewardTable("one", ["soft", "hard"], [[5.0], [35.0]], ["pierce", "cut"],
                        ["info", "task"], [None, "cut"], [[0.0, 0.0], [1.0, -1.0]],
                        properties=force)
    assert table.properties.dim == 1
    # 1-D: weights 1/d^2 to both prototypes, d in units of the 40 N range
    assert table.reward("cut", [20.0]) == pytest.approx(0.0, abs=1e-15)  # half-way
    y = np.array([[8.0]])
    ws, wh = 1 / ((8 - 5) / 40) ** 2, 1 / ((35 - 8) / 40) ** 2
    assert table.reward("cut", y)[0] == pytest.approx((ws - wh) / (ws + wh), rel=1e-12)
    with pytest.raises(InvalidInputError, match=r"d = 2.*break_force.*d = 1"):
        RewardTable("bad", ["a"], [[1.0, 2.0]], ["cut"], ["task"], ["cut"], [[1.0]],
                    properties=force)
    # without a space, another d is a unitless unit cube
    plain = RewardTable("plain", ["a", "b"], [[0.1, 0.1], [0.9, 0.9]], ["cut"], ["task"],
                        ["cut"], [[1.0, -1.0]])
    assert plain.properties.dim == 2 and plain.properties.high.tolist() == [1.0, 1.0]


def test_a_query_of_another_dimension_names_both():
    table = RewardTable.from_dict(table_dict())
    with pytest.raises(InvalidInputError, match=r"d = 6 .*d = 2.*break_force"):
        table.rewards_all(np.zeros((4, 6)))
    with pytest.raises(InvalidInputError, match=r"d = 6 .*d = 2"):
        table.reward("cut_knife", np.zeros(6))
    with pytest.raises(InvalidInputError, match=r"d = 2 .*d = 6"):
        RewardTable.load("expert").rewards_all(np.zeros((3, 2)))


def test_a_prototype_outside_the_bounds_names_the_field(tmp_path):
    bad = table_dict({"A": [10.0, 0.2], "B": [45.0, 0.8], "C": [20.0, 0.9]})
    path = _write(tmp_path, bad)
    with pytest.raises(FileFieldError) as err:
        RewardTable.load(path)
    e = err.value
    assert isinstance(e, RewardFileError) and e.field == "categories.B[0]"
    assert str(path) in str(e) and "'break_force'" in str(e) and "[0, 40] N" in str(e)
    assert "45.0" in str(e)
    # the same in Python, naming the table
    with pytest.raises(RewardFileError, match=r"categories\.B\[0\]"):
        RewardTable("x", ["A", "B"], [[1.0, 0.5], [45.0, 0.5]], ["cut"], ["task"], ["cut"],
                    [[1.0, 0.0]], properties=SPACE)


@pytest.mark.parametrize(
    "properties, field, match",
    [
        ({"names": "break_force"}, "properties.names", "list"),
        ({"names": ["f", "s"], "low": [0, True]}, "properties.low[1]", "number"),
        ({"names": ["f", "s"], "high": [40, 0]}, "properties", "low .* must be below high"),
        ({"names": ["f", "s"], "units": [1, 2]}, "properties.units", "unit strings"),
        ({"names": ["f", "s"], "scale": 2}, "properties", "unknown field 'scale'"),
        ({"low": 0}, "properties", "missing the field 'names'"),
    ],
)
def test_a_malformed_properties_entry_names_the_field(tmp_path, properties, field, match):
    with pytest.raises(RewardFileError, match=match) as err:
        RewardTable.load(_write(tmp_path, table_dict(properties=properties)))
    assert err.value.field == field


def test_a_prototype_of_the_wrong_length_names_the_space(tmp_path):
    bad = table_dict({"A": [10.0, 0.2], "B": [30.0], "C": [20.0, 0.9]})
    with pytest.raises(RewardFileError, match=r"2 property values .*break_force.*1 values"):
        RewardTable.load(_write(tmp_path, bad))


def test_calibration_targets_in_the_table_space():
    table = RewardTable.from_dict(table_dict())
    sure_a = np.array([[10.0, 0.2]] * 5)
    best, probe, weights = calibration_targets(table, [sure_a], threshold=0.2)
    assert best[0, 0] == 1.0 and not probe[0, 0]
    np.testing.assert_array_equal(weights[0], [1.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError, match=r"\(S, 2\).*d = 2"):
        calibration_targets(table, [np.zeros((5, 6))], threshold=0.2)


def test_learned_table_in_a_space_of_its_own():
    force = PropertySpace(["break_force"], low=0.0, high=40.0, units=["N"])
    rng = np.random.default_rng(0)
    x = rng.uniform(0.0, 40.0, (60, 1))
    success = np.column_stack([x[:, 0] < 20.0, x[:, 0] >= 20.0])  # knife on soft, saw on hard
    table = learn_table(x, success, ["cut_knife", "cut_saw"], ["cut", "cut"], ["pierce"],
                        [[5.0], [35.0]], ["soft", "hard"], properties=force)
    assert table.properties == force
    r = dict(zip(table.actions, table.rewards, strict=True))
    assert r["cut_knife"][0] > 0.5 > -0.5 > r["cut_knife"][1]
    assert r["cut_saw"][1] > 0.5 > -0.5 > r["cut_saw"][0]
