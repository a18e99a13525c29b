"""The data set: schedule, split by instance, determinism across workers, cache."""

import json
import warnings

import numpy as np
import pytest

from beliefplan.data.dataset import DatasetConfig, generate, load, load_or_generate, save
from beliefplan.errors import CacheError, InvalidInputError, UnknownNameError

SMALL = DatasetConfig(n_probes=11, n_instances=6, categories=("apple", "bread", "tofu"),
                      actions=("pierce", "cut"), seed=5)


@pytest.fixture(scope="module")
def small():
    return generate(SMALL, workers=1, progress=False)


def test_schedule_and_split(small):
    assert len(small) == 11 and small.n_instances == 6
    train_ids = set(small.groups[small.train])
    test_ids = set(small.groups[~small.train])
    assert train_ids and test_ids and not train_ids & test_ids  # never on both sides
    for rec, cat in zip(small.recordings, small.categories, strict=True):
        assert rec.meta["category"] == cat
    counts = {a: sum(r.action == a for r in small.recordings) for a in SMALL.actions}
    assert abs(counts["pierce"] - counts["cut"]) <= 1


def test_workers_do_not_change_the_result(small):
    par = generate(SMALL, workers=2, progress=False)
    assert all(a.data.tobytes() == b.data.tobytes()
               for a, b in zip(small.recordings, par.recordings, strict=True))
    assert np.array_equal(small.train, par.train)


def test_cache_round_trip_and_damage_is_rebuilt(small, tmp_path):
    path = tmp_path / "ds"
    save(small, path)
    back = load(path)
    assert [r.data.tobytes() for r in back.recordings] == [r.data.tobytes()
                                                           for r in small.recordings]
    assert np.array_equal(back.y, small.y) and back.config == small.config
    blob = bytearray(path.with_suffix(".npz").read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    path.with_suffix(".npz").write_bytes(bytes(blob))
    with pytest.raises(CacheError, match="checksum"):
        load(path)
    # a damaged cache entry under the config's key is detected, reported and rebuilt
    key_path = tmp_path / f"haptic-{SMALL.key()}"
    save(small, key_path)
    key_path.with_suffix(".json").write_text("{not json")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        again = load_or_generate(SMALL, cache_dir=tmp_path, workers=1, progress=False)
    assert any("rebuilding" in str(w.message) for w in caught)
    assert again.recordings[0].data.tobytes() == small.recordings[0].data.tobytes()
    json.loads(key_path.with_suffix(".json").read_text())  # rewritten whole


def test_config_validation():
    with pytest.raises(UnknownNameError):
        DatasetConfig(categories=("pizza",)).resolved()
    with pytest.raises(InvalidInputError, match="n_probes"):
        DatasetConfig(n_probes=100, n_instances=10, actions=("cut",)).resolved()
    assert DatasetConfig().key() != DatasetConfig(seed=1).key()
