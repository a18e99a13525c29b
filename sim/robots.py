"""Robots as sensing profiles: what the kitchen's arms sense.

The kitchen's physics (the food, the tools, the contact models) is the same for every
robot; a profile changes the sensors between that physics and the
:class:`~beliefplan.recording.HapticRecording` (noise, quantization, sample-and-hold of a
slow sensor, the fingertip array); the arms move alike (the PR2's compliance is not
modelled: no measured tracking error was found to calibrate it against).

- ``panda`` (the default): a Franka Panda with joint-torque sensors and a Mini40-class
  wrist force/torque sensor, the kitchen as it always was.
- ``pr2``: the paper's Willow Garage PR2. Its joint efforts are estimated from motor
  currents, it has no wrist force/torque sensor (the wrench at the tool is estimated from
  those efforts), and each gripper reads a 22-element capacitive fingertip array at
  24.4 Hz. The numbers and their sources are listed on the docs page *Robots and
  difficulty*; those no source gives were chosen on the development seed 0 against
  perception only (Table II of the linear nu-SVR), as the benchmark protocol demands.

:class:`Robot` is a profile with a ``sensor_noise`` multiplier on every channel's noise
(a difficulty axis, default 1). ``Robot()`` (the Panda at noise 1) records bit-identically
to a kitchen without a profile.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError

#: The largest noise or variability multiplier accepted (x100 buries every signal).
MAX_MULTIPLIER = 100.0


@dataclass(frozen=True)
class SensingProfile:
    """One robot's sensors.

    Parameters
    ----------
    name : str
    description : str
    noise : dict of str to float or tuple of float
        Noise std per Table I input (``"C1"`` ... ``"D3"``), in the channel's units; a tuple
        gives one value per component (a joint, a fingertip element).
    quantum : dict of str to float
        Quantization step per Table I input.
    fingertip : {"panda", "pr2"}
        The finger pads' model (:class:`~beliefplan.sim.sensors.TaxelPad` or
        :class:`~beliefplan.sim.sensors.Pr2Fingertip`).
    pressure_rate : float or None
        Sample rate of the fingertip array, Hz, held between its samples at the recording
        rate; None: sampled with everything else.
    pressure_full_scale : float or None
        The fingertip array's range in counts: its noisy readings are clipped to
        [0, full scale] as its converter clips them (None: not clipped after the noise).
    """

    name: str
    description: str
    noise: dict
    quantum: dict
    fingertip: str = "panda"
    pressure_rate: float | None = None
    pressure_full_scale: float | None = None


#: The Panda's: joint-torque sensors, a Mini40-class wrist F/T sensor (~0.02 N), a taxel pad
#: read with everything else (E3 is recomputed from the sensed E1 and E2, so it gets no
#: noise of its own).
PANDA = SensingProfile(
    name="panda",
    description="Franka Panda: joint-torque sensors, a Mini40-class wrist F/T sensor, "
                "two 11-taxel finger pads",
    noise={"C1": 1e-4, "C2": 2e-4, "E1": 0.02, "E2": 0.05, "E3": 0.0, "D1": 0.02,
           "D2": 0.002, "D3": 8.0},
    quantum={"C1": 1e-5, "C2": 1e-5, "E1": 0.01, "E2": 0.01, "E3": 0.01, "D1": 0.005,
             "D2": 0.0005, "D3": 1.0},
)

# -- the PR2 ------------------------------------------------------------------------------
#: PR2 arm joint effort limits, N m (the PR2 URDF: 30 for the shoulder, upper-arm, elbow
#: and forearm joints, 10 for the two wrist joints).
PR2_EFFORT_LIMIT = (30.0, 30.0, 30.0, 30.0, 30.0, 10.0, 10.0)
#: Reach from the shoulder to the wrist, m (PR2 upper arm 0.400 m + forearm 0.321 m): the
#: lever that turns an effort error into a force error at the tool.
PR2_REACH = 0.721
#: Error of an effort estimated from motor current, as a share of the joint's effort limit
#: (transmission friction, cogging and current-sense noise; no datasheet gives it: chosen on
#: seed 0 against Table II of the linear nu-SVR among 0.3, 1 and 3 %, the nearest to the
#: paper's rows; see the docs page).
PR2_EFFORT_ERROR = 0.003
#: Fingertip array: counts per newton of each of the 22 elements (the PR2's
#: fingertip_pressure sensor_info: 600 on the back, 400 on the two sides, 600 on the four
#: corner and front-edge elements, 1600 on the 3x5 front array), read as int16 counts.
PR2_COUNTS_PER_N = (600.0, 400.0, 600.0, 600.0, 600.0, 600.0, 400.0) + (1600.0,) * 15
PR2_PRESSURE_FULL_SCALE = 32767.0
#: Element noise, N (capacitive elements with a drifting zero; assumed, see the docs page).
PR2_PRESSURE_NOISE = 0.05


def pr2_profile(effort_error: float = PR2_EFFORT_ERROR) -> SensingProfile:
    """The PR2's profile, with its effort estimates' error as a share of each joint's effort
    limit (``benchmarks/bench_difficulty.py pr2`` varies it to calibrate it)."""
    effort = tuple(effort_error * lim for lim in PR2_EFFORT_LIMIT)
    pressure = tuple(PR2_PRESSURE_NOISE * g for g in PR2_COUNTS_PER_N)
    pressure += (PR2_PRESSURE_NOISE * float(np.mean(PR2_COUNTS_PER_N)) / math.sqrt(22.0),)
    return SensingProfile(
        name="pr2",
        description="Willow Garage PR2 (the paper's robot): efforts from motor currents, "
                    "the tool's wrench estimated from them, 22-element fingertip arrays "
                    "at 24.4 Hz",
        # C: joint encoders through the arm's kinematics, as the Panda's; E1 is the
        # controller's command; E2 an estimate from current; D1, D2 from E2 through the
        # arm (force: the shoulder-side joints' error over the reach; torque: the wrist
        # joints' error)
        noise={"C1": 1e-4, "C2": 2e-4, "E1": 0.02, "E2": effort, "E3": 0.0,
               "D1": effort[0] / PR2_REACH, "D2": effort[-1], "D3": pressure},
        quantum={"C1": 1e-5, "C2": 1e-5, "E1": 0.01, "E2": 0.01, "E3": 0.01,
                 "D1": 0.01, "D2": 0.005, "D3": 1.0},
        fingertip="pr2",
        pressure_rate=24.4,
        pressure_full_scale=PR2_PRESSURE_FULL_SCALE,
    )


PROFILES: dict[str, SensingProfile] = {"panda": PANDA, "pr2": pr2_profile()}
DEFAULT_ROBOT = "panda"

def difficulty_levels() -> dict[str, dict[str, float]]:
    """The difficulty axis's levels per robot, ``{robot: {level: s}}``.

    The multiplier s (sensor noise x s, within-category variability x s) at which one
    probe's nearest prototype names the category about 90, 80 and 70 % of the time, found on
    the development seed 0 by perception alone (``benchmarks/bench_difficulty.py find``) and
    kept in ``difficulty.json`` beside this module (a level only picks multipliers, which
    enter the cache keys themselves, so the file is not part of the simulator's
    fingerprint).
    """
    return json.loads(_levels_text())


@cache
def _levels_text() -> str:
    return resources.files("beliefplan.sim").joinpath("difficulty.json").read_text(
        encoding="utf-8")


def difficulty_names() -> tuple[str, ...]:
    """The axis levels (``"d90"``, ``"d80"``, ``"d70"``)."""
    return ("d90", "d80", "d70")


def difficulty_level(name: str, robot: str = DEFAULT_ROBOT) -> float:
    """The multiplier of an axis level for a robot.

    Raises
    ------
    UnknownNameError
        For an unknown level or robot.
    InvalidInputError
        For a robot whose levels have not been found yet.
    """
    if not isinstance(name, str) or name not in difficulty_names():
        raise UnknownNameError("difficulty level", name, difficulty_names())
    if robot not in PROFILES:
        raise UnknownNameError("robot", robot, PROFILES)
    levels = difficulty_levels().get(robot, {})
    if not levels:
        raise InvalidInputError(
            f"robot {robot!r} has no difficulty levels yet (they are found on seed 0 by "
            f"'python benchmarks/bench_difficulty.py find --robots {robot}'); give "
            "--sensor-noise and --variability instead")
    if name not in levels:
        raise UnknownNameError(f"difficulty level of robot {robot!r}", name, levels)
    return levels[name]


def robot_names() -> tuple[str, ...]:
    """The robots a kitchen can be (``"panda"``, ``"pr2"``)."""
    return tuple(PROFILES)


def check_multiplier(name: str, value) -> float:
    """A noise or variability multiplier: a finite number in [0, 100].

    Raises
    ------
    InvalidInputError
        Naming ``name``, the range and the value given.
    """
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_)
    if ok:
        value = float(value)
        ok = math.isfinite(value) and 0.0 <= value <= MAX_MULTIPLIER
    if not ok:
        raise InvalidInputError(f"{name} must be a finite number in [0, {MAX_MULTIPLIER:g}]; "
                                f"got {value!r}")
    return value


class Robot:
    """A sensing profile and a multiplier on its sensor noise.

    Parameters
    ----------
    name : str
        One of :func:`robot_names` (default ``"panda"``).
    sensor_noise : float
        Multiplier on every channel's noise std, in [0, 100] (default 1).

    Raises
    ------
    UnknownNameError
        For an unknown robot, listing the known ones.
    InvalidInputError
        For a multiplier that is not a finite number in [0, 100].
    """

    def __init__(self, name: str = DEFAULT_ROBOT, sensor_noise: float = 1.0):
        if not isinstance(name, str) or name not in PROFILES:
            raise UnknownNameError("robot", name, PROFILES)
        self.name = name
        self.sensor_noise = check_multiplier("sensor_noise", sensor_noise)
        self.profile = PROFILES[name]

    @classmethod
    def coerce(cls, value=None, sensor_noise=None) -> Robot:
        """``None`` (the Panda), a robot name or a Robot; ``sensor_noise`` replaces its
        multiplier when given."""
        if value is None:
            value = DEFAULT_ROBOT
        if isinstance(value, Robot):
            return value if sensor_noise is None else Robot(value.name, sensor_noise)
        if isinstance(value, str):
            return cls(value, 1.0 if sensor_noise is None else sensor_noise)
        raise InvalidInputError(f"robot must be None, a robot name ({', '.join(PROFILES)}) "
                                f"or a Robot; got {type(value).__name__}")

    @property
    def is_default(self) -> bool:
        """Whether this is the Panda at noise 1 (the kitchen as it always was)."""
        return self.name == DEFAULT_ROBOT and self.sensor_noise == 1.0

    @property
    def key(self) -> str | None:
        """A hash of the profile's name and multiplier (None for the default): cache keys
        of data sets, models and outcomes include it."""
        if self.is_default:
            return None
        blob = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def to_dict(self) -> dict:
        """``{"name", "sensor_noise"}``; :meth:`from_dict` rebuilds the robot."""
        return {"name": self.name, "sensor_noise": self.sensor_noise}

    @classmethod
    def from_dict(cls, data) -> Robot:
        """The robot of :meth:`to_dict` (None: the default).

        Raises
        ------
        InvalidInputError
            For anything but a mapping with ``"name"`` and ``"sensor_noise"``.
        """
        if data is None:
            return cls()
        if not isinstance(data, dict) or set(data) != {"name", "sensor_noise"}:
            raise InvalidInputError(f"a robot is recorded as {{'name', 'sensor_noise'}}; "
                                    f"got {data!r}")
        return cls(data["name"], data["sensor_noise"])

    def noise(self, code: str, n: int) -> np.ndarray:
        """Noise std of a Table I input's ``n`` components, shape (n,), multiplier applied."""
        value = np.broadcast_to(np.asarray(self.profile.noise[code], dtype=float), (n,))
        return value * self.sensor_noise if self.sensor_noise != 1.0 else value.copy()

    def __eq__(self, other) -> bool:
        if not isinstance(other, Robot):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(("Robot", self.name, self.sensor_noise))

    def __reduce__(self):
        return (Robot, (self.name, self.sensor_noise))

    def __repr__(self) -> str:
        return f"Robot({self.name!r}, sensor_noise={self.sensor_noise:g})"

    def describe(self) -> str:
        """One line: the profile and its multiplier."""
        extra = "" if self.sensor_noise == 1.0 else f", sensor noise x{self.sensor_noise:g}"
        return f"{self.name} ({self.profile.description}{extra})"
