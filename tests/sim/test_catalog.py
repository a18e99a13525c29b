"""The food catalog as an object, and users' catalog files merged over the built-in one."""

import copy
import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from beliefplan.errors import FileFieldError, InvalidInputError, UnknownNameError
from beliefplan.properties import PROPERTIES
from beliefplan.sim import Kitchen
from beliefplan.sim.food import catalog as catalog_module
from beliefplan.sim.food.catalog import category_names, get_category, label_matrix
from beliefplan.sim.food.catalogs import Catalog, CatalogFileError

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "soft_cheese.json"
CHEESE = {"hardness": 0.15, "plasticity": 0.8, "elasticity": 0.35, "tensile_strength": 0.3,
          "brittleness": 0.1, "adhesiveness": 0.85}


def _file():
    return json.loads(EXAMPLE.read_text())


def _entry(**change):
    entry = {"properties": dict(CHEESE), "shape": "box", "size": [0.035, 0.045],
             "aspect": [0.7, 0.4], "density": 1000,
             "variability": {"ripeness": 0.05, "temperature": 0.04, "jitter": 0.03}}
    entry.update(change)
    return entry


def test_the_builtin_catalog_is_what_the_module_functions_read():
    cat = Catalog.builtin()
    assert cat is Catalog.builtin() and cat.is_builtin and cat.key is None
    assert cat.names() == category_names() and len(cat) == 12 and "tofu" in cat
    assert cat.names(include_unseen=False) == category_names(include_unseen=False)
    assert np.array_equal(cat.label_matrix(), label_matrix())
    assert cat.get("cheddar") is get_category("cheddar") and cat.to_dict() is None
    assert Catalog.coerce(None) is cat and pickle.loads(pickle.dumps(cat)) is cat
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    a = catalog_module.sample_object("bagel", rng_a, 4)
    b = cat.sample_object("bagel", rng_b, 4)
    assert np.array_equal(a.properties, b.properties) and a.dims == b.dims
    assert a.surface == get_category("bagel").surface  # the object carries its surface


def test_a_new_category_by_values_keeps_every_builtin_label():
    cat = Catalog.load(EXAMPLE)
    builtin = Catalog.builtin()
    assert not cat.is_builtin and cat.added == ("soft_cheese",) and cat.changed == ()
    assert cat.name == "soft-cheese" and cat.source == str(EXAMPLE)
    # exactly the file's values, in the order of PROPERTIES
    assert cat.get("soft_cheese").label.tolist() == [CHEESE[p] for p in PROPERTIES]
    for name in builtin:
        assert np.array_equal(cat.get(name).label, builtin.get(name).label), name
        assert cat.get(name) is builtin.get(name)  # untouched: the same category
    assert cat.names()[-1] == "soft_cheese" and "soft_cheese" in cat.names(False)
    assert "soft_cheese" not in builtin  # the built-in catalog is never changed
    with pytest.raises(UnknownNameError, match="soft_cheese"):
        cat.get("brie")


def test_builtin_instances_are_drawn_bit_identically_in_a_user_catalogs_kitchen():
    with Kitchen(seed=11) as plain, Kitchen(seed=11, catalog=EXAMPLE) as mine:
        for name in ("cheddar", "tomato", "tofu"):
            a = plain.sample_object(name, rng=np.random.default_rng(7))
            b = mine.sample_object(name, rng=np.random.default_rng(7))
            assert a.properties.tobytes() == b.properties.tobytes() and a.dims == b.dims
        assert mine.catalog == Catalog.load(EXAMPLE) and plain.catalog.is_builtin
        with pytest.raises(UnknownNameError, match="cheddar"):
            plain.sample_object("soft_cheese")
        obj = mine.sample_object("soft_cheese", rng=np.random.default_rng(0))
        assert obj.category == "soft_cheese" and obj.surface == {"grip_friction": 0.6}
        hx, hy, hz = obj.half_extents
        assert 0.035 <= hx <= 0.045 and hy == pytest.approx(0.7 * hx)
        assert obj.mass == pytest.approx(1000 * 8 * hx * hy * hz)
        # a task action needs no catalog look-up: the object carries its surface
        assert mine.execute(obj, "move_gripper").success


