"""Reading and checking a run directory for the report: :func:`load_run`.

It builds on :mod:`beliefplan.experiment.rundir` (the records, the configuration and a
dropped last line, as data) and adds the checks the figures need; its errors are
:class:`~beliefplan.experiment.rundir.RunDirError`, naming the file and the field or line.
"""

from __future__ import annotations

import json
import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from beliefplan.experiment.recorded import read_record
from beliefplan.experiment.rundir import (
    CONFIG_FILE,
    SUMMARY_FILE,
    TRIALS_FILE,
    RunDirError,
    read_seeds,
    read_trial_lines,
    seed_dir,
)

__all__ = ["RunDirectory", "load_run"]


_RESULTS = ("success", "failure", "undecided")
_KINDS = ("info", "best", "other")


# ------------------------------------------------------------------------------ reading
@dataclass(frozen=True)
class RunDirectory:
    """A checked run directory.

    Attributes
    ----------
    path : pathlib.Path
    config : dict
        ``config.json``.
    records : tuple of TrialRecord
        The intact records of ``trials.jsonl``, in file order (with their ``observations``
        and ``beliefs``).
    summary : dict
        ``summary.json``, or (``complete`` False) the same summary recomputed from the
        records present.
    complete : bool
        Whether ``summary.json`` exists.
    notes : tuple of str
        What the reader left out or recomputed.
    """

    path: Path
    config: dict
    records: tuple
    summary: dict
    complete: bool
    notes: tuple = ()

    @property
    def components(self) -> dict[str, np.ndarray | tuple]:
        """The prior's components: ``means`` (K, 6), ``covs`` (K, 6, 6), ``weights`` (K,),
        ``actions`` (tuple of K str)."""
        comp = self.config["components"]
        return {"means": np.asarray(comp["means"], float),
                "covs": np.asarray(comp["covs"], float),
                "weights": np.asarray(comp["weights"], float),
                "actions": tuple(comp["actions"])}

    @property
    def catalog(self):
        """The food catalog the trials ran in: a user's (``options.catalog``) or the
        built-in one."""
        from beliefplan.sim.food.catalogs import Catalog

        raw = self.config.get("options", {}).get("catalog")
        return Catalog.builtin() if raw is None else Catalog.from_dict(
            raw, source=f"{self.path / 'config.json'} options.catalog")

    @property
    def robot(self):
        """The robot the trials sensed with (``options.robot``; default: the Panda)."""
        from beliefplan.sim.robots import Robot

        return Robot.from_dict(self.config.get("options", {}).get("robot"))

    @property
    def kitchen_seed(self) -> int:
        """The seed of the kitchen the trials ran in (the data set's), else the run seed."""
        seed = self.config.get("options", {}).get("kitchen_seed")
        return int(seed) if _is_int(seed) and seed >= 0 else int(self.config["seed"])


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _check_record(rec, cfg: dict, k: int, file: Path, line: int) -> None:
    """What the figures need of a verified record: known names, K components."""
    def fail(message: str):
        raise RunDirError(str(file), line, message)

    if rec.strategy not in cfg["strategies"]:
        fail(f"strategy {rec.strategy!r} is not one of config.json's strategies "
             f"({', '.join(cfg['strategies'])})")
    # a trial that stopped without acting (mc's no_act_value) may hold no action at all
    if (not rec.actions and rec.result == "success") or len(rec.actions) > cfg["max_steps"]:
        fail(f"a trial takes 0 (if it did not succeed) to max_steps = {cfg['max_steps']} "
             f"actions; this one {len(rec.actions)}")
    bad = [kd for kd in rec.kinds if kd not in _KINDS]
    if bad:
        fail(f"kinds must be {', '.join(_KINDS)}; got {bad[0]!r}")
    if rec.result not in _RESULTS:
        fail(f"result must be one of {', '.join(_RESULTS)}; got {rec.result!r}")
    for s, b in enumerate(rec.beliefs):
        if b.weights.shape[0] != k:
            fail(f"beliefs[{s}] has {b.weights.shape[0]} components; config.json has {k}")
        if not (np.all(np.isfinite(b.weights)) and np.all(np.isfinite(b.means))
                and np.all(np.isfinite(b.covs))):
            fail(f"beliefs[{s}] holds NaN or inf")


def _read_records(root: Path, cfg: dict, k: int) -> tuple[list, list[str]]:
    file = root / TRIALS_FILE
    if not file.exists():
        return [], [f"{TRIALS_FILE} is missing: no trial has completed"]
    got = read_trial_lines(root)
    records = got.records
    # a damaged last line (a write cut short) is left out by the reader, as data
    notes = [] if got.dropped is None else [
        f"{got.dropped}; left out (a write cut short, e.g. by an interruption; a resumed run "
        "redoes that trial)"]
    for n, rec in enumerate(records, 1):  # a dropped line can only be the last
        _check_record(rec, cfg, k, file, n)
    return records, notes


