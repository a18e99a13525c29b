"""Fitted perception models for the trials: the per-action nu-SVR regressors and the
haptic categories discovered from their out-of-fold estimates, fitted on a data set's
training split and cached on disk next to it.
"""

from __future__ import annotations

import hashlib
import json
import numbers
import os
import pickle
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from beliefplan import __version__
from beliefplan.errors import (
    CacheError,
    InvalidInputError,
    UnknownNameError,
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

#: Perception backends: the paper's nu-SVR and the two latent models (issue-named).
PERCEPTION_BACKENDS = ("svr", "group-vae", "latent-filter")
_LATENT_BACKENDS = ("group-vae", "latent-filter")

#: The entry-point group of perceivers from other packages (:func:`perception_backends`).
PERCEIVER_GROUP = "beliefplan.perceivers"
#: Keywords a perceiver plugin's factory may take that are not model settings: the runner
#: passes them (when the factory accepts them) and neither records nor hashes them.
_RUNTIME_KEYS = ("n_jobs", "progress", "device")

#: Probes per instance the latent backends' default data set holds: one per info action,
#: so that every object offers the four-probe sequences the models train and report on.
LATENT_PROBES_PER_INSTANCE = 4

#: Feature set per info action of the paper's linear configuration: the best sets of the
#: linear rows of ``beliefplan perception`` on the default data set (chosen on its test
#: split, seed 0; searching all seven sets per action costs about seven times the fit).
DEFAULT_FEATURE_SETS = {"bend": "C+E+D", "cut": "C+E+D", "pierce": "C+D", "split": "E+D"}
#: The nu-SVR's default settings: RBF kernel on the features an extra-trees ranking keeps,
#: chosen among all channels by grouped cross-validation (``SVRPerceiver``'s defaults).
DEFAULT_SVR_SETTINGS = {"kernel": "rbf", "feature_sets": "auto"}
#: The paper's linear nu-SVR, as the default was before the RBF model
#: (``perception=LINEAR_SVR_SETTINGS``).
LINEAR_SVR_SETTINGS = {"kernel": "linear", "feature_sets": DEFAULT_FEATURE_SETS,
                       "uncertainty": "residual"}

MODEL_FORMAT = 1

_PERCEPTION_KEYS = ("feature_sets", "kernel", "nu_grid", "C_grid", "n_features_grid", "cv",
                    "cv_oof", "uncertainty", "n_trees", "random_state", "feature_family",
                    "labels")
#: What the nu-SVR learns to estimate (the setting ``labels``): each instance's category
#: label (the paper's, the default) or the instance's own true properties, which carry its
#: ripeness, temperature and size.
LABELS = ("category", "instance")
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


def _jsonable(value, name: str):
    """Settings as plain JSON values (tuples -> lists), or an error naming the setting."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v, f"{name}.{k}") for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, name) for v in value]
    if isinstance(value, bool | str) or value is None:
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    raise InvalidInputError(f"{name} must be built of numbers, strings, lists and dicts; "
                            f"got a {type(value).__name__}")


def _settings(given, defaults: dict, allowed: tuple, what: str) -> dict:
    if given is None:
        given = {}
    if not isinstance(given, Mapping):
        raise InvalidInputError(f"{what} must be a mapping of settings; got "
                                f"{type(given).__name__}")
    for k in given:
        if k not in allowed:
            raise UnknownNameError(f"{what} setting", k, allowed)
    return _jsonable({**defaults, **given}, what)


_LATENT_MODULES = ("perception/latent.py", "perception/group_vae.py",
                   "perception/latent_filter.py", "perception/nets.py",
                   "perception/heads.py", "perception/kalman.py", "perception/signals.py",
                   "perception/sequences.py", "perception/training.py",
                   "perception/uncertainty.py", "experiment/models.py",
                   "recording.py")


def _code_fingerprint(backend: str = "svr") -> str:
    """Hash of the modules that shape the fitted models (features, perception, categories)."""
    digest = hashlib.sha256()
    here = resources.files("beliefplan")
    mods = ("perception/features.py", "perception/svr.py", "perception/rbf.py",
            "perception/families.py", "perception/search.py",
            "perception/metrics.py", "perception/uncertainty.py", "perception/base.py",
            "belief/categories.py")
    if backend in _LATENT_BACKENDS:
        mods = ("perception/base.py", "belief/categories.py", *_LATENT_MODULES)
    elif backend != "svr":  # a plugin's: its own code enters the key apart
        mods = ("perception/base.py", "belief/categories.py", "experiment/models.py")
    for rel in mods:
        f = here.joinpath(*rel.split("/"))
        digest.update(rel.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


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


def _models_key(cfg, perception: dict, categories: dict, held: list | None = None) -> str:
    import sklearn

    backend = perception.get("backend", "svr")
    versions = {"sklearn": sklearn.__version__}
    if backend not in PERCEPTION_BACKENDS:  # a plugin's: named by its distribution
        versions["plugin"] = _plugin_fingerprint(backend)
    elif backend != "svr":
        import torch

        versions["torch"] = torch.__version__
        if torch.cuda.is_available():  # trained on the GPU ("auto"): not the CPU's model
            versions["device"] = "cuda"
    # held-out categories enter the key only when there are some: earlier keys stay valid
    blob = json.dumps({"dataset": cfg.key(), "perception": perception,
                       "categories": categories, "version": __version__,
                       **versions, "format": MODEL_FORMAT,
                       "code": _code_fingerprint(backend),
                       **({"unseen": sorted(held)} if held else {})}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def perception_settings(perception) -> dict:
    """The perception backend and its settings, filled with the defaults.

    Parameters
    ----------
    perception : None, str or mapping
        None: the nu-SVR; a backend name (:func:`perception_backends`: the built-in
        :data:`PERCEPTION_BACKENDS` and the installed :data:`PERCEIVER_GROUP` entry points);
        or a mapping of settings, with ``"backend"`` naming a latent or plugin backend
        (without it: nu-SVR settings, any :class:`~beliefplan.perception.SVRPerceiver`
        parameter but ``n_jobs``; :data:`LINEAR_SVR_SETTINGS` is the paper's linear
        configuration).

    Returns
    -------
    dict
        Plain JSON values. For the nu-SVR, its settings (no ``"backend"`` key, so keys of
        earlier runs stay valid); for a latent or plugin backend, ``"backend"`` and the
        perceiver's constructor parameters (a plugin's: its entry point's keyword
        parameters and their defaults, but ``n_jobs``, ``progress`` and ``device``).

    Raises
    ------
    UnknownNameError
        For an unknown backend or setting.
    """
    if isinstance(perception, str):
        perception = {"backend": perception}
    if perception is not None and not isinstance(perception, Mapping):
        raise InvalidInputError(f"perception must be a backend name or a mapping of "
                                f"settings; got {type(perception).__name__}")
    given = dict(perception or {})
    backend = given.pop("backend", "svr")
    if backend not in PERCEPTION_BACKENDS:  # a plugin's (the built-in names win)
        return {"backend": backend, **_plugin_settings(backend, given)}
    if backend == "svr":
        out = _settings(given, DEFAULT_SVR_SETTINGS, _PERCEPTION_KEYS, "perception")
        if "labels" in out and out["labels"] not in LABELS:
            raise UnknownNameError("perception labels", out["labels"], LABELS)
        return out
    cls = _latent_class(backend)
    # where the models train and whether a bar shows are not settings of the models
    defaults = {k: v for k, v in cls().get_params().items() if k not in ("progress", "device")}
    out = _settings(given, defaults, tuple(defaults), f"perception ({backend})")
    return {"backend": backend, **out}


def perception_backends() -> tuple[str, ...]:
    """The perception backends: :data:`PERCEPTION_BACKENDS`, then the installed entry
    points of :data:`PERCEIVER_GROUP` (sorted) whose names are not built in.

    An entry point named like a built-in backend is ignored, with a warning (once).
    """
    from beliefplan.planning.registry import find_plugins, warn_shadowed

    plugins = find_plugins(PERCEIVER_GROUP)
    for name in set(plugins) & set(PERCEPTION_BACKENDS):
        for origin in plugins[name]:
            warn_shadowed(origin, "perception backend")
    return (*PERCEPTION_BACKENDS, *(n for n in plugins if n not in PERCEPTION_BACKENDS))


def perceiver_origin(backend: str):
    """The installed entry point of a plugin perception backend (nothing is imported).

    Returns
    -------
    PluginOrigin

    Raises
    ------
    UnknownNameError
        For a name that is neither built in nor an installed entry point (lists the known).
    InvalidInputError
        For a name that several distributions' entry points declare.
    """
    from beliefplan.planning.registry import clash_error, find_plugins

    origins = find_plugins(PERCEIVER_GROUP).get(backend, ()) if isinstance(backend, str) else ()
    if not origins:
        raise UnknownNameError("perception backend", backend, perception_backends())
    if len(origins) > 1:
        raise clash_error("perception backend", origins)
    return origins[0]


def _plugin_factory(backend: str):
    """The entry point of a plugin backend, imported; and how to name it in messages."""
    from beliefplan.planning.registry import load_object

    origin = perceiver_origin(backend)
    what = f"perception backend {backend!r} ({origin.label})"
    return load_object(origin.value, what), what


def _factory_params(factory, what: str) -> tuple[dict, bool]:
    """A plugin factory's keyword parameters with their defaults; and whether it takes
    ``**kwargs``. Every parameter needs a default: ``factory()`` is the default model."""
    import inspect

    try:
        params = inspect.signature(factory).parameters.values()
    except (TypeError, ValueError):  # no signature to read: no settings of its own
        return {}, True
    out, open_ = {}, False
    for p in params:
        if p.kind is p.VAR_KEYWORD:
            open_ = True
        elif p.kind is p.VAR_POSITIONAL:
            continue
        elif p.default is p.empty or p.kind is p.POSITIONAL_ONLY:
            raise InvalidInputError(
                f"{what}: its parameter {p.name!r} needs a default and must be passable by "
                "keyword (the entry point is called as factory(**settings); factory() is "
                "the default model)")
        else:
            out[p.name] = p.default
    return out, open_


def _plugin_settings(backend: str, given: dict) -> dict:
    """The settings of a plugin backend: its factory's defaults, overridden by ``given``."""
    factory, what = _plugin_factory(backend)
    params, open_ = _factory_params(factory, what)
    defaults = {k: v for k, v in params.items() if k not in _RUNTIME_KEYS}
    allowed = (*defaults, *(k for k in given if k not in _RUNTIME_KEYS)) if open_ else \
        tuple(defaults)
    return _settings(given, defaults, allowed, f"perception ({backend})")


