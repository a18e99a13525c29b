"""Input checks shared by the belief layer."""

from __future__ import annotations

import numbers

import numpy as np

from beliefplan.errors import InvalidInputError


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


def _check_spd(covs: np.ndarray, name: str, indexed: bool = True) -> None:
    """Raise InvalidInputError unless every matrix of ``covs`` (K, d, d) is SPD."""
    scale = np.maximum(1.0, np.max(np.abs(covs), axis=(1, 2)))
    asym = np.max(np.abs(covs - np.swapaxes(covs, 1, 2)), axis=(1, 2))
    bad = np.flatnonzero(asym > 1e-8 * scale)
    if bad.size:
        where = f"{name}[{bad[0]}]" if indexed else name
        raise InvalidInputError(f"{where} must be symmetric")
    try:
        np.linalg.cholesky(0.5 * (covs + np.swapaxes(covs, 1, 2)))
    except np.linalg.LinAlgError:
        low = np.linalg.eigvalsh(0.5 * (covs + np.swapaxes(covs, 1, 2)))[:, 0]
        i = int(np.argmin(low))
        where = f"{name}[{i}]" if indexed else name
        raise InvalidInputError(
            f"{where} must be positive definite; its smallest eigenvalue is {low[i]:.3g}"
        ) from None


def _as_generator(rng, name: str = "rng") -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool) and int(rng) >= 0:
        return np.random.default_rng(int(rng))
    raise InvalidInputError(
        f"{name} must be a numpy.random.Generator or a non-negative int seed; "
        f"got {type(rng).__name__}"
    )



def _check_observation(obs, dim: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate an Observation-like object of a belief over ``dim`` properties.

    Returns its mean (d,) and cov (d, d) as copies; an observation of another dimension is
    an InvalidInputError naming both dimensions.
    """
    try:
        mean, cov = obs.mean, obs.cov
    except AttributeError:
        raise InvalidInputError(
            f"obs must have .mean ({dim},) and .cov ({dim}, {dim}) "
            f"like an Observation; got {type(obs).__name__}"
        ) from None
    try:
        mean, cov = np.asarray(mean), np.asarray(cov)
        # a cast of complex values would silently drop the imaginary part
        real = not (np.iscomplexobj(mean) or np.iscomplexobj(cov))
        if real:
            mean = np.array(mean, dtype=float)
            cov = np.array(cov, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError("obs.mean and obs.cov must be numeric arrays") from None
    if not real:
        raise InvalidInputError("obs.mean and obs.cov must be real; got complex values")
    if mean.shape != (dim,):
        # the likeliest mistake: an estimate from a perceiver of another property space
        both = (f" (the observation has d = {mean.shape[0]} properties, the belief d = {dim})"
                if mean.ndim == 1 else "")
        raise InvalidInputError(
            f"obs.mean must have shape ({dim},){both}; got shape {mean.shape}"
        )
    if cov.shape != (dim, dim):
        raise InvalidInputError(
            f"obs.cov must have shape ({dim}, {dim}); got shape {cov.shape}"
        )
    if not np.all(np.isfinite(mean)):
        raise InvalidInputError("obs.mean contains NaN or inf")
    if not np.all(np.isfinite(cov)):
        raise InvalidInputError("obs.cov contains NaN or inf")
    _check_spd(cov[None], "obs.cov", indexed=False)
    return mean, 0.5 * (cov + cov.T)
