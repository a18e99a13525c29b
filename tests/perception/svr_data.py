"""Synthetic haptic recordings for the SVRPerceiver tests (``test_svr*.py``).

The synthetic "physics": an object has hidden properties y in [0, 1]^6. Its D channels carry
a sinusoid plus a decay whose log-amplitude is a fixed linear function of y (one per action)
and whose frequency and time constant follow one property each; C and E channels are white
noise of random scale, unrelated to y. Recordings of one object share a group id.
"""

import numpy as np

from beliefplan.recording import HapticRecording, arm_channels, channel_set

RATE = 40.0
T = 320
CHANNELS = arm_channels("right")
_SETS = np.array([channel_set(c) for c in CHANNELS])
D_IDX = np.flatnonzero(_SETS == "D")
CE_IDX = np.flatnonzero(_SETS != "D")
ACTIONS = ("bend", "pierce")
_MIX = np.random.default_rng(20240)
W = {a: _MIX.normal(size=(D_IDX.size, 6)) for a in ACTIONS}
FREQ_PROP = {a: _MIX.integers(0, 6, size=D_IDX.size) for a in ACTIONS}
SMALL_GRID = {"kernel": "linear", "nu_grid": (0.25, 0.75), "C_grid": (0.1, 1.0)}
#: A small RBF configuration: few trees and out-of-fold folds keep the tests fast.
SMALL_RBF = {"n_trees": 20, "cv_oof": 4, "C_grid": (1.0,), "n_features_grid": (20,)}


def make_data(n_objects, reps=2, seed=0, first_id=0):
    """Recordings, labels (n, 6) and object ids (n,) for ``n_objects`` x 2 actions x reps."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / RATE
    recs, ys, groups = [], [], []
    for i, y in enumerate(rng.uniform(size=(n_objects, 6))):
        for a in ACTIONS:
            for _ in range(reps):
                data = 0.05 * rng.normal(size=(T, len(CHANNELS)))
                data[:, CE_IDX] *= rng.lognormal(0.0, 0.7, size=CE_IDX.size)
                amp = 10.0 ** (0.6 * W[a] @ y + rng.normal(0.0, 0.05, size=D_IDX.size))
                f = 0.8 + 8.0 * y[FREQ_PROP[a]]
                tau = 0.2 + 2.0 * y[(FREQ_PROP[a] + 1) % 6]
                phase = rng.uniform(0.0, 2 * np.pi, size=D_IDX.size)
                data[:, D_IDX] += amp * (np.sin(2 * np.pi * f * t + phase) + np.exp(-t / tau))
                recs.append(HapticRecording(data, CHANNELS, RATE, a, meta={"object": i}))
                ys.append(y)
                groups.append(first_id + i)
    return recs, np.array(ys), np.array(groups)
