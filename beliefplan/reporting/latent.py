"""``beliefplan perception --perception group-vae|latent-filter``: how the latent content
improves probe by probe on the test objects.

After each of the first four probes of random orderings of every test object's probes: the
property MSE of regressions from the content, from the style and from a plain sequential VAE
of the same total latent size (the Sequential Group VAE's Fig. 3), the mean standard
deviation of content and style (its Fig. S3); on the final content, the test-category
accuracy of a logistic regression and the silhouette score (the Latent Filter's Table I);
the nu-SVR's NRMSE on the same test probes; and the share of test labels inside the
observations' 50 % and 90 % ellipsoids after each probe (what the belief update is told
about the error). For the Latent Filter, the content is the
indirectly observable y and the style the filtered z. For the Group VAE, the Kalman
accumulation of context-free encodings is reported beside the learned context update.
"""

from __future__ import annotations

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import silhouette_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from beliefplan.errors import InvalidInputError
from beliefplan.experiment.models import default_dataset, fit_models, perception_settings
from beliefplan.perception.evaluate import nrmse, sequence_coverage
from beliefplan.perception.heads import PropertyHead
from beliefplan.perception.kalman import accumulate
from beliefplan.perception.sequences import evaluation_sequences

#: Probes per test sequence reported.
N_ITER = 4


def _mse_by_step(pred: np.ndarray, y: np.ndarray, mask: np.ndarray) -> list:
    """Mean squared error over all properties per step; ``pred`` (B, L, 6), ``y`` (B, 6)."""
    err = ((pred - y[:, None]) ** 2).mean(-1)
    return [float(err[mask[:, k], k].mean()) if mask[:, k].any() else None
            for k in range(mask.shape[1])]


def _std_by_step(var: np.ndarray, mask: np.ndarray) -> list:
    sd = np.sqrt(var).mean(-1)
    return [float(sd[mask[:, k], k].mean()) if mask[:, k].any() and var.shape[-1] else None
            for k in range(mask.shape[1])]


