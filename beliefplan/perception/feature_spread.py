"""How far a recording's features lie from its action's training features.

A regressor gives a confident estimate even for a recording unlike every training recording
(a dead sensor, noise, another robot), so :class:`~beliefplan.perception.svr.SVRPerceiver`
measures the distance of its features from the training features, in units of what held-out
training recordings reach, and warns beyond :data:`OOD_MARGIN`. The latent perceivers do
the same on a summary of the signals their networks read (:func:`signal_summary`), so an
observation of any backend says in ``meta`` whether it extrapolates (:func:`flag`), and
the decision loop keeps a flagged one out of the belief.
"""

from __future__ import annotations

import warnings

import numpy as np

from beliefplan.errors import OutOfDistributionWarning

#: :meth:`SVRPerceiver.observe` warns when a recording's feature distance
#: (:meth:`SVRPerceiver.feature_distance`) exceeds this; 1 is the farthest a training
#: recording lies from the other folds' training recordings. Measured per action: held-out
#: objects reached at most 1.17 on kitchen data (400 probes; tofu, never trained on, 0.80)
#: and 1.24 on the synthetic test data; white noise (std 0.01 to 100) at least 1.94, an
#: all-zero recording 9.7.
OOD_MARGIN = 1.5
#: Share of the standardized training features' variance the principal axes keep. More
#: axes (0.99) follow the training folds' own noise: held-out kitchen probes then reach 1.5.
_OOD_VARIANCE = 0.9


def _feature_model(X: np.ndarray) -> dict:
    """Per-feature mean and std of the rows of ``X``, and their standardized principal axes.

    The axes kept explain :data:`_OOD_VARIANCE` of the standardized rows' variance.
    """
    std = X.std(axis=0)
    mean, std = X.mean(axis=0), np.where(std > 0.0, std, 1.0)  # as StandardScaler's scale_
    _, sv, axes = np.linalg.svd((X - mean) / std, full_matrices=False)
    power = np.cumsum(sv**2)
    k = int(np.searchsorted(power / power[-1], _OOD_VARIANCE)) + 1 if power[-1] > 0 else 0
    return {"mean": mean, "std": std, "axes": axes[:k]}


def _raw_distances(X: np.ndarray, model: dict) -> np.ndarray:
    """Level and structure distance of each row of ``X``, shape (n, 2).

    Level: the median over features of ``|z|``, ``z`` the row standardized by the training
    mean and std; it grows when most features sit at levels training never had (a dead or
    rescaled sensor) and ignores the few that any new object pushes into the tails. Structure:
    the median of ``|z - P z|``, ``P`` the projection onto the training's principal axes; it
    grows when the features do not vary together as in training (noise at a sensor's own
    level).
    """
    Z = (X - model["mean"]) / model["std"]
    axes = model["axes"]
    R = Z - (Z @ axes.T) @ axes
    return np.column_stack([np.median(np.abs(Z), axis=1), np.median(np.abs(R), axis=1)])


def feature_spread(X: np.ndarray, folds: list) -> dict:
    """What an action's training features look like, and how far held-out ones lie.

    Each training row's distances are measured to a model of the other folds, as a new
    object's would be (in-sample distances are smaller); ``scale`` is their maximum, so the
    distance (:func:`spread_distance`) of the farthest held-out training recording is 1.
    """
    oof = np.empty((len(X), 2))
    for train, test in folds:
        oof[test] = _raw_distances(X[test], _feature_model(X[train]))
    scale = oof.max(axis=0)
    scale = np.where(scale > 0.0, scale, 1.0)  # identical training recordings: raw units
    return {**_feature_model(X), "scale": scale, "oof_distance": (oof / scale).max(axis=1),
            "limit": OOD_MARGIN}


def spread_distance(X: np.ndarray, spread: dict) -> np.ndarray:
    """The larger of the level and structure distances in units of ``spread["scale"]``."""
    return (_raw_distances(X, spread) / spread["scale"]).max(axis=1)


def flag(x: np.ndarray, spread: dict | None, action: str, stacklevel: int = 3) -> dict:
    """An observation's ``meta`` on its distance from the training features; warns when
    the recording lies beyond ``spread["limit"]``.

    Parameters
    ----------
    x : numpy.ndarray, shape (F,)
        The recording's features.
    spread : dict or None
        :func:`feature_spread` of the action's training features (None: a model fitted
        before it, which flags nothing).
    action : str
    stacklevel : int
        Of the warning: 3 names the line that called the perceiver's ``observe``.

    Returns
    -------
    dict
        ``feature_distance``, ``feature_distance_limit`` and ``out_of_distribution`` (the
        first above the second); empty without ``spread``.
    """
    if spread is None:
        return {}
    dist = float(spread_distance(x[None], spread)[0])
    far = dist > spread["limit"]
    if far:
        # one text per action, so that the warning filters say it once, not once per
        # probe; the distance of each probe is in the observation's meta
        warnings.warn(
            f"a recording of action {action!r} lies far outside the training data "
            f"(feature distance above {spread['limit']:.3g}, where 1 is the farthest "
            "held-out training recording; Observation.meta['feature_distance'] has "
            "each probe's): its estimate extrapolates",
            OutOfDistributionWarning, stacklevel=stacklevel)
    return {"feature_distance": dist, "feature_distance_limit": spread["limit"],
            "out_of_distribution": far}


def signal_summary(x: np.ndarray) -> np.ndarray:
    """Each channel's mean, standard deviation, minimum and maximum over time.

    What a latent perceiver's distance is measured on: its networks read the standardized,
    resampled signals, whose levels and swings a dead, flat, rescaled or noisy sensor
    changes.

    Parameters
    ----------
    x : numpy.ndarray, shape (n, T, C)

    Returns
    -------
    numpy.ndarray, shape (n, 4 C)
    """
    x = np.asarray(x, dtype=float)
    return np.concatenate([x.mean(axis=1), x.std(axis=1), x.min(axis=1), x.max(axis=1)],
                          axis=1)


def action_spreads(X: np.ndarray, y: np.ndarray, groups: np.ndarray, actions: np.ndarray,
                   cv: int) -> dict:
    """:func:`feature_spread` of each action's rows, with folds grouped by object.

    Parameters
    ----------
    X : numpy.ndarray, shape (n, F)
        The recordings' features.
    y : numpy.ndarray, shape (n, d)
        Their labels (the folds are stratified by them where they are categories).
    groups, actions : numpy.ndarray, shape (n,)
        Object id and action of each row.
    cv : int
        Folds (at most the action's objects).

    Returns
    -------
    dict of str to dict
        Per action; an action probed on fewer than two objects has none (flags nothing).
    """
    from beliefplan.perception.rbf import grouped_folds

    out = {}
    for act in dict.fromkeys(actions.tolist()):
        sel = np.flatnonzero(actions == act)
        n_groups = len(np.unique(groups[sel]))
        if n_groups >= 2:
            folds = grouped_folds(min(int(cv), n_groups), y[sel], groups[sel])
            out[act] = feature_spread(X[sel], folds)
    return out
