"""One seed's run made ready from its configuration: :func:`prepare_run`.

The models fitted (or loaded from the cache), the planners built on the table they can
read, the trials laid out, and the ``config.json`` the run directory records
(:mod:`beliefplan.experiment.recorded` reads it back); :mod:`beliefplan.experiment.runner`
executes the result.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

from beliefplan import __version__
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.experiment.config import (
    RunConfig,
    rewards_label,
    settings_digest,
    spec_dict,
    task_source,
)
from beliefplan.experiment.models import (
    _CATEGORY_KEYS,
    _DEFAULT_CATEGORIES,
    FittedModels,
    _jsonable,
    _settings,
    check_models_catalog,
    check_models_robot,
    default_dataset,
    fit_models,
    perception_settings,
    run_catalog,
    with_catalog,
)
from beliefplan.experiment.plugins import plugin_record
from beliefplan.experiment.trials import make_trials

__all__ = ["PreparedRun", "prepare_run", "versions"]


def _table_coverage(table, catalog, met) -> tuple[list, list]:
    """Of ``met`` (trained categories the trials meet), with a user catalog: those the
    planners' table has no column for (their rewards are interpolated) and those whose
    column sits elsewhere than their label."""
    import numpy as np

    if catalog.is_builtin:
        return [], []
    missing = [c for c in met if c not in table.categories]
    moved = [c for c in met if c in table.categories and not np.allclose(
        table.prototypes[table.category_index(c)], catalog.get(c).label, atol=1e-9)]
    return missing, moved


@dataclass
class PreparedRun:
    """A validated run: what the trials need, and the configuration a run directory keeps."""

    spec: object
    names: tuple
    seed: int
    steps: int
    n: int
    table: object  # the planners' table (observable info actions)
    planners: dict
    prior_belief: object
    models: FittedModels
    trial_list: list
    config: dict
    faults: object = None  # beliefplan.sim.faults.Faults of the trials' kitchen
    config_error: Exception | None = None  # why the config cannot be written as JSON
    best_table: object = None  # the given table: it names each object's best actions
    unseen: tuple = ()  # categories held out of training and of the planners' table
    oracle: bool = True  # also run the oracle rows
    catalog: object = None  # the food catalog (beliefplan.sim.food.catalogs.Catalog)
    interpolated: tuple = ()  # trained categories the planners' table has no column for


def _probe_damage(dataset, perception, catalog, unseen, table, robot, **kw) -> dict:
    """The kitchen's probe damage on the run's training instances (less the held-out
    categories), at the planners' table's columns, for its subgoals and the info actions
    it keeps; probed by the robot of the models (given models name no data set)."""
    from beliefplan.experiment.outcomes import collect_probe_damage

    cfg = with_catalog(default_dataset(perception) if dataset is None else dataset, catalog)
    if robot is not None:
        cfg = dataclasses.replace(cfg, robot=robot, sensor_noise=None)
    damage = collect_probe_damage(cfg, **kw).without(unseen)
    return damage.probabilities(table.prototypes, table.categories,
                                properties=getattr(table, "properties", None),
                                actions=table.info_actions, subgoals=table.subgoals)


def versions() -> dict:
    """The versions of the package and of the libraries that shape a run's trials."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    out = {"beliefplan": __version__, "python": platform.python_version()}
    for dist in ("numpy", "scipy", "scikit-learn", "pybullet"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = None
    return out


def prepare_run(config: RunConfig, seed: int, *, workers, progress, cache_dir, models,
                label=None, fitted=None) -> PreparedRun:
    """One seed's run of a configuration (resolved by :meth:`RunConfig.resolved`, or as a run
    directory recorded it): the models fitted (or ``fitted``: the same settings' models of
    an earlier seed), the planners built, the trials listed and the ``config.json`` it
    records. Its warnings name the line that called ``run_task``, ``run_config`` or
    ``resume_run`` (``stacklevel=4``: this, the entry point's helper, the entry point)."""
    from datetime import datetime, timezone

    from beliefplan.experiment.models import check_unseen
    from beliefplan.planning import make
    from beliefplan.planning.setup import (
        DAMAGE_AWARE,
        SIMULATING,
        DecisionSetup,
        hidden_categories,
    )
    from beliefplan.properties import PROPERTIES
    from beliefplan.rewards import RewardTable
    from beliefplan.tasks import load_task

    dataset, perception, categories = config.dataset, config.perception, config.categories
    catalog = run_catalog(dataset, config.catalog)
    spec = load_task(config.task, catalog=catalog)
    if config.probe_damage is not None:
        spec = dataclasses.replace(spec, probe_damage=config.probe_damage)
    names = config.strategies
    unseen = check_unseen(config.unseen, catalog)
    steps = spec.max_steps if config.max_steps is None else config.max_steps
    rewards = config.rewards
    given_table = rewards if isinstance(rewards, RewardTable) else RewardTable.load(rewards)
    if given_table.seen_extent is not None:  # its file would not hold the one extent
        raise InvalidInputError(f"rewards: reward table {given_table.label} is read at one "
                                "object's extent (table.seeing); pass the table itself, and "
                                "the runner looks at each trial's object")
    if label is None:  # a resumed run keeps the label it recorded
        label = rewards_label(rewards)
    from beliefplan.sim.manipulation import TASK_ACTIONS

    for s in spec.all_subgoals:
        # fail now, not in a worker halfway through (the error names the table)
        for a in given_table.actions_for(s):
            if a not in TASK_ACTIONS:
                raise UnknownNameError("kitchen task action", a, TASK_ACTIONS)
    opts = config.planner_settings()
    # build once here, so that a bad option fails before the (long) training
    for s in names:
        make(s, given_table, **opts[s])

    fit_settings = {"dataset": None, "perception": None, "categories": None}
    if models is None:
        models = fitted if fitted is not None else fit_models(
            dataset, perception=perception, categories=categories, cache_dir=cache_dir,
            workers=workers, progress=progress, unseen=unseen, catalog=catalog)
        cfg = with_catalog(default_dataset(perception) if dataset is None else dataset,
                           catalog).resolved()
        fit_settings = {
            # the catalog is recorded apart (options.catalog), as its file's content
            "dataset": _jsonable(cfg.to_dict(), "dataset"),
            "perception": perception_settings(perception),
            "categories": _settings(categories, _DEFAULT_CATEGORIES, _CATEGORY_KEYS,
                                    "categories")}
    elif not isinstance(models, FittedModels):
        raise InvalidInputError(f"models must be FittedModels; got {type(models).__name__}")
    check_models_catalog(models, catalog)  # they must have seen the foods the trials meet
    if config.robot is not None:  # a robot asked for: the models must have learned its sensors
        check_models_robot(models, config.robot)
    from beliefplan.sim.robots import Robot

    run_robot = Robot.coerce(models.robot)
    leaked = [c for c in unseen if c in (given_table.learned_from or ())]
    if leaked:
        raise InvalidInputError(
            f"reward table {given_table.name!r} was learned from the outcomes of "
            f"{', '.join(leaked)}, which this run holds out; learn it without them "
            f"(beliefplan learn-rewards --unseen {','.join(unseen)})")
    # what the planners read: no column of a category held out or never seen in training
    trained = catalog.names(include_unseen=False)
    setup = DecisionSetup.build(given_table, models.perceiver, models.categories,
                                hidden=hidden_categories(catalog, unseen), prior=config.prior,
                                rule=config.rule)
    table = setup.table
    damage = None
    if spec.probe_damage == "spoils" and any(s in DAMAGE_AWARE for s in names):
        damage = _probe_damage(dataset, perception, catalog, unseen, table, models.robot,
                               workers=workers, cache_dir=cache_dir, progress=progress)
    build = {s: setup.planner_kwargs(s, opts[s], steps, spec.no_task_action, damage)
             for s in names}
    # recorded, so that a resumed run made before these settings existed is refused
    derived = {s: {k: build[s][k] for k in ("max_steps", "no_act_value")}
               for s in names if s in SIMULATING}
    if damage is not None:  # a resumed run must price its probes as the run did
        import hashlib

        from beliefplan.experiment.rundir import canonical

        digest = hashlib.sha256(canonical(damage).encode()).hexdigest()[:16]
        for s in names:
            if s in DAMAGE_AWARE:
                derived.setdefault(s, {})["probe_damage"] = digest
    planners = {s: make(s, table, **build[s]) for s in names}

    default_n = len(spec.base_trials(models.test_instances))
    n = default_n if config.trials is None else config.trials
    trial_list = make_trials(spec, n, seed, models.test_instances)
    if n < default_n and spec.trials is None and len(spec.subgoals) > 1:
        k = len(spec.subgoals)
        warnings.warn(
            f"task {spec.name!r} meets each object on its {k} subgoals in turn, so "
            f"{n} of its {default_n} trials cover only the first {-(-n // k)} of "
            f"{default_n // k} objects; leave trials out for one pass over all of them",
            UserWarning, stacklevel=4)
    # the trained foods the trials meet whose table column is missing or elsewhere
    met = [c for c in dict.fromkeys(t.category for t in trial_list)
           if c in trained and c not in unseen]
    interpolated, moved = _table_coverage(table, catalog, met)
    if interpolated:
        warnings.warn(
            f"reward table {given_table.label} has no column for "
            f"{', '.join(interpolated)} (catalog {catalog.source}): the planners interpolate "
            "its rewards from the table's nearest prototypes, as for an unseen category; "
            "'beliefplan learn-rewards --catalog FILE' learns a table that covers it",
            UserWarning, stacklevel=4)
    if moved:
        warnings.warn(
            f"reward table {given_table.label} places {', '.join(moved)} elsewhere than "
            f"catalog {catalog.source} labels it: the planners use the table's prototype",
            UserWarning, stacklevel=4)
    cats = models.categories
    try:
        plain_opts = {s: _jsonable(opts[s], f"planner_options.{s}") for s in names}
        config_error = None
    except InvalidInputError as exc:  # only a run directory needs them as JSON
        plain_opts, config_error = None, exc
    # the configuration as this seed's run resolved it: what a resume rebuilds and compares
    recorded = dataclasses.replace(config, task=spec, seed=seed, seeds=None, trials=n,
                                   max_steps=steps, rewards=given_table, unseen=tuple(unseen))
    try:
        settings = recorded.to_dict()
    except InvalidInputError as exc:
        settings, config_error = None, config_error or exc
    record = {
        "format": 1,
        "task": spec.name,
        "seed": seed,
        "trials": n,
        "strategies": list(names),
        "rewards": label,
        "max_steps": steps,
        "options": {
            "task_source": task_source(config.task, spec),
            "task_spec": spec_dict(spec),
            "rule": config.rule,
            "prior": config.prior,
            "planner_options": plain_opts,
            **({"derived_planner_options": _jsonable(derived, "planner_options")}
               if derived else {}),
            **fit_settings,
            "models_key": models.key,
            "kitchen_seed": int(models.kitchen_seed),
            "faults": config.faults.to_dict(),
            "unseen": list(unseen),
            # the categories the planners' table keeps (no held-out or unseen one)
            "planner_categories": list(table.categories),
            "oracle": config.oracle,
            # a user catalog as its canonical content (none: the built-in one, no key)
            **({"catalog": catalog.to_dict(), "interpolated_categories": interpolated}
               if not catalog.is_builtin else {}),
            # the robot of the data set and the trials (none: the Panda at noise 1)
            **({"robot": run_robot.to_dict()} if not run_robot.is_default else {}),
            # where a planner or perceiver of another package came from (none: no key)
            **({"plugins": plugins} if (plugins := plugin_record(
                names, fit_settings["perception"])) else {}),
        },
        "settings": settings,
        "settings_sha256": None if settings is None else settings_digest(settings),
        "versions": versions(),
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "properties": list(PROPERTIES),
        "components": {"means": cats.means.tolist(), "covs": cats.covs.tolist(),
                       "weights": setup.prior.weights.tolist(),
                       "actions": [str(a) for a in cats.actions]},
        "reward_table": given_table.to_dict(),
    }
    return PreparedRun(spec=spec, names=names, seed=seed, steps=steps, n=n, table=table,
                       planners=planners, prior_belief=setup.prior, models=models,
                       trial_list=trial_list, config=record, faults=config.faults,
                       config_error=config_error, best_table=given_table, unseen=unseen,
                       oracle=config.oracle, catalog=catalog,
                       interpolated=tuple(interpolated))
