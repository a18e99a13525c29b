"""The task runner: Wilson intervals, step shares, the result's JSON, workers, names, cache.

The kitchen's task actions are replaced here by a fast stand-in (success iff the action is a
best one for the object's true category); the scenario tests use the real ones.
"""

import dataclasses
import json
import shutil
import warnings

import numpy as np
import pytest

import beliefplan
from beliefplan.cli import main
from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR
from beliefplan.experiment.results import BY_PROBE_REASON
from beliefplan.experiment.runner import (
    TaskResult,
    TrialRecord,
    best_task_actions,
    fit_models,
    resume_run,
    run_task,
    wilson_interval,
)
from beliefplan.planning.base import Planner
from beliefplan.rewards import RewardTable
from beliefplan.sim import Kitchen

EXPERT = RewardTable.load("expert")


class _Outcome:
    def __init__(self, action, success):
        self.action, self.success, self.reason = action, success, "stand-in"
        self.details = {"ratio": 0.5}


def _stand_in_execute(self, obj, action):
    subgoal = EXPERT.action_subgoals[EXPERT.action_index(action)]
    return _Outcome(action, action in best_task_actions(EXPERT, subgoal, obj.category,
                                                        obj.properties))


@pytest.fixture
def stand_in(monkeypatch):
    # a class attribute: forked worker processes inherit it
    monkeypatch.setattr(Kitchen, "execute", _stand_in_execute, raising=False)


@pytest.fixture(scope="module")
def models(small_linear_models):
    return small_linear_models  # shared with the other modules (conftest)


# ------------------------------------------------------------------------- statistics
@pytest.mark.parametrize("k, n, lo, hi", [
    (0, 10, 0.0, 0.27753), (5, 10, 0.23659, 0.76341), (10, 10, 0.72247, 1.0),
])
def test_wilson_interval_reference_values(k, n, lo, hi):
    assert wilson_interval(k, n) == pytest.approx((lo, hi), abs=5e-5)


@pytest.mark.parametrize("k, n", [(56, 60), (3, 60), (1, 7), (250, 264)])
def test_wilson_bounds_solve_the_score_equation(k, n):
    # each bound p is where the score statistic |k/n - p| / sqrt(p (1 - p) / n) equals z
    lo, hi = wilson_interval(k, n)
    assert 0.0 < lo < k / n < hi < 1.0
    for p in (lo, hi):
        assert abs(k / n - p) / np.sqrt(p * (1 - p) / n) == pytest.approx(1.959964, abs=1e-6)


def test_wilson_interval_edges_and_bad_input():
    assert wilson_interval(0, 0) == (0.0, 1.0)
    for k, n in ((-1, 3), (4, 3), (1.5, 3), (True, 3)):
        with pytest.raises(InvalidInputError):
            wilson_interval(k, n)


# ----------------------------------------------------------------------------- results
def _rec(strategy, i, subgoal, kinds, result):
    actions = tuple("bend" if k == "info" else f"{subgoal}_x" for k in kinds)
    return TrialRecord(strategy, i, "tomato", subgoal, None, actions, tuple(kinds), result,
                       "r", ("x",))


def _result():
    recs = {"greedy": (_rec("greedy", 0, "cut", ["info", "best"], "success"),
                       _rec("greedy", 1, "flip", ["info", "info", "info"], "undecided"),
                       _rec("greedy", 2, "cut", ["other"], "failure"),
                       _rec("greedy", 3, "flip", ["best"], "success")),
            "random": (_rec("random", 0, "cut", ["other"], "failure"),
                       _rec("random", 1, "flip", ["other"], "success"),
                       _rec("random", 2, "cut", ["info", "other"], "failure"),
                       _rec("random", 3, "flip", ["info", "info", "best"], "success"))}
    return TaskResult(task="t", seed=3, trials=4, max_steps=3, headline="failure",
                      no_task_action="undecided", strategies=("greedy", "random"),
                      records=recs, subgoals=("cut", "flip"))