def _fit_plugin(perc: dict, train, progress: bool, workers: int | None):
    """Build a plugin perceiver with its settings and fit it as the nu-SVR is fitted."""
    from beliefplan.perception.base import Perceiver

    factory, what = _plugin_factory(perc["backend"])
    params, _ = _factory_params(factory, what)
    # JSON lists back to tuples, as for the nu-SVR's settings
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in perc.items()
          if k != "backend"}
    runtime = {"n_jobs": (os.cpu_count() or 1) if workers is None else int(workers),
               "progress": progress}
    kw.update({k: v for k, v in runtime.items() if k in params})
    perceiver = factory(**kw)
    if not isinstance(perceiver, Perceiver):
        raise InvalidInputError(f"{what} returned a {type(perceiver).__name__}, not a "
                                "beliefplan.perception.Perceiver")
    fitted = perceiver.fit(train.recordings, train.y, train.groups)
    # what the trials read: the info actions, the categories' estimates, the lookahead's
    # observation model
    missing = [a for a in ("actions_", "oof_", "cov_") if not hasattr(fitted, a)]
    if fitted is not perceiver or missing:
        why = (f"it lacks {', '.join(missing)}" if fitted is perceiver
               else f"fit returned a {type(fitted).__name__}, not self")
        raise InvalidInputError(
            f"{what}: a fitted perceiver needs actions_ (the info actions it observes), "
            "oof_ (per action, out-of-fold property estimates: the haptic categories) and "
            f"cov_ (per action, its error covariance), and fit returns self; {why}")
    return fitted


