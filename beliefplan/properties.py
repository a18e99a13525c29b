"""Property spaces: the axes a perceiver estimates and a belief lives on.

The default is the six-dimensional space of Gemici & Saxena, every property on [0, 1]
(:data:`PROPERTIES`, :data:`DEFAULT_SPACE`). A lab with other labels (a break force in
newtons, a stiffness class) describes them with a :class:`PropertySpace` of its own, of any
dimension d >= 1: perceivers clip their estimates to its bounds and report errors in its
units, and beliefs, categories, reward tables and planners take their dimension from it.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence

import numpy as np

from beliefplan.errors import InvalidInputError

#: Axis names of the default property space, in order. A property vector is float (6,) in [0, 1].
PROPERTIES: tuple[str, ...] = (
    "hardness",
    "plasticity",
    "elasticity",
    "tensile_strength",
    "brittleness",
    "adhesiveness",
)
N_PROPERTIES = len(PROPERTIES)


class PropertySpace:
    """Named physical properties, each on a closed range ``[low, high]``.

    Parameters
    ----------
    names : sequence of str, length d
        Property names, unique, non-empty; ``d >= 1``.
    low, high : float or sequence of float, length d
        Each property's bounds (a scalar applies to all); finite, ``low < high``.
    units : str or sequence of str, optional
        Each property's unit (e.g. ``"N"``), for reports; ``""`` where unitless.

    Raises
    ------
    InvalidInputError
        On no names, a duplicate or empty name, bounds of the wrong length, non-finite
        bounds, or ``low >= high`` (naming the property).

    Examples
    --------
    >>> space = PropertySpace(["break_force"], low=0.0, high=40.0, units=["N"])
    >>> space.dim, space.normalize([[20.0]]).tolist()
    (1, [[0.5]])
    """

    def __init__(self, names: Sequence[str], low=0.0, high=1.0, units=None):
        if isinstance(names, str) or not isinstance(names, Sequence):
            raise InvalidInputError(f"property names must be a sequence of str; got "
                                    f"{type(names).__name__}")
        names = tuple(names)
        if not names:
            raise InvalidInputError("a property space needs at least one property name")
        for i, n in enumerate(names):
            if not isinstance(n, str) or not n.strip():
                raise InvalidInputError(f"property name {i} must be a non-empty string; "
                                        f"got {n!r}")
        dup = [n for n in names if names.count(n) > 1]
        if dup:
            raise InvalidInputError(f"property name {dup[0]!r} appears more than once")
        d = len(names)
        self.names = names
        self.low = self._bounds(low, "low", names)
        self.high = self._bounds(high, "high", names)
        for n, lo, hi in zip(names, self.low, self.high, strict=True):
            if not lo < hi:
                raise InvalidInputError(f"property {n!r}: low ({lo:g}) must be below high "
                                        f"({hi:g})")
        if units is None:
            units = ("",) * d
        elif isinstance(units, str):
            units = (units,) * d
        units = tuple(units)
        if len(units) != d or not all(isinstance(u, str) for u in units):
            raise InvalidInputError(f"units must be {d} strings, one per property; got "
                                    f"{units!r}")
        self.units = units
        self.low.setflags(write=False)
        self.high.setflags(write=False)

    @staticmethod
    def _bounds(value, field: str, names: tuple[str, ...]) -> np.ndarray:
        d = len(names)
        if isinstance(value, numbers.Real) and not isinstance(value, bool):
            arr = np.full(d, float(value))
        else:
            try:
                arr = np.array(value, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise InvalidInputError(f"{field} must be a number or {d} numbers; got "
                                        f"{value!r}") from None
            if arr.shape != (d,):
                raise InvalidInputError(f"{field} must have {d} values, one per property "
                                        f"{names}; got {arr.size}")
        for n, v in zip(names, arr, strict=True):
            if not math.isfinite(v):
                raise InvalidInputError(f"property {n!r}: {field} must be finite; got {v}")
        return arr

    # -- the space's shape ----------------------------------------------------------------

    @property
    def dim(self) -> int:
        """Number of properties d."""
        return len(self.names)

    @property
    def span(self) -> np.ndarray:
        """``high - low``, shape (d,)."""
        return self.high - self.low

    @property
    def is_default(self) -> bool:
        """Whether this is the paper's six properties on [0, 1]."""
        return self == DEFAULT_SPACE

    def __eq__(self, other) -> bool:
        return (isinstance(other, PropertySpace) and self.names == other.names
                and np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high)
                and self.units == other.units)

    def __hash__(self) -> int:
        return hash((self.names, tuple(self.low), tuple(self.high), self.units))

    def __repr__(self) -> str:
        if self.is_default:
            return "PropertySpace.default()"
        return (f"PropertySpace({list(self.names)!r}, low={self.low.tolist()!r}, "
                f"high={self.high.tolist()!r}, units={list(self.units)!r})")

    def __reduce__(self):
        return (PropertySpace, (self.names, self.low.tolist(), self.high.tolist(), self.units))

    @classmethod
    def default(cls) -> PropertySpace:
        """The paper's six properties on [0, 1] (:data:`DEFAULT_SPACE`)."""
        return DEFAULT_SPACE

    def to_dict(self) -> dict:
        """A JSON-ready description: ``{"names", "low", "high", "units"}``."""
        return {"names": list(self.names), "low": self.low.tolist(),
                "high": self.high.tolist(), "units": list(self.units)}

    @classmethod
    def from_dict(cls, spec: dict) -> PropertySpace:
        """Inverse of :meth:`to_dict` (``low``, ``high``, ``units`` optional; any other key
        is refused, so that a misspelt bound is not silently the default)."""
        if not isinstance(spec, dict) or "names" not in spec:
            raise InvalidInputError("a property space description needs a 'names' list")
        unknown = [k for k in spec if k not in ("names", "low", "high", "units")]
        if unknown:
            raise InvalidInputError(f"a property space description has an unknown key "
                                    f"{unknown[0]!r}; known: names, low, high, units")
        return cls(spec["names"], spec.get("low", 0.0), spec.get("high", 1.0),
                   spec.get("units"))

    # -- values -----------------------------------------------------------------------------

    def check(self, y, name: str = "y", clip: bool = False) -> np.ndarray:
        """Validate property vectors of this space.

        Parameters
        ----------
        y : array_like, shape (d,) or (n, d); shape (n,) also for a one-property space
        name : str
            Name used in error messages.
        clip : bool
            Clip to the bounds instead of refusing values outside them.

        Returns
        -------
        numpy.ndarray, shape (d,) or (n, d)
            A float64 copy; a one-property ``(n,)`` input comes back as ``(n, 1)``.

        Raises
        ------
        InvalidInputError
            On a wrong shape, NaN/inf, or (unless ``clip``) a value outside its property's
            bounds, naming the property and the row.
        """
        try:
            arr = np.array(y, dtype=float)
        except (TypeError, ValueError):
            raise InvalidInputError(f"{name} must be numeric property vectors over "
                                    f"{self.names}") from None
        if self.dim == 1 and arr.ndim == 1 and arr.shape[0] != 1:
            arr = arr[:, None]
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.dim:
            raise InvalidInputError(
                f"{name} must have shape ({self.dim},) or (n, {self.dim}) over {self.names}; "
                f"got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"{name} contains NaN or inf")
        if clip:
            return np.clip(arr, self.low, self.high)
        # a rounding-level excursion (1e-12 of the span) is not a label outside the space
        tol = 1e-12 * self.span
        bad = (arr < self.low - tol) | (arr > self.high + tol)
        if bad.any():
            where = np.argwhere(bad)[0]
            j = int(where[-1])
            row = f" (row {int(where[0])})" if arr.ndim == 2 else ""
            raise InvalidInputError(
                f"{name}: {self.names[j]!r}{row} is {arr[tuple(where)]:g}, outside "
                f"[{self.low[j]:g}, {self.high[j]:g}]")
        return np.clip(arr, self.low, self.high)

    def normalize(self, y) -> np.ndarray:
        """Map values onto [0, 1] per property: ``(y - low) / (high - low)``."""
        return (np.asarray(y, dtype=float) - self.low) / self.span

    def denormalize(self, u) -> np.ndarray:
        """Inverse of :meth:`normalize`."""
        return np.asarray(u, dtype=float) * self.span + self.low

    def denormalize_cov(self, cov) -> np.ndarray:
        """A covariance (..., d, d) of normalized values in the space's units."""
        s = self.span
        return np.asarray(cov, dtype=float) * s[:, None] * s[None, :]


#: The paper's space: :data:`PROPERTIES`, each on [0, 1].
DEFAULT_SPACE = PropertySpace(PROPERTIES)


def as_space(space) -> PropertySpace:
    """``space`` itself, or :data:`DEFAULT_SPACE` for None.

    Raises
    ------
    InvalidInputError
        For anything that is not a :class:`PropertySpace`.
    """
    if space is None:
        return DEFAULT_SPACE
    if not isinstance(space, PropertySpace):
        raise InvalidInputError(f"properties must be a beliefplan.properties.PropertySpace; "
                                f"got {type(space).__name__}")
    return space


def as_property_array(y, name: str = "y") -> np.ndarray:
    """Validate property vectors of the default space.

    Parameters
    ----------
    y : array_like, shape (6,) or (n, 6)
        Property vectors in [0, 1].
    name : str
        Name used in error messages.

    Returns
    -------
    numpy.ndarray, shape (6,) or (n, 6)
        A float64 copy.
    """
    arr = np.array(y, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != N_PROPERTIES:
        raise InvalidInputError(
            f"{name} must have shape (6,) or (n, 6) over {PROPERTIES}; got shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise InvalidInputError(f"{name} contains NaN or inf")
    if np.any(arr < 0.0) or np.any(arr > 1.0):
        bad = int(np.argwhere((arr < 0) | (arr > 1))[0][-1])
        raise InvalidInputError(f"{name}: {PROPERTIES[bad]!r} lies outside [0, 1]")
    return arr
