"""The planner contract: given a belief and a subgoal, name the next action.

A :class:`Planner` is built over a reward table (any object with the interface of
:class:`beliefplan.rewards.RewardTable`; the planning layer does not import the rewards
package: only the task runner wires the layers together). At every step it chooses among
the *allowed actions* of the subgoal: the subgoal's task actions and every
information-gathering action, in the table's action order. Task actions of other
subgoals are never allowed (as in Gemici & Saxena's baselines).

History
-------
``choose`` takes the actions performed so far on the current object, oldest first. Each
entry is one of

- an action name (``str``), for a step without an observation (a task action, or an info
  action whose observation the caller does not pass on);
- an observation (an object with ``.action``, ``.mean`` (d,) and ``.cov`` (d, d), such as
  :class:`beliefplan.perception.Observation`), for an info action and what it perceived;
- a pair ``(action, observation_or_None)``.

:func:`normalize_history` turns any of these into a tuple of ``(action, observation or
None)`` pairs. Planners whose decision rests on the belief alone (greedy, random) only count
actions; SVR-NN reads the newest observation. Action names in the history are not checked
against the table (a runner may record actions the table does not know).

Dimension
---------
Planners work in any property space of dimension d >= 1. The belief's samples carry d (a
:class:`~beliefplan.belief.MixtureBelief` takes it from its means) and must match the
reward table's (its prototypes (K, d), its ``properties`` space where it has one); a
mismatch is an :class:`~beliefplan.errors.InvalidInputError` naming both dimensions.
"""

from __future__ import annotations

import copy
import inspect
import numbers
from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.properties import PropertySpace
from beliefplan.validation import check_scalar

if TYPE_CHECKING:  # the planning layer never imports beliefplan.rewards at run time
    from beliefplan.rewards import RewardTable

__all__ = [
    "DEFAULT_SAMPLES",
    "HistoryEntry",
    "Planner",
    "check_generator",
    "check_probe_damage",
    "check_spoil_value",
    "expected_rewards",
    "normalize_history",
    "spoil_probabilities",
]

#: Monte-Carlo samples drawn from a belief when none are configured.
DEFAULT_SAMPLES = 500

#: One normalized history entry: the action and its observation (None when there is none).
HistoryEntry = tuple[str, Any]

# What a planner needs from its reward table.
_TABLE_ATTRS = ("actions", "kinds", "action_subgoals", "subgoals", "info_actions",
                "prototypes", "rewards", "rewards_all")


def check_generator(rng, name: str = "rng") -> np.random.Generator:
    """Return ``rng`` if it is a :class:`numpy.random.Generator`, else raise.

    Parameters
    ----------
    rng : numpy.random.Generator
        The random source of one decision. Seeds are not accepted: a planner called with
        the same seed at every step would repeat its draws.
    name : str
        Named in the error message.

    Raises
    ------
    InvalidInputError
        For anything else.
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidInputError(
            f"{name} must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)); "
            f"got {type(rng).__name__}"
        )
    return rng


def _check_table(table) -> None:
    missing = [a for a in _TABLE_ATTRS if not hasattr(table, a)]
    if missing:
        raise InvalidInputError(
            "table must be a RewardTable (or provide its interface); "
            f"a {type(table).__name__} lacks {', '.join(missing)}"
        )


def _is_observation(obj) -> bool:
    return hasattr(obj, "mean") and hasattr(obj, "cov") and hasattr(obj, "action")


def normalize_history(history: Iterable) -> tuple[HistoryEntry, ...]:
    """Normalize a history to ``(action, observation or None)`` pairs.

    Parameters
    ----------
    history : iterable
        Entries, oldest first: action names, observations, or ``(action, observation or
        None)`` pairs (see the module docstring).

    Returns
    -------
    tuple of (str, observation or None)

    Raises
    ------
    InvalidInputError
        For an entry of another type, an empty action name, or an observation whose mean
        is not a finite vector of shape (d,), d >= 1 (its d is checked against the table
        by the planners that read it).
    """
    if isinstance(history, str | bytes) or _is_observation(history):
        raise InvalidInputError(
            "history must be a sequence of entries (action names, observations or "
            f"(action, observation) pairs); got a single {type(history).__name__}"
        )
    try:
        entries = list(history)
    except TypeError:
        raise InvalidInputError(
            f"history must be a sequence of entries; got {type(history).__name__}"
        ) from None
    out = []
    for i, entry in enumerate(entries):
        if isinstance(entry, str):
            action, obs = entry, None
        elif _is_observation(entry):
            action, obs = entry.action, entry
        elif isinstance(entry, tuple | list) and len(entry) == 2:
            action, obs = entry
            if obs is not None and not _is_observation(obs):
                raise InvalidInputError(
                    f"history[{i}][1] must be an Observation (with .action, .mean, .cov) or "
                    f"None; got {type(obs).__name__}"
                )
        else:
            raise InvalidInputError(
                f"history[{i}] must be an action name, an Observation or an (action, "
                f"Observation or None) pair; got {type(entry).__name__}"
            )
        if not isinstance(action, str) or not action:
            raise InvalidInputError(
                f"history[{i}]: the action must be a non-empty string; got {action!r}"
            )
        if obs is not None:
            mean = np.asarray(obs.mean, dtype=float)
            if mean.ndim != 1 or mean.shape[0] < 1 or not np.all(np.isfinite(mean)):
                raise InvalidInputError(
                    f"history[{i}]: the observation's mean must be a finite array of shape "
                    f"(d,) with d >= 1; got shape {mean.shape}"
                )
        out.append((action, obs))
    return tuple(out)



def _table_space(table) -> PropertySpace | None:
    """The property space of ``table`` (its ``properties``), or None when it has none."""
    space = getattr(table, "properties", None)
    return space if isinstance(space, PropertySpace) else None


def _table_dim(table) -> int | None:
    """The dimension d of ``table``'s prototypes (K, d), or None when they are malformed."""
    protos = np.asarray(table.prototypes)
    return int(protos.shape[1]) if protos.ndim == 2 else None


