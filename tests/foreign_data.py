"""Recordings from robots other than the kitchen's, generated for the tests.

Two sources a lab might bring:

* a one-arm parallel gripper squeezing an object until it breaks, logged at an irregular
  rate (about 100 Hz with jitter): channels ``gripper.force.z`` (N) and ``gripper.pos.x``
  (the finger aperture, m); the label is the break force in newtons;
* a six-channel IMU (``imu.A1.*`` accelerometer, ``imu.G1.*`` gyroscope) on a tool that taps
  the object, at a regular 200 Hz; four classes of object, each mapped to a vector of the
  paper's six properties.

The physics is simple but causal: the signals depend on the labels through the mechanism
(a force ramp that breaks at the break force; a tap whose ringing frequency and damping
depend on the class), and on nuisances (stiffness, amplitude, noise) the labels do not
carry.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

SQUEEZE_CHANNELS = ("gripper.force.z", "gripper.pos.x")
#: Break forces of the squeezed objects, N.
BREAK_FORCE = (2.0, 38.0)
IMU_CHANNELS = tuple(f"imu.{s}.{c}" for s in ("A1", "G1") for c in "xyz")
#: The IMU classes: name, ringing frequency (Hz), damping ratio, property vector.
IMU_CLASSES = (
    ("crisp", 11.0, 0.03, (0.85, 0.10, 0.30, 0.40, 0.90, 0.05)),
    ("firm", 6.0, 0.08, (0.65, 0.25, 0.55, 0.60, 0.45, 0.15)),
    ("spongy", 3.0, 0.20, (0.25, 0.45, 0.85, 0.50, 0.20, 0.35)),
    ("pasty", 1.5, 0.45, (0.08, 0.90, 0.10, 0.10, 0.05, 0.85)),
)


def squeeze(break_force: float, rng: np.random.Generator):
    """One squeeze until the object breaks: ``(t (T,), data (T, 2))``.

    The fingers close at a constant speed; the contact force grows with the object's
    stiffness (a nuisance, drawn per probe) until it reaches the break force, then drops
    to a residual and crackles. Timestamps jitter around 10 ms.
    """
    # N/m; stiff enough that every object breaks within the squeeze (>= 45 N reached)
    stiffness = rng.uniform(1500.0, 3000.0)
    speed = rng.uniform(0.008, 0.012)  # m/s
    gap0, contact = 0.06, rng.uniform(0.005, 0.015)  # aperture at start; closing until contact
    t = np.cumsum(rng.uniform(0.006, 0.014, size=int(rng.uniform(380, 460))))
    closed = speed * t
    ramp = stiffness * np.maximum(closed - contact, 0.0)
    broke = ramp >= break_force
    force = np.where(broke, 0.25 * break_force, ramp)
    if broke.any():  # the fracture rings down and crackles
        tb = t[np.argmax(broke)]
        after = np.where(t >= tb, t - tb, 0.0)
        ring = 0.5 * break_force * np.exp(-after / 0.15) * np.sin(2 * np.pi * 7.0 * after)
        force = force + np.where(broke, ring, 0.0)
    force = force + rng.normal(0.0, 0.05, t.shape)  # sensor noise, N
    aperture = gap0 - np.minimum(closed, contact + force.clip(0) / stiffness)
    aperture = aperture + rng.normal(0.0, 2e-5, t.shape)
    return t, np.column_stack([force, aperture])


def tap(klass: int, rng: np.random.Generator, rate: float = 200.0):
    """One tap of an object of IMU class ``klass``: ``(t (T,), data (T, 6))``."""
    _, freq, zeta, _ = IMU_CLASSES[klass]
    t = np.arange(int(rate * 3.0)) / rate
    f = freq * rng.uniform(0.93, 1.07)
    amp = rng.uniform(0.5, 2.0)
    t0 = rng.uniform(0.3, 0.6)
    s = np.where(t >= t0, t - t0, 0.0)
    ring = np.where(t >= t0, np.exp(-2 * np.pi * f * zeta * s) * np.sin(2 * np.pi * f * s), 0.0)
    axes = rng.normal(size=(2, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    acc = amp * ring[:, None] * axes[0]
    gyro = 0.3 * amp * np.gradient(ring, t)[:, None] / (2 * np.pi * f) * axes[1]
    data = np.column_stack([acc, gyro]) + rng.normal(0.0, 0.02, (len(t), 6))
    return t, data


def imu_taps(per_class: int, rng: np.random.Generator):
    """``per_class`` taps of each IMU class, in class order.

    Returns
    -------
    recordings : list of HapticRecording
    y : numpy.ndarray, shape (4 per_class, 6)
    groups, classes : numpy.ndarray, shape (4 per_class,)
    """
    from beliefplan.recording import HapticRecording

    recs, y, groups, klass = [], [], [], []
    for c, (name, *_, vector) in enumerate(IMU_CLASSES):
        for i in range(per_class):
            t, data = tap(c, rng)
            recs.append(HapticRecording.from_samples(t, data, IMU_CHANNELS, "tap"))
            y.append(vector)
            groups.append(f"{name}-{i}")
            klass.append(c)
    return recs, np.array(y), np.array(groups), np.array(klass)


def write_squeeze_folder(root: Path, n_objects: int, probes: int, seed: int) -> np.ndarray:
    """A recordings folder (:func:`beliefplan.io.load_recordings` layout) of squeezes.

    Returns
    -------
    numpy.ndarray, shape (n_objects,)
        The break forces, N.
    """
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True, exist_ok=True)
    forces = rng.uniform(*BREAK_FORCE, size=n_objects)
    (root / "properties.json").write_text(
        '{"names": ["break_force"], "low": [0.0], "high": [40.0], "units": ["N"]}')
    with (root / "labels.csv").open("w", newline="") as fh:
        out = csv.writer(fh)
        out.writerow(["file", "action", "object", "break_force"])
        for i, force in enumerate(forces):
            for p in range(probes):
                name = f"obj{i:03d}_{p}.csv"
                t, data = squeeze(force, rng)
                with (root / name).open("w", newline="") as probe:
                    w = csv.writer(probe)
                    w.writerow(["t", *SQUEEZE_CHANNELS])
                    w.writerows([[f"{a:.6f}", f"{b:.5f}", f"{c:.7f}"] for a, (b, c) in
                                 zip(t, data, strict=True)])
                out.writerow([name, "squeeze", f"obj{i:03d}", f"{force:.4f}"])
    return forces
