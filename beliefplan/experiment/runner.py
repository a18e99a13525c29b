"""The experiment runner: a task, several strategies, trials in the kitchen, a paper-like result.

:func:`run_task` wires the layers together:

1. the haptic data set (:func:`beliefplan.data.dataset.load_or_generate`) trains the per-action
   nu-SVR regressors, whose out-of-fold estimates give the haptic categories
   (:func:`~beliefplan.experiment.models.fit_models`; both cached on disk next to the data set);
2. every trial meets a fresh object in the kitchen and starts from the prior belief over the
   categories; at each step the strategy's planner names an action: an info action is probed
   (``kitchen.probe``), perceived (``perceiver.observe``) and integrated
   (``belief.update``); a task action is executed (``kitchen.execute``) and ends the trial;
3. the trials are scored by the task's rules (:class:`beliefplan.tasks.TaskSpec`) into a
   :class:`~beliefplan.experiment.results.TaskResult`.

The fitted models live in :mod:`beliefplan.experiment.models`, the records and results in
:mod:`beliefplan.experiment.results`, one trial's loop in :mod:`beliefplan.experiment.trials`
and the worker pool and Ray actors in :mod:`beliefplan.experiment.execution`; their public
names are importable from here too.

With ``out``, the run is written to a run directory as it goes (:mod:`beliefplan.experiment.rundir`:
the configuration, one checksummed record per completed trial, the summary), and
:func:`resume_run` continues an interrupted one with only the trials it lacks. Trials run in
local worker processes or, with ``executor="ray"``, on Ray actors.

With ``seeds``, the task runs once per seed and the trials are pooled (the evaluation
protocol: :data:`EVALUATION_SEEDS`); with ``oracle`` (default) every trial also executes
each task action of its subgoal on fresh copies of its object, for the clairvoyant bounds;
``unseen`` holds training categories out of the models and the planners' table.

Common random numbers (:mod:`beliefplan.experiment.trials`): strategies meet the same
objects and noise and differ only by their decisions; results do not depend on the number
of worker processes, the backend, the order in which trials complete or on an interruption
and resume.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path

from tqdm.auto import tqdm

from beliefplan.errors import InvalidInputError
from beliefplan.experiment.config import (
    DEFAULT_STRATEGIES,
    EVALUATION_SEEDS,
    MAX_TRIALS,
    RunConfig,
    check_strategies,
    parse_seeds,
    rewards_label,
    task_source,
)
from beliefplan.experiment.execution import EXECUTION_BACKENDS, check_backend, map_jobs
from beliefplan.experiment.models import DEFAULT_FEATURE_SETS, FittedModels, fit_models
from beliefplan.experiment.plugins import check_plugins
from beliefplan.experiment.prepare import PreparedRun, prepare_run, versions
from beliefplan.experiment.recorded import (
    RESUME_KEYS,
    config_from_record,
    decisive,
    read_record,
    same_settings,
)
from beliefplan.experiment.results import (
    BeliefSummary,
    ObservationSummary,
    TaskResult,
    TrialRecord,
    wilson_interval,
)
from beliefplan.experiment.trials import (
    ORACLE,
    best_task_actions,
    run_job,
    run_job_line,
)
from beliefplan.planning.setup import DEFAULT_PLANNER_OPTIONS, observable_table, planner_kwargs
from beliefplan.validation import check_scalar

__all__ = [
    "DEFAULT_FEATURE_SETS",
    "DEFAULT_PLANNER_OPTIONS",
    "DEFAULT_STRATEGIES",
    "EVALUATION_SEEDS",
    "EXECUTION_BACKENDS",
    "MAX_TRIALS",
    "BeliefSummary",
    "FittedModels",
    "ObservationSummary",
    "RunConfig",
    "TaskResult",
    "TrialRecord",
    "best_task_actions",
    "fit_models",
    "observable_table",
    "parse_seeds",
    "planner_kwargs",
    "resume_run",
    "run_config",
    "run_task",
    "wilson_interval",
]


def run_task(name, *, strategies=None, trials: int | None = None, seed: int | None = None,
             rewards=None, workers: int | None = None, progress: bool = True,
             cache_dir: str | os.PathLike | None = None, dataset=None,
             perception: str | Mapping | None = None, categories: Mapping | None = None,
             rule: str = "bayes", prior: str = "uniform",
             planner_options: Mapping | None = None, max_steps: int | None = None,
             models: FittedModels | None = None, out: str | os.PathLike | None = None,
             backend: str | None = None, faults=None, seeds=None, unseen=None,
             oracle: bool = True, catalog=None, robot=None, sensor_noise=None,
             variability=None, difficulty=None, probe_damage=None,
             executor: str | None = None) -> TaskResult:
    """Run a task with several strategies on the same objects.

    Parameters
    ----------
    name : str, path or TaskSpec
        A built-in task (:func:`beliefplan.tasks.task_names`: ``"food"``, ``"salad"``) or
        the path of a task spec file.
    strategies : sequence of str or str, optional
        Registered planners (:func:`beliefplan.planning.planner_names`: the built-in ones
        and the ``"beliefplan.planners"`` entry points of installed packages), or one
        comma-separated string. Default :data:`DEFAULT_STRATEGIES`.
    trials : int, optional
        Subgoal trials per strategy (>= 1). Default: one pass over the task (salad: its 60;
        food: every test object x 4 subgoals). Fewer run a prefix of the task's list; more
        repeat it with new object instances.
    seed : int
        Run seed (>= 0; default 0, the development seed): object instances (other than the
        data set's test objects), sensor noise and the planners' random draws.
    rewards : str, path or RewardTable, optional
        The planners' reward table (default ``"expert"``); it also defines each object's best
        task action.
    workers : int, optional
        Processes for the data set, the fit and the trials (default: all cores; with
        ``executor="ray"``: the Ray cluster's CPUs); the result does not depend on it.
    progress : bool
        Show progress bars.
    cache_dir : path, optional
        Cache of the data set and the fitted models (default:
        :func:`beliefplan.data.dataset.default_cache_dir`).
    dataset : DatasetConfig, optional
        The training data set (default: :func:`~beliefplan.experiment.models.default_dataset` of the
        backend: the paper-sized one for the nu-SVR; the same instances with four probes
        each for the latent backends).
    perception : str or mapping, optional
        The perception backend, ``"svr"`` (default), ``"group-vae"``, ``"latent-filter"``,
        a name given to :func:`~beliefplan.experiment.perceivers.register_perceiver` or a
        ``"beliefplan.perceivers"`` entry point of an installed package
        (:func:`~beliefplan.experiment.models.perception_backends`), or a mapping of its
        settings (with ``"backend"`` for a latent, registered or plugin
        one; see :func:`~beliefplan.experiment.models.fit_models`). A latent backend accumulates an
        object's probes itself, so the belief is the prior updated with its newest
        observation.
    categories : mapping, optional
        Settings of the haptic categories (see :func:`fit_models`).
    rule : {"bayes", "paper"}
        Belief update rule (:class:`~beliefplan.belief.MixtureBelief`).
    prior : {"uniform", "counts"}
        Prior weights over the haptic categories.
    planner_options : mapping of str to mapping, optional
        Keyword arguments per strategy, e.g. ``{"greedy": {"n_samples": 1000}}``, over
        :data:`DEFAULT_PLANNER_OPTIONS` (greedy: ``max_info_uses=1``).
    max_steps : int, optional
        Override the task's steps per trial.
    models : FittedModels, optional
        Use these instead of :func:`fit_models` (then ``dataset``, ``perception`` and
        ``categories`` are ignored).
    out : path, optional
        Write a run directory there (:mod:`beliefplan.experiment.rundir`: ``config.json``, one
        ``trials.jsonl`` record per trial as it completes, ``summary.json`` at the end), so
        that :func:`resume_run` can continue the run if it is interrupted. A new or empty
        directory; one that already holds a run is refused. Default: none.
    executor : {"local", "ray"}
        Where the trials run: local processes (default), or Ray actors (the ``ray`` extra;
        an existing ``ray.init`` connection is used, else a local instance is started and
        shut down again). The result does not depend on it.
    backend : {"local", "ray"}
        The older name of ``executor`` (a ``DeprecationWarning``; "backend" names the
        perceiver elsewhere).
    faults : Faults or mapping, optional
        Fault injection in the trials' kitchen (:class:`beliefplan.sim.faults.Faults`:
        sensor channel dropout, noise bursts, tool slip; recorded in the run directory's
        ``options.faults``); default none. The data set and the models are not affected.
    seeds : sequence of int or str, optional
        Run once per seed and pool the trials (instead of ``seed``): a list, or a string
        ``"A-B"`` or ``"A,B,..."`` (:func:`parse_seeds`). The evaluation protocol's seeds are
        :data:`EVALUATION_SEEDS`. With ``out``, the directory holds one run directory per
        seed (``seed<S>/``, each resumable) and the pooled ``summary.json``.
    unseen : str or sequence of str, optional
        Training categories to hold out as well as the catalog's unseen ones (tofu): their
        instances leave the training data, the perceiver and categories are refitted
        without them (:func:`~beliefplan.experiment.models.fit_models`), and their columns leave the
        planners' reward table. Their objects still appear in the task. A category the
        catalog marks unseen is always left out of the planners' table.
    oracle : bool
        Also execute every task action of a trial's subgoal on fresh, unprobed copies of
        its object (:func:`~beliefplan.experiment.trials.oracle_row`), for the clairvoyant
        bounds and the regret (default True; about a fifth more kitchen time).
    catalog : Catalog or path, optional
        The food catalog: a :class:`~beliefplan.sim.food.catalogs.Catalog` or the path of a
        user's catalog file (:mod:`beliefplan.sim.food.catalogs`) that adds or replaces
        categories; default the built-in one. The data set, the models (cached under keys
        that include its content), the task's categories, the trials' kitchen (in every
        worker) and the planners' table use it. A training category the table has no
        column for gets rewards interpolated from the table's prototypes, as an unseen
        one: the run warns and the result lists it (``interpolated``); ``beliefplan
        learn-rewards --catalog FILE`` learns a table that covers it.
    robot : str or Robot, optional
        The robot whose sensors record the probes, in training and in the trials
        (:mod:`beliefplan.sim.robots`: ``"panda"``, the default, or ``"pr2"``, the paper's);
        its models are fitted and cached apart. Given with ``models``: theirs must match.
    sensor_noise : float, optional
        Multiplier on every channel's noise std, in [0, 100] (default 1).
    variability : float, optional
        Multiplier on the food instances' within-category spread (ripeness, temperature,
        jitter, size), in [0, 100] (default 1), in the data set and the trials.
    difficulty : str, optional
        A level of the difficulty axis (``"d90"``, ``"d80"``, ``"d70"``:
        :func:`~beliefplan.sim.robots.difficulty_levels`): the robot's multiplier at which
        one probe names the category that often, for both multipliers not given.
    probe_damage : {"reaches", "spoils"}, optional
        Override the task's rule for a cut or split an earlier probe already did
        (:mod:`beliefplan.tasks.registry`: ``"reaches"``, the built-in tasks' rule, counts it
        as a success; ``"spoils"`` as a failure). Recorded in the run's task spec.

    Returns
    -------
    TaskResult

    Raises
    ------
    UnknownNameError
        For an unknown task, strategy, subgoal (one the reward table lacks), reward table or
        backend; each lists the known names.
    TaskSpecError, RewardFileError
        For a malformed task spec or reward table file.
    RunDirError
        For an ``out`` directory that already holds a run.
    InvalidInputError
        For other bad arguments.

    Notes
    -----
    An info action the perceiver was not fitted for (a data set without it) is removed from
    the planners' table. Trials run in a kitchen with the data set's seed (the same sensor
    gains as in training).
    """
    executor = _executor(executor, backend)
    config = RunConfig(name, strategies=strategies, trials=trials, seed=seed, seeds=seeds,
                       rewards=rewards, dataset=dataset, perception=perception,
                       categories=categories, rule=rule, prior=prior,
                       planner_options=planner_options, max_steps=max_steps, faults=faults,
                       unseen=unseen, oracle=oracle, catalog=catalog, robot=robot,
                       sensor_noise=sensor_noise, variability=variability,
                       difficulty=difficulty, probe_damage=probe_damage)
    return _run_config(config, workers=workers, progress=progress, cache_dir=cache_dir,
                       models=models, out=out, executor=executor)


def run_config(config: RunConfig, *, workers: int | None = None, progress: bool = True,
               cache_dir: str | os.PathLike | None = None, models: FittedModels | None = None,
               out: str | os.PathLike | None = None, executor: str | None = None
               ) -> TaskResult:
    """Run the task of a :class:`~beliefplan.experiment.config.RunConfig`.

    :func:`run_task` builds the configuration from its keywords and calls this.

    Parameters
    ----------
    config : RunConfig
        What decides the trials.
    workers, progress, cache_dir, models, out, executor
        As for :func:`run_task`: where and how the trials run (none of them but ``models``
        changes the result).

    Returns
    -------
    TaskResult
    """
    return _run_config(config, workers=workers, progress=progress, cache_dir=cache_dir,
                       models=models, out=out, executor=executor)


def _run_config(config, *, workers, progress, cache_dir, models, out, executor) -> TaskResult:
    """:func:`run_config`'s work, one frame below both entry points (so that the warnings
    of the run's preparation name the caller's line either way)."""
    if not isinstance(config, RunConfig):
        raise InvalidInputError(f"config must be a RunConfig; got {type(config).__name__}")
    executor = _executor(executor, None)
    # what fails cheaply, before the run directory is made and the models fitted
    from beliefplan.data.dataset import cache_dir_of

    cache_dir_of(cache_dir)  # a file there would make every cache write fail
    if workers is not None:
        workers = check_scalar(workers, "workers", low=1)
    # the robot and the difficulty: checked (and a catalog file read) before anything is made
    config = config.resolved()
    if out is not None:
        from beliefplan.experiment.rundir import check_new_run_dir

        check_new_run_dir(out, writable=True)
    kw = dict(workers=workers, progress=progress, cache_dir=cache_dir, models=models)
    seed_list = config.seed_list
    if len(seed_list) == 1:
        run = prepare_run(config, seed_list[0], **kw)
        return _execute(run, workers=workers, backend=executor, progress=progress, out=out)
    # every seed's run is prepared (and its directory written) first, so that a resume can
    # continue any of them; the models are fitted once
    first = prepare_run(config, seed_list[0], **kw)
    runs = [first, *(prepare_run(config, s, fitted=first.models, **kw) for s in seed_list[1:])]
    return _execute_seeds(runs, out, workers=workers, backend=executor, progress=progress)


def _execute_seeds(runs, out, *, workers, backend, progress, resume=False) -> TaskResult:
    """Run (or continue) every seed's run, each in its own run directory under ``out``."""
    from beliefplan.experiment import rundir

    dirs = [None] * len(runs)
    if out is not None:
        dirs = [rundir.seed_dir(out, r.seed) for r in runs]
        if not resume:
            for run in runs:
                if run.config_error is not None:
                    raise InvalidInputError(f"a run directory needs JSON settings: "
                                            f"{run.config_error}")
            rundir.write_seeds(out, [r.seed for r in runs])
            for run, d in zip(runs, dirs, strict=True):
                rundir.TrialLog.create(d, run.config).close()
            if progress:
                tqdm.write(f"run directory: {out} (one per seed inside)", file=sys.stderr)
    results = [_execute(run, workers=workers, backend=backend, progress=progress,
                        resume=d, quiet_resume=not resume)
               for run, d in zip(runs, dirs, strict=True)]
    pooled = TaskResult.pool(results)
    if out is not None:
        rundir.write_pooled_summary(out, pooled.to_dict())
    return pooled


