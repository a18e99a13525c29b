"""``executor="ray"``: trials and probe banks on Ray actors give the local result; Ray is
imported only then.

The Ray test starts a local Ray instance with two CPUs and is skipped when ray is absent
(``pip install 'beliefplan[ray]'``).
"""

import dataclasses
import shutil
import subprocess
import sys

import numpy as np
import pytest
from tiny_models import FIT, TINY

from beliefplan.cli import main
from beliefplan.errors import UnknownNameError
from beliefplan.experiment.bank import ProbeBank, build_bank
from beliefplan.experiment.rundir import CONFIG_FILE, SUMMARY_FILE, TRIALS_FILE, read_trials
from beliefplan.experiment.runner import fit_models, run_task


@pytest.mark.slow
def test_a_local_run_never_imports_ray(cache, tmp_path):
    code = (
        "import sys\n"
        "from beliefplan.cli import main\n"
        "from beliefplan.data.dataset import DatasetConfig\n"
        "from beliefplan.experiment.runner import run_task\n"
        f"TINY = {TINY!r}\n"
        f"run_task('salad', strategies='random', trials=1, dataset=TINY, cache_dir={str(cache)!r},"
        f" workers=1, progress=False, out={str(tmp_path / 'run')!r}, **{FIT!r})\n"
        "main(['run', 'nothing'])\n"
        "assert 'ray' not in sys.modules, 'ray was imported'\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]


@pytest.mark.slow
def test_unknown_executor_lists_the_known_ones_and_the_old_name_warns(cache, capsys):
    from beliefplan.errors import InvalidInputError

    with pytest.raises(UnknownNameError, match=r"backend 'spark'.*local.*ray"):
        run_task("salad", executor="spark", dataset=TINY, cache_dir=cache, **FIT)
    with pytest.warns(DeprecationWarning, match=r"backend= is now executor="), \
            pytest.raises(UnknownNameError, match="spark"):
        run_task("salad", backend="spark", dataset=TINY, cache_dir=cache, **FIT)
    with pytest.raises(InvalidInputError, match="give executor or its older name backend"):
        run_task("salad", backend="local", executor="ray", dataset=TINY, cache_dir=cache)
    # the command line's old name: one warning line, then the command as before
    assert main(["run", "nothing", "--backend", "local"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0] == ("beliefplan: warning (FutureWarning): --backend is deprecated: use "
                      "--executor (--backend names the perceiver in one command and the "
                      "executor in another)")
    assert len(err) == 2 and "unknown task 'nothing'" in err[1]


@pytest.mark.slow
def test_ray_gives_the_local_result(cache, tmp_path):
    ray = pytest.importorskip("ray")
    kw = dict(strategies="greedy,random", trials=3, seed=2, dataset=TINY, cache_dir=cache,
              progress=False, **FIT)
    local = run_task("salad", workers=1, out=tmp_path / "local", **kw)
    # a probe bank too: one held-out instance, two-step episodes (map_jobs keeps the
    # order of several jobs: the runs above)
    models = fit_models(TINY, cache_dir=cache, progress=False, **FIT)
    models = dataclasses.replace(models, test_instances=models.test_instances[:1])
    bank_kw = dict(instances=0, repeats=2, steps=2, seed=1, progress=False)
    local_bank = build_bank(models, workers=1, **bank_kw)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_task("salad", executor="ray", out=tmp_path / "ray", **kw)
        assert remote.to_dict() == local.to_dict()
        assert remote.records == local.records
        remote_bank = build_bank(models, executor="ray", workers=2, **bank_kw)
        assert remote_bank.meta == local_bank.meta
        for k in ProbeBank._ARRAYS:
            assert np.array_equal(getattr(remote_bank, k), getattr(local_bank, k)), k
        # the command line reaches the same backend (and uses the running instance): resume
        # the local run's first half on Ray actors
        part = tmp_path / "part"
        part.mkdir()
        shutil.copy(tmp_path / "local" / CONFIG_FILE, part)
        lines = (tmp_path / "local" / TRIALS_FILE).read_bytes().splitlines(keepends=True)
        (part / TRIALS_FILE).write_bytes(b"".join(lines[:3]))
        assert main(["run", "--resume", str(part), "--executor", "ray", "--cache-dir",
                     str(cache), "--json"]) == 0
    finally:
        ray.shutdown()
    for out in ("ray", "part"):
        assert ((tmp_path / out / SUMMARY_FILE).read_bytes()
                == (tmp_path / "local" / SUMMARY_FILE).read_bytes())
        assert len(read_trials(tmp_path / out)) == 6
