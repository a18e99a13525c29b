"""The ``beliefplan`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

from beliefplan.errors import BeliefplanError
from beliefplan.experiment.execution import EXECUTION_BACKENDS
from beliefplan.experiment.models import PERCEPTION_BACKENDS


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


def _perception(args: argparse.Namespace) -> int:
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


def _run(args: argparse.Namespace) -> int:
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


def _report(args: argparse.Namespace) -> int:
    from beliefplan.reporting.report import write_report

    rep = write_report(args.dir, args.out)
    print(f"wrote {rep.path} with {len(rep.figures)} figures "
          f"({', '.join(f.name for f in rep.figures.values())}) in {rep.seconds:.1f} s")
    for note in rep.notes:
        print(f"note: {note}")
    return 0


def _calibrate(args: argparse.Namespace) -> int:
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


def _learn_rewards(args: argparse.Namespace) -> int:
    from beliefplan.experiment.outcomes import learn_rewards

    catalog = _catalog_file(args.catalog)
    unseen = _category_list(args.unseen, catalog)
    from beliefplan.experiment.outcomes import DEFAULT_PER_CATEGORY

    per = DEFAULT_PER_CATEGORY if args.per_category is None else args.per_category
    dataset, catalog = _conditions(args, None, catalog)
    table = learn_rewards(unseen=unseen, per_category=per, out=args.out, dataset=dataset,
                          workers=args.workers, cache_dir=args.cache_dir,
                          progress=not args.json, catalog=catalog, instance=args.instance)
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


def _multiplier(text: str) -> float:
    from beliefplan.errors import InvalidInputError
    from beliefplan.sim.robots import check_multiplier

    try:
        return check_multiplier("the multiplier", float(text))
    except (ValueError, InvalidInputError):
        raise argparse.ArgumentTypeError(
            f"expected a finite number in [0, 100]; got {text!r}") from None


def _add_conditions(parser: argparse.ArgumentParser) -> None:
    """The robot and the difficulty axis (``run``, ``perception``, ``learn-rewards``)."""
    from beliefplan.sim.robots import difficulty_names, robot_names

    parser.add_argument("--robot", choices=robot_names(), default=None,
                        help="whose sensors record the probes: panda (default, a Franka "
                             "Panda with joint-torque and wrist F/T sensors) or pr2 (the "
                             "paper's: efforts from motor currents, fingertip arrays); "
                             "cached under its own keys")
    parser.add_argument("--sensor-noise", type=_multiplier, default=None, metavar="X",
                        help="multiply every channel's noise std by X in [0, 100] "
                             "(default 1)")
    parser.add_argument("--variability", type=_multiplier, default=None, metavar="X",
                        help="multiply the foods' within-category spread (ripeness, "
                             "temperature, jitter, size) by X in [0, 100] (default 1)")
    parser.add_argument("--difficulty", choices=difficulty_names(), default=None,
                        help="a level of the difficulty axis: both multipliers at the "
                             "robot's value where one probe names the category about 90, "
                             "80 or 70 %% of the time (seed 0, by perception)")


def _unit(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number; got {text!r}") from None
    return value


def _perception_name(text: str) -> str:
    """``run --perception``: a built-in backend or an installed entry point's name."""
    from beliefplan.experiment.models import perception_backends

    known = perception_backends()
    if text not in known:
        raise argparse.ArgumentTypeError(
            f"unknown perception backend {text!r}; known: {', '.join(known)}")
    return text


