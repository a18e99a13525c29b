"""The haptic data set: probes on object instances, split by instance, cached on disk.

Like the paper's: at least 941 probes on at least 350 instances of the 11 training
categories, several information-gathering actions per instance (run in sequence, so
later probes meet the holes and damage of earlier ones), 80/20 split by instance.
Generation runs in parallel on local processes; every instance's episode depends only
on its own seed, so the result does not depend on the number of workers.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing as mp
import os
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field, fields
from functools import partial
from importlib import resources
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from beliefplan import __version__
from beliefplan.errors import CacheError, InvalidInputError
from beliefplan.recording import HapticRecording

FORMAT = 1


@dataclass(frozen=True)
class DatasetConfig:
    """What to generate.

    Parameters
    ----------
    n_probes : int
        Total probes (the paper: 941).
    n_instances : int
        Object instances (the paper: more than 350), spread evenly over the categories.
    categories : tuple of str or None
        Default: the catalog's training categories (all but tofu).
    actions : tuple of str or None
        Default: the four information-gathering actions.
    test_fraction : float
        Share of instances held out.
    param_jitter : float
        Relative spread of each action's speed/depth around its default, as a real
        robot's executions vary.
    seed : int
    catalog : Catalog or path, optional
        The food catalog the kitchen samples from
        (:class:`~beliefplan.sim.food.catalogs.Catalog`, or the path of a user's catalog
        file); default None, the built-in one. A user catalog's categories then belong to
        the default ``categories``, and its content enters the cache key.
    robot : str or Robot, optional
        The robot whose sensors record the probes (:mod:`beliefplan.sim.robots`:
        ``"panda"``, the default, or ``"pr2"``); a robot other than the Panda at noise 1
        enters the cache key.
    sensor_noise : float, optional
        Multiplier on every channel's noise std, in [0, 100] (default 1).
    variability : float, optional
        Multiplier on the instances' within-category spread, in [0, 100] (default 1;
        :meth:`Catalog.with_variability
        <beliefplan.sim.food.catalogs.Catalog.with_variability>`): resolved into the catalog.
    """

    n_probes: int = 941
    n_instances: int = 355
    categories: tuple | None = None
    actions: tuple | None = None
    test_fraction: float = 0.2
    param_jitter: float = 0.03
    seed: int = 0
    catalog: object = None
    robot: object = None
    sensor_noise: float | None = None
    variability: float | None = None

    def resolved(self) -> DatasetConfig:
        """Fill the defaults and validate (the built-in catalog and the default robot become
        None; ``sensor_noise`` moves into the robot, ``variability`` into the catalog)."""
        from beliefplan.sim.actions import INFO_ACTIONS, get_action
        from beliefplan.sim.food.catalogs import Catalog
        from beliefplan.sim.robots import Robot

        for field_name in ("categories", "actions"):
            if isinstance(getattr(self, field_name), str):
                raise InvalidInputError(f"{field_name} must be a sequence of names, not the "
                                        f"string {getattr(self, field_name)!r}")
        robot = Robot.coerce(self.robot, self.sensor_noise)
        catalog = Catalog.coerce(self.catalog)
        if self.variability is not None:
            catalog = catalog.with_variability(self.variability)
        cats = (tuple(self.categories) if self.categories
                else catalog.names(include_unseen=False))
        acts = tuple(self.actions) if self.actions else INFO_ACTIONS
        for c in cats:
            catalog.get(c)
        for a in acts:
            get_action(a)
        if self.n_instances < 2 or self.n_probes < self.n_instances:
            raise InvalidInputError(
                f"need n_probes >= n_instances >= 2; got n_probes={self.n_probes}, "
                f"n_instances={self.n_instances}")
        if self.n_probes > self.n_instances * len(acts):
            raise InvalidInputError(
                f"n_probes={self.n_probes} exceeds one probe per action per instance "
                f"({self.n_instances} x {len(acts)})")
        if self.n_instances < 2 * len(cats):
            raise InvalidInputError(
                f"n_instances={self.n_instances} leaves a category without a training or a test "
                f"instance; need at least 2 per category ({2 * len(cats)} for {len(cats)})")
        if not 0.0 < self.test_fraction < 1.0:
            raise InvalidInputError(f"test_fraction must lie in (0, 1); got {self.test_fraction}")
        if not 0.0 <= self.param_jitter < 1.0:
            raise InvalidInputError(f"param_jitter must lie in [0, 1); got {self.param_jitter}")
        if not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InvalidInputError(f"seed must be a non-negative integer; got {self.seed!r}")
        return DatasetConfig(self.n_probes, self.n_instances, cats, acts, self.test_fraction,
                             self.param_jitter, self.seed,
                             None if catalog.is_builtin else catalog,
                             None if robot.is_default else robot)

    def to_dict(self) -> dict:
        """The settings as plain values, without the catalog (:attr:`catalog_dict` has it)
        and the robot (:attr:`robot_dict`)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in _APART}

    @property
    def robot_dict(self) -> dict | None:
        """The robot as ``{"name", "sensor_noise"}`` (None for the Panda at noise 1)."""
        from beliefplan.sim.robots import Robot

        robot = Robot.coerce(self.robot, self.sensor_noise)
        return None if robot.is_default else robot.to_dict()

    @property
    def catalog_dict(self) -> dict | None:
        """The user catalog's canonical content (None for the built-in one)."""
        from beliefplan.sim.food.catalogs import Catalog

        return Catalog.coerce(self.catalog).to_dict()

    def key(self) -> str:
        """Cache key: a hash of the configuration, the package version and the simulator.

        The simulator's own files (code and the food catalog) are part of the key, so an
        edited catalog or material model never reads a stale data set. A user catalog
        enters as its content's hash; the built-in one adds nothing (keys stay as they were).
        """
        cfg = self.resolved()
        blob = {"config": cfg.to_dict(), "version": __version__, "format": FORMAT,
                "sim": _sim_fingerprint()}
        if cfg.catalog is not None:
            blob["catalog"] = cfg.catalog.key
        if cfg.robot is not None:
            blob["robot"] = cfg.robot.key
        return hashlib.sha256(json.dumps(blob, sort_keys=True).encode()).hexdigest()[:16]


