"""How :class:`~beliefplan.perception.svr.SVRPerceiver` chooses and fits one action's models.

Table II's grouped grid searches over the feature sets (spectra; linear or RBF), and the
search over feature families and kernels per property (:mod:`beliefplan.perception.search`).
The estimator inherits :class:`SVRFits` and runs them per action in ``fit``; apart from it,
so that svr.py holds the estimator itself.
"""

from __future__ import annotations

import tempfile
from collections.abc import Sequence

import numpy as np
from joblib import Memory, parallel_config
from sklearn.base import clone
from sklearn.model_selection import (
    GridSearchCV,
    cross_val_predict,
)
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import NuSVR

from beliefplan.errors import InvalidInputError
from beliefplan.perception.families import (
    FAMILIES,
    MAX_CROSS_CHANNELS,
    family_features,
    family_name,
    family_names,
)
from beliefplan.perception.features import (
    FEATURE_NAMES,
    channel_mask,
    recording_features,
)
from beliefplan.perception.metrics import nrmse
from beliefplan.perception.rbf import (
    freeze_selection,
    grouped_folds,
    rbf_pipeline,
)
from beliefplan.perception.search import Search, final_pipeline


def _check_any(scores: dict, action: str, channels: Sequence[str]) -> None:
    if not scores:
        raise InvalidInputError(
            f"no feature set selects a channel of action {action!r} (its channels: "
            f"{', '.join(channels[:4])}...); give feature_sets='all' or patterns")


def _pipeline() -> Pipeline:
    return Pipeline([("scale", StandardScaler()), ("svr", NuSVR(kernel="linear"))])


