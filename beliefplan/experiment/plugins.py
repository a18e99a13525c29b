"""Planners and perceivers of other packages, or registered in the running process, in a
run's record: what ``config.json`` keeps of them (``options.plugins``) and the check a
resume makes before anything is fitted.

The planners are found by :mod:`beliefplan.planning.registry`, the perceivers by
:mod:`beliefplan.experiment.perceivers`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping

from beliefplan.errors import UnknownNameError

__all__ = ["check_plugins", "plugin_record"]


def plugin_record(names, perception) -> dict:
    """``options.plugins`` of config.json: the entry points of other packages that a run
    uses, by kind and name (:meth:`~beliefplan.planning.registry.PluginOrigin.to_dict`).

    Parameters
    ----------
    names : sequence of str
        The run's strategies.
    perception : mapping or None
        The run's recorded perception settings.

    Returns
    -------
    dict
        ``{"planners": {...}, "perceivers": {...}}``, each only where a plugin is used; a
        perceiver given to :func:`~beliefplan.experiment.perceivers.register_perceiver` as
        its code's fingerprint (``{"registered": "module:attribute", ...}``).
    """
    from beliefplan.experiment.perceivers import (
        _REGISTERED,
        PERCEPTION_BACKENDS,
        backend_spec,
        perceiver_origin,
    )
    from beliefplan.planning.registry import spec

    out = {}
    planners = {s: o.to_dict() for s in names if (o := spec(s).origin) is not None}
    if planners:
        out["planners"] = planners
    backend = perception.get("backend") if isinstance(perception, Mapping) else None
    if backend in _REGISTERED:  # registered in the running process: its code's fingerprint
        out["perceivers"] = {backend: backend_spec(backend).fingerprint()}
    elif backend is not None and backend not in PERCEPTION_BACKENDS:
        out["perceivers"] = {backend: perceiver_origin(backend).to_dict()}
    return out


def check_plugins(cfg: dict, where: str, perceiver: bool) -> None:
    """A resumed run's planners (and perceiver) must be found, before anything is fitted.

    A missing one fails with a :class:`~beliefplan.errors.MissingPluginError` saying what
    to install (the distribution ``options.plugins`` recorded); a planner of another version
    than the run's is warned about, a perceiver's is refused (its models would differ).

    Parameters
    ----------
    cfg : dict
        The run's ``config.json``.
    where : str
        The file, for the messages.
    perceiver : bool
        Whether the perceiver will be fitted (not given as models) and so must be found.
    """
    from beliefplan.errors import MissingPluginError
    from beliefplan.experiment.perceivers import (
        _REGISTERED,
        PERCEIVER_GROUP,
        PERCEPTION_BACKENDS,
        backend_spec,
        perceiver_origin,
        perception_backends,
    )
    from beliefplan.experiment.rundir import RunDirError
    from beliefplan.planning.registry import PLANNER_GROUP, planner_names, spec

    rec = cfg["options"].get("plugins") or {}
    if not isinstance(rec, dict) or not all(isinstance(v, dict) for v in rec.values()):
        raise RunDirError(where, "options.plugins", f"must map kinds to objects; got {rec!r}")

    def recorded(kind: str, name: str) -> dict:
        r = rec.get(kind, {}).get(name)
        return r if isinstance(r, dict) else {}

    def provider(origin) -> tuple:
        return (origin.distribution, origin.version) if origin is not None else (None, None)

    for s in cfg["strategies"]:
        r = recorded("planners", s)
        try:
            origin = spec(s).origin
        except UnknownNameError:
            raise MissingPluginError(
                "planner", s, PLANNER_GROUP, planner_names(), where, r.get("distribution"),
                r.get("version"), hint=f", or register it (beliefplan.planning.register("
                f"{s!r}, 'module:attribute'))") from None
        if r and provider(origin) != (r.get("distribution"), r.get("version")):
            now = (" ".join(filter(None, provider(origin))) or "?") if origin else \
                "built in or registered"
            warnings.warn(f"{where}: planner {s!r} came from {r.get('distribution')} "
                          f"{r.get('version')} in the run; now {now}: the resumed trials "
                          "may differ", stacklevel=3)
    perc = cfg["options"].get("perception")
    backend = perc.get("backend") if isinstance(perc, dict) else None
    if not perceiver or not isinstance(backend, str) or backend in PERCEPTION_BACKENDS:
        return
    r = recorded("perceivers", backend)
    field = f"options.plugins.perceivers.{backend}"
    if backend in _REGISTERED:  # its models would differ if its code did: refused now
        now = backend_spec(backend).fingerprint()
        if "registered" not in r:
            raise RunDirError(where, field, f"the run's perceiver {backend!r} came from "
                              f"{r.get('distribution') or 'an entry point'}; a perceiver "
                              f"registered under that name ({now['registered']}) hides it "
                              "now: unregister it to resume")
        if r != now:
            raise RunDirError(where, field, f"perceiver {backend!r} is registered as "
                              f"{now['registered']}, whose code differs from the factory the "
                              f"run registered ({r['registered']}): its models would differ; "
                              "register the run's factory to resume")
        return
    if "registered" in r:
        label = r["registered"]
        module = label.partition(":")[0]
        how = (f"beliefplan.register_perceiver({backend!r}, {label!r})"
               if module not in ("__main__", "?") and "<" not in label
               else f"beliefplan.register_perceiver({backend!r}, factory) with the "
                    f"factory it used ({label})")
        raise RunDirError(where, field, f"the run used perceiver {backend!r} registered in "
                          f"its process, which is not registered now: {how}, then resume")
    try:
        origin = perceiver_origin(backend)
    except UnknownNameError:
        raise MissingPluginError("perceiver", backend, PERCEIVER_GROUP, perception_backends(),
                                 where, r.get("distribution"), r.get("version")) from None
    if r and provider(origin) != (r.get("distribution"), r.get("version")):
        raise RunDirError(where, f"options.plugins.perceivers.{backend}",
                          f"the run's perceiver came from {r.get('distribution')} "
                          f"{r.get('version')}; {' '.join(filter(None, provider(origin)))} is "
                          "installed, whose models would differ: install "
                          f"'{r.get('distribution')}=={r.get('version')}' to resume")
