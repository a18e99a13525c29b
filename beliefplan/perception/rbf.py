"""The RBF configuration of the nu-SVR perceiver: its pipeline, its folds, its fast predict.

``rbf_pipeline`` standardizes, keeps the k features an extra-trees ranking puts first and
fits an RBF nu-SVR per property; ``freeze_selection`` and ``rbf_terms`` turn the fitted
pipeline into plain arrays, which ``rbf_predict`` evaluates without scikit-learn's per-call
input checks.
"""

from __future__ import annotations

import numpy as np
from sklearn.ensemble import ExtraTreesRegressor
from sklearn.feature_selection import SelectFromModel
from sklearn.model_selection import GroupKFold, StratifiedGroupKFold
from sklearn.multioutput import MultiOutputRegressor
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.svm import NuSVR

#: Share of the features each extra-trees split considers: the ranking needs no more, and
#: it keeps the 100-tree ranking under a second per fold.
_TREE_MAX_FEATURES = 0.3


class _RankingTrees(ExtraTreesRegressor):
    """Extra trees that take a one-property space's ``(n, 1)`` labels as they come.

    The SVR step needs 2-D labels, and plain extra trees warn on a column vector (the
    same fit: they reshape a 1-D ``y`` to ``(n, 1)`` themselves).
    """

    def fit(self, X, y, sample_weight=None):
        y = np.asarray(y)
        return super().fit(X, y[:, 0] if y.ndim == 2 and y.shape[1] == 1 else y,
                           sample_weight=sample_weight)


def freeze_selection(pipe: Pipeline) -> tuple[Pipeline, np.ndarray]:
    """The fitted RBF pipeline with its selector replaced by the chosen columns.

    ``SelectFromModel.transform`` recomputes the trees' importances on every call (35 ms
    per observation); a column take costs nothing, and the trees need not be stored.
    """
    keep = pipe.named_steps["select"].get_support()
    cols = np.flatnonzero(keep)
    take = FunctionTransformer(np.take, kw_args={"indices": cols, "axis": 1})
    frozen = Pipeline([("scale", pipe.named_steps["scale"]), ("select", take.fit(None)),
                       ("svr", pipe.named_steps["svr"])])
    return frozen, keep


def rbf_terms(pipe: Pipeline, X: np.ndarray) -> dict:
    """The fitted RBF pipeline's arithmetic as plain arrays, for :func:`_rbf_predict`.

    scikit-learn validates its input at every step and property (about 1 ms per NuSVR
    call on one row); an observation needs only ``sum_i a_i exp(-gamma |x - s_i|^2) + b``.
    ``gamma`` is what ``gamma="scale"`` computed from the training data ``X``.
    """
    scaler, svr = pipe.named_steps["scale"], pipe.named_steps["svr"]
    cols = pipe.named_steps["select"].kw_args["indices"]
    Z = scaler.transform(X)[:, cols]
    var = float(Z.var())
    return {"mean": scaler.mean_[cols], "scale": scaler.scale_[cols], "cols": cols,
            "gamma": 1.0 / (Z.shape[1] * var) if var > 0 else 1.0,  # as NuSVR's "scale"
            "sv": [e.support_vectors_ for e in svr.estimators_],
            "coef": [e.dual_coef_.ravel() for e in svr.estimators_],
            "intercept": np.array([float(e.intercept_[0]) for e in svr.estimators_])}


def rbf_predict(terms: dict, X: np.ndarray) -> np.ndarray:
    """What the pipeline's ``predict`` returns, shape (n, 6), without its validation."""
    Z = (X[:, terms["cols"]] - terms["mean"]) / terms["scale"]
    out = np.empty((len(Z), len(terms["sv"])))
    for p, (sv, coef) in enumerate(zip(terms["sv"], terms["coef"], strict=True)):
        d2 = (Z**2).sum(1)[:, None] - 2.0 * Z @ sv.T + (sv**2).sum(1)[None, :]
        out[:, p] = np.exp(-terms["gamma"] * np.maximum(d2, 0.0)) @ coef
    return out + terms["intercept"]


def grouped_folds(n_splits: int, y: np.ndarray, groups: np.ndarray) -> list:
    """Grouped folds, stratified by label where the labels are categories.

    The test split holds out a share of every category's instances; folds that do the same
    give out-of-fold errors like the test's (plain ``GroupKFold`` leaves some categories
    thin in some folds). Continuous labels, or a label on fewer groups than folds, get
    plain ``GroupKFold``.
    """
    _, label = np.unique(y, axis=0, return_inverse=True)
    label = label.reshape(-1)
    per_label = [len(np.unique(groups[label == j])) for j in range(label.max() + 1)]
    X = np.zeros((len(y), 1))
    if min(per_label) >= n_splits:
        return list(StratifiedGroupKFold(n_splits=n_splits).split(X, label, groups))
    return list(GroupKFold(n_splits=n_splits).split(X, y, groups))


def rbf_pipeline(n_trees: int, random_state: int, memory=None) -> Pipeline:
    """Standardize, keep the ``k`` features extra trees rank highest, RBF nu-SVR per property.

    The trees are fitted on all six properties at once, so one ranking serves every
    property; ``gamma="scale"`` is ``1 / k`` on the standardized features.
    """
    trees = _RankingTrees(n_estimators=n_trees, max_features=_TREE_MAX_FEATURES,
                                random_state=random_state)
    return Pipeline([
        ("scale", StandardScaler()),
        ("select", SelectFromModel(trees, threshold=-np.inf, max_features=1)),
        ("svr", MultiOutputRegressor(NuSVR(kernel="rbf", gamma="scale"))),
    ], memory=memory)
