"""Planners by string id, with lazy entry points (Gymnasium style).

``register("greedy", "beliefplan.planning.greedy:GreedyPlanner", n_samples=500)`` records
how to build a planner without importing it; :func:`make` imports the entry point on first
use and calls it as ``entry_point(table, **defaults, **kwargs)``. An entry point is a
``"module:attribute"`` string (the attribute may be dotted, ``"module:Class.factory"``) or a
callable; either way it must return a :class:`~beliefplan.planning.base.Planner`.

Built in: ``"greedy"`` (:class:`GreedyPlanner`), ``"random"`` (:class:`RandomPlanner`),
``"svr-nn"`` (:class:`SVRNNPlanner`), ``"mc"`` (:class:`~beliefplan.planning.mc.MCPlanner`),
``"pouct"`` (:class:`~beliefplan.planning.tree.TreePlanner`).
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.planning.base import Planner

if TYPE_CHECKING:
    from beliefplan.rewards import RewardTable

__all__ = ["PlannerSpec", "make", "planner_names", "register", "spec", "unregister"]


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
    """

    name: str
    entry_point: str | Callable[..., Planner]
    kwargs: Mapping[str, Any] = field(default_factory=dict)

    def load(self) -> Callable[..., Planner]:
        """The entry point as a callable (imports a ``"module:attribute"`` string).

        Raises
        ------
        InvalidInputError
            When the module cannot be imported or lacks the attribute.
        """
        if callable(self.entry_point):
            return self.entry_point
        module_name, attr = self.entry_point.split(":")
        try:
            obj: Any = importlib.import_module(module_name)
        except ImportError as e:
            raise InvalidInputError(
                f"planner {self.name!r}: cannot import module {module_name!r} of entry point "
                f"{self.entry_point!r} ({e})"
            ) from e
        for part in attr.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise InvalidInputError(
                    f"planner {self.name!r}: entry point {self.entry_point!r} names no "
                    f"attribute {part!r}"
                ) from None
        if not callable(obj):
            raise InvalidInputError(
                f"planner {self.name!r}: entry point {self.entry_point!r} is not callable"
            )
        return obj


_REGISTRY: dict[str, PlannerSpec] = {}


def _check_entry_point(name: str, entry_point) -> None:
    if callable(entry_point):
        return
    if isinstance(entry_point, str):
        module_name, sep, attr = entry_point.partition(":")
        if sep and module_name and attr and ":" not in attr:
            return
    raise InvalidInputError(
        f"planner {name!r}: entry_point must be a callable or a 'module:attribute' string; "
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
    _check_entry_point(name, entry_point)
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
    """The registration of ``name``; UnknownNameError lists the registered planners."""
    try:
        return _REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownNameError("planner", name, planner_names()) from None


def planner_names() -> tuple[str, ...]:
    """The registered planner ids, in registration order."""
    return tuple(_REGISTRY)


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
            f"planner {name!r}: entry point {s.entry_point!r} returned a "
            f"{type(planner).__name__}, not a Planner"
        )
    return planner


register("greedy", "beliefplan.planning.greedy:GreedyPlanner")
register("random", "beliefplan.planning.random:RandomPlanner")
register("svr-nn", "beliefplan.planning.svrnn:SVRNNPlanner")
register("mc", "beliefplan.planning.mc:MCPlanner")
register("pouct", "beliefplan.planning.tree:TreePlanner")