def test_step_shares_are_cumulative_and_sum_to_one():
    res = _result()
    assert res.steps("greedy") == [
        {"info": 0.5, "best": 0.25, "other": 0.25},
        {"info": 0.25, "best": 0.5, "other": 0.25},
        {"info": 0.25, "best": 0.5, "other": 0.25},
    ]
    for s in res.strategies:
        for d in res.steps(s):
            assert sum(d.values()) == pytest.approx(1.0)
    assert res.steps("random")[2] == {"info": 0.0, "best": 0.25, "other": 0.75}


def test_successes_a_probe_made_are_counted_apart():
    res = _result()
    made = dataclasses.replace(res.records["greedy"][0], reason=BY_PROBE_REASON)
    res.records["greedy"] = (made, *res.records["greedy"][1:])
    assert res.summary("greedy")["successes_by_probe"] == 1
    assert res.summary("random")["successes_by_probe"] == 0
    assert res.summary("greedy")["successes"] == 2  # still successes
    assert "successes a probe made" in str(res) and "greedy 1, random 0" in str(res)
    assert "successes a probe made" not in str(_result())


def test_to_dict_has_the_documented_keys_and_is_json():
    d = json.loads(json.dumps(_result().to_dict()))
    assert {"task", "seed", "trials", "strategies"} <= set(d)
    assert d["task"] == "t" and d["seed"] == 3 and d["trials"] == 4
    g = d["strategies"]["greedy"]
    assert {"success_rate", "failure_rate", "ci95", "per_subgoal", "steps"} <= set(g)
    assert g["success_rate"] == 0.5 and g["failure_rate"] == 0.25
    assert g["undecided_rate"] == 0.25
    # the headline of this task is the failure rate: ci95 bounds it, and says so
    assert g["ci95_of"] == "failure_rate"
    assert g["ci95"] == pytest.approx(list(wilson_interval(1, 4)))
    assert g["ci95_success"] == pytest.approx(list(wilson_interval(2, 4)))
    assert set(g["per_subgoal"]) == {"cut", "flip"}
    assert {"trials", "success", "failure"} <= set(g["per_subgoal"]["cut"])
    assert g["per_subgoal"]["flip"] == {"trials": 2, "success": 1, "failure": 0,
                                        "undecided": 1}
    assert len(g["steps"]) == 3 and set(g["steps"][0]) == {"info", "best", "other"}


def test_str_prints_the_tables():
    text = str(_result())
    for words in ("greedy", "random", "per subgoal", "per step", "95% CI of failure rate",
                  "step 3", "undecided"):
        assert words in text
    with pytest.raises(UnknownNameError, match="greedy"):
        _result().counts("svr-nn")


# ------------------------------------------------------------------------------- runs
@pytest.mark.slow
def test_workers_do_not_change_the_result(models, stand_in):
    kw = dict(trials=4, seed=1, models=models, progress=False)
    one = run_task("salad", workers=1, **kw)
    two = run_task("salad", workers=2, **kw)
    assert one.to_dict() == two.to_dict()
    assert one.records == two.records
    assert one.strategies == ("greedy", "svr-nn", "random") and one.trials == 4
    for recs in one.records.values():
        assert [r.index for r in recs] == [0, 1, 2, 3]
        assert all(r.result in ("success", "failure") for r in recs)
        # the perceiver knows split and bend only; the planners never choose the others
        assert {a for r in recs for a, k in zip(r.actions, r.kinds, strict=True)
                if k == "info"} <= {"split", "bend"}
    # common random numbers: every strategy met the same objects
    cats = [[(r.category, r.subgoal) for r in recs] for recs in one.records.values()]
    assert cats[0] == cats[1] == cats[2]


