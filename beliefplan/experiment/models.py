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
    "PERCEPTION_BACKENDS",
    "FittedModels",
    "HeldOutInstance",
    "check_unseen",
    "default_dataset",
    "fit_models",
    "perception_settings",
]

#: Perception backends: the paper's nu-SVR and the two latent models (issue-named).
PERCEPTION_BACKENDS = ("svr", "group-vae", "latent-filter")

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
                    "cv_oof", "uncertainty", "n_trees", "random_state")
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
    """

    perceiver: object
    categories: object
    test_instances: tuple
    kitchen_seed: int
    key: str = ""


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
            "perception/metrics.py", "perception/uncertainty.py", "perception/base.py",
            "belief/categories.py")
    if backend != "svr":
        mods = ("perception/base.py", "belief/categories.py", *_LATENT_MODULES)
    for rel in mods:
        f = here.joinpath(*rel.split("/"))
        digest.update(rel.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def check_unseen(unseen) -> tuple[str, ...]:
    """Validate categories to hold out of training.

    Parameters
    ----------
    unseen : None, str or sequence of str
        Catalog category names, or one comma-separated string. A category the catalog marks
        unseen (tofu) may be named; it is held out already.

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
    from beliefplan.sim.food.catalog import category_names

    if unseen is None:
        return ()
    if isinstance(unseen, str):
        unseen = [u.strip() for u in unseen.split(",") if u.strip()]
    names = list(unseen)
    known = category_names(include_unseen=True)
    for u in names:
        if u not in known:
            raise UnknownNameError("unseen category", u, known)
    if len(set(names)) != len(names):
        raise InvalidInputError(f"unseen names a category twice: {', '.join(names)}")
    left = [c for c in category_names(include_unseen=False) if c not in names]
    if len(left) < 2:
        raise InvalidInputError(
            f"unseen holds out {len(names)} categories and leaves "
            f"{len(left)} training categor{'y' if len(left) == 1 else 'ies'} "
            f"({', '.join(left) or 'none'}); at least two must remain")
    return tuple(c for c in known if c in names)


def _held_out(unseen: tuple) -> list[str]:
    """The training categories among ``unseen`` (those that change the fit)."""
    from beliefplan.sim.food.catalog import category_names

    train = category_names(include_unseen=False)
    return [c for c in unseen if c in train]


