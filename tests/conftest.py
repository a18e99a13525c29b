"""Shared fixtures: one kitchen per test session (building one takes a quarter second), and
the caches the slow modules share, across pytest-xdist workers too."""

import os

if os.environ.get("PYTEST_XDIST_WORKER"):
    # each pytest-xdist worker has a core: one BLAS / OpenMP thread each (inherited by the
    # processes its tests start), or the workers' threads fight over the cores
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"

import numpy as np
import pytest
from small_kitchen import small_config, small_fit

from beliefplan.sim import Kitchen

if os.environ.get("PYTEST_XDIST_WORKER"):
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)  # the libraries a plugin loaded before this file


#: The heaviest test modules, heaviest first (as ``--durations=0`` measured them): they run
#: first and the light modules fill in at the end, so that the two workers finish together
#: (pytest-xdist's own order, by the number of tests, left the heavy few for last). The
#: order also keeps two modules that wait on one shared cache entry (:func:`small_models`,
#: :func:`small_dataset`, the ``tiny-models`` cache) from starting at the same time.
#: Only the time depends on it: a module missing here runs after these.
HEAVY_FIRST = (
    "tests/experiment/test_outcomes.py",  # builds SMALL's data set and fit
    "tests/test_docs.py",
    "tests/test_scenario_latent.py",
    "tests/experiment/test_runner.py",  # builds small_dataset and the tiny-models data set
    "tests/test_scenario_foreign.py",
    "tests/test_scenario_salad.py",
    "tests/experiment/test_resume.py",
    "tests/experiment/test_plugins.py",
    "tests/experiment/test_protocol.py",
    "tests/experiment/test_ray.py",
    "tests/test_scenario_catalog.py",
    "tests/reporting/test_report.py",
    "tests/perception/test_latent.py",
    "tests/test_gym_env.py",
    "tests/test_scenario_robot.py",
    "tests/planning/test_active.py",
    "tests/experiment/test_bank.py",
    "tests/perception/test_search.py",
    "tests/sim/test_faults.py",
    "tests/test_cli.py",
    "tests/perception/test_lab_report.py",
    "tests/data/test_dataset.py",
    "tests/perception/test_svr.py",
)


def pytest_collection_modifyitems(config, items):
    # a stable sort: each module's tests stay together and in their order
    rank = {m: i for i, m in enumerate(HEAVY_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))


@pytest.fixture(scope="session")
def kitchen():
    k = Kitchen(seed=11)
    yield k
    k.close()


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


@pytest.fixture(scope="session")
def shared_tmp(tmp_path_factory):
    """A folder of this test run that every pytest-xdist worker shares (each worker is a
    process with a base folder of its own, inside the run's); the base folder without
    xdist. The caches in it lock each entry while it is built, so one worker fits and the
    others wait and read."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def small_cache(shared_tmp):
    """The cache that :func:`small_models` and the modules fitting :data:`SMALL` share."""
    path = shared_tmp / "small-cache"
    path.mkdir(exist_ok=True)
    return path


@pytest.fixture(scope="session")
def small_models(small_cache):
    """``fit_models`` on :data:`SMALL` with :data:`SMALL_FIT`, once per session."""
    from beliefplan.experiment.runner import fit_models

    return fit_models(small_config(), cache_dir=small_cache, workers=2, progress=False,
                      perception=small_fit())


@pytest.fixture(scope="session")
def small_dataset(small_cache):
    """A small kitchen data set (split and bend on 60 instances), split by instance."""
    from beliefplan.data.dataset import DatasetConfig, load_or_generate

    cfg = DatasetConfig(n_probes=120, n_instances=60, actions=("split", "bend"), seed=2)
    ds = load_or_generate(cfg, cache_dir=small_cache, workers=2, progress=False)
    return ds.subset(ds.train), ds.subset(~ds.train)


@pytest.fixture(scope="session")
def small_linear_models(small_dataset):
    """The paper's linear nu-SVR on :func:`small_dataset`'s training split (C+D, a two-point
    grid) and its haptic categories, as ``FittedModels`` with no test instances."""
    from beliefplan.belief import discover_categories
    from beliefplan.experiment.models import FittedModels
    from beliefplan.perception import SVRPerceiver

    train, _ = small_dataset
    perceiver = SVRPerceiver(kernel="linear", feature_sets="C+D", nu_grid=(0.5,),
                             C_grid=(0.01, 0.1)).fit(train.recordings, train.y, train.groups)
    return FittedModels(perceiver, discover_categories(perceiver.oof_, random_state=0), (),
                        kitchen_seed=2)


@pytest.fixture(scope="session")
def small_bank(small_linear_models, shared_tmp):
    """A probe bank of :func:`small_linear_models` (split and bend) for three-step episodes:
    one held-out bread (seed 11) as the test split, one new bread as the training split, two
    noise repeats; built once per test run (``(models, bank)``)."""
    import dataclasses

    from beliefplan.data.dataset import cached_or_built
    from beliefplan.experiment.bank import ProbeBank, build_bank
    from beliefplan.experiment.models import HeldOutInstance

    models = dataclasses.replace(small_linear_models,
                                 test_instances=(HeldOutInstance(7, "bread", 11),))
    path = shared_tmp / "small-bank"

    def build():
        bank = build_bank(models, instances=1, repeats=2, steps=3, seed=3, workers=1,
                          progress=False)
        bank.save(path)
        return bank

    return models, cached_or_built(path, lambda: path.with_suffix(".json").exists(),
                                   lambda: ProbeBank.load(path), build)


#: A plugin's planner module, recognizable by its decisions: it probes once with the
#: table's last info action (``probe=True``), then acts with the subgoal's last task action.
PLUGIN_PLANNER = """
from beliefplan.planning.base import Planner


