"""What each ``beliefplan`` subcommand does with its parsed arguments.

:mod:`beliefplan.cli` builds the parser and maps each subcommand to one function here; each
returns the exit status. The work itself is the package's (``run_task``, ``fit_models``,
``perception_table``, ...): these functions translate flags into its arguments and its
results into lines or JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from beliefplan.errors import BeliefplanError

__all__ = ["bank", "calibrate", "learn_rewards", "perception", "report", "run"]


class _Interrupted(KeyboardInterrupt):
    """An interrupted run, with the line to print."""


def _lab_perception(args: argparse.Namespace) -> int:
    """``perception --recordings FOLDER``: the perceiver on a lab's own recordings."""
    from beliefplan.errors import InvalidInputError
    from beliefplan.io import load_recordings
    from beliefplan.perception.lab_report import format_lab_report, lab_report

    if args.perception != "svr":
        raise InvalidInputError("--recordings fits the svr backend only; drop --perception")
    train = load_recordings(args.recordings)
    test = None if args.test is None else load_recordings(args.test, train.properties)
    kw = {"kernel": args.kernel or "auto", "feature_family": args.feature_family or "auto",
          "n_jobs": args.workers or None}
    rep = lab_report(train, test, outer_folds=args.outer_folds or 5, **kw)
    print(json.dumps(rep) if args.json else format_lab_report(rep))
    return 0


def perception(args: argparse.Namespace) -> int:
    from beliefplan.data.dataset import DatasetConfig, load_or_generate
    from beliefplan.experiment.models import LATENT_PROBES_PER_INSTANCE
    from beliefplan.perception.evaluate import format_table, perception_table

    if args.recordings is not None:
        if args.labels is not None:
            from beliefplan.errors import InvalidInputError

            raise InvalidInputError("--labels applies to the kitchen's data set; a lab's "
                                    "recordings carry their own labels (drop --labels)")
        return _lab_perception(args)
    if args.labels is not None and args.perception != "svr":
        from beliefplan.errors import InvalidInputError

        raise InvalidInputError(f"--labels applies to the svr backend; got --perception "
                                f"{args.perception}")
    lab_only = [flag for flag, value in (("--test", args.test), ("--kernel", args.kernel),
                                         ("--feature-family", args.feature_family),
                                         ("--outer-folds", args.outer_folds))
                if value is not None]
    if lab_only:
        from beliefplan.errors import InvalidInputError

        raise InvalidInputError(f"{lab_only[0]} needs --recordings (a lab's own recordings); "
                                "for the kitchen's Table II rows use --kernels")
    probes = args.probes
    if probes is None:  # the backend's default data set, for this many instances
        probes = (DatasetConfig().n_probes if args.perception == "svr"
                  else LATENT_PROBES_PER_INSTANCE * args.instances)
    cfg = DatasetConfig(n_probes=probes, n_instances=args.instances, seed=args.seed,
                        catalog=_catalog_file(args.catalog))
    cfg = _conditions(args, cfg)[0]
    if args.perception != "svr":
        return _latent_perception(args, cfg)
    quiet = args.json
    if args.no_cache:
        from beliefplan.data.dataset import generate

        ds = generate(cfg, workers=args.workers, progress=not quiet)
    else:
        ds = load_or_generate(cfg, cache_dir=args.cache_dir, workers=args.workers,
                              progress=not quiet)
    train, test = ds.subset(ds.train), ds.subset(~ds.train)
    import os

    instance = args.labels == "instance"  # each instance's own properties
    result = perception_table(train.recordings, train.y_true if instance else train.y,
                              train.groups, test.recordings,
                              test.y_true if instance else test.y,
                              kernels=args.kernels, n_jobs=args.workers or os.cpu_count())
    if args.json:
        print(json.dumps(result))
    else:
        print(format_table(result))
        print(f"({ds.n_instances} object instances; NRMSE over all six properties)")
    return 0


