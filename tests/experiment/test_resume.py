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
from tiny_models import FIT, TINY

from beliefplan.belief import HapticCategories
from beliefplan.cli import main
from beliefplan.experiment.rundir import (
    CONFIG_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    RunDirError,
    read_config,
    read_trials,
)
from beliefplan.experiment.runner import BeliefSummary, fit_models, resume_run, run_task

RUN = dict(strategies="greedy,random", trials=6, seed=0)
N_JOBS = 12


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

