"""Quality of single-probe perception on the full data set (the paper's Table II and Fig. 6).

Prints Table II (test NRMSE per action and feature set, the mean predictor) and, for each
action's best set, how often a single probe's estimate lies nearest to the label of the
right category, and how often alike categories (bread / soft bun, banana / peeled banana)
are taken for each other.

With ``--headroom`` it also prints, per action, what the same spectral features allow
beyond the linear model: a nonlinear regressor (extra trees) on all channels, and the
linear nu-SVR on the wrist force/torque channels (D1, D2) alone.

With ``--speed`` it prints only the fit time of the default perceiver (RBF) and of the
paper's linear configuration on the training split, measured in the same run, and the
median time of one ``observe``; with ``--json`` as one object, ``{"fit_s": {name:
seconds}, "observe_ms": {name: median}, "workers": ...}``.

    python benchmarks/bench_perception.py [--workers 2] [--headroom] [--speed [--json]]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.perception import SVRPerceiver
from beliefplan.perception.evaluate import format_table, nrmse, perception_table
from beliefplan.perception.features import recording_features
from beliefplan.recording import HapticRecording
from beliefplan.sim.food.catalog import category_names, label_matrix

ALIKE = (("bread", "soft_bun"), ("banana", "peeled_banana"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--headroom", action="store_true")
    parser.add_argument("--speed", action="store_true")
    parser.add_argument("--json", action="store_true", help="with --speed: one JSON object")
    args = parser.parse_args()
    t0 = time.perf_counter()
    ds = load_or_generate(DatasetConfig(), workers=args.workers, progress=False)
    train, test = ds.subset(ds.train), ds.subset(~ds.train)
    if args.speed:
        speed(train, test, args.workers, args.json)
        return
    table = perception_table(train.recordings, train.y, train.groups, test.recordings, test.y,
                             n_jobs=args.workers)
    print(format_table(table))
    names = category_names(include_unseen=False)
    labels = label_matrix(names)
    for action, best in table["best_set"].items():
        tr = train.subset([r.action == action for r in train.recordings])
        te = test.subset([r.action == action for r in test.recordings])
        kernel, _, feature_set = best.rpartition(" ")  # rows "C+D" (linear), "rbf C+D"
        model = SVRPerceiver(feature_sets=feature_set, kernel=kernel or "linear",
                             n_jobs=args.workers).fit(tr.recordings, tr.y, tr.groups)
        est = model.predict(te.recordings)
        nearest = np.array(names)[np.argmin(
            ((est[:, None, :] - labels[None]) ** 2).sum(-1), axis=1)]
        acc = np.mean(nearest == te.categories)
        line = f"{action:7s} {best:6s} nearest-label accuracy {acc:.2f}"
        for a, b in ALIKE:
            pair = np.isin(te.categories, (a, b))
            swapped = np.mean(nearest[pair] == np.where(te.categories[pair] == a, b, a))
            line += f"; {a}<->{b} swapped {swapped:.2f}"
        print(line)
        if args.headroom:
            print("        " + headroom(tr, te, args.workers))
    print(f"({time.perf_counter() - t0:.0f} s)")


def speed(train, test, workers: int, as_json: bool = False) -> None:
    """Fit seconds of the default and the linear perceiver; median observe in ms."""
    from beliefplan.experiment.models import LINEAR_SVR_SETTINGS

    fits, observes = {}, {}
    for name, kw in (("default (rbf)", {}), ("linear", LINEAR_SVR_SETTINGS)):
        t = time.perf_counter()
        model = SVRPerceiver(n_jobs=workers, **kw).fit(train.recordings, train.y, train.groups)
        fits[name] = time.perf_counter() - t
        times = []
        for rec in test.recordings[:100]:
            t = time.perf_counter()
            model.observe(rec)
            times.append(time.perf_counter() - t)
        observes[name] = 1e3 * float(np.median(times))
        if not as_json:
            print(f"{name:14s} fit {fits[name]:5.1f} s   observe {observes[name]:.2f} ms "
                  f"(median of {len(times)})")
    if as_json:
        print(json.dumps({"fit_s": fits, "observe_ms": observes, "workers": workers,
                          "train_probes": len(train)}))
        return
    print(f"fit ratio default / linear: {fits['default (rbf)'] / fits['linear']:.2f}")


def headroom(train, test, workers: int) -> str:
    """Test NRMSE of extra trees on all features and of the nu-SVR on D1+D2 only."""
    from sklearn.ensemble import ExtraTreesRegressor

    ftr = np.stack([recording_features(r) for r in train.recordings])
    fte = np.stack([recording_features(r) for r in test.recordings])
    trees = ExtraTreesRegressor(300, random_state=0, n_jobs=workers).fit(
        ftr.reshape(len(ftr), -1), train.y)
    ours = nrmse(test.y, np.clip(trees.predict(fte.reshape(len(fte), -1)), 0, 1))
    wrist = np.array([".D1." in c or ".D2." in c for c in train.recordings[0].channels])
    pick = [c for c, w in zip(train.recordings[0].channels, wrist, strict=True) if w]
    tr = [_only(r, pick) for r in train.recordings]
    te = [_only(r, pick) for r in test.recordings]
    model = SVRPerceiver(feature_sets="D", kernel="linear", n_jobs=workers).fit(
        tr, train.y, train.groups)
    lin = nrmse(test.y, model.predict(te))
    return f"headroom: extra trees on all channels {ours:.3f}; nu-SVR on D1+D2 only {lin:.3f}"


def _only(rec: HapticRecording, channels) -> HapticRecording:
    return HapticRecording(rec.select(channels), channels, rec.rate, rec.action, rec.params,
                           rec.meta)


if __name__ == "__main__":
    main()
