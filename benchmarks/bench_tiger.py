"""POUCT on Tiger: our array-backed search against pomdp_py's POUCT, in one run.

Both planners get the same budget (simulations per decision), depth, exploration constant
(50, as in pomdp_py's Tiger example), discount 0.95 and uniform random rollouts, on the
repeated Tiger (pomdp_py's form: the tiger is placed anew after a door opens).

* Speed: simulations per second of a fresh search from b = 0.5, at depth 3, 10 and 20.
* Ceiling: simulations per second of no search at all, only the model steps a simulation
  of ours takes (the same count, uniform actions from the same block-drawn stream): no
  search that calls this Python model once per step can exceed it, so its ratio to
  pomdp_py's speed bounds every such search's speedup.
* Value: mean discounted return over seeded 20-step episodes, with its standard error
  (a 20-step Tiger return has a spread of about 35, so telling two planners apart takes
  hundreds of episodes); ours keeps a particle
  belief (1000 particles, POMCP's posterior with rejection top-up), pomdp_py an exact
  histogram belief; both keep the subtree of the real action and observation.

    python benchmarks/bench_tiger.py [--sims 2000] [--repeats 5] [--episodes 300]
        [--episode-sims 500] [--json]

``--json`` prints one object: ``{"speedup": {depth: ours/pomdp_py sims per second},
"ceiling": {depth: steps-only/pomdp_py sims per second}, "sims_per_s": {"ours": {depth:
...}, "pomdp_py": {...}, "steps_only": {...}}, "value": {"ours": {depth: [mean,
standard error]}, "pomdp_py": {...}}, ...}`` (pomdp_py's entries absent without it).

pomdp_py is installed only for this benchmark (``pip install pomdp-py``), not a project
dependency; without it the table shows ours only. pomdp_py draws from the global
``random`` module, so it is seeded here (our planner takes numpy Generators only); its Tiger
also orders its actions by Python's string hashing, so its figures repeat only under a fixed
``PYTHONHASHSEED``.
"""

from __future__ import annotations

import argparse
import json
import random
import time

import numpy as np

from beliefplan.planning.pomcp import POUCT, UniformStream
from beliefplan.planning.tiger import TigerModel

DEPTHS = (3, 10, 20)
EXPLORATION, GAMMA, STEPS = 50.0, 0.95, 20

try:
    import pomdp_py
    from pomdp_py.problems.tiger.tiger_problem import (
        TigerObservation,
        make_tiger,
    )
except ImportError as err:  # the comparison is optional
    pomdp_py, POMDP_PY_ERROR = None, err
else:
    POMDP_PY_ERROR = None

ACTION_NAMES = ("listen", "open-left", "open-right")
STATE_NAMES = ("tiger-left", "tiger-right")


# -- ours -----------------------------------------------------------------------------


def ours_speed(depth: int, sims: int, repeats: int) -> float:
    model = TigerModel(episodic=False)
    belief = model.particles(0.5, 1000)
    planner = POUCT(model, simulations=sims, depth=depth, exploration=EXPLORATION)
    rng = np.random.default_rng(0)
    planner.search(belief, rng)  # warm up
    t0 = time.perf_counter()
    for _ in range(repeats):
        planner.search(belief, rng)
    return sims * repeats / (time.perf_counter() - t0)


def steps_only_speed(depth: int, sims: int, repeats: int) -> float:
    """Simulations per second if a simulation were only its model steps (see the module)."""
    calls = [0]

    class Counting(TigerModel):
        def step(self, state, action, rng):
            calls[0] += 1
            return super().step(state, action, rng)

    model = Counting(episodic=False)
    POUCT(model, simulations=sims, depth=depth, exploration=EXPLORATION).search(
        model.particles(0.5, 1000), np.random.default_rng(0))
    steps = calls[0] * repeats
    plain = TigerModel(episodic=False)
    step, stream, n_a = plain.step, UniformStream(np.random.default_rng(0)), plain.n_actions
    state = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        state = step(state, int(stream.random() * n_a), stream)[0]
    return sims * repeats / (time.perf_counter() - t0)


def _mean_se(returns: list) -> tuple[float, float]:
    r = np.asarray(returns, dtype=float)
    se = float(r.std(ddof=1) / np.sqrt(len(r))) if len(r) > 1 else np.nan
    return float(r.mean()), se


def ours_value(depth: int, sims: int, episodes: int, seed: int) -> tuple[float, float]:
    model = TigerModel(episodic=False)
    planner = POUCT(model, simulations=sims, depth=depth, exploration=EXPLORATION)
    rng, env_rng = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    env = UniformStream(env_rng)
    returns = []
    for _ in range(episodes):
        state, belief, ret, g = env.integers(2), model.particles(0.5, 1000), 0.0, 1.0
        kept = False
        for _ in range(STEPS):
            action = planner.search(belief, rng, keep_tree=kept).action
            state_next, obs, reward, _ = model.step(state, action, env)
            ret += g * reward
            g *= GAMMA
            belief = planner.posterior(action, obs, 1000, rng, belief=belief)
            kept = planner.advance(action, obs)  # reuse the subtree, as pomdp_py does
            state = state_next
        returns.append(ret)
    return _mean_se(returns)


