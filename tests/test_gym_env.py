"""The Gymnasium environment ``beliefplan/FoodProbe-v0``: registration, Gymnasium's own
checker, seeding, spaces, rewards and bad input."""

import subprocess
import sys
import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import beliefplan  # noqa: E402,F401  (registers the environment)
from beliefplan.envs import ENV_ID, FoodProbeEnv  # noqa: E402
from beliefplan.errors import InvalidInputError, UnknownNameError  # noqa: E402
from beliefplan.experiment.models import LINEAR_SVR_SETTINGS as LINEAR  # noqa: E402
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

    env, twin = (FoodProbeEnv(models=models, categories=("tomato", "bread")) for _ in range(2))
    try:
        env.reset(seed=4, options={"subgoal": "cut"})
        twin.reset(seed=4, options={"subgoal": "cut"})
        ep = twin._episode  # the same object and probe noise as env's episode
        lay = env.observation_layout
        agent = Agent(models, "expert", "greedy", subgoal="cut", unseen=("tofu",),
                      out_of_distribution="use")
        assert agent.table.to_dict() == env.table.to_dict()  # tofu's column hidden in both
        for step, action in enumerate(("split", "bend")):
            obs, *_ = env.step(env.actions.index(action))
            rec = twin._kitchen.probe(ep["object"], action, rng=ep["probe_rngs"][step])
            agent.observe(rec)
            np.testing.assert_allclose(obs[lay["weights"]], agent.belief.weights, atol=1e-6)
            np.testing.assert_allclose(obs[lay["mean"]], agent.belief.mean(), atol=1e-6)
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
def test_models_fitted_from_a_data_set_config(tmp_path):
    from beliefplan.data.dataset import DatasetConfig

    env = FoodProbeEnv(dataset=DatasetConfig(n_probes=60, n_instances=30, seed=2),
                       perception={**LINEAR, "nu_grid": [0.5], "C_grid": [0.01, 0.1]},
                       cache_dir=tmp_path, workers=2, subgoal="split")
    try:
        assert env.actions[:4] == ("pierce", "split", "bend", "cut")
        env.reset(seed=0)
        obs, r, *_ = env.step(env.actions.index("pierce"))
        assert env.observation_space.contains(obs) and np.isfinite(r)
    finally:
        env.close()
