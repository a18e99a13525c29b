"""Strict JSON for the project's human-edited files (reward tables, task specs)."""

from __future__ import annotations

__all__ = ["is_comment", "pairs_hook"]


class _PairsDict(dict):
    """A JSON object that remembers keys given more than once (json keeps the last)."""

    duplicates: tuple[str, ...] = ()


def pairs_hook(pairs):
    """``json.loads`` hook: a dict that lists the keys given more than once in
    ``.duplicates`` (plain json silently keeps the last)."""
    d = _PairsDict(pairs)
    if len(d) != len(pairs):
        seen, dup = set(), []
        for key, _ in pairs:
            if key in seen and key not in dup:
                dup.append(key)
            seen.add(key)
        d.duplicates = tuple(dup)
    return d


def is_comment(key) -> bool:
    """Keys for human readers, ignored by the parsers: ``"notes"`` and ``"_..."``."""
    return isinstance(key, str) and (key == "notes" or key.startswith("_"))