def _executor(executor, backend) -> str:
    """``executor``, or the deprecated ``backend`` it replaces; checked."""
    if backend is not None:
        if executor is not None:
            raise InvalidInputError("give executor or its older name backend, not both")
        warnings.warn("backend= is now executor= (where the trials run); the old name will "
                      "go", DeprecationWarning, stacklevel=3)
        executor = backend
    executor = "local" if executor is None else executor
    check_backend(executor)
    return executor


def resume_run(path: str | os.PathLike, *, workers: int | None = None, progress: bool = True,
               cache_dir: str | os.PathLike | None = None, models: FittedModels | None = None,
               backend: str | None = None, task=None, seed: int | None = None,
               trials: int | None = None, strategies=None, rewards=None,
               executor: str | None = None) -> TaskResult:
    """Continue an interrupted run from its run directory.

    The run's configuration comes from ``config.json``. Every record in ``trials.jsonl`` is
    verified by its checksum; a damaged or truncated last record (a run killed while
    writing it) is dropped with a warning and its trial is run again. Only the missing
    (strategy, trial) pairs run, with the run's seeds, so the result -- and the
    ``summary.json`` written at the end -- is exactly that of an uninterrupted run.

    Parameters
    ----------
    path : path
        The run directory (written by :func:`run_task` with ``out``).
    workers, progress, cache_dir, executor, backend
        As for :func:`run_task`; they do not change the result.
    models : FittedModels, optional
        The models the run used, when they were given to :func:`run_task` rather than
        fitted by it (then the run directory cannot rebuild them). Otherwise they are
        loaded from the cache or fitted again with the recorded settings.
    task, seed, trials, strategies, rewards : optional
        When given (e.g. on the command line next to ``--resume``), each must agree with the
        run's configuration; ``task`` and ``rewards`` are compared by name or path as the run
        recorded them.

    Returns
    -------
    TaskResult

    Raises
    ------
    RunDirError
        For a missing or malformed ``config.json``, a damaged record that is not the last,
        records that do not belong to the run, models whose components differ from the
        recorded ones, or arguments that disagree with the configuration (each names the
        file and the field or line).
    """
    from beliefplan.experiment.rundir import read_seeds

    backend = _executor(executor, backend)
    if workers is not None:
        workers = check_scalar(workers, "workers", low=1)
    seed_list = read_seeds(path)
    if seed_list is not None:  # a multi-seed run: continue every seed's run, then pool
        if seed is not None:
            from beliefplan.experiment.rundir import SEEDS_FILE, RunDirError

            raise RunDirError(str(Path(path) / SEEDS_FILE), "seeds",
                              f"the run pools seeds {seed_list}; got seed {seed!r} (leave it "
                              "out to resume the recorded run)")
        from beliefplan.experiment import rundir

        runs = [_prepare_resume(rundir.seed_dir(path, s), workers=workers, progress=progress,
                                cache_dir=cache_dir, models=models, task=task, seed=s,
                                trials=trials, strategies=strategies, rewards=rewards)
                for s in seed_list]
        return _execute_seeds([r for r, _ in runs], path, workers=workers, backend=backend,
                              progress=progress, resume=True)
    run, root = _prepare_resume(path, workers=workers, progress=progress,
                                cache_dir=cache_dir, models=models, task=task, seed=seed,
                                trials=trials, strategies=strategies, rewards=rewards)
    return _execute(run, workers=workers, backend=backend, progress=progress, resume=root)