def _recomputed_summary(cfg: dict, records: list) -> dict:
    """TaskResult.to_dict() of the records present (a run without summary.json)."""
    from beliefplan.experiment.results import TaskResult

    spec = cfg["options"]["task_spec"]  # read_record checked how it scores the trials
    by = {s: [] for s in cfg["strategies"]}
    for r in sorted(records, key=lambda r: r.index):
        by[r.strategy].append(r)
    table = cfg.get("reward_table")
    order = table.get("subgoals") if isinstance(table, dict) else None
    seen = list(dict.fromkeys(r.subgoal for r in records))
    if isinstance(order, list):
        seen = [s for s in order if s in seen] + [s for s in seen if s not in order]
    result = TaskResult(task=cfg["task"], seed=cfg["seed"], trials=cfg["trials"],
                        max_steps=cfg["max_steps"], headline=spec["headline"],
                        no_task_action=spec["no_task_action"],
                        strategies=tuple(cfg["strategies"]),
                        records={s: tuple(v) for s, v in by.items()}, subgoals=tuple(seen),
                        rewards=cfg["rewards"])
    return result.to_dict()


def _check_summary(summary, cfg: dict, file: Path) -> None:
    if not isinstance(summary, dict):
        raise RunDirError(str(file), None, "must hold a JSON object")
    for key in ("strategies", "headline", "max_steps"):
        if key not in summary:
            raise RunDirError(str(file), key, "missing")
    strat = summary["strategies"]
    if not isinstance(strat, dict):
        raise RunDirError(str(file), "strategies", "must map names to summaries")
    for s in cfg["strategies"]:
        if not isinstance(strat.get(s), dict):
            raise RunDirError(str(file), f"strategies.{s}", "missing (config.json runs it)")
        for key in ("success_rate", "failure_rate", "ci95", "steps"):
            if key not in strat[s]:
                raise RunDirError(str(file), f"strategies.{s}.{key}", "missing")
        d = strat[s]
        for key in ("success_rate", "failure_rate", "undecided_rate", "best_rate",
                    "mean_steps"):
            if key in d and not (isinstance(d[key], numbers.Real) and math.isfinite(d[key])):
                raise RunDirError(str(file), f"strategies.{s}.{key}", f"must be a number; got "
                                  f"{d[key]!r}")
        for key in ("successes", "failures", "undecided"):
            if key in d and not (_is_int(d[key]) and d[key] >= 0):
                raise RunDirError(str(file), f"strategies.{s}.{key}", f"must be a count; got "
                                  f"{d[key]!r}")
        for key in ("ci95", "ci95_success", "ci95_failure"):
            ci = d.get(key, [0.0, 1.0])
            if not (isinstance(ci, list) and len(ci) == 2
                    and all(isinstance(v, numbers.Real) and math.isfinite(v) for v in ci)):
                raise RunDirError(str(file), f"strategies.{s}.{key}", f"must be [low, high]; "
                                  f"got {ci!r}")
        steps = d["steps"]
        if not isinstance(steps, list) or not all(
                isinstance(d, dict) and all(isinstance(d.get(kd), numbers.Real)
                                            for kd in _KINDS) for d in steps):
            raise RunDirError(str(file), f"strategies.{s}.steps",
                              "must be a list of {info, best, other} shares")


def load_run(path: str | Path) -> RunDirectory:
    """Read and check a run directory (with :mod:`beliefplan.experiment.rundir`'s readers).

    Parameters
    ----------
    path : str or path
        The directory ``beliefplan run`` wrote.

    Returns
    -------
    RunDirectory

    Raises
    ------
    RunDirError
        When ``path`` is not a directory, lacks ``config.json``, holds invalid JSON (the
        message names the line), lacks a key of the format, has a field of the wrong shape,
        a record that does not belong to the run, or a damaged ``trials.jsonl`` line before
        its last. The message names the file and the field or line.
    """
    root = Path(path)
    seeds = read_seeds(root)
    if seeds is not None and not (root / CONFIG_FILE).exists():
        raise RunDirError(str(root), None, f"is a multi-seed run (seeds {seeds}); report one "
                          f"seed's run directory inside it, e.g. {seed_dir(root, seeds[0])}")
    cfg = read_record(root)
    k = len(cfg["components"]["means"])
    records, notes = _read_records(root, cfg, k)
    file = root / SUMMARY_FILE
    if file.exists():
        try:
            summary = json.loads(file.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise RunDirError(str(file), None, f"cannot be read ({exc})") from None
        except json.JSONDecodeError as exc:
            raise RunDirError(str(file), None, f"is not valid JSON ({exc})") from None
        _check_summary(summary, cfg, file)
        complete = True
    else:
        summary = _recomputed_summary(cfg, records)
        complete = False
        notes.append(f"no {SUMMARY_FILE}: the run has not completed; the summary is "
                     f"recomputed from the {len(records)} records present")
    return RunDirectory(root, cfg, tuple(records), summary, complete, tuple(notes))


def _n_trials(d: Mapping) -> int:
    """Trials of one strategy's summary (its counts)."""
    return int(d.get("successes", 0)) + int(d.get("failures", 0)) + int(d.get("undecided", 0))
