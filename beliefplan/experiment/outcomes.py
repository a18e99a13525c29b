"""The kitchen's outcome matrix, and reward tables learned from it.

:func:`collect_outcomes` executes every task action on fresh copies of the data set's
training instances (a few per category, in parallel, cached next to the data set), so the
kitchen's own verdicts are in the open: :meth:`Outcomes.matrix` gives, per category and task
action, the success rate over instances and the commonest physical reason of failure.
:func:`learn_rewards` fits an outcome model of each task action over property space on
those executions (:func:`beliefplan.rewards.learned.learn_table`) and returns a reward table
that needs no expert: built only from training categories, never from a held-out or unseen
one. :func:`collect_probe_damage` performs every information action on fresh copies of the
same instances and records which subgoals the probe left already reached (an object in
pieces is cut and split): under the task rule ``probe_damage="spoils"`` those probes spoil the
trial, and :meth:`ProbeDamage.probabilities` is what the damage-aware planners
(``greedy-safe``, ``mc-safe``) weigh a probe's information against.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import re
import warnings
from collections import Counter
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from beliefplan import __version__
from beliefplan.errors import CacheError, InvalidInputError
from beliefplan.validation import check_scalar

__all__ = ["DEFAULT_PER_CATEGORY", "Outcomes", "ProbeDamage", "collect_outcomes",
           "collect_probe_damage", "learn_rewards"]

#: Training instances per category whose task-action outcomes are collected by default.
DEFAULT_PER_CATEGORY = 8
FORMAT = 1


@dataclass(frozen=True)
class Outcomes:
    """Every task action executed on fresh copies of training instances.

    Attributes
    ----------
    instance_ids : numpy.ndarray of int, shape (n,)
        The data set's instance ids.
    categories : numpy.ndarray of str, shape (n,)
    properties : numpy.ndarray, shape (n, 6)
        Each instance's true properties.
    actions : tuple of str, length A
        The kitchen's task actions.
    subgoals : tuple of str, length A
        The subgoal each action serves.
    success : numpy.ndarray of bool, shape (n, A)
    reasons : tuple of tuple of str
        The kitchen's reason per instance and action, shape (n, A).
    """

    instance_ids: np.ndarray
    categories: np.ndarray
    properties: np.ndarray
    actions: tuple
    subgoals: tuple
    success: np.ndarray
    reasons: tuple

    def without(self, categories) -> Outcomes:
        """The executions on instances of other categories than ``categories``."""
        keep = ~np.isin(self.categories, list(categories))
        idx = np.flatnonzero(keep)
        return Outcomes(self.instance_ids[idx], self.categories[idx], self.properties[idx],
                        self.actions, self.subgoals, self.success[idx],
                        tuple(self.reasons[i] for i in idx))

    def matrix(self) -> dict:
        """Per category and task action: success rate, count and commonest failure.

        Returns
        -------
        dict
            ``{category: {action: {"n", "success_rate", "commonest_failure",
            "failure_share"}}}``; ``commonest_failure`` is the kitchen's reason with its
            figures masked (``#``), None when the action never failed there, and
            ``failure_share`` the share of the failures it accounts for.
        """
        out = {}
        for c in dict.fromkeys(self.categories.tolist()):
            rows = np.flatnonzero(self.categories == c)
            out[c] = {}
            for j, a in enumerate(self.actions):
                ok = self.success[rows, j]
                fails = Counter(_mask(self.reasons[i][j]) for i in rows if not self.success[i, j])
                top = fails.most_common(1)
                out[c][a] = {"n": int(len(rows)), "success_rate": float(ok.mean()),
                             "commonest_failure": top[0][0] if top else None,
                             "failure_share": (top[0][1] / sum(fails.values())) if top else 0.0}
        return out

    def format_matrix(self) -> str:
        """The matrix as a text table (percent), then each cell's commonest failure."""
        m = self.matrix()
        cats = list(m)
        w = max(len(c) for c in cats)
        head = f"{'category':<{w}}  " + "  ".join(f"{a:>17}" for a in self.actions)
        lines = ["success rate of each task action over training instances (fresh copies)",
                 head]
        for c in cats:
            lines.append(f"{c:<{w}}  " + "  ".join(
                f"{100 * m[c][a]['success_rate']:>16.0f}%" for a in self.actions))
        lines.append("")
        lines.append("commonest failure per category and action (share of its failures):")
        for c in cats:
            for a in self.actions:
                cell = m[c][a]
                if cell["commonest_failure"] is not None:
                    lines.append(f"  {c} / {a} ({100 * cell['success_rate']:.0f} % ok): "
                                 f"{cell['commonest_failure']} "
                                 f"({100 * cell['failure_share']:.0f} %)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"format": FORMAT, "instance_ids": self.instance_ids.tolist(),
                "categories": self.categories.tolist(),
                "properties": self.properties.tolist(), "actions": list(self.actions),
                "subgoals": list(self.subgoals), "success": self.success.tolist(),
                "reasons": [list(r) for r in self.reasons]}

    @classmethod
    def from_dict(cls, data: dict) -> Outcomes:
        return cls(np.array(data["instance_ids"], dtype=int), np.array(data["categories"]),
                   np.array(data["properties"], dtype=float), tuple(data["actions"]),
                   tuple(data["subgoals"]), np.array(data["success"], dtype=bool),
                   tuple(tuple(r) for r in data["reasons"]))


def _mask(reason: str) -> str:
    """A reason without its figures, so that failures of one kind count together."""
    return re.sub(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?", "#", reason)


# ------------------------------------------------------------------------------ collect
_KITCHEN = None


def _init(seed: int, catalog=None, robot=None) -> None:
    global _KITCHEN
    from beliefplan.sim import Kitchen

    _KITCHEN = Kitchen(seed=seed, catalog=catalog, robot=robot)


def _execute_all(job) -> tuple:
    """Every task action on its own fresh copy of one instance."""
    instance_id, category, seed, actions = job
    props, ok, why = None, [], []
    for a in actions:
        obj = _KITCHEN.sample_object(category, rng=np.random.default_rng(seed))
        obj.instance_id = instance_id
        props = obj.properties.copy()
        out = _KITCHEN.execute(obj, a)
        ok.append(bool(out.success))
        why.append(str(out.reason))
    return instance_id, category, props, ok, why


def _key(cfg, per_category: int) -> str:
    # the data set's key covers the simulator but not the task actions' module
    digest = hashlib.sha256()
    root = resources.files("beliefplan.sim")
    for name in ("manipulation.py", "kitchen.py", "material.py"):
        digest.update(root.joinpath(name).read_bytes())
    blob = json.dumps({"dataset": cfg.key(), "per_category": per_category,
                       "version": __version__, "format": FORMAT,
                       "code": digest.hexdigest()}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def collect_outcomes(dataset=None, *, per_category: int = DEFAULT_PER_CATEGORY,
                     workers: int | None = None, cache_dir: str | os.PathLike | None = None,
                     progress: bool = True, catalog=None) -> Outcomes:
    """Execute every task action on fresh copies of training instances (cached).

    Parameters
    ----------
    dataset : DatasetConfig, optional
        Whose training instances are used (default: the paper-sized data set); the kitchen
        has its seed, as in the trials.
    per_category : int
        Training instances per category (>= 1; the first ones by instance id; fewer when a
        category has fewer).
    workers : int, optional
        Processes (default: all cores); the result does not depend on it.
    cache_dir : path, optional
        Default: :func:`beliefplan.data.dataset.default_cache_dir`.
    progress : bool
    catalog : Catalog or path, optional
        The food catalog, when ``dataset`` names none
        (:func:`~beliefplan.experiment.models.with_catalog`); its content enters the key.

    Returns
    -------
    Outcomes
        Over every training category of the data set (no unseen one).
    """
    from beliefplan.sim.manipulation import TASK_ACTIONS

    cfg, path = _cache_entry(dataset, per_category, catalog, cache_dir, "outcomes")
    cached = _cached(path, Outcomes, "outcomes")
    if cached is not None:
        return cached
    actions = tuple(TASK_ACTIONS)
    jobs = [(*inst, actions) for inst in _training_instances(cfg, per_category)]
    rows = _map_instances(_execute_all, jobs, cfg, workers, progress, "task actions")
    ids, cats, props, ok, why = zip(*rows, strict=True)
    out = Outcomes(np.array(ids, dtype=int), np.array(cats), np.array(props, dtype=float),
                   actions, tuple(TASK_ACTIONS[a].subgoal for a in actions),
                   np.array(ok, dtype=bool), tuple(tuple(w) for w in why))
    _write_cache(path, out.to_dict(), "outcomes")
    return out


def _cache_entry(dataset, per_category, catalog, cache_dir, prefix: str) -> tuple:
    """The resolved data set of a collection and its cache file; a typed error for a bad
    ``per_category``."""
    from beliefplan.data.dataset import DatasetConfig, cache_dir_of
    from beliefplan.experiment.models import with_catalog

    check_scalar(per_category, "per_category", low=1)
    cfg = with_catalog(dataset or DatasetConfig(), catalog).resolved()
    return cfg, cache_dir_of(cache_dir) / f"{prefix}-{_key(cfg, per_category)}.json"


def _cached(path: Path, cls, what: str):
    """A collection read back from its cache file; None where there is none or it cannot
    be read (then with a warning: it is collected again)."""
    if not path.exists():
        return None
    try:
        return _load(path, cls, what)
    except CacheError as exc:
        warnings.warn(f"{exc}; collecting again", stacklevel=3)
        return None


def _training_instances(cfg, per_category: int) -> list[tuple]:
    """``(instance id, category, seed)`` of the first ``per_category`` training instances
    of each category, by instance id."""
    from beliefplan.data.dataset import instances

    taken: Counter = Counter()
    out = []
    for inst in instances(cfg):
        if inst.train and taken[inst.category] < per_category:
            taken[inst.category] += 1
            out.append((inst.instance_id, inst.category, inst.seed))
    return out


def _map_instances(fn, jobs: list, cfg, workers, progress: bool, desc: str) -> list:
    """``fn`` over ``jobs`` in kitchens of ``cfg``'s seed, catalog and robot (in parallel
    with ``workers`` > 1), the rows in job order whatever the workers."""
    n_workers = max(1, min((os.cpu_count() or 1) if workers is None else int(workers),
                           len(jobs)))
    bar = tqdm(total=len(jobs), desc=desc, unit="instance", disable=not progress)
    rows = []
    if n_workers == 1:
        global _KITCHEN
        _init(cfg.seed, cfg.catalog, cfg.robot)
        try:
            for job in jobs:
                rows.append(fn(job))
                bar.update()
        finally:
            _KITCHEN.close()
            _KITCHEN = None
    else:
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        with mp.get_context(method).Pool(n_workers, initializer=_init,
                                         initargs=(cfg.seed, cfg.catalog, cfg.robot)) as pool:
            for row in pool.imap(fn, jobs):  # in job order: deterministic
                rows.append(row)
                bar.update()
    bar.close()
    return rows


def _write_cache(path: Path, data: dict, what: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(data), encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        warnings.warn(f"could not cache the {what} at {path}: {exc}", stacklevel=3)


@dataclass(frozen=True)
class ProbeDamage:
    """Every information action performed on fresh copies of training instances.

    Attributes
    ----------
    instance_ids : numpy.ndarray of int, shape (n,)
    categories : numpy.ndarray of str, shape (n,)
    properties : numpy.ndarray, shape (n, d)
        Each instance's true properties.
    actions : tuple of str, length A
        The kitchen's information actions, at their default parameters.
    subgoals : tuple of str, length S
        The kitchen's subgoals.
    reached : numpy.ndarray of bool, shape (n, A, S)
        Whether the probe left the object with the subgoal already reached (the kitchen's
        reason :data:`~beliefplan.sim.manipulation.BY_PROBE_REASON`: a cut or split of an
        object in pieces), i.e. spoiled it under the task rule ``probe_damage="spoils"``.
    """

    instance_ids: np.ndarray
    categories: np.ndarray
    properties: np.ndarray
    actions: tuple
    subgoals: tuple
    reached: np.ndarray

    def rates(self) -> dict:
        """Per subgoal, information action and category: the share of probes that
        reached (spoiled) it, ``{subgoal: {action: {category: rate}}}``."""
        cats = tuple(dict.fromkeys(self.categories.tolist()))
        return {s: {a: {c: float(self.reached[self.categories == c, j, k].mean())
                        for c in cats}
                    for j, a in enumerate(self.actions)}
                for k, s in enumerate(self.subgoals)}

    def probabilities(self, prototypes, categories, *, properties=None, actions=None,
                      subgoals=None, random_state: int = 0) -> dict:
        """Probability that each probe spoils each subgoal, at a reward table's columns.

        One outcome model per information action and subgoal over property space (the
        learned tables' Gaussian-process classifier,
        :func:`~beliefplan.rewards.learned.outcome_probabilities`, on the instances' true
        properties), evaluated at the columns' prototypes. A subgoal that no probe ever
        reached gets no entry: no probe can spoil it (in the kitchen, flip and move).

        Parameters
        ----------
        prototypes : array_like, shape (K, d)
            Where the table's columns sit.
        categories : sequence of str, length K
            The columns' names.
        properties : PropertySpace, optional
            The space of ``prototypes`` and of the instances (default: the six on [0, 1]).
        actions, subgoals : sequence of str, optional
            Only these information actions and subgoals (e.g. those a reward table keeps;
            default: all that were probed).
        random_state : int

        Returns
        -------
        dict
            ``{subgoal: {action: {category: p}}}``, the ``probe_damage`` argument of the
            damage-aware planners.
        """
        from beliefplan.properties import as_space
        from beliefplan.rewards.learned import outcome_probabilities

        space = as_space(properties)
        x, at = space.normalize(self.properties), space.normalize(np.asarray(prototypes, float))
        fitted: dict = {}  # columns that agree (cut and split both read "in pieces") fit once
        out = {}
        for k, s in enumerate(self.subgoals):
            if not self.reached[:, :, k].any() or (subgoals is not None and s not in subgoals):
                continue
            out[s] = {}
            for j, a in enumerate(self.actions):
                if actions is not None and a not in actions:
                    continue
                col = self.reached[:, j, k]
                key = col.tobytes()
                if key not in fitted:
                    fitted[key] = outcome_probabilities(x, col, at, random_state=random_state)
                out[s][a] = {c: float(p) for c, p in zip(categories, fitted[key], strict=True)}
        return out

    def without(self, categories) -> ProbeDamage:
        """The probes of instances of other categories than ``categories``."""
        idx = np.flatnonzero(~np.isin(self.categories, list(categories)))
        return ProbeDamage(self.instance_ids[idx], self.categories[idx], self.properties[idx],
                           self.actions, self.subgoals, self.reached[idx])

    def to_dict(self) -> dict:
        return {"format": FORMAT, "instance_ids": self.instance_ids.tolist(),
                "categories": self.categories.tolist(),
                "properties": self.properties.tolist(), "actions": list(self.actions),
                "subgoals": list(self.subgoals), "reached": self.reached.tolist()}

    @classmethod
    def from_dict(cls, data: dict) -> ProbeDamage:
        reached = np.array(data["reached"], dtype=bool).reshape(
            len(data["instance_ids"]), len(data["actions"]), len(data["subgoals"]))
        return cls(np.array(data["instance_ids"], dtype=int), np.array(data["categories"]),
                   np.array(data["properties"], dtype=float), tuple(data["actions"]),
                   tuple(data["subgoals"]), reached)


def _probe_all(job) -> tuple:
    """Every info action on its own fresh copy of one instance; then, where the probe left
    the object in pieces, which subgoals one of their task actions finds already reached."""
    from beliefplan.sim.manipulation import BY_PROBE_REASON

    instance_id, category, seed, actions, checks = job
    props, reached = None, []
    for a in actions:
        obj = _KITCHEN.sample_object(category, rng=np.random.default_rng(seed))
        obj.instance_id = instance_id
        props = obj.properties.copy()
        _KITCHEN.probe(obj, a, rng=np.random.default_rng(seed))
        # an object in one piece reaches no subgoal (and a flip or move needs no run)
        reached.append([obj.state.pieces > 1
                        and _KITCHEN.execute(obj, task).reason == BY_PROBE_REASON
                        for task in checks])
    return instance_id, category, props, reached


def collect_probe_damage(dataset=None, *, per_category: int = DEFAULT_PER_CATEGORY,
                         workers: int | None = None,
                         cache_dir: str | os.PathLike | None = None,
                         progress: bool = True, catalog=None) -> ProbeDamage:
    """Perform every information action on fresh copies of training instances (cached).

    The instances are :func:`collect_outcomes`' (the first ``per_category`` training
    instances of each category); each probe runs at the action's default parameters, as
    the trials' do, on a copy no earlier probe touched.

    Parameters
    ----------
    dataset, per_category, workers, cache_dir, progress, catalog
        As :func:`collect_outcomes`.

    Returns
    -------
    ProbeDamage
    """
    from beliefplan.sim.actions import INFO_ACTIONS
    from beliefplan.sim.manipulation import TASK_ACTIONS

    cfg, path = _cache_entry(dataset, per_category, catalog, cache_dir, "probe-damage")
    cached = _cached(path, ProbeDamage, "probe damage")
    if cached is not None:
        return cached
    # one task action per subgoal tells whether a probe reached it (the first in the kitchen)
    checks = {}
    for a, spec in TASK_ACTIONS.items():
        checks.setdefault(spec.subgoal, a)
    actions, subgoals = tuple(INFO_ACTIONS), tuple(checks)
    jobs = [(*inst, actions, tuple(checks.values()))
            for inst in _training_instances(cfg, per_category)]
    rows = _map_instances(_probe_all, jobs, cfg, workers, progress, "probe damage")
    ids, cats, props, reached = zip(*rows, strict=True)
    out = ProbeDamage(np.array(ids, dtype=int), np.array(cats), np.array(props, dtype=float),
                      actions, subgoals, np.array(reached, dtype=bool))
    _write_cache(path, out.to_dict(), "probe damage")
    return out


def _load(path: Path, cls=Outcomes, what: str = "outcomes"):
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if data.get("format") != FORMAT:
            raise ValueError("another format")
        return cls.from_dict(data)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise CacheError(f"cached {what} {path} cannot be read ({exc})") from exc


# -------------------------------------------------------------------------------- learn
def learn_rewards(*, unseen=None, dataset=None, per_category: int = DEFAULT_PER_CATEGORY,
                  out: str | os.PathLike | None = None, name: str = "learned",
                  workers: int | None = None, cache_dir: str | os.PathLike | None = None,
                  progress: bool = True, catalog=None, instance: bool = False,
                  extent: bool = False):
    """A reward table learned from the kitchen's outcomes on training instances.

    Parameters
    ----------
    unseen : str or sequence of str, optional
        Training categories to hold out (:func:`beliefplan.experiment.models.check_unseen`): their
        executions are not used and they get no column, as the catalog's unseen ones.
    dataset, per_category, workers, cache_dir, progress
        As :func:`collect_outcomes`.
    out : path, optional
        Also write the table there (JSON that ``--rewards`` accepts).
    name : str
        The table's name.
    catalog : Catalog or path, optional
        A user's food catalog (:class:`~beliefplan.sim.food.catalogs.Catalog` or its file):
        its training categories are executed too and get columns at their labels.
    instance : bool
        Keep the outcome models in the table (``learn_table(instance=True)``), so that the
        planners read each task action's success probability at the belief's samples: an
        instance's own properties, where the perceiver learned them
        (``perception={"labels": "instance"}``).
    extent : bool
        With ``instance``: the outcome models also read what the camera measured of each
        object before any probe (:func:`beliefplan.sim.vision.look`: widths and height,
        which no property holds and which decide whether a grasp fits). The runner then
        measures each trial's object and hands the planners
        :meth:`RewardTable.seeing(extent) <beliefplan.rewards.RewardTable.seeing>`.

    Returns
    -------
    RewardTable
        Prototypes: the remaining training categories' catalog labels; task rewards from
        each action's outcome model (:func:`beliefplan.rewards.learned.learn_table`).
    """
    from beliefplan.data.dataset import DatasetConfig
    from beliefplan.experiment.models import check_unseen, with_catalog
    from beliefplan.rewards.learned import learn_table
    from beliefplan.sim.actions import INFO_ACTIONS
    from beliefplan.sim.food.catalogs import Catalog

    dataset = with_catalog(dataset or DatasetConfig(), catalog)
    catalog = Catalog.coerce(dataset.catalog)
    held = check_unseen(unseen, catalog)
    if out is not None:
        target = Path(out)
        if target.is_dir() or not target.parent.is_dir():
            raise InvalidInputError(f"out {target}: need a file path in an existing directory")
    if extent and not instance:
        raise InvalidInputError("extent=True needs instance=True: the extent is read by the "
                                "outcome models an instance table keeps")
    outcomes = collect_outcomes(dataset, per_category=per_category, workers=workers,
                                cache_dir=cache_dir, progress=progress).without(held)
    cats = tuple(dict.fromkeys(outcomes.categories.tolist()))
    seen = training_extents(dataset, outcomes, per_category) if extent else None
    table = learn_table(outcomes.properties, outcomes.success, outcomes.actions,
                        outcomes.subgoals, INFO_ACTIONS,
                        catalog.label_matrix(cats), cats, name=name,
                        learned_from=cats, instance=instance, extent=seen,
                        notes=(f"Learned from the kitchen's outcomes: every task action "
                               f"executed on {per_category} training instances per category "
                               f"({len(outcomes.categories)} in all)"
                               + (f", holding out {', '.join(held)}" if held else "")
                               + (f", with the categories of catalog {catalog.name!r} "
                                  f"({', '.join(catalog.added + catalog.changed)})"
                                  if not catalog.is_builtin else "")
                               + ("; task rewards read at each belief sample from the "
                                  "outcome models" if instance else "")
                               + (", which also read the object's measured extent"
                                  if extent else "")
                               + "; no expert judgement."))
    if out is not None:
        table.save(out)
    return table


#: The stream id, under an instance's seed, of the camera's look at a training instance.
EXTENT_STREAM = 7


def training_extents(dataset, outcomes: Outcomes, per_category: int) -> np.ndarray:
    """What the camera measured of each instance behind ``outcomes``.

    Each instance is drawn again from its seed (as :func:`collect_outcomes` executed it)
    and looked at once, with a noise stream of its own (:data:`EXTENT_STREAM` under its
    seed), so the result does not depend on the order or the workers.

    Parameters
    ----------
    dataset : DatasetConfig
        As given to :func:`collect_outcomes`.
    outcomes : Outcomes
        Of that data set (some categories may be held out).
    per_category : int
        As given to :func:`collect_outcomes`.

    Returns
    -------
    numpy.ndarray, shape (n, 3)
        In the rows' order (:func:`beliefplan.sim.vision.look`, m).
    """
    from beliefplan.sim.food.catalogs import Catalog
    from beliefplan.sim.robots import Robot
    from beliefplan.sim.vision import look

    cfg = dataset.resolved()
    catalog, noise = Catalog.coerce(cfg.catalog), Robot.coerce(cfg.robot).sensor_noise
    seeds = {iid: (cat, seed) for iid, cat, seed in _training_instances(cfg, per_category)}
    rows = []
    for iid in outcomes.instance_ids.tolist():
        cat, seed = seeds[iid]
        obj = catalog.sample_object(cat, np.random.default_rng(seed), iid)
        rows.append(look(obj, np.random.default_rng(np.random.SeedSequence(
            [seed, EXTENT_STREAM])), noise))
    return np.array(rows)
