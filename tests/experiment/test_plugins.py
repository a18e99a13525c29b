"""Planners and perceivers from other packages, or registered in the running process: how a
run records them and how a resume requires them (on the run-directory tests' tiny models)."""

import sys

import numpy as np
import pytest
from tiny_models import FIT, TINY

from beliefplan.cli import main
from beliefplan.experiment.rundir import (
    CONFIG_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    RunDirError,
    read_config,
)
from beliefplan.experiment.runner import fit_models, resume_run, run_task

#: Trial records of the runs below (6 trials x 2 strategies).
N_JOBS = 12


def _last_planner_trials_are_its_decisions(res, table):
    # the plugin probes with the planners' last info action, then acts with the subgoal's
    # last task action: every trial of it shows exactly that
    probe = [a for a in table.info_actions if a in TINY.actions][-1]
    assert len(res.records["last"]) == 6
    for r in res.records["last"]:
        assert tuple(r.actions) == (probe, table.actions_for(r.subgoal)[-1])
        assert r.kinds[0] == "info" and r.kinds[1] in ("best", "other")  # a task action


@pytest.mark.slow
def test_a_plugin_planner_runs_and_a_resume_without_it_says_what_to_install(
        cache, tmp_path, plugin_site, capsys):
    from beliefplan.rewards import RewardTable

    plugin_site.install_planner("beliefplan-last", "0.3", "last", "bp_last_run")
    out = tmp_path / "plugin"
    res = run_task("salad", dataset=TINY, cache_dir=cache, workers=1, progress=False, out=out,
                   strategies="last,random", trials=6, seed=0, **FIT)
    cfg = read_config(out)
    _last_planner_trials_are_its_decisions(res, RewardTable.from_dict(cfg["reward_table"]))
    assert cfg["strategies"] == ["last", "random"]
    assert cfg["options"]["plugins"] == {"planners": {"last": {
        "group": "beliefplan.planners", "entry_point": "bp_last_run:make",
        "distribution": "beliefplan-last", "version": "0.3"}}}
    full_summary = (out / SUMMARY_FILE).read_bytes()
    (out / SUMMARY_FILE).unlink()
    lines = (out / TRIALS_FILE).read_bytes().splitlines(keepends=True)
    (out / TRIALS_FILE).write_bytes(b"".join(lines[:-3]))  # interrupted: 3 trials to go

    plugin_site.uninstall("beliefplan-last")
    assert main(["run", "--resume", str(out), "--cache-dir", str(cache), "--workers", "1",
                 "--json"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"beliefplan: error: planner 'last' recorded in {out / CONFIG_FILE} is not "
        "registered: install the package that provides the 'beliefplan.planners' entry "
        "point 'last' (pip install 'beliefplan-last==0.3'), or register it "
        "(beliefplan.planning.register('last', 'module:attribute')); known: greedy, random")
    assert len((out / TRIALS_FILE).read_bytes().splitlines()) == N_JOBS - 3  # nothing run

    # installed again, the command line resumes it with the plugin's planner
    plugin_site.install_planner("beliefplan-last", "0.3", "last", "bp_last_run")
    assert main(["run", "--resume", str(out), "--cache-dir", str(cache), "--workers", "1",
                 "--json"]) == 0
    capsys.readouterr()
    assert (out / SUMMARY_FILE).read_bytes() == full_summary
    # another version: resumed, with a warning that its decisions may differ
    plugin_site.uninstall("beliefplan-last")
    plugin_site.install_planner("beliefplan-last", "0.4", "last", "bp_last_run")
    (out / SUMMARY_FILE).unlink()
    with pytest.warns(UserWarning, match=r"planner 'last' came from beliefplan-last 0.3 in "
                                         r"the run; now beliefplan-last 0.4"):
        resume_run(out, cache_dir=cache, progress=False)


_PERCEIVER = """
from beliefplan.perception import SVRPerceiver


class MarkedPerceiver(SVRPerceiver):
    '''The linear nu-SVR, as another package might ship a perceiver.'''


def make(nu=0.5, C=0.1, cv=2, n_jobs=1):
    return MarkedPerceiver(kernel="linear", feature_sets="C+D", nu_grid=(nu,), C_grid=(C,),
                           cv=cv, uncertainty="residual", n_jobs=n_jobs)
"""


def _install_marked(site, version):
    site.install("beliefplan-marked", version,
                 {"beliefplan.perceivers": {"marked": "bp_marked:make"}},
                 {"bp_marked": _PERCEIVER})


@pytest.mark.slow
def test_a_plugin_perceiver_is_fitted_cached_recorded_and_required(cache, tmp_path,
                                                                   plugin_site, capsys):
    import sys

    from beliefplan.errors import UnknownNameError
    from beliefplan.experiment.models import perception_backends, perception_settings

    _install_marked(plugin_site, "1.0")
    assert perception_backends() == ("svr", "group-vae", "latent-filter", "marked")
    assert "bp_marked" not in sys.modules  # listed without importing it
    # its settings: the entry point's keyword parameters (n_jobs is the runner's)
    assert perception_settings("marked") == {"backend": "marked", "nu": 0.5, "C": 0.1,
                                             "cv": 2}
    with pytest.raises(UnknownNameError, match=r"perception \(marked\) setting 'gamma'"):
        perception_settings({"backend": "marked", "gamma": 1.0})
    perc = {"backend": "marked", "nu": 0.4}
    out = tmp_path / "marked"
    run_task("salad", dataset=TINY, cache_dir=cache, workers=1, progress=False, out=out,
             strategies="greedy", trials=2, seed=0, perception=perc)
    cfg = read_config(out)
    assert cfg["options"]["perception"] == {"backend": "marked", "nu": 0.4, "C": 0.1, "cv": 2}
    assert cfg["options"]["plugins"] == {"perceivers": {"marked": {
        "group": "beliefplan.perceivers", "entry_point": "bp_marked:make",
        "distribution": "beliefplan-marked", "version": "1.0"}}}
    models = fit_models(TINY, cache_dir=cache, progress=False, perception=perc)  # cached
    assert type(models.perceiver).__name__ == "MarkedPerceiver"
    assert models.perceiver.nu_grid == (0.4,) and models.key == cfg["options"]["models_key"]
    assert (cache / f"models-{models.key}.pkl").is_file()
    built_in = fit_models(TINY, cache_dir=cache, progress=False, **FIT)
    assert built_in.key != models.key

    # another version of the plugin: other models (another key); the run refuses it at once
    plugin_site.uninstall("beliefplan-marked")
    _install_marked(plugin_site, "1.1")
    other = fit_models(TINY, cache_dir=cache, workers=1, progress=False, perception=perc)
    assert other.key != models.key
    (out / SUMMARY_FILE).unlink()
    with pytest.raises(RunDirError, match=r"perceiver came from beliefplan-marked 1.0; "
                                          r"beliefplan-marked 1.1 is installed"):
        resume_run(out, cache_dir=cache, progress=False)

    plugin_site.uninstall("beliefplan-marked")
    assert perception_backends() == ("svr", "group-vae", "latent-filter")
    assert main(["run", "--resume", str(out), "--cache-dir", str(cache)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(
        f"beliefplan: error: perceiver 'marked' recorded in {out / CONFIG_FILE} is not "
        "registered: install the package that provides the 'beliefplan.perceivers' entry "
        "point 'marked' (pip install 'beliefplan-marked==1.0'); known: svr, group-vae, "
        "latent-filter")
    with pytest.raises(SystemExit):  # the command line lists what it knows
        main(["run", "salad", "--perception", "marked"])
    assert "unknown perception backend 'marked'; known: svr, group-vae, latent-filter" in \
        capsys.readouterr().err


def make_registered(nu=0.5, C=0.1, cv=2, n_jobs=1):
    """A perceiver factory of one's own, registered without a package."""
    from beliefplan.perception import SVRPerceiver

    return SVRPerceiver(kernel="linear", feature_sets="C+D", nu_grid=(nu,), C_grid=(C,),
                        cv=cv, uncertainty="residual", n_jobs=n_jobs)


def test_register_perceiver_refuses_what_it_cannot_take():
    from beliefplan import register_perceiver, unregister_perceiver
    from beliefplan.errors import InvalidInputError, UnknownNameError
    from beliefplan.experiment.models import perception_backends, perception_settings

    with pytest.raises(InvalidInputError, match="perception backend 'svr' is built in"):
        register_perceiver("svr", make_registered)
    with pytest.raises(InvalidInputError, match="must be a callable or a 'module:attribute'"):
        register_perceiver("mine", "no_colon_here")
    with pytest.raises(UnknownNameError, match="registered perception backend 'mine'"):
        unregister_perceiver("mine")
    register_perceiver("mine", make_registered)
    try:
        assert perception_backends() == ("svr", "group-vae", "latent-filter", "mine")
        assert perception_settings("mine") == {"backend": "mine", "nu": 0.5, "C": 0.1,
                                               "cv": 2}
        with pytest.raises(InvalidInputError, match=r"'mine' is already registered .*"
                                                    rf"{__name__}:make_registered"):
            register_perceiver("mine", make_registered)
        register_perceiver("mine", f"{__name__}:make_registered", override=True)
        assert perception_settings({"backend": "mine", "nu": 0.3})["nu"] == 0.3
    finally:
        unregister_perceiver("mine")
    assert perception_backends() == ("svr", "group-vae", "latent-filter")


def test_a_registered_factorys_fingerprint_follows_its_code():
    import functools

    from beliefplan.experiment.perceivers import _PROCESS_TOKEN, _registered_fingerprint

    def fp(factory):
        return _registered_fingerprint(factory, factory)

    plain = fp(make_registered)
    assert plain["registered"] == f"{__name__}:make_registered" and "process" not in plain
    # a partial is named by the function it wraps, and its bound arguments count
    half = fp(functools.partial(make_registered, nu=0.3))
    assert half["registered"] == plain["registered"] and half["source_sha256"] == \
        plain["source_sha256"]
    assert half != fp(functools.partial(make_registered, nu=0.4)) != plain
    # no source to read (made by exec, as in an interpreter): never another process's models
    space = {}
    exec("def typed(nu=0.5):\n    return nu\n", space)
    typed = fp(space["typed"])
    assert typed["source_sha256"] is None and typed["process"] == _PROCESS_TOKEN


def test_a_registered_perceiver_hides_an_entry_point_of_its_name(plugin_site):
    from beliefplan import register_perceiver, unregister_perceiver
    from beliefplan.experiment.models import perception_backends, perception_settings

    _install_marked(plugin_site, "1.0")
    register_perceiver("marked", make_registered)
    try:
        with pytest.warns(UserWarning, match=r"'beliefplan.perceivers' entry point 'marked' "
                                             r"of beliefplan-marked 1.0 is ignored"):
            assert perception_backends() == ("svr", "group-vae", "latent-filter", "marked")
        # the registered factory's settings, and its module is not the plugin's
        assert perception_settings("marked") == {"backend": "marked", "nu": 0.5, "C": 0.1,
                                                 "cv": 2}
        assert "bp_marked" not in sys.modules
    finally:
        unregister_perceiver("marked")


@pytest.mark.slow
def test_a_registered_perceiver_is_fitted_cached_recorded_and_required(cache, tmp_path, capsys):
    import functools
    import hashlib
    import inspect
    from pathlib import Path

    from beliefplan import register_perceiver, unregister_perceiver

    perc = {"backend": "mine", "nu": 0.4}
    out = tmp_path / "mine"
    register_perceiver("mine", make_registered)
    try:
        res = run_task("salad", dataset=TINY, cache_dir=cache, workers=1, progress=False,
                       out=out, strategies="greedy", trials=2, seed=0, perception=perc)
        models = fit_models(TINY, cache_dir=cache, progress=False, perception=perc)  # cached
        cfg = read_config(out)
        assert cfg["options"]["perception"] == {"backend": "mine", "nu": 0.4, "C": 0.1,
                                                "cv": 2}
        rec = cfg["options"]["plugins"]["perceivers"]["mine"]
        assert rec["registered"] == f"{__name__}:make_registered"
        # its module's source and its own: an edit of either is another model
        source = inspect.getsource(make_registered).encode()
        assert rec["source_sha256"] == hashlib.sha256(source).hexdigest()
        assert rec["module_sha256"] == hashlib.sha256(Path(__file__).read_bytes()).hexdigest()
        assert models.perceiver.nu_grid == (0.4,) and models.key == cfg["options"]["models_key"]
        # the same model under the built-in name: the same fit, but not the same cache entry
        builtin = fit_models(TINY, cache_dir=cache, workers=1, progress=False, perception={
            "kernel": "linear", "feature_sets": "C+D", "nu_grid": [0.4], "C_grid": [0.1],
            "cv": 2, "uncertainty": "residual"})
        assert builtin.key != models.key
        assert builtin.perceiver.oof_.keys() == models.perceiver.oof_.keys() == {"bend",
                                                                                "split"}
        for a in builtin.perceiver.oof_:
            np.testing.assert_array_equal(builtin.perceiver.oof_[a], models.perceiver.oof_[a])
    finally:
        unregister_perceiver("mine")
    (out / SUMMARY_FILE).unlink()
    with pytest.raises(RunDirError, match=r"options.plugins.perceivers.mine'?: the run used "
                       r"perceiver 'mine' registered in its process, which is not registered "
                       r"now: beliefplan.register_perceiver\('mine', "
                       rf"'{__name__}:make_registered'\), then resume"):
        resume_run(out, cache_dir=cache, progress=False)
    # another factory under the name: its models would differ, so it is refused at once
    register_perceiver("mine", functools.partial(make_registered, C=0.1))
    try:
        with pytest.raises(RunDirError, match=r"perceiver 'mine' is registered as "
                           rf"{__name__}:make_registered, whose code differs"):
            resume_run(out, cache_dir=cache, progress=False)
    finally:
        unregister_perceiver("mine")
    assert not (out / SUMMARY_FILE).exists()  # refused before anything was done
    register_perceiver("mine", make_registered)
    try:
        again = resume_run(out, cache_dir=cache, progress=False, workers=1)
    finally:
        unregister_perceiver("mine")
    assert again.records == res.records
