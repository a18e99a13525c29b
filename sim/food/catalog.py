"""The food catalog: categories, their expert labels, shapes and instance variability.

Labels are built the paper's way: experts order the categories per property (ties
allowed) and the ordering is projected linearly onto [0, 1]. The data lives in
``catalog.json`` so that it can be read and edited without touching code.

The module's functions (:func:`category_names`, :func:`get_category`, :func:`sample_object`,
...) read the built-in catalog; :class:`~beliefplan.sim.food.catalogs.Catalog` is a catalog
as an object, the built-in one or a user's catalog file merged over it.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from functools import cache
from importlib import resources

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.properties import PROPERTIES

SHAPES = ("box", "cylinder", "sphere", "capsule")


@dataclass(frozen=True)
class Category:
    """One food category.

    Parameters
    ----------
    name : str
    label : numpy.ndarray, shape (6,)
        Expert property label in [0, 1]^6.
    shape : str
        One of ``SHAPES``.
    size : tuple of float
        Range [low, high] of the first dimension, metres.
    aspect : tuple of float
        Further dimensions as multiples of the first.
    density : float
        kg/m^3.
    variability : dict
        Std of the ripeness and temperature factors and of independent jitter.
    unseen : bool
        Never used in training (tofu in the paper).
    surface : dict
        Surface physics the six properties do not carry: ``grip_friction``, the
        Coulomb coefficient of rubber finger pads on the food.
    """

    name: str
    label: np.ndarray
    shape: str
    size: tuple[float, float]
    aspect: tuple[float, ...]
    density: float
    variability: dict
    unseen: bool = False
    surface: dict = field(default_factory=lambda: {"grip_friction": 0.5})


@dataclass
class FoodState:
    """What an episode's actions have done to an object; persists across its probes.

    Attributes
    ----------
    holes : list of [x, y, depth]
        Punctures in the object frame (metres); a tool entering one meets no skin.
    dents : list of [x, y, set]
        Permanent plastic set of the surface at a point.
    tensile_damage : float
        Largest cohesive opening reached by a split, as a fraction of the opening
        at which the object separates (1 = separated).
    bend_set : float
        Permanent bend angle, radians.
    cracked : bool
        A brittle fracture has happened.
    pieces : int
        Number of pieces the object is in.
    """

    holes: list = field(default_factory=list)
    dents: list = field(default_factory=list)
    tensile_damage: float = 0.0
    bend_set: float = 0.0
    cracked: bool = False
    pieces: int = 1


@dataclass
class FoodObject:
    """One object instance.

    Parameters
    ----------
    category : str
    properties : numpy.ndarray, shape (6,)
        The instance's true properties (label plus ripeness/temperature/jitter).
    label : numpy.ndarray, shape (6,)
        Its category's expert label (the regression target, as in the paper).
    shape : str
    dims : tuple of float
        Shape dimensions (see ``catalog.json``), metres.
    mass : float
        kg.
    offset : numpy.ndarray, shape (3,)
        Placement on the board: x, y offset (m) and yaw (rad).
    instance_id : int
        Identifies the instance (for grouped data splits).
    state : FoodState
    surface : dict, optional
        Its category's surface physics (:attr:`Category.surface`), so that a task action
        needs no catalog look-up; None: the built-in category's.
    """

    category: str
    properties: np.ndarray
    label: np.ndarray
    shape: str
    dims: tuple
    mass: float
    offset: np.ndarray
    instance_id: int = 0
    state: FoodState = field(default_factory=FoodState)
    surface: dict | None = None

    @property
    def half_extents(self) -> tuple[float, float, float]:
        """Bounding half extents (x along the long axis, y, z), metres."""
        return half_extents(self.shape, self.dims)

    @property
    def height(self) -> float:
        """Full height, metres."""
        return 2.0 * self.half_extents[2]


def half_extents(shape: str, dims: tuple) -> tuple[float, float, float]:
    """Bounding-box half extents of a shape."""
    if shape == "box":
        return dims[0], dims[1], dims[2]
    if shape == "cylinder":
        return dims[0], dims[0], dims[1]
    if shape == "sphere":
        return dims[0], dims[0], dims[0]
    return dims[1] + dims[0], dims[0], dims[0]  # capsule along x


def top_height(shape: str, dims: tuple, x: float, y: float) -> float:
    """Height of the top surface above the object's centre at local (x, y).

    Returns ``-inf`` outside the footprint.
    """
    if shape == "box":
        return dims[2] if abs(x) <= dims[0] and abs(y) <= dims[1] else -np.inf
    if shape == "cylinder":
        return dims[1] if x * x + y * y <= dims[0] ** 2 else -np.inf
    if shape == "sphere":
        r2 = dims[0] ** 2 - x * x - y * y
        return r2**0.5 if r2 > 0 else -np.inf
    r, hl = dims
    xc = max(abs(x) - hl, 0.0)
    r2 = r * r - y * y - xc * xc
    return r2**0.5 if r2 > 0 else -np.inf


def _labels(orderings: dict, names: list[str]) -> dict[str, np.ndarray]:
    labels = {n: np.zeros(len(PROPERTIES)) for n in names}
    for j, prop in enumerate(PROPERTIES):
        for c, value in _ranks(orderings[prop], names, prop).items():
            labels[c][j] = value
    return labels


def _ranks(groups: list, names, prop: str) -> dict[str, float]:
    """One property's ordering (groups, lowest first) projected linearly onto [0, 1]."""
    seen = [c for g in groups for c in g]
    if sorted(seen) != sorted(names):  # a missing or repeated category
        raise InvalidInputError(
            f"catalog ordering of {prop!r} must list every category exactly once"
        )
    return {c: rank / (len(groups) - 1) for rank, group in enumerate(groups) for c in group}


