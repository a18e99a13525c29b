"""Calibrated observation covariances: an estimate's error grows with its distance to a label.

A regressor trained on category labels (the paper's expert labels, a few distinct rows of
``y``) places most estimates close to some label, and its error is then small: measured on
the default data set, the squared error of an out-of-fold estimate follows the squared
distance ``delta**2`` from the estimate to the nearest training label (Spearman .93-1.0 per
action). One covariance per action, the residuals' second moment, is far too wide for those
and too narrow for the confusions: 70-90 % of the test labels fell inside its 50 % ellipsoid.

The labels ``delta`` is measured to are the categories where most objects share a label
with another (:func:`category_labels`): a label one object alone holds is no category.

The covariance here is ``(c0 + c1 delta**2) I``: two numbers per action, fitted on
out-of-fold residuals so that the shares of labels inside the 50 % and 90 % ellipsoids
(chi-square quantiles with one degree of freedom per property) are the nominal ones. For a
fixed ratio ``rho = c0 / c1`` the Mahalanobis distances scale as ``1 / c1``, so ``rho``
alone fixes the ratio of their 90 % to their 50 % quantile and ``c1`` then follows from the
median: a one-dimensional scan instead of a non-smooth two-parameter fit.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from beliefplan.errors import InvalidInputError

#: The observation covariances perceivers can report: this module's, or one residual
#: covariance per action (and step).
UNCERTAINTIES = ("calibrated", "residual")
#: Ellipsoid levels the calibration matches and the coverage report prints.
LEVELS = (0.5, 0.9)
#: Smallest variance the calibrated covariance reaches (a standard deviation of 0.01).
MIN_VARIANCE = 1e-4
#: How far (a factor) the best ratio of the two levels' quantiles may fall short of the
#: nominal one before the upper level, not the lower, is matched.
RATIO_TOLERANCE = 1.05
#: The share of the objects that must hold a shared label for the labels to be read as
#: categories (:func:`category_labels`).
CATEGORY_SHARE = 0.5
#: ``rho = c0 / c1`` candidates of the scan, in squared property units.
_RHO_GRID = np.geomspace(1e-7, 10.0, 241)


def category_labels(y, groups) -> np.ndarray:
    """The labels ``delta`` is measured to: the categories, where the labels have them.

    The calibration's premise is that an estimate near a category's label is accurate. A
    label that one object alone holds (a continuous property, a mix between categories)
    is no category: on a lab whose labels are 0 (a pure shake), 1 (a pure twist) or
    anything between (a mix), the mixes' labels would put every estimate near some label.
    So where most objects (at least :data:`CATEGORY_SHARE`) hold a label that another
    object holds too, those shared labels are the categories; otherwise (continuous labels,
    whose few ties are rounding) every distinct label is kept.

    Parameters
    ----------
    y : array_like, shape (n, d)
    groups : array_like, shape (n,)
        The probes' objects.

    Returns
    -------
    numpy.ndarray, shape (m, d)
        Distinct labels, in :func:`numpy.unique` order.

    Raises
    ------
    InvalidInputError
        On a ``y`` that is not 2-D or ``groups`` not of its length.
    """
    y = np.asarray(y, dtype=float)
    groups = np.asarray(groups)
    if y.ndim != 2 or groups.shape != (len(y),):
        raise InvalidInputError(f"need y of shape (n, d) and groups of shape (n,); got "
                                f"{y.shape} and {groups.shape}")
    labels, which = np.unique(y, axis=0, return_inverse=True)
    objects = np.unique(groups, return_inverse=True)[1].reshape(-1)
    pairs = np.unique(np.column_stack([which.reshape(-1), objects]), axis=0)
    holders = np.bincount(pairs[:, 0], minlength=len(labels))  # objects per label
    shared = holders >= 2
    if holders[shared].sum() >= CATEGORY_SHARE * holders.sum():
        return labels[shared]
    return labels


def nearest_distance(estimates, prototypes) -> np.ndarray:
    """Euclidean distance from each estimate to its nearest prototype.

    Parameters
    ----------
    estimates : array_like, shape (n, d)
    prototypes : array_like, shape (m, d)
        m >= 1 label vectors.

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    e = np.atleast_2d(np.asarray(estimates, dtype=float))
    p = np.atleast_2d(np.asarray(prototypes, dtype=float))
    d2 = ((e[:, None, :] - p[None, :, :]) ** 2).sum(-1)
    return np.sqrt(d2.min(axis=1))