def _prepare_resume(path, *, workers, progress, cache_dir, models, task, seed, trials,
                    strategies, rewards) -> tuple[PreparedRun, Path]:
    """A run rebuilt from its run directory's configuration, checked against it."""
    from beliefplan.experiment.rundir import CONFIG_FILE, RunDirError

    root = Path(path)
    cfg = read_record(root)
    where = str(root / CONFIG_FILE)
    opts = cfg["options"]
    given = {"task": task, "seed": seed, "trials": trials, "rewards": rewards,
             "strategies": None if strategies is None else list(check_strategies(strategies))}
    for key, value in given.items():
        if value is None:
            continue
        stored = cfg[key]
        same = (value == stored
                or (key == "task" and isinstance(value, str | os.PathLike)
                    and task_source(value, None) == opts.get("task_source"))
                or (key == "rewards" and rewards_label(value) == stored))
        if not same:
            raise RunDirError(where, key, f"the run has {key} = {stored!r}; got {value!r} "
                              "(leave it out to resume the recorded run)")
    if models is None and opts.get("dataset") is None:
        raise RunDirError(where, "options.dataset",
                          "the run used models given to run_task(models=...), which the "
                          "run directory cannot rebuild; pass them: "
                          "resume_run(path, models=...)")
    check_plugins(cfg, where, perceiver=models is None)
    config = config_from_record(cfg, where)
    if models is not None and cfg.get("settings") is None:
        # an older record's data set is the fitted one: given models, it is not refitted
        config = dataclasses.replace(config, dataset=None)
    try:
        run = prepare_run(config, config.seed, workers=workers, progress=progress,
                       cache_dir=cache_dir, models=models, label=cfg["rewards"])
    except InvalidInputError as exc:  # a setting of the recorded run is wrong
        if isinstance(exc, RunDirError):
            raise
        raise RunDirError(where, None, f"the recorded run's settings are invalid: {exc}"
                          ) from exc
    except (TypeError, ValueError, AttributeError, KeyError) as exc:  # a hand-edited file
        raise RunDirError(where, None, f"the recorded run's settings are malformed ({exc})"
                          ) from exc
    # what decides the trials must be what the run recorded
    now, then = decisive(run.config), decisive(cfg)
    for key in RESUME_KEYS:
        if now[key] != then[key]:
            hint = (" (the models differ from the run's: another cache, data set or "
                    "package version)" if key in ("components", "options.models_key") else "")
            raise RunDirError(where, key, f"the resumed run would use a different {key}{hint}")
    # a record written before the settings were is rebuilt from its fields (checked above)
    if cfg.get("settings") is not None and not same_settings(run.config["settings"], cfg):
        raise RunDirError(where, "settings", "the resumed run's settings, rebuilt from the "
                          "record and prepared again, differ from those it recorded "
                          "(settings_sha256): another package version reads them otherwise")
    now_versions = versions()
    if now_versions != cfg.get("versions"):
        warnings.warn(f"{where}: the run was made with other package versions "
                      f"({cfg.get('versions')}; now {now_versions}); the resumed trials may "
                      "differ",
                      stacklevel=3)
    return run, root


