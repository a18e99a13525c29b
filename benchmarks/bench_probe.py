"""Probe cost against bare PyBullet stepping, and data-set generation time.

Prints, for each action, the wall time of a probe per physics step and the bare
``stepSimulation`` time per step of the same kitchen (same arms, tools and food loaded),
measured in the same run, and their ratio (target: at most 1.5). Beside them, the floor:
the same bare stepping plus the PyBullet calls a two-arm probe must make every step (read
both arms' joints, set both arms' torques, read both grasp frames and tool holds, push on
tools and food) and no arithmetic, as a ratio to bare stepping: no probe that drives the
arms from Python at every step can go below it. With ``--dataset`` it also times generating
the 941-probe data set from scratch (target: at most 90 s on 2 cores).

    python benchmarks/bench_probe.py [--repeats 5] [--dataset] [--workers 2] [--json]
        [--robots panda,pr2]

``--json`` prints one object: ``{"ratio": {action: probe/bare}, "floor": {action:
floor/bare}, "probe_us_per_step": {...}, "bare_us_per_step": {...}, "dataset_s": ...}``
(medians over the repeats). ``--robots`` measures the same probes for each robot profile
(:mod:`beliefplan.sim.robots`), interleaved, and adds ``"by_robot": {robot: {action:
probe/bare}}`` and ``"profile_cost": {robot: its median ratio / the Panda's}`` (target: a
profile costs at most 5 % beyond the Panda's).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import numpy as np

from beliefplan.sim import INFO_ACTIONS, Kitchen
from beliefplan.sim._bullet import p
from beliefplan.sim.arm import EE_LINK, FT_JOINT, N_JOINTS

CATEGORIES = ("apple", "bread", "cream_cheese", "banana")


def _still(kitchen: Kitchen) -> None:
    """Motors off, velocities zeroed and gravity off, so the arms stay put without any motor
    constraint or contact for the solver (gravity comes back with :func:`_weigh`)."""
    c = kitchen.client
    joints = list(range(N_JOINTS))
    for arm in kitchen.arms.values():
        for j in joints:
            q = p.getJointState(arm.robot, j, physicsClientId=c)[0]
            p.resetJointState(arm.robot, j, q, 0.0, physicsClientId=c)
        p.setJointMotorControlArray(arm.robot, joints, p.VELOCITY_CONTROL,
                                    forces=[0.0] * N_JOINTS, physicsClientId=c)
    p.setGravity(0, 0, 0, physicsClientId=c)


def _weigh(kitchen: Kitchen) -> None:
    p.setGravity(0, 0, -9.81, physicsClientId=kitchen.client)


def bare_step_time(kitchen: Kitchen, n_steps: int) -> float:
    """Seconds for ``n_steps`` plain ``stepSimulation`` calls of the kitchen as the last
    probe left it (arms, held tools and food loaded).

    The conservative baseline (:func:`_still`): nothing in Python runs between steps.
    """
    c = kitchen.client
    _still(kitchen)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        p.stepSimulation(physicsClientId=c)
    elapsed = time.perf_counter() - t0
    _weigh(kitchen)
    return elapsed


def api_floor_time(kitchen: Kitchen, n_steps: int) -> float:
    """Seconds for ``n_steps`` bare steps (as :func:`bare_step_time`) each preceded by the
    PyBullet calls of a two-arm probe step, with constant inputs and no arithmetic."""
    c = kitchen.client
    robots = [kitchen.arms[n].robot for n in ("left", "right")]
    holds = [kitchen.arms[n].constraint for n in ("left", "right")]
    tools = [kitchen.arms[n].tool for n in ("left", "right")]
    joints, read = list(range(N_JOINTS)), [*range(N_JOINTS), FT_JOINT]
    zeros, push = [0.0] * N_JOINTS, [0.0, 0.0, 0.0]
    food, where = kitchen._food_body, [0.0, 0.0, 0.5]
    _still(kitchen)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        for r in robots:
            p.getJointStates(r, read, physicsClientId=c)
        for r in robots:
            p.setJointMotorControlArray(r, joints, p.TORQUE_CONTROL, forces=zeros,
                                        physicsClientId=c)
        for r in robots:
            p.getMatrixFromQuaternion(p.getLinkState(r, EE_LINK, physicsClientId=c)[5])
        for t in tools:
            if t is not None:
                p.applyExternalForce(t, -1, push, where, p.WORLD_FRAME, physicsClientId=c)
                p.applyExternalForce(food, -1, push, where, p.WORLD_FRAME,
                                     physicsClientId=c)
        p.stepSimulation(physicsClientId=c)
        for h in holds:
            if h is not None:
                p.getConstraintState(h, physicsClientId=c)
    elapsed = time.perf_counter() - t0
    _weigh(kitchen)
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--dataset", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--robots", default=None,
                        help="comma list of robot profiles to compare (e.g. panda,pr2)")
    args = parser.parse_args()
    if args.robots:
        _compare_robots(args)
        return
    kitchen = Kitchen(seed=0)
    rng = np.random.default_rng(0)
    out = {"ratio": {}, "floor": {}, "probe_us_per_step": {}, "bare_us_per_step": {},
           "repeats": args.repeats}
    if not args.json:
        print(f"{'action':8s} {'steps':>6s} {'probe us/step':>14s} {'bare us/step':>13s} "
              f"{'ratio':>6s} {'floor':>6s}")
    all_ratios = []
    for action in INFO_ACTIONS:
        ratios, floors, probe_us, bare_us, steps = [], [], [], [], 0
        for r in range(args.repeats):
            obj = kitchen.sample_object(CATEGORIES[r % len(CATEGORIES)], rng=rng)
            t0 = time.perf_counter()
            rec = kitchen.probe(obj, action, rng=rng)
            t_probe = time.perf_counter() - t0
            steps = rec.meta["sim_steps"]
            t_bare = bare_step_time(kitchen, steps)
            floors.append(api_floor_time(kitchen, steps) / t_bare)
            probe_us.append(t_probe / steps * 1e6)
            bare_us.append(t_bare / steps * 1e6)
            ratios.append(t_probe / t_bare)
        all_ratios.extend(ratios)
        out["ratio"][action] = statistics.median(ratios)
        out["floor"][action] = statistics.median(floors)
        out["probe_us_per_step"][action] = statistics.median(probe_us)
        out["bare_us_per_step"][action] = statistics.median(bare_us)
        if not args.json:
            print(f"{action:8s} {steps:6d} {statistics.median(probe_us):14.1f} "
                  f"{statistics.median(bare_us):13.1f} {statistics.median(ratios):6.2f} "
                  f"{statistics.median(floors):6.2f}")
    if not args.json:
        print(f"median ratio over all probes: {statistics.median(all_ratios):.2f} "
              f"(max {max(all_ratios):.2f}; target <= 1.5)")
    kitchen.close()
    if args.dataset:
        from beliefplan.data.dataset import DatasetConfig, generate

        with tempfile.TemporaryDirectory():
            t0 = time.perf_counter()
            ds = generate(DatasetConfig(), workers=args.workers, progress=False)
            dt = time.perf_counter() - t0
        out["dataset_s"] = dt
        if not args.json:
            print(f"data set: {len(ds)} probes on {ds.n_instances} instances in {dt:.1f} s "
                  f"with {args.workers} workers (target <= 90 s on 2 cores)")
    if args.json:
        print(json.dumps(out))


def _compare_robots(args) -> None:
    """Probe/bare ratios of the same objects and noise under each robot, interleaved."""
    robots = args.robots.split(",")
    kitchens = {r: Kitchen(seed=0, robot=r) for r in robots}
    ratios = {r: {a: [] for a in INFO_ACTIONS} for r in robots}
    for rep in range(args.repeats):
        for action in INFO_ACTIONS:
            for r, kitchen in kitchens.items():
                rng = np.random.default_rng([rep, INFO_ACTIONS.index(action)])
                obj = kitchen.sample_object(CATEGORIES[rep % len(CATEGORIES)], rng=rng)
                t0 = time.perf_counter()
                rec = kitchen.probe(obj, action, rng=rng)
                t_probe = time.perf_counter() - t0
                ratios[r][action].append(t_probe / bare_step_time(kitchen,
                                                                  rec.meta["sim_steps"]))
    for kitchen in kitchens.values():
        kitchen.close()
    by_robot = {r: {a: statistics.median(v) for a, v in per.items()}
                for r, per in ratios.items()}
    overall = {r: statistics.median([x for v in per.values() for x in v])
               for r, per in ratios.items()}
    base = overall.get("panda", overall[robots[0]])
    out = {"by_robot": by_robot, "profile_cost": {r: overall[r] / base for r in robots},
           "repeats": args.repeats}
    if args.json:
        print(json.dumps(out))
        return
    for r in robots:
        print(f"{r:6s} " + " ".join(f"{a} {by_robot[r][a]:.2f}" for a in INFO_ACTIONS)
              + f"  median {overall[r]:.2f} ({out['profile_cost'][r]:.3f} x the Panda's; "
              "target <= 1.05)")


if __name__ == "__main__":
    main()
