"""Food catalogs as objects: the built-in one, and a user's catalog file merged over it.

:class:`Catalog` holds a catalog's categories (:meth:`Catalog.builtin`: the shipped one,
which :mod:`beliefplan.sim.food.catalog`'s functions read). :meth:`Catalog.load(path)
<Catalog.load>` reads a user's file; the kitchen,
the data set, the models, the tasks and the reward tables then take the merged catalog
(``Kitchen(catalog=...)``, ``run_task(..., catalog=...)``, ``beliefplan run --catalog FILE``).

File format
-----------
A UTF-8 JSON object::

    {
      "name": "my-cheeses",                       # optional (default: the file's stem)
      "categories": {
        "soft_cheese": {
          "properties": {"hardness": 0.06, "plasticity": 0.85, "elasticity": 0.12,
                         "tensile_strength": 0.08, "brittleness": 0.05,
                         "adhesiveness": 0.8},
          "shape": "box",                         # box, cylinder, sphere or capsule
          "size": [0.035, 0.045],                 # range of the first dimension, metres
          "aspect": [0.75, 0.45],                 # the other dimensions / the first
          "density": 1030,                        # kg/m^3
          "variability": {"ripeness": 0.0, "temperature": 0.04, "jitter": 0.03},
          "surface": {"grip_friction": 0.6}       # optional
        },
        "cheddar": {"replace": true, "size": [0.03, 0.04]}
      },
      "orderings": {                              # optional: re-rank whole properties
        "hardness": [["cream_cheese"], ["soft_cheese", "tofu"], ...]
      }
    }

- ``categories``: name -> entry. A name may not be a built-in one (nor differ from one
  only in case) unless the entry says ``"replace": true``; such an entry replaces the
  built-in category's fields it gives and keeps the others (``variability`` and ``surface``
  key by key). A name is 1-32 letters, digits, ``_`` or ``-``, starting with a letter.
- ``properties``: the label, in [0, 1] per property: an object naming the properties of
  :data:`beliefplan.properties.PROPERTIES`, or a list of the six in that order. Given by
  values, a new category leaves every other category's label as it was. A new category
  needs every property, here or ranked in ``orderings``.
- ``shape``: ``box`` (half extents x, y, z), ``cylinder`` (radius, half height), ``sphere``
  (radius) or ``capsule`` (radius, half length, lying along x). ``size``: ``[low, high]``
  with ``0.005 <= low < high <= 0.1`` m, the range of the first dimension; ``aspect``: the
  further dimensions as multiples of it (box 2, cylinder 1, capsule 1 value in (0, 10];
  optional for a sphere). Every half extent must lie within [0.005, 0.15] m (the board's).
- ``density``: kg/m^3 in (0, 3000]. ``variability``: ``ripeness``, ``temperature`` and
  ``jitter``, standard deviations in label units in [0, 0.5] (an instance's properties are
  its label moved along the catalog's ripeness and temperature effects, plus jitter).
- ``surface`` (optional): ``grip_friction`` in (0, 2] (rubber pads on the food; default
  0.5) and ``grasp_span`` in (0, 1] (the share of the width a hand closes on; default 1).
- ``unseen`` (optional, default false): hold the category out of training, as tofu.
- ``orderings`` (optional): per property, groups of categories from lowest to highest (ties
  in a group), listing every category of the merged catalog exactly once; the property's
  labels of all categories become the group index projected onto [0, 1], as the built-in
  catalog's are. A category may not give a value for a property its file also ranks.
- Comments: keys named ``"notes"`` or starting with ``"_"`` are ignored anywhere. Any other
  unknown key, a duplicate key, a wrong type, a value out of range or a missing field
  raises :class:`CatalogFileError` naming the file and the dotted field (e.g.
  ``categories.soft_cheese.properties.hardness``); a JSON syntax error names the line.
  Two categories with the same label are refused (the reward tables interpolate between
  prototypes, which must differ).
"""

from __future__ import annotations

import json
import math
import os
import re
from functools import cache
from pathlib import Path

import numpy as np

from beliefplan.errors import FileFieldError, InvalidInputError
from beliefplan.jsonfile import FieldChecker, parse, read_text
from beliefplan.jsonfile import is_comment as _ignored
from beliefplan.jsonfile import show as _show
from beliefplan.properties import PROPERTIES
from beliefplan.sim.food.catalog import (
    Category,
    FoodObject,
    _digest,
    _load,
    _same_category,
    draw_instance,
    lookup,
    prototype_of,
)
from beliefplan.sim.food.entries import (
    _ENTRY_KEYS,
    _check_distinct,
    _check_orderings,
    _entry_fields,
    _given_properties,
    _layer,
)

