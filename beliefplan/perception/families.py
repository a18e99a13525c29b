"""Feature families of a recording beyond Table I's spectra.

Table I's log-spectral bands (:mod:`beliefplan.perception.features`) remove each channel's
mean and keep only how it moves below 16 Hz: levels, peaks, slopes and every relation
between two channels are gone. That suits the kitchen, whose probes move at a few hertz,
but not a lab whose label is a peak force, a stiffness (force over position) or a
resonance at tens of hertz. Five families, each a function of one recording:

``"spectra"``
    Table I's 9 log band powers per channel, unchanged.
``"time"``
    20 statistics per channel (:data:`TIME_NAMES`): level (mean, RMS, start, end),
    spread (std, min, max, range, quantiles), the peak's and trough's time (as a share of
    the duration), the least-squares slope over each quarter (units per second) and the
    rate of crossings of the mean (per second).
``"frequency"``
    6 spectral summaries per channel over the whole band up to Nyquist, in hertz
    (:data:`FREQUENCY_NAMES`): the frequency of the largest peak, the centroid and spread
    of the power, the frequencies below which 50 % and 90 % of it lie, and the log total
    power. Table I's bands end at 16 Hz and are kept as the paper has them; a tap's
    resonance at tens of hertz, or a texture's vibration, lies above them.
``"cross"``
    For each ordered pair of channels ``(a, b)``, ``a`` regressed on ``b`` by least
    squares: slope and intercept over the whole recording, slope over its first half, and
    (once per unordered pair) the correlation. A stiffness is the slope of a force on a
    position. Pairs grow as the square of the channels, so the family reads at most
    :data:`MAX_CROSS_CHANNELS` channels.
``"catch22"``
    The 22 canonical time-series features of Lubba et al. (2019) per channel, computed by
    ``pycatch22``: autocorrelation, periodicity, distribution and fluctuation statistics
    (e.g. ``CO_FirstMin_ac``, the first minimum of the autocorrelation, is half a
    resonance's period, in samples). Chosen over aeon's MiniRocket: aeon cannot be
    imported beside NumPy 2.4 (numba refuses it; measured), and catch22 is 22 named
    numbers per channel with no fit (1.7 ms per 1,000-sample series, measured), where
    MiniRocket fits some 10,000 random-kernel features to the training series, thousands
    per 20-60 probes (not measured on the labs).

Every feature is named ``(channel, name)``; a pair feature is named by its response
channel ``a``, its name holding ``b`` (``"slope_on[gripper.pos.x]"``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception.features import EPS, FEATURE_NAMES, recording_features
from beliefplan.recording import HapticRecording

#: The feature families, in the order their columns are laid out.
FAMILIES: tuple[str, ...] = ("spectra", "time", "frequency", "cross", "catch22")
#: The ``"cross"`` family reads at most this many channels (132 ordered pairs).
MAX_CROSS_CHANNELS = 12
_QUANTILES = (0.1, 0.25, 0.5, 0.75, 0.9)
#: Names of the ``"time"`` family's features of one channel, in output order.
TIME_NAMES: tuple[str, ...] = (
    "mean", "rms", "start", "end", "std", "min", "max", "range",
    *(f"q{int(q * 100):02d}" for q in _QUANTILES),
    "peak_time", "trough_time",
    *(f"slope[q{i}]" for i in range(1, 5)),
    "mean_cross_rate",
)
#: Names of the ``"frequency"`` family's features of one channel, in output order.
FREQUENCY_NAMES: tuple[str, ...] = ("peak_hz", "centroid_hz", "spread_hz", "median_hz",
                                    "rolloff90_hz", "log_power")
_CROSS_NAMES = ("slope_on[{b}]", "intercept_on[{b}]", "slope_on[{b}]@first_half")
_EDGE_SHARE = 0.05  # start / end: the mean of the first / last 5 % of the samples
_MIN_STD = 1e-12  # a channel moving less than this share of its peak is constant


def parse_families(value) -> tuple[str, ...]:
    """Families named by ``"time+cross"`` or a sequence of names, in :data:`FAMILIES` order.

    Raises
    ------
    UnknownNameError
        For a name not in :data:`FAMILIES`.
    InvalidInputError
        For an empty value.
    """
    names = value.split("+") if isinstance(value, str) else list(value)
    names = [str(n).strip() for n in names]
    if not names or not all(names):
        raise InvalidInputError(f"a feature family must name at least one of "
                                f"{', '.join(FAMILIES)}; got {value!r}")
    for n in names:
        if n not in FAMILIES:
            raise UnknownNameError("feature family", n, FAMILIES)
    return tuple(f for f in FAMILIES if f in names)


def family_name(families: Sequence[str]) -> str:
    """The ``"+"``-joined name of a combination, e.g. ``"time+cross"``."""
    return "+".join(families)


def _time(x: np.ndarray, rate: float) -> np.ndarray:
    """(C, 20) time statistics of the columns of ``x`` (T, C)."""
    T = len(x)
    edge = max(1, int(round(_EDGE_SHARE * T)))
    mean = x.mean(axis=0)
    lo, hi = x.min(axis=0), x.max(axis=0)
    span = max(T - 1, 1)
    slopes = []
    for seg in np.array_split(np.arange(T), 4):
        if len(seg) < 2:
            slopes.append(np.zeros(x.shape[1]))
            continue
        t = seg / rate
        tc = t - t.mean()
        xs = x[seg]
        slopes.append(tc @ (xs - xs.mean(axis=0)) / (tc @ tc))
    above = x > mean
    crossings = np.count_nonzero(above[1:] != above[:-1], axis=0)
    return np.column_stack([
        mean, np.sqrt(np.mean(x**2, axis=0)), x[:edge].mean(axis=0), x[-edge:].mean(axis=0),
        x.std(axis=0), lo, hi, hi - lo, *np.quantile(x, _QUANTILES, axis=0),
        np.argmax(x, axis=0) / span, np.argmin(x, axis=0) / span, *slopes,
        crossings * rate / max(T - 1, 1),
    ])


def _frequency(x: np.ndarray, rate: float) -> np.ndarray:
    """(C, 6) spectral summaries in Hz of the columns of ``x`` (T, C), mean removed.

    A Hann-windowed periodogram (the DC line dropped); a flat channel gets zeros and the
    log of :data:`~beliefplan.perception.features.EPS`.
    """
    T = len(x)
    xc = (x - x.mean(axis=0)) * np.hanning(T)[:, None]
    power = np.abs(np.fft.rfft(xc, axis=0)[1:]) ** 2
    freqs = np.fft.rfftfreq(T, d=1.0 / rate)[1:]
    total = power.sum(axis=0)
    out = np.zeros((x.shape[1], 6))
    out[:, 5] = np.log10(total / max(T, 1) + EPS)
    if len(freqs) == 0:
        return out
    live = total > 0
    share = np.divide(power, total, out=np.zeros_like(power), where=live)
    cum = np.cumsum(share, axis=0)
    centroid = freqs @ share
    out[:, 0] = np.where(live, freqs[np.argmax(power, axis=0)], 0.0)
    out[:, 1] = centroid
    out[:, 2] = np.sqrt(np.maximum((freqs[:, None] - centroid) ** 2 * share, 0).sum(axis=0))
    for col, q in ((3, 0.5), (4, 0.9)):
        out[:, col] = np.where(live, freqs[np.minimum(np.argmax(cum >= q, axis=0),
                                                       len(freqs) - 1)], 0.0)
    return out


def _regress(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Least-squares slope and intercept of ``a`` on ``b`` (slope 0 for a constant ``b``)."""
    bc = b - b.mean()
    var = float(bc @ bc)
    slope = float(bc @ (a - a.mean())) / var if var > 0.0 else 0.0
    return slope, float(a.mean() - slope * b.mean())


