"""RunConfig: a run's settings checked once, as plain data, and the part a resume compares."""

import json

import pytest

import beliefplan
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.config import DEFAULT_STRATEGIES, RunConfig
from beliefplan.experiment.recorded import RESUME_KEYS, decisive
from beliefplan.rewards import RewardTable
from beliefplan.sim.faults import Faults
from beliefplan.tasks import load_task


def test_defaults_and_coercions():
    cfg = RunConfig()
    assert (cfg.task, cfg.strategies, cfg.seed_list, cfg.rewards) == (
        "salad", DEFAULT_STRATEGIES, [0], "expert")
    assert cfg.faults == Faults() and cfg.planner_options == {} and cfg.unseen == ()
    cfg = RunConfig("food", strategies=" greedy , random", seeds="3-5,9", unseen="apple,tofu",
                    planner_options={"greedy": {"n_samples": 10}})
    assert cfg.strategies == ("greedy", "random") and cfg.seeds == (3, 4, 5, 9)
    assert cfg.seed_list == [3, 4, 5, 9] and cfg.unseen == ("apple", "tofu")
    assert RunConfig(unseen={"apple"}).unseen == ("apple",)  # any iterable, as before
    # the runner's defaults under the user's options
    assert cfg.planner_settings() == {"greedy": {"max_info_uses": 1, "n_samples": 10},
                                      "random": {}}
    assert RunConfig(seed=7).seed_list == [7]
    assert beliefplan.RunConfig is RunConfig


@pytest.mark.parametrize("kw, error, match", [
    ({"seed": 1, "seeds": [2]}, InvalidInputError, "give seed or seeds, not both"),
    ({"seed": -1}, InvalidInputError, "seed must be an integer >= 0; got -1"),
    ({"seeds": "3-1"}, InvalidInputError, "written backwards"),
    ({"trials": 0}, InvalidInputError, r"trials must be an integer in \[1, 100000\]; got 0"),
    ({"max_steps": 2.0}, InvalidInputError, "max_steps must be an integer"),
    ({"strategies": "greedy,nope"}, UnknownNameError, "nope"),
    ({"strategies": []}, InvalidInputError, "strategies is empty"),
    ({"planner_options": {"mc": {}}}, UnknownNameError, "'mc'"),
    ({"planner_options": {"greedy": 3}}, InvalidInputError,
     r"planner_options\['greedy'\] must be a mapping"),
    ({"oracle": 1}, InvalidInputError, "oracle must be True or False; got 1"),
    ({"probe_damage": "maybe"}, UnknownNameError, "maybe"),
    ({"faults": 3}, InvalidInputError, "faults must be None, a Faults or a mapping"),
    ({"unseen": [1]}, InvalidInputError, "unseen must be category names"),
    ({"unseen": 3}, InvalidInputError, "unseen must be category names; got 3"),
    ({"task": None}, InvalidInputError, "task must be a task name"),
])
def test_each_bad_setting_is_named(kw, error, match):
    with pytest.raises(error, match=match):
        RunConfig(**kw)


def test_to_dict_is_json_and_from_dict_rebuilds_it(tmp_path):
    cfg = RunConfig("food", strategies="greedy,mc", seeds=[1, 2], trials=8, max_steps=4,
                    planner_options={"mc": {"n_samples": 50}}, faults={"tool_slip": 0.1},
                    unseen=["apple"], oracle=False, robot="pr2", sensor_noise=2.0,
                    probe_damage="spoils")
    data = json.loads(json.dumps(cfg.to_dict()))
    assert data["seeds"] == [1, 2] and data["faults"]["tool_slip"] == 0.1
    assert RunConfig.from_dict(data) == cfg
    # objects travel as their content
    table, spec = RewardTable.load("expert"), load_task("salad")
    cfg = RunConfig(spec, rewards=table, strategies="greedy")
    back = RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back.rewards.to_dict() == table.to_dict()
    assert (back.task.name, back.task.trials) == (spec.name, spec.trials)
    with pytest.raises(UnknownNameError, match="colour"):
        RunConfig.from_dict({"colour": "red"}, source="settings.json")
    with pytest.raises(InvalidInputError, match=r"greedy\.x must be built of numbers"):
        RunConfig(strategies="greedy", planner_options={"greedy": {"x": object()}}).to_dict()


