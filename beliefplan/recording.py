"""The haptic recording: what one information-gathering probe produced.

A channel is named ``"<source>.<sensor>.<component>"``: an arm, gripper or device, then a
sensor, then one of its components (``"gripper.force.z"``, ``"imu.A1.x"``). Each part is
letters, digits, ``_`` or ``-``. A sensor named by a Table I input code of Gemici & Saxena
(``C1`` ... ``D3``, :data:`INPUTS`) keeps that input's meaning and components, e.g.
``"right.D1.fz"``; its code's first letter is its feature set (C configuration, E effort,
D dynamics). Any source (the simulated kitchen, a real robot, a public data set) can build a
:class:`HapticRecording`; :meth:`HapticRecording.from_samples` takes timestamped samples at
an irregular rate.
"""

from __future__ import annotations

import numbers
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from beliefplan.errors import RecordingError, UnknownNameError

#: Table I inputs and their components, per arm.
INPUTS: dict[str, tuple[str, ...]] = {
    "C1": ("x", "y", "z"),
    "C2": ("qx", "qy", "qz", "qw"),
    "E1": tuple(f"j{i}" for i in range(1, 8)),
    "E2": tuple(f"j{i}" for i in range(1, 8)),
    "E3": ("norm",),
    "D1": ("fx", "fy", "fz"),
    "D2": ("tx", "ty", "tz"),
    "D3": (*(f"p{i:02d}" for i in range(1, 23)), "mean"),
}
CHANNELS_PER_ARM = sum(len(c) for c in INPUTS.values())  # 51, as in Table I
#: Sample rates a recording may have, Hz (closed range). Haptic sensors sample at 100 Hz to
#: a few kHz (the paper's and the kitchen's at 120 Hz, force-torque sensors up to 7 kHz)
#: and contact microphones at tens of kHz. The spectral features zero-pad every recording
#: to 8 s of samples, so their memory grows with the rate whatever the length: about
#: 0.65 GB and 3 s for 102 channels at 100 kHz, terabytes at 1 GHz. Below 1 Hz the Nyquist
#: frequency lies under the lowest band edge (0.5 Hz) and the features see nothing.
RATE_RANGE = (1.0, 100_000.0)
#: Largest magnitude a sample may have. No physical reading comes near it; the spectral
#: features square and sum the samples, which overflows to inf from about 1e154.
MAX_ABS_SAMPLE = 1e100


def arm_channels(arm: str) -> tuple[str, ...]:
    """Channel names of one arm, in Table I order.

    Parameters
    ----------
    arm : str
        Arm name, e.g. ``"left"``.

    Returns
    -------
    tuple of str, length 51
    """
    return tuple(f"{arm}.{code}.{comp}" for code, comps in INPUTS.items() for comp in comps)


def channel_set(name: str) -> str | None:
    """The Table I input set ("C", "E" or "D") of a channel name.

    Returns
    -------
    str or None
        None for a sensor that is not a Table I input (it belongs to no Table I set).

    Raises
    ------
    RecordingError
        If the name does not follow ``"<source>.<sensor>.<component>"``.
    """
    _check_name(name, 0)
    sensor = name.split(".")[1]
    return sensor[0] if sensor in INPUTS else None


#: One part of a channel name: what a file's column header or a Python identifier can hold.
_PART = re.compile(r"[A-Za-z0-9_\-]+")


def _check_name(name: object, index: int) -> None:
    parts = name.split(".") if isinstance(name, str) else []
    if len(parts) != 3 or not all(_PART.fullmatch(p) for p in parts):
        raise RecordingError(
            f"channel {index} is named {name!r}; expected '<source>.<sensor>.<component>', "
            f"three non-empty parts of letters, digits, '_' or '-' (e.g. 'gripper.force.z')"
        )
    sensor, component = parts[1], parts[2]
    if sensor in INPUTS and component not in INPUTS[sensor]:
        # a Table I code keeps its meaning: its components are fixed
        raise RecordingError(
            f"channel {index} is named {name!r}: Table I input {sensor!r} has components "
            f"{', '.join(INPUTS[sensor])}; got {component!r} (name another sensor for other data)"
        )


def _check_rate(rate: object) -> float:
    # float() would take "120" and True; numbers.Real covers numpy's scalars too
    low, high = RATE_RANGE
    if not isinstance(rate, numbers.Real) or isinstance(rate, bool | np.bool_):
        raise RecordingError(f"rate must be a real number of Hz in [{low:g}, {high:g}]; "
                             f"got {type(rate).__name__} {rate!r}")
    value = float(rate)
    if not low <= value <= high:  # NaN fails too
        raise RecordingError(f"rate must be a sample rate in [{low:g}, {high:g}] Hz; "
                             f"got {value!r}")
    return value


