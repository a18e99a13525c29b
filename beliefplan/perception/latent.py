"""Latent perceivers: the Sequential Group VAE and the Latent Filter as :class:`Perceiver`s.

Both learn a latent code from the haptic signals themselves (no labels), accumulating an
object's probes one by one; a small regression head maps the accumulated content to the six
properties. Each backend here supplies its network to what they share:
:mod:`beliefplan.perception.latent_base` (fitting, observing probe by probe, the observation
covariance) and :mod:`beliefplan.perception.latent_checkpoint` (checkpoints), whose public
names are importable from here too.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import torch

from beliefplan.errors import InvalidInputError
from beliefplan.perception.group_vae import SequentialGroupVAE
from beliefplan.perception.kalman import accumulate, kalman_update
from beliefplan.perception.latent_base import (  # noqa: F401 (public names kept here)
    COV_JITTER,
    MIN_LENGTH,
    LatentPerceiver,
    LatentState,
)
from beliefplan.perception.latent_checkpoint import (  # noqa: F401 (public names kept here)
    _BACKENDS,
    CHECKPOINT_FORMAT,
)
from beliefplan.perception.latent_filter import Y_EVIDENCE, LatentFilter
from beliefplan.validation import check_scalar


class GroupVAEPerceiver(LatentPerceiver):
    """The Sequential Group VAE with a property head on its content.

    Parameters
    ----------
    content_dim, style_dim : int
        Latent sizes (the supplement: 10 and 10; ``style_dim=0``: the standard sequential
        VAE with one latent space).
    beta_c, beta_s, beta_nll : float
        The supplement's 0.0033, 0.0165 and 0.5.
    accumulate : {"context", "kalman"}
        How probes accumulate: the learned context update, or a Kalman filter over a static
        latent state fed with each probe's context-free encoding (filterpy).
    length, epochs, batch_size, lr, max_len, n_samples, cv, seed, progress, uncertainty, device
        See :class:`LatentPerceiver`.
    """

    backend = "group-vae"

    def __init__(self, content_dim=10, style_dim=10, beta_c=0.0033, beta_s=0.0165,
                 beta_nll=0.5, accumulate="context", length=256, epochs=20, batch_size=32,
                 lr=1e-3, max_len=4, n_samples=64, cv=5, seed=0, progress=False,
                 uncertainty="residual", device="auto", properties=None):
        super().__init__(length, epochs, batch_size, lr, max_len, n_samples, cv, seed,
                         progress, uncertainty, device, properties)
        self.content_dim, self.style_dim = content_dim, style_dim
        self.beta_c, self.beta_s, self.beta_nll = beta_c, beta_s, beta_nll
        self.accumulate = accumulate

    def _check_params(self):
        super()._check_params()
        ctx = type(self).__name__
        check_scalar(self.content_dim, "content_dim", low=1, context=ctx)
        check_scalar(self.style_dim, "style_dim", low=0, context=ctx)
        for name in ("beta_c", "beta_s"):
            check_scalar(getattr(self, name), name, "real", low=0.0, high=1e3, context=ctx)
        check_scalar(self.beta_nll, "beta_nll", "real", low=0.0, high=1.0, context=ctx)
        if self.accumulate not in ("context", "kalman"):
            raise InvalidInputError(f"accumulate must be 'context' or 'kalman'; got "
                                    f"{self.accumulate!r}")

    def _make_model(self, n_channels, length, action_dim, n_labels):
        return SequentialGroupVAE(n_channels, length, action_dim, self.content_dim,
                                  self.style_dim, beta_c=self.beta_c, beta_s=self.beta_s,
                                  beta_nll=self.beta_nll)

    def _encode(self, x, a, mask):
        if self.accumulate == "context":
            c_mu, c_lv, s_mu, s_lv = self.model_.infer(x, mask)
            return c_mu, c_lv.exp(), s_mu, s_lv.exp()
        b, n = x.shape[:2]
        one = torch.ones(b * n, 1, dtype=torch.bool)
        c_mu, c_lv, s_mu, s_lv = self.model_.infer(x.reshape(b * n, 1, *x.shape[2:]), one)
        shape = (b, n, -1)
        m, v = accumulate(c_mu.reshape(shape).numpy().astype(float),
                          c_lv.exp().reshape(shape).numpy().astype(float), mask.numpy())
        return m, v, s_mu.reshape(shape), s_lv.exp().reshape(shape)

    def _initial(self):
        d = self.content_dim
        if self.accumulate == "kalman":
            return (np.zeros(d), np.eye(d))
        return (np.zeros(d), np.zeros(d))  # mean and log-variance of N(0, I)

    def _step(self, arrays, x, a):
        feats = self.model_.conv(x)
        if self.accumulate == "kalman":
            zero = torch.zeros(1, self.content_dim)
            (m, lv), _ = self.model_.step(feats, zero, zero)
            mean, cov = kalman_update(arrays[0], arrays[1], m[0].double().numpy(),
                                      lv[0].exp().double().numpy())
            return (mean, cov), mean, np.diag(cov).copy()
        prev_m = torch.as_tensor(arrays[0], dtype=torch.float32)[None]
        prev_lv = torch.as_tensor(arrays[1], dtype=torch.float32)[None]
        (m, lv), _ = self.model_.step(feats, prev_m, prev_lv)
        m, lv = m[0].double().numpy(), lv[0].double().numpy()
        return (m, lv), m, np.exp(lv)


class LatentFilterPerceiver(LatentPerceiver):
    """The Latent Filter with a property head on its indirectly observable y.

    Parameters
    ----------
    y_dim, z_dim : int
        Sizes of the indirectly and directly observable latents; y has the paper's 16 (with
        10, the content MSE after one to four probes was .0435 to .0108 against .0390 to
        .0091, the category accuracy 96.8 % against 94.5 %).
    hierarchical_prior : bool
        Learn p(y | a, label) from ``fit``'s labels (training only).
    beta_start, beta_end, beta_nll : float
        The annealed KL weight and the likelihood's beta. The paper anneals from 5e-3 to
        1e-1 on observations of 1,800 values; a probe here has 26,112 (256 x 102), so the
        same beta would weigh the KL some 15 times less against the likelihood. The
        defaults, 0.05 to 1 (the plain ELBO at the end), keep the paper's ratio of start to
        end; on the default data set (with a label prior of free variance) they gave a lower
        content MSE after four probes than the paper's values (0.017 against 0.031) and a
        higher category accuracy (86 % against 82 %).
    transition_z : bool
        Whether the transition sees the previous z (see
        :class:`~beliefplan.perception.latent_filter.LatentFilter`).
    y_evidence : {"current", "prefix"}
        What y explains in the ELBO: the newest probe (the paper's Eq. 11), or every probe
        so far (see :class:`~beliefplan.perception.latent_filter.LatentFilter`). On the
        default data set (report, ``y_dim=10``, four test probes) "prefix" gave a content
        MSE of .0108 against .0159, a content std falling from .89 to .80 against a flat
        .99, and a category accuracy of 96.8 % against 88.7 %.
    length, epochs, batch_size, lr, max_len, n_samples, cv, seed, progress, uncertainty, device
        See :class:`LatentPerceiver`.
    """

    backend = "latent-filter"
    added_params: ClassVar[dict] = {"y_evidence": "current", "uncertainty": "residual",
                                    "properties": None}

    def __init__(self, y_dim=16, z_dim=10, hierarchical_prior=True, beta_start=0.05,
                 beta_end=1.0, beta_nll=0.5, transition_z=True, y_evidence="prefix",
                 length=256, epochs=20, batch_size=32, lr=1e-3, max_len=4, n_samples=64,
                 cv=5, seed=0, progress=False, uncertainty="residual", device="auto",
                 properties=None):
        super().__init__(length, epochs, batch_size, lr, max_len, n_samples, cv, seed,
                         progress, uncertainty, device, properties)
        self.y_dim, self.z_dim = y_dim, z_dim
        self.hierarchical_prior = hierarchical_prior
        self.beta_start, self.beta_end, self.beta_nll = beta_start, beta_end, beta_nll
        self.transition_z, self.y_evidence = transition_z, y_evidence

    def _check_params(self):
        super()._check_params()
        ctx = type(self).__name__
        check_scalar(self.y_dim, "y_dim", low=1, context=ctx)
        check_scalar(self.z_dim, "z_dim", low=1, context=ctx)
        for name in ("beta_start", "beta_end"):
            check_scalar(getattr(self, name), name, "real", low=0.0, high=1e3, context=ctx)
        check_scalar(self.beta_nll, "beta_nll", "real", low=0.0, high=1.0, context=ctx)
        if not isinstance(self.hierarchical_prior, bool | np.bool_):
            raise InvalidInputError(f"hierarchical_prior must be True or False; got "
                                    f"{self.hierarchical_prior!r}")
        if self.y_evidence not in Y_EVIDENCE:
            raise InvalidInputError(f"y_evidence must be one of {', '.join(Y_EVIDENCE)}; got "
                                    f"{self.y_evidence!r}")

    def _uses_labels(self):
        return bool(self.hierarchical_prior)

    def _make_model(self, n_channels, length, action_dim, n_labels):
        return LatentFilter(n_channels, length, action_dim, self.y_dim, self.z_dim,
                            n_labels=n_labels if self.hierarchical_prior else 0,
                            beta_start=self.beta_start, beta_end=self.beta_end,
                            beta_nll=self.beta_nll, transition_z=bool(self.transition_z),
                            y_evidence=self.y_evidence)

    def _encode(self, x, a, mask):
        y_mu, y_lv, z_mu, z_lv = self.model_.infer(x, a, mask)
        return y_mu, y_lv.exp(), z_mu, z_lv.exp()

    def _initial(self):
        h, c, z, a = self.model_.initial_state(1)
        return tuple(v.numpy() for v in (h, c, z, a))

    def _step(self, arrays, x, a):
        state = tuple(torch.as_tensor(v) for v in arrays)
        meas = self.model_.measurement(x)
        *_, new = self.model_.filter_step(state, meas, a, stochastic=False)
        y_mu, y_lv = self.model_.content(new)
        return (tuple(v.numpy().copy() for v in new), y_mu[0].double().numpy(),
                y_lv[0].exp().double().numpy())


# what a checkpoint's backend names (LatentPerceiver.load, load_perceiver)
_BACKENDS.update({c.backend: c for c in (GroupVAEPerceiver, LatentFilterPerceiver)})


def load_perceiver(path) -> LatentPerceiver:
    """A fitted latent perceiver of whichever backend the checkpoint holds."""
    return LatentPerceiver.load(path)
