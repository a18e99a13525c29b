"""The benchmark protocol: seeds pooled, paired tests, the oracle, categories held out."""

import json

import numpy as np
import pytest
from small_kitchen import small_config, small_fit

from beliefplan.cli import main
from beliefplan.data.dataset import instances, load_or_generate
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.models import check_unseen
from beliefplan.experiment.results import TaskResult, TrialRecord, mcnemar_p
from beliefplan.experiment.runner import fit_models, parse_seeds, resume_run, run_task
from beliefplan.rewards import RewardTable

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

# the configuration conftest fits once per session (small_models)
SMALL = small_config()
FIT = small_fit()


# ------------------------------------------------------------------------------ seeds
@pytest.mark.parametrize(("text", "seeds"), [
    ("1-10", list(range(1, 11))), ("3", [3]), ("1-3,7", [1, 2, 3, 7]), ("5,2", [5, 2]),
    ([4, 0], [4, 0]), (6, [6]),
])
def test_seeds_parse(text, seeds):
    assert parse_seeds(text) == seeds


@pytest.mark.parametrize(("text", "words"), [
    ("10-1", "backwards"), ("", "expected A-B"), (",", "expected A-B"), ("a", "'a'"),
    ("1,1", "twice"), ([], "empty"), ([-1], ">= 0"), ("1--2", "'1--2'"),
])
def test_bad_seeds_name_the_argument(text, words):
    with pytest.raises(InvalidInputError, match="seeds") as err:
        parse_seeds(text)
    assert words in str(err.value)


# ---------------------------------------------------------------------- paired results
def test_mcnemar_is_the_exact_binomial_test():
    assert mcnemar_p(0, 0) == 1.0
    assert mcnemar_p(3, 1) == pytest.approx(0.625)
    assert mcnemar_p(10, 0) == pytest.approx(2 * 0.5 ** 10)
    assert mcnemar_p(7, 2) == pytest.approx(mcnemar_p(2, 7))


def _rec(strategy, i, category, result):
    kinds = ("best",) if result != "undecided" else ("info",)
    return TrialRecord(strategy, i, category, "cut", None, ("cut_saw",), kinds, result, "r",
                       ("cut_saw",))


def _run(seed, greedy, random, oracle_works):
    cats = ["tomato", "bread", "tofu"]
    recs = {"greedy": tuple(_rec("greedy", i, cats[i % 3], r) for i, r in enumerate(greedy)),
            "random": tuple(_rec("random", i, cats[i % 3], r) for i, r in enumerate(random))}
    oracle = tuple({"seed": seed, "trial": i, "category": cats[i % 3], "subgoal": "cut",
                    "best": ("cut_saw",), "works": w} for i, w in enumerate(oracle_works))
    return TaskResult(task="t", seed=seed, trials=len(greedy), max_steps=1,
                      headline="success", no_task_action="failure",
                      strategies=("greedy", "random"), records=recs, subgoals=("cut",),
                      oracle=oracle)


