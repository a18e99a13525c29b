"""The probe bank: what it holds, that a banked probe is the live probe bit for bit, its
storage, and the refusals that name what is wrong."""

import copy
import dataclasses

import numpy as np
import pytest

from beliefplan.errors import CacheError, InvalidInputError, ParameterRangeError
from beliefplan.experiment.bank import (
    ProbeBank,
    bank_sequences,
    build_bank,
    check_bank,
    noise_streams,
)
from beliefplan.perception.features import recording_features


@pytest.fixture(scope="module")
def banked(small_bank):
    return small_bank


def _fresh(kitchen, bank, row):
    obj = kitchen.sample_object(str(bank.categories[row]),
                                rng=np.random.default_rng(int(bank.object_seeds[row])))
    obj.instance_id = int(bank.instance_ids[row])
    return obj


def test_the_bank_holds_every_sequence_of_its_steps_and_every_outcome_after_it(banked):
    _, bank = banked
    assert bank.meta["info_actions"] == ["split", "bend"]
    assert bank.sequences == ((0,), (1,), (0, 0), (0, 1), (1, 0), (1, 1))
    assert bank_sequences(4, 2)[:5] == ((0,), (1,), (2,), (3,), (0, 0))
    n, m, r, d = bank.obs_mean.shape
    assert (n, m, r, d) == (2, 6, 2, 6)
    assert bank.obs_cov.shape == (2, 6, 2, 6, 6) and bank.features.shape == (2, 6, 2, 63)
    assert bank.success.shape == bank.reason.shape == (2, 7, 10)
    assert list(bank.split) == ["train", "test"]
    assert list(bank.categories) == ["bread", "bread"]
    assert int(bank.instance_ids[1]) == 7 and int(bank.object_seeds[1]) == 11
    # every covariance the perceiver gave is symmetric positive definite
    assert np.all(np.linalg.eigvalsh(bank.obs_cov) > 0)
    # the two noise repeats differ; the features are the spectra's log band powers
    assert not np.array_equal(bank.obs_mean[:, :, 0], bank.obs_mean[:, :, 1])
    assert np.all(bank.features <= 12.0)
    # a bread can be cut, split, flipped and moved: some action works for each subgoal
    assert bank.success[:, 0].any(axis=1).all()


def test_a_banked_probe_is_the_live_probe_of_the_same_instance_actions_and_noise(banked,
                                                                                kitchen):
    models, bank = banked
    k = type(kitchen)(seed=bank.meta["kitchen_seed"])
    try:
        row = int(bank.indices("test")[0])
        acts = bank.meta["info_actions"]
        for seq in ((1,), (0, 1), (1, 0)):
            obj = _fresh(k, bank, row)
            for a in seq[:-1]:  # the earlier probes' noise does not change the physics
                k.probe(obj, acts[a], rng=np.random.default_rng(5))
            for rep, gen in enumerate(bank.noise_streams("test", 0, seq)):
                twin = copy.deepcopy(obj)
                rec = k.probe(twin, acts[seq[-1]], rng=gen)
                obs = models.perceiver.observe(rec)
                j = bank.node(seq)
                assert np.array_equal(obs.mean, bank.obs_mean[row, j, rep])
                assert np.array_equal(obs.cov, bank.obs_cov[row, j, rep])
                assert np.array_equal(recording_features(rec, bank.meta["channels"]).ravel(),
                                      bank.features[row, j, rep])
            # each task action's outcome on the object as the sequence left it
            got = [k.execute(copy.deepcopy(twin), t) for t in bank.meta["task_actions"]]
            assert [o.success for o in got] == list(bank.success[row, j + 1])
            assert [o.reason for o in got] == [bank.reasons[c] for c in bank.reason[row, j + 1]]
    finally:
        k.close()


def test_a_second_probe_reads_the_object_the_first_left(banked):
    # the reason the bank follows sequences: the split after a split meets a split object
    _, bank = banked
    row = int(bank.indices("test")[0])
    once, twice = bank.obs_mean[row, bank.node((0,))], bank.obs_mean[row, bank.node((0, 0))]
    assert np.abs(once - twice).max() > 0.05


