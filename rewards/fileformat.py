"""Reading the reward-table file format (see :mod:`beliefplan.rewards`): strict checks whose
errors name the file, the dotted field and, for JSON syntax, the line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from beliefplan.errors import FileFieldError, InvalidInputError
from beliefplan.jsonfile import FieldChecker
from beliefplan.jsonfile import is_comment as _ignored
from beliefplan.properties import DEFAULT_SPACE, PropertySpace

#: Action kinds: information gathering or task-oriented.
KINDS: tuple[str, ...] = ("info", "task")

#: Interpolation used when a file has no ``"interpolation"`` field.
DEFAULT_K = 3
DEFAULT_POWER = 2.0

#: Largest magnitude a reward may have. Rewards are utilities on a scale of about 1 (the
#: expert table uses [-1, 1]); 1e6 leaves six orders of magnitude for other scales (e.g.
#: cents) while sums over a planning horizon, expectations and squares (1e12) stay far from
#: float overflow (~1.8e308) and differences of 1e-9 stay resolvable (1e6 * eps ~ 2e-10).
#: The interpolated reward is a convex combination of one row, so it obeys the same bound.
MAX_ABS_REWARD = 1e6

#: Closed range of every prototype property of the default space (the unit cube); a table
#: with its own ``"properties"`` checks its prototypes against that space's bounds instead.
PROTOTYPE_RANGE = (0.0, 1.0)

# Points this close to a prototype (Euclidean distance in normalized coordinates, which are
# the values themselves in the default space) count as an exact match; avoids
# dividing by zero and makes r(P[i]) == R[:, i] bit for bit.
_EXACT_ATOL = 1e-12

_TOP_KEYS = ("name", "properties", "categories", "actions", "interpolation", "learned_from",
             "instance_outcomes")
_SPACE_KEYS = ("names", "low", "high", "units")
_ACTION_KEYS = ("kind", "subgoal", "rewards")
_INTERP_KEYS = ("k", "power")


class RewardFileError(FileFieldError):
    """A reward-table file (or dict) is malformed (see :class:`FileFieldError`)."""

    kind = "reward table"


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)  # a private copy, so nobody else can write through it
    a.setflags(write=False)
    return a


def _check_values(where: str, categories, prototypes: np.ndarray, actions,
                  rewards: np.ndarray, space: PropertySpace = DEFAULT_SPACE) -> None:
    """Refuse prototypes outside the bounds of ``space`` (:data:`PROTOTYPE_RANGE` for the
    default one) and rewards beyond :data:`MAX_ABS_REWARD` (NaN included), naming ``where``
    and the first offending field.
    """
    low, high = space.low, space.high
    bad = ~((prototypes >= low) & (prototypes <= high))  # written so that NaN counts as bad
    if bad.any():
        i, j = np.argwhere(bad)[0]
        unit = f" {space.units[j]}" if space.units[j] else ""
        raise RewardFileError(
            where, f"categories.{categories[i]}[{j}]",
            f"expected property {space.names[j]!r} of category {categories[i]!r} in "
            f"[{low[j]:g}, {high[j]:g}]{unit}, got {float(prototypes[i, j])!r}")
    bad = ~(np.abs(rewards) <= MAX_ABS_REWARD)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise RewardFileError(
            where, f"actions.{actions[i]}.rewards.{categories[j]}",
            f"expected the reward of action {actions[i]!r} on category {categories[j]!r} to be "
            f"a finite number with |r| <= {MAX_ABS_REWARD:g}, got {float(rewards[i, j])!r}")


class _Checker(FieldChecker):
    """Validates the parsed JSON top-down so that errors can name the field path."""

    error = RewardFileError

    def number(self, value, field):
        # bool is an int in Python; true/false in a reward table is a typo, not a number
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(field, f"expected a number, got {json.dumps(value)}")
        try:
            finite = math.isfinite(value)
        except OverflowError:  # an integer too large for a float
            finite = False
        if not finite:
            self.fail(field, f"expected a finite number, got {value}")
        return float(value)

    def name(self, value, field):
        if not isinstance(value, str) or not value.strip():
            self.fail(field, f"expected a non-empty string, got {json.dumps(value)}")
        return value


def _parse_space(c: _Checker, raw) -> PropertySpace | None:
    """The table's ``"properties"`` entry as a space; None (the default six) when absent."""
    if "properties" not in raw:
        return None
    spec = c.obj(raw["properties"], "properties", required=("names",), allowed=_SPACE_KEYS)
    names = spec["names"]
    if not isinstance(names, list) or not names:
        c.fail("properties.names", f"expected a non-empty list of property names, got "
                                   f"{json.dumps(names)}")
    for j, n in enumerate(names):
        c.name(n, f"properties.names[{j}]")
    for key in ("low", "high"):  # a list of numbers, one per property, or one for all
        if key in spec:
            v = spec[key]
            if isinstance(v, list):
                for j, x in enumerate(v):
                    c.number(x, f"properties.{key}[{j}]")
            else:
                c.number(v, f"properties.{key}")
    units = spec.get("units")
    if units is not None and not isinstance(units, str) and not (
            isinstance(units, list) and all(isinstance(u, str) for u in units)):
        c.fail("properties.units", f"expected a list of unit strings (\"\" where unitless), "
                                   f"got {json.dumps(units)}")
    try:
        return PropertySpace.from_dict({k: spec[k] for k in _SPACE_KEYS if k in spec})
    except InvalidInputError as e:  # the space's own checks (lengths, low < high, ...)
        c.fail("properties", str(e))


