"""What the latent perceivers share: fitting a backend's network and the property head on
its accumulated content, observing probe by probe, and the observation covariance.

An observation's covariance is the head's out-of-fold residual covariance R_k after as many
probes, widened where the head's spread over draws from the latent posterior exceeds its
training average at that step::

    cov(x) = R_k * (1 + max(0, tr S(x) - mean tr S_k) / tr R_k)

The plain sum S(x) + R_k counted the latent uncertainty twice (the residuals already hold
it); for the Latent Filter, whose y keeps about the prior's spread, it made the covariance's
trace 1.2 against squared errors of 0.08 to 0.2, so a belief fed with it never settled.
That is ``uncertainty="residual"`` (default). ``uncertainty="calibrated"`` reports
``(c0_k + c1_k delta**2) I`` instead, ``delta`` the estimate's distance to the nearest
training label and ``c0_k, c1_k`` fitted on the head's out-of-fold residuals after k probes so
that the 50 % and 90 % ellipsoids hold as many labels
(:mod:`beliefplan.perception.uncertainty`). On the Latent Filter's test sequences (seed 0)
the residual covariance held 66-80 % of the labels inside its 50 % ellipsoid and 89-92 %
inside its 90 % one; the calibrated one 53-57 % and 79-93 %: closer at 50 %, overconfident
after one or two probes, so it is not the default. Fitted models save to and load from
checkpoints (state dicts, configuration, package version;
:mod:`beliefplan.perception.latent_checkpoint`).
"""

from __future__ import annotations

import hashlib
from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
import torch

from beliefplan.errors import CheckpointError, InvalidInputError
from beliefplan.perception.base import (
    Observation,
    Perceiver,
    check_fit_inputs,
    check_is_fitted,
)
from beliefplan.perception.feature_spread import action_spreads, flag, signal_summary
from beliefplan.perception.heads import PropertyHead, out_of_fold
from beliefplan.perception.latent_checkpoint import LatentCheckpoints
from beliefplan.perception.nets import conv_lengths, flush_denormals, seeded
from beliefplan.perception.sequences import evaluation_sequences
from beliefplan.perception.signals import SignalShaper
from beliefplan.perception.training import resolve_device, train_sequences
from beliefplan.perception.uncertainty import (
    UNCERTAINTIES,
    category_labels,
    fit_distance_scale,
    nearest_distance,
)
from beliefplan.properties import PropertySpace, as_space
from beliefplan.recording import HapticRecording
from beliefplan.validation import check_scalar

#: Added to each residual covariance's diagonal (a standard deviation of 0.01).
COV_JITTER = 1e-4

#: The shortest signal the supplement's four convolutions accept.
MIN_LENGTH = next(t for t in range(1, 1000) if conv_lengths(t)[-1] >= 1)

#: Fewest rows for a residual covariance of its own (6 x 6 needs a few dozen).
_MIN_ROWS = 30

#: Sequences encoded at once (bounds the memory of inference over a whole data set).
_CHUNK = 128


@dataclass(frozen=True, eq=False)
class LatentState:
    """Where a sequential perceiver stands on one object after some probes.

    Attributes
    ----------
    backend : str
    steps : int
        Probes folded in.
    arrays : tuple of numpy.ndarray
        The backend's filter state.
    token : str
        Identifies the fitted model and its settings (a context from another model is
        refused).
    """

    backend: str
    steps: int
    arrays: tuple
    token: str = ""


