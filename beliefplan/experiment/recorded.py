"""A run directory's recorded configuration read back: :func:`read_record`,
:func:`config_from_record` and :func:`decisive`.

:func:`~beliefplan.experiment.runner.run_task` writes ``config.json`` with the settings
resolved (the task spec, the trial count, the reward table's content) and what the fitted
models gave (their components and key). A resume and the report read it through
:func:`read_record` (one reader, one set of checks); :func:`config_from_record` rebuilds the
:class:`~beliefplan.experiment.config.RunConfig` it records, and :func:`decisive` is the part
a resumed run must reproduce.
"""

from __future__ import annotations

import dataclasses
import hashlib
import numbers
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.config import RunConfig
from beliefplan.experiment.rundir import CONFIG_FILE, RunDirError, canonical, read_config
from beliefplan.properties import PROPERTIES

__all__ = ["RESUME_KEYS", "config_from_record", "decisive", "read_record", "same_settings"]

#: The fields of ``config.json`` that decide a run's trials: a resumed run must rebuild
#: each as the run recorded it (top-level keys, then ``options.<key>``).
RESUME_KEYS = ("task", "seed", "trials", "strategies", "max_steps", "reward_table",
               "components", "options.task_spec", "options.rule", "options.prior",
               "options.planner_options", "options.kitchen_seed", "options.models_key",
               "options.derived_planner_options", "options.catalog", "options.robot")


_COMPONENT_KEYS = ("means", "covs", "weights", "actions")


