"""Scenario: the paper's robot (``--robot pr2``) and the difficulty axis through a whole run.

A small data set of four categories (two info actions) recorded by the PR2 at twice the
within-category spread trains the regressors and the haptic categories once for the module;
a short salad then runs in a PR2 kitchen, is recorded, resumed and refused where its robot
does not match.
"""

import json
import warnings

import numpy as np
import pytest

from beliefplan.cli import main
from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR
from beliefplan.experiment.models import check_models_robot, with_catalog, with_conditions
from beliefplan.experiment.runner import fit_models, resume_run, run_task
from beliefplan.sim.food.catalogs import Catalog
from beliefplan.sim.robots import Robot, difficulty_level

#: Whole scenarios in the kitchen: the development loop (``-m "not slow"``) leaves them to CI.
pytestmark = pytest.mark.slow

CATS = ("tomato", "cucumber", "bread", "cream_cheese")
FIT = {**LINEAR, "nu_grid": [0.5], "C_grid": [0.01, 0.1], "cv": 2}


@pytest.fixture(scope="module")
def small():
    return DatasetConfig(n_probes=48, n_instances=24, categories=CATS, actions=("cut", "bend"),
                         seed=2, robot="pr2", variability=2.0)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("robot-cache")


@pytest.fixture(scope="module")
def models(small, cache):
    return fit_models(small, cache_dir=cache, workers=2, progress=False, perception=FIT)


def test_the_setting_resolves_into_the_robot_and_the_catalog(small):
    cfg = small.resolved()
    assert cfg.robot == Robot("pr2") and cfg.catalog == Catalog.builtin().with_variability(2)
    assert cfg.sensor_noise is None and cfg.variability is None
    assert "robot" not in cfg.to_dict() and cfg.robot_dict == {"name": "pr2",
                                                               "sensor_noise": 1.0}
    # the default robot and multipliers named out loud keep the data set's key
    plain = DatasetConfig(n_probes=48, n_instances=24, categories=CATS, seed=2)
    named = DatasetConfig(n_probes=48, n_instances=24, categories=CATS, seed=2,
                          robot="panda", sensor_noise=1.0, variability=1.0)
    assert plain.key() == named.key()
    keys = {plain.key(), small.key(),
            DatasetConfig(n_probes=48, n_instances=24, categories=CATS, seed=2,
                          robot="pr2").key(),
            DatasetConfig(n_probes=48, n_instances=24, categories=CATS, seed=2,
                          sensor_noise=2.0).key()}
    assert len(keys) == 4


def test_with_conditions_leaves_a_run_without_them_alone():
    assert with_conditions(None) == (None, Catalog.builtin())
    ds, catalog = with_conditions(None, robot="pr2", sensor_noise=3, variability=0.5)
    assert ds.robot == Robot("pr2", 3) and catalog.variability == 0.5 and ds.catalog == catalog
    assert ds.n_probes == DatasetConfig().n_probes  # the backend's default data set
    # a robot by name keeps the data set's own noise; a level sets both multipliers
    ds, _ = with_conditions(DatasetConfig(sensor_noise=2.0), robot="pr2")
    assert ds.robot == Robot("pr2", 2.0)
    for level in ("d90", "d80", "d70"):
        ds, catalog = with_conditions(None, difficulty=level)
        s = difficulty_level(level)
        assert Robot.coerce(ds.robot) == Robot("panda", s) and catalog.variability == s
    assert difficulty_level("d90") == 1.0  # the default kitchen names 89.8 % (seed 0)
    assert with_conditions(None, difficulty="d90")[1].is_builtin
    with pytest.raises(UnknownNameError, match="unknown robot"):
        with_conditions(None, robot="atlas")
    with pytest.raises(UnknownNameError, match="difficulty level"):
        with_conditions(None, difficulty="d10")
    with pytest.raises(InvalidInputError, match="dataset must be a DatasetConfig"):
        with_conditions("salad", robot="pr2")


