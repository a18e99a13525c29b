"""The reward-table file format, written: a table as the format's JSON structure and as
the text :meth:`~beliefplan.rewards.table.RewardTable.save` writes.

The counterpart of :mod:`beliefplan.rewards.fileformat`, which reads the format; kept
apart from the table class so that it holds what a table is and does. What is written
round-trips: :meth:`~beliefplan.rewards.table.RewardTable.from_dict` of the structure
rebuilds the same table, and the text holds every float exactly.
"""

from __future__ import annotations

import json
import re


def _table_dict(table) -> dict:
    """``table`` (a RewardTable) in the file format (plain JSON types)."""
    actions = {}
    for i, a in enumerate(table.actions):
        spec = {"kind": table.kinds[i], "subgoal": table.action_subgoals[i]}
        if a in table.notes:
            spec["notes"] = table.notes[a]
        spec["rewards"] = {c: float(r) for c, r in zip(table.categories, table.rewards[i],
                                                        strict=True)}
        actions[a] = spec
    out = {"name": table.name}
    if table.table_notes is not None:
        out["notes"] = table.table_notes
    if not table.properties.is_default:  # absent means the default six: files stay as they are
        out["properties"] = table.properties.to_dict()
    out["categories"] = {c: [float(x) for x in p]
                         for c, p in zip(table.categories, table.prototypes, strict=True)}
    out["actions"] = actions
    out["interpolation"] = {"k": table.k, "power": table.power}
    if table.learned_from is not None:
        out["learned_from"] = list(table.learned_from)
    if table.outcomes is not None:
        out["instance_outcomes"] = table.outcomes.to_dict()
    return out


def _table_text(data: dict) -> str:
    """The JSON text of a table's structure, without the final newline."""
    text = json.dumps(data, indent=2, ensure_ascii=False)
    # One line per prototype: a list of numbers needs no vertical space to be readable.
    return re.sub(r"\[\s+([-+0-9.eE,\s]*?)\s+\]",
                  lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]",
                  text)
