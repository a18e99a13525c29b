"""Torch building blocks shared by the latent models: the 1-D convolutional encoder and
decoder of the Sequential Group VAE's supplement (S2.2), Gaussian algebra and the
beta-NLL likelihood.

Every module takes leading batch dimensions ``...`` and signals laid out ``... x T x C``
(time by channel, as :class:`~beliefplan.recording.HapticRecording` holds them).
"""

from __future__ import annotations

import contextlib
import math

import torch
from torch import nn

#: Bounds of a predicted log-variance: keeps exp() finite and the NLL bounded below.
#: Soft (softplus) bounds: a hard clamp would stop the gradient of a variance pinned at the
#: bound, while its mean's error is magnified by the tiny variance.
LOGVAR_MIN, LOGVAR_MAX = -6.0, 6.0


def bound_logvar(raw: torch.Tensor) -> torch.Tensor:
    """``raw`` squashed smoothly into (LOGVAR_MIN, LOGVAR_MAX)."""
    low = LOGVAR_MIN + nn.functional.softplus(raw - LOGVAR_MIN)
    return LOGVAR_MAX - nn.functional.softplus(LOGVAR_MAX - low)

#: The supplement's convolutions for the robot data: filters, kernel sizes, strides.
CONV_FILTERS = (128, 64, 64, 32)
CONV_KERNELS = (6, 6, 5, 4)
CONV_STRIDES = (4, 4, 2, 2)


@contextlib.contextmanager
def seeded(seed: int):
    """Run a block with torch's CPU generator seeded, restoring the caller's state after.

    Module constructors draw their initial weights from torch's global generator; forking
    it keeps the package free of global random state while results stay seed-determined.
    """
    with torch.random.fork_rng(devices=[]):
        torch.default_generator.manual_seed(int(seed))  # the CPU generator only
        yield


@contextlib.contextmanager
def flush_denormals():
    """Run a block with subnormal floats flushed to zero on the CPU, then back to the default.

    Small KL-regularized weights and activations drift into the subnormal range during
    training; CPUs compute on those up to twenty times slower (an epoch of the Latent Filter
    measured 5 s flushed, 14-130 s not). Torch offers no getter, so the default (off) is
    restored.
    """
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


