"""The perception contract: a :class:`Perceiver` turns a recording into an :class:`Observation`."""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.base import BaseEstimator

from beliefplan.errors import InvalidInputError, NotFittedError
from beliefplan.properties import N_PROPERTIES, as_property_array, as_space
from beliefplan.recording import HapticRecording


def _frozen(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Observation:
    """What one perception call returns.

    Parameters
    ----------
    action : str
        The information-gathering action whose recording was perceived.
    mean : numpy.ndarray, shape (d,)
        Estimate in property space (finite); its length d >= 1 is the space's dimension
        (6 for the default space).
    cov : numpy.ndarray, shape (d, d)
        Its error covariance, symmetric positive definite.
    latent : numpy.ndarray, optional
        The raw latent code of models that have one (any shape, finite).
    state : object, optional
        The filter state of a sequential perceiver (one whose ``sequential`` is true):
        pass this observation as ``context`` to its next ``observe`` on the same object.
        Opaque; not validated.
    meta : mapping, optional
        What the perceiver reports beside the estimate (e.g. how far the recording lies
        from the training data); stored as a dict copy, empty by default. Beliefs ignore it.

    Raises
    ------
    InvalidInputError
        On a wrong shape, a NaN/inf, an asymmetric or not positive definite ``cov``, or a
        ``meta`` that is not a mapping.
    """

    action: str
    mean: np.ndarray
    cov: np.ndarray
    latent: np.ndarray | None = None
    state: object = None
    meta: Mapping | None = None

    def __post_init__(self):
        if not isinstance(self.action, str) or not self.action:
            raise InvalidInputError(f"action must be a non-empty string; got {self.action!r}")
        mean = np.array(self.mean, dtype=float)
        # the dimension comes from the estimate: any property space, d >= 1
        if mean.ndim != 1 or mean.shape[0] < 1:
            raise InvalidInputError(
                f"mean must have shape (d,) with d >= 1 (({N_PROPERTIES},) for the default "
                f"space); got shape {mean.shape}"
            )
        d = mean.shape[0]
        if not np.all(np.isfinite(mean)):
            raise InvalidInputError("mean contains NaN or inf")
        cov = np.array(self.cov, dtype=float)
        if cov.shape != (d, d):
            raise InvalidInputError(
                f"cov must have shape ({d}, {d}) to match mean ({d},); got shape {cov.shape}"
            )
        if not np.all(np.isfinite(cov)):
            raise InvalidInputError("cov contains NaN or inf")
        tol = 1e-8 * max(1.0, float(np.max(np.abs(cov))))
        if not np.allclose(cov, cov.T, rtol=0.0, atol=tol):
            raise InvalidInputError("cov must be symmetric")
        cov = 0.5 * (cov + cov.T)  # drop rounding-level asymmetry
        try:
            np.linalg.cholesky(cov)
        except np.linalg.LinAlgError:
            raise InvalidInputError(
                f"cov must be positive definite; its smallest eigenvalue is "
                f"{np.linalg.eigvalsh(cov)[0]:.3g}"
            ) from None
        latent = None
        if self.latent is not None:
            latent = np.array(self.latent, dtype=float)
            if not np.all(np.isfinite(latent)):
                raise InvalidInputError("latent contains NaN or inf")
            latent = _frozen(latent)
        meta = {} if self.meta is None else self.meta
        if not isinstance(meta, Mapping):
            raise InvalidInputError(f"meta must be a mapping; got {type(meta).__name__}")
        object.__setattr__(self, "mean", _frozen(mean))
        object.__setattr__(self, "cov", _frozen(cov))
        object.__setattr__(self, "latent", latent)
        object.__setattr__(self, "meta", dict(meta))  # a plain dict pickles and deep-copies


def check_is_fitted(obj: object, attrs: Iterable[str] | None = None) -> None:
    """Raise :class:`~beliefplan.errors.NotFittedError` unless ``obj`` has been fitted.

    Parameters
    ----------
    obj : object
        The model.
    attrs : iterable of str, optional
        Learned attributes that must exist; default: any attribute ending in ``_``.
    """
    if attrs is None:
        fitted = any(k.endswith("_") and not k.startswith("__") for k in vars(obj))
    else:
        fitted = all(hasattr(obj, a) for a in attrs)
    if not fitted:
        raise NotFittedError(
            f"this {type(obj).__name__} instance is not fitted yet; "
            f"call fit(recordings, y) before using it"
        )


def check_fit_inputs(recordings, y, groups, properties=None):
    """Validate the arguments of :meth:`Perceiver.fit`.

    Parameters
    ----------
    recordings, y, groups
        As :meth:`Perceiver.fit` takes them.
    properties : PropertySpace, optional
        The space ``y`` lives in; default the paper's six on [0, 1].

    Returns
    -------
    recordings : list of HapticRecording, length n
    y : numpy.ndarray, shape (n, d)
    groups : numpy.ndarray, shape (n,)
        ``arange(n)`` when ``groups`` is None (each recording its own group).
    """
    recs = list(recordings)
    if not recs:
        raise InvalidInputError("recordings is empty; need at least one HapticRecording")
    for i, r in enumerate(recs):
        if not isinstance(r, HapticRecording):
            raise InvalidInputError(
                f"recordings[{i}] is a {type(r).__name__}, not a HapticRecording"
            )
    space = as_space(properties)
    y = as_property_array(y) if space.is_default else space.check(y)
    if y.ndim != 2 or y.shape[0] != len(recs):
        one = f" or ({len(recs)},)" if space.dim == 1 else ""
        raise InvalidInputError(
            f"y must have shape ({len(recs)}, {space.dim}){one}, one row per recording; "
            f"got shape {y.shape}"
        )
    if groups is None:
        groups = np.arange(len(recs))
    else:
        groups = np.asarray(groups)
        if groups.shape != (len(recs),):
            raise InvalidInputError(
                f"groups must have shape ({len(recs)},), one object id per recording; "
                f"got shape {groups.shape}"
            )
    return recs, y, groups


#: What every fitted perceiver holds, whatever its backend: the runner, the belief and the
#: planners read ``actions_`` (the info actions it observes), ``oof_`` (per action, the
#: out-of-fold property estimates the haptic categories are discovered from) and ``cov_``
#: (per action, the error covariance: the lookahead's observation model).
FITTED_ATTRIBUTES = ("actions_", "oof_", "cov_")


def check_fitted_contract(fitted, perceiver, what: str) -> None:
    """Refuse a fit that breaks the contract of :class:`Perceiver`.

    Parameters
    ----------
    fitted : object
        What ``perceiver.fit`` returned.
    perceiver : Perceiver
    what : str
        How the message names the backend.

    Raises
    ------
    InvalidInputError
        When ``fit`` did not return ``self`` or the perceiver lacks one of
        :data:`FITTED_ATTRIBUTES` (naming the missing ones).
    """
    missing = [a for a in FITTED_ATTRIBUTES if not hasattr(fitted, a)]
    if fitted is not perceiver or missing:
        why = (f"it lacks {', '.join(missing)}" if fitted is perceiver
               else f"fit returned a {type(fitted).__name__}, not self")
        raise InvalidInputError(
            f"{what}: a fitted perceiver needs actions_ (the info actions it observes), "
            "oof_ (per action, out-of-fold property estimates: the haptic categories) and "
            f"cov_ (per action, its error covariance), and fit returns self; {why}")


class Perceiver(BaseEstimator, ABC):
    """Abstract perception model: a scikit-learn estimator.

    ``__init__`` only stores parameters, so ``get_params(deep)``, ``set_params`` and
    :func:`sklearn.base.clone` work (a user can grid-search a perceiver); :meth:`fit`
    learns attributes whose names end in ``_`` and returns ``self``; :meth:`observe`
    before :meth:`fit` raises :class:`~beliefplan.errors.NotFittedError`.

    After :meth:`fit` it holds :data:`FITTED_ATTRIBUTES` (checked for every backend the
    runner fits: :func:`check_fitted_contract`).

    A perceiver whose ``sequential`` is true accumulates evidence itself:
    ``observe(recording, context=previous_observation)`` returns an estimate from all the
    object's probes so far, so a belief takes only its newest observation.
    """

    #: Whether observations accumulate the object's earlier probes (through ``context``).
    sequential = False

    @abstractmethod
    def fit(self, recordings: Sequence[HapticRecording], y, groups=None) -> Perceiver:
        """Learn from labelled recordings.

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n
        y : array_like, shape (n, 6)
            Property labels in [0, 1].
        groups : array_like, shape (n,), optional
            Object-instance id of each recording, so that validation never splits one
            object across training and held-out data.

        Returns
        -------
        self
        """

    @abstractmethod
    def observe(self, recording: HapticRecording) -> Observation:
        """Perceive one recording.

        Parameters
        ----------
        recording : HapticRecording

        Returns
        -------
        Observation
        """


def integrate(perceiver: Perceiver, recording: HapticRecording, belief, prior,
              last: Observation | None = None):
    """Perceive one probe and fold it into a belief.

    A plain perceiver's observation is one more piece of evidence: ``belief.update(obs)``. A
    sequential one's already holds the object's earlier probes (``last`` is its previous
    observation of this object), so it updates the ``prior`` once: stacking it on the
    belief would count the earlier probes again.

    Parameters
    ----------
    perceiver : Perceiver
    recording : HapticRecording
    belief, prior : MixtureBelief
        The current belief and the one before any probe of this object.
    last : Observation, optional
        The perceiver's previous observation of this object.

    Returns
    -------
    obs : Observation
    belief : MixtureBelief
    """
    if getattr(perceiver, "sequential", False):
        obs = perceiver.observe(recording, context=last)
    else:
        obs = perceiver.observe(recording)
    return obs, fold(perceiver, obs, belief, prior)


def fold(perceiver: Perceiver, obs: Observation, belief, prior):
    """Fold an observation of ``perceiver`` into a belief (the second half of
    :func:`integrate`, for an observation already made, e.g. a banked probe's): a plain
    perceiver's updates ``belief``; a sequential one's, which holds the object's earlier
    probes, updates ``prior``.

    Returns
    -------
    MixtureBelief
    """
    return (prior if getattr(perceiver, "sequential", False) else belief).update(obs)