def _execute(run: PreparedRun, *, workers, backend, progress, out=None, resume=None,
             quiet_resume=False) -> TaskResult:
    """Run the trials a run still lacks, write them to the run directory, score them (and
    the oracle rows, which the run directory keeps in the summary only)."""
    from beliefplan.experiment import rundir

    order = {s: i for i, s in enumerate(run.names)}
    done: list[TrialRecord] = []
    log = None
    try:
        if resume is not None:
            log = rundir.TrialLog.open(resume)
            done = log.load(repair=True)
            _check_records(done, run, log)
            if progress and not quiet_resume:
                tqdm.write(f"resuming {resume}: {len(done)} of {run.n * len(run.names)} "
                           "trials done", file=sys.stderr)
        elif out is not None:
            if run.config_error is not None:
                raise InvalidInputError(f"a run directory needs JSON settings: "
                                        f"{run.config_error}")
            log = rundir.TrialLog.create(out, run.config)
            if progress:
                tqdm.write(f"run directory: {out}", file=sys.stderr)
        have = {(r.strategy, r.index) for r in done}
        jobs = [(s, t, run.seed) for t in run.trial_list for s in run.names
                if (s, t.index) not in have]
        if run.oracle:
            jobs += [(ORACLE, t, run.seed) for t in run.trial_list]
        records, oracle_rows = list(done), []
        total = run.n * (len(run.names) + run.oracle)
        label = f"seed {run.seed}"
        bar = tqdm(total=total, initial=len(done),
                   desc=f"{run.spec.name} trials {label}".strip(), unit="trial",
                   disable=not progress)
        try:
            ctx_args = (run.models.kitchen_seed, run.models.perceiver, run.prior_belief,
                        run.table, run.planners, run.steps, run.spec.no_task_action,
                        run.faults, run.best_table, run.catalog, run.models.robot,
                        run.spec.probe_damage)
            job_fn = run_job if log is None else run_job_line
            for item in map_jobs(job_fn, jobs, ctx_args, workers, backend):
                rec, line = (item, None) if log is None else item
                if isinstance(rec, dict):
                    oracle_rows.append(rec)
                else:
                    if line is not None:
                        log.append(line)  # flushed and synced: it survives a kill from here
                    records.append(rec)
                bar.update()
        finally:
            bar.close()
        # the canonical order: completion order never reaches the result
        records.sort(key=lambda r: (order[r.strategy], r.index))
        by_strategy = {s: tuple(r for r in records if r.strategy == s) for s in run.names}
        present = set(run.spec.all_subgoals)
        result = TaskResult(task=run.spec.name, seed=run.seed, trials=run.n,
                            max_steps=run.steps, headline=run.spec.headline,
                            no_task_action=run.spec.no_task_action, strategies=run.names,
                            records=by_strategy,
                            subgoals=tuple(s for s in run.table.subgoals if s in present),
                            rewards=run.table.name,
                            oracle=(tuple(sorted(oracle_rows, key=lambda r: r["trial"]))
                                    if run.oracle else None),
                            unseen=tuple(run.unseen),
                            catalog=None if run.catalog is None or run.catalog.is_builtin
                            else run.catalog.name,
                            interpolated=tuple(run.interpolated))
        if log is not None:
            log.write_summary(result.to_dict())
        return result
    finally:
        if log is not None:
            log.close()


def _check_records(records, run: PreparedRun, log) -> None:
    """Records read back must be trials of this run (strategy, index, object, subgoal)."""
    from beliefplan.experiment.rundir import RunDirError

    for r in records:
        line = log.line_of[(r.strategy, r.index)]
        if r.strategy not in run.names or not 0 <= r.index < run.n:
            raise RunDirError(str(log.path), line, f"the record of ({r.strategy!r}, trial "
                              f"{r.index}) is not part of this run ({run.n} trials of "
                              f"{', '.join(run.names)})")
        t = run.trial_list[r.index]
        if (r.category, r.subgoal, r.instance_id) != (t.category, t.subgoal, t.instance_id):
            raise RunDirError(str(log.path), line,
                              f"trial {r.index} is {r.category}/{r.subgoal} in the record "
                              f"but {t.category}/{t.subgoal} in this run")
