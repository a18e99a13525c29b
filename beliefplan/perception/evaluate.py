"""Perception quality: Gemici & Saxena's Table II and the observations' coverage."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.perception.features import FEATURE_SETS
from beliefplan.perception.metrics import PROPERTY_RANGE, nrmse
from beliefplan.perception.svr import KERNELS, SVRPerceiver
from beliefplan.perception.uncertainty import LEVELS, coverage_shares, mahalanobis_sq
from beliefplan.properties import as_property_array
from beliefplan.recording import HapticRecording

__all__ = ["DEFAULT_ROW", "PROPERTY_RANGE", "category_naming", "format_table", "nrmse",
           "observation_coverage", "perception_table", "row_name", "sequence_coverage"]

#: The row of :func:`perception_table` that is the default perceiver's configuration.
DEFAULT_ROW = "rbf C+E+D"


def row_name(kernel: str, feature_set: str) -> str:
    """A Table II row: the set's name for the paper's linear kernel, else ``"rbf C+D"``."""
    return feature_set if kernel == "linear" else f"{kernel} {feature_set}"


def perception_table(
    train_recs: Sequence[HapticRecording],
    y_train,
    groups_train,
    test_recs: Sequence[HapticRecording],
    y_test,
    feature_sets: Sequence[str] = FEATURE_SETS,
    kernels: Sequence[str] = ("linear", "rbf"),
    **svr_kwargs,
) -> dict:
    """Table II: held-out NRMSE per action, kernel and feature set.

    For every kernel and feature set one :class:`~beliefplan.perception.svr.SVRPerceiver`
    is fitted on the training data (grouped cross-validation for everything it chooses)
    and scored on the test data, per action; the test data are touched only here.

    Parameters
    ----------
    train_recs : sequence of HapticRecording, length n_train
    y_train : array_like, shape (n_train, 6)
    groups_train : array_like, shape (n_train,)
        Object-instance ids of the training recordings.
    test_recs : sequence of HapticRecording, length n_test
        Should come from objects not in the training data; every action must be trained.
    y_test : array_like, shape (n_test, 6)
    feature_sets : sequence of str
        Sets from :data:`~beliefplan.perception.features.FEATURE_SETS`; one row per kernel and set.
    kernels : sequence of str
        ``"linear"`` (the paper's rows, named by the set) and/or ``"rbf"`` (rows named
        ``"rbf <set>"``).
    **svr_kwargs
        Passed to :class:`~beliefplan.perception.svr.SVRPerceiver` (``nu_grid``, ``cv``, ...).

    Returns
    -------
    dict
        Plain Python types, so it serialises to JSON: ``{"n_train": int, "n_test": int,
        "actions": {action: {row: nrmse}}, "mean_predictor": {action: nrmse}, "best_set":
        {action: row}, "coverage": {row: observation_coverage(...)}, "feature_usage":
        {action: ...}}``. ``mean_predictor`` always predicts the training mean of that
        action's labels. ``best_set`` is the row with the lowest test NRMSE, a report as in
        the paper's table (the perceiver itself chooses on training data only).
        ``coverage`` holds :func:`observation_coverage` of every row's perceiver;
        ``feature_usage`` is :meth:`~beliefplan.perception.svr.SVRPerceiver.feature_usage`
        of the :data:`DEFAULT_ROW` perceiver (of the last row when that row is absent).
    """
    sets = _names(feature_sets, "feature_sets", "feature set", FEATURE_SETS)
    kernels = _names(kernels, "kernels", "kernel", KERNELS)
    train, test = list(train_recs), list(test_recs)
    y_train = as_property_array(y_train, "y_train").reshape(-1, 6)
    y_test = as_property_array(y_test, "y_test").reshape(-1, 6)
    if len(test) != len(y_test):
        raise InvalidInputError(f"y_test has {len(y_test)} rows for {len(test)} test recordings")
    if not test:
        raise InvalidInputError("test_recs is empty; need at least one test recording")
    train_actions = np.array([r.action for r in train])
    test_actions = np.array([r.action for r in test])
    actions = sorted(set(test_actions.tolist()))

    table: dict[str, dict[str, float]] = {a: {} for a in actions}
    coverage, usage = {}, None
    has_default = DEFAULT_ROW in {row_name(k, s) for k in kernels for s in sets}
    for kernel in kernels:
        for s in sets:
            row = row_name(kernel, s)
            model = SVRPerceiver(feature_sets=s, kernel=kernel, **svr_kwargs).fit(
                train, y_train, groups_train)
            pred = model.predict(test)  # raises UnknownNameError for an untrained action
            for a in actions:
                m = test_actions == a
                table[a][row] = nrmse(y_test[m], pred[m])
            coverage[row] = observation_coverage(model, test, y_test)
            if row == DEFAULT_ROW or not has_default:
                usage = model.feature_usage()

    mean_predictor = {}
    for a in actions:
        m = test_actions == a
        mean = y_train[train_actions == a].mean(axis=0)
        mean_predictor[a] = nrmse(y_test[m], np.broadcast_to(mean, y_test[m].shape))
    best_set = {a: min(table[a], key=table[a].__getitem__) for a in actions}
    return {
        "n_train": len(train),
        "n_test": len(test),
        "actions": table,
        "mean_predictor": mean_predictor,
        "best_set": best_set,
        "coverage": coverage,
        "feature_usage": usage,
    }


def _names(given, what: str, kind: str, known: tuple) -> tuple:
    """``given`` as a non-empty tuple of known names, or a typed error naming the bad one."""
    names = tuple(given)
    if not names:
        raise InvalidInputError(f"{what} is empty; give at least one of {', '.join(known)}")
    for n in names:
        if n not in known:
            raise UnknownNameError(kind, n, known)
    return names


def observation_coverage(perceiver, recordings: Sequence[HapticRecording], y) -> dict:
    """How honest an observation's covariance is: labels inside its 50 % and 90 % ellipsoids.

    Parameters
    ----------
    perceiver : Perceiver
        Fitted; ``observe(recording)`` is called once per recording (no context).
    recordings : sequence of HapticRecording, length n
    y : array_like, shape (n, 6)
        The labels.

    Returns
    -------
    dict
        ``{"pooled": {"n", "0.5", "0.9"}, "actions": {action: {"n", "0.5", "0.9"}}}``: the
        share of labels whose squared Mahalanobis distance from the observation lies within
        the chi-square quantile with 6 degrees of freedom; calibrated means 0.5 and 0.9.
    """
    recs = list(recordings)
    y = as_property_array(y, "y").reshape(-1, 6)
    if len(recs) != len(y) or not recs:
        raise InvalidInputError(f"need one label row per recording; got {len(y)} rows for "
                                f"{len(recs)} recordings")
    obs = [perceiver.observe(r) for r in recs]
    d2 = mahalanobis_sq(y, np.stack([o.mean for o in obs]), np.stack([o.cov for o in obs]))
    actions = np.array([r.action for r in recs])
    per = {a: {"n": int(np.sum(actions == a)), **coverage_shares(d2[actions == a], 6)}
           for a in sorted(set(actions.tolist()))}
    return {"pooled": {"n": len(d2), **coverage_shares(d2, 6)}, "actions": per}


def category_naming(estimates, categories, prototypes, names, actions=None) -> dict:
    """How often one probe's nearest prototype names the object's category.

    SVR-NN's decision rule (nearest prototype in property space, Euclidean), scored on
    single probes: the measure of how much one probe settles and so of how much a belief
    over several probes can add.

    Parameters
    ----------
    estimates : array_like, shape (n, d)
        One estimate per probe.
    categories : sequence of str, length n
        Each probe's object category.
    prototypes : array_like, shape (K, d)
        The categories' label vectors.
    names : sequence of str, length K
        Their names.
    actions : sequence of str, length n, optional
        Each probe's action, for a per-action share.

    Returns
    -------
    dict
        ``{"n", "rate", "actions": {action: {"n", "rate"}}}`` (``actions`` empty without
        ``actions``).
    """
    est = np.atleast_2d(np.asarray(estimates, dtype=float))
    proto = np.atleast_2d(np.asarray(prototypes, dtype=float))
    names, cats = list(names), np.asarray(list(categories))
    if len(cats) != len(est) or not len(est):
        raise InvalidInputError(f"need one category per estimate; got {len(cats)} for "
                                f"{len(est)} estimates")
    if len(names) != len(proto):
        raise InvalidInputError(f"need one name per prototype; got {len(names)} for "
                                f"{len(proto)} prototypes")
    d2 = ((est[:, None, :] - proto[None, :, :]) ** 2).sum(-1)
    hit = np.asarray(names)[d2.argmin(axis=1)] == cats
    per = {}
    if actions is not None:
        acts = np.asarray(list(actions))
        per = {a: {"n": int(np.sum(acts == a)), "rate": float(hit[acts == a].mean())}
               for a in sorted(set(acts.tolist()))}
    return {"n": int(len(hit)), "rate": float(hit.mean()), "actions": per}


def sequence_coverage(perceiver, recordings: Sequence[HapticRecording], y, index,
                      mask) -> list[dict]:
    """Ellipsoid coverage of a sequential perceiver's observations, probe by probe.

    Parameters
    ----------
    perceiver : Perceiver
        Fitted and ``sequential``: ``observe(recording, context=previous)``.
    recordings : sequence of HapticRecording
    y : array_like, shape (n, 6)
        Labels of ``recordings``.
    index : numpy.ndarray of int, shape (B, L)
        Per row, one object's probes in the order they are observed.
    mask : numpy.ndarray of bool, shape (B, L)
        Which entries of ``index`` are probes.

    Returns
    -------
    list of dict, length L
        After probe k: ``{"probe": k, "n", "0.5", "0.9"}`` (shares of the labels inside the
        observation's chi-square ellipsoids), ``None`` shares where no row reaches k.
    """
    recs = list(recordings)
    y = as_property_array(y, "y").reshape(-1, 6)
    index, mask = np.asarray(index), np.asarray(mask, dtype=bool)
    d2 = np.full(index.shape, np.nan)
    for b in range(len(index)):
        ctx = None
        for k in np.flatnonzero(mask[b]):
            i = int(index[b, k])
            ctx = perceiver.observe(recs[i], context=ctx)
            d2[b, k] = mahalanobis_sq(y[i][None], ctx.mean[None], ctx.cov[None])[0]
    out = []
    for k in range(index.shape[1]):
        vals = d2[mask[:, k], k]
        shares = (coverage_shares(vals, 6) if vals.size
                  else {str(lv): None for lv in LEVELS})
        out.append({"probe": k + 1, "n": int(vals.size), **shares})
    return out


def format_table(result: dict) -> str:
    """Render :func:`perception_table`'s result as a text Table II.

    Parameters
    ----------
    result : dict
        As returned by :func:`perception_table`.

    Returns
    -------
    str
        Rows: the feature sets, ``mean predictor`` and ``best set``; columns: the actions;
        NRMSE with 3 decimals.
    """
    actions = list(result["actions"])
    sets = list(dict.fromkeys(s for a in actions for s in result["actions"][a]))
    rows = [["feature set", *actions]]
    for s in sets:
        rows.append([s, *(_fmt(result["actions"][a].get(s)) for a in actions)])
    rows.append(["mean predictor", *(_fmt(result["mean_predictor"][a]) for a in actions)])
    rows.append(["best set", *(result["best_set"][a] for a in actions)])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]

    def line(r):
        return "  ".join(
            [r[0].ljust(widths[0]), *(c.rjust(w) for c, w in zip(r[1:], widths[1:], strict=True))]
        ).rstrip()

    title = (
        f"Normalized RMSE on held-out objects "
        f"(n_train={result['n_train']}, n_test={result['n_test']})"
    )
    rule = "-" * len(line(rows[0]))
    out = [title, line(rows[0]), rule, *map(line, rows[1:-2]), rule, *map(line, rows[-2:])]
    if result.get("coverage"):
        out += ["", "Test labels inside the observation's 50 % / 90 % ellipsoids (pooled; "
                    "per action):"]
        width = max(map(len, result["coverage"]))
        for row, cov in result["coverage"].items():
            per = ", ".join(f"{a} {c['0.5']:.2f}/{c['0.9']:.2f}"
                            for a, c in cov["actions"].items())
            out.append(f"  {row.ljust(width)}  {cov['pooled']['0.5']:.2f} / "
                       f"{cov['pooled']['0.9']:.2f}  ({per})")
    if result.get("feature_usage"):
        out += ["", "Features the default model reads, share per input (both arms):"]
        for a, u in result["feature_usage"].items():
            shares = ", ".join(f"{k} {v:.2f}" for k, v in u["inputs"].items())
            out.append(f"  {a} ({u['n_features']} features): {shares}")
    return "\n".join(out)


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.3f}"
