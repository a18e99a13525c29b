"""A run directory's shared ground: its format number, file names and error, canonical JSON.

The writer (:mod:`beliefplan.experiment.rundir`), the record lines
(:mod:`beliefplan.experiment.trial_codec`) and the readers of ``trials.jsonl``
(:mod:`beliefplan.experiment.trial_lines`) all name these files, refuse with
:class:`RunDirError` and hash through :func:`canonical`; these live here, below all three,
so that none has to import another for them. The format itself is described in
:mod:`beliefplan.experiment.rundir`.
"""

from __future__ import annotations

import hashlib
import json

from beliefplan.errors import InvalidInputError

__all__ = [
    "CONFIG_FILE",
    "DIGEST_KEY",
    "FORMAT",
    "SEEDS_FILE",
    "SUMMARY_FILE",
    "TRIALS_FILE",
    "RunDirError",
    "canonical",
    "config_digest",
]

FORMAT = 1
CONFIG_FILE, TRIALS_FILE, SUMMARY_FILE = "config.json", "trials.jsonl", "summary.json"
#: A multi-seed run's directory: this file lists the seeds, one run directory each
#: (``seed<S>/``), and ``summary.json`` holds the pooled result.
SEEDS_FILE = "seeds.json"


class RunDirError(InvalidInputError):
    """A run directory is missing, malformed, damaged or belongs to another run.

    Parameters
    ----------
    path : str
        The file (or directory) concerned.
    where : int, str or None
        The line number (1-based) in ``trials.jsonl``, or the dotted field of
        ``config.json``.
    message : str
        What is wrong.
    """

    def __init__(self, path: str, where: int | str | None, message: str):
        self.path, self.where, self.message = str(path), where, message
        if isinstance(where, int):
            loc = f"{self.path} line {where}"
        elif where:
            loc = f"{self.path} field {where!r}"
        else:
            loc = self.path
        super().__init__(f"{loc}: {message}")

    def __reduce__(self):
        return (type(self), (self.path, self.where, self.message))



def canonical(obj) -> str:
    """The canonical JSON text of plain data: sorted keys, no spaces.

    Parameters
    ----------
    obj : plain JSON data (dict, list, str, int, float, bool, None)

    Returns
    -------
    str
    """
    return json.dumps(obj, sort_keys=True, separators=(",", ":"))


def _sha256(obj) -> str:
    return hashlib.sha256(canonical(obj).encode()).hexdigest()


#: The key of ``config.json`` that holds the digest of the rest of it.
DIGEST_KEY = "config_sha256"


def config_digest(config: dict) -> str:
    """SHA-256 of a run configuration's canonical JSON, without its own digest key.

    Written into ``config.json`` when the run starts;
    :func:`~beliefplan.experiment.rundir.read_config` refuses a
    configuration whose digest no longer matches (an edit after the start). Configurations
    written before the digest existed have none and are read as they are.

    Parameters
    ----------
    config : dict

    Returns
    -------
    str
    """
    return _sha256({k: v for k, v in config.items() if k != DIGEST_KEY})