def test_resolved_folds_the_conditions_into_the_data_set():
    from beliefplan.sim.robots import Robot, difficulty_level

    cfg = RunConfig(robot="panda", difficulty="d80").resolved()
    assert (cfg.sensor_noise, cfg.variability, cfg.difficulty) == (None, None, None)
    level = difficulty_level("d80", "panda")
    assert cfg.dataset.robot == Robot("panda", level) and cfg.robot == cfg.dataset.robot
    assert cfg.catalog.key != RunConfig().resolved().catalog.key  # the level's spread
    pr2 = RunConfig(robot="pr2", sensor_noise=2.0).resolved()
    assert pr2.dataset.robot == Robot("pr2", 2.0) and pr2.catalog.is_builtin
    plain = RunConfig().resolved()
    assert plain.dataset is None and plain.robot is None and plain.catalog.is_builtin


def test_decisive_names_what_a_resume_compares():
    config = {"task": "salad", "seed": 0, "trials": 3, "strategies": ["greedy"],
              "max_steps": 6, "reward_table": {"name": "t"}, "components": {"means": []},
              "created": "today", "versions": {"numpy": "1"},
              "options": {"rule": "bayes", "prior": "uniform", "planner_options": {}}}
    got = decisive(config)
    assert list(got) == [*RESUME_KEYS, "sha256"] and got["options.rule"] == "bayes"
    assert got["options.catalog"] is None  # absent keys compare as None
    # when and with what the run was made does not decide its trials; its seed does
    later = {**config, "created": "tomorrow", "versions": {"numpy": "2"}}
    assert decisive(later)["sha256"] == got["sha256"]
    assert decisive({**config, "seed": 1})["sha256"] != got["sha256"]
    deeper = {**config, "options": {**config["options"], "prior": "counts"}}
    assert decisive(deeper)["sha256"] != got["sha256"]


def test_the_digest_keeps_order_and_a_setting_added_later_at_its_default_matches():
    from beliefplan.experiment.config import settings_digest
    from beliefplan.experiment.recorded import same_settings

    table = RewardTable.load("expert")
    cfg = RunConfig("salad", rewards=table, strategies="greedy", seed=2)
    data = cfg.to_dict()
    # the table's content keeps its order (its subgoals are ordered), so the digest reads it
    assert data["rewards"]["table"] == table.to_dict()
    assert list(json.loads(json.dumps(data))["rewards"]["table"]) == list(table.to_dict())
    assert cfg.digest() == settings_digest(json.loads(json.dumps(data)))
    shuffled = {**data, "rewards": {"table": dict(reversed(list(table.to_dict().items())))}}
    assert settings_digest(shuffled) != cfg.digest()
    # a record made before a setting existed still matches while that setting is at its
    # default, not once it is set
    record = {k: v for k, v in data.items() if k != "oracle"}
    config = {"settings": record, "settings_sha256": settings_digest(record)}
    assert same_settings(data, config)
    assert not same_settings({**data, "oracle": False}, config)
    assert not same_settings({**data, "seed": 3}, config)
    assert not same_settings({k: v for k, v in data.items() if k != "seed"}, config)
    assert not same_settings(None, config)


def test_resolved_settings_and_data_sets_round_trip_through_json(tmp_path):
    import dataclasses

    from beliefplan.data.dataset import DatasetConfig

    for cfg in (RunConfig().resolved(), RunConfig(robot="pr2", sensor_noise=2.0).resolved(),
                RunConfig(dataset=DatasetConfig(n_probes=60, n_instances=30, variability=2.0,
                                                sensor_noise=1.5, seed=4))):
        back = RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
        assert back.to_dict() == cfg.to_dict()
        if cfg.dataset is not None:  # every field of the data set, so its key too
            assert dataclasses.asdict(back.dataset) == dataclasses.asdict(cfg.dataset)
            assert back.dataset.resolved().key() == cfg.dataset.resolved().key()
    # a spec naming a user's food travels with the catalog file that defines it
    from pathlib import Path

    examples = Path(__file__).resolve().parents[2] / "docs" / "examples"
    catalog = examples / "soft_cheese.json"
    spec = load_task(examples / "soft_cheese_task.json", catalog=catalog)
    cfg = RunConfig(spec, catalog=catalog, strategies="greedy")
    back = RunConfig.from_dict(json.loads(json.dumps(cfg.to_dict())))
    assert back.task.name == spec.name and back.catalog == str(catalog)
