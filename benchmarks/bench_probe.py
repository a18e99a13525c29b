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
from beliefplan.sim.arm import N_JOINTS

CATEGORIES = ("apple", "bread", "cream_cheese", "banana")


def bare_step_time(kitchen: Kitchen, n_steps: int) -> float:
    """Seconds for ``n_steps`` plain ``stepSimulation`` calls of the kitchen as the last
    probe left it (arms, held tools and food loaded).

    The conservative baseline: motors off, velocities zeroed and gravity off, so the arms
    stay put without any motor constraint or contact for the solver; nothing in Python runs
    between steps.
    """
    c = kitchen.client
    joints = list(range(N_JOINTS))
    for arm in kitchen.arms.values():
        for j in joints:
            q = p.getJointState(arm.robot, j, physicsClientId=c)[0]
            p.resetJointState(arm.robot, j, q, 0.0, physicsClientId=c)
        p.setJointMotorControlArray(arm.robot, joints, p.VELOCITY_CONTROL,
                                    forces=[0.0] * N_JOINTS, physicsClientId=c)
    p.setGravity(0, 0, 0, physicsClientId=c)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        p.stepSimulation(physicsClientId=c)
    elapsed = time.perf_counter() - t0
    p.setGravity(0, 0, -9.81, physicsClientId=c)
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
        from beliefplan.data.dataset import DatasetConfig, generate

        with tempfile.TemporaryDirectory():
            t0 = time.perf_counter()
            ds = generate(DatasetConfig(), workers=args.workers, progress=False)
            dt = time.perf_counter() - t0
        print(f"data set: {len(ds)} probes on {ds.n_instances} instances in {dt:.1f} s "
              f"with {args.workers} workers (target <= 90 s on 2 cores)")


if __name__ == "__main__":
    main()
