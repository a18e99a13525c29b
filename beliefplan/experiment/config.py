"""A run's settings, checked once: :class:`RunConfig`.

:func:`~beliefplan.experiment.runner.run_task` is a thin wrapper that builds one and hands it
to :func:`~beliefplan.experiment.runner.run_config`. A :class:`RunConfig` holds what decides a
run's trials (the task, the strategies, the seeds, the reward table, the models' settings,
the kitchen's conditions); where and how fast they run (workers, executor, cache, progress,
run directory) are arguments of the run, not settings.

A run directory's ``config.json`` records the configuration as the run resolved it (the
task as its spec, the trial count and steps it used, the table's content: ``settings``,
:meth:`RunConfig.to_dict`, and its :meth:`RunConfig.digest`) with what the fitted models
gave; :mod:`beliefplan.experiment.recorded` reads it back, and a resume rebuilds the
:class:`RunConfig` from ``settings``.
"""

from __future__ import annotations

import dataclasses
import numbers
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from pathlib import Path

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.validation import check_scalar

__all__ = ["DEFAULT_STRATEGIES", "EVALUATION_SEEDS", "MAX_TRIALS", "RunConfig",
           "check_strategies", "parse_seeds", "settings_digest"]

#: Strategies compared when none are given: the paper's planner and its two baselines.
DEFAULT_STRATEGIES = ("greedy", "svr-nn", "random")

#: The most trials one seed's run takes: a salad trial costs about 0.2 s on a core, so this
#: is days of kitchen time, and a typo (``--trials 1000000000``) is refused at once.
MAX_TRIALS = 100_000

#: The evaluation protocol's run seeds: published figures pool these (seed 0 is the
#: development seed, on which defaults may be chosen).
EVALUATION_SEEDS = tuple(range(1, 11))

def check_strategies(strategies) -> tuple[str, ...]:
    """Registered planner names from a sequence or a comma-separated string.

    Raises
    ------
    UnknownNameError
        For a name no planner is registered under (listing the known ones).
    InvalidInputError
        For an empty list, a name given twice or something that is not names.
    """
    from beliefplan.planning import planner_names

    if strategies is None:
        return DEFAULT_STRATEGIES
    if isinstance(strategies, str):
        strategies = [s.strip() for s in strategies.split(",")]
    if not isinstance(strategies, Sequence) or not all(isinstance(s, str) for s in strategies):
        raise InvalidInputError("strategies must be planner names: a comma-separated string "
                                f"or a sequence of str; got {strategies!r}")
    names = tuple(strategies)
    if not names:
        raise InvalidInputError("strategies is empty; give at least one")
    known = planner_names()
    for s in names:
        if s not in known:
            raise UnknownNameError("strategy", s, known)
    if len(set(names)) != len(names):
        raise InvalidInputError(f"strategies names one twice: {', '.join(names)}")
    return names


def parse_seeds(seeds) -> list[int]:
    """Run seeds from a list or a command-line string.

    Parameters
    ----------
    seeds : str or sequence of int
        ``"A-B"`` (inclusive, ``A <= B``), ``"A,B,C"``, or a mix (``"1-3,7"``); or integers.

    Returns
    -------
    list of int
        Distinct seeds >= 0, in the given order.

    Raises
    ------
    InvalidInputError
        For an empty list, a range written backwards, a seed given twice or one that is not
        a non-negative integer; the message names ``seeds``.
    """
    if isinstance(seeds, str):
        out = []
        items = [t.strip() for t in seeds.split(",")]
        if not seeds.strip() or not all(items):
            raise InvalidInputError(f"seeds: expected A-B or a comma list of seeds; got "
                                    f"{seeds!r}")
        for item in items:
            lo, dash, hi = item.partition("-")
            try:
                a, b = (int(lo), int(hi)) if dash else (int(item), int(item))
            except ValueError:
                raise InvalidInputError(f"seeds: {item!r} is not a seed or a range A-B of "
                                        "non-negative integers") from None
            if b < a:
                raise InvalidInputError(f"seeds: the range {item!r} is written backwards "
                                        f"(write {b}-{a})")
            out.extend(range(a, b + 1))
    else:
        if isinstance(seeds, numbers.Integral):
            seeds = [seeds]
        try:
            out = list(seeds)
        except TypeError:
            raise InvalidInputError(f"seeds must be a list of integers or a string such as "
                                    f"'1-10'; got {type(seeds).__name__}") from None
        for s in out:
            check_scalar(s, "seeds[...]", low=0)
        out = [int(s) for s in out]
    if not out:
        raise InvalidInputError("seeds is empty; give at least one seed")
    if len(set(out)) != len(out):
        dup = next(s for s in out if out.count(s) > 1)
        raise InvalidInputError(f"seeds names seed {dup} twice")
    return out