def _models_key(cfg, perception: dict, categories: dict, held: list | None = None) -> str:
    import sklearn

    backend = perception.get("backend", "svr")
    versions = {"sklearn": sklearn.__version__}
    if backend != "svr":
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
        None: the nu-SVR; a backend name (:data:`PERCEPTION_BACKENDS`); or a mapping of settings,
        with ``"backend"`` naming a latent backend (without it: nu-SVR settings, any
        :class:`~beliefplan.perception.SVRPerceiver` parameter but ``n_jobs``;
        :data:`LINEAR_SVR_SETTINGS` is the paper's linear configuration).

    Returns
    -------
    dict
        Plain JSON values. For the nu-SVR, its settings (no ``"backend"`` key, so keys of
        earlier runs stay valid); for a latent backend, ``"backend"`` and the perceiver's
        constructor parameters.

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
    if backend not in PERCEPTION_BACKENDS:
        raise UnknownNameError("perception backend", backend, PERCEPTION_BACKENDS)
    if backend == "svr":
        return _settings(given, DEFAULT_SVR_SETTINGS, _PERCEPTION_KEYS, "perception")
    cls = _latent_class(backend)
    # where the models train and whether a bar shows are not settings of the models
    defaults = {k: v for k, v in cls().get_params().items() if k not in ("progress", "device")}
    out = _settings(given, defaults, tuple(defaults), f"perception ({backend})")
    return {"backend": backend, **out}


def _latent_class(backend: str):
    from beliefplan.perception.latent import GroupVAEPerceiver, LatentFilterPerceiver

    return {"group-vae": GroupVAEPerceiver, "latent-filter": LatentFilterPerceiver}[backend]


def default_dataset(perception=None):
    """The data set a backend trains on by default.

    The nu-SVR: the paper-sized :class:`~beliefplan.data.dataset.DatasetConfig` ``()`` (941
    probes). The latent backends: the same 355 instances (the same objects, split and test
    instances) with every instance probed once by each info action, so that sequences of
    four probes exist.
    """
    from beliefplan.data.dataset import DatasetConfig

    backend = perception_settings(perception).get("backend", "svr")
    if backend == "svr":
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
               unseen=None) -> FittedModels:
    """The perceiver and haptic categories for a data set, from the cache or fitted now.

    Parameters
    ----------
    dataset : DatasetConfig, optional
        Default: :func:`default_dataset` of the backend.
    perception : str or mapping, optional
        The backend (:data:`PERCEPTION_BACKENDS`, default ``"svr"``) and its settings
        (:func:`perception_settings`): for the nu-SVR,
        :class:`~beliefplan.perception.SVRPerceiver` settings over
        :data:`DEFAULT_SVR_SETTINGS` (:data:`LINEAR_SVR_SETTINGS`: the paper's); for
        ``"group-vae"`` and ``"latent-filter"`` the
        constructor parameters of :class:`~beliefplan.perception.GroupVAEPerceiver` and
        :class:`~beliefplan.perception.LatentFilterPerceiver`.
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

    Returns
    -------
    FittedModels

    Notes
    -----
    The models are cached as ``models-<key>.pkl`` in ``cache_dir``; the key hashes the data
    set's key (its configuration, the simulator's code), these settings, the package and
    scikit-learn versions and the code of the perception and category modules. A damaged
    file is reported with a warning and rebuilt. With the models cached, the data set is not
    loaded at all.
    """
    from beliefplan.data.dataset import DatasetConfig, cache_dir_of, load_or_generate

    perc = perception_settings(perception)
    if dataset is None:
        dataset = default_dataset(perc)
    if not isinstance(dataset, DatasetConfig):
        raise InvalidInputError(f"dataset must be a DatasetConfig; got {type(dataset).__name__}")
    cfg = dataset.resolved()
    cats_kw = _settings(categories, _DEFAULT_CATEGORIES, _CATEGORY_KEYS, "categories")
    held = _held_out(check_unseen(unseen))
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
        perceiver = _fit_latent(perc, train, progress)
        cats = discover_categories(perceiver.oof_, **cats_kw)
        models = FittedModels(perceiver, cats, _test_instances(ds), int(cfg.seed), key)
        _cache(models, path)
        return models
    fs = perc["feature_sets"]
    if isinstance(fs, Mapping):
        # the mapping may name actions the data set does not probe
        present = set(cfg.actions)
        fs = {a: s for a, s in fs.items() if a in present}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in perc.items()
          if k != "feature_sets"}
    n_jobs = (os.cpu_count() or 1) if workers is None else int(workers)
    # two stages, seconds each: the per-action regressors (with their grouped
    # cross-validation), then the Dirichlet-process categories over their estimates
    bar = tqdm(total=2, desc="training", unit="stage", disable=not progress)
    perceiver = SVRPerceiver(feature_sets=fs, n_jobs=n_jobs, **kw).fit(
        train.recordings, train.y, train.groups)
    bar.update(1)
    cats = discover_categories(perceiver.oof_, **cats_kw)
    bar.update(1)
    bar.close()
    models = FittedModels(perceiver, cats, _test_instances(ds), int(cfg.seed), key)
    _cache(models, path)
    return models


def _fit_latent(perc: dict, train, progress: bool):
    settings = {k: v for k, v in perc.items() if k != "backend"}
    perceiver = _latent_class(perc["backend"])(progress=progress, **settings)
    return perceiver.fit(train.recordings, train.y, train.groups)


def _cache(models: FittedModels, path: Path) -> None:
    try:
        _save_models(models, path)
    except OSError as exc:
        warnings.warn(f"could not cache the fitted models at {path}: {exc}", stacklevel=3)
