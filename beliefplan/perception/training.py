"""Training loop of the sequence models: fresh sequences every epoch, Adam, seeded.

A model plugs in with ``sequence_loss(x, a, mask, generator, progress) -> scalar``, where
``x`` is ``B x L x T x C``, ``a`` is ``B x L x action_dim`` and ``mask`` is ``B x L``.
"""

from __future__ import annotations

import re

import numpy as np
import torch
from tqdm.auto import tqdm

from beliefplan.errors import InvalidInputError
from beliefplan.perception.nets import flush_denormals
from beliefplan.perception.sequences import training_sequences


def resolve_device(device, available: bool = True) -> str:
    """The torch device a latent perceiver trains on.

    Parameters
    ----------
    device : str
        ``"auto"``, ``"cpu"``, ``"cuda"`` or ``"cuda:N"``.
    available : bool
        Also check that a CUDA device asked for exists here (False: the form only, as for
        a checkpoint trained elsewhere).

    Returns
    -------
    str
        ``"cpu"`` or a CUDA device; ``"auto"`` is CUDA when torch sees a GPU.

    Raises
    ------
    InvalidInputError
        For another value, or CUDA asked for where torch sees none.
    """
    if not isinstance(device, str) or not (
            device in ("auto", "cpu", "cuda") or re.fullmatch(r"cuda:\d+", device)):
        raise InvalidInputError(f"device must be 'auto', 'cpu', 'cuda' or 'cuda:N'; got "
                                f"{device!r}")
    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and available:
        if not torch.cuda.is_available():
            raise InvalidInputError(f"device {device!r}: torch sees no CUDA GPU here (torch "
                                    f"{torch.__version__}); use 'auto' or 'cpu'")
        index = int(device.partition(":")[2] or 0)
        if index >= torch.cuda.device_count():
            raise InvalidInputError(f"device {device!r}: torch sees "
                                    f"{torch.cuda.device_count()} CUDA GPU(s)")
    return device


@flush_denormals()
def train_sequences(model: torch.nn.Module, x: np.ndarray, a: np.ndarray, groups: np.ndarray,
                    actions: np.ndarray, *, epochs: int, batch_size: int, lr: float,
                    seed: int, max_len: int | None = None, labels: np.ndarray | None = None,
                    present: np.ndarray | None = None, progress: bool = False,
                    desc: str = "training", device: str = "cpu") -> list[float]:
    """Fit ``model`` in place; return the mean loss per sequence of every epoch.

    Parameters
    ----------
    model : torch.nn.Module
        With a ``sequence_loss`` method.
    x : numpy.ndarray, shape (n, T, C)
        Every probe's signals.
    a : numpy.ndarray, shape (n, action_dim)
        Every probe's action code.
    groups, actions : numpy.ndarray, shape (n,)
        Object id and action name of every probe (sequences group by object).
    epochs, batch_size : int
    lr : float
        Adam's learning rate (betas 0.9, 0.999 as in the supplement).
    seed : int
        Seeds the sequences, the batches and the reparametrized samples.
    max_len : int, optional
        Cap on the sequence length.
    labels : numpy.ndarray of int, shape (n,), optional
        Every probe's object label, passed to the loss (the Latent Filter's prior).
    present : numpy.ndarray of bool, shape (n, C), optional
        Which channels each recording holds (the others are left out of the likelihood).
    progress : bool
        A progress bar over epochs.
    device : str
        Where to train (``"cpu"``; ``"cuda"`` where torch sees a GPU). Seeded results are
        bit-identical only on the CPU.

    Returns
    -------
    list of float, length ``epochs``
    """
    xt = torch.as_tensor(x, dtype=torch.float32, device=device)
    at = torch.as_tensor(a, dtype=torch.float32, device=device)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 11]))
    gen = torch.Generator(device=device).manual_seed(int(rng.integers(2**62)))
    opt = torch.optim.Adam(model.parameters(), lr=lr, betas=(0.9, 0.999))
    history = []
    model.train()
    bar = tqdm(range(epochs), desc=desc, unit="epoch", disable=not progress, leave=False)
    for epoch in bar:
        index, mask = training_sequences(groups, actions, rng, max_len)
        total, count = 0.0, 0
        for start in range(0, len(index), batch_size):
            idx = torch.as_tensor(index[start:start + batch_size], device=device)
            m = torch.as_tensor(mask[start:start + batch_size], device=device)
            if len(idx) < 2:  # batch normalization needs two samples
                continue
            rows = index[start:start + batch_size, 0]
            lab = None if labels is None else torch.as_tensor(labels[rows], device=device)
            have = None if present is None else torch.as_tensor(
                present[index[start:start + batch_size]], device=device)
            loss = model.sequence_loss(xt[idx], at[idx], m, gen,
                                       progress=epoch / max(epochs - 1, 1), labels=lab,
                                       present=have)
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            count += len(idx)
        history.append(total / max(count, 1))
        bar.set_postfix(loss=f"{history[-1]:.4g}")
    model.eval()
    return history
