"""Perception that transfers: the default nu-SVR on labs that are not the kitchen.

Synthetic labs (:mod:`beliefplan.data.labs`: a squeeze whose stiffness is the force-position
slope, a rupture whose label is the peak force, a tap whose label is a resonance, an IMU
whose label is the share of rotation in a hand's motion), each against its physical
one-feature model; for each lab and seed pair the default ``SVRPerceiver`` is fitted on one
lab draw (``--train`` objects, seed ``2 s``) and scored on another (``--test`` objects, seed
``2 s + 1``), beside the training-mean predictor, the physical model and the kitchen's
configuration (Table I spectra, RBF). Targets: the default's RMSE at most half the mean
predictor's and within 20 % of the physical model's, on every lab (means over the seeds).

``--real`` adds the regression data sets bundled with aeon (CardanoSentiment, Covid3Month;
``pip install aeon``, which needs NumPy < 2.4) on their own train/test splits, against the
training mean and a tuned linear baseline on the same features (ridge on the standardized
features of every family, its penalty chosen by leave-one-out), with the two-sided Wilcoxon
signed-rank p of the paired squared errors (``paired_p``: whether one is closer on most
series) and, on the RMSE itself, the paired t-test p of the squared errors
(``paired_t_p``) and a paired bootstrap 95 % interval of the RMSE ratio (``ratio_ci95``,
10,000 resamples of the test series, seed 0).

    python benchmarks/bench_transfer.py [--labs squeeze,rupture,tap,imu] [--seeds 0,1,2]
        [--train 48] [--test 40] [--real] [--kitchen spectra,time,frequency] [--json]

``--kitchen`` adds the kitchen's before and after: Table II's held-out NRMSE per action on
the development seed 0, of the default (spectra, RBF) and of a search among the families.

``--speed`` prints only the fit time of the default on a lab's 60 probes (target: under
20 s on 2 cores): the IMU taps of the foreign-robot scenario test (six channels, the
paper's six properties, four classes of 15 objects, ``tests/foreign_data.py``), with
``n_jobs`` 1 and 2 in turn in the same run (``--rounds``, default 3: medians and the ratio's
median, and whether the two fits agree bit for bit), and each synthetic lab's 60-probe draw
with ``n_jobs=2``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from beliefplan.data.labs import LABS, make_lab, physical_rmse
from beliefplan.perception.families import FAMILIES, MAX_CROSS_CHANNELS, features_of
from beliefplan.perception.svr import SVRPerceiver
from beliefplan.perception.uncertainty import coverage_shares, mahalanobis_sq
from beliefplan.properties import PropertySpace
from beliefplan.recording import HapticRecording

#: The kitchen's configuration, for contrast.
KITCHEN = {"kernel": "rbf", "feature_family": "spectra"}


def _rmse(a, b) -> float:
    return float(np.sqrt(np.mean((np.asarray(a) - np.asarray(b)) ** 2)))


def _score(model, recs, y) -> dict:
    obs = [model.observe(r) for r in recs]
    est = np.stack([o.mean for o in obs])
    d2 = mahalanobis_sq(y, est, np.stack([o.cov for o in obs]))
    return {"rmse": _rmse(est, y), "coverage": coverage_shares(d2, y.shape[1])}


def _choice(model) -> dict:
    action = model.actions_[0]
    return {"feature_family": model.feature_family_[action][0],
            "kernel": model.kernel_[action][0], **{
                k: model.best_params_[action][0].get(k) for k in ("n_features", "C")}}


def run_lab(lab: str, seed: int, n_train: int, n_test: int) -> dict:
    """One lab draw: the default, the kitchen's configuration and the references."""
    train = make_lab(lab, n_train, seed=2 * seed)
    test = make_lab(lab, n_test, seed=2 * seed + 1)
    t0 = time.perf_counter()
    default = SVRPerceiver(properties=train.properties).fit(train.recordings, train.y,
                                                            train.groups)
    fit_s = time.perf_counter() - t0
    kitchen = SVRPerceiver(properties=train.properties, **KITCHEN).fit(
        train.recordings, train.y, train.groups)
    got = _score(default, test.recordings, test.y)
    mean = _rmse(np.broadcast_to(train.y.mean(axis=0), test.y.shape), test.y)
    phys = physical_rmse(train, test)
    return {"lab": lab, "seed": seed, "n_train": len(train), "n_test": len(test),
            "default_rmse": got["rmse"], "mean_rmse": mean, "physical_rmse": phys,
            "kitchen_config_rmse": _score(kitchen, test.recordings, test.y)["rmse"],
            "ratio_to_mean": got["rmse"] / mean, "ratio_to_physical": got["rmse"] / phys,
            "coverage": got["coverage"], "choice": _choice(default), "fit_s": fit_s,
            "unit": train.properties.units[0]}


