"""Failure rate against fault level, per strategy, on a small salad run with injected faults.

Runs ``run_task("salad", faults=...)`` for each fault level (every kind at once: sensor
channel dropout, noise bursts and tool slip at the same probability), and optionally for
each kind alone, with the greedy planner, SVR-NN and Random on the same objects and the
same sensor noise (the fault draws are coupled across levels: a channel that drops out at
one level drops out at every higher one). Prints the failure rate with its Wilson 95 %
interval, the share of trials whose task action was a best one, the mean steps, and checks
that every run completed and every recorded belief and observation is finite.

    python benchmarks/bench_faults.py [--trials 30] [--levels 0,0.1,0.25,0.5,1]
        [--kinds] [--workers 2] [--seed 0] [--full]

By default the models are fitted on a small data set (120 probes on 60 instances, as the
scenario tests; cached under ``BELIEFPLAN_CACHE``, about 20 s the first time); ``--full``
uses the paper-sized default models instead. Faults act on the trials only, never on the
training data.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from beliefplan.data.dataset import DatasetConfig
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS
from beliefplan.experiment.runner import DEFAULT_STRATEGIES, fit_models, run_task, wilson_interval
from beliefplan.sim.faults import Faults

SMALL = DatasetConfig(n_probes=120, n_instances=60, seed=2)
# the paper's linear model with a small grid: the figures in the README were measured so
SMALL_FIT = {"perception": {**LINEAR_SVR_SETTINGS, "nu_grid": [0.5], "C_grid": [0.01, 0.1]}}
KINDS = {"all": ("channel_dropout", "noise_burst", "tool_slip"),
         "dropout": ("channel_dropout",), "burst": ("noise_burst",), "slip": ("tool_slip",)}


def _finite(records) -> tuple[int, int]:
    """(non-finite, total) recorded beliefs and observations."""
    bad = total = 0
    for r in records:
        for item in (*getattr(r, "beliefs", ()), *getattr(r, "observations", ())):
            if item is None:
                continue
            total += 1
            arrays = [getattr(item, n) for n in ("weights", "means", "covs", "mean", "cov")
                      if hasattr(item, n)]
            bad += not all(np.all(np.isfinite(a)) for a in arrays)
    return bad, total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30, help="salad trials per strategy")
    parser.add_argument("--levels", default="0,0.1,0.25,0.5,1",
                        help="comma-separated fault probabilities")
    parser.add_argument("--kinds", action="store_true",
                        help="also each fault kind alone (dropout, burst, slip)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--full", action="store_true", help="the paper-sized default models")
    args = parser.parse_args()
    levels = [float(x) for x in args.levels.split(",")]
    t0 = time.perf_counter()
    models = (fit_models(progress=False) if args.full
              else fit_models(SMALL, progress=False, **SMALL_FIT))
    print(f"models: {'default' if args.full else 'small'} data set, fitted or loaded in "
          f"{time.perf_counter() - t0:.1f} s; salad, {args.trials} trials per strategy, "
          f"seed {args.seed}")
    kinds = list(KINDS) if args.kinds else ["all"]
    w = max(len(s) for s in DEFAULT_STRATEGIES)
    bad_total = seen_total = 0
    for kind in kinds:
        print(f"\nfaults: {kind} ({', '.join(KINDS[kind])}) at each level")
        print(f"{'level':>6}  {'strategy':<{w}}  {'failure':>8}  {'95% CI':>14}  "
              f"{'best':>6}  {'steps':>5}  {'s':>5}")
        for level in levels:
            faults = Faults(**dict.fromkeys(KINDS[kind], level))
            t = time.perf_counter()
            try:
                res = run_task("salad", trials=args.trials, seed=args.seed, models=models,
                               workers=args.workers, progress=False, faults=faults)
            except Exception as exc:  # a benchmark reports a crash and goes on
                print(f"{level:>6.2f}  CRASHED: {type(exc).__name__}: {exc}")
                continue
            secs = time.perf_counter() - t
            for s in res.strategies:
                c = res.counts(s)
                d = res.summary(s)
                lo, hi = wilson_interval(c["failure"], c["trials"])
                bad, total = _finite(res.records[s])
                bad_total, seen_total = bad_total + bad, seen_total + total
                print(f"{level:>6.2f}  {s:<{w}}  {100 * d['failure_rate']:>7.1f}%  "
                      f"[{100 * lo:5.1f}, {100 * hi:5.1f}]  {100 * d['best_rate']:>5.1f}%  "
                      f"{d['mean_steps']:>5.2f}  {secs:>5.1f}")
    print(f"\nnon-finite beliefs or observations: {bad_total} of {seen_total} recorded")


if __name__ == "__main__":
    main()
