"""Trials per second against workers, on a salad run with the default (paper-sized) models.

Runs the same salad trials (all three strategies) with 1 and 2 local worker processes (and,
with ``--ray``, on Ray actors), each writing its run directory as ``beliefplan run`` does,
and prints trials per second and the speed-up over one worker. Every configuration gives the
same summary (checked here too). The fitted models come from the cache
(``BELIEFPLAN_CACHE``; fitted first when absent, about a minute).

    BELIEFPLAN_CACHE=/tmp/bpfinal python benchmarks/bench_trials.py [--trials 30]
        [--repeats 3] [--workers 1,2] [--ray] [--no-out]

Target: on 2 cores, ``--workers 2`` runs trials at least 1.6x as fast as one worker. Each
figure is the best of ``--repeats`` runs (other work on the machine only slows a run down);
the configurations take turns, repeat by repeat. The cost growth of one greedy decision
against belief components and samples is ``python benchmarks/bench_planner.py``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from beliefplan.experiment.rundir import TRIALS_FILE
from beliefplan.experiment.runner import DEFAULT_STRATEGIES, fit_models, run_task


def timed_run(models, trials: int, workers: int, backend: str, out: Path | None):
    t0 = time.perf_counter()
    res = run_task("salad", trials=trials, seed=0, models=models, workers=workers,
                   executor=backend, progress=False, out=out)
    return time.perf_counter() - t0, res


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=30, help="trials per strategy")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--ray", action="store_true",
                        help="also run on a local Ray instance with the largest worker count")
    parser.add_argument("--no-out", action="store_true",
                        help="without run directories (the Python API's default)")
    args = parser.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    models = fit_models(progress=False)
    n_jobs = args.trials * len(DEFAULT_STRATEGIES)
    print(f"salad, {args.trials} trials x {len(DEFAULT_STRATEGIES)} strategies = {n_jobs} "
          f"trials per run, {models.categories.n_components} belief components, "
          f"{os.cpu_count()} cores; best of {args.repeats}")
    configs = [("local", w) for w in counts]
    if args.ray:
        import ray

        ray.init(num_cpus=max(counts), include_dashboard=False, log_to_driver=False)
        configs.append(("ray", max(counts)))
    best = dict.fromkeys(configs, float("inf"))
    summary, record_bytes = None, None
    with tempfile.TemporaryDirectory() as tmp:
        # round robin over the configurations: a burst of other work on the machine slows
        # one repeat of each rather than every repeat of one
        for r in range(args.repeats):
            for backend, w in configs:
                out = None if args.no_out else Path(tmp) / f"{backend}-{w}-{r}"
                seconds, res = timed_run(models, args.trials, w, backend, out)
                best[backend, w] = min(best[backend, w], seconds)
                if summary is None:
                    summary = res.to_dict()
                elif res.to_dict() != summary:
                    raise SystemExit(f"{backend} with {w} workers gave another summary")
                if out is not None and record_bytes is None:
                    record_bytes = (out / TRIALS_FILE).stat().st_size / n_jobs
    rows = [(backend, w, best[backend, w], n_jobs / best[backend, w])
            for backend, w in configs]
    if args.ray:
        ray.shutdown()
    base = rows[0][3]
    print(f"{'backend':>8} {'workers':>8} {'seconds':>8} {'trials/s':>9} {'x 1 worker':>11}")
    for backend, w, seconds, rate in rows:
        print(f"{backend:>8} {w:>8} {seconds:>8.2f} {rate:>9.2f} {rate / base:>11.2f}")
    if record_bytes is not None:
        print(f"trials.jsonl: {record_bytes / 1024:.0f} KiB per record on average")
    print(f"load average at the end: {os.getloadavg()[0]:.2f} (1 min; other work slows the "
          "parallel runs most)")
    print("every configuration gave the same summary; decision cost against components and "
          "samples: python benchmarks/bench_planner.py")


if __name__ == "__main__":
    main()
