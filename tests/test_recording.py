"""Validation of HapticRecording."""

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from beliefplan.errors import InvalidInputError, RecordingError, UnknownNameError
from beliefplan.recording import (
    CHANNELS_PER_ARM,
    MAX_ABS_SAMPLE,
    RATE_RANGE,
    HapticRecording,
    arm_channels,
    channel_set,
)

CHANNELS = arm_channels("left")


def _data(t=20, c=CHANNELS_PER_ARM):
    return np.random.default_rng(0).normal(size=(t, c))


def test_arm_channels_follow_table_one():
    assert len(CHANNELS) == CHANNELS_PER_ARM == 51
    assert [channel_set(c) for c in CHANNELS].count("D") == 29
    assert CHANNELS[0] == "left.C1.x"


def test_valid_recording_is_read_only():
    rec = HapticRecording(_data(), CHANNELS, 50.0, "pierce", params={"speed": 0.1})
    assert rec.n_samples == 20 and rec.duration == pytest.approx(0.4)
    assert not rec.data.flags.writeable
    with pytest.raises(TypeError):
        rec.params["speed"] = 1.0
    np.testing.assert_array_equal(
        rec.channel("left.D1.fz"), rec.data[:, CHANNELS.index("left.D1.fz")]
    )


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_names_channel_and_sample(bad):
    data = _data()
    data[7, 40] = bad
    with pytest.raises(RecordingError, match=rf"{CHANNELS[40]!r}.*sample 7"):
        HapticRecording(data, CHANNELS, 50.0, "pierce")


def test_recording_error_is_a_value_error():
    data = _data()
    data[0, 0] = np.nan
    with pytest.raises(ValueError):
        HapticRecording(data, CHANNELS, 50.0, "pierce")
    assert issubclass(RecordingError, InvalidInputError)


def test_too_many_columns():
    with pytest.raises(RecordingError, match="52 columns but 51 channel names"):
        HapticRecording(_data(c=52), CHANNELS, 50.0, "pierce")


def test_too_few_columns_names_the_channel():
    with pytest.raises(RecordingError, match=rf"{CHANNELS[-1]!r} has no data column"):
        HapticRecording(_data(c=50), CHANNELS, 50.0, "pierce")


@pytest.mark.parametrize("shape", [(20,), (2, 3, 51)])
def test_wrong_dimensionality(shape):
    with pytest.raises(RecordingError, match="2-D"):
        HapticRecording(np.zeros(shape), CHANNELS, 50.0, "pierce")


def test_too_few_samples():
    with pytest.raises(RecordingError, match="at least 2 samples"):
        HapticRecording(_data(t=1), CHANNELS, 50.0, "pierce")


@pytest.mark.parametrize(
    "name", ["left.D1", "gripper.force", "left.D1.qx", ".D1.fx", "left.D1.fx.extra", 7,
             "imu.A 1.x", "imu.A1.*", "imu..x", "imu.A1.x\n"]
)
def test_bad_names(name):
    channels = (*CHANNELS[:-1], name)
    with pytest.raises(RecordingError, match="channel 50 is named"):
        HapticRecording(_data(), channels, 50.0, "pierce")


def test_duplicate_names():
    channels = (*CHANNELS[:-1], CHANNELS[0])
    with pytest.raises(RecordingError, match=rf"{CHANNELS[0]!r} appears more than once"):
        HapticRecording(_data(), channels, 50.0, "pierce")


@pytest.mark.parametrize("rate", [0.0, -10.0, np.nan, np.inf])
def test_non_positive_rate(rate):
    with pytest.raises(RecordingError, match="rate"):
        HapticRecording(_data(), CHANNELS, rate, "pierce")


@pytest.mark.parametrize("action", ["", None])
def test_bad_action(action):
    with pytest.raises(RecordingError, match="action"):
        HapticRecording(_data(), CHANNELS, 50.0, action)


def test_select():
    rec = HapticRecording(_data(), CHANNELS, 50.0, "pierce")
    names = ["left.D1.fz", "left.C1.x"]
    np.testing.assert_array_equal(
        rec.select(names), rec.data[:, [CHANNELS.index(n) for n in names]]
    )
    with pytest.raises(RecordingError, match=r"lacks channel 'right\.D1\.fz'"):
        rec.select(["left.D1.fz", "right.D1.fz"])


def test_channel_unknown_name():
    rec = HapticRecording(_data(), CHANNELS, 50.0, "pierce")
    with pytest.raises(UnknownNameError, match=r"unknown channel 'right\.D1\.fz'"):
        rec.channel("right.D1.fz")


