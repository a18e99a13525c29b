"""Spectral histogram features: bins, cumulative bins, shapes, batching, edge cases."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, RecordingError, UnknownNameError
from beliefplan.perception.features import (
    BIN_EDGES,
    FEATURE_SETS,
    FEATURES_PER_INPUT,
    N_LOG_BINS,
    feature_matrix,
    recording_features,
    set_mask,
    spectral_features,
)
from beliefplan.recording import HapticRecording, arm_channels, channel_set

RATE = 100.0
CHANNELS = arm_channels("right")


def _sine(f, amp=2.0, n=2000, rate=RATE, offset=0.0):
    t = np.arange(n) / rate
    return offset + amp * np.sin(2 * np.pi * f * t + 0.3)


def _recording(rng, n=400, channels=CHANNELS, action="pierce"):
    return HapticRecording(rng.normal(size=(n, len(channels))), channels, RATE, action)


def test_bin_edges():
    np.testing.assert_allclose(BIN_EDGES, [0, 0.5, 1.189207, 2.828427, 6.727171, 16], rtol=1e-6)
    assert FEATURES_PER_INPUT == 9


@pytest.mark.parametrize("f", [0.2, 0.8, 2.0, 4.5, 10.0, 15.0])
def test_sinusoid_power_lands_in_its_bin(f):
    amp = 2.0
    power = 10 ** spectral_features(_sine(f, amp, offset=5.0), RATE)
    bands = power[:N_LOG_BINS]
    k = int(np.searchsorted(BIN_EDGES, f, side="right") - 1)
    assert bands[k] / bands.sum() > 0.99
    # Parseval scaling: the total is the sinusoid's variance, independent of the DC offset.
    assert power[-1] == pytest.approx(amp**2 / 2, rel=1e-3)


def test_power_is_independent_of_rate_and_length():
    a = spectral_features(_sine(3.0, n=2000, rate=100.0), 100.0)
    b = spectral_features(_sine(3.0, n=4000, rate=200.0), 200.0)
    assert 10 ** a[-1] == pytest.approx(10 ** b[-1], rel=1e-3)


def test_cumulative_bins_are_monotone_and_match_sums():
    x = np.random.default_rng(0).normal(size=(5, 3, 700))
    feats = spectral_features(x, RATE)
    power = 10**feats - 1e-12
    cum = feats[..., N_LOG_BINS:]
    assert np.all(np.diff(cum, axis=-1) >= 0)
    np.testing.assert_allclose(
        power[..., N_LOG_BINS:], np.cumsum(power[..., :N_LOG_BINS], axis=-1)[..., 1:], rtol=1e-9
    )


@pytest.mark.parametrize("shape", [(300,), (4, 300), (2, 3, 300)])
def test_shapes(shape):
    x = np.random.default_rng(1).normal(size=shape)
    assert spectral_features(x, RATE).shape == (*shape[:-1], FEATURES_PER_INPUT)


def test_vectorized_equals_per_row():
    x = np.random.default_rng(2).normal(size=(3, 4, 250))
    batched = spectral_features(x, RATE)
    rows = np.stack([[spectral_features(x[i, j], RATE) for j in range(4)] for i in range(3)])
    np.testing.assert_allclose(batched, rows, rtol=0, atol=1e-12)


def test_recording_features_equal_spectral_features_of_columns():
    rec = _recording(np.random.default_rng(3))
    feats = recording_features(rec)
    assert feats.shape == (len(CHANNELS), FEATURES_PER_INPUT)
    np.testing.assert_allclose(feats, spectral_features(rec.data.T, RATE), atol=1e-12)
    sub = ("right.D1.fz", "right.C1.x")
    np.testing.assert_allclose(
        recording_features(rec, sub), feats[[CHANNELS.index(c) for c in sub]], atol=1e-12
    )


@pytest.mark.parametrize("n", [1, 2, 5, 50])
def test_constant_and_short_signals_are_finite(n):
    feats = spectral_features(np.full((2, n), 3.7), RATE)
    assert np.all(np.isfinite(feats))
    np.testing.assert_allclose(feats, -12.0)
    assert np.all(np.isfinite(spectral_features(np.random.default_rng(4).normal(size=n), RATE)))


def test_low_rate_leaves_high_bins_empty_not_nan():
    feats = spectral_features(np.random.default_rng(5).normal(size=200), 8.0)  # Nyquist 4 Hz
    assert np.all(np.isfinite(feats))
    assert feats[N_LOG_BINS - 1] == pytest.approx(-12.0)


@pytest.mark.parametrize("rate", [0.0, -1.0, np.nan, np.inf, "fast"])
def test_bad_rate(rate):
    with pytest.raises(InvalidInputError, match="rate"):
        spectral_features(np.zeros(10), rate)


def test_bad_signal():
    with pytest.raises(InvalidInputError):
        spectral_features(np.zeros((3, 0)), RATE)
    with pytest.raises(InvalidInputError, match="NaN"):
        spectral_features(np.array([0.0, np.nan, 1.0]), RATE)


def test_set_mask():
    sets = np.array([channel_set(c) for c in CHANNELS])
    np.testing.assert_array_equal(set_mask(CHANNELS, "D"), sets == "D")
    np.testing.assert_array_equal(set_mask(CHANNELS, "C+E"), sets != "D")
    assert set_mask(CHANNELS, "C+E+D").all()
    assert set_mask(CHANNELS, "C").sum() == 7
    with pytest.raises(UnknownNameError, match="feature set 'X'"):
        set_mask(CHANNELS, "X")


def test_feature_matrix():
    rng = np.random.default_rng(6)
    recs = [_recording(rng, n=n) for n in (300, 400, 500)]
    for name in FEATURE_SETS:
        X = feature_matrix(recs, name)
        h = int(set_mask(CHANNELS, name).sum())
        assert X.shape == (3, FEATURES_PER_INPUT * h)
    X = feature_matrix(recs, "D")
    D = [c for c in CHANNELS if channel_set(c) == "D"]
    np.testing.assert_allclose(X[1], recording_features(recs[1], D).reshape(-1), atol=1e-12)


def test_feature_matrix_uses_given_channel_order():
    rng = np.random.default_rng(7)
    rec = _recording(rng)
    order = tuple(reversed(CHANNELS))
    X = feature_matrix([rec], "D", channels=order)
    D = [c for c in order if channel_set(c) == "D"]
    np.testing.assert_allclose(X[0], recording_features(rec, D).reshape(-1), atol=1e-12)


def test_feature_matrix_names_missing_channel():
    rng = np.random.default_rng(8)
    other = tuple(c for c in CHANNELS if c != "right.D2.ty")
    recs = [_recording(rng), _recording(rng, channels=other)]
    with pytest.raises(RecordingError, match=r"right\.D2\.ty"):
        feature_matrix(recs, "D")
    with pytest.raises(InvalidInputError):
        feature_matrix([], "D")
    only_d = tuple(c for c in CHANNELS if channel_set(c) == "D")
    with pytest.raises(InvalidInputError, match="selects none"):
        feature_matrix([_recording(rng, channels=only_d)], "C")