def _strategy_list(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated strategy names (e.g. greedy,random); got {text!r}")
    return names


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer; got {text!r}"
                                         ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer; got {value}")
    return value


class _Renamed(argparse.Action):
    """An option whose later aliases are old names: using one warns (a FutureWarning,
    which the CLI prints as one line) and names the option that replaces it."""

    def __call__(self, parser, namespace, values, option_string=None):
        if option_string is not None and option_string != self.option_strings[0]:
            warnings.warn(f"{option_string} is deprecated: use {self.option_strings[0]} "
                          "(--backend names the perceiver in one command and the executor "
                          "in another)", FutureWarning, stacklevel=2)
        setattr(namespace, self.dest, values)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer; got {value}")
    return value


def _family(text: str) -> str:
    from beliefplan.errors import BeliefplanError
    from beliefplan.perception.families import parse_families

    if text == "auto":
        return text
    try:
        return "+".join(parse_families(text))
    except BeliefplanError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _kernel_list(text: str) -> tuple[str, ...]:
    from beliefplan.perception.svr import KERNELS

    names = tuple(k.strip() for k in text.split(",") if k.strip())
    bad = [k for k in names if k not in KERNELS]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"unknown kernel {bad[0] if bad else text!r}; known: {', '.join(KERNELS)}")
    return names


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    parser = argparse.ArgumentParser(
        prog="beliefplan",
        description="Belief-space manipulation planning with haptic perception of food.")
    sub = parser.add_subparsers(dest="command", required=True)
    perc = sub.add_parser(
        "perception",
        help="probe food in the simulated kitchen and print Table II (NRMSE of nu-SVR "
             "property regression per action, kernel and feature set), the observations' "
             "ellipsoid coverage and the features the default model reads")
    perc.add_argument("--json", action="store_true", help="print the table as JSON only")
    perc.add_argument("--perception", "--backend", dest="perception",
                      choices=PERCEPTION_BACKENDS, default="svr", action=_Renamed,
                      help="the perception backend, as under 'beliefplan run' (--backend: "
                           "the older name, deprecated). svr: Table II of the nu-SVR (linear "
                           "and RBF rows, several "
                           "minutes); group-vae, latent-filter: the latent content's property "
                           "MSE, spread and ellipsoid coverage probe by probe (trains and "
                           "caches the model, minutes on the CPU)")
    perc.add_argument("--labels", choices=("category", "instance"), default=None,
                      help="score against each instance's category label (the paper's, "
                           "default) or its own true properties (svr backend only)")
    perc.add_argument("--kernels", type=_kernel_list, default=("linear", "rbf"),
                      help="comma-separated nu-SVR kernels of the Table II rows (default: "
                           "linear,rbf; svr backend only)")
    perc.add_argument("--probes", type=_positive_int, default=None,
                      help="probes in the data set (default: 941 for svr, 4 per instance "
                           "for the latent backends)")
    perc.add_argument("--instances", type=_positive_int, default=355, help="object instances")
    perc.add_argument("--seed", type=int, default=0)
    perc.add_argument("--workers", type=_positive_int, default=None,
                      help="processes for probing and fitting (default: all cores)")
    perc.add_argument("--cache-dir", default=None,
                      help="data-set cache (default: $BELIEFPLAN_CACHE or ~/.cache/beliefplan)")
    perc.add_argument("--no-cache", action="store_true", help="always regenerate the data set")
    perc.add_argument("--catalog", metavar="FILE", default=None,
                      help="a catalog file of your own foods (added to or replacing built-in "
                           "categories; format in docs/your-robot.md), probed with the rest")
    perc.add_argument("--recordings", metavar="FOLDER", default=None,
                      help="a lab's own recordings (labels.csv and probe files, layout in "
                           "docs/your-robot.md): fit the nu-SVR to them and report each "
                           "property's error in its units against the training mean, the "
                           "features and kernel chosen and the ellipsoid coverage, instead "
                           "of probing the kitchen")
    perc.add_argument("--test", metavar="FOLDER", default=None,
                      help="with --recordings: held-out recordings (other objects) to score "
                           "on; default: nested grouped cross-validation")
    perc.add_argument("--outer-folds", type=_positive_int, default=None, metavar="K",
                      help="with --recordings and no --test: outer folds of the nested "
                           "cross-validation (default 5)")
    perc.add_argument("--kernel", choices=("auto", "rbf", "linear"), default=None,
                      help="with --recordings: the nu-SVR kernel (default auto: linear or "
                           "RBF per property by grouped CV)")
    perc.add_argument("--feature-family", type=_family, default=None, metavar="NAME",
                      help="with --recordings: spectra, time, frequency, cross, catch22 or a "
                           "'+'-joined combination (default auto: chosen per property by "
                           "grouped CV)")
    _add_conditions(perc)
    perc.set_defaults(func=_perception)

    run = sub.add_parser(
        "run",
        help="run a task (food, salad or a spec file) with several strategies in the "
             "simulated kitchen and print the paper-like tables")
    run.add_argument("task", nargs="?", default=None,
                     help="a built-in task (food, salad) or the path of a task spec "
                          "(optional with --resume)")
    run.add_argument("--strategies", type=_strategy_list, default=None,
                     help="comma-separated planners (default: greedy,svr-nn,random): built "
                          "in, or 'beliefplan.planners' entry points of installed packages")
    run.add_argument("--trials", type=_positive_int, default=None,
                     help="subgoal trials per strategy (default: the task's own number)")
    seeding = run.add_mutually_exclusive_group()
    seeding.add_argument("--seed", type=_seed, default=None,
                         help="run seed (default: 0, the development seed)")
    seeding.add_argument("--seeds", default=None, metavar="A-B",
                         help="run once per seed and pool the trials: a range A-B or a "
                              "comma list (the evaluation protocol: --seeds 1-10)")
    run.add_argument("--catalog", metavar="FILE", default=None,
                     help="a catalog file of your own foods (new categories by their "
                          "property values or orderings, or replaced built-in ones; format "
                          "in docs/your-robot.md): the data set, models, task and kitchen use "
                          "it, cached under their own keys")
    run.add_argument("--unseen", default=None, metavar="CAT[,CAT...]",
                     help="hold these training categories out of the data, the perceiver, "
                          "the haptic categories and the planners' table (refitted and "
                          "cached under their own key); their objects stay in the task")
    run.add_argument("--no-oracle", action="store_true",
                     help="skip the clairvoyant bound (every task action on a fresh copy "
                          "of each object; about a fifth of the kitchen time)")
    run.add_argument("--rewards", default=None,
                     help="reward table: a built-in name (expert) or a JSON file")
    run.add_argument("--json", action="store_true",
                     help="print the result as JSON only (no progress bars)")
    run.add_argument("--workers", type=_positive_int, default=None,
                     help="processes for probing, fitting and trials (default: all cores)")
    run.add_argument("--cache-dir", default=None,
                     help="data-set and model cache (default: $BELIEFPLAN_CACHE or "
                          "~/.cache/beliefplan)")
    where = run.add_mutually_exclusive_group()
    where.add_argument("--out", metavar="DIR", default=None,
                       help="run directory: config, one record per trial, summary (default: "
                            "beliefplan-runs/<task>-seed<S>-<UTC time>)")
    where.add_argument("--resume", metavar="DIR", default=None,
                       help="continue the interrupted run in DIR (its config decides the "
                            "task and options; the summary equals an uninterrupted run's)")
    run.add_argument("--perception", type=_perception_name, default=None, metavar="NAME",
                     help=f"perception backend (default: svr, the paper's nu-SVR): "
                          f"{', '.join(PERCEPTION_BACKENDS)}, or a 'beliefplan.perceivers' "
                          "entry point of an installed package")
    run.add_argument("--executor", "--backend", dest="executor", choices=EXECUTION_BACKENDS,
                     default="local", action=_Renamed,
                     help="trials on local processes or on Ray (extra: beliefplan[ray]); "
                          "--backend: the older name, deprecated")
    run.add_argument("--labels", choices=("category", "instance"), default=None,
                     help="what the nu-SVR learns to estimate: each instance's category "
                          "label (the paper's, default) or the instance's own properties "
                          "(its ripeness; pair with a table from 'learn-rewards --instance')")
    run.add_argument("--probe-damage", choices=("reaches", "spoils"), default=None,
                     help="a cut or split an earlier probe already did (the object torn "
                          "apart): reaches the subgoal (the built-in tasks' rule) or spoils "
                          "the trial (overrides the task's probe_damage)")
    _add_conditions(run)
    run.set_defaults(func=_run)

    rep = sub.add_parser(
        "report",
        help="render a run directory's figures (PNG) and a Markdown report linking them")
    rep.add_argument("dir", help="a run directory written by 'beliefplan run'")
    rep.add_argument("--out", default=None,
                     help="where to write the report (default: DIR/report)")
    rep.set_defaults(func=_report)

    cal = sub.add_parser(
        "calibrate",
        help="fit the info rewards by a quadratic program so that greedy probes exactly "
             "when acting now risks failure; writes a table for --rewards")
    cal.add_argument("--out", required=True, help="the reward table file to write (JSON)")
    cal.add_argument("--rewards", default="expert",
                     help="the starting table: a built-in name (expert) or a JSON file")
    cal.add_argument("--threshold", type=_unit, default=0.2,
                     help="failure risk above which the robot must probe first (0-1)")
    cal.add_argument("--margin", type=_unit, default=0.05,
                     help="required gap between info and task rewards")
    cal.add_argument("--strict", action="store_true",
                     help="no slack: fail, naming the condition, when one cannot hold")
    cal.add_argument("--json", action="store_true", help="print the figures as JSON only")
    cal.add_argument("--workers", type=_positive_int, default=None)
    cal.add_argument("--cache-dir", default=None)
    cal.set_defaults(func=_calibrate)

    learn = sub.add_parser(
        "learn-rewards",
        help="execute every task action on training instances in the kitchen, fit an "
             "outcome model per action over property space and write a reward table for "
             "--rewards (no expert)")
    learn.add_argument("--out", required=True, help="the reward table file to write (JSON)")
    learn.add_argument("--unseen", default=None, metavar="CAT[,CAT...]",
                       help="training categories to hold out (no executions, no column)")
    learn.add_argument("--catalog", metavar="FILE", default=None,
                       help="a catalog file of your own foods: they are executed too and get "
                            "columns at their labels")
    learn.add_argument("--per-category", type=_positive_int, default=None,
                       help="training instances per category (default: 8)")
    learn.add_argument("--instance", action="store_true",
                       help="keep the outcome models in the table: task rewards are read at "
                            "each belief sample (an instance's own properties with "
                            "--labels instance), not interpolated from the categories")
    learn.add_argument("--json", action="store_true", help="print what was written as JSON")
    learn.add_argument("--workers", type=_positive_int, default=None)
    learn.add_argument("--cache-dir", default=None)
    _add_conditions(learn)
    learn.set_defaults(func=_learn_rewards)
    return parser


class _Interrupted(KeyboardInterrupt):
    """An interrupted run, with the line to print."""


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    kind = "" if category is UserWarning else f" ({category.__name__})"
    print(f"beliefplan: warning{kind}: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    try:
        with warnings.catch_warnings():
            # one line each, always on stderr (with --json too: stdout holds only the JSON),
            # so a cache that cannot be written or a dropped record is never hidden; the
            # parser's own (a deprecated option) too
            warnings.showwarning = _warning_line
            args = build_parser().parse_args(argv)
            return args.func(args)
    except BeliefplanError as exc:
        print(f"beliefplan: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        msg = str(exc) if isinstance(exc, _Interrupted) else "interrupted"
        print(f"beliefplan: {msg}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