def conv_lengths(length: int, kernels=CONV_KERNELS, strides=CONV_STRIDES) -> list[int]:
    """Sequence lengths after each convolution (the input's first).

    Parameters
    ----------
    length : int
        Input samples T.

    Returns
    -------
    list of int, length ``len(kernels) + 1``
    """
    out = [int(length)]
    for k, s in zip(kernels, strides, strict=True):
        out.append((out[-1] - k) // s + 1)
    return out


def _leading(x: torch.Tensor, core: int) -> tuple[torch.Size, torch.Tensor]:
    """Split off the batch shape ``...`` in front of ``core`` trailing dimensions."""
    batch = x.shape[: x.dim() - core]
    return batch, x.reshape(-1, *x.shape[x.dim() - core:])


class ConvEncoder(nn.Module):
    """Four 1-D convolutions, each with batch normalization and Leaky ReLU, flattened.

    Parameters
    ----------
    n_channels : int
        C.
    length : int
        T; must leave at least one sample after the last convolution.

    Shapes
    ------
    ``forward(x)``: x ``... x T x C`` -> ``... x out_dim``.
    """

    def __init__(self, n_channels: int, length: int, filters=CONV_FILTERS,
                 kernels=CONV_KERNELS, strides=CONV_STRIDES):
        super().__init__()
        lengths = conv_lengths(length, kernels, strides)
        if lengths[-1] < 1:
            raise ValueError(f"signal length {length} is too short for the convolutions "
                             f"(kernels {tuple(kernels)}, strides {tuple(strides)})")
        layers, c_in = [], n_channels
        for f, k, s in zip(filters, kernels, strides, strict=True):
            layers += [nn.Conv1d(c_in, f, k, s), nn.BatchNorm1d(f), nn.LeakyReLU()]
            c_in = f
        self.net = nn.Sequential(*layers)
        self.lengths = lengths
        self.out_dim = c_in * lengths[-1]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        batch, flat = _leading(x, 2)
        h = self.net(flat.transpose(1, 2))
        return h.reshape(*batch, self.out_dim)


class ConvDecoder(nn.Module):
    """The encoder's reverse: a dense layer to the last feature map, transposed
    convolutions back to ``T x C``, the last one split into mean and log-variance heads.

    Parameters
    ----------
    in_dim : int
        Size of the code (latents and action).
    n_channels, length : int
        C and T of the reconstruction.
    hidden : int
        Width of the dense layer.

    Shapes
    ------
    ``forward(h)``: h ``... x in_dim`` -> (mean, logvar), each ``... x T x C``.
    """

    def __init__(self, in_dim: int, n_channels: int, length: int, hidden: int = 100,
                 filters=CONV_FILTERS, kernels=CONV_KERNELS, strides=CONV_STRIDES):
        super().__init__()
        lengths = conv_lengths(length, kernels, strides)
        self.first = (filters[-1], lengths[-1])
        self.dense = nn.Sequential(nn.Linear(in_dim, hidden), nn.LeakyReLU(),
                                   nn.Linear(hidden, filters[-1] * lengths[-1]),
                                   nn.LeakyReLU())
        rev_f = list(filters[::-1]) + [n_channels]
        layers = []
        n = len(kernels)
        for i in range(n - 1):
            j = n - 1 - i  # the encoder layer being reversed
            pad = lengths[j] - ((lengths[j + 1] - 1) * strides[j] + kernels[j])
            layers += [nn.ConvTranspose1d(rev_f[i], rev_f[i + 1], kernels[j], strides[j],
                                          output_padding=pad),
                       nn.BatchNorm1d(rev_f[i + 1]), nn.LeakyReLU()]
        self.body = nn.Sequential(*layers)
        pad0 = lengths[0] - ((lengths[1] - 1) * strides[0] + kernels[0])
        self.mean = nn.ConvTranspose1d(rev_f[n - 1], n_channels, kernels[0], strides[0],
                                       output_padding=pad0)
        self.logvar = nn.ConvTranspose1d(rev_f[n - 1], n_channels, kernels[0], strides[0],
                                         output_padding=pad0)

    def forward(self, h: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        batch, flat = _leading(h, 1)
        g = self.dense(flat).reshape(-1, *self.first)
        g = self.body(g)
        mean = self.mean(g).transpose(1, 2)
        logvar = bound_logvar(self.logvar(g).transpose(1, 2))
        t, c = mean.shape[1:]
        return mean.reshape(*batch, t, c), logvar.reshape(*batch, t, c)


class GaussianHead(nn.Module):
    """Linear layers to a diagonal Gaussian's mean and (bounded) log-variance.

    Shapes
    ------
    ``forward(h)``: ``... x in_dim`` -> (mean, logvar), each ``... x out_dim``.
    """

    def __init__(self, in_dim: int, out_dim: int):
        super().__init__()
        self.mean = nn.Linear(in_dim, out_dim)
        self.logvar = nn.Linear(in_dim, out_dim)

    def forward(self, h):
        return self.mean(h), bound_logvar(self.logvar(h))


def valid_only(fn, x: torch.Tensor, mask: torch.Tensor, out_dim: int) -> torch.Tensor:
    """``fn`` applied to the unmasked items of ``x`` (``B x L x ...``) only, zeros elsewhere.

    In training, padded slots must not enter batch normalization's statistics.
    """
    out = x.new_zeros(*mask.shape, out_dim)
    out[mask] = fn(x[mask])
    return out


def beta_nll(x, mean, logvar, beta: float) -> torch.Tensor:
    """Gaussian negative log-likelihood weighted by the detached variance to the ``beta``
    (Seitzer et al., "On the pitfalls of heteroscedastic uncertainty estimation").

    Returns
    -------
    torch.Tensor, shape of ``x``
        Per element; sum over the data dimensions yourself.
    """
    nll = 0.5 * (logvar + (x - mean) ** 2 * torch.exp(-logvar) + math.log(2 * math.pi))
    if beta:
        nll = nll * torch.exp(beta * logvar.detach())
    return nll


def kl_normal(mu_q, logvar_q, mu_p=None, logvar_p=None) -> torch.Tensor:
    """KL(q || p) of diagonal Gaussians, summed over the last dimension; p = N(0, I) when
    omitted.

    Returns
    -------
    torch.Tensor, shape ``...``
    """
    if mu_p is None:
        mu_p = torch.zeros_like(mu_q)
        logvar_p = torch.zeros_like(logvar_q)
    kl = 0.5 * (logvar_p - logvar_q + (torch.exp(logvar_q) + (mu_q - mu_p) ** 2)
                * torch.exp(-logvar_p) - 1.0)
    return kl.sum(-1)


def product_of_gaussians(mu_a, logvar_a, mu_b, logvar_b):
    """The normalized product of two diagonal Gaussians (precisions add).

    Returns
    -------
    mean, logvar : torch.Tensor, each of the inputs' shape
    """
    prec_a, prec_b = torch.exp(-logvar_a), torch.exp(-logvar_b)
    var = 1.0 / (prec_a + prec_b)
    mean = var * (mu_a * prec_a + mu_b * prec_b)
    return mean, torch.log(var)


def sample(mu, logvar, generator: torch.Generator | None = None) -> torch.Tensor:
    """A reparametrized draw ``mu + sigma * eps``."""
    eps = torch.randn(mu.shape, generator=generator, dtype=mu.dtype, device=mu.device)
    return mu + torch.exp(0.5 * logvar) * eps