#: Settings :meth:`DatasetConfig.to_dict` leaves to their own entries (the catalog's content,
#: the robot; the two multipliers resolve into them).
_APART = frozenset({"catalog", "robot", "sensor_noise", "variability"})

#: Simulator files that never touch a probe (task actions, rendering, the consensus labels
#: the catalog does not use), kept out of the cache key; the reader of users' catalog
#: files, whose result (the merged catalog's content) enters the key of a data set that
#: uses one; the difficulty levels, which only pick multipliers the key holds; and the
#: camera's look at an object, which no probe records.
_NOT_RECORDING = frozenset({"manipulation.py", "render.py", "consensus.py", "experts.json",
                            "catalogs.py", "difficulty.json", "vision.py"})


def _sim_fingerprint() -> str:
    """Hash of everything that shapes the recordings: the simulator, this module, the
    recording and property definitions."""
    digest = hashlib.sha256()
    root = resources.files("beliefplan.sim")
    files = sorted((f for f in _walk(root) if f.name.endswith((".py", ".json"))
                    and f.name not in _NOT_RECORDING), key=lambda f: str(f))
    here = resources.files("beliefplan")
    files += [here.joinpath(*rel.split("/"))
              for rel in ("data/dataset.py", "recording.py", "properties.py")]
    for f in files:
        digest.update(f.name.encode())
        digest.update(f.read_bytes())
    return digest.hexdigest()


def _walk(node):
    for child in node.iterdir():
        if child.is_dir():
            if child.name != "__pycache__":
                yield from _walk(child)
        else:
            yield child


@dataclass
class HapticDataset:
    """Recordings with their labels and provenance.

    Attributes
    ----------
    recordings : list of HapticRecording, length n
    y : numpy.ndarray, shape (n, 6)
        The category's expert label (the regression target, as in the paper).
    y_true : numpy.ndarray, shape (n, 6)
        The instance's true properties the simulation used.
    groups : numpy.ndarray, shape (n,)
        Instance ids.
    categories : numpy.ndarray of str, shape (n,)
    train : numpy.ndarray of bool, shape (n,)
        True for the training split.
    config : DatasetConfig
    """

    recordings: list
    y: np.ndarray
    y_true: np.ndarray
    groups: np.ndarray
    categories: np.ndarray
    train: np.ndarray
    config: DatasetConfig = field(default_factory=DatasetConfig)

    def __len__(self) -> int:
        return len(self.recordings)

    def subset(self, mask) -> HapticDataset:
        """The rows where ``mask`` is true."""
        idx = np.flatnonzero(mask)
        return HapticDataset([self.recordings[i] for i in idx], self.y[idx], self.y_true[idx],
                             self.groups[idx], self.categories[idx], self.train[idx], self.config)

    @property
    def n_instances(self) -> int:
        """Distinct object instances."""
        return len(np.unique(self.groups))


