"""Calibration beliefs from training objects, and the calibrated reward table.

Wires the layers for :func:`beliefplan.rewards.calibrate.calibrate`: every training
instance of the data set is replayed through the belief with the perceiver's out-of-fold
estimates (the regressors' honest errors), giving its belief before any probe and after
each of its first probes; samples of those beliefs are the calibration set.
"""

from __future__ import annotations

import numpy as np

from beliefplan.validation import check_scalar

__all__ = ["calibrate_rewards", "calibration_samples"]


def _check_counts(max_probes, n_samples, seed) -> None:
    for name, value, low in (("max_probes", max_probes, 0), ("n_samples", n_samples, 1),
                             ("seed", seed, 0)):
        check_scalar(value, name, low=low)


def calibration_samples(models, dataset_config=None, *, max_probes: int = 2,
                        n_samples: int = 200, seed: int = 0, cache_dir=None,
                        workers=None, rule: str = "bayes", prior: str = "uniform") -> list:
    """Samples (n_samples, 6) of the prior belief (once) and of each training instance's
    belief after each of its first 1..max_probes probes (probes without an out-of-fold
    estimate are skipped).

    Parameters
    ----------
    models : FittedModels
        From :func:`beliefplan.experiment.runner.fit_models` on ``dataset_config``.
    dataset_config : DatasetConfig, optional
    max_probes : int
    n_samples : int
    seed : int
    cache_dir, workers
        Where the data set is cached, and processes to build it if it is not.
    rule, prior : str
        The belief's update rule and prior weights (as in the runner).

    Returns
    -------
    list of numpy.ndarray
    """
    from beliefplan.belief import MixtureBelief
    from beliefplan.data.dataset import DatasetConfig, load_or_generate
    from beliefplan.perception import Observation

    _check_counts(max_probes, n_samples, seed)
    ds = load_or_generate(dataset_config or DatasetConfig(), cache_dir=cache_dir,
                          workers=workers, progress=False)
    train = ds.subset(ds.train)
    per = models.perceiver
    # each training probe's out-of-fold estimate, in the data set's (probe) order
    est = {}
    for action, idx in per.oof_index_.items():
        for row, i in enumerate(idx.tolist()):
            est[i] = (action, per.oof_[action][row])
    prior_belief = MixtureBelief.from_categories(models.categories, weights=prior, rule=rule)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 7]))
    out = [prior_belief.sample(n_samples, rng)]
    for g in np.unique(train.groups).tolist():
        belief = prior_belief
        for i in np.flatnonzero(train.groups == g)[:max_probes].tolist():
            if i not in est:
                continue
            action, mean = est[i]
            belief = belief.update(Observation(action, mean, per.cov_[action]))
            out.append(belief.sample(n_samples, rng))
    return out


def calibrate_rewards(table="expert", *, threshold: float = 0.2, margin: float = 0.05,
                      closeness: float = 0.1, strict: bool = False, dataset=None,
                      cache_dir=None, workers=None, max_probes: int = 2,
                      n_samples: int = 200, seed: int = 0):
    """Calibrate a reward table's information rewards on the training objects' beliefs.

    Parameters
    ----------
    table : str, path or RewardTable
        The starting table (its task rewards are kept).
    threshold, margin, closeness, strict
        See :func:`beliefplan.rewards.calibrate.calibrate`.
    dataset : DatasetConfig, optional
    cache_dir, workers, max_probes, n_samples, seed
        See :func:`calibration_samples` and :func:`beliefplan.experiment.runner.fit_models`.

    Returns
    -------
    Calibration
        ``.save(path)`` writes a file that ``beliefplan run --rewards`` accepts.
    """
    from beliefplan.experiment.models import fit_models
    from beliefplan.rewards import RewardTable
    from beliefplan.rewards.calibrate import calibrate, check_unit

    # bad settings fail before the (long) training
    _check_counts(max_probes, n_samples, seed)
    check_unit("threshold", threshold, 0.0, 1.0 - 1e-9)
    check_unit("margin", margin, 0.0, 2.0)
    check_unit("closeness", closeness, 0.0, np.inf)
    if not isinstance(table, RewardTable):
        table = RewardTable.load(table)
    models = fit_models(dataset, cache_dir=cache_dir, workers=workers, progress=False)
    samples = calibration_samples(models, dataset, max_probes=max_probes,
                                  n_samples=n_samples, seed=seed, cache_dir=cache_dir,
                                  workers=workers)
    return calibrate(table, samples, threshold=threshold, margin=margin,
                     closeness=closeness, strict=strict)
