"""Cost of one planner decision, against the number of belief components and samples.

Times ``GreedyPlanner.choose`` (the paper's M-sample expected immediate reward) on random
Gaussian-mixture beliefs over the expert reward table, and the Bayes belief update that
follows an observation. Prints the median and 90th percentile over many decisions, and
each cost as a ratio to the smallest configuration measured in the same run. The
Monte-Carlo lookahead is also timed through the node-by-node recursion it replaced
(:func:`beliefplan.planning.lookahead.q_values`, the reference path: the same draws and
decisions), in the same run.

    python benchmarks/bench_planner.py [--repeats 300] [--json]

Targets: a greedy decision with M = 1000 samples takes at most 1 ms (median); a depth-2
Monte-Carlo lookahead decision (400 particles, 8 observations per probe) at most 20 ms.
``--json`` prints one object: ``{"mc_depth2_ms": median, "mc_depth2_reference_ms": median,
"mc_speedup": reference/ours, "greedy_ms": {...}, "mc_ms": {...}, "update_ms": {...}}``.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from beliefplan.belief import MixtureBelief
from beliefplan.perception import Observation
from beliefplan.planning import make
from beliefplan.planning.lookahead import q_values
from beliefplan.rewards import RewardTable


def random_belief(k: int, rng: np.random.Generator) -> MixtureBelief:
    means = rng.uniform(0.1, 0.9, size=(k, 6))
    a = rng.normal(scale=0.05, size=(k, 6, 6))
    covs = a @ a.transpose(0, 2, 1) + 0.01 * np.eye(6)
    w = rng.dirichlet(np.ones(k))
    return MixtureBelief(weights=w, means=means, covs=covs)


def timed(fn, repeats: int) -> np.ndarray:
    fn()  # warm caches and lazy imports
    out = np.empty(repeats)
    for i in range(repeats):
        t0 = time.perf_counter()
        fn()
        out[i] = time.perf_counter() - t0
    return out * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=300)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    table = RewardTable.load("expert")
    rng = np.random.default_rng(0)
    rows, base = [], None
    for k in (5, 10, 20, 40):
        belief = random_belief(k, rng)
        for m in (250, 500, 1000, 2000, 4000):
            planner = make("greedy", table, n_samples=m)
            ms = timed(lambda p=planner, b=belief: p.choose(b, "cut", rng), args.repeats)
            med = float(np.median(ms))
            base = base or med
            rows.append((k, m, med, float(np.percentile(ms, 90)), med / base))
    out = {"greedy_ms": {f"{k} components, {m} samples": med for k, m, med, _, _ in rows}}
    belief = random_belief(20, rng)
    mc_rows = []
    for depth, m in ((1, 400), (2, 200), (2, 400), (2, 800), (3, 200)):
        planner = make("mc", table, depth=depth, n_samples=m, n_obs=8, max_info_uses=1)

        def reference(p=planner, d=depth):  # the recursion, node by node
            prob = p.problem(belief, "cut", rng)
            return q_values(prob, prob.root(), d, p.n_obs, rng)

        reps = max(5, args.repeats // 20)
        ms = timed(lambda p=planner: p.choose(belief, "cut", rng), reps)
        ref = timed(reference, reps)
        mc_rows.append((depth, m, float(np.median(ms)), float(np.percentile(ms, 90)),
                        float(np.median(ref))))
    out["mc_ms"] = {f"depth {d}, {m} particles": med for d, m, med, _, _ in mc_rows}
    out["mc_reference_ms"] = {f"depth {d}, {m} particles": r for d, m, _, _, r in mc_rows}
    d2 = next(r for r in mc_rows if r[:2] == (2, 400))
    out.update(mc_depth2_ms=d2[2], mc_depth2_reference_ms=d2[4], mc_speedup=d2[4] / d2[2])
    obs = Observation("pierce", np.full(6, 0.5), np.eye(6) * 0.01)
    updates = {}
    for k in (5, 10, 20, 40):
        b = random_belief(k, rng)
        updates[k] = timed(lambda b=b: b.update(obs), args.repeats)
    out["update_ms"] = {f"{k} components": float(np.median(v)) for k, v in updates.items()}
    if args.json:
        print(json.dumps(out))
        return
    print("greedy decision (ms)")
    print(f"{'components':>10} {'samples':>8} {'median':>8} {'p90':>8} {'x smallest':>10}")
    for k, m, med, p90, ratio in rows:
        flag = "  <- target <= 1 ms" if m == 1000 else ""
        print(f"{k:>10} {m:>8} {med:>8.3f} {p90:>8.3f} {ratio:>10.2f}{flag}")
    print("\nMonte-Carlo lookahead decision (ms), 20 components, 8 observations per probe")
    print(f"{'depth':>6} {'particles':>9} {'median':>8} {'p90':>8} {'recursion':>10} "
          f"{'speed-up':>9}")
    for depth, m, med, p90, ref in mc_rows:
        flag = "  <- target <= 20 ms" if (depth, m) == (2, 400) else ""
        print(f"{depth:>6} {m:>9} {med:>8.1f} {p90:>8.1f} {ref:>10.1f} {ref / med:>9.2f}{flag}")
    print("\nBayes belief update (ms)")
    for k, v in updates.items():
        print(f"{k:>10} components  median {np.median(v):.3f}  p90 {np.percentile(v, 90):.3f}")


if __name__ == "__main__":
    main()