@pytest.mark.slow
def test_trials_above_the_list_repeat_it(models, stand_in, tmp_path):
    spec = tmp_path / "two.json"
    spec.write_text(json.dumps({
        "max_steps": 2, "headline": "success", "no_task_action": "undecided",
        "trials": [{"category": "apple", "subgoal": "move"},
                   {"category": "bread", "subgoal": "cut"}]}))
    res = run_task(spec, strategies="random", trials=5, models=models, workers=1,
                   progress=False)
    recs = res.records["random"]
    assert [(r.category, r.subgoal) for r in recs] == [
        ("apple", "move"), ("bread", "cut"), ("apple", "move"), ("bread", "cut"),
        ("apple", "move")]
    assert res.max_steps == 2 and all(len(r.actions) <= 2 for r in recs)
    assert res.to_dict()["strategies"]["random"]["ci95_of"] == "success_rate"
    # the same seed gives the same run
    again = run_task(spec, strategies="random", trials=5, models=models, workers=1,
                     progress=False)
    assert again.records == res.records


@pytest.mark.slow
def test_unknown_names_list_the_known_ones(models, tmp_path):
    with pytest.raises(UnknownNameError, match="salad"):
        run_task("picnic", models=models)
    with pytest.raises(UnknownNameError, match="greedy"):
        run_task("salad", strategies=["greedy", "oracle"], models=models)
    with pytest.raises(UnknownNameError, match="expert"):
        run_task("salad", rewards="nonsense", models=models)
    spec = tmp_path / "peel.json"
    spec.write_text(json.dumps({"max_steps": 2, "headline": "success",
                                "no_task_action": "failure",
                                "trials": [{"category": "apple", "subgoal": "peel"}]}))
    with pytest.raises(UnknownNameError) as info:
        run_task(spec, models=models)
    assert "subgoal 'peel'" in str(info.value) and "cut" in str(info.value)
    data = EXPERT.to_dict()
    data["actions"]["cut_laser"] = {**data["actions"]["cut_saw"], "notes": "no such tool"}
    laser = RewardTable.from_dict(data)
    with pytest.raises(UnknownNameError, match=r"kitchen task action 'cut_laser'.*cut_saw"):
        run_task("salad", rewards=laser, models=models)
    with pytest.raises(UnknownNameError, match="strategy"):
        run_task("salad", strategies="greedy", planner_options={"random": {}}, models=models)
    with pytest.raises(InvalidInputError, match="n_samples"):
        run_task("salad", strategies="greedy", planner_options={"greedy": {"n_samples": 0}},
                 models=models)
    for bad in ({"trials": 0}, {"seed": -1}, {"workers": 0}, {"strategies": []}):
        with pytest.raises(InvalidInputError):
            run_task("salad", models=models, **bad)


@pytest.mark.slow
def test_a_user_catalog_must_be_the_one_the_models_were_fitted_in(models, stand_in,
                                                                  tmp_path):
    from pathlib import Path

    from beliefplan.sim.food.catalogs import Catalog

    example = Path(__file__).resolve().parents[2] / "docs" / "examples" / "soft_cheese.json"
    with pytest.raises(InvalidInputError, match="fitted on a data set probed in the built-in"):
        run_task("salad", trials=1, models=models, catalog=example, progress=False)
    with pytest.raises(InvalidInputError, match="catalog must be"):
        run_task("salad", trials=1, models=models, catalog=3, progress=False)
    # the built-in catalog named explicitly is the default run, its JSON unchanged
    kw = dict(strategies="random", trials=2, models=models, workers=1, progress=False)
    plain = run_task("salad", **kw)
    named = run_task("salad", catalog=Catalog.builtin(), **kw)
    assert plain.to_dict() == named.to_dict() and "catalog" not in plain.to_dict()
    assert plain.catalog is None and plain.interpolated == ()


