"""Every Python snippet of the README and of docs/ runs, against small configurations.

A page's snippets run in order in one namespace, as a reader would type them. The names a
snippet takes from the text around it (``model``, ``models``, ``rng``, ``recordings``...)
are given small real objects, and ``run_task``, ``build_bank``, the SVR and the latent
perceivers are held to small settings (a couple of trials on a tiny data set, one held-out
instance, fewer ranking trees, a tiny network): what is checked is that each line runs with
the package as it is, not the figures. Every ``beliefplan`` command of the pages' shell
blocks is parsed by the command line's parser.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from foreign_data import write_squeeze_folder

import beliefplan
import beliefplan.perception
from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.experiment import bank as bank_module
from beliefplan.experiment import runner
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS, fit_models
from beliefplan.perception import latent as latent_module
from beliefplan.perception.svr import SVRPerceiver

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")),
         *sorted((ROOT / "docs" / "how-to").glob("*.md"))]
SNIPPET = re.compile(r"```python\n(.*?)```", re.S)

# every info action: the guide probes with pierce and observes that probe
TINY = DatasetConfig(n_probes=48, n_instances=12, categories=("apple", "bread", "tomato"),
                     seed=5)
FIT = {**LINEAR_SVR_SETTINGS, "nu_grid": [0.5], "C_grid": [0.1], "cv": 2}
TINY_LATENT = {"length": 186, "epochs": 1, "n_samples": 8, "cv": 2, "batch_size": 8}
SMALL_SVR = {"n_trees": 20, "cv_oof": 5}
LATENT = ("group-vae", "latent-filter")


def _pages_with_snippets():
    out = []
    for page in PAGES:
        blocks = SNIPPET.findall(page.read_text(encoding="utf-8"))
        if blocks:
            out.append(pytest.param(page, blocks, id=page.relative_to(ROOT).as_posix()))
    return out


def test_the_pages_have_snippets():
    # the test below must see the snippets it exists for (a changed fence would hide them)
    ids = {p.id for p in _pages_with_snippets()}
    assert {"README.md", "docs/index.md", "docs/tutorial.md", "docs/how-to/perceive.md",
            "docs/how-to/run.md", "docs/how-to/gymnasium.md", "docs/how-to/extend.md"} <= ids


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("docs-cache")


@pytest.fixture(scope="module")
def small(cache):
    """The small objects a page's snippets refer to."""
    ds = load_or_generate(TINY, cache_dir=cache, workers=2, progress=False)
    models = fit_models(TINY, cache_dir=cache, workers=2, progress=False, perception=FIT)
    train = ds.subset(ds.train)
    model = models.perceiver  # an SVRPerceiver fitted on the training split
    rec = train.recordings[0]
    same = [r for r, g in zip(train.recordings, train.groups, strict=True)
            if g == train.groups[0]]
    return {"models": models, "model": model, "rec": rec, "rec_a": same[0],
            "rec_b": same[-1], "recordings": train.recordings, "y": train.y,
            "groups": train.groups}


@pytest.fixture(scope="module")
def plain_runs():
    """The results of the pages' plain ``run_task`` calls: four pages open with the same
    salad run, which runs once (the same arguments give the same result, as
    ``tests/experiment/test_runner.py`` checks) and is handed to each."""
    return {}


#: The keywords of a call whose result depends on nothing but its arguments (no file).
PLAIN = {"strategies", "seed", "trials"}