def test_probe_repeats_senses_one_physics_as_probe_does_on_copies(kitchen):
    obj = kitchen.sample_object("tomato", rng=np.random.default_rng(0))
    twin = copy.deepcopy(obj)
    recs = kitchen.probe_repeats(obj, "bend", [np.random.default_rng(1),
                                               np.random.default_rng(2)])
    one = kitchen.probe(copy.deepcopy(twin), "bend", rng=np.random.default_rng(1))
    two = kitchen.probe(twin, "bend", rng=np.random.default_rng(2))
    assert np.array_equal(recs[0].data, one.data) and np.array_equal(recs[1].data, two.data)
    assert obj.state == twin.state


def test_the_noise_streams_are_the_seeds_and_the_sequences_own():
    a = [g.random() for g in noise_streams(0, "test", 0, (0, 1), 2)]
    assert a == [g.random() for g in noise_streams(0, "test", 0, (0, 1), 2)]
    assert a[0] != a[1]
    others = [noise_streams(1, "test", 0, (0, 1), 1), noise_streams(0, "train", 0, (0, 1), 1),
              noise_streams(0, "test", 1, (0, 1), 1), noise_streams(0, "test", 0, (0,), 1),
              noise_streams(0, "test", 0, (0, 0), 1), noise_streams(0, "test", 0, (1, 0), 1)]
    assert len({g[0].random() for g in others} | {a[0]}) == 7


def test_save_and_load_give_the_same_bank_and_a_damaged_one_is_named(banked, tmp_path):
    _, bank = banked
    path = bank.save(tmp_path / "b")
    back = ProbeBank.load(path)
    assert back.meta == bank.meta and back.reasons == bank.reasons
    for k in ProbeBank._ARRAYS:
        assert np.array_equal(getattr(back, k), getattr(bank, k))
    assert back.nbytes == bank.nbytes
    path.with_suffix(".npz").write_bytes(b"not an archive")
    with pytest.raises(CacheError, match=r"probe bank .*b is unreadable"):
        ProbeBank.load(path)
    with pytest.raises(CacheError, match="unreadable"):
        ProbeBank.load(tmp_path / "missing")


def test_a_bank_of_other_models_is_refused_by_name(banked):
    from beliefplan.sim.food.catalogs import Catalog
    from beliefplan.sim.robots import Robot

    models, bank = banked
    check_bank(bank, models)
    with pytest.raises(InvalidInputError, match="perceiver of models"):
        check_bank(bank, dataclasses.replace(models, key="abc"))
    with pytest.raises(InvalidInputError, match=r"robot Robot.*pr2"):
        check_bank(bank, dataclasses.replace(models, robot=Robot("pr2")))
    other = Catalog.from_dict({"categories": {"cheddar": {"replace": True,
                                                          "size": [0.03, 0.04]}}})
    with pytest.raises(InvalidInputError, match=r"the built-in food catalog; this .*\(key"):
        check_bank(bank, models, other)
    with pytest.raises(InvalidInputError, match="ProbeBank"):
        check_bank("bank", models)


def test_requests_beyond_the_bank_say_what_it_holds(banked):
    _, bank = banked
    with pytest.raises(InvalidInputError, match="1 to 2 of its 2 info actions"):
        bank.node((0, 1, 0))
    with pytest.raises(InvalidInputError, match="holds 2 instances; got instance 2"):
        bank.check_request(2, 0)
    with pytest.raises(InvalidInputError, match=r"holds 2 noise repeats .* got repeat 5"):
        bank.check_request(0, 5)
    with pytest.raises(Exception, match="bank split"):
        bank.indices("validation")


@pytest.mark.parametrize("kw, name", [({"instances": -1}, "instances"),
                                      ({"repeats": 0}, "repeats"), ({"steps": 7}, "steps"),
                                      ({"steps": 1.5}, "steps"), ({"seed": -2}, "seed")])
def test_bad_counts_are_refused_by_name_before_anything_runs(banked, kw, name):
    models, _ = banked
    with pytest.raises((InvalidInputError, ParameterRangeError), match=name):
        build_bank(models, progress=False, **kw)


def test_a_sequential_perceiver_is_refused(banked):
    models, _ = banked

    class Sequential:
        sequential = True
        actions_ = ("split",)

    with pytest.raises(InvalidInputError, match=r"sequential.*mode='live'"):
        build_bank(dataclasses.replace(models, perceiver=Sequential()), progress=False)
