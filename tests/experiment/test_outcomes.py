"""The kitchen's outcome matrix and learn-rewards, on a few training instances."""

import json

import numpy as np
import pytest
from small_kitchen import small_config, small_fit

from beliefplan import Agent
from beliefplan.cli import main
from beliefplan.envs.food_probe import FoodProbeEnv
from beliefplan.errors import InvalidInputError
from beliefplan.experiment.models import fit_models
from beliefplan.experiment.outcomes import (
    collect_outcomes,
    collect_probe_damage,
    learn_rewards,
    training_extents,
)
from beliefplan.experiment.runner import resume_run, run_task
from beliefplan.experiment.trials import SPOILED_REASON, Trial, oracle_row
from beliefplan.planning import make
from beliefplan.rewards import RewardTable
from beliefplan.sim.food.catalog import category_names

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

# the configuration conftest fits once per session (small_models)
SMALL = small_config()
FIT = small_fit()


@pytest.fixture(scope="module")
def cache(small_cache):
    return small_cache  # shared with the other modules that fit SMALL (conftest)


@pytest.fixture(scope="module")
def outcomes(cache):
    return collect_outcomes(SMALL, per_category=2, workers=2, cache_dir=cache,
                            progress=False)


def test_matrix_covers_every_training_category_and_task_action(outcomes, cache):
    train = category_names(include_unseen=False)
    assert set(outcomes.categories) == set(train) and len(outcomes.categories) == 22
    m = outcomes.matrix()
    for c in train:
        assert set(m[c]) == set(outcomes.actions) and len(outcomes.actions) == 10
        for cell in m[c].values():
            assert cell["n"] == 2 and cell["success_rate"] in (0.0, 0.5, 1.0)
            assert (cell["commonest_failure"] is None) == (cell["success_rate"] == 1.0)
    # the kitchen's physics, as the expert table's notes say: a tomato rolls off a spatula,
    # a gripper cannot tear an apple apart, a knife pushed straight down squashes bread
    assert m["tomato"]["flip_spatula"]["success_rate"] == 0.0
    assert "rolls off" in m["tomato"]["flip_spatula"]["commonest_failure"]
    assert m["apple"]["split_hands"]["success_rate"] == 0.0
    assert m["bread"]["cut_knife_fork"]["success_rate"] == 0.0
    assert "#" in m["tomato"]["flip_spatula"]["commonest_failure"]  # figures masked
    # cached: the same executions again, without the kitchen
    again = collect_outcomes(SMALL, per_category=2, workers=1, cache_dir=cache,
                             progress=False)
    assert np.array_equal(again.success, outcomes.success)
    assert again.reasons == outcomes.reasons
    assert "commonest failure" in outcomes.format_matrix()


def test_learned_table_runs_and_respects_held_out_categories(outcomes, cache, tmp_path):
    path = tmp_path / "learned.json"
    table = learn_rewards(dataset=SMALL, per_category=2, out=path, cache_dir=cache,
                          progress=False)
    assert RewardTable.load(path).to_dict() == table.to_dict()
    assert set(table.categories) == set(category_names(include_unseen=False))
    m = outcomes.matrix()
    # the model follows the kitchen: where an action failed on both instances its reward
    # on that category is negative, where it worked on both positive -- bar a few cells
    # the smooth model carries over from a close neighbour (peeled banana near banana)
    agree, cells = 0, 0
    for c in table.categories:
        for a in outcomes.actions:
            r = table.rewards[table.action_index(a), table.category_index(c)]
            rate = m[c][a]["success_rate"]
            if rate in (0.0, 1.0):
                cells += 1
                agree += (r > 0) == (rate == 1.0)
    assert cells >= 90 and agree / cells >= 0.9, (agree, cells)
    held = learn_rewards(dataset=SMALL, per_category=2, unseen=["bread"], cache_dir=cache,
                         progress=False)
    assert "bread" not in held.categories and "bread" not in held.learned_from
    # a run that holds bread out refuses a table learned from bread's outcomes ...
    with pytest.raises(InvalidInputError, match="learned from the outcomes of bread"):
        run_task("salad", trials=2, rewards=path, unseen=["bread"], dataset=SMALL,
                 perception=FIT, cache_dir=cache, workers=2, progress=False)
    # ... and runs with one learned without it
    held_path = held.save(tmp_path / "held.json")
    res = run_task("salad", trials=3, strategies=["greedy"], rewards=held_path,
                   unseen=["bread"], dataset=SMALL, perception=FIT, cache_dir=cache,
                   workers=2, progress=False, oracle=False)
    assert res.unseen == ("bread",) and res.counts("greedy")["trials"] == 3


