"""The haptic recording: what one information-gathering probe produced.

Channels follow Table I of Gemici & Saxena, per arm. A channel is named
``"<arm>.<input>.<component>"``, e.g. ``"right.D1.fz"``; the input code's first letter
is its set (C configuration, E effort, D dynamics). Any source (the simulated kitchen,
a real robot, a public data set) can build a :class:`HapticRecording`.
"""

from __future__ import annotations

import numbers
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


def channel_set(name: str) -> str:
    """The input set ("C", "E" or "D") of a channel name.

    Raises
    ------
    RecordingError
        If the name does not follow ``"<arm>.<input>.<component>"``.
    """
    _check_name(name, 0)
    return name.split(".")[1][0]


def _check_name(name: object, index: int) -> None:
    parts = name.split(".") if isinstance(name, str) else []
    valid = len(parts) == 3 and parts[0] and parts[1] in INPUTS and parts[2] in INPUTS[parts[1]]
    if not valid:
        raise RecordingError(
            f"channel {index} is named {name!r}; expected '<arm>.<input>.<component>' "
            f"with input in {sorted(INPUTS)} and its Table I components"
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
        try:  # a private copy: freezing it must not freeze the caller's array
            raw = np.asarray(self.data)
            # a cast of complex values would silently drop the imaginary part
            data = None if np.iscomplexobj(raw) else np.array(raw, dtype=float)
        except (TypeError, ValueError) as exc:
            raise RecordingError(f"data must be a numeric (T, C) array: {exc}") from None
        if data is None:
            raise RecordingError("data must be real; got complex values")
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
