"""Haptic categories: Gaussian clusters of estimated properties, one Dirichlet process per action.

Gemici & Saxena (Section VI-D) discover "haptic categories" by running a Dirichlet-process
(Chinese-restaurant) assignment, their eq. 1, over the property estimates of the training
recordings of each information-gathering action; every category is a Gaussian
``N(y; mu_z, Sigma_z)`` in the property space (6-D in the paper; any d >= 1 here, taken
from the estimates), and the union over actions is the basis of
the mixture belief.

Why a variational DP mixture instead of eq. 1
---------------------------------------------
Eq. 1 is one step of a collapsed Gibbs sampler: its result depends on the visiting order and
on the random draws, needs a burn-in and a rule for when to stop, and a hand-written sampler
would be one more piece of numerical code to maintain. We fit scikit-learn's
:class:`~sklearn.mixture.BayesianGaussianMixture` with a ``"dirichlet_process"`` weight prior
(stick-breaking, concentration ``alpha`` as in eq. 1) and full covariances instead:

- it targets the same model (an infinite Gaussian mixture with a DP prior over weights),
  truncated at ``max_components``;
- it is deterministic for a fixed ``random_state`` (variational inference, no sampling),
  so categories, beliefs and plans are reproducible;
- it is a well-kept, tested library implementation with full covariance matrices.

Components the DP leaves (almost) empty are dropped: a kept component must hold more than
``1 / (2 n)`` of the weight and at least two samples by hard assignment. Samples of dropped
components are re-assigned to the most responsible kept one, so the counts of an action sum
to its number of samples. Covariances are regularized so that their smallest eigenvalue is at
least ``reg_covar``, which keeps every category's density finite in the belief update.
"""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from sklearn.exceptions import ConvergenceWarning
from sklearn.mixture import BayesianGaussianMixture

from beliefplan.belief._checks import _check_spd, _readonly
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.properties import as_space
from beliefplan.validation import check_scalar

__all__ = ["HapticCategories", "discover_categories", "regularize_covariances"]

_PRIOR_KINDS = ("uniform", "counts")



def regularize_covariances(covs: np.ndarray, floor: float) -> np.ndarray:
    """Symmetrize covariances and raise every eigenvalue to at least ``floor``.

    Parameters
    ----------
    covs : numpy.ndarray, shape (K, d, d)
        Covariance matrices (finite).
    floor : float
        Smallest allowed eigenvalue (> 0).

    Returns
    -------
    numpy.ndarray, shape (K, d, d)
        New symmetric positive definite matrices.
    """
    sym = 0.5 * (covs + np.swapaxes(covs, -1, -2))
    vals, vecs = np.linalg.eigh(sym)
    vals = np.maximum(vals, floor)
    out = np.einsum("kij,kj,klj->kil", vecs, vals, vecs)
    # eigh round-off can leave ~1e-17 asymmetry; callers check symmetry strictly
    return 0.5 * (out + np.swapaxes(out, -1, -2))