def _cross(x: np.ndarray) -> np.ndarray:
    """Pair features of the columns of ``x`` (T, C), in :func:`family_names` order."""
    C = x.shape[1]
    half = x[: max(2, len(x) // 2)]
    out = []
    for i in range(C):
        for j in range(C):
            if i != j:
                s, c = _regress(x[:, i], x[:, j])
                out += [s, c, _regress(half[:, i], half[:, j])[0]]
    for i in range(C):
        for j in range(i + 1, C):
            sa, sb = x[:, i].std(), x[:, j].std()
            out.append(float(np.mean((x[:, i] - x[:, i].mean()) * (x[:, j] - x[:, j].mean()))
                             / (sa * sb)) if sa > 0 and sb > 0 else 0.0)
    return np.array(out)


def _catch22(x: np.ndarray) -> np.ndarray:
    """(C, 22) catch22 features; a constant channel, or a feature undefined for a series,
    gives 0."""
    try:
        import pycatch22
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise InvalidInputError("the 'catch22' feature family needs pycatch22 "
                                "(pip install pycatch22)") from exc
    # catch22 z-scores each series itself (so this changes no feature), but its C code
    # crashes the interpreter on samples near 1e-170; a channel that does not move gets 0
    peak = np.abs(x).max(axis=0)
    x = x / np.where(peak > 0, peak, 1.0)  # so that the variance of tiny samples is no 0
    std = x.std(axis=0)
    rows = [pycatch22.catch22_all(((x[:, c] - x[:, c].mean()) / std[c]).tolist())["values"]
            if std[c] > _MIN_STD else [0.0] * 22 for c in range(x.shape[1])]
    return np.nan_to_num(np.array(rows, dtype=float), nan=0.0, posinf=0.0, neginf=0.0)


def _catch22_names() -> tuple[str, ...]:
    import pycatch22

    return tuple(pycatch22.catch22_all([0.0, 1.0, 0.0, 1.0] * 4)["names"])


def family_names(channels: Sequence[str], family: str) -> list[tuple[str, str]]:
    """The ``(channel, feature)`` names of one family's columns.

    Parameters
    ----------
    channels : sequence of str, length C
    family : str
        One of :data:`FAMILIES`.

    Returns
    -------
    list of (str, str)
    """
    if family == "spectra":
        return [(c, f) for c in channels for f in FEATURE_NAMES]
    if family == "time":
        return [(c, f) for c in channels for f in TIME_NAMES]
    if family == "frequency":
        return [(c, f) for c in channels for f in FREQUENCY_NAMES]
    if family == "catch22":
        return [(c, f) for c in channels for f in _catch22_names()]
    if family == "cross":
        pairs = [(a, n.format(b=b)) for a in channels for b in channels if a != b
                 for n in _CROSS_NAMES]
        corr = [(a, f"corr[{b}]") for i, a in enumerate(channels) for b in channels[i + 1:]]
        return pairs + corr
    raise UnknownNameError("feature family", family, FAMILIES)


def check_family_channels(family: str, n_channels: int) -> None:
    """Refuse the ``"cross"`` family on more than :data:`MAX_CROSS_CHANNELS` channels."""
    if family == "cross" and n_channels > MAX_CROSS_CHANNELS:
        raise InvalidInputError(
            f"the 'cross' feature family reads at most {MAX_CROSS_CHANNELS} channels (its "
            f"pairs grow as their square); got {n_channels}: choose them with feature_sets "
            "patterns, or leave 'cross' out")


def family_features(rec: HapticRecording, channels: Sequence[str], family: str) -> np.ndarray:
    """One family's features of one recording.

    Parameters
    ----------
    rec : HapticRecording
    channels : sequence of str, length C
        Channels to read, in this order; ``rec`` must hold them.
    family : str
        One of :data:`FAMILIES`.

    Returns
    -------
    numpy.ndarray, shape (F,)
        In :func:`family_names` order.
    """
    if family == "spectra":
        return recording_features(rec, channels).reshape(-1)
    check_family_channels(family, len(channels))
    x = rec.select(tuple(channels))
    if family == "time":
        return _time(x, rec.rate).reshape(-1)
    if family == "frequency":
        return _frequency(x, rec.rate).reshape(-1)
    if family == "cross":
        return _cross(x)
    if family == "catch22":
        return _catch22(x).reshape(-1)
    raise UnknownNameError("feature family", family, FAMILIES)


def features_of(rec: HapticRecording, channels: Sequence[str],
                families: Sequence[str]) -> np.ndarray:
    """Several families' features of one recording, concatenated in the given order."""
    return np.concatenate([family_features(rec, channels, f) for f in families])