def test_orderings_rerank_whole_properties_and_only_those():
    builtin = Catalog.builtin()
    groups = [[c] for c in ("cream_cheese", "tofu")] + [["soft_cheese"]] + [
        list(g) for g in json.loads(
            (Path(catalog_module.__file__).parent / "catalog.json").read_text()
        )["orderings"]["hardness"][2:]]
    entry = _entry(properties={p: v for p, v in CHEESE.items() if p != "hardness"})
    cat = Catalog.from_dict({"categories": {"soft_cheese": entry},
                             "orderings": {"hardness": groups}})
    n = len(groups) - 1
    assert cat.get("soft_cheese").label[0] == 2 / n
    assert cat.get("apple").label[0] == 1.0 and cat.get("tofu").label[0] == 1 / n
    # hardness moved for the categories ranked above the cheese; no other property did
    j = PROPERTIES.index("hardness")
    moved = [c for c in builtin if cat.get(c).label[j] != builtin.get(c).label[j]]
    assert "tomato" in moved and "cream_cheese" not in moved
    for c in builtin:
        rest = np.delete(cat.get(c).label, j)
        assert np.array_equal(rest, np.delete(builtin.get(c).label, j))
    assert set(moved) <= set(cat.changed)
    # the canonical content rebuilds the same catalog, labels as values
    again = Catalog.from_dict(cat.to_dict())
    assert again == cat and again.key == cat.key
    assert np.array_equal(again.label_matrix(), cat.label_matrix())


def test_replace_true_overrides_the_given_fields_only():
    cat = Catalog.from_dict({"categories": {"cheddar": {"replace": True,
                                                        "size": [0.03, 0.04],
                                                        "variability": {"jitter": 0.05}}}})
    old, new = Catalog.builtin().get("cheddar"), cat.get("cheddar")
    assert new.size == (0.03, 0.04) and new.variability["jitter"] == 0.05
    assert new.variability["temperature"] == old.variability["temperature"]
    assert np.array_equal(new.label, old.label) and new.shape == old.shape
    assert cat.changed == ("cheddar",) and cat.added == ()
    # a file that changes nothing is the built-in catalog, with its caches
    same = Catalog.from_dict({"categories": {"cheddar": {"replace": True}}})
    assert same.is_builtin and same.key is None


def test_the_key_hashes_the_effect_not_the_wording():
    a = Catalog.load(EXAMPLE)
    raw = _file()
    raw["name"] = "another name"
    raw["notes"] = "different words"
    props = raw["categories"]["soft_cheese"]["properties"]
    raw["categories"]["soft_cheese"]["properties"] = [props[p] for p in PROPERTIES]
    b = Catalog.from_dict(raw)
    assert a.key == b.key and a == b and len(a.key) == 16
    raw["categories"]["soft_cheese"]["density"] = 1001
    assert Catalog.from_dict(raw).key != a.key
    assert pickle.loads(pickle.dumps(a)) == a  # worker processes get the same catalog


def _bad(tmp_path, change):
    raw = _file()
    change(raw)
    path = tmp_path / "mine.json"
    path.write_text(json.dumps(raw, indent=1))
    with pytest.raises(CatalogFileError) as err:
        Catalog.load(path)
    assert isinstance(err.value, FileFieldError) and isinstance(err.value, InvalidInputError)
    assert str(path) in str(err.value) and str(err.value).startswith("catalog ")
    return err.value


def _set(path, value):
    def change(raw):
        node = raw
        for key in path[:-1]:
            node = node[key]
        if value is KeyError:
            del node[path[-1]]
        else:
            node[path[-1]] = value
    return change


S = ("categories", "soft_cheese")


@pytest.mark.parametrize("change, field, words", [
    (_set((*S, "properties", "hardness"), 1.5),
     "categories.soft_cheese.properties.hardness", "[0, 1]"),
    (_set((*S, "properties", "adhesiveness"), -0.1),
     "categories.soft_cheese.properties.adhesiveness", "[0, 1]"),
    (_set((*S, "properties", "hardness"), True),
     "categories.soft_cheese.properties.hardness", "number"),
    (_set((*S, "properties", "softness"), 0.2),
     "categories.soft_cheese.properties", "unknown field 'softness'"),
    (_set((*S, "properties", "elasticity"), KeyError),
     "categories.soft_cheese.properties", "missing 'elasticity'"),
    (_set((*S, "properties"), [0.1] * 5), "categories.soft_cheese.properties", "6 values"),
    (_set((*S, "shape"), "wedge"), "categories.soft_cheese.shape", "box"),
    (_set((*S, "size"), [0.045, 0.035]), "categories.soft_cheese.size", "low < high"),
    (_set((*S, "size"), [0.04, 0.04]), "categories.soft_cheese.size", "low < high"),
    (_set((*S, "size"), [0.04, 0.5]), "categories.soft_cheese.size[1]", "[0.005, 0.1]"),
    (_set((*S, "size"), 0.04), "categories.soft_cheese.size", "[low, high]"),
    (_set((*S, "aspect"), [0.7]), "categories.soft_cheese.aspect", "2 aspect value"),
    (_set((*S, "aspect"), [0.7, 0.05]), "categories.soft_cheese.aspect", "half extents"),
    (_set((*S, "density"), 0), "categories.soft_cheese.density", "(0, 3000]"),
    (_set((*S, "density"), KeyError), "categories.soft_cheese", "missing the field 'density'"),
    (_set((*S, "variability", "jitter"), KeyError), "categories.soft_cheese.variability",
     "missing the field 'jitter'"),
    (_set((*S, "variability", "jitter"), 0.9), "categories.soft_cheese.variability.jitter",
     "[0, 0.5]"),
    (_set((*S, "surface", "grip_friction"), 0), "categories.soft_cheese.surface.grip_friction",
     "(0, 2]"),
    (_set((*S, "unseen"), "yes"), "categories.soft_cheese.unseen", "true or false"),
    (_set((*S, "colour"), "white"), "categories.soft_cheese", "unknown field 'colour'"),
    (_set(("categories",), []), "categories", "JSON object"),
    (_set(("flavours",), {}), None, "unknown field 'flavours'"),
])
def test_a_bad_entry_is_one_error_naming_the_field(tmp_path, change, field, words):
    err = _bad(tmp_path, change)
    assert err.field == field and words in err.message, str(err)


