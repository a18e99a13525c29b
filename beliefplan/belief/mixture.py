"""The mixture belief over an object's properties and its two update rules.

A belief is a Gaussian mixture over a property space of any dimension d >= 1 (the paper's
six properties by default; d is taken from the component means),
``b(y) = sum_k w_k N(y; mu_k, Sigma_k)``, whose components start as the haptic categories
(:mod:`beliefplan.belief.categories`). An object that matches no single category (the paper's
unseen tofu) is represented as a combination of the categories it resembles.

Two update rules share one interface, chosen by :attr:`MixtureBelief.rule`:

``"bayes"``
    A Gaussian-sum filter: the property vector is a static state ``y``, the observation is
    ``obs.mean = y + v`` with ``v ~ N(0, obs.cov)`` (H = I, R = ``obs.cov``). Each component
    gets a Kalman measurement update (the steps of :func:`filterpy.kalman.update`, Joseph
    form, run on the stack of components at once: the same bits, five times faster) and its
    weight is multiplied by the predictive likelihood ``N(obs.mean; mu_k, Sigma_k + R)``.
    This is the exact posterior of a Gaussian-mixture prior under a linear-Gaussian
    measurement. The bookkeeping (weights, mixture moments) is done here, not with filterpy's
    ``MMAEFilterBank``, whose combined covariance is wrong in filterpy 2.0.

``"paper"``
    Gemici & Saxena's eq. 2: the components stay fixed at the categories and only the
    weights change, recomputed from all observations so far with exponential decay
    ``lambda`` (see :meth:`MixtureBelief.update` for the exact reading implemented).

Both rules work in log space (:func:`scipy.special.logsumexp`), so an observation far from
every category, whose likelihoods all underflow in linear space, still gives finite weights.
When the weights cannot be normalized at all (every log-likelihood is ``-inf``), the update
warns with a :class:`RuntimeWarning` and returns the prior belief; it never returns NaN.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.special import logsumexp

from beliefplan.belief._checks import (
    _as_generator,
    _check_observation,
    _readonly,
)
from beliefplan.belief.categories import HapticCategories
from beliefplan.belief.gaussians import (
    _LOG_2PI,
    _bayes_step,
    _check_components,
    _check_points,
    _component_loglik,
    _paper_step,
)
from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.properties import PropertySpace
from beliefplan.validation import check_scalar

__all__ = ["RULES", "MixtureBelief"]

#: The update rules of :class:`MixtureBelief`.
RULES: tuple[str, ...] = ("bayes", "paper")


@dataclass(frozen=True, eq=False)
class MixtureBelief:
    """An immutable Gaussian-mixture belief over the property space.

    Parameters
    ----------
    weights : array_like, shape (K,)
        Mixture weights, non-negative, summing to 1 (within 1e-6; renormalized exactly).
    means : array_like, shape (K, d)
        Component means; their length d >= 1 is the belief's dimension (:attr:`dim`).
    covs : array_like, shape (K, d, d)
        Component covariances, symmetric positive definite.
    rule : {"bayes", "paper"}
        Update rule of :meth:`update` (see the module docstring).
    decay : float
        The paper rule's decay ``lambda`` in (0, 1]; 0.9 in the paper. Unused by ``"bayes"``.
    prior_weights : array_like, shape (K,), optional
        Weights of the prior belief that :meth:`prior` returns and a degenerate update
        falls back to; default ``weights``.
    prior_means : array_like, shape (K, d), optional
        Means of the prior; default ``means``. The paper rule scores observations
        against these.
    prior_covs : array_like, shape (K, d, d), optional
        Covariances of the prior; default ``covs``.
    history_means : array_like, shape (m, d), optional
        Means of the observations integrated so far, oldest first; default none.
    history_covs : array_like, shape (m, d, d), optional
        Their covariances; default none.

    Raises
    ------
    InvalidInputError
        On mismatched shapes (the prior and the history must share the means' d), NaN/inf,
        negative or unnormalized weights, a covariance that is not symmetric positive
        definite.
    UnknownNameError
        On an unknown ``rule``.
    ParameterRangeError
        On ``decay`` outside (0, 1].

    Notes
    -----
    Every array is a private read-only copy; :meth:`update` returns a new belief and leaves
    this one unchanged. Cholesky factors of the components are computed once, at
    construction.
    """

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray
    rule: str = "bayes"
    decay: float = 0.9
    prior_weights: np.ndarray | None = None
    prior_means: np.ndarray | None = None
    prior_covs: np.ndarray | None = None
    history_means: np.ndarray | None = None
    history_covs: np.ndarray | None = None
    # derived caches, filled at construction
    _chol: np.ndarray = field(init=False, repr=False)
    _chol_inv: np.ndarray = field(init=False, repr=False)
    _logdet: np.ndarray = field(init=False, repr=False)

    # -- construction ---------------------------------------------------------------------

    def __post_init__(self):
        if self.rule not in RULES:
            raise UnknownNameError("update rule", self.rule, RULES)
        decay = check_scalar(self.decay, "decay", "real", low=0.0, high=1.0, low_open=True,
                             context="MixtureBelief")
        weights, means, covs = _check_components(self.weights, self.means, self.covs, "")
        k, d = means.shape
        if self.prior_weights is None and self.prior_means is None and self.prior_covs is None:
            pw, pm, pc = weights, means, covs  # shared, so the paper rule reuses the factors
        else:
            pw, pm, pc = _check_components(
                weights if self.prior_weights is None else self.prior_weights,
                means if self.prior_means is None else self.prior_means,
                covs if self.prior_covs is None else self.prior_covs,
                "prior_",
                dim=d,
            )
        if pw.shape[0] != k:
            raise InvalidInputError(
                f"the prior must have the belief's K = {k} components; got {pw.shape[0]}"
            )
        hm = np.zeros((0, d)) if self.history_means is None else self.history_means
        hm = np.array(hm, dtype=float)
        if hm.ndim != 2 or hm.shape[1] != d:
            raise InvalidInputError(
                f"history_means must have shape (m, {d}) like the means; got shape {hm.shape}"
            )
        m = hm.shape[0]
        if self.history_covs is None:
            if m:
                raise InvalidInputError("history_covs is required when history_means is given")
            hc = np.zeros((0, d, d))
        else:
            hc = np.array(self.history_covs, dtype=float)
        if hc.shape != (m, d, d):
            raise InvalidInputError(
                f"history_covs must have shape ({m}, {d}, {d}); got shape {hc.shape}"
            )
        if not (np.all(np.isfinite(hm)) and np.all(np.isfinite(hc))):
            raise InvalidInputError("history_means and history_covs must be finite")
        self._assign(
            weights=weights,
            means=means,
            covs=covs,
            rule=self.rule,
            decay=decay,
            prior_weights=pw,
            prior_means=pm,
            prior_covs=pc,
            history_means=hm,
            history_covs=hc,
        )

    def _assign(self, **fields) -> None:
        """Set the (already validated) fields read-only and compute the caches."""
        for name, value in fields.items():
            if isinstance(value, np.ndarray):
                value = _readonly(value)
            object.__setattr__(self, name, value)
        chol = np.linalg.cholesky(self.covs)  # (K, d, d) lower
        object.__setattr__(self, "_chol", _readonly(chol))
        object.__setattr__(self, "_chol_inv", _readonly(np.linalg.inv(chol)))
        logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        object.__setattr__(self, "_logdet", _readonly(logdet))

    def __setstate__(self, state: dict) -> None:
        # unpickled arrays come back writeable; keep the belief immutable across processes
        for name, value in state.items():
            if isinstance(value, np.ndarray):
                value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def _trusted(cls, **fields) -> MixtureBelief:
        """Build from arrays this module (or :mod:`~beliefplan.belief.gaussians`) produced
        (skips validation; may raise LinAlgError)."""
        obj = object.__new__(cls)
        obj._assign(**fields)
        return obj

    @classmethod
    def from_categories(
        cls,
        cats: HapticCategories,
        weights: str | np.ndarray = "uniform",
        rule: str = "bayes",
        decay: float = 0.9,
    ) -> MixtureBelief:
        """The initial belief over haptic categories, which is also its prior.

        Parameters
        ----------
        cats : HapticCategories
            The components.
        weights : {"uniform", "counts"} or array_like, shape (K,)
            Prior weights: see :meth:`HapticCategories.prior_weights`, or explicit weights.
        rule : {"bayes", "paper"}
            Update rule.
        decay : float
            The paper rule's ``lambda`` in (0, 1].

        Returns
        -------
        MixtureBelief
            With no observations yet.
        """
        if not isinstance(cats, HapticCategories):
            raise InvalidInputError(f"cats must be HapticCategories; got {type(cats).__name__}")
        w = cats.prior_weights(weights) if isinstance(weights, str) else weights
        return cls(weights=w, means=cats.means, covs=cats.covs, rule=rule, decay=decay)

    # -- properties -------------------------------------------------------------------------

    @property
    def n_components(self) -> int:
        """Number of components K."""
        return int(self.weights.shape[0])

    @property
    def dim(self) -> int:
        """Number of properties d the belief is over (from its means)."""
        return int(self.means.shape[1])

    @property
    def n_observations(self) -> int:
        """Number of observations integrated since the prior."""
        return int(self.history_means.shape[0])

    def prior(self) -> MixtureBelief:
        """The prior belief (same rule and decay, no observations).

        Returns
        -------
        MixtureBelief
        """
        return self._trusted(
            weights=self.prior_weights,
            means=self.prior_means,
            covs=self.prior_covs,
            rule=self.rule,
            decay=self.decay,
            prior_weights=self.prior_weights,
            prior_means=self.prior_means,
            prior_covs=self.prior_covs,
            history_means=np.zeros((0, self.dim)),
            history_covs=np.zeros((0, self.dim, self.dim)),
        )

    def __repr__(self) -> str:
        w = np.array2string(self.weights, precision=3, threshold=8)
        return (
            f"MixtureBelief(K={self.n_components}, rule={self.rule!r}, decay={self.decay}, "
            f"n_observations={self.n_observations}, weights={w})"
        )

    # -- densities ------------------------------------------------------------------------

    def component_log_likelihood(self, y) -> np.ndarray:
        """Log density of each component at each point.

        Parameters
        ----------
        y : array_like, shape (d,) or (n, d)
            Points in property space (finite; values outside the property ranges are
            allowed). A (d,) array is one point, also for d = 1.

        Returns
        -------
        numpy.ndarray, shape (n, K)
            ``log N(y_i; mu_k, Sigma_k)``; ``n = 1`` for a single point. May hold ``-inf``
            for points so far away that the squared Mahalanobis distance overflows.
        """
        y = _check_points(y, self.dim)
        return _component_loglik(y, self.means, self._chol_inv, self._logdet)

    def log_pdf(self, y) -> np.ndarray:
        """Log density of the mixture.

        Parameters
        ----------
        y : array_like, shape (d,) or (n, d)

        Returns
        -------
        numpy.ndarray, shape (n,)
        """
        ll = self.component_log_likelihood(y)
        with np.errstate(divide="ignore"):
            return logsumexp(ll + np.log(self.weights), axis=1)

    # -- moments, sampling, entropy ---------------------------------------------------------

    def mean(self) -> np.ndarray:
        """Mixture mean.

        Returns
        -------
        numpy.ndarray, shape (d,)
        """
        return self.weights @ self.means

    def cov(self) -> np.ndarray:
        """Mixture covariance: within-component plus between-component spread.

        Returns
        -------
        numpy.ndarray, shape (d, d)
        """
        mu = self.mean()
        d = self.means - mu
        within = np.einsum("k,kij->ij", self.weights, self.covs)
        between = np.einsum("k,ki,kj->ij", self.weights, d, d)
        out = within + between
        return 0.5 * (out + out.T)

    def sample(self, n: int, rng, clip: bool | PropertySpace = False) -> np.ndarray:
        """Draw property vectors from the belief.

        Parameters
        ----------
        n : int
            Number of samples (>= 0).
        rng : numpy.random.Generator or int
            Random source (an int is a seed for :func:`numpy.random.default_rng`).
        clip : bool or PropertySpace
            ``True``: clip the samples to [0, 1] per property (the default space's range);
            a :class:`~beliefplan.properties.PropertySpace` of the belief's dimension: clip
            to its bounds (the belief itself does not know its units).

        Returns
        -------
        numpy.ndarray, shape (n, d)

        Raises
        ------
        InvalidInputError
            For a bad ``n``, ``rng`` or ``clip`` (a space of another dimension).
        """
        n = check_scalar(n, "n", low=0)
        gen = _as_generator(rng)
        if isinstance(clip, PropertySpace) and clip.dim != self.dim:
            raise InvalidInputError(
                f"clip: the property space has d = {clip.dim} properties {clip.names} but the "
                f"belief is over d = {self.dim}"
            )
        idx = gen.choice(self.n_components, size=n, p=self.weights)
        eps = gen.standard_normal((n, self.dim))
        out = self.means[idx] + np.einsum("nij,nj->ni", self._chol[idx], eps)
        if isinstance(clip, PropertySpace):
            return np.clip(out, clip.low, clip.high)
        return np.clip(out, 0.0, 1.0) if clip else out

    def entropy(self, n_samples: int = 4096, rng=0, method: str = "mc") -> float:
        """Differential entropy of the mixture, in nats.

        The entropy of a Gaussian mixture has no closed form.

        Parameters
        ----------
        n_samples : int
            Monte-Carlo sample size (>= 1) for ``method="mc"``.
        rng : numpy.random.Generator or int
            Random source for ``method="mc"``; the default seed 0 makes repeated calls agree.
        method : {"mc", "upper"}
            ``"mc"``: the unbiased Monte-Carlo estimate ``-mean(log b(y_i))`` with
            ``y_i ~ b``; its standard error falls as ``1 / sqrt(n_samples)``.
            ``"upper"``: the deterministic upper bound
            ``H(w) + sum_k w_k H(N(mu_k, Sigma_k))`` (tight when the components are well
            separated).

        Returns
        -------
        float
        """
        if method == "upper":
            w = self.weights[self.weights > 0]
            h_w = float(-(w * np.log(w)).sum())
            h_k = 0.5 * (self.dim * (1.0 + _LOG_2PI) + self._logdet)
            return h_w + float(self.weights @ h_k)
        if method != "mc":
            raise UnknownNameError("entropy method", method, ("mc", "upper"))
        n_samples = check_scalar(n_samples, "n_samples", low=1)
        y = self.sample(n_samples, rng)
        ll = _component_loglik(y, self.means, self._chol_inv, self._logdet)
        with np.errstate(divide="ignore"):
            logp = logsumexp(ll + np.log(self.weights), axis=1)
        return float(-logp.mean())

    # -- update -----------------------------------------------------------------------------

    def update(self, obs) -> MixtureBelief:
        """Integrate one observation; return the new belief (this one is unchanged).

        Parameters
        ----------
        obs : Observation or object with ``.mean`` (d,) and ``.cov`` (d, d)
            A property estimate and its error covariance (symmetric positive definite), of
            the belief's dimension d.

        Returns
        -------
        MixtureBelief
            The posterior; or, with a :class:`RuntimeWarning`, :meth:`prior` when the
            weights cannot be normalized (every component's likelihood is zero even in log
            space, e.g. for an observation at 1e200).

        Raises
        ------
        InvalidInputError
            On a malformed observation (wrong shape, NaN/inf, cov not SPD); for an
            observation of another dimension than the belief's, naming both.

        Notes
        -----
        ``rule="bayes"``: for each component k, with ``R = obs.cov``,
        ``S_k = Sigma_k + R``, ``log w_k+ = log w_k + log N(obs.mean; mu_k, S_k) - c``
        (c normalizes), ``mu_k+, Sigma_k+`` = Kalman measurement update with H = I.

        ``rule="paper"`` (Gemici & Saxena, eq. 2). The printed equation reads
        ``w_z+ = (lambda w_z)^(m/(m+1)) * sqrt|Sigma_z| / lambda^m * exp(sqrt(d_z^2))``
        with ``d_z^2 = (y+ - mu_z) Sigma_z^-1 (y+ - mu_z)^T``. As printed, a category would
        gain weight the *farther* the observation lies from it and the larger its covariance
        is: the Gaussian's minus sign (and the 1/2 and the reciprocal determinant) have been
        lost; the lambda-only factors are the same for every z and vanish in the
        normalization. We implement the evident intent, a likelihood weighting of the fixed
        categories in which older observations count exponentially less:

        ``w_z  ∝  pi_z * prod_{i=0..m} N(y_{t-i}; mu_z, Sigma_z) ^ (lambda^i)``

        i.e. ``log w_z = log pi_z + sum_i lambda^i log N(y_{t-i}; mu_z, Sigma_z) - c``, where
        ``y_t`` is the newest observation mean, ``m`` the number of earlier ones, ``pi``
        the prior weights (not decayed) and ``mu_z, Sigma_z`` the prior components, which
        never change. It is recomputed from the stored history at every update, so the
        result does not depend on rounding accumulated over updates. As in the paper, the
        observation covariance does not enter this rule (it is stored in the history only).
        With ``lambda = 1`` it is Bayes' rule for a mixture with fixed components.
        """
        y, r = _check_observation(obs, self.dim)
        hist_m = np.concatenate([self.history_means, y[None]])
        hist_c = np.concatenate([self.history_covs, r[None]])
        if self.rule == "bayes":
            result = _bayes_step(self.weights, self.means, self.covs, y, r)
        else:
            result = _paper_step(hist_m, self.decay, self.prior_weights, self.prior_means,
                                 self.prior_covs, *self._prior_factors())
        if result is None:
            warnings.warn(
                f"the {self.rule!r} belief degenerated: no component has a finite likelihood "
                f"for the observation at {np.array2string(y, precision=3)}; "
                "returning the prior belief",
                RuntimeWarning,
                stacklevel=2,
            )
            return self.prior()
        weights, means, covs = result
        try:
            return self._trusted(
                weights=weights,
                means=means,
                covs=covs,
                rule=self.rule,
                decay=self.decay,
                prior_weights=self.prior_weights,
                prior_means=self.prior_means,
                prior_covs=self.prior_covs,
                history_means=hist_m,
                history_covs=hist_c,
            )
        except np.linalg.LinAlgError:
            warnings.warn(
                f"the {self.rule!r} belief degenerated: a posterior covariance lost positive "
                "definiteness; returning the prior belief",
                RuntimeWarning,
                stacklevel=2,
            )
            return self.prior()

    def _prior_factors(self) -> tuple[np.ndarray, np.ndarray]:
        """Inverse Cholesky factors (K, d, d) and log-determinants (K,) of the prior."""
        if self.prior_covs is self.covs:
            return self._chol_inv, self._logdet
        chol = np.linalg.cholesky(self.prior_covs)
        logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        return np.linalg.inv(chol), logdet
