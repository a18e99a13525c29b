"""Perception quality: the normalized RMSE of Gemici & Saxena's Table II."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.features import FEATURE_SETS
from beliefplan.properties import as_property_array
from beliefplan.recording import HapticRecording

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


def perception_table(
    train_recs: Sequence[HapticRecording],
    y_train,
    groups_train,
    test_recs: Sequence[HapticRecording],
    y_test,
    feature_sets: Sequence[str] = FEATURE_SETS,
    **svr_kwargs,
) -> dict:
    """Table II: held-out NRMSE per action and feature set.

    For every feature set one :class:`~beliefplan.perception.svr.SVRPerceiver` is fitted on
    the training data (grouped cross-validation for its hyperparameters) and scored on the
    test data, per action.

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
        Rows of the table, names from :data:`~beliefplan.features.FEATURE_SETS`.
    **svr_kwargs
        Passed to :class:`~beliefplan.perception.svr.SVRPerceiver` (``nu_grid``, ``cv``, ...).

    Returns
    -------
    dict
        ``{"n_train": int, "n_test": int, "actions": {action: {set: nrmse}},
        "mean_predictor": {action: nrmse}, "best_set": {action: set}}``; plain Python types,
        so it serialises to JSON. ``mean_predictor`` always predicts the training mean of that
        action's labels. ``best_set`` is the set with the lowest test NRMSE, a report as in the
        paper's table; ``SVRPerceiver(feature_sets="best")`` chooses on training data instead.
    """
    from beliefplan.perception.svr import SVRPerceiver  # svr imports nrmse from here

    sets = tuple(feature_sets)
    if not sets:
        raise InvalidInputError("feature_sets is empty; give at least one feature set")
    for s in sets:
        if s not in FEATURE_SETS:
            raise UnknownNameError("feature set", s, FEATURE_SETS)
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
    for s in sets:
        model = SVRPerceiver(feature_sets=s, **svr_kwargs).fit(train, y_train, groups_train)
        pred = model.predict(test)  # raises UnknownNameError for an untrained action
        for a in actions:
            m = test_actions == a
            table[a][s] = nrmse(y_test[m], pred[m])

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
    }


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
    return "\n".join(
        [title, line(rows[0]), rule, *map(line, rows[1:-2]), rule, *map(line, rows[-2:])]
    )


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.3f}"
