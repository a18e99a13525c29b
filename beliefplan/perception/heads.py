"""Regression heads from a latent code to the six properties.

One hidden layer of 50 Leaky ReLU units, as in the Sequential Group VAE's supplement
(S2.3), trained full-batch with Adam on standardized inputs. With a few thousand rows,
full-batch steps are both faster and deterministic.
"""

from __future__ import annotations

import numpy as np
import torch
from sklearn.model_selection import GroupKFold
from torch import nn

from beliefplan.perception.nets import seeded


class PropertyHead:
    """A small MLP regressor, scikit-learn style.

    Parameters
    ----------
    hidden : int
        Hidden units (the supplement: 50).
    steps : int
        Full-batch Adam steps.
    lr : float
    weight_decay : float
        L2 penalty of Adam. The supplement's value of 1 assumes its own (unstated) scaling;
        1e-3 on standardized inputs keeps the head from memorizing a few hundred objects.
    seed : int

    Attributes
    ----------
    net_ : torch.nn.Sequential
    center_, scale_ : numpy.ndarray, shape (d,)
    """

    def __init__(self, hidden: int = 50, steps: int = 600, lr: float = 3e-3,
                 weight_decay: float = 1e-3, seed: int = 0):
        self.hidden, self.steps, self.lr = hidden, steps, lr
        self.weight_decay, self.seed = weight_decay, seed

    def _build(self, d_in: int, d_out: int) -> nn.Sequential:
        with seeded(self.seed):
            return nn.Sequential(nn.Linear(d_in, self.hidden), nn.LeakyReLU(),
                                 nn.Linear(self.hidden, d_out))

    def fit(self, z: np.ndarray, y: np.ndarray) -> PropertyHead:
        """Fit on latents ``z`` (n, d) and targets ``y`` (n, k)."""
        z = np.asarray(z, dtype=float)
        self.center_ = z.mean(axis=0)
        self.scale_ = np.where(z.std(axis=0) < 1e-8, 1.0, z.std(axis=0))
        self.net_ = self._build(z.shape[1], y.shape[1])
        zt = torch.as_tensor((z - self.center_) / self.scale_, dtype=torch.float32)
        yt = torch.as_tensor(y, dtype=torch.float32)
        opt = torch.optim.Adam(self.net_.parameters(), lr=self.lr,
                               weight_decay=self.weight_decay)
        for _ in range(self.steps):
            opt.zero_grad()
            loss = ((self.net_(zt) - yt) ** 2).mean()
            loss.backward()
            opt.step()
        self.net_.eval()
        return self

    def predict(self, z: np.ndarray) -> np.ndarray:
        """Predictions, shape ``(..., k)`` for latents ``(..., d)``."""
        z = np.asarray(z, dtype=float)
        zt = torch.as_tensor((z - self.center_) / self.scale_, dtype=torch.float32)
        with torch.no_grad():
            return self.net_(zt).double().numpy()

    def state(self) -> dict:
        return {"params": {"hidden": int(self.hidden), "steps": int(self.steps),
                           "lr": float(self.lr), "weight_decay": float(self.weight_decay),
                           "seed": int(self.seed)},
                "center": self.center_.tolist(), "scale": self.scale_.tolist(),
                "net": self.net_.state_dict(),
                "dims": [self.net_[0].in_features, self.net_[2].out_features]}

    @classmethod
    def from_state(cls, state: dict) -> PropertyHead:
        obj = cls(**state["params"])
        obj.center_ = np.asarray(state["center"], dtype=float)
        obj.scale_ = np.asarray(state["scale"], dtype=float)
        obj.net_ = obj._build(*state["dims"])
        obj.net_.load_state_dict(state["net"])
        obj.net_.eval()
        return obj


def out_of_fold(z: np.ndarray, y: np.ndarray, groups: np.ndarray, cv: int = 5,
                **head_params) -> np.ndarray:
    """Grouped out-of-fold predictions of a :class:`PropertyHead`.

    Parameters
    ----------
    z : numpy.ndarray, shape (n, d)
    y : numpy.ndarray, shape (n, k)
    groups : numpy.ndarray, shape (n,)
        Rows of one object never fall on both sides of a split.
    cv : int

    Returns
    -------
    numpy.ndarray, shape (n, k)
    """
    out = np.empty_like(y, dtype=float)
    for train, test in GroupKFold(n_splits=cv).split(z, y, groups):
        out[test] = PropertyHead(**head_params).fit(z[train], y[train]).predict(z[test])
    return out