def fit_distance_scale(residuals, delta, levels=LEVELS,
                       when_short: str = "upper") -> tuple[float, float]:
    """The ``(c0, c1)`` of :mod:`this module <beliefplan.perception.uncertainty>`.

    Parameters
    ----------
    residuals : array_like, shape (n, d)
        Out-of-fold errors ``label - estimate``.
    delta : array_like, shape (n,)
        Distance of each estimate to its nearest training label.
    levels : pair of float
        The two ellipsoid levels to match, lower first.
    when_short : {"upper", "lower"}
        The level matched where no ``c0 / c1`` reaches the nominal ratio of the two
        levels' quantiles (by more than :data:`RATIO_TOLERANCE`) because the residuals'
        tail is heavier than the model can follow.

    Returns
    -------
    c0, c1 : float
        The variance is ``c0 + c1 * delta**2`` on every axis; ``c0 >= MIN_VARIANCE``. The
        lower level is matched, and the upper one through ``c0 / c1``; where no ratio
        reaches the upper one, ``when_short="upper"`` matches the upper level instead and
        the lower holds more than its share.

    Raises
    ------
    InvalidInputError
        On mismatched shapes, fewer than 2 residuals or NaN/inf.
    """
    r = np.asarray(residuals, dtype=float)
    dl = np.asarray(delta, dtype=float)
    if r.ndim != 2 or dl.shape != (r.shape[0],) or r.shape[0] < 2:
        raise InvalidInputError(
            f"need residuals of shape (n, d) with n >= 2 and delta of shape (n,); got "
            f"{r.shape} and {dl.shape}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(dl))):
        raise InvalidInputError("residuals or delta contain NaN or inf")
    if when_short not in ("upper", "lower"):
        raise InvalidInputError(f"when_short must be 'upper' or 'lower', got {when_short!r}")
    lo, hi = (float(v) for v in levels)
    d = r.shape[1]
    q_lo, q_hi = chi2.ppf(lo, d), chi2.ppf(hi, d)
    sq = (r**2).sum(axis=1)
    # u[j, i] = |r_i|^2 / (rho_j + delta_i^2); its quantile ratio depends on rho only
    u = sq[None, :] / (_RHO_GRID[:, None] + dl[None, :] ** 2)
    med, top = np.quantile(u, lo, axis=1), np.quantile(u, hi, axis=1)
    ok = med > 0
    if not ok.any():  # every residual is zero: the smallest covariance is already too wide
        return MIN_VARIANCE, 0.0
    ratio = np.where(ok, top / np.where(ok, med, 1.0), np.inf)
    miss = np.log(ratio) - np.log(q_hi / q_lo)
    j = int(np.argmin(np.abs(miss)))
    # Where no rho reaches the nominal ratio because the residuals' tail is heavier than
    # the model can follow (continuous labels make delta near zero for every estimate, and
    # many exact estimates make the median small), matching the median would leave the
    # upper ellipsoid short: an overconfident observation, which a belief cannot undo.
    # There the upper level is matched, and the lower one holds more than its share.
    upper = when_short == "upper" and miss[j] > np.log(RATIO_TOLERANCE)
    level, q, at = (hi, q_hi, top) if upper else (lo, q_lo, med)
    c1 = float(at[j] / q)
    c0 = float(_RHO_GRID[j] * c1)
    if c0 < MIN_VARIANCE:  # keep the floor; the matched level still sets c1 beside it
        c0 = MIN_VARIANCE
        c1 = _refit_slope(sq, dl, c0, level, q)
    return c0, c1


def _refit_slope(sq: np.ndarray, dl: np.ndarray, c0: float, level: float, q: float) -> float:
    """The slope c1 >= 0 whose distances have their ``level`` quantile at ``q``, c0 fixed."""
    def share_inside(c1: float) -> float:
        return float(np.mean(sq / (c0 + c1 * dl**2) <= q))

    if share_inside(0.0) >= level:
        return 0.0
    lo, hi = 0.0, 1.0
    while share_inside(hi) < level and hi < 1e6:
        hi *= 2.0
    for _ in range(60):  # bisection on a monotone step function
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if share_inside(mid) >= level else (mid, hi)
    return hi


def mahalanobis_sq(labels, means, covs) -> np.ndarray:
    """Squared Mahalanobis distance of each label from its observation.

    Parameters
    ----------
    labels, means : array_like, shape (n, d)
    covs : array_like, shape (n, d, d)

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    r = np.asarray(labels, dtype=float) - np.asarray(means, dtype=float)
    sol = np.linalg.solve(np.asarray(covs, dtype=float), r[..., None])[..., 0]
    return np.einsum("ni,ni->n", r, sol)


def coverage_shares(d2, dim: int, levels=LEVELS) -> dict[str, float]:
    """Share of squared distances inside each level's chi-square ellipsoid.

    Parameters
    ----------
    d2 : array_like, shape (n,)
        Squared Mahalanobis distances.
    dim : int
        Degrees of freedom (the property count).
    levels : sequence of float

    Returns
    -------
    dict
        ``{str(level): share}``, e.g. ``{"0.5": 0.52, "0.9": 0.88}``.
    """
    d2 = np.asarray(d2, dtype=float)
    if d2.size == 0:
        raise InvalidInputError("coverage of no observations is undefined")
    return {str(lv): float(np.mean(d2 <= chi2.ppf(lv, dim))) for lv in levels}
