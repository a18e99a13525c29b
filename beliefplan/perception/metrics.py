"""The normalized RMSE of Gemici & Saxena's Table II."""

from __future__ import annotations

import numpy as np

from beliefplan.errors import InvalidInputError

#: Width of the property space on every axis; labels live in [0, 1].
PROPERTY_RANGE = 1.0


def nrmse(y_true, y_pred) -> float:
    """Normalized root-mean-square error over all properties and samples.

    Parameters
    ----------
    y_true, y_pred : array_like, shape (n, 6) or (n,)
        Labels and estimates, same shape, finite.

    Returns
    -------
    float
        ``sqrt(mean((y_true - y_pred) ** 2)) / PROPERTY_RANGE``. Every property is labelled
        on [0, 1] (expert orderings projected linearly onto that interval), so the range is
        1 and the NRMSE equals the RMSE; dividing by the fixed range rather than by the
        sample range keeps scores of different test sets comparable.

    Raises
    ------
    InvalidInputError
        On empty or mismatched inputs or NaN/inf.
    """
    t = np.asarray(y_true, dtype=float)
    p = np.asarray(y_pred, dtype=float)
    if t.shape != p.shape:
        raise InvalidInputError(
            f"y_true and y_pred must have the same shape; got {t.shape} and {p.shape}"
        )
    if t.size == 0:
        raise InvalidInputError("nrmse of an empty set is undefined")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
        raise InvalidInputError("y_true or y_pred contains NaN or inf")
    return float(np.sqrt(np.mean((t - p) ** 2)) / PROPERTY_RANGE)