def test_a_user_catalog_takes_a_variability_and_a_conflicting_one_is_refused():
    user = Catalog.from_dict({"categories": {"cheddar": {"replace": True,
                                                         "size": [0.03, 0.04]}}})
    cfg = DatasetConfig(catalog=user, variability=2.0)
    ds, catalog = with_conditions(cfg, robot="pr2")
    assert catalog == user.with_variability(2.0) and ds.catalog == catalog
    assert with_catalog(cfg, user.with_variability(2.0)).resolved() == cfg.resolved()
    with pytest.raises(InvalidInputError, match="give one of them"):
        with_conditions(DatasetConfig(catalog=user), catalog=Catalog.builtin(), robot="pr2")


def test_a_bad_setting_leaves_no_run_directory(tmp_path):
    for kw in ({"robot": "atlas"}, {"sensor_noise": -1}, {"difficulty": "d5"},
               {"probe_damage": "torn"}):
        out = tmp_path / "run"
        with pytest.raises((InvalidInputError, UnknownNameError)):
            run_task("salad", trials=1, out=out, progress=False, **kw)
        assert not out.exists(), kw


def test_the_data_set_is_recorded_by_the_pr2_and_comes_back_with_it(small, cache, models):
    ds = load_or_generate(small, cache_dir=cache, workers=2, progress=False)
    assert ds.config.robot == Robot("pr2") and ds.config.catalog.variability == 2.0
    assert all(r.meta["robot"] == {"name": "pr2", "sensor_noise": 1.0} for r in ds.recordings)
    # twice the spread: instances lie about twice as far from their labels as at x1
    spread = np.abs(ds.y_true - ds.y).mean()
    assert 0.05 < spread < 0.2
    assert models.robot == Robot("pr2")


def test_a_salad_runs_in_a_pr2_kitchen_and_resumes(small, cache, models, tmp_path):
    out = tmp_path / "run"
    kw = dict(workers=1, progress=False, cache_dir=cache)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        first = run_task("salad", strategies=["greedy", "svr-nn"], trials=6, seed=0,
                         dataset=small, perception=FIT, out=out, oracle=False, **kw)
        cfg = json.loads((out / "config.json").read_text())
        assert cfg["options"]["robot"] == {"name": "pr2", "sensor_noise": 1.0}
        assert cfg["options"]["catalog"]["variability"] == 2.0
        assert cfg["options"]["models_key"] == models.key
        lines = (out / "trials.jsonl").read_text().splitlines(keepends=True)
        (out / "trials.jsonl").write_text("".join(lines[:3]))
        again = resume_run(out, **kw)
    assert again.records == first.records
    for s in ("greedy", "svr-nn"):
        assert len(first.records[s]) == 6
        assert all(r.result in ("success", "failure", "undecided") for r in first.records[s])
    # the same run from the models themselves: the trials sense with the models' robot
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        same = run_task("salad", strategies=["greedy", "svr-nn"], trials=6, seed=0,
                        models=models, oracle=False, catalog=small.resolved().catalog,
                        robot="pr2", workers=1, progress=False)
    assert same.records == first.records


def test_models_of_another_robot_are_refused(models):
    with pytest.raises(InvalidInputError, match=r"fitted on recordings of Robot\('pr2'"):
        check_models_robot(models, Robot("panda"))
    with pytest.raises(InvalidInputError, match="sensor_noise=2"):
        run_task("salad", trials=1, models=models, robot="pr2", sensor_noise=2,
                 variability=2.0, progress=False)


def test_the_command_line_refuses_a_bad_robot_or_multiplier_in_one_line(tmp_path, capsys,
                                                                        monkeypatch):
    monkeypatch.chdir(tmp_path)
    for argv, words in ((["run", "salad", "--robot", "atlas"], "invalid choice: 'atlas'"),
                        (["run", "salad", "--sensor-noise", "nan"], "[0, 100]"),
                        (["perception", "--variability", "101"], "[0, 100]"),
                        (["learn-rewards", "--out", "t.json", "--difficulty", "d5"],
                         "invalid choice: 'd5'")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
        assert words in capsys.readouterr().err
    assert main(["run", "--resume", str(tmp_path), "--robot", "pr2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--robot" in err[0] and "recorded run" in err[0]
    assert list(tmp_path.iterdir()) == []  # nothing written
