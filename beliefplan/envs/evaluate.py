"""Evaluate policies and the package's planners on the same episodes of a FoodProbe env.

An RL user compares a learned policy with the planners on the same held-out instances, the
same subgoals and the same noise streams: :func:`evaluation_episodes` lists them (every
instance of the env's bank split with every subgoal, per seed), :func:`run_episode` plays
one with a policy, :func:`planner_policy` turns a registered planner into one (it reads the
env's belief and probe history, as in the runner's trials) and :func:`summarize` counts
the food task's figures with Wilson intervals.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from beliefplan.errors import InvalidInputError

__all__ = ["Episode", "PlannerPolicy", "evaluation_episodes", "oracle_episode",
           "planner_policy", "run_episode", "summarize"]


@dataclass(frozen=True)
class Episode:
    """How one evaluation episode ended.

    ``result`` is ``"success"`` (a task action that worked), ``"failure"`` (one that failed,
    or a task action of another subgoal) or ``"undecided"`` (no task action within the
    steps, or the policy stopped).
    """

    seed: int
    instance: int
    subgoal: str
    actions: tuple
    result: str
    ret: float


def evaluation_episodes(env, seeds: Sequence[int]) -> list[tuple[int, dict]]:
    """``(seed, options)`` of every instance of the env's bank split with every subgoal, per
    seed (the seed draws each probe's noise repeat)."""
    if env.bank is None:
        raise InvalidInputError("evaluation episodes list a bank split's instances; this "
                                "environment is mode='live'")
    cats = env.bank.categories[env.bank.indices(env.split)]
    out = []
    for seed in seeds:
        for i, cat in enumerate(cats.tolist()):
            if cat not in env.categories:
                continue
            for k, sub in enumerate(env.subgoals):
                # one stream per episode, whatever the order the episodes are played in
                ep_seed = int(np.random.SeedSequence([int(seed), i, k]).generate_state(1)[0])
                out.append((ep_seed, {"instance": i, "subgoal": sub}))
    return out


def run_episode(env, policy: Callable, seed: int, options: dict) -> Episode:
    """Play one episode; ``policy(env, obs, info)`` gives an action index, or None to stop
    (a policy with a ``reset()`` method is reset first)."""
    obs, info = env.reset(seed=seed, options=options)
    if hasattr(policy, "reset"):
        policy.reset()
    actions, ret, result = [], 0.0, "undecided"
    while True:
        a = policy(env, obs, info)
        if a is None:
            break
        obs, reward, terminated, truncated, info = env.step(int(a))
        actions.append(env.actions[int(a)])
        ret += float(reward)
        if terminated:
            result = "success" if info["success"] else "failure"
        if terminated or truncated:
            break
    return Episode(int(seed), int(options.get("instance", -1)), options.get("subgoal", ""),
                   tuple(actions), result, ret)


class PlannerPolicy:
    """A policy that asks a planner built on ``env.table``, as the runner's trials do: it
    reads the env's belief and probe history; None (the planner stops) ends the episode
    undecided. :func:`run_episode` resets it at each episode's start."""

    def __init__(self, planner, rng: np.random.Generator):
        self.planner, self.rng = planner, rng

    def reset(self) -> None:
        self.planner.reset()

    def __call__(self, env, obs, info):
        name = self.planner.choose(env.belief, info["subgoal"], self.rng, env.history)
        return None if name is None else env.actions.index(name)


def planner_policy(planner, rng: np.random.Generator) -> PlannerPolicy:
    """:class:`PlannerPolicy` of a planner and its decision stream."""
    return PlannerPolicy(planner, rng)


def oracle_episode(env, seed: int, options: dict) -> Episode:
    """The clairvoyant bound: success when any task action of the subgoal works on the
    fresh instance (the bank's state 0)."""
    _, info = env.reset(seed=seed, options=options)
    bank = env.bank
    row = bank.indices(env.split)[info["instance"]]
    acts = env.table.actions_for(info["subgoal"])
    works = [a for a in acts
             if bank.success[row, 0, bank.meta["task_actions"].index(a)]]
    return Episode(int(seed), info["instance"], info["subgoal"], tuple(works[:1]),
                   "success" if works else "failure", 0.0)


def summarize(episodes: Sequence[Episode]) -> dict:
    """Success, failure and undecided counts and rates with 95 % Wilson intervals."""
    from beliefplan.experiment.statistics import wilson_interval

    n = len(episodes)
    out = {"episodes": n, "mean_return": float(np.mean([e.ret for e in episodes])) if n else 0.0,
           "mean_steps": float(np.mean([len(e.actions) for e in episodes])) if n else 0.0}
    for key in ("success", "failure", "undecided"):
        k = sum(e.result == key for e in episodes)
        lo, hi = wilson_interval(k, n)
        out[key] = {"count": int(k), "rate": k / n if n else 0.0, "ci95": [lo, hi]}
    return out
