"""Scenario: a food of the user's own (a soft cheese) through ``--catalog``, probed in the
kitchen, perceived, planned for and executed; then a learned table that covers it.

A small data set of five categories (the soft cheese among them, two info actions) trains
the regressors and the haptic categories once for the module; the task is the example
cheese board of ``docs/examples`` (soft cheese, cheddar, cream cheese x four subgoals).
"""

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from beliefplan.cli import main
from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.errors import InvalidInputError
from beliefplan.experiment.ceiling import task_ceiling
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR
from beliefplan.experiment.outcomes import learn_rewards
from beliefplan.experiment.runner import fit_models, run_task
from beliefplan.sim.food.catalogs import Catalog

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parent.parent / "docs" / "examples"
CATALOG_FILE = EXAMPLES / "soft_cheese.json"
TASK_FILE = EXAMPLES / "soft_cheese_task.json"
CATS = ("cream_cheese", "cheddar", "tomato", "bread", "soft_cheese")
FIT = {**LINEAR, "nu_grid": [0.5], "C_grid": [0.01, 0.1], "cv": 2}
TRIALS = 12  # one pass over the cheese board: 3 foods x 4 subgoals


@pytest.fixture(scope="module")
def catalog():
    return Catalog.load(CATALOG_FILE)


@pytest.fixture(scope="module")
def small(catalog):
    return DatasetConfig(n_probes=60, n_instances=30, categories=CATS, actions=("cut", "bend"),
                         seed=2, catalog=catalog)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("catalog-cache")


@pytest.fixture(scope="module")
def models(small, cache):
    return fit_models(small, cache_dir=cache, workers=2, progress=False, perception=FIT)


@pytest.fixture(scope="module")
def board(models, catalog):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run_task(TASK_FILE, strategies=["greedy", "random"], trials=TRIALS, seed=0,
                          models=models, workers=2, progress=False, catalog=catalog)
    return result, [str(w.message) for w in caught]


def test_the_data_set_holds_the_new_food_at_its_label(small, cache, catalog):
    ds = load_or_generate(small, cache_dir=cache, workers=2, progress=False)
    cheese = ds.categories == "soft_cheese"
    assert cheese.sum() == 12 and set(ds.categories) == set(CATS)
    # the regression target is exactly the file's values; instances vary around it
    assert np.array_equal(ds.y[cheese], np.tile([0.15, 0.8, 0.35, 0.3, 0.1, 0.85],
                                                (12, 1)))
    assert np.all(np.abs(ds.y_true[cheese] - ds.y[cheese]).max(axis=1) < 0.25)
    assert ds.config.catalog == catalog  # the cached data set rebuilds its catalog
    # the catalog's content is part of the key: a denser soft cheese is another data set
    raw = json.loads(CATALOG_FILE.read_text())
    raw["categories"]["soft_cheese"]["density"] = 1100
    denser = dataclasses.replace(small, catalog=Catalog.from_dict(raw))
    assert denser.key() != small.key()


def test_the_perceiver_estimates_the_soft_cheese_near_its_label(small, cache, models,
                                                                 catalog):
    ds = load_or_generate(small, cache_dir=cache, workers=2, progress=False)
    test = ds.subset(~ds.train)
    obs = [models.perceiver.observe(r) for r in test.recordings]
    est = np.array([o.mean for o in obs])
    sd = np.array([np.sqrt(np.diag(o.cov)) for o in obs])
    cheese = test.categories == "soft_cheese"
    assert cheese.sum() >= 2  # held-out soft-cheese instances, never trained on
    label = catalog.get("soft_cheese").label

    def rmse(mask):
        return float(np.sqrt(np.mean((est[mask] - test.y[mask]) ** 2)))
    # known as well as the built-in foods of the same data set (seed 2: 0.15 against
    # 0.19), and within about one and a half expert ranks (0.11-0.13 apart) of its label
    assert rmse(cheese) <= rmse(~cheese) and rmse(cheese) < 0.2
    # each property within three of the perceiver's own standard deviations
    assert np.all(np.abs(est[cheese] - label) <= 3 * sd[cheese])
    # and its mean estimate is nearer the soft cheese's label than any other category's
    dist = {c: np.linalg.norm(est[cheese].mean(0) - catalog.get(c).label) for c in CATS}
    assert min(dist, key=dist.get) == "soft_cheese"


def test_the_planners_meet_the_soft_cheese_and_the_run_says_its_rewards_are_interpolated(
        board):
    result, messages = board
    # the expert table has no column for it: the run says so, as a warning and a line
    assert any("no column for soft_cheese" in m and "learn-rewards --catalog" in m
               for m in messages)
    assert result.interpolated == ("soft_cheese",) and result.catalog == "soft-cheese"
    assert "no reward-table column for soft_cheese" in str(result)
    d = json.loads(json.dumps(result.to_dict()))
    assert d["catalog"] == "soft-cheese" and d["interpolated"] == ["soft_cheese"]
    for s in ("greedy", "random"):
        recs = result.records[s]
        assert len(recs) == TRIALS
        assert [r.category for r in recs[:4]] == ["soft_cheese"] * 4
        assert d["strategies"][s]["per_category"]["soft_cheese"]["trials"] == 4
        for r in recs:
            assert r.result in ("success", "failure") and (not r.acted or r.reason)
    # greedy probes its first soft cheese before it acts (the prior is flat)
    assert result.records["greedy"][0].kinds[0] == "info"
    c = {s: result.counts(s)["success"] for s in result.strategies}
    # measured on this seeded run (the data set, the models and the trials are seeded): a
    # change of behaviour must show here
    assert c == {"greedy": 8, "random": 7}
    # greedy cuts its first soft cheese (knife and fork) and splits the second (forks)
    assert [r.result for r in result.records["greedy"][:2]] == ["success", "success"]