def _plugin_fingerprint(backend: str) -> dict:
    """What of a plugin backend enters its models' cache key: its distribution, version,
    entry point and the source of the entry point's module (an editable install refits
    when that file changes; elsewhere in its package, a new version is needed)."""
    import importlib

    origin = perceiver_origin(backend)
    out = origin.to_dict()
    try:
        file = getattr(importlib.import_module(origin.value.partition(":")[0]), "__file__", None)
        out["module_sha256"] = hashlib.sha256(Path(file).read_bytes()).hexdigest() if file \
            else None
    except (ImportError, OSError):
        out["module_sha256"] = None
    return out


def _latent_class(backend: str):
    from beliefplan.perception.latent import GroupVAEPerceiver, LatentFilterPerceiver

    return {"group-vae": GroupVAEPerceiver, "latent-filter": LatentFilterPerceiver}[backend]


def default_dataset(perception=None):
    """The data set a backend trains on by default.

    The nu-SVR and a plugin backend: the paper-sized
    :class:`~beliefplan.data.dataset.DatasetConfig` ``()`` (941 probes). The latent
    backends: the same 355 instances (the same objects, split and test instances) with every
    instance probed once by each info action, so that sequences of four probes exist.
    """
    from beliefplan.data.dataset import DatasetConfig

    backend = perception_settings(perception).get("backend", "svr")
    if backend not in _LATENT_BACKENDS:  # a plugin's too: trained as the nu-SVR is
        return DatasetConfig()
    base = DatasetConfig()
    return DatasetConfig(n_probes=LATENT_PROBES_PER_INSTANCE * base.n_instances)


