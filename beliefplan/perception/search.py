"""Choosing a property's feature families and kernel by grouped cross-validation.

For recordings that are not the kitchen's, :class:`~beliefplan.perception.SVRPerceiver`
does not know which features carry a lab's label, nor whether it is linear in them. Per
action and property it scores candidates ``(families, kernel)`` with the same grouped
folds: each candidate standardizes, ranks the features by extra trees (inside every fold),
keeps the first ``k`` and fits a nu-SVR, with ``k``, ``C`` and ``nu`` chosen by the folds.

With 20-60 probes a search over many candidates overfits its own folds: the lowest CV error
among twenty is an optimistic draw. So the choice follows the one-standard-error rule
(Hastie, Tibshirani & Friedman, *Elements of Statistical Learning*, 7.10): among the single
families, the one with the fewest features whose CV RMSE lies within one standard error
of the best; a further family is added (forward selection) only when it lowers the CV
RMSE by more than one standard error. Between the kernels' choices and the training mean
(no feature at all, the null model), the one that reads the fewest features (then the
mean, then the linear kernel) among those within one standard error of the best. The
standard error is that of the out-of-fold RMSE over the objects (:func:`rmse_se`): the
spread of three folds' RMSEs is itself a noisy estimate (on one squeeze lab draw it put
one family set's standard error at a third or less of its neighbours', and forward
selection then added a family that raised the held-out error by 40 %).

A nu-SVR's loss is absolute beyond its tube, so on skewed labels it fits nearer their
median than their mean, which RMSE scores. The candidate ``"ridge"`` is the squared-loss
linear model: every feature of every family searched (its penalty does the choosing that
forward selection does for the SVRs), standardized and winsorized at :data:`WINSOR_Z`
standard deviations (a linear model extrapolates a heavy-tailed feature without bound),
its penalty chosen by leave-one-object-out inside every training fold
(:func:`grouped_loo_alpha`), so its fold scores are those of the whole procedure. It
competes under the same rule; and where the rule gives the training mean, the ridge,
which holds the mean as its limit of infinite penalty, replaces it when its out-of-fold
squared error is lower than the mean's by more than one standard error of their paired
difference (over objects) and its folds' RMSE is lower too. The paired error suits that
comparison: it is between two fixed procedures on the same probes, not the best of many
candidates, whose optimism the unpaired rule guards against.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, TransformerMixin
from sklearn.ensemble import ExtraTreesRegressor
from sklearn.linear_model import Ridge
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.svm import NuSVR
from sklearn.utils.parallel import Parallel, delayed

from beliefplan.perception.families import FAMILIES, family_name

#: Candidate numbers of kept features in the search (clipped to a candidate's size).
SEARCH_N_FEATURES = (5, 10, 25, 50)
#: Grids of the search per kernel when ``C_grid`` / ``nu_grid`` are not given. The linear
#: kernel reads few features here (at most 50, not Table I's hundreds), so its C may be
#: larger than the kitchen's linear grid.
SEARCH_GRIDS = {"linear": {"C": (0.01, 0.1, 1.0), "nu": (0.5,)},
                "rbf": {"C": (1.0, 3.0, 10.0), "nu": (0.5,)}}
#: The rule that chooses among the candidates.
SELECTION_RULE = "one-standard-error"
#: The kernel name of the null candidate (the training mean, no feature).
NULL_KERNEL = "mean"
#: The kernel name of the squared-loss linear candidate (ridge on every feature).
RIDGE_KERNEL = "ridge"
#: The ridge's penalties, chosen by leave-one-object-out (:func:`grouped_loo_alpha`; on
#: standardized features: 0.1 is nearly least squares, 1e5 nearly the mean).
RIDGE_ALPHAS = tuple(np.logspace(-1, 5, 25))
#: Standardized features are clipped to this many standard deviations for the ridge.
WINSOR_Z = 5.0
_TREE_MAX_FEATURES = 0.3


class FeatureRanking(TransformerMixin, BaseEstimator):
    """Reorder the columns by extra-trees importance (most important first), for all the
    label columns at once.

    Kept apart from the ``k`` that follows it, so that one fold's ranking serves every
    ``k`` (``SelectFromModel(max_features=k)`` refits its trees per ``k``). Only the order
    is kept after fitting.
    """

    def __init__(self, n_trees: int = 100, random_state: int = 0):
        self.n_trees = n_trees
        self.random_state = random_state

    def fit(self, X, y):
        y = np.asarray(y).reshape(len(X), -1)
        y = y[:, 0] if y.shape[1] == 1 else y  # multi-output trees rank for every property
        trees = ExtraTreesRegressor(n_estimators=self.n_trees, max_features=_TREE_MAX_FEATURES,
                                    random_state=self.random_state)
        self.order_ = np.argsort(-trees.fit(X, y).feature_importances_, kind="stable")
        return self

    def transform(self, X):
        return np.asarray(X)[:, self.order_]


class KeepFirst(TransformerMixin, BaseEstimator):
    """Keep the first ``k`` columns (after :class:`FeatureRanking`)."""

    def __init__(self, k: int = 10):
        self.k = k

    def fit(self, X, y=None):
        return self

    def transform(self, X):
        return np.asarray(X)[:, : self.k]


class PropertySVR(RegressorMixin, BaseEstimator):
    """A nu-SVR on one column of a label matrix.

    The steps before it (the ranking) see every property's labels, as in the search, where
    one ranking per fold serves all properties; this step fits only property ``output``.
    """

    def __init__(self, output: int = 0, kernel: str = "rbf", C: float = 1.0, nu: float = 0.5):
        self.output = output
        self.kernel = kernel
        self.C = C
        self.nu = nu

    def fit(self, X, y):
        y = np.asarray(y).reshape(len(X), -1)[:, self.output]
        self.svr_ = NuSVR(kernel=self.kernel, gamma="scale", C=self.C, nu=self.nu).fit(X, y)
        return self

    def predict(self, X):
        return self.svr_.predict(X)


class PropertyRidge(RegressorMixin, BaseEstimator):
    """Ridge regression of one column of a label matrix on winsorized standardized features.

    Its penalty ``alpha`` is the search's (:func:`grouped_loo_alpha` on the training
    data), fixed here as the SVRs' ``C`` is.
    """

    def __init__(self, output: int = 0, alpha: float = 1.0):
        self.output = output
        self.alpha = alpha

    def fit(self, X, y):
        y = np.asarray(y).reshape(len(X), -1)[:, self.output]
        self.ridge_ = Ridge(alpha=self.alpha).fit(winsorize(X), y)
        return self

    def predict(self, X):
        return self.ridge_.predict(winsorize(X))


def grouped_loo_alpha(Z: np.ndarray, y: np.ndarray, groups: np.ndarray,
                      alphas=RIDGE_ALPHAS) -> float:
    """The penalty of :data:`RIDGE_ALPHAS` whose ridge (with an intercept) has the lowest
    leave-one-object-out squared error on ``(Z, y)``.

    Written out because ``RidgeCV``'s efficient leave-one-out leaves out probes: with
    several probes of one object, the others stay in and reward a small penalty. A ridge
    is a linear smoother ``y_hat = H y``, so leaving object ``g`` out gives the residuals
    ``(I - H_gg)^-1 r_g`` exactly, from one SVD (``H = 11'/n + U diag(s^2 / (s^2 +
    alpha)) U'`` on the centred features). Ties go to the larger penalty.

    Parameters
    ----------
    Z : numpy.ndarray, shape (n, F)
        Winsorized standardized features.
    y : numpy.ndarray, shape (n,)
    groups : numpy.ndarray, shape (n,)
    alphas : sequence of float, ascending

    Returns
    -------
    float
    """
    n = len(y)
    U, sv, _ = np.linalg.svd(Z - Z.mean(axis=0), full_matrices=False)
    yc = y - y.mean()
    proj = U.T @ yc
    _, g, sizes = np.unique(groups, return_inverse=True, return_counts=True)
    g = g.reshape(-1)
    single = np.flatnonzero(sizes[g] == 1)  # one probe: e_i = r_i / (1 - h_ii), at once
    members = [np.flatnonzero(g == k) for k in np.flatnonzero(sizes > 1)]
    errors = []
    for alpha in alphas:
        shrink = sv**2 / (sv**2 + alpha)
        r = yc - U @ (shrink * proj)
        h_single = (U[single] ** 2 * shrink).sum(axis=1) + 1.0 / n
        sse = float(np.sum((r[single] / (1.0 - h_single)) ** 2))
        for ix in members:
            h = (U[ix] * shrink) @ U[ix].T + 1.0 / n
            e = np.linalg.lstsq(np.eye(len(ix)) - h, r[ix], rcond=None)[0]
            sse += float(e @ e)
        errors.append(sse)
    errors = np.array(errors)
    return float(alphas[int(np.flatnonzero(errors <= errors.min() * (1 + 1e-12))[-1])])


def clustered_se(values: np.ndarray, groups: np.ndarray) -> float:
    """The standard error of ``values.mean()`` with the objects as independent units.

    The cluster-robust (CR1) form: the per-object sums' spread about their share of the
    mean. With one value per object it is the plain ``std(ddof=1) / sqrt(n)``.

    Parameters
    ----------
    values : numpy.ndarray, shape (n,)
    groups : numpy.ndarray, shape (n,)

    Returns
    -------
    float
        ``inf`` for fewer than two objects.
    """
    _, g = np.unique(groups, return_inverse=True)
    g = g.reshape(-1)
    sums, counts = np.bincount(g, weights=values), np.bincount(g)
    n_g = len(sums)
    if n_g < 2:
        return float("inf")
    mean = values.mean()
    return float(np.sqrt(n_g / (n_g - 1) * np.sum((sums - counts * mean) ** 2)) / len(values))


def rmse_se(sq: np.ndarray, groups: np.ndarray) -> float:
    """The standard error of an out-of-fold RMSE over the objects.

    The delta method on the clustered standard error of the mean squared error:
    ``se(RMSE) = se(MSE) / (2 RMSE)``.

    Parameters
    ----------
    sq : numpy.ndarray, shape (n,)
        Every probe's out-of-fold squared error.
    groups : numpy.ndarray, shape (n,)

    Returns
    -------
    float
    """
    mse = float(sq.mean())
    if mse <= 0.0:
        return 0.0
    return float(clustered_se(sq, groups) / (2.0 * np.sqrt(mse)))


def winsorize(Z: np.ndarray) -> np.ndarray:
    """Standardized features clipped to +-:data:`WINSOR_Z`."""
    return np.clip(Z, -WINSOR_Z, WINSOR_Z)


class _Mean(RegressorMixin, BaseEstimator):
    """The training mean of one column of a label matrix (the null candidate's model)."""

    def __init__(self, output: int = 0):
        self.output = output

    def fit(self, X, y):
        self.mean_ = float(np.asarray(y).reshape(len(X), -1)[:, self.output].mean())
        return self

    def predict(self, X):
        return np.full(len(X), self.mean_)


def ranked_pipeline(kernel: str, n_trees: int, random_state: int, output: int = 0) -> Pipeline:
    """Standardize, rank by extra trees on every property, keep ``k``, nu-SVR on one."""
    return Pipeline([
        ("scale", StandardScaler()),
        ("rank", FeatureRanking(n_trees, random_state)),
        ("first", KeepFirst()),
        ("svr", PropertySVR(output, kernel)),
    ])


@dataclass(frozen=True)
class Candidate:
    """One scored candidate of a property's search.

    Attributes
    ----------
    families : tuple of str
    kernel : str
    cv_rmse : float
        Mean over the folds of the RMSE (normalized label units) with the best ``params``.
    cv_se : float
        The standard error of the out-of-fold RMSE over the objects (:func:`rmse_se`).
    params : dict
        ``{"n_features", "C", "nu"}``; the ridge's ``C`` and ``nu`` are None, and it adds
        ``"alpha"``, its penalty.
    n_columns : int
        The candidate's features before ranking.
    """

    families: tuple
    kernel: str
    cv_rmse: float
    cv_se: float
    params: dict = field(compare=False)
    n_columns: int = 0

    def to_dict(self) -> dict:
        return {"feature_family": family_name(self.families) or "none", "kernel": self.kernel,
                "cv_rmse": self.cv_rmse, "cv_se": self.cv_se, **self.params}


def _grid(kernel: str, given: Mapping) -> dict:
    return {k: tuple(given.get(k) or SEARCH_GRIDS[kernel][k]) for k in ("C", "nu")}


class Search:
    """One action's search: its folds, and each candidate's scaled, ranked fold data.

    The ranking of a fold depends on the families only (the trees rank on every property
    at once, as the kitchen's RBF model does), so every property and kernel reuses it.

    Parameters
    ----------
    blocks : mapping of str to numpy.ndarray, shape (n, F_family)
        Each available family's features.
    Y : numpy.ndarray, shape (n, d)
        Normalized labels.
    folds : list of (train, test) index arrays
    grid : mapping
        ``{"C": ..., "nu": ...}`` given by the user (None: :data:`SEARCH_GRIDS`).
    n_trees, random_state : int
        The rankings' trees and seed.
    n_jobs : int, optional
        Threads of :meth:`choose_all` (joblib convention); the result does not depend on it.
    groups : numpy.ndarray, shape (n,), optional
        The probes' objects (default: every probe its own): the units of every standard
        error, of the ridge's paired comparison with the mean and of its penalty's
        leave-one-object-out.
    """

    def __init__(self, blocks: Mapping, Y: np.ndarray, folds: list, grid: Mapping,
                 n_trees: int, random_state: int, n_jobs=None, groups=None):
        self.blocks, self.Y, self.folds, self.grid = blocks, Y, folds, grid
        self.n_trees, self.random_state, self.n_jobs = n_trees, random_state, n_jobs
        self.groups = np.arange(len(Y)) if groups is None else np.asarray(groups)
        self._folds: dict = {}
        self._sq: dict = {}  # (kernel, property) -> out-of-fold squared errors, shape (n,)
        self._lock, self._locks = threading.Lock(), {}

    def _once(self, key: tuple, make):
        """``make()`` cached under ``key``; a thread that needs it too waits for it."""
        if key not in self._folds:
            with self._lock:
                lock = self._locks.setdefault(key, threading.Lock())
            with lock:
                if key not in self._folds:
                    self._folds[key] = make()
        return self._folds[key]

    def _scaled(self, families: tuple) -> list:
        """Per fold, the standardized training and validation features of ``families``."""
        def make():
            X = np.hstack([self.blocks[f] for f in families])
            out = []
            for train, test in self.folds:
                scaler = StandardScaler().fit(X[train])
                out.append((scaler.transform(X[train]), scaler.transform(X[test])))
            return out

        return self._once(("scaled", families), make)

    def _fold_data(self, families: tuple) -> list:
        """Per fold, the scaled features and their extra-trees order (the SVRs' ranking)."""
        def make():
            return [(Ztr, Zte, FeatureRanking(self.n_trees, self.random_state).fit(
                Ztr, self.Y[train]).order_)
                for (train, _), (Ztr, Zte) in zip(self.folds, self._scaled(families),
                                                  strict=True)]

        return self._once(("ranked", families), make)

    def score(self, families: tuple, kernel: str, p: int) -> Candidate:
        """Grouped CV of one candidate for property ``p``, ``k``, ``C``, ``nu`` by the folds.

        Written out rather than a ``GridSearchCV`` over :func:`ranked_pipeline`: every
        fold's scaling and ranking serve all ``(k, C, nu)``, properties and kernels, which
        a grid search redoes per point (or, with a pipeline memory, hashes its input at
        every point: most of its time at lab sizes). The scores are the same.
        """
        if kernel == RIDGE_KERNEL:  # reads every column: no ranking
            return self._score_ridge(families, p)
        data = self._fold_data(families)
        n_cols = data[0][0].shape[1]
        ks = sorted({min(k, n_cols) for k in SEARCH_N_FEATURES})
        g = _grid(kernel, self.grid)
        points = [(k, float(c), float(v)) for k in ks for c in g["C"] for v in g["nu"]]

        scores = np.empty((len(points), len(self.folds)))
        sq = np.full((len(points), len(self.Y)), np.nan)
        for j, ((train, test), (Ztr, Zte, order)) in enumerate(zip(self.folds, data,
                                                                   strict=True)):
            ytr, yte = self.Y[train, p], self.Y[test, p]
            for i, (k, c, v) in enumerate(points):
                cols = order[:k]
                svr = NuSVR(kernel=kernel, gamma="scale", C=c, nu=v).fit(Ztr[:, cols], ytr)
                sq[i, test] = (svr.predict(Zte[:, cols]) - yte) ** 2
                scores[i, j] = np.sqrt(np.mean(sq[i, test]))
        i = int(np.argmin(scores.mean(axis=1)))  # ties: the fewest features, smallest C, nu
        k, c, v = points[i]
        return Candidate(families, kernel, float(scores[i].mean()),
                         rmse_se(sq[i], self.groups),
                         {"n_features": int(k), "C": c, "nu": v}, n_cols)

    def _score_ridge(self, families: tuple, p: int) -> Candidate:
        """Grouped CV of the ridge on every column of ``families``; keeps its errors.

        Every fold's penalty is chosen on its training part (so the score is that of the
        whole procedure); the candidate's ``alpha`` is the one chosen on all the data.
        """
        data = self._scaled(families)
        n_cols = data[0][0].shape[1]
        y = self.Y[:, p]
        sq = np.full(len(y), np.nan)
        scores = []
        for (train, test), (Ztr, Zte) in zip(self.folds, data, strict=True):
            alpha = grouped_loo_alpha(winsorize(Ztr), y[train], self.groups[train])
            ridge = PropertyRidge(alpha=alpha).fit(Ztr, y[train])
            # unclipped, as the SVRs' scores
            sq[test] = (ridge.predict(Zte) - y[test]) ** 2
            scores.append(np.sqrt(sq[test].mean()))
        self._sq[(RIDGE_KERNEL, p)] = sq
        X = np.hstack([self.blocks[f] for f in families])
        alpha = grouped_loo_alpha(winsorize(StandardScaler().fit_transform(X)), y, self.groups)
        scores = np.array(scores)
        return Candidate(families, RIDGE_KERNEL, float(scores.mean()),
                         rmse_se(sq, self.groups),
                         {"n_features": int(n_cols), "C": None, "nu": None, "alpha": alpha},
                         n_cols)

    def null(self, p: int) -> Candidate:
        """The simplest model, the training folds' mean: what a feature must beat.

        Under the one-standard-error rule a property that no candidate predicts better
        than its mean by more than a standard error gets the mean (data without signal).
        """
        y = self.Y[:, p]
        sq = np.full(len(y), np.nan)
        for train, test in self.folds:
            sq[test] = (y[test] - y[train].mean()) ** 2
        self._sq[(NULL_KERNEL, p)] = sq
        scores = np.array([np.sqrt(sq[test].mean()) for _, test in self.folds])
        return Candidate((), NULL_KERNEL, float(scores.mean()), rmse_se(sq, self.groups),
                         {"n_features": 0, "C": 0.0, "nu": 0.0}, 0)

    def _forward(self, kernel: str, searched: tuple, p: int, scored: list) -> Candidate:
        """Forward selection of families for one kernel under the one-standard-error rule."""
        def score(fams):
            cand = self.score(fams, kernel, p)
            scored.append(cand)
            return cand

        singles = [score((f,)) for f in searched]
        best = min(singles, key=lambda c: c.cv_rmse)
        current = min((c for c in singles if c.cv_rmse <= best.cv_rmse + best.cv_se),
                      key=lambda c: (c.n_columns, FAMILIES.index(c.families[0])))
        while len(current.families) < len(searched):
            rest = [f for f in searched if f not in current.families]
            added = min((score(tuple(f for f in FAMILIES if f in (*current.families, g)))
                         for g in rest), key=lambda c: c.cv_rmse)
            if added.cv_rmse >= current.cv_rmse - current.cv_se:
                break
            current = added
        return current

    def choose(self, p: int, kernels: Sequence[str], families: Sequence[str],
               search_families: bool) -> tuple[Candidate, list]:
        """The chosen candidate of property ``p``, and every candidate scored.

        Parameters
        ----------
        p : int
        kernels : sequence of str
            Candidate kernels, simplest first (``"linear"`` before ``"rbf"``).
        families : sequence of str
            The families to search among (``search_families``) or the fixed combination.
        search_families : bool

        Returns
        -------
        chosen : Candidate
        scored : list of Candidate
        """
        scored: list[Candidate] = []
        fams = tuple(f for f in FAMILIES if f in families and f in self.blocks)
        per_kernel = []
        for kernel in kernels:
            if search_families and kernel != RIDGE_KERNEL:
                per_kernel.append(self._forward(kernel, fams, p, scored))
            else:  # the ridge reads every family: its penalty chooses
                per_kernel.append(self.score(fams, kernel, p))
                scored.append(per_kernel[-1])
        null = self.null(p)
        scored.append(null)
        best = min(per_kernel, key=lambda c: c.cv_rmse)
        order = (NULL_KERNEL, *kernels)
        chosen = min((c for c in (null, *per_kernel) if c.cv_rmse <= best.cv_rmse + best.cv_se),
                     key=lambda c: (c.params["n_features"], order.index(c.kernel)))
        if chosen is null and RIDGE_KERNEL in kernels:
            ridge = per_kernel[list(kernels).index(RIDGE_KERNEL)]
            # both measures must favour it: the folds' RMSE the rule reads, and the pooled
            # squared error the paired test reads
            if ridge.cv_rmse < null.cv_rmse and self.ridge_beats_mean(p):
                chosen = ridge
        return chosen, scored

    def paired_gain(self, p: int) -> tuple[float, float]:
        """The mean's out-of-fold MSE minus the ridge's, and its standard error.

        Objects, not probes, are the independent units: the standard error is the
        cluster-robust one of a mean (per-object sums of the differences).
        """
        d = self._sq[(NULL_KERNEL, p)] - self._sq[(RIDGE_KERNEL, p)]
        return float(d.mean()), clustered_se(d, self.groups)

    def ridge_beats_mean(self, p: int) -> bool:
        """Whether the ridge's paired gain over the mean exceeds one standard error."""
        gain, se = self.paired_gain(p)
        return gain > se

    def choose_all(self, kernels: Sequence[str], families: Sequence[str],
                   search_families: bool) -> list[tuple[Candidate, list]]:
        """:meth:`choose` for every property, in ``n_jobs`` threads; in property order.

        Threads, not processes: libsvm releases the GIL (its fits are most of a search's
        time, up to tens of ms each), the properties share the folds' rankings, and a
        process pool would pickle them for every call. scikit-learn's ``Parallel`` carries
        its configuration (the skipped checks) into the threads.
        """
        props = range(self.Y.shape[1])
        if self.n_jobs in (None, 1):
            return [self.choose(p, kernels, families, search_families) for p in props]
        return Parallel(n_jobs=self.n_jobs, prefer="threads")(
            delayed(self.choose)(p, kernels, families, search_families) for p in props)


def final_pipeline(cand: Candidate, cols: np.ndarray, output: int, n_trees: int,
                   random_state: int, memory=None) -> Pipeline:
    """The chosen candidate's model of property ``output``, reading columns ``cols``.

    It is fitted on the whole label matrix (the ranking reads every property), so the
    properties of one family set share their scaling and ranking: with a ``memory`` (a
    joblib ``Memory``) the pipelines of a fit compute each once.
    """
    if cand.kernel == NULL_KERNEL:
        return Pipeline([("mean", _Mean(output))])
    take = FunctionTransformer(np.take, kw_args={"indices": np.asarray(cols), "axis": 1})
    if cand.kernel == RIDGE_KERNEL:
        return Pipeline([("take", take), ("scale", StandardScaler()),
                         ("ridge", PropertyRidge(output, cand.params["alpha"]))], memory=memory)
    model = ranked_pipeline(cand.kernel, n_trees, random_state, output).set_params(
        first__k=cand.params["n_features"], svr__C=cand.params["C"],
        svr__nu=cand.params["nu"])
    return Pipeline([("take", take), *model.steps], memory=memory)