def test_pooled_runs_keep_pairs_within_their_seed():
    s, f, u = "success", "failure", "undecided"
    a = _run(1, [s, s, f, s], [f, s, s, f], [("cut_saw",), ("cut_saw",), ("x",), ()])
    b = _run(2, [s, u, s, s], [s, f, f, f], [("cut_saw",)] * 4)
    pooled = TaskResult.pool([a, b])
    assert pooled.seeds == (1, 2) and pooled.trials == 8
    assert pooled.counts("greedy") == {"trials": 8, "success": 6, "failure": 1, "undecided": 1}
    # seed 1: greedy only on trials 0 and 3, random only on 2; seed 2: greedy only on 2, 3
    pair = pooled.paired()[0]
    assert (pair["a"], pair["b"], pair["a_only"], pair["b_only"]) == ("greedy", "random", 4, 1)
    assert pair["p_value"] == pytest.approx(mcnemar_p(4, 1))
    assert pooled.per_seed("greedy") == {1: 0.75, 2: 0.75}
    # trial 1 of each seed is bread, trial 2 tofu
    assert pooled.per_category("greedy")["bread"] == {"trials": 2, "success": 1,
                                                      "failure": 0, "undecided": 1}
    assert pooled.per_category("greedy")["tofu"] == {"trials": 2, "success": 1,
                                                     "failure": 1, "undecided": 0}
    # oracle: some action works on 7 of 8, the best one on 6 of 8
    assert pooled.oracle_rates() == {"trials": 8, "any_action": 7, "best_action": 6,
                                     "any_action_rate": 0.875, "best_action_rate": 0.75}
    d = pooled.to_dict()
    assert d["seeds"] == [1, 2] and d["oracle"] == {"any_action_rate": 0.875,
                                                    "best_action_rate": 0.75}
    assert d["strategies"]["greedy"]["regret"] == pytest.approx(0.875 - 0.75)
    assert d["strategies"]["random"]["per_seed"] == {"1": 0.5, "2": 0.25}
    text = str(pooled)
    assert "seeds 1,2" in text and "oracle: any action" in text and "McNemar" in text
    json.dumps(d)  # plain JSON


def test_pooling_refuses_runs_that_differ_or_repeat_a_seed():
    s = "success"
    a = _run(1, [s], [s], [()])
    with pytest.raises(InvalidInputError, match="seed"):
        TaskResult.pool([a, a])
    other = TaskResult(**{**a.__dict__, "task": "u", "seed": 2, "seeds": ()})
    with pytest.raises(InvalidInputError, match="task"):
        TaskResult.pool([a, other])


# ------------------------------------------------------------------ unseen categories
def test_unseen_names_are_checked():
    assert check_unseen("bread, tomato") == ("tomato", "bread")  # catalog order
    assert check_unseen(["tofu"]) == ("tofu",)
    with pytest.raises(UnknownNameError, match="pizza"):
        check_unseen("pizza")
    with pytest.raises(InvalidInputError, match="twice"):
        check_unseen("bread,bread")
    from beliefplan.sim.food.catalog import category_names

    with pytest.raises(InvalidInputError, match="at least two must remain"):
        check_unseen(category_names(include_unseen=False)[1:])


def test_table_drops_categories():
    expert = RewardTable.load("expert")
    t = expert.without_categories(["bread", "tofu"])
    assert "bread" not in t.categories and len(t.categories) == len(expert.categories) - 1
    j = expert.category_index("apple")
    assert np.array_equal(t.rewards[:, t.category_index("apple")], expert.rewards[:, j])
    assert expert.without_categories(["tofu"]) is expert
    with pytest.raises(InvalidInputError, match="no category"):
        expert.without_categories(expert.categories)


def test_instances_give_the_data_sets_own_split(small_models, small_cache):
    ds = load_or_generate(SMALL, cache_dir=small_cache, progress=False)  # small_models made it
    split = {i.instance_id: i.train for i in instances(SMALL)}
    assert all(split[g] == t for g, t in zip(ds.groups.tolist(), ds.train.tolist(),
                                             strict=True))


@pytest.fixture(scope="module")
def cache(small_cache):
    return small_cache  # shared with the other modules that fit SMALL (conftest)


@pytest.fixture(scope="module")
def models(small_models):
    return small_models