def _latent_perception(args: argparse.Namespace, cfg) -> int:
    from beliefplan.errors import InvalidInputError
    from beliefplan.reporting.latent import format_report, latent_report

    if args.no_cache:
        raise InvalidInputError("--no-cache applies to the svr backend only (latent models are "
                     "trained once and cached)")
    rep = latent_report(args.perception, dataset=cfg, cache_dir=args.cache_dir,
                        workers=args.workers, progress=not args.json)
    print(json.dumps(rep) if args.json else format_report(rep))
    return 0


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from beliefplan.errors import InvalidInputError
    from beliefplan.experiment.rundir import default_run_dir
    from beliefplan.experiment.runner import resume_run, run_task

    common = dict(workers=args.workers, progress=not args.json, cache_dir=args.cache_dir,
                  executor=args.executor)
    if args.perception is not None:
        if args.resume is not None:
            raise InvalidInputError("--perception cannot change a recorded run; drop it "
                                    "with --resume")
        common["perception"] = args.perception
    if args.labels is not None:
        if args.resume is not None:
            raise InvalidInputError("--labels cannot change a recorded run; drop it with "
                                    "--resume")
        if common.get("perception", "svr") != "svr":
            raise InvalidInputError(f"--labels applies to the svr backend; got --perception "
                                    f"{common['perception']}")
        common["perception"] = {"labels": args.labels}
    if args.resume is None and args.task is None:
        raise InvalidInputError("run needs a task (food, salad or a spec file) or --resume DIR")
    if args.resume is not None and (args.seeds is not None or args.unseen is not None
                                    or args.catalog is not None or _has_conditions(args)
                                    or args.probe_damage is not None):
        raise InvalidInputError("--seeds, --unseen, --catalog, --robot, --sensor-noise, "
                                "--variability, --difficulty and --probe-damage cannot "
                                "change a recorded run; drop them with --resume")
    seeds = _seed_list(args.seeds)
    catalog = _catalog_file(args.catalog)
    unseen = _category_list(args.unseen, catalog)
    seed = (0 if args.seed is None and args.resume is None and seeds is None
            else args.seed)
    label = seed if seeds is None else _seed_label(seeds)
    out = args.resume or args.out or default_run_dir(args.task, label)
    try:
        if args.resume is not None:
            # what the command line names besides --resume must agree with the recorded run
            result = resume_run(out, task=args.task, seed=seed, trials=args.trials,
                                strategies=args.strategies, rewards=args.rewards, **common)
        else:
            result = run_task(args.task, strategies=args.strategies, trials=args.trials,
                              seed=seed, seeds=seeds, rewards=args.rewards, out=out,
                              unseen=unseen, oracle=not args.no_oracle, catalog=catalog,
                              robot=args.robot, sensor_noise=args.sensor_noise,
                              variability=args.variability, difficulty=args.difficulty,
                              probe_damage=args.probe_damage, **common)
    except KeyboardInterrupt:
        if (Path(out) / "config.json").exists():
            raise _Interrupted(f"interrupted; continue with: beliefplan run --resume {out}"
                               ) from None
        raise
    if args.json:
        print(json.dumps(result.to_dict()))
        print(f"beliefplan: run directory: {out}", file=sys.stderr)
    else:
        print(result)
    return 0


def _seed_label(seeds: list[int]) -> str:
    """``1-10`` for consecutive seeds (a run directory's name), else ``1_3_7``."""
    if len(seeds) > 1 and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return "_".join(str(s) for s in seeds)


def _seed_list(text: str | None) -> list[int] | None:
    """``--seeds``, checked here so that a bad value fails with one line naming it."""
    from beliefplan.errors import InvalidInputError
    from beliefplan.experiment.runner import parse_seeds

    if text is None:
        return None
    try:
        return parse_seeds(text)
    except InvalidInputError as exc:
        raise InvalidInputError(f"--seeds {text!r}: {str(exc).removeprefix('seeds: ')}"
                                ) from None


def _category_list(text: str | None, catalog=None) -> list[str] | None:
    """``--unseen``, checked before any training (against ``--catalog``'s categories)."""
    from beliefplan.errors import InvalidInputError
    from beliefplan.experiment.models import check_unseen

    if text is None:
        return None
    try:
        return list(check_unseen(text, catalog))
    except BeliefplanError as exc:  # an unknown name, too
        raise InvalidInputError(f"--unseen {text!r}: {exc}") from None


def _catalog_file(path: str | None):
    """``--catalog FILE``, read once (its errors name the file and the field)."""
    if path is None:
        return None
    from beliefplan.sim.food.catalogs import Catalog

    return Catalog.load(path)


def report(args: argparse.Namespace) -> int:
    from beliefplan.reporting.report import write_report

    rep = write_report(args.dir, args.out)
    print(f"wrote {rep.path} with {len(rep.figures)} figures "
          f"({', '.join(f.name for f in rep.figures.values())}) in {rep.seconds:.1f} s")
    for note in rep.notes:
        print(f"note: {note}")
    return 0