# the ranges of an entry's numbers are checked in entries.py; importable from here as before
from beliefplan.sim.food.entries import HALF_EXTENT_RANGE as HALF_EXTENT_RANGE
from beliefplan.sim.food.entries import MAX_ASPECT as MAX_ASPECT
from beliefplan.sim.food.entries import MAX_DENSITY as MAX_DENSITY
from beliefplan.sim.food.entries import MAX_GRIP_FRICTION as MAX_GRIP_FRICTION
from beliefplan.sim.food.entries import MAX_VARIABILITY as MAX_VARIABILITY
from beliefplan.sim.food.entries import SIZE_RANGE as SIZE_RANGE

__all__ = ["Catalog", "CatalogFileError", "build", "read"]

_TOP_KEYS = ("name", "categories", "orderings", "variability")
_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]{0,31}")

#: The largest within-category spread multiplier (a catalog's ``"variability"``).
MAX_SPREAD = 100.0


class CatalogFileError(FileFieldError):
    """A catalog file (or dict) is malformed (see :class:`~beliefplan.errors.FileFieldError`)."""

    kind = "catalog"


class _Checker(FieldChecker):
    error = CatalogFileError

    def describe(self, value) -> str:
        return _show(value)

    def number(self, value, field, low, high, *, open_low=False):
        # true/false is an int to Python, a typo in a catalog
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(field, f"expected a number, got {_show(value)}")
        try:
            ok = math.isfinite(value)
        except OverflowError:
            ok = False
        inside = ok and (low < value if open_low else low <= value) and value <= high
        if not inside:
            lo = f"({low:g}" if open_low else f"[{low:g}"
            self.fail(field, f"expected a number in {lo}, {high:g}], got {_show(value)}")
        return float(value)

    def flag(self, value, field):
        if not isinstance(value, bool):
            self.fail(field, f"expected true or false, got {_show(value)}")
        return value


def build(data, source: str = "<dict>", name: str | None = None) -> Catalog:
    """Validate a parsed catalog file and merge it over the built-in catalog.

    Parameters
    ----------
    data : dict
        The file's JSON object (see the module docstring).
    source : str
        Where it came from, for the messages.
    name : str, optional
        The catalog's name when the data has none (default: ``source``'s stem).

    Returns
    -------
    Catalog

    Raises
    ------
    CatalogFileError
        Naming ``source`` and the offending field.
    """
    c = _Checker(source)
    c.obj(data, None, required=("categories",), allowed=_TOP_KEYS)
    spread = 1.0
    if "variability" in data:
        spread = c.number(data["variability"], "variability", 0.0, MAX_SPREAD)
    default = name if name is not None else (
        "catalog" if source.startswith("<") else Path(source).stem or "catalog")
    cat_name = data.get("name", default)
    if not isinstance(cat_name, str) or not cat_name.strip():
        c.fail("name", f"expected a non-empty string, got {_show(cat_name)}")
    builtin, effects = _load()
    lower = {n.lower(): n for n in builtin}
    entries = c.obj(data["categories"], "categories")
    user = [n for n in entries if not _ignored(n)]
    if not user and "orderings" not in data and "variability" not in data:
        c.fail("categories", "expected at least one category (or orderings or a "
                             "variability), got none")
    fields, given = {}, {}
    for n in user:
        field = f"categories.{n}"
        if not isinstance(n, str) or not _NAME.fullmatch(n):
            c.fail(field, "a category name is 1-32 letters, digits, '_' or '-', starting with "
                          f"a letter; got {n!r}")
        entry = c.obj(entries[n], field, allowed=_ENTRY_KEYS)
        replace = c.flag(entry.get("replace", False), f"{field}.replace")
        if n in builtin and not replace:
            c.fail(field, f"{n!r} is a built-in category; to replace it, give its entry "
                          '"replace": true (fields left out keep the built-in values), or '
                          "choose another name")
        if n not in builtin and n.lower() in lower:
            c.fail(field, f"{n!r} differs from the built-in category {lower[n.lower()]!r} "
                          "only in case; use that name (with \"replace\": true) or another")
        if replace and n not in builtin:
            c.fail(f"{field}.replace", f"there is no built-in category {n!r} to replace; "
                                       f"built in: {', '.join(builtin)}")
        fields[n] = _entry_fields(c, entry, field, builtin.get(n))
        given[n] = _given_properties(c, entry, field)
    names = list(builtin) + [n for n in user if n not in builtin]
    ranked = _check_orderings(c, data.get("orderings"), names)

    cats = {}
    for n in names:
        field = f"categories.{n}"
        base = builtin.get(n)
        label = base.label.copy() if base is not None else np.full(len(PROPERTIES), np.nan)
        for j, prop in enumerate(PROPERTIES):
            value = given.get(n, {}).get(prop)
            if value is not None and prop in ranked:
                c.fail(f"{field}.properties.{prop}", f"given here and ranked in "
                                                     f"orderings.{prop}; give one of the two")
            if prop in ranked:
                label[j] = ranked[prop][n]
            elif value is not None:
                label[j] = value
            elif base is None:
                c.fail(f"{field}.properties", f"missing {prop!r}: a new category needs all "
                                              f"six properties {PROPERTIES}, given here or "
                                              f"ranked in orderings.{prop}")
        label.setflags(write=False)
        f = fields.get(n)
        if f is None and np.array_equal(label, base.label):
            cats[n] = base  # untouched: the built-in category itself
        elif f is None:  # a built-in category the file re-ranks but does not name
            cats[n] = Category(n, label, base.shape, base.size, base.aspect, base.density,
                               dict(base.variability), base.unseen, dict(base.surface))
        else:
            cats[n] = Category(n, label, f["shape"], f["size"], f["aspect"], f["density"],
                               f["variability"], f["unseen"], f["surface"])
    _check_distinct(c, cats, user)
    if len([n for n, k in cats.items() if not k.unseen]) < 2:
        c.fail("categories", "the catalog needs at least two training (not unseen) categories")
    layer = _layer(cats, builtin)
    if spread != 1.0:
        layer["variability"] = spread
    # a file that changes nothing is the built-in catalog (and shares its caches)
    return Catalog(cats, effects, layer=layer if len(layer) > 1 or layer["categories"]
                   else None, source=source, name=cat_name)


