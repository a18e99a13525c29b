"""PPO against the paper's planners on the food task, in the probe bank.

Trains sb3-contrib's MaskablePPO (Stable-Baselines3; ``pip install 'beliefplan[rl]'``) on
the bank's training split (new instances of the training categories) of
``beliefplan/FoodProbe-v0`` in ``mode="bank"``, on the food task's settings: every subgoal,
3 steps, a probe costs ``--probe-cost`` (the expert table's info rewards would pay for
probing until the steps run out), a failed or wrong task action -1, a task action that
works its expert-table reward. The masks are the subgoal's (``env.action_masks()``).

Every ``--eval-every`` steps the policy (deterministic, masked) plays the evaluation
episodes: every held-out instance of the bank's test split (the food task's objects) with
every subgoal, once per evaluation seed (the seed draws each probe's noise repeat). The
greedy planner, SVR-NN and Random (built on the env's table, as the runner builds them) and
the clairvoyant oracle (some task action of the subgoal works on the fresh object) play the
same episodes. Reported: success, failure (a task action that failed within the 3 steps)
and undecided counts with 95 % Wilson intervals, the learning curve, and each final PPO
policy paired with greedy and SVR-NN on the same episodes (exact McNemar tests of success
and of failure: ``paired``).

    pip install 'beliefplan[rl]'
    python benchmarks/rl_baselines.py [--steps 100000] [--eval-every 10000]
        [--train-seeds 0,1,2] [--eval-seeds 1-3] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

PLANNERS = ("greedy", "svr-nn", "random")
#: The planners each final PPO policy is paired with (McNemar on the same episodes).
PAIRED_WITH = ("greedy", "svr-nn")


def _seeds(text: str) -> list[int]:
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def _env(models, bank, split, probe_cost):
    from beliefplan.envs import FoodProbeEnv

    return FoodProbeEnv(models=models, mode="bank", bank=bank, split=split, max_steps=3,
                        info_reward=-probe_cost)


def _policy(model):
    def act(env, obs, info):
        a, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=True)
        return int(a)

    return act


def _play(env, policy, episodes) -> list:
    from beliefplan.envs.evaluate import run_episode

    return [run_episode(env, policy, s, o) for s, o in episodes]


def _evaluate(env, policy, episodes):
    from beliefplan.envs.evaluate import summarize

    return summarize(_play(env, policy, episodes))


def _paired(name_a: str, a: list, name_b: str, b: list) -> list[dict]:
    """Exact McNemar tests of two strategies' results on the same episodes, for success
    and for failure: the discordant episodes each way and the two-sided p."""
    from beliefplan.experiment.statistics import mcnemar_p

    out = []
    for metric in ("success", "failure"):
        ya = np.array([e.result == metric for e in a])
        yb = np.array([e.result == metric for e in b])
        a_only, b_only = int((ya & ~yb).sum()), int((~ya & yb).sum())
        out.append({"a": name_a, "b": name_b, "metric": metric, "a_only": a_only,
                    "b_only": b_only, "p": mcnemar_p(a_only, b_only)})
    return out


def _curve_point(steps, summary):
    return {"steps": int(steps), **{k: summary[k] for k in ("success", "failure",
                                                              "undecided")},
            "mean_return": summary["mean_return"], "mean_steps": summary["mean_steps"]}


def main(argv=None) -> int:
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    from beliefplan.envs.evaluate import (
        evaluation_episodes,
        oracle_episode,
        planner_policy,
        summarize,
    )
    from beliefplan.experiment.bank import load_or_build_bank
    from beliefplan.experiment.models import fit_models

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--eval-every", type=int, default=10_000)
    ap.add_argument("--train-seeds", default="0,1,2")
    ap.add_argument("--eval-seeds", default="1-3")
    ap.add_argument("--probe-cost", type=float, default=0.05)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    models = fit_models(progress=False)
    bank = load_or_build_bank(models, progress=not args.json)
    test = _env(models, bank, "test", args.probe_cost)
    episodes = evaluation_episodes(test, _seeds(args.eval_seeds))

    planners, played = {}, {}
    for k, name in enumerate(PLANNERS):
        planner = test.decision_setup.planner(name, max_steps=3)
        played[name] = _play(test, planner_policy(planner, np.random.default_rng(k)),
                             episodes)
        planners[name] = summarize(played[name])
    oracle = summarize([oracle_episode(test, s, o) for s, o in episodes])

    class Evaluate(BaseCallback):
        """The evaluation episodes every ``--eval-every`` steps, into ``curve``."""

        def __init__(self, curve):
            super().__init__()
            self.curve, self.last = curve, None

        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_every == 0:
                self.last = _play(test, _policy(self.model), episodes)
                self.curve.append(_curve_point(self.num_timesteps, summarize(self.last)))
            return True

    runs, paired = [], []
    for seed in _seeds(args.train_seeds):
        curve = []

        train = _env(models, bank, "train", args.probe_cost)
        train.reset(seed=seed)
        model = MaskablePPO("MlpPolicy", train, seed=seed, verbose=0, device="cpu")
        curve.append(_curve_point(0, _evaluate(test, _policy(model), episodes)))
        t0 = time.perf_counter()
        callback = Evaluate(curve)
        model.learn(total_timesteps=args.steps, callback=callback)
        runs.append({"seed": seed, "train_s": round(time.perf_counter() - t0, 1),
                     "curve": curve})
        last = callback.last or _play(test, _policy(model), episodes)
        for name in PAIRED_WITH:
            paired += _paired(f"ppo seed {seed}", last, name, played[name])
        train.close()
    final = [r["curve"][-1] for r in runs]
    out = {
        "settings": {"steps": args.steps, "eval_every": args.eval_every,
                     "train_seeds": _seeds(args.train_seeds),
                     "eval_seeds": _seeds(args.eval_seeds), "probe_cost": args.probe_cost,
                     "episodes": len(episodes), "algorithm": "sb3-contrib MaskablePPO "
                     "(MlpPolicy, default hyperparameters)",
                     "bank": {"key": bank.meta["key"], "train": len(bank.indices("train")),
                              "test": len(bank.indices("test")), "repeats": bank.repeats}},
        "planners": planners, "oracle": oracle, "ppo": runs, "paired": paired,
        "ppo_final_success_rate": [f["success"]["rate"] for f in final],
        "ppo_final_failure_rate": [f["failure"]["rate"] for f in final],
        "total_s": round(time.perf_counter() - t_start, 1)}
    if args.json:
        print(json.dumps(out))
    else:
        for name, s in planners.items():
            print(f"{name:>8}: success {s['success']['rate']:.3f}, failure "
                  f"{s['failure']['rate']:.3f}")
        print(f"  oracle: success {oracle['success']['rate']:.3f}")
        for r in runs:
            f = r["curve"][-1]
            print(f"PPO seed {r['seed']}: success {f['success']['rate']:.3f}, failure "
                  f"{f['failure']['rate']:.3f} after {f['steps']} steps ({r['train_s']} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
