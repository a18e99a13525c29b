"""The checks of a user catalog file's category entries and orderings, and the canonical
layer they merge into.

:func:`beliefplan.sim.food.catalogs.build` reads a file top-down; what each category entry
may hold (shape, size, aspect, density, variability, surface, label values), how a file's
``orderings`` re-rank whole properties, that no two merged categories share a label, and
the canonical form of what the file changed (the user layer that
:meth:`Catalog.to_dict <beliefplan.sim.food.catalogs.Catalog.to_dict>` returns and cache
keys hash) are checked and built here, so that :mod:`beliefplan.sim.food.catalogs` holds
the file's top level and the :class:`~beliefplan.sim.food.catalogs.Catalog` class. The
file format is described there. ``c`` is always the file's checker (the catalogs module's
:class:`~beliefplan.jsonfile.FieldChecker`, whose ``number`` checks a range and ``flag`` a
boolean); its errors name the file and the dotted field. The ranges below are importable
from :mod:`beliefplan.sim.food.catalogs` as before.
"""

from __future__ import annotations

import numpy as np

from beliefplan.jsonfile import FieldChecker
from beliefplan.jsonfile import show as _show
from beliefplan.properties import PROPERTIES
from beliefplan.sim.food.catalog import (
    ASPECTS,
    SHAPES,
    Category,
    _ranks,
    _same_category,
    half_extents,
)

_ENTRY_KEYS = ("replace", "properties", "shape", "size", "aspect", "density", "variability",
               "surface", "unseen")
_VARIABILITY_KEYS = ("ripeness", "temperature", "jitter")
_SURFACE_KEYS = ("grip_friction", "grasp_span")

#: Ranges of a user entry's numbers (closed unless said): the first dimension's size (m),
#: every half extent (m; the board is 0.32 x 0.4 m), aspect and density (open at 0).
SIZE_RANGE = (0.005, 0.1)
HALF_EXTENT_RANGE = (0.005, 0.15)
MAX_ASPECT = 10.0
MAX_DENSITY = 3000.0
MAX_VARIABILITY = 0.5
MAX_GRIP_FRICTION = 2.0


def _entry_fields(c: FieldChecker, entry: dict, field: str, base: Category | None) -> dict:
    """Check one entry's physical fields and merge them over ``base`` (a replaced built-in
    category, or None for a new one). Returns the complete fields but the label."""
    if base is None:
        for key in ("shape", "size", "density", "variability"):
            if key not in entry:
                c.fail(field, f"missing the field {key!r} (a new category needs shape, size, "
                              "aspect, density and variability)")
    shape = entry.get("shape", base.shape if base else None)
    if shape not in SHAPES:
        c.fail(f"{field}.shape", f"expected one of {SHAPES}, got {_show(shape)}")
    if "size" in entry:
        size = entry["size"]
        if not isinstance(size, list) or len(size) != 2:
            c.fail(f"{field}.size", f"expected [low, high] in metres, got {_show(size)}")
        lo = c.number(size[0], f"{field}.size[0]", *SIZE_RANGE)
        hi = c.number(size[1], f"{field}.size[1]", *SIZE_RANGE)
        if not lo < hi:
            c.fail(f"{field}.size", f"expected low < high, got {_show(size)}")
        size = (lo, hi)
    else:
        size = base.size
    n_aspect = ASPECTS[shape]
    if "aspect" in entry:
        aspect = entry["aspect"]
        if not isinstance(aspect, list) or len(aspect) != n_aspect:
            c.fail(f"{field}.aspect", f"a {shape} takes {n_aspect} aspect value(s) (the further "
                                      f"dimensions over the first), got {_show(aspect)}")
        aspect = tuple(c.number(a, f"{field}.aspect[{i}]", 0.0, MAX_ASPECT, open_low=True)
                       for i, a in enumerate(aspect))
    elif base is not None and len(base.aspect) == n_aspect:
        aspect = base.aspect
    elif shape == "sphere":
        aspect = (1.0,)  # unused: a sphere has its radius only
    else:
        c.fail(field, f"missing the field 'aspect' (a {shape} takes {n_aspect} value(s))")
    lo_ext, hi_ext = HALF_EXTENT_RANGE
    small = min(half_extents(shape, (size[0], *(size[0] * a for a in aspect))))
    large = max(half_extents(shape, (size[1], *(size[1] * a for a in aspect))))
    if small < lo_ext or large > hi_ext:
        c.fail(f"{field}.aspect" if "aspect" in entry else f"{field}.size",
               f"the object's half extents span {small:.4g}-{large:.4g} m over its size "
               f"range; each must lie in [{lo_ext:g}, {hi_ext:g}] m")
    density = (c.number(entry["density"], f"{field}.density", 0.0, MAX_DENSITY, open_low=True)
               if "density" in entry else base.density)
    variability = dict(base.variability) if base else {}
    if "variability" in entry:
        given = c.obj(entry["variability"], f"{field}.variability",
                      required=() if base else _VARIABILITY_KEYS, allowed=_VARIABILITY_KEYS)
        for key in _VARIABILITY_KEYS:
            if key in given:
                variability[key] = c.number(given[key], f"{field}.variability.{key}", 0.0,
                                            MAX_VARIABILITY)
    surface = dict(base.surface) if base else {"grip_friction": 0.5}
    if "surface" in entry:
        given = c.obj(entry["surface"], f"{field}.surface", allowed=_SURFACE_KEYS)
        if "grip_friction" in given:
            surface["grip_friction"] = c.number(given["grip_friction"],
                                                f"{field}.surface.grip_friction", 0.0,
                                                MAX_GRIP_FRICTION, open_low=True)
        if "grasp_span" in given:
            surface["grasp_span"] = c.number(given["grasp_span"], f"{field}.surface.grasp_span",
                                             0.0, 1.0, open_low=True)
    unseen = (c.flag(entry["unseen"], f"{field}.unseen") if "unseen" in entry
              else (base.unseen if base else False))
    return {"shape": shape, "size": size, "aspect": aspect, "density": density,
            "variability": variability, "surface": surface, "unseen": unseen}


