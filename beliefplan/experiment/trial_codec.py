"""A trial record as one ``trials.jsonl`` line and back, checksummed.

:func:`encode_record` writes a :class:`~beliefplan.experiment.trial_record.TrialRecord` as
canonical JSON with the ``sha256`` of the rest (the line's keys are listed in
:mod:`beliefplan.experiment.rundir`); :func:`decode_record` checks that digest before it
rebuilds the record, so a line damaged on disk is refused, never read as another trial.
"""

from __future__ import annotations

import json
import numbers

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.experiment.rundir_format import _sha256, canonical
from beliefplan.experiment.trial_record import BeliefSummary, ObservationSummary, TrialRecord

__all__ = ["decode_record", "encode_record", "record_from_dict", "record_to_dict"]

_RECORD_KEYS = ("strategy", "trial", "category", "subgoal", "instance_id", "actions", "kinds",
                "observations", "beliefs", "result", "reason", "best", "details")


def _plain(value):
    """NumPy values as plain Python ones (arrays as nested lists), recursively."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    return value


def record_to_dict(rec) -> dict:
    """A :class:`~beliefplan.experiment.results.TrialRecord` as plain data (without ``sha256``).

    Parameters
    ----------
    rec : TrialRecord

    Returns
    -------
    dict
        The keys of the ``trials.jsonl`` format but ``sha256``.
    """
    return {
        "strategy": rec.strategy,
        "trial": int(rec.index),
        "category": rec.category,
        "subgoal": rec.subgoal,
        "instance_id": None if rec.instance_id is None else int(rec.instance_id),
        "actions": list(rec.actions),
        "kinds": list(rec.kinds),
        "observations": [None if o is None else
                         {"action": o.action, "mean": o.mean.tolist(), "cov": o.cov.tolist()}
                         for o in rec.observations],
        "beliefs": [{"weights": b.weights.tolist(), "means": b.means.tolist(),
                     "covs": b.covs.tolist()} for b in rec.beliefs],
        "result": rec.result,
        "reason": rec.reason,
        "best": list(rec.best),
        "details": _plain(dict(rec.details)),
    }


def encode_record(rec) -> bytes:
    """The ``trials.jsonl`` line of a record: canonical JSON with its ``sha256``, and a newline.

    Parameters
    ----------
    rec : TrialRecord

    Returns
    -------
    bytes
    """
    data = record_to_dict(rec)
    data["sha256"] = _sha256(data)
    return canonical(data).encode() + b"\n"


def record_from_dict(data: dict, where: str = "<record>"):
    """Rebuild a :class:`~beliefplan.experiment.results.TrialRecord` (:func:`record_to_dict`).

    Parameters
    ----------
    data : dict
        The record's keys (a ``sha256`` key is ignored; check it with :func:`decode_record`).
    where : str
        Named in errors.

    Returns
    -------
    TrialRecord

    Raises
    ------
    InvalidInputError
        For missing keys or values of the wrong type or shape.
    """
    if not isinstance(data, dict):
        raise InvalidInputError(f"{where}: a record must be a JSON object; got "
                                f"{type(data).__name__}")
    missing = [k for k in _RECORD_KEYS if k not in data]
    if missing:
        raise InvalidInputError(f"{where}: the record lacks {', '.join(missing)}")
    strs = {k: data[k] for k in ("strategy", "category", "subgoal", "result", "reason")}
    for k, v in strs.items():
        if not isinstance(v, str):
            raise InvalidInputError(f"{where}: {k} must be a string; got {v!r}")
    for k in ("trial", "instance_id"):
        v = data[k]
        if not (isinstance(v, int) and not isinstance(v, bool)) and not (
                k == "instance_id" and v is None):
            raise InvalidInputError(f"{where}: {k} must be an integer; got {v!r}")
    for k in ("actions", "kinds", "best", "observations", "beliefs"):
        if not isinstance(data[k], list):
            raise InvalidInputError(f"{where}: {k} must be a list; got {data[k]!r}")
    if not isinstance(data["details"], dict):
        raise InvalidInputError(f"{where}: details must be an object")
    n = len(data["actions"])
    if len(data["kinds"]) != n or len(data["observations"]) != n or (
            len(data["beliefs"]) != n + 1):
        raise InvalidInputError(f"{where}: {n} actions need {n} kinds, {n} observations and "
                                f"{n + 1} beliefs; got {len(data['kinds'])}, "
                                f"{len(data['observations'])} and {len(data['beliefs'])}")
    try:
        obs = tuple(None if o is None else ObservationSummary(o["action"], o["mean"], o["cov"])
                    for o in data["observations"])
        beliefs = tuple(BeliefSummary(b["weights"], b["means"], b["covs"])
                        for b in data["beliefs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InvalidInputError(f"{where}: malformed observations or beliefs ({exc})") from exc
    return TrialRecord(strs["strategy"], data["trial"], strs["category"], strs["subgoal"],
                       data["instance_id"], tuple(data["actions"]), tuple(data["kinds"]),
                       strs["result"], strs["reason"], tuple(data["best"]),
                       dict(data["details"]), obs, beliefs)


def decode_record(line: bytes | str, where: str = "<record>"):
    """Verify a ``trials.jsonl`` line and rebuild its record.

    Parameters
    ----------
    line : bytes or str
        One line (a trailing newline is allowed).
    where : str
        Named in errors.

    Returns
    -------
    TrialRecord

    Raises
    ------
    InvalidInputError
        For invalid JSON, a missing or wrong ``sha256``, or a malformed record.
    """
    try:
        text = line.decode("utf-8") if isinstance(line, bytes) else line
        data = json.loads(text)
    except (UnicodeDecodeError, ValueError) as exc:
        raise InvalidInputError(f"{where}: not valid JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("sha256"), str):
        raise InvalidInputError(f"{where}: not a record with a sha256")
    digest = data.pop("sha256")
    if _sha256(data) != digest:
        raise InvalidInputError(f"{where}: the sha256 does not match the record (damaged)")
    return record_from_dict(data, where)