def _save_models(models: FittedModels, path: Path) -> None:
    """A JSON header line (format, key, checksum) followed by the pickled models."""
    payload = pickle.dumps(models, protocol=pickle.HIGHEST_PROTOCOL)
    header = json.dumps({"format": MODEL_FORMAT, "key": models.key,
                         "sha256": hashlib.sha256(payload).hexdigest()})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(header.encode() + b"\n" + payload)
    os.replace(tmp, path)  # a reader never sees half a file


def _load_models(path: Path, key: str) -> FittedModels:
    """Read :func:`_save_models`' file; CacheError when it is damaged or not ours.

    The pickle is only unpickled after its checksum matched (the cache is the user's own
    directory; this guards against partial or corrupted files, not against tampering).
    """
    try:
        blob = path.read_bytes()
    except OSError as exc:
        raise CacheError(f"cannot read cached models {path}: {exc}") from exc
    head, sep, payload = blob.partition(b"\n")
    try:
        header = json.loads(head.decode())
    except (UnicodeDecodeError, ValueError):
        header = None
    if not sep or not isinstance(header, dict) or header.get("format") != MODEL_FORMAT:
        raise CacheError(f"cached models {path} have no valid header (damaged or foreign)")
    if header.get("key") != key or hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        raise CacheError(f"cached models {path} fail their checksum (damaged or partial)")
    try:
        models = pickle.loads(payload)
    except Exception as exc:  # any unpickling failure means: rebuild
        raise CacheError(f"cached models {path} cannot be unpickled: {exc}") from exc
    if not isinstance(models, FittedModels):
        raise CacheError(f"cached models {path} hold a {type(models).__name__}")
    return models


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
        :class:`~beliefplan.perception.LatentFilterPerceiver`; for a plugin backend (an
        entry point of :data:`PERCEIVER_GROUP`), the keyword parameters of its entry point.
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
    backend, also its distribution's name and version and its entry point's module. A damaged
    file is reported with a warning and rebuilt. With the models cached, the data set is not
    loaded at all.
    """
    from beliefplan.data.dataset import DatasetConfig, cache_dir_of, load_or_generate

    perc = perception_settings(perception)
    if dataset is None:
        dataset = default_dataset(perc)
    if not isinstance(dataset, DatasetConfig):
        raise InvalidInputError(f"dataset must be a DatasetConfig; got {type(dataset).__name__}")
    cfg = with_catalog(dataset, catalog).resolved()
    cats_kw = _settings(categories, _DEFAULT_CATEGORIES, _CATEGORY_KEYS, "categories")
    held = _held_out(check_unseen(unseen, cfg.catalog), cfg.catalog)
    key = _models_key(cfg, perc, cats_kw, held)
    path = cache_dir_of(cache_dir) / f"models-{key}.pkl"
    if path.exists():
        try:
            return _load_models(path, key)
        except CacheError as exc:
            warnings.warn(f"{exc}; rebuilding it", stacklevel=2)

    from beliefplan.belief import discover_categories
    from beliefplan.perception import SVRPerceiver

    ds = load_or_generate(cfg, cache_dir=cache_dir, workers=workers, progress=progress)
    train = ds.subset(ds.train & ~np.isin(ds.categories, held))
    if "backend" in perc:
        perceiver = (_fit_latent(perc, train, progress) if perc["backend"] in _LATENT_BACKENDS
                     else _fit_plugin(perc, train, progress, workers))
        cats = discover_categories(perceiver.oof_, **cats_kw,
                                   properties=getattr(perceiver, "properties_", None))
        models = FittedModels(perceiver, cats, _test_instances(ds), int(cfg.seed), key,
                              _catalog_key(cfg), cfg.robot)
        _cache(models, path)
        return models
    fs = perc["feature_sets"]
    if isinstance(fs, Mapping):
        # the mapping may name actions the data set does not probe
        present = set(cfg.actions)
        fs = {a: s for a, s in fs.items() if a in present}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in perc.items()
          if k not in ("feature_sets", "labels")}
    # the instance's own properties, or (the paper's) its category's label
    labels = train.y_true if perc.get("labels") == "instance" else train.y
    n_jobs = (os.cpu_count() or 1) if workers is None else int(workers)
    # two stages, seconds each: the per-action regressors (with their grouped
    # cross-validation), then the Dirichlet-process categories over their estimates
    bar = tqdm(total=2, desc="training", unit="stage", disable=not progress)
    perceiver = SVRPerceiver(feature_sets=fs, n_jobs=n_jobs, **kw).fit(
        train.recordings, labels, train.groups)
    bar.update(1)
    cats = discover_categories(perceiver.oof_, **cats_kw,
                               properties=getattr(perceiver, "properties_", None))
    bar.update(1)
    bar.close()
    models = FittedModels(perceiver, cats, _test_instances(ds), int(cfg.seed), key,
                          _catalog_key(cfg), cfg.robot)
    _cache(models, path)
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


def _fit_latent(perc: dict, train, progress: bool):
    settings = {k: v for k, v in perc.items() if k != "backend"}
    perceiver = _latent_class(perc["backend"])(progress=progress, **settings)
    return perceiver.fit(train.recordings, train.y, train.groups)


def _cache(models: FittedModels, path: Path) -> None:
    try:
        _save_models(models, path)
    except OSError as exc:
        warnings.warn(f"could not cache the fitted models at {path}: {exc}", stacklevel=3)
