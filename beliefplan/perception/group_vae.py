"""The Sequential Group VAE (a Multi-Level VAE whose content is updated probe by probe).

A content latent c is shared by all probes of one object and a style latent s_t belongs to
probe t. The encoder sees probe t and the previous content posterior (the context) and
returns the updated content posterior and the probe's style. After every probe, every probe
of the sequence is reconstructed from a content sample, its style (a prior draw for probes
not yet seen) and its action: the loss of supplement Eq. 5 with separate beta_C and beta_S,
a beta-NLL Gaussian likelihood, and the style KL only for the newest style, which is
detached from the graph afterwards (supplement S2.2). ``style_dim=0`` gives the standard
sequential VAE the paper compares with (one latent space, still updated by context).
"""

from __future__ import annotations

import torch
from torch import nn

from beliefplan.perception.nets import (
    ConvDecoder,
    ConvEncoder,
    GaussianHead,
    beta_nll,
    kl_normal,
    sample,
    valid_only,
)


class SequentialGroupVAE(nn.Module):
    """Encoder with context, shared decoder, and the sequence loss.

    Parameters
    ----------
    n_channels, length : int
        C and T of a probe's signals.
    action_dim : int
        Length of an action code.
    content_dim, style_dim : int
        Latent sizes (the supplement: 10 and 10; ``style_dim=0`` for a plain VAE).
    hidden : int
        Width of the dense layers (the supplement: 100).
    beta_c, beta_s : float
        Weights of the content and style KL terms (the supplement: 0.0033, 0.0165).
    beta_nll : float
        Exponent of the beta-NLL likelihood (the supplement: 0.5).

    Shapes
    ------
    Signals ``... x T x C``; sequences ``B x L x T x C`` with actions ``B x L x action_dim``
    and a mask ``B x L``.
    """

    def __init__(self, n_channels: int, length: int, action_dim: int, content_dim: int = 10,
                 style_dim: int = 10, hidden: int = 100, beta_c: float = 0.0033,
                 beta_s: float = 0.0165, beta_nll: float = 0.5):
        super().__init__()
        self.content_dim, self.style_dim = content_dim, style_dim
        self.beta_c, self.beta_s, self.beta_nll = beta_c, beta_s, beta_nll
        self.conv = ConvEncoder(n_channels, length)
        self.dense = nn.Sequential(nn.Linear(self.conv.out_dim + 2 * content_dim, hidden),
                                   nn.LeakyReLU())
        self.content = GaussianHead(hidden, content_dim)
        self.style = GaussianHead(hidden, style_dim) if style_dim else None
        self.decoder = ConvDecoder(content_dim + style_dim + action_dim, n_channels, length,
                                   hidden)

    def step(self, features, c_mu, c_logvar):
        """One context update.

        Parameters
        ----------
        features : torch.Tensor, shape ``... x F``
            :attr:`conv` output of the newest probe.
        c_mu, c_logvar : torch.Tensor, shape ``... x content_dim``
            The previous content posterior (the prior N(0, I) before the first probe).

        Returns
        -------
        (c_mu, c_logvar), (s_mu, s_logvar)
            The updated content posterior and the probe's style posterior (empty tensors
            when ``style_dim`` is 0).
        """
        h = self.dense(torch.cat([features, c_mu, c_logvar], dim=-1))
        c = self.content(h)
        if self.style is None:
            empty = h[..., :0]
            return c, (empty, empty)
        return c, self.style(h)

    def prior(self, batch_shape, dim: int, like: torch.Tensor | None = None):
        """N(0, I) as (mean, logvar) zeros, on ``like``'s device."""
        z = torch.zeros(*batch_shape, dim, device=None if like is None else like.device)
        return z, z.clone()

    def infer(self, x, mask=None):
        """Content and style posteriors after each probe of each sequence.

        Parameters
        ----------
        x : torch.Tensor, shape ``B x L x T x C``
        mask : torch.Tensor of bool, shape ``B x L``, optional
            A masked (padded) probe leaves the content unchanged.

        Returns
        -------
        c_mu, c_logvar : torch.Tensor, shape ``B x L x content_dim``
            Content after probes 1..t.
        s_mu, s_logvar : torch.Tensor, shape ``B x L x style_dim``
            Style of probe t.
        """
        b, n = x.shape[:2]
        feats = self.conv(x)
        c_mu, c_lv = self.prior((b,), self.content_dim, x)
        out = [[], [], [], []]
        for t in range(n):
            (m, lv), (sm, slv) = self.step(feats[:, t], c_mu, c_lv)
            if mask is not None:
                keep = mask[:, t:t + 1]
                m, lv = torch.where(keep, m, c_mu), torch.where(keep, lv, c_lv)
            c_mu, c_lv = m, lv
            for lst, v in zip(out, (m, lv, sm, slv), strict=True):
                lst.append(v)
        return tuple(torch.stack(v, dim=1) for v in out)

    def sequence_loss(self, x, a, mask, generator: torch.Generator | None = None,
                      progress: float = 1.0, labels=None, present=None):
        """Loss of a batch of sequences, averaged over sequences (Algorithm 1, lines 13-28).

        Parameters
        ----------
        x : torch.Tensor, shape ``B x L x T x C``
        a : torch.Tensor, shape ``B x L x action_dim``
        mask : torch.Tensor of bool, shape ``B x L``
        generator : torch.Generator, optional
            For the reparametrized samples.
        progress, labels
            Unused here (the Latent Filter anneals its beta and learns a label prior).
        present : torch.Tensor of bool, shape ``B x L x C``, optional
            Channels the recording holds; absent ones (another arm's) are not data and do
            not enter the likelihood.

        Returns
        -------
        torch.Tensor, scalar
        """
        b, n = x.shape[:2]
        feats = valid_only(self.conv, x, mask, self.conv.out_dim)
        maskf = mask.to(x.dtype)
        c_mu, c_lv = self.prior((b,), self.content_dim, x)
        s_mu, s_lv = self.prior((b, n), self.style_dim, x)  # unseen probes: the prior
        total = x.new_zeros(())
        for t in range(n):
            (m, lv), (sm, slv) = self.step(feats[:, t], c_mu, c_lv)
            keep = mask[:, t:t + 1]
            c_mu, c_lv = torch.where(keep, m, c_mu), torch.where(keep, lv, c_lv)
            # the newest style carries gradient; earlier ones are constants from now on
            s_mu_t = torch.cat([s_mu[:, :t].detach(), sm[:, None], s_mu[:, t + 1:]], dim=1)
            s_lv_t = torch.cat([s_lv[:, :t].detach(), slv[:, None], s_lv[:, t + 1:]], dim=1)
            c_draw = sample(c_mu[:, None].expand(b, n, -1), c_lv[:, None].expand(b, n, -1),
                            generator)
            s_draw = sample(s_mu_t, s_lv_t, generator)
            mean, logvar = self.decoder(torch.cat([c_draw, s_draw, a], dim=-1))
            nll = beta_nll(x, mean, logvar, self.beta_nll)
            if present is not None:
                nll = nll * present[..., None, :].to(x.dtype)
            nll = nll.sum(dim=(-1, -2))  # B x L
            loss_t = (nll * maskf).sum(1) + self.beta_c * kl_normal(c_mu, c_lv)
            if self.style_dim:
                loss_t = loss_t + self.beta_s * kl_normal(sm, slv)
            total = total + (loss_t * maskf[:, t]).sum()
            s_mu = torch.cat([s_mu[:, :t], sm[:, None].detach(), s_mu[:, t + 1:]], dim=1)
            s_lv = torch.cat([s_lv[:, :t], slv[:, None].detach(), s_lv[:, t + 1:]], dim=1)
        return total / b
