"""Strict JSON for the project's human-edited files (reward tables, task specs)."""

from __future__ import annotations

import json

from beliefplan.errors import FileFieldError

__all__ = ["FieldChecker", "is_comment", "pairs_hook", "parse", "read_text", "show"]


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


def show(value) -> str:
    """A value as JSON for a message (repr for what JSON cannot write), kept short."""
    try:
        text = json.dumps(value)
    except (TypeError, ValueError):
        text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class FieldChecker:
    """Validates parsed JSON top-down so that errors name the file and the dotted field.

    Subclasses set :attr:`error` (a :class:`~beliefplan.errors.FileFieldError` of their
    file's kind) and add the checks of their own fields.

    Parameters
    ----------
    source : str
        The file (or ``"<dict>"``) being read.
    """

    error: type[FileFieldError] = FileFieldError

    def __init__(self, source: str):
        self.source = source

    def fail(self, field, message):
        raise self.error(self.source, field, message)

    def describe(self, value) -> str:
        """How a wrong value is shown in a message (its type name; subclasses may show it)."""
        return type(value).__name__

    def obj(self, value, field, required=(), allowed=None):
        """``value`` if it is a JSON object with the ``required`` keys and, when
        ``allowed`` is given, no key outside it but comments (:func:`is_comment`)."""
        if not isinstance(value, dict):
            self.fail(field, f"expected a JSON object, got {self.describe(value)}")
        dup = getattr(value, "duplicates", ())
        if dup:
            self.fail(field, f"duplicate key {dup[0]!r}; each key may appear once")
        for key in required:
            if key not in value:
                self.fail(field, f"missing the field {key!r}")
        if allowed is not None:
            for key in value:
                if key not in allowed and not is_comment(key):
                    self.fail(field, f"unknown field {key!r}; expected one of {allowed} "
                                     "(or 'notes' / a key starting with '_')")
        return value


def parse(text: str, source: str, error: type[FileFieldError] = FileFieldError):
    """A human-edited file's JSON, its duplicate keys recorded (:func:`pairs_hook`); a syntax
    error raises ``error`` naming ``source``, the line and the column."""
    try:
        return json.loads(text, object_pairs_hook=pairs_hook)
    except json.JSONDecodeError as e:
        raise error(source, None, f"invalid JSON: {e.msg} (column {e.colno})",
                    line=e.lineno) from e


def read_text(path, error: type[FileFieldError] = FileFieldError) -> str:
    """A human-edited file's UTF-8 text; an unreadable or undecodable file raises ``error``
    naming it."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as e:
        raise error(str(path), None, f"cannot read the file ({e.strerror or e})") from e
    except UnicodeDecodeError as e:
        raise error(str(path), None, f"expected UTF-8 text ({e.reason})") from e
