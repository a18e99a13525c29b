"""Sensors after Table I: raw per-step readings to a sampled, noisy HapticRecording.

Physics runs at 240 Hz; the recording is sampled at 120 Hz after a causal anti-alias
filter, with additive noise and quantization per channel kind. The magnitudes are the
robot's (:mod:`beliefplan.sim.robots`): by default a Panda's encoders and joint-torque
sensing, a wrist force/torque sensor and a taxel pad; the PR2's current-based efforts and
fingertip arrays on request. Without this model the solver's step-to-step jitter dominates
the spectrum.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfilt, sosfilt_zi
from scipy.spatial.transform import Rotation

from beliefplan.recording import INPUTS, HapticRecording, arm_channels
from beliefplan.sim.robots import PANDA, PR2_COUNTS_PER_N, PR2_PRESSURE_FULL_SCALE, Robot

PHYSICS_RATE = 240.0
DECIMATE = 2
SAMPLE_RATE = PHYSICS_RATE / DECIMATE
N_TAXELS = 22
GRIP_FORCE = 20.0  # N squeezing the handle
TAXEL_FULL_SCALE = 8.0  # N per taxel at the top of the range
TAXEL_COUNTS = 4095

# noise std and quantization step per Table I input: the Panda's (beliefplan.sim.robots)
NOISE = PANDA.noise
QUANTUM = PANDA.quantum
_SOS = butter(2, 30.0, fs=PHYSICS_RATE, output="sos")
_ZI = sosfilt_zi(_SOS)


def _per_channel(table: dict) -> np.ndarray:
    return np.concatenate([np.full(len(c), table[k]) for k, c in INPUTS.items()])


_NOISE, _QUANTUM = _per_channel(NOISE), _per_channel(QUANTUM)


def channel_noise(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """One arm's noise std and quantization step per channel, each shape (51,)."""
    noise = np.concatenate([robot.noise(k, len(c)) for k, c in INPUTS.items()])
    return noise, _per_channel(robot.profile.quantum)


def _columns(code: str) -> slice:
    start = 0
    for k, comps in INPUTS.items():
        if k == code:
            return slice(start, start + len(comps))
        start += len(comps)
    raise KeyError(code)


_E1, _E2, _E3 = _columns("E1"), _columns("E2"), _columns("E3").start
_D3 = _columns("D3")


class TaxelPad:
    """Two finger pads of 11 taxels squeezing a tool handle.

    The handle's load in the hand frame (force f, moment m) redistributes the grip
    preload over the taxels: force along the opening axis loads one pad and relieves
    the other, moments tilt the handle against the pads' ends, axial load shears.

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the fixed per-taxel sensitivity spread of this pad.
    """

    def __init__(self, rng: np.random.Generator):
        u = np.tile(np.linspace(-0.012, 0.012, 11), 2)  # along the handle
        side = np.repeat([1.0, -1.0], 11)  # which finger
        self.gain = rng.uniform(0.85, 1.15, N_TAXELS)
        # rows: f_x, f_y, f_z, m_x, m_y, m_z -> taxel force, N
        lever = u / 0.012  # -1 .. 1 along the pad
        self.coupling = np.stack([
            np.full(N_TAXELS, 0.05 / 11.0),  # f_x presses the handle along the pads
            side / 11.0,  # f_y along the opening axis: one pad loads, the other relieves
            # axial load rides on pad friction: the shear shifts pressure to the leading edge
            (0.1 + 0.5 * lever) / 11.0,
            side * lever / (11 * 0.012) * 0.5,  # m_x tilts the handle between the fingers
            lever / (11 * 0.012) * 0.3,  # m_y rolls it along the pads
            side * 0.6 / 11.0,  # m_z twists it
        ])

    def counts(self, load: np.ndarray) -> np.ndarray:
        """Taxel readings for loads (N, 6) in the hand frame; returns (N, 23) with the mean."""
        force = GRIP_FORCE / N_TAXELS + load @ self.coupling
        raw = np.clip(force * self.gain, 0.0, TAXEL_FULL_SCALE) / TAXEL_FULL_SCALE * TAXEL_COUNTS
        return np.concatenate([raw, raw.mean(axis=1, keepdims=True)], axis=1)