# further dimensions after the first, per shape (sphere: the first is the radius)
ASPECTS = {"box": 2, "cylinder": 1, "sphere": 1, "capsule": 1}


def _validate(raw: object) -> None:
    """Check the catalog's structure; errors name the category and field."""
    if not isinstance(raw, dict):
        raise InvalidInputError("catalog.json must hold a JSON object")
    for key in ("orderings", "categories", "ripeness_effect", "temperature_effect"):
        if key not in raw:
            raise InvalidInputError(f"catalog.json lacks the field {key!r}")
    for prop in PROPERTIES:
        groups = raw["orderings"].get(prop)
        if not isinstance(groups, list) or len(groups) < 2:
            raise InvalidInputError(f"catalog ordering of {prop!r} needs at least two groups")
        for key in ("ripeness_effect", "temperature_effect"):
            if prop not in raw[key]:
                raise InvalidInputError(f"catalog field {key!r} lacks {prop!r}")
    for name, c in raw["categories"].items():
        for key in ("shape", "size", "aspect", "density", "variability"):
            if key not in c:
                raise InvalidInputError(f"catalog category {name!r} lacks the field {key!r}")
        if c["shape"] not in SHAPES:
            raise InvalidInputError(f"catalog category {name!r}: shape {c['shape']!r} is not "
                                    f"one of {SHAPES}")
        if len(c["aspect"]) != ASPECTS[c["shape"]]:
            raise InvalidInputError(f"catalog category {name!r}: a {c['shape']} takes "
                                    f"{ASPECTS[c['shape']]} aspect value(s); got {c['aspect']}")
        lo, hi = c["size"]
        if not 0 < lo <= hi:
            raise InvalidInputError(f"catalog category {name!r}: size range {c['size']} "
                                    f"must satisfy 0 < low <= high")
        for key in ("ripeness", "temperature", "jitter"):
            if key not in c["variability"]:
                raise InvalidInputError(f"catalog category {name!r}: variability lacks {key!r}")
        mu = c.get("surface", {}).get("grip_friction")
        if not isinstance(mu, int | float) or isinstance(mu, bool) or not 0 < mu <= 2:
            raise InvalidInputError(f"catalog category {name!r}: surface.grip_friction must be "
                                    f"a number in (0, 2]; got {mu!r}")


@cache
def _load() -> tuple[dict[str, Category], dict]:
    raw = json.loads(resources.files("beliefplan.sim.food").joinpath("catalog.json").read_text())
    _validate(raw)
    names = list(raw["categories"])
    labels = _labels(raw["orderings"], names)
    cats = {}
    for n, c in raw["categories"].items():
        labels[n].setflags(write=False)
        cats[n] = Category(
            name=n,
            label=labels[n],
            shape=c["shape"],
            size=tuple(c["size"]),
            aspect=tuple(c["aspect"]),
            density=float(c["density"]),
            variability=dict(c["variability"]),
            unseen=bool(c.get("unseen", False)),
            surface=dict(c["surface"]),
        )
    effects = {k: np.array([raw[k][p] for p in PROPERTIES])
               for k in ("ripeness_effect", "temperature_effect")}
    for v in effects.values():
        v.setflags(write=False)
    return cats, effects


def _same_category(a: Category, b: Category) -> bool:
    return (np.array_equal(a.label, b.label) and a.shape == b.shape and a.size == b.size
            and a.aspect == b.aspect and a.density == b.density
            and a.variability == b.variability and a.unseen == b.unseen
            and a.surface == b.surface)


