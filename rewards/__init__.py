"""Reward tables: their file format, the built-in expert tables, interpolation, calibration.

A :class:`RewardTable` gives every action (information gathering or task-oriented) a reward
on each food category; :meth:`RewardTable.reward` interpolates those rewards over the
property space (the paper's six properties on [0, 1], or a space of the table's own, of any
dimension d >= 1) by inverse distance weighting over the ``k`` nearest category prototypes
(Gemici & Saxena, Sec. VII-B). Built-in tables load by name (:data:`BUILTIN_TABLES`,
``"expert"``); user tables load by path.

File format
-----------
A UTF-8 JSON object::

    {
      "name": "expert",
      "categories": {                      # K categories: prototype property vectors
        "tomato": [0.6, 0.22, 0.3, 0.22, 0.5, 0.25],
        ...
      },
      "actions": {                         # A actions
        "pierce":  {"kind": "info", "subgoal": null,  "rewards": {"tomato": 0.45, ...}},
        "cut_saw": {"kind": "task", "subgoal": "cut", "rewards": {"tomato": 0.9, ...},
                    "notes": "why these numbers"},
        ...
      },
      "interpolation": {"k": 3, "power": 2.0}
    }

- ``name`` (string; default: the file's stem).
- ``properties`` (optional): the property space of the prototypes, in
  :meth:`beliefplan.properties.PropertySpace.to_dict` form, e.g.
  ``{"names": ["break_force", "stiffness"], "low": [0, 0], "high": [40, 1],
  "units": ["N", ""]}`` (``low``/``high`` a number for all properties or one per property,
  default 0 and 1; ``units`` optional). Absent: the default six properties on [0, 1].
  Interpolation distances are measured in normalized coordinates ``(y - low) / (high -
  low)``, so units do not distort them.
- ``categories``: category name -> list of d numbers, in the order and units of the
  ``properties`` names and within their bounds; without ``properties``, 6 numbers in [0, 1]
  (:data:`PROTOTYPE_RANGE`) in the order of :data:`beliefplan.properties.PROPERTIES`
  (hardness, plasticity, elasticity, tensile_strength, brittleness, adhesiveness). No two
  categories may share a prototype.
- ``actions``: action name -> object with
  ``kind`` (``"info"`` or ``"task"``), ``subgoal`` (a string for a task action, ``null`` for
  an info action) and ``rewards`` (category name -> finite number of magnitude at most
  :data:`MAX_ABS_REWARD`, 1e6, so that interpolating cannot overflow). Every action must
  give a reward for every category, and only for the table's categories.
- ``interpolation`` (optional): ``k`` (integer >= 1, nearest prototypes used; values above
  K use all; ties with the k-th nearest are included) and ``power`` (number > 0, the
  inverse-distance exponent). Defaults: k = 3, power = 2.
- ``learned_from`` (optional): the categories whose outcomes a learned table was fitted on
  (:mod:`beliefplan.rewards.learned`); a run that holds one of them out refuses the table.
- ``instance_outcomes`` (optional): outcome models of task actions read at each point
  rather than interpolated (:mod:`beliefplan.rewards.instance`): ``{"X": [[d numbers],
  ...], "success": {action: [booleans, one per row of X]}, "kernels": {action:
  {"constant": c, "length_scales": [d numbers]}}}``, X in normalized coordinates; written by
  ``learn-rewards --instance``.
- Comments: keys named ``"notes"`` or starting with ``"_"`` are ignored anywhere (a table's
  and an action's ``notes`` are kept and written back by :meth:`RewardTable.save`). Any other
  unknown key, a duplicate key, a non-finite number (``NaN``, ``Infinity``), a number out of
  its range or a missing field is an :class:`~beliefplan.errors.InvalidInputError`
  (:class:`RewardFileError`) naming the file and the dotted field path, e.g.
  ``actions.cut_saw.rewards``; a JSON syntax error names the line.

The built-in ``expert`` table (``expert.json``) covers the 11 training categories
(prototypes = the catalog's expert labels; tofu, never seen in training, has no column, as
the paper's experts labelled the training categories only) and 14 actions: the info
actions ``pierce``, ``split``, ``bend``, ``cut`` and the task actions ``cut_knife_fork``,
``cut_saw``, ``cut_knife_gripper`` (subgoal ``cut``), ``split_forks``, ``split_hands``,
``split_knife_lever`` (``split``), ``flip_spatula``, ``flip_gripper`` (``flip``),
``move_spatula``, ``move_gripper`` (``move``).
Each action's ``notes`` give the food-handling reasoning behind its numbers.
"""

from beliefplan.rewards.table import (
    BUILTIN_TABLES,
    KINDS,
    MAX_ABS_REWARD,
    PROTOTYPE_RANGE,
    RewardFileError,
    RewardTable,
    UnknownRewardTableError,
    UnknownSubgoalError,
    load_table,
)

__all__ = ["BUILTIN_TABLES", "KINDS", "MAX_ABS_REWARD", "PROTOTYPE_RANGE", "RewardFileError",
           "RewardTable", "UnknownRewardTableError", "UnknownSubgoalError", "load_table"]