def _parse(raw, source: str) -> dict:
    """Check a parsed table and return the constructor's arguments."""
    c = _Checker(source)
    c.obj(raw, None, required=("categories", "actions"), allowed=_TOP_KEYS)
    name = c.name(raw.get("name", Path(source).stem), "name")
    given = _parse_space(c, raw)
    space = DEFAULT_SPACE if given is None else given

    cats = c.obj(raw["categories"], "categories")
    categories = [k for k in cats if not _ignored(k)]
    if not categories:
        c.fail("categories", "expected at least one category, got none")
    protos = []
    for cat in categories:
        field = f"categories.{cat}"
        v = cats[cat]
        if not isinstance(v, list) or len(v) != space.dim:
            got = f"{len(v)} values" if isinstance(v, list) else json.dumps(v)
            c.fail(field, f"expected a list of {space.dim} property values {space.names}, "
                          f"got {got}")
        protos.append([c.number(x, f"{field}[{j}]") for j, x in enumerate(v)])

    acts = c.obj(raw["actions"], "actions")
    actions = [a for a in acts if not _ignored(a)]
    if not actions:
        c.fail("actions", "expected at least one action, got none")
    kinds, subgoals, rows, notes = [], [], [], {}
    for act in actions:
        field = f"actions.{act}"
        spec = c.obj(acts[act], field, required=_ACTION_KEYS, allowed=_ACTION_KEYS)
        kind = spec["kind"]
        if kind not in KINDS:
            c.fail(f"{field}.kind", f"expected one of {KINDS}, got {json.dumps(kind)}")
        sub = spec["subgoal"]
        if kind == "task":
            c.name(sub, f"{field}.subgoal")
        elif sub is not None:
            c.fail(f"{field}.subgoal", f"an info action has no subgoal: expected null, "
                                       f"got {json.dumps(sub)}")
        rew = c.obj(spec["rewards"], f"{field}.rewards")
        for cat in categories:
            if cat not in rew:
                c.fail(f"{field}.rewards", f"missing the reward for category {cat!r}; "
                                           f"every action needs one for each of {categories}")
        for key in rew:
            if key not in cats and not _ignored(key):
                c.fail(f"{field}.rewards", f"unknown category {key!r}; the table's "
                                           f"categories are {categories}")
        rows.append([c.number(rew[cat], f"{field}.rewards.{cat}") for cat in categories])
        kinds.append(kind)
        subgoals.append(sub)
        if isinstance(spec.get("notes"), str):
            notes[act] = spec["notes"]

    interp = c.obj(raw.get("interpolation", {}), "interpolation", allowed=_INTERP_KEYS)
    k = interp.get("k", DEFAULT_K)
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k:
        c.fail("interpolation.k", f"expected an integer >= 1, got {json.dumps(k)}")
    power = c.number(interp.get("power", DEFAULT_POWER), "interpolation.power")
    if power <= 0:
        c.fail("interpolation.power", f"expected a number > 0, got {power}")
    learned = raw.get("learned_from")
    if learned is not None and (not isinstance(learned, list)
                                or not all(isinstance(x, str) for x in learned)):
        c.fail("learned_from", f"expected a list of category names, got {json.dumps(learned)}")
    outcomes = None
    if "instance_outcomes" in raw:
        from beliefplan.rewards.instance import InstanceOutcomes

        try:
            outcomes = InstanceOutcomes.from_dict(raw["instance_outcomes"], "instance_outcomes")
        except InvalidInputError as e:  # name the file too
            field, _, why = str(e).partition(": ")
            c.fail(field, why)
    return dict(name=name, categories=categories, prototypes=protos, actions=actions,
                properties=given, outcomes=outcomes,
                kinds=kinds, subgoals=subgoals, rewards=rows, k=min(k, len(categories)),
                power=power, notes=notes,
                table_notes=raw["notes"] if isinstance(raw.get("notes"), str) else None,
                learned_from=learned)