def _real_sets() -> dict:
    """aeon's bundled regression series as recordings (rate 1 per sample)."""
    try:
        from aeon.datasets import load_cardano_sentiment, load_covid_3month
    except ImportError as exc:
        raise SystemExit(f"--real needs aeon (pip install aeon): {exc}") from None
    out = {}
    for name, load in (("CardanoSentiment", load_cardano_sentiment),
                       ("Covid3Month", load_covid_3month)):
        parts = {split: load(split=split) for split in ("train", "test")}
        # the bounds (and so the clipping of estimates) from the training labels only
        seen = parts["train"][1].astype(float)
        span = float(seen.max() - seen.min())
        space = PropertySpace(["target"], low=float(seen.min()) - 0.05 * span,
                              high=float(seen.max()) + 0.05 * span)
        sets = {}
        for split, (X, y) in parts.items():
            channels = tuple(f"series.value.c{c}" for c in range(X.shape[1]))
            recs = [HapticRecording(np.ascontiguousarray(x.T), channels, 1.0, "series")
                    for x in X]
            sets[split] = (recs, y.astype(float).reshape(-1, 1))
        out[name] = (space, sets)
    return out


def run_real() -> list[dict]:
    """The default against the training mean and a tuned ridge on the same features."""
    from sklearn.linear_model import RidgeCV
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    rows = []
    for name, (space, sets) in _real_sets().items():
        (tr, ytr), (te, yte) = sets["train"], sets["test"]
        t0 = time.perf_counter()
        model = SVRPerceiver(properties=space).fit(tr, ytr)
        fit_s = time.perf_counter() - t0
        got = _score(model, te, yte)
        channels = tr[0].channels
        fams = [f for f in FAMILIES if f != "cross" or 1 < len(channels) <= MAX_CROSS_CHANNELS]
        feats = [np.stack([features_of(r, channels, fams) for r in recs]) for recs in (tr, te)]
        ridge = make_pipeline(StandardScaler(), RidgeCV(alphas=np.logspace(-3, 4, 30)))
        ridge_est = np.clip(ridge.fit(feats[0], ytr[:, 0]).predict(feats[1]), space.low[0],
                            space.high[0])
        ridge_rmse = _rmse(ridge_est, yte[:, 0])
        mean = _rmse(np.broadcast_to(ytr.mean(), yte.shape), yte)
        est = model.predict(te)[:, 0]
        sq = {"default": (est - yte[:, 0]) ** 2, "ridge": (ridge_est - yte[:, 0]) ** 2,
              "mean": (ytr.mean() - yte[:, 0]) ** 2}
        rows.append({"data": name, "n_train": len(tr), "n_test": len(te),
                     "channels": len(channels), "length": tr[0].n_samples,
                     "default_rmse": got["rmse"], "mean_rmse": mean, "ridge_rmse": ridge_rmse,
                     "ratio_to_mean": got["rmse"] / mean,
                     "ratio_to_ridge": got["rmse"] / ridge_rmse,
                     "paired_p": {b: _paired_p(sq["default"], sq[b]) for b in ("ridge", "mean")},
                     "paired_t_p": {b: _paired_t_p(sq["default"], sq[b])
                                    for b in ("ridge", "mean")},
                     "ratio_ci95": {b: _ratio_ci(sq["default"], sq[b]) for b in ("ridge", "mean")},
                     "coverage": got["coverage"], "choice": _choice(model), "fit_s": fit_s})
    return rows


def _paired_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of two methods' squared errors on the same series."""
    from scipy.stats import wilcoxon

    if np.all(a == b):
        return 1.0
    return float(wilcoxon(a, b).pvalue)


def _paired_t_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided paired t-test p of two methods' squared errors: on their mean, the MSE."""
    from scipy.stats import ttest_rel

    d = a - b
    if np.all(d == 0):
        return 1.0
    if np.all(d == d[0]):  # one method better by the same amount everywhere
        return 0.0
    return float(ttest_rel(a, b).pvalue)