def test_cli_learn_rewards_writes_a_table(outcomes, cache, tmp_path, capsys, monkeypatch):
    # the CLI learns on the default data set's instances; point it at SMALL's cache entry
    import beliefplan.experiment.outcomes as oc

    monkeypatch.setattr(oc, "collect_outcomes", lambda *a, **k: outcomes)
    out = tmp_path / "t.json"
    assert main(["learn-rewards", "--out", str(out), "--unseen", "bread", "--json",
                 "--cache-dir", str(cache)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["unseen"] == ["bread"] and "bread" not in info["categories"]
    assert RewardTable.load(out).learned_from == tuple(info["categories"])


def test_an_instance_table_runs_records_its_models_and_resumes(outcomes, cache, tmp_path):
    # learn-rewards --instance, and a food run over instances (--labels instance)
    table = learn_rewards(dataset=SMALL, per_category=2, cache_dir=cache, progress=False,
                          instance=True)
    plain = learn_rewards(dataset=SMALL, per_category=2, cache_dir=cache, progress=False)
    assert np.allclose(table.rewards, plain.rewards, atol=1e-4)  # the same fits
    assert set(table.outcomes.actions) == set(table.task_actions)
    out = tmp_path / "run"
    res = run_task("food", trials=4, strategies=["greedy", "mc"], rewards=table,
                   dataset=SMALL, perception={**FIT, "labels": "instance"}, cache_dir=cache,
                   workers=2, progress=False, out=out, oracle=False)
    config = json.loads((out / "config.json").read_text())
    assert config["options"]["perception"]["labels"] == "instance"
    assert RewardTable.from_dict(config["reward_table"]).outcomes is not None
    # the models travel as data: a resumed run rebuilds them and decides alike
    again = resume_run(out, workers=1, cache_dir=cache, progress=False)
    def decisions(result):
        return {s: [(r.actions, r.result) for r in recs] for s, recs in result.records.items()}

    assert decisions(again) == decisions(res) and len(decisions(res)["mc"]) == 4


def test_an_extent_table_sees_each_object_and_resumes(outcomes, cache, kitchen, tmp_path):
    # learn_rewards(extent=True): the models also read the camera's look at each object
    table = learn_rewards(dataset=SMALL, per_category=2, cache_dir=cache, progress=False,
                          instance=True, extent=True)
    plain = learn_rewards(dataset=SMALL, per_category=2, cache_dir=cache, progress=False,
                          instance=True)
    assert table.reads_extent and np.array_equal(table.rewards, plain.rewards)
    seen = training_extents(SMALL, collect_outcomes(SMALL, per_category=2, cache_dir=cache,
                                                    progress=False), 2)
    assert np.array_equal(np.array(table.outcomes.extent), seen)
    # the widths and height of the kitchen's foods: 1 to 25 cm, the narrow width first
    assert seen.shape == (len(seen), 3) and np.all((seen > 0.01) & (seen < 0.25))
    assert np.all(seen[:, 0] <= seen[:, 1] + 0.01)
    with pytest.raises(InvalidInputError, match="extent=True needs instance=True"):
        learn_rewards(dataset=SMALL, per_category=2, cache_dir=cache, progress=False,
                      extent=True)
    out = tmp_path / "run"
    res = run_task("food", trials=4, strategies=["mc-safe", "greedy"], rewards=table,
                   dataset=SMALL, perception={**FIT, "labels": "instance"}, cache_dir=cache,
                   workers=2, progress=False, out=out, oracle=False)
    config = json.loads((out / "config.json").read_text())
    assert RewardTable.from_dict(config["reward_table"]).reads_extent
    again = resume_run(out, workers=1, cache_dir=cache, progress=False)
    assert ({s: [(r.actions, r.result) for r in recs] for s, recs in again.records.items()}
            == {s: [(r.actions, r.result) for r in recs] for s, recs in res.records.items()})
    # an Agent on a robot of one's own is told the object's extent by its camera
    models = fit_models(SMALL, perception={**FIT, "labels": "instance"}, cache_dir=cache,
                        progress=False)
    with pytest.raises(InvalidInputError, match=r"reads the object's measured extent: pass "
                                                r"extent="):
        Agent(models, table, "greedy", "cut")
    agent = Agent(models, table, "greedy", "cut", extent=[0.07, 0.08, 0.07])
    assert np.array_equal(agent.table.seen_extent, [0.07, 0.08, 0.07])
    assert np.array_equal(agent.planner.table.seen_extent, [0.07, 0.08, 0.07])
    assert agent.next_action() in agent.table.actions
    # the oracle reads the table at a category it has no column for (tofu) at the look
    row = oracle_row(kitchen, table, Trial(0, "tofu", "cut", 5, None), seed=1)
    assert row["best"] and set(row["works"]) <= set(table.actions_for("cut"))
    # a table read at one object's extent is that object's alone
    with pytest.raises(InvalidInputError, match=r"rewards: .* read at one object's extent"):
        run_task("food", trials=1, strategies=["greedy"], rewards=table.seeing(
            [0.07, 0.08, 0.07]), dataset=SMALL, perception={**FIT, "labels": "instance"},
            cache_dir=cache, progress=False, oracle=False)
    with pytest.raises(InvalidInputError, match=r"rewards: .* which the environment does "
                                                r"not observe"):
        FoodProbeEnv(rewards=table)


@pytest.fixture(scope="module")
def damage(cache):
    return collect_probe_damage(SMALL, workers=2, cache_dir=cache, progress=False)


def test_probe_damage_follows_the_kitchens_physics(damage, cache):
    train = category_names(include_unseen=False)
    assert set(damage.categories) == set(train)
    assert damage.actions == ("pierce", "split", "bend", "cut")
    assert damage.reached.shape == (len(damage.categories), 4, len(damage.subgoals))
    rates = damage.rates()
    # two forks tear a tomato and an apple apart, and bending snaps a cucumber: the object
    # is in pieces, so its cut and split are already done; a fork's pierce tears nothing
    for s in ("cut", "split"):
        assert rates[s]["split"]["tomato"] == 1.0 and rates[s]["split"]["apple"] == 1.0
        assert rates[s]["bend"]["cucumber"] == 1.0
        assert all(v == 0.0 for v in rates[s]["pierce"].values())
        assert rates[s]["split"]["bread"] == 0.0 and rates[s]["bend"]["bread"] == 0.0
    # pieces do not flip or move themselves: no probe reaches those subgoals
    assert not damage.reached[:, :, [damage.subgoals.index("flip"),
                                     damage.subgoals.index("move")]].any()
    table = RewardTable.load("expert")
    p = damage.probabilities(table.prototypes, table.categories)
    assert set(p) == {"cut", "split"} and set(p["cut"]) == set(damage.actions)
    assert p["cut"]["split"]["tomato"] > 0.8 and p["cut"]["split"]["bread"] < 0.2
    assert max(p["cut"]["pierce"].values()) < 0.05  # never seen: Laplace's 1 / (n + 2)
    # cached, and the held-out categories can be left out
    again = collect_probe_damage(SMALL, workers=1, cache_dir=cache, progress=False)
    assert np.array_equal(again.reached, damage.reached)
    assert "tomato" not in damage.without(["tomato"]).categories


def test_damage_aware_planners_plan_as_the_blind_ones_where_probes_reach(damage, cache,
                                                                         tmp_path):
    kw = dict(trials=8, strategies=["greedy", "greedy-safe"], dataset=SMALL, perception=FIT,
              cache_dir=cache, workers=2, progress=False, oracle=False)
    reaches = run_task("salad", **kw)
    a, b = reaches.records["greedy"], reaches.records["greedy-safe"]
    assert [r.actions for r in a] == [r.actions for r in b]
    out = tmp_path / "spoils"
    spoils = run_task("salad", probe_damage="spoils", out=out, **kw)
    safe = spoils.records["greedy-safe"]
    # the run records the price of its probes, and a resumed run prices them the same
    cfg = json.loads((out / "config.json").read_text())
    assert len(cfg["options"]["derived_planner_options"]["greedy-safe"]["probe_damage"]) == 16
    log = out / "trials.jsonl"
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:3]))
    again = resume_run(out, workers=2, progress=False, cache_dir=cache)
    assert again.records == spoils.records
    # where the blind planner tore the object with a probe, the safe one probed otherwise
    torn = [i for i, r in enumerate(spoils.records["greedy"]) if r.reason == SPOILED_REASON]
    assert torn, "the blind greedy spoils none of these trials: pick others"
    assert all(safe[i].actions != spoils.records["greedy"][i].actions for i in torn)
    assert sum(r.reason == SPOILED_REASON for r in safe) < len(torn)