@pytest.fixture
def held_small(small, cache, plain_runs, monkeypatch, tmp_path):
    """``run_task`` and the latent perceivers at small settings; files go to tmp_path."""
    real_run = runner.run_task

    def run_task(name, **kw):
        if set(kw) <= PLAIN:
            key = (name, repr(sorted(kw.items())))
            if key not in plain_runs:
                plain_runs[key] = held_run(name, **kw)
            return plain_runs[key]
        return held_run(name, **kw)

    def held_run(name, **kw):
        kw.setdefault("trials", 2)
        kw.setdefault("oracle", False)  # the clairvoyant bound's executions test nothing here
        kw.setdefault("workers", 1)
        kw.setdefault("progress", False)
        kw.setdefault("cache_dir", cache)
        perception = kw.get("perception")
        if isinstance(perception, str):
            perception = {"backend": perception}
        if perception is None:
            kw.setdefault("models", small["models"])
        elif perception.get("backend") in LATENT:  # a latent backend: a tiny one
            kw["perception"] = {**perception, **TINY_LATENT}
        # any other (a registered or plugin backend) is fitted on the tiny data set
        kw.setdefault("dataset", TINY)
        return real_run(name, **kw)

    def tiny(cls):
        def make(**kw):
            return cls(**{**kw, **TINY_LATENT})
        return make

    real_bank = bank_module.build_bank

    def build_bank(models, **kw):  # one held-out instance: each costs seconds of physics
        return real_bank(dataclasses.replace(models, test_instances=models.test_instances[:1]),
                         **kw)

    monkeypatch.setattr(bank_module, "build_bank", build_bank)
    monkeypatch.setattr(beliefplan, "run_task", run_task)
    monkeypatch.setattr(runner, "run_task", run_task)
    for name in ("GroupVAEPerceiver", "LatentFilterPerceiver"):
        monkeypatch.setattr(beliefplan.perception, name,
                            tiny(getattr(latent_module, name)), raising=False)

    def small_svr(**kw):  # fewer ranking trees and folds; a page's own keywords win
        return SVRPerceiver(**{**SMALL_SVR, **kw})

    monkeypatch.setattr(beliefplan.perception, "SVRPerceiver", small_svr, raising=False)
    monkeypatch.chdir(tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("page, blocks", _pages_with_snippets())
def test_every_snippet_runs(page, blocks, small, held_small, tmp_path):
    # the pages read the lab folder shipped under docs/examples/, from the checkout root
    shutil.copytree(ROOT / "docs" / "examples", tmp_path / "docs" / "examples")
    # run as a script is run, so a snippet's ``if __name__ == "__main__":`` block runs too
    namespace = {"__name__": "__main__", "rng": np.random.default_rng(0), **small}
    for i, code in enumerate(blocks):
        try:
            exec(compile(code, f"{page.name} snippet {i + 1}", "exec"), namespace)
        except Exception as exc:  # the page and the snippet, not only the line
            raise AssertionError(f"{page.relative_to(ROOT)} snippet {i + 1} fails: "
                                 f"{type(exc).__name__}: {exc}") from exc


def test_the_shipped_lab_folder_is_what_its_generator_writes(tmp_path):
    # docs/examples/squeeze-lab is generated data, not typed: regenerate it if this fails
    write_squeeze_folder(tmp_path, n_objects=36, probes=1, seed=0)
    shipped = ROOT / "docs" / "examples" / "squeeze-lab"
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(p.name for p in shipped.iterdir()) and len(names) == 38
    for name in names:
        assert (shipped / name).read_bytes() == (tmp_path / name).read_bytes(), name


BASH = re.compile(r"```bash\n(.*?)```", re.S)


def _commands():
    """Every ``beliefplan ...`` command of the pages' shell blocks, as ``(page, argv)``."""
    import shlex

    out = []
    for page in PAGES:
        for block in BASH.findall(page.read_text(encoding="utf-8")):
            for line in block.replace("\\\n", " ").splitlines():
                for part in re.split(r"&&|;|\|", line):
                    argv = shlex.split(part, comments=True)
                    if argv[:1] == ["beliefplan"]:
                        out.append((page.relative_to(ROOT).as_posix(), argv[1:]))
    return out


def test_every_command_on_the_pages_parses(plugin_site):
    # the shell blocks are not run (they take minutes); each command's flags and values
    # must still be ones the command line accepts, so a renamed flag fails here
    from beliefplan.cli import build_parser

    # the guide's plugin package, installed as its page installs it (its entry points only:
    # parsing looks names up, building would import them)
    plugin_site.install("beliefplan-cautious", "0.1", {
        "beliefplan.planners": {"cautious": "docs_cautious:make"},
        "beliefplan.perceivers": {"marked-svr": "docs_cautious:make"}},
        {"docs_cautious": "def make(*args, **kwargs):\n    raise NotImplementedError\n"})
    commands = _commands()
    assert len(commands) >= 40 and {p for p, _ in commands} >= {"README.md",
                                                                 "docs/tutorial.md"}
    for page, argv in commands:
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            raise AssertionError(f"{page}: beliefplan {' '.join(argv)} does not parse") from exc