def test_the_ceiling_meets_the_foods_of_its_data_sets_catalog(small, models, catalog):
    # as in run_task, a data set probed in a catalog brings it along
    own = task_ceiling(TASK_FILE, trials=3, models=models, dataset=small, progress=False)
    given = task_ceiling(TASK_FILE, trials=3, models=models, catalog=catalog, progress=False)
    assert own == given and own.trials == 3
    assert [r["category"] for r in own.per_trial] == ["soft_cheese"] * 3
    with pytest.raises(InvalidInputError, match="fitted on a data set probed in another "
                                                "catalog"):
        task_ceiling("salad", trials=1, models=models, progress=False)


def test_the_command_line_plans_for_the_soft_cheese_through_its_catalog(
        board, models, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # this module's models (fitted with the catalog) stand in for the default fit
    monkeypatch.setattr("beliefplan.experiment.prepare.fit_models", lambda *a, **k: models)
    out = tmp_path / "run"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the interpolation warning: tested above
        code = main(["run", str(TASK_FILE), "--catalog", str(CATALOG_FILE), "--strategies",
                     "greedy", "--trials", "4", "--no-oracle", "--workers", "1", "--json",
                     "--out", str(out)])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["catalog"] == "soft-cheese" and d["interpolated"] == ["soft_cheese"]
    assert d["strategies"]["greedy"]["per_category"]["soft_cheese"]["trials"] == 4
    # the same decisions as run_task's on the same trials
    from beliefplan.experiment.rundir import read_trials

    got = [tuple(r.actions) for r in read_trials(out)]
    assert got == [r.actions for r in board[0].records["greedy"][:4]]


def test_a_run_directory_keeps_the_catalog_and_resumes_without_the_file(small, cache, models,
                                                                         catalog, tmp_path):
    from beliefplan.experiment.runner import resume_run

    out = tmp_path / "run"
    kw = dict(workers=1, progress=False, cache_dir=cache)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the interpolation warning: tested above
        # fitted by the run (the module's models, from the cache), so that the run
        # directory can rebuild them from its own record
        first = run_task(TASK_FILE, strategies=["greedy"], trials=2, seed=0, dataset=small,
                         perception=FIT, catalog=catalog, out=out, oracle=False, **kw)
        cfg = json.loads((out / "config.json").read_text())
        assert cfg["options"]["catalog"] == catalog.to_dict()
        assert cfg["options"]["interpolated_categories"] == ["soft_cheese"]
        assert cfg["options"]["models_key"] == models.key
        assert "catalog" not in cfg["options"]["dataset"]  # recorded apart, as content
        (out / "trials.jsonl").write_text(
            (out / "trials.jsonl").read_text().splitlines(keepends=True)[0])
        again = resume_run(out, **kw)  # the second trial runs again, in the catalog
    assert again.records == first.records and again.catalog == "soft-cheese"
    from beliefplan.reporting.report import load_run

    # the report's kitchen figures are drawn in the run's own catalog
    assert load_run(out).catalog == catalog


@pytest.mark.slow  # executes every task action in the kitchen, then runs again
def test_a_learned_table_covers_the_soft_cheese(small, cache, models, catalog, tmp_path):
    path = tmp_path / "learned.json"
    table = learn_rewards(dataset=small, per_category=1, out=path, workers=2, cache_dir=cache,
                          progress=False)
    assert "soft_cheese" in table.categories and "tofu" not in table.categories
    # its column sits at the catalog's label
    i = table.category_index("soft_cheese")
    assert np.array_equal(table.prototypes[i], catalog.get("soft_cheese").label)
    # the kitchen's verdict on a sticky soft cheese: a spatula cannot get under it
    r = table.rewards[table.action_index("move_spatula"), i]
    assert r < table.rewards[table.action_index("move_gripper"), i]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = run_task(TASK_FILE, strategies=["greedy"], trials=4, seed=0, rewards=str(path),
                       models=models, workers=2, progress=False, catalog=catalog)
    assert not any("no column" in str(w.message) for w in caught)
    assert res.interpolated == () and len(res.records["greedy"]) == 4


def test_the_command_line_refuses_a_bad_catalog_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)  # no run directory is left in the checkout
    bad = tmp_path / "bad.json"
    raw = json.loads(CATALOG_FILE.read_text())
    raw["categories"]["soft_cheese"]["properties"]["hardness"] = 1.5
    bad.write_text(json.dumps(raw))
    assert main(["run", str(TASK_FILE), "--catalog", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "categories.soft_cheese.properties.hardness" in err[0]
    assert str(bad) in err[0] and "[0, 1]" in err[0]
    # without --catalog the task's new food is unknown, and the error says where it lives
    assert main(["run", str(TASK_FILE)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "objects[0]" in err[0] and "--catalog FILE" in err[0]


def test_the_gym_environment_serves_the_soft_cheese_of_its_catalog(models, catalog):
    pytest.importorskip("gymnasium")
    from beliefplan.envs import FoodProbeEnv

    env = FoodProbeEnv(models=models, catalog=catalog, categories=("soft_cheese",))
    try:
        _, info = env.reset(seed=0)
        assert info["category"] == "soft_cheese"
        _, _, _, _, info = env.step(env.actions.index("cut"))
        assert info["action"] == "cut" and info["kind"] == "info"
    finally:
        env.close()
    # the models were fitted in the soft-cheese catalog: the built-in one is refused
    with pytest.raises(InvalidInputError, match=r"the models were fitted on a data set probed "
                                                r"in another catalog .* this run uses the "
                                                r"built-in catalog"):
        FoodProbeEnv(models=models, categories=("tomato",))