def test_bad_arguments_fail_before_any_work(tmp_path, monkeypatch, capsys):
    from beliefplan.experiment.rundir import RunDirError

    def no_training(*a, **k):
        raise AssertionError("the models were fitted before the arguments were checked")

    monkeypatch.setattr("beliefplan.experiment.prepare.fit_models", no_training)
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    full = tmp_path / "full"
    full.mkdir()
    (full / "notes.txt").write_text("mine")
    for kw, error, match in [
        ({"strategies": 5}, InvalidInputError, r"strategies must be planner names.*got 5"),
        ({"strategies": ["greedy", 3]}, InvalidInputError, "strategies must be planner names"),
        ({"out": 123}, InvalidInputError, r"out must be a path .*got 123"),
        ({"trials": 10**9}, InvalidInputError, r"trials must be at most 100,000; got 1,000,"),
        ({"cache_dir": a_file}, InvalidInputError, r"cache_dir .*a-file is a file"),
        ({"cache_dir": 7}, InvalidInputError, "cache_dir must be a path"),
        ({"out": full}, RunDirError, r"full: is not empty and holds no run .*'notes.txt'"),
        ({"out": a_file / "run"}, RunDirError, "run: cannot be written"),
    ]:
        with pytest.raises(error, match=match):
            run_task("salad", **kw)
    from beliefplan.experiment.runner import resume_run

    for workers in (0, 2.5):  # checked before the run directory is read, as run_task does
        with pytest.raises(InvalidInputError, match="workers must be an integer"):
            resume_run(full, workers=workers)
    assert (full / "notes.txt").read_text() == "mine" and a_file.read_text() == "x"
    assert not (tmp_path / "run").exists()
    monkeypatch.setenv("BELIEFPLAN_CACHE", str(a_file))
    with pytest.raises(InvalidInputError, match=r"\$BELIEFPLAN_CACHE .* is a file"):
        run_task("salad")
    monkeypatch.delenv("BELIEFPLAN_CACHE")
    for argv, says in [(["--trials", "1000000000"], "trials must be at most"),
                       (["--cache-dir", str(a_file)], "is a file, not a directory"),
                       (["--out", str(full)], "is not empty")]:
        assert main(["run", "salad", *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0]


@pytest.mark.slow
def test_a_refused_run_leaves_no_run_directory(models, tmp_path, capsys):
    # the write check makes the folders and removes them again; the run's own are made
    # only once everything is validated
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    out = tmp_path / "new" / "deeper" / "run"
    with pytest.raises(InvalidInputError, match=r"bad\.json"):
        run_task("salad", trials=1, models=models, rewards=bad, out=out, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]
    kept = tmp_path / "kept"
    kept.mkdir()  # an empty folder the user made stays
    with pytest.raises(InvalidInputError, match=r"bad\.json"):
        run_task("salad", trials=1, models=models, rewards=bad, out=kept / "run",
                 progress=False)
    assert kept.is_dir() and not any(kept.iterdir())
    run_task("salad", trials=1, models=models, strategies="random", out=out, workers=1,
             progress=False)
    assert (out / "config.json").is_file() and (out / "trials.jsonl").is_file()


def test_lazy_exports():
    assert beliefplan.run_task is run_task and beliefplan.TaskResult is TaskResult
    with pytest.raises(AttributeError):
        beliefplan.no_such_thing  # noqa: B018


# ------------------------------------------------------------------------ model cache
TINY = DatasetConfig(n_probes=24, n_instances=12, categories=("apple", "bread", "tomato"),
                     actions=("split", "bend"), seed=5)
TINY_FIT = {"perception": {**LINEAR, "nu_grid": [0.5], "C_grid": [0.1], "cv": 2}}


@pytest.fixture
def tiny_cache(shared_tmp, tmp_path):
    """A fresh cache holding only TINY's haptic data set, recorded once per session in the
    cache the run-directory modules share (the tests below fit their own models)."""
    shared = shared_tmp / "tiny-models"
    shared.mkdir(exist_ok=True)
    load_or_generate(TINY, cache_dir=shared, workers=1, progress=False)
    for f in shared.glob("haptic-*"):
        if f.suffix != ".lock":
            shutil.copy(f, tmp_path)
    return tmp_path


@pytest.mark.slow
def test_model_cache_round_trip_damage_and_test_instances(tiny_cache):
    tmp_path = tiny_cache
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a first fit warns about nothing
        first = fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False, **TINY_FIT)
    files = list(tmp_path.glob("models-*.pkl"))
    assert len(files) == 1 and files[0].name == f"models-{first.key}.pkl"
    again = fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False, **TINY_FIT)
    assert again.key == first.key and again.test_instances == first.test_instances
    assert np.array_equal(again.categories.means, first.categories.means)
    # other settings, another key
    other = fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False,
                       perception={**LINEAR, "nu_grid": [0.25], "C_grid": [0.1], "cv": 2})
    assert other.key != first.key
    # a damaged file warns and is rebuilt
    blob = bytearray(files[0].read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    files[0].write_bytes(bytes(blob))
    with pytest.warns(UserWarning, match="rebuilding"):
        rebuilt = fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False, **TINY_FIT)
    assert np.array_equal(rebuilt.categories.means, first.categories.means)
    fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False, **TINY_FIT)  # whole again

    # the food task's objects are the data set's own test instances, regenerated exactly
    ds = load_or_generate(TINY, cache_dir=tmp_path, workers=1, progress=False)  # cached
    test_ids = sorted(set(ds.groups[~ds.train].tolist()))
    assert [t.instance_id for t in first.test_instances] == test_ids
    with Kitchen(seed=5) as kitchen:
        for t in first.test_instances:
            obj = kitchen.sample_object(t.category, rng=np.random.default_rng(t.seed))
            row = np.flatnonzero(ds.groups == t.instance_id)[0]
            assert obj.category == ds.categories[row]
            assert np.array_equal(obj.properties, ds.y_true[row])
    with pytest.raises(UnknownNameError, match="perception setting"):
        fit_models(TINY, cache_dir=tmp_path, perception={"kernal": "rbf"})