def schedule(cfg: DatasetConfig) -> list[tuple]:
    """Per instance: (instance id, category, seed, actions) — deterministic in the seed."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 1]))
    n_act = len(cfg.actions)
    base, extra = divmod(cfg.n_probes, cfg.n_instances)
    counts = np.full(cfg.n_instances, base)
    counts[rng.permutation(cfg.n_instances)[:extra]] += 1
    seeds = np.random.SeedSequence([cfg.seed, 2]).generate_state(cfg.n_instances)
    jobs, cursor = [], 0
    for i in range(cfg.n_instances):
        # rotate the actions so that each gets an even share of the probes
        acts = [cfg.actions[(cursor + j) % n_act] for j in range(counts[i])]
        cursor += counts[i]
        order = rng.permutation(len(acts))
        jobs.append((i, cfg.categories[i % len(cfg.categories)], int(seeds[i]),
                     tuple(acts[j] for j in order)))
    return jobs


@dataclass(frozen=True)
class Instance:
    """One object instance of a data set, regenerable from its seed.

    ``kitchen.sample_object(category, rng=numpy.random.default_rng(seed))`` rebuilds it as
    the data set probed it (before any probe).
    """

    instance_id: int
    category: str
    seed: int
    train: bool


def instances(config: DatasetConfig | None = None) -> list[Instance]:
    """The instances a data set holds and their split, without probing or loading it."""
    cfg = (config or DatasetConfig()).resolved()
    jobs = schedule(cfg)
    ids = np.array([j[0] for j in jobs])
    train = _split(cfg, ids, np.array([j[1] for j in jobs]))
    return [Instance(int(i), str(c), int(seed), bool(t))
            for (i, c, seed, _), t in zip(jobs, train, strict=True)]


_KITCHEN = None


def _worker_init(seed: int, catalog=None, robot=None) -> None:
    global _KITCHEN
    from beliefplan.sim import Kitchen

    _KITCHEN = Kitchen(seed=seed, catalog=catalog, robot=robot)


def _run_instance(job: tuple, jitter: float) -> tuple[list[tuple], str | None]:
    """One instance's probes, and why its probing stopped early (None: it did not)."""
    from beliefplan.errors import SimulationError
    from beliefplan.sim.actions import get_action

    instance_id, category, seed, actions = job
    rng = np.random.default_rng(seed)
    obj = _KITCHEN.sample_object(category, rng=rng)
    obj.instance_id = instance_id
    out = []
    for action in actions:
        params = {}
        for name, prm in get_action(action).params.items():
            if name in ("speed", "depth"):
                v = prm.default * (1.0 + jitter * rng.uniform(-1.0, 1.0))
                params[name] = float(min(max(v, prm.low), prm.high))
        try:
            rec = _KITCHEN.probe(obj, action, rng=np.random.default_rng(rng.integers(2**63)),
                                 **params)
        except SimulationError as exc:
            # far outside the categories' spread (a large variability) the contact model
            # can blow up: the instance keeps the probes made before, the rest are left out
            return out, f"instance {instance_id} ({category}): {exc}"
        out.append((rec, obj.label.copy(), obj.properties.copy(), instance_id, category))
    return out, None


def _split(cfg: DatasetConfig, groups: np.ndarray, categories: np.ndarray) -> np.ndarray:
    """Train mask: per category, a test_fraction share of its instances held out."""
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 3]))
    test = set()
    for c in cfg.categories:
        ids = np.unique(groups[categories == c])
        n_test = max(1, int(round(cfg.test_fraction * len(ids))))
        test.update(rng.choice(ids, size=n_test, replace=False).tolist())
    return ~np.isin(groups, list(test))