class LatentPerceiver(LatentCheckpoints, Perceiver):
    """Shared fit, observe and checkpoint logic; subclasses supply the network.

    Parameters
    ----------
    length : int
        Samples per probe after resampling.
    epochs, batch_size : int
    lr : float
        Adam's learning rate.
    max_len : int
        Longest training sequence (probes of one object).
    n_samples : int
        Latent draws for the covariance of an observation.
    cv : int
        Grouped folds for the head's out-of-fold residuals.
    seed : int
    progress : bool
        A progress bar while training.
    uncertainty : {"calibrated", "residual"}
        The observation covariance (see the module notes).
    device : str
        Where to train: ``"auto"`` (CUDA when torch sees a GPU, else the CPU), ``"cpu"``,
        ``"cuda"`` or ``"cuda:N"``. The fitted model is moved to the CPU, where it observes
        (one probe at a time). The same seed gives bit-identical models on the CPU only.
    properties : PropertySpace, optional
        What ``y`` holds; default the paper's six on [0, 1]. The head learns the labels
        normalized to [0, 1]; observations, ``cov_`` and ``oof_`` are in the space's units
        (``prototypes_`` and the calibration stay normalized). ``cv_rmse_`` (units) and
        ``cv_nrmse_per_property_`` (normalized) hold the head's out-of-fold error per
        action and property.
    """

    sequential = True
    backend = ""
    #: Parameters added since the checkpoint format, with the value a checkpoint that
    #: lacks them was trained with.
    added_params: ClassVar[dict] = {"uncertainty": "residual", "properties": None}

    def __init__(self, length=256, epochs=20, batch_size=32, lr=1e-3, max_len=4,
                 n_samples=64, cv=5, seed=0, progress=False, uncertainty="residual",
                 device="auto", properties=None):
        self.length, self.epochs, self.batch_size, self.lr = length, epochs, batch_size, lr
        self.max_len, self.n_samples, self.cv, self.seed = max_len, n_samples, cv, seed
        self.progress = progress
        self.uncertainty = uncertainty
        self.device = device
        self.properties = properties

    # ------------------------------------------------------------------ per backend
    @abstractmethod
    def _make_model(self, n_channels: int, length: int, action_dim: int,
                    n_labels: int) -> torch.nn.Module:
        """The untrained network."""

    @abstractmethod
    def _encode(self, x: torch.Tensor, a: torch.Tensor, mask: torch.Tensor) -> tuple:
        """Content and style (mean, variance) after each probe, each ``B x L x d``."""

    @abstractmethod
    def _initial(self) -> tuple:
        """The filter state before any probe (numpy arrays)."""

    @abstractmethod
    def _step(self, arrays: tuple, x: torch.Tensor, a: torch.Tensor) -> tuple:
        """One probe: ``(new arrays, content mean (d,), content variance (d,))``."""

    def _uses_labels(self) -> bool:
        return False

    def _token(self) -> str:
        """A fingerprint of this fitted model: its settings and its training losses."""
        if not hasattr(self, "_token_cache"):
            # where it trained is not part of what the model is
            params = {k: v for k, v in self.get_params().items() if k != "device"}
            blob = repr((sorted(params.items()), list(self.loss_history_)))
            self._token_cache = hashlib.sha256(blob.encode()).hexdigest()[:16]
        return self._token_cache

    # ------------------------------------------------------------------ fitting
    def _check_params(self):
        ctx = type(self).__name__
        check_scalar(self.length, "length", low=MIN_LENGTH, context=ctx)
        for name in ("epochs", "batch_size", "n_samples"):
            check_scalar(getattr(self, name), name, low=2 if name == "batch_size" else 1,
                         context=ctx)
        check_scalar(self.max_len, "max_len", low=1, context=ctx)
        check_scalar(self.cv, "cv", low=2, context=ctx)
        check_scalar(self.lr, "lr", "real", low=1e-8, high=1.0, context=ctx)
        if self.uncertainty not in UNCERTAINTIES:
            raise InvalidInputError(f"uncertainty must be one of {', '.join(UNCERTAINTIES)}; "
                                    f"got {self.uncertainty!r}")
        resolve_device(self.device, available=False)
        as_space(self.properties)


    def fit(self, recordings: Sequence[HapticRecording], y, groups=None,
            labels=None) -> LatentPerceiver:
        """Learn the latent model from sequences of probes of the same objects, then the
        property head on the accumulated content.

        Parameters
        ----------
        recordings : sequence of HapticRecording, length n
            From any source; probes of one object share a ``groups`` id.
        y : array_like, shape (n, d), or (n,) for a one-property space
            Property labels within ``properties``' bounds (only the head uses them).
        groups : array_like, shape (n,), optional
            Object id of each recording; sequences are drawn within an object. Default:
            every recording its own object (no accumulation to learn).
        labels : array_like, shape (n,), optional
            Class labels for a learned prior (the Latent Filter's); default: the distinct
            rows of ``y`` (categories, when ``y`` holds category labels).

        Returns
        -------
        self
        """
        self._check_params()
        self.__dict__.pop("_token_cache", None)
        space = as_space(self.properties)
        recs, y_units, groups = check_fit_inputs(recordings, y, groups, space)
        y = space.normalize(y_units)  # exact for the default space
        if labels is None:
            _, labels = np.unique(np.round(y, 9), axis=0, return_inverse=True)
        else:
            labels = np.asarray(labels)
            if labels.shape != (len(recs),):
                raise InvalidInputError(f"labels must have shape ({len(recs)},); got shape "
                                        f"{labels.shape}")
            _, labels = np.unique(labels, return_inverse=True)
        labels = labels.reshape(-1).astype(np.int64)
        n_groups = len(np.unique(groups))
        if n_groups < self.cv:
            raise InvalidInputError(f"need at least cv={self.cv} objects (distinct groups); "
                                    f"got {n_groups}")
        self.shaper_ = SignalShaper(self.length).fit(recs)
        x = self.shaper_.signals(recs)
        a = self.shaper_.action_codes(recs)
        acts = np.array([r.action for r in recs])
        self.actions_ = self.shaper_.actions_
        self.dims_ = (x.shape[2], x.shape[1], a.shape[1], int(labels.max()) + 1)
        self.device_ = resolve_device(self.device)
        with seeded(self.seed):  # initial weights from the CPU generator, wherever it trains
            self.model_ = self._make_model(*self.dims_).to(self.device_)
        try:
            self.loss_history_ = train_sequences(
                self.model_, x, a, groups, acts, epochs=self.epochs,
                batch_size=self.batch_size, lr=self.lr, seed=self.seed, max_len=self.max_len,
                labels=labels if self._uses_labels() else None,
                present=self.shaper_.present(recs), progress=self.progress,
                desc=f"training {self.backend}", device=self.device_)
        finally:
            self.model_.to("cpu")
        self._fit_head(x, a, y, groups, acts)
        # how far a probe's signals may lie from the training ones before it is flagged
        self.feature_spread_ = action_spreads(signal_summary(x), y, groups, acts, self.cv)
        self.properties_ = space
        self.cv_rmse_ = {k: v * space.span for k, v in self.cv_nrmse_per_property_.items()}
        # the planners read these in the space's units
        self.cov_ = {k: space.denormalize_cov(v) for k, v in self.cov_.items()}
        self.oof_ = {k: space.denormalize(v) for k, v in self.oof_.items()}
        return self

    def _fit_head(self, x, a, y, groups, acts):
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 12]))
        n = len(x)
        # every probe alone, then each object's probes accumulated in random orders
        single = np.arange(n)[:, None]
        idx, mask = evaluation_sequences(groups, acts, rng, per_object=3, length=self.max_len)
        c1, v1, _, _ = self.encode(x[single], a[single], np.ones((n, 1), dtype=bool))
        cs, vs, _, _ = self.encode(x[idx], a[idx], mask)
        steps = np.broadcast_to(np.arange(1, self.max_len + 1), mask.shape)
        keep = mask & (steps >= 2)
        z = np.concatenate([c1[:, 0], cs[keep]])
        z_var = np.concatenate([v1[:, 0], vs[keep]])
        rows = np.concatenate([np.arange(n), idx[keep]])
        k = np.concatenate([np.ones(n, dtype=int), steps[keep]])
        target, grp = y[rows], groups[rows]
        self.head_ = PropertyHead(seed=self.seed).fit(z, target)
        oof = out_of_fold(z, target, grp, self.cv, seed=self.seed)
        resid = oof - target
        eye = COV_JITTER * np.eye(y.shape[1])
        self.eps_ = np.random.default_rng(np.random.SeedSequence([self.seed, 13])) \
            .standard_normal((self.n_samples, z.shape[-1]))
        spread = self._spread_trace(z, z_var)
        self.prototypes_ = category_labels(y, groups)
        delta = nearest_distance(np.clip(oof, 0.0, 1.0), self.prototypes_)
        covs, scales, calib = [], [], []
        for s in range(1, self.max_len + 1):
            r = resid[k == s]
            # a step that too few sequences reach (objects probed by fewer actions) keeps
            # the previous step's covariance rather than a near-zero one
            if len(r) >= _MIN_ROWS or not covs:
                covs.append(r.T @ r / max(len(r), 1) + eye)
                scales.append(float(spread[k == s].mean()) if len(r) else 0.0)
                # the lower level, as their published figures were measured (their fits
                # take minutes to hours); the upper one where short is the SVR's rule
                calib.append(fit_distance_scale(r, delta[k == s], when_short="lower")
                             if len(r) >= 2
                             else (float(np.trace(covs[-1])) / len(eye), 0.0))
            else:
                covs.append(covs[-1])
                scales.append(scales[-1])
                calib.append(calib[-1])
        self.resid_cov_ = np.stack(covs)
        self.spread_mean_ = np.array(scales)
        self.cov_scale_ = np.array(calib)
        self.cov_, self.oof_, self.oof_index_ = {}, {}, {}
        for act in self.actions_:
            sel = np.flatnonzero(acts == act)
            r = resid[sel]
            self.cov_[act] = r.T @ r / len(sel) + eye
            self.oof_[act] = oof[sel]
            self.oof_index_[act] = sel
        # per property, normalized: the head's out-of-fold error over every row of the action
        self.cv_nrmse_per_property_ = {k: np.sqrt(np.mean(resid[v] ** 2, axis=0))
                                       for k, v in self.oof_index_.items()}

    def _draws(self, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
        """The head at the latent draws ``mean + sqrt(var) * eps_``, clipped to [0, 1]:
        shape (..., n_samples, k) for latents of shape (..., d), k properties (normalized)."""
        lat = mean[..., None, :] + np.sqrt(var)[..., None, :] * self.eps_
        out = self.head_.predict(lat.reshape(-1, lat.shape[-1]))
        # properties live in [0, 1]: far-out latent draws must not extrapolate the head
        return np.clip(out, 0.0, 1.0).reshape(*lat.shape[:-1], -1)

    def _spread_trace(self, mean: np.ndarray, var: np.ndarray) -> np.ndarray:
        """Trace of the head's covariance over latent draws, shape (R,) for (R, d)."""
        if self.n_samples < 2:
            return np.zeros(len(mean))
        return self._draws(mean, var).var(axis=1, ddof=1).sum(axis=-1)

    def _covariance(self, spread_trace: float, steps: int, estimate: np.ndarray) -> np.ndarray:
        """The observation covariance after ``steps`` probes (see the module notes)."""
        k = min(steps, len(self.resid_cov_)) - 1
        if self.uncertainty == "calibrated":
            c0, c1 = self.cov_scale_[k]
            delta = nearest_distance(estimate[None], self.prototypes_)[0]
            return (c0 + c1 * delta**2) * np.eye(self.resid_cov_.shape[-1])
        r = self.resid_cov_[k]
        excess = max(0.0, float(spread_trace) - float(self.spread_mean_[k]))
        return r * (1.0 + excess / float(np.trace(r)))

    # ------------------------------------------------------------------ inference
    def encode(self, x: np.ndarray, a: np.ndarray, mask: np.ndarray) -> tuple:
        """Content and style posteriors after each probe of each sequence.

        Parameters
        ----------
        x : numpy.ndarray, shape (B, L, T, C)
            Shaped signals (``shaper_.signals``).
        a : numpy.ndarray, shape (B, L, action_dim)
        mask : numpy.ndarray of bool, shape (B, L)

        Returns
        -------
        content_mean, content_var : numpy.ndarray, shape (B, L, d_content)
            After probes 1..t.
        style_mean, style_var : numpy.ndarray, shape (B, L, d_style)
            Of probe t (the Latent Filter: the filtered z).
        """
        check_is_fitted(self, ["model_"])
        x = np.asarray(x, dtype=np.float32)
        a = np.asarray(a, dtype=np.float32)
        mask = np.asarray(mask, dtype=bool)
        n_ch, length, a_dim = self.dims_[:3]
        if x.ndim != 4 or x.shape[2:] != (length, n_ch) or a.shape != (*x.shape[:2], a_dim) \
                or mask.shape != x.shape[:2]:
            raise InvalidInputError(
                f"encode needs x (B, L, {length}, {n_ch}), a (B, L, {a_dim}) and mask (B, L); "
                f"got {x.shape}, {a.shape} and {mask.shape}")
        outs = []
        self.model_.eval()
        with torch.no_grad(), flush_denormals():
            for s in range(0, len(x), _CHUNK):
                res = self._encode(torch.as_tensor(x[s:s + _CHUNK]),
                                   torch.as_tensor(a[s:s + _CHUNK]),
                                   torch.as_tensor(mask[s:s + _CHUNK]))
                outs.append([np.asarray(v, dtype=float) for v in res])
        return tuple(np.concatenate([o[i] for o in outs]) for i in range(4))

    def observe(self, recording: HapticRecording, context: Observation | None = None
                ) -> Observation:
        """Perceive one probe, folding in the earlier probes of the same object.

        Parameters
        ----------
        recording : HapticRecording
        context : Observation, optional
            This perceiver's previous observation of the same object (none: the first).

        Returns
        -------
        Observation
            ``mean`` the head's estimate from the accumulated content (within the
            space's bounds),
            ``cov`` the residual covariance after as many probes, widened where the
            head's spread over latent draws exceeds its training average (see the
            module notes); ``latent`` the content mean and variance, shape (2, d);
            ``state`` the context for the next probe; ``meta`` as the nu-SVR's
            (``feature_distance``, ``feature_distance_limit``, ``out_of_distribution``),
            measured on the recording's :func:`~beliefplan.perception.feature_spread.
            signal_summary`.

        Raises
        ------
        NotFittedError
            Before :meth:`fit`.
        UnknownNameError
            For an action that was not fitted.
        InvalidInputError
            For a context that is not one of this backend's observations.

        Warns
        -----
        OutOfDistributionWarning
            When the recording's signals lie farther from the training signals than
            ``feature_spread_[action]["limit"]`` (a flat, dead or rescaled sensor).
        """
        check_is_fitted(self, ["head_"])
        if context is None:
            state = LatentState(self.backend, 0, self._initial(), self._token())
        else:
            state = getattr(context, "state", None)
            if not isinstance(state, LatentState) or state.backend != self.backend \
                    or state.token != self._token():
                raise InvalidInputError(
                    f"context must be an Observation returned by this {self.backend} "
                    f"perceiver (same fitted model and accumulation); got "
                    f"{type(context).__name__}"
                    + ("" if not isinstance(state, LatentState) else f" of {state.backend}"))
        signals = self.shaper_.signals([recording])
        # absent from checkpoints written before it, which flag nothing
        meta = flag(signal_summary(signals)[0],
                    getattr(self, "feature_spread_", {}).get(recording.action),
                    recording.action)
        x = torch.as_tensor(signals)
        a = torch.as_tensor(self.shaper_.action_codes([recording]))
        self.model_.eval()
        with torch.no_grad(), flush_denormals():
            arrays, mean, var = self._step(state.arrays, x, a)
        steps = state.steps + 1
        est = np.clip(self.head_.predict(mean), 0.0, 1.0)
        cov = self._covariance(self._spread_trace(mean[None], var[None])[0], steps, est)
        space = self._space()
        return Observation(recording.action, space.denormalize(est), space.denormalize_cov(cov),
                           latent=np.stack([mean, var]),
                           state=LatentState(self.backend, steps, arrays, state.token),
                           meta=meta)

    def observe_sequence(self, recordings: Sequence[HapticRecording]) -> list[Observation]:
        """Observations after each probe of one object's probes, in order."""
        out, ctx = [], None
        for r in recordings:
            ctx = self.observe(r, context=ctx)
            out.append(ctx)
        return out

    def predict_content(self, content_mean: np.ndarray) -> np.ndarray:
        """The head's property estimates, shape ``(..., k)`` in the space's units, for
        content ``(..., d)`` (not clipped)."""
        check_is_fitted(self, ["head_"])
        return self._space().denormalize(self.head_.predict(content_mean))

    def _space(self) -> PropertySpace:
        return getattr(self, "properties_", None) or as_space(self.properties)

    # ------------------------------------------------------------------ checkpoints
    # (what they hold and how they are read back: LatentCheckpoints)
    def save(self, path) -> None:
        """Write a checkpoint (``torch.save`` of state dicts, parameters and version)."""
        torch.save(self._checkpoint(), Path(path))

    @classmethod
    def load(cls, path) -> LatentPerceiver:
        """A fitted perceiver from :meth:`save`'s checkpoint.

        Raises
        ------
        CheckpointError
            When the file is not a beliefplan checkpoint, holds another backend, or its
            weights do not fit the model its parameters describe.
        """
        path = Path(path)
        try:
            ck = torch.load(path, weights_only=True, map_location="cpu")
        except FileNotFoundError:
            raise CheckpointError(f"checkpoint {path} does not exist") from None
        except Exception as exc:  # any unreadable file: one clear line
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise CheckpointError(f"checkpoint {path} cannot be read: {first}") from None
        return cls._from_checkpoint(ck, str(path))
