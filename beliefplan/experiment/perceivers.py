"""The perception backends, in one registry: the paper's nu-SVR, the two latent models and
the ``beliefplan.perceivers`` entry points of other packages.

Each backend is a :class:`PerceiverBackend`: how its settings are filled with defaults, how
an unfitted perceiver is built from them, and which of the package's files shape its models
(the model cache's key). The built-ins are registered here like plugins, so that
:func:`fit_perceiver` fits every backend through one code path and checks the fitted
contract (:data:`~beliefplan.perception.base.FITTED_ATTRIBUTES`) for each.

A perceiver of one's own joins without a package: :func:`register_perceiver` names a
factory (``"module:attribute"`` or a callable) as the planners' ``register`` does, and
:func:`unregister_perceiver` removes it. Lookup order: the built-ins, then the registered
names, then the installed entry points (a registered name hides an entry point of the same
name, with a warning).
"""

from __future__ import annotations

import hashlib
import numbers
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from beliefplan.errors import InvalidInputError, UnknownNameError

__all__ = [
    "DEFAULT_FEATURE_SETS",
    "DEFAULT_SVR_SETTINGS",
    "LABELS",
    "LATENT_PROBES_PER_INSTANCE",
    "LINEAR_SVR_SETTINGS",
    "PERCEIVER_GROUP",
    "PERCEPTION_BACKENDS",
    "PerceiverBackend",
    "backend_spec",
    "default_dataset",
    "fit_perceiver",
    "perceiver_origin",
    "perception_backends",
    "perception_settings",
    "register_perceiver",
    "unregister_perceiver",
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
_PERCEPTION_KEYS = ("feature_sets", "kernel", "nu_grid", "C_grid", "n_features_grid", "cv",
                    "cv_oof", "uncertainty", "n_trees", "random_state", "feature_family",
                    "labels")
#: What the nu-SVR learns to estimate (the setting ``labels``): each instance's category
#: label (the paper's, the default) or the instance's own true properties, which carry its
#: ripeness, temperature and size.
LABELS = ("category", "instance")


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


def perception_settings(perception) -> dict:
    """The perception backend and its settings, filled with the defaults.

    Parameters
    ----------
    perception : None, str or mapping
        None: the nu-SVR; a backend name (:func:`perception_backends`: the built-in
        :data:`PERCEPTION_BACKENDS`, the names given to :func:`register_perceiver` and the
        installed :data:`PERCEIVER_GROUP` entry points); or a mapping of settings, with
        ``"backend"`` naming a latent, registered or plugin backend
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
    if backend == "svr":  # no "backend" key: the keys of earlier runs stay valid
        return backend_spec("svr").settings(given)
    return {"backend": backend, **backend_spec(backend).settings(given)}


def perception_backends() -> tuple[str, ...]:
    """The perception backends: :data:`PERCEPTION_BACKENDS`, the names given to
    :func:`register_perceiver` (in registration order), then the installed entry points of
    :data:`PERCEIVER_GROUP` (sorted) whose names are neither.

    An entry point named like a built-in or registered backend is ignored, with a warning
    (once).
    """
    from beliefplan.planning.registry import find_plugins, warn_shadowed

    plugins = find_plugins(PERCEIVER_GROUP)
    named = (*PERCEPTION_BACKENDS, *_REGISTERED)
    for name in set(plugins) & set(named):
        for origin in plugins[name]:
            warn_shadowed(origin, "perception backend")
    return (*named, *(n for n in plugins if n not in named))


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


def _plugin_settings(backend: str, given: dict, factory, what: str) -> dict:
    """The settings of a plugin backend: its factory's defaults, overridden by ``given``."""
    params, open_ = _factory_params(factory, what)
    defaults = {k: v for k, v in params.items() if k not in _RUNTIME_KEYS}
    allowed = (*defaults, *(k for k in given if k not in _RUNTIME_KEYS)) if open_ else \
        tuple(defaults)
    return _settings(given, defaults, allowed, f"perception ({backend})")


def _plugin_fingerprint(backend: str) -> dict:
    """What of a plugin backend enters its models' cache key: its distribution, version,
    entry point and the source of the entry point's module (an editable install refits
    when that file changes; elsewhere in its package, a new version is needed)."""
    origin = perceiver_origin(backend)
    return {**origin.to_dict(), "module_sha256": _module_sha256(origin.value.partition(":")[0])}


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
    return DatasetConfig(n_probes=LATENT_PROBES_PER_INSTANCE * DatasetConfig().n_instances)


# ------------------------------------------------------------------------------ registry
@dataclass(frozen=True)
class PerceiverBackend:
    """One perception backend.

    Attributes
    ----------
    name : str
    settings : callable
        ``settings(given) -> dict``: the given settings (a mapping without ``"backend"``)
        over the backend's defaults, as plain JSON values; unknown ones are refused.
    build : callable
        ``build(settings, actions=, progress=, n_jobs=) -> Perceiver``: an unfitted
        perceiver (``actions``: the info actions the data set probes).
    modules : tuple of str
        The package's files (relative to ``beliefplan``) whose code shapes the fitted models:
        they enter the model cache's key.
    what : str
        How messages name it.
    fingerprint : callable or None
        See the attribute.
    """

    name: str
    settings: Callable[[dict], dict]
    build: Callable[..., object]
    modules: tuple[str, ...]
    what: str
    #: ``fingerprint() -> dict``: what of a backend from outside the package enters its
    #: models' cache key and a run's record (None: a built-in, keyed by ``modules``).
    fingerprint: Callable[[], dict] | None = None


#: Files of every backend's models: the contract, the categories and this registry.
_SHARED_MODULES = ("perception/base.py", "belief/categories.py", "experiment/perceivers.py")
_SVR_MODULES = ("perception/features.py", "perception/svr.py", "perception/svr_params.py",
                "perception/svr_fit.py", "perception/feature_spread.py", "perception/rbf.py",
                "perception/families.py", "perception/search.py", "perception/metrics.py",
                "perception/uncertainty.py", "perception/base.py", "belief/categories.py")
_LATENT_MODULES = ("perception/latent.py", "perception/latent_base.py",
                   "perception/latent_checkpoint.py", "perception/group_vae.py",
                   "perception/latent_filter.py", "perception/nets.py",
                   "perception/heads.py", "perception/kalman.py", "perception/signals.py",
                   "perception/sequences.py", "perception/training.py",
                   "perception/uncertainty.py", "perception/feature_spread.py",
                   "perception/rbf.py", "recording.py")


def _svr_settings(given: dict) -> dict:
    out = _settings(given, DEFAULT_SVR_SETTINGS, _PERCEPTION_KEYS, "perception")
    if "labels" in out and out["labels"] not in LABELS:
        raise UnknownNameError("perception labels", out["labels"], LABELS)
    return out


def _svr_build(settings: dict, *, actions, progress: bool, n_jobs: int):
    from beliefplan.perception import SVRPerceiver

    fs = settings["feature_sets"]
    if isinstance(fs, Mapping):
        # the mapping may name actions the data set does not probe
        fs = {a: s for a, s in fs.items() if a in set(actions)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in settings.items()
          if k not in ("feature_sets", "labels")}
    return SVRPerceiver(feature_sets=fs, n_jobs=n_jobs, **kw)


def _latent_settings(backend: str):
    def settings(given: dict) -> dict:
        cls = _latent_class(backend)
        # where the models train and whether a bar shows are not settings of the models
        defaults = {k: v for k, v in cls().get_params().items()
                    if k not in ("progress", "device")}
        return _settings(given, defaults, tuple(defaults), f"perception ({backend})")
    return settings


def _latent_build(backend: str):
    def build(settings: dict, *, actions, progress: bool, n_jobs: int):
        return _latent_class(backend)(progress=progress, **settings)
    return build


_BUILTINS = {
    "svr": PerceiverBackend("svr", _svr_settings, _svr_build, _SVR_MODULES,
                            "perception backend 'svr'"),
    **{b: PerceiverBackend(b, _latent_settings(b), _latent_build(b),
                           (*_SHARED_MODULES, *_LATENT_MODULES), f"perception backend {b!r}")
       for b in _LATENT_BACKENDS},
}


def _factory_backend(backend: str, factory, what: str, fingerprint) -> PerceiverBackend:
    """A backend built by calling a factory (an entry point's or a registered one) as
    ``factory(**settings)``, with its defaults as the settings' defaults."""

    def build(settings: dict, *, actions, progress: bool, n_jobs: int):
        params, _ = _factory_params(factory, what)
        # JSON lists back to tuples, as for the nu-SVR's settings
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in settings.items()}
        runtime = {"n_jobs": n_jobs, "progress": progress}
        kw.update({k: v for k, v in runtime.items() if k in params})
        return factory(**kw)

    return PerceiverBackend(backend, lambda given: _plugin_settings(backend, given, factory,
                                                                    what),
                            build, _SHARED_MODULES, what, fingerprint)


