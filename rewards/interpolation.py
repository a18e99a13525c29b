"""Inverse-distance weights over category prototypes (Gemici & Saxena, Sec. VII-B).

Written out rather than taken from scikit-learn's ``KNeighborsRegressor(weights="distance")``:
ties with the k-th nearest prototype are all kept (so a decision never depends on sort
order), a point on a prototype takes it exactly, and points far outside the space (Gaussian
belief tails) neither overflow nor underflow.
"""

from __future__ import annotations

import numpy as np

from beliefplan.rewards.fileformat import _EXACT_ATOL

__all__ = ["inverse_distance_weights"]


def inverse_distance_weights(arr: np.ndarray, protos: np.ndarray, k: int,
                             power: float) -> np.ndarray:
    """Normalized weights ``d^-p`` on the ``k`` nearest prototypes (ties included), 0 elsewhere.

    Parameters
    ----------
    arr : numpy.ndarray, shape (n, d)
        Finite points, in the prototypes' normalized coordinates.
    protos : numpy.ndarray, shape (K, d)
    k : int
        Nearest prototypes used (1 <= k).
    power : float
        The inverse-distance exponent (> 0).

    Returns
    -------
    numpy.ndarray, shape (n, K)
        Rows sum to 1; a point on a prototype puts all its weight there.
    """
    # Squared distances, one property at a time: faster than an (n, K, d) temporary, and
    # exact (unlike |y|^2 - 2 y.P + |P|^2), which the exact-match test below relies on.
    d2 = np.zeros((arr.shape[0], protos.shape[0]))
    with np.errstate(over="ignore"):
        for j in range(arr.shape[1]):
            diff = arr[:, j, None] - protos[None, :, j]
            d2 += diff * diff
    far = ~np.isfinite(d2).all(axis=1)
    if far.any():
        # points so far out (|y| ~ 1e154) that squared distances overflow: only their
        # ratios matter below, so measure them in units of the largest coordinate
        scale = np.maximum(np.abs(arr[far]).max(axis=1), np.abs(protos).max())
        rel = arr[far, None, :] / scale[:, None, None] - (
            protos[None] / scale[:, None, None])
        d2[far] = np.einsum("nkj,nkj->nk", rel, rel)
    # weights relative to the nearest prototype, (d_min / d)^p in (0, 1]: the same
    # normalized weights as d^-p, without overflow near a prototype or underflow far away
    d2_min = d2.min(axis=1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(d2 > 0.0, (d2_min / d2) ** (0.5 * power), 1.0)
    if k < d2.shape[1]:
        kth = np.partition(d2, k - 1, axis=1)[:, k - 1, None]
        w = np.where(d2 <= kth, w, 0.0)
    exact = d2 <= _EXACT_ATOL**2
    hit = exact.any(axis=1)
    if hit.any():
        w[hit] = exact[hit]
    w /= w.sum(axis=1, keepdims=True)
    return w
