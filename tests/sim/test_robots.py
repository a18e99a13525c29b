"""Robots as sensing profiles and the two multipliers of the difficulty axis."""

import pickle

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.sim import Kitchen
from beliefplan.sim.food.catalogs import Catalog
from beliefplan.sim.robots import (
    PR2_COUNTS_PER_N,
    PR2_EFFORT_ERROR,
    PR2_EFFORT_LIMIT,
    PR2_PRESSURE_FULL_SCALE,
    Robot,
    difficulty_level,
    robot_names,
)
from beliefplan.sim.sensors import SAMPLE_RATE, held_index


def _columns(rec, code):
    return [i for i, n in enumerate(rec.channels) if f".{code}." in n]


@pytest.fixture(scope="module")
def recordings():
    """One cheddar's pierce, recorded by each robot and noise level with the same noise
    stream (the physics is the same; only the sensors differ)."""
    out = {}
    for robot, noise in (("panda", 1.0), ("panda", 0.0), ("panda", 2.0), ("pr2", 1.0)):
        with Kitchen(seed=11, robot=robot, sensor_noise=noise) as k:
            obj = k.sample_object("cheddar", rng=np.random.default_rng(3))
            out[robot, noise] = k.probe(obj, "pierce", rng=np.random.default_rng(4))
    return out


def test_the_default_robot_is_the_panda_at_noise_one():
    r = Robot()
    assert r.is_default and r.key is None and r.name == "panda"
    assert robot_names() == ("panda", "pr2")
    assert Robot.coerce(None) == Robot("panda", 1.0) == Robot.coerce("panda", 1)
    pr2 = Robot.coerce("pr2", 3)
    assert not pr2.is_default and pr2.key != Robot("pr2").key != Robot("panda", 2).key
    assert pickle.loads(pickle.dumps(pr2)) == pr2
    assert Robot.from_dict(pr2.to_dict()) == pr2 and Robot.from_dict(None) == Robot()
    assert Robot.coerce(pr2, 1.0) == Robot("pr2")


@pytest.mark.parametrize("bad", [-0.1, 100.5, float("nan"), float("inf"), "2", True, None])
def test_a_bad_noise_multiplier_is_refused_by_name(bad):
    with pytest.raises(InvalidInputError, match=r"sensor_noise must be a finite number in "
                                                r"\[0, 100\]"):
        Robot("panda", bad)


def test_an_unknown_robot_is_refused_with_the_known_ones():
    with pytest.raises(UnknownNameError, match="unknown robot 'pr3'; known: panda, pr2"):
        Kitchen(seed=0, robot="pr3")
    with pytest.raises(InvalidInputError, match="robot must be None, a robot name"):
        Robot.coerce(3)
    with pytest.raises(InvalidInputError, match="recorded as"):
        Robot.from_dict({"name": "pr2"})
    with pytest.raises(UnknownNameError, match="difficulty level"):
        difficulty_level("d50")
    assert difficulty_level("d80") == 1.74 and difficulty_level("d90", "panda") == 1.0
    # the PR2 names 85.0 % at x1 (seed 0): its d90 is x1, the axis's lowest point
    assert [difficulty_level(d, "pr2") for d in ("d90", "d80", "d70")] == [1.0, 1.5, 2.28]


def test_a_robot_without_levels_is_named(monkeypatch):
    from beliefplan.sim import robots

    monkeypatch.setattr(robots, "difficulty_levels", lambda: {"panda": {"d80": 1.74}})
    with pytest.raises(InvalidInputError, match="robot 'pr2' has no difficulty levels yet"):
        robots.difficulty_level("d80", "pr2")


def test_a_named_default_robot_records_bit_identically(recordings):
    with Kitchen(seed=11, robot="panda", sensor_noise=1.0, variability=1.0) as k:
        obj = k.sample_object("cheddar", rng=np.random.default_rng(3))
        rec = k.probe(obj, "pierce", rng=np.random.default_rng(4))
    assert np.array_equal(rec.data, recordings["panda", 1.0].data)
    assert "robot" not in rec.meta
    # and both are the pinned recording of a kitchen made before robots existed
    from test_kitchen import PINNED_PROBES

    assert float(np.abs(rec.data).sum()) == pytest.approx(PINNED_PROBES["pierce"][1],
                                                           rel=1e-12)