def read(path: str | os.PathLike) -> Catalog:
    """Read a catalog file (:func:`build` after a strict JSON parse).

    Raises
    ------
    CatalogFileError
        For a missing or unreadable file, a JSON syntax error (with its line) or a
        malformed catalog.
    """
    if not isinstance(path, str | os.PathLike):
        raise CatalogFileError(repr(path), None, f"expected the path of a catalog file, got a "
                                                 f"{type(path).__name__}")
    path = Path(path)
    raw = parse(read_text(path, CatalogFileError), str(path), CatalogFileError)
    return build(raw, str(path), name=path.stem)


class Catalog:
    """A food catalog: the categories a kitchen can sample, their labels and physics.

    :meth:`builtin` is the shipped catalog (``catalog.json``); :meth:`load` merges a user's
    catalog file over it (new categories, replaced ones, re-ranked properties; the format is
    in :mod:`beliefplan.sim.food.catalogs`). Immutable; pass one explicitly
    (``Kitchen(catalog=...)``, ``DatasetConfig(catalog=...)``, ``run_task(catalog=...)``):
    nothing module-level changes, so the module's functions keep meaning the built-in one.

    Parameters
    ----------
    categories : mapping of str to Category
        In catalog order.
    effects : mapping of str to numpy.ndarray, shape (6,)
        ``"ripeness_effect"`` and ``"temperature_effect"``: how one standard deviation of
        each factor moves an instance's properties.
    layer : dict, optional
        What a user file changed, in the canonical form of
        :func:`beliefplan.sim.food.catalogs.build` (None: the built-in catalog).
    source : str
        Where the catalog came from (a path, ``"<dict>"`` or ``"<built-in>"``).
    name : str
        The catalog's name (a user file's ``"name"`` or its stem).
    """

    def __init__(self, categories, effects, *, layer: dict | None = None,
                 source: str = "<built-in>", name: str = "built-in"):
        self._cats = dict(categories)
        self._effects = dict(effects)
        self._layer = layer
        self.source = source
        self.name = name
        builtin = _load()[0]
        self.added = tuple(n for n in self._cats if n not in builtin)
        self.changed = tuple(n for n in self._cats if n in builtin
                             and not _same_category(self._cats[n], builtin[n]))
        self._key = None if layer is None else _digest(layer)
        self.variability = float((layer or {}).get("variability", 1.0))

    # -- construction ----------------------------------------------------------------
    @classmethod
    def builtin(cls) -> Catalog:
        """The shipped catalog (one shared instance)."""
        return _builtin()

    @classmethod
    def load(cls, path) -> Catalog:
        """A user's catalog file merged over the built-in catalog.

        Parameters
        ----------
        path : str or os.PathLike
            A JSON file in the format of :mod:`beliefplan.sim.food.catalogs`.

        Returns
        -------
        Catalog

        Raises
        ------
        CatalogFileError
            For a missing, unreadable or malformed file, naming the file, the dotted field
            and, for a JSON syntax error, the line.
        """
        return read(path)

    @classmethod
    def from_dict(cls, data, source: str = "<dict>") -> Catalog:
        """A parsed user catalog (the file's JSON object) merged over the built-in one.

        Raises
        ------
        CatalogFileError
            Naming ``source`` and the offending field.
        """
        return build(data, source)

    @classmethod
    def coerce(cls, value) -> Catalog:
        """``None`` (the built-in catalog), a Catalog, or the path of a catalog file.

        Raises
        ------
        InvalidInputError
            For anything else; :class:`CatalogFileError` for a bad file.
        """
        if value is None:
            return _builtin()
        if isinstance(value, Catalog):
            return value
        if isinstance(value, str | os.PathLike):
            return cls.load(value)
        raise InvalidInputError(f"catalog must be None, a Catalog or the path of a catalog "
                                f"file; got {type(value).__name__}")

    def with_variability(self, variability: float) -> Catalog:
        """This catalog with its instances' within-category spread multiplied.

        Parameters
        ----------
        variability : float
            In [0, 100]: multiplies every category's ripeness, temperature and jitter stds
            and its size range about the middle (replacing the catalog's own multiplier);
            1 gives the catalog without one, 0 every instance at its category's label.

        Returns
        -------
        Catalog
            A catalog whose :attr:`key` differs unless the multiplier is its own.

        Raises
        ------
        InvalidInputError
            For a multiplier that is not a finite number in [0, 100].
        """
        from beliefplan.sim.robots import check_multiplier

        value = check_multiplier("variability", variability)
        if value == self.variability:
            return self
        layer = {"categories": {}} if self._layer is None else json.loads(
            json.dumps(self._layer))
        layer.pop("variability", None)
        if value != 1.0:
            layer["variability"] = value
        if len(layer) == 1 and not layer["categories"]:
            return _builtin()
        name = self.name if self._layer is not None else f"built-in, variability x{value:g}"
        return Catalog(self._cats, self._effects, layer=layer, source=self.source, name=name)

    # -- identity --------------------------------------------------------------------
    @property
    def is_builtin(self) -> bool:
        """Whether this is the shipped catalog, unchanged."""
        return self._layer is None

    @property
    def key(self) -> str | None:
        """A hash of what the user file changed (None for the built-in catalog): cache keys
        of data sets, models and outcomes include it. Files with the same effect (labels by
        values or by orderings) share it."""
        return self._key

    def to_dict(self) -> dict | None:
        """The user layer in canonical form (its name, every added or changed category
        complete, its label as values); :meth:`from_dict` rebuilds the same catalog. None
        when built in."""
        if self._layer is None:
            return None
        return {"name": self.name, **json.loads(json.dumps(self._layer))}

    def __eq__(self, other) -> bool:
        if not isinstance(other, Catalog):
            return NotImplemented
        return self._key == other._key

    def __hash__(self) -> int:
        return hash(("Catalog", self._key))

    def __reduce__(self):  # worker processes rebuild it through the checks
        if self._layer is None:
            return (Catalog.builtin, ())
        return (build, (self._layer, self.source, self.name))

    def __repr__(self) -> str:
        if self._layer is None:
            return "Catalog(<built-in>)"
        spread = "" if self.variability == 1.0 else f", variability={self.variability:g}"
        return (f"Catalog({self.name!r}, added={list(self.added)}, "
                f"changed={list(self.changed)}{spread}, key={self._key!r})")

    # -- lookup ----------------------------------------------------------------------
    def __contains__(self, name) -> bool:
        return name in self._cats

    def __iter__(self):
        return iter(self._cats)

    def __len__(self) -> int:
        return len(self._cats)

    def categories(self) -> dict[str, Category]:
        """All categories by name, in catalog order."""
        return dict(self._cats)

    def names(self, include_unseen: bool = True) -> tuple[str, ...]:
        """Category names; ``include_unseen=False`` gives the training categories."""
        return tuple(n for n, c in self._cats.items() if include_unseen or not c.unseen)

    def get(self, name: str) -> Category:
        """Look a category up by name.

        Raises
        ------
        UnknownNameError
            Listing the known categories.
        """
        return lookup(self._cats, name)

    def label_matrix(self, names=None) -> np.ndarray:
        """Expert labels, shape (K, 6), for ``names`` (default: all categories)."""
        names = self.names() if names is None else names
        return np.stack([self.get(n).label for n in names])

    @property
    def effects(self) -> dict[str, np.ndarray]:
        """``{"ripeness_effect", "temperature_effect"}``, each shape (6,)."""
        return dict(self._effects)

    # -- instances -------------------------------------------------------------------
    def prototype_object(self, category: str) -> FoodObject:
        """The category's typical instance: its label as properties, the middle of its
        size range, centred on the board."""
        return prototype_of(self.get(category))

    def sample_object(self, category: str, rng: np.random.Generator,
                      instance_id: int = 0) -> FoodObject:
        """Draw one instance of a category.

        Parameters
        ----------
        category : str
        rng : numpy.random.Generator
        instance_id : int

        Returns
        -------
        FoodObject
        """
        return draw_instance(self.get(category), self._effects, rng, instance_id,
                             self.variability)


@cache
def _builtin() -> Catalog:
    cats, effects = _load()
    return Catalog(cats, effects)