@dataclass(frozen=True, eq=False)
class HapticCategories:
    """The haptic categories discovered for all actions, stacked.

    Parameters
    ----------
    means : numpy.ndarray, shape (K, d)
        Category means in property space; d >= 1 is taken from them (:attr:`dim`).
    covs : numpy.ndarray, shape (K, d, d)
        Category covariances, symmetric positive definite.
    counts : numpy.ndarray of int, shape (K,)
        Training samples assigned to each category (>= 0).
    actions : numpy.ndarray of str, shape (K,)
        The action whose estimates produced each category.

    Raises
    ------
    InvalidInputError
        On mismatched shapes, NaN/inf, negative counts or a covariance that is not
        symmetric positive definite.

    Notes
    -----
    All arrays are copies and read-only.
    """

    means: np.ndarray
    covs: np.ndarray
    counts: np.ndarray
    actions: np.ndarray

    def __post_init__(self):
        means = np.array(self.means, dtype=float)
        if means.ndim != 2 or means.shape[1] < 1 or means.shape[0] < 1:
            raise InvalidInputError(
                f"means must have shape (K, d) with K >= 1 and d >= 1; got shape {means.shape}"
            )
        k, d = means.shape
        covs = np.array(self.covs, dtype=float)
        if covs.shape != (k, d, d):
            raise InvalidInputError(
                f"covs must have shape ({k}, {d}, {d}) to match the means; "
                f"got shape {covs.shape}"
            )
        counts = np.array(self.counts)
        if counts.shape != (k,):
            raise InvalidInputError(f"counts must have shape ({k},); got shape {counts.shape}")
        if not np.issubdtype(counts.dtype, np.integer):
            if not (np.all(np.isfinite(counts)) and np.all(counts == np.round(counts))):
                raise InvalidInputError("counts must hold whole numbers")
            counts = counts.astype(np.int64)
        if np.any(counts < 0):
            raise InvalidInputError(f"counts must be >= 0; got minimum {counts.min()}")
        actions = np.array(self.actions, dtype=str)
        if actions.shape != (k,):
            raise InvalidInputError(f"actions must have shape ({k},); got shape {actions.shape}")
        if not (np.all(np.isfinite(means)) and np.all(np.isfinite(covs))):
            raise InvalidInputError("means and covs must be finite (no NaN or inf)")
        _check_spd(covs, "covs")
        object.__setattr__(self, "means", _readonly(means))
        object.__setattr__(self, "covs", _readonly(0.5 * (covs + np.swapaxes(covs, 1, 2))))
        object.__setattr__(self, "counts", _readonly(counts.astype(np.int64)))
        object.__setattr__(self, "actions", _readonly(actions))

    def __setstate__(self, state: dict) -> None:
        # unpickled arrays come back writeable; keep the categories immutable
        for name, value in state.items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    @property
    def n_components(self) -> int:
        """Number of categories K."""
        return int(self.means.shape[0])

    @property
    def dim(self) -> int:
        """Number of properties d of the space the categories live in."""
        return int(self.means.shape[1])

    def __len__(self) -> int:
        return self.n_components

    def prior_weights(self, kind: str = "uniform") -> np.ndarray:
        """Prior mixture weights over the categories.

        Parameters
        ----------
        kind : {"uniform", "counts"}
            ``"uniform"``: every category equally likely (the paper's initial belief);
            ``"counts"``: proportional to the training samples assigned to each.

        Returns
        -------
        numpy.ndarray, shape (K,)
            Non-negative weights summing to 1.
        """
        if kind == "uniform":
            return np.full(self.n_components, 1.0 / self.n_components)
        if kind == "counts":
            total = int(self.counts.sum())
            if total == 0:
                raise InvalidInputError(
                    "kind='counts' needs at least one assigned sample; all counts are 0"
                )
            return self.counts / total
        raise UnknownNameError("prior weight kind", kind, _PRIOR_KINDS)

    def __repr__(self) -> str:
        acts = ", ".join(
            f"{a}: {n}" for a, n in zip(*np.unique(self.actions, return_counts=True), strict=True)
        )
        return f"HapticCategories(K={self.n_components}; {acts})"



def _seed(random_state) -> int:
    # sklearn would fall back to numpy's global RandomState for None; we never do
    if isinstance(random_state, np.random.Generator):
        return int(random_state.integers(0, 2**31 - 1))
    if isinstance(random_state, numbers.Integral) and not isinstance(random_state, bool):
        if not 0 <= int(random_state) < 2**32:
            raise InvalidInputError(f"random_state must lie in [0, 2**32); got {random_state!r}")
        return int(random_state)
    raise InvalidInputError(
        "random_state must be an int or a numpy.random.Generator; "
        f"got {type(random_state).__name__}"
    )


def _check_estimates(estimates) -> dict[str, np.ndarray]:
    if not isinstance(estimates, Mapping):
        raise InvalidInputError(
            f"estimates must be a mapping action -> array (n, d); "
            f"got {type(estimates).__name__}"
        )
    if not estimates:
        raise InvalidInputError("estimates is empty; give at least one action")
    out = {}
    dim = None  # every action's estimates must lie in one space: d from the first one
    for action in sorted(estimates, key=str):
        if not isinstance(action, str) or not action:
            raise InvalidInputError(
                f"estimates keys must be non-empty action names; got {action!r}"
            )
        arr = np.array(estimates[action], dtype=float)
        if arr.ndim != 2 or arr.shape[1] < 1:
            raise InvalidInputError(
                f"estimates[{action!r}] must have shape (n, d) with d >= 1; "
                f"got shape {arr.shape}"
            )
        if dim is None:
            dim, first = arr.shape[1], action
        elif arr.shape[1] != dim:
            raise InvalidInputError(
                f"estimates[{action!r}] has d = {arr.shape[1]} properties but "
                f"estimates[{first!r}] has d = {dim}; all actions must share one space"
            )
        if arr.shape[0] < 2:
            raise InvalidInputError(
                f"estimates[{action!r}] needs n >= 2 samples to fit categories; "
                f"got n = {arr.shape[0]}"
            )
        if not np.all(np.isfinite(arr)):
            raise InvalidInputError(f"estimates[{action!r}] contains NaN or inf")
        out[action] = arr
    return out


