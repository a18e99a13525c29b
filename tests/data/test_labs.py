"""The synthetic labs: determinism, layout, bad input, and the physical reference model."""

import pickle

import numpy as np
import pytest

from beliefplan.data.labs import (
    LABS,
    SyntheticLab,
    make_lab,
    physical_feature,
    physical_rmse,
)
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.recording import HapticRecording

CHANNELS = {
    "squeeze": ("gripper.pos.x", "gripper.force.x"),
    "rupture": ("probe.pos.z", "probe.force.z"),
    "tap": ("hammer.force.z", "imu.acc.z"),
    "imu": ("imu.acc.x", "imu.acc.y", "imu.acc.z", "imu.gyro.x", "imu.gyro.y", "imu.gyro.z"),
}
#: Nominal sample rates (Hz) and durations (s) of each lab's probes.
RATES = {"squeeze": (77, 100), "rupture": (100, 200), "tap": (500, 1000), "imu": (50, 100)}
DURATIONS = {"squeeze": (1.5, 3.0), "rupture": (1.5, 3.0), "tap": (0.45, 0.55),
             "imu": (2.0, 4.0)}
#: physical_rmse / std(test labels), train 60 objects (seed 0), test 40 (seed 1), measured:
#: squeeze 0.238, rupture 0.284, tap 0.229, imu 0.236. The bounds sit about 0.06 above
#: (the generator is deterministic; the margin covers floating-point differences between
#: platforms, not a different draw) and well under the 0.6 the labs are built to meet; the
#: floor checks that the reference is not perfect (the nuisances are real).
RMSE_BOUND = {"squeeze": 0.30, "rupture": 0.35, "tap": 0.29, "imu": 0.30}
RMSE_FLOOR = 0.15


@pytest.fixture(scope="module", params=LABS)
def split(request):
    return make_lab(request.param, 60, seed=0), make_lab(request.param, 40, seed=1)


def _same(a: SyntheticLab, b: SyntheticLab) -> bool:
    return (len(a) == len(b) and a.y.tobytes() == b.y.tobytes()
            and a.physical.tobytes() == b.physical.tobytes()
            and list(a.groups) == list(b.groups)
            and all(r.data.tobytes() == s.data.tobytes() and r.rate == s.rate
                    and r.channels == s.channels and dict(r.params) == dict(s.params)
                    for r, s in zip(a.recordings, b.recordings, strict=True)))


@pytest.mark.parametrize("name", LABS)
def test_same_seed_is_bit_identical_and_another_seed_differs(name):
    a = make_lab(name, 4, seed=7, probes_per_object=2)
    b = make_lab(name, 4, seed=7, probes_per_object=2)
    assert _same(a, b)
    c = make_lab(name, 4, seed=8, probes_per_object=2)
    assert not np.array_equal(a.physical, c.physical)


@pytest.mark.parametrize("name", LABS)
def test_layout_channels_groups_and_labels(name):
    lab = make_lab(name, 5, seed=3, probes_per_object=3)
    n = 15
    assert isinstance(lab, SyntheticLab) and lab.name == name and len(lab) == n
    assert lab.y.shape == (n, 1) and lab.y.dtype == float
    assert lab.groups.shape == (n,) and lab.physical.shape == (n,)
    assert all(isinstance(g, str) for g in lab.groups.tolist())
    assert lab.properties.dim == 1 and lab.properties.units[0] in ("N/mm", "N", "Hz", "")
    assert np.all(lab.y >= lab.properties.low) and np.all(lab.y <= lab.properties.high)
    assert lab.physical_name and np.all(np.isfinite(lab.physical))
    # five objects, three probes each, next to each other, sharing the object's label
    ids = list(dict.fromkeys(lab.groups.tolist()))
    assert len(ids) == 5 and lab.groups.tolist() == [g for g in ids for _ in range(3)]
    for g in ids:
        ys = lab.y[lab.groups == g, 0]
        assert np.all(ys == ys[0])
    if name != "imu":  # the imu lab's pure shakes and twists share their labels 0 and 1
        assert len(np.unique(lab.y)) == 5
    lo, hi = RATES[name]
    dlo, dhi = DURATIONS[name]
    for i, rec in enumerate(lab.recordings):
        assert isinstance(rec, HapticRecording) and rec.action == name
        assert rec.channels == CHANNELS[name]
        assert lo <= rec.rate <= hi
        assert 0.9 * dlo <= rec.duration <= 1.1 * dhi
        assert rec.meta["object"] == lab.groups[i] and rec.meta["lab"] == name
        assert lab.physical[i] == physical_feature(name, rec)
    # probes of one object differ: their own rate, length and noise
    first = lab.recordings[:3]
    assert len({r.rate for r in first}) == 3
    assert first[0].data.shape != first[1].data.shape or \
        not np.array_equal(first[0].data, first[1].data)


