"""The ``beliefplan`` command line."""

from __future__ import annotations

import argparse
import sys
import warnings

from beliefplan import commands
from beliefplan.errors import BeliefplanError
from beliefplan.experiment.execution import EXECUTION_BACKENDS
from beliefplan.experiment.models import PERCEPTION_BACKENDS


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
    """``run --perception``: a built-in backend, one a script registered before calling
    :func:`main`, or an installed entry point's name."""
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


def _count(text: str) -> int:
    """A non-negative integer."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer; got {text!r}") \
            from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer; got {text!r}")
    return value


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
    perc.add_argument("--kernel", choices=("auto", "rbf", "linear", "ridge"), default=None,
                      help="with --recordings: the model (default auto: a linear or RBF "
                           "nu-SVR or a ridge per property by grouped CV)")
    perc.add_argument("--feature-family", type=_family, default=None, metavar="NAME",
                      help="with --recordings: spectra, time, frequency, cross, catch22 or a "
                           "'+'-joined combination (default auto: chosen per property by "
                           "grouped CV)")
    _add_conditions(perc)
    perc.set_defaults(func=commands.perception)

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
                          "entry point of an installed package (or a name that a script "
                          "calling beliefplan.cli.main registered)")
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
    run.set_defaults(func=commands.run)

    rep = sub.add_parser(
        "report",
        help="render a run directory's figures (PNG) and a Markdown report linking them")
    rep.add_argument("dir", help="a run directory written by 'beliefplan run'")
    rep.add_argument("--out", default=None,
                     help="where to write the report (default: DIR/report)")
    rep.set_defaults(func=commands.report)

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
    cal.set_defaults(func=commands.calibrate)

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
    learn.add_argument("--extent", action="store_true",
                       help="with --instance: the outcome models also read the object's "
                            "extent as a camera measures it before the first probe (widths "
                            "and height, which decide whether a grasp fits)")
    learn.add_argument("--json", action="store_true", help="print what was written as JSON")
    learn.add_argument("--workers", type=_positive_int, default=None)
    learn.add_argument("--cache-dir", default=None)
    _add_conditions(learn)
    learn.set_defaults(func=commands.learn_rewards)
    bank = sub.add_parser(
        "bank",
        help="simulate every probe sequence of a food split once (sensed --repeats times) "
             "and every task action's outcome after it, for the Gymnasium environment's "
             "mode='bank' (cached)")
    bank.add_argument("--instances", type=_count, default=None,
                      help="training-split instances, new ones of the training categories "
                           "(default: 99); the test split is the data set's held-out "
                           "instances")
    bank.add_argument("--repeats", type=_positive_int, default=None,
                      help="sensor-noise draws of every probe (default: 4)")
    bank.add_argument("--steps", type=_positive_int, default=None,
                      help="actions per episode served, 2-6 (default: 3, the food task's)")
    bank.add_argument("--seed", type=_count, default=0,
                      help="draws the training instances and the probes' noise")
    bank.add_argument("--catalog", metavar="FILE", default=None,
                      help="a catalog file of your own foods (the models' catalog)")
    bank.add_argument("--workers", type=_positive_int, default=None)
    bank.add_argument("--executor", choices=EXECUTION_BACKENDS, default="local",
                      help="where the instances are simulated: local processes or Ray actors")
    bank.add_argument("--cache-dir", default=None)
    bank.add_argument("--json", action="store_true", help="print what was built as JSON")
    _add_conditions(bank)
    bank.set_defaults(func=commands.bank)
    return parser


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
        msg = str(exc) if isinstance(exc, commands._Interrupted) else "interrupted"
        print(f"beliefplan: {msg}", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