def _plugin_backend(backend: str) -> PerceiverBackend:
    factory, what = _plugin_factory(backend)
    return _factory_backend(backend, factory, what, lambda: _plugin_fingerprint(backend))


#: Backends given to :func:`register_perceiver`: name -> entry point.
_REGISTERED: dict[str, object] = {}
#: Stands for the code of a registered factory that has no source to hash (a lambda typed
#: into an interpreter): its models are never reused by another process.
_PROCESS_TOKEN = os.urandom(8).hex()


def _module_sha256(module_name: str | None):
    """The digest of a module's source file (None where it has none, e.g. ``__main__``
    run from a notebook)."""
    import importlib

    try:
        file = getattr(importlib.import_module(module_name), "__file__", None) \
            if module_name else None
        return hashlib.sha256(Path(file).read_bytes()).hexdigest() if file else None
    except (ImportError, OSError):
        return None


def _unwrapped(factory):
    """The function under ``functools.partial`` layers."""
    import functools

    while isinstance(factory, functools.partial):
        factory = factory.func
    return factory


def _entry_label(entry_point) -> str:
    """``"module:qualname"`` of a registered entry point (of the function a
    ``functools.partial`` wraps)."""
    if isinstance(entry_point, str):
        return entry_point
    base = _unwrapped(entry_point)
    module = getattr(base, "__module__", None) or "?"
    name = getattr(base, "__qualname__", None) or type(base).__qualname__
    return f"{module}:{name}"


