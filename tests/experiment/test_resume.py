"""Run directories of real runs, and resuming them: after SIGKILL, a truncated or damaged last
record, shuffled records; refusals that name the file and the line or field.

A tiny data set (3 categories, split and bend) trains the models once for the module; the
salad trials run in the real kitchen.
"""

import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from beliefplan.belief import HapticCategories
from beliefplan.cli import main
from beliefplan.data.dataset import DatasetConfig
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR
from beliefplan.experiment.rundir import (
    CONFIG_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    RunDirError,
    read_config,
    read_trials,
)
from beliefplan.experiment.runner import BeliefSummary, fit_models, resume_run, run_task

TINY = DatasetConfig(n_probes=24, n_instances=12, categories=("apple", "bread", "tomato"),
                     actions=("split", "bend"), seed=5)
FIT = {"perception": {**LINEAR, "nu_grid": [0.5], "C_grid": [0.1], "cv": 2}}
RUN = dict(strategies="greedy,random", trials=6, seed=0)
N_JOBS = 12


@pytest.fixture(scope="module")
def cache(shared_tmp):
    # one cache for the run-directory test modules of a session: the models are fitted once
    path = shared_tmp / "tiny-models"
    path.mkdir(exist_ok=True)
    fit_models(TINY, cache_dir=path, workers=2, progress=False, **FIT)
    return path


@pytest.fixture(scope="module")
def full(cache, tmp_path_factory):
    """An uninterrupted run's directory and result."""
    out = tmp_path_factory.mktemp("runs") / "full"
    res = run_task("salad", dataset=TINY, cache_dir=cache, workers=2, progress=False,
                   out=out, **RUN, **FIT)
    return out, res


def _copy(full, tmp_path, name="copy"):
    dst = tmp_path / name
    shutil.copytree(full[0], dst)
    (dst / SUMMARY_FILE).unlink()
    return dst


def _canonical(records):
    order = {"greedy": 0, "random": 1}
    return sorted(records, key=lambda r: (order[r.strategy], r.index))


# ------------------------------------------------------------------- what is written
@pytest.mark.slow
def test_the_run_directory_holds_config_records_and_summary(full):
    out, res = full
    cfg = read_config(out)
    assert (cfg["task"], cfg["seed"], cfg["trials"], cfg["max_steps"]) == ("salad", 0, 6, 6)
    assert cfg["strategies"] == ["greedy", "random"] and cfg["rewards"] == "expert"
    assert set(cfg["versions"]) == {"beliefplan", "python", "numpy", "scipy", "scikit-learn",
                                    "pybullet"}
    assert cfg["properties"][0] == "hardness" and len(cfg["properties"]) == 6
    comp = cfg["components"]
    k = len(comp["weights"])
    assert np.array(comp["means"]).shape == (k, 6) and np.array(comp["covs"]).shape == (k, 6, 6)
    assert set(comp["actions"]) == {"split", "bend"}
    assert set(cfg["reward_table"]["actions"]) >= {"bend", "cut_saw"}
    assert cfg["options"]["dataset"]["n_probes"] == 24 and cfg["created"].endswith("+00:00")

    records = read_trials(out)
    assert len(records) == N_JOBS
    assert _canonical(records) == [r for s in res.strategies for r in res.records[s]]
    prior = BeliefSummary(comp["weights"], comp["means"], comp["covs"])
    for r in records:
        assert len(r.observations) == len(r.actions) and len(r.beliefs) == len(r.actions) + 1
        assert r.beliefs[0] == prior
        for kind, obs, act in zip(r.kinds, r.observations, r.actions, strict=True):
            assert (obs is None) == (kind != "info")
            assert obs is None or (obs.action == act and obs.mean.shape == (6,))
        for b in r.beliefs:
            assert b.weights.shape == (k,) and abs(b.weights.sum() - 1) < 1e-9
    summary = (out / SUMMARY_FILE).read_text()
    assert json.loads(summary) == res.to_dict()


