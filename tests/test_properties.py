"""Property spaces: the paper's six on [0, 1] by default, any named bounded axes otherwise."""

import pickle

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError
from beliefplan.properties import DEFAULT_SPACE, PROPERTIES, PropertySpace, as_space


def test_the_default_space_is_the_papers_six_on_the_unit_interval():
    assert DEFAULT_SPACE.names == PROPERTIES and DEFAULT_SPACE.dim == 6
    assert DEFAULT_SPACE.is_default and as_space(None) is DEFAULT_SPACE
    np.testing.assert_array_equal(DEFAULT_SPACE.span, np.ones(6))
    y = np.random.default_rng(0).random((5, 6))
    # exact, not approximately equal: the default path must stay bit-identical
    assert np.array_equal(DEFAULT_SPACE.normalize(y), y)
    assert np.array_equal(DEFAULT_SPACE.denormalize(y), y)


def test_a_one_property_space_in_newtons():
    space = PropertySpace(["break_force"], low=0.0, high=40.0, units="N")
    assert space.dim == 1 and space.units == ("N",) and not space.is_default
    np.testing.assert_allclose(space.normalize([[10.0], [40.0]]), [[0.25], [1.0]])
    np.testing.assert_allclose(space.denormalize(space.normalize([[13.0]])), [[13.0]])
    # (n,) labels of a one-property space are (n, 1) rows
    assert space.check([1.0, 2.0, 3.0]).shape == (3, 1)
    np.testing.assert_allclose(space.denormalize_cov(np.eye(1) * 0.01), [[16.0]])
    assert space.check([50.0, -1.0], clip=True).ravel().tolist() == [40.0, 0.0]


def test_bounds_per_property_and_round_trips():
    space = PropertySpace(["a", "b"], low=[0, -5], high=[1, 5], units=["", "mm"])
    assert pickle.loads(pickle.dumps(space)) == space
    assert PropertySpace.from_dict(space.to_dict()) == space
    assert hash(PropertySpace(["a", "b"], [0, -5], [1, 5], ["", "mm"])) == hash(space)
    assert space != PropertySpace(["a", "b"], low=[0, -5], high=[1, 6], units=["", "mm"])
    with pytest.raises(InvalidInputError, match=r"'b' \(row 1\) is 7, outside \[-5, 5\]"):
        space.check([[0.5, 0.0], [0.5, 7.0]])


@pytest.mark.parametrize("kwargs, match", [
    ({"names": []}, "at least one property name"),
    ({"names": ["a", "b", "a"]}, "property name 'a' appears more than once"),
    ({"names": ["a", ""]}, "property name 1 must be a non-empty string"),
    ({"names": "hardness"}, "must be a sequence of str"),
    ({"names": ["a"], "low": 2.0, "high": 2.0}, r"property 'a': low \(2\) must be below high"),
    ({"names": ["a", "b"], "low": [0, 3], "high": [1, 2]}, "property 'b': low"),
    ({"names": ["a", "b"], "low": [0, 0, 0]}, "low must have 2 values"),
    ({"names": ["a"], "high": float("inf")}, "property 'a': high must be finite"),
    ({"names": ["a"], "units": ["N", "m"]}, "units must be 1 strings"),
])
def test_bad_spaces_are_refused_naming_the_field(kwargs, match):
    with pytest.raises(InvalidInputError, match=match):
        PropertySpace(**kwargs)


def test_values_of_the_wrong_dimension_are_refused():
    space = PropertySpace(["a", "b", "c"])
    with pytest.raises(InvalidInputError, match=r"shape \(3,\) or \(n, 3\).*got shape \(2, 2\)"):
        space.check(np.zeros((2, 2)))
    with pytest.raises(InvalidInputError, match="NaN or inf"):
        space.check([0.1, np.nan, 0.2])
    with pytest.raises(InvalidInputError, match=r"must be a beliefplan\.properties\.PropertySpace"):
        as_space(["a", "b"])


def test_a_description_with_a_misspelt_key_is_refused():
    with pytest.raises(InvalidInputError, match="unknown key 'hi'; known: names, low"):
        PropertySpace.from_dict({"names": ["f"], "hi": 40})
