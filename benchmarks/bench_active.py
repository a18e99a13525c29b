"""Active probes: expected entropy reduction at the default parameters vs the CEM's choice.

For each information action, runs :func:`beliefplan.planning.active.choose_probe_parameters`
on the prior belief of the full cached models (``fit_models()`` defaults; set
``BELIEFPLAN_CACHE`` to reuse a cache) and prints the expected entropy reduction (nats) of
the default parameters and of the chosen ones within the search (same objects, same noise),
the wall time, and both again on fresh objects the search never saw (``--check`` objects,
common to the two), which shows whether the gain carries over; for those, also how much the
updated belief's log density at the objects' true properties rose (does a lower entropy mean
a truer belief?).

    BELIEFPLAN_CACHE=/tmp/bp2 python benchmarks/bench_active.py [--objects 4]
        [--population 12] [--elite 3] [--iterations 4] [--check 8] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from beliefplan.belief import MixtureBelief
from beliefplan.experiment.runner import fit_models
from beliefplan.planning.active import choose_probe_parameters, probe_diagnostics
from beliefplan.sim import INFO_ACTIONS, Kitchen


def _fmt(params: dict) -> str:
    return ", ".join(f"{k}={v:.4g}" for k, v in params.items())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--population", type=int, default=12)
    ap.add_argument("--elite", type=int, default=3)
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--check", type=int, default=8, help="fresh objects for the re-check")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    models = fit_models(progress=False)
    belief = MixtureBelief.from_categories(models.categories)
    print(f"models {models.key}: {models.categories}; prior entropy "
          f"{belief.entropy(512, rng=0):.3f} nats")
    print(f"CEM: {args.iterations} iterations x {args.population} candidates "
          f"(elite {args.elite}) x {args.objects} objects; re-check on {args.check} objects")
    header = (f"{'action':<7} {'default':>8} {'CEM':>8} {'gain':>7} {'time s':>7} {'probes':>6}"
              f" | {'re-check default':>16} {'CEM':>8} {'gain':>7}  trace (mean per iter)")
    print(header)
    with Kitchen(seed=models.kitchen_seed) as kitchen:
        tools = {"kitchen": kitchen, "perceiver": models.perceiver}
        chosen, truth = {}, {}
        for i, action in enumerate(INFO_ACTIONS):
            t0 = time.perf_counter()
            r = choose_probe_parameters(
                action, belief, rng=np.random.default_rng([args.seed, i]),
                n_objects=args.objects, population=args.population, elite=args.elite,
                iterations=args.iterations, **tools)
            wall = time.perf_counter() - t0
            # the same fresh generator for both: common random numbers on unseen objects
            diag = [probe_diagnostics(
                action, belief, p, rng=np.random.default_rng([args.seed, i, 1]),
                n_objects=args.check, **tools) for p in (r.default_params, r.params)]
            check = [d["entropy_reduction"] for d in diag]
            truth[action] = [d["truth_log_density_gain"] for d in diag]
            trace = " ".join(f"{s:.3f}" for s in r.mean_scores)
            print(f"{action:<7} {r.default_score:8.3f} {r.score:8.3f} {r.gain:+7.3f} "
                  f"{wall:7.1f} {r.n_probes:6d} | {check[0]:16.3f} {check[1]:8.3f} "
                  f"{check[1] - check[0]:+7.3f}  {trace}"
                  + (f"  ({r.n_failed} failed probes)" if r.n_failed else ""))
            chosen[action] = r
    # entropy can fall without the belief getting truer (the perceiver's covariance does not
    # grow away from its training parameters): the log density at the true properties checks
    print("\nre-check: rise of the log density at the true properties (nats; higher is truer)")
    for action, (d, c) in truth.items():
        print(f"  {action:<7} default {d:8.3f}  CEM {c:8.3f}  ({c - d:+.3f})")
    print("\nparameters")
    for action, r in chosen.items():
        print(f"  {action:<7} default: {_fmt(r.default_params)}")
        print(f"  {'':<7} CEM:     {_fmt(r.params)}")


if __name__ == "__main__":
    main()