class SVRFits:
    """The per-action fits of :class:`~beliefplan.perception.svr.SVRPerceiver`, which
    inherits them; they read its parameters and ``_fit_jobs``, the jobs ``fit`` gives the
    action at hand."""

    def _search_linear(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray):
        """Grouped grid search per property; returns (params per property, CV NRMSE)."""
        folds = grouped_folds(self.cv, y, groups)
        grid = {"svr__nu": [float(v) for v in self._grid("nu", "linear")],
                "svr__C": [float(v) for v in self._grid("C", "linear")]}
        single = len(grid["svr__nu"]) * len(grid["svr__C"]) == 1
        params, oof = [], np.empty_like(y)
        for p in range(y.shape[1]):
            if single:  # nothing to choose: skip the search
                best = {k: v[0] for k, v in grid.items()}
            else:
                search = GridSearchCV(
                    _pipeline(),
                    grid,
                    scoring="neg_root_mean_squared_error",
                    cv=folds,
                    n_jobs=self._fit_jobs,
                    refit=False,
                )
                best = search.fit(X, y[:, p], groups=groups).best_params_
            est = clone(_pipeline()).set_params(**best)
            oof[:, p] = cross_val_predict(
                est, X, y[:, p], groups=groups, cv=folds, n_jobs=self._fit_jobs
            )
            params.append(dict(best))
        return params, nrmse(y, np.clip(oof, 0.0, 1.0))

    def _search_rbf(self, X: np.ndarray, y: np.ndarray, groups: np.ndarray):
        """Grouped grid search over (k, C, nu), shared by the properties."""
        ks = sorted({min(int(k), X.shape[1]) for k in self.n_features_grid})
        grid = {"select__max_features": ks,
                "svr__estimator__C": [float(v) for v in self._grid("C", "rbf")],
                "svr__estimator__nu": [float(v) for v in self._grid("nu", "rbf")]}
        # the pipeline's memory keeps each fold's ranking across the C and nu candidates
        with tempfile.TemporaryDirectory(prefix="beliefplan-svr-") as tmp:
            pipe = rbf_pipeline(self.n_trees, self.random_state, Memory(tmp, verbose=0))
            search = GridSearchCV(pipe, grid, scoring="neg_root_mean_squared_error",
                                  cv=grouped_folds(self.cv, y, groups), n_jobs=self._fit_jobs,
                                  refit=False).fit(X, y, groups=groups)
        best = search.best_params_
        params = {"n_features": int(best["select__max_features"]),
                  "C": float(best["svr__estimator__C"]), "nu": float(best["svr__estimator__nu"])}
        return params, float(-search.best_score_)

    def _final_rbf(self, params: dict) -> Pipeline:
        return rbf_pipeline(self.n_trees, self.random_state).set_params(
            select__max_features=params["n_features"], svr__estimator__C=params["C"],
            svr__estimator__nu=params["nu"])

    def _fit_table_ii(self, action, recs, ya, ga, all_channels, candidates, fixed, kernel,
                      oof_folds):
        """Table II's models of one action: spectra, a set chosen by grouped CV."""
        d = ya.shape[1]
        # Spectra once per recording; every feature set slices this cache.
        feats = np.stack([recording_features(r, all_channels) for r in recs])
        scores, results = {}, {}
        for cand in candidates:
            name, mask = channel_mask(all_channels, cand)
            if not mask.any():
                if fixed:
                    raise InvalidInputError(
                        f"feature set {name!r} selects none of the channels of "
                        f"action {action!r}"
                    )
                continue
            X = feats[:, mask].reshape(len(recs), -1)
            search = self._search_rbf if kernel == "rbf" else self._search_linear
            prm, scores[name] = search(X, ya, ga)
            results[name] = (mask, X, prm)
        _check_any(scores, action, all_channels)
        best = min(scores, key=scores.__getitem__)  # ties: first in FEATURE_SETS order
        mask, X, prm = results[best]
        set_channels = tuple(c for c, m in zip(all_channels, mask, strict=True) if m)
        names = [(c, f) for c in set_channels for f in FEATURE_NAMES]
        if kernel == "rbf":
            final = self._final_rbf(prm)
            oof = cross_val_predict(final, X, ya, groups=ga, cv=oof_folds, n_jobs=self._fit_jobs)
            model, keep = freeze_selection(final.fit(X, ya))
            selected = tuple(n for n, k in zip(names, keep, strict=True) if k)
            params = tuple(dict(prm) for _ in range(d))
        else:
            ests = [clone(_pipeline()).set_params(**prm[p]) for p in range(d)]
            oof = np.column_stack([
                cross_val_predict(e, X, ya[:, p], groups=ga, cv=oof_folds, n_jobs=self._fit_jobs)
                for p, e in enumerate(ests)])
            model = tuple(e.fit(X, ya[:, p]) for p, e in enumerate(ests))
            selected, params = tuple(names), tuple(prm)
        return (best, set_channels, ("spectra",), X, oof, model, params, selected, scores,
                tuple([] for _ in range(d)))

    def _fit_searched(self, action, recs, ya, ga, all_channels, candidates, fixed, kernels,
                      fams, search, oof_folds):
        """One action's models chosen per property among families and kernels."""
        folds = grouped_folds(self.cv, ya, ga)
        grid = {"C": self.C_grid, "nu": self.nu_grid}
        scores, results = {}, {}
        for cand in candidates:
            name, mask = channel_mask(all_channels, cand)
            set_channels = tuple(c for c, m in zip(all_channels, mask, strict=True) if m)
            if not set_channels:
                if fixed:
                    raise InvalidInputError(
                        f"feature set {name!r} selects none of the channels of "
                        f"action {action!r}")
                continue
            # a fixed combination is computed as asked: its own errors name what is wrong
            usable = tuple(f for f in fams if not search or f != "cross"
                           or len(set_channels) <= MAX_CROSS_CHANNELS)
            if not usable:
                continue
            blocks = {f: np.stack([family_features(r, set_channels, f) for r in recs])
                      for f in usable}
            # a pair family of one channel has no column
            blocks = {f: b for f, b in blocks.items() if b.shape[1] > 0}
            if not blocks:
                if fixed or not search:
                    raise InvalidInputError(
                        f"feature family {family_name(usable)!r} has no feature on the "
                        f"{len(set_channels)} channel(s) of set {name!r} of action {action!r}"
                        " (a pair family needs two channels)")
                continue
            usable = tuple(blocks)
            searcher = Search(blocks, ya, folds, grid, self.n_trees, self.random_state,
                              self._fit_jobs, ga)
            chosen, lists = [], []
            for c, scored in searcher.choose_all(kernels, usable, search):
                chosen.append(c)
                lists.append([k.to_dict() for k in scored])
            scores[name] = float(np.sqrt(np.mean([c.cv_rmse**2 for c in chosen])))
            results[name] = (set_channels, blocks, chosen, lists)
        _check_any(scores, action, all_channels)
        best = min(scores, key=scores.__getitem__)
        set_channels, blocks, chosen, lists = results[best]
        # the features are computed even where every property got the mean: the
        # distribution check reads them
        read = (tuple(f for f in FAMILIES if any(f in c.families for c in chosen))
                or tuple(blocks)[:1])
        X = np.hstack([blocks[f] for f in read])
        names = [n for f in read for n in family_names(set_channels, f)]
        offsets = np.cumsum([0, *(blocks[f].shape[1] for f in read)])
        start = {f: int(offsets[i]) for i, f in enumerate(read)}
        models, oof, params, selected = [], np.empty_like(ya), [], []
        # the out-of-fold fits in threads, as the search: at a lab's size a process pool's
        # start and pickling cost more than the folds' fits
        with (tempfile.TemporaryDirectory(prefix="beliefplan-search-") as tmp,
              parallel_config(backend="threading")):
            memory = Memory(tmp, verbose=0)
            for p, c in enumerate(chosen):
                cols = np.concatenate([np.arange(start[f], start[f] + blocks[f].shape[1])
                                       for f in c.families] or [np.zeros(0, dtype=int)])
                pipe = final_pipeline(c, cols, p, self.n_trees, self.random_state, memory)
                oof[:, p] = cross_val_predict(pipe, X, ya, groups=ga, cv=oof_folds,
                                              n_jobs=self._fit_jobs)
                # the fitted model keeps no reference to the cache, which goes with tmp
                models.append(pipe.fit(X, ya).set_params(memory=None))
                if "rank" in pipe.named_steps:
                    order = pipe.named_steps["rank"].order_[: c.params["n_features"]]
                    selected += [names[i] for i in cols[order]]
                elif "ridge" in pipe.named_steps:  # the ridge reads every column
                    selected += [names[i] for i in cols]
                params.append({"feature_family": family_name(c.families) or "none",
                               "kernel": c.kernel, **c.params})
        selected = tuple(dict.fromkeys(selected))
        return (best, set_channels, read, X, oof, tuple(models), tuple(params), selected,
                scores, tuple(lists))