def generate(config: DatasetConfig | None = None, workers: int | None = None,
             progress: bool = True) -> HapticDataset:
    """Probe objects in the kitchen and build the data set (no cache).

    Parameters
    ----------
    config : DatasetConfig, optional
    workers : int, optional
        Processes; default: the machine's cores. 1 runs in this process.
    progress : bool
        Show a progress bar.
    """
    cfg = (config or DatasetConfig()).resolved()
    jobs = schedule(cfg)
    workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if workers < 1:
        raise InvalidInputError(f"workers must be at least 1; got {workers}")
    bar = tqdm(total=cfg.n_probes, desc="probing", unit="probe", disable=not progress)
    rows, failed = [], []
    if workers == 1:
        global _KITCHEN
        _worker_init(cfg.seed, cfg.catalog, cfg.robot)
        try:
            for job in jobs:
                res, why = _run_instance(job, cfg.param_jitter)
                rows.extend(res)
                failed += [(job, len(res), why)] if why else []
                bar.update(len(job[3]))
        finally:
            _KITCHEN.close()
            _KITCHEN = None
    else:
        # fork needs no __main__ guard in users' scripts; each worker opens its own client
        method = "fork" if "fork" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(method)
        with ctx.Pool(workers, initializer=_worker_init,
                      initargs=(cfg.seed, cfg.catalog, cfg.robot)) as pool:
            results = pool.imap(partial(_run_instance, jitter=cfg.param_jitter), jobs,
                                chunksize=2)
            for job, (res, why) in zip(jobs, results, strict=True):
                rows.extend(res)
                failed += [(job, len(res), why)] if why else []
                bar.update(len(job[3]))
    bar.close()
    if failed:
        lost = sum(len(job[3]) - done for job, done, _ in failed)
        warnings.warn(f"{lost} of {cfg.n_probes} probes are left out: the simulation failed "
                      f"on {len(failed)} instance(s) and their later probes were not made "
                      f"({'; '.join(why for _, _, why in failed[:3])}"
                      f"{'; ...' if len(failed) > 3 else ''})", UserWarning, stacklevel=2)
    recs, y, y_true, groups, cats = zip(*rows, strict=True)
    groups, cats = np.array(groups), np.array(cats)
    # split over the scheduled instances, as instances() does, so that an instance the
    # simulation failed on cannot move another between training and test
    ids = np.array([j[0] for j in jobs])
    test = ids[~_split(cfg, ids, np.array([j[1] for j in jobs]))]
    return HapticDataset(list(recs), np.array(y), np.array(y_true), groups, cats,
                         ~np.isin(groups, test), cfg)


