"""The Gymnasium environment ``beliefplan/FoodProbe-v0``: registration, Gymnasium's own
checker, seeding, spaces, rewards and bad input."""

import copy
import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import beliefplan  # noqa: E402,F401  (registers the environment)
from beliefplan.envs import ENV_ID, FoodProbeEnv  # noqa: E402
from beliefplan.errors import InvalidInputError, UnknownNameError  # noqa: E402
from beliefplan.sim.faults import Faults  # noqa: E402


@pytest.fixture(scope="module")
def models(small_linear_models):
    return small_linear_models  # shared with the other modules (conftest)


@pytest.fixture
def env(models):
    e = FoodProbeEnv(models=models, categories=("tomato", "bread", "tofu"))
    yield e
    e.close()


def _rollout(env, seed, actions):
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions:
        step = env.step(a)
        out.append(step)
        if step[2] or step[3]:
            break
    return out


def test_registered_on_import_without_importing_gymnasium():
    code = ("import sys, beliefplan; assert 'gymnasium' not in sys.modules; "
            "import gymnasium as gym; s = gym.spec('beliefplan/FoodProbe-v0'); "
            "assert 'beliefplan.envs.food_probe' not in sys.modules; print(s.entry_point)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "beliefplan.envs.food_probe:FoodProbeEnv"
    assert gym.spec(ENV_ID).entry_point == "beliefplan.envs.food_probe:FoodProbeEnv"


@pytest.mark.slow
def test_gymnasium_check_env_passes(models):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ENV_ID, models=models, subgoal="cut")
    plain = FoodProbeEnv(models=models)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the checker's warnings count as failures
            # but for the one these models earn: the table's pierce and cut leave the
            # action space, as they were not in the models' data set
            warnings.filterwarnings("ignore", message=r".*which the perceiver cannot observe")
            check_env(env.unwrapped)  # has the registry's spec: remade and closed twice
            # random subgoals, all categories; no spec, so no render modes to remake
            check_env(plain, skip_render_check=True)
    finally:
        env.close()
        plain.close()


@pytest.mark.slow
def test_same_seed_same_episode_in_two_environments(models):
    kw = dict(models=models, faults=Faults.at_level(0.3))
    a, b = FoodProbeEnv(**kw), FoodProbeEnv(**kw)
    try:
        a.reset(seed=99)  # a history before the seeded episode changes nothing
        a.step(0)
        actions = [0, 1, 0, len(a.actions) - 1]
        ra, rb = _rollout(a, 5, actions), _rollout(b, 5, actions)
        assert len(ra) == len(rb) > 2
        (oa, ia), (ob, ib) = ra[0], rb[0]
        assert oa.tobytes() == ob.tobytes() and ia["category"] == ib["category"]
        for sa, sb in zip(ra[1:], rb[1:], strict=True):
            assert sa[0].tobytes() == sb[0].tobytes()
            assert sa[1:4] == sb[1:4] and sa[4]["action"] == sb[4]["action"]
        other = _rollout(b, 6, actions)
        pairs = zip(ra[1:], other[1:], strict=False)
        assert any(x[0].tobytes() != y[0].tobytes() for x, y in pairs)
    finally:
        a.close()
        b.close()


@pytest.mark.slow
def test_observations_stay_in_the_box_and_the_layout_is_documented(env):
    lay = env.observation_layout
    assert list(lay) == ["features", "last_probe", "weights", "mean", "std", "subgoal",
                         "progress"]
    assert lay["features"].stop - lay["features"].start == 7 * 9
    assert lay["progress"].stop == env.observation_space.shape[0]
    env.action_space.seed(0)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        assert np.all(obs[lay["features"]] == -12.0) and not obs[lay["last_probe"]].any()
        for _ in range(env.max_steps):
            obs, r, term, trunc, _ = env.step(int(env.action_space.sample()))
            assert env.observation_space.contains(obs) and np.isfinite(r)
            w = obs[lay["weights"]]
            assert w.sum() == pytest.approx(1.0, abs=1e-5)
            if term or trunc:
                break