def read_record(path: str | os.PathLike) -> dict:
    """A run directory's ``config.json``, read and checked: what a resume and the report
    both read.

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
        For a missing, unreadable, edited or malformed file
        (:func:`~beliefplan.experiment.rundir.read_config`), or a field of the wrong type or
        shape (seed, trials, max_steps, task, strategies, properties, components), naming
        the file and the field.
    """
    cfg = read_config(path)
    _check_fields(cfg, Path(path) / CONFIG_FILE)
    return cfg


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _array(value, shape: tuple, file: Path, field_: str) -> np.ndarray:
    """A finite float array of the given shape (None in ``shape`` matches any length)."""
    want = "(" + ", ".join("K" if s is None else str(s) for s in shape) + ")"
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise RunDirError(str(file), field_, f"must be an array of numbers of shape {want}"
                          ) from None
    if arr.ndim != len(shape) or any(s is not None and s != a
                                     for s, a in zip(shape, arr.shape, strict=True)):
        raise RunDirError(str(file), field_, f"must have shape {want}; got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise RunDirError(str(file), field_, "holds NaN or inf")
    return arr


def _check_fields(cfg: dict, file: Path) -> None:
    """What the trials and the figures need of config.json beyond its keys."""
    for key, low in (("seed", 0), ("trials", 1), ("max_steps", 1)):
        if not _is_int(cfg[key]) or cfg[key] < low:
            raise RunDirError(str(file), key, f"must be an integer >= {low}; got {cfg[key]!r}")
    for key in ("task", "rewards"):
        if not isinstance(cfg[key], str):
            raise RunDirError(str(file), key, f"must be a string; got {cfg[key]!r}")
    spec = cfg["options"]["task_spec"]
    # how the task scores its trials: the report's recomputed summary reads them as recorded
    for key, allowed in (("headline", ("success", "failure")),
                         ("no_task_action", ("failure", "undecided"))):
        value = spec.get(key) if isinstance(spec, dict) else None
        if value not in allowed:
            raise RunDirError(str(file), f"options.task_spec.{key}", f"must be one of "
                              f"{', '.join(allowed)}; got {value!r}")
    strategies = cfg["strategies"]
    if (not isinstance(strategies, list) or not strategies
            or not all(isinstance(s, str) and s for s in strategies)
            or len(set(strategies)) != len(strategies)):
        raise RunDirError(str(file), "strategies", f"must be a non-empty list of distinct "
                          f"names; got {strategies!r}")
    props = cfg["properties"]
    if not isinstance(props, list) or len(props) != len(PROPERTIES) or not all(
            isinstance(s, str) for s in props):
        raise RunDirError(str(file), "properties", f"must list the {len(PROPERTIES)} "
                          f"property names; got {props!r}")
    comp = cfg["components"]
    if not isinstance(comp, dict):
        raise RunDirError(str(file), "components", "must be an object with "
                          f"{', '.join(_COMPONENT_KEYS)}")
    for key in _COMPONENT_KEYS:
        if key not in comp:
            raise RunDirError(str(file), f"components.{key}", "missing")
    means = _array(comp["means"], (None, 6), file, "components.means")
    k = means.shape[0]
    if k == 0:
        raise RunDirError(str(file), "components.means", "is empty")
    _array(comp["covs"], (k, 6, 6), file, "components.covs")
    _array(comp["weights"], (k,), file, "components.weights")
    acts = comp["actions"]
    if not isinstance(acts, list) or len(acts) != k or not all(isinstance(a, str)
                                                              for a in acts):
        raise RunDirError(str(file), "components.actions", f"must list {k} action names (one "
                          f"per component); got {acts!r}")



def decisive(config: Mapping) -> dict:
    """The part of a ``config.json`` that decides the trials (:data:`RESUME_KEYS`).

    Parameters
    ----------
    config : mapping
        A run directory's configuration.

    Returns
    -------
    dict
        Dotted key -> value (None where the configuration has no such key), with
        ``"sha256"`` the digest of the rest. What a resume compares, not all that shapes
        the trials: the faults and the oracle, for one, are rebuilt from the record.
    """
    out = {}
    for key in RESUME_KEYS:
        top, _, sub = key.partition(".")
        out[key] = (config.get("options") or {}).get(sub) if sub else config.get(top)
    out["sha256"] = hashlib.sha256(canonical(out).encode()).hexdigest()
    return out



def same_settings(now: Mapping, config: Mapping) -> bool:
    """Whether a resumed run's settings (:meth:`RunConfig.to_dict`) are those a
    ``config.json`` recorded: the recorded ones equal, by their ``settings_sha256``, and any
    setting the record lacks (one added to :class:`RunConfig` since) at its default.

    Parameters
    ----------
    now : mapping
        The resumed run's settings.
    config : mapping
        The run directory's configuration, with ``settings`` and ``settings_sha256``.
    """
    from beliefplan.experiment.config import settings_digest

    then = config["settings"]
    if now is None:  # settings with no JSON form cannot be those recorded
        return False
    added = [k for k in now if k not in then]
    if added:
        defaults = RunConfig().to_dict()
        if any(now[k] != defaults[k] for k in added):
            return False
    if any(k not in now for k in then):
        return False
    return settings_digest({k: now[k] for k in then}) == config.get("settings_sha256")


def config_from_record(config: Mapping, where: str) -> RunConfig:
    """The settings a run directory's ``config.json`` recorded (resolved: the task as
    its spec, the reward table as its content, the trial count and the steps as the
    run used them): :meth:`RunConfig.from_dict` of its ``settings``, or, for a record
    written before it, the same rebuilt from the fields that decide the trials.

    Parameters
    ----------
    config : mapping
        :func:`~beliefplan.experiment.rundir.read_config`'s dictionary.
    where : str
        The file, for the errors.

    Raises
    ------
    RunDirError
        For a recorded setting that cannot be rebuilt, naming the file and the field.
    """
    from beliefplan.data.dataset import DatasetConfig
    from beliefplan.rewards import RewardTable
    from beliefplan.sim.food.catalogs import Catalog
    from beliefplan.tasks import TaskSpec

    if config.get("settings") is not None:  # the RunConfig itself (runs since its record)
        settings = config["settings"]
        try:
            rebuilt = RunConfig.from_dict(settings, source=f"{where} settings")
        except (InvalidInputError, UnknownNameError) as exc:
            raise RunDirError(where, "settings", f"cannot rebuild the run's settings: {exc}"
                              ) from exc
        except (TypeError, ValueError, AttributeError, KeyError) as exc:  # a hand-edited file
            raise RunDirError(where, "settings", f"the recorded run's settings are malformed "
                              f"({exc})") from exc
        return rebuilt
    # an older record: the settings from the fields that decide the trials
    opts = config["options"]
    try:
        # the run's own catalog, from its recorded content (the user's file may have
        # moved)
        catalog = None
        if opts.get("catalog") is not None:
            catalog = Catalog.from_dict(opts["catalog"],
                                        source=f"{where} options.catalog")
        spec = TaskSpec.from_dict(opts["task_spec"], source=f"{where} options.task_spec",
                                  catalog=catalog)
        table = RewardTable.from_dict(config["reward_table"],
                                      source=f"{where} reward_table")
    except InvalidInputError as exc:
        raise RunDirError(where, None, f"cannot rebuild the run's catalog, task or "
                          f"reward table: {exc}") from exc
    dataset = None
    if opts.get("dataset") is not None:
        if not isinstance(opts["dataset"], dict):
            raise RunDirError(where, "options.dataset", "must be an object of data-set "
                              f"settings; got {opts['dataset']!r}")
        ds = {k: (tuple(v) if isinstance(v, list) else v)
              for k, v in opts["dataset"].items()}
        try:
            dataset = DatasetConfig(**ds)
        except TypeError as exc:
            raise RunDirError(where, "options.dataset", str(exc)) from exc
        if opts.get("robot") is not None:
            from beliefplan.sim.robots import Robot

            try:
                robot = Robot.from_dict(opts["robot"])
            except (InvalidInputError, UnknownNameError) as exc:
                raise RunDirError(where, "options.robot", str(exc)) from exc
            dataset = dataclasses.replace(dataset, robot=robot)
    if not isinstance(config["strategies"], list) or not all(
            isinstance(x, str) for x in config["strategies"]):
        raise RunDirError(where, "strategies", f"must be a list of planner names; got "
                          f"{config['strategies']!r}")
    try:
        return RunConfig(spec, strategies=tuple(config["strategies"]), trials=config["trials"],
                         seed=config["seed"], rewards=table, dataset=dataset,
                         perception=opts.get("perception"), categories=opts.get("categories"),
                         rule=opts["rule"], prior=opts["prior"],
                         planner_options=opts["planner_options"],
                         max_steps=config["max_steps"], faults=opts.get("faults"),
                         unseen=opts.get("unseen"), oracle=opts.get("oracle", True),
                         catalog=catalog)
    except InvalidInputError as exc:  # a setting of the recorded run is wrong
        raise RunDirError(where, None, f"the recorded run's settings are invalid: {exc}"
                          ) from exc
    except (TypeError, ValueError, AttributeError, KeyError) as exc:  # a hand-edited file
        raise RunDirError(where, None, f"the recorded run's settings are malformed "
                          f"({exc})") from exc