def _ratio_ci(a: np.ndarray, b: np.ndarray, n: int = 10_000) -> list[float]:
    """Paired bootstrap 95 % interval of RMSE(a) / RMSE(b) over the series."""
    rng = np.random.default_rng(0)
    idx = rng.integers(0, len(a), (n, len(a)))
    ratio = np.sqrt(a[idx].mean(axis=1) / np.maximum(b[idx].mean(axis=1), 1e-300))
    return [float(q) for q in np.percentile(ratio, [2.5, 97.5])]


def run_kitchen(families: tuple[str, ...], seed: int = 0) -> dict:
    """The kitchen before and after: Table II's default row against a family search.

    On the data set of ``seed`` (the development seed 0), held-out NRMSE per action of the
    default (Table I spectra, RBF: what ``"auto"`` resolves to on the kitchen's recordings)
    and of the same perceiver searching ``families`` by grouped CV on the training split.
    """
    import os

    from beliefplan.data.dataset import DatasetConfig, load_or_generate
    from beliefplan.perception.metrics import nrmse

    ds = load_or_generate(DatasetConfig(seed=seed), progress=False)
    train, test = ds.subset(ds.train), ds.subset(~ds.train)
    actions = np.array([r.action for r in test.recordings])
    out = {"seed": seed, "families": list(families), "actions": {}}
    for name, kw in (("default", {}), ("searched", {"feature_family": list(families)})):
        t0 = time.perf_counter()
        model = SVRPerceiver(n_jobs=os.cpu_count(), **kw).fit(train.recordings, train.y,
                                                              train.groups)
        pred = model.predict(test.recordings)
        for a in sorted(set(actions.tolist())):
            m = actions == a
            out["actions"].setdefault(a, {})[name] = nrmse(test.y[m], pred[m])
            if name == "searched":
                out["actions"][a]["chosen"] = list(model.feature_family_[a])
        out[f"{name}_fit_s"] = time.perf_counter() - t0
    return out


def _summary(rows: list[dict]) -> dict:
    out = {}
    for lab in dict.fromkeys(r["lab"] for r in rows):
        rs = [r for r in rows if r["lab"] == lab]
        m = {k: float(np.mean([r[k] for r in rs])) for k in
             ("default_rmse", "mean_rmse", "physical_rmse", "kitchen_config_rmse")}
        m["ratio_to_mean"] = m["default_rmse"] / m["mean_rmse"]
        m["ratio_to_physical"] = m["default_rmse"] / m["physical_rmse"]
        m["coverage"] = {lv: float(np.mean([r["coverage"][lv] for r in rs]))
                         for lv in ("0.5", "0.9")}
        m["meets"] = bool(m["ratio_to_mean"] <= 0.5 and m["ratio_to_physical"] <= 1.2)
        out[lab] = m
    return out


