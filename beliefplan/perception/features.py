"""Spectral histogram features of haptic inputs, after Gemici & Saxena (Section V).

Every haptic input (one channel of a :class:`~beliefplan.recording.HapticRecording`)
becomes 9 numbers:

* its power spectrum is estimated by a DFT and kept over 0-16 Hz;
* 5 bins uniform in log-frequency integrate that power: edges
  ``BIN_EDGES = [0, 0.5, 1.19, 2.83, 6.73, 16]`` Hz (``0`` then
  ``np.geomspace(0.5, 16, 5)``; log-frequency cannot start at 0, so the first bin collects
  everything below 0.5 Hz);
* 4 cumulative bins hold the power from 0 Hz up to the upper edges of log bins 2..5
  (1.19, 2.83, 6.73 and 16 Hz). A cumulative bin up to 0.5 Hz would repeat log bin 1
  exactly, so the last cumulative bin is the total 0-16 Hz power instead.

Feature order per input is :data:`FEATURE_NAMES`. Details that the paper leaves open:

* each channel's mean is removed first, so a DC offset (an absolute position, a gravity
  load) is not a feature; what remains is how the signal moves;
* a periodic Hann window tames spectral leakage, so a sinusoid's power stays in its bin;
* the power is scaled so that the 0-Nyquist total equals the windowed variance of the
  signal (Parseval), independent of sample rate and length;
* recordings shorter than ``4 / 0.5 Hz = 8 s`` are zero-padded so that at least four DFT
  lines fall in every bin. Padding interpolates the spectrum, it adds no resolution: for
  recordings shorter than about 2 s the lowest bins blur into each other;
* a sample rate below 32 Hz leaves the bins above Nyquist with zero power;
* the returned value is ``log10(power + EPS)``: band powers are heavy-tailed (they span
  many decades across objects and channels) and the downstream regressor is a linear SVR,
  which fits a power law in log space but not in linear space. ``EPS`` keeps a constant
  channel finite (``log10(EPS) = -12``) instead of ``-inf``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from fnmatch import fnmatchcase
from itertools import pairwise

import numpy as np
from scipy import fft as sp_fft
from scipy.signal import windows

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.recording import HapticRecording, channel_set

#: Upper end of the analysed band, Hz.
F_MAX = 16.0
#: Lowest log-spaced edge, Hz.
F_LO = 0.5
N_LOG_BINS = 5
N_CUM_BINS = 4
FEATURES_PER_INPUT = N_LOG_BINS + N_CUM_BINS  # 9
#: Log-bin edges in Hz, shape (6,): 0, then geomspace(F_LO, F_MAX, 5).
BIN_EDGES = np.concatenate(([0.0], np.geomspace(F_LO, F_MAX, N_LOG_BINS)))
BIN_EDGES.setflags(write=False)
#: Added to band powers before log10 (units of the channel, squared).
EPS = 1e-12
#: Feature sets of Table II, as "+"-joined input-set letters.
FEATURE_SETS: tuple[str, ...] = ("C", "E", "D", "C+E", "C+D", "E+D", "C+E+D")
#: Names of the 9 features of one input, in output order.
FEATURE_NAMES: tuple[str, ...] = (
    *(f"bin[{lo:.2f},{hi:.2f}]" for lo, hi in pairwise(BIN_EDGES)),
    *(f"cum[0,{hi:.2f}]" for hi in BIN_EDGES[2:]),
)

_MIN_LINES_BELOW_F_LO = 4  # zero-pad until df <= F_LO / 4


def _check_rate(rate) -> float:
    try:
        r = float(rate)
    except (TypeError, ValueError):
        raise InvalidInputError(f"rate must be a positive number of Hz; got {rate!r}") from None
    if not math.isfinite(r) or r <= 0:
        raise InvalidInputError(f"rate must be a positive number of Hz; got {rate!r}")
    return r


def _bin_matrix(freqs: np.ndarray) -> np.ndarray:
    """One-hot (n_lines, 5) map from DFT lines at or below F_MAX to log bins."""
    idx = np.searchsorted(BIN_EDGES, freqs, side="right") - 1
    idx = np.minimum(idx, N_LOG_BINS - 1)  # a line exactly at 16 Hz belongs to the last bin
    return (idx[:, None] == np.arange(N_LOG_BINS)[None, :]).astype(float)


def _spectral(x: np.ndarray, rate: float, axis: int) -> np.ndarray:
    """Features of every 1-D slice of ``x`` along ``axis``; the feature axis goes last."""
    n = x.shape[axis]
    x = x - x.mean(axis=axis, keepdims=True)
    shape = [1] * x.ndim
    shape[axis] = n
    w = windows.hann(n, sym=False).reshape(shape)  # periodic: never all zeros, even for n=2
    s2 = float(np.sum(w**2))
    n_fft = sp_fft.next_fast_len(max(n, math.ceil(_MIN_LINES_BELOW_F_LO * rate / F_LO)), real=True)
    spec = sp_fft.rfft(x * w, n=n_fft, axis=axis)
    freqs = sp_fft.rfftfreq(n_fft, d=1.0 / rate)
    keep = int(np.searchsorted(freqs, F_MAX, side="right"))
    # One-sided line powers that sum to sum((x w)^2) / sum(w^2) over 0..Nyquist.
    scale = np.full(keep, 2.0 / (n_fft * s2))
    scale[0] /= 2.0
    if n_fft % 2 == 0 and keep == freqs.size:
        scale[-1] /= 2.0  # the Nyquist line has no mirror image
    power = np.abs(np.moveaxis(spec, axis, -1)[..., :keep]) ** 2
    bands = (power * scale) @ _bin_matrix(freqs[:keep])  # (..., 5)
    cum = np.cumsum(bands, axis=-1)[..., 1:]  # up to edges 1.19, 2.83, 6.73, 16 Hz
    return np.log10(np.concatenate([bands, cum], axis=-1) + EPS)


def spectral_features(x, rate: float) -> np.ndarray:
    """Spectral histogram features of signals along the last axis.

    Parameters
    ----------
    x : array_like, shape (..., T)
        Finite samples; any leading axes (channels, recordings) are kept.
    rate : float
        Sample rate in Hz, positive.

    Returns
    -------
    numpy.ndarray, shape (..., 9)
        ``log10`` band powers in :data:`FEATURE_NAMES` order; always finite.

    Raises
    ------
    InvalidInputError
        If ``rate`` is not positive, ``x`` is 0-D, has no samples or holds NaN/inf.
    """
    r = _check_rate(rate)
    arr = np.asarray(x, dtype=float)
    if arr.ndim == 0 or arr.shape[-1] == 0:
        raise InvalidInputError(f"x must have shape (..., T) with T >= 1; got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("x contains NaN or inf")
    return _spectral(arr, r, axis=-1)


def recording_features(rec: HapticRecording, channels: Sequence[str] | None = None) -> np.ndarray:
    """Features of every channel of one recording (one DFT over the whole array).

    Parameters
    ----------
    rec : HapticRecording
        The probe's signals, data of shape (T, C).
    channels : sequence of str, length C', optional
        Channels to compute, in this order; default: all of ``rec.channels``.

    Returns
    -------
    numpy.ndarray, shape (C, 9) or (C', 9)

    Raises
    ------
    RecordingError
        If ``rec`` lacks one of ``channels`` (names it).
    """
    if not isinstance(rec, HapticRecording):
        raise InvalidInputError(f"expected a HapticRecording; got {type(rec).__name__}")
    if channels is None or tuple(channels) == rec.channels:
        data = rec.data
    else:
        data = rec.select(tuple(channels))
    return _spectral(data, rec.rate, axis=0)


def _set_letters(feature_set: str) -> tuple[str, ...]:
    if feature_set not in FEATURE_SETS:
        raise UnknownNameError("feature set", feature_set, FEATURE_SETS)
    return tuple(feature_set.split("+"))


def set_mask(channels: Sequence[str], feature_set: str) -> np.ndarray:
    """Which channels belong to a feature set.

    Parameters
    ----------
    channels : sequence of str, length C
        Channel names ``"<arm>.<input>.<component>"``.
    feature_set : str
        One of :data:`FEATURE_SETS`, e.g. ``"C+D"``.

    Returns
    -------
    numpy.ndarray of bool, shape (C,)

    Raises
    ------
    UnknownNameError
        If ``feature_set`` is not in :data:`FEATURE_SETS`.
    """
    letters = _set_letters(feature_set)
    return np.array([channel_set(c) in letters for c in channels], dtype=bool)


def is_pattern_sets(feature_sets: object) -> bool:
    """Whether ``feature_sets`` maps set names to channel patterns (not actions to sets).

    Such a mapping's values are sequences of pattern strings, e.g. ``{"force":
    ["gripper.force.*"]}``; an action -> set mapping's values are set names (str).
    """
    return (isinstance(feature_sets, Mapping) and len(feature_sets) > 0
            and all(not isinstance(v, str) and isinstance(v, Sequence)
                    for v in feature_sets.values()))


def channel_mask(channels: Sequence[str], feature_set) -> tuple[str, np.ndarray]:
    """The channels a feature set selects, and the set's name.

    Parameters
    ----------
    channels : sequence of str, length C
    feature_set : str or (str, sequence of str)
        A Table I set name (:data:`FEATURE_SETS`), ``"all"`` (every channel), or a named set
        of :mod:`fnmatch` channel patterns (``("force", ["gripper.force.*"])``).

    Returns
    -------
    name : str
    mask : numpy.ndarray of bool, shape (C,)

    Raises
    ------
    InvalidInputError
        For a pattern set whose patterns are not strings, or empty.
    UnknownNameError
        For an unknown set name.
    """
    if isinstance(feature_set, str):
        if feature_set == "all":
            return "all", np.ones(len(channels), dtype=bool)
        return feature_set, set_mask(channels, feature_set)
    name, patterns = feature_set
    patterns = list(patterns)
    if not patterns or not all(isinstance(p, str) and p for p in patterns):
        raise InvalidInputError(f"feature set {name!r} must list channel patterns (non-empty "
                                f"strings such as 'gripper.force.*'); got {patterns!r}")
    return name, np.array([any(fnmatchcase(c, p) for p in patterns) for c in channels],
                          dtype=bool)


def feature_matrix(
    recordings: Sequence[HapticRecording],
    feature_set: str,
    channels: Sequence[str] | None = None,
) -> np.ndarray:
    """Feature vectors of several recordings, one row each.

    Parameters
    ----------
    recordings : sequence of HapticRecording, length n
        Each must hold every selected channel (lengths and rates may differ).
    feature_set : str
        One of :data:`FEATURE_SETS`.
    channels : sequence of str, optional
        Channel names that define the columns; default: the first recording's.

    Returns
    -------
    numpy.ndarray, shape (n, 9 * h)
        ``h`` selected channels in ``channels`` order, 9 features each (the 9 of one
        channel are adjacent).

    Raises
    ------
    UnknownNameError
        For an unknown feature set.
    RecordingError
        If a recording lacks a selected channel (names it).
    InvalidInputError
        If ``recordings`` is empty or the set selects no channel.
    """
    recs = list(recordings)
    if not recs:
        raise InvalidInputError("recordings is empty; need at least one HapticRecording")
    names = tuple(recs[0].channels if channels is None else channels)
    mask = set_mask(names, feature_set)
    selected = tuple(c for c, m in zip(names, mask, strict=True) if m)
    if not selected:
        raise InvalidInputError(
            f"feature set {feature_set!r} selects none of the {len(names)} channels"
        )
    return np.stack([recording_features(r, selected).reshape(-1) for r in recs])