def test_irregular_timestamps_are_resampled():
    for name in ("squeeze", "rupture", "imu"):
        rec = make_lab(name, 2, seed=0).recordings[0]
        info = rec.meta["resampled_from"]
        assert info["rate_hz"] == rec.rate and info["largest_gap_s"] > 1.05 / rec.rate
    assert "resampled_from" not in make_lab("tap", 2, seed=0).recordings[0].meta


def test_imu_labels_cover_the_three_motion_classes():
    y = make_lab("imu", 60, seed=0).y[:, 0]
    assert (y == 0.0).sum() >= 10 and (y == 1.0).sum() >= 10
    assert ((y > 0.0) & (y < 1.0)).sum() >= 10


def test_subset_and_pickle():
    lab = make_lab("rupture", 4, seed=2, probes_per_object=2)
    mask = lab.groups == lab.groups[0]
    sub = lab.subset(mask)
    assert len(sub) == 2 and set(sub.groups) == {lab.groups[0]}
    assert sub.recordings == lab.recordings[:2] and sub.properties == lab.properties
    picked = lab.subset([5, 1])
    assert picked.recordings == [lab.recordings[5], lab.recordings[1]]
    assert np.array_equal(picked.physical, lab.physical[[5, 1]])
    assert len(lab.subset([])) == 0
    with pytest.raises(InvalidInputError, match="shape"):
        lab.subset(mask[:3])
    with pytest.raises(InvalidInputError, match="out of range"):
        lab.subset([8])
    back = pickle.loads(pickle.dumps(lab))
    assert np.array_equal(back.y, lab.y) and back.recordings[0].data.tobytes() == \
        lab.recordings[0].data.tobytes()


def test_bad_input_names_the_problem():
    with pytest.raises(UnknownNameError, match="unknown lab 'press'; known: squeeze"):
        make_lab("press", 5, seed=0)
    with pytest.raises(InvalidInputError, match="n_objects must be an integer >= 2; got 1"):
        make_lab("tap", 1, seed=0)
    with pytest.raises(InvalidInputError, match="n_objects"):
        make_lab("tap", 3.0, seed=0)
    with pytest.raises(InvalidInputError, match="probes_per_object must be an integer >= 1"):
        make_lab("tap", 3, seed=0, probes_per_object=0)
    with pytest.raises(InvalidInputError, match="seed"):
        make_lab("tap", 3, seed=None)
    rec = make_lab("tap", 2, seed=0).recordings[0]
    with pytest.raises(UnknownNameError, match="lab"):
        physical_feature("tapping", rec)
    with pytest.raises(UnknownNameError, match=r"channel 'gripper\.pos\.x'"):
        physical_feature("squeeze", rec)
    with pytest.raises(InvalidInputError, match="HapticRecording"):
        physical_feature("tap", rec.data)
    flat = HapticRecording(np.ones((10, 2)), CHANNELS["squeeze"], 100.0, "squeeze")
    with pytest.raises(InvalidInputError, match="does not change"):
        physical_feature("squeeze", flat)
    with pytest.raises(InvalidInputError, match="lab 'tap' but test is lab 'imu'"):
        physical_rmse(make_lab("tap", 2, seed=0), make_lab("imu", 2, seed=0))


def test_physical_model_is_good_but_not_perfect(split):
    train, test = split
    std = test.y[:, 0].std()
    ratio = physical_rmse(train, test) / std
    assert RMSE_FLOOR < ratio < RMSE_BOUND[train.name] < 0.6
    # the training mean, and a line on the mean level of any one channel, do worse
    mean_rmse = np.sqrt(np.mean((test.y[:, 0] - train.y.mean()) ** 2))
    assert mean_rmse > 2.0 * physical_rmse(train, test)
    for c, channel in enumerate(CHANNELS[train.name]):
        level = [np.array([r.data[:, c].mean() for r in lab.recordings])
                 for lab in (train, test)]
        b, a = np.polyfit(level[0], train.y[:, 0], 1)
        level_rmse = np.sqrt(np.mean((a + b * level[1] - test.y[:, 0]) ** 2))
        assert level_rmse > 2.0 * physical_rmse(train, test), channel
