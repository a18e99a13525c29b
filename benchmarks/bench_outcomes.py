"""The kitchen's outcome matrix: every task action on fresh copies of training instances.

For each training category and task action, the success rate over instances and the
commonest physical reason of failure (the kitchen's own words, figures masked), from
:func:`beliefplan.experiment.outcomes.collect_outcomes` (cached next to the data set; the learned
reward table of ``beliefplan learn-rewards`` is fitted on the same executions). Also prints,
per subgoal, how many of its task actions succeed on a category's instances on average: the
share a Random planner that acts at once would reach there, and for each reward table named
by ``--tables`` how often its best task action for a category's prototype succeeds there
(a perfect perceiver acting at once with that table).

    python benchmarks/bench_outcomes.py [--per-category 8] [--workers 2] [--json]
        [--tables expert,learned.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from beliefplan.experiment.outcomes import DEFAULT_PER_CATEGORY, collect_outcomes
from beliefplan.rewards import RewardTable
from beliefplan.sim.food.catalog import get_category


def _table_agreement(table, out, m) -> dict:
    """How often a table's best task action for each category and subgoal succeeds."""
    rates, weak = [], []
    for c in m:
        for sg in dict.fromkeys(out.subgoals):
            acts = table.actions_for(sg)
            if c in table.categories:
                col = [table.rewards[table.action_index(a), table.category_index(c)]
                       for a in acts]
            else:  # a table without the category: interpolated at its prototype
                col = [float(table.reward(a, get_category(c).label)) for a in acts]
            best = acts[int(np.argmax(col))]
            rate = m[c][best]["success_rate"]
            rates.append(rate)
            if rate < 0.75:
                weak.append((c, sg, best, rate))
    return {"mean": float(np.mean(rates)), "weak": weak}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=DEFAULT_PER_CATEGORY)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--tables", default="expert",
                    help="comma-separated reward tables (built-in names or files)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    out = collect_outcomes(per_category=args.per_category, workers=args.workers,
                           progress=not args.json)
    seconds = time.perf_counter() - t0
    m = out.matrix()
    # a blind pick among a subgoal's task actions: the mean of their success rates
    blind = {}
    for c in m:
        blind[c] = {}
        for sg in dict.fromkeys(out.subgoals):
            acts = [a for a, s in zip(out.actions, out.subgoals, strict=True) if s == sg]
            blind[c][sg] = float(np.mean([m[c][a]["success_rate"] for a in acts]))
    overall = float(np.mean([v for row in blind.values() for v in row.values()]))
    tables = {name: _table_agreement(RewardTable.load(name), out, m)
              for name in args.tables.split(",") if name}
    if args.json:
        print(json.dumps({"matrix": m, "blind_success": blind, "blind_success_mean": overall,
                          "tables": tables, "instances": int(len(out.categories)),
                          "seconds": seconds}))
        return
    print(out.format_matrix())
    print()
    print("a blind pick among the subgoal's task actions succeeds (mean over its actions):")
    sgs = list(dict.fromkeys(out.subgoals))
    print(f"{'category':<14}" + "".join(f"{s:>8}" for s in sgs))
    for c, row in blind.items():
        print(f"{c:<14}" + "".join(f"{100 * row[s]:>7.0f}%" for s in sgs))
    print(f"mean over categories and subgoals: {100 * overall:.1f} %")
    for name, t in tables.items():
        print(f"table {name}: its best action for the prototype succeeds on "
              f"{100 * t['mean']:.1f} % of the instances (mean over categories and subgoals); "
              "below 75 %: " + (", ".join(f"{c}/{sg} {a} {100 * r:.0f} %"
                                          for c, sg, a, r in t["weak"]) or "none"))
    print(f"({len(out.categories)} instances x {len(out.actions)} actions, {seconds:.1f} s "
          "including the cache)")


if __name__ == "__main__":
    main()
