"""How well the nu-SVR perceiver reads a lab's own recordings (``perception --recordings``).

Per action and property, in the property's units: the RMSE of the perceiver's estimates,
the same for the predictor that always says the training mean, the features and kernel
the search chose, and how often the labels fall inside the observations' 50 % and 90 %
ellipsoids. The errors are measured on held-out recordings when a test set is given, else
by nested grouped cross-validation: every outer fold fits the whole perceiver (its own
search included) on the other folds' objects, so the choice never sees the probes it is
scored on.
"""

from __future__ import annotations

import numpy as np
from sklearn.model_selection import GroupKFold

from beliefplan.errors import InvalidInputError
from beliefplan.perception.svr import SVRPerceiver
from beliefplan.perception.uncertainty import coverage_shares, mahalanobis_sq
from beliefplan.validation import check_scalar

__all__ = ["OUTER_FOLDS", "format_lab_report", "lab_report"]

#: Outer folds of the nested cross-validation when no test set is given.
OUTER_FOLDS = 5
#: Features listed per action in the report (the search's ranking, first kept first).
_N_LISTED = 8


def _check_set(probes, what: str):
    for field in ("recordings", "y", "groups", "properties"):
        if not hasattr(probes, field):
            raise InvalidInputError(f"{what} must be a ProbeSet (beliefplan.io.load_recordings); "
                                    f"got {type(probes).__name__}")
    if len(probes.recordings) == 0:
        raise InvalidInputError(f"{what} holds no recordings")


def _observe(model: SVRPerceiver, recs) -> tuple[np.ndarray, np.ndarray]:
    obs = [model.observe(r) for r in recs]
    return np.stack([o.mean for o in obs]), np.stack([o.cov for o in obs])


