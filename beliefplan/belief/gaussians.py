"""The Gaussian arithmetic of :class:`~beliefplan.belief.mixture.MixtureBelief`: checks of
its components and points, the components' log-densities and one step of each update rule.

Kept apart from the belief class so that :mod:`beliefplan.belief.mixture` holds the belief
(its fields, construction, moments, sampling, entropy and :meth:`update
<beliefplan.belief.mixture.MixtureBelief.update>`, where the two rules are described) and
this module the numerics they share. The functions take and return plain arrays and keep
no state; an update step returns None where the weights cannot be normalized.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from beliefplan.belief._checks import _check_spd
from beliefplan.errors import InvalidInputError

_LOG_2PI = float(np.log(2.0 * np.pi))


def _check_components(weights, means, covs, prefix: str, dim: int | None = None):
    """Validated (weights (K,), means (K, d), covs (K, d, d)); d from the means, and it
    must equal ``dim`` where one is given (the prior's d is the belief's)."""
    w = np.array(weights, dtype=float)
    if w.ndim != 1 or w.shape[0] < 1:
        raise InvalidInputError(
            f"{prefix}weights must have shape (K,) with K >= 1; got shape {w.shape}"
        )
    try:
        mu = np.array(means, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{prefix}means must be a numeric (K, d) array") from None
    if mu.ndim != 2 or mu.shape[1] < 1:
        raise InvalidInputError(
            f"{prefix}means must have shape (K, d) with d >= 1; got shape {mu.shape}"
        )
    if dim is not None and mu.shape[1] != dim:
        raise InvalidInputError(
            f"{prefix}means have d = {mu.shape[1]} properties but the belief's means have "
            f"d = {dim}; expected shape (K, {dim})"
        )
    # the components are the means; weights and covs must match them
    k, d = mu.shape
    if w.shape[0] != k:
        raise InvalidInputError(
            f"{prefix}weights must have one entry per component ({k}); got {w.shape[0]}"
        )
    cov = np.array(covs, dtype=float)
    if cov.shape != (k, d, d):
        raise InvalidInputError(
            f"{prefix}covs must have shape ({k}, {d}, {d}); got shape {cov.shape}"
        )
    for name, arr in (("weights", w), ("means", mu), ("covs", cov)):
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{prefix}{name} contains NaN or inf")
    if np.any(w < 0):
        raise InvalidInputError(f"{prefix}weights must be >= 0; got minimum {w.min():.3g}")
    total = w.sum()
    if abs(total - 1.0) > 1e-6:
        raise InvalidInputError(f"{prefix}weights must sum to 1; got sum {total:.6g}")
    _check_spd(cov, f"{prefix}covs")
    return w / total, mu, 0.5 * (cov + np.swapaxes(cov, 1, 2))


def _check_points(y, dim: int) -> np.ndarray:
    try:
        arr = np.array(y, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError("y must be a numeric array") from None
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != dim:
        raise InvalidInputError(
            f"y must have shape ({dim},) or (n, {dim}) for a belief over d = {dim} "
            f"properties; got shape {np.shape(y)}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError("y contains NaN or inf")
    return arr


def _component_loglik(y, means, chol_inv, logdet) -> np.ndarray:
    """log N(y_n; means_k, L_k L_k^T) for y (n, d), via L^-1 (K, d, d); returns (n, K)."""
    diff = y[:, None, :] - means[None, :, :]  # (n, K, d)
    with np.errstate(over="ignore", invalid="ignore"):
        z = np.einsum("kij,nkj->nki", chol_inv, diff)
        maha = np.einsum("nki,nki->nk", z, z)  # overflows to +inf far away
    # an overflowed diff (inf) times a zero of L^-1 gives NaN: it means infinitely far
    maha = np.where(np.isnan(maha), np.inf, maha)
    return -0.5 * (y.shape[1] * _LOG_2PI + logdet[None, :] + maha)


def _normalize(log_w: np.ndarray) -> np.ndarray | None:
    """Normalize log weights (K,); None when that is impossible."""
    with np.errstate(all="ignore"):
        total = logsumexp(log_w)
        if not np.isfinite(total):
            return None
        w = np.exp(log_w - total)
    if not np.all(np.isfinite(w)) or w.sum() <= 0:
        return None
    return w / w.sum()


def _kalman_updates(means: np.ndarray, covs: np.ndarray, y: np.ndarray, r: np.ndarray):
    """Every component's Kalman measurement update with H = I, at once: (K, d), (K, d, d).

    The steps and their order are :func:`filterpy.kalman.update`'s (Joseph form), on stacks
    of matrices: the results are the same bits as one filterpy call per component, five
    times faster at K = 35 (the belief update is the cost of a step of the banked
    environment). ``tests/belief`` checks it against filterpy bit for bit.
    """
    eye = np.eye(int(means.shape[1]))  # H = I: the estimate measures the properties themselves
    res = y[None, :] - np.matmul(eye, means[..., None])[..., 0]
    s = np.matmul(np.matmul(eye, covs), eye.T) + r
    gain = np.matmul(np.matmul(covs, eye.T), np.linalg.inv(s))
    new_means = means + np.matmul(gain, res[..., None])[..., 0]
    i_kh = eye - np.matmul(gain, eye)
    new_covs = (np.matmul(np.matmul(i_kh, covs), np.swapaxes(i_kh, 1, 2))
                + np.matmul(np.matmul(gain, r), np.swapaxes(gain, 1, 2)))
    return new_means, new_covs


def _bayes_step(weights: np.ndarray, means: np.ndarray, covs: np.ndarray, y: np.ndarray,
                r: np.ndarray):
    """The ``"bayes"`` rule's posterior (weights, means, covs) of the components after the
    observation ``y`` (d,) with covariance ``r`` (d, d); None when it degenerates."""
    s = covs + r[None]  # (K, d, d) innovation covariances
    chol_s = np.linalg.cholesky(s)  # SPD: sum of two SPD matrices
    logdet_s = 2.0 * np.log(np.diagonal(chol_s, axis1=1, axis2=2)).sum(axis=1)
    ll = _component_loglik(y[None], means, np.linalg.inv(chol_s), logdet_s)[0]
    with np.errstate(divide="ignore"):
        w = _normalize(np.log(weights) + ll)
    if w is None:
        return None
    with np.errstate(all="ignore"):
        new_means, new_covs = _kalman_updates(means, covs, y, r)
    new_covs = 0.5 * (new_covs + np.swapaxes(new_covs, 1, 2))
    if not (np.all(np.isfinite(new_means)) and np.all(np.isfinite(new_covs))):
        return None
    return w, new_means, new_covs


def _paper_step(hist_m: np.ndarray, decay: float, prior_weights: np.ndarray,
                prior_means: np.ndarray, prior_covs: np.ndarray, prior_chol_inv: np.ndarray,
                prior_logdet: np.ndarray):
    """The ``"paper"`` rule's (weights, means, covs) after the observation means
    ``hist_m`` (m, d), oldest first, scored against the prior components (whose inverse
    Cholesky factors and log-determinants are given); None when it degenerates."""
    m = hist_m.shape[0]
    ll = _component_loglik(
        hist_m, prior_means, prior_chol_inv, prior_logdet
    )  # (m, K), oldest first
    ages = np.arange(m - 1, -1, -1)  # newest observation has age 0
    coef = (decay**ages)[:, None]
    # a coefficient that underflowed to 0 drops its observation (0 * -inf would be NaN)
    decayed = np.where(coef > 0, coef * ll, 0.0).sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        w = _normalize(np.log(prior_weights) + decayed)
    if w is None:
        return None
    return w, prior_means, prior_covs