# -- pomdp_py -------------------------------------------------------------------------


def _pomdp_planner(depth: int, sims: int, agent):
    return pomdp_py.POUCT(max_depth=depth, discount_factor=GAMMA, num_sims=sims,
                          exploration_const=EXPLORATION, rollout_policy=agent.policy_model)


def theirs_speed(depth: int, sims: int, repeats: int) -> float:
    random.seed(0)
    tiger = make_tiger()
    planner = _pomdp_planner(depth, sims, tiger.agent)
    tiger.agent.tree = None
    planner.plan(tiger.agent)  # warm up
    t0 = time.perf_counter()
    for _ in range(repeats):
        tiger.agent.tree = None  # a fresh search each time, as ours
        planner.plan(tiger.agent)
    return sims * repeats / (time.perf_counter() - t0)


def theirs_value(depth: int, sims: int, episodes: int, seed: int) -> tuple[float, float]:
    random.seed(seed)
    model = TigerModel(episodic=False)  # the environment, with its own generator
    env = UniformStream(np.random.default_rng(seed + 1))
    returns = []
    for _ in range(episodes):
        state = env.integers(2)
        tiger = make_tiger(init_state=STATE_NAMES[state])
        agent = tiger.agent
        planner = _pomdp_planner(depth, sims, agent)
        ret, g = 0.0, 1.0
        for _ in range(STEPS):
            action = planner.plan(agent)
            a = ACTION_NAMES.index(action.name)
            state, obs, reward, _ = model.step(state, a, env)
            ret += g * reward
            g *= GAMMA
            observation = TigerObservation(STATE_NAMES[obs])
            agent.update_history(action, observation)
            planner.update(agent, action, observation)
            agent.set_belief(pomdp_py.update_histogram_belief(
                agent.cur_belief, action, observation, agent.observation_model,
                agent.transition_model))
        returns.append(ret)
    return _mean_se(returns)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sims", type=int, default=2000, help="simulations per timed search")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--episode-sims", type=int, default=500)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    out = {"sims": args.sims, "repeats": args.repeats, "episodes": args.episodes,
           "episode_sims": args.episode_sims, "speedup": {}, "ceiling": {},
           "sims_per_s": {"ours": {}, "pomdp_py": {}, "steps_only": {}},
           "value": {"ours": {}, "pomdp_py": {}}}
    if not args.json:
        if pomdp_py is None:
            print(f"pomdp_py unavailable ({POMDP_PY_ERROR}); reporting ours only")
        print(f"Tiger (repeated), exploration {EXPLORATION}, random rollouts; speed at "
              f"{args.sims} sims x {args.repeats}; value: {args.episodes} episodes x {STEPS} "
              f"steps at {args.episode_sims} sims/decision (finite-horizon optimum 11.88)")
        head = (f"{'depth':>5} | {'ours sims/s':>12} | {'pomdp_py sims/s':>15} | "
                f"{'ratio':>6} | {'ceiling':>7} | {'ours value':>13} | "
                f"{'pomdp_py value':>14}")
        print(head)
        print("-" * len(head))
    for depth in DEPTHS:
        ours = ours_speed(depth, args.sims, args.repeats)
        out["sims_per_s"]["ours"][depth] = ours
        bound = steps_only_speed(depth, args.sims, args.repeats)
        out["sims_per_s"]["steps_only"][depth] = bound
        if args.episodes:
            out["value"]["ours"][depth] = list(ours_value(depth, args.episode_sims,
                                                          args.episodes, args.seed))
        v_ours = "{:.2f} ± {:.2f}".format(*out["value"]["ours"].get(depth, (np.nan, np.nan)))
        if pomdp_py is not None:
            theirs = theirs_speed(depth, args.sims, args.repeats)
            out["sims_per_s"]["pomdp_py"][depth] = theirs
            out["speedup"][depth] = ours / theirs
            out["ceiling"][depth] = bound / theirs
            if args.episodes:
                out["value"]["pomdp_py"][depth] = list(theirs_value(
                    depth, args.episode_sims, args.episodes, args.seed))
            v_theirs = "{:.2f} ± {:.2f}".format(
                *out["value"]["pomdp_py"].get(depth, (np.nan, np.nan)))
            row = (f"{depth:>5} | {ours:>12,.0f} | {theirs:>15,.0f} | {ours / theirs:>6.1f} | "
                   f"{bound / theirs:>7.1f} | {v_ours:>13} | {v_theirs:>14}")
        else:
            row = (f"{depth:>5} | {ours:>12,.0f} | {'-':>15} | {'-':>6} | {'-':>7} | "
                   f"{v_ours:>13} | {'-':>14}")
        if not args.json:
            print(row, flush=True)
    if args.json:
        print(json.dumps(out))


if __name__ == "__main__":
    main()
