"""Task specifications: a strict, human-editable JSON format and a registry of built-in tasks.

A task says which objects the robot meets, which subgoal it must reach on each, how many
steps it may take and how a trial is scored. The built-in tasks are data files next to this
module (``food.json``, ``salad.json``); a user's own task loads by path.

File format
-----------
A UTF-8 JSON object::

    {
      "name": "salad",
      "description": "what the task is",            # optional
      "max_steps": 6,                               # steps per trial (>= 1)
      "headline": "success",                        # the rate the 95 % interval bounds
      "no_task_action": "failure",                  # a trial that never acts counts as
                                                    # "failure" or "undecided"
      "probe_damage": "reaches",                    # optional: "reaches" or "spoils"
      "trials": [                                   # either an explicit list ...
        {"category": "tomato", "subgoal": "cut"},
        ...
      ]
    }

or, instead of ``"trials"``, ``"objects"`` and ``"subgoals"``: every object with every
subgoal, object by object (``"objects"`` is ``"dataset_test"``, the instances the data set
holds out from training, or a list of catalog category names)::

      "objects": "dataset_test",
      "subgoals": ["cut", "split", "flip", "move"]

- ``name`` (string; default: the file's stem); ``description`` (string).
- ``max_steps``: integer in [1, 100].
- ``headline``: ``"success"`` or ``"failure"``.
- ``no_task_action``: ``"failure"`` (a trial that runs out of steps without a task action
  failed its subgoal) or ``"undecided"`` (counted apart, neither success nor failure).
- ``probe_damage`` (optional): what a cut or split subgoal counts when an earlier probe
  already left the object in pieces (two forks tearing a tomato apart). ``"reaches"`` (the
  default, and the rule of every figure published before the option existed): the task
  action succeeds, reason ``"already in pieces from an earlier probe"``. ``"spoils"``: the
  trial fails, reason ``"spoiled: an earlier probe left it in pieces"`` (the food is torn,
  not cut; the success must be the task action's own).
- ``trials[i].category``: a catalog category (:func:`beliefplan.sim.food.catalog.category_names`
  with the unseen ones, or a category of the user's catalog file when the task is loaded
  with ``catalog=``: ``load_task(path, catalog=...)``, ``beliefplan run --catalog FILE``);
  ``trials[i].subgoal``: a non-empty string (checked against the reward table when the task
  runs).
- Comments: keys named ``"notes"`` or starting with ``"_"`` are ignored anywhere. Any other
  unknown key, a duplicate key, a wrong type or a missing field raises
  :class:`TaskSpecError` naming the file and the dotted field, e.g. ``trials[3].category``;
  a JSON syntax error names the line.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from beliefplan.errors import FileFieldError, InvalidInputError, UnknownNameError
from beliefplan.jsonfile import is_comment as _ignored
from beliefplan.jsonfile import parse
from beliefplan.jsonfile import show as _show

__all__ = ["DATASET_TEST", "PROBE_DAMAGE", "TaskSpec", "TaskSpecError", "load_task", "task_names"]

#: ``objects`` value that selects the data set's held-out test instances.
DATASET_TEST = "dataset_test"

HEADLINES = ("success", "failure")
NO_TASK_ACTION = ("failure", "undecided")
PROBE_DAMAGE = ("reaches", "spoils")
MAX_STEPS_LIMIT = 100

_TOP_KEYS = ("name", "description", "max_steps", "headline", "no_task_action", "trials",
             "objects", "subgoals", "probe_damage")
_TRIAL_KEYS = ("category", "subgoal")


class TaskSpecError(FileFieldError):
    """A task specification file (or dict) is malformed (see :class:`FileFieldError`)."""

    kind = "task spec"


@dataclass(frozen=True)
class TaskSpec:
    """A validated task.

    Parameters
    ----------
    name : str
    description : str
    max_steps : int
        Steps per trial: info actions plus the one task action that ends a trial.
    headline : {"success", "failure"}
        The rate a result's 95 % interval (``ci95``) bounds.
    no_task_action : {"failure", "undecided"}
        How a trial that never performs a task action within ``max_steps`` counts.
    trials : tuple of (str, str) or None
        Explicit (category, subgoal) trials, in order.
    objects : str or tuple of str or None
        :data:`DATASET_TEST` or category names, crossed with ``subgoals``.
    subgoals : tuple of str or None
    source : str
        Where the spec came from (a path or ``"<built-in NAME>"``).
    probe_damage : {"reaches", "spoils"}
        Whether a cut or split an earlier probe already did reaches the subgoal
        (``"reaches"``, the default) or spoils the trial.
    """

    name: str
    description: str
    max_steps: int
    headline: str
    no_task_action: str
    trials: tuple | None = None
    objects: str | tuple | None = None
    subgoals: tuple | None = None
    source: str = "<dict>"
    probe_damage: str = "reaches"

    @property
    def uses_dataset_test(self) -> bool:
        """Whether the trials run on the data set's held-out test instances."""
        return self.objects == DATASET_TEST

    @property
    def all_subgoals(self) -> tuple[str, ...]:
        """The distinct subgoals of the task, in order of first appearance."""
        if self.trials is not None:
            return tuple(dict.fromkeys(s for _, s in self.trials))
        return tuple(self.subgoals)

    def base_trials(self, test_objects: tuple = ()) -> list[tuple[object, str]]:
        """One pass over the task: ``(object, subgoal)`` pairs in order.

        Parameters
        ----------
        test_objects : tuple
            The data set's test instances (any objects; used when ``objects`` is
            :data:`DATASET_TEST`).

        Returns
        -------
        list of (object, str)
            ``object`` is a category name, or an element of ``test_objects``.
        """
        if self.trials is not None:
            return list(self.trials)
        objs = tuple(test_objects) if self.uses_dataset_test else self.objects
        return [(o, s) for o in objs for s in self.subgoals]

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>", catalog=None) -> TaskSpec:
        """Validate a parsed spec (see the module docstring for the format).

        Parameters
        ----------
        data : mapping
        source : str
        catalog : Catalog or path, optional
            The food catalog its categories must belong to (default: the built-in one).

        Raises
        ------
        TaskSpecError
            Naming ``source`` and the offending field.
        """
        return _parse(data, source, catalog)


