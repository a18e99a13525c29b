"""Environment steps per second: live kitchen against the probe bank, one and two workers.

Every mode plays the same random policy over the actions the episode's subgoal allows
(``info["action_mask"]``) in ``beliefplan/FoodProbe-v0`` on the food task's settings (every
subgoal, 3 steps, a probe cost of -0.05), with the default models and the default probe
bank (built first if it is not cached: about 25 minutes on 2 cores). Measured in one run,
the bank modes ``--rounds`` times in turn (each figure the median; the machine is shared):

- ``live``: ``mode="live"``, one process (every probe and task action in PyBullet);
- ``bank``: ``mode="bank"``, one process held to one BLAS thread (one core);
- ``bank_vec2``: two bank environments in a ``gymnasium.vector.AsyncVectorEnv`` (two worker
  processes), counting both environments' steps (the steps that reset an ended episode are
  not counted);
- ``bank_sync2``: the same two in a ``SyncVectorEnv`` (one process, one core): what the
  vector's bookkeeping costs without the worker processes;
- ``bank_batched2``: ``2 * --envs-per-worker`` bank environments (default 64) in a
  :class:`beliefplan.envs.BatchedAsyncVectorEnv` of two workers, which pays one round trip
  per worker and step instead of one per environment; ``bank_sync64`` the same 64 in a
  ``SyncVectorEnv`` (one core), so ``batched2_over_sync64`` is what the second core adds;
- ``live_vec2``: two live environments in an ``AsyncVectorEnv`` (``--live-steps`` counted
  steps), where a step's physics dwarfs the round trip.

Targets (issue 27): ``bank`` at least 1,000 steps/s; two workers above one core. A
profile of the bank mode's steps says where the time goes (``profile``: the share of the
cumulative time in the belief update, the observation's Gaussian checks, building the
observation vector and the rest).

    python benchmarks/bench_env.py [--live-steps 60] [--bank-steps 10000]
                                   [--envs-per-worker 32] [--rounds 5] [--json]

``--json`` prints ``{"steps_per_s": {"live": ..., "bank": ..., "bank_sync2": ...,
"bank_sync64": ..., "bank_vec2": ..., "bank_batched2": ..., "live_vec2": ...},
"ratios": {"bank_over_live": ..., "vec2_over_bank": ..., "batched2_over_bank": ...,
"batched2_over_sync64": ..., "live_vec2_over_live": ...}, "profile": {...},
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


def _masked_random(rng, masks) -> np.ndarray:
    """One uniformly drawn allowed action per row of ``masks`` ((n, A), nonzero where
    allowed), in one call for a whole vector as a learner's batched policy would."""
    keys = rng.random(masks.shape)
    keys[~np.asarray(masks, dtype=bool)] = -1.0
    return keys.argmax(axis=1)


def _play(env, n_steps: int, seed: int) -> float:
    """Steps per second of the masked random policy over ``n_steps`` steps."""
    rng = np.random.default_rng(seed)
    _, info = env.reset(seed=seed)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        a = int(_masked_random(rng, info["action_mask"][None])[0])
        _, _, term, trunc, info = env.step(a)
        if term or trunc:
            _, info = env.reset()
    return n_steps / (time.perf_counter() - t0)


def _play_vec(vec, n_steps: int, seed: int) -> float:
    """Counted steps per second of a vector env under the masked random policy (the steps
    that only reset an ended episode are not counted); closes ``vec``."""
    try:
        rng = np.random.default_rng(seed)
        _, info = vec.reset(seed=seed)
        done = np.zeros(vec.num_envs, dtype=bool)
        counted, t0 = 0, time.perf_counter()
        while counted < n_steps:
            _, _, term, trunc, info = vec.step(_masked_random(rng, info["action_mask"]))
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
    import gymnasium as gym
    from threadpoolctl import threadpool_limits

    from beliefplan.envs import BatchedAsyncVectorEnv, FoodProbeEnv

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--live-steps", type=int, default=60)
    ap.add_argument("--bank-steps", type=int, default=10000)
    ap.add_argument("--envs-per-worker", type=int, default=32)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    models, bank = _models_and_bank()

    def make():
        return FoodProbeEnv(models=models, mode="bank", bank=bank, **ENV_KW)

    def make_live():
        return FoodProbeEnv(models=models, **ENV_KW)

    k2 = 2 * args.envs_per_worker
    live = make_live()
    rates = {"live": _play(live, args.live_steps, 0)}
    live.close()
    with threadpool_limits(1):
        env = make()
        _play(env, 500, 2)  # warm up
        profile = _profile(env, min(args.bank_steps, 5000))
        # the workers fork inside the limit: one BLAS thread each, two cores in all
        modes = {"bank": lambda: _play(env, args.bank_steps, 0),
                 "bank_sync2": lambda: _play_vec(gym.vector.SyncVectorEnv([make] * 2),
                                                 args.bank_steps, 0),
                 f"bank_sync{k2}": lambda: _play_vec(gym.vector.SyncVectorEnv([make] * k2),
                                                     args.bank_steps, 0),
                 "bank_vec2": lambda: _play_vec(gym.vector.AsyncVectorEnv([make] * 2),
                                                args.bank_steps, 0),
                 "bank_batched2": lambda: _play_vec(
                     BatchedAsyncVectorEnv([make] * k2, workers=2), args.bank_steps, 0)}
        # the machine is shared: every mode once per round, the median over the rounds
        runs = {name: [] for name in modes}
        for _ in range(args.rounds):
            for name, play in modes.items():
                runs[name].append(play())
        rates.update({name: float(np.median(r)) for name, r in runs.items()})
        rates["live_vec2"] = _play_vec(gym.vector.AsyncVectorEnv([make_live] * 2),
                                       args.live_steps, 0)
    out = {"steps_per_s": {k: round(v, 1) for k, v in rates.items()},
           "ratios": {"bank_over_live": round(rates["bank"] / rates["live"], 1),
                      "vec2_over_bank": round(rates["bank_vec2"] / rates["bank"], 2),
                      "batched2_over_bank": round(rates["bank_batched2"] / rates["bank"], 2),
                      f"batched2_over_sync{k2}": round(rates["bank_batched2"]
                                                       / rates[f"bank_sync{k2}"], 2),
                      "live_vec2_over_live": round(rates["live_vec2"] / rates["live"], 2)},
           "rounds": {k: [round(v, 1) for v in r] for k, r in runs.items()},
           "profile": profile,
           "bank": {"key": bank.meta["key"], "bytes": bank.nbytes,
                    "train": len(bank.indices("train")), "test": len(bank.indices("test")),
                    "repeats": bank.repeats, "steps": bank.meta["steps"]}}
    if args.json:
        print(json.dumps(out))
    else:
        for k, v in out["steps_per_s"].items():
            print(f"{k:>10}: {v:10.1f} steps/s")
        print(f"ratios {out['ratios']}; profile {profile}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
