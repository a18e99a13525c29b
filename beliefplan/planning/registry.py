"""Planners by string id, with lazy entry points (Gymnasium style).

``register("greedy", "beliefplan.planning.greedy:GreedyPlanner", n_samples=500)`` records
how to build a planner without importing it; :func:`make` imports the entry point on first
use and calls it as ``entry_point(table, **defaults, **kwargs)``. An entry point is a
``"module:attribute"`` string (the attribute may be dotted, ``"module:Class.factory"``) or a
callable; either way it must return a :class:`~beliefplan.planning.base.Planner`.

Built in: ``"greedy"`` (:class:`GreedyPlanner`), ``"greedy-1probe"`` (the same, held to
one probe per object: ``max_probes=1``), ``"random"`` (:class:`RandomPlanner`),
``"svr-nn"`` (:class:`SVRNNPlanner`), ``"mc"`` (:class:`~beliefplan.planning.mc.MCPlanner`),
``"pouct"`` (:class:`~beliefplan.planning.tree.TreePlanner`); the damage-aware
``"greedy-safe"``, ``"mc-safe"`` and ``"pouct-safe"`` (the same classes, to which
``run_task`` gives the kitchen's probe damage under ``probe_damage="spoils"``), and
``"greedy-safe-1probe"`` (``"greedy-safe"`` held to one probe per object).

Planners from other packages: an installed distribution's entry point in the group
:data:`PLANNER_GROUP` (``"beliefplan.planners"``) is a planner too, named by the entry
point's name and built as a registered one (``entry_point(table, **kwargs)``). Entry points
are discovered at each lookup and their modules imported only by :func:`make`.
A registered name (the built-ins, or one given to :func:`register`) wins over an entry point
of the same name, which is then ignored with a warning; two distributions whose entry points
share a name make that name an error until one is uninstalled or the name is registered.
:func:`find_plugins` and :class:`PluginOrigin` serve the perceivers' group
(``"beliefplan.perceivers"``, :mod:`beliefplan.experiment.models`) as well.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.planning.base import Planner

if TYPE_CHECKING:
    from beliefplan.rewards import RewardTable

__all__ = ["PLANNER_GROUP", "PlannerSpec", "PluginOrigin", "check_entry_point", "clash_error",
           "find_plugins", "load_object", "make", "planner_names", "register", "spec",
           "unregister", "warn_shadowed"]

#: The entry-point group of planners from other packages.
PLANNER_GROUP = "beliefplan.planners"


@dataclass(frozen=True)
class PluginOrigin:
    """Where a planner or perceiver from another package comes from: its entry point.

    Parameters
    ----------
    group : str
        The entry-point group, e.g. :data:`PLANNER_GROUP`.
    name : str
        The entry point's name: the id users type.
    value : str
        ``"module:attribute"``.
    distribution : str or None
        The name of the installed distribution that declares it (``pip install`` it).
    version : str or None
        That distribution's version.
    """

    group: str
    name: str
    value: str
    distribution: str | None = None
    version: str | None = None

    def to_dict(self) -> dict:
        """Plain JSON (what a run directory's ``options.plugins`` records)."""
        return {"group": self.group, "entry_point": self.value,
                "distribution": self.distribution, "version": self.version}

    @property
    def label(self) -> str:
        """``"'beliefplan.planners' entry point 'x' of dist 1.0"``, for messages."""
        dist = (f" of {self.distribution} {self.version or ''}".rstrip()
                if self.distribution else "")
        return f"{self.group!r} entry point {self.name!r}{dist}"


def find_plugins(group: str) -> dict[str, tuple[PluginOrigin, ...]]:
    """The installed entry points of a group, by name, without importing them.

    Parameters
    ----------
    group : str
        ``"beliefplan.planners"`` or ``"beliefplan.perceivers"``.

    Returns
    -------
    dict of str to tuple of PluginOrigin
        One origin per name, or several (by distribution name) when distributions clash
        over a name; names sorted.
    """
    found: dict[str, list[PluginOrigin]] = {}
    # read each call (a few ms): a package installed or removed meanwhile is seen
    for ep in importlib.metadata.entry_points(group=group):
        dist = getattr(ep, "dist", None)
        origin = PluginOrigin(group, ep.name, f"{ep.module}:{ep.attr}" if ep.attr else ep.value,
                              dist.metadata["Name"] if dist is not None else None,
                              dist.version if dist is not None else None)
        if origin not in found.setdefault(ep.name, []):
            found[ep.name].append(origin)
    return {name: tuple(sorted(found[name], key=lambda o: (o.distribution or "", o.value)))
            for name in sorted(found)}


_WARNED: set = set()


def warn_shadowed(origin: PluginOrigin, kind: str) -> None:
    """Warn, once per process, that a built-in or registered name hides an entry point."""
    if origin in _WARNED:
        return
    _WARNED.add(origin)
    warnings.warn(f"the {origin.label} is ignored: {kind} {origin.name!r} is built in or "
                  "registered, and that name wins; rename the entry point to use it",
                  UserWarning, stacklevel=3)


def clash_error(kind: str, origins: tuple[PluginOrigin, ...], hint: str = ""
                ) -> InvalidInputError:
    """The error for a name that several distributions' entry points declare."""
    dists = ", ".join(" ".join(filter(None, (o.distribution or "an unnamed distribution",
                                             o.version))) + f" ({o.value})" for o in origins)
    return InvalidInputError(
        f"{kind} {origins[0].name!r} is declared by several {origins[0].group!r} entry "
        f"points: {dists}; uninstall all but one of their distributions{hint}")


@dataclass(frozen=True)
class PlannerSpec:
    """How to build one registered planner.

    Parameters
    ----------
    name : str
        The registry id.
    entry_point : str or callable
        ``"module:attribute"`` or a callable ``(table, **kwargs) -> Planner``.
    kwargs : mapping
        Default keyword arguments, overridden by those given to :func:`make`.
    origin : PluginOrigin or None
        The entry point of another package it comes from; None when registered here.
    """

    name: str
    entry_point: str | Callable[..., Planner]
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    origin: PluginOrigin | None = None

    @property
    def label(self) -> str:
        """``"planner 'x'"``, with the entry point it comes from, for messages."""
        return f"planner {self.name!r}" + (f" ({self.origin.label})" if self.origin else "")

    def load(self) -> Callable[..., Planner]:
        """The entry point as a callable (imports a ``"module:attribute"`` string).

        Raises
        ------
        InvalidInputError
            When the module cannot be imported or lacks the attribute.
        """
        if callable(self.entry_point):
            return self.entry_point
        return load_object(self.entry_point, self.label)


def load_object(value: str, what: str) -> Callable:
    """Import a ``"module:attribute"`` entry point (the attribute may be dotted).

    Parameters
    ----------
    value : str
        The entry point.
    what : str
        What it is, to start the messages (e.g. ``"planner 'greedy'"``).

    Returns
    -------
    callable

    Raises
    ------
    InvalidInputError
        When the value is malformed, the module cannot be imported, lacks the attribute or
        the attribute is not callable.
    """
    module_name, sep, attr = value.partition(":")
    if not (sep and module_name and attr):
        raise InvalidInputError(f"{what}: entry point {value!r} is not 'module:attribute'")
    try:
        obj: Any = importlib.import_module(module_name)
    except ImportError as e:
        raise InvalidInputError(
            f"{what}: cannot import module {module_name!r} of entry point {value!r} ({e})"
        ) from e
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise InvalidInputError(
                f"{what}: entry point {value!r} names no attribute {part!r}"
            ) from None
    if not callable(obj):
        raise InvalidInputError(f"{what}: entry point {value!r} is not callable")
    return obj


_REGISTRY: dict[str, PlannerSpec] = {}


def check_entry_point(what: str, entry_point) -> None:
    """A callable or a ``"module:attribute"`` string, else an error starting with ``what``
    (e.g. ``"planner 'greedy'"``)."""
    if callable(entry_point):
        return
    if isinstance(entry_point, str):
        module_name, sep, attr = entry_point.partition(":")
        if sep and module_name and attr and ":" not in attr:
            return
    raise InvalidInputError(
        f"{what}: entry_point must be a callable or a 'module:attribute' string; "
        f"got {entry_point!r}"
    )


def register(name: str, entry_point: str | Callable[..., Planner], *,
             override: bool = False, **defaults) -> None:
    """Register a planner under a string id.

    Parameters
    ----------
    name : str
        The id, e.g. ``"greedy"`` (non-empty).
    entry_point : str or callable
        ``"module:attribute"`` (imported lazily, by :func:`make`) or a callable
        ``(table, **kwargs) -> Planner`` such as a Planner subclass.
    override : bool
        Replace an existing registration of ``name`` (otherwise an error).
    **defaults
        Default keyword arguments for the entry point.

    Raises
    ------
    InvalidInputError
        For an empty name, a malformed entry point, or a name already registered without
        ``override=True``.
    """
    if not isinstance(name, str) or not name:
        raise InvalidInputError(f"planner name must be a non-empty string; got {name!r}")
    check_entry_point(f"planner {name!r}", entry_point)
    if name in _REGISTRY and not override:
        raise InvalidInputError(
            f"planner {name!r} is already registered (entry point "
            f"{_REGISTRY[name].entry_point!r}); pass override=True to replace it"
        )
    _REGISTRY[name] = PlannerSpec(name, entry_point, MappingProxyType(dict(defaults)))


def unregister(name: str) -> None:
    """Remove a registered planner.

    Raises
    ------
    UnknownNameError
        For a name that is not registered (lists the registered ones).
    """
    if name not in _REGISTRY:
        raise UnknownNameError("planner", name, planner_names())
    del _REGISTRY[name]


def spec(name: str) -> PlannerSpec:
    """The registration of ``name``, or the installed entry point of that name.

    Returns
    -------
    PlannerSpec
        With ``origin`` set for an entry point of :data:`PLANNER_GROUP`.

    Raises
    ------
    UnknownNameError
        For a name neither registered nor an installed entry point (lists the known ones).
    InvalidInputError
        For a name that the entry points of several distributions declare.
    """
    if isinstance(name, str) and name in _REGISTRY:
        for origin in find_plugins(PLANNER_GROUP).get(name, ()):
            warn_shadowed(origin, "planner")
        return _REGISTRY[name]
    origins = find_plugins(PLANNER_GROUP).get(name, ()) if isinstance(name, str) else ()
    if not origins:
        raise UnknownNameError("planner", name, planner_names())
    if len(origins) > 1:
        raise clash_error("planner", origins, f", or register the one to use: register("
                          f"{name!r}, {origins[0].value!r})")
    return PlannerSpec(name, origins[0].value, MappingProxyType({}), origins[0])


def planner_names() -> tuple[str, ...]:
    """The planner ids: the registered ones in registration order, then the installed
    entry points of :data:`PLANNER_GROUP` (sorted) whose names are not registered."""
    return (*_REGISTRY, *(n for n in find_plugins(PLANNER_GROUP) if n not in _REGISTRY))


def make(name: str, table: RewardTable, **kwargs) -> Planner:
    """Build a registered planner.

    Parameters
    ----------
    name : str
        A registered id (see :func:`planner_names`).
    table : RewardTable
        The reward table the planner decides with.
    **kwargs
        Keyword arguments of the planner; they override the registered defaults.

    Returns
    -------
    Planner

    Raises
    ------
    UnknownNameError
        For an unregistered name (lists the registered ones).
    InvalidInputError
        For keyword arguments the planner does not accept (lists those it does), an entry
        point that cannot be imported, or one that does not return a Planner.
    """
    s = spec(name)
    factory = s.load()
    merged = {**s.kwargs, **kwargs}
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):  # some builtins have no signature; let the call decide
        sig = None
    if sig is not None:
        try:
            sig.bind(table, **merged)
        except TypeError:
            accepted = [p for p in list(sig.parameters)[1:]
                        if sig.parameters[p].kind not in (inspect.Parameter.VAR_POSITIONAL,
                                                          inspect.Parameter.VAR_KEYWORD)]
            takes_any = any(p.kind == inspect.Parameter.VAR_KEYWORD
                            for p in sig.parameters.values())
            rejected = sorted(set(merged) - set(accepted)) if not takes_any else []
            raise InvalidInputError(
                f"planner {name!r} does not accept the arguments {rejected or sorted(merged)}; "
                f"it accepts: {', '.join(accepted) or 'none besides the table'}"
            ) from None
    planner = factory(table, **merged)
    if not isinstance(planner, Planner):
        raise InvalidInputError(
            f"{s.label}: entry point {s.entry_point!r} returned a "
            f"{type(planner).__name__}, not a Planner"
        )
    return planner


register("greedy", "beliefplan.planning.greedy:GreedyPlanner")
register("random", "beliefplan.planning.random:RandomPlanner")
register("svr-nn", "beliefplan.planning.svrnn:SVRNNPlanner")
register("mc", "beliefplan.planning.mc:MCPlanner")
register("pouct", "beliefplan.planning.tree:TreePlanner")
# greedy held to one probe per object: paired with greedy, what later probes add
register("greedy-1probe", "beliefplan.planning.greedy:GreedyPlanner", max_probes=1)
# damage-aware: run_task gives them the kitchen's probe damage under probe_damage="spoils"
register("greedy-safe", "beliefplan.planning.greedy:GreedyPlanner")
# the damage-aware greedy held to one probe: paired with greedy-safe, what its later probes add
register("greedy-safe-1probe", "beliefplan.planning.greedy:GreedyPlanner", max_probes=1)
register("mc-safe", "beliefplan.planning.mc:MCPlanner")
register("pouct-safe", "beliefplan.planning.tree:TreePlanner")