class LastPlanner(Planner):
    def __init__(self, table, probe=True):
        super().__init__(table)
        self.probe = probe

    def choose(self, belief, subgoal, rng, history=()):
        if self.probe and not history:
            return self.table.info_actions[-1]
        return self.table.actions_for(subgoal)[-1]


def make(table, probe=True):
    return LastPlanner(table, probe=probe)
"""


class PluginSite:
    """Distributions that declare entry points, "installed" without pip: a ``*.dist-info``
    folder (METADATA, entry_points.txt) and its modules in a folder put on ``sys.path``,
    which :mod:`importlib.metadata` reads as it reads site-packages."""

    def __init__(self, root, monkeypatch):
        self.root, self.monkeypatch = root, monkeypatch
        self.folders, self.modules = {}, {}

    def install(self, dist: str, version: str, entry_points: dict, modules: dict):
        """``entry_points``: group -> {name: "module:attr"}; ``modules``: name -> source."""
        import textwrap

        folder = self.root / f"site-{dist}-{version}"
        info = folder / f"{dist.replace('-', '_')}-{version}.dist-info"
        info.mkdir(parents=True, exist_ok=True)  # a reinstall rewrites it
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\n"
                                       f"Version: {version}\n")
        (info / "entry_points.txt").write_text("".join(
            f"[{group}]\n" + "".join(f"{n} = {v}\n" for n, v in eps.items()) + "\n"
            for group, eps in entry_points.items()))
        for name, source in modules.items():
            (folder / f"{name}.py").write_text(textwrap.dedent(source))
        self.monkeypatch.syspath_prepend(str(folder))
        self.folders[dist], self.modules[dist] = folder, tuple(modules)
        return folder

    def install_planner(self, dist: str, version: str, name: str, module: str):
        """A distribution whose ``beliefplan.planners`` entry point ``name`` builds
        :data:`PLUGIN_PLANNER`'s ``LastPlanner`` (``module:make``)."""
        return self.install(dist, version, {"beliefplan.planners": {name: f"{module}:make"}},
                            {module: PLUGIN_PLANNER})

    def uninstall(self, dist: str) -> None:
        """Off ``sys.path`` and out of ``sys.modules``: as after ``pip uninstall``."""
        import importlib
        import sys

        sys.path.remove(str(self.folders.pop(dist)))
        for name in self.modules.pop(dist):
            sys.modules.pop(name, None)
        importlib.invalidate_caches()


@pytest.fixture
def plugin_site(tmp_path, monkeypatch):
    """A :class:`PluginSite` for this test; what it installed is gone afterwards."""
    import sys

    site = PluginSite(tmp_path / "plugins", monkeypatch)
    yield site
    for dist in list(site.folders):
        for name in site.modules[dist]:
            sys.modules.pop(name, None)