def _registered_fingerprint(entry_point, factory) -> dict:
    """What identifies a registered factory's code: its label, its module's source and its
    own source (a partial's bound arguments too). Where neither source can be read, a token
    of this process stands for the code."""
    import functools
    import inspect

    label = _entry_label(entry_point)
    base = _unwrapped(factory)
    try:
        source = inspect.getsource(base)
    except (OSError, TypeError):
        source = None
    out = {"registered": label, "module_sha256": _module_sha256(label.partition(":")[0]),
           "source_sha256": hashlib.sha256(source.encode()).hexdigest() if source else None}
    if isinstance(factory, functools.partial):
        out["partial"] = repr(factory)
    if out["module_sha256"] is None and out["source_sha256"] is None:
        out["process"] = _PROCESS_TOKEN
    return out


def _registered_backend(backend: str) -> PerceiverBackend:
    from beliefplan.planning.registry import load_object

    entry_point = _REGISTERED[backend]
    what = f"perception backend {backend!r} (registered {_entry_label(entry_point)})"
    factory = load_object(entry_point, what) if isinstance(entry_point, str) else entry_point
    # its code enters the cache key: a registered factory edited in place refits its models
    return _factory_backend(backend, factory, what,
                            lambda: _registered_fingerprint(entry_point, factory))


