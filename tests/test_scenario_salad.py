"""Scenario: a small seeded salad run in the real kitchen, from probes to task outcomes.

A small data set (60 instances, all four info actions) trains the regressors and the haptic
categories once for the module; the trials then probe, update beliefs and execute task
actions in PyBullet.
"""

import json

import numpy as np
import pytest
from small_kitchen import small_config

from beliefplan.experiment.ceiling import task_ceiling
from beliefplan.experiment.runner import run_task
from beliefplan.reporting.report import load_run
from beliefplan.rewards import RewardTable

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

# the configuration conftest fits once per session (small_models); runs whose oracle rows
# no test reads skip them (oracle=False: a fifth more kitchen time, testing nothing there)
SMALL = small_config()
TRIALS = 12

#: Each trial's actions and result (+ success, - failure) on this run, recorded before the
#: probe loop's speed-up: a faster kitchen or planner must make the same decisions.
PINNED = {
    'greedy': [
        'cut split bend pierce cut_saw +',
        'cut move_gripper +',
        'cut split pierce bend split_hands +',
        'cut split pierce bend flip_gripper +',
        'cut cut_saw +',
        'cut split_forks +',
        'cut move_gripper +',
        'cut split bend cut_saw +',
        'cut split pierce bend split_hands +',
        'cut bend split pierce cut_knife_fork +',
        'cut pierce bend split flip_spatula +',
        'cut cut_knife_fork +',
    ],
    'svr-nn': [
        'pierce cut_saw +',
        'pierce move_gripper +',
        'pierce split_hands +',
        'pierce flip_gripper +',
        'bend cut_saw +',
        'pierce split_hands +',
        'pierce move_gripper +',
        'cut cut_knife_fork +',
        'pierce split_hands +',
        'pierce cut_saw +',
        'cut flip_gripper -',
        'cut cut_knife_fork +',
    ],
    'random': [
        'pierce cut cut_knife_gripper +',
        'pierce split pierce move_gripper +',
        'split split split split split_knife_lever +',
        'pierce cut flip_spatula -',
        'cut_knife_fork -',
        'pierce split_knife_lever +',
        'pierce bend pierce move_gripper +',
        'cut_knife_gripper +',
        'pierce pierce split cut pierce cut -',
        'pierce cut_knife_gripper +',
        'flip_gripper -',
        'cut_knife_gripper +',
    ],
}


@pytest.fixture(scope="module")
def cache(small_cache):
    return small_cache  # shared with the other modules that fit SMALL (conftest)


@pytest.fixture(scope="module")
def models(small_models):
    return small_models


@pytest.fixture(scope="module")
def salad(models):
    return run_task("salad", trials=TRIALS, seed=0, models=models, workers=2, progress=False)


def test_small_salad_run_makes_the_pinned_decisions(salad):
    got = {name: [" ".join(r.actions) + (" +" if r.result == "success" else " -")
                  for r in recs] for name, recs in salad.records.items()}
    assert got == PINNED


#: The lookahead planner on the same trials, recorded before its level-by-level evaluation.
PINNED_MC = ['cut cut_saw +', 'pierce move_gripper +', 'bend split split_hands +',
             'bend cut flip_gripper +', 'cut split cut_saw +', 'split cut split_forks +',
             'pierce cut move_gripper +', 'pierce cut cut_saw +', 'split bend cut split_hands +',
             'cut split cut_knife_fork +', 'split pierce cut flip_spatula +',
             'pierce bend split cut cut_knife_fork +']


@pytest.fixture(scope="module")
def mc_salad(models):
    return run_task("salad", trials=TRIALS, seed=0, strategies=["mc"], models=models,
                    workers=2, progress=False, oracle=False)


def test_small_salad_run_of_mc_makes_the_pinned_decisions(mc_salad):
    assert [" ".join(r.actions) + (" +" if r.result == "success" else " -")
            for r in mc_salad.records["mc"]] == PINNED_MC


def test_small_salad_run_completes_for_every_strategy(salad):
    assert salad.strategies == ("greedy", "svr-nn", "random")
    for name, recs in salad.records.items():
        assert len(recs) == TRIALS
        for r in recs:
            assert r.result in ("success", "failure")  # salad: never acting is a failure
            assert 1 <= len(r.actions) <= 6 and len(r.kinds) == len(r.actions)
            assert all(k == "info" for k in r.kinds[:-1])
            if r.acted:
                assert r.reason  # the kitchen said why
            else:
                assert r.result == "failure" and len(r.actions) == 6
        summary = salad.to_dict()["strategies"][name]
        assert summary["success_rate"] + summary["failure_rate"] == pytest.approx(1.0)
        lo, hi = summary["ci95"]
        assert summary["ci95_of"] == "success_rate" and lo <= summary["success_rate"] <= hi
    # every strategy met the same objects, tofu (never seen in training) among them
    metas = {tuple((r.category, r.subgoal) for r in recs) for recs in salad.records.values()}
    assert len(metas) == 1 and "tofu" in {c for c, _ in next(iter(metas))}


