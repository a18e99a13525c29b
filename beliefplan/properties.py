"""The six-dimensional physical property space of Gemici & Saxena."""

from __future__ import annotations

import numpy as np

from beliefplan.errors import InvalidInputError

#: Axis names of the property space, in order. A property vector is float (6,) in [0, 1].
PROPERTIES: tuple[str, ...] = (
    "hardness",
    "plasticity",
    "elasticity",
    "tensile_strength",
    "brittleness",
    "adhesiveness",
)
N_PROPERTIES = len(PROPERTIES)


def as_property_array(y, name: str = "y") -> np.ndarray:
    """Validate property vectors.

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