def test_held_out_category_leaves_training_and_the_planners_table(cache, models, tmp_path):
    held = fit_models(SMALL, cache_dir=cache, workers=2, progress=False, perception=FIT,
                      unseen=["bread"])
    assert held.key != models.key
    ds = load_or_generate(SMALL, cache_dir=cache, progress=False)
    n_train = {a: int(np.sum(ds.train & (ds.categories != "bread")
                             & np.array([r.action == a for r in ds.recordings])))
               for a in held.perceiver.actions_}
    assert {a: len(v) for a, v in held.perceiver.oof_index_.items()} == n_train
    assert held.test_instances == models.test_instances  # bread's test objects stay
    out = tmp_path / "run"
    res = run_task("salad", trials=6, seed=0, strategies=["greedy"], dataset=SMALL,
                   perception=FIT, unseen=["bread"], cache_dir=cache, workers=2,
                   progress=False, out=out, oracle=False)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["options"]["unseen"] == ["bread"]
    assert cfg["options"]["models_key"] == held.key
    assert "bread" not in cfg["options"]["planner_categories"]
    assert "tofu" not in cfg["options"]["planner_categories"]
    assert res.to_dict()["unseen"] == ["bread"]
    # the recorded run resumes with its own held-out models
    again = resume_run(out, cache_dir=cache, workers=2, progress=False)
    assert again.to_dict() == res.to_dict()


# ------------------------------------------------------------------- multi-seed runs
def test_seeds_pool_the_runs_each_seed_gives_alone(models, tmp_path):
    kw = dict(trials=1, strategies=["greedy", "random"], models=models, workers=1,
              progress=False)
    out = tmp_path / "multi"
    pooled = run_task("salad", seeds="0-1", out=out, **kw)
    alone = [run_task("salad", seed=s, **kw) for s in (0, 1)]
    assert pooled.seeds == (0, 1) and pooled.trials == 2
    for s in pooled.strategies:
        assert pooled.records[s] == alone[0].records[s] + alone[1].records[s]
        assert pooled.per_seed(s) == {0: alone[0].summary_rates(s)["success_rate"],
                                      1: alone[1].summary_rates(s)["success_rate"]}
    assert pooled.oracle == alone[0].oracle + alone[1].oracle
    assert all(row["seed"] in (0, 1) for row in pooled.oracle)
    d = pooled.to_dict()
    for key in ("seeds", "oracle", "paired", "unseen"):
        assert key in d
    for key in ("per_seed", "per_category", "regret"):
        assert key in d["strategies"]["greedy"]
    assert {(p["a"], p["b"]) for p in d["paired"]} == {("greedy", "random")}
    assert sorted(p.name for p in out.iterdir()) == ["seed0", "seed1", "seeds.json",
                                                     "summary.json"]
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(d))
    # a second run cannot overwrite it; a resume gives the same pooled result
    with pytest.raises(InvalidInputError):
        run_task("salad", seeds="0-1", out=out, **kw)
    assert resume_run(out, models=models, workers=2, progress=False).to_dict() == d
    from beliefplan.experiment.rundir import RunDirError
    from beliefplan.reporting.report import load_run

    with pytest.raises(RunDirError, match="multi-seed run"):
        load_run(out)
    assert load_run(out / "seed1").config["seed"] == 1


def test_seed_and_seeds_are_exclusive(models):
    with pytest.raises(InvalidInputError, match="not both"):
        run_task("salad", seed=1, seeds="1-2", models=models, progress=False)


# ------------------------------------------------------------------------------ CLI
@pytest.mark.parametrize(("argv", "words"), [
    (["run", "salad", "--seeds", "10-1"], "--seeds '10-1': the range '10-1' is written "
                                          "backwards"),
    (["run", "salad", "--seeds", ""], "--seeds"),
    (["run", "salad", "--unseen", "pizza"], "--unseen 'pizza': unknown unseen category"),
    (["run", "salad", "--unseen", "tomato,cucumber,apple,bread,banana,soft_bun,"
      "peeled_banana,bagel,cream_cheese,lettuce,cheddar"], "at least two must remain"),
    (["learn-rewards", "--out", "x.json", "--unseen", "pizza"], "--unseen 'pizza'"),
])
def test_cli_bad_protocol_arguments_fail_with_one_line(argv, words, tmp_path, capsys,
                                                       monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0] and err[0].startswith("beliefplan: error:")
    assert not (tmp_path / "beliefplan-runs").exists() and not (tmp_path / "x.json").exists()