def test_greedy_is_not_worse_than_the_baselines(salad):
    s = {name: salad.counts(name)["success"] for name in salad.strategies}
    assert s["greedy"] >= s["random"]
    assert s["greedy"] >= s["svr-nn"]
    # greedy looks before it acts: its first step on the flat prior is an info action
    assert salad.steps("greedy")[0]["info"] == 1.0


def test_a_user_reward_table_changes_the_decisions(models, salad, tmp_path):
    expert = RewardTable.load("expert")
    # a user who trusts the gripper-held knife above everything for cutting
    mine = expert.with_rewards("cut_knife_gripper", np.ones(len(expert.categories)))
    path = mine.save(tmp_path / "mine.json")
    kw = dict(strategies="greedy", trials=6, seed=0, models=models, workers=1, progress=False,
              oracle=False)
    base = salad.records["greedy"][:6]  # the expert table's first six trials
    user = run_task("salad", rewards=str(path), **kw).records["greedy"]
    cut = [i for i, r in enumerate(base) if r.subgoal == "cut"]
    assert cut
    for i in cut:
        # a sure reward of 1 beats every info action: act at once, with that knife
        assert user[i].actions == ("cut_knife_gripper",)
        assert "cut_knife_gripper" in user[i].best and user[i].kinds == ("best",)
        assert "cut_knife_gripper" not in base[i].actions
    for i, (b, u) in enumerate(zip(base, user, strict=True)):
        if i not in cut:  # the other subgoals' rewards did not change, nor their decisions
            assert b == u


def test_small_food_run_counts_undecided_apart(models):
    with pytest.warns(UserWarning, match=r"task 'food' meets each object on its 4 subgoals "
                                         r"in turn, so 8 of its \d+ trials cover only the "
                                         r"first 2 of \d+ objects"):
        res = run_task("food", strategies=["greedy", "random"], trials=8, seed=0,
                       models=models, workers=2, progress=False, oracle=False)
    for name in res.strategies:
        recs = res.records[name]
        assert len(recs) == 8 and all(len(r.actions) <= 3 for r in recs)
        # the first pass meets the data set's own held-out objects, four subgoals each
        assert [r.instance_id for r in recs[:4]] == [models.test_instances[0].instance_id] * 4
        assert [r.subgoal for r in recs[:4]] == ["cut", "split", "flip", "move"]
        for r in recs:
            assert (r.result == "undecided") == (not r.acted)
        d = res.to_dict()["strategies"][name]
        assert d["ci95_of"] == "failure_rate"
        assert d["success_rate"] + d["failure_rate"] + d["undecided_rate"] == pytest.approx(1)


def test_a_planner_that_stops_ends_the_trial_without_a_task_action(models, tmp_path):
    # not acting worth more than any reward: the lookahead stops at once; food counts that
    # apart as undecided, salad as a failure
    opts = {"mc": {"no_act_value": 5.0, "n_samples": 50, "n_obs": 2}}
    food = run_task("food", strategies=["mc"], trials=4, seed=0, models=models,
                    planner_options=opts, workers=1, progress=False, out=tmp_path / "run",
                    oracle=False)
    for r in food.records["mc"]:
        assert r.actions == () and r.result == "undecided"
        assert r.reason.startswith("stopped after 0 probes")
    d = food.to_dict()["strategies"]["mc"]
    assert d["undecided_rate"] == 1.0 and d["best_rate"] == 0.0
    assert food.steps("mc") == [{"info": 1.0, "best": 0.0, "other": 0.0}] * 3
    assert "undecided" in str(food)
    run = load_run(tmp_path / "run")  # the run directory reads back, stops included
    assert [r.actions for r in run.records] == [()] * 4
    cfg = json.loads((tmp_path / "run" / "config.json").read_text())
    assert cfg["options"]["derived_planner_options"] == {
        "mc": {"max_steps": 3, "no_act_value": 5.0}}
    salad = run_task("salad", strategies=["mc"], trials=2, seed=0, models=models,
                     planner_options=opts, workers=1, progress=False, oracle=False)
    assert [r.result for r in salad.records["mc"]] == ["failure"] * 2