@pytest.mark.slow
def test_probing_updates_the_belief_and_rewards_follow_the_table(env):
    obs0, info = env.reset(seed=1, options={"subgoal": "cut", "category": "bread"})
    assert info["subgoal"] == "cut" and info["category"] == "bread"
    lay = env.observation_layout
    obs, r, term, trunc, step = env.step(env.actions.index("split"))
    assert step["kind"] == "info" and not term and not trunc
    assert r == pytest.approx(env.table.reward("split", info["properties"]))
    assert obs[lay["last_probe"]][env.actions.index("split")] == 1.0
    assert not np.array_equal(obs[lay["weights"]], obs0[lay["weights"]])
    assert obs[lay["features"]].max() > -12.0
    obs, r, term, trunc, step = env.step(env.actions.index("cut_saw"))
    assert term and not trunc and step["kind"] == "task" and step["reason"]
    expect = (env.table.reward("cut_saw", info["properties"]) if step["success"]
              else env.failure_penalty)
    assert r == pytest.approx(expect)
    with pytest.raises(InvalidInputError, match="reset"):
        env.step(0)


@pytest.mark.slow
def test_the_env_folds_a_probe_as_the_agent_and_the_runner_do(models):
    # one decision loop: the env's belief after a probe is the Agent's on the same
    # recording (and the Agent's decisions are the runner's: tests/test_scenario_salad.py)
    from beliefplan import Agent
    from beliefplan.planning import make

    env, twin = (FoodProbeEnv(models=models, categories=("tomato", "bread")) for _ in range(2))
    try:
        env.reset(seed=4, options={"subgoal": "cut"})
        twin.reset(seed=4, options={"subgoal": "cut"})
        ep = twin._episode  # the same object and probe noise as env's episode
        lay = env.observation_layout
        agent = Agent(models, "expert", "greedy", subgoal="cut", unseen=("tofu",),
                      out_of_distribution="use", rng=7)
        assert agent.table.to_dict() == env.table.to_dict()  # tofu's column hidden in both
        for step, action in enumerate(("split", "bend")):
            obs, *_ = env.step(env.actions.index(action))
            rec = twin._kitchen.probe(ep["object"], action, rng=ep["probe_rngs"][step])
            agent.observe(rec)
            np.testing.assert_allclose(obs[lay["weights"]], agent.belief.weights, atol=1e-6)
            np.testing.assert_allclose(obs[lay["mean"]], agent.belief.mean(), atol=1e-6)
        # the env's loop holds the Agent's belief to the bit, and the Agent's planner on it
        # (with the Agent's decision stream) decides as the Agent does
        loop = env._episode["loop"]
        assert np.array_equal(loop.belief.weights, agent.belief.weights)
        assert np.array_equal(loop.belief.mean(), agent.belief.mean())
        expect = make("greedy", env.table).choose(loop.belief, "cut", copy.deepcopy(agent.rng),
                                                  loop.history)
        assert agent.next_action() == expect and expect in env.table.actions_for("cut")
    finally:
        env.close()
        twin.close()


@pytest.mark.slow
def test_wrong_subgoal_and_truncation(models):
    env = FoodProbeEnv(models=models, subgoal=["cut", "flip"], max_steps=3, info_reward=-0.05,
                       failure_penalty=-2.0)
    try:
        _, info = env.reset(seed=0, options={"subgoal": "cut"})
        mask = info["action_mask"]
        flip = env.actions.index("flip_spatula")
        assert not mask[flip] and mask[env.actions.index("cut_saw")]
        assert np.array_equal(env.action_masks(), mask.astype(bool))
        _, r, term, _, step = env.step(flip)
        assert term and r == -2.0 and not step["success"] and "not executed" in step["reason"]
        env.reset(seed=0)
        rewards = []
        for _ in range(3):
            _, r, term, trunc, _ = env.step(0)
            rewards.append(r)
        assert rewards == [-0.05] * 3 and trunc and not term
    finally:
        env.close()


@pytest.mark.slow
def test_fixed_subgoal_limits_the_actions(models):
    env = FoodProbeEnv(models=models, subgoal="move")
    try:
        assert env.actions == ("split", "bend", "move_spatula", "move_gripper")
        assert env.action_space.n == 4 and env.subgoals == ("move",)
    finally:
        env.close()


