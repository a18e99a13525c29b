"""The checks every :class:`~beliefplan.rewards.table.RewardTable` passes at construction.

However a table is built (a file, :meth:`~beliefplan.rewards.table.RewardTable.from_dict`,
a copy with new rewards, the constructor itself), its contents are checked here, in this
order: unique names, shapes against its property space, prototype and reward values
(:func:`~beliefplan.rewards.fileformat._check_values`), kinds and subgoals, distinct
prototypes, the interpolation settings. Kept apart from the table class, which holds what
a table does with checked contents (lookup, interpolation, editing, saving); the file's
own structure is checked in :mod:`beliefplan.rewards.fileformat`.
"""

from __future__ import annotations

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.properties import DEFAULT_SPACE, PropertySpace, as_space
from beliefplan.rewards.fileformat import _EXACT_ATOL, KINDS, _check_values, _readonly
from beliefplan.validation import check_scalar


def _check_contents(name, cats: tuple, protos: np.ndarray, acts: tuple, kinds: tuple,
                    subs: tuple, rew: np.ndarray, *, k, power, source, properties):
    """Check a table's contents (names, prototypes, actions, rewards, interpolation).

    Returns the property space, the prototypes in its normalized coordinates (read-only)
    and ``power`` as a float; raises InvalidInputError (RewardFileError for values).
    """
    K, A = len(cats), len(acts)
    if len(set(cats)) != K or len(set(acts)) != A:
        raise InvalidInputError("category and action names must be unique; got "
                                f"categories {cats} and actions {acts}")
    if K == 0 or A == 0:
        raise InvalidInputError(f"a reward table needs categories and actions; got K={K}, "
                                f"A={A}")
    space = _table_space(properties, protos)
    d = space.dim
    if protos.shape != (K, d):
        what = ("" if protos.ndim != 2 or properties is None else
                f" (the prototypes have d = {protos.shape[1]} properties, the property "
                f"space {space.names} d = {d})")
        raise InvalidInputError(f"prototypes must have shape (K, d) = ({K}, {d}){what}; "
                                f"got {protos.shape}")
    if rew.shape != (A, K):
        raise InvalidInputError(f"rewards must have shape (A, K) = ({A}, {K}); "
                                f"got {rew.shape}")
    _check_values(repr(str(name)) if source is None else str(source), cats, protos, acts,
                  rew, space)
    if len(kinds) != A or len(subs) != A:
        raise InvalidInputError(f"kinds and subgoals need one entry per action ({A}); "
                                f"got {len(kinds)} and {len(subs)}")
    for a, kd, s in zip(acts, kinds, subs, strict=True):
        if kd not in KINDS:
            raise InvalidInputError(f"action {a!r}: kind must be one of {KINDS}; got {kd!r}")
        if (kd == "task") != isinstance(s, str):
            raise InvalidInputError(f"action {a!r}: a task action needs a subgoal name and "
                                    f"an info action None; got kind {kd!r}, subgoal {s!r}")
    # Distances are measured in normalized coordinates (see the module docstring of
    # beliefplan.rewards.table); the default space's are the prototypes themselves, bit for bit.
    unit = _readonly(space.normalize(protos))
    # Two categories on one point would make "the reward at a prototype" ambiguous.
    d2 = ((unit[:, None, :] - unit[None, :, :]) ** 2).sum(-1)
    i, j = np.nonzero(np.triu(d2 <= _EXACT_ATOL**2, 1))
    if len(i):
        raise InvalidInputError(f"categories {cats[i[0]]!r} and {cats[j[0]]!r} have the "
                                "same prototype")
    check_scalar(k, "k", low=1)
    power = check_scalar(power, "power", "real", low=0.0, low_open=True)
    return space, unit, power


def _table_space(properties, protos: np.ndarray) -> PropertySpace:
    """The table's property space: ``properties``, or one inferred from the prototypes'
    dimension (the default space for d = 6, a unitless unit cube otherwise)."""
    if properties is not None:
        return as_space(properties)
    if protos.ndim != 2 or protos.shape[1] in (0, DEFAULT_SPACE.dim):
        return DEFAULT_SPACE  # the shape check that follows reports a malformed array
    return PropertySpace([f"property_{j}" for j in range(protos.shape[1])])
