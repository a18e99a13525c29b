"""The Latent Filter: an action-conditioned deep state-space model over the probes of one
object.

The latent state splits into a directly observable part z_t, which one probe reveals, and
an indirectly observable part y_t, which accumulates over probes (the object's properties).
Per probe t: an LSTM gives q(y_t | z_{t-1}, y_{t-1}, a_{t-1}); a fully connected transition
gives p(z_t | z_{t-1}, y_t, a_t); the measurement model q(z_t | o_t) (the convolutional
encoder) is fused with it by a product of Gaussians into the filtered q(z_t); the decoder
reconstructs o_t from z_t and a_t. ELBO with an annealed beta (their Eq. 11); the KL of y
is taken against a learned hierarchical prior p(y | a, label) when labels are given (used
only in training; a learned mean per label and action with unit variance), else against
N(0, I). The action a includes the probe's continuous parameters. After probe t, the
content is y_{t+1}: what the LSTM has gathered.

With ``y_evidence="prefix"`` (the perceiver's default) y is scored as the static latent:
the y drawn before probe t explains the filtered z of that probe and of every earlier one,
not only the newest, and the content after the last probe is scored too. Against a fixed
prior, the KL of a Gaussian q(y) alone holds its variance at the prior's, whatever the
probes revealed; only the likelihood terms it explains can narrow it, so with one term per
probe it narrows as probes accumulate.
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
    product_of_gaussians,
    sample,
    valid_only,
)

#: What y explains in the ELBO (see :class:`LatentFilter`).
Y_EVIDENCE = ("current", "prefix")


class LatentFilter(nn.Module):
    """Measurement model, transition, LSTM, decoder and the filtering ELBO.

    Parameters
    ----------
    n_channels, length : int
        C and T of a probe's signals.
    action_dim : int
        Length of an action code (one-hot and continuous parameters).
    y_dim, z_dim : int
        Sizes of the indirectly and directly observable latents.
    hidden : int
        Width of the dense layers and of the LSTM.
    n_labels : int
        Labels of the hierarchical prior (0: no learned prior).
    beta_start, beta_end : float
        The KL weight, annealed linearly over training (the paper: 5e-3 to 1e-1).
    beta_nll : float
        Exponent of the beta-NLL likelihood.
    transition_z : bool
        Whether the transition sees the previous z (the paper's p(z | z_prev, y, a)). Its
        time steps are windows of one interaction, where z_prev predicts z well; between
        probes of different actions, leaving it out (p(z | y, a)) makes y the only carrier
        of what earlier probes revealed.
    y_evidence : {"current", "prefix"}
        What y_t explains in the ELBO: the newest probe's z (``"current"``, Eq. 11 of the
        paper) or the z of every probe up to t, with the content after the last probe
        scored as well (``"prefix"``: for y, the evidence of every prefix of the sequence;
        the earlier probes' filtered q(z) enter as data, detached, and each probe is
        reconstructed once).

    Shapes
    ------
    Sequences ``B x L x T x C``, actions ``B x L x action_dim``, mask ``B x L``.
    """

    def __init__(self, n_channels: int, length: int, action_dim: int, y_dim: int = 10,
                 z_dim: int = 10, hidden: int = 100, n_labels: int = 0,
                 beta_start: float = 5e-3, beta_end: float = 1e-1, beta_nll: float = 0.5,
                 transition_z: bool = True, y_evidence: str = "current"):
        super().__init__()
        if y_evidence not in Y_EVIDENCE:
            raise ValueError(f"y_evidence must be one of {Y_EVIDENCE}; got {y_evidence!r}")
        self.transition_z, self.y_evidence = transition_z, y_evidence
        self.y_dim, self.z_dim, self.action_dim = y_dim, z_dim, action_dim
        self.beta_start, self.beta_end, self.beta_nll = beta_start, beta_end, beta_nll
        self.conv = ConvEncoder(n_channels, length)
        self.measure = nn.Sequential(nn.Linear(self.conv.out_dim, hidden), nn.LeakyReLU())
        self.measure_head = GaussianHead(hidden, z_dim)
        self.lstm = nn.LSTMCell(z_dim + action_dim, hidden)
        self.y_head = GaussianHead(hidden, y_dim)
        z_in = z_dim if transition_z else 0
        self.transition = nn.Sequential(nn.Linear(z_in + y_dim + action_dim, hidden),
                                        nn.LeakyReLU())
        self.transition_head = GaussianHead(hidden, z_dim)
        self.decoder = ConvDecoder(z_dim + action_dim, n_channels, length, hidden)
        self.n_labels = n_labels
        if n_labels:
            self.label_embedding = nn.Embedding(n_labels, hidden)
            self.prior_net = nn.Sequential(nn.Linear(hidden + action_dim, hidden),
                                           nn.LeakyReLU())
            self.prior_head = GaussianHead(hidden, y_dim)

    def initial_state(self, batch: int, device=None):
        """The filter before any probe: LSTM state, previous z and previous action."""
        h = torch.zeros(batch, self.lstm.hidden_size, device=device)
        return (h, h.clone(), torch.zeros(batch, self.z_dim, device=device),
                torch.zeros(batch, self.action_dim, device=device))

    def measurement(self, x):
        """q(z | o) for signals ``... x T x C``; mean and logvar ``... x z_dim``."""
        return self.measure_head(self.measure(self.conv(x)))

    def filter_step(self, state, meas, a_t, generator=None, stochastic=True):
        """One probe: the content before it, the prior and filtered z, the next state.

        Parameters
        ----------
        state : tuple
            From :meth:`initial_state` or the previous step.
        meas : (mean, logvar), each ``B x z_dim``
            The measurement model's output for this probe.
        a_t : torch.Tensor, shape ``B x action_dim``
        stochastic : bool
            Draw z for the LSTM (training) or pass its mean (inference).

        Returns
        -------
        y : (mean, logvar, draw), the content q(y_t) before this probe and the y used
        prior : (mean, logvar), p(z_t | z_{t-1}, y_t, a_t)
        filt : (mean, logvar), the filtered q(z_t)
        z : torch.Tensor, the z passed on
        new_state : tuple
        """
        h, c, z_prev, a_prev = state
        h, c = self.lstm(torch.cat([z_prev, a_prev], dim=-1), (h, c))
        y_mu, y_lv = self.y_head(h)
        y = sample(y_mu, y_lv, generator) if stochastic else y_mu
        p_mu, p_lv = self.z_prior(z_prev, y, a_t)
        f_mu, f_lv = product_of_gaussians(meas[0], meas[1], p_mu, p_lv)
        z = sample(f_mu, f_lv, generator) if stochastic else f_mu
        return (y_mu, y_lv, y), (p_mu, p_lv), (f_mu, f_lv), z, (h, c, z, a_t)

    def z_prior(self, z_prev, y, a):
        """p(z_t | z_{t-1}, y_t, a_t) (without z_{t-1} unless ``transition_z``); inputs
        ``... x dim``, mean and logvar ``... x z_dim``."""
        parts = [z_prev, y, a] if self.transition_z else [y, a]
        return self.transition_head(self.transition(torch.cat(parts, dim=-1)))

    def content(self, state):
        """q(y) after the probes so far (the LSTM's next step, without its transition)."""
        h, c, z_prev, a_prev = state
        h, _ = self.lstm(torch.cat([z_prev, a_prev], dim=-1), (h, c))
        return self.y_head(h)

    def infer(self, x, a, mask=None):
        """Content y and filtered z after each probe (means passed on, no sampling).

        Parameters
        ----------
        x : torch.Tensor, shape ``B x L x T x C``
        a : torch.Tensor, shape ``B x L x action_dim``
        mask : torch.Tensor of bool, shape ``B x L``, optional

        Returns
        -------
        y_mu, y_logvar : torch.Tensor, shape ``B x L x y_dim``
            Content after probes 1..t.
        z_mu, z_logvar : torch.Tensor, shape ``B x L x z_dim``
            Filtered z of probe t.
        """
        b, n = x.shape[:2]
        meas_mu, meas_lv = self.measurement(x)
        state = self.initial_state(b, x.device)
        out = [[], [], [], []]
        for t in range(n):
            _, _, filt, _, new = self.filter_step(state, (meas_mu[:, t], meas_lv[:, t]),
                                                  a[:, t], stochastic=False)
            if mask is not None:
                keep = mask[:, t:t + 1]
                new = tuple(torch.where(keep, v, s) for v, s in zip(new, state, strict=True))
            state = new
            y_mu, y_lv = self.content(state)
            for lst, v in zip(out, (y_mu, y_lv, *filt), strict=True):
                lst.append(v)
        return tuple(torch.stack(v, dim=1) for v in out)

    def beta(self, progress: float) -> float:
        p = min(max(float(progress), 0.0), 1.0)
        return self.beta_start + p * (self.beta_end - self.beta_start)

    def sequence_loss(self, x, a, mask, generator=None, progress: float = 1.0, labels=None,
                      present=None):
        """Negative ELBO of a batch of sequences, averaged over sequences; with
        ``y_evidence="prefix"``, plus the KL terms of each y against the earlier probes'
        filtered z and those of the content after the last probe.

        Parameters
        ----------
        x, a, mask
            As in :meth:`infer`.
        progress : float
            Share of training done, for the beta annealing.
        labels : torch.Tensor of int, shape ``B``, optional
            Object labels for the hierarchical prior.
        present : torch.Tensor of bool, shape ``B x L x C``, optional
            Channels the recording holds; absent ones do not enter the likelihood.

        Returns
        -------
        torch.Tensor, scalar
        """
        b, n = x.shape[:2]
        beta = self.beta(progress)
        maskf = mask.to(x.dtype)
        both = valid_only(lambda v: torch.cat(self.measurement(v), dim=-1), x, mask,
                          2 * self.z_dim)
        meas_mu, meas_lv = both[..., :self.z_dim], both[..., self.z_dim:]
        state = self.initial_state(b, x.device)
        total = x.new_zeros(())
        emb = self.label_embedding(labels) if self.n_labels and labels is not None else None
        past = []  # (z_prev, a, filtered z) of the probes so far, for "prefix"
        for t in range(n):
            (y_mu, y_lv, y), (p_mu, p_lv), (f_mu, f_lv), z, new = self.filter_step(
                state, (meas_mu[:, t], meas_lv[:, t]), a[:, t], generator)
            mean, logvar = self.decoder(torch.cat([z, a[:, t]], dim=-1))
            nll = beta_nll(x[:, t], mean, logvar, self.beta_nll)
            if present is not None:
                nll = nll * present[:, t, None, :].to(x.dtype)
            nll = nll.sum(dim=(-1, -2))
            kl = kl_normal(f_mu, f_lv, p_mu, p_lv) + self._kl_y(y_mu, y_lv, emb, a[:, t])
            if past:
                kl = kl + self._past_kl(past, y, maskf)
            total = total + ((nll + beta * kl) * maskf[:, t]).sum()
            if self.y_evidence == "prefix":
                past.append((state[2], a[:, t], f_mu.detach(), f_lv.detach()))
            keep = mask[:, t:t + 1]
            state = tuple(torch.where(keep, v, s) for v, s in zip(new, state, strict=True))
        if self.y_evidence == "prefix":
            # the content after the last probe: what the perceiver reads at the end
            y_mu, y_lv = self.content(state)
            y = sample(y_mu, y_lv, generator)
            kl = self._kl_y(y_mu, y_lv, emb, state[3]) + self._past_kl(past, y, maskf)
            total = total + (beta * kl * maskf[:, 0]).sum()
        return total / b

    def _kl_y(self, y_mu, y_lv, emb, a):
        """KL of q(y) against the label prior p(y | a, label) (``emb``: the labels'
        embedding) or, without labels, against N(0, I); shape ``B``."""
        if emb is None:
            return kl_normal(y_mu, y_lv)
        q_mu, q_lv = self.prior_head(self.prior_net(torch.cat([emb, a], -1)))
        # unit variance: the learned prior places each label's mean; free to widen,
        # it met an uninformative y halfway (report, four probes: content MSE .0170
        # against .0159, category accuracy 85.8 % against 88.7 %)
        return kl_normal(y_mu, y_lv, q_mu, torch.zeros_like(q_lv))

    def _past_kl(self, past, y, maskf):
        """Sum over earlier probes s of KL(q(z_s) || p(z_s | z_{s-1}, y, a_s)): how well
        one draw of y explains them; shape ``B``."""
        z_prev, a_s, f_mu, f_lv = (torch.stack(v, dim=1) for v in zip(*past, strict=True))
        ys = y.unsqueeze(1).expand(-1, len(past), -1)
        p_mu, p_lv = self.z_prior(z_prev, ys, a_s)
        return (kl_normal(f_mu, f_lv, p_mu, p_lv) * maskf[:, :len(past)]).sum(-1)
