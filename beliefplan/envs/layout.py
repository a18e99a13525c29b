"""What a learner sees: the observation layouts of :class:`beliefplan.envs.FoodProbeEnv`.

``observation="moments"`` (the default)
    ``features``, ``last_probe``, ``weights``, ``mean``, ``std``, ``subgoal``, ``progress``:
    the latest probe's features and the belief's mixture weights and moments.
``observation="features"``
    ``features``, ``last_probe``, ``subgoal``, ``progress``: the latest probe alone, no
    belief (a learner that must integrate the probes itself, e.g. with a recurrent policy).
``observation="mixture"``
    The moments' blocks and the full mixture in a fixed size: ``component_means`` (K x d,
    row by row) and ``component_covs`` (the upper triangle of each component's covariance,
    diagonal included, K x d(d+1)/2, row by row). K (the prior's components) never changes
    within an environment, so the layout does not either.
"""

from __future__ import annotations

import numpy as np

from beliefplan.perception.features import EPS, FEATURES_PER_INPUT

__all__ = ["FEATURE_HIGH", "FEATURE_LOW", "OBSERVATIONS", "fill_observation", "layout"]

#: Feature clipping range: ``log10(EPS)`` and a bound above every sensor's full scale.
FEATURE_LOW = float(np.log10(EPS))
FEATURE_HIGH = 12.0
#: The observation options (``FoodProbeEnv(observation=...)``).
OBSERVATIONS = ("moments", "features", "mixture")
# each block's range; the belief's are the property space's [0, 1] (a covariance entry of
# properties in [0, 1] lies in [-1, 1])
_RANGES = {"features": (FEATURE_LOW, FEATURE_HIGH), "component_covs": (-1.0, 1.0)}


def layout(kind: str, n_channels: int, n_info: int, k: int, d: int, n_subgoals: int):
    """The blocks of an observation: (dict of name to slice, low (D,), high (D,))."""
    sizes = {"features": n_channels * FEATURES_PER_INPUT, "last_probe": n_info}
    if kind != "features":
        sizes.update(weights=k, mean=d, std=d)
    if kind == "mixture":
        sizes.update(component_means=k * d, component_covs=k * d * (d + 1) // 2)
    sizes.update(subgoal=n_subgoals, progress=1)
    slices, start = {}, 0
    for name, n in sizes.items():
        slices[name] = slice(start, start + n)
        start += n
    low, high = np.zeros(start, dtype=np.float32), np.ones(start, dtype=np.float32)
    for name, (lo, hi) in _RANGES.items():
        if name in slices:
            low[slices[name]], high[slices[name]] = lo, hi
    return slices, low, high


def fill_observation(out: np.ndarray, slices: dict, features, last, belief, subgoal: int,
                     progress: float) -> None:
    """Write one observation's blocks into ``out`` (float64, zeros), unclipped."""
    out[slices["features"]] = np.clip(features, FEATURE_LOW, FEATURE_HIGH)
    if last is not None:
        out[slices["last_probe"].start + last] = 1.0
    if "weights" in slices:
        out[slices["weights"]] = belief.weights
        out[slices["mean"]] = belief.mean()
        out[slices["std"]] = np.sqrt(np.clip(np.diag(belief.cov()), 0.0, None))
    if "component_means" in slices:
        out[slices["component_means"]] = belief.means.reshape(-1)
        rows, cols = np.triu_indices(belief.means.shape[1])
        out[slices["component_covs"]] = belief.covs[:, rows, cols].reshape(-1)
    out[slices["subgoal"].start + subgoal] = 1.0
    out[slices["progress"]] = progress