# ------------------------------------------------------------------------------ parsing


def _parse(raw, source: str, catalog=None) -> TaskSpec:
    from beliefplan.sim.food.catalogs import Catalog

    catalog = Catalog.coerce(catalog)

    def fail(field, message):
        raise TaskSpecError(source, field, message)

    def obj(value, field, required=(), allowed=()):
        if not isinstance(value, Mapping):
            fail(field, f"expected a JSON object, got {type(value).__name__}")
        dup = getattr(value, "duplicates", ())
        if dup:
            fail(field, f"duplicate key {dup[0]!r}; each key may appear once")
        for key in required:
            if key not in value:
                fail(field, f"missing the field {key!r}")
        for key in value:
            if key not in allowed and not _ignored(key):
                fail(field, f"unknown field {key!r}; expected one of {allowed} "
                            "(or 'notes' / a key starting with '_')")
        return value

    def name(value, field):
        if not isinstance(value, str) or not value.strip():
            fail(field, f"expected a non-empty string, got {_show(value)}")
        return value

    def choice(value, field, options):
        if value not in options:
            fail(field, f"expected one of {options}, got {_show(value)}")
        return value

    known_cats = catalog.names(include_unseen=True)
    # a food of the user's own lives in their catalog file: say where it must come from
    hint = (" (a category of your own needs its catalog file: --catalog FILE, catalog=...)"
            if catalog.is_builtin else f" (catalog {catalog.source})")

    def category(value, field):
        name(value, field)
        if value not in known_cats:
            fail(field, f"unknown food category {value!r}; known: {', '.join(known_cats)}"
                        + hint)
        return value

    obj(raw, None, required=("max_steps", "headline", "no_task_action"), allowed=_TOP_KEYS)
    spec_name = name(raw.get("name", Path(source).stem), "name")
    desc = raw.get("description", "")
    if not isinstance(desc, str):
        fail("description", f"expected a string, got {_show(desc)}")
    steps = raw["max_steps"]
    if isinstance(steps, bool) or not isinstance(steps, int) or not 1 <= steps <= MAX_STEPS_LIMIT:
        fail("max_steps", f"expected an integer in [1, {MAX_STEPS_LIMIT}], got {_show(steps)}")
    headline = choice(raw["headline"], "headline", HEADLINES)
    no_act = choice(raw["no_task_action"], "no_task_action", NO_TASK_ACTION)
    damage = choice(raw.get("probe_damage", "reaches"), "probe_damage", PROBE_DAMAGE)

    has_trials = "trials" in raw
    has_cross = "objects" in raw or "subgoals" in raw
    if has_trials == has_cross:
        fail(None, "give either 'trials' (a list of {category, subgoal}) or 'objects' and "
                   "'subgoals', not " + ("both" if has_trials else "neither"))
    trials = objects = subgoals = None
    if has_trials:
        items = raw["trials"]
        if not isinstance(items, list) or not items:
            fail("trials", f"expected a non-empty list of trials, got {_show(items)}")
        trials = []
        for i, t in enumerate(items):
            field = f"trials[{i}]"
            obj(t, field, required=_TRIAL_KEYS, allowed=_TRIAL_KEYS)
            trials.append((category(t["category"], f"{field}.category"),
                           name(t["subgoal"], f"{field}.subgoal")))
        trials = tuple(trials)
    else:
        for key in ("objects", "subgoals"):
            if key not in raw:
                fail(None, f"missing the field {key!r} (the objects are crossed with the "
                           "subgoals)")
        objs = raw["objects"]
        if isinstance(objs, str):
            if objs != DATASET_TEST:
                fail("objects", f"expected {DATASET_TEST!r} or a list of food categories, "
                                f"got {_show(objs)}")
            objects = DATASET_TEST
        elif isinstance(objs, list) and objs:
            objects = tuple(category(c, f"objects[{i}]") for i, c in enumerate(objs))
        else:
            fail("objects", f"expected {DATASET_TEST!r} or a non-empty list of food "
                            f"categories, got {_show(objs)}")
        subs = raw["subgoals"]
        if not isinstance(subs, list) or not subs:
            fail("subgoals", f"expected a non-empty list of subgoals, got {_show(subs)}")
        subgoals = tuple(name(s, f"subgoals[{i}]") for i, s in enumerate(subs))
        if len(set(subgoals)) != len(subgoals):
            dup = next(s for s in subgoals if subgoals.count(s) > 1)
            fail("subgoals", f"duplicate subgoal {dup!r}")
    return TaskSpec(spec_name, desc, steps, headline, no_act, trials, objects, subgoals,
                    source, damage)


