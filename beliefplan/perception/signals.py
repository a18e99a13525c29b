"""Recordings as fixed-size network inputs: resampled, standardized arrays and action codes.

The latent models see one probe as an array ``(T, C)`` (time by channel) of fixed length,
and its action as a vector: a one-hot of the action's name followed by its continuous
parameters (speed, depth, ...), standardized over the training recordings.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, RecordingError, UnknownNameError
from beliefplan.recording import HapticRecording

#: A channel whose standard deviation over the training data is below this is constant
#: there; it is centred but not scaled (scaling would blow up its rounding noise).
_STD_FLOOR = 1e-6


def resample(data: np.ndarray, length: int) -> np.ndarray:
    """Linear interpolation of a ``(T, C)`` signal onto ``length`` evenly spaced samples.

    Parameters
    ----------
    data : numpy.ndarray, shape (T, C)
    length : int

    Returns
    -------
    numpy.ndarray, shape (length, C)
    """
    n = data.shape[0]
    if n == 1:
        return np.repeat(data, length, axis=0)
    pos = np.linspace(0.0, n - 1, length)
    lo = np.minimum(np.floor(pos).astype(int), n - 2)
    w = (pos - lo)[:, None]
    return (1.0 - w) * data[lo] + w * data[lo + 1]


class SignalShaper:
    """Turns recordings into the models' inputs; fitted on the training recordings.

    Parameters
    ----------
    length : int
        Samples per probe after resampling (T).

    Attributes
    ----------
    channels_ : tuple of str, length C
        Every channel of the training recordings, in first-seen order. A recording without
        one of them (a one-arm probe) reads zero there, the channel's standardized mean.
    actions_ : tuple of str
        The fitted actions, sorted; the one-hot order.
    param_names_ : tuple of str
        Continuous action parameters seen in training, sorted.
    center_, scale_ : numpy.ndarray, shape (C,)
        Per-channel standardization.
    param_center_, param_scale_ : numpy.ndarray, shape (P,)
    """

    def __init__(self, length: int = 256):
        self.length = length

    def fit(self, recordings: Sequence[HapticRecording]) -> SignalShaper:
        recs = list(recordings)
        if not recs:
            raise InvalidInputError("recordings is empty; need at least one HapticRecording")
        seen: dict[str, None] = {}
        for i, r in enumerate(recs):
            if not isinstance(r, HapticRecording):
                raise InvalidInputError(f"recordings[{i}] is a {type(r).__name__}, "
                                        "not a HapticRecording")
            seen.update(dict.fromkeys(r.channels))
        self.channels_ = tuple(seen)
        x, present = self._raw(recs)
        # statistics over the recordings that hold each channel (one-arm probes lack the
        # other arm's channels)
        w = present[:, None, :].astype(float)
        n = np.maximum(present.sum(axis=0) * self.length, 1.0)
        self.center_ = (x * w).sum(axis=(0, 1)) / n
        std = np.sqrt((((x - self.center_) ** 2) * w).sum(axis=(0, 1)) / n)
        self.scale_ = np.where(std < _STD_FLOOR, 1.0, std)
        self.actions_ = tuple(sorted({r.action for r in recs}))
        names = set()
        for r in recs:
            names.update(k for k, v in r.params.items()
                         if isinstance(v, int | float) and not isinstance(v, bool))
        self.param_names_ = tuple(sorted(names))
        p = self._raw_params(recs)
        self.param_center_ = p.mean(axis=0)
        self.param_scale_ = np.where(p.std(axis=0) < _STD_FLOOR, 1.0, p.std(axis=0))
        return self

    @property
    def action_dim(self) -> int:
        """Length of an action code: one-hot plus continuous parameters."""
        return len(self.actions_) + len(self.param_names_)

    def _raw(self, recs: list) -> tuple[np.ndarray, np.ndarray]:
        """Resampled raw signals (zero where a channel is absent) and which are present."""
        index = {c: j for j, c in enumerate(self.channels_)}
        out = np.zeros((len(recs), self.length, len(self.channels_)))
        present = np.zeros((len(recs), len(self.channels_)), dtype=bool)
        for i, r in enumerate(recs):
            if not isinstance(r, HapticRecording):
                raise InvalidInputError(f"recordings[{i}] is a {type(r).__name__}, "
                                        "not a HapticRecording")
            src = [k for k, c in enumerate(r.channels) if c in index]
            if not src:
                raise RecordingError(
                    f"recordings[{i}] ({r.action}) holds none of the {len(self.channels_)} "
                    f"channels the model was fitted on (such as {self.channels_[0]!r})")
            dst = [index[r.channels[k]] for k in src]
            out[i][:, dst] = resample(r.data[:, src], self.length)
            present[i, dst] = True
        return out, present

    def _raw_params(self, recs: list) -> np.ndarray:
        out = np.full((len(recs), len(self.param_names_)), np.nan)
        for i, r in enumerate(recs):
            for j, k in enumerate(self.param_names_):
                v = r.params.get(k)
                if isinstance(v, int | float) and not isinstance(v, bool):
                    out[i, j] = float(v)
        # an action without a parameter sits at its training mean (0 once standardized)
        fill = getattr(self, "param_center_", None)
        if fill is None:
            seen = (~np.isnan(out)).sum(axis=0)
            fill = np.nansum(out, axis=0) / np.maximum(seen, 1)
        return np.where(np.isnan(out), fill, out)

    def signals(self, recordings: Sequence[HapticRecording]) -> np.ndarray:
        """Resampled, standardized signals.

        Returns
        -------
        numpy.ndarray of float32, shape (n, T, C)
        """
        x, present = self._raw(list(recordings))
        # an absent channel reads as its training mean: zero once standardized
        z = np.where(present[:, None, :], (x - self.center_) / self.scale_, 0.0)
        return z.astype(np.float32)

    def present(self, recordings: Sequence[HapticRecording]) -> np.ndarray:
        """Which of :attr:`channels_` each recording holds.

        Returns
        -------
        numpy.ndarray of bool, shape (n, C)
        """
        held = [set(r.channels) for r in recordings]
        return np.array([[c in h for c in self.channels_] for h in held],
                        dtype=bool).reshape(-1, len(self.channels_))

    def action_codes(self, recordings: Sequence[HapticRecording]) -> np.ndarray:
        """One-hot action names followed by standardized parameters.

        Returns
        -------
        numpy.ndarray of float32, shape (n, A + P)

        Raises
        ------
        UnknownNameError
            For an action the shaper was not fitted on.
        """
        recs = list(recordings)
        onehot = np.zeros((len(recs), len(self.actions_)), dtype=np.float32)
        for i, r in enumerate(recs):
            if r.action not in self.actions_:
                raise UnknownNameError("action", r.action, self.actions_)
            onehot[i, self.actions_.index(r.action)] = 1.0
        p = (self._raw_params(recs) - self.param_center_) / self.param_scale_
        return np.concatenate([onehot, p.astype(np.float32)], axis=1)

    def state(self) -> dict:
        """Everything :meth:`from_state` needs (plain numbers, lists and strings)."""
        return {"length": self.length, "channels": list(self.channels_),
                "actions": list(self.actions_), "param_names": list(self.param_names_),
                "center": self.center_.tolist(), "scale": self.scale_.tolist(),
                "param_center": self.param_center_.tolist(),
                "param_scale": self.param_scale_.tolist()}

    @classmethod
    def from_state(cls, state: dict) -> SignalShaper:
        obj = cls(int(state["length"]))
        obj.channels_ = tuple(state["channels"])
        obj.actions_ = tuple(state["actions"])
        obj.param_names_ = tuple(state["param_names"])
        for k in ("center", "scale", "param_center", "param_scale"):
            setattr(obj, f"{k}_", np.asarray(state[k], dtype=float))
        return obj