class Pr2Fingertip:
    """A PR2 fingertip array: 22 capacitive elements of one finger squeezing a tool handle.

    The 3 x 5 front array lies on the handle (5 along it, 3 across); the back, the two
    sides and the four corner and front-edge elements do not touch it and read only the
    share of the squeeze the rubber carries round to them. Counts per newton and the
    int16 range are the PR2's (:data:`~beliefplan.sim.robots.PR2_COUNTS_PER_N`).

    Parameters
    ----------
    rng : numpy.random.Generator
        Draws the fixed per-element sensitivity spread of this array.
    """

    #: Share of the front array's mean load an element off the handle reads.
    EDGE_SHARE = 0.02

    def __init__(self, rng: np.random.Generator):
        n_front = 15
        u = np.tile(np.linspace(-0.012, 0.012, 5), 3)  # along the handle
        lever = u / 0.012
        # the Panda pad's couplings (TaxelPad) for the one finger this array covers
        front = np.stack([
            np.full(n_front, 0.05 / n_front),  # f_x presses the handle along the pad
            np.full(n_front, 1.0 / n_front),  # f_y along the opening axis loads this finger
            (0.1 + 0.5 * lever) / n_front,  # axial load shears towards the leading edge
            lever / (n_front * 0.012) * 0.5,  # m_x tilts the handle against the pad's ends
            lever / (n_front * 0.012) * 0.3,  # m_y rolls it along the pad
            np.full(n_front, 0.6 / n_front),  # m_z twists it
        ])
        edge = np.repeat(front.mean(axis=1, keepdims=True) * self.EDGE_SHARE, 7, axis=1)
        self.coupling = np.concatenate([edge, front], axis=1)  # (6, 22), sensor_info order
        # the finger's squeeze on the handle, over its front array
        self.preload = np.concatenate([np.full(7, self.EDGE_SHARE), np.ones(n_front)]) * (
            GRIP_FORCE / n_front)
        self.gain = rng.uniform(0.85, 1.15, N_TAXELS) * np.asarray(PR2_COUNTS_PER_N)

    def counts(self, load: np.ndarray) -> np.ndarray:
        """Element readings for loads (N, 6) in the hand frame; returns (N, 23) with their
        mean."""
        force = np.maximum(self.preload + load @ self.coupling, 0.0)
        raw = np.minimum(force * self.gain, PR2_PRESSURE_FULL_SCALE)
        return np.concatenate([raw, raw.mean(axis=1, keepdims=True)], axis=1)


def make_pad(robot: Robot, rng: np.random.Generator):
    """The robot's finger-pad model (:class:`TaxelPad` or :class:`Pr2Fingertip`)."""
    return Pr2Fingertip(rng) if robot.profile.fingertip == "pr2" else TaxelPad(rng)


def arm_signals(ee_pos, ee_quat, e1, e2, wrench, handle_load, pad: TaxelPad) -> np.ndarray:
    """Stack one arm's per-step raw signals in Table I order.

    Parameters
    ----------
    ee_pos : numpy.ndarray, shape (N, 3)
    ee_quat : numpy.ndarray, shape (N, 4)
    e1, e2 : numpy.ndarray, shape (N, 7)
        Desired and applied joint efforts.
    wrench : numpy.ndarray, shape (N, 6)
        Wrist force/torque sensor.
    handle_load : numpy.ndarray, shape (N, 6)
        Force and moment the tool's holding constraint carries, world frame.
    pad : TaxelPad or Pr2Fingertip

    Returns
    -------
    numpy.ndarray, shape (N, 51)
    """
    e3 = np.linalg.norm(e1 - e2, axis=1, keepdims=True)
    to_hand = Rotation.from_quat(ee_quat).inv()  # the pads live in the hand frame
    load = np.concatenate([to_hand.apply(handle_load[:, :3]), to_hand.apply(handle_load[:, 3:])],
                          axis=1)
    return np.concatenate([ee_pos, ee_quat, e1, e2, e3, wrench, pad.counts(load)], axis=1)


def sample(raw_by_arm: dict, rng: np.random.Generator, action: str, params: dict,
           meta: dict, robot: Robot | None = None) -> HapticRecording:
    """Filter, decimate, add noise and quantize per-step signals into a recording.

    Parameters
    ----------
    raw_by_arm : dict of str to numpy.ndarray, shape (N, 51)
        Per-step signals of each recorded arm.
    rng : numpy.random.Generator
        Sensor noise.
    action : str
    params, meta : dict
    robot : Robot, optional
        Noise, quantization and the fingertip array's sample rate (default: the Panda at
        noise 1).

    Returns
    -------
    HapticRecording
        Sampled at ``SAMPLE_RATE``.
    """
    if robot is None or robot.is_default:
        noise, quantum, hold, full = _NOISE, _QUANTUM, None, None
    else:
        noise, quantum = channel_noise(robot)
        hold, full = robot.profile.pressure_rate, robot.profile.pressure_full_scale
    blocks, names = [], []
    for arm, raw in raw_by_arm.items():
        # start the filter at rest on the first reading, as a sensor that was already on
        filtered = sosfilt(_SOS, raw, axis=0, zi=_ZI[:, :, None] * raw[0][None, None, :])[0]
        x = filtered[::DECIMATE]
        x = x + rng.standard_normal(x.shape) * noise
        x[:, _E3] = np.linalg.norm(x[:, _E1] - x[:, _E2], axis=1)  # deviation of the sensed efforts
        x = np.round(x / quantum) * quantum
        if full is not None:
            x[:, _D3] = np.clip(x[:, _D3], 0.0, full)
        if hold is not None:
            x[:, _D3] = x[held_index(len(x), hold), _D3]
        blocks.append(x)
        names.extend(arm_channels(arm))
    return HapticRecording(np.concatenate(blocks, axis=1), tuple(names), SAMPLE_RATE, action,
                           params, meta)


def held_index(n: int, rate: float) -> np.ndarray:
    """For each of ``n`` samples at :data:`SAMPLE_RATE`, the index of the latest sample of
    a sensor read at ``rate`` Hz (sample-and-hold), shape (n,)."""
    t = np.arange(n) / SAMPLE_RATE
    last = np.floor(t * rate + 1e-9) / rate  # the slow sensor's latest reading time
    return np.minimum(np.floor(last * SAMPLE_RATE + 1e-9).astype(int), n - 1)