def test_the_tree_search_gets_the_damage_only_under_spoils(damage, cache, tmp_path):
    small = {"simulations": 200, "n_samples": 60, "n_obs": 3}
    kw = dict(trials=4, strategies=["pouct", "pouct-safe"], dataset=SMALL, perception=FIT,
              cache_dir=cache, workers=2, progress=False, oracle=False,
              planner_options={"pouct": small, "pouct-safe": small})
    reaches = run_task("salad", **kw)
    assert ([r.actions for r in reaches.records["pouct"]]
            == [r.actions for r in reaches.records["pouct-safe"]])
    out = tmp_path / "spoils"
    run_task("salad", probe_damage="spoils", out=out, **kw)
    derived = json.loads((out / "config.json").read_text())["options"][
        "derived_planner_options"]
    assert "probe_damage" in derived["pouct-safe"] and "probe_damage" not in derived["pouct"]


def test_probe_damage_covers_only_what_the_planners_table_keeps(damage, cache):
    from beliefplan.experiment.prepare import _probe_damage

    data = RewardTable.load("expert").to_dict()
    del data["actions"]["split"]  # as for a perceiver fitted without the split probe
    for a in [a for a, v in data["actions"].items() if v["subgoal"] == "split"]:
        del data["actions"][a]  # and a table without the split subgoal
    table = RewardTable.from_dict(data)
    probs = _probe_damage(SMALL, FIT, None, (), table, None, workers=2, cache_dir=cache,
                          progress=False)
    assert set(probs) == {"cut"} and set(probs["cut"]) == {"pierce", "bend", "cut"}
    assert make("greedy-safe", table, probe_damage=probs)._damage["cut"].any()