def _from_text(text: str, source: str, catalog=None) -> TaskSpec:
    return _parse(parse(text, source, TaskSpecError), source, catalog)


# ----------------------------------------------------------------------------- registry
def _builtin_files() -> dict[str, object]:
    root = resources.files("beliefplan.tasks")
    return {f.name[:-5]: f for f in sorted(root.iterdir(), key=lambda f: f.name)
            if f.name.endswith(".json")}


def task_names() -> tuple[str, ...]:
    """The built-in task names (sorted), e.g. ``("food", "salad")``."""
    return tuple(_builtin_files())


def load_task(name_or_path: str | os.PathLike | TaskSpec, catalog=None) -> TaskSpec:
    """A task by built-in name or by the path of a spec file.

    Parameters
    ----------
    name_or_path : str, path-like or TaskSpec
        A name in :func:`task_names`, or a JSON file in the format of this module. A
        string counts as a path when it is not a built-in name and ends in ``.json``,
        contains a path separator or names an existing file. A TaskSpec is returned as is
        (its categories checked against ``catalog``).
    catalog : Catalog or path, optional
        The food catalog the task's categories must belong to
        (:class:`~beliefplan.sim.food.catalogs.Catalog`; default: the built-in one).

    Returns
    -------
    TaskSpec

    Raises
    ------
    UnknownNameError
        For a string that is neither a built-in name nor a path (lists the built-in names).
    TaskSpecError
        For a missing or malformed file, naming the file and the field.
    """
    if isinstance(name_or_path, TaskSpec):
        if catalog is not None:
            _check_categories(name_or_path, catalog)
        return name_or_path
    builtins = _builtin_files()
    if isinstance(name_or_path, str) and name_or_path in builtins:
        text = builtins[name_or_path].read_text(encoding="utf-8")
        return _from_text(text, f"<built-in {name_or_path}>", catalog)
    if isinstance(name_or_path, os.PathLike):
        path = Path(name_or_path)
    elif isinstance(name_or_path, str):
        s = name_or_path
        if not (s.endswith(".json") or "/" in s or os.sep in s or Path(s).is_file()):
            raise UnknownNameError("task", s, builtins)
        path = Path(s)
    else:
        raise InvalidInputError("a task must be a built-in name, a path or a TaskSpec; "
                                f"got {type(name_or_path).__name__}")
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise TaskSpecError(str(path), None, f"cannot read the file ({e.strerror or e})") from e
    except UnicodeDecodeError as e:
        raise TaskSpecError(str(path), None, f"expected UTF-8 text ({e.reason})") from e
    return _from_text(text, str(path), catalog)


def _check_categories(spec: TaskSpec, catalog) -> None:
    """A spec built before (e.g. by the user) must name only the catalog's categories."""
    from beliefplan.sim.food.catalogs import Catalog

    catalog = Catalog.coerce(catalog)
    if spec.trials is not None:
        named = [(f"trials[{i}].category", c) for i, (c, _) in enumerate(spec.trials)]
    elif spec.uses_dataset_test:
        named = []
    else:
        named = [(f"objects[{i}]", c) for i, c in enumerate(spec.objects)]
    for field, c in named:
        if c not in catalog:
            raise TaskSpecError(spec.source, field, f"unknown food category {c!r}; known: "
                                f"{', '.join(catalog.names())} (catalog {catalog.source})")
