"""Run directories: the configuration, one checksummed record per trial, the summary.

A run directory lets a run outlive its process: :func:`beliefplan.experiment.runner.run_task` with
``out`` (``beliefplan run``) writes one, and :func:`beliefplan.experiment.runner.resume_run`
(``beliefplan run --resume DIR``) continues it after an interruption, even a ``SIGKILL``.

Format 1
--------
``DIR/config.json``
    ``{"format": 1, "task", "seed", "trials", "strategies": [...], "rewards": name or path,
    "max_steps", "options": {...}, "versions": {"beliefplan", "python", "numpy", "scipy",
    "scikit-learn", "pybullet"}, "created": ISO-8601 time, "properties": [the 6 names],
    "components": {"means": K x 6, "covs": K x 6 x 6, "weights": K, "actions": [the info
    action each component came from]}, "reward_table": the reward table's to_dict()}``.
    ``options`` holds what else decides the trials: ``task_source`` (a built-in name or a
    file's absolute path), ``task_spec`` (the task in its file format), ``rule``, ``prior``,
    ``planner_options`` (per strategy, defaults included), ``dataset``, ``perception`` and
    ``categories`` (the fit settings; ``null`` when the models were given to ``run_task``),
    ``models_key`` and ``kitchen_seed``; when the run uses a planner or perceiver of another
    package, ``plugins``: ``{"planners" | "perceivers": {name: {"group", "entry_point",
    "distribution", "version"}}}`` (what a resume without it tells the user to install).
    Written once, atomically, before the first trial.
``DIR/trials.jsonl``
    One JSON object per line per completed (strategy, trial), appended, flushed and synced
    (``os.fsync``) as each trial completes, in completion order: ``{"strategy", "trial",
    "category", "subgoal", "instance_id", "actions": [...], "kinds": [...], "observations":
    [null or {"action", "mean": [6], "cov": 6x6}] one per action, "beliefs": [{"weights":
    [K], "means": K x 6, "covs": K x 6 x 6}] of length len(actions) + 1 (the prior first,
    then after each step), "result", "reason", "best": [...], "details": {...}, "sha256"}``
    where ``sha256`` is the hex digest of the canonical JSON (:func:`canonical`: sorted keys,
    separators ``(",", ":")``) of the record without the ``"sha256"`` key. The writer writes
    each line in that canonical form.
``DIR/summary.json``
    ``TaskResult.to_dict()`` (indented by 2, newline-terminated), written atomically when the
    run completes; it is computed from the records in canonical order (strategy order, trial
    index), so completion order never changes it.

Reading ``trials.jsonl`` (:meth:`TrialLog.load`, :func:`read_trials`): a record whose JSON
or checksum is bad is refused with a :class:`RunDirError` naming the file and the line,
unless it is the last line -- the trace of a process killed while writing it: that line is
dropped with a warning (and cut off the file when repairing), and its trial runs again.

This module is the directory itself: its writer :class:`TrialLog`, the checks of a new one,
``config.json`` and the seeds of a multi-seed run. The format number, file names, error and
canonical JSON are in :mod:`~beliefplan.experiment.rundir_format`, a record's line in
:mod:`~beliefplan.experiment.trial_codec` and the readers of ``trials.jsonl`` in
:mod:`~beliefplan.experiment.trial_lines`; their public names are importable from here too.
"""

from __future__ import annotations

import json
import os
import re
import warnings
from datetime import datetime, timezone
from pathlib import Path

from beliefplan.errors import InvalidInputError
from beliefplan.experiment.rundir_format import (
    CONFIG_FILE,
    DIGEST_KEY,
    FORMAT,
    SEEDS_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    RunDirError,
    canonical,
    config_digest,
)
from beliefplan.experiment.trial_codec import (
    decode_record,
    encode_record,
    record_from_dict,
    record_to_dict,
)
from beliefplan.experiment.trial_lines import (
    DroppedLine,
    TrialLines,
    _parse_trials,
    read_trial_lines,
    read_trials,
)