def settings_digest(settings: Mapping) -> str:
    """The SHA-256 (hex) of plain run settings (:meth:`RunConfig.to_dict`) as compact JSON
    in their own key order: a table's subgoals and a spec's trials are ordered, and
    :meth:`RunConfig.to_dict` writes every other mapping with sorted keys."""
    import hashlib
    import json

    return hashlib.sha256(json.dumps(settings, separators=(",", ":")).encode()).hexdigest()


def rewards_label(rewards) -> str:
    """The ``rewards`` entry of config.json: a built-in name, a file's absolute path, or a
    given table's name."""
    from beliefplan.rewards import RewardTable

    if isinstance(rewards, RewardTable):
        return rewards.name
    from beliefplan.rewards.table import BUILTIN_TABLES

    text = os.fspath(rewards)
    return text if text in BUILTIN_TABLES else str(Path(text).resolve())


def task_source(name, spec=None) -> str:
    """The ``options.task_source`` of config.json: a built-in name, a file's absolute path
    (else the spec's own source)."""
    from beliefplan.tasks import task_names

    if isinstance(name, str) and name in task_names():
        return name
    if isinstance(name, str | os.PathLike):
        return str(Path(name).resolve())
    return (spec if spec is not None else name).source


def spec_dict(spec) -> dict:
    """A task spec in the file format of :mod:`beliefplan.tasks.registry`."""
    out = {"name": spec.name, "description": spec.description, "max_steps": spec.max_steps,
           "headline": spec.headline, "no_task_action": spec.no_task_action}
    if spec.probe_damage != "reaches":  # recorded where it is not the default (older runs)
        out["probe_damage"] = spec.probe_damage
    if spec.trials is not None:
        out["trials"] = [{"category": c, "subgoal": s} for c, s in spec.trials]
    else:
        out["objects"] = (spec.objects if isinstance(spec.objects, str)
                          else list(spec.objects))
        out["subgoals"] = list(spec.subgoals)
    return out


def _plain_setting(value):
    """A catalog, robot or sequence setting as plain data (:meth:`RunConfig.to_dict`)."""
    from beliefplan.sim.food.catalogs import Catalog
    from beliefplan.sim.robots import Robot

    if isinstance(value, Catalog):  # its content; the built-in one is no setting
        return None if value.is_builtin else {"catalog": value.to_dict()}
    if isinstance(value, Robot):
        return value.to_dict()
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if isinstance(value, tuple):
        return list(value)
    return value


def _setting_back(name: str, value, source: str):
    """:func:`_plain_setting` undone (:meth:`RunConfig.from_dict`)."""
    from beliefplan.sim.food.catalogs import Catalog
    from beliefplan.sim.robots import Robot

    if name == "catalog" and isinstance(value, Mapping):
        return Catalog.from_dict(value["catalog"], source=f"{source} catalog")
    if name == "robot" and isinstance(value, Mapping):
        return Robot.from_dict(value)
    if isinstance(value, list):
        return tuple(value)
    return value