def _real_array(data) -> np.ndarray:
    """``data`` as a new float array; complex values are refused, as a cast would silently
    drop their imaginary part."""
    try:
        raw = np.asarray(data)
        values = None if np.iscomplexobj(raw) else np.array(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise RecordingError(f"data must be a numeric (T, C) array: {exc}") from None
    if values is None:
        raise RecordingError("data must be real; got complex values")
    return values


@dataclass(frozen=True, eq=False)
class HapticRecording:
    """One probe's haptic signals.

    Parameters
    ----------
    data : numpy.ndarray, shape (T, C)
        Samples over time, one column per channel; finite floats of magnitude at most
        :data:`MAX_ABS_SAMPLE`.
    channels : sequence of str, length C
        Channel names (see the module docstring); unique.
    rate : int, float or numpy number
        Sample rate in Hz, within :data:`RATE_RANGE` (stored as a float).
    action : str
        Name of the information-gathering action that produced it.
    params : mapping
        The action's parameters (speed, depth, ...).
    meta : mapping
        Provenance: seed, ``sim_steps``, object category, ...

    Raises
    ------
    RecordingError
        On a wrong shape, a channel count that does not match the names, a bad or
        duplicate name, a NaN/inf or huge sample (naming the channel and the sample), or a
        rate that is not a real number (a string or a bool is not) or lies outside
        :data:`RATE_RANGE`.
    """

    data: np.ndarray
    channels: tuple[str, ...]
    rate: float
    action: str
    params: Mapping = field(default_factory=dict)
    meta: Mapping = field(default_factory=dict)

    def __post_init__(self):
        data = _real_array(self.data)  # a private copy: freezing it leaves the caller's be
        if data.ndim != 2:
            raise RecordingError(f"data must be 2-D (T, C); got shape {data.shape}")
        if isinstance(self.channels, str) or not isinstance(self.channels, Iterable):
            raise RecordingError(f"channels must be a sequence of channel names; got "
                                 f"{type(self.channels).__name__}")
        channels = tuple(self.channels)
        if data.shape[1] != len(channels):
            missing = (
                f"column {len(channels)} has no channel name"
                if data.shape[1] > len(channels)
                else f"channel {channels[data.shape[1]]!r} has no data column"
            )
            raise RecordingError(
                f"data has {data.shape[1]} columns but {len(channels)} channel names: {missing}"
            )
        if data.shape[0] < 2:
            raise RecordingError(f"a recording needs at least 2 samples; got {data.shape[0]}")
        for i, name in enumerate(channels):
            _check_name(name, i)
        if len(set(channels)) != len(channels):
            dup = next(c for c in channels if channels.count(c) > 1)
            raise RecordingError(f"channel {dup!r} appears more than once")
        bad = ~np.isfinite(data)
        if bad.any():
            t, c = np.argwhere(bad)[0]
            raise RecordingError(
                f"channel {channels[c]!r} has a non-finite value ({data[t, c]}) at sample {t}"
            )
        huge = np.abs(data) > MAX_ABS_SAMPLE
        if huge.any():
            t, c = np.argwhere(huge)[0]
            raise RecordingError(
                f"channel {channels[c]!r} has a value of magnitude above {MAX_ABS_SAMPLE:g} "
                f"({data[t, c]:g}) at sample {t}"
            )
        rate = _check_rate(self.rate)
        if not isinstance(self.action, str) or not self.action:
            raise RecordingError(f"action must be a non-empty string; got {self.action!r}")
        for name in ("params", "meta"):
            if not isinstance(getattr(self, name), Mapping):
                raise RecordingError(f"{name} must be a mapping; got "
                                     f"{type(getattr(self, name)).__name__}")
        data.setflags(write=False)
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "channels", channels)
        object.__setattr__(self, "rate", rate)
        object.__setattr__(self, "params", MappingProxyType(dict(self.params)))
        object.__setattr__(self, "meta", MappingProxyType(dict(self.meta)))

    @classmethod
    def from_samples(cls, t, data, channels: Sequence[str], action: str, params=None,
                     meta=None, rate: float | None = None) -> HapticRecording:
        """A recording from timestamped samples, resampled to a uniform rate.

        Real sensors rarely deliver samples at exactly their nominal rate; the spectral
        features assume uniform spacing, so the samples are linearly interpolated onto a
        uniform grid from the first to the last timestamp.

        Parameters
        ----------
        t : array_like, shape (T,)
            Timestamps in seconds, strictly increasing, finite.
        data : array_like, shape (T, C)
            One row per timestamp, one column per channel.
        channels : sequence of str, length C
        action : str
        params, meta : mapping, optional
        rate : float, optional
            The uniform rate, Hz; default the inverse of the median sample interval.

        Returns
        -------
        HapticRecording
            ``meta`` gains ``"resampled_from"``: ``{"samples": T, "rate_hz": the rate,
            "largest_gap_s": the largest interval between two timestamps,
            "median_interval_s": ...}``.

        Raises
        ------
        RecordingError
            On timestamps that are not finite, not one per data row, or not strictly
            increasing (naming the first sample that repeats or goes back), and on every
            check of the constructor.
        """
        try:
            ts = np.array(t, dtype=float)
        except (TypeError, ValueError):
            raise RecordingError("t must be a numeric array of timestamps in seconds") from None
        if ts.ndim != 1:
            raise RecordingError(f"t must be 1-D (T,); got shape {ts.shape}")
        raw = np.asarray(data)
        if raw.ndim != 2 or raw.shape[0] != ts.shape[0]:
            raise RecordingError(f"data must be (T, C) with T = {ts.shape[0]} rows, one per "
                                 f"timestamp; got shape {raw.shape}")
        if ts.shape[0] < 2:
            raise RecordingError(f"a recording needs at least 2 samples; got {ts.shape[0]}")
        bad = ~np.isfinite(ts)
        if bad.any():
            raise RecordingError(f"t has a non-finite timestamp ({ts[bad][0]}) at sample "
                                 f"{int(np.flatnonzero(bad)[0])}")
        dt = np.diff(ts)
        if (dt <= 0).any():
            i = int(np.flatnonzero(dt <= 0)[0]) + 1
            what = "repeats" if dt[i - 1] == 0 else "goes back from"
            raise RecordingError(f"timestamps must be strictly increasing: sample {i} "
                                 f"(t = {ts[i]:g} s) {what} sample {i - 1} (t = {ts[i - 1]:g} s)")
        median = float(np.median(dt))
        rate = _check_rate(1.0 / median if rate is None else rate)
        n = int(np.floor((ts[-1] - ts[0]) * rate + 1e-9)) + 1
        grid = ts[0] + np.arange(n) / rate
        values = _real_array(raw)
        # the constructor checks the resampled values (finite, not huge)
        resampled = np.column_stack([np.interp(grid, ts, values[:, c])
                                     for c in range(values.shape[1])])
        info = {"samples": int(ts.shape[0]), "rate_hz": rate,
                "largest_gap_s": float(dt.max()), "median_interval_s": median}
        return cls(resampled, channels, rate, action, {} if params is None else params,
                   {**({} if meta is None else dict(meta)), "resampled_from": info})

    def __reduce__(self):  # read-only mappings do not pickle; rebuild (and revalidate) instead
        return (HapticRecording, (np.array(self.data), self.channels, self.rate, self.action,
                                  dict(self.params), dict(self.meta)))

    @property
    def n_samples(self) -> int:
        """Number of samples T."""
        return self.data.shape[0]

    @property
    def duration(self) -> float:
        """Length in seconds."""
        return self.n_samples / self.rate

    def channel(self, name: str) -> np.ndarray:
        """One channel's samples, shape (T,)."""
        try:
            return self.data[:, self.channels.index(name)]
        except ValueError:
            raise UnknownNameError("channel", name, self.channels) from None

    def select(self, names: Sequence[str]) -> np.ndarray:
        """Columns for the given channel names, shape (T, len(names)).

        Raises
        ------
        RecordingError
            Naming the first channel the recording lacks.
        """
        if isinstance(names, str) or not isinstance(names, Iterable):
            raise RecordingError(f"select takes a sequence of channel names (channel() takes "
                                 f"one); got {type(names).__name__}")
        names = list(names)
        index = {c: i for i, c in enumerate(self.channels)}
        missing = [n for n in names if not isinstance(n, str) or n not in index]
        if missing:
            raise RecordingError(
                f"recording of action {self.action!r} lacks channel {missing[0]!r} "
                f"({len(missing)} missing of {len(names)} expected; it has {len(self.channels)})"
            )
        return self.data[:, [index[n] for n in names]]