@pytest.mark.slow
def test_bad_options_are_typed_errors(models, env):
    with pytest.raises(UnknownNameError, match="cut"):
        FoodProbeEnv(models=models, subgoal="slice")
    with pytest.raises(UnknownNameError, match="tomato"):
        FoodProbeEnv(models=models, categories=["brie"])
    with pytest.raises(InvalidInputError, match="max_steps"):
        FoodProbeEnv(models=models, max_steps=1)
    with pytest.raises(InvalidInputError, match="models"):
        FoodProbeEnv(models="mine")
    with pytest.raises(UnknownNameError):
        FoodProbeEnv(models=models, info_reward="paper")
    with pytest.raises(InvalidInputError, match="failure_penalty"):
        FoodProbeEnv(models=models, failure_penalty=float("nan"))
    with pytest.raises(UnknownNameError, match="D1"):
        FoodProbeEnv(models=models, feature_inputs=("F1",))
    with pytest.raises(InvalidInputError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(InvalidInputError, match="action"):
        env.step(99)
    with pytest.raises(UnknownNameError, match="subgoal"):
        env.reset(seed=0, options={"goal": "cut"})


@pytest.mark.slow
def test_models_fitted_from_a_data_set_config(small_cache):
    # conftest's small configuration: the session records and fits it once for every module
    from small_kitchen import small_config, small_fit

    env = FoodProbeEnv(dataset=small_config(), perception=small_fit(), cache_dir=small_cache,
                       workers=2, subgoal="split")
    try:
        assert env.actions[:4] == ("pierce", "split", "bend", "cut")
        env.reset(seed=0)
        obs, r, *_ = env.step(env.actions.index("pierce"))
        assert env.observation_space.contains(obs) and np.isfinite(r)
    finally:
        env.close()


# -- bank mode ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def banked(small_bank):
    return small_bank


def _bank_env(banked, **kw):
    models, bank = banked
    return FoodProbeEnv(models=models, mode="bank", bank=bank, categories=("bread",), **kw)


def test_a_bank_episode_folds_the_probes_a_live_loop_folds(banked):
    # the bank's belief after two probes is a live loop's on the recordings of the same
    # instance, sequence and noise repeat, bit for bit
    from beliefplan.sim import Kitchen

    _, bank = banked
    env = _bank_env(banked, split="test", subgoal="cut")
    _, info = env.reset(seed=4, options={"instance": 0})
    assert info["instance"] == 0 and info["category"] == "bread"
    reps = []
    for a in (0, 1):  # split, then bend
        _, _, term, trunc, step = env.step(a)
        assert step["banked"] and not (term or trunc)
        reps.append(step["repeat"])
    loop = env.decision_setup.loop(None, "cut", 3, None, out_of_distribution="use")
    k = Kitchen(seed=bank.meta["kitchen_seed"])
    try:
        row = int(bank.indices("test")[0])
        obj = k.sample_object("bread", rng=np.random.default_rng(int(bank.object_seeds[row])))
        obj.instance_id = int(bank.instance_ids[row])
        for n, (a, rep) in enumerate(zip(("split", "bend"), reps, strict=True)):
            seq = (0, 1)[: n + 1]
            loop.observe(k.probe(obj, a, rng=bank.noise_streams("test", 0, seq)[rep]))
        outcome = k.execute(copy.deepcopy(obj), "cut_saw")
    finally:
        k.close()
    assert np.array_equal(loop.belief.weights, env.belief.weights)
    assert np.array_equal(loop.belief.means, env.belief.means)
    assert np.array_equal(loop.belief.covs, env.belief.covs)
    _, _, term, trunc, step = env.step(env.actions.index("cut_saw"))
    assert term and step["success"] == outcome.success and step["reason"] == outcome.reason


def test_the_last_steps_probe_is_not_banked_and_ends_the_episode(banked):
    env = _bank_env(banked, info_reward=-0.05)
    obs, _ = env.reset(seed=0)
    env.step(0)
    before = env.step(1)[0]
    obs, reward, term, trunc, info = env.step(0)
    assert trunc and not term and info["banked"] is False and info["repeat"] == -1
    assert reward == -0.05
    lay = env.observation_layout
    assert np.array_equal(obs[lay["mean"]], before[lay["mean"]])


def test_bank_episodes_are_seeded_and_check_env_passes(banked):
    from gymnasium.utils.env_checker import check_env

    for observation in ("moments", "features", "mixture"):
        env = _bank_env(banked, observation=observation)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # the checker warns on any deviation
            check_env(env, skip_render_check=True)
        a, b = _rollout(env, 9, [1, 0, 2]), _rollout(_bank_env(banked, observation=observation),
                                                     9, [1, 0, 2])
        for x, y in zip(a, b, strict=True):
            assert np.array_equal(x[0], y[0])


def test_the_mixture_observation_holds_every_component(banked):
    env = _bank_env(banked, observation="mixture")
    env.reset(seed=1)
    obs = env.step(0)[0]
    lay, belief = env.observation_layout, env.belief
    k, d = belief.means.shape
    assert obs[lay["component_means"]].shape == (k * d,)
    assert np.allclose(obs[lay["component_means"]], np.clip(belief.means, 0, 1).ravel(),
                       atol=1e-6)
    rows, cols = np.triu_indices(d)
    assert np.allclose(obs[lay["component_covs"]], belief.covs[:, rows, cols].ravel(),
                       atol=1e-6)
    plain = _bank_env(banked, observation="features")
    assert set(plain.observation_layout) == {"features", "last_probe", "subgoal", "progress"}


def test_the_vector_envs_step_bank_envs_as_one_env_does(banked):
    def make():
        return _bank_env(banked)

    single = [_rollout(make(), s, [0, 2]) for s in (5, 6)]
    for vec in (gym.vector.SyncVectorEnv([make, make]),
                gym.vector.AsyncVectorEnv([make, make])):
        try:
            obs, _ = vec.reset(seed=[5, 6])
            assert np.array_equal(obs, np.stack([single[0][0][0], single[1][0][0]]))
            obs, *_ = vec.step(np.array([0, 0]))
            assert np.array_equal(obs, np.stack([single[0][1][0], single[1][1][0]]))
        finally:
            vec.close()


def _same_infos(a, b):
    assert a.keys() == b.keys()
    for key in a:
        if isinstance(a[key], dict):
            _same_infos(a[key], b[key])
        else:
            assert a[key].dtype == b[key].dtype, key
            assert np.array_equal(a[key], b[key]), key


def test_batched_workers_step_as_a_sync_vector_env_does(banked):
    # three environments over two workers (two and one), through three episodes each with
    # next-step autoresets: every array bit for bit what gymnasium's SyncVectorEnv returns
    from beliefplan.envs import BatchedAsyncVectorEnv

    def make():
        return _bank_env(banked)

    batched = BatchedAsyncVectorEnv([make] * 3, workers=2)
    sync = gym.vector.SyncVectorEnv([make] * 3)
    try:
        assert [c.tolist() for c in batched.chunks] == [[0, 1], [2]]
        assert batched.observation_space == sync.observation_space
        assert batched.action_space == sync.action_space
        (o1, i1), (o2, i2) = batched.reset(seed=7), sync.reset(seed=7)
        assert np.array_equal(o1, o2)
        _same_infos(i1, i2)
        rng = np.random.default_rng(0)
        for _ in range(9):
            acts = np.array([rng.choice(np.flatnonzero(m)) for m in i2["action_mask"]])
            a, b = batched.step(acts), sync.step(acts)
            for x, y in zip(a[:4], b[:4], strict=True):
                assert x.dtype == y.dtype and np.array_equal(x, y)
            _same_infos(a[4], b[4])
            i2 = b[4]
        assert np.array_equal(np.stack(batched.call("action_masks")),
                              np.stack(sync.call("action_masks")))
        assert batched.get_attr("mode") == ("bank",) * 3
    finally:
        batched.close()
        sync.close()
    assert batched.closed


def test_batched_workers_refuse_bad_input_and_name_a_failing_worker(banked):
    from beliefplan.envs import BatchedAsyncVectorEnv

    def make():
        return _bank_env(banked)

    for workers in (0, 3, 1.5):
        with pytest.raises(InvalidInputError, match="workers"):
            BatchedAsyncVectorEnv([make] * 2, workers=workers)
    with pytest.raises(InvalidInputError, match="at least one"):
        BatchedAsyncVectorEnv([], workers=1)
    vec = BatchedAsyncVectorEnv([make] * 2, workers=2)
    try:
        with pytest.raises(InvalidInputError, match="one seed per environment"):
            vec.reset(seed=[1, 2, 3])
        vec.reset(seed=0)
        with pytest.raises(InvalidInputError, match=r"action must be an integer") as err:
            vec.step(np.array([0, 99]))
        assert err.value.__notes__ == ["in BatchedAsyncVectorEnv worker 1 (environments 1-1)"]
        obs, *_ = vec.reset(seed=0)  # nothing was left in a pipe: the vector still works
        assert obs.shape == (2, *vec.single_observation_space.shape)
    finally:
        vec.close()
    # one that is never closed ends its workers when it is collected: each worker closed
    # its inherited copy of the parent's pipe end, so it reads the end of the file
    import gc

    procs = BatchedAsyncVectorEnv([make] * 2, workers=2)._procs
    gc.collect()
    for proc in procs:
        proc.join(timeout=10)
        assert not proc.is_alive()


def test_planners_and_the_oracle_play_the_evaluation_episodes(banked):
    from beliefplan.envs.evaluate import (
        evaluation_episodes,
        oracle_episode,
        planner_policy,
        run_episode,
        summarize,
    )

    env = _bank_env(banked, split="test", info_reward=-0.05)
    eps = evaluation_episodes(env, [0, 1])
    assert [o for _, o in eps[:4]] == [{"instance": 0, "subgoal": s}
                                       for s in ("cut", "split", "flip", "move")]
    assert len(eps) == 8 and len({s for s, _ in eps}) == 8
    greedy = planner_policy(env.decision_setup.planner("greedy", max_steps=3),
                            np.random.default_rng(0))
    played = [run_episode(env, greedy, s, o) for s, o in eps]
    again = [run_episode(env, planner_policy(env.decision_setup.planner(
        "greedy", max_steps=3), np.random.default_rng(0)), s, o) for s, o in eps]
    assert played == again
    summary = summarize(played)
    assert summary["episodes"] == 8
    assert sum(summary[k]["count"] for k in ("success", "failure", "undecided")) == 8
    oracle = summarize([oracle_episode(env, s, o) for s, o in eps])
    # the oracle knows which action works: nothing succeeds where it fails
    assert oracle["success"]["count"] >= summary["success"]["count"]
    lo, hi = summary["success"]["ci95"]
    assert lo <= summary["success"]["rate"] <= hi


def test_bank_mode_refuses_what_it_cannot_serve(banked):
    models, bank = banked
    with pytest.raises(InvalidInputError, match="exceeds the bank's 3 steps"):
        _bank_env(banked, max_steps=4)
    with pytest.raises(InvalidInputError, match="faults need mode='live'"):
        _bank_env(banked, faults=Faults(tool_slip=0.5))
    with pytest.raises(InvalidInputError, match="holds no instance of 'tomato'"):
        FoodProbeEnv(models=models, mode="bank", bank=bank, categories=("tomato",))
    with pytest.raises(InvalidInputError, match="mode='bank'"):
        FoodProbeEnv(models=models, bank=bank)
    with pytest.raises(UnknownNameError, match="mode"):
        FoodProbeEnv(models=models, mode="replay")
    with pytest.raises(UnknownNameError, match="observation"):
        _bank_env(banked, observation="pixels")
    with pytest.raises(InvalidInputError, match="features of"):
        _bank_env(banked, feature_inputs=("D1",))
    env = _bank_env(banked, split="test")
    with pytest.raises(InvalidInputError, match=r"'test' split holds 1 instances \(0 to 0\)"):
        env.reset(options={"instance": 1})
    live = FoodProbeEnv(models=models, categories=("bread",))
    with pytest.raises(UnknownNameError, match="reset option"):
        live.reset(options={"instance": 0})
    live.close()
