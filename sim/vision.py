"""What the robot's camera measures of an object before touching it: its extent.

A grasp fails on an object wider than the hand opens, and none of the six properties says
how wide an object is: a category's size spread (its ``size_cv``, widened along the
difficulty axis) is geometry, not material. A robot sees that geometry before it probes:
a depth camera over the board and a box fitted to the object's points. :func:`look`
models that measurement as the object's oriented box plus the camera's error, so outcome
models can read it beside the belief (:meth:`beliefplan.rewards.RewardTable.seeing`).
The runner's trials look at each object once, before its first probe, with the noise
scaled by the robot's ``sensor_noise`` like every haptic channel's; no probe records it,
so it is not part of a data set's cache key.

The box is the simulated body's own (:meth:`Kitchen._place` builds the collision box from
``half_extents``); its yaw is the box fit's to find, so the widths come sorted, not in
the board's axes.
"""

from __future__ import annotations

import numpy as np

from beliefplan.errors import InvalidInputError
from beliefplan.sim.food.catalog import FoodObject
from beliefplan.sim.manipulation import check_object
from beliefplan.validation import check_scalar

__all__ = ["EXTENT_NAMES", "EXTENT_NOISE_M", "look"]

#: The measured extent's components, in order (metres).
EXTENT_NAMES = ("narrow_width", "wide_width", "height")
#: Standard deviation of each measured extent, m. A box fitted to a tabletop object's depth
#: points at 0.5-0.7 m (a structured-light or stereo camera of the Intel RealSense D4xx
#: class: depth RMS error under 2 % at 2 m, falling with the square of the distance, so a
#: few millimetres here, with the segmentation's edge pixels): assumed, not calibrated.
EXTENT_NOISE_M = 0.002


def look(obj: FoodObject, rng: np.random.Generator, noise_scale: float = 1.0) -> np.ndarray:
    """The object's extent as the camera measures it.

    Parameters
    ----------
    obj : FoodObject
    rng : numpy.random.Generator
        The measurement's noise stream.
    noise_scale : float
        Multiplier on :data:`EXTENT_NOISE_M` (the robot's sensor-noise multiplier).

    Raises
    ------
    InvalidInputError
        For something that is not a food object with physical numbers, an rng that is
        not a Generator, or a negative or non-numeric ``noise_scale``.

    Returns
    -------
    numpy.ndarray, shape (3,)
        Narrow and wide horizontal width and height, m (:data:`EXTENT_NAMES`), each at
        least a millimetre.
    """
    hx, hy, hz = check_object(obj, "look").half_extents
    if not isinstance(rng, np.random.Generator):
        raise InvalidInputError(f"look: rng must be a numpy Generator; got "
                                f"{type(rng).__name__}")
    noise_scale = check_scalar(noise_scale, "noise_scale", "real", low=0.0)
    true = np.array([2.0 * min(hx, hy), 2.0 * max(hx, hy), 2.0 * hz])
    measured = true + rng.normal(0.0, EXTENT_NOISE_M * float(noise_scale), 3)
    return np.maximum(measured, 1e-3)