def register_perceiver(name: str, entry_point, *, override: bool = False) -> None:
    """Register a perception backend under a name, as ``beliefplan.planning.register``
    does for planners: ``perception=name`` (or ``{"backend": name, ...}``, or
    ``--perception name`` in a script that registers it) then fits it.

    Parameters
    ----------
    name : str
        The backend's name; not a built-in one (:data:`PERCEPTION_BACKENDS`).
    entry_point : str or callable
        ``"module:attribute"`` (imported when first used) or a callable
        ``factory(**settings) -> Perceiver``. Every parameter needs a default
        (``factory()`` is the default model); ``n_jobs`` and ``progress``, where it takes
        them, are passed by the runner and are not settings.
    override : bool
        Replace an earlier registration of ``name`` (otherwise an error).

    Raises
    ------
    InvalidInputError
        For an empty or built-in name, a malformed entry point, or a name already
        registered without ``override=True``.

    Notes
    -----
    The models' cache key holds the entry point's name, its module's source and its own, so
    a new run after an edit refits. A run directory records them
    (``options.plugins.perceivers``); a resume needs the same factory registered again, and
    one whose code differs is refused before anything is fitted.
    """
    if not isinstance(name, str) or not name:
        raise InvalidInputError(f"perception backend name must be a non-empty string; got "
                                f"{name!r}")
    if name in PERCEPTION_BACKENDS:
        raise InvalidInputError(f"perception backend {name!r} is built in and cannot be "
                                "replaced; register yours under another name")
    from beliefplan.planning.registry import check_entry_point

    check_entry_point(f"perception backend {name!r}", entry_point)
    if name in _REGISTERED and not override:
        raise InvalidInputError(
            f"perception backend {name!r} is already registered (entry point "
            f"{_entry_label(_REGISTERED[name])!r}); pass override=True to replace it")
    _REGISTERED[name] = entry_point


def unregister_perceiver(name: str) -> None:
    """Remove a backend given to :func:`register_perceiver`.

    Raises
    ------
    UnknownNameError
        For a name that is not registered (lists the registered ones; built-in backends
        cannot be removed).
    """
    if name not in _REGISTERED:
        raise UnknownNameError("registered perception backend", name, tuple(_REGISTERED))
    del _REGISTERED[name]


def backend_spec(backend: str) -> PerceiverBackend:
    """The backend of that name: a built-in one, a registered one, else an installed entry
    point.

    Raises
    ------
    UnknownNameError
        For a name that is none of these (lists the known ones).
    InvalidInputError
        For an entry point that several distributions declare.
    """
    if backend in _BUILTINS:  # the built-in names win over entry points
        return _BUILTINS[backend]
    if isinstance(backend, str) and backend in _REGISTERED:
        from beliefplan.planning.registry import find_plugins, warn_shadowed

        for origin in find_plugins(PERCEIVER_GROUP).get(backend, ()):
            warn_shadowed(origin, "perception backend")
        return _registered_backend(backend)
    return _plugin_backend(backend)


def fit_perceiver(settings: dict, train, *, actions, progress: bool = False,
                  workers: int | None = None):
    """Build and fit a backend's perceiver on a data set's training split.

    Parameters
    ----------
    settings : dict
        :func:`perception_settings`' output.
    train : HapticDataset
        The training split (``recordings``, ``y``, ``y_true``, ``groups``).
    actions : sequence of str
        The info actions the data set probes.
    progress : bool
        Progress bars of the backends that have them.
    workers : int, optional
        Processes of the backends that take ``n_jobs`` (default: all cores).

    Returns
    -------
    Perceiver
        Fitted, with the attributes of :data:`~beliefplan.perception.base.FITTED_ATTRIBUTES`.

    Raises
    ------
    InvalidInputError
        A backend whose factory does not return a Perceiver, or whose fitted perceiver
        breaks the contract.
    """
    from beliefplan.perception.base import Perceiver, check_fitted_contract

    spec = backend_spec(settings.get("backend", "svr"))
    n_jobs = (os.cpu_count() or 1) if workers is None else int(workers)
    own = {k: v for k, v in settings.items() if k != "backend"}
    perceiver = spec.build(own, actions=tuple(actions), progress=progress, n_jobs=n_jobs)
    if not isinstance(perceiver, Perceiver):
        raise InvalidInputError(f"{spec.what} returned a {type(perceiver).__name__}, not a "
                                "beliefplan.perception.Perceiver")
    # the instance's own properties, or (the paper's) its category's label
    labels = train.y_true if settings.get("labels") == "instance" else train.y
    fitted = perceiver.fit(train.recordings, labels, train.groups)
    check_fitted_contract(fitted, perceiver, spec.what)
    return fitted
