"""Synthetic labs: small sets of haptic recordings from physically simple experiments.

A perceiver trained on the robot kitchen should also learn from another lab's data. Each
synthetic lab here is such a lab in miniature: a few dozen objects, one or more probes of
each, a continuous label with units, and a *physical reference model*, the one feature a
physicist would compute from the signals (:func:`physical_feature`) and the straight line
from it to the label (:func:`physical_rmse`). A perceiver that does not come near the
reference on a lab has not transferred.

The labs (:data:`LABS`):

``squeeze``
    A gripper closes on a fruit from contact. ``gripper.pos.x`` (closure, mm) follows a
    smooth ramp of random depth and speed; ``gripper.force.x`` (N) is
    ``k x + c x**2`` (the flesh stiffens as it compresses) plus a force offset and noise.
    Label: the stiffness ``k`` (N/mm). Reference: the least-squares slope of force on
    position over the first half of the samples. Irregular timestamps, 77-100 Hz.
``rupture``
    A probe pushes into an object until it breaks. ``probe.pos.z`` (mm), ``probe.force.z``
    (N): the force rises with a random stiffness until it reaches the break force ``F``,
    then drops to a random residual. The load cell has a finite bandwidth (a first-order
    low-pass of random time constant), so a fast break reads low. Label: ``F`` (N).
    Reference: the largest force. Irregular timestamps, 100-200 Hz.
``tap``
    A hammer taps an object that rings. ``hammer.force.z`` (N) is a half-sine pulse;
    ``imu.acc.z`` (m/s^2) is the response of a damped oscillator of natural frequency
    ``f0`` to it. Label: ``f0`` (Hz). Reference: the frequency of the largest peak of the
    acceleration's spectrum, ``rate / T`` (about 2 Hz) bins apart; the IMU's own mass
    lowers the measured resonance (mass loading), and heavy damping and a long contact
    shift the peak. Uniform sampling, 500-1000 Hz, about 0.5 s.
``imu``
    An object carrying an IMU is moved by hand: shaken along x, twisted about z, or a mix.
    Six channels ``imu.acc.*`` (m/s^2, gravity included) and ``imu.gyro.*`` (rad/s). Label:
    the rotation share (0 a pure shake, 1 a pure twist, uniform in between for a mix).
    Reference: ``R(gyro.z) / (R(gyro.z) + R(acc.x) / IMU_SCALE)``, ``R`` the RMS about the
    mean. The hand's habit (twisting or shaking harder than the share says), the IMU's
    tilt and its offset from the twist axis (tangential and centripetal acceleration) blur
    the share. Irregular timestamps, 50-100 Hz, 2-4 s.

Every object has its own hidden parameters (the label and the nuisances that belong to the
object); several probes of one object share them and differ in the action's execution,
the sample rate, the duration and the noise. All randomness comes from
``numpy.random.default_rng(seed)``: one seed gives bit-identical labs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.properties import PropertySpace
from beliefplan.recording import HapticRecording
from beliefplan.validation import check_scalar

__all__ = ["IMU_SCALE", "LABS", "SyntheticLab", "make_lab", "physical_feature",
           "physical_rmse"]

#: The synthetic labs, by name (also each recording's action name).
LABS: tuple[str, ...] = ("squeeze", "rupture", "tap", "imu")

#: Linear acceleration (m/s^2, RMS) of a shake that the ``imu`` lab's hands put the same
#: effort into as a twist of 1 rad/s RMS: it turns ``acc.x`` into the units of ``gyro.z``
#: so that the rotation share of a motion reads as the share of the two RMS values.
IMU_SCALE = 2.0
_G = 9.81  # m/s^2

#: Each lab's label space: the range the generator draws the label from.
_SPACES = {
    # ripe soft fruit (a tomato, a plum) to a firm one (an apple) under a gripper's pads
    "squeeze": PropertySpace(["stiffness"], 0.3, 3.0, ["N/mm"]),
    # a cracker, a biscuit, a nut under a probe
    "rupture": PropertySpace(["break_force"], 5.0, 50.0, ["N"]),
    # first bending or breathing mode of a small fruit or vegetable
    "tap": PropertySpace(["resonance"], 20.0, 80.0, ["Hz"]),
    "imu": PropertySpace(["rotation_share"], 0.0, 1.0, [""]),
}
_PHYSICAL_NAMES = {
    "squeeze": "slope of force on position, first half (N/mm)",
    "rupture": "largest force (N)",
    "tap": "frequency of the largest peak of the acceleration spectrum (Hz)",
    "imu": "RMS(gyro.z) / (RMS(gyro.z) + RMS(acc.x) / IMU_SCALE), RMS about the mean",
}
_CHANNELS = {
    "squeeze": ("gripper.pos.x", "gripper.force.x"),
    "rupture": ("probe.pos.z", "probe.force.z"),
    "tap": ("hammer.force.z", "imu.acc.z"),
    "imu": tuple(f"imu.{s}.{c}" for s in ("acc", "gyro") for c in "xyz"),
}


@dataclass(frozen=True, eq=False)
class SyntheticLab:
    """One synthetic lab's probes, labels and physical reference feature.

    Attributes
    ----------
    name : str
        The lab (one of :data:`LABS`); every recording's action has this name.
    recordings : list of HapticRecording, length n
    y : numpy.ndarray, shape (n, 1)
        Labels in ``properties``' units; the probes of one object share theirs.
    groups : numpy.ndarray of str, shape (n,)
        The object id of each probe (``"<lab>-<index>"``).
    properties : PropertySpace
        One property, with its units and the range the labels are drawn from.
    physical : numpy.ndarray, shape (n,)
        :func:`physical_feature` of each recording.
    physical_name : str
        What :attr:`physical` is, with its unit.
    """

    name: str
    recordings: list
    y: np.ndarray
    groups: np.ndarray
    properties: PropertySpace
    physical: np.ndarray
    physical_name: str

    def __len__(self) -> int:
        return len(self.recordings)

    def subset(self, mask) -> SyntheticLab:
        """The probes that ``mask`` selects, in their order.

        Parameters
        ----------
        mask : array_like of bool, shape (n,), or array_like of int
            A boolean mask over the probes, or probe indices.

        Returns
        -------
        SyntheticLab

        Raises
        ------
        InvalidInputError
            On a boolean mask of another length, an index out of range, or anything that
            is neither booleans nor integers.
        """
        sel = np.asarray(mask)
        n = len(self)
        if sel.dtype == bool:
            if sel.shape != (n,):
                raise InvalidInputError(f"a boolean mask over lab {self.name!r} must have "
                                        f"shape ({n},); got {sel.shape}")
            index = np.flatnonzero(sel)
        elif sel.size == 0 or np.issubdtype(sel.dtype, np.integer):
            index = sel.astype(int).reshape(-1)
            bad = (index < -n) | (index >= n)
            if bad.any():
                raise InvalidInputError(f"probe index {int(index[bad][0])} is out of range "
                                        f"for lab {self.name!r} of {n} probes")
        else:
            raise InvalidInputError(f"subset takes a boolean mask or integer indices; got "
                                    f"dtype {sel.dtype}")
        return SyntheticLab(self.name, [self.recordings[i] for i in index], self.y[index],
                            self.groups[index], self.properties, self.physical[index],
                            self.physical_name)


def _check_lab(name) -> str:
    if name not in LABS:
        raise UnknownNameError("lab", name, LABS)
    return name



def make_lab(name: str, n_objects: int, seed: int, probes_per_object: int = 1) -> SyntheticLab:
    """Generate one synthetic lab.

    Parameters
    ----------
    name : str
        One of :data:`LABS`.
    n_objects : int
        Objects, at least 2 (a label needs to vary for a line to be fitted to it).
    seed : int
        Seed (>= 0) of the lab's only random generator: one seed, bit-identical labs.
    probes_per_object : int
        Probes of each object, at least 1; they share the object's hidden parameters and
        label and differ in execution, sample rate, duration and noise.

    Returns
    -------
    SyntheticLab
        ``n = n_objects * probes_per_object`` probes, each object's probes next to each
        other.

    Raises
    ------
    UnknownNameError
        For a lab not in :data:`LABS`.
    InvalidInputError
        For ``n_objects < 2``, ``probes_per_object < 1`` or ``seed < 0`` (or any of them
        not an integer).
    """
    _check_lab(name)
    n_objects = check_scalar(n_objects, "n_objects", low=2)
    probes_per_object = check_scalar(probes_per_object, "probes_per_object", low=1)
    seed = check_scalar(seed, "seed", low=0)  # None would draw fresh entropy: not repeatable
    rng = np.random.default_rng(seed)
    draw_object, probe = _GENERATORS[name]
    space = _SPACES[name]
    recordings, y, groups = [], [], []
    for i in range(n_objects):
        label, hidden = draw_object(rng)
        oid = f"{name}-{i:03d}"
        for j in range(probes_per_object):
            t, data, rate, params = probe(hidden, rng)
            meta = {"lab": name, "object": oid, "probe": j, "seed": seed}
            if t is None:  # sampled on a uniform grid
                rec = HapticRecording(data, _CHANNELS[name], rate, name, params, meta)
            else:  # irregular timestamps, resampled onto the sensor's nominal rate
                rec = HapticRecording.from_samples(t, data, _CHANNELS[name], name, params,
                                                   meta, rate=rate)
            recordings.append(rec)
            y.append(label)
            groups.append(oid)
    y_arr = space.check(np.array(y, dtype=float).reshape(-1, 1), name="labels")
    physical = np.array([physical_feature(name, r) for r in recordings], dtype=float)
    return SyntheticLab(name, recordings, y_arr, np.array(groups), space, physical,
                        _PHYSICAL_NAMES[name])


def _jittered_times(rng: np.random.Generator, rate: float, duration: float,
                    jitter: float = 0.15) -> np.ndarray:
    """Timestamps of a sensor that nominally samples at ``rate``: each interval is off by
    up to ``jitter`` of the nominal one (a USB or ROS stream), shape (T,)."""
    n = max(int(round(duration * rate)), 8)
    dt = (1.0 + rng.uniform(-jitter, jitter, n - 1)) / rate
    return np.concatenate([[0.0], np.cumsum(dt)])


def _smooth_ramp(t: np.ndarray, start: float, length: float) -> np.ndarray:
    """0 before ``start``, 1 after ``start + length``, a half cosine between."""
    s = np.clip((t - start) / length, 0.0, 1.0)
    return 0.5 - 0.5 * np.cos(np.pi * s)


# -- squeeze ----------------------------------------------------------------------------------

def _squeeze_object(rng):
    k = rng.uniform(0.3, 3.0)   # N/mm, the label
    c = rng.uniform(0.0, 0.08)  # N/mm^2, stiffening of the compressed flesh, unrelated to k
    return k, {"k": k, "c": c}


def _squeeze_probe(h, rng):
    rate = rng.uniform(77.0, 100.0)
    duration = rng.uniform(1.5, 3.0)
    t = _jittered_times(rng, rate, duration)
    depth = rng.uniform(3.0, 12.0)  # mm of closure commanded
    speed = rng.uniform(4.0, 15.0)  # mm/s, mean closing speed over the ramp
    start = rng.uniform(0.0, 0.2)   # s before the fingers move
    # the ramp may outlast the recording: then the squeeze stops short of its depth
    x = depth * _smooth_ramp(t, start, depth / speed)
    offset = rng.uniform(-0.5, 0.5)  # N, the force sensor's zero drifts between probes
    force = h["k"] * x + h["c"] * x**2 + offset + rng.normal(0.0, 0.08, t.shape)
    pos = x + rng.normal(0.0, 0.02, t.shape)  # encoder noise, mm
    return t, np.column_stack([pos, force]), rate, {"depth_mm": depth, "speed_mm_s": speed}


# -- rupture ----------------------------------------------------------------------------------

def _rupture_object(rng):
    f = rng.uniform(5.0, 50.0)  # N, the label
    stiffness = rng.uniform(10.0, 60.0)  # N/mm before the break, unrelated to f
    return f, {"F": f, "stiffness": stiffness}


def _rupture_probe(h, rng):
    rate = rng.uniform(100.0, 200.0)
    duration = rng.uniform(1.5, 3.0)
    t = _jittered_times(rng, rate, duration)
    gap = rng.uniform(0.3, 1.5)  # mm travelled before contact
    t_break = rng.uniform(0.2, 0.8) * duration
    # the probe moves at a constant speed; the stiffness and the break time fix it
    speed = (gap + h["F"] / h["stiffness"]) / t_break
    z = speed * t
    # the true force on a fine grid, so that the sensor's filter sees the sharp break
    fine = np.arange(0.0, t[-1] + 1e-3, 2e-4)
    load = h["stiffness"] * np.clip(speed * fine - gap, 0.0, None)
    residual = min(rng.uniform(1.0, 10.0), 0.6 * h["F"])
    broken = fine >= t_break
    # after the break: the residual friction of the fragments, crackling as they shift
    crackle = rng.normal(0.0, 0.04 * residual, fine.shape)
    true = np.where(broken, residual + crackle, np.minimum(load, h["F"]))
    # the load cell and its amplifier: a first-order low-pass of time constant tau
    tau = rng.uniform(0.01, 0.15)
    a = np.exp(-2e-4 / tau)
    sensed = lfilter([1.0 - a], [1.0, -a], true)
    force = np.interp(t, fine, sensed) + rng.normal(0.0, 0.05, t.shape)
    pos = z + rng.normal(0.0, 0.005, t.shape)
    return t, np.column_stack([pos, force]), rate, {"speed_mm_s": speed}


# -- tap --------------------------------------------------------------------------------------

def _tap_object(rng):
    f0 = rng.uniform(20.0, 80.0)  # Hz, the label
    zeta = rng.uniform(0.02, 0.35)  # a crisp apple rings long, a ripe peach barely
    mass = rng.uniform(0.03, 0.3)  # kg of the moving part
    # the IMU, its cable and the wax that holds it ride on the object: their mass lowers
    # the resonance that is measured below the object's own (mass loading)
    sensor_mass = rng.uniform(0.004, 0.02)
    return f0, {"f0": f0, "zeta": zeta, "mass": mass, "sensor_mass": sensor_mass}


def _tap_probe(h, rng):
    rate = rng.uniform(500.0, 1000.0)
    duration = rng.uniform(0.45, 0.55)
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    t_hit = rng.uniform(0.02, 0.08)
    width = rng.uniform(0.003, 0.015)  # s of hammer contact: a steel tip is short, rubber long
    peak = rng.uniform(5.0, 40.0)  # N
    hammer = np.where((t >= t_hit) & (t <= t_hit + width),
                      peak * np.sin(np.pi * np.clip(t - t_hit, 0.0, width) / width), 0.0)
    # x'' + 2 zeta w x' + w^2 x = F / m, solved by convolving the half-sine pulse (on a
    # fine grid) with the oscillator's impulse responses for x and x'
    m = h["mass"] + h["sensor_mass"]
    w = 2.0 * np.pi * h["f0"] * np.sqrt(h["mass"] / m)  # the stiffness stays the object's
    zw = h["zeta"] * w
    wd = w * np.sqrt(1.0 - h["zeta"] ** 2)
    dt = width / 200
    tp = (np.arange(200) + 0.5) * dt  # midpoints of the pulse's 200 slices
    pulse = peak * np.sin(np.pi * tp / width)
    s = np.clip(t - t_hit, 0.0, None)
    # response at each sample: sum over the pulse of impulse response at (s - tp)
    lag = s[:, None] - tp[None, :]
    on = lag >= 0.0
    lag = np.where(on, lag, 0.0)
    decay = np.exp(-zw * lag) * on
    x = (decay * np.sin(wd * lag) / wd) @ pulse * dt / m
    v = (decay * (np.cos(wd * lag) - zw / wd * np.sin(wd * lag))) @ pulse * dt / m
    acc = hammer / m - 2.0 * zw * v - w**2 * x
    scale = np.abs(acc).max()
    acc = acc + rng.normal(0.0, 0.01 * scale, n)  # the IMU's noise floor
    hammer = hammer + rng.normal(0.0, 0.02, n)
    return None, np.column_stack([hammer, acc]), rate, {"peak_force_n": peak,
                                                        "contact_s": width}


# -- imu --------------------------------------------------------------------------------------

def _imu_object(rng):
    kind = rng.integers(3)  # 0 shake, 1 twist, 2 a mix
    share = (0.0, 1.0, rng.uniform())[kind]
    vigour = rng.uniform(2.0, 6.0)  # rad/s RMS of this hand's full twist
    tilt = rng.normal(0.0, 0.25, 2)  # rad, how the IMU sits on the object (about x, y)
    radius = rng.uniform(0.0, 0.08)  # m, the IMU's offset from the twist axis
    habit = rng.lognormal(0.0, 0.4)  # this hand twists harder (> 1) or shakes harder
    return share, {"share": share, "vigour": vigour, "tilt": tilt, "radius": radius,
                   "habit": habit}


def _rot(axis: int, angle):
    """Rotation matrices about a coordinate axis; ``angle`` of shape (T,) gives (T, 3, 3)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    i, j = [k for k in range(3) if k != axis]
    m = np.zeros((*a.shape, 3, 3))
    m[..., axis, axis] = 1.0
    m[..., i, i], m[..., i, j], m[..., j, i], m[..., j, j] = c, -s, s, c
    return m