def test_the_noise_multiplier_scales_every_channels_noise(recordings):
    quiet, one, two = (recordings["panda", n].data for n in (0.0, 1.0, 2.0))
    # the same standard-normal draws: x(2) - x(1) equals x(1) - x(0) up to quantization
    for code, quantum in (("E2", 0.01), ("D1", 0.005), ("C1", 1e-5)):
        cols = _columns(recordings["panda", 1.0], code)
        d1, d2 = one[:, cols] - quiet[:, cols], two[:, cols] - one[:, cols]
        assert np.abs(d2 - d1).max() <= 2 * quantum + 1e-12, code
        assert d1.std() > 2 * quantum, code  # the noise is there at x1
    assert recordings["panda", 2.0].meta["robot"] == {"name": "panda", "sensor_noise": 2.0}


def test_the_pr2_senses_the_same_motion_through_its_own_sensors(recordings):
    panda, pr2 = recordings["panda", 1.0], recordings["pr2", 1.0]
    assert panda.channels == pr2.channels and panda.data.shape == pr2.data.shape
    # the arms move alike and the encoders are alike: configuration is bit-identical
    for code in ("C1", "C2"):
        cols = _columns(panda, code)
        assert np.array_equal(panda.data[:, cols], pr2.data[:, cols])
    # efforts from motor currents: the same draws times the PR2's larger error
    cols = _columns(panda, "E2")
    diff = (pr2.data[:, cols] - panda.data[:, cols]).std(axis=0)
    # |sigma_pr2 - sigma_panda| per joint, and two independent roundings to 0.01 N m
    want = np.hypot(PR2_EFFORT_ERROR * np.tile(PR2_EFFORT_LIMIT, 2) - 0.05, 0.01 / 6**0.5)
    assert diff == pytest.approx(want, rel=0.15)
    assert pr2.meta["robot"] == {"name": "pr2", "sensor_noise": 1.0}


def test_the_pr2_fingertip_array_is_read_at_24_hz_in_int16_counts(recordings):
    rec = recordings["pr2", 1.0]
    cols = _columns(rec, "D3")
    d3 = rec.data[:, cols]
    changes = np.count_nonzero(np.any(np.diff(d3, axis=0) != 0, axis=1))
    duration = len(d3) / SAMPLE_RATE
    assert changes == pytest.approx(duration * 24.4, abs=2)
    assert d3.min() >= 0 and d3.max() <= PR2_PRESSURE_FULL_SCALE
    # the 3 x 5 front array carries the squeeze (1600 counts/N); the back and sides do not
    left = d3[:, :23]
    front, edge = left[:, 7:22].mean(), left[:, :7].mean()
    # measured 2,189 counts against the 2,133 of 20 N spread evenly over 15 elements
    assert front > 10 * edge and front == pytest.approx(20.0 / 15 * 1600, rel=0.05)
    assert len(PR2_COUNTS_PER_N) == 22


def test_held_index_holds_the_slow_sensors_latest_sample():
    idx = held_index(12, 24.0)  # 120 Hz samples of a 24 Hz sensor: 5 per reading
    assert idx.tolist() == [0, 0, 0, 0, 0, 5, 5, 5, 5, 5, 10, 10]


def test_variability_scales_the_within_category_spread_exactly():
    base = Catalog.builtin()
    assert base.with_variability(1.0) is base and base.variability == 1.0
    wide, flat = base.with_variability(2.5), base.with_variability(0.0)
    assert wide.key not in (None, flat.key) and not wide.is_builtin
    assert pickle.loads(pickle.dumps(wide)) == wide
    assert Catalog.from_dict(wide.to_dict()) == wide and wide.to_dict()["variability"] == 2.5
    assert wide.with_variability(1.0) == base
    cat = base.get("cucumber")
    mid = 0.5 * sum(cat.size)
    one = base.sample_object("cucumber", np.random.default_rng(5))
    w = wide.sample_object("cucumber", np.random.default_rng(5))
    z = flat.sample_object("cucumber", np.random.default_rng(5))
    assert np.array_equal(z.properties, cat.label) and z.dims[0] == pytest.approx(mid)
    inside = (w.properties > 0) & (w.properties < 1)
    assert np.allclose((w.properties - cat.label)[inside],
                       2.5 * (one.properties - cat.label)[inside])
    assert w.dims[0] - mid == pytest.approx(2.5 * (one.dims[0] - mid))
    # a user file's own multiplier survives the round trip, and another replaces it
    soft = Catalog.from_dict({"categories": {}, "variability": 3})
    assert soft.variability == 3.0 and soft.with_variability(2.5) == wide


@pytest.mark.parametrize("bad", [-1, 101, float("nan"), "wide"])
def test_a_bad_variability_is_refused_by_name(bad):
    with pytest.raises(InvalidInputError, match="variability must be a finite number"):
        Catalog.builtin().with_variability(bad)
    with pytest.raises(InvalidInputError, match="variability"):
        Kitchen(seed=0, variability=bad)
