"""Reading a run's ``trials.jsonl``: the verified records, and a damaged last line left out.

A process killed while writing leaves at most its last line damaged: it is dropped and
returned as data (:class:`DroppedLine`), and damage anywhere else is refused. The writer
resuming a run (:meth:`~beliefplan.experiment.rundir.TrialLog.load`) and the readers for a
report (:func:`read_trials`, :func:`read_trial_lines`) share this one parser, so they agree
on what a run holds.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

from beliefplan.errors import InvalidInputError
from beliefplan.experiment.rundir_format import TRIALS_FILE, RunDirError
from beliefplan.experiment.trial_codec import decode_record

__all__ = ["DroppedLine", "TrialLines", "read_trial_lines", "read_trials"]


@dataclass(frozen=True)
class DroppedLine:
    """A damaged or truncated last line of ``trials.jsonl``, left out by the readers.

    Attributes
    ----------
    file : str
    line : int
        Its line number (1-based).
    reason : str
        Why it cannot be decoded.
    """

    file: str
    line: int
    reason: str

    def __str__(self) -> str:
        return f"{self.file} line {self.line}: damaged or truncated last record ({self.reason})"


@dataclass(frozen=True)
class TrialLines:
    """What :func:`read_trial_lines` read: the intact records and the line it left out."""

    records: list
    dropped: DroppedLine | None


def _parse_trials(data: bytes, path: Path, line_of: dict
                  ) -> tuple[list, int | None, DroppedLine | None]:
    """Records of a ``trials.jsonl`` content, the byte offset to cut a bad last line at and
    that line (as data: each caller says what it does with it)."""
    lines = data.split(b"\n")
    if lines and lines[-1] == b"":
        lines.pop()  # the newline that ends the last record
    records, offset, cut, dropped = [], 0, None, None
    line_of.clear()
    for i, raw in enumerate(lines):
        number = i + 1
        try:
            rec = decode_record(raw, f"{path} line {number}")
        except InvalidInputError as exc:
            if i < len(lines) - 1:
                raise RunDirError(str(path), number, f"damaged record in the middle of the "
                                  f"file ({_reason(exc)}); it cannot be redone safely: "
                                  "restore the line or start a new run") from None
            dropped = DroppedLine(str(path), number, _reason(exc))
            cut = offset
            break
        key = (rec.strategy, rec.index)
        if key in line_of:
            raise RunDirError(str(path), number, f"({rec.strategy!r}, trial {rec.index}) "
                              f"was already recorded on line {line_of[key]}")
        line_of[key] = number
        records.append(rec)
        offset += len(raw) + 1
    return records, cut, dropped


def _reason(exc: InvalidInputError) -> str:
    # the message without the "<file> line N: " it was given for context
    text = str(exc)
    return text.split(": ", 1)[1] if ": " in text else text


def read_trials(path: str | os.PathLike) -> list:
    """The verified records of a run directory, without changing it (e.g. for a report).

    Parameters
    ----------
    path : path
        The run directory.

    Returns
    -------
    list of TrialRecord
        In file (completion) order; a damaged last line is left out with a warning.

    Raises
    ------
    RunDirError
        For a missing ``trials.jsonl``, a damaged record that is not the last line, or a
        (strategy, trial) recorded twice.
    """
    got = read_trial_lines(path)
    if got.dropped is not None:
        warnings.warn(f"{got.dropped}; dropping it and running that trial again", stacklevel=2)
    return got.records


def read_trial_lines(path: str | os.PathLike) -> TrialLines:
    """:func:`read_trials` without the warning: the records, and the dropped last line as
    data (for a reader that reports it in its own words, as ``beliefplan report`` does).

    Raises
    ------
    RunDirError
        As :func:`read_trials`.
    """
    file = Path(path) / TRIALS_FILE
    try:
        data = file.read_bytes()
    except OSError as exc:
        raise RunDirError(str(file), None, f"cannot be read ({exc.strerror or exc})") from None
    records, _, dropped = _parse_trials(data, file, {})
    return TrialLines(records, dropped)
