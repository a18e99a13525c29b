"""Leave one category out: each strategy's success on a food it never learned from.

For each of the eleven training categories, the perceiver and the haptic categories are
refitted without its instances and its column leaves the reward table
(``run_task(..., unseen=[category])``); the task is that food alone with the salad's four
subgoals (``--reps`` trials of each per seed), run on the evaluation seeds. The same task
with the category in training is the in-sample reference, and tofu -- unseen in every run
-- is the paper's own case. Prints, per category, each strategy's success held out and in
training with Wilson 95 % intervals, the oracle's any-action rate, and the paired McNemar
p-values of greedy against the baselines on the held-out runs.

    python benchmarks/bench_unseen.py [--seeds 1-3] [--reps 3] [--categories a,b]
        [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

from beliefplan.experiment.results import wilson_interval
from beliefplan.experiment.runner import DEFAULT_STRATEGIES, run_task
from beliefplan.sim.food.catalog import category_names
from beliefplan.tasks import TaskSpec

SUBGOALS = ("cut", "split", "flip", "move")


def _task(category: str, reps: int) -> TaskSpec:
    trials = [{"category": category, "subgoal": s} for _ in range(reps) for s in SUBGOALS]
    return TaskSpec.from_dict({"name": f"only-{category}", "max_steps": 6,
                               "headline": "success", "no_task_action": "failure",
                               "trials": trials}, source=f"bench_unseen {category}")


def _row(result) -> dict:
    out = {}
    for s in result.strategies:
        c = result.counts(s)
        out[s] = {"success": c["success"], "trials": c["trials"],
                  "ci95": list(wilson_interval(c["success"], c["trials"]))}
    out["oracle_any"] = result.oracle_rates()["any_action_rate"]
    out["paired"] = [p for p in result.paired() if p["a"] == "greedy"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--categories", default=None,
                    help="comma list (default: the eleven training categories and tofu)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    train = category_names(include_unseen=False)
    cats = (args.categories.split(",") if args.categories
            else [*train, *(c for c in category_names() if c not in train)])
    rows = {}
    t0 = time.perf_counter()
    for c in cats:
        spec = _task(c, args.reps)
        kw = dict(seeds=args.seeds, workers=args.workers, progress=False)
        held = run_task(spec, unseen=[c] if c in train else None, **kw)
        rows[c] = {"held_out": _row(held)}
        if c in train:
            rows[c]["in_training"] = _row(run_task(spec, **kw))
        if not args.json:
            h = rows[c]["held_out"]
            i = rows[c].get("in_training")
            print(f"{c:<14}" + "  ".join(
                f"{s} {h[s]['success']}/{h[s]['trials']}"
                + (f" (in training {i[s]['success']})" if i else "")
                for s in DEFAULT_STRATEGIES)
                + f"  oracle {100 * h['oracle_any']:.0f}%  " + "; ".join(
                f"vs {p['b']} {p['a_only']}/{p['b_only']} p={p['p_value']:.3g}"
                for p in h["paired"]), flush=True)
    total = {}
    for s in DEFAULT_STRATEGIES:
        k = sum(r["held_out"][s]["success"] for r in rows.values())
        n = sum(r["held_out"][s]["trials"] for r in rows.values())
        total[s] = {"success": k, "trials": n, "ci95": list(wilson_interval(k, n))}
    seconds = time.perf_counter() - t0
    if args.json:
        print(json.dumps({"seeds": args.seeds, "reps": args.reps, "categories": rows,
                          "held_out_total": total, "seconds": seconds}))
        return
    print("held out, all categories: " + ", ".join(
        f"{s} {t['success']}/{t['trials']} ({100 * t['success'] / t['trials']:.1f} %, "
        f"[{100 * t['ci95'][0]:.1f}, {100 * t['ci95'][1]:.1f}])" for s, t in total.items()))
    print(f"({seconds:.0f} s; seeds {args.seeds}, {args.reps} trials per subgoal per seed)")


if __name__ == "__main__":
    main()
