"""The material model: each property drives the response it should."""

import numpy as np
import pytest

from beliefplan.sim.food.catalog import get_category, sample_object
from beliefplan.sim.material import FORK, AxialContact, BendHinge, CohesiveLink, Material

DT = 1.0 / 240.0


def food(props, category="bread"):
    obj = sample_object(category, np.random.default_rng(0))
    obj.properties = np.asarray(props, dtype=float)
    return obj


def base(**kw):
    y = dict(hardness=0.5, plasticity=0.3, elasticity=0.5, tensile_strength=0.5,
             brittleness=0.3, adhesiveness=0.3)
    y.update(kw)
    return list(y.values())


def press(contact, depths, rate=0.01):
    return [contact.force(d, rate, DT) for d in depths]


def test_harder_gives_higher_force_at_same_indentation():
    forces = []
    for h in (0.1, 0.4, 0.7, 1.0):
        c = AxialContact(food(base(hardness=h, plasticity=0.0)), FORK, 0.0, 0.0)
        forces.append(c.force(0.0005, 0.0, DT))
    assert all(np.diff(forces) > 0), forces


def test_material_magnitudes_match_literature_ranges():
    soft = Material.from_properties(get_category("cream_cheese").label)
    apple = Material.from_properties(get_category("apple").label)
    tomato = Material.from_properties(get_category("tomato").label)
    assert soft.modulus < 3e4 and 2e6 < apple.modulus < 6e6
    assert 1.5e5 < tomato.modulus < 1e6  # literature ~0.4 MPa
    assert 30 <= tomato.toughness <= 400


def test_puncture_breaks_the_surface_and_drops_the_force():
    c = AxialContact(food(base(hardness=0.8, plasticity=0.0)), FORK, 0.0, 0.0)
    depths = np.linspace(0.0, 0.01, 400)
    f = np.array(press(c, depths, rate=0.0))
    assert c.punctured
    peak = f.argmax()
    assert peak < len(f) - 1
    assert f[peak + 1:].min() < 0.5 * f[peak]  # the skin gives way


def test_plastic_set_persists_across_contacts():
    obj = food(base(plasticity=1.0, hardness=0.3))
    c = AxialContact(obj, FORK, 0.01, 0.0)
    press(c, np.linspace(0, 0.0025, 100))
    press(c, np.linspace(0.0025, -0.002, 100), rate=-0.01)
    for _ in range(500):  # long rest: only the permanent part stays
        c.force(-0.003, 0.0, DT)
    assert not c.punctured
    c.commit(obj)
    assert len(obj.state.dents) == 1 and obj.state.dents[0][2] > 0.001
    kept = obj.state.dents[0][2]
    again = AxialContact(obj, FORK, 0.01, 0.0)
    assert again.force(0.0005, 0.01, DT) == 0.0  # the dent is deeper than this
    for _ in range(500):
        again.force(-0.003, 0.0, DT)
    again.commit(obj)
    assert len(obj.state.dents) == 1  # the same dent, updated in place, not shrunk
    assert obj.state.dents[0][2] == pytest.approx(kept)
    elastic_obj = food(base(plasticity=0.0, hardness=0.3))
    fresh = AxialContact(elastic_obj, FORK, 0.01, 0.0)
    assert fresh.force(0.0005, 0.01, DT) > 0.0


@pytest.mark.parametrize("category", ["cream_cheese", "bread", "soft_bun", "tofu", "apple",
                                      "tomato", "cheddar"])
def test_every_category_can_be_pierced(category):
    obj = sample_object(category, np.random.default_rng(0))
    c = AxialContact(obj, FORK, 0.0, 0.0)
    press(c, np.linspace(0, 0.015, 600))
    assert c.punctured
    c.commit(obj)
    assert len(obj.state.holes) == 1


def test_adhesion_pulls_on_withdrawal_only_for_adhesive_food():
    pulls = {}
    for a in (0.0, 1.0):
        c = AxialContact(food(base(adhesiveness=a)), FORK, 0.0, 0.0)
        press(c, np.linspace(0, 0.002, 50))
        pulls[a] = min(c.force(-d, -0.01, DT) for d in np.linspace(0.0001, 0.01, 50))
    assert pulls[1.0] < -0.5  # newtons, pulling the fork back
    assert pulls[0.0] > -0.05


def test_brittle_object_fractures_at_small_opening():
    brittle = CohesiveLink(food(base(brittleness=1.0)), gauge=0.03)
    ductile = CohesiveLink(food(base(brittleness=0.0)), gauge=0.03)
    for w in np.linspace(0, 0.006, 300):
        brittle.force(w)
        ductile.force(w)
    assert brittle.separated
    assert not ductile.separated
    assert ductile.force(0.006) > 0


def test_split_reverse_takes_more_effort_when_plastic():
    def reverse_force(p):
        link = CohesiveLink(food(base(brittleness=0.0, plasticity=p)), gauge=0.03)
        for w in np.linspace(0, 0.008, 200):
            link.force(w)
        return link.force(0.002)

    # elastic food springs back by itself; plastic food has to be pushed back (the paper)
    assert reverse_force(1.0) < 0 < reverse_force(0.0)
    assert abs(reverse_force(1.0)) > abs(reverse_force(0.0))


def test_brittle_bend_snaps_elastic_bend_recovers():
    snap = BendHinge(food(base(brittleness=1.0, elasticity=0.0)))
    moments = [snap.moment(t, 0.3) for t in np.linspace(0, 0.3, 100)]
    assert snap.broken
    assert max(moments) > 2 * moments[-1]
    tough = BendHinge(food(base(brittleness=0.0, elasticity=1.0, plasticity=0.0)))
    for t in np.linspace(0, 0.3, 100):
        tough.moment(t, 0.3)
    assert not tough.broken
    assert tough.plastic == pytest.approx(0.0, abs=1e-9)


def test_brittle_penetration_shows_sawtooth():
    def drops(b):
        c = AxialContact(food(base(brittleness=b, hardness=0.6, plasticity=0.0)), FORK, 0, 0)
        f = np.array(press(c, np.linspace(0, 0.02, 2000), rate=0.0))
        after = f[np.argmax(f > 0) + 50:]
        return int(np.sum(np.diff(after) < -0.2))

    assert drops(1.0) > 3 * max(1, drops(0.0))