__all__ = [
    "CONFIG_FILE",
    "DIGEST_KEY",
    "FORMAT",
    "SEEDS_FILE",
    "SUMMARY_FILE",
    "TRIALS_FILE",
    "DroppedLine",
    "RunDirError",
    "TrialLines",
    "TrialLog",
    "canonical",
    "check_new_run_dir",
    "decode_record",
    "default_run_dir",
    "encode_record",
    "read_config",
    "read_trial_lines",
    "read_trials",
    "record_from_dict",
    "record_to_dict",
]

_CONFIG_KEYS = ("format", "task", "seed", "trials", "strategies", "rewards", "max_steps",
                "options", "versions", "created", "properties", "components", "reward_table")


# ----------------------------------------------------------------------------- the files
def _write_json_atomic(path: Path, obj, indent: int | None = 2) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(json.dumps(obj, indent=indent) + "\n")
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)  # a reader never sees half a file


def check_new_run_dir(path: str | os.PathLike, writable: bool = False) -> Path:
    """Check that a run directory can be written at ``path``: new, or an empty directory.

    Parameters
    ----------
    path : path
    writable : bool
        Also make the directory (with its parents) and write and remove a file there, so
        that an unwritable place fails before a long training, not after it; the folders
        made for the check are removed again.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InvalidInputError
        When ``path`` is not a path.
    RunDirError
        When ``path`` is a file, a directory that already holds a run or other files, or
        (``writable``) cannot be written.
    """
    if not isinstance(path, str | os.PathLike):
        raise InvalidInputError(f"out must be a path (str or os.PathLike); got {path!r}")
    root = Path(path)
    if root.exists() and not root.is_dir():
        raise RunDirError(str(root), None, "exists and is not a directory")
    for name in (CONFIG_FILE, TRIALS_FILE, SUMMARY_FILE, SEEDS_FILE):
        if (root / name).exists():
            raise RunDirError(str(root), None, f"already holds a run ({name}); continue it "
                              "with --resume (resume_run) or choose another directory")
    if root.is_dir():
        others = sorted(p.name for p in root.iterdir())
        if others:
            raise RunDirError(str(root), None, f"is not empty and holds no run ({len(others)} "
                              f"entries, e.g. {others[0]!r}); choose a new or empty directory")
    if writable:
        # the folders this check makes are removed again: a command refused later (a bad
        # table, an interrupted training) leaves nothing behind; TrialLog.create makes them
        made = [p for p in (root, *root.parents) if not p.exists()]
        try:
            root.mkdir(parents=True, exist_ok=True)
            probe = root / ".write-check"
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise RunDirError(str(root), None, f"cannot be written ({exc.strerror or exc})"
                              ) from None
        finally:
            for p in made:  # deepest first
                try:
                    p.rmdir()
                except OSError:
                    break  # not made here after all, or no longer empty: leave it
    return root