def _draw(belief, n: int, rng: np.random.Generator, clip: bool = False,
          table=None) -> np.ndarray:
    """``n`` property samples (n, d) from ``belief``, checked against ``table``'s d.

    ``clip`` clips to [0, 1] (through ``belief.sample(..., clip=True)``, as always for the
    default space), or to the bounds of ``table``'s own property space where it has one.
    """
    sample = getattr(belief, "sample", None)
    if not callable(sample):
        raise InvalidInputError(
            "belief must be a MixtureBelief (or have sample(n, rng)); "
            f"got {type(belief).__name__}"
        )
    space = None if table is None else _table_space(table)
    own_bounds = clip and space is not None and not space.is_default
    # a space of its own: clip here to its bounds (a belief does not know its units)
    y = sample(n, rng, clip=True) if clip and not own_bounds else sample(n, rng)
    y = np.asarray(y, dtype=float)
    if y.ndim != 2 or y.shape[0] != n or y.shape[1] < 1:
        raise InvalidInputError(
            f"belief.sample({n}, rng) must return shape ({n}, d); got {y.shape}"
        )
    dim = None if table is None else _table_dim(table)
    if dim is not None and y.shape[1] != dim:
        names = "" if space is None else f" {space.names}"
        raise InvalidInputError(
            f"the belief is over d = {y.shape[1]} properties but the reward table is over "
            f"d = {dim}{names}; belief.sample({n}, rng) returned shape {y.shape}"
        )
    return np.clip(y, space.low, space.high) if own_bounds else y


def expected_rewards(table: RewardTable, samples: np.ndarray) -> np.ndarray:
    """Monte-Carlo expected reward of every action of ``table``.

    Parameters
    ----------
    table : RewardTable
        The reward table (A actions).
    samples : numpy.ndarray, shape (M, d)
        Property vectors drawn from a belief (M >= 1), in the table's space.

    Returns
    -------
    numpy.ndarray, shape (A,)
        ``mean_m reward(action_j, samples[m])``, in table order.
    """
    # one vectorized call: (M, A) rewards, then the mean over samples
    return np.asarray(table.rewards_all(samples), dtype=float).mean(axis=0)