def default_cache_dir() -> Path:
    """``$BELIEFPLAN_CACHE`` or ``~/.cache/beliefplan``."""
    env = os.environ.get("BELIEFPLAN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "beliefplan"


def cache_dir_of(cache_dir=None) -> Path:
    """The cache directory to use: ``cache_dir`` or :func:`default_cache_dir`, checked.

    Parameters
    ----------
    cache_dir : path, optional

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InvalidInputError
        For a value that is not a path, or a path that exists and is not a directory
        (every cache write would fail and every run rebuild everything).
    """
    if cache_dir is not None and not isinstance(cache_dir, str | os.PathLike):
        raise InvalidInputError(f"cache_dir must be a path (str or os.PathLike); got "
                                f"{cache_dir!r}")
    path = Path(cache_dir) if cache_dir else default_cache_dir()
    if path.exists() and not path.is_dir():
        where = "cache_dir" if cache_dir else "$BELIEFPLAN_CACHE"
        raise InvalidInputError(f"{where} {path} is a file, not a directory")
    return path


@contextmanager
def cache_lock(path: Path):
    """Hold ``<path>.lock`` while a cache entry is built.

    A second process asking for the same entry (another run, a parallel test worker) waits,
    then reads what the first one built instead of building it again. Where no lock file
    can be made (a read-only cache), nothing is locked.

    Parameters
    ----------
    path : pathlib.Path
        The entry (its suffix is replaced by ``.lock``).
    """
    from filelock import FileLock

    folder = Path(path).parent
    lock = None
    try:
        folder.mkdir(parents=True, exist_ok=True)  # a first run's cache, locked too
    except OSError:
        pass
    # a read-only cache is not locked (some platforms would report its lock as held and
    # wait forever); nor is a file system without locks: building twice is the worst case
    if folder.is_dir() and os.access(folder, os.W_OK):
        lock = FileLock(str(Path(path).with_suffix(".lock")))
        try:
            lock.acquire()
        except (OSError, NotImplementedError):
            lock = None
    try:
        yield
    finally:
        if lock is not None:
            lock.release()


def save(ds: HapticDataset, path: Path) -> None:
    """Write a data set as ``<path>.npz`` plus a JSON manifest with its checksum."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {f"r{i}": r.data for i, r in enumerate(ds.recordings)}
    arrays.update(y=ds.y, y_true=ds.y_true, groups=ds.groups, train=ds.train,
                  categories=ds.categories.astype("U32"))
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    digest = hashlib.sha256(tmp.read_bytes()).hexdigest()
    catalog, robot = ds.config.catalog_dict, ds.config.robot_dict
    manifest = {
        "format": FORMAT, "version": __version__, "sha256": digest,
        # a user catalog and a robot travel with their data set: load() rebuilds them
        "config": {**ds.config.to_dict(), **({} if catalog is None else {"catalog": catalog}),
                   **({} if robot is None else {"robot": robot})},
        "recordings": [{"channels": list(r.channels), "rate": r.rate, "action": r.action,
                        "params": dict(r.params), "meta": dict(r.meta)} for r in ds.recordings],
    }
    os.replace(tmp, path.with_suffix(".npz"))
    path.with_suffix(".json").write_text(json.dumps(manifest))


def load(path: Path) -> HapticDataset:
    """Read a data set written by :func:`save`.

    Raises
    ------
    CacheError
        If a file is missing, unreadable or fails its checksum.
    """
    path = Path(path)
    npz, js = path.with_suffix(".npz"), path.with_suffix(".json")
    try:
        manifest = json.loads(js.read_text())
        blob = npz.read_bytes()
    except (OSError, ValueError) as exc:
        raise CacheError(f"cannot read cached data set {path}: {exc}") from exc
    if not isinstance(manifest, dict):
        raise CacheError(f"cached data set manifest {js} is not a JSON object")
    if hashlib.sha256(blob).hexdigest() != manifest.get("sha256"):
        raise CacheError(f"cached data set {npz} fails its checksum (damaged or partial)")
    try:
        with np.load(npz) as z:
            recs = [HapticRecording(z[f"r{i}"], tuple(m["channels"]), m["rate"], m["action"],
                                    m["params"], m["meta"])
                    for i, m in enumerate(manifest["recordings"])]
            cfg = manifest["config"]
            catalog = cfg.get("catalog")
            if catalog is not None:
                from beliefplan.sim.food.catalogs import Catalog

                catalog = Catalog.from_dict(catalog, source=f"{js} config.catalog")
            robot = cfg.get("robot")
            if robot is not None:
                from beliefplan.sim.robots import Robot

                robot = Robot.from_dict(robot)
            cfg = DatasetConfig(**{**cfg, "categories": tuple(cfg["categories"]),
                                   "actions": tuple(cfg["actions"]), "catalog": catalog,
                                   "robot": robot})
            return HapticDataset(recs, z["y"], z["y_true"], z["groups"], z["categories"],
                                 z["train"], cfg)
    except (KeyError, ValueError, TypeError, OSError) as exc:
        raise CacheError(f"cached data set {npz} is malformed: {exc}") from exc


def load_or_generate(config: DatasetConfig | None = None, cache_dir: Path | None = None,
                     workers: int | None = None, progress: bool = True) -> HapticDataset:
    """The data set for ``config`` from the cache, generating (and caching) it if needed.

    A damaged cache entry is reported with a warning and rebuilt.
    """
    cfg = (config or DatasetConfig()).resolved()
    path = cache_dir_of(cache_dir) / f"haptic-{cfg.key()}"

    def build():
        ds = generate(cfg, workers=workers, progress=progress)
        try:
            save(ds, path)
        except OSError as exc:  # build <- cached_or_built <- load_or_generate <- its caller
            warnings.warn(f"could not cache the data set at {path}: {exc}", stacklevel=4)
        return ds

    return cached_or_built(path, lambda: path.with_suffix(".json").exists(),
                           lambda: load(path), build)


def cached_or_built(path: Path, exists, read, build):
    """A cache entry read back, else built while :func:`cache_lock` holds it.

    The data set's and the models' caches share this: a damaged entry is reported with a
    warning (naming the caller of the function that called this) and rebuilt; a second
    process asking for an entry being built waits, then reads it.

    Parameters
    ----------
    path : pathlib.Path
        The entry (its lock is ``<path>.lock``).
    exists, read, build : callable
        ``exists()``: whether the entry is there; ``read()``: the entry, or
        :class:`~beliefplan.errors.CacheError` when it is damaged; ``build()``: the value,
        built and cached.
    """
    def cached(warn: bool):
        if exists():
            try:
                return read()
            except CacheError as exc:
                if warn:
                    warnings.warn(f"{exc}; rebuilding it", stacklevel=4)
        return None

    if (got := cached(warn=False)) is not None:
        return got
    with cache_lock(path):
        if (got := cached(warn=True)) is not None:  # built meanwhile by another process
            return got
        return build()
