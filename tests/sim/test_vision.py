"""The camera's look at an object: its oriented box, with the camera's error."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError
from beliefplan.sim.vision import EXTENT_NOISE_M, look


def test_look_measures_the_objects_box(kitchen):
    apple = kitchen.sample_object("apple", rng=np.random.default_rng(3))
    hx, hy, hz = apple.half_extents
    true = np.array([2 * min(hx, hy), 2 * max(hx, hy), 2 * hz])
    # no noise: the box itself, sorted widths then height
    assert np.array_equal(look(apple, np.random.default_rng(0), noise_scale=0.0), true)
    draws = np.array([look(apple, np.random.default_rng(s)) for s in range(400)])
    # the error is the stated one (400 draws: the std within 10 % of 2 mm, the mean
    # within four of its standard errors of the truth)
    assert np.all(np.abs(draws.std(axis=0) / EXTENT_NOISE_M - 1) < 0.1)
    assert np.all(np.abs(draws.mean(axis=0) - true) < 4 * EXTENT_NOISE_M / 20)
    # the same stream, the same measurement
    assert np.array_equal(look(apple, np.random.default_rng(5)),
                          look(apple, np.random.default_rng(5)))


def test_look_refuses_what_is_not_an_object(kitchen):
    with pytest.raises(InvalidInputError, match="look needs a FoodObject"):
        look("apple", np.random.default_rng(0))
    apple = kitchen.sample_object("apple", rng=np.random.default_rng(3))
    with pytest.raises(InvalidInputError, match="rng must be a numpy Generator"):
        look(apple, 0)
    with pytest.raises(InvalidInputError, match="noise_scale"):
        look(apple, np.random.default_rng(0), -1.0)
