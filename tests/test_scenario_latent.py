"""Scenario: the latent backends end to end on a small kitchen data set: trained and cached
through ``fit_models``, used by a seeded salad run (the belief takes each accumulated
observation once), and reported by ``beliefplan perception --perception``."""

import itertools
import json

import numpy as np
import pytest

from beliefplan.cli import main
from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.errors import UnknownNameError
from beliefplan.experiment.models import default_dataset, perception_settings
from beliefplan.experiment.runner import fit_models, run_task
from beliefplan.reporting.latent import latent_report

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

# 24 instances (two or three per category) probed by all four actions; tiny training
SMALL = DatasetConfig(n_probes=96, n_instances=24, seed=3)
TINY = {"length": 186, "epochs": 1, "n_samples": 8, "cv": 3}


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def vae_models(cache):
    return fit_models(SMALL, perception={"backend": "group-vae", **TINY}, cache_dir=cache,
                      workers=2, progress=False)


def test_settings_name_the_backend_and_fill_the_defaults():
    s = perception_settings("latent-filter")
    assert s["backend"] == "latent-filter" and s["y_dim"] == 16 and "progress" not in s
    assert "backend" not in perception_settings(None)  # the nu-SVR's keys stay as they were
    with pytest.raises(UnknownNameError, match="perception backend"):
        perception_settings("pca")
    with pytest.raises(UnknownNameError, match="style_dim"):
        perception_settings({"backend": "latent-filter", "style_dim": 3})
    assert default_dataset("group-vae").n_probes == 4 * default_dataset().n_instances


def test_models_are_cached_and_reloaded(vae_models, cache):
    again = fit_models(SMALL, perception={"backend": "group-vae", **TINY}, cache_dir=cache,
                       workers=2, progress=False)
    assert again.key == vae_models.key
    ds = load_or_generate(SMALL.resolved(), cache_dir=cache, progress=False)
    rec = ds.recordings[0]
    np.testing.assert_array_equal(again.perceiver.observe(rec).cov,
                                  vae_models.perceiver.observe(rec).cov)
    assert set(vae_models.perceiver.oof_) == {"bend", "cut", "pierce", "split"}


def test_a_salad_run_with_a_latent_backend(vae_models):
    # no oracle rows: their executions would test nothing about the latent perceiver
    res = run_task("salad", trials=6, seed=0, models=vae_models, strategies=["greedy"],
                   workers=1, progress=False, oracle=False)
    again = run_task("salad", trials=6, seed=0, models=vae_models, strategies=["greedy"],
                     workers=2, progress=False, oracle=False)
    assert res.to_dict() == again.to_dict()  # seeded, independent of the workers
    for r in res.records["greedy"]:
        assert r.result in ("success", "failure")
        n_info = sum(k == "info" for k in r.kinds)
        # the belief after each probe is the prior updated once with the accumulated estimate
        assert len(r.beliefs) == len(r.actions) + 1 and n_info == sum(
            o is not None for o in r.observations)


def test_a_flat_probe_stays_out_of_the_latent_belief_and_its_context(vae_models, cache):
    from beliefplan import Agent, HapticRecording
    from beliefplan.errors import OutOfDistributionWarning

    ds = load_or_generate(SMALL.resolved(), cache_dir=cache, progress=False)
    rec = next(r for r in ds.recordings if r.action == "pierce")
    # a stuck sensor: every channel flat at its mean
    flat = HapticRecording(np.broadcast_to(rec.data.mean(axis=0), rec.data.shape),
                           rec.channels, rec.rate, rec.action, rec.params)
    agent = Agent(vae_models, "expert", "greedy", subgoal="cut")
    with pytest.warns(OutOfDistributionWarning, match="'pierce' lies far outside"):
        obs = agent.observe(flat)
    assert obs.meta["out_of_distribution"] and agent.skipped == [0]
    assert agent.belief is agent.prior
    assert "not folded into the belief" in agent.explain()
    # the next probe is perceived as the object's first: the flat one left no latent trace
    real = agent.observe(rec)
    alone = vae_models.perceiver.observe(rec)
    np.testing.assert_array_equal(real.mean, alone.mean)
    np.testing.assert_array_equal(real.cov, alone.cov)
    assert agent.skipped == [0] and agent.belief.n_observations == 1
    assert real.meta["out_of_distribution"] is False


def test_latent_filter_run_task_by_name(cache):
    res = run_task("salad", trials=3, seed=1, strategies=["greedy"], dataset=SMALL,
                   perception={"backend": "latent-filter", **TINY}, cache_dir=cache,
                   workers=1, progress=False, oracle=False)
    assert len(res.records["greedy"]) == 3


def test_the_latent_report(cache):
    rep = latent_report("group-vae", perception=TINY, dataset=SMALL, cache_dir=cache,
                        workers=2, progress=False, per_object=2)
    assert rep["backend"] == "group-vae" and [r["probe"] for r in rep["iterations"]] == \
        [1, 2, 3, 4]
    for row in rep["iterations"]:
        for key in ("content_mse", "style_mse", "plain_vae_mse", "content_std", "style_std",
                    "kalman_content_mse"):
            assert np.isfinite(row[key]) and row[key] >= 0
        assert row["sequences"] == 22  # two per held-out object
    # the held-out split of the data set, and every probe of its objects
    assert (rep["n_train_objects"], rep["n_test_objects"], rep["n_test_probes"],
            rep["dataset_probes"]) == (13, 11, 44, 96)
    # the filter's posterior narrows with every probe it folds (measured .71, .58, .50, .45)
    stds = [row["kalman_content_std"] for row in rep["iterations"]]
    assert all(b < a for a, b in itertools.pairwise(stds)) and stds[-1] < 0.7 * stds[0]
    # a one-epoch network reads next to nothing, but the nu-SVR beside it reads the
    # properties (measured NRMSE .214 on 13 training objects)
    assert rep["svr_nrmse"] == pytest.approx(0.214, abs=0.02)
    assert 0.0 <= rep["classification_accuracy"] <= 1.0
    assert -1.0 <= rep["silhouette"] <= 1.0
    json.dumps(rep)


def test_cli_rejects_no_cache_for_a_latent_backend(capsys):
    code = main(["perception", "--perception", "group-vae", "--no-cache", "--json"])
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--no-cache" in err[0]