def _digest(layer: dict) -> str:
    blob = json.dumps(layer, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def categories() -> dict[str, Category]:
    """All categories of the built-in catalog by name, in catalog order."""
    return dict(_load()[0])


def category_names(include_unseen: bool = True) -> tuple[str, ...]:
    """Built-in category names; ``include_unseen=False`` gives the training categories."""
    return tuple(n for n, c in _load()[0].items() if include_unseen or not c.unseen)


def lookup(cats: dict, name) -> Category:
    """``cats[name]``, or an UnknownNameError listing the known categories."""
    if not isinstance(name, str) or name not in cats:
        raise UnknownNameError("food category", name, cats)
    return cats[name]


def get_category(name: str) -> Category:
    """Look a built-in category up by name.

    Raises
    ------
    UnknownNameError
        Listing the known categories.
    """
    return lookup(_load()[0], name)


def label_matrix(names=None) -> np.ndarray:
    """Built-in expert labels, shape (K, 6), for ``names`` (default: all categories)."""
    names = category_names() if names is None else names
    return np.stack([get_category(n).label for n in names])


def prototype_object(category: str) -> FoodObject:
    """The built-in category's typical instance (:func:`prototype_of`)."""
    return prototype_of(get_category(category))


def prototype_of(cat: Category) -> FoodObject:
    """A category's typical instance: its label as properties, the middle of its size
    range, centred on the board."""
    first = 0.5 * (cat.size[0] + cat.size[1])
    dims = (first, *(first * a for a in cat.aspect))
    return _build(cat, cat.label.copy(), dims, np.zeros(3), -1)


#: How far a widened size spread may take an instance from its category's middle size
#: (a fraction of it): the arms' plans and the board hold objects within it.
MAX_SIZE_SPREAD = 0.5


def draw_instance(cat: Category, effects: dict, rng: np.random.Generator,
                  instance_id: int = 0, spread: float = 1.0) -> FoodObject:
    """Draw one instance of a category, its properties moved by ``effects`` (the catalog's
    ``ripeness_effect`` and ``temperature_effect``).

    ``spread`` multiplies the within-category variability: the ripeness, temperature and
    jitter stds and the size range's half width about its middle (sizes kept within
    :data:`MAX_SIZE_SPREAD` of the middle, or the category's own range where that is
    wider). The draws are the same for every ``spread``, so instances of one seed differ
    only in how far they lie from their category.
    """
    v = cat.variability
    if spread == 1.0:
        v_r, v_t, v_j = v["ripeness"], v["temperature"], v["jitter"]
    else:
        v_r, v_t, v_j = (spread * v[k] for k in ("ripeness", "temperature", "jitter"))
    props = (
        cat.label
        + v_r * rng.standard_normal() * effects["ripeness_effect"]
        + v_t * rng.standard_normal() * effects["temperature_effect"]
        + v_j * rng.standard_normal(len(PROPERTIES))
    )
    props = np.clip(props, 0.0, 1.0)
    first = rng.uniform(*cat.size)
    if spread != 1.0:
        mid = 0.5 * (cat.size[0] + cat.size[1])
        first = float(np.clip(mid + spread * (first - mid),
                              min(cat.size[0], (1.0 - MAX_SIZE_SPREAD) * mid),
                              max(cat.size[1], (1.0 + MAX_SIZE_SPREAD) * mid)))
    dims = (first, *(first * a for a in cat.aspect))
    offset = np.array([rng.uniform(-0.01, 0.01), rng.uniform(-0.01, 0.01),
                       rng.uniform(-0.3, 0.3)])
    return _build(cat, props, dims, offset, instance_id)


def _volume(shape: str, dims: tuple) -> float:
    hx, hy, hz = half_extents(shape, dims)
    return {"box": 8 * hx * hy * hz, "cylinder": 2 * np.pi * dims[0] ** 2 * dims[1],
            "sphere": 4 / 3 * np.pi * dims[0] ** 3,
            "capsule": np.pi * dims[0] ** 2 * (2 * dims[1] + 4 / 3 * dims[0])}[shape]


def _build(cat: Category, props: np.ndarray, dims: tuple, offset: np.ndarray,
           instance_id: int) -> FoodObject:
    return FoodObject(
        category=cat.name,
        properties=props,
        label=cat.label.copy(),
        shape=cat.shape,
        dims=tuple(float(d) for d in dims),
        mass=float(cat.density * _volume(cat.shape, dims)),
        offset=offset,
        instance_id=instance_id,
        surface=dict(cat.surface),
    )


def sample_object(category: str, rng: np.random.Generator, instance_id: int = 0) -> FoodObject:
    """Draw one instance of a built-in category (:func:`draw_instance`).

    Parameters
    ----------
    category : str
    rng : numpy.random.Generator
    instance_id : int

    Returns
    -------
    FoodObject
    """
    return draw_instance(get_category(category), _load()[1], rng, instance_id)
