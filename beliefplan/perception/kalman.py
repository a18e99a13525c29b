"""Kalman latent filtering: per-probe latent measurements accumulated over a static state.

The Multi-Level VAE's product-of-Gaussians view of evidence accumulation: the object's
content is a static latent state with prior N(0, I); each probe's encoder (with no context)
measures it directly, with the encoder's variance as the measurement noise. A Kalman filter
with F = I, Q = 0 and H = I is exactly that product. filterpy does the algebra.
"""

from __future__ import annotations

import numpy as np
from filterpy.kalman import KalmanFilter


def kalman_filter(dim: int) -> KalmanFilter:
    """A static-state filter at the prior N(0, I)."""
    kf = KalmanFilter(dim_x=dim, dim_z=dim)
    kf.x = np.zeros((dim, 1))
    kf.P = np.eye(dim)
    kf.F = np.eye(dim)
    kf.H = np.eye(dim)
    kf.Q = np.zeros((dim, dim))
    return kf


def kalman_update(mean: np.ndarray, var: np.ndarray, z: np.ndarray, r: np.ndarray):
    """Fold one measurement into a diagonal-or-full Gaussian state.

    Parameters
    ----------
    mean : numpy.ndarray, shape (d,)
    var : numpy.ndarray, shape (d, d)
        The state's covariance.
    z : numpy.ndarray, shape (d,)
        The probe's latent mean.
    r : numpy.ndarray, shape (d,)
        The probe's latent variance (diagonal measurement noise).

    Returns
    -------
    mean : numpy.ndarray, shape (d,)
    cov : numpy.ndarray, shape (d, d)
    """
    d = len(mean)
    kf = kalman_filter(d)
    kf.x = np.asarray(mean, dtype=float).reshape(d, 1)
    kf.P = np.asarray(var, dtype=float)
    kf.predict()  # F = I, Q = 0: the state is static
    kf.update(np.asarray(z, dtype=float).reshape(d, 1), R=np.diag(np.asarray(r, dtype=float)))
    return kf.x.ravel().copy(), kf.P.copy()


def accumulate(means: np.ndarray, variances: np.ndarray,
               mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The filtered state after each measurement of each sequence, for many sequences.

    With a diagonal prior and diagonal measurement noise, the filter's covariance stays
    diagonal and its update is elementwise; this is that update vectorized over sequences
    (:func:`kalman_update`, which runs filterpy, gives the same numbers one at a time).

    Parameters
    ----------
    means, variances : numpy.ndarray, shape (B, L, d)
        Per-probe latent measurements (encoder mean and variance, no context).
    mask : numpy.ndarray of bool, shape (B, L), optional
        A masked (padded) probe leaves the state unchanged.

    Returns
    -------
    means, variances : numpy.ndarray, shape (B, L, d)
        The posterior after probes 1..t.
    """
    b, n, d = means.shape
    m, p = np.zeros((b, d)), np.ones((b, d))
    out_m, out_v = np.empty((b, n, d)), np.empty((b, n, d))
    for t in range(n):
        gain = p / (p + variances[:, t])
        new_m = m + gain * (means[:, t] - m)
        new_p = (1.0 - gain) * p
        if mask is not None:
            keep = mask[:, t:t + 1]
            new_m, new_p = np.where(keep, new_m, m), np.where(keep, new_p, p)
        m, p = new_m, new_p
        out_m[:, t], out_v[:, t] = m, p
    return out_m, out_v