def test_the_ceiling_tries_every_task_action_on_the_runs_objects(models):
    ceiling = task_ceiling("salad", trials=3, models=models, progress=False)
    run = run_task("salad", strategies=["greedy"], trials=3, seed=0, models=models,
                   workers=1, progress=False)
    assert ceiling.trials == 3 and 0 <= ceiling.best_success <= ceiling.any_success <= 3
    table = RewardTable.load("expert")
    for row, rec in zip(ceiling.per_trial, run.records["greedy"], strict=True):
        assert (row["category"], row["subgoal"]) == (rec.category, rec.subgoal)
        assert row["best"] == rec.best  # the same objects as the run
        assert set(row["works"]) <= set(table.actions_for(row["subgoal"]))
    assert "undamaged objects" in str(ceiling)


def test_calibration_on_training_beliefs_writes_a_table_the_runner_accepts(models, cache,
                                                                            tmp_path):
    from beliefplan.experiment.calibration import calibration_samples
    from beliefplan.rewards.calibrate import calibrate

    samples = calibration_samples(models, SMALL, cache_dir=cache, n_samples=100)
    assert len(samples) > 30 and all(s.shape == (100, 6) for s in samples)
    out = calibrate(RewardTable.load("expert"), samples, threshold=0.2)
    assert out.agreement >= out.agreement_before
    path = out.save(tmp_path / "calibrated.json")
    result = run_task("salad", strategies=["greedy"], trials=4, seed=0, rewards=str(path),
                      models=models, workers=1, progress=False, oracle=False)
    assert len(result.records["greedy"]) == 4


def test_monte_carlo_planner_probes_on_a_cost_only_table(models, tmp_path):
    table = RewardTable.load("expert")
    for a in table.info_actions:
        table = table.with_rewards(a, np.full(len(table.categories), -0.05))
    path = table.save(tmp_path / "cost_only.json")
    result = run_task("salad", strategies=["greedy", "mc", "pouct"], trials=6, seed=0,
                      rewards=str(path), models=models, workers=2, progress=False,
                      oracle=False)
    first = {s: [r.kinds[0] for r in recs] for s, recs in result.records.items()}
    assert "info" not in first["greedy"]  # probing only costs: greedy never looks
    assert first["mc"].count("info") >= 3  # lookahead sees what a probe is worth
    # the tree search runs in the same trials, over the perceiver's own errors and the
    # task's step limit (derived by the runner as for mc), and it probes too
    assert first["pouct"].count("info") >= 2
    assert all(len(r.actions) <= 6 and r.acted for r in result.records["pouct"])


@pytest.mark.parametrize("strategy", ["greedy", "mc"])
def test_an_agent_driven_by_recordings_makes_the_runs_decisions(models, salad, mc_salad,
                                                                strategy):
    # the robot loop without the runner: the same models, table, planner settings, decision
    # stream and recordings give the actions each trial of the run took
    from beliefplan import Agent
    from beliefplan.experiment.trials import make_trials, trial_streams
    from beliefplan.sim import Kitchen
    from beliefplan.tasks import load_task

    spec = load_task("salad")
    # every greedy trial; mc's first six (a trial's draws depend on its index alone)
    records = (salad.records["greedy"] if strategy == "greedy"
               else mc_salad.records["mc"][:6])
    trials = make_trials(spec, len(records), 0, models.test_instances)
    probes = 0
    with Kitchen(seed=models.kitchen_seed) as kitchen:
        for trial, rec in zip(trials, records, strict=True):
            obj = kitchen.sample_object(trial.category,
                                        rng=np.random.default_rng(trial.object_seed))
            if trial.instance_id is not None:
                obj.instance_id = trial.instance_id
            probe_rngs, rng = trial_streams(0, trial.index, spec.max_steps)
            agent = Agent(models, "expert", strategy, subgoal=trial.subgoal,
                          max_steps=spec.max_steps, rng=rng, no_task_action="failure")
            while (action := agent.next_action()) in agent.info_actions:
                agent.observe(kitchen.probe(obj, action, rng=probe_rngs[len(agent.history)]))
                probes += 1
            assert tuple(agent.actions) == rec.actions, trial
            assert agent.decision == (rec.actions[-1] if rec.acted else None)
            text = agent.explain()
            assert f"subgoal {trial.subgoal!r}" in text and "expected rewards:" in text
    assert probes >= len(records)  # the comparison covered probes, not only first steps


def test_an_agent_refuses_what_it_cannot_use(models):
    from beliefplan import Agent
    from beliefplan.errors import InvalidInputError, UnknownNameError

    with pytest.raises(UnknownNameError, match="unknown subgoal 'peel'"):
        Agent(models, "expert", subgoal="peel")
    with pytest.raises(InvalidInputError, match="models must be FittedModels"):
        Agent(object(), "expert", subgoal="cut")
    agent = Agent(models, "expert", subgoal="cut", rng=1)
    with pytest.raises(InvalidInputError, match="observe takes a HapticRecording"):
        agent.observe("a probe")
