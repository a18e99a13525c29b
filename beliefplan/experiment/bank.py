"""The probe bank: every probe an episode can meet, simulated once, for learners to replay.

A learning agent needs 10^5-10^6 environment steps; the PyBullet kitchen gives a few probes
per second. The bank simulates, for each object instance of a split, every sequence of
info actions (at their default parameters) that can still be followed by a task action
within ``steps`` actions, senses each ``repeats`` times with independent sensor noise,
perceives every recording with the models' perceiver, and executes every task action on
the object as each sequence left it. :class:`beliefplan.envs.FoodProbeEnv` with
``mode="bank"`` then serves an episode from these arrays without the simulator.

Why sequences and not single probes: a probe changes the object (holes, set, a split
opening) and the next probe reads the changed object. Measured on 12 held-out instances of
the default data set: a second probe's estimate moves by more than 6 of its standard
deviations from the fresh object's in 10 % of the pairs, and one probe changes a task
action's outcome in 2.7 % of the cases. The physics of a sequence is deterministic (the
noise is the sensors'), so the bank follows every sequence once and senses it ``repeats``
times (:meth:`Kitchen.probe_repeats <beliefplan.sim.Kitchen.probe_repeats>`).

Splits: ``"test"`` holds the data set's held-out instances (the food task's objects, which
the planners are evaluated on); ``"train"`` holds ``instances`` new instances of the same
categories, drawn from the bank's seed, so a learner never trains on an evaluation object
and the perceiver never saw any of them.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
import warnings
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from beliefplan.errors import CacheError, InvalidInputError, UnknownNameError
from beliefplan.validation import check_scalar

__all__ = ["BANK_VERSION", "DEFAULT_INPUTS", "DEFAULT_INSTANCES", "DEFAULT_REPEATS",
           "DEFAULT_STEPS", "FEATURE_ARM", "SPLITS", "ProbeBank", "bank_key", "bank_sequences",
           "build_bank", "check_bank", "check_counts", "default_channels", "load_or_build_bank",
           "noise_streams"]

#: Bumped when what the bank holds or how it is simulated changes (enters the cache key).
BANK_VERSION = 1
#: Training instances of the default bank (9 per training category of the built-in
#: catalog; a default bank builds in about 25 minutes on 2 cores).
DEFAULT_INSTANCES = 99
#: Sensor-noise draws of every banked probe.
DEFAULT_REPEATS = 4
#: Actions per episode the bank serves (the food task's 3).
DEFAULT_STEPS = 3
#: The bank's splits, by instance.
SPLITS = ("train", "test")
#: Stream ids under the bank's seed: the training instances and the sensor noise.
_TRAIN_STREAM, _NOISE_STREAM = 1, 2
#: The arm whose channels give the banked features (every info action records it) and its
#: Table I inputs (effort deviation, wrist force and torque: 7 channels, 63 features).
FEATURE_ARM = "right"
DEFAULT_INPUTS = ("E3", "D1", "D2")


def default_channels(inputs=DEFAULT_INPUTS) -> tuple[str, ...]:
    """The feature channels of Table I inputs on :data:`FEATURE_ARM`."""
    from beliefplan.recording import INPUTS

    return tuple(f"{FEATURE_ARM}.{code}.{comp}" for code in inputs for comp in INPUTS[code])


def bank_sequences(n_actions: int, depth: int) -> tuple[tuple[int, ...], ...]:
    """Every sequence of 1 to ``depth`` info-action indices, shortest first, in order."""
    return tuple(seq for n in range(1, depth + 1)
                 for seq in product(range(n_actions), repeat=n))


@dataclass(frozen=True, eq=False)
class ProbeBank:
    """Banked probes and outcomes of object instances (see the module docstring).

    Attributes
    ----------
    meta : dict
        What the bank was built for: ``key``, ``models_key``, ``catalog_key``, ``robot``,
        ``kitchen_seed``, ``seed``, ``instances``, ``repeats``, ``steps``, ``info_actions``,
        ``task_actions``, ``channels``, ``version``.
    split : numpy.ndarray, shape (n,), str
        ``"train"`` or ``"test"`` per instance.
    categories : numpy.ndarray, shape (n,), str
    instance_ids : numpy.ndarray, shape (n,), int
    object_seeds : numpy.ndarray, shape (n,), int
        ``kitchen.sample_object(category, rng=numpy.random.default_rng(seed))`` rebuilds it.
    properties : numpy.ndarray, shape (n, 6)
        Each instance's true properties.
    obs_mean : numpy.ndarray, shape (n, m, R, d)
        The perceiver's estimate of banked probe ``j`` (the last action of
        ``sequences[j]``) of each instance, per noise repeat.
    obs_cov : numpy.ndarray, shape (n, m, R, d, d)
    obs_distance : numpy.ndarray, shape (n, m, R)
        The observation's ``meta["feature_distance"]`` (NaN where the perceiver gives none).
    features : numpy.ndarray, shape (n, m, R, F)
        The recording's spectral features of ``meta["channels"]`` (9 per channel).
    success : numpy.ndarray, shape (n, m + 1, T), bool
        Each task action's outcome on the object as state ``s`` left it (state 0: fresh;
        state ``j + 1``: after ``sequences[j]``).
    reason : numpy.ndarray, shape (n, m + 1, T), int
        Index into ``reasons`` of the kitchen's deciding reason.
    reasons : tuple of str
    """

    meta: dict
    split: np.ndarray
    categories: np.ndarray
    instance_ids: np.ndarray
    object_seeds: np.ndarray
    properties: np.ndarray
    obs_mean: np.ndarray
    obs_cov: np.ndarray
    obs_distance: np.ndarray
    features: np.ndarray
    success: np.ndarray
    reason: np.ndarray
    reasons: tuple
    _index: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "_index", {s: j for j, s in enumerate(self.sequences)})

    @property
    def sequences(self) -> tuple[tuple[int, ...], ...]:
        """The banked probe sequences (indices into ``meta["info_actions"]``)."""
        return bank_sequences(len(self.meta["info_actions"]), self.depth)

    @property
    def depth(self) -> int:
        """Probes banked per episode: ``steps - 1`` (a probe at the last step is followed
        by no action, so it is not banked)."""
        return int(self.meta["steps"]) - 1

    @property
    def repeats(self) -> int:
        return int(self.meta["repeats"])

    def indices(self, split: str) -> np.ndarray:
        """Positions of a split's instances, shape (n_split,)."""
        if split not in SPLITS:
            raise UnknownNameError("bank split", split, SPLITS)
        return np.flatnonzero(self.split == split)

    def node(self, sequence) -> int:
        """Position of a probe sequence in the bank's second axis.

        Raises
        ------
        InvalidInputError
            For a sequence longer than :attr:`depth` (says how many the bank holds).
        """
        seq = tuple(int(a) for a in sequence)
        if seq not in self._index:
            raise InvalidInputError(
                f"the bank holds probe sequences of 1 to {self.depth} of its "
                f"{len(self.meta['info_actions'])} info actions (built for {self.meta['steps']}"
                f" steps); got {seq!r}")
        return self._index[seq]

    def check_request(self, instance: int, repeat: int) -> None:
        """Refuse an instance position or a repeat the bank does not hold, saying how many
        it holds."""
        n = len(self.split)
        if not 0 <= int(instance) < n:
            raise InvalidInputError(f"the bank holds {n} instances; got instance {instance}")
        if not 0 <= int(repeat) < self.repeats:
            raise InvalidInputError(f"the bank holds {self.repeats} noise repeats of each "
                                    f"probe; got repeat {repeat}")

    def noise_streams(self, split: str, position: int, sequence) -> list:
        """The sensor-noise generators of one banked probe, one per repeat.

        ``position`` is the instance's place among its split's (as in :meth:`indices`);
        with :meth:`Kitchen.probe <beliefplan.sim.Kitchen.probe>` on the object after
        ``sequence[:-1]``, each gives the banked recording of that repeat.
        """
        return noise_streams(int(self.meta["seed"]), split, position, sequence, self.repeats)

    # -- storage ------------------------------------------------------------------------
    _ARRAYS = ("split", "categories", "instance_ids", "object_seeds", "properties",
               "obs_mean", "obs_cov", "obs_distance", "features", "success", "reason")

    @property
    def nbytes(self) -> int:
        """Bytes of the bank's arrays (about its size on disk)."""
        return sum(getattr(self, k).nbytes for k in self._ARRAYS)

    def save(self, path: str | os.PathLike) -> Path:
        """Write ``<path>.npz`` (the arrays) and ``<path>.json`` (meta and reasons)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez(tmp, **{k: getattr(self, k) for k in self._ARRAYS})
        os.replace(tmp, path.with_suffix(".npz"))
        head = path.with_name(path.name + ".tmp.json")
        head.write_text(json.dumps({"meta": self.meta, "reasons": list(self.reasons)}),
                        encoding="utf-8")
        os.replace(head, path.with_suffix(".json"))
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> ProbeBank:
        """Read a bank written by :meth:`save`.

        Raises
        ------
        CacheError
            For a missing or damaged file (names it).
        """
        path = Path(path)
        head, arrays = path.with_suffix(".json"), path.with_suffix(".npz")
        try:
            info = json.loads(head.read_text(encoding="utf-8"))
            with np.load(arrays, allow_pickle=False) as data:
                got = {k: data[k] for k in cls._ARRAYS}
            meta, reasons = info["meta"], tuple(info["reasons"])
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise CacheError(f"probe bank {path} is unreadable ({exc})") from None
        if meta.get("version") != BANK_VERSION:
            raise CacheError(f"probe bank {path} has version {meta.get('version')!r}; this "
                             f"beliefplan writes version {BANK_VERSION}")
        return cls(meta, **got, reasons=reasons)


def noise_streams(seed: int, split: str, position: int, sequence, repeats: int) -> list:
    """Generators of one banked probe's sensor noise (see :meth:`ProbeBank.noise_streams`)."""
    # action indices shifted by one: a trailing zero would not change a SeedSequence
    entropy = [seed, _NOISE_STREAM, SPLITS.index(split), position, len(sequence),
               *(int(a) + 1 for a in sequence)]
    return [np.random.default_rng(s) for s in np.random.SeedSequence(entropy).spawn(repeats)]