def check_probe_damage(table, probe_damage) -> dict[str, np.ndarray]:
    """A damage-aware planner's ``probe_damage``, checked and laid out over ``table``.

    Parameters
    ----------
    table : RewardTable
    probe_damage : mapping or None
        ``{subgoal: {info action: {category: p}}}``: the probability that the probe leaves
        an object of the category with the subgoal spoiled (e.g.
        :meth:`beliefplan.experiment.outcomes.ProbeDamage.probabilities`). A subgoal or
        action without an entry is never spoiled; a listed action needs every one of the
        table's categories.

    Returns
    -------
    dict of str to numpy.ndarray, shape (K, A)
        Per subgoal, the probabilities at the table's K columns for its A actions (0 for task
        actions and unlisted info actions); empty for None.

    Raises
    ------
    UnknownNameError
        For a subgoal or info action the table does not have.
    InvalidInputError
        For a missing category or a probability that is not a number in [0, 1].
    """
    if probe_damage is None:
        return {}
    if not hasattr(table, "interpolation_weights"):
        raise InvalidInputError("probe_damage needs a RewardTable (its interpolation_weights); "
                                f"a {type(table).__name__} lacks them")
    if not isinstance(probe_damage, Mapping):
        raise InvalidInputError("probe_damage must map subgoals to {info action: {category: "
                                f"probability}}; got {type(probe_damage).__name__}")
    cats, out = tuple(table.categories), {}
    for subgoal, by_action in probe_damage.items():
        if subgoal not in table.subgoals:
            raise UnknownNameError("subgoal", subgoal, tuple(table.subgoals))
        if not isinstance(by_action, Mapping):
            raise InvalidInputError(f"probe_damage[{subgoal!r}] must map info actions to "
                                    f"{{category: probability}}; got {type(by_action).__name__}")
        d = np.zeros((len(cats), len(table.actions)))
        for action, by_cat in by_action.items():
            if action not in table.info_actions:
                raise UnknownNameError("info action", action, tuple(table.info_actions))
            where = f"probe_damage[{subgoal!r}][{action!r}]"
            if not isinstance(by_cat, Mapping):
                raise InvalidInputError(f"{where} must map categories to probabilities; "
                                        f"got {type(by_cat).__name__}")
            missing = [c for c in cats if c not in by_cat]
            if missing:
                raise InvalidInputError(f"{where} lacks the table's categories "
                                        f"{', '.join(missing)}")
            j = table.action_index(action)
            for k, c in enumerate(cats):
                v = by_cat[c]
                if isinstance(v, bool) or not isinstance(v, numbers.Real) or not 0 <= v <= 1:
                    raise InvalidInputError(f"{where}[{c!r}] must be a probability in "
                                            f"[0, 1]; got {v!r}")
                d[k, j] = float(v)
        out[subgoal] = d
    return out


def check_spoil_value(value) -> float:
    """A damage-aware planner's ``spoil_value``: a finite number, else a typed error."""
    return check_scalar(value, "spoil_value", "real")


