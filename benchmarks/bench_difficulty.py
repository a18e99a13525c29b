"""The difficulty axis read in perception's terms, per robot and setting.

For every robot and (sensor noise, variability) setting, the default perceiver is fitted on
the data set of the development seed 0 (or ``--dataset-seed``) probed under that setting,
and scored on its held-out instances: the held-out NRMSE per action (Table II's default
row), how often one probe's nearest prototype (the eleven training categories' expert
labels) names the object's category (SVR-NN's rule, on every held-out probe of the data
set), and the observations' 50 / 90 % ellipsoid coverage. ``find`` searches, per robot,
the variability (sensor noise scaled with it) at which one probe names the category 90, 80
and 70 % of the time (a grid, then interpolation in log s and secant steps, every point
measured): the axis levels ``d90``, ``d80``, ``d70``.

    python benchmarks/bench_difficulty.py perception [--robots panda,pr2]
        [--settings 1:1,1:3] [--workers 2] [--json]
    python benchmarks/bench_difficulty.py find [--robots panda] [--targets 0.9,0.8,0.7]
        [--grid 2,3,4.5,6.5] [--save points.jsonl]
    python benchmarks/bench_difficulty.py pr2 [--effort-errors 0.003,0.01,0.03]
        [--kernels linear]

    python benchmarks/bench_difficulty.py planners [--robots panda,pr2]
        [--levels d1,d90,d80,d70] [--tasks salad,food] [--seeds 1-10]
        [--strategies greedy,greedy-1probe,greedy-safe,svr-nn,random,mc,mc-safe] [--out DIR]
        [--append STORED.json] [--outcomes category|instance|instance-extent]
        [--planner-options JSON]

``planners`` runs the tasks at each robot and level (``d1``: both multipliers at 1) on the
evaluation seeds under the task rule ``probe_damage="spoils"`` (a cut or split a probe
already did fails; see the protocol page), with the oracle, and prints every strategy's
success and failure with Wilson intervals, the oracle's bounds and the paired tests. With
``--out DIR`` each run keeps a run directory (``DIR/<robot>-<level>-<task>``) and a run
interrupted or cut short by a session resumes from it. ``--outcomes instance`` plans over
each instance rather than its category: the nu-SVR learns the instances' own properties
(``labels="instance"``, with the feature families of :data:`INSTANCE_FAMILIES`) and the
reward table is learned from the level's kitchen with its outcome models kept
(``learn_rewards(per_category=INSTANCE_PER_CATEGORY, instance=True)``); its runs are stored
beside the category runs, under ``"outcomes": "instance"``. ``--outcomes instance-extent``
is the same with outcome models that also read what the camera measured of each object
before the first probe (``learn_rewards(..., extent=True)``: its widths and height, which
decide whether a grasp fits and which no property holds), stored under
``"outcomes": "instance-extent"``.

``pair`` pairs two finished sweeps' run directories trial by trial (the same seeds and
trials, e.g. the category and the instance runs of one level and task): for each strategy
both ran, its successes and failures under each and the exact McNemar test of each.

    python benchmarks/bench_difficulty.py pair --runs sweep/panda-d80-food,\
        sweep/panda-d80-food-instance [--json]

``failures`` reads finished run directories and counts each strategy's failures by the
kitchen's reason (its figures left out: "too wide for the gripper") and the object's
category, which is how the robots page explains what a planner still gets wrong.

    python benchmarks/bench_difficulty.py failures --runs sweep/panda-d80-food-instance \
        [--strategies mc-safe] [--json]

``pr2`` is the calibration of the PR2 profile's one unknown number, the error of its
current-based effort estimates (:data:`beliefplan.sim.robots.PR2_EFFORT_ERROR`): for each
candidate, Table II (``beliefplan perception``'s rows, the linear nu-SVR by default) on the
data set of seed 0 recorded by the PR2, and its distance to the paper's Table II, row by row
and over all 28 cells. No planner runs: the choice is made against perception only.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from beliefplan.data.dataset import DatasetConfig, load_or_generate
from beliefplan.experiment.models import fit_models
from beliefplan.perception.evaluate import category_naming, nrmse, observation_coverage
from beliefplan.sim.food.catalogs import Catalog

#: ``--outcomes instance``: the feature families the instance-labelled nu-SVR searches
#: (chosen on seed 0 by perception alone: with them the held-out NRMSE against the
#: instances' own properties at d80 falls from .117 to .088, and the outcome models read at
#: one probe's estimate rank the instances' outcomes with AUC .90-.996 instead of .78-.98).
INSTANCE_FAMILIES = ("spectra", "time", "frequency")
#: Training instances per category the instance outcome models are fitted on.
INSTANCE_PER_CATEGORY = 20
#: ``planners``' strategies unless ``--strategies`` names others.
SWEEP_STRATEGIES = "greedy,greedy-1probe,greedy-safe,svr-nn,random,mc,mc-safe"


def _saved(path) -> dict:
    """Rows a ``--save`` file holds, by (robot, noise, variability, seed)."""
    from pathlib import Path

    if path is None or not Path(path).exists():
        return {}
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    return {(r["robot"], r["sensor_noise"], r["variability"], r["dataset_seed"]): r
            for r in rows}


def perception_at(robot: str, noise: float, variability: float, *, seed: int = 0,
                  workers=None, cache_dir=None, save=None) -> dict:
    """Perception figures of one setting (see the module docstring); with ``save`` (a
    JSON-lines path) a setting measured before is read back and a new one appended."""
    done = _saved(save).get((robot, float(noise), float(variability), seed))
    if done is not None:
        return done
    row = _measure(robot, noise, variability, seed=seed, workers=workers,
                   cache_dir=cache_dir)
    if save is not None:
        with open(save, "a") as f:
            f.write(json.dumps(row) + "\n")
    return row


def _measure(robot: str, noise: float, variability: float, *, seed: int, workers,
             cache_dir) -> dict:
    cfg = DatasetConfig(seed=seed, robot=robot, sensor_noise=noise, variability=variability)
    models = fit_models(cfg, workers=workers, progress=False, cache_dir=cache_dir)
    ds = load_or_generate(cfg, cache_dir=cache_dir, workers=workers, progress=False)
    test = ds.subset(~ds.train)
    perceiver = models.perceiver
    est = perceiver.predict(test.recordings)
    actions = np.array([r.action for r in test.recordings])
    catalog = Catalog.builtin()
    trained = catalog.names(include_unseen=False)
    naming = category_naming(est, test.categories, catalog.label_matrix(trained), trained,
                             actions)
    cover = observation_coverage(perceiver, test.recordings, test.y)["pooled"]
    per_action = {a: nrmse(test.y[actions == a], est[actions == a])
                  for a in sorted(set(actions.tolist()))}
    return {"robot": robot, "sensor_noise": float(noise), "variability": float(variability),
            "dataset_seed": seed, "nrmse": per_action, "best_nrmse": min(per_action.values()),
            "naming": naming, "coverage": {"0.5": cover["0.5"], "0.9": cover["0.9"]}}


#: Gemici & Saxena's Table II (linear nu-SVR), NRMSE per feature set and action.
PAPER_TABLE_II = {
    "C": {"pierce": .17, "split": .14, "bend": .15, "cut": .19},
    "E": {"pierce": .14, "split": .13, "bend": .13, "cut": .18},
    "D": {"pierce": .11, "split": .11, "bend": .07, "cut": .09},
    "C+E": {"pierce": .11, "split": .10, "bend": .09, "cut": .14},
    "C+D": {"pierce": .09, "split": .05, "bend": .06, "cut": .09},
    "E+D": {"pierce": .09, "split": .08, "bend": .09, "cut": .11},
    "C+E+D": {"pierce": .06, "split": .06, "bend": .09, "cut": .09},
}


def table_distance(actions: dict) -> dict:
    """Our Table II (``perception_table``'s ``actions``) against the paper's linear rows:
    per row the mean signed difference, and the RMS difference over all cells."""
    rows, cells = {}, []
    for row, paper in PAPER_TABLE_II.items():
        diff = [actions[a][row] - v for a, v in paper.items() if row in actions.get(a, {})]
        if diff:
            rows[row] = float(np.mean(diff))
            cells += diff
    return {"rows": rows, "rms": float(np.sqrt(np.mean(np.square(cells))))}


def pr2_table(effort_error: float, kernels, *, seed: int, workers, cache_root) -> dict:
    """Table II on seed 0's data set recorded by a PR2 with this effort error."""
    import os
    from pathlib import Path

    from beliefplan.perception.evaluate import perception_table
    from beliefplan.sim import robots

    saved = robots.PROFILES["pr2"]
    # the constant is not in the cache key: each candidate gets a cache of its own
    cache = Path(cache_root) / f"pr2-effort-{effort_error:g}"
    robots.PROFILES["pr2"] = robots.pr2_profile(effort_error)
    try:
        ds = load_or_generate(DatasetConfig(seed=seed, robot="pr2"), cache_dir=cache,
                              workers=workers, progress=False)
    finally:
        robots.PROFILES["pr2"] = saved
    train, test = ds.subset(ds.train), ds.subset(~ds.train)
    table = perception_table(train.recordings, train.y, train.groups, test.recordings,
                             test.y, kernels=kernels, n_jobs=workers or os.cpu_count())
    return {"effort_error": effort_error, "actions": table["actions"],
            "best_set": table["best_set"], "distance": table_distance(table["actions"])}


def _summary(d: dict, records: dict) -> dict:
    """The figures of one task result (``to_dict``) the sweep publishes; ``records`` (by
    strategy) give the failures an earlier probe spoiled."""
    from beliefplan.experiment.trials import SPOILED_REASON

    keep = ("successes", "failures", "undecided", "success_rate", "failure_rate",
            "undecided_rate", "ci95_success", "ci95_failure", "best_rate", "regret",
            "successes_by_probe", "mean_steps")
    out = {"trials": d["trials"], "seeds": d.get("seeds"), "oracle": d.get("oracle"),
           "paired": d["paired"], "strategies": {}}
    for s, g in d["strategies"].items():
        steps = g["steps"]
        out["strategies"][s] = {**{k: g[k] for k in keep if k in g},
                                "best_by_step3": steps[min(2, len(steps) - 1)]["best"],
                                "spoiled": sum(r.reason == SPOILED_REASON
                                               for r in records[s])}
    return out


def _from_run_dirs(out) -> tuple[dict, dict]:
    """A finished multi-seed run directory's pooled summary and records, read without
    resuming (so without its models)."""
    from beliefplan.experiment.rundir import read_seeds, read_trials, seed_dir

    summary = json.loads((out / "summary.json").read_text())
    records: dict = {}
    for seed in read_seeds(out):
        for r in read_trials(seed_dir(out, seed)):
            records.setdefault(r.strategy, []).append(r)
    return summary, records


def planners_at(robot: str, level: str, task: str, args) -> dict:
    """One task at one robot and level on the evaluation seeds (resumable)."""
    from pathlib import Path

    from beliefplan.experiment.rundir import read_seeds
    from beliefplan.experiment.runner import resume_run, run_task

    kw = {} if level == "d1" else {"difficulty": level}
    instance = args.outcomes != "category"
    name = f"{robot}-{level}-{task}" + ("" if not instance else f"-{args.outcomes}")
    out = None if args.out is None else Path(args.out) / name
    common = dict(workers=args.workers, progress=False)
    if out is not None and (out / "summary.json").exists():
        summary, records = _from_run_dirs(out)  # finished: read it back
    else:
        if out is not None and read_seeds(out) is not None:
            result = resume_run(out, **common)
        else:
            if instance:
                kw.update(_instance_setting(robot, level, args))
            result = run_task(task, strategies=args.strategies.split(","), seeds=args.seeds,
                              robot=robot, probe_damage="spoils", out=out,
                              planner_options=json.loads(args.planner_options or "null"),
                              **kw, **common)
        summary, records = result.to_dict(), result.records
    return {"robot": robot, "level": level, "task": task,
            **({"outcomes": args.outcomes} if instance else {}), **_summary(summary, records)}


def _instance_setting(robot: str, level: str, args) -> dict:
    """``run_task`` keywords of ``--outcomes instance``: the instance-labelled perceiver and
    a table whose outcome models are read at each belief sample."""
    from beliefplan.experiment.models import with_conditions
    from beliefplan.experiment.outcomes import learn_rewards

    ds, _ = with_conditions(None, robot=robot,
                            difficulty=None if level == "d1" else level)
    extent = args.outcomes == "instance-extent"
    table = learn_rewards(dataset=ds, per_category=INSTANCE_PER_CATEGORY, instance=True,
                          extent=extent, workers=args.workers, progress=False,
                          name="learned-instance" + ("-extent" if extent else ""))
    return {"rewards": table,
            "perception": {"labels": "instance", "feature_family": list(INSTANCE_FAMILIES)}}


def pair_runs(a_dir, b_dir) -> list[dict]:
    """Strategy by strategy, two run directories' outcomes paired on (seed, trial)."""
    from pathlib import Path

    from beliefplan.experiment.statistics import mcnemar_p

    def outcomes(root) -> dict:
        _, records = _from_run_dirs(Path(root))
        seeds = json.loads((Path(root) / "summary.json").read_text())["seeds"]
        out = {}
        for s, recs in records.items():
            # read_seeds' order: the records of each seed in turn, trials in order
            per_seed = len(recs) // len(seeds)
            out[s] = {(seeds[i // per_seed], r.index): r.result for i, r in enumerate(recs)}
        return out

    a, b = outcomes(a_dir), outcomes(b_dir)
    rows = []
    for s in [s for s in a if s in b]:
        keys = sorted(set(a[s]) & set(b[s]))
        for what in ("success", "failure"):
            a_only = sum(a[s][k] == what != b[s][k] for k in keys)
            b_only = sum(b[s][k] == what != a[s][k] for k in keys)
            rows.append({"strategy": s, "outcome": what, "trials": len(keys),
                         "a": sum(a[s][k] == what for k in keys),
                         "b": sum(b[s][k] == what for k in keys), "a_only": a_only,
                         "b_only": b_only, "p_value": mcnemar_p(a_only, b_only)})
    return rows


def failure_reasons(run_dir, strategies=None) -> dict:
    """Per strategy of a finished run directory: its failures counted by the kitchen's
    reason without its figures, each with the categories it struck, commonest first."""
    import re
    from collections import Counter
    from pathlib import Path

    _, records = _from_run_dirs(Path(run_dir))
    out = {}
    for s, recs in records.items():
        if strategies and s not in strategies:
            continue
        failed = [r for r in recs if r.result == "failure"]
        by_reason: dict = {}
        for r in failed:
            reason = re.sub(r"\s*\(.*\)\s*$", "", r.reason).strip() or "(no reason)"
            by_reason.setdefault(reason, Counter())[r.category] += 1
        rows = [{"reason": k, "failures": sum(c.values()), "categories": dict(c.most_common())}
                for k, c in by_reason.items()]
        rows.sort(key=lambda row: (-row["failures"], row["reason"]))
        out[s] = {"trials": len(recs), "failures": len(failed), "reasons": rows}
    return out


def _settings(text: str) -> list[tuple[float, float]]:
    out = []
    for item in text.split(","):
        noise, var = item.split(":")
        out.append((float(noise), float(var)))
    return out


def _find(robot: str, targets: list[float], args, cache: dict) -> list[dict]:
    """The joint multiplier s (noise = variability = s) of each target naming rate.

    Perception is measured at the grid's multipliers (and at 1); for each target, s is
    interpolated linearly in log s between the two measured points that bracket it, measured
    there, and refined by up to ``--steps`` secant steps while the measured rate misses the
    target by more than ``--tol``. Every measured point is kept (``--save``).
    """
    def rate(x: float) -> float:
        x = round(x, 2)
        if (robot, x) not in cache:
            cache[robot, x] = perception_at(robot, x, x, seed=args.dataset_seed,
                                            workers=args.workers, save=args.save)
        return cache[robot, x]["naming"]["rate"]

    for x in [1.0, *(float(g) for g in args.grid.split(","))]:
        rate(x)
    out = []
    for target in targets:
        for _ in range(args.steps + 1):
            pts = sorted((x, rate(x)) for (r, x) in cache if r == robot)
            near = min(pts, key=lambda p: abs(p[1] - target))
            if abs(near[1] - target) <= args.tol:
                break
            above = [p for p in pts if p[1] > target]
            below = [p for p in pts if p[1] <= target]
            if not above or not below:  # the grid does not bracket it
                break
            (x0, r0), (x1, r1) = max(above), min(below)
            t = (r0 - target) / (r0 - r1)
            x = round(math.exp(math.log(x0) + t * (math.log(x1) - math.log(x0))), 2)
            if (robot, x) in cache:
                break
            rate(x)
        pts = sorted((x, rate(x)) for (r, x) in cache if r == robot)
        best = min(pts, key=lambda p: abs(p[1] - target))
        out.append({"target": target, "level": best[0], "rate": best[1]})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("perception", "find", "pr2", "planners", "pair",
                                     "failures"))
    ap.add_argument("--runs", default=None,
                    help="pair: two run directories, A,B; failures: one or more")
    ap.add_argument("--levels", default="d1,d90,d80,d70")
    ap.add_argument("--tasks", default="salad,food")
    ap.add_argument("--seeds", default="1-10")
    ap.add_argument("--strategies", default=None,
                    help=f"planners: default {SWEEP_STRATEGIES}; failures: default all")
    ap.add_argument("--out", default=None, help="planners: keep (and resume) run directories")
    ap.add_argument("--append", default=None,
                    help="planners: a stored --json output whose runs come first (a run of "
                         "the same robot, level and task is replaced)")
    ap.add_argument("--outcomes", choices=("category", "instance", "instance-extent"),
                    default="category",
                    help="planners: plan over the category (the expert table, default) or "
                         "the instance (instance labels, a learned table with its outcome "
                         "models; instance-extent: models that also read the object's "
                         "measured extent)")
    ap.add_argument("--planner-options", default=None, metavar="JSON",
                    help="planners: run_task's planner_options, e.g. '{\"mc-safe\": "
                         "{\"no_act_value\": 0.3}}'")
    ap.add_argument("--effort-errors", default="0.003,0.01,0.03")
    ap.add_argument("--kernels", default="linear")
    ap.add_argument("--cache-root", default=None,
                    help="pr2: where each candidate's data set is cached (default: a "
                         "folder of the cache directory)")
    ap.add_argument("--robots", default="panda,pr2")
    ap.add_argument("--settings", default="1:1", help="noise:variability pairs, comma list")
    ap.add_argument("--targets", default="0.9,0.8,0.7")
    ap.add_argument("--grid", default="2,3,4.5,6.5",
                    help="find: the multipliers measured first (besides 1)")
    ap.add_argument("--steps", type=int, default=2, help="find: secant steps per target")
    ap.add_argument("--tol", type=float, default=0.02,
                    help="find: how near a level's rate must come to its target")
    ap.add_argument("--dataset-seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--save", default=None,
                    help="perception, find: a JSON-lines file that keeps every measured "
                         "setting (read back, so an interrupted search resumes)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    robots = args.robots.split(",")
    t0 = time.perf_counter()
    if args.mode == "pr2":
        from beliefplan.data.dataset import cache_dir_of

        root = args.cache_root or (cache_dir_of(None) / "pr2-calibration")
        rows = [pr2_table(float(e), tuple(args.kernels.split(",")), seed=args.dataset_seed,
                          workers=args.workers, cache_root=root)
                for e in args.effort_errors.split(",")]
        out = {"pr2": rows, "paper": PAPER_TABLE_II, "seconds": time.perf_counter() - t0}
        if args.json:
            print(json.dumps(out))
            return
        for r in rows:
            d = r["distance"]
            print(f"effort error {r['effort_error']:g}: RMS to the paper {d['rms']:.3f}; "
                  + ", ".join(f"{k} {v:+.3f}" for k, v in d["rows"].items()))
        return
    if args.mode in ("pair", "failures") and not args.runs:
        ap.error(f"{args.mode} needs --runs (finished run directories)")
    if args.mode == "pair":
        a_dir, b_dir = args.runs.split(",")
        rows = pair_runs(a_dir, b_dir)
        if args.json:
            print(json.dumps({"a": a_dir, "b": b_dir, "pairs": rows}))
            return
        for r in rows:
            print(f"{r['strategy']:12s} {r['outcome']:8s} {r['a']} / {r['b']} of "
                  f"{r['trials']}; discordant {r['a_only']} / {r['b_only']}, "
                  f"p = {r['p_value']:.2g}")
        return
    if args.mode == "failures":
        wanted = args.strategies.split(",") if args.strategies else None
        out = {d: failure_reasons(d, wanted) for d in args.runs.split(",")}
        if args.json:
            print(json.dumps(out))
            return
        for d, per in out.items():
            print(d)
            for s, g in per.items():
                print(f"  {s}: {g['failures']} failures of {g['trials']} trials")
                for row in g["reasons"]:
                    cats = ", ".join(f"{c} {n}" for c, n in row["categories"].items())
                    print(f"    {row['failures']:4d}  {row['reason']} ({cats})")
        return
    if args.mode == "planners":
        args.strategies = args.strategies or SWEEP_STRATEGIES
        runs = [planners_at(r, lv, t, args) for r in robots for lv in args.levels.split(",")
                for t in args.tasks.split(",")]
        if args.append:  # an earlier sweep's runs first, each replaced by a rerun of its own
            from pathlib import Path

            def key(r):
                return r["robot"], r["level"], r["task"], r.get("outcomes", "category")

            new = {key(r) for r in runs}
            old = json.loads(Path(args.append).read_text())["runs"]
            runs = [r for r in old if key(r) not in new] + runs
        out = {"runs": runs, "probe_damage": "spoils", "seconds": time.perf_counter() - t0}
        if args.json:
            print(json.dumps(out))
            return
        for run in runs:
            o = run["oracle"] or {}
            print(f"{run['robot']} {run['level']} {run['task']} "
                  f"{run.get('outcomes', 'category')} ({run['trials']} trials; "
                  f"oracle any {o.get('any_action_rate', float('nan')):.3f}, best "
                  f"{o.get('best_action_rate', float('nan')):.3f})")
            for s, g in run["strategies"].items():
                print(f"  {s:14s} success {g['success_rate']:.3f} failure "
                      f"{g['failure_rate']:.3f} best by step 3 {g['best_by_step3']:.3f}")
            for p in run["paired"]:
                print(f"  {p['a']} vs {p['b']}: {p['a_only']} / {p['b_only']}, "
                      f"p = {p['p_value']:.2g}")
        return
    if args.mode == "perception":
        rows = [perception_at(r, n, v, seed=args.dataset_seed, workers=args.workers,
                              save=args.save)
                for r in robots for n, v in _settings(args.settings)]
        out = {"rows": rows}
    else:
        cache: dict = {}
        targets = [float(t) for t in args.targets.split(",")]
        levels = {r: _find(r, targets, args, cache) for r in robots}
        out = {"levels": levels, "rows": list(cache.values())}
    out["seconds"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(out))
        return
    for row in out["rows"]:
        print(f"{row['robot']:6s} noise x{row['sensor_noise']:<6g} variability "
              f"x{row['variability']:<6g} naming {row['naming']['rate']:.3f}  best NRMSE "
              f"{row['best_nrmse']:.3f}  coverage 50/90 {row['coverage']['0.5']:.2f}/"
              f"{row['coverage']['0.9']:.2f}")
    for robot, found in out.get("levels", {}).items():
        for f in found:
            print(f"{robot}: d{round(100 * f['target'])} at x{f['level']:g} "
                  f"(naming {f['rate']:.3f})")


if __name__ == "__main__":
    main()
