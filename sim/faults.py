"""Fault injection for the kitchen: sensor channel dropout, noise bursts, a tool slipping.

A :class:`Faults` configuration is handed to :class:`~beliefplan.sim.Kitchen`
(``Kitchen(seed, faults=Faults(channel_dropout=0.2))`` or ``kitchen.faults = ...``). Three
kinds of fault, each with a probability per opportunity:

``channel_dropout``
    Per recorded channel and probe: the channel drops out for a stretch of the recording
    (a share of it drawn from ``dropout_span``) and reads zero (``"zero"``), or holds the
    last value it read before the stretch (``"hold"``); ``"either"`` draws one per stretch.
    Applied to the sampled recording, as a lost cable or a stale bus packet would.
``noise_burst``
    Per recorded channel and probe: a short burst (``burst_duration`` seconds) of
    Gaussian noise ``burst_gain`` times the channel's own sensor noise
    (:data:`beliefplan.sim.sensors.NOISE`; its quantum where that is zero), quantized like
    the channel; taxel counts stay within the converter's range.
``tool_slip``
    Per working tool and probe (and per knife press of a task action): the tool slides
    into the gripper along its axis by a distance drawn from ``slip_distance`` (m), over
    ``slip_time`` seconds, at a time drawn in the middle 60 % of the motion. In PyBullet
    the holding constraint's child pivot moves along the tool axis
    (``p.changeConstraint(..., jointChildPivot=...)``), and the contact model's tip, which
    the kitchen computes from the hand, moves with it: the tip rides up by the slip, the
    axial force drops and the probe goes less deep (a knife press may stall).

Determinism: every draw comes from a per-probe fault generator that is a child
(:meth:`numpy.random.Generator.spawn`) of the probe's noise generator, so the noise itself
is unchanged and a probe's faults depend only on the stream the kitchen or the runner gives
it (the same seed gives the same faults; the runner's results stay independent of the
number of workers). A knife press draws from the kitchen's own fault stream keyed by the
object, so a task action stays deterministic in the object. The number of draws does not
depend on the probabilities: a channel faulted at one level is faulted at every higher
level (levels are coupled, like common random numbers). Without faults nothing is drawn and
the kitchen behaves bit for bit as it does without this module.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.recording import HapticRecording
from beliefplan.sim import sensors
from beliefplan.validation import check_scalar

__all__ = ["DROPOUT_MODES", "Faults", "Slip", "apply_sensor_faults", "draw_slips",
           "fault_generator", "object_generator"]

#: What a dropped channel reads.
DROPOUT_MODES: tuple[str, ...] = ("zero", "hold", "either")

#: Share of the motion (by physics steps) in which a slip may start.
SLIP_WINDOW = (0.2, 0.8)

_PROBABILITIES = ("channel_dropout", "noise_burst", "tool_slip")
# range fields: (low bound, high bound) of both ends
_SPANS = {"dropout_span": (0.0, 1.0), "burst_duration": (0.0, 10.0),
          "slip_distance": (0.0, 0.05)}


def _number(name: str, value, low: float, high: float, *, open_low: bool = False) -> float:
    return check_scalar(value, name, "real", low=low, high=high, low_open=open_low,
                        context="Faults")


@dataclass(frozen=True)
class Faults:
    """What goes wrong in the kitchen, and how often (see the module docstring).

    Parameters
    ----------
    channel_dropout : float
        Probability in [0, 1] that a recorded channel drops out for a stretch of a probe.
    noise_burst : float
        Probability in [0, 1] that a recorded channel gets a noise burst during a probe.
    tool_slip : float
        Probability in [0, 1] that a working tool slips in the gripper during a probe or a
        knife press.
    dropout_span : (float, float)
        Length of a dropout as a share of the recording, ``0 < lo <= hi <= 1``.
    dropout_mode : {"zero", "hold", "either"}
        What a dropped channel reads.
    burst_duration : (float, float)
        Length of a burst in seconds, ``0 < lo <= hi <= 10``.
    burst_gain : float
        Burst noise std over the channel's sensor noise std, in [1, 1e4].
    slip_distance : (float, float)
        How far the tool slides into the gripper, m, ``0 < lo <= hi <= 0.05``.
    slip_time : float
        Seconds the slide takes, in (0, 1].

    Raises
    ------
    ParameterRangeError
        For a value outside its range (names the field and the range).
    InvalidInputError
        For a value of the wrong type or a range whose ends are out of order.
    UnknownNameError
        For an unknown ``dropout_mode``.
    """

    channel_dropout: float = 0.0
    noise_burst: float = 0.0
    tool_slip: float = 0.0
    dropout_span: tuple = (0.1, 0.5)
    dropout_mode: str = "either"
    burst_duration: tuple = (0.05, 0.25)
    burst_gain: float = 50.0
    slip_distance: tuple = (0.002, 0.008)
    slip_time: float = 0.05

    def __post_init__(self):
        for name in _PROBABILITIES:
            object.__setattr__(self, name, _number(name, getattr(self, name), 0.0, 1.0))
        for name, (low, high) in _SPANS.items():
            value = getattr(self, name)
            if isinstance(value, str) or not isinstance(value, Sequence) or len(value) != 2:
                raise InvalidInputError(f"Faults.{name} must be a pair (low, high); "
                                        f"got {value!r}")
            lo = _number(f"{name}[0]", value[0], low, high, open_low=True)
            hi = _number(f"{name}[1]", value[1], low, high, open_low=True)
            if hi < lo:
                raise InvalidInputError(f"Faults.{name} must be (low, high) with low <= high; "
                                        f"got {value!r}")
            object.__setattr__(self, name, (lo, hi))
        if self.dropout_mode not in DROPOUT_MODES:
            raise UnknownNameError("dropout mode", self.dropout_mode, DROPOUT_MODES)
        object.__setattr__(self, "burst_gain", _number("burst_gain", self.burst_gain, 1.0, 1e4))
        object.__setattr__(self, "slip_time",
                           _number("slip_time", self.slip_time, 0.0, 1.0, open_low=True))

    # -- construction ---------------------------------------------------------------
    @classmethod
    def at_level(cls, level: float, **overrides) -> Faults:
        """Every fault kind at one probability ``level`` in [0, 1] (a benchmark's axis).

        Parameters
        ----------
        level : float
        **overrides
            Other fields (or one of the probabilities, to switch a kind off).
        """
        lv = _number("level", level, 0.0, 1.0)
        return cls.from_mapping({**dict.fromkeys(_PROBABILITIES, lv), **overrides})

    @classmethod
    def from_mapping(cls, data: Mapping) -> Faults:
        """Build from a mapping of field names (e.g. parsed JSON); unknown keys are errors."""
        if not isinstance(data, Mapping):
            raise InvalidInputError(f"faults must be a mapping of settings; got "
                                    f"{type(data).__name__}")
        known = tuple(f.name for f in fields(cls))
        for key in data:
            if key not in known:
                raise UnknownNameError("fault setting", key, known)
        return cls(**data)

    @classmethod
    def coerce(cls, value) -> Faults:
        """``None`` (no faults), a :class:`Faults` or a mapping of its fields."""
        if value is None:
            return cls()
        if isinstance(value, Faults):
            return value
        if isinstance(value, Mapping):
            return cls.from_mapping(value)
        raise InvalidInputError(f"faults must be None, a Faults or a mapping; got "
                                f"{type(value).__name__}")

    def to_dict(self) -> dict:
        """Plain JSON values (pairs as lists); round-trips through :meth:`from_mapping`."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    # -- what is switched on ----------------------------------------------------------
    @property
    def active(self) -> bool:
        """Whether any fault can happen."""
        return any(getattr(self, n) > 0.0 for n in _PROBABILITIES)

    @property
    def sensor_active(self) -> bool:
        """Whether a sensor fault (dropout or burst) can happen."""
        return self.channel_dropout > 0.0 or self.noise_burst > 0.0


# ------------------------------------------------------------------------- generators
def fault_generator(rng: np.random.Generator) -> np.random.Generator:
    """A probe's fault generator: a child of its noise generator (which is not advanced).

    A generator without a seed sequence (built from a bare bit generator) cannot spawn;
    then one integer is drawn from it to seed the child.
    """
    try:
        return rng.spawn(1)[0]
    except (TypeError, ValueError, AttributeError):
        return np.random.default_rng(int(rng.integers(2**63)))


def object_generator(seq: np.random.SeedSequence, obj, what: str) -> np.random.Generator:
    """A generator keyed by the kitchen's fault stream, an object instance and a name.

    Parameters
    ----------
    seq : numpy.random.SeedSequence
        The kitchen's fault stream.
    obj : FoodObject
        Its category, true properties and placement key the stream (not its instance id,
        which counts the kitchen's draws and so depends on what the kitchen did before).
    what : str
        E.g. ``"press steady"``.
    """
    digest = hashlib.sha256()
    digest.update(f"{obj.category}|{what}".encode())
    digest.update(np.asarray(obj.properties, dtype=float).tobytes())
    digest.update(np.asarray(obj.offset, dtype=float).tobytes())
    words = np.frombuffer(digest.digest()[:16], dtype=np.uint32).tolist()
    return np.random.default_rng(np.random.SeedSequence(seq.entropy,
                                                        spawn_key=(*seq.spawn_key, *words)))


# ------------------------------------------------------------------------------ slips
@dataclass(frozen=True)
class Slip:
    """One tool slip: from physics step ``start``, over ``steps`` steps, ``distance`` m."""

    arm: str
    start: int
    steps: int
    distance: float

    def offsets(self) -> list[tuple[int, float]]:
        """(physics step, how far the tool has slid by then), one per step of the slide."""
        return [(self.start + j, self.distance * (j + 1) / self.steps)
                for j in range(self.steps)]


def draw_slips(faults: Faults, rng: np.random.Generator, arms: Sequence[str], n_steps: int,
               dt: float) -> tuple[Slip, ...]:
    """Which working tools slip during a motion of ``n_steps`` physics steps.

    Three uniforms per arm are drawn whatever ``faults.tool_slip`` is (coupled levels).

    Parameters
    ----------
    faults : Faults
    rng : numpy.random.Generator
    arms : sequence of str
        The arms holding a working tool, in a fixed order.
    n_steps : int
    dt : float
        Physics step, s.

    Returns
    -------
    tuple of Slip
    """
    u = rng.random((len(arms), 3))
    lo, hi = faults.slip_distance
    steps = max(1, int(round(faults.slip_time / dt)))
    out = []
    for arm, (hit, when, how_far) in zip(arms, u, strict=True):
        if hit >= faults.tool_slip:
            continue
        start = int(n_steps * (SLIP_WINDOW[0] + (SLIP_WINDOW[1] - SLIP_WINDOW[0]) * when))
        out.append(Slip(arm, start, min(steps, max(1, n_steps - start)),
                        lo + (hi - lo) * float(how_far)))
    return tuple(out)


# ----------------------------------------------------------------------- sensor faults
def _channel_scale(names: Sequence[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per channel: burst noise std unit, quantum, and whether it is a taxel count."""
    codes = [n.split(".")[1] for n in names]
    quantum = np.array([sensors.QUANTUM[c] for c in codes])
    noise = np.array([sensors.NOISE[c] or sensors.QUANTUM[c] for c in codes])
    taxel = np.array([c == "D3" for c in codes])
    return noise, quantum, taxel


def apply_sensor_faults(rec: HapticRecording, faults: Faults, rng: np.random.Generator,
                        events: Sequence[dict] = ()) -> HapticRecording:
    """A copy of a recording with dropouts and noise bursts (see the module docstring).

    The draws per channel are fixed in number (coupled levels); bursts are applied first,
    then dropouts (a dead channel carries no noise).

    Parameters
    ----------
    rec : HapticRecording
        Data of shape (T, C).
    faults : Faults
    rng : numpy.random.Generator
    events : sequence of dict
        Earlier fault events of the same probe (slips), kept in ``meta["faults"]``.

    Returns
    -------
    HapticRecording
        The same channels, rate, action and parameters; ``meta["faults"]`` lists every
        event as a dict (``kind`` ``"slip"``, ``"burst"`` or ``"dropout"``, the channel or
        arm, and where).
    """
    data = np.array(rec.data)
    t, c = data.shape
    burst_hit, burst_len, burst_at, drop_hit, drop_len, drop_at, drop_mode = rng.random((7, c))
    z = rng.standard_normal((t, c))
    noise, quantum, taxel = _channel_scale(rec.channels)
    out = [dict(e) for e in events]
    b_lo, b_hi = faults.burst_duration
    for j in np.flatnonzero(burst_hit < faults.noise_burst).tolist():
        n = min(t, max(1, int(round((b_lo + (b_hi - b_lo) * burst_len[j]) * rec.rate))))
        s = int(burst_at[j] * (t - n + 1))
        x = data[s:s + n, j] + faults.burst_gain * noise[j] * z[s:s + n, j]
        x = np.round(x / quantum[j]) * quantum[j]
        if taxel[j]:
            x = np.clip(x, 0.0, float(sensors.TAXEL_COUNTS))
        data[s:s + n, j] = x
        out.append({"kind": "burst", "channel": rec.channels[j], "start": s, "stop": s + n})
    d_lo, d_hi = faults.dropout_span
    for j in np.flatnonzero(drop_hit < faults.channel_dropout).tolist():
        n = min(t, max(1, int(round((d_lo + (d_hi - d_lo) * drop_len[j]) * t))))
        s = int(drop_at[j] * (t - n + 1))
        mode = faults.dropout_mode
        if mode == "either":
            mode = "zero" if drop_mode[j] < 0.5 else "hold"
        data[s:s + n, j] = 0.0 if mode == "zero" else data[max(s - 1, 0), j]
        out.append({"kind": "dropout", "channel": rec.channels[j], "start": s, "stop": s + n,
                    "mode": mode})
    return HapticRecording(data, rec.channels, rec.rate, rec.action, dict(rec.params),
                           {**rec.meta, "faults": tuple(out)})
