"""POUCT tree search on Tiger: decisions, root value against value iteration, seeding, errors."""

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.planning.pomcp import POUCT, ParticleBelief
from beliefplan.planning.tiger import LISTEN, OPEN_LEFT, OPEN_RIGHT, TigerModel

GAMMA, ACC = 0.95, 0.85


def _episodic_tiger_vi(k_max: int = 40) -> float:
    """Exact value iteration over the reachable beliefs (net count of consistent listens)."""
    ks = np.arange(-k_max, k_max + 1)
    b = 1.0 / (1.0 + (ACC / (1 - ACC)) ** (-ks.astype(float)))  # P(tiger left)
    open_best = np.maximum(b * -100 + (1 - b) * 10, (1 - b) * -100 + b * 10)
    p_left = b * ACC + (1 - b) * (1 - ACC)
    v = np.zeros_like(b)
    for _ in range(5000):
        up, down = np.append(v[1:], v[-1]), np.insert(v[:-1], 0, v[0])
        new = np.maximum(open_best, -1 + GAMMA * (p_left * up + (1 - p_left) * down))
        if np.max(np.abs(new - v)) < 1e-12:
            break
        v = new
    return float(v[k_max])


def _listen(state, rng):
    return LISTEN  # a pessimistic but sane rollout: random rollouts open doors at random


@pytest.fixture(scope="module")
def model():
    return TigerModel()


def test_listens_when_unsure_and_opens_the_safe_door_when_confident(model):
    planner = POUCT(model, simulations=20_000, depth=10, exploration=50.0)
    rng = np.random.default_rng(0)
    assert planner.search(model.particles(0.5, 1000), rng).action == LISTEN
    # P(tiger left) = 0.97: open the right door, and vice versa
    assert planner.search(model.particles(0.97, 1000), rng).action == OPEN_RIGHT
    assert planner.search(model.particles(0.03, 1000), rng).action == OPEN_LEFT


def test_root_value_approaches_value_iteration(model):
    exact = _episodic_tiger_vi()
    assert exact == pytest.approx(3.770, abs=1e-3)
    planner = POUCT(model, simulations=50_000, depth=12, exploration=50.0,
                    rollout_policy=_listen)
    out = planner.search(model.particles(0.5, 1000), np.random.default_rng(1))
    assert out.simulations == 50_000 and out.visits.sum() == 50_000
    assert abs(out.backed_up - exact) <= 1.0  # loose: leaves still carry rollout estimates
    assert out.value <= out.backed_up + 1e-9  # the sample mean is biased low by exploration


def test_same_seed_same_tree(model):
    belief = model.particles(0.5, 500)

    def run(seed):
        p = POUCT(model, simulations=3000, depth=15, exploration=30.0)
        p.search(belief, np.random.default_rng(seed))
        return p.n_visits, p.q_visits, p.q_value

    assert run(7) == run(7)
    assert run(7) != run(8)


def test_posterior_particles_follow_the_observation():
    model = TigerModel(episodic=False)
    planner = POUCT(model, simulations=2000, depth=3, exploration=50.0)
    prior = model.particles(0.5, 1000)
    rng = np.random.default_rng(3)
    planner.search(prior, rng)
    post = planner.posterior(LISTEN, 0, 1000, rng, belief=prior)  # heard the tiger left
    assert len(post.particles) == 1000
    assert np.mean(post.particles == 0) == pytest.approx(ACC, abs=0.05)


def test_advance_keeps_the_observed_subtree(model):
    planner = POUCT(model, simulations=5000, depth=10, exploration=50.0)
    rng = np.random.default_rng(4)
    planner.search(model.particles(0.5, 1000), rng)
    child = planner.q_children[LISTEN][0]
    visits = planner.n_visits[child]
    assert planner.advance(LISTEN, 0)
    assert planner.n_visits[0] == visits and len(planner.q_visits) == 3 * len(planner.n_visits)
    out = planner.search(model.particles(0.85, 1000), rng, keep_tree=True)
    assert out.simulations == visits + 5000
    assert not planner.advance(OPEN_LEFT, 0)  # opening ends the episode: no subtree
    assert planner.n_visits == [0]


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"simulations": 0}, "simulations"), ({"simulations": -5}, "simulations"),
    ({"simulations": 2.5}, "simulations"), ({"depth": 0}, "depth"),
    ({"depth": 1001}, "depth"), ({"exploration": -1.0}, "exploration"),
    ({"exploration": float("nan")}, "exploration"), ({"discount": 0.0}, "discount"),
    ({"discount": 1.5}, "discount"), ({"rollout_policy": 3}, "rollout_policy"),
])
def test_bad_parameters_are_named(model, kwargs, name):
    with pytest.raises((InvalidInputError, ParameterRangeError), match=name):
        POUCT(model, **kwargs)


def test_bad_beliefs_are_rejected(model):
    with pytest.raises(InvalidInputError, match="particles"):
        ParticleBelief([])
    with pytest.raises(InvalidInputError, match="rng"):
        POUCT(model, simulations=10).search(model.particles(0.5, 10), rng=0)