@pytest.mark.slow
def test_an_existing_run_is_never_overwritten(full, cache):
    before = (full[0] / TRIALS_FILE).read_bytes()
    with pytest.raises(RunDirError, match="already holds a run"):
        run_task("salad", dataset=TINY, cache_dir=cache, out=full[0], **RUN, **FIT)
    assert (full[0] / TRIALS_FILE).read_bytes() == before


# --------------------------------------------------------------------------- resume
_CHILD = """
import sys
from beliefplan.data.dataset import DatasetConfig
from beliefplan.experiment.runner import run_task
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR
TINY = DatasetConfig(n_probes=24, n_instances=12, categories=("apple", "bread", "tomato"),
                     actions=("split", "bend"), seed=5)
run_task("salad", strategies="greedy,random", trials=6, seed=0, dataset=TINY,
         cache_dir=sys.argv[1], workers=1, progress=False, out=sys.argv[2],
         perception={**LINEAR, "nu_grid": [0.5], "C_grid": [0.1], "cv": 2})
"""


def _lines(path):
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_uninterrupted_summary(full, cache, tmp_path, capsys):
    out = tmp_path / "killed"
    child = subprocess.Popen([sys.executable, "-c", _CHILD, str(cache), str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while _lines(out / TRIALS_FILE) < 3 and child.poll() is None:
            assert time.monotonic() < deadline, "the child wrote no records"
            time.sleep(0.01)
        assert child.poll() is None, child.stderr.read().decode()[-2000:]
        os.kill(child.pid, signal.SIGKILL)  # mid-run, most likely mid-trial
    finally:
        child.wait()
    assert child.returncode == -signal.SIGKILL
    written = _lines(out / TRIALS_FILE)
    assert 3 <= written < N_JOBS and not (out / SUMMARY_FILE).exists()

    # the command line continues it: the configuration comes from the directory
    code = main(["run", "--resume", str(out), "--cache-dir", str(cache), "--workers", "2",
                 "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert (out / SUMMARY_FILE).read_bytes() == (full[0] / SUMMARY_FILE).read_bytes()
    assert json.loads(captured.out) == full[1].to_dict()
    assert _canonical(read_trials(out)) == _canonical(read_trials(full[0]))


@pytest.mark.slow
def test_a_truncated_last_record_is_redone(full, cache, tmp_path):
    out = _copy(full, tmp_path)
    blob = (out / TRIALS_FILE).read_bytes()
    (out / TRIALS_FILE).write_bytes(blob[:-5000])  # a kill while writing the last record
    with pytest.warns(UserWarning, match=f"line {N_JOBS}: damaged or truncated last record"):
        res = resume_run(out, cache_dir=cache, workers=1, progress=False)
    assert (out / SUMMARY_FILE).read_bytes() == (full[0] / SUMMARY_FILE).read_bytes()
    assert res.records == full[1].records
    assert len(read_trials(out)) == N_JOBS


@pytest.mark.slow
def test_json_output_keeps_warnings_on_stderr(full, cache, tmp_path, capsys):
    # --json used to silence every warning: a dropped record must still be said
    out = _copy(full, tmp_path)
    blob = (out / TRIALS_FILE).read_bytes()
    (out / TRIALS_FILE).write_bytes(blob[:-5000])
    assert main(["run", "--resume", str(out), "--cache-dir", str(cache), "--workers", "1",
                 "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["strategies"].keys() == {"greedy", "random"}
    warned = [ln for ln in captured.err.splitlines() if "damaged or truncated" in ln]
    assert len(warned) == 1 and warned[0].startswith("beliefplan: warning: ")
    assert f"line {N_JOBS}: damaged or truncated last record" in warned[0]


@pytest.mark.slow
def test_a_damaged_last_record_is_redone_not_used(full, cache, tmp_path):
    out = _copy(full, tmp_path)
    lines = (out / TRIALS_FILE).read_bytes().splitlines(keepends=True)
    last = json.loads(lines[-1])
    flipped = "failure" if last["result"] == "success" else "success"
    lines[-1] = lines[-1].replace(f'"result":"{last["result"]}"'.encode(),
                                  f'"result":"{flipped}"'.encode())
    (out / TRIALS_FILE).write_bytes(b"".join(lines))
    with pytest.warns(UserWarning, match="sha256 does not match"):
        res = resume_run(out, cache_dir=cache, workers=1, progress=False)
    assert res.to_dict() == full[1].to_dict()
    assert (out / SUMMARY_FILE).read_bytes() == (full[0] / SUMMARY_FILE).read_bytes()


@pytest.mark.slow
def test_a_damaged_record_in_the_middle_is_refused(full, cache, tmp_path):
    out = _copy(full, tmp_path)
    lines = (out / TRIALS_FILE).read_bytes().splitlines(keepends=True)
    lines[4] = lines[4][:100] + lines[4][101:]
    (out / TRIALS_FILE).write_bytes(b"".join(lines))
    with pytest.raises(RunDirError, match=f"{out / TRIALS_FILE} line 5: damaged record"):
        resume_run(out, cache_dir=cache, progress=False)
    assert main(["run", "--resume", str(out), "--cache-dir", str(cache)]) == 2
    assert not (out / SUMMARY_FILE).exists()


@pytest.mark.slow
def test_completion_order_never_matters(full, cache, tmp_path):
    out = _copy(full, tmp_path)
    lines = (out / TRIALS_FILE).read_bytes().splitlines(keepends=True)
    rng = np.random.default_rng(0)
    (out / TRIALS_FILE).write_bytes(b"".join(lines[i] for i in rng.permutation(len(lines))))
    res = resume_run(out, cache_dir=cache, progress=False)  # nothing left to run
    assert (out / SUMMARY_FILE).read_bytes() == (full[0] / SUMMARY_FILE).read_bytes()
    assert res.records == full[1].records


@pytest.mark.slow
def test_resume_refuses_what_disagrees_with_the_run(full, cache, tmp_path, capsys):
    out = _copy(full, tmp_path)
    with pytest.raises(RunDirError, match=r"config.json field .*seed = 0; got 5"):
        resume_run(out, cache_dir=cache, seed=5)
    resume_run(out, cache_dir=cache, progress=False, task="salad", seed=0, trials=6,
               strategies="greedy,random", rewards="expert")  # agreeing is fine
    assert main(["run", "salad", "--resume", str(out), "--trials", "7"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "trials = 6; got 7" in err[0]
    # models other than the run's: categories a little off
    models = fit_models(TINY, cache_dir=cache, workers=2, progress=False, **FIT)
    c = models.categories
    other = dataclasses.replace(models, categories=HapticCategories(
        c.means + 0.01, c.covs, c.counts, c.actions))
    with pytest.raises(RunDirError, match="different components"):
        resume_run(out, models=other, progress=False)
    with pytest.raises(RunDirError, match="no such directory"):
        resume_run(tmp_path / "nothing")


def _set(cfg, path, value):
    *head, last = path.split(".")
    for k in head:
        cfg = cfg[k]
    cfg[last] = value(cfg[last]) if callable(value) else value


@pytest.mark.slow
@pytest.mark.parametrize("field, value", [
    ("seed", 1), ("max_steps", 3), ("trials", 4), ("strategies", ["greedy"]),
    ("options.planner_options", {"greedy": {"max_info_uses": None}, "random": {}}),
    ("reward_table", lambda t: {**t, "name": "edited"}),
    ("components", lambda c: c),  # even an edit that changes nothing but the text's order
    ("options.task_spec", lambda t: {**t, "name": "salad2"}),
])
def test_an_edited_config_is_refused_by_name(full, cache, tmp_path, capsys, field, value):
    out = _copy(full, tmp_path)
    path = out / CONFIG_FILE
    cfg = json.loads(path.read_text())
    _set(cfg, field, value)
    if field == "components":  # same content, other key order: not an edit of the run
        path.write_text(json.dumps(cfg, indent=4, sort_keys=True))
        assert read_config(out)["components"] == json.loads(path.read_text())["components"]
        return
    path.write_text(json.dumps(cfg, indent=2))
    with pytest.raises(RunDirError, match=r"config.json: was edited after the run started"):
        resume_run(out, cache_dir=cache, progress=False)
    assert main(["run", "--resume", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was edited after the run started" in err[0]
    assert len((out / TRIALS_FILE).read_bytes().splitlines()) == N_JOBS  # nothing lost


def _rewrite(out, edit):
    """Edit config.json and give it its digest again, as a user bypassing the edit check
    (or another package version writing it) would."""
    from beliefplan.experiment.rundir_format import DIGEST_KEY, config_digest

    path = out / CONFIG_FILE
    cfg = json.loads(path.read_text())
    edit(cfg)
    cfg[DIGEST_KEY] = config_digest(cfg)
    path.write_text(json.dumps(cfg, indent=2))


@pytest.mark.slow
def test_the_record_holds_the_run_config_and_a_resume_rebuilds_it(full, cache, tmp_path):
    from beliefplan import RunConfig
    from beliefplan.rewards import RewardTable

    out, res = full
    cfg = read_config(out)
    config = RunConfig.from_dict(cfg["settings"])
    # the configuration as the run resolved it: the task as its spec, the trial count, the
    # seed and the steps it used, the table as its content; and its digest
    assert config.digest() == cfg["settings_sha256"]
    assert (config.task.name, config.trials, config.seed, config.max_steps) == ("salad", 6,
                                                                               0, 6)
    assert config.seeds is None and config.strategies == ("greedy", "random")
    assert isinstance(config.rewards, RewardTable) and \
        config.rewards.to_dict() == cfg["reward_table"]
    assert config.dataset == TINY.resolved() and config.perception == FIT["perception"]

    # settings edited (and the file's digest redone): the rebuilt run is refused by name
    edited = _copy(full, tmp_path, "edited")
    _rewrite(edited, lambda c: c["settings"].update(oracle=False))
    with pytest.raises(RunDirError, match=r"field 'settings': the resumed run's settings, "
                                          r"rebuilt from the record and prepared again, differ"):
        resume_run(edited, cache_dir=cache, progress=False)

    # a record written before the settings were: rebuilt from its fields, as before
    older = _copy(full, tmp_path, "older")
    log = older / TRIALS_FILE
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:3]))

    def strip(c):
        del c["settings"], c["settings_sha256"]

    _rewrite(older, strip)
    again = resume_run(older, cache_dir=cache, progress=False, workers=1)
    assert (older / SUMMARY_FILE).read_bytes() == (out / SUMMARY_FILE).read_bytes()
    assert again.to_dict() == res.to_dict()


@pytest.mark.slow
def test_a_run_with_given_models_needs_them_again(cache, tmp_path):
    models = fit_models(TINY, cache_dir=cache, workers=2, progress=False, **FIT)
    out = tmp_path / "given"
    kw = dict(strategies="random", trials=2, seed=1, workers=1, progress=False)
    first = run_task("salad", models=models, out=out, **kw)
    with pytest.raises(RunDirError, match=r"options.dataset.*resume_run\(path, models=...\)"):
        resume_run(out)
    assert resume_run(out, models=models, progress=False).records == first.records


def test_cli_writes_a_default_run_directory(monkeypatch, tmp_path, capsys):
    seen = {}

    def fake(task, **kw):
        seen.update(kw)
        raise KeyboardInterrupt

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("beliefplan.experiment.runner.run_task", fake)
    assert main(["run", "salad", "--seed", "3", "--executor", "local"]) == 130
    out = seen["out"]
    assert out.parent == tmp_path.joinpath("beliefplan-runs").relative_to(tmp_path)
    assert out.name.startswith("salad-seed3-") and out.name.endswith("Z")
    assert seen["executor"] == "local" and seen["seed"] == 3
    main(["run", "salad", "--out", "mine"])
    assert str(seen["out"]) == "mine"
    assert main(["run"]) == 2
    assert "needs a task" in capsys.readouterr().err
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / CONFIG_FILE).write_text("{}")
    main(["run", "salad", "--out", "mine"])  # interrupted with a config: says how to go on
    assert "beliefplan run --resume mine" in capsys.readouterr().err


# ---------------------------------------------------- planners and perceivers of other packages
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
                                                    r"test_resume:make_registered"):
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
