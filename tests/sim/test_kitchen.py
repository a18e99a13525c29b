"""The kitchen: probing, recordings, determinism, bad input."""

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from beliefplan.errors import ParameterRangeError, UnknownNameError
from beliefplan.recording import CHANNELS_PER_ARM
from beliefplan.sim import INFO_ACTIONS, Kitchen
from beliefplan.sim.sensors import SAMPLE_RATE


def probe(kitchen, category, action, seed=0, **params):
    obj = kitchen.sample_object(category, rng=np.random.default_rng(seed))
    return obj, kitchen.probe(obj, action, rng=np.random.default_rng(seed + 1), **params)


@pytest.mark.parametrize("action", INFO_ACTIONS)
def test_every_action_records_table_one_channels(kitchen, action):
    _, rec = probe(kitchen, "banana", action)
    arms = 1 if action == "cut" else 2
    assert rec.data.shape[1] == arms * CHANNELS_PER_ARM
    assert rec.rate == SAMPLE_RATE >= 100
    assert rec.meta["sim_steps"] >= 2 * (rec.n_samples - 1)
    assert rec.action == action
    assert np.all(np.isfinite(rec.data))


def test_harder_food_pushes_back_harder(kitchen):
    peaks = {}
    for cat in ("cream_cheese", "apple"):
        _, rec = probe(kitchen, cat, "pierce")
        fz = rec.channel("right.D1.fz")
        peaks[cat] = fz.max() - fz[:10].mean()
    assert peaks["apple"] > 3 * peaks["cream_cheese"]


def test_desired_and_applied_efforts_differ_under_load(kitchen):
    _, rec = probe(kitchen, "apple", "pierce")
    e3 = rec.channel("right.E3.norm")
    assert e3.max() > 0.2  # newton-metres between E1 and E2 while the fork works
    assert not np.allclose(rec.select(["right.E1.j2"]), rec.select(["right.E2.j2"]))


def test_object_state_persists_across_probes(kitchen):
    obj, _ = probe(kitchen, "tomato", "pierce")
    assert obj.state.holes
    first = kitchen.probe(obj, "pierce", rng=np.random.default_rng(5))
    fresh = kitchen.sample_object("tomato", rng=np.random.default_rng(0))
    again = kitchen.probe(fresh, "pierce", rng=np.random.default_rng(5))
    # the second pierce goes into an existing hole: no skin to break
    assert first.channel("right.D1.fz").max() < again.channel("right.D1.fz").max()


def test_same_seed_gives_identical_bytes_and_kitchens_are_independent(kitchen):
    _, a = probe(kitchen, "bagel", "split", seed=3)
    with Kitchen(seed=11) as other:
        _, b = probe(other, "bagel", "split", seed=3)
        _, c = probe(kitchen, "bagel", "split", seed=3)  # interleaved with a second client
    assert a.data.tobytes() == b.data.tobytes() == c.data.tobytes()
    _, d = probe(kitchen, "bagel", "split", seed=4)
    assert a.data.tobytes() != d.data.tobytes()


SCRIPT = """
import hashlib, numpy as np
from beliefplan.sim import Kitchen
k = Kitchen(seed=11)
o = k.sample_object("cheddar", rng=np.random.default_rng(3))
r = k.probe(o, "bend", rng=np.random.default_rng(4))
print(hashlib.sha256(r.data.tobytes()).hexdigest())
"""


@pytest.mark.slow
def test_identical_across_processes(kitchen):
    obj = kitchen.sample_object("cheddar", rng=np.random.default_rng(3))
    here = hashlib.sha256(kitchen.probe(obj, "bend", rng=np.random.default_rng(4))
                          .data.tobytes()).hexdigest()
    out = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == here


def test_unknown_action_lists_known_names(kitchen):
    obj = kitchen.sample_object("apple")
    with pytest.raises(UnknownNameError) as err:
        kitchen.probe(obj, "poke")
    assert "poke" in str(err.value) and all(a in str(err.value) for a in INFO_ACTIONS)


def test_unknown_category_lists_known_names(kitchen):
    with pytest.raises(UnknownNameError, match="cheddar"):
        kitchen.sample_object("brie")


def test_parameter_outside_safe_range_names_it(kitchen):
    obj = kitchen.sample_object("apple")
    with pytest.raises(ParameterRangeError) as err:
        kitchen.probe(obj, "pierce", speed=0.5)
    msg = str(err.value)
    assert "'speed'" in msg and "[0.005, 0.05]" in msg and "pierce" in msg
    with pytest.raises(UnknownNameError, match="depth"):
        kitchen.probe(obj, "pierce", force=3.0)


def test_parameters_change_the_motion(kitchen):
    _, slow = probe(kitchen, "cucumber", "cut", speed=0.01)
    _, fast = probe(kitchen, "cucumber", "cut", speed=0.03)
    assert slow.n_samples > fast.n_samples
    assert slow.params["speed"] == 0.01


def test_bad_seed_and_object_are_typed_errors(kitchen):
    from beliefplan.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="seed"):
        Kitchen(seed=-1)
    with pytest.raises(InvalidInputError, match="FoodObject"):
        kitchen.probe("apple", "pierce")


def test_a_closed_kitchen_refuses_to_simulate():
    from beliefplan.errors import InvalidInputError, KitchenClosedError, SimulationError

    k = Kitchen(seed=0)
    obj = k.sample_object("apple", rng=np.random.default_rng(0))
    k.close()
    k.close()  # idempotent
    calls = {"probe": lambda: k.probe(obj, "pierce"),
             "execute": lambda: k.execute(obj, "cut_knife_fork"),
             "press_knife": lambda: k.press_knife(obj, steady=True)}
    for name, call in calls.items():
        with pytest.raises(KitchenClosedError, match=rf"^{name}\(\) on a closed Kitchen") as err:
            call()
        # a ValueError like a closed file's, never a physics failure a caller would retry
        assert isinstance(err.value, InvalidInputError)
        assert not isinstance(err.value, SimulationError)
    with pytest.raises(KitchenClosedError, match="closed"):  # even one that needs no physics
        k.execute(obj, "flip_spatula")


#: A fresh kitchen's four probes of one cheddar, recorded before the probe loop's speed-up:
#: physics steps and the sum of every sample's magnitude (the recordings are quantized
#: sensor counts, so a changed step anywhere moves the sum).
PINNED_PROBES = {"pierce": (769, 8383060.32983), "split": (1450, 15276446.73545),
                 "bend": (902, 9863567.68401), "cut": (1129, 5972124.03341)}


def test_probes_make_the_pinned_recordings():
    k = Kitchen(seed=11)
    try:
        obj = k.sample_object("cheddar", rng=np.random.default_rng(3))
        rng = np.random.default_rng(4)
        for action, (steps, total) in PINNED_PROBES.items():
            rec = k.probe(obj, action, rng=rng)
            assert rec.meta["sim_steps"] == steps
            assert float(np.abs(rec.data).sum()) == pytest.approx(total, rel=1e-12), action
    finally:
        k.close()