def _train_instances(seed: int, n: int, categories) -> list[tuple]:
    """``(category, object seed, instance id)`` of the training split's instances."""
    out = []
    for j in range(n):
        s = int(np.random.SeedSequence([seed, _TRAIN_STREAM, j]).generate_state(1)[0])
        out.append((categories[j % len(categories)], s, 1_000_000 + j))
    return out


_CTX = None  # this process's kitchen and perceiver while a bank is built


def _init(kitchen_seed, catalog, robot, perceiver) -> None:
    global _CTX
    from beliefplan.sim import Kitchen

    _CTX = (Kitchen(seed=kitchen_seed, catalog=catalog, robot=robot), perceiver)


def _close() -> None:
    global _CTX
    if _CTX is not None:
        _CTX[0].close()
    _CTX = None


def _worker_init(*args) -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's
    _init(*args)


def _bank_instance(job) -> tuple:
    """Every banked sequence and outcome of one instance (run in a worker)."""
    from beliefplan.perception.features import recording_features

    row, split, position, category, object_seed, instance_id, meta = job
    kitchen, perceiver = _CTX
    acts, tasks, channels = meta["info_actions"], meta["task_actions"], meta["channels"]
    repeats, depth = int(meta["repeats"]), int(meta["steps"]) - 1
    fresh = kitchen.sample_object(category, rng=np.random.default_rng(object_seed))
    fresh.instance_id = instance_id
    states = {(): fresh}
    means, covs, dists, feats = [], [], [], []
    with warnings.catch_warnings():
        # a probe far from the training data is banked as it comes (the env folds it in)
        warnings.simplefilter("ignore")
        for seq in bank_sequences(len(acts), depth):
            obj = copy.deepcopy(states[seq[:-1]])
            recs = kitchen.probe_repeats(obj, acts[seq[-1]], noise_streams(
                int(meta["seed"]), split, position, seq, repeats))
            states[seq] = obj
            obs = [perceiver.observe(r) for r in recs]
            means.append([o.mean for o in obs])
            covs.append([o.cov for o in obs])
            dists.append([float((o.meta or {}).get("feature_distance", np.nan)) for o in obs])
            feats.append([recording_features(r, channels).reshape(-1) for r in recs])
    outcomes = [[kitchen.execute(copy.deepcopy(obj), t) for t in tasks]
                for obj in states.values()]
    return (row, fresh.properties.copy(), np.array(means), np.array(covs), np.array(dists),
            np.array(feats), [[bool(o.success) for o in s] for s in outcomes],
            [[str(o.reason) for o in s] for s in outcomes])