@dataclass(frozen=True)
class RunConfig:
    """The settings of a run: what decides its trials, checked when it is made.

    Every field keeps the name and meaning of the :func:`~beliefplan.experiment.runner.run_task`
    keyword (and ``beliefplan run`` flag) of the same name; see there for each. Sequences
    come back as tuples, ``strategies`` as registered names, ``seeds`` as the parsed list,
    ``faults`` as a :class:`~beliefplan.sim.faults.Faults`.

    Attributes
    ----------
    task : str, path or TaskSpec
    strategies : tuple of str
    trials : int or None
        None: one pass over the task.
    seed : int or None
        None (without ``seeds``): the development seed 0.
    seeds : tuple of int or None
        The seeds whose runs are pooled (instead of ``seed``).
    rewards : str, path or RewardTable
    dataset : DatasetConfig or None
    perception : str, mapping or None
    categories : mapping or None
    rule, prior : str
    planner_options : mapping of str to mapping
        Each strategy's options, as given (:meth:`planner_settings` merges the defaults).
    max_steps : int or None
    faults : Faults
    unseen : tuple of str
    oracle : bool
    catalog, robot, sensor_noise, variability, difficulty, probe_damage
        The kitchen's conditions, as given (:meth:`resolved` folds them into ``dataset``
        and ``catalog``).

    Raises
    ------
    InvalidInputError, UnknownNameError
        For a setting that cannot be right whatever else is given (each names it).

    Examples
    --------
    >>> from beliefplan.experiment.config import RunConfig
    >>> cfg = RunConfig("salad", strategies="greedy,random", seeds="1-3")
    >>> cfg.strategies, cfg.seed_list
    (('greedy', 'random'), [1, 2, 3])
    >>> RunConfig.from_dict(cfg.to_dict()) == cfg   # settings given by name compare equal
    True
    """

    task: object = "salad"
    strategies: tuple = DEFAULT_STRATEGIES
    trials: int | None = None
    seed: int | None = None
    seeds: tuple | None = None
    rewards: object = "expert"
    dataset: object = None
    perception: object = None
    categories: Mapping | None = None
    rule: str = "bayes"
    prior: str = "uniform"
    planner_options: Mapping = field(default_factory=dict)
    max_steps: int | None = None
    faults: object = None
    unseen: tuple = ()
    oracle: bool = True
    catalog: object = None
    robot: object = None
    sensor_noise: float | None = None
    variability: float | None = None
    difficulty: str | None = None
    probe_damage: str | None = None

    def __post_init__(self):
        from beliefplan.sim.faults import Faults

        put = object.__setattr__  # frozen: the checked values replace the given ones
        named = isinstance(self.task, str | os.PathLike)
        if not named and not hasattr(self.task, "base_trials"):  # neither a name nor a spec
            raise InvalidInputError(f"task must be a task name, a spec file's path or a "
                                    f"TaskSpec; got {self.task!r}")
        put(self, "strategies", check_strategies(self.strategies))
        if self.trials is not None:
            put(self, "trials", check_scalar(self.trials, "trials", low=1, high=MAX_TRIALS))
        if self.seeds is not None:
            if self.seed is not None:
                raise InvalidInputError("give seed or seeds, not both")
            put(self, "seeds", tuple(parse_seeds(self.seeds)))
        elif self.seed is not None:
            put(self, "seed", check_scalar(self.seed, "seed", low=0))
        put(self, "rewards", "expert" if self.rewards is None else self.rewards)
        if self.max_steps is not None:
            put(self, "max_steps", check_scalar(self.max_steps, "max_steps", low=1))
        opts = {} if self.planner_options is None else self.planner_options
        if not isinstance(opts, Mapping):
            raise InvalidInputError("planner_options must map strategy names to keyword "
                                    f"arguments; got {type(opts).__name__}")
        for s, kw in opts.items():
            if s not in self.strategies:
                raise UnknownNameError("strategy", s, self.strategies)
            if not isinstance(kw, Mapping):
                raise InvalidInputError(f"planner_options[{s!r}] must be a mapping of "
                                        f"keyword arguments; got {type(kw).__name__}")
        put(self, "planner_options", {s: dict(kw) for s, kw in opts.items()})
        put(self, "faults", Faults.coerce(self.faults))
        unseen = () if self.unseen is None else self.unseen
        if isinstance(unseen, str):
            unseen = [c.strip() for c in unseen.split(",") if c.strip()]
        try:
            unseen = tuple(unseen)  # any iterable of names, as check_unseen takes
        except TypeError:
            unseen = None
        if unseen is None or not all(isinstance(c, str) for c in unseen):
            raise InvalidInputError(f"unseen must be category names; got {self.unseen!r}")
        put(self, "unseen", unseen)
        if not isinstance(self.oracle, bool):
            raise InvalidInputError(f"oracle must be True or False; got {self.oracle!r}")
        if self.probe_damage is not None:
            from beliefplan.tasks.registry import PROBE_DAMAGE

            if self.probe_damage not in PROBE_DAMAGE:
                raise UnknownNameError("probe_damage rule", self.probe_damage, PROBE_DAMAGE)

    # -- derived ------------------------------------------------------------------------
    @property
    def seed_list(self) -> list[int]:
        """The run seeds: ``seeds``, else ``[seed]`` (0 when neither is given)."""
        return list(self.seeds) if self.seeds is not None else [
            0 if self.seed is None else self.seed]

    def planner_settings(self) -> dict[str, dict]:
        """Each strategy's options over
        :data:`~beliefplan.planning.setup.DEFAULT_PLANNER_OPTIONS`."""
        from beliefplan.planning.setup import planner_options

        return {s: planner_options(s, self.planner_options.get(s)) for s in self.strategies}

    @property
    def asks_robot(self) -> bool:
        """Whether the run names a robot (by setting, level or its data set), so that given
        models must have been fitted on that robot's recordings."""
        from beliefplan.experiment.models import asked_robot

        return asked_robot(self.dataset, self.robot, self.sensor_noise, self.difficulty)

    def resolved(self) -> RunConfig:
        """The same run with the kitchen's conditions folded in: ``dataset`` carries the
        robot and the catalog, ``catalog`` is a :class:`~beliefplan.sim.food.catalogs.Catalog`
        (a file is read here, so a bad one fails before anything is made), ``robot`` names
        the robot only where one was asked for, and ``sensor_noise``, ``variability`` and
        ``difficulty`` are None.

        Raises
        ------
        UnknownNameError
            For an unknown robot or difficulty level.
        InvalidInputError
            For a multiplier out of range or a catalog that contradicts the data set's.
        """
        from beliefplan.experiment.models import with_conditions

        asked = self.asks_robot
        dataset, catalog = with_conditions(
            self.dataset, self.perception, catalog=self.catalog, robot=self.robot,
            sensor_noise=self.sensor_noise, variability=self.variability,
            difficulty=self.difficulty)
        return dataclasses.replace(
            self, dataset=dataset, catalog=catalog,
            robot=(dataset.robot or "panda") if asked else None, sensor_noise=None,
            variability=None, difficulty=None)

    # -- plain data ---------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The settings as plain JSON values; :meth:`from_dict` rebuilds them.

        A task or table given as an object is written as its content (``{"spec": ...}``,
        ``{"table": ...}``), a catalog as its content or path, a data set as its fields.

        Raises
        ------
        InvalidInputError
            For a setting that has no JSON form (e.g. an object among a planner's options),
            naming it.
        """
        from beliefplan.experiment.perceivers import _jsonable
        from beliefplan.rewards import RewardTable

        def plain(name, value, where):
            value = _plain_setting(value)
            return value if name in ("catalog", "robot") else _jsonable(value, where)

        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            # a spec's, table's, catalog's or robot's own plain form is kept in its order
            # (a table's subgoals, a spec's trials and a catalog's foods are ordered);
            # the rest is made plain with sorted keys
            if f.name == "task" and not isinstance(v, str | os.PathLike):
                out[f.name] = {"spec": spec_dict(v)}
            elif f.name == "rewards" and isinstance(v, RewardTable):
                out[f.name] = {"table": v.to_dict()}
            elif f.name == "dataset" and v is not None:
                out[f.name] = {g.name: plain(g.name, getattr(v, g.name), f"dataset.{g.name}")
                               for g in fields(v)}
            elif f.name == "faults":
                out[f.name] = v.to_dict()
            else:
                out[f.name] = plain(f.name, v, f.name)
        return out

    def digest(self) -> str:
        """The SHA-256 of :meth:`to_dict`'s canonical JSON: what a resumed run compares with
        the ``settings_sha256`` its ``config.json`` recorded.

        Raises
        ------
        InvalidInputError
            As :meth:`to_dict`.
        """
        return settings_digest(self.to_dict())

    @classmethod
    def from_dict(cls, data: Mapping, source: str = "<dict>") -> RunConfig:
        """The settings of :meth:`to_dict`.

        Parameters
        ----------
        data : mapping
        source : str
            Where ``data`` came from, for the errors.

        Raises
        ------
        UnknownNameError
            For a key that is not a setting.
        InvalidInputError
            For a bad value (naming ``source`` and the setting).
        """
        from beliefplan.data.dataset import DatasetConfig
        from beliefplan.rewards import RewardTable
        from beliefplan.sim.food.catalogs import Catalog
        from beliefplan.tasks import TaskSpec

        if not isinstance(data, Mapping):
            raise InvalidInputError(f"{source}: run settings must be an object; got "
                                    f"{type(data).__name__}")
        known = tuple(f.name for f in fields(cls))
        for key in data:
            if key not in known:
                raise UnknownNameError(f"run setting ({source})", key, known)
        kw = dict(data)
        catalog = kw["catalog"] = _setting_back("catalog", kw.get("catalog"), source)
        if isinstance(kw.get("task"), Mapping):
            # a spec naming a user's foods is read against the run's catalog
            kw["task"] = TaskSpec.from_dict(
                kw["task"]["spec"], source=f"{source} task",
                catalog=None if catalog is None else Catalog.coerce(catalog))
        if isinstance(kw.get("rewards"), Mapping):
            kw["rewards"] = RewardTable.from_dict(kw["rewards"]["table"],
                                                  source=f"{source} rewards")
        if isinstance(kw.get("dataset"), Mapping):
            ds = {k: _setting_back(k, v, f"{source} dataset")
                  for k, v in kw["dataset"].items()}
            try:
                kw["dataset"] = DatasetConfig(**ds)
            except TypeError as exc:
                raise InvalidInputError(f"{source} dataset: {exc}") from None
        kw["robot"] = _setting_back("robot", kw.get("robot"), source)
        for key in ("strategies", "seeds", "unseen"):
            if isinstance(kw.get(key), list):
                kw[key] = tuple(kw[key])
        return cls(**kw)
