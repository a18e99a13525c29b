"""Calibrated information rewards: greedy probes exactly when acting now is risky."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.rewards import RewardTable
from beliefplan.rewards.calibrate import calibrate, calibration_targets


@pytest.fixture(scope="module")
def expert():
    return RewardTable.load("expert")


def _samples(expert, seed=0):
    """Sure beliefs (tight around one prototype) and unsure ones (spread over several)."""
    rng = np.random.default_rng(seed)
    protos = expert.prototypes[:11]
    sure = [p + 0.01 * rng.standard_normal((100, 6)) for p in protos]
    unsure = [protos[rng.choice(11, 100)] + 0.05 * rng.standard_normal((100, 6))
              for _ in range(12)]
    return sure + unsure


def test_interpolation_is_linear_in_the_weights(expert):
    y = np.random.default_rng(1).uniform(0, 1, (20, 6))
    w = expert.interpolation_weights(y)
    np.testing.assert_allclose(w @ expert.rewards.T, expert.rewards_all(y), atol=1e-12)


def test_calibration_makes_greedy_probe_exactly_when_it_should(expert):
    samples = _samples(expert)
    out = calibrate(expert, samples, threshold=0.2, margin=0.02)
    best, probe, weights = calibration_targets(expert, samples, 0.2)
    assert probe[11:].mean() > probe[:11].mean()  # unsure beliefs risk failure more often
    assert out.agreement >= out.agreement_before
    assert out.agreement >= 0.9
    info = [out.table.action_index(a) for a in out.table.info_actions]
    top = (weights @ out.table.rewards[info].T).max(axis=1)
    agree = (top[:, None] > best) == probe
    assert agree.mean() == pytest.approx(out.agreement)
    # task rewards are untouched
    task = [j for j, k in enumerate(expert.kinds) if k == "task"]
    np.testing.assert_array_equal(out.table.rewards[task], expert.rewards[task])


def test_calibrated_table_round_trips_through_a_file(expert, tmp_path):
    out = calibrate(expert, _samples(expert), threshold=0.2)
    path = out.save(tmp_path / "calibrated.json")
    again = RewardTable.load(path)
    np.testing.assert_allclose(again.rewards, out.table.rewards)


def test_infeasible_strict_calibration_names_the_condition(expert):
    # the same belief twice: once it must act (sure), and with a margin too wide for any
    # reward in [-1, 1] on both sides
    samples = _samples(expert)
    with pytest.raises(InvalidInputError, match="infeasible calibration"):
        calibrate(expert, samples, threshold=0.2, margin=1.9, strict=True)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"threshold": 1.5}, "threshold"), ({"margin": -0.1}, "margin"),
    ({"closeness": -1}, "closeness"),
])
def test_bad_parameters_are_named(expert, kwargs, name):
    with pytest.raises(ParameterRangeError, match=name):
        calibrate(expert, _samples(expert), **kwargs)


def test_malformed_samples_are_named(expert):
    with pytest.raises(InvalidInputError, match="belief 0"):
        calibrate(expert, [np.zeros((5, 3))])