def _last(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Each row's value at its last unmasked step; (B, L, d) -> (B, d)."""
    last = mask.sum(1) - 1
    return values[np.arange(len(values)), last]


def _head_by_step(train_z, train_y, train_mask, test_z, seed):
    """A property head fitted on every training step, predicting every test step."""
    head = PropertyHead(seed=seed).fit(train_z[train_mask], np.repeat(
        train_y[:, None], train_z.shape[1], axis=1)[train_mask])
    return head.predict(test_z)


def latent_report(backend: str, *, perception=None, dataset=None, cache_dir=None,
                  workers: int | None = None, progress: bool = True, seed: int = 0,
                  per_object: int = 5) -> dict:
    """The figures of ``beliefplan perception --perception``.

    Parameters
    ----------
    backend : {"group-vae", "latent-filter"}
    perception : mapping, optional
        The backend's settings (:func:`~beliefplan.experiment.models.perception_settings`).
    dataset : DatasetConfig, optional
        Default: :func:`~beliefplan.experiment.models.default_dataset` of the backend.
    cache_dir, workers, progress
        As :func:`~beliefplan.experiment.models.fit_models`; the models are cached.
    seed : int
        Seeds the test orderings.
    per_object : int
        Random orderings per test object.

    Returns
    -------
    dict
        ``{"backend", "iterations": [{"probe", "content_mse", "style_mse",
        "plain_vae_mse", "content_std", "style_std", "coverage_50", "coverage_90", ...}],
        "classification_accuracy",
        "silhouette", "svr_nrmse", ...}``.
    """
    from beliefplan.data.dataset import load_or_generate

    perc = perception_settings({**dict(perception or {}), "backend": backend})
    if "backend" not in perc:
        raise InvalidInputError("the latent report needs a latent backend (group-vae or "
                                "latent-filter)")
    cfg = (default_dataset(perc) if dataset is None else dataset).resolved()
    kw = dict(cache_dir=cache_dir, workers=workers, progress=progress)
    model = fit_models(cfg, perception=perc, **kw).perceiver
    size = (perc["content_dim"] + perc["style_dim"] if backend == "group-vae"
            else perc["y_dim"] + perc["z_dim"])
    shared = {k: perc[k] for k in ("length", "epochs", "batch_size", "lr", "max_len",
                                   "n_samples", "cv", "seed")}
    plain = fit_models(cfg, perception={"backend": "group-vae", "content_dim": size,
                                        "style_dim": 0, **shared}, **kw).perceiver
    svr = fit_models(cfg, perception="svr", **kw).perceiver
    ds = load_or_generate(cfg, cache_dir=cache_dir, workers=workers, progress=progress)
    train, test = ds.subset(ds.train), ds.subset(~ds.train)

    rng = np.random.default_rng(np.random.SeedSequence([seed, 21]))
    out = {"backend": backend}
    for name, part in (("train", train), ("test", test)):
        acts = np.array([r.action for r in part.recordings])
        idx, mask = evaluation_sequences(part.groups, acts, rng,
                                         per_object=per_object if name == "test" else 2,
                                         length=N_ITER)
        out[name] = (part, idx, mask)
    results = {}
    for label, perceiver in (("model", model), ("plain", plain)):
        for name in ("train", "test"):
            part, idx, mask = out[name]
            x = perceiver.shaper_.signals(part.recordings)
            a = perceiver.shaper_.action_codes(part.recordings)
            results[label, name] = perceiver.encode(x[idx], a[idx], mask)
            if label == "model" and backend == "group-vae":
                one = np.ones((len(x), 1), dtype=bool)
                c1, v1, _, _ = perceiver.encode(x[:, None], a[:, None], one)
                results["kalman", name] = accumulate(c1[idx, 0], v1[idx, 0], mask)
    tr_part, tr_idx, tr_mask = out["train"]
    te_part, te_idx, te_mask = out["test"]
    tr_y, te_y = tr_part.y[tr_idx[:, 0]], te_part.y[te_idx[:, 0]]
    c_mu, c_var, s_mu, s_var = results["model", "test"]
    content_pred = np.clip(model.predict_content(c_mu), 0, 1)
    style_pred = np.clip(_head_by_step(results["model", "train"][2], tr_y, tr_mask, s_mu,
                                       perc["seed"]), 0, 1)
    plain_pred = np.clip(plain.predict_content(results["plain", "test"][0]), 0, 1)
    rows = {"content_mse": _mse_by_step(content_pred, te_y, te_mask),
            "style_mse": _mse_by_step(style_pred, te_y, te_mask),
            "plain_vae_mse": _mse_by_step(plain_pred, te_y, te_mask),
            "content_std": _std_by_step(c_var, te_mask),
            "style_std": _std_by_step(s_var, te_mask),
            "plain_vae_std": _std_by_step(results["plain", "test"][1], te_mask)}
    if backend == "group-vae":
        k_pred = np.clip(_head_by_step(results["kalman", "train"][0], tr_y, tr_mask,
                                       results["kalman", "test"][0], perc["seed"]), 0, 1)
        rows["kalman_content_mse"] = _mse_by_step(k_pred, te_y, te_mask)
        rows["kalman_content_std"] = _std_by_step(results["kalman", "test"][1], te_mask)
    out_rows = []
    for k in range(N_ITER):
        out_rows.append({"probe": k + 1, "sequences": int(te_mask[:, k].sum()),
                         **{key: vals[k] for key, vals in rows.items()}})

    clf = make_pipeline(StandardScaler(), LogisticRegression(max_iter=5000))
    tr_final = _last(results["model", "train"][0], tr_mask)
    te_final = _last(c_mu, te_mask)
    clf.fit(tr_final, tr_part.categories[tr_idx[:, 0]])
    te_cat = te_part.categories[te_idx[:, 0]]
    acc = float((clf.predict(te_final) == te_cat).mean())
    sil = float(silhouette_score(te_final, te_cat)) if len(set(te_cat)) > 1 else None
    svr_pred = svr.predict(te_part.recordings)
    coverage = sequence_coverage(model, te_part.recordings, te_part.y, te_idx, te_mask)
    for row, cov in zip(out_rows, coverage, strict=True):
        row["coverage_50"], row["coverage_90"] = cov["0.5"], cov["0.9"]
    return {
        "backend": backend,
        "iterations": out_rows,
        "classification_accuracy": acc,
        "silhouette": sil,
        "svr_nrmse": float(nrmse(te_part.y, svr_pred)),
        "svr_mse": float(((svr_pred - te_part.y) ** 2).mean()),
        "n_train_objects": int(len(np.unique(tr_part.groups))),
        "n_test_objects": int(len(np.unique(te_part.groups))),
        "n_test_probes": len(te_part),
        "dataset_probes": int(cfg.n_probes),
    }


def format_report(rep: dict) -> str:
    """The report as a plain-text table."""
    cols = [c for c in ("content_mse", "style_mse", "plain_vae_mse", "kalman_content_mse",
                        "content_std", "style_std", "coverage_50", "coverage_90")
            if c in rep["iterations"][0]]
    head = f"{'probe':>5}  " + "  ".join(f"{c:>18}" for c in cols)
    lines = [f"{rep['backend']}: property MSE and latent std on "
             f"{rep['n_test_objects']} test objects, after each probe", head]
    for row in rep["iterations"]:
        cells = "  ".join(f"{row[c]:>18.4f}" if row[c] is not None else f"{'-':>18}"
                          for c in cols)
        lines.append(f"{row['probe']:>5}  {cells}")
    sil = rep["silhouette"]
    lines.append(f"category accuracy (logistic regression, final content): "
                 f"{rep['classification_accuracy']:.1%}; silhouette "
                 f"{'-' if sil is None else f'{sil:.3f}'}")
    lines.append(f"nu-SVR on the same test probes: NRMSE {rep['svr_nrmse']:.4f}, "
                 f"MSE {rep['svr_mse']:.4f}")
    return "\n".join(lines)