def lab_report(train, test=None, outer_folds: int = OUTER_FOLDS, **svr_kwargs) -> dict:
    """Fit the perceiver to a lab's recordings and measure it.

    Parameters
    ----------
    train : ProbeSet
        :func:`beliefplan.io.load_recordings` of the lab's folder.
    test : ProbeSet, optional
        Held-out recordings (other objects) in the same property space; without it the
        figures come from nested grouped cross-validation over ``train``.
    outer_folds : int
        Outer folds of the nested cross-validation (>= 2, at most the objects).
    **svr_kwargs
        :class:`~beliefplan.perception.svr.SVRPerceiver` settings (``kernel``,
        ``feature_family``, ...); ``properties`` is the probe set's.

    Returns
    -------
    dict
        Plain Python types: ``{"evaluation": "held-out" | "nested-cv", "n_train", "n_test",
        "properties": {"names", "units"}, "selection_rule", "coverage": {"n", "0.5",
        "0.9"}, "actions": {action: {"n_test", "feature_set", "features": [...],
        "coverage": {...}, "properties": {name: {"rmse", "nrmse", "mean_rmse",
        "mean_nrmse", "feature_family", "kernel", "n_features", "C", "nu"}}}}}`` (a ridge's
        ``C`` and ``nu`` None, with its penalty ``"alpha"``). The
        configuration is the one fitted on all of ``train``; ``rmse`` in the property's
        units, ``nrmse`` divided by its range.
    """
    _check_set(train, "train")
    space = train.properties
    kw = {**svr_kwargs, "properties": space}
    if test is not None:
        _check_set(test, "test")
        if test.properties != space:
            raise InvalidInputError(f"test labels are in {test.properties!r}, training labels "
                                    f"in {space!r}; give both folders the same properties")
    n_groups = len(np.unique(train.groups))
    if test is None:
        check_scalar(outer_folds, "outer_folds", low=2)
        if outer_folds > n_groups:  # at most one fold per object
            raise InvalidInputError(f"outer_folds must be an integer in [2, {n_groups}] (the "
                                    f"objects); got {outer_folds!r}")
    final = SVRPerceiver(**kw).fit(train.recordings, train.y, train.groups)
    train_actions = np.array([r.action for r in train.recordings])
    if test is not None:
        recs, y_true = list(test.recordings), np.asarray(test.y, dtype=float)
        est, cov = _observe(final, recs)
        means = np.stack([train.y[train_actions == r.action].mean(axis=0) for r in recs])
        evaluation = "held-out"
    else:
        recs, y_true = list(train.recordings), np.asarray(train.y, dtype=float)
        est, cov = np.empty_like(y_true), np.empty((len(recs), space.dim, space.dim))
        means = np.empty_like(y_true)
        for fit_idx, test_idx in GroupKFold(n_splits=outer_folds).split(
                y_true, y_true, train.groups):
            model = SVRPerceiver(**kw).fit([recs[i] for i in fit_idx], y_true[fit_idx],
                                           train.groups[fit_idx])
            est[test_idx], cov[test_idx] = _observe(model, [recs[i] for i in test_idx])
            for i in test_idx:
                same = fit_idx[train_actions[fit_idx] == train_actions[i]]
                means[i] = y_true[same].mean(axis=0)
        evaluation = "nested-cv"
    actions = np.array([r.action for r in recs])
    d2 = mahalanobis_sq(y_true, est, cov)
    out = {}
    for action in sorted(set(actions.tolist())):
        m = actions == action
        err = np.sqrt(np.mean((est[m] - y_true[m]) ** 2, axis=0))
        base = np.sqrt(np.mean((means[m] - y_true[m]) ** 2, axis=0))
        props = {}
        for p, name in enumerate(space.names):
            chosen = dict(final.best_params_[action][p])
            props[name] = {"rmse": float(err[p]), "nrmse": float(err[p] / space.span[p]),
                           "mean_rmse": float(base[p]),
                           "mean_nrmse": float(base[p] / space.span[p]),
                           "feature_family": final.feature_family_[action][p],
                           "kernel": final.kernel_[action][p],
                           **{k: chosen[k] for k in ("n_features", "C", "nu", "alpha")
                              if k in chosen}}
        out[action] = {
            "n_test": int(m.sum()), "feature_set": final.feature_set_[action],
            "features": [f"{c}:{f}" for c, f in final.selected_features_[action][:_N_LISTED]],
            "coverage": {"n": int(m.sum()), **coverage_shares(d2[m], space.dim)},
            "properties": props,
        }
    return {
        "evaluation": evaluation, "n_train": len(train.recordings), "n_test": len(recs),
        "properties": {"names": list(space.names), "units": list(space.units)},
        "selection_rule": final.selection_rule_,
        "coverage": {"n": len(d2), **coverage_shares(d2, space.dim)},
        "actions": out,
    }


def format_lab_report(rep: dict) -> str:
    """The report as text: one line per action and property, then the features."""
    how = ("held-out recordings" if rep["evaluation"] == "held-out" else
           "nested grouped cross-validation")
    units = dict(zip(rep["properties"]["names"], rep["properties"]["units"], strict=True))
    lines = [f"{rep['n_train']} training recordings; errors on {rep['n_test']} by {how}",
             f"{'action':<12} {'property':<16} {'RMSE':>10} {'NRMSE':>7} {'mean RMSE':>10} "
             f"{'ratio':>6}  {'features':<22} kernel"]
    for action, a in rep["actions"].items():
        for name, p in a["properties"].items():
            ratio = p["rmse"] / p["mean_rmse"] if p["mean_rmse"] > 0 else float("nan")
            label = f"{name} ({units[name]})" if units[name] else name
            lines.append(f"{action:<12} {label:<16} {p['rmse']:>10.4g} {p['nrmse']:>7.3f} "
                         f"{p['mean_rmse']:>10.4g} {ratio:>6.2f}  "
                         f"{p['feature_family']:<22} {p['kernel']}")
    for action, a in rep["actions"].items():
        cov = a["coverage"]
        lines.append(f"{action}: set {a['feature_set']}; 50 / 90 % ellipsoids hold "
                     f"{cov['0.5']:.0%} / {cov['0.9']:.0%} of {cov['n']}; reads "
                     + ", ".join(a["features"]))
    lines.append(f"(choices by grouped CV on the training recordings, {rep['selection_rule']} "
                 "rule; mean RMSE: the training-mean predictor)")
    return "\n".join(lines)
