"""Fault injection: the configuration, its effect on probes and presses, determinism, and
planners that keep going (finite beliefs, valid actions) under heavy faults."""

import warnings

import numpy as np
import pytest

from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.experiment.runner import observable_table, run_task
from beliefplan.planning import make
from beliefplan.rewards import RewardTable
from beliefplan.sim import Kitchen
from beliefplan.sim._bullet import p
from beliefplan.sim.faults import Faults, apply_sensor_faults


def _probe(kitchen, category="apple", action="pierce", seed=0):
    obj = kitchen.sample_object(category, rng=np.random.default_rng(seed))
    return obj, kitchen.probe(obj, action, rng=np.random.default_rng(seed + 1))


def _events(rec, kind):
    return [e for e in rec.meta["faults"] if e["kind"] == kind]


@pytest.fixture
def faulty(kitchen):
    """The session kitchen, with its faults restored afterwards."""
    yield kitchen
    kitchen.faults = None


# ------------------------------------------------------------------- the configuration
@pytest.mark.parametrize("field, value", [
    ("channel_dropout", 1.5), ("noise_burst", -0.1), ("tool_slip", float("nan")),
    ("burst_gain", 0.5), ("slip_time", 0.0), ("slip_distance", (0.0, 0.01)),
    ("dropout_span", (0.2, 1.5)),
])
def test_out_of_range_settings_name_the_field(field, value):
    with pytest.raises(ParameterRangeError) as err:
        Faults(**{field: value})
    assert field.split("[")[0] in str(err.value) and "Faults" in str(err.value)


def test_malformed_settings_are_typed_errors():
    with pytest.raises(InvalidInputError, match="channel_dropout"):
        Faults(channel_dropout="high")
    with pytest.raises(InvalidInputError, match="pair"):
        Faults(dropout_span=0.3)
    with pytest.raises(InvalidInputError, match="low <= high"):
        Faults(slip_distance=(0.008, 0.002))
    with pytest.raises(UnknownNameError, match="hold"):
        Faults(dropout_mode="flicker")
    with pytest.raises(UnknownNameError, match="tool_slip"):
        Faults.from_mapping({"tool_slipping": 0.1})
    with pytest.raises(InvalidInputError):
        Faults.coerce(0.3)
    with pytest.raises(InvalidInputError, match="faults"):
        Kitchen(seed=0, faults=[0.1])


def test_levels_dicts_and_activity():
    f = Faults.at_level(0.3, tool_slip=0.0)
    assert (f.channel_dropout, f.noise_burst, f.tool_slip) == (0.3, 0.3, 0.0)
    assert f.active and f.sensor_active and not Faults().active
    assert Faults.from_mapping(f.to_dict()) == f
    assert Faults.coerce(None) == Faults()
    assert Faults.coerce({"noise_burst": 0.2}).noise_burst == 0.2
    assert Faults(slip_distance=[0.001, 0.002]).slip_distance == (0.001, 0.002)


# --------------------------------------------------------------------- probes and presses
def test_zero_faults_change_nothing(faulty):
    _, base = _probe(faulty, "bagel", "split", seed=3)
    faulty.faults = Faults(dropout_mode="zero")  # configured, but every probability is 0
    _, same = _probe(faulty, "bagel", "split", seed=3)
    assert same.data.tobytes() == base.data.tobytes() and "faults" not in same.meta


def test_sensor_faults_leave_other_channels_and_the_noise_alone(faulty):
    _, base = _probe(faulty)
    faulty.faults = Faults(channel_dropout=0.3, noise_burst=0.3)
    _, rec = _probe(faulty)
    hit = {e["channel"] for e in rec.meta["faults"]}
    assert 0 < len(hit) < len(rec.channels)
    for i, name in enumerate(rec.channels):
        same = np.array_equal(rec.data[:, i], base.data[:, i])
        assert same == (name not in hit), name
    for e in _events(rec, "dropout"):
        x = rec.channel(e["channel"])[e["start"]:e["stop"]]
        if e["mode"] == "zero":
            assert np.all(x == 0.0)
        else:
            assert np.all(x == x[0])
    for e in _events(rec, "burst"):
        j = rec.channels.index(e["channel"])
        if e["channel"] in {d["channel"] for d in _events(rec, "dropout")}:
            continue
        d = rec.data[e["start"]:e["stop"], j] - base.data[e["start"]:e["stop"], j]
        assert np.abs(d).max() > 0


def test_faults_are_seeded_and_levels_are_coupled(faulty):
    faulty.faults = Faults(channel_dropout=0.2, noise_burst=0.2, tool_slip=0.5)
    _, a = _probe(faulty, "tomato", "bend", seed=5)
    with Kitchen(seed=11, faults=faulty.faults) as other:
        _, b = _probe(other, "tomato", "bend", seed=5)
    assert a.data.tobytes() == b.data.tobytes() and a.meta["faults"] == b.meta["faults"]
    faulty.faults = Faults(channel_dropout=0.5, noise_burst=0.5, tool_slip=0.5)
    _, c = _probe(faulty, "tomato", "bend", seed=5)
    low = {(e["kind"], e.get("channel")) for e in a.meta["faults"]}
    high = {(e["kind"], e.get("channel")) for e in c.meta["faults"]}
    assert low < high  # whatever fails at a low level also fails at a higher one


