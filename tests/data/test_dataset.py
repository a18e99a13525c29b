"""The data set: schedule, split by instance, determinism across workers, cache."""

import dataclasses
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


def test_two_callers_build_a_cache_entry_once(small, tmp_path, monkeypatch):
    # a second run (or test worker) asking for the entry being built waits for it and
    # reads it, rather than probing the same objects again
    from concurrent.futures import ThreadPoolExecutor

    from beliefplan.data import dataset as module

    built = []

    def slow_generate(cfg, **kw):
        import time

        built.append(cfg.key())
        time.sleep(0.5)  # long enough for the second caller to reach the lock
        return small

    monkeypatch.setattr(module, "generate", slow_generate)
    with ThreadPoolExecutor(2) as pool:
        a, b = pool.map(lambda _: load_or_generate(SMALL, cache_dir=tmp_path, progress=False),
                        range(2))
    assert built == [SMALL.resolved().key()]
    assert [r.data.tobytes() for r in a.recordings] == [r.data.tobytes()
                                                        for r in b.recordings]
    assert np.array_equal(a.y, small.y) and np.array_equal(b.y, small.y)


def test_a_cache_that_cannot_be_written_is_not_locked(small, tmp_path, monkeypatch):
    # a read-only cache takes no lock file (some platforms would wait on it forever)
    from beliefplan.data import dataset as module

    built = []
    monkeypatch.setattr(module.os, "access", lambda path, mode: False)
    monkeypatch.setattr(module, "generate", lambda cfg, **kw: built.append(1) or small)
    back = load_or_generate(SMALL, cache_dir=tmp_path, progress=False)
    assert built == [1] and np.array_equal(back.y, small.y)
    assert not any(p.suffix == ".lock" for p in tmp_path.iterdir())
    monkeypatch.undo()
    (tmp_path / "fresh").mkdir()
    monkeypatch.setattr(module, "generate", lambda cfg, **kw: small)
    load_or_generate(SMALL, cache_dir=tmp_path / "fresh", progress=False)
    assert any(p.suffix == ".lock" for p in (tmp_path / "fresh").iterdir())  # locked here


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


# ---------------------------------------------------------------- a user's food catalog
def test_the_builtin_catalog_adds_nothing_to_the_key(monkeypatch):
    import hashlib
    from dataclasses import asdict

    from beliefplan import __version__
    from beliefplan.data import dataset as module
    from beliefplan.sim.food.catalogs import Catalog

    # the key is the hash it always was (config, version, format, simulator): caches made
    # before catalogs existed stay valid as long as the simulator's files are unchanged
    monkeypatch.setattr(module, "_sim_fingerprint", lambda: "fingerprint")
    cfg = SMALL.resolved()
    # (the fields added since, the catalog, the robot and the multipliers, add nothing)
    later = {"catalog", "robot", "sensor_noise", "variability"}
    old = {k: v for k, v in asdict(cfg).items() if k not in later}
    blob = json.dumps({"config": old, "version": __version__, "format": module.FORMAT,
                       "sim": "fingerprint"}, sort_keys=True)
    assert SMALL.key() == hashlib.sha256(blob.encode()).hexdigest()[:16]
    assert DatasetConfig(catalog=Catalog.builtin()).key() == DatasetConfig().key()
    assert DatasetConfig(catalog=Catalog.builtin()).resolved().catalog is None
    assert "catalog" not in SMALL.to_dict()


def test_a_user_catalog_is_probed_keyed_and_cached_with_its_data_set(tmp_path):
    from pathlib import Path

    from beliefplan.sim.food.catalogs import Catalog

    path = Path(__file__).resolve().parents[2] / "docs" / "examples" / "soft_cheese.json"
    catalog = Catalog.load(path)
    cfg = DatasetConfig(n_probes=4, n_instances=4, categories=("apple", "soft_cheese"),
                        actions=("cut",), seed=5, catalog=catalog)
    assert cfg.resolved().catalog == catalog
    # by path too; its content (not the file name) is in the key
    assert dataclasses.replace(cfg, catalog=str(path)).key() == cfg.key()
    plain = dataclasses.replace(cfg, catalog=None, categories=("apple", "bread"))
    assert cfg.key() != plain.key()
    with pytest.raises(UnknownNameError, match="soft_cheese"):
        dataclasses.replace(cfg, catalog=None).resolved()
    # the default categories are the catalog's training ones, the new food among them
    assert DatasetConfig(catalog=catalog).resolved().categories[-1] == "soft_cheese"
    ds = load_or_generate(cfg, cache_dir=tmp_path, workers=1, progress=False)
    cheese = ds.categories == "soft_cheese"
    assert cheese.sum() == 2 and np.array_equal(
        ds.y[cheese][0], catalog.get("soft_cheese").label)
    manifest = json.loads((tmp_path / f"haptic-{cfg.key()}.json").read_text())
    assert manifest["config"]["catalog"] == catalog.to_dict()
    back = load(tmp_path / f"haptic-{cfg.key()}")
    assert back.config == ds.config and back.config.catalog.key == catalog.key
    # the built-in apples are probed as in a data set without the catalog
    apple = generate(plain, workers=1, progress=False)
    assert (ds.recordings[0].data.tobytes() == apple.recordings[0].data.tobytes()
            and ds.categories[0] == apple.categories[0] == "apple")


def test_an_instance_the_simulation_fails_on_keeps_its_earlier_probes(small, monkeypatch):
    from beliefplan.errors import SimulationError
    from beliefplan.sim import Kitchen

    victim = int(small.groups[np.argmax(np.bincount(small.groups))])  # one with 2+ probes
    real, seen = Kitchen.probe, []

    def probe(self, obj, action, **kw):  # the victim's first probe works, its second fails
        if obj.instance_id == victim:
            seen.append(action)
            if len(seen) > 1:
                raise SimulationError("contact force exploded (stand-in)", action=action,
                                      step=0)
        return real(self, obj, action, **kw)

    monkeypatch.setattr(Kitchen, "probe", probe)
    with pytest.warns(UserWarning, match=rf"probes are left out: the simulation failed on 1 "
                                         rf"instance\(s\).*instance {victim} "):
        ds = generate(SMALL, workers=1, progress=False)
    kept = int(np.sum(ds.groups == victim))
    assert kept == 1 and len(ds) == len(small) - int(np.sum(small.groups == victim)) + 1
    # every other instance is probed as before
    others = small.groups != victim
    assert np.array_equal(np.concatenate([r.data.ravel() for r, g in
                                          zip(small.recordings, small.groups, strict=True)
                                          if g != victim]),
                          np.concatenate([r.data.ravel() for r, g in
                                          zip(ds.recordings, ds.groups, strict=True)
                                          if g != victim]))
    assert others.sum() == len(ds) - kept
    # the split is the scheduled one: no other instance moves between training and test
    assert np.array_equal(ds.train[ds.groups != victim], small.train[others])
