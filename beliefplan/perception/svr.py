"""Per-action nu-SVR from a recording's features to properties (Gemici & Saxena, VI-B).

Two configurations of Table II, on its spectral features. ``kernel="linear"`` is the
paper's: one linear nu-SVR per property on every feature of a feature set (hundreds of log
band powers). ``kernel="rbf"`` (the kitchen's default)
keeps the features an extra-trees ranking finds informative and fits RBF nu-SVRs on them:
with a couple of hundred probes per action, most of the 900 features are noise to a linear
model (on the default data set its best sets reach .11-.16 NRMSE, the RBF model .05-.08).
Both choose everything (the set, the number of kept features, C and nu) by grouped
cross-validation on the training data only. For recordings that are not the kitchen's, the
features and the kernel are chosen too, per action and property
(:mod:`beliefplan.perception.search`).

A recording unlike every training recording (a dead sensor, noise, another robot) still gets
a confident estimate from a regressor, so :meth:`SVRPerceiver.observe` measures how far its
features lie from the training features and, beyond what held-out training recordings
reach (:data:`OOD_MARGIN`), warns with an
:class:`~beliefplan.errors.OutOfDistributionWarning`.

The estimator is here; the checks and candidate lists of its parameters are in
:mod:`beliefplan.perception.svr_params`, its per-action fits in
:mod:`beliefplan.perception.svr_fit` and the feature distance in
:mod:`beliefplan.perception.feature_spread` (``KERNELS``, ``KERNEL_CHOICES`` and
``OOD_MARGIN`` are importable from here too).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import ClassVar

import numpy as np
from sklearn import config_context
from sklearn.pipeline import Pipeline

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception.base import (
    Observation,
    Perceiver,
    check_fit_inputs,
    check_is_fitted,
)
from beliefplan.perception.families import features_of
from beliefplan.perception.feature_spread import (  # noqa: F401 (public names kept here)
    OOD_MARGIN,
    feature_spread,
    flag,
    spread_distance,
)
from beliefplan.perception.features import FEATURE_NAMES, recording_features
from beliefplan.perception.metrics import nrmse
from beliefplan.perception.rbf import (
    grouped_folds,
    rbf_predict,
    rbf_terms,
)
from beliefplan.perception.search import SELECTION_RULE
from beliefplan.perception.svr_fit import SVRFits
from beliefplan.perception.svr_params import (  # noqa: F401 (public names kept here)
    KERNEL_CHOICES,
    KERNELS,
    SVRParams,
)
from beliefplan.perception.uncertainty import (
    category_labels,
    fit_distance_scale,
    nearest_distance,
)
from beliefplan.properties import PropertySpace, as_space
from beliefplan.recording import HapticRecording
from beliefplan.recording import channel_set as channel_set_of

#: Added to each residual covariance's diagonal so it is never singular
#: (variance units of the [0, 1] labels: a standard deviation of 0.01).
COV_JITTER = 1e-4
#: Training rows of one action from which its linear fits run in ``n_jobs`` processes
#: (fewer run in this one: the pool's overhead per call outweighs them, see ``fit``).
PARALLEL_MIN_ROWS = 100


class SVRPerceiver(SVRParams, SVRFits, Perceiver):
    """One nu-SVR per action and property, on the spectral features of a feature set.

    Parameters
    ----------
    feature_sets : "auto", "best", "all", str or mapping
        ``"best"``: choose each action's set among
        :data:`~beliefplan.perception.features.FEATURE_SETS` by grouped cross-validation on the
        training data (lowest NRMSE); ``"all"``: every channel of the recordings; a set
        name: that set for every action; a mapping of action name to set name; or a mapping
        of set names to channel patterns (``{"force": ["gripper.force.*"], "pose":
        ["gripper.pos.*"]}``, :mod:`fnmatch` patterns), among which each action's set is
        chosen as for ``"best"``. ``"auto"`` (default): ``"C+E+D"`` for the RBF kernel, whose
        feature ranking chooses among all channels, and ``"best"`` for the linear one; for
        recordings whose channels are not all Table I inputs, ``"all"``.
    kernel : {"auto", "rbf", "linear", "ridge"}
        ``"rbf"``: the ``k`` features an extra-trees ranking puts first, then an RBF nu-SVR
        per property with shared ``k``, ``C`` and ``nu``. ``"linear"``: the paper's linear
        nu-SVR on every feature of the set, ``C`` and ``nu`` per property. ``"ridge"``: a
        ridge regression per property on every feature of the families, winsorized, its
        penalty chosen by leave-one-object-out (the search's squared-loss model; never
        Table II's), the only candidate beside the training mean.
        ``"auto"`` (default): ``"rbf"`` for the kitchen's recordings (every channel a
        Table I input); for other recordings, linear and RBF nu-SVRs and the ridge per
        property by grouped CV (:mod:`beliefplan.perception.search`).
    feature_family : "auto", str or sequence of str
        Which features describe a recording (:mod:`beliefplan.perception.families`):
        ``"spectra"`` (Table I's), ``"time"``, ``"frequency"``, ``"cross"``, ``"catch22"``, or a
        ``"+"``-joined combination (``"time+cross"``) for every action; a list or tuple of
        families to choose among, alone or combined, per action and property by grouped
        CV under the one-standard-error rule. ``"auto"`` (default): ``"spectra"`` for the
        kitchen's recordings (Table II's features, whose figures stay as they were), all
        five families (:data:`~beliefplan.perception.families.FAMILIES`) for other
        recordings (``"cross"`` only for a set of at most
        :data:`~beliefplan.perception.families.MAX_CROSS_CHANNELS` channels). Outside
        ``"spectra"`` with one nu-SVR kernel, a property's model is the search's:
        standardize, rank by extra trees, keep ``k`` (5 to 50), nu-SVR; or the ridge on
        every feature; or the training mean, which competes with either.
    nu_grid : sequence of float, optional
        Candidate ``nu`` in (0, 1]; default (0.25, 0.5, 0.75) linear, (0.5,) RBF (the
        search's: :data:`~beliefplan.perception.search.SEARCH_GRIDS`).
    C_grid : sequence of float, optional
        Candidate ``C`` > 0; default (0.001, 0.01, 0.1) linear (with hundreds of
        standardized features, C of 0.01 and above is already a hard margin), (1, 3, 10)
        RBF (the search's: :data:`~beliefplan.perception.search.SEARCH_GRIDS`).
    n_features_grid : sequence of int
        Candidate numbers of kept features (Table II's RBF only; clipped to the set's
        size; the search uses :data:`~beliefplan.perception.search.SEARCH_N_FEATURES`).
    cv : int
        Number of :class:`~sklearn.model_selection.GroupKFold` folds of the search (>= 2);
        every action needs at least this many object groups.
    cv_oof : int
        Folds of the out-of-fold estimates behind ``cov_``, ``oof_`` and the calibration
        (>= 2; at most the action's groups). More folds train each fold's model on more of
        the data, so its errors are closer to the final model's.
    uncertainty : {"calibrated", "residual"}
        The covariance :meth:`observe` reports. ``"calibrated"`` (default):
        ``(c0 + c1 delta**2) I``, ``delta`` the estimate's distance to the nearest training
        label, ``c0, c1`` per action such that the 50 % and 90 % ellipsoids hold 50 % and
        90 % of the out-of-fold labels (:mod:`beliefplan.perception.uncertainty`).
        ``"residual"``: the action's ``cov_``.
    n_trees : int
        Trees of the feature ranking (RBF and the search).
    random_state : int
        Seed of the feature ranking (RBF and the search); the rest draws no random numbers.
    n_jobs : int, optional
        Parallel jobs of the grid search and the out-of-fold predictions (joblib convention);
        a linear-kernel action with fewer than :data:`PARALLEL_MIN_ROWS` training rows fits
        in this process, and a search among families and kernels runs its properties in
        threads. The result does not depend on it.
    properties : PropertySpace, optional
        What ``y`` holds; default the paper's six properties on [0, 1]. The regressors are
        fitted on the labels normalized to [0, 1] per property, so the search, ``nu`` and the
        calibration mean the same in any units; estimates, covariances, ``oof_`` and
        ``prototypes_`` are in the space's units, clipped to its bounds.

    Attributes
    ----------
    actions_ : tuple of str
        Fitted actions, sorted.
    feature_set_ : dict of str to str
        Each action's feature set.
    channels_ : dict of str to tuple of str
        Each action's set's channels, in feature order; a recording must hold them.
    models_ : dict of str to tuple of Pipeline, length d, or Pipeline
        Per action: linear, one fitted ``StandardScaler + NuSVR`` per property; RBF, one
        fitted ``StandardScaler + SelectFromModel + MultiOutputRegressor(NuSVR)``; searched,
        one pipeline per property (its columns, ``StandardScaler``, the ranking, ``k``,
        nu-SVR; or the training mean).
    best_params_ : dict of str to tuple of dict, length d
        The chosen parameters per action and property (RBF: the same dict for every
        property, with ``n_features``; searched: with ``feature_family`` and ``kernel``).
    selected_features_ : dict of str to tuple of (str, str)
        Per action, the ``(channel, feature name)`` pairs the model reads (linear: every
        feature of the set).
    cov_ : dict of str to numpy.ndarray, shape (d, d)
        Per action, the out-of-fold residual second-moment matrix plus ``COV_JITTER * I``
        (in normalized units), in the space's squared units.
    cov_scale_ : dict of str to tuple of float
        Per action, the calibrated covariance's ``(c0, c1)``, in normalized units.
    prototypes_ : numpy.ndarray, shape (m, d)
        The training labels ``delta`` is measured to (in normalized coordinates): the
        categories, labels that two or more objects share, where most objects hold one;
        otherwise every distinct label
        (:func:`~beliefplan.perception.uncertainty.category_labels`). In the space's
        units.
    properties_ : PropertySpace
        The space fitted in.
    cv_nrmse_ : dict of str to float
        Per action, the NRMSE of ``oof_``: the root-mean-square error over every
        property and recording, each property normalized by its range.
    cv_nrmse_per_property_ : dict of str to numpy.ndarray, shape (d,)
        Per action and property, the normalized RMSE of ``oof_``.
    cv_rmse_ : dict of str to numpy.ndarray, shape (d,)
        Per action and property, the RMSE of ``oof_`` in the property's units.
    oof_ : dict of str to numpy.ndarray, shape (n_action, d)
        Per action, the out-of-fold estimates of its training recordings (in the order they
        were given, in the space's units): estimates that carry the regressor's real noise,
        for discovering haptic categories.
    oof_index_ : dict of str to numpy.ndarray of int, shape (n_action,)
        Which of the ``fit`` recordings each row of ``oof_`` belongs to.
    set_scores_ : dict of str to dict of str to float
        Per action, the search's cross-validated NRMSE of every set that was evaluated.
    families_ : dict of str to tuple of str
        Per action, the families its features are computed from (``("spectra",)`` for
        Table II's models).
    feature_family_ : dict of str to tuple of str, length d
        Per action and property, the family combination its model reads.
    kernel_ : dict of str to tuple of str, length d
        Per action and property, the kernel.
    search_ : dict of str to tuple of list of dict, length d
        Per action and property, every candidate the family and kernel search scored
        (``feature_family``, ``kernel``, ``cv_rmse`` and ``cv_se`` in normalized units,
        ``n_features``, ``C``, ``nu``); empty lists where nothing was searched.
    selection_rule_ : str
        How the search chose: ``"one-standard-error"``.
    feature_spread_ : dict of str to dict
        Per action, what its training features look like: ``"mean"`` and ``"std"``
        (arrays over the features of its set), ``"axes"`` (their standardized principal
        axes, shape (k, n_features)), ``"scale"`` (the largest out-of-fold level and
        structure distances), ``"oof_distance"`` (shape (n_action,), each training
        recording's :meth:`feature_distance` to the other ``cv_oof`` folds; at most 1) and
        ``"limit"`` (:data:`OOD_MARGIN`), beyond which :meth:`observe` warns. Absent from
        perceivers fitted before it existed, which do not warn.

    Notes
    -----
    Hyperparameters come from :class:`~sklearn.model_selection.GridSearchCV` with
    ``GroupKFold(cv)`` on ``groups`` (one object never sits in both a training and a
    validation fold); the RBF pipeline's feature ranking is refitted inside every fold, so
    its score is honest. ``GroupKFold(cv_oof)`` then gives out-of-fold estimates with the
    chosen parameters (clipped to [0, 1], as :meth:`observe` clips), from which ``cov_``,
    ``cov_scale_`` and ``cv_nrmse_`` are computed. ``cov_`` is the uncentred residual
    matrix ``R.T @ R / n``: a bias is an error too. Everything is deterministic
    (``GroupKFold`` does not shuffle; the trees are seeded; libsvm regression draws no
    random numbers).
    """

    def __init__(
        self,
        feature_sets: str | Mapping[str, str] = "auto",
        kernel: str = "auto",
        nu_grid: Sequence[float] | None = None,
        C_grid: Sequence[float] | None = None,
        n_features_grid: Sequence[int] = (25, 50, 100),
        cv: int = 3,
        cv_oof: int = 10,
        uncertainty: str = "calibrated",
        n_trees: int = 100,
        random_state: int = 0,
        n_jobs: int | None = None,
        properties: PropertySpace | None = None,
        feature_family: str | Sequence[str] = "auto",
    ):
        self.feature_sets = feature_sets
        self.kernel = kernel
        self.nu_grid = nu_grid
        self.C_grid = C_grid
        self.n_features_grid = n_features_grid
        self.cv = cv
        self.cv_oof = cv_oof
        self.uncertainty = uncertainty
        self.n_trees = n_trees
        self.random_state = random_state
        self.n_jobs = n_jobs
        self.properties = properties
        self.feature_family = feature_family

    #: Parameters added after the first release, with the values that reproduce what a
    #: perceiver pickled before them was fitted with (the linear model, residual covs).
    added_params: ClassVar[dict] = {"kernel": "linear", "n_features_grid": (25, 50, 100),
                                    "cv_oof": 3, "uncertainty": "residual", "n_trees": 100,
                                    "random_state": 0, "properties": None,
                                    "feature_family": "spectra"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update({**self.added_params, **state})
    # -- fitting ------------------------------------------------------------------------

    def fit(self, recordings: Sequence[HapticRecording], y, groups=None) -> SVRPerceiver:
        """Fit every action's models.

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n
            Recordings of one or more actions (grouped by ``recording.action``); within an
            action all must hold the first one's channels.
        y : array_like, shape (n, d), or (n,) for a one-property space
            Property labels within ``properties``' bounds (default: six, in [0, 1]).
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
            For an unknown feature set name, kernel or uncertainty.
        """
        self._check_params()
        space = as_space(self.properties)
        recs, y_units, groups = check_fit_inputs(recordings, y, groups, space)
        # the regressors see [0, 1] labels whatever the units (exact for the default space)
        y = space.normalize(y_units)
        d = space.dim
        rec_actions = np.array([r.action for r in recs])
        actions = tuple(sorted(set(rec_actions.tolist())))
        prototypes = category_labels(y, groups)

        feature_set, channels, models, params, cov, cv_nrmse, set_scores = ({} for _ in range(7))
        oof_est, oof_idx, selected, scale, terms, spread = {}, {}, {}, {}, {}, {}
        nrmse_p, rmse_units, families, fam_of, kernel_of, searched = ({} for _ in range(6))
        for action in actions:
            idx = np.flatnonzero(rec_actions == action)
            all_channels = recs[idx[0]].channels
            table_i = all(channel_set_of(c) is not None for c in all_channels)
            kernels, fams, search = self._search_plan(table_i)
            ya, ga = y[idx], groups[idx]
            n_groups = len(np.unique(ga))
            if n_groups < self.cv:
                raise InvalidInputError(
                    f"action {action!r} has {n_groups} object group(s) in {len(idx)} "
                    f"recording(s); cv={self.cv} needs at least {self.cv}"
                )
            # joblib's process pool costs tens of ms per parallel call, which a small
            # action's linear fits (microseconds each) do not repay. Measured on Table II's
            # linear rows: 2 jobs 26 % slower than 1 at 11 training rows per action, 20 %
            # faster at 175. The RBF's tree rankings do repay it: 2 jobs fit the default
            # 22 % faster at 29 rows per action (14.7 s against 18.9 s).
            small_linear = kernels == ("linear",) and len(idx) < PARALLEL_MIN_ROWS
            self._fit_jobs = None if small_linear else self.n_jobs
            candidates, fixed = self._candidates(action, table_i, kernels[0])
            oof_folds = grouped_folds(min(int(self.cv_oof), n_groups), ya, ga)
            # A search makes thousands of small fits, and scikit-learn's per-call checks
            # of them (finiteness, parameters) cost a sixth of the fit at a lab's 60 probes
            # (measured) and change no number: the features are checked finite where they
            # are made, and the parameters by _check_params.
            with config_context(assume_finite=True, skip_parameter_validation=True):
                if fams == ("spectra",) and kernels in (("rbf",), ("linear",)):
                    fit = self._fit_table_ii(action, [recs[i] for i in idx], ya, ga,
                                             all_channels, candidates, fixed, kernels[0],
                                             oof_folds)
                else:
                    fit = self._fit_searched(action, [recs[i] for i in idx], ya, ga,
                                             all_channels, candidates, fixed, kernels, fams,
                                             search, oof_folds)
            (best, set_channels, fams_read, X, oof, models[action], params[action],
             selected[action], set_scores[action], cand_lists) = fit
            if isinstance(models[action], Pipeline):
                terms[action] = rbf_terms(models[action], X)
            spread[action] = feature_spread(X, oof_folds)
            oof = np.clip(oof.reshape(len(idx), d), 0.0, 1.0)
            resid = ya - oof
            cov[action] = space.denormalize_cov(resid.T @ resid / len(idx)
                                                + COV_JITTER * np.eye(d))
            scale[action] = fit_distance_scale(resid, nearest_distance(oof, prototypes))
            feature_set[action] = best
            channels[action] = set_channels
            families[action] = fams_read
            fam_of[action] = tuple(p.get("feature_family", "spectra") for p in params[action])
            kernel_of[action] = tuple(p.get("kernel", kernels[0]) for p in params[action])
            searched[action] = cand_lists
            cv_nrmse[action] = nrmse(ya, oof)
            nrmse_p[action] = np.sqrt(np.mean(resid**2, axis=0))
            rmse_units[action] = nrmse_p[action] * space.span
            oof_est[action], oof_idx[action] = space.denormalize(oof), idx

        del self._fit_jobs
        self.actions_ = actions
        self.feature_set_ = feature_set
        self.channels_ = channels
        self.models_ = models
        self.best_params_ = params
        self.selected_features_ = selected
        self.cov_ = cov
        self.cov_scale_ = scale
        self.prototypes_ = space.denormalize(prototypes)
        self.cv_nrmse_ = cv_nrmse
        self.cv_nrmse_per_property_ = nrmse_p
        self.cv_rmse_ = rmse_units
        self.properties_ = space
        self._norm_prototypes = prototypes
        self.oof_ = oof_est
        self.oof_index_ = oof_idx
        self.set_scores_ = set_scores
        self.feature_spread_ = spread
        self.families_ = families
        self.feature_family_ = fam_of
        self.kernel_ = kernel_of
        self.search_ = searched
        self.selection_rule_ = SELECTION_RULE
        self._rbf_terms = terms
        return self

    def feature_usage(self) -> dict:
        """Where the information sits: the shares of the read features per input and band.

        Returns
        -------
        dict
            ``{action: {"n_features": int, "inputs": {code: share}, "bands": {feature
            name: share}, "features": {feature name: share}}}``; ``code`` is a channel's
            sensor, its Table I input for the kitchen's (``"D1"``, ``"E2"``, ...; both arms
            pooled). ``inputs`` and ``features`` sum to 1 (sorted by share); ``bands`` holds
            the Table I bands among the features, in band order. An action whose models all
            predict the training mean reads nothing (empty shares).
        """
        check_is_fitted(self, ["selected_features_"])
        out = {}
        for action, feats in self.selected_features_.items():
            n = len(feats)
            inputs, bands = {}, {}
            for channel, name in feats:
                code = channel.split(".")[1]
                inputs[code] = inputs.get(code, 0) + 1 / n
                bands[name] = bands.get(name, 0) + 1 / n
            out[action] = {
                "n_features": n,
                "inputs": dict(sorted(inputs.items(), key=lambda kv: (-kv[1], kv[0]))),
                "bands": {b: bands[b] for b in FEATURE_NAMES if b in bands},
                "features": dict(sorted(bands.items(), key=lambda kv: (-kv[1], kv[0]))),
            }
        return out

    # -- prediction ---------------------------------------------------------------------

    def _features(self, rec: HapticRecording) -> np.ndarray:
        if not isinstance(rec, HapticRecording):
            raise InvalidInputError(f"expected a HapticRecording; got {type(rec).__name__}")
        if rec.action not in self.models_:
            raise UnknownNameError("action", rec.action, self.actions_)
        fams = getattr(self, "families_", {}).get(rec.action, ("spectra",))  # older pickles
        if fams == ("spectra",):
            return recording_features(rec, self.channels_[rec.action]).reshape(-1)
        return features_of(rec, self.channels_[rec.action], fams)

    def predict(self, recordings: Sequence[HapticRecording]) -> np.ndarray:
        """Property estimates of several recordings (any mix of fitted actions).

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n

        Returns
        -------
        numpy.ndarray, shape (n, d)
            In the units of ``properties_``, clipped to its bounds.
        """
        check_is_fitted(self, ["models_"])
        recs = list(recordings)
        rows = [self._features(r) for r in recs]
        space = self._space()
        out = np.empty((len(recs), space.dim))
        actions = np.array([r.action for r in recs])
        for action in dict.fromkeys(actions.tolist()):
            idx = np.flatnonzero(actions == action)
            out[idx] = self._estimate(action, np.stack([rows[i] for i in idx]))
        return space.denormalize(np.clip(out, 0.0, 1.0))

    def _space(self) -> PropertySpace:
        # perceivers pickled before property spaces were fitted in the default one
        return getattr(self, "properties_", None) or as_space(None)

    def _estimate(self, action: str, X: np.ndarray) -> np.ndarray:
        """Unclipped normalized estimates (n, d) of one action's feature rows."""
        model = self.models_[action]
        if isinstance(model, Pipeline):  # RBF: one multi-output pipeline
            return rbf_predict(self._rbf_terms[action], X).reshape(len(X), -1)
        return np.column_stack([m.predict(X) for m in model])

    def feature_distance(self, recordings: Sequence[HapticRecording]) -> np.ndarray:
        """How far each recording's features lie from its action's training features.

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n

        Returns
        -------
        numpy.ndarray, shape (n,)
            The larger of two medians over the features, each divided by its largest value
            among held-out training recordings (so 1 is the farthest of those): ``|z|``,
            ``z`` the features standardized by the training mean and std (their level),
            and ``|z - P z|``, ``P`` the projection onto the training's principal axes
            (their structure). :meth:`observe` warns above
            ``feature_spread_[action]["limit"]``. NaN for a perceiver fitted before
            ``feature_spread_`` existed.
        """
        check_is_fitted(self, ["models_"])
        recs = list(recordings)
        rows = [self._features(r) for r in recs]
        spread = getattr(self, "feature_spread_", {})  # absent from older pickles
        out = np.full(len(recs), np.nan)
        for i, (rec, x) in enumerate(zip(recs, rows, strict=True)):
            if rec.action in spread:
                out[i] = spread_distance(x[None], spread[rec.action])[0]
        return out

    def observation_covs(self, actions: Sequence[str], estimates) -> np.ndarray:
        """The covariances :meth:`observe` reports for given estimates.

        Parameters
        ----------
        actions : sequence of str, length n
        estimates : array_like, shape (n, d)
            Clipped estimates, as :meth:`predict` returns them.

        Returns
        -------
        numpy.ndarray, shape (n, d, d)
            In the space's units.
        """
        check_is_fitted(self, ["models_"])
        space = self._space()
        est = np.asarray(estimates, dtype=float).reshape(-1, space.dim)
        acts = list(actions)
        if self.uncertainty == "residual":
            return np.stack([self.cov_[a] for a in acts])
        delta = nearest_distance(space.normalize(est),
                                 getattr(self, "_norm_prototypes", self.prototypes_))
        c = np.array([self.cov_scale_[a] for a in acts]).reshape(-1, 2)
        var = c[:, 0] + c[:, 1] * delta**2
        return space.denormalize_cov(var[:, None, None] * np.eye(space.dim)[None])

    def observe(self, recording: HapticRecording) -> Observation:
        """Estimate the properties behind one recording.

        Parameters
        ----------
        recording : HapticRecording
            Of a fitted action, holding ``channels_[recording.action]``.

        Returns
        -------
        Observation
            ``mean`` in the space's units, within its bounds; ``cov`` calibrated to the
            estimate's distance from the nearest training label, or the action's ``cov_``
            (see ``uncertainty``).
            ``meta`` holds ``"feature_distance"`` (:meth:`feature_distance`),
            ``"feature_distance_limit"`` and ``"out_of_distribution"`` (the first above
            the second); empty for a perceiver fitted before ``feature_spread_``.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        UnknownNameError
            For an action that was not fitted.

        Warns
        -----
        OutOfDistributionWarning
            When the recording's features lie farther from the training features than
            ``feature_spread_[action]["limit"]``: the estimate is an extrapolation.
        """
        check_is_fitted(self, ["models_"])
        x = self._features(recording)[None]  # checks the recording and its action
        action = recording.action
        # what predict returns
        mean = self._space().denormalize(np.clip(self._estimate(action, x), 0.0, 1.0))[0]
        cov = self.observation_covs([action], mean[None])[0]
        # absent from older pickles, which flag nothing
        meta = flag(x[0], getattr(self, "feature_spread_", {}).get(action), action)
        return Observation(action, mean, cov, meta=meta)