def test_burst_is_loud(faulty):
    _, base = _probe(faulty, "cucumber", "cut")
    faulty.faults = Faults(noise_burst=1.0, burst_duration=(0.2, 0.2), burst_gain=100.0)
    _, rec = _probe(faulty, "cucumber", "cut")
    e = next(e for e in _events(rec, "burst") if e["channel"] == "right.D1.fz")
    assert e["stop"] - e["start"] == round(0.2 * rec.rate)
    extra = rec.channel("right.D1.fz") - base.channel("right.D1.fz")
    inside = extra[e["start"]:e["stop"]]
    # 100 times the wrist sensor's 0.02 N noise, on top of the recording, nowhere else:
    # measured 2.08 N over the burst's 24 samples (a gain of 80 would give about 1.66)
    assert inside.std() == pytest.approx(100 * 0.02, rel=0.1)
    assert not np.any(np.delete(extra, np.arange(e["start"], e["stop"])))
    assert np.all(np.delete(extra, np.arange(e["start"], e["stop"])) == 0.0)


def test_tool_slip_moves_the_tool_in_pybullet(faulty):
    clean, _ = _probe(faulty, "apple", "pierce")
    faulty.faults = Faults(tool_slip=1.0, slip_distance=(0.006, 0.006))
    obj, rec = _probe(faulty, "apple", "pierce")
    slips = _events(rec, "slip")
    assert {s["arm"] for s in slips} == {"left", "right"}
    arm = faulty.arms["right"]
    pivot = p.getConstraintInfo(arm.constraint, physicsClientId=faulty.client)[7]
    assert pivot == pytest.approx((0.0, 0.0, 0.006))
    hand = p.getLinkState(arm.robot, 11, physicsClientId=faulty.client)[4]
    tool = p.getBasePositionAndOrientation(arm.tool, physicsClientId=faulty.client)[0]
    assert np.linalg.norm(np.subtract(hand, tool)) == pytest.approx(0.006, abs=5e-4)
    # the fork slid up into the hand mid-pierce: its hole is shallower
    assert obj.state.holes[0][2] < clean.state.holes[0][2] - 0.003
    # the next probe grips the tool afresh
    faulty.faults = None
    _probe(faulty, "apple", "pierce")
    assert p.getConstraintInfo(faulty.arms["right"].constraint,
                               physicsClientId=faulty.client)[7] == (0.0, 0.0, 0.0)


def test_press_with_slips_is_deterministic_in_the_object(faulty):
    faulty.faults = Faults(tool_slip=1.0, slip_distance=(0.01, 0.02))
    obj = faulty.sample_object("cheddar", rng=np.random.default_rng(2))
    first = faulty.execute(obj, "cut_knife_fork")
    faulty.sample_object("tomato")  # other draws in between do not matter
    again = faulty.execute(obj, "cut_knife_fork")
    assert (first.success, first.reason, first.details) == (again.success, again.reason,
                                                            again.details)


def test_apply_sensor_faults_keeps_the_recording_valid(faulty):
    _, rec = _probe(faulty, "bread", "split")
    out = apply_sensor_faults(rec, Faults(channel_dropout=1.0, noise_burst=1.0),
                              np.random.default_rng(0))
    assert out.data.shape == rec.data.shape and np.all(np.isfinite(out.data))
    assert out.channels == rec.channels and out.action == rec.action
    taxels = [i for i, c in enumerate(out.channels) if ".D3." in c]
    # a burst stays within the converter's range (the sensor noise alone dips a little below)
    assert out.data[:, taxels].min() >= min(0.0, rec.data[:, taxels].min())
    assert out.data[:, taxels].max() <= 4095


# ------------------------------------------------------------------ graceful degradation
@pytest.fixture(scope="module")
def models(small_linear_models):
    return small_linear_models  # shared with the other modules (conftest)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["zero", "hold"])
def test_planners_keep_finite_beliefs_under_heavy_faults(models, mode):
    from beliefplan.belief import MixtureBelief

    table = observable_table(RewardTable.load("expert"), models.perceiver.actions_)
    prior = MixtureBelief.from_categories(models.categories)
    faults = Faults(channel_dropout=1.0, noise_burst=1.0, tool_slip=1.0, dropout_mode=mode,
                    dropout_span=(0.6, 0.9))
    with Kitchen(seed=models.kitchen_seed, faults=faults) as kitchen, \
            warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a degenerate update falls back
        for t, name in enumerate(("greedy", "svr-nn", "random")):
            planner = make(name, table)
            rng = np.random.default_rng(t)
            obj = kitchen.sample_object(("tofu", "bread", "apple")[t], rng=rng)
            belief, history = prior, []
            for _ in range(4):
                action = planner.choose(belief, "cut", rng, history)
                assert action in table.actions
                if table.kinds[table.action_index(action)] != "info":
                    assert isinstance(kitchen.execute(obj, action).success, bool)
                    break
                obs = models.perceiver.observe(kitchen.probe(obj, action, rng=rng))
                assert np.all(np.isfinite(obs.mean)) and np.all((0 <= obs.mean) & (obs.mean <= 1))
                belief = belief.update(obs)
                history.append((action, obs))
                for arr in (belief.weights, belief.means, belief.covs):
                    assert np.all(np.isfinite(arr))
                assert belief.weights.sum() == pytest.approx(1.0)


@pytest.mark.slow
def test_run_task_with_faults_is_independent_of_workers(models):
    kw = dict(trials=2, seed=1, models=models, progress=False,
              faults={"channel_dropout": 0.5, "noise_burst": 0.5, "tool_slip": 0.5})
    one = run_task("salad", workers=1, **kw)
    two = run_task("salad", workers=2, **kw)
    assert one.to_dict() == two.to_dict()
    assert one.records == two.records
    with pytest.raises(UnknownNameError, match="tool_slip"):
        run_task("salad", trials=1, models=models, progress=False, faults={"slip": 0.1})
