"""The one scalar checker behind every numeric parameter."""

import math

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.validation import check_scalar


def test_integers_come_back_as_int_and_the_wrong_kinds_are_named():
    assert check_scalar(np.int64(3), "trials", low=1) == 3
    assert type(check_scalar(np.int64(3), "trials", low=1)) is int
    for bad in (True, 2.0, "2", None, [2]):
        with pytest.raises(InvalidInputError, match=r"^trials must be an integer >= 1; got "):
            check_scalar(bad, "trials", low=1)
    with pytest.raises(InvalidInputError, match=r"^trials must be an integer >= 1; got 0$"):
        check_scalar(0, "trials", low=1)
    # a cap without a context says how far over it the value is
    with pytest.raises(InvalidInputError, match=r"^trials must be at most 100,000; got 1,000,"):
        check_scalar(10**9, "trials", low=1, high=100_000)


def test_reals_are_finite_and_open_bounds_refuse_the_bound():
    assert check_scalar(np.float32(0.5), "discount", "real", low=0.0, high=1.0) == 0.5
    assert check_scalar(3, "x", "real") == 3.0 and type(check_scalar(3, "x", "real")) is float
    with pytest.raises(InvalidInputError, match=r"^discount must be a number in \(0.0, 1.0\]; "
                                                r"got 0.0$"):
        check_scalar(0.0, "discount", "real", low=0.0, high=1.0, low_open=True)
    for bad in (math.nan, math.inf, "0.5", False):
        with pytest.raises(InvalidInputError, match=r"^x must be a number; got"):
            check_scalar(bad, "x", "real")
    # infinite bounds are no bounds
    assert check_scalar(-1e300, "v", "real", low=-math.inf, high=math.inf) == -1e300


def test_a_context_makes_a_range_error_that_names_the_safe_range():
    with pytest.raises(ParameterRangeError) as err:
        check_scalar(1.5, "accuracy", "real", low=0.0, high=1.0, context="POUCT")
    e = err.value
    assert (e.name, e.value, e.low, e.high, e.context) == ("accuracy", 1.5, 0.0, 1.0, "POUCT")
    assert str(e) == "parameter 'accuracy' of POUCT is 1.5; its safe range is [0.0, 1.0]"
    with pytest.raises(ParameterRangeError, match=r"'beta' of M is nan; its safe range is "
                                                  r"\[0.0, inf\]"):
        check_scalar(math.nan, "beta", "real", low=0.0, context="M")
    # the wrong kind is still a plain InvalidInputError, even with a context
    with pytest.raises(InvalidInputError) as err:
        check_scalar("deep", "depth", low=0, high=5, context="lookahead")
    assert not isinstance(err.value, ParameterRangeError)
    assert str(err.value) == "depth must be an integer in [0, 5]; got 'deep'"


def test_optional_takes_none_and_says_so():
    assert check_scalar(None, "max_steps", low=1, optional=True) is None
    with pytest.raises(InvalidInputError, match=r"^max_steps must be None or an integer >= 1; "
                                                r"got 0$"):
        check_scalar(0, "max_steps", low=1, optional=True)
    with pytest.raises(InvalidInputError, match="must be an integer"):
        check_scalar(None, "max_steps", low=1)


def test_a_caller_asking_for_an_unknown_kind_is_a_bug_not_user_input():
    with pytest.raises(ValueError, match="kind must be one of"):
        check_scalar(1, "x", "float")
