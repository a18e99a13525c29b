"""The feature families beyond Table I: each reads what its name says, on known signals."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception.families import (
    FAMILIES,
    FREQUENCY_NAMES,
    MAX_CROSS_CHANNELS,
    TIME_NAMES,
    family_features,
    family_names,
    features_of,
    parse_families,
)
from beliefplan.perception.features import recording_features
from beliefplan.recording import HapticRecording

RATE = 200.0


def _rec(data, channels, rate=RATE):
    return HapticRecording(np.asarray(data, dtype=float).reshape(len(data), -1),
                           tuple(channels), rate, "squeeze")


def _time(rec, channel=0):
    x = family_features(rec, rec.channels, "time").reshape(len(rec.channels), -1)[channel]
    return dict(zip(TIME_NAMES, x, strict=True))


def test_time_statistics_of_a_ramp_and_a_peak():
    t = np.arange(400) / RATE  # 2 s
    ramp = 3.0 + 1.5 * t  # units per second
    f = _time(_rec(ramp, ["probe.pos.z"]))
    assert f["mean"] == pytest.approx(ramp.mean())
    assert f["min"] == pytest.approx(3.0) and f["max"] == pytest.approx(ramp[-1])
    assert f["range"] == pytest.approx(ramp[-1] - 3.0)
    for q in range(1, 5):
        assert f[f"slope[q{q}]"] == pytest.approx(1.5)  # every quarter: the ramp's slope
    assert f["start"] == pytest.approx(ramp[:20].mean()) and f["end"] == pytest.approx(
        ramp[-20:].mean())
    assert f["peak_time"] == pytest.approx(1.0) and f["trough_time"] == 0.0
    assert f["mean_cross_rate"] == pytest.approx(RATE / 399)  # crosses its mean once
    bump = np.exp(-((t - 0.5) ** 2) / 0.01)
    g = _time(_rec(bump, ["probe.force.z"]))
    assert g["peak_time"] == pytest.approx(100 / 399) and g["max"] == pytest.approx(1.0)


def test_the_mean_crossing_rate_of_a_sine_is_twice_its_frequency():
    t = np.arange(2000) / RATE
    f = _time(_rec(np.sin(2 * np.pi * 7.0 * t + 0.3), ["imu.acc.z"]))
    assert f["mean_cross_rate"] == pytest.approx(14.0, rel=0.01)


def test_frequency_summaries_find_a_resonance_above_table_i_bands():
    t = np.arange(500) / 1000.0  # 0.5 s at 1 kHz
    ring = np.exp(-8 * t) * np.sin(2 * np.pi * 43.0 * t)
    x = family_features(_rec(ring, ["imu.acc.z"], 1000.0), ["imu.acc.z"], "frequency")
    f = dict(zip(FREQUENCY_NAMES, x, strict=True))
    assert f["peak_hz"] == pytest.approx(43.0, abs=2.0)  # lines 2 Hz apart
    assert 38 < f["centroid_hz"] < 60 and f["median_hz"] == pytest.approx(43.0, abs=2.0)
    assert f["rolloff90_hz"] >= f["median_hz"]
    # Table I's bands stop at 16 Hz: they see nearly none of it
    spectra = recording_features(_rec(ring, ["imu.acc.z"], 1000.0))[0]
    assert spectra[-1] < f["log_power"] - 1.0
    flat = family_features(_rec(np.ones(100), ["imu.acc.z"]), ["imu.acc.z"], "frequency")
    assert np.all(np.isfinite(flat)) and flat[0] == 0.0


def test_cross_features_hold_the_slope_of_one_channel_on_another():
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 6.0, 300)  # closure, mm
    force = 2.5 * x + 0.2 * x**2 + 0.7 + rng.normal(0, 0.01, x.size)
    rec = _rec(np.column_stack([x, force]), ["gripper.pos.x", "gripper.force.x"])
    names = family_names(rec.channels, "cross")
    f = dict(zip(names, family_features(rec, rec.channels, "cross"), strict=True))
    first = f[("gripper.force.x", "slope_on[gripper.pos.x]@first_half")]
    assert first == pytest.approx(2.5 + 0.2 * 3.0, rel=0.01)  # mean slope over 0-3 mm
    whole = f[("gripper.force.x", "slope_on[gripper.pos.x]")]
    assert whole == pytest.approx(2.5 + 0.2 * 6.0, rel=0.01)
    assert f[("gripper.pos.x", "corr[gripper.force.x]")] == pytest.approx(
        np.corrcoef(x, force)[0, 1], rel=1e-9)
    assert len(names) == 2 * 3 + 1  # two ordered pairs, one correlation


def test_names_match_the_features_of_every_family():
    rng = np.random.default_rng(1)
    channels = ["imu.acc.x", "imu.acc.y", "imu.gyro.z"]
    rec = _rec(rng.normal(size=(256, 3)), channels)
    for fam in FAMILIES:
        x = family_features(rec, channels, fam)
        assert x.shape == (len(family_names(channels, fam)),), fam
        assert np.all(np.isfinite(x)), fam
    both = features_of(rec, channels, ("time", "catch22"))
    assert both.shape == (3 * len(TIME_NAMES) + 3 * 22,)


def test_catch22_on_a_constant_channel_is_finite():
    x = family_features(_rec(np.full(64, 2.0), ["probe.force.z"]), ["probe.force.z"],
                        "catch22")
    assert x.shape == (22,) and np.all(np.isfinite(x))


def test_family_names_parse_and_bad_ones_are_named():
    assert parse_families("cross+time") == ("time", "cross")  # FAMILIES order
    assert parse_families(["catch22", "spectra"]) == ("spectra", "catch22")
    with pytest.raises(UnknownNameError, match="wavelets"):
        parse_families("time+wavelets")
    with pytest.raises(InvalidInputError, match="at least one"):
        parse_families("")


def test_cross_refuses_more_channels_than_it_can_pair():
    n = MAX_CROSS_CHANNELS + 1
    chans = [f"arm.f{i}.x" for i in range(n)]
    rec = _rec(np.zeros((32, n)), chans)
    with pytest.raises(InvalidInputError, match=f"at most {MAX_CROSS_CHANNELS} channels"):
        family_features(rec, chans, "cross")


@pytest.mark.parametrize("scale", [1e-300, 1e-170, 1.0, 1e90])
def test_catch22_is_the_same_at_any_scale(scale):
    # catch22 z-scores each series; its C code once crashed the interpreter near 1e-170
    x = np.random.default_rng(4).normal(size=(80, 1))
    want = family_features(_rec(x, ["probe.force.z"]), ["probe.force.z"], "catch22")
    got = family_features(_rec(x * scale, ["probe.force.z"]), ["probe.force.z"], "catch22")
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