def test_a_builtin_name_needs_replace_true(tmp_path):
    def collide(raw):
        raw["categories"]["cheddar"] = raw["categories"].pop("soft_cheese")
    err = _bad(tmp_path, collide)
    assert err.field == "categories.cheddar" and '"replace": true' in err.message

    def case(raw):
        raw["categories"]["Cheddar"] = raw["categories"].pop("soft_cheese")
    err = _bad(tmp_path, case)
    assert err.field == "categories.Cheddar" and "only in case" in err.message
    err = _bad(tmp_path, _set((*S, "replace"), True))
    assert err.field == "categories.soft_cheese.replace" and "no built-in" in err.message

    def bad_name(raw):
        raw["categories"]["soft cheese, ripe"] = raw["categories"].pop("soft_cheese")
    assert _bad(tmp_path, bad_name).field == "categories.soft cheese, ripe"


def test_a_label_shared_with_another_category_is_refused(tmp_path):
    tofu = Catalog.builtin().get("tofu").label.tolist()
    err = _bad(tmp_path, _set((*S, "properties"), tofu))
    assert err.field == "categories.soft_cheese.properties" and "'tofu'" in err.message


def test_bad_orderings_name_the_property(tmp_path):
    names = list(Catalog.builtin()) + ["soft_cheese"]

    def lacking(raw):
        del raw["categories"]["soft_cheese"]["properties"]["hardness"]
        raw["orderings"] = {"hardness": [names[:5], names[5:-1]]}
    err = _bad(tmp_path, lacking)
    assert err.field == "orderings.hardness" and "'soft_cheese'" in err.message

    def both(raw):
        raw["orderings"] = {"hardness": [names[:6], names[6:]]}
    err = _bad(tmp_path, both)
    assert err.field == "categories.soft_cheese.properties.hardness"
    assert "orderings.hardness" in err.message

    def unknown(raw):
        raw["orderings"] = {"hardness": [names[:6], [*names[6:], "brie"]]}
    assert 'unknown category "brie"' in _bad(tmp_path, unknown).message

    def one_group(raw):
        raw["orderings"] = {"hardness": [names]}
    assert _bad(tmp_path, one_group).field == "orderings.hardness"


def test_syntax_errors_duplicates_and_missing_files_name_the_file(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{\n  "categories": {\n    "soft_cheese": {,}\n  }\n}\n')
    with pytest.raises(CatalogFileError) as err:
        Catalog.load(path)
    assert err.value.line == 3 and "line 3" in str(err.value)
    path.write_text('{"categories": {}, "categories": {}}')
    with pytest.raises(CatalogFileError, match="duplicate key 'categories'"):
        Catalog.load(path)
    with pytest.raises(CatalogFileError, match="cannot read"):
        Catalog.load(tmp_path / "absent.json")
    with pytest.raises(InvalidInputError, match="catalog must be"):
        Catalog.coerce(3)
    err = CatalogFileError("f.json", "categories.x", "bad")
    assert str(pickle.loads(pickle.dumps(err))) == str(err)


def test_an_unseen_new_category_stays_out_of_training():
    raw = _file()
    raw["categories"]["soft_cheese"]["unseen"] = True
    cat = Catalog.from_dict(copy.deepcopy(raw))
    assert "soft_cheese" in cat.names() and "soft_cheese" not in cat.names(False)