def _given_properties(c: FieldChecker, entry: dict, field: str) -> dict[str, float]:
    """The label values an entry gives, by property name."""
    if "properties" not in entry:
        return {}
    props = entry["properties"]
    f = f"{field}.properties"
    if isinstance(props, list):
        if len(props) != len(PROPERTIES):
            c.fail(f, f"expected a list of {len(PROPERTIES)} values {PROPERTIES} or an object "
                      f"naming them, got {len(props)} values")
        return {p: c.number(v, f"{f}[{j}]", 0.0, 1.0)
                for j, (p, v) in enumerate(zip(PROPERTIES, props, strict=True))}
    c.obj(props, f, allowed=PROPERTIES)
    return {p: c.number(props[p], f"{f}.{p}", 0.0, 1.0) for p in PROPERTIES if p in props}


def _check_orderings(c: FieldChecker, raw, names: list[str]) -> dict[str, dict[str, float]]:
    """The properties the file re-ranks: property -> category -> projected value."""
    if raw is None:
        return {}
    c.obj(raw, "orderings", allowed=PROPERTIES)
    out = {}
    for prop in PROPERTIES:
        if prop not in raw:
            continue
        field = f"orderings.{prop}"
        groups = raw[prop]
        if (not isinstance(groups, list) or len(groups) < 2
                or not all(isinstance(g, list) and g for g in groups)):
            c.fail(field, f"expected at least two non-empty lists of categories (lowest "
                          f"first), got {_show(groups)}")
        seen = [x for g in groups for x in g]
        for x in seen:
            if not isinstance(x, str) or x not in names:
                c.fail(field, f"unknown category {_show(x)}; the catalog's are "
                              f"{', '.join(names)}")
        for x in seen:
            if seen.count(x) > 1:
                c.fail(field, f"category {x!r} is ranked twice; each appears once")
        missing = [n for n in names if n not in seen]
        if missing:
            c.fail(field, f"lacks {', '.join(map(repr, missing))}; an ordering ranks every "
                          f"category of the catalog (built-in ones included)")
        out[prop] = _ranks(groups, names, prop)
    return out


def _check_distinct(c: FieldChecker, cats: dict, user: list) -> None:
    names = list(cats)
    labels = np.stack([cats[n].label for n in names])
    for i in range(len(names)):
        for j in range(i):
            if np.allclose(labels[i], labels[j], rtol=0.0, atol=1e-9):
                named = [n for n in (names[i], names[j]) if n in user]
                where = f"categories.{named[0]}.properties" if named else "orderings"
                c.fail(where, f"{names[i]!r} has the same label as {names[j]!r} "
                              f"({np.round(labels[i], 4).tolist()}); two categories must "
                              "differ in at least one property")


def _layer(cats: dict, builtin: dict) -> dict:
    """The canonical user layer: each added or changed category, complete, label as values
    (what :meth:`Catalog.to_dict` returns and the cache keys hash)."""
    out = {}
    for n, k in cats.items():
        if n in builtin and _same_category(k, builtin[n]):
            continue
        entry = {"properties": {p: float(v) for p, v in zip(PROPERTIES, k.label, strict=True)},
                 "shape": k.shape, "size": [float(x) for x in k.size],
                 "aspect": [float(x) for x in k.aspect], "density": float(k.density),
                 "variability": {key: float(k.variability[key]) for key in _VARIABILITY_KEYS},
                 "surface": {key: float(v) for key, v in sorted(k.surface.items())},
                 "unseen": bool(k.unseen)}
        if n in builtin:
            entry = {"replace": True, **entry}
        out[n] = entry
    return {"categories": out}