@pytest.mark.slow
def test_instance_labels_train_on_each_instance_s_own_properties(tiny_cache):
    tmp_path = tiny_cache
    from beliefplan.experiment.models import perception_settings

    assert "labels" not in perception_settings(None)  # the default's cache keys stay
    inst = {"perception": {**TINY_FIT["perception"], "labels": "instance"}}
    by_cat = fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False, **TINY_FIT)
    by_inst = fit_models(TINY, cache_dir=tmp_path, workers=1, progress=False, **inst)
    assert by_inst.key != by_cat.key
    ds = load_or_generate(TINY, cache_dir=tmp_path, workers=1, progress=False)
    train = ds.subset(ds.train)
    # the regressors' distinct training labels: one per category, or one per instance
    assert len(by_cat.perceiver.prototypes_) == len(set(train.categories.tolist())) == 3
    assert len(by_inst.perceiver.prototypes_) == len(set(train.groups.tolist()))
    assert np.allclose(np.unique(by_inst.perceiver.prototypes_, axis=0),
                       np.unique(train.y_true, axis=0))
    with pytest.raises(UnknownNameError, match=r"perception labels 'ripeness'.*category, "
                                               r"instance"):
        perception_settings({"labels": "ripeness"})


# --------------------------------------------------------------------------------- CLI
def test_cli_errors_are_one_line(capsys):
    assert main(["run", "picnic"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown task 'picnic'" in err[0] and "salad" in err[0]
    assert main(["run", "salad", "--strategies", "greedy,oracle"]) == 2
    assert "unknown strategy 'oracle'" in capsys.readouterr().err


def test_cli_json_prints_only_the_json(monkeypatch, capsys):
    seen = {}

    def fake(task, **kw):
        seen.update(kw, task=task)
        return _result()

    monkeypatch.setattr("beliefplan.experiment.runner.run_task", fake)
    assert main(["run", "salad", "--json", "--strategies", "greedy,random", "--trials", "4",
                 "--seed", "3", "--rewards", "expert", "--workers", "1"]) == 0
    out = capsys.readouterr().out
    assert json.loads(out) == json.loads(json.dumps(_result().to_dict()))
    assert seen["strategies"] == ["greedy", "random"] and seen["trials"] == 4
    assert seen["progress"] is False and seen["seed"] == 3 and seen["workers"] == 1


@pytest.mark.slow
def test_the_cli_runs_a_planner_of_another_package(models, stand_in, plugin_site, monkeypatch,
                                                  tmp_path, capsys):
    from beliefplan.experiment.rundir import read_config, read_trials

    plugin_site.install_planner("beliefplan-last", "0.3", "last", "bp_last_cli")
    assert main(["run", "salad", "--strategies", "greedy,lost"]) == 2
    err = capsys.readouterr().err.strip()
    assert "unknown strategy 'lost'; known: greedy, " in err and err.endswith(", last")
    # this module's models stand in for the default ones (whose fit takes minutes)
    monkeypatch.setattr("beliefplan.experiment.prepare.fit_models", lambda *a, **k: models)
    out = tmp_path / "run"
    assert main(["run", "salad", "--strategies", "last,random", "--trials", "3", "--no-oracle",
                 "--workers", "1", "--json", "--out", str(out)]) == 0
    result = json.loads(capsys.readouterr().out)
    assert list(result["strategies"]) == ["last", "random"]
    last = [r for r in read_trials(out) if r.strategy == "last"]
    assert len(last) == 3
    for r in last:  # its decisions: a probe with the last observable info action, then the
        # subgoal's last task action
        assert tuple(r.actions) == ("bend", EXPERT.actions_for(r.subgoal)[-1])
    assert read_config(out)["options"]["plugins"]["planners"]["last"]["distribution"] == \
        "beliefplan-last"


def test_a_perceiver_entry_point_cannot_take_a_builtin_name(plugin_site):
    from beliefplan.experiment.models import perception_backends, perception_settings

    plugin_site.install("beliefplan-fake-svr", "1.0",
                        {"beliefplan.perceivers": {"svr": "bp_fake_svr:make"}},
                        {"bp_fake_svr": "raise ImportError('never imported')\n"})
    with pytest.warns(UserWarning, match=r"'beliefplan.perceivers' entry point 'svr' of "
                                         r"beliefplan-fake-svr 1.0 is ignored"):
        assert perception_backends() == ("svr", "group-vae", "latent-filter")
    assert "backend" not in perception_settings("svr")  # the built-in nu-SVR's settings


class _SplitThenAct(Planner):
    """Splits the object with two forks first, then takes the subgoal's first task action."""

    def choose(self, belief, subgoal, rng, history=()):
        return "split" if not history else self.table.actions_for(subgoal)[0]


@pytest.mark.slow
def test_the_probe_damage_rule_decides_a_cut_that_a_probe_already_did(models, tmp_path):
    from beliefplan.experiment.trials import SPOILED_REASON
    from beliefplan.planning.registry import register, unregister

    spec = tmp_path / "torn.json"
    spec.write_text(json.dumps({
        "max_steps": 3, "headline": "success", "no_task_action": "failure",
        "trials": [{"category": "tomato", "subgoal": "cut"}]}))
    register("test-split-then-act", _SplitThenAct)
    try:
        kw = dict(strategies=["test-split-then-act"], trials=2, models=models, workers=1,
                  progress=False, oracle=False)
        reaches = run_task(spec, **kw)
        out = tmp_path / "spoils"
        spoils = run_task(spec, probe_damage="spoils", out=out, **kw)
        # resumed, the run keeps its rule
        log = out / "trials.jsonl"
        log.write_text(log.read_text().splitlines(keepends=True)[0])
        again = resume_run(out, models=models, workers=1, progress=False)
        with pytest.raises(UnknownNameError, match="probe_damage rule 'torn'"):
            run_task(spec, probe_damage="torn", **kw)
    finally:
        unregister("test-split-then-act")
    # two forks tear a tomato apart: today's rule counts the torn tomato as cut
    for r in reaches.records["test-split-then-act"]:
        assert r.actions[0] == "split" and r.result == "success"
        assert r.reason == BY_PROBE_REASON
    assert reaches.counts("test-split-then-act")["success"] == 2
    # the same objects and probes under "spoils": the trial fails, and says why
    for a, b in zip(reaches.records["test-split-then-act"],
                    spoils.records["test-split-then-act"], strict=True):
        assert a.actions == b.actions and b.result == "failure"
        assert b.reason == SPOILED_REASON
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["options"]["task_spec"]["probe_damage"] == "spoils"
    assert again.records == spoils.records
    assert "probe_damage" not in json.dumps(reaches.to_dict())