def spoil_probabilities(table, damage: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Per sample and action, the probability that the probe spoils the subgoal.

    Interpolated over the prototypes as the rewards are (the same inverse-distance
    weights), from one subgoal's layout of :func:`check_probe_damage`.

    Parameters
    ----------
    table : RewardTable
    damage : numpy.ndarray, shape (K, A)
    samples : numpy.ndarray, shape (M, d)

    Returns
    -------
    numpy.ndarray, shape (M, A)
    """
    return np.clip(table.interpolation_weights(samples) @ damage, 0.0, 1.0)


class Planner(ABC):
    """Abstract planner: chooses the next action for a belief and a subgoal.

    Subclasses store their parameters in ``__init__`` (validated there) and implement
    :meth:`choose`. A planner is stateless across objects unless it says otherwise;
    :meth:`reset` clears per-object state where there is some.

    Parameters
    ----------
    table : RewardTable
        The reward table that defines the actions, their kinds and subgoals, and their
        rewards.

    Raises
    ------
    InvalidInputError
        When ``table`` lacks the reward-table interface.
    """

    def __init__(self, table: RewardTable):
        _check_table(table)
        self.table = table
        self._allowed_cache: dict[str, np.ndarray] = {}

    # -- the contract ---------------------------------------------------------------------

    @abstractmethod
    def choose(self, belief, subgoal: str, rng: np.random.Generator,
               history: Sequence = ()) -> str | None:
        """The next action on the current object.

        Parameters
        ----------
        belief : MixtureBelief
            The current belief over the object's properties.
        subgoal : str
            One of ``table.subgoals``.
        rng : numpy.random.Generator
            Random source of this decision (the only one used).
        history : sequence, optional
            The actions performed so far on this object, oldest first, with their
            observations where there are some (see :func:`normalize_history`).

        Returns
        -------
        str or None
            One of :meth:`allowed_actions` ``(subgoal)``; a planner that may end a trial
            without a task action (``mc`` with ``no_act_value``) returns None to stop.

        Raises
        ------
        UnknownNameError
            For an unknown subgoal (lists the known ones).
        InvalidInputError
            For a malformed belief, rng or history.
        """

    def reset(self) -> None:  # noqa: B027 (an optional hook, not abstract on purpose)
        """Forget per-object state before a new object; a no-op for stateless planners."""

    def seeing(self, table) -> Planner:
        """This planner on one object's view of its own table (``self.table.seeing(extent)``:
        the same table, its outcome models read at the object's measured extent).

        A shallow copy: what the planner derived from its table at construction (actions,
        kinds, columns, probe damage) holds for the view, which differs only in rewards.
        A planner of one's own that caches rewards in a mutable attribute shares that
        cache with the copy, so it should key it by the table or not cache rewards.

        Parameters
        ----------
        table : RewardTable
            ``self.table.seeing(extent)``.

        Returns
        -------
        Planner
            ``self`` when ``table`` is its table.
        """
        if table is self.table:
            return self
        out = copy.copy(self)
        out.table = table
        return out

    # -- shared helpers -------------------------------------------------------------------

    def allowed_indices(self, subgoal: str) -> np.ndarray:
        """Rows of ``table.actions`` allowed for ``subgoal``, in table order.

        Parameters
        ----------
        subgoal : str

        Returns
        -------
        numpy.ndarray of int, shape (n_allowed,), read-only
            The subgoal's task actions and every information action.

        Raises
        ------
        UnknownNameError
            For an unknown subgoal (lists ``table.subgoals``).
        """
        cached = self._allowed_cache.get(subgoal) if isinstance(subgoal, str) else None
        if cached is not None:
            return cached
        known = tuple(self.table.subgoals)
        if not isinstance(subgoal, str) or subgoal not in known:
            raise UnknownNameError("subgoal", subgoal, known)
        idx = np.array(
            [j for j, (k, s) in enumerate(zip(self.table.kinds, self.table.action_subgoals,
                                              strict=True))
             if k == "info" or s == subgoal],
            dtype=np.intp,
        )
        idx.setflags(write=False)
        self._allowed_cache[subgoal] = idx  # the table is immutable, so this never goes stale
        return idx

    def allowed_actions(self, subgoal: str) -> tuple[str, ...]:
        """Names of the actions allowed for ``subgoal``: its task actions and the info actions.

        Parameters
        ----------
        subgoal : str

        Returns
        -------
        tuple of str
            In table order.
        """
        return tuple(self.table.actions[j] for j in self.allowed_indices(subgoal))

    def task_indices(self, subgoal: str) -> np.ndarray:
        """Rows of ``table.actions`` that are task actions of ``subgoal``, in table order."""
        idx = self.allowed_indices(subgoal)
        return idx[[self.table.kinds[j] == "task" for j in idx]]

    def info_indices(self) -> np.ndarray:
        """Rows of ``table.actions`` that are information actions, in table order."""
        return np.array([j for j, k in enumerate(self.table.kinds) if k == "info"],
                        dtype=np.intp)

    def explain(self, belief, subgoal: str, rng: np.random.Generator,
                n_samples: int | None = None) -> dict[str, float]:
        """Monte-Carlo expected immediate reward of every allowed action (for reports).

        Parameters
        ----------
        belief : MixtureBelief
        subgoal : str
        rng : numpy.random.Generator
            Consumed by the sampling.
        n_samples : int, optional
            Samples M drawn from the belief; default the planner's ``n_samples`` when it
            has one, else :data:`DEFAULT_SAMPLES`.

        Returns
        -------
        dict of str to float
            Action -> expected reward, in table order of the allowed actions.
        """
        idx = self.allowed_indices(subgoal)
        check_generator(rng)
        if n_samples is None:
            n_samples = getattr(self, "n_samples", DEFAULT_SAMPLES)
        n = check_scalar(n_samples, "n_samples", low=1)
        values = self.expected_values(_draw(belief, n, rng, getattr(self, "clip", False),
                                            self.table), subgoal)
        return {self.table.actions[j]: float(values[j]) for j in idx}

    def expected_values(self, samples: np.ndarray, subgoal: str) -> np.ndarray:
        """Every action's Monte-Carlo expected immediate reward at belief samples.

        For a damage-aware planner (one given ``probe_damage``), a probe that may spoil
        the subgoal is worth its reward where it leaves the object whole and
        ``spoil_value`` where it spoils it, sample by sample.

        Parameters
        ----------
        samples : numpy.ndarray, shape (M, d)
        subgoal : str

        Returns
        -------
        numpy.ndarray, shape (A,)
            In table order.
        """
        damage = getattr(self, "_damage", {}).get(subgoal)
        if damage is None:
            return expected_rewards(self.table, samples)
        r = np.asarray(self.table.rewards_all(samples), dtype=float)
        p = spoil_probabilities(self.table, damage, samples)
        return ((1.0 - p) * r + p * self.spoil_value).mean(axis=0)

    # -- scikit-learn-style introspection -------------------------------------------------

    def get_params(self) -> dict:
        """The constructor parameters other than ``table``, by name."""
        sig = inspect.signature(type(self).__init__)
        return {k: getattr(self, k) for k in sig.parameters
                if k not in ("self", "table") and hasattr(self, k)}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items())
        table = getattr(self.table, "name", type(self.table).__name__)
        sep = ", " if args else ""
        return f"{type(self).__name__}(table={table!r}{sep}{args})"
