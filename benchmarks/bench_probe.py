"""Probe cost against bare PyBullet stepping, and data-set generation time.

Prints, for each action, the wall time of a probe per physics step and the bare
``stepSimulation`` time per step of the same kitchen (same arms, tools and food loaded),
measured in the same run, and their ratio (target: at most 2). With ``--dataset`` it also
times generating the 941-probe data set from scratch (target: at most 90 s on 2 cores).

    python benchmarks/bench_probe.py [--repeats 5] [--dataset] [--workers 2]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import numpy as np

from beliefplan.sim import INFO_ACTIONS, Kitchen
from beliefplan.sim._bullet import p
from beliefplan.sim.arm import N_JOINTS, TORQUE_LIMIT

CATEGORIES = ("apple", "bread", "cream_cheese", "banana")


def bare_step_time(kitchen: Kitchen, n_steps: int) -> float:
    """Seconds for ``n_steps`` plain steps of the kitchen as the last probe left it.

    The arms hold their pose with PyBullet's own joint motors (set once, no Python per
    step), so they neither fall onto the table nor cost anything beyond the solver.
    """
    c = kitchen.client
    joints = list(range(N_JOINTS))
    for arm in kitchen.arms.values():
        q = [s[0] for s in p.getJointStates(arm.robot, joints, physicsClientId=c)]
        p.setJointMotorControlArray(arm.robot, joints, p.POSITION_CONTROL, targetPositions=q,
                                    forces=TORQUE_LIMIT.tolist(), physicsClientId=c)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        p.stepSimulation(physicsClientId=c)
    elapsed = time.perf_counter() - t0
    for arm in kitchen.arms.values():  # back to torque control for the next probe
        p.setJointMotorControlArray(arm.robot, joints, p.VELOCITY_CONTROL,
                                    forces=[0.0] * N_JOINTS, physicsClientId=c)
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--dataset", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    kitchen = Kitchen(seed=0)
    rng = np.random.default_rng(0)
    print(f"{'action':8s} {'steps':>6s} {'probe us/step':>14s} {'bare us/step':>13s} "
          f"{'ratio':>6s}")
    all_ratios = []
    for action in INFO_ACTIONS:
        ratios, probe_us, bare_us, steps = [], [], [], 0
        for r in range(args.repeats):
            obj = kitchen.sample_object(CATEGORIES[r % len(CATEGORIES)], rng=rng)
            t0 = time.perf_counter()
            rec = kitchen.probe(obj, action, rng=rng)
            t_probe = time.perf_counter() - t0
            steps = rec.meta["sim_steps"]
            t_bare = bare_step_time(kitchen, steps)
            probe_us.append(t_probe / steps * 1e6)
            bare_us.append(t_bare / steps * 1e6)
            ratios.append(t_probe / t_bare)
        all_ratios.extend(ratios)
        print(f"{action:8s} {steps:6d} {statistics.median(probe_us):14.1f} "
              f"{statistics.median(bare_us):13.1f} {statistics.median(ratios):6.2f}")
    print(f"median ratio over all probes: {statistics.median(all_ratios):.2f} "
          f"(max {max(all_ratios):.2f}; target <= 2)")
    kitchen.close()
    if args.dataset:
        from beliefplan.dataset import DatasetConfig, generate

        with tempfile.TemporaryDirectory():
            t0 = time.perf_counter()
            ds = generate(DatasetConfig(), workers=args.workers, progress=False)
            dt = time.perf_counter() - t0
        print(f"data set: {len(ds)} probes on {ds.n_instances} instances in {dt:.1f} s "
              f"with {args.workers} workers (target <= 90 s on 2 cores)")


if __name__ == "__main__":
    main()