def calibrate(args: argparse.Namespace) -> int:
    from beliefplan.errors import InvalidInputError
    from beliefplan.experiment.calibration import calibrate_rewards

    out = Path(args.out)
    if out.is_dir() or not out.parent.is_dir():
        raise InvalidInputError(f"--out {out}: need a file path in an existing directory")

    cal = calibrate_rewards(args.rewards, threshold=args.threshold, margin=args.margin,
                            strict=args.strict, cache_dir=args.cache_dir, workers=args.workers)
    path = cal.save(args.out)
    info = {"out": str(path), "probe_needed_share": float(cal.probe_needed.mean()),
            "agreement_before": cal.agreement_before, "agreement": cal.agreement,
            "max_slack": cal.max_slack}
    if args.json:
        print(json.dumps(info))
    else:
        print(f"wrote {path}: greedy probes when it should on {cal.agreement:.1%} of the "
              f"calibration beliefs and subgoals (before: {cal.agreement_before:.1%}; "
              f"{info['probe_needed_share']:.1%} need a probe; largest margin shortfall "
              f"{cal.max_slack:.3f}); use it with --rewards {path}")
    return 0


def learn_rewards(args: argparse.Namespace) -> int:
    from beliefplan.experiment.outcomes import learn_rewards

    catalog = _catalog_file(args.catalog)
    unseen = _category_list(args.unseen, catalog)
    from beliefplan.experiment.outcomes import DEFAULT_PER_CATEGORY

    per = DEFAULT_PER_CATEGORY if args.per_category is None else args.per_category
    dataset, catalog = _conditions(args, None, catalog)
    table = learn_rewards(unseen=unseen, per_category=per, out=args.out, dataset=dataset,
                          workers=args.workers, cache_dir=args.cache_dir,
                          progress=not args.json, catalog=catalog, instance=args.instance,
                          extent=args.extent)
    info = {"out": str(Path(args.out)), "categories": list(table.categories),
            "unseen": unseen or [],
            **({"catalog": args.catalog} if catalog is not None else {})}
    if args.json:
        print(json.dumps(info))
    else:
        print(f"wrote {args.out}: rewards of {len(table.actions)} actions on "
              f"{len(table.categories)} training categories, learned from the kitchen's "
              f"outcomes; use it with --rewards {args.out}")
    return 0


def bank(args: argparse.Namespace) -> int:
    from beliefplan.data.dataset import cache_dir_of
    from beliefplan.experiment import bank as banks
    from beliefplan.experiment.models import fit_models

    # the counts are checked before the models are fitted: nothing runs on a bad flag
    instances, repeats, steps = banks.check_counts(
        banks.DEFAULT_INSTANCES if args.instances is None else args.instances,
        banks.DEFAULT_REPEATS if args.repeats is None else args.repeats,
        banks.DEFAULT_STEPS if args.steps is None else args.steps)
    catalog = _catalog_file(args.catalog)
    dataset, catalog = _conditions(args, None, catalog)
    models = fit_models(dataset, cache_dir=args.cache_dir, workers=args.workers,
                        progress=not args.json, catalog=catalog)
    got = banks.load_or_build_bank(
        models, instances=instances, repeats=repeats, steps=steps, seed=args.seed,
        catalog=catalog, cache_dir=args.cache_dir, workers=args.workers,
        executor=args.executor, progress=not args.json)
    path = cache_dir_of(args.cache_dir) / f"bank-{got.meta['key']}"
    n_train, n_test = len(got.indices("train")), len(got.indices("test"))
    info = {"key": got.meta["key"], "path": str(path), "train": n_train, "test": n_test,
            "repeats": got.repeats, "steps": got.meta["steps"],
            "sequences": len(got.sequences), "robot": got.meta["robot"],
            "bytes": got.nbytes}
    if args.json:
        print(json.dumps(info))
    else:
        print(f"probe bank {info['key']}: {n_train} training and {n_test} test instances, "
              f"{info['sequences']} probe sequences x {info['repeats']} noise repeats each "
              f"and every task action after them ({info['bytes'] / 1e6:.1f} MB) at {path}; "
              f"use it with FoodProbeEnv(mode='bank', bank='{path}')")
    return 0


def _conditions(args: argparse.Namespace, dataset, catalog=None):
    """``--robot``, ``--sensor-noise``, ``--variability`` and ``--difficulty`` applied to a
    data set (:func:`~beliefplan.experiment.models.with_conditions`): (data set, catalog);
    the catalog stays as given when none is set."""
    from beliefplan.experiment.models import with_conditions

    if not _has_conditions(args):
        return dataset, catalog
    return with_conditions(dataset, catalog=catalog, robot=args.robot,
                           sensor_noise=args.sensor_noise, variability=args.variability,
                           difficulty=args.difficulty)


def _has_conditions(args: argparse.Namespace) -> bool:
    return any(getattr(args, k, None) is not None
               for k in ("robot", "sensor_noise", "variability", "difficulty"))