def _imu_taps(n_per_class: int, seed: int = 5):
    """The foreign-robot scenario's IMU taps: recordings, labels, groups."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from foreign_data import imu_taps

    return imu_taps(n_per_class, np.random.default_rng(seed))[:3]


def run_speed(rounds: int = 1) -> dict:
    """Fit seconds of the default on 60 probes: six properties (n_jobs 1, 2, in turn, the
    median of ``rounds``), and each lab (n_jobs 2, once)."""
    recs, y, groups = _imu_taps(15)
    times, same = {"1": [], "2": []}, True
    for _ in range(rounds):
        models = {}
        for jobs in (1, 2):
            t0 = time.perf_counter()
            models[jobs] = SVRPerceiver(n_jobs=jobs).fit(recs, y, groups)
            times[str(jobs)].append(time.perf_counter() - t0)
        same &= all(np.array_equal(models[1].oof_[a], models[2].oof_[a])
                    for a in models[1].actions_)
    fit_s = {k: float(np.median(v)) for k, v in times.items()}
    labs = {}
    for lab in LABS:
        train = make_lab(lab, 60, seed=0)
        t0 = time.perf_counter()
        SVRPerceiver(properties=train.properties, n_jobs=2).fit(train.recordings, train.y,
                                                                 train.groups)
        labs[lab] = time.perf_counter() - t0
    return {"six_properties": {"probes": len(recs), "properties": y.shape[1],
                               "fit_s": fit_s, "rounds": times,
                               "ratio_2_to_1": float(np.median(np.divide(times["2"],
                                                                         times["1"]))),
                               "identical": bool(same), "target_s": 20.0},
            "labs_fit_s": labs}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--labs", default=",".join(LABS))
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--train", type=int, default=48, help="training objects per lab draw")
    ap.add_argument("--test", type=int, default=40, help="test objects per lab draw")
    ap.add_argument("--real", action="store_true", help="add aeon's bundled regression sets")
    ap.add_argument("--kitchen", metavar="FAMILIES", default=None,
                    help="also the kitchen's Table II (seed 0) with the default and with a "
                         "search among these comma-separated families")
    ap.add_argument("--kitchen-seed", type=int, default=0,
                    help="the kitchen data set's seed for --kitchen (default 0, development)")
    ap.add_argument("--speed", action="store_true",
                    help="only the fit time of the default on a lab's 60 probes")
    ap.add_argument("--rounds", type=int, default=3,
                    help="with --speed: rounds of the six-property fits (medians)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.speed:
        speed = run_speed(args.rounds)
        if args.json:
            print(json.dumps(speed))
            return 0
        six = speed["six_properties"]
        print(f"{six['probes']} probes, {six['properties']} properties, medians of "
              f"{len(six['rounds']['1'])}: fit "
              f"{six['fit_s']['1']:.1f} s (n_jobs=1), {six['fit_s']['2']:.1f} s (n_jobs=2, "
              f"{six['ratio_2_to_1']:.2f} x); {'identical' if six['identical'] else 'DIFFER'}"
              f"; target under {six['target_s']:.0f} s")
        for lab, sec in speed["labs_fit_s"].items():
            print(f"{lab:<9} 60 probes, n_jobs=2: {sec:.1f} s")
        return 0
    rows = [run_lab(lab, int(s), args.train, args.test)
            for lab in args.labs.split(",") for s in args.seeds.split(",")]
    result = {"labs": rows, "summary": _summary(rows)}
    if args.real:
        result["real"] = run_real()
    if args.kitchen:
        result["kitchen"] = run_kitchen(tuple(args.kitchen.split(",")), args.kitchen_seed)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{'lab':<9} {'seed':>4} {'default':>9} {'mean':>9} {'physical':>9} {'kitchen':>9} "
          f"{'/mean':>6} {'/phys':>6} {'cov50':>6} {'cov90':>6}  choice")
    for r in rows:
        c = r["choice"]
        print(f"{r['lab']:<9} {r['seed']:>4} {r['default_rmse']:>9.4g} {r['mean_rmse']:>9.4g} "
              f"{r['physical_rmse']:>9.4g} {r['kitchen_config_rmse']:>9.4g} "
              f"{r['ratio_to_mean']:>6.2f} {r['ratio_to_physical']:>6.2f} "
              f"{r['coverage']['0.5']:>6.2f} {r['coverage']['0.9']:>6.2f}  "
              f"{c['feature_family']} {c['kernel']} k={c['n_features']} ({r['fit_s']:.0f} s)")
    for lab, m in result["summary"].items():
        print(f"{lab:<9} mean: /mean {m['ratio_to_mean']:.2f}, /physical "
              f"{m['ratio_to_physical']:.2f}, coverage {m['coverage']['0.5']:.2f} / "
              f"{m['coverage']['0.9']:.2f}: {'meets' if m['meets'] else 'MISSES'} the target")
    for r in result.get("real", []):
        print(f"{r['data']}: default {r['default_rmse']:.4g}, mean {r['mean_rmse']:.4g}, "
              f"ridge {r['ridge_rmse']:.4g} (/mean {r['ratio_to_mean']:.2f}, /ridge "
              f"{r['ratio_to_ridge']:.2f} [{r['ratio_ci95']['ridge'][0]:.2f}, "
              f"{r['ratio_ci95']['ridge'][1]:.2f}], Wilcoxon p {r['paired_p']['ridge']:.2g}, "
              f"t p {r['paired_t_p']['ridge']:.2g}); "
              f"coverage {r['coverage']['0.5']:.2f} / "
              f"{r['coverage']['0.9']:.2f}; {r['choice']['feature_family']} "
              f"{r['choice']['kernel']}")
    if "kitchen" in result:
        k = result["kitchen"]
        for a, r in k["actions"].items():
            print(f"kitchen {a}: default {r['default']:.4f}, searched {r['searched']:.4f} "
                  f"({', '.join(dict.fromkeys(r['chosen']))})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