def default_run_dir(task, seed: int, root: str | os.PathLike = ".",
                    now: datetime | None = None) -> Path:
    """A fresh ``beliefplan-runs/<task>-seed<S>-<UTC timestamp>`` directory path.

    Parameters
    ----------
    task : str or path
        The task's name; a spec file's stem is used for a path.
    seed : int
    root : path
        Where ``beliefplan-runs`` lies (default: the current directory).
    now : datetime, optional
        The time to stamp (default: now, UTC).

    Returns
    -------
    pathlib.Path
        A path that does not exist yet (``-2``, ``-3``, ... appended when one does).
    """
    name = os.fspath(task)
    if name.endswith(".json") or "/" in name or os.sep in name:
        name = Path(name).stem
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("._") or "task"
    stamp = (now or datetime.now(timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    base = Path(root) / "beliefplan-runs" / f"{name}-seed{seed}-{stamp}"
    path, k = base, 1
    while path.exists():
        k += 1
        path = base.with_name(f"{base.name}-{k}")
    return path


def read_config(path: str | os.PathLike) -> dict:
    """The ``config.json`` of a run directory, checked for its format and keys.

    Parameters
    ----------
    path : path
        The run directory.

    Returns
    -------
    dict

    Raises
    ------
    RunDirError
        For a missing, unreadable or malformed file, or another format.
    """
    file = Path(path) / CONFIG_FILE
    if not Path(path).is_dir():
        why = "a file, not a directory" if Path(path).exists() else "no such directory"
        raise RunDirError(str(path), None, f"is not a run directory ({why})")
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise RunDirError(str(file), None, f"cannot be read ({exc.strerror or exc}); is "
                          f"{path} a run directory?") from None
    try:
        cfg = json.loads(text)
    except ValueError as exc:
        raise RunDirError(str(file), None, f"is not valid JSON ({exc})") from None
    if not isinstance(cfg, dict):
        raise RunDirError(str(file), None, "must hold a JSON object")
    if DIGEST_KEY in cfg and cfg[DIGEST_KEY] != config_digest(cfg):
        # before any field check: an edit is blamed as one, not on the field it broke
        raise RunDirError(str(file), None, "was edited after the run started (its "
                          f"{DIGEST_KEY} does not match its content): a resume or report "
                          "would mix or mislabel trials; start a new run instead")
    if cfg.get("format") != FORMAT:
        raise RunDirError(str(file), "format", f"expected {FORMAT}; got "
                          f"{cfg.get('format')!r}")
    for key in _CONFIG_KEYS:
        if key not in cfg:
            raise RunDirError(str(file), key, "missing")
    if not isinstance(cfg["options"], dict):
        raise RunDirError(str(file), "options", "must be an object")
    for key in ("task_spec", "rule", "prior", "planner_options"):
        if key not in cfg["options"]:
            raise RunDirError(str(file), f"options.{key}", "missing")
    return cfg


def _lock(f) -> None:
    """An exclusive advisory lock (POSIX), released when the file closes or the process dies."""
    try:
        import fcntl
    except ImportError:  # no advisory locks here: a second writer is not detected
        return
    try:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        f.close()
        raise RunDirError(str(f.name), None, "another process is writing this run") from None


class TrialLog:
    """The writer of a run directory: ``trials.jsonl`` appended record by record.

    Build it with :meth:`create` (a new run) or :meth:`open` (a run to continue); either
    takes an exclusive lock on ``trials.jsonl``, so two processes never write one run.

    Attributes
    ----------
    root : pathlib.Path
        The run directory.
    path : pathlib.Path
        Its ``trials.jsonl``.
    line_of : dict of (str, int) to int
        After :meth:`load`: the line of each (strategy, trial) record.
    """

    def __init__(self, root: Path, file):
        self.root, self.path, self._f = root, root / TRIALS_FILE, file
        self.line_of: dict[tuple[str, int], int] = {}
        self._needs_newline = False

    @classmethod
    def create(cls, path: str | os.PathLike, config: dict) -> TrialLog:
        """Make the directory, write ``config.json`` and an empty ``trials.jsonl``.

        Parameters
        ----------
        path : path
            A new directory or one without a run (:func:`check_new_run_dir`).
        config : dict
            The ``config.json`` content.

        Returns
        -------
        TrialLog
        """
        root = check_new_run_dir(path)
        try:
            root.mkdir(parents=True, exist_ok=True)
            _write_json_atomic(root / CONFIG_FILE, {**config, DIGEST_KEY: config_digest(config)})
            f = open(root / TRIALS_FILE, "ab")  # kept open for the run
        except OSError as exc:
            raise RunDirError(str(root), None, f"cannot be written ({exc})") from None
        _lock(f)
        return cls(root, f)

    @classmethod
    def open(cls, path: str | os.PathLike) -> TrialLog:
        """Open an existing run's ``trials.jsonl`` for appending (created when absent).

        Parameters
        ----------
        path : path
            The run directory.

        Returns
        -------
        TrialLog
        """
        root = Path(path)
        try:
            f = open(root / TRIALS_FILE, "r+b")  # kept open for the run
        except FileNotFoundError:
            f = open(root / TRIALS_FILE, "w+b")  # killed before any trial
        except OSError as exc:
            raise RunDirError(str(root / TRIALS_FILE), None, f"cannot be opened ({exc})"
                              ) from None
        _lock(f)
        return cls(root, f)

    def load(self, repair: bool = True) -> list:
        """Read and verify the records written so far.

        Parameters
        ----------
        repair : bool
            Cut a damaged last line off the file (so appends continue after the last good
            record), and end a complete last record that lacks its newline.

        Returns
        -------
        list of TrialRecord
            In file order.

        Raises
        ------
        RunDirError
            For a damaged record that is not the last line, or a (strategy, trial) recorded
            twice.

        Warns
        -----
        UserWarning
            When the last line is damaged or truncated and is dropped.
        """
        self._f.seek(0)
        data = self._f.read()
        records, cut, dropped = _parse_trials(data, self.path, self.line_of)
        if dropped is not None:
            warnings.warn(f"{dropped}; dropping it and running that trial again",
                          stacklevel=2)
        if repair:
            if cut is not None:
                self._f.truncate(cut)
                os.fsync(self._f.fileno())
            elif data and not data.endswith(b"\n"):
                self._needs_newline = True
        self._f.seek(0, os.SEEK_END)
        return records

    def append(self, line: bytes) -> None:
        """Append one encoded record (:func:`encode_record`), flushed and synced to disk."""
        if self._needs_newline:
            line = b"\n" + line
            self._needs_newline = False
        self._f.write(line)
        self._f.flush()
        os.fsync(self._f.fileno())

    def write_summary(self, summary: dict) -> None:
        """Write ``summary.json`` atomically (``TaskResult.to_dict()``)."""
        _write_json_atomic(self.root / SUMMARY_FILE, summary)

    def close(self) -> None:
        """Close ``trials.jsonl`` (and release its lock)."""
        if not self._f.closed:
            self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ----------------------------------------------------------------------- multi-seed runs
def seed_dir(root: str | os.PathLike, seed: int) -> Path:
    """The run directory of one seed inside a multi-seed run's directory."""
    return Path(root) / f"seed{int(seed)}"


def write_seeds(root: str | os.PathLike, seeds) -> None:
    """Start a multi-seed run's directory: ``seeds.json`` lists its seeds."""
    path = Path(root)
    try:
        path.mkdir(parents=True, exist_ok=True)
        _write_json_atomic(path / SEEDS_FILE, {"format": 1, "seeds": [int(s) for s in seeds]})
    except OSError as exc:
        raise RunDirError(str(path), None, f"cannot be written ({exc})") from None


def write_pooled_summary(root: str | os.PathLike, summary: dict) -> None:
    """Write a multi-seed run's pooled ``summary.json`` (atomically)."""
    _write_json_atomic(Path(root) / SUMMARY_FILE, summary)


def read_seeds(root: str | os.PathLike) -> list[int] | None:
    """The seeds of a multi-seed run's directory; None for a single run's directory.

    Raises
    ------
    RunDirError
        For a malformed ``seeds.json``.
    """
    path = Path(root) / SEEDS_FILE
    if not path.exists():
        return None
    where = str(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise RunDirError(where, None, f"cannot be read ({exc})") from None
    seeds = data.get("seeds") if isinstance(data, dict) else None
    if (not isinstance(seeds, list) or not seeds
            or not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0
                       for x in seeds) or len(set(seeds)) != len(seeds)):
        raise RunDirError(where, "seeds", f"must be a non-empty list of distinct seeds; got "
                          f"{seeds!r}")
    return seeds