def bank_key(meta: dict) -> str:
    """The cache key of a bank's settings (everything in ``meta`` but the key)."""
    body = json.dumps({k: v for k, v in meta.items() if k != "key"}, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()[:16]


def _meta(models, instances, repeats, steps, seed, table, channels, catalog) -> dict:
    from beliefplan.sim.food.catalogs import Catalog
    from beliefplan.sim.robots import Robot

    perceiver = models.perceiver
    if getattr(perceiver, "sequential", False):
        raise InvalidInputError(
            f"a probe bank holds each probe's observation on its own; the "
            f"{type(perceiver).__name__} perceives a probe in the light of the earlier ones "
            "(sequential): use the environment's mode='live'")
    acts = tuple(a for a in table.info_actions if a in perceiver.actions_)
    meta = {"version": BANK_VERSION, "models_key": models.key,
            "catalog_key": Catalog.coerce(catalog).key,
            "robot": repr(Robot.coerce(getattr(models, "robot", None))),
            "kitchen_seed": int(models.kitchen_seed), "seed": int(seed),
            "instances": int(instances), "repeats": int(repeats), "steps": int(steps),
            "info_actions": list(acts), "task_actions": list(table.task_actions),
            "channels": list(channels)}
    meta["key"] = bank_key(meta)
    return meta


def check_counts(instances, repeats, steps) -> tuple[int, int, int]:
    """A bank's instances (>= 0), repeats (>= 1) and steps (2-6), checked by name."""
    instances = check_scalar(instances, "instances", low=0)
    repeats = check_scalar(repeats, "repeats", low=1)
    steps = check_scalar(steps, "steps", low=2, high=6)
    return instances, repeats, steps


def build_bank(models, *, instances: int = DEFAULT_INSTANCES, repeats: int = DEFAULT_REPEATS,
               steps: int = DEFAULT_STEPS, seed: int = 0, rewards="expert", catalog=None,
               channels=None, workers: int | None = None, executor: str = "local",
               progress: bool = True) -> ProbeBank:
    """Simulate, perceive and execute every banked probe of the splits' instances.

    Parameters
    ----------
    models : FittedModels
        Their perceiver perceives every probe; their held-out instances are the test
        split; the kitchen has their seed and robot.
    instances : int
        Training-split instances, spread evenly over the test split's categories.
    repeats : int
        Sensor-noise draws of every probe (>= 1).
    steps : int
        Actions per episode served (2-6): sequences of up to ``steps - 1`` probes are
        banked, and every task action after each.
    seed : int
        Draws the training instances and every probe's noise.
    rewards : str, path or RewardTable
        Names the info and task actions banked.
    catalog : Catalog or path, optional
        The models' food catalog (default: the built-in one).
    channels : sequence of str, optional
        Channels whose spectral features are banked (default: the environment's, the right
        arm's E3, D1 and D2).
    workers : int, optional
        Processes (default: every core); ``executor="ray"`` runs them as Ray actors.
    progress : bool
        A progress bar, one tick per instance.

    Returns
    -------
    ProbeBank
    """
    from beliefplan.experiment.execution import check_backend, map_jobs
    from beliefplan.experiment.models import check_models_catalog
    from beliefplan.rewards import RewardTable
    from beliefplan.sim.food.catalogs import Catalog

    instances, repeats, steps = check_counts(instances, repeats, steps)
    seed = check_scalar(seed, "seed", low=0)
    check_backend(executor)
    table = rewards if isinstance(rewards, RewardTable) else RewardTable.load(rewards)
    cat = Catalog.coerce(catalog)
    check_models_catalog(models, cat)
    if channels is None:
        channels = default_channels()
    meta = _meta(models, instances, repeats, steps, seed, table, tuple(channels), cat)
    test = [(h.category, int(h.seed), int(h.instance_id)) for h in models.test_instances]
    names = list(dict.fromkeys(c for c, _, _ in test))
    order = [c for c in cat.names(include_unseen=True) if c in names]
    rows = ([("train", j, *inst) for j, inst in enumerate(_train_instances(seed, instances,
                                                                             order))]
            + [("test", j, *inst) for j, inst in enumerate(test)])
    jobs = [(i, *r, meta) for i, r in enumerate(rows)]
    got = [None] * len(jobs)
    ctx = (int(models.kitchen_seed), None if cat.is_builtin else cat,
           getattr(models, "robot", None), models.perceiver)
    bar = tqdm(total=len(jobs), desc="probe bank", unit="instance", disable=not progress)
    try:
        for out in map_jobs(_bank_instance, jobs, ctx, workers, executor,
                            init=(_init, _close, _worker_init)):
            got[out[0]] = out
            bar.update()
    finally:
        bar.close()
    reasons = sorted({r for g in got for s in g[7] for r in s})
    code = {r: i for i, r in enumerate(reasons)}
    return ProbeBank(
        meta, np.array([r[0] for r in rows]), np.array([r[2] for r in rows]),
        np.array([r[4] for r in rows], dtype=np.int64),
        np.array([r[3] for r in rows], dtype=np.uint64).astype(np.int64, copy=False)
        if False else np.array([r[3] for r in rows], dtype=np.uint64),
        np.array([g[1] for g in got]), np.array([g[2] for g in got]),
        np.array([g[3] for g in got]), np.array([g[4] for g in got]),
        np.array([g[5] for g in got]), np.array([g[6] for g in got], dtype=bool),
        np.array([[[code[r] for r in s] for s in g[7]] for g in got], dtype=np.int32),
        tuple(reasons))


def load_or_build_bank(models=None, *, dataset=None, instances: int = DEFAULT_INSTANCES,
                       repeats: int = DEFAULT_REPEATS, steps: int = DEFAULT_STEPS,
                       seed: int = 0, rewards="expert", catalog=None, cache_dir=None,
                       workers: int | None = None, executor: str = "local",
                       progress: bool = True) -> ProbeBank:
    """The bank of these settings from the cache, else built (:func:`build_bank`) and cached.

    Parameters
    ----------
    models : FittedModels, optional
        Default: fitted (or read from the cache) on ``dataset``.
    dataset : DatasetConfig, optional
    instances, repeats, steps, seed, rewards, catalog, workers, executor, progress
        As :func:`build_bank`.
    cache_dir : path, optional
        The cache (``BELIEFPLAN_CACHE``, default ``~/.cache/beliefplan``); the entry is
        ``bank-<key>``, whose key covers the models (catalog, robot, data-set seed,
        perception), the seed, instances, repeats and steps.

    Returns
    -------
    ProbeBank
    """
    from beliefplan.data.dataset import cache_dir_of, cached_or_built
    from beliefplan.experiment.models import fit_models
    from beliefplan.rewards import RewardTable
    from beliefplan.sim.food.catalogs import Catalog

    if models is None:
        models = fit_models(dataset, cache_dir=cache_dir, workers=workers, progress=progress,
                            catalog=catalog)
    instances, repeats, steps = check_counts(instances, repeats, steps)
    table = rewards if isinstance(rewards, RewardTable) else RewardTable.load(rewards)
    cat = Catalog.coerce(catalog)
    meta = _meta(models, instances, repeats, steps, seed, table, default_channels(), cat)
    path = cache_dir_of(cache_dir) / f"bank-{meta['key']}"

    def build():
        bank = build_bank(models, instances=instances, repeats=repeats, steps=steps,
                          seed=seed, rewards=table, catalog=catalog, workers=workers,
                          executor=executor, progress=progress)
        try:
            bank.save(path)
        except OSError as exc:
            warnings.warn(f"could not cache the probe bank at {path}: {exc}", stacklevel=4)
        return bank

    return cached_or_built(path, lambda: path.with_suffix(".json").exists(),
                           lambda: ProbeBank.load(path), build)


def check_bank(bank: ProbeBank, models, catalog=None) -> None:
    """Refuse a bank built for another catalog, robot or perceiver than ``models``, by name.

    Raises
    ------
    InvalidInputError
    """
    from beliefplan.sim.food.catalogs import Catalog

    if not isinstance(bank, ProbeBank):
        raise InvalidInputError(f"bank must be a ProbeBank or its path; got "
                                f"{type(bank).__name__}")
    from beliefplan.sim.robots import Robot

    meta = bank.meta
    cat = Catalog.coerce(catalog)
    if meta["catalog_key"] != cat.key:
        def name(key):
            return "the built-in food catalog" if key is None else f"a food catalog (key {key})"

        raise InvalidInputError(f"the probe bank was built in {name(meta['catalog_key'])}; "
                                f"this environment's is {name(cat.key)}: build a bank for it")
    robot = repr(Robot.coerce(getattr(models, "robot", None)))
    if meta["robot"] != robot:
        raise InvalidInputError(f"the probe bank was built for the robot {meta['robot']}; "
                                f"the models are {robot}'s: build a bank for them")
    if meta["models_key"] != models.key:
        raise InvalidInputError(
            f"the probe bank holds the observations of the perceiver of models "
            f"{meta['models_key']}; these models are {models.key}: build a bank for them")
