"""The :class:`RewardTable`: expert rewards per action and food category, interpolated over
the property space.

A table gives every action ``a`` a reward ``R[a, k]`` on each category ``k``'s prototype
property vector ``P[k]``. Between prototypes the reward is an inverse-distance-weighted mean
over the ``k`` nearest prototypes (Gemici & Saxena's "distance-weighted interpolation of
rewards of neighbouring object categories"):

.. math::

    r_a(y) = \\frac{\\sum_{i \\in N_k(y)} d_i^{-p} R[a, i]}{\\sum_{i \\in N_k(y)} d_i^{-p}},
    \\qquad d_i = \\lVert u(y) - u(P[i]) \\rVert_2 ,

where ``u(y) = (y - low) / (high - low)`` normalizes each property by the range of the table's
property space (:attr:`RewardTable.properties`), so that a property measured in newtons does
not outweigh one measured on [0, 1]; for the default space (six properties on [0, 1]) ``u``
is the identity. ``r_a(P[i]) = R[a, i]`` exactly. Being a convex combination, ``r_a(y)``
always lies within the range of the row ``R[a]``. The file format is described in
:mod:`beliefplan.rewards`.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.jsonfile import parse, read_text
from beliefplan.rewards.checks import _check_contents
from beliefplan.rewards.fileformat import (
    DEFAULT_K,
    DEFAULT_POWER,
    KINDS,
    MAX_ABS_REWARD,
    PROTOTYPE_RANGE,
    RewardFileError,
    _parse,
    _readonly,
)
from beliefplan.rewards.interpolation import inverse_distance_weights
from beliefplan.rewards.writing import _table_dict, _table_text

__all__ = ["BUILTIN_TABLES", "KINDS", "MAX_ABS_REWARD", "PROTOTYPE_RANGE", "RewardFileError",
           "RewardTable", "UnknownRewardTableError", "UnknownSubgoalError", "load_table"]

#: Built-in tables by name -> data file inside :mod:`beliefplan.rewards`.
BUILTIN_TABLES: Mapping[str, str] = MappingProxyType({"expert": "expert.json"})


class UnknownRewardTableError(UnknownNameError):
    """A string is neither a built-in table name nor an existing file.

    Parameters
    ----------
    name : str
        The string that was given.
    known : iterable of str
        The built-in table names.
    """

    def __init__(self, name: str, known):
        super().__init__("reward table", name, known)
        self.args = (f"no built-in reward table {name!r} (built-in: {', '.join(self.known)}) "
                     "and no such file",)

    def __reduce__(self):
        return (type(self), (self.name, self.known))


class UnknownSubgoalError(UnknownNameError):
    """A reward table has no task action for a subgoal.

    Parameters
    ----------
    subgoal : str
        The subgoal that was asked for.
    known : iterable of str
        The table's subgoals.
    table : str
        The table, as :attr:`RewardTable.label` names it.
    """

    def __init__(self, subgoal, known, table: str):
        super().__init__("subgoal", subgoal, known)
        self.table = table
        self.args = (f"reward table {table} has no task action for subgoal {subgoal!r}; its "
                     f"subgoals: {', '.join(self.known) or '(none)'}",)

    def __reduce__(self):
        return (type(self), (self.name, self.known, self.table))


class RewardTable:
    """Rewards of actions over the property space, interpolated between category prototypes.

    Immutable: the arrays are read-only and :meth:`with_rewards` returns a modified copy.
    Build one with :meth:`load` (a built-in name or a JSON file) or :meth:`from_dict`.
    Every table, however built, is checked here: prototype properties must lie in the
    bounds of its property space (:data:`PROTOTYPE_RANGE` for the default one) and rewards
    be finite with magnitude at most
    :data:`MAX_ABS_REWARD`, so that the interpolation cannot overflow.

    Parameters
    ----------
    name : str
        The table's name.
    categories : sequence of str, length K
        Food category names.
    prototypes : array_like, shape (K, d)
        Prototype property vector of each category, in the units of ``properties`` (axes as
        in its ``names``; :data:`beliefplan.properties.PROPERTIES` by default).
    actions : sequence of str, length A
        Action names.
    kinds : sequence of str, length A
        ``"info"`` or ``"task"`` per action.
    subgoals : sequence of (str or None), length A
        The subgoal a task action serves; ``None`` for info actions.
    rewards : array_like, shape (A, K)
        Reward of each action on each category's prototype.
    k : int
        Number of nearest prototypes the interpolation uses (clipped to K; prototypes tied
        with the k-th nearest are all used).
    power : float
        Inverse-distance power ``p`` (> 0); larger values stay closer to the nearest one.
    notes : mapping of str to str, optional
        Per-action explanations, kept for :meth:`save`.
    table_notes : str, optional
        A note on the whole table.
    learned_from : sequence of str, optional
        The categories whose outcomes a learned table was fitted on (None: not learned).
    source : str, optional
        Where the table came from (a file, ``"<built-in expert>"``, ...), named in errors;
        None for a table built in code.
    properties : PropertySpace, optional
        The property space of the prototypes (names, bounds, units); its dimension must be
        the prototypes' d. Default: :data:`~beliefplan.properties.DEFAULT_SPACE` for d = 6,
        and for another d a unitless space on [0, 1] with names ``property_0``, ...
    outcomes : InstanceOutcomes, optional
        Outcome models of some task actions (:mod:`beliefplan.rewards.instance`): those
        actions' rewards at a point ``y`` are ``2 p(y) - 1``, the model's success
        probability read at ``y`` itself rather than interpolated from the prototypes.
        None (default): every reward is interpolated.

    Raises
    ------
    RewardFileError
        For a prototype property outside the space's bounds or a reward that is not
        finite or exceeds :data:`MAX_ABS_REWARD` in magnitude; names ``source`` (or the
        table's name), the field and the value.
    InvalidInputError
        For names, shapes (prototypes of another dimension than ``properties``), kinds or
        interpolation settings that do not fit together.

    Attributes
    ----------
    categories : tuple of str, length K
    prototypes : numpy.ndarray, shape (K, d), read-only
    properties : PropertySpace
        The space of dimension d the prototypes (and the points :meth:`reward` takes)
        live in.
    actions : tuple of str, length A
    kinds : tuple of str, length A
    action_subgoals : tuple of (str or None), length A
        Per action; see :attr:`subgoals` for the distinct subgoal names.
    rewards : numpy.ndarray, shape (A, K), read-only
    k : int
    power : float
    source : str or None
    outcomes : InstanceOutcomes or None
    """

    __slots__ = ("_a_index", "_c_index", "_out_cols", "_unit_protos", "action_subgoals",
                 "actions", "categories", "k", "kinds", "learned_from", "name", "notes",
                 "outcomes", "power", "properties", "prototypes", "rewards", "source",
                 "table_notes")

    def __init__(self, name, categories, prototypes, actions, kinds, subgoals, rewards, *,
                 k=DEFAULT_K, power=DEFAULT_POWER, notes=None, table_notes=None,
                 learned_from=None, source=None, properties=None, outcomes=None):
        set_ = object.__setattr__
        cats = tuple(str(c) for c in categories)
        acts = tuple(str(a) for a in actions)
        protos = _readonly(prototypes)
        rew = _readonly(rewards)
        kinds = tuple(kinds)
        subs = tuple(subgoals)
        space, unit, power = _check_contents(name, cats, protos, acts, kinds, subs, rew, k=k,
                                             power=power, source=source,
                                             properties=properties)
        K = len(cats)
        set_(self, "name", str(name))
        set_(self, "categories", cats)
        set_(self, "prototypes", protos)
        set_(self, "properties", space)
        set_(self, "_unit_protos", unit)
        set_(self, "actions", acts)
        set_(self, "kinds", kinds)
        set_(self, "action_subgoals", subs)
        set_(self, "rewards", rew)
        set_(self, "k", int(min(k, K)))
        set_(self, "power", power)
        set_(self, "notes", MappingProxyType({a: str(n) for a, n in (notes or {}).items()
                                              if a in acts}))
        set_(self, "table_notes", table_notes)
        set_(self, "learned_from", None if learned_from is None
             else tuple(str(c) for c in learned_from))
        set_(self, "source", None if source is None else str(source))
        set_(self, "_a_index", MappingProxyType({a: i for i, a in enumerate(acts)}))
        set_(self, "_c_index", MappingProxyType({c: i for i, c in enumerate(cats)}))
        set_(self, "outcomes", outcomes)
        if outcomes is not None and not hasattr(outcomes, "columns"):
            raise InvalidInputError(f"outcomes must be InstanceOutcomes; got "
                                    f"{type(outcomes).__name__}")
        set_(self, "_out_cols", () if outcomes is None else outcomes.columns(self))

    def __setattr__(self, key, value):
        raise AttributeError(f"RewardTable is immutable; cannot set {key!r} "
                             "(use with_rewards for a modified copy)")

    def __delattr__(self, key):
        raise AttributeError(f"RewardTable is immutable; cannot delete {key!r}")

    def __reduce__(self):  # pickling (e.g. to worker processes) rebuilds through the checks
        seen = getattr(self.outcomes, "seen_extent", None)
        return (_rebuild, (self.to_dict(), self.source, None if seen is None else seen.tolist()))

    @property
    def seen_extent(self):
        """The object's extent this table's outcome models are read at
        (:meth:`seeing`), or None."""
        return getattr(self.outcomes, "seen_extent", None)

    @property
    def label(self) -> str:
        """The table's name and, where known, its source, e.g. ``'mine' (tables/mine.json)``."""
        if self.source is None or self.source == self.name:
            return repr(self.name)
        return f"{self.name!r} ({self.source})"

    def __repr__(self) -> str:
        return (f"RewardTable(name={self.name!r}, categories={len(self.categories)}, "
                f"actions={len(self.actions)}, k={self.k}, power={self.power})")

    # ----------------------------------------------------------------- loading and saving
    @classmethod
    def load(cls, name_or_path: str | os.PathLike) -> RewardTable:
        """Load a built-in table by name or a table file by path.

        Parameters
        ----------
        name_or_path : str or path-like
            A name in :data:`BUILTIN_TABLES` (``"expert"``), or the path of a JSON file in
            the format of :mod:`beliefplan.rewards`. A string counts as a path when it is
            not a built-in name and ends in ``.json``, contains a path separator or names an
            existing file.

        Returns
        -------
        RewardTable

        Raises
        ------
        UnknownRewardTableError
            (an :class:`~beliefplan.errors.UnknownNameError`) for a string that is neither a
            built-in name nor a path; says so and lists the built-in names.
        RewardFileError
            (an :class:`~beliefplan.errors.InvalidInputError`) for a missing or malformed
            file, naming the file and the field (and the line for JSON syntax errors); for a
            path-like string that names no file, it lists the built-in names too.
        """
        if isinstance(name_or_path, str) and name_or_path in BUILTIN_TABLES:
            res = resources.files("beliefplan.rewards").joinpath(BUILTIN_TABLES[name_or_path])
            return cls._from_text(res.read_text(encoding="utf-8"), f"<built-in {name_or_path}>")
        if isinstance(name_or_path, os.PathLike):
            path = Path(name_or_path)
        elif isinstance(name_or_path, str):
            s = name_or_path
            looks_like_path = s.endswith(".json") or "/" in s or os.sep in s
            # a name that misses both may be a mistyped built-in name or path: say both
            if not (looks_like_path or Path(s).is_file()):
                raise UnknownRewardTableError(s, BUILTIN_TABLES)
            if not Path(s).exists():
                raise RewardFileError(s, None, "no such file, and no built-in table of that "
                                               f"name (built-in: {', '.join(BUILTIN_TABLES)})")
            path = Path(s)
        else:
            raise InvalidInputError("name_or_path must be a built-in table name or a path; "
                                    f"got {type(name_or_path).__name__}")
        return cls._from_text(read_text(path, RewardFileError), str(path))

    @classmethod
    def _from_text(cls, text: str, source: str) -> RewardTable:
        return cls.from_dict(parse(text, source, RewardFileError), source=source)

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>") -> RewardTable:
        """Build a table from the file format's structure (parsed JSON).

        Parameters
        ----------
        data : mapping
            See :mod:`beliefplan.rewards` for the format.
        source : str
            Named in error messages; kept as :attr:`source`.

        Raises
        ------
        RewardFileError
            Naming ``source`` and the offending field.
        """
        if isinstance(data, Mapping) and not isinstance(data, dict):
            data = dict(data)
        args = _parse(data, source)
        return cls(args.pop("name"), **args, source=source)

    def to_dict(self) -> dict:
        """The table in the file format (plain JSON types; round-trips through :meth:`from_dict`).
        """
        return _table_dict(self)

    def save(self, path: str | os.PathLike) -> Path:
        """Write the table as JSON in the format :meth:`load` reads (floats written exactly).

        Parameters
        ----------
        path : str or path-like

        Returns
        -------
        pathlib.Path
            The path written.
        """
        text = _table_text(self.to_dict())
        path = Path(path)
        try:
            path.write_text(text + "\n", encoding="utf-8")
        except OSError as exc:
            raise InvalidInputError(f"cannot write the reward table to {path}: "
                                    f"{exc.strerror or exc}") from None
        return path

    # ----------------------------------------------------------------------------- lookup
    def action_index(self, action: str) -> int:
        """Row of ``action`` in :attr:`rewards`; UnknownNameError lists the actions."""
        try:
            return self._a_index[action]
        except (KeyError, TypeError):
            raise UnknownNameError("action", action, self.actions) from None

    def category_index(self, category: str) -> int:
        """Column of ``category`` in :attr:`rewards`; UnknownNameError lists the categories."""
        try:
            return self._c_index[category]
        except (KeyError, TypeError):
            raise UnknownNameError("food category", category, self.categories) from None

    @property
    def info_actions(self) -> tuple[str, ...]:
        """The information-gathering actions, in table order."""
        return tuple(a for a, k in zip(self.actions, self.kinds, strict=True) if k == "info")

    @property
    def task_actions(self) -> tuple[str, ...]:
        """The task-oriented actions, in table order."""
        return tuple(a for a, k in zip(self.actions, self.kinds, strict=True) if k == "task")

    @property
    def subgoals(self) -> tuple[str, ...]:
        """The distinct subgoals of the task actions, in order of first appearance."""
        return tuple(dict.fromkeys(s for s in self.action_subgoals if s is not None))

    def actions_for(self, subgoal: str) -> tuple[str, ...]:
        """The task actions of ``subgoal``.

        Raises
        ------
        UnknownSubgoalError
            (an :class:`~beliefplan.errors.UnknownNameError`) naming the table
            (:attr:`label`) and listing its subgoals.
        """
        acts = tuple(a for a, s in zip(self.actions, self.action_subgoals, strict=True)
                     if s == subgoal)
        if not acts:
            raise UnknownSubgoalError(subgoal, self.subgoals, self.label)
        return acts

    # ------------------------------------------------------------------------ interpolation
    def _weights(self, y) -> tuple[np.ndarray, bool]:
        """Normalized interpolation weights, shape (n, K), and whether y was one point.

        Weights are ``d^-p`` on the ``k`` nearest prototypes (all prototypes tied with the
        k-th nearest included, so ties never depend on sort order) and 0 elsewhere.
        """
        try:
            arr = np.asarray(y)
            # complex values would lose their imaginary part in the cast
            arr = None if np.iscomplexobj(arr) else np.asarray(arr, dtype=float)
        except (TypeError, ValueError):  # strings, ragged lists, None
            arr = None
        space = self.properties
        d = space.dim
        if arr is None:
            raise InvalidInputError(f"y must be a real array of shape ({d},) or (n, {d}); got "
                                    f"{type(y).__name__} {y!r:.60}")
        single = arr.ndim == 1
        if arr.ndim not in (1, 2) or arr.shape[-1] != d:
            # name both dimensions: the likeliest cause is a belief of another space
            why = (f"y has d = {arr.shape[-1]} properties per point but reward table "
                   f"{self.label} is over d = {d}: " if arr.ndim in (1, 2) else "")
            raise InvalidInputError(f"{why}y must have shape ({d},) or (n, {d}) over "
                                    f"{space.names}; got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError("y contains NaN or inf")
        # Points outside the space's bounds are allowed: Gaussian belief samples can fall
        # there. Distances are measured in normalized coordinates, as the prototypes'.
        arr = arr.reshape(-1, d)
        return inverse_distance_weights(space.normalize(arr), self._unit_protos, self.k,
                                        self.power), single

    def interpolation_weights(self, y) -> np.ndarray:
        """The inverse-distance weights over the prototypes, shape (n, K), for y (n, d).

        Every interpolated reward is linear in them: ``reward(a, y) = weights @
        rewards[a]`` (what :mod:`beliefplan.rewards.calibrate` relies on).
        """
        return self._weights(y)[0]

    def reward(self, action: str, y) -> np.ndarray | float:
        """Interpolated reward of one action.

        Parameters
        ----------
        action : str
        y : array_like, shape (n, d) or (d,)
            Points in the table's property space, in its units (finite; need not lie in its
            bounds). A (d,) array is one point, also for d = 1.

        Returns
        -------
        numpy.ndarray, shape (n,), or float for y of shape (d,)

        Raises
        ------
        UnknownNameError
            For an unknown action (lists the table's actions).
        InvalidInputError
            For y of the wrong shape (another dimension than the table's: naming both) or
            with non-finite values.
        """
        i = self.action_index(action)
        w, single = self._weights(y)
        out = w @ self.rewards[i]
        if i in self._out_cols:
            out = self._instance_rewards(y)[:, self._out_cols.index(i)]
        return float(out[0]) if single else out

    def rewards_all(self, y) -> np.ndarray:
        """Interpolated rewards of every action at once.

        Parameters
        ----------
        y : array_like, shape (n, d) or (d,)

        Returns
        -------
        numpy.ndarray, shape (n, A), or (A,) for y of shape (d,)
            Column ``j`` is ``reward(actions[j], y)``.
        """
        w, single = self._weights(y)
        out = w @ self.rewards.T
        if self._out_cols:
            out[:, list(self._out_cols)] = self._instance_rewards(y)
        return out[0] if single else out

    @property
    def reads_extent(self) -> bool:
        """Whether the table's outcome models need the object's measured extent
        (:meth:`seeing`) before they can reward a task action."""
        return bool(getattr(self.outcomes, "reads_extent", False))

    def seeing(self, extent) -> RewardTable:
        """A copy whose outcome models read one object's measured extent.

        Parameters
        ----------
        extent : array_like, shape (c,)
            What the camera measured of the object before any probe
            (:func:`beliefplan.sim.vision.look`), m.

        Returns
        -------
        RewardTable
            ``self`` when the table's rewards do not read an extent.

        Raises
        ------
        InvalidInputError
            For a table already read at an extent, or an extent that is not its models'
            number of lengths in metres.
        """
        if getattr(self.outcomes, "seen_extent", None) is not None:
            raise InvalidInputError(f"reward table {self.label} is already read at one "
                                    "object's extent; call seeing on the table itself")
        if not self.reads_extent:
            return self
        return self._replaced(outcomes=self.outcomes.seeing(extent))

    def _replaced(self, categories=None, prototypes=None, rewards=None, outcomes=None):
        """A copy with some parts replaced, rebuilt through the constructor's checks."""
        return RewardTable(
            self.name, self.categories if categories is None else categories,
            self.prototypes if prototypes is None else prototypes, self.actions, self.kinds,
            self.action_subgoals, self.rewards if rewards is None else rewards, k=self.k,
            power=self.power, notes=self.notes, table_notes=self.table_notes,
            learned_from=self.learned_from, source=self.source, properties=self.properties,
            outcomes=self.outcomes if outcomes is None else outcomes)

    def _instance_rewards(self, y) -> np.ndarray:
        """``2 p - 1`` of the outcome models' actions at y (already checked), (n, m)."""
        u = self.properties.normalize(np.asarray(y, dtype=float).reshape(-1, self.properties.dim))
        return 2.0 * self.outcomes.probabilities(u) - 1.0

    # ---------------------------------------------------------------------------- editing
    def with_rewards(self, action: str, rewards) -> RewardTable:
        """A copy with some or all of ``action``'s rewards replaced.

        Parameters
        ----------
        action : str
        rewards : mapping of str to float, or array_like of shape (K,)
            New rewards by category name (the others stay), or a full row in category order.

        Returns
        -------
        RewardTable
        """
        i = self.action_index(action)
        new = np.array(self.rewards)
        if isinstance(rewards, Mapping):
            for cat, r in rewards.items():
                j = self.category_index(cat)
                if isinstance(r, bool) or not isinstance(r, int | float | np.number):
                    raise InvalidInputError(f"reward of {action!r} on {cat!r} must be a "
                                            f"number; got {r!r}")
                new[i, j] = r
        else:
            row = np.asarray(rewards, dtype=float)
            if row.shape != (len(self.categories),):
                raise InvalidInputError(f"rewards for {action!r} must have shape "
                                        f"(K,) = ({len(self.categories)},); got {row.shape}")
            new[i] = row
        if not np.all(np.isfinite(new[i])):
            raise InvalidInputError(f"rewards for {action!r} must be finite")
        return self._replaced(rewards=new)

    def without_categories(self, names) -> RewardTable:
        """A copy without some categories' prototypes and reward columns.

        Parameters
        ----------
        names : iterable of str
            Categories to drop; names the table lacks are ignored (a held-out category may
            be one it never had).

        Returns
        -------
        RewardTable
            ``self`` when nothing is dropped.

        Raises
        ------
        InvalidInputError
            When no category would remain.
        """
        drop = set(names)
        keep = [j for j, c in enumerate(self.categories) if c not in drop]
        if len(keep) == len(self.categories):
            return self
        if not keep:
            raise InvalidInputError(f"reward table {self.name!r}: dropping "
                                    f"{', '.join(sorted(drop))} leaves no category")
        return self._replaced(categories=tuple(self.categories[j] for j in keep),
                              prototypes=self.prototypes[keep], rewards=self.rewards[:, keep])


def _rebuild(data: dict, source: str | None = None, extent=None) -> RewardTable:
    args = _parse(data, "<pickle>" if source is None else source)
    table = RewardTable(args.pop("name"), **args, source=source)
    return table if extent is None else table.seeing(extent)


#: Load a table by built-in name or path (same as :meth:`RewardTable.load`).
load_table = RewardTable.load
