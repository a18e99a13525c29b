"""The fitted models' cache: ``models-<key>.pkl`` files next to the data sets.

The key hashes what decides the fit (the data set's key, the settings, the package's and
scikit-learn's versions, and the code of the modules that shape the models); a file is a
JSON header line (format, key, checksum) and the pickled
:class:`~beliefplan.experiment.models.FittedModels`, read back only when its checksum
matches.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import warnings
from importlib import resources
from pathlib import Path

from beliefplan import __version__
from beliefplan.errors import CacheError

__all__ = ["MODEL_FORMAT", "cache_models", "load_models", "models_key", "save_models"]

#: The cache file's format (its header's ``"format"``).
MODEL_FORMAT = 1


def _code_fingerprint(backend: str = "svr") -> str:
    """Hash of the modules that shape the fitted models (features, perception, categories)."""
    from beliefplan.experiment.perceivers import _SHARED_MODULES, PERCEPTION_BACKENDS, backend_spec

    digest = hashlib.sha256()
    here = resources.files("beliefplan")
    # a plugin's own code enters the key apart (models_key), so it is not imported here
    mods = (backend_spec(backend).modules if backend in PERCEPTION_BACKENDS
            else _SHARED_MODULES)
    for rel in mods:
        f = here.joinpath(*rel.split("/"))
        digest.update(rel.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def models_key(cfg, perception: dict, categories: dict, held: list | None = None) -> str:
    """The cache key (16 hex digits) of the models of a resolved data-set configuration,
    perception and category settings and held-out categories."""
    import sklearn

    from beliefplan.experiment.perceivers import PERCEPTION_BACKENDS, backend_spec

    backend = perception.get("backend", "svr")
    versions = {"sklearn": sklearn.__version__}
    if backend not in PERCEPTION_BACKENDS:  # a plugin's or a registered one's: its origin
        versions["plugin"] = backend_spec(backend).fingerprint()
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


def save_models(models, path: Path) -> None:
    """A JSON header line (format, key, checksum) followed by the pickled models."""
    payload = pickle.dumps(models, protocol=pickle.HIGHEST_PROTOCOL)
    header = json.dumps({"format": MODEL_FORMAT, "key": models.key,
                         "sha256": hashlib.sha256(payload).hexdigest()})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(header.encode() + b"\n" + payload)
    os.replace(tmp, path)  # a reader never sees half a file


def load_models(path: Path, key: str, expected: type):
    """Read :func:`save_models`' file; CacheError when it is damaged or not ours.

    The pickle is only unpickled after its checksum matched (the cache is the user's own
    directory; this guards against partial or corrupted files, not against tampering), and
    must hold an ``expected`` (``FittedModels``; passed in, so that this module does not
    import the one that imports it).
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
    if not isinstance(models, expected):
        raise CacheError(f"cached models {path} hold a {type(models).__name__}")
    return models


def cache_models(models, path: Path) -> None:
    """Write the models to the cache; a warning (not an error) when that fails."""
    try:
        save_models(models, path)
    except OSError as exc:
        # cache_models <- _fit <- its lambda <- cached_or_built <- fit_models <- its caller
        warnings.warn(f"could not cache the fitted models at {path}: {exc}", stacklevel=6)
