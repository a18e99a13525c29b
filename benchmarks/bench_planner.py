"""Cost of one planner decision, against the number of belief components and samples.

Times ``GreedyPlanner.choose`` (the paper's M-sample expected immediate reward) on random
Gaussian-mixture beliefs over the expert reward table, and the Bayes belief update that
follows an observation. Prints the median and 90th percentile over many decisions, and
each cost as a ratio to the smallest configuration measured in the same run.

    python benchmarks/bench_planner.py [--repeats 300]

Targets: a greedy decision with M = 1000 samples takes at most 1 ms (median); a depth-2
Monte-Carlo lookahead decision at most 50 ms.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from beliefplan.belief import MixtureBelief
from beliefplan.perception import Observation
from beliefplan.planning import make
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
    print("greedy decision (ms)")
    print(f"{'components':>10} {'samples':>8} {'median':>8} {'p90':>8} {'x smallest':>10}")
    for k, m, med, p90, ratio in rows:
        flag = "  <- target <= 1 ms" if m == 1000 else ""
        print(f"{k:>10} {m:>8} {med:>8.3f} {p90:>8.3f} {ratio:>10.2f}{flag}")
    print("\nMonte-Carlo lookahead decision (ms), 20 components, 8 observations per probe")
    print(f"{'depth':>6} {'particles':>9} {'median':>8} {'p90':>8}")
    belief = random_belief(20, rng)
    for depth, m in ((1, 400), (2, 200), (2, 400), (2, 800), (3, 200)):
        planner = make("mc", table, depth=depth, n_samples=m, n_obs=8, max_info_uses=1)
        ms = timed(lambda p=planner: p.choose(belief, "cut", rng), max(5, args.repeats // 20))
        flag = "  <- target <= 50 ms" if (depth, m) == (2, 400) else ""
        print(f"{depth:>6} {m:>9} {np.median(ms):>8.1f} {np.percentile(ms, 90):>8.1f}{flag}")
    obs = Observation("pierce", np.full(6, 0.5), np.eye(6) * 0.01)
    print("\nBayes belief update (ms)")
    for k in (5, 10, 20, 40):
        belief = random_belief(k, rng)
        ms = timed(lambda b=belief: b.update(obs), args.repeats)
        print(f"{k:>10} components  median {np.median(ms):.3f}  p90 {np.percentile(ms, 90):.3f}")


if __name__ == "__main__":
    main()