@settings(max_examples=40, deadline=None, derandomize=True)
@given(t=st.integers(2, 30), c=st.integers(0, 50), bad=st.sampled_from([np.nan, np.inf, -np.inf]))
def test_any_non_finite_sample_names_its_channel(t, c, bad):
    names = arm_channels("left")
    data = np.zeros((t, len(names)))
    data[t // 2, c] = bad
    with pytest.raises(RecordingError, match=f"channel '{names[c]}'.*sample {t // 2}"):
        HapticRecording(data, names, 100.0, "pierce")


@pytest.mark.parametrize("rate", ["120", True, np.True_, None, [120.0], 120 + 0j,
                                  np.array(120.0)])
def test_rate_must_be_a_real_number(rate):
    # float() would have taken "120" and True
    with pytest.raises(RecordingError, match=rf"^rate must be a real number of Hz in "
                                             rf"\[1, 100000\]; got {type(rate).__name__} "):
        HapticRecording(_data(), CHANNELS, rate, "pierce")


@pytest.mark.parametrize("rate", [1e9, 100_000.5, 0.5, np.float64(-1.0)])
def test_rate_outside_the_physical_range(rate):
    # 1 GHz made the features' zero-padded DFT ask for terabytes
    got = re.escape(repr(float(rate)))
    expected = rf"^rate must be a sample rate in \[1, 100000\] Hz; got {got}$"
    with pytest.raises(RecordingError, match=expected):
        HapticRecording(_data(), CHANNELS, rate, "pierce")
    assert issubclass(RecordingError, InvalidInputError)


@pytest.mark.parametrize("rate", [*RATE_RANGE, 120, np.float32(120.0), np.int64(120)])
def test_rate_in_range_is_stored_as_a_float(rate):
    rec = HapticRecording(_data(), CHANNELS, rate, "pierce")
    assert type(rec.rate) is float and rec.rate == float(rate)


def test_huge_sample_names_channel_and_sample():
    # finite, but its square overflows the spectral features to inf
    data = _data()
    data[3, 5] = -1e200
    with pytest.raises(RecordingError, match=rf"{CHANNELS[5]!r} has a value of magnitude "
                                             rf"above 1e\+100 \(-1e\+200\) at sample 3"):
        HapticRecording(data, CHANNELS, 50.0, "pierce")
    data[3, 5] = MAX_ABS_SAMPLE
    assert HapticRecording(data, CHANNELS, 50.0, "pierce").data[3, 5] == MAX_ABS_SAMPLE


# -- foreign sources: any sensor name, timestamped samples --------------------------------


def test_foreign_sensor_names_are_accepted_and_belong_to_no_table_i_set():
    rec = HapticRecording(np.zeros((4, 2)), ("gripper.force.z", "imu.A1.x"), 100.0, "squeeze")
    assert rec.channels == ("gripper.force.z", "imu.A1.x")
    assert channel_set("imu.A1.x") is None
    assert channel_set("right.D1.fz") == "D"


def test_from_samples_resamples_an_irregular_clock_onto_a_uniform_grid():
    rng = np.random.default_rng(3)
    t = 2.0 + np.cumsum(rng.uniform(0.004, 0.016, 400))  # jittery ~100 Hz clock
    # a ramp is resampled exactly by linear interpolation
    data = np.column_stack([3.0 * t, -t + 1.0])
    rec = HapticRecording.from_samples(t, data, ["gripper.force.z", "gripper.pos.x"], "squeeze",
                                       meta={"object": 7})
    dt = np.diff(t)
    assert rec.rate == pytest.approx(1.0 / np.median(dt))
    grid = t[0] + np.arange(rec.n_samples) / rec.rate
    assert grid[-1] <= t[-1] + 1e-9 and grid[-1] + 1 / rec.rate > t[-1]
    np.testing.assert_allclose(rec.data[:, 0], 3.0 * grid, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rec.data[:, 1], -grid + 1.0, rtol=0, atol=1e-9)
    info = rec.meta["resampled_from"]
    assert info["samples"] == 400 and info["largest_gap_s"] == pytest.approx(dt.max())
    assert info["rate_hz"] == rec.rate and rec.meta["object"] == 7


def test_from_samples_takes_a_rate():
    t = np.linspace(0.0, 1.0, 11)
    rec = HapticRecording.from_samples(t, np.ones((11, 1)), ["a.b.c"], "x", rate=50.0)
    assert rec.rate == 50.0 and rec.n_samples == 51


@pytest.mark.parametrize("t, match", [
    ([0.0, 0.1, 0.1, 0.3], r"sample 2 \(t = 0.1 s\) repeats sample 1"),
    ([0.0, 0.2, 0.1, 0.3], r"sample 2 \(t = 0.1 s\) goes back from sample 1"),
    ([0.0, np.nan, 0.2, 0.3], "non-finite timestamp"),
    ([0.0, 0.1, 0.2], "T = 3 rows"),
])
def test_from_samples_refuses_bad_timestamps(t, match):
    """Each names the sample (or the rows) that is wrong."""
    with pytest.raises(RecordingError, match=match):
        HapticRecording.from_samples(t, np.zeros((4, 1)), ["a.b.c"], "x")


def test_from_samples_refuses_data_that_is_not_numbers():
    with pytest.raises(RecordingError, match="data must be a numeric"):
        HapticRecording.from_samples([0.0, 0.1], [["a"], ["b"]], ["a.b.c"], "x")
    with pytest.raises(RecordingError, match="data must be real"):
        HapticRecording.from_samples([0.0, 0.1], np.ones((2, 1)) * 1j, ["a.b.c"], "x")