def _fit_action(
    y: np.ndarray, concentration: float, max_components: int, reg_covar: float, seed: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fit one action's DP mixture; return kept means (k, d), covs (k, d, d), counts (k,)."""
    n = y.shape[0]
    bgm = BayesianGaussianMixture(
        n_components=min(max_components, n),
        covariance_type="full",
        weight_concentration_prior_type="dirichlet_process",
        weight_concentration_prior=concentration,
        reg_covar=reg_covar,
        max_iter=500,
        random_state=seed,
    )
    with warnings.catch_warnings():
        # a not fully converged variational fit still gives usable categories
        warnings.simplefilter("ignore", ConvergenceWarning)
        bgm.fit(y)
    resp = bgm.predict_proba(y)  # (n, C)
    hard = np.bincount(resp.argmax(axis=1), minlength=resp.shape[1])
    keep = (bgm.weights_ > 1.0 / (2 * n)) & (hard >= 2)
    if not np.any(keep):  # e.g. two samples in two components: keep the heaviest
        keep[np.argmax(bgm.weights_)] = True
    # re-assign samples of dropped components so each action's counts sum to n
    counts = np.bincount(resp[:, keep].argmax(axis=1), minlength=int(keep.sum()))
    covs = regularize_covariances(bgm.covariances_[keep], reg_covar)
    return bgm.means_[keep].copy(), covs, counts


def discover_categories(
    estimates: Mapping[str, np.ndarray],
    concentration: float = 1.0,
    max_components: int = 10,
    reg_covar: float = 1e-3,
    random_state: int | np.random.Generator = 0,
    properties=None,
) -> HapticCategories:
    """Discover haptic categories per action with a variational Dirichlet-process mixture.

    Parameters
    ----------
    estimates : mapping of str to array_like, shape (n_a, d)
        Per action, out-of-fold property estimates of its training recordings (e.g.
        :attr:`~beliefplan.perception.SVRPerceiver.oof_`); finite, ``n_a >= 2``; every
        action's arrays share one dimension d >= 1, which the categories take.
    concentration : float
        Dirichlet-process concentration ``alpha`` (> 0); larger values favour more
        categories.
    max_components : int
        Truncation level of the DP per action (>= 1); each action uses
        ``min(max_components, n_a)``.
    reg_covar : float
        Added to the covariance diagonal during fitting and the floor on every
        category covariance's eigenvalues afterwards (> 0, in the squared units of the
        estimates: of [0, 1] labels in the default space).
    random_state : int or numpy.random.Generator
        Seed of the variational initialization; the same seed is used for every action,
        so the result does not depend on the order of ``estimates``. A Generator is drawn
        from once.
    properties : PropertySpace, optional
        The space the estimates are in (a perceiver's ``properties_``). The mixture is
        fitted on the estimates normalized to [0, 1] per property, so ``reg_covar`` and
        the categories do not depend on the units; means and covariances come back in the
        space's units. Default: the estimates as they are (the paper's [0, 1] labels).

    Returns
    -------
    HapticCategories
        Categories of all actions stacked, actions in sorted order.

    Raises
    ------
    InvalidInputError
        On an empty mapping, a bad shape (actions of different d included), NaN/inf, fewer
        than 2 samples for an action, or a bad ``random_state``.
    ParameterRangeError
        On a non-positive ``concentration`` or ``reg_covar``, or ``max_components < 1``.
    """
    data = _check_estimates(estimates)
    concentration = check_scalar(concentration, "concentration", "real", low=0.0, low_open=True,
                                 context="discover_categories")
    reg_covar = check_scalar(reg_covar, "reg_covar", "real", low=0.0, low_open=True,
                             context="discover_categories")
    max_components = check_scalar(max_components, "max_components", low=1,
                                  context="discover_categories")
    seed = _seed(random_state)
    space = None if properties is None else as_space(properties)
    if space is not None:
        dim = next(iter(data.values())).shape[1]
        if space.dim != dim:
            raise InvalidInputError(f"properties has d = {space.dim} properties {space.names}; "
                                    f"the estimates have d = {dim}")

    means, covs, counts, actions = [], [], [], []
    for action, y in data.items():
        if space is None:
            m, c, n = _fit_action(y, concentration, int(max_components), reg_covar, seed)
        else:  # the default space's normalized coordinates are the values, bit for bit
            m, c, n = _fit_action(space.normalize(y), concentration, int(max_components),
                                  reg_covar, seed)
            m, c = space.denormalize(m), space.denormalize_cov(c)
        means.append(m)
        covs.append(c)
        counts.append(n)
        actions.extend([action] * len(n))
    return HapticCategories(
        means=np.concatenate(means),
        covs=np.concatenate(covs),
        counts=np.concatenate(counts),
        actions=np.array(actions, dtype=str),
    )
