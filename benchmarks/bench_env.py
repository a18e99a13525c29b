"""Environment steps per second: live kitchen against the probe bank, one and two workers.

Every mode plays the same random policy over the actions the episode's subgoal allows
(``info["action_mask"]``) in ``beliefplan/FoodProbe-v0`` on the food task's settings (every
subgoal, 3 steps, a probe cost of -0.05), with the default models and the default probe
bank (built first if it is not cached: about 25 minutes on 2 cores). Measured in one run:

- ``live``: ``mode="live"``, one process (every probe and task action in PyBullet);
- ``bank``: ``mode="bank"``, one process held to one BLAS thread (one core);
- ``bank_vec2``: two bank environments in a ``gymnasium.vector.AsyncVectorEnv`` (two worker
  processes), counting both environments' steps (the steps that reset an ended episode are
  not counted);
- ``bank_sync2``: the same two in a ``SyncVectorEnv`` (one process, one core): what the
  vector's bookkeeping costs without the worker processes.

Targets (issue 27): ``bank`` at least 1,000 steps/s, ``bank_vec2`` above ``bank``. A
profile of the bank mode's steps says where the time goes (``profile``: the share of the
cumulative time in the belief update, the observation's Gaussian checks, building the
observation vector and the rest).

    python benchmarks/bench_env.py [--live-steps 60] [--bank-steps 20000] [--json]

``--json`` prints ``{"steps_per_s": {"live": ..., "bank": ..., "bank_sync2": ...,
"bank_vec2": ...},
"ratios": {"bank_over_live": ..., "vec2_over_bank": ...}, "profile": {...},
"bank": {"key": ..., "bytes": ..., "instances": ...}}``.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time

import numpy as np

ENV_KW = {"info_reward": -0.05, "max_steps": 3}


def _models_and_bank():
    from beliefplan.experiment.bank import load_or_build_bank
    from beliefplan.experiment.models import fit_models

    models = fit_models(progress=False)
    return models, load_or_build_bank(models, progress=True)


def _play(env, n_steps: int, seed: int) -> float:
    """Steps per second of the masked random policy over ``n_steps`` steps."""
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        a = int(rng.choice(np.flatnonzero(info["action_mask"])))
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            _, info = env.reset()
    return n_steps / (time.perf_counter() - t0)


def _play_vec(make, n_steps: int, seed: int, sync: bool = False) -> float:
    """Counted steps per second of two envs in an AsyncVectorEnv (a SyncVectorEnv: one
    process, so the vector's own bookkeeping without the worker processes)."""
    import gymnasium as gym

    kind = gym.vector.SyncVectorEnv if sync else gym.vector.AsyncVectorEnv
    vec = kind([make, make])
    try:
        rng = np.random.default_rng(seed)
        _, info = vec.reset(seed=[seed, seed + 1])
        done = np.zeros(2, dtype=bool)
        counted, t0 = 0, time.perf_counter()
        while counted < n_steps:
            masks = info["action_mask"]
            acts = np.array([int(rng.choice(np.flatnonzero(m))) for m in masks])
            _, _, term, trunc, info = vec.step(acts)
            counted += int((~done).sum())  # an ended env's next step only resets it
            done = term | trunc
        return counted / (time.perf_counter() - t0)
    finally:
        vec.close()


def _profile(env, n_steps: int) -> dict:
    prof = cProfile.Profile()
    prof.enable()
    _play(env, n_steps, 1)
    prof.disable()
    stats = pstats.Stats(prof).stats
    total = sum(v[2] for v in stats.values())  # tottime
    parts = {"belief_update": "update", "observation_checks": "__post_init__",
             "observation_vector": "fill_observation"}
    out = {}
    for label, fn in parts.items():
        cum = [v[3] for (path, _, name), v in stats.items()
               if name == fn and ("mixture" in path or "base" in path or "layout" in path)]
        out[label] = round(max(cum, default=0.0) / total, 3) if total else 0.0
    out["rest"] = round(max(0.0, 1 - sum(out.values())), 3)
    return out


def main(argv=None) -> int:
    from threadpoolctl import threadpool_limits

    from beliefplan.envs import FoodProbeEnv

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--live-steps", type=int, default=60)
    ap.add_argument("--bank-steps", type=int, default=20000)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    models, bank = _models_and_bank()

    def make():
        return FoodProbeEnv(models=models, mode="bank", bank=bank, **ENV_KW)

    live = FoodProbeEnv(models=models, **ENV_KW)
    rates = {"live": _play(live, args.live_steps, 0)}
    live.close()
    with threadpool_limits(1):
        env = make()
        _play(env, 500, 2)  # warm up
        rates["bank"] = _play(env, args.bank_steps, 0)
        profile = _profile(env, min(args.bank_steps, 5000))
        rates["bank_sync2"] = _play_vec(make, args.bank_steps, 0, sync=True)
    rates["bank_vec2"] = _play_vec(make, args.bank_steps, 0)
    out = {"steps_per_s": {k: round(v, 1) for k, v in rates.items()},
           "ratios": {"bank_over_live": round(rates["bank"] / rates["live"], 1),
                      "vec2_over_bank": round(rates["bank_vec2"] / rates["bank"], 2)},
           "profile": profile,
           "bank": {"key": bank.meta["key"], "bytes": bank.nbytes,
                    "train": len(bank.indices("train")), "test": len(bank.indices("test")),
                    "repeats": bank.repeats, "steps": bank.meta["steps"]}}
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out["steps_per_s"].items():
            print(f"{k:>10}: {v:10.1f} steps/s")
        print(f"bank / live {out['ratios']['bank_over_live']}x; two workers / one "
              f"{out['ratios']['vec2_over_bank']}x; profile {profile}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