def _imu_probe(h, rng):
    rate = rng.uniform(50.0, 100.0)
    duration = rng.uniform(2.0, 4.0)
    t = _jittered_times(rng, rate, duration)
    share = h["share"]
    # each execution puts a little more or less into either motion than the share says
    twist_rms = share * h["vigour"] * h["habit"] * rng.lognormal(0.0, 0.2)
    shake_rms = (1.0 - share) * h["vigour"] * IMU_SCALE / h["habit"] * rng.lognormal(0.0, 0.2)
    f_shake, f_twist = rng.uniform(2.0, 5.0), rng.uniform(1.0, 3.0)  # Hz
    ph_s, ph_t = rng.uniform(0.0, 2.0 * np.pi, 2)
    ws, wt = 2.0 * np.pi * f_shake, 2.0 * np.pi * f_twist
    # world frame, z up: shake a_x = A sin(ws t); twist omega_z = W sin(wt t), its angle
    # theta = integral of omega; sinusoids of RMS r have amplitude r * sqrt(2)
    amp_a, amp_w = np.sqrt(2.0) * shake_rms, np.sqrt(2.0) * twist_rms
    a_shake = amp_a * np.sin(ws * t + ph_s)
    omega = amp_w * np.sin(wt * t + ph_t)
    domega = amp_w * wt * np.cos(wt * t + ph_t)
    theta = amp_w / wt * (np.cos(ph_t) - np.cos(wt * t + ph_t))
    # the IMU sits at radius r from the twist axis: centripetal and tangential acceleration
    r = h["radius"]
    ct, st = np.cos(theta), np.sin(theta)
    a_rot = r * np.column_stack([-domega * st - omega**2 * ct, domega * ct - omega**2 * st,
                                 np.zeros_like(t)])
    specific = a_rot + np.column_stack([a_shake, np.zeros_like(t), np.full_like(t, _G)])
    # body orientation: the twist about world z, then the IMU's fixed tilt on the object
    tilt = _rot(0, h["tilt"][0]) @ _rot(1, h["tilt"][1])
    orient = _rot(2, theta) @ tilt  # (T, 3, 3), body to world
    acc = np.einsum("tji,tj->ti", orient, specific)  # world vectors into the body frame
    gyro = np.array([0.0, 0.0, 1.0]) @ tilt * omega[:, None]  # tilt^T (0, 0, omega)
    acc = acc + rng.normal(0.0, 0.08, acc.shape)
    gyro = gyro + rng.normal(0.0, 0.03, gyro.shape) + rng.normal(0.0, 0.01, 3)  # bias
    return t, np.column_stack([acc, gyro]), rate, {"shake_hz": f_shake, "twist_hz": f_twist}


