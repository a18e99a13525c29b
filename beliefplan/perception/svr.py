"""Per-action linear nu-SVR from spectral features to properties (Gemici & Saxena, VI-B)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, GroupKFold, cross_val_predict
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import NuSVR

from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.features import FEATURE_SETS, recording_features, set_mask
from beliefplan.perception.base import (
    Observation,
    Perceiver,
    check_fit_inputs,
    check_is_fitted,
)
from beliefplan.perception.evaluate import nrmse
from beliefplan.properties import N_PROPERTIES
from beliefplan.recording import HapticRecording

#: Added to each residual covariance's diagonal so it is never singular
#: (variance units of the [0, 1] labels: a standard deviation of 0.01).
COV_JITTER = 1e-4


def _pipeline() -> Pipeline:
    return Pipeline([("scale", StandardScaler()), ("svr", NuSVR(kernel="linear"))])


class SVRPerceiver(Perceiver):
    """One linear nu-SVR per action and property, on the spectral features of a feature set.

    Parameters
    ----------
    feature_sets : "best", str or mapping of str to str
        ``"best"``: choose each action's set among :data:`~beliefplan.features.FEATURE_SETS`
        by grouped cross-validation on the training data (lowest NRMSE); a set name:
        that set for every action; a mapping: action name to set name.
    nu_grid : sequence of float
        Candidate ``nu`` in (0, 1].
    C_grid : sequence of float
        Candidate ``C`` > 0. With hundreds of standardized features and a few hundred
        samples, C of 0.01 and above is already a hard margin, so the grid reaches lower.
    cv : int
        Number of :class:`~sklearn.model_selection.GroupKFold` folds (>= 2); every action
        needs at least this many object groups.
    n_jobs : int, optional
        Parallel jobs of the grid search and the out-of-fold predictions (joblib convention).

    Attributes
    ----------
    actions_ : tuple of str
        Fitted actions, sorted.
    feature_set_ : dict of str to str
        Each action's feature set.
    channels_ : dict of str to tuple of str
        Each action's selected channels, in feature order; a recording must hold them.
    models_ : dict of str to tuple of Pipeline, length 6
        Per action, one fitted ``StandardScaler + NuSVR`` per property.
    best_params_ : dict of str to tuple of dict, length 6
        The chosen ``nu`` and ``C`` per action and property.
    cov_ : dict of str to numpy.ndarray, shape (6, 6)
        Per action, the out-of-fold residual second-moment matrix plus ``COV_JITTER * I``.
    cv_nrmse_ : dict of str to float
        Per action, the out-of-fold NRMSE of the chosen set.
    oof_ : dict of str to numpy.ndarray, shape (n_action, 6)
        Per action, the out-of-fold estimates of its training recordings (in the order they
        were given): estimates that carry the regressor's real noise, for discovering
        haptic categories.
    oof_index_ : dict of str to numpy.ndarray of int, shape (n_action,)
        Which of the ``fit`` recordings each row of ``oof_`` belongs to.
    set_scores_ : dict of str to dict of str to float
        Per action, the out-of-fold NRMSE of every set that was evaluated.

    Notes
    -----
    Hyperparameters come from :class:`~sklearn.model_selection.GridSearchCV` with
    ``GroupKFold(cv)`` on ``groups`` (one object never sits in both a training and a
    validation fold); the same folds then give out-of-fold predictions with the chosen
    hyperparameters (clipped to [0, 1], as :meth:`observe` clips), from which both the set
    score and ``cov_`` are computed. ``cov_`` is the uncentred residual matrix
    ``R.T @ R / n``: a bias is an error too. Everything is deterministic (``GroupKFold``
    does not shuffle; libsvm regression draws no random numbers).
    """

    def __init__(
        self,
        feature_sets: str | Mapping[str, str] = "best",
        nu_grid: Sequence[float] = (0.25, 0.5, 0.75),
        C_grid: Sequence[float] = (0.001, 0.01, 0.1),
        cv: int = 3,
        n_jobs: int | None = None,
    ):
        self.feature_sets = feature_sets
        self.nu_grid = nu_grid
        self.C_grid = C_grid
        self.cv = cv
        self.n_jobs = n_jobs

    # -- parameter checks ---------------------------------------------------------------

    def _check_params(self) -> None:
        if not isinstance(self.cv, (int, np.integer)) or isinstance(self.cv, bool) or self.cv < 2:
            raise InvalidInputError(f"cv must be an integer >= 2; got {self.cv!r}")
        for name, grid, low, high in (
            ("nu_grid", self.nu_grid, 0.0, 1.0),
            ("C_grid", self.C_grid, 0.0, np.inf),
        ):
            values = list(grid)
            if not values:
                raise InvalidInputError(f"{name} is empty; give at least one value")
            for v in values:
                try:
                    ok = bool(np.isfinite(float(v)) and low < float(v) <= high)
                except (TypeError, ValueError):
                    ok = False
                if not ok:
                    raise ParameterRangeError(name, v, low, high, "SVRPerceiver")

    def _candidates(self, action: str) -> tuple[tuple[str, ...], bool]:
        """Feature sets to try for ``action`` and whether the user fixed the set."""
        fs = self.feature_sets
        if isinstance(fs, str):
            if fs == "best":
                return FEATURE_SETS, False
            if fs not in FEATURE_SETS:
                raise UnknownNameError("feature set", fs, ("best", *FEATURE_SETS))
            return (fs,), True
        if isinstance(fs, Mapping):
            if action not in fs:
                raise InvalidInputError(
                    f"feature_sets has no entry for action {action!r}; "
                    f"it names: {', '.join(map(str, fs))}"
                )
            if fs[action] not in FEATURE_SETS:
                raise UnknownNameError("feature set", fs[action], FEATURE_SETS)
            return (fs[action],), True
        raise InvalidInputError(
            f"feature_sets must be 'best', a feature set name or a mapping action -> set; "
            f"got {type(fs).__name__}"
        )

    # -- fitting ------------------------------------------------------------------------

    def _search(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray):
        """Grouped grid search per property; returns (params per property, OOF predictions)."""
        folds = GroupKFold(n_splits=self.cv)
        grid = {
            "svr__nu": [float(v) for v in self.nu_grid],
            "svr__C": [float(v) for v in self.C_grid],
        }
        single = len(grid["svr__nu"]) * len(grid["svr__C"]) == 1
        params, oof = [], np.empty_like(y)
        for p in range(N_PROPERTIES):
            if single:  # nothing to choose: skip the search
                best = {k: v[0] for k, v in grid.items()}
            else:
                search = GridSearchCV(
                    _pipeline(),
                    grid,
                    scoring="neg_root_mean_squared_error",
                    cv=folds,
                    n_jobs=self.n_jobs,
                    refit=False,
                )
                best = search.fit(X, y[:, p], groups=groups).best_params_
            est = clone(_pipeline()).set_params(**best)
            oof[:, p] = cross_val_predict(
                est, X, y[:, p], groups=groups, cv=folds, n_jobs=self.n_jobs
            )
            params.append(dict(best))
        return params, np.clip(oof, 0.0, 1.0)

    def fit(self, recordings: Sequence[HapticRecording], y, groups=None) -> SVRPerceiver:
        """Fit every action's models.

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n
            Recordings of one or more actions (grouped by ``recording.action``); within an
            action all must hold the first one's channels.
        y : array_like, shape (n, 6)
            Property labels in [0, 1].
        groups : array_like, shape (n,), optional
            Object-instance ids; default: every recording its own group.

        Returns
        -------
        self

        Raises
        ------
        InvalidInputError
            On bad shapes or parameters, or an action with fewer than ``cv`` groups.
        RecordingError
            If a recording lacks a channel its action's first recording has.
        UnknownNameError
            For an unknown feature set name.
        """
        self._check_params()
        recs, y, groups = check_fit_inputs(recordings, y, groups)
        rec_actions = np.array([r.action for r in recs])
        actions = tuple(sorted(set(rec_actions.tolist())))

        feature_set, channels, models, params, cov, cv_nrmse, set_scores = ({} for _ in range(7))
        oof_est, oof_idx = {}, {}
        for action in actions:
            candidates, fixed = self._candidates(action)
            idx = np.flatnonzero(rec_actions == action)
            ya, ga = y[idx], groups[idx]
            n_groups = len(np.unique(ga))
            if n_groups < self.cv:
                raise InvalidInputError(
                    f"action {action!r} has {n_groups} object group(s) in {len(idx)} "
                    f"recording(s); cv={self.cv} needs at least {self.cv}"
                )
            all_channels = recs[idx[0]].channels
            # Spectra once per recording; every feature set slices this cache.
            feats = np.stack([recording_features(recs[i], all_channels) for i in idx])
            scores, results = {}, {}
            for name in candidates:
                mask = set_mask(all_channels, name)
                if not mask.any():
                    if fixed:
                        raise InvalidInputError(
                            f"feature set {name!r} selects none of the channels of "
                            f"action {action!r}"
                        )
                    continue
                X = feats[:, mask].reshape(len(idx), -1)
                prm, oof = self._search(X, ya, ga)
                scores[name] = nrmse(ya, oof)
                results[name] = (mask, X, prm, oof)
            best = min(scores, key=scores.__getitem__)  # ties: first in FEATURE_SETS order
            mask, X, prm, oof = results[best]
            models[action] = tuple(
                clone(_pipeline()).set_params(**prm[p]).fit(X, ya[:, p])
                for p in range(N_PROPERTIES)
            )
            resid = ya - oof
            cov[action] = resid.T @ resid / len(idx) + COV_JITTER * np.eye(N_PROPERTIES)
            feature_set[action] = best
            channels[action] = tuple(c for c, m in zip(all_channels, mask, strict=True) if m)
            params[action] = tuple(prm)
            cv_nrmse[action] = scores[best]
            oof_est[action], oof_idx[action] = oof, idx
            set_scores[action] = scores

        self.actions_ = actions
        self.feature_set_ = feature_set
        self.channels_ = channels
        self.models_ = models
        self.best_params_ = params
        self.cov_ = cov
        self.cv_nrmse_ = cv_nrmse
        self.oof_ = oof_est
        self.oof_index_ = oof_idx
        self.set_scores_ = set_scores
        return self

    # -- prediction ---------------------------------------------------------------------

    def _features(self, rec: HapticRecording) -> np.ndarray:
        if not isinstance(rec, HapticRecording):
            raise InvalidInputError(f"expected a HapticRecording; got {type(rec).__name__}")
        if rec.action not in self.models_:
            raise UnknownNameError("action", rec.action, self.actions_)
        return recording_features(rec, self.channels_[rec.action]).reshape(-1)

    def predict(self, recordings: Sequence[HapticRecording]) -> np.ndarray:
        """Property estimates of several recordings (any mix of fitted actions).

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n

        Returns
        -------
        numpy.ndarray, shape (n, 6)
            Clipped to [0, 1].
        """
        check_is_fitted(self, ["models_"])
        recs = list(recordings)
        rows = [self._features(r) for r in recs]
        out = np.empty((len(recs), N_PROPERTIES))
        actions = np.array([r.action for r in recs])
        for action in dict.fromkeys(actions.tolist()):
            idx = np.flatnonzero(actions == action)
            X = np.stack([rows[i] for i in idx])
            out[idx] = np.column_stack([m.predict(X) for m in self.models_[action]])
        return np.clip(out, 0.0, 1.0)

    def observe(self, recording: HapticRecording) -> Observation:
        """Estimate the properties behind one recording.

        Parameters
        ----------
        recording : HapticRecording
            Of a fitted action, holding ``channels_[recording.action]``.

        Returns
        -------
        Observation
            ``mean`` in [0, 1]^6, ``cov`` the action's ``cov_``.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        UnknownNameError
            For an action that was not fitted.
        """
        check_is_fitted(self, ["models_"])
        mean = self.predict([recording])[0]
        return Observation(recording.action, mean, self.cov_[recording.action])
