"""Fitted perception models for the trials: a backend's perceiver and the haptic categories
discovered from its out-of-fold estimates, fitted on a data set's training split and cached
on disk next to it.

The backends live in :mod:`beliefplan.experiment.perceivers` (one registry), the cache in
:mod:`beliefplan.experiment.model_cache`; their public names are importable from here too.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.model_cache import cache_models, load_models, models_key
from beliefplan.experiment.perceivers import (  # noqa: F401 (public names kept here)
    DEFAULT_FEATURE_SETS,
    DEFAULT_SVR_SETTINGS,
    LABELS,
    LATENT_PROBES_PER_INSTANCE,
    LINEAR_SVR_SETTINGS,
    PERCEIVER_GROUP,
    PERCEPTION_BACKENDS,
    _jsonable,
    _settings,
    default_dataset,
    fit_perceiver,
    perceiver_origin,
    perception_backends,
    perception_settings,
)

__all__ = [
    "DEFAULT_FEATURE_SETS",
    "DEFAULT_SVR_SETTINGS",
    "LINEAR_SVR_SETTINGS",
    "PERCEIVER_GROUP",
    "PERCEPTION_BACKENDS",
    "FittedModels",
    "HeldOutInstance",
    "check_unseen",
    "default_dataset",
    "fit_models",
    "perceiver_origin",
    "perception_backends",
    "perception_settings",
]

_CATEGORY_KEYS = ("concentration", "max_components", "reg_covar", "random_state")
_DEFAULT_CATEGORIES = {"concentration": 1.0, "max_components": 10, "reg_covar": 1e-3,
                       "random_state": 0}


# ------------------------------------------------------------------------- fitted models
@dataclass(frozen=True)
class HeldOutInstance:
    """A held-out object instance of the data set, regenerable from its seed.

    Parameters
    ----------
    instance_id : int
    category : str
    seed : int
        ``kitchen.sample_object(category, rng=numpy.random.default_rng(seed))`` rebuilds
        the instance the data set probed (before any probe).
    """

    instance_id: int
    category: str
    seed: int


@dataclass
class FittedModels:
    """What the trials need from training.

    Attributes
    ----------
    perceiver : SVRPerceiver
        Fitted on the data set's training split.
    categories : HapticCategories
        Discovered from the perceiver's out-of-fold estimates.
    test_instances : tuple of HeldOutInstance
        The data set's held-out instances, by instance id.
    kitchen_seed : int
        The seed of the kitchen that recorded the data set: trials run in a kitchen with the
        same seed, so the fingertip sensors have the same gains as in training.
    key : str
        The cache key.
    catalog_key : str or None
        :attr:`Catalog.key <beliefplan.sim.food.catalogs.Catalog.key>` of the food catalog
        the data set was probed in (None: the built-in one); a run checks its own against it.
    robot : Robot or None
        The robot whose sensors recorded the data set (:mod:`beliefplan.sim.robots`; None:
        the Panda at noise 1): trials run in a kitchen with the same robot.
    """

    perceiver: object
    categories: object
    test_instances: tuple
    kitchen_seed: int
    key: str = ""
    catalog_key: str | None = None
    robot: object = None


def check_unseen(unseen, catalog=None) -> tuple[str, ...]:
    """Validate categories to hold out of training.

    Parameters
    ----------
    unseen : None, str or sequence of str
        Catalog category names, or one comma-separated string. A category the catalog marks
        unseen (tofu) may be named; it is held out already.
    catalog : Catalog or path, optional
        The food catalog (default: the built-in one).

    Returns
    -------
    tuple of str
        The names, in catalog order.

    Raises
    ------
    UnknownNameError
        For a name that is not a catalog category.
    InvalidInputError
        For a name given twice, or when fewer than two training categories would remain.
    """
    from beliefplan.sim.food.catalogs import Catalog

    catalog = Catalog.coerce(catalog)
    if unseen is None:
        return ()
    if isinstance(unseen, str):
        unseen = [u.strip() for u in unseen.split(",") if u.strip()]
    names = list(unseen)
    known = catalog.names(include_unseen=True)
    for u in names:
        if u not in known:
            raise UnknownNameError("unseen category", u, known)
    if len(set(names)) != len(names):
        raise InvalidInputError(f"unseen names a category twice: {', '.join(names)}")
    left = [c for c in catalog.names(include_unseen=False) if c not in names]
    if len(left) < 2:
        raise InvalidInputError(
            f"unseen holds out {len(names)} categories and leaves "
            f"{len(left)} training categor{'y' if len(left) == 1 else 'ies'} "
            f"({', '.join(left) or 'none'}); at least two must remain")
    return tuple(c for c in known if c in names)


def _held_out(unseen: tuple, catalog=None) -> list[str]:
    """The training categories among ``unseen`` (those that change the fit)."""
    from beliefplan.sim.food.catalogs import Catalog

    train = Catalog.coerce(catalog).names(include_unseen=False)
    return [c for c in unseen if c in train]


def _test_instances(ds) -> tuple[HeldOutInstance, ...]:
    from beliefplan.data.dataset import schedule

    # the data set draws every instance from its own seed; its schedule gives the seeds
    seeds = {job[0]: (job[1], job[2]) for job in schedule(ds.config.resolved())}
    ids = np.unique(ds.groups[~ds.train])
    out = []
    for i in ids.tolist():
        cat, seed = seeds[int(i)]
        out.append(HeldOutInstance(int(i), cat, int(seed)))
    return tuple(out)


def fit_models(dataset=None, *, perception: Mapping | None = None,
               categories: Mapping | None = None, cache_dir: str | os.PathLike | None = None,
               workers: int | None = None, progress: bool = True,
               unseen=None, catalog=None) -> FittedModels:
    """The perceiver and haptic categories for a data set, from the cache or fitted now.

    Parameters
    ----------
    dataset : DatasetConfig, optional
        Default: :func:`default_dataset` of the backend.
    perception : str or mapping, optional
        The backend (:func:`perception_backends`, default ``"svr"``) and its settings
        (:func:`perception_settings`): for the nu-SVR,
        :class:`~beliefplan.perception.SVRPerceiver` settings over
        :data:`DEFAULT_SVR_SETTINGS` (:data:`LINEAR_SVR_SETTINGS`: the paper's); for
        ``"group-vae"`` and ``"latent-filter"`` the
        constructor parameters of :class:`~beliefplan.perception.GroupVAEPerceiver` and
        :class:`~beliefplan.perception.LatentFilterPerceiver`; for a registered backend
        (:func:`~beliefplan.experiment.perceivers.register_perceiver`) or a plugin one (an
        entry point of :data:`PERCEIVER_GROUP`), the keyword parameters of its factory.
    categories : mapping, optional
        :func:`~beliefplan.belief.discover_categories` settings (``concentration``,
        ``max_components``, ``reg_covar``, ``random_state``).
    cache_dir : path, optional
        Default: :func:`beliefplan.data.dataset.default_cache_dir`.
    workers : int, optional
        Processes for probing and fitting (default: all cores).
    progress : bool
        Progress bars while the data set is generated.
    unseen : str or sequence of str, optional
        Training categories to hold out (:func:`check_unseen`): their instances leave the
        training split (no new probing), so neither the perceiver nor the categories learn
        from them; their test instances stay. Cached under a key of their own.
    catalog : Catalog or path, optional
        The food catalog (:class:`~beliefplan.sim.food.catalogs.Catalog` or a user's catalog
        file) the data set is probed in, when ``dataset`` does not name one; its content
        enters the cache keys. Default: the data set's (the built-in one).

    Returns
    -------
    FittedModels

    Notes
    -----
    The models are cached as ``models-<key>.pkl`` in ``cache_dir``; the key hashes the data
    set's key (its configuration, the simulator's code), these settings, the package and
    scikit-learn versions and the code of the perception and category modules; for a plugin
    backend, also its distribution's name and version and its entry point's module; for a
    registered one, its factory's name, module source and own source. A damaged
    file is reported with a warning and rebuilt. With the models cached, the data set is not
    loaded at all.
    """
    from beliefplan.data.dataset import DatasetConfig, cache_dir_of, cached_or_built

    perc = perception_settings(perception)
    if dataset is None:
        dataset = default_dataset(perc)
    if not isinstance(dataset, DatasetConfig):
        raise InvalidInputError(f"dataset must be a DatasetConfig; got {type(dataset).__name__}")
    cfg = with_catalog(dataset, catalog).resolved()
    cats_kw = _settings(categories, _DEFAULT_CATEGORIES, _CATEGORY_KEYS, "categories")
    held = _held_out(check_unseen(unseen, cfg.catalog), cfg.catalog)
    key = models_key(cfg, perc, cats_kw, held)
    path = cache_dir_of(cache_dir) / f"models-{key}.pkl"

    # a second process asking for these models waits for this fit, then reads it
    return cached_or_built(path, path.exists, lambda: load_models(path, key, FittedModels),
                           lambda: _fit(cfg, perc, cats_kw, held, key, path,
                                        cache_dir=cache_dir, workers=workers,
                                        progress=progress))


def _fit(cfg, perc, cats_kw, held, key, path, *, cache_dir, workers, progress):
    """The fit behind :func:`fit_models` (its cache entry missing or damaged)."""
    from beliefplan.belief import discover_categories
    from beliefplan.data.dataset import load_or_generate

    ds = load_or_generate(cfg, cache_dir=cache_dir, workers=workers, progress=progress)
    train = ds.subset(ds.train & ~np.isin(ds.categories, held))
    # two stages: the backend's perceiver (the nu-SVR: per-action regressors with their
    # grouped cross-validation), then the Dirichlet-process categories over its estimates
    bar = tqdm(total=2, desc="training", unit="stage", disable=not progress)
    perceiver = fit_perceiver(perc, train, actions=cfg.actions, progress=progress,
                              workers=workers)
    bar.update(1)
    cats = discover_categories(perceiver.oof_, **cats_kw,
                               properties=getattr(perceiver, "properties_", None))
    bar.update(1)
    bar.close()
    models = FittedModels(perceiver, cats, _test_instances(ds), int(cfg.seed), key,
                          _catalog_key(cfg), cfg.robot)
    cache_models(models, path)
    return models


def with_catalog(dataset, catalog):
    """``dataset`` (a DatasetConfig) probed in ``catalog`` (None: as it is).

    Raises
    ------
    InvalidInputError
        When the data set already names another catalog.
    """
    import dataclasses

    from beliefplan.sim.food.catalogs import Catalog

    if catalog is None:
        return dataset
    catalog = Catalog.coerce(catalog)
    own = run_catalog(dataset, None)  # with the data set's own variability, if it sets one
    named = dataset.catalog is not None or getattr(dataset, "variability", None) is not None
    if named and own != catalog:
        raise InvalidInputError(f"the data set is probed in catalog {own.source} (key "
                                f"{own.key}) but catalog {catalog.source} (key {catalog.key}) "
                                "was given; give one of them")
    return dataclasses.replace(dataset, catalog=None if catalog.is_builtin else catalog,
                               variability=None)


def run_catalog(dataset, catalog):
    """The food catalog a run meets: ``catalog`` (read once, so that a bad file fails before
    anything is fitted), else the one ``dataset`` was probed in, else the built-in one; with
    the data set's ``variability`` when it sets one.

    Returns
    -------
    Catalog
    """
    from beliefplan.sim.food.catalogs import Catalog

    if catalog is None and getattr(dataset, "catalog", None) is not None:
        catalog = dataset.catalog  # a data set probed in a user's catalog brings it along
    catalog = Catalog.coerce(catalog)
    spread = getattr(dataset, "variability", None)  # and its instances' spread
    return catalog if spread is None else catalog.with_variability(spread)


def with_conditions(dataset, perception=None, *, catalog=None, robot=None, sensor_noise=None,
                    variability=None, difficulty=None):
    """The data set and catalog of a run under a robot and a difficulty setting.

    Parameters
    ----------
    dataset : DatasetConfig or None
    perception : str or mapping, optional
        The backend, for the default data set.
    catalog : Catalog or path, optional
    robot : str or Robot, optional
        :mod:`beliefplan.sim.robots` (default: the data set's, the Panda).
    sensor_noise, variability : float, optional
        Multipliers in [0, 100] (default: the level's, else the data set's, else 1).
    difficulty : str, optional
        An axis level (:func:`~beliefplan.sim.robots.difficulty_names`: ``"d90"``,
        ``"d80"``, ``"d70"``) of the robot: both multipliers at its value unless given.

    Returns
    -------
    tuple of (DatasetConfig or None, Catalog)
        ``dataset`` unchanged (None stays None) when nothing is asked for; else a data set
        whose robot and catalog carry the setting, and that catalog.

    Raises
    ------
    UnknownNameError
        For an unknown robot or level.
    InvalidInputError
        For a multiplier that is not a finite number in [0, 100].
    """
    import dataclasses

    from beliefplan.data.dataset import DatasetConfig
    from beliefplan.sim.robots import Robot, check_multiplier, difficulty_level

    if robot is None and sensor_noise is None and variability is None and difficulty is None:
        return dataset, run_catalog(dataset, catalog)
    ds = default_dataset(perception) if dataset is None else dataset
    if not isinstance(ds, DatasetConfig):
        raise InvalidInputError(f"dataset must be a DatasetConfig; got {type(ds).__name__}")
    own = Robot.coerce(ds.robot, ds.sensor_noise)
    if robot is None:
        robot = own
    elif not isinstance(robot, Robot):  # a name keeps the data set's noise multiplier
        robot = Robot.coerce(robot, own.sensor_noise)
    if difficulty is not None:
        level = difficulty_level(difficulty, robot.name)
        sensor_noise = level if sensor_noise is None else sensor_noise
        variability = level if variability is None else variability
    if sensor_noise is not None:
        robot = Robot(robot.name, check_multiplier("sensor_noise", sensor_noise))
    catalog = run_catalog(ds, catalog)
    ds = with_catalog(ds, catalog)  # a catalog given besides the data set's must be its own
    if variability is not None:
        catalog = catalog.with_variability(variability)
    ds = dataclasses.replace(ds, catalog=None if catalog.is_builtin else catalog,
                             variability=None, sensor_noise=None,
                             robot=None if robot.is_default else robot)
    return ds, catalog


def asked_robot(dataset, robot=None, sensor_noise=None, difficulty=None) -> bool:
    """Whether a run names a robot (by argument, level or its data set), so that given
    models must have been fitted on that robot's recordings."""
    return (robot is not None or sensor_noise is not None or difficulty is not None
            or (dataset is not None and (getattr(dataset, "robot", None) is not None
                                         or getattr(dataset, "sensor_noise", None) is not None)))


def check_models_robot(models: FittedModels, robot) -> None:
    """Refuse models fitted on recordings of another robot or sensor noise.

    Raises
    ------
    InvalidInputError
        Naming both robots.
    """
    from beliefplan.sim.robots import Robot

    have = Robot.coerce(getattr(models, "robot", None))
    if have != Robot.coerce(robot):
        raise InvalidInputError(
            f"the models were fitted on recordings of {have!r}, this run asks for "
            f"{Robot.coerce(robot)!r}; fit them with robot=... (or run with their robot)")


def check_models_catalog(models: FittedModels, catalog) -> None:
    """Refuse models whose perceiver and categories never saw the foods of ``catalog``.

    Raises
    ------
    InvalidInputError
        When ``models`` were fitted on a data set probed in another catalog.
    """
    if models.catalog_key != catalog.key:
        raise InvalidInputError(
            f"the models were fitted on a data set probed in "
            f"{'the built-in catalog' if models.catalog_key is None else 'another catalog'}"
            f" (key {models.catalog_key}), this run uses "
            f"{'the built-in catalog' if catalog.is_builtin else catalog.source} (key "
            f"{catalog.key}); fit them with catalog=... (or pass the run that catalog)")


def _catalog_key(cfg) -> str | None:
    return None if cfg.catalog is None else cfg.catalog.key