_GENERATORS = {
    "squeeze": (_squeeze_object, _squeeze_probe),
    "rupture": (_rupture_object, _rupture_probe),
    "tap": (_tap_object, _tap_probe),
    "imu": (_imu_object, _imu_probe),
}


# -- the physical reference -------------------------------------------------------------------

def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean((x - x.mean()) ** 2)))


def physical_feature(name: str, recording) -> float:
    """The lab's one physical feature of a recording (see :data:`SyntheticLab.physical_name`).

    Parameters
    ----------
    name : str
        One of :data:`LABS`.
    recording : HapticRecording
        A recording with the lab's channels (any rate and length).

    Returns
    -------
    float
        ``squeeze``: the least-squares slope of ``gripper.force.x`` on ``gripper.pos.x`` over
        the first half of the samples (N/mm), where the stiffening ``c x**2`` bends the
        curve least. ``rupture``: the largest ``probe.force.z`` (N). ``tap``: the frequency
        of the largest bin of ``|rfft(imu.acc.z - mean)|`` above 0 Hz (Hz; the bins are
        ``rate / T`` apart). ``imu``: ``R(gyro.z) / (R(gyro.z) + R(acc.x) / IMU_SCALE)``
        with ``R`` the RMS about the mean (the mean of ``acc.x`` is the tilt's share of
        gravity, not motion), in [0, 1].

    Raises
    ------
    UnknownNameError
        For a lab not in :data:`LABS`, or a recording without one of its channels.
    InvalidInputError
        Where the feature is undefined: a squeeze whose position does not change over the
        first half, an imu recording in which neither channel moves.
    """
    _check_lab(name)
    if not isinstance(recording, HapticRecording):
        raise InvalidInputError(f"physical_feature takes a HapticRecording; got "
                                f"{type(recording).__name__}")
    if name == "squeeze":
        half = max(recording.n_samples // 2, 2)
        x = recording.channel("gripper.pos.x")[:half]
        f = recording.channel("gripper.force.x")[:half]
        dx = x - x.mean()
        if not np.any(dx):
            raise InvalidInputError("squeeze: gripper.pos.x does not change over the first "
                                    "half of the samples; the slope is undefined")
        return float(dx @ (f - f.mean()) / (dx @ dx))
    if name == "rupture":
        return float(recording.channel("probe.force.z").max())
    if name == "tap":
        a = recording.channel("imu.acc.z")
        spectrum = np.abs(np.fft.rfft(a - a.mean()))
        freqs = np.fft.rfftfreq(a.shape[0], 1.0 / recording.rate)
        return float(freqs[1 + int(np.argmax(spectrum[1:]))])
    gyro = _rms(recording.channel("imu.gyro.z"))
    acc = _rms(recording.channel("imu.acc.x")) / IMU_SCALE
    if gyro + acc == 0.0:
        raise InvalidInputError("imu: neither imu.gyro.z nor imu.acc.x varies; the rotation "
                                "share is undefined")
    return gyro / (gyro + acc)


def physical_rmse(train: SyntheticLab, test: SyntheticLab) -> float:
    """RMSE of the physical reference model: ``y ~ a + b * physical``, ordinary least
    squares on ``train``, evaluated on ``test``.

    Parameters
    ----------
    train, test : SyntheticLab
        Probes of the same lab (e.g. two seeds of :func:`make_lab`).

    Returns
    -------
    float
        Root mean squared error on ``test``, in the label's units.

    Raises
    ------
    InvalidInputError
        If the two are different labs, either is not a :class:`SyntheticLab` or is empty,
        or the training feature does not vary (no line can be fitted).
    """
    for what, lab in (("train", train), ("test", test)):
        if not isinstance(lab, SyntheticLab):
            raise InvalidInputError(f"{what} must be a SyntheticLab; got {type(lab).__name__}")
        if len(lab) == 0:
            raise InvalidInputError(f"{what} has no probes")
    if train.name != test.name:
        raise InvalidInputError(f"train is lab {train.name!r} but test is lab {test.name!r}; "
                                f"the reference model is fitted within one lab")
    x = train.physical
    dx = x - x.mean()
    if not np.any(dx):
        raise InvalidInputError(f"the physical feature of train ({train.physical_name}) is "
                                f"the same on every probe; no line can be fitted")
    y = train.y[:, 0]
    slope = float(dx @ (y - y.mean()) / (dx @ dx))
    intercept = float(y.mean() - slope * x.mean())
    err = intercept + slope * test.physical - test.y[:, 0]
    return float(np.sqrt(np.mean(err**2)))
